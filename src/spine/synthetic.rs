//! Test support: plausible per-frame skeletons made from a synthetic
//! creature's truth, and a Spine scored against that truth. The Spine is
//! developed and measured on these (tests, `benches/spine.rs`,
//! `examples/spine_accuracy.rs`) independently of the per-frame skeleton
//! stage; the same scoring applies to Spines built from real skeletons.
//!
//! A truth skeleton has nodes along each limb's bone axes every ~1 local
//! radius, joined at junctions on the body's main axis (attachment points
//! closer than half a body radius share a junction), a tip node per visible
//! tip (a tucked limb is absent, as the real stage loses it), and
//! optionally deterministic noise on node positions, a spurious extra tip
//! (a bump off the body), a dropped visible limb, and node and tip order
//! shuffled per frame (the real stage gives no stable order).

use super::Spine;
use crate::geometry::basis::perpendicular_pair;
use crate::geometry::{Point3, Vector3};
use crate::skeleton::{NodeInfo, Skeleton};
use crate::source::synthetic::CreaturePose;
use crate::source::synthetic::skeleton_accuracy::SkeletonTruth;

/// How a truth skeleton departs from the exact truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthSkeletonOptions {
    /// Node position noise: each coordinate moves by up to this fraction of
    /// the local radius (uniform).
    pub noise: f64,
    /// Probability per frame of one spurious extra tip (a short branch off
    /// the body).
    pub spurious: f64,
    /// Probability per frame that one visible limb is missing.
    pub drop: f64,
    /// Shuffle node and tip order.
    pub shuffle: bool,
    /// Probability per frame and limb that the skeleton ends one joint
    /// short of the true tip (its last bone lost, as carving at 640x480
    /// loses the tarantula's 3 mm tarsi: the tip then sits at the ankle),
    /// drawn again for the next joint (the knee), never shorter than the
    /// limb's first bone.
    pub truncate: f64,
    /// Seed of the deterministic randomness.
    pub seed: u64,
}

impl Default for TruthSkeletonOptions {
    /// Exact truth, in order.
    fn default() -> Self {
        Self {
            noise: 0.0,
            spurious: 0.0,
            drop: 0.0,
            shuffle: false,
            truncate: 0.0,
            seed: 1,
        }
    }
}

impl TruthSkeletonOptions {
    /// The noisy setting of the tests: 0.1 radius of noise, a spurious tip
    /// in 5% of frames, a missing limb in 3%, shuffled order.
    pub fn noisy(seed: u64) -> Self {
        Self {
            noise: 0.1,
            spurious: 0.05,
            drop: 0.03,
            shuffle: true,
            truncate: 0.0,
            seed,
        }
    }

    /// What the carved tarantula shows (examples/spine_diagnose.rs on a
    /// `vocap process` output: 58% of its skeleton tips at an ankle or
    /// knee instead of the foot): [`Self::noisy`] with half the limbs
    /// ending a joint short in each frame.
    pub fn carved(seed: u64) -> Self {
        Self {
            truncate: 0.5,
            ..Self::noisy(seed)
        }
    }
}

/// A truth skeleton and which true limbs it shows.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthSkeleton {
    /// The skeleton.
    pub skeleton: Skeleton,
    /// Per true tip (creature order): whether its limb is in the skeleton.
    pub emitted: Vec<bool>,
}

/// SplitMix64: a small deterministic generator.
struct Rng(u64);

