//! Indexed triangle meshes: the surface of the carved volume (thesis 4.2;
//! DESIGN.md stage 4) and the input of the per-frame skeleton (thesis 3.2),
//! with the topological checks every consumer relies on (closed,
//! edge-manifold, consistently oriented, connected components).

use super::{Aabb, Point3};
use std::collections::HashMap;

/// An indexed triangle mesh in world coordinates (session units). Vertices
/// are shared between triangles; each triangle lists three vertex indices
/// counter-clockwise seen from outside, so normals `(b - a) x (c - a)` point
/// out of the enclosed volume.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions, world coordinates.
    pub vertices: Vec<Point3>,
    /// Triangles as vertex indices, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

/// How the edges of a mesh are shared (see [`Mesh::edge_report`]). A closed,
/// edge-manifold, consistently oriented mesh has every count zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EdgeReport {
    /// Distinct undirected edges.
    pub edges: usize,
    /// Edges used by exactly one triangle (holes in the surface).
    pub boundary: usize,
    /// Edges used by three or more triangles (not edge-manifold).
    pub non_manifold: usize,
    /// Edges used by two triangles that traverse it in the same direction
    /// (the two triangles disagree on which side is outside).
    pub misoriented: usize,
    /// Triangles that repeat a vertex index (zero-area by construction).
    pub degenerate: usize,
}

impl EdgeReport {
    /// True when every edge is shared by exactly two triangles traversing it
    /// in opposite directions and no triangle repeats a vertex: a closed,
    /// edge-manifold, consistently oriented surface.
    pub fn is_closed_manifold(&self) -> bool {
        self.boundary == 0
            && self.non_manifold == 0
            && self.misoriented == 0
            && self.degenerate == 0
    }
}

/// Connected components of a mesh's triangles (triangles sharing a vertex
/// are connected); see [`Mesh::components`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Components {
    /// Component of each triangle, `0..count`, numbered in order of first
    /// appearance in the triangle list.
    pub triangle_labels: Vec<u32>,
    /// Triangles in each component.
    pub sizes: Vec<usize>,
}

impl Components {
    /// Number of components.
    pub fn count(&self) -> usize {
        self.sizes.len()
    }

    /// The component with the most triangles (the first of equals), or
    /// `None` for a mesh without triangles.
    pub fn largest(&self) -> Option<u32> {
        let mut best: Option<(usize, usize)> = None;
        for (label, &size) in self.sizes.iter().enumerate() {
            if best.is_none_or(|(_, s)| size > s) {
                best = Some((label, size));
            }
        }
        best.map(|(label, _)| label as u32)
    }
}

impl Mesh {
    /// The mesh of `vertices` and `triangles` (no checks; see
    /// [`Mesh::first_bad_index`] for index validation).
    pub fn new(vertices: Vec<Point3>, triangles: Vec<[u32; 3]>) -> Self {
        Self {
            vertices,
            triangles,
        }
    }

    /// True when the mesh has no triangles.
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// The first triangle index that is out of range, as `(triangle, index)`,
    /// or `None` when every index names a vertex.
    pub fn first_bad_index(&self) -> Option<(usize, u32)> {
        let n = self.vertices.len();
        self.triangles
            .iter()
            .enumerate()
            .find_map(|(t, tri)| tri.iter().find(|&&v| v as usize >= n).map(|&v| (t, v)))
    }

    /// The box of all vertices (world coordinates); empty for no vertices.
    pub fn bounds(&self) -> Aabb {
        let mut b = Aabb::empty();
        for p in &self.vertices {
            b.grow(p);
        }
        b
    }

    /// The corners of triangle `t`.
    fn corners(&self, t: &[u32; 3]) -> [Point3; 3] {
        t.map(|v| self.vertices[v as usize])
    }

