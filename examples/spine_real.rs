//! The Spine from real per-frame skeletons: each creature's frames meshed
//! from its true signed distance at the pipeline's default voxel (longest
//! side of the creature's box / 128), skeletonized by the skeleton stage,
//! then integrated over time by the Spine stage and scored against the
//! truth (K, identity consistency, mean tip error as a fraction of the
//! creature's size, Spine node to true bone axis in limb radii).
//!
//! ```sh
//! cargo run --release --example spine_real -- [FRAMES] [CREATURE...]
//! ```
//! (default 60 frames at 30 fps, every creature).

use rayon::prelude::*;
use std::time::Instant;
use vocap::geometry::Capsule;
use vocap::skeleton::{Skeleton, SkeletonConfig, Skeletonizer};
use vocap::source::synthetic::creature::measure::default_voxel;
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::source::synthetic::sdf_mesh::sdf_mesh;
use vocap::spine::synthetic::score_spine;
use vocap::spine::{SpineConfig, build_spine};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let frames: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(60);
    let kinds: Vec<CreatureKind> = {
        let named: Vec<CreatureKind> = args.iter().filter_map(|a| a.parse().ok()).collect();
        if named.is_empty() {
            CreatureKind::ALL.to_vec()
        } else {
            named
        }
    };
    let fps = 30.0;
    let skel = Skeletonizer::new(SkeletonConfig::default())?;
    println!("{frames} frames at {fps} fps per creature, SDF meshes at longest side / 128");
    println!(
        "{:<10} {:>10} {:>4} {:>6} {:>9} {:>9} {:>9} {:>8} {:>9} {:>9}",
        "creature",
        "|E_t| ok",
        "K",
        "limbs",
        "identity",
        "tip err",
        "axis err",
        "interp",
        "skel s",
        "spine ms"
    );
    for kind in kinds {
        let creature = Creature::new(kind, 1.0)?;
        let size = creature.rest_bounds().diagonal();
        let poses: Vec<_> = (0..frames).map(|f| creature.pose(f as f64 / fps)).collect();
        let start = Instant::now();
        let skeletons: Vec<Option<Skeleton>> = poses
            .par_iter()
            .enumerate()
            .map(|(f, pose)| {
                let capsules: Vec<Capsule> = pose.bones.iter().map(|b| b.capsule).collect();
                let mesh = sdf_mesh(&capsules, default_voxel(pose));
                skel.process(&mesh, f).ok().map(|o| o.skeleton)
            })
            .collect();
        let skel_s = start.elapsed().as_secs_f64();
        let tips_ok = skeletons
            .iter()
            .zip(&poses)
            .filter(|(s, p)| s.as_ref().is_some_and(|s| s.tips.len() == p.visible_tips()))
            .count();
        // Frames without a skeleton are gaps (the Spine's documented input).
        let (kept, kept_poses): (Vec<Skeleton>, Vec<_>) = skeletons
            .into_iter()
            .zip(poses)
            .filter_map(|(s, p)| s.map(|s| (s, p)))
            .unzip();
        let start = Instant::now();
        let out = build_spine(&kept, fps, "m", &SpineConfig::default())?;
        let spine_ms = start.elapsed().as_secs_f64() * 1e3;
        let s = score_spine(&out.spine, &kept_poses, size, None);
        let histogram: std::collections::BTreeMap<usize, usize> =
            out.spine
                .tip_counts
                .iter()
                .fold(Default::default(), |mut h, &c| {
                    *h.entry(c).or_default() += 1;
                    h
                });
        println!(
            "{:<10} {:>6}/{:<3} {:>2}/{:<2} {:>5} {:>8.2}% {:>8.3}% {:>9.3} {:>8} {:>9.1} {:>9.1}  |E_t| {:?}{}",
            kind.name(),
            tips_ok,
            frames,
            s.tip_limbs,
            s.true_tips,
            out.spine.limbs.len(),
            100.0 * s.identity_consistency,
            100.0 * s.mean_tip_error,
            s.mean_axis_error,
            out.report.interpolated,
            skel_s,
            spine_ms,
            histogram,
            if s.distinct {
                ""
            } else {
                "  (mapping not one-to-one)"
            }
        );
    }
    Ok(())
}
