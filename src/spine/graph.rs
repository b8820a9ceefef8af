//! The single graph G (thesis 3.4): with the tips tracked, each frame's tree
//! is reduced to the subtree joining its tracked tips (the re-merge keeping
//! only limbs to the K tracked tips: every other branch is pruned) and its
//! topology taken as the splits of that subtree ([`FrameTree::topology`]).
//! The most frequent topology among the frames where every tracked tip is
//! present is G. Its junctions are known by the labels of their branches, so
//! each is found in any frame as the median of three tips from three
//! different branches, whatever the frame's node order or exact topology;
//! its limbs are the chains between junctions and tips.

use super::SpineLimb;
use super::SpineReport;
use super::correspond::Tracking;
use super::limbs::{FrameTree, Labels, Topology};
use std::collections::HashMap;

/// How a node of G is found in a frame.
#[derive(Debug, Clone, PartialEq)]
pub enum GraphNode {
    /// The tip of tracked limb `label`.
    Tip(usize),
    /// A junction: the labels of the tips behind each of its branches; its
    /// image is where three of them meet.
    Junction(Vec<Labels>),
    /// With two tip limbs only: the arc-length midpoint between them.
    Midpoint(usize, usize),
    /// With one tip limb only: the skeleton node farthest from its tip.
    Farthest(usize),
}

/// A limb of G: the chain from node `proximal` (root side) to `distal`.
#[derive(Debug, Clone, PartialEq)]
pub struct GraphLimb {
    /// Node of G at the proximal end.
    pub proximal: usize,
    /// Node of G at the distal end.
    pub distal: usize,
    /// The limb ending at `proximal`, `None` when `proximal` is the root.
    pub parent: Option<usize>,
}

/// The single graph G.
#[derive(Debug, Clone, PartialEq)]
pub struct SingleGraph {
    /// Nodes: tips `0..k` first (node `l` is the tip of label `l`), then
    /// junctions.
    pub nodes: Vec<GraphNode>,
    /// The root junction (in the body: the junction with the largest ring,
    /// or without ring radii the most central, by vote over G's frames).
    pub root: usize,
    /// Limbs, in id order: depth first from the root, children in order of
    /// the smallest label behind them.
    pub limbs: Vec<GraphLimb>,
    /// The limb ending at the tip of each label.
    pub tip_limb: Vec<usize>,
}

/// Per frame: the tip node of each label (`None` where not seen).
pub fn tip_nodes(tree: &FrameTree, labels: &[Option<usize>], k: usize) -> Vec<Option<u32>> {
    let mut out = vec![None; k];
    for (t, l) in labels.iter().enumerate() {
        if let Some(l) = *l {
            out[l] = Some(tree.tips[t]);
        }
    }
    out
}

impl SingleGraph {
    /// The limbs as `spine.json` lists them.
    pub fn spine_limbs(&self, samples: usize) -> Vec<SpineLimb> {
        self.limbs
            .iter()
            .enumerate()
            .map(|(id, l)| SpineLimb {
                id,
                parent: l.parent,
                samples,
            })
            .collect()
    }

    /// Where each node of G is in `tree` (`None` where it cannot be found:
    /// its tip unseen, fewer than three of a junction's branches seen).
    pub fn images(&self, tree: &FrameTree, tips: &[Option<u32>]) -> Vec<Option<u32>> {
        self.nodes
            .iter()
            .map(|n| match n {
                GraphNode::Tip(l) => tips[*l],
                GraphNode::Junction(branches) => {
                    let seen: Vec<u32> = branches
                        .iter()
                        .filter_map(|b| {
                            (0..tips.len())
                                .filter(|l| b & (1 << l) != 0)
                                .find_map(|l| tips[l])
                        })
                        .take(3)
                        .collect();
                    match seen[..] {
                        [a, b, c] => tree.median(a, b, c),
                        _ => None,
                    }
                }
                GraphNode::Midpoint(a, b) => tree.midpoint(tips[*a]?, tips[*b]?),
                GraphNode::Farthest(a) => Some(tree.farthest_from(tips[*a]?)),
            })
            .collect()
    }
}

/// Labels behind `next` seen from `from` in the undirected graph `adj`
/// whose nodes `0..k` are the tips of labels `0..k`.
fn side(adj: &[Vec<usize>], k: usize, from: usize, next: usize) -> Labels {
    let mut out: Labels = 0;
    let mut stack = vec![(from, next)];
    while let Some((p, v)) = stack.pop() {
        if v < k {
            out |= 1 << v;
        }
        for &w in &adj[v] {
            if w != p {
                stack.push((v, w));
            }
        }
    }
    out
}

/// The tree of a topology over `k` labels (`k >= 3`): tips `0..k`, then one
/// junction per cluster (the top cluster first). Labels missing from the
/// topology hang from the top junction. Returns the adjacency.
fn build_tree(topology: &Topology, k: usize) -> Vec<Vec<usize>> {
    let all = topology.labels;
    let r = if all == 0 {
        0
    } else {
        all.trailing_zeros() as usize
    };
    let top = all & !(1 << r);
    let mut clusters: Vec<Labels> = vec![top];
    let mut splits: Vec<Labels> = topology
        .splits
        .iter()
        .copied()
        .filter(|&s| s != top)
        .collect();
    splits.sort_by_key(|s| (std::cmp::Reverse(s.count_ones()), *s));
    clusters.extend(splits);
    let n = k + clusters.len();
    let mut adj = vec![Vec::new(); n];
    let link = |a: usize, b: usize, adj: &mut Vec<Vec<usize>>| {
        adj[a].push(b);
        adj[b].push(a);
    };
    // The smallest cluster strictly containing `set`.
    let container = |set: Labels| {
        clusters
            .iter()
            .enumerate()
            .filter(|(_, c)| **c & set == set && **c != set)
            .min_by_key(|(_, c)| c.count_ones())
            .map(|(i, _)| i)
    };
    for (i, &c) in clusters.iter().enumerate().skip(1) {
        let p = container(c).unwrap_or(0);
        link(k + p, k + i, &mut adj);
    }
    for l in 0..k {
        if l == r || all & (1 << l) == 0 {
            link(l, k, &mut adj);
        } else {
            let p = container(1 << l).unwrap_or(0);
            link(l, k + p, &mut adj);
        }
    }
    adj
}

