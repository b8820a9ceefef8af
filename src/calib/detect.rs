//! Wand marker detection (thesis 4.2): the two bright
//! markers of a calibration wand per camera per frame, as the input of the
//! wand bundle adjustment ([`WandObservations`]).
//!
//! Per image: pixels whose whiteness (the smallest of the three channels,
//! so a saturated colour is not a marker) reaches [`DetectConfig::threshold`]
//! are grouped into 8-connected blobs (the scanline components of
//! segmentation, `segment::components`); blobs smaller than
//! [`DetectConfig::min_area`] are specks and ignored; the centroid of a blob
//! is weighted by `whiteness - threshold + 1`, sub-pixel. A frame showing
//! exactly two blobs, none larger than [`DetectConfig::max_area_fraction`] of
//! the image, is a detection, with the markers ordered larger blob first
//! (the synthetic wand's balls differ 2:1 in diameter; the solver takes the
//! order as a hint and still tolerates a swapped pair) or, for a wand of
//! two equal markers ([`MarkerKind::Equal`]), in image order, their
//! identities left to the solver ([`super::identity`]). Any other frame is rejected and counted per
//! camera by reason ([`Rejection`], [`CameraDetections`]).
//!
//! [`detect_session`] runs the detector over a session directory's frame
//! sets (by index, or by timestamp with `timestamps.csv` as replay forms
//! them), decoding frames in parallel.

use super::identity::{SYMMETRIC_MIDDLE, order_three};
use super::{MarkerKind, WandDetection, WandObservations};
use crate::segment::components::Runs;
use crate::session::{Session, SessionError};
use crate::source::replay::{ReplayOptions, ReplaySource};
use image::RgbImage;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Settings of the marker detector. Defaults suit self-lit or
/// retroreflective markers, which saturate the sensor, over an ordinary
/// scene (the synthetic stage's background never exceeds 172 on any
/// channel).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DetectConfig {
    /// Smallest whiteness (the minimum of R, G, B, 8-bit levels) of a
    /// marker pixel (default 200).
    pub threshold: u8,
    /// Blobs with fewer pixels are specks (noise, highlights) and ignored
    /// (default 3).
    pub min_area: usize,
    /// A blob larger than this fraction of the image (a window, a lamp)
    /// rejects the frame (default 0.01).
    pub max_area_fraction: f64,
    /// Whether the wand's markers differ in size (the larger blob is put
    /// first, default) or are equal (the blobs are left in image order,
    /// first row first, and the solver resolves their identities).
    pub markers: MarkerKind,
    /// A three-marker wand: the middle marker's distance from marker 0
    /// as a fraction of the end markers' distance (strictly between 0 and
    /// 1). A frame must then show three blobs on a line; marker 0 is the
    /// end whose image distance to the middle blob, as a fraction of the
    /// ends' distance, is nearer this fraction (perspective changes image
    /// ratios, so this order is a hint the solver checks; within
    /// [`SYMMETRIC_MIDDLE`] of 0.5 the ends are left in image order;
    /// [`order_three`]).
    /// Default `None`: a two-marker wand.
    pub middle_fraction: Option<f64>,
}

impl Default for DetectConfig {
    fn default() -> Self {
        Self {
            threshold: 200,
            min_area: 3,
            max_area_fraction: 0.01,
            markers: MarkerKind::Ordered,
            middle_fraction: None,
        }
    }
}

impl DetectConfig {
    /// What the detector's marker order means: for a three-marker wand
    /// [`MarkerKind::Ordered`] unless its middle marker is within
    /// [`SYMMETRIC_MIDDLE`] of the centre ([`MarkerKind::Equal`]: the ends
    /// look alike), whatever the markers' sizes; else `markers`.
    pub fn marker_kind(&self) -> MarkerKind {
        match self.middle_fraction {
            Some(f) if (f - 0.5).abs() < SYMMETRIC_MIDDLE => MarkerKind::Equal,
            Some(_) => MarkerKind::Ordered,
            None => self.markers,
        }
    }
}

