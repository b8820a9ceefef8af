//! The skeleton scores checked on hand-made skeletons and truths.

use super::*;
use crate::source::synthetic::truth::{TruthBone, TruthTip};

/// One limb along +x from the origin (radius 0.1 to 0.05, tip `arm`
/// at x = 1) and a body ball of radius 0.2 at the origin.
fn truth() -> SkeletonTruth {
    SkeletonTruth::from_frame(&TruthFrame {
        frame: 3,
        tips: vec![TruthTip {
            name: "arm".into(),
            position: [1.0, 0.0, 0.0],
            visible: true,
        }],
        bones: vec![
            TruthBone {
                name: "body.1".into(),
                a: [0.0, 0.0, 0.0],
                b: [0.0, 0.0, 0.0],
                radius_a: 0.2,
                radius_b: 0.2,
            },
            TruthBone {
                name: "arm.1".into(),
                a: [0.0, 0.0, 0.0],
                b: [0.5, 0.0, 0.0],
                radius_a: 0.1,
                radius_b: 0.1,
            },
            TruthBone {
                name: "arm.2".into(),
                a: [0.5, 0.0, 0.0],
                b: [1.0, 0.0, 0.0],
                radius_a: 0.1,
                radius_b: 0.05,
            },
        ],
    })
}

fn skeleton(nodes: Vec<[f64; 3]>, edges: Vec<[u32; 2]>, tips: Vec<u32>) -> Skeleton {
    Skeleton {
        frame: 3,
        nodes,
        edges,
        tips,
        flags: Vec::new(),
        info: Vec::new(),
    }
}

#[test]
fn a_node_on_the_axis_is_zero_radii_off_and_half_a_radius_off_is_half() {
    let t = truth();
    assert_eq!(t.axis_distance_radii(&Point3::new(0.3, 0.0, 0.0)), 0.0);
    // Radius 0.1 at x = 0.25: 0.05 off the axis is half a radius.
    assert!((t.axis_distance_radii(&Point3::new(0.25, 0.05, 0.0)) - 0.5).abs() < 1e-12);
    // The tapered bone: radius 0.075 at x = 0.75.
    assert!((t.axis_distance_radii(&Point3::new(0.75, 0.0, 0.075)) - 1.0).abs() < 1e-12);
    // Beyond the tip the nearest axis point is the tip, radius 0.05.
    assert!((t.axis_distance_radii(&Point3::new(1.1, 0.0, 0.0)) - 2.0).abs() < 1e-12);
}

#[test]
fn the_tip_radius_is_the_distal_radius_of_the_limbs_last_bone() {
    let t = truth();
    assert_eq!(t.body, [true, false, false], "body.1 is body, arm.k limb");
    assert_eq!(t.tips[0].radius, 0.05);
    assert_eq!(t.visible_tips(), 1);
}

#[test]
fn a_centred_chain_scores_zero_and_finds_its_tip() {
    let s = skeleton(
        vec![[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.98, 0.0, 0.0]],
        vec![[0, 1], [1, 2]],
        vec![2],
    );
    let a = skeleton_accuracy(&s, &truth(), &[]);
    assert_eq!(a.frame, 3);
    assert!(a.count_correct());
    assert_eq!(a.mean_node, 0.0);
    assert_eq!(a.mean_tip, 0.0);
    assert!(a.mean_junction.is_nan(), "a chain has no junction");
    assert_eq!(a.matches.len(), 1);
    assert!((a.matches[0].distance_radii - 0.4).abs() < 1e-9);
    assert!(a.spurious.is_empty() && a.missed.is_empty());
}

