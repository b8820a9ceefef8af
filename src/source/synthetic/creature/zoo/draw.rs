//! Drawing one candidate design of a zoo creature from a random stream:
//! the body (posture, 1-4 segments, bends, undulation), its bulges, the
//! limbs (kinds mixed in mirrored pairs and singles, attached along the
//! body with their roots apart, their sizes, end parts, sway, tucks and
//! gaits) and turning. The candidate is checked and finished by the
//! caller ([`super::ZooSpec::draw`]), which redraws it when it breaks a
//! rule.

use super::super::kinematics::palette;
use super::motion::{
    BodyDesign, BulgeDesign, Design, EndDesign, Joint, LegDesign, LimbDesign, Oscillation,
    SegmentFrame, TuckDesign, Turning,
};
use super::{BulgeKind, EndPart, LimbKind};
use crate::geometry::{Point3, Vector3};
use crate::source::synthetic::render::noise::Stream;
use std::f64::consts::{FRAC_PI_2, PI};

/// Random draws used below.
trait Draws {
    /// Log-uniform in `[lo, hi)`.
    fn log_range(&mut self, lo: f64, hi: f64) -> f64;
    /// True with probability `p`.
    fn chance(&mut self, p: f64) -> bool;
    /// Uniform integer in `lo..=hi`.
    fn int(&mut self, lo: usize, hi: usize) -> usize;
    /// `+1` or `-1`, evenly.
    fn sign(&mut self) -> f64;
}

impl Draws for Stream {
    fn log_range(&mut self, lo: f64, hi: f64) -> f64 {
        self.range(lo.ln(), hi.ln()).exp()
    }

    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }

    fn int(&mut self, lo: usize, hi: usize) -> usize {
        lo + (self.next_u64() % (hi - lo + 1) as u64) as usize
    }

    fn sign(&mut self) -> f64 {
        if self.chance(0.5) { 1.0 } else { -1.0 }
    }
}

/// Which way the body is carried.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Carriage {
    Level,
    Inclined,
    Upright,
}

/// A sway of a few tenths of a radian, 1-3 times per cycle.
fn sway(rng: &mut Stream, lo: f64, hi: f64) -> Oscillation {
    Oscillation {
        amplitude: rng.range(lo, hi),
        repeats: rng.int(1, 3) as u32,
        phase: rng.range(0.0, 2.0 * PI),
    }
}

/// The body chain, its carriage and undulation.
fn draw_body(rng: &mut Stream, limb_count: usize) -> (BodyDesign, Carriage) {
    let u = rng.unit();
    let (carriage, posture) = if u < 0.65 {
        (Carriage::Level, rng.range(-0.08, 0.12))
    } else if u < 0.8 {
        (Carriage::Inclined, rng.range(0.3, 0.7))
    } else {
        (Carriage::Upright, FRAC_PI_2 - rng.range(0.0, 0.15))
    };
    let segments = rng.int(1, 4);
    // Many limbs need a longer body to root apart (centipedes, spiders).
    let crowd = 1.0 + 0.08 * limb_count.saturating_sub(6) as f64;
    let lengths: Vec<f64> = (0..segments)
        .map(|_| {
            crowd
                * if segments == 1 {
                    rng.range(2.0, 4.5)
                } else {
                    rng.range(0.9, 2.6)
                }
        })
        .collect();
    let mut radii: Vec<f64> = (0..=segments).map(|_| rng.range(0.65, 1.0)).collect();
    let widest = radii.iter().copied().fold(0.0, f64::max);
    radii.iter_mut().for_each(|r| *r /= widest);
    let bend_range = if carriage == Carriage::Upright {
        0.15
    } else {
        0.35
    };
    let joints = (0..segments)
        .map(|i| {
            if i == 0 {
                Joint::default()
            } else {
                Joint {
                    yaw: rng.range(-bend_range, bend_range),
                    pitch: rng.range(-0.6 * bend_range, 0.6 * bend_range),
                    ..Joint::default()
                }
            }
        })
        .collect();
    let undulation = (segments >= 2 && rng.chance(0.4)).then(|| {
        (
            Oscillation {
                amplitude: rng.range(0.12, 0.3),
                repeats: rng.int(1, 2) as u32,
                phase: 0.0,
            },
            rng.range(0.6, 1.4),
        )
    });
    let total: f64 = lengths.iter().sum();
    let body = BodyDesign {
        origin: Point3::new(-0.5 * total * posture.cos(), 0.0, 0.0),
        posture,
        joints,
        lengths,
        radii,
        undulation,
        colour: [0; 3],
    };
    (body, carriage)
}

