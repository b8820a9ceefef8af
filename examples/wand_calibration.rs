//! Wand calibration on rendered footage at full size (thesis 4.2): render a
//! wand waved on the synthetic stage (the footage of `vocap synth
//! --calibration wand`, kept in memory), detect its markers in every frame, solve
//! with the prior intrinsics kept and with `--refine-intrinsics`, and
//! compare with the truth: detection error against the true projections of
//! the ball centres, RMS reprojection error, camera centres after a rigid
//! alignment (Kabsch) onto the truth, focal lengths.
//!
//! ```sh
//! cargo run --release --example wand_calibration -- [FRAMES] [CAMERAS] [WIDTHxHEIGHT]
//!     [--markers sized|equal] [--wand-length L] [--wand P0,P1,P2]
//! ```
//! (defaults: 600 frames, 20 cameras, 640x480, the two-size wand of 0.5 m).
//! `--markers equal` renders two equal balls (`vocap synth --calibration
//! wand --markers equal`) and detects and solves them as such; `--wand
//! 0,0.15,0.5` three equal balls in a line at those positions along the
//! rod (metres; `vocap synth --calibration wand --wand ...`), detected and
//! solved as a three-marker wand. The RMS is
//! also given against the detection error's RMS (the noise the solve
//! sees).

use rayon::prelude::*;
use std::time::Instant;
use vocap::calib::MarkerKind;
use vocap::calib::WandObservations;
use vocap::calib::detect::{DetectConfig, WandDetector};
use vocap::calib::solve::{WandOptions, solve_wand};
use vocap::geometry::align::umeyama;
use vocap::geometry::{Camera, Point2, Point3};
use vocap::source::synthetic::render::Renderer;
use vocap::source::synthetic::stage::{StageConfig, parse_size, stage_cameras};
use vocap::source::synthetic::wand::{WandSynthOptions, prior_cameras, wand_motion};

/// Largest camera-centre error after the rigid alignment (m), mean of the
/// same (m), and largest relative focal error of `solved` against `truth`.
fn compare(solved: &[Camera], truth: &[Camera]) -> (f64, f64, f64) {
    let pairs: Vec<(&Camera, &Camera)> = solved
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
    let align = umeyama(&from, &to, false).expect("alignment");
    let errors: Vec<f64> = from
        .iter()
        .zip(&to)
        .map(|(a, b)| (align.apply(a) - b).norm())
        .collect();
    if std::env::var_os("VOCAP_PER_CAMERA").is_some() {
        for ((s, t), e) in pairs.iter().zip(&errors) {
            println!(
                "    {}: centre {:.2} mm, focal {:+.3}%, cx {:+.2} px, cy {:+.2} px",
                s.name,
                e * 1e3,
                100.0 * (s.fx() / t.fx() - 1.0),
                s.cx() - t.cx(),
                s.cy() - t.cy()
            );
        }
    }
    let focal = pairs
        .iter()
        .map(|(s, t)| {
            (s.fx() / t.fx() - 1.0)
                .abs()
                .max((s.fy() / t.fy() - 1.0).abs())
        })
        .fold(0.0, f64::max);
    (
        errors.iter().copied().fold(0.0, f64::max),
        errors.iter().sum::<f64>() / errors.len() as f64,
        focal,
    )
}

