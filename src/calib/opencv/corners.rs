//! The OpenCV corner finder: `cv::findChessboardCornersSB` (sector-based,
//! Duda and Frese 2018: robust to blur, noise and steep views) or the
//! classic quad detector, either followed by `cv::cornerSubPix` (the
//! saddle point of the grey levels in a window sized to the view).

use crate::calib::board::BoardSpec;
use crate::calib::board_detect::CornerFinder;
use crate::geometry::Point2;
use image::GrayImage;
use opencv::calib3d;
use opencv::core::{Mat, Point2f, Size, TermCriteria, TermCriteria_Type, Vector};
use opencv::imgproc;
use serde::{Deserialize, Serialize};

/// Which OpenCV detector finds the corners (either is followed by
/// `cv::cornerSubPix`, see [`FinderConfig::subpix_window`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FinderMethod {
    /// `cv::findChessboardCornersSB` with `CALIB_CB_NORMALIZE_IMAGE` (and
    /// `CALIB_CB_EXHAUSTIVE`, `CALIB_CB_ACCURACY` where
    /// [`FinderConfig::exhaustive`], [`FinderConfig::super_resolution`]
    /// say so); the default: it finds the board in steeper views than the
    /// classic detector.
    Sb,
    /// `cv::findChessboardCorners` with adaptive threshold, normalization
    /// and the fast check.
    Classic,
}

/// Configuration of [`OpencvCornerFinder`]. Defaults: the SB detector
/// with its exhaustive search and without super-resolution, then
/// `cornerSubPix` with a half window of up to 5 pixels. On the synthetic stage's rendered
/// board the refinement matters: SB alone is off by 0.05-0.4 px per view
/// (worst in steep views), SB + `cornerSubPix` by about 0.05 px, and
/// then SB's own super-resolution adds nothing but time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FinderConfig {
    /// The detector (default [`FinderMethod::Sb`]).
    pub method: FinderMethod,
    /// Largest half side of `cornerSubPix`'s window, pixels (default 5;
    /// per view at most 40% of the shortest distance between neighbouring
    /// corners; 0 skips the refinement).
    pub subpix_window: i32,
    /// SB only: `CALIB_CB_EXHAUSTIVE`, try up to 100 seed corners instead
    /// of 30 (default true: on 540 images of the synthetic stage's footage
    /// the plain search found the same 171 boards at about the same time,
    /// but one of them with a corner 2.3 px off; with it the worst corner
    /// is 0.34 px off).
    pub exhaustive: bool,
    /// SB only: `CALIB_CB_ACCURACY`, search an image upsampled twice
    /// (default false: about 3x the time per image, and `cornerSubPix`
    /// refines the corners afterwards anyway: on the same 540 images with
    /// it 172 boards, corners 0.057 px off on average, without it 171
    /// boards, 0.056 px).
    pub super_resolution: bool,
}

impl Default for FinderConfig {
    fn default() -> Self {
        Self {
            method: FinderMethod::Sb,
            subpix_window: 5,
            exhaustive: true,
            super_resolution: false,
        }
    }
}

impl FinderConfig {
    /// The flags of `cv::findChessboardCornersSB` this configuration asks
    /// for.
    fn sb_flags(&self) -> i32 {
        let mut flags = calib3d::CALIB_CB_NORMALIZE_IMAGE;
        if self.exhaustive {
            flags |= calib3d::CALIB_CB_EXHAUSTIVE;
        }
        if self.super_resolution {
            flags |= calib3d::CALIB_CB_ACCURACY;
        }
        flags
    }
}

/// The OpenCV checkerboard corner finder (see the module documentation).
#[derive(Debug, Clone, Default)]
pub struct OpencvCornerFinder {
    config: FinderConfig,
}

impl OpencvCornerFinder {
    /// A finder with `config`.
    pub fn new(config: FinderConfig) -> Self {
        Self { config }
    }

    /// Its configuration.
    pub fn config(&self) -> &FinderConfig {
        &self.config
    }

    fn find_cv(&self, image: &GrayImage, spec: &BoardSpec) -> opencv::Result<Option<Vec<Point2>>> {
        let (w, h) = image.dimensions();
        let mat = Mat::new_rows_cols_with_data(h as i32, w as i32, image.as_raw())?;
        let size = Size::new(spec.cols as i32, spec.rows as i32);
        let mut corners = Vector::<Point2f>::new();
        let found = match self.config.method {
            FinderMethod::Sb => calib3d::find_chessboard_corners_sb(
                &mat,
                size,
                &mut corners,
                self.config.sb_flags(),
            )?,
            FinderMethod::Classic => calib3d::find_chessboard_corners(
                &mat,
                size,
                &mut corners,
                calib3d::CALIB_CB_ADAPTIVE_THRESH
                    | calib3d::CALIB_CB_NORMALIZE_IMAGE
                    | calib3d::CALIB_CB_FAST_CHECK,
            )?,
        };
        if found && corners.len() == spec.cols * spec.rows && self.config.subpix_window > 0 {
            let win = subpix_half_window(&corners, spec, self.config.subpix_window);
            if win >= 2 {
                imgproc::corner_sub_pix(
                    &mat,
                    &mut corners,
                    Size::new(win, win),
                    Size::new(-1, -1),
                    TermCriteria::new(
                        TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
                        50,
                        1e-4,
                    )?,
                )?;
            }
        }
        if !found || corners.len() != spec.cols * spec.rows {
            return Ok(None);
        }
        Ok(Some(
            corners
                .iter()
                .map(|p| Point2::new(p.x as f64, p.y as f64))
                .collect(),
        ))
    }
}

/// `cornerSubPix`'s half window for one view: at most `largest`, and at
/// most 40% of the shortest image distance between neighbouring corners,
/// so the window never reaches the next corner, however small or steeply
/// tilted the board appears.
fn subpix_half_window(corners: &Vector<Point2f>, spec: &BoardSpec, largest: i32) -> i32 {
    let at = |c: usize, r: usize| corners.get(r * spec.cols + c).expect("full grid");
    let mut shortest = f32::INFINITY;
    for r in 0..spec.rows {
        for c in 0..spec.cols {
            let p = at(c, r);
            if c + 1 < spec.cols {
                let q = at(c + 1, r);
                shortest = shortest.min(((p.x - q.x).powi(2) + (p.y - q.y).powi(2)).sqrt());
            }
            if r + 1 < spec.rows {
                let q = at(c, r + 1);
                shortest = shortest.min(((p.x - q.x).powi(2) + (p.y - q.y).powi(2)).sqrt());
            }
        }
    }
    ((0.4 * shortest).floor() as i32).min(largest)
}

impl CornerFinder for OpencvCornerFinder {
    fn find(&self, image: &GrayImage, spec: &BoardSpec) -> Result<Option<Vec<Point2>>, String> {
        self.find_cv(image, spec).map_err(|e| e.to_string())
    }
}
