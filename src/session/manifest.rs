//! `session.toml`, the session manifest (docs/FORMATS.md section 1): the
//! session's name, frame rate, frame count, length unit, the range of
//! empty frames, its cameras and the optional capture volume.
//!
//! Read with serde; unknown keys are warned about (the format may gain
//! optional fields), missing or mistyped keys and out-of-range values are
//! errors naming the file and the key.

use super::calibration::parse::line_of;
use super::calibration::write::fmt_f64;
use super::{
    FPS_RANGE, MAX_COORDINATE, MAX_FRAMES, SessionError, plain_serde_message, valid_camera_name,
};
use crate::geometry::Aabb;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::fmt::Write;
use std::path::Path;

/// The whole `session.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionManifest {
    /// The `[session]` table.
    pub session: SessionInfo,
    /// The `[[cameras]]` array, in the order frame sets list cameras.
    pub cameras: Vec<ManifestCamera>,
    /// `[volume]`: the capture volume in world coordinates (session units);
    /// `None` when it is to be estimated from the cameras.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub volume: Option<Aabb>,
}

/// The `[session]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionInfo {
    /// Session name (`camel-walk`).
    pub name: String,
    /// Nominal frame rate, frames per second (> 0).
    pub fps: f64,
    /// Number of frame sets, indices `0..frames`; `None` for a recording in
    /// progress or cut short (the count is then the highest index + 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames: Option<usize>,
    /// Length unit of calibration.toml and of all outputs (`"m"`).
    pub units: String,
    /// Inclusive range `[a, b]` of frames with the subject absent: never
    /// processed; their temporal median is the background when
    /// `background/` is missing.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "inclusive_range"
    )]
    pub empty_frames: Option<[usize; 2]>,
}

/// `empty_frames = [a, b]`: exactly two frame indices (an array of three
/// is refused, not read as its first two).
fn inclusive_range<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<[usize; 2]>, D::Error> {
    let v = Vec::<usize>::deserialize(d)?;
    match v[..] {
        [a, b] => Ok(Some([a, b])),
        _ => Err(serde::de::Error::custom(format!(
            "expected an inclusive range [a, b] of two frame indices, found {} values",
            v.len()
        ))),
    }
}

/// One `[[cameras]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestCamera {
    /// Camera name: matches a `name` in calibration.toml and names
    /// `frames/<name>/` and `background/<name>.png`.
    pub name: String,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
}

impl ManifestCamera {
    /// The manifest entry of `camera`: its name and image size.
    pub fn of(camera: &crate::geometry::Camera) -> Self {
        Self {
            name: camera.name.clone(),
            width: camera.width,
            height: camera.height,
        }
    }

    /// Refuse an image `path` of size `found` (width, height) that is not
    /// this camera's, naming camera and file.
    pub fn check_size(&self, path: &Path, found: (u32, u32)) -> Result<(), SessionError> {
        if found != (self.width, self.height) {
            return Err(SessionError::ImageSize {
                camera: self.name.clone(),
                path: path.to_path_buf(),
                found,
                expected: (self.width, self.height),
            });
        }
        Ok(())
    }
}

