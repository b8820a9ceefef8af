//! Checkerboard corners and per-camera intrinsics through the system
//! OpenCV (cargo feature `opencv`; thesis 4.2:
//! "intrinsics from a checkerboard with OpenCV").
//!
//! - [`OpencvCornerFinder`]: `cv::findChessboardCornersSB` (default; or the
//!   classic `cv::findChessboardCorners` + `cv::cornerSubPix`) per image,
//!   the [`CornerFinder`](crate::calib::board_detect::CornerFinder) behind
//!   `calib::board_detect`, which numbers the corners in object-point order.
//! - [`calibrate_intrinsics`]: `cv::calibrateCamera` with OpenCV's
//!   5-coefficient model (k1, k2, p1, p2, k3) per camera, per-view
//!   reprojection errors, automatic rejection of outlier views (re-solved
//!   without them) and the image coverage of the kept views.
//!
//! Everything crossing into OpenCV is converted here (grey images to
//! `Mat`, points to `Vector<Point2f>` / `Vector<Point3f>`, the camera
//! matrix and distortion back to a [`crate::geometry::Camera`]); the rest of
//! vocap never sees an OpenCV type.

mod corners;
mod intrinsics;

pub use corners::{FinderConfig, FinderMethod, OpencvCornerFinder};
pub use intrinsics::{
    IntrinsicsConfig, IntrinsicsReport, IntrinsicsSolution, ViewError, calibrate_intrinsics,
};

/// Why an OpenCV step failed. Every variant names the camera concerned.
#[derive(Debug, thiserror::Error)]
pub enum OpencvError {
    /// OpenCV raised an error.
    #[error("camera {camera}: OpenCV {step} failed: {message}")]
    Opencv {
        /// The camera.
        camera: String,
        /// The OpenCV function.
        step: &'static str,
        /// OpenCV's message.
        message: String,
    },
    /// Too few views of the board for the intrinsics.
    #[error(
        "camera {camera}: {views} board views, at least {needed} are needed for its intrinsics \
         (move the board through more of its view, tilted)"
    )]
    TooFewViews {
        /// The camera.
        camera: String,
        /// Views available.
        views: usize,
        /// Views needed.
        needed: usize,
    },
    /// A view does not hold one point per board corner.
    #[error("camera {camera}, frame {frame}: {found} corners, the board has {expected}")]
    CornerCount {
        /// The camera.
        camera: String,
        /// The view's frame.
        frame: usize,
        /// Corners in the view.
        found: usize,
        /// Corners of the board.
        expected: usize,
    },
    /// The solved intrinsics are unusable (non-finite or non-positive
    /// focal length, non-finite distortion).
    #[error("camera {camera}: calibrateCamera returned unusable intrinsics: {problem}")]
    Degenerate {
        /// The camera.
        camera: String,
        /// What is wrong.
        problem: String,
    },
    /// A configuration field is out of range.
    #[error("intrinsics option `{field}` {problem}")]
    Option {
        /// The [`IntrinsicsConfig`] field.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
}

#[cfg(test)]
mod tests;
