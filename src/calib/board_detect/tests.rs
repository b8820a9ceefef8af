//! Tests of the board detection driver: corner numbering from any
//! detector order, refusals, folder and session scans (with stand-in
//! finders: the OpenCV finder is tested in `calib::opencv`).

use super::*;
use crate::geometry::{Camera, RigidTransform};
use crate::source::synthetic::checkerboard::render::BoardRenderer;
use crate::source::synthetic::checkerboard::{CheckerboardConfig, board_motion, true_corners};
use crate::source::synthetic::stage::{StageConfig, stage_cameras};

fn spec() -> BoardSpec {
    BoardSpec {
        cols: 9,
        rows: 6,
        square: 0.05,
    }
}

/// A rendered view that shows the whole board, with its true corners.
fn rendered_view() -> (GrayImage, Vec<Point2>) {
    let stage = StageConfig {
        cameras: 4,
        ..StageConfig::default()
    };
    let board = CheckerboardConfig::default();
    let cameras: Vec<Camera> = stage_cameras(&stage).unwrap();
    let poses: Vec<RigidTransform> = board_motion(&board, &cameras, &stage.volume, 40, 0);
    let renderer = BoardRenderer::new(cameras.clone(), board.clone(), 0);
    for (f, pose) in poses.iter().enumerate() {
        for (c, cam) in cameras.iter().enumerate() {
            if let Some(corners) = true_corners(cam, &board, pose, 0.3) {
                let image = image::imageops::grayscale(&renderer.render(c, pose, f));
                return (image, corners);
            }
        }
    }
    panic!("no camera sees the whole board");
}

#[test]
fn corners_in_any_grid_order_are_numbered_as_the_board() {
    let (image, truth) = rendered_view();
    let s = spec();
    let (cols, rows) = (s.cols, s.rows);
    let reversed: Vec<Point2> = truth.iter().rev().copied().collect();
    let mirror_cols: Vec<Point2> = (0..cols * rows)
        .map(|k| truth[(k / cols) * cols + cols - 1 - k % cols])
        .collect();
    let mirror_rows: Vec<Point2> = (0..cols * rows)
        .map(|k| truth[(rows - 1 - k / cols) * cols + k % cols])
        .collect();
    for (name, order) in [
        ("as is", truth.clone()),
        ("turned 180 degrees", reversed),
        ("columns mirrored", mirror_cols),
        ("rows mirrored", mirror_rows),
    ] {
        let oriented = orient_corners(&image, &s, order).expect("decided");
        assert_eq!(oriented, truth, "{name}");
    }
}

#[test]
fn a_board_without_contrast_or_with_the_wrong_count_is_not_numbered() {
    let (_, truth) = rendered_view();
    let flat = GrayImage::from_pixel(640, 480, image::Luma([128]));
    assert_eq!(orient_corners(&flat, &spec(), truth.clone()), None);
    let (image, _) = rendered_view();
    assert_eq!(orient_corners(&image, &spec(), truth[1..].to_vec()), None);
}

#[test]
fn symmetric_boards_are_refused_naming_the_fix() {
    let err = check_board(&BoardSpec {
        cols: 8,
        rows: 6,
        square: 0.04,
    })
    .unwrap_err();
    assert!(err.to_string().contains("asymmetric"), "{err}");
    assert!(check_board(&spec()).is_ok());
    assert!(
        check_board(&BoardSpec {
            square: -1.0,
            ..spec()
        })
        .is_err()
    );
}

/// A finder that never finds a board.
struct Blind;

impl CornerFinder for Blind {
    fn find(&self, _: &GrayImage, _: &BoardSpec) -> Result<Option<Vec<Point2>>, String> {
        Ok(None)
    }
}

/// A finder that returns the given corners in every image, reversed.
struct Fixed(Vec<Point2>);

impl CornerFinder for Fixed {
    fn find(&self, _: &GrayImage, _: &BoardSpec) -> Result<Option<Vec<Point2>>, String> {
        Ok(Some(self.0.iter().rev().copied().collect()))
    }
}

#[test]
fn a_folder_of_mixed_sizes_is_refused_naming_the_camera_and_file() {
    let dir = tempfile::tempdir().unwrap();
    GrayImage::new(64, 48)
        .save(dir.path().join("a.png"))
        .unwrap();
    GrayImage::new(64, 48)
        .save(dir.path().join("b.png"))
        .unwrap();
    GrayImage::new(80, 48)
        .save(dir.path().join("c.png"))
        .unwrap();
    let err = detect_board_folder(dir.path(), "left", &spec(), &Blind, &|_, _| {}).unwrap_err();
    let message = err.to_string();
    assert!(
        message.contains("camera left") && message.contains("c.png") && message.contains("80x48"),
        "{message}"
    );
    let empty = tempfile::tempdir().unwrap();
    let err = detect_board_folder(empty.path(), "left", &spec(), &Blind, &|_, _| {}).unwrap_err();
    assert!(matches!(err, BoardDetectError::NoImages { .. }), "{err}");
}

#[test]
fn a_folder_scan_numbers_views_in_name_order() {
    let (image, truth) = rendered_view();
    let dir = tempfile::tempdir().unwrap();
    for name in ["02.png", "00.png", "01.png"] {
        image.save(dir.path().join(name)).unwrap();
    }
    std::fs::write(dir.path().join("notes.txt"), "not an image").unwrap();
    let footage = detect_board_folder(
        dir.path(),
        "cam",
        &spec(),
        &Fixed(truth.clone()),
        &|_, _| {},
    )
    .unwrap();
    let cam = &footage.cameras[0];
    assert_eq!((cam.images, cam.detected, cam.unordered), (3, 3, 0));
    assert_eq!(cam.image_size, image.dimensions());
    assert_eq!(
        cam.views.iter().map(|v| v.frame).collect::<Vec<_>>(),
        vec![0, 1, 2]
    );
    assert!(cam.views.iter().all(|v| v.corners == truth));
}

#[test]
fn a_session_without_any_board_leaves_every_camera_blind() {
    let dir = tempfile::tempdir().unwrap();
    let session_dir = dir.path().join("s");
    let options = crate::source::synthetic::checkerboard::CheckerboardSynthOptions {
        frames: 2,
        stage: StageConfig {
            cameras: 2,
            width: 160,
            height: 120,
            ..StageConfig::default()
        },
        ..Default::default()
    };
    crate::source::synthetic::checkerboard::synthesize_checkerboard_session(
        &options,
        &session_dir,
        &|_| {},
    )
    .unwrap();
    let session = Session::open(&session_dir).unwrap();
    let footage = detect_board_session(&session, &spec(), &Blind, &|_, _| {}).unwrap();
    assert_eq!(footage.blind_cameras(), vec!["cam00", "cam01"]);
    assert!(footage.cameras.iter().all(|c| c.images == 2));
    assert!(footage.observations().cameras.is_empty());
    assert!(footage.table().contains("no board found"));
}
