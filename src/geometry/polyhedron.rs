//! Convex polyhedra as the intersection of half-spaces, built by clipping a
//! box plane by plane (Sutherland and Hodgman 1974, in 3D): the exact
//! region a set of linear constraints leaves, and its axis-aligned bounds.
//! The carver's bounding volume (thesis 4.2) is the bounds of the
//! intersection of the cameras' 2D-box frusta with the capture volume:
//! about 80 half-spaces in three variables, which this solves exactly (up
//! to rounding) in tens of microseconds, where a binary search on the box
//! faces leaves slack.

use super::{Aabb, Point3, Vector3};

/// A closed half-space `{p : normal . p <= offset}` (world, session units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfSpace {
    /// Outward normal (any non-zero length).
    pub normal: Vector3,
    /// Offset along the normal: points with `normal . p <= offset` are
    /// inside.
    pub offset: f64,
}

impl HalfSpace {
    /// The half-space `normal . p <= offset`.
    pub fn new(normal: Vector3, offset: f64) -> Self {
        Self { normal, offset }
    }

    /// `normal . p - offset`: negative inside, positive outside (scaled by
    /// the normal's length).
    #[inline]
    pub fn excess(&self, p: &Point3) -> f64 {
        self.normal.dot(&p.coords) - self.offset
    }
}

/// A bounded convex polyhedron as its faces, each a convex polygon of
/// vertices in order (orientation unspecified); empty when clipped away.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexPolyhedron {
    faces: Vec<Vec<Point3>>,
    /// Distance below which a vertex counts as on a clipping plane,
    /// session units (scaled to the starting box).
    eps: f64,
}

impl ConvexPolyhedron {
    /// The box `b` as a polyhedron (empty when `b` is).
    pub fn from_aabb(b: &Aabb) -> Self {
        let eps = 1e-12 * b.diagonal().max(1e-300);
        if b.is_empty() {
            return Self {
                faces: Vec::new(),
                eps,
            };
        }
        let c = b.corners();
        // Corner n has bit a set when it takes max on axis a.
        let at = |x: usize, y: usize, z: usize| {
            c.iter()
                .copied()
                .find(|p| {
                    [x, y, z]
                        .iter()
                        .enumerate()
                        .all(|(a, &s)| p[a] == if s == 1 { b.max[a] } else { b.min[a] })
                })
                .expect("a box corner")
        };
        let faces = vec![
            vec![at(0, 0, 0), at(0, 1, 0), at(0, 1, 1), at(0, 0, 1)],
            vec![at(1, 0, 0), at(1, 0, 1), at(1, 1, 1), at(1, 1, 0)],
            vec![at(0, 0, 0), at(0, 0, 1), at(1, 0, 1), at(1, 0, 0)],
            vec![at(0, 1, 0), at(1, 1, 0), at(1, 1, 1), at(0, 1, 1)],
            vec![at(0, 0, 0), at(1, 0, 0), at(1, 1, 0), at(0, 1, 0)],
            vec![at(0, 0, 1), at(0, 1, 1), at(1, 1, 1), at(1, 0, 1)],
        ];
        Self { faces, eps }
    }

    /// True when nothing is left.
    pub fn is_empty(&self) -> bool {
        self.faces.is_empty()
    }

    /// The faces (convex polygons, vertices in order around each).
    pub fn faces(&self) -> &[Vec<Point3>] {
        &self.faces
    }

    /// The tightest axis-aligned box around the polyhedron
    /// ([`Aabb::empty`] when it is empty).
    pub fn bounds(&self) -> Aabb {
        let mut b = Aabb::empty();
        for p in self.faces.iter().flatten() {
            b.grow(p);
        }
        b
    }

