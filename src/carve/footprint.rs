//! Conservative image footprints of axis-aligned cells (thesis 4.2): the
//! pixel rectangle that certainly contains the pixel of every point of a
//! box, for a camera with lens distortion. Used by the bounding-volume
//! search and by the hierarchical carver.
//!
//! Method: a box entirely in front of a camera projects (before the lens)
//! to the convex hull `P` of its 8 projected corners in normalized
//! coordinates. For the lens map `D` with second derivative bounded by
//! `M` (operator norm, pixels per normalized unit squared) over a region
//! containing `P`, Taylor's theorem about the corners' centroid `c` gives
//! `D(q) in hull(D(corners)) + ball(M R^2)` with `R = max |corner - c|`.
//! So the bbox of the 8 distorted corners, widened by `M R^2` (plus a
//! rounding guard), encloses every point's pixel. `M` is measured once per
//! camera by finite differences over the image extended by a fifth of its size
//! on every side; footprints reaching beyond that region are `Unknown`.

use crate::geometry::{Camera, Point3};
use nalgebra::Vector2;

/// Guard against floating-point rounding between a corner's projection
/// and a voxel centre's, pixels.
const ROUNDING_GUARD_PX: f64 = 1e-3;
/// Fraction of the image size by which the measured lens region extends
/// beyond the image on every side.
const REGION_MARGIN: f64 = 0.2;
/// Safety factor on the sampled second-derivative bound.
const CURVATURE_SAFETY: f64 = 2.0;

/// The lens-curvature bound of one camera (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LensBound {
    /// Bound on the lens map's second derivative, pixels per normalized
    /// unit squared (0 for an ideal pinhole).
    pub curvature_px: f64,
}

impl LensBound {
    /// Measure the bound for `camera` over its image extended by a fifth
    /// of the image size on every side.
    pub fn new(camera: &Camera) -> Self {
        let coefficients_zero = camera.lens.coefficients().iter().all(|&k| k == 0.0);
        if coefficients_zero && !camera.lens.is_fisheye() {
            return Self { curvature_px: 0.0 };
        }
        let (w, h) = (camera.width as f64, camera.height as f64);
        let (mut lo, mut hi) = (
            Vector2::repeat(f64::INFINITY),
            Vector2::repeat(f64::NEG_INFINITY),
        );
        for a in 0..=8 {
            for b in 0..=8 {
                let px = crate::geometry::Point2::new(
                    -REGION_MARGIN * w + (1.0 + 2.0 * REGION_MARGIN) * w * a as f64 / 8.0,
                    -REGION_MARGIN * h + (1.0 + 2.0 * REGION_MARGIN) * h * b as f64 / 8.0,
                );
                let n = camera.undistort_pixel(&px);
                lo = lo.inf(&n);
                hi = hi.sup(&n);
            }
        }
        let scale = camera.fx().abs().max(camera.fy().abs()) + camera.skew().abs();
        let step = 1e-3 * (hi - lo).max();
        let d = |p: Vector2<f64>| camera.lens.distort(p);
        let mut worst: f64 = 0.0;
        const N: usize = 24;
        for a in 0..=N {
            for b in 0..=N {
                let p = lo + (hi - lo).component_mul(&Vector2::new(a as f64, b as f64)) / N as f64;
                let ex = Vector2::new(step, 0.0);
                let ey = Vector2::new(0.0, step);
                let dxx = (d(p + ex) - 2.0 * d(p) + d(p - ex)) / (step * step);
                let dyy = (d(p + ey) - 2.0 * d(p) + d(p - ey)) / (step * step);
                let dxy = (d(p + ex + ey) - d(p + ex - ey) - d(p - ex + ey) + d(p - ex - ey))
                    / (4.0 * step * step);
                let frobenius =
                    (dxx.norm_squared() + dyy.norm_squared() + 2.0 * dxy.norm_squared()).sqrt();
                if frobenius.is_finite() {
                    worst = worst.max(frobenius);
                }
            }
        }
        Self {
            curvature_px: CURVATURE_SAFETY * worst * scale,
        }
    }
}

/// Where a cell lands in one camera's image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Footprint {
    /// The cell is not entirely in front of the camera, or its footprint
    /// leaves the region where the lens bound holds: nothing is known.
    Unknown,
    /// Every point's projection lies in `[lo[0], hi[0]] x [lo[1], hi[1]]`
    /// (pixel coordinates, pixel centres at integers; may exceed the
    /// image).
    Rect {
        /// Smallest x and y of any point's projection, pixels.
        lo: [f64; 2],
        /// Largest x and y of any point's projection, pixels.
        hi: [f64; 2],
    },
}

