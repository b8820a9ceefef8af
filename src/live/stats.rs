//! What the live service measures and reports: per-camera rates and
//! drops, sync skew, queue depth, per-stage latency percentiles and
//! throughput, as one [`LiveStatus`] snapshot (the JSON of `GET /status`,
//! the Prometheus text of `GET /metrics` and the summary table at the end).

use serde::Serialize;
use std::collections::VecDeque;
use std::fmt::Write;
use std::time::{Duration, Instant};

/// The latest samples of one latency, for percentiles.
#[derive(Debug, Clone)]
pub struct LatencyWindow {
    samples: VecDeque<f64>,
    capacity: usize,
    count: u64,
}

impl LatencyWindow {
    /// A window over the last `capacity` samples.
    pub fn new(capacity: usize) -> Self {
        Self {
            samples: VecDeque::with_capacity(capacity.min(4096)),
            capacity: capacity.max(1),
            count: 0,
        }
    }

    /// Add one sample, milliseconds.
    pub fn add(&mut self, ms: f64) {
        if self.samples.len() == self.capacity {
            self.samples.pop_front();
        }
        self.samples.push_back(ms);
        self.count += 1;
    }

    /// p50 / p95 / p99 of the window (nearest rank), `None` when empty.
    pub fn percentiles(&self) -> Option<Percentiles> {
        if self.samples.is_empty() {
            return None;
        }
        let mut v: Vec<f64> = self.samples.iter().copied().collect();
        v.sort_by(f64::total_cmp);
        let rank = |p: f64| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        Some(Percentiles {
            p50: rank(0.50),
            p95: rank(0.95),
            p99: rank(0.99),
            samples: self.count,
        })
    }
}

/// Latency percentiles, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Samples measured in all (the percentiles cover the latest ones).
    pub samples: u64,
}

/// Arrivals of the last few seconds, for a rate.
#[derive(Debug, Clone, Default)]
pub struct RateMeter {
    arrivals: VecDeque<Instant>,
}

/// The window a [`RateMeter`] averages over.
const RATE_WINDOW: Duration = Duration::from_secs(2);

impl RateMeter {
    /// Count one arrival at `now`.
    pub fn tick(&mut self, now: Instant) {
        self.arrivals.push_back(now);
        self.trim(now);
    }

    fn trim(&mut self, now: Instant) {
        while let Some(&a) = self.arrivals.front() {
            if now.saturating_duration_since(a) > RATE_WINDOW {
                self.arrivals.pop_front();
            } else {
                break;
            }
        }
    }

    /// Arrivals per second over the last two seconds (or since `start`
    /// when that is shorter).
    pub fn rate(&self, now: Instant, start: Instant) -> f64 {
        let n = self
            .arrivals
            .iter()
            .filter(|&&a| now.saturating_duration_since(a) <= RATE_WINDOW)
            .count();
        let span = now
            .saturating_duration_since(start)
            .min(RATE_WINDOW)
            .as_secs_f64();
        if span <= 0.0 { 0.0 } else { n as f64 / span }
    }
}

/// One camera in [`LiveStatus`].
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct CameraStatus {
    /// Camera name.
    pub name: String,
    /// Frames per second delivered over the last two seconds.
    pub fps: f64,
    /// Frames delivered since the start.
    pub frames: u64,
    /// All frames lost to processing, each counted once under one cause:
    /// `late + missing + overflow + bad_frames + sequence_gaps`.
    pub drops: u64,
    /// Frames that reached sync after their set was emitted.
    pub late: u64,
    /// Frame sets emitted without this camera for no known cause (no late,
    /// overflowed, bad or driver-dropped frame of it explains them).
    pub missing: u64,
    /// Frame sets emitted without this camera, whatever the cause (the
    /// effect of its drops: not added to them).
    pub absent: u64,
    /// Frames lost because sync's input queue was full (capture never waits).
    pub overflow: u64,
    /// Frames of the wrong size (or unreadable), skipped.
    pub bad_frames: u64,
    /// Gaps in the driver's sequence numbers (frames the driver dropped).
    pub sequence_gaps: u64,
    /// Times the timestamps went backwards.
    pub backwards: u64,
    /// Mean |timestamp - frame-set tick| of its frames in sets, ms.
    pub sync_skew_ms: f64,
    /// Largest |timestamp - tick| so far, ms.
    pub sync_skew_max_ms: f64,
    /// The stream has ended (camera gone); the session goes on without it.
    pub ended: bool,
    /// The camera stopped delivering and is being reconnected (with
    /// backoff) now; the session goes on with the rest.
    pub down: bool,
    /// Times the camera stopped delivering and was reconnected.
    pub reconnects: u64,
    /// The last problem reported for this camera, if any.
    pub last_error: Option<String>,
}

