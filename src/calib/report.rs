//! The calibration report of the wand and the checkerboard paths:
//! per-camera reprojection errors, coverage and flags, and the rig's
//! figures (RMS, held-out validation error, wand score or board-rigidity
//! error, co-observation graph), serialized beside `calibration.toml` and
//! printed as a table by the CLI.

use serde::Serialize;

/// One camera's figures after the solve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CameraReport {
    /// Camera name.
    pub name: String,
    /// RMS of the Euclidean reprojection error of its marker observations
    /// in the solved frames (outliers left out), pixels.
    pub rms_px: f64,
    /// 95th percentile of the same errors, pixels.
    pub p95_px: f64,
    /// Marker observations used (two per detection, outliers left out).
    pub observations: usize,
    /// Marker observations rejected as outliers.
    pub outliers: usize,
    /// Fraction of the image covered by its observations: the share of
    /// the cells of a 10 x 10 grid over the image holding at least one
    /// used marker observation (0 to 1).
    pub coverage: f64,
    /// True when its RMS exceeds twice the rig's median camera RMS or the
    /// absolute limit `max_rms`.
    pub flagged: bool,
    /// Why it is flagged, when it is.
    pub flag_reason: Option<String>,
    /// Solved focal lengths `[fx, fy]`, pixels.
    pub focal_px: [f64; 2],
}

/// How many frames two cameras saw the wand in together.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairCount {
    /// The two camera names.
    pub cameras: [String; 2],
    /// Frames (of the solve) both detected the wand in.
    pub frames: usize,
}

/// The whole calibration's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationReport {
    /// Per camera, in the observations' order (excluded cameras left out).
    pub cameras: Vec<CameraReport>,
    /// RMS Euclidean reprojection error over every used marker
    /// observation, pixels (`[metadata] error` of calibration.toml).
    pub rms_px: f64,
    /// Median of the cameras' RMS, pixels.
    pub median_camera_rms_px: f64,
    /// RMS reprojection error of the held-out frames, each marker
    /// triangulated by the solved cameras; `None` without held-out frames.
    pub validation_rms_px: Option<f64>,
    /// The Argus wand score: 100 x std / mean of the wand length
    /// reconstructed by triangulating each marker separately in every frame
    /// (solved and held out); `None` when fewer than two frames triangulate.
    pub wand_score: Option<f64>,
    /// The wand length the solve was given, session units (0 for a board
    /// solve).
    pub wand_length: f64,
    /// Board solves only: the RMS error, millimetres (session units taken
    /// as metres), of the distances between neighbouring board corners
    /// triangulated by the solved cameras against the board's square side,
    /// over every frame (solved and held out) seen by two cameras or more;
    /// `None` for a wand solve or when no corner triangulates.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub board_rigidity_mm: Option<f64>,
    /// Board solves only: the frame whose board pose is the world frame.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub home_frame: Option<usize>,
    /// Frames in the solve.
    pub frames_solved: usize,
    /// Frames held out for validation.
    pub frames_held_out: usize,
    /// Detections dropped before the solve for non-finite coordinates
    /// (board solves: views whose board pose could not be found).
    pub dropped_detections: usize,
    /// Detections whose marker order the solver took as swapped.
    pub swapped_detections: usize,
    /// Marker observations rejected as outliers, all cameras.
    pub outliers: usize,
    /// Camera pairs that saw the wand together, with their shared frames.
    pub pairs: Vec<PairCount>,
    /// Pairs with enough shared frames to link the graph.
    pub linked_pairs: usize,
    /// Shared frames a pair needs to count as linked.
    pub min_shared_frames: usize,
    /// The camera the initial poses were chained from (best connected).
    pub root_camera: String,
    /// The camera whose pose defines the world frame during the solve.
    pub reference_camera: String,
    /// Levenberg-Marquardt iterations, all rounds together.
    pub iterations: usize,
    /// Whether the final round converged (else it hit the iteration limit).
    pub converged: bool,
    /// Whether intrinsics were refined.
    pub refined_intrinsics: bool,
    /// Cameras dropped (never saw the wand, or flagged with `exclude`).
    pub excluded: Vec<String>,
}

