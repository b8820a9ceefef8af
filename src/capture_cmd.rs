//! `vocap capture`: the live service on V4L2 cameras (`--config RIG.toml`,
//! with the `v4l` feature), a replayed session or the in-memory synthetic
//! stage, with optional recording and the
//! HTTP status API; prints a summary table when it stops (SIGINT, `POST
//! /session/stop`, `--duration`, `--frames`, or every stream ended).

use anyhow::{Context, Result, bail};
use clap::{ArgGroup, Args, ValueEnum};
use serde_json::{Value, json};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use vocap::calib::detect::DetectConfig;
use vocap::calib::solve::WandOptions;
use vocap::geometry::rig::estimate_capture_volume;
use vocap::live::calibrate::WandCapture;
use vocap::live::control::IdleSessions;
use vocap::live::decode::{DecodeScale, reduce_background};
use vocap::live::http::{self, DEFAULT_LISTEN, LiveViews};
use vocap::live::online_spine::{OnlineSpine, OnlineSpineConfig};
use vocap::live::preview::{Preview, PreviewConfig};
use vocap::live::recorder::DiskFullAfter;
use vocap::live::stream::{loop_streams, replay_streams, synthetic_streams};
use vocap::live::{
    CameraStream, CaptureService, DiskSink, Fault, FaultyStream, FrameTap, LiveRig, Pacing,
    RecordSink, Recorder, RecorderConfig, RigConfig, ServiceConfig, SessionControl,
};
use vocap::pipeline::offline::session_backgrounds;
use vocap::segment::Background;
use vocap::session::{
    Calibration, CalibrationMetadata, ManifestCamera, Session, SessionInfo, SessionManifest,
};
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::source::synthetic::render::Renderer;
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};
use vocap::source::synthetic::wand::{PriorError, WandConfig, prior_cameras, wand_motion};

/// What `--calibrate` captures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CalibrateKind {
    /// A two-marker wand waved through the volume.
    Wand,
    /// A checkerboard (needs the `opencv` feature).
    Checkerboard,
}