    /// Total triangle area, square session units.
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = self.corners(t);
                0.5 * (b - a).cross(&(c - a)).norm()
            })
            .sum()
    }

    /// Volume enclosed by a closed, outward-oriented mesh by the divergence
    /// theorem (sum of signed tetrahedra to the origin), cubic session
    /// units. Negative when the triangles face inwards; meaningless for an
    /// open mesh.
    pub fn signed_volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = self.corners(t);
                a.coords.dot(&b.coords.cross(&c.coords)) / 6.0
            })
            .sum()
    }

    /// Count, for each undirected edge, the triangles using it in each
    /// direction, and summarize how the edges are shared.
    pub fn edge_report(&self) -> EdgeReport {
        // Per undirected edge (lo, hi): uses as lo -> hi and as hi -> lo.
        let mut uses: HashMap<(u32, u32), (u32, u32)> =
            HashMap::with_capacity(self.triangles.len() * 3 / 2 + 1);
        let mut report = EdgeReport::default();
        for t in &self.triangles {
            if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                report.degenerate += 1;
                continue;
            }
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                let entry = uses.entry((a.min(b), a.max(b))).or_default();
                if a < b {
                    entry.0 += 1;
                } else {
                    entry.1 += 1;
                }
            }
        }
        report.edges = uses.len();
        for &(forward, backward) in uses.values() {
            match forward + backward {
                1 => report.boundary += 1,
                2 if forward != 1 => report.misoriented += 1,
                2 => {}
                _ => report.non_manifold += 1,
            }
        }
        report
    }

    /// Euler characteristic `V - E + F` of the surface, counting only the
    /// vertices that some triangle uses: 2 for a closed sphere-like surface,
    /// 0 for a torus, `2 - 2g` per closed component of genus `g`.
    pub fn euler_characteristic(&self) -> i64 {
        let mut used = vec![false; self.vertices.len()];
        for t in &self.triangles {
            for &v in t {
                if let Some(u) = used.get_mut(v as usize) {
                    *u = true;
                }
            }
        }
        let v = used.iter().filter(|&&u| u).count() as i64;
        let e = self.edge_report().edges as i64;
        v - e + self.triangles.len() as i64
    }

    /// Connected components of the triangles: two triangles are connected
    /// when they share a vertex (union-find over vertices).
    pub fn components(&self) -> Components {
        let mut parent: Vec<u32> = (0..self.vertices.len() as u32).collect();
        fn find(parent: &mut [u32], mut v: u32) -> u32 {
            while parent[v as usize] != v {
                let up = parent[parent[v as usize] as usize];
                parent[v as usize] = up;
                v = up;
            }
            v
        }
        for t in &self.triangles {
            let r0 = find(&mut parent, t[0]);
            for &v in &t[1..] {
                let r = find(&mut parent, v);
                if r != r0 {
                    parent[r as usize] = r0;
                }
            }
        }
        let mut label_of_root = vec![u32::MAX; self.vertices.len()];
        let mut sizes: Vec<usize> = Vec::new();
        let triangle_labels = self
            .triangles
            .iter()
            .map(|t| {
                let root = find(&mut parent, t[0]);
                let slot = &mut label_of_root[root as usize];
                if *slot == u32::MAX {
                    *slot = sizes.len() as u32;
                    sizes.push(0);
                }
                let label = *slot;
                sizes[label as usize] += 1;
                label
            })
            .collect();
        Components {
            triangle_labels,
            sizes,
        }
    }

    /// The sub-mesh of the triangles for which `keep(triangle index)` is
    /// true, with unused vertices removed and indices renumbered (vertex
    /// order preserved).
    pub fn retain_triangles(&self, mut keep: impl FnMut(usize) -> bool) -> Mesh {
        let mut remap = vec![u32::MAX; self.vertices.len()];
        let kept: Vec<[u32; 3]> = self
            .triangles
            .iter()
            .enumerate()
            .filter(|(i, _)| keep(*i))
            .map(|(_, t)| *t)
            .collect();
        for t in &kept {
            for &v in t {
                remap[v as usize] = 0;
            }
        }
        let mut vertices = Vec::new();
        for (old, slot) in remap.iter_mut().enumerate() {
            if *slot == 0 {
                *slot = vertices.len() as u32;
                vertices.push(self.vertices[old]);
            }
        }
        let triangles = kept.iter().map(|t| t.map(|v| remap[v as usize])).collect();
        Mesh {
            vertices,
            triangles,
        }
    }
}

/// A unit tetrahedron with outward-facing triangles: the smallest closed
/// mesh, for tests of every stage that takes a mesh.
#[cfg(test)]
pub(crate) fn tetrahedron() -> Mesh {
    Mesh::new(
        vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
            Point3::new(0.0, 0.0, 1.0),
        ],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tetrahedron_is_closed_with_euler_two_and_volume_one_sixth() {
        let m = tetrahedron();
        assert!(
            m.edge_report().is_closed_manifold(),
            "{:?}",
            m.edge_report()
        );
        assert_eq!(m.edge_report().edges, 6);
        assert_eq!(m.euler_characteristic(), 2);
        assert!((m.signed_volume() - 1.0 / 6.0).abs() < 1e-12);
        let area = 1.5 + 0.5 * 3f64.sqrt();
        assert!((m.area() - area).abs() < 1e-12);
        let b = m.bounds();
        assert_eq!((b.min, b.max), ([0.0; 3], [1.0; 3]));
    }

    #[test]
    fn a_flipped_triangle_is_reported_misoriented_and_a_missing_one_as_boundary() {
        let mut m = tetrahedron();
        m.triangles[3] = [1, 3, 2];
        let r = m.edge_report();
        assert_eq!(r.misoriented, 3);
        assert!(!r.is_closed_manifold());
        m.triangles.pop();
        let r = m.edge_report();
        assert_eq!((r.boundary, r.misoriented), (3, 0));
    }

    #[test]
    fn a_fin_on_an_edge_is_non_manifold() {
        let mut m = tetrahedron();
        m.vertices.push(Point3::new(-1.0, -1.0, 0.0));
        m.triangles.push([0, 1, 4]);
        assert_eq!(m.edge_report().non_manifold, 1);
    }

    #[test]
    fn two_disjoint_tetrahedra_are_two_components_and_retain_keeps_one() {
        let mut m = tetrahedron();
        let other = tetrahedron();
        let shift = m.vertices.len() as u32;
        m.vertices.extend(
            other
                .vertices
                .iter()
                .map(|p| p + nalgebra::Vector3::new(5.0, 0.0, 0.0)),
        );
        m.triangles
            .extend(other.triangles.iter().map(|t| t.map(|v| v + shift)));
        let c = m.components();
        assert_eq!(c.count(), 2);
        assert_eq!(c.sizes, vec![4, 4]);
        assert_eq!(c.triangle_labels, vec![0, 0, 0, 0, 1, 1, 1, 1]);
        let second = m.retain_triangles(|t| c.triangle_labels[t] == 1);
        assert_eq!(second.vertices.len(), 4);
        assert_eq!(second.vertices[0].x, 5.0);
        assert!(second.edge_report().is_closed_manifold());
        assert_eq!(m.euler_characteristic(), 4);
    }

    #[test]
    fn an_out_of_range_index_is_found() {
        let mut m = tetrahedron();
        assert_eq!(m.first_bad_index(), None);
        m.triangles[2][1] = 9;
        assert_eq!(m.first_bad_index(), Some((2, 9)));
    }
}