/// The single graph G of a tracked sequence (see the module doc); records
/// how many frames share its topology in `report`.
pub fn single_graph(
    trees: &[FrameTree],
    tracking: &Tracking,
    report: &mut SpineReport,
) -> SingleGraph {
    let k = tracking.k;
    let tips: Vec<Vec<Option<u32>>> = trees
        .iter()
        .zip(&tracking.labels)
        .map(|(t, l)| tip_nodes(t, l, k))
        .collect();
    let (nodes, adj, votes_from): (Vec<GraphNode>, Vec<Vec<usize>>, Vec<usize>) = if k >= 3 {
        let topologies: Vec<Topology> = trees
            .iter()
            .zip(&tips)
            .map(|(t, tips)| {
                let labelled: Vec<(u32, usize)> = tips
                    .iter()
                    .enumerate()
                    .filter_map(|(l, v)| v.map(|v| (v, l)))
                    .collect();
                t.topology(&labelled)
            })
            .collect();
        let most = topologies
            .iter()
            .map(|t| t.labels.count_ones())
            .max()
            .unwrap_or(0);
        let mut freq: HashMap<&Topology, (usize, usize)> = HashMap::new();
        for (f, t) in topologies.iter().enumerate() {
            if t.labels.count_ones() == most {
                freq.entry(t).or_insert((0, f)).0 += 1;
            }
        }
        let (g_topology, (count, _)) = freq
            .iter()
            .max_by(|a, b| a.1.0.cmp(&b.1.0).then(b.1.1.cmp(&a.1.1)))
            .map(|(t, c)| ((*t).clone(), *c))
            .unwrap_or_default();
        report.topology_frames = [count, freq.values().map(|c| c.0).sum()];
        if (most as usize) < k {
            report.warnings.push(format!(
                "no frame shows all {k} tracked tips at once (at most {most}): the missing limbs hang from the top junction of G"
            ));
        }
        let adj = build_tree(&g_topology, k);
        let mut nodes: Vec<GraphNode> = (0..k).map(GraphNode::Tip).collect();
        for j in k..adj.len() {
            let branches = adj[j].iter().map(|&n| side(&adj, k, j, n)).collect();
            nodes.push(GraphNode::Junction(branches));
        }
        let votes_from = (0..trees.len())
            .filter(|&f| topologies[f] == g_topology)
            .collect();
        (nodes, adj, votes_from)
    } else if k == 2 {
        let nodes = vec![
            GraphNode::Tip(0),
            GraphNode::Tip(1),
            GraphNode::Midpoint(0, 1),
        ];
        (nodes, vec![vec![2], vec![2], vec![0, 1]], Vec::new())
    } else {
        let nodes = vec![GraphNode::Tip(0), GraphNode::Farthest(0)];
        (nodes, vec![vec![1], vec![0]], Vec::new())
    };
    let mut graph = SingleGraph {
        nodes,
        root: k,
        limbs: Vec::new(),
        tip_limb: vec![0; k],
    };
    // Root vote: the junction with the largest ring (or the most central).
    let mut votes = vec![0usize; graph.nodes.len()];
    for &f in &votes_from {
        let tree = &trees[f];
        let images = graph.images(tree, &tips[f]);
        let seen: Vec<u32> = tips[f].iter().flatten().copied().collect();
        let score = |v: u32| {
            if tree.radius.is_empty() {
                -seen
                    .iter()
                    .filter_map(|&t| tree.path_length(v, t))
                    .fold(0.0, f64::max)
            } else {
                tree.radius[v as usize]
            }
        };
        let best = (k..graph.nodes.len())
            .filter_map(|j| images[j].map(|v| (j, score(v))))
            .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)));
        if let Some((j, _)) = best {
            votes[j] += 1;
        }
    }
    if let Some((j, _)) = votes
        .iter()
        .enumerate()
        .skip(k)
        .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(&a.0)))
    {
        graph.root = j;
    }
    // Limbs depth first from the root.
    let min_label = |from: usize, next: usize| side(&adj, k, from, next).trailing_zeros();
    let mut stack: Vec<(usize, usize, Option<usize>)> = Vec::new();
    let push_children = |v: usize, p: usize, limb: Option<usize>, stack: &mut Vec<_>| {
        let mut children: Vec<usize> = adj[v].iter().copied().filter(|&w| w != p).collect();
        children.sort_by_key(|&w| std::cmp::Reverse((min_label(v, w), w)));
        for w in children {
            stack.push((v, w, limb));
        }
    };
    push_children(graph.root, usize::MAX, None, &mut stack);
    while let Some((v, w, parent)) = stack.pop() {
        let id = graph.limbs.len();
        graph.limbs.push(GraphLimb {
            proximal: v,
            distal: w,
            parent,
        });
        if let GraphNode::Tip(l) = graph.nodes[w] {
            graph.tip_limb[l] = id;
        }
        push_children(w, v, Some(id), &mut stack);
    }
    graph
}
