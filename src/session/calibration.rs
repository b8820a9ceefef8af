//! `calibration.toml` in the anipose / aniposelib / FreeMoCap format
//! (FORMATS.md section 2).

use crate::geometry::Camera;

/// A multi-camera calibration: the `[cam_N]` tables in file order and the
/// optional `[metadata]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// Cameras in file order (`cam_0`, `cam_1`, ...).
    pub cameras: Vec<Camera>,
    /// The `[metadata]` table.
    pub metadata: CalibrationMetadata,
}

/// The optional `[metadata]` table of an anipose calibration.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CalibrationMetadata {
    /// `adjusted`: whether bundle adjustment refined the calibration.
    pub adjusted: Option<bool>,
    /// `error`: RMS reprojection error in pixels.
    pub error: Option<f64>,
}

/// Errors reading or writing a calibration file.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// Placeholder until the reader lands.
    #[error("{0}")]
    Other(String),
}
