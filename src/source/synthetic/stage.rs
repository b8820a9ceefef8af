//! The synthetic camera stage: a ring of calibrated cameras around the
//! capture volume, like the thesis' twenty-camera stage (Brostow 2004,
//! section 4.1: a (75 cm)^3 volume seen by twenty cameras). Cameras sit
//! evenly on a circle at mixed heights (low, eye-level and high views), all
//! look at the volume centre, and have realistic intrinsics: one focal
//! length that frames the whole volume with a margin, a principal point a
//! few pixels off centre, and mild OpenCV distortion. Everything is a pure
//! function of [`StageConfig`] (seed included).
//!
//! Two layouts ([`RigLayout`]): the thesis' even ring, and a sparse
//! one-sided rig like a real lab's calibration (cameras bolted where the
//! room allows: irregular azimuths over about half the circle, mixed heights
//! and distances, each zoomed to its own framing). [`Rig`] names the two
//! reference rigs, `stage20` and `sparse12`.

use super::render::noise::{Stream, stream_key};
use crate::geometry::{Aabb, Camera, LensModel, Point3, RigidTransform, Vector3};
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

/// Lowest and highest camera height above the floor, metres, on the
/// default stage.
const HEIGHT_RANGE: (f64, f64) = (0.4, 2.0);
/// Side of the default (cubic) capture volume, metres.
const DEFAULT_SIDE: f64 = 0.75;
/// A fitted volume's side over the largest extent of the creature's cycle
/// (about the default stage's room around its largest built-in creature).
const FIT_ROOM: f64 = 1.15;
/// Fraction of the half image left free around the projected volume.
const MARGIN: f64 = 0.08;
/// Largest principal-point offset from the image centre, pixels at 640
/// pixels width (scaled with resolution).
const PRINCIPAL_JITTER_PX: f64 = 3.0;
/// Largest |k1|, |k2|, |p1|, |p2| of the generated lenses.
const MAX_K1: f64 = 0.06;
const MAX_K2: f64 = 0.01;
const MAX_P: f64 = 2e-4;

/// Share of the full circle that the sparse layout's azimuths spread over
/// (one side of the volume, "roughly half the circle").
const SPARSE_SPAN: f64 = 0.55;
/// Largest shift of a sparse camera's azimuth from its even slot, as a
/// fraction of the slot (irregular gaps, never two cameras in one slot).
const SPARSE_AZIMUTH_JITTER: f64 = 0.35;
/// Distance range of the sparse cameras from the volume's vertical axis, as
/// fractions of the ring radius.
const SPARSE_DISTANCE: (f64, f64) = (0.85, 1.35);
/// Largest offset of a sparse camera's aim point from the volume centre,
/// as a fraction of the volume's smallest side (cameras aimed by hand).
const SPARSE_AIM_JITTER: f64 = 0.08;
/// Range of a sparse camera's zoom relative to the focal length that just
/// frames the volume with the margin (below 1: a little wider).
const SPARSE_ZOOM: (f64, f64) = (0.9, 1.0);

/// How the cameras are placed around the capture volume.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RigLayout {
    /// The thesis' stage (section 4.1): cameras evenly spaced on a circle
    /// of [`StageConfig::ring_diameter`], heights interleaved, one focal
    /// length for all.
    #[default]
    Ring,
    /// A sparse one-sided rig, as a real lab's calibration looks: azimuths
    /// irregularly spread over about half the circle (a seeded side),
    /// distances from 0.85 to 1.35 ring radii, mixed heights, aim points a
    /// little off the volume centre, and each camera's own focal length
    /// framing the volume from where it stands.
    Sparse,
}

/// The named reference rigs of the synthetic stage (`--rig`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub enum Rig {
    /// The thesis' twenty-camera ring at 640x480 ([`StageConfig::default`]).
    #[default]
    Stage20,
    /// Twelve cameras at 720x540 on one side of the volume
    /// ([`RigLayout::Sparse`]), the sparse lab rig.
    Sparse12,
}

impl Rig {
    /// Every named rig, in a fixed order.
    pub const ALL: [Rig; 2] = [Rig::Stage20, Rig::Sparse12];

