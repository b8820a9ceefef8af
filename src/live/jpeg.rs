//! JPEG handling for live capture: the MJPEG frames UVC cameras deliver,
//! recorded as they arrive (docs/FORMATS.md 1: `frames/<cam>/<i>.jpg`), and the
//! YUYV frames, converted to RGB and JPEG-encoded by the recorder.
//!
//! Many UVC cameras send MJPEG frames without a DHT segment: the Motion-JPEG
//! convention (the AVI "AVI1" format) assumes the standard Huffman tables of
//! the JPEG standard, ITU-T T.81 Annex K.3, which plain JPEG readers do not
//! supply. [`with_huffman_tables`] inserts exactly those tables before the
//! scan when a frame lacks them, so any reader opens the recorded file.
//! [`decode_rgb`] decodes with `zune-jpeg` directly (the decoder the `image`
//! crate wraps, without its extra copy and header passes; `benches/jpeg.rs`
//! measures both); decoding is only for segmentation and preview.

use image::RgbImage;
use std::borrow::Cow;
use std::sync::LazyLock;

/// What is wrong with a JPEG frame (the caller names the camera and frame).
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum JpegError {
    /// The bytes do not start with the JPEG start-of-image marker FF D8.
    #[error("not a JPEG (no start-of-image marker FF D8)")]
    NotJpeg,
    /// The marker segments end, or are malformed, before the scan.
    #[error("malformed JPEG at byte {offset}: {problem}")]
    Malformed {
        /// Byte offset of the problem.
        offset: usize,
        /// What is wrong there.
        problem: String,
    },
    /// The decoder refused the data.
    #[error("cannot decode JPEG: {0}")]
    Decode(String),
    /// The encoder failed.
    #[error("cannot encode JPEG: {0}")]
    Encode(String),
    /// A raw (YUYV) buffer of the wrong length for its size.
    #[error("YUYV buffer of {found} bytes for {width}x{height} (stride {stride}): needs {needed}")]
    RawSize {
        /// Bytes found.
        found: usize,
        /// Bytes needed.
        needed: usize,
        /// Image width, pixels.
        width: u32,
        /// Image height, pixels.
        height: u32,
        /// Bytes per row.
        stride: usize,
    },
}

/// Marker codes (T.81 table B.1).
const SOI: u8 = 0xD8;
const EOI: u8 = 0xD9;
const SOS: u8 = 0xDA;
const DHT: u8 = 0xC4;
const TEM: u8 = 0x01;

/// Where the marker segments of a JPEG put what we need.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Header {
    /// Whether a DHT segment comes before the first scan.
    has_dht: bool,
    /// Byte offset of the first SOS marker.
    sos: usize,
    /// Width and height from the frame header (SOFn), if one was seen.
    size: Option<(u32, u32)>,
}

fn malformed(offset: usize, problem: &str) -> JpegError {
    JpegError::Malformed {
        offset,
        problem: problem.into(),
    }
}

/// Walk the marker segments from SOI up to the first SOS (T.81 B.1.1).
fn header(jpeg: &[u8]) -> Result<Header, JpegError> {
    if jpeg.len() < 2 || jpeg[0] != 0xFF || jpeg[1] != SOI {
        return Err(JpegError::NotJpeg);
    }
    let mut pos = 2;
    let mut has_dht = false;
    let mut size = None;
    loop {
        if pos >= jpeg.len() {
            return Err(malformed(pos, "ends before the scan (no SOS marker)"));
        }
        if jpeg[pos] != 0xFF {
            return Err(malformed(pos, "expected a marker (FF)"));
        }
        // Any number of FF fill bytes may precede a marker.
        let mut m = pos + 1;
        while m < jpeg.len() && jpeg[m] == 0xFF {
            m += 1;
        }
        let Some(&marker) = jpeg.get(m) else {
            return Err(malformed(pos, "ends inside a marker"));
        };
        match marker {
            SOS => {
                return Ok(Header {
                    has_dht,
                    sos: m - 1,
                    size,
                });
            }
            EOI => return Err(malformed(m - 1, "end of image before any scan")),
            TEM | 0xD0..=0xD7 => {
                pos = m + 1;
                continue;
            }
            0x00 => return Err(malformed(m - 1, "stuffed byte FF 00 outside a scan")),
            _ => {}
        }
        let Some(len) = jpeg
            .get(m + 1..m + 3)
            .map(|b| u16::from_be_bytes([b[0], b[1]]) as usize)
        else {
            return Err(malformed(m + 1, "ends inside a segment length"));
        };
        if len < 2 || m + 1 + len > jpeg.len() {
            return Err(malformed(m + 1, "segment length beyond the data"));
        }
        if marker == DHT {
            has_dht = true;
        }
        // SOF0..SOF15 except DHT (C4), JPG (C8) and DAC (CC): P, Y, X.
        if (0xC0..=0xCF).contains(&marker) && !matches!(marker, DHT | 0xC8 | 0xCC) && len >= 7 {
            let b = &jpeg[m + 3..];
            let height = u16::from_be_bytes([b[1], b[2]]) as u32;
            let width = u16::from_be_bytes([b[3], b[4]]) as u32;
            size = Some((width, height));
        }
        pos = m + 1 + len;
    }
}

