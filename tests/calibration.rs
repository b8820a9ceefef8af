//! Wand calibration through the real CLI (thesis 4.2): `vocap synth
//! --calibration wand` renders a wand waved on a reduced synthetic stage,
//! `vocap calibrate wand` detects its markers and bundle-adjusts the rig,
//! and the result is compared with the true calibration written beside the
//! session. Then every bad input a user can bring: a camera that never sees
//! the wand, frames with a third bright blob, a wand held still, images of
//! mixed sizes, missing intrinsics.
//!
//! Sizes are reduced for CI (8 cameras, 160 frames, 320x240); the
//! full-size figures (20 cameras, 600 frames, 640x480) come from
//! `cargo run --release --example wand_calibration`.

mod common;

use common::calibration::{frame, report};
use common::{s, vocap, vocap_err, vocap_ok};
use std::path::{Path, PathBuf};
use vocap::calib::accuracy::{Alignment, RigAccuracy, rig_accuracy};
use vocap::session::Calibration;

/// Render synthetic wand footage of `cameras` x `frames` at `size` into
/// `dir` (with the world-frame marks when `floor_marks`); returns stdout.
fn synth_wand(dir: &Path, cameras: usize, frames: usize, size: &str, floor_marks: bool) -> String {
    let (frames, cameras) = (frames.to_string(), cameras.to_string());
    let mut args = vec![
        "synth",
        "--calibration",
        "wand",
        "--frames",
        &frames,
        "--cameras",
        &cameras,
        "--size",
        size,
        "--out",
        s(dir),
        "-q",
    ];
    if floor_marks {
        args.push("--floor-marks");
    }
    vocap_ok(&args)
}

/// A synthetic wand session `<tmp>/<name>` of `cameras` x `frames` at
/// 320x240.
fn wand_session(tmp: &Path, name: &str, cameras: usize, frames: usize) -> PathBuf {
    let dir = tmp.join(name);
    synth_wand(&dir, cameras, frames, "320x240", false);
    dir
}

/// `vocap calibrate wand SESSION --length 0.5` and `extra`.
fn wand_args<'a>(session: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec!["calibrate", "wand", s(session), "--length", "0.5"];
    args.extend_from_slice(extra);
    args
}

/// `solved` against `truth`, with the rigid alignment (Kabsch) of the
/// solved camera centres onto the true ones unless `alignment` says
/// otherwise.
fn accuracy(solved: &Calibration, truth: &Calibration, alignment: Alignment) -> RigAccuracy {
    rig_accuracy(&solved.cameras, &truth.cameras, alignment).expect("the truth's cameras")
}

