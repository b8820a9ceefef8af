//! Orthonormal frames around a direction, shared by the capsule sampling
//! and the creatures' inverse kinematics (STYLE.md: geometry lives once).

use super::Vector3;

/// Two unit vectors `(e1, e2)` perpendicular to `axis` and to each other,
/// such that `(e1, e2, axis / |axis|)` is a right-handed orthonormal frame
/// (`e1 x e2 = axis / |axis|`). `axis` need not be unit; a zero or
/// non-finite axis is treated as `+z`. Deterministic: `e1 = axis x x`
/// normalized (or `axis x y` when the axis is within ~26 degrees of x).
pub fn perpendicular_pair(axis: &Vector3) -> (Vector3, Vector3) {
    let u = axis
        .try_normalize(0.0)
        .filter(|u| u.iter().all(|c| c.is_finite()))
        .unwrap_or_else(Vector3::z);
    let helper = if u.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = u.cross(&helper).normalize();
    let e2 = u.cross(&e1);
    (e1, e2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pair_completes_any_axis_to_a_right_handed_orthonormal_frame() {
        let axes = [
            Vector3::x(),
            -Vector3::x(),
            Vector3::y(),
            Vector3::z(),
            -Vector3::z(),
            Vector3::new(0.95, 0.1, -0.3),
            Vector3::new(1.0, 2.0, 3.0),
            Vector3::new(-0.2, 1e-9, 7.0),
        ];
        for axis in axes {
            let u = axis.normalize();
            let (e1, e2) = perpendicular_pair(&axis);
            assert!((e1.norm() - 1.0).abs() < 1e-12 && (e2.norm() - 1.0).abs() < 1e-12);
            assert!(e1.dot(&u).abs() < 1e-12 && e2.dot(&u).abs() < 1e-12);
            assert!(e1.dot(&e2).abs() < 1e-12, "{axis}: not perpendicular");
            assert!((e1.cross(&e2) - u).norm() < 1e-12, "{axis}: left-handed");
        }
        // Known values: around +z, e1 = z x x = y and e2 = z x y = -x.
        let (e1, e2) = perpendicular_pair(&Vector3::new(0.0, 0.0, 2.0));
        assert!((e1 - Vector3::y()).norm() < 1e-12 && (e2 + Vector3::x()).norm() < 1e-12);
        // A zero axis is +z.
        assert_eq!(perpendicular_pair(&Vector3::zeros()), (e1, e2));
    }
}
