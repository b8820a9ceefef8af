//! The separable Gaussian prefilter of the occupancy (thesis 4.2: "a
//! separable Gaussian of kernel 5"): the binary visual hull becomes a smooth
//! field in `[0, 1]` whose 0.5 level is the surface. Only the occupied
//! block's bounding box plus a margin is filtered, never the whole volume.

use crate::carve::Occupancy;
use rayon::prelude::*;

/// A scalar field on a block of the occupancy lattice: sample `(i, j, k)`
/// lies at the centre of occupancy voxel `(i, j, k) + offset`.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// Occupancy voxel of sample (0, 0, 0); negative where the block
    /// extends beyond the occupancy.
    pub offset: [i64; 3],
    /// Samples along x, y, z.
    pub dims: [usize; 3],
    /// Values, x fastest.
    pub values: Vec<f32>,
}

/// The normalized 1D Gaussian of `size` taps (odd) and standard deviation
/// `sigma` (voxels).
pub fn gaussian_kernel(size: usize, sigma: f32) -> Vec<f32> {
    let r = (size / 2) as i64;
    let w: Vec<f32> = (-r..=r)
        .map(|x| (-((x * x) as f32) / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f32 = w.iter().sum();
    w.into_iter().map(|v| v / sum).collect()
}

/// The inclusive voxel bounds `(min, max)` of the occupied voxels, or `None`
/// when nothing is occupied.
pub fn occupied_bounds(occ: &Occupancy) -> Option<([usize; 3], [usize; 3])> {
    let [nx, ny, _] = occ.dims;
    if nx == 0 || ny == 0 {
        return None;
    }
    // Per z slice: the bounds of its occupied voxels.
    occ.data
        .par_chunks(nx * ny)
        .enumerate()
        .filter_map(|(k, slice)| {
            let mut b: Option<([usize; 3], [usize; 3])> = None;
            for (j, row) in slice.chunks(nx).enumerate() {
                let Some(first) = row.iter().position(|&v| v != 0) else {
                    continue;
                };
                let last = row.iter().rposition(|&v| v != 0).expect("non-empty row");
                let (lo, hi) = b.get_or_insert(([first, j, k], [last, j, k]));
                lo[0] = lo[0].min(first);
                hi[0] = hi[0].max(last);
                hi[1] = j;
            }
            b
        })
        .reduce_with(|(lo_a, hi_a), (lo_b, hi_b)| {
            (
                [0, 1, 2].map(|a| lo_a[a].min(lo_b[a])),
                [0, 1, 2].map(|a| hi_a[a].max(hi_b[a])),
            )
        })
}

/// The rows `lo..=hi` of one z slice written by the x and y passes, and
/// within them the samples `x0..x1` that may be non-zero.
#[derive(Debug, Clone, Copy)]
struct WrittenRows {
    lo: usize,
    hi: usize,
    x0: usize,
    x1: usize,
}

impl WrittenRows {
    /// A slice that was not written.
    const NONE: Self = Self {
        lo: 1,
        hi: 0,
        x0: 0,
        x1: 0,
    };

    fn is_empty(&self) -> bool {
        self.lo > self.hi
    }
}

/// Output slices per parallel task of the z pass (at least; each task
/// recomputes the kernel radius of x-y slices on either side).
const MIN_SLAB: usize = 8;

/// The block being filtered: where it sits in the occupancy and the
/// kernel.
struct Block<'a> {
    occ: &'a Occupancy,
    offset: [i64; 3],
    dims: [usize; 3],
    kernel: &'a [f32],
}

impl Block<'_> {
    /// Passes x and y of field slice `k` into `out` (a zeroed plane),
    /// using `tmp` (a zeroed plane, left zeroed) and `row` (scratch);
    /// returns the rows written.
    fn filter_xy(
        &self,
        k: usize,
        out: &mut [f32],
        tmp: &mut [f32],
        row: &mut Vec<f32>,
    ) -> WrittenRows {
        let (occ, offset, kernel) = (self.occ, self.offset, self.kernel);
        let [nx, ny, _] = self.dims;
        let r = kernel.len() / 2;
        let kk = k as i64 + offset[2];
        if kk < 0 || kk as usize >= occ.dims[2] {
            return WrittenRows::NONE;
        }
        row.clear();
        row.resize(nx + 2 * r, 0.0);
        let (mut lo, mut hi) = (usize::MAX, 0);
        let (mut x0, mut x1) = (usize::MAX, 0);
        // Occupancy columns covered by the block along x.
        let i0 = offset[0].max(0) as usize;
        let i1 = ((offset[0] + nx as i64).min(occ.dims[0] as i64)) as usize;
        for j in 0..ny {
            let jj = j as i64 + offset[1];
            if jj < 0 || jj as usize >= occ.dims[1] || i0 >= i1 {
                continue;
            }
            let src = &occ.data[occ.index(i0, jj as usize, kk as usize)..][..i1 - i0];
            let Some(first) = src.iter().position(|&v| v != 0) else {
                continue;
            };
            let last = src.iter().rposition(|&v| v != 0).expect("occupied row");
            // `row[i + r]` is sample i; only the occupied stretch is set.
            let at = (i0 as i64 - offset[0]) as usize + r;
            for (d, &v) in row[at + first..=at + last]
                .iter_mut()
                .zip(&src[first..=last])
            {
                *d = f32::from(v != 0);
            }
            // Within the kernel radius of the occupied stretch the filtered
            // row may be non-zero: samples `from..to`.
            let (from, to) = ((at + first).saturating_sub(2 * r), (at + last + 1).min(nx));
            let dst = &mut tmp[j * nx + from..j * nx + to];
            for (t, &w) in kernel.iter().enumerate() {
                for (d, &v) in dst.iter_mut().zip(&row[from + t..to + t]) {
                    *d += w * v;
                }
            }
            row[at + first..=at + last].fill(0.0);
            lo = lo.min(j);
            hi = hi.max(j);
            x0 = x0.min(from);
            x1 = x1.max(to);
        }
        if lo > hi {
            return WrittenRows::NONE;
        }
        // Pass y: tmp -> out, over the rows the x pass wrote, grown by r.
        let (ylo, yhi) = (lo.saturating_sub(r), (hi + r).min(ny - 1));
        for j in ylo..=yhi {
            let dst = &mut out[j * nx + x0..j * nx + x1];
            let t0 = r.saturating_sub(j);
            let t1 = kernel.len().min(ny + r - j);
            for (t, &w) in kernel.iter().enumerate().take(t1).skip(t0) {
                let jj = j + t - r;
                if jj < lo || jj > hi {
                    continue;
                }
                let src = &tmp[jj * nx + x0..jj * nx + x1];
                for (d, &s) in dst.iter_mut().zip(src) {
                    *d += w * s;
                }
            }
        }
        for j in lo..=hi {
            tmp[j * nx + x0..j * nx + x1].fill(0.0);
        }
        WrittenRows {
            lo: ylo,
            hi: yhi,
            x0,
            x1,
        }
    }
}

