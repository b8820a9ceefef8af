//! Least-squares rigid alignment of corresponding point sets (Arun, Huang
//! and Blostein 1987, "Least-squares fitting of two 3-D point sets"; the
//! Kabsch algorithm): the rotation R and translation T minimizing
//! `sum |R a_k + T - b_k|^2`. The thesis (3.3) scores tip correspondences
//! by the residual of this fit.

use super::align::cross_covariance;
use super::{Point3, RigidTransform};

/// The result of [`fit_rigid`]: the transform taking the source points onto
/// the target points and how well it does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidFit {
    /// The best rigid transform `a -> R a + T` (a proper rotation, never a
    /// reflection).
    pub transform: RigidTransform,
    /// Root-mean-square distance `|R a_k + T - b_k|` over the pairs, session
    /// units.
    pub rms: f64,
}

/// The least-squares rigid transform taking `source[k]` onto `target[k]`
/// (Arun et al.), computed by the same cross-covariance SVD with the
/// reflection fix as [`umeyama`](super::align::umeyama) (no scale). It
/// differs from `umeyama` in accepting what that refuses: one or two pairs,
/// or collinear points, leave the rotation partly free and the SVD then
/// picks one of the equally good rotations (a single pair, or a source
/// whose points all coincide, gives the pure translation); and it reports
/// the rms residual. `None` when the sets differ in length, are empty, or
/// hold a non-finite coordinate.
pub fn fit_rigid(source: &[Point3], target: &[Point3]) -> Option<RigidFit> {
    let c = cross_covariance(source, target)?;
    let transform = RigidTransform::new(c.rotation, c.mean_to - c.rotation * c.mean_from);
    let sq: f64 = source
        .iter()
        .zip(target)
        .map(|(a, b)| (transform.apply(a) - b).norm_squared())
        .sum();
    Some(RigidFit {
        transform,
        rms: (sq / source.len() as f64).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vector3;

    fn cloud() -> Vec<Point3> {
        vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 2.0, 0.0),
            Point3::new(0.0, 0.0, 3.0),
            Point3::new(0.5, -0.7, 0.2),
        ]
    }

    #[test]
    fn a_known_rigid_motion_is_recovered_exactly() {
        let truth = RigidTransform::from_rodrigues(
            Vector3::new(0.4, -1.1, 2.3),
            Vector3::new(0.3, -0.2, 5.0),
        );
        let a = cloud();
        let b: Vec<Point3> = a.iter().map(|p| truth.apply(p)).collect();
        let fit = fit_rigid(&a, &b).unwrap();
        assert!(fit.rms < 1e-12, "rms {}", fit.rms);
        // Matrix difference: `angle()` (acos of the trace) resolves only ~1e-8.
        assert!((fit.transform.rotation.matrix() - truth.rotation.matrix()).norm() < 1e-12);
        assert!((fit.transform.translation - truth.translation).norm() < 1e-12);
    }

    #[test]
    fn a_mirrored_cloud_gives_a_rotation_not_a_reflection() {
        let a = cloud();
        let b: Vec<Point3> = a.iter().map(|p| Point3::new(-p.x, p.y, p.z)).collect();
        let fit = fit_rigid(&a, &b).unwrap();
        assert!((fit.transform.rotation.matrix().determinant() - 1.0).abs() < 1e-12);
        // A mirror image cannot be matched by a rotation: the residual shows it.
        assert!(fit.rms > 0.1);
    }

    #[test]
    fn residual_is_the_rms_of_the_leftover_offsets() {
        // A square grown by 10% about its centre: no rotation or shift
        // helps, so the best fit is the identity and leaves 0.1 at each point.
        let a = vec![
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(-1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
            Point3::new(0.0, -1.0, 0.0),
        ];
        let b: Vec<Point3> = a.iter().map(|p| Point3::from(p.coords * 1.1)).collect();
        let fit = fit_rigid(&a, &b).unwrap();
        assert!((fit.rms - 0.1).abs() < 1e-12, "rms {}", fit.rms);
    }

    #[test]
    fn bad_input_has_no_fit() {
        assert!(fit_rigid(&[], &[]).is_none());
        assert!(fit_rigid(&cloud(), &cloud()[..3]).is_none());
        let mut bad = cloud();
        bad[2].y = f64::NAN;
        assert!(fit_rigid(&bad, &cloud()).is_none());
        // A single pair: the translation between them.
        let fit = fit_rigid(&[Point3::new(1.0, 2.0, 3.0)], &[Point3::new(0.0, 0.0, 1.0)]).unwrap();
        assert!((fit.transform.translation - Vector3::new(-1.0, -2.0, -2.0)).norm() < 1e-12);
        assert_eq!(fit.rms, 0.0);
    }
}
