//! TRC export (the marker format of OpenSim and Pose2Sim): every Spine
//! node is a named virtual marker, `LIMB<L>_NODE<k>` (node `k` of limb `L`,
//! both zero-padded to two digits), with its position in every frame.
//!
//! Layout (tab-separated, as OpenSim's `TRCFileAdapter` reads it): the
//! `PathFileType 4 (X/Y/Z)` line; the header names and values line
//! (`DataRate`, `CameraRate`, `NumFrames`, `NumMarkers`, `Units`,
//! `OrigDataRate`, `OrigDataStartFrame`, `OrigNumFrames`); the marker-name
//! line (`Frame#`, `Time`, each name followed by two empty cells); the
//! axis line (`X1 Y1 Z1 X2 ...`); an empty line; then one row per pose:
//! `Frame#` counts rows from 1, `Time` is the session frame index over
//! fps (seconds), so gaps in `frame_indices` show as gaps in time.
//! Positions are the Spine's world coordinates (z up) in its `units`;
//! interpolated nodes (`observed: false`) are written like the others.

use super::{ExportError, MarkerSet, check_exportable};
use crate::spine::Spine;
use std::fmt::Write;

/// The Spine as TRC text (see the module doc); `file_name` goes in the
/// first line, as TRC files name themselves. Refuses a Spine with no poses
/// or limbs ([`check_exportable`]).
pub fn to_trc(spine: &Spine, file_name: &str) -> Result<String, ExportError> {
    check_exportable(spine, "trc")?;
    markers_to_trc(&MarkerSet::of_spine(spine), file_name)
}

/// Any named markers over time (the Spine's nodes, the articulated
/// skeleton's joint centres) as TRC text, laid out as the module doc says.
pub fn markers_to_trc(set: &MarkerSet, file_name: &str) -> Result<String, ExportError> {
    if set.frames.is_empty() || set.names.is_empty() {
        return Err(ExportError::Unsupported {
            format: "trc",
            what: format!(
                "{} markers in {} frames: nothing to write",
                set.names.len(),
                set.frames.len()
            ),
        });
    }
    let frames = set.frames.len();
    let fps = set.fps;
    let mut text = String::new();
    let _ = writeln!(text, "PathFileType\t4\t(X/Y/Z)\t{file_name}");
    text.push_str("DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n");
    let start = set.frames[0].frame + 1;
    let _ = writeln!(
        text,
        "{fps:.2}\t{fps:.2}\t{frames}\t{}\t{}\t{fps:.2}\t{start}\t{frames}",
        set.names.len(),
        set.units
    );
    text.push_str("Frame#\tTime");
    for name in &set.names {
        let _ = write!(text, "\t{name}\t\t");
    }
    text.push_str("\n\t");
    for i in 1..=set.names.len() {
        let _ = write!(text, "\tX{i}\tY{i}\tZ{i}");
    }
    text.push_str("\n\n");
    for (row, f) in set.frames.iter().enumerate() {
        let _ = write!(text, "{}\t{:.6}", row + 1, f.frame as f64 / fps);
        for p in &f.positions {
            let _ = write!(text, "\t{:.6}\t{:.6}\t{:.6}", p[0], p[1], p[2]);
        }
        text.push('\n');
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::synthetic::creature::{Creature, CreatureKind};
    use crate::spine::synthetic::{TruthSkeletonOptions, truth_skeleton};
    use crate::spine::{SpineConfig, build_spine};

    #[test]
    fn every_spine_node_is_a_named_marker_in_every_frame() {
        let creature = Creature::new(CreatureKind::Starfish, 1.0).unwrap();
        // Frames 0..6 with frame 3 missing: time shows the gap.
        let skeletons: Vec<_> = [0usize, 1, 2, 4, 5]
            .iter()
            .map(|&f| {
                truth_skeleton(
                    &creature.pose(f as f64 / 30.0),
                    f,
                    &TruthSkeletonOptions::default(),
                )
                .skeleton
            })
            .collect();
        let spine = build_spine(&skeletons, 30.0, "m", &SpineConfig::default())
            .unwrap()
            .spine;
        let text = to_trc(&spine, "spine.trc").unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "PathFileType\t4\t(X/Y/Z)\tspine.trc");
        let header: Vec<&str> = lines[2].split('\t').collect();
        let markers = 5 * 15;
        assert_eq!(
            header,
            [
                "30.00",
                "30.00",
                "5",
                &markers.to_string(),
                "m",
                "30.00",
                "1",
                "5"
            ]
        );
        let names: Vec<&str> = lines[3].split('\t').filter(|s| !s.is_empty()).collect();
        assert_eq!(names.len(), 2 + markers);
        assert_eq!(
            &names[..4],
            ["Frame#", "Time", "LIMB00_NODE00", "LIMB00_NODE01"]
        );
        assert_eq!(names.last(), Some(&"LIMB04_NODE14"));
        assert!(lines[4].starts_with("\t\tX1\tY1\tZ1\tX2"));
        assert_eq!(lines[5], "");
        assert_eq!(lines.len(), 6 + 5);
        // Row 4 is session frame 4: time 4/30 s; its last marker is limb 4's tip.
        let row: Vec<f64> = lines[9].split('\t').map(|v| v.parse().unwrap()).collect();
        assert_eq!(row.len(), 2 + 3 * markers);
        assert_eq!(row[0], 4.0);
        assert!((row[1] - 4.0 / 30.0).abs() < 1e-6);
        let tip = spine.poses[3].limbs[4].nodes[14];
        for a in 0..3 {
            assert!((row[2 + 3 * (markers - 1) + a] - tip[a]).abs() < 1e-6);
        }
    }
}
