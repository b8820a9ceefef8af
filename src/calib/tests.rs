//! The wand solver's claims on the synthetic stage (reduced sizes; the full
//! 20-camera x 600-frame figures come from `examples/wand_accuracy.rs`).

use super::accuracy::{Alignment, focal_errors, rig_accuracy};
use super::solve::{WandOptions, WandSolution, WorldFrame, solve_wand};
use super::synthetic::{SyntheticWand, WandMotion, synthesize_wand, unposed_prior};
use super::{CalibError, WandObservations};
use crate::geometry::Camera;
use crate::source::synthetic::stage::{StageConfig, stage_cameras};

/// Injected noise per axis, pixels.
const NOISE: f64 = 0.3;

fn stage(cameras: usize) -> Vec<Camera> {
    stage_cameras(&StageConfig {
        cameras,
        ..StageConfig::default()
    })
    .expect("valid stage")
}

fn wand(truth: &[Camera], frames: usize, swapped: usize) -> SyntheticWand {
    synthesize_wand(
        truth,
        &WandMotion {
            frames,
            noise_px: NOISE,
            swapped,
            ..WandMotion::default()
        },
    )
}

/// The RMS a perfect solve leaves: the injected Euclidean noise RMS
/// (`sigma sqrt 2`) reduced by the residual degrees of freedom,
/// `sqrt(1 - parameters / residuals)`.
fn expected_rms(solution: &WandSolution, params_per_camera: usize) -> f64 {
    let r = &solution.report;
    let residuals = 2.0 * r.cameras.iter().map(|c| c.observations).sum::<usize>() as f64;
    let params = (params_per_camera * r.cameras.len() - 6 + 5 * r.frames_solved) as f64;
    NOISE * std::f64::consts::SQRT_2 * (1.0 - params / residuals).sqrt()
}

/// Centre RMS of a solve with refined intrinsics: a camera's distance
/// trades against its focal length (0.1% of focal is ~2 mm at 2 m), so with
/// free intrinsics the 2 mm bound holds for the rig's RMS only to about
/// twice that; the full-size figures are in `examples/wand_accuracy.rs`.
const REFINED_CENTRE_RMS: f64 = 0.004;

/// Every camera centre within 2 mm of the truth after a rigid alignment.
fn assert_centres_within_two_millimetres(solution: &WandSolution, truth: &[Camera]) {
    let centres = rig_accuracy(&solution.cameras, truth, Alignment::Rigid)
        .expect("the truth's cameras")
        .centre_max;
    assert!(
        centres < 0.002,
        "camera centres off by up to {:.2} mm",
        centres * 1e3
    );
}

