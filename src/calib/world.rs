//! The world frame of a solved rig (set
//! from a floor board, three wand points, or the first camera). A solver
//! works in a frame of its own (the first camera's, or the home board
//! pose's); this module finds the frame the user asked for, in the
//! solver's coordinates, and moves the cameras (and board poses) into it
//! rigidly. Scale is never touched: the wand length or the board's square
//! side already fixed it.
//!
//! Conventions, both right-handed with z up out of the floor toward the
//! cameras' side (the side of the plane holding the mean camera centre),
//! as the synthetic stage's floor at z = 0 with its cameras above:
//!
//! - **Three wand points** ([`WorldFrame::WandPoints`]): the wand's
//!   centre (midpoint of its two markers, triangulated from every camera
//!   that sees both markers) in three frames: the origin, a point on the
//!   +x axis, and a point in the xy-plane. x runs from the first to the
//!   second, y is the third point's direction orthogonalized against x,
//!   z = x cross y; if z points away from the cameras, y and z are both
//!   negated (x kept). The plane through the three wand centres is z = 0:
//!   a wand lying on the floor puts the floor half a ball below it.
//! - **Floor board** ([`floor_board_frame`], and
//!   [`crate::calib::board::BoardOptions::floor`]): a checkerboard lying
//!   printed face up on the floor in one frame. Origin at its first inner
//!   corner (object point 0), x along its columns (toward corner 1), z up
//!   toward the cameras, y = z cross x. Seen from its printed face
//!   OpenCV's board y runs down the image with board z pointing away from
//!   the viewer, i.e. into the floor; so world y = -board y (the board's
//!   rows extend along world -y) and world z = -board z.

use super::CalibError;
use super::board::BoardSpec;
use crate::geometry::align::umeyama;
use crate::geometry::triangulate::triangulate;
use crate::geometry::{Camera, Point2, Point3, Ray, RigidTransform, Vector3};
use nalgebra::{Matrix3, Rotation3};
use serde::{Deserialize, Serialize};

/// Which frame the solved wand cameras are expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WorldFrame {
    /// The first calibrated camera's frame (its pose is the identity), as
    /// anipose does. The default.
    #[default]
    FirstCamera,
    /// The prior's world frame: the solved rig is moved rigidly (no scale:
    /// the wand fixes it) onto the prior's camera centres (Kabsch). Use it
    /// when the prior's extrinsics are a rough but meaningful layout, e.g.
    /// a rig configuration with the floor at z = 0.
    Prior,
    /// Three wand positions, by session frame index: the wand's centre in
    /// frame `origin` is the origin, in frame `x_axis` a point on +x, in
    /// frame `xy_plane` a point in the xy-plane; z up toward the cameras
    /// (see the module documentation). Each frame must show both markers
    /// to at least two calibrated cameras.
    WandPoints {
        /// Session frame whose wand centre is the origin.
        origin: usize,
        /// Session frame whose wand centre lies on the +x axis.
        x_axis: usize,
        /// Session frame whose wand centre lies in the xy-plane.
        xy_plane: usize,
    },
}

/// The rigid transform taking coordinates in a new world frame to the
/// solver's frame (`x_solver = R x_new + t`): the new frame's axes (the
/// columns of R) and origin (t), in solver coordinates.
pub type NewToSolver = RigidTransform;

/// Express `cameras` (world-to-camera poses in the solver's frame) in the
/// new frame `frame` (see [`NewToSolver`]): each pose becomes
/// `pose ∘ frame`. Intrinsics are untouched.
pub fn move_cameras(cameras: &mut [Camera], frame: &NewToSolver) {
    for cam in cameras {
        cam.pose = cam.pose.compose(frame);
    }
}

/// Express a board-to-world pose of the solver's frame in the new frame
/// `frame`: `frame^-1 ∘ pose`.
pub fn move_pose(pose: &RigidTransform, frame: &NewToSolver) -> RigidTransform {
    frame.inverse().compose(pose)
}

