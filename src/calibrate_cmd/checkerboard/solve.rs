//! The OpenCV half of `vocap calibrate checkerboard`: detect, intrinsics
//! per camera, extrinsics, outputs.

use super::{BoardWorld, CheckerboardArgs, Method};
use crate::calibrate_cmd::{beside_output, plot, progress};
use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;
use vocap::calib::board::{BoardObservations, BoardOptions, BoardSolution, BoardSpec, solve_board};
use vocap::calib::board_detect::{
    BoardFootage, CameraBoardDetections, detect_board_folder, detect_board_session,
};
use vocap::calib::opencv::{
    FinderConfig, FinderMethod, IntrinsicsConfig, IntrinsicsReport, IntrinsicsSolution,
    OpencvCornerFinder, calibrate_intrinsics,
};
use vocap::geometry::Camera;
use vocap::session::{Calibration, CalibrationMetadata, Session};

/// `NAME.report.json` of a checkerboard calibration.
#[derive(Serialize)]
struct ReportFile<'a> {
    format: &'static str,
    method: &'static str,
    source: String,
    board: Board,
    finder: &'a FinderConfig,
    intrinsics_config: &'a IntrinsicsConfig,
    detection: &'a [CameraBoardDetections],
    intrinsics: Vec<&'a IntrinsicsReport>,
    /// Cameras left out, with why.
    left_out: &'a [(String, String)],
}

#[derive(Serialize)]
struct Board {
    cols: usize,
    rows: usize,
    square: f64,
}

