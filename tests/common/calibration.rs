//! Helpers of the calibration CLI tests (wand and checkerboard).

use std::path::{Path, PathBuf};

/// The JSON report `path` (`NAME.report.json`, written beside a
/// calibration).
pub fn report(path: &Path) -> serde_json::Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Frame `i` of camera `camera` in the session `dir` (PNG).
pub fn frame(dir: &Path, camera: &str, i: usize) -> PathBuf {
    dir.join(format!("frames/{camera}/{i:06}.png"))
}
