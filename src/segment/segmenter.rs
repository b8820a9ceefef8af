//! The segmentation stage (thesis 4.2; DESIGN.md stage 1): `FrameSet ->
//! Masks`. Per camera, a pixel is foreground where the largest absolute
//! per-channel difference to the background exceeds a threshold (20/255 by
//! default); foreground blobs smaller than a minimum area are dropped
//! (noise), enclosed background is filled (holes where the subject matches
//! the background), and the 2D bounding box of what remains is recorded
//! for the bounding volume (stage 2). Cameras run in parallel (rayon).

use super::components;
use super::{Background, Masks, SegmentError, Silhouette};
use crate::source::FrameSet;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Fraction of the image area below which an automatic blob filter calls
/// a foreground component small ([`SegmentConfig::min_blob_area`] =
/// `None`).
pub const AUTO_BLOB_FRACTION: f64 = 0.0001;

/// Smallest automatic blob area, pixels: an isolated single pixel is always
/// small.
pub const AUTO_BLOB_FLOOR: usize = 2;

/// Configuration of [`Segmenter`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentConfig {
    /// Foreground where the largest absolute per-channel difference to the
    /// background, 8-bit levels, exceeds this (default 20, the thesis'
    /// 20/255).
    pub threshold: u8,
    /// 8-connected foreground components with fewer pixels than this are
    /// small, and dropped as noise unless within [`Self::blob_reach`] of a
    /// kept component. `None` (the default) means automatic:
    /// `max(AUTO_BLOB_FLOOR, round(AUTO_BLOB_FRACTION * width * height))`,
    /// 31 pixels at 640x480 and 2 at 160x120. The fraction is 1e-4 rather
    /// than a larger 5e-4 because the whole synthetic tarantula covers only
    /// ~110-250 pixels at 640x480 (150 would drop it). `Some(0)` keeps
    /// every blob.
    pub min_blob_area: Option<usize>,
    /// A small blob within this many pixels (Chebyshev distance) of a kept
    /// one is kept too, repeatedly (default 3): a limb a pixel or less
    /// thick, sampled at pixel centres, breaks into detached fragments of
    /// 1-3 pixels (the tarantula's legs at 640x480), which are the creature
    /// and no blob size can tell from noise; their nearness can.
    pub blob_reach: u32,
    /// Fill holes (default true): 4-connected background components that
    /// touch no image border and do not look like the background (their
    /// mean difference exceeds [`Self::hole_difference`]) become
    /// foreground: the subject is solid, and such a hole is where its
    /// colour came close to the background's.
    pub fill_holes: bool,
    /// An enclosed hole is filled only where the mean of its pixels'
    /// largest channel difference exceeds this, 8-bit levels (default 10,
    /// half the default threshold). A hole that matches the background to
    /// within the sensor noise is the background seen between limbs (a
    /// leg crossing another, an arm on the hip) and stays; filling it would
    /// make the silhouette wrong. 0 fills every enclosed hole.
    pub hole_difference: u8,
}

impl Default for SegmentConfig {
    fn default() -> Self {
        Self {
            threshold: 20,
            min_blob_area: None,
            blob_reach: 3,
            fill_holes: true,
            hole_difference: 10,
        }
    }
}

impl SegmentConfig {
    /// The blob-filter area for a `width x height` image, pixels (see
    /// [`SegmentConfig::min_blob_area`]).
    pub fn blob_area(&self, width: u32, height: u32) -> usize {
        self.min_blob_area.unwrap_or_else(|| {
            let auto = (AUTO_BLOB_FRACTION * width as f64 * height as f64).round() as usize;
            auto.max(AUTO_BLOB_FLOOR)
        })
    }
}

/// The segmentation stage: a [`SegmentConfig`] and one background per
/// camera, in the session's camera order.
#[derive(Debug, Clone)]
pub struct Segmenter {
    config: SegmentConfig,
    backgrounds: Vec<Background>,
}

