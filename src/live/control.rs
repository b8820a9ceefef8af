//! Session control behind `POST /session/start` and `POST /session/stop`:
//! what starting and stopping a session means is decided by whoever runs
//! the service (`vocap capture`), through a [`SessionControl`]; the HTTP
//! layer only maps the outcome to a status code (202, 409, 500).
//!
//! Two behaviours ship with `vocap capture`: one session from launch to
//! stop, after which the process finishes (`--record DIR` or none), and
//! `--idle`, where the cameras stream and the page is live between
//! sessions, each `start` records into a new numbered directory and each
//! `stop` finalizes it (recording, final Spine) and goes back to idle
//! ([`IdleSessions`]).

use super::recorder::{RecordError, RecordStatus, Recorder};
use super::service::StatusHandle;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Why a control request was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// `start` while a session runs.
    #[error("a session is already running ({0}); POST /session/stop first")]
    AlreadyRunning(String),
    /// `stop` with no session running.
    #[error("no session is running ({0})")]
    NotRunning(String),
    /// The session could not be started or finalized (names the file or
    /// directory and the cause).
    #[error("{0}")]
    Failed(String),
}

/// Starting and stopping sessions on a running service (called from the
/// HTTP thread; may block briefly, e.g. to finalize a recording).
pub trait SessionControl: Send + Sync {
    /// Begin a session; the JSON answer says what was started (e.g. the
    /// directory recorded into).
    fn start(&self) -> Result<Value, ControlError>;

    /// End the running session; the JSON answer says what was done.
    fn stop(&self) -> Result<Value, ControlError>;

    /// Where sessions stand (the `session` section of `GET /status`).
    fn status(&self) -> Value;
}

/// Makes the recorder of a new session directory.
pub type MakeRecorder = dyn Fn(&Path) -> Result<Recorder, RecordError> + Send + Sync;

/// What to do when a session ends, given its recording directory (when it
/// recorded): e.g. compute and write the final Spine. Answers what it wrote
/// (JSON), or why it failed.
pub type FinishSession = dyn Fn(Option<&Path>) -> Result<Value, String> + Send + Sync;

/// What to do when a session begins (e.g. forget the previous session's
/// skeletons).
pub type BeginSession = dyn Fn() + Send + Sync;

#[derive(Default)]
struct IdleState {
    /// The running session's directory (`Some(None)`: running, not
    /// recording).
    running: Option<Option<PathBuf>>,
    /// Sessions started so far.
    started: usize,
    /// The last session's answer to `stop`.
    last: Option<Value>,
}

/// `vocap capture --idle`: sessions started and stopped at will while the
/// cameras stream. With a `root`, session `n` records into
/// `root/<prefix>-<nnn>` (the first number whose directory does not exist
/// yet).
pub struct IdleSessions {
    handle: StatusHandle,
    root: Option<PathBuf>,
    prefix: String,
    make_recorder: Box<MakeRecorder>,
    begin: Box<BeginSession>,
    finish: Box<FinishSession>,
    state: Mutex<IdleState>,
}

impl IdleSessions {
    /// Sessions on the service of `handle`, recording under `root` when
    /// given (directories `<prefix>-001`, ...; `prefix` made a safe path
    /// component by [`crate::session::directory_name`], with a warning).
    pub fn new(
        handle: StatusHandle,
        root: Option<PathBuf>,
        prefix: &str,
        make_recorder: Box<MakeRecorder>,
        begin: Box<BeginSession>,
        finish: Box<FinishSession>,
    ) -> Self {
        let safe = crate::session::directory_name(prefix);
        if safe != prefix {
            tracing::warn!(
                "session name {prefix:?} cannot name a directory under the record root: using {safe:?}"
            );
        }
        Self {
            handle,
            root,
            prefix: safe,
            make_recorder,
            begin,
            finish,
            state: Mutex::new(IdleState::default()),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, IdleState> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// End the running session, if any (at shutdown); its answer.
    pub fn stop_if_running(&self) -> Option<Result<Value, ControlError>> {
        let running = self.lock().running.is_some();
        running.then(|| self.stop())
    }
}

fn describe(dir: &Option<PathBuf>) -> String {
    match dir {
        Some(d) => format!("recording into {}", d.display()),
        None => "processing, not recording".into(),
    }
}

impl SessionControl for IdleSessions {
    fn start(&self) -> Result<Value, ControlError> {
        let mut s = self.lock();
        if let Some(dir) = &s.running {
            return Err(ControlError::AlreadyRunning(describe(dir)));
        }
        if self.handle.stop_requested() {
            return Err(ControlError::Failed(
                "the capture is shutting down".to_string(),
            ));
        }
        let dir = match &self.root {
            Some(root) => {
                let mut n = s.started + 1;
                let dir = loop {
                    let d = root.join(format!("{}-{n:03}", self.prefix));
                    if !d.exists() {
                        break d;
                    }
                    n += 1;
                };
                let recorder = (self.make_recorder)(&dir)
                    .map_err(|e| ControlError::Failed(format!("{}: {e}", dir.display())))?;
                if self.handle.begin_recording(recorder).is_err() {
                    return Err(ControlError::AlreadyRunning(
                        "a recording is in progress".into(),
                    ));
                }
                Some(dir)
            }
            None => None,
        };
        (self.begin)();
        s.started += 1;
        let answer = json!({
            "state": "running",
            "session": s.started,
            "dir": dir.as_ref().map(|d| d.display().to_string()),
        });
        tracing::info!("session {} started: {}", s.started, describe(&dir));
        s.running = Some(dir);
        Ok(answer)
    }

    fn stop(&self) -> Result<Value, ControlError> {
        let mut s = self.lock();
        let Some(dir) = s.running.take() else {
            return Err(ControlError::NotRunning(
                "idle: POST /session/start first".into(),
            ));
        };
        let recording = match self.handle.end_recording() {
            Some(Ok(r)) => Some(r),
            Some(Err(e)) => return Err(ControlError::Failed(e.to_string())),
            None => None,
        };
        let outputs = (self.finish)(dir.as_deref()).map_err(ControlError::Failed)?;
        let answer = json!({
            "state": "idle",
            "session": s.started,
            "dir": dir.as_ref().map(|d| d.display().to_string()),
            "frames_written": recording.as_ref().map(RecordStatus::total_written),
            "recording_failed": recording.as_ref().and_then(|r| r.failed.clone()),
            "outputs": outputs,
        });
        tracing::info!("session {} stopped", s.started);
        s.last = Some(answer.clone());
        Ok(answer)
    }

    fn status(&self) -> Value {
        let s = self.lock();
        json!({
            "mode": "idle",
            "state": if s.running.is_some() { "running" } else { "idle" },
            "sessions": s.started,
            "dir": s.running.as_ref().and_then(|d| d.as_ref()).map(|d| d.display().to_string()),
            "last": s.last,
        })
    }
}