    /// The name `--rig` takes (`stage20`, `sparse12`).
    pub fn name(&self) -> &'static str {
        match self {
            Rig::Stage20 => "stage20",
            Rig::Sparse12 => "sparse12",
        }
    }

    /// The stage configuration of this rig (seed 0, the default volume and
    /// ring).
    pub fn config(&self) -> StageConfig {
        match self {
            Rig::Stage20 => StageConfig::default(),
            Rig::Sparse12 => StageConfig {
                cameras: 12,
                width: 720,
                height: 540,
                layout: RigLayout::Sparse,
                ..StageConfig::default()
            },
        }
    }
}

impl std::fmt::Display for Rig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Rig {
    type Err = String;

    /// Parse a rig name (`stage20`, `sparse12`; case and surrounding
    /// whitespace ignored).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let wanted = s.trim().to_ascii_lowercase();
        Rig::ALL
            .into_iter()
            .find(|r| r.name() == wanted)
            .ok_or_else(|| format!("unknown rig `{s}`: expected stage20 or sparse12"))
    }
}

/// Configuration of the synthetic stage. Defaults: the thesis' stage of 20
/// cameras at 640x480 on a ring of 3 m diameter around the (75 cm)^3
/// capture volume.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StageConfig {
    /// Number of cameras on the ring (default 20).
    pub cameras: usize,
    /// Image width, pixels (default 640).
    pub width: u32,
    /// Image height, pixels (default 480).
    pub height: u32,
    /// Diameter of the camera ring, metres (default 3.0).
    pub ring_diameter: f64,
    /// The capture volume, world coordinates, metres, z up, floor at
    /// z = 0 (default `[-0.375, 0.375]^2 x [0, 0.75]`).
    pub volume: Aabb,
    /// Seed of the camera heights, principal points and lenses (default 0).
    pub seed: u64,
    /// Lowest and highest camera height above the floor, metres (default
    /// 0.4 to 2.0).
    pub camera_heights: [f64; 2],
    /// How the cameras are placed (default [`RigLayout::Ring`]).
    pub layout: RigLayout,
}

impl Default for StageConfig {
    fn default() -> Self {
        Self {
            cameras: 20,
            width: 640,
            height: 480,
            ring_diameter: 3.0,
            volume: Aabb::new([-0.375, -0.375, 0.0], [0.375, 0.375, 0.75]),
            seed: 0,
            camera_heights: [HEIGHT_RANGE.0, HEIGHT_RANGE.1],
            layout: RigLayout::Ring,
        }
    }
}

/// Why a stage configuration cannot be built.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum StageError {
    /// A field is out of its valid range.
    #[error("stage configuration: `{field}` {problem}")]
    Invalid {
        /// The [`StageConfig`] field.
        field: &'static str,
        /// What is wrong with it.
        problem: String,
    },
}

fn invalid(field: &'static str, problem: impl Into<String>) -> StageError {
    StageError::Invalid {
        field,
        problem: problem.into(),
    }
}

impl StageConfig {
    /// This stage (cameras, resolution, seed kept) with its capture
    /// volume, ring and camera heights scaled for `creature`, as a lab sets
    /// up a bigger stage for a horse: the default stage enlarged about the
    /// origin by `s / 0.75`, where `s` is 1.15 times the largest extent of
    /// the creature's whole cycle (twice its reach from the vertical axis
    /// through the origin along x or y, or its height), so the creature
    /// fills the views as the built-in creatures fill the default stage
    /// and every pose of the cycle stays inside the volume. The volume is
    /// the cube `[-s/2, s/2]^2 x [0, s]`, the ring `4 s` across, the
    /// cameras `(0.4, 2.0) s / 0.75` high. `vocap synth` and `vocap demo`
    /// (through [`synthesize_session`](super::synthesize_session)) fit
    /// the stage this way for zoo creatures; the built-in creatures keep
    /// the stage they are given.
    pub fn fitted_to(&self, creature: &super::creature::Creature) -> StageConfig {
        self.fitted_to_bounds(&creature.cycle_bounds())
    }

