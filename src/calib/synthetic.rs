//! Synthetic wand observations with exact truth, for the solver's tests,
//! benchmark and accuracy example: a two-marker wand at random (but
//! deterministic) positions and orientations in a capture volume, projected
//! through known cameras with Gaussian pixel noise, plus the prior a board
//! calibration would leave (intrinsics perturbed by ~1% in focal length and
//! a few pixels in principal point by `source::synthetic::wand`'s
//! [`prior_cameras`], extrinsics unknown). This works at the
//! level of detections; rendered footage is `source::synthetic::wand`.
//! Beside the wand: a checkerboard moved through the volume
//! ([`synthesize_board`]), its corners seen by the cameras it faces.

use super::{MarkerKind, WandDetection, WandObservations};
use crate::geometry::{Aabb, Camera, Point3, RigidTransform, Vector3};
use crate::source::synthetic::render::noise::{Stream, stream_key};
use crate::source::synthetic::wand::{FLOOR_MARK_FRAMES, PriorError, floor_marks, prior_cameras};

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
    /// Two equal markers (Argus / easyWand style): every detection's
    /// marker order is drawn at random, per camera and per frame, and the
    /// observations say [`MarkerKind::Equal`] (default false: marker 0 is
    /// the larger and comes first).
    pub equal_markers: bool,
    /// A three-marker wand: the middle marker's distance from marker 0
    /// along the rod, session units (between 0 and `length`); it must be
    /// in the image too for a detection. Default `None`: two markers.
    pub middle: Option<f64>,
    /// Seed of positions, orientations, noise and swaps (default 1).
    pub seed: u64,
    /// Frames `FLOOR_MARK_FRAMES` (0, 1, 2) hold the wand at the floor
    /// marks of `source::synthetic::wand::floor_marks` (its centre at the
    /// origin, on +x, in the xy-plane of the world) instead of a random
    /// pose. Default false.
    pub floor_marks: bool,
}

