//! The Spine while capturing (thesis 3.3-3.4 run online; DESIGN.md stages
//! 6-7): limb identities kept frame to frame as skeletons arrive from the
//! workers, the limbs shown on the live page and in `GET /status`, and
//! the session's skeletons kept for the final offline Spine
//! ([`build_spine`], `spine.json`) when the session stops.
//!
//! Once a reference is established (the first `agree` consecutive frames
//! whose |E_t| agree, thesis 3.3: the reference frame has K tips), the
//! Spine stage itself ([`SpineBuilder`]: gated assignment of predicted
//! tips, rigid-alignment repair, candidate consolidation, the graph G and
//! resampled limbs) runs over a sliding window of the latest skeletons a
//! few times a second. Successive windows overlap, and the tip limbs of
//! each new window take the identities the previous window gave the very
//! same skeleton tips (a majority vote over the shared frames), so a limb
//! keeps its id for the whole capture; a limb first seen later gets a new
//! id. Out-of-order arrival (several workers) is harmless: the window is
//! kept in frame order.

use super::tap::FrameTap;
use crate::pipeline::PipelineError;
use crate::pipeline::skeleton_file::{skeleton_path, write_skeleton};
use crate::pipeline::worker::FrameProducts;
use crate::skeleton::Skeleton;
use crate::source::FrameSet;
use crate::spine::{SpineBuilder, SpineConfig, SpineError, SpineOutput, write_spine_json};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Settings of the online Spine.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OnlineSpineConfig {
    /// The Spine stage run over each window (and for the final Spine).
    pub spine: SpineConfig,
    /// Skeletons in the sliding window. Default 30 (one second at 30 fps);
    /// at least `spine.min_run`.
    pub window: usize,
    /// Consecutive frames whose |E_t| must agree (and be non-zero) to
    /// establish the reference. Default 5.
    pub agree: usize,
    /// Shortest time between two window Spines, ms. Default 100.
    pub interval_ms: u64,
    /// Most skeletons kept for the final Spine of one session; later ones
    /// are counted, not kept. Default 36000 (20 minutes at 30 fps).
    pub max_session_frames: usize,
}

impl Default for OnlineSpineConfig {
    fn default() -> Self {
        Self {
            spine: SpineConfig::default(),
            window: 30,
            agree: 5,
            interval_ms: 100,
            max_session_frames: 36_000,
        }
    }
}

