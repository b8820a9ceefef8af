//! Checkerboard detection (`calib::board_detect` with the OpenCV corner
//! finder, cargo feature `opencv`) per image at full size: one
//! 640x480 image of the synthetic twenty-camera stage showing the whole 9x6
//! board, searched by `findChessboardCornersSB` (the default: exhaustive
//! search, no super-resolution), by SB with super-resolution as well
//! (`CALIB_CB_ACCURACY`, `vocap calibrate checkerboard --exhaustive`, the
//! default before), and by the classic detector, each followed by
//! `cornerSubPix` and the corner numbering; one image without the board
//! (the back of the board); and rendering a board frame set (`vocap synth
//! --calibration checkerboard`).
//!
//! Run: `cargo bench --features opencv --bench board_detect`.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vocap::calib::board_detect::{ImageDetection, detect_image};
use vocap::calib::opencv::{FinderConfig, FinderMethod, OpencvCornerFinder};
use vocap::source::synthetic::checkerboard::render::BoardRenderer;
use vocap::source::synthetic::checkerboard::{CheckerboardConfig, board_motion, true_corners};
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};

fn detect(c: &mut Criterion) {
    let stage = StageConfig::default();
    let cameras = stage_cameras(&stage).expect("default stage");
    let board = CheckerboardConfig::default();
    let spec = board.spec;
    let poses = board_motion(&board, &cameras, &stage.volume, 300, 0);
    let renderer = BoardRenderer::new(cameras.clone(), board.clone(), 0);
    let sb = OpencvCornerFinder::default();
    let classic = OpencvCornerFinder::new(FinderConfig {
        method: FinderMethod::Classic,
        ..FinderConfig::default()
    });
    let sb_upsampled = OpencvCornerFinder::new(FinderConfig {
        super_resolution: true,
        ..FinderConfig::default()
    });
    let finders = [&sb, &sb_upsampled, &classic];
    // The first head-on view every finder finds the board in (the classic
    // detector misses the steeper and the closest ones).
    let (frame, camera, with_board) = (0..poses.len())
        .flat_map(|f| (0..cameras.len()).map(move |c| (f, c)))
        .filter(|&(f, c)| true_corners(&cameras[c], &board, &poses[f], 0.5).is_some())
        .find_map(|(f, c)| {
            let grey = image::imageops::grayscale(&renderer.render(c, &poses[f], f));
            finders
                .iter()
                .all(|finder| {
                    matches!(
                        detect_image(&grey, &spec, *finder),
                        Ok(ImageDetection::Found(_))
                    )
                })
                .then_some((f, c, grey))
        })
        .expect("a head-on view every finder finds");
    let back = (0..cameras.len())
        .find(|&c| {
            true_corners(&cameras[c], &board, &poses[frame], -2.0).is_some()
                && true_corners(&cameras[c], &board, &poses[frame], 0.0).is_none()
        })
        .unwrap_or((camera + cameras.len() / 2) % cameras.len());
    let without = image::imageops::grayscale(&renderer.render(back, &poses[frame], frame));
    let mut group = c.benchmark_group("board_detect");
    group.sample_size(20);
    group.bench_function("sb_board_640x480", |b| {
        b.iter(|| detect_image(black_box(&with_board), &spec, &sb))
    });
    group.bench_function("sb_upsampled_board_640x480", |b| {
        b.iter(|| detect_image(black_box(&with_board), &spec, &sb_upsampled))
    });
    group.bench_function("classic_board_640x480", |b| {
        b.iter(|| detect_image(black_box(&with_board), &spec, &classic))
    });
    group.bench_function("sb_no_board_640x480", |b| {
        b.iter(|| detect_image(black_box(&without), &spec, &sb))
    });
    group.bench_function("sb_upsampled_no_board_640x480", |b| {
        b.iter(|| detect_image(black_box(&without), &spec, &sb_upsampled))
    });
    group.bench_function("classic_no_board_640x480", |b| {
        b.iter(|| detect_image(black_box(&without), &spec, &classic))
    });
    group.bench_function("render_frame_set_20cams_640x480", |b| {
        b.iter(|| renderer.render_frame_set(black_box(&poses[frame]), frame))
    });
    group.finish();
}

criterion_group!(benches, detect);
criterion_main!(benches);
