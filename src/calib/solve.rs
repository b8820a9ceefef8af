//! The wand calibration solver (thesis 4.2): from every
//! camera's wand detections and prior intrinsics to calibrated cameras and a
//! report. One round ([`super::round`]) initializes and bundle-adjusts a set
//! of cameras; this module checks the input, flags cameras whose error
//! stands out (twice the rig's median, or over an absolute `max_rms`, the
//! thesis' cut being 0.2 px, section 4.2) and, with `exclude`, drops them
//! and solves again.

use super::prepare::Prepared;
use super::report::CalibrationReport;
use super::round::solve_round;
use super::world::{move_cameras, wand_points_frame};
use super::{CalibError, WandObservations};
use crate::geometry::Camera;
use crate::geometry::align::umeyama;
use crate::session::calibration::{Calibration, CalibrationMetadata};
use serde::{Deserialize, Serialize};

pub use super::world::WorldFrame;

/// Options of the wand calibration. Every field has a default
/// (`WandOptions::default()`), documented on the field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct WandOptions {
    /// Refine each camera's fx, fy, cx, cy (and k1, k2 with
    /// `refine_distortion`) after a first solve of the extrinsics alone.
    /// Default false: the prior intrinsics are kept.
    pub refine_intrinsics: bool,
    /// With `refine_intrinsics`, also refine the radial distortion k1, k2.
    /// Default true.
    pub refine_distortion: bool,
    /// Flag a camera whose RMS error exceeds this many pixels (the thesis
    /// cut is 0.2). Default `None`: only the relative test (twice the
    /// rig's median camera RMS) flags.
    pub max_rms: Option<f64>,
    /// Drop flagged cameras (and cameras that never saw the wand) and solve
    /// again. Default false: flagged cameras are reported, a camera that
    /// never saw the wand is an error.
    pub exclude: bool,
    /// Fraction of the frames left out of the solve for the validation
    /// error, spread evenly over the sequence (0 to 0.5). Default 0.1.
    pub holdout_fraction: f64,
    /// The world frame of the result. Default: the first camera.
    pub world_frame: WorldFrame,
    /// Huber threshold of the robust loss on a marker's pixel error,
    /// pixels. Default 1.0.
    pub huber_px: f64,
    /// After convergence, marker observations further than this many
    /// (robustly estimated, per axis) standard deviations from their
    /// projection are rejected and the solve repeated. Default 5.0.
    pub outlier_sigma: f64,
    /// Frames two cameras must share to link them in the co-observation
    /// graph (and to initialize one from the other). Default 10.
    pub min_shared_frames: usize,
    /// Levenberg-Marquardt iteration limit per round. Default 100.
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this
    /// fraction. Default 1e-8 (tighter changes no figure of the synthetic
    /// stage at 0.3 px noise, it only adds iterations).
    pub tolerance: f64,
    /// Decide each detection's marker order against the current estimate
    /// (tolerates detectors that swap the two markers now and then).
    /// Default true; always on for equal markers
    /// ([`super::MarkerKind::Equal`]), whose order no detector gives.
    pub resolve_swaps: bool,
}

impl Default for WandOptions {
    fn default() -> Self {
        Self {
            refine_intrinsics: false,
            refine_distortion: true,
            max_rms: None,
            exclude: false,
            holdout_fraction: 0.1,
            world_frame: WorldFrame::FirstCamera,
            huber_px: 1.0,
            outlier_sigma: 5.0,
            min_shared_frames: 10,
            max_iterations: 100,
            tolerance: 1e-8,
            resolve_swaps: true,
        }
    }
}

