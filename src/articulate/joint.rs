//! Joint rotations and kinds: the least rotation between two directions,
//! interpolation of the frames where a limb was not observed, and hinge or
//! ball from the spread of a bone's directions in its parent's frame
//! (module doc of [`super`], step 4).

use super::JointKind;
use crate::geometry::Vector3;
use crate::spine::Spine;
use nalgebra::{Matrix3, UnitQuaternion};

/// A joint is a hinge when the RMS angle of its directions off their best
/// great circle is at most this fraction of their spread along it...
const HINGE_RATIO: f64 = 0.3;
/// ... and at most this (radians, 2 degrees) at any spread.
const HINGE_FLOOR: f64 = 0.035;
/// The least rotation taking unit `from` to unit `to`.
pub(super) fn swing(from: &Vector3, to: &Vector3) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(from, to).unwrap_or_else(|| {
        if from.dot(to) > 0.0 {
            UnitQuaternion::identity()
        } else {
            let (e1, _) = crate::geometry::basis::perpendicular_pair(from);
            UnitQuaternion::from_axis_angle(
                &nalgebra::Unit::new_normalize(e1),
                std::f64::consts::PI,
            )
        }
    })
}

/// Replace bone `b`'s rotation in frames where it was not observed by the
/// slerp between the nearest observed frames before and after (the nearest
/// one at the ends; unchanged if it is never observed).
pub(super) fn interpolate_unobserved(
    spine: &Spine,
    rotations: &mut [Vec<UnitQuaternion<f64>>],
    observed: &[Vec<bool>],
    b: usize,
) {
    let seen: Vec<usize> = (0..rotations.len()).filter(|&t| observed[t][b]).collect();
    if seen.is_empty() || seen.len() == rotations.len() {
        return;
    }
    let frame = |t: usize| spine.poses[t].frame as f64;
    for t in 0..rotations.len() {
        if observed[t][b] {
            continue;
        }
        let after = seen.partition_point(|&s| s < t);
        let q = match (after.checked_sub(1).map(|i| seen[i]), seen.get(after)) {
            (Some(a), Some(&c)) => {
                let u = (frame(t) - frame(a)) / (frame(c) - frame(a));
                rotations[a][b]
                    .try_slerp(&rotations[c][b], u, 1e-12)
                    .unwrap_or(rotations[a][b])
            }
            (Some(a), None) => rotations[a][b],
            (None, Some(&c)) => rotations[c][b],
            (None, None) => continue,
        };
        rotations[t][b] = q;
    }
}

/// Hinge or ball from unit directions (module doc of [`super`]): the
/// second moment `M = mean u u^T`; its smallest eigenvalue is the mean
/// squared distance of the directions from their best plane through the
/// origin (a great circle), the middle one their spread along it. Returns
/// the kind, a hinge's axis (the plane's normal) and the RMS angle of the
/// directions from their mean.
pub(super) fn classify(dirs: &[Vector3]) -> (JointKind, Option<Vector3>, f64) {
    if dirs.is_empty() {
        return (JointKind::Ball, None, 0.0);
    }
    let n = dirs.len() as f64;
    let m: Matrix3<f64> = dirs.iter().map(|u| u * u.transpose()).sum::<Matrix3<f64>>() / n;
    let mean = dirs
        .iter()
        .sum::<Vector3>()
        .try_normalize(1e-12)
        .unwrap_or_else(Vector3::z);
    let range = (dirs
        .iter()
        .map(|u| u.dot(&mean).clamp(-1.0, 1.0).acos().powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    let eig = m.symmetric_eigen();
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let (mid, low) = (
        eig.eigenvalues[idx[1]].max(0.0).sqrt(),
        eig.eigenvalues[idx[2]].max(0.0).sqrt(),
    );
    if low <= HINGE_FLOOR && low <= HINGE_RATIO * mid {
        let axis: Vector3 = eig.eigenvectors.column(idx[2]).into();
        (JointKind::Hinge, Some(axis.normalize()), range)
    } else {
        (JointKind::Ball, None, range)
    }
}