/// An inclusive rectangle of pixel indices `[x0, x1] x [y0, y1]` (may
/// exceed the image).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelRect {
    /// Leftmost pixel column.
    pub x0: i64,
    /// Top pixel row.
    pub y0: i64,
    /// Rightmost pixel column (inclusive).
    pub x1: i64,
    /// Bottom pixel row (inclusive).
    pub y1: i64,
}

impl PixelRect {
    /// True when every pixel of the rectangle is inside a `width x height`
    /// image.
    pub fn inside(&self, width: u32, height: u32) -> bool {
        self.x0 >= 0 && self.y0 >= 0 && self.x1 < width as i64 && self.y1 < height as i64
    }
}

impl Footprint {
    /// The pixels nearest to some point of the cell (the pixels
    /// [`pixel_of`] can return for it); `None` when unknown.
    pub fn nearest(&self) -> Option<PixelRect> {
        let Footprint::Rect { lo, hi } = self else {
            return None;
        };
        Some(PixelRect {
            x0: (lo[0] + 0.5).floor() as i64,
            y0: (lo[1] + 0.5).floor() as i64,
            x1: (hi[0] + 0.5).floor() as i64,
            y1: (hi[1] + 0.5).floor() as i64,
        })
    }

    /// Every pixel whose centre lies within `0.5 + margin` (each axis) of
    /// some point of the cell: the pixels [`PixelHit::foreground`] can
    /// consult for it with that margin (a superset: `margin` 0 gives
    /// [`Footprint::nearest`]); `None` when unknown.
    pub fn reach(&self, margin: f64) -> Option<PixelRect> {
        if margin == 0.0 {
            return self.nearest();
        }
        let Footprint::Rect { lo, hi } = self else {
            return None;
        };
        let r = 0.5 + margin;
        Some(PixelRect {
            x0: (lo[0] - r).ceil() as i64,
            y0: (lo[1] - r).ceil() as i64,
            x1: (hi[0] + r).floor() as i64,
            y1: (hi[1] + r).floor() as i64,
        })
    }
}

/// One world point seen by one camera: its pixel (after the lens) and its
/// normalized coordinates (before the lens).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CornerView {
    /// Pixel coordinates.
    pub px: [f64; 2],
    /// Normalized image coordinates `(x / z, y / z)`, camera frame.
    pub n: [f64; 2],
}

impl CornerView {
    /// How `camera` sees `world`; `None` when it is not in front.
    #[inline]
    pub fn of(camera: &Camera, world: &Point3) -> Option<Self> {
        let p = camera.pose.apply(world);
        let px = camera.project_camera_point(&p)?;
        Some(Self {
            px: [px.x, px.y],
            n: [p.x / p.z, p.y / p.z],
        })
    }
}

impl Footprint {
    /// The footprint of the box with corners `corners` (world) in `camera`.
    pub fn of_box(camera: &Camera, bound: &LensBound, corners: &[Point3; 8]) -> Self {
        let views = corners.map(|c| CornerView::of(camera, &c));
        Self::of_views(camera, bound, &views)
    }

    /// The footprint of a box from how `camera` sees its 8 corners
    /// (`None`: a corner not in front, so the footprint is unknown).
    #[inline]
    pub fn of_views(camera: &Camera, bound: &LensBound, views: &[Option<CornerView>; 8]) -> Self {
        let (mut lx, mut ly, mut hx, mut hy) = (
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        );
        let (mut sx, mut sy) = (0.0, 0.0);
        for v in views {
            let Some(v) = v else {
                return Footprint::Unknown;
            };
            lx = lx.min(v.px[0]);
            ly = ly.min(v.px[1]);
            hx = hx.max(v.px[0]);
            hy = hy.max(v.px[1]);
            sx += v.n[0];
            sy += v.n[1];
        }
        let (cx, cy) = (sx / 8.0, sy / 8.0);
        let r2 = views
            .iter()
            .flatten()
            .map(|v| (v.n[0] - cx).powi(2) + (v.n[1] - cy).powi(2))
            .fold(0.0, f64::max);
        let widen = bound.curvature_px * r2 + ROUNDING_GUARD_PX;
        let (w, h) = (camera.width as f64, camera.height as f64);
        let (lx, ly, hx, hy) = (lx - widen, ly - widen, hx + widen, hy + widen);
        let inside_region = lx >= -REGION_MARGIN * w
            && ly >= -REGION_MARGIN * h
            && hx <= (1.0 + REGION_MARGIN) * w
            && hy <= (1.0 + REGION_MARGIN) * h;
        // NaN fails every comparison above, so it lands here too.
        if !inside_region {
            return Footprint::Unknown;
        }
        Footprint::Rect {
            lo: [lx, ly],
            hi: [hx, hy],
        }
    }
}

