//! Least-squares rigid alignment of corresponding point sets (Arun, Huang
//! and Blostein 1987, "Least-squares fitting of two 3-D point sets"; the
//! Kabsch algorithm): the rotation R and translation T minimizing
//! `sum |R a_k + T - b_k|^2`. The thesis (3.3) scores tip correspondences
//! by the residual of this fit.

use super::{Point3, RigidTransform, Vector3};
use nalgebra::Matrix3;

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
/// (Arun et al.): centroids give T, `H = sum (a_k - a_bar)(b_k - b_bar)^T`,
/// `H = U S V^T`, `R = V U^T`, with the sign of the last singular vector
/// flipped when `det(V U^T) < 0` (so the result is a rotation, not a
/// reflection). `None` when the sets differ in length, are empty, or hold a
/// non-finite coordinate. One or two pairs, or collinear points, leave the
/// rotation partly free: the SVD then picks one of the equally good
/// rotations (a single pair gives the pure translation).
pub fn fit_rigid(source: &[Point3], target: &[Point3]) -> Option<RigidFit> {
    if source.is_empty() || source.len() != target.len() {
        return None;
    }
    let finite = |p: &Point3| p.iter().all(|c| c.is_finite());
    if !source.iter().chain(target).all(finite) {
        return None;
    }
    let n = source.len() as f64;
    let ca: Vector3 = source.iter().map(|p| p.coords).sum::<Vector3>() / n;
    let cb: Vector3 = target.iter().map(|p| p.coords).sum::<Vector3>() / n;
    let rotation = if source.len() == 1 {
        Matrix3::identity()
    } else {
        let mut h = Matrix3::zeros();
        for (a, b) in source.iter().zip(target) {
            h += (a.coords - ca) * (b.coords - cb).transpose();
        }
        let svd = h.svd(true, true);
        let (u, v_t) = (svd.u?, svd.v_t?);
        let v = v_t.transpose();
        let mut r = v * u.transpose();
        if r.determinant() < 0.0 {
            // Reflection: flip the axis of the smallest singular value.
            let smallest = (0..3)
                .min_by(|&i, &j| svd.singular_values[i].total_cmp(&svd.singular_values[j]))
                .unwrap_or(2);
            let mut v_fixed = v;
            v_fixed.column_mut(smallest).neg_mut();
            r = v_fixed * u.transpose();
        }
        r
    };
    let translation = cb - rotation * ca;
    let transform = RigidTransform::from_matrix(&rotation, translation);
    let sq: f64 = source
        .iter()
        .zip(target)
        .map(|(a, b)| (transform.apply(a) - b).norm_squared())
        .sum();
    Some(RigidFit {
        transform,
        rms: (sq / n).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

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
