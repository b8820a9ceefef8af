//! The checkerboard extrinsics solve at full size: the
//! twenty-camera synthetic stage, an 8x6 board moved through 200 poses
//! (0.3 px noise), solved end to end by `solve_board` (per-view poses,
//! pose graph, bundle adjustment, outlier rounds, report), from the true
//! intrinsics and with intrinsics initialized from the board and refined.
//!
//! Run: `cargo bench --bench calib_board`. On the
//! shared 2-core machine under load (load average ~18): 0.89 s from the
//! true intrinsics, 1.98 s with intrinsics from the board.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;
use vocap::calib::board::{BoardOptions, solve_board};
use vocap::calib::synthetic::{BoardMotion, synthesize_board};
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};

fn board(c: &mut Criterion) {
    let truth = stage_cameras(&StageConfig::default()).expect("default stage");
    let motion = BoardMotion::default();
    let synth = synthesize_board(&truth, &motion);
    let options = BoardOptions::default();
    let mut group = c.benchmark_group("board");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(20));
    group.bench_function("20cams_200poses", |b| {
        b.iter(|| {
            solve_board(
                black_box(&synth.observations),
                &motion.spec,
                Some(&truth),
                &options,
            )
            .expect("solves")
        })
    });
    group.bench_function("20cams_200poses_intrinsics_from_board", |b| {
        b.iter(|| {
            solve_board(black_box(&synth.observations), &motion.spec, None, &options)
                .expect("solves")
        })
    });
    group.finish();
}

criterion_group!(benches, board);
criterion_main!(benches);
