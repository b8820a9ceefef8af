//! Exports of a [`Spine`](crate::spine::Spine) for other tools (FORMATS.md
//! section 3, "Exports"; `vocap export DIR --format F [--out FILE]`,
//! default `DIR/spine.<ext>`):
//!
//! - [`bvh`]: BioVision hierarchy and motion (Blender, MotionBuilder): a
//!   joint per Spine node following the graph G, offsets from the first
//!   frame, rotations per frame from the node frames.
//! - [`trc`]: the OpenSim / Pose2Sim marker format: every Spine node a named
//!   virtual marker (`LIMB03_NODE07`) over time.
//!
//! Exports are plain functions from a Spine to text; writing the file is
//! [`write_export`].

pub mod bvh;
pub mod trc;

use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why a Spine could not be exported.
#[derive(Debug, Error)]
pub enum ExportError {
    /// The Spine cannot be expressed in the format.
    #[error("{format} export: {what}")]
    Unsupported {
        /// The format (`bvh`, `trc`).
        format: &'static str,
        /// What about the Spine prevents it.
        what: String,
    },
    /// The file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The output file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// Marker / joint name of node `node` of limb `limb` (`LIMB03_NODE07`).
pub fn node_name(limb: usize, node: usize) -> String {
    format!("LIMB{limb:02}_NODE{node:02}")
}

/// Write export `text` to `path`.
pub fn write_export(path: &Path, text: &str) -> Result<(), ExportError> {
    std::fs::write(path, text).map_err(|source| ExportError::Io {
        path: path.to_path_buf(),
        source,
    })
}
