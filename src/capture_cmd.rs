//! `vocap capture`: the live service on V4L2 cameras (`--config RIG.toml`,
//! with the `v4l` feature), a replayed session or the in-memory synthetic
//! stage, with optional recording and the
//! HTTP status API; prints a summary table when it stops (SIGINT, `POST
//! /session/stop`, `--duration`, `--frames`, or every stream ended).
//!
//! - `args`: the flags and their checks;
//! - `prepare`: the source made ready (synthetic, replay, rig cameras);
//! - `finish`: the progress line, the final Spine, the wand solve at stop;
//! - here: the service, its recorder, taps and HTTP server wired and run.

mod args;
mod finish;
mod prepare;

pub use args::CaptureArgs;

use anyhow::{Context, Result, bail};
use finish::{calibrate_at_stop, final_spine, progress_line, sibling_out, spine_line};
use prepare::{prepare_replay, prepare_rig, prepare_synthetic, prepare_synthetic_wand};
use serde_json::Value;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use vocap::calib::detect::DetectConfig;
use vocap::calib::solve::WandOptions;
use vocap::live::calibrate::WandCapture;
use vocap::live::control::IdleSessions;
use vocap::live::http::{self, DEFAULT_LISTEN, LiveViews};
use vocap::live::online_spine::{OnlineSpine, OnlineSpineConfig};
use vocap::live::preview::{Preview, PreviewConfig};
use vocap::live::recorder::DiskFullAfter;
use vocap::live::{
    CaptureService, DiskSink, FrameTap, RecordSink, Recorder, RecorderConfig, RigConfig,
    ServiceConfig, SessionControl,
};
use vocap::session::{ManifestCamera, SessionInfo, SessionManifest};

