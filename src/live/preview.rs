//! What the live page shows of the latest processed frame set: one
//! thumbnail per camera with its silhouette tinted (thesis 4.2: the
//! foreground mask each camera votes with), the carved surface mesh
//! (decimated by vertex clustering when large, for the browser) and the
//! frame's skeleton S_t. A [`FrameTap`]: the workers hand it every frame
//! set and it keeps the latest a few times a second by reference (the
//! frames' and silhouettes' `Arc`s: nothing is copied or reduced on the
//! workers), and the HTTP handlers reduce, tint and encode on request,
//! once per kept frame set (cached), so a live page nobody watches costs
//! the workers nothing.
//!
//! The mesh travels as a small binary (`GET /mesh`, little-endian):
//!
//! ```text
//! b"VOCM"  u32 frame  u32 vertices V  u32 triangles T
//! f32 x 3V  positions, world coordinates, session units
//! u32 x 3T  vertex indices, counter-clockwise seen from outside
//! ```

use super::tap::FrameTap;
use crate::geometry::{Aabb, Camera, Mesh};
use crate::pipeline::worker::FrameProducts;
use crate::segment::{Masks, Silhouette};
use crate::skeleton::Skeleton;
use crate::source::FrameSet;
use image::RgbImage;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Settings of the page's previews.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PreviewConfig {
    /// Widest thumbnail, pixels (frames are reduced by an integer factor
    /// to at most this). Default 192.
    pub thumbnail_width: u32,
    /// Most triangles sent to the browser; larger meshes are decimated by
    /// vertex clustering. Default 40000.
    pub max_triangles: usize,
    /// Shortest time between two kept frame sets, ms (the page polls
    /// twice a second; keeping every set would only cost). Default 250.
    pub interval_ms: u64,
}

impl Default for PreviewConfig {
    fn default() -> Self {
        Self {
            thumbnail_width: 192,
            max_triangles: 40_000,
            interval_ms: 250,
        }
    }
}

/// The colour the silhouette is tinted with (RGB) and its weight.
const TINT: [f32; 3] = [0.0, 190.0, 255.0];
const TINT_WEIGHT: f32 = 0.55;

/// One camera's latest kept frame and the silhouettes it was segmented
/// with (shared with the stages, not copied).
#[derive(Debug, Clone)]
struct Kept {
    frame: usize,
    image: Arc<RgbImage>,
    /// The frame set's silhouettes (this camera's is `masks.silhouettes[c]`).
    masks: Option<Arc<Masks>>,
}

#[derive(Default)]
struct Latest {
    frame: Option<usize>,
    kept_at: Option<Instant>,
    kept: Vec<Option<Kept>>,
    /// Foreground pixels per camera of the kept silhouettes, counted on the
    /// first status request after a keep (frame, areas).
    areas: Option<(usize, Vec<Option<usize>>)>,
    mesh: Option<Arc<Mesh>>,
    skeleton: Option<Arc<Skeleton>>,
    /// Encoded PNGs, by camera, with the frame they show.
    png: HashMap<usize, (usize, Arc<Vec<u8>>)>,
    /// The encoded mesh and the frame it shows.
    mesh_bytes: Option<(usize, Arc<Vec<u8>>)>,
}

/// The previews of the live page (a [`FrameTap`] keyed `preview`).
pub struct Preview {
    config: PreviewConfig,
    cameras: Vec<Camera>,
    volume: Aabb,
    latest: Mutex<Latest>,
}

