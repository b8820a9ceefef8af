//! The skeleton seen from one limb tip (thesis 3.2).
//!
//! The geodesic distance `d` from the tip is cut at the iso-values
//! `c_j = j w` (`w` the band width, the mesh's geodesic diameter / N),
//! splitting the surface into bands. Each
//! iso-value's contour is extracted exactly on the triangles (points
//! interpolated on the edges that cross it); each connected component of
//! a contour is a ring, whose node sits at the length-weighted centroid of
//! its segments (centred on a limb even where vertices are unevenly
//! spread). Rings whose length is below a fraction of the median ring are
//! fragments (noise islands), merged into the band around them. Rings
//! bounding the same connected band are linked: one ring below and one
//! above is a limb segment; a band touching three rings or more becomes a
//! junction node at its vertex centroid; a band no ring leaves upward is an
//! end node (another limb's far end). The tip node is the centre of the end
//! cap: the centroid of the contour just past the cap's equator (where the
//! contour radius `r` and its geodesic distance `s` from the tip satisfy
//! `s = (pi / 2) r`), so it lies on the limb axis, not on the surface.
//!
//! Cycles (genus > 0, touching limbs) are broken at their worst node: the
//! tree keeps the edges whose costlier end is cheapest (Kruskal).

use super::NodeInfo;
use super::geodesic::Dijkstra;
use super::graph::MeshGraph;
use super::ring::RingAccum;
use crate::geometry::Point3;

/// How a node of a per-tip skeleton arose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum NodeKind {
    /// The tip's end-cap centre.
    Tip,
    /// A ring's centroid.
    Ring,
    /// A band's vertex centroid (a junction or a far end).
    Band,
}

/// A node of a per-tip skeleton.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SkelNode {
    /// Position, world frame, session units.
    pub pos: Point3,
    /// Cost, frame, radius of its ring (or band).
    pub info: NodeInfo,
    /// How it arose.
    pub kind: NodeKind,
    /// Geodesic distance from the tip of its iso-value (bands: the mean of
    /// their bounds), session units.
    pub level: f64,
}

/// Settings of the per-tip level sets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LevelParams {
    /// Width of a band (the spacing of the iso-values), session units.
    pub width: f64,
    /// Rings shorter than this fraction of the median ring are fragments.
    pub fragment: f64,
    /// The tip node's contour is at `s = cap_factor (pi / 2) r`.
    pub cap_factor: f64,
}

/// The skeleton from one tip: a tree rooted at the tip node.
#[derive(Debug, Clone)]
pub(crate) struct TipSkeleton {
    /// Nodes (the root first).
    pub nodes: Vec<SkelNode>,
    /// Tree adjacency, neighbours ascending.
    pub adj: Vec<Vec<u32>>,
    /// The node standing for each tip vertex of the frame (the root for
    /// this skeleton's own tip).
    pub tip_nodes: Vec<u32>,
    /// Whether edges were dropped to break cycles.
    pub broke_cycles: bool,
}

/// Union-find with path halving; roots are the smallest index of a set.
pub(crate) struct Dsu(Vec<u32>);

impl Dsu {
    /// `n` singletons.
    pub fn new(n: usize) -> Self {
        Self((0..n as u32).collect())
    }

    /// The root of `v`.
    pub fn find(&mut self, mut v: u32) -> u32 {
        while self.0[v as usize] != v {
            let up = self.0[self.0[v as usize] as usize];
            self.0[v as usize] = up;
            v = up;
        }
        v
    }

    /// Join the sets of `a` and `b` (the smaller root wins); false when
    /// they were already one.
    pub fn union(&mut self, a: u32, b: u32) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        let (lo, hi) = (ra.min(rb), ra.max(rb));
        self.0[hi as usize] = lo;
        true
    }
}

/// Where a ring's side leads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Side {
    Band(u32),
    Ring(u32),
}

