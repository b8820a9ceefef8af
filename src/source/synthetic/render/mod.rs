//! The synthetic renderer: ray casting tapered-capsule creatures through
//! the distorted camera model (the same [`Camera`] the rest of vocap uses)
//! over a cluttered, noisy background (DESIGN.md, the synthetic stage).
//!
//! Each pixel's colour comes from the ray through its centre (OpenCV
//! convention, [`Camera::unproject`]): the nearest bone it hits,
//! Lambert-shaded, or else the camera's static background; then every
//! pixel gets independent sensor noise of at most [`NOISE_AMPLITUDE`]
//! levels per channel. Body colours are kept at least [`MIN_CONTRAST`]
//! away from the background behind them (see [`shade`]), so thresholding
//! the difference to the clean plate at 20/255 (thesis 4.2) recovers the
//! silhouettes exactly.
//!
//! Speed: per camera, the world ray direction of every pixel (f32) and the
//! normalized-coordinate bounds of every 8x8 tile are computed once in
//! [`Renderer::new`]. Per frame, each bone's bounding sphere is projected
//! to a normalized rectangle, each tile tests only the bones whose
//! rectangle overlaps it, and tiles without candidates just copy the
//! background; noise is a counter-based hash of (seed, camera, frame,
//! pixel); rows of tiles (and cameras) run in parallel with rayon.

pub mod background;
pub mod noise;
pub mod shade;
#[cfg(test)]
mod tests;

pub use background::{BACKGROUND_MAX, BACKGROUND_MIN};
pub use shade::MIN_CONTRAST;

use super::Bone;
use crate::geometry::ray_capsule::CapsuleFromOrigin;
use crate::geometry::{Camera, Point2, Point3, Vector3};
use image::{GrayImage, RgbImage};
use nalgebra::Rotation3;
use rayon::prelude::*;

/// Largest per-channel sensor noise, 8-bit levels: every rendered channel
/// value is its noise-free value plus an independent draw from
/// [`noise::NOISE_LEVELS`], within `[-NOISE_AMPLITUDE, NOISE_AMPLITUDE]`.
pub use noise::NOISE_AMPLITUDE;

// The noisy background never clamps, so a pixel's noise can be recovered
// as (noisy - clean) when a body is drawn over it.
const _: () = assert!(
    BACKGROUND_MIN as i16 >= NOISE_AMPLITUDE && BACKGROUND_MAX as i16 + NOISE_AMPLITUDE <= 255
);

/// Side of the square tiles used for culling, pixels.
const TILE: usize = 8;

/// Stream labels keeping frame noise and clean-plate noise independent.
const FRAME_STREAM: u64 = 0xF4A3E;
const PLATE_STREAM: u64 = 0x91A7E;

/// What is precomputed for one camera.
struct View {
    width: usize,
    height: usize,
    /// Camera centre (world): the origin of every ray.
    origin: Point3,
    /// World-to-camera rotation.
    rotation: Rotation3<f64>,
    /// World unit direction of the ray through each pixel centre, row major.
    directions: Vec<[f32; 3]>,
    /// Per tile (row major, `tiles_x` per row): bounds
    /// `[x_min, x_max, y_min, y_max]` of the normalized undistorted
    /// coordinates `(x/z, y/z)` of the tile's pixel rays.
    tile_bounds: Vec<[f64; 4]>,
    tiles_x: usize,
    /// Union of the tile bounds of each row of tiles (a band).
    band_bounds: Vec<[f64; 4]>,
    /// Noise-free background, interleaved RGB, row major.
    background: Vec<u8>,
}

