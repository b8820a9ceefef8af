//! Claims about the skeleton stage: bad input is refused with the reason,
//! flawed surfaces give a valid tree with the flaw flagged, the synthetic
//! creatures get one tip per visible limb with nodes on the bone axes, and
//! the result does not depend on the thread count.

use super::*;
use crate::geometry::{Capsule, Point3};
use crate::source::synthetic::creature::measure::default_voxel;
use crate::source::synthetic::creature::{Creature, CreatureKind};
use crate::source::synthetic::sdf_mesh::sdf_mesh;

fn stage() -> Skeletonizer {
    Skeletonizer::new(SkeletonConfig::default()).unwrap()
}

fn p(x: f64, y: f64, z: f64) -> Point3 {
    Point3::new(x, y, z)
}

/// Distance from `q` to the nearest bone axis, in that bone's radius.
pub(super) fn axis_distance(capsules: &[Capsule], q: &Point3) -> f64 {
    let mut best = (f64::INFINITY, 1.0);
    for c in capsules {
        let ab = c.b - c.a;
        let len2 = ab.norm_squared();
        let t = if len2 > 0.0 {
            ((q - c.a).dot(&ab) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let d = (q - c.axis_point(t)).norm();
        if d < best.0 {
            best = (d, c.radius_at(t));
        }
    }
    best.0 / best.1
}

/// The skeleton is one tree (connected, `nodes - 1` edges) whose leaves
/// are exactly its tips.
fn assert_tree(s: &Skeleton) {
    let n = s.nodes.len();
    assert!(n >= 2, "{n} nodes");
    assert_eq!(s.edges.len(), n - 1, "not a tree: {} edges", s.edges.len());
    let mut dsu = levels::Dsu::new(n);
    let mut degree = vec![0; n];
    for &[a, b] in &s.edges {
        assert!(dsu.union(a, b), "edge {a}-{b} closes a cycle");
        degree[a as usize] += 1;
        degree[b as usize] += 1;
    }
    let mut leaves: Vec<u32> = (0..n as u32).filter(|&v| degree[v as usize] == 1).collect();
    let mut tips = s.tips.clone();
    leaves.sort_unstable();
    tips.sort_unstable();
    assert_eq!(leaves, tips, "leaves are not the tips");
    assert_eq!(s.info.len(), n);
}

fn capsule_mesh(c: &[Capsule], voxel: f64) -> Mesh {
    sdf_mesh(c, voxel)
}

fn rod() -> Capsule {
    Capsule::new(p(0.0, 0.0, 0.0), p(0.3, 0.0, 0.0), 0.03, 0.03)
}

#[test]
fn an_empty_mesh_and_a_single_triangle_are_no_surface() {
    assert_eq!(
        stage().process(&Mesh::default(), 0),
        Err(SkeletonError::TooSmall { triangles: 0 })
    );
    let one = Mesh::new(
        vec![p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0), p(0.0, 1.0, 0.0)],
        vec![[0, 1, 2]],
    );
    let err = stage().process(&one, 0).unwrap_err();
    assert_eq!(err, SkeletonError::TooSmall { triangles: 1 });
    assert!(err.to_string().contains("1 triangle"), "{err}");
}

#[test]
fn a_nan_coordinate_and_a_bad_index_are_refused_naming_the_culprit() {
    let mut mesh = capsule_mesh(&[rod()], 0.01);
    mesh.vertices[7].y = f64::NAN;
    let err = stage().process(&mesh, 0).unwrap_err();
    assert_eq!(err, SkeletonError::NonFinite { vertex: 7 });
    assert!(err.to_string().contains("vertex 7"), "{err}");
    let mut mesh = capsule_mesh(&[rod()], 0.01);
    let nv = mesh.vertices.len();
    mesh.triangles[3][2] = nv as u32 + 5;
    let err = stage().process(&mesh, 0).unwrap_err();
    assert_eq!(
        err,
        SkeletonError::BadIndex {
            triangle: 3,
            index: nv as u32 + 5,
            vertices: nv
        }
    );
}

#[test]
fn out_of_range_settings_are_refused_by_key() {
    for (cfg, key) in [
        (
            SkeletonConfig {
                levels: Some(2),
                ..SkeletonConfig::default()
            },
            "levels",
        ),
        (
            SkeletonConfig {
                cap_factor: f64::NAN,
                ..SkeletonConfig::default()
            },
            "cap_factor",
        ),
        (
            SkeletonConfig {
                agd_samples: 0,
                ..SkeletonConfig::default()
            },
            "agd_samples",
        ),
        (
            SkeletonConfig {
                fragment: -1.0,
                ..SkeletonConfig::default()
            },
            "fragment",
        ),
    ] {
        match Skeletonizer::new(cfg) {
            Err(SkeletonError::Config { key: k, .. }) => assert_eq!(k, key),
            other => panic!("{key}: {other:?}"),
        }
    }
    let toml_cfg: SkeletonConfig = toml::from_str("levels = 30\nfragment = 0.3").unwrap();
    assert_eq!(toml_cfg.levels, Some(30));
    assert_eq!(toml_cfg.agd_samples, SkeletonConfig::default().agd_samples);
}

#[test]
fn a_rod_has_two_tips_on_its_axis_and_a_clean_surface_has_no_flags() {
    let c = rod();
    let out = stage().process(&capsule_mesh(&[c], 0.006), 3).unwrap();
    let s = &out.skeleton;
    assert_eq!(s.frame, 3);
    assert_tree(s);
    assert_eq!(s.tips.len(), 2);
    assert!(s.flags.is_empty(), "{:?}", s.flags);
    assert_eq!((out.genus, out.components_dropped), (0, 0));
    for i in 0..s.nodes.len() {
        let d = axis_distance(&[c], &s.node(i));
        assert!(
            d < 0.15,
            "node {i} is {d} radii off the axis: {:?} {:?} tips {:?}",
            s.nodes,
            s.edges,
            s.tips
        );
    }
    // The tips are end-cap centres, not surface points: near a and b.
    let mut ends: Vec<f64> = s.tips.iter().map(|&t| s.node(t as usize).x).collect();
    ends.sort_by(f64::total_cmp);
    assert!(ends[0] < 0.03 && ends[1] > 0.27, "{ends:?}");
    // Frames are orthonormal and right-handed; mid-rod normals along x.
    for info in &s.info {
        let [v1, v2, v3] = info.frame.map(Vector3::from);
        assert!((v1.cross(&v2) - v3).norm() < 1e-9);
    }
    let mid = (0..s.nodes.len())
        .min_by(|&a, &b| {
            (s.node(a).x - 0.15)
                .abs()
                .total_cmp(&(s.node(b).x - 0.15).abs())
        })
        .unwrap();
    assert!(
        Vector3::from(s.info[mid].frame[2]).x.abs() > 0.95,
        "{:?}",
        s.info[mid].frame
    );
    assert!(
        (s.info[mid].radius - 0.03).abs() < 0.005,
        "{}",
        s.info[mid].radius
    );
    assert!(out.levels >= 10, "{} levels", out.levels);
}

#[test]
fn the_starfish_has_five_tips_on_its_arm_axes() {
    let pose = Creature::new(CreatureKind::Starfish, 1.0)
        .unwrap()
        .pose(0.7);
    let capsules: Vec<Capsule> = pose.bones.iter().map(|b| b.capsule).collect();
    let mesh = sdf_mesh(&capsules, 1.5 * default_voxel(&pose));
    let out = stage().process(&mesh, 0).unwrap();
    let s = &out.skeleton;
    // Diagnostics: each tip's vertex, end-cap centre and radius.
    let (g, _) = graph::MeshGraph::build(&mesh).unwrap();
    let mut dj = geodesic::Dijkstra::default();
    let (agd, _) = tips::average_geodesic(&g, 8);
    for c in tips::persistent_maxima(&g, &agd).iter().take(7) {
        dj.run(&g, &[c.vertex]);
        let (q, info, lev) = levels::cap_centre(&g, &dj, 1.1, f64::INFINITY, 1.0).unwrap();
        eprintln!(
            "candidate {} at {} persistence {:.4}: cap centre {q} r {:.4} s {lev:.4}: {:.3} radii",
            c.vertex,
            g.pos[c.vertex as usize],
            c.persistence,
            info.radius,
            axis_distance(&capsules, &q)
        );
    }
    assert_tree(s);
    assert_eq!(s.tips.len(), 5);
    for &t in &s.tips {
        let d = axis_distance(&capsules, &s.node(t as usize));
        assert!(d < 0.2, "tip {t} is {d} radii off the axis");
    }
}

#[test]
fn the_hump_is_not_a_limb() {
    let pose = Creature::new(CreatureKind::Quadruped, 1.0)
        .unwrap()
        .pose(0.3);
    let capsules: Vec<Capsule> = pose.bones.iter().map(|b| b.capsule).collect();
    let mesh = sdf_mesh(&capsules, 1.5 * default_voxel(&pose));
    let s = stage().process(&mesh, 0).unwrap().skeleton;
    assert_tree(&s);
    assert_eq!(s.tips.len(), pose.visible_tips());
    let hump: Vec<Capsule> = pose
        .bones
        .iter()
        .filter(|b| b.name.starts_with("hump"))
        .map(|b| b.capsule)
        .collect();
    assert!(!hump.is_empty());
    for &t in &s.tips {
        let q = s.node(t as usize);
        let near_hump = hump.iter().any(|c| c.sdf(&q) < 0.0);
        assert!(!near_hump, "a tip at {q} is inside the hump");
    }
}

#[test]
fn several_components_keep_the_largest_and_are_flagged() {
    let big = rod();
    let small = Capsule::new(p(0.0, 0.3, 0.0), p(0.1, 0.3, 0.0), 0.02, 0.02);
    let out = stage()
        .process(&capsule_mesh(&[big, small], 0.008), 0)
        .unwrap();
    assert_eq!(out.components_dropped, 1);
    assert!(out.skeleton.flags.contains(&SkeletonFlag::Components));
    assert_tree(&out.skeleton);
    for i in 0..out.skeleton.nodes.len() {
        assert!(
            out.skeleton.node(i).y.abs() < 0.05,
            "a node on the small rod"
        );
    }
}

#[test]
fn open_non_manifold_and_degenerate_meshes_are_repaired_and_flagged() {
    let base = capsule_mesh(&[rod()], 0.008);
    // Open: a hole of a few triangles.
    let mut open = base.clone();
    open.triangles.drain(100..104);
    let s = stage().process(&open, 0).unwrap().skeleton;
    assert!(s.flags.contains(&SkeletonFlag::Open), "{:?}", s.flags);
    assert_tree(&s);
    // Non-manifold: a fin on an edge.
    let mut fin = base.clone();
    let [a, b, _] = fin.triangles[10];
    fin.vertices.push(p(0.15, 0.2, 0.2));
    fin.triangles.push([a, b, fin.vertices.len() as u32 - 1]);
    let s = stage().process(&fin, 0).unwrap().skeleton;
    assert!(
        s.flags.contains(&SkeletonFlag::NonManifold),
        "{:?}",
        s.flags
    );
    assert_tree(&s);
    // Degenerate: a repeated index and a zero-area sliver.
    let mut degenerate = base.clone();
    let [a, b, c] = degenerate.triangles[20];
    degenerate.triangles.push([a, a, b]);
    let mid = Point3::from(
        (degenerate.vertices[a as usize].coords + degenerate.vertices[c as usize].coords) / 2.0,
    );
    degenerate.vertices.push(mid);
    let m = degenerate.vertices.len() as u32 - 1;
    degenerate.triangles.push([a, m, c]);
    let s = stage().process(&degenerate, 0).unwrap().skeleton;
    assert!(s.flags.contains(&SkeletonFlag::Degenerate), "{:?}", s.flags);
    assert_tree(&s);
    // Isolated vertices.
    let mut isolated = base;
    isolated.vertices.push(p(5.0, 5.0, 5.0));
    let s = stage().process(&isolated, 0).unwrap().skeleton;
    assert_eq!(s.flags, vec![SkeletonFlag::IsolatedVertices]);
    assert_tree(&s);
}

#[test]
fn a_torus_has_genus_one_and_its_cycle_is_broken() {
    let ring: Vec<Capsule> = (0..12)
        .map(|k| {
            let a = |k: usize| std::f64::consts::TAU * k as f64 / 12.0;
            let q = |k: usize| p(0.15 * a(k).cos(), 0.15 * a(k).sin(), 0.0);
            Capsule::new(q(k), q(k + 1), 0.03, 0.03)
        })
        .collect();
    let mesh = capsule_mesh(&ring, 0.008);
    assert_eq!(mesh.euler_characteristic(), 0);
    let out = stage().process(&mesh, 0).unwrap();
    assert_eq!(out.genus, 1);
    assert!(out.skeleton.flags.contains(&SkeletonFlag::Loop));
    assert_tree(&out.skeleton);
}

#[test]
fn the_skeleton_does_not_depend_on_the_thread_count() {
    let pose = Creature::new(CreatureKind::Tarantula, 1.0)
        .unwrap()
        .pose(1.1);
    let capsules: Vec<Capsule> = pose.bones.iter().map(|b| b.capsule).collect();
    let mesh = sdf_mesh(&capsules, 1.5 * default_voxel(&pose));
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| stage().process(&mesh, 0).unwrap().skeleton)
    };
    let one = run(1);
    let two = run(2);
    assert!(one.tips.len() >= 3);
    assert_eq!(
        serde_json::to_string(&one).unwrap(),
        serde_json::to_string(&two).unwrap()
    );
}

