//! Multi-view triangulation of one world point from its pixels in two or
//! more calibrated cameras: the linear (DLT) solution on undistorted
//! normalized coordinates (Hartley & Zisserman, "Multiple View Geometry",
//! section 12.2), refined by Gauss-Newton on the pixel reprojection error
//! through the full lens model.

use super::{Camera, Point2, Point3};
use nalgebra::{Matrix3, Matrix4, SymmetricEigen, Vector3 as V3};

/// Minimum depth (session units) a triangulated point must have in every
/// view for the result to count as in front of the cameras.
const MIN_DEPTH: f64 = 1e-9;

/// The linear (DLT) triangulation of a point seen at `views[i].1` by camera
/// `views[i].0`, in undistorted normalized coordinates. `None` with fewer
/// than two views, non-finite pixels, or a degenerate configuration (rays
/// parallel, solution at infinity).
pub fn triangulate_linear(views: &[(&Camera, Point2)]) -> Option<Point3> {
    if views.len() < 2 {
        return None;
    }
    let mut ata = Matrix4::<f64>::zeros();
    for (cam, px) in views {
        if !(px.x.is_finite() && px.y.is_finite()) {
            return None;
        }
        let n = cam.undistort_pixel(px);
        let r = cam.pose.rotation.matrix();
        let t = cam.pose.translation;
        let row = |k: usize| nalgebra::RowVector4::new(r[(k, 0)], r[(k, 1)], r[(k, 2)], t[k]);
        let (p1, p2, p3) = (row(0), row(1), row(2));
        for a in [p3 * n.x - p1, p3 * n.y - p2] {
            ata += a.transpose() * a;
        }
    }
    let eig = SymmetricEigen::new(ata);
    let k = (0..4).min_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]))?;
    let h = eig.eigenvectors.column(k);
    if h[3].abs() < 1e-12 * h.norm() {
        return None;
    }
    let p = Point3::new(h[0] / h[3], h[1] / h[3], h[2] / h[3]);
    p.iter().all(|c| c.is_finite()).then_some(p)
}

/// Triangulate by [`triangulate_linear`], then refine by Gauss-Newton
/// (numerical Jacobian of [`Camera::project`]) to the point minimizing the
/// sum of squared pixel errors. `None` when the linear step fails or the
/// point ends behind any of the cameras.
pub fn triangulate(views: &[(&Camera, Point2)]) -> Option<Point3> {
    let mut p = triangulate_linear(views)?;
    for _ in 0..10 {
        let mut jtj = Matrix3::<f64>::zeros();
        let mut jtr = V3::<f64>::zeros();
        for (cam, px) in views {
            let f = cam.project(&p)?;
            let r = f - px;
            let h = 1e-6 * (1.0 + p.coords.norm());
            let mut j = nalgebra::Matrix2x3::<f64>::zeros();
            for axis in 0..3 {
                let (mut a, mut b) = (p, p);
                a[axis] += h;
                b[axis] -= h;
                let d = (cam.project(&a)? - cam.project(&b)?) / (2.0 * h);
                j.set_column(axis, &d);
            }
            jtj += j.transpose() * j;
            jtr += j.transpose() * r;
        }
        let step = jtj.cholesky()?.solve(&jtr);
        p -= step;
        if step.norm() < 1e-12 * (1.0 + p.coords.norm()) {
            break;
        }
    }
    let in_front = views.iter().all(|(cam, _)| cam.depth(&p) > MIN_DEPTH);
    (in_front && p.iter().all(|c| c.is_finite())).then_some(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{LensModel, RigidTransform, Vector3};

    fn camera(eye: Point3) -> Camera {
        Camera {
            name: "cam".into(),
            width: 640,
            height: 480,
            matrix: Matrix3::new(800.0, 0.0, 321.0, 0.0, 805.0, 238.0, 0.0, 0.0, 1.0),
            lens: LensModel::Pinhole {
                coefficients: [-0.05, 0.01, 1e-4, -1e-4, 0.0],
            },
            pose: RigidTransform::look_at(&eye, &Point3::new(0.0, 0.0, 0.4), &Vector3::z())
                .expect("valid pose"),
        }
    }

    #[test]
    fn a_point_seen_by_three_distorted_cameras_is_recovered() {
        let cams = [
            camera(Point3::new(1.5, 0.0, 1.0)),
            camera(Point3::new(0.0, 1.5, 0.5)),
            camera(Point3::new(-1.2, -0.9, 1.8)),
        ];
        let truth = Point3::new(0.12, -0.2, 0.55);
        let views: Vec<(&Camera, Point2)> = cams
            .iter()
            .map(|c| (c, c.project(&truth).expect("in front")))
            .collect();
        let p = triangulate(&views).expect("well posed");
        assert!((p - truth).norm() < 1e-9, "{p} vs {truth}");
    }

    #[test]
    fn one_view_or_a_nan_pixel_gives_no_point() {
        let c = camera(Point3::new(1.5, 0.0, 1.0));
        let px = c.project(&Point3::new(0.0, 0.0, 0.4)).expect("in front");
        assert!(triangulate(&[(&c, px)]).is_none());
        let d = camera(Point3::new(0.0, 1.5, 0.5));
        assert!(triangulate(&[(&c, px), (&d, Point2::new(f64::NAN, 1.0))]).is_none());
    }
}
