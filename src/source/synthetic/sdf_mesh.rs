//! Meshes made directly from a creature's true signed distance: the
//! reference surfaces of the skeleton issue ("meshes made directly from the
//! true signed distance"), free of visual-hull fattening. The SDF is sampled
//! on a regular lattice and its zero level set extracted by the same
//! marching cubes as the volume pipeline ([`crate::surface::march`]), so the
//! mesh has the density and connectivity of a reconstructed one.

use crate::geometry::{Aabb, Capsule, Mesh, Point3};
use crate::source::synthetic::accuracy::creature_sdf;
use crate::surface::filter::Field;
use crate::surface::march::march;
use rayon::prelude::*;

/// The zero level set of the union of `capsules`, sampled every `voxel`
/// session units, as a closed triangle mesh in world coordinates. Empty
/// when there are no capsules or `voxel` is not a positive finite length.
pub fn sdf_mesh(capsules: &[Capsule], voxel: f64) -> Mesh {
    sdf_mesh_with(capsules, voxel, |_| 0.0)
}

/// Like [`sdf_mesh`], with `extra(p)` added to the signed distance at every
/// sample (negative values grow the solid there): bumps, dents or noise on
/// the true surface.
pub fn sdf_mesh_with(
    capsules: &[Capsule],
    voxel: f64,
    extra: impl Fn(&Point3) -> f64 + Sync,
) -> Mesh {
    if capsules.is_empty() || !(voxel.is_finite() && voxel > 0.0) {
        return Mesh::default();
    }
    let mut bounds = Aabb::empty();
    for c in capsules {
        let b = c.bounding_box();
        bounds.grow(&b.min.into());
        bounds.grow(&b.max.into());
    }
    // Three samples of margin beyond the solid (more if `extra` grows it).
    let margin = 3.0 * voxel + bounds.diagonal() * 0.05;
    let origin = Point3::from(bounds.min) - nalgebra::Vector3::repeat(margin);
    let size = bounds.size();
    let dims = size.map(|s| ((s + 2.0 * margin) / voxel).ceil() as usize + 1);
    let [nx, ny, nz] = dims;
    let values: Vec<f32> = (0..nx * ny * nz)
        .into_par_iter()
        .map(|idx| {
            let (i, j, k) = (idx % nx, (idx / nx) % ny, idx / (nx * ny));
            let p = origin + nalgebra::Vector3::new(i as f64, j as f64, k as f64) * voxel;
            -(creature_sdf(capsules, &p) + extra(&p)) as f32
        })
        .collect();
    let field = Field {
        offset: [0, 0, 0],
        dims,
        values,
    };
    let (grid, triangles) = march(&field, 0.0);
    let vertices = grid
        .iter()
        .map(|g| origin + nalgebra::Vector3::new(g[0] as f64, g[1] as f64, g[2] as f64) * voxel)
        .collect();
    Mesh::new(vertices, triangles)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_capsule_mesh_is_closed_and_on_the_surface() {
        let c = Capsule::new(Point3::origin(), Point3::new(0.3, 0.0, 0.0), 0.05, 0.03);
        let voxel = 0.005;
        let mesh = sdf_mesh(&[c], voxel);
        assert!(mesh.triangles.len() > 1000);
        assert!(mesh.edge_report().is_closed_manifold());
        assert_eq!(mesh.euler_characteristic(), 2);
        let worst = mesh
            .vertices
            .iter()
            .map(|v| c.sdf(v).abs())
            .fold(0.0, f64::max);
        assert!(worst < 0.1 * voxel, "vertex {worst} off the surface");
    }

    #[test]
    fn extra_distance_grows_the_solid() {
        let c = Capsule::new(Point3::origin(), Point3::new(0.3, 0.0, 0.0), 0.05, 0.05);
        let plain = sdf_mesh(&[c], 0.01);
        let grown = sdf_mesh_with(&[c], 0.01, |_| -0.01);
        assert!(grown.signed_volume() > plain.signed_volume() * 1.2);
    }
}
