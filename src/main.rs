//! The `vocap` command line: argument parsing and reporting only; every
//! stage lives in the library.

mod calibrate_cmd;
mod capture_cmd;
mod export_cmd;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::Instant;
use vocap::pipeline::{
    ProcessOptions, ProcessReport, process_session, skeletonize_ply, write_skeleton,
};
use vocap::session::{Session, SessionSummary};
use vocap::skeleton::SkeletonConfig;
use vocap::source::synthetic::creature::CreatureKind;
use vocap::source::synthetic::stage::{Rig, StageConfig};
use vocap::source::synthetic::{SynthOptions, SynthReport, synthesize_session};

/// Markerless volumetric motion capture for any articulated creature.
///
/// vocap carves a subject's volume from synchronized cameras and extracts its
/// Spine (Brostow 2004). Start with `vocap demo`.
#[derive(Parser)]
#[command(name = "vocap", version, about, long_about)]
struct Cli {
    /// More log output (-v: info, -vv: debug, -vvv: trace). RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// Quieter: -q drops the progress bars and every log line below errors
    /// (the summary still prints); -qq also drops the summary on stdout,
    /// leaving only errors (`inspect` still prints its table: that is its
    /// output). The output files are written either way.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    quiet: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Try vocap on the built-in synthetic twenty-camera stage: render a
    /// creature into a session directory, replay it, print the summary.
    Demo(DemoArgs),
    /// Write a synthetic session (and its ground truth beside it).
    Synth(SynthArgs),
    /// Reconstruct every frame set of a session: segmentation -> carving ->
    /// surface -> skeleton -> Spine -> articulated skeleton; writes
    /// skeletons/<i>.json, spine.json, articulated.json and report.json (and meshes/<i>.ply with --save-meshes).
    Process(ProcessArgs),
    /// Fit the articulated skeleton (rigid bones of constant length, joint
    /// centres, hinge or ball joints) to a processed session's Spine
    /// (DIR/spine.json); writes DIR/articulated.json.
    Articulate(export_cmd::ArticulateArgs),
    /// Export a processed session for other tools: the articulated
    /// skeleton (DIR/articulated.json) as BVH (Blender, MotionBuilder),
    /// glTF binary (3D viewers), TRC or C3D joint centres (OpenSim,
    /// biomechanics); or the Spine's nodes (DIR/spine.json, `*-nodes`).
    Export(export_cmd::ExportArgs),
    /// The skeleton of one mesh (a PLY file): limb tips, level-set rings,
    /// merged tree (thesis 3.2); writes docs/FORMATS.md skeletons/<i>.json.
    Skeleton(SkeletonArgs),
    /// Print a session's summary: cameras, resolution, frames present,
    /// missing and dropped by the driver per camera, calibration RMS,
    /// capture volume.
    Inspect(InspectArgs),
    /// Calibrate the cameras from a session's footage (wand: bundle
    /// adjustment of a two-marker wand waved through the volume).
    Calibrate(calibrate_cmd::CalibrateArgs),
    /// Run the live service on a replayed session or the synthetic stage:
    /// per-camera capture threads, sync, workers, optional recording, HTTP
    /// status (GET /status, /metrics); a summary table when it stops.
    Capture(Box<capture_cmd::CaptureArgs>),
}

