//! The per-frame bounding volume (thesis 4.2: shrink a large box until it
//! just encloses the 2D boxes).
//!
//! Method: start from the capture volume. For each of the six faces in
//! turn, binary-search how far the face can move inward such that the slab
//! it sweeps is *removable*: its conservative footprint
//! ([`Footprint::of_box`]) lies inside the image and misses the 2D bbox of
//! more than `tolerate` cameras, so every point of the slab is seen on
//! background by more than `tolerate` cameras and cannot survive carving.
//! Removability only grows as a slab shrinks, so the search is sound; the
//! rounds repeat (each face's slab narrows as the others move) until no
//! face moves; first with whole slabs, then with each slab split in
//! `SPLIT^2` pieces across its face (each piece may be rejected by a
//! different camera), which tightens the box to a few voxels. The result
//! contains every voxel centre carving can keep.

use super::footprint::Footprint;
use super::stage::Usable;
use crate::geometry::Aabb;
use rayon::prelude::*;

/// Search precision, as a fraction of the capture volume's longest side.
const PRECISION: f64 = 1.0 / 4096.0;
/// Most rounds over the six faces.
const MAX_ROUNDS: usize = 6;

/// True when camera `u` certainly sees every point of `slab` outside its
/// 2D bbox.
fn rejects(u: &Usable<'_>, slab: &Aabb) -> bool {
    let Footprint::Rect { x0, y0, x1, y1 } = Footprint::of_box(u.camera, u.bound, &slab.corners())
    else {
        return false;
    };
    let (w, h) = (u.camera.width as i64, u.camera.height as i64);
    if x0 < 0 || y0 < 0 || x1 >= w || y1 >= h {
        return false;
    }
    match u.silhouette.bbox {
        None => true,
        Some(b) => x1 < b.x0 as i64 || x0 > b.x1 as i64 || y1 < b.y0 as i64 || y0 > b.y1 as i64,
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

/// The tightest box found that contains every point that more than
/// `tolerate` of `usable` cameras do not certainly reject, inside
/// `volume`; `None` when the whole volume is removable (empty frame).
pub(crate) fn bounding_volume(
    usable: &[Usable<'_>],
    volume: &Aabb,
    tolerate: usize,
) -> Option<Aabb> {
    if removable(usable, volume, tolerate) {
        return None;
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
        return None;
    }
    Some(b)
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