/// Run `vocap calibrate checkerboard`.
pub fn run(args: CheckerboardArgs, quiet: bool) -> Result<()> {
    if args.out.is_dir() {
        bail!(
            "--out {} is a directory; give the calibration file to write, e.g. {}/calibration.toml",
            args.out.display(),
            args.out.display()
        );
    }
    if !(args.outlier_factor.is_finite() && args.outlier_factor >= 1.0) {
        bail!(
            "--outlier-factor must be at least 1 (got {})",
            args.outlier_factor
        );
    }
    let (report_path, plot_path) = beside_output(&args.out)?;
    let finder = OpencvCornerFinder::new(FinderConfig {
        method: match args.method {
            Method::Sb => FinderMethod::Sb,
            Method::Classic => FinderMethod::Classic,
        },
        super_resolution: args.upsample,
        ..FinderConfig::default()
    });
    let spec = args.board;
    let is_session = args.session.join(vocap::session::MANIFEST_FILE).is_file();
    let bar = progress(quiet, 0, "detecting", "images");
    let on_progress = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let footage: BoardFootage = if is_session {
        let session = Session::open(&args.session)?;
        if let BoardWorld::FloorBoard(frame) = args.world {
            crate::calibrate_cmd::require_frame(&session, frame, "the floor board")?;
        }
        detect_board_session(&session, &spec, &finder, &on_progress)?
    } else if args.session.is_dir() {
        if !args.intrinsics_only {
            bail!(
                "{} is a folder of images, not a session (no {}): a folder holds one camera, \
                 so only its intrinsics can be solved; add --intrinsics-only",
                args.session.display(),
                vocap::session::MANIFEST_FILE
            );
        }
        let name = args.camera.clone().unwrap_or_else(|| {
            std::path::absolute(&args.session)
                .ok()
                .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
                .unwrap_or_else(|| "cam0".to_string())
        });
        detect_board_folder(&args.session, &name, &spec, &finder, &on_progress)?
    } else {
        bail!(
            "{} is neither a session directory nor a folder of images",
            args.session.display()
        );
    };
    bar.finish_and_clear();
    println!(
        "checkerboard detection in {} ({}x{} inner corners, {:?} finder):",
        args.session.display(),
        spec.cols,
        spec.rows,
        finder.config().method
    );
    print!("{}", footage.table());
    if footage.cameras.iter().all(|c| c.detected == 0) {
        bail!(
            "no {}x{} board found in any image of {} ({} cameras): check that --board gives \
             the INNER corners per row and column and that the whole board is in view",
            spec.cols,
            spec.rows,
            args.session.display(),
            footage.cameras.len()
        );
    }

    // Intrinsics per camera (cameras in parallel).
    let config = IntrinsicsConfig {
        outlier_factor: args.outlier_factor,
        fix_k3: args.fix_k3,
        square_pixels: args.square_pixels,
        ..IntrinsicsConfig::default()
    };
    let object = spec.object_points();
    let results: Vec<(String, Result<IntrinsicsSolution, String>)> = footage
        .cameras
        .par_iter()
        .map(|c| {
            let result = if c.detected == 0 {
                Err("no board found in any of its images".to_string())
            } else {
                calibrate_intrinsics(&c.camera, c.image_size, &object, &c.views, &config)
                    .map_err(|e| e.to_string())
            };
            (c.camera.clone(), result)
        })
        .collect();
    let mut left_out: Vec<(String, String)> = Vec::new();
    let mut solved: Vec<IntrinsicsSolution> = Vec::new();
    for (name, result) in results {
        match result {
            Ok(s) => solved.push(s),
            Err(why) => {
                tracing::warn!("camera {name} left out: {why}");
                left_out.push((name, why));
            }
        }
    }
    if solved.is_empty() {
        bail!(
            "no camera's intrinsics could be solved: {}",
            left_out
                .iter()
                .map(|(n, w)| format!("camera {n}: {w}"))
                .collect::<Vec<_>>()
                .join("; ")
        );
    }
    println!(
        "\nintrinsics (OpenCV calibrateCamera, k1 k2 p1 p2 {}{}):",
        if args.fix_k3 { "and k3 = 0" } else { "k3" },
        if args.square_pixels { ", fx = fy" } else { "" }
    );
    println!("{}", IntrinsicsReport::header());
    for s in &solved {
        println!("{}", s.report.row());
    }
    let source = args.session.display().to_string();
    if args.intrinsics_only {
        let cameras: Vec<Camera> = solved.iter().map(|s| s.camera.clone()).collect();
        let error = rig_rms(&solved, object.len());
        write_calibration(&args.out, cameras, error)?;
        let report = ReportFile {
            format: "vocap.calibration-report/1",
            method: "checkerboard-intrinsics",
            source,
            board: board(&spec),
            finder: finder.config(),
            intrinsics_config: &config,
            detection: &footage.cameras,
            intrinsics: solved.iter().map(|s| &s.report).collect(),
            left_out: &left_out,
        };
        write_json(&report_path, &report)?;
        print_left_out(&left_out, &args.out);
        println!("  calibration        {}", args.out.display());
        println!("  report             {}", report_path.display());
        return Ok(());
    }

    // Extrinsics from the board poses, with the OpenCV intrinsics.
    let obs_all = footage.observations();
    let keep: Vec<usize> = obs_all
        .cameras
        .iter()
        .enumerate()
        .filter(|(_, n)| solved.iter().any(|s| &s.camera.name == *n))
        .map(|(i, _)| i)
        .collect();
    let obs = BoardObservations {
        cameras: keep.iter().map(|&i| obs_all.cameras[i].clone()).collect(),
        image_sizes: keep.iter().map(|&i| obs_all.image_sizes[i]).collect(),
        // The views OpenCV's intrinsics kept: the refinement and OpenCV
        // work from the same detections.
        views: keep
            .iter()
            .map(|&i| {
                let kept = &solved
                    .iter()
                    .find(|s| s.camera.name == obs_all.cameras[i])
                    .expect("solved camera")
                    .kept;
                obs_all.views[i]
                    .iter()
                    .filter(|v| kept.contains(&v.frame))
                    .cloned()
                    .collect()
            })
            .collect(),
    };
    let intrinsics: Vec<Camera> = obs
        .cameras
        .iter()
        .map(|n| {
            solved
                .iter()
                .find(|s| &s.camera.name == n)
                .expect("solved camera")
                .camera
                .clone()
        })
        .collect();
    let options = BoardOptions {
        refine_intrinsics: args.refine_intrinsics,
        square_pixels: args.square_pixels,
        max_rms: args.max_rms,
        exclude: args.exclude,
        home_frame: match args.world {
            BoardWorld::Board => None,
            BoardWorld::FloorBoard(frame) => Some(frame),
        },
        floor: matches!(args.world, BoardWorld::FloorBoard(_)),
        ..BoardOptions::default()
    };
    options.validate()?;
    let spinner = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new_spinner().with_message("bundle adjustment")
    };
    spinner.enable_steady_tick(std::time::Duration::from_millis(200));
    let started = std::time::Instant::now();
    let solution: BoardSolution = solve_board(&obs, &spec, Some(&intrinsics), &options)?;
    spinner.finish_and_clear();
    let solve_s = started.elapsed().as_secs_f64();
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    solution.calibration().save(&args.out)?;
    for name in &solution.excluded {
        if !left_out.iter().any(|(n, _)| n == name) {
            left_out.push((name.clone(), "excluded by the extrinsics solve".into()));
        }
    }
    let report = SolveReportFile {
        base: ReportFile {
            format: "vocap.calibration-report/1",
            method: "checkerboard",
            source,
            board: board(&spec),
            finder: finder.config(),
            intrinsics_config: &config,
            detection: &footage.cameras,
            intrinsics: solved.iter().map(|s| &s.report).collect(),
            left_out: &left_out,
        },
        options: &options,
        home_frame: solution.home_frame,
        solve: &solution.report,
    };
    write_json(&report_path, &report)?;
    // The board's corners in every solved pose, as the plot's cloud.
    let cloud: Vec<vocap::geometry::Point3> = solution
        .board_poses
        .iter()
        .flat_map(|p| object.iter().map(move |o| p.pose.apply(o)))
        .collect();
    plot::render_rig(&solution.report, &solution.cameras, &cloud, args.max_rms)
        .save(&plot_path)
        .with_context(|| format!("writing {}", plot_path.display()))?;
    println!(
        "\ncheckerboard extrinsics ({solve_s:.2} s, world frame = the {} in frame {}):",
        if options.floor {
            "floor board"
        } else {
            "board"
        },
        solution.home_frame
    );
    print!("{}", solution.report.table());
    print_left_out(&left_out, &args.out);
    println!("  calibration        {}", args.out.display());
    println!("  report             {}", report_path.display());
    println!("  plot               {}", plot_path.display());
    Ok(())
}