impl SessionManifest {
    /// Read and validate a `session.toml`.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, SessionError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| SessionError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, path)
    }

    /// Parse and validate manifest text; `source` names the file in errors.
    /// Unknown keys are logged with `tracing::warn!`, not rejected.
    pub fn from_toml_str(text: &str, source: &Path) -> Result<Self, SessionError> {
        let (manifest, unknown) = Self::parse(text, source)?;
        for key in unknown {
            tracing::warn!(file = %source.display(), "unknown key `{key}` ignored");
        }
        Ok(manifest)
    }

    /// Parse and validate; also return the dotted paths of unknown keys.
    fn parse(text: &str, source: &Path) -> Result<(Self, Vec<String>), SessionError> {
        let de = toml::de::Deserializer::parse(text).map_err(|e| SessionError::ManifestSyntax {
            path: source.to_path_buf(),
            line: e.span().map(|s| line_of(text, s.start)),
            message: e.message().trim().to_string(),
        })?;
        let mut unknown = Vec::new();
        let mut on_unknown = |p: serde_ignored::Path<'_>| unknown.push(p.to_string());
        let ignored = serde_ignored::Deserializer::new(de, &mut on_unknown);
        let manifest: Self = serde_path_to_error::deserialize(ignored).map_err(|e| {
            let mut key = e.path().to_string();
            let inner = e.into_inner();
            let mut problem = plain_serde_message(inner.message().trim());
            let mut line = inner.span().map(|s| line_of(text, s.start));
            // serde reports a missing key at its table: name the key itself.
            let missing = problem
                .strip_prefix("missing field `")
                .and_then(|m| m.strip_suffix('`'))
                .map(str::to_string);
            if let Some(field) = missing {
                key = if key == "." {
                    field
                } else {
                    format!("{key}.{field}")
                };
                problem = "missing".into();
                line = None; // the span is the enclosing table's
            }
            SessionError::Manifest {
                path: source.to_path_buf(),
                key,
                line,
                problem,
            }
        })?;
        manifest.validate(source)?;
        Ok((manifest, unknown))
    }

    /// Check the values: `fps` in [`FPS_RANGE`], image sizes > 0, unique camera names that
    /// can name a directory, at least one camera, `empty_frames` a <= b
    /// (within `frames` when given), `volume` finite with min < max and
    /// within [`MAX_COORDINATE`].
    /// `source` names the file in errors.
    pub fn validate(&self, source: &Path) -> Result<(), SessionError> {
        let err = |key: String, problem: String| SessionError::Manifest {
            path: source.to_path_buf(),
            key,
            line: None,
            problem,
        };
        let s = &self.session;
        if !FPS_RANGE.contains(&s.fps) {
            return Err(err(
                "session.fps".into(),
                format!(
                    "must be a number of frames per second from {:e} to {:e}, found {:?}",
                    FPS_RANGE.start(),
                    FPS_RANGE.end(),
                    s.fps
                ),
            ));
        }
        if s.units.trim().is_empty() {
            return Err(err(
                "session.units".into(),
                "must name a length unit (\"m\", \"mm\")".into(),
            ));
        }
        if let Some(n) = s.frames.filter(|&n| n > MAX_FRAMES) {
            return Err(err(
                "session.frames".into(),
                format!("{n} is beyond the limit of {MAX_FRAMES} frames"),
            ));
        }
        if let Some([a, b]) = s.empty_frames {
            if a > b {
                return Err(err(
                    "session.empty_frames".into(),
                    format!("[{a}, {b}] is not an inclusive range a <= b"),
                ));
            }
            if let Some(n) = s.frames.filter(|&n| b >= n) {
                return Err(err(
                    "session.empty_frames".into(),
                    format!("[{a}, {b}] reaches beyond the {n} frames"),
                ));
            }
        }
        if self.cameras.is_empty() {
            return Err(err("cameras".into(), "no [[cameras]] entries".into()));
        }
        let mut names = HashSet::new();
        for (i, c) in self.cameras.iter().enumerate() {
            if let Err(problem) = valid_camera_name(&c.name) {
                return Err(err(
                    format!("cameras[{i}].name"),
                    format!("{:?} {problem}", c.name),
                ));
            }
            if !names.insert(c.name.as_str()) {
                return Err(err(
                    format!("cameras[{i}].name"),
                    format!("camera {:?} is listed twice", c.name),
                ));
            }
            for (key, v) in [("width", c.width), ("height", c.height)] {
                if v == 0 {
                    return Err(err(
                        format!("cameras[{i}].{key}"),
                        format!("camera {:?}: must be positive", c.name),
                    ));
                }
            }
        }
        if let Some(v) = &self.volume {
            for axis in 0..3 {
                let (lo, hi) = (v.min[axis], v.max[axis]);
                if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                    return Err(err(
                        "volume".into(),
                        format!("min[{axis}] = {lo} must be finite and below max[{axis}] = {hi}"),
                    ));
                }
                if lo.abs().max(hi.abs()) > MAX_COORDINATE {
                    return Err(err(
                        "volume".into(),
                        format!(
                            "min[{axis}] = {lo:?}, max[{axis}] = {hi:?}: beyond the physical \
                             range (magnitude at most {MAX_COORDINATE:e} session units)"
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Frame count: `frames` when given.
    pub fn frames(&self) -> Option<usize> {
        self.session.frames
    }

    /// True when frame set `frame` lies in `empty_frames`.
    pub fn is_empty_frame(&self, frame: usize) -> bool {
        self.session
            .empty_frames
            .is_some_and(|[a, b]| (a..=b).contains(&frame))
    }

    /// Position of the camera called `name` in [`SessionManifest::cameras`].
    pub fn camera_index(&self, name: &str) -> Option<usize> {
        self.cameras.iter().position(|c| c.name == name)
    }

    /// The manifest as TOML, in the layout of docs/FORMATS.md section 1.
    pub fn to_toml_string(&self) -> String {
        let s = &self.session;
        let q = |x: &str| toml::Value::String(x.to_string()).to_string();
        let mut out = String::from("[session]\n");
        // `write!` into a String cannot fail.
        let _ = writeln!(out, "name = {}", q(&s.name));
        let _ = writeln!(out, "fps = {}", fmt_f64(s.fps));
        if let Some(n) = s.frames {
            let _ = writeln!(out, "frames = {n}");
        }
        let _ = writeln!(out, "units = {}", q(&s.units));
        if let Some([a, b]) = s.empty_frames {
            let _ = writeln!(out, "empty_frames = [{a}, {b}]");
        }
        for c in &self.cameras {
            let _ = write!(
                out,
                "\n[[cameras]]\nname = {}\nwidth = {}\nheight = {}\n",
                q(&c.name),
                c.width,
                c.height
            );
        }
        if let Some(v) = &self.volume {
            let f =
                |p: [f64; 3]| format!("[{}, {}, {}]", fmt_f64(p[0]), fmt_f64(p[1]), fmt_f64(p[2]));
            let _ = write!(out, "\n[volume]\nmin = {}\nmax = {}\n", f(v.min), f(v.max));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[session]
name = "camel-walk"
fps = 30
frames = 120
units = "m"
empty_frames = [0, 9]

[[cameras]]
name = "cam00"
width = 640
height = 480

[[cameras]]
name = "cam01"
width = 640
height = 480

[volume]
min = [-0.375, -0.375, 0.0]
max = [0.375, 0.375, 0.75]
"#;

    fn err(text: &str) -> String {
        SessionManifest::from_toml_str(text, Path::new("take1/session.toml"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn the_formats_example_reads_and_round_trips() {
        let m = SessionManifest::from_toml_str(GOOD, Path::new("s.toml")).unwrap();
        assert_eq!(m.session.fps, 30.0);
        assert_eq!(m.frames(), Some(120));
        assert!(m.is_empty_frame(9) && !m.is_empty_frame(10));
        assert_eq!(m.volume.unwrap().max, [0.375, 0.375, 0.75]);
        assert_eq!(m.camera_index("cam01"), Some(1));
        let back =
            SessionManifest::from_toml_str(&m.to_toml_string(), Path::new("s.toml")).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn optional_fields_may_be_absent_and_unknown_keys_are_not_errors() {
        let text = "[session]\nname = \"a\"\nfps = 25.0\nunits = \"mm\"\nexposure = 3\n\
                    [[cameras]]\nname = \"c\"\nwidth = 4\nheight = 3\ngain = 2\n";
        let m = SessionManifest::from_toml_str(text, Path::new("s.toml")).unwrap();
        assert_eq!(
            (m.frames(), m.session.empty_frames, m.volume),
            (None, None, None)
        );
    }

    #[test]
    fn missing_and_mistyped_keys_name_file_and_key() {
        let msg = err(&GOOD.replace("fps = 30\n", ""));
        assert!(
            msg.contains("take1/session.toml")
                && msg.contains("`session.fps`")
                && msg.contains("missing"),
            "{msg}"
        );
        let msg = err(&GOOD.replace("[[cameras]]", "[[camera]]"));
        assert!(msg.contains("`cameras`: missing"), "{msg}");
        let msg = err(&GOOD.replace("fps = 30", "fps = \"fast\""));
        assert!(
            msg.contains("take1/session.toml")
                && msg.contains("`session.fps`")
                && msg.contains("line 4"),
            "{msg}"
        );
        let msg = err(&GOOD.replace(
            "width = 640\nheight = 480\n\n[volume]",
            "width = \"wide\"\nheight = 480\n\n[volume]",
        ));
        assert!(msg.contains("`cameras[1].width`"), "{msg}");
        let msg = err(&GOOD.replace("frames = 120", "frames = -3"));
        assert!(
            msg.contains("`session.frames`") && msg.contains("a non-negative integer"),
            "{msg}"
        );
        assert!(!msg.contains("usize"), "{msg}");
        let msg = err("[session\nname = 1");
        assert!(
            msg.contains("take1/session.toml")
                && msg.contains("malformed TOML")
                && msg.contains("line 1"),
            "{msg}"
        );
    }

    #[test]
    fn out_of_range_values_name_the_key() {
        for (from, to, key) in [
            ("fps = 30", "fps = 0", "session.fps"),
            ("fps = 30", "fps = -inf", "session.fps"),
            (
                "empty_frames = [0, 9]",
                "empty_frames = [9, 0]",
                "session.empty_frames",
            ),
            (
                "empty_frames = [0, 9]",
                "empty_frames = [0, 200]",
                "session.empty_frames",
            ),
            ("width = 640", "width = 0", "cameras[0].width"),
            ("name = \"cam01\"", "name = \"cam00\"", "cameras[1].name"),
            (
                "min = [-0.375, -0.375, 0.0]",
                "min = [-0.375, 0.5, 0.0]",
                "volume",
            ),
            ("units = \"m\"", "units = \"\"", "session.units"),
            ("frames = 120", "frames = 10000000000", "session.frames"),
            ("name = \"cam01\"", "name = \"cam,01\"", "cameras[1].name"),
            ("name = \"cam01\"", "name = \" cam01\"", "cameras[1].name"),
            ("name = \"cam01\"", "name = \"cam01\\t\"", "cameras[1].name"),
        ] {
            let msg = err(&GOOD.replacen(from, to, 1));
            assert!(
                msg.contains("take1/session.toml") && msg.contains(&format!("`{key}`")),
                "{to}: {msg}"
            );
        }
    }
}
