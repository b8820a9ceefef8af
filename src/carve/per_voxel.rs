//! The straightforward carving: every voxel centre of the frame's block
//! projected into every usable camera with [`Camera::project`]
//! (through [`PixelHit::of`]). The reference the hierarchical carver must
//! equal exactly, and the baseline of `benches/carve.rs`.
//!
//! [`Camera::project`]: crate::geometry::Camera::project

use super::footprint::PixelHit;
use super::lattice::{IndexRange, Lattice};
use super::stage::{Tally, Usable};
use rayon::prelude::*;

/// Carve `range` of `lattice`: 1 where at most `tolerate` usable cameras
/// see the voxel centre on background (x fastest), tallying consistency.
pub(crate) fn carve(
    lattice: &Lattice,
    usable: &[Usable<'_>],
    range: &IndexRange,
    tolerate: usize,
    tally: &mut Tally,
) -> Vec<u8> {
    let [nx, ny, nz] = range.dims();
    let cameras = tally.alone.len();
    let slices: Vec<(Vec<u8>, Tally)> = (0..nz)
        .into_par_iter()
        .map(|k| {
            let mut data = vec![0u8; nx * ny];
            let mut t = Tally::new(cameras);
            for j in 0..ny {
                for i in 0..nx {
                    let idx = [range.lo[0] + i, range.lo[1] + j, range.lo[2] + k];
                    let centre = lattice.centre(idx);
                    let (mut rejections, mut first) = (0, 0);
                    for u in usable {
                        let hit = PixelHit::of(u.camera, &centre, lattice.margin());
                        if hit.rejects(&u.silhouette.data, u.silhouette.width) {
                            if rejections == 0 {
                                first = u.index;
                            }
                            rejections += 1;
                        }
                    }
                    data[j * nx + i] = (rejections <= tolerate) as u8;
                    t.add(1, rejections, first);
                }
            }
            (data, t)
        })
        .collect();
    let mut data = Vec::with_capacity(nx * ny * nz);
    for (slice, t) in &slices {
        data.extend_from_slice(slice);
        tally.merge(t);
    }
    data
}
