//! `vocap calibrate wand|checkerboard` and `vocap synth --calibration
//! wand|checkerboard`: the command line of the calibrations (thesis 4.2); the
//! checkerboard's half is the submodule `checkerboard`. Argument parsing, progress and
//! reporting only: detection is `vocap::calib::detect`, the solve
//! `vocap::calib::solve`, the footage `vocap::source::synthetic::wand`.
//!
//! Outputs of `vocap calibrate wand ... --out DIR/NAME.toml`: the anipose
//! calibration `NAME.toml` (with `[metadata] error`), the report
//! `NAME.report.json` and the plot `NAME.png` beside it.

mod checkerboard;
mod floor;
mod plot;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::path::{Path, PathBuf};
use vocap::calib::MarkerKind;
use vocap::calib::detect::{CameraDetections, DetectConfig, WandDetector, detect_session};
use vocap::calib::solve::{WandOptions, WandSolution, WorldFrame, solve_wand};
use vocap::geometry::Camera;
use vocap::session::{Calibration, Session};
use vocap::source::synthetic::wand::{
    FootageReport, WandConfig, WandSynthOptions, synthesize_wand_session,
};

/// Calibration footage `vocap synth` can render instead of a creature.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Footage {
    /// A two-ball wand (50 mm and 25 mm balls, --wand-length apart) waved
    /// through the capture volume.
    Wand,
    /// A printed checkerboard (--board, default 9x6 inner corners of 5 cm)
    /// moved and turned through the capture volume.
    Checkerboard,
}

/// How the wand's two markers can be told apart (`--markers`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Markers {
    /// Markers of different sizes (the larger is marker A); the size is a
    /// hint, checked against the geometry.
    Sized,
    /// Two equal markers (Argus / easyWand style): identities come from
    /// continuity within each camera and epipolar geometry between them.
    Equal,
}

impl Markers {
    fn kind(self) -> MarkerKind {
        match self {
            Markers::Sized => MarkerKind::BySize,
            Markers::Equal => MarkerKind::Equal,
        }
    }
}

/// The calibration options of `vocap synth`.
#[derive(Args, Clone)]
pub struct FootageArgs {
    /// Render calibration footage instead of a creature: `wand` or
    /// `checkerboard`. The
    /// session's calibration.toml is then a perturbed PRIOR (about 1% focal
    /// length, 3 px principal point, 2 degrees, 5 cm); the truth goes to
    /// OUT.calibration-truth.toml and the wand's marker positions to
    /// OUT.truth.json. --creature, --scale, --empty-frames and
    /// --no-backgrounds do not apply.
    #[arg(long = "calibration", value_name = "KIND")]
    pub kind: Option<Footage>,
    /// Distance between the wand's two ball centres, metres.
    #[arg(long, default_value_t = 0.5, value_name = "L")]
    pub wand_length: f64,
    /// The wand's balls: `sized` (50 mm and 25 mm) or `equal` (two 50 mm
    /// balls, nothing in the image tells them apart; calibrate with
    /// `vocap calibrate wand --markers equal`).
    #[arg(long, value_enum, default_value_t = Markers::Sized, value_name = "KIND")]
    pub markers: Markers,
    /// The checkerboard of `--calibration checkerboard`: COLSxROWS:SQUARE
    /// (inner corners, square side in metres); asymmetric.
    #[arg(long, default_value = "9x6:0.05", value_name = "COLSxROWS:SQUARE", value_parser = checkerboard::parse_board)]
    pub board: vocap::calib::board::BoardSpec,
    /// Put world-frame marks in the footage, the synthetic stage's own
    /// frame (floor at z = 0): for the wand, frames 0, 1, 2 hold it lying
    /// flat with its centre at the origin, on +x and on +y (then
    /// `vocap calibrate wand --world wand-points:0,1,2`) and frame 3 shows
    /// the --board lying face up on the floor as below, without the wand
    /// (then `--world floor-board:3 --board ...`); for the
    /// checkerboard, frame 0 shows the board lying face up on the floor,
    /// first inner corner at the origin, columns along +x (then
    /// `--world floor-board:0`).
    #[arg(long)]
    pub floor_marks: bool,
}

/// `vocap calibrate ...`.
#[derive(Args)]
pub struct CalibrateArgs {
    #[command(subcommand)]
    command: CalibrateCommand,
}

