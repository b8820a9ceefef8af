//! The volume stages through the real CLI (`vocap process`) on small
//! synthetic sessions, checked against the ground truth; and the bad inputs
//! of carving: a frame set with one camera, an all-background
//! frame, a miscalibrated camera.

mod common;

use common::{s, vocap_err, vocap_ok};
use std::fs;
use std::path::Path;
use vocap::geometry::Capsule;
use vocap::source::synthetic::accuracy::creature_sdf;
use vocap::source::synthetic::truth::Truth;
use vocap::surface::ply::read_ply;

fn synth(dir: &Path, creature: &str, frames: &str, cameras: &str, size: &str, extra: &[&str]) {
    let mut args = vec![
        "--quiet",
        "synth",
        "--creature",
        creature,
        "--frames",
        frames,
        "--cameras",
        cameras,
        "--size",
        size,
        "--out",
        s(dir),
    ];
    args.extend_from_slice(extra);
    vocap_ok(&args);
}

fn report(out: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(out.join("report.json")).unwrap()).unwrap()
}

#[test]
fn process_meshes_every_frame_close_to_the_true_surface() {
    let tmp = tempfile::tempdir().unwrap();
    for creature in ["starfish", "quadruped", "biped"] {
        let dir = tmp.path().join(creature);
        let out = tmp.path().join(format!("{creature}-out"));
        synth(&dir, creature, "2", "12", "320x240", &[]);
        let stdout = vocap_ok(&[
            "--quiet",
            "process",
            s(&dir),
            "--out",
            s(&out),
            "--save-meshes",
        ]);
        assert!(stdout.contains("processed 2 of 2 frame sets"), "{stdout}");
        let rep = report(&out);
        let truth = Truth::load(&tmp.path().join(format!("{creature}.truth.json"))).unwrap();
        for (k, frame) in rep["frames"].as_array().unwrap().iter().enumerate() {
            let voxel = frame["voxel"].as_f64().unwrap();
            let mesh = read_ply(&out.join(format!("meshes/{k:06}.ply"))).unwrap();
            assert_eq!(
                mesh.vertices.len() as u64,
                frame["vertices"].as_u64().unwrap()
            );
            assert!(
                mesh.edge_report().is_closed_manifold(),
                "{creature} frame {k}: not watertight"
            );
            let capsules: Vec<Capsule> =
                truth.frames[k].bones.iter().map(|b| b.capsule()).collect();
            // float32 PLY vertices: far below a voxel.
            let mean = mesh
                .vertices
                .iter()
                .map(|v| creature_sdf(&capsules, v).abs() / voxel)
                .sum::<f64>()
                / mesh.vertices.len() as f64;
            eprintln!(
                "{creature} frame {k}: {} vertices, mean distance {mean:.3} voxels",
                mesh.vertices.len()
            );
            assert!(
                mean <= 1.0,
                "{creature} frame {k}: mean vertex distance {mean:.3} voxels"
            );
        }
    }
}

#[test]
fn a_frame_set_with_one_camera_is_skipped_and_reported() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    synth(&dir, "starfish", "3", "4", "160x120", &[]);
    for cam in ["cam01", "cam02", "cam03"] {
        fs::remove_file(dir.join(format!("frames/{cam}/000001.png"))).unwrap();
    }
    let out = tmp.path().join("out");
    let stdout = vocap_ok(&["--quiet", "process", s(&dir), "--out", s(&out)]);
    assert!(stdout.contains("skipped frame 1"), "{stdout}");
    let rep = report(&out);
    assert_eq!(rep["skipped"][0]["frame"], 1);
    assert!(
        rep["skipped"][0]["reason"]
            .as_str()
            .unwrap()
            .contains("1 camera")
    );
    assert_eq!(rep["frames"].as_array().unwrap().len(), 2);
}

#[test]
fn an_all_background_frame_gives_an_empty_mesh_not_a_crash() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    synth(&dir, "biped", "3", "4", "160x120", &[]);
    // Frame 2 of every camera shows the empty stage (its clean plate).
    for c in 0..4 {
        fs::copy(
            dir.join(format!("background/cam0{c}.png")),
            dir.join(format!("frames/cam0{c}/000002.png")),
        )
        .unwrap();
    }
    let out = tmp.path().join("out");
    vocap_ok(&[
        "--quiet",
        "process",
        s(&dir),
        "--out",
        s(&out),
        "--save-meshes",
    ]);
    let rep = report(&out);
    let f2 = &rep["frames"][2];
    assert_eq!(f2["frame"], 2);
    assert_eq!(f2["vertices"], 0);
    assert!(
        f2["warnings"][0]
            .as_str()
            .unwrap()
            .contains("no foreground"),
        "{f2}"
    );
    assert!(rep["frames"][0]["vertices"].as_u64().unwrap() > 100);
}

