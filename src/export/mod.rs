//! Exports of a [`Spine`](crate::spine::Spine) for other tools (docs/FORMATS.md
//! section 3, "Exports"; `vocap export DIR --format F [--out FILE]`,
//! default `DIR/spine.<ext>`):
//!
//! - [`bvh`]: BioVision hierarchy and motion (Blender, MotionBuilder): a
//!   joint per Spine node following the graph G, offsets from the first
//!   frame, rotations per frame from the node frames.
//! - [`trc`]: the OpenSim / Pose2Sim marker format: every Spine node a named
//!   virtual marker (`LIMB03_NODE07`) over time.
//! - [`c3d`]: the biomechanics standard binary marker file (Vicon, Qualisys,
//!   OpenSim, ezc3d): the same markers, float data, residuals saying which
//!   nodes were observed.
//! - [`gltf`]: glTF 2.0 binary (`.glb`): a node per Spine node in the
//!   hierarchy of G, animated by translation and rotation channels.
//!
//! Exports are plain functions from a Spine to text or bytes; writing the
//! file is [`write_export`]. What the marker formats share (the marker
//! order and names, the check that there is something to export) lives
//! here once.

pub mod articulated_bvh;
pub mod articulated_gltf;
pub mod bvh;
pub mod c3d;
pub mod gltf;
pub mod trc;

use crate::articulate::Articulated;
use crate::geometry::Vector3;
use crate::geometry::basis::perpendicular_pair;
use crate::spine::Spine;
use nalgebra::Matrix3;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why a Spine could not be exported.
#[derive(Debug, Error)]
pub enum ExportError {
    /// The Spine cannot be expressed in the format.
    #[error("{format} export: {what}")]
    Unsupported {
        /// The format (`bvh`, `trc`, `c3d`, `gltf`).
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

/// Marker / joint / node name of node `node` of limb `limb`
/// (`LIMB03_NODE07`), the same in every export.
pub fn node_name(limb: usize, node: usize) -> String {
    format!("LIMB{limb:02}_NODE{node:02}")
}

/// One Spine node as a marker: node `node` (0 = proximal) of limb `limb`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Marker {
    /// Limb id (into [`Spine::limbs`]).
    pub limb: usize,
    /// Node index along the limb, proximal (0) to distal.
    pub node: usize,
}

impl Marker {
    /// The marker's name ([`node_name`]).
    pub fn name(&self) -> String {
        node_name(self.limb, self.node)
    }
}

/// Every Spine node as a marker, in the order the marker formats write
/// them: limbs in id order, each limb's nodes proximal to distal.
pub fn markers(spine: &Spine) -> Vec<Marker> {
    spine
        .limbs
        .iter()
        .flat_map(|l| (0..l.samples).map(move |node| Marker { limb: l.id, node }))
        .collect()
}

/// Named markers over time: what the marker formats (TRC, C3D) write, made
/// from the Spine's nodes ([`MarkerSet::of_spine`]) or the articulated
/// skeleton's joint centres ([`MarkerSet::of_articulated`]).
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerSet {
    /// Length unit of the positions.
    pub units: String,
    /// Frames per second.
    pub fps: f64,
    /// Marker names, in the order of every frame's positions.
    pub names: Vec<String>,
    /// One line per marker saying what it is.
    pub descriptions: Vec<String>,
    /// One entry per pose, in increasing session frame order.
    pub frames: Vec<MarkerFrame>,
}

/// The markers in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerFrame {
    /// Session frame index.
    pub frame: usize,
    /// Position of every marker (world, `units`).
    pub positions: Vec<[f64; 3]>,
    /// Per marker: false where it was interpolated (modelled).
    pub observed: Vec<bool>,
}

impl MarkerSet {
    /// Every Spine node as a marker ([`markers`] order and names), observed
    /// where its limb was.
    pub fn of_spine(spine: &Spine) -> Self {
        let markers = markers(spine);
        Self {
            units: spine.units.clone(),
            fps: spine.fps,
            names: markers.iter().map(Marker::name).collect(),
            descriptions: markers
                .iter()
                .map(|m| {
                    let limb = &spine.limbs[m.limb];
                    let from = limb
                        .parent
                        .map_or("root".to_string(), |p| format!("limb {p}"));
                    format!(
                        "limb {} node {} of {} (from {from})",
                        m.limb, m.node, limb.samples
                    )
                })
                .collect(),
            frames: spine
                .poses
                .iter()
                .map(|pose| MarkerFrame {
                    frame: pose.frame,
                    positions: markers
                        .iter()
                        .map(|m| pose.limbs[m.limb].nodes[m.node])
                        .collect(),
                    observed: markers
                        .iter()
                        .map(|m| pose.limbs[m.limb].observed)
                        .collect(),
                })
                .collect(),
        }
    }