#[derive(Subcommand)]
enum CalibrateCommand {
    /// Wand calibration: detect a two-marker wand's markers in every
    /// camera's frames, then bundle-adjust all cameras' extrinsics (and
    /// with --refine-intrinsics their intrinsics) and the wand's positions;
    /// the wand length fixes the scale. Writes the calibration (anipose
    /// format), NAME.report.json and NAME.png beside it, and prints the
    /// per-camera table.
    Wand(WandArgs),
    /// Checkerboard calibration (needs the cargo feature `opencv`): detect
    /// the board's inner corners in every image (OpenCV
    /// findChessboardCornersSB), solve each camera's intrinsics (OpenCV
    /// calibrateCamera, outlier views rejected), then the extrinsics from
    /// the board poses; with --intrinsics-only, SESSION may be a folder of
    /// images of one camera. Writes the calibration (anipose format),
    /// NAME.report.json (and NAME.png) beside it, and prints the tables.
    Checkerboard(checkerboard::CheckerboardArgs),
}

/// The world frame of a wand calibration (`--world`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum World {
    /// `first-camera`: the first calibrated camera's frame (anipose's
    /// convention).
    FirstCamera,
    /// `prior`: the prior calibration's frame, the solved rig moved rigidly
    /// onto the prior's camera centres.
    Prior,
    /// `wand-points:F1,F2,F3`: the wand's centre in frame F1 is the
    /// origin, in F2 a point on +x, in F3 a point in the xy-plane; z up
    /// toward the cameras.
    WandPoints([usize; 3]),
    /// `floor-board:FRAME`: a checkerboard (--board) lying on the floor in
    /// frame FRAME.
    FloorBoard(usize),
}

/// Parse `--world` of `vocap calibrate wand`.
pub fn parse_world(text: &str) -> Result<World, String> {
    let frame = |s: &str| {
        s.trim()
            .parse::<usize>()
            .map_err(|_| format!("`{s}` is not a frame index (a whole number)"))
    };
    match text.trim().split_once(':') {
        None if text.trim() == "first-camera" => Ok(World::FirstCamera),
        None if text.trim() == "prior" => Ok(World::Prior),
        Some(("floor-board", f)) => Ok(World::FloorBoard(frame(f)?)),
        Some(("wand-points", list)) => {
            let frames: Vec<usize> = list.split(',').map(frame).collect::<Result<_, _>>()?;
            let [a, b, c] = frames[..] else {
                return Err(format!(
                    "wand-points needs three frames (origin, +x, xy-plane), got {}",
                    frames.len()
                ));
            };
            if a == b || b == c || a == c {
                return Err(format!(
                    "wand-points:{a},{b},{c}: the three frames must differ"
                ));
            }
            Ok(World::WandPoints([a, b, c]))
        }
        _ => Err(format!(
            "`{text}`: expected first-camera, prior, wand-points:F1,F2,F3 or floor-board:FRAME"
        )),
    }
}

#[derive(Args)]
struct WandArgs {
    /// Session directory whose frames show the wand waved through the volume.
    session: PathBuf,
    /// Distance between the wand's two marker centres, session units.
    #[arg(long, allow_negative_numbers = true)]
    length: f64,
    /// The wand's markers: `sized` (of different sizes: the larger blob is
    /// taken as marker A, a hint the solver checks) or `equal` (two equal
    /// markers, Argus / easyWand style: their identities are tracked over
    /// time in each camera and matched between cameras by epipolar
    /// geometry).
    #[arg(long, value_enum, default_value_t = Markers::Sized, value_name = "KIND")]
    markers: Markers,
    /// Prior intrinsics (anipose calibration.toml; its rotation and
    /// translation are ignored); default: the session's own calibration.toml.
    #[arg(long, value_name = "FILE")]
    intrinsics: Option<PathBuf>,
    /// Also refine each camera's focal length, principal point and k1, k2.
    #[arg(long)]
    refine_intrinsics: bool,
    /// Flag cameras whose RMS reprojection error exceeds PX pixels (the
    /// thesis cut is 0.2); cameras above twice the rig's median are always
    /// flagged.
    #[arg(long, value_name = "PX", allow_negative_numbers = true)]
    max_rms: Option<f64>,
    /// Drop flagged cameras and cameras that never saw the wand, and solve
    /// again without them.
    #[arg(long)]
    exclude: bool,
    /// Output calibration file (anipose format); the report and plot go
    /// beside it as NAME.report.json and NAME.png.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Smallest whiteness (minimum of R, G, B) of a marker pixel, 8-bit.
    #[arg(long, default_value_t = 200)]
    threshold: u8,
    /// Fraction of the frames held out of the solve for the validation error.
    #[arg(long, default_value_t = 0.1, value_name = "FRACTION")]
    holdout: f64,
    /// World frame of the result: `first-camera` (its pose is the
    /// identity), `prior` (the prior calibration's frame, rigidly),
    /// `wand-points:F1,F2,F3` (the wand's centre in frame F1 is the origin,
    /// in F2 on +x, in F3 in the xy-plane; z = x cross y up toward the
    /// cameras; the plane of the three wand centres is z = 0) or
    /// `floor-board:FRAME` (needs --board and the `opencv` feature: a
    /// checkerboard lying printed face up on the floor in frame FRAME;
    /// origin at its first inner corner, x along its columns, z up toward
    /// the cameras). Frames are frame-set indices of the session.
    #[arg(long, default_value = "first-camera", value_name = "FRAME", value_parser = parse_world)]
    world: World,
    /// The floor board of `--world floor-board:FRAME`: COLSxROWS:SQUARE
    /// (inner corners, square side in session units).
    #[arg(long, value_name = "COLSxROWS:SQUARE", value_parser = checkerboard::parse_board)]
    board: Option<vocap::calib::board::BoardSpec>,
}

