//! The initial rig from per-view board poses (thesis 4.2): the home board
//! pose is the world frame, so every camera that saw it is placed by its
//! own view of it; every other camera is chained along the maximum
//! spanning tree of the co-observation graph (edges weighted by the board
//! frames a pair saw together), each edge's relative pose averaged robustly
//! over all the pair's shared frames, not taken from one. Board poses then
//! follow by averaging every placed camera's view of them.

use crate::calib::graph::CoObservations;
use crate::geometry::rigid::nearest_rotation;
use crate::geometry::{RigidTransform, Vector3};
use nalgebra::Matrix3;

/// Members further than this many median deviations from the first mean
/// are left out of the robust average.
const OUTLIER_FACTOR: f64 = 3.0;

/// Chordal mean of rotations and mean of translations of `members`; then
/// again over the members within [`OUTLIER_FACTOR`] median deviations
/// (rotation angle and translation distance, each) of that mean. `None`
/// for no member.
pub(crate) fn robust_mean(members: &[RigidTransform]) -> Option<RigidTransform> {
    let mean = |set: &[&RigidTransform]| -> Option<RigidTransform> {
        if set.is_empty() {
            return None;
        }
        let r: Matrix3<f64> = set.iter().map(|t| *t.rotation.matrix()).sum();
        let t: Vector3 = set.iter().map(|t| t.translation).sum::<Vector3>() / set.len() as f64;
        Some(RigidTransform::new(nearest_rotation(&r), t))
    };
    let all: Vec<&RigidTransform> = members.iter().collect();
    let first = mean(&all)?;
    if members.len() < 3 {
        return Some(first);
    }
    let angle: Vec<f64> = members
        .iter()
        .map(|t| t.rotation.rotation_to(&first.rotation).angle())
        .collect();
    let dist: Vec<f64> = members
        .iter()
        .map(|t| (t.translation - first.translation).norm())
        .collect();
    let median = |v: &[f64]| crate::calib::report::quantile(v, 0.5);
    let (ma, md) = (median(&angle), median(&dist));
    let kept: Vec<&RigidTransform> = members
        .iter()
        .zip(angle.iter().zip(&dist))
        .filter(|(_, (a, d))| {
            **a <= OUTLIER_FACTOR * ma + 1e-9 && **d <= OUTLIER_FACTOR * md + 1e-12
        })
        .map(|(t, _)| t)
        .collect();
    mean(&kept).or(Some(first))
}

/// World-to-camera poses of every camera from board-to-camera view poses
/// `views[c][k]` (camera `c`, solve frame `k`), the board pose of frame
/// `home` being the world. Cameras that saw `home` take that view's pose;
/// the others are chained along `graph`'s maximum spanning tree from them
/// over edges of at least `min_shared` frames. `None` for a camera the
/// tree does not reach.
pub(crate) fn chain_cameras(
    views: &[Vec<Option<RigidTransform>>],
    home: usize,
    graph: &CoObservations,
    min_shared: usize,
) -> Vec<Option<RigidTransform>> {
    let mut poses: Vec<Option<RigidTransform>> = views.iter().map(|v| v[home]).collect();
    let roots: Vec<usize> = (0..views.len()).filter(|&c| poses[c].is_some()).collect();
    for (parent, child) in graph.spanning_forest_from(&roots, min_shared) {
        // x_child = T_child_board T_parent_board^-1 x_parent, per frame.
        let relative: Vec<RigidTransform> = views[parent]
            .iter()
            .zip(&views[child])
            .filter_map(|(p, c)| Some(c.as_ref()?.compose(&p.as_ref()?.inverse())))
            .collect();
        if let (Some(rel), Some(parent_pose)) = (robust_mean(&relative), poses[parent]) {
            poses[child] = Some(rel.compose(&parent_pose));
        }
    }
    poses
}

/// Board-to-world poses of every solve frame: the robust mean over the
/// placed cameras that saw it of `camera^-1 view`. The home frame is the
/// identity exactly. `None` for a frame no placed camera saw.
pub(crate) fn board_poses(
    views: &[Vec<Option<RigidTransform>>],
    cameras: &[Option<RigidTransform>],
    home: usize,
    frames: usize,
) -> Vec<Option<RigidTransform>> {
    (0..frames)
        .map(|k| {
            if k == home {
                return Some(RigidTransform::identity());
            }
            let members: Vec<RigidTransform> = views
                .iter()
                .zip(cameras)
                .filter_map(|(v, cam)| Some(cam.as_ref()?.inverse().compose(v[k].as_ref()?)))
                .collect();
            robust_mean(&members)
        })
        .collect()
}
