//! Frame-set synchronization for live capture (DESIGN.md, data flow:
//! source -> sync): cameras deliver frames independently, each with its
//! capture timestamp; sync assembles them into [`FrameSet`]s by timestamp,
//! with the same rule as replay of a recorded session (docs/FORMATS.md section
//! 1, `source::replay`): a tick every `1 / fps` from the first timestamp
//! seen, and each camera contributes its frame nearest the tick within
//! half a frame period (`tick - T/2 <= t < tick + T/2`).
//!
//! A set is emitted as soon as every active camera has either contributed
//! or shown a later frame, or when it has waited `max_wait` of wall-clock
//! time since its first frame arrived: a late or missing camera is left out
//! of that set and counted, and never holds back the others. A frame that
//! arrives after its tick was emitted is late (counted, not processed; the
//! recorder still has it). A timestamp that goes backwards is counted and
//! the camera's clock re-based so that frame lands one period after the
//! previous one: a clock reset does not stall the camera for the rest of
//! the session. This is a plain state machine (no threads, no clock of its
//! own: callers pass `now`), so it is tested alone.
//!
//! Every frame a camera loses is counted once, under one cause. A frame
//! that capture discarded (sync's queue full, wrong size, unreadable) or
//! that the driver dropped (a gap in its sequence numbers) is reported with
//! [`FrameSync::lost`]; a late frame is counted here. Either explains the
//! set emitted without that camera, so that set is not counted again as
//! `missing`: `missing` is left for the sets a camera sat out for no known
//! reason (a stall without sequence numbers), and `absent` counts every set
//! emitted without the camera whatever the cause.

use crate::source::{CameraFrame, FrameSet};
use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};

/// Settings of [`FrameSync`].
#[derive(Debug, Clone, PartialEq)]
pub struct SyncConfig {
    /// Nominal frame rate, frames per second: the tick period is `1 / fps`.
    pub fps: f64,
    /// Longest wall-clock wait for a set's missing cameras after its first
    /// frame arrived (default two frame periods at 30 fps, 66 ms).
    pub max_wait: Duration,
    /// Most ticks held at once; beyond that the oldest is emitted whatever
    /// it lacks, so one stalled camera cannot grow memory (default 16).
    pub max_pending: usize,
}

impl Default for SyncConfig {
    fn default() -> Self {
        Self {
            fps: 30.0,
            max_wait: Duration::from_millis(66),
            max_pending: 16,
        }
    }
}

/// What sync counted for one camera.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CameraSyncStats {
    /// Frames the camera delivered to sync.
    pub delivered: u64,
    /// Frames that went into an emitted set.
    pub used: u64,
    /// Frames that arrived after their tick's set was emitted.
    pub late: u64,
    /// Emitted sets this (active) camera had no frame for that no lost
    /// frame explains: neither a late frame nor one reported through
    /// [`FrameSync::lost`] (discarded by capture, dropped by the driver).
    /// Each is one frame lost for no known reason, so together with `late`
    /// and the causes reported to [`FrameSync::lost`] every lost frame is
    /// counted exactly once.
    pub missing: u64,
    /// Emitted sets this (active) camera had no frame for, whatever the
    /// cause (an effect, not a count of lost frames: not to be added to
    /// them).
    pub absent: u64,
    /// Frames discarded because a nearer frame of the same camera fell in
    /// the same tick window.
    pub duplicate: u64,
    /// Times the camera's timestamps went backwards (its clock was re-based).
    pub backwards: u64,
    /// Sum of |timestamp - tick| over used frames, nanoseconds (mean skew =
    /// `skew_sum_ns / used`).
    pub skew_sum_ns: u64,
    /// Largest |timestamp - tick| of a used frame, nanoseconds.
    pub skew_max_ns: u64,
    /// The camera's stream has ended: it no longer holds sets back.
    pub ended: bool,
}

impl CameraSyncStats {
    /// Mean |timestamp - tick| of the used frames, milliseconds (0 before
    /// any).
    pub fn mean_skew_ms(&self) -> f64 {
        if self.used == 0 {
            0.0
        } else {
            self.skew_sum_ns as f64 / self.used as f64 / 1e6
        }
    }
}

