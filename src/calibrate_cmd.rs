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
mod wand_spec;
mod world;

pub use wand_spec::{Markers, WandSpec, parse_wand};
pub use world::{World, parse_world};
use world::{require_frame, world_name};

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::path::{Path, PathBuf};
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
    /// A wand by its markers' positions along the rod, metres, from the
    /// large ball: `0,0.5` (two balls, as --wand-length 0.5) or three
    /// (`0,0.15,0.5`: three equal 50 mm balls in a line, the middle one
    /// 0.15 m from the first; the common optical mocap wand). Replaces
    /// --wand-length.
    #[arg(long, value_name = "POSITIONS", value_parser = parse_wand)]
    pub wand: Option<WandSpec>,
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

#[derive(Args)]
struct WandArgs {
    /// Session directory whose frames show the wand waved through the volume.
    session: PathBuf,
    /// Distance between the wand's two marker centres, session units
    /// (or give --wand).
    #[arg(long, allow_negative_numbers = true)]
    length: Option<f64>,
    /// The wand's markers' positions along the rod, session units, in
    /// order from marker 0: two (`0,0.5`, as --length 0.5) or three for a
    /// three-marker wand (`0,0.15,0.5`: the middle marker 0.15 from the
    /// first; identified by its place between the others, the ends by the
    /// spacing, and used in the bundle adjustment as a second known
    /// length). Three markers with the middle one at the centre leave the
    /// ends alike: they are then resolved as `--markers equal` does.
    #[arg(long, value_name = "POSITIONS", value_parser = parse_wand, conflicts_with = "length")]
    wand: Option<WandSpec>,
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
            length: args
                .calibration
                .wand
                .map_or(args.calibration.wand_length, |w| w.length),
            // A three-marker wand's balls are all alike, as mocap wands'.
            equal_markers: args.calibration.markers == Markers::Equal
                || args.calibration.wand.is_some_and(|w| w.middle.is_some()),
            middle: args.calibration.wand.and_then(|w| w.middle),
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
    /// A three-marker wand's middle marker, from marker 0, session units.
    #[serde(skip_serializing_if = "Option::is_none")]
    wand_middle: Option<f64>,
    /// What the detector's marker order meant to the solver.
    markers: vocap::calib::MarkerKind,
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

/// The per-camera detection table (with the three-marker wand's columns
/// `two` and `bent` when any camera counted such frames).
fn detection_table(cameras: &[CameraDetections]) -> String {
    let three = cameras.iter().any(|c| c.too_few + c.not_in_line > 0);
    let row = |cells: [String; 10]| {
        let mut line = format!(
            "{:<12} {:>7} {:>8} {:>8} {:>8} {:>8}",
            cells[0], cells[1], cells[2], cells[3], cells[4], cells[5]
        );
        if three {
            line.push_str(&format!(" {:>8} {:>8}", cells[6], cells[7]));
        }
        line.push_str(&format!(" {:>8} {:>8}\n", cells[8], cells[9]));
        line
    };
    let mut out = row([
        "camera", "frames", "wand", "none", "one", "many", "two", "bent", "large", "dropped",
    ]
    .map(String::from));
    for c in cameras {
        out.push_str(&row([
            c.camera.clone(),
            c.frames.to_string(),
            c.detected.to_string(),
            c.no_blob.to_string(),
            c.one_blob.to_string(),
            c.too_many.to_string(),
            c.too_few.to_string(),
            c.not_in_line.to_string(),
            c.too_large.to_string(),
            c.dropped.to_string(),
        ]));
    }
    out
}

fn wand(args: WandArgs, quiet: bool) -> Result<()> {
    let wand = match (args.wand, args.length) {
        (Some(spec), _) => spec,
        (None, Some(length)) => WandSpec {
            length,
            middle: None,
        },
        (None, None) => bail!(
            "give the wand: --length L (the distance between its two markers) or --wand \
             POSITIONS (its markers' positions along the rod, e.g. 0,0.15,0.5)"
        ),
    };
    if !(wand.length.is_finite() && wand.length > 0.0) {
        bail!(
            "--length must be a positive length in session units (got {})",
            wand.length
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
        middle_fraction: wand.middle_fraction(),
        ..DetectConfig::default()
    });
    let bar = progress(quiet, 0, "detecting", "frames");
    let footage = detect_session(&session, &detector, wand.length, &|done, total| {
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
        wand_length: wand.length,
        wand_middle: wand.middle,
        markers: footage.observations.markers,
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
