//! Rigid segments of a limb: where its Spine nodes move together.
//!
//! A run of nodes `i..=j` of one limb is rigid when, over the sequence, the
//! distances between its nodes stay constant (their variance over the
//! frames is small: O'Brien et al. 2000 group markers the same way, by the
//! constancy of their distances) and, more sharply (a run that bends at a
//! joint leaves its shape at first order in the bend angle, its distances
//! change only at second order), when one rigid motion takes its nodes in a
//! reference frame onto them in every frame (Arun et al. 1987,
//! [`fit_rigid`]). The cost of a run is the sum over its nodes of the
//! variance of their distance from the run's first node plus the mean over
//! frames of the squared residual of that rigid fit, in squared node
//! spacings; a run that is bent but rigid (a curved body) costs nothing.
//! The break points minimize the total cost plus `joint_penalty` per joint
//! (dynamic programming over the break points, exact), each bone spanning at
//! least `min_bone_length` of the limb.

use super::ArticulateConfig;
use crate::geometry::{Point3, fit_rigid};

/// Frames compared for the rigid-motion residual of a run (evenly spread
/// over the sequence).
const SHAPE_FRAMES: usize = 120;

/// The break points of one limb: node indices `0 = b_0 < b_1 < ... < b_m =
/// n - 1`; segment `s` is the nodes `b_s..=b_{s+1}` (neighbouring segments
/// share their break node, where the joint is).
///
/// `frames[t][i]` is node `i` of the limb in frame `t` (the frames to learn
/// from: where the limb was observed). Fewer than 3 nodes or no frame give
/// one segment.
pub fn segment_limb(frames: &[Vec<Point3>], config: &ArticulateConfig) -> Vec<usize> {
    let n = frames.first().map_or(0, Vec::len);
    if n < 3 || frames.is_empty() {
        return vec![0, n.saturating_sub(1)];
    }
    let t_count = frames.len() as f64;
    // Mean arc length from node 0 to each node.
    let mut arc = vec![0.0; n];
    for f in frames {
        let mut s = 0.0;
        for i in 1..n {
            s += (f[i] - f[i - 1]).norm();
            arc[i] += s / t_count;
        }
    }
    let length = arc[n - 1];
    let spacing = length / (n - 1) as f64;
    if spacing <= 0.0 || !spacing.is_finite() {
        return vec![0, n - 1];
    }
    let unit = spacing * spacing;
    // Variance over frames of |p_k - p_i|, i < k.
    let mut mean = vec![vec![0.0; n]; n];
    let mut square = vec![vec![0.0; n]; n];
    for f in frames {
        for i in 0..n {
            for k in i + 1..n {
                let d = (f[k] - f[i]).norm();
                mean[i][k] += d;
                square[i][k] += d * d;
            }
        }
    }
    let variance = |i: usize, k: usize| {
        let m = mean[i][k] / t_count;
        (square[i][k] / t_count - m * m).max(0.0)
    };
    // Mean over frames of the squared residual of the best rigid motion
    // taking each run's nodes in the reference frame (the middle one) to
    // the frame's (Arun et al.): how far the run is from moving as one.
    // At most `SHAPE_FRAMES` frames, evenly spread, are compared.
    let reference = &frames[frames.len() / 2];
    let step = frames.len().div_ceil(SHAPE_FRAMES).max(1);
    let sampled: Vec<&Vec<Point3>> = frames.iter().step_by(step).collect();
    let mut shape = vec![vec![0.0; n]; n];
    for (i, row) in shape.iter_mut().enumerate() {
        for (j, cell) in row.iter_mut().enumerate().skip(i + 2) {
            let total: f64 = sampled
                .iter()
                .map(|f| {
                    fit_rigid(&reference[i..=j], &f[i..=j])
                        .map_or(0.0, |fit| fit.rms * fit.rms * (j - i + 1) as f64)
                })
                .sum();
            *cell = total / sampled.len() as f64;
        }
    }
    let cost = |i: usize, j: usize| {
        let stretch: f64 = (i + 1..=j).map(|k| variance(i, k)).sum();
        (stretch + shape[i][j]) / unit
    };
    let shortest = config.min_bone_length * length;
    let mut best = vec![f64::INFINITY; n];
    let mut from = vec![0usize; n];
    best[0] = 0.0;
    for j in 1..n {
        for i in 0..j {
            if !best[i].is_finite() {
                continue;
            }
            let whole = i == 0 && j == n - 1;
            if arc[j] - arc[i] < shortest && !whole {
                continue;
            }
            let penalty = if i > 0 { config.joint_penalty } else { 0.0 };
            let c = best[i] + cost(i, j) + penalty;
            if c < best[j] {
                best[j] = c;
                from[j] = i;
            }
        }
    }
    let mut breaks = vec![n - 1];
    let mut j = n - 1;
    while j > 0 {
        j = from[j];
        breaks.push(j);
    }
    breaks.reverse();
    breaks
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vector3;

    /// A two-bone chain of 15 nodes bending at node 7 by `angle(t)`.
    fn bending(frames: usize, amplitude: f64) -> Vec<Vec<Point3>> {
        (0..frames)
            .map(|t| {
                let a = amplitude * (t as f64 * 0.4).sin();
                (0..15)
                    .map(|i| {
                        if i <= 7 {
                            Point3::new(i as f64, 0.0, 0.0)
                        } else {
                            let k = (i - 7) as f64;
                            Point3::new(7.0 + k * a.cos(), k * a.sin(), 0.0)
                        }
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn a_bending_limb_breaks_at_its_joint() {
        let breaks = segment_limb(&bending(40, 0.6), &ArticulateConfig::default());
        assert_eq!(breaks, vec![0, 7, 14]);
    }

    #[test]
    fn a_stiff_limb_stays_one_bone() {
        // The same chain held straight, with small deterministic jitter.
        let frames: Vec<Vec<Point3>> = bending(40, 0.0)
            .into_iter()
            .enumerate()
            .map(|(t, f)| {
                f.into_iter()
                    .enumerate()
                    .map(|(i, p)| {
                        let j = ((t * 31 + i * 17) % 13) as f64 / 13.0 - 0.5;
                        p + Vector3::new(0.0, 0.1 * j, -0.1 * j)
                    })
                    .collect()
            })
            .collect();
        assert_eq!(
            segment_limb(&frames, &ArticulateConfig::default()),
            vec![0, 14]
        );
    }

    #[test]
    fn a_large_penalty_or_minimum_keeps_one_bone() {
        let frames = bending(40, 0.6);
        let stiff = ArticulateConfig {
            joint_penalty: 1e6,
            ..Default::default()
        };
        assert_eq!(segment_limb(&frames, &stiff), vec![0, 14]);
        let long = ArticulateConfig {
            min_bone_length: 0.6,
            ..Default::default()
        };
        assert_eq!(segment_limb(&frames, &long), vec![0, 14]);
    }
}
