//! Every junction of the per-frame skeleton (thesis 3.2) beside the truth
//! around it: where it sits, its degree, the nearest true bone axis (name,
//! distance, radius there, the junction figure in radii), the bones whose
//! solid holds it and its depth inside the true surface. The tool behind
//! the junction figures of `skeleton_accuracy`: it shows which junctions
//! miss and why.
//!
//! ```sh
//! cargo run --release --example skeleton_junctions -- CREATURE [sdf|rough|carved] [POSES] [SETTINGS_JSON]
//! ```
//! (defaults: sdf, 3 poses spread over the cycle as in `tests/skeleton.rs`;
//! carved: 20 cameras at 320x240).

use vocap::carve::{CarveConfig, Carver};
use vocap::geometry::{Capsule, Mesh};
use vocap::segment::{Background, SegmentConfig, Segmenter};
use vocap::skeleton::{SkeletonConfig, Skeletonizer};
use vocap::source::synthetic::accuracy::creature_sdf;
use vocap::source::synthetic::creature::measure::default_voxel;
use vocap::source::synthetic::creature::{CYCLE_S, Creature, CreatureKind};
use vocap::source::synthetic::render::Renderer;
use vocap::source::synthetic::sdf_mesh::{Roughness, rough_sdf_mesh, sdf_mesh};
use vocap::source::synthetic::skeleton_accuracy::{SkeletonTruth, skeleton_accuracy};
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};
use vocap::source::{CameraFrame, FrameSet, nominal_timestamp_ns};
use vocap::surface::{SurfaceConfig, Surfacer};

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let kind: CreatureKind = args
        .first()
        .map(|s| s.parse())
        .transpose()
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .unwrap_or(CreatureKind::Starfish);
    let mesh_kind = args.get(1).map_or("sdf", String::as_str);
    let poses: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(3);
    let creature = Creature::new(kind, 1.0)?;
    // Optional overrides of the settings, as JSON (e.g. '{"recentre": false}').
    let config: SkeletonConfig = match args.get(3) {
        Some(json) => serde_json::from_str(json)?,
        None => SkeletonConfig::default(),
    };
    let skel = Skeletonizer::new(config)?;
    let stage = StageConfig {
        width: 320,
        height: 240,
        ..StageConfig::default()
    };
    let cams = stage_cameras(&stage)?;
    let renderer = Renderer::new(cams.clone(), stage.seed);
    let backgrounds: Vec<Background> = (0..cams.len())
        .map(|c| Background::from_plate(cams[c].name.clone(), renderer.clean_plate(c, stage.seed)))
        .collect();
    let segmenter = Segmenter::new(SegmentConfig::default(), backgrounds);
    let mut carver = Carver::new(CarveConfig::default(), cams.clone(), stage.volume)?;
    let surfacer = Surfacer::new(SurfaceConfig::default())?;
    let (mut sum, mut count) = (0.0, 0usize);
    for k in 0..poses {
        let t = (k as f64 + 0.37) * CYCLE_S / poses as f64;
        let pose = creature.pose(t);
        let capsules: Vec<Capsule> = pose.bones.iter().map(|b| b.capsule).collect();
        let voxel = default_voxel(&pose);
        let (mesh, bumps): (Mesh, Vec<_>) = match mesh_kind {
            "rough" => {
                let r = rough_sdf_mesh(
                    &pose.bones,
                    voxel,
                    &Roughness {
                        seed: k as u64,
                        ..Roughness::default()
                    },
                );
                (r.mesh, r.bumps)
            }
            "carved" => {
                let images = renderer.render_frame_set(&pose.bones, k);
                let ts = nominal_timestamp_ns(k, 30.0);
                let set = FrameSet {
                    index: k,
                    timestamp_ns: ts,
                    frames: images
                        .into_iter()
                        .map(|image| {
                            Some(CameraFrame {
                                image: std::sync::Arc::new(image).into(),
                                timestamp_ns: ts,
                                sequence: Some(k as u64),
                                jpeg: None,
                                frame: k,
                            })
                        })
                        .collect(),
                };
                let masks = segmenter.process(&set)?;
                let carving = carver.process(&masks)?;
                (surfacer.process(&carving.occupancy)?.mesh, Vec::new())
            }
            _ => (sdf_mesh(&capsules, voxel), Vec::new()),
        };
        let out = skel.process(&mesh, k)?;
        let s = &out.skeleton;
        let truth = SkeletonTruth::from_pose(&pose);
        let a = skeleton_accuracy(s, &truth, &bumps);
        println!(
            "{kind} {mesh_kind} pose {k} (t {t:.2} s): {} tips ({} true), {} nodes, junction mean {:.3}, \
             limb nodes {:.3}, spurious {:?} ({} at bumps), missed {:?}",
            a.tips_found,
            a.tips_true,
            a.nodes,
            a.mean_junction,
            a.mean_limb_node,
            a.spurious,
            a.spurious_at_bumps,
            a.missed
        );
        for t in truth.tips.iter().filter(|t| t.visible) {
            println!(
                "  tip {:<8} protrudes {:.2} radii{}",
                t.name,
                t.protrusion_radii,
                if t.short() { " (short)" } else { "" }
            );
        }
        let mut degree = vec![0usize; s.nodes.len()];
        for e in &s.edges {
            degree[e[0] as usize] += 1;
            degree[e[1] as usize] += 1;
        }
        for (i, &deg) in degree.iter().enumerate() {
            if deg < 3 {
                continue;
            }
            let p = s.node(i);
            let (bone, d, r) = pose
                .bones
                .iter()
                .map(|b| {
                    let c = &b.capsule;
                    let u = c.nearest_axis_parameter(&p);
                    (
                        b.name.as_str(),
                        (p - c.axis_point(u)).norm(),
                        c.radius_at(u),
                    )
                })
                .min_by(|x, y| x.1.total_cmp(&y.1))
                .unwrap_or(("-", f64::NAN, f64::NAN));
            let inside: Vec<&str> = pose
                .bones
                .iter()
                .filter(|b| b.capsule.sdf(&p) < 0.0)
                .map(|b| b.name.as_str())
                .collect();
            let depth = -creature_sdf(&capsules, &p);
            println!(
                "  junction {i:>3} deg {deg} at ({:.3}, {:.3}, {:.3}) ball r {:.4}: nearest axis {bone} \
                 {d:.4} (r {r:.4}) = {:.3} radii; depth {depth:.4}; inside {inside:?}",
                p.x,
                p.y,
                p.z,
                s.info[i].radius,
                d / r
            );
            sum += d / r;
            count += 1;
        }
    }
    println!(
        "all junctions: {count}, mean {:.3} radii",
        sum / count.max(1) as f64
    );
    Ok(())
}
