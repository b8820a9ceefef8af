//! V4L2 frame sequence numbers made continuous. The driver numbers the
//! buffers it fills (`v4l2_buffer.sequence`, 32 bits) and skips a number
//! for every frame it had no free buffer for, so a gap is a dropped frame
//! (the capture thread counts `sequence` gaps). The number wraps at 2^32
//! and restarts at 0 when a camera is reopened; [`SequenceTracker`] turns
//! it into one increasing 64-bit sequence per camera for the whole session,
//! with the frames lost while the camera was away counted as a gap.

/// Turns a camera's raw 32-bit sequence numbers into a session-long one.
#[derive(Debug, Clone, Default)]
pub struct SequenceTracker {
    last_raw: Option<u32>,
    last: Option<u64>,
    offset: u64,
    /// Frames lost before the next raw number (a reopen), if pending.
    restart: Option<u64>,
}

impl SequenceTracker {
    /// A tracker that has seen nothing yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// The session sequence of the frame the driver numbered `raw`.
    pub fn next(&mut self, raw: u32) -> u64 {
        if let Some(lost) = self.restart.take() {
            // After a reopen the driver counts from 0 again: continue after
            // the last frame, with the lost frames as a gap.
            let base = self.last.map_or(0, |l| l + 1 + lost);
            self.offset = base.saturating_sub(raw as u64);
        } else if let Some(l) = self.last_raw
            && raw < l
        {
            if l - raw > u32::MAX / 2 {
                // Wrapped around 2^32.
                self.offset += 1 << 32;
            } else {
                // The driver restarted its count by itself: one step on.
                self.offset = self.last.map_or(0, |v| v + 1).saturating_sub(raw as u64);
            }
        }
        self.last_raw = Some(raw);
        let seq = self.offset + raw as u64;
        self.last = Some(seq);
        seq
    }

    /// The camera was closed and is being reopened after `lost` frames'
    /// worth of time: the next frame continues the sequence after a gap of
    /// `lost`.
    pub fn reopened(&mut self, lost: u64) {
        self.restart = Some(lost);
    }
}

/// Frames a camera at `fps` would have delivered in `seconds` (rounded
/// down): the gap a reconnect leaves.
pub fn frames_in(seconds: f64, fps: f64) -> u64 {
    if seconds.is_finite() && fps.is_finite() && seconds > 0.0 && fps > 0.0 {
        (seconds * fps).floor() as u64
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gaps as the capture thread counts them.
    fn gaps(seqs: &[u64]) -> u64 {
        seqs.windows(2).map(|w| w[1].saturating_sub(w[0] + 1)).sum()
    }

    #[test]
    fn a_skipped_number_is_one_dropped_frame() {
        let mut t = SequenceTracker::new();
        let s: Vec<u64> = [5, 6, 8, 9, 12].iter().map(|&r| t.next(r)).collect();
        assert_eq!(s, [5, 6, 8, 9, 12]);
        assert_eq!(gaps(&s), 3);
    }

    #[test]
    fn the_32_bit_wrap_is_not_a_drop() {
        let mut t = SequenceTracker::new();
        let s: Vec<u64> = [u32::MAX - 1, u32::MAX, 0, 1]
            .iter()
            .map(|&r| t.next(r))
            .collect();
        assert!(s.windows(2).all(|w| w[1] == w[0] + 1), "{s:?}");
        assert_eq!(gaps(&s), 0);
    }

    #[test]
    fn a_reopened_camera_continues_after_the_frames_it_lost() {
        let mut t = SequenceTracker::new();
        let mut s: Vec<u64> = (100..103).map(|r| t.next(r)).collect();
        // Away for 2 s at 30 fps, then the driver counts from 0.
        t.reopened(frames_in(2.0, 30.0));
        s.extend((0..3).map(|r| t.next(r)));
        assert_eq!(s, [100, 101, 102, 163, 164, 165]);
        assert_eq!(gaps(&s), 60);
    }

    #[test]
    fn a_driver_that_restarts_its_count_is_not_counted_as_drops_or_backwards() {
        let mut t = SequenceTracker::new();
        let s: Vec<u64> = [40, 41, 0, 1].iter().map(|&r| t.next(r)).collect();
        assert_eq!(s, [40, 41, 42, 43]);
    }

    #[test]
    fn frames_in_a_bad_interval_are_none() {
        assert_eq!(frames_in(1.0, 30.0), 30);
        assert_eq!(frames_in(-1.0, 30.0), 0);
        assert_eq!(frames_in(f64::NAN, 30.0), 0);
    }
}