/// The level-set tree from one tip before the frame's other tips are
/// known: its nodes and tree, and what places any vertex on a node.
#[derive(Debug, Clone)]
pub(crate) struct TipLevels {
    nodes: Vec<SkelNode>,
    adj: Vec<Vec<u32>>,
    broke_cycles: bool,
    /// Dense band of each vertex.
    band: Vec<u32>,
    /// Node of each band (`u32::MAX`: none).
    band_node: Vec<u32>,
    /// Per band, the first of its lower and of its upper rings
    /// (`u32::MAX`: none).
    first_lower: Vec<u32>,
    first_upper: Vec<u32>,
    /// Node of each ring (`u32::MAX`: a dissolved fragment).
    ring_node: Vec<u32>,
}

impl TipLevels {
    /// The node standing for vertex `v`: its band's node, else the ring
    /// below, else the ring above.
    fn node_of_vertex(&self, v: u32) -> u32 {
        let b = self.band[v as usize] as usize;
        if self.band_node[b] != u32::MAX {
            self.band_node[b]
        } else if self.first_lower[b] != u32::MAX {
            self.ring_node[self.first_lower[b] as usize]
        } else if self.first_upper[b] != u32::MAX {
            self.ring_node[self.first_upper[b] as usize]
        } else {
            0
        }
    }

    /// The skeleton, given the frame's tips (this one `tips[own]`): each
    /// tip's node, and the ring nodes inside the own end cap spliced out.
    pub fn finish(&self, tips: &[u32], own: usize) -> TipSkeleton {
        let tip_nodes: Vec<u32> = tips
            .iter()
            .enumerate()
            .map(|(k, &v)| if k == own { 0 } else { self.node_of_vertex(v) })
            .collect();
        let mut skel = TipSkeleton {
            nodes: self.nodes.clone(),
            adj: self.adj.clone(),
            tip_nodes,
            broke_cycles: self.broke_cycles,
        };
        splice_inside_cap(&mut skel);
        skel
    }
}

