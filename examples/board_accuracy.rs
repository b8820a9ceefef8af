//! Accuracy and speed of the checkerboard extrinsics on the synthetic
//! stage at full size (the figures of the checkerboard path): an
//! 8x6 board of 5 cm squares moved for FRAMES frames through the capture
//! volume of the CAMERAS-camera stage (its front turned every way, views
//! beyond 70 degrees or with a corner outside the image dropped), true
//! corner projections plus Gaussian noise of 0.3 px per axis. Solved twice:
//! from the true intrinsics (extrinsics only), and with `intrinsics: None`
//! (initialized from the board homographies, then refined). Prints each
//! report, the RMS against the injected noise, the camera-centre errors
//! after a similarity alignment (Umeyama) onto the truth, focal-length
//! errors, the board-rigidity error and the solve time.
//!
//! ```sh
//! cargo run --release --example board_accuracy -- [FRAMES] [CAMERAS] [--noise PX] [--board COLSxROWS:SQUARE]
//!     [--volume X0,Y0,Z0,X1,Y1,Z1] [--elevation LO,HI] [--max-angle DEG] [--quiet]
//! ```
//! (defaults: 200 frames, 20 cameras; the variants measured are 20 and 32
//! cameras).
//!
//! Figures (deterministic; targets: RMS within
//! 15% of the injected 0.424 px, centres within 2 mm, focal within 0.5%):
//!
//! | run | RMS px | centres max / RMS mm | focal max | rigidity mm |
//! |---|---|---|---|---|
//! | 20 cams, 200 poses, exact intrinsics | 0.4227 (-0.4%) | 0.70 / 0.40 | exact | 0.70 |
//! | 20 cams, 200 poses, intrinsics from the board | 0.4225 (-0.4%) | 5.11 / 2.43 | 0.30% | 0.70 |
//! | 20 cams, 600 poses, intrinsics from the board | 0.4226 (-0.4%) | 2.04 / 1.04 | 0.20% | 0.71 |
//! | 32 cams, 200 poses, exact intrinsics | 0.4230 (-0.3%) | 0.88 / 0.43 | exact | 0.54 |
//! | 32 cams, 200 poses, intrinsics from the board | 0.4229 (-0.3%) | 6.25 / 2.59 | 0.46% | 0.54 |
//!
//! With intrinsics from the board and the default poses the centre target
//! is missed: a camera's distance trades against its focal length (0.1% of
//! focal is ~1.5 mm at 1.5 m) and a 35 x 25 cm board in the middle of the
//! volume constrains focal lengths to ~0.2-0.5%; more poses shrink it (600
//! poses: 2.0 mm). What a calibration engineer does instead, measured
//! (20 cameras, 200 poses, intrinsics from the board; C =
//! coverage, `--volume -0.35,-0.35,0.1,0.35,0.35,0.7`: the board's centre
//! over the whole volume, so its images reach the image borders and come
//! closer to the cameras; T = tilt, `--elevation -45,70`: the board's
//! normal from 45 degrees below to 70 above the horizon):
//!
//! | poses | centres max / RMS mm | focal max |
//! |---|---|---|
//! | default | 5.11 / 2.43 | 0.30% |
//! | C | 2.66 / 1.29 | 0.20% |
//! | T | 7.59 / 2.49 | 0.33% |
//! | C + T | 2.27 / 0.94 | 0.14% |
//! | C + T, views up to 80 degrees (`--max-angle 80`) | 3.07 / 1.02 | 0.24% |
//! | C + T, 300 poses | 2.94 / 0.98 | 0.19% |
//! | C + T, volume +-0.4 x [0.05, 0.8] | 2.45 / 1.06 | 0.12% |
//! | C + T, a 10x7:0.05 board (45 x 30 cm grid) | **1.83 / 0.74** | 0.14% |
//! | C + T, 32 cameras | 3.68 / 1.36 | 0.17% |
//!
//! Coverage is what counts (tilt alone does nothing, with coverage it
//! helps); with a larger board as well the 2 mm target is met from the
//! board's own intrinsics:
//! `cargo run --release --example board_accuracy -- 200 20 --volume
//! -0.35,-0.35,0.1,0.35,0.35,0.7 --elevation -45,70 --board 10x7:0.05`.
//! (The maximum over 20 cameras varies by ~1 mm with the poses drawn: 300
//! poses came out worse than 200; the RMS is the steadier figure.)

use std::time::Instant;
use vocap::calib::accuracy::{Alignment, focal_errors, rig_accuracy};
use vocap::calib::board::{BoardOptions, BoardSolution, BoardSpec, solve_board};
use vocap::calib::synthetic::{BoardMotion, synthesize_board};
use vocap::geometry::Camera;
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};

/// Camera-centre errors (max, RMS) after the similarity alignment, metres.
fn centre_errors(solved: &[Camera], truth: &[Camera]) -> anyhow::Result<(f64, f64)> {
    let fit = rig_accuracy(solved, truth, Alignment::Similarity)
        .ok_or_else(|| anyhow::anyhow!("degenerate rig"))?;
    Ok((fit.centre_max, fit.centre_rms))
}

