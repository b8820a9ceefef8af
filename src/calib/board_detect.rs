//! Checkerboard detection over a session or a folder of images (thesis
//! 4.2): every image of every camera goes through a [`CornerFinder`]
//! (OpenCV's `findChessboardCornersSB` with the cargo feature `opencv`,
//! see `calib::opencv`), in parallel, and the corners it returns are put
//! in the board's object-point order by [`orient_corners`], so corner `k`
//! of every view is the board's corner `k` (row major, `r * cols + c`, at
//! `(c * square, r * square, 0)`; see [`BoardSpec::object_points`]).
//!
//! Numbering needs an asymmetric board: `cols + rows` odd (e.g. 9x6). A
//! symmetric board (both even or both odd) looks the same turned 180
//! degrees, so any detector's numbering is ambiguous and the extrinsics
//! of different cameras would disagree by that turn; it is refused
//! ([`BoardDetectError::Symmetric`]).
//!
//! The print convention (OpenCV's own `pattern.png`, and vocap's synthetic
//! board): the outer square at the top left of the board, diagonally
//! outside corner 0, is dark; so the square inside corners `0, 1, cols,
//! cols + 1` is dark too. Looking at the printed face, board x runs to the
//! right of board y (a right-handed image basis, image y down).

use crate::calib::CalibError;
use crate::calib::board::{BoardObservations, BoardSpec, BoardView};
use crate::calib::detect::{DetectError, frame_plan};
use crate::geometry::Point2;
use crate::session::{Session, SessionError};
use image::GrayImage;
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Image file extensions read from a folder of board images.
pub const IMAGE_EXTENSIONS: [&str; 4] = ["png", "jpg", "jpeg", "bmp"];

/// Finds a checkerboard's inner corners in one grey image: the detector
/// behind [`detect_board_session`] and [`detect_board_folder`].
pub trait CornerFinder: Sync {
    /// The `cols * rows` inner corners of the board in `image`, pixels
    /// (OpenCV convention: pixel centres at integer coordinates), in any
    /// of the grid's row-major orders (they are put in object-point order
    /// afterwards); `Ok(None)` when the whole board is not found.
    fn find(&self, image: &GrayImage, spec: &BoardSpec) -> Result<Option<Vec<Point2>>, String>;
}

/// Why board detection could not run. Every variant names the camera,
/// file or folder concerned.
#[derive(Debug, thiserror::Error)]
pub enum BoardDetectError {
    /// Reading or decoding a session failed.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// Forming the session's frame sets failed.
    #[error(transparent)]
    Plan(#[from] DetectError),
    /// The board is symmetric under a half turn.
    #[error(
        "a {cols}x{rows} board looks the same turned 180 degrees, so its corners cannot be \
         numbered consistently across views: use an asymmetric board (one side even, the other \
         odd, e.g. 9x6 inner corners)"
    )]
    Symmetric {
        /// Inner corners per row.
        cols: usize,
        /// Inner corners per column.
        rows: usize,
    },
    /// The board description is unusable.
    #[error(transparent)]
    Board(#[from] CalibError),
    /// A folder holds no images.
    #[error("{} holds no images ({})", .path.display(), IMAGE_EXTENSIONS.join(", "))]
    NoImages {
        /// The folder.
        path: PathBuf,
    },
    /// A folder could not be listed or an image not decoded.
    #[error("cannot read {}: {message}", .path.display())]
    Read {
        /// The file or folder.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// Images of one camera differ in size.
    #[error(
        "camera {camera}: {} is {}x{} but its first image {} is {}x{}; one camera's images \
         must all have one size (intrinsics hold for one resolution)",
        .path.display(), .found.0, .found.1, .first.display(), .expected.0, .expected.1
    )]
    MixedSizes {
        /// The camera.
        camera: String,
        /// The image of another size.
        path: PathBuf,
        /// Its size.
        found: (u32, u32),
        /// The camera's first image.
        first: PathBuf,
        /// Its size.
        expected: (u32, u32),
    },
    /// The corner finder failed on an image (not "no board": an error).
    #[error("camera {camera}, frame {frame}: corner detection failed: {message}")]
    Finder {
        /// The camera.
        camera: String,
        /// The frame index.
        frame: usize,
        /// The finder's message.
        message: String,
    },
}

/// Check that `spec` can be detected and numbered: a valid board
/// ([`BoardSpec::validate`]) and asymmetric (see the module docs).
pub fn check_board(spec: &BoardSpec) -> Result<(), BoardDetectError> {
    spec.validate()?;
    if (spec.cols + spec.rows).is_multiple_of(2) {
        return Err(BoardDetectError::Symmetric {
            cols: spec.cols,
            rows: spec.rows,
        });
    }
    Ok(())
}

