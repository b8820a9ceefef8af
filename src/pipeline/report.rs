//! `report.json` (docs/FORMATS.md section 3): per-stage timings, frames skipped
//! and why, the camera consistency report, and each frame's skeleton
//! (|E_t|, flags, the skeleton stage's own timings).

use crate::skeleton::{SkeletonFlag, SkeletonTimings};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt;

/// Seconds spent in each per-frame stage (summed over frames, so with
/// frames in parallel they can exceed the wall time).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StageTimes {
    /// Decoding the frames (replay).
    pub decode_s: f64,
    /// Segmentation.
    pub segment_s: f64,
    /// Bounding volume and carving.
    pub carve_s: f64,
    /// Prefilter and marching cubes.
    pub surface_s: f64,
    /// The per-frame skeleton (tips, per-tip level sets, merge).
    pub skeleton_s: f64,
    /// Writing outputs.
    pub write_s: f64,
}

impl StageTimes {
    /// Add another frame's times.
    pub fn add(&mut self, o: &StageTimes) {
        self.decode_s += o.decode_s;
        self.segment_s += o.segment_s;
        self.carve_s += o.carve_s;
        self.surface_s += o.surface_s;
        self.skeleton_s += o.skeleton_s;
        self.write_s += o.write_s;
    }
}

/// One processed frame set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameReport {
    /// Session frame index.
    pub frame: usize,
    /// Cameras that delivered a frame.
    pub cameras: usize,
    /// Occupied voxels.
    pub voxels: usize,
    /// Voxel size, session units.
    pub voxel: f64,
    /// Mesh vertices (0 for an empty frame).
    pub vertices: usize,
    /// Mesh triangles.
    pub triangles: usize,
    /// Mesh components dropped (only the largest is kept).
    pub components_dropped: usize,
    /// The frame's skeleton (`skeletons/<i>.json`).
    pub skeleton: FrameSkeletonReport,
    /// Warnings about this frame (e.g. "no foreground").
    pub warnings: Vec<String>,
    /// Stage times of this frame.
    pub times: StageTimes,
}

/// What the skeleton stage found in one frame (thesis 3.2).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FrameSkeletonReport {
    /// |E_t|: limb tips found (0 for a frame without a surface).
    pub tips: usize,
    /// Skeleton nodes.
    pub nodes: usize,
    /// Level sets used per tip (0 without a skeleton).
    pub levels: usize,
    /// Genus of the surface's kept component (from its Euler
    /// characteristic).
    pub genus: i64,
    /// What was repaired (docs/FORMATS.md `flags`).
    pub flags: Vec<SkeletonFlag>,
    /// Time per step of the skeleton stage, milliseconds.
    pub timings: SkeletonTimings,
}

/// A frame set that was not processed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SkippedFrame {
    /// Session frame index.
    pub frame: usize,
    /// Why.
    pub reason: String,
}

/// Per camera: how often it carved away voxels all others kept.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CameraConsistencyReport {
    /// Camera name.
    pub camera: String,
    /// Mean over frames of the fraction of voxels kept by all other
    /// cameras that this camera carved away.
    pub mean_rejected_fraction: f64,
    /// Worst frame's fraction.
    pub max_rejected_fraction: f64,
    /// True when above the threshold (a miscalibrated or badly segmented
    /// camera).
    pub inconsistent: bool,
    /// True when it was left out of the carving (`--exclude-inconsistent`).
    pub excluded: bool,
    /// Frames in which it took part in carving (0: never; its fractions
    /// then mean nothing).
    pub frames: usize,
}

/// The whole `report.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProcessReport {
    /// Session name.
    pub session: String,
    /// Frame sets in the session (after empty_frames).
    pub frame_sets: usize,
    /// Processed frames, in time order.
    pub frames: Vec<FrameReport>,
    /// Skipped frames and why.
    pub skipped: Vec<SkippedFrame>,
    /// Camera consistency (thesis 4.2: cameras that disagree were dropped).
    pub consistency: Vec<CameraConsistencyReport>,
    /// Threshold of the consistency report (fraction):
    /// `carve::inconsistency_threshold` of the cameras' mean fractions.
    pub consistency_threshold: f64,
    /// Summed per-stage times.
    pub times: StageTimes,
    /// Wall-clock time of the whole run, seconds.
    pub wall_s: f64,
    /// Warnings about the run.
    pub warnings: Vec<String>,
    /// The Spine over the sequence (`spine.json`); `None` when no frame had
    /// a skeleton or the Spine stage refused the sequence (see `warnings`).
    pub spine: Option<SpineSummary>,
    /// The articulated skeleton (`articulated.json`); `None` without a
    /// Spine or when the stage refused it (see `warnings`).
    pub articulated: Option<ArticulatedSummary>,
}