pub fn capture(args: CaptureArgs, quiet: bool) -> Result<()> {
    let rig_config = match &args.config {
        Some(path) => Some(RigConfig::load(path)?),
        None => None,
    };
    if let Some(rig) = &rig_config
        && args.check
    {
        let (report, warnings) = rig.check_report();
        print!("{report}");
        for w in &warnings {
            eprintln!("warning: {w}");
        }
        println!(
            "rig config OK{}",
            if warnings.is_empty() {
                String::new()
            } else {
                format!(" ({} USB warning(s))", warnings.len())
            }
        );
        return Ok(());
    }
    let listen = args
        .listen
        .or(rig_config.as_ref().map(|r| r.rig.listen))
        .unwrap_or_else(|| DEFAULT_LISTEN.parse().expect("the default address parses"));
    // Refuse a bad address before any work.
    http::check_listen(listen, args.token.as_deref())?;
    let injections = args.validate()?;
    let mut prepared = match (&args.replay, args.synthetic, args.synthetic_wand) {
        _ if rig_config.is_some() => prepare_rig(rig_config.as_ref().expect("a rig"))?,
        (Some(dir), None, false) => {
            prepare_replay(&args, dir).with_context(|| format!("replaying {}", dir.display()))?
        }
        (None, Some(kind), false) => prepare_synthetic(&args, kind)?,
        (None, None, true) => prepare_synthetic_wand(&args)?,
        _ => bail!(
            "give --config RIG.toml, --replay SESSION, --synthetic CREATURE or --synthetic-wand"
        ),
    };
    let disk_full = prepared.inject(injections)?;

    let manifest = SessionManifest {
        session: SessionInfo {
            name: prepared.name.clone(),
            fps: prepared.rig.fps,
            frames: None,
            units: prepared.units.clone(),
            empty_frames: None,
        },
        cameras: prepared
            .rig
            .cameras
            .iter()
            .map(ManifestCamera::of)
            .collect(),
        volume: Some(prepared.rig.volume),
    };
    let recorder_config = match &rig_config {
        Some(r) => RecorderConfig {
            threads: r.record.threads,
            queue: r.record.queue,
            jpeg_quality: Some(args.record_jpeg.unwrap_or(r.record.jpeg_quality)),
        },
        None => RecorderConfig {
            jpeg_quality: args.record_jpeg,
            ..RecorderConfig::default()
        },
    };
    if let Some(q) = recorder_config.jpeg_quality
        && !(1..=100).contains(&q)
    {
        bail!("--record-jpeg must be a JPEG quality 1 to 100 (got {q})");
    }
    let make_recorder = {
        let calibration = prepared.calibration.clone();
        let backgrounds = prepared.rig.backgrounds.clone();
        move |dir: &Path| {
            let disk = DiskSink::default();
            let sink: Arc<dyn RecordSink> = match disk_full {
                Some(n) => Arc::new(DiskFullAfter::new(disk, n)),
                None => Arc::new(disk),
            };
            Recorder::start(
                dir,
                &manifest,
                &calibration,
                &backgrounds,
                sink,
                &recorder_config,
            )
        }
    };
    let recorder = match &args.record {
        Some(dir) => {
            Some(make_recorder(dir).with_context(|| format!("recording to {}", dir.display()))?)
        }
        None => None,
    };

    // The live page's previews, the online Spine, the calibration capture.
    let preview = Arc::new(Preview::new(
        prepared.rig.cameras.clone(),
        prepared.rig.volume,
        PreviewConfig::default(),
    ));
    let online = (args.calibrate.is_none() && !args.no_skeleton)
        .then(|| {
            OnlineSpine::new(
                OnlineSpineConfig::default(),
                prepared.rig.fps,
                &prepared.units,
            )
        })
        .transpose()?
        .map(Arc::new);
    let wand = args.calibrate.map(|_| {
        Arc::new(WandCapture::new(
            prepared.rig.cameras.clone(),
            DetectConfig::default(),
            args.wand_length,
            WandOptions::default().min_shared_frames,
        ))
    });
    let mut taps: Vec<Arc<dyn FrameTap>> = vec![preview.clone()];
    if let Some(o) = &online {
        taps.push(o.clone());
    }
    if let Some(w) = &wand {
        taps.push(w.clone());
    }
    let spine_out = args
        .spine_out
        .clone()
        .or_else(|| args.record.as_deref().map(sibling_out));

    let mut stages = args.volume.options(false)?;
    // The carve's sub-pixel margin is in the masks' pixels: keep it the
    // same in full-size pixels when the stages see reduced images.
    stages.carve.pixel_margin /= args.decode_scale.max(1) as f64;
    let mut skeleton_config = vocap::skeleton::SkeletonConfig::default();
    if let Some(r) = &rig_config {
        // The rig file's stage tables (the command line's volume flags are
        // for replay and the synthetic stage).
        stages.segment = r.segment.clone();
        stages.carve = r.carve.clone();
        stages.surface = r.surface;
        skeleton_config = r.skeleton.clone();
    }
    let config = ServiceConfig {
        stages,
        skeleton: if args.no_skeleton || args.calibrate.is_some() {
            None
        } else {
            Some(vocap::skeleton::Skeletonizer::new(skeleton_config)?)
        },
        skeleton_coarsening: args
            .skeleton_coarsen
            .or(rig_config.as_ref().map(|r| r.rig.skeleton_coarsen))
            .unwrap_or(1),
        pacing: prepared.pacing,
        ring_capacity: args.ring,
        workers: args.workers,
        sync_wait: args.sync_wait.map(Duration::from_millis),
        taps,
        run_stages: args.calibrate.is_none(),
        reconnect: Default::default(),
    };
    let cameras = prepared.rig.cameras.len();
    let prepared_name = prepared.name.clone();
    let service = CaptureService::start(prepared.rig, config, recorder)?;
    let handle = service.handle();
    let idle = args.idle.then(|| {
        let begin = online.clone();
        let finish = online.clone();
        Arc::new(IdleSessions::new(
            handle.clone(),
            args.record_root.clone(),
            &prepared_name,
            Box::new(make_recorder),
            Box::new(move || {
                if let Some(o) = &begin {
                    o.begin_session();
                }
            }),
            Box::new(move |dir: Option<&Path>| {
                Ok(match (&finish, dir) {
                    (Some(o), Some(dir)) => final_spine(o, &sibling_out(dir)),
                    _ => Value::Null,
                })
            }),
        ))
    });
    let views = LiveViews {
        preview: Some(preview),
        spine: online.clone(),
        calibration: wand.clone(),
        control: idle.clone().map(|c| c as Arc<dyn SessionControl>),
    };
    let server = match http::serve(listen, args.token.clone(), handle.clone(), views) {
        Ok(s) => s,
        Err(e) => {
            let _ = service.stop();
            return Err(e.into());
        }
    };
    // The line tests and scripts wait for.
    let addr = server.local_addr();
    eprintln!(
        "vocap capture: {cameras} cameras; live page on http://{addr}/, status on http://{addr}/status"
    );

    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        ctrlc::set_handler(move || {
            if flag.swap(true, Ordering::SeqCst) {
                // A second SIGINT while finishing: give up at once. The
                // recording is still a valid session (as after kill -9).
                eprintln!("vocap capture: interrupted again; exiting without finishing");
                std::process::exit(130);
            }
        })
        .context("installing the SIGINT handler")?;
    }
    let started = Instant::now();
    let mut last_line = Instant::now();
    let why = loop {
        std::thread::sleep(Duration::from_millis(20));
        if interrupted.load(Ordering::SeqCst) {
            break "interrupted (SIGINT)";
        }
        if handle.stop_requested() {
            break "stopped by POST /session/stop";
        }
        if idle.is_none() && handle.is_finished() {
            break "every stream ended";
        }
        if args
            .duration
            .is_some_and(|d| started.elapsed().as_secs_f64() >= d)
        {
            break "--duration reached";
        }
        // Only the counter every 20 ms; the whole status (percentiles, the
        // taps' sections) every 2 s for the progress line.
        if args.frames.is_some_and(|n| handle.frame_sets() >= n) {
            break "--frames reached";
        }
        if !quiet && last_line.elapsed() >= Duration::from_secs(2) {
            last_line = Instant::now();
            eprintln!("{}", progress_line(&handle.status()));
        }
    };
    eprintln!("vocap capture: {why}; finishing the queued frame sets");
    if let Some(Ok(answer)) = idle.as_ref().and_then(|c| c.stop_if_running()) {
        eprintln!("vocap capture: the running session was finalized: {answer}");
    }
    let (status, recording) = service.stop();
    server.shutdown();
    println!("{}", status.summary_table());
    if let (Some(o), Some(out)) = (&online, &spine_out) {
        println!("  final Spine: {}", spine_line(&final_spine(o, out)));
    }
    if let (Some(w), Some(out)) = (&wand, &args.calibration_out) {
        calibrate_at_stop(w, out)?;
    }
    if let Some(path) = &args.status_json {
        let json = serde_json::to_string_pretty(&status)?;
        std::fs::write(path, json).with_context(|| format!("writing {}", path.display()))?;
    }
    match recording {
        Some(Ok(r)) => {
            if let Some(f) = &r.failed {
                eprintln!(
                    "warning: recording stopped early: {f}; the {} frames written before are intact in {}",
                    r.total_written(),
                    r.dir.display()
                );
            }
        }
        Some(Err(e)) => return Err(e.into()),
        None => {}
    }
    Ok(())
}