/// What the synthetic stage renders (shared by `demo` and `synth`).
#[derive(Args, Clone)]
struct StageArgs {
    /// Creature: starfish (5 arms), quadruped (camel-like: 4 legs, neck and
    /// head, a hump that is not a limb), biped (arms punch and tuck: 4 or 5
    /// tips) or tarantula (8 legs, 2 pedipalps, abdomen: 11 tips, ~12 cm
    /// across; try --scale 3). zoo:SEED (e.g. zoo:17) draws a random
    /// creature from the seed, the same one every time: a 1-4 segment body
    /// with optional humps, bellies, rumps or chests, 2-12 legs, arms,
    /// tails, necks with heads and palps, 10 cm to 2 m, on a stage scaled
    /// to fit it; its limbs, lengths and radii are printed.
    #[arg(long, default_value = "quadruped")]
    creature: CreatureKind,
    /// Number of frame sets to render.
    #[arg(long, default_value_t = 60)]
    frames: usize,
    /// Camera rig: stage20 (the thesis' ring of 20 cameras at 640x480) or
    /// sparse12 (12 cameras at 720x540 unevenly placed on one side of the
    /// volume, like a real lab's calibration).
    #[arg(long, default_value = "stage20")]
    rig: Rig,
    /// Number of cameras (default: the rig's, 20 or 12).
    #[arg(long)]
    cameras: Option<usize>,
    /// Image size WIDTHxHEIGHT in pixels (default: the rig's, 640x480 or
    /// 720x540).
    #[arg(long, value_parser = vocap::source::synthetic::stage::parse_size)]
    size: Option<(u32, u32)>,
    /// Enlarge the creature by this factor (e.g. 3 for a tarantula you can see).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    scale: f64,
    /// Frames per second of the session.
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// Render the empty stage for the first N frames (listed as the
    /// session's empty_frames; their median is a background).
    #[arg(long, default_value_t = 0, value_name = "N")]
    empty_frames: usize,
    /// Do not write the clean plates background/<cam>.png.
    #[arg(long)]
    no_backgrounds: bool,
    /// Random seed of cameras, clutter and noise (same seed, same session).
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

#[derive(Args)]
struct DemoArgs {
    #[command(flatten)]
    stage: StageArgs,
    #[command(flatten)]
    volume: VolumeArgs,
    #[command(flatten)]
    levels: LevelsArg,
    /// Session directory to write (default: <temp>/vocap-demo-<user>,
    /// replaced by the next demo; the results go to <OUT>-out).
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args)]
struct SynthArgs {
    #[command(flatten)]
    stage: StageArgs,
    /// Session directory to create; the truth goes to <OUT>.truth.json.
    #[arg(long)]
    out: PathBuf,
    /// Replace OUT if it already exists.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    calibration: calibrate_cmd::FootageArgs,
}

/// Settings of the volume stages (shared by `process` and `demo`).
#[derive(Args, Clone)]
struct VolumeArgs {
    /// Foreground where a pixel's largest per-channel difference to the
    /// background exceeds this (8-bit levels; thesis 4.2 used 20).
    #[arg(long, default_value_t = 20)]
    threshold: u8,
    /// Voxels along the longest side of the first frame's bounding volume
    /// (8 to 512); fixes the session's voxel size.
    #[arg(long, default_value_t = 128)]
    resolution: usize,
    /// Voxel edge in session units instead of --resolution (fixed for the
    /// whole session, so meshes are comparable).
    #[arg(long, allow_negative_numbers = true)]
    voxel: Option<f64>,
    /// Let this many cameras disagree before a voxel is carved away
    /// (segmentation errors, occlusion by handlers).
    #[arg(long, default_value_t = 0)]
    tolerate: usize,
    /// Leave out cameras that carve away more of the voxels all others
    /// keep than 3x the rig's median (at least 2%): miscalibrated or badly
    /// segmented.
    #[arg(long)]
    exclude_inconsistent: bool,
}

impl VolumeArgs {
    fn options(&self, save_meshes: bool) -> Result<ProcessOptions> {
        if !(8..=512).contains(&self.resolution) {
            bail!("--resolution must be 8 to 512 (got {})", self.resolution);
        }
        if let Some(v) = self.voxel
            && !(v > 0.0 && v.is_finite())
        {
            bail!("--voxel must be a positive length in session units (got {v})");
        }
        let mut options = ProcessOptions {
            save_meshes,
            exclude_inconsistent: self.exclude_inconsistent,
            ..ProcessOptions::default()
        };
        options.segment.threshold = self.threshold;
        options.carve.resolution = self.resolution;
        options.carve.voxel = self.voxel;
        options.carve.tolerate = self.tolerate;
        Ok(options)
    }
}

/// Settings of the skeleton stage (shared by `process`, `demo` and
/// `skeleton`).
#[derive(Args, Clone)]
struct LevelsArg {
    /// Geodesic level sets per limb tip (3 to 1000; the thesis used 30, and
    /// 100 for the camel). Default: chosen from the mesh density so a level
    /// set is at least ~2 edges wide.
    #[arg(long, value_name = "N")]
    levels: Option<usize>,
}