/// Bilinear grey level at `p` (clamped to the image).
fn sample(image: &GrayImage, p: Point2) -> f64 {
    let (w, h) = image.dimensions();
    let x = p.x.clamp(0.0, (w - 1) as f64);
    let y = p.y.clamp(0.0, (h - 1) as f64);
    let (x0, y0) = (x.floor() as u32, y.floor() as u32);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let g = |x, y| image.get_pixel(x, y).0[0] as f64;
    (g(x0, y0) * (1.0 - fx) + g(x1, y0) * fx) * (1.0 - fy)
        + (g(x0, y1) * (1.0 - fx) + g(x1, y1) * fx) * fy
}

/// Put `corners` (any row-major order of the `cols x rows` grid, as
/// detectors return them) in the board's object-point order: mirror the
/// columns when the grid's image basis is left-handed (the printed face
/// always shows a right-handed one), then turn the numbering by 180
/// degrees when the squares' colours say so (the square inside corners 0,
/// 1, cols, cols + 1 is dark; every square votes, with its sign of the
/// checker parity, so one blurred or saturated square cannot flip it).
/// `None` when the count is wrong or the colours do not decide (no
/// contrast). The board must be asymmetric ([`check_board`]).
pub fn orient_corners(
    image: &GrayImage,
    spec: &BoardSpec,
    corners: Vec<Point2>,
) -> Option<Vec<Point2>> {
    let (cols, rows) = (spec.cols, spec.rows);
    if corners.len() != cols * rows || cols < 2 || rows < 2 {
        return None;
    }
    let at = |c: &[Point2], col: usize, row: usize| c[row * cols + col];
    let a = at(&corners, cols - 1, 0) - at(&corners, 0, 0);
    let b = at(&corners, 0, rows - 1) - at(&corners, 0, 0);
    let mut grid = corners;
    if a.x * b.y - a.y * b.x < 0.0 {
        grid = (0..rows * cols)
            .map(|k| grid[(k / cols) * cols + (cols - 1 - k % cols)])
            .collect();
    }
    // Checker score: sum over squares of (+1 for even parity) x grey.
    let mut score = 0.0;
    for r in 0..rows - 1 {
        for c in 0..cols - 1 {
            let q = [
                at(&grid, c, r),
                at(&grid, c + 1, r),
                at(&grid, c, r + 1),
                at(&grid, c + 1, r + 1),
            ];
            let centre =
                Point2::from((q[0].coords + q[1].coords + q[2].coords + q[3].coords) / 4.0);
            // The centre and four points halfway to the corners.
            let mut grey = sample(image, centre);
            for p in q {
                grey += sample(image, centre + 0.5 * (p - centre));
            }
            let sign = if (r + c) % 2 == 0 { 1.0 } else { -1.0 };
            score += sign * grey / 5.0;
        }
    }
    let squares = ((rows - 1) * (cols - 1)) as f64;
    // Dark even squares give a negative score; demand a clear contrast
    // (the mean dark/light difference above 8 grey levels).
    if score.is_nan() || score.abs() < 8.0 * squares / 2.0 {
        return None;
    }
    if score > 0.0 {
        grid.reverse();
    }
    Some(grid)
}

/// What the search of one image gave.
#[derive(Debug, Clone, PartialEq)]
pub enum ImageDetection {
    /// The whole board was not found.
    NotFound,
    /// The finder found the board but the colours did not decide its
    /// numbering (too little contrast).
    Unordered,
    /// The inner corners, in object-point order, pixels.
    Found(Vec<Point2>),
}

/// Search one grey image for the board with `finder` and number the
/// corners it returns ([`orient_corners`]). The error is the finder's.
pub fn detect_image(
    image: &GrayImage,
    spec: &BoardSpec,
    finder: &dyn CornerFinder,
) -> Result<ImageDetection, String> {
    Ok(match finder.find(image, spec)? {
        None => ImageDetection::NotFound,
        Some(raw) => match orient_corners(image, spec, raw) {
            None => ImageDetection::Unordered,
            Some(corners) => ImageDetection::Found(corners),
        },
    })
}

/// One camera's board detections and their counts.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct CameraBoardDetections {
    /// Camera name.
    pub camera: String,
    /// Image size, pixels (width, height).
    pub image_size: (u32, u32),
    /// Images searched.
    pub images: usize,
    /// Images with the whole board found and numbered.
    pub detected: usize,
    /// Images where the finder found the board but its numbering could not
    /// be decided (too little contrast); left out.
    pub unordered: usize,
    /// The views, in frame order (not serialized: the report carries the
    /// counts).
    #[serde(skip)]
    pub views: Vec<BoardView>,
}

