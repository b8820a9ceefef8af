//! Geodesic distance on the mesh graph (thesis 3.2): single-source
//! shortest edge paths over the CSR adjacency, by a bucket queue
//! (Dial 1969; with buckets wider than the shortest edge it is the
//! label-correcting "delta-stepping" of Meyer & Sanders 2003 run on one
//! thread): the distance axis is cut into buckets of width `delta` (a
//! fraction of the mean edge); the lowest non-empty bucket is emptied
//! repeatedly (a vertex improved into the bucket being emptied is relaxed
//! again), after which every vertex in it has its final distance, because
//! any shorter path would pass through a vertex of that bucket or a lower
//! one, all done. The distances are exactly Dijkstra's; a vertex costs one
//! bucket push and pop (a radix or binary heap costs several moves or
//! comparisons), and re-relaxations are rare with `delta` below an edge.
//! Buffers are kept between calls so a worker runs many sources without
//! reallocating. Distances are shortest edge paths (session units), which
//! overestimate the true surface geodesic by a few percent on a
//! marching-cubes mesh; the level sets built on them are what the thesis
//! used.

use super::graph::{Arc, MeshGraph};

/// Bucket width as a fraction of the mesh's mean edge length.
const DELTA_EDGES: f64 = 0.5;

/// At most this many buckets in the circular queue (a mesh with an edge
/// far longer than its mean gets wider buckets instead); a power of two.
const MAX_BUCKETS: usize = 1 << 12;

/// Meshes whose mean edge lies in this range (session units) are searched
/// as they are. Any other (coordinates scaled far from a physical unit: at
/// 1e-37 the inverse bucket width overflows `f32` and every vertex falls
/// into one bucket) is searched with its lengths scaled by a power of two,
/// which brings the mean edge near 1 and is exact in floating point, so
/// the search works at any coordinate scale and normal meshes are searched
/// exactly as before.
const PLAIN_MEAN_EDGE: std::ops::RangeInclusive<f64> = 1e-12..=1e12;

/// How many pops ahead [`Dijkstra::run_bounded`] asks for a queued
/// vertex's arcs (full search on the 100k-triangle quadruped, one thread:
/// 3.0 ms without, 2.6 ms at 2 to 16, least at 4).
const PREFETCH: usize = 4;

/// Shortest edge path distances with reusable buffers. The search runs on
/// `f32` distances (half the memory traffic of `f64`), summed in `f32`
/// along a path: about 1e-7 relative error per edge, below 1e-4 of an edge
/// over the few hundred edges of a creature's diameter.
#[derive(Debug, Default)]
pub(crate) struct Dijkstra {
    /// Distance of every vertex from the sources of the last run, session
    /// units; `f64::INFINITY` where unreachable (or, after a bounded run,
    /// beyond its limit).
    pub dist: Vec<f64>,
    /// The vertices whose distance the last run fixed, in order of
    /// distance up to [`Dijkstra::slack`]: in the order their buckets were
    /// emptied (so `dist` of a later vertex is never below an earlier
    /// one's by `slack` or more), within a bucket in the order they were
    /// fixed. Deterministic (one thread); a walk that needs every vertex
    /// with `dist < s` takes vertices until one reaches `s + slack`.
    pub order: Vec<u32>,
    /// The bucket width of the last run, session units: how far `order`
    /// is from sorted (no exact sort: it cost a fifth of the search).
    pub slack: f64,
    /// Per vertex: the search's own distance, and the distance it was last
    /// relaxed at (`INFINITY`: never), side by side in one cache line.
    state: Vec<[f32; 2]>,
    /// The circular bucket queue.
    buckets: Vec<Vec<u32>>,
    /// The arcs of a mesh far from unit scale, their lengths scaled (see
    /// [`PLAIN_MEAN_EDGE`]), and what they were built for: the graph's
    /// arcs (address and count) and the scale.
    scaled: Vec<Arc>,
    scaled_for: Option<(usize, usize, u64)>,
}

/// The power of two that brings a mean edge `mean` near 1 (1 for a mean in
/// [`PLAIN_MEAN_EDGE`]).
fn search_scale(mean: f64) -> f64 {
    if PLAIN_MEAN_EDGE.contains(&mean) {
        1.0
    } else {
        2f64.powi((-mean.log2().round()).clamp(-1000.0, 1000.0) as i32)
    }
}

impl Dijkstra {
    /// Geodesic (shortest edge path) distance from the nearest of `sources`
    /// to every vertex of `graph`, into [`Dijkstra::dist`].
    pub fn run(&mut self, graph: &MeshGraph, sources: &[u32]) -> &[f64] {
        self.run_bounded(graph, sources, f64::INFINITY)
    }