#[test]
fn a_miscalibrated_camera_is_flagged_and_can_be_excluded() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    synth(&dir, "quadruped", "2", "12", "320x240", &[]);
    // Turn cam05 by ~3 degrees in the calibration (the footage is unchanged).
    let path = dir.join("calibration.toml");
    let mut cal = vocap::session::Calibration::load(&path).unwrap();
    let turn = nalgebra::Rotation3::from_scaled_axis(nalgebra::Vector3::new(0.0, 0.05, 0.0));
    cal.cameras[5].pose.rotation = turn * cal.cameras[5].pose.rotation;
    cal.save(&path).unwrap();
    let out = tmp.path().join("out");
    let stdout = vocap_ok(&["--quiet", "process", s(&dir), "--out", s(&out)]);
    assert!(
        stdout.contains("inconsistent") && stdout.contains("cam05"),
        "{stdout}"
    );
    let rep = report(&out);
    let flagged: Vec<&str> = rep["consistency"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["inconsistent"].as_bool().unwrap())
        .map(|c| c["camera"].as_str().unwrap())
        .collect();
    assert_eq!(flagged, ["cam05"], "{}", rep["consistency"]);
    let out2 = tmp.path().join("out2");
    let stdout = vocap_ok(&[
        "--quiet",
        "process",
        s(&dir),
        "--out",
        s(&out2),
        "--exclude-inconsistent",
    ]);
    assert!(
        stdout.contains("cam05") && stdout.contains("excluded"),
        "{stdout}"
    );
    let rep2 = report(&out2);
    let v1 = rep["frames"][1]["voxels"].as_u64().unwrap();
    let v2 = rep2["frames"][1]["voxels"].as_u64().unwrap();
    assert!(
        v2 > v1,
        "without the bad camera the hull is no longer eaten away ({v2} vs {v1} voxels)"
    );
}

#[test]
fn process_refuses_bad_input_naming_the_culprit() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    synth(&dir, "starfish", "2", "3", "64x48", &[]);
    fs::remove_file(dir.join("background/cam01.png")).unwrap();
    let err = vocap_err(&["process", s(&dir), "--out", s(&tmp.path().join("o"))]);
    assert!(err.contains("cam01") && err.contains("background"), "{err}");
    let err = vocap_err(&[
        "process",
        s(&dir),
        "--out",
        s(&tmp.path().join("o")),
        "--resolution",
        "0",
    ]);
    assert!(err.contains("--resolution"), "{err}");
}

#[test]
fn without_a_volume_the_capture_volume_is_estimated_from_the_cameras() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    synth(&dir, "quadruped", "1", "8", "160x120", &[]);
    let manifest = fs::read_to_string(dir.join("session.toml")).unwrap();
    let cut = manifest
        .find("[volume]")
        .expect("synthetic sessions give a volume");
    fs::write(dir.join("session.toml"), &manifest[..cut]).unwrap();
    let out = tmp.path().join("out");
    vocap_ok(&["--quiet", "process", s(&dir), "--out", s(&out)]);
    let rep = report(&out);
    assert!(
        rep["warnings"][0].as_str().unwrap().contains("no [volume]"),
        "{}",
        rep["warnings"]
    );
    // The quadruped is ~63 cm tall: 128 voxels along its box, not the room.
    let voxel = rep["frames"][0]["voxel"].as_f64().unwrap();
    assert!(voxel > 0.003 && voxel < 0.008, "voxel {voxel} m");
    assert!(rep["frames"][0]["vertices"].as_u64().unwrap() > 1000);
}

#[test]
fn impossible_or_lossy_runs_are_refused_or_reported() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    synth(&dir, "tarantula", "1", "6", "160x120", &["--scale", "3"]);
    let o = tmp.path().join("o");
    // Tolerating as many disagreements as there are cameras carves nothing.
    let err = vocap_err(&["process", s(&dir), "--out", s(&o), "--tolerate", "5"]);
    assert!(
        err.contains("--tolerate 5") && err.contains("6 cameras"),
        "{err}"
    );
    // A camera without any frame is named, not silently "consistent".
    for f in fs::read_dir(dir.join("frames/cam02")).unwrap() {
        fs::remove_file(f.unwrap().path()).unwrap();
    }
    let stdout = vocap_ok(&["--quiet", "process", s(&dir), "--out", s(&o)]);
    assert!(stdout.contains("camera cam02: no frames"), "{stdout}");
    let rep = report(&o);
    let cam02 = rep["consistency"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["camera"] == "cam02")
        .unwrap()
        .clone();
    assert_eq!(cam02["frames"], 0);
    assert_eq!(cam02["inconsistent"], false);
    // At 160x120 the scaled tarantula's legs break off: said, not hidden.
    assert!(stdout.contains("detached pieces"), "{stdout}");
}

#[test]
fn a_corrupt_frame_costs_its_cameras_vote_not_the_session() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    synth(&dir, "starfish", "2", "5", "160x120", &[]);
    let png = dir.join("frames/cam03/000001.png");
    let bytes = fs::read(&png).unwrap();
    fs::write(&png, &bytes[..bytes.len() / 2]).unwrap();
    let o = tmp.path().join("o");
    let stdout = vocap_ok(&["--quiet", "process", s(&dir), "--out", s(&o)]);
    assert!(stdout.contains("processed 2 of 2"), "{stdout}");
    assert!(stdout.contains("cam03, frame 1: unreadable"), "{stdout}");
    let rep = report(&o);
    assert_eq!(rep["frames"][1]["cameras"], 4);
    assert!(rep["frames"][1]["vertices"].as_u64().unwrap() > 100);
}