impl LevelsArg {
    fn config(&self) -> Result<SkeletonConfig> {
        let config = SkeletonConfig {
            levels: self.levels,
            ..SkeletonConfig::default()
        };
        // Refuse out-of-range values before any work is done.
        vocap::skeleton::Skeletonizer::new(config.clone()).map_err(|_| {
            anyhow::anyhow!(
                "--levels must be between 3 and 1000 (got {})",
                self.levels.unwrap_or(0)
            )
        })?;
        Ok(config)
    }
}

#[derive(Args)]
struct SkeletonArgs {
    /// The mesh: a PLY file (binary little-endian or ASCII, triangles or
    /// polygons), e.g. a meshes/<i>.ply of `vocap process --save-meshes`.
    mesh: PathBuf,
    /// Skeleton file to write (JSON, docs/FORMATS.md skeletons/<i>.json).
    #[arg(long)]
    out: PathBuf,
    /// Frame index written into the skeleton.
    #[arg(long, default_value_t = 0)]
    frame: usize,
    #[command(flatten)]
    levels: LevelsArg,
}

#[derive(Args)]
struct ProcessArgs {
    /// Session directory (holding session.toml and calibration.toml).
    session: PathBuf,
    /// Output directory (created): spine.json, articulated.json,
    /// skeletons/, report.json, and meshes/ with --save-meshes.
    #[arg(long)]
    out: PathBuf,
    /// Write every frame's surface as meshes/<i>.ply (binary PLY).
    #[arg(long)]
    save_meshes: bool,
    #[command(flatten)]
    volume: VolumeArgs,
    #[command(flatten)]
    levels: LevelsArg,
}

#[derive(Args)]
struct InspectArgs {
    /// Session directory (holding session.toml).
    session: PathBuf,
}

fn main() {
    let cli = Cli::parse();
    // Every frame frees and allocates the same large buffers: keep them
    // (vocap::memory).
    vocap::memory::retain_freed_memory();
    // Commands that print a report end quietly when their reader goes away
    // (`vocap inspect S | head`) instead of panicking on the broken pipe:
    // the default SIGPIPE action, as for any Unix tool. Not for capture,
    // whose recording must outlive a closed terminal pipe.
    #[cfg(unix)]
    if !matches!(cli.command, Command::Capture(_)) {
        // SAFETY: setting a signal's disposition to the default before any
        // thread is started; no handler runs Rust code.
        unsafe {
            libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        }
    }
    let quiet = cli.quiet > 0;
    init_logging(cli.verbose, quiet);
    let silenced = if cli.quiet >= 2 && !matches!(cli.command, Command::Inspect(_)) {
        silence_stdout()
    } else {
        Ok(())
    };
    if let Err(e) = silenced {
        eprintln!("error: {}", one_line(&e));
        std::process::exit(1);
    }
    let result = match cli.command {
        Command::Demo(args) => demo(args, quiet),
        Command::Synth(args) => synth(args, quiet),
        Command::Process(args) => process(args, quiet),
        Command::Skeleton(args) => skeleton(&args),
        Command::Inspect(args) => inspect(&args.session),
        Command::Articulate(args) => export_cmd::articulate(&args, quiet),
        Command::Export(args) => export_cmd::export(args, quiet),
        Command::Calibrate(args) => calibrate_cmd::run(args, quiet),
        Command::Capture(args) => capture_cmd::capture(*args, quiet),
    };
    if let Err(e) = result {
        eprintln!("error: {}", one_line(&e));
        std::process::exit(1);
    }
}

/// The error and its causes on one line, leaving out a cause whose text the
/// message already quotes (library errors often include their source).
fn one_line(e: &anyhow::Error) -> String {
    let mut line = e.to_string();
    for cause in e.chain().skip(1) {
        let cause = cause.to_string();
        if !line.contains(&cause) {
            line.push_str(": ");
            line.push_str(&cause);
        }
    }
    line
}

