//! The Spine through the real pipeline (thesis 3.3-3.4): for
//! each built-in creature, a synthetic walk on the 20-camera stage is
//! rendered to a session (`vocap synth`), processed from footage to volume,
//! mesh, per-frame skeleton and Spine (`vocap process`), and the Spine is
//! scored against the truth: K (tip limbs found / true tips), identity
//! consistency (fraction of frames where every observed tip limb is nearest
//! its own true tip), mean tip error (fraction of the creature's size,
//! the rest-pose diagonal), Spine node to true bone axis (limb radii), and
//! observed-flag agreement with the truth's `visible` (the biped's tucking
//! arms: `observed: false` where the true tip is tucked).
//!
//! ```sh
//! cargo run --release --example spine_carved -- [FRAMES] [WIDTHxHEIGHT] [CREATURE...]
//! ```
//! (defaults: 60 frames at 30 fps, 640x480, every creature; 20 cameras).
//! Sessions are written to a temporary directory and removed afterwards.
//!
//! `CREATURE@SCALE` films the creature at that scale (`vocap synth
//! --scale`). Figures (release build, 60 frames, 640x480;
//! identity = frames where every observed tip limb is nearest its own true
//! tip; by limb = the same by the limb a tip lies on; axis err over every
//! observed node, outside = over the nodes outside the body; observed =
//! agreement of `observed` with the truth's `visible`):
//!
//! ```text
//! creature       K  limbs  identity   by limb   tip err  axis err   outside  observed  interp
//! starfish    5/5       5   100.00%   100.00%    0.574%     0.184     0.048   100.00%       0
//! quadruped   5/5       6   100.00%   100.00%    0.441%     0.145     0.053   100.00%      12
//! biped       5/5       6   100.00%   100.00%    0.473%     0.183     0.072    98.33%      45
//! tarantula  10/11     10    66.67%   100.00%    8.608%     0.246     0.199    81.00%     114
//! tarantula@2 11/11    11   100.00%   100.00%    0.694%     0.149     0.113   100.00%       0
//! tarantula@3 11/11    11   100.00%   100.00%    0.493%     0.133     0.093   100.00%       0
//! ```
//!
//! The biped's arms: observed in 39 and 38 of the frames they are
//! extended, interpolated in all 19 frames each is tucked, interpolated in
//! 2 and 3 extended frames (at the tuck transitions). Targets:
//! identity >= 99%, tip error <= 2%, axis <= 0.2 radius: met by every
//! creature but the tarantula at scale 1, whose legs are under a pixel wide
//! at 640x480 and lose their feet in the carving.

