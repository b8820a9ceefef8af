//! The background of one camera (thesis 4.2): what the camera sees with
//! the subject absent, either a clean plate or the per-pixel, per-channel
//! temporal median of several empty frames (docs/FORMATS.md 1: `background/`
//! or `empty_frames`). The median ignores anything that crosses the view
//! in fewer than half of the frames, and averages sensor noise down.

use super::SegmentError;
use image::RgbImage;
use rayon::prelude::*;

/// A camera's background image, 8-bit RGB, with the camera's name (so
/// errors can name it).
#[derive(Debug, Clone, PartialEq)]
pub struct Background {
    camera: String,
    image: RgbImage,
}

impl Background {
    /// The clean plate `image` of camera `camera`, used as is.
    pub fn from_plate(camera: impl Into<String>, image: RgbImage) -> Self {
        Self {
            camera: camera.into(),
            image,
        }
    }

    /// The per-pixel, per-channel temporal median of `frames`, empty frames
    /// of camera `camera`. For an even count the two middle values are
    /// averaged (rounding half up). Errors when `frames` is empty or the
    /// frames differ in size (naming the camera and the frame's position).
    ///
    /// Cost: up to [`NETWORK_MAX`] frames, an odd-even transposition
    /// sorting network applied to whole rows at once (branch-free min/max
    /// that the compiler vectorizes), n^2/2 compare-exchanges per byte;
    /// beyond, one selection per byte. Rows run in parallel.
    pub fn median(camera: impl Into<String>, frames: &[&RgbImage]) -> Result<Self, SegmentError> {
        let camera = camera.into();
        let Some(first) = frames.first() else {
            return Err(SegmentError::NoEmptyFrames { camera });
        };
        let (width, height) = first.dimensions();
        if let Some((index, f)) = frames
            .iter()
            .enumerate()
            .find(|(_, f)| f.dimensions() != (width, height))
        {
            return Err(SegmentError::EmptyFrameSize {
                camera,
                index,
                width,
                height,
                found_width: f.width(),
                found_height: f.height(),
            });
        }
        let n = frames.len();
        let row_bytes = width as usize * 3;
        let mut data = vec![0u8; row_bytes * height as usize];
        if row_bytes > 0 {
            data.par_chunks_mut(row_bytes)
                .enumerate()
                .for_each(|(y, row)| {
                    let start = y * row_bytes;
                    let sources: Vec<&[u8]> = frames
                        .iter()
                        .map(|f| &f.as_raw()[start..start + row_bytes])
                        .collect();
                    if n <= NETWORK_MAX {
                        row.copy_from_slice(&sorted_rows_median(&sources));
                    } else {
                        let mut values = vec![0u8; n];
                        for (i, out) in row.iter_mut().enumerate() {
                            for (v, s) in values.iter_mut().zip(&sources) {
                                *v = s[i];
                            }
                            *out = median_of(&mut values);
                        }
                    }
                });
        }
        let image = RgbImage::from_raw(width, height, data)
            .expect("median buffer has width * height * 3 bytes");
        tracing::debug!(camera = %camera, frames = n, "background median");
        Ok(Self { camera, image })
    }

    /// The camera's name.
    pub fn camera(&self) -> &str {
        &self.camera
    }

    /// The background image.
    pub fn image(&self) -> &RgbImage {
        &self.image
    }
}

/// Up to this many frames the median uses a sorting network over whole
/// rows; beyond, a selection per byte.
pub const NETWORK_MAX: usize = 64;

/// Per byte, the median of the same byte of every row in `rows` (all of
/// equal length, at least one): odd-even transposition sort of the rows
/// as columns, element-wise, then the middle row(s).
fn sorted_rows_median(rows: &[&[u8]]) -> Vec<u8> {
    let n = rows.len();
    let len = rows[0].len();
    let mut buf: Vec<u8> = rows.concat();
    for round in 0..n {
        let mut i = round % 2;
        while i + 1 < n {
            let (lo, hi) = buf[i * len..(i + 2) * len].split_at_mut(len);
            for (a, b) in lo.iter_mut().zip(hi.iter_mut()) {
                let (x, y) = (*a, *b);
                *a = x.min(y);
                *b = x.max(y);
            }
            i += 2;
        }
    }
    let upper = &buf[(n / 2) * len..(n / 2 + 1) * len];
    if n % 2 == 1 {
        return upper.to_vec();
    }
    let lower = &buf[(n / 2 - 1) * len..(n / 2) * len];
    lower
        .iter()
        .zip(upper)
        .map(|(&l, &u)| (l as u16 + u as u16).div_ceil(2) as u8)
        .collect()
}

