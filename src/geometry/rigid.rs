//! Rigid transforms with OpenCV's conventions: a camera pose is the
//! world-to-camera transform `x_cam = R x_world + t`, with R stored as a
//! Rodrigues vector in calibration files (docs/FORMATS.md section 2).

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
    /// Computed through the unit quaternion with `atan2`, so it is accurate
    /// to rounding at every angle (`Rotation3::scaled_axis` takes `acos` of
    /// the trace and loses ~1e-9 near 0 and ~1e-11 near pi).
    pub fn rodrigues(&self) -> Vector3 {
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&self.rotation);
        let (w, v) = if q.w < 0.0 {
            (-q.w, -q.imag())
        } else {
            (q.w, q.imag())
        };
        let s = v.norm();
        if s == 0.0 {
            return Vector3::zeros();
        }
        v * (2.0 * s.atan2(w) / s)
    }

    /// From a 3x3 rotation matrix and a translation. `r` is re-orthonormalized
    /// to the nearest proper rotation (see [`nearest_rotation`]), so it is
    /// exact for every rotation, half turns included, and tolerates rounding.
    pub fn from_matrix(r: &Matrix3<f64>, translation: Vector3) -> Self {
        Self {
            rotation: nearest_rotation(r),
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

/// The proper rotation nearest to `m` in the Frobenius norm: with the SVD
/// `m = U S V^T`, `R = U diag(1, 1, d) V^T` where `d = sign det(U V^T)` flips
/// the axis of the smallest singular value (Umeyama 1991, eq. 39-40), so the
/// result is never a reflection. A rotation matrix maps to itself (to
/// rounding) at every angle, unlike nalgebra's iterative
/// `Rotation3::from_matrix`, whose identity initial guess is a stationary
/// point for half turns. A non-finite `m` gives the identity.
pub fn nearest_rotation(m: &Matrix3<f64>) -> Rotation3<f64> {
    if !m.iter().all(|c| c.is_finite()) {
        return Rotation3::identity();
    }
    let svd = m.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Rotation3::identity();
    };
    let mut d = Matrix3::identity();
    if (u * v_t).determinant() < 0.0 {
        let k = (0..3)
            .min_by(|&i, &j| svd.singular_values[i].total_cmp(&svd.singular_values[j]))
            .unwrap_or(2);
        d[(k, k)] = -1.0;
    }
    // U D V^T is orthonormal with determinant +1 by construction.
    Rotation3::from_matrix_unchecked(u * d * v_t)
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
    #[test]
    fn from_matrix_keeps_half_turns_about_every_axis() {
        let generic = Vector3::new(0.36, -0.48, 0.8); // unit length
        for axis in [Vector3::x(), Vector3::y(), Vector3::z(), generic] {
            let truth = Rotation3::from_scaled_axis(axis * std::f64::consts::PI);
            let t = RigidTransform::from_matrix(truth.matrix(), Vector3::new(1.0, 2.0, 3.0));
            assert!(
                (t.rotation.matrix() - truth.matrix()).norm() < 1e-12,
                "half turn about {axis:?} became {:?}",
                t.rotation
            );
            assert!((t.rotation.matrix().determinant() - 1.0).abs() < 1e-12);
            assert_eq!(t.translation, Vector3::new(1.0, 2.0, 3.0));
        }
    }

    #[test]
    fn from_matrix_reorthonormalizes_a_noisy_rotation() {
        let truth = Rotation3::from_scaled_axis(Vector3::new(0.4, -2.1, 1.3));
        let mut noisy = *truth.matrix();
        noisy[(0, 1)] += 1e-6;
        noisy[(2, 0)] -= 1e-6;
        let r = RigidTransform::from_matrix(&noisy, Vector3::zeros()).rotation;
        let m = r.matrix();
        assert!((m * m.transpose() - Matrix3::identity()).norm() < 1e-12);
        assert!((m - truth.matrix()).norm() < 2e-6);
        // A reflection is projected to a rotation, never returned as one.
        let mirror = Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, 1.0));
        let r = nearest_rotation(&mirror);
        assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
    }
}
