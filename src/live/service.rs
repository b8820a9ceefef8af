//! The capture service (DESIGN.md, data flow): one capture thread per
//! camera -> sync -> ring buffer -> a pool of per-frame workers, with the
//! recorder tapping the capture threads and a [`StatusHandle`] for HTTP
//! and the summary. The stages are the very ones `vocap process` runs
//! ([`FrameWorker`]); only the wiring is here.
//!
//! Capture threads never wait on anything downstream when paced (a live
//! camera, or replay/synthetic in real time): a full sync queue is a
//! counted overflow, the ring drops its oldest set, the recorder its
//! newest frame, each counted. JPEG frames (MJPEG cameras, recorded
//! `.jpg`) pass sync and the ring still encoded and are decoded by the
//! worker that takes their set, so the sets dropped under overload cost no
//! decode. Unpaced replay (as fast as frames are read)
//! has no clock to fall behind, so there capture waits for the workers and
//! nothing is lost: no camera runs more than a few frames ahead of the
//! slowest, and the time sync waits on a full ring does not count against
//! a set's wait for its cameras.

mod threads;

use super::recorder::{RecordStatus, Recorder};
use super::stats::{
    CameraStatus, LatencyWindow, LiveStatus, QueueStatus, RateMeter, RecordingStatus,
    StageLatencies,
};
use super::stream::{CameraStream, Pacing};
use super::tap::FrameTap;
use crate::geometry::{Aabb, Camera};
use crate::pipeline::ProcessOptions;
use crate::pipeline::ring::{Overload, RingCounters, ring};
use crate::pipeline::sync::{CameraSyncStats, FrameSync, SyncConfig, SyncedSet};
use crate::pipeline::worker::{FrameWorker, WorkerError};
use crate::segment::Background;
use crate::skeleton::Skeletonizer;
use crate::source::CameraFrame;
use crossbeam_channel::{Receiver, bounded};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
pub use threads::Backoff;
use threads::{Capture, run_sync, run_worker};

/// What the service captures from: the cameras, one stream each, and what
/// the stages need to know about the rig.
pub struct LiveRig {
    /// The cameras, session order (calibrated).
    pub cameras: Vec<Camera>,
    /// One stream per camera, same order.
    pub streams: Vec<Box<dyn CameraStream>>,
    /// The background of every camera (thesis 4.2), same order.
    pub backgrounds: Vec<Background>,
    /// The capture volume, world coordinates, session units.
    pub volume: Aabb,
    /// Nominal frame rate, fps.
    pub fps: f64,
    /// Session-clock time of the first frame, ns (pacing starts there).
    pub start_ns: u64,
}

/// Settings of the service.
pub struct ServiceConfig {
    /// The stages' settings (segment, carve, surface), as `vocap process`.
    pub stages: ProcessOptions,
    /// The skeleton stage, or `None` to stop at the surface.
    pub skeleton: Option<Skeletonizer>,
    /// The skeleton runs on the carve's occupancy reduced by this factor
    /// and surfaced again (see [`FrameWorker::with_skeleton_coarsening`]);
    /// 1: on the carve's own surface, as `vocap process`. Default 1.
    pub skeleton_coarsening: usize,
    /// How capture threads pace recorded footage.
    pub pacing: Pacing,
    /// Frame sets the ring buffer holds (default 2: under overload a set
    /// waits at most two sets' processing time, keeping latency low).
    pub ring_capacity: usize,
    /// Worker threads taking frame sets from the ring (default 2; the
    /// stages use rayon's pool inside).
    pub workers: usize,
    /// Longest wall-clock wait of sync for a set's missing cameras; `None`
    /// (default): two frame periods of wall time when paced (at least
    /// 20 ms), 2 s unpaced. Replay of PNG frames, decoded on the capture
    /// threads, may need more than a live camera (JPEG frames are decoded
    /// by the workers, after sync).
    pub sync_wait: Option<Duration>,
    /// Consumers of every processed frame set (live page, online Spine,
    /// calibration capture); each adds its section to the status.
    pub taps: Vec<Arc<dyn FrameTap>>,
    /// Run the per-frame stages (default true); false hands the frame sets
    /// straight to the taps (calibration capture needs no carving).
    pub run_stages: bool,
    /// Waits between the attempts to reconnect a camera that stopped
    /// delivering (default 0.25 s doubling to 2 s).
    pub reconnect: Backoff,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        Self {
            stages: ProcessOptions::default(),
            skeleton: None,
            skeleton_coarsening: 1,
            pacing: Pacing::Speed(1.0),
            ring_capacity: 2,
            workers: 2,
            sync_wait: None,
            taps: Vec::new(),
            run_stages: true,
            reconnect: Backoff::default(),
        }
    }
}

