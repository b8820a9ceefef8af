//! Tests of the calibration reader and writer against files written by
//! aniposelib itself and OpenCV's projections (fixtures/calibration/).

use super::*;
use crate::geometry::{LensModel, Point3};
use std::path::PathBuf;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/calibration")
        .join(name)
}

/// A valid camera table `[cam_<index>]`, with `changes` replacing keys
/// (value `None` removes the key).
fn cam_table(index: usize, name: &str, changes: &[(&str, Option<&str>)]) -> String {
    let name = format!("{name:?}");
    let mut keys: Vec<(&str, String)> = vec![
        ("name", name),
        ("size", "[640, 480]".into()),
        (
            "matrix",
            "[[800.0, 0.0, 319.5], [0.0, 800.0, 239.5], [0.0, 0.0, 1.0]]".into(),
        ),
        ("distortions", "[-0.1, 0.01, 0.0, 0.0, 0.0]".into()),
        ("rotation", "[0.1, 0.2, 0.3]".into()),
        ("translation", "[0.0, 0.1, 2.0]".into()),
    ];
    for (key, value) in changes {
        keys.retain(|(k, _)| k != key);
        if let Some(v) = value {
            keys.push((key, v.to_string()));
        }
    }
    let mut out = format!("[cam_{index}]\n");
    for (k, v) in keys {
        out.push_str(&format!("{k} = {v}\n"));
    }
    out.push('\n');
    out
}

fn parse_err(text: &str) -> String {
    match Calibration::from_toml_str(text, Path::new("rig/calibration.toml")) {
        Ok(_) => panic!("accepted bad calibration:\n{text}"),
        Err(e) => e.to_string(),
    }
}

/// The message names the file, the table and the key.
fn assert_names(msg: &str, parts: &[&str]) {
    assert!(msg.contains("rig/calibration.toml"), "no file in: {msg}");
    for p in parts {
        assert!(msg.contains(p), "{p:?} missing from: {msg}");
    }
}

#[test]
fn aniposelib_pinhole_fixture_loads() {
    let c = Calibration::load(fixture("aniposelib_4cam.toml")).unwrap();
    let names: Vec<&str> = c.cameras.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["cam00", "cam01", "cam02", "cam03"]);
    let cam2 = c.camera("cam02").unwrap();
    assert_eq!((cam2.width, cam2.height), (640, 480));
    assert_eq!(cam2.fx(), 620.0);
    assert_eq!(
        cam2.lens,
        LensModel::Pinhole {
            coefficients: [-0.21, 0.11, 0.0002, 0.0003, -0.04]
        }
    );
    assert_eq!(c.metadata.adjusted, Some(false));
    assert_eq!(c.metadata.error, Some(0.3172));
    assert_eq!(
        c.metadata.extra.get("charuco_square_size"),
        Some(&toml::Value::Integer(39))
    );
    assert_eq!(c.camera_index("cam03"), Some(3));
}

#[test]
fn aniposelib_fisheye_fixture_loads() {
    let c = Calibration::load(fixture("aniposelib_fisheye.toml")).unwrap();
    assert_eq!(c.cameras.len(), 4);
    assert!(c.cameras.iter().all(|cam| cam.lens.is_fisheye()));
    assert_eq!(
        c.cameras[0].lens,
        LensModel::Fisheye {
            coefficients: [0.03, -0.01, 0.002, -0.0005]
        }
    );
}

#[derive(serde::Deserialize)]
struct Projections {
    points: Vec<[f64; 3]>,
    cameras: Vec<ProjectedCamera>,
}

#[derive(serde::Deserialize)]
struct ProjectedCamera {
    name: String,
    pixels: Vec<[f64; 2]>,
}

/// Largest distance (px) between our projection and OpenCV's.
fn worst_projection_error(toml_name: &str, json_name: &str) -> f64 {
    let c = Calibration::load(fixture(toml_name)).unwrap();
    let text = std::fs::read_to_string(fixture(json_name)).unwrap();
    let p: Projections = serde_json::from_str(&text).unwrap();
    assert_eq!(p.cameras.len(), c.cameras.len());
    let mut worst: f64 = 0.0;
    for pc in &p.cameras {
        let cam = c.camera(&pc.name).unwrap();
        assert_eq!(pc.pixels.len(), p.points.len());
        for (x, want) in p.points.iter().zip(&pc.pixels) {
            let got = cam.project(&Point3::new(x[0], x[1], x[2])).unwrap();
            worst = worst.max((got.x - want[0]).hypot(got.y - want[1]));
        }
    }
    worst
}

