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
}

/// Filter the occupied bounding box `(lo, hi)` of `occ` grown by `pad`
/// voxels on every side with the separable `kernel` (x, then y, then z).
/// Outside the occupancy counts as empty; with `pad` at least the kernel
/// radius plus one the field is below any positive iso-value on the block's
/// border, so its level sets close.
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
    // Zero-initialized buffers (lazily mapped): rows never written stay 0.
    let mut rows_x = vec![0f32; plane * nz];
    let mut rows_xy = vec![0f32; plane * nz];
    let mut values = vec![0f32; plane * nz];

    // Pass x (with the copy-in of the occupancy) and pass y, per z slice;
    // each slice reports the range of rows it wrote (empty: lo > hi).
    let row_ranges: Vec<WrittenRows> = rows_xy
        .par_chunks_mut(plane)
        .zip(rows_x.par_chunks_mut(plane))
        .enumerate()
        .map(|(k, (out, tmp))| {
            let kk = k as i64 + offset[2];
            if kk < 0 || kk as usize >= occ.dims[2] {
                return WrittenRows::NONE;
            }
            let mut row = vec![0f32; nx + 2 * r];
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
                if src.iter().all(|&v| v == 0) {
                    continue;
                }
                row.iter_mut().for_each(|v| *v = 0.0);
                let at = (i0 as i64 - offset[0]) as usize + r;
                for (d, &s) in row[at..].iter_mut().zip(src) {
                    *d = f32::from(s != 0);
                }
                // Only within the kernel radius of the row's occupied
                // stretch is the filtered row non-zero (`row[i + r]` is
                // sample i, so sample `at - r + first` is the first one).
                let first = src.iter().position(|&v| v != 0).expect("occupied row");
                let last = src.iter().rposition(|&v| v != 0).expect("occupied row");
                let (from, to) = ((at + first).saturating_sub(2 * r), (at + last + 1).min(nx));
                let dst = &mut tmp[j * nx..(j + 1) * nx];
                for (i, d) in dst.iter_mut().enumerate().take(to).skip(from) {
                    *d = kernel.iter().zip(&row[i..]).map(|(w, v)| w * v).sum();
                }
                lo = lo.min(j);
                hi = hi.max(j);
                x0 = x0.min(from);
                x1 = x1.max(to);
            }
            if lo > hi {
                return WrittenRows::NONE;
            }
            // Pass y: tmp -> out, over the rows the x pass wrote, grown by r.
            let (lo, hi) = (lo.saturating_sub(r), (hi + r).min(ny - 1));
            for j in lo..=hi {
                let dst = &mut out[j * nx + x0..j * nx + x1];
                for (t, w) in kernel.iter().enumerate() {
                    let jj = j as i64 + t as i64 - r as i64;
                    if jj < 0 || jj as usize >= ny {
                        continue;
                    }
                    let src = &tmp[jj as usize * nx + x0..jj as usize * nx + x1];
                    for (d, s) in dst.iter_mut().zip(src) {
                        *d += w * s;
                    }
                }
            }
            WrittenRows { lo, hi, x0, x1 }
        })
        .collect();

    // Pass z: rows_xy -> values, per z slice, over the written rows only.
    values
        .par_chunks_mut(plane)
        .enumerate()
        .for_each(|(k, out)| {
            for (t, w) in kernel.iter().enumerate() {
                let kk = k as i64 + t as i64 - r as i64;
                if kk < 0 || kk as usize >= nz {
                    continue;
                }
                let w_rows = row_ranges[kk as usize];
                if w_rows.lo > w_rows.hi {
                    continue;
                }
                let base = kk as usize * plane;
                for j in w_rows.lo..=w_rows.hi {
                    let (a, b) = (j * nx + w_rows.x0, j * nx + w_rows.x1);
                    for (d, s) in out[a..b].iter_mut().zip(&rows_xy[base + a..base + b]) {
                        *d += w * s;
                    }
                }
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
