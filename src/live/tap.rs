//! What the per-frame workers hand to the rest of the live service after
//! each frame set: the live page's previews ([`super::preview`]), the online
//! Spine ([`super::online_spine`]) and the calibration capture mode
//! ([`super::calibrate`]) are [`FrameTap`]s. A tap sees every processed
//! frame set with its intermediate results, and adds its own section to
//! `GET /status`.

use crate::pipeline::worker::FrameProducts;
use crate::source::FrameSet;

/// A consumer of processed frame sets, called from the worker threads
/// (several at once, frame sets possibly slightly out of order): it must be
/// quick and never block on I/O; keep heavy work for its own requests.
pub trait FrameTap: Send + Sync {
    /// The key of its section in `GET /status` (e.g. `"spine"`).
    fn key(&self) -> &'static str;

    /// One frame set, with what the stages made of it (`None` when the
    /// service runs no stages, as in calibration capture).
    fn frame_set(&self, set: &FrameSet, products: Option<&FrameProducts>);

    /// Its section of `GET /status` now, `None` to leave it out.
    fn status(&self) -> Option<serde_json::Value>;
}
