//! The rig configuration (`config/stage20.toml`, `config/laptop.toml`;
//! `vocap capture --config RIG.toml`): the cameras of a live rig (V4L2
//! device, resolution, frame rate, pixel format, fixed exposure, white
//! balance and gain), the calibration file, the stage settings (the same
//! `[segment]`, `[carve]`, `[surface]`, `[skeleton]` tables as the stages'
//! own configs), recording, the USB bandwidth model and the HTTP address.
//!
//! Parsing is strict: an unknown key, a bad value, a duplicate camera, a
//! camera missing from the calibration or a resolution that disagrees with
//! it is a [`RigError`] naming the file and the key. Paths in the file
//! (`rig.calibration`) are relative to the file's own directory.
//!
//! ```toml
//! [rig]
//! name = "laptop"
//! calibration = "laptop_calibration.toml"
//! fps = 30.0
//!
//! [camera_defaults]
//! width = 640
//! height = 480
//! pixel_format = "MJPEG"
//!
//! [[cameras]]
//! name = "cam00"
//! device = "/dev/video0"
//! ```

use super::v4l::format::PixelFormat;
use super::v4l::usb::UsbModel;
use crate::carve::CarveConfig;
use crate::geometry::Aabb;
use crate::segment::SegmentConfig;
use crate::session::calibration::parse::line_of;
use crate::session::{Calibration, CalibrationError, plain_serde_message};
use crate::skeleton::SkeletonConfig;
use crate::surface::SurfaceConfig;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

/// Errors of a rig configuration, each naming the file (and the key).
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    /// The file could not be read.
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        /// The rig file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Not valid TOML.
    #[error("{}{}: {message}", path.display(), line.map(|l| format!(", line {l}")).unwrap_or_default())]
    Syntax {
        /// The rig file.
        path: PathBuf,
        /// 1-based line, when known.
        line: Option<usize>,
        /// The parser's message.
        message: String,
    },
    /// A key that is unknown, missing or has a bad value.
    #[error("{}: key `{key}`{}: {problem}", path.display(), line.map(|l| format!(" (line {l})")).unwrap_or_default())]
    Key {
        /// The rig file.
        path: PathBuf,
        /// Dotted path of the key (`cameras[3].pixel_format`).
        key: String,
        /// 1-based line, when known.
        line: Option<usize>,
        /// What is wrong.
        problem: String,
    },
    /// The calibration file named by `rig.calibration` could not be loaded.
    #[error("{}: key `rig.calibration`: {source}", path.display())]
    Calibration {
        /// The rig file.
        path: PathBuf,
        /// Why the calibration could not be loaded (names its file).
        source: Box<CalibrationError>,
    },
}

/// The `[rig]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigInfo {
    /// The rig's name (recorded sessions are named `capture-<name>`).
    pub name: String,
    /// The calibration file (anipose `calibration.toml`, docs/FORMATS.md 2),
    /// relative to the rig file's directory; every camera must be in it,
    /// at the same resolution.
    pub calibration: PathBuf,
    /// Nominal frame rate of the rig, frames per second (each camera's
    /// default `fps`; sync forms frame sets at this rate).
    pub fps: f64,
    /// Length unit of the calibration and outputs (default `"m"`).
    #[serde(default = "default_units")]
    pub units: String,
    /// HTTP status/control address (default 127.0.0.1:8750); the command
    /// line's `--listen` overrides it.
    #[serde(default = "default_listen")]
    pub listen: SocketAddr,
    /// Frames grabbed from every camera before capture, with the subject
    /// out of the volume, whose temporal median is each camera's background
    /// (thesis 4.2; default 15).
    #[serde(default = "default_background_frames")]
    pub background_frames: usize,
    /// V4L2 buffers queued per camera at stream start (6 to 8 advised, 2 to
    /// 32 accepted; default 6).
    #[serde(default = "default_buffers")]
    pub buffers: u32,
    /// A camera delivering nothing for this long, ms, is reported and
    /// reopened (default 2000).
    #[serde(default = "default_frame_timeout_ms")]
    pub frame_timeout_ms: u64,
    /// Live only: the per-frame skeleton runs on the carve reduced by this
    /// integer factor (majority of each N^3 block) and surfaced again,
    /// about N^2 times fewer triangles, so it keeps up with the cameras;
    /// the page's mesh, the recording and `vocap process` keep the full
    /// `[carve]` resolution. 1 to 8; default 1 (the carve's own surface);
    /// `--skeleton-coarsen` overrides it.
    #[serde(default = "default_skeleton_coarsen")]
    pub skeleton_coarsen: usize,
}

