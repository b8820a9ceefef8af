//! `calibration.toml` in the anipose / aniposelib / FreeMoCap format
//! (docs/FORMATS.md section 2): one `[cam_N]` table per camera (OpenCV pinhole
//! k1 k2 p1 p2 k3, or `fisheye = true` with k1..k4; Rodrigues rotation and
//! translation, world -> camera) and an optional `[metadata]` table.
//!
//! Reading parses into a [`toml::Table`] and validates by hand ([`parse`]),
//! so every error names the file, the table and the key. Writing
//! ([`write`]) lays the file out as aniposelib's `CameraGroup.dump` does and
//! writes floats so that they read back bit-exact.

pub(crate) mod parse;
pub(super) mod write;

use crate::geometry::Camera;
use std::path::{Path, PathBuf};

/// A multi-camera calibration: the `[cam_N]` tables in natural order of
/// `N` and the optional `[metadata]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// Cameras in the order of their table index (`cam_0`, `cam_1`, ...,
    /// `cam_10`: numeric, not lexicographic).
    pub cameras: Vec<Camera>,
    /// The `[metadata]` table.
    pub metadata: CalibrationMetadata,
}

/// The optional `[metadata]` table of an anipose calibration.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CalibrationMetadata {
    /// `adjusted`: whether bundle adjustment refined the calibration.
    pub adjusted: Option<bool>,
    /// `error`: RMS reprojection error in pixels.
    pub error: Option<f64>,
    /// Every other metadata key (FreeMoCap writes board sizes and the like),
    /// kept as read so that they survive a round trip.
    pub extra: toml::Table,
}

/// Errors reading or writing a calibration file. Each names the file and,
/// where it applies, the table (`cam_N` or `metadata`) and key concerned.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// The file could not be read.
    #[error("cannot read calibration {}: {source}", path.display())]
    Read {
        /// The calibration file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file could not be written.
    #[error("cannot write calibration {}: {source}", path.display())]
    Write {
        /// The calibration file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The text is not valid TOML.
    #[error("{}: malformed TOML{}: {message}", path.display(), line_suffix(*line))]
    Syntax {
        /// The calibration file.
        path: PathBuf,
        /// 1-based line of the error, when the parser knows it.
        line: Option<usize>,
        /// The parser's message.
        message: String,
    },
    /// A top-level key that is neither a camera table `[cam_N]` nor
    /// `[metadata]` (aniposelib would read it as a camera).
    #[error(
        "{}: top-level `{key}` is neither a camera table [cam_N] nor [metadata] \
         (aniposelib reads every other table as a camera)",
        path.display()
    )]
    UnexpectedTable {
        /// The calibration file.
        path: PathBuf,
        /// The offending top-level key.
        key: String,
    },
    /// The file holds no camera table.
    #[error("{}: no camera tables ([cam_0], [cam_1], ...)", path.display())]
    NoCameras {
        /// The calibration file.
        path: PathBuf,
    },
    /// Two camera tables with the same numeric index (`cam_1` and `cam_01`).
    #[error("{}: [{table}] and [{other}] have the same camera index", path.display())]
    DuplicateIndex {
        /// The calibration file.
        path: PathBuf,
        /// The first table.
        table: String,
        /// The second table.
        other: String,
    },
    /// A required key is absent.
    #[error("{}: [{table}] is missing key `{key}`", path.display())]
    MissingKey {
        /// The calibration file.
        path: PathBuf,
        /// The table.
        table: String,
        /// The missing key.
        key: String,
    },
    /// A value of the wrong TOML type.
    #[error("{}: [{table}] key `{key}`: expected {expected}, found {found}", path.display())]
    WrongType {
        /// The calibration file.
        path: PathBuf,
        /// The table.
        table: String,
        /// The key (with an index for array elements, e.g. `matrix[1][2]`).
        key: String,
        /// What the format requires.
        expected: &'static str,
        /// The TOML type found.
        found: &'static str,
    },
    /// An array of the wrong length or shape (e.g. a 2x3 `matrix`).
    #[error("{}: [{table}] key `{key}`: expected {expected}, found {found}", path.display())]
    WrongShape {
        /// The calibration file.
        path: PathBuf,
        /// The table.
        table: String,
        /// The key.
        key: String,
        /// The shape the format requires.
        expected: String,
        /// The shape found.
        found: String,
    },
    /// A number beyond the physical range of its key (a focal length of
    /// 1e300, a rotation of 1e308 radians).
    #[error(
        "{}: [{table}] key `{key}`: {value:?} is beyond the physical range (magnitude at most {bound:e})",
        path.display()
    )]
    OutOfRange {
        /// The calibration file.
        path: PathBuf,
        /// The table.
        table: String,
        /// The key, with element index.
        key: String,
        /// The largest magnitude allowed.
        bound: f64,
        /// The value read.
        value: f64,
    },
    /// `inf` or `nan` where a finite number is required.
    #[error("{}: [{table}] key `{key}`: {value} is not a finite number", path.display())]
    NonFinite {
        /// The calibration file.
        path: PathBuf,
        /// The table.
        table: String,
        /// The key, with element index.
        key: String,
        /// The value read.
        value: f64,
    },
    /// A focal length or image size that is zero or negative (or not a
    /// whole number, for sizes).
    #[error("{}: [{table}] key `{key}`: {problem}, found {value}", path.display())]
    NonPositive {
        /// The calibration file.
        path: PathBuf,
        /// The table.
        table: String,
        /// The key, with element index.
        key: String,
        /// What is required of the value.
        problem: &'static str,
        /// The value read.
        value: f64,
    },
    /// A distortion vector whose length does not fit the lens model.
    #[error(
        "{}: [{table}] key `distortions`: {found} coefficients {}",
        path.display(),
        distortion_hint(*found, *fisheye)
    )]
    DistortionCount {
        /// The calibration file.
        path: PathBuf,
        /// The table.
        table: String,
        /// Number of coefficients found.
        found: usize,
        /// Whether the table says `fisheye = true`.
        fisheye: bool,
    },
    /// A camera name that cannot name a frames directory.
    #[error("{}: [{table}] key `name`: {name:?} {problem}", path.display())]
    InvalidName {
        /// The calibration file.
        path: PathBuf,
        /// The table.
        table: String,
        /// The name read.
        name: String,
        /// What is wrong with it.
        problem: &'static str,
    },
    /// Two camera tables with the same `name`.
    #[error("{}: [{table}] and [{other}] both have name = {name:?}", path.display())]
    DuplicateName {
        /// The calibration file.
        path: PathBuf,
        /// The first table with that name.
        table: String,
        /// The second table with that name.
        other: String,
        /// The repeated name.
        name: String,
    },
}

