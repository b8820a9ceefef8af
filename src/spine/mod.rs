//! The Spine over time (thesis 3.3 and 3.4; DESIGN.md stages 6 and 7): the
//! per-frame skeletons S_t of a sequence become one Spine, a branching graph
//! G of limbs whose identity holds over the whole sequence, each limb
//! resampled to a fixed number of oriented Spine nodes in every frame.
//!
//! 1. Number of limbs ([`count`]): K0 = the mode of |E_t|; the reference
//!    frame is the middle of the longest run of K0-tip frames.
//! 2. Tip correspondence ([`correspond`]): tip identities are propagated
//!    frame to frame, outward from the reference, by an optimal assignment
//!    ([`assign`], the Hungarian method) on predicted tip positions, limbs
//!    compared as chains (a tip on the distal part of a track's limb chain
//!    matches it: a leg whose foot the carving lost is the same leg), and
//!    checked against the rigid alignment (Arun et al.) of the tracked
//!    tips' body-frame references. Tips left over start candidate limbs;
//!    candidates that never co-occur and sit at the same place are joined,
//!    and a limb is kept when it is tracked for a long enough run of frames,
//!    so an arm that punches and tucks is one limb, observed part of the
//!    time ([`count::consolidate`]).
//! 3. The single graph G ([`graph`]): each frame's tree ([`limbs`]) is
//!    pruned to the paths between its tracked tips; the most frequent
//!    topology among frames with every tip is G. Each limb of G is found in
//!    each frame from its end points (tips, and junctions as the meeting
//!    point of three branches) and resampled by arc length to `samples`
//!    nodes with least-rotation node frames ([`resample`]); where a limb was
//!    not seen it is interpolated and marked `observed: false`.
//! 4. [`Spine`] serializes exactly as docs/FORMATS.md section 3, `spine.json`
//!    (`vocap.spine/1`); [`write_spine_json`] and [`read_spine_json`].
//!
//! Input: the skeletons of the frames that have one, in increasing frame
//! order. A frame that produced no mesh (or no skeleton) is simply absent:
//! the gap in `frame` indices is allowed and counted in time (predictions
//! span it), and the frame is not in the Spine's `frame_indices`. A frame
//! whose skeleton has no tips is present, with every limb interpolated.
//!
//! [`synthetic`] turns the synthetic creatures' truth into plausible
//! skeletons and scores a Spine against the truth (tests, benchmark,
//! `examples/spine_accuracy.rs`).

pub mod assign;
pub mod correspond;
pub mod count;
pub mod graph;
pub mod limbs;
pub mod resample;
pub mod synthetic;

#[cfg(test)]
mod tests;

use crate::skeleton::Skeleton;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The `format` string of `spine.json`.
pub const SPINE_FORMAT: &str = "vocap.spine/1";

/// Settings of the Spine stage (the `[spine]` table of a configuration).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpineConfig {
    /// Spine nodes per limb, proximal end to distal end inclusive (thesis
    /// 3.4; `--samples`). Default 15; at least 2.
    pub samples: usize,
    /// Largest distance from a tip's predicted position (its motion over
    /// the previous frames) at which a tracked tip is matched, as a
    /// fraction of the subject's size (the median over frames of the
    /// diagonal of the skeleton's bounding box). Distances are between
    /// limbs: tip to tip, or one tip to the distal part of the other's limb
    /// chain, so a tip that moved along its own limb (a foot lost by the
    /// carving) still matches. Default 0.15.
    pub gate: f64,
    /// Same, for a limb not seen for more than `max_gap` frames, predicted
    /// by the rigid motion of the others.
    /// The prediction is where the limb was last seen, in the body frame:
    /// a tucked arm comes back out where it went in. Candidate limbs never
    /// seen together are joined within the same limb distance. Default 0.2.
    pub reacquire_gate: f64,
    /// Frames after which an unseen tip is predicted from the body's rigid
    /// motion instead of its own. Default 3.
    pub max_gap: usize,
    /// A candidate limb is kept when it is tracked in at least this many
    /// consecutive frames (capped at the sequence length): tips that come
    /// and go (noise, a touching pair) are culled. Default 5.
    pub min_run: usize,
    /// Frames whose skeleton has more tips than this are not matched (their
    /// limbs are interpolated, a warning says so): the assignment is
    /// O(n^3). Default 64.
    pub max_tips: usize,
}

