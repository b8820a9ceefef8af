//! Checkerboard extrinsics (thesis 4.2), pure Rust: every
//! camera's views of a planar checkerboard moved through the volume give
//! per-view board poses (a planar solvePnP, `plane`), a pose graph over
//! cameras and board poses whose home pose is the world frame, transforms
//! chained for cameras that never see that pose (`init`), then one
//! sparse Levenberg-Marquardt over every camera (extrinsics, optionally
//! intrinsics) and every board pose, the rigid board of known square side
//! fixing metric scale (`adjust`, on the bundle adjustment shared with
//! the wand). Without given intrinsics each camera's are initialized from
//! its board homographies (Zhang 2000) and refined.
//!
//! The input ([`BoardObservations`]) is what a corner detector hands over
//! (the OpenCV side, cargo feature `opencv`, or [`super::synthetic`]); the
//! result ([`BoardSolution`]) carries the same [`CalibrationReport`] as the
//! wand path, with the board-rigidity error in place of the wand score.

mod adjust;
mod init;
mod measure;
mod plane;
mod solve;

use super::CalibError;
use super::report::CalibrationReport;
use crate::geometry::{Camera, Point2, Point3, RigidTransform};
use crate::session::calibration::Calibration;
use serde::{Deserialize, Serialize};

/// A planar checkerboard: `cols` x `rows` inner corners, `square` side in
/// session units (metres on the synthetic stage). Its own frame: x along
/// the columns, y along the rows, z = x cross y, corners at z = 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoardSpec {
    /// Inner corners per row (along the board's x).
    pub cols: usize,
    /// Inner corners per column (along the board's y).
    pub rows: usize,
    /// Side of one square, session units.
    pub square: f64,
}

impl BoardSpec {
    /// Parses `"COLSxROWS:SQUARE"`, e.g. `"9x6:0.04"`: at least 2 x 2
    /// inner corners and a positive finite square side. Errors name the
    /// text and what is wrong.
    pub fn parse(text: &str) -> Result<Self, CalibError> {
        let bad = |problem: &str| CalibError::BoardSpec {
            text: text.to_string(),
            problem: problem.to_string(),
        };
        let (grid, square) = text
            .trim()
            .split_once(':')
            .ok_or_else(|| bad("no `:` before the square side"))?;
        let (cols, rows) = grid
            .split_once(['x', 'X'])
            .ok_or_else(|| bad("no `x` between columns and rows"))?;
        let count = |s: &str, what: &str| {
            s.trim()
                .parse::<usize>()
                .map_err(|_| bad(&format!("{what} `{s}` is not a whole number")))
        };
        let spec = Self {
            cols: count(cols, "columns")?,
            rows: count(rows, "rows")?,
            square: square
                .trim()
                .parse::<f64>()
                .map_err(|_| bad(&format!("square side `{square}` is not a number")))?,
        };
        spec.validate().map_err(|e| match e {
            CalibError::BoardSpec { problem, .. } => bad(&problem),
            other => other,
        })?;
        Ok(spec)
    }

    /// Check the board: at least 2 x 2 inner corners, a positive finite
    /// square side.
    pub fn validate(&self) -> Result<(), CalibError> {
        let problem = if self.cols < 2 || self.rows < 2 {
            format!(
                "{}x{} inner corners: at least 2x2 are needed",
                self.cols, self.rows
            )
        } else if !(self.square.is_finite() && self.square > 0.0) {
            format!("square side {} is not a positive length", self.square)
        } else {
            return Ok(());
        };
        Err(CalibError::BoardSpec {
            text: format!("{}x{}:{}", self.cols, self.rows, self.square),
            problem,
        })
    }

    /// Number of inner corners, `cols * rows`.
    pub fn corner_count(&self) -> usize {
        self.cols * self.rows
    }

    /// Corner positions on the board, board frame, z = 0, row-major:
    /// index `r * cols + c` at `(c * square, r * square, 0)`.
    pub fn object_points(&self) -> Vec<Point3> {
        (0..self.rows)
            .flat_map(|r| {
                (0..self.cols)
                    .map(move |c| Point3::new(c as f64 * self.square, r as f64 * self.square, 0.0))
            })
            .collect()
    }
}

/// One camera's sight of the board in one frame: all `cols * rows`
/// corners in [`BoardSpec::object_points`] order, pixels (distorted, as
/// seen in the image, pixel centres at integer coordinates).
#[derive(Debug, Clone, PartialEq)]
pub struct BoardView {
    /// The session frame (set) index.
    pub frame: usize,
    /// The corners, pixels.
    pub corners: Vec<Point2>,
}

/// Every camera's board views over a calibration sequence: the solver's
/// input.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardObservations {
    /// Camera names, in the session's order.
    pub cameras: Vec<String>,
    /// Image size per camera, pixels (width, height).
    pub image_sizes: Vec<(u32, u32)>,
    /// Per camera, its views (any frame order, each frame at most once).
    pub views: Vec<Vec<BoardView>>,
}

