//! Tests of the synthetic checkerboard footage: the board, its motion, the
//! rendered images against the true corner projections, the session
//! written.

use super::*;
use crate::session::Calibration;
use crate::source::synthetic::stage::stage_cameras;
use image::RgbImage;

fn stage() -> StageConfig {
    StageConfig {
        cameras: 6,
        width: 320,
        height: 240,
        ..StageConfig::default()
    }
}

/// Where camera `cam` sees inner corner `k` of the board at `pose`, when
/// the printed face is towards it.
fn corner_pixel(
    cam: &Camera,
    board: &CheckerboardConfig,
    pose: &RigidTransform,
    k: usize,
) -> Option<Point2> {
    let normal = pose.apply_vector(&-Vector3::z());
    let p = pose.apply(&board.spec.object_points()[k]);
    if normal.dot(&(cam.centre() - p)) <= 0.0 {
        return None;
    }
    cam.project(&p).filter(|px| cam.in_image(px))
}

fn grey(image: &RgbImage, p: &Point2) -> f64 {
    let px = image.get_pixel(p.x.round() as u32, p.y.round() as u32);
    px.0.iter().map(|&c| c as f64).sum::<f64>() / 3.0
}

#[test]
fn symmetric_and_degenerate_boards_are_refused_with_the_reason() {
    let volume = StageConfig::default().volume;
    assert!(CheckerboardConfig::default().validate(&volume).is_ok());
    let symmetric = CheckerboardConfig {
        spec: BoardSpec {
            cols: 8,
            ..CheckerboardConfig::default().spec
        },
        ..CheckerboardConfig::default()
    };
    let message = symmetric.validate(&volume).unwrap_err().to_string();
    assert!(message.contains("asymmetric"), "{message}");
    let tiny = CheckerboardConfig {
        spec: BoardSpec {
            cols: 1,
            ..CheckerboardConfig::default().spec
        },
        ..CheckerboardConfig::default()
    };
    assert!(tiny.validate(&volume).is_err());
    let huge = CheckerboardConfig {
        spec: BoardSpec {
            square: 0.2,
            ..CheckerboardConfig::default().spec
        },
        ..CheckerboardConfig::default()
    };
    let message = huge.validate(&volume).unwrap_err().to_string();
    assert!(message.contains("does not turn inside"), "{message}");
}

#[test]
fn corners_are_named_by_row_and_column() {
    let board = CheckerboardConfig::default();
    assert_eq!(corner_name(&board, 0), "r0c0");
    assert_eq!(corner_name(&board, 10), "r1c1");
}

#[test]
fn the_board_stays_rigid_and_every_camera_sees_its_face_in_many_tilts() {
    let config = stage();
    let board = CheckerboardConfig::default();
    let cameras = stage_cameras(&config).unwrap();
    let poses = board_motion(&board, &cameras, &config.volume, 120, 0);
    for (i, pose) in poses.iter().enumerate() {
        let r = pose.rotation.matrix();
        assert!((r.determinant() - 1.0).abs() < 1e-9);
        assert!((r.transpose() * r - nalgebra::Matrix3::identity()).norm() < 1e-9);
        // The shared views' grid centre stays inside the volume.
        if board_shot(i, cameras.len()) == BoardShot::Shared {
            let c = pose.apply(&board.centre());
            assert!(config.volume.contains(&c), "{c:?}");
        }
    }
    for cam in &cameras {
        let full: Vec<f64> = poses
            .iter()
            .filter(|p| {
                (0..board.spec.corner_count()).all(|k| corner_pixel(cam, &board, p, k).is_some())
            })
            .map(|p| {
                let normal = p.apply_vector(&-Vector3::z());
                let to_cam = (cam.centre() - p.apply(&board.centre())).normalize();
                normal.dot(&to_cam).acos().to_degrees()
            })
            .collect();
        assert!(full.len() >= 20, "{}: {} full views", cam.name, full.len());
        let (lo, hi) = full
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &t| (a.min(t), b.max(t)));
        assert!(
            lo < 25.0 && hi > 50.0,
            "{}: tilts {lo:.0}..{hi:.0}",
            cam.name
        );
    }
}

#[test]
fn every_camera_gets_tilted_close_ups_that_cover_its_image_at_a_range_of_distances() {
    let config = stage();
    let board = CheckerboardConfig::default();
    let cameras = stage_cameras(&config).unwrap();
    let frames = 120;
    let poses = board_motion(&board, &cameras, &config.volume, frames, 0);
    let grid = 10;
    for (c, cam) in cameras.iter().enumerate() {
        let mut cells = vec![false; grid * grid];
        let mut spans = Vec::new();
        let mut close_ups = 0;
        for (i, pose) in poses.iter().enumerate() {
            if board_shot(i, cameras.len())
                != (BoardShot::CloseUp {
                    camera: c,
                    pass: close_ups,
                })
            {
                continue;
            }
            close_ups += 1;
            let corners = true_corners(cam, &board, pose, 0.0)
                .unwrap_or_else(|| panic!("{}: close-up {i} does not show the board", cam.name));
            let normal = pose.apply_vector(&-Vector3::z());
            let to_cam = (cam.centre() - pose.apply(&board.centre())).normalize();
            let tilt = normal.dot(&to_cam).acos().to_degrees();
            assert!(
                (19.0..=51.0).contains(&tilt),
                "{}: close-up {i} tilted {tilt:.1} degrees",
                cam.name
            );
            let (xs, xe) = corners
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.x), b.max(p.x)));
            spans.push((xe - xs) / cam.width as f64);
            for p in &corners {
                let gx = (p.x / cam.width as f64 * grid as f64) as usize;
                let gy = (p.y / cam.height as f64 * grid as f64) as usize;
                cells[gy.min(grid - 1) * grid + gx.min(grid - 1)] = true;
            }
        }
        // Two thirds of the frames are close-ups, shared out in turn.
        assert!(
            close_ups >= 2 * frames / 3 / cameras.len(),
            "{}: {close_ups}",
            cam.name
        );
        let coverage = cells.iter().filter(|&&x| x).count() as f64 / (grid * grid) as f64;
        assert!(
            coverage > 0.6,
            "{}: close-ups cover {coverage:.2}",
            cam.name
        );
        let (lo, hi) = spans
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &t| (a.min(t), b.max(t)));
        assert!(lo < 0.3 && hi > 0.4, "{}: spans {lo:.2}..{hi:.2}", cam.name);
    }
}