#[derive(Args)]
#[command(group = ArgGroup::new("synthetic_source").args(["synthetic", "synthetic_wand"]))]
pub struct CaptureArgs {
    /// Capture from the V4L2 cameras of this rig file (config/stage20.toml,
    /// config/laptop.toml); needs a vocap built with `--features v4l`.
    #[arg(long, value_name = "RIG.toml", conflicts_with_all = ["replay", "synthetic"])]
    config: Option<PathBuf>,
    /// With --config: print the parsed rig (cameras, formats, estimated USB
    /// load) and exit, without opening any device.
    #[arg(long, requires = "config")]
    check: bool,
    /// Replay this recorded session as live cameras (one capture thread per
    /// camera, frames at their recorded timestamps).
    #[arg(long, value_name = "SESSION", conflicts_with = "synthetic")]
    replay: Option<PathBuf>,
    /// Pace the replay in real time (default: as fast as frames decode,
    /// waiting for the workers instead of dropping).
    #[arg(long, requires = "replay", conflicts_with = "rate")]
    realtime: bool,
    /// Pace the replay at RATE times real time (e.g. 4 for an overload
    /// check: frames are dropped, counted, never queued without bound).
    #[arg(long, requires = "replay")]
    rate: Option<f64>,
    /// Replay: decode every frame reduced by this factor (1, 2, 4 or 8;
    /// JPEG frames in the DCT domain, others box-filtered) and run the
    /// stages on cameras reduced to match: 4x (16x) fewer pixels to
    /// segment and carve, enough while a voxel projects to several pixels.
    /// Not with --record or --calibrate (they need the full frames).
    #[arg(long, value_name = "N", default_value_t = 1, requires = "replay")]
    decode_scale: u32,
    /// Capture the in-memory synthetic stage showing this creature
    /// (starfish, quadruped, biped, tarantula): a loop of frame sets is
    /// rendered first, then delivered at --fps in real time.
    #[arg(long, value_name = "CREATURE", conflicts_with = "synthetic_wand")]
    synthetic: Option<CreatureKind>,
    /// Capture the synthetic stage with a wand waved through the volume
    /// (for --calibrate wand; the prior calibration is perturbed as in
    /// `vocap synth --calibration wand`).
    #[arg(long, conflicts_with = "replay", requires = "calibrate")]
    synthetic_wand: bool,
    /// Synthetic: cameras on the ring.
    #[arg(long, default_value_t = 20, requires = "synthetic_source")]
    cameras: usize,
    /// Synthetic: image size WIDTHxHEIGHT.
    #[arg(long, default_value = "640x480", value_parser = vocap::source::synthetic::stage::parse_size, requires = "synthetic_source")]
    size: (u32, u32),
    /// Synthetic: frames per second delivered by each camera.
    #[arg(long, default_value_t = 30.0, requires = "synthetic_source")]
    fps: f64,
    /// Synthetic: frame sets rendered into the loop (default 15; a wand
    /// needs more to sweep the volume, e.g. 120).
    #[arg(long, default_value_t = 15, requires = "synthetic_source")]
    loop_frames: usize,
    /// Synthetic: random seed of the stage.
    #[arg(long, default_value_t = 0, requires = "synthetic_source")]
    seed: u64,
    /// Calibration capture: detect the wand live (per-camera counts,
    /// coverage, co-observation graph, running wand score in /status and
    /// on the page) and solve when the capture stops, writing
    /// --calibration-out and its report. `checkerboard` needs the opencv
    /// feature.
    #[arg(long, value_name = "KIND", conflicts_with = "idle")]
    calibrate: Option<CalibrateKind>,
    /// Calibration capture: the calibration file to write (anipose; the
    /// report goes beside it as NAME.report.json).
    #[arg(long, value_name = "FILE", requires = "calibrate")]
    calibration_out: Option<PathBuf>,
    /// Calibration capture: distance between the wand's two markers,
    /// session units.
    #[arg(long, default_value_t = 0.5, value_name = "L", requires = "calibrate")]
    wand_length: f64,
    /// Start without a session: the cameras stream and the page is live;
    /// POST /session/start begins one (recording into a new numbered
    /// directory under --record-root when given), POST /session/stop
    /// finalizes it (and its Spine) and goes back to idle. Runs until
    /// SIGINT, --duration or --frames.
    #[arg(long, conflicts_with = "record")]
    idle: bool,
    /// With --idle: record each session into ROOT/<name>-<nnn>/, its final
    /// Spine into ROOT/<name>-<nnn>-out/.
    #[arg(long, value_name = "ROOT", requires = "idle")]
    record_root: Option<PathBuf>,
    /// Write the final Spine (spine.json, skeletons/) of the session here
    /// when it stops (default with --record DIR: DIR-out).
    #[arg(long, value_name = "DIR", conflicts_with = "idle")]
    spine_out: Option<PathBuf>,
    /// Record every delivered frame into this new session directory
    /// (crash-safe; `vocap inspect` / `vocap process` read it).
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// Record frames that the camera did not encode as JPEG at this quality
    /// (default 90 when given without a value) instead of PNG; a rig's
    /// YUYV cameras always are (its `record.jpeg_quality`).
    #[arg(long, value_name = "QUALITY", num_args = 0..=1, default_missing_value = "90", requires = "record")]
    record_jpeg: Option<u8>,
    /// Serve GET /status, GET /metrics, POST /session/start|stop here
    /// (default 127.0.0.1:8750, or the rig file's `rig.listen`).
    #[arg(long, value_name = "ADDR:PORT")]
    listen: Option<SocketAddr>,
    /// Bearer token the control endpoints demand (required to listen on a
    /// non-loopback address).
    #[arg(long)]
    token: Option<String>,
    /// Stop after this many seconds.
    #[arg(long, value_name = "S", conflicts_with = "frames")]
    duration: Option<f64>,
    /// Stop after this many frame sets.
    #[arg(long, value_name = "N")]
    frames: Option<u64>,
    /// Worker threads taking frame sets from the ring buffer.
    #[arg(long, default_value_t = 2)]
    workers: usize,
    /// Frame sets the ring buffer holds (drop-oldest beyond, when paced).
    #[arg(long, default_value_t = 2)]
    ring: usize,
    /// Longest wait of sync for a set's late cameras, milliseconds
    /// (default: two frame periods when paced, 2000 unpaced); raise it for
    /// replay whose decoding lags.
    #[arg(long, value_name = "MS")]
    sync_wait: Option<u64>,
    /// Stop each frame set at the surface: skip the per-frame skeleton
    /// (limb tips |E_t| in /status), e.g. to measure the volume stages.
    #[arg(long)]
    no_skeleton: bool,
    /// Run the per-frame skeleton on the carve reduced by this factor (a
    /// coarse voxel per N^3 block, majority vote) and surfaced again: about
    /// N^2 times fewer triangles for the skeleton, which is what lets the
    /// live chain keep up; the page's mesh stays at the carve's resolution
    /// and `vocap process` of a recording is never coarsened. 1: the
    /// carve's own surface. Default: the rig file's `rig.skeleton_coarsen`,
    /// else 1.
    #[arg(long, value_name = "N")]
    skeleton_coarsen: Option<usize>,
    /// Write the final status as JSON to this file.
    #[arg(long, value_name = "FILE")]
    status_json: Option<PathBuf>,
    /// Inject a fault (drills and tests): end:CAM@N (stream ends after N
    /// frames), wrong-size:CAM@N, backwards:CAM@N (timestamps jump back 1 s
    /// at frame N), stall:CAM@N[/K] (the camera stops delivering at frame N,
    /// K reconnect attempts fail, default 2, then it resumes), disk-full@N
    /// (the recording disk fills after N files).
    #[arg(long, hide = true, value_name = "FAULT")]
    inject: Vec<String>,
    #[command(flatten)]
    volume: crate::VolumeArgs,
}

