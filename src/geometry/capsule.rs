//! Tapered capsules: the primitive the synthetic creatures are built from
//! (DESIGN.md, the synthetic stage) and the bones of the ground truth
//! (docs/FORMATS.md section 4).
//!
//! A tapered capsule ("round cone") is the convex hull of two spheres. It is
//! also the union of the spheres swept along its axis with a linearly
//! interpolated radius, which is what makes its distance queries exact and
//! cheap: every query reduces to the 2D profile in the plane through the
//! axis and the query point (coordinates `y` along the axis from `a`, `x`
//! radially away from it).

use super::basis::perpendicular_pair;
use super::{Aabb, Point3, Vector3};

/// A tapered capsule: the convex hull of a sphere of radius `radius_a` at
/// `a` and a sphere of radius `radius_b` at `b` (world coordinates, session
/// units). Its axis `a -> b` is the bone axis of the ground truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    /// Proximal end of the axis.
    pub a: Point3,
    /// Distal end of the axis.
    pub b: Point3,
    /// Radius at `a`.
    pub radius_a: f64,
    /// Radius at `b`.
    pub radius_b: f64,
}

/// Axis lengths below this (session units) are treated as a single sphere.
const DEGENERATE_AXIS: f64 = 1e-12;

/// Iterations of the golden-section search in [`Capsule::surface_distance`]:
/// the bracket shrinks by 0.618 each step, so 80 steps reach `1e-16` of the
/// axis, far below any length vocap measures.
const GOLDEN_ITERATIONS: usize = 80;

impl Capsule {
    /// The capsule from `a` (radius `radius_a`) to `b` (radius `radius_b`).
    pub fn new(a: Point3, b: Point3, radius_a: f64, radius_b: f64) -> Self {
        Self {
            a,
            b,
            radius_a,
            radius_b,
        }
    }

    /// Length of the axis `|b - a|`, session units.
    pub fn length(&self) -> f64 {
        (self.b - self.a).norm()
    }

    /// The axis point at parameter `t` (`0` at `a`, `1` at `b`; not clamped).
    pub fn axis_point(&self, t: f64) -> Point3 {
        self.a + (self.b - self.a) * t
    }

    /// The axis parameter `t` in `[0, 1]` of the axis point nearest to `p`
    /// (the orthogonal projection onto the segment `a -> b`, clamped; `0`
    /// for an axis of no length). With [`Capsule::axis_point`] and
    /// [`Capsule::radius_at`] it gives the distance from a point to a bone
    /// axis in bone radii (docs/FORMATS.md 4).
    pub fn nearest_axis_parameter(&self, p: &Point3) -> f64 {
        let ba = self.b - self.a;
        let l2 = ba.norm_squared();
        if l2 < DEGENERATE_AXIS * DEGENERATE_AXIS {
            return 0.0;
        }
        ((p - self.a).dot(&ba) / l2).clamp(0.0, 1.0)
    }

    /// Radius of the swept sphere centred at axis parameter `t` (clamped to
    /// `[0, 1]`): `radius_a + t (radius_b - radius_a)`. This is the bone
    /// radius of docs/FORMATS.md 4 ("the bone radius at the nearest axis point").
    pub fn radius_at(&self, t: f64) -> f64 {
        let t = t.clamp(0.0, 1.0);
        self.radius_a + t * (self.radius_b - self.radius_a)
    }

    /// Exact signed Euclidean distance from `p` to the surface: negative
    /// inside, zero on the surface, positive outside (session units).
    ///
    /// This is Inigo Quilez's round-cone distance ("sdRoundCone",
    /// iquilezles.org, distance functions), written in the axis profile:
    /// with `s = (r_a - r_b) / L` the sine of the cone's half angle, the
    /// tangent line between the two profile circles has unit normal
    /// `n = (s, c)` in `(y, x)`; the point's coordinate along that tangent,
    /// `k = y c - x s`, decides whether the nearest surface point is on the
    /// sphere at `a` (`k < 0`), the sphere at `b` (`k > L c`) or the side
    /// (exactly `n . (y, x) - r_a`). When one end sphere contains the other
    /// the capsule is that sphere.
    pub fn sdf(&self, p: &Point3) -> f64 {
        let Some(profile) = self.profile() else {
            return self.larger_end_sphere_sdf(p);
        };
        let (y, x) = profile.coordinates(p);
        let k = y * profile.cos - x * profile.sin;
        if k < 0.0 {
            (y * y + x * x).sqrt() - self.radius_a
        } else if k > profile.length * profile.cos {
            ((y - profile.length).powi(2) + x * x).sqrt() - self.radius_b
        } else {
            y * profile.sin + x * profile.cos - self.radius_a
        }
    }

