//! Why a wand or checkerboard calibration could not be solved. Every
//! variant names the cameras (and, where it applies, the frame, option or
//! text) concerned.

/// Errors of the wand calibration ([`crate::calib::solve::solve_wand`]) and
/// of the checkerboard extrinsics ([`crate::calib::board::solve_board`]).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CalibError {
    /// The observations and the prior disagree in shape (camera counts,
    /// frame counts, image sizes).
    #[error("wand observations: {0}")]
    Inconsistent(String),
    /// The wand length is not a positive finite number.
    #[error("wand length {0} is not a positive finite length")]
    WandLength(f64),
    /// A solver option is out of range.
    #[error("wand calibration option `{field}` {problem}")]
    Option {
        /// The [`crate::calib::solve::WandOptions`] field.
        field: &'static str,
        /// What is wrong with it.
        problem: String,
    },
    /// A prior camera's intrinsics are unusable (NaN or non-positive focal
    /// length, non-finite principal point or distortion).
    #[error("camera {camera}: prior intrinsics unusable: {problem}")]
    Intrinsics {
        /// The camera name.
        camera: String,
        /// What is wrong.
        problem: String,
    },
    /// A camera has no usable wand detection at all.
    #[error("camera {camera} never saw the wand (no frame with both markers detected)")]
    NeverSaw {
        /// The camera name.
        camera: String,
    },
    /// Fewer than two cameras remain to calibrate.
    #[error("fewer than two cameras left to calibrate ({cameras})")]
    TooFewCameras {
        /// The remaining cameras, comma-separated (may be empty).
        cameras: String,
    },
    /// The co-observation graph splits: some cameras share too few wand
    /// frames (directly or through other cameras) with the reference.
    #[error(
        "cameras {} are not connected to {reference} through mutual {target} observations \
         (pairs need at least {min_shared} frames seen together); groups: {}",
        .disconnected.join(", "),
        .groups.iter().map(|g| format!("[{}]", g.join(", "))).collect::<Vec<_>>().join(" ")
    )]
    Disconnected {
        /// What the cameras observe: `wand` or `board`.
        target: &'static str,
        /// The camera the world frame hangs on (the best-connected one).
        reference: String,
        /// Cameras outside the reference's group.
        disconnected: Vec<String>,
        /// Every connected group of cameras, the reference's first.
        groups: Vec<Vec<String>>,
        /// The minimum number of shared frames that makes a pair an edge.
        min_shared: usize,
    },
    /// The wand motion cannot determine the cameras (held still, too little
    /// spread, coplanar motion).
    #[error("the wand hardly moved: degenerate motion ({0})")]
    DegenerateMotion(String),
    /// The relative pose of a camera pair could not be estimated.
    #[error("cameras {first}, {second}: no relative pose from their shared wand frames: {problem}")]
    RelativePose {
        /// The camera already placed.
        first: String,
        /// The camera being placed.
        second: String,
        /// What went wrong.
        problem: String,
    },
    /// The bundle adjustment produced non-finite values or cannot proceed.
    #[error("bundle adjustment failed: {0}")]
    Solver(String),
    /// Every camera was flagged, so `exclude` would leave nothing.
    #[error("every camera is flagged ({cameras}); nothing left after exclusion")]
    AllFlagged {
        /// The flagged cameras, comma-separated.
        cameras: String,
    },
    /// A board specification (`COLSxROWS:SQUARE`) that does not parse or
    /// describes no usable board.
    #[error("board `{text}`: {problem} (expected COLSxROWS:SQUARE, e.g. 9x6:0.04)")]
    BoardSpec {
        /// The text as given.
        text: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A board view with another number of corners than the board has.
    #[error(
        "camera {camera}, frame {frame}: {found} board corners, but the board has {expected} \
         (a view must hold every inner corner, in object-point order)"
    )]
    CornerCount {
        /// The camera name.
        camera: String,
        /// The frame index of the view.
        frame: usize,
        /// Corners in the view.
        found: usize,
        /// Corners of the board (`cols * rows`).
        expected: usize,
    },
    /// A board view that cannot be used as given: non-finite corners,
    /// corners outside the camera's image (views of mixed image sizes), a
    /// frame given twice.
    #[error("camera {camera}, frame {frame}: {problem}")]
    BoardView {
        /// The camera name.
        camera: String,
        /// The frame index of the view.
        frame: usize,
        /// What is wrong.
        problem: String,
    },
    /// A camera's intrinsics cannot be initialized from its board views
    /// (too few views, views all parallel, no positive focal length).
    #[error("camera {camera}: no intrinsics from its board views: {problem}")]
    BoardIntrinsics {
        /// The camera name.
        camera: String,
        /// What is wrong.
        problem: String,
    },
    /// The world frame cannot be set as asked: the wand or the floor board
    /// is not seen (by enough calibrated cameras) in the frame named, or
    /// the points given set no frame.
    #[error("world frame: {problem}")]
    WorldFrame {
        /// What is wrong, naming the frame(s) and cameras concerned.
        problem: String,
    },
}
