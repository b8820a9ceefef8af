//! Ray casting against tapered capsules ("round cones": the convex hull of
//! two spheres), the primitive the synthetic creatures are made of. Used by
//! the synthetic renderer (DESIGN.md, the synthetic stage), which casts one
//! ray per pixel from each camera centre.
//!
//! The lateral surface is the cone tangent to both spheres, as in Inigo
//! Quilez's analytic round-cone intersection
//! (<https://iquilezles.org/articles/intersectors/>), made robust here:
//! both roots of the cone quadratic are considered (rays steeper than the
//! cone), each sphere only counts where it is part of the hull (its cap),
//! and a capsule whose one sphere contains the other is that sphere.
//!
//! Because every pixel ray of a camera starts at the same point, the terms
//! that depend only on the origin are computed once per (camera, capsule)
//! in [`CapsuleFromOrigin`]; a ray then costs a few dot products.

use super::{Capsule, Point3, Ray, Vector3};

/// Which part of a tapered capsule's surface a ray hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CapsulePart {
    /// The spherical cap around `a` (radius `radius_a`).
    CapA,
    /// The spherical cap around `b` (radius `radius_b`).
    CapB,
    /// The conical side between the two caps.
    Side,
}

/// The first hit of a ray with a capsule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CapsuleHit {
    /// Distance along the (unit) ray direction to the hit point, session
    /// units; `>= 0`.
    pub distance: f64,
    /// Outward unit surface normal at the hit point, world coordinates.
    pub normal: Vector3,
    /// The part of the surface that was hit.
    pub part: CapsulePart,
}

/// A capsule prepared for many rays that share one origin (a camera
/// centre): the origin-dependent terms of the intersection are computed
/// once. World coordinates, session units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CapsuleFromOrigin {
    origin: Point3,
    a: Point3,
    b: Point3,
    ra: f64,
    rb: f64,
    /// `b - a`.
    ba: Vector3,
    /// `origin - a`, `origin - b`.
    oa: Vector3,
    ob: Vector3,
    /// `|b - a|^2`, `ra - rb`, `|b - a|^2 - (ra - rb)^2`.
    m0: f64,
    rr: f64,
    d2: f64,
    /// `ba . oa`, `oa . oa`, `ob . ob`.
    m1: f64,
    m5: f64,
    m7: f64,
    /// Centre of the bounding sphere minus the origin, and
    /// `|centre - origin|^2 - radius^2` (early rejection).
    bound_oc: Vector3,
    bound_c: f64,
    /// True when one sphere contains the other: the hull is the sphere
    /// `single` (`a` if true, `b` if false).
    degenerate: Option<bool>,
}

impl CapsuleFromOrigin {
    /// Prepare `capsule` for rays starting at `origin`. The origin is
    /// expected outside the capsule (a camera never sits inside a bone);
    /// from inside, no ray has a first (entering) hit.
    pub fn new(capsule: &Capsule, origin: &Point3) -> Self {
        let (a, b) = (capsule.a, capsule.b);
        let (ra, rb) = (capsule.radius_a.max(0.0), capsule.radius_b.max(0.0));
        let ba = b - a;
        let oa = origin - a;
        let ob = origin - b;
        let m0 = ba.dot(&ba);
        let rr = ra - rb;
        let d2 = m0 - rr * rr;
        // One sphere inside the other (or coincident centres): the hull is
        // the larger sphere.
        let degenerate = if d2 <= 1e-12 * m0.max(ra * ra).max(rb * rb).max(f64::MIN_POSITIVE) {
            Some(ra >= rb)
        } else {
            None
        };
        let (centre, radius) = capsule.bounding_sphere();
        let bound_oc = centre - origin;
        Self {
            origin: *origin,
            a,
            b,
            ra,
            rb,
            ba,
            oa,
            ob,
            m0,
            rr,
            d2,
            m1: ba.dot(&oa),
            m5: oa.dot(&oa),
            m7: ob.dot(&ob),
            bound_oc,
            bound_c: bound_oc.dot(&bound_oc) - radius * radius,
            degenerate,
        }
    }

