//! Tests of the OpenCV path on rendered board footage with known truth:
//! the corner finder's accuracy and numbering, the intrinsics' accuracy,
//! outlier rejection, refusals.

use super::*;
use crate::calib::board::{BoardSpec, BoardView};
use crate::calib::board_detect::{CornerFinder, orient_corners};
use crate::geometry::{Camera, Point2};
use crate::source::synthetic::checkerboard::render::BoardRenderer;
use crate::source::synthetic::checkerboard::{CheckerboardConfig, board_motion, true_corners};
use crate::source::synthetic::stage::{StageConfig, stage_cameras};

fn spec(board: &CheckerboardConfig) -> BoardSpec {
    board.spec
}

/// One detected view: numbered corners, true corners, frame.
type Detected = (Vec<Point2>, Vec<Point2>, usize);

/// Rendered views of camera 0 of a small stage: (detected, truth) pairs
/// where the SB finder found the board, and the number of views that show
/// the whole board from the front.
fn detected_views(frames: usize) -> (Camera, Vec<Detected>, usize) {
    let stage = StageConfig {
        cameras: 3,
        ..StageConfig::default()
    };
    let board = CheckerboardConfig::default();
    let cameras = stage_cameras(&stage).unwrap();
    let poses = board_motion(&board, &cameras, &stage.volume, frames, 4);
    let renderer = BoardRenderer::new(cameras.clone(), board.clone(), 4);
    let finder = OpencvCornerFinder::default();
    let mut out = Vec::new();
    let mut shown = 0;
    for (f, pose) in poses.iter().enumerate() {
        let Some(truth) = true_corners(&cameras[0], &board, pose, 0.35) else {
            continue;
        };
        shown += 1;
        let image = image::imageops::grayscale(&renderer.render(0, pose, f));
        if let Some(raw) = finder.find(&image, &spec(&board)).unwrap() {
            let oriented = orient_corners(&image, &spec(&board), raw).expect("numbered");
            out.push((oriented, truth, f));
        }
    }
    (cameras[0].clone(), out, shown)
}

#[test]
fn the_sb_finder_finds_rendered_corners_to_a_tenth_of_a_pixel_numbered_as_the_board() {
    // Steep views (up to 70 degrees) are the worst: up to ~0.8 px there.
    let (_, views, shown) = detected_views(60);
    assert!(
        views.len() * 10 >= shown * 8,
        "found {} of {shown} front views",
        views.len()
    );
    let errors: Vec<f64> = views
        .iter()
        .flat_map(|(d, t, _)| d.iter().zip(t).map(|(a, b)| (a - b).norm()))
        .collect();
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let max = errors.iter().copied().fold(0.0, f64::max);
    assert!(
        mean < 0.1 && max < 1.0,
        "mean {mean:.3} px, max {max:.3} px"
    );
}

#[test]
fn intrinsics_from_rendered_views_match_the_truth_and_a_corrupted_view_is_rejected() {
    let (truth, views, _) = detected_views(90);
    let board = CheckerboardConfig::default();
    let object = spec(&board).object_points();
    let mut views: Vec<BoardView> = views
        .into_iter()
        .map(|(corners, _, frame)| BoardView { frame, corners })
        .collect();
    assert!(views.len() >= 10, "{} views", views.len());
    // One view's corners displaced by a few pixels each (a mis-detection).
    let bad_frame = views[3].frame;
    for (k, p) in views[3].corners.iter_mut().enumerate() {
        p.x += if k % 2 == 0 { 3.0 } else { -3.0 };
    }
    let solution = calibrate_intrinsics(
        "cam00",
        (truth.width, truth.height),
        &object,
        &views,
        &IntrinsicsConfig::default(),
    )
    .unwrap();
    let report = &solution.report;
    // The corrupted view is rejected; so may be a few steep views whose
    // detections are off by more than 3x the median view's error.
    assert!(
        report
            .views
            .iter()
            .any(|v| v.frame == bad_frame && v.rejected)
    );
    assert!(
        report.views_rejected * 5 <= views.len(),
        "{} of {} views rejected",
        report.views_rejected,
        views.len()
    );
    assert!(!solution.kept.contains(&bad_frame));
    let focal = (0.5 * (report.focal_px[0] + report.focal_px[1]) / truth.fx() - 1.0).abs();
    assert!(focal < 0.005, "focal off by {:.3}%", 100.0 * focal);
    assert!(report.rms_px < 0.2, "rms {}", report.rms_px);
    assert!(report.coverage > 0.1 && report.coverage <= 1.0);
    assert_eq!(solution.board_poses.len(), report.views_used);
}

#[test]
fn too_few_views_and_wrong_corner_counts_are_refused_naming_the_camera() {
    let object = BoardSpec {
        cols: 9,
        rows: 6,
        square: 0.05,
    }
    .object_points();
    let view = |frame, n| BoardView {
        frame,
        corners: vec![Point2::new(1.0, 1.0); n],
    };
    let err = calibrate_intrinsics(
        "left",
        (640, 480),
        &object,
        &[view(0, 54), view(1, 54)],
        &IntrinsicsConfig::default(),
    )
    .unwrap_err();
    assert!(
        matches!(err, OpencvError::TooFewViews { views: 2, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("camera left"));
    let err = calibrate_intrinsics(
        "left",
        (640, 480),
        &object,
        &[view(7, 53)],
        &IntrinsicsConfig::default(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("frame 7"), "{err}");
}

#[test]
fn an_image_without_a_board_gives_no_corners() {
    let finder = OpencvCornerFinder::default();
    let flat = image::GrayImage::from_pixel(320, 240, image::Luma([120]));
    let spec = BoardSpec {
        cols: 9,
        rows: 6,
        square: 0.05,
    };
    assert_eq!(finder.find(&flat, &spec).unwrap(), None);
}
