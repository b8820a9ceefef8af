//! Replay of a recorded session directory as a [`FrameSource`]
//! (docs/FORMATS.md section 1).
//!
//! Without `timestamps.csv` the cameras are synchronous: frame set `i` is
//! frame `i` of every camera, at nominal time `i / fps`. With it, each
//! camera's `i` is its own capture counter and frame sets are formed by
//! timestamp, as live: a tick every `1 / fps` from the first timestamp, and
//! each camera contributes the frame nearest the tick within half a frame
//! period (`tick - T/2 <= t < tick + T/2`), otherwise nothing. A frame that
//! was dropped (no file) is `None` in its set. Frame sets with fewer than 2
//! cameras are still yielded; the pipeline skips and reports them. With
//! timestamps, only ticks that some camera's frame falls in are frame sets
//! (the plan is as large as the file, whatever the stamps span), and when
//! two frames of one camera fall in one tick the farther one is discarded,
//! counted ([`ReplaySource::discarded_frames`]) and warned about.

use super::{CameraFrame, FrameSet, FrameSource, SourceError, nominal_timestamp_ns};
use crate::geometry::Camera;
use crate::session::{Session, TIMESTAMPS_FILE};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::ops::Range;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How to replay a session.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReplayOptions {
    /// Sleep between frame sets to keep the session's frame rate (as live);
    /// default false (as fast as frames decode).
    pub pace: bool,
    /// Leave out the frame sets of the manifest's `empty_frames`; default
    /// true (docs/FORMATS.md: they are never processed). Like `frames`, this
    /// applies to frame set indices: with timestamps.csv, the tick index.
    pub skip_empty_frames: bool,
    /// Only frame sets whose index lies in this range; default all.
    pub frames: Option<Range<usize>>,
    /// Treat a frame that cannot be read (truncated or corrupt file) as
    /// dropped by its camera, warn and record it ([`ReplaySource::unreadable`]),
    /// instead of failing; default false (the error names camera, frame
    /// and file).
    pub unreadable_as_dropped: bool,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            pace: false,
            skip_empty_frames: true,
            frames: None,
            unreadable_as_dropped: false,
        }
    }
}

/// A recorded frame that could not be read, replayed as dropped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnreadableFrame {
    /// Camera name.
    pub camera: String,
    /// The camera's frame index.
    pub frame: usize,
    /// Why (file and cause).
    pub message: String,
}

/// Which recorded frame a camera contributes to a frame set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Member {
    /// The camera's frame index (file name).
    frame: usize,
    /// Its capture time, ns.
    timestamp_ns: u64,
    /// Its driver sequence number.
    sequence: Option<u64>,
}

/// A frame set before decoding.
#[derive(Debug, Clone, PartialEq)]
struct PlannedSet {
    index: usize,
    timestamp_ns: u64,
    members: Vec<Option<Member>>,
}

/// The frame sets to replay, in order.
#[derive(Debug, Clone, PartialEq)]
enum Plan {
    /// Frame set `i` = frame `i` of every camera (no timestamps.csv): only
    /// the set indices are stored, members are looked up when needed.
    ByIndex(Vec<usize>),
    /// Frame sets formed by timestamp.
    ByTimestamp(Vec<PlannedSet>),
}

impl Plan {
    fn len(&self) -> usize {
        match self {
            Plan::ByIndex(v) => v.len(),
            Plan::ByTimestamp(v) => v.len(),
        }
    }

    fn retain(&mut self, keep: impl Fn(usize) -> bool) {
        match self {
            Plan::ByIndex(v) => v.retain(|&i| keep(i)),
            Plan::ByTimestamp(v) => v.retain(|s| keep(s.index)),
        }
    }

    /// The `k`-th set of the plan.
    fn get(&self, k: usize, session: &Session) -> Option<PlannedSet> {
        match self {
            Plan::ByIndex(v) => v.get(k).map(|&i| indexed_set(session, i)),
            Plan::ByTimestamp(v) => v.get(k).cloned(),
        }
    }
}