/// Whether the JPEG defines Huffman tables (a DHT segment) before its scan.
pub fn has_huffman_tables(jpeg: &[u8]) -> Result<bool, JpegError> {
    Ok(header(jpeg)?.has_dht)
}

/// Width and height from the JPEG's frame header, without decoding.
pub fn dimensions(jpeg: &[u8]) -> Result<(u32, u32), JpegError> {
    header(jpeg)?
        .size
        .ok_or_else(|| malformed(0, "no frame header (SOFn) before the scan"))
}

/// The JPEG, with the standard Huffman tables (T.81 Annex K.3) inserted
/// before the scan when it has none (an MJPEG frame of a UVC camera); the
/// input unchanged (borrowed) when it has its own.
pub fn with_huffman_tables(jpeg: &[u8]) -> Result<Cow<'_, [u8]>, JpegError> {
    let h = header(jpeg)?;
    if h.has_dht {
        return Ok(Cow::Borrowed(jpeg));
    }
    let mut out = Vec::with_capacity(jpeg.len() + STANDARD_DHT.len());
    out.extend_from_slice(&jpeg[..h.sos]);
    out.extend_from_slice(&STANDARD_DHT);
    out.extend_from_slice(&jpeg[h.sos..]);
    Ok(Cow::Owned(out))
}

/// Decode a JPEG (with Huffman tables) into 8-bit RGB with `zune-jpeg`.
pub fn decode_rgb(jpeg: &[u8]) -> Result<RgbImage, JpegError> {
    use zune_jpeg::zune_core::bytestream::ZCursor;
    use zune_jpeg::zune_core::colorspace::ColorSpace;
    use zune_jpeg::zune_core::options::DecoderOptions;
    let options = DecoderOptions::default().jpeg_set_out_colorspace(ColorSpace::RGB);
    let mut decoder = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(jpeg), options);
    let pixels = decoder
        .decode()
        .map_err(|e| JpegError::Decode(format!("{e:?}")))?;
    let info = decoder
        .info()
        .ok_or_else(|| JpegError::Decode("no image information".into()))?;
    RgbImage::from_raw(info.width as u32, info.height as u32, pixels).ok_or_else(|| {
        JpegError::Decode(format!(
            "{}x{} image: pixel buffer of the wrong length",
            info.width, info.height
        ))
    })
}

