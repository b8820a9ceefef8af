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
//! (docs/FORMATS.md). The steps live in submodules:
//!
//! - `graph`: the CSR mesh graph and the validation of the mesh (flags).
//! - `geodesic`: Dijkstra with reused buffers (bounded or whole).
//! - `coarse`: the clustered graph the AGD is computed on, and the
//!   placement of its maxima on the mesh.
//! - `tips`: AGD from farthest-point base points, persistent maxima.
//! - `candidates`: a tip candidate's end-cap and girth tests.
//! - `levels`: the per-tip level-set skeleton (exact contours, rings,
//!   fragments, junction and end bands, end-cap centres, cycle breaking).
//! - `ring`: ring cost, radius and frame from the scatter matrix.
//! - `merge`: topology matching of the per-tip trees into one.
//! - `centre`: junctions re-centred on the inscribed ball, limb nodes on
//!   the medial axis.
//! - `protrusion`: a tip's protrusion beyond its junction's ball in its own
//!   radii (a body end or a rump is no limb).
//!
//! Determinism: every parallel step (AGD base points, tip candidates,
//! per-tip skeletons) computes independent results collected in index
//! order, and every choice is tie-broken by index, so the skeleton is
//! bit-identical whatever the thread count.

mod candidates;
mod centre;
mod coarse;
mod geodesic;
mod graph;
mod levels;
mod merge;
mod protrusion;
mod ring;
mod tips;

#[cfg(test)]
mod tests;

use crate::geometry::{Mesh, Point3, Vector3};
use candidates::Tested;
use geodesic::Dijkstra;
use graph::MeshGraph;
use levels::{LevelParams, TipLevels, TipSkeleton};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;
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
    /// Width of a level set in mean edge lengths when `levels` is `None`
    /// (default 2.5: wide enough that every level set closes a ring around
    /// the thinnest limb).
    pub level_width_edges: f64,
    /// Base points of the approximate average geodesic distance, spread by
    /// farthest-point sampling (Hilaga et al. 2001; default 8).
    pub agd_samples: usize,
    /// Side of the grid cells that cluster the mesh for the AGD, in mean
    /// edge lengths (2.5: about 8 vertices a cluster), or 0 to compute the
    /// AGD on the mesh itself (the default). With cells the AGD's
    /// Dijkstras run on an eighth of the vertices and each significant
    /// maximum is carried back to a vertex of its cell. At 2.5 it finds the
    /// same tips on the SDF, rough and carved meshes of every creature
    /// (full size, `examples/skeleton_accuracy -- 12 24`), nearer the axes
    /// with `tip_apex` (CI-size SDF meshes: starfish 0.015 against 0.053 limb
    /// radii without the apex), and took a 100k-triangle quadruped from
    /// ~54 to ~48 ms (the tips phase ~20 to ~11 ms) before the candidate
    /// tests and tip trees ran together (the default takes ~47-49 ms since).
    /// It is off by default
    /// because it moves the nodes of the carved biped's Spine
    /// (`tests/spine_cli.rs`, mean over every node, target 0.2 radii) from
    /// 0.195 to 0.201; 4 edges brings that to 0.197 but loses the biped's
    /// half-tucked arm on 1 of 12 full-size SDF poses.
    pub agd_cell_edges: f64,
    /// With clustered cells, move each significant maximum to its end
    /// cap's apex on the mesh, found from the limb's axis (default true: the
    /// carried-back maximum sits a few edges off the apex, which tilts the
    /// level sets: a rod's middle ring 33 degrees off its axis). Costs
    /// 0.3-3.6 ms a 100k-triangle quadruped (medians of 20 runs of
    /// `examples/skeleton_speed`, with and without).
    pub tip_apex: bool,
    /// A limb tip's significance: the persistence of its AGD maximum (the
    /// AGD drop to the saddle where it joins a higher maximum, about the
    /// limb's length beyond the body) must reach this many local limb radii
    /// (the radius of the tip's end cap; default 1.5: limbs
    /// shorter than ~2 local radii are no limbs, the AGD growing a little
    /// slower than the distance along a limb). The quadruped's hump scores
    /// below 0.6, the biped's head about 1.9.
    pub tip_radii: f64,
    /// ... and this fraction of the mesh's geodesic radius (half its
    /// geodesic diameter; default 0.02): a noise floor only. Whether a
    /// protrusion is a limb is told by its own radii (`tip_radii`, and the
    /// girth past its cap), never by the size of the whole creature: a
    /// floor of a tenth of the geodesic radius lost legs three of their
    /// radii long on a long low body (on the zoo's development seeds 0-7
    /// at 640x480, 30 frames: 52 of 89 such tips missed at 0.1, 1 at 0.02;
    /// frames with the right |E_t| 62.9% -> 87.1%).
    pub tip_body_fraction: f64,
    /// ... and, on the merged skeleton, the tip must protrude this many of
    /// its own ring radii beyond the inscribed ball of the junction it
    /// hangs from (`protrusion`): a rounded body end or a rump past the
    /// last limb root, whose AGD persistence is the body's length, reaches
    /// only about one body radius past that ball. 0 turns the test off.
    /// Needs `recentre`.
    pub tip_protrusion: f64,
    /// Rings shorter than this fraction of the median ring length are
    /// fragments (noise islands) merged into their band (default 0.2).
    pub fragment: f64,
    /// The tip node is the centroid of the contour at geodesic distance
    /// `cap_factor (pi / 2) r` from the tip, `r` the contour's radius: the
    /// end cap's equator for 1; default 1.1, just past it on the axis.
    pub cap_factor: f64,
    /// Junctions joined by a limb shorter than this many ring radii (in a
    /// per-tip tree), or whose re-centred positions lie within this times
    /// the larger of their inscribed-ball radii, are one metanode
    /// (default 1).
    pub metanode_radii: f64,
    /// Re-centre junctions on the largest inscribed ball near them (the
    /// distance field) and drop the limb nodes inside it (default true).
    pub recentre: bool,
    /// Limb nodes closer to a re-centred junction than this many ball radii
    /// are dropped (default 1.25: their rings cross the junction).
    pub junction_ball: f64,
    /// Move each limb node onto the medial axis: to the centre of the
    /// largest inscribed ball centred in its cross-section, at most this
    /// many ring radii from the ring's centroid (default 0.5; 0 keeps the
    /// centroids, the thesis' nodes). Needs `recentre`.
    pub medial_shift: f64,
}

