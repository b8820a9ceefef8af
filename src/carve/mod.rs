//! Bounding volume and silhouette carving (thesis 4.2; DESIGN.md stages
//! 2-3): the visual hull of the subject on a voxel lattice aligned to the
//! capture volume.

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
