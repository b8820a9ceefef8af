//! A coarse copy of the mesh graph for the average geodesic distance
//! (Dijkstra approximated on a coarsened graph by vertex clustering, then
//! refined locally).
//!
//! Vertices are clustered by a grid of cubic cells (a few edge lengths on
//! a side), split into the connected pieces of the mesh inside each cell so
//! that two limbs passing through one cell never merge. A cluster is a node
//! at its vertices' centroid; clusters joined by a mesh edge are joined by
//! an edge of the centroid distance. The AGD's Dijkstras run on this graph
//! (about a tenth of the vertices), and [`Coarse::fine_distance`] carries a
//! coarse distance field back to any mesh vertex through the clusters
//! around it, so limb tips are still placed on mesh vertices.

use super::graph::MeshGraph;
use super::levels::Dsu;
use crate::geometry::Point3;

/// The clustered graph and the cluster of every mesh vertex.
#[derive(Debug, Clone)]
pub(crate) struct Coarse {
    /// One node per cluster at its centroid (no triangles).
    pub graph: MeshGraph,
    /// Cluster of each mesh vertex.
    pub cluster: Vec<u32>,
    /// Mesh vertices of cluster `c`: `members[start[c]..start[c + 1]]`,
    /// ascending.
    members: Vec<u32>,
    start: Vec<u32>,
}

impl Coarse {
    /// Cluster `fine` by cells of side `cell` (session units, > 0).
    pub fn build(fine: &MeshGraph, cell: f64) -> Coarse {
        let n = fine.len();
        let mut lo = [f64::INFINITY; 3];
        for p in &fine.pos {
            for (l, c) in lo.iter_mut().zip(p.iter()) {
                *l = l.min(*c);
            }
        }
        let cell = cell.max(f64::MIN_POSITIVE);
        let key: Vec<u64> = fine
            .pos
            .iter()
            .map(|p| {
                let i = |k: usize| (((p[k] - lo[k]) / cell) as u64).min(0x1f_ffff);
                (i(0) << 42) | (i(1) << 21) | i(2)
            })
            .collect();
        let mut dsu = Dsu::new(n);
        for &[a, b] in &fine.edges {
            if key[a as usize] == key[b as usize] {
                dsu.union(a, b);
            }
        }
        // Dense cluster ids in order of first vertex.
        let mut id_of_root = vec![u32::MAX; n];
        let mut count = 0u32;
        let cluster: Vec<u32> = (0..n as u32)
            .map(|v| {
                let r = dsu.find(v) as usize;
                if id_of_root[r] == u32::MAX {
                    id_of_root[r] = count;
                    count += 1;
                }
                id_of_root[r]
            })
            .collect();
        let m = count as usize;
        let mut sum = vec![(nalgebra::Vector3::zeros(), 0usize); m];
        for (v, &c) in cluster.iter().enumerate() {
            sum[c as usize].0 += fine.pos[v].coords;
            sum[c as usize].1 += 1;
        }
        let pos: Vec<Point3> = sum
            .iter()
            .map(|(s, k)| Point3::from(s / (*k).max(1) as f64))
            .collect();
        // Vertices grouped by cluster (counting sort), then each cluster's
        // neighbour clusters, deduplicated with a stamp.
        let (start, members) = crate::geometry::groups::group_by_key(&cluster, m);
        let mut offsets = Vec::with_capacity(m + 1);
        offsets.push(0u32);
        let mut adj = Vec::new();
        let mut weight = Vec::new();
        let mut edges = Vec::new();
        let mut stamp = vec![u32::MAX; m];
        let mut total = 0.0;
        for c in 0..m {
            stamp[c] = c as u32;
            let first = adj.len();
            for &v in &members[start[c] as usize..start[c + 1] as usize] {
                for &u in &fine.adj[fine.range(v)] {
                    let cu = cluster[u as usize];
                    if stamp[cu as usize] != c as u32 {
                        stamp[cu as usize] = c as u32;
                        adj.push(cu);
                    }
                }
            }
            adj[first..].sort_unstable();
            for &cu in &adj[first..] {
                let w = (pos[c] - pos[cu as usize]).norm();
                weight.push(w);
                if (c as u32) < cu {
                    edges.push([c as u32, cu]);
                    total += w;
                }
            }
            offsets.push(adj.len() as u32);
        }
        let max_edge = weight.iter().copied().fold(0.0, f64::max);
        let mean_edge = if edges.is_empty() {
            0.0
        } else {
            total / edges.len() as f64
        };
        let arcs = adj
            .iter()
            .zip(&weight)
            .map(|(&to, &len)| super::graph::Arc {
                to,
                len: len as f32,
            })
            .collect();
        let graph = MeshGraph {
            pos,
            offsets,
            adj,
            arcs,
            edges,
            triangles: Vec::new(),
            tri_edges: Vec::new(),
            mean_edge,
            max_edge,
            tri_offsets: vec![0; m + 1],
            vertex_tris: Vec::new(),
        };
        Coarse {
            graph,
            cluster,
            members,
            start,
        }
    }