#[test]
fn the_wand_recovers_the_stage_and_refining_intrinsics_recovers_the_focal_lengths() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = wand_session(tmp.path(), "wand", 8, 160);
    let truth = Calibration::load(tmp.path().join("wand.calibration-truth.toml")).unwrap();
    assert!(tmp.path().join("wand.truth.json").is_file());
    // The session's own calibration is a prior, ~1% off in focal length.
    let prior = Calibration::load(dir.join("calibration.toml")).unwrap();
    let prior_focal = accuracy(&prior, &truth, Alignment::Rigid).focal_max;
    assert!(prior_focal > 0.008, "the prior is too good: {prior_focal}");

    let out = tmp.path().join("cal/calibration.toml");
    let stdout = vocap_ok(&wand_args(
        &dir,
        &["--refine-intrinsics", "--out", s(&out), "-q"],
    ));
    assert!(stdout.contains("cam07"), "{stdout}");
    assert!(stdout.contains("wand score"), "{stdout}");
    let solved = Calibration::load(&out).unwrap();
    assert_eq!(solved.cameras.len(), 8);
    let fit = accuracy(&solved, &truth, Alignment::Rigid);
    let (centre, mean_centre, focal) = (fit.centre_max, fit.centre_mean, fit.focal_max);
    let json = report(&tmp.path().join("cal/calibration.report.json"));
    let rms = json["solve"]["rms_px"].as_f64().unwrap();
    let validation = json["solve"]["validation_rms_px"].as_f64().unwrap();
    eprintln!(
        "refined: rms {rms:.3} px (validation {validation:.3}), centres within {:.2} mm \
         (mean {:.2} mm), focal within {:.3}%",
        centre * 1e3,
        mean_centre * 1e3,
        focal * 100.0
    );
    // Rendered footage at 320x240: detection is off by ~0.12 px on
    // average (the small ball is ~4 px across), so the fit is too.
    assert!(rms < 0.2, "rms {rms} px");
    assert!(validation < 0.2, "validation rms {validation} px");
    assert_eq!(solved.metadata.error, Some(rms));
    // The focal-length target (0.5%) holds at this size.
    assert!(focal < 0.005, "focal lengths off by {focal}");
    // The 2 mm target is for the full stage (20 cameras, 600 frames,
    // 640x480: the example); at half the resolution with an eighth of the
    // observations, a focal error of 0.2% alone moves a camera 1.5 m away
    // by 3 mm along its axis.
    assert!(centre < 0.008, "camera centres off by up to {centre} m");
    assert!(
        mean_centre < 0.004,
        "camera centres off by {mean_centre} m on average"
    );
    // The report holds detection and solve per camera; the plot is a PNG.
    assert_eq!(json["detection"]["cameras"].as_array().unwrap().len(), 8);
    assert_eq!(json["solve"]["cameras"].as_array().unwrap().len(), 8);
    let plot = image::open(tmp.path().join("cal/calibration.png")).unwrap();
    assert!(plot.width() >= 800 && plot.height() >= 400);
}

#[test]
fn a_camera_that_never_sees_the_wand_is_named_and_can_be_left_out() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = wand_session(tmp.path(), "blind", 6, 60);
    let blank = image::RgbImage::from_pixel(320, 240, image::Rgb([90, 90, 90]));
    for i in 0..60 {
        blank.save(frame(&dir, "cam02", i)).unwrap();
    }
    let out = tmp.path().join("cal.toml");
    let args = [
        "calibrate",
        "wand",
        s(&dir),
        "--length",
        "0.5",
        "--out",
        s(&out),
        "-q",
    ];
    let err = vocap_err(&args);
    assert!(
        err.contains("camera cam02: no wand found in any of 60 frames"),
        "{err}"
    );
    assert!(err.contains("--exclude"), "{err}");
    assert!(!out.exists());
    // With --exclude the other cameras are calibrated, cam02 is listed.
    let mut with_exclude = args.to_vec();
    with_exclude.push("--exclude");
    let stdout = vocap_ok(&with_exclude);
    assert!(stdout.contains("cam02"), "{stdout}");
    let solved = Calibration::load(&out).unwrap();
    let names: Vec<&str> = solved.cameras.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["cam00", "cam01", "cam03", "cam04", "cam05"]);
    let json = report(&tmp.path().join("cal.report.json"));
    assert_eq!(json["excluded"][0], "cam02");
}

