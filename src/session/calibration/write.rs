//! Writing `calibration.toml` as aniposelib's `CameraGroup.dump` lays it
//! out: `[cam_0]`, `[cam_1]`, ... in order, then `[metadata]`, and no other
//! top-level table (aniposelib would read it as a camera).

use super::Calibration;
use crate::geometry::Camera;
use std::fmt::Write;

/// A float in Rust's shortest round-trip form, always with a decimal point
/// (`1.0`, `1.5e-7`, `1.0e20`), so that it reads back bit-exact as a TOML
/// float. Non-finite values are written as TOML's `inf` / `nan` (the reader
/// rejects them).
pub(crate) fn fmt_f64(x: f64) -> String {
    if x.is_nan() {
        return "nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf".into() } else { "-inf".into() };
    }
    let s = format!("{x:?}");
    if s.contains('.') {
        return s;
    }
    match s.find('e') {
        Some(e) => format!("{}.0{}", &s[..e], &s[e..]),
        None => format!("{s}.0"),
    }
}

fn fmt_list(xs: &[f64]) -> String {
    let items: Vec<String> = xs.iter().map(|&x| fmt_f64(x)).collect();
    format!("[{}]", items.join(", "))
}

/// A key, bare when TOML allows it, otherwise quoted.
fn fmt_key(key: &str) -> String {
    let bare = !key.is_empty()
        && key
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if bare {
        key.to_string()
    } else {
        toml::Value::String(key.to_string()).to_string()
    }
}

fn write_camera(out: &mut String, index: usize, cam: &Camera) {
    let m = &cam.matrix;
    let rows: Vec<String> = (0..3)
        .map(|r| fmt_list(&[m[(r, 0)], m[(r, 1)], m[(r, 2)]]))
        .collect();
    let r = cam.pose.rodrigues();
    let t = cam.pose.translation;
    // `write!` into a String cannot fail.
    let _ = writeln!(out, "[cam_{index}]");
    let _ = writeln!(out, "name = {}", toml::Value::String(cam.name.clone()));
    let _ = writeln!(out, "size = [{}, {}]", cam.width, cam.height);
    let _ = writeln!(out, "matrix = [{}]", rows.join(", "));
    let _ = writeln!(out, "distortions = {}", fmt_list(cam.lens.coefficients()));
    let _ = writeln!(out, "rotation = {}", fmt_list(&[r.x, r.y, r.z]));
    let _ = writeln!(out, "translation = {}", fmt_list(&[t.x, t.y, t.z]));
    if cam.lens.is_fisheye() {
        let _ = writeln!(out, "fisheye = true");
    }
    out.push('\n');
}

/// See [`Calibration::to_toml_string`].
pub(super) fn to_toml_string(calibration: &Calibration) -> String {
    let mut out = String::new();
    for (i, cam) in calibration.cameras.iter().enumerate() {
        write_camera(&mut out, i, cam);
    }
    let meta = &calibration.metadata;
    out.push_str("[metadata]\n");
    if let Some(adjusted) = meta.adjusted {
        let _ = writeln!(out, "adjusted = {adjusted}");
    }
    if let Some(error) = meta.error {
        let _ = writeln!(out, "error = {}", fmt_f64(error));
    }
    for (key, value) in &meta.extra {
        let value = match value {
            toml::Value::Float(f) => fmt_f64(*f),
            other => other.to_string(),
        };
        let _ = writeln!(out, "{} = {value}", fmt_key(key));
    }
    out
}