impl Default for SkeletonConfig {
    fn default() -> Self {
        Self {
            levels: None,
            level_width_edges: 2.5,
            agd_samples: 8,
            agd_cell_edges: 0.0,
            tip_apex: true,
            tip_radii: 1.5,
            tip_body_fraction: 0.02,
            tip_protrusion: protrusion::TIP_PROTRUSION,
            fragment: 0.2,
            cap_factor: 1.1,
            metanode_radii: 1.0,
            recentre: true,
            junction_ball: 1.25,
            medial_shift: centre::MEDIAL_SHIFT,
        }
    }
}

impl SkeletonConfig {
    /// The defaults with `key=value` overrides, each a line of the
    /// `[skeleton]` table (`agd_samples=6`, `levels=30`), for examples and
    /// experiments; unknown keys and bad values are errors naming them.
    pub fn with_overrides<S: AsRef<str>>(pairs: &[S]) -> Result<Self, String> {
        let table: String = pairs
            .iter()
            .map(|p| {
                let p = p.as_ref();
                match p.split_once('=') {
                    Some((k, v)) => Ok(format!("{} = {}\n", k.trim(), v.trim())),
                    None => Err(format!("`{p}` is not KEY=VALUE")),
                }
            })
            .collect::<Result<_, _>>()?;
        toml::from_str(&table).map_err(|e| format!("skeleton overrides: {e}"))
    }