/// Why the service could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// The stages could not be built.
    #[error(transparent)]
    Worker(#[from] WorkerError),
    /// Streams and cameras disagree.
    #[error("{streams} streams for {cameras} cameras")]
    Streams {
        /// Streams given.
        streams: usize,
        /// Cameras.
        cameras: usize,
    },
    /// Fewer than two cameras: nothing can be carved.
    #[error("{0} camera(s): the capture needs at least 2")]
    TooFewCameras(usize),
    /// A frame rate that is not a positive number.
    #[error("frame rate {0} fps: must be a positive number")]
    Fps(f64),
}

/// Per-camera counters kept by the capture threads.
#[derive(Debug, Default)]
struct CaptureCounters {
    name: String,
    rate: RateMeter,
    frames: u64,
    overflow: u64,
    bad: u64,
    gaps: u64,
    last_sequence: Option<u64>,
    last_error: Option<String>,
    ended: bool,
    /// Stopped delivering; the capture thread is reconnecting it.
    down: bool,
    /// Times it stopped delivering and was reconnected.
    reconnects: u64,
}

/// Everything the status reports, under one lock.
struct State {
    capture: Vec<CaptureCounters>,
    sync: Vec<CameraSyncStats>,
    frame_sets: u64,
    last_spread_ns: u64,
    processed: u64,
    skipped: u64,
    first_done: Option<Instant>,
    last_done: Option<Instant>,
    throughput: RateMeter,
    segment: LatencyWindow,
    carve: LatencyWindow,
    surface: LatencyWindow,
    skeleton: LatencyWindow,
    queue: LatencyWindow,
    end_to_end: LatencyWindow,
    tips: Option<usize>,
    tip_histogram: BTreeMap<usize, u64>,
    last_error: Option<String>,
    stopping: bool,
    stopped: bool,
}

/// Latency samples kept per stage for the percentiles.
const LATENCY_WINDOW: usize = 2048;

struct Shared {
    start: Instant,
    fps: f64,
    state: Mutex<State>,
    stop: AtomicBool,
    running_captures: AtomicUsize,
    /// Per camera, the clock (ns) of the frame its capture thread holds or
    /// last delivered; `u64::MAX` once it ended or while it is down. Read
    /// only when unpaced, to keep the cameras abreast.
    progress: Vec<std::sync::atomic::AtomicU64>,
    running_workers: AtomicUsize,
    ring: Arc<RingCounters>,
    ring_rx: Receiver<SyncedSet>,
    ring_capacity: usize,
    recorder: Mutex<Option<Arc<Recorder>>>,
    final_recording: Mutex<Option<RecordStatus>>,
    taps: Vec<Arc<dyn FrameTap>>,
    run_stages: bool,
}

/// A cheap handle on a running service: its status and a stop request
/// (for HTTP and signal handlers).
#[derive(Clone)]
pub struct StatusHandle {
    shared: Arc<Shared>,
}

impl StatusHandle {
    /// A snapshot of the service now.
    pub fn status(&self) -> LiveStatus {
        self.shared.snapshot()
    }

    /// Ask the service to stop (as SIGINT): capture threads finish their
    /// current frame, the queued frame sets are processed, the recording is
    /// finalized.
    pub fn request_stop(&self) {
        self.shared.stop.store(true, Ordering::SeqCst);
    }

    /// Frame sets assembled so far: what a `--frames N` limit polls,
    /// without building the whole status.
    pub fn frame_sets(&self) -> u64 {
        self.shared.lock().frame_sets
    }

    /// Cameras of the rig.
    pub fn camera_count(&self) -> usize {
        self.shared.lock().capture.len()
    }

