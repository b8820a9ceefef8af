//! Where the per-frame skeleton's time goes (the speed target: a
//! 100,000-triangle mesh in <= 50 ms): a creature meshed from its true
//! signed distance at about `TRIANGLES` triangles, skeletonized `RUNS`
//! times; prints the fastest and median call and the mean split across
//! stages (graph, tips, per-tip level sets, merge). Meant for profiling
//! (`perf record`) as much as for the figure; the criterion bench is
//! `benches/skeleton.rs`.
//!
//! ```sh
//! cargo run --release --example skeleton_speed -- [CREATURE|MESH.ply] [TRIANGLES] [RUNS] [--write-ply FILE] [--out SKELETON.json] [--set KEY=VALUE]... [--fresh-memory]
//! ```
//! (defaults: quadruped 100000 30; a `.ply` path skeletonizes that mesh
//! instead, `--write-ply` saves the creature's mesh, so a profiler run
//! need not mesh it again; `--out` writes the skeleton, `--set` overrides a `[skeleton]`
//! setting).

use std::path::Path;
use std::time::Instant;
use vocap::geometry::{Capsule, Mesh};
use vocap::skeleton::{SkeletonConfig, SkeletonTimings, Skeletonizer};
use vocap::source::synthetic::creature::measure::default_voxel;
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::source::synthetic::sdf_mesh::sdf_mesh_sized;
use vocap::surface::ply::{read_ply, write_ply};

/// The creature's mesh at the voxel that gives about `target` triangles.
fn mesh_of(kind: CreatureKind, target: usize) -> Mesh {
    let pose = Creature::new(kind, 1.0).expect("creature").pose(0.5);
    let capsules: Vec<Capsule> = pose.bones.iter().map(|b| b.capsule).collect();
    sdf_mesh_sized(&capsules, default_voxel(&pose), target)
}

/// Remove `flag FILE` from `args` and return FILE (None without the flag).
fn take_value(args: &mut Vec<String>, flag: &str) -> Option<String> {
    let i = args.iter().position(|a| a == flag)?;
    let value = args
        .get(i + 1)
        .unwrap_or_else(|| panic!("{flag} FILE"))
        .clone();
    args.drain(i..i + 2);
    Some(value)
}

fn main() {
    // `RUST_LOG=vocap=debug` shows the tip candidates and the per-tip
    // topologies.
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    // As the `vocap` binary does (vocap::memory); `--fresh-memory` leaves
    // glibc's defaults, to measure what that costs.
    let fresh = args.iter().any(|a| a == "--fresh-memory");
    args.retain(|a| a != "--fresh-memory");
    if !fresh {
        vocap::memory::retain_freed_memory();
    }
    let save = take_value(&mut args, "--write-ply");
    let out_path = take_value(&mut args, "--out");
    let (config, overrides) = SkeletonConfig::from_set_args(&mut args).expect("--set");
    let what = args.first().map_or("quadruped", String::as_str);
    let target: usize = args
        .get(1)
        .map_or(100_000, |s| s.parse().expect("triangles"));
    let runs: usize = args.get(2).map_or(30, |s| s.parse().expect("runs")).max(1);
    let mesh = if what.ends_with(".ply") {
        read_ply(Path::new(what)).expect("mesh")
    } else {
        mesh_of(what.parse().expect("creature name"), target)
    };
    if let Some(path) = save {
        write_ply(Path::new(&path), &mesh).expect("write the mesh");
    }
    let stage = Skeletonizer::new(config).expect("config");
    let mut split = SkeletonTimings::default();
    let mut times = Vec::with_capacity(runs);
    let mut tips = 0;
    for _ in 0..runs {
        let t = Instant::now();
        let out = stage.process(&mesh, 0).expect("skeleton");
        times.push(t.elapsed().as_secs_f64() * 1000.0);
        let k = runs as f64;
        split.graph_ms += out.timings.graph_ms / k;
        split.tips_ms += out.timings.tips_ms / k;
        split.per_tip_ms += out.timings.per_tip_ms / k;
        split.merge_ms += out.timings.merge_ms / k;
        tips = out.skeleton.tips.len();
        if let Some(path) = &out_path {
            let json = serde_json::to_string(&out.skeleton).expect("skeleton json");
            std::fs::write(path, json).expect("write the skeleton");
        }
    }
    times.sort_by(f64::total_cmp);
    println!(
        "{what}: {} vertices, {} triangles, {tips} tips; {runs} runs: fastest {:.1} ms, median {:.1} ms; mean split graph {:.1} / tips {:.1} / per-tip {:.1} / merge {:.1} ms ({} rayon threads{}) {overrides:?}",
        mesh.vertices.len(),
        mesh.triangles.len(),
        times[0],
        times[runs / 2],
        split.graph_ms,
        split.tips_ms,
        split.per_tip_ms,
        split.merge_ms,
        rayon::current_num_threads(),
        if fresh {
            ", glibc's default allocator settings"
        } else {
            ""
        }
    );
}