/// A bright blob of one image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blob {
    /// Number of pixels.
    pub area: usize,
    /// Weighted centroid `[x, y]`, pixels (pixel centres at integers).
    pub centroid: [f64; 2],
}

/// Why a frame gave no wand detection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
#[serde(rename_all = "snake_case")]
pub enum Rejection {
    /// No marker-bright blob at all: the wand is out of view (or the
    /// threshold too high).
    #[error("no bright blob")]
    NoBlob,
    /// One blob: a marker hidden, or both markers merged into one blob
    /// (the wand pointing at the camera).
    #[error("one bright blob")]
    OneBlob,
    /// More blobs than the wand has markers (another bright object in
    /// view).
    #[error("{0} bright blobs")]
    TooMany(usize),
    /// A three-marker wand with only two blobs (a marker hidden or two
    /// merged).
    #[error("{0} bright blobs, fewer than the wand's markers")]
    TooFew(usize),
    /// A three-marker wand's three blobs are not on one line
    /// ([`super::identity::MAX_BEND`]).
    #[error("three bright blobs not on one line")]
    NotInLine,
    /// A blob larger than the area limit (a window, a lamp).
    #[error("a bright blob of {0} pixels, above the area limit")]
    TooLarge(usize),
}

/// The wand marker detector (a stage: configuration in, no I/O).
#[derive(Debug, Clone, Default)]
pub struct WandDetector {
    config: DetectConfig,
}

impl WandDetector {
    /// A detector with `config`.
    pub fn new(config: DetectConfig) -> Self {
        Self { config }
    }

    /// The configuration.
    pub fn config(&self) -> &DetectConfig {
        &self.config
    }

    /// The bright blobs of `image` of at least `min_area` pixels, in order
    /// of their first row.
    pub fn blobs(&self, image: &RgbImage) -> Vec<Blob> {
        let (w, h) = (image.width() as usize, image.height() as usize);
        let t = self.config.threshold;
        let whiteness: Vec<u8> = image
            .as_raw()
            .chunks_exact(3)
            .map(|p| p[0].min(p[1]).min(p[2]))
            .collect();
        let mask: Vec<u8> = whiteness.iter().map(|&v| (v >= t) as u8).collect();
        let runs = Runs::foreground(&mask, w, h);
        let (labels, count) = runs.components(true);
        // Per component: area, weight, weighted x and y sums.
        let mut acc = vec![(0usize, 0f64, 0f64, 0f64); count];
        for (run, &label) in runs.runs.iter().zip(&labels) {
            let a = &mut acc[label as usize];
            let y = run.y as usize;
            a.0 += (run.x1 - run.x0) as usize;
            for x in run.x0 as usize..run.x1 as usize {
                let wgt = (whiteness[y * w + x] - t) as f64 + 1.0;
                a.1 += wgt;
                a.2 += wgt * x as f64;
                a.3 += wgt * y as f64;
            }
        }
        acc.into_iter()
            .filter(|a| a.0 >= self.config.min_area)
            .map(|(area, wgt, sx, sy)| Blob {
                area,
                centroid: [sx / wgt, sy / wgt],
            })
            .collect()
    }

    /// The wand in `image`: exactly two blobs, none above the area limit;
    /// with markers told apart by size the larger first (equal areas: the
    /// one higher in the image), with equal markers the one higher in the
    /// image first.
    pub fn process(&self, image: &RgbImage) -> Result<WandDetection, Rejection> {
        let mut blobs = self.blobs(image);
        let limit = self.config.max_area_fraction * image.width() as f64 * image.height() as f64;
        if let Some(big) = blobs.iter().find(|b| b.area as f64 > limit) {
            return Err(Rejection::TooLarge(big.area));
        }
        let expected = if self.config.middle_fraction.is_some() {
            3
        } else {
            2
        };
        match blobs.len() {
            0 => Err(Rejection::NoBlob),
            1 => Err(Rejection::OneBlob),
            n if n < expected => Err(Rejection::TooFew(n)),
            n if n > expected => Err(Rejection::TooMany(n)),
            3 => self.three_in_line(&blobs),
            _ => {
                // Stable: equal areas keep the first row's blob first.
                if self.config.markers == MarkerKind::Ordered {
                    blobs.sort_by_key(|b| std::cmp::Reverse(b.area));
                }
                Ok(WandDetection::pair([blobs[0].centroid, blobs[1].centroid]))
            }
        }
    }

