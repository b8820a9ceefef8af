//! Accuracy and speed of the per-frame skeleton (thesis 3.2) at
//! full size, per creature, on three kinds of mesh:
//!
//! - `sdf`: meshes made directly from the true signed distance (128 voxels
//!   along the longest side of each frame's box, the carving default);
//! - `rough`: the same with 8 non-limb bumps on the body and +-0.2 voxel
//!   vertex noise ([`rough_sdf_mesh`]);
//! - `carved`: the volume pipeline (render, segment, carve, surface) on the
//!   twenty-camera stage, frames spread over the whole 4 s cycle.
//!
//! Each skeleton is scored against the truth of its frame
//! ([`skeleton_accuracy`]): |E_t| against the visible tips, spurious tips
//! (at bumps), and the mean node / node outside the body / tip / junction
//! distance to the true bone axes in limb radii.
//!
//! ```sh
//! cargo run --release --example skeleton_accuracy -- [POSES] [FRAMES] [CAMERAS] [WIDTHxHEIGHT] [--set KEY=VALUE]...
//! ```
//! (defaults: 12 SDF poses, 24 carved frames, 20 cameras, 640x480; targets:
//! `--set` overrides a `[skeleton]` setting, e.g. `--set agd_samples=6`;
//! |E_t| right on >= 95% of frames, 90% for the tarantula; SDF meshes
//! 0.1 / 0.1 / 0.25 radii, carved 0.2 / 0.2 / 0.4).

use std::sync::Arc;
use std::time::Instant;
use vocap::carve::{CarveConfig, Carver};
use vocap::geometry::{Capsule, Mesh};
use vocap::segment::{Background, SegmentConfig, Segmenter};
use vocap::skeleton::{SkeletonConfig, Skeletonizer};
use vocap::source::FrameSource;
use vocap::source::synthetic::SyntheticSource;
use vocap::source::synthetic::creature::measure::default_voxel;
use vocap::source::synthetic::creature::{CYCLE_S, Creature, CreatureKind};
use vocap::source::synthetic::render::Renderer;
use vocap::source::synthetic::sdf_mesh::{Bump, Roughness, rough_sdf_mesh, sdf_mesh};
use vocap::source::synthetic::skeleton_accuracy::{
    AccuracySummary, SkeletonTruth, skeleton_accuracy,
};
use vocap::source::synthetic::stage::{StageConfig, parse_size, stage_cameras};
use vocap::surface::{SurfaceConfig, Surfacer};

/// One row of the table: a summary and the stage's time.
struct Row {
    sum: AccuracySummary,
    skeleton_ms: f64,
    triangles: f64,
}

impl Row {
    fn new() -> Self {
        Self {
            sum: AccuracySummary::default(),
            skeleton_ms: 0.0,
            triangles: 0.0,
        }
    }

    /// Skeletonize `mesh` and score it.
    fn add(
        &mut self,
        stage: &Skeletonizer,
        mesh: &Mesh,
        frame: usize,
        truth: &SkeletonTruth,
        bumps: &[Bump],
    ) -> anyhow::Result<()> {
        let t = Instant::now();
        let out = stage.process(mesh, frame)?;
        self.skeleton_ms += 1000.0 * t.elapsed().as_secs_f64();
        self.triangles += mesh.triangles.len() as f64;
        self.sum
            .add(&skeleton_accuracy(&out.skeleton, truth, bumps));
        Ok(())
    }

    fn print(&self, creature: &str, source: &str) {
        let s = &self.sum;
        let n = s.frames.max(1) as f64;
        println!(
            "{creature:<13} {source:<7} {:>4} {:>6.1}% {:<16} {:>4} {:>4} {:>4} {:>7.3} {:>7.3} {:>7.3} {:>7.3} {:>7.2} {:>8.0} {:>8.1}",
            s.frames,
            100.0 * s.fraction_correct(),
            s.histogram_line(),
            s.spurious,
            s.spurious_at_bumps,
            s.missed,
            s.mean_node(),
            s.mean_limb_node(),
            s.mean_tip(),
            s.mean_junction(),
            s.mean_match(),
            self.triangles / n,
            self.skeleton_ms / n
        );
    }
}

