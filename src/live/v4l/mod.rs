//! The V4L2 live source: one [`CameraStream`](crate::live::CameraStream)
//! per rig camera, read by its own capture thread (DESIGN.md, data flow).
//!
//! The device code (`device`, behind the cargo feature `v4l`, with the
//! `v4l` crate, which gives each buffer's kernel timestamp and sequence
//! number) opens a camera, negotiates its mode, sets its controls and
//! streams through mmap buffers, all queued at start. What it computes is
//! here, outside the feature, so the default build tests it:
//!
//! - [`format`]: pixel formats and mode negotiation;
//! - [`usb`]: the USB bandwidth check before streaming (ENOSPC);
//! - [`sequence`]: continuous sequence numbers, a gap a counted drop;
//! - [`controls`]: V4L2 controls by name or ID;
//! - [`frame_from_buffer`]: a driver buffer to a [`CameraFrame`] (MJPEG:
//!   Huffman tables inserted, kept for recording, decoded; YUYV: converted).

pub mod controls;
pub mod format;
pub mod sequence;
pub mod usb;

#[cfg(feature = "v4l")]
pub mod device;

use crate::live::jpeg::{self, JpegError};
use crate::live::rig::RigCamera;
use crate::source::CameraFrame;
use format::PixelFormat;
use std::sync::Arc;
use usb::{CameraPlacement, UsbModel};

/// Turn one filled driver buffer (`bytes`: its `bytesused` bytes) of a
/// `width` x `height` stream into a frame: an MJPEG frame gets the standard
/// Huffman tables where it lacks them, is kept as the recorded payload and
/// left encoded, its size read from its header (the worker that processes
/// it decodes it, [`CameraFrame::from_jpeg`]); a YUYV frame (`stride` bytes
/// per row) is converted to RGB and left for the recorder to encode. The
/// caller checks the size.
pub fn frame_from_buffer(
    format: PixelFormat,
    width: u32,
    height: u32,
    stride: usize,
    bytes: &[u8],
    timestamp_ns: u64,
    sequence: u64,
) -> Result<CameraFrame, JpegError> {
    match format {
        PixelFormat::Mjpeg => {
            let with_tables = jpeg::with_huffman_tables(bytes)?;
            let payload: Arc<[u8]> = Arc::from(with_tables.into_owned());
            CameraFrame::from_jpeg(payload, 1, 0, timestamp_ns, Some(sequence))
        }
        PixelFormat::Yuyv => {
            let image = jpeg::yuyv_to_rgb(bytes, width, height, stride)?;
            Ok(CameraFrame::new(
                Arc::new(image),
                0,
                timestamp_ns,
                Some(sequence),
            ))
        }
    }
}

/// Place every camera on its USB bus from sysfs (without opening it) and
/// estimate its stream rate; a camera whose device is absent is placed by
/// its `/dev/v4l/by-path/` name, or has no bus.
pub fn placements(
    cameras: &[RigCamera],
    model: &UsbModel,
) -> Vec<(CameraPlacement, Option<String>)> {
    cameras
        .iter()
        .map(|c| {
            let (bus, speed, note) = match usb::locate(&c.device) {
                Ok((bus, speed)) => (Some(bus), speed, None),
                // Not plugged in: a by-path name still tells the controller.
                Err(e) => (usb::bus_of_by_path_name(&c.device), None, Some(e)),
            };
            (
                CameraPlacement {
                    name: c.name.clone(),
                    bus,
                    speed_mbps: speed,
                    mbps: model.camera_mbps(c.pixel_format, c.width, c.height, c.fps),
                },
                note,
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::RgbImage;

    #[test]
    fn an_mjpeg_buffer_without_tables_becomes_a_recordable_frame_decoded_later() {
        let picture =
            RgbImage::from_fn(32, 24, |x, y| image::Rgb([x as u8 * 8, y as u8 * 10, 128]));
        let encoded = jpeg::encode_rgb(&picture, 90).unwrap();
        // Drop the encoder's DHT segments, as a UVC camera sends frames.
        let stripped = strip_dht_segments(&encoded);
        assert!(!jpeg::has_huffman_tables(&stripped).unwrap());
        let f = frame_from_buffer(PixelFormat::Mjpeg, 32, 24, 0, &stripped, 5, 7).unwrap();
        assert_eq!(f.image.dimensions(), (32, 24));
        assert_eq!((f.timestamp_ns, f.sequence), (5, Some(7)));
        let payload = f.jpeg.clone().expect("kept for the recorder");
        assert!(jpeg::has_huffman_tables(&payload).unwrap());
        assert!(
            f.image.decoded().is_none(),
            "decoded by the worker, not here"
        );
        assert_eq!(*f.pixels().unwrap(), jpeg::decode_rgb(&encoded).unwrap());
    }

    #[test]
    fn a_yuyv_buffer_is_converted_and_left_for_the_recorder_to_encode() {
        let grey = [128u8, 128, 128, 128].repeat(4 * 2 / 2);
        let f = frame_from_buffer(PixelFormat::Yuyv, 4, 2, 8, &grey, 1, 2).unwrap();
        assert!(f.jpeg.is_none());
        assert_eq!(f.image.dimensions(), (4, 2));
        assert!(frame_from_buffer(PixelFormat::Yuyv, 4, 3, 8, &grey, 1, 2).is_err());
        assert!(frame_from_buffer(PixelFormat::Mjpeg, 4, 2, 8, &grey, 1, 2).is_err());
    }

    fn strip_dht_segments(jpeg: &[u8]) -> Vec<u8> {
        let mut out = jpeg[..2].to_vec();
        let mut pos = 2;
        loop {
            let marker = jpeg[pos + 1];
            if marker == 0xDA {
                out.extend_from_slice(&jpeg[pos..]);
                return out;
            }
            let len = u16::from_be_bytes([jpeg[pos + 2], jpeg[pos + 3]]) as usize;
            if marker != 0xC4 {
                out.extend_from_slice(&jpeg[pos..pos + 2 + len]);
            }
            pos += 2 + len;
        }
    }
}