impl Default for SpineConfig {
    fn default() -> Self {
        Self {
            samples: 15,
            gate: 0.15,
            reacquire_gate: 0.2,
            max_gap: 3,
            min_run: 5,
            max_tips: 64,
        }
    }
}

impl SpineConfig {
    /// Refuse out-of-range values, naming the key.
    pub fn validate(&self) -> Result<(), SpineError> {
        let bad = |key, value: String, reason| Err(SpineError::Config { key, value, reason });
        if !(2..=10_000).contains(&self.samples) {
            return bad("samples", self.samples.to_string(), "must be 2 to 10000");
        }
        for (key, v) in [("gate", self.gate), ("reacquire_gate", self.reacquire_gate)] {
            if !(v.is_finite() && v > 0.0) {
                return bad(
                    key,
                    v.to_string(),
                    "must be a positive fraction of the size",
                );
            }
        }
        if self.min_run == 0 {
            return bad("min_run", "0".into(), "must be at least 1 frame");
        }
        if self.max_tips == 0 {
            return bad("max_tips", "0".into(), "must be at least 1");
        }
        Ok(())
    }
}

/// The Spine of a sequence: docs/FORMATS.md section 3, `spine.json`
/// (`vocap.spine/1`). Positions are world coordinates in `units`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spine {
    /// Always [`SPINE_FORMAT`].
    pub format: String,
    /// Length unit of every position (the session's `units`).
    pub units: String,
    /// Frames per second of the session.
    pub fps: f64,
    /// The session frames that were processed, in time order.
    pub frame_indices: Vec<usize>,
    /// `tip_counts[k]` = |E_t| of frame `frame_indices[k]`, from its own
    /// exploratory skeleton.
    pub tip_counts: Vec<usize>,
    /// The single graph G: one entry per limb, ids `0..limbs.len()`.
    pub limbs: Vec<SpineLimb>,
    /// One pose per processed frame, parallel to `frame_indices`.
    pub poses: Vec<SpinePose>,
}

/// A limb of the graph G: a chain of Spine nodes between two junctions, or
/// between a junction and a limb tip (a limb with no children).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpineLimb {
    /// The limb id, its index in [`Spine::limbs`]; the same body part in
    /// every frame.
    pub id: usize,
    /// The limb whose distal end this limb starts from; `None` (`null`) for
    /// limbs that start at the root junction (the junction whose ring is
    /// largest, i.e. in the body).
    pub parent: Option<usize>,
    /// Spine nodes per frame (proximal to distal, inclusive).
    pub samples: usize,
}

/// The Spine in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpinePose {
    /// The session frame index.
    pub frame: usize,
    /// Every limb of G, in id order.
    pub limbs: Vec<LimbPose>,
}

/// One limb in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimbPose {
    /// The limb id (into [`Spine::limbs`]).
    pub id: usize,
    /// False where the limb was not seen in this frame (tucked, merged, its
    /// tip missing) and its nodes were interpolated from the frames around
    /// it (in the body frame, moved with the body's rigid motion).
    pub observed: bool,
    /// Exactly `samples` positions, proximal (junction side) to distal; the
    /// last node of a tip limb is the limb tip. World frame, `units`.
    pub nodes: Vec<[f64; 3]>,
    /// Each node's orthonormal frame, rows v1 (major), v2 (minor), v1 x v2
    /// (central axis, pointing distally); v1 follows the previous node's v1
    /// (and the same node's in the previous frame) with the least rotation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames: Option<Vec<[[f64; 3]; 3]>>,
}

