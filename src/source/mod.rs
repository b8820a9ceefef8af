//! Frame sources: anything that yields synchronized [`FrameSet`]s, whether
//! replayed from a session directory, rendered by the synthetic stage, or
//! (later) grabbed live from V4L2 cameras. Every frame carries its capture
//! timestamp and, when known, the driver's sequence number (STYLE.md, after
//! GStreamer's timestamped buffers).

pub mod replay;
pub mod synthetic;

use crate::geometry::Camera;
use crate::live::jpeg::JpegError;
use image::RgbImage;
use std::sync::Arc;

/// A camera frame's pixels on their way from capture to the stages.
///
/// A frame the camera (or a recording) delivered as a JPEG travels
/// [`FrameImage::Jpeg`], still encoded, through sync and the ring buffer;
/// only the worker that takes its frame set decodes it
/// ([`FrameSet::decode`]), so under overload the frames the ring drops are
/// never decoded (frames are decoded only for segmentation and preview).
#[derive(Debug, Clone)]
pub enum FrameImage {
    /// Decoded 8-bit RGB, shared so stages can hold it cheaply.
    Decoded(Arc<RgbImage>),
    /// Not decoded yet: [`CameraFrame::jpeg`] decodes, reduced by `factor`
    /// (1, 2, 4 or 8, see [`crate::live::decode::DecodeScale`]), to
    /// `width` x `height` pixels (the JPEG header's size divided by
    /// `factor`, rounded up, as a DCT-scaled decode gives).
    Jpeg {
        /// Width once decoded, pixels.
        width: u32,
        /// Height once decoded, pixels.
        height: u32,
        /// The reduction the decode applies.
        factor: u32,
    },
}

impl FrameImage {
    /// Size of the image the stages see, (width, height) pixels, known
    /// before decoding.
    pub fn dimensions(&self) -> (u32, u32) {
        match self {
            FrameImage::Decoded(image) => image.dimensions(),
            FrameImage::Jpeg { width, height, .. } => (*width, *height),
        }
    }

    /// The decoded image, `None` while still encoded.
    pub fn decoded(&self) -> Option<&Arc<RgbImage>> {
        match self {
            FrameImage::Decoded(image) => Some(image),
            FrameImage::Jpeg { .. } => None,
        }
    }
}

impl From<Arc<RgbImage>> for FrameImage {
    fn from(image: Arc<RgbImage>) -> Self {
        FrameImage::Decoded(image)
    }
}

/// One camera's image within a frame set.
#[derive(Debug, Clone)]
pub struct CameraFrame {
    /// The image: decoded, or (a JPEG frame before its worker decodes it)
    /// still encoded in [`CameraFrame::jpeg`].
    pub image: FrameImage,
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
    /// tables, or a recorded `.jpg`), when it delivered one: the recorder
    /// stores these bytes unchanged as `frames/<cam>/<i>.jpg`; `image` is
    /// their decoding, or decodes from them.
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
            image: FrameImage::Decoded(image),
            frame,
            timestamp_ns,
            sequence,
            jpeg: None,
        }
    }

    /// A frame kept encoded as `jpeg` (with Huffman tables), to be decoded
    /// reduced by `factor` (1, 2, 4 or 8) by the worker that processes it;
    /// its size is read from the JPEG header now (so sync can check it).
    /// `Err` when the header is unreadable or the factor is not a DCT scale.
    pub fn from_jpeg(
        jpeg: Arc<[u8]>,
        factor: u32,
        frame: usize,
        timestamp_ns: u64,
        sequence: Option<u64>,
    ) -> Result<Self, JpegError> {
        if !matches!(factor, 1 | 2 | 4 | 8) {
            return Err(JpegError::Decode(format!(
                "a JPEG decodes at 1/1, 1/2, 1/4 or 1/8 of its size, not 1/{factor}"
            )));
        }
        let (w, h) = crate::live::jpeg::dimensions(&jpeg)?;
        Ok(Self {
            image: FrameImage::Jpeg {
                width: w.div_ceil(factor),
                height: h.div_ceil(factor),
                factor,
            },
            frame,
            timestamp_ns,
            sequence,
            jpeg: Some(jpeg),
        })
    }

    /// Size of the image the stages see, (width, height) pixels, whether
    /// decoded yet or not.
    pub fn dimensions(&self) -> (u32, u32) {
        self.image.dimensions()
    }

    /// The decoded image: shared when already decoded, otherwise decoded
    /// now from [`CameraFrame::jpeg`] (not kept: decode the frame once with
    /// [`CameraFrame::decode`] where several stages read it).
    pub fn pixels(&self) -> Result<Arc<RgbImage>, JpegError> {
        if let FrameImage::Decoded(image) = &self.image {
            return Ok(image.clone());
        }
        let mut decoded = self.clone();
        decoded.decode()?;
        match decoded.image {
            FrameImage::Decoded(image) => Ok(image),
            FrameImage::Jpeg { .. } => Err(JpegError::Decode("left undecoded".into())),
        }
    }

    /// Decode the frame if it is still encoded (a no-op otherwise); `Err`
    /// when the JPEG is corrupt, or decodes to another size than its header
    /// said, and the frame stays encoded.
    pub fn decode(&mut self) -> Result<(), JpegError> {
        let FrameImage::Jpeg {
            width,
            height,
            factor,
        } = self.image
        else {
            return Ok(());
        };
        let Some(jpeg) = &self.jpeg else {
            return Err(JpegError::Decode("no JPEG bytes kept to decode".into()));
        };
        let image = crate::live::jpeg::decode_rgb_scaled(jpeg, factor)?;
        if image.dimensions() != (width, height) {
            return Err(JpegError::Decode(format!(
                "decoded to {}x{}, its header said {width}x{height}",
                image.width(),
                image.height()
            )));
        }
        self.image = FrameImage::Decoded(Arc::new(image));
        Ok(())
    }
}