/// `-qq`: the commands' summaries on stdout go to /dev/null; errors
/// (stderr) still show.
#[cfg(unix)]
fn silence_stdout() -> Result<()> {
    use std::io::Write;
    use std::os::fd::AsRawFd;
    let null = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/null")
        .context("opening /dev/null for -qq")?;
    let _ = std::io::stdout().flush();
    // SAFETY: both descriptors are open (`null` until the end of this
    // function); dup2 only makes descriptor 1 a copy of it.
    if unsafe { libc::dup2(null.as_raw_fd(), libc::STDOUT_FILENO) } < 0 {
        bail!(
            "-qq: cannot redirect stdout: {}",
            std::io::Error::last_os_error()
        );
    }
    Ok(())
}

/// `-qq` elsewhere: summaries are printed as with `-q`.
#[cfg(not(unix))]
fn silence_stdout() -> Result<()> {
    Ok(())
}

fn init_logging(verbose: u8, quiet: bool) {
    let level = match (quiet, verbose) {
        (true, _) => "error",
        (false, 0) => "warn",
        (false, 1) => "info",
        (false, 2) => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(format!("vocap={level},warn")));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .compact()
        .init();
}

impl StageArgs {
    /// The synthetic stage these options describe, after checking the
    /// camera count (2..=64) and the frame rate (shared by `synth` and
    /// `synth --calibration wand`).
    fn stage_config(&self) -> Result<StageConfig> {
        let rig = self.rig.config();
        let cameras = self.cameras.unwrap_or(rig.cameras);
        if !(2..=64).contains(&cameras) {
            bail!("--cameras must be between 2 and 64 (got {cameras})");
        }
        let (width, height) = self.size.unwrap_or((rig.width, rig.height));
        if !(self.fps > 0.0 && self.fps.is_finite()) {
            bail!("--fps must be a positive number (got {})", self.fps);
        }
        Ok(StageConfig {
            cameras,
            width,
            height,
            seed: self.seed,
            ..rig
        })
    }
}

fn synth_options(stage: &StageArgs) -> Result<SynthOptions> {
    if stage.frames == 0 {
        bail!("--frames must be at least 1");
    }
    let stage_config = stage.stage_config()?;
    if !(stage.scale > 0.0 && stage.scale.is_finite()) {
        bail!("--scale must be a positive number (got {})", stage.scale);
    }
    Ok(SynthOptions {
        creature: stage.creature,
        scale: stage.scale,
        frames: stage.frames,
        fps: stage.fps,
        stage: stage_config,
        empty_frames: stage.empty_frames,
        backgrounds: !stage.no_backgrounds,
    })
}

fn synth(args: SynthArgs, quiet: bool) -> Result<()> {
    if args.calibration.kind.is_some() {
        return calibrate_cmd::synth(&args, quiet);
    }
    let options = synth_options(&args.stage)?;
    prepare_out(&args.out, args.force)?;
    let report = synthesize(&options, &args.out, quiet)?;
    if let Some(spec) = &report.zoo {
        println!("{spec}");
    }
    println!("{report}");
    println!("{}", report.outputs());
    Ok(())
}

/// Refuse to overwrite an existing path unless asked to; with `force`,
/// replace it only when it is a synthetic session (see
/// [`remove_synthetic_session`]).
fn prepare_out(out: &Path, force: bool) -> Result<()> {
    if out.exists() {
        if !force {
            bail!(
                "{} already exists; choose another --out (or --force to replace a synthetic session there)",
                out.display()
            );
        }
        remove_synthetic_session(out)?;
    }
    Ok(())
}

