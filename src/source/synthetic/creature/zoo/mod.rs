//! The random creature zoo (DESIGN.md, "The synthetic stage"): a seeded,
//! deterministic generator of articulated creatures made of tapered
//! capsules, the yardstick for "any creature" beside the four hand-built
//! ones (`vocap synth --creature zoo:SEED`).
//!
//! A zoo creature has a body, a chain of 1-4 capsules carried level,
//! inclined or upright, that may bend and undulate, optionally with 0-3
//! bulges that are body and not limbs (humps, bellies, rumps, chests, of
//! radius 0.5-1.5 body radii); and 2-12 limbs attached along it in mirrored
//! pairs and singles: legs, arms, tails, necks (most ending in a head) and
//! antenna-like palps, of 1-3 segments, 3-15 of their own base radii long
//! outside the body, base radii 0.15-1 body radius, optionally ending in a
//! wider end part (head, fist, paw, club). It moves with whole repeats per
//! [`CYCLE_S`](super::CYCLE_S): legs walk in place, the body undulates,
//! limbs sway and some reach out and tuck flat along the body, and the
//! whole creature may turn on the spot. Its size (rest-pose diagonal) is
//! 10 cm to 2 m, drawn log-uniformly.
//!
//! Fairness as for the built-in creatures: a candidate is checked at every
//! 1/60 s of the cycle (every frame of a 30 or 60 fps recording) and
//! redrawn, deterministically, when limbs touch, come closer than two
//! default voxels outside the body, a limb's thinnest radius is under one
//! default voxel or under a pixel at 640x480 on the stage fitted to it
//! ([`StageConfig::fitted_to`](super::super::stage::StageConfig::fitted_to)),
//! a limb's outside length leaves 3-15 base radii, or a limb is tucked
//! (not visible) on more than half the cycle.
//!
//! Visibility (the truth's `visible`): a tip is visible when its limb
//! protrudes at least two of its own (base) radii beyond the body's
//! surface: the tip's body distance plus its end-cap radius (see
//! [`measure::tip_protrusion`](super::measure::tip_protrusion)) is at
//! least `2 r_base`. Bulges are body, never tips.
//!
//! - `draw`: one candidate design from a random stream.
//! - `motion`: the design and its pose at any time.

mod draw;
mod motion;
mod spec;

#[cfg(test)]
mod tests;

pub use spec::{BodySpec, BulgeSpec, LimbSpec, Posture};

use super::super::{CreaturePose, LimbTip};
use super::kinematics::CYCLE_S;
use super::measure;
use crate::geometry::{Aabb, Point3};
use crate::source::synthetic::render::noise::{Stream, stream_key};
use motion::Design;
use rayon::prelude::*;
use std::fmt;

/// One line for `--help`.
pub(super) const DESCRIPTION: &str = "a random creature drawn from SEED (zoo:SEED): 1-4 body segments with humps or bellies, 2-12 legs, arms, tails, necks with heads and palps, 10 cm to 2 m, on a stage fitted to it";

/// The label of the zoo's random streams (mixed with the seed).
const ZOO_STREAM: u64 = 0x200_C0DE;
/// Smallest and largest creature size (rest-pose diagonal), metres.
pub const SIZE_RANGE: (f64, f64) = (0.1, 2.0);
/// Limb counts drawn (inclusive).
pub const LIMB_RANGE: (usize, usize) = (2, 12);
/// Length of a limb outside the body, in its own base radii (inclusive).
pub const LENGTH_RANGE: (f64, f64) = (3.0, 15.0);
/// Limb base and end radii, in body radii (inclusive).
pub const RADIUS_RANGE: (f64, f64) = (0.15, 1.0);
/// Largest bulge radius, in body radii.
pub const MAX_BULGE: f64 = 1.5;
/// A tip is visible when its limb protrudes this many of its base radii.
pub const VISIBLE_RADII: f64 = 2.0;
/// Samples per second of the construction checks (fairness, visibility).
pub const CHECK_RATE: f64 = 60.0;
/// Samples per second of the floor and volume bounds (every frame of a
/// recording at any rate dividing 600: 60, 50, 30, 25, 24, 20, ...).
const BOUNDS_RATE: f64 = 600.0;
/// Smallest outside gap the construction check accepts, default voxels
/// (the rule's 2 and a margin for frames between the samples).
const GAP_VOXELS: f64 = 2.1;
/// Designs tried with the drawn limb count before it is lowered.
const PATIENCE: usize = 48;
/// Designs tried in all.
const MAX_ATTEMPTS: usize = 400;
/// Largest fraction of the cycle a limb may spend tucked (not visible).
const MAX_HIDDEN: f64 = 0.5;
/// A limb counts toward the expected Spine limb count when visible on at
/// least this fraction of the cycle.
pub const EXPECTED_VISIBLE: f64 = 0.25;

