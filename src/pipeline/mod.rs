//! Wiring of the stages (DESIGN.md, data flow): the only place that knows
//! about threads, files and progress. Offline processing of a session
//! directory lives in [`offline`]; the live service comes later.

pub mod offline;
pub mod report;
pub mod ring;
pub mod sync;
pub mod worker;

pub use offline::{ProcessOptions, process_session};
pub use report::{FrameReport, ProcessReport, SkippedFrame, StageTimes};
