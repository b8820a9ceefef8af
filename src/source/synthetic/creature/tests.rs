//! Claims about the creatures. Every animation loops with the cycle
//! [`CYCLE_S`] (checked below), so the claims checked densely over one
//! cycle hold at every time, whatever the frame rate or length of a
//! recording.

use super::kinematics::CYCLE_S;
use super::measure::{body_distance, default_voxel, fairness, pose_bounds, tip_protrusion};
use super::*;
use crate::geometry::Point3;
use rayon::prelude::*;

/// Frames per second of the default recording (`vocap synth`).
const FPS: f64 = 30.0;
/// Samples per second of the dense checks over one cycle: every frame of a
/// recording at 30 or 60 fps (or any divisor) is one of them.
const DENSE_RATE: f64 = 60.0;

/// The capture volume of the twenty-camera stage, metres.
fn capture_volume() -> Aabb {
    Aabb::new([-0.375, -0.375, 0.0], [0.375, 0.375, 0.75])
}

fn creature(kind: CreatureKind, scale: f64) -> Creature {
    Creature::new(kind, scale).expect("valid scale")
}

/// One animation cycle at `rate` samples per second, from time 0.
fn cycle_at(c: &Creature, rate: f64) -> Vec<CreaturePose> {
    let count = (CYCLE_S * rate).round() as usize;
    (0..count).map(|i| c.pose(i as f64 / rate)).collect()
}

/// The frames of one cycle of a 30 fps recording.
fn frames(c: &Creature) -> Vec<CreaturePose> {
    cycle_at(c, FPS)
}

/// One cycle sampled densely (every 1/60 s), followed by the frames of
/// one cycle at 25 and 24 fps (rates whose frames fall between those).
fn dense(c: &Creature) -> Vec<CreaturePose> {
    let mut poses = cycle_at(c, DENSE_RATE);
    poses.extend(cycle_at(c, 25.0));
    poses.extend(cycle_at(c, 24.0));
    poses
}

#[test]
#[ignore = "diagnostic: prints the fairness figures of every creature"]
fn print_fairness_figures() {
    for kind in CreatureKind::ALL {
        let started = std::time::Instant::now();
        let c = creature(kind, 1.0);
        let poses = dense(&c);
        let reports: Vec<_> = poses.par_iter().map(fairness).collect();
        let mut worst_gap = (f64::INFINITY, None);
        let mut clearance = (f64::INFINITY, None);
        let mut counts = std::collections::BTreeMap::new();
        let mut max_step: f64 = 0.0;
        let mut min_z = f64::INFINITY;
        let mut hidden_max_protrusion: f64 = f64::NEG_INFINITY;
        let mut visible_min_protrusion = f64::INFINITY;
        for (f, (pose, fair)) in poses.iter().zip(&reports).enumerate() {
            if fair.gap_voxels() < worst_gap.0 {
                worst_gap = (fair.gap_voxels(), Some((f, fair.closest.clone())));
            }
            if fair.limb_clearance / fair.voxel < clearance.0 {
                clearance = (
                    fair.limb_clearance / fair.voxel,
                    Some((f, fair.tightest.clone())),
                );
            }
            *counts.entry(pose.visible_tips()).or_insert(0) += 1;
            min_z = min_z.min(pose_bounds(pose).min[2]);
            let v = default_voxel(pose);
            for (k, tip) in pose.tips.iter().enumerate() {
                let p = tip_protrusion(&pose.bones, k).unwrap() / v;
                if tip.visible {
                    visible_min_protrusion = visible_min_protrusion.min(p);
                } else {
                    // Farthest any surface point of this limb reaches out.
                    let reach = pose
                        .bones
                        .iter()
                        .filter(|b| b.limb == Some(k))
                        .flat_map(|b| b.capsule.surface_samples(v))
                        .map(|q| body_distance(&pose.bones, &q))
                        .fold(f64::NEG_INFINITY, f64::max);
                    hidden_max_protrusion = hidden_max_protrusion.max(reach / v);
                }
            }
        }
        let frames = frames(&c);
        for f in 1..frames.len() {
            for (a, b) in frames[f - 1].tips.iter().zip(&frames[f].tips) {
                max_step = max_step.max((a.position - b.position).norm());
            }
        }
        let rest = c.rest_bounds();
        println!(
            "{kind} ({} poses, {:.1} s): gap {:.2} vox at {:?}; clearance {:.2} vox at {:?}; tips {counts:?}; \
             max tip step {:.4} m ({:.3} of diag); min z {min_z:.4}; rest {:?} size {:?}; \
             visible min protrusion {visible_min_protrusion:.1} vox; hidden limb reach {hidden_max_protrusion:.2} vox",
            poses.len(),
            started.elapsed().as_secs_f64(),
            worst_gap.0,
            worst_gap.1,
            clearance.0,
            clearance.1,
            max_step,
            max_step / rest.diagonal(),
            rest,
            rest.size()
        );
    }
}