/// Options of the board solve. Every field has a default
/// (`BoardOptions::default()`), documented on the field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct BoardOptions {
    /// Refine each camera's fx, fy, cx, cy (and k1, k2 with
    /// `refine_distortion`) after a first solve of the extrinsics alone.
    /// Default false: given intrinsics are kept. Intrinsics initialized
    /// here (`intrinsics: None`) are always refined.
    pub refine_intrinsics: bool,
    /// With refined intrinsics, also refine the radial distortion k1, k2.
    /// Default true.
    pub refine_distortion: bool,
    /// With refined intrinsics, square pixels: one focal length per camera
    /// (fx = fy, started from their mean), physically right for sensors
    /// whose pixels are square (nearly all modern ones; check the sensor's
    /// data sheet) and one unknown fewer per camera. Default false: fx and
    /// fy refined apart, as OpenCV's `calibrateCamera` does by default.
    pub square_pixels: bool,
    /// The frame whose board pose is the world frame. Default `None`: the
    /// board's first well-seen pose (seen by the most cameras, earliest on
    /// ties).
    pub home_frame: Option<usize>,
    /// The home board lies printed face up on the floor (a floor board,
    /// [`crate::calib::world`]): the world frame is turned about the
    /// board's x so that z points up toward the cameras (origin at corner
    /// 0, x along the columns, y = z cross x, i.e. against the rows).
    /// Needs `home_frame`. Default false: the home board pose as it is
    /// (z = x cross y, into the printed face).
    pub floor: bool,
    /// Flag a camera whose RMS error exceeds this many pixels (the thesis
    /// cut is 0.2). Default `None`: only the relative test (twice the
    /// rig's median camera RMS) flags.
    pub max_rms: Option<f64>,
    /// Drop flagged cameras and solve again. Default false: flagged
    /// cameras are reported.
    pub exclude: bool,
    /// Fraction of the frames seen by two cameras or more left out of the
    /// solve for the validation error, spread evenly (0 to 0.5; the home
    /// frame is never held out). Default 0.1.
    pub holdout_fraction: f64,
    /// Huber threshold of the robust loss on a corner's pixel error,
    /// pixels. Default 1.0.
    pub huber_px: f64,
    /// After convergence, views whose RMS error exceeds this many robust
    /// standard deviations (per axis) of the corner errors are rejected
    /// and the solve repeated. Default 5.0.
    pub outlier_sigma: f64,
    /// Board frames two cameras must share to link them in the pose graph.
    /// Default 2.
    pub min_shared_views: usize,
    /// Levenberg-Marquardt iteration limit per adjustment. Default 100.
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this
    /// fraction. Default 1e-9.
    pub tolerance: f64,
}

impl Default for BoardOptions {
    fn default() -> Self {
        Self {
            refine_intrinsics: false,
            refine_distortion: true,
            square_pixels: false,
            home_frame: None,
            floor: false,
            max_rms: None,
            exclude: false,
            holdout_fraction: 0.1,
            huber_px: 1.0,
            outlier_sigma: 5.0,
            min_shared_views: 2,
            max_iterations: 100,
            tolerance: 1e-9,
        }
    }
}

impl BoardOptions {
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
        if self.floor && self.home_frame.is_none() {
            return bad(
                "floor",
                "needs `home_frame`: the frame in which the board lies on the floor".into(),
            );
        }
        if self.min_shared_views == 0 {
            return bad("min_shared_views", "must be at least 1".into());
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

/// One solved board pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardPose {
    /// The session frame index.
    pub frame: usize,
    /// Board-to-world transform: `x_world = R x_board + t` (the identity
    /// for the home frame, a half turn about x for a floor board).
    pub pose: RigidTransform,
}

/// The result of a board solve.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardSolution {
    /// The calibrated cameras, in the observations' order, excluded ones
    /// left out; named; world frame = the home board pose (x along the
    /// board's columns, y along its rows, z = x cross y, origin at corner
    /// 0; with [`BoardOptions::floor`] turned so z points up toward the
    /// cameras), session units (those of the square side).
    pub cameras: Vec<Camera>,
    /// The figures of the final solve.
    pub report: CalibrationReport,
    /// Names of the cameras left out (no board view at all, or flagged and
    /// excluded).
    pub excluded: Vec<String>,
    /// The frame whose board pose is the world frame.
    pub home_frame: usize,
    /// The solved board poses of the frames in the solve (held-out frames
    /// left out), in frame order.
    pub board_poses: Vec<BoardPose>,
}

impl BoardSolution {
    /// The solution as an anipose calibration: the cameras and
    /// `[metadata] adjusted = true, error = <rig RMS px>`.
    pub fn calibration(&self) -> Calibration {
        super::solve::adjusted_calibration(&self.cameras, self.report.rms_px)
    }
}

pub(crate) use plane::board_pose;
pub use solve::solve_board;

#[cfg(test)]
mod tests;
