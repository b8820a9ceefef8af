//! Benchmark of the live service's plumbing: assembling frame sets
//! of the thesis' twenty-camera stage by timestamp (sync), the drop-oldest
//! ring buffer, and one frame set through the per-frame worker
//! (segmentation -> carving -> surface) of the 20-camera 640x480 stage.
//! Sync and ring must cost microseconds per frame set beside the stages'
//! milliseconds; the worker's time is what limits the live throughput
//! (target 30 frame sets/s, p95 end-to-end <= 200 ms).
//!
//! The skeleton stage is measured after it, on the carve's own surface and
//! on the carve coarsened 2x (the live setting, `--skeleton-coarsen 2`).
//!
//! Run: `cargo bench --bench live`. The end-to-end figure of the running
//! service: `vocap capture --synthetic quadruped --cameras 20 --size 640x480
//! --fps 30 --duration 10 [--skeleton-coarsen 2]` (release build), which
//! prints the summary.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use image::RgbImage;
use std::hint::black_box;
use std::sync::Arc;
use std::time::Instant;
use vocap::live::CameraStream;
use vocap::live::stream::synthetic_streams;
use vocap::pipeline::ProcessOptions;
use vocap::pipeline::ring::{Overload, ring};
use vocap::pipeline::sync::{FrameSync, SyncConfig};
use vocap::pipeline::worker::FrameWorker;
use vocap::segment::Background;
use vocap::skeleton::Skeletonizer;
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::source::synthetic::render::Renderer;
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};
use vocap::source::{CameraFrame, FrameSet};

const CAMERAS: usize = 20;
const PERIOD_NS: u64 = 33_333_333;

fn bench_plumbing(c: &mut Criterion) {
    let image = Arc::new(RgbImage::new(1, 1));
    let mut g = c.benchmark_group("live");
    g.throughput(Throughput::Elements(1));
    g.bench_function("sync one 20-camera frame set", |b| {
        let mut sync = FrameSync::new(CAMERAS, SyncConfig::default());
        let mut k = 0u64;
        b.iter(|| {
            let now = Instant::now();
            let mut out = 0;
            for cam in 0..CAMERAS {
                let f = CameraFrame {
                    image: image.clone().into(),
                    frame: k as usize,
                    timestamp_ns: k * PERIOD_NS + cam as u64 * 1000,
                    sequence: Some(k),
                    jpeg: None,
                };
                out += sync.push(cam, f, now, now).len();
            }
            k += 1;
            black_box(out)
        })
    });
    g.bench_function("ring push under overload", |b| {
        let r = ring::<u64>(4, Overload::DropOldest);
        let mut i = 0;
        b.iter(|| {
            i += 1;
            black_box(r.push(i).len())
        })
    });
    g.finish();
}

fn bench_worker(c: &mut Criterion) {
    let stage = StageConfig::default();
    let cameras = stage_cameras(&stage).expect("default stage");
    let renderer = Renderer::new(cameras.clone(), stage.seed);
    let creature = Creature::new(CreatureKind::Quadruped, 1.0).expect("scale 1");
    let mut streams = synthetic_streams(&creature, &renderer, 30.0, 1, None);
    let set = FrameSet {
        index: 0,
        timestamp_ns: 0,
        frames: streams
            .iter_mut()
            .map(|s| s.next_frame().unwrap())
            .collect(),
    };
    let backgrounds: Vec<Background> = (0..cameras.len())
        .map(|i| {
            Background::from_plate(cameras[i].name.clone(), renderer.clean_plate(i, stage.seed))
        })
        .collect();
    let make = |skeleton: Option<Skeletonizer>| {
        FrameWorker::new(
            &ProcessOptions::default(),
            cameras.clone(),
            backgrounds.clone(),
            stage.volume,
            skeleton,
        )
        .expect("stages")
    };
    let skeletonizer = || Some(Skeletonizer::new(Default::default()).expect("defaults"));
    let worker = make(None);
    let full = make(skeletonizer());
    let coarse = make(skeletonizer()).with_skeleton_coarsening(2);
    let mut g = c.benchmark_group("live");
    g.sample_size(10);
    g.throughput(Throughput::Elements(1));
    g.bench_function(
        "worker: one 20x640x480 frame set, segment+carve+surface",
        |b| b.iter(|| black_box(worker.process(&set).expect("processes"))),
    );
    g.bench_function(
        "worker: one 20x640x480 frame set, through the skeleton at 128",
        |b| b.iter(|| black_box(full.process(&set).expect("processes"))),
    );
    g.bench_function(
        "worker: one 20x640x480 frame set, skeleton coarsened 2x (64)",
        |b| b.iter(|| black_box(coarse.process(&set).expect("processes"))),
    );
    g.finish();
}

criterion_group!(benches, bench_plumbing, bench_worker);
criterion_main!(benches);
