//! The camera model: OpenCV's pinhole with the 5-coefficient distortion
//! model (k1 k2 p1 p2 k3), or OpenCV's fisheye model (k1..k4), with a
//! world-to-camera rigid pose. This is the model anipose / aniposelib /
//! FreeMoCap write to `calibration.toml` (docs/FORMATS.md section 2), used by
//! rendering, carving and calibration alike.

use super::{Point2, Point3, RigidTransform, Vector3};
use nalgebra::{Matrix2, Matrix3, Unit, Vector2};

/// The lens distortion model of a camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LensModel {
    /// OpenCV's standard model, coefficients `[k1, k2, p1, p2, k3]`
    /// (radial k1 k2 k3, tangential p1 p2), applied to normalized
    /// coordinates `(x/z, y/z)`.
    Pinhole {
        /// `[k1, k2, p1, p2, k3]`.
        coefficients: [f64; 5],
    },
    /// OpenCV's `cv::fisheye` equidistant model, `[k1, k2, k3, k4]`:
    /// `theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)`.
    Fisheye {
        /// `[k1, k2, k3, k4]`.
        coefficients: [f64; 4],
    },
}

impl LensModel {
    /// A pinhole lens without distortion.
    pub fn ideal() -> Self {
        LensModel::Pinhole {
            coefficients: [0.0; 5],
        }
    }

    /// The coefficients as a slice, in file order.
    pub fn coefficients(&self) -> &[f64] {
        match self {
            LensModel::Pinhole { coefficients } => coefficients,
            LensModel::Fisheye { coefficients } => coefficients,
        }
    }

    /// True for the fisheye model (`fisheye = true` in calibration.toml).
    pub fn is_fisheye(&self) -> bool {
        matches!(self, LensModel::Fisheye { .. })
    }

    /// Distort normalized undistorted coordinates `(x/z, y/z)` into
    /// normalized distorted coordinates (before the camera matrix).
    pub fn distort(&self, p: Vector2<f64>) -> Vector2<f64> {
        match self {
            LensModel::Pinhole { coefficients: c } => {
                let [k1, k2, p1, p2, k3] = *c;
                let (x, y) = (p.x, p.y);
                let r2 = x * x + y * y;
                let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
                Vector2::new(
                    x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
                    y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
                )
            }
            LensModel::Fisheye { coefficients: c } => {
                let r = p.norm();
                if r < 1e-15 {
                    return p;
                }
                let theta = r.atan();
                let theta_d = fisheye_theta_d(c, theta);
                p * (theta_d / r)
            }
        }
    }

    /// Jacobian of [`LensModel::distort`] for the pinhole model (used by
    /// the Newton undistortion).
    fn pinhole_jacobian(c: &[f64; 5], p: Vector2<f64>) -> Matrix2<f64> {
        let [k1, k2, p1, p2, k3] = *c;
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        // d radial / d r2
        let dradial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
        let dxdx = radial + x * dradial * 2.0 * x + 2.0 * p1 * y + p2 * 6.0 * x;
        let dxdy = x * dradial * 2.0 * y + 2.0 * p1 * x + p2 * 2.0 * y;
        let dydx = y * dradial * 2.0 * x + p1 * 2.0 * x + 2.0 * p2 * y;
        let dydy = radial + y * dradial * 2.0 * y + p1 * 6.0 * y + 2.0 * p2 * x;
        Matrix2::new(dxdx, dxdy, dydx, dydy)
    }