/// Decode a JPEG (with Huffman tables) into 8-bit RGB reduced by
/// `factor` (1, 2, 4 or 8) in the DCT domain, with `jpeg-decoder`'s scaled
/// inverse DCTs: each output pixel the low-pass of its `factor` x `factor`
/// block, size rounded up; no full-size image is made. `factor` 1 decodes
/// at full size with `zune-jpeg` ([`decode_rgb`]).
pub fn decode_rgb_scaled(jpeg: &[u8], factor: u32) -> Result<RgbImage, JpegError> {
    if factor <= 1 {
        return decode_rgb(jpeg);
    }
    if !matches!(factor, 2 | 4 | 8) {
        return Err(JpegError::Decode(format!(
            "a JPEG decodes at 1/2, 1/4 or 1/8 of its size, not 1/{factor}"
        )));
    }
    let fail = |e: jpeg_decoder::Error| JpegError::Decode(e.to_string());
    let mut decoder = jpeg_decoder::Decoder::new(jpeg);
    decoder.read_info().map_err(fail)?;
    let info = decoder
        .info()
        .ok_or_else(|| JpegError::Decode("no image information".into()))?;
    let f = factor as u16;
    let want = (info.width.div_ceil(f), info.height.div_ceil(f));
    let got = decoder.scale(want.0, want.1).map_err(fail)?;
    if got != want {
        return Err(JpegError::Decode(format!(
            "{}x{} at 1/{factor}: the decoder gave {}x{}",
            info.width, info.height, got.0, got.1
        )));
    }
    let pixels = decoder.decode().map_err(fail)?;
    let (w, h) = (got.0 as u32, got.1 as u32);
    let rgb = match info.pixel_format {
        jpeg_decoder::PixelFormat::RGB24 => pixels,
        jpeg_decoder::PixelFormat::L8 => pixels.iter().flat_map(|&l| [l, l, l]).collect(),
        other => {
            return Err(JpegError::Decode(format!(
                "{other:?} JPEG: only RGB (YCbCr) and greyscale frames are decoded"
            )));
        }
    };
    RgbImage::from_raw(w, h, rgb).ok_or_else(|| {
        JpegError::Decode(format!("{w}x{h} image: pixel buffer of the wrong length"))
    })
}

/// Encode 8-bit RGB as baseline JPEG at `quality` (1-100; the recorder
/// uses >= 90 for YUYV cameras), with the `image` crate's encoder.
pub fn encode_rgb(image: &RgbImage, quality: u8) -> Result<Vec<u8>, JpegError> {
    use image::ImageEncoder;
    let mut bytes = Vec::with_capacity(image.as_raw().len() / 8);
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality.clamp(1, 100))
        .write_image(
            image.as_raw(),
            image.width(),
            image.height(),
            image::ExtendedColorType::Rgb8,
        )
        .map_err(|e| JpegError::Encode(e.to_string()))?;
    Ok(bytes)
}

/// Convert a packed YUYV 4:2:2 buffer (V4L2 `YUYV`: Y0 U Y1 V per pixel
/// pair, `stride` bytes per row, `width` even) to RGB, with the BT.601
/// limited-range ("studio swing") matrix UVC cameras use.
pub fn yuyv_to_rgb(
    yuyv: &[u8],
    width: u32,
    height: u32,
    stride: usize,
) -> Result<RgbImage, JpegError> {
    let row = width as usize * 2;
    let stride = stride.max(row);
    let needed = if height == 0 {
        0
    } else {
        stride * (height as usize - 1) + row
    };
    if yuyv.len() < needed || width % 2 == 1 {
        return Err(JpegError::RawSize {
            found: yuyv.len(),
            needed,
            width,
            height,
            stride,
        });
    }
    let mut out = vec![0u8; width as usize * height as usize * 3];
    for (y, dst) in out.chunks_exact_mut(width as usize * 3).enumerate() {
        let src = &yuyv[y * stride..y * stride + row];
        for (s, d) in src.chunks_exact(4).zip(dst.chunks_exact_mut(6)) {
            let (u, v) = (s[1] as i32 - 128, s[3] as i32 - 128);
            // 16.16 fixed point: 1.164, 1.596, 0.392, 0.813, 2.017.
            let rv = 104_595 * v;
            let guv = -25_690 * u - 53_281 * v;
            let bu = 132_186 * u;
            for (k, &luma) in [s[0], s[2]].iter().enumerate() {
                let c = 76_284 * (luma as i32 - 16) + 32_768;
                let px = &mut d[3 * k..3 * k + 3];
                px[0] = ((c + rv) >> 16).clamp(0, 255) as u8;
                px[1] = ((c + guv) >> 16).clamp(0, 255) as u8;
                px[2] = ((c + bu) >> 16).clamp(0, 255) as u8;
            }
        }
    }
    Ok(RgbImage::from_raw(width, height, out).expect("buffer sized for the image"))
}

