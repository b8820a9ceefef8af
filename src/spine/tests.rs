//! The Spine stage's claims, on skeletons made from the synthetic truth.

use super::synthetic::{TruthSkeletonOptions, score_spine, truth_skeleton};
use super::*;
use crate::source::synthetic::CreaturePose;
use crate::source::synthetic::creature::{Creature, CreatureKind};

const FPS: f64 = 30.0;

/// `frames` truth skeletons of `kind` at 30 fps, with the poses and which
/// true limbs each skeleton shows.
pub(super) fn sequence(
    kind: CreatureKind,
    frames: usize,
    options: &TruthSkeletonOptions,
) -> (Vec<Skeleton>, Vec<CreaturePose>, Vec<Vec<bool>>, f64) {
    let creature = Creature::new(kind, 1.0).unwrap();
    let size = creature.rest_bounds().diagonal();
    let mut skeletons = Vec::new();
    let mut poses = Vec::new();
    let mut emitted = Vec::new();
    for f in 0..frames {
        let pose = creature.pose(f as f64 / FPS);
        let t = truth_skeleton(&pose, f, options);
        skeletons.push(t.skeleton);
        emitted.push(t.emitted);
        poses.push(pose);
    }
    (skeletons, poses, emitted, size)
}

fn build(skeletons: &[Skeleton]) -> SpineOutput {
    build_spine(skeletons, FPS, "m", &SpineConfig::default()).unwrap()
}

fn check_creature(kind: CreatureKind, frames: usize, seed: u64) {
    let (skeletons, poses, emitted, size) =
        sequence(kind, frames, &TruthSkeletonOptions::noisy(seed));
    let out = build(&skeletons);
    let s = score_spine(&out.spine, &poses, size, Some(&emitted));
    let name = kind.name();
    assert_eq!(
        s.tip_limbs, s.true_tips,
        "{name}: K = {} of {} ({:?})",
        s.tip_limbs, s.true_tips, out.report
    );
    assert!(
        s.distinct,
        "{name}: two Spine limbs stand for one true limb: {:?}",
        s.mapping
    );
    assert!(
        s.identity_consistency >= 0.99,
        "{name}: identity consistency {:.3}",
        s.identity_consistency
    );
    assert!(
        s.mean_tip_error <= 0.02,
        "{name}: mean tip error {:.4} of the size",
        s.mean_tip_error
    );
    assert!(
        s.observed_agreement >= 0.97,
        "{name}: observed flags agree in {:.3}",
        s.observed_agreement
    );
}

#[test]
fn the_starfish_has_five_limbs_that_keep_their_identity() {
    check_creature(CreatureKind::Starfish, 90, 11);
}

#[test]
fn the_camel_has_five_limbs_and_the_hump_is_not_one() {
    check_creature(CreatureKind::Quadruped, 90, 12);
}

#[test]
fn the_camels_graph_is_two_junctions_joined_by_the_body() {
    let (skeletons, _, _, _) =
        sequence(CreatureKind::Quadruped, 30, &TruthSkeletonOptions::noisy(2));
    let spine = build(&skeletons).spine;
    // Five tip limbs and one limb between the junctions (the torso).
    assert_eq!(spine.limbs.len(), 6);
    let internal: Vec<usize> = (0..6).filter(|i| !spine.tip_limbs().contains(i)).collect();
    assert_eq!(internal.len(), 1);
    let body = internal[0];
    // It starts at the root junction; three limbs hang from its far end and
    // two more from the root.
    assert_eq!(spine.limbs[body].parent, None);
    let children = spine
        .limbs
        .iter()
        .filter(|l| l.parent == Some(body))
        .count();
    let roots = spine.limbs.iter().filter(|l| l.parent.is_none()).count();
    assert_eq!((children, roots), (3, 3));
}

#[test]
fn the_tarantula_keeps_all_eleven_limbs_apart() {
    check_creature(CreatureKind::Tarantula, 90, 13);
}

/// The carved tarantula's skeletons end at an ankle or a knee in about half
/// of its limbs and frames (the carving loses the 3 mm tarsi; measured with
/// examples/spine_diagnose.rs): each tip limb still keeps to one true limb,
/// the limb its tip lies on, in every frame.
#[test]
fn the_tarantulas_legs_keep_their_identity_when_the_carving_loses_their_feet() {
    let (skeletons, poses, emitted, size) = sequence(
        CreatureKind::Tarantula,
        90,
        &TruthSkeletonOptions::carved(15),
    );
    let out = build(&skeletons);
    let s = score_spine(&out.spine, &poses, size, Some(&emitted));
    assert_eq!(s.tip_limbs, 11, "{:?}", out.report);
    assert!(s.limb_distinct, "two Spine limbs on one true limb: {s:?}");
    assert!(
        s.limb_identity_consistency >= 0.99,
        "identity by the limb a tip lies on {:.3}: {s:?}",
        s.limb_identity_consistency
    );
}

