//! What `vocap capture` captures from, made ready for the service: the
//! in-memory synthetic stage (a creature or a wand), a replayed session
//! (its JPEG frames decoded by the workers, at `--decode-scale`), or the V4L2 cameras of a rig file; the
//! cameras, streams, backgrounds and volume of each, and the faults
//! `--inject` wraps the streams in.

use super::args::{CaptureArgs, Injection};
use anyhow::{Result, bail};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;
use vocap::geometry::rig::estimate_capture_volume;
use vocap::live::decode::{DecodeScale, reduce_background};
use vocap::live::stream::{SyntheticStream, loop_streams, replay_streams, synthetic_streams};
use vocap::live::{CameraStream, Fault, FaultyStream, LiveRig, Pacing, RigConfig};
use vocap::pipeline::offline::session_backgrounds;
use vocap::segment::Background;
use vocap::session::{Calibration, CalibrationMetadata, Session};
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::source::synthetic::render::Renderer;
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};
use vocap::source::synthetic::wand::{PriorError, WandConfig, prior_cameras, wand_motion};

/// What the rig is, plus what recording needs.
pub(super) struct Prepared {
    pub(super) rig: LiveRig,
    pub(super) calibration: Calibration,
    pub(super) name: String,
    pub(super) units: String,
    pub(super) pacing: Pacing,
}

/// The synthetic stage of `--cameras`, `--size` and `--seed`, after
/// checking those, `--fps`, and `--loop-frames` (at least `min_loop`; `what`
/// says for what, in the error).
fn synthetic_stage(args: &CaptureArgs, min_loop: usize, what: &str) -> Result<StageConfig> {
    if !(2..=64).contains(&args.cameras) {
        bail!("--cameras must be between 2 and 64 (got {})", args.cameras);
    }
    if !(args.fps > 0.0 && args.fps.is_finite() && args.fps <= 1000.0) {
        bail!(
            "--fps must be a positive number up to 1000 (got {})",
            args.fps
        );
    }
    if args.loop_frames < min_loop {
        bail!("--loop-frames must be at least {min_loop}{what}");
    }
    Ok(StageConfig {
        cameras: args.cameras,
        width: args.size.0,
        height: args.size.1,
        seed: args.seed,
        ..StageConfig::default()
    })
}

pub(super) fn prepare_synthetic(args: &CaptureArgs, kind: CreatureKind) -> Result<Prepared> {
    let creature = Creature::new(kind, 1.0)?;
    let stage = synthetic_stage(args, 1, "")?;
    // A zoo creature gets a stage scaled to fit it.
    let stage = if creature.zoo_spec().is_some() {
        stage.fitted_to(&creature)
    } else {
        stage
    };
    let cameras = stage_cameras(&stage)?;
    let renderer = Renderer::new(cameras.clone(), stage.seed);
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
    let calibration = Calibration {
        cameras: cameras.clone(),
        metadata: CalibrationMetadata {
            adjusted: Some(false),
            error: Some(0.0),
            extra: Default::default(),
        },
    };
    Ok(synthetic_prepared(
        calibration,
        streams,
        backgrounds,
        &stage,
        args.fps,
        format!("capture-{kind}"),
    ))
}

pub(super) fn prepare_synthetic_wand(args: &CaptureArgs) -> Result<Prepared> {
    let stage = synthetic_stage(args, 2, " for a wand")?;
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
    let calibration = Calibration {
        cameras: prior,
        metadata: CalibrationMetadata {
            adjusted: Some(false),
            error: None,
            extra: Default::default(),
        },
    };
    Ok(synthetic_prepared(
        calibration,
        streams,
        backgrounds,
        &stage,
        args.fps,
        "capture-wand".into(),
    ))
}

/// A synthetic rig: the cameras of `calibration` (the truth for a creature,
/// a perturbed prior for a wand) delivering `streams` in memory at `fps`,
/// paced at real time.
fn synthetic_prepared(
    calibration: Calibration,
    streams: Vec<SyntheticStream>,
    backgrounds: Vec<Background>,
    stage: &StageConfig,
    fps: f64,
    name: String,
) -> Prepared {
    Prepared {
        rig: LiveRig {
            cameras: calibration.cameras.clone(),
            streams: streams
                .into_iter()
                .map(|s| Box::new(s) as Box<dyn CameraStream>)
                .collect(),
            backgrounds,
            volume: stage.volume,
            fps,
            start_ns: 0,
        },
        calibration,
        name,
        units: "m".into(),
        pacing: Pacing::Speed(1.0),
    }
}

pub(super) fn blank_backgrounds(cameras: &[vocap::geometry::Camera]) -> Vec<Background> {
    cameras
        .iter()
        .map(|c| Background::from_plate(c.name.clone(), image::RgbImage::new(c.width, c.height)))
        .collect()
}

pub(super) fn prepare_replay(args: &CaptureArgs, dir: &Path) -> Result<Prepared> {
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
pub(super) fn prepare_rig(rig: &RigConfig) -> Result<Prepared> {
    use anyhow::Context;
    use std::time::Duration;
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
                            Ok(Some(f)) => images.push(f.pixels().map_err(|e| {
                                anyhow::anyhow!("camera {}, background frame: {e}", s.name())
                            })?),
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
pub(super) fn prepare_rig(rig: &RigConfig) -> Result<Prepared> {
    bail!(
        "{}: this vocap was built without V4L2 camera support; rebuild it with `cargo build --release --features v4l` \
         (`vocap capture --config {} --check` tests the config without cameras)",
        rig.path.display(),
        rig.path.display()
    )
}

impl Prepared {
    /// Wrap the streams of the cameras named by `injections` in their
    /// faults; the disk-full injection (files before the disk fills), if any.
    pub(super) fn inject(&mut self, injections: Vec<Injection>) -> Result<Option<usize>> {
        let mut disk_full = None;
        let rig = &mut self.rig;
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
        Ok(disk_full)
    }
}
