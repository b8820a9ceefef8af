//! The session directory (FORMATS.md section 1) and its calibration file
//! (section 2).

pub mod calibration;

pub use calibration::{Calibration, CalibrationError};

/// Errors opening, validating or writing a session directory. Each names
/// the file, camera or frame concerned.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// Placeholder until the session reader lands.
    #[error("{0}")]
    Other(String),
}