/// Why the online Spine could not be set up or its final Spine written.
#[derive(Debug, thiserror::Error)]
pub enum OnlineSpineError {
    /// A setting out of range (names the key).
    #[error("online spine: `{key}` = {value}: {reason}")]
    Config {
        /// The key.
        key: &'static str,
        /// Its value.
        value: usize,
        /// What it must be.
        reason: &'static str,
    },
    /// The Spine stage refused its settings or the session's skeletons.
    #[error("spine: {0}")]
    Spine(#[from] SpineError),
    /// A skeleton file could not be written.
    #[error(transparent)]
    Skeleton(Box<PipelineError>),
    /// `spine.json` could not be written.
    #[error(transparent)]
    File(#[from] crate::spine::SpineFileError),
    /// The output directory could not be made.
    #[error("{path}: {source}")]
    Dir {
        /// The directory.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// One limb of the online Spine in the latest frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OnlineLimb {
    /// The limb's identity over the capture (tip limbs only; `None` for a
    /// limb between two junctions, e.g. the body between the shoulders
    /// and the hips).
    pub id: Option<usize>,
    /// Whether it was seen in this frame (else interpolated).
    pub observed: bool,
    /// Spine nodes, proximal to distal (the last is the tip of a tip
    /// limb), world coordinates, session units.
    pub nodes: Vec<[f64; 3]>,
}

/// The online Spine's latest pose.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OnlinePose {
    /// The session frame index it shows.
    pub frame: usize,
    /// K: tip limbs tracked in the window.
    pub k: usize,
    /// Every limb of the window's graph G.
    pub limbs: Vec<OnlineLimb>,
}

/// The online Spine's section of `GET /status`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OnlineSpineStatus {
    /// `waiting for a reference`, `tracking` or the last window's error.
    pub state: String,
    /// The reference frame (session index) and its tip count K0, once
    /// established.
    pub reference_frame: Option<usize>,
    /// |E_t| of the reference frame.
    pub reference_tips: Option<usize>,
    /// K: tip limbs in the latest window.
    pub k: Option<usize>,
    /// Distinct limb identities given so far.
    pub identities: usize,
    /// Per tip limb identity in the latest window: whether it was observed
    /// in the latest frame.
    pub limbs: BTreeMap<usize, bool>,
    /// The frame of the latest pose.
    pub frame: Option<usize>,
    /// Window Spines computed so far.
    pub windows: u64,
    /// Time the latest window Spine took, ms.
    pub window_ms: Option<f64>,
    /// Skeletons kept for the session's final Spine.
    pub session_frames: usize,
}

#[derive(Default)]
struct State {
    window: VecDeque<Skeleton>,
    session: Vec<Skeleton>,
    session_dropped: usize,
    run: Option<(usize, usize)>,
    reference: Option<(usize, usize)>,
    building: bool,
    last_build: Option<Instant>,
    windows: u64,
    window_ms: Option<f64>,
    /// Per window frame, per skeleton tip: the identity it was given.
    ids: HashMap<usize, Vec<Option<usize>>>,
    next_id: usize,
    pose: Option<OnlinePose>,
    error: Option<String>,
}

/// The online Spine (a [`FrameTap`] keyed `spine`).
pub struct OnlineSpine {
    config: OnlineSpineConfig,
    builder: SpineBuilder,
    fps: f64,
    units: String,
    state: Mutex<State>,
}

/// Sorted containers of skeletons (the window and the session).
trait InsertAt {
    fn position_of(&self, frame: usize) -> Result<usize, usize>;
    fn replace_at(&mut self, i: usize, s: Skeleton);
    fn insert_at(&mut self, i: usize, s: Skeleton);

