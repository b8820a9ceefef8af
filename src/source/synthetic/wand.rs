//! Synthetic wand calibration footage (issue 6, item 5; thesis 4.2: "a
//! Levenberg-Marquardt optimization of a wand waved in front of all
//! cameras"): a two-marker wand waved through the stage's capture volume,
//! rendered through the real camera model by the stage's own renderer, with
//! its exact truth beside the session.
//!
//! The wand is two self-lit, near-white balls of different diameters (the
//! detector tells them apart by blob size: the larger first), their centres
//! [`WandConfig::length`] apart. The balls are rendered as [`Bone`]s whose
//! capsule has `a = b` (a sphere), unshaded ([`Renderer::emissive`]) over
//! the stage's muted, cluttered background (every background channel is at
//! most [`BACKGROUND_MAX`] + noise).
//!
//! What `vocap synth --calibration wand` writes:
//!
//! - `<session>/`: an ordinary session directory (FORMATS.md 1) whose
//!   `calibration.toml` holds a PRIOR calibration, never the truth:
//!   intrinsics off as a prior board calibration would leave them (about 1%
//!   in focal length, 3 px in principal point) and extrinsics off as a rough
//!   rig prior (a few cm, a degree or two); see [`PriorError`].
//! - `<session>.calibration-truth.toml`: the true calibration (anipose).
//! - `<session>.truth.json`: the wand's truth in the creature truth format
//!   `vocap.truth/1` (FORMATS.md 4), creature `wand`: per frame, tips
//!   `large` and `small` at the two ball centres (always visible) and bones
//!   `large.1`, `small.1`, the two balls as capsules with `a = b`.

use super::Bone;
use super::recording::{SynthError, beside, truth_path};
use super::render::noise::{Stream, stream_key};
use super::render::{BACKGROUND_MAX, NOISE_AMPLITUDE, Renderer};
use super::stage::{StageConfig, stage_cameras};
use super::truth::{TRUTH_FORMAT, Truth, TruthBone, TruthFrame, TruthTip};
use crate::geometry::{Aabb, Camera, Capsule, Point3, RigidTransform, Vector3};
use crate::session::{
    Calibration, CalibrationMetadata, ManifestCamera, SessionError, SessionInfo, SessionManifest,
    SessionWriter,
};
use nalgebra::{Rotation3, Unit};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The creature name of a wand truth file.
pub const WAND_CREATURE: &str = "wand";
/// Tip (and bone `<tip>.1`) names of the two markers, larger first.
pub const MARKER_NAMES: [&str; 2] = ["large", "small"];

/// The wand: two balls, centres `length` apart. Defaults: 0.5 m, balls of
/// 50 mm and 25 mm diameter (a 2:1 ratio keeps the larger ball's image the
/// larger one from every camera of the stage: the two balls' distances to
/// a camera 1 m or more away differ by less than 1.5:1), near-white.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct WandConfig {
    /// Distance between the two ball centres, metres (default 0.5).
    pub length: f64,
    /// Diameter of the larger ball, metres (default 0.05).
    pub large_diameter: f64,
    /// Diameter of the smaller ball, metres (default 0.025).
    pub small_diameter: f64,
    /// Colour of both balls, 8-bit RGB (default near-white 250, 250, 250).
    pub colour: [u8; 3],
}

impl Default for WandConfig {
    fn default() -> Self {
        Self {
            length: 0.5,
            large_diameter: 0.05,
            small_diameter: 0.025,
            colour: [250, 250, 250],
        }
    }
}

