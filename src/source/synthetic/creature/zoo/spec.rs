//! The public description of a drawn zoo creature, and finishing a
//! candidate design: centred over the origin, lifted onto the floor, its
//! thinnest limbs made fair for the stage fitted to it, sized in metres,
//! measured (outside lengths, visibility over the cycle, bulges) and
//! checked against the zoo's rules.

use super::motion::Design;
use super::{
    BOUNDS_RATE, BulgeKind, CHECK_RATE, EndPart, LENGTH_RANGE, LimbKind, MAX_HIDDEN, MotionKind,
    ZooSpec, cycle_times, fair_at, pose_of,
};
use crate::geometry::{Aabb, Point3, Vector3};
use crate::source::synthetic::Bone;
use crate::source::synthetic::creature::measure;
use crate::source::synthetic::stage::{StageConfig, centre_pixel_size};
use std::fmt;

/// How the body is carried.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Posture {
    /// Level (within about 10 degrees): quadrupeds, snakes, spiders.
    Level,
    /// Raised in front by 15-40 degrees.
    Inclined,
    /// Upright, like a biped.
    Upright,
}

impl Posture {
    /// Lowercase name.
    pub fn name(&self) -> &'static str {
        match self {
            Posture::Level => "level",
            Posture::Inclined => "inclined",
            Posture::Upright => "upright",
        }
    }
}

/// One bulge of the body (never a limb, never a tip).
#[derive(Debug, Clone, PartialEq)]
pub struct BulgeSpec {
    /// Its bone's name, `<kind>.<k>` (`hump.1`).
    pub name: String,
    /// What it is.
    pub kind: BulgeKind,
    /// Its radius, metres.
    pub radius: f64,
    /// Its radius in body radii (0.5 to 1.5).
    pub size: f64,
    /// How far it stands out of the body segments at rest, body radii.
    pub protrusion: f64,
}

/// The body of a zoo creature.
#[derive(Debug, Clone, PartialEq)]
pub struct BodySpec {
    /// Capsules in its chain (1-4).
    pub segments: usize,
    /// Its radius (the widest joint), metres: the unit of the limbs'
    /// radius ratios and of the bulges' sizes.
    pub radius: f64,
    /// Axis length of the chain, metres.
    pub length: f64,
    /// How it is carried.
    pub posture: Posture,
    /// Its bulges.
    pub bulges: Vec<BulgeSpec>,
}

/// One limb of a zoo creature.
#[derive(Debug, Clone, PartialEq)]
pub struct LimbSpec {
    /// Its tip's name (`leg_l1`, `neck_1`, ...); its bones are
    /// `<name>.<k>`, proximal first.
    pub name: String,
    /// What kind of limb.
    pub kind: LimbKind,
    /// Segments (1-3), the end part not counted.
    pub segments: usize,
    /// Radius where it leaves the body, metres.
    pub base_radius: f64,
    /// Radius at the end of its last segment, metres.
    pub end_radius: f64,
    /// Base radius over the body radius (0.15 to 1).
    pub radius_ratio: f64,
    /// Length outside the body, fully reached out at rest: axis length
    /// from where it leaves the body to the tip, plus the tip's radius,
    /// metres.
    pub length: f64,
    /// The same in its own base radii (3 to 15).
    pub length_radii: f64,
    /// The wider end part, if any.
    pub end_part: Option<EndPart>,
    /// The end part's radius, metres.
    pub end_part_radius: Option<f64>,
    /// Whether it reaches out and tucks.
    pub tucks: bool,
    /// Fraction of the cycle its tip is visible (sampled at 60 Hz).
    pub visible_fraction: f64,
}