/// The pixel index (`y * width + x`) that world point `p` falls in for
/// `camera` (the pixel whose centre is nearest its projection), or `None`
/// when the camera does not see it (behind it or outside the image). The
/// one rule every carving path uses.
#[inline]
pub fn pixel_of(camera: &Camera, p: &Point3) -> Option<u32> {
    let px = camera.project(p)?;
    let x = (px.x + 0.5).floor();
    let y = (px.y + 0.5).floor();
    if x >= 0.0 && y >= 0.0 && x < camera.width as f64 && y < camera.height as f64 {
        Some(y as u32 * camera.width + x as u32)
    } else {
        None
    }
}

/// Largest pixel index a [`PixelHit`] can hold: images up to 2^28 - 1
/// pixels (e.g. 16000 x 16000).
pub const MAX_PIXELS: u64 = (1 << PIXEL_BITS) - 1;
const PIXEL_BITS: u32 = 28;
const PIXEL_MASK: u32 = (1 << PIXEL_BITS) - 1;
/// Side codes: 0 none, 1 the lower neighbour (x - 1 or y - 1), 2 the upper.
const SIDE_LOWER: u32 = 1;
const SIDE_UPPER: u32 = 2;

/// Where a world point lands in one camera, for the foreground test of
/// carving, packed in 32 bits (a lookup-table entry): the nearest pixel
/// (the one [`pixel_of`] gives) and, per image axis, whether the point
/// lies within the pixel margin of the border to a neighbouring pixel.
///
/// The rule (thesis 4.2's "projects into the silhouette", made sub-pixel):
/// the point is on foreground when some foreground pixel's square, grown
/// by `margin` pixels on every side, contains its projection; i.e. a
/// foreground pixel centre lies within `0.5 + margin` of it along both
/// image axes (strictly, beyond the nearest pixel). `margin` 0 is the plain
/// nearest-pixel rule. A silhouette samples the subject at pixel centres,
/// so its true outline lies up to a pixel beyond the outermost foreground
/// centres; the plain rule puts it half way, and the intersection of
/// twenty such unbiased outlines keeps only what the most pessimistic
/// camera keeps: limbs a pixel or two wide lose half their volume. A
/// margin leans each outline outward, and the intersection trims the
/// excess back (see [`crate::carve::CarveConfig::pixel_margin`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(transparent)]
pub struct PixelHit(u32);

impl PixelHit {
    /// The camera does not see the point (behind it or outside the image).
    pub const UNSEEN: Self = Self(u32::MAX);

    /// How `camera` sees `p` with pixel margin `margin` (in `[0, 0.5)`).
    /// The image must have at most [`MAX_PIXELS`] pixels.
    #[inline]
    pub fn of(camera: &Camera, p: &Point3, margin: f64) -> Self {
        let Some(px) = camera.project(p) else {
            return Self::UNSEEN;
        };
        let x = (px.x + 0.5).floor();
        let y = (px.y + 0.5).floor();
        let (w, h) = (camera.width as f64, camera.height as f64);
        if !(x >= 0.0 && y >= 0.0 && x < w && y < h) {
            return Self::UNSEEN;
        }
        let edge = 0.5 - margin;
        let side = |f: f64, at: f64, size: f64| {
            if f > edge && at + 1.0 < size {
                SIDE_UPPER
            } else if f < -edge && at >= 1.0 {
                SIDE_LOWER
            } else {
                0
            }
        };
        let sx = side(px.x - x, x, w);
        let sy = side(px.y - y, y, h);
        let index = y as u32 * camera.width + x as u32;
        Self(index | sx << PIXEL_BITS | sy << (PIXEL_BITS + 2))
    }

    /// The nearest pixel's index (`y * width + x`), `None` when unseen.
    #[inline]
    pub fn pixel(self) -> Option<u32> {
        (self != Self::UNSEEN).then_some(self.0 & PIXEL_MASK)
    }

