//! Synthetic wand calibration footage (thesis 4.2: "a
//! Levenberg-Marquardt optimization of a wand waved in front of all
//! cameras"): a two-marker wand waved through the stage's capture volume,
//! rendered through the real camera model by the stage's own renderer, with
//! its exact truth beside the session.
//!
//! The wand is two self-lit, near-white balls of different diameters (the
//! detector tells them apart by blob size: the larger first) or, with
//! [`WandConfig::equal_markers`], of one diameter (Argus / easyWand style:
//! nothing in the image tells them apart), their centres
//! [`WandConfig::length`] apart. The balls are rendered as [`Bone`]s whose
//! capsule has `a = b` (a sphere), unshaded ([`Renderer::emissive`]) over
//! the stage's muted, cluttered background (every background channel is at
//! most [`BACKGROUND_MAX`] + noise).
//!
//! What `vocap synth --calibration wand` writes:
//!
//! - `<session>/`: an ordinary session directory (docs/FORMATS.md 1) whose
//!   `calibration.toml` holds a PRIOR calibration, never the truth:
//!   intrinsics off as a prior board calibration would leave them (about 1%
//!   in focal length, 3 px in principal point) and extrinsics off as a rough
//!   rig prior (a few cm, a degree or two); see [`PriorError`].
//! - `<session>.calibration-truth.toml`: the true calibration (anipose).
//! - `<session>.truth.json`: the wand's truth in the creature truth format
//!   `vocap.truth/1` (docs/FORMATS.md 4), creature `wand`: per frame, tips
//!   `large` and `small` at the two ball centres (always visible) and bones
//!   `large.1`, `small.1`, the two balls as capsules with `a = b`
//!   (`marker0`, `marker1` for equal balls; a three-marker wand's third
//!   tip and bone are `middle`, `middle.1`).
//!
//! With world-frame marks ([`WandSynthOptions::floor_marks`],
//! [`WandSynthOptions::floor_board`]) the first frames hold the wand lying
//! on the floor and then a checkerboard lying on the floor without the
//! wand (its markers marked not visible there), the stage's own frame.

pub mod footage;

pub use footage::FootageReport;

use super::Bone;
use super::checkerboard::render::BoardRenderer;
use super::checkerboard::{CheckerboardConfig, floor_board_pose};
use super::recording::{SynthError, beside};
use super::render::noise::{Stream, stream_key};
use super::render::{BACKGROUND_MAX, NOISE_AMPLITUDE, Renderer};
use super::stage::StageConfig;
use super::truth::{TRUTH_FORMAT, Truth, TruthBone, TruthFrame, TruthTip};
use crate::geometry::{Aabb, Camera, Capsule, Point3, RigidTransform, Vector3};
use footage::{FootagePlan, write_calibration_footage};
use nalgebra::{Rotation3, Unit};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The creature name of a wand truth file.
pub const WAND_CREATURE: &str = "wand";
/// Tip (and bone `<tip>.1`) names of the two markers, larger first.
pub const MARKER_NAMES: [&str; 2] = ["large", "small"];
/// Tip (and bone `<tip>.1`) names of the two markers of a wand of equal
/// markers ([`WandConfig::equal_markers`]).
pub const EQUAL_MARKER_NAMES: [&str; 2] = ["marker0", "marker1"];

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
    /// Two equal balls of `large_diameter` (Argus / easyWand style: the
    /// detector cannot tell them apart; `small_diameter` is unused) instead
    /// of a large and a small one. Default false.
    pub equal_markers: bool,
    /// A three-marker wand: a third ball, of the small ball's diameter (the
    /// large one's with `equal_markers`), this far from the large ball's
    /// centre towards the small one's, metres (the common optical mocap
    /// wand: three markers in a line at unequal spacing). Default `None`.
    pub middle: Option<f64>,
}