/// Number of codes of each length 1..16, then the symbols: the four tables
/// of T.81 Annex K.3 (K.3.1: DC luminance, DC chrominance; K.3.2: AC
/// luminance, AC chrominance), as (table class and id, bits, values).
const DC_LUMA_BITS: [u8; 16] = [0, 1, 5, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0];
const DC_CHROMA_BITS: [u8; 16] = [0, 3, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0];
const DC_VALUES: [u8; 12] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11];
const AC_LUMA_BITS: [u8; 16] = [0, 2, 1, 3, 3, 2, 4, 3, 5, 5, 4, 4, 0, 0, 1, 0x7D];
#[rustfmt::skip]
const AC_LUMA_VALUES: [u8; 162] = [
    0x01, 0x02, 0x03, 0x00, 0x04, 0x11, 0x05, 0x12, 0x21, 0x31, 0x41, 0x06, 0x13, 0x51, 0x61, 0x07,
    0x22, 0x71, 0x14, 0x32, 0x81, 0x91, 0xA1, 0x08, 0x23, 0x42, 0xB1, 0xC1, 0x15, 0x52, 0xD1, 0xF0,
    0x24, 0x33, 0x62, 0x72, 0x82, 0x09, 0x0A, 0x16, 0x17, 0x18, 0x19, 0x1A, 0x25, 0x26, 0x27, 0x28,
    0x29, 0x2A, 0x34, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3A, 0x43, 0x44, 0x45, 0x46, 0x47, 0x48, 0x49,
    0x4A, 0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5A, 0x63, 0x64, 0x65, 0x66, 0x67, 0x68, 0x69,
    0x6A, 0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7A, 0x83, 0x84, 0x85, 0x86, 0x87, 0x88, 0x89,
    0x8A, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99, 0x9A, 0xA2, 0xA3, 0xA4, 0xA5, 0xA6, 0xA7,
    0xA8, 0xA9, 0xAA, 0xB2, 0xB3, 0xB4, 0xB5, 0xB6, 0xB7, 0xB8, 0xB9, 0xBA, 0xC2, 0xC3, 0xC4, 0xC5,
    0xC6, 0xC7, 0xC8, 0xC9, 0xCA, 0xD2, 0xD3, 0xD4, 0xD5, 0xD6, 0xD7, 0xD8, 0xD9, 0xDA, 0xE1, 0xE2,
    0xE3, 0xE4, 0xE5, 0xE6, 0xE7, 0xE8, 0xE9, 0xEA, 0xF1, 0xF2, 0xF3, 0xF4, 0xF5, 0xF6, 0xF7, 0xF8,
    0xF9, 0xFA,
];
const AC_CHROMA_BITS: [u8; 16] = [0, 2, 1, 2, 4, 4, 3, 4, 7, 5, 4, 4, 0, 1, 2, 0x77];
#[rustfmt::skip]
const AC_CHROMA_VALUES: [u8; 162] = [
    0x00, 0x01, 0x02, 0x03, 0x11, 0x04, 0x05, 0x21, 0x31, 0x06, 0x12, 0x41, 0x51, 0x07, 0x61, 0x71,
    0x13, 0x22, 0x32, 0x81, 0x08, 0x14, 0x42, 0x91, 0xA1, 0xB1, 0xC1, 0x09, 0x23, 0x33, 0x52, 0xF0,
    0x15, 0x62, 0x72, 0xD1, 0x0A, 0x16, 0x24, 0x34, 0xE1, 0x25, 0xF1, 0x17, 0x18, 0x19, 0x1A, 0x26,
    0x27, 0x28, 0x29, 0x2A, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3A, 0x43, 0x44, 0x45, 0x46, 0x47, 0x48,
    0x49, 0x4A, 0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5A, 0x63, 0x64, 0x65, 0x66, 0x67, 0x68,
    0x69, 0x6A, 0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7A, 0x82, 0x83, 0x84, 0x85, 0x86, 0x87,
    0x88, 0x89, 0x8A, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99, 0x9A, 0xA2, 0xA3, 0xA4, 0xA5,
    0xA6, 0xA7, 0xA8, 0xA9, 0xAA, 0xB2, 0xB3, 0xB4, 0xB5, 0xB6, 0xB7, 0xB8, 0xB9, 0xBA, 0xC2, 0xC3,
    0xC4, 0xC5, 0xC6, 0xC7, 0xC8, 0xC9, 0xCA, 0xD2, 0xD3, 0xD4, 0xD5, 0xD6, 0xD7, 0xD8, 0xD9, 0xDA,
    0xE2, 0xE3, 0xE4, 0xE5, 0xE6, 0xE7, 0xE8, 0xE9, 0xEA, 0xF2, 0xF3, 0xF4, 0xF5, 0xF6, 0xF7, 0xF8,
    0xF9, 0xFA,
];