    /// A three-marker wand from three blobs ([`order_three`]).
    fn three_in_line(&self, blobs: &[Blob]) -> Result<WandDetection, Rejection> {
        let fraction = self.config.middle_fraction.unwrap_or(0.5);
        let centroids = [blobs[0].centroid, blobs[1].centroid, blobs[2].centroid];
        let [first, second, mid] = order_three(&centroids, fraction).ok_or(Rejection::NotInLine)?;
        Ok(WandDetection {
            markers: [centroids[first], centroids[second]],
            middle: Some(centroids[mid]),
        })
    }
}

/// One camera's detection counts over a session: every frame set is
/// exactly one of detected, dropped, or rejected for one reason.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CameraDetections {
    /// Camera name.
    pub camera: String,
    /// Frame sets looked at.
    pub frames: usize,
    /// Frames with a wand detection (two markers).
    pub detected: usize,
    /// Frame sets the camera has no frame for (dropped).
    pub dropped: usize,
    /// Frames without any bright blob.
    pub no_blob: usize,
    /// Frames with one bright blob.
    pub one_blob: usize,
    /// Frames with more bright blobs than the wand's markers.
    pub too_many: usize,
    /// Frames of a three-marker wand with two bright blobs.
    #[serde(default)]
    pub too_few: usize,
    /// Frames of a three-marker wand whose three blobs are not on a line.
    #[serde(default)]
    pub not_in_line: usize,
    /// Frames with a blob above the area limit.
    pub too_large: usize,
}

impl CameraDetections {
    /// Frames rejected for a wrong blob count or size.
    pub fn rejected(&self) -> usize {
        self.no_blob
            + self.one_blob
            + self.too_many
            + self.too_few
            + self.not_in_line
            + self.too_large
    }

    /// Count one frame set's outcome: `None` when the camera had no frame,
    /// else the detector's answer.
    pub fn count(&mut self, outcome: Option<Result<(), Rejection>>) {
        self.frames += 1;
        match outcome {
            None => self.dropped += 1,
            Some(Ok(())) => self.detected += 1,
            Some(Err(Rejection::NoBlob)) => self.no_blob += 1,
            Some(Err(Rejection::OneBlob)) => self.one_blob += 1,
            Some(Err(Rejection::TooMany(_))) => self.too_many += 1,
            Some(Err(Rejection::TooFew(_))) => self.too_few += 1,
            Some(Err(Rejection::NotInLine)) => self.not_in_line += 1,
            Some(Err(Rejection::TooLarge(_))) => self.too_large += 1,
        }
    }
}

/// Errors of wand detection over a session, naming the cameras concerned.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    /// A frame could not be read (the error names camera and file), or
    /// the session could not be replayed.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// The session has no frame sets to look at.
    #[error("{session}: no frame sets to detect the wand in")]
    NoFrames {
        /// The session directory.
        session: String,
    },
    /// Cameras in none of whose frames the wand was found.
    #[error(
        "{}: no wand found in any of {} frames ({}); check that {} the capture volume \
         and the --threshold, or --exclude to calibrate without {}",
        names(cameras), frames, reasons, if cameras.len() == 1 { "it sees" } else { "they see" },
        if cameras.len() == 1 { "it" } else { "them" }
    )]
    NeverSawWand {
        /// The camera names.
        cameras: Vec<String>,
        /// Frame sets of the session.
        frames: usize,
        /// The rejection counts of the first camera, in words.
        reasons: String,
    },
    /// The wand's image hardly moved in any camera.
    #[error(
        "the wand hardly moved: its image spans at most {spread_px:.1} px in every camera \
         (camera {camera}); wave it through the whole capture volume"
    )]
    DegenerateMotion {
        /// The camera where the wand's image moved most.
        camera: String,
        /// How far it moved there (RMS distance of the wand's midpoint
        /// image from its mean), pixels.
        spread_px: f64,
    },
}