/// Dispatch `vocap calibrate`.
pub fn run(args: CalibrateArgs, quiet: bool) -> Result<()> {
    match args.command {
        CalibrateCommand::Wand(args) => wand(args, quiet),
        CalibrateCommand::Checkerboard(args) => checkerboard::run(args, quiet),
    }
}

/// `vocap synth --calibration KIND`.
pub fn synth(args: &super::SynthArgs, quiet: bool) -> Result<()> {
    match args.calibration.kind {
        Some(Footage::Checkerboard) => checkerboard::synth(args, quiet),
        _ => synth_wand(args, quiet),
    }
}

/// What `vocap synth --calibration KIND` does for every KIND around the
/// rendering `synthesize(on_frame)`: the frame count checked, the output
/// directory prepared (with --force an earlier synthetic session is
/// replaced, its true calibration beside it too), the progress bar and the
/// summary.
fn write_footage(
    args: &super::SynthArgs,
    quiet: bool,
    what: &str,
    synthesize: impl FnOnce(&dyn Fn(usize)) -> Result<FootageReport>,
) -> Result<()> {
    if args.stage.frames < 2 {
        bail!("--frames must be at least 2 for calibration footage");
    }
    super::prepare_out(&args.out, args.force)?;
    if args.force
        && let Some(path) = vocap::source::synthetic::wand::calibration_truth_path(&args.out)
    {
        let _ = std::fs::remove_file(path);
    }
    let bar = progress(quiet, args.stage.frames as u64, "rendering", "frame sets");
    let report = synthesize(&|n| bar.set_position(n as u64))
        .with_context(|| format!("writing synthetic {what} session {}", args.out.display()))?;
    bar.finish_and_clear();
    println!("{report}");
    Ok(())
}

/// `vocap synth --calibration wand`.
fn synth_wand(args: &super::SynthArgs, quiet: bool) -> Result<()> {
    let stage = &args.stage;
    let options = WandSynthOptions {
        frames: stage.frames,
        fps: stage.fps,
        stage: stage.stage_config()?,
        wand: WandConfig {
            length: args.calibration.wand_length,
            equal_markers: args.calibration.markers == Markers::Equal,
            ..WandConfig::default()
        },
        floor_marks: args.calibration.floor_marks,
        floor_board: args.calibration.floor_marks.then(|| {
            vocap::source::synthetic::checkerboard::CheckerboardConfig {
                spec: args.calibration.board,
                ..Default::default()
            }
        }),
        ..WandSynthOptions::default()
    };
    write_footage(args, quiet, "wand", |on_frame| {
        Ok(synthesize_wand_session(&options, &args.out, on_frame)?)
    })
}

fn progress(quiet: bool, len: u64, what: &str, unit: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{what} [{{bar:30}}] {{pos}}/{{len}} {unit} ({{eta}})"
        ))
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar
}

/// The files written beside the calibration `out`: `NAME.report.json`,
/// `NAME.png`.
fn beside_output(out: &Path) -> Result<(PathBuf, PathBuf)> {
    let stem = out
        .file_stem()
        .filter(|s| !s.is_empty())
        .ok_or_else(|| anyhow::anyhow!("--out {}: not a file name", out.display()))?
        .to_string_lossy()
        .into_owned();
    Ok((
        out.with_file_name(format!("{stem}.report.json")),
        out.with_file_name(format!("{stem}.png")),
    ))
}

