//! The session directory (docs/FORMATS.md section 1) and its calibration file
//! (section 2):
//!
//! - [`manifest`]: `session.toml` ([`SessionManifest`]);
//! - [`calibration`]: `calibration.toml`, anipose format ([`Calibration`]);
//! - [`timestamps`]: `timestamps.csv` ([`Timestamps`]);
//! - [`directory`]: opening a recorded session and loading its frames
//!   ([`Session`]);
//! - [`writer`]: recording one ([`SessionWriter`]), usable from many threads;
//! - [`durable`]: crash- and power-safe writes (rename, flush, whole appends);
//! - [`summary`]: what `vocap inspect` prints ([`SessionSummary`]).

pub mod calibration;
pub mod directory;
pub mod durable;
pub mod manifest;
pub mod summary;
pub mod timestamps;
pub mod writer;

pub use calibration::{Calibration, CalibrationError, CalibrationMetadata};
pub use directory::{DropCounts, Session};
pub use manifest::{ManifestCamera, SessionInfo, SessionManifest};
pub use summary::{CameraSummary, SessionSummary};
pub use timestamps::{FrameTimestamp, TimestampRecord, Timestamps};
pub use writer::SessionWriter;

use std::path::PathBuf;

/// The manifest's file name inside a session directory.
pub const MANIFEST_FILE: &str = "session.toml";
/// The calibration's file name inside a session directory.
pub const CALIBRATION_FILE: &str = "calibration.toml";
/// The optional capture-clock file inside a session directory.
pub const TIMESTAMPS_FILE: &str = "timestamps.csv";
/// The directory holding `frames/<camera>/<i>.png|.jpg`.
pub const FRAMES_DIR: &str = "frames";
/// The directory holding `background/<camera>.png`.
pub const BACKGROUND_DIR: &str = "background";

/// The file name of frame `frame` with extension `ext` (`"png"`, `"jpg"`):
/// the index zero-padded to 6 digits, `000042.png`.
pub fn frame_file_name(frame: usize, ext: &str) -> String {
    format!("{frame:06}.{ext}")
}

/// The most frames a session may hold (10^7: over 90 hours at 30 fps):
/// frame indices lie below it. A higher `frames` in `session.toml` or a
/// file name with a higher index is refused: it is a typo or a stray file,
/// and frame sets are planned over the whole index range.
pub const MAX_FRAMES: usize = 10_000_000;

/// The largest magnitude of a world coordinate, session units (a camera
/// translation in `calibration.toml`, a corner of `[volume]` in
/// `session.toml`): 10^9, a thousand kilometres in millimetres. Beyond it
/// a value is a typo or corruption, and the grids sized from it would not
/// fit in memory.
pub const MAX_COORDINATE: f64 = 1e9;

/// The frame rates a session may have, frames per second: from one frame
/// in 1000 s (time-lapse) to a million per second (high-speed cameras).
pub const FPS_RANGE: std::ops::RangeInclusive<f64> = 1e-3..=1e6;

/// `name` (a session's name) made into one safe path component, for the
/// directories named after it (`--idle --record-root ROOT` records session
/// `n` into `ROOT/<name>-<nnn>`): path separators, control characters and
/// a leading dot become `_`, so the directory never leaves its root (a
/// name `x/../../escaped` gives `x_.._.._escaped`); an empty name gives
/// `session`.
pub fn directory_name(name: &str) -> String {
    let mut out: String = name
        .trim()
        .chars()
        .map(|c| {
            if c == '/' || c == '\\' || c.is_control() {
                '_'
            } else {
                c
            }
        })
        .collect();
    if out.starts_with('.') {
        out.replace_range(..1, "_");
    }
    if out.is_empty() {
        out.push_str("session");
    }
    out
}

/// Why `name` cannot name a camera, or `Ok` when it can. A camera name
/// names `frames/<name>/` and `background/<name>.png` and is the first
/// field of `timestamps.csv`, so it must be non-empty, must not be `.` or
/// `..`, and must hold no `/`, `\`, `,` or control character and no
/// leading or trailing whitespace. Used by `session.toml` and
/// `calibration.toml` alike.
pub fn valid_camera_name(name: &str) -> Result<(), &'static str> {
    if name.is_empty() {
        Err("is empty")
    } else if name.contains(['/', '\\']) || name == "." || name == ".." {
        Err("cannot name a directory frames/<name>/")
    } else if name.contains(',') || name.chars().any(char::is_control) {
        Err("cannot hold a comma or control character (it is a field of timestamps.csv)")
    } else if name.trim() != name {
        Err("has leading or trailing whitespace")
    } else {
        Ok(())
    }
}

/// A serde message with Rust type names replaced by what a user reads:
/// "expected usize" becomes "expected a non-negative integer".
pub(crate) fn plain_serde_message(message: &str) -> String {
    let mut out = message.to_string();
    for (rust, plain) in [
        ("usize", "a non-negative integer"),
        ("u64", "a non-negative integer"),
        ("u32", "a non-negative integer"),
        ("u16", "a non-negative integer"),
        ("u8", "a non-negative integer"),
        ("i64", "an integer"),
        ("i32", "an integer"),
        ("f64", "a number"),
        ("f32", "a number"),
    ] {
        out = out.replace(&format!("expected {rust}"), &format!("expected {plain}"));
    }
    out
}