impl WandConfig {
    /// Check that the wand is a wand (positive sizes, the larger ball
    /// larger, balls apart) and fits in `volume` in every orientation
    /// (both balls inside: `length + large_diameter` below the volume's
    /// smallest side), with markers brighter than any background pixel.
    pub fn validate(&self, volume: &Aabb) -> Result<(), SynthError> {
        let bad = |m: String| Err(SynthError::Options(format!("wand: {m}")));
        let finite = [self.length, self.large_diameter, self.small_diameter]
            .iter()
            .all(|v| v.is_finite() && *v > 0.0);
        if !finite {
            return bad(format!(
                "length {} and ball diameters {} and {} must be positive",
                self.length, self.large_diameter, self.small_diameter
            ));
        }
        if self.small_diameter >= self.large_diameter {
            return bad(format!(
                "the small ball ({} m) must be smaller than the large one ({} m): \
                 the detector tells the markers apart by size",
                self.small_diameter, self.large_diameter
            ));
        }
        if self.length <= 0.5 * (self.large_diameter + self.small_diameter) {
            return bad(format!(
                "length {} m leaves the balls ({} m, {} m) touching",
                self.length, self.large_diameter, self.small_diameter
            ));
        }
        let side = volume.size().iter().copied().fold(f64::INFINITY, f64::min);
        if self.length + self.large_diameter >= side {
            return bad(format!(
                "a {} m wand with {} m balls does not fit the capture volume (smallest side {side:.3} m) \
                 in every orientation",
                self.length, self.large_diameter
            ));
        }
        let dimmest = *self.colour.iter().min().expect("three channels") as i16;
        if dimmest <= BACKGROUND_MAX as i16 + NOISE_AMPLITUDE {
            return bad(format!(
                "colour {:?} is not brighter than the background (up to {} on every channel)",
                self.colour,
                BACKGROUND_MAX as i16 + NOISE_AMPLITUDE
            ));
        }
        Ok(())
    }

    /// Radius of marker `i` (0: large, 1: small), metres.
    pub fn radius(&self, i: usize) -> f64 {
        0.5 * if i == 0 {
            self.large_diameter
        } else {
            self.small_diameter
        }
    }
}

/// The wand in one frame: the two ball centres, world coordinates, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WandPose {
    /// Centres of the large (index 0) and small (index 1) ball.
    pub markers: [Point3; 2],
}

impl WandPose {
    /// The two balls as bones (capsules with `a = b`), named `large.1` and
    /// `small.1`, for the renderer and the truth.
    pub fn bones(&self, config: &WandConfig) -> Vec<Bone> {
        (0..2)
            .map(|i| Bone {
                name: format!("{}.1", MARKER_NAMES[i]),
                capsule: Capsule::new(
                    self.markers[i],
                    self.markers[i],
                    config.radius(i),
                    config.radius(i),
                ),
                colour: config.colour,
                limb: Some(i),
            })
            .collect()
    }
}

/// The wand waved through `volume` over `frames` frames, deterministic from
/// `seed`: a smooth Lissajous path of the wand's centre (3 to 5.5 cycles per
/// axis over the sequence, so even a short sequence covers the volume) and
/// a smoothly turning direction (2.5 turns in azimuth, elevation swinging
/// up to +-63 degrees), so the bundle adjustment sees the wand in many
/// orientations. Per frame the centre's swing is scaled to the room the
/// wand leaves in its current direction, so both balls stay inside
/// `volume` (which every stage camera sees entirely). `config` must pass
/// [`WandConfig::validate`] for `volume`.
pub fn wand_motion(config: &WandConfig, volume: &Aabb, frames: usize, seed: u64) -> Vec<WandPose> {
    let mut rng = Stream::new(stream_key(seed, &[0x3A7D]));
    let freq: Vec<f64> = [3.0, 4.0, 5.0]
        .iter()
        .map(|f| f * (1.0 + 0.1 * rng.unit()))
        .collect();
    let phase: Vec<f64> = (0..3)
        .map(|_| rng.range(0.0, std::f64::consts::TAU))
        .collect();
    let azimuth0 = rng.range(0.0, std::f64::consts::TAU);
    let elevation_phase = rng.range(0.0, std::f64::consts::TAU);
    let centre = volume.centre();
    let half = volume.size().map(|s| 0.5 * s);
    let tau = std::f64::consts::TAU;
    (0..frames)
        .map(|i| {
            let u = i as f64 / frames as f64;
            let azimuth = azimuth0 + tau * 2.5 * u;
            let elevation = 1.1 * (tau * 3.5 * u + elevation_phase).sin();
            let d = Vector3::new(
                elevation.cos() * azimuth.cos(),
                elevation.cos() * azimuth.sin(),
                elevation.sin(),
            );
            let mut c = centre;
            for k in 0..3 {
                let room = half[k] - 0.5 * config.length * d[k].abs() - config.radius(0);
                c[k] += room.max(0.0) * (tau * freq[k] * u + phase[k]).sin();
            }
            let h = d * (0.5 * config.length);
            WandPose {
                markers: [c + h, c - h],
            }
        })
        .collect()
}