/// Delete `dir` and its truth file, but only when it is a session that
/// vocap synthesized (manifest name `synthetic-*`): never a recording,
/// never another directory, never the working directory or its parents.
fn remove_synthetic_session(dir: &Path) -> Result<()> {
    if !dir.is_dir() {
        bail!(
            "{} exists and is not a directory; choose another --out",
            dir.display()
        );
    }
    let target = dir
        .canonicalize()
        .with_context(|| format!("resolving {}", dir.display()))?;
    let cwd = std::env::current_dir()
        .and_then(|c| c.canonicalize())
        .context("resolving the working directory")?;
    if cwd.starts_with(&target) {
        bail!(
            "refusing to replace {}: it is the working directory or one of its parents",
            dir.display()
        );
    }
    let manifest = dir.join(vocap::session::MANIFEST_FILE);
    let name = vocap::session::SessionManifest::load(&manifest)
        .map(|m| m.session.name)
        .map_err(|_| {
            anyhow::anyhow!(
                "{} exists and is not a vocap session; choose another --out",
                dir.display()
            )
        })?;
    if !name.starts_with("synthetic-") {
        bail!(
            "{} holds the session `{name}`, not a synthetic one; vocap replaces only synthetic sessions, choose another --out",
            dir.display()
        );
    }
    std::fs::remove_dir_all(&target).with_context(|| format!("removing {}", dir.display()))?;
    if let Some(truth) = vocap::source::synthetic::recording::truth_path(&target) {
        let _ = std::fs::remove_file(truth);
    }
    Ok(())
}

/// Run the synthesis with a progress bar (unless quiet).
fn synthesize(options: &SynthOptions, out: &Path, quiet: bool) -> Result<SynthReport> {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        let bar = ProgressBar::new(options.frames as u64);
        bar.set_style(
            ProgressStyle::with_template("rendering [{bar:30}] {pos}/{len} frame sets ({eta})")
                .expect("valid template")
                .progress_chars("=> "),
        );
        bar
    };
    let report = synthesize_session(options, out, &|n| bar.set_position(n as u64))
        .with_context(|| format!("writing synthetic session {}", out.display()))?;
    bar.finish_and_clear();
    Ok(report)
}

/// Where the demo writes its processing output: `<session>-out` beside it.
fn processed_dir(session: &Path) -> Result<PathBuf> {
    vocap::source::synthetic::recording::beside(session, "-out")
        .ok_or_else(|| anyhow::anyhow!("{} cannot hold a session", session.display()))
}

/// Run the volume stages with a progress bar (unless quiet).
fn run_process(
    session: Session,
    options: &ProcessOptions,
    out: &Path,
    quiet: bool,
) -> Result<ProcessReport> {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        let bar = ProgressBar::new(0);
        bar.set_style(
            ProgressStyle::with_template("processing [{bar:30}] {pos}/{len} frame sets ({eta})")
                .expect("valid template")
                .progress_chars("=> "),
        );
        bar
    };
    let report = process_session(session, options, out, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    Ok(report)
}

fn process(args: ProcessArgs, quiet: bool) -> Result<()> {
    let mut options = args.volume.options(args.save_meshes)?;
    options.skeleton = args.levels.config()?;
    let session = Session::open(&args.session)?;
    session.require_calibration()?;
    let report = run_process(session, &options, &args.out, quiet)?;
    println!("{report}");
    println!(
        "  report             {}\n  skeletons          {}",
        args.out.join("report.json").display(),
        args.out.join("skeletons").display()
    );
    if args.save_meshes {
        println!("  meshes             {}", args.out.join("meshes").display());
    }
    Ok(())
}

fn skeleton(args: &SkeletonArgs) -> Result<()> {
    let config = args.levels.config()?;
    let out = skeletonize_ply(&args.mesh, &config, args.frame)?;
    write_skeleton(&args.out, &out.skeleton)?;
    let s = &out.skeleton;
    let t = &out.timings;
    println!(
        "skeleton of {}: {} limb tips, {} nodes, {} edges, {} level sets per tip",
        args.mesh.display(),
        s.tips.len(),
        s.nodes.len(),
        s.edges.len(),
        out.levels
    );
    if !s.flags.is_empty() {
        let flags: Vec<String> = s
            .flags
            .iter()
            .map(|f| {
                serde_json::to_string(f)
                    .unwrap_or_default()
                    .replace('"', "")
            })
            .collect();
        println!(
            "  repaired           {} (genus {}, {} components dropped)",
            flags.join(", "),
            out.genus,
            out.components_dropped
        );
    }
    println!(
        "  time               {:.1} ms (graph {:.1}, tips {:.1}, per-tip {:.1}, merge {:.1})",
        t.graph_ms + t.tips_ms + t.per_tip_ms + t.merge_ms,
        t.graph_ms,
        t.tips_ms,
        t.per_tip_ms,
        t.merge_ms
    );
    println!("  written            {}", args.out.display());
    Ok(())
}

