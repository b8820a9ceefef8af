//! One creature's Spine and per-frame skeletons scored against its truth,
//! with the failures sorted into the classes the zoo evaluation reports
//! (see the parent module).

use super::super::CreaturePose;
use super::super::creature::Creature;
use super::super::skeleton_accuracy::{SkeletonTruth, skeleton_accuracy};
use crate::geometry::Point3;
use crate::skeleton::Skeleton;
use crate::spine::Spine;
use crate::spine::synthetic::score_spine;
use serde::{Deserialize, Serialize};

/// A limb counts in the true K when its tip is visible on at least this
/// fraction of the frames (a limb tucked most of the time is not one the
/// Spine must keep).
pub const TRUE_LIMB_FRACTION: f64 = 0.25;

/// A limb shorter than this many of its own radii (chain length over mean
/// radius) is short: class (4), the limbs a skeleton prunes as bumps.
pub const SHORT_LIMB_RADII: f64 = 5.0;

/// A limb whose last bone is at least this many times wider than the limb
/// just before it ends in a wider end part (a head, fist or paw): class (3).
pub const END_PART_WIDENING: f64 = 1.2;

/// A Spine node within this many samples of a limb end that is a junction
/// (every limb's proximal end, an inner limb's distal end) is "near a
/// junction" for class (5).
pub const JUNCTION_SAMPLES: usize = 2;

/// What one true limb is, from the rest pose's bones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LimbShape {
    /// Tip name.
    pub name: String,
    /// Length of the limb's bone chain over its mean radius.
    pub length_radii: f64,
    /// Whether the limb ends in a wider end part ([`END_PART_WIDENING`]).
    pub end_part: bool,
}

impl LimbShape {
    /// Shorter than [`SHORT_LIMB_RADII`] own radii.
    pub fn short(&self) -> bool {
        self.length_radii < SHORT_LIMB_RADII
    }
}

/// The shape of every limb of `creature` (tip order): a zoo creature's
/// from its description ([`crate::source::synthetic::creature::zoo::LimbSpec`]:
/// length outside the body in base radii, whether it has an end part), a
/// built-in creature's from its rest pose ([`pose_limb_shapes`]).
pub fn limb_shapes(creature: &Creature) -> Vec<LimbShape> {
    match creature.zoo_spec() {
        Some(spec) => spec
            .limbs
            .iter()
            .map(|l| LimbShape {
                name: l.name.clone(),
                length_radii: l.length_radii,
                end_part: l.end_part.is_some(),
            })
            .collect(),
        None => pose_limb_shapes(&creature.pose(0.0)),
    }
}

/// The shape of every limb of `pose` (tip order): chain length over the
/// mean radius of the limb's bones, and whether the last bone widens past
/// [`END_PART_WIDENING`] times the radius where the previous bone ends.
pub fn pose_limb_shapes(pose: &CreaturePose) -> Vec<LimbShape> {
    (0..pose.tips.len())
        .map(|k| {
            let bones: Vec<_> = pose.bones.iter().filter(|b| b.limb == Some(k)).collect();
            let length: f64 = bones
                .iter()
                .map(|b| (b.capsule.b - b.capsule.a).norm())
                .sum();
            let radii: Vec<f64> = bones
                .iter()
                .flat_map(|b| [b.capsule.radius_a, b.capsule.radius_b])
                .collect();
            let mean_radius = radii.iter().sum::<f64>() / radii.len().max(1) as f64;
            let end_part = match bones.as_slice() {
                [.., before, last] => {
                    let widest = last.capsule.radius_a.max(last.capsule.radius_b);
                    widest >= END_PART_WIDENING * before.capsule.radius_b
                }
                _ => false,
            };
            LimbShape {
                name: pose.tips[k].name.clone(),
                length_radii: if mean_radius > 0.0 {
                    length / mean_radius
                } else {
                    0.0
                },
                end_part,
            }
        })
        .collect()
}

