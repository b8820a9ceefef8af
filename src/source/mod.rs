//! Frame sources: anything that yields synchronized [`FrameSet`]s, whether
//! replayed from a session directory, rendered by the synthetic stage, or
//! (later) grabbed live from V4L2 cameras. Every frame carries its capture
//! timestamp and, when known, the driver's sequence number (STYLE.md, after
//! GStreamer's timestamped buffers).

pub mod replay;
pub mod synthetic;

use crate::geometry::Camera;
use image::RgbImage;
use std::sync::Arc;

/// One camera's image within a frame set.
#[derive(Debug, Clone)]
pub struct CameraFrame {
    /// The decoded image (8-bit RGB), shared so stages can hold it cheaply.
    pub image: Arc<RgbImage>,
    /// The camera's own frame index: the `i` of `frames/<cam>/<i>.png`.
    /// Equal to the frame set index without timestamps.csv and in the
    /// synthetic stage; with timestamps.csv, the camera's capture counter.
    pub frame: usize,
    /// Capture time in nanoseconds on the session clock.
    pub timestamp_ns: u64,
    /// The camera's own frame counter (V4L2 sequence), when known; a gap is a
    /// dropped frame.
    pub sequence: Option<u64>,
    /// The frame as the camera encoded it (an MJPEG frame, with Huffman
    /// tables), when it delivered one: the recorder stores these bytes
    /// unchanged as `frames/<cam>/<i>.jpg`; `image` is their decoding.
    pub jpeg: Option<Arc<[u8]>>,
}

impl CameraFrame {
    /// A decoded frame without an encoded payload.
    pub fn new(
        image: Arc<RgbImage>,
        frame: usize,
        timestamp_ns: u64,
        sequence: Option<u64>,
    ) -> Self {
        Self {
            image,
            frame,
            timestamp_ns,
            sequence,
            jpeg: None,
        }
    }
}

/// The frames of all cameras that belong to one instant (FORMATS.md 1:
/// frame set i). `frames[c]` is camera `c`'s frame, `None` when that camera
/// dropped it (it then does not vote for this frame set).
#[derive(Debug, Clone)]
pub struct FrameSet {
    /// Session frame index i.
    pub index: usize,
    /// Nominal time of the set, nanoseconds on the session clock.
    pub timestamp_ns: u64,
    /// One entry per camera, in the session's camera order (the
    /// `[[cameras]]` of session.toml; [`FrameSource::cameras`]).
    pub frames: Vec<Option<CameraFrame>>,
}

impl FrameSet {
    /// Number of cameras that delivered a frame for this set.
    pub fn present(&self) -> usize {
        self.frames.iter().filter(|f| f.is_some()).count()
    }
}

/// Nominal capture time of frame set `index` at `fps` frames per second,
/// nanoseconds from the first frame: the clock of synchronous sessions
/// (FORMATS.md 1: no timestamps.csv) and of the synthetic stage.
pub fn nominal_timestamp_ns(index: usize, fps: f64) -> u64 {
    (index as f64 * 1e9 / fps).round() as u64
}

/// Errors of a frame source, naming the camera, frame or file concerned.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// Reading a recorded frame failed.
    #[error("camera {camera}, frame {frame}: {message}")]
    Frame {
        /// Camera name.
        camera: String,
        /// The camera's own frame index (its file `frames/<cam>/<frame>.png`),
        /// which with timestamps.csv may differ from the frame set index.
        frame: usize,
        /// What went wrong (file and cause).
        message: String,
    },
    /// The session itself could not be read.
    #[error(transparent)]
    Session(#[from] crate::session::SessionError),
}

/// A source of synchronized frame sets: synthetic, replay, or live.
///
/// Implementations yield frame sets in time order. `next_frame_set` returns
/// `Ok(None)` at the end of the footage (never for a live source until it
/// is stopped).
pub trait FrameSource: Send {
    /// The cameras, in the order of [`FrameSet::frames`].
    fn cameras(&self) -> &[Camera];

    /// Nominal frame rate, frames per second.
    fn fps(&self) -> f64;

    /// Number of frame sets still to come, when known.
    fn remaining(&self) -> Option<usize>;

    /// The next frame set, `Ok(None)` at the end.
    fn next_frame_set(&mut self) -> Result<Option<FrameSet>, SourceError>;
}