/// What kind of limb.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum LimbKind {
    /// Walks: reaches a foot target on the floor (2-3 segments).
    Leg,
    /// Sways, may reach out and tuck; may end in a fist.
    Arm,
    /// From the rear end, wagging; may end in a club.
    Tail,
    /// From the front end, bobbing; usually ends in a head.
    Neck,
    /// Thin antenna-like feeler near the front (1-2 segments).
    Palp,
}

impl LimbKind {
    /// Lowercase name (`leg`, ...), also the tip names' prefix.
    pub fn name(&self) -> &'static str {
        match self {
            LimbKind::Leg => "leg",
            LimbKind::Arm => "arm",
            LimbKind::Tail => "tail",
            LimbKind::Neck => "neck",
            LimbKind::Palp => "palp",
        }
    }
}

/// A wider part at a limb's end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EndPart {
    /// On a neck.
    Head,
    /// On an arm.
    Fist,
    /// On a leg, lying on the floor.
    Paw,
    /// On a tail or palp.
    Club,
}

impl EndPart {
    /// Lowercase name.
    pub fn name(&self) -> &'static str {
        match self {
            EndPart::Head => "head",
            EndPart::Fist => "fist",
            EndPart::Paw => "paw",
            EndPart::Club => "club",
        }
    }
}

/// A bulge of the body: never a limb, never a tip.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BulgeKind {
    /// On the back.
    Hump,
    /// Underneath.
    Belly,
    /// Rounding the rear end.
    Rump,
    /// Rounding the front, low.
    Chest,
}

impl BulgeKind {
    /// Lowercase name, also the bulge bones' part (`hump.1`).
    pub fn name(&self) -> &'static str {
        match self {
            BulgeKind::Hump => "hump",
            BulgeKind::Belly => "belly",
            BulgeKind::Rump => "rump",
            BulgeKind::Chest => "chest",
        }
    }
}

/// The kinds of motion a zoo creature performs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MotionKind {
    /// Legs walking in place.
    Gait,
    /// A yaw wave travelling along the body.
    Undulation,
    /// Limbs reaching out and tucking flat along the body.
    ReachAndTuck,
    /// Turning on the spot (back and forth, or all the way round).
    Turning,
    /// Non-leg limbs swaying, bobbing and wagging.
    Sway,
}

impl MotionKind {
    /// Lowercase name.
    pub fn name(&self) -> &'static str {
        match self {
            MotionKind::Gait => "gait",
            MotionKind::Undulation => "undulation",
            MotionKind::ReachAndTuck => "reach-and-tuck",
            MotionKind::Turning => "turning",
            MotionKind::Sway => "sway",
        }
    }
}

/// A drawn zoo creature: what it is made of (for reports and for
/// classifying failures) and, privately, the design that poses it. Lengths
/// in metres at scale 1 ([`super::Creature`] scales them).
#[derive(Debug, Clone, PartialEq)]
pub struct ZooSpec {
    /// The seed (`zoo:SEED`).
    pub seed: u64,
    /// The creature's size, the diagonal of its rest-pose box, metres.
    pub size: f64,
    /// The body.
    pub body: BodySpec,
    /// The limbs, in tip order.
    pub limbs: Vec<LimbSpec>,
    /// The motions it performs.
    pub motions: Vec<MotionKind>,
    /// Candidates redrawn before this one passed the checks.
    pub redraws: usize,
    /// Box holding every pose of the cycle, metres at scale 1.
    pub cycle_bounds: Aabb,
    design: Design,
}

