//! The zoo evaluation's figures over many creatures, checked against the
//! targets of their rig: on the thesis' stage (`stage20`: 20 cameras at
//! 640x480, 60 frames) |E_t| right on at least 95% of all frames and 90%
//! of every creature's, K right on 96% of the creatures (48 of 50),
//! identity at least 99%, tip error at most 2% of the size, every Spine
//! tip node within one local radius of the true end, node-to-axis mean at
//! most 0.2 and 95th percentile at most 0.6 limb radii; on the sparse rig
//! (`sparse12`) |E_t| right on 90% of the frames, K right on 90% of the
//! creatures (45 of 50), node-to-axis mean at most 0.25.

use super::ZooRun;
use super::score::{fraction, mean as mean_of, quantile};
use serde::{Deserialize, Serialize};

/// One target and whether the figures meet it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetCheck {
    /// What is measured and the bound, e.g. `tip count right >= 95%`.
    pub name: String,
    /// The measured figure, as printed.
    pub value: String,
    /// Whether it meets the target.
    pub pass: bool,
}

/// The figures over every creature of a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ZooAggregate {
    /// Creatures scored.
    pub creatures: usize,
    /// Frames scored over all creatures.
    pub frames: usize,
    /// Fraction of all frames whose |E_t| is right.
    pub tip_count: f64,
    /// The same allowing short tips either way.
    pub tip_count_lenient: f64,
    /// The creature with the fewest frames right, and its fraction.
    pub worst: Option<(String, f64)>,
    /// Creatures whose K equals the true K.
    pub k_right: usize,
    /// Mean identity consistency over the creatures.
    pub identity: f64,
    /// Lowest identity consistency.
    pub identity_min: f64,
    /// Mean tip error over the creatures, fraction of size.
    pub tip_error: f64,
    /// Largest tip error.
    pub tip_error_max: f64,
    /// Fraction of all observed Spine tip nodes within one tip radius of
    /// the true end.
    pub tips_within_radius: f64,
    /// Mean node-to-axis over every observed node of every creature, limb
    /// radii.
    pub axis_mean: f64,
    /// 95th percentile of the same.
    pub axis_p95: f64,
    /// Mean node-to-axis over the nodes outside the body solid.
    pub axis_outside_mean: f64,
    /// 95th percentile of the same.
    pub axis_outside_p95: f64,
    /// Sum of every creature's failure counts, classes (1), (2) and (4).
    pub extra_limbs: usize,
    /// Of the extra limbs, flickering ones.
    pub flickering_limbs: usize,
    /// True K limbs no Spine limb stands for.
    pub missing_limbs: usize,
    /// Extra skeleton tips over all frames.
    pub extra_tips: usize,
    /// Of them, grown from the body.
    pub extra_tips_at_body: usize,
    /// (3) Tip nodes on end-part limbs / of them farther than one radius.
    pub end_part: (usize, usize),
    /// (4) Visible short-limb tips / of them missed.
    pub short: (usize, usize),
    /// Missed tips of the other limbs.
    pub other_missed: usize,
    /// Mean seconds per creature (rendering plus processing).
    pub seconds_per_creature: f64,
    /// The targets of the rig and whether each is met.
    pub targets: Vec<TargetCheck>,
}