/// Errors opening, validating or writing a session directory. Each names
/// the file, camera or frame concerned.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// A file or directory could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The file or directory.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A file or directory could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The file or directory.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// `session.toml` is not valid TOML.
    #[error("{}: malformed TOML{}: {message}", path.display(), line_suffix(*line))]
    ManifestSyntax {
        /// The manifest file.
        path: PathBuf,
        /// 1-based line of the error, when known.
        line: Option<usize>,
        /// The parser's message.
        message: String,
    },
    /// A `session.toml` key is missing, of the wrong type or out of range.
    #[error("{}: key `{key}`{}: {problem}", path.display(), line_suffix(*line))]
    Manifest {
        /// The manifest file.
        path: PathBuf,
        /// Dotted key path (`session.fps`, `cameras[1].width`).
        key: String,
        /// 1-based line, when known.
        line: Option<usize>,
        /// What is wrong.
        problem: String,
    },
    /// The calibration file is invalid.
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
    /// The session has no calibration, which processing requires.
    #[error(
        "{} not found: processing needs the camera calibration \
         (anipose calibration.toml, docs/FORMATS.md section 2)",
        path.display()
    )]
    NoCalibration {
        /// Where the calibration was looked for.
        path: PathBuf,
    },
    /// A camera of the manifest has no table in the calibration.
    #[error("camera {camera:?} of {} is not in {}", manifest.display(), calibration.display())]
    CameraNotCalibrated {
        /// The camera name.
        camera: String,
        /// The manifest file.
        manifest: PathBuf,
        /// The calibration file.
        calibration: PathBuf,
    },
    /// Manifest and calibration disagree on a camera's image size.
    #[error(
        "camera {camera:?}: {} says {}x{} but {} says {}x{}",
        manifest.display(), manifest_size.0, manifest_size.1,
        calibration.display(), calibration_size.0, calibration_size.1
    )]
    CalibrationSize {
        /// The camera name.
        camera: String,
        /// The manifest file.
        manifest: PathBuf,
        /// Width and height in the manifest.
        manifest_size: (u32, u32),
        /// The calibration file.
        calibration: PathBuf,
        /// Width and height in the calibration.
        calibration_size: (u32, u32),
    },
    /// An image whose size is not the camera's.
    #[error(
        "camera {camera:?}: {} is {}x{}, the session says {}x{}",
        path.display(), found.0, found.1, expected.0, expected.1
    )]
    ImageSize {
        /// The camera name.
        camera: String,
        /// The image file.
        path: PathBuf,
        /// Width and height of the image.
        found: (u32, u32),
        /// Width and height of the camera.
        expected: (u32, u32),
    },
    /// An image could not be decoded or encoded.
    #[error("camera {camera:?}: {}: {source}", path.display())]
    Image {
        /// The camera name.
        camera: String,
        /// The image file.
        path: PathBuf,
        /// The codec error.
        source: image::ImageError,
    },
    /// Two files hold the same frame (`000003.png` and `000003.jpg`).
    #[error("camera {camera:?}, frame {frame}: both {} and {} exist", first.display(), second.display())]
    DuplicateFrame {
        /// The camera name.
        camera: String,
        /// The frame index.
        frame: usize,
        /// One file.
        first: PathBuf,
        /// The other.
        second: PathBuf,
    },
    /// A malformed line of `timestamps.csv`.
    #[error("{}: line {line}: {problem}", path.display())]
    Timestamps {
        /// The timestamps file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        problem: String,
    },
    /// A camera index beyond the session's cameras.
    #[error("no camera with index {index}: the session has {count} cameras")]
    NoSuchCamera {
        /// The index asked for.
        index: usize,
        /// Number of cameras.
        count: usize,
    },
    /// A frame index beyond the session's frames.
    #[error("camera {camera:?}: frame {frame} is beyond the session's {frames} frames")]
    FrameOutOfRange {
        /// The camera name.
        camera: String,
        /// The frame asked for.
        frame: usize,
        /// The session's frame count.
        frames: usize,
    },
    /// A session path that does not exist.
    #[error("{}: no such session directory", path.display())]
    NoSuchSession {
        /// The path given.
        path: PathBuf,
    },
    /// A directory without `session.toml`.
    #[error("{} is not a vocap session directory (no {})", path.display(), MANIFEST_FILE)]
    NotASession {
        /// The directory.
        path: PathBuf,
    },
    /// A frame file whose index is not below [`MAX_FRAMES`].
    #[error(
        "camera {camera:?}: {} has frame index {frame}, beyond the limit of {MAX_FRAMES} \
         frames; remove or rename it",
        path.display()
    )]
    FrameIndexTooLarge {
        /// The camera name.
        camera: String,
        /// The file.
        path: PathBuf,
        /// Its index.
        frame: usize,
    },
    /// [`SessionWriter::create`] refuses to overwrite a session.
    #[error("{} already exists: refusing to overwrite a recorded session", path.display())]
    AlreadyExists {
        /// The existing manifest.
        path: PathBuf,
    },
}

fn line_suffix(line: Option<usize>) -> String {
    line.map(|l| format!(" (line {l})")).unwrap_or_default()
}

#[cfg(test)]
pub(crate) mod testing;
#[cfg(test)]
mod tests;
