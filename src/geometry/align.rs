//! Least-squares alignment of two corresponding point sets: the rotation,
//! translation and (optionally) scale minimizing `sum |s R a_i + t - b_i|^2`
//! (Umeyama 1991, "Least-squares estimation of transformation parameters
//! between two point patterns"; without scale it is Kabsch / Arun et al.
//! 1987). Used to compare a calibration with the truth up to its gauge and
//! to carry a solved rig into a reference frame.

use super::{Point3, RigidTransform, Vector3};
use nalgebra::{Matrix3, Rotation3};

/// A similarity transform `p -> scale * R p + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    /// The rigid part (R, t); `t` already includes the scale of `p`.
    pub rigid: RigidTransform,
    /// The uniform scale factor (1 for a rigid alignment).
    pub scale: f64,
}

impl Similarity {
    /// Apply to a point: `scale * R p + t`.
    pub fn apply(&self, p: &Point3) -> Point3 {
        Point3::from(self.scale * (self.rigid.rotation * p.coords) + self.rigid.translation)
    }
}

/// The centroids and best rotation of two corresponding point sets: the one
/// cross-covariance SVD behind both [`umeyama`] and
/// [`fit_rigid`](super::fit_rigid) (Umeyama 1991, eq. 36-42).
#[derive(Debug, Clone, Copy)]
pub(crate) struct CrossCovariance {
    /// Centroid of the `from` set.
    pub mean_from: Vector3,
    /// Centroid of the `to` set.
    pub mean_to: Vector3,
    /// The proper rotation R maximizing `sum (b_i - b̄) · R (a_i - ā)`; the
    /// identity when every `from` point coincides.
    pub rotation: Rotation3<f64>,
    /// `trace(D S)`: the singular values of the covariance, the smallest
    /// negated when a reflection had to be undone (the numerator of
    /// Umeyama's scale).
    pub trace_ds: f64,
    /// Mean squared distance of `from` to its centroid.
    pub var_from: f64,
    /// The covariance singular values, largest first (rank checks).
    pub singular_sorted: [f64; 3],
}

/// The [`CrossCovariance`] of `from[i] -> to[i]`. `None` when the sets are
/// empty, differ in length or hold a non-finite coordinate (or the SVD does
/// not converge). Degenerate sets (1-2 points, collinear) are answered with
/// one of the equally good rotations; callers decide whether to refuse them.
pub(crate) fn cross_covariance(from: &[Point3], to: &[Point3]) -> Option<CrossCovariance> {
    let n = from.len();
    if n == 0 || to.len() != n {
        return None;
    }
    if from
        .iter()
        .chain(to)
        .any(|p| !p.iter().all(|c| c.is_finite()))
    {
        return None;
    }
    let mean = |pts: &[Point3]| pts.iter().map(|p| p.coords).sum::<Vector3>() / n as f64;
    let (ma, mb) = (mean(from), mean(to));
    let mut cov = Matrix3::zeros();
    let mut var_a = 0.0;
    for (a, b) in from.iter().zip(to) {
        let (da, db) = (a.coords - ma, b.coords - mb);
        cov += db * da.transpose();
        var_a += da.norm_squared();
    }
    cov /= n as f64;
    var_a /= n as f64;
    if var_a <= 1e-300 {
        return Some(CrossCovariance {
            mean_from: ma,
            mean_to: mb,
            rotation: Rotation3::identity(),
            trace_ds: 0.0,
            var_from: var_a,
            singular_sorted: [0.0; 3],
        });
    }
    let svd = cov.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut sv = svd.singular_values;
    let mut sorted = [sv[0], sv[1], sv[2]];
    sorted.sort_by(|a, b| b.total_cmp(a));
    let mut d = Matrix3::identity();
    if (u * v_t).determinant() < 0.0 {
        // Flip the axis of the smallest singular value.
        let k = (0..3).min_by(|&i, &j| sv[i].total_cmp(&sv[j])).unwrap_or(2);
        d[(k, k)] = -1.0;
        sv[k] = -sv[k];
    }
    Some(CrossCovariance {
        mean_from: ma,
        mean_to: mb,
        // `U D V^T` is orthonormal with determinant +1; nalgebra's iterative
        // `Rotation3::from_matrix` would stall near 180 degrees.
        rotation: Rotation3::from_matrix_unchecked(u * d * v_t),
        trace_ds: sv.sum(),
        var_from: var_a,
        singular_sorted: sorted,
    })
}

