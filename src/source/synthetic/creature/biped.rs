//! The biped, about 70 cm tall: a torso (body), a head on a neck, two
//! two-segment legs walking in place, and two arms that alternately punch
//! out sideways (clearly protruding) and tuck down inside the torso, where
//! no silhouette can show them: the thesis' adult human, whose carvings
//! showed 4 of its 5 tips (thesis 3.3). The arms never tuck both at once,
//! so 4 or 5 tips are visible in every frame.

use super::kinematics::{Chain, Gait, bend, dwell, forward, leg_reaching, palette, wave};
use crate::geometry::{Point3, Vector3};
use std::f64::consts::{FRAC_PI_2, PI};

/// One line for `--help`.
pub(super) const DESCRIPTION: &str = "biped, ~70 cm tall: head, two walking legs, two arms that alternately punch out and tuck in (4-5 visible tips)";

/// Tip names: head, arms (left, right), legs (left, right); left is +y.
pub(super) const TIP_NAMES: [&str; 5] = ["head", "arm_l", "arm_r", "leg_l", "leg_r"];

/// Shoulder joints: half their separation and height, metres.
const SHOULDER_Y: f64 = 0.05;
const SHOULDER_Z: f64 = 0.545;
/// Upper arm and forearm lengths, metres.
const UPPER_ARM: f64 = 0.085;
const FOREARM: f64 = 0.085;
/// Arm radius at shoulder, elbow and fist, metres.
const ARM_RADII: [f64; 3] = [0.024, 0.021, 0.019];
/// Azimuth of a punch from +x (forward), radians, outward on each side.
const PUNCH_AZIMUTH: f64 = 0.7;
/// Elevation of a tucked (hanging) upper arm, radians (nearly straight down).
const TUCKED_ELEVATION: f64 = -1.47;
/// Punches of each arm per animation cycle (every 2 s); fraction bias and
/// sharpness of the dwell.
const PUNCHES: u32 = 2;
const PUNCH_BIAS: f64 = 0.35;
const PUNCH_SHARPNESS: f64 = 3.0;
/// Hip joints: half their separation and height; thigh and shin lengths.
const HIP_Y: f64 = 0.05;
const HIP_Z: f64 = 0.30;
const THIGH: f64 = 0.15;
const SHIN: f64 = 0.15;
/// Leg radius at hip, knee and foot, metres.
const LEG_RADII: [f64; 3] = [0.034, 0.027, 0.022];
/// The gait: three steps per animation cycle (1.33 s each), feet lifted
/// up to 6 cm; the foot's stride half-length, metres.
const GAIT: Gait = Gait {
    steps: 3,
    step_height: 0.06,
};
const STRIDE: f64 = 0.04;
/// Head turns (yaw) and nods (pitch) per animation cycle.
const HEAD_TURNS: u32 = 1;
const HEAD_NODS: u32 = 2;

/// How far arm `side` (+1 left, -1 right) is extended at `t`: 0 tucked,
/// 1 punched out. The right arm runs half a cycle behind the left.
fn extension(t: f64, side: f64) -> f64 {
    let phase = if side > 0.0 { 0.0 } else { PI };
    dwell(t, PUNCHES, phase, PUNCH_SHARPNESS, PUNCH_BIAS)
}

/// The biped's parts at `t` seconds: torso, head, arms, legs.
pub(super) fn chains(t: f64) -> Vec<Chain> {
    let colour = |i: usize| palette(i, 6, 45.0);
    let mut chains = vec![Chain::new(
        "torso",
        vec![Point3::new(0.0, 0.0, 0.34), Point3::new(0.0, 0.0, 0.50)],
        vec![0.085, 0.095],
        colour(0),
        None,
    )];
    let head = forward(
        Point3::new(0.0, 0.0, 0.575),
        bend(0.0, FRAC_PI_2),
        &[
            (
                bend(
                    0.15 * wave(t, HEAD_TURNS, 0.0),
                    0.12 * wave(t, HEAD_NODS, 0.4),
                ),
                0.035,
            ),
            (bend(0.0, 0.0), 0.045),
        ],
    );
    chains.push(Chain::new(
        "head",
        head,
        vec![0.028, 0.03, 0.055],
        colour(1),
        Some(0),
    ));
    for (k, side) in [(1, 1.0), (2, -1.0)] {
        let e = extension(t, side);
        let shoulder = Point3::new(0.0, side * SHOULDER_Y, SHOULDER_Z);
        let elevation = TUCKED_ELEVATION * (1.0 - e);
        // The elbow straightens as the arm punches; bent inward when tucked.
        let elbow = -(0.05 + 0.25 * (1.0 - e));
        let arm = forward(
            shoulder,
            bend(side * PUNCH_AZIMUTH, elevation),
            &[(bend(0.0, 0.0), UPPER_ARM), (bend(0.0, elbow), FOREARM)],
        );
        chains.push(Chain::new(
            TIP_NAMES[k],
            arm,
            ARM_RADII.to_vec(),
            colour(1 + k),
            Some(k),
        ));
    }
    for (k, side) in [(3, 1.0), (4, -1.0)] {
        let hip = Point3::new(0.0, side * HIP_Y, HIP_Z);
        let rest = Point3::new(0.0, hip.y, LEG_RADII[2]);
        let offset = if side > 0.0 { 0.0 } else { PI };
        let foot = GAIT.foot(&rest, &(Vector3::x() * STRIDE), t, offset);
        chains.push(Chain::new(
            TIP_NAMES[k],
            leg_reaching(hip, &foot, THIGH, SHIN, &Vector3::x()),
            LEG_RADII.to_vec(),
            colour(1 + k),
            Some(k),
        ));
    }
    chains
}