/// The right-handed frame with origin `origin`, x toward `on_x`, `in_xy`
/// in its xy-plane, z up toward the cameras' side (the mean of
/// `cameras`' centres; y and z negated if needed), in the coordinates the
/// three points and the cameras share. `None` when the points (nearly)
/// coincide or are collinear (the smaller side under 1e-3 of the larger),
/// or when the mean camera centre lies in the plane.
pub fn frame_from_points(
    origin: &Point3,
    on_x: &Point3,
    in_xy: &Point3,
    cameras: &[Camera],
) -> Option<NewToSolver> {
    let ex = on_x - origin;
    let ey = in_xy - origin;
    let scale = ex.norm().max(ey.norm());
    if !(scale.is_finite() && scale > 0.0) || ex.norm() < 1e-3 * scale {
        return None;
    }
    let x = ex.normalize();
    let y_raw = ey - x * x.dot(&ey);
    if y_raw.norm() < 1e-3 * scale {
        return None;
    }
    let y = y_raw.normalize();
    let frame = axes(x, y, *origin);
    up_toward_cameras(&frame, cameras)
}

/// A frame from two orthonormal axes and an origin, z = x cross y.
fn axes(x: Vector3, y: Vector3, origin: Point3) -> NewToSolver {
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, x.cross(&y)]));
    RigidTransform::new(r, origin.coords)
}

/// `frame` turned a half turn about its own x axis if its z axis points
/// away from the mean of `cameras`' centres (so z is "up", toward the
/// cameras); unchanged if it already points toward them. `None` without
/// cameras or when the mean centre lies in the frame's xy-plane.
pub fn up_toward_cameras(frame: &NewToSolver, cameras: &[Camera]) -> Option<NewToSolver> {
    if cameras.is_empty() {
        return None;
    }
    let mean = cameras.iter().map(|c| c.centre().coords).sum::<Vector3>() / cameras.len() as f64;
    let height = frame.inverse().apply(&Point3::from(mean)).z;
    if !height.is_finite() || height.abs() < 1e-9 {
        return None;
    }
    if height > 0.0 {
        return Some(*frame);
    }
    let half_turn = RigidTransform::new(
        Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        Vector3::zeros(),
    );
    Some(frame.compose(&half_turn))
}

