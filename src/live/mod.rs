//! The live capture service (`vocap capture`): the same per-frame stages as
//! `vocap process`, fed by per-camera capture threads through sync and a
//! bounded ring buffer (DESIGN.md, data flow), with crash-safe recording
//! and an HTTP status API.
//!
//! - [`stream`]: what a capture thread reads, one [`CameraStream`] per
//!   camera (replay, the in-memory synthetic loop; V4L2 later), and fault
//!   injection for the reliability checks;
//! - [`service`]: the threads and their wiring, [`CaptureService`];
//! - [`recorder`]: the session directory written while capturing;
//! - [`jpeg`]: MJPEG frames (standard Huffman tables inserted), YUYV
//!   conversion, JPEG encoding and decoding;
//! - [`decode`]: decoding at a reduced resolution for the stages
//!   ([`decode::DecodeScale`], `--decode-scale`);
//! - [`stats`]: what is measured, [`LiveStatus`];
//! - [`http`]: `GET /status`, `GET /metrics`, `POST /session/start|stop`,
//!   the live page and its data (`/camera/<i>.png`, `/mesh`, `/spine`);
//! - [`tap`]: what workers hand on after each frame set ([`FrameTap`]):
//!   [`preview`] (thumbnails, mesh and skeleton for the page),
//!   [`online_spine`] (limb identities while capturing) and [`calibrate`]
//!   (wand calibration capture);
//! - [`control`]: `POST /session/start|stop` ([`SessionControl`]);
//! - [`rig`]: the rig configuration (`config/*.toml`), [`RigConfig`];
//! - [`v4l`]: the V4L2 cameras (device code behind the `v4l` feature).
//!
//! Sync, the ring buffer and the per-frame worker live in `pipeline/`
//! (`sync`, `ring`, `worker`), beside offline processing.

pub mod calibrate;
pub mod connections;
pub mod control;
pub mod decode;
pub mod http;
pub mod jpeg;
pub mod online_spine;
pub mod preview;
pub mod recorder;
pub mod rig;
pub mod service;
pub mod stats;
pub mod stream;
pub mod tap;
pub mod v4l;

pub use control::{ControlError, SessionControl};
pub use recorder::{DiskSink, RecordError, RecordSink, RecordStatus, Recorder, RecorderConfig};
pub use rig::{RigConfig, RigError};
pub use service::{CaptureService, LiveRig, ServiceConfig, ServiceError, StatusHandle};
pub use stats::LiveStatus;
pub use stream::{CameraStream, Fault, FaultyStream, Pacing};
pub use tap::FrameTap;
