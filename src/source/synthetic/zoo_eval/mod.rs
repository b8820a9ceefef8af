//! The zoo evaluation: a creature rendered on the synthetic stage (`vocap
//! synth`), processed from footage to Spine (`vocap process`:
//! [`crate::pipeline::offline::process_session`]) and scored against its
//! exact truth, the yardstick for generality (DESIGN.md, "The synthetic
//! stage": the seeded zoo, with held-out seeds never looked at while
//! tuning). `examples/zoo.rs` runs it over a range of seeds; a test runs
//! it at reduced size.
//!
//! Per creature ([`ZooScore`]): the frames whose |E_t| (spine.json
//! `tip_counts`, each frame's own skeleton, thesis 3.2) equals the truth's
//! visible tips; K (the Spine's tip limbs, thesis 3.3) against the true K
//! (limbs visible on at least a quarter of the frames); identity
//! consistency; tip error (fraction of the creature's size); Spine tip
//! nodes within one local radius of the true end; Spine node-to-axis mean
//! and 95th percentile in local limb radii (FORMATS.md 4). Failures are
//! sorted into classes ([`FailureClasses`]): (1) K off by a spurious or
//! flickering limb, (2) extra tips on frames (and how many grew from the
//! body: a bulge or a rounded body end), (3) tip nodes off the end of limbs
//! ending in a wider end part, (4) missed tips on short limbs, (5)
//! node-to-axis on the body chain and near junctions, (6) the rig (each run
//! names its rig; [`aggregate`] checks each rig against its own targets).
//!
//! - `score`: one creature's Spine and skeletons against its truth.
//! - `aggregate`: the figures over many creatures and the targets.

pub mod aggregate;
pub mod score;

pub use aggregate::{TargetCheck, ZooAggregate, aggregate};
pub use score::{FailureClasses, LimbShape, ZooScore, limb_shapes, pose_limb_shapes, score};

use super::creature::Creature;
use super::recording::{SynthError, SynthOptions, synthesize_session};
use super::stage::StageConfig;
use crate::pipeline::offline::{PipelineError, ProcessOptions, process_session};
use crate::pipeline::skeleton_file::skeleton_path;
use crate::session::Session;
use crate::skeleton::Skeleton;
use crate::spine::{SpineFileError, read_spine_json};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How a creature is filmed and processed for the evaluation.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// Frame sets rendered (default 60, two seconds at 30 fps).
    pub frames: usize,
    /// Frames per second (default 30).
    pub fps: f64,
    /// The stage (cameras, resolution, layout, volume, seed).
    pub stage: StageConfig,
    /// The rig's name as reported (`stage20`, `sparse12`, ...).
    pub rig: String,
    /// The processing options (default: `vocap process`'s defaults).
    pub process: ProcessOptions,
}

impl Default for EvalOptions {
    fn default() -> Self {
        Self {
            frames: 60,
            fps: 30.0,
            stage: StageConfig::default(),
            rig: "stage20".into(),
            process: ProcessOptions::default(),
        }
    }
}

