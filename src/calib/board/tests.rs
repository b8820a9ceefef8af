//! The board solver's claims on the synthetic stage, at reduced sizes (the
//! full 20- and 32-camera figures come from `examples/board_accuracy.rs`).

use super::plane::{board_pose, focal_from_homographies, homography, plane_points};
use super::{BoardOptions, BoardSolution, BoardSpec, solve_board};
use crate::calib::CalibError;
use crate::calib::accuracy::{Alignment, focal_errors, rig_accuracy};
use crate::calib::synthetic::{BoardMotion, SyntheticBoard, synthesize_board};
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
    let centres = rig_accuracy(&solution.cameras, truth, Alignment::Similarity)
        .expect("the truth's cameras")
        .centre_max;
    assert!(
        centres < 0.002,
        "camera centres off by up to {:.2} mm",
        centres * 1e3
    );
    if refined {
        let focal = focal_errors(&solution.cameras, truth)
            .expect("the truth's cameras")
            .0;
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

fn twelve() -> (Vec<Camera>, SyntheticBoard) {
    let truth = stage(12);
    let synth = board(&truth, 80, 0.3);
    (truth, synth)
}

fn spec() -> BoardSpec {
    BoardMotion::default().spec
}

#[test]
fn cameras_that_never_see_the_home_pose_are_chained_through_other_poses() {
    let (truth, synth) = twelve();
    let obs = &synth.observations;
    // The frame seen by the fewest cameras (two at least) as home.
    let seen = |f: usize| {
        obs.views
            .iter()
            .filter(|v| v.iter().any(|x| x.frame == f))
            .count()
    };
    let home = (0..80)
        .filter(|&f| seen(f) >= 2)
        .min_by_key(|&f| (seen(f), f))
        .unwrap();
    assert!(seen(home) < 6, "most cameras never see the home pose");
    let options = BoardOptions {
        home_frame: Some(home),
        ..BoardOptions::default()
    };
    let solution = solve_board(obs, &spec(), Some(&truth), &options).expect("solves");
    assert_eq!(solution.home_frame, home);
    assert_eq!(solution.cameras.len(), 12);
    assert_accurate(&solution, &truth, 0.3, false);
    // The world frame is the home board pose: the cameras that saw it map
    // its corners where they saw them.
    let object = spec().object_points();
    for (c, cam) in solution.cameras.iter().enumerate() {
        if let Some(view) = obs.views[c].iter().find(|v| v.frame == home) {
            let worst = object
                .iter()
                .zip(&view.corners)
                .map(|(x, px)| (cam.project(x).unwrap() - px).norm())
                .fold(0.0, f64::max);
            assert!(worst < 3.0, "{}: {worst} px", cam.name);
        }
    }
}

#[test]
fn the_default_home_frame_is_the_earliest_seen_by_the_most_cameras() {
    let (truth, synth) = twelve();
    let obs = &synth.observations;
    let seen = |f: usize| {
        obs.views
            .iter()
            .filter(|v| v.iter().any(|x| x.frame == f))
            .count()
    };
    let most = (0..80).map(seen).max().unwrap();
    let expected = (0..80).find(|&f| seen(f) == most).unwrap();
    let solution =
        solve_board(obs, &spec(), Some(&truth), &BoardOptions::default()).expect("solves");
    assert_eq!(solution.home_frame, expected);
    assert_eq!(solution.report.home_frame, Some(expected));
    let home = solution
        .board_poses
        .iter()
        .find(|p| p.frame == expected)
        .unwrap();
    assert_eq!(home.pose, RigidTransform::identity());
}

#[test]
fn a_camera_without_views_is_left_out_and_named() {
    let (truth, mut synth) = twelve();
    synth.observations.views[3].clear();
    let solution = solve_board(
        &synth.observations,
        &spec(),
        Some(&truth),
        &BoardOptions::default(),
    )
    .expect("the rest still connect");
    assert_eq!(solution.excluded, vec!["cam03".to_string()]);
    assert_eq!(solution.report.excluded, vec!["cam03".to_string()]);
    assert!(solution.cameras.iter().all(|c| c.name != "cam03"));
    let rest: Vec<Camera> = truth
        .iter()
        .filter(|c| c.name != "cam03")
        .cloned()
        .collect();
    assert_accurate(&solution, &rest, 0.3, false);
}

#[test]
fn a_view_with_the_wrong_corner_count_names_camera_and_frame() {
    let (truth, mut synth) = twelve();
    let frame = synth.observations.views[5][2].frame;
    synth.observations.views[5][2].corners.pop();
    let err = solve_board(
        &synth.observations,
        &spec(),
        Some(&truth),
        &BoardOptions::default(),
    )
    .expect_err("47 corners");
    assert_eq!(
        err,
        CalibError::CornerCount {
            camera: "cam05".into(),
            frame,
            found: 47,
            expected: 48
        }
    );
    assert!(
        err.to_string().contains("cam05") && err.to_string().contains(&format!("frame {frame}"))
    );
}

#[test]
fn corners_outside_the_image_point_at_mixed_image_sizes() {
    let (truth, mut synth) = twelve();
    let frame = synth.observations.views[2][0].frame;
    for p in &mut synth.observations.views[2][0].corners {
        p.x *= 2.0;
        p.y *= 2.0;
    }
    let err = solve_board(
        &synth.observations,
        &spec(),
        Some(&truth),
        &BoardOptions::default(),
    )
    .expect_err("a 1280x960 view for a 640x480 camera");
    let text = err.to_string();
    assert!(
        text.contains("cam02")
            && text.contains(&format!("frame {frame}"))
            && text.contains("mixed image sizes"),
        "{text}"
    );
    // Intrinsics for another image size are refused too.
    let mut wrong = truth.clone();
    wrong[4].width = 1280;
    let (truth2, synth2) = twelve();
    let err = solve_board(
        &synth2.observations,
        &spec(),
        Some(&wrong),
        &BoardOptions::default(),
    )
    .expect_err("size mismatch");
    assert!(err.to_string().contains("cam04"), "{err}");
    drop(truth2);
}

#[test]
fn a_split_rig_names_the_disconnected_groups() {
    let (truth, mut synth) = twelve();
    // Cameras 0-5 keep the even frames, 6-11 the odd ones: no shared view.
    for (c, views) in synth.observations.views.iter_mut().enumerate() {
        views.retain(|v| (v.frame % 2 == 0) == (c < 6));
    }
    let err = solve_board(
        &synth.observations,
        &spec(),
        Some(&truth),
        &BoardOptions::default(),
    )
    .expect_err("split");
    let CalibError::Disconnected {
        target,
        disconnected,
        groups,
        ..
    } = &err
    else {
        panic!("{err}");
    };
    assert_eq!(*target, "board");
    assert!(groups.len() >= 2, "{err}");
    assert_eq!(disconnected.len(), 6, "{err}");
    assert!(
        err.to_string().contains("mutual board observations"),
        "{err}"
    );
}

#[test]
fn a_scrambled_view_is_rejected_as_an_outlier() {
    let (truth, mut synth) = twelve();
    synth.observations.views[7][4].corners.reverse();
    let solution = solve_board(
        &synth.observations,
        &spec(),
        Some(&truth),
        &BoardOptions::default(),
    )
    .expect("solves");
    assert!(
        solution.report.outliers >= 48,
        "{}",
        solution.report.table()
    );
    assert_accurate(&solution, &truth, 0.3, false);
}

#[test]
fn a_noisy_camera_is_flagged_and_with_exclude_dropped() {
    let (truth, mut synth) = twelve();
    let mut k = 0.0f64;
    for v in &mut synth.observations.views[2] {
        for p in &mut v.corners {
            // Deterministic +-1.5 px jitter: a camera five times worse.
            k += 1.0;
            p.x += 1.5 * (k * 2.1).sin();
            p.y += 1.5 * (k * 3.7).cos();
        }
    }
    let solution = solve_board(
        &synth.observations,
        &spec(),
        Some(&truth),
        &BoardOptions::default(),
    )
    .expect("solves");
    let flagged: Vec<&str> = solution
        .report
        .cameras
        .iter()
        .filter(|c| c.flagged)
        .map(|c| c.name.as_str())
        .collect();
    assert_eq!(flagged, vec!["cam02"], "{}", solution.report.table());
    let options = BoardOptions {
        exclude: true,
        ..BoardOptions::default()
    };
    let solution =
        solve_board(&synth.observations, &spec(), Some(&truth), &options).expect("solves");
    assert_eq!(solution.excluded, vec!["cam02".to_string()]);
    assert_eq!(solution.cameras.len(), 11);
    assert!(solution.report.cameras.iter().all(|c| !c.flagged));
}

#[test]
fn intrinsics_need_three_views_to_initialize() {
    let (_, mut synth) = twelve();
    synth.observations.views[9].truncate(2);
    let err = solve_board(&synth.observations, &spec(), None, &BoardOptions::default())
        .expect_err("two views");
    let CalibError::BoardIntrinsics { camera, problem } = &err else {
        panic!("{err}");
    };
    assert_eq!(camera, "cam09");
    assert!(problem.contains("at least 3"), "{err}");
    let options = BoardOptions {
        exclude: true,
        ..BoardOptions::default()
    };
    let solution =
        solve_board(&synth.observations, &spec(), None, &options).expect("the rest solve");
    assert_eq!(solution.excluded, vec!["cam09".to_string()]);
    assert_eq!(solution.cameras.len(), 11);
}

#[test]
fn an_unseen_home_frame_is_refused() {
    let (truth, synth) = twelve();
    let options = BoardOptions {
        home_frame: Some(1000),
        ..BoardOptions::default()
    };
    let err = solve_board(&synth.observations, &spec(), Some(&truth), &options)
        .expect_err("no frame 1000");
    assert!(
        matches!(
            err,
            CalibError::Option {
                field: "home_frame",
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn intrinsics_initialized_from_the_board_are_refined_to_the_truth() {
    let truth = stage(8);
    let synth = board(&truth, 150, 0.3);
    let solution =
        solve_board(&synth.observations, &spec(), None, &BoardOptions::default()).expect("solves");
    let r = &solution.report;
    assert!(r.refined_intrinsics && r.converged, "{}", r.table());
    let injected = 0.3 * std::f64::consts::SQRT_2;
    assert!((r.rms_px / injected - 1.0).abs() < 0.15, "{}", r.table());
    let focal = focal_errors(&solution.cameras, &truth)
        .expect("the truth's cameras")
        .0;
    assert!(focal < 0.005, "focal off by up to {:.3}%", focal * 100.0);
    for (s, t) in solution.cameras.iter().zip(&truth) {
        assert!(
            (s.cx() - t.cx()).abs() < 3.0 && (s.cy() - t.cy()).abs() < 3.0,
            "{}",
            s.name
        );
    }
}

#[test]
fn square_pixels_refine_one_focal_length_per_camera() {
    let (truth, synth) = twelve();
    // A prior whose fx and fy differ by 1.5% (the stage's pixels are
    // square: fx = fy in the truth).
    let prior: Vec<Camera> = truth
        .iter()
        .map(|t| {
            let mut c = t.clone();
            c.matrix[(0, 0)] *= 1.01;
            c.matrix[(1, 1)] *= 0.995;
            c
        })
        .collect();
    let options = BoardOptions {
        refine_intrinsics: true,
        square_pixels: true,
        ..BoardOptions::default()
    };
    let solution =
        solve_board(&synth.observations, &spec(), Some(&prior), &options).expect("solves");
    for c in &solution.cameras {
        assert_eq!(c.fx(), c.fy(), "{}: fx != fy", c.name);
    }
    let injected = 0.3 * std::f64::consts::SQRT_2;
    let rms = solution.report.rms_px;
    assert!((rms / injected - 1.0).abs() < 0.15, "rms {rms} px");
    let free = solve_board(
        &synth.observations,
        &spec(),
        Some(&prior),
        &BoardOptions {
            square_pixels: false,
            ..options
        },
    )
    .expect("solves");
    assert!(free.cameras.iter().any(|c| c.fx() != c.fy()));
    // One unknown fewer per camera, and the right one: the focal length
    // is no worse than with fx and fy apart.
    let (tied, apart) = (
        focal_errors(&solution.cameras, &truth)
            .expect("the truth's cameras")
            .0,
        focal_errors(&free.cameras, &truth)
            .expect("the truth's cameras")
            .0,
    );
    // 80 poses of 12 cameras fix a focal to about half a percent (the
    // full-size figures: examples/board_accuracy.rs).
    assert!(tied < 0.01, "fx = fy: focal off by {tied}");
    assert!(tied <= apart * 1.05, "fx = fy {tied}, apart {apart}");
}