fn default_units() -> String {
    "m".into()
}
fn default_listen() -> SocketAddr {
    crate::live::http::DEFAULT_LISTEN
        .parse()
        .expect("the default listen address parses")
}
fn default_background_frames() -> usize {
    15
}
fn default_buffers() -> u32 {
    6
}
fn default_frame_timeout_ms() -> u64 {
    2000
}
fn default_skeleton_coarsen() -> usize {
    1
}

/// One `[[cameras]]` entry as written, or `[camera_defaults]`: the
/// defaults apply to every camera that does not set them itself (and
/// cannot give a `name` or `device`, which each camera names itself).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSettings {
    /// The camera's name, as in the calibration (`cam00`); required.
    pub name: Option<String>,
    /// Its V4L2 device, required: `/dev/videoN` or, better (stable across
    /// reboots and replugging), `/dev/v4l/by-id/...` or `/dev/v4l/by-path/...`.
    pub device: Option<PathBuf>,
    /// Image width, pixels (default 640).
    pub width: Option<u32>,
    /// Image height, pixels (default 480).
    pub height: Option<u32>,
    /// Frames per second asked of the camera (default `rig.fps`).
    pub fps: Option<f64>,
    /// `"MJPEG"` (recorded undecoded) or `"YUYV"` (JPEG-encoded by the
    /// recorder); default MJPEG.
    pub pixel_format: Option<PixelFormat>,
    /// Fixed exposure, V4L2 `exposure_time_absolute` in units of 100 us
    /// (auto exposure is switched to manual); absent: left as it is.
    pub exposure: Option<i64>,
    /// Fixed white balance, V4L2 `white_balance_temperature` in kelvin
    /// (auto white balance is switched off); absent: left as it is.
    pub white_balance: Option<i64>,
    /// Fixed analogue gain, V4L2 `gain` (device units); absent: left.
    pub gain: Option<i64>,
    /// Further V4L2 controls by name (as `v4l2-ctl --list-ctrls` prints
    /// them, e.g. `power_line_frequency = 1`) or by numeric ID (`"0x00980918"`).
    pub controls: Option<BTreeMap<String, i64>>,
}

/// A camera with every setting resolved.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RigCamera {
    /// The camera's name, as in the calibration.
    pub name: String,
    /// Its V4L2 device path.
    pub device: PathBuf,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Frames per second.
    pub fps: f64,
    /// Pixel format.
    pub pixel_format: PixelFormat,
    /// Fixed exposure (100 us units), if set.
    pub exposure: Option<i64>,
    /// Fixed white balance (K), if set.
    pub white_balance: Option<i64>,
    /// Fixed gain, if set.
    pub gain: Option<i64>,
    /// Further controls by name or ID.
    pub controls: BTreeMap<String, i64>,
}

/// The `[record]` table: how `--record` stores frames.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordSettings {
    /// JPEG quality for frames the camera did not encode (YUYV), 90 to
    /// 100 (default 90); MJPEG frames are stored as they arrive.
    pub jpeg_quality: u8,
    /// Recorder threads encoding and writing (default 2).
    pub threads: usize,
    /// Frames queued for the recorder at most (default 512).
    pub queue: usize,
}

