//! Marching cubes over a [`Field`] (Lorensen and Cline 1987) with the
//! derived, face-consistent case table of [`super::table`]. One vertex per
//! lattice edge that the level set crosses, shared by every triangle that
//! uses it, so the output is an indexed, watertight mesh.
//!
//! Both passes run in parallel over z slabs: vertices per slice of lattice
//! points (x, y edges in the slice and z edges to the next), then triangles
//! per layer of cubes, joined by the prefix sums of the slices' vertex
//! counts.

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
    // Per row (j, k) of lattice points: the first and last point inside
    // (`None` when the row is all outside), so only the stretch of a row
    // near the surface is visited.
    let row_inside: Vec<Option<(usize, usize)>> = (0..ny * nz)
        .into_par_iter()
        .map(|row| {
            let vals = &v[row * nx..(row + 1) * nx];
            let first = vals.iter().position(|&x| x > iso)?;
            let last = vals.iter().rposition(|&x| x > iso).expect("one inside");
            Some((first, last))
        })
        .collect();
    // The points `i` of row (j, k) whose edges or cubes towards the rows
    // `rows` may cross the surface: from one before the first inside point
    // to the last inside point (or an empty range).
    let stretch = |rows: &[(usize, usize)], limit: usize| {
        let mut lo = usize::MAX;
        let mut hi = 0;
        for &(j, k) in rows {
            if let Some((first, last)) = row_inside[k * ny + j] {
                lo = lo.min(first.saturating_sub(1));
                hi = hi.max(last + 1);
            }
        }
        lo..hi.min(limit)
    };
    // Per slice of lattice points: the crossed edges' keys
    // `(j * nx + i) * 3 + axis` in increasing order (the edge leaving point
    // (i, j, k) along axis) and their vertices, in the same order.
    let slices: Vec<(Vec<u32>, Vec<[f32; 3]>)> = (0..nz)
        .into_par_iter()
        .map(|k| {
            let mut keys = Vec::new();
            let mut out = Vec::new();
            let base = k * plane;
            for j in 0..ny {
                let rows = [(j, k), ((j + 1).min(ny - 1), k), (j, (k + 1).min(nz - 1))];
                for i in stretch(&rows, nx) {
                    let p = base + j * nx + i;
                    let a = v[p];
                    let a_in = a > iso;
                    let neighbours = [
                        (i + 1 < nx).then(|| p + 1),
                        (j + 1 < ny).then(|| p + nx),
                        (k + 1 < nz).then(|| p + plane),
                    ];
                    for (axis, q) in neighbours.into_iter().enumerate() {
                        let Some(q) = q else { continue };
                        let b = v[q];
                        if (b > iso) == a_in {
                            continue;
                        }
                        let t = (iso - a) / (b - a);
                        let mut pos = [i as f32, j as f32, k as f32];
                        pos[axis] += t;
                        out.push(pos);
                        keys.push(((j * nx + i) * 3 + axis) as u32);
                    }
                }
            }
            (keys, out)
        })
        .collect();
    let mut slice_start = Vec::with_capacity(nz + 1);
    let mut total = 0u32;
    for (_, s) in &slices {
        slice_start.push(total);
        total += s.len() as u32;
    }
    let vertices: Vec<[f32; 3]> = slices.iter().flat_map(|(_, s)| s.iter().copied()).collect();
    let cases = table();
    // For each cube edge: lattice offset of its lower corner and axis.
    let edge_offsets: [([usize; 3], usize); 12] =
        std::array::from_fn(|e| (corner_offset(EDGES[e].0), edge_axis(e)));
    let corner_offsets: [usize; 8] = std::array::from_fn(|c| {
        let [dx, dy, dz] = corner_offset(c as u8);
        dz * plane + dy * nx + dx
    });
    // Per layer of cubes: triangles (polygon-centre vertices flagged by
    // CENTRE_FLAG | layer-local index) and the added centre vertices.
    let layers: Vec<Layer> = (0..nz - 1)
        .into_par_iter()
        .map(|k| {
            let mut triangles = Vec::new();
            let mut centres: Vec<[f32; 3]> = Vec::new();
            for j in 0..ny - 1 {
                let rows = [(j, k), (j + 1, k), (j, k + 1), (j + 1, k + 1)];
                for i in stretch(&rows, nx - 1) {
                    let p = k * plane + j * nx + i;
                    let mut case = 0u8;
                    for (c, off) in corner_offsets.iter().enumerate() {
                        if v[p + off] > iso {
                            case |= 1 << c;
                        }
                    }
                    if case == 0 || case == 255 {
                        continue;
                    }
                    let vertex_of = |e: u8| {
                        let ([dx, dy, dz], axis) = edge_offsets[e as usize];
                        let kk = k + dz;
                        let key = (((j + dy) * nx + i + dx) * 3 + axis) as u32;
                        let local = slices[kk]
                            .0
                            .binary_search(&key)
                            .expect("a crossed edge has a vertex");
                        slice_start[kk] + local as u32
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

/// One layer of cubes' triangles and added polygon-centre vertices.
type Layer = (Vec<[u32; 3]>, Vec<[f32; 3]>);

/// Marks a triangle corner as a layer-local polygon-centre vertex.
const CENTRE_FLAG: u32 = 1 << 31;
