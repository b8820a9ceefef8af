//! One frame's skeleton S_t as a tree the Spine can query: validated
//! indices, a spanning forest (an edge that would close a cycle is
//! ignored), paths between nodes, the median of three nodes (where three
//! branches meet: a junction), and the topology of the subtree that joins a
//! set of labelled tips (its splits), which is how limbs are told apart as
//! the chains between junctions and tips without any per-frame node order.

use crate::geometry::Point3;
use crate::skeleton::Skeleton;
use std::collections::{BTreeSet, VecDeque};

use super::SpineError;

/// A set of limb labels (bit `l` = label `l`); the Spine tracks at most
/// [`MAX_LIMBS`] tip limbs.
pub type Labels = u128;

/// The most tip limbs a Spine can track (the width of [`Labels`]).
pub const MAX_LIMBS: usize = 128;

/// A frame's topology over its labelled tips: the non-trivial splits of the
/// subtree joining them (each split = the labels on the side of an edge
/// that does not hold the smallest label, with at least two labels on each
/// side). Two frames have the same topology iff they have the same label
/// set and the same splits.
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Topology {
    /// The labels present.
    pub labels: Labels,
    /// The non-trivial splits, sorted.
    pub splits: BTreeSet<Labels>,
}

/// Only the distal part of a chain (this fraction of its arc length, from
/// the tip) is matched against: near the body, chains of neighbouring
/// limbs converge.
pub const CHAIN_DISTAL: f64 = 2.0 / 3.0;