/// The DHT segment (marker FF C4 included) defining the four standard
/// tables: DC 0 and 1, AC 0 and 1 (luminance, chrominance), as MJPEG
/// assumes (T.81 Annex K.3).
pub static STANDARD_DHT: LazyLock<Vec<u8>> = LazyLock::new(|| {
    let tables: [(u8, &[u8; 16], &[u8]); 4] = [
        (0x00, &DC_LUMA_BITS, &DC_VALUES),
        (0x01, &DC_CHROMA_BITS, &DC_VALUES),
        (0x10, &AC_LUMA_BITS, &AC_LUMA_VALUES),
        (0x11, &AC_CHROMA_BITS, &AC_CHROMA_VALUES),
    ];
    let body: usize = tables.iter().map(|(_, _, v)| 17 + v.len()).sum();
    let mut seg = vec![0xFF, DHT];
    seg.extend_from_slice(&((body + 2) as u16).to_be_bytes());
    for (class_id, bits, values) in tables {
        debug_assert_eq!(
            bits.iter().map(|&b| b as usize).sum::<usize>(),
            values.len()
        );
        seg.push(class_id);
        seg.extend_from_slice(bits);
        seg.extend_from_slice(values);
    }
    seg
});

#[cfg(test)]
mod tests {
    use super::*;

    /// A test picture with edges and smooth gradients in every channel.
    fn picture(w: u32, h: u32) -> RgbImage {
        RgbImage::from_fn(w, h, |x, y| {
            let r = (x * 255 / w.max(1)) as u8;
            let g = (y * 255 / h.max(1)) as u8;
            let b = if (x / 8 + y / 8) % 2 == 0 { 40 } else { 220 };
            image::Rgb([r, g, b])
        })
    }

    /// `jpeg` without its DHT segments, as a UVC camera sends it.
    fn strip_dht(jpeg: &[u8]) -> Vec<u8> {
        let sos = header(jpeg).unwrap().sos;
        let mut out = jpeg[..2].to_vec();
        let mut pos = 2;
        while pos < sos {
            let len = u16::from_be_bytes([jpeg[pos + 2], jpeg[pos + 3]]) as usize;
            if jpeg[pos + 1] != DHT {
                out.extend_from_slice(&jpeg[pos..pos + 2 + len]);
            }
            pos += 2 + len;
        }
        out.extend_from_slice(&jpeg[sos..]);
        out
    }

    fn decode_with_image(jpeg: &[u8]) -> image::ImageResult<RgbImage> {
        image::load_from_memory_with_format(jpeg, image::ImageFormat::Jpeg).map(|i| i.to_rgb8())
    }

    #[test]
    fn the_standard_tables_make_a_dht_stripped_frame_decodable_again_with_identical_pixels() {
        let original = encode_rgb(&picture(64, 48), 90).unwrap();
        let pixels = decode_with_image(&original).unwrap();
        let stripped = strip_dht(&original);
        assert!(!has_huffman_tables(&stripped).unwrap());
        assert!(
            decode_with_image(&stripped).is_err(),
            "without DHT the image crate cannot decode it"
        );
        let fixed = with_huffman_tables(&stripped).unwrap();
        assert!(matches!(fixed, Cow::Owned(_)));
        assert!(has_huffman_tables(&fixed).unwrap());
        let again = decode_with_image(&fixed).unwrap();
        assert_eq!(again.dimensions(), pixels.dimensions());
        assert!(
            again.as_raw() == pixels.as_raw(),
            "byte-identical pixels to the original"
        );
    }

