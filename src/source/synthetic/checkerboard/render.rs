//! The checkerboard renderer: analytic, antialiased images of a printed
//! board through the distorted stage cameras (see the parent module).
//!
//! Per camera, the world direction of the ray through every pixel centre
//! (OpenCV convention, [`Camera::unproject`]) and the stage's static
//! background are computed once. Per frame, each ray is intersected with
//! the board plane, giving board coordinates in squares `(U, V)` (the
//! squares' outer edge at 0, so inner corner `(c, r)` is at `(c + 1, r +
//! 1)`); the pixel's footprint `(wU, wV)` is the sum of the absolute
//! differences to the neighbouring pixels' intersections along x and y
//! (central where both exist). The dark fraction of the footprint is the
//! box-filtered checker, `(1 + G(U) G(V)) / 2` with `G` the box filter of
//! the +-1 square wave (exact for an axis-aligned box: the square wave's
//! integral is a triangle wave), times the box-filtered extent of the
//! squares; the board's outline is box-filtered the same way and blends
//! the board over the background. The board is lit by a constant ambient
//! term plus a small diffuse term of the stage light; its back is a plain
//! grey panel. Then the stage's sensor noise (independent per camera,
//! frame and pixel) is added.

use super::CheckerboardConfig;
use crate::geometry::{Camera, Point2, RigidTransform, Vector3};
use crate::source::synthetic::render::background::static_background;
use crate::source::synthetic::render::noise::{add_row_noise, stream_key};
use crate::source::synthetic::render::shade::light_direction;
use image::RgbImage;
use rayon::prelude::*;

/// Stream label of the board footage's sensor noise.
const BOARD_NOISE_STREAM: u64 = 0xB0A2F;
/// Share of the board's brightness that is ambient (the rest is diffuse).
const AMBIENT: f64 = 0.8;

/// What is precomputed for one camera.
struct View {
    width: usize,
    height: usize,
    /// Camera centre, world.
    origin: [f64; 3],
    /// World unit direction of the ray through each pixel centre.
    directions: Vec<[f32; 3]>,
    /// Noise-free background, interleaved RGB.
    background: Vec<u8>,
}

/// The renderer of one board on one stage. Build it once; rendering
/// borrows it immutably and may run from many threads.
pub struct BoardRenderer {
    cameras: Vec<Camera>,
    board: CheckerboardConfig,
    seed: u64,
    views: Vec<View>,
}

impl std::fmt::Debug for BoardRenderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BoardRenderer")
            .field("cameras", &self.cameras.len())
            .field("board", &self.board)
            .field("seed", &self.seed)
            .finish_non_exhaustive()
    }
}

/// The integral of the +-1 square wave `g(x) = +1` where `floor(x)` is
/// even, `-1` where odd, from 0 to `x`: a triangle wave between 0 and 1.
fn square_wave_integral(x: f64) -> f64 {
    1.0 - (x.rem_euclid(2.0) - 1.0).abs()
}

/// The mean of the square wave over `[x - w/2, x + w/2]`.
fn filtered_square_wave(x: f64, w: f64) -> f64 {
    if w < 1e-6 {
        return if (x.floor() as i64).rem_euclid(2) == 0 {
            1.0
        } else {
            -1.0
        };
    }
    (square_wave_integral(x + 0.5 * w) - square_wave_integral(x - 0.5 * w)) / w
}

/// The fraction of `[x - w/2, x + w/2]` inside `[lo, hi]`.
fn filtered_interval(x: f64, w: f64, lo: f64, hi: f64) -> f64 {
    if w < 1e-6 {
        return if x >= lo && x < hi { 1.0 } else { 0.0 };
    }
    let overlap = (x + 0.5 * w).min(hi) - (x - 0.5 * w).max(lo);
    (overlap / w).clamp(0.0, 1.0)
}

impl BoardRenderer {
    /// Prepare `board` seen by `cameras`. `seed` fixes the backgrounds and,
    /// with each frame index, the sensor noise.
    pub fn new(cameras: Vec<Camera>, board: CheckerboardConfig, seed: u64) -> Self {
        let views = cameras
            .par_iter()
            .enumerate()
            .map(|(i, cam)| {
                let (w, h) = (cam.width as usize, cam.height as usize);
                let mut directions = vec![[0f32; 3]; w * h];
                directions
                    .par_chunks_mut(w.max(1))
                    .enumerate()
                    .for_each(|(y, row)| {
                        for (x, d) in row.iter_mut().enumerate() {
                            let v = cam
                                .unproject(&Point2::new(x as f64, y as f64))
                                .direction
                                .into_inner();
                            *d = [v.x as f32, v.y as f32, v.z as f32];
                        }
                    });
                let c = cam.centre();
                View {
                    width: w,
                    height: h,
                    origin: [c.x, c.y, c.z],
                    directions,
                    background: static_background(cam.width, cam.height, seed, i),
                }
            })
            .collect();
        Self {
            cameras,
            board,
            seed,
            views,
        }
    }

    /// The cameras, in rendering order.
    pub fn cameras(&self) -> &[Camera] {
        &self.cameras
    }