/// The kinds of `count` limbs, mirrored pairs (`true`) and singles, in
/// drawing order.
fn draw_kinds(rng: &mut Stream, count: usize, carriage: Carriage) -> Vec<(LimbKind, bool)> {
    let mut kinds = Vec::new();
    let (mut left, mut leg_pairs, mut palp_pairs) = (count, 0, 0);
    let (mut neck, mut tail) = (false, false);
    let max_leg_pairs = if carriage == Carriage::Upright { 1 } else { 4 };
    while left > 0 {
        if left >= 2 && rng.chance(0.75) {
            let u = rng.unit();
            let kind = if u < 0.5 && leg_pairs < max_leg_pairs {
                leg_pairs += 1;
                LimbKind::Leg
            } else if u < 0.75 && palp_pairs < 1 {
                palp_pairs += 1;
                LimbKind::Palp
            } else {
                LimbKind::Arm
            };
            kinds.push((kind, true));
            left -= 2;
        } else {
            let u = rng.unit();
            let kind = if u < 0.35 && !neck {
                neck = true;
                LimbKind::Neck
            } else if u < 0.7 && !tail {
                tail = true;
                LimbKind::Tail
            } else if u < 0.85 {
                LimbKind::Palp
            } else {
                LimbKind::Arm
            };
            kinds.push((kind, false));
            left -= 1;
        }
    }
    kinds
}

/// Where a limb of `kind` roots: `(segment, s, azimuth)`; `azimuth` is on
/// the left (positive) for paired limbs.
fn draw_site(
    rng: &mut Stream,
    kind: LimbKind,
    paired: bool,
    segments: usize,
    carriage: Carriage,
) -> (usize, f64, f64) {
    let last = segments - 1;
    let any = rng.int(0, last);
    let side = if paired { 1.0 } else { rng.sign() };
    let upright = carriage == Carriage::Upright;
    match kind {
        LimbKind::Leg if upright => (0, rng.range(0.0, 0.15), side * rng.range(1.4, 1.9)),
        LimbKind::Leg => (any, rng.range(0.05, 0.95), side * rng.range(1.75, 2.4)),
        LimbKind::Arm if upright => (last, rng.range(0.6, 0.95), side * rng.range(1.3, 1.9)),
        LimbKind::Arm => (any, rng.range(0.1, 0.95), side * rng.range(0.9, 1.9)),
        LimbKind::Palp if upright => (last, rng.range(0.8, 1.0), PI - side * rng.range(0.3, 1.0)),
        LimbKind::Palp => (last, rng.range(0.75, 1.0), side * rng.range(0.3, 1.4)),
        LimbKind::Neck => (last, rng.range(0.85, 1.0), rng.range(-0.4, 0.4)),
        LimbKind::Tail => (0, rng.range(0.0, 0.15), rng.range(-0.5, 0.5)),
    }
}

/// The first joint (turning the root frame, x = outward normal, z = body
/// axis, into the first segment) and the later joints of a limb.
fn draw_joints(rng: &mut Stream, kind: LimbKind, segments: usize, upright: bool) -> Vec<Joint> {
    let first = match kind {
        LimbKind::Leg => Joint {
            yaw: rng.range(0.3, 0.9),
            pitch: rng.range(-0.4, 0.4),
            ..Joint::default()
        },
        LimbKind::Arm => Joint {
            yaw: rng.range(-0.3, 0.3),
            pitch: rng.range(-0.5, 0.6),
            sway_yaw: sway(rng, 0.1, 0.3),
            sway_pitch: sway(rng, 0.05, 0.25),
        },
        LimbKind::Palp => Joint {
            yaw: rng.range(-0.3, 0.3),
            pitch: rng.range(0.5, 1.1),
            sway_yaw: sway(rng, 0.1, 0.3),
            sway_pitch: sway(rng, 0.05, 0.2),
        },
        LimbKind::Neck => Joint {
            yaw: 0.0,
            pitch: if upright {
                rng.range(1.2, 1.5)
            } else {
                rng.range(0.4, 1.0)
            },
            sway_yaw: sway(rng, 0.05, 0.2),
            sway_pitch: sway(rng, 0.05, 0.15),
        },
        LimbKind::Tail => Joint {
            yaw: rng.range(-0.2, 0.2),
            pitch: -rng.range(0.9, 1.35),
            sway_yaw: sway(rng, 0.1, 0.35),
            sway_pitch: sway(rng, 0.05, 0.15),
        },
    };
    let mut joints = vec![first];
    for _ in 1..segments {
        let pitch = match kind {
            LimbKind::Neck => -rng.range(0.3, 0.8),
            LimbKind::Leg => 0.0,
            _ => rng.range(-0.6, 0.6),
        };
        joints.push(Joint {
            yaw: rng.range(-0.3, 0.3),
            pitch,
            sway_yaw: if kind == LimbKind::Leg {
                Oscillation::default()
            } else {
                sway(rng, 0.0, 0.2)
            },
            sway_pitch: if kind == LimbKind::Leg {
                Oscillation::default()
            } else {
                sway(rng, 0.0, 0.2)
            },
        });
    }
    joints
}

