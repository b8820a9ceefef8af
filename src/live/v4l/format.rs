//! Pixel formats and format negotiation: what a rig camera asks for
//! (resolution, frame rate, MJPEG or YUYV), what the driver offers
//! (VIDIOC_ENUM_FRAMESIZES / VIDIOC_ENUM_FRAMEINTERVALS) and what it set
//! (VIDIOC_S_FMT / VIDIOC_S_PARM answer with what they actually did: a
//! driver silently falls back to the nearest mode it has).

use serde::{Deserialize, Serialize};
use std::fmt;

/// The pixel formats a rig camera may stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum PixelFormat {
    /// Motion JPEG (V4L2 `MJPG`): each frame a JPEG, often without Huffman
    /// tables; recorded as it arrives, decoded for segmentation.
    #[serde(rename = "MJPEG")]
    Mjpeg,
    /// Packed YUV 4:2:2 (V4L2 `YUYV`), 2 bytes per pixel, uncompressed.
    #[serde(rename = "YUYV")]
    Yuyv,
}

impl PixelFormat {
    /// The V4L2 four-character code.
    pub fn fourcc(self) -> [u8; 4] {
        match self {
            Self::Mjpeg => *b"MJPG",
            Self::Yuyv => *b"YUYV",
        }
    }

    /// The format of a V4L2 four-character code, if it is one of ours.
    pub fn from_fourcc(code: [u8; 4]) -> Option<Self> {
        match &code {
            b"MJPG" | b"JPEG" => Some(Self::Mjpeg),
            b"YUYV" | b"YUY2" => Some(Self::Yuyv),
            _ => None,
        }
    }
}

impl fmt::Display for PixelFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Mjpeg => "MJPEG",
            Self::Yuyv => "YUYV",
        })
    }
}

/// A frame interval, seconds per frame as a fraction (V4L2 `v4l2_fract`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Interval {
    /// Numerator.
    pub numerator: u32,
    /// Denominator.
    pub denominator: u32,
}

impl Interval {
    /// Frames per second of this interval (0 when degenerate).
    pub fn fps(self) -> f64 {
        if self.numerator == 0 {
            0.0
        } else {
            self.denominator as f64 / self.numerator as f64
        }
    }

    /// The interval of `fps` frames per second, exact for integer rates
    /// and for the NTSC rates (29.97 = 30000/1001).
    pub fn of_fps(fps: f64) -> Self {
        if (fps - fps.round()).abs() < 1e-6 {
            return Self {
                numerator: 1,
                denominator: fps.round().max(1.0) as u32,
            };
        }
        let ntsc = fps * 1001.0 / 1000.0;
        if (ntsc - ntsc.round()).abs() < 1e-3 {
            return Self {
                numerator: 1001,
                denominator: ntsc.round() as u32 * 1000,
            };
        }
        Self {
            numerator: 1000,
            denominator: (fps * 1000.0).round() as u32,
        }
    }
}

/// One mode a camera offers: a pixel format at a size, with its rates.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// Pixel format.
    pub format: PixelFormat,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// The discrete frame intervals offered at this size (empty when the
    /// driver gave none, or a continuous range).
    pub intervals: Vec<Interval>,
}

/// What a rig camera asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Request {
    /// Pixel format.
    pub format: PixelFormat,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Frames per second.
    pub fps: f64,
}

impl fmt::Display for Request {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} {}x{} at {} fps",
            self.format, self.width, self.height, self.fps
        )
    }
}

/// Relative frame-rate difference tolerated between asked and obtained.
const FPS_TOLERANCE: f64 = 0.01;

/// Choose the interval to ask for: among the `modes` the camera offers,
/// the one of the requested format and size, and its interval nearest to
/// the requested rate (the exact rate when the modes give no list). `Err`
/// says what the camera offers instead.
pub fn negotiate(request: &Request, modes: &[Mode]) -> Result<Interval, String> {
    let same_format: Vec<&Mode> = modes
        .iter()
        .filter(|m| m.format == request.format)
        .collect();
    if same_format.is_empty() {
        let offered: Vec<String> = dedup(modes.iter().map(|m| m.format.to_string()));
        return Err(format!(
            "{} is not offered (the camera offers {})",
            request.format,
            if offered.is_empty() {
                "neither MJPEG nor YUYV".into()
            } else {
                offered.join(", ")
            }
        ));
    }
    let Some(mode) = same_format
        .iter()
        .find(|m| (m.width, m.height) == (request.width, request.height))
    else {
        let sizes = dedup(
            same_format
                .iter()
                .map(|m| format!("{}x{}", m.width, m.height)),
        );
        return Err(format!(
            "{} {}x{} is not offered (its {} sizes: {})",
            request.format,
            request.width,
            request.height,
            request.format,
            sizes.join(", ")
        ));
    };
    let Some(best) = mode.intervals.iter().copied().min_by(|a, b| {
        (a.fps() - request.fps)
            .abs()
            .total_cmp(&(b.fps() - request.fps).abs())
    }) else {
        return Ok(Interval::of_fps(request.fps));
    };
    if ((best.fps() - request.fps) / request.fps).abs() > FPS_TOLERANCE {
        let rates = dedup(mode.intervals.iter().map(|i| {
            format!("{:.4}", i.fps())
                .trim_end_matches('0')
                .trim_end_matches('.')
                .to_string()
        }));
        return Err(format!(
            "{request} is not offered (at {}x{} {}: {} fps)",
            request.width,
            request.height,
            request.format,
            rates.join(", ")
        ));
    }
    Ok(best)
}