    /// The articulated skeleton's joint centres as markers: `ROOT` (the
    /// root joint), then per bone its head, `LIMB<L>_JOINT<k>` (the joint at
    /// the head of `LIMB<L>_BONE<k>`), and after the last bone of a limb
    /// with no child its tail, `LIMB<L>_END` (the end effector); positions
    /// by forward kinematics ([`Articulated::world_pose`]), observed where
    /// the bone's limb was.
    pub fn of_articulated(art: &Articulated) -> Self {
        let mut names = vec!["ROOT".to_string()];
        let mut descriptions = vec!["the root joint (root junction)".to_string()];
        // (bone, tail instead of head)
        let mut points = vec![(0usize, false)];
        for (b, bone) in art.bones.iter().enumerate().skip(1) {
            let limb = bone.limb.unwrap_or(0);
            let k = bone.name.rsplit("_BONE").next().unwrap_or("00");
            names.push(format!("LIMB{limb:02}_JOINT{k}"));
            descriptions.push(format!(
                "{} joint at the head of {}",
                serde_json::to_string(&bone.joint)
                    .unwrap_or_default()
                    .trim_matches('"'),
                bone.name
            ));
            points.push((b, false));
            if !art.bones.iter().any(|c| c.parent == Some(b)) {
                names.push(format!("LIMB{limb:02}_END"));
                descriptions.push(format!("end of {} (limb tip)", bone.name));
                points.push((b, true));
            }
        }
        let frames = (0..art.frames.len())
            .map(|k| {
                let pose = art.world_pose(k);
                let f = &art.frames[k];
                MarkerFrame {
                    frame: f.frame,
                    positions: points
                        .iter()
                        .map(|&(b, tail)| {
                            let p = if tail { pose[b].tail } else { pose[b].head };
                            [p.x, p.y, p.z]
                        })
                        .collect(),
                    observed: points
                        .iter()
                        .map(|&(b, _)| match art.bones[b].limb {
                            Some(l) => f.observed.get(l).copied().unwrap_or(true),
                            None => f.observed.iter().any(|&o| o),
                        })
                        .collect(),
                }
            })
            .collect();
        Self {
            units: art.units.clone(),
            fps: art.fps,
            names,
            descriptions,
            frames,
        }
    }
}

/// Refuse a Spine that no export can express: no poses, no limbs, or a
/// pose whose limbs or nodes do not match G (`spine.json` read through
/// [`read_spine_json`](crate::spine::read_spine_json) is already checked;
/// this guards Spines built in memory).
pub fn check_exportable(spine: &Spine, format: &'static str) -> Result<(), ExportError> {
    let unsupported = |what: String| Err(ExportError::Unsupported { format, what });
    if spine.poses.is_empty() {
        return unsupported("the Spine has no poses".into());
    }
    if spine.limbs.is_empty() {
        return unsupported("the Spine has no limbs".into());
    }
    for (k, pose) in spine.poses.iter().enumerate() {
        if pose.limbs.len() != spine.limbs.len() {
            return unsupported(format!(
                "pose {k} (frame {}) has {} limbs, G has {}",
                pose.frame,
                pose.limbs.len(),
                spine.limbs.len()
            ));
        }
        for (lp, l) in pose.limbs.iter().zip(&spine.limbs) {
            if lp.nodes.len() != l.samples {
                return unsupported(format!(
                    "pose {k} (frame {}) limb {} has {} nodes, G says {}",
                    pose.frame,
                    l.id,
                    lp.nodes.len(),
                    l.samples
                ));
            }
        }
    }
    Ok(())
}

/// The bone frame of node `i` of a limb, world frame (columns e1, e2, e3;
/// e3 along the segment to node `i + 1`, or the previous segment at the
/// last node; e1 the node frame's major axis v1 made perpendicular to e3,
/// when the limb has frames). A rotation matrix (det +1).
pub fn bone_frame(
    nodes: &[[f64; 3]],
    frames: Option<&Vec<[[f64; 3]; 3]>>,
    i: usize,
) -> Matrix3<f64> {
    let n = nodes.len();
    let p = |k: usize| Vector3::from(nodes[k]);
    let seg = if i + 1 < n {
        p(i + 1) - p(i)
    } else {
        p(i) - p(i.saturating_sub(1))
    };
    let e3 = seg
        .try_normalize(1e-12)
        .or_else(|| frames.map(|f| Vector3::from(f[i][2])))
        .unwrap_or_else(Vector3::z);
    let v1 = frames
        .map(|f| Vector3::from(f[i][0]))
        .unwrap_or_else(|| perpendicular_pair(&e3).0);
    let e1 = (v1 - e3 * v1.dot(&e3))
        .try_normalize(1e-9)
        .unwrap_or_else(|| perpendicular_pair(&e3).0);
    let e2 = e3.cross(&e1);
    Matrix3::from_columns(&[e1, e2, e3])
}

/// Refuse a Spine whose limbs name a parent that is not an earlier limb
/// (the hierarchies of BVH and glTF are written parents first).
pub fn check_parents_first(spine: &Spine, format: &'static str) -> Result<(), ExportError> {
    for l in &spine.limbs {
        if l.parent.is_some_and(|p| p >= l.id) {
            return Err(ExportError::Unsupported {
                format,
                what: format!(
                    "limb {} has parent {:?}: parents must come first",
                    l.id, l.parent
                ),
            });
        }
    }
    Ok(())
}

/// Write export `bytes` (text or binary) to `path`.
pub fn write_export(path: &Path, bytes: &[u8]) -> Result<(), ExportError> {
    std::fs::write(path, bytes).map_err(|source| ExportError::Io {
        path: path.to_path_buf(),
        source,
    })
}
