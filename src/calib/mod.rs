//! Camera calibration (thesis 4.2, "Cameras and Calibration").
//!
//! The wand path is pure Rust: the two bright markers of a wand waved
//! through the volume are detected per camera per frame
//! ([`WandObservations`]), the cameras initialized from pairwise relative
//! poses, and all extrinsics (optionally intrinsics) and wand positions
//! refined together by a sparse Levenberg-Marquardt bundle adjustment, the
//! wand length fixing metric scale. The checkerboard extrinsics
//! ([`board`]) are pure Rust too and share the bundle adjustment, the
//! co-observation graph and the report; the board's corners come from
//! [`board_detect`] (per camera per frame, numbered in object-point order,
//! through a corner finder) and the corner finder and OpenCV's
//! `calibrateCamera` intrinsics (outlier views rejected) from `opencv`,
//! behind the cargo feature `opencv`.
//!
//! This file is the contract between the detector and the solver. The
//! detector: [`detect`] (the wand's markers per camera per frame, from a
//! session). The solver: [`solve::solve_wand`] (entry point, flagging and
//! exclusion), `round` (one solve: graph, screening, initialization,
//! adjustment, outlier rounds), `init` (pairwise essential matrices,
//! chaining, wand triangulation), `graph` (co-observation graph), `ba` (the
//! sparse Levenberg-Marquardt), `stats` and [`report`] (the figures),
//! [`synthetic`] (observations with known truth for tests and benches),
//! [`accuracy`] (a solved rig against the truth).

pub mod board_detect;
pub mod detect;
#[cfg(feature = "opencv")]
pub mod opencv;

use crate::geometry::Point2;
use serde::{Deserialize, Serialize};

/// The two marker images of a wand in one camera's frame, pixels
/// (distorted, as seen in the image). Marker order within a camera is not
/// known from the image alone; the solver must match the two markers across
/// cameras itself (or the detector orders them consistently, e.g. by
/// marker size or colour, and says so).
///
/// A three-marker wand (markers in a line at known positions along the
/// rod, the common optical mocap wand) is detected as its two end markers
/// in `markers` and its middle marker in `middle`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WandDetection {
    /// The two (end) marker centroids, pixels `[x, y]`.
    pub markers: [[f64; 2]; 2],
    /// The middle marker's centroid of a three-marker wand, pixels
    /// `[x, y]`; absent for a two-marker wand.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub middle: Option<[f64; 2]>,
}

impl WandDetection {
    /// A two-marker detection.
    pub fn pair(markers: [[f64; 2]; 2]) -> Self {
        Self {
            markers,
            middle: None,
        }
    }

    /// Marker `i` (0 or 1) as a pixel point.
    pub fn marker(&self, i: usize) -> Point2 {
        Point2::new(self.markers[i][0], self.markers[i][1])
    }

    /// The middle marker as a pixel point (three-marker wands).
    pub fn middle_marker(&self) -> Option<Point2> {
        self.middle.map(|m| Point2::new(m[0], m[1]))
    }
}

/// Every camera's wand detections over a calibration sequence: the input of
/// the wand bundle adjustment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WandObservations {
    /// Camera names, in the session's order.
    pub cameras: Vec<String>,
    /// Image size per camera, pixels (width, height).
    pub image_sizes: Vec<(u32, u32)>,
    /// The session frame indices, in time order.
    pub frames: Vec<usize>,
    /// `detections[c][k]`: camera `c`'s detection in frame `frames[k]`;
    /// `None` when the wand was not found (or the frame had the wrong blob
    /// count and was rejected).
    pub detections: Vec<Vec<Option<WandDetection>>>,
    /// Distance between the two (end) markers' centres, session units.
    pub wand_length: f64,
    /// A three-marker wand's middle marker: its distance from marker 0
    /// along the rod, session units (between 0 and `wand_length`); absent
    /// for a two-marker wand.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub middle: Option<f64>,
    /// Whether the two markers can be told apart in an image (by size)
    /// or not (equal markers); absent in older files: by size.
    #[serde(default)]
    pub markers: MarkerKind,
}

/// How the two markers of a wand can be told apart, which decides what
/// the detector's marker order means to the solver.
///
/// Either way the solver never trusts the order blindly (see [`identity`]):
/// it tests both labellings of every frame against each camera pair's
/// epipolar geometry at initialization and re-decides every detection's
/// order in the bundle adjustment, as Argus / easyWand do for wands of two
/// equal markers (Theriault et al. 2014, "A protocol and calibration method
/// for accurate multi-camera field videography", J. Exp. Biol.).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MarkerKind {
    /// The detector orders the markers in every frame: by size (the
    /// larger blob first) for two markers of different sizes, by spacing
    /// for a three-marker wand whose middle marker is off centre. That
    /// order is the solver's starting hint in every frame of every camera
    /// (the default: vocap's synthetic wand, 50 and 25 mm).
    #[default]
    Ordered,
    /// Two equal markers (Argus / easyWand style), or the end markers of
    /// a three-marker wand whose middle marker is at the centre: the
    /// detector's order is arbitrary per camera and per frame; the solver
    /// keeps identities within each camera by continuity over time and
    /// decides between cameras by epipolar geometry.
    Equal,
}

pub mod accuracy;
mod ba;
pub mod board;
mod error;
mod graph;
pub mod identity;
mod init;
mod prepare;
pub mod report;
mod round;
pub mod solve;
mod stats;
pub mod synthetic;
pub mod world;

pub use error::CalibError;

#[cfg(test)]
mod tests;