impl Spine {
    /// Limbs of G that end in a limb tip (no children): the K tracked limbs.
    pub fn tip_limbs(&self) -> Vec<usize> {
        self.limbs
            .iter()
            .filter(|l| !self.limbs.iter().any(|c| c.parent == Some(l.id)))
            .map(|l| l.id)
            .collect()
    }
}

/// What the Spine stage measured and decided on the way (not part of
/// `spine.json`; for `report.json`, logs and tests).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SpineReport {
    /// K0: the mode of |E_t| over frames with at least one tip.
    pub mode: usize,
    /// Other tip counts as frequent as the mode (a tie is broken toward the
    /// larger count, which undercounts less; see [`count::tip_count_mode`]).
    pub mode_ties: Vec<usize>,
    /// The reference frame (session index): middle of the longest run of
    /// K0-tip frames.
    pub reference_frame: usize,
    /// K: limbs ending in a tip after consolidation.
    pub limbs_with_tips: usize,
    /// Candidate limbs culled (tracked too briefly).
    pub culled_candidates: usize,
    /// Candidate limbs joined into another (never seen together, same place).
    pub joined_candidates: usize,
    /// Frames whose pruned topology is G / frames with every tracked tip.
    pub topology_frames: [usize; 2],
    /// Limb poses interpolated (observed: false) over all frames.
    pub interpolated: usize,
    /// Frames whose tips were not matched (more than `max_tips`).
    pub skipped_frames: Vec<usize>,
    /// Things a user should know (one line each).
    pub warnings: Vec<String>,
}

/// A Spine with what was decided building it.
#[derive(Debug, Clone, PartialEq)]
pub struct SpineOutput {
    /// The Spine (`spine.json`).
    pub spine: Spine,
    /// Decisions and counts.
    pub report: SpineReport,
    /// Per processed frame, per tip of its skeleton (in the skeleton's
    /// `tips` order): the tip limb (Spine limb id) it was assigned to, or
    /// `None` when it was culled.
    pub tip_limbs: Vec<Vec<Option<usize>>>,
}

/// Why a sequence has no Spine.
#[derive(Debug, Error, PartialEq)]
pub enum SpineError {
    /// A configuration value is out of range.
    #[error("spine config: `{key}` = {value} is invalid: {reason}")]
    Config {
        /// The key in the `[spine]` table.
        key: &'static str,
        /// The offending value.
        value: String,
        /// What it must be.
        reason: &'static str,
    },
    /// `fps` is not a positive finite number.
    #[error("fps = {0} must be a positive finite number")]
    BadFps(f64),
    /// No skeletons at all.
    #[error("no skeletons: the sequence has no frame to build a Spine from")]
    NoFrames,
    /// No frame has a limb tip (every skeleton is empty or a lone blob).
    #[error("none of the {frames} skeleton(s) has a limb tip: there is no limb to track")]
    NoTips {
        /// Skeletons given.
        frames: usize,
    },
    /// Tips were found, but no limb was tracked through a long enough run.
    #[error(
        "no limb tip was tracked through {min_run} consecutive frames ({skipped} frame(s) skipped for too many tips): tips come and go without a consistent limb"
    )]
    NoConsistentLimb {
        /// The `min_run` setting.
        min_run: usize,
        /// Frames not matched (more than `max_tips`).
        skipped: usize,
    },
    /// Frames out of order or repeated.
    #[error(
        "skeleton {position} is frame {frame}, not after frame {previous}: frames must be in increasing order"
    )]
    FrameOrder {
        /// Position in the input slice.
        position: usize,
        /// Its frame index.
        frame: usize,
        /// The frame index before it.
        previous: usize,
    },
    /// A skeleton is malformed.
    #[error("skeleton of frame {frame}: {what}")]
    BadSkeleton {
        /// The session frame index.
        frame: usize,
        /// What is wrong (names the field and index).
        what: String,
    },
}

