//! The parts of a candidate drawn once its limbs are rooted: the legs'
//! foot targets, gaits and the body height that lets them reach the
//! floor, and the body's bulges.

use super::BulgeKind;
use super::draw::{Carriage, Draws, site_point};
use super::motion::{BulgeDesign, Design};
use crate::geometry::{Point3, Vector3};
use crate::source::synthetic::render::noise::Stream;
use std::f64::consts::PI;

/// Foot targets and gaits of the legs, and the body's height so they
/// reach the floor.
pub(super) fn place_legs(
    rng: &mut Stream,
    design: &mut Design,
    carriage: Carriage,
    knees_out: bool,
) {
    let frames = design.body_frames(0.0);
    let mut lift = f64::INFINITY;
    let mut plans = Vec::new();
    for (k, limb) in design.limbs.iter().enumerate() {
        if limb.leg.is_none() {
            continue;
        }
        // The hip at the current body height: the last joint before the
        // two inverse-kinematics segments.
        let joints = design.limb_joints(limb, &frames, 0.0, Some(1.0));
        let n = limb.lengths.len();
        let hip = joints[n - 2];
        let normal = frames[limb.segment].normal(limb.azimuth);
        let outward = Vector3::new(normal.x, normal.y, 0.0)
            .try_normalize(1e-6)
            .unwrap_or_else(|| Vector3::y() * limb.azimuth.sin().signum());
        let reach = limb.lengths[n - 2] + limb.lengths[n - 1];
        let spread = reach
            * if carriage == Carriage::Upright {
                rng.range(0.05, 0.2)
            } else {
                rng.range(0.25, 0.55)
            };
        // Neighbouring feet swing half a step apart: a stride short of
        // the room between their hips.
        let room = design
            .limbs
            .iter()
            .filter(|o| o.leg.is_some() && !std::ptr::eq(*o, limb))
            .map(|o| {
                let other = site_point(&frames, o.segment, o.s, o.azimuth);
                let here = site_point(&frames, limb.segment, limb.s, limb.azimuth);
                (other - here).norm() - o.radii[0] - limb.radii[0]
            })
            .fold(f64::INFINITY, f64::min);
        let stride = (reach * rng.range(0.08, 0.18)).min(0.25 * room.max(0.0));
        let foot_r = limb
            .end
            .as_ref()
            .map_or(*limb.radii.last().unwrap_or(&0.0), |e| e.radius);
        let drop = ((0.9 * reach).powi(2) - spread * spread - stride * stride)
            .max(0.0)
            .sqrt();
        lift = lift.min(drop + foot_r - hip.z);
        // Spider-like knees up and out, or mammal-like: front knees
        // forward, hind knees back (upright walkers: forward).
        let knee_toward = if knees_out && carriage != Carriage::Upright {
            outward + Vector3::z() * 0.8
        } else if carriage == Carriage::Upright || hip.x >= 0.0 {
            Vector3::x()
        } else {
            -Vector3::x()
        };
        let foot = Point3::new(hip.x, hip.y, 0.0) + outward * spread + Vector3::z() * foot_r;
        let step_height = reach * rng.range(0.06, 0.14);
        plans.push((k, foot, stride, step_height, knee_toward));
    }
    if plans.is_empty() {
        return;
    }
    design.body.origin.z += lift;
    for (k, foot, stride, step_height, knee_toward) in plans {
        if let Some(leg) = design.limbs[k].leg.as_mut() {
            // The feet stay on the floor; the hips rose by `lift`.
            leg.foot = foot;
            leg.half_stride = Vector3::x() * stride;
            leg.step_height = step_height;
            leg.knee_toward = knee_toward;
        }
    }
}

/// 0-3 bulges: humps on top, bellies below, a rump at the rear end, a
/// chest at the front, each 0.5-1.5 body radii in radius.
pub(super) fn draw_bulges(rng: &mut Stream, design: &Design) -> Vec<BulgeDesign> {
    let u = rng.unit();
    let count = if u < 0.4 {
        0
    } else if u < 0.75 {
        1
    } else if u < 0.95 {
        2
    } else {
        3
    };
    let segments = design.body.lengths.len();
    let frames = design.body_frames(0.0);
    let mut bulges: Vec<BulgeDesign> = Vec::new();
    for _ in 0..count {
        let mut kind = [
            BulgeKind::Hump,
            BulgeKind::Belly,
            BulgeKind::Rump,
            BulgeKind::Chest,
        ][rng.int(0, 3)];
        let taken = |k: BulgeKind| bulges.iter().any(|b| b.kind == k);
        if matches!(kind, BulgeKind::Rump | BulgeKind::Chest) && taken(kind) {
            kind = BulgeKind::Hump;
        }
        let radius = rng.range(0.5, 1.5);
        let (segment, s, azimuth, tilt) = match kind {
            BulgeKind::Hump => (
                rng.int(0, segments - 1),
                rng.range(0.2, 0.8),
                rng.range(-0.3, 0.3),
                0.0,
            ),
            BulgeKind::Belly => (
                rng.int(0, segments - 1),
                rng.range(0.2, 0.8),
                PI + rng.range(-0.3, 0.3),
                0.0,
            ),
            BulgeKind::Rump => (
                0,
                rng.range(0.0, 0.15),
                rng.range(-0.3, 0.3),
                -rng.range(0.9, 1.3),
            ),
            BulgeKind::Chest => (
                segments - 1,
                rng.range(0.7, 1.0),
                PI + rng.range(-0.3, 0.3),
                rng.range(0.4, 0.9),
            ),
        };
        let local = frames[segment].radius(s);
        // It stands out of the body by 35-70 % of its radius.
        let offset = (local - radius + rng.range(0.35, 0.7) * radius).max(0.0);
        let number = bulges.iter().filter(|b| b.kind == kind).count() + 1;
        bulges.push(BulgeDesign {
            kind,
            name: format!("{}.{number}", kind.name()),
            segment,
            s,
            azimuth,
            tilt,
            offset,
            radius,
            half_length: radius * rng.range(0.2, 0.6),
        });
    }
    bulges
}
