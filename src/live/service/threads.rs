//! The service's threads: one capture thread per camera, the sync thread
//! and the workers (see the parent module for the wiring and the policy on
//! overload).

use super::{Delivery, Shared};
use crate::geometry::Camera;
use crate::live::recorder::Recorder;
use crate::live::stream::{CameraStream, check_frame_size};
use crate::pipeline::ring::RingProducer;
use crate::pipeline::sync::{FrameSync, SyncedSet};
use crate::pipeline::worker::FrameWorker;
use crossbeam_channel::{Receiver, RecvTimeoutError, Sender, TrySendError};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Weak};
use std::time::{Duration, Instant};

/// One camera's capture thread.
pub(super) struct Capture {
    pub(super) index: usize,
    pub(super) camera: Camera,
    pub(super) tx: Sender<Delivery>,
    pub(super) shared: Arc<Shared>,
    pub(super) speed: f64,
    pub(super) start_ns: u64,
    pub(super) origin: Instant,
    /// The nominal frame period, ns.
    pub(super) period_ns: u64,
    /// Waits between reconnect attempts of a camera that went down.
    pub(super) backoff: Backoff,
}

/// How long a capture thread waits before each attempt to reconnect a
/// camera that stopped delivering: `first`, doubling up to `max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Backoff {
    /// Wait before the first attempt.
    pub first: Duration,
    /// Longest wait between two attempts.
    pub max: Duration,
}

impl Default for Backoff {
    /// 0.25 s doubling to 2 s (a USB camera re-enumerates in about 1 s).
    fn default() -> Self {
        Self {
            first: Duration::from_millis(250),
            max: Duration::from_secs(2),
        }
    }
}

/// Consecutive read errors after which a camera is given up.
const MAX_CONSECUTIVE_ERRORS: usize = 100;

