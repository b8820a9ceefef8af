//! The zoo evaluation: every creature of a range of zoo seeds rendered on
//! the synthetic stage (`vocap synth`), processed to its Spine (`vocap
//! process`) and scored against its truth
//! (`vocap::source::synthetic::zoo_eval`): one row per creature, the
//! failure classes, the aggregate and each target of the rig as PASS or
//! MISS. Columns: `|E|ok` frames whose |E_t| equals the visible tips,
//! `lenient` allowing short tips either way, K / true K, identity, tip
//! error (% of size), `tip<1r` Spine tip nodes within one tip radius of the
//! true end, node-to-axis mean and p95 over every observed Spine node and
//! (`out`, `out95`) over those outside the body solid, in limb radii.
//!
//! ```sh
//! cargo run --release --example zoo -- --seeds 0..10 [--rig stage20|sparse12] \
//!     [--frames 60] [--size WxH] [--cameras N] [--jobs 1] [--json FILE]
//! cargo run --release --example zoo -- --creatures starfish,biped,tarantula@3
//! ```
//!
//! `--seeds A..B` takes seeds A to B-1, `A..=B` A to B. Seeds 1000 to 1049
//! are held out: they are refused unless `--held-out` is given, and are
//! for the final figures only, never for tuning. Sessions are written to a
//! temporary directory (`--work DIR` to choose) and each is removed as
//! soon as it is scored; `--jobs J` evaluates J creatures at once (each
//! holds its session on disk meanwhile: ~600 MB at 60 frames, 20 cameras,
//! 640x480). The targets are set for the held-out seeds at the rig's own
//! cameras and size and 60 frames; other settings are reported against
//! them all the same.

use anyhow::{Context, Result, bail};
use clap::Parser;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::source::synthetic::stage::{Rig, parse_size};
use vocap::source::synthetic::zoo_eval::{EvalOptions, ZooAggregate, ZooRun, aggregate, evaluate};

/// The held-out seeds: never run while developing.
const HELD_OUT: std::ops::RangeInclusive<u64> = 1000..=1049;

#[derive(Parser)]
#[command(about = "Render, process and score zoo creatures against their truth")]
struct Args {
    /// Zoo seeds, `A..B` (A to B-1) or `A..=B`.
    #[arg(long)]
    seeds: Option<String>,
    /// Built-in or zoo creatures by name, comma-separated, `NAME@SCALE` to
    /// scale one (`starfish,tarantula@3`).
    #[arg(long, value_delimiter = ',')]
    creatures: Vec<String>,
    /// Camera rig: stage20 or sparse12.
    #[arg(long, default_value = "stage20")]
    rig: Rig,
    /// Frame sets per creature.
    #[arg(long, default_value_t = 60)]
    frames: usize,
    /// Image size (default: the rig's).
    #[arg(long, value_parser = parse_size)]
    size: Option<(u32, u32)>,
    /// Number of cameras (default: the rig's).
    #[arg(long)]
    cameras: Option<usize>,
    /// Creatures evaluated at once.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Write every row and the aggregate as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Directory for the temporary sessions (default: a new temporary one).
    #[arg(long)]
    work: Option<PathBuf>,
    /// Allow the held-out seeds 1000-1049 (final figures only).
    #[arg(long)]
    held_out: bool,
    /// Override a `[skeleton]` setting, `KEY=VALUE` (repeatable), e.g.
    /// `--set medial_shift=0` for the ring centroids.
    #[arg(long = "set")]
    sets: Vec<String>,
}

/// `A..B` or `A..=B`.
fn parse_seeds(s: &str) -> Result<Vec<u64>> {
    let (a, b, inclusive) = if let Some((a, b)) = s.split_once("..=") {
        (a, b, true)
    } else if let Some((a, b)) = s.split_once("..") {
        (a, b, false)
    } else {
        bail!("--seeds `{s}`: expected A..B or A..=B");
    };
    let a: u64 = a.trim().parse().with_context(|| format!("--seeds `{s}`"))?;
    let b: u64 = b.trim().parse().with_context(|| format!("--seeds `{s}`"))?;
    let end = if inclusive { b } else { b.saturating_sub(1) };
    if end < a || (!inclusive && b == a) {
        bail!("--seeds `{s}` is empty");
    }
    Ok((a..=end).collect())
}

