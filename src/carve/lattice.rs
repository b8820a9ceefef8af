//! The session's voxel lattice (thesis 4.2): one voxel size for the whole
//! session, aligned to the capture volume's minimum corner, so every
//! frame's bounding volume is an integer sub-block; and the per-camera
//! voxel-to-pixel lookup tables, built lazily per block of
//! [`LUT_BLOCK`]^3 voxels the first time a carving needs that block, then
//! reused by every later frame (no projection per frame).
//!
//! Memory: 4 bytes per camera per voxel of every block ever touched at the
//! finest level (only blocks near the subject's surface are); at most
//! `4 * cameras * dims[0] * dims[1] * dims[2]` bytes (e.g. 20 cameras and a
//! 160^3 lattice: 330 MB worst case; a walking quadruped touches a few
//! percent of it), plus 40 bytes per camera per lattice point at
//! [`CORNER_STEP`] spacing whose projection a cell corner needed (about
//! 1 MB per 20 cameras and 1000 points). Measured on the bench frame
//! (20 cameras, 640x480, quadruped, 116x45x129 block): 23 MB.
//! [`Lattice::table_bytes`] reports the current figure.

use super::CarveError;
use super::footprint::{CornerView, PixelHit};
use crate::geometry::{Aabb, Camera, Point3};
use std::sync::OnceLock;

/// Edge of a lookup-table block, voxels.
pub const LUT_BLOCK: usize = 8;
/// Spacing of the lattice points whose projections
/// `Lattice::cell_corner` keeps, voxels (the hierarchical carver's leaf
/// cell, dividing [`LUT_BLOCK`]).
pub const CORNER_STEP: usize = 4;
/// Widest aligned cell, in corner steps, whose corners
/// `Lattice::cell_corner` serves (cells may overhang the lattice's far
/// faces by up to this).
pub const MAX_CELL_STEPS: usize = 8;
const _: () = assert!(LUT_BLOCK.is_multiple_of(CORNER_STEP));
/// Largest lattice extent along one axis, voxels (bounds the bookkeeping:
/// two lazy slots per block, ~48 MB at 1024^3).
pub const MAX_DIM: usize = 1024;

/// A half-open range of lattice indices `[lo, hi)` per axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IndexRange {
    /// First index per axis.
    pub lo: [usize; 3],
    /// One past the last index per axis.
    pub hi: [usize; 3],
}

impl IndexRange {
    /// Voxels along each axis.
    pub fn dims(&self) -> [usize; 3] {
        [0, 1, 2].map(|a| self.hi[a].saturating_sub(self.lo[a]))
    }

    /// Number of voxels.
    pub fn len(&self) -> usize {
        self.dims().iter().product()
    }

    /// True when the range holds no voxel.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The voxel lattice of a session: voxel `(i, j, k)` spans
/// `origin + voxel * [i, i+1] x [j, j+1] x [k, k+1]` (world, session
/// units), `origin` = the capture volume's minimum corner.
#[derive(Debug)]
pub struct Lattice {
    origin: Point3,
    voxel: f64,
    dims: [usize; 3],
    blocks: [usize; 3],
    cameras: usize,
    margin: f64,
    tables: Vec<OnceLock<Box<[PixelHit]>>>,
    /// Per lattice point `CORNER_STEP * b`, how each camera sees it;
    /// built on first use.
    corners: Vec<OnceLock<Box<[Option<CornerView>]>>>,
}

impl Lattice {
    /// The lattice of edge `voxel` covering `volume`, with lookup tables
    /// for `cameras` cameras and the foreground rule of pixel margin
    /// `margin` ([`PixelHit`]; checked by the carver's configuration).
    /// Rejects a voxel that is not positive and finite, and lattices over
    /// [`MAX_DIM`] voxels along an axis.
    pub fn new(volume: &Aabb, voxel: f64, cameras: usize, margin: f64) -> Result<Self, CarveError> {
        if !(voxel.is_finite() && voxel > 0.0) {
            return Err(CarveError::Config {
                field: "voxel",
                problem: format!("{voxel} must be positive and finite"),
            });
        }
        let size = volume.size();
        let dims = size.map(|s| ((s / voxel).ceil() as usize).max(1));
        if dims.iter().any(|&d| d > MAX_DIM) {
            return Err(CarveError::Config {
                field: "voxel",
                problem: format!(
                    "{voxel} gives a lattice of {dims:?} voxels over the capture volume (at most {MAX_DIM} per axis)"
                ),
            });
        }
        let blocks = dims.map(|d| d.div_ceil(LUT_BLOCK));
        let tables = (0..blocks.iter().product::<usize>())
            .map(|_| OnceLock::new())
            .collect();
        let corners = (0..dims
            .iter()
            .map(|d| d.div_ceil(CORNER_STEP) + MAX_CELL_STEPS + 1)
            .product::<usize>())
            .map(|_| OnceLock::new())
            .collect();
        Ok(Self {
            origin: Point3::from(volume.min),
            voxel,
            dims,
            blocks,
            cameras,
            margin,
            tables,
            corners,
        })
    }

    /// The pixel margin of the foreground rule its tables were built for
    /// ([`PixelHit::of`]).
    pub fn margin(&self) -> f64 {
        self.margin
    }

    /// World position of voxel (0, 0, 0)'s minimum corner.
    pub fn origin(&self) -> Point3 {
        self.origin
    }

    /// Voxel edge, session units.
    pub fn voxel(&self) -> f64 {
        self.voxel
    }

