//! How the synthetic checkerboard moves: the board poses a calibration
//! engineer takes (Zhang 2000, "A flexible new technique for camera
//! calibration", section 5: the focal length is fixed by views tilted
//! away from fronto-parallel; Bouguet's and OpenCV's calibration guides:
//! fill the whole image, vary distance and tilt).
//!
//! Two kinds of frame, interleaved ([`SHARED_EVERY`]):
//!
//! - **Close-ups**, for the intrinsics: the board held in front of one
//!   camera at a time (the cameras in turn, so any run of frames serves
//!   every camera alike), its inner-corner grid spanning 18 to 45% of the
//!   image width (a range of distances), centred at a point of a
//!   low-discrepancy sequence over the image so that a camera's close-ups
//!   cover the whole image, the printed face turned 20 to 50 degrees away
//!   from the camera about an axis spread over all directions, and rolled
//!   up to 30 degrees. The squares lie inside the image with a strip of
//!   the light border (the rest of the border may leave the image, as it
//!   does when a board is held close to a lens); the camera's neighbours
//!   on the ring see many close-ups too.
//! - **Shared views**, for the extrinsics: the board's centre swings over
//!   most of the capture volume on a smooth Lissajous path, its face turning
//!   twice around the vertical over the sequence so that cameras on all
//!   sides see the same board pose (the pose graph's links).

use super::CheckerboardConfig;
use crate::geometry::{Aabb, Camera, Point2, Point3, RigidTransform, Vector3};
use crate::source::synthetic::render::noise::{Stream, stream_key};
use nalgebra::{Rotation3, Unit};

/// One frame in this many is a shared view in the volume; the others are
/// close-ups (default: every third frame shared).
pub const SHARED_EVERY: usize = 3;

/// How far the shared views' board centre swings from the volume's centre,
/// as a fraction of the volume's half side per axis.
const SWING: f64 = 0.8;
/// Width of the inner-corner grid in a close-up, as a fraction of the
/// image width: nearest and farthest.
const CLOSE_UP_SPAN: (f64, f64) = (0.18, 0.45);
/// Angle between a close-up's face normal and the direction to its camera,
/// degrees.
const CLOSE_UP_TILT_DEG: (f64, f64) = (20.0, 50.0);
/// Largest roll of a close-up about its normal, degrees.
const CLOSE_UP_ROLL_DEG: f64 = 30.0;
/// Width of the light border around the squares a close-up keeps inside
/// the image, in squares (the rest of the border may leave it).
const CLOSE_UP_QUIET_ZONE: f64 = 0.35;
/// Pixels every point of a close-up's kept outline stays from the image
/// border.
const CLOSE_UP_BORDER_PX: f64 = 4.0;
/// Draws per close-up before it gives up and becomes a shared view.
const CLOSE_UP_TRIES: usize = 64;

/// Which kind of pose frame `i` holds (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoardShot {
    /// A shared view in the capture volume.
    Shared,
    /// A close-up in front of the camera of this index (into the cameras
    /// given to [`board_motion`]), and which of its close-ups it is
    /// (0, 1, ...).
    CloseUp {
        /// The camera's index.
        camera: usize,
        /// The close-up's number among that camera's.
        pass: usize,
    },
}

/// The kind of pose of frame `i` with `cameras` cameras: every
/// [`SHARED_EVERY`]th frame (from frame 0) is shared, the others are
/// close-ups for the cameras in turn. No cameras: all shared.
pub fn board_shot(i: usize, cameras: usize) -> BoardShot {
    if cameras == 0 || i.is_multiple_of(SHARED_EVERY) {
        return BoardShot::Shared;
    }
    // Close-ups before frame i.
    let j = i - i / SHARED_EVERY - 1;
    BoardShot::CloseUp {
        camera: j % cameras,
        pass: j / cameras,
    }
}

/// The board moved through the stage over `frames` frames, as
/// board-to-world transforms (`x_world = R x_board + t`), deterministic
/// from `seed`: close-ups in front of each of `cameras` in turn,
/// interleaved with shared views over `volume` (see the module
/// documentation). A close-up that cannot fit a camera's image (a board
/// too large for it) falls back to the shared view of its frame.
pub fn board_motion(
    config: &CheckerboardConfig,
    cameras: &[Camera],
    volume: &Aabb,
    frames: usize,
    seed: u64,
) -> Vec<RigidTransform> {
    let shared = SharedPath::new(volume, seed);
    (0..frames)
        .map(|i| {
            let u = i as f64 / frames.max(1) as f64;
            match board_shot(i, cameras.len()) {
                BoardShot::Shared => shared.pose(config, u),
                BoardShot::CloseUp { camera, pass } => {
                    close_up(config, &cameras[camera], camera, pass, seed)
                        .unwrap_or_else(|| shared.pose(config, u))
                }
            }
        })
        .collect()
}