/// The level-set tree from tip vertex `tip_vertex`, given the geodesic
/// distance `field` from it (a whole, unbounded run); [`TipLevels::finish`]
/// makes it the tip's skeleton once the frame's tips are known.
pub(crate) fn tip_levels(
    graph: &MeshGraph,
    field: &Dijkstra,
    tip_vertex: u32,
    params: &LevelParams,
) -> TipLevels {
    let d = &field.dist[..];
    let n = graph.len();
    let dmax = d.iter().copied().fold(0.0, f64::max);
    let w = params.width.max(dmax * 1e-4).max(f64::MIN_POSITIVE);
    let levels = ((dmax / w).ceil() as usize).max(1);
    let bin: Vec<u32> = d
        .iter()
        .map(|&x| ((x / w) as usize).min(levels - 1) as u32)
        .collect();

    // Bands: components of same-bin vertices.
    let mut bands = Dsu::new(n);
    for &[a, b] in &graph.edges {
        if bin[a as usize] == bin[b as usize] {
            bands.union(a, b);
        }
    }

    // Contour points: one per (edge, crossed iso-value).
    // Each edge's ends, nearer the tip first (looked up by every pass
    // below).
    let ends_of: Vec<(u32, u32)> = graph
        .edges
        .iter()
        .map(|&[a, b]| {
            if d[a as usize] <= d[b as usize] {
                (a, b)
            } else {
                (b, a)
            }
        })
        .collect();
    let ends = |e: usize| ends_of[e];
    let mut pbase = vec![0u32; graph.edges.len() + 1];
    for e in 0..graph.edges.len() {
        let (lo, hi) = ends(e);
        pbase[e + 1] = pbase[e] + bin[hi as usize] - bin[lo as usize];
    }
    let npoints = pbase[graph.edges.len()] as usize;
    let mut point_pos = vec![Point3::origin(); npoints];
    let mut point_edge = vec![0u32; npoints];
    for e in 0..graph.edges.len() {
        let (lo, hi) = ends(e);
        let (dl, dh) = (d[lo as usize], d[hi as usize]);
        let (pl, ph) = (graph.pos[lo as usize], graph.pos[hi as usize]);
        for k in 0..(pbase[e + 1] - pbase[e]) {
            let j = bin[lo as usize] + 1 + k;
            let t = if dh > dl {
                ((j as f64 * w - dl) / (dh - dl)).clamp(0.0, 1.0)
            } else {
                0.5
            };
            let p = (pbase[e] + k) as usize;
            point_pos[p] = pl + (ph - pl) * t;
            point_edge[p] = e as u32;
        }
    }
    let point_at = |e: u32, j: u32| -> u32 {
        let (lo, _) = ends(e as usize);
        pbase[e as usize] + (j - bin[lo as usize] - 1)
    };

    // Segments: a triangle crossed by iso-value j joins its two crossing
    // points.
    let mut segments: Vec<[u32; 2]> = Vec::new();
    let mut rings = Dsu::new(npoints);
    for (t, tri) in graph.triangles.iter().enumerate() {
        let b = tri.map(|v| bin[v as usize]);
        let (bmin, bmax) = (b[0].min(b[1]).min(b[2]), b[0].max(b[1]).max(b[2]));
        for j in bmin + 1..=bmax {
            let mut found = [0u32; 2];
            let mut k = 0;
            for e in 0..3 {
                let (x, y) = (b[e], b[(e + 1) % 3]);
                if x.min(y) < j && j <= x.max(y) && k < 2 {
                    found[k] = point_at(graph.tri_edges[t][e], j);
                    k += 1;
                }
            }
            if k == 2 {
                rings.union(found[0], found[1]);
                segments.push(found);
            }
        }
    }

    // Dense ring ids in order of first point.
    let mut ring_of_root = vec![u32::MAX; npoints];
    let mut ring_of_point = vec![0u32; npoints];
    let mut ring_level: Vec<u32> = Vec::new();
    for p in 0..npoints as u32 {
        let r = rings.find(p) as usize;
        if ring_of_root[r] == u32::MAX {
            ring_of_root[r] = ring_level.len() as u32;
            let e = point_edge[p as usize] as usize;
            let (lo, _) = ends(e);
            ring_level.push(bin[lo as usize] + 1 + (p - pbase[e]));
        }
        ring_of_point[p as usize] = ring_of_root[r];
    }
    let nrings = ring_level.len();
    let mut acc = vec![RingAccum::default(); nrings];
    let tiny = 1e-9 * graph.mean_edge.max(f64::MIN_POSITIVE);
    for s in &segments {
        let (a, b) = (point_pos[s[0] as usize], point_pos[s[1] as usize]);
        let mid = Point3::from((a.coords + b.coords) * 0.5);
        acc[ring_of_point[s[0] as usize] as usize].add(&mid, (b - a).norm() + tiny);
    }
    let centroids: Vec<Point3> = acc.iter().map(|a| a.centroid()).collect();
    for s in &segments {
        let (a, b) = (point_pos[s[0] as usize], point_pos[s[1] as usize]);
        let mid = Point3::from((a.coords + b.coords) * 0.5);
        let r = ring_of_point[s[0] as usize] as usize;
        acc[r].dist += (mid - centroids[r]).norm() * ((b - a).norm() + tiny);
    }

    // Sides of each ring: the band (or ring, on an edge crossing several
    // iso-values) below and above.
    let mut below: Vec<Vec<Side>> = vec![Vec::new(); nrings];
    let mut above: Vec<Vec<Side>> = vec![Vec::new(); nrings];
    for p in 0..npoints as u32 {
        let e = point_edge[p as usize] as usize;
        let (lo, hi) = ends(e);
        let j = bin[lo as usize] + 1 + (p - pbase[e]);
        let r = ring_of_point[p as usize] as usize;
        let under = if j == bin[lo as usize] + 1 {
            Side::Band(bands.find(lo))
        } else {
            Side::Ring(ring_of_point[p as usize - 1])
        };
        let over = if j == bin[hi as usize] {
            Side::Band(bands.find(hi))
        } else {
            Side::Ring(ring_of_point[p as usize + 1])
        };
        // Neighbouring points mostly share their sides: skip repeats of
        // the last one (sorted and deduplicated below).
        if below[r].last() != Some(&under) {
            below[r].push(under);
        }
        if above[r].last() != Some(&over) {
            above[r].push(over);
        }
    }
    for r in 0..nrings {
        below[r].sort_unstable();
        below[r].dedup();
        above[r].sort_unstable();
        above[r].dedup();
    }

    // Fragments: short rings with only band sides dissolve into their bands.
    let mut lengths: Vec<f64> = acc.iter().map(|a| a.weight).collect();
    lengths.sort_unstable_by(f64::total_cmp);
    let median = lengths.get(lengths.len() / 2).copied().unwrap_or(0.0);
    let mut kept = vec![true; nrings];
    for r in 0..nrings {
        let only_bands = below[r]
            .iter()
            .chain(&above[r])
            .all(|s| matches!(s, Side::Band(_)));
        if only_bands && acc[r].weight < params.fragment * median {
            kept[r] = false;
            let sides: Vec<u32> = below[r]
                .iter()
                .chain(&above[r])
                .map(|s| match s {
                    Side::Band(b) | Side::Ring(b) => *b,
                })
                .collect();
            for pair in sides.windows(2) {
                bands.union(pair[0], pair[1]);
            }
        }
    }

    // Band membership after merging: dense band ids (in order of first
    // vertex), lower rings (rings whose upper side is the band) and upper
    // rings.
    let mut dense_of_root = vec![u32::MAX; n];
    let mut band_rep: Vec<u32> = Vec::new();
    let band: Vec<u32> = (0..n as u32)
        .map(|v| {
            let root = bands.find(v) as usize;
            if dense_of_root[root] == u32::MAX {
                dense_of_root[root] = band_rep.len() as u32;
                band_rep.push(root as u32);
            }
            dense_of_root[root]
        })
        .collect();
    let nbands = band_rep.len();
    let mut lower: Vec<Vec<u32>> = vec![Vec::new(); nbands];
    let mut upper: Vec<Vec<u32>> = vec![Vec::new(); nbands];
    let mut ring_links: Vec<[u32; 2]> = Vec::new();
    for r in 0..nrings {
        if !kept[r] {
            continue;
        }
        for s in &above[r] {
            match *s {
                Side::Band(b) => lower[band[b as usize] as usize].push(r as u32),
                Side::Ring(q) => ring_links.push([r as u32, q]),
            }
        }
        for s in &below[r] {
            if let Side::Band(b) = *s {
                upper[band[b as usize] as usize].push(r as u32);
            }
        }
    }
    for list in lower.iter_mut().chain(upper.iter_mut()) {
        list.sort_unstable();
        list.dedup();
    }

    // Nodes: the tip, kept rings, then bands that need one.
    let tip_band = band[tip_vertex as usize] as usize;
    let (tip_pos, tip_info, tip_level) =
        cap_centre_full(graph, field, dmax, tip_vertex, params.cap_factor);
    let mut nodes = vec![SkelNode {
        pos: tip_pos,
        info: tip_info,
        kind: NodeKind::Tip,
        level: tip_level,
    }];
    let mut ring_node = vec![u32::MAX; nrings];
    for r in 0..nrings {
        if kept[r] {
            ring_node[r] = nodes.len() as u32;
            nodes.push(SkelNode {
                pos: centroids[r],
                info: acc[r].info(),
                kind: NodeKind::Ring,
                level: ring_level[r] as f64 * w,
            });
        }
    }
    // Bands with a node: junctions (three rings or more), ends (no ring
    // above) and any band with no ring below but the tip's.
    let mut band_node = vec![u32::MAX; nbands];
    band_node[tip_band] = 0;
    let needs_node: Vec<bool> = (0..nbands)
        .map(|b| {
            let (lo, up) = (lower[b].len(), upper[b].len());
            b != tip_band && (lo + up >= 3 || up == 0 || lo == 0)
        })
        .collect();
    let mut band_acc = vec![RingAccum::default(); nbands];
    for (v, &b) in band.iter().enumerate() {
        if needs_node[b as usize] {
            band_acc[b as usize].add(&graph.pos[v], 1.0);
        }
    }
    for b in (0..nbands).filter(|&b| needs_node[b]) {
        let a = &band_acc[b];
        band_node[b] = nodes.len() as u32;
        nodes.push(SkelNode {
            pos: a.centroid(),
            info: NodeInfo {
                cost: a.covariance().trace().max(0.0),
                frame: super::ring::principal_frame(&a.covariance()),
                radius: a.covariance().trace().max(0.0).sqrt(),
            },
            kind: NodeKind::Band,
            level: (bin[band_rep[b] as usize] as f64 + 0.5) * w,
        });
    }

    // Edges.
    let mut edges: Vec<[u32; 2]> = Vec::new();
    let mut link = |a: u32, b: u32| {
        if a != b && a != u32::MAX && b != u32::MAX {
            edges.push([a.min(b), a.max(b)]);
        }
    };
    for b in 0..nbands {
        let node = band_node[b];
        if node != u32::MAX {
            for &r in lower[b].iter().chain(&upper[b]) {
                link(node, ring_node[r as usize]);
            }
        } else if let (Some(&l), Some(&u)) = (lower[b].first(), upper[b].first()) {
            link(ring_node[l as usize], ring_node[u as usize]);
        }
    }
    for &[a, b] in &ring_links {
        link(ring_node[a as usize], ring_node[b as usize]);
    }
    edges.sort_unstable();
    edges.dedup();

    let (adj, broke_cycles) = spanning_tree(&nodes, &edges);
    let first = |lists: &[Vec<u32>]| -> Vec<u32> {
        lists
            .iter()
            .map(|l| l.first().copied().unwrap_or(u32::MAX))
            .collect()
    };
    TipLevels {
        nodes,
        adj,
        broke_cycles,
        band,
        band_node,
        first_lower: first(&lower),
        first_upper: first(&upper),
        ring_node,
    }
}

