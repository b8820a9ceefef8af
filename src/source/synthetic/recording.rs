//! Recording the synthetic stage as an ordinary session directory
//! (docs/FORMATS.md section 1) with its ground truth beside it (section 4):
//! what `vocap synth` and `vocap demo` write.

use super::creature::zoo::ZooSpec;
use super::creature::{Creature, CreatureError, CreatureKind};
use super::render::Renderer;
use super::stage::{StageConfig, StageError, stage_cameras};
use super::truth::{Truth, TruthError};
use crate::session::{
    Calibration, CalibrationMetadata, ManifestCamera, SessionError, SessionInfo, SessionManifest,
    SessionWriter,
};
use rayon::prelude::*;
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to synthesize.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthOptions {
    /// The creature.
    pub creature: CreatureKind,
    /// Enlargement of the creature about its centre on the floor.
    pub scale: f64,
    /// Number of frame sets (indices `0..frames`).
    pub frames: usize,
    /// Frames per second; frame i shows the pose at `i / fps` seconds.
    pub fps: f64,
    /// The camera stage (count, resolution, ring, volume, seed). For a zoo
    /// creature a stage whose volume, ring and camera heights are the
    /// defaults is fitted to the creature ([`StageConfig::fitted_to`]);
    /// any other stage is used as given.
    pub stage: StageConfig,
    /// Frames rendered with the subject absent: frames `0..empty_frames`
    /// show the empty stage and are listed as the manifest's `empty_frames`
    /// (their temporal median is a background, thesis 4.2). The creature's
    /// clock runs regardless: frame i always shows the pose at `i / fps`
    /// (the truth's convention), so the first visible pose is not t = 0.
    pub empty_frames: usize,
    /// Write the clean plates `background/<cam>.png` (default true).
    pub backgrounds: bool,
}

impl Default for SynthOptions {
    fn default() -> Self {
        Self {
            creature: CreatureKind::Quadruped,
            scale: 1.0,
            frames: 60,
            fps: 30.0,
            stage: StageConfig::default(),
            empty_frames: 0,
            backgrounds: true,
        }
    }
}

/// Errors while synthesizing a session.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// Bad stage configuration.
    #[error(transparent)]
    Stage(#[from] StageError),
    /// Bad creature parameters.
    #[error(transparent)]
    Creature(#[from] CreatureError),
    /// Writing the session failed.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// Writing the truth failed.
    #[error(transparent)]
    Truth(#[from] TruthError),
    /// Bad options.
    #[error("synthetic session: {0}")]
    Options(String),
    /// The creature would leave the capture volume the cameras frame.
    #[error(
        "the {creature} at scale {scale} leaves the capture volume at frame {frame} \
         (bone {bone} reaches {reach}); the stage frames {volume}: use a scale up to about {max_scale:.2}"
    )]
    OutsideVolume {
        /// Creature name.
        creature: String,
        /// Requested scale.
        scale: f64,
        /// First frame where it happens.
        frame: usize,
        /// The bone that leaves.
        bone: String,
        /// Where it reaches (world, m).
        reach: String,
        /// The capture volume.
        volume: String,
        /// The largest scale that stays inside over these frames.
        max_scale: f64,
    },
}

/// What was written, and how long it took.
#[derive(Debug, Clone)]
pub struct SynthReport {
    /// The session directory.
    pub session_dir: PathBuf,
    /// The ground truth file, beside the session directory.
    pub truth_path: PathBuf,
    /// Creature name.
    pub creature: String,
    /// Frame sets written (including empty ones).
    pub frames: usize,
    /// Of which the first ones show the empty stage.
    pub empty_frames: usize,
    /// Cameras.
    pub cameras: usize,
    /// Image size.
    pub width: u32,
    /// Image size.
    pub height: u32,
    /// Histogram of the true number of visible tips per frame:
    /// `(tips, frames)` in increasing tip count.
    pub visible_tips: Vec<(usize, usize)>,
    /// Seconds spent building the renderer (ray tables, backgrounds).
    pub setup_s: f64,
    /// Seconds spent rendering frame sets.
    pub render_s: f64,
    /// Seconds spent encoding and writing images.
    pub write_s: f64,
    /// Bytes of images written (frames and clean plates).
    pub bytes: u64,
    /// The capture volume of the stage used (fitted to a zoo creature).
    pub volume: crate::geometry::Aabb,
    /// What the zoo creature is made of (`None` for a built-in one).
    pub zoo: Option<ZooSpec>,
}