/// A parsed `--inject`.
enum Injection {
    Camera(String, Fault),
    DiskFull(usize),
}

fn parse_injection(s: &str) -> Result<Injection> {
    let bad = || {
        anyhow::anyhow!(
            "--inject {s:?}: expected end:CAM@N, wrong-size:CAM@N, backwards:CAM@N, stall:CAM@N[/K] or disk-full@N"
        )
    };
    if let Some(n) = s.strip_prefix("disk-full@") {
        return Ok(Injection::DiskFull(n.parse().map_err(|_| bad())?));
    }
    let (kind, rest) = s.split_once(':').ok_or_else(bad)?;
    let (cam, n) = rest.split_once('@').ok_or_else(bad)?;
    if kind == "stall" {
        let (n, failures) = n.split_once('/').unwrap_or((n, "2"));
        let fault = Fault::StallAt {
            at: n.parse().map_err(|_| bad())?,
            failures: failures.parse().map_err(|_| bad())?,
        };
        return Ok(Injection::Camera(cam.to_string(), fault));
    }
    let n: usize = n.parse().map_err(|_| bad())?;
    let fault = match kind {
        "end" => Fault::EndAfter(n),
        "wrong-size" => Fault::WrongSizeFrom(n),
        "backwards" => Fault::BackwardsAt(n),
        _ => return Err(bad()),
    };
    Ok(Injection::Camera(cam.to_string(), fault))
}

/// What the rig is, plus what recording needs.
struct Prepared {
    rig: LiveRig,
    calibration: Calibration,
    name: String,
    units: String,
    pacing: Pacing,
}

