//! An articulated skeleton scored against a synthetic creature's truth, as
//! mocap is scored against a reference (thesis 5.5): the creatures are
//! chains of tapered capsules, so their true joints are the points where
//! two consecutive capsules of a chain meet, plus each limb chain's root
//! (where it hangs from the body). A joint whose angle never changes by
//! more than [`STATIC_RANGE_DEG`] over the sequence (a fixed kink, a rigid
//! ring of body capsules) is static: no motion shows it, so it is not
//! required, but an estimated joint there is not a false one either.
//!
//! - A true joint is found when an estimated joint (a bone's head, the
//!   root excepted) lies within one local limb radius of it (the capsule
//!   radius there), distance averaged over the frames; estimated and true
//!   joints are paired greedily, nearest first, each used once. Recall =
//!   found moving joints / moving true joints, precision = estimated joints
//!   paired with any true joint / estimated joints.
//! - Joint-centre error: the paired distances, in local radii.
//! - Bone lengths: an estimated bone whose head and distal end (the next
//!   joint of its limb, or the tip of a limb) are paired with consecutive
//!   points of one true chain, against their mean distance.
//! - Joint angles: at each paired interior joint, the angle between the
//!   two bones meeting there, estimated vs true, every frame.
//! - End effectors: each true limb tip paired with the nearest tail of an
//!   estimated bone that ends a limb, in frames where the tip is visible,
//!   as a fraction of the creature's size.

use super::{Articulated, BonePose};
use crate::geometry::{Point3, Vector3};
use crate::source::synthetic::CreaturePose;

/// Largest change (max - min over the frames, degrees) of the angle at a
/// true joint for it to count as static.
pub const STATIC_RANGE_DEG: f64 = 5.0;

/// A true joint of a creature's limb chain over the frames.
#[derive(Debug, Clone, PartialEq)]
pub struct TrueJoint {
    /// `<chain>:<k>`: joint `k` of the chain (0 = its root).
    pub name: String,
    /// Position per frame (world).
    pub positions: Vec<Point3>,
    /// Capsule radius at the joint (rest frame).
    pub radius: f64,
    /// Per frame, the directions of the bones before and after the joint
    /// (`None` at a chain's root).
    pub bones: Option<Vec<(Vector3, Vector3)>>,
    /// False for a static joint (see the module doc).
    pub moving: bool,
    /// Chain and index, for pairing consecutive joints.
    chain: usize,
    index: usize,
}

/// A limb chain: its bones (proximal first) in every frame.
struct TrueChain {
    chain: usize,
    tip_positions: Vec<Point3>,
    tip_visible: Vec<bool>,
}

/// The true joints of the limb chains of `truth` (one pose per frame), and
/// the chains' tips.
fn true_chains(truth: &[CreaturePose]) -> (Vec<TrueJoint>, Vec<TrueChain>) {
    let Some(first) = truth.first() else {
        return (Vec::new(), Vec::new());
    };
    let chain_name = |n: &str| n.rsplit_once('.').map_or(n, |(a, _)| a).to_string();
    let mut names: Vec<String> = Vec::new();
    for b in &first.bones {
        let c = chain_name(&b.name);
        if !names.contains(&c) {
            names.push(c);
        }
    }
    let mut joints = Vec::new();
    let mut chains = Vec::new();
    for (ci, name) in names.iter().enumerate() {
        let bones_of = |p: &CreaturePose| -> Vec<crate::geometry::Capsule> {
            p.bones
                .iter()
                .filter(|b| chain_name(&b.name) == *name)
                .map(|b| b.capsule)
                .collect()
        };
        let rest = bones_of(first);
        let limb = first
            .bones
            .iter()
            .find(|b| chain_name(&b.name) == *name)
            .and_then(|b| b.limb);
        // Consecutive capsules of a chain share their end points; a body
        // part of disjoint capsules (bulges) has no joints.
        let joined = rest.windows(2).all(|w| (w[0].b - w[1].a).norm() < 1e-9);
        if !joined {
            continue;
        }
        for k in 0..rest.len() {
            // A body chain's root is where it starts, not a joint.
            if k == 0 && limb.is_none() {
                continue;
            }
            let positions = truth.iter().map(|p| bones_of(p)[k].a).collect();
            let bones = (k > 0).then(|| {
                truth
                    .iter()
                    .map(|p| {
                        let c = bones_of(p);
                        (c[k - 1].b - c[k - 1].a, c[k].b - c[k].a)
                    })
                    .collect()
            });
            let moving = bones.as_ref().is_none_or(|b: &Vec<(Vector3, Vector3)>| {
                let angles: Vec<f64> = b.iter().map(|(u, v)| angle(u, v).to_degrees()).collect();
                let lo = angles.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = angles.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                hi - lo > STATIC_RANGE_DEG
            });
            joints.push(TrueJoint {
                name: format!("{name}:{k}"),
                positions,
                radius: rest[k].radius_a,
                bones,
                moving,
                chain: ci,
                index: k,
            });
        }
        let Some(limb) = limb else {
            continue;
        };
        chains.push(TrueChain {
            tip_positions: truth
                .iter()
                .map(|p| bones_of(p).last().map_or(Point3::origin(), |c| c.b))
                .collect(),
            tip_visible: truth
                .iter()
                .map(|p| p.tips.get(limb).is_none_or(|t| t.visible))
                .collect(),
            chain: ci,
        });
    }
    (joints, chains)
}