/// Every camera's board detections: the input of the intrinsics and of
/// the board extrinsics solver.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardFootage {
    /// Per camera, in the session's order.
    pub cameras: Vec<CameraBoardDetections>,
}

impl BoardFootage {
    /// The observations of the cameras that saw the board at least once
    /// (cameras without any detection are left out: name them with
    /// [`BoardFootage::blind_cameras`]).
    pub fn observations(&self) -> BoardObservations {
        let seen: Vec<&CameraBoardDetections> =
            self.cameras.iter().filter(|c| c.detected > 0).collect();
        BoardObservations {
            cameras: seen.iter().map(|c| c.camera.clone()).collect(),
            image_sizes: seen.iter().map(|c| c.image_size).collect(),
            views: seen.iter().map(|c| c.views.clone()).collect(),
        }
    }

    /// Cameras in which the board was never found.
    pub fn blind_cameras(&self) -> Vec<String> {
        self.cameras
            .iter()
            .filter(|c| c.detected == 0)
            .map(|c| c.camera.clone())
            .collect()
    }

    /// The detection table for the terminal: one line per camera.
    pub fn table(&self) -> String {
        let mut out = format!(
            "{:<12} {:>9} {:>7} {:>8} {:>9}\n",
            "camera", "size", "images", "boards", "unordered"
        );
        for c in &self.cameras {
            out.push_str(&format!(
                "{:<12} {:>9} {:>7} {:>8} {:>9}{}\n",
                c.camera,
                format!("{}x{}", c.image_size.0, c.image_size.1),
                c.images,
                c.detected,
                c.unordered,
                if c.detected == 0 {
                    "  no board found"
                } else {
                    ""
                }
            ));
        }
        out
    }
}

/// One image to search: camera, frame (set) index, and how to load it.
struct Job<'a> {
    camera: usize,
    frame: usize,
    load: Box<dyn Fn() -> Result<Option<GrayImage>, BoardDetectError> + Sync + 'a>,
}