/// Errors reading or writing `spine.json`.
#[derive(Debug, Error)]
pub enum SpineFileError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a valid `vocap.spine/1` document.
    #[error("{path}: field `{field}`: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The JSON path of the offending field (`.` for the document).
        field: String,
        /// What is wrong.
        message: String,
    },
}

/// The Spine stage: skeletons of a sequence in, its Spine out. Pure
/// computation, deterministic.
#[derive(Debug, Clone)]
pub struct SpineBuilder {
    config: SpineConfig,
}

impl SpineBuilder {
    /// A stage with these settings; refuses out-of-range values.
    pub fn new(config: SpineConfig) -> Result<Self, SpineError> {
        config.validate()?;
        Ok(Self { config })
    }

    /// The settings.
    pub fn config(&self) -> &SpineConfig {
        &self.config
    }

    /// The Spine of `skeletons` (the frames that have one, increasing
    /// `frame`; see the module doc for gaps) captured at `fps`, positions in
    /// `units`.
    pub fn process(
        &self,
        skeletons: &[Skeleton],
        fps: f64,
        units: &str,
    ) -> Result<SpineOutput, SpineError> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(SpineError::BadFps(fps));
        }
        if skeletons.is_empty() {
            return Err(SpineError::NoFrames);
        }
        let trees = skeletons
            .iter()
            .enumerate()
            .map(|(k, s)| {
                if k > 0 && s.frame <= skeletons[k - 1].frame {
                    return Err(SpineError::FrameOrder {
                        position: k,
                        frame: s.frame,
                        previous: skeletons[k - 1].frame,
                    });
                }
                limbs::FrameTree::new(s)
            })
            .collect::<Result<Vec<_>, _>>()?;
        if trees.iter().all(|t| t.tips.is_empty()) {
            return Err(SpineError::NoTips {
                frames: trees.len(),
            });
        }
        let mut report = SpineReport::default();
        let tracking = correspond::track(&trees, &self.config, &mut report);
        if tracking.k == 0 {
            return Err(SpineError::NoConsistentLimb {
                min_run: self.config.min_run,
                skipped: report.skipped_frames.len(),
            });
        }
        let g = graph::single_graph(&trees, &tracking, &mut report);
        let (poses, tip_limbs) =
            resample::spine_poses(&trees, &tracking, &g, &self.config, &mut report);
        let spine = Spine {
            format: SPINE_FORMAT.to_string(),
            units: units.to_string(),
            fps,
            frame_indices: trees.iter().map(|t| t.frame).collect(),
            tip_counts: trees.iter().map(|t| t.tips.len()).collect(),
            limbs: g.spine_limbs(self.config.samples),
            poses,
        };
        for w in &report.warnings {
            tracing::warn!("spine: {w}");
        }
        tracing::info!(
            "spine: {} frames, K0 = {} (reference frame {}), K = {}, {} limbs in G, {} limb poses interpolated",
            spine.frame_indices.len(),
            report.mode,
            report.reference_frame,
            report.limbs_with_tips,
            spine.limbs.len(),
            report.interpolated
        );
        Ok(SpineOutput {
            spine,
            report,
            tip_limbs,
        })
    }
}

/// The Spine of `skeletons` with `config` (see [`SpineBuilder::process`]):
/// what `vocap process` calls after the per-frame stages.
pub fn build_spine(
    skeletons: &[Skeleton],
    fps: f64,
    units: &str,
    config: &SpineConfig,
) -> Result<SpineOutput, SpineError> {
    SpineBuilder::new(config.clone())?.process(skeletons, fps, units)
}