/// The scores of one articulated skeleton (see the module doc).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ArticulationScore {
    /// Moving true joints (limb chain roots included).
    pub true_joints: usize,
    /// Static true joints (not required).
    pub static_joints: usize,
    /// Of which chain roots.
    pub true_roots: usize,
    /// Estimated joints (bones other than the root).
    pub estimated_joints: usize,
    /// True joints found (paired within one local radius).
    pub found: usize,
    /// Chain roots found.
    pub found_roots: usize,
    /// found / true joints.
    pub recall: f64,
    /// paired / estimated joints.
    pub precision: f64,
    /// Mean joint-centre error of the paired joints, local radii.
    pub centre_error: f64,
    /// Bones compared with a true length.
    pub bones_compared: usize,
    /// Mean relative bone-length error of those (0.05 = 5%).
    pub length_error: f64,
    /// Largest relative bone-length error.
    pub length_error_max: f64,
    /// Joint-angle error over paired interior joints and frames, degrees:
    /// mean and 95th percentile.
    pub angle_error_mean: f64,
    /// See `angle_error_mean`.
    pub angle_error_p95: f64,
    /// Tips paired with a limb end.
    pub tips_compared: usize,
    /// Mean end-effector error over paired tips and their visible frames,
    /// fraction of the creature's size.
    pub end_effector_error: f64,
    /// True joints not found, with the distance (local radii) of the
    /// nearest estimated joint.
    pub missed: Vec<(String, f64)>,
    /// Estimated joints not paired (bone names), with the distance (local
    /// radii of that true joint) of the nearest true joint.
    pub unpaired: Vec<(String, f64)>,
}

fn angle(a: &Vector3, b: &Vector3) -> f64 {
    a.angle(b)
}

