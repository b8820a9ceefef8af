//! Meshes made directly from a creature's true signed distance: the
//! reference surfaces of the skeleton's accuracy figures (meshes made
//! directly from the true signed distance, clean and with bumps + noise), free of
//! visual-hull fattening. The SDF is sampled on a regular lattice and its
//! zero level set extracted by the same marching cubes as the volume
//! pipeline ([`crate::surface::march`]), so the mesh has the density and
//! connectivity of a reconstructed one.
//!
//! [`rough_sdf_mesh`] adds what a real body has and a limb detector must
//! ignore: small spherical bumps on the body (never on a limb) and
//! deterministic vertex noise.

use super::Bone;
use super::render::noise::{Stream, hash_at, stream_key};
use crate::geometry::{Aabb, Capsule, Mesh, Point3, Vector3};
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

/// [`sdf_mesh`] at the voxel that gives about `triangles` triangles,
/// starting from `voxel` (the count goes as 1 / voxel^2; three
/// corrections): the fixed-size meshes of the skeleton's speed figures.
pub fn sdf_mesh_sized(capsules: &[Capsule], voxel: f64, triangles: usize) -> Mesh {
    let mut voxel = voxel;
    let mut mesh = sdf_mesh(capsules, voxel);
    for _ in 0..3 {
        if mesh.triangles.is_empty() || triangles == 0 {
            break;
        }
        voxel *= (mesh.triangles.len() as f64 / triangles as f64).sqrt();
        mesh = sdf_mesh(capsules, voxel);
    }
    mesh
}

/// Like [`sdf_mesh`], with `extra(p)` added to the signed distance at every
/// sample (negative values grow the solid there): bumps, dents or noise on
/// the true surface.
pub fn sdf_mesh_with(
    capsules: &[Capsule],
    voxel: f64,
    extra: impl Fn(&Point3) -> f64 + Sync,
) -> Mesh {
    let bounds = capsules_bounds(capsules);
    field_mesh(&bounds, voxel, |p| creature_sdf(capsules, p) + extra(p))
}

/// The box of the union of `capsules`.
fn capsules_bounds(capsules: &[Capsule]) -> Aabb {
    let mut bounds = Aabb::empty();
    for c in capsules {
        let b = c.bounding_box();
        bounds.grow(&b.min.into());
        bounds.grow(&b.max.into());
    }
    bounds
}