fn report(
    label: &str,
    solution: &BoardSolution,
    truth: &[Camera],
    noise: f64,
    seconds: f64,
    quiet: bool,
) -> anyhow::Result<()> {
    let r = &solution.report;
    if !quiet {
        println!("{}", r.table());
    }
    let truth: Vec<Camera> = truth
        .iter()
        .filter(|t| solution.cameras.iter().any(|c| c.name == t.name))
        .cloned()
        .collect();
    let injected = noise * std::f64::consts::SQRT_2;
    let (max, rms) = centre_errors(&solution.cameras, &truth)?;
    let (focal, _) = focal_errors(&solution.cameras, &truth)
        .ok_or_else(|| anyhow::anyhow!("a solved camera is not in the truth"))?;
    println!(
        "{label}: {} cameras, {} frames solved ({} held out); rms {:.4} px = {:.1}% of the \
         injected {:.4} px (target within 15%); validation {:.4} px; camera centres max {:.3} mm, \
         rms {:.3} mm (target 2 mm); focal max {:.4}% (target 0.5%); board rigidity {:.3} mm; \
         {} iterations; {:.2} s",
        solution.cameras.len(),
        r.frames_solved,
        r.frames_held_out,
        r.rms_px,
        100.0 * (r.rms_px / injected - 1.0),
        injected,
        r.validation_rms_px.unwrap_or(f64::NAN),
        max * 1e3,
        rms * 1e3,
        focal * 100.0,
        r.board_rigidity_mm.unwrap_or(f64::NAN),
        r.iterations,
        seconds
    );
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let quiet = args.iter().any(|a| a == "--quiet");
    let noise: f64 = match args.iter().position(|a| a == "--noise") {
        Some(i) => args
            .get(i + 1)
            .ok_or_else(|| anyhow::anyhow!("--noise PX"))?
            .parse()?,
        None => 0.3,
    };
    let numbers: Vec<usize> = args
        .iter()
        .enumerate()
        .filter(|(i, _)| *i == 0 || !args[i - 1].starts_with("--"))
        .filter_map(|(_, a)| a.parse().ok())
        .collect();
    let frames = numbers.first().copied().unwrap_or(200);
    let cameras = numbers.get(1).copied().unwrap_or(20);
    let truth = stage_cameras(&StageConfig {
        cameras,
        ..StageConfig::default()
    })?;
    let mut motion = BoardMotion {
        frames,
        noise_px: noise,
        ..BoardMotion::default()
    };
    // Pose variants (coverage, tilt): `--volume X0,Y0,Z0,X1,Y1,Z1` (where
    // the board's centre is drawn from, metres), `--elevation LO,HI` (of
    // the board's front normal, degrees), `--max-angle DEG` (views seen
    // more obliquely are dropped).
    let list = |flag: &str| -> anyhow::Result<Option<Vec<f64>>> {
        match args.iter().position(|a| a == flag) {
            None => Ok(None),
            Some(i) => Ok(Some(
                args.get(i + 1)
                    .ok_or_else(|| anyhow::anyhow!("{flag} needs a value"))?
                    .split(',')
                    .map(|v| v.trim().parse::<f64>())
                    .collect::<Result<_, _>>()?,
            )),
        }
    };
    if let Some(v) = list("--volume")? {
        anyhow::ensure!(v.len() == 6, "--volume X0,Y0,Z0,X1,Y1,Z1");
        motion.volume = vocap::geometry::Aabb::new([v[0], v[1], v[2]], [v[3], v[4], v[5]]);
    }
    if let Some(v) = list("--elevation")? {
        anyhow::ensure!(v.len() == 2, "--elevation LO,HI");
        motion.elevation_deg = [v[0], v[1]];
    }
    if let Some(v) = list("--max-angle")? {
        anyhow::ensure!(v.len() == 1, "--max-angle DEG");
        motion.max_view_angle_deg = v[0];
    }
    if let Some(i) = args.iter().position(|a| a == "--board") {
        let text = args
            .get(i + 1)
            .ok_or_else(|| anyhow::anyhow!("--board COLSxROWS:SQUARE"))?;
        motion.spec = BoardSpec::parse(text)?;
    }
    let synth = synthesize_board(&truth, &motion);
    let views: usize = synth.observations.views.iter().map(Vec::len).sum();
    println!(
        "{cameras} cameras, {frames} board poses, {views} views ({:.1} per frame)",
        views as f64 / frames as f64
    );
    let options = BoardOptions::default();
    let start = Instant::now();
    let exact = solve_board(&synth.observations, &motion.spec, Some(&truth), &options)?;
    report(
        "exact intrinsics",
        &exact,
        &truth,
        noise,
        start.elapsed().as_secs_f64(),
        quiet,
    )?;
    let start = Instant::now();
    let initialized = solve_board(&synth.observations, &motion.spec, None, &options)?;
    report(
        "intrinsics from the board (Zhang init, refined)",
        &initialized,
        &truth,
        noise,
        start.elapsed().as_secs_f64(),
        quiet,
    )?;
    Ok(())
}
