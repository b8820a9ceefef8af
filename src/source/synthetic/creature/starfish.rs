//! The starfish: a central disc (a dome inside a pentagonal rim, all body)
//! and five tapering four-segment arms that curl upward and wave sideways,
//! each out of phase with its neighbours. About 45 cm across at scale 1.

use super::kinematics::{Chain, bend, cycle_phase, forward, palette, wave};
use crate::geometry::Point3;
use std::f64::consts::TAU;

/// One line for `--help`.
pub(super) const DESCRIPTION: &str =
    "five-armed starfish, ~45 cm across, arms curling and waving out of phase (5 tips)";

/// Tip names: arm `k` points at azimuth `72 k` degrees at rest.
pub(super) const TIP_NAMES: [&str; 5] = ["arm0", "arm1", "arm2", "arm3", "arm4"];

/// Height of the arm roots and of the rim's axis above the floor, metres.
const ARM_HEIGHT: f64 = 0.032;
/// Distance of the arm roots from the centre (inside the dome), metres.
const ARM_ROOT: f64 = 0.05;
/// Arm segment lengths, root first, metres.
const SEGMENTS: [f64; 4] = [0.042, 0.045, 0.04, 0.035];
/// Arm radius at each joint, root first, metres (tapering to the tip).
const ARM_RADII: [f64; 5] = [0.027, 0.024, 0.02, 0.015, 0.010];
/// Upward curl of each joint at full curl, radians.
const CURL: [f64; 4] = [0.10, 0.35, 0.45, 0.5];
/// Sideways wave amplitude at the root and at the other joints, radians.
const WAVE_ROOT: f64 = 0.22;
const WAVE_JOINT: f64 = 0.08;
/// Curls and sideways waves per animation cycle (periods 2 s and 1.33 s).
const CURLS: u32 = 2;
const WAVES: u32 = 3;
/// Radius of the rim's vertices from the centre, and the rim's radius.
const RIM_VERTEX: f64 = 0.07;
const RIM_RADIUS: f64 = 0.032;

/// The starfish's parts at `t` seconds: dome and rim (body), then the arms.
pub(super) fn chains(t: f64) -> Vec<Chain> {
    let body_colour = palette(0, 6, 20.0);
    let azimuth = |k: usize| TAU * k as f64 / 5.0;
    let rim: Vec<Point3> = (0..=5)
        .map(|k| {
            let a = azimuth(k % 5);
            Point3::new(RIM_VERTEX * a.cos(), RIM_VERTEX * a.sin(), ARM_HEIGHT)
        })
        .collect();
    let mut chains = vec![
        Chain::new(
            "dome",
            vec![Point3::new(0.0, 0.0, 0.05), Point3::new(0.0, 0.0, 0.056)],
            vec![0.05, 0.046],
            body_colour,
            None,
        ),
        Chain::new("disc", rim, vec![RIM_RADIUS; 6], body_colour, None),
    ];
    for (k, name) in TIP_NAMES.iter().enumerate() {
        let phase = azimuth(k);
        let curl = 0.5 - 0.5 * (cycle_phase(t, CURLS) + phase).cos();
        let sway = wave(t, WAVES, phase + 0.7);
        let a = azimuth(k);
        let root = Point3::new(ARM_ROOT * a.cos(), ARM_ROOT * a.sin(), ARM_HEIGHT);
        let segments: Vec<_> = (0..4)
            .map(|j| {
                let yaw = if j == 0 { WAVE_ROOT } else { WAVE_JOINT } * sway;
                (bend(yaw, CURL[j] * curl), SEGMENTS[j])
            })
            .collect();
        let joints = forward(root, bend(a, -0.04), &segments);
        chains.push(Chain::new(
            name,
            joints,
            ARM_RADII.to_vec(),
            palette(k + 1, 6, 20.0),
            Some(k),
        ));
    }
    chains
}