#[test]
fn the_biped_has_five_limbs_with_each_arm_observed_only_where_extended() {
    // A whole cycle (4 s): each arm punches out and tucks twice.
    let options = TruthSkeletonOptions {
        drop: 0.0,
        ..TruthSkeletonOptions::noisy(14)
    };
    let (skeletons, poses, emitted, size) = sequence(CreatureKind::Biped, 120, &options);
    // The sequence really has tucked arms: 4 and 5 tips.
    let counts: std::collections::BTreeSet<usize> =
        poses.iter().map(|p| p.visible_tips()).collect();
    assert_eq!(counts.into_iter().collect::<Vec<_>>(), vec![4, 5]);
    let out = build(&skeletons);
    let s = score_spine(&out.spine, &poses, size, Some(&emitted));
    assert_eq!(s.tip_limbs, 5, "{:?}", out.report);
    assert!(s.distinct && s.identity_consistency >= 0.99, "{s:?}");
    assert!(s.mean_tip_error <= 0.02, "{s:?}");
    // Each arm: observed exactly where it is visible, interpolated where tucked.
    let tip_limbs = out.spine.tip_limbs();
    for arm in [1, 2] {
        let j = s.mapping.iter().position(|&t| t == arm).unwrap();
        let id = tip_limbs[j];
        let mut tucked = 0;
        for (k, pose) in poses.iter().enumerate() {
            let visible = pose.tips[arm].visible;
            tucked += usize::from(!visible);
            assert_eq!(
                out.spine.poses[k].limbs[id].observed, visible,
                "arm {arm} frame {k}: observed must follow visibility"
            );
        }
        assert!(tucked > 10, "arm {arm} tucked in only {tucked} frames");
    }
}

