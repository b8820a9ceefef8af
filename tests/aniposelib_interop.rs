//! Files vocap writes load unchanged in aniposelib and project the same
//! (docs/FORMATS.md section 2: "vocap's own must load in them").
//!
//! Needs a Python with aniposelib: `VOCAP_PYTHON` (default `python3`).
//! `.ci/run` installs one; under `CI=true` a missing one fails the test.

mod common;

use nalgebra::Matrix3;
use std::io::Write;
use std::process::{Command, Stdio};
use vocap::geometry::{Camera, LensModel, Point3, RigidTransform, Vector3};
use vocap::session::{Calibration, CalibrationMetadata};

fn python() -> Option<String> {
    let python = std::env::var("VOCAP_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&python)
        .args(["-c", "import aniposelib"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if ok {
        return Some(python);
    }
    let msg =
        format!("{python} cannot import aniposelib (set VOCAP_PYTHON or `pip install aniposelib`)");
    common::skip_unless_ci(&msg);
    None
}

/// Project `points` with aniposelib after it loads `calibration`.
fn aniposelib_projections(
    python: &str,
    calibration: &Calibration,
    points: &[Point3],
) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("calibration.toml");
    calibration.save(&path).unwrap();
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/calibration/project_with_aniposelib.py"
    );
    let mut child = Command::new(python)
        .arg(script)
        .arg(&path)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let input: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(serde_json::to_string(&input).unwrap().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "aniposelib failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn check(python: &str, calibration: &Calibration) {
    let points: Vec<Point3> = (0..40)
        .map(|k| {
            let t = k as f64;
            Point3::new(
                0.3 * (0.7 * t).sin(),
                0.3 * (1.3 * t).cos(),
                0.05 + 0.6 * ((0.37 * t).sin() * 0.5 + 0.5),
            )
        })
        .collect();
    let theirs = aniposelib_projections(python, calibration, &points);
    let cams = theirs["cameras"].as_array().unwrap();
    assert_eq!(cams.len(), calibration.cameras.len());
    let mut worst: f64 = 0.0;
    // aniposelib orders cameras by table name as text (cam_10 before
    // cam_2): match them by name.
    for cam in &calibration.cameras {
        let t = cams
            .iter()
            .find(|t| t["name"] == cam.name.as_str())
            .unwrap_or_else(|| panic!("aniposelib lost camera {}", cam.name));
        assert_eq!(t["size"][0].as_u64().unwrap(), cam.width as u64);
        assert_eq!(t["size"][1].as_u64().unwrap(), cam.height as u64);
        assert_eq!(
            t["fisheye"].as_bool().unwrap(),
            cam.lens.is_fisheye(),
            "{}",
            cam.name
        );
        for (p, px) in points.iter().zip(t["pixels"].as_array().unwrap()) {
            let ours = cam.project(p).unwrap();
            let (u, v) = (px[0].as_f64().unwrap(), px[1].as_f64().unwrap());
            worst = worst.max((ours.x - u).abs().max((ours.y - v).abs()));
        }
    }
    eprintln!("worst difference to aniposelib: {worst:.2e} px");
    assert!(worst < 1e-6, "projections differ by {worst} px");
}

#[test]
fn the_stage_calibration_loads_in_aniposelib_and_projects_the_same() {
    let Some(python) = python() else { return };
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/calibration/stage20_synthetic.toml"
    );
    check(&python, &Calibration::load(path).unwrap());
}

#[test]
fn a_fisheye_calibration_written_by_vocap_loads_in_aniposelib() {
    let Some(python) = python() else { return };
    let cameras = (0..3)
        .map(|i| Camera {
            name: format!("fish{i}"),
            width: 800,
            height: 600,
            matrix: Matrix3::new(
                300.0 + 10.0 * i as f64,
                0.0,
                401.5,
                0.0,
                301.0,
                298.0,
                0.0,
                0.0,
                1.0,
            ),
            lens: LensModel::Fisheye {
                coefficients: [0.02, -0.004, 0.001 * i as f64, -0.0002],
            },
            pose: RigidTransform::look_at(
                &Point3::new(
                    2.0 * (i as f64 * 2.1).cos(),
                    2.0 * (i as f64 * 2.1).sin(),
                    1.0 + 0.2 * i as f64,
                ),
                &Point3::new(0.0, 0.0, 0.35),
                &Vector3::z(),
            )
            .unwrap(),
        })
        .collect();
    let calibration = Calibration {
        cameras,
        metadata: CalibrationMetadata {
            adjusted: Some(true),
            error: Some(0.41),
            extra: Default::default(),
        },
    };
    check(&python, &calibration);
}
