//! The synthetic creatures (DESIGN.md, "The synthetic stage"): kinematic
//! trees of tapered capsules animated by smooth periodic functions of
//! time, with exact ground truth (bone axes, radii, named limb tips).
//! Every animation loops with the common cycle [`CYCLE_S`] (4 s): each
//! motion repeats a whole number of times per cycle.
//!
//! Four creatures echo the thesis' subjects (chapter 5): a starfish, a
//! camel-like quadruped with a hump that is body and not a limb, a biped
//! whose arms tuck into the torso (the thesis' adult human showed 4 of 5
//! tips), and an 11-limbed tarantula with legs under a pixel thick at
//! 640x480 on the built-in stage (a few pixels at scale 3).
//!
//! Coordinates: world frame, metres, z up, floor at z = 0; every creature
//! stands or lies on the floor centred on the origin, facing +x, inside the
//! capture volume `[-0.375, 0.375]^2 x [0, 0.75]` at scale 1.
//!
//! - `kinematics`: joint chains (forward and two-bone inverse kinematics)
//!   to capsules, and the animation functions, shared by all creatures.
//! - `measure`: the default voxel, body distance, tip protrusion and the
//!   fairness figures (gaps between limbs).
//! - `starfish`, `quadruped`, `biped`, `tarantula`: one creature each.
//! - `zoo`: the seeded random creature zoo (`zoo:SEED`), the yardstick for
//!   any creature.

pub mod kinematics;
pub mod measure;
pub mod zoo;

pub use kinematics::CYCLE_S;

mod biped;
mod quadruped;
mod starfish;
mod tarantula;

#[cfg(test)]
mod tests;

use super::{Bone, CreaturePose, LimbTip};
use crate::geometry::Aabb;
use kinematics::Chain;
use std::fmt;
use std::str::FromStr;
use std::sync::Arc;
use zoo::ZooSpec;

/// The creatures of the synthetic stage: four built-in ones and the
/// random zoo.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CreatureKind {
    /// Central disc and five tapering arms curling and waving (5 tips).
    Starfish,
    /// Camel-like: four walking legs, neck and head, a hump on the back
    /// that is body, not a limb (5 tips).
    Quadruped,
    /// Torso, head, two walking legs, two arms that alternately punch out
    /// and tuck into the torso (4 or 5 visible tips).
    Biped,
    /// Cephalothorax, abdomen, eight walking legs, two pedipalps (11 tips).
    Tarantula,
    /// The zoo creature drawn from this seed (`zoo:SEED`, see [`zoo`]).
    Zoo(u64),
}

impl CreatureKind {
    /// Every built-in creature, in a fixed order (the zoo is not listed).
    pub const ALL: [CreatureKind; 4] = [
        CreatureKind::Starfish,
        CreatureKind::Quadruped,
        CreatureKind::Biped,
        CreatureKind::Tarantula,
    ];

    /// The lowercase name (`starfish`, ...), as in the truth's `creature`;
    /// `zoo` for every zoo creature (its full name, `zoo:SEED`, is the
    /// kind's `Display`).
    pub fn name(&self) -> &'static str {
        match self {
            CreatureKind::Starfish => "starfish",
            CreatureKind::Quadruped => "quadruped",
            CreatureKind::Biped => "biped",
            CreatureKind::Tarantula => "tarantula",
            CreatureKind::Zoo(_) => "zoo",
        }
    }

    /// The zoo seed, for a zoo creature.
    pub fn zoo_seed(&self) -> Option<u64> {
        match self {
            CreatureKind::Zoo(seed) => Some(*seed),
            _ => None,
        }
    }

    /// A one-line description (for `--help`).
    pub fn description(&self) -> &'static str {
        match self {
            CreatureKind::Starfish => starfish::DESCRIPTION,
            CreatureKind::Quadruped => quadruped::DESCRIPTION,
            CreatureKind::Biped => biped::DESCRIPTION,
            CreatureKind::Tarantula => tarantula::DESCRIPTION,
            CreatureKind::Zoo(_) => zoo::DESCRIPTION,
        }
    }

    /// The limb tip names of a built-in creature, in the fixed order of
    /// [`CreaturePose::tips`]; empty for a zoo creature, whose tips are
    /// drawn ([`Creature::tip_names`]).
    pub fn tip_names(&self) -> &'static [&'static str] {
        match self {
            CreatureKind::Starfish => &starfish::TIP_NAMES,
            CreatureKind::Quadruped => &quadruped::TIP_NAMES,
            CreatureKind::Biped => &biped::TIP_NAMES,
            CreatureKind::Tarantula => &tarantula::TIP_NAMES,
            CreatureKind::Zoo(_) => &[],
        }
    }

    /// A built-in creature's parts at `time_s` seconds, scale 1: body
    /// chains (`limb: None`) and one chain per limb, limb `k` ending in tip
    /// `k`; none for a zoo creature (posed by its [`ZooSpec`]).
    fn chains(&self, time_s: f64) -> Vec<Chain> {
        match self {
            CreatureKind::Starfish => starfish::chains(time_s),
            CreatureKind::Quadruped => quadruped::chains(time_s),
            CreatureKind::Biped => biped::chains(time_s),
            CreatureKind::Tarantula => tarantula::chains(time_s),
            CreatureKind::Zoo(_) => Vec::new(),
        }
    }
}