impl Rng {
    fn new(seed: u64, frame: usize) -> Self {
        Rng(seed ^ (frame as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xD1B5_4A32_D192_ED03)
    }
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [-1, 1).
    fn signed(&mut self) -> f64 {
        2.0 * self.unit() - 1.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// A polyline with a radius at each joint.
struct Axis {
    joints: Vec<Point3>,
    radii: Vec<f64>,
}

impl Axis {
    /// Arc length at each joint.
    fn cumulative(&self) -> Vec<f64> {
        let mut s = vec![0.0];
        for w in self.joints.windows(2) {
            s.push(s.last().copied().unwrap_or(0.0) + (w[1] - w[0]).norm());
        }
        s
    }
    /// Point and radius at arc length `s`.
    fn at(&self, s: f64) -> (Point3, f64) {
        let cum = self.cumulative();
        for i in 0..self.joints.len().saturating_sub(1) {
            let len = cum[i + 1] - cum[i];
            if s <= cum[i + 1] || i + 2 == self.joints.len() {
                let t = if len > 0.0 {
                    ((s - cum[i]) / len).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                return (
                    self.joints[i] + (self.joints[i + 1] - self.joints[i]) * t,
                    self.radii[i] + (self.radii[i + 1] - self.radii[i]) * t,
                );
            }
        }
        (self.joints[0], self.radii[0])
    }
    /// Arc length of the axis point nearest `p`.
    fn project(&self, p: &Point3) -> f64 {
        let cum = self.cumulative();
        let mut best = (f64::INFINITY, 0.0);
        for i in 0..self.joints.len().saturating_sub(1) {
            let (a, b) = (self.joints[i], self.joints[i + 1]);
            let d = b - a;
            let t = if d.norm_squared() > 0.0 {
                ((p - a).dot(&d) / d.norm_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let dist = (a + d * t - p).norm();
            if dist < best.0 {
                best = (dist, cum[i] + t * (cum[i + 1] - cum[i]));
            }
        }
        best.1
    }
}

/// The axis of a chain of bones (in pose order).
fn chain_axis<'a>(bones: impl Iterator<Item = &'a crate::source::synthetic::Bone>) -> Option<Axis> {
    let mut axis = Axis {
        joints: Vec::new(),
        radii: Vec::new(),
    };
    for b in bones {
        if axis.joints.is_empty() {
            axis.joints.push(b.capsule.a);
            axis.radii.push(b.capsule.radius_a);
        }
        axis.joints.push(b.capsule.b);
        axis.radii.push(b.capsule.radius_b);
    }
    (!axis.joints.is_empty()).then_some(axis)
}

/// Builder of a skeleton's nodes and edges.
#[derive(Default)]
struct Builder {
    nodes: Vec<Point3>,
    radius: Vec<f64>,
    edges: Vec<[u32; 2]>,
}

impl Builder {
    fn add(&mut self, p: Point3, r: f64, link: Option<u32>) -> u32 {
        let i = self.nodes.len() as u32;
        self.nodes.push(p);
        self.radius.push(r);
        if let Some(j) = link {
            self.edges.push([j, i]);
        }
        i
    }
    /// Nodes every ~radius from `from` (excluded, an existing node) to `to`
    /// (included); returns the last node.
    fn segment(&mut self, from: u32, to: Point3, r_from: f64, r_to: f64) -> u32 {
        let a = self.nodes[from as usize];
        let len = (to - a).norm();
        let step = (0.5 * (r_from + r_to)).max(1e-9);
        let n = ((len / step).round() as usize).max(1);
        let mut last = from;
        for i in 1..=n {
            let t = i as f64 / n as f64;
            last = self.add(a + (to - a) * t, r_from + (r_to - r_from) * t, Some(last));
        }
        last
    }
}

/// A plausible skeleton of `pose` as frame `frame` (see the module doc).
pub fn truth_skeleton(
    pose: &CreaturePose,
    frame: usize,
    options: &TruthSkeletonOptions,
) -> TruthSkeleton {
    let mut rng = Rng::new(options.seed, frame);
    let body_part = pose
        .bones
        .iter()
        .find(|b| b.limb.is_none())
        .map(|b| b.name.split('.').next().unwrap_or("").to_string());
    let body = body_part.and_then(|part| {
        chain_axis(
            pose.bones
                .iter()
                .filter(|b| b.limb.is_none() && b.name.split('.').next() == Some(part.as_str())),
        )
    });
    let limbs: Vec<Option<Axis>> = (0..pose.tips.len())
        .map(|k| chain_axis(pose.bones.iter().filter(|b| b.limb == Some(k))))
        .collect();
    let mut emitted: Vec<bool> = (0..pose.tips.len())
        .map(|k| pose.tips[k].visible && limbs[k].is_some())
        .collect();
    if rng.unit() < options.drop {
        let visible: Vec<usize> = (0..emitted.len()).filter(|&k| emitted[k]).collect();
        if !visible.is_empty() {
            emitted[visible[rng.below(visible.len())]] = false;
        }
    }
    let body = body.unwrap_or_else(|| Axis {
        joints: vec![Point3::origin()],
        radii: vec![0.0],
    });
    let body_radius = body.radii.iter().copied().fold(0.0, f64::max);
    // Attachment of every limb on the body axis, grouped into junctions.
    let mut attach: Vec<(f64, usize)> = (0..pose.tips.len())
        .filter(|&k| emitted[k])
        .filter_map(|k| limbs[k].as_ref().map(|l| (body.project(&l.joints[0]), k)))
        .collect();
    attach.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut clusters: Vec<(f64, Vec<usize>)> = Vec::new();
    for (s, k) in attach {
        match clusters.last_mut() {
            Some((c, members)) if s - *c < 0.5 * body_radius => {
                *c = (*c * members.len() as f64 + s) / (members.len() + 1) as f64;
                members.push(k);
            }
            _ => clusters.push((s, vec![k])),
        }
    }
    let mut b = Builder::default();
    let mut junction_nodes: Vec<u32> = Vec::new();
    for (s, _) in &clusters {
        let (p, r) = body.at(*s);
        let node = match junction_nodes.last() {
            None => b.add(p, r, None),
            Some(&prev) => {
                let rp = b.radius[prev as usize];
                b.segment(prev, p, rp, r)
            }
        };
        junction_nodes.push(node);
    }
    if junction_nodes.is_empty() {
        let (p, r) = body.at(0.0);
        junction_nodes.push(b.add(p, r, None));
    }
    let mut tips = Vec::new();
    for ((_, members), &j) in clusters.iter().zip(&junction_nodes) {
        for &k in members {
            let Some(limb) = &limbs[k] else { continue };
            let mut joints = limb.joints.len();
            // No draw without truncation: the other options' random
            // streams stay as they were.
            while joints > 2 && options.truncate > 0.0 && rng.unit() < options.truncate {
                joints -= 1;
            }
            let mut last = b.segment(j, limb.joints[0], limb.radii[0], limb.radii[0]);
            for i in 1..joints {
                last = b.segment(last, limb.joints[i], limb.radii[i - 1], limb.radii[i]);
            }
            tips.push(last);
        }
    }
    if rng.unit() < options.spurious {
        let j = junction_nodes[rng.below(junction_nodes.len())];
        let dir = Vector3::new(rng.signed(), rng.signed(), rng.signed())
            .try_normalize(1e-9)
            .unwrap_or_else(Vector3::x);
        let p = b.nodes[j as usize] + dir * (1.5 * body_radius.max(1e-6));
        let r = b.radius[j as usize] * 0.3;
        tips.push(b.segment(j, p, r, r));
    }
    // Noise, info, order.
    for (p, r) in b.nodes.iter_mut().zip(&b.radius) {
        let d = Vector3::new(rng.signed(), rng.signed(), rng.signed());
        *p += d * (options.noise * r);
    }
    let n = b.nodes.len();
    let mut perm: Vec<usize> = (0..n).collect();
    if options.shuffle {
        for i in (1..n).rev() {
            perm.swap(i, rng.below(i + 1));
        }
    }
    // perm[new] = old; where[old] = new.
    let mut place = vec![0u32; n];
    for (new, &old) in perm.iter().enumerate() {
        place[old] = new as u32;
    }
    let mut edges: Vec<[u32; 2]> = b
        .edges
        .iter()
        .map(|[a, c]| [place[*a as usize], place[*c as usize]])
        .collect();
    let mut tips: Vec<u32> = tips.iter().map(|&t| place[t as usize]).collect();
    if options.shuffle {
        for i in (1..edges.len()).rev() {
            edges.swap(i, rng.below(i + 1));
        }
        for i in (1..tips.len()).rev() {
            tips.swap(i, rng.below(i + 1));
        }
    }
    let info = perm
        .iter()
        .map(|&old| {
            let along = b
                .edges
                .iter()
                .find(|e| e[1] as usize == old)
                .map(|e| b.nodes[old] - b.nodes[e[0] as usize])
                .unwrap_or_else(Vector3::z);
            let (e1, e2) = perpendicular_pair(&along);
            let t = along.try_normalize(1e-12).unwrap_or_else(Vector3::z);
            NodeInfo {
                cost: 0.0,
                frame: [[e1.x, e1.y, e1.z], [e2.x, e2.y, e2.z], [t.x, t.y, t.z]],
                radius: b.radius[old],
            }
        })
        .collect();
    let skeleton = Skeleton {
        frame,
        nodes: perm.iter().map(|&old| b.nodes[old].into()).collect(),
        edges,
        tips,
        flags: Vec::new(),
        info,
    };
    TruthSkeleton { skeleton, emitted }
}

/// A Spine compared with the truth of its frames.
#[derive(Debug, Clone, PartialEq)]
pub struct SpineScore {
    /// Limbs of the Spine that end in a tip.
    pub tip_limbs: usize,
    /// Limb tips of the creature.
    pub true_tips: usize,
    /// For each Spine tip limb (in [`Spine::tip_limbs`] order): the true tip
    /// it stands for (the one its tip is nearest to in most observed frames).
    pub mapping: Vec<usize>,
    /// Whether `mapping` is one-to-one.
    pub distinct: bool,
    /// Fraction of frames in which every observed tip limb's tip is nearest
    /// to its mapped true tip.
    pub identity_consistency: f64,
    /// Like `identity_consistency`, with the true limb of a Spine tip taken
    /// as the limb of the bone it is nearest (inside or outside), each tip
    /// limb mapped to the true limb it lies on in most observed frames: the
    /// identity itself, where a tip short of the true tip (a lost foot: a
    /// tip at the knee) is nearer a neighbour's tip than its own.
    pub limb_identity_consistency: f64,
    /// Whether the mapping by the limb a tip lies on is one-to-one.
    pub limb_distinct: bool,
    /// Mean distance from an observed tip limb's last node to its mapped
    /// true tip, as a fraction of the creature's size.
    pub mean_tip_error: f64,
    /// Mean distance from observed tip-limb nodes to the nearest true bone
    /// axis, in radii of that bone (nodes inside the body's main part are
    /// measured against it as well).
    pub mean_axis_error: f64,
    /// The same over the nodes outside the body solid only (the union of
    /// the bones of no limb,
    /// [`crate::source::synthetic::skeleton_accuracy::SkeletonTruth::outside_body`]):
    /// the per-frame skeleton's "limb node" figure, where the true
    /// axis is unambiguous. Inside the body a leg's axis starts in the
    /// torso and torso nodes beside it are divided by the thin leg's
    /// radius, so the all-node mean is not comparable with it.
    pub mean_limb_axis_error: f64,
    /// Fraction of (tip limb, frame) pairs where `observed` equals whether
    /// the mapped true limb was shown to the Spine (`emitted`), when given.
    pub observed_agreement: f64,
}

/// Score `spine` against `poses` (one per Spine pose, same order), the
/// creature's `size` (rest-pose diagonal) normalizing the tip error;
/// `emitted[k][t]`: whether true tip `t` was in frame `k`'s skeleton.
pub fn score_spine(
    spine: &Spine,
    poses: &[CreaturePose],
    size: f64,
    emitted: Option<&[Vec<bool>]>,
) -> SpineScore {
    let tip_limbs = spine.tip_limbs();
    let true_tips = poses.first().map_or(0, |p| p.tips.len());
    let nearest = |pose: &CreaturePose, p: &Point3| {
        (0..pose.tips.len())
            .min_by(|&a, &b| {
                let da = (pose.tips[a].position - p).norm();
                let db = (pose.tips[b].position - p).norm();
                da.total_cmp(&db)
            })
            .unwrap_or(0)
    };
    let tip_of = |k: usize, id: usize| -> Option<Point3> {
        let lp = &spine.poses[k].limbs[id];
        lp.observed
            .then(|| lp.nodes.last().map(|&q| Point3::from(q)))?
    };
    let mapping: Vec<usize> = tip_limbs
        .iter()
        .map(|&id| {
            let mut votes = vec![0usize; true_tips.max(1)];
            for (k, pose) in poses.iter().enumerate() {
                if let Some(p) = tip_of(k, id) {
                    votes[nearest(pose, &p)] += 1;
                }
            }
            (0..votes.len())
                .max_by_key(|&t| (votes[t], std::cmp::Reverse(t)))
                .unwrap_or(0)
        })
        .collect();
    let on_limb = |pose: &CreaturePose, p: &Point3| {
        pose.bones
            .iter()
            .min_by(|a, b| a.capsule.sdf(p).total_cmp(&b.capsule.sdf(p)))
            .and_then(|b| b.limb)
    };
    let limb_mapping: Vec<Option<usize>> = tip_limbs
        .iter()
        .map(|&id| {
            let mut votes = vec![0usize; true_tips.max(1)];
            for (k, pose) in poses.iter().enumerate() {
                if let Some(l) = tip_of(k, id).and_then(|p| on_limb(pose, &p)) {
                    let last = votes.len() - 1;
                    votes[l.min(last)] += 1;
                }
            }
            (0..votes.len())
                .filter(|&t| votes[t] > 0)
                .max_by_key(|&t| (votes[t], std::cmp::Reverse(t)))
        })
        .collect();
    let limb_distinct = {
        let mut m: Vec<Option<usize>> = limb_mapping.clone();
        m.sort_unstable();
        m.dedup();
        m.len() == limb_mapping.len() && m.iter().all(Option::is_some)
    };
    let mut limb_consistent = 0;
    for (k, pose) in poses.iter().enumerate() {
        let ok = tip_limbs
            .iter()
            .zip(&limb_mapping)
            .all(|(&id, &l)| tip_of(k, id).is_none_or(|p| l.is_some() && on_limb(pose, &p) == l));
        limb_consistent += usize::from(ok);
    }
    let mut sorted = mapping.clone();
    sorted.sort_unstable();
    sorted.dedup();
    let distinct = sorted.len() == mapping.len();
    let mut consistent = 0;
    let (mut err, mut err_n) = (0.0, 0usize);
    let (mut axis, mut axis_n) = (0.0, 0usize);
    let (mut limb_axis, mut limb_axis_n) = (0.0, 0usize);
    let (mut agree, mut agree_n) = (0usize, 0usize);
    for (k, pose) in poses.iter().enumerate() {
        let truth = SkeletonTruth::from_pose(pose);
        let mut ok = true;
        for (&id, &t) in tip_limbs.iter().zip(&mapping) {
            if let Some(e) = emitted {
                agree_n += 1;
                agree += usize::from(spine.poses[k].limbs[id].observed == e[k][t]);
            }
            let Some(p) = tip_of(k, id) else { continue };
            ok &= nearest(pose, &p) == t;
            err += (pose.tips[t].position - p).norm() / size;
            err_n += 1;
            for q in &spine.poses[k].limbs[id].nodes {
                let q = Point3::from(*q);
                let d = truth.axis_distance_radii(&q);
                axis += d;
                axis_n += 1;
                if truth.outside_body(&q) {
                    limb_axis += d;
                    limb_axis_n += 1;
                }
            }
        }
        consistent += usize::from(ok);
    }
    let mean = |s: f64, n: usize| if n == 0 { 0.0 } else { s / n as f64 };
    SpineScore {
        tip_limbs: tip_limbs.len(),
        true_tips,
        mapping,
        distinct,
        identity_consistency: mean(consistent as f64, poses.len()),
        limb_identity_consistency: mean(limb_consistent as f64, poses.len()),
        limb_distinct,
        mean_tip_error: mean(err, err_n),
        mean_axis_error: mean(axis, axis_n),
        mean_limb_axis_error: mean(limb_axis, limb_axis_n),
        observed_agreement: if agree_n == 0 {
            1.0
        } else {
            agree as f64 / agree_n as f64
        },
    }
}