fn prepare_synthetic(args: &CaptureArgs, kind: CreatureKind) -> Result<Prepared> {
    if !(2..=64).contains(&args.cameras) {
        bail!("--cameras must be between 2 and 64 (got {})", args.cameras);
    }
    if !(args.fps > 0.0 && args.fps.is_finite() && args.fps <= 1000.0) {
        bail!(
            "--fps must be a positive number up to 1000 (got {})",
            args.fps
        );
    }
    if args.loop_frames == 0 {
        bail!("--loop-frames must be at least 1");
    }
    let stage = StageConfig {
        cameras: args.cameras,
        width: args.size.0,
        height: args.size.1,
        seed: args.seed,
        ..StageConfig::default()
    };
    let cameras = stage_cameras(&stage)?;
    let renderer = Renderer::new(cameras.clone(), stage.seed);
    let creature = Creature::new(kind, 1.0)?;
    let t = Instant::now();
    let streams = synthetic_streams(
        &creature,
        &renderer,
        args.fps,
        args.loop_frames,
        args.frames.map(|n| n as usize),
    );
    tracing::info!(
        "rendered a loop of {} frame sets x {} cameras in {:.1} s",
        args.loop_frames,
        cameras.len(),
        t.elapsed().as_secs_f64()
    );
    let backgrounds = (0..cameras.len())
        .map(|c| {
            Background::from_plate(cameras[c].name.clone(), renderer.clean_plate(c, stage.seed))
        })
        .collect();
    Ok(Prepared {
        calibration: Calibration {
            cameras: cameras.clone(),
            metadata: CalibrationMetadata {
                adjusted: Some(false),
                error: Some(0.0),
                extra: Default::default(),
            },
        },
        rig: LiveRig {
            cameras,
            streams: streams
                .into_iter()
                .map(|s| Box::new(s) as Box<dyn CameraStream>)
                .collect(),
            backgrounds,
            volume: stage.volume,
            fps: args.fps,
            start_ns: 0,
        },
        name: format!("capture-{kind}"),
        units: "m".into(),
        pacing: Pacing::Speed(1.0),
    })
}

fn prepare_synthetic_wand(args: &CaptureArgs) -> Result<Prepared> {
    if !(2..=64).contains(&args.cameras) {
        bail!("--cameras must be between 2 and 64 (got {})", args.cameras);
    }
    if !(args.fps > 0.0 && args.fps.is_finite() && args.fps <= 1000.0) {
        bail!(
            "--fps must be a positive number up to 1000 (got {})",
            args.fps
        );
    }
    if args.loop_frames < 2 {
        bail!("--loop-frames must be at least 2 for a wand");
    }
    let stage = StageConfig {
        cameras: args.cameras,
        width: args.size.0,
        height: args.size.1,
        seed: args.seed,
        ..StageConfig::default()
    };
    let truth = stage_cameras(&stage)?;
    let wand = WandConfig {
        length: args.wand_length,
        ..WandConfig::default()
    };
    wand.validate(&stage.volume)?;
    let renderer = Renderer::new(truth.clone(), stage.seed).emissive();
    let poses = wand_motion(&wand, &stage.volume, args.loop_frames, stage.seed);
    let t = Instant::now();
    let sets: Vec<_> = {
        use rayon::prelude::*;
        poses
            .par_iter()
            .enumerate()
            .map(|(i, p)| renderer.render_frame_set(&p.bones(&wand), i))
            .collect()
    };
    tracing::info!(
        "rendered a wand loop of {} frame sets in {:.1} s",
        sets.len(),
        t.elapsed().as_secs_f64()
    );
    let streams = loop_streams(&truth, sets, args.fps, args.frames.map(|n| n as usize));
    let prior = prior_cameras(&truth, &PriorError::default(), stage.seed);
    let backgrounds = blank_backgrounds(&prior);
    Ok(Prepared {
        calibration: Calibration {
            cameras: prior.clone(),
            metadata: CalibrationMetadata {
                adjusted: Some(false),
                error: None,
                extra: Default::default(),
            },
        },
        rig: LiveRig {
            cameras: prior,
            streams: streams
                .into_iter()
                .map(|s| Box::new(s) as Box<dyn CameraStream>)
                .collect(),
            backgrounds,
            volume: stage.volume,
            fps: args.fps,
            start_ns: 0,
        },
        name: "capture-wand".into(),
        units: "m".into(),
        pacing: Pacing::Speed(1.0),
    })
}

/// Black clean plates: calibration capture segments nothing.
fn blank_backgrounds(cameras: &[vocap::geometry::Camera]) -> Vec<Background> {
    cameras
        .iter()
        .map(|c| Background::from_plate(c.name.clone(), image::RgbImage::new(c.width, c.height)))
        .collect()
}

