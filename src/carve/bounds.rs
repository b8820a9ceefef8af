//! The per-frame bounding volume (thesis 4.2: shrink a large box until it
//! just encloses the 2D boxes).
//!
//! Exact method ([`frustum_bounds`], the default with `tolerate` 0): each
//! camera that sees the whole capture volume confines the subject to the
//! frustum of its 2D bbox, four half-spaces through its centre (the bbox
//! grown by [`OUTLINE_PX`], undistorted to normalized coordinates); the
//! bounding volume is the axis-aligned bounds of the intersection of these
//! frusta with the capture volume, a convex polyhedron
//! ([`ConvexPolyhedron`], clipped plane by plane). It contains the
//! subject's true outline in every camera and every voxel centre carving
//! can keep, with no slack beyond what the 2D boxes themselves allow.
//!
//! Search method (with `tolerate` > 0, or cameras that see only part of the
//! volume): start from the capture volume (or the frusta's box). For each
//! of the six faces in turn, binary-search how far the face can move
//! inward such that the slab it sweeps is *removable*: its conservative
//! footprint ([`Footprint::of_box`]) lies inside the image and misses the
//! 2D bbox of more than `tolerate` cameras, so every point of the slab is
//! seen on background by more than `tolerate` cameras and cannot survive
//! carving. Removability only grows as a slab shrinks, so the search is
//! sound; the rounds repeat (each face's slab narrows as the others move)
//! until no face moves; first with whole slabs, then with each slab split
//! in `SPLIT^2` pieces across its face (each piece may be rejected by a
//! different camera), which tightens the box to a few voxels. The result
//! contains every voxel centre carving can keep.

use super::footprint::Footprint;
use super::stage::Usable;
use crate::geometry::{Aabb, Camera, ConvexPolyhedron, HalfSpace, Point2, Vector3};
use crate::segment::PixelBox;
use rayon::prelude::*;

/// How far beyond the outermost foreground pixel centres of a 2D bbox the
/// subject's true outline may reach, pixels: a silhouette samples pixel
/// centres, so an edge lies anywhere up to the next (background) centre.
/// At least `0.5 + pixel_margin`, so the frusta also contain every voxel
/// centre carving keeps.
pub(crate) const OUTLINE_PX: f64 = 1.0;

/// Samples per side of a 2D bbox when undistorting its outline.
const OUTLINE_SAMPLES: usize = 6;

/// The bounding volume of one frame and how it was found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Bounds {
    /// Nothing can survive carving.
    Empty,
    /// The bounds of the intersection of every camera's bbox frustum:
    /// tight, containing the subject's outline.
    Frusta(Aabb),
    /// Found by the face search: contains every voxel centre carving can
    /// keep, up to the search precision; needs a margin of a voxel to
    /// contain the subject's outline too.
    Search(Aabb),
}

/// The normalized-coordinate rectangle `[lo, hi]` containing every ray of
/// `camera` through the pixel rectangle `b` grown by `grow` pixels: its
/// outline undistorted at [`OUTLINE_SAMPLES`] points per side, widened by
/// the largest second difference along it (a bound on how far the curved
/// outline strays between samples).
fn normalized_rect(camera: &Camera, b: &PixelBox, grow: f64) -> ([f64; 2], [f64; 2]) {
    let (x0, y0) = (b.x0 as f64 - grow, b.y0 as f64 - grow);
    let (x1, y1) = (b.x1 as f64 + grow, b.y1 as f64 + grow);
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    let mut wobble: f64 = 0.0;
    let n = OUTLINE_SAMPLES;
    let sides = [
        ((x0, y0), (x1, y0)),
        ((x1, y0), (x1, y1)),
        ((x1, y1), (x0, y1)),
        ((x0, y1), (x0, y0)),
    ];
    for ((ax, ay), (bx, by)) in sides {
        let pts: Vec<_> = (0..=n)
            .map(|k| {
                let t = k as f64 / n as f64;
                camera.undistort_pixel(&Point2::new(ax + (bx - ax) * t, ay + (by - ay) * t))
            })
            .collect();
        for p in &pts {
            lo = [lo[0].min(p.x), lo[1].min(p.y)];
            hi = [hi[0].max(p.x), hi[1].max(p.y)];
        }
        for w in pts.windows(3) {
            wobble = wobble.max((w[0] - 2.0 * w[1] + w[2]).abs().max());
        }
    }
    let widen = wobble + 1e-12;
    (
        [lo[0] - widen, lo[1] - widen],
        [hi[0] + widen, hi[1] + widen],
    )
}