    /// True when `p` is inside the solid or on its surface.
    pub fn contains(&self, p: &Point3) -> bool {
        self.sdf(p) <= 0.0
    }

    /// The smallest axis-aligned box containing the capsule (the boxes of
    /// its two end spheres, merged).
    pub fn bounding_box(&self) -> Aabb {
        let (a, b, ra, rb) = (self.a, self.b, self.radius_a, self.radius_b);
        Aabb::new(
            [0, 1, 2].map(|i| (a[i] - ra).min(b[i] - rb)),
            [0, 1, 2].map(|i| (a[i] + ra).max(b[i] + rb)),
        )
    }

    /// The smallest sphere containing the capsule, as `(centre, radius)`:
    /// the larger end sphere when it contains the other, otherwise the
    /// sphere through the two far poles, radius `(L + r_a + r_b) / 2`.
    pub fn bounding_sphere(&self) -> (Point3, f64) {
        let l = self.length();
        let (ra, rb) = (self.radius_a, self.radius_b);
        if l + rb <= ra {
            return (self.a, ra);
        }
        if l + ra <= rb {
            return (self.b, rb);
        }
        let radius = 0.5 * (l + ra + rb);
        let u = (self.b - self.a) / l;
        (self.a + u * (radius - ra), radius)
    }

    /// Distance between the two solids (session units): the exact Euclidean
    /// gap between their surfaces when they are disjoint, `0` when they
    /// touch, and negative when they overlap (then minus the deepest overlap
    /// of two swept spheres, a measure of interpenetration that is not the
    /// exact penetration depth).
    ///
    /// Both capsules are unions of swept spheres, so the gap is the minimum
    /// over axis parameters `(s, t)` of `|c1(s) - c2(t)| - r1(s) - r2(t)`,
    /// a convex function on the unit square. The inner minimum over `t` has
    /// a closed form ([`Capsule::swept_sphere_distance`]) and the outer one
    /// is a golden-section search, exact to `1e-12` of the axis length.
    pub fn surface_distance(&self, other: &Capsule) -> f64 {
        let g = |s: f64| other.swept_sphere_distance(&self.axis_point(s)) - self.radius_at(s);
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        let ratio = 0.5 * (5f64.sqrt() - 1.0);
        let mut m1 = hi - ratio * (hi - lo);
        let mut m2 = lo + ratio * (hi - lo);
        let (mut g1, mut g2) = (g(m1), g(m2));
        for _ in 0..GOLDEN_ITERATIONS {
            if g1 <= g2 {
                hi = m2;
                m2 = m1;
                g2 = g1;
                m1 = hi - ratio * (hi - lo);
                g1 = g(m1);
            } else {
                lo = m1;
                m1 = m2;
                g1 = g2;
                m2 = lo + ratio * (hi - lo);
                g2 = g(m2);
            }
        }
        g(0.0).min(g(1.0)).min(g1).min(g2)
    }

    /// `min over t in [0, 1] of |p - c(t)| - r(t)`: the distance from `p`
    /// to the nearest swept sphere. Outside the capsule this equals
    /// [`Capsule::sdf`]; inside it is minus the depth of `p` in the sphere
    /// that holds it deepest (negative, but not the distance to the
    /// surface). Convex in `p`, which [`Capsule::surface_distance`] needs.
    pub fn swept_sphere_distance(&self, p: &Point3) -> f64 {
        let Some(profile) = self.profile() else {
            return self.larger_end_sphere_sdf(p);
        };
        let (y, x) = profile.coordinates(p);
        // Stationary point of sqrt((y - t L)^2 + x^2) - r(t): the direction
        // to the axis point makes the cone's half angle with the axis.
        let t = ((y - x * profile.sin / profile.cos) / profile.length).clamp(0.0, 1.0);
        ((y - t * profile.length).powi(2) + x * x).sqrt() - self.radius_at(t)
    }

