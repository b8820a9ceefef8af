//! Geometry of a whole rig of cameras: the region they look at together,
//! used as the capture volume when a session does not give one
//! (docs/FORMATS.md 1: `[volume]` is optional, "otherwise estimated").

use super::{Aabb, Camera, Point3};
use nalgebra::Matrix3;

/// Estimate the capture volume of cameras that look at a common region: a
/// cube centred at the point closest (least squares) to every optical
/// axis, with half-side the smallest radius that every camera sees around
/// it (depth times the tangent of its narrower half field of view). `None`
/// for fewer than 2 cameras, parallel axes, or a centre behind a camera.
pub fn estimate_capture_volume(cameras: &[Camera]) -> Option<Aabb> {
    if cameras.len() < 2 {
        return None;
    }
    let mut a = Matrix3::zeros();
    let mut b = nalgebra::Vector3::zeros();
    for cam in cameras {
        let c = cam.centre();
        let d = cam.pose.rotation.inverse() * nalgebra::Vector3::z();
        let p = Matrix3::identity() - d * d.transpose();
        a += p;
        b += p * c.coords;
    }
    let centre = Point3::from(a.try_inverse()? * b);
    let mut half = f64::INFINITY;
    for cam in cameras {
        let depth = cam.depth(&centre);
        if depth <= 0.0 {
            return None;
        }
        let tan_x = cam.cx().min(cam.width as f64 - cam.cx()) / cam.fx();
        let tan_y = cam.cy().min(cam.height as f64 - cam.cy()) / cam.fy();
        half = half.min(depth * tan_x.min(tan_y));
    }
    (half.is_finite() && half > 0.0).then(|| {
        Aabb::new(
            [centre.x - half, centre.y - half, centre.z - half],
            [centre.x + half, centre.y + half, centre.z + half],
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::synthetic::stage::{StageConfig, stage_cameras};

    #[test]
    fn the_stage_volume_is_inside_the_estimate_and_the_estimate_is_seen() {
        let stage = StageConfig::default();
        let cams = stage_cameras(&stage).unwrap();
        let est = estimate_capture_volume(&cams).unwrap();
        let v = stage.volume;
        // The stage aims at its volume's centre: the estimate is centred
        // there and holds the whole volume, without being much larger.
        assert!((est.centre() - v.centre()).norm() < 1e-9, "{est:?}");
        for k in 0..3 {
            assert!(est.min[k] <= v.min[k] && est.max[k] >= v.max[k], "{est:?}");
        }
        assert!(est.size()[0] < 3.0 * v.size()[0], "{est:?}");
        assert!(estimate_capture_volume(&cams[..1]).is_none());
    }
}
