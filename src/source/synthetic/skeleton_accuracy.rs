//! Accuracy of a per-frame skeleton S_t (thesis 3.2) against the synthetic
//! ground truth of its frame: the skeleton's accuracy figures (distances in
//! limb radii, |E_t| per frame).
//!
//! - **Centring**: for every node, the distance to the nearest point of the
//!   true bone axes (every bone, body included), divided by that bone's
//!   radius at that point (docs/FORMATS.md 4: accuracy in limb radii). Means are
//!   kept for all nodes, for tip nodes and for junction nodes (degree >= 3),
//!   and for the nodes outside the body solid ("limb nodes"). Inside the
//!   body the true axes do not say where a skeleton must run: a starfish's
//!   disc has a pentagon of rim axes and a dome point, and a path from an arm
//!   to the centre crosses bone-free space; a leg's axis starts inside the
//!   torso, so torso nodes beside it are divided by the thin leg's radius.
//!   The limb-node figure is the one where the truth is unambiguous.
//! - **Tips**: |E_t| against the true number of visible tips. A visible
//!   tip whose end cap clears the body by less than [`LIMB_MIN_RADII`] of
//!   its radii is *short*: the truth marks a tip visible from one radius
//!   of protrusion, while the limb rule is that a protrusion shorter
//!   than ~2 local radii is no limb (a bump protrudes one radius), so for a
//!   short tip either answer agrees with one of the two rules and |E_t| is
//!   right anywhere from the long tips to all visible ones. Skeleton tips
//!   are assigned to true visible tips by minimum total distance (Kuhn's
//!   Hungarian method), a pair counting only within [`TIP_MATCH_RADII`] tip
//!   radii of the true tip; the matched distance is in tip radii. A skeleton
//!   tip matched to nothing is spurious; spurious tips near a non-limb bump
//!   ([`super::sdf_mesh::Bump`]) are counted apart.

use super::CreaturePose;
use super::sdf_mesh::Bump;
use super::truth::TruthFrame;
use crate::geometry::{Capsule, Point3};
use crate::skeleton::Skeleton;
use std::collections::BTreeMap;

/// A skeleton tip matches a true tip only within this many tip radii of the
/// tip's end-cap centre. A level-set tip node lies between the cap's centre
/// and its apex (one radius out) or a ring or two inside the limb; four
/// radii accept that and still never reach a neighbouring limb's tip.
pub const TIP_MATCH_RADII: f64 = 4.0;

/// A visible tip whose end cap reaches less than this many of its radii
/// beyond the body is short (see the module doc): the "limbs
/// shorter than ~2 local radii" that a skeleton may prune.
pub const LIMB_MIN_RADII: f64 = 2.0;

/// An unmatched skeleton tip within this many bump radii of a bump's centre
/// is a tip "at a bump" (the bump grew a false limb).
pub const BUMP_NEAR_RADII: f64 = 3.0;

/// A true limb tip as the skeleton comparison needs it.
#[derive(Debug, Clone, PartialEq)]
pub struct TrueTip {
    /// Tip name (`arm0`, `head`, ...).
    pub name: String,
    /// Centre of the limb's end cap, world coordinates.
    pub position: Point3,
    /// Radius of the end cap (the limb radius at the tip), session units.
    pub radius: f64,
    /// False where the tip is tucked (not a protrusion of the surface).
    pub visible: bool,
    /// How far the end cap reaches beyond the body solid (the tip's
    /// distance to the body bones plus its radius), in tip radii; infinite
    /// without body bones.
    pub protrusion_radii: f64,
}

impl TrueTip {
    /// Visible, but protruding less than [`LIMB_MIN_RADII`] radii.
    pub fn short(&self) -> bool {
        self.visible && self.protrusion_radii < LIMB_MIN_RADII
    }
}

/// The truth of one frame for skeleton scoring: every bone axis and every
/// limb tip, world coordinates, session units.
#[derive(Debug, Clone, PartialEq)]
pub struct SkeletonTruth {
    /// Every bone (body and limbs).
    pub bones: Vec<Capsule>,
    /// Parallel to `bones`: true for a body bone (torso, hump, disc: no
    /// limb's), whose union is the body solid.
    pub body: Vec<bool>,
    /// Every limb tip, visible or tucked.
    pub tips: Vec<TrueTip>,
    /// Per limb with bones (tip order, tipless limbs skipped), the segment
    /// from the nearest point of the body bones' axes to the limb's root
    /// joint, radius the body's there tapering to the limb's root radius.
    /// A creature's limbs are rooted inside its body, off the body's axis
    /// (a shoulder, a hip, a neck above the torso's end), so the bone axes
    /// alone leave a gap there that every curve skeleton has to cross; the
    /// true skeleton joins each limb to the body's axis (as the truth
    /// skeletons of [`crate::spine::synthetic`] and the thesis' junctions
    /// do), and node distances are measured against these links too.
    pub links: Vec<Capsule>,
}