fn prepare_replay(args: &CaptureArgs, dir: &Path) -> Result<Prepared> {
    let session = Session::open(dir)?;
    let calibration = session.require_calibration()?.clone();
    let cameras = session.cameras()?.to_vec();
    let volume = match session.manifest().volume {
        Some(v) => v,
        None => estimate_capture_volume(&cameras).ok_or_else(|| {
            anyhow::anyhow!(
                "{}: session.toml has no [volume] and the cameras do not look at a common region; add [volume] min, max",
                dir.display()
            )
        })?,
    };
    let scale = DecodeScale::new(args.decode_scale).ok_or_else(|| {
        anyhow::anyhow!(
            "--decode-scale must be 1, 2, 4 or 8 (got {})",
            args.decode_scale
        )
    })?;
    let backgrounds = if args.calibrate.is_some() {
        blank_backgrounds(&cameras)
    } else {
        session_backgrounds(&session)?
            .iter()
            .map(|b| reduce_background(b, scale))
            .collect()
    };
    // The stages see every image reduced: so must their cameras.
    let cameras: Vec<_> = cameras
        .iter()
        .map(|c| c.downscaled(scale.factor()))
        .collect();
    if scale.is_reduced() {
        tracing::info!(
            "decoding at 1/{}: the stages see {}x{} images",
            scale.factor(),
            cameras.first().map_or(0, |c| c.width),
            cameras.first().map_or(0, |c| c.height)
        );
    }
    let pacing = match (args.realtime, args.rate) {
        (true, _) => Pacing::Speed(1.0),
        (false, Some(r)) if r > 0.0 && r.is_finite() => Pacing::Speed(r),
        (false, Some(r)) => bail!("--rate must be a positive number (got {r})"),
        (false, None) => Pacing::Unpaced,
    };
    let fps = session.fps();
    let name = format!("capture-{}", session.manifest().session.name);
    let units = session.manifest().session.units.clone();
    let session = Arc::new(session);
    let streams = replay_streams(session, scale);
    let start_ns = streams
        .iter()
        .filter_map(|s| s.first_timestamp_ns())
        .min()
        .unwrap_or(0);
    Ok(Prepared {
        calibration,
        rig: LiveRig {
            cameras,
            streams: streams
                .into_iter()
                .map(|s| Box::new(s) as Box<dyn CameraStream>)
                .collect(),
            backgrounds,
            volume,
            fps,
            start_ns,
        },
        name,
        units,
        pacing,
    })
}