/// `NAME.report.json` of a full checkerboard calibration.
#[derive(Serialize)]
struct SolveReportFile<'a> {
    #[serde(flatten)]
    base: ReportFile<'a>,
    options: &'a BoardOptions,
    home_frame: usize,
    solve: &'a vocap::calib::report::CalibrationReport,
}

/// RMS over every kept corner of every camera (`corners` per view), pixels.
fn rig_rms(solved: &[IntrinsicsSolution], corners: usize) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for s in solved {
        let count = s.report.views_used * corners;
        sum += s.report.rms_px.powi(2) * count as f64;
        n += count;
    }
    (sum / n.max(1) as f64).sqrt()
}

fn board(spec: &BoardSpec) -> Board {
    Board {
        cols: spec.cols,
        rows: spec.rows,
        square: spec.square,
    }
}

fn write_calibration(out: &Path, cameras: Vec<Camera>, error: f64) -> Result<()> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    Calibration {
        cameras,
        metadata: CalibrationMetadata {
            adjusted: Some(false),
            error: Some(error),
            extra: Default::default(),
        },
    }
    .save(out)?;
    Ok(())
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let json = serde_json::to_string_pretty(value).context("serializing the report")?;
    std::fs::write(path, json).with_context(|| format!("writing {}", path.display()))
}

fn print_left_out(left_out: &[(String, String)], out: &Path) {
    for (name, why) in left_out {
        println!("note: camera {name} left out of {}: {why}", out.display());
    }
}