/// The failures of one creature, by class.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FailureClasses {
    /// (1) Spine tip limbs beyond a one-to-one match with the true K limbs
    /// (a second limb on the same true tip, or a limb on a tip visible on
    /// fewer than [`TRUE_LIMB_FRACTION`] of the frames).
    pub extra_limbs: usize,
    /// (1) Of them, limbs observed on fewer than [`TRUE_LIMB_FRACTION`] of
    /// the frames (flickering).
    pub flickering_limbs: usize,
    /// (1) True K limbs that no Spine tip limb stands for.
    pub missing_limbs: usize,
    /// (2) Frames whose skeleton has a tip matched to no visible true tip.
    pub extra_tip_frames: usize,
    /// (2) Such tips over all frames.
    pub extra_tips: usize,
    /// (2) Of them, tips whose nearest true bone is a body bone (a bulge or
    /// a rounded body end grew a false limb).
    pub extra_tips_at_body: usize,
    /// (3) Limbs ending in a wider end part.
    pub end_part_limbs: usize,
    /// (3) Observed Spine tip nodes on those limbs.
    pub end_part_tips: usize,
    /// (3) Of them, nodes farther than one tip radius from the true end.
    pub end_part_far: usize,
    /// (4) Short limbs (under [`SHORT_LIMB_RADII`] own radii).
    pub short_limbs: usize,
    /// (4) Frames x short limbs where the tip is visible.
    pub short_visible: usize,
    /// (4) Of them, where the frame's skeleton has no tip on it.
    pub short_missed: usize,
    /// (4) Visible tips of the other limbs the skeletons missed.
    pub other_missed: usize,
    /// (5) Mean node-to-axis over the inner limbs of G (the body chain
    /// between junctions), limb radii; NaN without any.
    pub axis_body: f64,
    /// (5) Mean node-to-axis over nodes within [`JUNCTION_SAMPLES`] of a
    /// junction, limb radii.
    pub axis_junction: f64,
    /// (5) Mean node-to-axis over the other tip-limb nodes, limb radii.
    pub axis_limb: f64,
}

/// One creature's Spine against its truth.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ZooScore {
    /// Frames scored (the Spine's poses).
    pub frames: usize,
    /// Frames whose |E_t| (`tip_counts`) equals the true visible tip count.
    pub tip_count_right: usize,
    /// Frames whose skeleton's |E_t| is right allowing short tips either
    /// way ([`super::super::skeleton_accuracy::SkeletonAccuracy::count_correct`]).
    pub tip_count_lenient: usize,
    /// K: the Spine's tip limbs.
    pub k: usize,
    /// True K: limbs visible on at least [`TRUE_LIMB_FRACTION`] of the
    /// frames.
    pub true_k: usize,
    /// Fraction of frames where every observed tip limb is nearest its own
    /// true tip ([`crate::spine::synthetic::SpineScore::identity_consistency`]).
    pub identity: f64,
    /// Mean distance of an observed tip limb's tip to its true tip, fraction
    /// of the creature's size.
    pub tip_error: f64,
    /// Observed Spine tip nodes (over frames and tip limbs).
    pub tip_nodes: usize,
    /// Of them, nodes within one tip radius of the true end (the end cap's
    /// centre, FORMATS.md 4).
    pub tips_within_radius: usize,
    /// Mean distance of every observed Spine node (every limb of G) to the
    /// true axes, limb radii.
    pub axis_mean: f64,
    /// 95th percentile of the same.
    pub axis_p95: f64,
    /// Mean over the observed nodes outside the body solid, where the true
    /// axis is unambiguous (inside the body the true bone axes do not say
    /// where a skeleton must run: see
    /// [`super::super::skeleton_accuracy`]), limb radii.
    pub axis_outside_mean: f64,
    /// 95th percentile of the same.
    pub axis_outside_p95: f64,
    /// The failure classes.
    pub failures: FailureClasses,
    /// The true limbs (tip order).
    pub limbs: Vec<LimbShape>,
    /// Every observed node's distance, for pooled percentiles (not written).
    #[serde(skip)]
    pub axis_distances: Vec<f64>,
    /// The distances of the nodes outside the body solid (not written).
    #[serde(skip)]
    pub axis_outside_distances: Vec<f64>,
}

impl ZooScore {
    /// Fraction of frames with the right |E_t| (0 without frames).
    pub fn tip_count_fraction(&self) -> f64 {
        fraction(self.tip_count_right, self.frames)
    }

    /// Whether K equals the true K.
    pub fn k_right(&self) -> bool {
        self.k == self.true_k
    }

