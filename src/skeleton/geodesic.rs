//! Geodesic distance on the mesh graph (issue 4 item 2): single-source
//! Dijkstra over the CSR adjacency with a radix heap (a monotone priority
//! queue keyed by the bits of the non-negative `f64` distance, whose
//! integer order is their numeric order: exact, and a few times faster
//! than a binary heap on meshes), its buffers kept between calls so a
//! worker runs many sources without reallocating. Distances are shortest
//! edge paths (session units), which overestimate the true surface
//! geodesic by a few percent on a marching-cubes mesh; the level sets built
//! on them are what the thesis used.

use super::graph::MeshGraph;

/// A radix heap over `u32` keys (Ahuja et al. 1990): bucket `b > 0` holds
/// the entries whose key first differs from the last popped key at bit
/// `b - 1`; bucket 0 holds the entries equal to it. Keys pushed must not be
/// below the last popped key (Dijkstra's distances never are). A bit mask
/// of the non-empty buckets finds the next one in one instruction.
#[derive(Debug)]
struct RadixHeap {
    last: u32,
    len: usize,
    nonempty: u64,
    buckets: Vec<Vec<(u32, u32)>>,
}

impl Default for RadixHeap {
    fn default() -> Self {
        Self {
            last: 0,
            len: 0,
            nonempty: 0,
            buckets: (0..33).map(|_| Vec::new()).collect(),
        }
    }
}

impl RadixHeap {
    #[inline]
    fn bucket(&self, key: u32) -> usize {
        (32 - (key ^ self.last).leading_zeros()) as usize
    }

    fn clear(&mut self) {
        self.last = 0;
        self.len = 0;
        self.nonempty = 0;
        for b in &mut self.buckets {
            b.clear();
        }
    }

    #[inline]
    fn push(&mut self, key: u32, vertex: u32) {
        debug_assert!(key >= self.last);
        let b = self.bucket(key);
        self.buckets[b].push((key, vertex));
        self.nonempty |= 1 << b;
        self.len += 1;
    }

    /// An entry of smallest key (among equal keys, the last pushed).
    #[inline]
    fn pop(&mut self) -> Option<(u32, u32)> {
        if self.len == 0 {
            return None;
        }
        if self.nonempty & 1 == 0 {
            let i = self.nonempty.trailing_zeros() as usize;
            let mut moved = std::mem::take(&mut self.buckets[i]);
            self.nonempty &= !(1 << i);
            self.last = moved.iter().map(|e| e.0).min().unwrap_or(self.last);
            for &(key, vertex) in &moved {
                let b = self.bucket(key);
                self.buckets[b].push((key, vertex));
                self.nonempty |= 1 << b;
            }
            moved.clear();
            // Keep the emptied bucket's allocation.
            self.buckets[i] = moved;
        }
        self.len -= 1;
        let entry = self.buckets[0].pop();
        if self.buckets[0].is_empty() {
            self.nonempty &= !1;
        }
        entry
    }
}

/// The queue key of a distance: the bits of the distance rounded to `f32`
/// (monotone in the distance, so the radix heap's order is the distances'
/// up to one `f32` step, about 1e-7 relative: far below an edge length).
#[inline]
fn key(d: f64) -> u32 {
    (d as f32).to_bits()
}

/// Dijkstra's algorithm with reusable buffers.
#[derive(Debug, Default)]
pub(crate) struct Dijkstra {
    /// Distance of every vertex from the sources of the last run, session
    /// units; `f64::INFINITY` where unreachable.
    pub dist: Vec<f64>,
    /// The vertices settled by the last run, in order of distance (up to
    /// the queue's `f32` resolution).
    pub order: Vec<u32>,
    heap: RadixHeap,
    /// `settled[v] == run` once `v` is settled in run number `run`.
    settled: Vec<u32>,
    run: u32,
}

impl Dijkstra {
    /// Geodesic (shortest edge path) distance from the nearest of `sources`
    /// to every vertex of `graph`, into [`Dijkstra::dist`].
    pub fn run(&mut self, graph: &MeshGraph, sources: &[u32]) -> &[f64] {
        self.run_bounded(graph, sources, f64::INFINITY)
    }

    /// Like [`Dijkstra::run`], stopping once every vertex within `limit`
    /// is settled: their distances are exact, farther vertices keep
    /// `f64::INFINITY` or an upper bound.
    pub fn run_bounded(&mut self, graph: &MeshGraph, sources: &[u32], limit: f64) -> &[f64] {
        self.start(graph.len());
        for &s in sources {
            self.dist[s as usize] = 0.0;
            self.heap.push(0, s);
        }
        self.settle(graph, limit);
        &self.dist
    }

    /// Reset the buffers for a whole-graph run over `n` vertices.
    fn start(&mut self, n: usize) {
        self.dist.clear();
        self.dist.resize(n, f64::INFINITY);
        self.order.clear();
        self.heap.clear();
        self.next_run(n);
    }

    /// A fresh run number (the settled stamps of earlier runs expire).
    fn next_run(&mut self, n: usize) {
        self.run = self.run.wrapping_add(1);
        if self.run == 0 || self.settled.len() != n {
            self.settled.clear();
            self.settled.resize(n, 0);
            self.run = 1;
        }
    }

    /// Settle vertices from the queue in order of distance up to `limit`.
    fn settle(&mut self, graph: &MeshGraph, limit: f64) {
        let run = self.run;
        let limit_key = if limit.is_finite() {
            key(limit)
        } else {
            u32::MAX
        };
        while let Some((k, vertex)) = self.heap.pop() {
            let v = vertex as usize;
            if self.settled[v] == run {
                continue;
            }
            if k > limit_key {
                break;
            }
            self.settled[v] = run;
            self.order.push(vertex);
            let d = self.dist[v];
            for &arc in graph.arcs_of(vertex) {
                let u = arc.to as usize;
                let nd = d + arc.len;
                if nd < self.dist[u] {
                    self.dist[u] = nd;
                    self.heap.push(key(nd), u as u32);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point3;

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
    fn distances_along_a_strip_are_shortest_edge_paths() {
        let g = strip(5);
        let mut dj = Dijkstra::default();
        let d = dj.run(&g, &[0]).to_vec();
        assert_eq!(d[0], 0.0);
        assert!((d[10] - 5.0).abs() < 1e-12);
        // Opposite corner: along the bottom, then one diagonal.
        assert!((d[11] - (4.0 + 2f64.sqrt())).abs() < 1e-12);
        // Reused buffers give the same answer from two sources.
        let d2 = dj.run(&g, &[0, 10]).to_vec();
        assert!((d2[4] - 2.0).abs() < 1e-12 && (d2[6] - 2.0).abs() < 1e-12);
    }
}