impl SynthReport {
    /// Rendering throughput, frame sets per second.
    pub fn render_rate(&self) -> f64 {
        self.frames as f64 / self.render_s.max(1e-9)
    }

    /// The histogram of true visible tips, e.g. `4 tips in 74 frames, 5 tips
    /// in 46 frames`.
    pub fn tip_histogram(&self) -> String {
        let parts: Vec<String> = self
            .visible_tips
            .iter()
            .map(|(t, n)| format!("{t} tips in {n} frames"))
            .collect();
        parts.join(", ")
    }
}

impl fmt::Display for SynthReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "synthetic {}: {} frame sets x {} cameras at {}x{}",
            self.creature, self.frames, self.cameras, self.width, self.height
        )?;
        if self.empty_frames > 0 {
            writeln!(
                f,
                "  empty stage        frames 0 to {} (subject absent)",
                self.empty_frames - 1
            )?;
        }
        writeln!(
            f,
            "  truth              {} (true number of visible limb tips)",
            self.tip_histogram()
        )?;
        writeln!(f, "  setup              {:>7.2} s", self.setup_s)?;
        writeln!(
            f,
            "  render             {:>7.2} s  ({:.1} frame sets/s)",
            self.render_s,
            self.render_rate()
        )?;
        write!(
            f,
            "  encode + write     {:>7.2} s  ({:.0} MB)",
            self.write_s,
            self.bytes as f64 / 1e6
        )
    }
}

impl SynthReport {
    /// Where the outputs are, one line each.
    pub fn outputs(&self) -> String {
        format!(
            "  session            {}\n  truth file         {}",
            self.session_dir.display(),
            self.truth_path.display()
        )
    }
}

/// The truth file of a session directory: `<dir>.truth.json` beside it
/// (docs/FORMATS.md 4: never inside the session). Relative paths such as `.`
/// are resolved against the working directory first; `None` for a
/// directory without a name (the filesystem root).
pub fn truth_path(session_dir: &Path) -> Option<PathBuf> {
    beside(session_dir, ".truth.json")
}

/// The path beside a session directory named `<dir><suffix>` (its truth
/// file, the demo's processing output): relative paths such as `.` or
/// `a/..` are resolved against the working directory first, so the result
/// is never inside the directory; `None` for the filesystem root.
pub fn beside(session_dir: &Path, suffix: &str) -> Option<PathBuf> {
    let dir = std::path::absolute(session_dir).ok()?;
    // `absolute` keeps `..` components: resolve them lexically.
    let mut clean = PathBuf::new();
    for part in dir.components() {
        match part {
            std::path::Component::ParentDir => {
                clean.pop();
            }
            std::path::Component::CurDir => {}
            other => clean.push(other),
        }
    }
    let name = clean.file_name()?.to_string_lossy().into_owned();
    Some(clean.with_file_name(format!("{name}{suffix}")))
}

/// The stage `options` ask for, fitted to `creature` when it is a zoo
/// creature and the stage's volume, ring and camera heights are the
/// defaults (see [`SynthOptions::stage`]).
pub fn stage_for(options: &SynthOptions, creature: &Creature) -> StageConfig {
    let defaults = StageConfig::default();
    let untouched = options.stage.volume == defaults.volume
        && options.stage.ring_diameter == defaults.ring_diameter
        && options.stage.camera_heights == defaults.camera_heights;
    if creature.zoo_spec().is_some() && untouched {
        options.stage.fitted_to(creature)
    } else {
        options.stage.clone()
    }
}

