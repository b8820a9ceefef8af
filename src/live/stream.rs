//! Per-camera frame streams: what one capture thread reads. A live camera
//! (V4L2, behind its feature) is one [`CameraStream`]; so is each camera of
//! a replayed session and of the in-memory synthetic loop, so the service
//! is tested through the same trait without cameras.
//!
//! Streams of recorded or rendered footage deliver as fast as asked; the
//! capture thread paces them by their timestamps ([`Pacing`]). A live
//! camera blocks in `next_frame` until the driver hands over a buffer.

use crate::geometry::Camera;
use crate::live::decode::{DecodeScale, decode_file, is_jpeg_path};
use crate::session::Session;
use crate::source::synthetic::creature::Creature;
use crate::source::synthetic::render::Renderer;
use crate::source::{CameraFrame, SourceError, nominal_timestamp_ns};
use image::RgbImage;
use rayon::prelude::*;
use std::sync::Arc;

/// One camera's frames in capture order, each with its capture timestamp
/// (nanoseconds on the session clock) and driver sequence number.
pub trait CameraStream: Send {
    /// The camera's name (as in the calibration).
    fn name(&self) -> &str;

    /// The next frame, `Ok(None)` when the stream has ended. An `Err` is
    /// one bad frame (reported; the capture thread goes on reading), or,
    /// when [`CameraStream::is_down`] says so afterwards, the camera
    /// stopped delivering.
    fn next_frame(&mut self) -> Result<Option<CameraFrame>, SourceError>;

    /// Whether the camera stopped delivering and was closed (no frame
    /// within its timeout, unplugged): the capture thread then calls
    /// [`CameraStream::reconnect`] with backoff until it is back, while the
    /// other cameras go on. Default false: a stream that cannot go down
    /// (recorded or rendered footage).
    fn is_down(&self) -> bool {
        false
    }

    /// One attempt to reopen a camera that [`is_down`](Self::is_down),
    /// without waiting (the capture thread does the backoff). `Ok`: frames
    /// flow again, continuing the sequence after the frames missed;
    /// `Err`: still away (named camera, device and reason).
    fn reconnect(&mut self) -> Result<(), SourceError> {
        Ok(())
    }
}

/// How a capture thread paces a stream of recorded footage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pacing {
    /// Deliver each frame when its timestamp is due on the wall clock,
    /// `speed` times faster than recorded (1.0: real time; 4.0: four times
    /// real time, an overload test).
    Speed(f64),
    /// As fast as frames can be read (replay without `--realtime`): capture
    /// waits for the workers instead of dropping.
    Unpaced,
}

/// A camera of the synthetic loop: frame `k` is image `k % loop` of the
/// pre-rendered loop at the nominal time `k / fps`, so it delivers as fast
/// as memory allows (no rendering while capturing).
pub struct SyntheticStream {
    name: String,
    images: Arc<Vec<Arc<RgbImage>>>,
    fps: f64,
    next: usize,
    frames: Option<usize>,
}

impl CameraStream for SyntheticStream {
    fn name(&self) -> &str {
        &self.name
    }

    fn next_frame(&mut self) -> Result<Option<CameraFrame>, SourceError> {
        if self.frames.is_some_and(|n| self.next >= n) || self.images.is_empty() {
            return Ok(None);
        }
        let k = self.next;
        self.next += 1;
        Ok(Some(CameraFrame {
            image: self.images[k % self.images.len()].clone().into(),
            frame: k,
            timestamp_ns: nominal_timestamp_ns(k, self.fps),
            sequence: Some(k as u64),
            jpeg: None,
        }))
    }
}

/// Render `loop_frames` frame sets of `creature` (frame i at `i / fps` s)
/// into memory and return one endless stream per camera (or `frames` long
/// when given). Frames `0..loop_frames` are rendered in parallel.
pub fn synthetic_streams(
    creature: &Creature,
    renderer: &Renderer,
    fps: f64,
    loop_frames: usize,
    frames: Option<usize>,
) -> Vec<SyntheticStream> {
    let sets: Vec<Vec<RgbImage>> = (0..loop_frames.max(1))
        .into_par_iter()
        .map(|i| renderer.render_frame_set(&creature.pose(i as f64 / fps).bones, i))
        .collect();
    loop_streams(renderer.cameras(), sets, fps, frames)
}