/// The wand's centre (midpoint of its two markers) in one frame,
/// triangulated from every camera with both markers: `sights[i]` is
/// camera `cameras[i]`'s two marker pixels in that frame, `None` where it
/// did not see both. The markers' order may differ between cameras: each
/// camera's order is matched to the first seeing camera's by the smaller
/// sum of ray-to-ray distances. Errors name `frame` and say how many
/// cameras saw the wand there.
pub fn wand_centre(
    cameras: &[Camera],
    sights: &[Option<[Point2; 2]>],
    frame: usize,
) -> Result<Point3, CalibError> {
    let seen: Vec<(&Camera, [Point2; 2])> = cameras
        .iter()
        .zip(sights)
        .filter_map(|(c, s)| s.map(|s| (c, s)))
        .collect();
    if seen.len() < 2 {
        return Err(CalibError::WorldFrame {
            problem: format!(
                "frame {frame}: the wand is seen by {} calibrated camera{}{}; at least two \
                 must see both markers to place it",
                seen.len(),
                if seen.len() == 1 { "" } else { "s" },
                seen.first()
                    .map(|(c, _)| format!(" ({})", c.name))
                    .unwrap_or_default()
            ),
        });
    }
    let (ref_cam, ref_px) = seen[0];
    let ref_rays = [ref_cam.unproject(&ref_px[0]), ref_cam.unproject(&ref_px[1])];
    let mut views: [Vec<(&Camera, Point2)>; 2] =
        [vec![(ref_cam, ref_px[0])], vec![(ref_cam, ref_px[1])]];
    for &(cam, px) in &seen[1..] {
        let rays = [cam.unproject(&px[0]), cam.unproject(&px[1])];
        let kept = ray_distance(&ref_rays[0], &rays[0]) + ray_distance(&ref_rays[1], &rays[1]);
        let swapped = ray_distance(&ref_rays[0], &rays[1]) + ray_distance(&ref_rays[1], &rays[0]);
        let order = if swapped < kept { [1, 0] } else { [0, 1] };
        views[0].push((cam, px[order[0]]));
        views[1].push((cam, px[order[1]]));
    }
    let markers: Vec<Point3> = views
        .iter()
        .map(|v| triangulate(v))
        .collect::<Option<_>>()
        .ok_or_else(|| CalibError::WorldFrame {
            problem: format!(
                "frame {frame}: the wand's markers cannot be triangulated from cameras {}",
                seen.iter()
                    .map(|(c, _)| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        })?;
    Ok(nalgebra::center(&markers[0], &markers[1]))
}

/// Shortest distance between two viewing rays' lines.
fn ray_distance(a: &Ray, b: &Ray) -> f64 {
    let n = a.direction.cross(&b.direction);
    let w = b.origin - a.origin;
    if n.norm() < 1e-12 {
        return (w - a.direction.into_inner() * w.dot(&a.direction)).norm();
    }
    w.dot(&n).abs() / n.norm()
}

/// The frame of three wand positions ([`WorldFrame::WandPoints`]): the
/// wand centres ([`wand_centre`]) of frames `origin`, `x_axis` and
/// `xy_plane`, each from `sights(frame)` (per camera of `cameras`, its
/// marker pixels in that frame), made a frame by [`frame_from_points`].
/// Errors name the frames: not seen by two cameras, or positions that
/// coincide or lie on one line.
pub fn wand_points_frame(
    cameras: &[Camera],
    frames: [usize; 3],
    sights: impl Fn(usize) -> Vec<Option<[Point2; 2]>>,
) -> Result<NewToSolver, CalibError> {
    let p: Vec<Point3> = frames
        .iter()
        .map(|&f| wand_centre(cameras, &sights(f), f))
        .collect::<Result<_, _>>()?;
    frame_from_points(&p[0], &p[1], &p[2], cameras).ok_or_else(|| CalibError::WorldFrame {
        problem: format!(
            "frames {}, {}, {}: the wand's centres there ({}) coincide or lie on one line \
             (or the cameras stand in their plane), so they set no frame; choose frames with \
             the wand at the origin, on +x and elsewhere in the floor plane",
            frames[0],
            frames[1],
            frames[2],
            p.iter()
                .map(|q| format!("[{:.3}, {:.3}, {:.3}]", q.x, q.y, q.z))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    })
}

/// The frame of a checkerboard lying on the floor in frame `frame` (see
/// the module documentation), in the coordinates of `cameras` (already
/// calibrated, e.g. by the wand): `views[i]` is camera `cameras[i]`'s
/// corners of that frame in object-point order (`None` where it did not
/// see the whole board). With two cameras or more each corner is
/// triangulated and the board fitted to them rigidly (Kabsch); with one,
/// its planar PnP gives the board's pose. Errors name the frame: no
/// camera sees the board, corners of the wrong count, a pose that cannot
/// be found.
pub fn floor_board_frame(
    cameras: &[Camera],
    spec: &BoardSpec,
    views: &[Option<&[Point2]>],
    frame: usize,
) -> Result<NewToSolver, CalibError> {
    let object = spec.object_points();
    let problem = |p: String| CalibError::WorldFrame {
        problem: format!("frame {frame}: {p}"),
    };
    let seen: Vec<(&Camera, &[Point2])> = cameras
        .iter()
        .zip(views)
        .filter_map(|(c, v)| v.map(|v| (c, v)))
        .collect();
    if seen.is_empty() {
        return Err(problem(format!(
            "no calibrated camera sees the whole {}x{} floor board (cameras {})",
            spec.cols,
            spec.rows,
            cameras
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    if let Some((cam, v)) = seen.iter().find(|(_, v)| v.len() != object.len()) {
        return Err(problem(format!(
            "camera {}: {} board corners, the board has {}",
            cam.name,
            v.len(),
            object.len()
        )));
    }
    let board_to_solver = if seen.len() >= 2 {
        let corners: Vec<Point3> = (0..object.len())
            .map(|k| {
                let v: Vec<(&Camera, Point2)> = seen.iter().map(|(c, v)| (*c, v[k])).collect();
                triangulate(&v)
            })
            .collect::<Option<_>>()
            .ok_or_else(|| problem("the floor board's corners cannot be triangulated".into()))?;
        umeyama(&object, &corners, false)
            .ok_or_else(|| problem("the floor board's corners fit no rigid board".into()))?
            .rigid
    } else {
        let (cam, v) = seen[0];
        let (board_to_cam, _) =
            super::board::board_pose(cam, &object, v, 1.0).ok_or_else(|| {
                problem(format!(
                    "camera {}: no pose of the floor board from its corners",
                    cam.name
                ))
            })?;
        cam.pose.inverse().compose(&board_to_cam)
    };
    up_toward_cameras(&board_to_solver, cameras)
        .ok_or_else(|| problem("the cameras stand in the floor board's plane".into()))
}

#[cfg(test)]
mod tests;