impl WandOptions {
    /// Check every field's range.
    pub fn validate(&self) -> Result<(), CalibError> {
        let bad = |field, problem: String| Err(CalibError::Option { field, problem });
        if !(0.0..=0.5).contains(&self.holdout_fraction) {
            return bad(
                "holdout_fraction",
                format!("{} is not within [0, 0.5]", self.holdout_fraction),
            );
        }
        if let Some(m) = self.max_rms
            && !(m.is_finite() && m > 0.0)
        {
            return bad("max_rms", format!("{m} is not a positive number of pixels"));
        }
        if !(self.huber_px.is_finite() && self.huber_px > 0.0) {
            return bad(
                "huber_px",
                format!("{} is not a positive number of pixels", self.huber_px),
            );
        }
        if !(self.outlier_sigma.is_finite() && self.outlier_sigma >= 2.0) {
            return bad(
                "outlier_sigma",
                format!("{} must be at least 2", self.outlier_sigma),
            );
        }
        if self.min_shared_frames < 5 {
            return bad(
                "min_shared_frames",
                format!("{} must be at least 5", self.min_shared_frames),
            );
        }
        if self.max_iterations == 0 {
            return bad("max_iterations", "must be at least 1".into());
        }
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return bad(
                "tolerance",
                format!("{} is not a non-negative number", self.tolerance),
            );
        }
        Ok(())
    }
}

/// The result of a wand calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct WandSolution {
    /// The calibrated cameras, in the observations' order, excluded ones
    /// left out; world frame per [`WandOptions::world_frame`], session
    /// units (those of the wand length).
    pub cameras: Vec<Camera>,
    /// The figures of the final solve.
    pub report: CalibrationReport,
    /// Names of the cameras left out (never saw the wand, or flagged and
    /// excluded).
    pub excluded: Vec<String>,
}

impl WandSolution {
    /// The solution as an anipose calibration: the cameras and
    /// `[metadata] adjusted = true, error = <rig RMS px>`.
    pub fn calibration(&self) -> Calibration {
        adjusted_calibration(&self.cameras, self.report.rms_px)
    }
}

/// An anipose calibration of solved cameras: `[metadata] adjusted = true,
/// error = <rig RMS px>` (shared by the wand and board solutions).
pub(crate) fn adjusted_calibration(cameras: &[Camera], rms_px: f64) -> Calibration {
    Calibration {
        cameras: cameras.to_vec(),
        metadata: CalibrationMetadata {
            adjusted: Some(true),
            error: Some(rms_px),
            extra: toml::Table::new(),
        },
    }
}

