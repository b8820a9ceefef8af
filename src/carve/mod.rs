//! Bounding volume and silhouette carving (thesis 4.2; DESIGN.md stages
//! 2-3): the visual hull of the subject on a voxel lattice aligned to the
//! capture volume.
//!
//! A voxel survives when its centre falls on foreground in every camera
//! that sees it (sees = projects inside the image; foreground within
//! [`CarveConfig::pixel_margin`] of a foreground pixel,
//! [`footprint::PixelHit`]), or in all but at most
//! [`CarveConfig::tolerate`] of them. Each frame:
//!
//! 1. `bounds`: the bounding volume, the bounds of the intersection of the
//!    cameras' 2D-bbox frusta with the capture volume (a convex
//!    polyhedron, [`crate::geometry::ConvexPolyhedron`]); when some
//!    disagreement is tolerated, the capture volume shrunk face by face by
//!    binary search while the removed slab certainly projects outside the
//!    2D bbox of more than `tolerate` cameras, plus one voxel.
//! 2. `hierarchy`: octree carving of that box against per-camera
//!    summed-area tables, with lattice lookup tables at the leaves; the
//!    straightforward per-voxel carving (`per_voxel`) is kept as the
//!    reference it must equal exactly.
//! 3. Camera consistency ([`CameraConsistency`]): which camera alone
//!    carves voxels every other camera keeps (a miscalibrated camera).
//!
//! - `footprint`: conservative pixel footprints of cells under distortion.
//! - `lattice`: the session lattice and its voxel-to-pixel tables.
//! - `sat`: summed-area tables of silhouettes.
//! - `synthetic`: exact masks of the synthetic stage (tests, benches).

mod bounds;
pub mod footprint;
mod hierarchy;
pub mod lattice;
mod per_voxel;
pub mod sat;
mod stage;
pub mod synthetic;
#[cfg(test)]
mod tests;

pub use lattice::{IndexRange, Lattice};
pub use stage::{
    CameraConsistency, CarveConfig, CarveError, Carver, Carving, DEFAULT_INCONSISTENCY,
    DEFAULT_PIXEL_MARGIN, INCONSISTENCY_FACTOR, MAX_PIXEL_MARGIN, MAX_RESOLUTION,
    MIN_INCONSISTENCY, inconsistency_threshold,
};

use crate::geometry::Point3;

/// A block of voxels with its world transform: voxel `(i, j, k)` spans
/// `origin + voxel * [i, i+1] x [j, j+1] x [k, k+1]` (world, session units),
/// so its centre is `origin + voxel * (i + 0.5, j + 0.5, k + 0.5)`.
/// `data[(k * dims[1] + j) * dims[0] + i]` is 1 when the voxel is occupied.
#[derive(Debug, Clone, PartialEq)]
pub struct Occupancy {
    /// World position of the block's minimum corner.
    pub origin: Point3,
    /// Voxel edge length, session units.
    pub voxel: f64,
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// Occupancy, x fastest, 1 = inside the visual hull.
    pub data: Vec<u8>,
}

impl Occupancy {
    /// Linear index of voxel (i, j, k).
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (k * self.dims[1] + j) * self.dims[0] + i
    }

    /// True when voxel (i, j, k) is occupied (false outside the block).
    pub fn get(&self, i: i64, j: i64, k: i64) -> bool {
        i >= 0
            && j >= 0
            && k >= 0
            && (i as usize) < self.dims[0]
            && (j as usize) < self.dims[1]
            && (k as usize) < self.dims[2]
            && self.data[self.index(i as usize, j as usize, k as usize)] != 0
    }

    /// World centre of voxel (i, j, k).
    pub fn centre(&self, i: usize, j: usize, k: usize) -> Point3 {
        Point3::new(
            self.origin.x + self.voxel * (i as f64 + 0.5),
            self.origin.y + self.voxel * (j as f64 + 0.5),
            self.origin.z + self.voxel * (k as f64 + 0.5),
        )
    }

    /// Number of occupied voxels.
    pub fn count(&self) -> usize {
        self.data.iter().filter(|&&v| v != 0).count()
    }
}