/// Run the finder over `jobs` in parallel and collect per-camera results.
fn run_jobs(
    jobs: Vec<Job<'_>>,
    names: &[String],
    sizes: &[(u32, u32)],
    spec: &BoardSpec,
    finder: &dyn CornerFinder,
    on_progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<BoardFootage, BoardDetectError> {
    /// What one image gave.
    enum Outcome {
        /// The frame was dropped (no image).
        Missing,
        /// The image was searched.
        Searched(ImageDetection),
    }
    let total = jobs.len();
    let done = AtomicUsize::new(0);
    let outcomes: Vec<Outcome> =
        jobs.par_iter()
            .map(|job| {
                let outcome = match (job.load)()? {
                    None => Outcome::Missing,
                    Some(image) => Outcome::Searched(detect_image(&image, spec, finder).map_err(
                        |message| BoardDetectError::Finder {
                            camera: names[job.camera].clone(),
                            frame: job.frame,
                            message,
                        },
                    )?),
                };
                on_progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
                Ok(outcome)
            })
            .collect::<Result<_, BoardDetectError>>()?;
    let mut cameras: Vec<CameraBoardDetections> = names
        .iter()
        .zip(sizes)
        .map(|(n, &s)| CameraBoardDetections {
            camera: n.clone(),
            image_size: s,
            ..CameraBoardDetections::default()
        })
        .collect();
    for (job, outcome) in jobs.iter().zip(outcomes) {
        let cam = &mut cameras[job.camera];
        match outcome {
            Outcome::Missing => continue,
            Outcome::Searched(ImageDetection::NotFound) => {}
            Outcome::Searched(ImageDetection::Unordered) => cam.unordered += 1,
            Outcome::Searched(ImageDetection::Found(corners)) => {
                cam.detected += 1;
                cam.views.push(BoardView {
                    frame: job.frame,
                    corners,
                });
            }
        }
        cam.images += 1;
    }
    for cam in &mut cameras {
        cam.views.sort_by_key(|v| v.frame);
    }
    Ok(BoardFootage { cameras })
}

/// Detect the board in every frame of every camera of `session` (frames
/// decoded in parallel). Views carry the frame-set index (by index, or
/// by timestamp with `timestamps.csv`, as replay forms them), so views of
/// different cameras with the same index show the same board pose. The
/// manifest's empty frames are skipped. Images of another size than their
/// camera's are refused naming camera and file (by [`Session::open`] and
/// here). `on_progress(done, total)` is called from worker threads.
pub fn detect_board_session(
    session: &Session,
    spec: &BoardSpec,
    finder: &dyn CornerFinder,
    on_progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<BoardFootage, BoardDetectError> {
    check_board(spec)?;
    let plan = frame_plan(session)?;
    let mut jobs = Vec::new();
    for (k, (_, members)) in plan.iter().enumerate() {
        for (camera, frame) in members.iter().enumerate() {
            let Some(frame) = *frame else { continue };
            jobs.push(Job {
                camera,
                frame: k,
                load: Box::new(move || {
                    Ok(session
                        .load_frame(camera, frame)?
                        .map(|img| image::imageops::grayscale(&img)))
                }),
            });
        }
    }
    let manifest = session.manifest();
    let names: Vec<String> = manifest.cameras.iter().map(|c| c.name.clone()).collect();
    let sizes: Vec<(u32, u32)> = manifest
        .cameras
        .iter()
        .map(|c| (c.width, c.height))
        .collect();
    run_jobs(jobs, &names, &sizes, spec, finder, on_progress)
}

/// Detect the board in one frame set `set` of `session` (its index as
/// the wand's observations and replay number frame sets): per session
/// camera, the corners in object-point order, `None` where the camera has
/// no frame there or the whole board is not found (or not numbered). A
/// set that is not in the session gives `None` everywhere. For a floor
/// board ([`crate::calib::world::floor_board_frame`]) in wand footage.
pub fn detect_board_in_set(
    session: &Session,
    spec: &BoardSpec,
    finder: &dyn CornerFinder,
    set: usize,
) -> Result<Vec<Option<Vec<Point2>>>, BoardDetectError> {
    check_board(spec)?;
    let plan = frame_plan(session)?;
    let Some((_, members)) = plan.iter().find(|(i, _)| *i == set) else {
        return Ok(vec![None; session.camera_count()]);
    };
    members
        .par_iter()
        .enumerate()
        .map(|(camera, frame)| {
            let Some(frame) = *frame else {
                return Ok(None);
            };
            let Some(image) = session.load_frame(camera, frame)? else {
                return Ok(None);
            };
            let grey = image::imageops::grayscale(&image);
            match detect_image(&grey, spec, finder) {
                Ok(ImageDetection::Found(corners)) => Ok(Some(corners)),
                Ok(_) => Ok(None),
                Err(message) => Err(BoardDetectError::Finder {
                    camera: session.camera_name(camera).to_string(),
                    frame: set,
                    message,
                }),
            }
        })
        .collect()
}

/// The image files of `dir` (extensions [`IMAGE_EXTENSIONS`], any case),
/// sorted by name.
pub fn folder_images(dir: &Path) -> Result<Vec<PathBuf>, BoardDetectError> {
    let read = |e: std::io::Error| BoardDetectError::Read {
        path: dir.to_path_buf(),
        message: e.to_string(),
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(read)?
        .map(|e| e.map(|e| e.path()).map_err(read))
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .filter(|p| {
            p.is_file()
                && p.extension()
                    .and_then(|e| e.to_str())
                    .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(BoardDetectError::NoImages {
            path: dir.to_path_buf(),
        });
    }
    Ok(files)
}

/// Detect the board in every image of the folder `dir`, all of one camera
/// named `camera` (view `frame` = the image's position in name order).
/// Every image must have the size of the first ([`BoardDetectError::MixedSizes`]
/// names the first that does not).
pub fn detect_board_folder(
    dir: &Path,
    camera: &str,
    spec: &BoardSpec,
    finder: &dyn CornerFinder,
    on_progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<BoardFootage, BoardDetectError> {
    check_board(spec)?;
    let files = folder_images(dir)?;
    let dims = |p: &Path| {
        image::image_dimensions(p).map_err(|e| BoardDetectError::Read {
            path: p.to_path_buf(),
            message: e.to_string(),
        })
    };
    let first = dims(&files[0])?;
    for f in &files[1..] {
        let found = dims(f)?;
        if found != first {
            return Err(BoardDetectError::MixedSizes {
                camera: camera.to_string(),
                path: f.clone(),
                found,
                first: files[0].clone(),
                expected: first,
            });
        }
    }
    let jobs = files
        .iter()
        .enumerate()
        .map(|(frame, path)| Job {
            camera: 0,
            frame,
            load: Box::new(move || {
                image::open(path)
                    .map(|i| Some(i.to_luma8()))
                    .map_err(|e| BoardDetectError::Read {
                        path: path.clone(),
                        message: e.to_string(),
                    })
            }),
        })
        .collect();
    run_jobs(
        jobs,
        &[camera.to_string()],
        &[first],
        spec,
        finder,
        on_progress,
    )
}

#[cfg(test)]
mod tests;
