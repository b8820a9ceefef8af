//! The marching-cubes case table, derived rather than typed in: for each of
//! the 256 inside/outside patterns of a cube's corners, the surface's
//! intersection with every cube face is a set of directed segments between
//! edge crossings, and the segments chain into closed polygons that are
//! fanned into triangles (Lorensen and Cline 1987, with the face-consistent
//! resolution of the ambiguous faces of Nielson and Hamann 1991).
//!
//! Ambiguous faces (two diagonal corners inside, the other two outside) are
//! always resolved the same way: the inside corners are separated. The
//! decision depends on the face alone, so the two cubes sharing a face cut
//! it by the same segments, traversed in opposite directions: the mesh is
//! closed, edge-manifold and consistently oriented by construction (each
//! crossing lies on two faces of a cube and so has one incoming and one
//! outgoing segment, which makes the chains closed polygons).
//!
//! Conventions: corner `c` (0..8) sits at offset `(c & 1, c >> 1 & 1, c >> 2 & 1)`;
//! pattern bit `c` is set when corner `c` is inside; [`EDGES`] lists the 12
//! cube edges as corner pairs.

use std::sync::OnceLock;

/// The 12 cube edges as (lower corner, upper corner); they differ in one
/// bit, the edge's axis.
pub const EDGES: [(u8, u8); 12] = [
    (0, 1),
    (2, 3),
    (4, 5),
    (6, 7),
    (0, 2),
    (1, 3),
    (4, 6),
    (5, 7),
    (0, 4),
    (1, 5),
    (2, 6),
    (3, 7),
];

/// Offset of corner `c` within its cube.
pub fn corner_offset(c: u8) -> [usize; 3] {
    [
        (c & 1) as usize,
        (c >> 1 & 1) as usize,
        (c >> 2 & 1) as usize,
    ]
}

/// Axis (0 = x, 1 = y, 2 = z) of cube edge `e`.
pub fn edge_axis(e: usize) -> usize {
    let (a, b) = EDGES[e];
    (a ^ b).trailing_zeros() as usize
}

/// The cube edge joining corners `a` and `b`, if they are adjacent.
fn edge_between(a: u8, b: u8) -> Option<usize> {
    EDGES
        .iter()
        .position(|&(p, q)| (p, q) == (a.min(b), a.max(b)))
}

/// First "edge" id of the polygon-centre vertices: a triangle corner
/// `CENTRE + n` is the centre of polygon `n` of the case (see
/// [`CaseTable::centres`]).
pub const CENTRE: u8 = 12;

/// Triangles of one pattern.
#[derive(Debug, Clone, Default)]
pub struct Case {
    /// Triangles as triples of cube edges (or `CENTRE + n`),
    /// counter-clockwise seen from outside (the side of the outside corners).
    pub triangles: Vec<[u8; 3]>,
    /// Polygons fanned around an added centre vertex (the mean of their
    /// crossings), as their cube edges.
    pub centres: Vec<Vec<u8>>,
}

/// Triangles of every pattern.
pub struct CaseTable {
    cases: Vec<Case>,
}

impl CaseTable {
    /// The triangles of pattern `case`.
    pub fn case(&self, case: u8) -> &Case {
        &self.cases[case as usize]
    }
}

/// True when cube edges `e` and `f` lie on a common cube face.
fn share_face(e: usize, f: usize) -> bool {
    (0..3).any(|axis| {
        (0..2u8).any(|side| {
            let on = |e: usize| {
                let (a, b) = EDGES[e];
                edge_axis(e) != axis && (a >> axis & 1) == side && (b >> axis & 1) == side
            };
            on(e) && on(f)
        })
    })
}

/// The table, built once on first use.
pub fn table() -> &'static CaseTable {
    static TABLE: OnceLock<CaseTable> = OnceLock::new();
    TABLE.get_or_init(|| CaseTable {
        cases: (0..=255u8).map(case_triangles).collect(),
    })
}

fn position(c: u8) -> [f64; 3] {
    corner_offset(c).map(|v| v as f64)
}

