//! `vocap capture`'s command line: the flags, their checks, and the
//! faults `--inject` names.

use anyhow::{Result, bail};
use clap::{ArgGroup, Args, ValueEnum};
use std::net::{SocketAddr, ToSocketAddrs};
use std::path::PathBuf;
use vocap::live::Fault;
use vocap::source::synthetic::creature::CreatureKind;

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
    pub(super) config: Option<PathBuf>,
    /// With --config: print the parsed rig (cameras, formats, estimated USB
    /// load) and exit, without opening any device.
    #[arg(long, requires = "config")]
    pub(super) check: bool,
    /// Replay this recorded session as live cameras (one capture thread per
    /// camera, frames at their recorded timestamps).
    #[arg(long, value_name = "SESSION", conflicts_with = "synthetic")]
    pub(super) replay: Option<PathBuf>,
    /// Pace the replay in real time (default: as fast as frames are read,
    /// waiting for the workers instead of dropping).
    #[arg(long, requires = "replay", conflicts_with = "rate")]
    pub(super) realtime: bool,
    /// Pace the replay at RATE times real time (e.g. 4 for an overload
    /// check: frames are dropped, counted, never queued without bound).
    #[arg(long, requires = "replay")]
    pub(super) rate: Option<f64>,
    /// Replay: decode every frame reduced by this factor (1, 2, 4 or 8;
    /// JPEG frames in the DCT domain, by the worker that processes their
    /// set; PNG frames on the capture thread, box-filtered) and run the
    /// stages on cameras reduced to match: 4x (16x) fewer pixels to
    /// segment and carve, enough while a voxel projects to several pixels.
    /// Not with --record or --calibrate (they need the full frames).
    #[arg(long, value_name = "N", default_value_t = 1, requires = "replay")]
    pub(super) decode_scale: u32,
    /// Capture the in-memory synthetic stage showing this creature
    /// (starfish, quadruped, biped, tarantula): a loop of frame sets is
    /// rendered first, then delivered at --fps in real time.
    #[arg(long, value_name = "CREATURE", conflicts_with = "synthetic_wand")]
    pub(super) synthetic: Option<CreatureKind>,
    /// Capture the synthetic stage with a wand waved through the volume
    /// (for --calibrate wand; the prior calibration is perturbed as in
    /// `vocap synth --calibration wand`).
    #[arg(long, conflicts_with = "replay", requires = "calibrate")]
    pub(super) synthetic_wand: bool,
    /// Synthetic: cameras on the ring.
    #[arg(long, default_value_t = 20, requires = "synthetic_source")]
    pub(super) cameras: usize,
    /// Synthetic: image size WIDTHxHEIGHT.
    #[arg(long, default_value = "640x480", value_parser = vocap::source::synthetic::stage::parse_size, requires = "synthetic_source")]
    pub(super) size: (u32, u32),
    /// Synthetic: frames per second delivered by each camera.
    #[arg(long, default_value_t = 30.0, requires = "synthetic_source")]
    pub(super) fps: f64,
    /// Synthetic: frame sets rendered into the loop (default 15; a wand
    /// needs more to sweep the volume, e.g. 120).
    #[arg(long, default_value_t = 15, requires = "synthetic_source")]
    pub(super) loop_frames: usize,
    /// Synthetic: random seed of the stage.
    #[arg(long, default_value_t = 0, requires = "synthetic_source")]
    pub(super) seed: u64,
    /// Calibration capture: detect the wand live (per-camera counts,
    /// coverage, co-observation graph, running wand score in /status and
    /// on the page) and solve when the capture stops, writing
    /// --calibration-out and its report. `checkerboard` needs the opencv
    /// feature.
    #[arg(long, value_name = "KIND", conflicts_with = "idle")]
    pub(super) calibrate: Option<CalibrateKind>,
    /// Calibration capture: the calibration file to write (anipose; the
    /// report goes beside it as NAME.report.json).
    #[arg(long, value_name = "FILE", requires = "calibrate")]
    pub(super) calibration_out: Option<PathBuf>,
    /// Calibration capture: distance between the wand's two markers,
    /// session units.
    #[arg(long, default_value_t = 0.5, value_name = "L", requires = "calibrate")]
    pub(super) wand_length: f64,
    /// Start without a session: the cameras stream and the page is live;
    /// POST /session/start begins one (recording into a new numbered
    /// directory under --record-root when given), POST /session/stop
    /// finalizes it (and its Spine) and goes back to idle. Runs until
    /// SIGINT, --duration or --frames.
    #[arg(long, conflicts_with = "record")]
    pub(super) idle: bool,
    /// With --idle: record each session into ROOT/<name>-<nnn>/, its final
    /// Spine into ROOT/<name>-<nnn>-out/.
    #[arg(long, value_name = "ROOT", requires = "idle")]
    pub(super) record_root: Option<PathBuf>,
    /// Write the final Spine (spine.json, skeletons/) of the session here
    /// when it stops (default with --record DIR: DIR-out).
    #[arg(long, value_name = "DIR", conflicts_with = "idle")]
    pub(super) spine_out: Option<PathBuf>,
    /// Record every delivered frame into this new session directory
    /// (crash-safe; `vocap inspect` / `vocap process` read it).
    #[arg(long, value_name = "DIR")]
    pub(super) record: Option<PathBuf>,
    /// Record frames that the camera did not encode as JPEG at this quality
    /// (default 90 when given without a value) instead of PNG; a rig's
    /// YUYV cameras always are (its `record.jpeg_quality`).
    #[arg(long, value_name = "QUALITY", num_args = 0..=1, default_missing_value = "90", requires = "record")]
    pub(super) record_jpeg: Option<u8>,
    /// Serve the live page (GET /), GET /status, GET /metrics and POST
    /// /session/start|stop here: HOST:PORT, HOST an address or a name such
    /// as localhost (default 127.0.0.1:8750, or the rig file's
    /// `rig.listen`).
    #[arg(long, value_name = "HOST:PORT", value_parser = parse_listen)]
    pub(super) listen: Option<SocketAddr>,
    /// Bearer token the control endpoints demand (required to listen on a
    /// non-loopback address).
    #[arg(long)]
    pub(super) token: Option<String>,
    /// Stop after this many seconds.
    #[arg(long, value_name = "S", conflicts_with = "frames")]
    pub(super) duration: Option<f64>,
    /// Stop after this many frame sets.
    #[arg(long, value_name = "N")]
    pub(super) frames: Option<u64>,
    /// Worker threads taking frame sets from the ring buffer.
    #[arg(long, default_value_t = 2)]
    pub(super) workers: usize,
    /// Frame sets the ring buffer holds (drop-oldest beyond, when paced).
    #[arg(long, default_value_t = 2)]
    pub(super) ring: usize,
    /// Longest wait of sync for a set's late cameras, milliseconds
    /// (default: two frame periods when paced, 2000 unpaced); raise it for
    /// a PNG replay whose decoding (on the capture threads) lags.
    #[arg(long, value_name = "MS")]
    pub(super) sync_wait: Option<u64>,
    /// Stop each frame set at the surface: skip the per-frame skeleton
    /// (limb tips |E_t| in /status), e.g. to measure the volume stages.
    #[arg(long)]
    pub(super) no_skeleton: bool,
    /// Run the per-frame skeleton on the carve reduced by this factor (a
    /// coarse voxel per N^3 block, majority vote) and surfaced again: about
    /// N^2 times fewer triangles for the skeleton, which is what lets the
    /// live chain keep up; the page's mesh stays at the carve's resolution
    /// and `vocap process` of a recording is never coarsened. 1: the
    /// carve's own surface. Default: the rig file's `rig.skeleton_coarsen`,
    /// else 1.
    #[arg(long, value_name = "N")]
    pub(super) skeleton_coarsen: Option<usize>,
    /// Write the final status as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub(super) status_json: Option<PathBuf>,
    /// Inject a fault (drills and tests): end:CAM@N (stream ends after N
    /// frames), wrong-size:CAM@N, backwards:CAM@N (timestamps jump back 1 s
    /// at frame N), stall:CAM@N[/K] (the camera stops delivering at frame N,
    /// K reconnect attempts fail, default 2, then it resumes), disk-full@N
    /// (the recording disk fills after N files).
    #[arg(long, hide = true, value_name = "FAULT")]
    pub(super) inject: Vec<String>,
    #[command(flatten)]
    pub(super) volume: crate::VolumeArgs,
}

