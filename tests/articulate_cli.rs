//! The articulated skeleton through the real CLI: `vocap synth` + `vocap
//! process` write `articulated.json` (docs/FORMATS.md 3) whose joints,
//! bone lengths and end effectors are checked against the synthetic
//! creature's true capsule chains (`vocap::articulate::evaluate`); `vocap
//! articulate` refits it with other settings; bad input is refused with
//! an error naming the file.

mod common;

use common::{s, vocap_err, vocap_ok};
use vocap::articulate::evaluate::score_articulation;
use vocap::articulate::read_articulated_json;
use vocap::source::synthetic::creature::{Creature, CreatureKind};

/// Frames of the CI session: one 4 s cycle of the starfish's curling and waving.
const FRAMES: usize = 24;

#[test]
fn process_writes_an_articulated_skeleton_that_matches_the_true_joints() {
    let tmp = tempfile::tempdir().unwrap();
    let session = tmp.path().join("starfish");
    let out = tmp.path().join("out");
    let fps = FRAMES as f64 / 4.0;
    vocap_ok(&[
        "--quiet",
        "synth",
        "--creature",
        "starfish",
        "--frames",
        &FRAMES.to_string(),
        "--fps",
        &fps.to_string(),
        "--cameras",
        "20",
        "--size",
        "320x240",
        "--out",
        s(&session),
    ]);
    let stdout = vocap_ok(&["process", s(&session), "--out", s(&out)]);
    assert!(stdout.contains("articulated "), "{stdout}");
    let art = read_articulated_json(&out.join("articulated.json")).unwrap();
    assert_eq!(art.frames.len(), FRAMES);
    let creature = Creature::new(CreatureKind::Starfish, 1.0).unwrap();
    let truth: Vec<_> = art
        .frames
        .iter()
        .map(|f| creature.pose(f.frame as f64 / fps))
        .collect();
    let size = creature.rest_bounds().diagonal();
    let score = score_articulation(&art, &truth, size);
    eprintln!("{score:#?}");
    // Regression guards at the level this small, low-resolution session
    // reaches (docs/ACCURACY.md has the full-size figures and the targets,
    // which are not all met yet).
    assert!(
        score.recall >= 0.5,
        "joints found {} of {}",
        score.found,
        score.true_joints
    );
    assert!(score.precision >= 0.5, "precision {}", score.precision);
    assert!(
        score.centre_error <= 0.6,
        "joint centres {} radii off",
        score.centre_error
    );
    assert!(
        score.bones_compared >= 5,
        "{} bone lengths compared",
        score.bones_compared
    );
    assert!(
        score.length_error <= 0.25,
        "bone lengths {:.1}% off",
        100.0 * score.length_error
    );
    assert!(
        score.end_effector_error <= 0.03,
        "end effectors {:.2}% of the size off",
        100.0 * score.end_effector_error
    );
    // Constant lengths by construction: every frame's bones keep them.
    for k in 0..art.frames.len() {
        for (b, p) in art.world_pose(k).iter().enumerate() {
            assert!(((p.tail - p.head).norm() - art.bones[b].length).abs() < 1e-9);
        }
    }

    // Refit with a prohibitive joint penalty: one bone per limb of G.
    let refit = vocap_ok(&["articulate", s(&out), "--joint-penalty", "1e9"]);
    assert!(refit.contains("articulated.json"), "{refit}");
    let stiff = read_articulated_json(&out.join("articulated.json")).unwrap();
    assert!(stiff.bones.len() < art.bones.len());
    for l in 0..stiff.frames[0].observed.len() {
        let bones = stiff.bones.iter().filter(|b| b.limb == Some(l)).count();
        assert!(bones <= 1, "limb {l}: {bones} bones");
    }
    let err = vocap_err(&["articulate", s(&out), "--min-bone-length", "2"]);
    assert!(err.contains("min_bone_length"), "{err}");
}

#[test]
fn a_missing_or_malformed_spine_is_refused_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let err = vocap_err(&["articulate", s(tmp.path())]);
    assert!(err.contains("has no spine.json"), "{err}");
    std::fs::write(
        tmp.path().join("spine.json"),
        "{\"format\": \"vocap.spine/1\"",
    )
    .unwrap();
    let err = vocap_err(&["articulate", s(tmp.path())]);
    assert!(err.contains("spine.json"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    std::fs::write(tmp.path().join("articulated.json"), "[1, 2]").unwrap();
    let err = vocap_err(&["export", s(tmp.path()), "--format", "bvh"]);
    assert!(err.contains("articulated.json"), "{err}");
}