/// The figures over `runs` and the targets of `rig` (`stage20` or
/// `sparse12`; another rig gets the `stage20` targets).
pub fn aggregate(runs: &[ZooRun], rig: &str) -> ZooAggregate {
    let n = runs.len();
    let s = |f: &dyn Fn(&ZooRun) -> usize| runs.iter().map(f).sum::<usize>();
    let mean = |f: &dyn Fn(&ZooRun) -> f64| {
        if n == 0 {
            f64::NAN
        } else {
            runs.iter().map(f).sum::<f64>() / n as f64
        }
    };
    let frames = s(&|r| r.score.frames);
    let all: Vec<f64> = runs
        .iter()
        .flat_map(|r| r.score.axis_distances.iter().copied())
        .collect();
    let outside: Vec<f64> = runs
        .iter()
        .flat_map(|r| r.score.axis_outside_distances.iter().copied())
        .collect();
    let worst = runs
        .iter()
        .map(|r| (r.creature.clone(), r.score.tip_count_fraction()))
        .min_by(|a, b| a.1.total_cmp(&b.1));
    let tip_nodes = s(&|r| r.score.tip_nodes);
    let mut a = ZooAggregate {
        creatures: n,
        frames,
        tip_count: fraction(s(&|r| r.score.tip_count_right), frames),
        tip_count_lenient: fraction(s(&|r| r.score.tip_count_lenient), frames),
        worst,
        k_right: runs.iter().filter(|r| r.score.k_right()).count(),
        identity: mean(&|r| r.score.identity),
        identity_min: runs
            .iter()
            .map(|r| r.score.identity)
            .fold(f64::NAN, f64::min),
        tip_error: mean(&|r| r.score.tip_error),
        tip_error_max: runs
            .iter()
            .map(|r| r.score.tip_error)
            .fold(f64::NAN, f64::max),
        tips_within_radius: if tip_nodes == 0 {
            1.0
        } else {
            fraction(s(&|r| r.score.tips_within_radius), tip_nodes)
        },
        axis_mean: mean_of(&all),
        axis_p95: quantile(&all, 0.95),
        axis_outside_mean: mean_of(&outside),
        axis_outside_p95: quantile(&outside, 0.95),
        extra_limbs: s(&|r| r.score.failures.extra_limbs),
        flickering_limbs: s(&|r| r.score.failures.flickering_limbs),
        missing_limbs: s(&|r| r.score.failures.missing_limbs),
        extra_tips: s(&|r| r.score.failures.extra_tips),
        extra_tips_at_body: s(&|r| r.score.failures.extra_tips_at_body),
        end_part: (
            s(&|r| r.score.failures.end_part_tips),
            s(&|r| r.score.failures.end_part_far),
        ),
        short: (
            s(&|r| r.score.failures.short_visible),
            s(&|r| r.score.failures.short_missed),
        ),
        other_missed: s(&|r| r.score.failures.other_missed),
        seconds_per_creature: mean(&|r| r.synth_s + r.process_s),
        targets: Vec::new(),
    };
    a.targets = targets(&a, rig);
    a
}