/// One endless stream per camera (or `frames` long) over the pre-rendered
/// frame sets `sets` (`sets[i][c]`: camera `c`'s image of set `i`), frame
/// `k` at the nominal time `k / fps`: the synthetic creature loop, or any
/// other footage rendered into memory (e.g. a wand for calibration).
pub fn loop_streams(
    cameras: &[crate::geometry::Camera],
    sets: Vec<Vec<RgbImage>>,
    fps: f64,
    frames: Option<usize>,
) -> Vec<SyntheticStream> {
    let mut per_camera: Vec<Vec<Arc<RgbImage>>> =
        vec![Vec::with_capacity(sets.len()); cameras.len()];
    for set in sets {
        for (c, image) in set.into_iter().enumerate().take(cameras.len()) {
            per_camera[c].push(Arc::new(image));
        }
    }
    per_camera
        .into_iter()
        .zip(cameras)
        .map(|(images, cam)| SyntheticStream {
            name: cam.name.clone(),
            images: Arc::new(images),
            fps,
            next: 0,
            frames,
        })
        .collect()
}

/// One camera of a recorded session, in the order it captured: with
/// `timestamps.csv` its listed frames and their timestamps, otherwise
/// every frame present at its nominal time. A JPEG frame is read but not
/// decoded: it travels encoded (its bytes kept for the recorder, its size
/// from its header) and the worker that takes its frame set decodes it, at
/// full size or reduced by the stream's [`DecodeScale`], so frames the ring
/// drops under overload cost no decode. Other frames (PNG) are decoded here.
pub struct ReplayStream {
    session: Arc<Session>,
    camera: usize,
    name: String,
    /// (frame index, timestamp, sequence), capture order.
    frames: Vec<(usize, u64, Option<u64>)>,
    next: usize,
    scale: DecodeScale,
}

/// A stream per camera of `session`, leaving out its `empty_frames` (which
/// are never processed, docs/FORMATS.md 1), decoding its frames at `scale`
/// (the stages' cameras must be reduced to match).
pub fn replay_streams(session: Arc<Session>, scale: DecodeScale) -> Vec<ReplayStream> {
    (0..session.camera_count())
        .map(|c| {
            let frames: Vec<_> = match session.timestamps() {
                Some(ts) => ts
                    .camera(c)
                    .iter()
                    .filter(|s| session.has_frame(c, s.frame))
                    .map(|s| (s.frame, s.timestamp_ns, s.sequence))
                    .collect(),
                None => session
                    .frame_indices(c)
                    .map(|i| (i, nominal_timestamp_ns(i, session.fps()), None))
                    .collect(),
            };
            let frames = frames
                .into_iter()
                .filter(|&(i, _, _)| !session.is_empty_frame(i))
                .collect();
            ReplayStream {
                name: session.camera_name(c).to_string(),
                session: session.clone(),
                camera: c,
                frames,
                next: 0,
                scale,
            }
        })
        .collect()
}

impl ReplayStream {
    /// Timestamp of the first frame it will deliver, ns.
    pub fn first_timestamp_ns(&self) -> Option<u64> {
        self.frames.get(self.next).map(|f| f.1)
    }
}

impl CameraStream for ReplayStream {
    fn name(&self) -> &str {
        &self.name
    }

    fn next_frame(&mut self) -> Result<Option<CameraFrame>, SourceError> {
        let Some(&(frame, timestamp_ns, sequence)) = self.frames.get(self.next) else {
            return Ok(None);
        };
        self.next += 1;
        let bad = |message: String| SourceError::Frame {
            camera: self.name.clone(),
            frame,
            message,
        };
        let path = self
            .session
            .frame_path(self.camera, frame)
            .ok_or_else(|| bad("file vanished".into()))?;
        if is_jpeg_path(path) {
            let bytes = std::fs::read(path).map_err(|e| bad(format!("{}: {e}", path.display())))?;
            return CameraFrame::from_jpeg(
                bytes.into(),
                self.scale.factor(),
                frame,
                timestamp_ns,
                sequence,
            )
            .map(Some)
            .map_err(|e| bad(format!("{}: {e}", path.display())));
        }
        let image = if self.scale.is_reduced() {
            decode_file(path, self.scale).map_err(|e| bad(e.to_string()))?
        } else {
            self.session
                .load_frame(self.camera, frame)
                .map_err(|e| bad(e.to_string()))?
                .ok_or_else(|| bad("file vanished".into()))?
        };
        Ok(Some(CameraFrame::new(
            Arc::new(image),
            frame,
            timestamp_ns,
            sequence,
        )))
    }
}

