//! Wand calibration through the real CLI (issue 6): `vocap synth
//! --calibration wand` renders a wand waved on a reduced synthetic stage,
//! `vocap calibrate wand` detects its markers and bundle-adjusts the rig,
//! and the result is compared with the true calibration written beside the
//! session. Then every bad input the issue names: a camera that never sees
//! the wand, frames with a third bright blob, a wand held still, images of
//! mixed sizes, missing intrinsics.
//!
//! Sizes are reduced for CI (8 cameras, 160 frames, 320x240); the
//! full-size figures (20 cameras, 600 frames, 640x480) come from
//! `cargo run --release --example wand_calibration`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use vocap::geometry::Point3;
use vocap::geometry::align::umeyama;
use vocap::session::Calibration;

fn vocap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vocap"))
        .args(args)
        .output()
        .expect("vocap runs")
}

/// Run vocap and require success; returns stdout.
fn ok(args: &[&str]) -> String {
    let out = vocap(args);
    assert!(
        out.status.success(),
        "vocap {args:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Run vocap and require failure; returns stderr.
fn fails(args: &[&str]) -> String {
    let out = vocap(args);
    assert!(
        !out.status.success(),
        "vocap {args:?} should fail:\n{}",
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A synthetic wand session `<tmp>/<name>` of `cameras` x `frames` at
/// 320x240.
fn wand_session(tmp: &Path, name: &str, cameras: usize, frames: usize) -> PathBuf {
    let dir = tmp.join(name);
    ok(&[
        "synth",
        "--calibration",
        "wand",
        "--frames",
        &frames.to_string(),
        "--cameras",
        &cameras.to_string(),
        "--size",
        "320x240",
        "--out",
        dir.to_str().unwrap(),
        "-q",
    ]);
    dir
}

fn frame(dir: &Path, camera: &str, i: usize) -> PathBuf {
    dir.join(format!("frames/{camera}/{i:06}.png"))
}

/// How a calibration compares with the truth: the largest and the mean
/// camera-centre error after the best rigid alignment (Kabsch) of the
/// solved centres onto the true ones, session units, and the largest
/// relative focal length error.
fn compare(solved: &Calibration, truth: &Calibration) -> (f64, f64, f64) {
    let mut from = Vec::new();
    let mut to = Vec::new();
    let mut focal = 0.0f64;
    for cam in &solved.cameras {
        let t = truth.camera(&cam.name).expect("a true camera");
        from.push(cam.centre());
        to.push(t.centre());
        focal = focal
            .max((cam.fx() / t.fx() - 1.0).abs())
            .max((cam.fy() / t.fy() - 1.0).abs());
    }
    let align = umeyama(&from, &to, false).expect("an alignment");
    let errors: Vec<f64> = from
        .iter()
        .zip(&to)
        .map(|(a, b): (&Point3, &Point3)| (align.apply(a) - b).norm())
        .collect();
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    (errors.iter().copied().fold(0.0, f64::max), mean, focal)
}

fn report(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn the_wand_recovers_the_stage_and_refining_intrinsics_recovers_the_focal_lengths() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = wand_session(tmp.path(), "wand", 8, 160);
    let truth = Calibration::load(tmp.path().join("wand.calibration-truth.toml")).unwrap();
    assert!(tmp.path().join("wand.truth.json").is_file());
    // The session's own calibration is a prior, ~1% off in focal length.
    let prior = Calibration::load(dir.join("calibration.toml")).unwrap();
    let (_, _, prior_focal) = compare(&prior, &truth);
    assert!(prior_focal > 0.008, "the prior is too good: {prior_focal}");

    let out = tmp.path().join("cal/calibration.toml");
    let stdout = ok(&[
        "calibrate",
        "wand",
        dir.to_str().unwrap(),
        "--length",
        "0.5",
        "--refine-intrinsics",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(stdout.contains("cam07"), "{stdout}");
    assert!(stdout.contains("wand score"), "{stdout}");
    let solved = Calibration::load(&out).unwrap();
    assert_eq!(solved.cameras.len(), 8);
    let (centre, mean_centre, focal) = compare(&solved, &truth);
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
    // The target (0.5%) holds at this size.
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
        dir.to_str().unwrap(),
        "--length",
        "0.5",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ];
    let err = fails(&args);
    assert!(
        err.contains("camera cam02: no wand found in any of 60 frames"),
        "{err}"
    );
    assert!(err.contains("--exclude"), "{err}");
    assert!(!out.exists());
    // With --exclude the other cameras are calibrated, cam02 is listed.
    let mut with_exclude = args.to_vec();
    with_exclude.push("--exclude");
    let stdout = ok(&with_exclude);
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
        dir.to_str().unwrap(),
        "--length",
        "0.5",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ];
    let err = fails(&args);
    assert!(err.contains("--intrinsics"), "{err}");
    args.extend(["--intrinsics", prior.to_str().unwrap()]);
    ok(&args);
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
fn a_wand_held_still_and_images_of_mixed_sizes_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = wand_session(tmp.path(), "still", 4, 30);
    let out = tmp.path().join("cal.toml");
    let args = [
        "calibrate",
        "wand",
        dir.to_str().unwrap(),
        "--length",
        "0.5",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ];
    // Every camera shows frame 0 throughout: the wand never moved.
    for c in 0..4 {
        let cam = format!("cam{c:02}");
        for i in 1..30 {
            std::fs::copy(frame(&dir, &cam, 0), frame(&dir, &cam, i)).unwrap();
        }
    }
    let err = fails(&args);
    assert!(err.contains("the wand hardly moved"), "{err}");
    // One frame of another size: named by camera and file.
    image::RgbImage::new(160, 120)
        .save(frame(&dir, "cam03", 7))
        .unwrap();
    let err = fails(&args);
    assert!(
        err.contains("cam03") && err.contains("000007.png") && err.contains("160x120"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn bad_options_are_refused_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("w");
    let err = fails(&[
        "synth",
        "--calibration",
        "wand",
        "--wand-length",
        "0.9",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(err.contains("does not fit the capture volume"), "{err}");
    let err = fails(&[
        "calibrate",
        "wand",
        dir.to_str().unwrap(),
        "--length",
        "-1",
        "--out",
        "x.toml",
    ]);
    assert!(err.contains("--length must be a positive length"), "{err}");
    let err = fails(&[
        "calibrate",
        "wand",
        dir.to_str().unwrap(),
        "--length",
        "0.5",
        "--out",
        "x.toml",
    ]);
    assert!(
        err.contains("not a vocap session") || err.contains("cannot read"),
        "{err}"
    );
}

/// How far a solved rig's frame is from the truth's: the largest
/// camera-centre distance as they are (no alignment), and the rotation
/// angle (radians) and translation of the best rigid alignment (Kabsch) of
/// the solved centres onto the true ones, which is the identity when the
/// two frames agree. (Camera rotations one by one are no measure of the
/// frame: with refined intrinsics a principal point a few pixels off
/// turns its camera by a few mrad.)
fn frame_error(solved: &Calibration, truth: &Calibration) -> (f64, f64, f64) {
    let (from, to): (Vec<Point3>, Vec<Point3>) = solved
        .cameras
        .iter()
        .map(|c| {
            (
                c.centre(),
                truth.camera(&c.name).expect("a true camera").centre(),
            )
        })
        .unzip();
    let centre = from
        .iter()
        .zip(&to)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    let align = umeyama(&from, &to, false).expect("an alignment");
    (
        centre,
        align.rigid.rotation.angle(),
        align.rigid.translation.norm(),
    )
}

#[test]
fn three_wand_points_on_the_floor_put_the_rig_in_the_stage_frame_without_alignment() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("marks");
    ok(&[
        "synth",
        "--calibration",
        "wand",
        "--floor-marks",
        "--frames",
        "160",
        "--cameras",
        "8",
        "--size",
        "320x240",
        "--out",
        dir.to_str().unwrap(),
        "-q",
    ]);
    let truth = Calibration::load(tmp.path().join("marks.calibration-truth.toml")).unwrap();
    let out = tmp.path().join("cal.toml");
    let calibrate = |world: &str| {
        vocap(&[
            "calibrate",
            "wand",
            dir.to_str().unwrap(),
            "--length",
            "0.5",
            "--refine-intrinsics",
            "--world",
            world,
            "--out",
            out.to_str().unwrap(),
            "-q",
        ])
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
    let (centre, angle, shift) = frame_error(&solved, &truth);
    let (aligned, _, _) = compare(&solved, &truth);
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
