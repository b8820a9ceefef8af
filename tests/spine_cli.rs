//! The whole pipeline through the CLI: `vocap synth` + `vocap process` give
//! `spine.json` (docs/FORMATS.md 3) whose tip limbs keep their identity against
//! the truth, and `vocap export` turns it into BVH and TRC; the biped's
//! tucking arms are kept and flagged as the truth shows them.

mod common;

use common::{s, vocap_err, vocap_ok};
use std::collections::BTreeMap;
use std::fs;
use vocap::source::synthetic::creature::{CYCLE_S, Creature, CreatureKind};
use vocap::source::synthetic::truth::Truth;
use vocap::spine::read_spine_json;
use vocap::spine::synthetic::score_spine;

/// Frames of the biped's cycle in the CI check (10 fps: each arm punches
/// out twice per cycle, for about 10 frames each time).
const BIPED_FRAMES: usize = 40;
/// Fraction of frames in which a tucking arm's `observed` flag must equal
/// the truth's `visible`.
const BIPED_OBSERVED_AGREEMENT: f64 = 0.9;

#[test]
fn process_gives_a_spine_whose_limbs_keep_their_identity_and_it_exports() {
    let tmp = tempfile::tempdir().unwrap();
    let session = tmp.path().join("starfish");
    let out = tmp.path().join("out");
    let frames = 12;
    let fps = (frames as f64 / CYCLE_S).to_string();
    vocap_ok(&[
        "--quiet",
        "synth",
        "--creature",
        "starfish",
        "--frames",
        &frames.to_string(),
        "--fps",
        &fps,
        "--cameras",
        "20",
        "--size",
        "320x240",
        "--out",
        s(&session),
    ]);
    let stdout = vocap_ok(&["process", s(&session), "--out", s(&out)]);
    assert!(
        stdout.contains("spine              K = 5 limb tips"),
        "{stdout}"
    );

    let spine = read_spine_json(&out.join("spine.json")).unwrap();
    assert_eq!(spine.format, "vocap.spine/1");
    assert_eq!(spine.frame_indices, (0..frames).collect::<Vec<_>>());
    assert_eq!(spine.tip_counts.len(), frames);
    let tip_limbs = spine.tip_limbs();
    assert_eq!(tip_limbs.len(), 5, "K: the starfish has 5 arms");

    // Identity: each tip limb's distal node is nearest the same true arm
    // tip in every frame where it is observed; the tip error is small
    // against the creature's size.
    let truth = Truth::load(&tmp.path().join("starfish.truth.json")).unwrap();
    let mut names: BTreeMap<usize, BTreeMap<String, usize>> = BTreeMap::new();
    let (mut err_sum, mut err_n, mut size) = (0.0, 0usize, 0.0f64);
    for (k, pose) in spine.poses.iter().enumerate() {
        let t = &truth.frames[spine.frame_indices[k]];
        let tips: Vec<_> = t.tips.iter().filter(|t| t.visible).collect();
        for a in &t.tips {
            for b in &t.tips {
                size = size.max(dist(a.position, b.position));
            }
        }
        for limb in pose.limbs.iter().filter(|l| tip_limbs.contains(&l.id)) {
            if !limb.observed {
                continue;
            }
            let end = *limb.nodes.last().unwrap();
            let nearest = tips
                .iter()
                .min_by(|a, b| dist(a.position, end).total_cmp(&dist(b.position, end)))
                .unwrap();
            *names
                .entry(limb.id)
                .or_default()
                .entry(nearest.name.clone())
                .or_default() += 1;
            err_sum += dist(nearest.position, end);
            err_n += 1;
        }
    }
    let (mut agree, mut total) = (0, 0);
    let mut majorities = Vec::new();
    for counts in names.values() {
        let (name, best) = counts.iter().max_by_key(|(_, n)| **n).unwrap();
        majorities.push(name.clone());
        agree += best;
        total += counts.values().sum::<usize>();
    }
    majorities.sort();
    majorities.dedup();
    assert_eq!(
        majorities.len(),
        5,
        "each limb is a different arm: {names:?}"
    );
    let consistency = agree as f64 / total as f64;
    assert!(
        consistency >= 0.99,
        "identity consistency {consistency:.3}: {names:?}"
    );
    let tip_error = err_sum / err_n as f64 / size;
    eprintln!(
        "identity {consistency:.3}, mean tip error {:.2}% of size",
        100.0 * tip_error
    );
    assert!(
        tip_error <= 0.02,
        "mean tip error {:.2}% of the creature's size",
        100.0 * tip_error
    );

    // Exports.
    vocap_ok(&["export", s(&out), "--format", "bvh-nodes"]);
    let bvh = fs::read_to_string(out.join("spine.bvh")).unwrap();
    assert!(bvh.starts_with("HIERARCHY"), "{}", &bvh[..40]);
    assert!(
        bvh.contains(&format!("Frames: {frames}")),
        "BVH has every frame"
    );
    let trc_path = tmp.path().join("markers.trc");
    vocap_ok(&[
        "export",
        s(&out),
        "--format",
        "trc-nodes",
        "--out",
        s(&trc_path),
    ]);
    let trc = fs::read_to_string(&trc_path).unwrap();
    let header: Vec<&str> = trc.lines().nth(2).unwrap().split('\t').collect();
    assert_eq!(header[2], frames.to_string(), "TRC NumFrames");
    let markers: usize = spine.limbs.iter().map(|l| l.samples).sum();
    assert_eq!(
        header[3],
        markers.to_string(),
        "TRC: every Spine node a marker"
    );

    // A directory without a Spine is refused, naming it.
    let err = vocap_err(&["export", s(&session), "--format", "bvh"]);
    assert!(err.contains("has no spine.json"), "{err}");
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The biped's arms punch out and tuck into the torso (docs/FORMATS.md 4:
/// `visible: false` while tucked): the Spine through the real pipeline
/// keeps all 5 limbs, and a tucking arm is `observed` where the truth shows
/// it and interpolated (`observed: false`) where it is tucked.
#[test]
fn the_biped_keeps_its_tucking_arms_observed_only_when_extended() {
    // One animation cycle: each arm punches out twice and tucks twice.
    let fps = BIPED_FRAMES as f64 / CYCLE_S;
    let (spine, creature, poses) =
        synth_and_process(CreatureKind::Biped, 1.0, BIPED_FRAMES, fps, "320x240");
    let visible: Vec<Vec<bool>> = poses
        .iter()
        .map(|p| p.tips.iter().map(|t| t.visible).collect())
        .collect();
    let size = creature.rest_bounds().diagonal();
    let score = score_spine(&spine, &poses, size, Some(&visible));
    eprintln!("biped: {score:?}");
    assert_eq!(score.tip_limbs, 5, "K: head, two arms, two legs");
    assert_spine_targets(&score);
    // The tucking arms: observed exactly where extended, in most frames
    // (the frame an arm crosses the torso's surface may go either way).
    let arms: Vec<usize> = (0..poses[0].tips.len())
        .filter(|&t| poses.iter().any(|p| !p.tips[t].visible))
        .collect();
    assert_eq!(arms.len(), 2, "both arms tuck at some point");
    for &t in &arms {
        let k = score.mapping.iter().position(|&m| m == t).unwrap();
        let id = spine.tip_limbs()[k];
        let (mut agree, mut tucked, mut tucked_observed) = (0, 0, 0);
        for (i, p) in poses.iter().enumerate() {
            let observed = spine.poses[i].limbs[id].observed;
            agree += usize::from(observed == p.tips[t].visible);
            tucked += usize::from(!p.tips[t].visible);
            tucked_observed += usize::from(!p.tips[t].visible && observed);
        }
        eprintln!(
            "arm {t} (limb {id}): observed agrees in {agree}/{} frames; tucked in {tucked}, of which observed {tucked_observed}",
            poses.len()
        );
        assert!(tucked > 0 && tucked < poses.len());
        assert_eq!(
            tucked_observed, 0,
            "arm {t}: a tucked arm is never claimed seen"
        );
        assert!(
            agree as f64 >= BIPED_OBSERVED_AGREEMENT * poses.len() as f64,
            "arm {t}: observed agrees with the truth in {agree} of {} frames",
            poses.len()
        );
    }
}

/// Frames of the tarantula's CI check, at 15 fps (a third of its cycle:
/// every leg steps).
const TARANTULA_FRAMES: usize = 20;
/// The tarantula's scale in the CI check: at 3x (36 cm across, legs 12-15
/// mm thick) its legs are 2-2.5 pixels wide at 640x480 on the built-in
/// stage, as in the thesis' footage; at 1x they are under a pixel wide and
/// the carving loses its feet (the README's accuracy notes have both figures).
const TARANTULA_SCALE: f64 = 3.0;

/// The 11-limbed creature end to end, the case the thesis' permutation
/// matching could not integrate over time: every limb found and kept
/// apart, tips and nodes on the true limbs.
#[test]
fn the_tarantulas_eleven_limbs_keep_their_identity_through_the_pipeline() {
    let scale = TARANTULA_SCALE;
    let (spine, creature, poses) = synth_and_process(
        CreatureKind::Tarantula,
        scale,
        TARANTULA_FRAMES,
        15.0,
        "640x480",
    );
    let size = creature.rest_bounds().diagonal();
    let score = score_spine(&spine, &poses, size, None);
    eprintln!("tarantula x{scale}: {score:?}");
    assert_eq!(score.tip_limbs, 11, "K: eight legs, two palps, abdomen");
    assert_spine_targets(&score);
}

/// `vocap synth` of `kind` at `scale` (`frames` at `fps`, 20 cameras at
/// `size`) and `vocap process`: the Spine, the creature and its true pose
/// at each Spine frame.
fn synth_and_process(
    kind: CreatureKind,
    scale: f64,
    frames: usize,
    fps: f64,
    size: &str,
) -> (
    vocap::spine::Spine,
    Creature,
    Vec<vocap::source::synthetic::CreaturePose>,
) {
    let tmp = tempfile::tempdir().unwrap();
    let session = tmp.path().join(kind.name());
    let out = tmp.path().join("out");
    vocap_ok(&[
        "--quiet",
        "synth",
        "--creature",
        kind.name(),
        "--scale",
        &scale.to_string(),
        "--frames",
        &frames.to_string(),
        "--fps",
        &fps.to_string(),
        "--cameras",
        "20",
        "--size",
        size,
        "--out",
        s(&session),
    ]);
    vocap_ok(&["--quiet", "process", s(&session), "--out", s(&out)]);
    let spine = read_spine_json(&out.join("spine.json")).unwrap();
    let creature = Creature::new(kind, scale).unwrap();
    let poses = spine
        .frame_indices
        .iter()
        .map(|&f| creature.pose(f as f64 / fps))
        .collect();
    (spine, creature, poses)
}

/// The targets for a Spine against the truth: tip limbs that are
/// different body parts, identity on >= 99% of frames, mean tip error <=
/// 2% of the creature's size, nodes <= 0.2 limb radii from the true axes.
fn assert_spine_targets(score: &vocap::spine::synthetic::SpineScore) {
    assert!(
        score.distinct,
        "each limb is a different body part: {score:?}"
    );
    assert!(
        score.identity_consistency >= 0.99,
        "identity consistency {:.3}",
        score.identity_consistency
    );
    assert!(
        score.mean_tip_error <= 0.02,
        "mean tip error {:.2}% of size",
        100.0 * score.mean_tip_error
    );
    assert!(
        score.mean_axis_error <= 0.2,
        "Spine nodes {:.3} limb radii from the true axes",
        score.mean_axis_error
    );
}