/// One prior camera per session camera (manifest order): from `file`
/// (matched by name, image size checked) or the session's own calibration.
fn prior_cameras(session: &Session, file: Option<&Path>) -> Result<(Vec<Camera>, String)> {
    let (calibration, source) = match file {
        Some(path) => (Calibration::load(path)?, path.display().to_string()),
        None => {
            let own = session.root().join(vocap::session::CALIBRATION_FILE);
            let c = session.calibration().cloned().ok_or_else(|| {
                anyhow::anyhow!(
                    "{} has no {}: the wand calibration needs each camera's intrinsics; \
                     give --intrinsics FILE (an anipose calibration.toml, e.g. from a board)",
                    session.root().display(),
                    vocap::session::CALIBRATION_FILE
                )
            })?;
            (c, own.display().to_string())
        }
    };
    let mut cameras = Vec::with_capacity(session.camera_count());
    for mc in &session.manifest().cameras {
        let cam = calibration.camera(&mc.name).ok_or_else(|| {
            anyhow::anyhow!(
                "camera {}: no intrinsics in {source} (it has {})",
                mc.name,
                calibration
                    .cameras
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })?;
        if (cam.width, cam.height) != (mc.width, mc.height) {
            bail!(
                "camera {}: {source} has intrinsics for {}x{} images, the session's are {}x{}",
                mc.name,
                cam.width,
                cam.height,
                mc.width,
                mc.height
            );
        }
        cameras.push(cam.clone());
    }
    Ok((cameras, source))
}

/// `calibration.report.json`: what went in and what came out.
#[derive(Serialize)]
struct ReportFile<'a> {
    format: &'static str,
    method: &'static str,
    session: String,
    intrinsics_from: &'a str,
    wand_length: f64,
    refine_intrinsics: bool,
    max_rms_px: Option<f64>,
    detection: Detection<'a>,
    solve: &'a vocap::calib::report::CalibrationReport,
    excluded: &'a [String],
}

#[derive(Serialize)]
struct Detection<'a> {
    config: &'a DetectConfig,
    cameras: &'a [CameraDetections],
}

/// The per-camera detection table.
fn detection_table(cameras: &[CameraDetections]) -> String {
    let mut out = format!(
        "{:<12} {:>7} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}\n",
        "camera", "frames", "wand", "none", "one", "3+", "large", "dropped"
    );
    for c in cameras {
        out.push_str(&format!(
            "{:<12} {:>7} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}\n",
            c.camera,
            c.frames,
            c.detected,
            c.no_blob,
            c.one_blob,
            c.too_many,
            c.too_large,
            c.dropped
        ));
    }
    out
}