/// Score `art` against `truth` (one creature pose per articulated frame, in
/// the same order) of a creature of size `size` (its rest diagonal).
pub fn score_articulation(
    art: &Articulated,
    truth: &[CreaturePose],
    size: f64,
) -> ArticulationScore {
    let frames = art.frames.len().min(truth.len());
    let truth = &truth[..frames];
    let (joints, chains) = true_chains(truth);
    let poses: Vec<Vec<BonePose>> = (0..frames).map(|k| art.world_pose(k)).collect();
    let est: Vec<usize> = art.joints().collect();
    let mut score = ArticulationScore {
        true_joints: joints.iter().filter(|j| j.moving).count(),
        static_joints: joints.iter().filter(|j| !j.moving).count(),
        true_roots: joints.iter().filter(|j| j.bones.is_none()).count(),
        estimated_joints: est.len(),
        ..Default::default()
    };
    if frames == 0 {
        return score;
    }
    // Mean distance of every (true, estimated) pair.
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    let mut nearest_est = vec![f64::INFINITY; joints.len()];
    let mut nearest_true = vec![f64::INFINITY; est.len()];
    for (j, tj) in joints.iter().enumerate() {
        for (e, &b) in est.iter().enumerate() {
            let d = (0..frames)
                .map(|k| (tj.positions[k] - poses[k][b].head).norm())
                .sum::<f64>()
                / frames as f64;
            nearest_est[j] = nearest_est[j].min(d / tj.radius);
            nearest_true[e] = nearest_true[e].min(d / tj.radius);
            if d <= tj.radius {
                pairs.push((d / tj.radius, j, e));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut true_of: Vec<Option<usize>> = vec![None; est.len()];
    let mut est_of: Vec<Option<usize>> = vec![None; joints.len()];
    let mut centre = Vec::new();
    for (d, j, e) in pairs {
        if est_of[j].is_none() && true_of[e].is_none() {
            est_of[j] = Some(e);
            true_of[e] = Some(j);
            centre.push(d);
        }
    }
    score.found = (0..joints.len())
        .filter(|&j| est_of[j].is_some() && joints[j].moving)
        .count();
    score.found_roots = (0..joints.len())
        .filter(|&j| est_of[j].is_some() && joints[j].bones.is_none())
        .count();
    score.recall = score.found as f64 / score.true_joints.max(1) as f64;
    score.precision = centre.len() as f64 / est.len().max(1) as f64;
    score.centre_error = mean(&centre);
    score.missed = (0..joints.len())
        .filter(|&j| est_of[j].is_none() && joints[j].moving)
        .map(|j| (joints[j].name.clone(), nearest_est[j]))
        .collect();
    score.unpaired = (0..est.len())
        .filter(|&e| true_of[e].is_none())
        .map(|e| (art.bones[est[e]].name.clone(), nearest_true[e]))
        .collect();
    // Bone lengths.
    let children = |b: usize| -> Vec<usize> {
        (0..art.bones.len())
            .filter(|&c| art.bones[c].parent == Some(b) && art.bones[c].limb == art.bones[b].limb)
            .collect()
    };
    let mut lengths = Vec::new();
    for (e, &b) in est.iter().enumerate() {
        let Some(j) = true_of[e] else { continue };
        let kids = children(b);
        let truth_len = if let Some(&c) = kids.first() {
            let Some(ce) = est.iter().position(|&x| x == c) else {
                continue;
            };
            let Some(jn) = true_of[ce] else { continue };
            if joints[jn].chain != joints[j].chain || joints[jn].index != joints[j].index + 1 {
                continue;
            }
            mean_distance(&joints[j].positions, &joints[jn].positions)
        } else {
            // A limb end: is this the chain's last joint?
            let last = joints
                .iter()
                .filter(|x| x.chain == joints[j].chain)
                .map(|x| x.index)
                .max();
            if last != Some(joints[j].index) {
                continue;
            }
            let Some(chain) = chains.iter().find(|c| c.chain == joints[j].chain) else {
                continue;
            };
            mean_distance(&joints[j].positions, &chain.tip_positions)
        };
        if truth_len > 0.0 {
            lengths.push((art.bones[b].length - truth_len).abs() / truth_len);
        }
    }
    score.bones_compared = lengths.len();
    score.length_error = mean(&lengths);
    score.length_error_max = lengths.iter().copied().fold(0.0, f64::max);
    // Joint angles.
    let mut angles = Vec::new();
    for (j, tj) in joints.iter().enumerate() {
        let (Some(e), Some(tb)) = (est_of[j], &tj.bones) else {
            continue;
        };
        let b = est[e];
        let Some(p) = art.bones[b].parent.filter(|&p| p > 0) else {
            continue;
        };
        for (k, pose) in poses.iter().enumerate() {
            let dir = |x: &BonePose| x.tail - x.head;
            let est_angle = angle(&dir(&pose[p]), &dir(&pose[b]));
            let true_angle = angle(&tb[k].0, &tb[k].1);
            angles.push((est_angle - true_angle).abs().to_degrees());
        }
    }
    score.angle_error_mean = mean(&angles);
    score.angle_error_p95 = percentile(&mut angles, 0.95);
    // End effectors.
    let ends: Vec<usize> = (1..art.bones.len())
        .filter(|&b| !art.bones.iter().any(|c| c.parent == Some(b)))
        .collect();
    let mut tip_pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (c, chain) in chains.iter().enumerate() {
        for (e, &b) in ends.iter().enumerate() {
            let tails: Vec<Point3> = (0..frames).map(|k| poses[k][b].tail).collect();
            tip_pairs.push((mean_distance(&chain.tip_positions, &tails), c, e));
        }
    }
    tip_pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut used_c, mut used_e) = (vec![false; chains.len()], vec![false; ends.len()]);
    let mut tip_errors = Vec::new();
    for (_, c, e) in tip_pairs {
        if used_c[c] || used_e[e] {
            continue;
        }
        used_c[c] = true;
        used_e[e] = true;
        score.tips_compared += 1;
        for (k, pose) in poses.iter().enumerate() {
            if chains[c].tip_visible[k] {
                tip_errors.push((chains[c].tip_positions[k] - pose[ends[e]].tail).norm() / size);
            }
        }
    }
    score.end_effector_error = mean(&tip_errors);
    score
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

fn mean_distance(a: &[Point3], b: &[Point3]) -> f64 {
    let n = a.len().min(b.len());
    if n == 0 {
        return 0.0;
    }
    (0..n).map(|k| (a[k] - b[k]).norm()).sum::<f64>() / n as f64
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let i = ((v.len() - 1) as f64 * q).round() as usize;
    v[i]
}