/// Finish a candidate: `Ok` when it passes every rule, `Err(Some)` when it
/// could be sized but breaks a rule (kept as a last resort), `Err(None)`
/// when its limbs cannot be made thick enough.
pub(super) fn finish(
    seed: u64,
    mut design: Design,
    size: f64,
    attempt: usize,
) -> Result<ZooSpec, Option<Box<ZooSpec>>> {
    // A first look at 16 instants (fairness does not depend on where the
    // creature stands or on its size) rejects most unfair designs cheaply.
    let early: Vec<f64> = cycle_times(4.0);
    if !fair_at(&design, &vec![0.0; design.limbs.len()], &early) {
        return Err(None);
    }
    place(&mut design, ESTIMATE_RATE);
    // The thinnest limb: at least a default voxel and a pixel (at 640x480
    // on the stage fitted to it) in radius, i.e. two across.
    let bounds = cycle_bounds(&design, ESTIMATE_RATE);
    let fitted = StageConfig::default().fitted_to_bounds(&bounds);
    let pixel = centre_pixel_size(&fitted).map_err(|_| None)?;
    let size_max = bounds.size().iter().copied().fold(0.0, f64::max);
    let thinnest = 1.05 * pixel.max(size_max / measure::DEFAULT_GRID as f64);
    for limb in &mut design.limbs {
        for r in &mut limb.radii {
            *r = r.max(thinnest);
        }
        if limb.radii[0] > super::RADIUS_RANGE.1 {
            return Err(None);
        }
    }
    place(&mut design, BOUNDS_RATE);
    let rest = measure::pose_bounds(&pose_of(
        &design,
        &vec![0.0; design.limbs.len()],
        0.0,
        1.0,
        None,
    ));
    design.metres = size / rest.diagonal();
    let spec = describe_design(seed, design, attempt);
    let lengths_ok = spec
        .limbs
        .iter()
        .all(|l| (LENGTH_RANGE.0..=LENGTH_RANGE.1).contains(&l.length_radii));
    let shown_ok = spec
        .limbs
        .iter()
        .all(|l| l.visible_fraction >= 1.0 - MAX_HIDDEN);
    let limbs_ok = lengths_ok && shown_ok;
    let radii = spec.base_radii();
    if limbs_ok && fair_at(&spec.design, &radii, &cycle_times(CHECK_RATE)) {
        Ok(spec)
    } else {
        Err(Some(Box::new(spec)))
    }
}

/// Samples per second of the first, estimated placement (before the
/// thinnest limbs are thickened).
const ESTIMATE_RATE: f64 = 60.0;

/// Centre the rest pose over the origin and lift the cycle's lowest point
/// (sampled `rate` times a second) onto the floor (design units).
fn place(design: &mut Design, rate: f64) {
    design.offset = Vector3::zeros();
    let m = design.metres;
    let rest = bounds_of(&design.bones(0.0, None));
    let centre = rest.centre();
    design.offset.x = -centre.x / m;
    design.offset.y = -centre.y / m;
    let lowest = cycle_bounds(design, rate).min[2];
    // Lifted by a nanometre-scale margin: the pose recomputed from the
    // offset must not round to just below the floor.
    design.offset.z = -lowest / m + FLOOR_MARGIN;
}

/// [`place`]'s lift above the floor, design units.
const FLOOR_MARGIN: f64 = 1e-9;

/// The box of `bones`.
fn bounds_of(bones: &[Bone]) -> Aabb {
    let mut b = Aabb::empty();
    for bone in bones {
        let c = bone.capsule.bounding_box();
        b.grow(&Point3::from(c.min));
        b.grow(&Point3::from(c.max));
    }
    b
}

/// The box of every pose of the cycle, sampled `rate` times a second.
fn cycle_bounds(design: &Design, rate: f64) -> Aabb {
    let mut b = Aabb::empty();
    for t in cycle_times(rate) {
        let one = bounds_of(&design.bones(t, None));
        b.grow(&Point3::from(one.min));
        b.grow(&Point3::from(one.max));
    }
    b
}

