//! Capsule geometry checked against hand-computed values and brute force.
use super::*;

/// A capsule along +x from the origin, radius 2 at `a` and 1 at `b`,
/// axis length 4: sin of the half angle 1/4.
fn cone() -> Capsule {
    Capsule::new(Point3::origin(), Point3::new(4.0, 0.0, 0.0), 2.0, 1.0)
}

/// Brute-force distance to the union of swept spheres.
fn brute_distance(c: &Capsule, p: &Point3) -> f64 {
    (0..=200_000)
        .map(|i| {
            let t = i as f64 / 200_000.0;
            (p - c.axis_point(t)).norm() - c.radius_at(t)
        })
        .fold(f64::INFINITY, f64::min)
}

/// Deterministic pseudo-random numbers in [0, 1) (xorshift).
fn rng(seed: &mut u64) -> f64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn sdf_matches_hand_computed_values() {
    let c = cone();
    // Beyond the pole at a: distance to sphere a.
    assert!((c.sdf(&Point3::new(-3.0, 0.0, 0.0)) - 1.0).abs() < 1e-12);
    // Beyond the pole at b.
    assert!((c.sdf(&Point3::new(6.0, 0.0, 0.0)) - 1.0).abs() < 1e-12);
    // Centre of sphere a: both its cap and the side (tangent to it) are
    // r_a = 2 away.
    assert!((c.sdf(&Point3::origin()) + 2.0).abs() < 1e-12);
    // Beside the side: the tangent line is n.(y, x) = 2 with
    // n = (1/4, sqrt(15)/4). Point (2, 3): 0.5 + 3 sqrt(15)/4 - 2.
    let expected = 0.5 + 3.0 * 15f64.sqrt() / 4.0 - 2.0;
    assert!((c.sdf(&Point3::new(2.0, 3.0, 0.0)) - expected).abs() < 1e-12);
    // Same point rotated about the axis: same distance.
    assert!((c.sdf(&Point3::new(2.0, 0.0, -3.0)) - expected).abs() < 1e-12);
    // A surface point: the tangent point on sphere b.
    let tb = Point3::new(4.0 + 0.25, 15f64.sqrt() / 4.0, 0.0);
    assert!(c.sdf(&tb).abs() < 1e-12);
}

#[test]
fn sdf_outside_equals_distance_to_the_swept_spheres() {
    let c = Capsule::new(
        Point3::new(0.1, -0.2, 0.3),
        Point3::new(0.5, 0.4, 0.2),
        0.05,
        0.12,
    );
    let mut seed = 7;
    for _ in 0..200 {
        let p = Point3::new(
            rng(&mut seed) - 0.2,
            rng(&mut seed) - 0.6,
            rng(&mut seed) - 0.3,
        );
        let exact = c.sdf(&p);
        if exact > 0.0 {
            assert!((exact - brute_distance(&c, &p)).abs() < 1e-6, "at {p}");
            assert!(
                (exact - c.swept_sphere_distance(&p)).abs() < 1e-12,
                "at {p}"
            );
        } else {
            assert!(
                brute_distance(&c, &p) <= 1e-9,
                "inside point {p} must lie in a swept sphere"
            );
        }
    }
}