#[test]
fn the_spine_serializes_as_formats_md_section_3() {
    let (skeletons, _, _, _) =
        sequence(CreatureKind::Starfish, 4, &TruthSkeletonOptions::default());
    let out = build(&skeletons);
    let text = serde_json::to_string(&out.spine).unwrap();
    assert!(text.starts_with(r#"{"format":"vocap.spine/1","units":"m","fps":30.0,"frame_indices":[0,1,2,3],"tip_counts":[5,5,5,5],"limbs":[{"id":0,"parent":null,"samples":15},"#), "{}", &text[..200]);
    assert!(text.contains(r#"],"poses":[{"frame":0,"limbs":[{"id":0,"observed":true,"nodes":[["#));
    let json = serde_json::to_value(&out.spine).unwrap();
    assert_eq!(json["format"], "vocap.spine/1");
    assert_eq!(json["frame_indices"], serde_json::json!([0, 1, 2, 3]));
    assert_eq!(json["tip_counts"], serde_json::json!([5, 5, 5, 5]));
    // The starfish: five arms from one junction, all with parent null.
    let limbs = json["limbs"].as_array().unwrap();
    assert_eq!(limbs.len(), 5);
    for (i, l) in limbs.iter().enumerate() {
        assert_eq!(l["id"], i);
        assert!(l["parent"].is_null() && l.as_object().unwrap().contains_key("parent"));
        assert_eq!(l["samples"], 15);
    }
    let limb = &json["poses"][0]["limbs"][0];
    assert_eq!(limb["nodes"].as_array().unwrap().len(), 15);
    assert_eq!(limb["frames"][0].as_array().unwrap().len(), 3);
    // Written and read back unchanged.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("spine.json");
    write_spine_json(&path, &out.spine).unwrap();
    assert_eq!(read_spine_json(&path).unwrap(), out.spine);
}

#[test]
fn a_malformed_spine_json_is_refused_naming_the_file_and_field() {
    let (skeletons, _, _, _) =
        sequence(CreatureKind::Starfish, 2, &TruthSkeletonOptions::default());
    let spine = build(&skeletons).spine;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("spine.json");
    let mut bad = spine.clone();
    bad.format = "vocap.spine/9".into();
    write_spine_json(&path, &bad).unwrap();
    let e = read_spine_json(&path).unwrap_err().to_string();
    assert!(e.contains("spine.json") && e.contains("`format`"), "{e}");
    let mut bad = spine.clone();
    bad.poses[1].limbs[3].nodes.pop();
    write_spine_json(&path, &bad).unwrap();
    let e = read_spine_json(&path).unwrap_err().to_string();
    assert!(
        e.contains("poses[1].limbs[3].nodes") && e.contains("14 nodes"),
        "{e}"
    );
    let text = serde_json::to_string(&spine)
        .unwrap()
        .replace("\"observed\":true", "\"observed\":3");
    std::fs::write(&path, text).unwrap();
    let e = read_spine_json(&path).unwrap_err().to_string();
    assert!(e.contains("observed"), "{e}");
}

#[test]
fn node_frames_point_distally_along_every_limb() {
    let (skeletons, _, _, _) =
        sequence(CreatureKind::Quadruped, 10, &TruthSkeletonOptions::noisy(3));
    let spine = build(&skeletons).spine;
    for pose in &spine.poses {
        for lp in &pose.limbs {
            let frames = lp.frames.as_ref().unwrap();
            let n = lp.nodes.len();
            let chord = Vector3::from(lp.nodes[n - 1]) - Vector3::from(lp.nodes[0]);
            let mean_axis: Vector3 = frames.iter().map(|f| Vector3::from(f[2])).sum();
            assert!(
                mean_axis.dot(&chord) > 0.0,
                "limb {} axis points proximally",
                lp.id
            );
        }
    }
}

use crate::geometry::Vector3;

// ---- bad input -------------------------------------------------------------

#[test]
fn no_skeletons_and_no_tips_are_clear_errors() {
    assert_eq!(
        build_spine(&[], FPS, "m", &SpineConfig::default()).unwrap_err(),
        SpineError::NoFrames
    );
    let (mut skeletons, _, _, _) =
        sequence(CreatureKind::Starfish, 3, &TruthSkeletonOptions::default());
    for s in &mut skeletons {
        s.tips.clear();
    }
    let e = build_spine(&skeletons, FPS, "m", &SpineConfig::default()).unwrap_err();
    assert_eq!(e, SpineError::NoTips { frames: 3 });
    assert!(
        e.to_string()
            .contains("none of the 3 skeleton(s) has a limb tip")
    );
}

#[test]
fn a_single_frame_gives_a_one_pose_spine() {
    let (skeletons, _, _, _) =
        sequence(CreatureKind::Tarantula, 1, &TruthSkeletonOptions::noisy(5));
    let out = build(&skeletons);
    assert_eq!(out.spine.poses.len(), 1);
    assert_eq!(out.spine.tip_limbs().len(), skeletons[0].tips.len());
    assert!(out.spine.poses[0].limbs.iter().all(|l| l.observed));
}

#[test]
fn a_frame_with_no_tips_is_interpolated_and_one_with_thirty_does_not_derail_tracking() {
    let (mut skeletons, poses, mut emitted, size) =
        sequence(CreatureKind::Starfish, 60, &TruthSkeletonOptions::default());
    skeletons[20].tips.clear();
    emitted[20] = vec![false; 5];
    // Frame 40: 25 spurious tips on short branches around the body.
    let s = &mut skeletons[40];
    s.info.clear();
    let centre = s.nodes[0];
    for i in 0..25 {
        let a = i as f64 * 0.7;
        let base = s.nodes.len() as u32;
        s.nodes.push([
            centre[0] + 0.03 * a.cos(),
            centre[1] + 0.03 * a.sin(),
            centre[2] + 0.05,
        ]);
        s.edges.push([0, base]);
        s.tips.push(base);
    }
    assert_eq!(skeletons[40].tips.len(), 30);
    let out = build(&skeletons);
    assert_eq!(out.spine.tip_counts[20], 0);
    assert_eq!(out.spine.tip_counts[40], 30);
    assert!(out.spine.poses[20].limbs.iter().all(|l| !l.observed));
    let sc = score_spine(&out.spine, &poses, size, Some(&emitted));
    assert_eq!(sc.tip_limbs, 5, "{:?}", out.report);
    assert!(
        sc.identity_consistency >= 0.99 && sc.mean_tip_error <= 0.02,
        "{sc:?}"
    );
    // The 25 extra tips are culled.
    assert_eq!(out.tip_limbs[40].iter().filter(|l| l.is_some()).count(), 5);
}

#[test]
fn a_tie_in_the_mode_is_broken_toward_more_limbs_and_reported() {
    // 20 frames of 5 tips, 20 of 4 (arm 2 dropped): tied.
    let (mut skeletons, poses, _, _) =
        sequence(CreatureKind::Starfish, 40, &TruthSkeletonOptions::default());
    for (k, s) in skeletons.iter_mut().enumerate().skip(20) {
        let pose = &poses[k];
        let mut p = pose.clone();
        p.tips[2].visible = false;
        *s = truth_skeleton(&p, k, &TruthSkeletonOptions::default()).skeleton;
    }
    let out = build(&skeletons);
    assert_eq!(out.report.mode, 5);
    assert_eq!(out.report.mode_ties, vec![4]);
    assert!(out.report.warnings.iter().any(|w| w.contains("tied")));
    assert_eq!(out.spine.tip_limbs().len(), 5);
}

#[test]
fn frames_without_a_skeleton_are_gaps_in_frame_indices() {
    let (skeletons, poses, emitted, size) =
        sequence(CreatureKind::Quadruped, 60, &TruthSkeletonOptions::noisy(8));
    // Frames 10..=14 and 30 produced no mesh: absent from the input.
    let keep: Vec<usize> = (0..60)
        .filter(|&k| !(10..=14).contains(&k) && k != 30)
        .collect();
    let sk: Vec<Skeleton> = keep.iter().map(|&k| skeletons[k].clone()).collect();
    let po: Vec<CreaturePose> = keep.iter().map(|&k| poses[k].clone()).collect();
    let em: Vec<Vec<bool>> = keep.iter().map(|&k| emitted[k].clone()).collect();
    let out = build(&sk);
    assert_eq!(out.spine.frame_indices, keep);
    let sc = score_spine(&out.spine, &po, size, Some(&em));
    assert_eq!(sc.tip_limbs, 5);
    assert!(sc.identity_consistency >= 0.99, "{sc:?}");
}

#[test]
fn out_of_order_frames_bad_fps_and_bad_settings_are_refused() {
    let (mut skeletons, _, _, _) =
        sequence(CreatureKind::Starfish, 3, &TruthSkeletonOptions::default());
    skeletons[2].frame = 1;
    let e = build(&skeletons[..2]).spine.frame_indices;
    assert_eq!(e, vec![0, 1]);
    let e = build_spine(&skeletons, FPS, "m", &SpineConfig::default()).unwrap_err();
    assert_eq!(
        e,
        SpineError::FrameOrder {
            position: 2,
            frame: 1,
            previous: 1
        }
    );
    let e = build_spine(&skeletons[..1], 0.0, "m", &SpineConfig::default()).unwrap_err();
    assert_eq!(e, SpineError::BadFps(0.0));
    let config = SpineConfig {
        samples: 1,
        ..SpineConfig::default()
    };
    let e = SpineBuilder::new(config).unwrap_err().to_string();
    assert!(e.contains("`samples` = 1"), "{e}");
    let e: Result<SpineConfig, _> = toml::from_str("samples = 15\ngates = 0.2\n");
    assert!(e.unwrap_err().to_string().contains("gates"));
}

#[test]
fn frames_over_max_tips_are_skipped_with_a_warning() {
    let (mut skeletons, _, _, _) =
        sequence(CreatureKind::Starfish, 20, &TruthSkeletonOptions::default());
    let config = SpineConfig {
        max_tips: 4,
        ..SpineConfig::default()
    };
    // Every frame has 5 tips: nothing to match.
    let e = build_spine(&skeletons, FPS, "m", &config).unwrap_err();
    assert!(
        matches!(e, SpineError::NoConsistentLimb { skipped: 20, .. }),
        "{e}"
    );
    // One frame with too many tips among normal ones: skipped, interpolated.
    let config = SpineConfig {
        max_tips: 6,
        ..SpineConfig::default()
    };
    let s = &mut skeletons[7];
    s.info.clear();
    for i in 0..3 {
        let base = s.nodes.len() as u32;
        s.nodes.push([0.01 * i as f64, 0.0, 0.3]);
        s.edges.push([0, base]);
        s.tips.push(base);
    }
    let out = build_spine(&skeletons, FPS, "m", &config).unwrap();
    assert_eq!(out.report.skipped_frames, vec![7]);
    assert!(out.spine.poses[7].limbs.iter().all(|l| !l.observed));
    assert_eq!(out.spine.tip_limbs().len(), 5);
}

#[test]
fn the_result_does_not_depend_on_node_or_tip_order() {
    let plain = TruthSkeletonOptions {
        noise: 0.05,
        ..TruthSkeletonOptions::default()
    };
    let shuffled = TruthSkeletonOptions {
        shuffle: true,
        ..plain
    };
    let (a, _, _, _) = sequence(CreatureKind::Quadruped, 30, &plain);
    let (b, _, _, _) = sequence(CreatureKind::Quadruped, 30, &shuffled);
    let (sa, sb) = (build(&a).spine, build(&b).spine);
    assert_eq!(sa.limbs, sb.limbs);
    // Same limbs (up to the id order of tip labels), same nodes.
    for (pa, pb) in sa.poses.iter().zip(&sb.poses) {
        for la in &pa.limbs {
            let close = pb.limbs.iter().any(|lb| {
                la.nodes
                    .iter()
                    .zip(&lb.nodes)
                    .all(|(p, q)| (Vector3::from(*p) - Vector3::from(*q)).norm() < 1e-9)
            });
            assert!(close, "limb {} of frame {} differs", la.id, pa.frame);
        }
    }
}
