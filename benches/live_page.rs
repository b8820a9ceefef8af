//! Benchmark of what the live page costs the service: the frame
//! taps run on the worker threads after every frame set, so they must stay
//! small beside the stages' milliseconds. Measured on the thesis'
//! twenty-camera 640x480 stage (a quadruped):
//!
//! - `preview`: keeping one frame set for the page (20 thumbnails reduced
//!   4x with the silhouette tinted, the mesh kept), and encoding a
//!   thumbnail PNG and the mesh binary as the HTTP handlers do;
//! - `online spine`: one window Spine (30 skeletons, the Spine stage with
//!   identities carried over), what the online Spine runs a few times a
//!   second.
//!
//! Run: `cargo bench --bench live_page`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use vocap::live::CameraStream;
use vocap::live::FrameTap;
use vocap::live::online_spine::{OnlineSpine, OnlineSpineConfig};
use vocap::live::preview::{Preview, PreviewConfig};
use vocap::live::stream::synthetic_streams;
use vocap::pipeline::ProcessOptions;
use vocap::pipeline::worker::FrameWorker;
use vocap::segment::Background;
use vocap::source::FrameSet;
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::source::synthetic::render::Renderer;
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};
use vocap::spine::synthetic::{TruthSkeletonOptions, truth_skeleton};

fn bench_preview(c: &mut Criterion) {
    let stage = StageConfig::default();
    let cameras = stage_cameras(&stage).expect("default stage");
    let renderer = Renderer::new(cameras.clone(), stage.seed);
    let creature = Creature::new(CreatureKind::Quadruped, 1.0).expect("scale 1");
    let mut streams = synthetic_streams(&creature, &renderer, 30.0, 1, None);
    let frames: Vec<_> = streams
        .iter_mut()
        .map(|s| s.next_frame().unwrap())
        .collect();
    let backgrounds = (0..cameras.len())
        .map(|i| {
            Background::from_plate(cameras[i].name.clone(), renderer.clean_plate(i, stage.seed))
        })
        .collect();
    let worker = FrameWorker::new(
        &ProcessOptions::default(),
        cameras.clone(),
        backgrounds,
        stage.volume,
        None,
    )
    .expect("stages");
    let set = |index| FrameSet {
        index,
        timestamp_ns: 0,
        frames: frames.clone(),
    };
    let (_, products) = worker.process_keeping(&set(0)).expect("processes");
    let mut g = c.benchmark_group("live page");
    g.sample_size(20);
    g.throughput(Throughput::Elements(1));
    let config = PreviewConfig {
        interval_ms: 0,
        ..PreviewConfig::default()
    };
    let preview = Preview::new(cameras.clone(), stage.volume, config);
    let mut index = 0;
    g.bench_function("preview: keep one 20x640x480 frame set", |b| {
        b.iter(|| {
            index += 1;
            preview.frame_set(&set(index), Some(&products));
        })
    });
    g.bench_function("preview: one thumbnail PNG", |b| {
        b.iter(|| {
            index += 1;
            preview.frame_set(&set(index), Some(&products));
            black_box(preview.thumbnail_png(0))
        })
    });
    g.bench_function("preview: the mesh binary", |b| {
        b.iter(|| {
            index += 1;
            preview.frame_set(&set(index), Some(&products));
            black_box(preview.mesh_binary())
        })
    });
    g.finish();
}

fn bench_online_spine(c: &mut Criterion) {
    let creature = Creature::new(CreatureKind::Quadruped, 1.0).expect("scale 1");
    let skeletons: Vec<_> = (0..600)
        .map(|f| {
            let pose = creature.pose(f as f64 / 30.0);
            truth_skeleton(&pose, f, &TruthSkeletonOptions::noisy(1)).skeleton
        })
        .collect();
    let mut g = c.benchmark_group("live page");
    g.sample_size(20);
    g.throughput(Throughput::Elements(1));
    g.bench_function("online spine: one 30-frame window", |b| {
        let config = OnlineSpineConfig {
            interval_ms: 0,
            ..OnlineSpineConfig::default()
        };
        let spine = OnlineSpine::new(config, 30.0, "m").expect("config");
        let mut k = 0;
        b.iter(|| {
            let mut s = skeletons[k % skeletons.len()].clone();
            s.frame = k;
            spine.push(s);
            k += 1;
            // Keep the session short: only the window is measured.
            if k % 600 == 0 {
                spine.take_session();
            }
        })
    });
    g.finish();
}

criterion_group!(benches, bench_preview, bench_online_spine);
criterion_main!(benches);