    /// This stage fitted to a subject whose every pose lies in `bounds`
    /// (world coordinates, metres), as [`StageConfig::fitted_to`].
    pub fn fitted_to_bounds(&self, bounds: &Aabb) -> StageConfig {
        let reach = [0, 1]
            .iter()
            .map(|&k| bounds.min[k].abs().max(bounds.max[k].abs()))
            .fold(0.0, f64::max);
        let side = FIT_ROOM * (2.0 * reach).max(bounds.max[2]);
        let side = if side.is_finite() && side > 0.0 {
            side
        } else {
            DEFAULT_SIDE
        };
        let k = side / DEFAULT_SIDE;
        let defaults = StageConfig::default();
        StageConfig {
            ring_diameter: defaults.ring_diameter * k,
            volume: Aabb::new(
                [-0.5 * side, -0.5 * side, 0.0],
                [0.5 * side, 0.5 * side, side],
            ),
            camera_heights: defaults.camera_heights.map(|h| h * k),
            ..self.clone()
        }
    }

    /// Check the configuration: at least one camera, images of at least
    /// 16x16 pixels, a finite non-empty volume, and a ring wide enough that
    /// every camera is outside the volume with the whole volume in front.
    pub fn validate(&self) -> Result<(), StageError> {
        if self.cameras == 0 {
            return Err(invalid("cameras", "must be at least 1"));
        }
        if self.width < 16 || self.height < 16 {
            return Err(invalid(
                "width/height",
                format!(
                    "{}x{} is too small (at least 16x16)",
                    self.width, self.height
                ),
            ));
        }
        let [low, high] = self.camera_heights;
        if !(low.is_finite() && high.is_finite() && 0.0 <= low && low <= high) {
            return Err(invalid(
                "camera_heights",
                format!("[{low}, {high}] must be finite, low first, from the floor up"),
            ));
        }
        let v = &self.volume;
        if v.is_empty() || v.min.iter().chain(&v.max).any(|x| !x.is_finite()) {
            return Err(invalid("volume", format!("{:?} is empty or not finite", v)));
        }
        let [sx, sy, _] = v.size();
        let needed = (sx * sx + sy * sy).sqrt() * 1.2;
        // The nearest camera of the sparse layout stands inside the ring.
        let nearest = match self.layout {
            RigLayout::Ring => 1.0,
            RigLayout::Sparse => SPARSE_DISTANCE.0,
        };
        if !(self.ring_diameter.is_finite() && self.ring_diameter * nearest > needed) {
            return Err(invalid(
                "ring_diameter",
                format!(
                    "{} m must exceed 1.2x the volume's horizontal diagonal ({:.3} m)",
                    self.ring_diameter,
                    needed / nearest
                ),
            ));
        }
        Ok(())
    }
}

/// The cameras of the stage, named `cam00`, `cam01`, ..., placed by
/// [`StageConfig::layout`]. On the ring ([`RigLayout::Ring`]): evenly
/// spaced (camera `i` at azimuth `2 pi i / n` from +x), at heights between
/// [`StageConfig::camera_heights`] (default 0.4 m and 2.0 m) interleaved so
/// neighbours differ (low, eye-level and
/// high views), each looking at the volume centre with world +z up in the
/// image; one focal length for all (square pixels), chosen so the volume's
/// corners project inside every image with a margin; it scales with the
/// resolution. The sparse layout ([`RigLayout::Sparse`]) is described
/// there. Principal points within 3 px (at 640 wide) of the image centre;
/// OpenCV lenses with |k1| <= 0.06, |k2| <= 0.01, |p1|, |p2| <= 2e-4,
/// k3 = 0.
pub fn stage_cameras(config: &StageConfig) -> Result<Vec<Camera>, StageError> {
    config.validate()?;
    match config.layout {
        RigLayout::Ring => ring_cameras(config),
        RigLayout::Sparse => sparse_cameras(config),
    }
}