    /// Insert `s` in frame order, replacing a skeleton of the same frame.
    fn insert_sorted(&mut self, s: Skeleton) {
        match self.position_of(s.frame) {
            Ok(i) => self.replace_at(i, s),
            Err(i) => self.insert_at(i, s),
        }
    }
}

impl InsertAt for Vec<Skeleton> {
    fn position_of(&self, frame: usize) -> Result<usize, usize> {
        self.binary_search_by_key(&frame, |s| s.frame)
    }
    fn replace_at(&mut self, i: usize, s: Skeleton) {
        self[i] = s;
    }
    fn insert_at(&mut self, i: usize, s: Skeleton) {
        self.insert(i, s);
    }
}

impl InsertAt for VecDeque<Skeleton> {
    fn position_of(&self, frame: usize) -> Result<usize, usize> {
        self.binary_search_by_key(&frame, |s| s.frame)
    }
    fn replace_at(&mut self, i: usize, s: Skeleton) {
        self[i] = s;
    }
    fn insert_at(&mut self, i: usize, s: Skeleton) {
        self.insert(i, s);
    }
}

/// Identities for the tip limbs of `out` (window frames `frames`) from the
/// identities `previous` gave the same skeleton tips: a majority vote,
/// one-to-one; limbs without a vote get fresh ids from `next_id`.
fn carry_identities(
    out: &SpineOutput,
    previous: &HashMap<usize, Vec<Option<usize>>>,
    next_id: &mut usize,
) -> HashMap<usize, usize> {
    let mut votes: HashMap<(usize, usize), usize> = HashMap::new();
    for (k, labels) in out.tip_limbs.iter().enumerate() {
        let frame = out.spine.frame_indices[k];
        let Some(old) = previous.get(&frame) else {
            continue;
        };
        for (tip, limb) in labels.iter().enumerate() {
            if let (Some(limb), Some(Some(id))) = (limb, old.get(tip)) {
                *votes.entry((*limb, *id)).or_insert(0) += 1;
            }
        }
    }
    let mut ranked: Vec<((usize, usize), usize)> = votes.into_iter().collect();
    // Most votes first; ties by limb then id, so the result is deterministic.
    ranked.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let mut map = HashMap::new();
    let mut used = std::collections::HashSet::new();
    for ((limb, id), _) in ranked {
        if !map.contains_key(&limb) && !used.contains(&id) {
            map.insert(limb, id);
            used.insert(id);
        }
    }
    for limb in out.spine.tip_limbs() {
        map.entry(limb).or_insert_with(|| {
            *next_id += 1;
            *next_id - 1
        });
    }
    map
}

impl OnlineSpine {
    /// An online Spine for a capture at `fps`, positions in `units`.
    pub fn new(config: OnlineSpineConfig, fps: f64, units: &str) -> Result<Self, OnlineSpineError> {
        let builder = SpineBuilder::new(config.spine.clone())?;
        if config.window < config.spine.min_run.max(2) {
            return Err(OnlineSpineError::Config {
                key: "window",
                value: config.window,
                reason: "must hold at least spine.min_run (and 2) frames",
            });
        }
        if config.agree == 0 {
            return Err(OnlineSpineError::Config {
                key: "agree",
                value: 0,
                reason: "must be at least 1 frame",
            });
        }
        if !(fps.is_finite() && fps > 0.0) {
            return Err(SpineError::BadFps(fps).into());
        }
        Ok(Self {
            config,
            builder,
            fps,
            units: units.to_string(),
            state: Mutex::new(State::default()),
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Add one frame's skeleton (any order); recompute the window Spine
    /// when due. Called by [`FrameTap::frame_set`].
    pub fn push(&self, skeleton: Skeleton) {
        let window = {
            let mut s = self.lock();
            let tips = skeleton.tips.len();
            if s.reference.is_none() {
                s.run = match s.run {
                    Some((t, n)) if t == tips => Some((t, n + 1)),
                    _ => Some((tips, 1)),
                };
                if let Some((t, n)) = s.run
                    && t > 0
                    && n >= self.config.agree
                {
                    // The middle of the agreeing run (thesis 3.3).
                    let middle = skeleton.frame.saturating_sub(self.config.agree / 2);
                    s.reference = Some((middle, t));
                    tracing::info!(
                        "online spine: reference frame {middle}, |E_t| = {t} in {n} consecutive frames"
                    );
                }
            }
            if s.session.len() < self.config.max_session_frames {
                s.session.insert_sorted(skeleton.clone());
            } else {
                s.session_dropped += 1;
            }
            s.window.insert_sorted(skeleton);
            while s.window.len() > self.config.window {
                s.window.pop_front();
            }
            let due = s
                .last_build
                .is_none_or(|t| t.elapsed() >= Duration::from_millis(self.config.interval_ms));
            if s.reference.is_none()
                || s.building
                || !due
                || s.window.len() < self.config.spine.min_run
            {
                return;
            }
            s.building = true;
            s.last_build = Some(Instant::now());
            s.window.iter().cloned().collect::<Vec<_>>()
        };
        let t = Instant::now();
        let built = self.builder.process(&window, self.fps, &self.units);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        let mut s = self.lock();
        s.building = false;
        s.windows += 1;
        s.window_ms = Some(ms);
        match built {
            Ok(out) => {
                let mut next_id = s.next_id;
                let map = carry_identities(&out, &s.ids, &mut next_id);
                s.next_id = next_id;
                s.ids = out
                    .tip_limbs
                    .iter()
                    .enumerate()
                    .map(|(k, labels)| {
                        let ids = labels
                            .iter()
                            .map(|l| l.and_then(|l| map.get(&l).copied()))
                            .collect();
                        (out.spine.frame_indices[k], ids)
                    })
                    .collect();
                if let Some(pose) = out.spine.poses.last() {
                    let tips = out.spine.tip_limbs();
                    s.pose = Some(OnlinePose {
                        frame: pose.frame,
                        k: tips.len(),
                        limbs: pose
                            .limbs
                            .iter()
                            .map(|l| OnlineLimb {
                                id: tips
                                    .contains(&l.id)
                                    .then(|| map.get(&l.id).copied())
                                    .flatten(),
                                observed: l.observed,
                                nodes: l.nodes.clone(),
                            })
                            .collect(),
                    });
                }
                s.error = None;
            }
            Err(e) => {
                tracing::debug!("online spine: window: {e}");
                s.error = Some(e.to_string());
            }
        }
    }

    /// The latest pose (limbs with their identities), once tracking.
    pub fn pose(&self) -> Option<OnlinePose> {
        self.lock().pose.clone()
    }

    /// The section of `GET /status`.
    pub fn summary(&self) -> OnlineSpineStatus {
        let s = self.lock();
        let pose = s.pose.as_ref();
        OnlineSpineStatus {
            state: match (&s.reference, &s.error) {
                (None, _) => "waiting for a reference".into(),
                (Some(_), Some(e)) => e.clone(),
                (Some(_), None) if pose.is_none() => "establishing".into(),
                (Some(_), None) => "tracking".into(),
            },
            reference_frame: s.reference.map(|r| r.0),
            reference_tips: s.reference.map(|r| r.1),
            k: pose.map(|p| p.k),
            identities: s.next_id,
            limbs: pose
                .map(|p| {
                    p.limbs
                        .iter()
                        .filter_map(|l| l.id.map(|id| (id, l.observed)))
                        .collect()
                })
                .unwrap_or_default(),
            frame: pose.map(|p| p.frame),
            windows: s.windows,
            window_ms: s.window_ms,
            session_frames: s.session.len(),
        }
    }

    /// Start a new session: forget the skeletons kept for the previous
    /// one (identities carry on).
    pub fn begin_session(&self) {
        let mut s = self.lock();
        s.session.clear();
        s.session_dropped = 0;
    }

    /// The skeletons of the session so far, in frame order (taken: the
    /// next session starts empty).
    pub fn take_session(&self) -> Vec<Skeleton> {
        let mut s = self.lock();
        if s.session_dropped > 0 {
            tracing::warn!(
                "online spine: {} skeletons beyond max_session_frames were not kept",
                s.session_dropped
            );
        }
        s.session_dropped = 0;
        std::mem::take(&mut s.session)
    }

    /// The final offline Spine of `skeletons` (thesis 3.3-3.4, the very
    /// stage `vocap process` runs), written as `out/spine.json` with each
    /// frame's `out/skeletons/<i>.json` (docs/FORMATS.md 3), so `vocap export
    /// out` reads it.
    pub fn write_final(
        &self,
        skeletons: &[Skeleton],
        out: &Path,
    ) -> Result<SpineOutput, OnlineSpineError> {
        let dir = out.join("skeletons");
        std::fs::create_dir_all(&dir).map_err(|source| OnlineSpineError::Dir {
            path: dir.clone(),
            source,
        })?;
        for s in skeletons {
            write_skeleton(&skeleton_path(out, s.frame), s)
                .map_err(|e| OnlineSpineError::Skeleton(Box::new(e)))?;
        }
        let built = self.builder.process(skeletons, self.fps, &self.units)?;
        write_spine_json(&out.join("spine.json"), &built.spine)?;
        Ok(built)
    }
}

impl FrameTap for OnlineSpine {
    fn key(&self) -> &'static str {
        "spine"
    }

    fn frame_set(&self, _set: &FrameSet, products: Option<&FrameProducts>) {
        if let Some(skeleton) = products.and_then(|p| p.skeleton.clone()) {
            self.push(skeleton);
        }
    }

    fn status(&self) -> Option<serde_json::Value> {
        serde_json::to_value(self.summary()).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::synthetic::creature::{Creature, CreatureKind};
    use crate::spine::synthetic::{TruthSkeletonOptions, truth_skeleton};

    fn skeletons(kind: CreatureKind, frames: usize) -> Vec<Skeleton> {
        let creature = Creature::new(kind, 1.0).unwrap();
        (0..frames)
            .map(|f| {
                let pose = creature.pose(f as f64 / 30.0);
                truth_skeleton(&pose, f, &TruthSkeletonOptions::default()).skeleton
            })
            .collect()
    }

    fn online() -> OnlineSpine {
        let config = OnlineSpineConfig {
            interval_ms: 0,
            window: 12,
            ..OnlineSpineConfig::default()
        };
        OnlineSpine::new(config, 30.0, "m").unwrap()
    }

    /// The identity of the limb whose latest tip is nearest `p`.
    fn id_near(pose: &OnlinePose, p: [f64; 3]) -> Option<usize> {
        pose.limbs
            .iter()
            .filter(|l| l.id.is_some())
            .min_by(|a, b| {
                let d = |l: &OnlineLimb| {
                    let q = l.nodes.last().unwrap();
                    (0..3).map(|k| (q[k] - p[k]).powi(2)).sum::<f64>()
                };
                d(a).total_cmp(&d(b))
            })
            .and_then(|l| l.id)
    }

    #[test]
    fn the_starfish_keeps_five_limb_identities_while_it_moves() {
        let all = skeletons(CreatureKind::Starfish, 90);
        let spine = online();
        let mut first: Option<Vec<(usize, [f64; 3])>> = None;
        let mut checked = 0;
        for s in &all {
            spine.push(s.clone());
            let Some(pose) = spine.pose() else { continue };
            assert_eq!(pose.k, 5, "frame {}: K", pose.frame);
            // Each identity's tip, followed through the frames.
            let tips: Vec<(usize, [f64; 3])> = pose
                .limbs
                .iter()
                .filter_map(|l| Some((l.id?, *l.nodes.last()?)))
                .collect();
            match &first {
                None => first = Some(tips),
                Some(prev) => {
                    for (id, p) in prev {
                        assert_eq!(
                            id_near(&pose, *p),
                            Some(*id),
                            "frame {}: limb {id} kept its identity",
                            pose.frame
                        );
                    }
                    first = Some(tips);
                    checked += 1;
                }
            }
        }
        assert!(checked > 30, "tracked through the sequence ({checked})");
        let status = spine.summary();
        assert_eq!(status.state, "tracking");
        assert_eq!(status.identities, 5, "no limb was given a second id");
        assert_eq!(status.reference_tips, Some(5));
    }

    #[test]
    fn nothing_is_tracked_before_the_tip_counts_agree() {
        let all = skeletons(CreatureKind::Starfish, 3);
        let spine = online();
        for s in all {
            spine.push(s);
        }
        assert!(spine.pose().is_none());
        assert_eq!(spine.summary().state, "waiting for a reference");
    }

    #[test]
    fn out_of_order_frames_are_kept_in_order_for_the_final_spine() {
        let mut all = skeletons(CreatureKind::Starfish, 20);
        all.swap(3, 4);
        all.swap(10, 12);
        let spine = online();
        for s in &all {
            spine.push(s.clone());
        }
        let session = spine.take_session();
        assert_eq!(session.len(), 20);
        assert!(session.windows(2).all(|w| w[0].frame < w[1].frame));
        let dir = tempfile::tempdir().unwrap();
        let out = spine.write_final(&session, dir.path()).unwrap();
        assert_eq!(out.spine.tip_limbs().len(), 5);
        assert!(dir.path().join("spine.json").is_file());
        assert!(skeleton_path(dir.path(), 19).is_file());
        assert!(spine.take_session().is_empty(), "taken");
    }

    #[test]
    fn a_window_smaller_than_min_run_is_refused_naming_the_key() {
        let config = OnlineSpineConfig {
            window: 2,
            ..OnlineSpineConfig::default()
        };
        let err = OnlineSpine::new(config, 30.0, "m").err().unwrap();
        assert!(err.to_string().contains("`window`"), "{err}");
    }
}
