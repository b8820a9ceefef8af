//! Rigid transforms with OpenCV's conventions: a camera pose is the
//! world-to-camera transform `x_cam = R x_world + t`, with R stored as a
//! Rodrigues vector in calibration files (FORMATS.md section 2).

use super::{Point3, Vector3};
use nalgebra::{Matrix3, Rotation3};

/// A rigid transform `p -> R p + t` (rotation then translation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidTransform {
    /// The rotation R.
    pub rotation: Rotation3<f64>,
    /// The translation t, in session units.
    pub translation: Vector3,
}

impl Default for RigidTransform {
    fn default() -> Self {
        Self::identity()
    }
}

impl RigidTransform {
    /// The identity transform.
    pub fn identity() -> Self {
        Self {
            rotation: Rotation3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// From a rotation and a translation.
    pub fn new(rotation: Rotation3<f64>, translation: Vector3) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// From a Rodrigues (axis times angle, radians) rotation vector and a
    /// translation, as in `cv::Rodrigues` and anipose's `rotation` key.
    pub fn from_rodrigues(rvec: Vector3, translation: Vector3) -> Self {
        Self {
            rotation: Rotation3::from_scaled_axis(rvec),
            translation,
        }
    }

    /// The rotation as a Rodrigues vector (axis times angle, angle in [0, pi]).
    pub fn rodrigues(&self) -> Vector3 {
        self.rotation.scaled_axis()
    }

    /// From a 3x3 rotation matrix (re-orthonormalized) and a translation.
    pub fn from_matrix(r: &Matrix3<f64>, translation: Vector3) -> Self {
        Self {
            rotation: Rotation3::from_matrix(r),
            translation,
        }
    }

    /// Apply to a point: `R p + t`.
    pub fn apply(&self, p: &Point3) -> Point3 {
        self.rotation * p + self.translation
    }

    /// Apply to a direction: `R v` (no translation).
    pub fn apply_vector(&self, v: &Vector3) -> Vector3 {
        self.rotation * v
    }

    /// The inverse transform: `p -> R^T (p - t)`.
    pub fn inverse(&self) -> Self {
        let r_inv = self.rotation.inverse();
        Self {
            rotation: r_inv,
            translation: -(r_inv * self.translation),
        }
    }

    /// Composition `self ∘ other`: first `other`, then `self`.
    pub fn compose(&self, other: &RigidTransform) -> Self {
        Self {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    /// The world-to-camera pose of a camera at `eye` looking at `target`,
    /// with `up` (world) appearing upward in the image. OpenCV camera axes:
    /// x right, y down, z forward. Returns `None` when `up` is parallel to the
    /// viewing direction or `eye == target`.
    pub fn look_at(eye: &Point3, target: &Point3, up: &Vector3) -> Option<Self> {
        let z = (target - eye).try_normalize(1e-12)?;
        let x = z.cross(up).try_normalize(1e-12)?;
        let y = z.cross(&x);
        let r = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
        let rotation = Rotation3::from_matrix_unchecked(r);
        let translation = -(rotation * eye.coords);
        Some(Self {
            rotation,
            translation,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rodrigues_of_quarter_turn_about_z() {
        let t = RigidTransform::from_rodrigues(
            Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
            Vector3::new(1.0, 0.0, 0.0),
        );
        // (1,0,0) rotates to (0,1,0), then shifts by (1,0,0).
        let p = t.apply(&Point3::new(1.0, 0.0, 0.0));
        assert!((p - Point3::new(1.0, 1.0, 0.0)).norm() < 1e-12);
        assert!(
            (t.rodrigues() - Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2)).norm() < 1e-12
        );
    }

    #[test]
    fn inverse_and_compose() {
        let t = RigidTransform::from_rodrigues(
            Vector3::new(0.3, -0.2, 0.9),
            Vector3::new(0.5, -1.0, 2.0),
        );
        let p = Point3::new(0.1, 0.2, 0.3);
        let q = t.inverse().apply(&t.apply(&p));
        assert!((q - p).norm() < 1e-12);
        let id = t.compose(&t.inverse());
        assert!((id.translation).norm() < 1e-12);
        assert!(id.rotation.angle() < 1e-12);
    }

    #[test]
    fn look_at_puts_target_on_the_optical_axis() {
        let eye = Point3::new(1.5, 0.0, 1.0);
        let target = Point3::new(0.0, 0.0, 0.4);
        let t = RigidTransform::look_at(&eye, &target, &Vector3::z()).unwrap();
        let c = t.apply(&target);
        assert!(c.x.abs() < 1e-12 && c.y.abs() < 1e-12 && c.z > 0.0);
        // World up appears upward in the image: negative camera y.
        let above = t.apply(&(target + Vector3::z() * 0.1));
        assert!(above.y < 0.0);
        // The camera centre maps to the origin.
        assert!(t.apply(&eye).coords.norm() < 1e-12);
        assert!(RigidTransform::look_at(&eye, &eye, &Vector3::z()).is_none());
    }
}
