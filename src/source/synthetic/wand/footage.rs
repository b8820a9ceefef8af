//! What every synthetic calibration footage shares (wand, checkerboard):
//! the session with its perturbed prior `calibration.toml` inside, the true
//! calibration and the target's truth beside it, the frame sets, and the
//! report `vocap synth --calibration` prints.

use super::{PriorError, calibration_truth_path, prior_cameras};
use crate::geometry::Camera;
use crate::session::{
    Calibration, CalibrationMetadata, ManifestCamera, SessionError, SessionInfo, SessionManifest,
    SessionWriter,
};
use crate::source::synthetic::recording::{SynthError, truth_path};
use crate::source::synthetic::stage::{StageConfig, stage_cameras};
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What a synthetic calibration session is: the target's name (in
/// messages and the session name), the stage, how far the prior
/// calibration is off, and the frame count and rate.
pub(crate) struct FootagePlan<'a> {
    /// The target in messages ("wand", "checkerboard").
    pub what: &'a str,
    /// The session is named `synthetic-<name>`.
    pub name: &'a str,
    /// The report's heading: the target and its size (e.g. `wand (0.5 m)`).
    pub title: String,
    /// The stage the footage is rendered on.
    pub stage: &'a StageConfig,
    /// How far the session's prior `calibration.toml` is off the truth.
    pub prior: &'a PriorError,
    /// Frame sets to render (at least 2).
    pub frames: usize,
    /// Frame rate, frames per second.
    pub fps: f64,
}

/// What a synthetic calibration footage (wand, checkerboard) wrote, and
/// how long it took: the summary `vocap synth --calibration` prints.
#[derive(Debug, Clone)]
pub struct FootageReport {
    /// The target and its size, e.g. `wand (0.5 m)`.
    pub title: String,
    /// The session directory.
    pub session_dir: PathBuf,
    /// The target's truth (`<session>.truth.json`).
    pub truth_path: PathBuf,
    /// The true calibration (`<session>.calibration-truth.toml`).
    pub calibration_truth_path: PathBuf,
    /// Frame sets written.
    pub frames: usize,
    /// Cameras.
    pub cameras: usize,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Seconds spent rendering.
    pub render_s: f64,
    /// Seconds spent encoding and writing images.
    pub write_s: f64,
    /// Bytes of images written.
    pub bytes: u64,
}

impl fmt::Display for FootageReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "synthetic {}: {} frame sets x {} cameras at {}x{}",
            self.title, self.frames, self.cameras, self.width, self.height
        )?;
        writeln!(
            f,
            "  render             {:>7.2} s  ({:.1} frame sets/s)",
            self.render_s,
            self.frames as f64 / self.render_s.max(1e-9)
        )?;
        writeln!(
            f,
            "  encode + write     {:>7.2} s  ({:.0} MB)",
            self.write_s,
            self.bytes as f64 / 1e6
        )?;
        writeln!(f, "  session            {}", self.session_dir.display())?;
        writeln!(
            f,
            "  true calibration   {}",
            self.calibration_truth_path.display()
        )?;
        write!(f, "  target truth       {}", self.truth_path.display())
    }
}

/// The session part shared by every synthetic calibration footage (wand,
/// checkerboard): checks the frame count and rate, writes the session with
/// a perturbed *prior* calibration inside and the true calibration beside
/// it, and writes the frame sets that `make_render(true cameras, seed)`
/// renders, frame set by frame set, then the target's truth by
/// `save_truth(<session>.truth.json)`. The caller validates its own target
/// first.
pub(crate) fn write_calibration_footage<R, F>(
    plan: &FootagePlan<'_>,
    dir: &Path,
    make_render: impl FnOnce(Vec<Camera>, u64) -> F,
    save_truth: impl FnOnce(&Path) -> Result<(), SynthError>,
    on_frame: &dyn Fn(usize),
) -> Result<FootageReport, SynthError>
where
    F: Fn(usize) -> R,
    R: AsRef<[image::RgbImage]>,
{
    if plan.frames < 2 {
        return Err(SynthError::Options(format!(
            "a {} calibration needs at least 2 frames, got {}",
            plan.what, plan.frames
        )));
    }
    if !(plan.fps.is_finite() && plan.fps > 0.0) {
        return Err(SynthError::Options(format!(
            "fps must be positive, got {}",
            plan.fps
        )));
    }
    plan.stage.validate()?;
    let no_room = || SynthError::Options(format!("{} cannot hold a session", dir.display()));
    let truth_file = truth_path(dir).ok_or_else(no_room)?;
    let calibration_file = calibration_truth_path(dir).ok_or_else(no_room)?;

    let truth_cameras = stage_cameras(plan.stage)?;
    let seed = plan.stage.seed;
    let prior = Calibration {
        cameras: prior_cameras(&truth_cameras, plan.prior, seed),
        metadata: CalibrationMetadata {
            adjusted: Some(false),
            error: None,
            extra: Default::default(),
        },
    };
    let manifest = SessionManifest {
        session: SessionInfo {
            name: format!("synthetic-{}", plan.name),
            fps: plan.fps,
            frames: Some(plan.frames),
            units: "m".into(),
            empty_frames: None,
        },
        cameras: truth_cameras.iter().map(ManifestCamera::of).collect(),
        volume: Some(plan.stage.volume),
    };
    let writer = SessionWriter::create(dir, &manifest, &prior)?;
    Calibration {
        cameras: truth_cameras.clone(),
        metadata: CalibrationMetadata {
            adjusted: Some(false),
            error: Some(0.0),
            extra: Default::default(),
        },
    }
    .save(&calibration_file)
    .map_err(SessionError::from)?;
    let cameras = truth_cameras.len();
    let render = make_render(truth_cameras, seed);

    let (mut render_s, mut write_s, mut bytes) = (0.0, 0.0, 0u64);
    for i in 0..plan.frames {
        let t = Instant::now();
        let images = render(i);
        render_s += t.elapsed().as_secs_f64();
        let t = Instant::now();
        bytes += writer.write_frame_set(i, images.as_ref())?;
        write_s += t.elapsed().as_secs_f64();
        on_frame(i + 1);
    }
    tracing::info!(
        "wrote {} {} frame sets of {} cameras to {}",
        plan.frames,
        plan.what,
        cameras,
        dir.display()
    );
    save_truth(&truth_file)?;
    Ok(FootageReport {
        title: plan.title.clone(),
        session_dir: dir.to_path_buf(),
        truth_path: truth_file,
        calibration_truth_path: calibration_file,
        frames: plan.frames,
        cameras,
        width: plan.stage.width,
        height: plan.stage.height,
        render_s,
        write_s,
        bytes,
    })
}