    /// The mesh vertex of cluster `c` or a neighbouring cluster where the
    /// mean of the carried-back `fields` ([`Coarse::fine_distance`]) is
    /// largest (the smallest index of equals): a coarse AGD maximum placed
    /// on the mesh.
    pub fn refine_maximum(&self, fine: &MeshGraph, fields: &[Vec<f64>], c: u32) -> u32 {
        let mut best = (f64::NEG_INFINITY, u32::MAX);
        let around = std::iter::once(c).chain(self.graph.adj[self.graph.range(c)].iter().copied());
        for k in around {
            let k = k as usize;
            for &v in &self.members[self.start[k] as usize..self.start[k + 1] as usize] {
                let score: f64 = fields.iter().map(|f| self.fine_distance(fine, f, v)).sum();
                if score > best.0 || (score == best.0 && v < best.1) {
                    best = (score, v);
                }
            }
        }
        best.1
    }

    /// The distance of mesh vertex `v` (of `fine`) from a coarse field
    /// `field`: through the cluster of `v` or a neighbouring one, the
    /// cluster's distance plus the straight line from its centroid to `v`
    /// (the smallest such sum). Largest at the vertex of a cluster farthest
    /// from the clusters behind it: at a limb tip, the tip's apex.
    pub fn fine_distance(&self, fine: &MeshGraph, field: &[f64], v: u32) -> f64 {
        let c = self.cluster[v as usize];
        let p = fine.pos[v as usize];
        let through = |k: u32| field[k as usize] + (p - self.graph.pos[k as usize]).norm();
        self.graph.adj[self.graph.range(c)]
            .iter()
            .map(|&k| through(k))
            .fold(through(c), f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A strip of unit squares along x, two triangles each.
    fn strip(n: usize) -> MeshGraph {
        let mut pos = Vec::new();
        for i in 0..=n {
            pos.push(Point3::new(i as f64, 0.0, 0.0));
            pos.push(Point3::new(i as f64, 1.0, 0.0));
        }
        let mut tris = Vec::new();
        for i in 0..n as u32 {
            let (a, b, c, d) = (2 * i, 2 * i + 2, 2 * i + 3, 2 * i + 1);
            tris.push([a, b, c]);
            tris.push([a, c, d]);
        }
        MeshGraph::from_triangles(pos, tris)
    }

    #[test]
    fn clusters_of_a_strip_are_cells_joined_in_a_chain() {
        let g = strip(9);
        // Cells of 2.5 units: x in [0, 2.5), [2.5, 5), [5, 7.5), [7.5, 10).
        let c = Coarse::build(&g, 2.5);
        assert_eq!(c.graph.len(), 4);
        assert_eq!(c.graph.edges, vec![[0, 1], [1, 2], [2, 3]]);
        assert_eq!(c.cluster[0], 0);
        assert_eq!(c.cluster[19], 3);
        // Distance from cluster 0 carried back to the far vertices grows
        // with x, and is largest at the strip's far end.
        let mut dj = super::super::geodesic::Dijkstra::default();
        let field = dj.run(&c.graph, &[0]).to_vec();
        let far = c.fine_distance(&g, &field, 18);
        let near = c.fine_distance(&g, &field, 14);
        assert!(far > near && (far - 9.0).abs() < 1.0, "{far} {near}");
    }

    #[test]
    fn two_sheets_in_one_cell_stay_apart() {
        // Two parallel strips 0.5 apart share every cell but no edge.
        let a = strip(4);
        let mut pos = a.pos.clone();
        let mut tris = a.triangles.clone();
        let k = pos.len() as u32;
        pos.extend(a.pos.iter().map(|p| Point3::new(p.x, p.y, 0.5)));
        tris.extend(a.triangles.iter().map(|t| t.map(|v| v + k)));
        let g = MeshGraph::from_triangles(pos, tris);
        let c = Coarse::build(&g, 10.0);
        assert_eq!(c.graph.len(), 2);
        assert!(c.graph.edges.is_empty());
    }
}
