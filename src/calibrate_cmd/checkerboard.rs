//! `vocap calibrate checkerboard` and `vocap synth --calibration
//! checkerboard` (thesis 4.2): argument parsing, progress
//! and reporting only. Detection is `vocap::calib::board_detect` with the
//! OpenCV corner finder, the intrinsics `vocap::calib::opencv`, the
//! extrinsics `vocap::calib::board`, the footage
//! `vocap::source::synthetic::checkerboard`.
//!
//! Without the cargo feature `opencv` the command exists but says how to
//! rebuild with it. Outputs of `... --out DIR/NAME.toml`: the anipose
//! calibration `NAME.toml` (with `[metadata] error`), the report
//! `NAME.report.json` and (for the full calibration) the plot `NAME.png`.

use anyhow::Result;
use clap::{Args, ValueEnum};
use std::path::PathBuf;
use vocap::calib::board::BoardSpec;
use vocap::source::synthetic::checkerboard::{
    CheckerboardConfig, CheckerboardSynthOptions, synthesize_checkerboard_session,
};

/// Parse `--board COLSxROWS:SQUARE` (inner corners, square side).
pub fn parse_board(text: &str) -> Result<BoardSpec, String> {
    let spec = BoardSpec::parse(text).map_err(|e| e.to_string())?;
    vocap::calib::board_detect::check_board(&spec).map_err(|e| e.to_string())?;
    Ok(spec)
}

/// Which OpenCV detector finds the corners.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
#[cfg_attr(not(feature = "opencv"), allow(dead_code))]
pub enum Method {
    /// findChessboardCornersSB (sector based) + cornerSubPix.
    Sb,
    /// findChessboardCorners + cornerSubPix.
    Classic,
}

/// `vocap calibrate checkerboard`.
#[derive(Args)]
#[cfg_attr(not(feature = "opencv"), allow(dead_code))]
pub struct CheckerboardArgs {
    /// Session directory whose frames show the board moved through the
    /// volume, or (with --intrinsics-only) a folder of images of one camera.
    session: PathBuf,
    /// The board: COLSxROWS:SQUARE, inner corners per row and per column
    /// and the square side in session units, e.g. 9x6:0.05. Use an
    /// asymmetric board (one count even, the other odd): a symmetric one
    /// looks the same turned 180 degrees and cannot be numbered.
    #[arg(long, value_name = "COLSxROWS:SQUARE", value_parser = parse_board)]
    board: BoardSpec,
    /// Output calibration file (anipose format); the report (and plot) go
    /// beside it as NAME.report.json (and NAME.png).
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Solve each camera's intrinsics only (OpenCV calibrateCamera); the
    /// poses in the output are identity.
    #[arg(long)]
    intrinsics_only: bool,
    /// Camera name for a folder of images (default: the folder's name).
    #[arg(long, value_name = "NAME")]
    camera: Option<String>,
    /// Also refine the intrinsics in the extrinsics' bundle adjustment.
    #[arg(long)]
    refine_intrinsics: bool,
    /// Flag cameras whose RMS reprojection error exceeds PX pixels (the
    /// thesis cut is 0.2); cameras above twice the rig's median are always
    /// flagged.
    #[arg(long, value_name = "PX", allow_negative_numbers = true)]
    max_rms: Option<f64>,
    /// Drop flagged cameras and solve again without them.
    #[arg(long)]
    exclude: bool,
    /// Hold the radial coefficient k3 at zero in the intrinsics (OpenCV's
    /// CALIB_FIX_K3), as OpenCV advises for lenses that are not
    /// wide-angle: k3 otherwise trades against k1, k2 and the focal length.
    #[arg(long)]
    fix_k3: bool,
    /// Square pixels: one focal length per camera (fx = fy) in the
    /// intrinsics and, with --refine-intrinsics, in the refinement. Right
    /// for nearly every modern sensor; check the camera's data sheet.
    #[arg(long)]
    square_pixels: bool,
    /// Board views over this multiple of the camera's median view error
    /// are rejected from its intrinsics.
    #[arg(long, default_value_t = 3.0, value_name = "FACTOR")]
    outlier_factor: f64,
    /// The corner detector.
    #[arg(long, value_enum, default_value = "sb")]
    method: Method,
    /// With `--method sb`: search an image upsampled twice as well
    /// (OpenCV's CALIB_CB_ACCURACY: about three times slower), for small
    /// boards the plain search misses.
    #[arg(long)]
    upsample: bool,
    /// World frame of the result: `board` (the board's first well-seen
    /// pose: origin at its first inner corner, x along its columns, y
    /// along its rows, z = x cross y into the printed face) or
    /// `floor-board:FRAME` (the board lies printed face up on the floor in
    /// frame set FRAME: origin at its first inner corner, x along its
    /// columns, z up toward the cameras, y = z cross x).
    #[arg(long, default_value = "board", value_name = "FRAME", value_parser = parse_board_world)]
    world: BoardWorld,
}

/// The world frame of a checkerboard calibration (`--world`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(not(feature = "opencv"), allow(dead_code))]
pub enum BoardWorld {
    /// `board`: the board's first well-seen pose.
    Board,
    /// `floor-board:FRAME`: the board lying on the floor in frame FRAME.
    FloorBoard(usize),
}

/// Parse `--world` of `vocap calibrate checkerboard`.
pub fn parse_board_world(text: &str) -> Result<BoardWorld, String> {
    match text.trim().split_once(':') {
        None if text.trim() == "board" => Ok(BoardWorld::Board),
        Some(("floor-board", f)) => f
            .trim()
            .parse()
            .map(BoardWorld::FloorBoard)
            .map_err(|_| format!("`{f}` is not a frame index (a whole number)")),
        _ => Err(format!("`{text}`: expected board or floor-board:FRAME")),
    }
}

/// `vocap synth --calibration checkerboard`.
pub fn synth(args: &crate::SynthArgs, quiet: bool) -> Result<()> {
    let stage = &args.stage;
    let spec = &args.calibration.board;
    let options = CheckerboardSynthOptions {
        frames: stage.frames,
        fps: stage.fps,
        stage: stage.stage_config()?,
        board: CheckerboardConfig {
            spec: *spec,
            ..CheckerboardConfig::default()
        },
        floor_board: args.calibration.floor_marks,
        ..CheckerboardSynthOptions::default()
    };
    super::write_footage(args, quiet, "checkerboard", |on_frame| {
        Ok(synthesize_checkerboard_session(
            &options, &args.out, on_frame,
        )?)
    })
}

/// `vocap calibrate checkerboard` without OpenCV.
#[cfg(not(feature = "opencv"))]
pub fn run(_args: CheckerboardArgs, _quiet: bool) -> Result<()> {
    anyhow::bail!(
        "this vocap was built without OpenCV, which `vocap calibrate checkerboard` needs \
         (corner detection and calibrateCamera): rebuild with `cargo build --release --features opencv` \
         (needs the system packages libopencv-dev, clang and libclang-dev)"
    )
}

#[cfg(feature = "opencv")]
mod solve;
#[cfg(feature = "opencv")]
pub use solve::run;
