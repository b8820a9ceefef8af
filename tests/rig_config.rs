//! The rig configuration through the CLI: `vocap capture --config RIG
//! --check` parses a rig file and prints the rig without any camera; bad
//! files are refused with an error naming the file and the key. And frames
//! recorded as JPEG (as the live rig records them) form a session that
//! `vocap inspect` and `vocap process` read.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn vocap() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_vocap"));
    c.env("RUST_LOG", "vocap=warn");
    c
}

fn run(args: &[&str]) -> Output {
    vocap().args(args).output().expect("run vocap")
}

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

fn check(config: &Path) -> Output {
    run(&["capture", "--config", config.to_str().unwrap(), "--check"])
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `config/laptop.toml` with `edit` applied, beside its calibration.
fn laptop_with(dir: &Path, edit: impl Fn(&str) -> String) -> PathBuf {
    let text = std::fs::read_to_string(repo("config/laptop.toml")).unwrap();
    std::fs::copy(
        repo("config/laptop_calibration.toml"),
        dir.join("laptop_calibration.toml"),
    )
    .unwrap();
    let path = dir.join("rig.toml");
    std::fs::write(&path, edit(&text)).unwrap();
    path
}

/// The check fails, naming the file and every one of `needles`.
fn refused(config: &Path, needles: &[&str]) {
    let out = check(config);
    let err = stderr(&out);
    assert!(!out.status.success(), "accepted:\n{}", stdout(&out));
    assert!(err.contains("rig.toml"), "names the file: {err}");
    for n in needles {
        assert!(err.contains(n), "mentions {n:?}: {err}");
    }
}

#[test]
fn the_twenty_camera_stage_parses_and_spreads_over_four_usb_controllers() {
    let out = check(&repo("config/stage20.toml"));
    let text = stdout(&out);
    assert!(out.status.success(), "{text}\n{}", stderr(&out));
    assert!(text.contains("20 cameras at 30 fps"), "{text}");
    for i in 0..20 {
        assert!(text.contains(&format!("cam{i:02}")), "cam{i:02} listed");
    }
    let buses: Vec<&str> = text
        .lines()
        .filter(|l| l.trim_start().starts_with("pci-"))
        .collect();
    assert_eq!(buses.len(), 4, "{text}");
    assert!(
        buses
            .iter()
            .all(|l| l.contains("122.9 of 384 Mbit/s") && !l.contains("OVERLOADED")),
        "five MJPEG cameras per controller fit: {text}"
    );
    assert!(text.contains("rig config OK"), "{text}");
    assert!(!stderr(&out).contains("warning"), "{}", stderr(&out));
}

#[test]
fn the_laptop_rig_parses() {
    let out = check(&repo("config/laptop.toml"));
    let text = stdout(&out);
    assert!(out.status.success(), "{text}\n{}", stderr(&out));
    assert!(text.contains("2 cameras at 30 fps"), "{text}");
    assert!(text.contains("YUYV") && text.contains("MJPEG"), "{text}");
    assert!(text.contains("rig config OK"), "{text}");
}

#[test]
fn an_unknown_key_is_an_error_naming_it() {
    let tmp = tempfile::tempdir().unwrap();
    let rig = laptop_with(tmp.path(), |t| {
        t.replace("exposure = 150", "exposure_ms = 15")
    });
    refused(&rig, &["cameras[1].exposure_ms", "unknown key"]);
    let rig = laptop_with(tmp.path(), |t| format!("{t}\n[carve]\nresolutoin = 64\n"));
    refused(&rig, &["carve.resolutoin"]);
}

#[test]
fn the_stage_s_live_skeleton_runs_coarsened_and_a_bad_factor_names_its_key() {
    let rig = vocap::live::RigConfig::load(repo("config/stage20.toml")).unwrap();
    assert_eq!(
        rig.rig.skeleton_coarsen, 2,
        "the live skeleton at 64 voxels"
    );
    assert_eq!(
        rig.carve.resolution, 128,
        "the carve (and recordings) at full"
    );
    let tmp = tempfile::tempdir().unwrap();
    let rig = laptop_with(tmp.path(), |t| {
        t.replace("[rig]\n", "[rig]\nskeleton_coarsen = 9\n")
    });
    refused(&rig, &["rig.skeleton_coarsen", "1 to 8", "9"]);
}

#[test]
fn a_bad_pixel_format_is_an_error_naming_the_key_and_the_choices() {
    let tmp = tempfile::tempdir().unwrap();
    let rig = laptop_with(tmp.path(), |t| t.replace("\"YUYV\"", "\"H264\""));
    refused(&rig, &["cameras[0].pixel_format", "H264", "MJPEG", "YUYV"]);
}

#[test]
fn a_duplicate_camera_name_is_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let rig = laptop_with(tmp.path(), |t| {
        t.replace("name = \"cam01\"", "name = \"cam00\"")
    });
    refused(&rig, &["cameras[1].name", "\"cam00\" is listed twice"]);
}

