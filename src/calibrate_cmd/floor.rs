//! `vocap calibrate wand --world floor-board:FRAME`: find the floor
//! board's corners in one frame set of the wand session (OpenCV's corner
//! finder, cargo feature `opencv`) and move the solved rig into the
//! board's frame (`vocap::calib::world::floor_board_frame`).

use anyhow::Result;
use vocap::calib::board::BoardSpec;
use vocap::geometry::Camera;
use vocap::session::Session;

/// Move `cameras` (solved, named as the session's cameras) into the frame
/// of the floor board `spec` seen in frame set `frame` of `session`.
#[cfg(feature = "opencv")]
pub fn to_floor_board(
    session: &Session,
    spec: &BoardSpec,
    frame: usize,
    cameras: &mut [Camera],
) -> Result<()> {
    use vocap::calib::board_detect::detect_board_in_set;
    use vocap::calib::opencv::{FinderConfig, OpencvCornerFinder};
    use vocap::calib::world::{floor_board_frame, move_cameras};
    let finder = OpencvCornerFinder::new(FinderConfig::default());
    let found = detect_board_in_set(session, spec, &finder, frame)?;
    let views: Vec<Option<&[vocap::geometry::Point2]>> = cameras
        .iter()
        .map(|cam| {
            (0..session.camera_count())
                .find(|&c| session.camera_name(c) == cam.name)
                .and_then(|c| found[c].as_deref())
        })
        .collect();
    let world = floor_board_frame(cameras, spec, &views, frame)?;
    move_cameras(cameras, &world);
    Ok(())
}

/// Without OpenCV there is no corner finder; `wand` refuses the option
/// before any work, so this is never reached.
#[cfg(not(feature = "opencv"))]
pub fn to_floor_board(
    _session: &Session,
    _spec: &BoardSpec,
    frame: usize,
    _cameras: &mut [Camera],
) -> Result<()> {
    anyhow::bail!("--world floor-board:{frame} needs the cargo feature `opencv`")
}