#[test]
fn the_clustered_agd_finds_the_mesh_agds_tips_on_the_axes() {
    // The AGD on clustered cells (the default: maxima carried back to a
    // vertex of their cell, or moved to their cap's apex with `tip_apex`)
    // and the AGD on the mesh itself find the same five arms, their tip
    // nodes as close to the true axes; the apex brings them nearer still.
    let pose = Creature::new(CreatureKind::Starfish, 1.0)
        .unwrap()
        .pose(1.9);
    let capsules: Vec<Capsule> = pose.bones.iter().map(|b| b.capsule).collect();
    let mesh = sdf_mesh(&capsules, 1.5 * default_voxel(&pose));
    let skeleton = |agd_cell_edges: f64, tip_apex: bool| {
        Skeletonizer::new(SkeletonConfig {
            agd_cell_edges,
            tip_apex,
            ..SkeletonConfig::default()
        })
        .unwrap()
        .process(&mesh, 0)
        .unwrap()
        .skeleton
    };
    let exact = skeleton(0.0, false);
    let clustered = skeleton(2.5, false);
    let apex = skeleton(2.5, true);
    let tip_offset = |s: &Skeleton| {
        s.tips
            .iter()
            .map(|&t| axis_distance(&capsules, &s.node(t as usize)))
            .sum::<f64>()
            / s.tips.len() as f64
    };
    let (e, c, a) = (
        tip_offset(&exact),
        tip_offset(&clustered),
        tip_offset(&apex),
    );
    for (what, s, off) in [("clustered", &clustered, c), ("apex", &apex, a)] {
        assert_eq!(s.tips.len(), 5, "{what}");
        assert!(
            off < 0.1 && off <= e + 0.02,
            "tips off the axes: {what} {off}, exact {e} radii"
        );
        // Every clustered tip is near one of the exact ones.
        for &t in &s.tips {
            let p = s.node(t as usize);
            let near = exact
                .tips
                .iter()
                .map(|&u| (exact.node(u as usize) - p).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(near < 0.02, "{what} tip {p} is {near} from every exact tip");
        }
    }
    assert!(
        a <= c,
        "the apex moved the tips off the axes: {a} against {c} radii"
    );
}

/// A closed cone along +z: apex at `(0, 0, height)`, base circle of
/// `radius` at z = 0 (closed by a fan), `rings` circles of `sectors`
/// vertices between them.
fn cone(height: f64, radius: f64, rings: usize, sectors: usize) -> Mesh {
    let mut vertices = vec![p(0.0, 0.0, height)];
    for i in 1..=rings {
        let f = i as f64 / rings as f64;
        for j in 0..sectors {
            let a = std::f64::consts::TAU * j as f64 / sectors as f64;
            vertices.push(p(
                f * radius * a.cos(),
                f * radius * a.sin(),
                height * (1.0 - f),
            ));
        }
    }
    let centre = vertices.len() as u32;
    vertices.push(p(0.0, 0.0, 0.0));
    let ring = |i: usize, j: usize| (1 + (i - 1) * sectors + j % sectors) as u32;
    let mut triangles = Vec::new();
    for j in 0..sectors {
        triangles.push([0, ring(1, j), ring(1, j + 1)]);
        for i in 1..rings {
            triangles.push([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)]);
            triangles.push([ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)]);
        }
        triangles.push([ring(rings, j), centre, ring(rings, j + 1)]);
    }
    Mesh {
        vertices,
        triangles,
    }
}

