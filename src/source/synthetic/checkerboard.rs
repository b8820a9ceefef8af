//! Synthetic checkerboard calibration footage (thesis
//! 4.2: "intrinsics from a checkerboard with OpenCV; extrinsics from one
//! checkerboard pose as the home frame"): a printed checkerboard moved and
//! turned through the stage's capture volume, rendered through the real,
//! distorted camera model of every stage camera, with its exact truth
//! beside the session.
//!
//! The board ([`CheckerboardConfig`], its geometry a [`BoardSpec`]) has
//! `cols x rows` inner corners `square` apart, `(cols + 1) x (rows + 1)` squares whose top-left one
//! (the one at the board origin's upper left) is dark, and a light border.
//! Its object frame is OpenCV's: inner corner `(c, r)` (column `c`, row
//! `r`) at `(c * square, r * square, 0)`, index `r * cols + c`, and the
//! printed face is the side of negative board z (a camera that sees the
//! pattern upright sees board x to the right and board y down). The back
//! is a plain grey panel, as a real board's is. The board must be
//! asymmetric (`cols + rows` odd, e.g. 9x6): a symmetric one looks the
//! same turned 180 degrees and no detector can number its corners.
//!
//! Rendering ([`render::BoardRenderer`]) is analytic antialiasing: each
//! pixel's ray meets the board plane at board coordinates `(u, v)`; the
//! pixel's footprint on the board (from the neighbouring pixels'
//! intersections) box-filters the checker pattern and the board's outline
//! exactly (the integral of a square wave is a triangle wave), so edges
//! carry the partial coverage a real sensor records, and the corners keep
//! their true sub-pixel positions. Then the stage's static background
//! shows around the board and the stage's sensor noise is added.
//!
//! What `vocap synth --calibration checkerboard` writes:
//!
//! - `<session>/`: an ordinary session directory (docs/FORMATS.md 1) whose
//!   `calibration.toml` holds a PRIOR calibration, never the truth (the
//!   wand footage's [`PriorError`]: about 1% in focal length, 3 px in
//!   principal point, a degree or two and a few cm in pose).
//! - `<session>.calibration-truth.toml`: the true calibration (anipose).
//! - `<session>.truth.json`: the board's truth in `vocap.truth/1`
//!   (docs/FORMATS.md 4), creature `checkerboard`: per frame one tip per inner
//!   corner, named `r<row>c<col>`, in object-point order, at its world
//!   position (`visible` is always true: whether a camera sees it is the
//!   camera's business), and no bones.

pub mod motion;
pub mod render;

pub use motion::{BoardShot, board_motion, board_shot};

use super::recording::SynthError;
use super::stage::{StageConfig, stage_cameras};
use super::truth::{TRUTH_FORMAT, Truth, TruthFrame, TruthTip};
use super::wand::PriorError;
use super::wand::footage::{FootagePlan, FootageReport, write_calibration_footage};
use crate::calib::board::BoardSpec;
use crate::geometry::{Aabb, Camera, Point2, Point3, RigidTransform, Vector3};
use nalgebra::Rotation3;
use render::BoardRenderer;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The creature name of a checkerboard truth file.
pub const CHECKERBOARD_CREATURE: &str = "checkerboard";

/// The printed board. Defaults: 9 x 6 inner corners (10 x 7 squares,
/// asymmetric), 50 mm squares, a border one square wide, near-black and
/// near-white print, a mid-grey back.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CheckerboardConfig {
    /// Inner corners and square side (default 9 x 6 inner corners of
    /// 0.05 m, `9x6:0.05`).
    pub spec: BoardSpec,
    /// Width of the light border around the squares, in squares (default 1).
    pub margin: f64,
    /// Grey level of the dark squares under full light, 8-bit (default 25).
    pub dark: u8,
    /// Grey level of the light squares and border under full light, 8-bit
    /// (default 235).
    pub light: u8,
    /// Grey level of the plain back, 8-bit (default 110).
    pub back: u8,
}