impl fmt::Display for CreatureKind {
    /// The name (`starfish`, ...), `zoo:SEED` for a zoo creature: the
    /// truth's `creature` and what [`FromStr`] parses back.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CreatureKind::Zoo(seed) => write!(f, "zoo:{seed}"),
            _ => f.write_str(self.name()),
        }
    }
}

impl FromStr for CreatureKind {
    type Err = CreatureError;

    /// Parse a lowercase creature name, or `zoo:SEED` with a decimal
    /// seed (surrounding whitespace and case are ignored).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let wanted = s.trim().to_ascii_lowercase();
        if let Some(seed) = wanted.strip_prefix("zoo:") {
            return seed
                .trim()
                .parse::<u64>()
                .map(CreatureKind::Zoo)
                .map_err(|_| CreatureError::BadZooSeed(s.to_string()));
        }
        CreatureKind::ALL
            .into_iter()
            .find(|k| k.name() == wanted)
            .ok_or_else(|| CreatureError::UnknownKind(s.to_string()))
    }
}

/// Errors choosing or building a creature.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CreatureError {
    /// The name is not one of [`CreatureKind::ALL`] nor `zoo:SEED`.
    #[error(
        "unknown creature `{0}`: expected one of starfish, quadruped, biped, tarantula, or zoo:SEED"
    )]
    UnknownKind(String),
    /// `zoo:` is not followed by a seed (a decimal integer below 2^64).
    #[error(
        "creature `{0}`: expected zoo:SEED with SEED a whole number from 0 to 18446744073709551615"
    )]
    BadZooSeed(String),
    /// The scale is not a positive finite number.
    #[error("creature scale {0} must be a positive finite number")]
    BadScale(f64),
}

/// The zoo creature of `seed`, drawn once per process: the first 256
/// seeds asked for are kept, so building the same zoo creature again
/// (for the truth, the stage, an evaluation) does not redraw it.
fn drawn_zoo(seed: u64) -> Arc<ZooSpec> {
    use std::collections::HashMap;
    use std::sync::{Mutex, OnceLock};
    static DRAWN: OnceLock<Mutex<HashMap<u64, Arc<ZooSpec>>>> = OnceLock::new();
    let drawn = DRAWN.get_or_init(Default::default);
    if let Some(spec) = drawn.lock().ok().and_then(|d| d.get(&seed).cloned()) {
        return spec;
    }
    let spec = Arc::new(ZooSpec::draw(seed));
    if let Ok(mut d) = drawn.lock()
        && d.len() < 256
    {
        d.insert(seed, spec.clone());
    }
    spec
}

/// An animated synthetic creature: a kind and a uniform scale about its
/// centre on the floor (the world origin); for a zoo creature, also its
/// drawn description (shared, cheap to clone).
#[derive(Debug, Clone, PartialEq)]
pub struct Creature {
    kind: CreatureKind,
    scale: f64,
    zoo: Option<Arc<ZooSpec>>,
}

