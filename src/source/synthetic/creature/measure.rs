//! Measurements of a creature pose against the fairness rule of the
//! synthetic stage (DESIGN.md, "The synthetic stage"): the default voxel,
//! distances to the body, how far a limb tip protrudes, and the gaps
//! between limbs.
//!
//! Definitions used throughout (and by the truth's `visible` flag):
//!
//! - The *default voxel* `v` of a frame is the longest side of that frame's
//!   bounding box (all bones) divided by [`DEFAULT_GRID`] (the carving
//!   stage's default resolution, DESIGN.md 3).
//! - The *body* is the union of the bones with `limb == None`; the *body
//!   distance* of a point is the minimum of their signed distances.
//! - The *outside part* of a limb is the set of its surface points whose
//!   body distance exceeds one voxel. Measured on the capsules' surface
//!   samples at spacing `v / 4`.
//! - A tip's *protrusion* is its body distance plus its end-cap radius: how
//!   far the end cap reaches beyond the body surface.

use super::super::{Bone, CreaturePose};
use crate::geometry::{Aabb, Point3};
use std::collections::HashMap;

/// Voxels along the longest side of the subject's box in the carving
/// stage's default grid (DESIGN.md 3, thesis 4.2).
pub const DEFAULT_GRID: usize = 128;

/// Spacing of the surface samples of the outside-part test, in voxels.
const SAMPLE_SPACING_VOXELS: f64 = 0.25;

/// Pairs whose sampled gap is beyond this many voxels are reported at this
/// value: the test only needs to know they clear the rule.
const GAP_CUTOFF_VOXELS: f64 = 4.0;

/// The box of all bones of `pose` (world coordinates).
pub fn pose_bounds(pose: &CreaturePose) -> Aabb {
    let mut bounds = Aabb::empty();
    for bone in &pose.bones {
        let b = bone.capsule.bounding_box();
        bounds.grow(&Point3::from(b.min));
        bounds.grow(&Point3::from(b.max));
    }
    bounds
}

/// The default voxel edge of `pose`'s frame: the longest side of its box
/// divided by [`DEFAULT_GRID`], session units.
pub fn default_voxel(pose: &CreaturePose) -> f64 {
    let size = pose_bounds(pose).size();
    size[0].max(size[1]).max(size[2]) / DEFAULT_GRID as f64
}

/// Signed distance from `p` to the body (the bones that are no limb);
/// `+inf` for a creature without body bones.
pub fn body_distance(bones: &[Bone], p: &Point3) -> f64 {
    bones
        .iter()
        .filter(|b| b.limb.is_none())
        .map(|b| b.capsule.sdf(p))
        .fold(f64::INFINITY, f64::min)
}

/// The distal bone of limb `limb`: its last bone in `bones` (chains list
/// their bones proximal first), whose end `b` is the limb tip. `None` when
/// the limb has no bone.
pub fn last_bone(bones: &[Bone], limb: usize) -> Option<&Bone> {
    bones.iter().rev().find(|b| b.limb == Some(limb))
}

/// How far the end cap of limb tip `limb` reaches beyond the body surface
/// (its body distance plus the end-cap radius), session units; negative
/// when the whole cap is buried. `None` when the limb has no bone.
pub fn tip_protrusion(bones: &[Bone], limb: usize) -> Option<f64> {
    let last = last_bone(bones, limb)?;
    Some(body_distance(bones, &last.capsule.b) + last.capsule.radius_b)
}

/// The protrusion (session units) from which a tip counts as visible: its
/// end cap must clear the body by at least its own radius and by at least
/// two voxels (the resolution at which a carving can show it).
pub fn visibility_threshold(tip_radius: f64, voxel: f64) -> f64 {
    tip_radius.max(2.0 * voxel)
}

/// The fairness figures of one pose (DESIGN.md, "The synthetic stage").
#[derive(Debug, Clone, PartialEq)]
pub struct Fairness {
    /// The frame's default voxel, session units.
    pub voxel: f64,
    /// Smallest distance between whole bones of different limbs, their
    /// parts buried in the body included (body bones are not compared),
    /// session units; negative where two limbs interpenetrate.
    pub limb_clearance: f64,
    /// Smallest gap between the outside parts of different limbs, session
    /// units, a conservative lower bound (the sampled gap minus the
    /// sampling tolerance), reported as at most `4 v`.
    pub outside_gap: f64,
    /// Names of the two bones that realize `limb_clearance`.
    pub tightest: Option<(String, String)>,
    /// Names of the two bones that realize `outside_gap`, when any pair
    /// comes closer than the cutoff.
    pub closest: Option<(String, String)>,
}

