//! The checked input of the wand solver: shapes, the wand's length (and
//! middle marker), the prior intrinsics; detections with non-finite
//! coordinates dropped; with equal markers, each camera's detections
//! reordered along its marker tracks ([`super::identity`]).

use super::identity::track_markers;
use super::{CalibError, MarkerKind, WandObservations};
use crate::geometry::{Camera, Point2};

/// The checked input: detections with non-finite ones dropped.
pub(crate) struct Prepared<'a> {
    /// The observations as given.
    pub obs: &'a WandObservations,
    /// `detections[c][k]`: camera `c`'s marker pixels in frame `k`.
    pub detections: Vec<Vec<Option<[Point2; 2]>>>,
    /// `middles[c][k]`: camera `c`'s middle marker pixel in frame `k`
    /// (three-marker wands).
    pub middles: Vec<Vec<Option<Point2>>>,
    /// Detections dropped for non-finite coordinates.
    pub dropped: usize,
    /// With equal markers, `runs[c][k]`: the run of camera `c`'s marker
    /// tracks frame `k` belongs to ([`super::identity`]; labels agree
    /// within a run); `None` with markers told apart by size, whose
    /// detected order is a hint in every frame.
    pub runs: Option<Vec<Vec<Option<usize>>>>,
}

impl<'a> Prepared<'a> {
    /// Check shapes, the wand length and the prior intrinsics; drop (and
    /// warn about) detections with non-finite coordinates.
    pub fn new(obs: &'a WandObservations, prior: &[Camera]) -> Result<Self, CalibError> {
        let n = obs.cameras.len();
        let inconsistent = |msg: String| Err(CalibError::Inconsistent(msg));
        if prior.len() != n {
            return inconsistent(format!(
                "{n} cameras observed but {} prior cameras given",
                prior.len()
            ));
        }
        if obs.image_sizes.len() != n || obs.detections.len() != n {
            return inconsistent(format!(
                "{n} cameras but {} image sizes and {} detection rows",
                obs.image_sizes.len(),
                obs.detections.len()
            ));
        }
        if !(obs.wand_length.is_finite() && obs.wand_length > 0.0) {
            return Err(CalibError::WandLength(obs.wand_length));
        }
        if let Some(m) = obs.middle
            && !(m.is_finite() && m > 0.0 && m < obs.wand_length)
        {
            return inconsistent(format!(
                "the middle marker at {m} along the wand is not between its end markers \
                 (0 and {})",
                obs.wand_length
            ));
        }
        let mut detections = Vec::with_capacity(n);
        let mut middles = Vec::with_capacity(n);
        let mut dropped = 0;
        for (c, name) in obs.cameras.iter().enumerate() {
            let cam = &prior[c];
            if obs.detections[c].len() != obs.frames.len() {
                return inconsistent(format!(
                    "camera {name}: {} detections for {} frames",
                    obs.detections[c].len(),
                    obs.frames.len()
                ));
            }
            if (cam.width, cam.height) != obs.image_sizes[c] {
                return inconsistent(format!(
                    "camera {name}: images are {}x{} but the prior calibration is for {}x{}",
                    obs.image_sizes[c].0, obs.image_sizes[c].1, cam.width, cam.height
                ));
            }
            check_intrinsics(name, cam)?;
            let row: Vec<Option<[Point2; 2]>> = obs.detections[c]
                .iter()
                .zip(&obs.frames)
                .map(|(d, frame)| {
                    let d = d.as_ref()?;
                    if d.markers.iter().flatten().all(|v| v.is_finite()) {
                        Some([d.marker(0), d.marker(1)])
                    } else {
                        tracing::warn!(camera = %name, frame, "non-finite wand detection dropped");
                        dropped += 1;
                        None
                    }
                })
                .collect();
            let middle_row: Vec<Option<Point2>> = obs.detections[c]
                .iter()
                .zip(&row)
                .map(|(d, kept)| {
                    obs.middle?;
                    kept.as_ref()?;
                    d.as_ref()?
                        .middle_marker()
                        .filter(|p| p.x.is_finite() && p.y.is_finite())
                })
                .collect();
            detections.push(row);
            middles.push(middle_row);
        }
        let runs = match obs.markers {
            MarkerKind::Ordered => None,
            MarkerKind::Equal => {
                let mut runs = Vec::with_capacity(n);
                for (c, row) in detections.iter_mut().enumerate() {
                    let tracks = track_markers(row, &obs.frames);
                    tracing::debug!(
                        camera = %obs.cameras[c],
                        runs = tracks.run_count(),
                        "equal markers tracked"
                    );
                    *row = tracks.detections;
                    runs.push(tracks.runs);
                }
                Some(runs)
            }
        };
        Ok(Self {
            obs,
            detections,
            middles,
            dropped,
            runs,
        })
    }

    /// Number of usable detections of camera `c`.
    pub fn detection_count(&self, c: usize) -> usize {
        self.detections[c].iter().flatten().count()
    }
}

/// Refuse NaN, infinite or non-positive focal lengths and non-finite
/// principal points or distortion (anipose's isolated-camera failure).
pub(crate) fn check_intrinsics(name: &str, cam: &Camera) -> Result<(), CalibError> {
    let problem =
        if !(cam.fx().is_finite() && cam.fy().is_finite() && cam.fx() > 0.0 && cam.fy() > 0.0) {
            Some(format!(
                "focal lengths fx = {}, fy = {} are not positive",
                cam.fx(),
                cam.fy()
            ))
        } else if !(cam.cx().is_finite() && cam.cy().is_finite() && cam.skew().is_finite()) {
            Some(format!(
                "principal point ({}, {}) is not finite",
                cam.cx(),
                cam.cy()
            ))
        } else if !cam.lens.coefficients().iter().all(|k| k.is_finite()) {
            Some(format!(
                "distortion {:?} is not finite",
                cam.lens.coefficients()
            ))
        } else {
            None
        };
    match problem {
        Some(problem) => Err(CalibError::Intrinsics {
            camera: name.to_string(),
            problem,
        }),
        None => Ok(()),
    }
}