impl Default for RecordSettings {
    fn default() -> Self {
        Self {
            jpeg_quality: 90,
            threads: 2,
            queue: 512,
        }
    }
}

/// The file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RigFile {
    rig: RigInfo,
    #[serde(default)]
    camera_defaults: CameraSettings,
    cameras: Vec<CameraSettings>,
    volume: Option<Aabb>,
    #[serde(default)]
    segment: SegmentConfig,
    #[serde(default)]
    carve: CarveConfig,
    #[serde(default)]
    surface: SurfaceConfig,
    #[serde(default)]
    skeleton: SkeletonConfig,
    #[serde(default)]
    record: RecordSettings,
    #[serde(default)]
    usb: UsbModel,
}

/// A parsed, validated rig configuration.
#[derive(Debug, Clone)]
pub struct RigConfig {
    /// The file it was read from.
    pub path: PathBuf,
    /// The `[rig]` table.
    pub rig: RigInfo,
    /// The cameras, settings resolved, in file order (the session order).
    pub cameras: Vec<RigCamera>,
    /// The calibration file, resolved against the rig file's directory.
    pub calibration_path: PathBuf,
    /// The calibration, cameras in the rig's order.
    pub calibration: Calibration,
    /// `[volume]`: the capture volume (world coordinates, session units);
    /// `None`: estimated from the cameras.
    pub volume: Option<Aabb>,
    /// `[segment]` (thesis 4.2 segmentation).
    pub segment: SegmentConfig,
    /// `[carve]` (thesis 4.2 carving).
    pub carve: CarveConfig,
    /// `[surface]` (thesis 4.2 surface).
    pub surface: SurfaceConfig,
    /// `[skeleton]` (thesis 3.2 per-frame skeleton).
    pub skeleton: SkeletonConfig,
    /// `[record]`.
    pub record: RecordSettings,
    /// `[usb]`: the bandwidth model of the USB check.
    pub usb: UsbModel,
}

