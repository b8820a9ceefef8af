//! A V4L2 camera as a [`CameraStream`] (feature `v4l`): opened with the
//! rig camera's mode and controls, streamed through mmap buffers (all
//! queued at start, by the `v4l` crate's first dequeue), each frame with
//! its kernel timestamp (CLOCK_MONOTONIC, made relative to the rig's clock
//! origin) and its sequence number made continuous ([`SequenceTracker`]).
//!
//! A camera that stops delivering (no frame within the rig's timeout,
//! ENODEV when unplugged, any other read error) is closed and reported as
//! a frame error, and is then [`is_down`](CameraStream::is_down): its
//! capture thread calls [`reconnect`](CameraStream::reconnect), one
//! attempt to open it again, with backoff (0.25 s doubling to 2 s, the
//! service's `Backoff`) while the other cameras go on; when it is back its
//! sequence continues after the frames it missed.

use super::controls::{self, ControlSetting};
use super::format::{self, Interval, Mode, PixelFormat, Request};
use super::frame_from_buffer;
use super::sequence::{SequenceTracker, frames_in};
use super::usb::{BusLoad, enospc_message};
use crate::live::CameraStream;
use crate::live::rig::RigCamera;
use crate::source::{CameraFrame, SourceError};
use std::io;
use std::time::{Duration, Instant};
use v4l::buffer::Type;
use v4l::io::mmap::Stream;
use v4l::io::traits::CaptureStream;
use v4l::video::Capture;
use v4l::{Device, FourCC, Fraction};

/// ENOSPC: the USB bus cannot reserve the stream's bandwidth.
const ENOSPC: i32 = 28;
/// ENODEV: the device is gone (unplugged).
const ENODEV: i32 = 19;

/// Now on CLOCK_MONOTONIC (the clock of V4L2 buffer timestamps), ns.
pub fn monotonic_now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC exists on
    // every Linux, so the call only writes `ts`.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// How a camera is opened (from the rig config).
#[derive(Debug, Clone)]
pub struct V4lSettings {
    /// The camera.
    pub camera: RigCamera,
    /// mmap buffers queued at start.
    pub buffers: u32,
    /// Longest wait for a frame before the camera is reopened.
    pub timeout: Duration,
    /// CLOCK_MONOTONIC time, ns, that is 0 on the session clock (the same
    /// for every camera of the rig).
    pub clock_origin_ns: u64,
    /// The estimated load of the camera's USB bus, for the ENOSPC message.
    pub bus: Option<BusLoad>,
}

/// An open, negotiated camera.
struct Open {
    // Declared before `device`: dropped (streaming stopped) first.
    stream: Stream<'static>,
    _device: Device,
    format: PixelFormat,
    width: u32,
    height: u32,
    stride: usize,
}

/// A V4L2 camera.
pub struct V4lStream {
    settings: V4lSettings,
    open: Option<Open>,
    sequence: SequenceTracker,
    /// When the camera went away, and the reopen attempts since.
    down: Option<(Instant, u32)>,
}

impl V4lStream {
    /// Open the camera: its mode negotiated and checked, its controls set
    /// (a control it lacks is a warning naming camera and control). The
    /// stream starts on the first read.
    pub fn open(settings: V4lSettings) -> Result<Self, String> {
        let open = open_device(&settings)?;
        Ok(Self {
            settings,
            open: Some(open),
            sequence: SequenceTracker::new(),
            down: None,
        })
    }

    fn camera_name(&self) -> &str {
        &self.settings.camera.name
    }

    fn error(&self, message: String) -> SourceError {
        SourceError::Frame {
            camera: self.settings.camera.name.clone(),
            frame: 0,
            message,
        }
    }

