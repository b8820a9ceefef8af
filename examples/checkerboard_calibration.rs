//! Checkerboard calibration on rendered footage at full size (thesis 4.2):
//! render a 9x6 board moved through the synthetic stage (the footage of
//! `vocap synth --calibration checkerboard`, kept in memory: PNG is
//! lossless, the detector sees the same pixels), detect its corners in
//! every image (OpenCV findChessboardCornersSB, numbered by vocap), solve
//! every camera's intrinsics (OpenCV calibrateCamera, outlier views
//! rejected), then the extrinsics from the board poses (`solve_board`,
//! with the OpenCV intrinsics kept and with them refined), and compare
//! with the truth: detection error against the true corner projections,
//! focal lengths, camera centres after a similarity alignment (Umeyama)
//! onto the truth, and the refined focal lengths against OpenCV's.
//!
//! ```sh
//! cargo run --release --features opencv --example checkerboard_calibration -- [FRAMES] [CAMERAS] [WIDTHxHEIGHT]
//! ```
//! (defaults: 300 frames, 20 cameras, 640x480). `VOCAP_PER_CAMERA=1`
//! prints every camera's figures.

use rayon::prelude::*;
use std::time::Instant;
use vocap::calib::accuracy;
use vocap::calib::board::{BoardObservations, BoardOptions, BoardSpec, BoardView, solve_board};
use vocap::calib::board_detect::{ImageDetection, detect_image};
use vocap::calib::opencv::{
    IntrinsicsConfig, IntrinsicsSolution, OpencvCornerFinder, calibrate_intrinsics,
};
use vocap::geometry::align::umeyama;
use vocap::geometry::{Camera, Point3};
use vocap::source::synthetic::checkerboard::render::BoardRenderer;
use vocap::source::synthetic::checkerboard::{
    CheckerboardConfig, CheckerboardSynthOptions, board_motion, true_corners,
};
use vocap::source::synthetic::render::noise::{Stream, stream_key};
use vocap::source::synthetic::stage::{StageConfig, parse_size, stage_cameras};

/// Largest and mean relative focal error (fx and fy) of `solved` against
/// the true camera of the same name.
fn focal_errors<'a>(solved: impl Iterator<Item = &'a Camera>, truth: &[Camera]) -> (f64, f64) {
    let solved: Vec<Camera> = solved.cloned().collect();
    accuracy::focal_errors(&solved, truth).expect("every camera in the truth")
}