impl SkeletonTruth {
    /// From a creature pose (the in-memory truth).
    pub fn from_pose(pose: &CreaturePose) -> Self {
        let bones: Vec<(&str, Capsule)> = pose
            .bones
            .iter()
            .map(|b| (b.name.as_str(), b.capsule))
            .collect();
        let tips = pose
            .tips
            .iter()
            .map(|t| (t.name.as_str(), t.position, t.visible));
        Self::new(&bones, tips)
    }

    /// From one frame of a truth file (`<session>.truth.json`).
    pub fn from_frame(frame: &TruthFrame) -> Self {
        let bones: Vec<(&str, Capsule)> = frame
            .bones
            .iter()
            .map(|b| (b.name.as_str(), b.capsule()))
            .collect();
        let tips = frame
            .tips
            .iter()
            .map(|t| (t.name.as_str(), Point3::from(t.position), t.visible));
        Self::new(&bones, tips)
    }

    /// Bones named `<part>.<k>` and tips by name: a tip's radius is the
    /// distal radius of its limb's last bone (`<tip>.<largest k>`), or the
    /// nearest bone's radius where no bone carries the tip's name. A bone
    /// whose part is no tip's name is body.
    fn new<'a>(
        bones: &[(&str, Capsule)],
        tips: impl Iterator<Item = (&'a str, Point3, bool)>,
    ) -> Self {
        let capsules: Vec<Capsule> = bones.iter().map(|(_, c)| *c).collect();
        // The bones of limb `name` (`<name>.<k>`), with their k.
        let limb_bones = |name: &str| {
            let name = name.to_string();
            bones.iter().filter_map(move |(bone, c)| {
                let (part, k) = bone.rsplit_once('.')?;
                (part == name).then(|| (k.parse::<u32>().unwrap_or(0), c))
            })
        };
        let tips: Vec<TrueTip> = tips
            .map(|(name, position, visible)| {
                let last = limb_bones(name)
                    .max_by_key(|(k, _)| *k)
                    .map(|(_, c)| c.radius_b);
                let radius = last.unwrap_or_else(|| nearest_axis(&capsules, &position).1);
                TrueTip {
                    name: name.to_string(),
                    position,
                    radius,
                    visible,
                    protrusion_radii: f64::INFINITY,
                }
            })
            .collect();
        let body: Vec<bool> = bones
            .iter()
            .map(|(bone, _)| {
                let part = bone.rsplit_once('.').map_or(*bone, |(p, _)| p);
                !tips.iter().any(|t: &TrueTip| t.name == part)
            })
            .collect();
        let body_bones: Vec<Capsule> = capsules
            .iter()
            .zip(&body)
            .filter(|(_, b)| **b)
            .map(|(c, _)| *c)
            .collect();
        let links = tips
            .iter()
            .filter_map(|tip| {
                // The limb's root: the proximal end of its lowest bone.
                let root = limb_bones(&tip.name).min_by_key(|(k, _)| *k)?.1;
                let (at, radius) = body_bones
                    .iter()
                    .map(|c| {
                        let t = c.nearest_axis_parameter(&root.a);
                        (c.axis_point(t), c.radius_at(t))
                    })
                    .min_by(|x, y| (x.0 - root.a).norm().total_cmp(&(y.0 - root.a).norm()))?;
                Some(Capsule::new(at, root.a, radius, root.radius_a))
            })
            .collect();
        let mut tips = tips;
        for t in &mut tips {
            let to_body = body_bones
                .iter()
                .map(|c| c.sdf(&t.position))
                .fold(f64::INFINITY, f64::min);
            t.protrusion_radii = (to_body + t.radius) / t.radius;
        }
        Self {
            bones: capsules,
            body,
            tips,
            links,
        }
    }

    /// Number of visible tips: the true |E_t|.
    pub fn visible_tips(&self) -> usize {
        self.tips.iter().filter(|t| t.visible).count()
    }

    /// Number of visible tips that are short ([`TrueTip::short`]).
    pub fn short_tips(&self) -> usize {
        self.tips.iter().filter(|t| t.short()).count()
    }