fn main() -> anyhow::Result<()> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let (config, overrides) =
        SkeletonConfig::from_set_args(&mut args).map_err(anyhow::Error::msg)?;
    let poses: usize = args.first().map(|s| s.parse()).transpose()?.unwrap_or(12);
    let frames: usize = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(24);
    let cameras: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(20);
    let (width, height) = args
        .get(3)
        .map(|s| parse_size(s))
        .transpose()
        .map_err(anyhow::Error::msg)?
        .unwrap_or((640, 480));
    let stage = StageConfig {
        cameras,
        width,
        height,
        ..StageConfig::default()
    };
    let cams = stage_cameras(&stage)?;
    let renderer = Arc::new(Renderer::new(cams.clone(), stage.seed));
    let skeletonizer = Skeletonizer::new(config)?;
    println!(
        "skeletons of {poses} SDF poses and {frames} carved frames per creature over the {CYCLE_S} s cycle; \
         carved: {cameras} cameras at {width}x{height}, settings: defaults {overrides:?}\n"
    );
    println!(
        "{:<13} {:<7} {:>4} {:>7} {:<16} {:>4} {:>4} {:>4} {:>7} {:>7} {:>7} {:>7} {:>7} {:>8} {:>8}",
        "creature",
        "mesh",
        "n",
        "|E_t|ok",
        "histogram",
        "spur",
        "bump",
        "miss",
        "node",
        "limb",
        "tip",
        "junct",
        "match",
        "tris",
        "ms"
    );
    let runs = CreatureKind::ALL
        .iter()
        .map(|&k| (k, 1.0))
        .chain([(CreatureKind::Tarantula, 3.0)]);
    for (kind, scale) in runs {
        let creature = Creature::new(kind, scale)?;
        let label = if scale == 1.0 {
            kind.name().to_string()
        } else {
            format!("{} x{scale}", kind.name())
        };
        // Meshes from the true signed distance, clean and rough.
        let (mut clean, mut rough) = (Row::new(), Row::new());
        for k in 0..poses {
            let t = (k as f64 + 0.37) * CYCLE_S / poses as f64;
            let pose = creature.pose(t);
            let truth = SkeletonTruth::from_pose(&pose);
            let voxel = default_voxel(&pose);
            let capsules: Vec<Capsule> = pose.bones.iter().map(|b| b.capsule).collect();
            clean.add(&skeletonizer, &sdf_mesh(&capsules, voxel), k, &truth, &[])?;
            let bumpy = rough_sdf_mesh(
                &pose.bones,
                voxel,
                &Roughness {
                    seed: k as u64,
                    ..Roughness::default()
                },
            );
            rough.add(&skeletonizer, &bumpy.mesh, k, &truth, &bumpy.bumps)?;
        }
        clean.print(&label, "sdf");
        rough.print(&label, "rough");
        // Carved meshes from the twenty-camera footage.
        let backgrounds = (0..cams.len())
            .map(|c| {
                Background::from_plate(cams[c].name.clone(), renderer.clean_plate(c, stage.seed))
            })
            .collect();
        let segmenter = Segmenter::new(SegmentConfig::default(), backgrounds);
        let mut carver = Carver::new(CarveConfig::default(), cams.clone(), stage.volume)?;
        let surfacer = Surfacer::new(SurfaceConfig::default())?;
        let fps = frames as f64 / CYCLE_S;
        let mut source = SyntheticSource::new(creature.clone(), renderer.clone(), fps, frames);
        let mut carved = Row::new();
        while let Some(set) = source.next_frame_set()? {
            let pose = creature.pose(set.index as f64 / fps);
            let masks = segmenter.process(&set)?;
            let carving = carver.process(&masks)?;
            let surface = surfacer.process(&carving.occupancy)?;
            let truth = SkeletonTruth::from_pose(&pose);
            carved.add(&skeletonizer, &surface.mesh, set.index, &truth, &[])?;
        }
        carved.print(&label, "carved");
    }
    println!(
        "\n|E_t|ok: frames whose tip count equals the true visible tips (target >= 95%, tarantula 90%)"
    );
    println!(
        "spur / bump / miss: spurious tips (of them at non-limb bumps), missed visible tips, over all frames"
    );
    println!(
        "node / limb / tip / junct: mean distance to the true bone axes in limb radii, over all nodes, \
         nodes outside the body, tips, junctions (targets sdf/rough 0.1 / 0.1 / 0.25, carved 0.2 / 0.2 / 0.4)"
    );
    println!(
        "match: matched tip to true tip centre, tip radii; tris: mean triangles; ms: skeleton per frame"
    );
    Ok(())
}
