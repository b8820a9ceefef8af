//! The board as a [`Structure`] of the shared bundle adjustment: six
//! parameters per board frame (a rotation increment applied on the left
//! and a translation of the board-to-world pose), the board rigid with its
//! known square side, so metric scale is fixed; the home frame's pose is
//! held at the identity (it is the world frame). Outlier views are
//! rejected between adjustments.

use crate::calib::ba::{
    CAM_PARAMS, FrameBlocks, LmSettings, Outcome, Structure, huber, levenberg_marquardt, skew,
    view_point,
};
use crate::geometry::{Camera, Point2, Point3, RigidTransform, Vector3};
use nalgebra::{Rotation3, SMatrix, SVector, Vector2};

/// Parameters per board frame: rotation increment (3), translation (3).
const BOARD_PARAMS: usize = 6;
/// Views whose RMS is below this are never outliers, pixels.
const MIN_OUTLIER_PX: f64 = 0.01;

/// One camera's view of one solve frame.
#[derive(Debug, Clone)]
pub(crate) struct ViewObservation {
    /// Index of the camera in the solve.
    pub camera: usize,
    /// The corners, object-point order, pixels.
    pub corners: Vec<Point2>,
    /// False for a view rejected as an outlier.
    pub active: bool,
}

/// The board frames of a solve.
pub(crate) struct Board<'a> {
    /// The board's object points, board frame.
    pub object: &'a [Point3],
    /// Per solve frame, the views of it, sorted by camera.
    pub frames: Vec<Vec<ViewObservation>>,
    /// The solve frame whose pose stays the identity.
    pub home: usize,
}

/// The pixel errors of one view against a board pose; `None` when a corner
/// is behind the camera.
pub(crate) fn view_residuals(
    cam: &Camera,
    pose: &RigidTransform,
    object: &[Point3],
    corners: &[Point2],
) -> Option<Vec<Vector2<f64>>> {
    object
        .iter()
        .zip(corners)
        .map(|(x, px)| {
            let pc = cam.pose.apply(&pose.apply(x));
            (pc.z > crate::calib::ba::MIN_DEPTH).then_some(())?;
            Some(cam.project_camera_point(&pc)? - px)
        })
        .collect()
}

impl Structure<BOARD_PARAMS> for Board<'_> {
    type Param = RigidTransform;

    fn frame_cost(&self, k: usize, cams: &[Camera], pose: &RigidTransform, huber_px: f64) -> f64 {
        let mut cost = 0.0;
        for v in self.frames[k].iter().filter(|v| v.active) {
            match view_residuals(&cams[v.camera], pose, self.object, &v.corners) {
                Some(rs) => {
                    cost += rs
                        .iter()
                        .map(|r| 0.5 * huber(r.norm_squared(), huber_px).0)
                        .sum::<f64>()
                }
                None => return f64::INFINITY,
            }
        }
        cost
    }

    fn linearize(
        &self,
        k: usize,
        cams: &[Camera],
        pose: &RigidTransform,
        free: &[[bool; CAM_PARAMS]],
        huber_px: f64,
    ) -> FrameBlocks<BOARD_PARAMS> {
        let views = &self.frames[k];
        let fixed = k == self.home;
        let mut blocks = FrameBlocks::with_capacity(views.len());
        for v in views.iter().filter(|v| v.active) {
            blocks.begin_camera(v.camera);
            for (x, px) in self.object.iter().zip(&v.corners) {
                let rx = pose.rotation * x.coords;
                let world = Point3::from(rx + pose.translation);
                let Some(view) = view_point(&cams[v.camera], &world, &free[v.camera]) else {
                    continue;
                };
                let r = view.pixel - px;
                let (_, weight) = huber(r.norm_squared(), huber_px);
                let mut jb = SMatrix::<f64, 2, BOARD_PARAMS>::zeros();
                if !fixed {
                    jb.fixed_view_mut::<2, 3>(0, 0)
                        .copy_from(&(view.jx * -skew(&rx)));
                    jb.fixed_view_mut::<2, 3>(0, 3).copy_from(&view.jx);
                }
                blocks.add(&view.jc, &jb, &r, weight);
            }
        }
        blocks
    }

    fn update(pose: &RigidTransform, d: &SVector<f64, BOARD_PARAMS>) -> RigidTransform {
        let dr = Rotation3::new(Vector3::new(d[0], d[1], d[2]));
        RigidTransform::new(
            dr * pose.rotation,
            pose.translation + Vector3::new(d[3], d[4], d[5]),
        )
    }
}

impl Board<'_> {
    /// Run Levenberg-Marquardt over the cameras and board poses.
    pub fn adjust(
        &mut self,
        cams: &mut Vec<Camera>,
        poses: &mut Vec<RigidTransform>,
        settings: &LmSettings,
    ) -> Result<Outcome, String> {
        levenberg_marquardt(self, cams, poses, settings)
    }

    /// Deactivate views whose RMS error exceeds `sigma` robust standard
    /// deviations (per axis, from the median corner error of the active
    /// views) or that put corners behind their camera; returns how many
    /// were newly rejected.
    pub fn reject_outliers(
        &mut self,
        cams: &[Camera],
        poses: &[RigidTransform],
        sigma: f64,
    ) -> usize {
        let mut norms = Vec::new();
        for (views, pose) in self.frames.iter().zip(poses) {
            for v in views.iter().filter(|v| v.active) {
                if let Some(rs) = view_residuals(&cams[v.camera], pose, self.object, &v.corners) {
                    norms.extend(rs.iter().map(|r| r.norm()));
                }
            }
        }
        if norms.is_empty() {
            return 0;
        }
        let axis_sigma =
            crate::calib::report::quantile(&norms, 0.5) / crate::calib::round::RAYLEIGH_MEDIAN;
        // A view of pure noise has an RMS (Euclidean) of sigma sqrt 2.
        let cut = (sigma * axis_sigma * std::f64::consts::SQRT_2).max(MIN_OUTLIER_PX);
        let mut rejected = 0;
        for (views, pose) in self.frames.iter_mut().zip(poses) {
            for v in views.iter_mut().filter(|v| v.active) {
                let rms =
                    view_residuals(&cams[v.camera], pose, self.object, &v.corners).map(|rs| {
                        crate::calib::report::rms(&rs.iter().map(|r| r.norm()).collect::<Vec<_>>())
                    });
                if rms.is_none_or(|e| e > cut) {
                    v.active = false;
                    rejected += 1;
                }
            }
        }
        rejected
    }
}