/// Filter the occupied bounding box `(lo, hi)` of `occ` grown by `pad`
/// voxels on every side with the separable `kernel` (x, then y, then z).
/// Outside the occupancy counts as empty; with `pad` at least the kernel
/// radius plus one the field is below any positive iso-value on the block's
/// border, so its level sets close.
///
/// Speed: the z pass runs in parallel over slabs of output slices; each
/// slab filters the x-y slices it needs (its own plus the kernel radius on
/// either side) into a small ring of planes, so the only full-size buffer
/// is the output; within a slice only the rows and columns near occupied
/// voxels are visited, in vectorizable multiply-add loops.
pub fn prefilter(
    occ: &Occupancy,
    (lo, hi): ([usize; 3], [usize; 3]),
    pad: usize,
    kernel: &[f32],
) -> Field {
    let offset = lo.map(|v| v as i64 - pad as i64);
    let dims = [0, 1, 2].map(|a| hi[a] - lo[a] + 1 + 2 * pad);
    let [nx, ny, nz] = dims;
    let plane = nx * ny;
    let r = kernel.len() / 2;
    let taps = kernel.len();
    let block = Block {
        occ,
        offset,
        dims,
        kernel,
    };
    // Zero-initialized (lazily mapped): samples never written stay 0.
    let mut values = vec![0f32; plane * nz];
    let slab = MIN_SLAB.max(nz.div_ceil(2 * rayon::current_num_threads().max(1)));
    values
        .par_chunks_mut(plane * slab)
        .enumerate()
        .for_each(|(c, out)| {
            let k0 = c * slab;
            let k1 = (k0 + slab).min(nz);
            let mut ring: Vec<(Vec<f32>, WrittenRows)> = (0..taps)
                .map(|_| (vec![0f32; plane], WrittenRows::NONE))
                .collect();
            let mut tmp = vec![0f32; plane];
            let mut row = Vec::new();
            // Field slice s lives in ring slot s % taps once filtered.
            let first = k0.saturating_sub(r);
            let last = (k1 + r).min(nz);
            // Output slice o from the x-y slices o-r..=o+r (clipped to the
            // block), all in the ring when it is called.
            let emit = |o: usize, ring: &[(Vec<f32>, WrittenRows)], out: &mut [f32]| {
                let dst = &mut out[(o - k0) * plane..(o - k0 + 1) * plane];
                for (t, &w) in kernel.iter().enumerate() {
                    let Some(src_k) = (o + t).checked_sub(r) else {
                        continue;
                    };
                    if src_k >= nz {
                        continue;
                    }
                    let (src, wr) = &ring[src_k % taps];
                    if wr.is_empty() {
                        continue;
                    }
                    for j in wr.lo..=wr.hi {
                        let (a, b) = (j * nx + wr.x0, j * nx + wr.x1);
                        for (d, &v) in dst[a..b].iter_mut().zip(&src[a..b]) {
                            *d += w * v;
                        }
                    }
                }
            };
            for s in first..last {
                let (buf, written) = &mut ring[s % taps];
                if !written.is_empty() {
                    for j in written.lo..=written.hi {
                        buf[j * nx + written.x0..j * nx + written.x1].fill(0.0);
                    }
                }
                *written = block.filter_xy(s, buf, &mut tmp, &mut row);
                if s >= k0 + r && s - r < k1 {
                    emit(s - r, &ring, out);
                }
            }
            // The last slices, whose upper inputs are past the block.
            for o in last.saturating_sub(r).max(k0)..k1 {
                emit(o, &ring, out);
            }
        });
    Field {
        offset,
        dims,
        values,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point3;

    fn single_voxel() -> Occupancy {
        let mut data = vec![0u8; 27];
        data[13] = 1;
        Occupancy {
            origin: Point3::origin(),
            voxel: 1.0,
            dims: [3, 3, 3],
            data,
        }
    }

    #[test]
    fn the_kernel_is_normalized_symmetric_and_peaks_in_the_middle() {
        let k = gaussian_kernel(5, 1.0);
        assert_eq!(k.len(), 5);
        assert!((k.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert_eq!(k[0], k[4]);
        assert_eq!(k[1], k[3]);
        assert!(k[2] > k[1] && k[1] > k[0]);
    }

    #[test]
    fn a_single_voxel_spreads_into_the_outer_product_of_the_kernel() {
        let occ = single_voxel();
        let bounds = occupied_bounds(&occ).expect("occupied");
        assert_eq!(bounds, ([1; 3], [1; 3]));
        let k = gaussian_kernel(5, 1.0);
        let f = prefilter(&occ, bounds, 3, &k);
        assert_eq!(f.dims, [7, 7, 7]);
        assert_eq!(f.offset, [-2, -2, -2]);
        let total: f32 = f.values.iter().sum();
        assert!((total - 1.0).abs() < 1e-5, "mass {total}");
        let at = |i: usize, j: usize, k: usize| f.values[(k * 7 + j) * 7 + i];
        assert!((at(3, 3, 3) - k[2] * k[2] * k[2]).abs() < 1e-7);
        assert!((at(4, 3, 2) - k[3] * k[2] * k[1]).abs() < 1e-7);
        // The border, pad 3 > radius 2, is exactly empty.
        assert_eq!(at(0, 3, 3), 0.0);
        assert_eq!(at(3, 6, 3), 0.0);
    }

    #[test]
    fn the_separable_filter_equals_the_direct_3d_convolution() {
        // A scattered pattern with rows of different occupied stretches.
        let dims = [9, 7, 6];
        let mut occ = Occupancy {
            origin: Point3::origin(),
            voxel: 1.0,
            dims,
            data: vec![0; 9 * 7 * 6],
        };
        for (n, v) in occ.data.iter_mut().enumerate() {
            *v = u8::from((n * 7919) % 11 < 3);
        }
        let k = gaussian_kernel(5, 1.0);
        let bounds = occupied_bounds(&occ).expect("occupied");
        let f = prefilter(&occ, bounds, 3, &k);
        let [fx, fy, fz] = f.dims;
        for z in 0..fz {
            for y in 0..fy {
                for x in 0..fx {
                    let p = [x, y, z].map(|v| v as i64);
                    let mut direct = 0f32;
                    for dz in -2i64..=2 {
                        for dy in -2i64..=2 {
                            for dx in -2i64..=2 {
                                let q = [p[0] + dx, p[1] + dy, p[2] + dz];
                                let (i, j, kk) =
                                    (q[0] + f.offset[0], q[1] + f.offset[1], q[2] + f.offset[2]);
                                if occ.get(i, j, kk) {
                                    direct += k[(dx + 2) as usize]
                                        * k[(dy + 2) as usize]
                                        * k[(dz + 2) as usize];
                                }
                            }
                        }
                    }
                    let got = f.values[(z * fy + y) * fx + x];
                    assert!(
                        (got - direct).abs() < 1e-5,
                        "sample {x} {y} {z}: {got} vs {direct}"
                    );
                }
            }
        }
    }

    #[test]
    fn an_empty_occupancy_has_no_bounds() {
        let mut occ = single_voxel();
        occ.data.iter_mut().for_each(|v| *v = 0);
        assert_eq!(occupied_bounds(&occ), None);
    }
}