/// `camera cam03` or `cameras cam03, cam07`.
fn names(cameras: &[String]) -> String {
    match cameras {
        [one] => format!("camera {one}"),
        many => format!("cameras {}", many.join(", ")),
    }
}

/// Smallest image motion of the wand, pixels, below which the footage is
/// degenerate (RMS distance of the marker midpoint from its mean in the
/// camera where it moved most).
pub const MIN_MOTION_PX: f64 = 5.0;

/// The wand detections of a session and how each camera fared.
#[derive(Debug, Clone, PartialEq)]
pub struct WandFootage {
    /// The solver's input.
    pub observations: WandObservations,
    /// Per camera, in the order of `observations.cameras`.
    pub cameras: Vec<CameraDetections>,
}

impl WandFootage {
    /// The cameras that never saw the wand (no detection in any frame).
    pub fn cameras_without_wand(&self) -> Vec<String> {
        self.cameras
            .iter()
            .filter(|c| c.detected == 0)
            .map(|c| c.camera.clone())
            .collect()
    }

    /// An error naming every camera that never saw the wand, if any.
    pub fn require_every_camera(&self) -> Result<(), DetectError> {
        let missing = self.cameras_without_wand();
        let Some(first) = missing.first() else {
            return Ok(());
        };
        let c = &self.cameras[self
            .cameras
            .iter()
            .position(|c| &c.camera == first)
            .expect("a listed camera")];
        let mut reasons = Vec::new();
        for (n, what) in [
            (c.no_blob, "no bright blob"),
            (c.one_blob, "one blob"),
            (c.too_many, "too many blobs"),
            (c.too_few, "two blobs"),
            (c.not_in_line, "three blobs not in line"),
            (c.too_large, "a blob too large"),
            (c.dropped, "dropped"),
        ] {
            if n > 0 {
                reasons.push(format!("{n} {what}"));
            }
        }
        Err(DetectError::NeverSawWand {
            cameras: missing,
            frames: c.frames,
            reasons: reasons.join(", "),
        })
    }

    /// The footage without the cameras named in `drop` (e.g. those that
    /// never saw the wand).
    pub fn without(&self, drop: &[String]) -> WandFootage {
        let keep: Vec<usize> = (0..self.cameras.len())
            .filter(|&c| !drop.contains(&self.observations.cameras[c]))
            .collect();
        let o = &self.observations;
        WandFootage {
            observations: WandObservations {
                cameras: keep.iter().map(|&c| o.cameras[c].clone()).collect(),
                image_sizes: keep.iter().map(|&c| o.image_sizes[c]).collect(),
                frames: o.frames.clone(),
                detections: keep.iter().map(|&c| o.detections[c].clone()).collect(),
                wand_length: o.wand_length,
                middle: o.middle,
                markers: o.markers,
            },
            cameras: keep.iter().map(|&c| self.cameras[c].clone()).collect(),
        }
    }

    /// An error when the wand's image moved less than [`MIN_MOTION_PX`] in
    /// every camera (a wand held still gives no geometry to solve).
    pub fn require_motion(&self) -> Result<(), DetectError> {
        let mut best = (String::new(), 0.0f64);
        for (c, dets) in self.observations.detections.iter().enumerate() {
            let mids: Vec<[f64; 2]> = dets
                .iter()
                .flatten()
                .map(|d| {
                    [
                        0.5 * (d.markers[0][0] + d.markers[1][0]),
                        0.5 * (d.markers[0][1] + d.markers[1][1]),
                    ]
                })
                .collect();
            if mids.is_empty() {
                continue;
            }
            let n = mids.len() as f64;
            let mx = mids.iter().map(|m| m[0]).sum::<f64>() / n;
            let my = mids.iter().map(|m| m[1]).sum::<f64>() / n;
            let spread = (mids
                .iter()
                .map(|m| (m[0] - mx).powi(2) + (m[1] - my).powi(2))
                .sum::<f64>()
                / n)
                .sqrt();
            if spread >= best.1 {
                best = (self.observations.cameras[c].clone(), spread);
            }
        }
        if best.1 < MIN_MOTION_PX {
            return Err(DetectError::DegenerateMotion {
                camera: best.0,
                spread_px: best.1,
            });
        }
        Ok(())
    }
}