/// Reduce `image` by the integer `factor` and tint the pixels whose block
/// is mostly foreground in `mask`. Each output pixel averages (and votes
/// the mask over) the 2 x 2 samples at its block's centre: a quarter of
/// the reads of a box filter at factor 4. Integer arithmetic throughout
/// (the tint is a fixed-point blend), so a 20-camera set reduces in about
/// a millisecond.
pub fn thumbnail(image: &RgbImage, mask: Option<&Silhouette>, factor: u32) -> RgbImage {
    let f = factor.max(1);
    let (w, h) = (image.width() / f, image.height() / f);
    let mut out = RgbImage::new(w.max(1), h.max(1));
    let raw = image.as_raw();
    let width = image.width() as usize;
    let mask = mask
        .filter(|m| m.width == image.width() && m.height == image.height())
        .map(|m| m.data.as_slice());
    // Sample offsets inside a block: its centre 2 x 2 (1 x 1 at factor 1).
    let offsets: &[u32] = if f == 1 { &[0] } else { &[f / 2 - 1, f / 2] };
    let n = (offsets.len() * offsets.len()) as u32;
    // The blend in 1/256ths: v' = (v (256 - a) + tint a) / 256.
    let alpha = (TINT_WEIGHT * 256.0).round() as u32;
    let tint = TINT.map(|t| (t * TINT_WEIGHT * 256.0).round() as u32);
    let out_raw: &mut [u8] = &mut out;
    for ty in 0..h as usize {
        for tx in 0..w as usize {
            let mut acc = [0u32; 3];
            let mut fg = 0u32;
            for &dy in offsets {
                let row = (ty * f as usize + dy as usize) * width;
                for &dx in offsets {
                    let i = row + tx * f as usize + dx as usize;
                    let px = &raw[3 * i..3 * i + 3];
                    acc[0] += px[0] as u32;
                    acc[1] += px[1] as u32;
                    acc[2] += px[2] as u32;
                    if let Some(m) = mask {
                        fg += (m[i] != 0) as u32;
                    }
                }
            }
            let tinted = 2 * fg >= n && fg > 0;
            let o = 3 * (ty * w as usize + tx);
            for k in 0..3 {
                // Rounded mean of the samples.
                let v = (acc[k] + n / 2) / n;
                let v = if tinted {
                    (v * (256 - alpha) + tint[k] + 128) >> 8
                } else {
                    v
                };
                out_raw[o + k] = v.min(255) as u8;
            }
        }
    }
    out
}

/// Vertex clustering: merge the vertices of `mesh` that fall in the same
/// cell of a grid over its bounds, coarsening the grid until at most
/// `max_triangles` non-degenerate triangles remain. Positions as f32.
pub fn decimate(mesh: &Mesh, max_triangles: usize) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let exact = || {
        let v = mesh
            .vertices
            .iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32])
            .collect();
        (v, mesh.triangles.clone())
    };
    if mesh.triangles.len() <= max_triangles || mesh.vertices.is_empty() {
        return exact();
    }
    let b = mesh.bounds();
    let extent = (0..3).map(|k| b.max[k] - b.min[k]).fold(0.0, f64::max);
    if !extent.is_finite() || extent <= 0.0 {
        return exact();
    }
    // Triangles scale with the square of the cells per side.
    let mut cells = ((max_triangles as f64 / 2.0).sqrt() * 1.5).max(4.0);
    loop {
        let size = extent / cells;
        let mut index: HashMap<[i64; 3], u32> = HashMap::new();
        let mut sums: Vec<([f64; 3], u32)> = Vec::new();
        let remap: Vec<u32> = mesh
            .vertices
            .iter()
            .map(|p| {
                let key = [
                    ((p.x - b.min[0]) / size).floor() as i64,
                    ((p.y - b.min[1]) / size).floor() as i64,
                    ((p.z - b.min[2]) / size).floor() as i64,
                ];
                let i = *index.entry(key).or_insert_with(|| {
                    sums.push(([0.0; 3], 0));
                    (sums.len() - 1) as u32
                });
                let s = &mut sums[i as usize];
                s.0[0] += p.x;
                s.0[1] += p.y;
                s.0[2] += p.z;
                s.1 += 1;
                i
            })
            .collect();
        let mut seen = std::collections::HashSet::new();
        let triangles: Vec<[u32; 3]> = mesh
            .triangles
            .iter()
            .map(|t| {
                [
                    remap[t[0] as usize],
                    remap[t[1] as usize],
                    remap[t[2] as usize],
                ]
            })
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .filter(|t| {
                let mut k = *t;
                k.sort_unstable();
                seen.insert(k)
            })
            .collect();
        if triangles.len() <= max_triangles || cells <= 4.0 {
            let vertices = sums
                .iter()
                .map(|(s, n)| {
                    let n = *n as f64;
                    [(s[0] / n) as f32, (s[1] / n) as f32, (s[2] / n) as f32]
                })
                .collect();
            return (vertices, triangles);
        }
        cells = (cells * 0.75).max(4.0);
    }
}