    /// Like [`Dijkstra::run`], stopping once every vertex within `limit`
    /// is fixed: their distances are exact (a few vertices a little beyond
    /// `limit` are too), farther vertices keep `f64::INFINITY`.
    pub fn run_bounded(&mut self, graph: &MeshGraph, sources: &[u32], limit: f64) -> &[f64] {
        let n = graph.len();
        self.state.clear();
        self.state.resize(n, [f32::INFINITY; 2]);
        self.order.clear();
        let mean = if graph.mean_edge > 0.0 && graph.mean_edge.is_finite() {
            graph.mean_edge
        } else {
            1.0
        };
        let scale = search_scale(mean);
        if scale != 1.0 {
            self.scale_arcs(graph, scale);
        }
        let mean = mean * scale;
        let limit = limit * scale;
        let longest = if graph.max_edge.is_finite() {
            graph.max_edge.max(0.0) * scale
        } else {
            mean
        };
        let delta = (DELTA_EDGES * mean).max(longest / (MAX_BUCKETS - 2) as f64);
        // An arc spans at most `longest / delta + 1` buckets ahead of the
        // one being emptied.
        // (A power of two, so a bucket's slot is a mask, not a division.)
        let nb = ((longest / delta).ceil() as usize + 2)
            .next_power_of_two()
            .min(MAX_BUCKETS);
        let mask = nb as u64 - 1;
        if self.buckets.len() < nb {
            self.buckets.resize_with(nb, Vec::new);
        }
        for b in &mut self.buckets {
            b.clear();
        }
        let mut queued = 0usize;
        for &s in sources {
            // A repeated source is queued once.
            if self.state[s as usize][0] != 0.0 {
                self.state[s as usize][0] = 0.0;
                self.buckets[0].push(s);
                queued += 1;
            }
        }
        // (With a margin for the `f32` rounding of the bucket index.)
        self.slack = delta / scale * (1.0 + 1e-4);
        let inv = (1.0 / delta) as f32;
        // The bucket of a distance: one formula for pushes and pops.
        let bucket = |d: f32| (d * inv) as u64;
        let stop = if limit.is_finite() {
            bucket(limit.max(0.0) as f32)
        } else {
            u64::MAX
        };
        let (state, buckets, order) = (&mut self.state[..], &mut self.buckets, &mut self.order);
        let offsets = &graph.offsets[..];
        let arcs: &[Arc] = if scale == 1.0 {
            &graph.arcs
        } else {
            &self.scaled
        };
        let mut cur = 0u64;
        while queued > 0 && cur <= stop {
            let slot = (cur & mask) as usize;
            while let Some(v) = buckets[slot].pop() {
                queued -= 1;
                // The arcs of a vertex PREFETCH pops ahead, on their way
                // into the cache while this one is relaxed (they are read
                // in no order a hardware prefetcher could follow).
                let b = &buckets[slot];
                if let Some(&w) = b.len().checked_sub(PREFETCH).and_then(|i| b.get(i)) {
                    prefetch(arcs, offsets[w as usize] as usize);
                }
                let [d, last] = state[v as usize];
                // Stale: already relaxed at its distance (an entry left in
                // a later bucket by an improvement was relaxed in the
                // earlier one; distances only decrease, and never below
                // the bucket being emptied).
                if last == d {
                    continue;
                }
                if last == f32::INFINITY {
                    order.push(v);
                }
                state[v as usize][1] = d;
                let (a0, a1) = (
                    offsets[v as usize] as usize,
                    offsets[v as usize + 1] as usize,
                );
                for &arc in &arcs[a0..a1] {
                    let u = arc.to as usize;
                    let nd = d + arc.len;
                    if nd < state[u][0] {
                        state[u][0] = nd;
                        let b = bucket(nd).max(cur);
                        buckets[(b & mask) as usize].push(arc.to);
                        queued += 1;
                    }
                }
            }
            cur += 1;
        }
        self.dist.clear();
        self.dist.resize(n, f64::INFINITY);
        for &v in &self.order {
            self.dist[v as usize] = self.state[v as usize][0] as f64 / scale;
        }
        &self.dist
    }

    /// The arcs of `graph` with lengths times `scale`, from the `f64`
    /// positions (its `f32` lengths may have lost their digits to
    /// underflow); kept for the next run on the same graph.
    fn scale_arcs(&mut self, graph: &MeshGraph, scale: f64) {
        let key = (
            graph.arcs.as_ptr() as usize,
            graph.arcs.len(),
            scale.to_bits(),
        );
        if self.scaled_for != Some(key) {
            self.scaled.clear();
            for v in 0..graph.len() {
                let (a0, a1) = (graph.offsets[v] as usize, graph.offsets[v + 1] as usize);
                self.scaled.extend(graph.arcs[a0..a1].iter().map(|a| {
                    let to = a.to;
                    let d = (graph.pos[v] * scale - graph.pos[to as usize] * scale).norm();
                    Arc { to, len: d as f32 }
                }));
            }
            self.scaled_for = Some(key);
        }
    }
}