fn wand(args: WandArgs, quiet: bool) -> Result<()> {
    if !(args.length.is_finite() && args.length > 0.0) {
        bail!(
            "--length must be a positive length in session units (got {})",
            args.length
        );
    }
    if args.out.is_dir() {
        bail!(
            "--out {} is a directory; give the calibration file to write, e.g. {}/calibration.toml",
            args.out.display(),
            args.out.display()
        );
    }
    let (report_path, plot_path) = beside_output(&args.out)?;
    let options = WandOptions {
        refine_intrinsics: args.refine_intrinsics,
        max_rms: args.max_rms,
        exclude: args.exclude,
        holdout_fraction: args.holdout,
        world_frame: match args.world {
            World::FirstCamera | World::FloorBoard(_) => WorldFrame::FirstCamera,
            World::Prior => WorldFrame::Prior,
            World::WandPoints([origin, x_axis, xy_plane]) => WorldFrame::WandPoints {
                origin,
                x_axis,
                xy_plane,
            },
        },
        ..WandOptions::default()
    };
    options.validate()?;
    let floor_board = match (args.world, args.board) {
        (World::FloorBoard(frame), Some(spec)) => Some((frame, spec)),
        (World::FloorBoard(frame), None) => bail!(
            "--world floor-board:{frame} needs --board COLSxROWS:SQUARE, the board lying on the floor"
        ),
        _ => None,
    };
    if floor_board.is_some() && !cfg!(feature = "opencv") {
        bail!(
            "--world floor-board needs the board's corners, found by OpenCV: rebuild with \
             `cargo build --release --features opencv` (system packages libopencv-dev, clang, \
             libclang-dev), or use --world wand-points:F1,F2,F3"
        );
    }

    let session = Session::open(&args.session)?;
    match args.world {
        World::WandPoints(frames) => {
            for f in frames {
                require_frame(&session, f, "a wand point")?;
            }
        }
        World::FloorBoard(f) => require_frame(&session, f, "the floor board")?,
        World::FirstCamera | World::Prior => {}
    }
    let (prior, source) = prior_cameras(&session, args.intrinsics.as_deref())?;
    let detector = WandDetector::new(DetectConfig {
        threshold: args.threshold,
        markers: args.markers.kind(),
        ..DetectConfig::default()
    });
    let bar = progress(quiet, 0, "detecting", "frames");
    let footage = detect_session(&session, &detector, args.length, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    println!(
        "wand detection in {} ({} frame sets, threshold {}):",
        session.root().display(),
        footage.observations.frames.len(),
        args.threshold
    );
    print!("{}", detection_table(&footage.cameras));
    if !args.exclude {
        footage.require_every_camera()?;
    }
    footage.require_motion()?;

    let spinner = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new_spinner().with_message("bundle adjustment")
    };
    spinner.enable_steady_tick(std::time::Duration::from_millis(200));
    let solved = std::time::Instant::now();
    let mut solution: WandSolution = solve_wand(&footage.observations, &prior, &options)?;
    spinner.finish_and_clear();
    let solve_s = solved.elapsed().as_secs_f64();
    if let Some((frame, spec)) = floor_board {
        floor::to_floor_board(&session, &spec, frame, &mut solution.cameras)?;
    }

    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    solution.calibration().save(&args.out)?;
    let report = ReportFile {
        format: "vocap.calibration-report/1",
        method: "wand",
        session: session.root().display().to_string(),
        intrinsics_from: &source,
        wand_length: args.length,
        refine_intrinsics: args.refine_intrinsics,
        max_rms_px: args.max_rms,
        detection: Detection {
            config: detector.config(),
            cameras: &footage.cameras,
        },
        solve: &solution.report,
        excluded: &solution.excluded,
    };
    let json = serde_json::to_string_pretty(&report).context("serializing the report")?;
    std::fs::write(&report_path, json)
        .with_context(|| format!("writing {}", report_path.display()))?;
    let image = plot::render(&solution, &footage.observations, args.max_rms);
    image
        .save(&plot_path)
        .with_context(|| format!("writing {}", plot_path.display()))?;

    println!(
        "\nwand calibration ({:.2} s, world frame: {}):",
        solve_s,
        world_name(&args.world)
    );
    print!("{}", solution.report.table());
    if !solution.excluded.is_empty() {
        println!(
            "note: {} left out of {}; `vocap process` needs every session camera calibrated",
            solution.excluded.join(", "),
            args.out.display()
        );
    }
    if args.refine_intrinsics {
        warn_low_coverage(&solution.report);
    } else {
        eprintln!(
            "warning: the intrinsics (focal lengths, principal points, distortion) were kept from \
             {source}; any error in them moves the cameras (on the synthetic stage a prior 1.15% \
             off in focal length leaves the centres 23 mm off, 1 mm refined): give \
             --refine-intrinsics unless they come from a board calibration of these cameras"
        );
    }
    println!("  calibration        {}", args.out.display());
    println!("  report             {}", report_path.display());
    println!("  plot               {}", plot_path.display());
    Ok(())
}

/// Refined intrinsics are constrained only where a camera saw the wand:
/// below this coverage (of the 10 x 10 image grid) its distortion can
/// wander (k2 reached +1.04 at 18-31% on the synthetic stage) and its
/// centre with it (refined from markers on 26-57% of each image the
/// centres were 4.6 mm off, from 61-81% 1.2 mm).
const LOW_COVERAGE: f64 = 0.5;

/// Say which cameras refined their intrinsics from too little of the image.
fn warn_low_coverage(report: &vocap::calib::report::CalibrationReport) {
    let low: Vec<String> = report
        .cameras
        .iter()
        .filter(|c| c.coverage < LOW_COVERAGE)
        .map(|c| format!("{} ({:.0}%)", c.name, 100.0 * c.coverage))
        .collect();
    if !low.is_empty() {
        eprintln!(
            "warning: {} saw the wand on under {:.0}% of the image: refined intrinsics \
             (distortion most) are poorly constrained there; wave the wand over each camera's \
             whole field of view",
            low.join(", "),
            100.0 * LOW_COVERAGE
        );
    }
}

/// How the report line names the world frame.
fn world_name(world: &World) -> String {
    match world {
        World::FirstCamera => "the first camera".into(),
        World::Prior => "the prior calibration's".into(),
        World::WandPoints([a, b, c]) => format!("wand points in frames {a}, {b}, {c}"),
        World::FloorBoard(f) => format!("the floor board in frame {f}"),
    }
}

/// Refuse a `--world` frame beyond the session's frames before any work.
fn require_frame(session: &Session, frame: usize, what: &str) -> Result<()> {
    if frame >= session.frame_count() {
        bail!(
            "--world: frame {frame} ({what}) is not in {} (frames 0..{})",
            session.root().display(),
            session.frame_count()
        );
    }
    Ok(())
}
