//! Background segmentation (thesis 4.2; DESIGN.md stage 1): per camera, the
//! pixels whose colour differs from the background by more than a
//! threshold, cleaned by blob-size filtering and hole filling, with their
//! 2D bounding box.
//!
//! - [`background`]: the background of each camera, from a clean plate or
//!   the per-pixel temporal median of empty frames.
//! - [`segmenter`]: the stage itself, [`Segmenter::process`]: `FrameSet ->
//!   Masks` (threshold, blob filter, hole filling, bounding box).
//! - `components`: connected components of a mask on scanline runs (the
//!   blob filter and hole filling), crate-internal (the wand marker
//!   detector, `calib::detect`, uses it too).
//!
//! Connectivity: foreground components are 8-connected and background
//! components 4-connected (the dual pair, so a diagonal chain of foreground
//! pixels, e.g. a thin leg drawn at a slant, is one blob and also closes a
//! hole).

pub mod background;
pub(crate) mod components;
pub mod segmenter;
#[cfg(test)]
mod tests;

pub use background::Background;
pub use segmenter::{SegmentConfig, Segmenter};

/// Errors of segmentation, each naming the camera (and frame) concerned.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SegmentError {
    /// A frame's image size differs from its camera's background.
    #[error(
        "camera {camera}, frame {frame}: image is {found_width}x{found_height} pixels but the background is {width}x{height}"
    )]
    FrameSize {
        /// Camera name.
        camera: String,
        /// The camera's own frame index.
        frame: usize,
        /// Background width, pixels.
        width: u32,
        /// Background height, pixels.
        height: u32,
        /// Frame width, pixels.
        found_width: u32,
        /// Frame height, pixels.
        found_height: u32,
    },
    /// A frame still encoded as JPEG could not be decoded.
    #[error("camera {camera}, frame {frame}: {message}")]
    Decode {
        /// Camera name.
        camera: String,
        /// The camera's own frame index.
        frame: usize,
        /// Why (the decoder's message).
        message: String,
    },
    /// The frame set has a different number of cameras than the segmenter
    /// has backgrounds.
    #[error(
        "frame set {frame}: {found} cameras but the segmenter has backgrounds for {expected} ({cameras})"
    )]
    CameraCount {
        /// Session frame index.
        frame: usize,
        /// Number of backgrounds (cameras) of the segmenter.
        expected: usize,
        /// Number of cameras in the frame set.
        found: usize,
        /// The segmenter's camera names, comma separated.
        cameras: String,
    },
    /// A temporal median was asked of no frames.
    #[error("camera {camera}: no empty frames to take the background median of")]
    NoEmptyFrames {
        /// Camera name.
        camera: String,
    },
    /// The empty frames of a camera's median differ in size.
    #[error(
        "camera {camera}: empty frame {index} is {found_width}x{found_height} pixels but empty frame 0 is {width}x{height}"
    )]
    EmptyFrameSize {
        /// Camera name.
        camera: String,
        /// Position of the offending frame in the list given.
        index: usize,
        /// Width of the first frame, pixels.
        width: u32,
        /// Height of the first frame, pixels.
        height: u32,
        /// Width of the offending frame, pixels.
        found_width: u32,
        /// Height of the offending frame, pixels.
        found_height: u32,
    },
}

/// An inclusive pixel rectangle `[x0, x1] x [y0, y1]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelBox {
    /// Leftmost column.
    pub x0: u32,
    /// Top row.
    pub y0: u32,
    /// Rightmost column (inclusive).
    pub x1: u32,
    /// Bottom row (inclusive).
    pub y1: u32,
}

/// One camera's foreground mask: `data[y * width + x]` is 1 where the
/// subject is, 0 elsewhere.
#[derive(Debug, Clone, PartialEq)]
pub struct Silhouette {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Row-major mask, 1 = foreground.
    pub data: Vec<u8>,
    /// Bounding box of the foreground; `None` when there is none.
    pub bbox: Option<PixelBox>,
}

impl Silhouette {
    /// True when pixel (x, y) is foreground (false outside the image).
    pub fn get(&self, x: i64, y: i64) -> bool {
        x >= 0
            && y >= 0
            && (x as u64) < self.width as u64
            && (y as u64) < self.height as u64
            && self.data[y as usize * self.width as usize + x as usize] != 0
    }

    /// Number of foreground pixels.
    pub fn area(&self) -> usize {
        self.data.iter().filter(|&&v| v != 0).count()
    }
}

/// The segmentation of one frame set: one silhouette per camera (`None`
/// where the camera has no frame in this set).
#[derive(Debug, Clone, PartialEq)]
pub struct Masks {
    /// Session frame index.
    pub frame: usize,
    /// Nominal time of the set, ns.
    pub timestamp_ns: u64,
    /// Per camera, in the session's camera order.
    pub silhouettes: Vec<Option<Silhouette>>,
}