/// Ask the CPU to bring the cache line of `arcs[i]` in (a hint: no effect
/// on results; nothing where the target has no prefetch instruction).
#[inline(always)]
fn prefetch(arcs: &[Arc], i: usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(a) = arcs.get(i) {
        // SAFETY: a prefetch reads nothing and cannot fault.
        unsafe {
            std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                (a as *const Arc).cast(),
            )
        };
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
        // (`f32` sums: within 1e-6.)
        assert!((d[11] - (4.0 + 2f64.sqrt())).abs() < 1e-6);
        // Reused buffers give the same answer from two sources.
        let d2 = dj.run(&g, &[0, 10]).to_vec();
        assert!((d2[4] - 2.0).abs() < 1e-12 && (d2[6] - 2.0).abs() < 1e-12);
    }

    /// Plain Dijkstra with a binary heap, in `f64`: the reference.
    fn reference(g: &MeshGraph, source: u32) -> Vec<f64> {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        let mut dist = vec![f64::INFINITY; g.len()];
        let mut heap = BinaryHeap::new();
        dist[source as usize] = 0.0;
        heap.push(Reverse((0u64, source)));
        while let Some(Reverse((bits, v))) = heap.pop() {
            let d = f64::from_bits(bits);
            if d > dist[v as usize] {
                continue;
            }
            for &u in &g.adj[g.range(v)] {
                let nd = d + (g.pos[v as usize] - g.pos[u as usize]).norm();
                if nd < dist[u as usize] {
                    dist[u as usize] = nd;
                    heap.push(Reverse((nd.to_bits(), u)));
                }
            }
        }
        dist
    }

    /// A bumpy closed mesh with edges from a tenth to twice the mean
    /// (a marching-cubes creature), so buckets see many in-bucket arcs.
    fn creature_graph() -> MeshGraph {
        use crate::geometry::Capsule;
        use crate::source::synthetic::creature::{Creature, CreatureKind};
        use crate::source::synthetic::sdf_mesh::sdf_mesh;
        let pose = Creature::new(CreatureKind::Starfish, 1.0)
            .expect("starfish")
            .pose(0.3);
        let caps: Vec<Capsule> = pose.bones.iter().map(|b| b.capsule).collect();
        let voxel = crate::source::synthetic::creature::measure::default_voxel(&pose);
        let mesh = sdf_mesh(&caps, voxel);
        MeshGraph::build(&mesh).expect("graph").0
    }

    /// The strip scaled by `k`, its `f32` arc lengths as the graph rounds
    /// them.
    fn scaled_strip(n: usize, k: f64) -> MeshGraph {
        let g = strip(n);
        let pos = g.pos.iter().map(|p| p * k).collect();
        MeshGraph::from_triangles(pos, g.triangles.clone())
    }

    #[test]
    fn distances_are_the_same_at_any_coordinate_scale() {
        let want = Dijkstra::default().run(&strip(5), &[0]).to_vec();
        for k in [1e-37, 1e-30, 1e-13, 1e13, 1e30, 1e37] {
            let g = scaled_strip(5, k);
            let mut dj = Dijkstra::default();
            let got = dj.run(&g, &[0]).to_vec();
            assert_eq!(dj.order.len(), g.len(), "scale {k}: every vertex reached");
            for (v, (&got, &want)) in got.iter().zip(&want).enumerate() {
                assert!(
                    (got / k - want).abs() <= 1e-6 * want.max(1.0),
                    "scale {k}, vertex {v}: {} vs {want}",
                    got / k
                );
            }
            // Bounded at 2.5 strip widths: the vertices within are fixed.
            dj.run_bounded(&g, &[0], 2.5 * k);
            assert!(
                dj.dist[4].is_finite() && dj.dist[10].is_infinite(),
                "scale {k}"
            );
        }
    }

    #[test]
    fn bucket_queue_distances_are_dijkstras_and_order_is_sorted_by_bucket() {
        let g = creature_graph();
        assert!(g.len() > 1000, "{} vertices", g.len());
        let mut dj = Dijkstra::default();
        for source in [0u32, g.len() as u32 / 2, g.len() as u32 - 1] {
            let want = reference(&g, source);
            dj.run(&g, &[source]);
            assert_eq!(dj.order.len(), g.len(), "every vertex is reached once");
            for (v, (&got, &want)) in dj.dist.iter().zip(&want).enumerate() {
                assert!(
                    (got - want).abs() <= 1e-5 * want.max(g.mean_edge),
                    "vertex {v}: {got} vs {want}"
                );
            }
            // Sorted up to the slack: nothing later is a bucket below.
            let mut high = 0.0f64;
            for &v in &dj.order {
                let d = dj.dist[v as usize];
                assert!(d > high - dj.slack, "vertex {v} at {d} after {high}");
                high = high.max(d);
            }
            // Bounded: exact within the limit, nothing far beyond it.
            let limit = 0.3 * want.iter().copied().fold(0.0, f64::max);
            dj.run_bounded(&g, &[source], limit);
            for (v, &w) in want.iter().enumerate() {
                let got = dj.dist[v];
                if w <= limit {
                    assert!((got - w).abs() <= 1e-5 * w.max(g.mean_edge), "vertex {v}");
                } else if got.is_finite() {
                    assert!(w <= limit + g.mean_edge, "vertex {v} at {w} past {limit}");
                }
            }
        }
    }
}