impl CalibrationReport {
    /// Flag cameras whose RMS exceeds twice the rig's median camera RMS or
    /// `max_rms` pixels, saying why.
    pub(crate) fn flag(&mut self, max_rms: Option<f64>) {
        let median = self.median_camera_rms_px;
        for cam in &mut self.cameras {
            let mut reasons = Vec::new();
            if cam.rms_px > 2.0 * median {
                reasons.push(format!(
                    "rms {:.3} px > 2 x median {:.3} px",
                    cam.rms_px, median
                ));
            }
            if let Some(m) = max_rms
                && cam.rms_px > m
            {
                reasons.push(format!("rms {:.3} px > max-rms {m} px", cam.rms_px));
            }
            cam.flagged = !reasons.is_empty();
            cam.flag_reason = cam.flagged.then(|| reasons.join("; "));
        }
    }

    /// Indices (into [`CalibrationReport::cameras`]) of the flagged cameras.
    pub(crate) fn flagged(&self) -> Vec<usize> {
        (0..self.cameras.len())
            .filter(|&i| self.cameras[i].flagged)
            .collect()
    }

    /// The report as a plain-text table for the terminal: one line per
    /// camera, then the rig's figures.
    pub fn table(&self) -> String {
        let mut out = String::new();
        out.push_str(&format!(
            "{:<12} {:>8} {:>8} {:>7} {:>5} {:>8} {:>9}  {}\n",
            "camera", "rms px", "p95 px", "obs", "outl", "coverage", "focal px", "flag"
        ));
        for c in &self.cameras {
            out.push_str(&format!(
                "{:<12} {:>8.3} {:>8.3} {:>7} {:>5} {:>7.0}% {:>9.1}  {}\n",
                c.name,
                c.rms_px,
                c.p95_px,
                c.observations,
                c.outliers,
                100.0 * c.coverage,
                0.5 * (c.focal_px[0] + c.focal_px[1]),
                c.flag_reason.as_deref().unwrap_or("")
            ));
        }
        let opt = |v: Option<f64>, unit: &str| match v {
            Some(v) => format!("{v:.3}{unit}"),
            None => "n/a".to_string(),
        };
        let target = match (self.home_frame, self.board_rigidity_mm) {
            (Some(home), rigidity) => {
                format!("board rigidity {}, home frame {home}", opt(rigidity, " mm"))
            }
            (None, _) => format!("wand score {}", opt(self.wand_score, "")),
        };
        out.push_str(&format!(
            "rig: rms {:.3} px (median camera {:.3} px), validation {}, {target}\n",
            self.rms_px,
            self.median_camera_rms_px,
            opt(self.validation_rms_px, " px"),
        ));
        out.push_str(&format!(
            "frames: {} solved, {} held out; {} pairs linked (>= {} shared frames) of {} seen together; \
             {} outliers, {} swapped, {} dropped detections; {} iterations{}\n",
            self.frames_solved,
            self.frames_held_out,
            self.linked_pairs,
            self.min_shared_frames,
            self.pairs.len(),
            self.outliers,
            self.swapped_detections,
            self.dropped_detections,
            self.iterations,
            if self.converged { "" } else { " (not converged)" }
        ));
        if !self.excluded.is_empty() {
            out.push_str(&format!("excluded: {}\n", self.excluded.join(", ")));
        }
        out
    }
}

/// Root mean square of `values` (0 for none).
pub(crate) fn rms(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    (values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64).sqrt()
}

/// The `q` quantile (0 to 1) of `values` by the nearest-rank method (0 for
/// none).
pub(crate) fn quantile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[rank - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rms_and_quantiles_of_known_values() {
        assert!((rms(&[3.0, 4.0]) - 12.5f64.sqrt()).abs() < 1e-12);
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile(&v, 0.95), 95.0);
        assert_eq!(quantile(&[], 0.5), 0.0);
    }
}