/// The ring buffer in [`LiveStatus`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct QueueStatus {
    /// Frame sets waiting for a worker now.
    pub depth: usize,
    /// Most frame sets it holds.
    pub capacity: usize,
    /// Frame sets dropped (oldest first) because it was full.
    pub dropped: u64,
}

/// Per-stage latency percentiles, milliseconds (`null` before any sample).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct StageLatencies {
    /// Segmentation.
    pub segment: Option<Percentiles>,
    /// Carving.
    pub carve: Option<Percentiles>,
    /// Surface.
    pub surface: Option<Percentiles>,
    /// Skeleton (`null` while the stage does not run).
    pub skeleton: Option<Percentiles>,
    /// Waiting in sync and the ring (assembled -> a worker starts).
    pub queue: Option<Percentiles>,
    /// End to end: the earliest frame's capture -> the last stage done.
    pub end_to_end: Option<Percentiles>,
}

/// The recording in [`LiveStatus`].
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RecordingStatus {
    /// The session directory.
    pub dir: String,
    /// Frames written.
    pub frames_written: u64,
    /// Frames not recorded (writer queue full or recording stopped).
    pub unrecorded: u64,
    /// Why recording stopped early, if it did.
    pub failed: Option<String>,
}

/// A snapshot of the live service (`GET /status`).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LiveStatus {
    /// `capturing`, `stopping` or `stopped`.
    pub state: String,
    /// Seconds since the capture started.
    pub uptime_s: f64,
    /// Nominal frame rate, fps.
    pub fps: f64,
    /// One entry per camera, session order.
    pub cameras: Vec<CameraStatus>,
    /// Frame sets emitted by sync.
    pub frame_sets: u64,
    /// Frame sets through every stage.
    pub frames_processed: u64,
    /// Frame sets skipped: fewer than 2 cameras, or a stage failed.
    pub frames_skipped: u64,
    /// Frame sets processed per second over the last two seconds.
    pub throughput_fps: f64,
    /// Frame sets processed per second since the first one.
    pub mean_throughput_fps: f64,
    /// Largest minus smallest member timestamp of the last set, ms.
    pub last_spread_ms: f64,
    /// The ring buffer between sync and the workers.
    pub queue: QueueStatus,
    /// Latency percentiles per stage.
    pub latency_ms: StageLatencies,
    /// |E_t| of the latest skeleton (thesis 3.2), when the skeleton runs.
    pub tips: Option<usize>,
    /// K, the mode of |E_t| so far (thesis 3.3), when known.
    pub k: Option<usize>,
    /// How many frames had each |E_t| so far (the thesis' tip-count
    /// histograms, Figures 16, 24, 27): tip count -> frames.
    pub tip_histogram: std::collections::BTreeMap<usize, u64>,
    /// The last frame set error, if any.
    pub last_error: Option<String>,
    /// The recording, when `--record` is given.
    pub recording: Option<RecordingStatus>,
    /// The sections added by the service's frame taps (`spine`,
    /// `calibration`, `preview`), each under its key, at the top level.
    #[serde(flatten)]
    pub extra: std::collections::BTreeMap<String, serde_json::Value>,
}

/// A per-camera metric: name, type, help, and how to read it.
type CameraMetric = (
    &'static str,
    &'static str,
    &'static str,
    fn(&CameraStatus) -> f64,
);

fn metric(out: &mut String, name: &str, kind: &str, help: &str) {
    let _ = writeln!(
        out,
        "# HELP vocap_{name} {help}\n# TYPE vocap_{name} {kind}"
    );
}