/// Check that every bone of `poses` stays inside `volume`; otherwise the
/// error says where it leaves and the largest scale that fits.
fn check_inside_volume(
    options: &SynthOptions,
    volume: crate::geometry::Aabb,
    poses: &[(usize, super::CreaturePose)],
) -> Result<(), SynthError> {
    let mut first: Option<(usize, String, String)> = None;
    let mut bounds = crate::geometry::Aabb::empty();
    for (i, pose) in poses {
        for bone in &pose.bones {
            let b = bone.capsule.bounding_box();
            bounds.grow(&b.min.into());
            bounds.grow(&b.max.into());
            let inside = (0..3).all(|k| b.min[k] >= volume.min[k] && b.max[k] <= volume.max[k]);
            if !inside && first.is_none() {
                let reach = format!(
                    "({:.3}, {:.3}, {:.3}) to ({:.3}, {:.3}, {:.3}) m",
                    b.min[0], b.min[1], b.min[2], b.max[0], b.max[1], b.max[2]
                );
                first = Some((*i, bone.name.clone(), reach));
            }
        }
    }
    let Some((frame, bone, reach)) = first else {
        return Ok(());
    };
    // Scaling is about the creature's centre on the floor (x, y = centre,
    // z = 0): the largest factor that keeps the bounds inside.
    let (cx, cy) = (
        0.5 * (volume.min[0] + volume.max[0]),
        0.5 * (volume.min[1] + volume.max[1]),
    );
    let mut max_scale = f64::INFINITY;
    for (k, c) in [(0, cx), (1, cy), (2, 0.0)] {
        if bounds.max[k] > c {
            max_scale = max_scale.min((volume.max[k] - c) / (bounds.max[k] - c));
        }
        if bounds.min[k] < c {
            max_scale = max_scale.min((c - volume.min[k]) / (c - bounds.min[k]));
        }
    }
    Err(SynthError::OutsideVolume {
        creature: options.creature.to_string(),
        scale: options.scale,
        frame,
        bone,
        reach,
        volume: format!(
            "({:.3}, {:.3}, {:.3}) to ({:.3}, {:.3}, {:.3}) m",
            volume.min[0],
            volume.min[1],
            volume.min[2],
            volume.max[0],
            volume.max[1],
            volume.max[2]
        ),
        max_scale: max_scale * options.scale,
    })
}