fn line_suffix(line: Option<usize>) -> String {
    line.map(|l| format!(" at line {l}")).unwrap_or_default()
}

fn distortion_hint(found: usize, fisheye: bool) -> &'static str {
    match (found, fisheye) {
        (_, true) => "with fisheye = true: the fisheye model takes 4 [k1, k2, k3, k4]",
        (4, false) => {
            "without fisheye = true: that is the fisheye model (add fisheye = true); \
             the pinhole model takes 5 [k1, k2, p1, p2, k3]"
        }
        _ => "but the pinhole model takes 5 [k1, k2, p1, p2, k3]",
    }
}

impl Calibration {
    /// Read and validate a `calibration.toml`.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, CalibrationError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| CalibrationError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, path)
    }

    /// Parse and validate calibration text; `source` names the file in
    /// errors.
    pub fn from_toml_str(text: &str, source: &Path) -> Result<Self, CalibrationError> {
        parse::parse(text, source)
    }

    /// The file text, laid out as aniposelib writes it: one `[cam_N]` table
    /// per camera in order, then `[metadata]`; floats in Rust's shortest
    /// round-trip form, so reading it back gives the same numbers.
    pub fn to_toml_string(&self) -> String {
        write::to_toml_string(self)
    }

    /// Write [`Calibration::to_toml_string`] to `path`.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), CalibrationError> {
        let path = path.as_ref();
        std::fs::write(path, self.to_toml_string()).map_err(|source| CalibrationError::Write {
            path: path.to_path_buf(),
            source,
        })
    }

    /// The camera called `name`.
    pub fn camera(&self, name: &str) -> Option<&Camera> {
        self.cameras.iter().find(|c| c.name == name)
    }

    /// Position of the camera called `name` in [`Calibration::cameras`].
    pub fn camera_index(&self, name: &str) -> Option<usize> {
        self.cameras.iter().position(|c| c.name == name)
    }
}

#[cfg(test)]
mod tests;
