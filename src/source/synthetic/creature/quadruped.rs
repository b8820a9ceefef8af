//! The quadruped, camel-like: a torso with a hump on its back (body, not a
//! limb: the thesis' camel, chapter 5), four two-segment legs walking in
//! place in a pace (both legs of a side together, as camels walk), and a
//! neck and head that bob (one limb, tip = the head). About 50 cm long and
//! 60 cm tall at scale 1.

use super::kinematics::{Chain, Gait, bend, forward, leg_reaching, palette, wave};
use crate::geometry::{Point3, Vector3};
use std::f64::consts::PI;

/// One line for `--help`.
pub(super) const DESCRIPTION: &str = "camel-like quadruped, ~60 cm tall: four walking legs, neck and head, a hump that is not a limb (5 tips)";

/// Tip names: the head, then the legs (front left, front right, hind left,
/// hind right).
pub(super) const TIP_NAMES: [&str; 5] = ["head", "leg_fl", "leg_fr", "leg_hl", "leg_hr"];

/// Leg roots (hips and shoulders) inside the torso: x of front and hind,
/// half the track width, height; metres.
const FRONT_X: f64 = 0.03;
const HIND_X: f64 = -0.145;
const HALF_TRACK: f64 = 0.055;
const HIP_HEIGHT: f64 = 0.37;
/// Thigh and shin lengths, metres.
const THIGH: f64 = 0.18;
const SHIN: f64 = 0.18;
/// Leg radius at hip, knee and foot, metres.
const LEG_RADII: [f64; 3] = [0.03, 0.022, 0.018];
/// The gait: three steps per animation cycle (1.33 s each), feet lifted
/// up to 5 cm; the foot's stride half-length, metres.
const GAIT: Gait = Gait {
    steps: 3,
    step_height: 0.05,
};
const STRIDE: f64 = 0.05;
/// Sideways turns of the head per animation cycle.
const HEAD_TURNS: u32 = 1;

/// The quadruped's parts at `t` seconds: torso and hump, head, legs.
pub(super) fn chains(t: f64) -> Vec<Chain> {
    let colour = |i: usize| palette(i, 7, 0.0);
    let mut chains = vec![
        Chain::new(
            "torso",
            vec![
                Point3::new(-0.165, 0.0, 0.40),
                Point3::new(0.055, 0.0, 0.41),
            ],
            vec![0.085, 0.08],
            colour(0),
            None,
        ),
        Chain::new(
            "hump",
            vec![
                Point3::new(-0.095, 0.0, 0.485),
                Point3::new(-0.045, 0.0, 0.495),
            ],
            vec![0.055, 0.045],
            colour(1),
            None,
        ),
    ];
    // Neck rising forward from the chest, head pointing forward and down.
    let bob = wave(t, GAIT.steps, 0.5);
    let neck = forward(
        Point3::new(0.055, 0.0, 0.44),
        bend(0.0, 0.95 + 0.10 * bob),
        &[
            (bend(0.0, 0.0), 0.10),
            (bend(0.12 * wave(t, HEAD_TURNS, 0.0), 0.15), 0.09),
            (bend(0.0, -1.75 + 0.12 * wave(t, GAIT.steps, 1.5)), 0.085),
        ],
    );
    chains.push(Chain::new(
        "head",
        neck,
        vec![0.04, 0.032, 0.028, 0.03],
        colour(2),
        Some(0),
    ));
    // Legs: a pace, left legs together, right legs half a cycle later.
    for (k, name) in TIP_NAMES.iter().enumerate().skip(1) {
        let front = k <= 2;
        let side = if k % 2 == 1 { 1.0 } else { -1.0 };
        let hip = Point3::new(
            if front { FRONT_X } else { HIND_X },
            side * HALF_TRACK,
            HIP_HEIGHT,
        );
        let rest = Point3::new(hip.x, hip.y, LEG_RADII[2]);
        let offset = if side > 0.0 { 0.0 } else { PI };
        let foot = GAIT.foot(&rest, &(Vector3::x() * STRIDE), t, offset);
        // Front knees bend forward, hind knees backward.
        let knee_side = Vector3::x() * if front { 1.0 } else { -1.0 };
        chains.push(Chain::new(
            name,
            leg_reaching(hip, &foot, THIGH, SHIN, &knee_side),
            LEG_RADII.to_vec(),
            colour(2 + k),
            Some(k),
        ));
    }
    chains
}