/// On a sharp tip (a thin limb a voxel or two thick comes out of marching
/// cubes as a spike) the cap condition already holds on the contours
/// closer than 1.5 edges that [`levels::cap_centre`] skips; the centre must
/// then be the first accepted contour's centroid, inside the cone, not an
/// extrapolation between two contours that both meet the condition (which
/// once put a pedipalp's tip node 17 cm outside the tarantula).
#[test]
fn the_cap_centre_of_a_sharp_tip_lies_inside_it() {
    let (height, radius) = (1.0, 0.12);
    let mesh = cone(height, radius, 40, 12);
    let (g, _) = graph::MeshGraph::build(&mesh).unwrap();
    let mut dj = geodesic::Dijkstra::default();
    dj.run(&g, &[0]);
    let (q, info, s) = levels::cap_centre(&g, &dj, 1.1, f64::INFINITY, 0.5 * height).unwrap();
    // The first contour accepted is 1.5 mean edges from the apex and
    // centred about as far down the axis; an extrapolation between two
    // contours that both meet the condition lands back at (or past) the
    // apex.
    assert!(
        height - q.z > g.mean_edge && q.z > 0.5 * height && q.x.hypot(q.y) < 0.01,
        "cap centre {q} (contour radius {}, s {s}) is not inside the cone's tip",
        info.radius
    );
}
