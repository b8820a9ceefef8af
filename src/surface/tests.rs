//! Claims about the surface stage: closed, manifold, accurate meshes of
//! analytic shapes, the largest component kept, and no ambiguous-case holes
//! on random occupancies.

use super::*;
use crate::geometry::{Capsule, Vector3};

const VOXEL: f64 = 0.02;

/// The occupancy of `dims` voxels of `VOXEL` at `origin` whose centres
/// satisfy `inside`, given voxel-centre world positions.
fn voxelize(origin: Point3, dims: [usize; 3], inside: impl Fn(&Point3) -> bool) -> Occupancy {
    let mut occ = Occupancy {
        origin,
        voxel: VOXEL,
        dims,
        data: vec![0; dims[0] * dims[1] * dims[2]],
    };
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                if inside(&occ.centre(i, j, k)) {
                    let idx = occ.index(i, j, k);
                    occ.data[idx] = 1;
                }
            }
        }
    }
    occ
}

fn surface(occ: &Occupancy, config: SurfaceConfig) -> SurfaceOutput {
    Surfacer::new(config)
        .expect("valid config")
        .process(occ)
        .expect("valid occupancy")
}

fn assert_closed(mesh: &Mesh, what: &str) {
    let report = mesh.edge_report();
    assert!(report.is_closed_manifold(), "{what}: {report:?}");
}

#[test]
fn a_voxelized_sphere_gives_a_closed_accurate_sphere() {
    let origin = Point3::new(1.0, -2.0, 0.5);
    let centre = origin + Vector3::new(24.0, 24.0, 24.0) * VOXEL;
    let r = 20.0 * VOXEL;
    let occ = voxelize(origin, [48, 48, 48], |p| (p - centre).norm() < r);
    let out = surface(&occ, SurfaceConfig::default());
    let mesh = &out.mesh;
    assert_closed(mesh, "sphere");
    assert_eq!(mesh.components().count(), 1);
    assert_eq!(out.components_dropped, 0);
    assert_eq!(mesh.euler_characteristic(), 2);
    let mean_error = mesh
        .vertices
        .iter()
        .map(|p| ((p - centre).norm() - r).abs())
        .sum::<f64>()
        / mesh.vertices.len() as f64
        / VOXEL;
    assert!(
        mean_error < 0.5,
        "mean distance to the sphere {mean_error} voxels"
    );
    let truth = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let volume = mesh.signed_volume();
    assert!(
        (volume / truth - 1.0).abs() < 0.05,
        "volume {volume} vs {truth} (outward orientation makes it positive)"
    );
}

#[test]
fn a_torus_has_euler_characteristic_zero() {
    let origin = Point3::origin();
    let centre = Point3::new(24.0, 24.0, 12.0) * VOXEL;
    let (major, minor) = (14.0 * VOXEL, 5.0 * VOXEL);
    let occ = voxelize(origin, [48, 48, 24], |p| {
        let d = p - centre;
        let ring = (d.x * d.x + d.y * d.y).sqrt() - major;
        ring * ring + d.z * d.z < minor * minor
    });
    let out = surface(&occ, SurfaceConfig::default());
    assert_closed(&out.mesh, "torus");
    assert_eq!(out.mesh.components().count(), 1);
    assert_eq!(out.mesh.euler_characteristic(), 0);
}

#[test]
fn of_two_separate_blobs_the_larger_is_kept_and_one_drop_reported() {
    let big = Point3::new(12.0, 12.0, 12.0) * VOXEL;
    let small = Point3::new(32.0, 12.0, 12.0) * VOXEL;
    let occ = voxelize(Point3::origin(), [40, 24, 24], |p| {
        (p - big).norm() < 8.0 * VOXEL || (p - small).norm() < 4.0 * VOXEL
    });
    let both = surface(
        &occ,
        SurfaceConfig {
            keep_largest: false,
            ..Default::default()
        },
    );
    assert_eq!(both.mesh.components().count(), 2);
    assert_eq!(both.components_dropped, 0);
    let out = surface(&occ, SurfaceConfig::default());
    assert_eq!(out.components_dropped, 1);
    assert!(out.triangles_dropped > 0);
    assert_eq!(
        out.mesh.triangles.len() + out.triangles_dropped,
        both.mesh.triangles.len()
    );
    assert_closed(&out.mesh, "kept blob");
    assert_eq!(out.mesh.euler_characteristic(), 2);
    assert!(
        out.mesh
            .vertices
            .iter()
            .all(|p| (p - big).norm() < 10.0 * VOXEL)
    );
}