/// Check what the driver set against what was asked: the same format and
/// size, and a rate within 1 %. `Err` names both.
pub fn check_negotiated(
    request: &Request,
    format: Option<PixelFormat>,
    width: u32,
    height: u32,
    interval: Interval,
) -> Result<(), String> {
    let got_fps = interval.fps();
    let format_ok = format == Some(request.format);
    let size_ok = (width, height) == (request.width, request.height);
    let fps_ok = ((got_fps - request.fps) / request.fps).abs() <= FPS_TOLERANCE;
    if format_ok && size_ok && fps_ok {
        return Ok(());
    }
    Err(format!(
        "asked {request}, the driver set {} {width}x{height} at {got_fps:.2} fps",
        format.map_or("another format".to_string(), |f| f.to_string())
    ))
}

fn dedup(items: impl Iterator<Item = String>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for i in items {
        if !out.contains(&i) {
            out.push(i);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn iv(d: u32) -> Interval {
        Interval {
            numerator: 1,
            denominator: d,
        }
    }

    fn modes() -> Vec<Mode> {
        vec![
            Mode {
                format: PixelFormat::Mjpeg,
                width: 640,
                height: 480,
                intervals: vec![iv(30), iv(15)],
            },
            Mode {
                format: PixelFormat::Mjpeg,
                width: 1280,
                height: 720,
                intervals: vec![iv(30)],
            },
            Mode {
                format: PixelFormat::Yuyv,
                width: 640,
                height: 480,
                intervals: vec![iv(30), iv(5)],
            },
        ]
    }

    fn req(format: PixelFormat, width: u32, height: u32, fps: f64) -> Request {
        Request {
            format,
            width,
            height,
            fps,
        }
    }

    #[test]
    fn the_offered_interval_nearest_the_asked_rate_is_chosen() {
        let got = negotiate(&req(PixelFormat::Mjpeg, 640, 480, 15.0), &modes()).unwrap();
        assert_eq!(got, iv(15));
        let got = negotiate(&req(PixelFormat::Yuyv, 640, 480, 30.0), &modes()).unwrap();
        assert_eq!(got, iv(30));
    }

    #[test]
    fn a_size_or_rate_the_camera_lacks_is_refused_with_what_it_offers() {
        let e = negotiate(&req(PixelFormat::Yuyv, 1280, 720, 30.0), &modes()).unwrap_err();
        assert!(e.contains("1280x720") && e.contains("640x480"), "{e}");
        let e = negotiate(&req(PixelFormat::Mjpeg, 1280, 720, 60.0), &modes()).unwrap_err();
        assert!(e.contains("60 fps") && e.contains(": 30 fps"), "{e}");
        let only_yuyv: Vec<Mode> = modes()
            .into_iter()
            .filter(|m| m.format == PixelFormat::Yuyv)
            .collect();
        let e = negotiate(&req(PixelFormat::Mjpeg, 640, 480, 30.0), &only_yuyv).unwrap_err();
        assert!(e.contains("offers YUYV"), "{e}");
    }

    #[test]
    fn ntsc_and_integer_rates_have_exact_intervals() {
        assert_eq!(Interval::of_fps(30.0), iv(30));
        let ntsc = Interval::of_fps(29.97);
        assert_eq!((ntsc.numerator, ntsc.denominator), (1001, 30000));
        assert!((ntsc.fps() - 29.97).abs() < 1e-3);
        assert_eq!(
            Interval {
                numerator: 0,
                denominator: 1
            }
            .fps(),
            0.0
        );
    }

    #[test]
    fn a_driver_that_fell_back_to_another_mode_is_caught() {
        let r = req(PixelFormat::Mjpeg, 640, 480, 30.0);
        assert!(check_negotiated(&r, Some(PixelFormat::Mjpeg), 640, 480, iv(30)).is_ok());
        let e = check_negotiated(&r, Some(PixelFormat::Mjpeg), 320, 240, iv(30)).unwrap_err();
        assert!(e.contains("320x240"), "{e}");
        let e = check_negotiated(&r, Some(PixelFormat::Mjpeg), 640, 480, iv(15)).unwrap_err();
        assert!(e.contains("15.00 fps"), "{e}");
        assert!(check_negotiated(&r, None, 640, 480, iv(30)).is_err());
    }

    #[test]
    fn fourcc_codes_round_trip() {
        for f in [PixelFormat::Mjpeg, PixelFormat::Yuyv] {
            assert_eq!(PixelFormat::from_fourcc(f.fourcc()), Some(f));
        }
        assert_eq!(PixelFormat::from_fourcc(*b"RGB3"), None);
    }
}