#[test]
fn sdf_inside_is_minus_the_distance_to_the_surface_samples() {
    let c = cone();
    let surface = c.surface_samples(0.01);
    for p in [
        Point3::new(1.0, 0.5, 0.0),
        Point3::new(3.5, 0.0, 0.3),
        Point3::new(-1.0, 0.2, 0.2),
    ] {
        let nearest = surface
            .iter()
            .map(|s| (s - p).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(c.sdf(&p) < 0.0);
        assert!(
            (c.sdf(&p) + nearest).abs() < 0.01,
            "at {p}: {} vs {nearest}",
            c.sdf(&p)
        );
    }
}

#[test]
fn a_sphere_inside_the_other_end_makes_a_sphere() {
    let c = Capsule::new(Point3::origin(), Point3::new(0.5, 0.0, 0.0), 1.0, 0.2);
    assert!((c.sdf(&Point3::new(0.0, 3.0, 0.0)) - 2.0).abs() < 1e-12);
    assert_eq!(c.bounding_sphere(), (Point3::origin(), 1.0));
    let point = Capsule::new(Point3::origin(), Point3::origin(), 0.3, 0.3);
    assert!((point.sdf(&Point3::new(1.0, 0.0, 0.0)) - 0.7).abs() < 1e-12);
    assert!(!point.surface_samples(0.05).is_empty());
}

#[test]
fn radius_is_interpolated_along_the_axis_and_clamped() {
    let c = cone();
    assert_eq!(c.radius_at(0.0), 2.0);
    assert_eq!(c.radius_at(0.5), 1.5);
    assert_eq!(c.radius_at(2.0), 1.0);
}

#[test]
fn bounding_box_and_sphere_enclose_the_solid() {
    let c = cone();
    assert_eq!(
        c.bounding_box(),
        Aabb::new([-2.0, -2.0, -2.0], [5.0, 2.0, 2.0])
    );
    let (centre, radius) = c.bounding_sphere();
    // (L + r_a + r_b) / 2 = 3.5, centred 1.5 from a.
    assert!((radius - 3.5).abs() < 1e-12);
    assert!((centre - Point3::new(1.5, 0.0, 0.0)).norm() < 1e-12);
    for p in c.surface_samples(0.1) {
        assert!((p - centre).norm() <= radius + 1e-9);
        assert!(c.bounding_box().inflated(1e-9).contains(&p));
    }
}

#[test]
fn surface_distance_of_parallel_and_crossing_capsules() {
    // Two parallel unit-radius capsules 3 apart: a gap of 1.
    let c1 = Capsule::new(Point3::origin(), Point3::new(2.0, 0.0, 0.0), 1.0, 1.0);
    let c2 = Capsule::new(
        Point3::new(0.0, 3.0, 0.0),
        Point3::new(2.0, 3.0, 0.0),
        1.0,
        1.0,
    );
    assert!((c1.surface_distance(&c2) - 1.0).abs() < 1e-9);
    // Crossing above each other: axes 1 apart in z, radii 0.2 and 0.3.
    let c3 = Capsule::new(
        Point3::new(1.0, -1.0, 1.0),
        Point3::new(1.0, 1.0, 1.0),
        0.2,
        0.3,
    );
    let c4 = Capsule::new(
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(2.0, 0.0, 0.0),
        0.2,
        0.2,
    );
    // Along c3 (y in [-1, 1]) the gap is sqrt(1 + y^2) - (0.25 + 0.05 y)
    // - 0.2, smallest where y / sqrt(1 + y^2) = 0.05: sqrt(1 - 0.05^2) - 0.45.
    let expected = (1.0 - 0.05f64 * 0.05).sqrt() - 0.45;
    assert!((c3.surface_distance(&c4) - expected).abs() < 1e-9);
    assert!((c4.surface_distance(&c3) - expected).abs() < 1e-9);
    // Overlapping: negative.
    let c5 = Capsule::new(
        Point3::new(1.0, 0.0, -1.0),
        Point3::new(1.0, 0.0, 1.0),
        0.1,
        0.1,
    );
    assert!(c4.surface_distance(&c5) < 0.0);
}

#[test]
fn surface_distance_matches_sampled_surfaces() {
    let mut seed = 99;
    for _ in 0..20 {
        let mut p = || Point3::new(rng(&mut seed), rng(&mut seed), rng(&mut seed));
        let c1 = Capsule::new(p(), p(), 0.05, 0.1);
        let c2 = Capsule::new(p() + Vector3::x(), p() + Vector3::x(), 0.08, 0.03);
        let s1 = c1.surface_samples(0.004);
        let sampled = s1.iter().map(|q| c2.sdf(q)).fold(f64::INFINITY, f64::min);
        let exact = c1.surface_distance(&c2);
        assert!(
            exact <= sampled + 1e-9,
            "the exact gap cannot exceed a sampled one"
        );
        assert!(sampled - exact < 0.004, "{sampled} vs {exact}");
    }
}

#[test]
fn surface_samples_lie_on_the_surface_and_cover_it() {
    let c = Capsule::new(
        Point3::new(0.0, 0.0, 0.1),
        Point3::new(0.05, 0.1, 0.3),
        0.03,
        0.015,
    );
    let spacing = 0.004;
    let samples = c.surface_samples(spacing);
    assert!(samples.iter().all(|p| c.sdf(p).abs() < 1e-12));
    // Random surface points (projected from random directions).
    let mut seed = 3;
    let centre = c.axis_point(0.5);
    for _ in 0..300 {
        let d = Vector3::new(
            rng(&mut seed) - 0.5,
            rng(&mut seed) - 0.5,
            rng(&mut seed) - 0.5,
        );
        let mut q = centre + d * (0.2 / d.norm());
        // March inward onto the surface (sdf is exact, so this converges).
        for _ in 0..100 {
            let s = c.sdf(&q);
            q -= (q - centre).normalize() * s.min((q - centre).norm() * 0.5);
        }
        let nearest = samples
            .iter()
            .map(|s| (s - q).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(
            nearest <= spacing,
            "surface point {q} is {nearest} from every sample"
        );
    }
    // Both poles are sampled.
    let u = (c.b - c.a).normalize();
    for pole in [c.a - u * c.radius_a, c.b + u * c.radius_b] {
        assert!(samples.iter().any(|s| (s - pole).norm() < 1e-12));
    }
}

#[test]
fn nearest_axis_parameter_projects_onto_the_segment_and_clamps() {
    let c = Capsule::new(Point3::origin(), Point3::new(2.0, 0.0, 0.0), 0.5, 0.3);
    assert_eq!(c.nearest_axis_parameter(&Point3::new(0.5, 1.0, -3.0)), 0.25);
    assert_eq!(c.nearest_axis_parameter(&Point3::new(-1.0, 1.0, 0.0)), 0.0);
    assert_eq!(c.nearest_axis_parameter(&Point3::new(5.0, 0.0, 0.0)), 1.0);
    let dot = Capsule::new(Point3::origin(), Point3::origin(), 0.5, 0.5);
    assert_eq!(dot.nearest_axis_parameter(&Point3::new(1.0, 2.0, 3.0)), 0.0);
}
