//! Kinematic chains shared by every creature: joint chains placed by
//! forward kinematics (local rotations composed from a base frame) or by
//! two-bone inverse kinematics (legs reaching a foot target), turned into
//! tapered capsule bones; walking legs; and the smooth periodic functions
//! of time that animate them.
//!
//! Every animation loops with one common cycle of [`CYCLE_S`] seconds: the
//! periodic functions here take a whole number of repeats per cycle rather
//! than a period, so any creature built from them satisfies
//! `pose(t + CYCLE_S) == pose(t)` by construction.
//!
//! Conventions: creature frame = world frame at scale 1, metres, z up, x
//! forward (the creature faces +x), floor at z = 0. A chain's local frame
//! has its bone along local +x; local +z is "up" for pitch.

use super::super::Bone;
use crate::geometry::basis::perpendicular_pair;
use crate::geometry::{Capsule, Point3, Vector3};
use nalgebra::Rotation3;
use std::f64::consts::TAU;

/// The common animation cycle of every creature, seconds: each motion
/// repeats a whole number of times per cycle, so a creature's pose at `t`
/// and at `t + CYCLE_S` are the same (a recording loops seamlessly, and
/// checking one cycle checks every time).
pub const CYCLE_S: f64 = 4.0;

/// One body part or limb as a polyline of joint positions with a radius at
/// each joint: consecutive joints are joined by tapered capsules, so the
/// radius varies continuously along the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// Part name (`arm0`, `torso`, ...); bone `k` (1-based, proximal first)
    /// is named `<name>.<k>`. For a limb it is also the tip name.
    pub name: String,
    /// Joint positions, proximal first, creature frame, metres.
    pub joints: Vec<Point3>,
    /// Radius at each joint (same length as `joints`), metres.
    pub radii: Vec<f64>,
    /// Base colour of the part, 8-bit RGB.
    pub colour: [u8; 3],
    /// Limb index (into the tips), `None` for the body.
    pub limb: Option<usize>,
}

impl Chain {
    /// A chain through `joints` with `radii` (one per joint).
    pub fn new(
        name: &str,
        joints: Vec<Point3>,
        radii: Vec<f64>,
        colour: [u8; 3],
        limb: Option<usize>,
    ) -> Self {
        debug_assert_eq!(
            joints.len(),
            radii.len(),
            "chain {name}: one radius per joint"
        );
        Self {
            name: name.to_string(),
            joints,
            radii,
            colour,
            limb,
        }
    }

    /// The bones: one capsule per pair of consecutive joints.
    pub fn bones(&self) -> Vec<Bone> {
        (1..self.joints.len())
            .map(|k| Bone {
                name: format!("{}.{k}", self.name),
                capsule: Capsule::new(
                    self.joints[k - 1],
                    self.joints[k],
                    self.radii[k - 1],
                    self.radii[k],
                ),
                colour: self.colour,
                limb: self.limb,
            })
            .collect()
    }
}

/// A joint rotation in the local frame of the previous bone: yaw (radians)
/// about local z, then pitch (radians) raising the bone toward local +z.
pub fn bend(yaw: f64, pitch: f64) -> Rotation3<f64> {
    Rotation3::from_euler_angles(0.0, -pitch, yaw)
}

/// Forward kinematics: joint positions of a chain starting at `origin` with
/// base orientation `base` (local x = the direction of a bone with no
/// joint rotation). Each segment `(rotation, length)` first rotates the
/// running frame by its joint rotation, then advances `length` metres along
/// the new local x.
pub fn forward(
    origin: Point3,
    base: Rotation3<f64>,
    segments: &[(Rotation3<f64>, f64)],
) -> Vec<Point3> {
    let mut frame = base;
    let mut p = origin;
    let mut joints = vec![p];
    for (rotation, length) in segments {
        frame *= rotation;
        p += frame * Vector3::new(*length, 0.0, 0.0);
        joints.push(p);
    }
    joints
}

/// Two-bone inverse kinematics: the knee of a chain `root -> knee -> end`
/// with segment lengths `l1`, `l2` that reaches `target`, bending toward
/// `bend_toward` (any direction not parallel to `target - root`; its part
/// perpendicular to the chain picks the knee side). An unreachable target
/// is approached along the same line (the chain straightens or folds).
/// Returns `(knee, end)`; `end == target` when the target is reachable.
pub fn two_bone_ik(
    root: &Point3,
    target: &Point3,
    l1: f64,
    l2: f64,
    bend_toward: &Vector3,
) -> (Point3, Point3) {
    let to_target = target - root;
    let reach = to_target.norm();
    let u = if reach > 1e-12 {
        to_target / reach
    } else {
        Vector3::x()
    };
    let d = reach.clamp((l1 - l2).abs() + 1e-9, l1 + l2);
    // Distance of the knee's foot point along u, and its height above the line.
    let along = (d * d + l1 * l1 - l2 * l2) / (2.0 * d);
    let height = (l1 * l1 - along * along).max(0.0).sqrt();
    let side = bend_toward - u * bend_toward.dot(&u);
    let w = side
        .try_normalize(1e-12)
        .unwrap_or_else(|| perpendicular_pair(&u).0);
    (root + u * along + w * height, root + u * d)
}

