//! The figures of a solved round: per-camera reprojection errors and
//! coverage, the held-out validation error (each held-out marker
//! triangulated by the solved cameras), the wand score (Argus: 100 x std /
//! mean of the wand length reconstructed marker by marker), and the
//! co-observation graph's counts. The coverage grid and the pair counts
//! are shared with the board path.

use super::ba::{self, Observation, WandPose};
use super::graph::CoObservations;
use super::init::triangulate_wand;
use super::report::{CalibrationReport, CameraReport, PairCount, quantile, rms};
use crate::geometry::{Camera, Point2};

/// Cells per image side of the coverage grid.
const COVERAGE_GRID: usize = 10;

/// Which cells of a [`COVERAGE_GRID`]-square grid over one camera's image
/// hold at least one used observation.
#[derive(Debug, Clone)]
pub(crate) struct Coverage {
    cells: [bool; COVERAGE_GRID * COVERAGE_GRID],
}

impl Default for Coverage {
    fn default() -> Self {
        Self {
            cells: [false; COVERAGE_GRID * COVERAGE_GRID],
        }
    }
}

impl Coverage {
    /// Mark the cell of pixel `p` of `cam`'s image (pixels outside are
    /// ignored).
    pub fn add(&mut self, cam: &Camera, p: &Point2) {
        let gx = (p.x + 0.5) / cam.width as f64 * COVERAGE_GRID as f64;
        let gy = (p.y + 0.5) / cam.height as f64 * COVERAGE_GRID as f64;
        if (0.0..COVERAGE_GRID as f64).contains(&gx) && (0.0..COVERAGE_GRID as f64).contains(&gy) {
            self.cells[gy as usize * COVERAGE_GRID + gx as usize] = true;
        }
    }

    /// The share of cells marked (0 to 1).
    pub fn fraction(&self) -> f64 {
        self.cells.iter().filter(|&&x| x).count() as f64 / self.cells.len() as f64
    }
}

/// Every camera pair of the graph with at least one shared frame.
pub(crate) fn pair_counts(graph: &CoObservations, names: &[String]) -> Vec<PairCount> {
    let n = graph.len();
    let mut pairs = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            let frames = graph.shared[a][b];
            if frames > 0 {
                pairs.push(PairCount {
                    cameras: [names[a].clone(), names[b].clone()],
                    frames,
                });
            }
        }
    }
    pairs
}

/// Everything [`measure`] needs from a solved round.
pub(crate) struct Input<'a> {
    pub names: &'a [String],
    pub cams: &'a [Camera],
    pub dets: &'a [&'a Vec<Option<[Point2; 2]>>],
    pub frames: &'a [Vec<Observation>],
    pub wands: &'a [WandPose],
    /// Frame index (into the observations' frames) of each solved frame.
    pub frame_ids: &'a [usize],
    pub holdout_frames: &'a [usize],
    pub graph: &'a CoObservations,
    pub root: usize,
    pub min_shared: usize,
    pub length: f64,
    pub iterations: usize,
    pub converged: bool,
    pub refined_intrinsics: bool,
    pub dropped: usize,
}

/// Compute the report of a solved round (flags unset).
pub(crate) fn measure(input: &Input) -> CalibrationReport {
    let n = input.cams.len();
    let mut errors: Vec<Vec<f64>> = vec![Vec::new(); n];
    let mut outliers = vec![0usize; n];
    let mut cells = vec![Coverage::default(); n];
    let mut swapped = 0;
    for (obs, wand) in input.frames.iter().zip(input.wands) {
        for o in obs {
            swapped += usize::from(o.swapped);
            let cam = &input.cams[o.camera];
            for slot in o.slots() {
                if !o.active[slot] {
                    outliers[o.camera] += 1;
                    continue;
                }
                if let Some(r) = ba::slot_residual(cam, wand, input.length, o, slot) {
                    errors[o.camera].push(r.norm());
                }
                let pixel = match (slot, o.middle) {
                    (2, Some(m)) => m.pixel,
                    _ => o.pixels[slot],
                };
                cells[o.camera].add(cam, &pixel);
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

    // Held-out frames: triangulate, measure reprojection; every frame:
    // the reconstructed wand length.
    let mut validation = Vec::new();
    let mut lengths = Vec::new();
    let every_frame = input
        .frame_ids
        .iter()
        .map(|&k| (k, false))
        .chain(input.holdout_frames.iter().map(|&k| (k, true)));
    for (k, held) in every_frame {
        let views: Vec<(&Camera, [Point2; 2])> = (0..n)
            .filter_map(|c| Some((&input.cams[c], input.dets[c][k]?)))
            .collect();
        let Some((markers, _)) = triangulate_wand(&views) else {
            continue;
        };
        lengths.push((markers[0] - markers[1]).norm());
        if held {
            for (cam, px) in &views {
                let err = |swap: usize| -> Option<[f64; 2]> {
                    let a = (cam.project(&markers[0])? - px[swap]).norm();
                    let b = (cam.project(&markers[1])? - px[1 - swap]).norm();
                    Some([a, b])
                };
                let best = match (err(0), err(1)) {
                    (Some(a), Some(b)) => Some(if a[0].hypot(a[1]) <= b[0].hypot(b[1]) {
                        a
                    } else {
                        b
                    }),
                    (a, b) => a.or(b),
                };
                validation.extend(best.into_iter().flatten());
            }
        }
    }
    let wand_score = (lengths.len() >= 2).then(|| {
        let mean = lengths.iter().sum::<f64>() / lengths.len() as f64;
        let var =
            lengths.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / (lengths.len() - 1) as f64;
        100.0 * var.sqrt() / mean
    });

    let pairs = pair_counts(input.graph, input.names);
    CalibrationReport {
        rms_px: rms(&all),
        median_camera_rms_px: quantile(&camera_rms, 0.5),
        validation_rms_px: (!validation.is_empty()).then(|| rms(&validation)),
        wand_score,
        wand_length: input.length,
        board_rigidity_mm: None,
        home_frame: None,
        frames_solved: input.frames.len(),
        frames_held_out: input.holdout_frames.len(),
        dropped_detections: input.dropped,
        swapped_detections: swapped,
        outliers: outliers.iter().sum(),
        linked_pairs: pairs
            .iter()
            .filter(|p| p.frames >= input.min_shared)
            .count(),
        pairs,
        min_shared_frames: input.min_shared,
        root_camera: input.names[input.root].clone(),
        reference_camera: input.names[0].clone(),
        iterations: input.iterations,
        converged: input.converged,
        refined_intrinsics: input.refined_intrinsics,
        excluded: Vec::new(),
        cameras,
    }
}
