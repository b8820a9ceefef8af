//! Accuracy and speed of the Spine stage at full size, on skeletons made
//! from the synthetic truth (`vocap::spine::synthetic`): for each creature,
//! FRAMES frames at 30 fps with node noise, spurious and missing tips and
//! shuffled order, over several seeds; prints K, identity consistency, mean
//! tip error (fraction of the creature's size), Spine node to true bone
//! axis (limb radii), observed-flag agreement and the Spine's time.
//!
//! ```sh
//! cargo run --release --example spine_accuracy -- [FRAMES] [SEEDS] [NOISE]
//! ```
//! (defaults: 570 frames, 5 seeds, noise 0.1 radius).

use std::time::Instant;
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::spine::synthetic::{TruthSkeletonOptions, score_spine, truth_skeleton};
use vocap::spine::{SpineConfig, build_spine};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let frames: usize = args.first().map(|s| s.parse()).transpose()?.unwrap_or(570);
    let seeds: u64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(5);
    let noise: f64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(0.1);
    let fps = 30.0;
    println!(
        "{frames} frames at {fps} fps, noise {noise} radius, 5% spurious / 3% missing tips, shuffled; {seeds} seeds"
    );
    println!(
        "{:<10} {:>4} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8}",
        "creature",
        "K",
        "limbs",
        "identity",
        "tip err",
        "axis err",
        "observed",
        "interp",
        "time ms"
    );
    for kind in CreatureKind::ALL {
        let creature = Creature::new(kind, 1.0)?;
        let size = creature.rest_bounds().diagonal();
        let poses: Vec<_> = (0..frames).map(|f| creature.pose(f as f64 / fps)).collect();
        for seed in 1..=seeds {
            let options = TruthSkeletonOptions {
                noise,
                ..TruthSkeletonOptions::noisy(seed)
            };
            let truth: Vec<_> = poses
                .iter()
                .enumerate()
                .map(|(f, p)| truth_skeleton(p, f, &options))
                .collect();
            let skeletons: Vec<_> = truth.iter().map(|t| t.skeleton.clone()).collect();
            let emitted: Vec<_> = truth.iter().map(|t| t.emitted.clone()).collect();
            let start = Instant::now();
            let out = build_spine(&skeletons, fps, "m", &SpineConfig::default())?;
            let ms = start.elapsed().as_secs_f64() * 1e3;
            let s = score_spine(&out.spine, &poses, size, Some(&emitted));
            println!(
                "{:<10} {:>2}/{:<2} {:>5} {:>8.2}% {:>8.3}% {:>9.3} {:>8.2}% {:>9} {:>8.1}{}",
                kind.name(),
                s.tip_limbs,
                s.true_tips,
                out.spine.limbs.len(),
                100.0 * s.identity_consistency,
                100.0 * s.mean_tip_error,
                s.mean_axis_error,
                100.0 * s.observed_agreement,
                out.report.interpolated,
                ms,
                if s.distinct {
                    ""
                } else {
                    "  (mapping not one-to-one)"
                }
            );
        }
    }
    Ok(())
}