/// One frame set: its index and each camera's frame index (`None`:
/// dropped).
pub(crate) type PlannedSet = (usize, Vec<Option<usize>>);

/// The frame sets of `session`: (set index, each camera's frame index or
/// `None`), as replay forms them (by timestamp with `timestamps.csv`,
/// which needs the session's calibration; else by index), without the
/// manifest's empty frames.
pub(crate) fn frame_plan(session: &Session) -> Result<Vec<PlannedSet>, DetectError> {
    if session.timestamps().is_some() && session.calibration().is_some() {
        let replay =
            ReplaySource::new(session.clone(), ReplayOptions::default()).map_err(|e| match e {
                crate::source::SourceError::Session(s) => DetectError::Session(s),
                other => DetectError::NoFrames {
                    session: format!("{}: {other}", session.root().display()),
                },
            })?;
        return Ok(replay.planned().collect());
    }
    if session.timestamps().is_some() {
        tracing::warn!(
            "{}: without calibration.toml frame sets are formed by frame index, not timestamps.csv",
            session.root().display()
        );
    }
    let n = session.camera_count();
    Ok((0..session.frame_count())
        .filter(|&i| !session.is_empty_frame(i))
        .map(|i| {
            (
                i,
                (0..n)
                    .map(|c| session.has_frame(c, i).then_some(i))
                    .collect(),
            )
        })
        .collect())
}

/// Detect the wand in every frame set of `session` (frames decoded in
/// parallel); `wand_length` (session units) goes into the observations.
/// `on_progress(done, total)` is called as frames are processed (from
/// worker threads). A frame that cannot be decoded is an error naming
/// camera and file; images of another size than the camera's are refused
/// the same way (when the session is opened, or here).
pub fn detect_session(
    session: &Session,
    detector: &WandDetector,
    wand_length: f64,
    on_progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<WandFootage, DetectError> {
    let plan = frame_plan(session)?;
    if plan.is_empty() {
        return Err(DetectError::NoFrames {
            session: session.root().display().to_string(),
        });
    }
    let n_cams = session.camera_count();
    let total = plan.len() * n_cams;
    let done = AtomicUsize::new(0);
    let jobs: Vec<(usize, usize, Option<usize>)> = plan
        .iter()
        .enumerate()
        .flat_map(|(k, (_, members))| {
            members
                .iter()
                .enumerate()
                .map(move |(c, frame)| (k, c, *frame))
        })
        .collect();
    let outcomes: Vec<Option<Result<WandDetection, Rejection>>> = jobs
        .par_iter()
        .map(|&(_, c, frame)| {
            let result = match frame {
                None => Ok(None),
                Some(f) => session
                    .load_frame(c, f)
                    .map(|img| img.map(|img| detector.process(&img))),
            };
            on_progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
            result
        })
        .collect::<Result<_, SessionError>>()?;

    let mut detections = vec![vec![None; plan.len()]; n_cams];
    let mut cameras: Vec<CameraDetections> = (0..n_cams)
        .map(|c| CameraDetections {
            camera: session.camera_name(c).to_string(),
            ..CameraDetections::default()
        })
        .collect();
    for (&(k, c, _), outcome) in jobs.iter().zip(outcomes) {
        cameras[c].count(outcome.as_ref().map(|r| r.map(|_| ())));
        if let Some(Ok(d)) = outcome {
            detections[c][k] = Some(d);
        }
    }
    let manifest = session.manifest();
    Ok(WandFootage {
        observations: WandObservations {
            cameras: manifest.cameras.iter().map(|c| c.name.clone()).collect(),
            image_sizes: manifest
                .cameras
                .iter()
                .map(|c| (c.width, c.height))
                .collect(),
            frames: plan.iter().map(|(i, _)| *i).collect(),
            detections,
            wand_length,
            middle: detector.config().middle_fraction.map(|f| f * wand_length),
            markers: detector.config().marker_kind(),
        },
        cameras,
    })
}

#[cfg(test)]
mod tests;
