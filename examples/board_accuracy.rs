//! Accuracy and speed of the checkerboard extrinsics on the synthetic
//! stage at full size (issue 6's figures for the checkerboard path): an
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
//! cargo run --release --example board_accuracy -- [FRAMES] [CAMERAS] [--noise PX] [--board COLSxROWS:SQUARE] [--quiet]
//! ```
//! (defaults: 200 frames, 20 cameras; the issue's variants are 20 and 32
//! cameras).

use std::time::Instant;
use vocap::calib::board::{BoardOptions, BoardSolution, BoardSpec, solve_board};
use vocap::calib::synthetic::{BoardMotion, synthesize_board};
use vocap::geometry::Camera;
use vocap::geometry::align::umeyama;
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};

/// Camera-centre errors (max, RMS) after the similarity alignment, metres.
fn centre_errors(solved: &[Camera], truth: &[Camera]) -> anyhow::Result<(f64, f64)> {
    let from: Vec<_> = solved.iter().map(Camera::centre).collect();
    let to: Vec<_> = truth.iter().map(Camera::centre).collect();
    let s = umeyama(&from, &to, true).ok_or_else(|| anyhow::anyhow!("degenerate rig"))?;
    let errors: Vec<f64> = from
        .iter()
        .zip(&to)
        .map(|(a, b)| (s.apply(a) - b).norm())
        .collect();
    let max = errors.iter().copied().fold(0.0, f64::max);
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    Ok((max, rms))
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
    let focal = solution
        .cameras
        .iter()
        .zip(&truth)
        .flat_map(|(s, t)| [(s.fx() / t.fx() - 1.0).abs(), (s.fy() / t.fy() - 1.0).abs()])
        .fold(0.0, f64::max);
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