/// The `GET /mesh` binary of `vertices` and `triangles` (module doc).
pub fn encode_mesh(frame: usize, vertices: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec<u8> {
    let mut out = Vec::with_capacity(16 + vertices.len() * 12 + triangles.len() * 12);
    out.extend_from_slice(b"VOCM");
    for n in [frame, vertices.len(), triangles.len()] {
        out.extend_from_slice(&(n as u32).to_le_bytes());
    }
    for v in vertices.iter().flatten() {
        out.extend_from_slice(&v.to_le_bytes());
    }
    for i in triangles.iter().flatten() {
        out.extend_from_slice(&i.to_le_bytes());
    }
    out
}

impl Preview {
    /// Previews of `cameras` (session order) looking at `volume` (world,
    /// session units).
    pub fn new(cameras: Vec<Camera>, volume: Aabb, config: PreviewConfig) -> Self {
        let n = cameras.len();
        Self {
            config,
            cameras,
            volume,
            latest: Mutex::new(Latest {
                kept: vec![None; n],
                ..Latest::default()
            }),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Latest> {
        self.latest.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The frame set the previews show, when one was kept.
    pub fn frame(&self) -> Option<usize> {
        self.lock().frame
    }

    /// Camera `camera`'s thumbnail as PNG (its latest kept frame reduced,
    /// silhouette tinted), made on the first request after each keep and
    /// cached; `None` for an unknown camera or before its first frame.
    pub fn thumbnail_png(&self, camera: usize) -> Option<Arc<Vec<u8>>> {
        let kept = {
            let l = self.lock();
            let k = l.kept.get(camera)?.as_ref()?;
            if let Some((f, png)) = l.png.get(&camera)
                && *f == k.frame
            {
                return Some(png.clone());
            }
            k.clone()
        };
        let mask = kept
            .masks
            .as_ref()
            .and_then(|m| m.silhouettes.get(camera)?.as_ref());
        let image = thumbnail(&kept.image, mask, self.factor(camera));
        let mut png = Vec::new();
        let encoded = image::DynamicImage::ImageRgb8(image)
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png);
        if let Err(e) = encoded {
            tracing::warn!("thumbnail of camera {camera}: {e}");
            return None;
        }
        let png = Arc::new(png);
        self.lock().png.insert(camera, (kept.frame, png.clone()));
        Some(png)
    }

    /// The latest surface as the `GET /mesh` binary (module doc),
    /// decimated to `max_triangles`; `None` before the first surface.
    pub fn mesh_binary(&self) -> Option<Arc<Vec<u8>>> {
        let (frame, mesh) = {
            let l = self.lock();
            let frame = l.frame?;
            if let Some((f, bytes)) = &l.mesh_bytes
                && *f == frame
            {
                return Some(bytes.clone());
            }
            (frame, l.mesh.clone()?)
        };
        let (v, t) = decimate(&mesh, self.config.max_triangles);
        let bytes = Arc::new(encode_mesh(frame, &v, &t));
        self.lock().mesh_bytes = Some((frame, bytes.clone()));
        Some(bytes)
    }

    /// The latest frame's skeleton S_t, when the skeleton stage ran.
    pub fn skeleton(&self) -> Option<Arc<Skeleton>> {
        self.lock().skeleton.clone()
    }

    /// The rig for the 3D view: camera names, sizes and centres, and the
    /// capture volume (world, session units).
    pub fn rig(&self) -> serde_json::Value {
        let cameras: Vec<_> = self
            .cameras
            .iter()
            .map(|c| {
                let p = c.centre();
                serde_json::json!({
                    "name": c.name,
                    "size": [c.width, c.height],
                    "centre": [p.x, p.y, p.z],
                })
            })
            .collect();
        serde_json::json!({
            "cameras": cameras,
            "volume": { "min": self.volume.min, "max": self.volume.max },
        })
    }

    /// The reduction factor of camera `c`'s thumbnails.
    fn factor(&self, c: usize) -> u32 {
        let w = self.cameras.get(c).map_or(1, |c| c.width);
        w.div_ceil(self.config.thumbnail_width.max(1)).max(1)
    }
}

impl FrameTap for Preview {
    fn key(&self) -> &'static str {
        "preview"
    }

    fn frame_set(&self, set: &FrameSet, products: Option<&FrameProducts>) {
        let mut l = self.lock();
        let due = l
            .kept_at
            .is_none_or(|t| t.elapsed() >= Duration::from_millis(self.config.interval_ms));
        if !due || l.frame.is_some_and(|f| f >= set.index) {
            return;
        }
        // Keep by reference: `Arc` clones only, under the lock for
        // microseconds; the HTTP handlers do the reducing.
        let masks = products.map(|p| p.masks.clone());
        l.frame = Some(set.index);
        l.kept_at = Some(Instant::now());
        for (slot, frame) in l.kept.iter_mut().zip(&set.frames) {
            // The worker decoded the set before the taps see it.
            if let Some(image) = frame.as_ref().and_then(|f| f.image.decoded()) {
                *slot = Some(Kept {
                    frame: set.index,
                    image: image.clone(),
                    masks: masks.clone(),
                });
            }
        }
        if let Some(p) = products {
            l.mesh = Some(p.mesh.clone());
            l.skeleton = p.skeleton.clone().map(Arc::new);
        }
    }

    fn status(&self) -> Option<serde_json::Value> {
        let mut l = self.lock();
        let frame = l.frame?;
        if l.areas.as_ref().is_none_or(|(f, _)| *f != frame) {
            let areas = l
                .kept
                .iter()
                .enumerate()
                .map(|(c, k)| {
                    let k = k.as_ref()?;
                    let m = k.masks.as_ref()?.silhouettes.get(c)?.as_ref()?;
                    Some(m.area())
                })
                .collect();
            l.areas = Some((frame, areas));
        }
        Some(serde_json::json!({
            "frame": frame,
            "triangles": l.mesh.as_ref().map(|m| m.triangles.len()),
            "silhouette_px": l.areas.as_ref().map(|(_, a)| a.clone()),
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point3;

    fn grid_sphere(n: usize) -> Mesh {
        // A UV sphere with n rings of 2n segments.
        let mut v = Vec::new();
        let mut t = Vec::new();
        for i in 0..=n {
            let th = std::f64::consts::PI * i as f64 / n as f64;
            for j in 0..2 * n {
                let ph = std::f64::consts::PI * j as f64 / n as f64;
                v.push(Point3::new(
                    th.sin() * ph.cos(),
                    th.sin() * ph.sin(),
                    th.cos(),
                ));
            }
        }
        let w = 2 * n as u32;
        for i in 0..n as u32 {
            for j in 0..w {
                let a = i * w + j;
                let b = i * w + (j + 1) % w;
                t.push([a, a + w, b]);
                t.push([b, a + w, b + w]);
            }
        }
        Mesh::new(v, t)
    }

    #[test]
    fn a_large_mesh_is_decimated_under_the_limit_and_keeps_its_size() {
        let mesh = grid_sphere(120);
        assert!(mesh.triangles.len() > 50_000);
        let (v, t) = decimate(&mesh, 5_000);
        assert!(t.len() <= 5_000, "{} triangles", t.len());
        assert!(t.len() > 500, "still a surface: {} triangles", t.len());
        let r = v
            .iter()
            .map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt())
            .fold(0f32, f32::max);
        assert!((0.9..=1.01).contains(&r), "radius {r}");
        assert!(t.iter().flatten().all(|&i| (i as usize) < v.len()));
        let small = grid_sphere(8);
        assert_eq!(decimate(&small, 5_000).1, small.triangles, "small: exact");
    }

    #[test]
    fn the_mesh_binary_has_its_header_and_sizes() {
        let b = encode_mesh(7, &[[0.0, 1.0, 2.0]; 3], &[[0, 1, 2]]);
        assert_eq!(&b[..4], b"VOCM");
        assert_eq!(u32::from_le_bytes(b[4..8].try_into().unwrap()), 7);
        assert_eq!(u32::from_le_bytes(b[8..12].try_into().unwrap()), 3);
        assert_eq!(u32::from_le_bytes(b[12..16].try_into().unwrap()), 1);
        assert_eq!(b.len(), 16 + 36 + 12);
    }

    #[test]
    fn the_thumbnail_is_reduced_and_tinted_only_on_the_silhouette() {
        let image = RgbImage::from_pixel(64, 32, image::Rgb([100, 100, 100]));
        let mut data = vec![0u8; 64 * 32];
        for y in 0..32 {
            for x in 0..16 {
                data[y * 64 + x] = 1;
            }
        }
        let mask = Silhouette {
            width: 64,
            height: 32,
            data,
            bbox: None,
        };
        let t = thumbnail(&image, Some(&mask), 4);
        assert_eq!(t.dimensions(), (16, 8));
        assert_ne!(t.get_pixel(0, 0), t.get_pixel(15, 7), "tinted vs not");
        assert_eq!(t.get_pixel(15, 7).0, [100, 100, 100]);
        assert!(t.get_pixel(0, 0).0[2] > 150, "blue tint");
    }
}