/// Frames of the floor marks ([`floor_marks`]) in footage that has them:
/// the wand's centre at the origin, on +x, in the xy-plane, i.e.
/// `vocap calibrate wand --world wand-points:0,1,2`.
pub const FLOOR_MARK_FRAMES: [usize; 3] = [0, 1, 2];

/// The three wand poses that set a world frame from wand points
/// ([`crate::calib::world::WorldFrame::WandPoints`]): the wand lying flat
/// (both centres at z = 0) with its centre at the origin, at `reach` on
/// +x, and at `reach` on +y; along y, y and x respectively. `reach` is
/// 0.4 of the volume's smaller horizontal side, so a wand of `length`
/// up to that side stays over the floor of the volume.
pub fn floor_marks(volume: &Aabb, length: f64) -> [WandPose; 3] {
    let size = volume.size();
    let reach = 0.4 * size[0].min(size[1]);
    let h = 0.5 * length;
    let at = |c: Point3, d: Vector3| WandPose {
        markers: [c + d * h, c - d * h],
    };
    [
        at(Point3::origin(), Vector3::y()),
        at(Point3::new(reach, 0.0, 0.0), Vector3::y()),
        at(Point3::new(0.0, reach, 0.0), Vector3::x()),
    ]
}

/// How far the prior calibration written into a synthetic wand session is
/// from the truth: what a board calibration of each camera's intrinsics and
/// a rough rig measurement leave. Each camera's errors are drawn
/// deterministically from the seed: the focal length (fx and fy alike)
/// scaled by `1 +- e`, `e` uniform in `[focal / 2, focal]`, random sign;
/// the principal point moved `principal_px` pixels in a random direction;
/// the camera turned by an angle uniform in `[rotation_deg / 2,
/// rotation_deg]` about a random axis and its centre moved by a distance
/// uniform in `[translation / 2, translation]` in a random direction. Lens
/// distortion is left exact. Defaults: 1.2%, 3 px, 2 degrees, 5 cm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PriorError {
    /// Largest relative focal-length error (default 0.012).
    pub focal: f64,
    /// Principal-point offset, pixels (default 3).
    pub principal_px: f64,
    /// Largest rotation error, degrees (default 2).
    pub rotation_deg: f64,
    /// Largest camera-centre error, metres (default 0.05).
    pub translation: f64,
}

impl Default for PriorError {
    fn default() -> Self {
        Self {
            focal: 0.012,
            principal_px: 3.0,
            rotation_deg: 2.0,
            translation: 0.05,
        }
    }
}

