//! The articulated skeleton (DESIGN.md stage 8, the thesis' future work in
//! 6.2): the Spine's resampled nodes become a tree of rigid bones of
//! constant length joined by joints, with a rest pose and, per frame, the
//! root's position and orientation and every joint's rotation.
//!
//! A sequence stage like the Spine: it reads only the Spine, so it runs
//! after `vocap process` or on any `spine.json` (`vocap articulate DIR`).
//!
//! 1. Rigid segments ([`segment`]): each limb of G (tip limbs and the body
//!    limbs between junctions alike) is split into runs of Spine nodes that
//!    move together: by dynamic programming over the break points, a run
//!    costs the variance over the sequence of the distances between its
//!    nodes plus how far its nodes leave one rigid motion, and each joint
//!    costs a penalty, so a straight, stiff limb stays one bone.
//! 2. Joint centres ([`fit`]): the point that stays fixed relative to both
//!    neighbouring segments over all frames, as a linear least-squares
//!    solve (O'Brien, Bodenheimer, Brostow and Hodgins 2000, "Automatic
//!    joint parameter estimation from magnetic motion capture data"; Kirk,
//!    O'Brien and Forsyth 2005, "Skeletal parameter estimation from optical
//!    motion capture data"). A segment of Spine nodes is a line: its twist
//!    about its own axis is not observed, so on a segment the fixed point is
//!    sought on its axis (one unknown per side); the root, whose frame is
//!    the rigid fit of the body's segments (Arun et al.), takes a full 3D
//!    point.
//! 3. Bones: consecutive joint centres on a segment's axis are a constant
//!    distance apart (both are fixed in the segment), so every bone has one
//!    length over the sequence; a tip limb's last bone ends at the mean
//!    position of the limb tip along its axis. Limb roots hang from the
//!    body's bones at the junctions of G (or from the root).
//! 4. Rotations: each bone's rotation relative to its parent is the least
//!    rotation (swing) taking its rest direction to its direction in the
//!    frame, as unit quaternions; the joint is a hinge when those
//!    directions stay on one great circle (the axis is its normal), a ball
//!    otherwise. Frames where a limb was not observed take rotations
//!    interpolated (slerp) from the nearest observed frames and are marked.
//! 5. [`Articulated`] serializes exactly as docs/FORMATS.md section 3,
//!    `articulated.json` (`vocap.articulated/1`).
//!
//! [`evaluate`] scores an articulated skeleton against a synthetic
//! creature's true capsule-chain joints (tests, `examples/articulate_accuracy.rs`).

pub mod evaluate;
pub mod file;
pub mod fit;
mod joint;
pub mod segment;

#[cfg(test)]
mod tests;

pub use file::{read_articulated_json, write_articulated_json};

use crate::geometry::{Point3, Vector3};
use crate::spine::Spine;
use nalgebra::{Quaternion, UnitQuaternion};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use thiserror::Error;

/// The `format` string of `articulated.json`.
pub const ARTICULATED_FORMAT: &str = "vocap.articulated/1";

/// Settings of the articulation stage (`vocap articulate` options).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArticulateConfig {
    /// Cost of one more joint, in squared Spine node spacings (the limb's
    /// mean distance between consecutive nodes) per frame: a break is made
    /// where it removes at least this much non-rigid motion (the variance
    /// of the segment's node distances plus the squared residual of its
    /// best rigid motion, summed over its nodes). Larger: fewer, longer bones. Default 0.05.
    pub joint_penalty: f64,
    /// Shortest bone, as a fraction of its limb's length (mean arc length
    /// over the frames). Default 0.1.
    pub min_bone_length: f64,
}

impl Default for ArticulateConfig {
    fn default() -> Self {
        Self {
            joint_penalty: 0.05,
            min_bone_length: 0.1,
        }
    }
}

impl ArticulateConfig {
    /// Refuse out-of-range values, naming the key.
    pub fn validate(&self) -> Result<(), ArticulateError> {
        if !(self.joint_penalty.is_finite() && self.joint_penalty >= 0.0) {
            return Err(ArticulateError::Config {
                key: "joint_penalty",
                value: self.joint_penalty.to_string(),
                reason: "must be a finite number >= 0",
            });
        }
        if !(self.min_bone_length.is_finite() && (0.0..1.0).contains(&self.min_bone_length)) {
            return Err(ArticulateError::Config {
                key: "min_bone_length",
                value: self.min_bone_length.to_string(),
                reason: "must be a fraction of the limb length, at least 0 and below 1",
            });
        }
        Ok(())
    }
}