    /// Invert [`LensModel::distort`]: normalized distorted coordinates to
    /// normalized undistorted ones. Like `cv::undistortPoints` but iterated
    /// to convergence (fixed-point start, Newton refinement), so the round
    /// trip is exact to ~1e-12 wherever the model is monotonic, which for a
    /// real lens covers the whole image (tested for |k1| <= 0.3). Outside
    /// that region (strong distortion far beyond the image) the result is
    /// the last iterate and not meaningful; fisheye angles are kept below
    /// 90 degrees.
    pub fn undistort(&self, d: Vector2<f64>) -> Vector2<f64> {
        match self {
            LensModel::Pinhole { coefficients: c } => {
                if c.iter().all(|&k| k == 0.0) {
                    return d;
                }
                // Fixed-point iterations (OpenCV's scheme) to get close...
                let [k1, k2, p1, p2, k3] = *c;
                let mut p = d;
                for _ in 0..5 {
                    let (x, y) = (p.x, p.y);
                    let r2 = x * x + y * y;
                    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
                    if radial.abs() < 1e-12 {
                        break;
                    }
                    let dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
                    let dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
                    let next = Vector2::new((d.x - dx) / radial, (d.y - dy) / radial);
                    if !next.x.is_finite() || !next.y.is_finite() {
                        break;
                    }
                    p = next;
                }
                // ...then Newton's method on distort(p) = d.
                for _ in 0..20 {
                    let residual = self.distort(p) - d;
                    if residual.norm() < 1e-15 {
                        break;
                    }
                    let j = Self::pinhole_jacobian(c, p);
                    match j.try_inverse() {
                        Some(j_inv) => p -= j_inv * residual,
                        None => break,
                    }
                }
                p
            }
            LensModel::Fisheye { coefficients: c } => {
                let theta_d = d.norm();
                if theta_d < 1e-15 {
                    return d;
                }
                // Newton on theta (1 + k1 t^2 + ...) = theta_d, as cv::fisheye.
                let mut theta = theta_d.min(std::f64::consts::FRAC_PI_2);
                for _ in 0..20 {
                    let f = fisheye_theta_d(c, theta) - theta_d;
                    let t2 = theta * theta;
                    let df = 1.0
                        + t2 * (3.0 * c[0]
                            + t2 * (5.0 * c[1] + t2 * (7.0 * c[2] + t2 * 9.0 * c[3])));
                    if df.abs() < 1e-15 {
                        break;
                    }
                    let step = f / df;
                    theta -= step;
                    if step.abs() < 1e-15 {
                        break;
                    }
                }
                // Rays at or beyond 90 degrees from the axis have no
                // pinhole direction (z <= 0): keep theta just inside.
                let theta = theta.clamp(0.0, std::f64::consts::FRAC_PI_2 - 1e-9);
                let r = theta.tan();
                d * (r / theta_d)
            }
        }
    }
}

fn fisheye_theta_d(c: &[f64; 4], theta: f64) -> f64 {
    let t2 = theta * theta;
    theta * (1.0 + t2 * (c[0] + t2 * (c[1] + t2 * (c[2] + t2 * c[3]))))
}

/// A viewing ray in world coordinates: `origin + s * direction`, `s >= 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// The camera centre (world, session units).
    pub origin: Point3,
    /// Unit direction (world).
    pub direction: Unit<Vector3>,
}

impl Ray {
    /// The point at distance `s` along the ray.
    pub fn at(&self, s: f64) -> Point3 {
        self.origin + self.direction.into_inner() * s
    }
}

/// A calibrated camera: name, image size, camera matrix, lens model and
/// world-to-camera pose, exactly the content of one `[cam_N]` table of an
/// anipose `calibration.toml` (docs/FORMATS.md section 2).
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    /// Camera name (`name` key); frames live in `frames/<name>/`.
    pub name: String,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Camera matrix `[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`, pixels.
    pub matrix: Matrix3<f64>,
    /// Lens distortion model.
    pub lens: LensModel,
    /// World-to-camera transform: `x_cam = R x_world + t`.
    pub pose: RigidTransform,
}

impl Camera {
    /// Focal length along x, pixels.
    pub fn fx(&self) -> f64 {
        self.matrix[(0, 0)]
    }
    /// Focal length along y, pixels.
    pub fn fy(&self) -> f64 {
        self.matrix[(1, 1)]
    }
    /// Principal point x, pixels.
    pub fn cx(&self) -> f64 {
        self.matrix[(0, 2)]
    }
    /// Principal point y, pixels.
    pub fn cy(&self) -> f64 {
        self.matrix[(1, 2)]
    }
    /// Skew term `matrix[0][1]` (zero for every modern calibration).
    pub fn skew(&self) -> f64 {
        self.matrix[(0, 1)]
    }

    /// The camera centre in world coordinates: `-R^T t`.
    pub fn centre(&self) -> Point3 {
        Point3::from(-(self.pose.rotation.inverse() * self.pose.translation))
    }

    /// Map normalized distorted coordinates through the camera matrix.
    fn to_pixel(&self, d: Vector2<f64>) -> Point2 {
        Point2::new(
            self.fx() * d.x + self.skew() * d.y + self.cx(),
            self.fy() * d.y + self.cy(),
        )
    }

    /// Inverse of the camera matrix: pixel to normalized distorted coordinates.
    fn pixel_to_normalized(&self, px: &Point2) -> Vector2<f64> {
        let y = (px.y - self.cy()) / self.fy();
        let x = (px.x - self.cx() - self.skew() * y) / self.fx();
        Vector2::new(x, y)
    }

    /// Project a point given in camera coordinates. `None` when it is not in
    /// front of the camera (`z <= 0`).
    pub fn project_camera_point(&self, p: &Point3) -> Option<Point2> {
        if p.z <= 1e-12 {
            return None;
        }
        let n = Vector2::new(p.x / p.z, p.y / p.z);
        Some(self.to_pixel(self.lens.distort(n)))
    }