/// The phase (radians, in `[0, 2 pi)`) at `t` seconds of a motion that
/// repeats `repeats` times per [`CYCLE_S`]: `2 pi repeats (t mod CYCLE_S) /
/// CYCLE_S`. Reducing `t` first keeps the phase exact for any time,
/// negative (frames before the subject appears) or large.
pub fn cycle_phase(t: f64, repeats: u32) -> f64 {
    (TAU * f64::from(repeats) * t.rem_euclid(CYCLE_S) / CYCLE_S).rem_euclid(TAU)
}

/// `sin(cycle_phase(t, repeats) + phase)`: a smooth wave in `[-1, 1]` of
/// period `CYCLE_S / repeats` seconds, `phase` in radians.
pub fn wave(t: f64, repeats: u32, phase: f64) -> f64 {
    (cycle_phase(t, repeats) + phase).sin()
}

/// Foot lift over a gait cycle: `max(0, sin phase)^2`, in `[0, 1]`, zero
/// through the stance half of the cycle and continuously differentiable.
pub fn lift(phase: f64) -> f64 {
    phase.sin().max(0.0).powi(2)
}

/// A smooth "dwell" wave in `[0, 1]` of period `CYCLE_S / repeats`
/// seconds: it rests near 1 for a fraction of each period that grows with
/// `bias` (`0`: half the period, up to `1`: always), near 0 for the rest,
/// and switches in smooth transitions whose steepness grows with
/// `sharpness` (a normalized `tanh(sharpness (sin + bias))`).
pub fn dwell(t: f64, repeats: u32, phase: f64, sharpness: f64, bias: f64) -> f64 {
    let lo = (sharpness * (bias - 1.0)).tanh();
    let hi = (sharpness * (bias + 1.0)).tanh();
    ((sharpness * (wave(t, repeats, phase) + bias)).tanh() - lo) / (hi - lo)
}

/// How legs walk in place: `steps` steps per [`CYCLE_S`], each foot
/// lifted by up to `step_height` metres over half of its step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gait {
    /// Steps per animation cycle (the gait period is `CYCLE_S / steps`).
    pub steps: u32,
    /// Highest lift of a foot above its rest height, metres.
    pub step_height: f64,
}

impl Gait {
    /// The foot centre at `t` seconds of a leg that rests at `rest` (the
    /// foot centre standing on the floor) and swings `half_stride` either
    /// side of it: `rest + half_stride cos p + z step_height lift(p)` at
    /// gait phase `p = cycle_phase(t, steps) + offset` (radians; legs half
    /// a step apart differ by `pi`). Creature frame, metres.
    pub fn foot(&self, rest: &Point3, half_stride: &Vector3, t: f64, offset: f64) -> Point3 {
        let phase = cycle_phase(t, self.steps) + offset;
        rest + half_stride * phase.cos() + Vector3::z() * (self.step_height * lift(phase))
    }
}

/// The joints `[hip, knee, foot]` of a two-segment leg (`thigh`, `shin`
/// metres) from `hip` reaching `foot` by [`two_bone_ik`], the knee bending
/// toward `knee_toward`; the last joint is `foot` when it is in reach.
pub fn leg_reaching(
    hip: Point3,
    foot: &Point3,
    thigh: f64,
    shin: f64,
    knee_toward: &Vector3,
) -> Vec<Point3> {
    let (knee, end) = two_bone_ik(&hip, foot, thigh, shin, knee_toward);
    vec![hip, knee, end]
}

