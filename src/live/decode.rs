//! Decoding at a reduced resolution for segmentation and preview (frames are
//! decoded only for segmentation and preview, at reduced resolution where
//! that suffices). When a voxel of the carve projects to several pixels
//! anyway, the stages lose nothing by seeing every image at 1/2 or 1/4 of
//! its size, and they then segment and carve 4 or 16 times fewer pixels.
//!
//! A JPEG is reduced while it is decoded, in the DCT domain (the smaller
//! inverse DCTs of the `jpeg-decoder` crate: each reduced pixel the mean of
//! a block, no full-size image ever made); any other image (PNG frames,
//! clean plates) is decoded and then box-filtered to the same size. The
//! cameras the stages use must be reduced to match,
//! [`Camera::downscaled`](crate::geometry::Camera::downscaled). The
//! recording keeps the camera's own full-size frames.

use crate::live::jpeg::{self, JpegError};
use crate::segment::Background;
use image::RgbImage;
use std::path::Path;

/// The factor every image is reduced by before the stages see it: 1 (full
/// resolution), 2, 4 or 8 (the scales a JPEG's DCT can be decoded at).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DecodeScale(u32);

impl DecodeScale {
    /// Full resolution.
    pub const FULL: DecodeScale = DecodeScale(1);

    /// The scale reducing by `factor`; `None` unless it is 1, 2, 4 or 8.
    pub fn new(factor: u32) -> Option<Self> {
        matches!(factor, 1 | 2 | 4 | 8).then_some(Self(factor))
    }

    /// The reduction factor (1: full resolution).
    pub fn factor(self) -> u32 {
        self.0.max(1)
    }

    /// Whether images are reduced at all.
    pub fn is_reduced(self) -> bool {
        self.factor() > 1
    }
}

/// What went wrong decoding a frame file at a reduced scale.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Read {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A JPEG the decoder refused.
    #[error("{}: {source}", path.display())]
    Jpeg {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        source: JpegError,
    },
    /// Another image the `image` crate refused.
    #[error("{}: {source}", path.display())]
    Image {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        source: image::ImageError,
    },
}

/// `image` reduced by the integer `factor`: each output pixel the rounded
/// mean of its `factor` x `factor` block (a partial block at the right or
/// bottom edge averages the pixels it has), output size rounded up, as a
/// JPEG decoded with DCT scaling. `factor` 0 or 1: a copy.
pub fn reduce(image: &RgbImage, factor: u32) -> RgbImage {
    let f = factor.max(1) as usize;
    if f == 1 {
        return image.clone();
    }
    let (w, h) = (image.width() as usize, image.height() as usize);
    let (ow, oh) = (w.div_ceil(f), h.div_ceil(f));
    let raw = image.as_raw();
    let mut out = vec![0u8; ow * oh * 3];
    let mut acc = vec![0u32; ow * 3];
    for oy in 0..oh {
        acc.iter_mut().for_each(|a| *a = 0);
        let rows = (oy * f)..((oy + 1) * f).min(h);
        let nrows = rows.len();
        for y in rows {
            let row = &raw[y * w * 3..(y + 1) * w * 3];
            for (x, px) in row.chunks_exact(3).enumerate() {
                let o = (x / f) * 3;
                acc[o] += px[0] as u32;
                acc[o + 1] += px[1] as u32;
                acc[o + 2] += px[2] as u32;
            }
        }
        for ox in 0..ow {
            let n = (nrows * (((ox + 1) * f).min(w) - ox * f)) as u32;
            for k in 0..3 {
                out[(oy * ow + ox) * 3 + k] = ((acc[ox * 3 + k] + n / 2) / n) as u8;
            }
        }
    }
    RgbImage::from_raw(ow as u32, oh as u32, out).expect("buffer sized for the image")
}

/// A clean plate reduced to the stages' resolution (see [`reduce`]).
pub fn reduce_background(background: &Background, scale: DecodeScale) -> Background {
    if !scale.is_reduced() {
        return background.clone();
    }
    Background::from_plate(
        background.camera().to_string(),
        reduce(background.image(), scale.factor()),
    )
}

/// Whether a frame file is a JPEG, by its extension (`.jpg`, `.jpeg`, any
/// case; docs/FORMATS.md 1).
pub fn is_jpeg_path(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("jpg") || e.eq_ignore_ascii_case("jpeg"))
}