/// Keep the edges of a spanning forest, preferring edges whose costlier
/// end is cheapest (ties by edge), so a cycle loses the edge at its worst
/// node. Returns the adjacency and whether any edge was dropped.
fn spanning_tree(nodes: &[SkelNode], edges: &[[u32; 2]]) -> (Vec<Vec<u32>>, bool) {
    let worst = |e: &[u32; 2]| {
        nodes[e[0] as usize]
            .info
            .cost
            .max(nodes[e[1] as usize].info.cost)
    };
    let mut order: Vec<usize> = (0..edges.len()).collect();
    order.sort_by(|&a, &b| {
        worst(&edges[a])
            .total_cmp(&worst(&edges[b]))
            .then(a.cmp(&b))
    });
    let mut dsu = Dsu::new(nodes.len());
    let mut adj = vec![Vec::new(); nodes.len()];
    let mut dropped = false;
    for i in order {
        let [a, b] = edges[i];
        if dsu.union(a, b) {
            adj[a as usize].push(b);
            adj[b as usize].push(a);
        } else {
            dropped = true;
        }
    }
    for list in &mut adj {
        list.sort_unstable();
    }
    (adj, dropped)
}

/// Remove the ring nodes between the tip node and the surface tip (inside
/// the end cap, nearer the tip than the tip node): a chain of degree-2
/// rings next to the root whose level is below the root's.
fn splice_inside_cap(skel: &mut TipSkeleton) {
    let root_level = skel.nodes[0].level;
    loop {
        if skel.adj[0].len() != 1 {
            return;
        }
        let next = skel.adj[0][0] as usize;
        let node = &skel.nodes[next];
        if node.kind != NodeKind::Ring || node.level > root_level || skel.adj[next].len() != 2 {
            return;
        }
        if skel.tip_nodes.contains(&(next as u32)) {
            return;
        }
        let beyond = if skel.adj[next][0] == 0 {
            skel.adj[next][1]
        } else {
            skel.adj[next][0]
        };
        skel.adj[next].clear();
        skel.adj[0] = vec![beyond];
        let list = &mut skel.adj[beyond as usize];
        for x in list.iter_mut() {
            if *x == next as u32 {
                *x = 0;
            }
        }
        list.sort_unstable();
    }
}