    /// Project a world point to pixel coordinates (`cv::projectPoints`).
    /// `None` when the point is behind the camera. The pixel may lie outside
    /// the image; see [`Camera::in_image`].
    pub fn project(&self, world: &Point3) -> Option<Point2> {
        self.project_camera_point(&self.pose.apply(world))
    }

    /// Normalized undistorted coordinates `(x/z, y/z)` of the ray through a
    /// pixel (`cv::undistortPoints` without `P`).
    pub fn undistort_pixel(&self, px: &Point2) -> Vector2<f64> {
        self.lens.undistort(self.pixel_to_normalized(px))
    }

    /// Viewing direction through a pixel, in camera coordinates (unit).
    pub fn pixel_direction_camera(&self, px: &Point2) -> Unit<Vector3> {
        let n = self.undistort_pixel(px);
        Unit::new_normalize(Vector3::new(n.x, n.y, 1.0))
    }

    /// The world ray through a pixel: from the camera centre along the
    /// undistorted viewing direction.
    pub fn unproject(&self, px: &Point2) -> Ray {
        let d = self.pixel_direction_camera(px);
        Ray {
            origin: self.centre(),
            direction: Unit::new_unchecked(self.pose.rotation.inverse() * d.into_inner()),
        }
    }

    /// True when the pixel lies inside the image: `-0.5 <= x < width - 0.5`
    /// and likewise for y (pixel centres at integer coordinates).
    pub fn in_image(&self, px: &Point2) -> bool {
        px.x >= -0.5
            && px.y >= -0.5
            && px.x < self.width as f64 - 0.5
            && px.y < self.height as f64 - 0.5
    }

    /// The same camera seeing its images reduced by the integer `factor`
    /// (1/2, 1/4, ... of the resolution, as a JPEG decoded with DCT scaling
    /// or a box-filtered image): each reduced pixel is the mean of a
    /// `factor` x `factor` block, so with pixel centres at integer
    /// coordinates full-resolution `x` is reduced `(x + 0.5) / factor -
    /// 0.5`. Focal lengths and skew divide by `factor`, the principal point
    /// follows that map, the size is rounded up (a partial block is a
    /// pixel); the lens model is unchanged, since it acts on normalized
    /// coordinates. `factor` 0 or 1: the camera itself.
    pub fn downscaled(&self, factor: u32) -> Camera {
        if factor <= 1 {
            return self.clone();
        }
        let f = factor as f64;
        let mut matrix = self.matrix;
        matrix[(0, 0)] /= f;
        matrix[(0, 1)] /= f;
        matrix[(1, 1)] /= f;
        matrix[(0, 2)] = (self.cx() + 0.5) / f - 0.5;
        matrix[(1, 2)] = (self.cy() + 0.5) / f - 0.5;
        Camera {
            name: self.name.clone(),
            width: self.width.div_ceil(factor),
            height: self.height.div_ceil(factor),
            matrix,
            lens: self.lens,
            pose: self.pose,
        }
    }