impl RigConfig {
    /// Read, parse and validate the rig file `path` and its calibration.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, RigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| RigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, path)
    }

    /// Parse and validate rig text; `path` names the file in errors and
    /// anchors the relative calibration path.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self, RigError> {
        let file = parse(text, path)?;
        let key_err = |key: String, problem: String| RigError::Key {
            path: path.to_path_buf(),
            key,
            line: None,
            problem,
        };
        let r = &file.rig;
        if r.name.trim().is_empty() {
            return Err(key_err("rig.name".into(), "must not be empty".into()));
        }
        if !(r.fps.is_finite() && r.fps > 0.0 && r.fps <= 1000.0) {
            return Err(key_err(
                "rig.fps".into(),
                format!(
                    "must be a frame rate above 0 and up to 1000, found {}",
                    r.fps
                ),
            ));
        }
        if !(2..=32).contains(&r.buffers) {
            return Err(key_err(
                "rig.buffers".into(),
                format!(
                    "must be 2 to 32 V4L2 buffers (6 to 8 advised), found {}",
                    r.buffers
                ),
            ));
        }
        if r.frame_timeout_ms < 100 {
            return Err(key_err(
                "rig.frame_timeout_ms".into(),
                format!("must be at least 100 ms, found {}", r.frame_timeout_ms),
            ));
        }
        if !(1..=8).contains(&r.skeleton_coarsen) {
            return Err(key_err(
                "rig.skeleton_coarsen".into(),
                format!(
                    "must be a factor from 1 to 8 (1: no coarsening), found {}",
                    r.skeleton_coarsen
                ),
            ));
        }
        if r.background_frames == 0 {
            return Err(key_err(
                "rig.background_frames".into(),
                "must be at least 1".into(),
            ));
        }
        if !(90..=100).contains(&file.record.jpeg_quality) {
            return Err(key_err(
                "record.jpeg_quality".into(),
                format!("must be 90 to 100, found {}", file.record.jpeg_quality),
            ));
        }
        file.usb
            .validate()
            .map_err(|(key, problem)| key_err(format!("usb.{key}"), problem))?;
        if let Some(v) = &file.volume
            && !(0..3).all(|k| v.min[k].is_finite() && v.max[k].is_finite() && v.min[k] < v.max[k])
        {
            return Err(key_err(
                "volume".into(),
                "min must be below max on every axis (finite numbers)".into(),
            ));
        }
        if file.cameras.len() < 2 {
            return Err(key_err(
                "cameras".into(),
                format!("{} camera(s): carving needs at least 2", file.cameras.len()),
            ));
        }
        for (key, given) in [
            ("name", file.camera_defaults.name.is_some()),
            ("device", file.camera_defaults.device.is_some()),
        ] {
            if given {
                return Err(key_err(
                    format!("camera_defaults.{key}"),
                    "each camera gives its own; not a default".into(),
                ));
            }
        }
        let mut names = HashSet::new();
        let mut devices = HashSet::new();
        let mut cameras = Vec::with_capacity(file.cameras.len());
        for (i, entry) in file.cameras.iter().enumerate() {
            let camera = resolve(entry, &file.camera_defaults, r.fps)
                .map_err(|(key, problem)| key_err(format!("cameras[{i}].{key}"), problem))?;
            if !names.insert(camera.name.clone()) {
                return Err(key_err(
                    format!("cameras[{i}].name"),
                    format!("camera {:?} is listed twice", camera.name),
                ));
            }
            if !devices.insert(camera.device.clone()) {
                return Err(key_err(
                    format!("cameras[{i}].device"),
                    format!("device {} is given to two cameras", camera.device.display()),
                ));
            }
            cameras.push(camera);
        }
        let calibration_path = path.parent().unwrap_or(Path::new(".")).join(&r.calibration);
        let loaded =
            Calibration::load(&calibration_path).map_err(|source| RigError::Calibration {
                path: path.to_path_buf(),
                source: Box::new(source),
            })?;
        let mut ordered = Vec::with_capacity(cameras.len());
        for (i, cam) in cameras.iter().enumerate() {
            let Some(calibrated) = loaded.camera(&cam.name) else {
                return Err(key_err(
                    format!("cameras[{i}].name"),
                    format!(
                        "camera {:?} is not in the calibration {}",
                        cam.name,
                        calibration_path.display()
                    ),
                ));
            };
            if (calibrated.width, calibrated.height) != (cam.width, cam.height) {
                return Err(key_err(
                    format!("cameras[{i}].width"),
                    format!(
                        "camera {:?} is set to {}x{} but calibrated at {}x{} in {}: capture at the calibrated resolution or recalibrate",
                        cam.name,
                        cam.width,
                        cam.height,
                        calibrated.width,
                        calibrated.height,
                        calibration_path.display()
                    ),
                ));
            }
            ordered.push(calibrated.clone());
        }
        Ok(Self {
            path: path.to_path_buf(),
            rig: file.rig,
            cameras,
            calibration_path,
            calibration: Calibration {
                cameras: ordered,
                metadata: loaded.metadata,
            },
            volume: file.volume,
            segment: file.segment,
            carve: file.carve,
            surface: file.surface,
            skeleton: file.skeleton,
            record: file.record,
            usb: file.usb,
        })
    }
}