/// Calibrate the cameras of `obs` from their wand detections (thesis 4.2:
/// Levenberg-Marquardt over a wand waved in front of all cameras). `prior`
/// holds one camera per `obs.cameras` entry, same order: its intrinsics
/// start (or, without `refine_intrinsics`, fix) the solve; its extrinsics
/// are used only for [`WorldFrame::Prior`]. Deterministic.
///
/// Errors name the cameras concerned: shapes that disagree, unusable prior
/// intrinsics, a camera that never saw the wand (unless `exclude`), a rig
/// whose co-observation graph splits, a wand that hardly moved, a pair
/// whose relative pose cannot be found.
pub fn solve_wand(
    obs: &WandObservations,
    prior: &[Camera],
    options: &WandOptions,
) -> Result<WandSolution, CalibError> {
    options.validate()?;
    let prepared = Prepared::new(obs, prior)?;
    if let WorldFrame::WandPoints {
        origin,
        x_axis,
        xy_plane,
    } = options.world_frame
    {
        for f in [origin, x_axis, xy_plane] {
            if !obs.frames.contains(&f) {
                return Err(CalibError::WorldFrame {
                    problem: format!(
                        "frame {f} (a wand point) is not among the footage's {} frames ({}..={})",
                        obs.frames.len(),
                        obs.frames.first().copied().unwrap_or(0),
                        obs.frames.last().copied().unwrap_or(0)
                    ),
                });
            }
        }
    }
    let mut excluded = Vec::new();
    let mut active = Vec::new();
    for (c, name) in obs.cameras.iter().enumerate() {
        if prepared.detection_count(c) > 0 {
            active.push(c);
        } else if options.exclude {
            tracing::warn!(camera = %name, "never saw the wand: excluded");
            excluded.push(name.clone());
        } else {
            return Err(CalibError::NeverSaw {
                camera: name.clone(),
            });
        }
    }
    require_two_cameras(&active, obs)?;
    let mut round = solve_round(&prepared, prior, &active, options)?;
    let mut iterations = round.report.iterations;
    round.report.flag(options.max_rms);
    let flagged: Vec<usize> = round
        .report
        .cameras
        .iter()
        .zip(&active)
        .filter(|(r, _)| r.flagged)
        .map(|(_, &c)| c)
        .collect();
    if options.exclude && !flagged.is_empty() {
        if flagged.len() == active.len() {
            return Err(CalibError::AllFlagged {
                cameras: flagged
                    .iter()
                    .map(|&c| obs.cameras[c].clone())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        for &c in &flagged {
            tracing::warn!(camera = %obs.cameras[c], "flagged: excluded, solving again");
            excluded.push(obs.cameras[c].clone());
        }
        active.retain(|c| !flagged.contains(c));
        require_two_cameras(&active, obs)?;
        round = solve_round(&prepared, prior, &active, options)?;
        iterations += round.report.iterations;
        round.report.flag(options.max_rms);
    }
    let mut cameras = round.cameras;
    match options.world_frame {
        WorldFrame::FirstCamera => {}
        WorldFrame::Prior => to_prior_frame(
            &mut cameras,
            &active.iter().map(|&c| prior[c].clone()).collect::<Vec<_>>(),
        )?,
        WorldFrame::WandPoints {
            origin,
            x_axis,
            xy_plane,
        } => {
            let frame = wand_points_frame(&cameras, [origin, x_axis, xy_plane], |f| {
                let k = obs.frames.iter().position(|&g| g == f);
                active
                    .iter()
                    .map(|&c| k.and_then(|k| prepared.detections[c][k]))
                    .collect()
            })?;
            move_cameras(&mut cameras, &frame);
        }
    }
    let mut report = round.report;
    report.iterations = iterations;
    excluded.sort_by_key(|name| obs.cameras.iter().position(|n| n == name));
    report.excluded = excluded.clone();
    Ok(WandSolution {
        cameras,
        report,
        excluded,
    })
}

/// One frame's two wand markers triangulated from `views` (solved camera,
/// detected marker pixels): each view's marker order is decided against
/// the others (never taken from the detector: equal markers have none),
/// and views far off the consensus are left out. `None` when fewer than
/// two views agree.
pub fn triangulate_wand_markers(
    views: &[(&Camera, [crate::geometry::Point2; 2])],
) -> Option<[crate::geometry::Point3; 2]> {
    super::init::triangulate_wand(views).map(|(markers, _)| markers)
}

/// Move the solved rig rigidly onto the prior's camera centres.
fn to_prior_frame(cameras: &mut [Camera], prior: &[Camera]) -> Result<(), CalibError> {
    let from: Vec<_> = cameras.iter().map(Camera::centre).collect();
    let to: Vec<_> = prior.iter().map(Camera::centre).collect();
    let s = umeyama(&from, &to, false).ok_or_else(|| CalibError::Option {
        field: "world_frame",
        problem: "`prior` needs the prior's camera centres, but they are collinear, \
                  coincide or are not finite"
            .into(),
    })?;
    let inv = s.rigid.inverse();
    for cam in cameras {
        cam.pose = cam.pose.compose(&inv);
    }
    Ok(())
}

/// At least two cameras must remain for a calibration; the error names the
/// ones left.
fn require_two_cameras(active: &[usize], obs: &WandObservations) -> Result<(), CalibError> {
    if active.len() < 2 {
        return Err(CalibError::TooFewCameras {
            cameras: active
                .iter()
                .map(|&c| obs.cameras[c].clone())
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    Ok(())
}
