//! Marching cubes over a [`Field`] (Lorensen and Cline 1987) with the
//! derived, face-consistent case table of [`super::table`]. One vertex per
//! lattice edge that the level set crosses, shared by every triangle that
//! uses it, so the output is an indexed, watertight mesh.
//!
//! The field is first reduced to one inside bit per lattice point (rows of
//! 64-bit words), so whole words of points far from the surface (all
//! inside or all outside) are skipped with a few bit operations, and only
//! crossed edges and straddling cubes are visited. Both passes run in
//! parallel over z slabs: vertices per slice of lattice points (x, y edges
//! in the slice and z edges to the next), then triangles per layer of
//! cubes, joined by the prefix sums of the slices' vertex counts.

use super::filter::Field;
use super::table::{CENTRE, EDGES, corner_offset, edge_axis, table};
use rayon::prelude::*;

/// The level set `value = iso` of `field` (inside where `value > iso`),
/// vertices in lattice coordinates of the field (sample `(i, j, k)` at
/// `(i, j, k)`), triangles counter-clockwise seen from the outside.
pub fn march(field: &Field, iso: f32) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let [nx, ny, nz] = field.dims;
    let plane = nx * ny;
    let v = &field.values;
    if nx < 2 || ny < 2 || nz < 2 {
        return (Vec::new(), Vec::new());
    }
    let inside = InsideBits::new(field, iso);
    let words = inside.words;
    // Per slice of lattice points: the crossed edges' keys
    // `(j * nx + i) * 3 + axis` in increasing order (the edge leaving point
    // (i, j, k) along axis), their vertices in the same order, and where
    // each row j's keys start (ny + 1 entries), so a lookup searches one
    // row's few crossings.
    let slices: Vec<Slice> = (0..nz)
        .into_par_iter()
        .map(|k| {
            let mut keys = Vec::new();
            let mut out = Vec::new();
            let mut rows = Vec::with_capacity(ny + 1);
            let base = k * plane;
            for j in 0..ny {
                rows.push(keys.len() as u32);
                let a = inside.row(j, k);
                let b = (j + 1 < ny).then(|| inside.row(j + 1, k));
                let c = (k + 1 < nz).then(|| inside.row(j, k + 1));
                for w in 0..words {
                    // Bit i: the edge leaving point i along x, y, z crosses.
                    let cx = (a[w] ^ shifted(a, w)) & inside.edge_mask[w];
                    let cy = b.map_or(0, |b| a[w] ^ b[w]);
                    let cz = c.map_or(0, |c| a[w] ^ c[w]);
                    let mut any = cx | cy | cz;
                    while any != 0 {
                        let bit = any.trailing_zeros() as usize;
                        any &= any - 1;
                        let i = w * 64 + bit;
                        let p = base + j * nx + i;
                        for (axis, crossed, q) in
                            [(0, cx, p + 1), (1, cy, p + nx), (2, cz, p + plane)]
                        {
                            if crossed >> bit & 1 == 0 {
                                continue;
                            }
                            let (a, b) = (v[p], v[q]);
                            let t = (iso - a) / (b - a);
                            let mut pos = [i as f32, j as f32, k as f32];
                            pos[axis] += t;
                            out.push(pos);
                            keys.push(((j * nx + i) * 3 + axis) as u32);
                        }
                    }
                }
            }
            rows.push(keys.len() as u32);
            Slice {
                keys,
                vertices: out,
                rows,
            }
        })
        .collect();
    let mut slice_start = Vec::with_capacity(nz + 1);
    let mut total = 0u32;
    for s in &slices {
        slice_start.push(total);
        total += s.vertices.len() as u32;
    }
    let vertices: Vec<[f32; 3]> = slices
        .iter()
        .flat_map(|s| s.vertices.iter().copied())
        .collect();
    let cases = table();
    // For each cube edge: lattice offset of its lower corner and axis.
    let edge_offsets: [([usize; 3], usize); 12] =
        std::array::from_fn(|e| (corner_offset(EDGES[e].0), edge_axis(e)));
    // Per layer of cubes: triangles (polygon-centre vertices flagged by
    // CENTRE_FLAG | layer-local index) and the added centre vertices.
    let layers: Vec<Layer> = (0..nz - 1)
        .into_par_iter()
        .map(|k| {
            let mut triangles = Vec::new();
            let mut centres: Vec<[f32; 3]> = Vec::new();
            for j in 0..ny - 1 {
                // The four rows of corners of this row of cubes.
                let corner_rows = [
                    inside.row(j, k),
                    inside.row(j + 1, k),
                    inside.row(j, k + 1),
                    inside.row(j + 1, k + 1),
                ];
                for w in 0..words {
                    let (mut all, mut any) = (u64::MAX, 0u64);
                    for r in &corner_rows {
                        let (lo, hi) = (r[w], shifted(r, w));
                        all &= lo & hi;
                        any |= lo | hi;
                    }
                    // Bit i: cube i has corners on both sides.
                    let mut active = (any & !all) & inside.edge_mask[w];
                    while active != 0 {
                        let bit = active.trailing_zeros() as usize;
                        active &= active - 1;
                        let i = w * 64 + bit;
                        let mut case = 0u8;
                        for c in 0..8u8 {
                            let [dx, dy, dz] = corner_offset(c);
                            let r = corner_rows[dy + 2 * dz];
                            let b = i + dx;
                            if r[b / 64] >> (b % 64) & 1 == 1 {
                                case |= 1 << c;
                            }
                        }
                        let vertex_of = |e: u8| {
                            let ([dx, dy, dz], axis) = edge_offsets[e as usize];
                            let kk = k + dz;
                            let key = (((j + dy) * nx + i + dx) * 3 + axis) as u32;
                            let slice = &slices[kk];
                            let (a, b) =
                                (slice.rows[j + dy] as usize, slice.rows[j + dy + 1] as usize);
                            let local = slice.keys[a..b]
                                .binary_search(&key)
                                .expect("a crossed edge has a vertex");
                            slice_start[kk] + (a + local) as u32
                        };
                        let entry = cases.case(case);
                        let first_centre = centres.len() as u32;
                        for polygon in &entry.centres {
                            let mut c = [0f32; 3];
                            for &e in polygon {
                                let q = vertices[vertex_of(e) as usize];
                                (0..3).for_each(|a| c[a] += q[a]);
                            }
                            centres.push(c.map(|x| x / polygon.len() as f32));
                        }
                        for tri in &entry.triangles {
                            triangles.push(tri.map(|e| {
                                if e >= CENTRE {
                                    CENTRE_FLAG | (first_centre + (e - CENTRE) as u32)
                                } else {
                                    vertex_of(e)
                                }
                            }));
                        }
                    }
                }
            }
            (triangles, centres)
        })
        .collect();
    let mut vertices = vertices;
    let mut triangles = Vec::with_capacity(layers.iter().map(|l| l.0.len()).sum());
    for (layer_triangles, centres) in layers {
        let base = vertices.len() as u32;
        triangles.extend(layer_triangles.into_iter().map(|t| {
            t.map(|v| {
                if v & CENTRE_FLAG != 0 {
                    base + (v & !CENTRE_FLAG)
                } else {
                    v
                }
            })
        }));
        vertices.extend(centres);
    }
    (vertices, triangles)
}

