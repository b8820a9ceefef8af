//! vocap: markerless volumetric motion capture for any articulated creature.
//!
//! The method is Brostow's thesis "Novel Skeletal Representation for
//! Articulated Creatures" (Georgia Tech, 2004). Frames from a ring of
//! synchronized cameras are segmented, carved into a volume, meshed, and
//! reduced to a Spine: a branching chain of oriented nodes through every limb.
//!
//! Every stage is a plain function or small struct from typed input to typed
//! output; only `pipeline` (later) and the CLI deal with threads and files.
//!
//! - [`geometry`]: the camera model (OpenCV pinhole / fisheye), rigid
//!   transforms, boxes and capsules: the geometry every stage shares.
//! - [`session`]: the session directory and the anipose calibration file
//!   (docs/FORMATS.md sections 1 and 2).
//! - [`source`]: frame sources yielding synchronized [`source::FrameSet`]s:
//!   replay of a session directory and the built-in synthetic stage.
//! - [`segment`]: background segmentation into per-camera silhouettes.
//! - [`calib`]: camera calibration (wand bundle adjustment, checkerboard).
//! - [`carve`]: bounding volume and silhouette carving into an occupancy grid.
//! - [`surface`]: Gaussian prefilter and marching cubes into a mesh.
//! - [`skeleton`]: the per-frame exploratory skeleton of a mesh.
//! - [`spine`]: the Spine over time: tip correspondence, the single graph G,
//!   resampled limbs, `spine.json`.
//! - [`articulate`]: the articulated skeleton fitted to the Spine: rigid
//!   bones of constant length, joint centres, hinge or ball joints,
//!   rotations per frame, `articulated.json`.
//! - [`export`]: the Spine and the articulated skeleton for other tools
//!   (BVH, TRC, C3D, glTF).
//! - [`pipeline`]: the stages wired together (offline `vocap process`; sync,
//!   ring buffer and per-frame worker for live capture).
//! - [`memory`]: allocator settings for a long-running pipeline.
//! - [`live`]: the live capture service (`vocap capture`): capture threads,
//!   recording, status and the HTTP API.

pub mod articulate;
pub mod calib;
pub mod carve;
pub mod export;
pub mod geometry;
pub mod live;
pub mod memory;
pub mod pipeline;
pub mod segment;
pub mod session;
pub mod skeleton;
pub mod source;
pub mod spine;
pub mod surface;