/// The creatures every claim is checked on, each at scale 1 (a scale
/// enlarges the voxel with the pose, so every claim in voxels carries
/// over: see `scale_enlarges_the_creature_about_its_centre_on_the_floor`).
fn checked_creatures() -> Vec<Creature> {
    CreatureKind::ALL
        .iter()
        .map(|k| creature(*k, 1.0))
        .collect()
}

/// The largest body distance over a limb's surface: how far it reaches out.
fn limb_reach(pose: &CreaturePose, limb: usize, spacing: f64) -> f64 {
    pose.bones
        .iter()
        .filter(|b| b.limb == Some(limb))
        .flat_map(|b| b.capsule.surface_samples(spacing))
        .map(|q| body_distance(&pose.bones, &q))
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn limbs_never_interpenetrate_and_keep_two_voxels_apart_outside_the_body() {
    for c in checked_creatures() {
        let poses = dense(&c);
        let reports: Vec<_> = poses.par_iter().map(fairness).collect();
        for (f, r) in reports.iter().enumerate() {
            assert!(
                r.limb_clearance > 0.0,
                "{} pose {f}: bones {:?} interpenetrate ({:.2} voxels)",
                c.kind(),
                r.tightest,
                r.limb_clearance / r.voxel
            );
            assert!(
                r.gap_voxels() >= 2.0,
                "{} pose {f}: outside the body, bones {:?} are only {:.2} voxels apart",
                c.kind(),
                r.closest,
                r.gap_voxels()
            );
        }
    }
}

#[test]
fn every_creature_loops_with_the_common_cycle() {
    // Times before the start (frames with the subject absent), inside the
    // first cycle and far beyond it: one and many cycles later, the same
    // pose, and the dense checks of one cycle cover them all.
    for c in checked_creatures() {
        for t in [-5.55, -0.2, 0.0, 0.731, 2.0, 3.99, 97.3, 1234.5678] {
            let p = c.pose(t);
            for later in [CYCLE_S, 3.0 * CYCLE_S, -CYCLE_S] {
                let q = c.pose(t + later);
                for (a, b) in p.bones.iter().zip(&q.bones) {
                    assert!(
                        (a.capsule.a - b.capsule.a).norm() < 1e-9
                            && (a.capsule.b - b.capsule.b).norm() < 1e-9,
                        "{} bone {} differs at {t} s and {} s",
                        c.kind(),
                        a.name,
                        t + later
                    );
                }
                assert_eq!(
                    p.tips.iter().map(|t| t.visible).collect::<Vec<_>>(),
                    q.tips.iter().map(|t| t.visible).collect::<Vec<_>>()
                );
            }
        }
    }
}

#[test]
fn widening_the_legs_or_shrinking_the_disc_breaks_the_gap_rule() {
    // The rule is tight enough to notice: tarantula legs 1.5 times thicker
    // collide, and a starfish disc at half its radius bares the arm roots.
    let breaks = |pose: &CreaturePose| {
        let r = fairness(pose);
        r.limb_clearance <= 0.0 || r.gap_voxels() < 2.0
    };
    let tarantula = creature(CreatureKind::Tarantula, 1.0);
    let starfish = creature(CreatureKind::Starfish, 1.0);
    for t in [0.0, 0.5, 1.7] {
        let mut wide = tarantula.pose(t);
        assert!(!breaks(&wide));
        for bone in wide.bones.iter_mut().filter(|b| b.name.starts_with("leg_")) {
            bone.capsule.radius_a *= 1.5;
            bone.capsule.radius_b *= 1.5;
        }
        assert!(breaks(&wide), "t = {t}: widened legs still pass");
        let mut shrunk = starfish.pose(t);
        assert!(!breaks(&shrunk));
        for bone in shrunk.bones.iter_mut().filter(|b| b.limb.is_none()) {
            bone.capsule.radius_a *= 0.5;
            bone.capsule.radius_b *= 0.5;
        }
        assert!(breaks(&shrunk), "t = {t}: a shrunken disc still passes");
    }
}

#[test]
fn tucked_tips_lie_at_the_body_surface_and_visible_tips_protrude() {
    for c in checked_creatures() {
        let poses = dense(&c);
        for (f, pose) in poses.iter().enumerate() {
            let v = default_voxel(pose);
            for (k, tip) in pose.tips.iter().enumerate() {
                let d = body_distance(&pose.bones, &tip.position);
                let protrusion = tip_protrusion(&pose.bones, k).expect("every limb has a bone");
                if tip.visible {
                    assert!(
                        d >= 0.0 && protrusion >= 2.0 * v,
                        "{} pose {f}: visible {} does not protrude",
                        c.kind(),
                        tip.name
                    );
                } else {
                    assert!(
                        d <= v,
                        "{} pose {f}: tucked {} is {:.2} voxels out",
                        c.kind(),
                        tip.name,
                        d / v
                    );
                }
            }
        }
        if c.kind() != CreatureKind::Biped {
            assert!(
                poses.iter().all(|p| p.tips.iter().all(|t| t.visible)),
                "{}: a tip hides",
                c.kind()
            );
        }
    }
    // The biped's arms: each hides and shows; when most deeply tucked the
    // whole arm lies within a voxel of the torso; punched out it protrudes
    // by more than ten voxels.
    let biped = creature(CreatureKind::Biped, 1.0);
    let poses = dense(&biped);
    for k in [1, 2] {
        assert!(
            poses.iter().any(|p| !p.tips[k].visible) && poses.iter().any(|p| p.tips[k].visible)
        );
        let protrusion = |p: &CreaturePose| tip_protrusion(&p.bones, k).unwrap() / default_voxel(p);
        let deepest = poses
            .iter()
            .min_by(|a, b| protrusion(a).total_cmp(&protrusion(b)))
            .unwrap();
        let v = default_voxel(deepest);
        assert!(
            limb_reach(deepest, k, v / 2.0) <= v,
            "a tucked arm shows in a silhouette"
        );
        assert!(
            poses
                .iter()
                .map(protrusion)
                .fold(f64::NEG_INFINITY, f64::max)
                > 10.0
        );
    }
}

#[test]
fn each_creature_has_its_number_of_tips() {
    let expected = [
        (CreatureKind::Starfish, 5),
        (CreatureKind::Quadruped, 5),
        (CreatureKind::Biped, 5),
        (CreatureKind::Tarantula, 11),
    ];
    for (kind, count) in expected {
        let c = creature(kind, 1.0);
        assert_eq!(c.tip_names().len(), count);
        let mut visible = std::collections::BTreeSet::new();
        for pose in dense(&c) {
            assert_eq!(pose.tips.len(), count);
            let names: Vec<_> = pose.tips.iter().map(|t| t.name.clone()).collect();
            assert_eq!(names, c.tip_names(), "{kind}: tips keep their order");
            visible.insert(pose.visible_tips());
        }
        let visible: Vec<_> = visible.into_iter().collect();
        if kind == CreatureKind::Biped {
            assert_eq!(visible, vec![4, 5], "the biped shows 4 or 5 tips, both");
        } else {
            assert_eq!(visible, vec![count], "{kind}: every tip visible");
        }
    }
}

#[test]
fn every_bone_and_tip_stays_inside_the_capture_volume() {
    let volume = capture_volume();
    for c in checked_creatures() {
        for (f, pose) in dense(&c).iter().enumerate() {
            let b = pose_bounds(pose);
            assert!(
                volume.inflated(1e-12).contains(&Point3::from(b.min))
                    && volume.inflated(1e-12).contains(&Point3::from(b.max)),
                "{} pose {f}: bones leave the volume: {b:?}",
                c.kind()
            );
            assert!(pose.tips.iter().all(|t| volume.contains(&t.position)));
        }
    }
}

#[test]
fn animation_is_continuous_and_moves_every_tip() {
    for c in checked_creatures() {
        let size = c.rest_bounds().diagonal();
        let poses = frames(&c);
        for f in 1..poses.len() {
            for (a, b) in poses[f - 1].tips.iter().zip(&poses[f].tips) {
                let step = (a.position - b.position).norm();
                assert!(
                    step < 0.06 * size,
                    "{} frame {f}: {} jumps {step} m",
                    c.kind(),
                    a.name
                );
            }
        }
        // Over a cycle every tip travels at least 1 % of the creature's size.
        for k in 0..poses[0].tips.len() {
            let start = poses[0].tips[k].position;
            let range = poses
                .iter()
                .map(|p| (p.tips[k].position - start).norm())
                .fold(0.0, f64::max);
            assert!(
                range > 0.01 * size,
                "{}: {} barely moves ({range} m)",
                c.kind(),
                poses[0].tips[k].name
            );
        }
        // Continuous in time, not only at frames: a microsecond moves nothing.
        let (p, q) = (c.pose(1.234), c.pose(1.234 + 1e-6));
        for (a, b) in p.bones.iter().zip(&q.bones) {
            assert!(
                (a.capsule.a - b.capsule.a).norm() < 1e-5
                    && (a.capsule.b - b.capsule.b).norm() < 1e-5
            );
        }
    }
}

#[test]
fn creatures_have_their_designed_sizes_and_stand_on_the_floor_at_the_centre() {
    let size = |k| creature(k, 1.0).rest_bounds();
    let star = size(CreatureKind::Starfish).size();
    assert!(
        (0.40..=0.50).contains(&star[0].max(star[1])),
        "starfish {star:?}"
    );
    let biped = size(CreatureKind::Biped).size();
    assert!((0.65..=0.75).contains(&biped[2]), "biped {biped:?}");
    let spider = size(CreatureKind::Tarantula).size();
    assert!(
        (0.10..=0.14).contains(&spider[0].max(spider[1])),
        "tarantula {spider:?}"
    );
    let camel = size(CreatureKind::Quadruped).size();
    assert!(camel.iter().all(|s| *s < 0.75), "quadruped {camel:?}");
    for kind in CreatureKind::ALL {
        let b = size(kind);
        let centre = b.centre();
        let half = 0.5 * b.size()[0].max(b.size()[1]);
        assert!(
            centre.x.abs() < 0.2 * half && centre.y.abs() < 0.2 * half,
            "{kind} is off centre: {centre}"
        );
        assert!(
            b.min[2].abs() < 1e-3,
            "{kind} does not touch the floor: {}",
            b.min[2]
        );
    }
    // The tarantula's legs are a few millimetres thick.
    let pose = creature(CreatureKind::Tarantula, 1.0).pose(0.0);
    let thickest = pose
        .bones
        .iter()
        .filter(|b| b.name.starts_with("leg_"))
        .map(|b| 2.0 * b.capsule.radius_a.max(b.capsule.radius_b))
        .fold(0.0, f64::max);
    assert!(
        (0.004..=0.006).contains(&thickest),
        "leg thickness {thickest}"
    );
}

#[test]
fn scale_enlarges_the_creature_about_its_centre_on_the_floor() {
    let small = creature(CreatureKind::Tarantula, 1.0).pose(0.8);
    let large = creature(CreatureKind::Tarantula, 3.0).pose(0.8);
    for (a, b) in small.bones.iter().zip(&large.bones) {
        assert!((a.capsule.a.coords * 3.0 - b.capsule.a.coords).norm() < 1e-12);
        assert!((a.capsule.b.coords * 3.0 - b.capsule.b.coords).norm() < 1e-12);
        assert!((a.capsule.radius_b * 3.0 - b.capsule.radius_b).abs() < 1e-12);
    }
    for (a, b) in small.tips.iter().zip(&large.tips) {
        assert_eq!(a.visible, b.visible);
    }
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            Creature::new(CreatureKind::Biped, bad),
            Err(CreatureError::BadScale(_))
        ));
    }
}

