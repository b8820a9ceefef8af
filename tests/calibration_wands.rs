//! The wands labs use besides vocap's two-size one, through the real CLI
//! (thesis 4.2): `vocap synth --calibration wand --markers equal` (two
//! equal balls, Argus / easyWand style) and `--wand 0,0.15,0.5` (three
//! balls in a line, the optical mocap wand) render them on a reduced
//! synthetic stage; `vocap calibrate wand` with the same description
//! detects and solves them, and the result is compared with the true
//! calibration written beside the session.
//!
//! Sizes are reduced for CI (8 cameras, 160 frames, 320x240); the
//! full-size figures (20 cameras, 300 frames, 640x480) come from
//! `cargo run --release --example wand_calibration -- 300 20 640x480
//! --markers equal` (or `--wand 0,0.15,0.5`).

mod common;

use common::calibration::report;
use common::{s, vocap_ok};
use std::path::Path;
use vocap::calib::accuracy::{Alignment, RigAccuracy, rig_accuracy};
use vocap::session::Calibration;

/// `vocap synth --calibration wand` of 8 cameras x 160 frames at 320x240
/// into `dir`, with `wand` (the wand's options); returns stdout.
fn synth(dir: &Path, wand: &[&str]) -> String {
    let mut args = vec![
        "synth",
        "--calibration",
        "wand",
        "--frames",
        "160",
        "--cameras",
        "8",
        "--size",
        "320x240",
        "--out",
        s(dir),
        "-q",
    ];
    args.extend_from_slice(wand);
    vocap_ok(&args)
}

/// The tip names of the wand truth beside `dir`.
fn truth_tips(dir: &Path) -> serde_json::Value {
    let path = dir.with_extension("truth.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    json["tip_names"].clone()
}

/// `vocap calibrate wand dir` with `wand` and --refine-intrinsics into
/// `<dir>-cal/calibration.toml`: the fit against the truth beside the
/// session, and the report.
fn calibrate(dir: &Path, wand: &[&str]) -> (RigAccuracy, serde_json::Value) {
    let out = dir.with_file_name(format!(
        "{}-cal/calibration.toml",
        dir.file_name().unwrap().to_string_lossy()
    ));
    let mut args = vec!["calibrate", "wand", s(dir)];
    args.extend_from_slice(wand);
    args.extend(["--refine-intrinsics", "--out", s(&out), "-q"]);
    vocap_ok(&args);
    let solved = Calibration::load(&out).unwrap();
    assert_eq!(solved.cameras.len(), 8);
    let truth = Calibration::load(dir.with_extension("calibration-truth.toml")).unwrap();
    let fit = rig_accuracy(&solved.cameras, &truth.cameras, Alignment::Rigid)
        .expect("the truth's cameras");
    let json = report(&out.with_file_name("calibration.report.json"));
    (fit, json)
}

/// The bounds of the two-size wand at this size (`tests/calibration.rs`:
/// rendered at 320x240 the detection is off by ~0.12 px on average; the
/// 2 mm target is for the full stage).
fn assert_like_the_two_size_wand(what: &str, fit: &RigAccuracy, json: &serde_json::Value) {
    let rms = json["solve"]["rms_px"].as_f64().unwrap();
    eprintln!(
        "{what}: rms {rms:.3} px, centres within {:.2} mm (mean {:.2} mm), focal within {:.3}%",
        fit.centre_max * 1e3,
        fit.centre_mean * 1e3,
        fit.focal_max * 100.0
    );
    assert!(rms < 0.2, "{what}: rms {rms} px");
    assert!(
        fit.focal_max < 0.005,
        "{what}: focal off by {}",
        fit.focal_max
    );
    assert!(
        fit.centre_max < 0.008,
        "{what}: centres off by up to {} m",
        fit.centre_max
    );
    assert!(
        fit.centre_mean < 0.004,
        "{what}: centres off by {} m on average",
        fit.centre_mean
    );
    // A label the detector could not give is no outlier.
    let outliers = json["solve"]["outliers"].as_u64().unwrap();
    assert!(outliers * 100 < 8 * 160 * 2, "{what}: {outliers} outliers");
}

/// Two equal balls: nothing in the image says which is which, so the
/// detector's order is arbitrary per camera and per frame; `--markers
/// equal` resolves the labels (continuity within each camera, epipolar
/// geometry between cameras, re-decided in the bundle adjustment).
#[test]
fn a_wand_of_two_equal_markers_recovers_the_stage() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("equal");
    let stdout = synth(&dir, &["--markers", "equal"]);
    assert!(stdout.contains("--markers equal"), "{stdout}");
    assert_eq!(truth_tips(&dir), serde_json::json!(["marker0", "marker1"]));
    let (fit, json) = calibrate(&dir, &["--length", "0.5", "--markers", "equal"]);
    assert_eq!(json["detection"]["config"]["markers"], "equal");
    assert_eq!(json["markers"], "equal");
    assert_like_the_two_size_wand("equal markers", &fit, &json);
}

/// Three balls in a line, the middle one 0.15 m from the first end of a
/// 0.5 m rod: told apart by their order and spacing, all three in the
/// bundle adjustment.
#[test]
fn a_three_marker_wand_recovers_the_stage_with_every_marker_in_the_solve() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("three");
    let stdout = synth(&dir, &["--wand", "0,0.15,0.5"]);
    assert!(stdout.contains("--wand 0,0.15,0.5"), "{stdout}");
    assert_eq!(
        truth_tips(&dir),
        serde_json::json!(["marker0", "marker1", "middle"])
    );
    let (fit, json) = calibrate(&dir, &["--wand", "0,0.15,0.5"]);
    assert_eq!(json["wand_length"], 0.5);
    assert_eq!(json["wand_middle"], 0.15);
    assert_eq!(json["markers"], "ordered");
    assert_like_the_two_size_wand("three markers", &fit, &json);
    // Three marker observations per detection.
    let detected: u64 = json["detection"]["cameras"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["detected"].as_u64().unwrap())
        .sum();
    let used: u64 = json["solve"]["cameras"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["observations"].as_u64().unwrap() + c["outliers"].as_u64().unwrap())
        .sum();
    assert!(
        used > 2 * detected,
        "{used} marker observations of {detected} detections"
    );
}

/// With the middle marker at the centre the two ends look alike: resolved
/// as two equal markers are.
#[test]
fn a_three_marker_wand_with_a_centred_middle_marker_recovers_the_stage() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("centred");
    synth(&dir, &["--wand", "0,0.25,0.5"]);
    let (fit, json) = calibrate(&dir, &["--wand", "0,0.25,0.5"]);
    assert_eq!(json["markers"], "equal");
    assert_like_the_two_size_wand("three markers, centred", &fit, &json);
}
