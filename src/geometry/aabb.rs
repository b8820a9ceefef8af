//! Axis-aligned boxes: the capture volume (`[volume]` in session.toml) and,
//! later, each frame's bounding volume (thesis 4.2).

use super::Point3;
use serde::{Deserialize, Serialize};

/// An axis-aligned box in world coordinates (session units), `min <= max`
/// on every axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    /// Corner with the smallest coordinates.
    pub min: [f64; 3],
    /// Corner with the largest coordinates.
    pub max: [f64; 3],
}

impl Aabb {
    /// The box spanning `min` to `max`.
    pub fn new(min: [f64; 3], max: [f64; 3]) -> Self {
        Self { min, max }
    }

    /// The empty box (inverted), the identity for [`Aabb::grow`].
    pub fn empty() -> Self {
        Self {
            min: [f64::INFINITY; 3],
            max: [f64::NEG_INFINITY; 3],
        }
    }

    /// True when no point is inside (some axis has `min > max`).
    pub fn is_empty(&self) -> bool {
        (0..3).any(|i| self.min[i] > self.max[i])
    }

    /// Enlarge the box to contain `p`.
    pub fn grow(&mut self, p: &Point3) {
        for i in 0..3 {
            self.min[i] = self.min[i].min(p[i]);
            self.max[i] = self.max[i].max(p[i]);
        }
    }

    /// Enlarge the box by `margin` on every side.
    pub fn inflated(&self, margin: f64) -> Self {
        Self {
            min: [0, 1, 2].map(|i| self.min[i] - margin),
            max: [0, 1, 2].map(|i| self.max[i] + margin),
        }
    }

    /// Side lengths along x, y, z.
    pub fn size(&self) -> [f64; 3] {
        [0, 1, 2].map(|i| self.max[i] - self.min[i])
    }

    /// Length of the diagonal (the creature-size normalizer of docs/FORMATS.md 4).
    pub fn diagonal(&self) -> f64 {
        let s = self.size();
        (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt()
    }

    /// Centre point.
    pub fn centre(&self) -> Point3 {
        Point3::new(
            0.5 * (self.min[0] + self.max[0]),
            0.5 * (self.min[1] + self.max[1]),
            0.5 * (self.min[2] + self.max[2]),
        )
    }

    /// True when `p` is inside or on the boundary.
    pub fn contains(&self, p: &Point3) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }

    /// The eight corners.
    pub fn corners(&self) -> [Point3; 8] {
        let (a, b) = (self.min, self.max);
        [0, 1, 2, 3, 4, 5, 6, 7].map(|k| {
            Point3::new(
                if k & 1 == 0 { a[0] } else { b[0] },
                if k & 2 == 0 { a[1] } else { b[1] },
                if k & 4 == 0 { a[2] } else { b[2] },
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grow_and_measure() {
        let mut b = Aabb::empty();
        assert!(b.is_empty());
        b.grow(&Point3::new(1.0, 2.0, 3.0));
        b.grow(&Point3::new(-1.0, 0.0, 3.0));
        assert_eq!(b.size(), [2.0, 2.0, 0.0]);
        assert!((b.diagonal() - 8f64.sqrt()).abs() < 1e-12);
        assert!(b.contains(&Point3::new(0.0, 1.0, 3.0)));
        assert!(!b.contains(&Point3::new(0.0, 1.0, 3.1)));
        assert_eq!(b.corners().len(), 8);
    }
}