fn main() -> Result<()> {
    let args = Args::parse();
    let mut names: Vec<String> = args.creatures.clone();
    if let Some(s) = &args.seeds {
        let seeds = parse_seeds(s)?;
        if !args.held_out && seeds.iter().any(|s| HELD_OUT.contains(s)) {
            bail!("seeds 1000-1049 are held out (final figures only); pass --held-out to run them");
        }
        names.extend(seeds.iter().map(|s| format!("zoo:{s}")));
    }
    if names.is_empty() {
        bail!("nothing to evaluate: give --seeds A..B or --creatures NAME,...");
    }
    let creatures: Vec<(String, Creature)> = names
        .iter()
        .map(|a| -> Result<(String, Creature)> {
            let (name, scale) = a.split_once('@').unwrap_or((a, "1"));
            let kind: CreatureKind = name.parse()?;
            let scale: f64 = scale.parse().with_context(|| format!("scale of `{a}`"))?;
            Ok((a.clone(), Creature::new(kind, scale)?))
        })
        .collect::<Result<_>>()?;
    let mut stage = args.rig.config();
    if let Some(n) = args.cameras {
        stage.cameras = n;
    }
    if let Some((w, h)) = args.size {
        stage.width = w;
        stage.height = h;
    }
    let mut options = EvalOptions {
        frames: args.frames,
        stage,
        rig: args.rig.name().to_string(),
        ..EvalOptions::default()
    };
    options.process.skeleton =
        vocap::skeleton::SkeletonConfig::with_overrides(&args.sets).map_err(anyhow::Error::msg)?;
    let tmp = tempfile::tempdir()?;
    let work = args
        .work
        .clone()
        .unwrap_or_else(|| tmp.path().to_path_buf());
    println!(
        "{} creatures, {} frames at {} fps, rig {} ({} cameras at {}x{}), skeleton settings {:?}, {} at once",
        creatures.len(),
        options.frames,
        options.fps,
        options.rig,
        options.stage.cameras,
        options.stage.width,
        options.stage.height,
        args.sets,
        args.jobs.max(1)
    );

    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<ZooRun>>> = Mutex::new(vec![None; creatures.len()]);
    let failures: Mutex<Vec<String>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..args.jobs.max(1) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some((name, creature)) = creatures.get(i) else {
                        break;
                    };
                    match evaluate(creature, name, &options, &work) {
                        Ok(run) => {
                            eprintln!(
                                "  {name}: {:.1} s render, {:.1} s process",
                                run.synth_s, run.process_s
                            );
                            if let Ok(mut r) = results.lock() {
                                r[i] = Some(run);
                            }
                        }
                        Err(e) => {
                            eprintln!("  {name}: failed: {e}");
                            if let Ok(mut f) = failures.lock() {
                                f.push(format!("{name}: {e}"));
                            }
                        }
                    }
                }
            });
        }
    });
    let runs: Vec<ZooRun> = results
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a worker panicked"))?
        .into_iter()
        .flatten()
        .collect();
    let failed = failures
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a worker panicked"))?;
    print_rows(&runs);
    print_failures(&runs);
    let agg = aggregate(&runs, &options.rig);
    print_aggregate(&agg);
    for f in &failed {
        println!("FAILED {f}");
    }
    if !failed.is_empty() {
        println!(
            "{} of {} creatures failed and are not in the aggregate",
            failed.len(),
            creatures.len()
        );
    }
    if let Some(path) = &args.json {
        let doc = serde_json::json!({
            "format": "vocap.zoo-eval/1",
            "rig": options.rig,
            "frames": options.frames,
            "cameras": options.stage.cameras,
            "size": [options.stage.width, options.stage.height],
            "runs": runs,
            "aggregate": agg,
            "failed": failed,
        });
        std::fs::write(path, serde_json::to_string_pretty(&doc)?)
            .with_context(|| format!("writing {}", path.display()))?;
        println!("rows written to {}", path.display());
    }
    Ok(())
}

