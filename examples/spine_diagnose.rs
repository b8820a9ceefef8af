//! Where a Spine built from a `vocap process` output goes wrong: the
//! skeletons of `OUT/skeletons/*.json` are integrated again (the Spine stage
//! alone, so it can be changed and rerun in seconds) and scored against
//! the synthetic truth of the creature, then the failures are listed: per
//! frame, the tip limbs whose observed tip is nearest another true tip
//! (identity breaks), the tip errors over a threshold, and the Spine node
//! to true bone axis error by node position along the limb (proximal 0 to
//! distal `samples - 1`), split into nodes inside the creature's body (the
//! bones with no limb) and nodes outside it.
//!
//! ```sh
//! vocap synth --creature tarantula --frames 60 --cameras 20 --size 640x480 --out /tmp/t
//! vocap process /tmp/t --out /tmp/t-out
//! cargo run --example spine_diagnose -- /tmp/t-out tarantula 30
//! ```

use std::path::PathBuf;
use vocap::geometry::Point3;
use vocap::skeleton::Skeleton;
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::source::synthetic::skeleton_accuracy::SkeletonTruth;
use vocap::spine::synthetic::score_spine;
use vocap::spine::{SpineConfig, build_spine};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = PathBuf::from(args.first().map_or("out", String::as_str));
    // `CREATURE` or `CREATURE@SCALE` (as `vocap synth --scale`).
    let (kind, scale) = {
        let a = args.get(1).map_or("tarantula", String::as_str);
        let (name, scale) = a.split_once('@').unwrap_or((a, "1"));
        (name.parse::<CreatureKind>()?, scale.parse::<f64>()?)
    };
    let fps: f64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(30.0);
    let verbose = args.iter().any(|a| a == "-v");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir.join("skeletons"))?
        .map(|e| e.map(|e| e.path()))
        .collect::<Result<_, _>>()?;
    paths.sort();
    let skeletons: Vec<Skeleton> = paths
        .iter()
        .map(|p| Ok(serde_json::from_str(&std::fs::read_to_string(p)?)?))
        .collect::<anyhow::Result<_>>()?;
    let creature = Creature::new(kind, scale)?;
    let size = creature.rest_bounds().diagonal();
    let start = std::time::Instant::now();
    let out = build_spine(&skeletons, fps, "m", &SpineConfig::default())?;
    let build_ms = start.elapsed().as_secs_f64() * 1e3;
    let spine = &out.spine;
    let poses: Vec<_> = spine
        .frame_indices
        .iter()
        .map(|&f| creature.pose(f as f64 / fps))
        .collect();
    let visible: Vec<Vec<bool>> = poses
        .iter()
        .map(|p| p.tips.iter().map(|t| t.visible).collect())
        .collect();
    let s = score_spine(spine, &poses, size, Some(&visible));
    println!(
        "{}: {} frames, K {}/{}, {} limbs, identity {:.2}% (by limb {:.2}%{}), tip err {:.3}%, axis {:.3} (outside the body {:.3}), observed {:.2}%, {:.0} ms{}",
        kind.name(),
        spine.frame_indices.len(),
        s.tip_limbs,
        s.true_tips,
        spine.limbs.len(),
        100.0 * s.identity_consistency,
        100.0 * s.limb_identity_consistency,
        if s.limb_distinct {
            ""
        } else {
            ", not one-to-one"
        },
        100.0 * s.mean_tip_error,
        s.mean_axis_error,
        s.mean_limb_axis_error,
        100.0 * s.observed_agreement,
        build_ms,
        if s.distinct {
            ""
        } else {
            " (mapping not one-to-one)"
        }
    );
    println!("report: {:?}", out.report);
    println!("mapping (tip limb -> true tip): {:?}", s.mapping);
    let counts: Vec<usize> = spine.tip_counts.clone();
    println!("|E_t| per frame: {counts:?}");
    let tip_limbs = spine.tip_limbs();
    // Identity breaks and large tip errors.
    for (k, pose) in poses.iter().enumerate() {
        let mut line = Vec::new();
        for (&id, &t) in tip_limbs.iter().zip(&s.mapping) {
            let lp = &spine.poses[k].limbs[id];
            if !lp.observed {
                if pose.tips[t].visible && verbose {
                    line.push(format!("L{id}(t{t}) unobserved"));
                }
                continue;
            }
            let p = Point3::from(*lp.nodes.last().unwrap_or(&[0.0; 3]));
            let nearest = (0..pose.tips.len())
                .min_by(|&a, &b| {
                    (pose.tips[a].position - p)
                        .norm()
                        .total_cmp(&(pose.tips[b].position - p).norm())
                })
                .unwrap_or(0);
            let err = (pose.tips[t].position - p).norm() / size;
            if nearest != t || err > 0.02 {
                line.push(format!(
                    "L{id}(t{t}) near t{nearest} err {:.1}%",
                    100.0 * err
                ));
            }
        }
        if !line.is_empty() {
            println!(
                "frame {:>3} ({} tips): {}",
                spine.frame_indices[k],
                counts[k],
                line.join(", ")
            );
        }
    }
    // The input: each skeleton tip against the truth (nearest true tip and
    // nearest bone), to tell the Spine's errors from its input's.
    let (mut tip_sum, mut tip_n) = (0.0, 0usize);
    let mut bone_hits: std::collections::BTreeMap<String, usize> = Default::default();
    for (k, skeleton) in skeletons.iter().enumerate() {
        let pose = &poses[k];
        for &t in &skeleton.tips {
            let p = skeleton.node(t as usize);
            let d = pose
                .tips
                .iter()
                .map(|x| (x.position - p).norm())
                .fold(f64::INFINITY, f64::min);
            tip_sum += d / size;
            tip_n += 1;
            let bone = pose
                .bones
                .iter()
                .min_by(|a, b| a.capsule.sdf(&p).total_cmp(&b.capsule.sdf(&p)))
                .map(|b| b.name.split('.').nth(1).unwrap_or("body").to_string())
                .unwrap_or_default();
            *bone_hits.entry(bone).or_default() += 1;
        }
    }
    // The tracker's labels against the true limb of each tip (the limb of
    // the bone nearest it): one row per Spine tip limb.
    let true_limbs = poses.first().map_or(0, |p| p.tips.len());
    let mut confusion = vec![vec![0usize; true_limbs + 1]; spine.limbs.len() + 1];
    for (k, skeleton) in skeletons.iter().enumerate() {
        for (i, &t) in skeleton.tips.iter().enumerate() {
            let p = skeleton.node(t as usize);
            let limb = poses[k]
                .bones
                .iter()
                .min_by(|a, b| a.capsule.sdf(&p).total_cmp(&b.capsule.sdf(&p)))
                .and_then(|b| b.limb)
                .unwrap_or(true_limbs);
            let row = out.tip_limbs[k][i].unwrap_or(spine.limbs.len());
            confusion[row][limb] += 1;
            if verbose
                && out.tip_limbs[k][i].is_some_and(|id| {
                    s.mapping
                        .get(tip_limbs.iter().position(|&x| x == id).unwrap_or(0))
                        != Some(&limb)
                })
            {
                let seg = poses[k]
                    .bones
                    .iter()
                    .min_by(|a, b| a.capsule.sdf(&p).total_cmp(&b.capsule.sdf(&p)))
                    .map_or("", |b| b.name.as_str());
                let others: Vec<String> = skeleton
                    .tips
                    .iter()
                    .enumerate()
                    .map(|(j, &u)| {
                        let q = skeleton.node(u as usize);
                        let b = poses[k]
                            .bones
                            .iter()
                            .min_by(|a, b| a.capsule.sdf(&q).total_cmp(&b.capsule.sdf(&q)))
                            .map_or("", |b| b.name.as_str());
                        format!("{b}->{:?}", out.tip_limbs[k][j])
                    })
                    .collect();
                println!(
                    "frame {k}: tip {i} of true limb {limb} ({seg}) labelled L{row}; all tips: {}",
                    others.join(" ")
                );
            }
        }
    }
    println!("labels (rows: Spine limb, last = culled) x true limb (columns, last = body):");
    for (row, counts) in confusion.iter().enumerate() {
        println!("  L{row:<2} {counts:?}");
    }
    println!(
        "input skeleton tips: {tip_n}, mean distance to the nearest true tip {:.2}% of size; nearest bone segment (0 = proximal): {bone_hits:?}",
        100.0 * tip_sum / tip_n.max(1) as f64
    );
    // Axis error by node position and inside/outside the body.
    let n = spine.limbs.first().map_or(0, |l| l.samples);
    let mut by_node = vec![(0.0, 0usize); n];
    let (mut inside, mut outside) = ((0.0, 0usize), (0.0, 0usize));
    let truths: Vec<SkeletonTruth> = poses.iter().map(SkeletonTruth::from_pose).collect();
    for (k, truth) in truths.iter().enumerate() {
        for &id in &tip_limbs {
            let lp = &spine.poses[k].limbs[id];
            if !lp.observed {
                continue;
            }
            for (i, q) in lp.nodes.iter().enumerate() {
                let p = Point3::from(*q);
                let e = truth.axis_distance_radii(&p);
                by_node[i].0 += e;
                by_node[i].1 += 1;
                let in_body = !truth.outside_body(&p);
                let slot = if in_body { &mut inside } else { &mut outside };
                slot.0 += e;
                slot.1 += 1;
            }
        }
    }
    let mean = |(s, n): (f64, usize)| if n == 0 { 0.0 } else { s / n as f64 };
    println!(
        "axis error by node (proximal..distal): {}",
        by_node
            .iter()
            .map(|&x| format!("{:.3}", mean(x)))
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!(
        "axis error inside the body {:.3} ({} nodes), outside {:.3} ({} nodes)",
        mean(inside),
        inside.1,
        mean(outside),
        outside.1
    );
    // Per tip limb: the error by node, and the bone each node is nearest
    // (by distance to its surface) in the middle pose, to see which part
    // of the body a limb's proximal nodes cross.
    for &id in &tip_limbs {
        let mut by = vec![(0.0, 0usize); n];
        for (k, truth) in truths.iter().enumerate() {
            let lp = &spine.poses[k].limbs[id];
            if lp.observed {
                for (i, q) in lp.nodes.iter().enumerate() {
                    by[i].0 += truth.axis_distance_radii(&Point3::from(*q));
                    by[i].1 += 1;
                }
            }
        }
        let k = spine.poses.len() / 2;
        let nearest: Vec<&str> = spine.poses[k].limbs[id]
            .nodes
            .iter()
            .map(|q| {
                let p = Point3::from(*q);
                poses[k]
                    .bones
                    .iter()
                    .min_by(|a, b| a.capsule.sdf(&p).total_cmp(&b.capsule.sdf(&p)))
                    .map_or("", |b| b.name.as_str())
            })
            .collect();
        println!(
            "  L{id}: {}  [{}]",
            by.iter()
                .map(|&x| format!("{:.2}", mean(x)))
                .collect::<Vec<_>>()
                .join(" "),
            nearest.join(" ")
        );
    }
    Ok(())
}