    /// Close the camera after a failure; the next reads reopen it.
    fn went_away(&mut self, why: &str) -> SourceError {
        if let Some(open) = self.open.take() {
            // The v4l crate's stream panics in drop when VIDIOC_STREAMOFF
            // fails with anything but ENODEV: contain it.
            let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| drop(open)));
        }
        self.down = Some((Instant::now(), 0));
        let message = format!(
            "{} ({}): {why}; closed, reopening with backoff while the session goes on",
            self.camera_name(),
            self.settings.camera.device.display()
        );
        tracing::error!("camera {message}");
        self.error(message)
    }

    /// One attempt to reopen a camera that went away (the capture thread
    /// waits between attempts).
    fn reopen(&mut self) -> Result<(), SourceError> {
        let Some((since, attempts)) = self.down else {
            return Ok(());
        };
        match open_device(&self.settings) {
            Ok(open) => {
                let away = since.elapsed().as_secs_f64();
                self.sequence
                    .reopened(frames_in(away, self.settings.camera.fps));
                self.open = Some(open);
                self.down = None;
                tracing::info!(
                    "camera {}: reopened after {away:.1} s; frames missed meanwhile count as drops",
                    self.camera_name()
                );
                Ok(())
            }
            Err(e) => {
                self.down = Some((since, attempts + 1));
                Err(self.error(format!(
                    "reopening {} (attempt {}): {e}",
                    self.settings.camera.device.display(),
                    attempts + 1
                )))
            }
        }
    }
}

impl CameraStream for V4lStream {
    fn name(&self) -> &str {
        &self.settings.camera.name
    }

    fn is_down(&self) -> bool {
        self.open.is_none()
    }

    fn reconnect(&mut self) -> Result<(), SourceError> {
        self.reopen()
    }

    fn next_frame(&mut self) -> Result<Option<CameraFrame>, SourceError> {
        let origin = self.settings.clock_origin_ns;
        let Some(open) = self.open.as_mut() else {
            return Err(self.error("closed after a failure; reconnecting".into()));
        };
        let (format, width, height, stride) = (open.format, open.width, open.height, open.stride);
        let read = match open.stream.next() {
            Ok((buf, meta)) => {
                let used = (meta.bytesused as usize).min(buf.len());
                let ts = meta.timestamp;
                let kernel_ns = ts.sec as u64 * 1_000_000_000 + ts.usec as u64 * 1_000;
                Ok((
                    frame_from_buffer(
                        format,
                        width,
                        height,
                        stride,
                        &buf[..used],
                        kernel_ns.saturating_sub(origin),
                        0,
                    ),
                    meta.sequence,
                ))
            }
            Err(e) => Err(e),
        };
        match read {
            Ok((frame, raw_sequence)) => {
                let sequence = self.sequence.next(raw_sequence);
                match frame {
                    Ok(mut f) => {
                        f.sequence = Some(sequence);
                        Ok(Some(f))
                    }
                    // A corrupt frame (a USB transfer cut short): one bad
                    // frame, the stream goes on.
                    Err(e) => Err(self.error(format!("sequence {sequence}: {e}"))),
                }
            }
            Err(e) => {
                let why = describe_read_error(
                    &e,
                    self.settings.timeout,
                    self.settings.bus.as_ref(),
                    self.camera_name(),
                );
                Err(self.went_away(&why))
            }
        }
    }
}

fn describe_read_error(
    e: &io::Error,
    timeout: Duration,
    bus: Option<&BusLoad>,
    name: &str,
) -> String {
    match e.raw_os_error() {
        Some(ENOSPC) => enospc_message(name, bus),
        Some(ENODEV) => "the device is gone (ENODEV: unplugged?)".into(),
        _ if e.kind() == io::ErrorKind::TimedOut => {
            format!("no frame for {:.1} s (timeout)", timeout.as_secs_f64())
        }
        _ => format!("read failed: {e}"),
    }
}

/// The modes the camera offers in our formats (discrete sizes only; a
/// stepwise range leaves negotiation to the driver's answer).
fn offered_modes(device: &Device) -> io::Result<Vec<Mode>> {
    let mut modes = Vec::new();
    for desc in device.enum_formats()? {
        let Some(format) = PixelFormat::from_fourcc(desc.fourcc.repr) else {
            continue;
        };
        for size in device.enum_framesizes(desc.fourcc)? {
            let v4l::framesize::FrameSizeEnum::Discrete(d) = size.size else {
                continue;
            };
            let intervals = device
                .enum_frameintervals(desc.fourcc, d.width, d.height)
                .unwrap_or_default()
                .into_iter()
                .filter_map(|i| match i.interval {
                    v4l::frameinterval::FrameIntervalEnum::Discrete(f) => Some(Interval {
                        numerator: f.numerator,
                        denominator: f.denominator,
                    }),
                    v4l::frameinterval::FrameIntervalEnum::Stepwise(_) => None,
                })
                .collect();
            modes.push(Mode {
                format,
                width: d.width,
                height: d.height,
                intervals,
            });
        }
    }
    Ok(modes)
}