/// `--config`: the rig's cameras, opened (feature `v4l`).
#[cfg(feature = "v4l")]
fn prepare_rig(rig: &RigConfig) -> Result<Prepared> {
    use vocap::live::v4l::device::{V4lSettings, V4lStream, monotonic_now_ns};
    use vocap::live::v4l::{placements, usb};
    let placed: Vec<_> = placements(&rig.cameras, &rig.usb)
        .into_iter()
        .map(|(p, _)| p)
        .collect();
    let loads = usb::bus_loads(&placed, &rig.usb);
    for w in loads.iter().filter_map(|l| l.warning()) {
        tracing::warn!("{w}");
        eprintln!("warning: {w}");
    }
    let origin = monotonic_now_ns();
    let mut streams = Vec::new();
    let mut failed = Vec::new();
    for (cam, p) in rig.cameras.iter().zip(&placed) {
        let bus = loads
            .iter()
            .find(|l| l.bus.is_some() && l.bus == p.bus)
            .cloned();
        let settings = V4lSettings {
            camera: cam.clone(),
            buffers: rig.rig.buffers,
            timeout: Duration::from_millis(rig.rig.frame_timeout_ms),
            clock_origin_ns: origin,
            bus,
        };
        match V4lStream::open(settings) {
            Ok(s) => streams.push(s),
            Err(e) => failed.push(format!("camera {}: {e}", cam.name)),
        }
    }
    if !failed.is_empty() {
        bail!(
            "{}: {} of {} cameras could not be opened:\n  {}",
            rig.path.display(),
            failed.len(),
            rig.cameras.len(),
            failed.join("\n  ")
        );
    }
    // The background of each camera: the median of its first frames, the
    // subject out of the volume (thesis 4.2).
    let n = rig.rig.background_frames;
    eprintln!("vocap capture: grabbing {n} background frames per camera; keep the volume empty");
    let backgrounds: Vec<Result<Background>> = std::thread::scope(|scope| {
        let handles: Vec<_> = streams
            .iter_mut()
            .map(|s| {
                scope.spawn(move || -> Result<Background> {
                    let mut images = Vec::with_capacity(n);
                    let mut errors = 0;
                    while images.len() < n {
                        match s.next_frame() {
                            Ok(Some(f)) => images.push(f.image),
                            Ok(None) => bail!("camera {}: stream ended", s.name()),
                            Err(e) if errors < 10 => {
                                errors += 1;
                                tracing::warn!("{e}");
                                if s.is_down() {
                                    // Reopen it (as the capture thread
                                    // would), after a short wait.
                                    std::thread::sleep(Duration::from_millis(250));
                                    if let Err(e) = s.reconnect() {
                                        tracing::warn!("{e}");
                                    }
                                }
                            }
                            Err(e) => bail!("{e}"),
                        }
                    }
                    let refs: Vec<&image::RgbImage> = images.iter().map(|i| &**i).collect();
                    Ok(Background::median(s.name().to_string(), &refs)?)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("a background thread panicked")))
            })
            .collect()
    });
    let backgrounds = backgrounds
        .into_iter()
        .collect::<Result<Vec<_>>>()
        .context("grabbing the backgrounds")?;
    let cameras = rig.calibration.cameras.clone();
    let volume = match rig.volume {
        Some(v) => v,
        None => estimate_capture_volume(&cameras).ok_or_else(|| {
            anyhow::anyhow!(
                "{}: no [volume] and the cameras do not look at a common region; add [volume] min, max",
                rig.path.display()
            )
        })?,
    };
    Ok(Prepared {
        calibration: rig.calibration.clone(),
        rig: LiveRig {
            cameras,
            streams: streams
                .into_iter()
                .map(|s| Box::new(s) as Box<dyn CameraStream>)
                .collect(),
            backgrounds,
            volume,
            fps: rig.rig.fps,
            // Pace from now: frames arrive when captured, never ahead.
            start_ns: monotonic_now_ns().saturating_sub(origin),
        },
        name: format!("capture-{}", rig.rig.name),
        units: rig.rig.units.clone(),
        pacing: Pacing::Speed(1.0),
    })
}