/// The frames of all cameras that belong to one instant (docs/FORMATS.md 1:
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

    /// Decode every frame still encoded ([`CameraFrame::decode`]), the
    /// cameras in parallel. A frame that fails to decode is left out of the
    /// set (`None`, as a dropped frame); the returned list names each such
    /// camera index with its error (the caller reports and counts them).
    pub fn decode(&mut self) -> Vec<(usize, JpegError)> {
        use rayon::prelude::*;
        let failed: Vec<Option<JpegError>> = self
            .frames
            .par_iter_mut()
            .map(|slot| slot.as_mut().and_then(|f| f.decode().err()))
            .collect();
        failed
            .into_iter()
            .enumerate()
            .filter_map(|(c, e)| {
                let e = e?;
                self.frames[c] = None;
                Some((c, e))
            })
            .collect()
    }
}

/// Nominal capture time of frame set `index` at `fps` frames per second,
/// nanoseconds from the first frame: the clock of synchronous sessions
/// (docs/FORMATS.md 1: no timestamps.csv) and of the synthetic stage.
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::live::jpeg;

    fn jpeg_of(width: u32, height: u32) -> Arc<[u8]> {
        let image = RgbImage::from_fn(width, height, |x, y| image::Rgb([x as u8, y as u8, 90]));
        jpeg::encode_rgb(&image, 90).unwrap().into()
    }

    #[test]
    fn a_jpeg_frame_knows_its_size_before_it_is_decoded_and_keeps_its_bytes() {
        let bytes = jpeg_of(40, 30);
        let mut f = CameraFrame::from_jpeg(bytes.clone(), 2, 3, 7, Some(3)).unwrap();
        assert_eq!(f.dimensions(), (20, 15), "the header's size, halved");
        assert!(f.image.decoded().is_none());
        f.decode().unwrap();
        let decoded = f.image.decoded().expect("decoded").clone();
        assert_eq!(decoded.dimensions(), (20, 15));
        assert_eq!(*decoded, jpeg::decode_rgb_scaled(&bytes, 2).unwrap());
        assert!(Arc::ptr_eq(f.jpeg.as_ref().unwrap(), &bytes), "bytes kept");
        assert!(CameraFrame::from_jpeg(bytes, 3, 0, 0, None).is_err());
    }

    #[test]
    fn a_frame_that_fails_to_decode_leaves_its_set_named() {
        let good = jpeg_of(16, 8);
        // The same frame declared lossless (SOF3): its size reads, no
        // decoder here decodes it.
        let mut lossless = good.to_vec();
        let sof = lossless
            .windows(2)
            .position(|w| w == [0xFF, 0xC0])
            .expect("a baseline JPEG");
        lossless[sof + 1] = 0xC3;
        let cut: Arc<[u8]> = lossless.into();
        let mut set = FrameSet {
            index: 0,
            timestamp_ns: 0,
            frames: vec![
                Some(CameraFrame::from_jpeg(good, 1, 0, 0, None).unwrap()),
                None,
                Some(CameraFrame::from_jpeg(cut, 1, 0, 0, None).unwrap()),
            ],
        };
        let failed = set.decode();
        assert_eq!(failed.len(), 1);
        assert_eq!(failed[0].0, 2, "camera 2's frame is the broken one");
        assert_eq!(set.present(), 1);
        assert!(set.frames[0].as_ref().unwrap().image.decoded().is_some());
    }
}