    /// The ray origin this capsule was prepared for.
    pub fn origin(&self) -> Point3 {
        self.origin
    }

    /// Distance along the unit direction `dir` to the first point where the
    /// ray enters the capsule, and the part hit; `None` on a miss.
    /// `dir` must be unit length (the distance is in units of `dir`).
    #[inline]
    pub fn distance(&self, dir: &Vector3) -> Option<(f64, CapsulePart)> {
        // Early rejection against the bounding sphere.
        let mb = dir.dot(&self.bound_oc);
        if mb * mb - self.bound_c < 0.0 || (mb < 0.0 && self.bound_c > 0.0) {
            return None;
        }
        let m3 = dir.dot(&self.oa);
        let m6 = dir.dot(&self.ob);
        if let Some(is_a) = self.degenerate {
            return if is_a {
                sphere_entry(m3, self.m5, self.ra).map(|t| (t, CapsulePart::CapA))
            } else {
                sphere_entry(m6, self.m7, self.rb).map(|t| (t, CapsulePart::CapB))
            };
        }
        let m2 = dir.dot(&self.ba);
        let mut best: Option<(f64, CapsulePart)> = None;
        let mut consider = |t: f64, part: CapsulePart| {
            if t >= 0.0 && best.is_none_or(|(bt, _)| t < bt) {
                best = Some((t, part));
            }
        };
        // Axial coordinate of the ray point at t, shifted so the side spans
        // 0 < y < d2 (IQ's y).
        let axial = |t: f64| self.m1 - self.ra * self.rr + t * m2;

        // The side: d2 |q|^2 - (ba.q)^2 + 2 ra rr (ba.q) - ra^2 m0 = 0 with
        // q = oa + t dir, i.e. k2 t^2 + 2 k1 t + k0 = 0.
        let k2 = self.d2 - m2 * m2;
        let k1 = self.d2 * m3 - self.m1 * m2 + m2 * self.rr * self.ra;
        let k0 = self.d2 * self.m5 - self.m1 * self.m1 + 2.0 * self.m1 * self.rr * self.ra
            - self.m0 * self.ra * self.ra;
        let side_root = |t: f64, consider: &mut dyn FnMut(f64, CapsulePart)| {
            let y = axial(t);
            // Entering: the (unnormalized) normal d2 q - ba y faces the ray.
            if y > 0.0 && y < self.d2 && self.d2 * (m3 + t) - m2 * y < 0.0 {
                consider(t, CapsulePart::Side);
            }
        };
        let scale = self.d2.abs().max(1e-300);
        if k2.abs() > 1e-12 * scale {
            let h = k1 * k1 - k0 * k2;
            if h >= 0.0 {
                // Numerically stable roots.
                let q = -(k1 + k1.signum() * h.sqrt());
                side_root(q / k2, &mut consider);
                if q != 0.0 {
                    side_root(k0 / q, &mut consider);
                }
            }
        } else if k1 != 0.0 {
            side_root(-k0 / (2.0 * k1), &mut consider);
        }

        // The caps, only where each sphere is part of the hull.
        if let Some(t) = sphere_entry(m3, self.m5, self.ra)
            && axial(t) <= 0.0
        {
            consider(t, CapsulePart::CapA);
        }
        if let Some(t) = sphere_entry(m6, self.m7, self.rb)
            && axial(t) >= self.d2
        {
            consider(t, CapsulePart::CapB);
        }
        best
    }

    /// Outward unit normal at the point at distance `t` along `dir` on the
    /// given part (as returned by [`CapsuleFromOrigin::distance`]).
    pub fn normal(&self, dir: &Vector3, t: f64, part: CapsulePart) -> Vector3 {
        let p = self.origin + dir * t;
        let n = match part {
            CapsulePart::CapA => p - self.a,
            CapsulePart::CapB => p - self.b,
            CapsulePart::Side => {
                let q = p - self.a;
                let y = self.ba.dot(&q) - self.ra * self.rr;
                q * self.d2 - self.ba * y
            }
        };
        n.try_normalize(1e-300).unwrap_or_else(|| -dir)
    }