#[test]
fn a_resolution_that_disagrees_with_the_calibration_is_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let rig = laptop_with(tmp.path(), |t| {
        t.replace(
            "pixel_format = \"MJPEG\"",
            "pixel_format = \"MJPEG\"\nwidth = 1280\nheight = 720",
        )
    });
    refused(
        &rig,
        &[
            "cameras[1].width",
            "1280x720",
            "calibrated at 640x480",
            "laptop_calibration.toml",
        ],
    );
}

#[test]
fn three_yuyv_cameras_on_one_controller_are_warned_about_before_streaming() {
    let tmp = tempfile::tempdir().unwrap();
    let mut text = std::fs::read_to_string(repo("config/stage20.toml")).unwrap();
    text = text
        .replace("pixel_format = \"MJPEG\"", "pixel_format = \"YUYV\"")
        .replace("../calibration/", "");
    std::fs::copy(
        repo("calibration/stage20_synthetic.toml"),
        tmp.path().join("stage20_synthetic.toml"),
    )
    .unwrap();
    let path = tmp.path().join("rig.toml");
    std::fs::write(&path, text).unwrap();
    let out = check(&path);
    assert!(
        out.status.success(),
        "a warning, not an error: {}",
        stderr(&out)
    );
    let err = stderr(&out);
    assert!(
        err.contains("pci-0000:00:14.0") && err.contains("cam00, cam01, cam02, cam03, cam04"),
        "names the bus and its cameras: {err}"
    );
    assert!(err.contains("ENOSPC"), "{err}");
    assert!(stdout(&out).contains("OVERLOADED"));
}

#[cfg(not(feature = "v4l"))]
#[test]
fn without_the_v4l_feature_a_rig_capture_says_how_to_get_it() {
    let out = run(&[
        "capture",
        "--config",
        repo("config/laptop.toml").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(
        err.contains("--features v4l") && err.contains("--check"),
        "{err}"
    );
}

#[test]
fn frames_recorded_as_jpeg_form_a_session_that_inspects_and_processes() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("rec");
    let out = run(&[
        "capture",
        "--synthetic",
        "starfish",
        "--cameras",
        "4",
        "--size",
        "160x120",
        "--loop-frames",
        "4",
        "--resolution",
        "32",
        "--listen",
        "127.0.0.1:0",
        "--frames",
        "12",
        "--record",
        rec.to_str().unwrap(),
        "--record-jpeg",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let frames = std::fs::read_dir(rec.join("frames/cam00")).unwrap();
    let names: Vec<String> = frames
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(!names.is_empty());
    assert!(names.iter().all(|n| n.ends_with(".jpg")), "{names:?}");
    let inspect = run(&["inspect", rec.to_str().unwrap()]);
    assert!(inspect.status.success(), "{}", stderr(&inspect));
    let processed = tmp.path().join("out");
    let p = run(&[
        "process",
        rec.to_str().unwrap(),
        "--out",
        processed.to_str().unwrap(),
        "--resolution",
        "32",
    ]);
    assert!(p.status.success(), "{}", stderr(&p));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(processed.join("report.json")).unwrap())
            .unwrap();
    assert!(processed.join("spine.json").is_file());
    let carved = report["frames"].as_array().unwrap();
    assert!(
        carved.len() >= 6 && carved.iter().all(|f| f["voxels"].as_u64().unwrap() > 0),
        "the JPEG frames carve: {report}"
    );
}