impl Capture {
    /// Read `stream` until it ends or a stop is requested.
    pub(super) fn run(self, mut stream: Box<dyn CameraStream>) {
        let c = self.index;
        let mut counter = 0usize;
        let mut errors = 0usize;
        // Whether the stream ended by itself (not by a stop request).
        let mut ended = false;
        let mut last_raw: Option<u64> = None;
        let mut pace_offset = 0u64;
        // The recorder frames are offered to, and this camera's counter
        // when it began (a session started mid-capture numbers from 0).
        // (Weak: stopping a recording never waits for this thread's next frame.)
        let mut recording: Option<(Weak<Recorder>, usize)> = None;
        // Frames lost (counted under their cause) not yet reported to sync.
        let mut lost = 0u64;
        while !self.shared.stop.load(Ordering::Relaxed) {
            let mut frame = match stream.next_frame() {
                Ok(Some(f)) => f,
                Ok(None) => {
                    ended = true;
                    break;
                }
                Err(e) if stream.is_down() => {
                    // The camera stopped delivering: reconnect it with
                    // backoff; the other cameras go on meanwhile.
                    tracing::warn!("{e}");
                    {
                        let mut s = self.shared.lock();
                        s.capture[c].down = true;
                        s.capture[c].last_error = Some(e.to_string());
                    }
                    // Unpaced, the others do not wait for it meanwhile.
                    self.shared.progress[c].store(u64::MAX, Ordering::Relaxed);
                    if !self.reconnect(stream.as_mut()) {
                        break;
                    }
                    errors = 0;
                    continue;
                }
                Err(e) => {
                    errors += 1;
                    let mut s = self.shared.lock();
                    s.capture[c].bad += 1;
                    s.capture[c].last_error = Some(e.to_string());
                    drop(s);
                    tracing::warn!("{e}");
                    lost += 1;
                    self.report_lost(&mut lost);
                    if errors >= MAX_CONSECUTIVE_ERRORS {
                        tracing::error!(
                            "camera {}: {errors} bad frames in a row; giving it up",
                            self.camera.name
                        );
                        ended = true;
                        break;
                    }
                    continue;
                }
            };
            errors = 0;
            frame.frame = counter;
            if let Err(message) = check_frame_size(&self.camera, &frame) {
                let mut s = self.shared.lock();
                s.capture[c].bad += 1;
                if s.capture[c].last_error.is_none() || s.capture[c].bad % 30 == 1 {
                    tracing::warn!("{message}");
                }
                s.capture[c].last_error = Some(message);
                drop(s);
                lost += 1;
                self.report_lost(&mut lost);
                continue;
            }
            counter += 1;
            // Pace on a clock that never goes back: after a backward jump
            // (counted by sync) keep one period per frame, as sync re-bases.
            let raw = frame.timestamp_ns;
            if let Some(last) = last_raw
                && raw < last
            {
                pace_offset = (last + pace_offset + self.period_ns).saturating_sub(raw);
            }
            last_raw = Some(raw);
            if self.speed.is_finite() {
                let due = self.origin
                    + Duration::from_secs_f64(
                        (raw + pace_offset).saturating_sub(self.start_ns) as f64 / 1e9 / self.speed,
                    );
                let now = Instant::now();
                if due > now {
                    std::thread::sleep(due - now);
                }
            } else if !self.keep_pace_with_the_others(raw + pace_offset) {
                break;
            }
            let captured = Instant::now();
            {
                let mut s = self.shared.lock();
                let k = &mut s.capture[c];
                k.frames += 1;
                k.rate.tick(captured);
                if let (Some(last), Some(seq)) = (k.last_sequence, frame.sequence)
                    && seq > last + 1
                {
                    k.gaps += seq - last - 1;
                    lost += seq - last - 1;
                }
                k.last_sequence = frame.sequence.or(k.last_sequence);
            }
            let current = self
                .shared
                .recorder
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .clone();
            if let Some(r) = current {
                let base = match &recording {
                    Some((was, base)) if std::ptr::eq(was.as_ptr(), Arc::as_ptr(&r)) => *base,
                    _ => frame.frame,
                };
                recording = Some((Arc::downgrade(&r), base));
                if base == 0 {
                    r.offer(c, &frame);
                } else {
                    let mut rebased = frame.clone();
                    rebased.frame -= base;
                    r.offer(c, &rebased);
                }
            } else {
                recording = None;
            }
            let delivery = Delivery::Frame(c, frame, captured, lost);
            if self.speed.is_finite() {
                match self.tx.try_send(delivery) {
                    Ok(()) => lost = 0,
                    Err(TrySendError::Full(_)) => {
                        self.shared.lock().capture[c].overflow += 1;
                        lost += 1;
                    }
                    Err(TrySendError::Disconnected(_)) => break,
                }
            } else if self.tx.send(delivery).is_err() {
                break;
            } else {
                lost = 0;
            }
        }
        // Never hold the others back once this camera is done.
        self.shared.progress[c].store(u64::MAX, Ordering::Relaxed);
        if ended {
            self.shared.lock().capture[c].ended = true;
            tracing::info!(
                "camera {}: stream ended after {counter} frames; the session goes on without it",
                self.camera.name
            );
        }
        let _ = self.tx.send(Delivery::End(c, lost));
        self.shared.running_captures.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Unpaced, how far (frame periods) a camera may run ahead of the slowest:
/// half of sync's pending ticks, so sync never has to give up on a camera
/// that is only slower to decode.
const UNPACED_LEAD_PERIODS: u64 = 8;

impl Capture {
    /// Unpaced replay: publish that this camera holds its frame at `t`
    /// (its clock, ns), then wait while it is more than
    /// [`UNPACED_LEAD_PERIODS`] ahead of another camera's published frame
    /// (a camera that ended or is down publishes "never"), so no camera's
    /// thread, starved of the CPU or of room in sync's queue, falls behind
    /// until sync emits its sets without it. The camera holding the
    /// earliest frame never waits. False when a stop was requested.
    fn keep_pace_with_the_others(&self, t: u64) -> bool {
        let progress = &self.shared.progress;
        progress[self.index].store(t, Ordering::Relaxed);
        let lead = UNPACED_LEAD_PERIODS * self.period_ns;
        loop {
            let slowest = progress
                .iter()
                .enumerate()
                .filter(|&(o, _)| o != self.index)
                .map(|(_, p)| p.load(Ordering::Relaxed))
                .min()
                .unwrap_or(u64::MAX);
            if t <= slowest.saturating_add(lead) {
                return true;
            }
            if self.shared.stop.load(Ordering::Relaxed) {
                return false;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Tell sync about `lost` frames (bad ones: nothing else goes to sync
    /// for them) without ever waiting when paced; what cannot be sent now
    /// goes with the next delivery.
    fn report_lost(&self, lost: &mut u64) {
        let sent = if self.speed.is_finite() {
            self.tx.try_send(Delivery::Lost(self.index, *lost)).is_ok()
        } else {
            self.tx.send(Delivery::Lost(self.index, *lost)).is_ok()
        };
        if sent {
            *lost = 0;
        }
    }

    /// Reconnect `stream`, which is down: wait (by the backoff, waking for
    /// a stop request), try, repeat until it is back (true) or a stop is
    /// requested (false). Each failed attempt is this camera's
    /// `last_error`; success counts a reconnect.
    fn reconnect(&self, stream: &mut dyn CameraStream) -> bool {
        let c = self.index;
        let since = Instant::now();
        let mut wait = self.backoff.first;
        let mut attempts = 0u32;
        loop {
            let until = Instant::now() + wait;
            while Instant::now() < until {
                if self.shared.stop.load(Ordering::Relaxed) {
                    return false;
                }
                std::thread::sleep((until - Instant::now()).min(Duration::from_millis(20)));
            }
            attempts += 1;
            match stream.reconnect() {
                Ok(()) => {
                    let message = format!(
                        "camera {}: reconnected after {:.1} s ({attempts} attempt{})",
                        self.camera.name,
                        since.elapsed().as_secs_f64(),
                        if attempts == 1 { "" } else { "s" }
                    );
                    tracing::info!("{message}");
                    let mut s = self.shared.lock();
                    let k = &mut s.capture[c];
                    k.down = false;
                    k.reconnects += 1;
                    k.last_error = Some(message);
                    return true;
                }
                Err(e) => {
                    tracing::warn!("{e}");
                    self.shared.lock().capture[c].last_error = Some(e.to_string());
                    wait = (wait * 2).min(self.backoff.max).max(self.backoff.first);
                }
            }
        }
    }
}

/// Assemble frame sets from the capture threads' deliveries and queue
/// them in the ring; dropping the ring at the end lets the workers stop.
pub(super) fn run_sync(
    rx: Receiver<Delivery>,
    mut sync: FrameSync,
    ring: RingProducer<SyncedSet>,
    shared: &Shared,
) {
    // Sync's clock for the sets' waits: wall time less the time sync spent
    // blocked handing sets to a full ring (unpaced replay, where capture
    // waits for the workers): the cameras' frames were queued behind sync
    // meanwhile, so that time must not make them late.
    let blocked = std::cell::Cell::new(Duration::ZERO);
    let clock = || {
        let now = Instant::now();
        now.checked_sub(blocked.get()).unwrap_or(now)
    };
    let forward = |sets: Vec<SyncedSet>, sync: &FrameSync| {
        if sets.is_empty() {
            return;
        }
        {
            let mut s = shared.lock();
            s.sync = sync.stats();
            s.frame_sets = sync.emitted();
            if let Some(last) = sets.last() {
                s.last_spread_ns = last.spread_ns;
            }
        }
        for mut set in sets {
            let t = Instant::now();
            // On the wall clock: the queue latency is measured from here.
            set.assembled = t;
            ring.push(set);
            blocked.set(blocked.get() + t.elapsed());
        }
    };
    loop {
        match rx.recv_timeout(Duration::from_millis(5)) {
            Ok(Delivery::Frame(c, frame, captured, lost)) => {
                sync.lost(c, lost);
                let sets = sync.push(c, frame, captured, clock());
                forward(sets, &sync);
            }
            Ok(Delivery::Lost(c, lost)) => {
                sync.lost(c, lost);
                shared.lock().sync = sync.stats();
            }
            Ok(Delivery::End(c, lost)) => {
                sync.lost(c, lost);
                let sets = sync.end_camera(c, clock());
                forward(sets, &sync);
                shared.lock().sync = sync.stats();
            }
            Err(RecvTimeoutError::Timeout) => {
                let sets = sync.poll(clock());
                forward(sets, &sync);
            }
            Err(RecvTimeoutError::Disconnected) => break,
        }
    }
    let sets = sync.finish(clock());
    forward(sets, &sync);
    shared.lock().sync = sync.stats();
    // Dropping the ring's producer lets the workers drain and stop.
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Decode the frames of `synced` still encoded (JPEG frames travel encoded
/// up to here, so the sets the ring dropped were never decoded); a frame
/// that fails is left out of its set and counted as its camera's bad frame
/// (it was counted nowhere else: sync had it in this set).
fn decode_set(synced: &mut SyncedSet, shared: &Shared) {
    let frames: Vec<Option<usize>> = synced
        .set
        .frames
        .iter()
        .map(|f| f.as_ref().map(|f| f.frame))
        .collect();
    let failed = synced.set.decode();
    if failed.is_empty() {
        return;
    }
    let mut s = shared.lock();
    for (c, e) in failed {
        let k = &mut s.capture[c];
        k.bad += 1;
        let message = format!(
            "camera {}, frame {}: {e}; frame skipped",
            k.name,
            frames[c].unwrap_or_default()
        );
        tracing::warn!("{message}");
        k.last_error = Some(message);
    }
}

/// Take frame sets from the ring, decode them and run the stages on them.
pub(super) fn run_worker(rx: &Receiver<SyncedSet>, worker: &FrameWorker, shared: &Shared) {
    for mut synced in rx.iter() {
        let started = Instant::now();
        let queue_ms = ms(started.saturating_duration_since(synced.assembled));
        // A set already short of cameras is skipped undecoded.
        if synced.set.present() >= 2 {
            decode_set(&mut synced, shared);
        }
        if synced.set.present() < 2 {
            let mut s = shared.lock();
            s.skipped += 1;
            s.queue.add(queue_ms);
            continue;
        }
        if !shared.run_stages {
            for tap in &shared.taps {
                tap.frame_set(&synced.set, None);
            }
            let done = Instant::now();
            let mut s = shared.lock();
            s.queue.add(queue_ms);
            s.processed += 1;
            s.first_done.get_or_insert(done);
            s.last_done = Some(done);
            s.throughput.tick(done);
            s.end_to_end
                .add(ms(done.saturating_duration_since(synced.captured)));
            continue;
        }
        let result = match worker.process_keeping(&synced.set) {
            Ok((out, products)) => {
                for tap in &shared.taps {
                    tap.frame_set(&synced.set, Some(&products));
                }
                Ok(out)
            }
            Err(e) => Err(e),
        };
        let done = Instant::now();
        let mut s = shared.lock();
        s.queue.add(queue_ms);
        match result {
            Ok(out) => {
                s.processed += 1;
                s.first_done.get_or_insert(done);
                s.last_done = Some(done);
                s.throughput.tick(done);
                s.segment.add(out.times.segment_s * 1e3);
                s.carve.add(out.times.carve_s * 1e3);
                s.surface.add(out.times.surface_s * 1e3);
                if let Some(t) = out.tips {
                    s.skeleton.add(out.times.skeleton_s * 1e3);
                    s.tips = Some(t);
                    *s.tip_histogram.entry(t).or_insert(0) += 1;
                }
                s.end_to_end
                    .add(ms(done.saturating_duration_since(synced.captured)));
            }
            Err(e) => {
                s.skipped += 1;
                tracing::warn!("{e}");
                s.last_error = Some(e.to_string());
            }
        }
    }
    shared.running_workers.fetch_sub(1, Ordering::SeqCst);
}