    /// True when `p` is outside the body solid (the union of the body
    /// bones); always true without body bones.
    pub fn outside_body(&self, p: &Point3) -> bool {
        self.bones
            .iter()
            .zip(&self.body)
            .filter(|(_, b)| **b)
            .all(|(c, _)| c.sdf(p) > 0.0)
    }

    /// Distance from `p` to the nearest point of the true skeleton's axes
    /// (every bone axis and the [`Self::links`] joining the limbs to the
    /// body's axis), divided by the radius there (limb radii); `inf`
    /// without bones.
    pub fn axis_distance_radii(&self, p: &Point3) -> f64 {
        let (d, r) = nearest_axis(self.bones.iter().chain(&self.links), p);
        d / r
    }
}

/// `(distance, radius there)` of the nearest bone axis point to `p`;
/// `(inf, 1)` without bones.
fn nearest_axis<'a>(bones: impl IntoIterator<Item = &'a Capsule>, p: &Point3) -> (f64, f64) {
    bones
        .into_iter()
        .map(|c| {
            let t = c.nearest_axis_parameter(p);
            ((p - c.axis_point(t)).norm(), c.radius_at(t))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .unwrap_or((f64::INFINITY, 1.0))
}

/// A skeleton tip matched to a true visible tip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TipMatch {
    /// The skeleton node (an entry of [`Skeleton::tips`]).
    pub node: u32,
    /// Index of the true tip in [`SkeletonTruth::tips`].
    pub tip: usize,
    /// Distance from the node to the tip's end-cap centre, tip radii.
    pub distance_radii: f64,
}

/// How one skeleton compares with the truth of its frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SkeletonAccuracy {
    /// The skeleton's frame.
    pub frame: usize,
    /// |E_t| of the skeleton.
    pub tips_found: usize,
    /// True visible tips.
    pub tips_true: usize,
    /// Of them, short ones (protruding less than [`LIMB_MIN_RADII`]).
    pub tips_short: usize,
    /// Short tips a skeleton tip was matched to.
    pub short_found: usize,
    /// Nodes of the skeleton.
    pub nodes: usize,
    /// Junction nodes (degree >= 3).
    pub junctions: usize,
    /// Mean node distance to the true axes, limb radii (NaN without nodes).
    pub mean_node: f64,
    /// Largest node distance to the true axes, limb radii.
    pub max_node: f64,
    /// Nodes outside the body solid (see the module doc).
    pub limb_nodes: usize,
    /// Mean over the nodes outside the body solid, limb radii (NaN
    /// without any).
    pub mean_limb_node: f64,
    /// Mean over tip nodes, limb radii (NaN without tips).
    pub mean_tip: f64,
    /// Mean over junction nodes, limb radii (NaN without junctions).
    pub mean_junction: f64,
    /// Skeleton tips matched to true visible tips.
    pub matches: Vec<TipMatch>,
    /// True visible tips (indices into [`SkeletonTruth::tips`]) no skeleton
    /// tip was matched to.
    pub missed: Vec<usize>,
    /// Skeleton tips matched to no true visible tip.
    pub spurious: Vec<u32>,
    /// How many of [`SkeletonAccuracy::spurious`] lie within
    /// [`BUMP_NEAR_RADII`] bump radii of a non-limb bump.
    pub spurious_at_bumps: usize,
}

impl SkeletonAccuracy {
    /// True when |E_t| is right: the tips other than those matched to short
    /// tips number the long visible tips (|E_t| equals the visible count
    /// without short tips).
    pub fn count_correct(&self) -> bool {
        self.tips_found - self.short_found == self.tips_true - self.tips_short
    }

    /// True when |E_t| equals the visible tip count exactly, short tips
    /// included.
    pub fn count_exact(&self) -> bool {
        self.tips_found == self.tips_true
    }

    /// Mean matched tip distance to the true tip, tip radii (NaN without
    /// matches).
    pub fn mean_match_radii(&self) -> f64 {
        mean(self.matches.iter().map(|m| m.distance_radii))
    }
}

/// Mean of `values`; NaN when empty.
fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 { f64::NAN } else { sum / n as f64 }
}