#[test]
fn an_empty_occupancy_gives_an_empty_mesh() {
    let occ = voxelize(Point3::origin(), [8, 8, 8], |_| false);
    let out = surface(&occ, SurfaceConfig::default());
    assert!(out.mesh.is_empty());
    assert!(out.mesh.vertices.is_empty());
    assert_eq!(out.components_dropped, 0);
}

#[test]
fn a_block_touching_the_grid_border_still_closes() {
    // Everything occupied: the surface is the grid's outer faces (the
    // filter reads beyond the grid as empty), edges and corners rounded.
    let occ = voxelize(Point3::origin(), [6, 5, 4], |_| true);
    let out = surface(&occ, SurfaceConfig::default());
    assert_closed(&out.mesh, "full grid");
    assert_eq!(out.mesh.euler_characteristic(), 2);
    let b = out.mesh.bounds();
    for a in 0..3 {
        let top = occ.dims[a] as f64 * VOXEL;
        assert!(b.min[a].abs() < 0.5 * VOXEL, "axis {a}: {b:?}");
        assert!((b.max[a] - top).abs() < 0.5 * VOXEL, "axis {a}: {b:?}");
    }
}

#[test]
fn a_capsule_surface_lies_within_half_a_voxel_of_the_truth() {
    let capsule = Capsule::new(
        Point3::new(10.0, 12.0, 10.0) * VOXEL,
        Point3::new(40.0, 20.0, 18.0) * VOXEL,
        7.0 * VOXEL,
        4.0 * VOXEL,
    );
    let occ = voxelize(Point3::origin(), [52, 32, 30], |p| capsule.sdf(p) < 0.0);
    let out = surface(&occ, SurfaceConfig::default());
    assert_closed(&out.mesh, "capsule");
    assert_eq!(out.mesh.euler_characteristic(), 2);
    let mean = out
        .mesh
        .vertices
        .iter()
        .map(|p| capsule.sdf(p).abs())
        .sum::<f64>()
        / out.mesh.vertices.len() as f64
        / VOXEL;
    assert!(mean < 0.5, "mean distance {mean} voxels");
}

/// splitmix64: a tiny deterministic generator for the random grids.
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[test]
fn random_noise_occupancies_always_give_closed_manifold_meshes() {
    let mut state = 7u64;
    let mut meshed = 0;
    for grid in 0..50 {
        // Densities from sparse to dense; unfiltered grids (kernel 1) are
        // binary and so full of ambiguous faces.
        let density = 0.1 + 0.8 * (grid as f64 / 49.0);
        let data = (0..16 * 16 * 16)
            .map(|_| {
                u8::from((splitmix(&mut state) >> 11) as f64 / (1u64 << 53) as f64 > 1.0 - density)
            })
            .collect();
        let occ = Occupancy {
            origin: Point3::origin(),
            voxel: 1.0,
            dims: [16, 16, 16],
            data,
        };
        for kernel in [1, 3, 5] {
            let out = surface(
                &occ,
                SurfaceConfig {
                    kernel,
                    keep_largest: false,
                    ..Default::default()
                },
            );
            // Sparse noise may blur away entirely; binary noise never does.
            assert!(kernel > 1 || !out.mesh.is_empty(), "grid {grid}");
            assert_closed(&out.mesh, &format!("grid {grid} kernel {kernel}"));
            let volume = out.mesh.signed_volume();
            assert!(
                out.mesh.is_empty() || volume > 0.0,
                "grid {grid} kernel {kernel}: volume {volume}"
            );
            meshed += usize::from(!out.mesh.is_empty());
        }
    }
    assert!(meshed > 120, "only {meshed} of 150 grids gave a surface");
}