/// Which lattice points of a field are inside (`value > iso`), one bit per
/// point: rows of `words` 64-bit words, row `(j, k)` at `(k * ny + j) *
/// words`, bit `i % 64` of word `i / 64` for point i; bits past `nx` are 0.
struct InsideBits {
    bits: Vec<u64>,
    words: usize,
    ny: usize,
    /// Per word, the bits i with i + 1 < nx (edges and cubes along x).
    edge_mask: Vec<u64>,
}

impl InsideBits {
    fn new(field: &Field, iso: f32) -> Self {
        let [nx, ny, nz] = field.dims;
        let words = nx.div_ceil(64);
        let mut bits = vec![0u64; words * ny * nz];
        bits.par_chunks_mut(words * ny)
            .zip(field.values.par_chunks(nx * ny))
            .for_each(|(out, slice)| {
                for (row_bits, row) in out.chunks_mut(words).zip(slice.chunks(nx)) {
                    for (w, chunk) in row_bits.iter_mut().zip(row.chunks(64)) {
                        let mut word = 0u64;
                        for (b, &x) in chunk.iter().enumerate() {
                            word |= u64::from(x > iso) << b;
                        }
                        *w = word;
                    }
                }
            });
        let edge_mask = (0..words)
            .map(|w| {
                let valid = (nx - 1).saturating_sub(w * 64).min(64);
                if valid == 64 {
                    u64::MAX
                } else {
                    (1u64 << valid) - 1
                }
            })
            .collect();
        Self {
            bits,
            words,
            ny,
            edge_mask,
        }
    }

    /// The words of row `(j, k)`.
    #[inline]
    fn row(&self, j: usize, k: usize) -> &[u64] {
        let at = (k * self.ny + j) * self.words;
        &self.bits[at..at + self.words]
    }
}

/// Word `w` of `row` shifted down by one point: bit i is point i + 1.
#[inline]
fn shifted(row: &[u64], w: usize) -> u64 {
    let next = row.get(w + 1).map_or(0, |&n| n << 63);
    row[w] >> 1 | next
}

/// One slice of lattice points' crossed edges (see [`march`]).
struct Slice {
    keys: Vec<u32>,
    vertices: Vec<[f32; 3]>,
    rows: Vec<u32>,
}

/// One layer of cubes' triangles and added polygon-centre vertices.
type Layer = (Vec<[u32; 3]>, Vec<[f32; 3]>);

/// Marks a triangle corner as a layer-local polygon-centre vertex.
const CENTRE_FLAG: u32 = 1 << 31;