impl View {
    fn new(camera: &Camera, seed: u64, index: usize) -> Self {
        let (w, h) = (camera.width as usize, camera.height as usize);
        let rotation = camera.pose.rotation;
        let mut directions = vec![[0f32; 3]; w * h];
        directions
            .par_chunks_mut(w.max(1))
            .enumerate()
            .for_each(|(y, row)| {
                for (x, d) in row.iter_mut().enumerate() {
                    let ray = camera.unproject(&Point2::new(x as f64, y as f64));
                    let v = ray.direction.into_inner();
                    *d = [v.x as f32, v.y as f32, v.z as f32];
                }
            });
        let tiles_x = w.div_ceil(TILE);
        let tiles_y = h.div_ceil(TILE);
        let mut tile_bounds = vec![
            [
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY
            ];
            tiles_x * tiles_y
        ];
        // Bounds from the f32 directions the renderer actually uses, so the
        // culling is conservative for exactly those rays.
        for y in 0..h {
            for x in 0..w {
                let d = directions[y * w + x];
                let c = rotation * Vector3::new(d[0] as f64, d[1] as f64, d[2] as f64);
                let (nx, ny) = (c.x / c.z, c.y / c.z);
                let b = &mut tile_bounds[(y / TILE) * tiles_x + x / TILE];
                b[0] = b[0].min(nx);
                b[1] = b[1].max(nx);
                b[2] = b[2].min(ny);
                b[3] = b[3].max(ny);
            }
        }
        let band_bounds = tile_bounds
            .chunks(tiles_x.max(1))
            .map(|row| {
                row.iter().fold(
                    [
                        f64::INFINITY,
                        f64::NEG_INFINITY,
                        f64::INFINITY,
                        f64::NEG_INFINITY,
                    ],
                    |u, b| {
                        [
                            u[0].min(b[0]),
                            u[1].max(b[1]),
                            u[2].min(b[2]),
                            u[3].max(b[3]),
                        ]
                    },
                )
            })
            .collect();
        Self {
            width: w,
            height: h,
            origin: camera.centre(),
            rotation,
            directions,
            tile_bounds,
            tiles_x,
            band_bounds,
            background: background::static_background(camera.width, camera.height, seed, index),
        }
    }
}

/// A bone prepared for one camera and one frame.
struct Prepared {
    caster: CapsuleFromOrigin,
    /// Normalized-coordinate rectangle `[x_min, x_max, y_min, y_max]`
    /// containing the image of the bone's bounding sphere.
    rect: [f64; 4],
    /// Lower bound of the distance from the camera to any point of the
    /// bone (its bounding sphere's near side).
    near: f64,
    /// Index of the bone in the caller's slice, plus one.
    label: u32,
    colour: [u8; 3],
}

impl Prepared {
    /// `None` when the bone cannot appear in this camera.
    fn new(bone: &Bone, label: u32, view: &View) -> Option<Self> {
        let (centre, radius) = bone.capsule.bounding_sphere();
        let c = view.rotation * (centre - view.origin);
        let rect = if c.z > radius * (1.0 + 1e-9) + 1e-12 {
            // Exact extent of the sphere's image: the tangent planes
            // through the camera's y (then x) axis.
            let span = |u: f64| {
                let den = c.z * c.z - radius * radius;
                let root = radius * (u * u + den).sqrt();
                ((u * c.z - root) / den, (u * c.z + root) / den)
            };
            let (x0, x1) = span(c.x);
            let (y0, y1) = span(c.y);
            let eps = 1e-9;
            [x0 - eps, x1 + eps, y0 - eps, y1 + eps]
        } else if c.z + radius <= 0.0 {
            return None;
        } else {
            // The sphere straddles the camera plane: anywhere.
            [
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
            ]
        };
        Some(Self {
            caster: CapsuleFromOrigin::new(&bone.capsule, &view.origin),
            rect,
            near: (c.norm() - radius).max(0.0),
            label,
            colour: bone.colour,
        })
    }

    #[inline]
    fn overlaps(&self, tile: &[f64; 4]) -> bool {
        self.rect[0] <= tile[1]
            && tile[0] <= self.rect[1]
            && self.rect[2] <= tile[3]
            && tile[2] <= self.rect[3]
    }
}

/// True when a bone can be rendered: finite axis ends and non-negative,
/// finite radii.
fn renderable(bone: &Bone) -> bool {
    let c = &bone.capsule;
    c.a.iter().chain(c.b.iter()).all(|v| v.is_finite())
        && c.radius_a.is_finite()
        && c.radius_b.is_finite()
        && c.radius_a >= 0.0
        && c.radius_b >= 0.0
}

/// The renderer of one stage: the cameras and everything about them that
/// does not change between frames (ray tables, culling tiles, static
/// backgrounds). Build it once; rendering borrows it immutably and may run
/// from many threads.
pub struct Renderer {
    cameras: Vec<Camera>,
    seed: u64,
    views: Vec<View>,
    /// Draw bodies in their base colour, unshaded (see
    /// [`Renderer::emissive`]).
    emissive: bool,
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer")
            .field("cameras", &self.cameras.len())
            .field("seed", &self.seed)
            .finish_non_exhaustive()
    }
}