#[test]
fn the_unfiltered_volume_of_a_block_is_its_voxel_count_to_first_order() {
    // kernel 1, iso 0.5 on binary data: the surface crosses each lattice
    // edge at its midpoint, halfway between voxel centres, i.e. on the
    // voxel faces; the corners are cut, so the volume is slightly less.
    let occ = voxelize(Point3::origin(), [12, 12, 12], |p| {
        (0..3).all(|a| p[a] > 2.0 * VOXEL && p[a] < 10.0 * VOXEL)
    });
    let out = surface(
        &occ,
        SurfaceConfig {
            kernel: 1,
            ..Default::default()
        },
    );
    let voxels = occ.count() as f64 * VOXEL.powi(3);
    let volume = out.mesh.signed_volume();
    assert!(
        volume < voxels && volume > 0.9 * voxels,
        "{volume} vs {voxels}"
    );
}

#[test]
fn bad_configs_and_occupancies_are_errors_naming_the_key() {
    for (config, key) in [
        (
            SurfaceConfig {
                kernel: 4,
                ..Default::default()
            },
            "kernel",
        ),
        (
            SurfaceConfig {
                kernel: 0,
                ..Default::default()
            },
            "kernel",
        ),
        (
            SurfaceConfig {
                sigma: 0.0,
                ..Default::default()
            },
            "sigma",
        ),
        (
            SurfaceConfig {
                iso: 1.0,
                ..Default::default()
            },
            "iso",
        ),
    ] {
        match Surfacer::new(config) {
            Err(SurfaceError::Config { key: k, .. }) => assert_eq!(k, key),
            other => panic!("{key}: {other:?}"),
        }
    }
    let s = Surfacer::new(SurfaceConfig::default()).expect("default config");
    let mut occ = voxelize(Point3::origin(), [4, 4, 4], |_| true);
    occ.data.pop();
    let err = s.process(&occ).expect_err("short data");
    assert!(err.to_string().contains("data length"), "{err}");
    occ.data.push(1);
    occ.voxel = -1.0;
    assert!(s.process(&occ).is_err());
}

#[test]
fn the_config_reads_from_toml_with_defaults_and_rejects_unknown_keys() {
    let c: SurfaceConfig = toml::from_str("kernel = 3").expect("valid");
    assert_eq!(
        c,
        SurfaceConfig {
            kernel: 3,
            ..Default::default()
        }
    );
    assert!(toml::from_str::<SurfaceConfig>("kernal = 3").is_err());
}

#[test]
fn every_synthetic_creature_gives_a_closed_surface_near_its_truth() {
    use crate::source::synthetic::accuracy::volume_accuracy;
    use crate::source::synthetic::creature::{Creature, CreatureKind, measure};
    for kind in CreatureKind::ALL {
        let pose = Creature::new(kind, 1.0).expect("creature").pose(0.7);
        let capsules: Vec<Capsule> = pose.bones.iter().map(|b| b.capsule).collect();
        // Half the default grid, to keep the test quick: ~64 voxels long.
        let voxel = 2.0 * measure::default_voxel(&pose);
        let bounds = measure::pose_bounds(&pose).inflated(2.0 * voxel);
        let dims = bounds.size().map(|s| (s / voxel).ceil() as usize);
        let occ = {
            let mut occ = voxelize(Point3::from(bounds.min), dims, |_| false);
            occ.voxel = voxel;
            for k in 0..dims[2] {
                for j in 0..dims[1] {
                    for i in 0..dims[0] {
                        let c = occ.centre(i, j, k);
                        if capsules.iter().any(|b| b.sdf(&c) < 0.0) {
                            let idx = occ.index(i, j, k);
                            occ.data[idx] = 1;
                        }
                    }
                }
            }
            occ
        };
        let out = surface(&occ, SurfaceConfig::default());
        assert_closed(&out.mesh, kind.name());
        let accuracy = volume_accuracy(&occ, &out.mesh.vertices, &capsules);
        assert!(
            accuracy.mean_vertex_distance < 0.5,
            "{}: mean vertex distance {} voxels",
            kind.name(),
            accuracy.mean_vertex_distance
        );
    }
}