#[test]
fn the_hump_is_body_not_a_limb() {
    let camel = creature(CreatureKind::Quadruped, 1.0);
    assert!(!camel.tip_names().iter().any(|n| n.contains("hump")));
    for pose in frames(&camel).iter().step_by(10) {
        let hump: Vec<_> = pose
            .bones
            .iter()
            .filter(|b| b.name.starts_with("hump."))
            .collect();
        assert!(!hump.is_empty() && hump.iter().all(|b| b.limb.is_none()));
        let top = |b: &Bone| b.capsule.bounding_box().max[2];
        let torso = pose.bones.iter().find(|b| b.name == "torso.1").unwrap();
        assert!(
            hump.iter().map(|b| top(b)).fold(0.0, f64::max) > top(torso) + 0.04,
            "the hump is a visible bump"
        );
    }
}

#[test]
fn bones_are_named_by_part_and_body_comes_first() {
    for kind in CreatureKind::ALL {
        let c = creature(kind, 1.0);
        let pose = c.pose(0.3);
        let first_limb = pose.bones.iter().position(|b| b.limb.is_some()).unwrap();
        assert!(
            pose.bones[first_limb..].iter().all(|b| b.limb.is_some()),
            "{kind}: body first"
        );
        for b in &pose.bones[first_limb..] {
            let part = b.name.rsplit_once('.').unwrap().0;
            assert_eq!(
                part,
                c.tip_names()[b.limb.unwrap()],
                "{kind}: limb bones are named after their tip"
            );
        }
        let mut names: Vec<_> = pose.bones.iter().map(|b| &b.name).collect();
        names.sort();
        names.dedup();
        assert_eq!(
            names.len(),
            pose.bones.len(),
            "{kind}: bone names are unique"
        );
    }
}

