//! Skeleton stage throughput (target: a 100,000-triangle mesh in <= 50 ms
//! on the 2-core machine): the starfish and the quadruped meshed from their
//! true signed distance at a voxel giving ~100k triangles, skeletonized
//! whole (graph, tips, every per-tip level-set skeleton, merge). Prints the
//! split across stages from `SkeletonTimings` and the fastest of 30 calls,
//! and the same at the live service's mesh size (the creature meshed at the
//! carving default of 128 voxels along its box's longest side, 30-56k
//! triangles; `vocap capture` carves at that resolution).
//!
//! The process keeps freed memory, as the `vocap` binary does
//! ([`vocap::memory::retain_freed_memory`]; `examples/skeleton_speed
//! --fresh-memory` measures glibc's defaults).
//!
//! Run: `cargo bench --bench skeleton`.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Instant;
use vocap::geometry::{Capsule, Mesh};
use vocap::skeleton::{SkeletonConfig, SkeletonTimings, Skeletonizer};
use vocap::source::synthetic::creature::measure::default_voxel;
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::source::synthetic::sdf_mesh::{sdf_mesh, sdf_mesh_sized};

/// The creature's mesh at the voxel that gives about `target` triangles.
fn mesh_of(kind: CreatureKind, target: usize) -> Mesh {
    let pose = Creature::new(kind, 1.0).expect("creature").pose(0.5);
    let capsules: Vec<Capsule> = pose.bones.iter().map(|b| b.capsule).collect();
    sdf_mesh_sized(&capsules, default_voxel(&pose), target)
}

/// The creature's mesh at the carving default (128 voxels along the longest
/// side of its box), the size the live service skeletonizes.
fn live_mesh_of(kind: CreatureKind) -> Mesh {
    let pose = Creature::new(kind, 1.0).expect("creature").pose(0.5);
    let capsules: Vec<Capsule> = pose.bones.iter().map(|b| b.capsule).collect();
    sdf_mesh(&capsules, default_voxel(&pose))
}

/// Print the mesh, its skeleton, the fastest and median of 30 calls and
/// the mean split across stages (the shared machine is noisy).
fn report(stage: &Skeletonizer, kind: CreatureKind, what: &str, mesh: &Mesh) {
    let out = stage.process(mesh, 0).expect("skeleton");
    eprintln!(
        "{kind} {what}: {} vertices, {} triangles -> {} tips, {} nodes, {} levels",
        mesh.vertices.len(),
        mesh.triangles.len(),
        out.skeleton.tips.len(),
        out.skeleton.nodes.len(),
        out.levels
    );
    let mut split = SkeletonTimings::default();
    let mut times: Vec<f64> = (0..30)
        .map(|_| {
            let t = Instant::now();
            let out = stage.process(mesh, 0).expect("skeleton");
            let ms = t.elapsed().as_secs_f64() * 1000.0;
            split.graph_ms += out.timings.graph_ms / 30.0;
            split.tips_ms += out.timings.tips_ms / 30.0;
            split.per_tip_ms += out.timings.per_tip_ms / 30.0;
            split.merge_ms += out.timings.merge_ms / 30.0;
            ms
        })
        .collect();
    times.sort_by(f64::total_cmp);
    eprintln!(
        "{kind} {what}: fastest {:.1} ms, median {:.1} ms; mean split graph {:.1} / tips {:.1} / per-tip {:.1} / merge {:.1} ms ({} rayon threads)",
        times[0],
        times[15],
        split.graph_ms,
        split.tips_ms,
        split.per_tip_ms,
        split.merge_ms,
        rayon::current_num_threads()
    );
}

fn bench(c: &mut Criterion) {
    // As the `vocap` binary runs (vocap::memory): freed buffers kept, not
    // faulted in again on every call.
    vocap::memory::retain_freed_memory();
    let stage = Skeletonizer::new(SkeletonConfig::default()).expect("default config");
    for kind in [CreatureKind::Starfish, CreatureKind::Quadruped] {
        let mesh = mesh_of(kind, 100_000);
        report(&stage, kind, "100k", &mesh);
        report(&stage, kind, "live size", &live_mesh_of(kind));
        c.bench_function(&format!("skeleton {kind} 100k triangles"), |b| {
            b.iter(|| stage.process(black_box(&mesh), 0).expect("skeleton"))
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