/// Replays a [`Session`] frame set by frame set, decoding the images of a
/// set in parallel.
#[derive(Debug)]
pub struct ReplaySource {
    session: Session,
    cameras: Vec<Camera>,
    plan: Plan,
    /// Per camera: frames discarded because a nearer frame of the same
    /// camera fell in the same tick window.
    discarded: Vec<usize>,
    next: usize,
    pace: bool,
    /// See [`ReplayOptions::unreadable_as_dropped`].
    unreadable_as_dropped: bool,
    /// Frames that could not be read and were dropped.
    unreadable: Vec<UnreadableFrame>,
    /// Wall-clock start and session time of the first set yielded (pacing).
    clock: Option<(Instant, u64)>,
}

/// Frame set `i` = frame `i` of every camera (no timestamps.csv).
fn indexed_set(session: &Session, i: usize) -> PlannedSet {
    let timestamp_ns = nominal_timestamp_ns(i, session.fps());
    PlannedSet {
        index: i,
        timestamp_ns,
        members: (0..session.camera_count())
            .map(|c| {
                session.has_frame(c, i).then_some(Member {
                    frame: i,
                    timestamp_ns,
                    sequence: None,
                })
            })
            .collect(),
    }
}

/// Frame sets formed by timestamp (timestamps.csv present), only for the
/// ticks some frame falls in, and per camera the number of frames
/// discarded for a nearer one in the same tick.
fn plan_by_timestamp(session: &Session) -> (Vec<PlannedSet>, Vec<usize>) {
    let cameras = session.camera_count();
    let mut discarded = vec![0; cameras];
    let Some(ts) = session.timestamps() else {
        return (Vec::new(), discarded);
    };
    let (Some(t0), Some(t1)) = (ts.first_ns(), ts.last_ns()) else {
        return (Vec::new(), discarded);
    };
    let period = 1e9 / session.fps();
    // The tick whose half-open window [tick - T/2, tick + T/2) holds t.
    let tick_of = |t: u64| ((t - t0) as f64 / period + 0.5).floor() as usize;
    let tick_ns = |k: usize| t0.saturating_add((k as f64 * period).round() as u64);
    let listed = (0..cameras).map(|c| ts.camera(c).len()).max().unwrap_or(0);
    let span = tick_of(t1).saturating_add(1);
    if span > 10 * listed.max(1) {
        let stamps = (0..cameras).flat_map(|c| ts.camera(c).iter().map(move |s| (c, s)));
        let name = |(c, s): (usize, &crate::session::FrameTimestamp)| {
            format!(
                "camera {:?} frame {} at {} ns",
                session.camera_name(c),
                s.frame,
                s.timestamp_ns
            )
        };
        let first = stamps.clone().min_by_key(|(_, s)| s.timestamp_ns).map(name);
        let last = stamps.max_by_key(|(_, s)| s.timestamp_ns).map(name);
        tracing::warn!(
            "{TIMESTAMPS_FILE}: the timestamps span {span} frame periods but a camera lists at \
             most {listed} frames; is a timestamp wrong? earliest: {}, latest: {}",
            first.unwrap_or_default(),
            last.unwrap_or_default()
        );
    }
    let mut plan: BTreeMap<usize, PlannedSet> = BTreeMap::new();
    for (c, discarded) in discarded.iter_mut().enumerate() {
        let mut unstamped = session.frames_present(c);
        for s in ts.camera(c) {
            if !session.has_frame(c, s.frame) {
                continue; // listed but dropped on the way to disk
            }
            unstamped -= 1;
            let k = tick_of(s.timestamp_ns);
            let set = plan.entry(k).or_insert_with(|| PlannedSet {
                index: k,
                timestamp_ns: tick_ns(k),
                members: vec![None; cameras],
            });
            let member = Member {
                frame: s.frame,
                timestamp_ns: s.timestamp_ns,
                sequence: s.sequence,
            };
            let distance = |m: &Member| m.timestamp_ns.abs_diff(set.timestamp_ns);
            // Two frames of one camera in one window: keep the nearer.
            let lost = match set.members[c] {
                Some(old) if distance(&old) <= distance(&member) => member,
                Some(old) => {
                    set.members[c] = Some(member);
                    old
                }
                None => {
                    set.members[c] = Some(member);
                    continue;
                }
            };
            *discarded += 1;
            tracing::warn!(
                "camera {:?}: frame {} is discarded: frame {} is nearer the tick of frame set {k} \
                 (both fall in its window)",
                session.camera_name(c),
                lost.frame,
                set.members[c].map_or(0, |m| m.frame),
            );
        }
        if unstamped > 0 {
            tracing::warn!(
                "camera {:?}: {unstamped} frames have no line in timestamps.csv and are not replayed",
                session.camera_name(c)
            );
        }
    }
    (plan.into_values().collect(), discarded)
}

