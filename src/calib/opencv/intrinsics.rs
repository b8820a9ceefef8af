//! Per-camera intrinsics from board views: `cv::calibrateCamera` with
//! OpenCV's 5-coefficient model, per-view reprojection errors, outlier
//! views rejected and the rest re-solved, and the image coverage of the
//! views kept.
//!
//! Rejection: after each solve, a view whose RMS reprojection error
//! exceeds `outlier_factor` (default 3) times the median view's is
//! dropped, and the camera solved again without it, until no view is
//! dropped, `max_rounds` is reached, or dropping would leave fewer than
//! `min_views` views. Reprojection errors are computed by vocap's own
//! camera model ([`crate::geometry::Camera::project`]) from OpenCV's
//! intrinsics and per-view poses, so they also check that the two models
//! agree.

use super::OpencvError;
use crate::calib::board::BoardView;
use crate::calib::report::{quantile, rms};
use crate::geometry::{Camera, LensModel, Point3, RigidTransform, Vector3};
use nalgebra::Matrix3;
use opencv::calib3d;
use opencv::core::{Mat, Point2f, Point3f, Size, TermCriteria, TermCriteria_Type, Vector};
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

/// Configuration of [`calibrate_intrinsics`]. Defaults: views over 3x the
/// median view's RMS rejected, at least 5 views kept, at most 4 rejection
/// rounds, coverage on a 10 x 10 grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct IntrinsicsConfig {
    /// A view is an outlier above this multiple of the median view's RMS
    /// reprojection error (default 3; at least 1).
    pub outlier_factor: f64,
    /// Fewest views to solve with, and to keep after rejection (default 5;
    /// at least 3).
    pub min_views: usize,
    /// Largest number of re-solves after rejecting views (default 4).
    pub max_rounds: usize,
    /// Cells per side of the coverage grid (default 10).
    pub coverage_grid: usize,
    /// Hold k3 at zero (`CALIB_FIX_K3`), as OpenCV's documentation advises
    /// for lenses that are not wide-angle: with mild distortion k3 trades
    /// against k1, k2 and the focal length. Default false: all five
    /// coefficients free.
    pub fix_k3: bool,
    /// Square pixels: solve one focal length, fx = fy
    /// (`CALIB_FIX_ASPECT_RATIO` with a ratio of 1), physically right for
    /// every sensor whose pixels are square (nearly all modern ones).
    /// Default false: fx and fy free.
    pub square_pixels: bool,
}

impl Default for IntrinsicsConfig {
    fn default() -> Self {
        Self {
            outlier_factor: 3.0,
            min_views: 5,
            max_rounds: 4,
            coverage_grid: 10,
            fix_k3: false,
            square_pixels: false,
        }
    }
}

impl IntrinsicsConfig {
    /// Check the ranges documented on each field.
    pub fn validate(&self) -> Result<(), OpencvError> {
        let bad = |field, problem: String| Err(OpencvError::Option { field, problem });
        if !(self.outlier_factor.is_finite() && self.outlier_factor >= 1.0) {
            return bad(
                "outlier_factor",
                format!("{} must be at least 1", self.outlier_factor),
            );
        }
        if self.min_views < 3 {
            return bad(
                "min_views",
                format!("{} must be at least 3", self.min_views),
            );
        }
        if self.coverage_grid == 0 {
            return bad("coverage_grid", "must be at least 1".into());
        }
        Ok(())
    }
}

/// One view's reprojection error after the final solve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ViewError {
    /// The view's frame (set) index.
    pub frame: usize,
    /// RMS Euclidean reprojection error of its corners, pixels (for a
    /// rejected view: under the final intrinsics, with the pose of the last
    /// solve that included it).
    pub rms_px: f64,
    /// Whether it was rejected as an outlier.
    pub rejected: bool,
}

