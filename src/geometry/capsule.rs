//! Tapered capsules: the primitive the synthetic creatures are built from
//! (DESIGN.md, the synthetic stage) and the bones of the ground truth
//! (FORMATS.md section 4).

use super::Point3;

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
