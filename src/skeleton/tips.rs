//! Limb tip candidates E_t (thesis 3.2): the extrema of
//! the average geodesic distance (AGD, Hilaga et al. 2001), approximated
//! from a handful of well-spread base points chosen by farthest-point
//! sampling, as Hilaga et al. and the thesis did.
//!
//! A limb tip is a local maximum of the AGD that stands out: its
//! significance is its topological persistence, the AGD drop from the
//! maximum to the saddle where its super-level set joins that of a higher
//! maximum. Along a limb the AGD grows almost as fast as the geodesic
//! distance, so the persistence of a limb tip is about the limb's length
//! beyond the body, while noise and shallow bumps (the quadruped's hump)
//! have persistences of their own height. The caller keeps the candidates
//! whose persistence is large against the local limb radius and the body.

use super::geodesic::Dijkstra;
use super::graph::MeshGraph;
use rayon::prelude::*;

/// A local maximum of the AGD.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TipCandidate {
    /// The vertex of the maximum.
    pub vertex: u32,
    /// Its AGD, session units.
    pub agd: f64,
    /// AGD drop to the saddle where it joins a higher maximum (the AGD range
    /// for the global maximum), session units.
    pub persistence: f64,
}

/// The AGD of every vertex, approximated as the mean geodesic distance to
/// `samples` base points ([`base_fields`]). Also returns the largest
/// geodesic distance found (a lower bound of the geodesic diameter).
pub(crate) fn average_geodesic(graph: &MeshGraph, samples: usize) -> (Vec<f64>, f64) {
    mean_field(&base_fields(graph, samples), graph.len())
}

/// The geodesic distance fields of `samples` base points spread by
/// farthest-point sampling (Euclidean, so the base points are known before
/// any Dijkstra and their Dijkstras run in parallel; the first is the
/// vertex of largest `x + y + z`).
pub(crate) fn base_fields(graph: &MeshGraph, samples: usize) -> Vec<Vec<f64>> {
    let n = graph.len();
    let samples = samples.clamp(1, n.max(1));
    let mut bases = Vec::with_capacity(samples);
    let mut nearest = vec![f64::INFINITY; n];
    let mut base = (0..n)
        .max_by(|&a, &b| {
            let (pa, pb) = (graph.pos[a], graph.pos[b]);
            (pa.x + pa.y + pa.z)
                .total_cmp(&(pb.x + pb.y + pb.z))
                .then(b.cmp(&a))
        })
        .unwrap_or(0);
    for _ in 0..samples {
        bases.push(base as u32);
        let p = graph.pos[base];
        for (v, near) in nearest.iter_mut().enumerate() {
            *near = near.min((graph.pos[v] - p).norm_squared());
        }
        base = (0..n)
            .max_by(|&a, &b| nearest[a].total_cmp(&nearest[b]).then(b.cmp(&a)))
            .unwrap_or(0);
    }
    bases
        .par_iter()
        .map_init(Dijkstra::default, |dj, &b| {
            dj.run(graph, &[b]);
            // (The field moved out, not copied.) Unreachable vertices
            // (other components) count as 0.
            let mut field = std::mem::take(&mut dj.dist);
            for d in field.iter_mut().filter(|d| !d.is_finite()) {
                *d = 0.0;
            }
            field
        })
        .collect()
}

/// The mean of distance `fields` over `n` vertices, and their largest
/// value.
pub(crate) fn mean_field(fields: &[Vec<f64>], n: usize) -> (Vec<f64>, f64) {
    let k = fields.len().max(1) as f64;
    // Per vertex, summed in field order (the same bits whatever the
    // threads).
    let agd: Vec<f64> = (0..n)
        .into_par_iter()
        .map(|v| fields.iter().fold(0.0, |a, field| a + field[v]) / k)
        .collect();
    let far = fields
        .par_iter()
        .map(|field| field.iter().copied().fold(0.0f64, f64::max))
        .reduce(|| 0.0, f64::max);
    (agd, far)
}