#[test]
fn means_are_kept_apart_for_tips_and_junctions() {
    // Junction 1 is 0.05 above the axis at x = 0.25 (radius 0.1: 0.5);
    // tip 3 is on the axis; node 2 dangles 0.1 off (1.0); node 4 is
    // 0.05 off the joint at x = 0.5 (radius 0.1: 0.5).
    let s = skeleton(
        vec![
            [0.0, 0.0, 0.0],
            [0.25, 0.05, 0.0],
            [0.25, 0.0, 0.1],
            [1.0, 0.0, 0.0],
            [0.5, 0.0, 0.05],
        ],
        vec![[0, 1], [1, 2], [1, 3], [1, 4]],
        vec![3],
    );
    let a = skeleton_accuracy(&s, &truth(), &[]);
    assert_eq!(a.junctions, 1);
    assert!((a.mean_junction - 0.5).abs() < 1e-12);
    assert_eq!(a.mean_tip, 0.0);
    let expected = (0.0 + 0.5 + 1.0 + 0.0 + 0.5) / 5.0;
    assert!((a.mean_node - expected).abs() < 1e-12, "{}", a.mean_node);
    assert_eq!(a.max_node, 1.0);
    // Only node 0 is inside the body ball (radius 0.2): the limb nodes
    // are 1 to 4, at 0.5, 1.0, 0 and 0.5.
    assert_eq!(a.limb_nodes, 4);
    assert!((a.mean_limb_node - 2.0 / 4.0).abs() < 1e-12);
}

#[test]
fn an_extra_tip_at_a_bump_is_spurious_and_a_far_tip_matches_nothing() {
    let bump = Bump {
        centre: Point3::new(0.0, 0.2, 0.0),
        radius: 0.05,
    };
    let s = skeleton(
        vec![[0.0, 0.0, 0.0], [0.0, 0.25, 0.0], [0.5, 0.0, 0.0]],
        vec![[0, 1], [0, 2]],
        vec![1, 2],
    );
    let a = skeleton_accuracy(&s, &truth(), &[bump]);
    assert!(!a.count_correct(), "2 tips found, 1 true");
    // Node 2 is 0.5 from the tip: 10 tip radii, beyond the gate.
    assert!(a.matches.is_empty());
    assert_eq!(a.missed, vec![0]);
    assert_eq!(a.spurious, vec![1, 2]);
    assert_eq!(a.spurious_at_bumps, 1);
}

#[test]
fn tips_are_assigned_by_least_total_distance() {
    // True tips at x = 0 and x = 0.5 (radius 0.2); skeleton tips at
    // x = 0.1 and x = -0.11. Both are nearest the first true tip; the
    // greedy choice (0.1 -> first) would pay 3.05 radii for the other
    // pair, the assignment pays 0.55 + 2.0.
    let radius = 0.2;
    let tip = |name: &str, x: f64| TrueTip {
        name: name.into(),
        position: Point3::new(x, 0.0, 0.0),
        radius,
        visible: true,
        protrusion_radii: f64::INFINITY,
    };
    let truth = SkeletonTruth {
        bones: vec![Capsule::new(
            Point3::origin(),
            Point3::new(1.0, 0.0, 0.0),
            radius,
            radius,
        )],
        body: vec![false],
        tips: vec![tip("a", 0.0), tip("b", 0.5)],
        links: Vec::new(),
    };
    let s = skeleton(
        vec![[0.1, 0.0, 0.0], [-0.11, 0.0, 0.0]],
        vec![[0, 1]],
        vec![0, 1],
    );
    let a = skeleton_accuracy(&s, &truth, &[]);
    assert_eq!(a.matches.len(), 2);
    assert_eq!((a.matches[0].node, a.matches[0].tip), (1, 0));
    assert_eq!((a.matches[1].node, a.matches[1].tip), (0, 1));
    assert!((a.matches[0].distance_radii - 0.55).abs() < 1e-9);
    assert!((a.matches[1].distance_radii - 2.0).abs() < 1e-9);
}

#[test]
fn tucked_tips_are_not_counted_or_matched() {
    let mut t = truth();
    t.tips[0].visible = false;
    let s = skeleton(
        vec![[0.0, 0.0, 0.0], [0.98, 0.0, 0.0]],
        vec![[0, 1]],
        vec![1],
    );
    let a = skeleton_accuracy(&s, &t, &[]);
    assert_eq!(a.tips_true, 0);
    assert_eq!(a.spurious, vec![1]);
}

