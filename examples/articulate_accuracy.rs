//! The articulated skeleton against the truth, mocap style (thesis 5.5):
//! for each creature, a synthetic walk on the 20-camera stage is rendered
//! (`vocap synth`), processed to a Spine (`vocap process`), the Spine is
//! articulated (`vocap articulate`), and the bones and joints are scored
//! against the capsule chains the creature is made of
//! (`vocap::articulate::evaluate`): joints found / true joints (a true
//! joint is found when an estimated one is within one local limb radius;
//! chain roots, where a limb hangs from the body, are counted too and
//! shown apart), precision, joint-centre error (local radii), bone-length
//! error, joint-angle error (mean and p95 over joints and frames) and
//! end-effector error (fraction of the creature's size).
//!
//! ```sh
//! cargo run --release --example articulate_accuracy -- [OPTIONS] [CREATURE...]
//! ```
//!
//! Options: `--frames N` (default 60, at 30 fps), `--size WxH` (default
//! 640x480), `--truth` (Spines from noisy truth skeletons,
//! `TruthSkeletonOptions::noisy`, instead of rendering and carving: seconds
//! instead of minutes), `--joint-penalty X` and
//! `--min-bone-length X` (the stage's settings), `--keep DIR` (keep the
//! sessions and outputs in DIR and reuse a processed one on the next run).
//! Creatures: the built-in ones and `zoo:SEED` (default: the four built-in
//! creatures and zoo:0, zoo:1, zoo:2). Figures: docs/ACCURACY.md.
//! `ARTICULATE_DEBUG=1` also lists the missed and unpaired joints,
//! `ARTICULATE_DEBUG_BONES=1` the bones and the first frame's pose.

use std::path::PathBuf;
use std::time::Instant;
use vocap::articulate::evaluate::score_articulation;
use vocap::articulate::{ArticulateConfig, articulate};
use vocap::pipeline::offline::{ProcessOptions, process_session};
use vocap::session::Session;
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::source::synthetic::recording::{SynthOptions, synthesize_session};
use vocap::source::synthetic::stage::{StageConfig, parse_size};
use vocap::spine::synthetic::{TruthSkeletonOptions, truth_skeleton};
use vocap::spine::{SpineConfig, build_spine, read_spine_json};

fn main() -> anyhow::Result<()> {
    let mut frames = 60usize;
    let (mut width, mut height) = (640, 480);
    let mut truth_only = false;
    let mut config = ArticulateConfig::default();
    let mut keep: Option<PathBuf> = None;
    let mut kinds: Vec<CreatureKind> = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || {
            args.next()
                .ok_or_else(|| anyhow::anyhow!("{a} needs a value"))
        };
        match a.as_str() {
            "--frames" => frames = value()?.parse()?,
            "--size" => (width, height) = parse_size(&value()?).map_err(anyhow::Error::msg)?,
            "--truth" => truth_only = true,
            "--joint-penalty" => config.joint_penalty = value()?.parse()?,
            "--min-bone-length" => config.min_bone_length = value()?.parse()?,
            "--keep" => keep = Some(value()?.into()),
            _ => kinds.push(a.parse()?),
        }
    }
    if kinds.is_empty() {
        kinds = CreatureKind::ALL.to_vec();
        kinds.extend((0..3).map(CreatureKind::Zoo));
    }
    let fps = 30.0;
    let tmp = tempfile::tempdir()?;
    let root = keep.unwrap_or_else(|| tmp.path().to_path_buf());
    std::fs::create_dir_all(&root)?;
    println!(
        "{frames} frames at {fps} fps, {}; joint penalty {}, min bone length {}",
        if truth_only {
            "Spines from noisy truth skeletons".to_string()
        } else {
            format!("20 cameras at {width}x{height}, carved")
        },
        config.joint_penalty,
        config.min_bone_length
    );
    println!(
        "{:<10} {:>7} {:>6} {:>7} {:>7} {:>7} {:>8} {:>8} {:>7} {:>7} {:>7} {:>7} {:>8} {:>7}",
        "creature",
        "found",
        "static",
        "roots",
        "recall",
        "prec",
        "centre r",
        "bones",
        "len err",
        "len max",
        "ang mn",
        "ang p95",
        "end err",
        "fit ms"
    );
    for kind in kinds {
        let creature = Creature::new(kind, 1.0)?;
        let size = creature.rest_bounds().diagonal();
        let spine = if truth_only {
            let skeletons: Vec<_> = (0..frames)
                .map(|f| {
                    truth_skeleton(
                        &creature.pose(f as f64 / fps),
                        f,
                        &TruthSkeletonOptions::noisy(7),
                    )
                    .skeleton
                })
                .collect();
            build_spine(&skeletons, fps, "m", &SpineConfig::default())?.spine
        } else {
            let name = kind.to_string().replace(':', "-");
            let session_dir = root.join(&name);
            let out = root.join(format!("{name}-out"));
            if !out.join("spine.json").is_file() {
                let options = SynthOptions {
                    creature: kind,
                    scale: 1.0,
                    frames,
                    fps,
                    stage: StageConfig {
                        cameras: 20,
                        width,
                        height,
                        ..StageConfig::default()
                    },
                    ..SynthOptions::default()
                };
                let _ = std::fs::remove_dir_all(&session_dir);
                synthesize_session(&options, &session_dir, &|_| {})?;
                process_session(
                    Session::open(&session_dir)?,
                    &ProcessOptions::default(),
                    &out,
                    &|_, _| {},
                )?;
            }
            read_spine_json(&out.join("spine.json"))?
        };
        let start = Instant::now();
        let art = articulate(&spine, &config)?.articulated;
        let fit_ms = start.elapsed().as_secs_f64() * 1e3;
        let poses: Vec<_> = spine
            .frame_indices
            .iter()
            .map(|&f| creature.pose(f as f64 / fps))
            .collect();
        let s = score_articulation(&art, &poses, size);
        if std::env::var_os("ARTICULATE_DEBUG").is_some() {
            println!("  missed {:.2?}", s.missed);
            println!("  unpaired {:.2?}", s.unpaired);
        }
        if std::env::var_os("ARTICULATE_DEBUG_BONES").is_some() {
            for b in &art.bones {
                println!(
                    "  {} parent {:?} nodes {:?} length {:.4} {:?} range {:.1}",
                    b.name, b.parent, b.nodes, b.length, b.joint, b.range_deg
                );
            }
            let pose = art.world_pose(0);
            for (b, p) in pose.iter().enumerate() {
                println!(
                    "  frame 0 bone {b}: head {:.4?} tail {:.4?}",
                    p.head.coords.as_slice(),
                    p.tail.coords.as_slice()
                );
            }
            for l in &spine.poses[0].limbs {
                println!("  limb {} nodes {:.4?}", l.id, l.nodes);
            }
        }
        println!(
            "{:<10} {:>3}/{:<3} {:>6} {:>3}/{:<3} {:>6.1}% {:>6.1}% {:>8.3} {:>8} {:>6.1}% {:>6.1}% {:>7.2} {:>7.2} {:>7.3}% {:>7.1}",
            kind.to_string(),
            s.found,
            s.true_joints,
            s.static_joints,
            s.found_roots,
            s.true_roots,
            100.0 * s.recall,
            100.0 * s.precision,
            s.centre_error,
            format!("{}/{}", s.bones_compared, art.bones.len() - 1),
            100.0 * s.length_error,
            100.0 * s.length_error_max,
            s.angle_error_mean,
            s.angle_error_p95,
            100.0 * s.end_effector_error,
            fit_ms
        );
    }
    Ok(())
}