/// A frame set as sync emits it, with the wall-clock instants that
/// end-to-end latency is measured from.
#[derive(Debug, Clone)]
pub struct SyncedSet {
    /// The frame set: `index` is the tick number, `timestamp_ns` the tick.
    pub set: FrameSet,
    /// When the earliest of its frames left its camera (capture).
    pub captured: Instant,
    /// When sync emitted it.
    pub assembled: Instant,
    /// Largest minus smallest member timestamp, nanoseconds (the
    /// inter-camera spread of this set).
    pub spread_ns: u64,
}

#[derive(Debug)]
struct Pending {
    first_arrival: Instant,
    captured: Instant,
    members: Vec<Option<CameraFrame>>,
}

#[derive(Debug, Default)]
struct CameraState {
    /// Last raw timestamp seen.
    last_raw: Option<u64>,
    /// Added to raw timestamps (re-basing after backward jumps).
    offset: u64,
    /// Highest tick this camera delivered a frame for.
    latest_tick: Option<usize>,
    /// Ticks emitted without this camera that no lost frame explains yet,
    /// ascending (counted in `missing` until explained; at most
    /// [`MAX_HOLES`], the oldest are final).
    holes: VecDeque<usize>,
    /// Frames lost after `latest_tick` not yet matched to an emitted set.
    lost_open: u64,
    /// Frames lost between two delivered frames, not yet matched to an
    /// emitted set: (after this tick, before this tick, frames).
    lost_between: VecDeque<(Option<usize>, usize, u64)>,
    stats: CameraSyncStats,
}

/// Unexplained holes remembered per camera (about two minutes at 30 fps):
/// a lost frame reported later than that no longer explains one.
const MAX_HOLES: usize = 4096;

impl CameraState {
    /// Whether tick `k` lies after the camera's latest delivered frame.
    fn after_latest(&self, k: usize) -> bool {
        self.latest_tick.is_none_or(|l| k > l)
    }

    /// Tick `k` was emitted without this camera: explain it by a lost
    /// frame if one is known, else count it missing.
    fn absent_from(&mut self, k: usize) {
        self.stats.absent += 1;
        if let Some(r) = self
            .lost_between
            .iter_mut()
            .find(|(lo, hi, n)| *n > 0 && lo.is_none_or(|lo| k > lo) && k < *hi)
        {
            r.2 -= 1;
        } else if self.lost_open > 0 && self.after_latest(k) {
            self.lost_open -= 1;
        } else {
            self.stats.missing += 1;
            if self.holes.len() == MAX_HOLES {
                self.holes.pop_front();
            }
            self.holes.push_back(k);
        }
    }

    /// Whether a lost frame not yet matched to a set lies at tick `k`:
    /// reported lost between two delivered frames around `k`, or after the
    /// camera's latest delivered frame.
    fn has_lost_frame_for(&self, k: usize) -> bool {
        self.lost_between
            .iter()
            .any(|(lo, hi, n)| *n > 0 && lo.is_none_or(|lo| k > lo) && k < *hi)
            || (self.lost_open > 0 && self.after_latest(k))
    }

    /// A lost frame explains hole `k`: it is no longer missing.
    fn explain(&mut self, at: usize) {
        self.holes.remove(at);
        self.stats.missing -= 1;
    }
}

/// Assembles frame sets from independently delivered camera frames.
#[derive(Debug)]
pub struct FrameSync {
    config: SyncConfig,
    period_ns: f64,
    t0: Option<u64>,
    /// Lowest tick not yet emitted.
    next_tick: usize,
    pending: BTreeMap<usize, Pending>,
    cameras: Vec<CameraState>,
    emitted: u64,
}

impl FrameSync {
    /// Sync for `cameras` cameras (indices `0..cameras`, the session's
    /// camera order).
    pub fn new(cameras: usize, config: SyncConfig) -> Self {
        let fps = if config.fps.is_finite() && config.fps > 0.0 {
            config.fps
        } else {
            30.0
        };
        Self {
            period_ns: 1e9 / fps,
            config,
            t0: None,
            next_tick: 0,
            pending: BTreeMap::new(),
            cameras: (0..cameras).map(|_| CameraState::default()).collect(),
            emitted: 0,
        }
    }