/// Colour `index` of `count` distinct saturated, mid-bright hues (HSV with
/// saturation 0.75 and value 0.85, hues evenly spaced from `offset`
/// degrees): far from greys and from black, so parts stand out from a grey
/// cluttered background.
pub fn palette(index: usize, count: usize, offset: f64) -> [u8; 3] {
    let hue = (offset + 360.0 * index as f64 / count.max(1) as f64).rem_euclid(360.0);
    let (s, v) = (0.75, 0.85);
    let c = v * s;
    let h = hue / 60.0;
    let x = c * (1.0 - (h % 2.0 - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r, g, b].map(|k| ((k + m) * 255.0).round() as u8)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    #[test]
    fn forward_kinematics_composes_joint_rotations() {
        // Along +x 1 m, then pitch up a quarter turn: 1 m straight up.
        let joints = forward(
            Point3::origin(),
            Rotation3::identity(),
            &[
                (bend(0.0, 0.0), 1.0),
                (bend(0.0, FRAC_PI_2), 1.0),
                (bend(FRAC_PI_2, 0.0), 0.5),
            ],
        );
        assert!((joints[1] - Point3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((joints[2] - Point3::new(1.0, 0.0, 1.0)).norm() < 1e-12);
        // Yaw after pitching up turns about the bone's own local z (now
        // world -x), not about world z (now along the bone, where a yaw
        // would leave it pointing up): the last bone points along +y.
        assert!(((joints[3] - joints[2]).norm() - 0.5).abs() < 1e-12);
        assert!((joints[3] - Point3::new(1.0, 0.5, 1.0)).norm() < 1e-12);
        // A yaw of a quarter turn from +x points along +y.
        let side = forward(
            Point3::origin(),
            bend(FRAC_PI_2, 0.0),
            &[(bend(0.0, 0.0), 2.0)],
        );
        assert!((side[1] - Point3::new(0.0, 2.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn two_bone_ik_reaches_and_bends_the_right_way() {
        let root = Point3::new(0.0, 0.0, 1.0);
        let target = Point3::new(0.0, 0.0, 0.0);
        let (knee, end) = two_bone_ik(&root, &target, 0.6, 0.6, &Vector3::x());
        assert!((end - target).norm() < 1e-12);
        assert!(((knee - root).norm() - 0.6).abs() < 1e-12);
        assert!(((end - knee).norm() - 0.6).abs() < 1e-12);
        assert!(knee.x > 0.3, "the knee bends forward");
        // Out of reach: straightened toward the target.
        let (knee, end) = two_bone_ik(&root, &Point3::new(0.0, 0.0, -5.0), 0.6, 0.6, &Vector3::x());
        assert!((end - Point3::new(0.0, 0.0, -0.2)).norm() < 1e-6);
        assert!(knee.x.abs() < 1e-3);
    }

    #[test]
    fn dwell_and_lift_stay_in_the_unit_interval() {
        for i in 0..1000 {
            let t = i as f64 * 0.01;
            let d = dwell(t, 2, 0.3, 3.0, 0.3);
            assert!((0.0..=1.0).contains(&d));
            assert!((0.0..=1.0).contains(&lift(t)));
        }
        // Biased up, it rests near 1 more than half the time (one period).
        let period = CYCLE_S / 2.0;
        let samples = |keep: &dyn Fn(f64) -> bool| {
            (0..1000)
                .filter(|&i| keep(dwell(i as f64 * period / 1000.0, 2, 0.0, 4.0, 0.3)))
                .count()
        };
        let (high, low) = (samples(&|d| d > 0.9), samples(&|d| d < 0.1));
        assert!(high > 500 && low > 200, "{high} high, {low} low");
    }

    #[test]
    fn every_motion_repeats_a_whole_number_of_times_per_cycle() {
        for t in [-7.3, -0.01, 0.0, 0.37, 1.9, 3.999, 123.456] {
            for repeats in [1, 2, 3, 5] {
                let p = cycle_phase(t, repeats);
                assert!((0.0..TAU).contains(&p));
                assert!((wave(t, repeats, 0.4) - wave(t + CYCLE_S, repeats, 0.4)).abs() < 1e-9);
                assert!(
                    (wave(t, repeats, 0.4) - wave(t - 3.0 * CYCLE_S, repeats, 0.4)).abs() < 1e-9
                );
                let quarter = CYCLE_S / (4.0 * f64::from(repeats));
                assert!((wave(quarter, repeats, 0.0) - 1.0).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn a_walking_foot_swings_about_its_rest_and_lifts_half_the_step() {
        let gait = Gait {
            steps: 2,
            step_height: 0.05,
        };
        let rest = Point3::new(0.1, 0.2, 0.02);
        let stride = Vector3::new(0.04, 0.0, 0.0);
        // Phase 0: forward end of the stride, on the floor.
        assert!((gait.foot(&rest, &stride, 0.0, 0.0) - (rest + stride)).norm() < 1e-12);
        // A quarter step later: above the rest point, fully lifted.
        let top = gait.foot(&rest, &stride, CYCLE_S / 8.0, 0.0);
        assert!((top - (rest + Vector3::z() * 0.05)).norm() < 1e-12);
        // Half a step out of phase: the foot on the floor behind.
        let other = gait.foot(&rest, &stride, CYCLE_S / 8.0, PI);
        assert!((other - rest).norm() < 1e-12);
        let joints = leg_reaching(Point3::new(0.1, 0.2, 0.3), &rest, 0.15, 0.15, &Vector3::x());
        assert_eq!(joints.len(), 3);
        assert!((joints[2] - rest).norm() < 1e-12 && joints[1].x > rest.x);
    }

    #[test]
    fn palette_colours_are_saturated_and_distinct() {
        let colours: Vec<_> = (0..12).map(|i| palette(i, 12, 10.0)).collect();
        for (i, c) in colours.iter().enumerate() {
            let (max, min) = (*c.iter().max().unwrap(), *c.iter().min().unwrap());
            assert!(
                max >= 200 && max - min >= 120,
                "colour {i} {c:?} is too grey or dark"
            );
            for d in &colours[..i] {
                assert_ne!(c, d);
            }
        }
    }
}