/// Render `options` into a new session directory `dir` (which must not
/// hold a session yet) and write its truth beside it. `on_frame` is called
/// after each frame set is written (with the number written so far), for
/// progress display.
pub fn synthesize_session(
    options: &SynthOptions,
    dir: &Path,
    on_frame: &dyn Fn(usize),
) -> Result<SynthReport, SynthError> {
    if options.frames == 0 {
        return Err(SynthError::Options("frames must be at least 1".into()));
    }
    if !options.backgrounds && options.empty_frames == 0 {
        return Err(SynthError::Options(
            "without clean plates the session has no background: keep them or add empty frames"
                .into(),
        ));
    }
    if options.empty_frames >= options.frames {
        return Err(SynthError::Options(format!(
            "{} empty frames leave none of the {} frames for the subject",
            options.empty_frames, options.frames
        )));
    }
    if !(options.fps.is_finite() && options.fps > 0.0) {
        return Err(SynthError::Options(format!(
            "fps must be positive, got {}",
            options.fps
        )));
    }
    let truth_file = truth_path(dir)
        .ok_or_else(|| SynthError::Options(format!("{} cannot hold a session", dir.display())))?;
    let setup = Instant::now();
    let creature = Creature::new(options.creature, options.scale)?;
    let stage = stage_for(options, &creature);
    let poses: Vec<(usize, super::CreaturePose)> = (0..options.frames)
        .map(|i| (i, creature.pose(i as f64 / options.fps)))
        .collect();
    check_inside_volume(options, stage.volume, &poses[options.empty_frames..])?;
    let cameras = stage_cameras(&stage)?;
    let calibration = Calibration {
        cameras: cameras.clone(),
        metadata: CalibrationMetadata {
            adjusted: Some(false),
            error: Some(0.0),
            extra: Default::default(),
        },
    };
    let manifest = SessionManifest {
        session: SessionInfo {
            name: format!("synthetic-{}", options.creature),
            fps: options.fps,
            frames: Some(options.frames),
            units: "m".into(),
            empty_frames: (options.empty_frames > 0).then(|| [0, options.empty_frames - 1]),
        },
        cameras: cameras.iter().map(ManifestCamera::of).collect(),
        volume: Some(stage.volume),
    };
    let writer = SessionWriter::create(dir, &manifest, &calibration)?;
    let renderer = Renderer::new(cameras, stage.seed);
    let n_cams = renderer.cameras().len();
    let setup_s = setup.elapsed().as_secs_f64();

    let mut write_s = 0.0;
    let started = Instant::now();
    let mut bytes: u64 = if options.backgrounds {
        (0..n_cams)
            .into_par_iter()
            .map(|c| {
                let path =
                    writer.write_background(c, &renderer.clean_plate(c, options.stage.seed))?;
                Ok(std::fs::metadata(path).map(|m| m.len()).unwrap_or(0))
            })
            .collect::<Result<Vec<u64>, SynthError>>()?
            .iter()
            .sum()
    } else {
        0
    };
    write_s += started.elapsed().as_secs_f64();

    let mut render_s = 0.0;
    for (i, pose) in &poses {
        let subject = *i >= options.empty_frames;
        let t = Instant::now();
        let bones: &[_] = if subject { &pose.bones } else { &[] };
        let images = renderer.render_frame_set(bones, *i);
        render_s += t.elapsed().as_secs_f64();
        let t = Instant::now();
        bytes += writer.write_frame_set(*i, &images)?;
        write_s += t.elapsed().as_secs_f64();
        on_frame(i + 1);
    }
    let poses: Vec<_> = poses.into_iter().skip(options.empty_frames).collect();

    let mut hist = std::collections::BTreeMap::new();
    for (_, pose) in &poses {
        *hist.entry(pose.visible_tips()).or_insert(0usize) += 1;
    }
    let truth = Truth::new(&creature, options.fps, poses);
    truth.save(&truth_file)?;
    tracing::info!(
        "wrote {} frame sets of {} cameras to {}",
        options.frames,
        n_cams,
        dir.display()
    );
    Ok(SynthReport {
        session_dir: dir.to_path_buf(),
        truth_path: truth_file,
        creature: options.creature.to_string(),
        frames: options.frames,
        empty_frames: options.empty_frames,
        cameras: n_cams,
        width: options.stage.width,
        height: options.stage.height,
        visible_tips: hist.into_iter().collect(),
        setup_s,
        render_s,
        write_s,
        bytes,
        volume: stage.volume,
        zoo: creature.zoo_spec().cloned(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_goes_beside_the_session() {
        assert_eq!(
            truth_path(Path::new("/data/camel-walk")),
            Some(PathBuf::from("/data/camel-walk.truth.json"))
        );
        let cwd = std::env::current_dir().unwrap();
        assert_eq!(
            truth_path(Path::new("out/s1/")),
            Some(cwd.join("out/s1.truth.json"))
        );
        // `.` and `..` name real directories: the truth goes beside them,
        // never inside.
        let here = truth_path(Path::new(".")).unwrap();
        assert_eq!(here.parent(), cwd.parent());
        assert_eq!(
            truth_path(Path::new("a/b/..")),
            Some(cwd.join("a.truth.json"))
        );
        assert_eq!(truth_path(Path::new("/")), None);
    }
}