#[test]
fn pinhole_projections_match_opencv() {
    let worst = worst_projection_error("aniposelib_4cam.toml", "aniposelib_4cam_projections.json");
    eprintln!("pinhole: worst error vs OpenCV {worst:e} px");
    assert!(
        worst < 1e-6,
        "worst pinhole error vs cv2.projectPoints: {worst} px"
    );
}

#[test]
fn fisheye_projections_match_opencv() {
    let worst = worst_projection_error(
        "aniposelib_fisheye.toml",
        "aniposelib_fisheye_projections.json",
    );
    eprintln!("fisheye: worst error vs OpenCV {worst:e} px");
    assert!(
        worst < 1e-6,
        "worst fisheye error vs cv2.fisheye.projectPoints: {worst} px"
    );
}

fn assert_same_calibration(a: &Calibration, b: &Calibration) {
    assert_eq!(a.metadata, b.metadata);
    assert_eq!(a.cameras.len(), b.cameras.len());
    for (x, y) in a.cameras.iter().zip(&b.cameras) {
        assert_eq!(x.name, y.name);
        assert_eq!((x.width, x.height), (y.width, y.height));
        assert_eq!(x.matrix, y.matrix, "{}: matrix", x.name);
        assert_eq!(x.lens, y.lens, "{}: lens", x.name);
        let dr = (x.pose.rotation.matrix() - y.pose.rotation.matrix())
            .abs()
            .max();
        let dt = (x.pose.translation - y.pose.translation).abs().max();
        assert!(
            dr < 1e-12 && dt < 1e-12,
            "{}: pose moved by {dr} / {dt}",
            x.name
        );
    }
}

#[test]
fn write_then_read_round_trips_both_fixtures() {
    for name in ["aniposelib_4cam.toml", "aniposelib_fisheye.toml"] {
        let original = Calibration::load(fixture(name)).unwrap();
        let text = original.to_toml_string();
        let back = Calibration::from_toml_str(&text, Path::new("written.toml")).unwrap();
        assert_same_calibration(&original, &back);
    }
}

#[test]
fn awkward_floats_read_back_bit_exact() {
    for x in [0.1 + 0.2, 1e-17, -2.5e-300, 1e20, 123456789.0, -0.0, 5e-324] {
        let s = write::fmt_f64(x);
        assert!(s.contains('.'), "{s} has no decimal point");
        let v: toml::Table = format!("x = {s}").parse().unwrap();
        assert_eq!(v["x"].as_float().unwrap().to_bits(), x.to_bits(), "{s}");
    }
}

#[test]
fn save_and_load_through_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("calibration.toml");
    let original = Calibration::load(fixture("aniposelib_4cam.toml")).unwrap();
    original.save(&path).unwrap();
    assert_same_calibration(&original, &Calibration::load(&path).unwrap());
}

#[test]
fn written_file_has_only_camera_tables_and_metadata() {
    let c = Calibration::load(fixture("aniposelib_fisheye.toml")).unwrap();
    let mut mixed = Calibration::load(fixture("aniposelib_4cam.toml")).unwrap();
    mixed.cameras.push(c.cameras[0].clone());
    mixed.cameras[4].name = "wide".into();
    let table: toml::Table = mixed.to_toml_string().parse().unwrap();
    let keys: Vec<&str> = table.keys().map(|k| k.as_str()).collect();
    assert_eq!(
        keys,
        ["cam_0", "cam_1", "cam_2", "cam_3", "cam_4", "metadata"]
    );
    for i in 0..4 {
        assert!(table[&format!("cam_{i}")].get("fisheye").is_none());
    }
    assert_eq!(table["cam_4"]["fisheye"].as_bool(), Some(true));
}

#[test]
fn cameras_are_ordered_by_numeric_suffix() {
    let text: String = [10, 2, 1, 0]
        .iter()
        .map(|&i| cam_table(i, &format!("c{i}"), &[]))
        .collect();
    let c = Calibration::from_toml_str(&text, Path::new("x.toml")).unwrap();
    let names: Vec<&str> = c.cameras.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["c0", "c1", "c2", "c10"]);
}

