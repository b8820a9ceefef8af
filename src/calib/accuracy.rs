//! How a solved rig compares with the truth (the calibration figures):
//! camera centres after a rigid (Kabsch) or similarity (Umeyama) alignment
//! of the solved centres onto the true ones, relative focal-length errors,
//! and how far the solved world frame itself is from the truth's. One
//! yardstick for the solvers' tests, the CLI tests and the accuracy
//! examples, wand and checkerboard alike.

use crate::geometry::Camera;
use crate::geometry::align::umeyama;

/// How the solved camera centres are put onto the true ones before their
/// distances are measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Alignment {
    /// No alignment: the solved world frame must be the truth's (a world
    /// frame from a floor board or wand points).
    None,
    /// The best rigid transform (Kabsch): the solved scale must be right
    /// (a wand of known length).
    Rigid,
    /// The best similarity (Umeyama, with scale).
    Similarity,
}

/// A solved rig against the truth. Lengths in session units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigAccuracy {
    /// Largest camera-centre distance to the truth after the alignment.
    pub centre_max: f64,
    /// Mean of the same.
    pub centre_mean: f64,
    /// Root mean square of the same.
    pub centre_rms: f64,
    /// Largest relative focal-length error, `|f / f_true - 1|` over fx and
    /// fy of every camera.
    pub focal_max: f64,
    /// Mean over cameras of each camera's larger fx or fy error.
    pub focal_mean: f64,
    /// Rotation angle of the best rigid alignment of the solved centres
    /// onto the true ones, radians: 0 when the solved world frame is the
    /// truth's. (Camera rotations one by one are no measure of the frame:
    /// with refined intrinsics a principal point a few pixels off turns its
    /// camera by a few mrad.)
    pub frame_angle: f64,
    /// Translation of that rigid alignment.
    pub frame_shift: f64,
}