    /// Whether a stop was requested.
    pub fn stop_requested(&self) -> bool {
        self.shared.stop.load(Ordering::SeqCst)
    }

    /// Start recording into `recorder` (a session begun while capturing:
    /// each camera's frames are numbered from 0 from here on). Gives the
    /// recorder back when one is already recording.
    pub fn begin_recording(&self, recorder: Recorder) -> Result<(), Box<Recorder>> {
        let mut current = self
            .shared
            .recorder
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        if current.is_some() {
            return Err(Box::new(recorder));
        }
        *current = Some(Arc::new(recorder));
        *self
            .shared
            .final_recording
            .lock()
            .unwrap_or_else(|e| e.into_inner()) = None;
        Ok(())
    }

    /// Stop the current recording (if any) and finalize it; capture goes
    /// on. `None` when nothing was recording.
    pub fn end_recording(&self) -> Option<Result<RecordStatus, super::RecordError>> {
        let mut recorder = self
            .shared
            .recorder
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .take()?;
        // Capture threads hold a clone only while offering a frame.
        let recorder = loop {
            match Arc::try_unwrap(recorder) {
                Ok(r) => break r,
                Err(r) => {
                    recorder = r;
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
        };
        let done = recorder.finish();
        if let Ok(r) = &done {
            *self
                .shared
                .final_recording
                .lock()
                .unwrap_or_else(|e| e.into_inner()) = Some(r.clone());
        }
        Some(done)
    }

    /// Whether every stream has ended and every frame set is processed.
    pub fn is_finished(&self) -> bool {
        self.shared.running_captures.load(Ordering::SeqCst) == 0
            && self.shared.running_workers.load(Ordering::SeqCst) == 0
    }
}

impl Shared {
    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn snapshot(&self) -> LiveStatus {
        let now = Instant::now();
        let recording = {
            let final_status = self
                .final_recording
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .clone();
            final_status
                .or_else(|| {
                    self.recorder
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .as_ref()
                        .map(|r| r.status())
                })
                .map(|r| RecordingStatus {
                    dir: r.dir.display().to_string(),
                    frames_written: r.total_written(),
                    unrecorded: r.unrecorded.iter().sum(),
                    failed: r.failed.clone(),
                })
        };
        let s = self.lock();
        let cameras = s
            .capture
            .iter()
            .zip(&s.sync)
            .map(|(c, y)| CameraStatus {
                name: c.name.clone(),
                fps: if c.ended {
                    0.0
                } else {
                    c.rate.rate(now, self.start)
                },
                frames: c.frames,
                drops: y.late + y.missing + c.overflow + c.bad + c.gaps,
                late: y.late,
                missing: y.missing,
                absent: y.absent,
                overflow: c.overflow,
                bad_frames: c.bad,
                sequence_gaps: c.gaps,
                backwards: y.backwards,
                sync_skew_ms: y.mean_skew_ms(),
                sync_skew_max_ms: y.skew_max_ns as f64 / 1e6,
                ended: c.ended,
                down: c.down,
                reconnects: c.reconnects,
                last_error: c.last_error.clone(),
            })
            .collect();
        let mean_throughput_fps = match (s.first_done, s.last_done) {
            (Some(a), Some(b)) if s.processed > 1 && b > a => {
                (s.processed - 1) as f64 / (b - a).as_secs_f64()
            }
            _ => 0.0,
        };
        // The windows are copied under the lock and sorted outside it: the
        // capture threads and workers take this lock for every frame.
        let windows = [
            s.segment.clone(),
            s.carve.clone(),
            s.surface.clone(),
            s.skeleton.clone(),
            s.queue.clone(),
            s.end_to_end.clone(),
        ];
        let k = s
            .tip_histogram
            .iter()
            .max_by_key(|&(t, n)| (*n, std::cmp::Reverse(*t)))
            .map(|(t, _)| *t);
        let mut status = LiveStatus {
            state: if s.stopped {
                "stopped"
            } else if s.stopping {
                "stopping"
            } else {
                "capturing"
            }
            .into(),
            uptime_s: now.duration_since(self.start).as_secs_f64(),
            fps: self.fps,
            cameras,
            frame_sets: s.frame_sets,
            frames_processed: s.processed,
            frames_skipped: s.skipped,
            throughput_fps: s.throughput.rate(now, s.first_done.unwrap_or(now)),
            mean_throughput_fps,
            last_spread_ms: s.last_spread_ns as f64 / 1e6,
            queue: QueueStatus {
                depth: self.ring_rx.len(),
                capacity: self.ring_capacity,
                dropped: self.ring.dropped(),
            },
            // Filled in below, outside the lock.
            latency_ms: StageLatencies::default(),
            tips: s.tips,
            k,
            tip_histogram: s.tip_histogram.clone(),
            last_error: s.last_error.clone(),
            recording,
            extra: Default::default(),
        };
        drop(s);
        let [segment, carve, surface, skeleton, queue, end_to_end] =
            windows.map(|w| w.percentiles());
        status.latency_ms = StageLatencies {
            segment,
            carve,
            surface,
            skeleton,
            queue,
            end_to_end,
        };
        status.extra = self
            .taps
            .iter()
            .filter_map(|t| t.status().map(|v| (t.key().to_string(), v)))
            .collect();
        status
    }
}

/// What a capture thread hands to sync. Each carries the frames the camera
/// lost since its previous delivery (discarded by capture or dropped by the
/// driver; counted under their cause in [`CaptureCounters`]) so that sync
/// does not count the sets they leave without the camera a second time.
enum Delivery {
    /// A frame, captured at the instant, after `lost` lost frames.
    Frame(usize, CameraFrame, Instant, u64),
    /// Frames lost (a bad frame, with nothing else to deliver).
    Lost(usize, u64),
    /// The stream ended, after `lost` lost frames.
    End(usize, u64),
}

/// The running capture service.
pub struct CaptureService {
    shared: Arc<Shared>,
    captures: Vec<JoinHandle<()>>,
    sync: Option<JoinHandle<()>>,
    workers: Vec<JoinHandle<()>>,
}

impl CaptureService {
    /// Build the stages and start every thread: a capture thread per
    /// stream, the sync thread, `config.workers` workers; frames are
    /// offered to `recorder` when given.
    pub fn start(
        rig: LiveRig,
        config: ServiceConfig,
        recorder: Option<Recorder>,
    ) -> Result<Self, ServiceError> {
        let n = rig.cameras.len();
        if rig.streams.len() != n {
            return Err(ServiceError::Streams {
                streams: rig.streams.len(),
                cameras: n,
            });
        }
        if n < 2 {
            return Err(ServiceError::TooFewCameras(n));
        }
        if !(rig.fps.is_finite() && rig.fps > 0.0) {
            return Err(ServiceError::Fps(rig.fps));
        }
        let worker = Arc::new(
            FrameWorker::new(
                &config.stages,
                rig.cameras.clone(),
                rig.backgrounds,
                rig.volume,
                config.skeleton,
            )?
            .with_skeleton_coarsening(config.skeleton_coarsening),
        );
        let (policy, speed) = match config.pacing {
            Pacing::Speed(s) if s.is_finite() && s > 0.0 => (Overload::DropOldest, s),
            _ => (Overload::Block, f64::INFINITY),
        };
        let ring = ring::<SyncedSet>(config.ring_capacity, policy);
        let recorder = recorder.map(Arc::new);
        let start = Instant::now();
        let shared = Arc::new(Shared {
            start,
            fps: rig.fps,
            state: Mutex::new(State {
                capture: rig
                    .cameras
                    .iter()
                    .map(|c| CaptureCounters {
                        name: c.name.clone(),
                        ..CaptureCounters::default()
                    })
                    .collect(),
                sync: vec![CameraSyncStats::default(); n],
                frame_sets: 0,
                last_spread_ns: 0,
                processed: 0,
                skipped: 0,
                first_done: None,
                last_done: None,
                throughput: RateMeter::default(),
                segment: LatencyWindow::new(LATENCY_WINDOW),
                carve: LatencyWindow::new(LATENCY_WINDOW),
                surface: LatencyWindow::new(LATENCY_WINDOW),
                skeleton: LatencyWindow::new(LATENCY_WINDOW),
                queue: LatencyWindow::new(LATENCY_WINDOW),
                end_to_end: LatencyWindow::new(LATENCY_WINDOW),
                tips: None,
                tip_histogram: BTreeMap::new(),
                last_error: None,
                stopping: false,
                stopped: false,
            }),
            stop: AtomicBool::new(false),
            running_captures: AtomicUsize::new(n),
            progress: (0..n)
                .map(|_| std::sync::atomic::AtomicU64::new(0))
                .collect(),
            running_workers: AtomicUsize::new(config.workers.max(1)),
            ring: ring.counters(),
            ring_rx: ring.receiver(),
            ring_capacity: ring.capacity(),
            recorder: Mutex::new(recorder.clone()),
            final_recording: Mutex::new(None),
            taps: config.taps,
            run_stages: config.run_stages,
        });

        // Sync's input: room for a few frames per camera.
        let (tx, rx) = bounded::<Delivery>(8 * n);
        let captures = rig
            .streams
            .into_iter()
            .zip(rig.cameras)
            .enumerate()
            .map(|(c, (stream, camera))| {
                let capture = Capture {
                    index: c,
                    camera,
                    tx: tx.clone(),
                    shared: shared.clone(),
                    speed,
                    start_ns: rig.start_ns,
                    origin: start,
                    period_ns: (1e9 / rig.fps).round() as u64,
                    backoff: config.reconnect,
                };
                std::thread::Builder::new()
                    .name(format!("vocap-capture-{c}"))
                    .spawn(move || capture.run(stream))
                    .expect("spawn a capture thread")
            })
            .collect();
        drop(tx);
        drop(recorder);

        let max_wait = if let Some(w) = config.sync_wait {
            w
        } else if speed.is_finite() {
            // Two frame periods of wall time, at least 20 ms of slack.
            Duration::from_secs_f64((2.0 / rig.fps / speed).max(0.02))
        } else {
            // Unpaced: wait for slow decoding, but not for a dead camera.
            Duration::from_secs(2)
        };
        let sync_config = SyncConfig {
            fps: rig.fps,
            max_wait,
            max_pending: 16,
        };
        let sync_shared = shared.clone();
        let sync = std::thread::Builder::new()
            .name("vocap-sync".into())
            .spawn(move || run_sync(rx, FrameSync::new(n, sync_config), ring, &sync_shared))
            .expect("spawn the sync thread");

        let workers = (0..config.workers.max(1))
            .map(|i| {
                let rx = shared.ring_rx.clone();
                let shared = shared.clone();
                let worker = worker.clone();
                std::thread::Builder::new()
                    .name(format!("vocap-worker-{i}"))
                    .spawn(move || run_worker(&rx, &worker, &shared))
                    .expect("spawn a worker thread")
            })
            .collect();
        tracing::info!("capture started: {n} cameras at {} fps", rig.fps);
        Ok(Self {
            shared,
            captures,
            sync: Some(sync),
            workers,
        })
    }

    /// A handle for status and stop requests.
    pub fn handle(&self) -> StatusHandle {
        StatusHandle {
            shared: self.shared.clone(),
        }
    }

    /// Stop capturing, process what is queued, finalize the recording and
    /// return the final status (with the recording's final state).
    pub fn stop(mut self) -> (LiveStatus, Option<Result<RecordStatus, super::RecordError>>) {
        self.shared.stop.store(true, Ordering::SeqCst);
        self.shared.lock().stopping = true;
        for t in self.captures.drain(..) {
            let _ = t.join();
        }
        if let Some(t) = self.sync.take() {
            let _ = t.join();
        }
        for t in self.workers.drain(..) {
            let _ = t.join();
        }
        let recorder = self
            .shared
            .recorder
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .take();
        let recording = recorder.map(|r| match Arc::try_unwrap(r) {
            Ok(r) => r.finish(),
            Err(r) => Ok(r.status()),
        });
        if let Some(Ok(r)) = &recording {
            *self
                .shared
                .final_recording
                .lock()
                .unwrap_or_else(|e| e.into_inner()) = Some(r.clone());
        }
        self.shared.lock().stopped = true;
        (self.shared.snapshot(), recording)
    }
}