#[test]
fn parts_have_distinct_saturated_colours() {
    for kind in CreatureKind::ALL {
        let pose = creature(kind, 1.0).pose(0.0);
        let mut by_part = std::collections::BTreeMap::new();
        for b in &pose.bones {
            let (max, min) = (
                *b.colour.iter().max().unwrap(),
                *b.colour.iter().min().unwrap(),
            );
            assert!(
                max >= 150 && max - min >= 100,
                "{kind} {}: {:?} is too grey or dark",
                b.name,
                b.colour
            );
            by_part.insert(b.limb, b.colour);
        }
        let colours: std::collections::BTreeSet<_> = by_part.values().collect();
        assert_eq!(
            colours.len(),
            by_part.len(),
            "{kind}: each limb and the body have their own colour"
        );
    }
}

#[test]
fn creature_names_parse_and_print() {
    for kind in CreatureKind::ALL {
        assert_eq!(kind.to_string().parse::<CreatureKind>(), Ok(kind));
        assert!(!kind.description().is_empty());
    }
    assert_eq!(
        " Tarantula ".parse::<CreatureKind>(),
        Ok(CreatureKind::Tarantula)
    );
    let err = "dragon".parse::<CreatureKind>().unwrap_err().to_string();
    assert!(
        err.contains("dragon") && CreatureKind::ALL.iter().all(|k| err.contains(k.name())),
        "{err}"
    );
}
