//! Checkerboard extrinsics on the synthetic stage (the
//! checkerboard solver's figures), through the library: true corner
//! projections plus 0.3 px Gaussian noise per axis, on the twenty-camera
//! ring and the 32-camera variant. The CLI (`vocap calibrate
//! checkerboard`) and rendered footage belong to the OpenCV side.
//!
//! Sizes are reduced for CI (fewer board poses); the full-size figures
//! come from `cargo run --release --example board_accuracy -- 200 20` (and
//! `-- 200 32`).

use std::path::Path;
use vocap::calib::accuracy::{Alignment, RigAccuracy, focal_errors, rig_accuracy};
use vocap::calib::board::{BoardOptions, BoardSolution, solve_board};
use vocap::calib::synthetic::{BoardMotion, synthesize_board};
use vocap::geometry::Camera;
use vocap::session::Calibration;
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};

/// Injected noise per axis, pixels.
const NOISE: f64 = 0.3;

/// Centre RMS bound of a solve whose intrinsics come from the board: a
/// camera's distance trades against its focal length (0.1% of focal is
/// ~1.5 mm at 1.5 m), so with free intrinsics the 2 mm bound holds at the
/// full size only for the rig's RMS; the max figure is reported by
/// `examples/board_accuracy.rs` (as for the wand, `REFINED_CENTRE_RMS`).
const REFINED_CENTRE_RMS: f64 = 0.004;

fn stage(cameras: usize) -> Vec<Camera> {
    stage_cameras(&StageConfig {
        cameras,
        ..StageConfig::default()
    })
    .expect("valid stage")
}

/// `solved` against `truth` after the similarity alignment (Umeyama).
fn similarity(solved: &[Camera], truth: &[Camera]) -> RigAccuracy {
    rig_accuracy(solved, truth, Alignment::Similarity).expect("the truth's cameras")
}

fn solve(cameras: usize, frames: usize, given: bool) -> (BoardSolution, Vec<Camera>) {
    let truth = stage(cameras);
    let motion = BoardMotion {
        frames,
        noise_px: NOISE,
        ..BoardMotion::default()
    };
    let synth = synthesize_board(&truth, &motion);
    let intrinsics = given.then_some(truth.as_slice());
    let solution = solve_board(
        &synth.observations,
        &motion.spec,
        intrinsics,
        &BoardOptions::default(),
    )
    .expect("solves");
    (solution, truth)
}

/// The final RMS is within 15% of the injected noise's (`sigma sqrt 2`,
/// Euclidean) and no camera is flagged or left out.
fn assert_rms_at_the_noise(solution: &BoardSolution, cameras: usize) {
    let r = &solution.report;
    let injected = NOISE * std::f64::consts::SQRT_2;
    assert!(
        (r.rms_px / injected - 1.0).abs() < 0.15,
        "rms {:.4} px vs injected {injected:.4} px\n{}",
        r.rms_px,
        r.table()
    );
    assert_eq!(solution.cameras.len(), cameras);
    assert!(r.converged, "{}", r.table());
    assert!(r.cameras.iter().all(|c| !c.flagged), "{}", r.table());
    let validation = r.validation_rms_px.expect("frames held out");
    assert!(validation < 1.15 * injected, "{}", r.table());
    let rigidity = r.board_rigidity_mm.expect("corners triangulate");
    assert!(rigidity < 1.5, "board rigidity {rigidity:.3} mm");
}

#[test]
fn twenty_cameras_with_exact_intrinsics_are_within_two_millimetres() {
    let (solution, truth) = solve(20, 120, true);
    assert_rms_at_the_noise(&solution, 20);
    let max = similarity(&solution.cameras, &truth).centre_max;
    assert!(
        max < 0.002,
        "camera centres off by up to {:.3} mm",
        max * 1e3
    );
    assert_eq!(
        focal_errors(&solution.cameras, &truth)
            .expect("the truth's cameras")
            .0,
        0.0,
        "kept as given"
    );
}

#[test]
fn twenty_cameras_with_intrinsics_from_the_board_have_focal_lengths_within_half_a_percent() {
    let (solution, truth) = solve(20, 300, false);
    assert_rms_at_the_noise(&solution, 20);
    assert!(solution.report.refined_intrinsics);
    let focal = focal_errors(&solution.cameras, &truth)
        .expect("the truth's cameras")
        .0;
    assert!(
        focal < 0.005,
        "focal lengths off by up to {:.3}%",
        focal * 100.0
    );
    let rms = similarity(&solution.cameras, &truth).centre_rms;
    assert!(
        rms < REFINED_CENTRE_RMS,
        "camera centres off by {:.3} mm RMS",
        rms * 1e3
    );
}

#[test]
fn thirty_two_cameras_with_exact_intrinsics_are_within_two_millimetres() {
    let (solution, truth) = solve(32, 100, true);
    assert_rms_at_the_noise(&solution, 32);
    let max = similarity(&solution.cameras, &truth).centre_max;
    assert!(
        max < 0.002,
        "camera centres off by up to {:.3} mm",
        max * 1e3
    );
}

#[test]
fn the_solution_is_an_anipose_calibration_with_its_error_and_a_json_report() {
    let (solution, _) = solve(8, 60, true);
    let calibration = solution.calibration();
    let text = calibration.to_toml_string();
    let back = Calibration::from_toml_str(&text, Path::new("calibration.toml")).expect("parses");
    assert_eq!(back.cameras.len(), 8);
    assert_eq!(back.metadata.error, Some(solution.report.rms_px));
    for (a, b) in back.cameras.iter().zip(&solution.cameras) {
        assert_eq!(a.name, b.name);
        assert!((a.centre() - b.centre()).norm() < 1e-9);
    }
    let json = serde_json::to_value(&solution.report).expect("serializes");
    assert!(json["board_rigidity_mm"].is_number(), "{json}");
    assert_eq!(json["home_frame"], solution.home_frame);
    assert!(json["wand_score"].is_null() && json["cameras"].is_array());
}