impl Segmenter {
    /// A segmenter of the cameras whose backgrounds are `backgrounds`, in
    /// the order of [`FrameSet::frames`].
    pub fn new(config: SegmentConfig, backgrounds: Vec<Background>) -> Self {
        Self {
            config,
            backgrounds,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &SegmentConfig {
        &self.config
    }

    /// The backgrounds, in camera order.
    pub fn backgrounds(&self) -> &[Background] {
        &self.backgrounds
    }

    /// Segment one frame set: per camera, its silhouette, `None` where the
    /// camera has no frame. A frame with no foreground gives an empty
    /// silhouette (bbox `None`), not an error. Errors when the frame set's
    /// camera count differs from the backgrounds', or a frame's size from
    /// its background's (naming the camera and frame).
    pub fn process(&self, frames: &FrameSet) -> Result<Masks, SegmentError> {
        if frames.frames.len() != self.backgrounds.len() {
            return Err(SegmentError::CameraCount {
                frame: frames.index,
                expected: self.backgrounds.len(),
                found: frames.frames.len(),
                cameras: self
                    .backgrounds
                    .iter()
                    .map(|b| b.camera())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        let silhouettes = frames
            .frames
            .par_iter()
            .zip(&self.backgrounds)
            .map(|(frame, background)| {
                frame
                    .as_ref()
                    .map(|f| {
                        let image = f.pixels().map_err(|e| SegmentError::Decode {
                            camera: background.camera().to_string(),
                            frame: f.frame,
                            message: e.to_string(),
                        })?;
                        self.segment(&image, background, f.frame)
                    })
                    .transpose()
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Masks {
            frame: frames.index,
            timestamp_ns: frames.timestamp_ns,
            silhouettes,
        })
    }

    /// One camera's silhouette of `image` (its own frame index `frame`,
    /// for errors) against `background`.
    pub fn segment(
        &self,
        image: &image::RgbImage,
        background: &Background,
        frame: usize,
    ) -> Result<Silhouette, SegmentError> {
        let plate = background.image();
        let (width, height) = plate.dimensions();
        if image.dimensions() != (width, height) {
            return Err(SegmentError::FrameSize {
                camera: background.camera().to_string(),
                frame,
                width,
                height,
                found_width: image.width(),
                found_height: image.height(),
            });
        }
        let (w, h) = (width as usize, height as usize);
        let mut data = vec![0u8; w * h];
        let (frame, background) = (image.as_raw(), plate.as_raw());
        difference_mask(frame, background, self.config.threshold, &mut data);
        let cleaning = components::Cleaning {
            min_area: self.config.blob_area(width, height),
            reach: self.config.blob_reach,
            fill_holes: self.config.fill_holes,
            hole_difference: self.config.hole_difference,
        };
        let diff =
            |i: usize| pixel_difference(&frame[i * 3..i * 3 + 3], &background[i * 3..i * 3 + 3]);
        let bbox = components::clean(&mut data, diff, w, h, cleaning);
        Ok(Silhouette {
            width,
            height,
            data,
            bbox,
        })
    }
}

/// The largest absolute channel difference of two RGB pixels.
#[inline]
fn pixel_difference(a: &[u8], b: &[u8]) -> u8 {
    a[0].abs_diff(b[0])
        .max(a[1].abs_diff(b[1]))
        .max(a[2].abs_diff(b[2]))
}

/// `out[i] = 1` where the largest absolute channel difference between
/// pixel `i` of the interleaved RGB buffers `frame` and `background`
/// exceeds `threshold`, else 0.
fn difference_mask(frame: &[u8], background: &[u8], threshold: u8, out: &mut [u8]) {
    /// Pixels per block: the differences of a block's bytes are computed
    /// in one flat, vectorizable loop, then reduced per pixel.
    const BLOCK: usize = 32;
    let mut bytes = [0u8; BLOCK * 3];
    let blocks = out.len() / BLOCK;
    for b in 0..blocks {
        let f = &frame[b * BLOCK * 3..(b + 1) * BLOCK * 3];
        let g = &background[b * BLOCK * 3..(b + 1) * BLOCK * 3];
        for ((d, &x), &y) in bytes.iter_mut().zip(f).zip(g) {
            *d = (x.abs_diff(y) > threshold) as u8;
        }
        for (o, d) in out[b * BLOCK..(b + 1) * BLOCK]
            .iter_mut()
            .zip(bytes.chunks_exact(3))
        {
            *o = d[0] | d[1] | d[2];
        }
    }
    for i in blocks * BLOCK..out.len() {
        let d = pixel_difference(&frame[i * 3..i * 3 + 3], &background[i * 3..i * 3 + 3]);
        out[i] = (d > threshold) as u8;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn difference_uses_the_largest_channel_and_is_strict() {
        // Pixels: equal; +20 on green (not above 20); -21 on blue; +21 on
        // red; and enough of them to exercise blocks and the tail.
        let n = 70;
        let background = vec![100u8; n * 3];
        let mut frame = background.clone();
        frame[4] = 120;
        frame[8] = 79;
        frame[9] = 121;
        frame[3 * 65] = 0;
        let mut out = vec![9u8; n];
        difference_mask(&frame, &background, 20, &mut out);
        let d =
            |i: usize| pixel_difference(&frame[i * 3..i * 3 + 3], &background[i * 3..i * 3 + 3]);
        assert_eq!((d(0), d(1), d(2), d(3), d(65)), (0, 20, 21, 21, 100));
        let fg: Vec<usize> = (0..n).filter(|&i| out[i] == 1).collect();
        assert_eq!(fg, vec![2, 3, 65]);
        assert!(out.iter().all(|&v| v <= 1));
    }

    #[test]
    fn automatic_blob_area_scales_with_the_image_and_has_a_floor() {
        let c = SegmentConfig::default();
        assert_eq!(c.blob_area(640, 480), 31);
        assert_eq!(c.blob_area(160, 120), 2);
        assert_eq!(c.blob_area(32, 24), AUTO_BLOB_FLOOR);
        let fixed = SegmentConfig {
            min_blob_area: Some(7),
            ..c
        };
        assert_eq!(fixed.blob_area(640, 480), 7);
    }

    #[test]
    fn config_reads_from_toml_with_defaults_and_rejects_unknown_keys() {
        let c: SegmentConfig = toml::from_str("threshold = 30").unwrap();
        assert_eq!(
            c,
            SegmentConfig {
                threshold: 30,
                ..SegmentConfig::default()
            }
        );
        let c: SegmentConfig = toml::from_str("min_blob_area = 12\nfill_holes = false").unwrap();
        assert_eq!(c.min_blob_area, Some(12));
        assert!(!c.fill_holes);
        assert!(toml::from_str::<SegmentConfig>("treshold = 30").is_err());
    }
}
