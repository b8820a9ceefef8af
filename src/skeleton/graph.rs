//! The mesh as a graph (thesis 3.2): vertices are nodes,
//! edges are weighted by their Euclidean length, stored as a compact CSR
//! adjacency built straight from the triangle list. Building the graph also
//! validates the mesh: input that cannot be a surface is an error, flaws a
//! real reconstruction produces (several components, holes, non-manifold
//! edges, degenerate triangles, isolated vertices) are repaired or tolerated
//! and reported as [`SkeletonFlag`]s.

use super::{SkeletonError, SkeletonFlag};
use crate::geometry::{Mesh, Point3};
use rayon::prelude::*;

/// Fewest triangles of a closed surface (a tetrahedron); meshes with fewer
/// usable triangles are refused.
pub(crate) const MIN_TRIANGLES: usize = 4;

/// One CSR entry with its length, packed together so that Dijkstra's inner
/// loop reads one stream (8 bytes an arc) instead of two.
#[derive(Debug, Clone, Copy)]
#[repr(C, packed(4))]
pub(crate) struct Arc {
    /// The neighbour vertex.
    pub to: u32,
    /// The edge's length, session units, as `f32` (what the Dijkstra
    /// sums; half the size of an `f64` arc).
    pub len: f32,
}

/// The kept component of a mesh as an edge-weighted graph (CSR), with its
/// triangles and undirected edges indexed for the level-set contours.
#[derive(Debug, Clone)]
pub(crate) struct MeshGraph {
    /// Vertex positions of the kept component, world frame, session units.
    pub pos: Vec<Point3>,
    /// CSR offsets: the neighbours of `v` are `adj[offsets[v]..offsets[v + 1]]`.
    pub offsets: Vec<u32>,
    /// Neighbour vertex of each CSR entry, ascending per vertex.
    pub adj: Vec<u32>,
    /// Each CSR entry with its edge's length (session units): `adj`
    /// interleaved with the lengths, the same offsets.
    pub arcs: Vec<Arc>,
    /// Undirected edges `[lo, hi]` (`lo < hi`), ordered by `lo` then `hi`.
    pub edges: Vec<[u32; 2]>,
    /// Triangles of the kept component (degenerate index triples removed).
    pub triangles: Vec<[u32; 3]>,
    /// For each triangle, the ids of its edges `(t0, t1)`, `(t1, t2)`,
    /// `(t2, t0)` in `edges`.
    pub tri_edges: Vec<[u32; 3]>,
    /// Mean edge length, session units.
    pub mean_edge: f64,
    /// Longest edge, session units.
    pub max_edge: f64,
    /// CSR offsets of the triangles around each vertex.
    pub tri_offsets: Vec<u32>,
    /// Triangles around each vertex, ascending.
    pub vertex_tris: Vec<u32>,
}

/// What validation found besides the graph.
#[derive(Debug, Clone, Default)]
pub(crate) struct GraphReport {
    /// Repairs and flaws, sorted, without repeats.
    pub flags: Vec<SkeletonFlag>,
    /// Genus of the kept component from its Euler characteristic
    /// (`(2 - chi) / 2`, at least 0; holes counted as for a closed surface).
    pub genus: i64,
    /// Components dropped (all but the largest).
    pub components_dropped: usize,
}

impl MeshGraph {
    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Area-weighted outward vertex normals (unit; zero where undefined).
    /// Each vertex sums its triangles' normals in ascending triangle order
    /// (in parallel over vertices, the same bits whatever the threads).
    pub fn vertex_normals(&self) -> Vec<crate::geometry::Vector3> {
        (0..self.len())
            .into_par_iter()
            .map(|v| {
                let mut n = crate::geometry::Vector3::zeros();
                let range = self.tri_offsets[v] as usize..self.tri_offsets[v + 1] as usize;
                for &t in &self.vertex_tris[range] {
                    let [a, b, c] = self.triangles[t as usize].map(|v| self.pos[v as usize]);
                    n += (b - a).cross(&(c - a));
                }
                n.try_normalize(0.0).unwrap_or_default()
            })
            .collect()
    }