    /// True when the point is on foreground in `mask` (row-major, `width`
    /// columns, non-zero = foreground); false when unseen.
    #[inline]
    pub fn foreground(self, mask: &[u8], width: u32) -> bool {
        if self == Self::UNSEEN {
            return false;
        }
        let p = (self.0 & PIXEL_MASK) as usize;
        if mask[p] != 0 {
            return true;
        }
        let sides = self.0 >> PIXEL_BITS;
        if sides == 0 {
            return false;
        }
        let dx: isize = match sides & 3 {
            SIDE_LOWER => -1,
            SIDE_UPPER => 1,
            _ => 0,
        };
        let dy: isize = match sides >> 2 {
            SIDE_LOWER => -(width as isize),
            SIDE_UPPER => width as isize,
            _ => 0,
        };
        let at = |d: isize| mask[(p as isize + d) as usize] != 0;
        (dx != 0 && at(dx)) || (dy != 0 && at(dy)) || (dx != 0 && dy != 0 && at(dx + dy))
    }

    /// True when the camera sees the point and it is on background in
    /// `mask`: this camera votes to carve it.
    #[inline]
    pub fn rejects(self, mask: &[u8], width: u32) -> bool {
        self != Self::UNSEEN && !self.foreground(mask, width)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::synthetic::stage::{StageConfig, stage_cameras};

    #[test]
    fn every_point_of_a_box_falls_inside_its_footprint() {
        let cameras = stage_cameras(&StageConfig::default()).unwrap();
        for cam in &cameras {
            let bound = LensBound::new(cam);
            assert!(bound.curvature_px > 0.0, "stage lenses are distorted");
            for (lo, size) in [([-0.3, -0.2, 0.1], 0.4), ([0.1, 0.0, 0.3], 0.05)] {
                let b = crate::geometry::Aabb::new(lo, [lo[0] + size, lo[1] + size, lo[2] + size]);
                let Some(PixelRect { x0, y0, x1, y1 }) =
                    Footprint::of_box(cam, &bound, &b.corners()).nearest()
                else {
                    assert!(size > 0.1, "{} sees the small box", cam.name);
                    continue;
                };
                for a in 0..=10 {
                    for bb in 0..=10 {
                        for c in 0..=10 {
                            let t = |i: usize, k: usize| lo[k] + size * i as f64 / 10.0;
                            let p = Point3::new(t(a, 0), t(bb, 1), t(c, 2));
                            let px = cam.project(&p).unwrap();
                            let (x, y) = ((px.x + 0.5).floor() as i64, (px.y + 0.5).floor() as i64);
                            assert!(x >= x0 && x <= x1 && y >= y0 && y <= y1, "{} {p}", cam.name);
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn the_margin_reaches_a_neighbour_only_near_the_pixel_border() {
        let cameras = stage_cameras(&StageConfig::default()).unwrap();
        let cam = &cameras[3];
        let (w, h) = (cam.width, cam.height);
        for (n, p) in [[0.0, 0.0, 0.3], [0.1, -0.05, 0.5], [-0.2, 0.1, 0.05]]
            .iter()
            .enumerate()
        {
            let p = Point3::new(p[0], p[1], p[2]);
            let plain = PixelHit::of(cam, &p, 0.0);
            // Margin 0 is exactly the nearest-pixel rule.
            assert_eq!(plain.pixel(), pixel_of(cam, &p), "point {n}");
            let px = cam.project(&p).unwrap();
            let (x, y) = ((px.x + 0.5).floor() as i64, (px.y + 0.5).floor() as i64);
            let hit = PixelHit::of(cam, &p, 0.25);
            assert_eq!(hit.pixel(), plain.pixel());
            // A mask with one foreground pixel: each of the 3x3 around the
            // nearest counts exactly when within 0.75 px along both axes.
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let mut mask = vec![0u8; (w * h) as usize];
                    mask[((y + dy) * w as i64 + x + dx) as usize] = 1;
                    let near = (px.x - (x + dx) as f64).abs() < 0.75
                        && (px.y - (y + dy) as f64).abs() < 0.75;
                    assert_eq!(hit.foreground(&mask, w), near, "point {n}, {dx} {dy}");
                    assert_eq!(plain.foreground(&mask, w), dx == 0 && dy == 0);
                    assert_eq!(hit.rejects(&mask, w), !near);
                }
            }
        }
        assert!(!PixelHit::UNSEEN.rejects(&[0], 1));
        assert_eq!(PixelHit::UNSEEN.pixel(), None);
    }

    #[test]
    fn points_outside_the_image_have_no_pixel() {
        let cameras = stage_cameras(&StageConfig::default()).unwrap();
        let cam = &cameras[0];
        assert!(pixel_of(cam, &Point3::new(0.0, 0.0, 0.3)).is_some());
        assert_eq!(pixel_of(cam, &cam.centre()), None);
        assert_eq!(pixel_of(cam, &Point3::new(0.0, 0.0, 100.0)), None);
    }
}
