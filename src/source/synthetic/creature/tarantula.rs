//! The tarantula, about 12 cm across its legs at scale 1: a cephalothorax
//! (body); an abdomen that is a limb (a protruding rear segment, tip = its
//! end); eight three-segment legs, knees up, walking in place in the
//! alternating tetrapod gait of spiders (L1 R2 L3 R4 against R1 L2 R3 L4);
//! two short pedipalps. Eleven tips, the thesis' creature that permutation
//! matching could not handle (thesis 5). The legs are only 3-5 mm thick:
//! under a pixel at 640x480 on the built-in stage (about 6 mm per pixel at
//! its centre), where the carving loses the feet; at scale 3 they are 2-2.5
//! pixels wide, as in the thesis' footage.

use super::kinematics::{Chain, Gait, bend, forward, leg_reaching, palette, wave};
use crate::geometry::{Point3, Vector3};
use std::f64::consts::PI;

/// One line for `--help`.
pub(super) const DESCRIPTION: &str = "tarantula, ~12 cm leg span, legs ~5 mm thick: eight walking legs, two pedipalps, an abdomen (11 tips)";

/// Tip names: left legs front to back, right legs, pedipalps, abdomen.
pub(super) const TIP_NAMES: [&str; 11] = [
    "leg_l1", "leg_l2", "leg_l3", "leg_l4", "leg_r1", "leg_r2", "leg_r3", "leg_r4", "palp_l",
    "palp_r", "abdomen",
];

/// Height of the leg roots above the floor, metres.
const ROOT_HEIGHT: f64 = 0.012;
/// Leg `i` (front to back): azimuth from +x (radians, mirrored on the
/// right), x of its root beside the body axis, and the radial distance of
/// its foot from the body centre, metres.
const LEG_AZIMUTH: [f64; 4] = [0.65, 1.18, 1.82, 2.4];
const LEG_ROOT_X: [f64; 4] = [0.012, 0.0045, -0.003, -0.0095];
const FOOT_REACH: [f64; 4] = [0.062, 0.064, 0.062, 0.064];
/// Distance of the leg roots from the body axis, metres (inside the body).
const ROOT_Y: f64 = 0.0055;
/// Femur, tibia and tarsus lengths, metres.
const FEMUR: f64 = 0.03;
const TIBIA: f64 = 0.028;
const TARSUS: f64 = 0.016;
/// Elevation of the tarsus (pointing down to the floor), radians.
const TARSUS_ELEVATION: f64 = -1.2;
/// Leg radius at each joint, root first, metres: 5 mm thick at the knee,
/// narrower where the legs crowd together at the body.
const LEG_RADII: [f64; 4] = [0.002, 0.0025, 0.002, 0.0016];
/// The gait: four steps per animation cycle (1 s each), feet lifted up to
/// 12 mm; each foot swings this far either side of its rest azimuth
/// (radians, along the tangent of its circle about the body centre).
const GAIT: Gait = Gait {
    steps: 4,
    step_height: 0.012,
};
const SWING: f64 = 0.10;
/// Per animation cycle: pedipalp sways and dips, abdomen sways and lifts.
const PALP_SWAYS: u32 = 3;
const PALP_DIPS: u32 = 4;
const ABDOMEN_SWAYS: u32 = 1;
const ABDOMEN_LIFTS: u32 = 2;
/// Body centre (x) the feet are placed around, metres.
const CENTRE_X: f64 = 0.003;

/// The tarantula's parts at `t` seconds: cephalothorax, legs, palps, abdomen.
pub(super) fn chains(t: f64) -> Vec<Chain> {
    let colour = |i: usize| palette(i, 12, 15.0);
    let mut chains = vec![Chain::new(
        "cephalothorax",
        vec![
            Point3::new(-0.004, 0.0, ROOT_HEIGHT),
            Point3::new(0.010, 0.0, ROOT_HEIGHT),
        ],
        vec![0.0095, 0.0085],
        colour(0),
        None,
    )];
    for (k, name) in TIP_NAMES.iter().enumerate().take(8) {
        let (side, i) = if k < 4 { (1.0, k) } else { (-1.0, k - 4) };
        let azimuth = side * LEG_AZIMUTH[i];
        let root = Point3::new(LEG_ROOT_X[i], side * ROOT_Y, ROOT_HEIGHT);
        // Tetrapod gait: L1 R2 L3 R4 in phase, the other four opposite.
        let group = (i + usize::from(side < 0.0)) % 2;
        let (c, s) = (azimuth.cos(), azimuth.sin());
        let rest = Point3::new(
            CENTRE_X + FOOT_REACH[i] * c,
            FOOT_REACH[i] * s,
            LEG_RADII[3],
        );
        let half_stride = Vector3::new(-s, c, 0.0) * (side * SWING * FOOT_REACH[i]);
        let foot = GAIT.foot(&rest, &half_stride, t, PI * group as f64);
        // The tarsus points down to the floor along the leg's direction.
        let outward = Vector3::new(foot.x - CENTRE_X, foot.y, 0.0).normalize();
        let tarsus = outward * (TARSUS * TARSUS_ELEVATION.cos())
            + Vector3::z() * (TARSUS * TARSUS_ELEVATION.sin());
        let mut joints = leg_reaching(root, &(foot - tarsus), FEMUR, TIBIA, &Vector3::z());
        joints.push(joints[2] + tarsus);
        chains.push(Chain::new(
            name,
            joints,
            LEG_RADII.to_vec(),
            colour(1 + k),
            Some(k),
        ));
    }
    // Pedipalps: both sway to the same side (a constant angle apart) and
    // dip out of phase.
    for (k, side) in [(8, 1.0), (9, -1.0)] {
        let palp = forward(
            Point3::new(0.0165, side * 0.003, 0.011),
            bend(
                side * 0.25 + 0.08 * wave(t, PALP_SWAYS, 0.0),
                -0.2 + 0.12 * wave(t, PALP_DIPS, side * 0.8),
            ),
            &[(bend(0.0, 0.0), 0.009), (bend(0.0, -0.4), 0.007)],
        );
        chains.push(Chain::new(
            TIP_NAMES[k],
            palp,
            vec![0.0018, 0.0016, 0.0014],
            colour(1 + k),
            Some(k),
        ));
    }
    let abdomen = forward(
        Point3::new(-0.0155, 0.0, 0.014),
        bend(
            PI + 0.08 * wave(t, ABDOMEN_SWAYS, 0.0),
            -0.05 + 0.05 * wave(t, ABDOMEN_LIFTS, 1.0),
        ),
        &[(bend(0.0, 0.0), 0.011), (bend(0.0, 0.1), 0.016)],
    );
    chains.push(Chain::new(
        "abdomen",
        abdomen,
        vec![0.003, 0.0065, 0.0115],
        colour(11),
        Some(10),
    ));
    chains
}