    /// The first hit (distance, normal, part) of the ray with direction
    /// `dir` (unit) from the prepared origin.
    pub fn hit(&self, dir: &Vector3) -> Option<CapsuleHit> {
        self.distance(dir).map(|(distance, part)| CapsuleHit {
            distance,
            normal: self.normal(dir, distance, part),
            part,
        })
    }
}

/// Entry distance of a unit ray into a sphere, given `m = dir . (o - c)` and
/// `c2 = |o - c|^2`; `None` on a miss or when the entry is behind the origin.
#[inline]
fn sphere_entry(m: f64, c2: f64, r: f64) -> Option<f64> {
    let h = m * m - c2 + r * r;
    if h < 0.0 {
        return None;
    }
    let t = -m - h.sqrt();
    (t >= 0.0).then_some(t)
}

impl Capsule {
    /// The first point where `ray` enters this capsule: distance along the
    /// ray and outward normal; `None` on a miss or when the origin is inside
    /// (see [`CapsuleFromOrigin`] to cast many rays from one origin).
    pub fn intersect_ray(&self, ray: &Ray) -> Option<CapsuleHit> {
        CapsuleFromOrigin::new(self, &ray.origin).hit(&ray.direction.into_inner())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Unit;

    fn capsule(a: [f64; 3], b: [f64; 3], ra: f64, rb: f64) -> Capsule {
        Capsule {
            a: Point3::from(a),
            b: Point3::from(b),
            radius_a: ra,
            radius_b: rb,
        }
    }

    fn ray(origin: [f64; 3], dir: [f64; 3]) -> Ray {
        Ray {
            origin: Point3::from(origin),
            direction: Unit::new_normalize(Vector3::from(dir)),
        }
    }

    /// Distance from `p` to the capsule surface straight from its
    /// definition (the union of the spheres centred on the axis with
    /// linearly interpolated radius): min over t of |p - axis(t)| - r(t),
    /// a convex function of t, minimised by ternary search.
    fn definitional_distance(c: &Capsule, p: &Point3) -> f64 {
        let f = |t: f64| {
            let axis = c.a + (c.b - c.a) * t;
            (p - axis).norm() - (c.radius_a + (c.radius_b - c.radius_a) * t)
        };
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..100 {
            let m1 = lo + (hi - lo) / 3.0;
            let m2 = hi - (hi - lo) / 3.0;
            if f(m1) < f(m2) {
                hi = m2;
            } else {
                lo = m1;
            }
        }
        f(0.5 * (lo + hi)).min(f(0.0)).min(f(1.0))
    }

    #[test]
    fn a_sphere_is_hit_at_its_near_pole() {
        // a == b: the capsule is a sphere of radius 0.5 at (0, 0, 5).
        let c = capsule([0.0, 0.0, 5.0], [0.0, 0.0, 5.0], 0.5, 0.5);
        let hit = c.intersect_ray(&ray([0.0; 3], [0.0, 0.0, 1.0])).unwrap();
        assert!((hit.distance - 4.5).abs() < 1e-12, "{hit:?}");
        assert!((hit.normal - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        // Off-centre: ray at height 0.3 along x hits at x = -0.4.
        let c = capsule([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0.5, 0.5);
        let hit = c
            .intersect_ray(&ray([-3.0, 0.3, 0.0], [1.0, 0.0, 0.0]))
            .unwrap();
        assert!((hit.distance - 2.6).abs() < 1e-12);
        assert!((hit.normal - Vector3::new(-0.8, 0.6, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn a_cylinder_is_hit_on_its_side_and_its_caps() {
        // Axis along x from 0 to 2, radius 0.25.
        let c = capsule([0.0, 0.0, 0.0], [2.0, 0.0, 0.0], 0.25, 0.25);
        let hit = c
            .intersect_ray(&ray([1.0, 0.0, 3.0], [0.0, 0.0, -1.0]))
            .unwrap();
        assert!((hit.distance - 2.75).abs() < 1e-12);
        assert_eq!(hit.part, CapsulePart::Side);
        assert!((hit.normal - Vector3::z()).norm() < 1e-12);
        // Along the axis: the hemispherical cap at a, at x = -0.25.
        let hit = c
            .intersect_ray(&ray([-5.0, 0.0, 0.0], [1.0, 0.0, 0.0]))
            .unwrap();
        assert!((hit.distance - 4.75).abs() < 1e-12);
        assert_eq!(hit.part, CapsulePart::CapA);
        assert!((hit.normal + Vector3::x()).norm() < 1e-12);
        // From beyond b, the cap at b.
        let hit = c
            .intersect_ray(&ray([7.0, 0.1, 0.0], [-1.0, 0.0, 0.0]))
            .unwrap();
        assert_eq!(hit.part, CapsulePart::CapB);
        let expected = 7.0 - 2.0 - (0.25f64 * 0.25 - 0.01).sqrt();
        assert!((hit.distance - expected).abs() < 1e-12);
    }

    #[test]
    fn a_tapered_capsule_side_is_the_tangent_cone() {
        // ra = 0.3 at the origin, rb = 0.1 at x = 2: the tangent cone has
        // sin(phi) = 0.1. A ray straight down onto the side at x = 1 hits
        // where the side's height is h(1): the side's supporting line at
        // offset w cos(phi) + s sin(phi) = ra, so w = (0.3 - 0.1 s)/cos(phi).
        let c = capsule([0.0, 0.0, 0.0], [2.0, 0.0, 0.0], 0.3, 0.1);
        let hit = c
            .intersect_ray(&ray([1.0, 0.0, 2.0], [0.0, 0.0, -1.0]))
            .unwrap();
        let cos_phi = (1.0f64 - 0.01).sqrt();
        // For a vertical line at x = 1 the contact satisfies
        // z cos(phi) + 1 * sin(phi) = 0.3 with normal (sin, 0, cos).
        let z = (0.3 - 0.1) / cos_phi;
        assert!((hit.distance - (2.0 - z)).abs() < 1e-12, "{hit:?}");
        assert!((hit.normal - Vector3::new(0.1, 0.0, cos_phi)).norm() < 1e-12);
    }

    #[test]
    fn rays_that_pass_by_or_point_away_miss() {
        let c = capsule([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.2, 0.1);
        assert!(
            c.intersect_ray(&ray([0.5, 0.0, 2.0], [0.0, 1.0, 0.0]))
                .is_none()
        );
        assert!(
            c.intersect_ray(&ray([0.5, 0.0, 2.0], [0.0, 0.0, 1.0]))
                .is_none()
        );
        assert!(
            c.intersect_ray(&ray([-3.0, 0.5, 0.0], [1.0, 0.0, 0.0]))
                .is_none()
        );
        // Steep ray along the axis direction but offset beyond the radius.
        assert!(
            c.intersect_ray(&ray([-3.0, 0.0, 0.21], [1.0, 0.0, 0.0]))
                .is_none()
        );
    }

    #[test]
    fn a_ray_from_far_away_hits_where_the_definition_says() {
        let c = capsule([0.1, -0.2, 0.3], [0.4, 0.1, 0.5], 0.05, 0.02);
        let target = Point3::new(0.25, -0.05, 0.4);
        let origin = Point3::new(120.0, -80.0, 45.0);
        let hit = c
            .intersect_ray(&ray(origin.coords.into(), (target - origin).into()))
            .unwrap();
        let p = origin + (target - origin).normalize() * hit.distance;
        assert!(definitional_distance(&c, &p).abs() < 1e-9);
        assert!(hit.distance > 100.0);
    }

    #[test]
    fn grazing_rays_split_at_the_radius() {
        // Cylinder radius 0.25 along x; rays along y at height z.
        let c = capsule([0.0, 0.0, 0.0], [2.0, 0.0, 0.0], 0.25, 0.25);
        let hit = c.intersect_ray(&ray([1.0, -3.0, 0.25 - 1e-7], [0.0, 1.0, 0.0]));
        let hit = hit.expect("a ray just inside the radius hits");
        assert!((hit.distance - 3.0).abs() < 1e-3);
        assert!(hit.normal.z > 0.999);
        assert!(
            c.intersect_ray(&ray([1.0, -3.0, 0.25 + 1e-7], [0.0, 1.0, 0.0]))
                .is_none()
        );
        // Same at the spherical cap of a sphere.
        let s = capsule([0.0; 3], [0.0; 3], 1.0, 1.0);
        assert!(
            s.intersect_ray(&ray([-5.0, 1.0 - 1e-7, 0.0], [1.0, 0.0, 0.0]))
                .is_some()
        );
        assert!(
            s.intersect_ray(&ray([-5.0, 1.0 + 1e-7, 0.0], [1.0, 0.0, 0.0]))
                .is_none()
        );
    }

    #[test]
    fn a_sphere_inside_the_other_is_just_the_big_sphere() {
        let c = capsule([0.0, 0.0, 0.0], [0.1, 0.0, 0.0], 0.5, 0.2);
        let hit = c
            .intersect_ray(&ray([0.0, 0.0, 3.0], [0.0, 0.0, -1.0]))
            .unwrap();
        assert!((hit.distance - 2.5).abs() < 1e-12);
        assert_eq!(hit.part, CapsulePart::CapA);
    }

    #[test]
    fn from_inside_there_is_no_entering_hit() {
        let c = capsule([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.2, 0.1);
        assert!(
            c.intersect_ray(&ray([0.5, 0.0, 0.0], [0.0, 0.0, 1.0]))
                .is_none()
        );
    }

    /// Deterministic pseudo-random numbers in [0, 1) for the sweep below.
    fn unit(k: u64) -> f64 {
        let mut z = k
            .wrapping_add(0x9E37_79B9_7F4A_7C15)
            .wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 31)).wrapping_mul(0x94D0_49BB_1331_11EB);
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn every_hit_lies_on_the_surface_and_every_miss_stays_outside() {
        let mut hits = 0;
        for k in 0..2000u64 {
            let r = |i: u64| unit(k * 16 + i) * 2.0 - 1.0;
            let c = capsule(
                [r(0) * 0.2, r(1) * 0.2, r(2) * 0.2],
                [r(3) * 0.3, r(4) * 0.3, r(5) * 0.3],
                0.02 + 0.1 * unit(k * 16 + 6),
                0.02 + 0.1 * unit(k * 16 + 7),
            );
            let origin = Point3::new(r(8) * 3.0, r(9) * 3.0, 2.0 + r(10));
            let aim = Point3::new(r(11) * 0.4, r(12) * 0.4, r(13) * 0.4);
            let dir = (aim - origin).normalize();
            let rr = Ray {
                origin,
                direction: Unit::new_unchecked(dir),
            };
            match c.intersect_ray(&rr) {
                Some(hit) => {
                    hits += 1;
                    let p = origin + dir * hit.distance;
                    let d = definitional_distance(&c, &p);
                    assert!(d.abs() < 1e-9, "case {k}: hit point off the surface by {d}");
                    // The normal is the gradient of the distance: stepping
                    // along it leaves the capsule at unit rate.
                    let out = definitional_distance(&c, &(p + hit.normal * 1e-4));
                    assert!((out - 1e-4).abs() < 2e-6, "case {k}: normal off ({out})");
                    // Nothing of the capsule lies before the hit on the ray.
                    for j in 1..50 {
                        let q = origin + dir * (hit.distance * j as f64 / 50.0);
                        assert!(definitional_distance(&c, &q) > -1e-12, "case {k}");
                    }
                }
                None => {
                    // The distance to a convex body along a line is convex:
                    // its minimum over the ray must stay outside.
                    let along = |s: f64| definitional_distance(&c, &(origin + dir * s));
                    let (mut lo, mut hi) = (0.0f64, 6.0f64);
                    for _ in 0..100 {
                        let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
                        if along(m1) < along(m2) {
                            hi = m2;
                        } else {
                            lo = m1;
                        }
                    }
                    let closest = along(0.5 * (lo + hi));
                    assert!(
                        closest > -1e-9,
                        "case {k}: a miss passes {closest} inside the capsule"
                    );
                }
            }
        }
        assert!(hits > 150, "the sweep should hit often, got {hits}");
    }
}