    /// [`SkeletonConfig::with_overrides`] from every `--set KEY=VALUE` in a
    /// command line, which are removed from `args`; also returns the pairs.
    pub fn from_set_args(args: &mut Vec<String>) -> Result<(Self, Vec<String>), String> {
        let mut sets = Vec::new();
        while let Some(i) = args.iter().position(|a| a == "--set") {
            if i + 1 >= args.len() {
                return Err("--set needs KEY=VALUE".into());
            }
            sets.push(args.remove(i + 1));
            args.remove(i);
        }
        Ok((Self::with_overrides(&sets)?, sets))
    }
}

/// What was wrong with a frame's surface and repaired before or while its
/// skeleton was built (docs/FORMATS.md `flags`).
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
/// tips E_t. Serializes as docs/FORMATS.md `skeletons/<i>.json` (`info` is an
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
    /// The AGD and its persistent maxima (the tip candidates).
    pub tips_ms: f64,
    /// Each candidate's tests (end cap, girth past it) and every kept
    /// tip's level-set skeleton, run together (a candidate's tree is built
    /// in the task that tested it).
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
        let positive = [
            ("level_width_edges", config.level_width_edges),
            ("tip_radii", config.tip_radii),
            ("cap_factor", config.cap_factor),
        ];
        for (key, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(SkeletonError::Config {
                    key,
                    value: value.to_string(),
                    reason: "must be a positive finite number",
                });
            }
        }
        let non_negative = [
            ("tip_body_fraction", config.tip_body_fraction),
            ("tip_protrusion", config.tip_protrusion),
            ("agd_cell_edges", config.agd_cell_edges),
            ("fragment", config.fragment),
            ("metanode_radii", config.metanode_radii),
            ("junction_ball", config.junction_ball),
            ("medial_shift", config.medial_shift),
        ];
        for (key, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(SkeletonError::Config {
                    key,
                    value: value.to_string(),
                    reason: "must be a finite number >= 0",
                });
            }
        }
        if !(1..=64).contains(&config.agd_samples) {
            return Err(SkeletonError::Config {
                key: "agd_samples",
                value: config.agd_samples.to_string(),
                reason: "must be between 1 and 64",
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
        let cfg = &self.config;
        let t0 = Instant::now();
        let (graph, report) = MeshGraph::build(mesh)?;
        let graph_ms = ms(t0);

        let t1 = Instant::now();
        // The AGD on the mesh (or the candidates of the clustered one) and
        // the geodesic diameter estimate: the farthest distance from a base.
        let agd =
            (cfg.agd_cell_edges <= 0.0).then(|| tips::average_geodesic(&graph, cfg.agd_samples));
        let (clustered_candidates, diameter) = match &agd {
            Some((_, d)) => (None, *d),
            None => {
                let (c, d) = self.tip_candidates(&graph);
                (Some(c), d)
            }
        };
        let width = match cfg.levels {
            Some(n) => diameter / n as f64,
            None => cfg.level_width_edges * graph.mean_edge,
        };
        let levels = ((diameter / width).round() as usize).clamp(1, 100_000);
        let params = LevelParams {
            width,
            fragment: cfg.fragment,
            cap_factor: cfg.cap_factor,
        };
        // Significance: against the body first (cheap), then against the
        // tip's own end-cap radius.
        let body_floor = cfg.tip_body_fraction * 0.5 * diameter;
        // The persistence sweep is one thread's; the global maximum, the
        // first candidate whatever the sweep finds, is tested (and its tree
        // built) on the other meanwhile.
        let (candidates, mut early): (Vec<tips::TipCandidate>, Option<(u32, Tested)>) =
            match (agd, clustered_candidates) {
                (Some((agd, _)), _) => rayon::join(
                    || tips::persistent_maxima(&graph, &agd),
                    || {
                        let top =
                            tips::global_maximum(&agd).filter(|t| t.persistence >= body_floor)?;
                        let mut dj = Dijkstra::default();
                        let tested = self.test_candidate(&graph, &mut dj, &top, diameter, &params);
                        Some((top.vertex, tested))
                    },
                ),
                (None, c) => (c.unwrap_or_default(), None),
            };
        for c in candidates
            .iter()
            .filter(|c| c.persistence < body_floor)
            .take(4)
        {
            let p = graph.pos[c.vertex as usize];
            tracing::debug!(
                frame,
                x = p.x,
                y = p.y,
                z = p.z,
                persistence = c.persistence,
                body_floor,
                "tip candidate below the body floor"
            );
        }
        let shortlist: Vec<tips::TipCandidate> = candidates
            .iter()
            .copied()
            .filter(|c| c.persistence >= body_floor)
            .take(merge::MAX_TIPS)
            .collect();
        let tips_ms = ms(t1);

        let t2 = Instant::now();
        // Each candidate's end-cap radius (and, from the clustered AGD, its
        // place on the mesh, then the cap again from there), and, for a
        // candidate that passes its tests, its level-set tree, in the same
        // task: the trees, most of the work, then spread over the threads
        // with the tests (a tree needs only its own tip; the other tips
        // are only needed to finish it). The normals and the vertex grid of
        // the junction re-centring (independent of the tips) are built
        // beside them, in the time the last tasks leave a thread idle.
        let test_and_build = |skip: Option<u32>| -> Vec<Option<Tested>> {
            shortlist
                .par_iter()
                .map_init(Dijkstra::default, |dj, c| {
                    (Some(c.vertex) != skip)
                        .then(|| self.test_candidate(&graph, dj, c, diameter, &params))
                })
                .collect()
        };
        let skip = early.as_ref().map(|e| e.0);
        let (tested, (normals, grid)) = rayon::join(
            || test_and_build(skip),
            || {
                if cfg.recentre {
                    (
                        graph.vertex_normals(),
                        Some(centre::vertex_grid(&graph.pos, graph.mean_edge)),
                    )
                } else {
                    (Vec::new(), None)
                }
            },
        );
        let mut keep: Vec<tips::TipCandidate> = Vec::new();
        let mut trees: Vec<TipLevels> = Vec::new();
        let tested = tested.into_iter().map(|t| {
            t.or_else(|| early.take().map(|e| e.1))
                .expect("the one candidate skipped was tested early")
        });
        for (c, (vertex, radius, base, tree)) in shortlist.iter().zip(tested) {
            let p = graph.pos[vertex as usize];
            let kept = self.passes(c.persistence, radius, base)
                && !keep.iter().any(|k| k.vertex == vertex);
            tracing::debug!(
                frame,
                x = p.x,
                y = p.y,
                z = p.z,
                persistence = c.persistence,
                radius,
                base,
                body_floor,
                mean_edge = graph.mean_edge,
                kept,
                "tip candidate"
            );
            if kept && let Some(tree) = tree {
                keep.push(tips::TipCandidate { vertex, ..*c });
                trees.push(tree);
            }
        }
        // A surface always has its global AGD maximum: with no significant
        // limb (a blob) it is the one tip, and the skeleton its diameter.
        if keep.is_empty()
            && let Some(&top) = candidates.first()
        {
            keep.push(top);
            let mut dj = Dijkstra::default();
            dj.run(&graph, &[top.vertex]);
            trees.push(levels::tip_levels(&graph, &dj, top.vertex, &params));
        }
        let per_tip_ms = ms(t2);
        let t3 = Instant::now();
        // The merged skeleton of the tips still standing; with
        // `tip_protrusion`, the tip that protrudes least beyond its
        // junction's ball, if under the limit, is no limb: it is dropped
        // and the rest merged again, until every tip protrudes enough.
        let mut standing: Vec<usize> = (0..keep.len()).collect();
        let (skels, mut refined) = loop {
            let tip_vertices: Vec<u32> = standing.iter().map(|&k| keep[k].vertex).collect();
            let skels: Vec<TipSkeleton> = standing
                .iter()
                .enumerate()
                .map(|(i, &k)| trees[k].finish(&tip_vertices, i))
                .collect();
            let merged = merge::merge(&skels, cfg.metanode_radii);
            let Some(grid) = &grid else {
                break (skels, merged);
            };
            let refined = centre::refine_junctions(
                merged,
                grid,
                &normals,
                graph.mean_edge,
                cfg.junction_ball,
                cfg.metanode_radii,
            );
            if cfg.tip_protrusion <= 0.0 {
                break (skels, refined);
            }
            let worst = protrusion::protrusions(&refined)
                .into_iter()
                .enumerate()
                .filter_map(|(i, p)| {
                    let p = p?;
                    let at = refined.nodes[refined.tips[i] as usize];
                    tracing::debug!(
                        frame,
                        x = at.x,
                        y = at.y,
                        z = at.z,
                        beyond_ball = p.beyond_ball,
                        radius = p.radius,
                        radii = p.radii(),
                        "tip protrusion"
                    );
                    Some((i, p.radii()))
                })
                .filter(|&(_, r)| r < cfg.tip_protrusion)
                .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
            match worst {
                Some((i, _)) => {
                    standing.remove(i);
                }
                None => break (skels, refined),
            }
        };
        if let Some(grid) = &grid
            && cfg.medial_shift > 0.0
        {
            centre::centre_limb_nodes(
                &mut refined,
                grid,
                &normals,
                graph.mean_edge,
                cfg.medial_shift,
            );
        }
        let merged = refined;
        let mut flags = report.flags.clone();
        if report.genus > 0 || skels.iter().any(|s| s.broke_cycles) {
            flags.push(SkeletonFlag::Loop);
        }
        flags.sort();
        flags.dedup();
        let mut info = merged.info;
        orient_frames(&merged.nodes, &merged.edges, &merged.tips, &mut info);
        let skeleton = Skeleton {
            frame,
            nodes: merged.nodes.iter().map(|p| [p.x, p.y, p.z]).collect(),
            edges: merged.edges,
            tips: merged.tips,
            flags,
            info,
        };
        let merge_ms = ms(t3);
        tracing::debug!(
            frame,
            tips = skeleton.tips.len(),
            nodes = skeleton.nodes.len(),
            graph_ms,
            tips_ms,
            per_tip_ms,
            merge_ms,
            "skeleton"
        );
        Ok(SkeletonOutput {
            skeleton,
            levels,
            genus: report.genus,
            components_dropped: report.components_dropped,
            timings: SkeletonTimings {
                graph_ms,
                tips_ms,
                per_tip_ms,
                merge_ms,
            },
        })
    }
}

/// Milliseconds since `t`.
fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1000.0
}