impl Default for CheckerboardConfig {
    fn default() -> Self {
        Self {
            spec: BoardSpec {
                cols: 9,
                rows: 6,
                square: 0.05,
            },
            margin: 1.0,
            dark: 25,
            light: 235,
            back: 110,
        }
    }
}

impl CheckerboardConfig {
    /// Check the board: at least 2 x 2 inner corners, asymmetric
    /// (`cols + rows` odd), a positive square and non-negative border, dark
    /// squares darker than light ones, and small enough to turn inside
    /// `volume` (its longer side below the volume's smallest side).
    pub fn validate(&self, volume: &Aabb) -> Result<(), SynthError> {
        let bad = |m: String| Err(SynthError::Options(format!("checkerboard: {m}")));
        if let Err(e) = self.spec.validate() {
            return bad(e.to_string());
        }
        let (cols, rows) = (self.spec.cols, self.spec.rows);
        if (cols + rows).is_multiple_of(2) {
            return bad(format!(
                "a {cols}x{rows} board looks the same turned 180 degrees, so its corners cannot be \
                 numbered: use an asymmetric board (one side even, the other odd, e.g. 9x6)"
            ));
        }
        if !(self.margin.is_finite() && self.margin >= 0.0) {
            return bad(format!("margin {} must be non-negative", self.margin));
        }
        if self.dark as i16 + 40 > self.light as i16 {
            return bad(format!(
                "dark squares ({}) must be at least 40 levels darker than light ones ({})",
                self.dark, self.light
            ));
        }
        let side = volume.size().iter().copied().fold(f64::INFINITY, f64::min);
        let [w, h] = self.extent();
        if w.max(h) >= side {
            return bad(format!(
                "a {w:.3} x {h:.3} m board does not turn inside the capture volume \
                 (smallest side {side:.3} m)"
            ));
        }
        Ok(())
    }

    /// Width and height of the whole board (squares and border), metres.
    pub fn extent(&self) -> [f64; 2] {
        let (sq, border) = (self.spec.square, 2.0 * self.margin * self.spec.square);
        [
            (self.spec.cols + 1) as f64 * sq + border,
            (self.spec.rows + 1) as f64 * sq + border,
        ]
    }

    /// Centre of the inner-corner grid in the board frame, metres.
    pub fn centre(&self) -> Point3 {
        Point3::new(
            0.5 * (self.spec.cols - 1) as f64 * self.spec.square,
            0.5 * (self.spec.rows - 1) as f64 * self.spec.square,
            0.0,
        )
    }
}

/// The frame of the floor board in footage that has one
/// ([`CheckerboardSynthOptions::floor_board`]).
pub const FLOOR_BOARD_FRAME: usize = 0;

/// A board lying printed face up on the floor (z = 0) with its first
/// inner corner at the world origin and its columns along world +x: board
/// z points down into the floor, so its rows run along world -y (a half
/// turn about x). The floor board of [`crate::calib::world`] whose frame
/// is the synthetic stage's own.
pub fn floor_board_pose() -> RigidTransform {
    RigidTransform::new(
        Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        Vector3::zeros(),
    )
}

/// Where `camera` sees the board's inner corners with the board at `pose`
/// (board to world), in object-point order, pixels (distorted, OpenCV
/// convention): `None` unless the printed face is turned towards the camera
/// by more than `min_facing` (the cosine between the face's normal and the
/// direction to the camera, 0 for any front view) and every corner lies
/// inside the image. The truth a corner detector is scored against.
pub fn true_corners(
    camera: &Camera,
    board: &CheckerboardConfig,
    pose: &RigidTransform,
    min_facing: f64,
) -> Option<Vec<Point2>> {
    let normal = pose.apply_vector(&-Vector3::z());
    let to_camera = (camera.centre() - pose.apply(&board.centre())).normalize();
    if normal.dot(&to_camera) <= min_facing {
        return None;
    }
    board
        .spec
        .object_points()
        .iter()
        .map(|p| {
            camera
                .project(&pose.apply(p))
                .filter(|px| camera.in_image(px))
        })
        .collect()
}