/// A fault to inject into one camera's stream (tests and drills of the
/// reliability checks, `vocap capture --inject`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// The stream ends after this many frames (a camera unplugged).
    EndAfter(usize),
    /// From this frame on, frames come at half the camera's size.
    WrongSizeFrom(usize),
    /// At this frame the timestamps jump back by 1 s (a clock reset).
    BackwardsAt(usize),
    /// At frame `at` the camera stops delivering (as a V4L2 camera whose
    /// read times out or that is unplugged and plugged back): it is down,
    /// its first `failures` reconnect attempts fail, the next succeeds and
    /// it resumes with the frame due then (the frames of the outage are
    /// skipped, a gap in its sequence numbers, as a driver's). The skip
    /// assumes real-time pacing.
    StallAt {
        /// Frames delivered before it stops.
        at: usize,
        /// Reconnect attempts that fail before one succeeds.
        failures: usize,
    },
}

/// A stream with a [`Fault`] injected.
pub struct FaultyStream {
    inner: Box<dyn CameraStream>,
    fault: Fault,
    delivered: usize,
    /// [`Fault::StallAt`]: when it went down, the last timestamp delivered
    /// and the reconnect attempts so far; `None` while up.
    stall: Option<(std::time::Instant, u64, usize)>,
    /// The stall happened (it stalls once).
    stalled: bool,
    last_timestamp_ns: u64,
    /// The first frame after a stall, read while skipping the outage.
    pending: Option<CameraFrame>,
}

impl FaultyStream {
    /// `inner` with `fault`.
    pub fn new(inner: Box<dyn CameraStream>, fault: Fault) -> Self {
        Self {
            inner,
            fault,
            delivered: 0,
            stall: None,
            stalled: false,
            last_timestamp_ns: 0,
            pending: None,
        }
    }
}

impl CameraStream for FaultyStream {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn next_frame(&mut self) -> Result<Option<CameraFrame>, SourceError> {
        let k = self.delivered;
        if let Fault::EndAfter(n) = self.fault
            && k >= n
        {
            return Ok(None);
        }
        if let Fault::StallAt { at, .. } = self.fault
            && k >= at
            && !self.stalled
        {
            self.stalled = true;
            self.stall = Some((std::time::Instant::now(), self.last_timestamp_ns, 0));
        }
        if self.stall.is_some() {
            return Err(SourceError::Frame {
                camera: self.name().to_string(),
                frame: k,
                message: "no frame within the timeout (injected stall); closed, reconnecting"
                    .into(),
            });
        }
        let next = match self.pending.take() {
            Some(f) => Some(f),
            None => self.inner.next_frame()?,
        };
        let Some(mut f) = next else {
            return Ok(None);
        };
        self.delivered += 1;
        self.last_timestamp_ns = f.timestamp_ns;
        match self.fault {
            Fault::WrongSizeFrom(n) if k >= n => {
                let image = f.pixels().map_err(|e| SourceError::Frame {
                    camera: self.inner.name().to_string(),
                    frame: f.frame,
                    message: e.to_string(),
                })?;
                let (w, h) = image.dimensions();
                f.image = Arc::new(image::imageops::thumbnail(&*image, w / 2, h / 2)).into();
                // The camera's payload no longer is this image.
                f.jpeg = None;
            }
            Fault::BackwardsAt(n) if k >= n => {
                f.timestamp_ns = f.timestamp_ns.saturating_sub(1_000_000_000);
            }
            _ => {}
        }
        Ok(Some(f))
    }

    fn is_down(&self) -> bool {
        self.stall.is_some() || self.inner.is_down()
    }

    fn reconnect(&mut self) -> Result<(), SourceError> {
        let Some((since, last_ns, attempts)) = self.stall else {
            return self.inner.reconnect();
        };
        let Fault::StallAt { failures, .. } = self.fault else {
            return Ok(());
        };
        if attempts < failures {
            self.stall = Some((since, last_ns, attempts + 1));
            return Err(SourceError::Frame {
                camera: self.name().to_string(),
                frame: self.delivered,
                message: format!("reconnect attempt {} failed (injected)", attempts + 1),
            });
        }
        self.stall = None;
        // Skip what the camera would have delivered while away: the next
        // frame is the first due after the outage (real time).
        let away_ns = since.elapsed().as_nanos() as u64;
        let resume_ns = last_ns.saturating_add(away_ns);
        let mut skipped = 0usize;
        while let Some(f) = self.inner.next_frame()? {
            if f.timestamp_ns >= resume_ns {
                self.pending = Some(f);
                break;
            }
            skipped += 1;
        }
        tracing::debug!("{}: {skipped} frames of the outage skipped", self.name());
        Ok(())
    }
}

