//! Accuracy and speed of the volume stages on the synthetic stage, at full
//! size: for each creature, render frame sets on the twenty-camera stage,
//! segment, carve (128 voxels along the longest side by default) and mesh
//! them (the tarantula also at `--scale 3`), and score each frame against
//! the truth: mean vertex distance to the true surface (voxels) and
//! whole-body volume IoU. Each creature runs with the plain foreground
//! test (`pixel_margin` 0, the first version) and the default margin; the
//! `exact IoU` column carves the renderer's exact masks instead of the
//! segmentation (equal IoU: the loss is the visual hull's, not the
//! segmentation's).
//!
//! ```sh
//! cargo run --release --example volume_accuracy -- [FRAMES] [CAMERAS] [WIDTHxHEIGHT]
//! ```
//! (defaults: 8 frames, 20 cameras, 640x480).

use std::time::Instant;
use vocap::carve::synthetic::exact_masks;
use vocap::carve::{CarveConfig, Carver, DEFAULT_PIXEL_MARGIN};
use vocap::geometry::Capsule;
use vocap::segment::{Background, SegmentConfig, Segmenter};
use vocap::source::synthetic::accuracy::volume_accuracy;
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::source::synthetic::render::Renderer;
use vocap::source::synthetic::stage::{StageConfig, parse_size, stage_cameras};
use vocap::source::{CameraFrame, FrameSet, nominal_timestamp_ns};
use vocap::surface::{SurfaceConfig, Surfacer};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let frames: usize = args.first().map(|s| s.parse()).transpose()?.unwrap_or(8);
    let cameras: usize = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(20);
    let (width, height) = args
        .get(2)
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
    let renderer = Renderer::new(cams.clone(), stage.seed);
    println!(
        "{frames} frames per creature, {cameras} cameras at {width}x{height}, default stage settings\n"
    );
    println!(
        "{:<14} {:>6} {:>8} {:>10} {:>10} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "creature",
        "margin",
        "voxel mm",
        "vtx dist",
        "p95 dist",
        "vol IoU",
        "exact IoU",
        "missed",
        "seg ms",
        "carve ms",
        "surf ms"
    );
    let runs = CreatureKind::ALL
        .iter()
        .map(|&k| (k, 1.0))
        .chain([(CreatureKind::Tarantula, 3.0)])
        .flat_map(|(k, s)| [(k, s, 0.0), (k, s, DEFAULT_PIXEL_MARGIN)]);
    for (kind, scale, margin) in runs {
        let creature = Creature::new(kind, scale)?;
        let backgrounds = (0..cams.len())
            .map(|c| {
                Background::from_plate(cams[c].name.clone(), renderer.clean_plate(c, stage.seed))
            })
            .collect();
        let segmenter = Segmenter::new(SegmentConfig::default(), backgrounds);
        let config = CarveConfig {
            pixel_margin: margin,
            ..CarveConfig::default()
        };
        let mut carver = Carver::new(config.clone(), cams.clone(), stage.volume)?;
        let mut exact_carver = Carver::new(config, cams.clone(), stage.volume)?;
        let surfacer = Surfacer::new(SurfaceConfig::default())?;
        let (mut dist, mut p95, mut iou, mut missed, mut voxel) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let mut exact_iou = 0.0;
        let (mut seg_s, mut carve_s, mut surf_s) = (0.0, 0.0, 0.0);
        for i in 0..frames {
            let t_s = i as f64 / 30.0;
            let pose = creature.pose(t_s);
            let images = renderer.render_frame_set(&pose.bones, i);
            let set = FrameSet {
                index: i,
                timestamp_ns: nominal_timestamp_ns(i, 30.0),
                frames: images
                    .into_iter()
                    .map(|image| {
                        Some(CameraFrame {
                            image: std::sync::Arc::new(image).into(),
                            timestamp_ns: nominal_timestamp_ns(i, 30.0),
                            sequence: Some(i as u64),
                            jpeg: None,
                            frame: i,
                        })
                    })
                    .collect(),
            };
            let t = Instant::now();
            let masks = segmenter.process(&set)?;
            seg_s += t.elapsed().as_secs_f64();
            let t = Instant::now();
            let carving = carver.process(&masks)?;
            carve_s += t.elapsed().as_secs_f64();
            let t = Instant::now();
            let surface = surfacer.process(&carving.occupancy)?;
            surf_s += t.elapsed().as_secs_f64();
            let capsules: Vec<Capsule> = pose.bones.iter().map(|b| b.capsule).collect();
            let acc = volume_accuracy(&carving.occupancy, &surface.mesh.vertices, &capsules);
            dist += acc.mean_vertex_distance;
            p95 += acc.p95_vertex_distance;
            iou += acc.volume_iou;
            missed += acc.missed_fraction;
            voxel = carving.occupancy.voxel;
            let exact = exact_carver.process(&exact_masks(&renderer, &pose.bones, i))?;
            exact_iou += volume_accuracy(&exact.occupancy, &[], &capsules).volume_iou;
        }
        let n = frames as f64;
        println!(
            "{:<14} {:>6.2} {:>8.2} {:>10.3} {:>10.3} {:>9.3} {:>9.3} {:>9.4} {:>9.1} {:>9.1} {:>9.1}",
            if scale == 1.0 {
                kind.name().to_string()
            } else {
                format!("{} x{scale}", kind.name())
            },
            margin,
            voxel * 1000.0,
            dist / n,
            p95 / n,
            iou / n,
            exact_iou / n,
            missed / n,
            1000.0 * seg_s / n,
            1000.0 * carve_s / n,
            1000.0 * surf_s / n
        );
    }
    println!(
        "\nvtx dist: mean |signed distance| of mesh vertices to the true surface, in voxels (target <= 1)"
    );
    println!("vol IoU: carved voxels vs voxel centres inside the true solid (target >= 0.85)");
    Ok(())
}