#[test]
fn rendered_squares_are_dark_and_light_where_the_truth_puts_them() {
    let config = stage();
    let board = CheckerboardConfig::default();
    let cameras = stage_cameras(&config).unwrap();
    let poses = board_motion(&board, &cameras, &config.volume, 60, 1);
    let renderer = BoardRenderer::new(cameras.clone(), board.clone(), 1);
    let mut checked = 0;
    for (f, pose) in poses.iter().enumerate().step_by(7) {
        for (c, cam) in cameras.iter().enumerate() {
            if true_corners(cam, &board, pose, 0.3).is_none() {
                continue;
            }
            let image = renderer.render(c, pose, f);
            // The square inside corners 0, 1, cols, cols + 1 is dark; the
            // last one (diagonally opposite) is light.
            let centre = |i: usize| {
                let q =
                    board.spec.object_points()[i] + Vector3::new(0.5, 0.5, 0.0) * board.spec.square;
                cam.project(&pose.apply(&q)).unwrap()
            };
            let first = grey(&image, &centre(0));
            let last = grey(
                &image,
                &centre(board.spec.corner_count() - board.spec.cols - 2),
            );
            assert!(first < 80.0, "camera {c} frame {f}: first square {first}");
            assert!(last > 160.0, "camera {c} frame {f}: last square {last}");
            checked += 1;
        }
    }
    assert!(checked >= 10, "{checked} views checked");
}

#[test]
fn edges_are_antialiased_and_the_image_is_noisy() {
    let config = stage();
    let board = CheckerboardConfig::default();
    let cameras = stage_cameras(&config).unwrap();
    let poses = board_motion(&board, &cameras, &config.volume, 60, 2);
    let renderer = BoardRenderer::new(cameras.clone(), board.clone(), 2);
    let (f, c) = (0..60)
        .flat_map(|f| (0..cameras.len()).map(move |c| (f, c)))
        .find(|&(f, c)| corner_pixel(&cameras[c], &board, &poses[f], 0).is_some())
        .expect("some camera sees the board");
    let a = renderer.render(c, &poses[f], f);
    let b = renderer.render(c, &poses[f], f + 1);
    // Pixels on the board strictly between the print's dark and light
    // levels (beyond the noise): partial coverage at the edges.
    let mut between = 0;
    for k in 0..board.spec.corner_count() {
        let p = corner_pixel(&cameras[c], &board, &poses[f], k).unwrap();
        let g = grey(&a, &p);
        if g > 60.0 && g < 180.0 {
            between += 1;
        }
    }
    assert!(between > board.spec.corner_count() / 2, "{between}");
    // The same view in another frame differs only by sensor noise.
    let diff: Vec<i16> = a
        .as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(&x, &y)| x as i16 - y as i16)
        .collect();
    assert!(diff.iter().any(|&d| d != 0));
    assert!(diff.iter().all(|&d| d.abs() <= 8));
}

#[test]
fn a_synthetic_board_session_holds_the_prior_and_the_truth_sits_beside_it() {
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("board");
    let options = CheckerboardSynthOptions {
        frames: 3,
        stage: StageConfig {
            cameras: 3,
            width: 160,
            height: 120,
            ..StageConfig::default()
        },
        ..CheckerboardSynthOptions::default()
    };
    let report = synthesize_checkerboard_session(&options, &session, &|_| {}).unwrap();
    assert_eq!(report.frames, 3);
    let opened = crate::session::Session::open(&session).unwrap();
    assert_eq!(opened.camera_count(), 3);
    assert!(opened.has_frame(2, 2));
    let truth = Calibration::load(&report.calibration_truth_path).unwrap();
    let prior = opened.calibration().unwrap();
    for (t, p) in truth.cameras.iter().zip(&prior.cameras) {
        let focal = (p.fx() / t.fx() - 1.0).abs();
        assert!(focal > 0.004 && focal < 0.013, "{}: {focal}", t.name);
    }
    let board_truth = Truth::load(&report.truth_path).unwrap();
    assert_eq!(board_truth.creature, CHECKERBOARD_CREATURE);
    assert_eq!(board_truth.tip_names.len(), 54);
    assert_eq!(board_truth.frames.len(), 3);
}