#[test]
fn frames_with_a_third_blob_are_counted_not_fatal_and_intrinsics_come_from_a_file() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = wand_session(tmp.path(), "lamp", 6, 60);
    // A bright spot (a lamp, a reflection) in ten frames of cam01.
    for i in 10..20 {
        let path = frame(&dir, "cam01", i);
        let mut image = image::open(&path).unwrap().to_rgb8();
        for y in 5..10 {
            for x in 5..10 {
                image.put_pixel(x, y, image::Rgb([255, 255, 255]));
            }
        }
        image.save(&path).unwrap();
    }
    // The prior moves out of the session: --intrinsics names it.
    let prior = tmp.path().join("prior.toml");
    std::fs::rename(dir.join("calibration.toml"), &prior).unwrap();
    let out = tmp.path().join("cal.toml");
    let mut args = vec![
        "calibrate",
        "wand",
        s(&dir),
        "--length",
        "0.5",
        "--out",
        s(&out),
        "-q",
    ];
    let err = vocap_err(&args);
    assert!(err.contains("--intrinsics"), "{err}");
    args.extend(["--intrinsics", s(&prior)]);
    vocap_ok(&args);
    let json = report(&tmp.path().join("cal.report.json"));
    let cam01 = &json["detection"]["cameras"][1];
    assert_eq!(cam01["camera"], "cam01");
    assert_eq!(cam01["too_many"], 10, "{cam01}");
    assert_eq!(json["detection"]["cameras"][0]["too_many"], 0);
    // Without --refine-intrinsics the prior's intrinsics are kept.
    let solved = Calibration::load(&out).unwrap();
    let prior = Calibration::load(&prior).unwrap();
    assert_eq!(solved.cameras.len(), 6);
    for (s, p) in solved.cameras.iter().zip(&prior.cameras) {
        assert_eq!(
            (s.name.as_str(), s.matrix, &s.lens),
            (p.name.as_str(), p.matrix, &p.lens)
        );
    }
}

#[test]
fn a_wand_held_still_is_refused_and_a_frame_of_another_size_dropped() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = wand_session(tmp.path(), "still", 4, 30);
    let out = tmp.path().join("cal.toml");
    let args = [
        "calibrate",
        "wand",
        s(&dir),
        "--length",
        "0.5",
        "--out",
        s(&out),
        "-q",
    ];
    // Every camera shows frame 0 throughout: the wand never moved.
    for c in 0..4 {
        let cam = format!("cam{c:02}");
        for i in 1..30 {
            std::fs::copy(frame(&dir, &cam, 0), frame(&dir, &cam, i)).unwrap();
        }
    }
    let err = vocap_err(&args);
    assert!(err.contains("the wand hardly moved"), "{err}");
    // One frame of another size is damage, not a wrong manifest: it is
    // dropped with a warning naming the camera and file, and the wand is
    // still found to have never moved.
    image::RgbImage::new(160, 120)
        .save(frame(&dir, "cam03", 7))
        .unwrap();
    let loud: Vec<&str> = args.iter().copied().filter(|a| *a != "-q").collect();
    let err = vocap_err(&loud);
    assert!(
        err.contains("cam03") && err.contains("000007.png") && err.contains("160x120"),
        "{err}"
    );
    assert!(err.contains("the wand hardly moved"), "{err}");
    assert!(!out.exists());
}

#[test]
fn bad_options_are_refused_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("w");
    let err = vocap_err(&[
        "synth",
        "--calibration",
        "wand",
        "--wand-length",
        "0.9",
        "--out",
        s(&dir),
    ]);
    assert!(err.contains("does not fit the capture volume"), "{err}");
    let err = vocap_err(&[
        "calibrate",
        "wand",
        s(&dir),
        "--length",
        "-1",
        "--out",
        "x.toml",
    ]);
    assert!(err.contains("--length must be a positive length"), "{err}");
    let err = vocap_err(&wand_args(&dir, &["--out", "x.toml"]));
    assert!(err.contains("no such session directory"), "{err}");
}

