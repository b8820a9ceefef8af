//! Marker identity: which detected blob is which marker of the wand.
//!
//! A three-marker wand's blobs ([`order_three`]): the middle one by its
//! place between the others on a line, the ends by the spacing along the
//! rod (the order of the markers plus their known spacings; the common
//! optical mocap wand).
//!
//! Within one camera over time ([`track_markers`]): which of a frame's two
//! detected (end) markers is the wand's marker 0 when the image alone
//! cannot say (two equal markers, Argus / easyWand style; Theriault et al.
//! 2014).
//!
//! Nearest-neighbour tracking of the two blobs from frame to frame, with a
//! constant-velocity prediction once a track has two frames: a frame
//! continues the previous frame's run when one assignment of its two
//! blobs to the predicted positions is clearly better than the other
//! ([`DECISIVE_RATIO`]), and its detection is reordered to match. A
//! missing detection, a skipped frame or an ambiguous assignment (the
//! markers' images close together, or a jump as large as their
//! separation) ends the run; the next detection starts a new run whose
//! labels are decided afresh. Within a run the labels agree; between runs
//! (and between cameras) the solver decides them from the epipolar
//! geometry ([`super::init`]) and the bundle adjustment.

use crate::geometry::Point2;

/// A frame continues its run when the better assignment's summed
/// distance to the predicted positions is under this fraction of the
/// other assignment's.
pub const DECISIVE_RATIO: f64 = 0.5;

/// A middle marker within this fraction of the rod's centre leaves the two
/// ends of a three-marker wand indistinguishable.
pub const SYMMETRIC_MIDDLE: f64 = 0.05;

/// Three blobs are on one line when the middle one is at most this
/// fraction of the ends' distance away from the line through them.
pub const MAX_BEND: f64 = 0.1;

/// The three blobs of a three-marker wand, `[first end, second end,
/// middle]` as indices into `centroids` (pixels): the middle is the blob
/// that adds least to the path between the other two, and must lie within
/// [`MAX_BEND`] of the line through them; the first end is the one whose
/// image distance to the middle, as a fraction of the ends' distance, is
/// nearer `middle_fraction` (the middle marker's place along the rod from
/// marker 0, 0 to 1; within [`SYMMETRIC_MIDDLE`] of 0.5 the ends keep
/// their order in `centroids`). Image ratios are not those of the rod
/// under perspective, so the order is a hint for the solver, which
/// re-decides it from the geometry. `None` when the blobs are not in line.
pub fn order_three(centroids: &[[f64; 2]; 3], middle_fraction: f64) -> Option<[usize; 3]> {
    let p = |i: usize| Point2::new(centroids[i][0], centroids[i][1]);
    let d = |i: usize, j: usize| (p(i) - p(j)).norm();
    let detour = |(m, a, b): (usize, usize, usize)| d(a, m) + d(m, b) - d(a, b);
    let (mid, a, b) = [(0, 1, 2), (1, 0, 2), (2, 0, 1)]
        .into_iter()
        .min_by(|x, y| detour(*x).total_cmp(&detour(*y)))?;
    let span = d(a, b);
    if !(span.is_finite() && span > 0.0) {
        return None;
    }
    let axis = (p(b) - p(a)) / span;
    let off = p(mid) - p(a);
    let bend = (off.x * axis.y - off.y * axis.x).abs();
    if bend > MAX_BEND * span {
        return None;
    }
    let from_a = d(a, mid) / span;
    let keep = (middle_fraction - 0.5).abs() < SYMMETRIC_MIDDLE
        || (from_a - middle_fraction).abs() <= (1.0 - from_a - middle_fraction).abs();
    Some(if keep { [a, b, mid] } else { [b, a, mid] })
}

/// One camera's detections, reordered so that marker labels agree within
/// each run, and the run of each frame.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerTracks {
    /// The detections, per frame (same frames as the input), reordered.
    pub detections: Vec<Option<[Point2; 2]>>,
    /// The run each detected frame belongs to (runs numbered from 0 in
    /// time order); `None` where there is no detection.
    pub runs: Vec<Option<usize>>,
}

impl MarkerTracks {
    /// Number of runs.
    pub fn run_count(&self) -> usize {
        self.runs.iter().flatten().max().map_or(0, |r| r + 1)
    }
}