/// Score `skeleton` against `truth` (the same frame); `bumps` are the
/// non-limb bumps of a rough reference mesh (empty otherwise). Node
/// indices out of range in `edges` or `tips` are ignored.
pub fn skeleton_accuracy(
    skeleton: &Skeleton,
    truth: &SkeletonTruth,
    bumps: &[Bump],
) -> SkeletonAccuracy {
    let n = skeleton.nodes.len();
    let distances: Vec<f64> = (0..n)
        .map(|i| truth.axis_distance_radii(&skeleton.node(i)))
        .collect();
    let outside: Vec<bool> = (0..n)
        .map(|i| truth.outside_body(&skeleton.node(i)))
        .collect();
    let mut degree = vec![0usize; n];
    for [a, b] in &skeleton.edges {
        for v in [*a as usize, *b as usize] {
            if v < n {
                degree[v] += 1;
            }
        }
    }
    let tips: Vec<u32> = skeleton
        .tips
        .iter()
        .copied()
        .filter(|&t| (t as usize) < n)
        .collect();
    let visible: Vec<usize> = (0..truth.tips.len())
        .filter(|&k| truth.tips[k].visible)
        .collect();
    // Cost of pairing skeleton tip i with visible tip j: distance in tip
    // radii, or a prohibitive constant beyond the gate (so the assignment
    // maximizes gated pairs first).
    const FAR: f64 = 1e9;
    let radii = |i: usize, j: usize| {
        let t = &truth.tips[visible[j]];
        (skeleton.node(tips[i] as usize) - t.position).norm() / t.radius
    };
    let cost: Vec<Vec<f64>> = (0..tips.len())
        .map(|i| {
            (0..visible.len())
                .map(|j| {
                    let d = radii(i, j);
                    if d <= TIP_MATCH_RADII { d } else { FAR }
                })
                .collect()
        })
        .collect();
    let mut matches = Vec::new();
    let mut matched_tip = vec![false; tips.len()];
    let mut matched_truth = vec![false; visible.len()];
    for (i, j) in assignment(&cost) {
        if cost[i][j] < FAR {
            matched_tip[i] = true;
            matched_truth[j] = true;
            matches.push(TipMatch {
                node: tips[i],
                tip: visible[j],
                distance_radii: cost[i][j],
            });
        }
    }
    matches.sort_by_key(|m| m.tip);
    let spurious: Vec<u32> = (0..tips.len())
        .filter(|&i| !matched_tip[i])
        .map(|i| tips[i])
        .collect();
    let spurious_at_bumps = spurious
        .iter()
        .filter(|&&t| {
            let p = skeleton.node(t as usize);
            bumps
                .iter()
                .any(|b| (p - b.centre).norm() <= BUMP_NEAR_RADII * b.radius)
        })
        .count();
    SkeletonAccuracy {
        frame: skeleton.frame,
        tips_found: skeleton.tips.len(),
        tips_true: visible.len(),
        tips_short: truth.short_tips(),
        short_found: matches.iter().filter(|m| truth.tips[m.tip].short()).count(),
        nodes: n,
        junctions: degree.iter().filter(|&&d| d >= 3).count(),
        mean_node: mean(distances.iter().copied()),
        limb_nodes: outside.iter().filter(|&&o| o).count(),
        mean_limb_node: mean((0..n).filter(|&i| outside[i]).map(|i| distances[i])),
        max_node: distances.iter().copied().fold(0.0, f64::max),
        mean_tip: mean(tips.iter().map(|&t| distances[t as usize])),
        mean_junction: mean((0..n).filter(|&i| degree[i] >= 3).map(|i| distances[i])),
        missed: (0..visible.len())
            .filter(|&j| !matched_truth[j])
            .map(|j| visible[j])
            .collect(),
        matches,
        spurious,
        spurious_at_bumps,
    }
}

