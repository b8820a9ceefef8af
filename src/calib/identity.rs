//! Marker identity within one camera over time: which of a frame's two
//! detected markers is the wand's marker 0 when the image alone cannot say
//! (two equal markers, Argus / easyWand style; Theriault et al. 2014).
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