#[test]
fn integers_floats_and_trailing_commas_are_numbers() {
    let text = cam_table(
        0,
        "a",
        &[
            ("size", Some("[ 640.0, 480,]")),
            (
                "matrix",
                Some("[ [ 800, 0, 320,], [ 0, 800.5, 240,], [ 0, 0, 1,],]"),
            ),
            ("rotation", Some("[0, 0, 0]")),
        ],
    );
    let c = Calibration::from_toml_str(&text, Path::new("x.toml")).unwrap();
    assert_eq!((c.cameras[0].width, c.cameras[0].height), (640, 480));
    assert_eq!(c.cameras[0].fy(), 800.5);
}

#[test]
fn malformed_toml_names_file_and_line() {
    let text = format!("{}matrix = [1, 2\n", cam_table(0, "a", &[]));
    let msg = parse_err(&text);
    assert_names(&msg, &["malformed TOML", "line 9"]);
}

#[test]
fn stray_top_level_table_is_rejected_by_name() {
    let text = format!("{}[board]\nsquares = 7\n", cam_table(0, "a", &[]));
    assert_names(&parse_err(&text), &["`board`", "neither a camera"]);
    let text = format!("version = 2\n{}", cam_table(0, "a", &[]));
    assert_names(&parse_err(&text), &["`version`"]);
}

#[test]
fn no_cameras_is_rejected() {
    assert_names(
        &parse_err("[metadata]\nerror = 0.1\n"),
        &["no camera tables"],
    );
}

#[test]
fn repeated_camera_index_is_rejected() {
    let text = format!("{}[cam_01]\nname = \"b\"\n", cam_table(1, "a", &[]));
    assert_names(
        &parse_err(&text),
        &["[cam_01]", "[cam_1]", "same camera index"],
    );
}

#[test]
fn missing_key_names_table_and_key() {
    for key in [
        "name",
        "size",
        "matrix",
        "distortions",
        "rotation",
        "translation",
    ] {
        let text = format!(
            "{}{}",
            cam_table(0, "a", &[]),
            cam_table(1, "b", &[(key, None)])
        );
        assert_names(
            &parse_err(&text),
            &["[cam_1]", &format!("missing key `{key}`")],
        );
    }
}

#[test]
fn wrong_type_names_table_and_key() {
    let cases = [
        ("name", "7", "`name`: expected a string, found an integer"),
        ("size", "\"640x480\"", "`size`: expected an array"),
        (
            "rotation",
            "[0.1, \"y\", 0.3]",
            "`rotation[1]`: expected a number, found a string",
        ),
        (
            "matrix",
            "[1, 2, 3]",
            "`matrix[0]`: expected a row of 3 numbers",
        ),
        ("fisheye", "\"yes\"", "`fisheye`: expected a boolean"),
    ];
    for (key, value, want) in cases {
        let msg = parse_err(&cam_table(3, "a", &[(key, Some(value))]));
        assert_names(&msg, &["[cam_3]", want]);
    }
    let text = format!("{}metadata = 3\n", "");
    assert_names(&parse_err(&text), &["[metadata]", "expected a table"]);
}

#[test]
fn matrix_of_wrong_shape_is_rejected() {
    let cases = [
        ("[[800.0, 0.0, 320.0], [0.0, 800.0, 240.0]]", "found 2 rows"),
        (
            "[[800.0, 0.0], [0.0, 800.0], [0.0, 0.0]]",
            "found 2 numbers in row 0",
        ),
        (
            "[[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 2.0]]",
            "[0, fy, cy], [0, 0, 1]]",
        ),
        (
            "[[800.0, 0.0, 320.0], [5.0, 800.0, 240.0], [0.0, 0.0, 1.0]]",
            "found [5, 800",
        ),
    ];
    for (value, want) in cases {
        let msg = parse_err(&cam_table(0, "a", &[("matrix", Some(value))]));
        assert_names(&msg, &["[cam_0]", "`matrix`", want]);
    }
}

#[test]
fn vectors_of_wrong_length_are_rejected() {
    for (key, value, want) in [
        ("size", "[640]", "expected 2 numbers, found 1 value"),
        (
            "rotation",
            "[0.1, 0.2]",
            "expected 3 numbers, found 2 values",
        ),
        (
            "translation",
            "[0.1, 0.2, 0.3, 1.0]",
            "expected 3 numbers, found 4 values",
        ),
    ] {
        let msg = parse_err(&cam_table(0, "a", &[(key, Some(value))]));
        assert_names(&msg, &["[cam_0]", &format!("`{key}`"), want]);
    }
}