impl RigConfig {
    /// The rig as `vocap capture --config RIG --check` prints it (cameras,
    /// formats, controls, the estimated load of each USB bus) and the USB
    /// warnings, found without opening any device (sysfs only).
    pub fn check_report(&self) -> (String, Vec<String>) {
        use std::fmt::Write;
        let r = &self.rig;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "rig {:?} ({}): {} cameras at {} fps; calibration {} ({} cameras{})",
            r.name,
            self.path.display(),
            self.cameras.len(),
            r.fps,
            self.calibration_path.display(),
            self.calibration.cameras.len(),
            self.calibration
                .metadata
                .error
                .map(|e| format!(", RMS error {e:.2} px"))
                .unwrap_or_default()
        );
        let _ = writeln!(
            out,
            "listen {}; {} V4L2 buffers per camera; reopen after {:.1} s without a frame; background from {} frames",
            r.listen,
            r.buffers,
            r.frame_timeout_ms as f64 / 1e3,
            r.background_frames
        );
        let _ = writeln!(
            out,
            "record: MJPEG frames as they arrive, YUYV frames as JPEG quality {} ({} writer threads)",
            self.record.jpeg_quality, self.record.threads
        );
        let _ = writeln!(
            out,
            "stages: segment threshold {}, carve {}, tolerate {}, skeleton levels {}",
            self.segment.threshold,
            self.carve
                .voxel
                .map(|v| format!("voxel {v} {}", r.units))
                .unwrap_or_else(|| format!("resolution {}", self.carve.resolution)),
            self.carve.tolerate,
            self.skeleton
                .levels
                .map_or("auto".to_string(), |l| l.to_string())
        );
        let dash = |v: Option<i64>| v.map_or("-".to_string(), |v| v.to_string());
        let placed = super::v4l::placements(&self.cameras, &self.usb);
        let width = self
            .cameras
            .iter()
            .map(|c| c.device.display().to_string().len())
            .max()
            .unwrap_or(6)
            .max(6);
        let _ = writeln!(
            out,
            "\n{:<8} {:<width$} {:>9} {:>6} {:<6} {:>8} {:>6} {:>5} {:>7}  bus",
            "camera", "device", "size", "fps", "format", "exposure", "wb", "gain", "Mbit/s"
        );
        for (c, (p, _)) in self.cameras.iter().zip(&placed) {
            let _ = writeln!(
                out,
                "{:<8} {:<width$} {:>9} {:>6} {:<6} {:>8} {:>6} {:>5} {:>7.1}  {}{}",
                c.name,
                c.device.display(),
                format!("{}x{}", c.width, c.height),
                c.fps,
                c.pixel_format.to_string(),
                dash(c.exposure),
                dash(c.white_balance),
                dash(c.gain),
                p.mbps,
                p.bus.as_ref().map_or("-", |b| b.bus.as_str()),
                if c.controls.is_empty() {
                    String::new()
                } else {
                    format!("  (+{} controls)", c.controls.len())
                }
            );
        }
        let placements: Vec<_> = placed.iter().map(|(p, _)| p.clone()).collect();
        let loads = super::v4l::usb::bus_loads(&placements, &self.usb);
        let _ = writeln!(
            out,
            "\nUSB load (estimate: YUYV width x height x 2 B x fps, MJPEG that / {}; a bus reserves {:.0} % of its rate):",
            self.usb.mjpeg_compression,
            self.usb.usable_fraction * 100.0
        );
        let mut warnings = Vec::new();
        for l in &loads {
            match &l.bus {
                Some(b) => {
                    let _ = writeln!(
                        out,
                        "  {}{}: {} -- {:.1} of {:.0} Mbit/s{}",
                        b.bus,
                        b.controller
                            .as_ref()
                            .map(|c| format!(" (controller {c})"))
                            .unwrap_or_default(),
                        l.cameras.join(", "),
                        l.mbps,
                        l.capacity_mbps,
                        if l.overloaded() { "  OVERLOADED" } else { "" }
                    );
                    warnings.extend(l.warning());
                }
                None => {
                    let _ = writeln!(
                        out,
                        "  bus unknown (device not present or not USB): {} camera(s), {:.1} Mbit/s in all; spread them over controllers so that none carries more than {:.0} Mbit/s",
                        l.cameras.len(),
                        l.mbps,
                        self.usb.default_speed_mbps * self.usb.usable_fraction
                    );
                }
            }
        }
        (out, warnings)
    }
}

