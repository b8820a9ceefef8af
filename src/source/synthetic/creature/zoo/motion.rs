//! A zoo creature's design and how it moves: the body chain posed by
//! forward kinematics with its joint frames (static bends plus a
//! travelling undulation wave), bulges riding on the body segments, limbs
//! rooted inside the body (forward kinematics with sway and reach-and-tuck,
//! or walking legs reaching foot targets by inverse kinematics), and the
//! whole creature turning on the spot. Every motion repeats a whole number
//! of times per [`CYCLE_S`](super::super::CYCLE_S), so the pose loops.
//!
//! Design units: the body radius is 1; [`Design::metres`] converts to
//! metres at scale 1. Frames: x forward, z up, floor at z = 0.

use super::super::super::Bone;
use super::super::kinematics::{bend, cycle_phase, dwell, forward, two_bone_ik, wave};
use super::{BulgeKind, EndPart, LimbKind};
use crate::geometry::{Capsule, Point3, Vector3};
use nalgebra::{Matrix3, Rotation3};

/// A joint rotation that repeats: `amplitude * wave(t, repeats, phase)`
/// added to a static angle (radians).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct Oscillation {
    /// Largest deviation, radians (0: still).
    pub amplitude: f64,
    /// Repeats per animation cycle.
    pub repeats: u32,
    /// Phase, radians.
    pub phase: f64,
}

impl Oscillation {
    /// The deviation at `t` seconds, radians.
    pub fn at(&self, t: f64) -> f64 {
        if self.amplitude == 0.0 || self.repeats == 0 {
            0.0
        } else {
            self.amplitude * wave(t, self.repeats, self.phase)
        }
    }
}

/// One joint of a chain: static yaw and pitch (see [`bend`]) plus their
/// oscillations.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct Joint {
    /// Static yaw, radians.
    pub yaw: f64,
    /// Static pitch, radians.
    pub pitch: f64,
    /// Yaw oscillation.
    pub sway_yaw: Oscillation,
    /// Pitch oscillation.
    pub sway_pitch: Oscillation,
}

impl Joint {
    /// `(yaw, pitch)` at `t` seconds.
    fn at(&self, t: f64) -> (f64, f64) {
        (
            self.yaw + self.sway_yaw.at(t),
            self.pitch + self.sway_pitch.at(t),
        )
    }
}

/// The body: a chain of 1-4 capsules from the rear joint forward.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct BodyDesign {
    /// Rear joint, design units (before centring).
    pub origin: Point3,
    /// Pitch of the whole body above the horizontal, radians (0 lying or
    /// standing level, pi/2 upright).
    pub posture: f64,
    /// Per segment: the joint rotation at its start (the first one is the
    /// heading's bend from the posture), and its length.
    pub joints: Vec<Joint>,
    /// Segment lengths.
    pub lengths: Vec<f64>,
    /// Radius at each joint (one more than segments).
    pub radii: Vec<f64>,
    /// Body undulation: a yaw wave travelling from head to tail, this
    /// oscillation at joint 1, each later joint `lag` radians behind.
    pub undulation: Option<(Oscillation, f64)>,
    /// Colour of the body and its bulges.
    pub colour: [u8; 3],
}

/// A bulge: a non-limb rounded part on a body segment.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct BulgeDesign {
    /// Which kind (hump, belly, rump, chest).
    pub kind: BulgeKind,
    /// Bone name, `<kind>.<k>`.
    pub name: String,
    /// Body segment it rides on, and the parameter along it (0 rear).
    pub segment: usize,
    /// Parameter along the segment, 0 rear, 1 front; may pass the ends.
    pub s: f64,
    /// Direction from the axis in the segment's cross-section: `azimuth`
    /// about the axis (0 the segment's up, pi/2 its left) and `tilt` toward
    /// the segment's forward axis (radians).
    pub azimuth: f64,
    /// Tilt toward the segment's axis, radians.
    pub tilt: f64,
    /// Distance of the centre from the axis.
    pub offset: f64,
    /// Radius.
    pub radius: f64,
    /// Half length of the capsule along the segment.
    pub half_length: f64,
}

