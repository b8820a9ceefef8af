//! Benchmark of silhouette carving (thesis 4.2; DESIGN.md stages 2-3) on
//! one frame set of the thesis' stage: 20 cameras at 640x480 seeing the
//! synthetic quadruped, exact masks, default 128-voxel grid. Compares the
//! hierarchical carver (`Carver::process`: bounding volume, octree against
//! summed-area tables, lookup tables at the leaves) with the
//! straightforward per-voxel carving (`Carver::process_per_voxel`:
//! `Camera::project` of every voxel centre in every camera) on the same
//! input; and the bounding volume from the cameras' 2D-bbox frusta
//! (`Carver::bounding_volume`, the default) with the face search it
//! replaced (`Carver::bounding_volume_by_search`). The target is ~10-15 ms per frame on 2 cores for the
//! hierarchical carver (>= 30 frame sets/s for the whole reconstruction).
//!
//! Run: `cargo bench --bench carve`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use vocap::carve::synthetic::exact_masks;
use vocap::carve::{CarveConfig, Carver};
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::source::synthetic::render::Renderer;
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};

fn carve(c: &mut Criterion) {
    let stage = StageConfig::default();
    let cameras = stage_cameras(&stage).expect("default stage");
    let pose = Creature::new(CreatureKind::Quadruped, 1.0)
        .expect("scale 1")
        .pose(0.7);
    let masks = exact_masks(&Renderer::new(cameras.clone(), 1), &pose.bones, 0);
    let mut carver = Carver::new(CarveConfig::default(), cameras, stage.volume).expect("carver");
    // Fix the lattice and build the lookup tables the frame needs (done
    // once per session; later frames reuse them).
    let first = carver.process(&masks).expect("carving");
    let lattice = carver.lattice().expect("lattice fixed");
    eprintln!(
        "quadruped: block {:?}, {} voxels kept, lookup tables {:.1} MB",
        first.occupancy.dims,
        first.occupancy.count(),
        lattice.table_bytes() as f64 / 1e6
    );
    let mut group = c.benchmark_group("carve");
    group.throughput(Throughput::Elements(1));
    group.sample_size(10);
    group.bench_function("hierarchical_20x640x480", |b| {
        b.iter(|| black_box(carver.process(black_box(&masks)).expect("carving")))
    });
    group.bench_function("bounding_volume_20x640x480", |b| {
        b.iter(|| black_box(carver.bounding_volume(black_box(&masks)).expect("bounds")))
    });
    group.bench_function("bounding_volume_by_search_20x640x480", |b| {
        b.iter(|| {
            black_box(
                carver
                    .bounding_volume_by_search(black_box(&masks))
                    .expect("bounds"),
            )
        })
    });
    group.bench_function("per_voxel_20x640x480", |b| {
        b.iter(|| {
            black_box(
                carver
                    .process_per_voxel(black_box(&masks))
                    .expect("carving"),
            )
        })
    });
    group.finish();
}

criterion_group!(benches, carve);
criterion_main!(benches);