/// What the articulation stage made of the Spine.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArticulatedSummary {
    /// Time of the stage, seconds.
    pub seconds: f64,
    /// Bones, joint kinds, residual.
    pub report: crate::articulate::ArticulateReport,
}

/// What the Spine stage made of the sequence (thesis 3.3-3.4).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpineSummary {
    /// Limbs of the single graph G.
    pub limbs: usize,
    /// K: limbs ending in a limb tip.
    pub tip_limbs: usize,
    /// Frames in `spine.json`.
    pub frames: usize,
    /// Spine nodes per limb.
    pub samples: usize,
    /// Time of the Spine stage (correspondence, G, resampling), seconds.
    pub seconds: f64,
    /// The stage's own decisions and counts (mode of |E_t|, reference
    /// frame, culled and joined limbs, interpolated poses).
    pub report: crate::spine::SpineReport,
}

impl ProcessReport {
    /// Mean mesh vertex count over frames with a mesh.
    pub fn mean_vertices(&self) -> f64 {
        let with: Vec<_> = self.frames.iter().filter(|f| f.vertices > 0).collect();
        if with.is_empty() {
            0.0
        } else {
            with.iter().map(|f| f.vertices as f64).sum::<f64>() / with.len() as f64
        }
    }

    /// Frames that produced a mesh.
    pub fn meshes(&self) -> usize {
        self.frames.iter().filter(|f| f.vertices > 0).count()
    }

    /// |E_t| -> number of frames, over the frames with a skeleton (the
    /// thesis' Figures 16, 24 and 27).
    pub fn tip_histogram(&self) -> BTreeMap<usize, usize> {
        let mut h = BTreeMap::new();
        for f in self.frames.iter().filter(|f| f.skeleton.nodes > 0) {
            *h.entry(f.skeleton.tips).or_insert(0) += 1;
        }
        h
    }

    /// The histogram of |E_t| as a text bar chart, one line per tip count
    /// from the fewest to the most found (counts between them included,
    /// even with no frame), bars scaled to at most 40 characters.
    pub fn tip_chart(&self) -> String {
        tip_chart(&self.tip_histogram())
    }
}

/// A text bar chart of a histogram `tips -> frames` (see
/// [`ProcessReport::tip_chart`]); `(no skeletons)` when empty.
pub fn tip_chart(histogram: &BTreeMap<usize, usize>) -> String {
    const WIDTH: usize = 40;
    let (Some((&lo, _)), Some((&hi, _))) =
        (histogram.first_key_value(), histogram.last_key_value())
    else {
        return "  (no skeletons)".to_string();
    };
    let most = histogram.values().copied().max().unwrap_or(1).max(1);
    let total: usize = histogram.values().sum();
    let mut lines = vec![format!(
        "  limb tips |E_t| per frame, {total} frame(s) with a skeleton:"
    )];
    for tips in lo..=hi {
        let n = histogram.get(&tips).copied().unwrap_or(0);
        let bar = (n * WIDTH).div_ceil(most);
        lines.push(format!(
            "  {tips:>3} tips | {:<WIDTH$} {n}",
            "#".repeat(bar)
        ));
    }
    lines.join("\n")
}

