//! Merging the per-tip skeletons into the frame's skeleton S_t (thesis 3.2).
//!
//! Each per-tip tree is first pruned to the paths between limb tips (the
//! rest are level-set ends that are no limb: bumps, noise islands). Its
//! key nodes (tips and branchings) cut it into limbs: chains between
//! junctions or between a junction and a tip. A limb is identified across
//! trees by the split of the tip set it induces (the tips on either side),
//! which is the thesis' leaf-node-seeking topology matching: tips are the
//! supernodes, and walking inward from corresponding tips reaches
//! corresponding junctions. Junctions joined by a limb shorter than their
//! own radius coincide and merge into one metanode (two nearby 3-way
//! junctions become a 4-way one). The most frequent topology among the
//! trees (ties: best total quality) gives the structure of S_t; each of its
//! limbs is copied from the tree where it has the best quality
//! Q_L = N - sum C_i / C_max (N: nodes of the limb, C_max the largest node
//! cost over all trees), and each tip is the end-cap centre from its own
//! tree. The result is one tree whose leaves are exactly the tips.

use super::NodeInfo;
use super::levels::{Dsu, NodeKind, SkelNode, TipSkeleton};
use crate::geometry::Point3;

/// Tips beyond this count are not merged (masks are 128-bit).
pub(crate) const MAX_TIPS: usize = 128;

/// A limb of one per-tip tree.
#[derive(Debug, Clone)]
struct Limb {
    /// Canonical tip split: the side not containing tip 0.
    mask: u128,
    /// Node ids in the source tree, from the end away from `mask` to the
    /// end on `mask`'s side; both key ends included.
    nodes: Vec<u32>,
    /// Quality Q_L (set once C_max is known).
    quality: f64,
}

/// One tree reduced to its limbs.
#[derive(Debug, Clone)]
struct Topology {
    limbs: Vec<Limb>,
    /// Metanode representative of each key node (identity elsewhere).
    meta: Vec<u32>,
    /// Positions of the metanodes (by representative).
    meta_pos: Vec<Option<Point3>>,
    /// Sorted masks of the inner limbs (the signature).
    signature: Vec<u128>,
}

/// The merged skeleton: nodes with their info, edges, and tip node ids in
/// tip order.
#[derive(Debug, Clone, Default)]
pub(crate) struct Merged {
    pub nodes: Vec<Point3>,
    pub info: Vec<NodeInfo>,
    pub edges: Vec<[u32; 2]>,
    pub tips: Vec<u32>,
}