/// `--config` in a vocap built without V4L2.
#[cfg(not(feature = "v4l"))]
fn prepare_rig(rig: &RigConfig) -> Result<Prepared> {
    bail!(
        "{}: this vocap was built without V4L2 camera support; rebuild it with `cargo build --release --features v4l` \
         (`vocap capture --config {} --check` tests the config without cameras)",
        rig.path.display(),
        rig.path.display()
    )
}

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
    if let Some(d) = args.duration
        && !(d > 0.0 && d.is_finite())
    {
        bail!("--duration must be a positive number of seconds (got {d})");
    }
    if args.frames == Some(0) {
        bail!("--frames must be at least 1");
    }
    if args.volume.exclude_inconsistent {
        bail!(
            "--exclude-inconsistent is for `vocap process`; capture does not exclude cameras yet"
        );
    }
    if let Some(n) = args.skeleton_coarsen
        && !(1..=8).contains(&n)
    {
        bail!("--skeleton-coarsen must be a factor from 1 to 8 (got {n})");
    }
    let injections: Vec<Injection> = args
        .inject
        .iter()
        .map(|s| parse_injection(s))
        .collect::<Result<_>>()?;
    if args.decode_scale != 1
        && (args.record.is_some() || args.record_root.is_some() || args.calibrate.is_some())
    {
        bail!(
            "--decode-scale {} reduces the frames the stages see; --record, --record-root and --calibrate need them at full size: leave it out",
            args.decode_scale
        );
    }
    if args.calibrate == Some(CalibrateKind::Checkerboard) {
        bail!(
            "--calibrate checkerboard needs the OpenCV corner detector (build with --features opencv); --calibrate wand works without it"
        );
    }
    if args.calibrate.is_some() && args.calibration_out.is_none() {
        bail!("--calibrate needs --calibration-out FILE (the calibration.toml to write)");
    }
    if args.calibrate.is_some() && !(args.wand_length.is_finite() && args.wand_length > 0.0) {
        bail!(
            "--wand-length must be a positive length (got {})",
            args.wand_length
        );
    }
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
    let mut disk_full = None;
    let rig = &mut prepared.rig;
    let mut faults: Vec<Option<Fault>> = vec![None; rig.cameras.len()];
    for inj in injections {
        match inj {
            Injection::DiskFull(n) => disk_full = Some(n),
            Injection::Camera(cam, fault) => {
                let c = rig
                    .cameras
                    .iter()
                    .position(|c| c.name == cam)
                    .or_else(|| cam.parse::<usize>().ok().filter(|&c| c < rig.cameras.len()))
                    .ok_or_else(|| anyhow::anyhow!("--inject: no camera {cam:?}"))?;
                faults[c] = Some(fault);
            }
        }
    }
    rig.streams = std::mem::take(&mut rig.streams)
        .into_iter()
        .zip(faults)
        .map(|(stream, fault)| match fault {
            Some(f) => Box::new(FaultyStream::new(stream, f)) as Box<dyn CameraStream>,
            None => stream,
        })
        .collect();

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
    eprintln!(
        "vocap capture: {cameras} cameras; status on http://{}/status",
        server.local_addr()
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
            let status = handle.status();
            eprintln!(
                "  {:>6.1} s  {} frame sets, {} processed, {:.1}/s, queue {}/{}, p95 end-to-end {}",
                status.uptime_s,
                status.frame_sets,
                status.frames_processed,
                status.throughput_fps,
                status.queue.depth,
                status.queue.capacity,
                status
                    .latency_ms
                    .end_to_end
                    .map(|p| format!("{:.0} ms", p.p95))
                    .unwrap_or_else(|| "-".into())
            );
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
        let done = final_spine(o, out);
        println!("  final Spine: {done}");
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

/// Where the final Spine of a recording in `dir` goes: `dir-out` beside it.
fn sibling_out(dir: &Path) -> PathBuf {
    let mut name = dir.file_name().unwrap_or_default().to_os_string();
    name.push("-out");
    dir.with_file_name(name)
}

/// Compute the session's final offline Spine and write it under `out`;
/// what was written (or why not) as JSON.
fn final_spine(online: &OnlineSpine, out: &Path) -> Value {
    let skeletons = online.take_session();
    if skeletons.is_empty() {
        return json!({ "dir": out.display().to_string(), "error": "no skeletons in this session" });
    }
    match online.write_final(&skeletons, out) {
        Ok(built) => json!({
            "dir": out.display().to_string(),
            "frames": built.spine.frame_indices.len(),
            "k": built.spine.tip_limbs().len(),
            "limbs": built.spine.limbs.len(),
        }),
        Err(e) => {
            tracing::warn!("final Spine into {}: {e}", out.display());
            json!({ "dir": out.display().to_string(), "error": e.to_string() })
        }
    }
}

/// Solve the wand calibration from what was captured and write it.
fn calibrate_at_stop(wand: &WandCapture, out: &Path) -> Result<()> {
    let live = wand.summary();
    println!(
        "wand capture: {} frame sets, {} with the wand in 2+ cameras{}",
        live.frames,
        live.usable_frames,
        live.alarm
            .as_ref()
            .map(|a| format!("; {a}"))
            .unwrap_or_default()
    );
    let solution = wand
        .solve(&WandOptions::default())
        .context("solving the wand calibration")?;
    let report = wand.write(&solution, out)?;
    print!("{}", solution.report.table());
    println!("  calibration        {}", out.display());
    println!("  report             {}", report.display());
    Ok(())
}