#[test]
fn a_summary_weights_every_node_and_histograms_tip_counts() {
    let t = truth();
    let good = skeleton(
        vec![[0.0, 0.0, 0.0], [0.98, 0.0, 0.0]],
        vec![[0, 1]],
        vec![1],
    );
    let off = skeleton(
        vec![
            [0.25, 0.1, 0.0],
            [0.25, 0.1, 0.0],
            [0.25, 0.1, 0.0],
            [0.98, 0.0, 0.0],
        ],
        vec![[0, 1], [1, 2], [2, 3]],
        vec![3, 0],
    );
    let mut sum = AccuracySummary::default();
    sum.add(&skeleton_accuracy(&good, &t, &[]));
    sum.add(&skeleton_accuracy(&off, &t, &[]));
    assert_eq!(sum.frames, 2);
    assert_eq!(sum.count_correct, 1);
    assert_eq!(sum.fraction_correct(), 0.5);
    assert_eq!(sum.histogram_line(), "1:1 2:1");
    // 6 nodes: three at 1.0 radius, three on the axis.
    assert!((sum.mean_node() - 0.5).abs() < 1e-12);
    // 3 tips: 0, 0, 1.0.
    assert!((sum.mean_tip() - 1.0 / 3.0).abs() < 1e-12);
    assert_eq!(sum.spurious, 1);
    assert_eq!(sum.worst_node(), 1.0);
}

#[test]
fn the_pose_and_its_truth_file_frame_score_alike() {
    use crate::source::synthetic::creature::{Creature, CreatureKind};
    use crate::source::synthetic::truth::Truth;
    let creature = Creature::new(CreatureKind::Quadruped, 1.0).unwrap();
    let pose = creature.pose(0.5);
    let file = Truth::new(&creature, 30.0, [(15, pose.clone())]);
    let a = SkeletonTruth::from_pose(&pose);
    let b = SkeletonTruth::from_frame(&file.frames[0]);
    assert_eq!(a, b);
    assert_eq!(a.visible_tips(), pose.visible_tips());
    for (tip, bone) in a.tips.iter().zip(0..) {
        let last =
            crate::source::synthetic::creature::measure::last_bone(&pose.bones, bone).unwrap();
        assert_eq!(tip.radius, last.capsule.radius_b, "{}", tip.name);
    }
}

#[test]
fn a_tip_protruding_less_than_two_radii_may_be_found_or_pruned() {
    // The body ball (radius 0.2) with the long arm to x = 1 and a stub
    // along +y whose end cap (radius 0.05, centre at y = 0.22) clears the
    // body by 1.4 radii: visible by the truth's rule, no limb by the
    // two-radii rule.
    let mut t = truth();
    let mut frame_bones = t.bones.clone();
    frame_bones.push(Capsule::new(
        Point3::origin(),
        Point3::new(0.0, 0.22, 0.0),
        0.05,
        0.05,
    ));
    t.bones = frame_bones;
    t.body.push(false);
    t.tips.push(TrueTip {
        name: "stub".into(),
        position: Point3::new(0.0, 0.22, 0.0),
        radius: 0.05,
        visible: true,
        protrusion_radii: 1.4,
    });
    assert!(t.tips[1].short() && !t.tips[0].short());
    assert_eq!((t.visible_tips(), t.short_tips()), (2, 1));
    let arm_only = skeleton(
        vec![[0.0, 0.0, 0.0], [0.98, 0.0, 0.0]],
        vec![[0, 1]],
        vec![1],
    );
    let a = skeleton_accuracy(&arm_only, &t, &[]);
    assert!(a.count_correct() && !a.count_exact(), "{a:?}");
    let both = skeleton(
        vec![[0.0, 0.0, 0.0], [0.98, 0.0, 0.0], [0.0, 0.2, 0.0]],
        vec![[0, 1], [0, 2]],
        vec![1, 2],
    );
    let a = skeleton_accuracy(&both, &t, &[]);
    assert!(a.count_correct() && a.count_exact(), "{a:?}");
    assert!(a.spurious.is_empty());
    let stub_only = skeleton(
        vec![[0.0, 0.0, 0.0], [0.0, 0.2, 0.0]],
        vec![[0, 1]],
        vec![1],
    );
    let a = skeleton_accuracy(&stub_only, &t, &[]);
    assert!(!a.count_correct(), "the long arm is missing: {a:?}");
}

#[test]
fn protrusion_is_measured_from_the_body_bones() {
    // truth(): the arm's cap (radius 0.05 at x = 1) is 0.8 beyond the body
    // ball of radius 0.2: 0.85 / 0.05 = 17 radii.
    let t = truth();
    assert!(
        (t.tips[0].protrusion_radii - 17.0).abs() < 1e-9,
        "{:?}",
        t.tips[0]
    );
}
