//! The world frame of `vocap calibrate wand` (`--world`): parsing, the
//! report line's words, and the frame checks before any work.

use anyhow::{Result, bail};
use vocap::session::Session;

/// The world frame of a wand calibration (`--world`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum World {
    /// `first-camera`: the first calibrated camera's frame (anipose's
    /// convention).
    FirstCamera,
    /// `prior`: the prior calibration's frame, the solved rig moved rigidly
    /// onto the prior's camera centres.
    Prior,
    /// `wand-points:F1,F2,F3`: the wand's centre in frame F1 is the
    /// origin, in F2 a point on +x, in F3 a point in the xy-plane; z up
    /// toward the cameras.
    WandPoints([usize; 3]),
    /// `floor-board:FRAME`: a checkerboard (--board) lying on the floor in
    /// frame FRAME.
    FloorBoard(usize),
}

/// Parse `--world` of `vocap calibrate wand`.
pub fn parse_world(text: &str) -> Result<World, String> {
    let frame = |s: &str| {
        s.trim()
            .parse::<usize>()
            .map_err(|_| format!("`{s}` is not a frame index (a whole number)"))
    };
    match text.trim().split_once(':') {
        None if text.trim() == "first-camera" => Ok(World::FirstCamera),
        None if text.trim() == "prior" => Ok(World::Prior),
        Some(("floor-board", f)) => Ok(World::FloorBoard(frame(f)?)),
        Some(("wand-points", list)) => {
            let frames: Vec<usize> = list.split(',').map(frame).collect::<Result<_, _>>()?;
            let [a, b, c] = frames[..] else {
                return Err(format!(
                    "wand-points needs three frames (origin, +x, xy-plane), got {}",
                    frames.len()
                ));
            };
            if a == b || b == c || a == c {
                return Err(format!(
                    "wand-points:{a},{b},{c}: the three frames must differ"
                ));
            }
            Ok(World::WandPoints([a, b, c]))
        }
        _ => Err(format!(
            "`{text}`: expected first-camera, prior, wand-points:F1,F2,F3 or floor-board:FRAME"
        )),
    }
}

/// How the report line names the world frame.
pub(super) fn world_name(world: &World) -> String {
    match world {
        World::FirstCamera => "the first camera".into(),
        World::Prior => "the prior calibration's".into(),
        World::WandPoints([a, b, c]) => format!("wand points in frames {a}, {b}, {c}"),
        World::FloorBoard(f) => format!("the floor board in frame {f}"),
    }
}

/// Refuse a `--world` frame beyond the session's frames before any work.
pub(super) fn require_frame(session: &Session, frame: usize, what: &str) -> Result<()> {
    if frame >= session.frame_count() {
        bail!(
            "--world: frame {frame} ({what}) is not in {} (frames 0..{})",
            session.root().display(),
            session.frame_count()
        );
    }
    Ok(())
}