/// Write `spine` as `spine.json` (pretty-printed UTF-8 JSON) at `path`.
pub fn write_spine_json(path: &Path, spine: &Spine) -> Result<(), SpineFileError> {
    let text = serde_json::to_string_pretty(spine).map_err(|e| SpineFileError::Invalid {
        path: path.to_path_buf(),
        field: ".".into(),
        message: e.to_string(),
    })?;
    std::fs::write(path, text + "\n").map_err(|source| SpineFileError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Read and check a `spine.json`: the format string, ids in order, parents
/// that exist, one pose per frame index, every limb in every pose with
/// exactly `samples` nodes (and frames, when present). Errors name the file
/// and the field.
pub fn read_spine_json(path: &Path) -> Result<Spine, SpineFileError> {
    let text = std::fs::read_to_string(path).map_err(|source| SpineFileError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let invalid = |field: String, message: String| SpineFileError::Invalid {
        path: path.to_path_buf(),
        field,
        message,
    };
    let de = &mut serde_json::Deserializer::from_str(&text);
    let spine: Spine = serde_path_to_error::deserialize(de)
        .map_err(|e| invalid(e.path().to_string(), e.inner().to_string()))?;
    check_spine(&spine).map_err(|(field, message)| invalid(field, message))?;
    Ok(spine)
}

/// The consistency rules of `spine.json` beyond its JSON shape, as
/// `(field, what is wrong)`.
pub fn check_spine(spine: &Spine) -> Result<(), (String, String)> {
    if spine.format != SPINE_FORMAT {
        return Err((
            "format".into(),
            format!("`{}` is not `{SPINE_FORMAT}`", spine.format),
        ));
    }
    if !(spine.fps.is_finite() && spine.fps > 0.0) {
        return Err((
            "fps".into(),
            format!("{} is not a positive number", spine.fps),
        ));
    }
    if spine.tip_counts.len() != spine.frame_indices.len() {
        return Err((
            "tip_counts".into(),
            format!(
                "{} entries for {} frame_indices",
                spine.tip_counts.len(),
                spine.frame_indices.len()
            ),
        ));
    }
    for (i, limb) in spine.limbs.iter().enumerate() {
        if limb.id != i {
            return Err((format!("limbs[{i}].id"), format!("{} is not {i}", limb.id)));
        }
        if limb
            .parent
            .is_some_and(|p| p >= spine.limbs.len() || p == i)
        {
            return Err((
                format!("limbs[{i}].parent"),
                format!("{:?} is not another limb", limb.parent),
            ));
        }
        if limb.samples < 2 {
            return Err((format!("limbs[{i}].samples"), "must be at least 2".into()));
        }
    }
    if spine.poses.len() != spine.frame_indices.len() {
        return Err((
            "poses".into(),
            format!(
                "{} poses for {} frame_indices",
                spine.poses.len(),
                spine.frame_indices.len()
            ),
        ));
    }
    for (k, pose) in spine.poses.iter().enumerate() {
        if pose.frame != spine.frame_indices[k] {
            return Err((
                format!("poses[{k}].frame"),
                format!(
                    "{} is not frame_indices[{k}] = {}",
                    pose.frame, spine.frame_indices[k]
                ),
            ));
        }
        if pose.limbs.len() != spine.limbs.len() {
            return Err((
                format!("poses[{k}].limbs"),
                format!("{} limbs, G has {}", pose.limbs.len(), spine.limbs.len()),
            ));
        }
        for (j, lp) in pose.limbs.iter().enumerate() {
            let at = format!("poses[{k}].limbs[{j}]");
            if lp.id != j {
                return Err((format!("{at}.id"), format!("{} is not {j}", lp.id)));
            }
            let n = spine.limbs[j].samples;
            if lp.nodes.len() != n {
                return Err((
                    format!("{at}.nodes"),
                    format!("{} nodes, samples = {n}", lp.nodes.len()),
                ));
            }
            if lp.nodes.iter().flatten().any(|c| !c.is_finite()) {
                return Err((format!("{at}.nodes"), "a coordinate is not finite".into()));
            }
            if let Some(f) = &lp.frames
                && f.len() != n
            {
                return Err((
                    format!("{at}.frames"),
                    format!("{} frames, samples = {n}", f.len()),
                ));
            }
        }
    }
    Ok(())
}
