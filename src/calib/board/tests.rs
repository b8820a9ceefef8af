//! The board solver's claims on the synthetic stage, at reduced sizes (the
//! full 20- and 32-camera figures come from `examples/board_accuracy.rs`).

use super::plane::{board_pose, focal_from_homographies, homography, plane_points};
use super::{BoardOptions, BoardSolution, BoardSpec, solve_board};
use crate::calib::synthetic::{BoardMotion, SyntheticBoard, synthesize_board};
use crate::geometry::align::umeyama;
use crate::geometry::{Camera, Point2, RigidTransform, Vector3};
use crate::source::synthetic::stage::{StageConfig, stage_cameras};
use nalgebra::{Rotation3, Vector2};

fn stage(cameras: usize) -> Vec<Camera> {
    stage_cameras(&StageConfig {
        cameras,
        ..StageConfig::default()
    })
    .expect("valid stage")
}

fn board(truth: &[Camera], frames: usize, noise_px: f64) -> SyntheticBoard {
    synthesize_board(
        truth,
        &BoardMotion {
            frames,
            noise_px,
            ..BoardMotion::default()
        },
    )
}

/// Largest camera-centre error after the best similarity alignment onto
/// the truth, session units.
fn centre_error(solved: &[Camera], truth: &[Camera]) -> f64 {
    let from: Vec<_> = solved.iter().map(Camera::centre).collect();
    let to: Vec<_> = truth.iter().map(Camera::centre).collect();
    let s = umeyama(&from, &to, true).expect("rig is not degenerate");
    from.iter()
        .zip(&to)
        .map(|(a, b)| (s.apply(a) - b).norm())
        .fold(0.0, f64::max)
}

fn focal_error(solved: &[Camera], truth: &[Camera]) -> f64 {
    solved
        .iter()
        .zip(truth)
        .flat_map(|(s, t)| [(s.fx() / t.fx() - 1.0).abs(), (s.fy() / t.fy() - 1.0).abs()])
        .fold(0.0, f64::max)
}

#[test]
fn board_specs_parse_and_bad_ones_say_what_is_wrong() {
    let spec = BoardSpec::parse("9x6:0.04").expect("parses");
    assert_eq!((spec.cols, spec.rows, spec.square), (9, 6, 0.04));
    let points = spec.object_points();
    assert_eq!(points.len(), 54);
    assert_eq!(points[9 + 2], crate::geometry::Point3::new(0.08, 0.04, 0.0));
    for (text, needle) in [
        ("9x6", "`:`"),
        ("9-6:0.04", "`x`"),
        ("ax6:0.04", "columns `a`"),
        ("9x6:-1", "not a positive length"),
        ("1x6:0.04", "at least 2x2"),
    ] {
        let err = BoardSpec::parse(text).expect_err(text).to_string();
        assert!(err.contains(text) && err.contains(needle), "{err}");
    }
}

#[test]
fn a_homography_maps_the_board_and_its_pose_is_recovered_exactly() {
    let truth = stage(4);
    let cam = &truth[1];
    let spec = BoardMotion::default().spec;
    let object = spec.object_points();
    let pose = RigidTransform::new(
        Rotation3::new(Vector3::new(0.3, -0.4, 0.2)),
        Vector3::new(-0.1, 0.05, 1.6),
    );
    let view = Camera {
        pose,
        ..cam.clone()
    };
    let corners: Vec<Point2> = object.iter().map(|x| view.project(x).unwrap()).collect();
    let image: Vec<Vector2<f64>> = corners.iter().map(|p| p.coords).collect();
    let plane = plane_points(&object);
    let h = homography(&plane, &image).expect("homography");
    // Distortion aside the homography is close; the refined pose is exact.
    let (solved, rms) = board_pose(cam, &object, &corners, 1.0).expect("pose");
    assert!(rms < 1e-6, "rms {rms}");
    assert!((solved.translation - pose.translation).norm() < 1e-7);
    assert!(solved.rotation.rotation_to(&pose.rotation).angle() < 1e-7);
    assert!(h.iter().all(|v| v.is_finite()));
}

#[test]
fn focal_lengths_come_from_three_tilted_views_and_not_from_parallel_ones() {
    let mut cam = stage(1).remove(0);
    cam.lens = crate::geometry::LensModel::ideal();
    cam.matrix[(0, 2)] = 0.5 * (cam.width as f64 - 1.0);
    cam.matrix[(1, 2)] = 0.5 * (cam.height as f64 - 1.0);
    let object = BoardMotion::default().spec.object_points();
    let plane = plane_points(&object);
    let h_of = |rot: Vector3| {
        let view = Camera {
            pose: RigidTransform::new(Rotation3::new(rot), Vector3::new(-0.15, -0.1, 1.5)),
            ..cam.clone()
        };
        let image: Vec<Vector2<f64>> = object
            .iter()
            .map(|x| view.project(x).unwrap().coords)
            .collect();
        homography(&plane, &image).unwrap()
    };
    let centre = Vector2::new(cam.cx(), cam.cy());
    let tilted: Vec<_> = [
        Vector3::new(0.5, 0.1, 0.0),
        Vector3::new(-0.2, 0.6, 0.3),
        Vector3::new(0.3, -0.4, -0.2),
    ]
    .into_iter()
    .map(h_of)
    .collect();
    let (fx, fy) = focal_from_homographies(&tilted, centre).expect("focal");
    assert!((fx / cam.fx() - 1.0).abs() < 1e-6 && (fy / cam.fy() - 1.0).abs() < 1e-6);
    let parallel: Vec<_> = (0..3)
        .map(|k| h_of(Vector3::new(0.0, 0.0, k as f64)))
        .collect();
    assert!(focal_from_homographies(&parallel, centre).is_err());
    assert!(
        focal_from_homographies(&tilted[..2], centre)
            .expect_err("two views")
            .contains("at least 3")
    );
}

fn assert_accurate(solution: &BoardSolution, truth: &[Camera], noise: f64, refined: bool) {
    let r = &solution.report;
    let injected = noise * std::f64::consts::SQRT_2;
    assert!(
        (r.rms_px / injected - 1.0).abs() < 0.15,
        "rms {:.4} px vs injected {:.4} px\n{}",
        r.rms_px,
        injected,
        r.table()
    );
    let centres = centre_error(&solution.cameras, truth);
    assert!(
        centres < 0.002,
        "camera centres off by up to {:.2} mm",
        centres * 1e3
    );
    if refined {
        let focal = focal_error(&solution.cameras, truth);
        assert!(
            focal < 0.005,
            "focal lengths off by up to {:.3}%",
            focal * 100.0
        );
    }
}

#[test]
fn twelve_cameras_with_exact_intrinsics_are_recovered_to_the_noise() {
    let truth = stage(12);
    let synth = board(&truth, 80, 0.3);
    let solution = solve_board(
        &synth.observations,
        &BoardMotion::default().spec,
        Some(&truth),
        &BoardOptions::default(),
    )
    .expect("solves");
    assert_accurate(&solution, &truth, 0.3, false);
    let r = &solution.report;
    assert!(r.converged && !r.refined_intrinsics);
    assert!(
        r.validation_rms_px.is_some() && r.board_rigidity_mm.is_some(),
        "{}",
        r.table()
    );
    assert_eq!(solution.cameras.len(), 12);
}
