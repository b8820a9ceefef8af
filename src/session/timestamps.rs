//! `timestamps.csv` (docs/FORMATS.md section 1): the capture clock of every
//! recorded frame, `camera,frame,timestamp_ns,sequence` with a header line.
//! `frame` is the camera's own capture counter (the `i` of
//! `frames/<cam>/<i>.png`), `timestamp_ns` the capture time on the session
//! clock, `sequence` the driver's frame sequence number when known (may be
//! empty); a gap in `sequence` is a frame the driver dropped.

use super::SessionError;
use std::collections::{BTreeMap, HashMap};
use std::fmt::Write;
use std::path::Path;

/// The header line of `timestamps.csv`.
pub const TIMESTAMPS_HEADER: &str = "camera,frame,timestamp_ns,sequence";

/// When one camera captured one of its frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameTimestamp {
    /// The camera's frame index (file `frames/<cam>/<frame>.png`).
    pub frame: usize,
    /// Capture time, nanoseconds on the session clock.
    pub timestamp_ns: u64,
    /// Driver sequence number (V4L2 `sequence`), when known.
    pub sequence: Option<u64>,
}

/// One line of `timestamps.csv`, as written by
/// [`super::SessionWriter::write_timestamps`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TimestampRecord {
    /// Camera name.
    pub camera: String,
    /// The camera's frame index, capture time and sequence number.
    pub stamp: FrameTimestamp,
}

/// The parsed `timestamps.csv`: per camera (in manifest order), its frames'
/// timestamps sorted by frame index.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Timestamps {
    per_camera: Vec<Vec<FrameTimestamp>>,
}

impl Timestamps {
    /// Read `timestamps.csv` for the cameras `cameras` (manifest order).
    pub fn load(path: &Path, cameras: &[&str]) -> Result<Self, SessionError> {
        let text = std::fs::read_to_string(path).map_err(|source| SessionError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path, cameras)
    }

    /// Parse CSV text; `path` names the file in errors. Rejects a missing or
    /// wrong header, non-numeric fields and a frame listed twice, naming the
    /// line. Lines of cameras that are not in `cameras` are ignored with a
    /// warning (as unknown `frames/` directories are), so a camera removed
    /// from `session.toml` leaves the session openable. Every row ends with
    /// a newline: a last row without one is a row cut short (a crash or a
    /// full disk stopped its write) and is ignored with a warning naming
    /// the file and line, keeping every complete row (its frame, if
    /// written, then lacks a timestamp and is skipped like any such frame).
    pub fn parse(text: &str, path: &Path, cameras: &[&str]) -> Result<Self, SessionError> {
        let text = match text.rfind('\n') {
            Some(end) if end + 1 < text.len() => {
                let line = text[..end].matches('\n').count() + 2;
                tracing::warn!(
                    "{}: line {line} has no newline at its end: a row cut short \
                     (a crash or a full disk stopped its write); ignored",
                    path.display()
                );
                &text[..end + 1]
            }
            _ => text,
        };
        let err = |line: usize, problem: String| SessionError::Timestamps {
            path: path.to_path_buf(),
            line,
            problem,
        };
        let index: HashMap<&str, usize> =
            cameras.iter().enumerate().map(|(i, &c)| (c, i)).collect();
        let mut per_camera = vec![Vec::new(); cameras.len()];
        // Unknown camera -> (first line, number of lines).
        let mut unknown: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim_end_matches('\r')));
        match lines.next() {
            Some((_, h)) if h.trim().replace(' ', "") == TIMESTAMPS_HEADER => {}
            Some((n, h)) => {
                return Err(err(
                    n,
                    format!("expected the header `{TIMESTAMPS_HEADER}`, found `{h}`"),
                ));
            }
            None => {
                return Err(err(
                    1,
                    format!("empty file: expected the header `{TIMESTAMPS_HEADER}`"),
                ));
            }
        }
        for (n, line) in lines {
            if line.trim().is_empty() {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if !(3..=4).contains(&fields.len()) {
                return Err(err(
                    n,
                    format!(
                        "expected 4 fields camera,frame,timestamp_ns,sequence, found {}",
                        fields.len()
                    ),
                ));
            }
            let Some(&camera) = index.get(fields[0]) else {
                unknown.entry(fields[0]).or_insert((n, 0)).1 += 1;
                continue;
            };
            let number = |i: usize, what: &str| {
                fields[i].parse::<u64>().map_err(|_| {
                    err(
                        n,
                        format!("{what} {:?} is not a non-negative integer", fields[i]),
                    )
                })
            };
            let frame = number(1, "frame")? as usize;
            let timestamp_ns = number(2, "timestamp_ns")?;
            let sequence = match fields.get(3) {
                None | Some(&"") => None,
                Some(_) => Some(number(3, "sequence")?),
            };
            per_camera[camera].push((
                n,
                FrameTimestamp {
                    frame,
                    timestamp_ns,
                    sequence,
                },
            ));
        }
        for (camera, (first, count)) in unknown {
            tracing::warn!(
                "{}: camera {camera:?} (line {first}, {count} lines) is not in session.toml; ignored",
                path.display()
            );
        }
        let mut out = Vec::with_capacity(cameras.len());
        for (c, mut stamps) in per_camera.into_iter().enumerate() {
            stamps.sort_by_key(|(_, s)| s.frame);
            if let Some(w) = stamps.windows(2).find(|w| w[0].1.frame == w[1].1.frame) {
                return Err(err(
                    w[0].0.max(w[1].0),
                    format!(
                        "camera {:?} frame {} is listed twice (also line {})",
                        cameras[c],
                        w[0].1.frame,
                        w[0].0.min(w[1].0)
                    ),
                ));
            }
            out.push(stamps.into_iter().map(|(_, s)| s).collect());
        }
        Ok(Self { per_camera: out })
    }

    /// The timestamps of camera `camera` (manifest index), sorted by frame.
    pub fn camera(&self, camera: usize) -> &[FrameTimestamp] {
        self.per_camera.get(camera).map_or(&[], Vec::as_slice)
    }

    /// The timestamp of one camera's frame, when listed.
    pub fn get(&self, camera: usize, frame: usize) -> Option<&FrameTimestamp> {
        let stamps = self.camera(camera);
        stamps
            .binary_search_by_key(&frame, |s| s.frame)
            .ok()
            .map(|i| &stamps[i])
    }

    /// Frames the driver dropped for camera `camera`: the sum of the gaps in
    /// `sequence` between consecutive listed frames (both with a sequence
    /// number).
    pub fn sequence_gaps(&self, camera: usize) -> u64 {
        self.camera(camera)
            .windows(2)
            .filter_map(|w| Some((w[0].sequence?, w[1].sequence?)))
            .map(|(a, b)| b.saturating_sub(a).saturating_sub(1))
            .sum()
    }

    /// Earliest timestamp over all cameras.
    pub fn first_ns(&self) -> Option<u64> {
        self.per_camera
            .iter()
            .flatten()
            .map(|s| s.timestamp_ns)
            .min()
    }

    /// Latest timestamp over all cameras.
    pub fn last_ns(&self) -> Option<u64> {
        self.per_camera
            .iter()
            .flatten()
            .map(|s| s.timestamp_ns)
            .max()
    }
}