/// The centre of the end cap around the source of `d`: the centroid of
/// the contour `d = s` for the smallest `s` (in steps of half an edge) with
/// `s >= factor (pi / 2) r(s)` and `s >= 1.5` mean edges, `r` the
/// contour's mean radius (the cap's equator for `factor = 1`), `d` the
/// distance of `field`, exact up to `reach`; the search stops at `max_s`.
/// Returns the position, the ring's info and `s`, or `None` when the
/// condition is not met before `reach` (or `max_s`).
pub(crate) fn cap_centre(
    graph: &MeshGraph,
    field: &Dijkstra,
    factor: f64,
    reach: f64,
    max_s: f64,
) -> Option<(Point3, NodeInfo, f64)> {
    let [found] = cap_centres(graph, field, [factor], reach, max_s);
    found
}

/// [`cap_centre`] for several `factors` in one walk over the contours
/// (each found at the first contour that meets its own condition).
pub(crate) fn cap_centres<const K: usize>(
    graph: &MeshGraph,
    field: &Dijkstra,
    factors: [f64; K],
    reach: f64,
    max_s: f64,
) -> [Option<(Point3, NodeInfo, f64)>; K] {
    let (d, order) = (&field.dist[..], &field.order[..]);
    let step = (0.5 * graph.mean_edge).max(f64::MIN_POSITIVE);
    let stop = max_s.min(reach - 2.0 * graph.max_edge);
    let half_pi = std::f64::consts::FRAC_PI_2;
    let min_s = 1.5 * graph.mean_edge;
    let mut found: [Option<(Point3, NodeInfo, f64)>; K] = std::array::from_fn(|_| None);
    let mut cands: Vec<(f64, f64, u32)> = Vec::new();
    let mut next = 0;
    // The previous contour's centroid and distance, and its g per factor.
    let mut prev: Option<(Point3, f64, [f64; K])> = None;
    let mut segs: Vec<(Point3, f64)> = Vec::new();
    let mut s = step;
    while s < stop && found.iter().any(Option::is_none) {
        // Every vertex below `s` (and some up to a bucket past it, whose
        // triangles wait in `cands` for a later `s`).
        while next < order.len() && d[order[next] as usize] < s + field.slack {
            let v = order[next] as usize;
            for k in graph.tri_offsets[v] as usize..graph.tri_offsets[v + 1] as usize {
                let t = graph.vertex_tris[k] as usize;
                if lowest_vertex(&graph.triangles[t], d) == v as u32 {
                    let x = graph.triangles[t].map(|v| d[v as usize]);
                    cands.push((x[0].min(x[1]).min(x[2]), x[0].max(x[1]).max(x[2]), t as u32));
                }
            }
            next += 1;
        }
        cands.retain(|c| c.1 >= s);
        segs.clear();
        let mut acc = RingAccum::default();
        for &(lo, _, t) in &cands {
            if lo >= s {
                continue;
            }
            if let Some((mid, len)) = crossing(graph, t, d, s) {
                acc.add(&mid, len);
                segs.push((mid, len));
            }
        }
        if acc.weight > 0.0 {
            let c = acc.centroid();
            for (m, len) in &segs {
                acc.dist += (m - c).norm() * len;
            }
            let info = acc.info();
            let g = factors.map(|f| s - f * half_pi * info.radius);
            for k in 0..K {
                // Below ~1.5 edges the contour is a vertex fan, its radius
                // meaningless.
                if found[k].is_some() || g[k] < 0.0 || s < min_s {
                    continue;
                }
                // Interpolate to the crossing g = 0 only from a contour
                // below it: a previous contour skipped for `s < min_s` may
                // already have g >= 0, and interpolating between two
                // non-negative g would extrapolate the centre far outside
                // (a thin limb's cap at under 1.5 edges).
                found[k] = Some(match prev {
                    Some((cp, sp, gp)) if gp[k] < 0.0 => {
                        let f = gp[k] / (gp[k] - g[k]);
                        (cp + (c - cp) * f, info.clone(), sp + (s - sp) * f)
                    }
                    _ => (c, info.clone(), s),
                });
            }
            prev = Some((c, s, g));
        }
        s += step;
    }
    found
}