impl Fairness {
    /// The outside gap in voxels; the rule asks for at least 2.
    pub fn gap_voxels(&self) -> f64 {
        self.outside_gap / self.voxel
    }
}

/// Measure `pose` against the fairness rule: the clearance between whole
/// limb bones and the gap between the outside parts of different limbs.
///
/// Each pair of bones of different limbs is first measured exactly
/// ([`crate::geometry::Capsule::surface_distance`]); a pair at least the
/// cutoff apart needs nothing more. Closer pairs are measured between their
/// outside surface samples (spacing `s = v / 4`, so every surface point is
/// within `s / sqrt 2` of a sample): the gap reported is the smallest
/// sample distance minus `sqrt 2 s`, which cannot exceed the true gap.
pub fn fairness(pose: &CreaturePose) -> Fairness {
    let voxel = default_voxel(pose);
    let cutoff = GAP_CUTOFF_VOXELS * voxel;
    let spacing = SAMPLE_SPACING_VOXELS * voxel;
    let tolerance = std::f64::consts::SQRT_2 * spacing;
    let limbs: Vec<&Bone> = pose.bones.iter().filter(|b| b.limb.is_some()).collect();
    let mut report = Fairness {
        voxel,
        limb_clearance: f64::INFINITY,
        outside_gap: cutoff,
        tightest: None,
        closest: None,
    };
    // Surface samples per limb bone, computed when first needed.
    let mut samples: Vec<Option<Vec<Point3>>> = vec![None; limbs.len()];
    for i in 0..limbs.len() {
        for j in i + 1..limbs.len() {
            let (bi, bj) = (limbs[i], limbs[j]);
            if bi.limb == bj.limb {
                continue;
            }
            let d = bi.capsule.surface_distance(&bj.capsule);
            if d < report.limb_clearance {
                report.limb_clearance = d;
                report.tightest = Some((bi.name.clone(), bj.name.clone()));
            }
            if d >= cutoff {
                continue;
            }
            // Only samples that could be within the cutoff of the other bone.
            let reach = cutoff + tolerance;
            for k in [i, j] {
                if samples[k].is_none() {
                    samples[k] = Some(limbs[k].capsule.surface_samples(spacing));
                }
            }
            // The outside samples of limb bone `k` within `reach` of `other`
            // (its bounding sphere first, the cheap test).
            let near = |k: usize, other: &Bone| -> Vec<Point3> {
                let (centre, radius) = other.capsule.bounding_sphere();
                let ball = (radius + reach).powi(2);
                samples[k]
                    .as_deref()
                    .unwrap_or(&[])
                    .iter()
                    .copied()
                    .filter(|p| (p - centre).norm_squared() < ball)
                    .filter(|p| other.capsule.sdf(p) < reach)
                    .filter(|p| body_distance(&pose.bones, p) > voxel)
                    .collect()
            };
            let near_j = near(i, bj);
            if near_j.is_empty() {
                continue;
            }
            let near_i = near(j, bi);
            let sampled = nearest_within(&near_j, &near_i, reach);
            let gap = sampled - tolerance;
            if gap < report.outside_gap {
                report.outside_gap = gap;
                report.closest = Some((bi.name.clone(), bj.name.clone()));
            }
        }
    }
    report
}