/// The even ring (see [`stage_cameras`]).
fn ring_cameras(config: &StageConfig) -> Result<Vec<Camera>, StageError> {
    let n = config.cameras;
    let target = config.volume.centre();
    let radius = 0.5 * config.ring_diameter;
    let mut rng = Stream::new(stream_key(config.seed, &[0x57A6E]));
    let phase = rng.unit();

    // Poses first: the focal length depends on how the volume looks from
    // every camera.
    let mut poses = Vec::with_capacity(n);
    for i in 0..n {
        let azimuth = std::f64::consts::TAU * i as f64 / n as f64;
        // Golden-ratio interleaving spreads heights evenly whatever n is.
        let frac = (phase + i as f64 * 0.618_033_988_749_895).fract();
        let [low, high] = config.camera_heights;
        let height = low + (high - low) * frac;
        let eye = Point3::new(radius * azimuth.cos(), radius * azimuth.sin(), height);
        poses.push(look_at(&eye, &target)?);
    }
    let lenses = draw_lenses(&mut rng, n);

    // Normalized half-extents of the volume over all cameras.
    let (mut ex, mut ey) = (0.0f64, 0.0f64);
    for pose in &poses {
        let (px, py) = half_extents(pose, &config.volume)?;
        ex = ex.max(px);
        ey = ey.max(py);
    }
    let focal = fitted_focal(config, ex, ey);
    let focals = vec![focal; n];
    Ok(assemble(config, poses, lenses, &focals, &mut rng))
}

/// The sparse one-sided rig ([`RigLayout::Sparse`]): camera `i` in the
/// `i`-th of `n` even slots over [`SPARSE_SPAN`] of the circle (the side
/// is seeded), shifted up to [`SPARSE_AZIMUTH_JITTER`] of a slot; its
/// distance from the volume's vertical axis drawn in [`SPARSE_DISTANCE`]
/// ring radii, its height interleaved over [`StageConfig::camera_heights`]
/// (golden ratio, seeded
/// phase, so neighbours differ) and jittered; aimed at a point up to
/// [`SPARSE_AIM_JITTER`] of the volume's smallest side off its centre; its
/// own focal length frames the volume with the ring's margin, times a zoom
/// in [`SPARSE_ZOOM`]. A stream of its own: the ring is unchanged by it.
fn sparse_cameras(config: &StageConfig) -> Result<Vec<Camera>, StageError> {
    use std::f64::consts::TAU;
    let n = config.cameras;
    let centre = config.volume.centre();
    let radius = 0.5 * config.ring_diameter;
    let mut rng = Stream::new(stream_key(config.seed, &[0x57A6E, 0x5BA125E]));
    let side = rng.unit() * TAU;
    let phase = rng.unit();
    let slot = SPARSE_SPAN * TAU / n as f64;
    let start = side - 0.5 * SPARSE_SPAN * TAU;
    let [sx, sy, sz] = config.volume.size();
    let aim = SPARSE_AIM_JITTER * sx.min(sy).min(sz);
    let mut poses = Vec::with_capacity(n);
    for i in 0..n {
        let shift = rng.range(-SPARSE_AZIMUTH_JITTER, SPARSE_AZIMUTH_JITTER);
        let azimuth = start + slot * (i as f64 + 0.5 + shift);
        let distance = radius * rng.range(SPARSE_DISTANCE.0, SPARSE_DISTANCE.1);
        let frac =
            (phase + i as f64 * 0.618_033_988_749_895 + rng.range(-0.1, 0.1)).rem_euclid(1.0);
        let [low, high] = config.camera_heights;
        let height = low + (high - low) * frac;
        let eye = Point3::new(distance * azimuth.cos(), distance * azimuth.sin(), height);
        let target = centre
            + Vector3::new(
                rng.range(-aim, aim),
                rng.range(-aim, aim),
                rng.range(-aim, aim),
            );
        poses.push(look_at(&eye, &target)?);
    }
    let lenses = draw_lenses(&mut rng, n);
    let focals = poses
        .iter()
        .map(|pose| {
            let (ex, ey) = half_extents(pose, &config.volume)?;
            Ok(fitted_focal(config, ex, ey) * rng.range(SPARSE_ZOOM.0, SPARSE_ZOOM.1))
        })
        .collect::<Result<Vec<f64>, StageError>>()?;
    Ok(assemble(config, poses, lenses, &focals, &mut rng))
}

/// A camera at `eye` looking at `target`, world +z up in the image.
fn look_at(eye: &Point3, target: &Point3) -> Result<RigidTransform, StageError> {
    RigidTransform::look_at(eye, target, &Vector3::z())
        .ok_or_else(|| invalid("volume", "a camera would look straight down"))
}