impl Default for WandMotion {
    fn default() -> Self {
        Self {
            frames: 600,
            length: 0.3,
            noise_px: 0.3,
            volume: Aabb::new([-0.375, -0.375, 0.0], [0.375, 0.375, 0.75]),
            swapped: 0,
            equal_markers: false,
            middle: None,
            seed: 1,
            floor_marks: false,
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
    /// `(camera, frame)` of every detection reported swapped (with
    /// `equal_markers`, every detection drawn in the reverse order).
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
    let mut markers = markers;
    if motion.floor_marks {
        let marks = floor_marks(&motion.volume, motion.length);
        for (&f, mark) in FLOOR_MARK_FRAMES.iter().zip(&marks) {
            if let Some(m) = markers.get_mut(f) {
                *m = mark.markers;
            }
        }
    }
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
                    let middle = match motion.middle {
                        Some(s) => {
                            let x = m[0] + (m[1] - m[0]) * (s / motion.length);
                            Some(cam.project(&x).filter(|p| cam.in_image(p))?)
                        }
                        None => None,
                    };
                    let mut d = WandDetection::pair([[0.0; 2]; 2]);
                    for (slot, p) in px.iter().enumerate() {
                        d.markers[slot] = [
                            p.x + motion.noise_px * rng.gaussian(),
                            p.y + motion.noise_px * rng.gaussian(),
                        ];
                    }
                    d.middle = middle.map(|p| {
                        [
                            p.x + motion.noise_px * rng.gaussian(),
                            p.y + motion.noise_px * rng.gaussian(),
                        ]
                    });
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
    if motion.equal_markers {
        for &(c, k) in &present {
            if rng.next_u64() & 1 == 1
                && let Some(d) = detections[c][k].as_mut()
            {
                d.markers.swap(0, 1);
                swapped.push((c, k));
            }
        }
    } else if !present.is_empty() {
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
            middle: motion.middle,
            markers: if motion.equal_markers {
                MarkerKind::Equal
            } else {
                MarkerKind::Ordered
            },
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

/// How the synthetic checkerboard moves and is seen: its centre drawn
/// uniformly from `volume`, its front (the side its -z axis points to,
/// as OpenCV's board frame faces the camera) turned towards an azimuth
/// uniform over the full circle and an elevation uniform in
/// `elevation_deg`, its in-plane rotation uniform. A camera sees the board
/// when the front faces it at no more than `max_view_angle_deg` from the
/// board normal and every corner projects inside its image.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardMotion {
    /// Number of frames (default 200).
    pub frames: usize,
    /// The board (default 8x6 inner corners of 0.05, i.e. 35 x 25 cm).
    pub spec: crate::calib::board::BoardSpec,
    /// Standard deviation of the Gaussian noise added to each pixel
    /// coordinate of each corner, pixels (default 0.3).
    pub noise_px: f64,
    /// The volume the board's centre is drawn from (default the synthetic
    /// stage's volume shrunk by the board's half size:
    /// `[-0.2, 0.2]^2 x [0.15, 0.6]`).
    pub volume: Aabb,
    /// Elevation range of the board's front normal, degrees, `[low, high]`
    /// (default `[-30, 45]`: the stage's cameras sit from 0.4 m to 2 m).
    pub elevation_deg: [f64; 2],
    /// Views seen more obliquely than this are dropped, degrees (default
    /// 70: corner detectors fail at grazing angles).
    pub max_view_angle_deg: f64,
    /// Seed of poses and noise (default 1).
    pub seed: u64,
    /// Frame 0 shows the board lying on the floor at
    /// `source::synthetic::checkerboard::floor_board_pose` (first corner
    /// at the origin, columns along +x, printed face up) instead of a
    /// random pose. Default false.
    pub floor_board: bool,
}

impl Default for BoardMotion {
    fn default() -> Self {
        Self {
            frames: 200,
            spec: crate::calib::board::BoardSpec {
                cols: 8,
                rows: 6,
                square: 0.05,
            },
            noise_px: 0.3,
            volume: Aabb::new([-0.2, -0.2, 0.15], [0.2, 0.2, 0.6]),
            elevation_deg: [-30.0, 45.0],
            max_view_angle_deg: 70.0,
            seed: 1,
            floor_board: false,
        }
    }
}

/// Synthetic board views and their truth.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticBoard {
    /// The views, as a corner detector would hand them to the solver
    /// (frames `0..frames`, a view only where the whole board is seen).
    pub observations: crate::calib::board::BoardObservations,
    /// True board-to-world pose per frame.
    pub poses: Vec<RigidTransform>,
}

/// Move a checkerboard through `motion.volume` in front of `cameras` (the
/// truth) and detect its corners with noise.
pub fn synthesize_board(cameras: &[Camera], motion: &BoardMotion) -> SyntheticBoard {
    use crate::calib::board::{BoardObservations, BoardView};
    use crate::geometry::Point2;
    use nalgebra::{Matrix3, Rotation3};
    let mut rng = Stream::new(stream_key(motion.seed, &[0xB0A7D]));
    let spec = &motion.spec;
    let object = spec.object_points();
    let half = Vector3::new(
        0.5 * (spec.cols - 1) as f64 * spec.square,
        0.5 * (spec.rows - 1) as f64 * spec.square,
        0.0,
    );
    let (lo, hi) = (motion.volume.min, motion.volume.max);
    let [e0, e1] = motion.elevation_deg.map(f64::to_radians);
    let poses: Vec<RigidTransform> = (0..motion.frames)
        .map(|_| {
            let centre = Vector3::from_fn(|i, _| rng.range(lo[i], hi[i]));
            let azimuth = rng.range(0.0, std::f64::consts::TAU);
            let elevation = rng.range(e0, e1);
            let spin = rng.range(0.0, std::f64::consts::TAU);
            // The front faces `front`; the board's z axis points away.
            let front = Vector3::new(
                elevation.cos() * azimuth.cos(),
                elevation.cos() * azimuth.sin(),
                elevation.sin(),
            );
            let z = -front;
            let (e1, e2) = crate::geometry::basis::perpendicular_pair(&z);
            let x = e1 * spin.cos() + e2 * spin.sin();
            let y = z.cross(&x);
            let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
            RigidTransform::new(r, centre - r * half)
        })
        .collect();
    let mut poses = poses;
    if motion.floor_board && !poses.is_empty() {
        poses[0] = crate::source::synthetic::checkerboard::floor_board_pose();
    }
    let cos_max = motion.max_view_angle_deg.to_radians().cos();
    let views: Vec<Vec<BoardView>> = cameras
        .iter()
        .map(|cam| {
            poses
                .iter()
                .enumerate()
                .filter_map(|(frame, pose)| {
                    let centre = pose.apply(&Point3::from(half));
                    let normal_front = -(pose.rotation * Vector3::z());
                    let to_cam = (cam.centre() - centre).normalize();
                    if normal_front.dot(&to_cam) < cos_max {
                        return None;
                    }
                    let px: Vec<Point2> = object
                        .iter()
                        .map(|x| cam.project(&pose.apply(x)).filter(|p| cam.in_image(p)))
                        .collect::<Option<_>>()?;
                    Some(BoardView {
                        frame,
                        corners: px
                            .iter()
                            .map(|p| {
                                Point2::new(
                                    p.x + motion.noise_px * rng.gaussian(),
                                    p.y + motion.noise_px * rng.gaussian(),
                                )
                            })
                            .collect(),
                    })
                })
                .collect()
        })
        .collect();
    SyntheticBoard {
        observations: BoardObservations {
            cameras: cameras.iter().map(|c| c.name.clone()).collect(),
            image_sizes: cameras.iter().map(|c| (c.width, c.height)).collect(),
            views,
        },
        poses,
    }
}
