//! Quality and speed of the per-frame skeleton (thesis 3.2) on the synthetic
//! creatures, meshed from their true signed distance (clean, and the
//! starfish with eight non-limb bumps on its body plus vertex noise) at
//! the pipeline's default voxel (longest side of the creature's box / 128),
//! and optionally carved from the twenty-camera stage (`--carved`).
//!
//! For every frame: |E_t| against the true visible tip count, and node
//! distances to the true bone axes in bone radii (mean over all nodes, tip
//! nodes, junction nodes of degree >= 3).
//!
//! ```sh
//! cargo run --release --example skeleton_quality -- [FRAMES] [--carved]
//! ```
//! (default 12 frames per creature, spread over the 4 s cycle).

use vocap::carve::{CarveConfig, Carver};
use vocap::geometry::{Capsule, Mesh, Point3};
use vocap::segment::{Background, SegmentConfig, Segmenter};
use vocap::skeleton::{Skeleton, SkeletonConfig, Skeletonizer};
use vocap::source::synthetic::creature::measure::default_voxel;
use vocap::source::synthetic::creature::{CYCLE_S, Creature, CreatureKind};
use vocap::source::synthetic::render::Renderer;
use vocap::source::synthetic::sdf_mesh::{sdf_mesh, sdf_mesh_with};
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};
use vocap::source::{CameraFrame, FrameSet, nominal_timestamp_ns};
use vocap::surface::{SurfaceConfig, Surfacer};

