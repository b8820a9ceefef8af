//! The articulated skeleton's claims: a limb that bends at one joint gets
//! two bones meeting there, of the true lengths; a stiff limb stays one
//! bone; an unobserved limb is interpolated and marked; a malformed file
//! is refused naming the field.

use super::*;
use crate::spine::{LimbPose, SPINE_FORMAT, SpineLimb, SpinePose};
use nalgebra::Rotation3;

/// A Spine of three limbs from a root junction at (0, 0, 1): limb 0 is a
/// two-bone arm (0.6 + 0.4) that swings at the junction (about y) and
/// bends at its knee (about z), limb 1 is straight (one bone of 0.8),
/// limb 2 is a straight stub; limbs 1 and 2 hold the body frame, and the
/// whole creature turns slowly about z. 15 nodes per limb, by arc length.
fn spine(frames: usize) -> Spine {
    let n = 15;
    let root = Point3::new(0.0, 0.0, 1.0);
    let poses = (0..frames)
        .map(|t| {
            let turn = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.01 * t as f64);
            let bend = 0.8 * (t as f64 * 0.3).sin();
            let hinge = Rotation3::from_axis_angle(&Vector3::z_axis(), bend);
            let shoulder =
                Rotation3::from_axis_angle(&Vector3::y_axis(), 0.5 * (t as f64 * 0.17).cos());
            let chain = |dir: Vector3, knee: Option<(f64, Rotation3<f64>)>, len: f64| {
                (0..n)
                    .map(|i| {
                        let s = len * i as f64 / (n - 1) as f64;
                        let local = match knee {
                            Some((at, r)) if s > at => dir * at + r * (dir * (s - at)),
                            _ => dir * s,
                        };
                        (root + turn * local).coords.into()
                    })
                    .collect::<Vec<[f64; 3]>>()
            };
            let limbs = vec![
                chain(shoulder * Vector3::x(), Some((0.6, shoulder * hinge)), 1.0)
                    .into_iter()
                    .collect(),
                chain(-Vector3::x(), None, 0.8),
                chain(Vector3::y(), None, 0.5),
            ];
            SpinePose {
                frame: t,
                limbs: limbs
                    .into_iter()
                    .enumerate()
                    .map(|(id, nodes)| LimbPose {
                        id,
                        observed: !(id == 1 && (10..14).contains(&t)),
                        nodes,
                        frames: None,
                    })
                    .collect(),
            }
        })
        .collect();
    Spine {
        format: SPINE_FORMAT.into(),
        units: "m".into(),
        fps: 30.0,
        frame_indices: (0..frames).collect(),
        tip_counts: vec![3; frames],
        limbs: (0..3)
            .map(|id| SpineLimb {
                id,
                parent: None,
                samples: n,
            })
            .collect(),
        poses,
    }
}

fn bones_of(art: &Articulated, limb: usize) -> Vec<&ArticulatedBone> {
    art.bones.iter().filter(|b| b.limb == Some(limb)).collect()
}

#[test]
fn a_limb_bending_at_one_joint_gets_two_bones_of_the_true_lengths() {
    // (the knee bends about the swinging arm's own z: a hinge in the upper
    // arm's frame, but the swing-only frames of a line do not say so, so
    // only the positions are checked)
    let out = articulate(&spine(40), &ArticulateConfig::default()).unwrap();
    let art = &out.articulated;
    let arm = bones_of(art, 0);
    assert_eq!(arm.len(), 2, "{arm:#?}");
    // The shoulder is at the root junction; the knee 0.6 from it.
    assert!((Vector3::from(arm[0].head) - Vector3::new(0.0, 0.0, 1.0)).norm() < 0.02);
    assert_eq!(arm[0].parent, Some(0), "the arm hangs from the root");
    assert!((arm[0].length - 0.6).abs() < 0.01, "{}", arm[0].length);
    assert!((arm[1].length - 0.4).abs() < 0.01, "{}", arm[1].length);
    // The knee follows the truth in every frame, and the fit is tight.
    for k in 0..art.frames.len() {
        let pose = art.world_pose(k);
        let b = art
            .bones
            .iter()
            .position(|b| b.name == arm[1].name)
            .unwrap();
        let turn = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.01 * k as f64);
        let shoulder =
            Rotation3::from_axis_angle(&Vector3::y_axis(), 0.5 * (k as f64 * 0.17).cos());
        let knee = Point3::new(0.0, 0.0, 1.0) + turn * shoulder * Vector3::new(0.6, 0.0, 0.0);
        assert!((pose[b].head - knee).norm() < 0.01, "frame {k}");
        assert!(
            art.frames[k].residual < 0.01,
            "frame {k}: {}",
            art.frames[k].residual
        );
    }
}

#[test]
fn a_straight_limb_stays_one_bone_and_an_unobserved_one_is_marked() {
    let art = articulate(&spine(40), &ArticulateConfig::default())
        .unwrap()
        .articulated;
    let leg = bones_of(&art, 1);
    assert_eq!(leg.len(), 1);
    assert!((leg[0].length - 0.8).abs() < 0.01, "{}", leg[0].length);
    for (t, f) in art.frames.iter().enumerate() {
        assert_eq!(f.observed[1], !(10..14).contains(&t), "frame {t}");
        for q in &f.rotations {
            let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
            assert!((norm - 1.0).abs() < 1e-9);
        }
    }
}

#[test]
fn the_file_round_trips_and_a_malformed_one_names_its_field() {
    let art = articulate(&spine(20), &ArticulateConfig::default())
        .unwrap()
        .articulated;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("articulated.json");
    write_articulated_json(&path, &art).unwrap();
    let back = read_articulated_json(&path).unwrap();
    assert_eq!(back.bones, art.bones);
    assert_eq!(back.frames.len(), art.frames.len());
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replacen("\"parent\": null", "\"parent\": 7", 1)).unwrap();
    let err = read_articulated_json(&path).unwrap_err().to_string();
    assert!(
        err.contains("articulated.json") && err.contains("bones[0].parent"),
        "{err}"
    );
    std::fs::write(&path, "{\"format\": 1}").unwrap();
    let err = read_articulated_json(&path).unwrap_err().to_string();
    assert!(err.contains("format"), "{err}");
}

#[test]
fn bad_input_is_refused_not_panicked_on() {
    let mut s = spine(10);
    s.limbs[0].parent = Some(1);
    s.limbs[1].parent = Some(0);
    let err = articulate(&s, &ArticulateConfig::default()).unwrap_err();
    assert!(err.to_string().contains("cycle"), "{err}");
    let mut empty = spine(10);
    empty.poses.clear();
    empty.frame_indices.clear();
    empty.tip_counts.clear();
    assert!(matches!(
        articulate(&empty, &ArticulateConfig::default()),
        Err(ArticulateError::Empty { .. })
    ));
    let bad = ArticulateConfig {
        joint_penalty: -1.0,
        ..Default::default()
    };
    assert!(matches!(
        articulate(&spine(10), &bad),
        Err(ArticulateError::Config {
            key: "joint_penalty",
            ..
        })
    ));
}
