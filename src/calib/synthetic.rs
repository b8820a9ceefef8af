//! Synthetic wand observations with exact truth, for the solver's tests,
//! benchmark and accuracy example: a two-marker wand at random (but
//! deterministic) positions and orientations in a capture volume, projected
//! through known cameras with Gaussian pixel noise, plus the prior a board
//! calibration would leave (intrinsics perturbed by ~1% in focal length and
//! a few pixels in principal point by `source::synthetic::wand`'s
//! [`prior_cameras`], extrinsics unknown). This works at the
//! level of detections; rendered footage is `source::synthetic::wand`.

use super::{WandDetection, WandObservations};
use crate::geometry::{Aabb, Camera, Point3, RigidTransform, Vector3};
use crate::source::synthetic::render::noise::{Stream, stream_key};
use crate::source::synthetic::wand::{PriorError, prior_cameras};

/// How the synthetic wand moves and is seen.
#[derive(Debug, Clone, PartialEq)]
pub struct WandMotion {
    /// Number of frames (default 600).
    pub frames: usize,
    /// Distance between the marker centres, session units (default 0.3).
    pub length: f64,
    /// Standard deviation of the Gaussian noise added to each pixel
    /// coordinate of each marker, pixels (default 0.3).
    pub noise_px: f64,
    /// The volume the wand's midpoint is drawn from, uniformly (the
    /// markers may reach half the wand length beyond it; default: the
    /// synthetic stage's `[-0.375, 0.375]^2 x [0, 0.75]`).
    pub volume: Aabb,
    /// Number of detections (spread over cameras and frames) whose two
    /// markers are reported in the wrong order (default 0).
    pub swapped: usize,
    /// Seed of positions, orientations, noise and swaps (default 1).
    pub seed: u64,
}

impl Default for WandMotion {
    fn default() -> Self {
        Self {
            frames: 600,
            length: 0.3,
            noise_px: 0.3,
            volume: Aabb::new([-0.375, -0.375, 0.0], [0.375, 0.375, 0.75]),
            swapped: 0,
            seed: 1,
        }
    }
}

/// Synthetic observations and their truth.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticWand {
    /// The detections, as a detector would hand them to the solver (frames
    /// `0..frames`, a detection only where both markers are in front of the
    /// camera and inside its image).
    pub observations: WandObservations,
    /// True world positions of marker 0 and marker 1, per frame.
    pub markers: Vec<[Point3; 2]>,
    /// `(camera, frame)` of every detection reported swapped.
    pub swapped: Vec<(usize, usize)>,
}

/// Wave a wand through `motion.volume` in front of `cameras` (the truth)
/// and detect it with noise.
pub fn synthesize_wand(cameras: &[Camera], motion: &WandMotion) -> SyntheticWand {
    let mut rng = Stream::new(stream_key(motion.seed, &[0x3A4D]));
    let half = 0.5 * motion.length;
    let (lo, hi) = (motion.volume.min, motion.volume.max);
    let markers: Vec<[Point3; 2]> = (0..motion.frames)
        .map(|_| {
            let mid = Point3::from(Vector3::from_fn(|i, _| rng.range(lo[i], hi[i])));
            let dir = rng.unit_vector();
            [mid + dir * half, mid - dir * half]
        })
        .collect();
    let mut detections: Vec<Vec<Option<WandDetection>>> = cameras
        .iter()
        .map(|cam| {
            markers
                .iter()
                .map(|m| {
                    let px = [cam.project(&m[0])?, cam.project(&m[1])?];
                    if !px.iter().all(|p| cam.in_image(p)) {
                        return None;
                    }
                    let mut d = WandDetection {
                        markers: [[0.0; 2]; 2],
                    };
                    for (slot, p) in px.iter().enumerate() {
                        d.markers[slot] = [
                            p.x + motion.noise_px * rng.gaussian(),
                            p.y + motion.noise_px * rng.gaussian(),
                        ];
                    }
                    Some(d)
                })
                .collect()
        })
        .collect();
    let present: Vec<(usize, usize)> = (0..cameras.len())
        .flat_map(|c| (0..motion.frames).map(move |k| (c, k)))
        .filter(|&(c, k)| detections[c][k].is_some())
        .collect();
    let mut swapped = Vec::new();
    if !present.is_empty() {
        let stride = (present.len() / motion.swapped.max(1)).max(1);
        for i in 0..motion.swapped.min(present.len()) {
            let offset = (rng.next_u64() % stride as u64) as usize;
            let (c, k) = present[(i * stride + offset).min(present.len() - 1)];
            if let Some(d) = detections[c][k].as_mut() {
                d.markers.swap(0, 1);
                swapped.push((c, k));
            }
        }
    }
    SyntheticWand {
        observations: WandObservations {
            cameras: cameras.iter().map(|c| c.name.clone()).collect(),
            image_sizes: cameras.iter().map(|c| (c.width, c.height)).collect(),
            frames: (0..motion.frames).collect(),
            detections,
            wand_length: motion.length,
        },
        markers,
        swapped,
    }
}

/// The prior a board calibration would leave before the wand: the
/// intrinsics of [`prior_cameras`] with a [`PriorError`] of relative focal
/// error `focal` (each camera's fx and fy scaled by `1 +- e`, `e` uniform in
/// `[focal / 2, focal]`) and principal points moved `principal_px` pixels,
/// the lens kept, and the pose unknown (identity), as the solver's
/// initialization must not lean on it.
pub fn unposed_prior(cameras: &[Camera], focal: f64, principal_px: f64, seed: u64) -> Vec<Camera> {
    let error = PriorError {
        focal,
        principal_px,
        rotation_deg: 0.0,
        translation: 0.0,
    };
    let mut prior = prior_cameras(cameras, &error, seed);
    for cam in &mut prior {
        cam.pose = RigidTransform::identity();
    }
    prior
}