/// Decode the frame file at `path` at `scale`: a JPEG (`.jpg`, `.jpeg`)
/// with DCT scaling, any other image decoded and reduced. The caller
/// checks the size against its (reduced) camera.
pub fn decode_file(path: &Path, scale: DecodeScale) -> Result<RgbImage, DecodeError> {
    if is_jpeg_path(path) {
        let bytes = std::fs::read(path).map_err(|source| DecodeError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        return jpeg::decode_rgb_scaled(&bytes, scale.factor()).map_err(|source| {
            DecodeError::Jpeg {
                path: path.to_path_buf(),
                source,
            }
        });
    }
    let image = image::open(path)
        .map_err(|source| DecodeError::Image {
            path: path.to_path_buf(),
            source,
        })?
        .into_rgb8();
    Ok(reduce(&image, scale.factor()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The quadruped on 8 cameras at 640x480, each frame a JPEG (quality
    /// 90, as recorded), carved on a fixed 8 mm lattice from the full
    /// decode and from the decode at `factor`: the two volumes, voxels.
    fn carved_volumes(factor: u32) -> (usize, usize) {
        use crate::pipeline::ProcessOptions;
        use crate::pipeline::worker::FrameWorker;
        use crate::source::FrameSet;
        use crate::source::synthetic::creature::{Creature, CreatureKind};
        use crate::source::synthetic::render::Renderer;
        use crate::source::synthetic::stage::{StageConfig, stage_cameras};
        use std::sync::Arc;
        let stage = StageConfig {
            cameras: 8,
            ..StageConfig::default()
        };
        let cameras = stage_cameras(&stage).unwrap();
        let renderer = Renderer::new(cameras.clone(), stage.seed);
        let creature = Creature::new(CreatureKind::Quadruped, 1.0).unwrap();
        let jpegs: Vec<Vec<u8>> = renderer
            .render_frame_set(&creature.pose(0.4).bones, 12)
            .iter()
            .map(|image| jpeg::encode_rgb(image, 90).unwrap())
            .collect();
        let plates: Vec<Background> = (0..cameras.len())
            .map(|c| Background::from_plate(cameras[c].name.clone(), renderer.clean_plate(c, 0)))
            .collect();
        let mut options = ProcessOptions::default();
        options.carve.voxel = Some(0.008);
        let volume = |f: u32| {
            let scale = DecodeScale::new(f).unwrap();
            let mut options = options.clone();
            // The same margin in full-size pixels, as `vocap capture` sets.
            options.carve.pixel_margin /= f as f64;
            let worker = FrameWorker::new(
                &options,
                cameras.iter().map(|c| c.downscaled(f)).collect(),
                plates.iter().map(|b| reduce_background(b, scale)).collect(),
                stage.volume,
                None,
            )
            .unwrap();
            let set = FrameSet {
                index: 0,
                timestamp_ns: 0,
                frames: jpegs
                    .iter()
                    .map(|j| {
                        Some(crate::source::CameraFrame::new(
                            Arc::new(jpeg::decode_rgb_scaled(j, f).unwrap()),
                            0,
                            0,
                            None,
                        ))
                    })
                    .collect(),
            };
            worker.process(&set).unwrap().voxels
        };
        (volume(1), volume(factor))
    }

    #[test]
    fn carving_from_a_half_size_decode_gives_the_full_decodes_volume() {
        let (full, half) = carved_volumes(2);
        let change = (half as f64 - full as f64) / full as f64;
        eprintln!(
            "carved voxels: full decode {full}, 1/2 decode {half} ({:+.2}%)",
            100.0 * change
        );
        assert!(full > 1000, "the quadruped is carved: {full} voxels");
        // Measured +5.6% here (+4.2% on 20 cameras, at 6-16 mm voxels
        // alike, and the same with a full decode box-filtered): a
        // half-size pixel on the outline mixes subject and background and
        // still clears the threshold, so each silhouette grows by about
        // half a full-size pixel. A volume that is not the same carve
        // (lost limbs, a wrong camera model) differs by far more.
        assert!(
            change.abs() < 0.07,
            "1/2 decode changes the volume by {:+.2}%",
            100.0 * change
        );
    }

    #[test]
    fn only_the_dct_scales_are_decode_scales() {
        assert_eq!(DecodeScale::new(2).unwrap().factor(), 2);
        assert!(!DecodeScale::FULL.is_reduced());
        for bad in [0, 3, 5, 16] {
            assert!(DecodeScale::new(bad).is_none(), "{bad}");
        }
    }

    #[test]
    fn reduce_averages_blocks_and_rounds_the_size_up() {
        // 5 x 3: blocks of 2 x 2, the last column and row partial.
        let image = RgbImage::from_fn(5, 3, |x, y| image::Rgb([(10 * x + y) as u8, 0, 200]));
        let r = reduce(&image, 2);
        assert_eq!(r.dimensions(), (3, 2));
        // Block (0,0): x 0..2, y 0..2 -> (0 + 1 + 10 + 11) / 4 = 5.5 -> 6.
        assert_eq!(r.get_pixel(0, 0).0, [6, 0, 200]);
        // Block (2,1): x = 4, y = 2 alone.
        assert_eq!(r.get_pixel(2, 1).0, [42, 0, 200]);
        // Block (1,1): x 2..4, y = 2: (22 + 32) / 2.
        assert_eq!(r.get_pixel(1, 1).0, [27, 0, 200]);
        assert_eq!(reduce(&image, 1), image);
    }

    #[test]
    fn a_scaled_jpeg_decode_matches_the_reduced_full_decode() {
        // Smooth content (the DCT's reduced decode is a low-pass of the
        // block, the box filter a plain mean: equal on smooth images).
        let image = RgbImage::from_fn(64, 48, |x, y| {
            image::Rgb([(x * 3) as u8, (y * 4) as u8, (128 + x - y / 2) as u8])
        });
        let bytes = jpeg::encode_rgb(&image, 95).unwrap();
        let full = jpeg::decode_rgb(&bytes).unwrap();
        for factor in [2, 4] {
            let scaled = jpeg::decode_rgb_scaled(&bytes, factor).unwrap();
            let boxed = reduce(&full, factor);
            assert_eq!(scaled.dimensions(), boxed.dimensions(), "1/{factor}");
            let err = scaled
                .as_raw()
                .iter()
                .zip(boxed.as_raw())
                .map(|(&a, &b)| (a as f64 - b as f64).abs())
                .sum::<f64>()
                / boxed.as_raw().len() as f64;
            assert!(err < 3.0, "1/{factor}: mean difference {err:.2} levels");
        }
    }
}