/// Check a frame against its camera's calibrated size: `Err` names the
/// camera, frame and both sizes.
pub fn check_frame_size(camera: &Camera, frame: &CameraFrame) -> Result<(), String> {
    let found = frame.dimensions();
    if found != (camera.width, camera.height) {
        return Err(format!(
            "camera {}, frame {}: {}x{} pixels, calibrated {}x{}; frame skipped",
            camera.name, frame.frame, found.0, found.1, camera.width, camera.height
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::synthetic::creature::CreatureKind;
    use crate::source::synthetic::stage::{StageConfig, stage_cameras};

    fn streams(frames: Option<usize>) -> Vec<SyntheticStream> {
        let stage = StageConfig {
            cameras: 2,
            width: 40,
            height: 30,
            ..StageConfig::default()
        };
        let renderer = Renderer::new(stage_cameras(&stage).unwrap(), 0);
        let creature = Creature::new(CreatureKind::Starfish, 1.0).unwrap();
        synthetic_streams(&creature, &renderer, 30.0, 3, frames)
    }

    #[test]
    fn the_synthetic_loop_repeats_its_images_with_rising_timestamps() {
        let mut s = streams(Some(7));
        let frames: Vec<CameraFrame> = std::iter::from_fn(|| s[0].next_frame().unwrap()).collect();
        assert_eq!(frames.len(), 7);
        assert!(
            Arc::ptr_eq(&frames[0].pixels().unwrap(), &frames[3].pixels().unwrap()),
            "a loop of 3"
        );
        assert!(!Arc::ptr_eq(
            &frames[0].pixels().unwrap(),
            &frames[1].pixels().unwrap()
        ));
        assert!(
            frames
                .windows(2)
                .all(|w| w[1].timestamp_ns > w[0].timestamp_ns)
        );
        assert_eq!(frames[6].sequence, Some(6));
    }

    #[test]
    fn injected_faults_do_what_they_say() {
        let mut s = streams(None).into_iter();
        let mut end = FaultyStream::new(Box::new(s.next().unwrap()), Fault::EndAfter(2));
        assert!(end.next_frame().unwrap().is_some());
        assert!(end.next_frame().unwrap().is_some());
        assert!(end.next_frame().unwrap().is_none(), "ended after 2");
        let mut small = FaultyStream::new(Box::new(s.next().unwrap()), Fault::WrongSizeFrom(1));
        assert_eq!(
            small.next_frame().unwrap().unwrap().image.dimensions(),
            (40, 30)
        );
        assert_eq!(
            small.next_frame().unwrap().unwrap().image.dimensions(),
            (20, 15)
        );
        let mut back = FaultyStream::new(Box::new(streams(None).remove(0)), Fault::BackwardsAt(40));
        let ts: Vec<u64> = (0..41)
            .map(|_| back.next_frame().unwrap().unwrap().timestamp_ns)
            .collect();
        assert!(ts[40] < ts[39], "went backwards at frame 40");
        assert!(ts[..40].windows(2).all(|w| w[1] > w[0]), "and not before");
    }

    #[test]
    fn a_stalled_stream_is_down_until_a_reconnect_succeeds_then_resumes_after_a_gap() {
        let inner = streams(None).remove(0);
        let mut s = FaultyStream::new(Box::new(inner), Fault::StallAt { at: 3, failures: 1 });
        for _ in 0..3 {
            assert!(s.next_frame().unwrap().is_some());
            assert!(!s.is_down());
        }
        let err = s.next_frame().unwrap_err().to_string();
        assert!(err.contains("cam00"), "names the camera: {err}");
        assert!(s.is_down(), "stopped delivering");
        assert!(s.next_frame().is_err(), "and stays silent");
        assert!(s.reconnect().is_err(), "the first attempt fails");
        assert!(s.is_down());
        std::thread::sleep(std::time::Duration::from_millis(120));
        s.reconnect().unwrap();
        assert!(!s.is_down(), "back");
        let f = s.next_frame().unwrap().unwrap();
        let gap = f.sequence.unwrap() - 2 - 1;
        assert!(
            gap >= 3,
            "the ~4 frames of the 120 ms outage are skipped: {gap}"
        );
        let g = s.next_frame().unwrap().unwrap();
        assert_eq!(g.sequence, Some(f.sequence.unwrap() + 1), "then in order");
    }
}