/// The targets of `rig` checked on `a`.
fn targets(a: &ZooAggregate, rig: &str) -> Vec<TargetCheck> {
    let pct = |x: f64| format!("{:.1}%", 100.0 * x);
    let check = |name: &str, value: String, pass: bool| TargetCheck {
        name: name.to_string(),
        value,
        pass,
    };
    let worst = a.worst.as_ref().map_or(1.0, |w| w.1);
    // K right on 48 of 50 (stage20) or 45 of 50 (sparse12), scaled.
    let k_needed = |share: f64| (share * a.creatures as f64).ceil() as usize;
    let k_value = |needed: usize| format!("{} of {} (needs {needed})", a.k_right, a.creatures);
    if rig == "sparse12" {
        let needed = k_needed(0.9);
        return vec![
            check(
                "tip count right >= 90%",
                pct(a.tip_count),
                a.tip_count >= 0.9,
            ),
            check("K right >= 45 of 50", k_value(needed), a.k_right >= needed),
            check(
                "node-to-axis mean <= 0.25",
                format!("{:.3}", a.axis_mean),
                a.axis_mean <= 0.25,
            ),
        ];
    }
    let needed = k_needed(0.96);
    vec![
        check(
            "tip count right >= 95%",
            pct(a.tip_count),
            a.tip_count >= 0.95,
        ),
        check(
            "every creature's tip count >= 90%",
            format!(
                "worst {} {}",
                a.worst.as_ref().map_or("-", |w| w.0.as_str()),
                pct(worst)
            ),
            worst >= 0.9,
        ),
        check("K right >= 48 of 50", k_value(needed), a.k_right >= needed),
        check(
            "identity >= 99%",
            format!("{} (min {})", pct(a.identity), pct(a.identity_min)),
            a.identity >= 0.99,
        ),
        check(
            "tip error <= 2% of size",
            format!(
                "{:.2}% (max {:.2}%)",
                100.0 * a.tip_error,
                100.0 * a.tip_error_max
            ),
            a.tip_error <= 0.02,
        ),
        check(
            "every tip node within 1 radius of the end",
            pct(a.tips_within_radius),
            a.tips_within_radius >= 1.0,
        ),
        check(
            "node-to-axis mean <= 0.2",
            format!("{:.3}", a.axis_mean),
            a.axis_mean <= 0.2,
        ),
        check(
            "node-to-axis p95 <= 0.6",
            format!("{:.3}", a.axis_p95),
            a.axis_p95 <= 0.6,
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::synthetic::zoo_eval::ZooScore;

    /// A run of 60 frames with `right` frames' |E_t| right and K right or
    /// not.
    fn run(name: &str, right: usize, k_right: bool) -> ZooRun {
        ZooRun {
            creature: name.into(),
            rig: "stage20".into(),
            cameras: 20,
            width: 640,
            height: 480,
            size: 1.0,
            score: ZooScore {
                frames: 60,
                tip_count_right: right,
                k: 5,
                true_k: if k_right { 5 } else { 6 },
                identity: 1.0,
                tip_error: 0.01,
                tip_nodes: 300,
                tips_within_radius: 300,
                axis_distances: vec![0.1; 100],
                ..ZooScore::default()
            },
            synth_s: 1.0,
            process_s: 2.0,
        }
    }

    fn pass(a: &ZooAggregate, prefix: &str) -> bool {
        a.targets
            .iter()
            .find(|t| t.name.starts_with(prefix))
            .map(|t| t.pass)
            .unwrap()
    }

    #[test]
    fn k_right_on_48_of_50_passes_and_47_misses() {
        let mut runs: Vec<ZooRun> = (0..50)
            .map(|i| run(&format!("zoo:{i}"), 60, i >= 2))
            .collect();
        let a = aggregate(&runs, "stage20");
        assert_eq!(a.k_right, 48);
        assert!(pass(&a, "K right"));
        runs[2].score.true_k = 7;
        assert!(!pass(&aggregate(&runs, "stage20"), "K right"));
        // The sparse rig asks 45 of 50.
        assert!(pass(&aggregate(&runs, "sparse12"), "K right"));
    }

    #[test]
    fn one_poor_creature_misses_the_per_creature_target_only() {
        let mut runs: Vec<ZooRun> = (0..10)
            .map(|i| run(&format!("zoo:{i}"), 60, true))
            .collect();
        runs[3].score.tip_count_right = 50; // 83%: under 90% for one creature
        let a = aggregate(&runs, "stage20");
        assert!((a.tip_count - 590.0 / 600.0).abs() < 1e-12);
        assert!(pass(&a, "tip count right"));
        assert!(!pass(&a, "every creature's"));
        assert_eq!(a.worst.as_ref().unwrap().0, "zoo:3");
        assert!((a.seconds_per_creature - 3.0).abs() < 1e-12);
        assert!(
            a.targets.iter().filter(|t| !t.pass).count() == 1,
            "{:?}",
            a.targets
        );
    }

    #[test]
    fn pooled_percentiles_come_from_every_node() {
        let mut runs = vec![run("a", 60, true), run("b", 60, true)];
        runs[1].score.axis_distances = vec![1.0; 100];
        let a = aggregate(&runs, "stage20");
        assert!((a.axis_mean - 0.55).abs() < 1e-12);
        assert_eq!(a.axis_p95, 1.0);
        assert!(!pass(&a, "node-to-axis mean") && !pass(&a, "node-to-axis p95"));
    }
}
