//! Articulation stage throughput: rigid segments, joint centres, rest pose
//! and rotations (`articulate`) for 570 frames of the 11-limbed tarantula
//! (19 s at 30 fps), on the Spine built from noisy truth skeletons (as
//! `benches/spine.rs`). Target: <= 1 s.
//!
//! Run: `cargo bench --bench articulate`. Measured on the shared 2-core
//! development machine (load ~5): 90 ms per call.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vocap::articulate::{ArticulateConfig, articulate};
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::spine::synthetic::{TruthSkeletonOptions, truth_skeleton};
use vocap::spine::{Spine, SpineConfig, build_spine};

fn spine(kind: CreatureKind, frames: usize) -> Spine {
    let creature = Creature::new(kind, 1.0).expect("creature");
    let options = TruthSkeletonOptions::noisy(1);
    let skeletons: Vec<_> = (0..frames)
        .map(|f| truth_skeleton(&creature.pose(f as f64 / 30.0), f, &options).skeleton)
        .collect();
    build_spine(&skeletons, 30.0, "m", &SpineConfig::default())
        .expect("spine")
        .spine
}

fn bench(c: &mut Criterion) {
    let config = ArticulateConfig::default();
    let tarantula = spine(CreatureKind::Tarantula, 570);
    let out = articulate(&tarantula, &config).expect("articulate");
    eprintln!(
        "tarantula: 570 frames, {} limbs in G -> {} bones ({} hinges, {} balls)",
        tarantula.limbs.len(),
        out.report.bones,
        out.report.hinges,
        out.report.balls
    );
    // The shared machine is noisy: also quote the fastest of 10 calls.
    let mut times: Vec<f64> = (0..10)
        .map(|_| {
            let start = std::time::Instant::now();
            black_box(articulate(&tarantula, &config).expect("articulate"));
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    eprintln!(
        "articulate, 570 tarantula frames: fastest {:.1} ms, median {:.1} ms of 10 calls",
        times[0], times[5]
    );
    let mut group = c.benchmark_group("articulate");
    group.sample_size(10);
    group.bench_function("570 frames, tarantula (11 limbs)", |b| {
        b.iter(|| articulate(black_box(&tarantula), &config).expect("articulate"))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