/// One camera's intrinsics figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IntrinsicsReport {
    /// Camera name.
    pub camera: String,
    /// Image size, pixels (width, height).
    pub image_size: (u32, u32),
    /// Views kept in the final solve.
    pub views_used: usize,
    /// Views rejected as outliers.
    pub views_rejected: usize,
    /// RMS Euclidean reprojection error over every kept corner, pixels
    /// (`calibrateCamera`'s return value).
    pub rms_px: f64,
    /// 95th percentile of the kept corners' reprojection errors, pixels.
    pub p95_px: f64,
    /// Median of the kept views' RMS, pixels.
    pub median_view_rms_px: f64,
    /// Share of the cells of a `coverage_grid`^2 grid over the image that
    /// hold at least one kept corner (0 to 1).
    pub coverage: f64,
    /// Focal lengths `[fx, fy]`, pixels.
    pub focal_px: [f64; 2],
    /// Principal point `[cx, cy]`, pixels.
    pub principal_px: [f64; 2],
    /// Distortion `[k1, k2, p1, p2, k3]`.
    pub distortion: [f64; 5],
    /// Solves run (1 + re-solves after rejection).
    pub solves: usize,
    /// Every view's error, in frame order.
    pub views: Vec<ViewError>,
}

/// A camera's intrinsics and their figures.
#[derive(Debug, Clone, PartialEq)]
pub struct IntrinsicsSolution {
    /// The camera: solved matrix and lens; identity pose (intrinsics only).
    pub camera: Camera,
    /// Each kept view's board pose in the camera frame (board to camera),
    /// in the order of `kept`.
    pub board_poses: Vec<RigidTransform>,
    /// The frames of the views kept.
    pub kept: Vec<usize>,
    /// The figures.
    pub report: IntrinsicsReport,
}

/// Result of one `calibrateCamera` call.
struct Solve {
    matrix: Matrix3<f64>,
    distortion: [f64; 5],
    rms: f64,
    poses: Vec<RigidTransform>,
}

fn cv_error<'a>(camera: &'a str, step: &'static str) -> impl Fn(opencv::Error) -> OpencvError + 'a {
    move |e| OpencvError::Opencv {
        camera: camera.to_string(),
        step,
        message: e.to_string(),
    }
}

fn calibrate_once(
    camera: &str,
    size: (u32, u32),
    object: &[Point3],
    views: &[&BoardView],
    config: &IntrinsicsConfig,
) -> Result<Solve, OpencvError> {
    let err = cv_error(camera, "calibrateCamera");
    let obj: Vector<Point3f> = object
        .iter()
        .map(|p| Point3f::new(p.x as f32, p.y as f32, p.z as f32))
        .collect();
    let mut object_points = Vector::<Vector<Point3f>>::new();
    let mut image_points = Vector::<Vector<Point2f>>::new();
    for v in views {
        object_points.push(obj.clone());
        image_points.push(
            v.corners
                .iter()
                .map(|p| Point2f::new(p.x as f32, p.y as f32))
                .collect(),
        );
    }
    let mut flags = 0;
    if config.fix_k3 {
        flags |= calib3d::CALIB_FIX_K3;
    }
    // With a fixed aspect ratio OpenCV reads the ratio fx / fy from the
    // input matrix (the identity: 1) and ignores the values.
    let mut matrix = if config.square_pixels {
        flags |= calib3d::CALIB_FIX_ASPECT_RATIO;
        Mat::eye(3, 3, opencv::core::CV_64F)
            .and_then(|m| m.to_mat())
            .map_err(&err)?
    } else {
        Mat::default()
    };
    let mut dist = Mat::default();
    let mut rvecs = Vector::<Mat>::new();
    let mut tvecs = Vector::<Mat>::new();
    let criteria = TermCriteria::new(
        TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
        200,
        1e-12,
    )
    .map_err(&err)?;
    let rms = calib3d::calibrate_camera(
        &object_points,
        &image_points,
        Size::new(size.0 as i32, size.1 as i32),
        &mut matrix,
        &mut dist,
        &mut rvecs,
        &mut tvecs,
        flags,
        criteria,
    )
    .map_err(&err)?;
    let m = |r, c| matrix.at_2d::<f64>(r, c).copied().map_err(&err);
    let k = Matrix3::new(
        m(0, 0)?,
        m(0, 1)?,
        m(0, 2)?,
        m(1, 0)?,
        m(1, 1)?,
        m(1, 2)?,
        m(2, 0)?,
        m(2, 1)?,
        m(2, 2)?,
    );
    let d: Vec<f64> = (0..dist.total() as i32)
        .map(|i| dist.at::<f64>(i).copied().map_err(&err))
        .collect::<Result<_, _>>()?;
    let mut distortion = [0.0; 5];
    for (out, v) in distortion.iter_mut().zip(&d) {
        *out = *v;
    }
    let vec3 = |m: &Mat| -> Result<Vector3, OpencvError> {
        Ok(Vector3::new(
            *m.at::<f64>(0).map_err(&err)?,
            *m.at::<f64>(1).map_err(&err)?,
            *m.at::<f64>(2).map_err(&err)?,
        ))
    };
    let poses = rvecs
        .iter()
        .zip(tvecs.iter())
        .map(|(r, t)| Ok(RigidTransform::from_rodrigues(vec3(&r)?, vec3(&t)?)))
        .collect::<Result<Vec<_>, OpencvError>>()?;
    Ok(Solve {
        matrix: k,
        distortion,
        rms,
        poses,
    })
}