    /// Depth of a world point along this camera's optical axis.
    pub fn depth(&self, world: &Point3) -> f64 {
        self.pose.apply(world).z
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera(lens: LensModel) -> Camera {
        Camera {
            name: "cam00".into(),
            width: 640,
            height: 480,
            matrix: Matrix3::new(800.0, 0.0, 320.0, 0.0, 810.0, 240.0, 0.0, 0.0, 1.0),
            lens,
            pose: RigidTransform::from_rodrigues(
                Vector3::new(0.1, -0.2, 0.05),
                Vector3::new(0.1, 0.2, 2.0),
            ),
        }
    }

    #[test]
    fn a_downscaled_camera_projects_to_the_reduced_pixel_of_the_same_point() {
        let cam = camera(LensModel::Pinhole {
            coefficients: [-0.2, 0.05, 0.001, -0.002, 0.01],
        });
        for factor in [2u32, 4] {
            let small = cam.downscaled(factor);
            let f = factor as f64;
            assert_eq!(
                (small.width, small.height),
                (cam.width.div_ceil(factor), cam.height.div_ceil(factor))
            );
            for p in [
                Point3::new(0.1, -0.2, 0.0),
                Point3::new(-0.3, 0.25, 0.4),
                Point3::new(0.0, 0.0, 0.2),
            ] {
                let full = cam.project(&p).unwrap();
                let reduced = small.project(&p).unwrap();
                assert!(((full.x + 0.5) / f - 0.5 - reduced.x).abs() < 1e-9);
                assert!(((full.y + 0.5) / f - 0.5 - reduced.y).abs() < 1e-9);
            }
            // The reduced image's first pixel covers full pixels 0..factor.
            let corner = small.unproject(&Point2::new(0.0, 0.0));
            let same = cam.unproject(&Point2::new((f - 1.0) / 2.0, (f - 1.0) / 2.0));
            assert!((corner.direction.into_inner() - same.direction.into_inner()).norm() < 1e-9);
        }
        assert_eq!(cam.downscaled(1), cam);
    }

    #[test]
    fn hand_computed_projection() {
        // Identity pose, k1 = 0.1: the point (0.2, 0.1, 1) has r^2 = 0.05,
        // radial factor 1.005, so x'' = 0.201, y'' = 0.1005.
        let mut cam = camera(LensModel::Pinhole {
            coefficients: [0.1, 0.0, 0.0, 0.0, 0.0],
        });
        cam.pose = RigidTransform::identity();
        let px = cam.project(&Point3::new(0.2, 0.1, 1.0)).unwrap();
        assert!((px.x - (800.0 * 0.201 + 320.0)).abs() < 1e-12);
        assert!((px.y - (810.0 * 0.1005 + 240.0)).abs() < 1e-12);
        // Tangential: p1 = 0.01, p2 = 0.02 at (0.2, 0.1):
        // dx = 2 p1 x y + p2 (r2 + 2 x^2) = 0.0004 + 0.02 * 0.13 = 0.003
        // dy = p1 (r2 + 2 y^2) + 2 p2 x y = 0.01 * 0.07 + 0.0008 = 0.0015
        cam.lens = LensModel::Pinhole {
            coefficients: [0.0, 0.0, 0.01, 0.02, 0.0],
        };
        let px = cam.project(&Point3::new(0.2, 0.1, 1.0)).unwrap();
        assert!((px.x - (800.0 * 0.203 + 320.0)).abs() < 1e-12);
        assert!((px.y - (810.0 * 0.1015 + 240.0)).abs() < 1e-12);
        // Behind the camera: no projection.
        assert!(cam.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn hand_computed_fisheye_projection() {
        // Identity pose, k = 0: theta_d = theta = atan(r).
        let mut cam = camera(LensModel::Fisheye {
            coefficients: [0.0; 4],
        });
        cam.pose = RigidTransform::identity();
        let px = cam.project(&Point3::new(1.0, 0.0, 1.0)).unwrap();
        assert!((px.x - (800.0 * std::f64::consts::FRAC_PI_4 + 320.0)).abs() < 1e-12);
        assert!((px.y - 240.0).abs() < 1e-12);
    }

    #[test]
    fn camera_centre_projects_nowhere_and_rays_start_there() {
        let cam = camera(LensModel::ideal());
        let c = cam.centre();
        assert!(cam.pose.apply(&c).coords.norm() < 1e-12);
        let ray = cam.unproject(&Point2::new(100.0, 50.0));
        assert!((ray.origin - c).norm() < 1e-12);
    }

    fn round_trip_over_image(lens: LensModel) -> f64 {
        let cam = camera(lens);
        let mut worst: f64 = 0.0;
        for j in (0..=480).step_by(8) {
            for i in (0..=640).step_by(8) {
                let px = Point2::new(i as f64 - 0.5, j as f64 - 0.5);
                let ray = cam.unproject(&px);
                // A point along the ray must project back onto the pixel...
                let back = cam.project(&ray.at(1.7)).unwrap();
                assert!(
                    (back - px).norm() < 1e-6,
                    "{lens:?} pixel {px} came back {back}"
                );
                // ...and the ray to a projected point must point at it.
                let world = ray.at(2.3);
                let px2 = cam.project(&world).unwrap();
                let ray2 = cam.unproject(&px2);
                let to_point = (world - ray2.origin).normalize();
                worst = worst.max((to_point - ray2.direction.into_inner()).norm());
            }
        }
        worst
    }

    #[test]
    fn project_unproject_round_trip_strong_distortion() {
        for k1 in [-0.3, -0.15, 0.0, 0.15, 0.3] {
            for (k2, p1, p2, k3) in [(0.0, 0.0, 0.0, 0.0), (0.05, 0.001, -0.002, -0.01)] {
                let err = round_trip_over_image(LensModel::Pinhole {
                    coefficients: [k1, k2, p1, p2, k3],
                });
                assert!(err < 1e-6, "k1 = {k1}: ray error {err}");
            }
        }
    }

    #[test]
    fn fisheye_round_trip() {
        let err = round_trip_over_image(LensModel::Fisheye {
            coefficients: [0.05, -0.01, 0.002, -0.0005],
        });
        assert!(err < 1e-6, "fisheye ray error {err}");
    }
}