/// The zero level set of the signed distance `sdf` (negative inside) over
/// `bounds` (which must hold the whole solid), sampled every `voxel`.
fn field_mesh(bounds: &Aabb, voxel: f64, sdf: impl Fn(&Point3) -> f64 + Sync) -> Mesh {
    if bounds.is_empty() || !(voxel.is_finite() && voxel > 0.0) {
        return Mesh::default();
    }
    // Three samples of margin beyond the solid, and 5% of its size.
    let margin = 3.0 * voxel + bounds.diagonal() * 0.05;
    let origin = Point3::from(bounds.min) - Vector3::repeat(margin);
    let size = bounds.size();
    let dims = size.map(|s| ((s + 2.0 * margin) / voxel).ceil() as usize + 1);
    let [nx, ny, nz] = dims;
    let values: Vec<f32> = (0..nx * ny * nz)
        .into_par_iter()
        .map(|idx| {
            let (i, j, k) = (idx % nx, (idx / nx) % ny, idx / (nx * ny));
            let p = origin + Vector3::new(i as f64, j as f64, k as f64) * voxel;
            -sdf(&p) as f32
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
        .map(|g| origin + Vector3::new(g[0] as f64, g[1] as f64, g[2] as f64) * voxel)
        .collect();
    Mesh::new(vertices, triangles)
}

/// What [`rough_sdf_mesh`] adds to a creature's true surface: bumps that are
/// body, not limbs (a starfish with 8 non-limb bumps and vertex
/// noise), and noise on every vertex. All of it is a pure function of
/// `seed`.
#[derive(Debug, Clone, PartialEq)]
pub struct Roughness {
    /// Number of bumps (default 8). Fewer are placed when the body has no
    /// room for them away from the limbs (see [`RoughMesh::bumps`]).
    pub bumps: usize,
    /// Bump radius as a fraction of the body bone's radius at the bump's
    /// foot (default 0.4). A bump is a sphere centred on the body surface,
    /// so it protrudes by its radius.
    pub bump_fraction: f64,
    /// Largest vertex displacement along the surface normal, voxels
    /// (default 0.2): uniform in `[-noise_voxels, +noise_voxels]`.
    pub noise_voxels: f64,
    /// Seed of the bump placement and of the noise.
    pub seed: u64,
}

impl Default for Roughness {
    fn default() -> Self {
        Self {
            bumps: 8,
            bump_fraction: 0.4,
            noise_voxels: 0.2,
            seed: 0,
        }
    }
}

/// One bump of a [`RoughMesh`]: a sphere, world coordinates, session units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bump {
    /// Centre, on the body's true surface.
    pub centre: Point3,
    /// Radius (= how far it protrudes from the body).
    pub radius: f64,
}

/// A creature's rough reference surface and where its bumps are.
#[derive(Debug, Clone, PartialEq)]
pub struct RoughMesh {
    /// The mesh, world coordinates.
    pub mesh: Mesh,
    /// The bumps actually placed (at most [`Roughness::bumps`]).
    pub bumps: Vec<Bump>,
}

/// Placement attempts per requested bump before giving up on it.
const BUMP_ATTEMPTS: usize = 400;

/// Clearance between a bump and every limb surface (and between two bumps),
/// voxels: enough that the bump never merges with a limb.
const BUMP_CLEARANCE_VOXELS: f64 = 3.0;

/// The union of `bones` and `roughness.bumps` spheres on the body bones
/// (`limb == None`), meshed every `voxel` like [`sdf_mesh`], then every
/// vertex moved along the surface normal by deterministic noise. Bumps sit
/// where the body is the outer surface (not buried in another bone), keep
/// [`BUMP_CLEARANCE_VOXELS`] from every limb and from each other, and are
/// placed by rejection sampling from `roughness.seed`. Empty mesh, as
/// [`sdf_mesh`], without bones or a valid voxel.
pub fn rough_sdf_mesh(bones: &[Bone], voxel: f64, roughness: &Roughness) -> RoughMesh {
    let capsules: Vec<Capsule> = bones.iter().map(|b| b.capsule).collect();
    let bumps = place_bumps(bones, voxel, roughness);
    let sdf = |p: &Point3| {
        bumps
            .iter()
            .map(|b| (p - b.centre).norm() - b.radius)
            .fold(creature_sdf(&capsules, p), f64::min)
    };
    let mut bounds = capsules_bounds(&capsules);
    for b in &bumps {
        bounds.grow(&(b.centre + Vector3::repeat(b.radius)));
        bounds.grow(&(b.centre - Vector3::repeat(b.radius)));
    }
    let mut mesh = field_mesh(&bounds, voxel, sdf);
    let amplitude = roughness.noise_voxels * voxel;
    if amplitude != 0.0 && amplitude.is_finite() {
        let key = stream_key(roughness.seed, &[0x006e_6f69_7365]);
        let h = 0.25 * voxel;
        mesh.vertices.par_iter_mut().enumerate().for_each(|(i, v)| {
            let n = gradient(&sdf, v, h);
            let u = (hash_at(key, i as u64) >> 11) as f64 / (1u64 << 53) as f64;
            *v += n * (amplitude * (2.0 * u - 1.0));
        });
    }
    RoughMesh { mesh, bumps }
}

/// Unit gradient of `sdf` at `p` by central differences of step `h` (the
/// outward normal on the surface); zero where it vanishes.
fn gradient(sdf: &impl Fn(&Point3) -> f64, p: &Point3, h: f64) -> Vector3 {
    let d = |e: Vector3| sdf(&(p + e * h)) - sdf(&(p - e * h));
    let g = Vector3::new(d(Vector3::x()), d(Vector3::y()), d(Vector3::z()));
    let n = g.norm();
    if n > 0.0 { g / n } else { Vector3::zeros() }
}

/// Deterministic bump spheres on the body bones of `bones` (see
/// [`rough_sdf_mesh`]).
fn place_bumps(bones: &[Bone], voxel: f64, roughness: &Roughness) -> Vec<Bump> {
    let body: Vec<&Capsule> = bones
        .iter()
        .filter(|b| b.limb.is_none())
        .map(|b| &b.capsule)
        .collect();
    let limbs: Vec<&Capsule> = bones
        .iter()
        .filter(|b| b.limb.is_some())
        .map(|b| &b.capsule)
        .collect();
    let all: Vec<Capsule> = bones.iter().map(|b| b.capsule).collect();
    let fraction = roughness.bump_fraction;
    if body.is_empty() || !(fraction > 0.0 && fraction.is_finite() && voxel > 0.0) {
        return Vec::new();
    }
    // Pick a body bone in proportion to its surface, roughly.
    let weights: Vec<f64> = body
        .iter()
        .map(|c| (c.length() + c.radius_a.max(c.radius_b)) * c.radius_a.max(c.radius_b))
        .collect();
    let total: f64 = weights.iter().sum();
    let clearance = BUMP_CLEARANCE_VOXELS * voxel;
    let mut rng = Stream::new(stream_key(roughness.seed, &[0x6275_6d70]));
    let mut bumps: Vec<Bump> = Vec::with_capacity(roughness.bumps);
    for _ in 0..roughness.bumps * BUMP_ATTEMPTS {
        if bumps.len() == roughness.bumps {
            break;
        }
        let mut pick = rng.unit() * total;
        let bone = body
            .iter()
            .zip(&weights)
            .find(|(_, w)| {
                pick -= **w;
                pick < 0.0
            })
            .map(|(c, _)| *c)
            .unwrap_or(body[body.len() - 1]);
        // A uniform direction and an axis point; the nearest point of the
        // bone's surface to a point outside it along that direction.
        let z = rng.range(-1.0, 1.0);
        let phi = rng.range(0.0, std::f64::consts::TAU);
        let s = (1.0 - z * z).sqrt();
        let dir = Vector3::new(s * phi.cos(), s * phi.sin(), z);
        let t = rng.unit();
        let r_max = bone.radius_a.max(bone.radius_b);
        let outside = bone.axis_point(t) + dir * (2.0 * r_max);
        let bone_sdf = |p: &Point3| bone.sdf(p);
        let foot = outside - gradient(&bone_sdf, &outside, 1e-6 * r_max) * bone.sdf(&outside);
        let local = bone.radius_at(bone.nearest_axis_parameter(&foot));
        let radius = fraction * local;
        // On the outer surface (not buried in another bone), clear of the
        // limbs and of the other bumps.
        let on_surface = creature_sdf(&all, &foot) > -0.02 * local;
        let clear_of_limbs = limbs.iter().all(|c| c.sdf(&foot) > radius + clearance);
        let clear_of_bumps = bumps
            .iter()
            .all(|b| (b.centre - foot).norm() > b.radius + radius + clearance);
        if on_surface && clear_of_limbs && clear_of_bumps {
            bumps.push(Bump {
                centre: foot,
                radius,
            });
        }
    }
    bumps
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

    fn creature_pose(
        kind: crate::source::synthetic::creature::CreatureKind,
    ) -> super::super::CreaturePose {
        crate::source::synthetic::creature::Creature::new(kind, 1.0)
            .expect("scale 1")
            .pose(0.7)
    }

    #[test]
    fn eight_bumps_sit_on_the_body_and_clear_of_every_limb() {
        use crate::source::synthetic::creature::{CreatureKind, measure::default_voxel};
        for kind in [CreatureKind::Starfish, CreatureKind::Quadruped] {
            let pose = creature_pose(kind);
            let voxel = default_voxel(&pose);
            let rough = rough_sdf_mesh(&pose.bones, voxel, &Roughness::default());
            assert_eq!(rough.bumps.len(), 8, "{kind}: room for 8 bumps");
            let body: Vec<Capsule> = pose
                .bones
                .iter()
                .filter(|b| b.limb.is_none())
                .map(|b| b.capsule)
                .collect();
            for b in &rough.bumps {
                assert!(
                    b.radius > 2.0 * voxel,
                    "{kind}: bump {b:?} too small to see"
                );
                // Its centre is on the body surface: it protrudes by its radius.
                assert!(creature_sdf(&body, &b.centre).abs() < 1e-6, "{kind}: {b:?}");
                for limb in pose.bones.iter().filter(|l| l.limb.is_some()) {
                    assert!(
                        limb.capsule.sdf(&b.centre) > b.radius + 2.0 * voxel,
                        "{kind}: bump {b:?} touches {}",
                        limb.name
                    );
                }
            }
            assert!(rough.mesh.edge_report().is_closed_manifold(), "{kind}");
            assert_eq!(rough.mesh.euler_characteristic(), 2, "{kind}: genus 0");
        }
    }

    #[test]
    fn vertex_noise_is_bounded_deterministic_and_seeded() {
        let pose = creature_pose(crate::source::synthetic::creature::CreatureKind::Starfish);
        let voxel = 0.006;
        let smooth = Roughness {
            noise_voxels: 0.0,
            ..Roughness::default()
        };
        let clean = rough_sdf_mesh(&pose.bones, voxel, &smooth);
        let noisy = rough_sdf_mesh(&pose.bones, voxel, &Roughness::default());
        assert_eq!(clean.bumps, noisy.bumps, "noise does not move the bumps");
        assert_eq!(clean.mesh.triangles, noisy.mesh.triangles);
        let moved: Vec<f64> = clean
            .mesh
            .vertices
            .iter()
            .zip(&noisy.mesh.vertices)
            .map(|(a, b)| (a - b).norm() / voxel)
            .collect();
        let largest = moved.iter().copied().fold(0.0, f64::max);
        let mean = moved.iter().sum::<f64>() / moved.len() as f64;
        assert!(
            largest <= 0.2 + 1e-9,
            "largest displacement {largest} voxels"
        );
        // Uniform in [-0.2, 0.2]: mean |displacement| 0.1.
        assert!((mean - 0.1).abs() < 0.01, "mean displacement {mean} voxels");
        let again = rough_sdf_mesh(&pose.bones, voxel, &Roughness::default());
        assert_eq!(again, noisy, "same seed, same mesh");
        let other = rough_sdf_mesh(
            &pose.bones,
            voxel,
            &Roughness {
                seed: 1,
                ..Roughness::default()
            },
        );
        assert_ne!(other.bumps, noisy.bumps, "another seed, other bumps");
    }
}