impl Creature {
    /// The creature `kind` enlarged `scale` times about the origin (every
    /// length, radii included); `scale = 1` is the designed size that fits
    /// the capture volume (for a zoo creature: its drawn size, the stage
    /// fitted to it). Rejects a scale that is not positive and finite. A
    /// zoo creature is drawn here ([`ZooSpec::draw`]: deterministic, a few
    /// hundred milliseconds of fairness checks).
    pub fn new(kind: CreatureKind, scale: f64) -> Result<Self, CreatureError> {
        if !(scale > 0.0 && scale.is_finite()) {
            return Err(CreatureError::BadScale(scale));
        }
        let zoo = kind.zoo_seed().map(drawn_zoo);
        Ok(Self { kind, scale, zoo })
    }

    /// The drawn description of a zoo creature (limbs, lengths, radii,
    /// bulges, motions; metres at scale 1); `None` for a built-in one.
    pub fn zoo_spec(&self) -> Option<&ZooSpec> {
        self.zoo.as_deref()
    }

    /// Which creature this is.
    pub fn kind(&self) -> CreatureKind {
        self.kind
    }

    /// The uniform scale (1 = designed size).
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// The limb tip names, in the fixed order of [`CreaturePose::tips`].
    pub fn tip_names(&self) -> Vec<String> {
        if let Some(spec) = &self.zoo {
            return spec.tip_names();
        }
        self.kind
            .tip_names()
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    /// The creature at `time_s` seconds (any real time; the animation loops
    /// every [`CYCLE_S`] seconds, so `pose(t + CYCLE_S)` equals `pose(t)`
    /// up to rounding): its bones (body first, world coordinates, metres) and its
    /// limb tips in the fixed order. A tip is the centre of its limb's last
    /// end cap; it is visible when that cap protrudes from the body by at
    /// least [`measure::visibility_threshold`] (its radius, and two default
    /// voxels of this frame), so a tucked tip is marked not visible. A zoo
    /// creature's tip is visible when it protrudes two of its limb's base
    /// radii ([`zoo`]).
    pub fn pose(&self, time_s: f64) -> CreaturePose {
        if let Some(spec) = &self.zoo {
            return spec.pose(time_s, self.scale);
        }
        let chains = self.kind.chains(time_s);
        let s = self.scale;
        let scaled = |mut bone: Bone| {
            let c = &mut bone.capsule;
            c.a = (c.a.coords * s).into();
            c.b = (c.b.coords * s).into();
            c.radius_a *= s;
            c.radius_b *= s;
            bone
        };
        let mut bones: Vec<Bone> = Vec::new();
        for limb_chains in [false, true] {
            for chain in chains.iter().filter(|c| c.limb.is_some() == limb_chains) {
                bones.extend(chain.bones().into_iter().map(scaled));
            }
        }
        let mut pose = CreaturePose {
            bones,
            tips: Vec::new(),
        };
        let voxel = measure::default_voxel(&pose);
        pose.tips = self
            .kind
            .tip_names()
            .iter()
            .enumerate()
            .map(|(k, name)| {
                let last = measure::last_bone(&pose.bones, k);
                let (position, radius) = last
                    .map(|b| (b.capsule.b, b.capsule.radius_b))
                    .unwrap_or((Default::default(), 0.0));
                let protrusion = measure::tip_protrusion(&pose.bones, k).unwrap_or(0.0);
                LimbTip {
                    name: name.to_string(),
                    position,
                    visible: protrusion >= measure::visibility_threshold(radius, voxel),
                }
            })
            .collect();
        pose
    }

    /// The box of the rest pose, the pose at time 0 where every animation
    /// starts (world coordinates, metres). Its diagonal is the creature
    /// size that accuracy figures are normalized by (docs/FORMATS.md 4).
    pub fn rest_bounds(&self) -> Aabb {
        measure::pose_bounds(&self.pose(0.0))
    }

    /// A box holding every pose of the animation cycle (world
    /// coordinates, metres): the cycle sampled at 600 Hz (every frame of a
    /// recording at 60, 50, 30, 25, 24, 20, ... fps).
    pub fn cycle_bounds(&self) -> Aabb {
        if let Some(spec) = &self.zoo {
            let s = self.scale;
            let b = spec.cycle_bounds;
            return Aabb::new(b.min.map(|x| x * s), b.max.map(|x| x * s));
        }
        let count = (CYCLE_S * 600.0).round() as usize;
        let mut bounds = Aabb::empty();
        for i in 0..count {
            let b = measure::pose_bounds(&self.pose(i as f64 / 600.0));
            bounds.grow(&b.min.into());
            bounds.grow(&b.max.into());
        }
        bounds
    }
}