impl Renderer {
    /// Prepare the stage seen by `cameras`. `seed` fixes the backgrounds
    /// and, with each frame's seed, the sensor noise.
    pub fn new(cameras: Vec<Camera>, seed: u64) -> Self {
        let views = cameras
            .par_iter()
            .enumerate()
            .map(|(i, cam)| View::new(cam, seed, i))
            .collect();
        tracing::debug!(cameras = cameras.len(), seed, "synthetic renderer ready");
        Self {
            cameras,
            seed,
            views,
            emissive: false,
        }
    }

    /// The same renderer drawing every body in its base colour, without
    /// Lambert shading: self-lit markers (LEDs, retroreflective balls under
    /// ring lights), whose image is a uniformly bright disc centred on the
    /// ball's projection, as wand calibration footage shows (the shading
    /// of a lit ball would pull its bright centroid towards the light).
    pub fn emissive(mut self) -> Self {
        self.emissive = true;
        self
    }

    /// The cameras, in rendering order.
    pub fn cameras(&self) -> &[Camera] {
        &self.cameras
    }

    /// Camera `camera`'s image of `bones`, with the sensor noise of
    /// `frame_seed` (a frame index, typically).
    ///
    /// # Panics
    /// When `camera >= self.cameras().len()`, like slice indexing.
    pub fn render(&self, camera: usize, bones: &[Bone], frame_seed: u64) -> RgbImage {
        let key = noise::stream_key(self.seed, &[FRAME_STREAM, camera as u64, frame_seed]);
        self.draw(camera, bones, key, None)
    }

    /// As [`Renderer::render`], plus the true silhouette: 255 where the ray
    /// through the pixel centre hits a bone, 0 elsewhere (the ground truth
    /// of segmentation).
    ///
    /// # Panics
    /// When `camera >= self.cameras().len()`.
    pub fn render_with_mask(
        &self,
        camera: usize,
        bones: &[Bone],
        frame_seed: u64,
    ) -> (RgbImage, GrayImage) {
        let view = &self.views[camera];
        let (image, labels) = self.render_with_labels(camera, bones, frame_seed);
        let mask = labels
            .iter()
            .map(|&l| if l > 0 { 255 } else { 0 })
            .collect();
        let mask = GrayImage::from_raw(view.width as u32, view.height as u32, mask)
            .expect("mask buffer has width * height bytes");
        (image, mask)
    }

    /// As [`Renderer::render`], plus which bone each pixel shows: `k + 1`
    /// where the ray through the pixel centre first hits `bones[k]`, 0 on
    /// the background (row major, `width * height` labels).
    ///
    /// # Panics
    /// When `camera >= self.cameras().len()`.
    pub fn render_with_labels(
        &self,
        camera: usize,
        bones: &[Bone],
        frame_seed: u64,
    ) -> (RgbImage, Vec<u32>) {
        let view = &self.views[camera];
        let mut labels = vec![0u32; view.width * view.height];
        let key = noise::stream_key(self.seed, &[FRAME_STREAM, camera as u64, frame_seed]);
        let image = self.draw(camera, bones, key, Some(&mut labels));
        (image, labels)
    }

    /// Camera `camera`'s clean plate: the background alone, with its own
    /// sensor noise drawn from `seed`, independent of every frame's noise.
    ///
    /// # Panics
    /// When `camera >= self.cameras().len()`.
    pub fn clean_plate(&self, camera: usize, seed: u64) -> RgbImage {
        let key = noise::stream_key(self.seed, &[PLATE_STREAM, camera as u64, seed]);
        self.draw(camera, &[], key, None)
    }

    /// The noise-free background of camera `camera`.
    ///
    /// # Panics
    /// When `camera >= self.cameras().len()`.
    pub fn background(&self, camera: usize) -> RgbImage {
        let view = &self.views[camera];
        RgbImage::from_raw(
            view.width as u32,
            view.height as u32,
            view.background.clone(),
        )
        .expect("background buffer has width * height * 3 bytes")
    }

    /// Every camera's image of `bones` for session frame `frame` (frame
    /// seed = `frame`), in camera order, rendered in parallel.
    pub fn render_frame_set(&self, bones: &[Bone], frame: usize) -> Vec<RgbImage> {
        (0..self.cameras.len())
            .into_par_iter()
            .map(|c| self.render(c, bones, frame as u64))
            .collect()
    }