impl ReplaySource {
    /// Replay `session` (which must be calibrated) with `options`.
    pub fn new(session: Session, options: ReplayOptions) -> Result<Self, SourceError> {
        let cameras = session.cameras()?.to_vec();
        let (mut plan, discarded) = if session.timestamps().is_some() {
            let (sets, discarded) = plan_by_timestamp(&session);
            (Plan::ByTimestamp(sets), discarded)
        } else {
            (
                Plan::ByIndex((0..session.frame_count()).collect()),
                vec![0; session.camera_count()],
            )
        };
        plan.retain(|i| {
            !(options.skip_empty_frames && session.is_empty_frame(i))
                && options.frames.as_ref().is_none_or(|r| r.contains(&i))
        });
        tracing::debug!(
            "replaying {} frame sets of {}",
            plan.len(),
            session.root().display()
        );
        Ok(Self {
            session,
            cameras,
            plan,
            discarded,
            next: 0,
            pace: options.pace,
            unreadable_as_dropped: options.unreadable_as_dropped,
            unreadable: Vec::new(),
            clock: None,
        })
    }

    /// The session being replayed.
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// The frame sets still to come, as (set index, the frame index each
    /// camera contributes or `None`), without decoding anything.
    pub fn planned(&self) -> impl Iterator<Item = (usize, Vec<Option<usize>>)> + '_ {
        (self.next..self.plan.len()).filter_map(|k| {
            let s = self.plan.get(k, &self.session)?;
            Some((
                s.index,
                s.members.iter().map(|m| m.map(|m| m.frame)).collect(),
            ))
        })
    }

    /// Per camera (in camera order), how many of its frames are not
    /// replayed because a nearer frame of the same camera fell in the same
    /// tick window (with timestamps.csv; always 0 without). Each is also
    /// warned about, naming camera and frame.
    pub fn discarded_frames(&self) -> &[usize] {
        &self.discarded
    }

    /// Frames that could not be read and were treated as dropped (with
    /// [`ReplayOptions::unreadable_as_dropped`]), in replay order.
    pub fn unreadable(&self) -> &[UnreadableFrame] {
        &self.unreadable
    }

    fn wait_for(&mut self, timestamp_ns: u64) {
        let (start, t_start) = *self.clock.get_or_insert((Instant::now(), timestamp_ns));
        let due = start + Duration::from_nanos(timestamp_ns.saturating_sub(t_start));
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
    }
}

impl FrameSource for ReplaySource {
    fn cameras(&self) -> &[Camera] {
        &self.cameras
    }

    fn fps(&self) -> f64 {
        self.session.fps()
    }

    fn remaining(&self) -> Option<usize> {
        Some(self.plan.len() - self.next)
    }