/// Errors of one creature's evaluation, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum ZooEvalError {
    /// Rendering the session failed.
    #[error(transparent)]
    Synth(Box<SynthError>),
    /// Processing the session failed.
    #[error(transparent)]
    Pipeline(Box<PipelineError>),
    /// The session just written could not be opened.
    #[error(transparent)]
    Session(#[from] crate::session::SessionError),
    /// `spine.json` could not be read.
    #[error(transparent)]
    Spine(#[from] SpineFileError),
    /// A per-frame skeleton file could not be read.
    #[error("{}: {message}", path.display())]
    Skeleton {
        /// The skeleton file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The work directory could not be cleaned.
    #[error("{}: {source}", path.display())]
    Io {
        /// The directory.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

impl From<SynthError> for ZooEvalError {
    fn from(e: SynthError) -> Self {
        ZooEvalError::Synth(Box::new(e))
    }
}

impl From<PipelineError> for ZooEvalError {
    fn from(e: PipelineError) -> Self {
        ZooEvalError::Pipeline(Box::new(e))
    }
}

/// One creature's evaluation: what was filmed, the score, the times.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ZooRun {
    /// The creature's name (`zoo:17`, `starfish`, ...).
    pub creature: String,
    /// The rig's name.
    pub rig: String,
    /// Cameras of the stage.
    pub cameras: usize,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// The creature's size (rest-pose diagonal), session units.
    pub size: f64,
    /// The score.
    pub score: ZooScore,
    /// Seconds rendering and writing the session.
    pub synth_s: f64,
    /// Seconds processing it (`vocap process`).
    pub process_s: f64,
}

/// Removes a directory when dropped (the session and its outputs are
/// deleted whether the evaluation succeeds or not).
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        // Best effort: a directory that is already gone is fine.
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Film `creature` (called `name`) on `options.stage`, process it and
/// score it. The session, its truth and the outputs are written under
/// `work` (a directory of the caller's, created if missing) and removed
/// before returning, so a run of many creatures holds one session at a
/// time per call (a 60-frame 20-camera 640x480 session is ~600 MB).
pub fn evaluate(
    creature: &Creature,
    name: &str,
    options: &EvalOptions,
    work: &Path,
) -> Result<ZooRun, ZooEvalError> {
    let slug: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    let base = work.join(format!("{slug}-{}", options.rig));
    std::fs::create_dir_all(&base).map_err(|source| ZooEvalError::Io {
        path: base.clone(),
        source,
    })?;
    let _scratch = Scratch(base.clone());
    let session_dir = base.join("session");
    let out = base.join("out");

    let synth = SynthOptions {
        creature: creature.kind(),
        scale: creature.scale(),
        frames: options.frames,
        fps: options.fps,
        stage: options.stage.clone(),
        ..SynthOptions::default()
    };
    let start = Instant::now();
    synthesize_session(&synth, &session_dir, &|_| {})?;
    let synth_s = start.elapsed().as_secs_f64();
    let start = Instant::now();
    process_session(
        Session::open(&session_dir)?,
        &options.process,
        &out,
        &|_, _| {},
    )?;
    let process_s = start.elapsed().as_secs_f64();

    let size = creature.rest_bounds().diagonal();
    let score = score_outputs(creature, &out, options.fps)?;
    Ok(ZooRun {
        creature: name.to_string(),
        rig: options.rig.clone(),
        cameras: options.stage.cameras,
        width: options.stage.width,
        height: options.stage.height,
        size,
        score,
        synth_s,
        process_s,
    })
}

/// Score the outputs of `vocap process` in `out` (`spine.json` and the
/// per-frame skeletons it names) against the truth of `creature`, filmed
/// at `fps` from time 0.
pub fn score_outputs(creature: &Creature, out: &Path, fps: f64) -> Result<ZooScore, ZooEvalError> {
    let spine = read_spine_json(&out.join("spine.json"))?;
    let skeletons = spine
        .frame_indices
        .iter()
        .map(|&f| read_skeleton(&skeleton_path(out, f)))
        .collect::<Result<Vec<_>, _>>()?;
    let poses: Vec<_> = spine
        .frame_indices
        .iter()
        .map(|&f| creature.pose(f as f64 / fps))
        .collect();
    let size = creature.rest_bounds().diagonal();
    Ok(score(
        &spine,
        &skeletons,
        &poses,
        limb_shapes(creature),
        size,
    ))
}

/// One `skeletons/<i>.json` (FORMATS.md 3).
fn read_skeleton(path: &Path) -> Result<Skeleton, ZooEvalError> {
    let text = std::fs::read_to_string(path).map_err(|e| ZooEvalError::Skeleton {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    serde_json::from_str(&text).map_err(|e| ZooEvalError::Skeleton {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}