/// The shared views' path: frequencies and phases from the seed.
struct SharedPath {
    centre: Point3,
    half: [f64; 3],
    freq: [f64; 3],
    phase: [f64; 3],
    azimuth0: f64,
    elevation_phase: f64,
    roll_phase: f64,
}

impl SharedPath {
    fn new(volume: &Aabb, seed: u64) -> Self {
        let mut rng = Stream::new(stream_key(seed, &[0xB0A2D]));
        let tau = std::f64::consts::TAU;
        let mut freq = [3.0, 4.0, 5.0];
        for f in &mut freq {
            *f *= 1.0 + 0.1 * rng.unit();
        }
        let phase = [
            rng.range(0.0, tau),
            rng.range(0.0, tau),
            rng.range(0.0, tau),
        ];
        let size = volume.size();
        Self {
            centre: volume.centre(),
            half: [0.5 * size[0], 0.5 * size[1], 0.5 * size[2]],
            freq,
            phase,
            azimuth0: rng.range(0.0, tau),
            elevation_phase: rng.range(0.0, tau),
            roll_phase: rng.range(0.0, tau),
        }
    }

    /// The pose at sequence fraction `u` in `[0, 1)`: the grid centre on a
    /// Lissajous path (3 to 5.5 cycles per axis), the face's normal turning
    /// twice around the vertical, its elevation between about -5 and +45
    /// degrees, rolled by up to 35 degrees.
    fn pose(&self, config: &CheckerboardConfig, u: f64) -> RigidTransform {
        let tau = std::f64::consts::TAU;
        let mut c = self.centre;
        for k in 0..3 {
            c[k] += SWING * self.half[k] * (tau * self.freq[k] * u + self.phase[k]).sin();
        }
        let azimuth = self.azimuth0 + tau * 2.0 * u;
        let elevation = (20.0 + 25.0 * (tau * 3.5 * u + self.elevation_phase).sin()).to_radians();
        let roll = (35.0 * (tau * 4.5 * u + self.roll_phase).sin()).to_radians();
        let normal = Vector3::new(
            elevation.cos() * azimuth.cos(),
            elevation.cos() * azimuth.sin(),
            elevation.sin(),
        );
        let x0 = Vector3::z().cross(&-normal).normalize();
        facing_pose(config, &c, &normal, &x0, roll)
    }
}

/// The board pose whose printed face looks along `normal` (unit) with its
/// grid centre at `centre`, its x axis along `x_hint` (made perpendicular
/// to the normal) turned by `roll` radians about the normal.
fn facing_pose(
    config: &CheckerboardConfig,
    centre: &Point3,
    normal: &Vector3,
    x_hint: &Vector3,
    roll: f64,
) -> RigidTransform {
    // The printed face looks along `normal`; board z points away.
    let z = -normal;
    let x0 = (x_hint - z * z.dot(x_hint)).normalize();
    let y0 = z.cross(&x0);
    let (s, co) = roll.sin_cos();
    let x = x0 * co + y0 * s;
    let y = z.cross(&x);
    let rotation = Rotation3::from_basis_unchecked(&[x, y, z]);
    let translation = centre.coords - rotation * config.centre().coords;
    RigidTransform::new(rotation, translation)
}

/// A point of the R2 low-discrepancy sequence (Roberts 2018) in the unit
/// square: close-up `pass` of camera `camera`, offset per camera so
/// neighbours' first close-ups differ.
fn r2_point(pass: usize, camera: usize) -> (f64, f64) {
    const A1: f64 = 0.754_877_666_246_692_7;
    const A2: f64 = 0.569_840_290_998_053_3;
    let n = pass as f64 + 0.5 + 0.37 * camera as f64;
    ((0.5 + A1 * n).fract(), (0.5 + A2 * n).fract())
}

/// `t` in `[0, 1]` moved towards 0 and 1: `(1 - cos(pi t)) / 2`.
fn edgeward(t: f64) -> f64 {
    0.5 * (1.0 - (std::f64::consts::PI * t).cos())
}