/// Tip name of inner corner `index` in the truth file: `r<row>c<col>`.
pub fn corner_name(config: &CheckerboardConfig, index: usize) -> String {
    let cols = config.spec.cols;
    format!("r{}c{}", index / cols, index % cols)
}

/// The truth file of a board sequence (format `vocap.truth/1`, creature
/// `checkerboard`; see the module documentation).
pub fn board_truth(config: &CheckerboardConfig, fps: f64, poses: &[RigidTransform]) -> Truth {
    let names: Vec<String> = (0..config.spec.corner_count())
        .map(|k| corner_name(config, k))
        .collect();
    let object = config.spec.object_points();
    let frames = poses
        .iter()
        .enumerate()
        .map(|(frame, pose)| TruthFrame {
            frame,
            tips: names
                .iter()
                .enumerate()
                .map(|(k, name)| TruthTip {
                    name: name.clone(),
                    position: pose.apply(&object[k]).into(),
                    visible: true,
                })
                .collect(),
            bones: Vec::new(),
        })
        .collect();
    Truth {
        format: TRUTH_FORMAT.to_string(),
        creature: CHECKERBOARD_CREATURE.to_string(),
        units: "m".to_string(),
        fps,
        tip_names: names,
        frames,
    }
}

/// What to synthesize for checkerboard calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckerboardSynthOptions {
    /// Number of frame sets (indices `0..frames`, at least 2).
    pub frames: usize,
    /// Frames per second of the session.
    pub fps: f64,
    /// The camera stage (count, resolution, ring, volume, seed); the seed
    /// also fixes the board's motion, the noise and the prior's errors.
    pub stage: StageConfig,
    /// The board.
    pub board: CheckerboardConfig,
    /// How far the session's prior calibration is from the truth.
    pub prior: PriorError,
    /// Frame [`FLOOR_BOARD_FRAME`] shows the board lying on the floor at
    /// [`floor_board_pose`] instead of moving, for a world frame from a
    /// floor board. Default false.
    pub floor_board: bool,
}

impl Default for CheckerboardSynthOptions {
    fn default() -> Self {
        Self {
            frames: 300,
            fps: 30.0,
            stage: StageConfig::default(),
            board: CheckerboardConfig::default(),
            prior: PriorError::default(),
            floor_board: false,
        }
    }
}

/// Render a checkerboard moved through the stage into a new session
/// directory `dir` (which must not hold a session yet), with the prior
/// calibration inside and the true calibration and board truth beside it
/// (see the module documentation). `on_frame` is called after each frame
/// set is written, with the number written so far.
pub fn synthesize_checkerboard_session(
    options: &CheckerboardSynthOptions,
    dir: &Path,
    on_frame: &dyn Fn(usize),
) -> Result<FootageReport, SynthError> {
    options.board.validate(&options.stage.volume)?;
    let cameras = stage_cameras(&options.stage)?;
    let mut poses = board_motion(
        &options.board,
        &cameras,
        &options.stage.volume,
        options.frames,
        options.stage.seed,
    );
    if options.floor_board {
        poses[FLOOR_BOARD_FRAME] = floor_board_pose();
    }
    let frames = &poses;
    let spec = &options.board.spec;
    write_calibration_footage(
        &FootagePlan {
            what: "checkerboard",
            name: CHECKERBOARD_CREATURE,
            title: format!(
                "checkerboard ({}x{} inner corners, {} m squares: --board {}x{}:{})",
                spec.cols, spec.rows, spec.square, spec.cols, spec.rows, spec.square
            ),
            stage: &options.stage,
            prior: &options.prior,
            frames: options.frames,
            fps: options.fps,
        },
        dir,
        |cameras, seed| {
            let renderer = BoardRenderer::new(cameras, options.board.clone(), seed);
            move |i| renderer.render_frame_set(&frames[i], i)
        },
        |path| Ok(board_truth(&options.board, options.fps, &poses).save(path)?),
        on_frame,
    )
}

#[cfg(test)]
mod tests;
