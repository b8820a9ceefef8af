//! Benchmark of segmentation (DESIGN.md stage 1): one synthetic frame set
//! of the thesis' stage (20 cameras at 640x480) showing the quadruped,
//! segmented against clean plates with the default configuration.
//! Throughput is in frame sets per second; the target is under 10 ms per
//! frame set (> 100 frame sets/s) on a 2-core machine, well under half of
//! the 33 ms per-frame budget. Also: one camera's background as the
//! temporal median of ten empty 640x480 frames (a one-off at start-up).
//!
//! Run: `cargo bench --bench segment`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::sync::Arc;
use vocap::segment::{Background, SegmentConfig, Segmenter};
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::source::synthetic::render::Renderer;
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};
use vocap::source::{CameraFrame, FrameSet};

fn bench_segment(c: &mut Criterion) {
    let renderer = Renderer::new(
        stage_cameras(&StageConfig::default()).expect("default stage"),
        1,
    );
    let pose = Creature::new(CreatureKind::Quadruped, 1.0)
        .expect("scale 1")
        .pose(1.0);
    let frames = renderer
        .render_frame_set(&pose.bones, 7)
        .into_iter()
        .map(|image| {
            Some(CameraFrame {
                image: Arc::new(image).into(),
                frame: 7,
                timestamp_ns: 0,
                sequence: None,
                jpeg: None,
            })
        })
        .collect();
    let set = FrameSet {
        index: 7,
        timestamp_ns: 0,
        frames,
    };
    let backgrounds = renderer
        .cameras()
        .iter()
        .enumerate()
        .map(|(i, cam)| Background::from_plate(cam.name.clone(), renderer.clean_plate(i, 99)))
        .collect();
    let segmenter = Segmenter::new(SegmentConfig::default(), backgrounds);
    let mut group = c.benchmark_group("segment");
    group.throughput(Throughput::Elements(1));
    group.bench_function("frame_set_20x640x480", |b| {
        b.iter(|| black_box(segmenter.process(black_box(&set)).expect("sizes match")))
    });
    // The background of one camera from ten empty frames.
    let empty: Vec<_> = (0..10).map(|i| renderer.render(0, &[], i)).collect();
    let refs: Vec<_> = empty.iter().collect();
    group.bench_function("median_10x640x480", |b| {
        b.iter(|| black_box(Background::median("cam00", black_box(&refs)).expect("same sizes")))
    });
    group.finish();
}

criterion_group!(benches, bench_segment);
criterion_main!(benches);
