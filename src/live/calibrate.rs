//! Calibration capture (`vocap capture --calibrate wand`): while the wand
//! is waved through the volume, every frame set's wand markers are
//! detected ([`WandDetector`], the detector of `vocap calibrate wand`) and
//! shown live: per-camera detection counts and a coverage heat map of
//! where in the image the markers were seen, the camera-pair
//! co-observation graph (an alarm while it is disconnected: the solve
//! could not chain every camera) and a running wand score (Argus: 100 x
//! std / mean of the wand length triangulated with the current, prior,
//! calibration). When the user stops, the detections go to the wand
//! bundle adjustment ([`solve_wand`]) and the result is written as
//! `calibration.toml` with its report.
//!
//! Checkerboard capture needs the OpenCV corner detector (the `opencv`
//! feature, not wired into the live service); `--calibrate checkerboard`
//! says so.

use super::tap::FrameTap;
use crate::calib::detect::{CameraDetections, DetectConfig, Rejection, WandDetector};
use crate::calib::report::CalibrationReport;
use crate::calib::solve::{WandOptions, WandSolution, solve_wand};
use crate::calib::{CalibError, WandDetection, WandObservations};
use crate::geometry::triangulate::triangulate_linear;
use crate::geometry::{Camera, Point2};
use crate::pipeline::worker::FrameProducts;
use crate::source::FrameSet;
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Cells of the coverage heat map along x and y (the report's coverage
/// uses the same 10 x 10 grid).
pub const HEAT_CELLS: usize = 10;

/// Why the calibration could not be solved or written.
#[derive(Debug, thiserror::Error)]
pub enum CaptureCalibrationError {
    /// The solver refused the detections (names the camera).
    #[error("wand calibration: {0}")]
    Solve(#[from] CalibError),
    /// No frame set was seen.
    #[error("wand calibration: no frame set was captured")]
    NoFrames,
    /// A file could not be written.
    #[error("{path}: {message}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        message: String,
    },
}

/// One camera's live figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CameraCoverage {
    /// Detection counts (as `vocap calibrate wand` reports them).
    #[serde(flatten)]
    pub counts: CameraDetections,
    /// Fraction of the heat map's cells holding a marker (0 to 1).
    pub coverage: f64,
    /// Marker observations per cell, `heat[row][column]`, row 0 at the
    /// top of the image.
    pub heat: Vec<Vec<u32>>,
}

/// Frames two cameras both detected the wand in.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairFrames {
    /// The two cameras' indices (session order), the smaller first.
    pub cameras: [usize; 2],
    /// Shared frames.
    pub frames: usize,
}

/// The calibration section of `GET /status`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationStatus {
    /// Always `wand`.
    pub mode: &'static str,
    /// Frame sets looked at.
    pub frames: usize,
    /// Frame sets with the wand in at least two cameras.
    pub usable_frames: usize,
    /// Per camera, session order.
    pub cameras: Vec<CameraCoverage>,
    /// Camera pairs that shared at least one wand frame.
    pub pairs: Vec<PairFrames>,
    /// Shared frames a pair needs to link the graph (the solver's
    /// `min_shared_frames`).
    pub min_shared_frames: usize,
    /// Whether the linked pairs connect every camera.
    pub connected: bool,
    /// The connected groups of cameras (indices), largest first.
    pub groups: Vec<Vec<usize>>,
    /// What is wrong, when something is (the page shows it as an alarm).
    pub alarm: Option<String>,
    /// Running wand score with the prior calibration (100 x std / mean of
    /// the triangulated wand length; lower is better, a solved rig is
    /// well under 1), once two frames triangulate.
    pub wand_score: Option<f64>,
    /// Mean triangulated wand length with the prior, session units.
    pub wand_length_mean: Option<f64>,
    /// The true wand length the solve will use, session units.
    pub wand_length: f64,
}

struct State {
    frames: Vec<usize>,
    detections: Vec<Vec<Option<WandDetection>>>,
    counts: Vec<CameraDetections>,
    heat: Vec<Vec<u32>>,
    pairs: Vec<usize>,
    usable: usize,
    lengths: Vec<f64>,
}

/// The wand calibration capture (a [`FrameTap`] keyed `calibration`).
pub struct WandCapture {
    detector: WandDetector,
    prior: Vec<Camera>,
    wand_length: f64,
    min_shared_frames: usize,
    state: Mutex<State>,
}

/// The connected groups of `n` cameras linked by pairs with at least
/// `min` shared frames (`pairs[a * n + b]`), largest first.
fn groups(n: usize, pairs: &[usize], min: usize) -> Vec<Vec<usize>> {
    let mut seen = vec![false; n];
    let mut out = Vec::new();
    for start in 0..n {
        if seen[start] {
            continue;
        }
        let mut group = vec![start];
        seen[start] = true;
        let mut k = 0;
        while k < group.len() {
            let a = group[k];
            for b in 0..n {
                if !seen[b] && pairs[a.min(b) * n + a.max(b)] >= min {
                    seen[b] = true;
                    group.push(b);
                }
            }
            k += 1;
        }
        group.sort_unstable();
        out.push(group);
    }
    out.sort_by_key(|g| std::cmp::Reverse(g.len()));
    out
}

