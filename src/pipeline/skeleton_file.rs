//! Skeleton files: `skeletons/<i>.json` (docs/FORMATS.md section 3) written by
//! `vocap process`, and the skeleton of a single mesh file read from PLY
//! (`vocap skeleton MESH.ply --out skel.json`).

use super::offline::PipelineError;
use crate::skeleton::{Skeleton, SkeletonConfig, SkeletonOutput, Skeletonizer};
use crate::surface::ply::read_ply;
use std::path::{Path, PathBuf};

/// `<out>/skeletons/<frame>.json`, the frame index zero-padded to 6 digits
/// as in `frames/`.
pub fn skeleton_path(out: &Path, frame: usize) -> PathBuf {
    out.join("skeletons").join(format!("{frame:06}.json"))
}

/// Write `skeleton` as JSON (docs/FORMATS.md `skeletons/<i>.json`) to `path`.
pub fn write_skeleton(path: &Path, skeleton: &Skeleton) -> Result<(), PipelineError> {
    let json = serde_json::to_vec(skeleton).map_err(|e| PipelineError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    std::fs::write(path, json).map_err(|e| PipelineError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// The skeleton of the mesh in the PLY file `path`, labelled `frame`.
/// Errors name the file: unreadable or malformed PLY, or a mesh that cannot
/// be a surface (empty, a single triangle, non-finite coordinates).
pub fn skeletonize_ply(
    path: &Path,
    config: &SkeletonConfig,
    frame: usize,
) -> Result<SkeletonOutput, PipelineError> {
    let skeletonizer = Skeletonizer::new(config.clone())?;
    let mesh = read_ply(path)?;
    skeletonizer
        .process(&mesh, frame)
        .map_err(|source| PipelineError::Mesh {
            path: path.to_path_buf(),
            source,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skeleton_files_are_named_by_six_digit_frame() {
        assert_eq!(
            skeleton_path(Path::new("out"), 12),
            Path::new("out/skeletons/000012.json")
        );
    }

    #[test]
    fn a_written_skeleton_reads_back_in_the_formats_md_shape() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.json");
        let skeleton = Skeleton {
            frame: 12,
            nodes: vec![[0.0, 0.0, 0.0], [1.0, 0.5, 0.25]],
            edges: vec![[0, 1]],
            tips: vec![1],
            flags: vec![crate::skeleton::SkeletonFlag::Loop],
            info: Vec::new(),
        };
        write_skeleton(&path, &skeleton).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["frame"], 12);
        assert_eq!(v["nodes"][1][1], 0.5);
        assert_eq!(v["edges"][0][1], 1);
        assert_eq!(v["tips"][0], 1);
        assert_eq!(v["flags"][0], "loop");
        let back: Skeleton = serde_json::from_str(&text).unwrap();
        assert_eq!(back, skeleton);
    }

    #[test]
    fn a_missing_mesh_file_is_named_in_the_error() {
        let e = skeletonize_ply(
            Path::new("/nonexistent/mesh.ply"),
            &SkeletonConfig::default(),
            0,
        )
        .unwrap_err();
        assert!(e.to_string().contains("/nonexistent/mesh.ply"), "{e}");
    }
}