/// The camera of a solve (identity pose).
fn camera_of(name: &str, size: (u32, u32), solve: &Solve) -> Camera {
    Camera {
        name: name.to_string(),
        width: size.0,
        height: size.1,
        matrix: solve.matrix,
        lens: LensModel::Pinhole {
            coefficients: solve.distortion,
        },
        pose: RigidTransform::identity(),
    }
}

/// Reprojection errors (Euclidean, pixels) of one view's corners through
/// `camera` with the board at `pose` (board to camera).
fn view_errors(
    camera: &Camera,
    pose: &RigidTransform,
    object: &[Point3],
    view: &BoardView,
) -> Vec<f64> {
    object
        .iter()
        .zip(&view.corners)
        .map(|(o, seen)| {
            camera
                .project_camera_point(&pose.apply(o))
                .map_or(f64::INFINITY, |p| (p - seen).norm())
        })
        .collect()
}

/// Share of the `n x n` grid cells over a `size` image holding a corner.
fn coverage(size: (u32, u32), n: usize, views: &[&BoardView]) -> f64 {
    let mut cells = vec![false; n * n];
    for v in views {
        for p in &v.corners {
            let cx = (p.x + 0.5) / size.0 as f64 * n as f64;
            let cy = (p.y + 0.5) / size.1 as f64 * n as f64;
            if cx >= 0.0 && cy >= 0.0 && cx < n as f64 && cy < n as f64 {
                cells[cy as usize * n + cx as usize] = true;
            }
        }
    }
    cells.iter().filter(|&&c| c).count() as f64 / (n * n) as f64
}