impl WandCapture {
    /// A capture for the cameras `prior` (session order; their intrinsics
    /// start the solve, their poses give the running wand score) and a
    /// wand `wand_length` long (session units).
    pub fn new(
        prior: Vec<Camera>,
        detect: DetectConfig,
        wand_length: f64,
        min_shared_frames: usize,
    ) -> Self {
        let n = prior.len();
        Self {
            detector: WandDetector::new(detect),
            wand_length,
            min_shared_frames,
            state: Mutex::new(State {
                frames: Vec::new(),
                detections: vec![Vec::new(); n],
                counts: prior
                    .iter()
                    .map(|c| CameraDetections {
                        camera: c.name.clone(),
                        ..CameraDetections::default()
                    })
                    .collect(),
                heat: vec![vec![0; HEAT_CELLS * HEAT_CELLS]; n],
                pairs: vec![0; n * n],
                usable: 0,
                lengths: Vec::new(),
            }),
            prior,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Detect the wand in every camera of `set` and add it to the figures.
    pub fn observe(&self, set: &FrameSet) {
        let found: Vec<Option<Result<WandDetection, Rejection>>> = set
            .frames
            .par_iter()
            .map(|f| {
                // A frame that cannot be decoded is as absent (the worker
                // decoded, reported and left out those it could not).
                let image = f.as_ref()?.pixels().ok()?;
                Some(self.detector.process(&image))
            })
            .collect();
        let seen: Vec<usize> = (0..found.len())
            .filter(|&c| matches!(found[c], Some(Ok(_))))
            .collect();
        // The wand length with the prior: each marker triangulated alone.
        let length = (seen.len() >= 2)
            .then(|| {
                let marker = |i: usize| {
                    let views: Vec<(&Camera, Point2)> = seen
                        .iter()
                        .filter_map(|&c| match &found[c] {
                            Some(Ok(d)) => Some((&self.prior[c], d.marker(i))),
                            _ => None,
                        })
                        .collect();
                    triangulate_linear(&views)
                };
                Some((marker(0)? - marker(1)?).norm())
            })
            .flatten();
        let n = self.prior.len();
        let mut s = self.lock();
        // Frame order: sets may arrive slightly out of order.
        let at = s.frames.partition_point(|&f| f < set.index);
        if s.frames.get(at) == Some(&set.index) {
            return;
        }
        s.frames.insert(at, set.index);
        for (c, outcome) in found.into_iter().enumerate().take(n) {
            s.counts[c].count(
                outcome
                    .as_ref()
                    .map(|r| r.as_ref().map(|_| ()).map_err(|e| *e)),
            );
            let detection = outcome.and_then(Result::ok);
            if let Some(d) = &detection {
                let (w, h) = (self.prior[c].width as f64, self.prior[c].height as f64);
                for m in d.markers {
                    let cx = ((m[0] / w * HEAT_CELLS as f64) as usize).min(HEAT_CELLS - 1);
                    let cy = ((m[1] / h * HEAT_CELLS as f64) as usize).min(HEAT_CELLS - 1);
                    s.heat[c][cy * HEAT_CELLS + cx] += 1;
                }
            }
            s.detections[c].insert(at, detection);
        }
        for (i, &a) in seen.iter().enumerate() {
            for &b in &seen[i + 1..] {
                s.pairs[a * n + b] += 1;
            }
        }
        if seen.len() >= 2 {
            s.usable += 1;
        }
        if let Some(l) = length.filter(|l| l.is_finite()) {
            s.lengths.push(l);
        }
    }

    /// The live figures (the `calibration` section of `GET /status`).
    pub fn summary(&self) -> CalibrationStatus {
        let s = self.lock();
        let n = self.prior.len();
        let cameras: Vec<CameraCoverage> = (0..n)
            .map(|c| CameraCoverage {
                counts: s.counts[c].clone(),
                coverage: s.heat[c].iter().filter(|&&v| v > 0).count() as f64
                    / (HEAT_CELLS * HEAT_CELLS) as f64,
                heat: s.heat[c].chunks(HEAT_CELLS).map(<[u32]>::to_vec).collect(),
            })
            .collect();
        let mut pairs = Vec::new();
        for a in 0..n {
            for b in a + 1..n {
                if s.pairs[a * n + b] > 0 {
                    pairs.push(PairFrames {
                        cameras: [a, b],
                        frames: s.pairs[a * n + b],
                    });
                }
            }
        }
        let groups = groups(n, &s.pairs, self.min_shared_frames.max(1));
        let connected = groups.len() == 1;
        let never: Vec<&str> = s
            .counts
            .iter()
            .filter(|c| c.detected == 0)
            .map(|c| c.camera.as_str())
            .collect();
        let name = |c: &usize| self.prior[*c].name.as_str();
        let alarm = if s.frames.is_empty() {
            Some("no frame set yet".to_string())
        } else if !never.is_empty() {
            Some(format!("never saw the wand: {}", never.join(", ")))
        } else if !connected {
            Some(format!(
                "co-observation graph disconnected ({} groups; pairs need {} shared frames): {}",
                groups.len(),
                self.min_shared_frames,
                groups
                    .iter()
                    .map(|g| format!("[{}]", g.iter().map(name).collect::<Vec<_>>().join(" ")))
                    .collect::<Vec<_>>()
                    .join(" | ")
            ))
        } else {
            None
        };
        let (wand_score, wand_length_mean) = if s.lengths.len() >= 2 {
            let m = s.lengths.iter().sum::<f64>() / s.lengths.len() as f64;
            let var = s.lengths.iter().map(|l| (l - m).powi(2)).sum::<f64>()
                / (s.lengths.len() - 1) as f64;
            (Some(100.0 * var.sqrt() / m), Some(m))
        } else {
            (None, None)
        };
        CalibrationStatus {
            mode: "wand",
            frames: s.frames.len(),
            usable_frames: s.usable,
            cameras,
            pairs,
            min_shared_frames: self.min_shared_frames,
            connected,
            groups,
            alarm,
            wand_score,
            wand_length_mean,
            wand_length: self.wand_length,
        }
    }

    /// The detections so far as the solver's input.
    pub fn observations(&self) -> WandObservations {
        let s = self.lock();
        WandObservations {
            cameras: self.prior.iter().map(|c| c.name.clone()).collect(),
            image_sizes: self.prior.iter().map(|c| (c.width, c.height)).collect(),
            frames: s.frames.clone(),
            detections: s.detections.clone(),
            wand_length: self.wand_length,
            middle: None,
            markers: crate::calib::MarkerKind::Ordered,
        }
    }

    /// Solve the rig from the detections so far ([`solve_wand`]).
    pub fn solve(&self, options: &WandOptions) -> Result<WandSolution, CaptureCalibrationError> {
        let obs = self.observations();
        if obs.frames.is_empty() {
            return Err(CaptureCalibrationError::NoFrames);
        }
        Ok(solve_wand(&obs, &self.prior, options)?)
    }

    /// Write `solution` as the anipose calibration `out` and its report
    /// `NAME.report.json` beside it (the detection counts and the solve's
    /// figures); returns the report's path.
    pub fn write(
        &self,
        solution: &WandSolution,
        out: &Path,
    ) -> Result<PathBuf, CaptureCalibrationError> {
        let fail = |path: &Path, message: String| CaptureCalibrationError::Write {
            path: path.to_path_buf(),
            message,
        };
        if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| fail(dir, e.to_string()))?;
        }
        solution
            .calibration()
            .save(out)
            .map_err(|e| fail(out, e.to_string()))?;
        let stem = out
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "calibration".into());
        let report_path = out.with_file_name(format!("{stem}.report.json"));
        #[derive(Serialize)]
        struct ReportFile<'a> {
            format: &'static str,
            method: &'static str,
            wand_length: f64,
            live: CalibrationStatus,
            solve: &'a CalibrationReport,
            excluded: &'a [String],
        }
        let report = ReportFile {
            format: "vocap.calibration-report/1",
            method: "wand (vocap capture --calibrate wand)",
            wand_length: self.wand_length,
            live: self.summary(),
            solve: &solution.report,
            excluded: &solution.excluded,
        };
        let json =
            serde_json::to_string_pretty(&report).map_err(|e| fail(&report_path, e.to_string()))?;
        std::fs::write(&report_path, json).map_err(|e| fail(&report_path, e.to_string()))?;
        Ok(report_path)
    }
}

impl FrameTap for WandCapture {
    fn key(&self) -> &'static str {
        "calibration"
    }

    fn frame_set(&self, set: &FrameSet, _products: Option<&FrameProducts>) {
        self.observe(set);
    }

    fn status(&self) -> Option<serde_json::Value> {
        serde_json::to_value(self.summary()).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_follow_the_linked_pairs() {
        // 4 cameras: 0-1 linked, 2-3 linked, 1-2 below the threshold.
        let n = 4;
        let mut pairs = vec![0; n * n];
        pairs[1] = 12; // (0, 1)
        pairs[n + 2] = 3; // (1, 2)
        pairs[2 * n + 3] = 20; // (2, 3)
        assert_eq!(groups(n, &pairs, 10), vec![vec![0, 1], vec![2, 3]]);
        assert_eq!(groups(n, &pairs, 3), vec![vec![0, 1, 2, 3]]);
    }
}