/// Minimum-cost assignment of rows to columns of a rectangular cost matrix
/// (Kuhn-Munkres, the O(n^2 m) potentials form): `min(rows, cols)` pairs
/// `(row, col)`, each row and column used at most once.
fn assignment(cost: &[Vec<f64>]) -> Vec<(usize, usize)> {
    let rows = cost.len();
    let cols = cost.first().map_or(0, Vec::len);
    if rows == 0 || cols == 0 {
        return Vec::new();
    }
    if rows > cols {
        let transposed: Vec<Vec<f64>> = (0..cols)
            .map(|j| (0..rows).map(|i| cost[i][j]).collect())
            .collect();
        return assignment(&transposed)
            .into_iter()
            .map(|(j, i)| (i, j))
            .collect();
    }
    // 1-based potentials u (rows), v (cols); p[j] = row assigned to col j.
    let (n, m) = (rows, cols);
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; m + 1];
    let mut p = vec![0usize; m + 1];
    let mut way = vec![0usize; m + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0;
        let mut minv = vec![f64::INFINITY; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0;
            for j in 1..=m {
                if !used[j] {
                    let cur = cost[i0 - 1][j - 1] - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    (1..=m)
        .filter(|&j| p[j] != 0)
        .map(|j| (p[j] - 1, j - 1))
        .collect()
}

/// Figures of many frames (a sequence, or a set of reference meshes): the
/// targets "|E_t| correct on >= 95% of frames" and the mean distances, with
/// every node, tip and junction weighted equally.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AccuracySummary {
    /// Frames scored.
    pub frames: usize,
    /// Frames whose |E_t| is right ([`SkeletonAccuracy::count_correct`]).
    pub count_correct: usize,
    /// Frames whose |E_t| equals the visible count exactly.
    pub count_exact: usize,
    /// Frames with a short visible tip.
    pub frames_with_short: usize,
    /// |E_t| -> frames (the thesis' Figures 16, 24, 27).
    pub histogram: BTreeMap<usize, usize>,
    /// Spurious tips over all frames.
    pub spurious: usize,
    /// Spurious tips at non-limb bumps over all frames.
    pub spurious_at_bumps: usize,
    /// Missed visible tips over all frames.
    pub missed: usize,
    node: (f64, usize),
    limb_node: (f64, usize),
    tip: (f64, usize),
    junction: (f64, usize),
    matched: (f64, usize),
    worst_node: f64,
}

impl AccuracySummary {
    /// Add one frame's figures.
    pub fn add(&mut self, a: &SkeletonAccuracy) {
        self.frames += 1;
        self.count_correct += a.count_correct() as usize;
        self.count_exact += a.count_exact() as usize;
        self.frames_with_short += (a.tips_short > 0) as usize;
        *self.histogram.entry(a.tips_found).or_default() += 1;
        self.spurious += a.spurious.len();
        self.spurious_at_bumps += a.spurious_at_bumps;
        self.missed += a.missed.len();
        let add = |acc: &mut (f64, usize), m: f64, count: usize| {
            if count > 0 && m.is_finite() {
                acc.0 += m * count as f64;
                acc.1 += count;
            }
        };
        add(&mut self.node, a.mean_node, a.nodes);
        add(&mut self.limb_node, a.mean_limb_node, a.limb_nodes);
        add(&mut self.tip, a.mean_tip, a.tips_found);
        add(&mut self.junction, a.mean_junction, a.junctions);
        add(&mut self.matched, a.mean_match_radii(), a.matches.len());
        self.worst_node = self.worst_node.max(a.max_node);
    }

    /// Fraction of frames with the right |E_t| (0 without frames).
    pub fn fraction_correct(&self) -> f64 {
        if self.frames == 0 {
            0.0
        } else {
            self.count_correct as f64 / self.frames as f64
        }
    }

    /// Mean node distance to the true axes over all nodes, limb radii.
    pub fn mean_node(&self) -> f64 {
        ratio(self.node)
    }

    /// Mean over all nodes outside the body solid, limb radii.
    pub fn mean_limb_node(&self) -> f64 {
        ratio(self.limb_node)
    }

    /// Mean over all tip nodes, limb radii.
    pub fn mean_tip(&self) -> f64 {
        ratio(self.tip)
    }

    /// Mean over all junction nodes, limb radii (NaN without junctions).
    pub fn mean_junction(&self) -> f64 {
        ratio(self.junction)
    }

    /// Junction nodes (degree >= 3) per frame (0 without frames).
    pub fn junctions_per_frame(&self) -> f64 {
        if self.frames == 0 {
            0.0
        } else {
            self.junction.1 as f64 / self.frames as f64
        }
    }

    /// Mean matched tip distance to the true tip, tip radii.
    pub fn mean_match(&self) -> f64 {
        ratio(self.matched)
    }

    /// Largest node distance seen, limb radii.
    pub fn worst_node(&self) -> f64 {
        self.worst_node
    }

    /// The histogram as `tips:frames` pairs, e.g. `4:2 5:58`.
    pub fn histogram_line(&self) -> String {
        let parts: Vec<String> = self
            .histogram
            .iter()
            .map(|(t, n)| format!("{t}:{n}"))
            .collect();
        parts.join(" ")
    }
}

fn ratio((sum, n): (f64, usize)) -> f64 {
    if n == 0 { f64::NAN } else { sum / n as f64 }
}

#[cfg(test)]
mod tests;