/// Median of a non-empty slice (reordered in place); the rounded-up mean
/// of the two middle values for an even length.
fn median_of(values: &mut [u8]) -> u8 {
    let n = values.len();
    let mid = n / 2;
    let (_, &mut upper, _) = values.select_nth_unstable(mid);
    if n % 2 == 1 {
        return upper;
    }
    let lower = *values[..mid].iter().max().expect("even n >= 2");
    (lower as u16 + upper as u16).div_ceil(2) as u8
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb;

    fn flat(w: u32, h: u32, v: [u8; 3]) -> RgbImage {
        RgbImage::from_pixel(w, h, Rgb(v))
    }

    #[test]
    fn median_by_network_and_by_selection_agree_with_a_full_sort() {
        // 65 frames (selection) and their first 64, 7 and 6 (network)
        // against a full sort, on bytes that vary per frame and position.
        let frames: Vec<RgbImage> = (0..65u32)
            .map(|k| {
                RgbImage::from_fn(5, 2, |x, y| {
                    Rgb([
                        (k * 37 + x * 11 + y * 5) as u8 % 251,
                        (k * k) as u8,
                        (200 - k * 3) as u8,
                    ])
                })
            })
            .collect();
        for n in [6, 7, 64, 65] {
            let refs: Vec<&RgbImage> = frames[..n].iter().collect();
            let bg = Background::median("cam", &refs).unwrap();
            for i in 0..30 {
                let mut v: Vec<u8> = refs.iter().map(|f| f.as_raw()[i]).collect();
                v.sort_unstable();
                assert_eq!(
                    bg.image().as_raw()[i],
                    if n % 2 == 1 {
                        v[n / 2]
                    } else {
                        (v[n / 2 - 1] as u16 + v[n / 2] as u16).div_ceil(2) as u8
                    },
                    "n {n}, byte {i}"
                );
            }
        }
    }

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median_of(&mut [9, 1, 5]), 5);
        assert_eq!(median_of(&mut [7]), 7);
        assert_eq!(median_of(&mut [10, 1, 255, 20]), 15);
        assert_eq!(median_of(&mut [0, 255]), 128);
    }

    #[test]
    fn median_ignores_what_crosses_the_view_in_a_minority_of_frames() {
        let a = flat(4, 3, [10, 20, 30]);
        let mut b = a.clone();
        b.put_pixel(1, 1, Rgb([200, 0, 0]));
        let mut c = a.clone();
        c.put_pixel(2, 2, Rgb([0, 0, 250]));
        let bg = Background::median("cam03", &[&a, &b, &c]).unwrap();
        assert_eq!(bg.image(), &a);
        assert_eq!(bg.camera(), "cam03");
    }

    #[test]
    fn median_is_per_channel() {
        let a = flat(1, 1, [1, 200, 7]);
        let b = flat(1, 1, [2, 100, 9]);
        let c = flat(1, 1, [3, 150, 8]);
        let bg = Background::median("cam00", &[&a, &b, &c]).unwrap();
        assert_eq!(bg.image().get_pixel(0, 0).0, [2, 150, 8]);
    }

    #[test]
    fn median_of_no_frames_names_the_camera() {
        let err = Background::median("cam07", &[]).unwrap_err();
        assert_eq!(
            err,
            SegmentError::NoEmptyFrames {
                camera: "cam07".into()
            }
        );
        assert!(err.to_string().contains("cam07"));
    }

    #[test]
    fn median_of_frames_of_different_sizes_names_camera_and_frame() {
        let a = flat(4, 3, [0; 3]);
        let b = flat(4, 3, [0; 3]);
        let c = flat(3, 4, [0; 3]);
        let err = Background::median("cam12", &[&a, &b, &c]).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("cam12") && text.contains("empty frame 2"),
            "{text}"
        );
        assert!(text.contains("3x4") && text.contains("4x3"), "{text}");
    }
}