fn midpoint(e: usize) -> [f64; 3] {
    let (a, b) = EDGES[e];
    let (p, q) = (position(a), position(b));
    [
        0.5 * (p[0] + q[0]),
        0.5 * (p[1] + q[1]),
        0.5 * (p[2] + q[2]),
    ]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Directed segments of `case` on every cube face: `next[e] = f` when the
/// surface, crossing the face, runs from the crossing on edge `e` to the
/// crossing on edge `f` with the inside on its right seen from outside the
/// cube (which makes the chained polygons counter-clockwise seen from the
/// outside of the surface).
fn face_segments(case: u8) -> [Option<usize>; 12] {
    let inside = |c: u8| case >> c & 1 == 1;
    let mut next = [None; 12];
    for axis in 0..3u8 {
        let (u, v) = match axis {
            0 => (1u8, 2u8),
            1 => (0, 2),
            _ => (0, 1),
        };
        for side in 0..2u8 {
            let base = side << axis;
            // The face's corners in cyclic order.
            let ring = [base, base | 1 << u, base | 1 << u | 1 << v, base | 1 << v];
            let mut normal = [0.0; 3];
            normal[axis as usize] = if side == 1 { 1.0 } else { -1.0 };
            let inside_count = ring.iter().filter(|&&c| inside(c)).count();
            let ambiguous = inside_count == 2 && inside(ring[0]) == inside(ring[2]);
            // Each segment: the two crossing edges and an inside corner on
            // the segment's inside.
            let mut segments: Vec<(usize, usize, u8)> = Vec::new();
            if ambiguous {
                for (i, &c) in ring.iter().enumerate() {
                    if inside(c) {
                        let before = edge_between(ring[(i + 3) % 4], c).expect("adjacent");
                        let after = edge_between(c, ring[(i + 1) % 4]).expect("adjacent");
                        segments.push((before, after, c));
                    }
                }
            } else if inside_count == 1 || inside_count == 2 || inside_count == 3 {
                let crossings: Vec<usize> = (0..4)
                    .filter(|&i| inside(ring[i]) != inside(ring[(i + 1) % 4]))
                    .map(|i| edge_between(ring[i], ring[(i + 1) % 4]).expect("adjacent"))
                    .collect();
                let corner = *ring.iter().find(|&&c| inside(c)).expect("one inside");
                segments.push((crossings[0], crossings[1], corner));
            }
            for (e, f, corner) in segments {
                let (p, q) = (midpoint(e), midpoint(f));
                let turn = cross(sub(q, p), sub(position(corner), p));
                let dot: f64 = (0..3).map(|i| turn[i] * normal[i]).sum();
                let (from, to) = if dot < 0.0 { (e, f) } else { (f, e) };
                debug_assert!(
                    next[from].is_none(),
                    "case {case}: edge {from} leaves twice"
                );
                next[from] = Some(to);
            }
        }
    }
    next
}

/// The triangles of one pattern: its face segments chained into polygons,
/// each fanned from a crossing whose diagonals join no two crossings of a
/// common cube face (such a diagonal could be made again by the
/// neighbouring cube, giving an edge of four triangles), or else around an
/// added centre vertex.
fn case_triangles(case: u8) -> Case {
    let next = face_segments(case);
    let mut visited = [false; 12];
    let mut out = Case::default();
    for start in 0..12 {
        if visited[start] || next[start].is_none() {
            continue;
        }
        let mut polygon = vec![start];
        visited[start] = true;
        let mut e = next[start].expect("checked");
        while e != start {
            visited[e] = true;
            polygon.push(e);
            e = next[e].expect("every crossing has an outgoing segment");
        }
        let n = polygon.len();
        let apex =
            (0..n).find(|&r| (2..n - 1).all(|i| !share_face(polygon[r], polygon[(r + i) % n])));
        match apex {
            Some(r) => {
                for i in 1..n - 1 {
                    out.triangles.push([
                        polygon[r] as u8,
                        polygon[(r + i) % n] as u8,
                        polygon[(r + i + 1) % n] as u8,
                    ]);
                }
            }
            None => {
                let centre = CENTRE + out.centres.len() as u8;
                for i in 0..n {
                    out.triangles
                        .push([centre, polygon[i] as u8, polygon[(i + 1) % n] as u8]);
                }
                out.centres.push(polygon.iter().map(|&e| e as u8).collect());
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_crossing_edge_has_one_incoming_and_one_outgoing_segment() {
        for case in 0..=255u8 {
            let next = face_segments(case);
            let mut incoming = [0; 12];
            for to in next.iter().flatten() {
                incoming[*to] += 1;
            }
            for (e, &(a, b)) in EDGES.iter().enumerate() {
                let crosses = (case >> a & 1) != (case >> b & 1);
                assert_eq!(next[e].is_some(), crosses, "case {case} edge {e}");
                assert_eq!(incoming[e], usize::from(crosses), "case {case} edge {e}");
            }
        }
    }

    #[test]
    fn empty_and_full_cubes_have_no_triangles_and_one_corner_has_one() {
        let t = table();
        assert!(t.case(0).triangles.is_empty());
        assert!(t.case(255).triangles.is_empty());
        assert_eq!(t.case(1).triangles.len(), 1);
        // A half-full cube is one quad: two triangles.
        assert_eq!(t.case(0b0000_1111).triangles.len(), 2);
    }

    #[test]
    fn the_single_corner_triangle_faces_away_from_the_inside_corner() {
        // Corner 0 inside: the outward normal points towards +x+y+z.
        let [a, b, c] = table().case(1).triangles[0].map(|e| midpoint(e as usize));
        let n = cross(sub(b, a), sub(c, a));
        assert!(n.iter().all(|&v| v > 0.0), "normal {n:?}");
        // And its complement faces the other way.
        let [a, b, c] = table().case(254).triangles[0].map(|e| midpoint(e as usize));
        let n = cross(sub(b, a), sub(c, a));
        assert!(n.iter().all(|&v| v < 0.0), "normal {n:?}");
    }

    #[test]
    fn no_fan_diagonal_joins_two_crossings_of_one_face() {
        for case in 0..=255u8 {
            for t in &table().case(case).triangles {
                for i in 0..3 {
                    let (e, f) = (t[i] as usize, t[(i + 1) % 3] as usize);
                    if e >= 12 || f >= 12 {
                        continue;
                    }
                    let segment =
                        face_segments(case)[e] == Some(f) || face_segments(case)[f] == Some(e);
                    assert!(
                        segment || !share_face(e, f),
                        "case {case}: diagonal {e}-{f}"
                    );
                }
            }
        }
    }

    #[test]
    fn edge_axes_match_their_corner_offsets() {
        for (e, &(a, b)) in EDGES.iter().enumerate() {
            let (p, q) = (corner_offset(a), corner_offset(b));
            let axis = edge_axis(e);
            assert_eq!(q[axis], p[axis] + 1);
            assert_eq!((0..3).filter(|&i| p[i] != q[i]).count(), 1);
        }
    }
}