    /// Fraction of observed tip nodes within one tip radius of the true end
    /// (1 without tip nodes).
    pub fn within_radius_fraction(&self) -> f64 {
        if self.tip_nodes == 0 {
            1.0
        } else {
            fraction(self.tips_within_radius, self.tip_nodes)
        }
    }
}

/// `n / d`, 0 when `d` is 0.
pub(super) fn fraction(n: usize, d: usize) -> f64 {
    if d == 0 { 0.0 } else { n as f64 / d as f64 }
}

/// Mean of `v`; NaN when empty.
pub(super) fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// The `q` quantile (0..1) of `v` by the nearest rank; NaN when empty.
pub fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let rank = ((q * s.len() as f64).ceil() as usize).clamp(1, s.len());
    s[rank - 1]
}

/// Score `spine` and the per-frame `skeletons` (one per Spine pose, same
/// order; fewer leaves the rest unscored for classes 2 and 4) against
/// `poses` (one per Spine pose) of a creature whose limbs are `limbs`
/// ([`limb_shapes`], tip order) and whose size (rest-pose diagonal) is
/// `size`.
pub fn score(
    spine: &Spine,
    skeletons: &[Skeleton],
    poses: &[CreaturePose],
    limbs: Vec<LimbShape>,
    size: f64,
) -> ZooScore {
    let frames = poses.len().min(spine.poses.len());
    let poses = &poses[..frames];
    let truths: Vec<SkeletonTruth> = poses.iter().map(SkeletonTruth::from_pose).collect();
    let n_tips = poses.first().map_or(limbs.len(), |p| p.tips.len());
    let visible_frames: Vec<usize> = (0..n_tips)
        .map(|t| {
            poses
                .iter()
                .filter(|p| p.tips.get(t).is_some_and(|x| x.visible))
                .count()
        })
        .collect();
    let true_limb = |t: usize| visible_frames[t] as f64 >= TRUE_LIMB_FRACTION * frames as f64;
    let true_k = (0..n_tips).filter(|&t| true_limb(t)).count();
    let tip_count_right = (0..frames)
        .filter(|&k| spine.tip_counts.get(k) == Some(&poses[k].visible_tips()))
        .count();

    let spine_score = score_spine(spine, poses, size, None);
    let tip_limbs = spine.tip_limbs();
    let mut failures = FailureClasses::default();

    // (1) Which tip limbs stand for a true K limb: per true tip, the limb
    // mapped to it that is observed most often.
    let observed: Vec<usize> = tip_limbs
        .iter()
        .map(|&id| {
            spine.poses[..frames]
                .iter()
                .filter(|p| p.limbs[id].observed)
                .count()
        })
        .collect();
    let mut standing = vec![None::<usize>; n_tips];
    for (i, &t) in spine_score.mapping.iter().enumerate() {
        if t < n_tips && true_limb(t) && standing[t].is_none_or(|j| observed[i] > observed[j]) {
            standing[t] = Some(i);
        }
    }
    for (i, &seen) in observed.iter().enumerate() {
        if !standing.contains(&Some(i)) {
            failures.extra_limbs += 1;
            if (seen as f64) < TRUE_LIMB_FRACTION * frames as f64 {
                failures.flickering_limbs += 1;
            }
        }
    }
    failures.missing_limbs = (0..n_tips)
        .filter(|&t| true_limb(t) && standing[t].is_none())
        .count();

    // Tip nodes against the true ends; (3) on limbs with an end part.
    failures.end_part_limbs = limbs.iter().filter(|l| l.end_part).count();
    let (mut tip_nodes, mut within) = (0, 0);
    for (k, truth) in truths.iter().enumerate() {
        for (&id, &t) in tip_limbs.iter().zip(&spine_score.mapping) {
            let lp = &spine.poses[k].limbs[id];
            let (true, Some(q), Some(tip)) = (lp.observed, lp.nodes.last(), truth.tips.get(t))
            else {
                continue;
            };
            let near = (Point3::from(*q) - tip.position).norm() <= tip.radius;
            tip_nodes += 1;
            within += usize::from(near);
            if limbs.get(t).is_some_and(|l| l.end_part) {
                failures.end_part_tips += 1;
                failures.end_part_far += usize::from(!near);
            }
        }
    }

    // Node-to-axis over every observed node; (5) by where it lies in G.
    let is_tip_limb: Vec<bool> = (0..spine.limbs.len())
        .map(|id| tip_limbs.contains(&id))
        .collect();
    let (mut all, mut outside) = (vec![], vec![]);
    let (mut body, mut junction, mut limb) = (vec![], vec![], vec![]);
    for (k, truth) in truths.iter().enumerate() {
        for lp in &spine.poses[k].limbs {
            if !lp.observed {
                continue;
            }
            let n = lp.nodes.len();
            let tip = is_tip_limb.get(lp.id).copied().unwrap_or(false);
            for (i, q) in lp.nodes.iter().enumerate() {
                let q = Point3::from(*q);
                let d = truth.axis_distance_radii(&q);
                if !d.is_finite() {
                    continue;
                }
                all.push(d);
                if truth.outside_body(&q) {
                    outside.push(d);
                }
                let near_junction = i < JUNCTION_SAMPLES || (!tip && i + JUNCTION_SAMPLES >= n);
                if near_junction {
                    junction.push(d);
                } else if tip {
                    limb.push(d);
                } else {
                    body.push(d);
                }
            }
        }
    }
    failures.axis_body = mean(&body);
    failures.axis_junction = mean(&junction);
    failures.axis_limb = mean(&limb);

    // (2) and (4) from the per-frame skeletons.
    failures.short_limbs = limbs.iter().filter(|l| l.short()).count();
    let mut tip_count_lenient = 0;
    for (skeleton, (truth, pose)) in skeletons.iter().zip(truths.iter().zip(poses)) {
        let a = skeleton_accuracy(skeleton, truth, &[]);
        tip_count_lenient += usize::from(a.count_correct());
        failures.extra_tip_frames += usize::from(!a.spurious.is_empty());
        failures.extra_tips += a.spurious.len();
        failures.extra_tips_at_body += a
            .spurious
            .iter()
            .filter(|&&node| nearest_bone_is_body(pose, &skeleton.node(node as usize)))
            .count();
        for (t, shape) in limbs.iter().enumerate() {
            let visible = pose.tips.get(t).is_some_and(|x| x.visible);
            let missed = a.missed.contains(&t);
            if shape.short() {
                failures.short_visible += usize::from(visible);
                failures.short_missed += usize::from(missed);
            } else {
                failures.other_missed += usize::from(missed);
            }
        }
    }

    ZooScore {
        frames,
        tip_count_right,
        tip_count_lenient,
        k: tip_limbs.len(),
        true_k,
        identity: spine_score.identity_consistency,
        tip_error: spine_score.mean_tip_error,
        tip_nodes,
        tips_within_radius: within,
        axis_mean: mean(&all),
        axis_p95: quantile(&all, 0.95),
        axis_outside_mean: mean(&outside),
        axis_outside_p95: quantile(&outside, 0.95),
        failures,
        limbs,
        axis_distances: all,
        axis_outside_distances: outside,
    }
}