/// How a bone turns relative to its parent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JointKind {
    /// The root: position and orientation free (six degrees of freedom).
    Free,
    /// Rotations about one axis (the directions of the bone, in its
    /// parent's frame, stay on one great circle).
    Hinge,
    /// Rotations in any direction.
    Ball,
}

/// One bone of the articulated skeleton (docs/FORMATS.md,
/// `articulated.json`). Rest-pose positions and directions are world
/// coordinates of the rest frame, session units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArticulatedBone {
    /// `root`, or `LIMB<L>_BONE<k>` (limb L of G, k-th bone from its
    /// proximal end).
    pub name: String,
    /// Index of the parent bone (`null` for the root, bone 0); parents come
    /// before their children.
    pub parent: Option<usize>,
    /// The Spine limb this bone belongs to (`null` for the root).
    pub limb: Option<usize>,
    /// The first and last Spine node (indices along the limb) of the rigid
    /// segment the bone was fitted to.
    pub nodes: [usize; 2],
    /// Constant length, head (joint) to tail, session units (0 for the
    /// root).
    pub length: f64,
    /// Rest-pose position of the bone's joint (its head).
    pub head: [f64; 3],
    /// Rest-pose unit direction, head to tail.
    pub direction: [f64; 3],
    /// The joint at the head.
    pub joint: JointKind,
    /// A hinge's axis, unit, in the parent's rest frame (world axes of the
    /// rest pose); `null` for a ball or the root.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<[f64; 3]>,
    /// Spread of the joint's rotations over the observed frames: RMS angle
    /// (degrees) between the bone's direction in its parent's frame and its
    /// mean.
    pub range_deg: f64,
}

/// The articulated skeleton in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArticulatedFrame {
    /// The session frame index.
    pub frame: usize,
    /// World position of the root joint (bone 0's head), session units.
    pub root_position: [f64; 3],
    /// Per bone, unit quaternion `[x, y, z, w]` (glTF order): bone 0's is
    /// the root's world orientation relative to the rest pose; every other
    /// bone's is its rotation relative to its parent (see
    /// [`Articulated::world_pose`]).
    pub rotations: Vec<[f64; 4]>,
    /// RMS distance of the frame's observed Spine nodes from their bones,
    /// session units.
    pub residual: f64,
    /// Per Spine limb: false where the limb was not observed and its
    /// rotations were interpolated.
    pub observed: Vec<bool>,
}

/// The articulated skeleton of a sequence: docs/FORMATS.md section 3,
/// `articulated.json` (`vocap.articulated/1`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Articulated {
    /// Always [`ARTICULATED_FORMAT`].
    pub format: String,
    /// Length unit (the Spine's).
    pub units: String,
    /// Frames per second.
    pub fps: f64,
    /// The session frame whose pose is the rest pose.
    pub rest_frame: usize,
    /// The bones, root first, parents before children.
    pub bones: Vec<ArticulatedBone>,
    /// One entry per Spine frame, in time order.
    pub frames: Vec<ArticulatedFrame>,
}

/// A bone's place in one frame (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BonePose {
    /// The joint (head) position.
    pub head: Point3,
    /// The tail position (`head` for the root).
    pub tail: Point3,
    /// The bone's world rotation relative to the rest pose.
    pub rotation: UnitQuaternion<f64>,
}

/// `[x, y, z, w]` of a unit quaternion.
pub fn quat_to_array(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.i, q.j, q.k, q.w]
}

/// The unit quaternion of `[x, y, z, w]` (normalized).
pub fn quat_from_array(a: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(a[3], a[0], a[1], a[2]))
}

impl Articulated {
    /// Every bone's world head, tail and rotation in frame `k` (an index
    /// into `frames`), by forward kinematics from the rest pose: the root's
    /// world rotation `G_0` and position are given; a bone's world rotation
    /// is `G_b = G_parent q_b`, its head `head_parent + G_parent (head_b -
    /// head_parent)` (rest positions) and its tail `head + G_b direction
    /// length`. Panics if `k` is out of range.
    pub fn world_pose(&self, k: usize) -> Vec<BonePose> {
        let f = &self.frames[k];
        let mut out: Vec<BonePose> = Vec::with_capacity(self.bones.len());
        for (b, bone) in self.bones.iter().enumerate() {
            let q = quat_from_array(f.rotations[b]);
            let dir = Vector3::from(bone.direction) * bone.length;
            let pose = match bone.parent {
                None => {
                    let head = Point3::from(f.root_position);
                    BonePose {
                        head,
                        tail: head + q * dir,
                        rotation: q,
                    }
                }
                Some(p) => {
                    let parent = out[p];
                    let rest_offset = Vector3::from(bone.head) - Vector3::from(self.bones[p].head);
                    let head = parent.head + parent.rotation * rest_offset;
                    let rotation = parent.rotation * q;
                    BonePose {
                        head,
                        tail: head + rotation * dir,
                        rotation,
                    }
                }
            };
            out.push(pose);
        }
        out
    }