/// The end part of a limb: one capsule beyond its last segment.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct EndDesign {
    /// What it is (head, fist, paw, club).
    pub part: EndPart,
    /// Its radius (at the tip; 0.85 of it where it joins the limb).
    pub radius: f64,
    /// Its length, centre to centre.
    pub length: f64,
    /// Its rotation from the limb's last segment.
    pub joint: Joint,
}

/// A walking leg: its foot target on the floor and its gait.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct LegDesign {
    /// Foot (ankle) centre at rest, before centring, design units.
    pub foot: Point3,
    /// Half stride along the body's heading.
    pub half_stride: Vector3,
    /// Highest lift of the foot.
    pub step_height: f64,
    /// Steps per cycle.
    pub steps: u32,
    /// Gait phase offset, radians.
    pub offset: f64,
    /// Direction the knee bends toward.
    pub knee_toward: Vector3,
}

/// Reach-and-tuck: the limb folds flat along the body (its first segment
/// tangent to the body, later ones folded back alongside) and reaches out
/// again.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct TuckDesign {
    /// Tucks per cycle.
    pub repeats: u32,
    /// Phase of the dwell (pi/2: fully out at t = 0).
    pub phase: f64,
    /// Dwell bias: the larger, the longer it stays out.
    pub bias: f64,
    /// +1 folds forward along the body, -1 backward.
    pub direction: f64,
}

/// Sharpness of the reach-and-tuck dwell (see [`dwell`]).
const TUCK_SHARPNESS: f64 = 3.0;
/// A folded joint turns back this far short of a full half turn, radians.
const FOLD_SLACK: f64 = 0.12;

/// One limb of the design.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct LimbDesign {
    /// Tip name (also the bone names' part).
    pub name: String,
    /// What kind of limb.
    pub kind: LimbKind,
    /// Body segment it is rooted in.
    pub segment: usize,
    /// Parameter along the segment.
    pub s: f64,
    /// Azimuth of the root about the segment axis (0 up, pi/2 left).
    pub azimuth: f64,
    /// Depth of the root below the body surface.
    pub depth: f64,
    /// Joint rotations, one per segment: the first turns the root frame
    /// (x = outward normal, z = the body axis) into the first segment.
    pub joints: Vec<Joint>,
    /// Segment lengths.
    pub lengths: Vec<f64>,
    /// Radius at each joint (one more than segments).
    pub radii: Vec<f64>,
    /// The wider end part, if any.
    pub end: Option<EndDesign>,
    /// Walking, for legs.
    pub leg: Option<LegDesign>,
    /// Reach-and-tuck, if this limb does it.
    pub tuck: Option<TuckDesign>,
    /// Colour.
    pub colour: [u8; 3],
}

/// Turning on the spot about the vertical through the creature's centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Turning {
    /// Full turns per cycle.
    Around(u32),
    /// Turning back and forth.
    BackAndForth(Oscillation),
}

/// The whole design of a zoo creature.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Design {
    /// The body chain.
    pub body: BodyDesign,
    /// Its bulges.
    pub bulges: Vec<BulgeDesign>,
    /// Its limbs, in tip order.
    pub limbs: Vec<LimbDesign>,
    /// Turning on the spot, if any.
    pub turning: Option<Turning>,
    /// Shift applied before turning (centres the rest pose over the
    /// origin) and after it (z: lifts the lowest point of the cycle onto
    /// the floor), design units.
    pub offset: Vector3,
    /// Metres per design unit at scale 1.
    pub metres: f64,
}

/// A body segment posed at one instant.
#[derive(Debug, Clone, Copy)]
pub(super) struct SegmentFrame {
    /// Its rear joint.
    pub start: Point3,
    /// Its frame: x along the segment (forward), z its up.
    pub frame: Rotation3<f64>,
    /// Its length.
    pub length: f64,
    /// Radii at its rear and front joints.
    pub radii: (f64, f64),
}

impl SegmentFrame {
    /// The axis point at parameter `s` (0 rear, 1 front).
    pub fn axis(&self, s: f64) -> Point3 {
        self.start + self.frame * Vector3::new(self.length * s, 0.0, 0.0)
    }

    /// The radius at parameter `s`, clamped to the segment.
    pub fn radius(&self, s: f64) -> f64 {
        let s = s.clamp(0.0, 1.0);
        self.radii.0 + (self.radii.1 - self.radii.0) * s
    }