/// A limb's length outside the body in the reached-out rest pose: from
/// the last point of its axis inside the body to the tip, plus the tip's
/// radius.
fn outside_length(bones: &[Bone], limb: usize, step: f64) -> f64 {
    let axis: Vec<&Bone> = bones.iter().filter(|b| b.limb == Some(limb)).collect();
    let mut outside = 0.0;
    for bone in &axis {
        let c = &bone.capsule;
        let n = (c.length() / step).ceil().max(1.0) as usize;
        for i in 0..n {
            let a = c.axis_point(i as f64 / n as f64);
            let b = c.axis_point((i + 1) as f64 / n as f64);
            if measure::body_distance(bones, &b) <= 0.0 {
                outside = 0.0;
            } else {
                outside += (b - a).norm();
            }
        }
    }
    outside + axis.last().map_or(0.0, |b| b.capsule.radius_b)
}

/// How far the bulge bone `bulge` stands out of the body segments
/// (`body.<k>`), sampled over its surface.
fn bulge_protrusion(bones: &[Bone], bulge: &Bone, spacing: f64) -> f64 {
    let segments: Vec<&Bone> = bones
        .iter()
        .filter(|b| b.name.starts_with("body."))
        .collect();
    bulge
        .capsule
        .surface_samples(spacing)
        .iter()
        .map(|p| {
            segments
                .iter()
                .map(|b| b.capsule.sdf(p))
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max)
}

/// The public description of a finished design.
fn describe_design(seed: u64, design: Design, attempt: usize) -> ZooSpec {
    let m = design.metres;
    let unit_radii = vec![0.0; design.limbs.len()];
    let reference = pose_of(&design, &unit_radii, 0.0, 1.0, Some(1.0)).bones;
    let rest = pose_of(&design, &unit_radii, 0.0, 1.0, None);
    let size = measure::pose_bounds(&rest).diagonal();
    let body_radius = m; // the widest body joint is one design unit
    let mut limbs: Vec<LimbSpec> = design
        .limbs
        .iter()
        .enumerate()
        .map(|(k, limb)| {
            let base = limb.radii[0] * m;
            let length = outside_length(&reference, k, base / 8.0);
            LimbSpec {
                name: limb.name.clone(),
                kind: limb.kind,
                segments: limb.lengths.len(),
                base_radius: base,
                end_radius: limb.radii.last().copied().unwrap_or(0.0) * m,
                radius_ratio: limb.radii[0],
                length,
                length_radii: length / base,
                end_part: limb.end.as_ref().map(|e| e.part),
                end_part_radius: limb.end.as_ref().map(|e| e.radius * m),
                tucks: limb.tuck.is_some(),
                visible_fraction: 0.0,
            }
        })
        .collect();
    let radii: Vec<f64> = limbs.iter().map(|l| l.base_radius).collect();
    let times = cycle_times(CHECK_RATE);
    for t in &times {
        let pose = pose_of(&design, &radii, *t, 1.0, None);
        for (limb, tip) in limbs.iter_mut().zip(&pose.tips) {
            if tip.visible {
                limb.visible_fraction += 1.0 / times.len() as f64;
            }
        }
    }
    let bulges = design
        .bulges
        .iter()
        .map(|b| {
            let bone = rest.bones.iter().find(|x| x.name == b.name);
            BulgeSpec {
                name: b.name.clone(),
                kind: b.kind,
                radius: b.radius * m,
                size: b.radius,
                protrusion: bone.map_or(0.0, |x| bulge_protrusion(&rest.bones, x, 0.1 * m) / m),
            }
        })
        .collect();
    let posture = if design.body.posture < 0.2 {
        Posture::Level
    } else if design.body.posture < 1.2 {
        Posture::Inclined
    } else {
        Posture::Upright
    };
    let mut motions = Vec::new();
    let legs = design.limbs.iter().any(|l| l.kind == LimbKind::Leg);
    let sways = design.limbs.iter().any(|l| {
        l.kind != LimbKind::Leg
            && l.joints
                .iter()
                .any(|j| j.sway_yaw.amplitude != 0.0 || j.sway_pitch.amplitude != 0.0)
    });
    for (on, kind) in [
        (legs, MotionKind::Gait),
        (design.body.undulation.is_some(), MotionKind::Undulation),
        (
            design.limbs.iter().any(|l| l.tuck.is_some()),
            MotionKind::ReachAndTuck,
        ),
        (design.turning.is_some(), MotionKind::Turning),
        (sways, MotionKind::Sway),
    ] {
        if on {
            motions.push(kind);
        }
    }
    let cycle_bounds = cycle_bounds(&design, BOUNDS_RATE);
    ZooSpec {
        seed,
        size,
        body: BodySpec {
            segments: design.body.lengths.len(),
            radius: body_radius,
            length: design.body.lengths.iter().sum::<f64>() * m,
            posture,
            bulges,
        },
        limbs,
        motions,
        redraws: attempt,
        cycle_bounds,
        design,
    }
}

/// Centimetres with one decimal, or millimetres under a centimetre.
fn length(m: f64) -> String {
    if m < 0.01 {
        format!("{:.1} mm", m * 1000.0)
    } else {
        format!("{:.1} cm", m * 100.0)
    }
}

/// The text `vocap synth` prints about a zoo creature.
pub(super) fn describe(spec: &ZooSpec, f: &mut fmt::Formatter<'_>) -> fmt::Result {
    let b = &spec.body;
    writeln!(
        f,
        "zoo:{}: {} across (rest-pose diagonal), {} limbs, {} expected in the Spine (visible on >= 1/4 of the cycle){}",
        spec.seed,
        length(spec.size),
        spec.limbs.len(),
        spec.expected_limb_count(),
        if spec.redraws > 0 {
            format!("; {} unfair designs redrawn", spec.redraws)
        } else {
            String::new()
        }
    )?;
    let bulges: Vec<String> = b
        .bulges
        .iter()
        .map(|x| {
            format!(
                "{} ({:.2} body radii, stands out {:.2})",
                x.name, x.size, x.protrusion
            )
        })
        .collect();
    writeln!(
        f,
        "  body     {} segment{}, radius {}, length {}, {}; bulges: {}",
        b.segments,
        if b.segments == 1 { "" } else { "s" },
        length(b.radius),
        length(b.length),
        b.posture.name(),
        if bulges.is_empty() {
            "none".to_string()
        } else {
            bulges.join(", ")
        }
    )?;
    let motions: Vec<&str> = spec.motions.iter().map(|m| m.name()).collect();
    writeln!(f, "  motions  {}", motions.join(", "))?;
    writeln!(
        f,
        "  {:<9} {:<5} {:>4} {:>9} {:>7} {:>6} {:>9} {:>9}  {:<15} {:<5} {:>7}",
        "limb",
        "kind",
        "segs",
        "length",
        "radii",
        "r/body",
        "base r",
        "end r",
        "end part",
        "tucks",
        "visible"
    )?;
    for (k, l) in spec.limbs.iter().enumerate() {
        let end = match (l.end_part, l.end_part_radius) {
            (Some(p), Some(r)) => format!("{} r {}", p.name(), length(r)),
            _ => "-".to_string(),
        };
        write!(
            f,
            "  {:<9} {:<5} {:>4} {:>9} {:>7.1} {:>6.2} {:>9} {:>9}  {:<15} {:<5} {:>6.0}%",
            l.name,
            l.kind.name(),
            l.segments,
            length(l.length),
            l.length_radii,
            l.radius_ratio,
            length(l.base_radius),
            length(l.end_radius),
            end,
            if l.tucks { "yes" } else { "no" },
            100.0 * l.visible_fraction
        )?;
        if k + 1 < spec.limbs.len() {
            writeln!(f)?;
        }
    }
    Ok(())
}