/// The prior calibration of `truth`: every camera perturbed as
/// [`PriorError`] describes, deterministically from `seed` (camera `i`'s
/// draws depend only on `seed` and `i`).
pub fn prior_cameras(truth: &[Camera], error: &PriorError, seed: u64) -> Vec<Camera> {
    truth
        .iter()
        .enumerate()
        .map(|(i, cam)| {
            let mut rng = Stream::new(stream_key(seed, &[0x9A10, i as u64]));
            let sign = if rng.unit() < 0.5 { -1.0 } else { 1.0 };
            let scale = 1.0 + sign * rng.range(0.5 * error.focal, error.focal);
            let angle = rng.range(0.0, std::f64::consts::TAU);
            let mut out = cam.clone();
            out.matrix[(0, 0)] *= scale;
            out.matrix[(1, 1)] *= scale;
            out.matrix[(0, 2)] += error.principal_px * angle.cos();
            out.matrix[(1, 2)] += error.principal_px * angle.sin();
            let axis = Unit::new_normalize(rng.unit_vector());
            let turn = rng
                .range(0.5 * error.rotation_deg, error.rotation_deg)
                .to_radians();
            let shift = rng.unit_vector() * rng.range(0.5 * error.translation, error.translation);
            let rotation = Rotation3::from_axis_angle(&axis, turn) * cam.pose.rotation;
            let centre = cam.centre() + shift;
            out.pose = RigidTransform::new(rotation, -(rotation * centre.coords));
            out
        })
        .collect()
}

/// The true calibration of a synthetic wand session `dir`:
/// `<dir>.calibration-truth.toml` beside it (never inside); `None` for the
/// filesystem root.
pub fn calibration_truth_path(session_dir: &Path) -> Option<PathBuf> {
    beside(session_dir, ".calibration-truth.toml")
}

/// The truth file of a wand sequence (format `vocap.truth/1`, creature
/// `wand`; see the module documentation).
pub fn wand_truth(config: &WandConfig, fps: f64, poses: &[WandPose]) -> Truth {
    let frames = poses
        .iter()
        .enumerate()
        .map(|(frame, pose)| TruthFrame {
            frame,
            tips: (0..2)
                .map(|i| TruthTip {
                    name: MARKER_NAMES[i].to_string(),
                    position: pose.markers[i].into(),
                    visible: true,
                })
                .collect(),
            bones: (0..2)
                .map(|i| TruthBone {
                    name: format!("{}.1", MARKER_NAMES[i]),
                    a: pose.markers[i].into(),
                    b: pose.markers[i].into(),
                    radius_a: config.radius(i),
                    radius_b: config.radius(i),
                })
                .collect(),
        })
        .collect();
    Truth {
        format: TRUTH_FORMAT.to_string(),
        creature: WAND_CREATURE.to_string(),
        units: "m".to_string(),
        fps,
        tip_names: MARKER_NAMES.iter().map(|s| s.to_string()).collect(),
        frames,
    }
}

/// What to synthesize for wand calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct WandSynthOptions {
    /// Number of frame sets (indices `0..frames`, at least 2).
    pub frames: usize,
    /// Frames per second of the session.
    pub fps: f64,
    /// The camera stage (count, resolution, ring, volume, seed); the seed
    /// also fixes the wand's motion and the prior's errors.
    pub stage: StageConfig,
    /// The wand.
    pub wand: WandConfig,
    /// How far the session's prior calibration is from the truth.
    pub prior: PriorError,
    /// Frames [`FLOOR_MARK_FRAMES`] hold the wand at the [`floor_marks`]
    /// (origin, +x, xy-plane) instead of waving it, for a world frame
    /// from three wand points; needs at least 4 frames. Default false.
    pub floor_marks: bool,
}

impl Default for WandSynthOptions {
    fn default() -> Self {
        Self {
            frames: 600,
            fps: 30.0,
            stage: StageConfig::default(),
            wand: WandConfig::default(),
            prior: PriorError::default(),
            floor_marks: false,
        }
    }
}

/// What a wand synthesis wrote, and how long it took.
#[derive(Debug, Clone)]
pub struct WandSynthReport {
    /// The session directory.
    pub session_dir: PathBuf,
    /// The wand truth (`<session>.truth.json`).
    pub truth_path: PathBuf,
    /// The true calibration (`<session>.calibration-truth.toml`).
    pub calibration_truth_path: PathBuf,
    /// Frame sets written.
    pub frames: usize,
    /// Cameras.
    pub cameras: usize,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Wand length, metres.
    pub length: f64,
    /// Seconds spent rendering.
    pub render_s: f64,
    /// Seconds spent encoding and writing images.
    pub write_s: f64,
    /// Bytes of images written.
    pub bytes: u64,
}