/// Turn every node's third axis (the ring normal) to point along the tree
/// towards the nearest tip side: from the node's neighbour nearer the root
/// (the first junction found from tip 0) to the node, i.e. distally.
fn orient_frames(nodes: &[Point3], edges: &[[u32; 2]], tips: &[u32], info: &mut [NodeInfo]) {
    let n = nodes.len();
    if n == 0 {
        return;
    }
    let mut adj = vec![Vec::new(); n];
    for &[a, b] in edges {
        adj[a as usize].push(b);
        adj[b as usize].push(a);
    }
    // Root: the node of most neighbours (first of equals), a junction in
    // the body for any creature with three limbs or more.
    let root = (0..n)
        .max_by(|&a, &b| adj[a].len().cmp(&adj[b].len()).then(b.cmp(&a)))
        .unwrap_or(0);
    let mut parent = vec![u32::MAX; n];
    parent[root] = root as u32;
    let mut stack = vec![root as u32];
    while let Some(v) = stack.pop() {
        for &u in &adj[v as usize] {
            if parent[u as usize] == u32::MAX {
                parent[u as usize] = v;
                stack.push(u);
            }
        }
    }
    let _ = tips;
    for v in 0..n {
        let p = parent[v];
        if p == u32::MAX || p as usize == v {
            continue;
        }
        let axis: Vector3 = nodes[v] - nodes[p as usize];
        ring::orient_frame(&mut info[v].frame, &axis);
    }
}