/// [`cap_centre`] with a full distance field whose largest distance is
/// `dmax`, falling back to the last contour (or the source vertex) when
/// the condition is never met.
fn cap_centre_full(
    graph: &MeshGraph,
    field: &Dijkstra,
    dmax: f64,
    tip: u32,
    factor: f64,
) -> (Point3, NodeInfo, f64) {
    cap_centre(graph, field, factor, f64::INFINITY, 0.5 * dmax).unwrap_or_else(|| {
        (
            graph.pos[tip as usize],
            NodeInfo {
                cost: 0.0,
                frame: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                radius: 0.0,
            },
            0.0,
        )
    })
}

/// The mean radius of the whole contour `d = s` around the source of `d`
/// (every component together: the length-weighted mean distance of its
/// segments from their common centroid), or `None` when no triangle crosses
/// it; `d` the distance of `field`, exact beyond `s` by at least an edge.
/// Near a limb's base the contour is the ring around the limb where it
/// leaves the body: how thick the protrusion is there.
pub(crate) fn contour_radius(graph: &MeshGraph, field: &Dijkstra, s: f64) -> Option<f64> {
    let (d, order) = (&field.dist[..], &field.order[..]);
    let mut segs: Vec<(Point3, f64)> = Vec::new();
    let mut acc = RingAccum::default();
    for &v in order {
        if d[v as usize] >= s + field.slack {
            break;
        }
        if d[v as usize] >= s {
            // A bucket past `s`: its triangles lie above the contour.
            continue;
        }
        let v = v as usize;
        for k in graph.tri_offsets[v] as usize..graph.tri_offsets[v + 1] as usize {
            let t = graph.vertex_tris[k];
            // Each triangle once: from its nearest vertex.
            if lowest_vertex(&graph.triangles[t as usize], d) != v as u32 {
                continue;
            }
            if let Some((mid, len)) = crossing(graph, t, d, s) {
                acc.add(&mid, len);
                segs.push((mid, len));
            }
        }
    }
    if acc.weight <= 0.0 {
        return None;
    }
    let c = acc.centroid();
    for (m, len) in &segs {
        acc.dist += (m - c).norm() * len;
    }
    Some(acc.info().radius)
}