/// Distance from `p` to the nearest bone axis, in that bone's radius there.
fn axis_distance(capsules: &[Capsule], p: &Point3) -> f64 {
    let mut best = (f64::INFINITY, 1.0);
    for c in capsules {
        let ab = c.b - c.a;
        let len2 = ab.norm_squared();
        let t = if len2 > 0.0 {
            ((p - c.a).dot(&ab) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let d = (p - c.axis_point(t)).norm();
        if d < best.0 {
            best = (d, c.radius_at(t));
        }
    }
    best.0 / best.1
}

/// (mean all, mean tips, mean junctions, junction count) in radii.
fn scores(skel: &Skeleton, capsules: &[Capsule]) -> (f64, f64, f64, usize) {
    let mut degree = vec![0usize; skel.nodes.len()];
    for e in &skel.edges {
        degree[e[0] as usize] += 1;
        degree[e[1] as usize] += 1;
    }
    let d: Vec<f64> = (0..skel.nodes.len())
        .map(|i| axis_distance(capsules, &skel.node(i)))
        .collect();
    let mean = |it: &mut dyn Iterator<Item = f64>| {
        let (s, n) = it.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
        if n == 0 { f64::NAN } else { s / n as f64 }
    };
    let all = mean(&mut d.iter().copied());
    let tips = mean(&mut skel.tips.iter().map(|&t| d[t as usize]));
    let junctions: Vec<f64> = (0..d.len())
        .filter(|&i| degree[i] >= 3)
        .map(|i| d[i])
        .collect();
    (
        all,
        tips,
        mean(&mut junctions.iter().copied()),
        junctions.len(),
    )
}

/// Eight bumps on the starfish's body and vertex noise.
fn bumpy(p: &Point3) -> f64 {
    let mut extra = 0.0f64;
    for k in 0..8 {
        let a = std::f64::consts::TAU * (k as f64 + 0.5) / 8.0;
        let c = Point3::new(0.055 * a.cos(), 0.055 * a.sin(), 0.075);
        let r = (p - c).norm();
        extra = extra.min(-0.008 * (-(r / 0.012).powi(2)).exp());
    }
    let noise = ((p.x * 911.0).sin() * (p.y * 733.0).sin() * (p.z * 577.0).sin()) * 0.0015;
    extra + noise
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let frames: usize = args
        .iter()
        .find(|a| !a.starts_with("--"))
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(12);
    let carved = args.iter().any(|a| a == "--carved");
    let skel = Skeletonizer::new(SkeletonConfig::default())?;
    let stage = StageConfig::default();
    let cams = stage_cameras(&stage)?;
    let renderer = Renderer::new(cams.clone(), stage.seed);
    let backgrounds: Vec<Background> = (0..cams.len())
        .map(|c| Background::from_plate(cams[c].name.clone(), renderer.clean_plate(c, stage.seed)))
        .collect();
    let segmenter = Segmenter::new(SegmentConfig::default(), backgrounds);
    let mut carver = Carver::new(CarveConfig::default(), cams.clone(), stage.volume)?;
    let surfacer = Surfacer::new(SurfaceConfig::default())?;
    // The volume pipeline's mesh of a pose (20 cameras, default settings).
    let mut carve =
        |pose: &vocap::source::synthetic::CreaturePose, i: usize| -> anyhow::Result<Mesh> {
            let images = renderer.render_frame_set(&pose.bones, i);
            let ts = nominal_timestamp_ns(i, 30.0);
            let set = FrameSet {
                index: i,
                timestamp_ns: ts,
                frames: images
                    .into_iter()
                    .map(|image| {
                        Some(CameraFrame {
                            image: std::sync::Arc::new(image).into(),
                            timestamp_ns: ts,
                            sequence: Some(i as u64),
                            jpeg: None,
                            frame: i,
                        })
                    })
                    .collect(),
            };
            let masks = segmenter.process(&set)?;
            let carving = carver.process(&masks)?;
            Ok(surfacer.process(&carving.occupancy)?.mesh)
        };
    println!(
        "{} meshes, default skeleton settings; distances in bone radii",
        if carved {
            "carved (20 cameras)"
        } else {
            "true-SDF"
        }
    );
    println!(
        "{:<16} {:>7} {:>9} {:>7} {:>7} {:>7} {:>5} {:>7} {:>7} {:>7} {:>7}",
        "mesh", "tris", "tips ok", "all", "tip", "junct", "nj", "graph", "tips", "per-tip", "merge"
    );
    let mut cases: Vec<(CreatureKind, bool)> = vec![
        (CreatureKind::Starfish, false),
        (CreatureKind::Starfish, true),
        (CreatureKind::Quadruped, false),
        (CreatureKind::Biped, false),
        (CreatureKind::Tarantula, false),
    ];
    if carved {
        cases.retain(|c| !c.1);
    }
    if let Ok(only) = std::env::var("SKELETON_ONLY") {
        cases.retain(|c| c.0.name() == only);
    }
    for (kind, noisy) in cases {
        let creature = Creature::new(kind, 1.0)?;
        let (mut ok, mut all, mut tip, mut junct, mut nj, mut tris) = (0, 0.0, 0.0, 0.0, 0, 0);
        let mut timing = [0.0; 4];
        let mut counts = Vec::new();
        for f in 0..frames {
            let t = CYCLE_S * f as f64 / frames as f64;
            let pose = creature.pose(t);
            let capsules: Vec<Capsule> = pose.bones.iter().map(|b| b.capsule).collect();
            let voxel = default_voxel(&pose);
            let mesh: Mesh = if carved {
                carve(&pose, f)?
            } else if noisy {
                sdf_mesh_with(&capsules, voxel, bumpy)
            } else {
                sdf_mesh(&capsules, voxel)
            };
            tris += mesh.triangles.len();
            let out = skel.process(&mesh, f)?;
            let s = &out.skeleton;
            if std::env::var_os("SKELETON_DETAIL").is_some() && f == 0 {
                let mut degree = vec![0usize; s.nodes.len()];
                for e in &s.edges {
                    degree[e[0] as usize] += 1;
                    degree[e[1] as usize] += 1;
                }
                for (i, deg) in degree.iter().enumerate() {
                    let p = s.node(i);
                    println!(
                        "  node {i:>3} deg {deg} tip {} at ({:.3}, {:.3}, {:.3}) r {:.4} cost {:.6}: {:.3} radii",
                        s.tips.contains(&(i as u32)),
                        p.x,
                        p.y,
                        p.z,
                        s.info[i].radius,
                        s.info[i].cost,
                        axis_distance(&capsules, &p)
                    );
                }
                println!("  edges {:?}", s.edges);
            }
            counts.push((s.tips.len(), pose.visible_tips()));
            if s.tips.len() == pose.visible_tips() {
                ok += 1;
            }
            let (a, tp, j, n) = scores(s, &capsules);
            all += a;
            tip += tp;
            if n > 0 {
                junct += j * n as f64;
                nj += n;
            }
            timing[0] += out.timings.graph_ms;
            timing[1] += out.timings.tips_ms;
            timing[2] += out.timings.per_tip_ms;
            timing[3] += out.timings.merge_ms;
        }
        let n = frames as f64;
        println!(
            "{:<16} {:>7} {:>5}/{:<3} {:>7.3} {:>7.3} {:>7.3} {:>5} {:>7.1} {:>7.1} {:>7.1} {:>7.1}  {:?}",
            format!("{}{}", kind.name(), if noisy { "+bumps" } else { "" }),
            tris / frames,
            ok,
            frames,
            all / n,
            tip / n,
            junct / nj.max(1) as f64,
            nj,
            timing[0] / n,
            timing[1] / n,
            timing[2] / n,
            timing[3] / n,
            counts
        );
    }
    Ok(())
}
