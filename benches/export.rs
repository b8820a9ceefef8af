//! Export throughput: the Spine of 570 frames of the 11-limbed tarantula
//! (19 s at 30 fps, every Spine node a marker) written as BVH, TRC, C3D
//! and glTF binary, in memory (no file I/O).
//!
//! Run: `cargo bench --bench export`. Measured on the shared (loaded) 2-core
//! development machine, 570 frames x 195 Spine nodes (13 limbs): BVH 218 ms,
//! TRC 168 ms, C3D 8.9 ms (1.8 MB), glTF 70 ms (3.2 MB), median of criterion.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vocap::export::{bvh, c3d, gltf, trc};
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::spine::synthetic::{TruthSkeletonOptions, truth_skeleton};
use vocap::spine::{Spine, SpineConfig, build_spine};

fn tarantula_spine(frames: usize) -> Spine {
    let creature = Creature::new(CreatureKind::Tarantula, 1.0).expect("creature");
    let options = TruthSkeletonOptions::default();
    let skeletons: Vec<_> = (0..frames)
        .map(|f| truth_skeleton(&creature.pose(f as f64 / 30.0), f, &options).skeleton)
        .collect();
    build_spine(&skeletons, 30.0, "m", &SpineConfig::default())
        .expect("spine")
        .spine
}

fn bench(c: &mut Criterion) {
    let spine = tarantula_spine(570);
    let markers: usize = spine.limbs.iter().map(|l| l.samples).sum();
    eprintln!(
        "tarantula: {} frames, {} limbs, {markers} Spine nodes; c3d {} bytes, glb {} bytes",
        spine.poses.len(),
        spine.limbs.len(),
        c3d::to_c3d(&spine).expect("c3d").len(),
        gltf::to_glb(&spine).expect("glb").len()
    );
    let mut group = c.benchmark_group("export 570 tarantula frames");
    group.sample_size(10);
    group.bench_function("bvh", |b| b.iter(|| bvh::to_bvh(black_box(&spine))));
    group.bench_function("trc", |b| {
        b.iter(|| trc::to_trc(black_box(&spine), "spine.trc"))
    });
    group.bench_function("c3d", |b| b.iter(|| c3d::to_c3d(black_box(&spine))));
    group.bench_function("gltf", |b| b.iter(|| gltf::to_glb(black_box(&spine))));
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