/// Reduce tree `skel` (rooted at its tip node 0, tip `own`) to limbs.
fn topology(skel: &TipSkeleton, own: usize, ntips: usize, metanode: f64) -> Topology {
    let n = skel.nodes.len();
    let all: u128 = if ntips >= 128 {
        u128::MAX
    } else {
        (1u128 << ntips) - 1
    };
    let mut tipset = vec![0u128; n];
    for (k, &node) in skel.tip_nodes.iter().enumerate() {
        tipset[node as usize] |= 1u128 << k;
    }
    tipset[0] |= 1u128 << own;
    // Depth-first order from the root.
    let mut parent = vec![u32::MAX; n];
    let mut order = Vec::with_capacity(n);
    let mut stack = vec![0u32];
    parent[0] = 0;
    while let Some(v) = stack.pop() {
        order.push(v);
        for &u in skel.adj[v as usize].iter().rev() {
            if parent[u as usize] == u32::MAX {
                parent[u as usize] = v;
                stack.push(u);
            }
        }
    }
    let mut below = tipset.clone();
    for &v in order.iter().rev() {
        if v != 0 {
            let p = parent[v as usize] as usize;
            below[p] |= below[v as usize];
        }
    }
    below[0] &= !(1u128 << own);
    below[0] |= tipset[0] & !(1u128 << own);
    let kept = |v: u32| v == 0 || below[v as usize] != 0;
    let mut children = vec![0usize; n];
    for &v in &order {
        if v != 0 && kept(v) {
            children[parent[v as usize] as usize] += 1;
        }
    }
    let is_key = |v: u32| v == 0 || tipset[v as usize] != 0 || children[v as usize] >= 2;
    let is_tip = |v: u32| v == 0 || tipset[v as usize] != 0;
    let mut limbs = Vec::new();
    let mut junction_dsu = Dsu::new(n);
    let mut contracted: Vec<Vec<u32>> = Vec::new();
    for &k in &order {
        if k == 0 || !kept(k) || !is_key(k) {
            continue;
        }
        let mut chain = vec![k];
        let mut v = parent[k as usize];
        while !is_key(v) {
            chain.push(v);
            v = parent[v as usize];
        }
        chain.push(v);
        // chain: from K (sub side) up to P.
        let sub = below[k as usize];
        let inner = !is_tip(k) && !is_tip(v);
        if inner {
            let length: f64 = chain
                .windows(2)
                .map(|w| (skel.nodes[w[0] as usize].pos - skel.nodes[w[1] as usize].pos).norm())
                .sum();
            // The limb's radius from its rings: a junction band's spread
            // (its vertices reach into every limb it joins) is no radius.
            let mut ring_radii: Vec<f64> = chain
                .iter()
                .filter(|&&x| skel.nodes[x as usize].kind == NodeKind::Ring)
                .map(|&x| skel.nodes[x as usize].info.radius)
                .collect();
            ring_radii.sort_unstable_by(f64::total_cmp);
            let rings = ring_radii.get(ring_radii.len() / 2).copied().unwrap_or(0.0);
            let radius = if rings > 0.0 {
                rings
            } else {
                chain
                    .iter()
                    .map(|&x| skel.nodes[x as usize].info.radius)
                    .fold(0.0, f64::max)
            };
            if length < metanode * radius {
                junction_dsu.union(k, v);
                contracted.push(chain);
                continue;
            }
        }
        let canonical = if sub & 1 != 0 { all & !sub } else { sub };
        if canonical == sub {
            // K's side is the mask's: list from P to K.
            chain.reverse();
        }
        limbs.push(Limb {
            mask: canonical,
            nodes: chain,
            quality: 0.0,
        });
    }
    let meta: Vec<u32> = (0..n as u32).map(|v| junction_dsu.find(v)).collect();
    let mut sums: Vec<(usize, nalgebra::Vector3<f64>)> = vec![(0, nalgebra::Vector3::zeros()); n];
    for chain in &contracted {
        for &x in chain {
            let r = meta[x as usize] as usize;
            sums[r].0 += 1;
            sums[r].1 += skel.nodes[x as usize].pos.coords;
        }
    }
    let meta_pos = sums
        .iter()
        .map(|(c, s)| (*c > 0).then(|| Point3::from(s / *c as f64)))
        .collect();
    for limb in &mut limbs {
        for x in limb.nodes.iter_mut() {
            *x = meta[*x as usize];
        }
        limb.nodes.dedup();
    }
    let mut signature: Vec<u128> = limbs
        .iter()
        .filter(|l| l.mask.count_ones() >= 2 && (all & !l.mask).count_ones() >= 2)
        .map(|l| l.mask)
        .collect();
    signature.sort_unstable();
    Topology {
        limbs,
        meta,
        meta_pos,
        signature,
    }
}

/// Limb quality Q_L = N - sum C_i / C_max over the limb's inner nodes.
fn quality(limb: &Limb, nodes: &[SkelNode], cmax: f64) -> f64 {
    let inner = &limb.nodes[1..limb.nodes.len().saturating_sub(1).max(1)];
    inner.len() as f64
        - inner
            .iter()
            .map(|&x| nodes[x as usize].info.cost / cmax)
            .sum::<f64>()
}