fn main() -> anyhow::Result<()> {
    let all: Vec<String> = std::env::args().skip(1).collect();
    let flag = |name: &str| all.iter().any(|a| a == name);
    let config = IntrinsicsConfig {
        fix_k3: flag("--fix-k3"),
        square_pixels: flag("--square-pixels"),
        ..IntrinsicsConfig::default()
    };
    let args: Vec<String> = all.into_iter().filter(|a| !a.starts_with("--")).collect();
    let frames: usize = args.first().map(|s| s.parse()).transpose()?.unwrap_or(300);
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
    let options = CheckerboardSynthOptions {
        frames,
        stage: stage.clone(),
        ..CheckerboardSynthOptions::default()
    };
    let board: CheckerboardConfig = options.board.clone();
    let spec = board.spec;
    println!(
        "checkerboard calibration: {frames} frames, {cameras} cameras at {width}x{height}, \
         board {}x{} inner corners of {} m; OpenCV with k3 {}, {}",
        board.spec.cols,
        board.spec.rows,
        board.spec.square,
        if config.fix_k3 { "fixed at 0" } else { "free" },
        if config.square_pixels {
            "fx = fy"
        } else {
            "fx, fy free"
        }
    );
    let truth = stage_cameras(&stage)?;
    let poses = board_motion(&board, &truth, &stage.volume, frames, stage.seed);
    let renderer = BoardRenderer::new(truth.clone(), board.clone(), stage.seed);
    let finder = OpencvCornerFinder::default();
    let (mut render_s, mut detect_s) = (0.0, 0.0);
    let mut views: Vec<Vec<BoardView>> = vec![Vec::new(); cameras];
    // The true corners of every detected view: OpenCV on them tells the
    // views' geometry (how well they fix a focal length) from detection
    // error.
    let mut true_views: Vec<Vec<BoardView>> = vec![Vec::new(); cameras];
    let (mut unordered, mut shown) = (0usize, 0usize);
    let (mut err_sum, mut err_max, mut err_n) = (0.0, 0.0f64, 0usize);
    for (i, pose) in poses.iter().enumerate() {
        let t = Instant::now();
        let images = renderer.render_frame_set(pose, i);
        render_s += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let found: Vec<ImageDetection> = images
            .par_iter()
            .map(|im| {
                detect_image(&image::imageops::grayscale(im), &spec, &finder)
                    .expect("the OpenCV finder runs")
            })
            .collect();
        detect_s += t.elapsed().as_secs_f64();
        for (c, d) in found.into_iter().enumerate() {
            let true_px = true_corners(&truth[c], &board, pose, 0.0);
            shown += true_px.is_some() as usize;
            match d {
                ImageDetection::Found(corners) => {
                    let true_px = true_px.expect("a detected board is in view");
                    for (a, b) in corners.iter().zip(&true_px) {
                        let e = (a - b).norm();
                        err_sum += e;
                        err_max = err_max.max(e);
                        err_n += 1;
                    }
                    views[c].push(BoardView { frame: i, corners });
                    true_views[c].push(BoardView {
                        frame: i,
                        corners: true_px,
                    });
                }
                ImageDetection::Unordered => unordered += 1,
                ImageDetection::NotFound => {}
            }
        }
    }
    let detected: usize = views.iter().map(Vec::len).sum();
    println!(
        "  render {render_s:.2} s, detect {detect_s:.2} s ({:.1} ms per image): {detected} boards \
         found in {} images ({shown} show the whole printed face), {unordered} unnumbered",
        1e3 * detect_s / (frames * cameras) as f64,
        frames * cameras
    );
    println!(
        "  detection error vs true corner projections: mean {:.4} px, max {err_max:.4} px \
         ({err_n} corners)",
        err_sum / err_n.max(1) as f64
    );

    // OpenCV intrinsics per camera.
    let t = Instant::now();
    let object = spec.object_points();
    let intrinsics: Vec<IntrinsicsSolution> = truth
        .par_iter()
        .zip(&views)
        .map(|(cam, v)| calibrate_intrinsics(&cam.name, (width, height), &object, v, &config))
        .collect::<Result<_, _>>()?;
    let (f_max, f_mean) = focal_errors(intrinsics.iter().map(|s| &s.camera), &truth);
    let rejected: usize = intrinsics.iter().map(|s| s.report.views_rejected).sum();
    let rms_max = intrinsics
        .iter()
        .map(|s| s.report.rms_px)
        .fold(0.0, f64::max);
    println!(
        "  OpenCV intrinsics {:.2} s: focal max {:.3}% (mean {:.3}%), rms max {rms_max:.3} px, \
         {rejected} views rejected",
        t.elapsed().as_secs_f64(),
        100.0 * f_max,
        100.0 * f_mean
    );
    if std::env::var_os("VOCAP_PER_CAMERA").is_some() {
        for (s, t) in intrinsics.iter().zip(&truth) {
            println!(
                "    {}: {} views ({} rejected), rms {:.3} px, coverage {:.0}%, focal {:+.3}%, \
                 cx {:+.2} px, cy {:+.2} px",
                t.name,
                s.report.views_used,
                s.report.views_rejected,
                s.report.rms_px,
                100.0 * s.report.coverage,
                100.0 * (s.camera.fx() / t.fx() - 1.0),
                s.camera.cx() - t.cx(),
                s.camera.cy() - t.cy()
            );
        }
    }
    // Controls: OpenCV on the true corners of the same views, exact and
    // with Gaussian noise of the detection's mean error per axis. If these
    // miss the truth as much as the detected corners do, the views (their
    // number, tilt and coverage), not the detections, limit the focal.
    let mean_err = err_sum / err_n.max(1) as f64;
    let sigma = mean_err / (std::f64::consts::PI / 2.0).sqrt();
    for (label, noise) in [("true corners", 0.0), ("true corners + noise", sigma)] {
        let mut rng = Stream::new(stream_key(7, &[0xC0A7]));
        let noisy: Vec<Vec<BoardView>> = true_views
            .iter()
            .map(|v| {
                v.iter()
                    .map(|view| BoardView {
                        frame: view.frame,
                        corners: view
                            .corners
                            .iter()
                            .map(|p| {
                                vocap::geometry::Point2::new(
                                    p.x + noise * rng.gaussian(),
                                    p.y + noise * rng.gaussian(),
                                )
                            })
                            .collect(),
                    })
                    .collect()
            })
            .collect();
        let control: Vec<IntrinsicsSolution> = truth
            .par_iter()
            .zip(&noisy)
            .map(|(cam, v)| calibrate_intrinsics(&cam.name, (width, height), &object, v, &config))
            .collect::<Result<_, _>>()?;
        let (c_max, c_mean) = focal_errors(control.iter().map(|s| &s.camera), &truth);
        println!(
            "  control, OpenCV on the {label} ({noise:.3} px per axis): focal max {:.3}% \
             (mean {:.3}%)",
            100.0 * c_max,
            100.0 * c_mean
        );
    }
    extrinsics(&spec, &truth, &views, &intrinsics, (width, height))
}