/// Whether the bone whose surface is nearest `p` (signed distance) is a
/// body bone (no limb's).
fn nearest_bone_is_body(pose: &CreaturePose, p: &Point3) -> bool {
    pose.bones
        .iter()
        .min_by(|a, b| a.capsule.sdf(p).total_cmp(&b.capsule.sdf(p)))
        .is_some_and(|b| b.limb.is_none())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::synthetic::creature::{Creature, CreatureKind};
    use crate::spine::synthetic::{TruthSkeletonOptions, truth_skeleton};
    use crate::spine::{SpineConfig, build_spine};

    const FPS: f64 = 30.0;

    /// Truth skeletons of `kind` over `frames` frames, their Spine, the
    /// poses, the rest pose and the size.
    fn scored(kind: CreatureKind, frames: usize, options: &TruthSkeletonOptions) -> ZooScore {
        let creature = Creature::new(kind, 1.0).unwrap();
        let poses: Vec<CreaturePose> = (0..frames).map(|f| creature.pose(f as f64 / FPS)).collect();
        let skeletons: Vec<Skeleton> = poses
            .iter()
            .enumerate()
            .map(|(f, p)| truth_skeleton(p, f, options).skeleton)
            .collect();
        let spine = build_spine(&skeletons, FPS, "m", &SpineConfig::default())
            .unwrap()
            .spine;
        let size = creature.rest_bounds().diagonal();
        score(&spine, &skeletons, &poses, limb_shapes(&creature), size)
    }

    #[test]
    fn the_truth_itself_scores_every_target() {
        let s = scored(CreatureKind::Starfish, 30, &TruthSkeletonOptions::default());
        assert_eq!(s.frames, 30);
        assert_eq!(s.tip_count_right, 30);
        assert_eq!(s.tip_count_lenient, 30);
        assert_eq!((s.k, s.true_k), (5, 5));
        assert!(s.k_right());
        assert!(s.identity >= 0.99, "identity {}", s.identity);
        assert!(s.tip_error < 0.01, "tip error {}", s.tip_error);
        assert_eq!(s.tips_within_radius, s.tip_nodes);
        assert_eq!(s.tip_nodes, 30 * 5);
        // Outside the body the truth is on its axes; inside, the disc's
        // true axes are a pentagon of rim bones the truth skeleton crosses
        // to the centre (the all-node 95th percentile is over 0.6).
        assert!(s.axis_mean < 0.2, "{}", s.axis_mean);
        assert!(s.axis_outside_p95 < 0.05, "{}", s.axis_outside_p95);
        assert!(s.axis_outside_mean <= s.axis_mean);
        let f = &s.failures;
        assert_eq!((f.extra_limbs, f.missing_limbs, f.extra_tips), (0, 0, 0));
        assert_eq!(f.other_missed + f.short_missed, 0);
    }

    #[test]
    fn a_spurious_tip_off_the_body_is_an_extra_tip_at_the_body() {
        let options = TruthSkeletonOptions {
            spurious: 1.0,
            ..TruthSkeletonOptions::default()
        };
        let s = scored(CreatureKind::Quadruped, 20, &options);
        // Every frame's |E_t| is one too many.
        assert_eq!(s.tip_count_right, 0);
        let f = &s.failures;
        assert_eq!((f.extra_tip_frames, f.extra_tips), (20, 20));
        assert!(f.extra_tips_at_body > 0, "{f:?}");
    }

    #[test]
    fn a_missing_limb_is_missed_on_every_frame() {
        // Drop one visible limb in every frame (a different one each
        // frame): each skeleton misses one tip.
        let options = TruthSkeletonOptions {
            drop: 1.0,
            ..TruthSkeletonOptions::default()
        };
        let s = scored(CreatureKind::Starfish, 20, &options);
        assert_eq!(s.tip_count_right, 0);
        let f = &s.failures;
        assert_eq!(f.other_missed + f.short_missed, 20);
        assert_eq!(f.extra_tips, 0);
    }

    #[test]
    fn limbs_are_measured_in_their_own_radii() {
        let creature = Creature::new(CreatureKind::Starfish, 1.0).unwrap();
        let shapes = limb_shapes(&creature);
        assert_eq!(shapes.len(), 5);
        for s in &shapes {
            // Tapering arms: long, no wider end part.
            assert!(!s.end_part && !s.short(), "{s:?}");
            assert!(s.length_radii > SHORT_LIMB_RADII);
        }
        // Scaling changes nothing in radii.
        let big = Creature::new(CreatureKind::Starfish, 1.5).unwrap();
        let scaled = limb_shapes(&big);
        assert!((scaled[0].length_radii - shapes[0].length_radii).abs() < 1e-9);
    }

    #[test]
    fn a_zoo_creature_s_limbs_come_from_its_description() {
        let creature = Creature::new("zoo:3".parse().unwrap(), 1.0).unwrap();
        let spec = creature.zoo_spec().unwrap();
        let shapes = limb_shapes(&creature);
        assert_eq!(shapes.len(), spec.limbs.len());
        assert_eq!(shapes.len(), creature.pose(0.0).tips.len());
        for (shape, limb) in shapes.iter().zip(&spec.limbs) {
            assert_eq!(shape.name, limb.name);
            assert_eq!(shape.length_radii, limb.length_radii);
            assert_eq!(shape.end_part, limb.end_part.is_some());
        }
    }

    #[test]
    fn quantiles_take_the_nearest_rank() {
        let v: Vec<f64> = (1..=20).map(f64::from).collect();
        assert_eq!(quantile(&v, 0.95), 19.0);
        assert_eq!(quantile(&v, 1.0), 20.0);
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert!(quantile(&[], 0.5).is_nan());
    }
}
