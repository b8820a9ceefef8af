//! Ring measurements (thesis 3.2): the centroid, the cost
//! C = (s1^2 + s2^2 + s3^2) / |ring| and the local frame (v1, v2, v1 x v2)
//! of a weighted point set, from its scatter matrix. The singular values
//! s_k of the mean-centred point matrix are the square roots of the scatter
//! matrix's eigenvalues, so the cost is the weighted mean squared distance
//! of the points from their centroid and the frame is its eigenvectors.

use super::NodeInfo;
use crate::geometry::{Point3, Vector3};
use nalgebra::Matrix3;

/// Running sums of weighted points (weights: contour segment lengths or 1
/// per vertex).
#[derive(Debug, Clone, Copy)]
pub(crate) struct RingAccum {
    /// Total weight.
    pub weight: f64,
    /// Weighted sum of the points.
    pub sum: Vector3,
    /// Weighted sum of the outer products `p p^T`.
    pub scatter: Matrix3<f64>,
    /// Weighted sum of distances to `about` (the second pass, for the
    /// radius).
    pub dist: f64,
}

impl Default for RingAccum {
    fn default() -> Self {
        Self {
            weight: 0.0,
            sum: Vector3::zeros(),
            scatter: Matrix3::zeros(),
            dist: 0.0,
        }
    }
}

impl RingAccum {
    /// Add point `p` with weight `w`.
    #[inline]
    pub fn add(&mut self, p: &Point3, w: f64) {
        self.weight += w;
        self.sum += p.coords * w;
        self.scatter += p.coords * p.coords.transpose() * w;
    }

    /// The weighted centroid (the origin for no weight).
    pub fn centroid(&self) -> Point3 {
        if self.weight > 0.0 {
            Point3::from(self.sum / self.weight)
        } else {
            Point3::origin()
        }
    }

    /// The weighted covariance about the centroid.
    pub fn covariance(&self) -> Matrix3<f64> {
        if self.weight <= 0.0 {
            return Matrix3::zeros();
        }
        let c = self.sum / self.weight;
        let cov = self.scatter / self.weight - c * c.transpose();
        (cov + cov.transpose()) * 0.5
    }

    /// Cost, frame and radius (the radius from the second-pass `dist`).
    pub fn info(&self) -> NodeInfo {
        let cov = self.covariance();
        NodeInfo {
            cost: cov.trace().max(0.0),
            frame: principal_frame(&cov),
            radius: if self.weight > 0.0 {
                self.dist / self.weight
            } else {
                0.0
            },
        }
    }
}

/// The eigenvectors of a symmetric 3x3 matrix as the rows of a right-handed
/// frame: v1 (largest eigenvalue), v2, v1 x v2, signs fixed so that v1's
/// largest component is positive (deterministic).
pub(crate) fn principal_frame(cov: &Matrix3<f64>) -> [[f64; 3]; 3] {
    let eig = nalgebra::SymmetricEigen::new(*cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| {
        eig.eigenvalues[b]
            .total_cmp(&eig.eigenvalues[a])
            .then(a.cmp(&b))
    });
    let mut v1: Vector3 = eig.eigenvectors.column(order[0]).into_owned();
    let mut v2: Vector3 = eig.eigenvectors.column(order[1]).into_owned();
    if !(v1.norm() > 0.5 && v2.norm() > 0.5) || v1.iter().any(|c| !c.is_finite()) {
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    }
    let big = v1.iamax();
    if v1[big] < 0.0 {
        v1 = -v1;
    }
    v2 -= v1 * v1.dot(&v2);
    v2 = v2.normalize();
    let big2 = v2.iamax();
    if v2[big2] < 0.0 {
        v2 = -v2;
    }
    let v3 = v1.cross(&v2);
    [v1.into(), v2.into(), v3.into()]
}

/// `frame` with its third axis turned to point along `axis` (v2 flipped
/// with it so the frame stays right-handed); unchanged for a zero axis.
pub(crate) fn orient_frame(frame: &mut [[f64; 3]; 3], axis: &Vector3) {
    let v3 = Vector3::from(frame[2]);
    if v3.dot(axis) < 0.0 {
        frame[1] = (-Vector3::from(frame[1])).into();
        frame[2] = (-v3).into();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_round_ring_has_its_radius_squared_as_cost_and_its_axis_as_normal() {
        let mut acc = RingAccum::default();
        let r = 0.5;
        let c = Point3::new(1.0, 2.0, 3.0);
        let pts: Vec<Point3> = (0..64)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 64.0;
                c + Vector3::new(r * a.cos(), 0.0, r * a.sin())
            })
            .collect();
        for p in &pts {
            acc.add(p, 1.0);
        }
        let centre = acc.centroid();
        assert!((centre - c).norm() < 1e-9);
        for p in &pts {
            acc.dist += (p - centre).norm();
        }
        let info = acc.info();
        assert!((info.cost - r * r).abs() < 1e-9);
        assert!((info.radius - r).abs() < 1e-9);
        let n = Vector3::from(info.frame[2]);
        assert!((n.y.abs() - 1.0).abs() < 1e-9, "{n}");
        let v1 = Vector3::from(info.frame[0]);
        let v2 = Vector3::from(info.frame[1]);
        assert!((v1.cross(&v2) - n).norm() < 1e-9);
    }
}