/// Merge the per-tip trees (tree `k` is rooted at tip `k`).
pub(crate) fn merge(skels: &[TipSkeleton], metanode: f64) -> Merged {
    let ntips = skels.len();
    if ntips == 0 {
        return Merged::default();
    }
    if ntips == 1 {
        return single_chain(&skels[0]);
    }
    let mut topos: Vec<Topology> = skels
        .iter()
        .enumerate()
        .map(|(k, s)| topology(s, k, ntips, metanode))
        .collect();
    let cmax = skels
        .iter()
        .flat_map(|s| s.nodes.iter().map(|n| n.info.cost))
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    for (k, t) in topos.iter_mut().enumerate() {
        for limb in &mut t.limbs {
            limb.quality = quality(limb, &skels[k].nodes, cmax);
        }
    }
    // The most frequent signature; ties: best total quality, then index.
    let total = |t: &Topology| t.limbs.iter().map(|l| l.quality).sum::<f64>();
    let mut best = 0;
    let mut best_key = (0usize, f64::NEG_INFINITY);
    for (k, t) in topos.iter().enumerate() {
        let count = topos.iter().filter(|u| u.signature == t.signature).count();
        let key = (count, total(t));
        if key.0 > best_key.0 || (key.0 == best_key.0 && key.1 > best_key.1) {
            best = k;
            best_key = key;
        }
    }
    for (k, t) in topos.iter().enumerate() {
        tracing::debug!(
            tree = k,
            signature = ?t.signature,
            quality = total(t),
            chosen = k == best,
            "per-tip topology"
        );
    }
    let reference = &topos[best];
    let rskel = &skels[best];

    let mut out = Merged::default();
    // Tips first, in tip order: each tip's own end-cap centre.
    for s in skels {
        out.tips.push(out.nodes.len() as u32);
        out.nodes.push(s.nodes[0].pos);
        out.info.push(s.nodes[0].info.clone());
    }
    // The reference's key nodes: tips map to the tip nodes, metanodes get
    // their own output node.
    let tip_of_node = |node: u32| -> Option<usize> {
        if node == 0 {
            return Some(best);
        }
        rskel
            .tip_nodes
            .iter()
            .position(|&x| reference.meta[x as usize] == node)
    };
    let mut out_of_key = std::collections::BTreeMap::new();
    for limb in &reference.limbs {
        for &end in [limb.nodes[0], *limb.nodes.last().unwrap_or(&0)].iter() {
            if out_of_key.contains_key(&end) {
                continue;
            }
            let id = match tip_of_node(end) {
                Some(t) => out.tips[t],
                None => {
                    let id = out.nodes.len() as u32;
                    let pos =
                        reference.meta_pos[end as usize].unwrap_or(rskel.nodes[end as usize].pos);
                    out.nodes.push(pos);
                    out.info.push(rskel.nodes[end as usize].info.clone());
                    id
                }
            };
            out_of_key.insert(end, id);
        }
    }
    // Each limb: the best version's inner nodes between the reference's
    // key ends.
    for limb in &reference.limbs {
        let (mut src, mut version) = (best, limb);
        for (k, t) in topos.iter().enumerate() {
            for l in &t.limbs {
                if l.mask == limb.mask && l.quality > version.quality {
                    src = k;
                    version = l;
                }
            }
        }
        let start = out_of_key[&limb.nodes[0]];
        let end = out_of_key[limb.nodes.last().unwrap_or(&0)];
        let mut inner: Vec<&SkelNode> = version.nodes
            [1..version.nodes.len().saturating_sub(1).max(1)]
            .iter()
            .map(|&x| &skels[src].nodes[x as usize])
            .collect();
        // At a tip end, drop the nodes past the end-cap centre (where the
        // chain would turn back to reach it).
        if out.tips.contains(&end) {
            trim_past(
                &mut inner,
                out.nodes[start as usize],
                out.nodes[end as usize],
            );
        }
        if out.tips.contains(&start) {
            inner.reverse();
            trim_past(
                &mut inner,
                out.nodes[end as usize],
                out.nodes[start as usize],
            );
            inner.reverse();
        }
        let mut prev = start;
        for node in inner {
            let id = out.nodes.len() as u32;
            out.nodes.push(node.pos);
            out.info.push(node.info.clone());
            out.edges.push([prev.min(id), prev.max(id)]);
            prev = id;
        }
        if prev != end {
            out.edges.push([prev.min(end), prev.max(end)]);
        }
    }
    out.edges.sort_unstable();
    out.edges.dedup();
    out
}

/// Drop the last nodes of `chain` (running from `from` towards the tip
/// `to`) while the step to `to` would turn back against the chain.
fn trim_past(chain: &mut Vec<&SkelNode>, from: Point3, to: Point3) {
    while let Some(last) = chain.last() {
        let before = if chain.len() >= 2 {
            chain[chain.len() - 2].pos
        } else {
            from
        };
        let dir = last.pos - before;
        if (to - last.pos).dot(&dir) < 0.0 {
            chain.pop();
        } else {
            return;
        }
    }
}

/// The skeleton of a mesh with one tip (no limb stands out: a blob, a
/// torus): the path from it to the farthest node of its tree, whose end is
/// reported as a second tip so the leaves are the tips.
fn single_chain(skel: &TipSkeleton) -> Merged {
    let n = skel.nodes.len();
    let mut parent = vec![u32::MAX; n];
    let mut stack = vec![0u32];
    parent[0] = 0;
    let mut far = 0u32;
    while let Some(v) = stack.pop() {
        if skel.nodes[v as usize].level > skel.nodes[far as usize].level {
            far = v;
        }
        for &u in &skel.adj[v as usize] {
            if parent[u as usize] == u32::MAX {
                parent[u as usize] = v;
                stack.push(u);
            }
        }
    }
    let mut path = vec![far];
    while *path.last().unwrap_or(&0) != 0 {
        let v = *path.last().unwrap_or(&0);
        path.push(parent[v as usize]);
    }
    path.reverse();
    let mut out = Merged {
        tips: if path.len() > 1 {
            vec![0, path.len() as u32 - 1]
        } else {
            vec![0]
        },
        ..Merged::default()
    };
    for (i, &v) in path.iter().enumerate() {
        out.nodes.push(skel.nodes[v as usize].pos);
        out.info.push(skel.nodes[v as usize].info.clone());
        if i > 0 {
            out.edges.push([i as u32 - 1, i as u32]);
        }
    }
    out
}