    #[test]
    fn a_frame_with_its_own_tables_is_left_unchanged() {
        let jpeg = encode_rgb(&picture(32, 16), 95).unwrap();
        assert!(has_huffman_tables(&jpeg).unwrap());
        assert!(matches!(
            with_huffman_tables(&jpeg).unwrap(),
            Cow::Borrowed(_)
        ));
        assert_eq!(dimensions(&jpeg).unwrap(), (32, 16));
    }

    #[test]
    fn the_standard_dht_segment_has_the_length_annex_k_gives() {
        // 2 (length) + 2 x (1 + 16 + 12) + 2 x (1 + 16 + 162) = 418 = 0x1A2.
        assert_eq!(STANDARD_DHT.len(), 420);
        assert_eq!(&STANDARD_DHT[..4], &[0xFF, 0xC4, 0x01, 0xA2]);
    }

    #[test]
    fn zune_decoding_gives_the_image_crates_pixels() {
        let jpeg = encode_rgb(&picture(40, 30), 90).unwrap();
        let ours = decode_rgb(&jpeg).unwrap();
        assert_eq!(ours.as_raw(), decode_with_image(&jpeg).unwrap().as_raw());
    }

    #[test]
    fn quality_90_stays_close_to_the_original() {
        let original = picture(64, 48);
        let back = decode_rgb(&encode_rgb(&original, 90).unwrap()).unwrap();
        let err: f64 = original
            .as_raw()
            .iter()
            .zip(back.as_raw())
            .map(|(&a, &b)| (a as f64 - b as f64).abs())
            .sum::<f64>()
            / original.as_raw().len() as f64;
        assert!(err < 6.0, "mean absolute error {err:.2} levels");
    }

    #[test]
    fn malformed_data_is_an_error_not_a_panic() {
        assert_eq!(has_huffman_tables(b"PNG"), Err(JpegError::NotJpeg));
        assert!(matches!(
            has_huffman_tables(&[0xFF, 0xD8, 0xFF, 0xE0, 0x00]),
            Err(JpegError::Malformed { .. })
        ));
        assert!(matches!(
            has_huffman_tables(&[0xFF, 0xD8, 0xFF, 0xE0, 0x00, 0x40, 1, 2]),
            Err(JpegError::Malformed { .. })
        ));
        assert!(matches!(
            has_huffman_tables(&[0xFF, 0xD8, 0xFF, 0xD9]),
            Err(JpegError::Malformed { .. })
        ));
        let jpeg = encode_rgb(&picture(16, 16), 90).unwrap();
        // Truncated frames (a USB transfer cut short) never panic.
        for cut in [3, 10, 40, jpeg.len() / 2] {
            let _ = has_huffman_tables(&jpeg[..cut]);
            let _ = decode_rgb(&jpeg[..cut]);
        }
        assert!(decode_rgb(&jpeg[..10]).is_err());
    }

    #[test]
    fn yuyv_grey_white_and_primaries_convert_as_bt601_says() {
        // Two pixel pairs per row: black/white (Y 16, 235, neutral chroma)
        // and saturated red (Y 81, U 90, V 240).
        let row = [16, 128, 235, 128, 81, 90, 81, 240];
        let rgb = yuyv_to_rgb(&row, 4, 1, 8).unwrap();
        assert_eq!(rgb.get_pixel(0, 0).0, [0, 0, 0]);
        assert_eq!(rgb.get_pixel(1, 0).0, [255, 255, 255]);
        let red = rgb.get_pixel(2, 0).0;
        assert!(red[0] >= 250 && red[1] <= 5 && red[2] <= 5, "red {red:?}");
        // A padded stride is skipped; a short buffer is an error.
        let padded = [row.as_slice(), &[0; 4], &row].concat();
        assert_eq!(
            yuyv_to_rgb(&padded, 4, 2, 12).unwrap().get_pixel(1, 1).0,
            [255; 3]
        );
        assert!(matches!(
            yuyv_to_rgb(&row[..6], 4, 1, 8),
            Err(JpegError::RawSize { needed: 8, .. })
        ));
    }
}