    /// Render camera `camera` with the noise stream `key`, writing the
    /// bone labels (see [`Renderer::render_with_labels`]) into `labels`
    /// when given.
    fn draw(
        &self,
        camera: usize,
        bones: &[Bone],
        key: u64,
        labels: Option<&mut [u32]>,
    ) -> RgbImage {
        let view = &self.views[camera];
        let prepared: Vec<Prepared> = bones
            .iter()
            .enumerate()
            .filter(|(_, b)| {
                let ok = renderable(b);
                if !ok {
                    tracing::warn!(bone = %b.name, camera = %self.cameras[camera].name, "skipping a bone with non-finite or negative geometry");
                }
                ok
            })
            .filter_map(|(k, b)| Prepared::new(b, k as u32 + 1, view))
            .collect();
        // Nearest first, so a pixel stops testing once its hit is nearer
        // than every remaining bone can be.
        let mut prepared = prepared;
        prepared.sort_by(|p, q| p.near.total_cmp(&q.near));
        let (w, h) = (view.width, view.height);
        let mut pixels = vec![0u8; w * h * 3];
        let light = shade::light_direction();
        // One band = one row of tiles. First the noisy background over the
        // whole band, then the bodies over the tiles that may show one.
        let band = |ty: usize, out: &mut [u8], mut labels: Option<&mut [u32]>| {
            let y0 = ty * TILE;
            let rows = out.len() / (3 * w);
            for r in 0..rows {
                let y = y0 + r;
                let src = &view.background[y * w * 3..(y + 1) * w * 3];
                noise::add_row_noise(key, y as u64, src, &mut out[r * w * 3..(r + 1) * w * 3]);
            }
            if prepared.is_empty() {
                return;
            }
            let in_band: Vec<usize> = (0..prepared.len())
                .filter(|&k| prepared[k].overlaps(&view.band_bounds[ty]))
                .collect();
            if in_band.is_empty() {
                return;
            }
            let mut candidates: Vec<usize> = Vec::with_capacity(in_band.len());
            for tx in 0..view.tiles_x {
                let tile = &view.tile_bounds[ty * view.tiles_x + tx];
                candidates.clear();
                candidates.extend(
                    in_band
                        .iter()
                        .copied()
                        .filter(|&k| prepared[k].overlaps(tile)),
                );
                if candidates.is_empty() {
                    continue;
                }
                let (x0, x1) = (tx * TILE, ((tx + 1) * TILE).min(w));
                for r in 0..rows {
                    let y = y0 + r;
                    for x in x0..x1 {
                        let index = y * w + x;
                        let d = view.directions[index];
                        // Renormalize in f64: the casting formulas assume a
                        // unit direction, and an f32 unit vector is off by
                        // ~1e-7, which moves silhouettes by ~10 um.
                        let dir = Vector3::new(d[0] as f64, d[1] as f64, d[2] as f64).normalize();
                        let mut best: Option<(f64, usize, _)> = None;
                        for &k in &candidates {
                            if best.is_some_and(|(bt, _, _)| prepared[k].near > bt) {
                                break;
                            }
                            if let Some((t, part)) = prepared[k].caster.distance(&dir)
                                && best.is_none_or(|(bt, _, _)| t < bt)
                            {
                                best = Some((t, k, part));
                            }
                        }
                        let Some((t, k, part)) = best else { continue };
                        let bg = &view.background[index * 3..index * 3 + 3];
                        let bg = [bg[0], bg[1], bg[2]];
                        let shaded = if self.emissive {
                            prepared[k].colour
                        } else {
                            let n = prepared[k].caster.normal(&dir, t, part);
                            shade::lambert(prepared[k].colour, &n, &light)
                        };
                        let colour = shade::ensure_contrast(shaded, bg);
                        // Same noise as the background had here (the
                        // background never clamps: it stays within
                        // BACKGROUND_MIN..=BACKGROUND_MAX).
                        let o = &mut out[(r * w + x) * 3..(r * w + x) * 3 + 3];
                        for c in 0..3 {
                            let noise = o[c] as i16 - bg[c] as i16;
                            o[c] = (colour[c] as i16 + noise).clamp(0, 255) as u8;
                        }
                        if let Some(l) = labels.as_deref_mut() {
                            l[r * w + x] = prepared[k].label;
                        }
                    }
                }
            }
        };
        if w > 0 && h > 0 {
            match labels {
                Some(m) => pixels
                    .par_chunks_mut(w * 3 * TILE)
                    .zip(m.par_chunks_mut(w * TILE))
                    .enumerate()
                    .for_each(|(ty, (out, m))| band(ty, out, Some(m))),
                None => pixels
                    .par_chunks_mut(w * 3 * TILE)
                    .enumerate()
                    .for_each(|(ty, out)| band(ty, out, None)),
            }
        }
        RgbImage::from_raw(w as u32, h as u32, pixels)
            .expect("image buffer has width * height * 3 bytes")
    }
}