#[test]
fn distortion_count_must_fit_the_lens_model() {
    let four = "[0.1, 0.01, 0.0, 0.0]";
    let msg = parse_err(&cam_table(0, "a", &[("distortions", Some(four))]));
    assert_names(
        &msg,
        &[
            "[cam_0]",
            "`distortions`",
            "4 coefficients",
            "add fisheye = true",
        ],
    );
    let msg = parse_err(&cam_table(
        0,
        "a",
        &[
            ("fisheye", Some("true")),
            ("distortions", Some("[0.1, 0.0, 0.0, 0.0, 0.0]")),
        ],
    ));
    assert_names(
        &msg,
        &[
            "[cam_0]",
            "`distortions`",
            "5 coefficients",
            "fisheye model takes 4",
        ],
    );
    let msg = parse_err(&cam_table(
        0,
        "a",
        &[(
            "distortions",
            Some("[0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]"),
        )],
    ));
    assert_names(&msg, &["[cam_0]", "8 coefficients"]);
    // 4 with fisheye = true is fine.
    let text = cam_table(
        0,
        "a",
        &[("fisheye", Some("true")), ("distortions", Some(four))],
    );
    assert!(
        Calibration::from_toml_str(&text, Path::new("x"))
            .unwrap()
            .cameras[0]
            .lens
            .is_fisheye()
    );
}

#[test]
fn duplicate_camera_names_are_rejected() {
    let text = format!("{}{}", cam_table(0, "left", &[]), cam_table(1, "left", &[]));
    assert_names(&parse_err(&text), &["[cam_0]", "[cam_1]", "\"left\""]);
}

#[test]
fn non_finite_numbers_are_rejected() {
    for (key, value, want) in [
        ("translation", "[0.0, inf, 2.0]", "`translation[1]`: inf"),
        (
            "distortions",
            "[nan, 0.0, 0.0, 0.0, 0.0]",
            "`distortions[0]`: NaN",
        ),
        (
            "matrix",
            "[[800.0, 0.0, -inf], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]]",
            "`matrix[0][2]`",
        ),
    ] {
        let msg = parse_err(&cam_table(2, "a", &[(key, Some(value))]));
        assert_names(&msg, &["[cam_2]", want, "not a finite number"]);
    }
    let text = format!("{}[metadata]\nerror = nan\n", cam_table(0, "a", &[]));
    assert_names(&parse_err(&text), &["[metadata]", "`error`"]);
}

#[test]
fn non_positive_focal_length_or_size_is_rejected() {
    let msg = parse_err(&cam_table(
        0,
        "a",
        &[(
            "matrix",
            Some("[[800.0, 0.0, 320.0], [0.0, -800.0, 240.0], [0.0, 0.0, 1.0]]"),
        )],
    ));
    assert_names(
        &msg,
        &[
            "[cam_0]",
            "`matrix[1][1]`",
            "focal length must be positive",
            "-800",
        ],
    );
    for (value, key) in [
        ("[0, 480]", "size[0]"),
        ("[640, -1]", "size[1]"),
        ("[640.5, 480]", "size[0]"),
    ] {
        let msg = parse_err(&cam_table(0, "a", &[("size", Some(value))]));
        assert_names(
            &msg,
            &["[cam_0]", &format!("`{key}`"), "positive whole number"],
        );
    }
}

#[test]
fn camera_names_must_name_a_directory() {
    for bad in ["", "../up", "a/b", "cam,0", " cam0", "cam0 "] {
        let msg = parse_err(&cam_table(0, bad, &[]));
        assert_names(&msg, &["[cam_0]", "`name`"]);
    }
}

#[test]
fn unreadable_file_names_the_path() {
    let err = Calibration::load("/nonexistent/calibration.toml").unwrap_err();
    assert!(
        err.to_string().contains("/nonexistent/calibration.toml"),
        "{err}"
    );
}

#[test]
fn poses_near_half_turns_and_identity_round_trip() {
    let mut c = Calibration::load(fixture("aniposelib_4cam.toml")).unwrap();
    let pi = std::f64::consts::PI;
    let rvecs = [
        [0.0, 0.0, 0.0],
        [1e-9, -2e-9, 3e-10],
        [pi - 1e-7, 0.0, 0.0],
        [0.0, (pi - 1e-4) * 0.6, (pi - 1e-4) * 0.8],
    ];
    for (cam, r) in c.cameras.iter_mut().zip(rvecs) {
        cam.pose = crate::geometry::RigidTransform::from_rodrigues(r.into(), cam.pose.translation);
    }
    let back = Calibration::from_toml_str(&c.to_toml_string(), Path::new("w.toml")).unwrap();
    assert_same_calibration(&c, &back);
}