    /// The outward unit normal at `azimuth` (0 up, pi/2 left).
    pub fn normal(&self, azimuth: f64) -> Vector3 {
        self.frame * Vector3::new(0.0, azimuth.sin(), azimuth.cos())
    }

    /// The unit axis direction (forward).
    pub fn forward(&self) -> Vector3 {
        self.frame * Vector3::x()
    }

    /// A frame at the surface point of `azimuth`: x the outward normal,
    /// z the body axis (so a pitch tilts a limb along the body), y
    /// completing it.
    pub fn root_frame(&self, azimuth: f64) -> Rotation3<f64> {
        let x = self.normal(azimuth);
        let z = self.forward();
        let y = z.cross(&x);
        Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]))
    }
}

impl Design {
    /// The body segments at `t` seconds, before centring and turning.
    pub fn body_frames(&self, t: f64) -> Vec<SegmentFrame> {
        let b = &self.body;
        let mut frame = bend(0.0, b.posture);
        let mut p = b.origin;
        let mut out = Vec::with_capacity(b.lengths.len());
        for (i, (joint, &length)) in b.joints.iter().zip(&b.lengths).enumerate() {
            let (mut yaw, pitch) = joint.at(t);
            if let (Some((wave_at, lag)), true) = (&b.undulation, i > 0) {
                let lagged = Oscillation {
                    phase: wave_at.phase - lag * (i - 1) as f64,
                    ..*wave_at
                };
                yaw += lagged.at(t);
            }
            frame *= bend(yaw, pitch);
            out.push(SegmentFrame {
                start: p,
                frame,
                length,
                radii: (b.radii[i], b.radii[i + 1]),
            });
            p += frame * Vector3::new(length, 0.0, 0.0);
        }
        out
    }

    /// The limb's extension at `t`: 1 reached out, 0 tucked.
    pub fn extension(limb: &LimbDesign, t: f64) -> f64 {
        match &limb.tuck {
            Some(tuck) => dwell(t, tuck.repeats, tuck.phase, TUCK_SHARPNESS, tuck.bias),
            None => 1.0,
        }
    }

    /// Joint positions of `limb` at `t` (root first, then one per
    /// segment), before centring and turning; `extension` overrides the
    /// reach-and-tuck (1: reached out).
    pub fn limb_joints(
        &self,
        limb: &LimbDesign,
        frames: &[SegmentFrame],
        t: f64,
        extension: Option<f64>,
    ) -> Vec<Point3> {
        let seg = &frames[limb.segment];
        let root = seg.axis(limb.s) + seg.normal(limb.azimuth) * (seg.radius(limb.s) - limb.depth);
        let base = seg.root_frame(limb.azimuth);
        if let Some(leg) = &limb.leg {
            let phase = cycle_phase(t, leg.steps) + leg.offset;
            let foot = leg.foot
                + leg.half_stride * phase.cos()
                + Vector3::z() * (leg.step_height * super::super::kinematics::lift(phase));
            let n = limb.lengths.len();
            // Segments before the last two are placed by forward kinematics.
            let fk: Vec<_> = (0..n - 2)
                .map(|j| {
                    let (yaw, pitch) = limb.joints[j].at(t);
                    (bend(yaw, pitch), limb.lengths[j])
                })
                .collect();
            let mut joints = forward(root, base, &fk);
            let hip = *joints.last().unwrap_or(&root);
            let (knee, ankle) = two_bone_ik(
                &hip,
                &foot,
                limb.lengths[n - 2],
                limb.lengths[n - 1],
                &leg.knee_toward,
            );
            joints.push(knee);
            joints.push(ankle);
            return joints;
        }
        let e = extension.unwrap_or_else(|| Self::extension(limb, t));
        let segments: Vec<_> = limb
            .joints
            .iter()
            .zip(&limb.lengths)
            .enumerate()
            .map(|(j, (joint, &length))| {
                let (yaw, pitch) = joint.at(t);
                let (tuck_yaw, tuck_pitch) = match &limb.tuck {
                    // Tangent to the body, toward the fold direction.
                    Some(tuck) if j == 0 => (0.0, tuck.direction * std::f64::consts::FRAC_PI_2),
                    // Folded back alongside, alternately.
                    Some(_) => {
                        let sign = if j % 2 == 1 { 1.0 } else { -1.0 };
                        (sign * (std::f64::consts::PI - FOLD_SLACK), 0.0)
                    }
                    None => (yaw, pitch),
                };
                let mix = |tucked: f64, out: f64| tucked + e * (out - tucked);
                (bend(mix(tuck_yaw, yaw), mix(tuck_pitch, pitch)), length)
            })
            .collect();
        forward(root, base, &segments)
    }