    /// The CSR range of `v`'s neighbours.
    #[inline]
    pub fn range(&self, v: u32) -> std::ops::Range<usize> {
        self.offsets[v as usize] as usize..self.offsets[v as usize + 1] as usize
    }

    /// Validate `mesh`, keep its largest component and build the graph.
    pub fn build(mesh: &Mesh) -> Result<(MeshGraph, GraphReport), SkeletonError> {
        let mut flags = Vec::new();
        if let Some((triangle, index)) = mesh.first_bad_index() {
            return Err(SkeletonError::BadIndex {
                triangle,
                index,
                vertices: mesh.vertices.len(),
            });
        }
        if let Some(vertex) = mesh
            .vertices
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()))
        {
            return Err(SkeletonError::NonFinite { vertex });
        }
        let usable: Vec<[u32; 3]> = mesh
            .triangles
            .par_iter()
            .copied()
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .collect();
        if usable.len() < MIN_TRIANGLES {
            return Err(SkeletonError::TooSmall {
                triangles: usable.len(),
            });
        }
        if usable.len() < mesh.triangles.len() {
            flags.push(SkeletonFlag::Degenerate);
        }
        let cleaned = Mesh::new(mesh.vertices.clone(), usable);
        // The components (and unused vertices) are found while the graph of
        // the whole mesh is built: the usual marching-cubes mesh is one
        // component using every vertex, whose graph that is; any other is
        // compacted and built again.
        let ((components, isolated), whole) = rayon::join(
            || {
                let mut used = vec![false; cleaned.vertices.len()];
                for t in &cleaned.triangles {
                    for &v in t {
                        used[v as usize] = true;
                    }
                }
                (cleaned.components(), used.iter().any(|&u| !u))
            },
            || Self::from_triangles(cleaned.vertices.clone(), cleaned.triangles.clone()),
        );
        if isolated {
            flags.push(SkeletonFlag::IsolatedVertices);
        }
        let graph = if components.count() > 1 {
            flags.push(SkeletonFlag::Components);
            let largest = components.largest().unwrap_or(0);
            let kept = cleaned.retain_triangles(|t| components.triangle_labels[t] == largest);
            if kept.triangles.len() < MIN_TRIANGLES {
                return Err(SkeletonError::TooSmall {
                    triangles: kept.triangles.len(),
                });
            }
            Self::from_triangles(kept.vertices, kept.triangles)
        } else if isolated {
            let kept = cleaned.retain_triangles(|_| true);
            Self::from_triangles(kept.vertices, kept.triangles)
        } else {
            whole
        };
        // Edge uses: 1 = boundary, >= 3 = non-manifold.
        let mut uses = vec![0u32; graph.edges.len()];
        let mut degenerate = false;
        for (t, tri) in graph.triangles.iter().enumerate() {
            for &e in &graph.tri_edges[t] {
                uses[e as usize] += 1;
            }
            let [a, b, c] = tri.map(|v| graph.pos[v as usize]);
            if (b - a).cross(&(c - a)).norm_squared() == 0.0 {
                degenerate = true;
            }
        }
        if degenerate && !flags.contains(&SkeletonFlag::Degenerate) {
            flags.push(SkeletonFlag::Degenerate);
        }
        if uses.contains(&1) {
            flags.push(SkeletonFlag::Open);
        }
        if uses.iter().any(|&u| u >= 3) {
            flags.push(SkeletonFlag::NonManifold);
        }
        let chi = graph.len() as i64 - graph.edges.len() as i64 + graph.triangles.len() as i64;
        let genus = ((2 - chi) / 2).max(0);
        flags.sort();
        flags.dedup();
        let report = GraphReport {
            flags,
            genus,
            components_dropped: components.count().saturating_sub(1),
        };
        Ok((graph, report))
    }

    /// The graph of `triangles` over `pos` (every index valid, no triangle
    /// repeating a vertex). The triangles around each vertex are listed
    /// first (one counting sort); each vertex then gathers its neighbours
    /// from them, in parallel over blocks of vertices (sorted, without
    /// repeats), and each block's lists are copied with their lengths into
    /// the CSR. Every block's work is its own, so the graph is
    /// the same whatever the thread count.
    pub fn from_triangles(pos: Vec<Point3>, triangles: Vec<[u32; 3]>) -> MeshGraph {
        let n = pos.len();
        // Triangles around each vertex, ascending (counting sort).
        let mut tri_offsets = vec![0u32; n + 1];
        for t in &triangles {
            for &v in t {
                tri_offsets[v as usize + 1] += 1;
            }
        }
        for v in 0..n {
            tri_offsets[v + 1] += tri_offsets[v];
        }
        let mut fill = tri_offsets.clone();
        let mut vertex_tris = vec![0u32; tri_offsets[n] as usize];
        for (t, tri) in triangles.iter().enumerate() {
            for &v in tri {
                vertex_tris[fill[v as usize] as usize] = t as u32;
                fill[v as usize] += 1;
            }
        }
        drop(fill);
        // The neighbours of `v` into `buf`: ascending, without repeats.
        let gather = |v: usize, buf: &mut Vec<u32>| {
            buf.clear();
            for &t in &vertex_tris[tri_offsets[v] as usize..tri_offsets[v + 1] as usize] {
                for &u in &triangles[t as usize] {
                    if u as usize != v {
                        buf.push(u);
                    }
                }
            }
            buf.sort_unstable();
            buf.dedup();
        };
        const BLOCK: usize = 2048;
        /// One block's neighbour lists end to end, and per vertex its
        /// degree and its count of neighbours above it.
        type Gathered = (Vec<u32>, Vec<(u32, u32)>);
        // Pass 1, per block of vertices: each vertex's neighbours (the
        // block's lists end to end), its degree and how many neighbours are
        // above it (its undirected edges as the lower end).
        let gathered: Vec<Gathered> = (0..n.div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| {
                let (v0, v1) = (b * BLOCK, ((b + 1) * BLOCK).min(n));
                let mut buf = Vec::with_capacity(16);
                let mut lists = Vec::with_capacity(7 * (v1 - v0));
                let mut counts = Vec::with_capacity(v1 - v0);
                for v in v0..v1 {
                    gather(v, &mut buf);
                    let above = buf.len() - buf.partition_point(|&u| (u as usize) < v);
                    counts.push((buf.len() as u32, above as u32));
                    lists.extend_from_slice(&buf);
                }
                (lists, counts)
            })
            .collect();
        let mut offsets = vec![0u32; n + 1];
        let mut first_edge = vec![0u32; n + 1];
        for (v, &(deg, above)) in gathered.iter().flat_map(|g| &g.1).enumerate() {
            offsets[v + 1] = offsets[v] + deg;
            first_edge[v + 1] = first_edge[v] + above;
        }
        // Pass 2: the CSR, its arcs with their lengths and the undirected
        // edges, each block copied into its own slices; per block the sum
        // and the maximum of its edges' lengths (summed in block order
        // below).
        let mut adj = vec![0u32; offsets[n] as usize];
        let mut arcs = vec![Arc { to: 0, len: 0.0 }; offsets[n] as usize];
        let mut edges = vec![[0u32; 2]; first_edge[n] as usize];
        let mut parts = Vec::with_capacity(gathered.len());
        {
            let (mut adj_rest, mut arc_rest, mut edge_rest): (
                &mut [u32],
                &mut [Arc],
                &mut [[u32; 2]],
            ) = (&mut adj, &mut arcs, &mut edges);
            for (b, block) in gathered.iter().enumerate() {
                let (v0, v1) = (b * BLOCK, ((b + 1) * BLOCK).min(n));
                let k = (offsets[v1] - offsets[v0]) as usize;
                let e = (first_edge[v1] - first_edge[v0]) as usize;
                let (a, ar) = std::mem::take(&mut adj_rest).split_at_mut(k);
                let (c, cr) = std::mem::take(&mut arc_rest).split_at_mut(k);
                let (d, dr) = std::mem::take(&mut edge_rest).split_at_mut(e);
                parts.push((v0, block, a, c, d));
                (adj_rest, arc_rest, edge_rest) = (ar, cr, dr);
            }
        }
        let points = &pos;
        let sums: Vec<(f64, f64)> = parts
            .into_par_iter()
            .map(|(v0, (lists, counts), adj, arcs, edges)| {
                adj.copy_from_slice(lists);
                let (mut k, mut e, mut total, mut longest) = (0, 0, 0.0, 0.0f64);
                for (i, &(deg, _)) in counts.iter().enumerate() {
                    let v = v0 + i;
                    let p = points[v];
                    for &u in &lists[k..k + deg as usize] {
                        let len = (p - points[u as usize]).norm();
                        arcs[k] = Arc {
                            to: u,
                            len: len as f32,
                        };
                        k += 1;
                        if (v as u32) < u {
                            edges[e] = [v as u32, u];
                            e += 1;
                            total += len;
                            longest = longest.max(len);
                        }
                    }
                }
                (total, longest)
            })
            .collect();
        drop(gathered);
        let total: f64 = sums.iter().map(|s| s.0).sum();
        let max_edge = sums.iter().map(|s| s.1).fold(0.0, f64::max);
        // Edge ids: edges are enumerated by (lo, hi) in CSR order, so the
        // id of (lo, hi) is the rank of hi among lo's larger neighbours.
        let edge_id = |a: u32, b: u32| -> u32 {
            let (lo, hi) = (a.min(b), a.max(b));
            let list = &adj[offsets[lo as usize] as usize..offsets[lo as usize + 1] as usize];
            let above =
                list.len() - (first_edge[lo as usize + 1] - first_edge[lo as usize]) as usize;
            let rank = list[above..].iter().position(|&u| u == hi).unwrap_or(0);
            first_edge[lo as usize] + rank as u32
        };
        let tri_edges = triangles
            .par_iter()
            .map(|t| {
                [
                    edge_id(t[0], t[1]),
                    edge_id(t[1], t[2]),
                    edge_id(t[2], t[0]),
                ]
            })
            .collect();
        let mean_edge = if edges.is_empty() {
            0.0
        } else {
            total / edges.len() as f64
        };
        MeshGraph {
            pos,
            offsets,
            adj,
            arcs,
            edges,
            triangles,
            tri_edges,
            mean_edge,
            max_edge,
            tri_offsets,
            vertex_tris,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::mesh::tetrahedron;

    #[test]
    fn a_tetrahedron_is_a_complete_graph_with_consistent_edge_ids() {
        let (g, report) = MeshGraph::build(&tetrahedron()).unwrap();
        assert!(report.flags.is_empty(), "{:?}", report.flags);
        assert_eq!(report.genus, 0);
        assert_eq!(g.edges.len(), 6);
        assert_eq!(g.adj.len(), 12);
        for v in 0..4u32 {
            assert_eq!(g.range(v).len(), 3);
        }
        for (t, tri) in g.triangles.iter().enumerate() {
            for e in 0..3 {
                let [lo, hi] = g.edges[g.tri_edges[t][e] as usize];
                let (a, b) = (tri[e], tri[(e + 1) % 3]);
                assert_eq!((lo, hi), (a.min(b), a.max(b)));
            }
        }
        assert!((g.arcs[0].len - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_repeated_index_is_dropped_and_flagged_degenerate() {
        let mut m = tetrahedron();
        m.triangles.push([1, 1, 2]);
        let (g, report) = MeshGraph::build(&m).unwrap();
        assert_eq!(g.triangles.len(), 4);
        assert_eq!(report.flags, vec![SkeletonFlag::Degenerate]);
    }

    #[test]
    fn arcs_mirror_the_csr_and_normals_point_outward() {
        let (g, _) = MeshGraph::build(&tetrahedron()).unwrap();
        assert_eq!(g.arcs.len(), g.adj.len());
        for (k, a) in g.arcs.iter().enumerate() {
            let (to, len) = (a.to, a.len);
            let from = g.offsets.partition_point(|&o| o as usize <= k) - 1;
            assert_eq!(to, g.adj[k]);
            assert_eq!(len, (g.pos[from] - g.pos[to as usize]).norm() as f32);
        }
        let centre = g
            .pos
            .iter()
            .fold(Point3::origin(), |c, p| c + p.coords / 4.0);
        for (p, n) in g.pos.iter().zip(g.vertex_normals()) {
            assert!((n.norm() - 1.0).abs() < 1e-12);
            assert!((p - centre).dot(&n) > 0.0, "normal {n} at {p}");
        }
    }
}
