//! The figures of a solved board round: per-camera reprojection errors and
//! coverage over the used views, the held-out validation error (each
//! corner of a held-out frame triangulated by the solved cameras, then
//! reprojected), and the board-rigidity error: neighbouring corners
//! triangulated by the solved cameras, in every frame seen by two cameras
//! or more, should lie one square side apart.

use super::adjust::{Board, view_residuals};
use crate::calib::graph::CoObservations;
use crate::calib::report::{CalibrationReport, CameraReport, quantile, rms};
use crate::calib::stats::{Coverage, pair_counts};
use crate::geometry::triangulate::triangulate;
use crate::geometry::{Camera, Point2, Point3, RigidTransform};
use rayon::prelude::*;

/// One held-out frame: `(camera in the solve, corners)` per view.
pub(crate) struct HeldOut<'a> {
    pub views: Vec<(usize, &'a [Point2])>,
}

/// Everything [`measure`] needs from a solved round.
pub(crate) struct Input<'a> {
    pub names: &'a [String],
    pub cams: &'a [Camera],
    pub board: &'a Board<'a>,
    pub poses: &'a [RigidTransform],
    pub held_out: &'a [HeldOut<'a>],
    pub graph: &'a CoObservations,
    pub root: usize,
    pub min_shared: usize,
    pub square: f64,
    pub cols: usize,
    pub home_frame: usize,
    pub iterations: usize,
    pub converged: bool,
    pub refined_intrinsics: bool,
    pub dropped: usize,
}

/// Triangulate every corner of one frame from its views (two or more);
/// `None` for a corner that does not triangulate.
fn triangulate_board(
    cams: &[Camera],
    views: &[(usize, &[Point2])],
    corners: usize,
) -> Vec<Option<Point3>> {
    (0..corners)
        .map(|j| {
            if views.len() < 2 {
                return None;
            }
            let rays: Vec<(&Camera, Point2)> =
                views.iter().map(|(c, px)| (&cams[*c], px[j])).collect();
            triangulate(&rays)
        })
        .collect()
}

/// Differences, session units, between neighbouring corners' distances
/// (along rows and columns) and the square side.
fn rigidity_errors(points: &[Option<Point3>], cols: usize, square: f64) -> Vec<f64> {
    let mut out = Vec::new();
    for (j, p) in points.iter().enumerate() {
        let Some(p) = p else { continue };
        let mut pair = |q: Option<&Option<Point3>>| {
            if let Some(Some(q)) = q {
                out.push((p - q).norm() - square);
            }
        };
        if (j + 1) % cols != 0 {
            pair(points.get(j + 1));
        }
        pair(points.get(j + cols));
    }
    out
}

/// Compute the report of a solved round (flags unset).
pub(crate) fn measure(input: &Input) -> CalibrationReport {
    let n = input.cams.len();
    let corners = input.board.object.len();
    let mut errors: Vec<Vec<f64>> = vec![Vec::new(); n];
    let mut outliers = vec![0usize; n];
    let mut cells = vec![Coverage::default(); n];
    for (views, pose) in input.board.frames.iter().zip(input.poses) {
        for v in views {
            if !v.active {
                outliers[v.camera] += v.corners.len();
                continue;
            }
            let cam = &input.cams[v.camera];
            if let Some(rs) = view_residuals(cam, pose, input.board.object, &v.corners) {
                errors[v.camera].extend(rs.iter().map(|r| r.norm()));
            }
            for p in &v.corners {
                cells[v.camera].add(cam, p);
            }
        }
    }
    let cameras: Vec<CameraReport> = (0..n)
        .map(|c| CameraReport {
            name: input.names[c].clone(),
            rms_px: rms(&errors[c]),
            p95_px: quantile(&errors[c], 0.95),
            observations: errors[c].len(),
            outliers: outliers[c],
            coverage: cells[c].fraction(),
            flagged: false,
            flag_reason: None,
            focal_px: [input.cams[c].fx(), input.cams[c].fy()],
        })
        .collect();
    let all: Vec<f64> = errors.iter().flatten().copied().collect();
    let camera_rms: Vec<f64> = cameras.iter().map(|c| c.rms_px).collect();

    // Held out: triangulate, reproject. Every frame: rigidity.
    let validation: Vec<f64> = input
        .held_out
        .par_iter()
        .flat_map_iter(|h| {
            let points = triangulate_board(input.cams, &h.views, corners);
            let mut out = Vec::new();
            for (j, p) in points.iter().enumerate() {
                let Some(p) = p else { continue };
                for (c, px) in &h.views {
                    if let Some(q) = input.cams[*c].project(p) {
                        out.push((q - px[j]).norm());
                    }
                }
            }
            out
        })
        .collect();
    let solved: Vec<Vec<(usize, &[Point2])>> = input
        .board
        .frames
        .iter()
        .map(|views| {
            views
                .iter()
                .filter(|v| v.active)
                .map(|v| (v.camera, v.corners.as_slice()))
                .collect()
        })
        .collect();
    let rigidity: Vec<f64> = solved
        .par_iter()
        .chain(input.held_out.par_iter().map(|h| &h.views))
        .flat_map_iter(|views| {
            let points = triangulate_board(input.cams, views, corners);
            rigidity_errors(&points, input.cols, input.square)
        })
        .collect();
    let pairs = pair_counts(input.graph, input.names);
    CalibrationReport {
        rms_px: rms(&all),
        median_camera_rms_px: quantile(&camera_rms, 0.5),
        validation_rms_px: (!validation.is_empty()).then(|| rms(&validation)),
        wand_score: None,
        wand_length: 0.0,
        board_rigidity_mm: (!rigidity.is_empty()).then(|| 1e3 * rms(&rigidity)),
        home_frame: Some(input.home_frame),
        frames_solved: input.board.frames.len(),
        frames_held_out: input.held_out.len(),
        dropped_detections: input.dropped,
        swapped_detections: 0,
        outliers: outliers.iter().sum(),
        linked_pairs: pairs
            .iter()
            .filter(|p| p.frames >= input.min_shared)
            .count(),
        pairs,
        min_shared_frames: input.min_shared,
        root_camera: input.names[input.root].clone(),
        reference_camera: input.names[input.root].clone(),
        iterations: input.iterations,
        converged: input.converged,
        refined_intrinsics: input.refined_intrinsics,
        excluded: Vec::new(),
        cameras,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_exact_grid_has_no_rigidity_error_and_a_stretched_one_does() {
        let grid = |s: f64| -> Vec<Option<Point3>> {
            (0..6)
                .map(|j| Some(Point3::new((j % 3) as f64 * s, (j / 3) as f64 * s, 0.0)))
                .collect()
        };
        let exact = rigidity_errors(&grid(0.05), 3, 0.05);
        assert_eq!(exact.len(), 7, "4 along rows, 3 along columns");
        assert!(exact.iter().all(|e| e.abs() < 1e-15));
        let stretched = rigidity_errors(&grid(0.051), 3, 0.05);
        assert!(stretched.iter().all(|e| (e - 0.001).abs() < 1e-12));
    }
}