    /// Deterministic points on the surface, no two neighbours farther apart
    /// than `spacing` along the profile or around the axis, so every surface
    /// point lies within `spacing / sqrt(2)` of a sample (up to chord
    /// curvature). The profile (sphere cap at `a`, conical side, sphere cap
    /// at `b`) is walked by arc length and each profile point revolved
    /// around the axis; the poles are single points. Empty when `spacing`
    /// is not positive and finite.
    pub fn surface_samples(&self, spacing: f64) -> Vec<Point3> {
        let mut out = Vec::new();
        if !(spacing > 0.0 && spacing.is_finite()) {
            return out;
        }
        let (origin, u, e1, e2, profile_points) = match self.profile() {
            Some(profile) => (
                self.a,
                profile.axis,
                profile.e1,
                profile.e2,
                profile.boundary_points(self.radius_a, self.radius_b, spacing),
            ),
            None => {
                // A single sphere: its profile is a half circle.
                let (centre, r) = if self.radius_a >= self.radius_b {
                    (self.a, self.radius_a)
                } else {
                    (self.b, self.radius_b)
                };
                let u = Vector3::z();
                let (e1, e2) = perpendicular_pair(&u);
                let steps = ((std::f64::consts::PI * r / spacing).ceil() as usize).max(1);
                let points = (0..=steps)
                    .map(|i| {
                        let phi = std::f64::consts::PI * (1.0 - i as f64 / steps as f64);
                        (r * phi.cos(), r * phi.sin())
                    })
                    .collect();
                (centre, u, e1, e2, points)
            }
        };
        for (y, x) in profile_points {
            let around = ((std::f64::consts::TAU * x / spacing).ceil() as usize).max(1);
            for j in 0..around {
                let phi = std::f64::consts::TAU * j as f64 / around as f64;
                out.push(origin + u * y + (e1 * phi.cos() + e2 * phi.sin()) * x);
            }
        }
        out
    }

    /// The axis profile, `None` when one end sphere contains the other (or
    /// the axis has no length), where the capsule is a single sphere.
    fn profile(&self) -> Option<Profile> {
        let ba = self.b - self.a;
        let length = ba.norm();
        let dr = self.radius_a - self.radius_b;
        if length < DEGENERATE_AXIS || dr.abs() >= length {
            return None;
        }
        let axis = ba / length;
        let sin = dr / length;
        let (e1, e2) = perpendicular_pair(&axis);
        Some(Profile {
            axis,
            e1,
            e2,
            length,
            sin,
            cos: (1.0 - sin * sin).sqrt(),
            origin: self.a,
        })
    }

    /// Signed distance to the larger end sphere (the degenerate capsule).
    fn larger_end_sphere_sdf(&self, p: &Point3) -> f64 {
        if self.radius_a >= self.radius_b {
            (p - self.a).norm() - self.radius_a
        } else {
            (p - self.b).norm() - self.radius_b
        }
    }
}

/// The capsule's profile plane data: axis frame and the cone's half angle.
struct Profile {
    /// Unit axis `a -> b`.
    axis: Vector3,
    /// Unit vectors completing the axis to an orthonormal frame.
    e1: Vector3,
    e2: Vector3,
    /// Axis length L.
    length: f64,
    /// Sine and cosine of the half angle, `sin = (r_a - r_b) / L`.
    sin: f64,
    cos: f64,
    /// The axis start `a`.
    origin: Point3,
}

impl Profile {
    /// Profile coordinates `(y, x)` of `p`: along the axis from `a`, and the
    /// (non-negative) distance from the axis line.
    fn coordinates(&self, p: &Point3) -> (f64, f64) {
        let d = p - self.origin;
        let y = d.dot(&self.axis);
        let x = (d - self.axis * y).norm();
        (y, x)
    }

    /// Points `(y, x)` of the profile's upper boundary from the pole at `a`
    /// to the pole at `b`, consecutive points at most `spacing` apart along
    /// the curve.
    fn boundary_points(&self, ra: f64, rb: f64, spacing: f64) -> Vec<(f64, f64)> {
        use std::f64::consts::PI;
        // Angle (from +y) of the outward normal on the tangent line.
        let beta = self.cos.atan2(self.sin);
        let mut points = Vec::new();
        // Circle arc (both ends included) of the cap centred at y = `centre`.
        let arc = |points: &mut Vec<(f64, f64)>, centre: f64, r: f64, from: f64, to: f64| {
            let steps = (((to - from).abs() * r / spacing).ceil() as usize).max(1);
            for i in 0..=steps {
                let phi = from + (to - from) * i as f64 / steps as f64;
                points.push((centre + r * phi.cos(), r * phi.sin()));
            }
        };
        // Cap at a: from the pole (angle pi) down to the tangent point.
        arc(&mut points, 0.0, ra, PI, beta);
        // Side: the tangent segment between the two tangent points.
        let (y0, x0) = (ra * beta.cos(), ra * beta.sin());
        let (y1, x1) = (self.length + rb * beta.cos(), rb * beta.sin());
        let side = ((y1 - y0).hypot(x1 - x0) / spacing).ceil() as usize;
        for i in 1..side {
            let f = i as f64 / side as f64;
            points.push((y0 + (y1 - y0) * f, x0 + (x1 - x0) * f));
        }
        // Cap at b: from its tangent point to the pole (angle 0).
        arc(&mut points, self.length, rb, beta, 0.0);
        points
    }
}

#[cfg(test)]
mod tests;