fn open_device(settings: &V4lSettings) -> Result<Open, String> {
    let cam = &settings.camera;
    let dev_path = cam.device.display().to_string();
    let ctx = |what: &str, e: io::Error| format!("{dev_path}: {what}: {e}");
    let device = Device::with_path(&cam.device).map_err(|e| ctx("cannot open", e))?;
    let caps = device.query_caps().map_err(|e| ctx("VIDIOC_QUERYCAP", e))?;
    let needed = v4l::capability::Flags::VIDEO_CAPTURE | v4l::capability::Flags::STREAMING;
    if !caps.capabilities.contains(needed) {
        return Err(format!(
            "{dev_path} ({}): not a streaming video capture device (a metadata node? use the camera's first /dev/video node)",
            caps.card
        ));
    }
    let request = Request {
        format: cam.pixel_format,
        width: cam.width,
        height: cam.height,
        fps: cam.fps,
    };
    let interval = match offered_modes(&device) {
        Ok(modes) if !modes.is_empty() => format::negotiate(&request, &modes)
            .map_err(|e| format!("{dev_path} ({}): {e}", caps.card))?,
        _ => Interval::of_fps(cam.fps),
    };
    let fourcc = FourCC::new(&cam.pixel_format.fourcc());
    let asked = v4l::Format::new(cam.width, cam.height, fourcc);
    let got = device
        .set_format(&asked)
        .map_err(|e| ctx("VIDIOC_S_FMT", e))?;
    let params = device
        .set_params(&v4l::video::capture::Parameters::new(Fraction::new(
            interval.numerator,
            interval.denominator,
        )))
        .map_err(|e| ctx("VIDIOC_S_PARM", e))?;
    format::check_negotiated(
        &request,
        PixelFormat::from_fourcc(got.fourcc.repr),
        got.width,
        got.height,
        Interval {
            numerator: params.interval.numerator,
            denominator: params.interval.denominator,
        },
    )
    .map_err(|e| format!("{dev_path} ({}): {e}", caps.card))?;
    set_controls(&device, cam);
    let mut stream = Stream::with_buffers(&device, Type::VideoCapture, settings.buffers)
        .map_err(|e| ctx("VIDIOC_REQBUFS / mmap", e))?;
    stream.set_timeout(settings.timeout);
    tracing::info!(
        "camera {}: {dev_path} ({}) {request}, {} buffers",
        cam.name,
        caps.card,
        settings.buffers
    );
    Ok(Open {
        stream,
        _device: device,
        format: cam.pixel_format,
        width: got.width,
        height: got.height,
        stride: got.stride as usize,
    })
}

/// Set the camera's controls in order; a control it lacks, or refuses, is
/// a warning naming camera and control.
fn set_controls(device: &Device, cam: &RigCamera) {
    let plan: Vec<ControlSetting> = controls::plan(cam);
    if plan.is_empty() {
        return;
    }
    let available: Vec<(u32, String)> = match device.query_controls() {
        Ok(list) => list.into_iter().map(|d| (d.id, d.name)).collect(),
        Err(e) => {
            tracing::warn!(
                "camera {}: cannot list its controls ({e}); exposure, white balance and gain left as they are",
                cam.name
            );
            return;
        }
    };
    for setting in &plan {
        let Some(id) = controls::resolve(&setting.control, &available) else {
            if !setting.optional {
                tracing::warn!("{}", controls::missing_warning(&cam.name, setting));
            }
            continue;
        };
        let control = v4l::control::Control {
            id,
            value: v4l::control::Value::Integer(setting.value),
        };
        if let Err(e) = device.set_control(control) {
            tracing::warn!(
                "camera {}: control `{}` = {} refused: {e}",
                cam.name,
                setting.label,
                setting.value
            );
        }
    }
}
