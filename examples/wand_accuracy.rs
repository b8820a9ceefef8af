//! Accuracy and speed of the wand calibration on the synthetic stage at
//! full size (issue 6's figures): a wand of 0.3 m waved for FRAMES frames
//! through the capture volume of the CAMERAS-camera stage, true projections
//! plus Gaussian noise of 0.3 px per axis, solved from a prior whose focal
//! lengths are off by up to 1% and principal points by up to 3 px (with
//! `--refine-intrinsics`; without it, from the true intrinsics). Prints
//! the report, the RMS against the injected noise, camera-centre errors
//! after a rigid (and a similarity) alignment onto the truth, focal-length
//! errors and the solve time.
//!
//! ```sh
//! cargo run --release --example wand_accuracy -- [FRAMES] [CAMERAS] [--refine-intrinsics] [--swapped N]
//! ```
//! (defaults: 600 frames, 20 cameras).

use std::time::Instant;
use vocap::calib::solve::{WandOptions, solve_wand};
use vocap::calib::synthetic::{WandMotion, perturbed_prior, synthesize_wand};
use vocap::geometry::Camera;
use vocap::geometry::align::umeyama;
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};

const NOISE: f64 = 0.3;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let refine = args.iter().any(|a| a == "--refine-intrinsics");
    let swapped: usize = match args.iter().position(|a| a == "--swapped") {
        Some(i) => args
            .get(i + 1)
            .ok_or_else(|| anyhow::anyhow!("--swapped N"))?
            .parse()?,
        None => 0,
    };
    let numbers: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let frames = numbers.first().copied().unwrap_or(600);
    let cameras = numbers.get(1).copied().unwrap_or(20);
    let truth = stage_cameras(&StageConfig {
        cameras,
        ..StageConfig::default()
    })?;
    let synth = synthesize_wand(
        &truth,
        &WandMotion {
            frames,
            noise_px: NOISE,
            swapped,
            ..WandMotion::default()
        },
    );
    let prior = if refine {
        perturbed_prior(&truth, 0.01, 3.0, 7)
    } else {
        perturbed_prior(&truth, 0.0, 0.0, 7)
    };
    let options = WandOptions {
        refine_intrinsics: refine,
        ..WandOptions::default()
    };
    let start = Instant::now();
    let solution = solve_wand(&synth.observations, &prior, &options)?;
    let seconds = start.elapsed().as_secs_f64();
    let r = &solution.report;
    print!("{}", r.table());

    let residuals = 2.0 * r.cameras.iter().map(|c| c.observations).sum::<usize>() as f64;
    let per_camera = if refine { 12 } else { 6 };
    let params = (per_camera * r.cameras.len() - 6 + 5 * r.frames_solved) as f64;
    let injected = NOISE * std::f64::consts::SQRT_2;
    let expected = injected * (1.0 - params / residuals).sqrt();
    println!(
        "rms {:.4} px: {:+.1}% of the injected {:.4} px, {:+.1}% of {:.4} px expected after {} of {} residual dof",
        r.rms_px,
        100.0 * (r.rms_px / injected - 1.0),
        injected,
        100.0 * (r.rms_px / expected - 1.0),
        expected,
        params,
        residuals
    );
    let from: Vec<_> = solution.cameras.iter().map(Camera::centre).collect();
    let to: Vec<_> = truth.iter().map(Camera::centre).collect();
    for (label, scale) in [("rigid", false), ("similarity", true)] {
        let s = umeyama(&from, &to, scale).ok_or_else(|| anyhow::anyhow!("degenerate rig"))?;
        let errors: Vec<f64> = from
            .iter()
            .zip(&to)
            .map(|(a, b)| (s.apply(a) - b).norm() * 1e3)
            .collect();
        let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
        let max = errors.iter().copied().fold(0.0, f64::max);
        println!(
            "camera centres after {label} alignment (scale {:.6}): rms {rms:.3} mm, max {max:.3} mm",
            s.scale
        );
    }
    let focal: Vec<f64> = solution
        .cameras
        .iter()
        .zip(&truth)
        .flat_map(|(s, t)| [s.fx() / t.fx() - 1.0, s.fy() / t.fy() - 1.0])
        .map(|e| 100.0 * e.abs())
        .collect();
    let prior_focal = prior
        .iter()
        .zip(&truth)
        .map(|(p, t)| 100.0 * (p.fx() / t.fx() - 1.0).abs())
        .fold(0.0, f64::max);
    println!(
        "focal lengths: max error {:.4}% (prior {:.3}%)",
        focal.iter().copied().fold(0.0, f64::max),
        prior_focal
    );
    println!("{cameras} cameras x {frames} frames solved in {seconds:.2} s");
    Ok(())
}
