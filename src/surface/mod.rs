//! The surface (thesis 4.2; DESIGN.md stage 4): a watertight triangle mesh
//! of the carved occupancy. The occupied block is padded, smoothed by a
//! separable Gaussian (thesis: kernel 5) and its 0.5 level set extracted by
//! marching cubes with a face-consistent case table ([`table`]), giving a
//! closed, edge-manifold, consistently oriented, uniformly dense mesh with
//! shared vertices; the largest connected component is kept (small
//! fragments are carving noise).
//!
//! [`ply`] reads and writes meshes as PLY (docs/FORMATS.md: `meshes/<i>.ply`).

pub mod filter;
pub mod march;
pub mod ply;
pub mod table;

use crate::carve::Occupancy;
use crate::geometry::{Mesh, Point3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Settings of the surface stage (the `[surface]` table of a configuration).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SurfaceConfig {
    /// Taps of the separable Gaussian prefilter per axis; odd, default 5
    /// (thesis 4.2). 1 disables the filter.
    pub kernel: usize,
    /// Standard deviation of the prefilter, voxels; default 1.0.
    pub sigma: f32,
    /// Level of the filtered occupancy (in `(0, 1)`) taken as the surface;
    /// default 0.5, halfway between empty and occupied.
    pub iso: f32,
    /// Keep only the largest connected component (by triangles) and drop
    /// the rest as carving noise; default true.
    pub keep_largest: bool,
}

impl Default for SurfaceConfig {
    fn default() -> Self {
        Self {
            kernel: 5,
            sigma: 1.0,
            iso: 0.5,
            keep_largest: true,
        }
    }
}

/// Why the surface of an occupancy could not be built.
#[derive(Debug, Error, PartialEq)]
pub enum SurfaceError {
    /// A configuration value is out of range.
    #[error("surface config: `{key}` = {value} is invalid: {reason}")]
    Config {
        /// The key in the `[surface]` table.
        key: &'static str,
        /// The offending value, as written.
        value: String,
        /// What the value must be.
        reason: &'static str,
    },
    /// The occupancy's data does not match its dims or its voxel size is
    /// not a positive finite length.
    #[error("occupancy {dims:?} (voxel {voxel}, {len} values): {reason}")]
    Occupancy {
        /// The occupancy's dims.
        dims: [usize; 3],
        /// Its voxel size.
        voxel: f64,
        /// Length of its data.
        len: usize,
        /// What is wrong.
        reason: &'static str,
    },
}

/// The surface of one frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SurfaceOutput {
    /// The mesh, world coordinates (session units), outward-oriented.
    pub mesh: Mesh,
    /// Connected components dropped by `keep_largest` (0 when disabled).
    pub components_dropped: usize,
    /// Triangles in the dropped components.
    pub triangles_dropped: usize,
}

/// The surface stage: occupancy in, mesh out (DESIGN.md stage 4).
#[derive(Debug, Clone)]
pub struct Surfacer {
    config: SurfaceConfig,
    kernel: Vec<f32>,
}

impl Surfacer {
    /// A surfacer with `config`, checked.
    pub fn new(config: SurfaceConfig) -> Result<Self, SurfaceError> {
        if config.kernel == 0 || config.kernel.is_multiple_of(2) || config.kernel > 63 {
            return Err(SurfaceError::Config {
                key: "kernel",
                value: config.kernel.to_string(),
                reason: "must be an odd number of taps from 1 to 63",
            });
        }
        if !(config.sigma.is_finite() && config.sigma > 0.0) {
            return Err(SurfaceError::Config {
                key: "sigma",
                value: config.sigma.to_string(),
                reason: "must be a positive number of voxels",
            });
        }
        if !(config.iso > 0.0 && config.iso < 1.0) {
            return Err(SurfaceError::Config {
                key: "iso",
                value: config.iso.to_string(),
                reason: "must lie strictly between 0 (empty) and 1 (occupied)",
            });
        }
        Ok(Self {
            config,
            kernel: filter::gaussian_kernel(config.kernel, config.sigma),
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &SurfaceConfig {
        &self.config
    }

    /// The surface of `occ`: an empty mesh when nothing is occupied.
    pub fn process(&self, occ: &Occupancy) -> Result<SurfaceOutput, SurfaceError> {
        let bad = |reason| SurfaceError::Occupancy {
            dims: occ.dims,
            voxel: occ.voxel,
            len: occ.data.len(),
            reason,
        };
        let expected = occ
            .dims
            .iter()
            .try_fold(1usize, |acc, &d| acc.checked_mul(d));
        if expected != Some(occ.data.len()) {
            return Err(bad("data length is not dims[0] * dims[1] * dims[2]"));
        }
        if !(occ.voxel.is_finite() && occ.voxel > 0.0) {
            return Err(bad("voxel size must be a positive finite length"));
        }
        let Some(bounds) = filter::occupied_bounds(occ) else {
            return Ok(SurfaceOutput::default());
        };
        let pad = self.kernel.len() / 2 + 1;
        let field = filter::prefilter(occ, bounds, pad, &self.kernel);
        let (grid_vertices, triangles) = march::march(&field, self.config.iso);
        let shift = field.offset.map(|o| o as f64 + 0.5);
        let vertices = grid_vertices
            .iter()
            .map(|g| {
                Point3::new(
                    occ.origin.x + occ.voxel * (g[0] as f64 + shift[0]),
                    occ.origin.y + occ.voxel * (g[1] as f64 + shift[1]),
                    occ.origin.z + occ.voxel * (g[2] as f64 + shift[2]),
                )
            })
            .collect();
        let mesh = Mesh::new(vertices, triangles);
        if !self.config.keep_largest {
            return Ok(SurfaceOutput {
                mesh,
                ..Default::default()
            });
        }
        let components = mesh.components();
        let Some(largest) = components.largest() else {
            return Ok(SurfaceOutput {
                mesh,
                ..Default::default()
            });
        };
        let dropped = components.count() - 1;
        let triangles_dropped = mesh.triangles.len() - components.sizes[largest as usize];
        if dropped > 0 {
            tracing::debug!(
                dropped,
                triangles_dropped,
                "surface: dropped small components"
            );
        }
        let mesh = if dropped == 0 {
            mesh
        } else {
            mesh.retain_triangles(|t| components.triangle_labels[t] == largest)
        };
        Ok(SurfaceOutput {
            mesh,
            components_dropped: dropped,
            triangles_dropped,
        })
    }
}

#[cfg(test)]
mod tests;
