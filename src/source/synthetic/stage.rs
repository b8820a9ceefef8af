//! The synthetic camera stage: a ring of calibrated cameras around the
//! capture volume, like the thesis' twenty-camera stage (Brostow 2004,
//! section 4.1: a (75 cm)^3 volume seen by twenty cameras). Cameras sit
//! evenly on a circle at mixed heights (low, eye-level and high views), all
//! look at the volume centre, and have realistic intrinsics: one focal
//! length that frames the whole volume with a margin, a principal point a
//! few pixels off centre, and mild OpenCV distortion. Everything is a pure
//! function of [`StageConfig`] (seed included).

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
        if !(self.ring_diameter.is_finite() && self.ring_diameter > needed) {
            return Err(invalid(
                "ring_diameter",
                format!(
                    "{} m must exceed 1.2x the volume's horizontal diagonal ({needed:.3} m)",
                    self.ring_diameter
                ),
            ));
        }
        Ok(())
    }
}

/// The cameras of the stage, named `cam00`, `cam01`, ...: evenly spaced on
/// the ring (camera `i` at azimuth `2 pi i / n` from +x), at heights between
/// [`StageConfig::camera_heights`] (default 0.4 m and 2.0 m) interleaved so neighbours differ (low, eye-level and
/// high views), each looking at the volume centre with world +z up in the
/// image. One focal length for all (square pixels), chosen so the volume's
/// corners project inside every image with a margin; it scales with the
/// resolution. Principal points within 3 px (at 640 wide) of the image
/// centre; OpenCV lenses with |k1| <= 0.06, |k2| <= 0.01, |p1|, |p2| <=
/// 2e-4, k3 = 0.
pub fn stage_cameras(config: &StageConfig) -> Result<Vec<Camera>, StageError> {
    config.validate()?;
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
        let pose = RigidTransform::look_at(&eye, &target, &Vector3::z())
            .ok_or_else(|| invalid("volume", "a camera would look straight down"))?;
        poses.push(pose);
    }
    let lenses: Vec<[f64; 5]> = (0..n)
        .map(|_| {
            [
                rng.range(-MAX_K1, MAX_K1),
                rng.range(-MAX_K2, MAX_K2),
                rng.range(-MAX_P, MAX_P),
                rng.range(-MAX_P, MAX_P),
                0.0,
            ]
        })
        .collect();

    // Normalized half-extents of the volume over all cameras.
    let (mut ex, mut ey) = (0.0f64, 0.0f64);
    for pose in &poses {
        for corner in config.volume.corners() {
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
    }
    // Worst-case growth of the distortion at the corners (radial plus
    // tangential terms), so the margin survives any generated lens.
    let r2 = ex * ex + ey * ey;
    let growth = 1.0 + MAX_K1 * r2 + MAX_K2 * r2 * r2 + 6.0 * MAX_P * r2.sqrt();
    let (w, h) = (config.width as f64, config.height as f64);
    let jitter = PRINCIPAL_JITTER_PX * w / 640.0;
    let half_w = 0.5 * w * (1.0 - MARGIN) - jitter;
    let half_h = 0.5 * h * (1.0 - MARGIN) - jitter;
    let focal = (half_w / (ex * growth)).min(half_h / (ey * growth));

    let cameras = poses
        .into_iter()
        .zip(lenses)
        .enumerate()
        .map(|(i, (pose, coefficients))| {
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
        .collect();
    Ok(cameras)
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
        for config in [small(), StageConfig::default()] {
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