/// The main figures, one row per creature.
fn print_rows(runs: &[ZooRun]) {
    println!(
        "\n{:<12} {:>7} {:>7} {:>6} {:>8} {:>8} {:>8} {:>6} {:>6} {:>6} {:>6} {:>7} {:>7}",
        "creature",
        "|E|ok",
        "lenient",
        "K",
        "identity",
        "tip err",
        "tip<1r",
        "axis",
        "p95",
        "out",
        "out95",
        "synth s",
        "proc s"
    );
    for r in runs {
        let s = &r.score;
        println!(
            "{:<12} {:>6.1}% {:>6.1}% {:>3}/{:<2} {:>7.1}% {:>7.2}% {:>7.1}% {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>7.1} {:>7.1}{}",
            r.creature,
            100.0 * s.tip_count_fraction(),
            100.0 * s.tip_count_lenient as f64 / s.frames.max(1) as f64,
            s.k,
            s.true_k,
            100.0 * s.identity,
            100.0 * s.tip_error,
            100.0 * s.within_radius_fraction(),
            s.axis_mean,
            s.axis_p95,
            s.axis_outside_mean,
            s.axis_outside_p95,
            r.synth_s,
            r.process_s,
            if s.k_right() { "" } else { "  K off" }
        );
    }
}

/// The failure classes, one row per creature.
fn print_failures(runs: &[ZooRun]) {
    println!(
        "\nfailure classes: (1) extra limbs / flickering / missing; (2) frames with extra tips / extra tips / of them at the body;\n\
         (3) end-part tip nodes > 1 radius / on end-part limbs (limbs); (4) short-limb tips missed / visible (limbs), other tips missed;\n\
         (5) node-to-axis on the body chain / near junctions / along tip limbs"
    );
    println!(
        "{:<12} {:>9} {:>12} {:>14} {:>16} {:>20}",
        "creature", "(1)", "(2)", "(3)", "(4)", "(5)"
    );
    for r in runs {
        let f = &r.score.failures;
        println!(
            "{:<12} {:>3}/{}/{:<3} {:>4}/{}/{:<4} {:>5}/{}({}) {:>6}/{}({}) +{} {:>6.3}/{:.3}/{:.3}",
            r.creature,
            f.extra_limbs,
            f.flickering_limbs,
            f.missing_limbs,
            f.extra_tip_frames,
            f.extra_tips,
            f.extra_tips_at_body,
            f.end_part_far,
            f.end_part_tips,
            f.end_part_limbs,
            f.short_missed,
            f.short_visible,
            f.short_limbs,
            f.other_missed,
            f.axis_body,
            f.axis_junction,
            f.axis_limb
        );
    }
}

/// The aggregate and each target as PASS or MISS.
fn print_aggregate(a: &ZooAggregate) {
    println!(
        "\nall {} creatures, {} frames: |E_t| right {:.1}% (lenient {:.1}%), K right {} of {}, identity {:.1}%, tip error {:.2}%, \
         tip nodes within 1 radius {:.1}%, node-to-axis {:.3} mean {:.3} p95 (outside the body {:.3} / {:.3}), {:.1} s per creature",
        a.creatures,
        a.frames,
        100.0 * a.tip_count,
        100.0 * a.tip_count_lenient,
        a.k_right,
        a.creatures,
        100.0 * a.identity,
        100.0 * a.tip_error,
        100.0 * a.tips_within_radius,
        a.axis_mean,
        a.axis_p95,
        a.axis_outside_mean,
        a.axis_outside_p95,
        a.seconds_per_creature
    );
    println!(
        "  (1) extra limbs {} ({} flickering), missing {}; (2) extra tips {} ({} at the body); (3) end-part tips far {} of {}; \
         (4) short-limb tips missed {} of {}, other tips missed {}",
        a.extra_limbs,
        a.flickering_limbs,
        a.missing_limbs,
        a.extra_tips,
        a.extra_tips_at_body,
        a.end_part.1,
        a.end_part.0,
        a.short.1,
        a.short.0,
        a.other_missed
    );
    for t in &a.targets {
        println!(
            "  {} {:<44} {}",
            if t.pass { "PASS" } else { "MISS" },
            t.name,
            t.value
        );
    }
}