impl Default for WandConfig {
    fn default() -> Self {
        Self {
            length: 0.5,
            large_diameter: 0.05,
            small_diameter: 0.025,
            colour: [250, 250, 250],
            equal_markers: false,
            middle: None,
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
        if !self.equal_markers && self.small_diameter >= self.large_diameter {
            return bad(format!(
                "the small ball ({} m) must be smaller than the large one ({} m): \
                 the detector tells the markers apart by size",
                self.small_diameter, self.large_diameter
            ));
        }
        if self.length <= self.radius(0) + self.radius(1) {
            return bad(format!(
                "length {} m leaves the balls ({} m, {} m) touching",
                self.length, self.large_diameter, self.small_diameter
            ));
        }
        if let Some(m) = self.middle
            && !(m.is_finite()
                && m > self.radius(0) + self.radius(2)
                && self.length - m > self.radius(1) + self.radius(2))
        {
            return bad(format!(
                "a middle ball {m} m from the first of a {} m wand touches an end ball",
                self.length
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

    /// Tip names of the two markers: [`MARKER_NAMES`], or
    /// [`EQUAL_MARKER_NAMES`] for equal markers.
    pub fn marker_names(&self) -> [&'static str; 2] {
        if self.equal_markers {
            EQUAL_MARKER_NAMES
        } else {
            MARKER_NAMES
        }
    }

    /// Names of the balls: [`WandConfig::marker_names`], then `middle`
    /// for a three-marker wand.
    pub fn ball_names(&self) -> Vec<&'static str> {
        let mut names = self.marker_names().to_vec();
        if self.middle.is_some() {
            names.push("middle");
        }
        names
    }

    /// The ball centres of the wand at `pose`: the two of `pose`, then the
    /// middle ball of a three-marker wand.
    pub fn ball_centres(&self, pose: &WandPose) -> Vec<Point3> {
        let [a, b] = pose.markers;
        let mut centres = vec![a, b];
        if let Some(m) = self.middle {
            centres.push(a + (b - a) * (m / self.length));
        }
        centres
    }

    /// Radius of ball `i` (0: large, 1: small, 2: the middle, of the
    /// small's size; all `large_diameter` with equal markers), metres.
    pub fn radius(&self, i: usize) -> f64 {
        0.5 * if i == 0 || self.equal_markers {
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
        let centres = config.ball_centres(self);
        let names = config.ball_names();
        (0..centres.len())
            .map(|i| Bone {
                name: format!("{}.1", names[i]),
                capsule: Capsule::new(centres[i], centres[i], config.radius(i), config.radius(i)),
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
/// `wand`; see the module documentation). The markers are visible except
/// in the frames `absent` (where the wand is out of the footage, e.g. the
/// frame of a floor board); their positions are `poses`' all the same.
pub fn wand_truth(config: &WandConfig, fps: f64, poses: &[WandPose], absent: &[usize]) -> Truth {
    let frames = poses
        .iter()
        .enumerate()
        .map(|(frame, pose)| {
            let centres = config.ball_centres(pose);
            let names = config.ball_names();
            TruthFrame {
                frame,
                tips: (0..centres.len())
                    .map(|i| TruthTip {
                        name: names[i].to_string(),
                        position: centres[i].into(),
                        visible: !absent.contains(&frame),
                    })
                    .collect(),
                bones: (0..centres.len())
                    .map(|i| TruthBone {
                        name: format!("{}.1", names[i]),
                        a: centres[i].into(),
                        b: centres[i].into(),
                        radius_a: config.radius(i),
                        radius_b: config.radius(i),
                    })
                    .collect(),
            }
        })
        .collect();
    Truth {
        format: TRUTH_FORMAT.to_string(),
        creature: WAND_CREATURE.to_string(),
        units: "m".to_string(),
        fps,
        tip_names: config.ball_names().iter().map(|s| s.to_string()).collect(),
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
    /// Frame [`WAND_FLOOR_BOARD_FRAME`] shows this checkerboard lying on
    /// the floor at [`floor_board_pose`] (the stage's own world frame)
    /// and no wand, for a world frame from a floor board (`vocap
    /// calibrate wand --world floor-board:3 --board ...`); needs at least
    /// 5 frames. Default none.
    pub floor_board: Option<CheckerboardConfig>,
}

/// The frame of the floor board in wand footage that has one
/// ([`WandSynthOptions::floor_board`]): the one after the
/// [`FLOOR_MARK_FRAMES`].
pub const WAND_FLOOR_BOARD_FRAME: usize = 3;

impl Default for WandSynthOptions {
    fn default() -> Self {
        Self {
            frames: 600,
            fps: 30.0,
            stage: StageConfig::default(),
            wand: WandConfig::default(),
            prior: PriorError::default(),
            floor_marks: false,
            floor_board: None,
        }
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
) -> Result<FootageReport, SynthError> {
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
    let mut title = format!("wand ({} m", options.wand.length);
    match options.wand.middle {
        Some(m) => title.push_str(&format!(
            "; three markers: calibrate with --wand 0,{m},{}",
            options.wand.length
        )),
        None if options.wand.equal_markers => {
            title.push_str("; two equal markers: calibrate with --markers equal")
        }
        None => {}
    }
    if options.floor_marks {
        title.push_str("; wand points on the floor: --world wand-points:0,1,2");
    }
    let mut absent = Vec::new();
    if let Some(board) = &options.floor_board {
        board.validate(&options.stage.volume)?;
        if options.frames < WAND_FLOOR_BOARD_FRAME + 2 {
            return Err(SynthError::Options(format!(
                "a floor board in frame {WAND_FLOOR_BOARD_FRAME} needs at least {} frames, not {}",
                WAND_FLOOR_BOARD_FRAME + 2,
                options.frames
            )));
        }
        absent.push(WAND_FLOOR_BOARD_FRAME);
        let spec = &board.spec;
        title.push_str(&format!(
            "; a floor board: --world floor-board:{WAND_FLOOR_BOARD_FRAME} --board {}x{}:{}",
            spec.cols, spec.rows, spec.square
        ));
    }
    title.push(')');
    let frames = &poses;
    write_calibration_footage(
        &FootagePlan {
            what: "wand",
            name: WAND_CREATURE,
            title,
            stage: &options.stage,
            prior: &options.prior,
            frames: options.frames,
            fps: options.fps,
        },
        dir,
        |cameras, seed| {
            let board = options
                .floor_board
                .as_ref()
                .map(|b| BoardRenderer::new(cameras.clone(), b.clone(), seed));
            let renderer = Renderer::new(cameras, seed).emissive();
            move |i| match &board {
                Some(board) if i == WAND_FLOOR_BOARD_FRAME => {
                    board.render_frame_set(&floor_board_pose(), i)
                }
                _ => renderer.render_frame_set(&frames[i].bones(&options.wand), i),
            }
        },
        |path| Ok(wand_truth(&options.wand, options.fps, &poses, &absent).save(path)?),
        on_frame,
    )
}

#[cfg(test)]
mod tests;
