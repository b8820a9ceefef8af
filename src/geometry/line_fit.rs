//! Least-squares line through a set of points (total least squares: the
//! principal axis of the scatter matrix, Pearson 1901), from running sums
//! so that the line of any contiguous run of a chain costs O(1) once the
//! prefix sums are built. Used by the articulated skeleton to measure how
//! straight a run of Spine nodes is and to give each rigid segment its axis.

use super::{Point3, Vector3};
use nalgebra::Matrix3;

/// Sums of positions and of their outer products over a set of points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointSums {
    /// Number of points.
    pub count: f64,
    /// Sum of the positions.
    pub sum: Vector3,
    /// Sum of `p p^T`.
    pub outer: Matrix3<f64>,
}

impl Default for PointSums {
    fn default() -> Self {
        Self {
            count: 0.0,
            sum: Vector3::zeros(),
            outer: Matrix3::zeros(),
        }
    }
}

impl PointSums {
    /// The sums of `points`.
    pub fn of(points: &[Point3]) -> Self {
        let mut s = Self::default();
        for p in points {
            s.add(p);
        }
        s
    }

    /// Add one point.
    pub fn add(&mut self, p: &Point3) {
        self.count += 1.0;
        self.sum += p.coords;
        self.outer += p.coords * p.coords.transpose();
    }

    /// The sums of the points in `self` but not in `earlier` (a prefix):
    /// the run between two prefixes.
    pub fn minus(&self, earlier: &Self) -> Self {
        Self {
            count: self.count - earlier.count,
            sum: self.sum - earlier.sum,
            outer: self.outer - earlier.outer,
        }
    }

    /// The centroid (the origin for no points).
    pub fn centroid(&self) -> Point3 {
        if self.count > 0.0 {
            Point3::from(self.sum / self.count)
        } else {
            Point3::origin()
        }
    }

    /// The scatter matrix `sum (p - c)(p - c)^T` about the centroid `c`.
    pub fn scatter(&self) -> Matrix3<f64> {
        if self.count <= 0.0 {
            return Matrix3::zeros();
        }
        let c = self.sum / self.count;
        self.outer - c * c.transpose() * self.count
    }
}

/// A fitted line: a point on it, its unit direction and the sum of squared
/// distances of the points from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFit {
    /// The centroid of the points (on the line).
    pub centroid: Point3,
    /// Unit direction (the principal axis), sign as given by `hint`.
    pub direction: Vector3,
    /// Sum over the points of the squared distance to the line
    /// (`trace(S) - lambda_max(S)` of the scatter S), squared units.
    pub off_axis: f64,
}

/// The total-least-squares line of the points summed in `sums`: through
/// their centroid along the eigenvector of the largest eigenvalue of their
/// scatter. `hint` picks the direction's sign (`direction . hint >= 0`)
/// and starts the power iteration, so a direction near the answer (the
/// chord of a chain) converges in a few steps; with fewer than two points,
/// or points that coincide, the direction is `hint` normalized (or +z).
pub fn fit_line(sums: &PointSums, hint: &Vector3) -> LineFit {
    let centroid = sums.centroid();
    let s = sums.scatter();
    let trace = s.trace().max(0.0);
    let start = hint.try_normalize(1e-300).unwrap_or_else(Vector3::z);
    if sums.count < 2.0 || trace <= 1e-300 {
        return LineFit {
            centroid,
            direction: start,
            off_axis: 0.0,
        };
    }
    // Power iteration on the positive semi-definite scatter, shifted so
    // that it converges at the rate lambda_2 / lambda_1 of a near-line.
    let mut v = start;
    let mut lambda = v.dot(&(s * v));
    for _ in 0..64 {
        let w = s * v;
        let Some(next) = w.try_normalize(1e-300) else {
            break;
        };
        let next_lambda = next.dot(&(s * next));
        let done = (next - v).norm_squared() < 1e-24;
        v = next;
        lambda = next_lambda;
        if done {
            break;
        }
    }
    if v.dot(&start) < 0.0 {
        v = -v;
    }
    LineFit {
        centroid,
        direction: v,
        off_axis: (trace - lambda).max(0.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_on_a_line_give_that_line_and_no_residual() {
        let d = Vector3::new(1.0, 2.0, -0.5).normalize();
        let pts: Vec<Point3> = (0..7)
            .map(|i| Point3::new(0.3, -0.1, 2.0) + d * (i as f64 * 0.4))
            .collect();
        let fit = fit_line(&PointSums::of(&pts), &(pts[6] - pts[0]));
        assert!((fit.direction - d).norm() < 1e-9, "{:?}", fit.direction);
        assert!(fit.off_axis < 1e-12);
        assert!((fit.centroid - (pts[0] + d * 1.2)).norm() < 1e-12);
        // The hint's sign is kept.
        let back = fit_line(&PointSums::of(&pts), &(pts[0] - pts[6]));
        assert!((back.direction + d).norm() < 1e-9);
    }

    #[test]
    fn the_residual_is_the_sum_of_squared_distances_to_the_line() {
        // Three points on x, two moved by +-0.1 in y.
        let pts = [
            Point3::new(-2.0, 0.0, 0.0),
            Point3::new(-1.0, 0.1, 0.0),
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, -0.1, 0.0),
            Point3::new(2.0, 0.0, 0.0),
        ];
        let fit = fit_line(&PointSums::of(&pts), &Vector3::new(1.0, 0.3, 0.0));
        let direct: f64 = pts
            .iter()
            .map(|p| {
                let v = p - fit.centroid;
                (v - fit.direction * v.dot(&fit.direction)).norm_squared()
            })
            .sum();
        assert!(
            (fit.off_axis - direct).abs() < 1e-12,
            "{} vs {direct}",
            fit.off_axis
        );
        // The best line tilts a little toward the lifted points, so it
        // leaves less than the x axis' 0.02.
        assert!(
            fit.off_axis < 0.02 && fit.off_axis > 0.015,
            "{}",
            fit.off_axis
        );
        assert!(fit.direction.x > 0.99);
    }

    #[test]
    fn the_run_between_two_prefixes_is_its_own_sum() {
        let pts: Vec<Point3> = (0..6)
            .map(|i| Point3::new(i as f64, (i * i) as f64 * 0.1, 1.0))
            .collect();
        let p2 = PointSums::of(&pts[..2]);
        let p5 = PointSums::of(&pts[..5]);
        let run = p5.minus(&p2);
        let direct = PointSums::of(&pts[2..5]);
        assert!((run.scatter() - direct.scatter()).norm() < 1e-9);
        assert!((run.centroid() - direct.centroid()).norm() < 1e-12);
        // Fewer than two points: the hint, no residual.
        let one = fit_line(&PointSums::of(&pts[..1]), &Vector3::x());
        assert_eq!((one.direction, one.off_axis), (Vector3::x(), 0.0));
    }
}