/// `n` OpenCV lenses within the stage's bounds (k3 = 0).
fn draw_lenses(rng: &mut Stream, n: usize) -> Vec<[f64; 5]> {
    (0..n)
        .map(|_| {
            [
                rng.range(-MAX_K1, MAX_K1),
                rng.range(-MAX_K2, MAX_K2),
                rng.range(-MAX_P, MAX_P),
                rng.range(-MAX_P, MAX_P),
                0.0,
            ]
        })
        .collect()
}

/// Largest |x/z| and |y/z| of the volume's corners seen from `pose`
/// (normalized image coordinates); refused when a corner is not in front.
fn half_extents(pose: &RigidTransform, volume: &Aabb) -> Result<(f64, f64), StageError> {
    let (mut ex, mut ey) = (0.0f64, 0.0f64);
    for corner in volume.corners() {
        let p = pose.apply(&corner);
        if p.z <= 0.05 {
            return Err(invalid(
                "ring_diameter",
                "the volume is not in front of every camera",
            ));
        }
        ex = ex.max((p.x / p.z).abs());
        ey = ey.max((p.y / p.z).abs());
    }
    Ok((ex, ey))
}

/// The focal length (pixels) that puts normalized half-extents `(ex, ey)`
/// inside the image with the margin, whatever lens and principal point
/// are drawn.
fn fitted_focal(config: &StageConfig, ex: f64, ey: f64) -> f64 {
    // Worst-case growth of the distortion at the corners (radial plus
    // tangential terms), so the margin survives any generated lens.
    let r2 = ex * ex + ey * ey;
    let growth = 1.0 + MAX_K1 * r2 + MAX_K2 * r2 * r2 + 6.0 * MAX_P * r2.sqrt();
    let (w, h) = (config.width as f64, config.height as f64);
    let jitter = PRINCIPAL_JITTER_PX * w / 640.0;
    let half_w = 0.5 * w * (1.0 - MARGIN) - jitter;
    let half_h = 0.5 * h * (1.0 - MARGIN) - jitter;
    (half_w / (ex * growth)).min(half_h / (ey * growth))
}

/// The cameras from their poses, lenses and focal lengths, principal
/// points drawn last from `rng`.
fn assemble(
    config: &StageConfig,
    poses: Vec<RigidTransform>,
    lenses: Vec<[f64; 5]>,
    focals: &[f64],
    rng: &mut Stream,
) -> Vec<Camera> {
    let (w, h) = (config.width as f64, config.height as f64);
    let jitter = PRINCIPAL_JITTER_PX * w / 640.0;
    poses
        .into_iter()
        .zip(lenses)
        .zip(focals)
        .enumerate()
        .map(|(i, ((pose, coefficients), &focal))| {
            let cx = 0.5 * (w - 1.0) + rng.range(-jitter, jitter);
            let cy = 0.5 * (h - 1.0) + rng.range(-jitter, jitter);
            Camera {
                name: format!("cam{i:02}"),
                width: config.width,
                height: config.height,
                matrix: Matrix3::new(focal, 0.0, cx, 0.0, focal, cy, 0.0, 0.0, 1.0),
                lens: LensModel::Pinhole { coefficients },
                pose,
            }
        })
        .collect()
}

/// The size of a pixel at the volume centre for the camera farthest from
/// it (its distance over the focal length), session units: the coarsest
/// any camera of the stage samples the subject's middle.
pub fn centre_pixel_size(config: &StageConfig) -> Result<f64, StageError> {
    let centre = config.volume.centre();
    Ok(stage_cameras(config)?
        .iter()
        .map(|c| (c.centre() - centre).norm() / c.fx())
        .fold(0.0, f64::max))
}