impl fmt::Display for WandSynthReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "synthetic wand ({} m): {} frame sets x {} cameras at {}x{}",
            self.length, self.frames, self.cameras, self.width, self.height
        )?;
        writeln!(
            f,
            "  render             {:>7.2} s  ({:.1} frame sets/s)",
            self.render_s,
            self.frames as f64 / self.render_s.max(1e-9)
        )?;
        writeln!(
            f,
            "  encode + write     {:>7.2} s  ({:.0} MB)",
            self.write_s,
            self.bytes as f64 / 1e6
        )?;
        writeln!(f, "  session            {}", self.session_dir.display())?;
        writeln!(
            f,
            "  true calibration   {}",
            self.calibration_truth_path.display()
        )?;
        write!(f, "  wand truth         {}", self.truth_path.display())
    }
}

/// Render a wand waved through the stage into a new session directory
/// `dir` (which must not hold a session yet), with the prior calibration
/// inside and the truth calibration and wand truth beside it (see the
/// module documentation). `on_frame` is called after each frame set is
/// written, with the number written so far.
pub fn synthesize_wand_session(
    options: &WandSynthOptions,
    dir: &Path,
    on_frame: &dyn Fn(usize),
) -> Result<WandSynthReport, SynthError> {
    options.wand.validate(&options.stage.volume)?;
    let mut poses = wand_motion(
        &options.wand,
        &options.stage.volume,
        options.frames,
        options.stage.seed,
    );
    if options.floor_marks {
        if options.frames < 4 {
            return Err(SynthError::Options(format!(
                "floor marks need at least 4 frames (3 marks and the waving), not {}",
                options.frames
            )));
        }
        let marks = floor_marks(&options.stage.volume, options.wand.length);
        for (f, mark) in FLOOR_MARK_FRAMES.iter().zip(marks) {
            poses[*f] = mark;
        }
    }
    let frames = &poses;
    let written = write_calibration_footage(
        &FootagePlan {
            what: "wand",
            name: WAND_CREATURE,
            stage: &options.stage,
            prior: &options.prior,
            frames: options.frames,
            fps: options.fps,
        },
        dir,
        |cameras, seed| {
            let renderer = Renderer::new(cameras, seed).emissive();
            move |i| renderer.render_frame_set(&frames[i].bones(&options.wand), i)
        },
        on_frame,
    )?;
    let (truth_file, calibration_file) = (written.truth_path, written.calibration_truth_path);
    wand_truth(&options.wand, options.fps, &poses).save(&truth_file)?;
    Ok(WandSynthReport {
        session_dir: dir.to_path_buf(),
        truth_path: truth_file,
        calibration_truth_path: calibration_file,
        frames: options.frames,
        cameras: written.cameras,
        width: options.stage.width,
        height: options.stage.height,
        length: options.wand.length,
        render_s: written.render_s,
        write_s: written.write_s,
        bytes: written.bytes,
    })
}

/// What a synthetic calibration session is: the target's name (in
/// messages and the session name), the stage, how far the prior
/// calibration is off, and the frame count and rate.
pub(crate) struct FootagePlan<'a> {
    /// The target in messages ("wand", "checkerboard").
    pub what: &'a str,
    /// The session is named `synthetic-<name>`.
    pub name: &'a str,
    /// The stage the footage is rendered on.
    pub stage: &'a StageConfig,
    /// How far the session's prior `calibration.toml` is off the truth.
    pub prior: &'a PriorError,
    /// Frame sets to render (at least 2).
    pub frames: usize,
    /// Frame rate, frames per second.
    pub fps: f64,
}