    /// The rotation and shift of the whole creature at `t`: centring,
    /// turning on the spot, lifting onto the floor.
    fn placement(&self, t: f64) -> impl Fn(Point3) -> Point3 {
        let yaw = match self.turning {
            Some(Turning::Around(turns)) => cycle_phase(t, turns),
            Some(Turning::BackAndForth(o)) => o.at(t),
            None => 0.0,
        };
        let turn = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
        let offset = self.offset;
        let metres = self.metres;
        move |p: Point3| {
            let centred = Point3::new(p.x + offset.x, p.y + offset.y, p.z);
            let turned = turn * centred;
            Point3::new(turned.x, turned.y, turned.z + offset.z) * metres
        }
    }

    /// Every bone at `t` seconds, metres at scale 1: body segments
    /// (`body.<k>`), bulges (`<kind>.<k>`), then each limb's segments and
    /// end part (`<tip>.<k>`). `extension` overrides every limb's
    /// reach-and-tuck (1: all reached out, the reference for lengths).
    pub fn bones(&self, t: f64, extension: Option<f64>) -> Vec<Bone> {
        let frames = self.body_frames(t);
        let place = self.placement(t);
        let m = self.metres;
        let bone = |name: String, a: Point3, b: Point3, ra: f64, rb: f64, colour, limb| Bone {
            name,
            capsule: Capsule::new(place(a), place(b), ra * m, rb * m),
            colour,
            limb,
        };
        let colour = self.body.colour;
        let mut bones = Vec::new();
        for (i, f) in frames.iter().enumerate() {
            bones.push(bone(
                format!("body.{}", i + 1),
                f.axis(0.0),
                f.axis(1.0),
                f.radii.0,
                f.radii.1,
                colour,
                None,
            ));
        }
        for bulge in &self.bulges {
            let f = &frames[bulge.segment];
            let n = f.normal(bulge.azimuth);
            let dir = (n * bulge.tilt.cos() + f.forward() * bulge.tilt.sin()).normalize();
            let centre = f.axis(bulge.s) + dir * bulge.offset;
            let along = f.forward() * bulge.half_length;
            bones.push(bone(
                bulge.name.clone(),
                centre - along,
                centre + along,
                bulge.radius,
                bulge.radius,
                colour,
                None,
            ));
        }
        for (k, limb) in self.limbs.iter().enumerate() {
            let joints = self.limb_joints(limb, &frames, t, extension);
            for j in 1..joints.len() {
                bones.push(bone(
                    format!("{}.{j}", limb.name),
                    joints[j - 1],
                    joints[j],
                    limb.radii[j - 1],
                    limb.radii[j],
                    limb.colour,
                    Some(k),
                ));
            }
            if let Some(end) = &limb.end {
                let n = joints.len();
                let last = joints[n - 1];
                let mut dir = joints[n - 1] - joints[n - 2];
                if end.part == EndPart::Paw {
                    // A paw lies flat on the floor, ahead of the ankle.
                    dir.z = 0.0;
                }
                let dir = dir.try_normalize(1e-12).unwrap_or_else(Vector3::x);
                let (yaw, pitch) = end.joint.at(t);
                // The end part turns from the last segment about the
                // vertical (yaw) and the horizontal across it (pitch).
                let side = dir
                    .cross(&Vector3::z())
                    .try_normalize(1e-9)
                    .unwrap_or_else(Vector3::y);
                let turned =
                    Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(side), -pitch)
                        * (Rotation3::from_axis_angle(&Vector3::z_axis(), yaw) * dir);
                let tip = last + turned * end.length;
                bones.push(bone(
                    format!("{}.{n}", limb.name),
                    last,
                    tip,
                    0.85 * end.radius,
                    end.radius,
                    limb.colour,
                    Some(k),
                ));
            }
        }
        bones
    }
}