impl ZooSpec {
    /// Draw the creature of `seed`: the same seed gives the same creature
    /// bit for bit. Candidates are drawn from streams keyed by the seed
    /// and the attempt, and redrawn until one passes every check (module
    /// documentation); the limb count, drawn first, is kept for the first
    /// 48 candidates and then lowered one at a time every 16 more.
    pub fn draw(seed: u64) -> ZooSpec {
        let mut head = Stream::new(stream_key(seed, &[ZOO_STREAM]));
        let wanted =
            LIMB_RANGE.0 + (head.next_u64() % (LIMB_RANGE.1 - LIMB_RANGE.0 + 1) as u64) as usize;
        let size = head.range(SIZE_RANGE.0.ln(), SIZE_RANGE.1.ln()).exp();
        let mut fallback = None;
        for attempt in 0..MAX_ATTEMPTS {
            let lowered = attempt.saturating_sub(PATIENCE) / 16;
            let count = wanted.saturating_sub(lowered).max(LIMB_RANGE.0);
            let mut rng = Stream::new(stream_key(seed, &[ZOO_STREAM, attempt as u64 + 1]));
            let Some(design) = draw::candidate(&mut rng, count) else {
                continue;
            };
            match spec::finish(seed, design, size, attempt) {
                Ok(spec) => return spec,
                Err(spec) => {
                    if fallback.is_none() {
                        fallback = spec;
                    }
                }
            }
        }
        // Not reached in practice (a two-limbed design passes within a few
        // tries); the first sized candidate keeps `draw` total.
        *fallback.expect("a zoo candidate that could be sized")
    }

    /// The limbs (the true limb count is `limbs().len()`).
    pub fn limbs(&self) -> &[LimbSpec] {
        &self.limbs
    }

    /// The tip names, in tip order.
    pub fn tip_names(&self) -> Vec<String> {
        self.limbs.iter().map(|l| l.name.clone()).collect()
    }

    /// The Spine limb count to expect: the limbs visible on at least a
    /// quarter of the cycle ([`EXPECTED_VISIBLE`]).
    pub fn expected_limb_count(&self) -> usize {
        self.limbs
            .iter()
            .filter(|l| l.visible_fraction >= EXPECTED_VISIBLE)
            .count()
    }

    /// The creature at `time_s` seconds enlarged `scale` times about its
    /// centre on the floor: bones (body and bulges first) and tips, each
    /// visible when it protrudes [`VISIBLE_RADII`] base radii beyond the
    /// body surface.
    pub fn pose(&self, time_s: f64, scale: f64) -> CreaturePose {
        pose_of(&self.design, &self.base_radii(), time_s, scale, None)
    }

    /// Each limb's base radius, metres at scale 1.
    fn base_radii(&self) -> Vec<f64> {
        self.limbs.iter().map(|l| l.base_radius).collect()
    }
}

/// The pose of `design` at `t`, enlarged `scale` times; `extension`
/// overrides every reach-and-tuck.
fn pose_of(
    design: &Design,
    base_radii: &[f64],
    t: f64,
    scale: f64,
    extension: Option<f64>,
) -> CreaturePose {
    let mut bones = design.bones(t, extension);
    for bone in &mut bones {
        let c = &mut bone.capsule;
        c.a = (c.a.coords * scale).into();
        c.b = (c.b.coords * scale).into();
        c.radius_a *= scale;
        c.radius_b *= scale;
    }
    let tips = design
        .limbs
        .iter()
        .enumerate()
        .map(|(k, limb)| {
            let (position, _) = measure::last_bone(&bones, k)
                .map(|b| (b.capsule.b, b.capsule.radius_b))
                .unwrap_or((Point3::origin(), 0.0));
            let protrusion = measure::tip_protrusion(&bones, k).unwrap_or(f64::NEG_INFINITY);
            LimbTip {
                name: limb.name.clone(),
                position,
                visible: protrusion >= VISIBLE_RADII * base_radii[k] * scale,
            }
        })
        .collect();
    CreaturePose { bones, tips }
}

/// Times of one cycle sampled at `rate` per second.
fn cycle_times(rate: f64) -> Vec<f64> {
    let count = (CYCLE_S * rate).round() as usize;
    (0..count).map(|i| i as f64 / rate).collect()
}

/// Whether every pose at `times` is fair: limbs never touch and keep
/// [`GAP_VOXELS`] default voxels apart outside the body.
fn fair_at(design: &Design, base_radii: &[f64], times: &[f64]) -> bool {
    times.par_iter().all(|&t| {
        let r = measure::fairness(&pose_of(design, base_radii, t, 1.0, None));
        let fair = r.limb_clearance > 0.0 && r.gap_voxels() >= GAP_VOXELS;
        if !fair {
            tracing::debug!(
                "zoo design unfair at {t:.3} s: {:?} {:.2} voxels apart, {:?} clear by {:.2}",
                r.closest,
                r.gap_voxels(),
                r.tightest,
                r.limb_clearance / r.voxel
            );
        }
        fair
    })
}

impl fmt::Display for ZooSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        spec::describe(self, f)
    }
}