    /// Per camera, what sync counted.
    pub fn stats(&self) -> Vec<CameraSyncStats> {
        self.cameras.iter().map(|c| c.stats.clone()).collect()
    }

    /// Sets emitted so far.
    pub fn emitted(&self) -> u64 {
        self.emitted
    }

    /// Ticks currently waiting for cameras.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    fn tick_ns(&self, k: usize) -> u64 {
        self.t0.unwrap_or(0) + (k as f64 * self.period_ns).round() as u64
    }

    /// Camera `camera` delivered `frame` (captured at wall-clock
    /// `captured`); `now` is the current instant. Returns the sets that are
    /// complete or due, in tick order. An unknown camera index is ignored.
    pub fn push(
        &mut self,
        camera: usize,
        mut frame: CameraFrame,
        captured: Instant,
        now: Instant,
    ) -> Vec<SyncedSet> {
        let period = self.period_ns;
        let Some(state) = self.cameras.get_mut(camera) else {
            return Vec::new();
        };
        state.stats.delivered += 1;
        let raw = frame.timestamp_ns;
        if let Some(last) = state.last_raw
            && raw < last
        {
            state.stats.backwards += 1;
            // Land this frame one period after the previous one.
            let previous = last + state.offset;
            state.offset = (previous + period.round() as u64).saturating_sub(raw);
            tracing::warn!(
                "camera {camera}: timestamp went backwards ({raw} ns after {last} ns); clock re-based"
            );
        }
        state.last_raw = Some(raw);
        let t = raw + state.offset;
        frame.timestamp_ns = t;
        let t0 = *self.t0.get_or_insert(t);
        if t + (period / 2.0) as u64 <= t0 {
            // Before the first tick's window: as late as can be.
            self.cameras[camera].stats.late += 1;
            return self.poll(now);
        }
        let k = ((t - t0.min(t)) as f64 / period + 0.5).floor() as usize;
        let k = if t < t0 { 0 } else { k };
        let state = &mut self.cameras[camera];
        if state.lost_open > 0 && state.after_latest(k) {
            // The frames lost since the previous one lie before this one.
            state
                .lost_between
                .push_back((state.latest_tick, k, state.lost_open));
            state.lost_open = 0;
        }
        state.latest_tick = Some(state.latest_tick.map_or(k, |l| l.max(k)));
        if k < self.next_tick {
            state.stats.late += 1;
            // Its set went without it: that absence is this late frame.
            if let Ok(at) = state.holes.binary_search(&k) {
                state.explain(at);
            }
            return self.poll(now);
        }
        let tick = self.tick_ns(k);
        let n = self.cameras.len();
        let entry = self.pending.entry(k).or_insert_with(|| Pending {
            first_arrival: now,
            captured,
            members: vec![None; n],
        });
        entry.captured = entry.captured.min(captured);
        let slot = &mut entry.members[camera];
        match slot {
            Some(old) if old.timestamp_ns.abs_diff(tick) <= t.abs_diff(tick) => {
                self.cameras[camera].stats.duplicate += 1;
            }
            Some(_) => {
                *slot = Some(frame);
                self.cameras[camera].stats.duplicate += 1;
            }
            None => *slot = Some(frame),
        }
        self.poll(now)
    }

    /// Camera `camera` lost `frames` frames after the last one it delivered
    /// to sync (capture discarded them, or the driver dropped them: a gap
    /// in its sequence numbers): each explains one set emitted without the
    /// camera after that frame, earliest first, so that set is not also
    /// counted `missing`. The caller counts the frames under their cause.
    /// An unknown camera index is ignored.
    pub fn lost(&mut self, camera: usize, frames: u64) {
        let Some(state) = self.cameras.get_mut(camera) else {
            return;
        };
        if frames == 0 {
            return;
        }
        let mut left = frames;
        let first = state.holes.partition_point(|&h| !state.after_latest(h));
        while left > 0 && first < state.holes.len() {
            state.explain(first);
            left -= 1;
        }
        state.lost_open += left;
    }

    /// Camera `camera`'s stream ended: it no longer holds sets back.
    pub fn end_camera(&mut self, camera: usize, now: Instant) -> Vec<SyncedSet> {
        if let Some(c) = self.cameras.get_mut(camera) {
            c.stats.ended = true;
        }
        self.poll(now)
    }

    /// Emit the sets that are complete or have waited `max_wait`.
    pub fn poll(&mut self, now: Instant) -> Vec<SyncedSet> {
        let mut out = Vec::new();
        while let Some((&k, p)) = self.pending.iter().next() {
            let complete = self.cameras.iter().enumerate().all(|(c, s)| {
                s.stats.ended || p.members[c].is_some() || s.latest_tick.is_some_and(|l| l > k)
            });
            let due = now.saturating_duration_since(p.first_arrival) >= self.config.max_wait;
            let crowded = self.pending.len() > self.config.max_pending.max(1);
            if !(complete || due || crowded) {
                break;
            }
            out.push(self.emit(k, now));
        }
        out
    }

    /// Emit everything still pending (end of capture).
    pub fn finish(&mut self, now: Instant) -> Vec<SyncedSet> {
        let ticks: Vec<usize> = self.pending.keys().copied().collect();
        ticks.into_iter().map(|k| self.emit(k, now)).collect()
    }

    fn emit(&mut self, k: usize, now: Instant) -> SyncedSet {
        let p = self.pending.remove(&k).expect("pending tick");
        let tick = self.tick_ns(k);
        let (mut lo, mut hi) = (u64::MAX, 0u64);
        for (c, m) in p.members.iter().enumerate() {
            let s = &mut self.cameras[c].stats;
            match m {
                Some(f) => {
                    s.used += 1;
                    let skew = f.timestamp_ns.abs_diff(tick);
                    s.skew_sum_ns += skew;
                    s.skew_max_ns = s.skew_max_ns.max(skew);
                    lo = lo.min(f.timestamp_ns);
                    hi = hi.max(f.timestamp_ns);
                }
                // A camera that ended is no longer expected, unless it
                // lost this set's frame before it ended (capture discarded
                // its last frames when sync's queue was full): that set
                // went without it like any other.
                None if !s.ended || self.cameras[c].has_lost_frame_for(k) => {
                    self.cameras[c].absent_from(k)
                }
                None => {}
            }
        }
        self.next_tick = k + 1;
        for c in &mut self.cameras {
            // No set is emitted before `next_tick` any more.
            while c.lost_between.front().is_some_and(|r| r.1 <= k + 1) {
                c.lost_between.pop_front();
            }
        }
        self.emitted += 1;
        SyncedSet {
            set: FrameSet {
                index: k,
                timestamp_ns: tick,
                frames: p.members,
            },
            captured: p.captured,
            assembled: now,
            spread_ns: hi.saturating_sub(lo),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::RgbImage;
    use std::sync::Arc;

    const T: u64 = 33_333_333;

    fn frame(ts: u64) -> CameraFrame {
        CameraFrame {
            image: Arc::new(RgbImage::new(1, 1)).into(),
            frame: 0,
            timestamp_ns: ts,
            sequence: None,
            jpeg: None,
        }
    }

    fn sync(cameras: usize) -> FrameSync {
        FrameSync::new(cameras, SyncConfig::default())
    }

    #[test]
    fn a_set_is_emitted_as_soon_as_every_camera_delivered() {
        let mut s = sync(3);
        let now = Instant::now();
        assert!(s.push(0, frame(1_000), now, now).is_empty());
        assert!(s.push(1, frame(2_000_000), now, now).is_empty());
        let out = s.push(2, frame(500), now, now);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].set.index, 0);
        assert_eq!(out[0].set.present(), 3);
        assert_eq!(out[0].spread_ns, 2_000_000 - 500);
    }

    #[test]
    fn frames_go_to_the_nearest_tick_within_half_a_period() {
        let mut s = sync(2);
        let now = Instant::now();
        s.push(0, frame(0), now, now);
        s.push(1, frame(0), now, now);
        // 0.6 T rounds to tick 1, 1.4 T too; 1.6 T is tick 2.
        let a = s.push(0, frame(T * 6 / 10), now, now);
        assert!(a.is_empty());
        let b = s.push(1, frame(T * 14 / 10), now, now);
        assert_eq!(b.len(), 1);
        assert_eq!(b[0].set.index, 1);
        let ts: Vec<u64> = b[0]
            .set
            .frames
            .iter()
            .map(|f| f.as_ref().unwrap().timestamp_ns)
            .collect();
        assert_eq!(ts, vec![T * 6 / 10, T * 14 / 10]);
    }

    #[test]
    fn a_missing_camera_never_blocks_the_others_and_is_counted() {
        let mut s = sync(3);
        let t = Instant::now();
        s.push(0, frame(0), t, t);
        s.push(1, frame(0), t, t);
        assert!(
            s.poll(t + Duration::from_millis(10)).is_empty(),
            "still waiting"
        );
        let out = s.poll(t + Duration::from_millis(70));
        assert_eq!(out.len(), 1, "emitted at the deadline without camera 2");
        assert_eq!(out[0].set.present(), 2);
        assert!(out[0].set.frames[2].is_none());
        assert_eq!(s.stats()[2].missing, 1);
        // Its frame arriving now is late: counted, not processed; the set
        // it sat out is that late frame, not a second loss.
        assert!(
            s.push(2, frame(10), t, t + Duration::from_millis(80))
                .is_empty()
        );
        assert_eq!(s.stats()[2].late, 1);
        assert_eq!(s.stats()[2].missing, 0, "one lost frame, counted once");
        assert_eq!(s.stats()[2].absent, 1);
    }

    /// Camera 1 delivers ticks 0 and 3; its frames of ticks 1 and 2 were
    /// lost before sync (the driver dropped them, or capture discarded them)
    /// and are reported with `lost` before the frame of tick 3.
    fn two_lost_frames(report_late: bool) -> FrameSync {
        let mut s = sync(2);
        let t = Instant::now();
        s.push(0, frame(0), t, t);
        s.push(1, frame(0), t, t);
        s.push(0, frame(T), t, t);
        s.push(0, frame(2 * T), t, t);
        s.push(0, frame(3 * T), t, t);
        if report_late {
            // Ticks 1 and 2 go out at the deadline before the report comes.
            let out = s.poll(t + Duration::from_millis(100));
            assert_eq!(out.len(), 3, "ticks 1, 2 and 3 are due");
            assert_eq!(s.stats()[1].missing, 3, "unexplained so far");
        }
        s.lost(1, 2);
        s.push(1, frame(3 * T), t, t + Duration::from_millis(100));
        s
    }

    #[test]
    fn frames_lost_before_sync_explain_the_sets_without_the_camera_once() {
        let s = two_lost_frames(false);
        assert_eq!(s.emitted(), 4);
        let c = &s.stats()[1];
        assert_eq!(c.absent, 2, "ticks 1 and 2 went without camera 1");
        assert_eq!(
            c.missing, 0,
            "both are the two lost frames: not counted twice"
        );
        assert_eq!(c.late, 0);
    }

    #[test]
    fn lost_frames_reported_after_their_sets_went_out_still_explain_them() {
        let s = two_lost_frames(true);
        let c = &s.stats()[1];
        assert_eq!(c.absent, 3);
        assert_eq!(c.late, 1, "its frame of tick 3 came after the deadline");
        assert_eq!(
            c.missing, 0,
            "ticks 1-2 are the lost frames, tick 3 the late one"
        );
    }

    #[test]
    fn frames_lost_just_before_a_camera_ends_still_leave_their_sets_without_it() {
        // Camera 1 delivers tick 0, loses its frames of ticks 1 and 2 (sync's
        // queue full), and its stream ends; camera 0 delivers all three.
        let mut s = sync(2);
        let t = Instant::now();
        s.push(0, frame(0), t, t);
        s.push(1, frame(0), t, t);
        s.push(0, frame(T), t, t);
        s.push(0, frame(2 * T), t, t);
        s.lost(1, 2);
        let mut out = s.end_camera(1, t);
        out.extend(s.finish(t));
        assert_eq!(s.emitted(), 3);
        let c = &s.stats()[1];
        assert_eq!((c.used, c.absent), (1, 2), "ticks 1 and 2 went without it");
        assert_eq!(c.missing, 0, "the two lost frames, counted once");
        // Its frames are each in one set or lost once: used + lost = 3.
        assert_eq!(s.emitted() - c.absent + 2, 3);
        // A camera that simply ended is not absent from the later sets.
        let mut s = sync(2);
        s.push(0, frame(0), t, t);
        s.push(1, frame(0), t, t);
        s.end_camera(1, t);
        s.push(0, frame(T), t, t);
        s.finish(t);
        assert_eq!((s.stats()[1].absent, s.stats()[1].missing), (0, 0));
    }

    #[test]
    fn a_lost_frame_explains_only_sets_after_the_cameras_last_frame() {
        let mut s = sync(2);
        let t = Instant::now();
        s.push(0, frame(0), t, t);
        // Camera 1 sits out tick 0 for no known reason, delivers tick 1...
        s.push(0, frame(T), t, t);
        s.push(1, frame(T), t, t);
        assert_eq!(s.stats()[1].missing, 1);
        // ...then loses a frame: that cannot be the absence at tick 0.
        s.lost(1, 1);
        assert_eq!(s.stats()[1].missing, 1);
        s.push(0, frame(2 * T), t, t);
        s.push(0, frame(3 * T), t, t);
        let out = s.poll(t + Duration::from_millis(100));
        assert_eq!(out.len(), 2);
        let c = &s.stats()[1];
        assert_eq!((c.absent, c.missing), (3, 2), "tick 2 is the lost frame");
    }

    #[test]
    fn a_later_frame_completes_the_previous_tick_for_that_camera() {
        let mut s = sync(2);
        let t = Instant::now();
        s.push(0, frame(0), t, t);
        // Camera 1 skipped tick 0 and delivered tick 1: tick 0 is complete.
        let out = s.push(1, frame(T), t, t);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].set.index, 0);
        assert_eq!(s.stats()[1].missing, 1);
    }

    #[test]
    fn an_ended_camera_no_longer_holds_sets_back() {
        let mut s = sync(2);
        let t = Instant::now();
        s.push(0, frame(0), t, t);
        let out = s.end_camera(1, t);
        assert_eq!(out.len(), 1);
        let out = s.push(0, frame(T), t, t);
        assert_eq!(out.len(), 1, "one camera left: every frame is a set");
        assert_eq!(s.stats()[1].missing, 0, "an ended camera is not missing");
        assert!(s.stats()[1].ended);
    }

    #[test]
    fn timestamps_jumping_backwards_are_counted_and_rebased() {
        let mut s = sync(1);
        let t = Instant::now();
        for k in 0..5 {
            assert_eq!(s.push(0, frame(10 * T + k * T), t, t).len(), 1);
        }
        // The clock jumps back 10 periods.
        let out = s.push(0, frame(0), t, t);
        assert_eq!(s.stats()[0].backwards, 1);
        assert_eq!(out.len(), 1, "the frame is still used");
        assert_eq!(out[0].set.index, 5, "one period after the previous frame");
        let out = s.push(0, frame(T), t, t);
        assert_eq!(out[0].set.index, 6, "and the camera keeps going");
        assert_eq!(s.stats()[0].late, 0);
    }

    #[test]
    fn two_frames_in_one_window_keep_the_nearer() {
        let mut s = sync(2);
        let t = Instant::now();
        s.push(0, frame(0), t, t);
        s.push(1, frame(T * 4 / 10), t, t); // tick 0 complete
        // Both in tick 1's window, in capture order: the second is nearer.
        s.push(0, frame(T * 7 / 10), t, t);
        s.push(0, frame(T + T / 10), t, t);
        let out = s.push(1, frame(T), t, t);
        assert_eq!(out.len(), 1);
        let f0 = out[0].set.frames[0].as_ref().unwrap();
        assert_eq!(f0.timestamp_ns, T + T / 10);
        assert_eq!(s.stats()[0].duplicate, 1);
    }

    #[test]
    fn a_stalled_tick_cannot_grow_memory() {
        let mut s = FrameSync::new(
            2,
            SyncConfig {
                max_wait: Duration::from_secs(3600),
                max_pending: 4,
                ..SyncConfig::default()
            },
        );
        let t = Instant::now();
        // Camera 1 never delivers, camera 0 races ahead one tick at a time
        // but is behind camera 1's (absent) frames: only the bound emits.
        s.push(1, frame(0), t, t);
        for k in 1..100 {
            s.push(1, frame(k * T), t, t);
            assert!(s.pending() <= 5);
        }
        assert!(s.emitted() >= 94);
    }
}
