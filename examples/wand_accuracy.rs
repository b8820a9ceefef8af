//! Accuracy and speed of the wand calibration on the synthetic stage at
//! full size (the wand path's figures): a wand of 0.3 m waved for FRAMES frames
//! through the capture volume of the CAMERAS-camera stage, true projections
//! plus Gaussian noise of 0.3 px per axis, solved from a prior whose focal
//! lengths are off by up to 1% and principal points by up to 3 px (with
//! `--refine-intrinsics`; without it, from the true intrinsics). Prints
//! the report, the RMS against the injected noise, camera-centre errors
//! after a rigid (and a similarity) alignment onto the truth, focal-length
//! errors and the solve time. `--markers equal`: a wand of two equal
//! markers, each detection's marker order drawn at random per camera and
//! per frame (Argus / easyWand style; the solver resolves the labels).
//! `--middle S`: a three-marker wand, its middle marker S from marker 0
//! along the 0.3 m rod (with `--markers equal` its ends in arbitrary
//! order).
//!
//! ```sh
//! cargo run --release --example wand_accuracy -- [FRAMES] [CAMERAS] [--refine-intrinsics]
//!     [--fixed-distortion] [--swapped N] [--noise PX] [--tolerance T] [--iterations N]
//!     [--volume X0,Y0,Z0,X1,Y1,Z1] [--markers sized|equal] [--middle S]
//! ```
//! (defaults: 600 frames, 20 cameras).

use std::time::Instant;
use vocap::calib::solve::{WandOptions, solve_wand};
use vocap::calib::synthetic::{WandMotion, synthesize_wand, unposed_prior};
use vocap::geometry::Camera;
use vocap::geometry::align::umeyama;
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| -> Option<String> {
        let i = args.iter().position(|a| a == flag)?;
        args.get(i + 1).cloned()
    };
    let refine = args.iter().any(|a| a == "--refine-intrinsics");
    let swapped: usize = match args.iter().position(|a| a == "--swapped") {
        Some(i) => args
            .get(i + 1)
            .ok_or_else(|| anyhow::anyhow!("--swapped N"))?
            .parse()?,
        None => 0,
    };
    let numbers: Vec<usize> = args
        .iter()
        .enumerate()
        .filter(|(i, _)| *i == 0 || !args[i - 1].starts_with("--"))
        .filter_map(|(_, a)| a.parse().ok())
        .collect();
    let frames = numbers.first().copied().unwrap_or(600);
    let cameras = numbers.get(1).copied().unwrap_or(20);
    let noise: f64 = match value("--noise") {
        Some(v) => v.parse()?,
        None => 0.3,
    };
    let truth = stage_cameras(&StageConfig {
        cameras,
        ..StageConfig::default()
    })?;
    let mut motion = WandMotion {
        frames,
        noise_px: noise,
        swapped,
        ..WandMotion::default()
    };
    match value("--markers").as_deref() {
        None | Some("sized") => {}
        Some("equal") => motion.equal_markers = true,
        Some(other) => anyhow::bail!("--markers {other}: expected sized or equal"),
    }
    if let Some(m) = value("--middle") {
        motion.middle = Some(m.parse()?);
    }
    // `--volume X0,Y0,Z0,X1,Y1,Z1`: where the wand's midpoint is waved
    // (default the capture volume).
    if let Some(v) = value("--volume") {
        let v: Vec<f64> = v.split(',').map(str::parse).collect::<Result<_, _>>()?;
        anyhow::ensure!(v.len() == 6, "--volume X0,Y0,Z0,X1,Y1,Z1");
        motion.volume = vocap::geometry::Aabb::new([v[0], v[1], v[2]], [v[3], v[4], v[5]]);
    }
    let synth = synthesize_wand(&truth, &motion);
    let prior = if refine {
        unposed_prior(&truth, 0.01, 3.0, 7)
    } else {
        unposed_prior(&truth, 0.0, 0.0, 7)
    };
    let mut options = WandOptions {
        refine_intrinsics: refine,
        refine_distortion: !args.iter().any(|a| a == "--fixed-distortion"),
        ..WandOptions::default()
    };
    if let Some(t) = value("--tolerance") {
        options.tolerance = t.parse()?;
    }
    if let Some(t) = value("--iterations") {
        options.max_iterations = t.parse()?;
    }
    let start = Instant::now();
    let solution = solve_wand(&synth.observations, &prior, &options)?;
    let seconds = start.elapsed().as_secs_f64();
    let r = &solution.report;
    print!("{}", r.table());

    let residuals = 2.0 * r.cameras.iter().map(|c| c.observations).sum::<usize>() as f64;
    let per_camera = match (refine, options.refine_distortion) {
        (false, _) => 6,
        (true, false) => 10,
        (true, true) => 12,
    };
    let params = (per_camera * r.cameras.len() - 6 + 5 * r.frames_solved) as f64;
    let injected = noise * std::f64::consts::SQRT_2;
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
    if args.iter().any(|a| a == "--per-camera") {
        for (s, t) in solution.cameras.iter().zip(&truth) {
            let d = s.centre() - t.centre();
            println!(
                "{}: fx {:+.3}% fy {:+.3}% cx {:+.2} cy {:+.2} px k1 {:+.5} centre offset [{:+.2}, {:+.2}, {:+.2}] mm (before alignment)",
                s.name,
                100.0 * (s.fx() / t.fx() - 1.0),
                100.0 * (s.fy() / t.fy() - 1.0),
                s.cx() - t.cx(),
                s.cy() - t.cy(),
                s.lens.coefficients()[0] - t.lens.coefficients()[0],
                d.x * 1e3,
                d.y * 1e3,
                d.z * 1e3
            );
        }
    }
    println!("{cameras} cameras x {frames} frames solved in {seconds:.2} s");
    Ok(())
}