/// Track the two markers of one camera's `detections` over `frames` (the
/// session frame index of each entry, in time order).
pub fn track_markers(detections: &[Option<[Point2; 2]>], frames: &[usize]) -> MarkerTracks {
    let mut out = Vec::with_capacity(detections.len());
    let mut runs = Vec::with_capacity(detections.len());
    let mut run: Option<usize> = None;
    let mut next_run = 0;
    // The last two oriented detections of the current run.
    let mut history: Vec<[Point2; 2]> = Vec::new();
    for (k, det) in detections.iter().enumerate() {
        let Some(det) = *det else {
            out.push(None);
            runs.push(None);
            run = None;
            history.clear();
            continue;
        };
        let consecutive = k > 0 && frames[k] == frames[k - 1] + 1;
        let mut oriented = det;
        let mut continues = false;
        if consecutive && run.is_some() {
            let last = history[history.len() - 1];
            let predicted: [Point2; 2] = match history.len() {
                1 => last,
                _ => {
                    let before = history[history.len() - 2];
                    [0, 1].map(|m| last[m] + (last[m] - before[m]))
                }
            };
            let keep = (det[0] - predicted[0]).norm() + (det[1] - predicted[1]).norm();
            let swap = (det[0] - predicted[1]).norm() + (det[1] - predicted[0]).norm();
            if keep < DECISIVE_RATIO * swap {
                continues = true;
            } else if swap < DECISIVE_RATIO * keep {
                continues = true;
                oriented = [det[1], det[0]];
            }
        }
        if !continues {
            run = Some(next_run);
            next_run += 1;
            history.clear();
        }
        history.push(oriented);
        if history.len() > 2 {
            history.remove(0);
        }
        out.push(Some(oriented));
        runs.push(run);
    }
    MarkerTracks {
        detections: out,
        runs,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A wand image sweeping and turning smoothly over `n` frames.
    fn smooth(n: usize) -> Vec<[Point2; 2]> {
        (0..n)
            .map(|i| {
                let t = i as f64 * 0.05;
                let c = Point2::new(320.0 + 150.0 * t.sin(), 240.0 + 100.0 * (1.3 * t).cos());
                let a = 0.7 * t;
                let h = nalgebra::Vector2::new(a.cos(), a.sin()) * 40.0;
                [c + h, c - h]
            })
            .collect()
    }

    /// The same detections with every third frame's order swapped, the
    /// rest as they are (a detector that cannot tell the markers apart).
    fn scrambled(truth: &[[Point2; 2]]) -> Vec<Option<[Point2; 2]>> {
        truth
            .iter()
            .enumerate()
            .map(|(i, m)| Some(if i % 3 == 1 { [m[1], m[0]] } else { *m }))
            .collect()
    }

    /// Whether frame `k`'s detection is in the true order.
    fn straight(tracks: &MarkerTracks, truth: &[[Point2; 2]], k: usize) -> bool {
        tracks.detections[k].expect("detected")[0] == truth[k][0]
    }

    #[test]
    fn a_smoothly_moving_wand_keeps_one_labelling_over_the_whole_run() {
        let truth = smooth(200);
        let frames: Vec<usize> = (0..200).collect();
        let tracks = track_markers(&scrambled(&truth), &frames);
        assert_eq!(tracks.run_count(), 1, "{:?}", tracks.runs);
        // One labelling throughout: the first frame's.
        let first = straight(&tracks, &truth, 0);
        assert!((0..200).all(|k| straight(&tracks, &truth, k) == first));
    }

    #[test]
    fn a_gap_ends_the_run_and_labels_agree_within_each_run() {
        let truth = smooth(120);
        let mut dets = scrambled(&truth);
        dets[40] = None;
        // A dropped frame: frame indices jump from 79 to 81.
        let frames: Vec<usize> = (0..120).map(|i| if i < 80 { i } else { i + 1 }).collect();
        let tracks = track_markers(&dets, &frames);
        assert_eq!(tracks.run_count(), 3, "{:?}", tracks.runs);
        assert_eq!(tracks.runs[40], None);
        assert_eq!(tracks.runs[39], Some(0));
        assert_eq!(tracks.runs[41], Some(1));
        assert_eq!(tracks.runs[80], Some(2));
        for run in 0..3 {
            let ks: Vec<usize> = (0..120).filter(|&k| tracks.runs[k] == Some(run)).collect();
            let first = straight(&tracks, &truth, ks[0]);
            assert!(ks.iter().all(|&k| straight(&tracks, &truth, k) == first));
        }
    }

    #[test]
    fn three_blobs_in_line_are_told_apart_by_their_spacing_in_any_order() {
        // Marker 0 at (100, 100), the middle a third of the way to marker
        // 1 at (400, 250).
        let m0 = [100.0, 100.0];
        let mid = [200.0, 150.0];
        let m1 = [400.0, 250.0];
        for (blobs, expect) in [
            ([m0, mid, m1], [0, 2, 1]),
            ([m1, m0, mid], [1, 0, 2]),
            ([mid, m1, m0], [2, 1, 0]),
        ] {
            let order = order_three(&blobs, 1.0 / 3.0).expect("in line");
            assert_eq!(order, expect, "{blobs:?}");
        }
        // Seen the other way round (marker 0 a third of the way from the
        // far end), the spacing still names the ends.
        assert_eq!(order_three(&[m0, mid, m1], 2.0 / 3.0), Some([2, 0, 1]));
    }

    #[test]
    fn three_blobs_off_a_line_are_no_wand_and_a_centred_middle_keeps_the_order() {
        let bent = [[100.0, 100.0], [250.0, 190.0], [400.0, 100.0]];
        assert_eq!(order_three(&bent, 0.3), None);
        let centred = [[400.0, 250.0], [250.0, 175.0], [100.0, 100.0]];
        assert_eq!(order_three(&centred, 0.5), Some([0, 2, 1]));
    }

    #[test]
    fn an_ambiguous_step_starts_a_new_run_instead_of_guessing() {
        // The markers' images meet (the wand points at the camera): at
        // the crossing frame neither assignment is better, and just after
        // it neither is clearly better.
        let truth: Vec<[Point2; 2]> = (0..21)
            .map(|i| {
                let d = (i as f64 - 10.0) * 4.0;
                [Point2::new(300.0 + d, 200.0), Point2::new(300.0 - d, 200.0)]
            })
            .collect();
        let dets: Vec<Option<[Point2; 2]>> = truth.iter().map(|m| Some(*m)).collect();
        let frames: Vec<usize> = (0..21).collect();
        let tracks = track_markers(&dets, &frames);
        assert!(tracks.run_count() >= 2, "{:?}", tracks.runs);
    }
}