/// Close-up `pass` of camera `cam` (index `index`): `None` when no draw
/// fits the board inside the image.
fn close_up(
    config: &CheckerboardConfig,
    cam: &Camera,
    index: usize,
    pass: usize,
    seed: u64,
) -> Option<RigidTransform> {
    let mut rng = Stream::new(stream_key(seed, &[0xC105E, index as u64, pass as u64]));
    let (w, h) = (cam.width as f64, cam.height as f64);
    let grid_width = (config.spec.cols - 1) as f64 * config.spec.square;
    let (u0, v0) = r2_point(pass, index);
    let camera_x = cam.pose.rotation.inverse() * Vector3::x();
    // What must stay in the image: the squares and a strip of the light
    // border around them (the quiet zone a detector needs), with the
    // edges' midpoints (distortion bends them), board frame.
    let sq = config.spec.square;
    let margin = config.margin.min(CLOSE_UP_QUIET_ZONE) * sq;
    let (x0, y0) = (-margin - sq, -margin - sq);
    let (bw, bh) = (
        (config.spec.cols + 1) as f64 * sq + 2.0 * margin,
        (config.spec.rows + 1) as f64 * sq + 2.0 * margin,
    );
    let outline: Vec<Point3> = (0..=4)
        .flat_map(|a| {
            let fa = a as f64 / 4.0;
            [
                Point3::new(x0 + fa * bw, y0, 0.0),
                Point3::new(x0 + fa * bw, y0 + bh, 0.0),
                Point3::new(x0, y0 + fa * bh, 0.0),
                Point3::new(x0 + bw, y0 + fa * bh, 0.0),
            ]
        })
        .collect();
    let inside = |pose: &RigidTransform| -> Option<(f64, f64, f64, f64)> {
        let mut bbox = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for p in &outline {
            let px = cam.project(&pose.apply(p))?;
            bbox = (
                bbox.0.min(px.x),
                bbox.1.min(px.y),
                bbox.2.max(px.x),
                bbox.3.max(px.y),
            );
        }
        Some(bbox)
    };
    let fits = |b: (f64, f64, f64, f64)| {
        b.0 >= CLOSE_UP_BORDER_PX
            && b.1 >= CLOSE_UP_BORDER_PX
            && b.2 <= w - 1.0 - CLOSE_UP_BORDER_PX
            && b.3 <= h - 1.0 - CLOSE_UP_BORDER_PX
    };
    // The pose with the grid centre seen at pixel `target`.
    let place = |target: Point2, span: f64, tilt: f64, phi: f64, roll: f64| {
        let depth = cam.fx() * grid_width / (span * w);
        let ray = cam.unproject(&target);
        let centre = ray.at(depth);
        let to_camera = -ray.direction.into_inner();
        let a = to_camera.cross(&camera_x).normalize();
        let b = to_camera.cross(&a);
        let axis = Unit::new_normalize(a * phi.cos() + b * phi.sin());
        let normal = Rotation3::from_axis_angle(&axis, tilt) * to_camera;
        facing_pose(config, &centre, &normal, &camera_x, roll)
    };
    let middle = Point2::new(0.5 * (w - 1.0), 0.5 * (h - 1.0));
    for attempt in 0..CLOSE_UP_TRIES {
        // Later attempts: smaller boards, new positions.
        let shrink = 0.97f64.powi(attempt as i32);
        let span = rng.range(CLOSE_UP_SPAN.0, CLOSE_UP_SPAN.1) * shrink;
        let tilt = rng
            .range(CLOSE_UP_TILT_DEG.0, CLOSE_UP_TILT_DEG.1)
            .to_radians();
        let phi = rng.range(0.0, std::f64::consts::TAU);
        let roll = rng
            .range(-CLOSE_UP_ROLL_DEG, CLOSE_UP_ROLL_DEG)
            .to_radians();
        let (u, v) = if attempt == 0 {
            (u0, v0)
        } else {
            (rng.unit(), rng.unit())
        };
        // The board's extent about its centre, seen at the image centre,
        // places the centre where the whole board stays in the image.
        let Some(b) = inside(&place(middle, span, tilt, phi, roll)) else {
            continue;
        };
        let lo = Point2::new(
            middle.x - b.0 + CLOSE_UP_BORDER_PX,
            middle.y - b.1 + CLOSE_UP_BORDER_PX,
        );
        let hi = Point2::new(
            w - 1.0 - CLOSE_UP_BORDER_PX - (b.2 - middle.x),
            h - 1.0 - CLOSE_UP_BORDER_PX - (b.3 - middle.y),
        );
        if lo.x > hi.x || lo.y > hi.y {
            continue;
        }
        // Denser towards the image borders, where the corners are hardest
        // to reach (the arcsine law of a uniform angle).
        let (u, v) = (edgeward(u), edgeward(v));
        let target = Point2::new(lo.x + u * (hi.x - lo.x), lo.y + v * (hi.y - lo.y));
        // Perspective and distortion grow the board away from the centre:
        // pull it back towards the centre until it fits.
        for k in 0..12 {
            let pull = 0.9f64.powi(k);
            let at = middle + (target - middle) * pull;
            let pose = place(at, span, tilt, phi, roll);
            if inside(&pose).is_some_and(fits) {
                return Some(pose);
            }
        }
    }
    None
}