    /// Bone indices whose joint is a real joint (every bone but the root).
    pub fn joints(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.bones.len()).filter(|&b| self.bones[b].parent.is_some())
    }
}

/// What the stage decided (not part of `articulated.json`; for logs).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ArticulateReport {
    /// Bones, the root included.
    pub bones: usize,
    /// Hinge joints.
    pub hinges: usize,
    /// Ball joints.
    pub balls: usize,
    /// Mean of the per-frame residuals, session units.
    pub mean_residual: f64,
    /// Limb poses interpolated (not observed).
    pub interpolated: usize,
    /// Things a user should know.
    pub warnings: Vec<String>,
}

/// An articulated skeleton with what was decided building it.
#[derive(Debug, Clone, PartialEq)]
pub struct ArticulateOutput {
    /// The skeleton (`articulated.json`).
    pub articulated: Articulated,
    /// Decisions and counts.
    pub report: ArticulateReport,
}

/// Why a Spine has no articulated skeleton.
#[derive(Debug, Error, PartialEq)]
pub enum ArticulateError {
    /// A configuration value is out of range.
    #[error("articulate config: `{key}` = {value} is invalid: {reason}")]
    Config {
        /// The setting.
        key: &'static str,
        /// The offending value.
        value: String,
        /// What it must be.
        reason: &'static str,
    },
    /// The Spine has no frame or no limb.
    #[error("the Spine has {frames} frame(s) and {limbs} limb(s): nothing to articulate")]
    Empty {
        /// Frames in the Spine.
        frames: usize,
        /// Limbs in G.
        limbs: usize,
    },
    /// The Spine breaks its own rules (see [`crate::spine::check_spine`]).
    #[error("the Spine is malformed: field `{field}`: {message}")]
    BadSpine {
        /// The field.
        field: String,
        /// What is wrong.
        message: String,
    },
}

/// Errors reading or writing `articulated.json`.
#[derive(Debug, Error)]
pub enum ArticulatedFileError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a valid `vocap.articulated/1` document.
    #[error("{path}: field `{field}`: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The JSON path of the offending field.
        field: String,
        /// What is wrong.
        message: String,
    },
}

/// The articulation stage: a Spine in, its articulated skeleton out. Pure
/// computation, deterministic.
#[derive(Debug, Clone)]
pub struct Articulator {
    config: ArticulateConfig,
}

impl Articulator {
    /// A stage with these settings; refuses out-of-range values.
    pub fn new(config: ArticulateConfig) -> Result<Self, ArticulateError> {
        config.validate()?;
        Ok(Self { config })
    }

    /// The settings.
    pub fn config(&self) -> &ArticulateConfig {
        &self.config
    }

    /// The articulated skeleton of `spine` (see the module doc).
    pub fn process(&self, spine: &Spine) -> Result<ArticulateOutput, ArticulateError> {
        crate::spine::check_spine(spine)
            .map_err(|(field, message)| ArticulateError::BadSpine { field, message })?;
        if spine.poses.is_empty() || spine.limbs.is_empty() {
            return Err(ArticulateError::Empty {
                frames: spine.poses.len(),
                limbs: spine.limbs.len(),
            });
        }
        let out = fit::fit(spine, &self.config).ok_or_else(|| ArticulateError::BadSpine {
            field: "limbs".into(),
            message: "the limbs' parents form a cycle: no limb descends from the root junction"
                .into(),
        })?;
        for w in &out.report.warnings {
            tracing::warn!("articulate: {w}");
        }
        tracing::info!(
            "articulate: {} bones ({} hinges, {} balls), mean residual {:.4} {}",
            out.report.bones,
            out.report.hinges,
            out.report.balls,
            out.report.mean_residual,
            spine.units
        );
        Ok(out)
    }
}

/// The articulated skeleton of `spine` with `config` (see
/// [`Articulator::process`]): what `vocap process` calls after the Spine.
pub fn articulate(
    spine: &Spine,
    config: &ArticulateConfig,
) -> Result<ArticulateOutput, ArticulateError> {
    Articulator::new(config.clone())?.process(spine)
}
