//! Recording the synthetic stage as an ordinary session directory
//! (FORMATS.md section 1) with its ground truth beside it (section 4):
//! what `vocap synth` and `vocap demo` write.

use super::creature::{Creature, CreatureError, CreatureKind};
use super::render::Renderer;
use super::stage::{StageConfig, StageError, stage_cameras};
use super::truth::{Truth, TruthError};
use crate::session::{
    Calibration, CalibrationMetadata, ManifestCamera, SessionError, SessionInfo, SessionManifest,
    SessionWriter,
};
use indicatif::{ProgressBar, ProgressStyle};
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
    /// The camera stage (count, resolution, ring, volume, seed).
    pub stage: StageConfig,
    /// Frames rendered with the subject absent before it appears: frames
    /// `0..empty_frames` show the empty stage and are listed as the
    /// manifest's `empty_frames` (their temporal median is a background,
    /// thesis 4.2); the creature's clock starts at frame `empty_frames`.
    pub empty_frames: usize,
    /// Write the clean plates `background/<cam>.png` (default true).
    pub backgrounds: bool,
    /// Show a progress bar on stderr.
    pub progress: bool,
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
            progress: false,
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
}

impl SynthReport {
    /// Rendering throughput, frame sets per second.
    pub fn render_rate(&self) -> f64 {
        self.frames as f64 / self.render_s.max(1e-9)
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
                "  empty stage        frames 0..{} (subject absent)",
                self.empty_frames - 1
            )?;
        }
        let hist: Vec<String> = self
            .visible_tips
            .iter()
            .map(|(t, n)| format!("{t} tips: {n} frames"))
            .collect();
        writeln!(f, "  true visible tips  {}", hist.join(", "))?;
        writeln!(f, "  setup              {:>7.2} s", self.setup_s)?;
        writeln!(
            f,
            "  render             {:>7.2} s  ({:.1} frame sets/s)",
            self.render_s,
            self.render_rate()
        )?;
        writeln!(f, "  encode + write     {:>7.2} s", self.write_s)?;
        writeln!(f, "  session            {}", self.session_dir.display())?;
        write!(f, "  truth              {}", self.truth_path.display())
    }
}

/// The truth file of a session directory: `<dir>.truth.json` beside it
/// (FORMATS.md 4: never inside the session).
pub fn truth_path(session_dir: &Path) -> PathBuf {
    let name = session_dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "session".into());
    session_dir.with_file_name(format!("{name}.truth.json"))
}

/// Render `options` into a new session directory `dir` (which must not
/// hold a session yet) and write its truth beside it.
pub fn synthesize_session(options: &SynthOptions, dir: &Path) -> Result<SynthReport, SynthError> {
    if options.frames == 0 {
        return Err(SynthError::Options("frames must be at least 1".into()));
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
    let setup = Instant::now();
    let creature = Creature::new(options.creature, options.scale)?;
    let cameras = stage_cameras(&options.stage)?;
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
        cameras: cameras
            .iter()
            .map(|c| ManifestCamera {
                name: c.name.clone(),
                width: c.width,
                height: c.height,
            })
            .collect(),
        volume: Some(options.stage.volume),
    };
    let writer = SessionWriter::create(dir, &manifest, &calibration)?;
    let renderer = Renderer::new(cameras, options.stage.seed);
    let n_cams = renderer.cameras().len();
    let setup_s = setup.elapsed().as_secs_f64();

    let mut write_s = 0.0;
    let started = Instant::now();
    (0..n_cams).into_par_iter().try_for_each(|c| {
        if !options.backgrounds {
            return Ok(());
        }
        writer
            .write_background(c, &renderer.clean_plate(c, options.stage.seed))
            .map(drop)
    })?;
    write_s += started.elapsed().as_secs_f64();

    let bar = if options.progress {
        let bar = ProgressBar::new(options.frames as u64);
        bar.set_style(
            ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} frame sets ({eta})")
                .expect("valid template")
                .progress_chars("=> "),
        );
        bar.set_prefix("rendering");
        bar
    } else {
        ProgressBar::hidden()
    };

    let mut render_s = 0.0;
    let mut poses = Vec::with_capacity(options.frames);
    for i in 0..options.frames {
        let subject = i >= options.empty_frames;
        let pose = creature.pose((i as f64 - options.empty_frames as f64) / options.fps);
        let t = Instant::now();
        let bones: &[_] = if subject { &pose.bones } else { &[] };
        let images = renderer.render_frame_set(bones, i);
        render_s += t.elapsed().as_secs_f64();
        let t = Instant::now();
        images
            .par_iter()
            .enumerate()
            .try_for_each(|(c, image)| writer.write_frame(c, i, image).map(drop))?;
        write_s += t.elapsed().as_secs_f64();
        if subject {
            poses.push((i, pose));
        }
        bar.inc(1);
    }
    bar.finish_and_clear();

    let mut hist = std::collections::BTreeMap::new();
    for (_, pose) in &poses {
        *hist.entry(pose.visible_tips()).or_insert(0usize) += 1;
    }
    let truth = Truth::new(&creature, options.fps, poses);
    let truth_file = truth_path(dir);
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
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_goes_beside_the_session() {
        assert_eq!(
            truth_path(Path::new("/data/camel-walk")),
            PathBuf::from("/data/camel-walk.truth.json")
        );
        assert_eq!(
            truth_path(Path::new("out/s1/")),
            PathBuf::from("out/s1.truth.json")
        );
    }
}
