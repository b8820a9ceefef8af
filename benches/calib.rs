//! Wand bundle adjustment at full size: the twenty-camera
//! synthetic stage, a wand waved for 600 frames (0.3 px noise), solved end
//! to end by `solve_wand` (initialization, bundle adjustment, outlier
//! rounds, report), with the prior's intrinsics fixed and refined from a
//! prior off by up to 1% in focal length. Target: <= 5 s.
//!
//! Run: `cargo bench --bench calib`.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;
use vocap::calib::solve::{WandOptions, solve_wand};
use vocap::calib::synthetic::{WandMotion, synthesize_wand, unposed_prior};
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};

fn wand(c: &mut Criterion) {
    let truth = stage_cameras(&StageConfig::default()).expect("default stage");
    let synth = synthesize_wand(&truth, &WandMotion::default());
    let exact = unposed_prior(&truth, 0.0, 0.0, 7);
    let rough = unposed_prior(&truth, 0.01, 3.0, 7);
    let mut group = c.benchmark_group("wand");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(30));
    group.bench_function("20cams_600frames", |b| {
        b.iter(|| {
            solve_wand(
                black_box(&synth.observations),
                &exact,
                &WandOptions::default(),
            )
            .expect("solves")
        })
    });
    let refine = WandOptions {
        refine_intrinsics: true,
        ..WandOptions::default()
    };
    group.bench_function("20cams_600frames_refine_intrinsics", |b| {
        b.iter(|| solve_wand(black_box(&synth.observations), &rough, &refine).expect("solves"))
    });
    group.finish();
}

criterion_group!(benches, wand);
criterion_main!(benches);