/// The extrinsics from the board poses (`solve_board`) with the OpenCV
/// intrinsics kept and refined, against the truth and against OpenCV.
fn extrinsics(
    spec: &BoardSpec,
    truth: &[Camera],
    views: &[Vec<BoardView>],
    intrinsics: &[IntrinsicsSolution],
    size: (u32, u32),
) -> anyhow::Result<()> {
    // The same detections as OpenCV's solve: the views it kept.
    let kept: Vec<Vec<BoardView>> = views
        .iter()
        .zip(intrinsics)
        .map(|(v, s)| {
            v.iter()
                .filter(|view| s.kept.contains(&view.frame))
                .cloned()
                .collect()
        })
        .collect();
    let obs = BoardObservations {
        cameras: truth.iter().map(|c| c.name.clone()).collect(),
        image_sizes: vec![size; truth.len()],
        views: kept,
    };
    let opencv: Vec<Camera> = intrinsics.iter().map(|s| s.camera.clone()).collect();
    for refine in [false, true] {
        let t = Instant::now();
        let solution = solve_board(
            &obs,
            spec,
            Some(&opencv),
            &BoardOptions {
                refine_intrinsics: refine,
                ..BoardOptions::default()
            },
        )?;
        let solve_s = t.elapsed().as_secs_f64();
        let pairs: Vec<(&Camera, &Camera)> = solution
            .cameras
            .iter()
            .map(|s| {
                (
                    s,
                    truth
                        .iter()
                        .find(|t| t.name == s.name)
                        .expect("true camera"),
                )
            })
            .collect();
        let from: Vec<Point3> = pairs.iter().map(|(s, _)| s.centre()).collect();
        let to: Vec<Point3> = pairs.iter().map(|(_, t)| t.centre()).collect();
        let align = umeyama(&from, &to, true).expect("alignment");
        let errors: Vec<f64> = from
            .iter()
            .zip(&to)
            .map(|(a, b)| (align.apply(a) - b).norm())
            .collect();
        let (f_max, f_mean) = focal_errors(solution.cameras.iter(), truth);
        // vocap's refined focal lengths against OpenCV's calibrateCamera.
        let (agree, _) =
            accuracy::focal_errors(&solution.cameras, &opencv).expect("OpenCV's cameras");
        let r = &solution.report;
        println!(
            "  board solve{} {solve_s:>6.2} s: rms {:.3} px, validation {}; centres max {:.2} mm \
             (mean {:.2} mm, similarity scale {:.5}), focal max {:.3}% (mean {:.3}%), \
             vs OpenCV max {:.3}%; {} excluded",
            if refine { " (refine)" } else { "         " },
            r.rms_px,
            r.validation_rms_px
                .map_or("n/a".into(), |v| format!("{v:.3} px")),
            1e3 * errors.iter().copied().fold(0.0, f64::max),
            1e3 * errors.iter().sum::<f64>() / errors.len().max(1) as f64,
            align.scale,
            100.0 * f_max,
            100.0 * f_mean,
            100.0 * agree,
            solution.excluded.len()
        );
        if refine {
            per_camera(&solution.cameras, intrinsics, truth);
        }
    }
    Ok(())
}

/// Relative focal difference `a / b - 1` of fx and fy, the larger in size.
fn focal_gap(a: &Camera, b: &Camera) -> f64 {
    let (x, y) = (a.fx() / b.fx() - 1.0, a.fy() / b.fy() - 1.0);
    if x.abs() >= y.abs() { x } else { y }
}

/// Per camera: OpenCV's focal against the truth, vocap's refined focal
/// against the truth and against OpenCV's (the larger of fx, fy in size).
fn per_camera(refined: &[Camera], intrinsics: &[IntrinsicsSolution], truth: &[Camera]) {
    println!("    camera  views  coverage  OpenCV-truth  refined-truth  refined-OpenCV");
    let mut agree: Vec<f64> = Vec::new();
    for r in refined {
        let t = truth
            .iter()
            .find(|t| t.name == r.name)
            .expect("true camera");
        let o = intrinsics
            .iter()
            .find(|o| o.camera.name == r.name)
            .expect("opencv camera");
        let gap = focal_gap(r, &o.camera);
        agree.push(gap.abs());
        println!(
            "    {:<6} {:>6} {:>8.0}% {:>12.3}% {:>13.3}% {:>14.3}%",
            r.name,
            o.report.views_used,
            100.0 * o.report.coverage,
            100.0 * focal_gap(&o.camera, t),
            100.0 * focal_gap(r, t),
            100.0 * gap
        );
    }
    let within = agree.iter().filter(|&&a| a <= 1e-3).count();
    println!(
        "    refined vs OpenCV focal: {within} of {} cameras within 0.1%, max {:.3}%, mean {:.3}%",
        agree.len(),
        100.0 * agree.iter().copied().fold(0.0, f64::max),
        100.0 * agree.iter().sum::<f64>() / agree.len().max(1) as f64
    );
}