/// Compare `solved` with `truth`, cameras matched by name (every solved
/// camera must be in `truth`, which may hold more). `None` when a solved
/// camera is not in `truth` or the centres cannot be aligned (fewer than
/// three, or all on one line).
pub fn rig_accuracy(
    solved: &[Camera],
    truth: &[Camera],
    alignment: Alignment,
) -> Option<RigAccuracy> {
    let pairs: Vec<(&Camera, &Camera)> = solved
        .iter()
        .map(|s| truth.iter().find(|t| t.name == s.name).map(|t| (s, t)))
        .collect::<Option<_>>()?;
    let from: Vec<_> = pairs.iter().map(|(s, _)| s.centre()).collect();
    let to: Vec<_> = pairs.iter().map(|(_, t)| t.centre()).collect();
    let rigid = umeyama(&from, &to, false)?;
    let errors: Vec<f64> = match alignment {
        Alignment::None => from.iter().zip(&to).map(|(a, b)| (a - b).norm()).collect(),
        Alignment::Rigid => from
            .iter()
            .zip(&to)
            .map(|(a, b)| (rigid.apply(a) - b).norm())
            .collect(),
        Alignment::Similarity => {
            let similarity = umeyama(&from, &to, true)?;
            from.iter()
                .zip(&to)
                .map(|(a, b)| (similarity.apply(a) - b).norm())
                .collect()
        }
    };
    let (focal_max, focal_mean) = focal_errors(solved, truth)?;
    let n = errors.len() as f64;
    Some(RigAccuracy {
        centre_max: errors.iter().copied().fold(0.0, f64::max),
        centre_mean: errors.iter().sum::<f64>() / n,
        centre_rms: (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
        focal_max,
        focal_mean,
        frame_angle: rigid.rigid.rotation.angle(),
        frame_shift: rigid.rigid.translation.norm(),
    })
}

/// Relative focal-length errors of `solved` against `reference` (the
/// truth, or e.g. OpenCV's `calibrateCamera` on the same views), cameras
/// matched by name: the largest `|f / f_ref - 1|` over fx and fy of every
/// camera, and the mean over cameras of each one's larger fx or fy error.
/// `None` when a solved camera is not in `reference`, or none is solved.
pub fn focal_errors(solved: &[Camera], reference: &[Camera]) -> Option<(f64, f64)> {
    let errors: Vec<f64> = solved
        .iter()
        .map(|s| {
            let r = reference.iter().find(|r| r.name == s.name)?;
            Some(
                (s.fx() / r.fx() - 1.0)
                    .abs()
                    .max((s.fy() / r.fy() - 1.0).abs()),
            )
        })
        .collect::<Option<_>>()?;
    if errors.is_empty() {
        return None;
    }
    Some((
        errors.iter().copied().fold(0.0, f64::max),
        errors.iter().sum::<f64>() / errors.len() as f64,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{RigidTransform, Vector3};
    use crate::source::synthetic::stage::{StageConfig, stage_cameras};
    use nalgebra::Rotation3;

    fn stage() -> Vec<Camera> {
        stage_cameras(&StageConfig {
            cameras: 6,
            ..StageConfig::default()
        })
        .expect("valid stage")
    }

    /// `truth` moved as a whole by `motion` (world to world) and scaled by
    /// `scale`, one camera's focal length off by `focal`.
    fn moved(truth: &[Camera], motion: &RigidTransform, scale: f64, focal: f64) -> Vec<Camera> {
        truth
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let mut out = c.clone();
                let centre = motion.apply(&c.centre()) * scale;
                let rotation = c.pose.rotation * motion.rotation.inverse();
                out.pose = RigidTransform::new(rotation, -(rotation * centre.coords));
                if i == 2 {
                    out.matrix[(0, 0)] *= 1.0 + focal;
                }
                out
            })
            .collect()
    }

    #[test]
    fn the_truth_scores_zero_and_each_alignment_removes_what_it_should() {
        let truth = stage();
        let same = rig_accuracy(&truth, &truth, Alignment::None).unwrap();
        assert!(same.centre_max < 1e-12 && same.focal_max == 0.0 && same.frame_angle < 1e-9);
        let motion = RigidTransform::new(
            Rotation3::from_axis_angle(&Vector3::z_axis(), 0.01),
            Vector3::new(0.02, 0.0, 0.0),
        );
        let turned = moved(&truth, &motion, 1.0, 0.003);
        let raw = rig_accuracy(&turned, &truth, Alignment::None).unwrap();
        let rigid = rig_accuracy(&turned, &truth, Alignment::Rigid).unwrap();
        assert!(raw.centre_max > 0.02, "{raw:?}");
        assert!(rigid.centre_max < 1e-9, "{rigid:?}");
        assert!((rigid.frame_angle - 0.01).abs() < 1e-9, "{rigid:?}");
        assert!((rigid.focal_max - 0.003).abs() < 1e-12);
        assert!((rigid.focal_mean - 0.0005).abs() < 1e-12);
        assert_eq!(
            focal_errors(&turned, &truth),
            Some((rigid.focal_max, rigid.focal_mean))
        );
        // A rig 1% too large: only the similarity removes it.
        let larger = moved(&truth, &RigidTransform::identity(), 1.01, 0.0);
        let rigid = rig_accuracy(&larger, &truth, Alignment::Rigid).unwrap();
        let similar = rig_accuracy(&larger, &truth, Alignment::Similarity).unwrap();
        assert!(rigid.centre_max > 0.005, "{rigid:?}");
        assert!(similar.centre_max < 1e-9, "{similar:?}");
    }

    #[test]
    fn a_camera_missing_from_the_truth_gives_none() {
        let truth = stage();
        let mut other = truth.clone();
        other[0].name = "elsewhere".into();
        assert!(rig_accuracy(&other, &truth, Alignment::Rigid).is_none());
        assert!(rig_accuracy(&truth[..2], &truth, Alignment::Rigid).is_none());
        assert!(focal_errors(&other, &truth).is_none());
        assert!(focal_errors(&[], &truth).is_none());
        // Intrinsics alone (every camera at the origin) have focal errors.
        let mut unposed = truth.clone();
        for c in &mut unposed {
            c.pose = RigidTransform::identity();
        }
        assert_eq!(focal_errors(&unposed, &truth), Some((0.0, 0.0)));
    }
}