/// The bounds of the intersection of the bbox frusta of the cameras that
/// see all of `volume` (their conservative footprint of it lies inside the
/// image) with `volume`; `None` when fewer than two cameras see all of it.
/// Assumes each lens map is one-to-one over the image (a calibrated lens).
/// Also says whether every camera took part (then the box is exact).
pub(crate) fn frustum_bounds(usable: &[Usable<'_>], volume: &Aabb) -> Option<(Bounds, bool)> {
    let corners = volume.corners();
    let mut poly = ConvexPolyhedron::from_aabb(volume);
    let mut used = 0;
    for u in usable {
        let footprint = Footprint::of_box(u.camera, u.bound, &corners);
        if !footprint
            .nearest()
            .is_some_and(|r| r.inside(u.camera.width, u.camera.height))
        {
            continue;
        }
        used += 1;
        let Some(b) = u.silhouette.bbox else {
            // Every point of the volume is seen, on background.
            return Some((Bounds::Empty, true));
        };
        let (lo, hi) = normalized_rect(u.camera, &b, OUTLINE_PX);
        // Camera point q = R p + t (z > 0 over the whole volume); the
        // frustum is lo <= q.x / q.z <= hi, likewise y.
        let r = u.camera.pose.rotation.matrix();
        let t = u.camera.pose.translation;
        let row = |i: usize| Vector3::new(r[(i, 0)], r[(i, 1)], r[(i, 2)]);
        let rz = row(2);
        for axis in 0..2 {
            let ra = row(axis);
            // q.a - lo q.z >= 0  <=>  -(ra - lo rz) . p <= t.a - lo t.z
            poly.clip(&HalfSpace::new(
                -(ra - rz * lo[axis]),
                t[axis] - lo[axis] * t.z,
            ));
            // q.a - hi q.z <= 0  <=>  (ra - hi rz) . p <= -(t.a - hi t.z)
            poly.clip(&HalfSpace::new(
                ra - rz * hi[axis],
                -(t[axis] - hi[axis] * t.z),
            ));
        }
        if poly.is_empty() {
            return Some((Bounds::Empty, true));
        }
    }
    (used >= 2).then(|| (Bounds::Frusta(poly.bounds()), used == usable.len()))
}

/// The bounding volume of one frame: the frusta's bounds when every camera
/// sees the whole volume and no disagreement is tolerated, else the face
/// search (from the frusta's box when some cameras allow one).
pub(crate) fn bounding_volume(usable: &[Usable<'_>], volume: &Aabb, tolerate: usize) -> Bounds {
    if tolerate == 0 {
        match frustum_bounds(usable, volume) {
            Some((Bounds::Frusta(b), false)) => return search_bounds(usable, &b, tolerate),
            Some((bounds, _)) => return bounds,
            None => {}
        }
    }
    search_bounds(usable, volume, tolerate)
}

/// Search precision, as a fraction of the capture volume's longest side.
const PRECISION: f64 = 1.0 / 4096.0;
/// Most rounds over the six faces.
const MAX_ROUNDS: usize = 6;

/// True when camera `u` certainly sees every point of `slab` on
/// background: the slab's nearest pixels lie inside the image, and none of
/// the pixels the foreground rule may consult (`Footprint::reach`) is in
/// the 2D bbox.
fn rejects(u: &Usable<'_>, slab: &Aabb) -> bool {
    let footprint = Footprint::of_box(u.camera, u.bound, &slab.corners());
    let (Some(near), Some(r)) = (footprint.nearest(), footprint.reach(u.margin)) else {
        return false;
    };
    if !near.inside(u.camera.width, u.camera.height) {
        return false;
    }
    match u.silhouette.bbox {
        None => true,
        Some(b) => {
            r.x1 < b.x0 as i64 || r.x0 > b.x1 as i64 || r.y1 < b.y0 as i64 || r.y0 > b.y1 as i64
        }
    }
}

/// Pieces per side into which a slab is split when it is not removable
/// whole: each piece may then be rejected by different cameras.
const SPLIT: usize = 4;

/// True when `slab` is removable whole, or each of its `split^2` pieces
/// across `axis` is.
fn removable_split(
    usable: &[Usable<'_>],
    slab: &Aabb,
    tolerate: usize,
    axis: usize,
    split: usize,
    hints: &mut [usize],
) -> bool {
    if removable_from(usable, slab, tolerate, &mut hints[0]) {
        return true;
    }
    let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
    let piece = |i: usize, a: usize| {
        let t = |k: usize| slab.min[a] + (slab.max[a] - slab.min[a]) * k as f64 / split as f64;
        (t(i), t(i + 1))
    };
    split > 1
        && (0..split * split).all(|n| {
            let mut p = *slab;
            (p.min[u], p.max[u]) = piece(n % split, u);
            (p.min[v], p.max[v]) = piece(n / split, v);
            removable_from(usable, &p, tolerate, &mut hints[1 + n])
        })
}

/// True when more than `tolerate` cameras reject all of `slab`.
fn removable(usable: &[Usable<'_>], slab: &Aabb, tolerate: usize) -> bool {
    removable_from(usable, slab, tolerate, &mut 0)
}

/// As [`removable`], trying cameras from `*hint` on (round robin) and
/// leaving there the first that rejects: neighbouring slabs tend to be
/// rejected by the same camera, so the search mostly stops at the first.
fn removable_from(usable: &[Usable<'_>], slab: &Aabb, tolerate: usize, hint: &mut usize) -> bool {
    let n = usable.len();
    let mut count = 0;
    for k in 0..n {
        let c = (*hint + k) % n;
        if rejects(&usable[c], slab) {
            if count == 0 {
                *hint = c;
            }
            count += 1;
            if count > tolerate {
                return true;
            }
        }
    }
    false
}

/// The tightest box found by the face search that contains every point
/// that more than `tolerate` of `usable` cameras do not certainly reject,
/// inside `volume`; empty when the whole volume is removable.
pub(crate) fn search_bounds(usable: &[Usable<'_>], volume: &Aabb, tolerate: usize) -> Bounds {
    if removable(usable, volume, tolerate) {
        return Bounds::Empty;
    }
    let s = volume.size();
    let eps = s[0].max(s[1]).max(s[2]) * PRECISION;
    let mut b = *volume;
    // Whole slabs first (cheap), then split slabs from the smaller box.
    for split in [1, SPLIT] {
        for _ in 0..MAX_ROUNDS {
            // The six faces search against the round's box in parallel: a
            // slab of it contains the slab of any box shrunk meanwhile.
            let moves: Vec<f64> = (0..6)
                .into_par_iter()
                .map(|face| inward_move(usable, &b, face / 2, face % 2 == 1, split, tolerate, eps))
                .collect();
            for (face, t) in moves.iter().enumerate() {
                if face % 2 == 1 {
                    b.max[face / 2] -= t;
                } else {
                    b.min[face / 2] += t;
                }
            }
            if moves.iter().all(|&t| t == 0.0) {
                break;
            }
        }
    }
    // Every slab was removable: nothing survives in what is left either.
    if (0..3).any(|a| b.max[a] - b.min[a] <= 2.0 * eps) && removable(usable, &b, tolerate) {
        return Bounds::Empty;
    }
    Bounds::Search(b)
}

/// The largest inward move (to `eps`) of face `upper` of `axis` of `b`
/// such that the swept slab is removable in `split^2` pieces.
fn inward_move(
    usable: &[Usable<'_>],
    b: &Aabb,
    axis: usize,
    upper: bool,
    split: usize,
    tolerate: usize,
    eps: f64,
) -> f64 {
    let (mut ok, mut bad) = (0.0, b.max[axis] - b.min[axis]);
    let mut hints = vec![0; 1 + split * split];
    let slab = |t: f64| {
        let mut slab = *b;
        if upper {
            slab.min[axis] = b.max[axis] - t;
        } else {
            slab.max[axis] = b.min[axis] + t;
        }
        slab
    };
    while bad - ok > eps {
        let mid = 0.5 * (ok + bad);
        if removable_split(usable, &slab(mid), tolerate, axis, split, &mut hints) {
            ok = mid;
        } else {
            bad = mid;
        }
    }
    ok
}