/// The RMS is within 15% of the noise a perfect solve leaves; with fixed
/// intrinsics every camera centre is within 2 mm of the truth.
fn assert_accurate(solution: &WandSolution, truth: &[Camera], params_per_camera: usize) {
    let r = &solution.report;
    let expected = expected_rms(solution, params_per_camera);
    assert!(
        (r.rms_px / expected - 1.0).abs() < 0.15,
        "rms {:.4} px vs expected {:.4} px\n{}",
        r.rms_px,
        expected,
        r.table()
    );
    if params_per_camera == 6 {
        assert_centres_within_two_millimetres(solution, truth);
    } else {
        let rms = rig_accuracy(&solution.cameras, truth, Alignment::Rigid)
            .expect("the truth's cameras")
            .centre_rms;
        assert!(
            rms < REFINED_CENTRE_RMS,
            "camera centres off by {:.2} mm RMS",
            rms * 1e3
        );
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
fn twenty_cameras_are_recovered_to_the_noise_with_refined_intrinsics() {
    let truth = stage(20);
    let synth = wand(&truth, 400, 0);
    let prior = unposed_prior(&truth, 0.01, 3.0, 7);
    assert!(
        focal_errors(&prior, &truth).expect("the truth's cameras").0 > 0.005,
        "the prior really is off"
    );
    let options = WandOptions {
        refine_intrinsics: true,
        ..WandOptions::default()
    };
    let solution = solve_wand(&synth.observations, &prior, &options).expect("solves");
    assert_accurate(&solution, &truth, 12);
    let r = &solution.report;
    assert!(r.converged && r.refined_intrinsics);
    assert!(
        r.excluded.is_empty() && r.cameras.iter().all(|c| !c.flagged),
        "{}",
        r.table()
    );
    let validation = r.validation_rms_px.expect("frames were held out");
    assert!(validation < 1.5 * r.rms_px, "validation {validation} px");
    let score = r.wand_score.expect("frames triangulate");
    assert!(score < 0.5, "wand score {score}");
    assert_eq!(r.pairs.len(), 20 * 19 / 2);
    let cal = solution.calibration();
    assert_eq!(cal.metadata.error, Some(r.rms_px));
    assert_eq!(cal.metadata.adjusted, Some(true));
}

/// Waved the way a rig is calibrated, over the cameras' fields of view and
/// not only the capture volume (a 1.2 m x 1.2 m x 1 m region around the
/// (75 cm)^3 volume: the markers cover 60-80% of each image instead of
/// 26-57%), the wand pins the focal lengths down (0.09%) and with them the
/// cameras' distances: the 2 mm target holds for every camera with
/// refined intrinsics at its 600 frames (inside the volume alone: 4.55 mm,
/// `examples/wand_accuracy.rs`).
#[test]
fn a_wand_waved_over_the_fields_of_view_places_every_camera_within_two_millimetres_with_refined_intrinsics()
 {
    let truth = stage(20);
    let synth = synthesize_wand(
        &truth,
        &WandMotion {
            frames: 600,
            noise_px: NOISE,
            volume: crate::geometry::Aabb::new([-0.6, -0.6, 0.0], [0.6, 0.6, 1.0]),
            ..WandMotion::default()
        },
    );
    let prior = unposed_prior(&truth, 0.01, 3.0, 7);
    let options = WandOptions {
        refine_intrinsics: true,
        ..WandOptions::default()
    };
    let solution = solve_wand(&synth.observations, &prior, &options).expect("solves");
    assert_accurate(&solution, &truth, 12);
    assert_centres_within_two_millimetres(&solution, &truth);
}

#[test]
fn twenty_cameras_are_placed_within_two_millimetres_with_known_intrinsics() {
    let truth = stage(20);
    let synth = wand(&truth, 200, 0);
    let prior = unposed_prior(&truth, 0.0, 0.0, 7);
    let solution =
        solve_wand(&synth.observations, &prior, &WandOptions::default()).expect("solves");
    assert_accurate(&solution, &truth, 6);
    assert!(solution.report.table().contains("cam19"));
}

#[test]
fn thirty_two_cameras_are_recovered_with_fixed_intrinsics() {
    let truth = stage(32);
    let synth = wand(&truth, 200, 0);
    let prior = unposed_prior(&truth, 0.0, 0.0, 7);
    let solution =
        solve_wand(&synth.observations, &prior, &WandOptions::default()).expect("solves");
    assert_eq!(solution.cameras.len(), 32);
    assert_accurate(&solution, &truth, 6);
    assert_eq!(
        solution.cameras[0].pose.rotation.angle(),
        0.0,
        "world frame = first camera"
    );
}

#[test]
fn swapped_markers_in_some_detections_are_taken_back() {
    let truth = stage(8);
    let synth = wand(&truth, 150, 25);
    assert_eq!(synth.swapped.len(), 25);
    let prior = unposed_prior(&truth, 0.0, 0.0, 7);
    let solution =
        solve_wand(&synth.observations, &prior, &WandOptions::default()).expect("solves");
    assert_accurate(&solution, &truth, 6);
    let r = &solution.report;
    assert!(
        r.swapped_detections >= 20,
        "{} swaps found",
        r.swapped_detections
    );
    assert_eq!(r.outliers, 0, "a swap is no outlier");
}

#[test]
fn the_prior_world_frame_puts_cameras_where_they_are() {
    let truth = stage(6);
    let synth = wand(&truth, 100, 0);
    let mut prior = truth.clone();
    let options = WandOptions {
        world_frame: WorldFrame::Prior,
        ..WandOptions::default()
    };
    let solution = solve_wand(&synth.observations, &prior, &options).expect("solves");
    for (s, t) in solution.cameras.iter().zip(&truth) {
        assert!((s.centre() - t.centre()).norm() < 0.003, "{}", s.name);
    }
    for cam in &mut prior {
        cam.pose = crate::geometry::RigidTransform::identity();
    }
    let err = solve_wand(&synth.observations, &prior, &options).unwrap_err();
    assert!(
        matches!(
            err,
            CalibError::Option {
                field: "world_frame",
                ..
            }
        ),
        "{err}"
    );
}

fn small() -> (Vec<Camera>, WandObservations) {
    let truth = stage(6);
    let synth = wand(&truth, 80, 0);
    (unposed_prior(&truth, 0.0, 0.0, 7), synth.observations)
}

#[test]
fn a_camera_that_never_saw_the_wand_is_named_or_excluded() {
    let (prior, mut obs) = small();
    obs.detections[4].iter_mut().for_each(|d| *d = None);
    let err = solve_wand(&obs, &prior, &WandOptions::default()).unwrap_err();
    assert_eq!(
        err,
        CalibError::NeverSaw {
            camera: "cam04".into()
        }
    );
    assert!(err.to_string().contains("camera cam04 never saw the wand"));
    let options = WandOptions {
        exclude: true,
        ..WandOptions::default()
    };
    let solution = solve_wand(&obs, &prior, &options).expect("solves without it");
    assert_eq!(solution.excluded, vec!["cam04".to_string()]);
    assert_eq!(solution.cameras.len(), 5);
    assert!(solution.cameras.iter().all(|c| c.name != "cam04"));
}

#[test]
fn disconnected_camera_groups_are_named() {
    let (prior, mut obs) = small();
    // Cameras 0-2 see only the first half, 3-5 only the second.
    for (c, row) in obs.detections.iter_mut().enumerate() {
        for (k, d) in row.iter_mut().enumerate() {
            if (k < 40) != (c < 3) {
                *d = None;
            }
        }
    }
    let err = solve_wand(&obs, &prior, &WandOptions::default()).unwrap_err();
    let CalibError::Disconnected {
        disconnected,
        groups,
        ..
    } = &err
    else {
        panic!("not a disconnection: {err}");
    };
    assert_eq!(groups.len(), 2);
    assert_eq!(disconnected.len(), 3);
    let text = err.to_string();
    assert!(
        text.contains("not connected to") && text.contains("mutual wand observations"),
        "{text}"
    );
    for name in ["cam00", "cam03", "cam05"] {
        assert!(text.contains(name), "{text}");
    }
}

#[test]
fn a_wand_held_still_is_degenerate_motion() {
    let (prior, mut obs) = small();
    for row in &mut obs.detections {
        let first = row.iter().flatten().next().copied();
        for d in row.iter_mut() {
            if d.is_some() {
                *d = first;
            }
        }
    }
    let err = solve_wand(&obs, &prior, &WandOptions::default()).unwrap_err();
    assert!(matches!(err, CalibError::DegenerateMotion(_)), "{err}");
    assert!(err.to_string().contains("the wand hardly moved"), "{err}");
}

#[test]
fn a_nan_detection_is_dropped_and_counted() {
    let (prior, mut obs) = small();
    let k = obs.detections[2]
        .iter()
        .position(Option::is_some)
        .expect("seen");
    obs.detections[2][k].as_mut().expect("seen").markers[1][0] = f64::NAN;
    let solution = solve_wand(&obs, &prior, &WandOptions::default()).expect("solves");
    assert_eq!(solution.report.dropped_detections, 1);
    assert!(solution.report.rms_px.is_finite() && solution.report.rms_px < 0.6);
}

#[test]
fn a_noisy_camera_is_flagged_and_excluded() {
    let truth = stage(8);
    let mut synth = wand(&truth, 120, 0);
    let mut wobble = 0.0f64;
    for d in synth.observations.detections[5].iter_mut().flatten() {
        for m in &mut d.markers {
            wobble += 1.7;
            m[0] += 1.2 * wobble.sin();
            m[1] += 1.2 * wobble.cos();
        }
    }
    let prior = unposed_prior(&truth, 0.0, 0.0, 7);
    let flagged = solve_wand(&synth.observations, &prior, &WandOptions::default()).expect("solves");
    let cam5 = &flagged.report.cameras[5];
    assert!(cam5.flagged, "{}", flagged.report.table());
    assert!(
        flagged.report.cameras.iter().filter(|c| c.flagged).count() == 1,
        "{}",
        flagged.report.table()
    );
    let options = WandOptions {
        exclude: true,
        ..WandOptions::default()
    };
    let solution = solve_wand(&synth.observations, &prior, &options).expect("solves");
    assert_eq!(solution.excluded, vec!["cam05".to_string()]);
    assert!(solution.report.rms_px < 0.5, "{}", solution.report.table());
}

#[test]
fn an_absolute_limit_flags_every_camera_over_it() {
    let (prior, obs) = small();
    let options = WandOptions {
        max_rms: Some(0.2),
        ..WandOptions::default()
    };
    let solution = solve_wand(&obs, &prior, &options).expect("solves");
    assert!(
        solution.report.cameras.iter().all(|c| c.flagged),
        "0.3 px noise is over 0.2 px"
    );
    let err = solve_wand(
        &obs,
        &prior,
        &WandOptions {
            exclude: true,
            ..options
        },
    )
    .unwrap_err();
    assert!(matches!(err, CalibError::AllFlagged { .. }), "{err}");
}

#[test]
fn unusable_priors_and_shapes_are_refused_by_name() {
    let (mut prior, obs) = small();
    let err = solve_wand(&obs, &prior[..5], &WandOptions::default()).unwrap_err();
    assert!(matches!(err, CalibError::Inconsistent(_)), "{err}");
    prior[3].matrix[(0, 0)] = f64::NAN;
    let err = solve_wand(&obs, &prior, &WandOptions::default()).unwrap_err();
    assert!(err.to_string().contains("camera cam03"), "{err}");
    let mut obs2 = obs.clone();
    obs2.wand_length = 0.0;
    assert_eq!(
        solve_wand(&obs2, &prior, &WandOptions::default()).unwrap_err(),
        CalibError::WandLength(0.0)
    );
    let bad = WandOptions {
        holdout_fraction: 0.9,
        ..WandOptions::default()
    };
    assert!(matches!(
        solve_wand(&obs, &prior, &bad).unwrap_err(),
        CalibError::Option { .. }
    ));
}

#[test]
fn the_solve_is_deterministic() {
    let (prior, obs) = small();
    let a = solve_wand(&obs, &prior, &WandOptions::default()).expect("solves");
    let b = solve_wand(&obs, &prior, &WandOptions::default()).expect("solves");
    assert_eq!(a, b);
}

mod markers;
