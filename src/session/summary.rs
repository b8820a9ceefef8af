//! What `vocap inspect <session>` prints: a [`SessionSummary`] built from
//! an opened [`Session`], displayed as an aligned table.

use super::Session;
use crate::geometry::Aabb;
use std::fmt;

/// One camera's line of the summary.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSummary {
    /// Camera name.
    pub name: String,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Frames on disk.
    pub frames_present: usize,
    /// Frame files missing on disk (column `missing`; see
    /// [`super::DropCounts::missing_files`]).
    pub missing: usize,
    /// Frames the driver dropped: gaps in `sequence` of `timestamps.csv`
    /// (column `seq gaps`).
    pub sequence_gaps: u64,
    /// Whether `background/<camera>.png` exists.
    pub background: bool,
    /// `"pinhole"` or `"fisheye"`; `None` without calibration.
    pub lens: Option<&'static str>,
    /// Camera centre in world coordinates (session units); `None` without
    /// calibration.
    pub centre: Option<[f64; 3]>,
}

/// The numbers a user needs about a session before processing it.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionSummary {
    /// Session name.
    pub name: String,
    /// Nominal frame rate, frames per second.
    pub fps: f64,
    /// Number of frame indices.
    pub frames: usize,
    /// `empty_frames`, inclusive.
    pub empty_frames: Option<[usize; 2]>,
    /// Length unit.
    pub units: String,
    /// `[volume]`, `None` when it is to be estimated.
    pub volume: Option<Aabb>,
    /// Whether calibration.toml exists.
    pub calibrated: bool,
    /// RMS reprojection error of the calibration (metadata `error`), px.
    pub calibration_error: Option<f64>,
    /// Whether timestamps.csv exists.
    pub timestamps: bool,
    /// Per camera, in manifest order.
    pub cameras: Vec<CameraSummary>,
}

impl SessionSummary {
    /// Summarize an opened session.
    pub fn new(session: &Session) -> Self {
        let m = session.manifest();
        let calibration = session.calibration();
        let cameras = (0..session.camera_count())
            .map(|c| {
                let mc = &m.cameras[c];
                let cam = calibration.and_then(|cal| cal.camera(&mc.name));
                let drops = session.dropped(c);
                CameraSummary {
                    name: mc.name.clone(),
                    width: mc.width,
                    height: mc.height,
                    frames_present: session.frames_present(c),
                    missing: drops.missing_files,
                    sequence_gaps: drops.sequence_gaps,
                    background: session.background_path(c).is_some(),
                    lens: cam.map(|cam| {
                        if cam.lens.is_fisheye() {
                            "fisheye"
                        } else {
                            "pinhole"
                        }
                    }),
                    centre: cam.map(|cam| cam.centre().coords.into()),
                }
            })
            .collect();
        Self {
            name: m.session.name.clone(),
            fps: m.session.fps,
            frames: session.frame_count(),
            empty_frames: m.session.empty_frames,
            units: m.session.units.clone(),
            volume: m.volume,
            calibrated: calibration.is_some(),
            calibration_error: calibration.and_then(|c| c.metadata.error),
            timestamps: session.timestamps().is_some(),
            cameras,
        }
    }
}

/// A point to 3 decimals, without `-0.000`.
fn point(p: [f64; 3]) -> String {
    let p = p.map(|x| if x.abs() < 5e-4 { 0.0 } else { x });
    format!("({:.3}, {:.3}, {:.3})", p[0], p[1], p[2])
}

impl fmt::Display for SessionSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let frames = match self.empty_frames {
            Some([a, b]) => format!("{} (empty {a}..={b})", self.frames),
            None => self.frames.to_string(),
        };
        let volume = match &self.volume {
            Some(v) => format!("{} to {} {}", point(v.min), point(v.max), self.units),
            None => "estimated".into(),
        };
        let calibration = match (self.calibrated, self.calibration_error) {
            (false, _) => "none".to_string(),
            (true, Some(e)) => format!("RMS {e:.3} px"),
            (true, None) => "present (no RMS error recorded)".to_string(),
        };
        let header = [
            ("session", self.name.clone()),
            ("fps", format!("{}", self.fps)),
            ("frames", frames),
            ("units", self.units.clone()),
            ("volume", volume),
            ("calibration", calibration),
            (
                "timestamps",
                if self.timestamps { "yes" } else { "no" }.to_string(),
            ),
        ];
        for (k, v) in header {
            writeln!(f, "{k:<12} {v}")?;
        }
        writeln!(f)?;
        let mut rows = vec![[
            "camera".to_string(),
            "resolution".into(),
            "frames".into(),
            "missing".into(),
            "seq gaps".into(),
            "background".into(),
            "lens".into(),
            format!("centre ({})", self.units),
        ]];
        for c in &self.cameras {
            rows.push([
                c.name.clone(),
                format!("{}x{}", c.width, c.height),
                c.frames_present.to_string(),
                c.missing.to_string(),
                c.sequence_gaps.to_string(),
                if c.background { "yes" } else { "no" }.into(),
                c.lens.unwrap_or("-").into(),
                c.centre.map_or("-".into(), point),
            ]);
        }
        let widths: Vec<usize> = (0..rows[0].len())
            .map(|i| rows.iter().map(|r| r[i].chars().count()).max().unwrap_or(0))
            .collect();
        for row in &rows {
            let cells: Vec<String> = row
                .iter()
                .zip(&widths)
                .map(|(cell, &w)| format!("{cell:<w$}"))
                .collect();
            writeln!(f, "{}", cells.join("  ").trim_end())?;
        }
        let missing = if self.timestamps {
            "frame files absent up to the camera's last frame on disk or in timestamps.csv"
        } else {
            "frame files absent below the frame count"
        };
        writeln!(f)?;
        writeln!(f, "missing: {missing}")?;
        writeln!(
            f,
            "seq gaps: frames the driver dropped (gaps in timestamps.csv `sequence`)"
        )?;
        Ok(())
    }
}