use std::time::Instant;
use vocap::pipeline::offline::{ProcessOptions, process_session};
use vocap::session::Session;
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::source::synthetic::recording::{SynthOptions, synthesize_session};
use vocap::source::synthetic::stage::{StageConfig, parse_size};
use vocap::spine::read_spine_json;
use vocap::spine::synthetic::score_spine;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let frames: usize = args.first().map(|s| s.parse()).transpose()?.unwrap_or(60);
    let (width, height) = match args.get(1) {
        Some(s) => parse_size(s).map_err(anyhow::Error::msg)?,
        None => (640, 480),
    };
    // `CREATURE` or `CREATURE@SCALE` (the creature's scale, as `vocap
    // synth --scale`).
    let kinds: Vec<(CreatureKind, f64)> = {
        let named: Vec<(CreatureKind, f64)> = args
            .iter()
            .skip(2)
            .map(|a| -> anyhow::Result<(CreatureKind, f64)> {
                let (name, scale) = a.split_once('@').unwrap_or((a, "1"));
                Ok((name.parse()?, scale.parse()?))
            })
            .collect::<Result<_, _>>()?;
        if named.is_empty() {
            CreatureKind::ALL.iter().map(|&k| (k, 1.0)).collect()
        } else {
            named
        }
    };
    let fps = 30.0;
    let tmp = tempfile::tempdir()?;
    println!(
        "{frames} frames at {fps} fps per creature, 20 cameras at {width}x{height}, default pipeline"
    );
    println!(
        "{:<10} {:>5} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>7} {:>8} {:>8}",
        "creature",
        "K",
        "limbs",
        "identity",
        "by limb",
        "tip err",
        "axis err",
        "outside",
        "observed",
        "interp",
        "synth s",
        "proc s"
    );
    for (kind, scale) in kinds {
        let creature = Creature::new(kind, scale)?;
        let size = creature.rest_bounds().diagonal();
        let session_dir = tmp.path().join(kind.name());
        let out = tmp.path().join(format!("{}-out", kind.name()));
        let options = SynthOptions {
            creature: kind,
            scale,
            frames,
            fps,
            stage: StageConfig {
                cameras: 20,
                width,
                height,
                ..StageConfig::default()
            },
            ..SynthOptions::default()
        };
        let start = Instant::now();
        synthesize_session(&options, &session_dir, &|_| {})?;
        let synth_s = start.elapsed().as_secs_f64();
        let start = Instant::now();
        let report = process_session(
            Session::open(&session_dir)?,
            &ProcessOptions::default(),
            &out,
            &|_, _| {},
        )?;
        let process_s = start.elapsed().as_secs_f64();
        let spine = read_spine_json(&out.join("spine.json"))?;
        let poses: Vec<_> = spine
            .frame_indices
            .iter()
            .map(|&f| creature.pose(f as f64 / fps))
            .collect();
        // The truth's visibility is what an honest `observed` flag follows.
        let visible: Vec<Vec<bool>> = poses
            .iter()
            .map(|p| p.tips.iter().map(|t| t.visible).collect())
            .collect();
        let s = score_spine(&spine, &poses, size, Some(&visible));
        let interpolated = report
            .spine
            .as_ref()
            .map_or(0, |summary| summary.report.interpolated);
        println!(
            "{:<10} {:>2}/{:<2} {:>6} {:>8.2}% {:>8.2}% {:>8.3}% {:>9.3} {:>9.3} {:>8.2}% {:>7} {:>8.1} {:>8.1}{}",
            if scale == 1.0 {
                kind.name().to_string()
            } else {
                format!("{}@{scale}", kind.name())
            },
            s.tip_limbs,
            s.true_tips,
            spine.limbs.len(),
            100.0 * s.identity_consistency,
            100.0 * s.limb_identity_consistency,
            100.0 * s.mean_tip_error,
            s.mean_axis_error,
            s.mean_limb_axis_error,
            100.0 * s.observed_agreement,
            interpolated,
            synth_s,
            process_s,
            if s.distinct {
                ""
            } else {
                "  (mapping not one-to-one)"
            }
        );
        if kind == CreatureKind::Biped {
            print_biped_arms(&spine, &poses, &s.mapping);
        }
        std::fs::remove_dir_all(&session_dir)?;
        std::fs::remove_dir_all(&out)?;
    }
    Ok(())
}

/// For each tip limb mapped to a tucking arm: frames where the truth shows
/// it and the Spine observes it, and the disagreements either way.
fn print_biped_arms(
    spine: &vocap::spine::Spine,
    poses: &[vocap::source::synthetic::CreaturePose],
    mapping: &[usize],
) {
    for (&id, &t) in spine.tip_limbs().iter().zip(mapping) {
        let tucks = poses.iter().any(|p| !p.tips[t].visible);
        if !tucks {
            continue;
        }
        let (mut both, mut neither, mut unseen_observed, mut seen_interpolated) = (0, 0, 0, 0);
        for (k, p) in poses.iter().enumerate() {
            match (p.tips[t].visible, spine.poses[k].limbs[id].observed) {
                (true, true) => both += 1,
                (false, false) => neither += 1,
                (false, true) => unseen_observed += 1,
                (true, false) => seen_interpolated += 1,
            }
        }
        println!(
            "  limb {id} = {}: extended+observed {both}, tucked+interpolated {neither}, tucked but observed {unseen_observed}, extended but interpolated {seen_interpolated}",
            poses[0].tips[t].name
        );
    }
}