    /// Keep only the part inside `h`. A polyhedron reduced to a face, an
    /// edge or a point (the half-space only touches it) counts as empty.
    pub fn clip(&mut self, h: &HalfSpace) {
        if self.faces.is_empty() {
            return;
        }
        let len = h.normal.norm();
        if !(len.is_finite() && len > 0.0) {
            // A degenerate constraint `0 <= offset`: everywhere or nowhere.
            if h.offset < 0.0 || h.offset.is_nan() {
                self.faces.clear();
            }
            return;
        }
        let d = |p: &Point3| h.excess(p) / len;
        let eps = self.eps;
        if self.faces.iter().flatten().all(|p| d(p) <= eps) {
            return;
        }
        if self.faces.iter().flatten().all(|p| d(p) >= -eps) {
            self.faces.clear();
            return;
        }
        let mut cap: Vec<Point3> = Vec::new();
        let mut faces = Vec::with_capacity(self.faces.len() + 1);
        for face in &self.faces {
            let mut out = Vec::with_capacity(face.len() + 1);
            for (n, p) in face.iter().enumerate() {
                let q = &face[(n + 1) % face.len()];
                let (dp, dq) = (d(p), d(q));
                if dp <= eps {
                    out.push(*p);
                    if dp >= -eps {
                        cap.push(*p);
                    }
                }
                if (dp < -eps && dq > eps) || (dp > eps && dq < -eps) {
                    let t = dp / (dp - dq);
                    let x = p + (q - p) * t;
                    out.push(x);
                    cap.push(x);
                }
            }
            if out.len() >= 3 {
                faces.push(out);
            }
        }
        // The cap: the cut's points in order around their centroid.
        if cap.len() >= 3 {
            let centre = cap.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / cap.len() as f64;
            let n = h.normal / len;
            let helper = if n.x.abs() < 0.9 {
                Vector3::x()
            } else {
                Vector3::y()
            };
            let u = n.cross(&helper).normalize();
            let v = n.cross(&u);
            let mut keyed: Vec<(f64, Point3)> = cap
                .into_iter()
                .map(|p| {
                    let r = p.coords - centre;
                    (r.dot(&v).atan2(r.dot(&u)), p)
                })
                .collect();
            keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut ring: Vec<Point3> = Vec::with_capacity(keyed.len());
            for (_, p) in keyed {
                if ring.last().is_none_or(|l: &Point3| (l - p).norm() > eps) {
                    ring.push(p);
                }
            }
            while ring.len() > 1 && (ring[0] - ring[ring.len() - 1]).norm() <= eps {
                ring.pop();
            }
            if ring.len() >= 3 {
                faces.push(ring);
            }
        }
        if faces.len() < 4 {
            faces.clear();
        }
        self.faces = faces;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_cube() -> ConvexPolyhedron {
        ConvexPolyhedron::from_aabb(&Aabb::new([0.0; 3], [1.0; 3]))
    }

    #[test]
    fn an_unclipped_box_bounds_itself() {
        let b = Aabb::new([-1.0, 2.0, 0.5], [3.0, 2.5, 4.0]);
        let p = ConvexPolyhedron::from_aabb(&b);
        assert_eq!(p.faces().len(), 6);
        assert_eq!(p.bounds(), b);
        assert!(ConvexPolyhedron::from_aabb(&Aabb::empty()).is_empty());
    }

    #[test]
    fn a_diagonal_cut_leaves_a_tetrahedron_corner() {
        // x + y + z <= 1 keeps the corner tetrahedron at the origin.
        let mut p = unit_cube();
        p.clip(&HalfSpace::new(Vector3::new(1.0, 1.0, 1.0), 1.0));
        let b = p.bounds();
        for a in 0..3 {
            assert!(
                b.min[a].abs() < 1e-12 && (b.max[a] - 1.0).abs() < 1e-12,
                "{b:?}"
            );
        }
        assert_eq!(p.faces().len(), 4, "three box faces and the cut");
        // Now cut off the far side of the x axis: x <= 0.25 bounds y, z by
        // nothing new but x by 0.25.
        p.clip(&HalfSpace::new(Vector3::x(), 0.25));
        let b = p.bounds();
        assert!((b.max[0] - 0.25).abs() < 1e-12);
        assert!((b.max[1] - 1.0).abs() < 1e-12);
        // And y >= 0.5 leaves points with x + z <= 0.5, x <= 0.25.
        p.clip(&HalfSpace::new(-Vector3::y(), -0.5));
        let b = p.bounds();
        assert!((b.min[1] - 0.5).abs() < 1e-12);
        assert!((b.max[2] - 0.5).abs() < 1e-12, "{b:?}");
        assert!((b.max[0] - 0.25).abs() < 1e-12);
    }

    #[test]
    fn disjoint_or_touching_half_spaces_leave_nothing() {
        let mut p = unit_cube();
        p.clip(&HalfSpace::new(Vector3::x(), -0.1));
        assert!(p.is_empty());
        let mut p = unit_cube();
        // Touching only the face x = 0.
        p.clip(&HalfSpace::new(Vector3::x(), 0.0));
        assert!(p.is_empty());
        let mut p = unit_cube();
        p.clip(&HalfSpace::new(Vector3::zeros(), -1.0));
        assert!(p.is_empty());
    }

    #[test]
    fn bounds_equal_brute_force_extremes_of_random_cuts() {
        // Cones of planes through a point above the cube, like camera
        // frusta: compare the bounds with a dense sample of the region.
        let planes: Vec<HalfSpace> = (0..12)
            .map(|n| {
                let a = n as f64 * std::f64::consts::FRAC_PI_6;
                let normal = Vector3::new(a.cos(), a.sin(), 0.3 + 0.1 * (n % 3) as f64);
                let through = Point3::new(0.5 + 0.3 * a.cos(), 0.5 + 0.3 * a.sin(), 0.5);
                HalfSpace::new(normal, normal.dot(&through.coords))
            })
            .collect();
        let mut p = unit_cube();
        for h in &planes {
            p.clip(h);
        }
        let b = p.bounds();
        let mut brute = Aabb::empty();
        let n = 60;
        for i in 0..=n {
            for j in 0..=n {
                for k in 0..=n {
                    let q = Point3::new(i as f64, j as f64, k as f64) / n as f64;
                    if planes.iter().all(|h| h.excess(&q) <= 0.0) {
                        brute.grow(&q);
                    }
                }
            }
        }
        assert!(!brute.is_empty());
        for a in 0..3 {
            // The sample lies inside; the exact bounds are within a grid
            // step of it.
            assert!(b.min[a] <= brute.min[a] + 1e-12 && b.max[a] >= brute.max[a] - 1e-12);
            assert!(
                brute.min[a] - b.min[a] < 1.0 / n as f64 + 1e-9,
                "{a}: {b:?} {brute:?}"
            );
            assert!(
                b.max[a] - brute.max[a] < 1.0 / n as f64 + 1e-9,
                "{a}: {b:?} {brute:?}"
            );
        }
    }
}