/// The smallest distance between a point of `a` and a point of `b` when
/// it is below `reach`, `+inf` when no pair is that close. The points of
/// `b` are hashed into cubes of side `reach`, so each point of `a` is
/// compared only with those in its own and the 26 neighbouring cubes.
fn nearest_within(a: &[Point3], b: &[Point3], reach: f64) -> f64 {
    let cell = |p: &Point3| [0, 1, 2].map(|i| (p[i] / reach).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<Point3>> = HashMap::new();
    for q in b {
        grid.entry(cell(q)).or_default().push(*q);
    }
    let mut best = f64::INFINITY;
    for p in a {
        let [x, y, z] = cell(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(points) = grid.get(&[x + dx, y + dy, z + dz]) else {
                        continue;
                    };
                    for q in points {
                        best = best.min((p - q).norm_squared());
                    }
                }
            }
        }
    }
    let best = best.sqrt();
    if best < reach { best } else { f64::INFINITY }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Capsule;

    fn bone(name: &str, a: [f64; 3], b: [f64; 3], r: f64, limb: Option<usize>) -> Bone {
        Bone {
            name: name.to_string(),
            capsule: Capsule::new(Point3::from(a), Point3::from(b), r, r),
            colour: [200, 40, 40],
            limb,
        }
    }

    /// A 1.28 m long body (so the voxel is 1 cm) with two parallel limbs
    /// leaving it sideways, their surfaces `gap` apart.
    fn two_limbs(gap: f64) -> CreaturePose {
        let r = 0.02;
        let y = r + 0.5 * gap;
        CreaturePose {
            bones: vec![
                bone("body.1", [-0.62, 0.0, 0.1], [0.62, 0.0, 0.1], 0.05, None),
                bone("a.1", [0.0, y, 0.1], [0.0, y, 0.5], r, Some(0)),
                bone("b.1", [0.0, -y, 0.1], [0.0, -y, 0.5], r, Some(1)),
            ],
            tips: Vec::new(),
        }
    }

    #[test]
    fn the_default_voxel_is_the_longest_side_over_128() {
        let pose = two_limbs(0.03);
        assert!((default_voxel(&pose) - 1.34 / 128.0).abs() < 1e-12);
    }

    #[test]
    fn fairness_measures_the_gap_between_limbs_from_below() {
        for gap in [0.015, 0.025, 0.035] {
            let r = fairness(&two_limbs(gap));
            assert!((r.limb_clearance - gap).abs() < 1e-9);
            // A lower bound within the sampling tolerance of the true gap.
            assert!(
                r.outside_gap <= gap + 1e-12 && r.outside_gap > gap - 0.4 * r.voxel,
                "{gap}: {r:?}"
            );
        }
        let touching = fairness(&two_limbs(-0.01));
        assert!(touching.limb_clearance < 0.0);
    }

    #[test]
    fn limbs_close_only_inside_the_body_are_fair() {
        // Two limbs nearly touching where they start inside the body, then
        // splaying apart: the outside parts are far apart.
        let pose = CreaturePose {
            bones: vec![
                bone("body.1", [-0.6, 0.0, 0.0], [0.6, 0.0, 0.0], 0.1, None),
                bone("a.1", [0.0, 0.021, 0.0], [0.0, 0.3, 0.3], 0.02, Some(0)),
                bone("b.1", [0.0, -0.021, 0.0], [0.0, -0.3, 0.3], 0.02, Some(1)),
            ],
            tips: Vec::new(),
        };
        let r = fairness(&pose);
        assert!(r.limb_clearance < 0.5 * r.voxel);
        assert!(r.gap_voxels() >= 4.0 - 1e-9, "{r:?}");
    }

    #[test]
    fn the_nearest_pair_within_reach_matches_brute_force() {
        let grid = |n: usize, offset: f64| -> Vec<Point3> {
            (0..n * n * n)
                .map(|k| {
                    let (i, j, l) = (k % n, (k / n) % n, k / (n * n));
                    Point3::new(
                        i as f64 * 0.013,
                        j as f64 * 0.017 + offset,
                        l as f64 * 0.011,
                    )
                })
                .collect()
        };
        let (a, b) = (grid(6, 0.0), grid(5, 0.1234));
        let brute = a
            .iter()
            .flat_map(|p| b.iter().map(move |q| (p - q).norm()))
            .fold(f64::INFINITY, f64::min);
        assert!((nearest_within(&a, &b, 0.05) - brute).abs() < 1e-15);
        assert_eq!(nearest_within(&a, &b, 0.5 * brute), f64::INFINITY);
        assert_eq!(nearest_within(&a, &[], 1.0), f64::INFINITY);
    }

    #[test]
    fn protrusion_and_visibility_threshold() {
        let bones = vec![
            bone("body.1", [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.1, None),
            bone("a.1", [0.5, 0.0, 0.0], [0.5, 0.0, 0.3], 0.02, Some(0)),
        ];
        // Tip 0.3 up, body surface at 0.1, cap radius 0.02.
        assert!((tip_protrusion(&bones, 0).unwrap() - 0.22).abs() < 1e-12);
        assert!(tip_protrusion(&bones, 1).is_none());
        assert_eq!(visibility_threshold(0.02, 0.004), 0.02);
        assert_eq!(visibility_threshold(0.001, 0.004), 0.008);
    }
}
