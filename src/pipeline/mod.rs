//! Wiring of the stages (DESIGN.md, data flow): the only place that knows
//! about threads, files and progress. Offline processing of a session
//! directory lives in [`offline`]; the skeleton of a single mesh file
//! (`vocap skeleton`) and the `skeletons/<i>.json` writer in
//! [`skeleton_file`]; the live service comes later.

pub mod offline;
pub mod report;
pub mod ring;
pub mod skeleton_file;
pub mod sync;
pub mod worker;

pub use offline::{PipelineError, ProcessOptions, process_session};
pub use report::{FrameReport, FrameSkeletonReport, ProcessReport, SkippedFrame, StageTimes};
pub use skeleton_file::{skeletonize_ply, write_skeleton};