/// A limb's sizes: `(radii per joint, outside length, end part)`.
fn draw_sizes(
    rng: &mut Stream,
    kind: LimbKind,
    segments: usize,
) -> (Vec<f64>, f64, Option<EndDesign>) {
    let base = match kind {
        LimbKind::Palp => rng.range(0.15, 0.35),
        LimbKind::Leg => rng.log_range(0.2, 0.8),
        LimbKind::Neck => rng.range(0.35, 0.9),
        _ => rng.log_range(0.15, 1.0),
    };
    let ratio = match kind {
        LimbKind::Leg => rng.range(5.0, 14.5),
        _ => rng.log_range(3.3, 14.5),
    };
    let taper = rng.range(0.55, 1.0);
    let radii: Vec<f64> = (0..=segments)
        .map(|j| base * (1.0 - (1.0 - taper) * j as f64 / segments as f64))
        .collect();
    let end_radius = base * taper;
    let (part, p) = match kind {
        LimbKind::Neck => (EndPart::Head, 0.75),
        LimbKind::Arm => (EndPart::Fist, 0.3),
        LimbKind::Leg => (EndPart::Paw, 0.25),
        LimbKind::Palp | LimbKind::Tail => (EndPart::Club, 0.1),
    };
    let end = rng.chance(p).then(|| {
        let radius = (end_radius * rng.range(1.4, 2.4)).min(1.0);
        EndDesign {
            part,
            radius,
            length: radius * rng.range(1.0, 1.8),
            joint: Joint {
                yaw: 0.0,
                pitch: if part == EndPart::Head {
                    -rng.range(0.3, 0.9)
                } else {
                    0.0
                },
                ..Joint::default()
            },
        }
    });
    let end = end.filter(|e| e.radius > 1.2 * end_radius);
    (radii, ratio * base, end)
}

/// The segment lengths of a limb reaching `outside` beyond the body from
/// a root `depth` deep, with `end` at its tip.
fn split_length(
    rng: &mut Stream,
    segments: usize,
    outside: f64,
    depth: f64,
    end: &mut Option<EndDesign>,
) -> Vec<f64> {
    let end_reach = end.as_ref().map_or(0.0, |e| e.length + e.radius);
    if end_reach > 0.5 * outside {
        *end = None;
    }
    let end_reach = end.as_ref().map_or(0.0, |e| e.length + e.radius);
    let chain = outside - end_reach;
    let weights: Vec<f64> = (0..segments).map(|_| rng.range(0.7, 1.3)).collect();
    let sum: f64 = weights.iter().sum();
    let mut lengths: Vec<f64> = weights.iter().map(|w| chain * w / sum).collect();
    lengths[0] += depth;
    lengths
}

/// Whether a tucked limb (its segments folded back and forth along the
/// body from the root, `direction` +1 forward) stays within the room
/// along its body segment: `(room behind, room ahead)` of the root.
fn fold_fits(lengths: &[f64], end: &Option<EndDesign>, direction: f64, room: (f64, f64)) -> bool {
    let mut at = 0.0f64;
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    let mut heading = direction;
    for (j, l) in lengths.iter().enumerate() {
        if j > 0 {
            heading = -heading;
        }
        at += heading * l;
        lo = lo.min(at);
        hi = hi.max(at);
    }
    if let Some(e) = end {
        at += heading * (e.length + e.radius);
        lo = lo.min(at);
        hi = hi.max(at);
    }
    -lo <= room.0 && hi <= room.1
}