fn inspect(dir: &Path) -> Result<()> {
    let session = Session::open(dir)?;
    println!("{}", SessionSummary::new(&session));
    Ok(())
}

fn demo(args: DemoArgs, quiet: bool) -> Result<()> {
    let started = Instant::now();
    let options = synth_options(&args.stage)?;
    let out = args.out.unwrap_or_else(default_demo_dir);
    if out.exists() {
        // A previous demo (a synthetic session) is replaced; nothing else.
        remove_synthetic_session(&out)?;
    }
    println!(
        "vocap demo: a synthetic {} on a {}-camera stage at {}x{}, {} frames",
        options.creature,
        options.stage.cameras,
        options.stage.width,
        options.stage.height,
        options.frames
    );
    let report = synthesize(&options, &out, quiet)?;
    if let Some(spec) = &report.zoo {
        println!("{spec}");
    }

    let session = Session::open(&out)?;
    println!("\n{}", SessionSummary::new(&session));

    // The volume stages on the replayed session.
    let processed = processed_dir(&out)?;
    if processed.join("report.json").is_file() {
        // A previous demo's output: ours to replace.
        std::fs::remove_dir_all(&processed)
            .with_context(|| format!("removing {}", processed.display()))?;
    } else if processed.exists() {
        bail!(
            "{} exists and is not a vocap output; choose another --out",
            processed.display()
        );
    }
    let mut volume = args.volume.options(true)?;
    volume.skeleton = args.levels.config()?;
    let processing = run_process(session, &volume, &processed, quiet)?;

    println!("\n{report}");
    println!("\n{processing}");
    println!(
        "\n{}\n  (truth: {})",
        processing.tip_chart(),
        report.tip_histogram()
    );
    println!(
        "\n  total              {:>7.2} s",
        started.elapsed().as_secs_f64()
    );
    println!("\nProduced\n{}", report.outputs());
    println!(
        "  report             {}\n  meshes             {} ({} PLY files)\n  skeletons          {}\n  spine              {}",
        processed.join("report.json").display(),
        processed.join("meshes").display(),
        processing.meshes(),
        processed.join("skeletons").display(),
        if processing.spine.is_some() {
            processed.join("spine.json").display().to_string()
        } else {
            "none (see the warnings above)".to_string()
        }
    );
    let vocap = invoked_as();
    println!(
        "\nNext: `{vocap} inspect {}` shows this table again; `{vocap} skeleton {} --out skel.json` skeletonizes one mesh; `{vocap} export {} --format bvh` writes the articulated skeleton for Blender (`--format trc` or `c3d` for OpenSim and biomechanics tools, `gltf` for 3D viewers, `bvh-nodes` for the Spine's nodes).",
        out.display(),
        processed.join("meshes").join("000000.ply").display(),
        processed.display()
    );
    Ok(())
}

/// The demo's default session directory: `vocap-demo-<user>` in the
/// temporary directory, so two users of one machine do not replace each
/// other's demo.
fn default_demo_dir() -> PathBuf {
    let user = ["USER", "LOGNAME", "USERNAME"]
        .iter()
        .find_map(|v| std::env::var(v).ok())
        .filter(|u| {
            !u.is_empty()
                && u.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "._-".contains(c))
        })
        .unwrap_or_else(|| "user".to_string());
    std::env::temp_dir().join(format!("vocap-demo-{user}"))
}

/// How to run this binary again, for the hints printed after a command:
/// `vocap` when the running binary is the one on PATH, else its full path
/// (e.g. `target/release/vocap` after `cargo run --release`).
fn invoked_as() -> String {
    let Ok(exe) = std::env::current_exe().and_then(|e| e.canonicalize()) else {
        return "vocap".to_string();
    };
    let on_path = std::env::var_os("PATH").is_some_and(|p| {
        std::env::split_paths(&p).any(|d| {
            d.join("vocap")
                .canonicalize()
                .is_ok_and(|found| found == exe)
        })
    });
    if on_path {
        "vocap".to_string()
    } else {
        exe.display().to_string()
    }
}