/// Parse the TOML, naming the key of any unknown or bad value.
fn parse(text: &str, path: &Path) -> Result<RigFile, RigError> {
    let de = toml::de::Deserializer::parse(text).map_err(|e| RigError::Syntax {
        path: path.to_path_buf(),
        line: e.span().map(|s| line_of(text, s.start)),
        message: e.message().trim().to_string(),
    })?;
    let mut unknown = Vec::new();
    let mut on_unknown = |p: serde_ignored::Path<'_>| unknown.push(p.to_string());
    let ignored = serde_ignored::Deserializer::new(de, &mut on_unknown);
    let file: RigFile = serde_path_to_error::deserialize(ignored).map_err(|e| {
        let mut key = e.path().to_string();
        let inner = e.into_inner();
        let mut problem = plain_serde_message(inner.message().trim());
        let mut line = inner.span().map(|s| line_of(text, s.start));
        if let Some(field) = problem
            .strip_prefix("missing field `")
            .and_then(|m| m.strip_suffix('`'))
            .map(str::to_string)
        {
            key = if key == "." {
                field
            } else {
                format!("{key}.{field}")
            };
            problem = "missing".into();
            line = None;
        } else if let Some((_, expected)) = problem
            .strip_prefix("unknown field `")
            .and_then(|rest| rest.split_once('`'))
        {
            // The path already ends at the unknown key itself.
            problem = format!("unknown key{expected}");
        }
        RigError::Key {
            path: path.to_path_buf(),
            key,
            line,
            problem,
        }
    })?;
    // Every table denies unknown fields; any left are caught here.
    if let Some(key) = unknown.into_iter().next() {
        return Err(RigError::Key {
            path: path.to_path_buf(),
            key,
            line: None,
            problem: "unknown key".into(),
        });
    }
    Ok(file)
}