/// What [`write_calibration_footage`] wrote, for the caller's report.
pub(crate) struct FootageWritten {
    /// Where the caller saves its target's truth (`DIR.truth.json`).
    pub truth_path: PathBuf,
    /// The true calibration, beside the session.
    pub calibration_truth_path: PathBuf,
    /// Number of cameras.
    pub cameras: usize,
    /// Seconds spent rendering and encoding + writing, bytes written.
    pub render_s: f64,
    pub write_s: f64,
    pub bytes: u64,
}

/// The session part shared by every synthetic calibration footage (wand,
/// checkerboard): checks the frame count and rate, writes the session with
/// a perturbed *prior* calibration inside and the true calibration beside
/// it, and writes the frame sets that `make_render(true cameras, seed)`
/// renders, frame set by frame set. The caller validates its own target
/// first and saves its target's truth at `truth_path` afterwards.
pub(crate) fn write_calibration_footage<R, F>(
    plan: &FootagePlan<'_>,
    dir: &Path,
    make_render: impl FnOnce(Vec<Camera>, u64) -> F,
    on_frame: &dyn Fn(usize),
) -> Result<FootageWritten, SynthError>
where
    F: Fn(usize) -> R,
    R: AsRef<[image::RgbImage]>,
{
    if plan.frames < 2 {
        return Err(SynthError::Options(format!(
            "a {} calibration needs at least 2 frames, got {}",
            plan.what, plan.frames
        )));
    }
    if !(plan.fps.is_finite() && plan.fps > 0.0) {
        return Err(SynthError::Options(format!(
            "fps must be positive, got {}",
            plan.fps
        )));
    }
    plan.stage.validate()?;
    let no_room = || SynthError::Options(format!("{} cannot hold a session", dir.display()));
    let truth_file = truth_path(dir).ok_or_else(no_room)?;
    let calibration_file = calibration_truth_path(dir).ok_or_else(no_room)?;

    let truth_cameras = stage_cameras(plan.stage)?;
    let seed = plan.stage.seed;
    let prior = Calibration {
        cameras: prior_cameras(&truth_cameras, plan.prior, seed),
        metadata: CalibrationMetadata {
            adjusted: Some(false),
            error: None,
            extra: Default::default(),
        },
    };
    let manifest = SessionManifest {
        session: SessionInfo {
            name: format!("synthetic-{}", plan.name),
            fps: plan.fps,
            frames: Some(plan.frames),
            units: "m".into(),
            empty_frames: None,
        },
        cameras: truth_cameras.iter().map(ManifestCamera::of).collect(),
        volume: Some(plan.stage.volume),
    };
    let writer = SessionWriter::create(dir, &manifest, &prior)?;
    Calibration {
        cameras: truth_cameras.clone(),
        metadata: CalibrationMetadata {
            adjusted: Some(false),
            error: Some(0.0),
            extra: Default::default(),
        },
    }
    .save(&calibration_file)
    .map_err(SessionError::from)?;
    let cameras = truth_cameras.len();
    let render = make_render(truth_cameras, seed);

    let (mut render_s, mut write_s, mut bytes) = (0.0, 0.0, 0u64);
    for i in 0..plan.frames {
        let t = Instant::now();
        let images = render(i);
        render_s += t.elapsed().as_secs_f64();
        let t = Instant::now();
        bytes += writer.write_frame_set(i, images.as_ref())?;
        write_s += t.elapsed().as_secs_f64();
        on_frame(i + 1);
    }
    tracing::info!(
        "wrote {} {} frame sets of {} cameras to {}",
        plan.frames,
        plan.what,
        cameras,
        dir.display()
    );
    Ok(FootageWritten {
        truth_path: truth_file,
        calibration_truth_path: calibration_file,
        cameras,
        render_s,
        write_s,
        bytes,
    })
}

#[cfg(test)]
mod tests;