    /// Camera `camera`'s image of the board at `pose` (board to world),
    /// with the sensor noise of frame `frame`.
    ///
    /// # Panics
    /// When `camera >= self.cameras().len()`, like slice indexing.
    pub fn render(&self, camera: usize, pose: &RigidTransform, frame: usize) -> RgbImage {
        let view = &self.views[camera];
        let (w, h) = (view.width, view.height);
        let board = &self.board;
        // Ray origin and directions in the board frame (squares as units).
        let to_board = pose.inverse();
        let rt = to_board.rotation;
        let o = to_board.apply(&nalgebra::Point3::from(view.origin));
        let inv_sq = 1.0 / board.spec.square;
        // Board coordinates (U, V) of every pixel's plane hit; NaN where the
        // ray misses the plane; the sign of the ray's board z tells the face.
        let mut hits = vec![[f64::NAN; 2]; w * h];
        let mut front = vec![false; w * h];
        hits.par_chunks_mut(w.max(1))
            .zip(front.par_chunks_mut(w.max(1)))
            .enumerate()
            .for_each(|(y, (row, face))| {
                for x in 0..w {
                    let d = view.directions[y * w + x];
                    let d = rt * Vector3::new(d[0] as f64, d[1] as f64, d[2] as f64);
                    if d.z.abs() < 1e-12 {
                        continue;
                    }
                    let s = -o.z / d.z;
                    if s <= 0.0 {
                        continue;
                    }
                    row[x] = [
                        (o.x + s * d.x) * inv_sq + 1.0,
                        (o.y + s * d.y) * inv_sq + 1.0,
                    ];
                    face[x] = d.z > 0.0;
                }
            });
        // Shading of the two faces: the printed face looks along -z_board.
        let normal = pose.apply_vector(&-Vector3::z());
        let light = light_direction();
        let shade_front = AMBIENT + (1.0 - AMBIENT) * normal.dot(&light).max(0.0);
        let shade_back = AMBIENT + (1.0 - AMBIENT) * (-normal.dot(&light)).max(0.0);
        let (cols, rows) = ((board.spec.cols + 1) as f64, (board.spec.rows + 1) as f64);
        let m = board.margin;
        let key = stream_key(
            self.seed,
            &[BOARD_NOISE_STREAM, camera as u64, frame as u64],
        );
        let mut pixels = vec![0u8; w * h * 3];
        pixels
            .par_chunks_mut(3 * w.max(1))
            .enumerate()
            .for_each(|(y, out)| {
                let bg = &view.background[y * w * 3..(y + 1) * w * 3];
                let mut clean = bg.to_vec();
                for x in 0..w {
                    let p = hits[y * w + x];
                    if p[0].is_nan() {
                        continue;
                    }
                    let at = |xx: usize, yy: usize| hits[yy * w + xx];
                    let diff = |a: [f64; 2], b: [f64; 2], n: f64| {
                        if a[0].is_nan() || b[0].is_nan() {
                            None
                        } else {
                            Some([(a[0] - b[0]) / n, (a[1] - b[1]) / n])
                        }
                    };
                    let along = |prev: Option<[f64; 2]>, next: Option<[f64; 2]>| {
                        match (prev, next) {
                            (Some(a), Some(b)) => diff(b, a, 2.0),
                            (Some(a), None) => diff(p, a, 1.0),
                            (None, Some(b)) => diff(b, p, 1.0),
                            (None, None) => None,
                        }
                        .unwrap_or([0.0, 0.0])
                    };
                    let dx = along(
                        (x > 0).then(|| at(x - 1, y)),
                        (x + 1 < w).then(|| at(x + 1, y)),
                    );
                    let dy = along(
                        (y > 0).then(|| at(x, y - 1)),
                        (y + 1 < h).then(|| at(x, y + 1)),
                    );
                    let wu = dx[0].abs() + dy[0].abs();
                    let wv = dx[1].abs() + dy[1].abs();
                    let (u, v) = (p[0], p[1]);
                    let cover = filtered_interval(u, wu, -m, cols + m)
                        * filtered_interval(v, wv, -m, rows + m);
                    if cover <= 0.0 {
                        continue;
                    }
                    let value = if front[y * w + x] {
                        let dark = 0.5
                            * (1.0 + filtered_square_wave(u, wu) * filtered_square_wave(v, wv))
                            * filtered_interval(u, wu, 0.0, cols)
                            * filtered_interval(v, wv, 0.0, rows);
                        shade_front
                            * (board.light as f64 - (board.light as f64 - board.dark as f64) * dark)
                    } else {
                        shade_back * board.back as f64
                    };
                    for c in 0..3 {
                        let b = bg[3 * x + c] as f64;
                        clean[3 * x + c] =
                            (b + cover * (value - b)).round().clamp(0.0, 255.0) as u8;
                    }
                }
                add_row_noise(key, y as u64, &clean, out);
            });
        RgbImage::from_raw(w as u32, h as u32, pixels)
            .expect("image buffer has width * height * 3 bytes")
    }

    /// Every camera's image of the board at `pose` for session frame
    /// `frame`, in camera order, rendered in parallel.
    pub fn render_frame_set(&self, pose: &RigidTransform, frame: usize) -> Vec<RgbImage> {
        (0..self.cameras.len())
            .into_par_iter()
            .map(|c| self.render(c, pose, frame))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_filtered_square_wave_averages_the_wave() {
        // A footprint inside one square sees its colour.
        assert!((filtered_square_wave(0.5, 0.2) - 1.0).abs() < 1e-12);
        assert!((filtered_square_wave(1.5, 0.2) + 1.0).abs() < 1e-12);
        // Centred on an edge, half of each.
        assert!(filtered_square_wave(1.0, 0.5).abs() < 1e-12);
        // A quarter over the edge: 3/4 - 1/4.
        assert!((filtered_square_wave(0.875, 0.5) - 0.5).abs() < 1e-12);
        // Negative coordinates continue the pattern.
        assert!((filtered_square_wave(-0.5, 0.2) + 1.0).abs() < 1e-12);
        assert!((filtered_interval(0.0, 1.0, 0.0, 5.0) - 0.5).abs() < 1e-12);
        assert_eq!(filtered_interval(-2.0, 1.0, 0.0, 5.0), 0.0);
    }
}