/// Solve camera `name`'s intrinsics (image `size`, pixels) from its board
/// `views` (corners in object-point order, as `calib::board_detect` gives
/// them) of the board whose corners are `object` (board frame, session
/// units): `cv::calibrateCamera` with k1, k2, p1, p2, k3, then outlier
/// views rejected and re-solved (see the module documentation).
pub fn calibrate_intrinsics(
    name: &str,
    size: (u32, u32),
    object: &[Point3],
    views: &[BoardView],
    config: &IntrinsicsConfig,
) -> Result<IntrinsicsSolution, OpencvError> {
    config.validate()?;
    for v in views {
        if v.corners.len() != object.len() {
            return Err(OpencvError::CornerCount {
                camera: name.to_string(),
                frame: v.frame,
                found: v.corners.len(),
                expected: object.len(),
            });
        }
    }
    if views.len() < config.min_views {
        return Err(OpencvError::TooFewViews {
            camera: name.to_string(),
            views: views.len(),
            needed: config.min_views,
        });
    }
    let mut kept: Vec<&BoardView> = views.iter().collect();
    // The last pose each view was solved with (for rejected views' errors).
    let mut last_pose: Vec<Option<RigidTransform>> = vec![None; views.len()];
    let index = |v: &BoardView| {
        views
            .iter()
            .position(|w| std::ptr::eq(w, v))
            .expect("own view")
    };
    let mut solves = 0;
    let solve = loop {
        let solve = calibrate_once(name, size, object, &kept, config)?;
        solves += 1;
        let camera = camera_of(name, size, &solve);
        let rms_per_view: Vec<f64> = kept
            .iter()
            .zip(&solve.poses)
            .map(|(v, p)| rms(&view_errors(&camera, p, object, v)))
            .collect();
        for (v, p) in kept.iter().zip(&solve.poses) {
            last_pose[index(v)] = Some(*p);
        }
        let median = quantile(&rms_per_view, 0.5);
        let limit = config.outlier_factor * median;
        let keep: Vec<bool> = rms_per_view.iter().map(|&e| e <= limit).collect();
        let kept_count = keep.iter().filter(|&&k| k).count();
        if kept_count == kept.len() || kept_count < config.min_views || solves > config.max_rounds {
            break solve;
        }
        tracing::debug!(
            camera = name,
            rejected = kept.len() - kept_count,
            median_px = median,
            "rejecting outlier board views"
        );
        kept = kept
            .into_iter()
            .zip(keep)
            .filter_map(|(v, k)| k.then_some(v))
            .collect();
    };
    let camera = camera_of(name, size, &solve);
    let (fx, fy) = (camera.fx(), camera.fy());
    let usable = fx.is_finite()
        && fy.is_finite()
        && fx > 0.0
        && fy > 0.0
        && solve.distortion.iter().all(|d| d.is_finite())
        && camera.cx().is_finite()
        && camera.cy().is_finite();
    if !usable {
        return Err(OpencvError::Degenerate {
            camera: name.to_string(),
            problem: format!(
                "focal {fx}, {fy}, principal point {}, {}, distortion {:?}",
                camera.cx(),
                camera.cy(),
                solve.distortion
            ),
        });
    }
    let mut all_errors = Vec::new();
    let mut view_rms = Vec::new();
    for (v, p) in kept.iter().zip(&solve.poses) {
        let e = view_errors(&camera, p, object, v);
        view_rms.push(rms(&e));
        all_errors.extend(e);
    }
    let kept_frames: Vec<usize> = kept.iter().map(|v| v.frame).collect();
    let per_view: Vec<ViewError> = views
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let rejected = !kept.iter().any(|k| std::ptr::eq(*k, v));
            let rms_px = match (rejected, last_pose[i]) {
                (false, _) => {
                    view_rms[kept.iter().position(|k| std::ptr::eq(*k, v)).expect("kept")]
                }
                (true, Some(p)) => rms(&view_errors(&camera, &p, object, v)),
                (true, None) => f64::NAN,
            };
            ViewError {
                frame: v.frame,
                rms_px,
                rejected,
            }
        })
        .collect();
    let report = IntrinsicsReport {
        camera: name.to_string(),
        image_size: size,
        views_used: kept.len(),
        views_rejected: views.len() - kept.len(),
        rms_px: solve.rms,
        p95_px: quantile(&all_errors, 0.95),
        median_view_rms_px: quantile(&view_rms, 0.5),
        coverage: coverage(size, config.coverage_grid, &kept),
        focal_px: [fx, fy],
        principal_px: [camera.cx(), camera.cy()],
        distortion: solve.distortion,
        solves,
        views: per_view,
    };
    Ok(IntrinsicsSolution {
        camera,
        board_poses: solve.poses,
        kept: kept_frames,
        report,
    })
}

impl IntrinsicsReport {
    /// The header of [`IntrinsicsReport::row`].
    pub fn header() -> String {
        format!(
            "{:<12} {:>6} {:>5} {:>8} {:>8} {:>8} {:>10} {:>10} {:>9}",
            "camera", "views", "rej", "rms px", "p95 px", "coverage", "fx", "fy", "cx, cy"
        )
    }

    /// One line of the terminal table.
    pub fn row(&self) -> String {
        format!(
            "{:<12} {:>6} {:>5} {:>8.3} {:>8.3} {:>7.0}% {:>10.2} {:>10.2} {:.1}, {:.1}",
            self.camera,
            self.views_used,
            self.views_rejected,
            self.rms_px,
            self.p95_px,
            100.0 * self.coverage,
            self.focal_px[0],
            self.focal_px[1],
            self.principal_px[0],
            self.principal_px[1]
        )
    }
}