/// A parsed `--inject`.
pub(super) enum Injection {
    Camera(String, Fault),
    DiskFull(usize),
}

/// `--listen HOST:PORT`: a socket address, or a host name resolved to its
/// first address (IPv4 first, so `localhost` is 127.0.0.1).
pub(super) fn parse_listen(s: &str) -> Result<SocketAddr, String> {
    if let Ok(addr) = s.parse::<SocketAddr>() {
        return Ok(addr);
    }
    let hint = "expected HOST:PORT, e.g. 127.0.0.1:8750, localhost:8750 or 0.0.0.0:8750";
    let addrs: Vec<SocketAddr> = s
        .to_socket_addrs()
        .map_err(|e| format!("{s}: {e} ({hint})"))?
        .collect();
    addrs
        .iter()
        .find(|a| a.is_ipv4())
        .or(addrs.first())
        .copied()
        .ok_or_else(|| format!("{s}: no address ({hint})"))
}

pub(super) fn parse_injection(s: &str) -> Result<Injection> {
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

impl CaptureArgs {
    /// Check the flags that clap cannot (ranges, combinations) in the order
    /// the user reads them, and parse the `--inject` faults.
    pub(super) fn validate(&self) -> Result<Vec<Injection>> {
        if let Some(d) = self.duration
            && !(d > 0.0 && d.is_finite())
        {
            bail!("--duration must be a positive number of seconds (got {d})");
        }
        if self.frames == Some(0) {
            bail!("--frames must be at least 1");
        }
        if self.volume.exclude_inconsistent {
            bail!(
                "--exclude-inconsistent is for `vocap process`; capture does not exclude cameras yet"
            );
        }
        if let Some(n) = self.skeleton_coarsen
            && !(1..=8).contains(&n)
        {
            bail!("--skeleton-coarsen must be a factor from 1 to 8 (got {n})");
        }
        let injections: Vec<Injection> = self
            .inject
            .iter()
            .map(|s| parse_injection(s))
            .collect::<Result<_>>()?;
        if self.decode_scale != 1
            && (self.record.is_some() || self.record_root.is_some() || self.calibrate.is_some())
        {
            bail!(
                "--decode-scale {} reduces the frames the stages see; --record, --record-root and --calibrate need them at full size: leave it out",
                self.decode_scale
            );
        }
        if self.calibrate == Some(CalibrateKind::Checkerboard) {
            bail!(
                "--calibrate checkerboard needs the OpenCV corner detector (build with --features opencv); --calibrate wand works without it"
            );
        }
        if self.calibrate.is_some() && self.calibration_out.is_none() {
            bail!("--calibrate needs --calibration-out FILE (the calibration.toml to write)");
        }
        if self.calibrate.is_some() && !(self.wand_length.is_finite() && self.wand_length > 0.0) {
            bail!(
                "--wand-length must be a positive length (got {})",
                self.wand_length
            );
        }
        Ok(injections)
    }
}
