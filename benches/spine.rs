//! Spine stage throughput: correspondence + single graph + resampling
//! (`build_spine`) for 570 frames of the 11-limbed tarantula (19 s at
//! 30 fps), on skeletons made from the truth with node noise, spurious and
//! missing tips and shuffled order. Target: <= 1 s (the thesis: 10 minutes
//! for 495 frames of a 5-limbed camel, no result for 11 limbs).
//!
//! Run: `cargo bench --bench spine`. Measured on the shared 2-core
//! development machine: 145 ms per call (fastest 121 ms) for the tarantula,
//! 27 ms for the biped.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vocap::skeleton::Skeleton;
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::spine::synthetic::{TruthSkeletonOptions, truth_skeleton};
use vocap::spine::{SpineConfig, build_spine};

fn skeletons(kind: CreatureKind, frames: usize) -> Vec<Skeleton> {
    let creature = Creature::new(kind, 1.0).expect("creature");
    let options = TruthSkeletonOptions::noisy(1);
    (0..frames)
        .map(|f| truth_skeleton(&creature.pose(f as f64 / 30.0), f, &options).skeleton)
        .collect()
}

fn bench(c: &mut Criterion) {
    let config = SpineConfig::default();
    let tarantula = skeletons(CreatureKind::Tarantula, 570);
    let nodes: usize = tarantula.iter().map(|s| s.nodes.len()).sum();
    let out = build_spine(&tarantula, 30.0, "m", &config).expect("spine");
    eprintln!(
        "tarantula: 570 skeletons, {nodes} nodes in all -> K = {}, {} limbs in G, {} limb poses interpolated",
        out.report.limbs_with_tips,
        out.spine.limbs.len(),
        out.report.interpolated
    );
    // The shared machine is noisy: also quote the fastest of 10 calls.
    let mut times: Vec<f64> = (0..10)
        .map(|_| {
            let start = std::time::Instant::now();
            black_box(build_spine(&tarantula, 30.0, "m", &config).expect("spine"));
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    eprintln!(
        "spine, 570 tarantula frames: fastest {:.1} ms, median {:.1} ms of 10 calls",
        times[0], times[5]
    );
    let mut group = c.benchmark_group("spine");
    group.sample_size(10);
    group.bench_function("570 frames, tarantula (11 limbs)", |b| {
        b.iter(|| build_spine(black_box(&tarantula), 30.0, "m", &config).expect("spine"))
    });
    let biped = skeletons(CreatureKind::Biped, 570);
    group.bench_function("570 frames, biped (tucking arms)", |b| {
        b.iter(|| build_spine(black_box(&biped), 30.0, "m", &config).expect("spine"))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
