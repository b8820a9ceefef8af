//! Claims about the creatures, checked over every frame of 4 s at 30 fps.

use super::measure::{body_distance, default_voxel, fairness, pose_bounds, tip_protrusion};
use super::*;
use crate::geometry::Point3;

/// Frames per second and duration of the checked sequences.
const FPS: f64 = 30.0;
const FRAMES: usize = 120;

/// The capture volume of the twenty-camera stage, metres.
fn capture_volume() -> Aabb {
    Aabb::new([-0.375, -0.375, 0.0], [0.375, 0.375, 0.75])
}

fn creature(kind: CreatureKind, scale: f64) -> Creature {
    Creature::new(kind, scale).expect("valid scale")
}

fn frames(c: &Creature) -> Vec<CreaturePose> {
    (0..FRAMES).map(|i| c.pose(i as f64 / FPS)).collect()
}

#[test]
#[ignore = "diagnostic: prints the fairness figures of every creature"]
fn print_fairness_figures() {
    for (kind, scale) in CreatureKind::ALL.iter().map(|k| (*k, 1.0)).chain([(CreatureKind::Tarantula, 3.0)]) {
        let c = creature(kind, scale);
        let poses = frames(&c);
        let mut worst_gap = (f64::INFINITY, None);
        let mut clearance = (f64::INFINITY, None);
        let mut counts = std::collections::BTreeMap::new();
        let mut max_step: f64 = 0.0;
        let mut min_z = f64::INFINITY;
        let mut hidden_max_protrusion: f64 = f64::NEG_INFINITY;
        let mut visible_min_protrusion = f64::INFINITY;
        for (f, pose) in poses.iter().enumerate() {
            let fair = fairness(pose);
            if fair.gap_voxels() < worst_gap.0 {
                worst_gap = (fair.gap_voxels(), Some((f, fair.closest.clone())));
            }
            if fair.limb_clearance / fair.voxel < clearance.0 {
                clearance = (fair.limb_clearance / fair.voxel, Some((f, fair.tightest.clone())));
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
            if f > 0 {
                for (a, b) in poses[f - 1].tips.iter().zip(&pose.tips) {
                    max_step = max_step.max((a.position - b.position).norm());
                }
            }
        }
        let rest = c.rest_bounds();
        println!(
            "{kind} x{scale}: gap {:.2} vox at {:?}; clearance {:.2} vox at {:?}; tips {counts:?}; \
             max tip step {:.4} m ({:.3} of diag); min z {min_z:.4}; rest {:?} size {:?}; \
             visible min protrusion {visible_min_protrusion:.1} vox; hidden limb reach {hidden_max_protrusion:.2} vox",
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

#[test]
#[ignore = "diagnostic"]
fn print_biped_hidden_reach() {
    let c = creature(CreatureKind::Biped, 1.0);
    for (f, pose) in frames(&c).iter().enumerate() {
        let v = default_voxel(pose);
        for k in [1, 2] {
            let reach = pose
                .bones
                .iter()
                .filter(|b| b.limb == Some(k))
                .flat_map(|b| b.capsule.surface_samples(v))
                .map(|q| body_distance(&pose.bones, &q))
                .fold(f64::NEG_INFINITY, f64::max);
            let p = tip_protrusion(&pose.bones, k).unwrap();
            println!("frame {f} arm {k} visible {} tip protrusion {:.2} vox, limb reach {:.2} vox", pose.tips[k].visible, p / v, reach / v);
        }
    }
}