impl fmt::Display for ProcessReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = self.frames.len().max(1) as f64;
        writeln!(
            f,
            "processed {} of {} frame sets ({} skipped) in {:.2} s: {:.1} frame sets/s",
            self.frames.len(),
            self.frame_sets,
            self.skipped.len(),
            self.wall_s,
            self.frames.len() as f64 / self.wall_s.max(1e-9)
        )?;
        writeln!(
            f,
            "  meshes             {} (mean {:.0} vertices)",
            self.meshes(),
            self.mean_vertices()
        )?;
        let t = &self.times;
        for (name, s) in [
            ("decode", t.decode_s),
            ("segment", t.segment_s),
            ("carve", t.carve_s),
            ("surface", t.surface_s),
            ("skeleton", t.skeleton_s),
            ("write", t.write_s),
        ] {
            writeln!(f, "  {name:<18} {:>7.1} ms/frame", 1000.0 * s / n)?;
        }
        let histogram = self.tip_histogram();
        if !histogram.is_empty() {
            let parts: Vec<String> = histogram
                .iter()
                .map(|(t, n)| format!("{t} in {n} frame(s)"))
                .collect();
            writeln!(f, "  limb tips          |E_t| = {}", parts.join(", "))?;
        }
        if let Some(sp) = &self.spine {
            writeln!(
                f,
                "  spine              K = {} limb tips, {} limbs in G, {} samples each, {} frames ({} limb poses interpolated; mode of |E_t| {}, reference frame {}) in {:.2} s",
                sp.tip_limbs,
                sp.limbs,
                sp.samples,
                sp.frames,
                sp.report.interpolated,
                sp.report.mode,
                sp.report.reference_frame,
                sp.seconds
            )?;
        }
        if let Some(a) = &self.articulated {
            writeln!(
                f,
                "  articulated        {} bones ({} hinge, {} ball joints), mean residual {:.4} in {:.2} s",
                a.report.bones - 1,
                a.report.hinges,
                a.report.balls,
                a.report.mean_residual,
                a.seconds
            )?;
        }
        let flagged = self
            .frames
            .iter()
            .filter(|r| !r.skeleton.flags.is_empty())
            .count();
        if flagged > 0 {
            writeln!(
                f,
                "  skeleton flags     {flagged} frame(s) repaired (loop, components, ...; see report.json)"
            )?;
        }
        for w in &self.warnings {
            writeln!(f, "  warning            {w}")?;
        }
        let frame_warnings = self
            .frames
            .iter()
            .filter(|r| !r.warnings.is_empty())
            .count();
        if frame_warnings > 0 {
            writeln!(
                f,
                "  warning            {frame_warnings} frame(s) with warnings (see report.json), e.g. frame {}: {}",
                self.frames
                    .iter()
                    .find(|r| !r.warnings.is_empty())
                    .map(|r| r.frame)
                    .unwrap_or(0),
                self.frames
                    .iter()
                    .flat_map(|r| r.warnings.first())
                    .next()
                    .cloned()
                    .unwrap_or_default()
            )?;
        }
        for s in &self.skipped {
            writeln!(f, "  skipped frame {}: {}", s.frame, s.reason)?;
        }
        let bad: Vec<String> = self
            .consistency
            .iter()
            .filter(|c| c.inconsistent)
            .map(|c| {
                format!(
                    "{} ({:.1}%{})",
                    c.camera,
                    100.0 * c.mean_rejected_fraction,
                    if c.excluded { ", excluded" } else { "" }
                )
            })
            .collect();
        if bad.is_empty() {
            write!(
                f,
                "  cameras            all consistent (none rejects > {:.0}% of the voxels the others keep)",
                100.0 * self.consistency_threshold
            )
        } else {
            write!(f, "  inconsistent       {}", bad.join(", "))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tip_chart_has_a_bar_per_count_from_fewest_to_most() {
        let h = BTreeMap::from([(3, 2), (5, 40)]);
        let chart = tip_chart(&h);
        let lines: Vec<&str> = chart.lines().collect();
        assert_eq!(lines.len(), 4, "{chart}");
        assert!(lines[0].contains("42 frame(s)"), "{chart}");
        assert!(lines[1].trim_start().starts_with("3 tips | ##"), "{chart}");
        assert!(lines[1].ends_with(" 2"), "{chart}");
        // Four tips never: an empty bar, still shown.
        assert!(
            lines[2].contains("4 tips |") && !lines[2].contains('#'),
            "{chart}"
        );
        assert!(lines[2].ends_with(" 0"), "{chart}");
        assert_eq!(lines[3].matches('#').count(), 40, "{chart}");
        assert_eq!(tip_chart(&BTreeMap::new()), "  (no skeletons)");
    }
}