/// The similarity (or, with `with_scale = false`, the rigid transform)
/// taking `from[i]` closest to `to[i]` in the least-squares sense.
/// `None` when the sets differ in length, have fewer than 3 points, contain
/// non-finite coordinates, or `from` is degenerate (all points coincide, or
/// collinear, where the rotation about the line is undetermined).
/// [`fit_rigid`](super::fit_rigid) is the rigid-only variant that accepts
/// those degenerate sets and reports the residual.
pub fn umeyama(from: &[Point3], to: &[Point3], with_scale: bool) -> Option<Similarity> {
    if from.len() < 3 {
        return None;
    }
    let c = cross_covariance(from, to)?;
    if c.var_from <= 1e-300 {
        return None;
    }
    // Collinear `from` leaves two singular values at zero.
    let sorted = c.singular_sorted;
    if sorted[1] <= 1e-12 * sorted[0].max(1e-300) {
        return None;
    }
    let scale = if with_scale {
        c.trace_ds / c.var_from
    } else {
        1.0
    };
    let t = c.mean_to - scale * (c.rotation * c.mean_from);
    Some(Similarity {
        rigid: RigidTransform::new(c.rotation, t),
        scale,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points() -> Vec<Point3> {
        vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.2),
            Point3::new(0.0, 2.0, -0.5),
            Point3::new(0.3, 0.4, 1.5),
            Point3::new(-1.0, 0.7, 0.1),
        ]
    }

    #[test]
    fn a_known_similarity_is_recovered_exactly() {
        let truth = Similarity {
            rigid: RigidTransform::from_rodrigues(
                Vector3::new(0.3, -1.2, 2.0),
                Vector3::new(1.0, -2.0, 0.5),
            ),
            scale: 1.7,
        };
        let from = points();
        let to: Vec<Point3> = from.iter().map(|p| truth.apply(p)).collect();
        let s = umeyama(&from, &to, true).expect("well posed");
        assert!((s.scale - 1.7).abs() < 1e-12);
        for (a, b) in from.iter().zip(&to) {
            assert!((s.apply(a) - b).norm() < 1e-12);
        }
        let rigid = umeyama(&from, &from, false).expect("well posed");
        assert!(
            (rigid.rigid.rotation.matrix() - Matrix3::identity()).norm() < 1e-12
                && rigid.scale == 1.0
        );
    }

    #[test]
    fn a_half_turn_is_recovered() {
        let truth = RigidTransform::from_rodrigues(
            Vector3::new(0.0, 0.0, std::f64::consts::PI),
            Vector3::zeros(),
        );
        let from = points();
        let to: Vec<Point3> = from.iter().map(|p| truth.apply(p)).collect();
        let s = umeyama(&from, &to, false).expect("well posed");
        // Matrix difference: `angle()` (acos of the trace) resolves only ~1e-8.
        assert!((s.rigid.rotation.matrix() - truth.rotation.matrix()).norm() < 1e-9);
    }

    #[test]
    fn a_mirror_image_is_never_returned_as_a_rotation() {
        let from = points();
        let to: Vec<Point3> = from.iter().map(|p| Point3::new(-p.x, p.y, p.z)).collect();
        let s = umeyama(&from, &to, false).expect("well posed");
        assert!((s.rigid.rotation.matrix().determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn degenerate_sets_are_refused() {
        let line: Vec<Point3> = (0..5).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect();
        assert!(umeyama(&line, &line, true).is_none());
        assert!(umeyama(&points()[..2], &points()[..2], true).is_none());
        let mut bad = points();
        bad[1].x = f64::NAN;
        assert!(umeyama(&bad, &points(), true).is_none());
    }
}