/// Distance from `p` to the distal part of `chain` (tip first; see
/// [`CHAIN_DISTAL`]); infinite for a chain of fewer than two points.
pub fn distance_to_distal(p: &Point3, chain: &[Point3]) -> f64 {
    let total: f64 = chain.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    let limit = total * CHAIN_DISTAL;
    let mut best = f64::INFINITY;
    let mut along = 0.0;
    for w in chain.windows(2) {
        if along > limit {
            break;
        }
        let d = w[1] - w[0];
        let len2 = d.norm_squared();
        let t = if len2 > 0.0 {
            ((p - w[0]).dot(&d) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        best = best.min((w[0] + d * t - p).norm());
        along += len2.sqrt();
    }
    best
}

/// How far an observed tip `x` with limb chain `chain` is from a track
/// predicted at `pred` with chain `pred_chain`: the tip distance, or, when
/// less, how far one limb's tip is from the other's distal chain: a limb
/// seen shorter (its foot lost) or longer than before is still the same
/// limb, where a neighbour's tip is not on it.
pub fn limb_distance(x: &Point3, chain: &[Point3], pred: &Point3, pred_chain: &[Point3]) -> f64 {
    let tip = (x - pred).norm();
    tip.min(distance_to_distal(x, pred_chain))
        .min(distance_to_distal(pred, chain))
}

/// One frame's skeleton as a queryable tree.
#[derive(Debug, Clone)]
pub struct FrameTree {
    /// The session frame index.
    pub frame: usize,
    /// Node positions, world frame, session units.
    pub nodes: Vec<Point3>,
    /// Ring radius per node (empty when the skeleton has no `info`).
    pub radius: Vec<f64>,
    /// Node index of each tip, in the skeleton's `tips` order.
    pub tips: Vec<u32>,
    /// Diagonal of the bounding box of the nodes, session units.
    pub size: f64,
    parent: Vec<u32>,
    depth: Vec<u32>,
    /// Arc length from the root of the node's component.
    dist: Vec<f64>,
    component: Vec<u32>,
    /// Nodes in breadth-first order (parents before children).
    order: Vec<u32>,
    /// Neighbours in the spanning forest.
    forest: Vec<Vec<u32>>,
}

impl FrameTree {
    /// Validate `skeleton` and build its spanning forest. Errors name the
    /// frame and the offending field and index.
    pub fn new(skeleton: &Skeleton) -> Result<Self, SpineError> {
        let frame = skeleton.frame;
        let bad = |what: String| SpineError::BadSkeleton { frame, what };
        let n = skeleton.nodes.len();
        if n > u32::MAX as usize {
            return Err(bad(format!("{n} nodes: too many")));
        }
        let mut nodes = Vec::with_capacity(n);
        for (i, p) in skeleton.nodes.iter().enumerate() {
            if !p.iter().all(|c| c.is_finite()) {
                return Err(bad(format!("nodes[{i}] has a non-finite coordinate")));
            }
            nodes.push(Point3::new(p[0], p[1], p[2]));
        }
        let mut adjacency: Vec<Vec<u32>> = vec![Vec::new(); n];
        for (e, &[a, b]) in skeleton.edges.iter().enumerate() {
            for v in [a, b] {
                if v as usize >= n {
                    return Err(bad(format!(
                        "edges[{e}] names node {v}, but there are {n} nodes"
                    )));
                }
            }
            if a != b {
                adjacency[a as usize].push(b);
                adjacency[b as usize].push(a);
            }
        }
        let mut seen_tip = vec![false; n];
        for (t, &v) in skeleton.tips.iter().enumerate() {
            if v as usize >= n {
                return Err(bad(format!(
                    "tips[{t}] names node {v}, but there are {n} nodes"
                )));
            }
            if std::mem::replace(&mut seen_tip[v as usize], true) {
                return Err(bad(format!("tips[{t}] repeats node {v}")));
            }
        }
        let radius = if skeleton.info.is_empty() {
            Vec::new()
        } else if skeleton.info.len() != n {
            return Err(bad(format!(
                "info has {} entries for {n} nodes",
                skeleton.info.len()
            )));
        } else {
            skeleton.info.iter().map(|i| i.radius).collect()
        };
        // Breadth-first spanning forest.
        let none = u32::MAX;
        let mut parent = vec![none; n];
        let mut depth = vec![0u32; n];
        let mut dist = vec![0.0; n];
        let mut component = vec![none; n];
        let mut order = Vec::with_capacity(n);
        let mut queue = VecDeque::new();
        let mut c = 0u32;
        for start in 0..n {
            if component[start] != none {
                continue;
            }
            component[start] = c;
            parent[start] = start as u32;
            queue.push_back(start as u32);
            while let Some(v) = queue.pop_front() {
                order.push(v);
                for &w in &adjacency[v as usize] {
                    if component[w as usize] == none {
                        component[w as usize] = c;
                        parent[w as usize] = v;
                        depth[w as usize] = depth[v as usize] + 1;
                        dist[w as usize] =
                            dist[v as usize] + (nodes[w as usize] - nodes[v as usize]).norm();
                        queue.push_back(w);
                    }
                }
            }
            c += 1;
        }
        let mut forest: Vec<Vec<u32>> = vec![Vec::new(); n];
        for v in 0..n {
            let p = parent[v] as usize;
            if p != v {
                forest[v].push(p as u32);
                forest[p].push(v as u32);
            }
        }
        let size = if nodes.is_empty() {
            0.0
        } else {
            let mut lo = nodes[0];
            let mut hi = nodes[0];
            for p in &nodes {
                lo = lo.inf(p);
                hi = hi.sup(p);
            }
            (hi - lo).norm()
        };
        Ok(Self {
            frame,
            nodes,
            radius,
            tips: skeleton.tips.clone(),
            size,
            parent,
            depth,
            dist,
            component,
            order,
            forest,
        })
    }

    /// The limb chain of tip `t` (index into [`FrameTree::tips`]): node
    /// positions from the tip inward along the tree, up to and including
    /// the first junction (a node with three or more neighbours) or until
    /// `max_length` of arc is covered. It is what a limb looks like in this
    /// frame whatever happened to its far end: a leg whose foot the carving
    /// lost still has its femur and tibia (thesis 3.3 matches limbs, not
    /// points).
    pub fn tip_chain(&self, t: usize, max_length: f64) -> Vec<Point3> {
        self.tip_chain_nodes(t, max_length)
            .iter()
            .map(|&v| self.nodes[v as usize])
            .collect()
    }

    /// The median ring radius along the limb chain of tip `t` (see
    /// [`FrameTree::tip_chain`]); 0 when the skeleton has no radii.
    pub fn chain_radius(&self, t: usize, max_length: f64) -> f64 {
        if self.radius.is_empty() {
            return 0.0;
        }
        let mut r: Vec<f64> = self
            .tip_chain_nodes(t, max_length)
            .iter()
            .map(|&v| self.radius[v as usize])
            .collect();
        r.sort_by(f64::total_cmp);
        r[r.len() / 2]
    }

    /// Node indices of the limb chain of tip `t`, tip first.
    fn tip_chain_nodes(&self, t: usize, max_length: f64) -> Vec<u32> {
        let mut v = self.tips[t];
        let mut from = u32::MAX;
        let mut out = vec![v];
        let mut length = 0.0;
        loop {
            let next: Vec<u32> = self.forest[v as usize]
                .iter()
                .copied()
                .filter(|&w| w != from)
                .collect();
            if next.len() != 1 || (from != u32::MAX && self.forest[v as usize].len() > 2) {
                break;
            }
            let w = next[0];
            length += (self.nodes[w as usize] - self.nodes[v as usize]).norm();
            out.push(w);
            if length >= max_length || self.forest[w as usize].len() > 2 {
                break;
            }
            from = v;
            v = w;
        }
        out
    }

    /// Position of tip `t` (index into [`FrameTree::tips`]).
    pub fn tip_point(&self, t: usize) -> Point3 {
        self.nodes[self.tips[t] as usize]
    }

    /// Whether nodes `a` and `b` are connected.
    pub fn connected(&self, a: u32, b: u32) -> bool {
        self.component[a as usize] == self.component[b as usize]
    }

    /// Lowest common ancestor in the spanning forest (`None` across
    /// components).
    fn lca(&self, mut a: u32, mut b: u32) -> Option<u32> {
        if !self.connected(a, b) {
            return None;
        }
        while self.depth[a as usize] > self.depth[b as usize] {
            a = self.parent[a as usize];
        }
        while self.depth[b as usize] > self.depth[a as usize] {
            b = self.parent[b as usize];
        }
        while a != b {
            a = self.parent[a as usize];
            b = self.parent[b as usize];
        }
        Some(a)
    }

    /// The tree path from `a` to `b`, both included (`None` across
    /// components).
    pub fn path(&self, a: u32, b: u32) -> Option<Vec<u32>> {
        let m = self.lca(a, b)?;
        let mut up = vec![a];
        let mut v = a;
        while v != m {
            v = self.parent[v as usize];
            up.push(v);
        }
        let mut down = Vec::new();
        let mut v = b;
        while v != m {
            down.push(v);
            v = self.parent[v as usize];
        }
        up.extend(down.into_iter().rev());
        Some(up)
    }

    /// Arc length of the tree path between `a` and `b` (`None` across
    /// components).
    pub fn path_length(&self, a: u32, b: u32) -> Option<f64> {
        let m = self.lca(a, b)?;
        Some(self.dist[a as usize] + self.dist[b as usize] - 2.0 * self.dist[m as usize])
    }

    /// The median of three nodes: the one node on all three pairwise paths,
    /// where the branches towards `a`, `b` and `c` meet (`None` unless all
    /// three are connected).
    pub fn median(&self, a: u32, b: u32, c: u32) -> Option<u32> {
        let ab = self.lca(a, b)?;
        let bc = self.lca(b, c)?;
        let ac = self.lca(a, c)?;
        [ab, bc, ac]
            .into_iter()
            .max_by_key(|&v| self.depth[v as usize])
    }

    /// The node farthest (by arc length) from `a` in its component.
    pub fn farthest_from(&self, a: u32) -> u32 {
        let mut best = (a, 0.0);
        for v in 0..self.nodes.len() as u32 {
            if let Some(d) = self.path_length(a, v)
                && d > best.1
            {
                best = (v, d);
            }
        }
        best.0
    }

    /// The node of the path `a -> b` nearest its arc-length midpoint.
    pub fn midpoint(&self, a: u32, b: u32) -> Option<u32> {
        let half = self.path_length(a, b)? / 2.0;
        let path = self.path(a, b)?;
        path.into_iter().min_by(|&u, &v| {
            let du = (self.path_length(a, u).unwrap_or(0.0) - half).abs();
            let dv = (self.path_length(a, v).unwrap_or(0.0) - half).abs();
            du.total_cmp(&dv)
        })
    }

    /// The topology of the subtree joining the labelled nodes
    /// `labelled[(node, label)]` of the component holding the most of them
    /// (ties: the first); labels in other components are left out of the
    /// topology's label set.
    pub fn topology(&self, labelled: &[(u32, usize)]) -> Topology {
        let mut per_component: std::collections::BTreeMap<u32, usize> = Default::default();
        for &(v, _) in labelled {
            *per_component.entry(self.component[v as usize]).or_default() += 1;
        }
        let Some(main) = per_component
            .iter()
            .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))
            .map(|(c, _)| *c)
        else {
            return Topology {
                labels: 0,
                splits: BTreeSet::new(),
            };
        };
        let mut below: Vec<Labels> = vec![0; self.nodes.len()];
        let mut labels: Labels = 0;
        for &(v, l) in labelled {
            if self.component[v as usize] == main {
                below[v as usize] |= 1 << l;
                labels |= 1 << l;
            }
        }
        let lowest: Labels = labels & labels.wrapping_neg();
        let total = labels.count_ones();
        // Children before parents: accumulate subtree label sets.
        for &v in self.order.iter().rev() {
            let p = self.parent[v as usize];
            if p != v {
                let b = below[v as usize];
                below[p as usize] |= b;
            }
        }
        let mut splits = BTreeSet::new();
        for &v in &self.order {
            if self.component[v as usize] != main || self.parent[v as usize] == v {
                continue;
            }
            let side = below[v as usize];
            let n = side.count_ones();
            if n >= 2 && n + 2 <= total {
                let side = if side & lowest != 0 {
                    labels & !side
                } else {
                    side
                };
                splits.insert(side);
            }
        }
        Topology { labels, splits }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Y: node 0 at the junction, three arms of two nodes each, plus a
    /// second junction on arm c with a fourth arm d: tips 2, 4, 6, 8.
    ///
    /// ```text
    ///   2 - 1 - 0 - 3 - 4
    ///           |
    ///           5 - 6
    ///           |
    ///           7 - 8
    /// ```
    fn forked() -> Skeleton {
        let nodes = vec![
            [0.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [-2.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [0.0, -1.0, 0.0],
            [1.0, -1.0, 0.0],
            [0.0, -2.0, 0.0],
            [0.0, -3.0, 0.0],
        ];
        let edges = vec![
            [0, 1],
            [1, 2],
            [0, 3],
            [3, 4],
            [0, 5],
            [5, 6],
            [5, 7],
            [7, 8],
        ];
        Skeleton {
            frame: 3,
            nodes,
            edges,
            tips: vec![2, 4, 6, 8],
            flags: vec![],
            info: vec![],
        }
    }

    #[test]
    fn a_tip_chain_runs_inward_to_the_first_junction_or_its_length() {
        let t = FrameTree::new(&forked()).unwrap();
        let at = |v: &[Point3]| v.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>();
        // Tip 2 (index 0) runs to the junction 0 through node 1.
        assert_eq!(
            at(&t.tip_chain(0, 10.0)),
            vec![[-2.0, 0.0], [-1.0, 0.0], [0.0, 0.0]]
        );
        // Tip 8 (index 3) stops at junction 5; with 1 unit of arc, at 7.
        assert_eq!(
            at(&t.tip_chain(3, 10.0)),
            vec![[0.0, -3.0], [0.0, -2.0], [0.0, -1.0]]
        );
        assert_eq!(at(&t.tip_chain(3, 1.0)), vec![[0.0, -3.0], [0.0, -2.0]]);
    }

    #[test]
    fn paths_medians_and_lengths_follow_the_tree() {
        let t = FrameTree::new(&forked()).unwrap();
        assert_eq!(t.path(2, 4).unwrap(), vec![2, 1, 0, 3, 4]);
        assert_eq!(t.path(6, 8).unwrap(), vec![6, 5, 7, 8]);
        assert_eq!(t.median(2, 4, 8), Some(0));
        assert_eq!(t.median(6, 8, 2), Some(5));
        assert!((t.path_length(2, 8).unwrap() - 5.0).abs() < 1e-12);
        assert_eq!(t.farthest_from(6), 2);
        assert_eq!(t.midpoint(2, 4), Some(0));
    }

    #[test]
    fn the_two_junction_tree_has_one_split_whatever_the_labels() {
        let t = FrameTree::new(&forked()).unwrap();
        // Labels 0..3 on tips 2, 4, 6, 8: the split separates {6, 8} = {2, 3}.
        let topo = t.topology(&[(2, 0), (4, 1), (6, 2), (8, 3)]);
        assert_eq!(topo.labels, 0b1111);
        assert_eq!(
            topo.splits.iter().copied().collect::<Vec<_>>(),
            vec![0b1100]
        );
        // The same tree with labels permuted so the lowest label is on the
        // other side gives the complementary side, normalized the same way.
        let topo = t.topology(&[(2, 2), (4, 3), (6, 0), (8, 1)]);
        assert_eq!(
            topo.splits.iter().copied().collect::<Vec<_>>(),
            vec![0b1100]
        );
        // Three tips: no non-trivial split (a star).
        let topo = t.topology(&[(2, 0), (4, 1), (6, 2)]);
        assert!(topo.splits.is_empty());
    }

    #[test]
    fn a_cycle_is_broken_and_a_second_component_is_left_out() {
        let mut s = forked();
        s.edges.push([2, 8]); // closes a cycle
        s.nodes.push([9.0, 9.0, 9.0]);
        s.nodes.push([9.0, 9.0, 8.0]);
        s.edges.push([9, 10]);
        s.tips.push(10);
        let t = FrameTree::new(&s).unwrap();
        assert!(t.path(2, 10).is_none());
        let topo = t.topology(&[(2, 0), (4, 1), (6, 2), (8, 3), (10, 4)]);
        assert_eq!(topo.labels, 0b1111);
    }

    #[test]
    fn malformed_skeletons_are_refused_with_the_frame_and_field() {
        let mut s = forked();
        s.edges.push([0, 42]);
        let e = FrameTree::new(&s).unwrap_err().to_string();
        assert!(
            e.contains("frame 3") && e.contains("edges[8]") && e.contains("42"),
            "{e}"
        );
        let mut s = forked();
        s.tips.push(2);
        let e = FrameTree::new(&s).unwrap_err().to_string();
        assert!(e.contains("tips[4]") && e.contains("repeats"), "{e}");
        let mut s = forked();
        s.nodes[1][2] = f64::INFINITY;
        let e = FrameTree::new(&s).unwrap_err().to_string();
        assert!(e.contains("nodes[1]"), "{e}");
        let mut s = forked();
        s.info = vec![];
        s.tips = vec![99];
        assert!(
            FrameTree::new(&s)
                .unwrap_err()
                .to_string()
                .contains("tips[0]")
        );
    }
}