/// The CSV text of `records`, header first, in the given order.
pub fn to_csv(records: &[TimestampRecord]) -> String {
    let mut out = format!("{TIMESTAMPS_HEADER}\n");
    for r in records {
        let seq = r.stamp.sequence.map(|s| s.to_string()).unwrap_or_default();
        // `write!` into a String cannot fail.
        let _ = writeln!(
            out,
            "{},{},{},{seq}",
            r.camera, r.stamp.frame, r.stamp.timestamp_ns
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Timestamps, SessionError> {
        Timestamps::parse(text, Path::new("s/timestamps.csv"), &["a", "b"])
    }

    #[test]
    fn a_gap_in_sequence_is_a_drop() {
        let t = parse("camera,frame,timestamp_ns,sequence\r\na,0,1000,7\na,1,2000,8\na,2,4000,11\nb,1,2100,\nb,0,1100\n").unwrap();
        assert_eq!(t.sequence_gaps(0), 2);
        assert_eq!(t.sequence_gaps(1), 0);
        assert_eq!(t.get(1, 1).unwrap().timestamp_ns, 2100);
        assert_eq!(t.camera(1)[0].frame, 0, "sorted by frame");
        assert_eq!((t.first_ns(), t.last_ns()), (Some(1000), Some(4000)));
    }

    #[test]
    fn lines_of_a_camera_not_in_the_manifest_are_ignored() {
        let t =
            parse("camera,frame,timestamp_ns,sequence\na,0,10,1\nz,1,20,2\nz,2,30,3\nb,0,11,\n")
                .unwrap();
        assert_eq!(t.camera(0).len(), 1);
        assert_eq!(t.camera(1).len(), 1);
        assert_eq!(t.last_ns(), Some(11), "z's stamps are not counted");
    }

    #[test]
    fn csv_round_trips() {
        let records = vec![
            TimestampRecord {
                camera: "a".into(),
                stamp: FrameTimestamp {
                    frame: 0,
                    timestamp_ns: 5,
                    sequence: Some(1),
                },
            },
            TimestampRecord {
                camera: "b".into(),
                stamp: FrameTimestamp {
                    frame: 3,
                    timestamp_ns: 9,
                    sequence: None,
                },
            },
        ];
        let t = parse(&to_csv(&records)).unwrap();
        assert_eq!(t.get(0, 0), Some(&records[0].stamp));
        assert_eq!(t.get(1, 3), Some(&records[1].stamp));
    }

    #[test]
    fn a_row_cut_short_at_the_end_is_dropped_and_every_complete_row_kept() {
        let h = "camera,frame,timestamp_ns,sequence\n";
        // Cut inside a number: the piece would parse as a wrong timestamp.
        for torn in ["a,2,30", "a,2,", "a", "\0\0\0"] {
            let t = parse(&format!("{h}a,0,10,1\nb,0,11,\na,1,20,2\n{torn}")).unwrap();
            assert_eq!(t.camera(0).len(), 2, "{torn:?}");
            assert_eq!(t.camera(1).len(), 1);
            assert_eq!(t.get(0, 2), None);
        }
        // Only the header, unterminated: a header still.
        assert_eq!(parse(h.trim_end()).unwrap().camera(0).len(), 0);
    }

    #[test]
    fn bad_lines_name_file_and_line() {
        let h = "camera,frame,timestamp_ns,sequence\n";
        for (text, line, want) in [
            ("frame,camera\n".to_string(), 1, "header"),
            (format!("{h}a,x,10,1\n"), 2, "frame \"x\""),
            (format!("{h}a,0,-5,1\n"), 2, "timestamp_ns"),
            (format!("{h}a,0,10,1,9\n"), 2, "found 5"),
            (
                format!("{h}a,0,10,1\nb,0,10,1\na,0,12,2\n"),
                4,
                "listed twice",
            ),
        ] {
            let msg = parse(&text).unwrap_err().to_string();
            assert!(
                msg.contains("s/timestamps.csv")
                    && msg.contains(&format!("line {line}"))
                    && msg.contains(want),
                "{msg}"
            );
        }
    }
}