/// Every local maximum of `f` over the graph with its persistence (0-dim
/// persistence of super-level sets, union-find in order of decreasing `f`,
/// ties by vertex index), most persistent first.
pub(crate) fn persistent_maxima(graph: &MeshGraph, f: &[f64]) -> Vec<TipCandidate> {
    let n = graph.len();
    // Decreasing `f`, ties by vertex: one integer key per vertex, ordered
    // as `total_cmp` orders the values.
    let mut keyed: Vec<(u64, u32)> = (0..n as u32)
        .into_par_iter()
        .map(|v| (!key_bits(f[v as usize]), v))
        .collect();
    // (Keys are distinct, so the parallel sort is the serial one.)
    keyed.par_sort_unstable();
    let order: Vec<u32> = keyed.into_par_iter().map(|(_, v)| v).collect();
    const NONE: u32 = u32::MAX;
    // Per vertex: its union-find parent (NONE until it is reached), and,
    // at a root, the rank in `order` and the vertex of its component's
    // peak, side by side (one cache line a lookup).
    let mut parent = vec![NONE; n];
    let mut peak = vec![(0u32, NONE); n];
    fn find(parent: &mut [u32], mut v: u32) -> u32 {
        while parent[v as usize] != v {
            let up = parent[parent[v as usize] as usize];
            parent[v as usize] = up;
            v = up;
        }
        v
    }
    let mut out = Vec::new();
    let fmin = order.last().map(|&v| f[v as usize]).unwrap_or(0.0);
    for (r, &v) in order.iter().enumerate() {
        parent[v as usize] = v;
        peak[v as usize] = (r as u32, v);
        // The root of `v`'s component, kept current across its unions.
        let mut rv = v;
        for k in graph.range(v) {
            let u = graph.adj[k];
            if parent[u as usize] == NONE {
                continue;
            }
            let ru = find(&mut parent, u);
            if ru == rv {
                continue;
            }
            let (pu, pv) = (peak[ru as usize], peak[rv as usize]);
            // The component whose peak came first (higher) survives.
            let (keep, die, die_peak) = if pu.0 < pv.0 {
                (ru, rv, pv.1)
            } else {
                (rv, ru, pu.1)
            };
            if die_peak != v {
                out.push(TipCandidate {
                    vertex: die_peak,
                    agd: f[die_peak as usize],
                    persistence: f[die_peak as usize] - f[v as usize],
                });
            }
            parent[die as usize] = keep;
            rv = keep;
        }
    }
    if let Some(&top) = order.first() {
        out.push(TipCandidate {
            vertex: top,
            agd: f[top as usize],
            persistence: f[top as usize] - fmin,
        });
    }
    out.sort_by(|a, b| {
        b.persistence
            .total_cmp(&a.persistence)
            .then(a.vertex.cmp(&b.vertex))
    });
    out
}

/// The first candidate of [`persistent_maxima`] without the sweep: the
/// global maximum of `f` (ties: the lowest vertex) with the whole range of
/// `f` as its persistence. `None` for no vertices.
pub(crate) fn global_maximum(f: &[f64]) -> Option<TipCandidate> {
    let key = |v: usize| (!key_bits(f[v]), v);
    let top = (0..f.len()).min_by_key(|&v| key(v))?;
    let bottom = (0..f.len()).max_by_key(|&v| key(v))?;
    Some(TipCandidate {
        vertex: top as u32,
        agd: f[top],
        persistence: f[top] - f[bottom],
    })
}

/// An unsigned key ordered as `x` by `f64::total_cmp`.
#[inline]
fn key_bits(x: f64) -> u64 {
    let b = x.to_bits();
    if b >> 63 == 0 { b | (1 << 63) } else { !b }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point3;

    #[test]
    fn keys_order_as_total_cmp() {
        let xs = [
            -2.5,
            -0.0,
            0.0,
            1e-300,
            0.5,
            3.0,
            f64::INFINITY,
            -f64::INFINITY,
        ];
        for &a in &xs {
            for &b in &xs {
                assert_eq!(key_bits(a).cmp(&key_bits(b)), a.total_cmp(&b), "{a} {b}");
            }
        }
    }

    /// A strip of triangles over a zig-zag of vertices `(i, i % 2)`.
    fn zigzag(n: usize) -> MeshGraph {
        let pos = (0..n)
            .map(|i| Point3::new(i as f64, (i % 2) as f64, 0.0))
            .collect();
        let tris = (0..n as u32 - 2).map(|i| [i, i + 1, i + 2]).collect();
        MeshGraph::from_triangles(pos, tris)
    }

    #[test]
    fn persistence_is_the_drop_to_the_saddle() {
        let g = zigzag(9);
        // Two peaks (f = 5 at 1, f = 3 at 6); vertex i touches i +- 1 and
        // i +- 2, so the lower peak's super-level set first meets the higher
        // one's at vertex 3 (f = 1.4, next to both 1 and 5).
        let f = [4.0, 5.0, 4.0, 1.4, 1.0, 2.0, 3.0, 2.0, 0.0];
        let c = persistent_maxima(&g, &f);
        assert_eq!(c.len(), 2, "{c:?}");
        assert_eq!(c[0].vertex, 1);
        assert!((c[0].persistence - 5.0).abs() < 1e-12);
        assert_eq!(c[1].vertex, 6);
        assert!((c[1].persistence - 1.6).abs() < 1e-12);
    }
}
