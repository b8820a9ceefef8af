//! The per-frame exploratory skeleton (thesis 3.2; DESIGN.md stage 5).
//!
//! The surface mesh is read as a graph weighted by edge length. Limb tips
//! E_t are the extrema of (approximate) average geodesic distance (Hilaga et
//! al. 2001). From each tip, geodesic distance is quantized into N level
//! sets; each connected component of a level set (a ring) becomes a node at
//! its centroid and nodes of touching rings are linked into a tree. The
//! per-tip trees are merged by leaf-seeking topology matching into the
//! frame's skeleton S_t, whose leaves are E_t.
//!
//! This file is the contract between the stage and its users (the pipeline,
//! the CLI, the Spine): [`Skeletonizer::process`] turns a [`Mesh`] into a
//! [`Skeleton`]; [`Skeleton`] serializes as `skeletons/<i>.json`
//! (FORMATS.md).

use crate::geometry::{Mesh, Point3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Settings of the skeleton stage (the `[skeleton]` table of a
/// configuration).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SkeletonConfig {
    /// Number of geodesic level sets per tip (thesis: 30 for most subjects,
    /// 100 for the camel). `None`: chosen from the mesh density so that a
    /// level set is at least ~2 edge lengths wide.
    pub levels: Option<usize>,
}

impl Default for SkeletonConfig {
    fn default() -> Self {
        Self { levels: None }
    }
}

/// What was wrong with a frame's surface and repaired before or while its
/// skeleton was built (FORMATS.md `flags`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SkeletonFlag {
    /// Genus > 0 (or limbs touching): a cycle of the skeleton was broken at
    /// its worst node.
    Loop,
    /// The mesh had several connected components; the largest was kept.
    Components,
    /// The mesh had non-manifold edges.
    NonManifold,
    /// The mesh had boundary edges (it is not closed).
    Open,
    /// The mesh had zero-area triangles.
    Degenerate,
    /// Isolated vertices (in no triangle) were ignored.
    IsolatedVertices,
}

/// Per-node measurements of the ring a node stands for (thesis 3.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NodeInfo {
    /// Node cost C_i = (s1^2 + s2^2 + s3^2) / |ring| from the SVD of the
    /// mean-centred ring points: how far the ring is from a round, planar
    /// cross-section (session units squared).
    pub cost: f64,
    /// Local frame, rows v1 (major axis of the ring), v2 (minor axis) and
    /// v1 x v2 (the ring's normal, along the limb).
    pub frame: [[f64; 3]; 3],
    /// Mean distance from the node to its ring points: the local limb
    /// radius, session units.
    pub radius: f64,
}

/// One frame's skeleton S_t: a tree of 3D nodes whose leaves are the limb
/// tips E_t. Serializes as FORMATS.md `skeletons/<i>.json` (`info` is an
/// optional extension readers may ignore).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skeleton {
    /// The session frame index.
    pub frame: usize,
    /// Node positions, session units, world frame.
    pub nodes: Vec<[f64; 3]>,
    /// Tree edges as pairs of node indices.
    pub edges: Vec<[u32; 2]>,
    /// Indices of the nodes that are limb tips (the leaves; |E_t| =
    /// `tips.len()`).
    pub tips: Vec<u32>,
    /// What was repaired (empty for a clean closed manifold of genus 0).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub flags: Vec<SkeletonFlag>,
    /// Per-node ring measurements, parallel to `nodes`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub info: Vec<NodeInfo>,
}

impl Skeleton {
    /// Node `i` as a point.
    pub fn node(&self, i: usize) -> Point3 {
        let [x, y, z] = self.nodes[i];
        Point3::new(x, y, z)
    }
}

/// Where the time of one skeletonization went, milliseconds.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SkeletonTimings {
    /// Building and validating the mesh graph.
    pub graph_ms: f64,
    /// Finding the limb tips (AGD).
    pub tips_ms: f64,
    /// All per-tip level-set skeletons.
    pub per_tip_ms: f64,
    /// Merging them into one tree.
    pub merge_ms: f64,
}

/// A skeleton with what the stage measured while building it.
#[derive(Debug, Clone, PartialEq)]
pub struct SkeletonOutput {
    /// The frame's skeleton.
    pub skeleton: Skeleton,
    /// Level sets used per tip.
    pub levels: usize,
    /// Genus of the (kept component of the) mesh, from its Euler
    /// characteristic.
    pub genus: i64,
    /// Connected components dropped (all but the largest).
    pub components_dropped: usize,
    /// Time per stage.
    pub timings: SkeletonTimings,
}

/// Why a mesh has no skeleton: only input that cannot be a surface.
#[derive(Debug, Error, PartialEq)]
pub enum SkeletonError {
    /// A configuration value is out of range.
    #[error("skeleton config: `{key}` = {value} is invalid: {reason}")]
    Config {
        /// The key in the `[skeleton]` table.
        key: &'static str,
        /// The offending value, as written.
        value: String,
        /// What the value must be.
        reason: &'static str,
    },
    /// The mesh has too few triangles to be a closed surface.
    #[error("the mesh has {triangles} triangle(s): too few to be a surface")]
    TooSmall {
        /// Triangles in the mesh.
        triangles: usize,
    },
    /// A vertex coordinate is NaN or infinite.
    #[error("vertex {vertex} has a non-finite coordinate")]
    NonFinite {
        /// The vertex index.
        vertex: usize,
    },
    /// A triangle names a vertex that does not exist.
    #[error("triangle {triangle} names vertex {index}, but the mesh has {vertices}")]
    BadIndex {
        /// The triangle index.
        triangle: usize,
        /// The vertex index it names.
        index: u32,
        /// Vertices in the mesh.
        vertices: usize,
    },
}

/// The skeleton stage: a mesh in, its skeleton out. Pure computation (rayon
/// inside); deterministic whatever the thread count.
#[derive(Debug, Clone)]
pub struct Skeletonizer {
    config: SkeletonConfig,
}

impl Skeletonizer {
    /// A stage with these settings; refuses out-of-range values.
    pub fn new(config: SkeletonConfig) -> Result<Self, SkeletonError> {
        if let Some(n) = config.levels
            && !(3..=1000).contains(&n)
        {
            return Err(SkeletonError::Config {
                key: "levels",
                value: n.to_string(),
                reason: "must be between 3 and 1000",
            });
        }
        Ok(Self { config })
    }

    /// The settings.
    pub fn config(&self) -> &SkeletonConfig {
        &self.config
    }

    /// The skeleton of one frame's mesh (`frame` is copied into the
    /// result).
    pub fn process(&self, mesh: &Mesh, frame: usize) -> Result<SkeletonOutput, SkeletonError> {
        let _ = (mesh, frame);
        unimplemented!("the skeleton algorithm is being written on branch skel-core")
    }
}