fn main() -> anyhow::Result<()> {
    let all: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| -> Option<String> {
        let i = all.iter().position(|a| a == flag)?;
        all.get(i + 1).cloned()
    };
    let equal = match value("--markers").as_deref() {
        None | Some("sized") => false,
        Some("equal") => true,
        Some(other) => anyhow::bail!("--markers {other}: expected sized or equal"),
    };
    let wand_length: Option<f64> = value("--wand-length").map(|v| v.parse()).transpose()?;
    // `--wand P0,P1,P2`: three markers at these positions along the rod.
    let three: Option<(f64, f64)> = match value("--wand") {
        None => None,
        Some(v) => {
            let p: Vec<f64> = v.split(',').map(str::parse).collect::<Result<_, _>>()?;
            anyhow::ensure!(
                p.len() == 3 && p[0] < p[1] && p[1] < p[2],
                "--wand P0,P1,P2: three increasing positions along the rod"
            );
            Some((p[2] - p[0], p[1] - p[0]))
        }
    };
    let args: Vec<String> = all
        .iter()
        .enumerate()
        .filter(|(i, a)| !a.starts_with("--") && (*i == 0 || !all[i - 1].starts_with("--")))
        .map(|(_, a)| a.clone())
        .collect();
    let frames: usize = args.first().map(|s| s.parse()).transpose()?.unwrap_or(600);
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
    let mut options = WandSynthOptions {
        frames,
        stage: stage.clone(),
        ..WandSynthOptions::default()
    };
    options.wand.equal_markers = equal || three.is_some();
    if let Some(l) = wand_length {
        options.wand.length = l;
    }
    if let Some((length, middle)) = three {
        options.wand.length = length;
        options.wand.middle = Some(middle);
    }
    println!(
        "wand calibration: {frames} frames, {cameras} cameras at {width}x{height}, {} m wand of {}",
        options.wand.length,
        match (three, equal) {
            (Some(_), _) => "three markers in a line",
            (None, true) => "two equal markers",
            (None, false) => "two marker sizes",
        }
    );
    // The footage `vocap synth --calibration wand` writes, rendered in
    // memory (PNG is lossless: the detector sees the same pixels) to spare
    // the disk ~10 MB per frame set.
    let truth = stage_cameras(&stage)?;
    let prior = prior_cameras(&truth, &options.prior, stage.seed);
    let poses = wand_motion(&options.wand, &stage.volume, frames, stage.seed);
    let renderer = Renderer::new(truth.clone(), stage.seed).emissive();
    let markers = if equal {
        MarkerKind::Equal
    } else {
        MarkerKind::Ordered
    };
    let config = DetectConfig {
        markers,
        middle_fraction: three.map(|(length, middle)| middle / length),
        ..DetectConfig::default()
    };
    let markers = config.marker_kind();
    let detector = WandDetector::new(config);
    let (mut render_s, mut detect_s) = (0.0, 0.0);
    let mut detections = vec![Vec::with_capacity(frames); cameras];
    for (i, pose) in poses.iter().enumerate() {
        let t = Instant::now();
        let images = renderer.render_frame_set(&pose.bones(&options.wand), i);
        render_s += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let found: Vec<_> = images
            .par_iter()
            .map(|im| detector.process(im).ok())
            .collect();
        detect_s += t.elapsed().as_secs_f64();
        for (c, d) in found.into_iter().enumerate() {
            detections[c].push(d);
        }
    }
    let observations = WandObservations {
        cameras: truth.iter().map(|c| c.name.clone()).collect(),
        image_sizes: vec![(width, height); cameras],
        frames: (0..frames).collect(),
        detections,
        wand_length: options.wand.length,
        middle: options.wand.middle,
        markers,
    };
    let detected: usize = observations.detections.iter().flatten().flatten().count();
    println!(
        "  render {render_s:.2} s, detect {detect_s:.2} s ({:.1} ms per frame set): {detected} of {} camera frames detected",
        1e3 * detect_s / frames as f64,
        frames * cameras
    );

    // Detection error against the true projections of the ball centres.
    let (mut sum, mut worst, mut n, mut swapped) = (0.0, 0.0f64, 0usize, 0usize);
    let mut sum_sq = 0.0;
    for (c, cam) in truth.iter().enumerate() {
        for (k, det) in observations.detections[c].iter().enumerate() {
            let Some(det) = det else { continue };
            let px: Vec<Point2> = options
                .wand
                .ball_centres(&poses[k])
                .iter()
                .map(|m| cam.project(m).expect("in front"))
                .collect();
            let e = |a: usize, b: usize| (det.marker(a) - px[b]).norm();
            let (e0, e1) = if e(0, 1) + e(1, 0) < e(0, 0) + e(1, 1) {
                swapped += 1;
                (e(0, 1), e(1, 0))
            } else {
                (e(0, 0), e(1, 1))
            };
            sum += e0 + e1;
            sum_sq += e0 * e0 + e1 * e1;
            worst = worst.max(e0).max(e1);
            n += 2;
            if let (Some(m), Some(truth)) = (det.middle_marker(), px.get(2)) {
                let e2 = (m - truth).norm();
                sum += e2;
                sum_sq += e2 * e2;
                worst = worst.max(e2);
                n += 1;
            }
        }
    }
    let detection_rms = (sum_sq / n.max(1) as f64).sqrt();
    println!(
        "  detection error vs true ball centres: mean {:.3} px, rms {detection_rms:.3} px, max {worst:.3} px, \
         {swapped} swapped pairs",
        sum / n.max(1) as f64
    );
    let (prior_c, _, prior_f) = compare(&prior, &truth);
    println!(
        "  prior              centres max {:.1} mm, focal max {:.2}%",
        prior_c * 1e3,
        prior_f * 100.0
    );

    for refine in [false, true] {
        let t = Instant::now();
        let solution = solve_wand(
            &observations,
            &prior,
            &WandOptions {
                refine_intrinsics: refine,
                ..WandOptions::default()
            },
        )?;
        let solve_s = t.elapsed().as_secs_f64();
        let (max_c, mean_c, focal) = compare(&solution.cameras, &truth);
        let r = &solution.report;
        println!(
            "  solve{}  {solve_s:>7.2} s: {} of {cameras} cameras, rms {:.3} px ({:+.1}% of the detection rms), \
             validation {}, wand score {}; centres max {:.2} mm (mean {:.2} mm), focal max {:.3}%",
            if refine { " (refine) " } else { "          " },
            solution.cameras.len(),
            r.rms_px,
            100.0 * (r.rms_px / detection_rms - 1.0),
            r.validation_rms_px
                .map_or("n/a".into(), |v| format!("{v:.3} px")),
            r.wand_score.map_or("n/a".into(), |v| format!("{v:.3}")),
            max_c * 1e3,
            mean_c * 1e3,
            focal * 100.0
        );
    }
    Ok(())
}