    fn next_frame_set(&mut self) -> Result<Option<FrameSet>, SourceError> {
        let Some(set) = self.plan.get(self.next, &self.session) else {
            return Ok(None);
        };
        self.next += 1;
        let session = &self.session;
        let frames = set
            .members
            .par_iter()
            .enumerate()
            .map(|(c, m)| {
                let Some(m) = m else { return Ok(None) };
                let image = session
                    .load_frame(c, m.frame)
                    .map_err(|e| SourceError::Frame {
                        camera: session.camera_name(c).to_string(),
                        frame: m.frame,
                        message: e.to_string(),
                    })?;
                Ok(image.map(|image| CameraFrame {
                    image: Arc::new(image).into(),
                    frame: m.frame,
                    timestamp_ns: m.timestamp_ns,
                    sequence: m.sequence,
                    jpeg: None,
                }))
            })
            .collect::<Vec<Result<_, SourceError>>>();
        let mut kept = Vec::with_capacity(frames.len());
        for frame in frames {
            match frame {
                Ok(f) => kept.push(f),
                Err(SourceError::Frame {
                    camera,
                    frame,
                    message,
                }) if self.unreadable_as_dropped => {
                    tracing::warn!(
                        "camera {camera}, frame {frame}: unreadable, dropped: {message}"
                    );
                    self.unreadable.push(UnreadableFrame {
                        camera,
                        frame,
                        message,
                    });
                    kept.push(None);
                }
                Err(e) => return Err(e),
            }
        }
        let frames = kept;
        if self.pace {
            self.wait_for(set.timestamp_ns);
        }
        Ok(Some(FrameSet {
            index: set.index,
            timestamp_ns: set.timestamp_ns,
            frames,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::testing;
    use crate::session::{FrameTimestamp, SessionWriter, TimestampRecord};

    fn replay(dir: &std::path::Path, options: ReplayOptions) -> ReplaySource {
        ReplaySource::new(Session::open(dir).unwrap(), options).unwrap()
    }

    fn drain(source: &mut ReplaySource) -> Vec<FrameSet> {
        let mut out = Vec::new();
        while let Some(set) = source.next_frame_set().unwrap() {
            out.push(set);
        }
        out
    }

    #[test]
    fn without_timestamps_set_i_is_frame_i_of_every_camera() {
        let dir = tempfile::tempdir().unwrap();
        testing::write(dir.path(), 3, 4);
        let mut source = replay(dir.path(), ReplayOptions::default());
        assert_eq!(source.cameras().len(), 3);
        assert_eq!(source.remaining(), Some(4));
        let sets = drain(&mut source);
        assert_eq!(source.remaining(), Some(0));
        assert_eq!(sets.len(), 4);
        for (i, set) in sets.iter().enumerate() {
            assert_eq!(set.index, i);
            assert_eq!(set.timestamp_ns, i as u64 * 100_000_000, "10 fps");
            for (c, frame) in set.frames.iter().enumerate() {
                let frame = frame.as_ref().unwrap();
                assert_eq!(testing::identify(&frame.pixels().unwrap()), (c, i));
            }
        }
    }

    #[test]
    fn a_dropped_frame_is_none_in_its_set() {
        let dir = tempfile::tempdir().unwrap();
        let w = testing::write(dir.path(), 3, 4);
        std::fs::remove_file(w.frame_path(1, 2).unwrap()).unwrap();
        let sets = drain(&mut replay(dir.path(), ReplayOptions::default()));
        assert!(sets[2].frames[1].is_none());
        assert_eq!(sets[2].present(), 2);
        assert_eq!(sets[1].present(), 3);
    }

    #[test]
    fn empty_frames_are_skipped_and_the_range_is_honoured() {
        let dir = tempfile::tempdir().unwrap();
        let mut manifest = testing::manifest(2, Some(6));
        manifest.session.empty_frames = Some([0, 1]);
        let w = SessionWriter::create(dir.path(), &manifest, &testing::calibration(2)).unwrap();
        for c in 0..2 {
            for f in 0..6 {
                w.write_frame(c, f, &testing::image(c, f)).unwrap();
            }
        }
        let indices = |options| -> Vec<usize> {
            replay(dir.path(), options)
                .planned()
                .map(|(i, _)| i)
                .collect()
        };
        assert_eq!(indices(ReplayOptions::default()), [2, 3, 4, 5]);
        let kept = ReplayOptions {
            skip_empty_frames: false,
            frames: Some(1..3),
            ..ReplayOptions::default()
        };
        assert_eq!(indices(kept), [1, 2]);
        let both = ReplayOptions {
            frames: Some(1..4),
            ..ReplayOptions::default()
        };
        assert_eq!(indices(both), [2, 3]);
    }

    #[test]
    fn with_timestamps_frame_sets_are_formed_by_time() {
        // 10 fps: ticks every 100 ms from the first timestamp (t0 = 1 s).
        // cam00 is on time; cam01 starts a frame late and jitters by 30 ms;
        // cam02 runs 45 ms late: still within half a period of its tick.
        // cam01's frame 2 lands 60 ms after tick 3 and so belongs to tick 4.
        let dir = tempfile::tempdir().unwrap();
        let w = testing::write(dir.path(), 3, 4);
        let ms = 1_000_000u64;
        let t0 = 1_000 * ms;
        let stamps: [&[u64]; 3] = [
            &[0, 100, 200, 300],
            &[130, 170, 360, 470],
            &[45, 145, 245, 345],
        ];
        let mut records = Vec::new();
        for (c, times) in stamps.iter().enumerate() {
            for (frame, &t) in times.iter().enumerate() {
                records.push(TimestampRecord {
                    camera: format!("cam{c:02}"),
                    stamp: FrameTimestamp {
                        frame,
                        timestamp_ns: t0 + t * ms,
                        sequence: Some(frame as u64),
                    },
                });
            }
        }
        w.write_timestamps(&records).unwrap();
        let mut source = replay(dir.path(), ReplayOptions::default());
        let plan: Vec<(usize, Vec<Option<usize>>)> = source.planned().collect();
        assert_eq!(
            plan,
            vec![
                (0, vec![Some(0), None, Some(0)]),
                // cam01: 130 ms -> tick 1, 170 ms -> tick 2 (windows are
                // [tick - 50 ms, tick + 50 ms)).
                (1, vec![Some(1), Some(0), Some(1)]),
                (2, vec![Some(2), Some(1), Some(2)]),
                (3, vec![Some(3), None, Some(3)]),
                (4, vec![None, Some(2), None]),
                (5, vec![None, Some(3), None]),
            ]
        );
        let sets = drain(&mut source);
        assert_eq!(sets[3].timestamp_ns, t0 + 300 * ms);
        let late = sets[1].frames[1].as_ref().unwrap();
        assert_eq!(testing::identify(&late.pixels().unwrap()), (1, 0));
        assert_eq!((late.timestamp_ns, late.sequence), (t0 + 130 * ms, Some(0)));
        assert_eq!(
            (sets[1].index, late.frame),
            (1, 0),
            "the camera's own index"
        );
        assert_eq!(source.discarded_frames(), [0, 0, 0]);
    }

    /// Write `timestamps.csv` for `stamps[c][frame]` (ns).
    fn write_stamps(w: &SessionWriter, stamps: &[&[u64]]) {
        let mut records = Vec::new();
        for (c, times) in stamps.iter().enumerate() {
            for (frame, &t) in times.iter().enumerate() {
                records.push(TimestampRecord {
                    camera: format!("cam{c:02}"),
                    stamp: FrameTimestamp {
                        frame,
                        timestamp_ns: t,
                        sequence: Some(frame as u64),
                    },
                });
            }
        }
        w.write_timestamps(&records).unwrap();
    }

    #[test]
    fn one_wrong_timestamp_does_not_make_the_plan_span_the_epoch() {
        // Epoch-scale stamps at 10 fps, and one 0: the span is ~1.7e10
        // frame periods, the plan holds only the ticks with frames.
        let dir = tempfile::tempdir().unwrap();
        let w = testing::write(dir.path(), 2, 3);
        let t = 1_700_000_000_000_000_000u64;
        let ms = 1_000_000u64;
        write_stamps(
            &w,
            &[
                &[t, t + 100 * ms, t + 200 * ms],
                &[0, t + 100 * ms, t + 200 * ms],
            ],
        );
        let mut source = replay(dir.path(), ReplayOptions::default());
        let plan: Vec<Vec<Option<usize>>> = source.planned().map(|(_, m)| m).collect();
        assert_eq!(
            plan,
            [
                vec![None, Some(0)],
                vec![Some(0), None],
                vec![Some(1), Some(1)],
                vec![Some(2), Some(2)],
            ]
        );
        assert_eq!(source.remaining(), Some(4));
        let sets = drain(&mut source);
        assert_eq!(sets[3].present(), 2);
        assert!(sets[3].timestamp_ns.abs_diff(t + 200 * ms) < 1_000_000);
    }

    #[test]
    fn two_frames_of_one_camera_in_one_tick_keep_the_nearer_and_count_the_other() {
        // cam01's frames 1 (100 ms) and 2 (130 ms) both fall in tick 1.
        let dir = tempfile::tempdir().unwrap();
        let w = testing::write(dir.path(), 2, 4);
        let ms = 1_000_000u64;
        write_stamps(
            &w,
            &[
                &[0, 100 * ms, 200 * ms, 300 * ms],
                &[0, 100 * ms, 130 * ms, 300 * ms],
            ],
        );
        let source = replay(dir.path(), ReplayOptions::default());
        let plan: Vec<(usize, Vec<Option<usize>>)> = source.planned().collect();
        assert_eq!(plan[1], (1, vec![Some(1), Some(1)]));
        assert_eq!(plan[2], (2, vec![Some(2), None]));
        assert_eq!(source.discarded_frames(), [0, 1]);
    }

    #[test]
    fn with_timestamps_a_corrupt_frame_is_named_by_the_cameras_own_index() {
        // cam01 starts a frame late: its frame 0 is in frame set 1.
        let dir = tempfile::tempdir().unwrap();
        let w = testing::write(dir.path(), 2, 3);
        let ms = 1_000_000u64;
        write_stamps(
            &w,
            &[&[0, 100 * ms, 200 * ms], &[100 * ms, 200 * ms, 300 * ms]],
        );
        let mut source = replay(dir.path(), ReplayOptions::default());
        std::fs::write(w.frame_path(1, 0).unwrap(), b"not a png").unwrap();
        assert!(source.next_frame_set().unwrap().is_some());
        let msg = source.next_frame_set().unwrap_err().to_string();
        assert!(
            msg.starts_with("camera cam01, frame 0:") && msg.contains("000000.png"),
            "{msg}"
        );
    }

    #[test]
    fn paced_replay_yields_the_same_sets() {
        let dir = tempfile::tempdir().unwrap();
        testing::write(dir.path(), 2, 3);
        let paced = ReplayOptions {
            pace: true,
            ..ReplayOptions::default()
        };
        let sets = drain(&mut replay(dir.path(), paced));
        let indices: Vec<usize> = sets.iter().map(|s| s.index).collect();
        assert_eq!(indices, [0, 1, 2]);
    }

    #[test]
    fn an_uncalibrated_session_cannot_be_replayed() {
        let dir = tempfile::tempdir().unwrap();
        testing::write(dir.path(), 2, 2);
        std::fs::remove_file(dir.path().join(crate::session::CALIBRATION_FILE)).unwrap();
        let err = ReplaySource::new(Session::open(dir.path()).unwrap(), ReplayOptions::default())
            .unwrap_err();
        assert!(err.to_string().contains("calibration.toml"), "{err}");
    }

    #[test]
    fn a_corrupt_frame_is_an_error_naming_camera_and_frame() {
        let dir = tempfile::tempdir().unwrap();
        let w = testing::write(dir.path(), 2, 3);
        let mut source = replay(dir.path(), ReplayOptions::default());
        std::fs::write(w.frame_path(1, 1).unwrap(), b"not a png").unwrap();
        assert!(source.next_frame_set().unwrap().is_some());
        let msg = source.next_frame_set().unwrap_err().to_string();
        assert!(
            msg.contains("cam01") && msg.contains("frame 1") && msg.contains("000001.png"),
            "{msg}"
        );
    }
}