/// An image size written `WIDTHxHEIGHT` (`640x480`; 16 to 8192 pixels each
/// way), as the CLI and the examples take it; the error says what is wrong.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("`{s}`: expected WIDTHxHEIGHT, e.g. 640x480"))?;
    let w: u32 = w
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: bad width `{w}`"))?;
    let h: u32 = h
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: bad height `{h}`"))?;
    if !(16..=8192).contains(&w) || !(16..=8192).contains(&h) {
        return Err(format!("`{s}`: width and height must be 16..8192 pixels"));
    }
    Ok((w, h))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> StageConfig {
        StageConfig {
            cameras: 6,
            width: 160,
            height: 120,
            ..StageConfig::default()
        }
    }

    #[test]
    fn every_corner_of_the_volume_is_seen_by_every_camera() {
        for config in [small(), StageConfig::default(), Rig::Sparse12.config()] {
            let cameras = stage_cameras(&config).unwrap();
            assert_eq!(cameras.len(), config.cameras);
            // The margin is modest: the camera that sees the volume
            // largest comes within 6% of the image size of its border.
            let mut tightest = f64::MAX;
            for cam in &cameras {
                let (w, h) = (cam.width as f64, cam.height as f64);
                for corner in config.volume.corners() {
                    let px = cam.project(&corner).unwrap();
                    assert!(
                        cam.in_image(&px),
                        "{}: corner {corner:?} at {px:?}",
                        cam.name
                    );
                    let margin = (px.x / w)
                        .min(1.0 - px.x / w)
                        .min(px.y / h)
                        .min(1.0 - px.y / h);
                    assert!(margin > 0.02, "{}: corner {corner:?} at {px:?}", cam.name);
                    tightest = tightest.min(margin);
                }
            }
            assert!(
                tightest < 0.06,
                "margin {tightest} of the image is not modest"
            );
        }
    }

    #[test]
    fn cameras_are_distinct_and_see_the_centre_on_axis() {
        let config = StageConfig::default();
        let cameras = stage_cameras(&config).unwrap();
        let centre = config.volume.centre();
        for (i, cam) in cameras.iter().enumerate() {
            assert_eq!(cam.name, format!("cam{i:02}"));
            let px = cam.project(&centre).unwrap();
            assert!((px.x - cam.cx()).abs() < 1e-9 && (px.y - cam.cy()).abs() < 1e-9);
            assert!((cam.cx() - 319.5).abs() <= 3.0 && (cam.cy() - 239.5).abs() <= 3.0);
            let c = cam.centre();
            let horizontal = (c.x * c.x + c.y * c.y).sqrt();
            assert!(
                (horizontal - 1.5).abs() < 1e-9,
                "{}: off the ring",
                cam.name
            );
            assert!((0.4..=2.0).contains(&c.z));
            // World up is image up.
            let up = cam.project(&(centre + Vector3::z() * 0.1)).unwrap();
            assert!(up.y < px.y);
            for other in &cameras[..i] {
                assert!(
                    (other.centre() - c).norm() > 0.3,
                    "{} and {}",
                    other.name,
                    cam.name
                );
            }
            let [k1, k2, p1, p2, k3] = match cam.lens {
                LensModel::Pinhole { coefficients } => coefficients,
                LensModel::Fisheye { .. } => panic!("pinhole expected"),
            };
            assert!(k1.abs() <= 0.08 && k2.abs() <= 0.01 && p1.abs() <= 2e-4 && p2.abs() <= 2e-4);
            assert_eq!(k3, 0.0);
        }
        // Heights mix low, eye-level and high views.
        let heights: Vec<f64> = cameras.iter().map(|c| c.centre().z).collect();
        assert!(heights.iter().any(|&z| z < 0.8));
        assert!(heights.iter().any(|&z| (1.4..1.8).contains(&z)));
        assert!(heights.iter().any(|&z| z > 1.8));
        // One focal length, scaled with the resolution.
        assert!(
            cameras
                .iter()
                .all(|c| c.fx() == cameras[0].fx() && c.fy() == c.fx())
        );
        let small_cams = stage_cameras(&StageConfig {
            width: 160,
            height: 120,
            ..config
        })
        .unwrap();
        assert!((small_cams[0].fx() * 4.0 - cameras[0].fx()).abs() < 1e-9);
    }

    #[test]
    fn the_sparse_rig_stands_on_one_side_irregularly() {
        let config = Rig::Sparse12.config();
        assert_eq!(
            (config.cameras, config.width, config.height),
            (12, 720, 540)
        );
        let cameras = stage_cameras(&config).unwrap();
        assert_eq!(cameras.len(), 12);
        let centre = config.volume.centre();
        // Azimuths relative to the first camera, unwrapped in order.
        let azimuth = |c: &Camera| {
            let p = c.centre();
            p.y.atan2(p.x)
        };
        let first = azimuth(&cameras[0]);
        let relative: Vec<f64> = cameras
            .iter()
            .map(|c| (azimuth(c) - first).rem_euclid(std::f64::consts::TAU))
            .collect();
        let span = relative.iter().copied().fold(0.0, f64::max);
        // About half the circle: more than a third, well under the whole.
        assert!(
            (0.33..0.6).contains(&(span / std::f64::consts::TAU)),
            "span {span}"
        );
        let gaps: Vec<f64> = relative.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(
            gaps.iter().all(|&g| g > 0.0),
            "cameras out of order: {gaps:?}"
        );
        let (lo, hi) = gaps
            .iter()
            .fold((f64::MAX, 0.0f64), |(lo, hi), &g| (lo.min(g), hi.max(g)));
        assert!(hi > 1.5 * lo, "gaps too even: {gaps:?}");
        // Mixed distances and heights, each camera zoomed to its own view.
        let distances: Vec<f64> = cameras
            .iter()
            .map(|c| {
                let p = c.centre();
                (p.x * p.x + p.y * p.y).sqrt()
            })
            .collect();
        let (dmin, dmax) = distances
            .iter()
            .fold((f64::MAX, 0.0f64), |(lo, hi), &d| (lo.min(d), hi.max(d)));
        assert!(dmin >= 0.85 * 1.5 - 1e-9 && dmax <= 1.35 * 1.5 + 1e-9);
        assert!(dmax - dmin > 0.25, "distances {distances:?}");
        let heights: Vec<f64> = cameras.iter().map(|c| c.centre().z).collect();
        assert!(heights.iter().any(|&z| z < 0.8) && heights.iter().any(|&z| z > 1.5));
        assert!(cameras.iter().any(|c| c.fx() != cameras[0].fx()));
        // Aimed by hand: near the centre, not exactly at it.
        for cam in &cameras {
            let px = cam.project(&centre).unwrap();
            assert!(cam.in_image(&px), "{}", cam.name);
        }
        assert!(cameras.iter().any(|cam| {
            let px = cam.project(&centre).unwrap();
            (px.x - cam.cx()).abs() > 1.0
        }));
        // Deterministic, and another seed is another rig.
        assert_eq!(cameras, stage_cameras(&config).unwrap());
        let other = stage_cameras(&StageConfig { seed: 3, ..config }).unwrap();
        assert_ne!(cameras, other);
    }

    #[test]
    fn rigs_parse_by_name() {
        for rig in Rig::ALL {
            assert_eq!(rig.name().parse::<Rig>(), Ok(rig));
        }
        assert_eq!(" Sparse12 ".parse::<Rig>(), Ok(Rig::Sparse12));
        assert_eq!(Rig::Stage20.config(), StageConfig::default());
        let err = "ring7".parse::<Rig>().unwrap_err();
        assert!(err.contains("ring7") && err.contains("sparse12"), "{err}");
    }

    #[test]
    fn the_stage_is_a_function_of_its_seed() {
        let a = stage_cameras(&StageConfig::default()).unwrap();
        assert_eq!(a, stage_cameras(&StageConfig::default()).unwrap());
        let b = stage_cameras(&StageConfig {
            seed: 9,
            ..StageConfig::default()
        })
        .unwrap();
        assert_ne!(a, b);
    }

    #[test]
    fn bad_configurations_are_refused_by_name() {
        let err = stage_cameras(&StageConfig {
            cameras: 0,
            ..small()
        })
        .unwrap_err();
        assert!(err.to_string().contains("`cameras`"), "{err}");
        let err = stage_cameras(&StageConfig {
            ring_diameter: 0.5,
            ..small()
        })
        .unwrap_err();
        assert!(err.to_string().contains("`ring_diameter`"), "{err}");
        let err = stage_cameras(&StageConfig {
            width: 0,
            ..small()
        })
        .unwrap_err();
        assert!(err.to_string().contains("width"), "{err}");
    }
}