    /// Voxels along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// World centre of voxel `idx` (the point every carving path tests).
    #[inline]
    pub fn centre(&self, idx: [usize; 3]) -> Point3 {
        Point3::new(
            self.origin.x + self.voxel * (idx[0] as f64 + 0.5),
            self.origin.y + self.voxel * (idx[1] as f64 + 0.5),
            self.origin.z + self.voxel * (idx[2] as f64 + 0.5),
        )
    }

    /// World corner `origin + voxel * idx` (lattice point `idx`).
    #[inline]
    pub fn corner(&self, idx: [usize; 3]) -> Point3 {
        Point3::new(
            self.origin.x + self.voxel * idx[0] as f64,
            self.origin.y + self.voxel * idx[1] as f64,
            self.origin.z + self.voxel * idx[2] as f64,
        )
    }

    /// The 8 world corners of the voxels `range`.
    pub fn range_corners(&self, range: &IndexRange) -> [Point3; 8] {
        let (a, b) = (self.corner(range.lo), self.corner(range.hi));
        Aabb::new(a.into(), b.into()).corners()
    }

    /// The voxels that intersect `bounds`, clipped to the lattice.
    pub fn range_of(&self, bounds: &Aabb) -> IndexRange {
        let lo = [0, 1, 2].map(|a| {
            let t = ((bounds.min[a] - self.origin[a]) / self.voxel).floor();
            (t.max(0.0) as usize).min(self.dims[a])
        });
        let hi = [0, 1, 2].map(|a| {
            let t = ((bounds.max[a] - self.origin[a]) / self.voxel).ceil();
            (t.max(0.0) as usize).min(self.dims[a]).max(lo[a])
        });
        IndexRange { lo, hi }
    }

    /// The lookup table of block `block` (block coordinates, voxel
    /// `block * LUT_BLOCK + local`): entry `local_index * cameras + c` is
    /// how camera `c` sees the voxel centre ([`PixelHit::of`] with the
    /// lattice's margin). Built
    /// on first use. `cameras` must be the lattice's cameras.
    pub(crate) fn table(&self, cameras: &[Camera], block: [usize; 3]) -> &[PixelHit] {
        let id = (block[2] * self.blocks[1] + block[1]) * self.blocks[0] + block[0];
        self.tables[id].get_or_init(|| {
            let n = LUT_BLOCK * LUT_BLOCK * LUT_BLOCK;
            let mut table = vec![PixelHit::UNSEEN; n * self.cameras];
            for (local, entries) in table.chunks_exact_mut(self.cameras).enumerate() {
                let idx = [
                    block[0] * LUT_BLOCK + local % LUT_BLOCK,
                    block[1] * LUT_BLOCK + (local / LUT_BLOCK) % LUT_BLOCK,
                    block[2] * LUT_BLOCK + local / (LUT_BLOCK * LUT_BLOCK),
                ];
                if (0..3).any(|a| idx[a] >= self.dims[a]) {
                    continue;
                }
                let centre = self.centre(idx);
                for (entry, cam) in entries.iter_mut().zip(cameras) {
                    *entry = PixelHit::of(cam, &centre, self.margin);
                }
            }
            table.into_boxed_slice()
        })
    }

    /// How every camera sees lattice point `CORNER_STEP * b` (each
    /// coordinate of `b` at most `dims / CORNER_STEP` rounded up plus
    /// [`MAX_CELL_STEPS`]). Built on
    /// first use. `cameras` must be the lattice's cameras.
    pub(crate) fn cell_corner(&self, cameras: &[Camera], b: [usize; 3]) -> &[Option<CornerView>] {
        let n = self
            .dims
            .map(|d| d.div_ceil(CORNER_STEP) + MAX_CELL_STEPS + 1);
        let id = (b[2] * n[1] + b[1]) * n[0] + b[0];
        self.corners[id].get_or_init(|| {
            let p = self.corner(b.map(|v| v * CORNER_STEP));
            cameras.iter().map(|c| CornerView::of(c, &p)).collect()
        })
    }

    /// Bytes held by the lookup tables built so far.
    pub fn table_bytes(&self) -> usize {
        self.tables
            .iter()
            .filter_map(|t| t.get())
            .map(|t| t.len() * std::mem::size_of::<PixelHit>())
            .sum::<usize>()
            + self
                .corners
                .iter()
                .filter_map(|t| t.get())
                .map(|t| t.len() * std::mem::size_of::<Option<CornerView>>())
                .sum::<usize>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_boxes_are_sub_blocks_aligned_to_the_volume() {
        let volume = Aabb::new([-0.5, -0.5, 0.0], [0.5, 0.5, 1.0]);
        let lattice = Lattice::new(&volume, 0.01, 2, 0.0).unwrap();
        assert_eq!(lattice.dims(), [100, 100, 100]);
        let r = lattice.range_of(&Aabb::new([-0.105, 0.0, 0.2], [0.1, 0.2, 2.0]));
        assert_eq!(r.lo, [39, 50, 20]);
        assert_eq!(r.hi, [60, 70, 100]);
        let c = lattice.centre([0, 0, 0]);
        assert!((c - Point3::new(-0.495, -0.495, 0.005)).norm() < 1e-12);
        assert!(Lattice::new(&volume, 0.0, 2, 0.0).is_err());
        assert!(Lattice::new(&volume, 1e-4, 2, 0.0).is_err());
    }
}