/// Escape a Prometheus label value.
fn label(v: &str) -> String {
    v.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

impl LiveStatus {
    /// The snapshot in the Prometheus text exposition format, every metric
    /// named `vocap_*`.
    pub fn prometheus(&self) -> String {
        let mut o = String::new();
        metric(
            &mut o,
            "uptime_seconds",
            "gauge",
            "Seconds since capture started.",
        );
        let _ = writeln!(o, "vocap_uptime_seconds {}", self.uptime_s);
        metric(
            &mut o,
            "frame_sets_total",
            "counter",
            "Frame sets assembled by sync.",
        );
        let _ = writeln!(o, "vocap_frame_sets_total {}", self.frame_sets);
        metric(
            &mut o,
            "frames_processed_total",
            "counter",
            "Frame sets through every stage.",
        );
        let _ = writeln!(o, "vocap_frames_processed_total {}", self.frames_processed);
        metric(
            &mut o,
            "frames_skipped_total",
            "counter",
            "Frame sets skipped.",
        );
        let _ = writeln!(o, "vocap_frames_skipped_total {}", self.frames_skipped);
        metric(
            &mut o,
            "throughput_fps",
            "gauge",
            "Frame sets processed per second (2 s window).",
        );
        let _ = writeln!(o, "vocap_throughput_fps {}", self.throughput_fps);
        metric(
            &mut o,
            "queue_depth",
            "gauge",
            "Frame sets waiting for a worker.",
        );
        let _ = writeln!(o, "vocap_queue_depth {}", self.queue.depth);
        metric(
            &mut o,
            "queue_capacity",
            "gauge",
            "Capacity of the ring buffer.",
        );
        let _ = writeln!(o, "vocap_queue_capacity {}", self.queue.capacity);
        metric(
            &mut o,
            "queue_dropped_total",
            "counter",
            "Frame sets dropped by the full ring.",
        );
        let _ = writeln!(o, "vocap_queue_dropped_total {}", self.queue.dropped);
        let per_camera: [CameraMetric; 8] = [
            ("camera_fps", "gauge", "Frames per second delivered.", |c| {
                c.fps
            }),
            ("camera_frames_total", "counter", "Frames delivered.", |c| {
                c.frames as f64
            }),
            (
                "camera_drops_total",
                "counter",
                "Frames lost to processing.",
                |c| c.drops as f64,
            ),
            (
                "camera_backwards_total",
                "counter",
                "Timestamps that went backwards.",
                |c| c.backwards as f64,
            ),
            (
                "camera_bad_frames_total",
                "counter",
                "Frames of the wrong size or unreadable.",
                |c| c.bad_frames as f64,
            ),
            (
                "camera_reconnects_total",
                "counter",
                "Times the camera stopped delivering and was reconnected.",
                |c| c.reconnects as f64,
            ),
            (
                "camera_down",
                "gauge",
                "1 while the camera is down and being reconnected.",
                |c| c.down as u8 as f64,
            ),
            (
                "camera_sync_skew_ms",
                "gauge",
                "Mean |timestamp - tick|, ms.",
                |c| c.sync_skew_ms,
            ),
        ];
        for (name, kind, help, f) in per_camera {
            metric(&mut o, name, kind, help);
            for c in &self.cameras {
                let _ = writeln!(o, "vocap_{name}{{camera=\"{}\"}} {}", label(&c.name), f(c));
            }
        }
        metric(
            &mut o,
            "latency_ms",
            "gauge",
            "Per-stage latency percentiles, ms.",
        );
        let stages = [
            ("segment", &self.latency_ms.segment),
            ("carve", &self.latency_ms.carve),
            ("surface", &self.latency_ms.surface),
            ("skeleton", &self.latency_ms.skeleton),
            ("queue", &self.latency_ms.queue),
            ("end_to_end", &self.latency_ms.end_to_end),
        ];
        for (stage, p) in stages {
            if let Some(p) = p {
                for (q, v) in [("0.5", p.p50), ("0.95", p.p95), ("0.99", p.p99)] {
                    let _ = writeln!(
                        o,
                        "vocap_latency_ms{{stage=\"{stage}\",quantile=\"{q}\"}} {v}"
                    );
                }
            }
        }
        if let Some(t) = self.tips {
            metric(&mut o, "tips", "gauge", "|E_t| of the latest skeleton.");
            let _ = writeln!(o, "vocap_tips {t}");
        }
        if let Some(k) = self.k {
            metric(&mut o, "k", "gauge", "K, the mode of |E_t| so far.");
            let _ = writeln!(o, "vocap_k {k}");
        }
        if let Some(r) = &self.recording {
            metric(
                &mut o,
                "recorded_frames_total",
                "counter",
                "Frames written to the session.",
            );
            let _ = writeln!(o, "vocap_recorded_frames_total {}", r.frames_written);
            metric(
                &mut o,
                "unrecorded_frames_total",
                "counter",
                "Frames not recorded.",
            );
            let _ = writeln!(o, "vocap_unrecorded_frames_total {}", r.unrecorded);
        }
        o
    }

    /// The end-of-session table: per camera fps, drops (each lost frame
    /// once: late + over + bad + gaps + miss) and sync skew, then frames
    /// processed, latency percentiles and throughput.
    pub fn summary_table(&self) -> String {
        let mut o = String::new();
        let _ = writeln!(
            o,
            "capture summary ({:.1} s at {} fps nominal)",
            self.uptime_s, self.fps
        );
        let _ = writeln!(
            o,
            "  {:<10} {:>7} {:>7} {:>6} {:>6} {:>6} {:>5} {:>6} {:>6} {:>5} {:>9}  status",
            "camera",
            "frames",
            "fps",
            "drops",
            "late",
            "over",
            "bad",
            "gaps",
            "miss",
            "back",
            "skew ms"
        );
        for c in &self.cameras {
            let _ = writeln!(
                o,
                "  {:<10} {:>7} {:>7.1} {:>6} {:>6} {:>6} {:>5} {:>6} {:>6} {:>5} {:>9.2}  {}",
                c.name,
                c.frames,
                c.frames as f64 / self.uptime_s.max(1e-9),
                c.drops,
                c.late,
                c.overflow,
                c.bad_frames,
                c.sequence_gaps,
                c.missing,
                c.backwards,
                c.sync_skew_ms,
                match (&c.last_error, c.ended) {
                    _ if c.down => format!(
                        "down, reconnecting: {}",
                        c.last_error.as_deref().unwrap_or("")
                    ),
                    (Some(e), _) if c.reconnects > 0 => {
                        format!("{} reconnect(s); last: {e}", c.reconnects)
                    }
                    (Some(e), _) => e.clone(),
                    (None, true) => "ended".into(),
                    (None, false) => "ok".into(),
                }
            );
        }
        let _ = writeln!(
            o,
            "  frame sets {}  processed {}  skipped {}  ring dropped {} (capacity {})",
            self.frame_sets,
            self.frames_processed,
            self.frames_skipped,
            self.queue.dropped,
            self.queue.capacity
        );
        let _ = writeln!(
            o,
            "  throughput {:.1} frame sets/s (mean since first)",
            self.mean_throughput_fps
        );
        let l = &self.latency_ms;
        for (name, p) in [
            ("segment", &l.segment),
            ("carve", &l.carve),
            ("surface", &l.surface),
            ("skeleton", &l.skeleton),
            ("queue", &l.queue),
            ("end_to_end", &l.end_to_end),
        ] {
            if let Some(p) = p {
                let _ = writeln!(
                    o,
                    "  latency {name:<10} p50 {:>8.1} ms  p95 {:>8.1} ms  p99 {:>8.1} ms",
                    p.p50, p.p95, p.p99
                );
            }
        }
        if let (Some(t), Some(k)) = (self.tips, self.k) {
            let _ = writeln!(o, "  |E_t| {t}  K {k}");
        }
        if let Some(r) = &self.recording {
            let _ = writeln!(
                o,
                "  recorded {} frames to {} ({} not recorded){}",
                r.frames_written,
                r.dir,
                r.unrecorded,
                r.failed
                    .as_ref()
                    .map(|f| format!("; stopped early: {f}"))
                    .unwrap_or_default()
            );
        }
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank() {
        let mut w = LatencyWindow::new(1000);
        for i in 1..=100 {
            w.add(i as f64);
        }
        let p = w.percentiles().unwrap();
        assert_eq!((p.p50, p.p95, p.p99), (50.0, 95.0, 99.0));
        assert!(LatencyWindow::new(4).percentiles().is_none());
    }

    #[test]
    fn the_window_keeps_only_the_latest_samples() {
        let mut w = LatencyWindow::new(10);
        for i in 0..1000 {
            w.add(i as f64);
        }
        let p = w.percentiles().unwrap();
        assert!(p.p50 >= 990.0, "old samples are gone");
        assert_eq!(p.samples, 1000);
    }

    #[test]
    fn metrics_are_prefixed_and_labelled() {
        let s = LiveStatus {
            cameras: vec![CameraStatus {
                name: "cam\"0".into(),
                ..CameraStatus::default()
            }],
            frames_processed: 7,
            ..LiveStatus::default()
        };
        let text = s.prometheus();
        assert!(text.contains("vocap_frames_processed_total 7"));
        assert!(text.contains("vocap_camera_fps{camera=\"cam\\\"0\"} 0"));
        for line in text.lines().filter(|l| !l.starts_with('#')) {
            assert!(line.starts_with("vocap_"), "{line}");
        }
    }
}