/// The surface point of a root site at rest.
fn site_point(frames: &[SegmentFrame], segment: usize, s: f64, azimuth: f64) -> Point3 {
    let f = &frames[segment];
    f.axis(s) + f.normal(azimuth) * f.radius(s)
}

/// One candidate design with `limb_count` limbs (design units, not yet
/// centred, lifted or sized), or `None` when its limbs could not be
/// rooted apart.
pub(super) fn candidate(rng: &mut Stream, limb_count: usize) -> Option<Design> {
    let (mut body, carriage) = draw_body(rng, limb_count);
    let upright = carriage == Carriage::Upright;
    let hue = rng.range(0.0, 360.0);
    let colour = |i: usize| palette(i, limb_count + 1, hue);
    body.colour = colour(0);
    let segments = body.lengths.len();
    let mut design = Design {
        body,
        bulges: Vec::new(),
        limbs: Vec::new(),
        turning: None,
        offset: Vector3::zeros(),
        metres: 1.0,
    };
    let frames = design.body_frames(0.0);
    let body_length: f64 = design.body.lengths.iter().sum();

    // Limbs: kinds, sizes and sites, each pair mirrored.
    let kinds = draw_kinds(rng, limb_count, carriage);
    let mut sites: Vec<(Point3, f64)> = Vec::new();
    let mut limbs: Vec<LimbDesign> = Vec::new();
    let mut longest = 0.0f64;
    let mut sized: Vec<(LimbKind, bool, usize, Vec<f64>, f64, Option<EndDesign>)> = Vec::new();
    for &(kind, paired) in &kinds {
        let segments_of = match kind {
            LimbKind::Leg => rng.int(2, 3),
            LimbKind::Palp => rng.int(1, 2),
            _ => rng.int(1, 3),
        };
        let (radii, outside, end) = draw_sizes(rng, kind, segments_of);
        longest = longest.max(outside);
        sized.push((kind, paired, segments_of, radii, outside, end));
    }
    // Crowded limbs are thinner: their roots (each about a square of its
    // diameter) may cover at most a quarter of the body's side surface.
    let side_area = 2.0 * PI * body_length + 4.0 * PI;
    let roots: f64 = sized.iter().map(|x| (2.0 * x.3[0]).powi(2)).sum();
    let thin = (0.25 * side_area / roots).sqrt().min(1.0);
    if thin < 1.0 {
        longest = 0.0;
        for x in &mut sized {
            let keep = (super::RADIUS_RANGE.0 / x.3[0]).min(1.0).max(thin);
            x.3.iter_mut().for_each(|r| *r *= keep);
            x.4 *= keep;
            if let Some(e) = x.5.as_mut() {
                e.radius *= keep;
                e.length *= keep;
            }
            longest = longest.max(x.4);
        }
    }
    // The rule's gap, estimated from the creature's span (its default
    // voxel is about span / 128), three of them between root surfaces.
    let gap = 3.0 * (body_length + 2.0 + 2.0 * longest) / 128.0;
    let gait_steps = rng.int(2, 4) as u32;
    let knees_out = rng.chance(0.6);
    let mut leg_pair = 0usize;
    for (kind, paired, segments_of, radii, outside, mut end) in sized {
        let r = radii[0];
        let mut site = None;
        for _ in 0..60 {
            let (segment, s, azimuth) = draw_site(rng, kind, paired, segments, carriage);
            let mirrored: Vec<f64> = if paired {
                vec![azimuth, -azimuth]
            } else {
                vec![azimuth]
            };
            let points: Vec<Point3> = mirrored
                .iter()
                .map(|&a| site_point(&frames, segment, s, a))
                .collect();
            let clear = |p: &Point3| sites.iter().all(|(q, rq)| (p - q).norm() >= r + rq + gap);
            let apart = points.len() < 2 || (points[0] - points[1]).norm() >= 2.0 * r + gap;
            if apart && points.iter().all(clear) {
                site = Some((segment, s, mirrored, points));
                break;
            }
        }
        let (segment, s, azimuths, points) = site?;
        sites.extend(points.iter().map(|p| (*p, r)));
        let f = &frames[segment];
        let local = f.radius(s);
        let may_tuck = kind != LimbKind::Leg && rng.chance(0.4);
        let widest = end.as_ref().map_or(r, |e| e.radius.max(r));
        let depth = if may_tuck {
            widest.min(0.85 * local)
        } else {
            (0.6 * r).min(0.7 * local)
        };
        let lengths = split_length(rng, segments_of, outside, depth, &mut end);
        let joints = draw_joints(rng, kind, segments_of, upright);
        let tuck = may_tuck
            .then(|| {
                let room = (
                    s * f.length + 0.5 * f.radii.0,
                    (1.0 - s) * f.length + 0.5 * f.radii.1,
                );
                let first = rng.sign();
                [first, -first]
                    .into_iter()
                    .find(|&d| fold_fits(&lengths, &end, d, room))
            })
            .flatten()
            .map(|direction| TuckDesign {
                repeats: rng.int(1, 2) as u32,
                phase: FRAC_PI_2 + rng.range(-0.6, 0.6),
                bias: rng.range(0.25, 0.5),
                direction,
            });
        for (m, &azimuth) in azimuths.iter().enumerate() {
            let mirror = if m == 0 { 1.0 } else { -1.0 };
            let mut joints = joints.clone();
            for j in &mut joints {
                j.yaw *= mirror;
                j.sway_yaw.amplitude *= mirror;
            }
            let mut tuck = tuck;
            if let (Some(t), 1) = (&mut tuck, m) {
                // The pair tucks in turn.
                t.phase += PI;
            }
            let leg = (kind == LimbKind::Leg).then(|| {
                let offset = PI * ((leg_pair % 2) as f64 + m as f64);
                (offset, azimuth)
            });
            limbs.push(LimbDesign {
                name: String::new(),
                kind,
                segment,
                s,
                azimuth,
                depth,
                joints,
                lengths: lengths.clone(),
                radii: radii.clone(),
                end: end.clone(),
                leg: leg.map(|(offset, _)| LegDesign {
                    foot: Point3::origin(),
                    half_stride: Vector3::zeros(),
                    step_height: 0.0,
                    steps: gait_steps,
                    offset,
                    knee_toward: Vector3::zeros(),
                }),
                tuck: if kind == LimbKind::Leg { None } else { tuck },
                colour: [0; 3],
            });
        }
        if kind == LimbKind::Leg {
            leg_pair += 1;
        }
    }
    name_limbs(&mut limbs);
    for (k, limb) in limbs.iter_mut().enumerate() {
        limb.colour = colour(k + 1);
    }
    design.limbs = limbs;
    place_legs(rng, &mut design, carriage, knees_out);
    design.bulges = draw_bulges(rng, &design);
    design.turning = rng.chance(0.3).then(|| {
        if rng.chance(0.3) {
            Turning::Around(1)
        } else {
            Turning::BackAndForth(Oscillation {
                amplitude: rng.range(0.3, 0.9),
                repeats: rng.int(1, 2) as u32,
                phase: 0.0,
            })
        }
    });
    Some(design)
}

/// Tip names: `<kind>_<side><n>` for limbs off the midline (`leg_l1`,
/// `arm_r2`, numbered front to back per kind and side), `<kind>_<n>` on it
/// (`neck_1`, `tail_1`).
fn name_limbs(limbs: &mut [LimbDesign]) {
    let mut counts = std::collections::HashMap::new();
    for limb in limbs.iter_mut() {
        let paired_kind = matches!(limb.kind, LimbKind::Leg | LimbKind::Arm | LimbKind::Palp);
        let side = if !paired_kind {
            ""
        } else if limb.azimuth.sin() >= 0.0 {
            "l"
        } else {
            "r"
        };
        let n = counts.entry((limb.kind, side)).or_insert(0);
        *n += 1;
        limb.name = format!("{}_{side}{n}", limb.kind.name());
    }
}

/// Foot targets and gaits of the legs, and the body's height so they
/// reach the floor.
fn place_legs(rng: &mut Stream, design: &mut Design, carriage: Carriage, knees_out: bool) {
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
fn draw_bulges(rng: &mut Stream, design: &Design) -> Vec<BulgeDesign> {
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