/// The vertex of `tri` of smallest `d` (ties: smallest index): a walk over
/// the vertices visits each triangle once, from it, without a set of
/// visited triangles.
#[inline]
fn lowest_vertex(tri: &[u32; 3], d: &[f64]) -> u32 {
    let key = |v: u32| (d[v as usize], v);
    let lower = |a: u32, b: u32| {
        let (ka, kb) = (key(a), key(b));
        if ka.0 < kb.0 || (ka.0 == kb.0 && ka.1 < kb.1) {
            a
        } else {
            b
        }
    };
    lower(lower(tri[0], tri[1]), tri[2])
}

/// The segment where the contour `d = s` crosses triangle `t`: its
/// midpoint and length (plus 1e-12, so a degenerate one still counts), the
/// crossing points interpolated on the triangle's edges; `None` when the
/// contour does not cross it.
#[inline]
fn crossing(graph: &MeshGraph, t: u32, d: &[f64], s: f64) -> Option<(Point3, f64)> {
    let tri = graph.triangles[t as usize];
    let mut pts = [Point3::origin(); 2];
    let mut found = 0;
    for e in 0..3 {
        let (a, b) = (tri[e] as usize, tri[(e + 1) % 3] as usize);
        let (da, db) = (d[a], d[b]);
        if (da < s) != (db < s) && found < 2 {
            let f = ((s - da) / (db - da)).clamp(0.0, 1.0);
            pts[found] = graph.pos[a] + (graph.pos[b] - graph.pos[a]) * f;
            found += 1;
        }
    }
    (found == 2).then(|| {
        let len = (pts[1] - pts[0]).norm() + 1e-12;
        (Point3::from((pts[0].coords + pts[1].coords) * 0.5), len)
    })
}
