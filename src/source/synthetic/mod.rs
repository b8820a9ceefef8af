//! The synthetic stage (DESIGN.md, "The synthetic stage"): creatures made
//! of tapered capsules on a kinematic tree, animated over time with exact
//! ground truth, rendered through the same camera model the rest of vocap
//! uses onto a ring of cameras like the thesis' twenty-camera stage.
//!
//! It is the yardstick for every accuracy figure and the embedded default
//! that lets anyone try vocap (`vocap demo`) and every test run without
//! cameras.
//!
//! - `creature`: the creatures and their animation (kinematic trees of
//!   tapered capsules), with named limb tips.
//! - `truth`: the ground truth file `<session>.truth.json` (docs/FORMATS.md 4).
//! - `stage`: the ring of cameras around the capture volume.
//! - `render`: ray casting the capsules through the distorted camera model
//!   over a cluttered, noisy background.
//! - `source`: the stage as an in-memory [`crate::source::FrameSource`].
//! - `accuracy`: reconstructions scored against the truth.
//! - `sdf_mesh`: meshes from the true signed distance (clean, or with
//!   non-limb bumps and vertex noise), the skeleton's reference surfaces.
//! - `skeleton_accuracy`: per-frame skeletons scored against the truth.
//! - `recording`: the stage written as a session directory plus its truth
//!   (`vocap synth`, `vocap demo`).
//! - `wand`: wand calibration footage: a two-ball wand waved through the
//!   volume, a prior calibration inside the session, the truth beside it
//!   (`vocap synth --calibration wand`).
//! - `checkerboard`: checkerboard calibration footage: a printed board moved
//!   and turned through the volume, antialiased, with the same prior inside
//!   and truth beside (`vocap synth --calibration checkerboard`).

pub mod accuracy;
pub mod checkerboard;
pub mod creature;
pub mod recording;
pub mod render;
pub mod sdf_mesh;
pub mod skeleton_accuracy;
pub mod source;
pub mod stage;
pub mod truth;
pub mod wand;
pub mod zoo_eval;

pub use recording::{SynthOptions, SynthReport, synthesize_session};
pub use source::SyntheticSource;

use crate::geometry::{Capsule, Point3};

/// One bone of a creature in one frame: a tapered capsule of a body part in
/// world coordinates, with the colour it is rendered in.
#[derive(Debug, Clone, PartialEq)]
pub struct Bone {
    /// Bone name, `<part>.<k>` (e.g. `arm0.1`), as in the truth file.
    pub name: String,
    /// The capsule, world coordinates, session units (`a` proximal).
    pub capsule: Capsule,
    /// Base (unshaded) colour, 8-bit RGB.
    pub colour: [u8; 3],
    /// Index of the limb (into [`CreaturePose::tips`]) this bone belongs
    /// to, `None` for the body (torso, hump, ...), which is not a limb.
    pub limb: Option<usize>,
}

/// A named limb tip in one frame (docs/FORMATS.md 4: the centre of the tip's
/// end cap).
#[derive(Debug, Clone, PartialEq)]
pub struct LimbTip {
    /// Tip name (`arm0`, `head`, ...), stable over the sequence.
    pub name: String,
    /// Centre of the end cap of the limb's last bone, world coordinates.
    pub position: Point3,
    /// False where the tip is tucked against the body, so it cannot appear
    /// as a protrusion in any silhouette.
    pub visible: bool,
}

/// A creature's full state at one instant: every bone and every limb tip.
#[derive(Debug, Clone, PartialEq)]
pub struct CreaturePose {
    /// All bones, body first.
    pub bones: Vec<Bone>,
    /// All limb tips, in the creature's fixed tip order.
    pub tips: Vec<LimbTip>,
}

impl CreaturePose {
    /// Number of visible limb tips (the true |E_t| of this frame).
    pub fn visible_tips(&self) -> usize {
        self.tips.iter().filter(|t| t.visible).count()
    }
}
