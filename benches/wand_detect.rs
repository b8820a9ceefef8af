//! Wand marker detection (`calib::detect`) at full size: one
//! frame set of the twenty-camera synthetic stage at 640x480 showing the
//! wand, detected in every camera (rayon over cameras, as
//! `detect_session` runs), and one camera alone; plus rendering a wand
//! frame set (`vocap synth --calibration wand`).
//!
//! Run: `cargo bench --bench wand_detect`.

use criterion::{Criterion, criterion_group, criterion_main};
use rayon::prelude::*;
use std::hint::black_box;
use vocap::calib::detect::WandDetector;
use vocap::source::synthetic::render::Renderer;
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};
use vocap::source::synthetic::wand::{WandConfig, wand_motion};

fn detect(c: &mut Criterion) {
    let stage = StageConfig::default();
    let cameras = stage_cameras(&stage).expect("default stage");
    let wand = WandConfig::default();
    let pose = wand_motion(&wand, &stage.volume, 600, 0)[123];
    let renderer = Renderer::new(cameras, stage.seed).emissive();
    let bones = pose.bones(&wand);
    let images = renderer.render_frame_set(&bones, 123);
    let detector = WandDetector::default();
    assert!(images.iter().all(|im| detector.process(im).is_ok()));
    let mut group = c.benchmark_group("wand_detect");
    group.bench_function("frame_set_20cams_640x480", |b| {
        b.iter(|| {
            black_box(&images)
                .par_iter()
                .map(|im| detector.process(im).is_ok())
                .filter(|ok| *ok)
                .count()
        })
    });
    group.bench_function("one_camera_640x480", |b| {
        b.iter(|| detector.process(black_box(&images[0])))
    });
    group.bench_function("render_frame_set_20cams_640x480", |b| {
        b.iter(|| renderer.render_frame_set(black_box(&bones), 123))
    });
    group.finish();
}

criterion_group!(benches, detect);
criterion_main!(benches);