/// One camera's settings over the defaults; `Err` is (key, problem).
fn resolve(
    s: &CameraSettings,
    defaults: &CameraSettings,
    rig_fps: f64,
) -> Result<RigCamera, (String, String)> {
    let Some(name) = s.name.as_deref().map(str::trim) else {
        return Err(("name".into(), "missing".into()));
    };
    if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
        return Err(("name".into(), format!("{name:?} cannot name a directory")));
    }
    let Some(device) = s.device.clone().filter(|d| !d.as_os_str().is_empty()) else {
        return Err(("device".into(), "missing: name the V4L2 device".into()));
    };
    let width = s.width.or(defaults.width).unwrap_or(640);
    let height = s.height.or(defaults.height).unwrap_or(480);
    let pixel_format = s
        .pixel_format
        .or(defaults.pixel_format)
        .unwrap_or(PixelFormat::Mjpeg);
    if !(1..=16384).contains(&width) || !(1..=16384).contains(&height) {
        return Err((
            "width".into(),
            format!("{width}x{height}: width and height must be 1 to 16384 pixels"),
        ));
    }
    if pixel_format == PixelFormat::Yuyv && width % 2 == 1 {
        return Err(("width".into(), format!("{width}: YUYV needs an even width")));
    }
    let fps = s.fps.or(defaults.fps).unwrap_or(rig_fps);
    if !(fps.is_finite() && fps > 0.0 && fps <= 1000.0) {
        return Err((
            "fps".into(),
            format!("must be a frame rate above 0 and up to 1000, found {fps}"),
        ));
    }
    let mut controls = defaults.controls.clone().unwrap_or_default();
    controls.extend(s.controls.clone().unwrap_or_default());
    for key in controls.keys() {
        if key.trim().is_empty() {
            return Err(("controls".into(), "a control needs a name or ID".into()));
        }
    }
    Ok(RigCamera {
        name: name.to_string(),
        device,
        width,
        height,
        fps,
        pixel_format,
        exposure: s.exposure.or(defaults.exposure),
        white_balance: s.white_balance.or(defaults.white_balance),
        gain: s.gain.or(defaults.gain),
        controls,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rig file beside a two-camera 8x6 calibration, in a temporary
    /// directory; returns the parse result.
    fn load(rig: &str) -> Result<RigConfig, RigError> {
        let dir = tempfile::tempdir().unwrap();
        crate::session::testing::calibration(2)
            .save(dir.path().join("cal.toml"))
            .unwrap();
        let path = dir.path().join("rig.toml");
        std::fs::write(&path, rig).unwrap();
        RigConfig::load(&path)
    }

    const BASE: &str = r#"
[rig]
name = "t"
calibration = "cal.toml"
fps = 30.0

[camera_defaults]
width = 8
height = 6

[[cameras]]
name = "cam00"
device = "/dev/video0"

[[cameras]]
name = "cam01"
device = "/dev/video2"
pixel_format = "YUYV"
exposure = 100
"#;

    fn key_of(e: RigError) -> String {
        match e {
            RigError::Key { key, .. } => key,
            other => panic!("expected a key error, got {other}"),
        }
    }

    #[test]
    fn a_camera_inherits_the_defaults_and_overrides_them() {
        let rig = load(BASE).unwrap();
        assert_eq!(rig.cameras.len(), 2);
        assert_eq!(rig.cameras[0].pixel_format, PixelFormat::Mjpeg);
        assert_eq!(rig.cameras[1].pixel_format, PixelFormat::Yuyv);
        assert_eq!(rig.cameras[1].exposure, Some(100));
        assert_eq!((rig.cameras[0].width, rig.cameras[0].fps), (8, 30.0));
        assert_eq!(rig.calibration.cameras[1].name, "cam01");
        assert_eq!(rig.rig.buffers, 6);
        assert_eq!(rig.rig.skeleton_coarsen, 1, "no coarsening unless asked");
        assert_eq!(rig.record.jpeg_quality, 90);
    }

    #[test]
    fn unknown_keys_are_named_with_their_table() {
        let e = load(&BASE.replace("exposure = 100", "exposur = 100")).unwrap_err();
        assert_eq!(key_of(e), "cameras[1].exposur");
        let e = load(&format!("{BASE}\n[carve]\nresolutoin = 3\n")).unwrap_err();
        assert_eq!(key_of(e), "carve.resolutoin");
        let e = load(&BASE.replace("fps = 30.0", "fps = 30.0\nspeed = 2")).unwrap_err();
        assert_eq!(key_of(e), "rig.speed");
    }

    #[test]
    fn bad_values_name_their_key() {
        let e = load(&BASE.replace("\"YUYV\"", "\"RGB3\"")).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("cameras[1].pixel_format") && msg.contains("RGB3"),
            "{msg}"
        );
        let e = load(&BASE.replace("fps = 30.0", "fps = -1.0")).unwrap_err();
        assert_eq!(key_of(e), "rig.fps");
        let e = load(&BASE.replace("name = \"cam01\"", "name = \"cam00\"")).unwrap_err();
        assert!(e.to_string().contains("listed twice"), "{e}");
        let e = load(&BASE.replace("/dev/video2", "/dev/video0")).unwrap_err();
        assert_eq!(key_of(e), "cameras[1].device");
        let e = load(&BASE.replace("height = 6", "height = 7")).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("cameras[0].width") && msg.contains("calibrated at 8x6"),
            "{msg}"
        );
        let e = load(&BASE.replace("name = \"cam01\"", "name = \"cam09\"")).unwrap_err();
        assert!(e.to_string().contains("not in the calibration"), "{e}");
        let e = load(&BASE.replace("calibration = \"cal.toml\"", "")).unwrap_err();
        assert_eq!(key_of(e), "rig.calibration");
        let e = load(&BASE.replace("fps = 30.0", "fps = 30.0\nskeleton_coarsen = 0")).unwrap_err();
        assert_eq!(key_of(e), "rig.skeleton_coarsen");
    }

    #[test]
    fn a_missing_calibration_file_is_named() {
        let e = load(&BASE.replace("cal.toml", "nope.toml")).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("rig.calibration") && msg.contains("nope.toml"),
            "{msg}"
        );
    }
}