#[test]
fn three_wand_points_on_the_floor_put_the_rig_in_the_stage_frame_without_alignment() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("marks");
    synth_wand(&dir, 8, 160, "320x240", true);
    let truth = Calibration::load(tmp.path().join("marks.calibration-truth.toml")).unwrap();
    let out = tmp.path().join("cal.toml");
    let calibrate = |world: &str| {
        vocap(&wand_args(
            &dir,
            &[
                "--refine-intrinsics",
                "--world",
                world,
                "--out",
                s(&out),
                "-q",
            ],
        ))
    };
    let run = calibrate("wand-points:0,1,2");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("wand points in frames 0, 1, 2"), "{stdout}");
    let solved = Calibration::load(&out).unwrap();
    let unaligned = accuracy(&solved, &truth, Alignment::None);
    let (centre, angle, shift) = (
        unaligned.centre_max,
        unaligned.frame_angle,
        unaligned.frame_shift,
    );
    let aligned = accuracy(&solved, &truth, Alignment::Rigid).centre_max;
    eprintln!(
        "wand points: centres within {:.2} mm of the truth unaligned ({:.2} mm after Kabsch); \
         the frame is {:.2} mrad and {:.2} mm from the truth's",
        centre * 1e3,
        aligned * 1e3,
        angle * 1e3,
        shift * 1e3
    );
    // The solver's own accuracy at this size is 8 mm after alignment (the
    // test above); the frame of three wand points adds little to it.
    assert!(centre < 0.010, "camera centres {centre} m from the truth");
    assert!(
        angle < 0.005,
        "the frame is turned {angle} rad from the truth's"
    );
    assert!(
        shift < 0.005,
        "the frame is moved {shift} m from the truth's"
    );

    // A frame without the wand, a frame that is not there, a malformed list.
    let err = String::from_utf8_lossy(&calibrate("wand-points:0,1,900").stderr).into_owned();
    assert!(err.contains("frame 900"), "{err}");
    let err = String::from_utf8_lossy(&calibrate("wand-points:0,1").stderr).into_owned();
    assert!(err.contains("three frames"), "{err}");
    let err = String::from_utf8_lossy(&calibrate("floor-board:0").stderr).into_owned();
    assert!(err.contains("--board"), "{err}");
}

#[cfg(feature = "opencv")]
#[test]
fn a_floor_board_in_the_wand_footage_puts_the_rig_in_the_stage_frame_without_alignment() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("floor");
    // 640x480: at 320x240 the board's 5 cm squares on the floor are about
    // 4 pixels across, fewer along the line of sight (not tried).
    let stdout = synth_wand(&dir, 8, 160, "640x480", true);
    assert!(
        stdout.contains("--world floor-board:3 --board 9x6:0.05"),
        "{stdout}"
    );
    let truth = Calibration::load(tmp.path().join("floor.calibration-truth.toml")).unwrap();
    let out = tmp.path().join("cal.toml");
    let stdout = vocap_ok(&wand_args(
        &dir,
        &[
            "--refine-intrinsics",
            "--world",
            "floor-board:3",
            "--board",
            "9x6:0.05",
            "--out",
            s(&out),
            "-q",
        ],
    ));
    assert!(stdout.contains("the floor board in frame 3"), "{stdout}");
    let solved = Calibration::load(&out).unwrap();
    let unaligned = accuracy(&solved, &truth, Alignment::None);
    let aligned = accuracy(&solved, &truth, Alignment::Rigid);
    eprintln!(
        "wand + floor board: centres within {:.2} mm of the truth unaligned ({:.2} mm after \
         Kabsch); the frame is {:.2} mrad and {:.2} mm from the truth's",
        unaligned.centre_max * 1e3,
        aligned.centre_max * 1e3,
        unaligned.frame_angle * 1e3,
        unaligned.frame_shift * 1e3
    );
    // As for three wand points: the solver's own error at this size plus
    // a little for the frame.
    assert!(
        unaligned.centre_max < 0.010,
        "camera centres {} m from the truth",
        unaligned.centre_max
    );
    assert!(
        unaligned.frame_angle < 0.005,
        "the frame is turned {} rad from the truth's",
        unaligned.frame_angle
    );
    assert!(
        unaligned.frame_shift < 0.005,
        "the frame is moved {} m from the truth's",
        unaligned.frame_shift
    );
    // A frame without the board is named.
    let err = vocap_err(&wand_args(
        &dir,
        &[
            "--world",
            "floor-board:10",
            "--board",
            "9x6:0.05",
            "--out",
            s(&out),
            "-q",
        ],
    ));
    assert!(err.contains("frame 10"), "{err}");
}
