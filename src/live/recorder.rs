//! Recording while capturing (`vocap capture --record DIR`): every frame
//! each camera delivered is written to the session directory of docs/FORMATS.md
//! section 1 under the camera's own capture counter, with its line in
//! `timestamps.csv`, by writer threads of their own: capture only offers a
//! frame to a bounded queue and never waits (a full queue is a counted
//! recording drop).
//!
//! A frame that carries the camera's own JPEG (an MJPEG camera's frame,
//! Huffman tables already inserted by its stream) is stored as those bytes,
//! undecoded and unchanged, as `frames/<cam>/<i>.jpg`. Other frames (YUYV
//! cameras, replay, the synthetic stage) are encoded by the writer threads,
//! off the capture threads: PNG by default (lossless), or JPEG at
//! [`RecorderConfig::jpeg_quality`] (the rig's YUYV cameras: quality 90).
//!
//! Crash safety: `calibration.toml`, the clean plates and the
//! `timestamps.csv` header are written first and `session.toml` (without
//! `frames`, so the count is the highest index present + 1) last, so a
//! crash during setup leaves a directory that is not yet a session (it can
//! be recorded into again), never one that fails to open. Each frame goes
//! to a temporary name, is flushed to disk and renamed, its directory is
//! flushed (so the rename survives a power cut); only then is its
//! `timestamps.csv` line appended, whole or not at all (a failed append is
//! cut back), and the file flushed. After `kill -9` (or power loss) the
//! directory is a valid session holding every frame written before: at
//! worst a renamed frame lacks its line (replay skips it, with a warning)
//! or a `.partial` file is left (ignored as a stray file). A write error
//! (disk full) stops the recording with a message naming the file; earlier
//! frames stay intact and capture goes on. All file writes go through a
//! [`RecordSink`], so tests inject a full disk.

use crate::segment::Background;
use crate::session::durable;
use crate::session::timestamps::TIMESTAMPS_HEADER;
use crate::session::{
    Calibration, FRAMES_DIR, MANIFEST_FILE, SessionError, SessionManifest, SessionWriter,
    TIMESTAMPS_FILE,
};
use crate::source::CameraFrame;
use crossbeam_channel::{Receiver, Sender, TrySendError, bounded};
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// Where a recorder's bytes go: the disk, or a test double that fails.
pub trait RecordSink: Send + Sync {
    /// Create `path` holding `bytes`, crash-safely: write `path.partial`,
    /// flush it to disk, rename it to `path`. The rename is made durable by
    /// a later [`RecordSink::sync_dir`] of its directory.
    fn write_file(&self, path: &Path, bytes: &[u8]) -> std::io::Result<()>;

    /// Append whole lines `bytes` to `path` (created when missing) and
    /// flush it to disk: all of them or none (a failed write is cut back).
    fn append(&self, path: &Path, bytes: &[u8]) -> std::io::Result<()>;

    /// Flush directory `dir`'s entries (the renames of
    /// [`RecordSink::write_file`]) to disk.
    fn sync_dir(&self, dir: &Path) -> std::io::Result<()>;
}

/// The real disk.
#[derive(Debug, Clone, Copy)]
pub struct DiskSink {
    /// Flush every file and directory to stable storage (fsync) before a
    /// frame's line is appended, and `timestamps.csv` after every append
    /// (default true: survives power loss; false survives a killed process
    /// only).
    pub fsync: bool,
}

impl Default for DiskSink {
    fn default() -> Self {
        Self { fsync: true }
    }
}

impl RecordSink for DiskSink {
    fn write_file(&self, path: &Path, bytes: &[u8]) -> std::io::Result<()> {
        durable::write_renamed(path, bytes, self.fsync)
    }

    fn append(&self, path: &Path, bytes: &[u8]) -> std::io::Result<()> {
        // One write call per batch of whole lines.
        durable::append_whole(path, bytes, self.fsync, |f, b| f.write_all(b))
    }

    fn sync_dir(&self, dir: &Path) -> std::io::Result<()> {
        if self.fsync {
            durable::sync_dir(dir)?;
        }
        Ok(())
    }
}

/// A disk that fills up: the first `files` frame files are written (other
/// files while room is left), every later file fails with ENOSPC ("No
/// space left on device"), and, once
/// full, an append fits only up to the end of the file's last block (as
/// on a real file system, whose last block has room left): a longer one
/// stops there, mid-line, and fails.
#[derive(Debug)]
pub struct DiskFullAfter {
    inner: DiskSink,
    left: AtomicUsize,
    block: u64,
}

impl DiskFullAfter {
    /// A disk with room for `files` more files, in blocks of 4096 bytes.
    pub fn new(inner: DiskSink, files: usize) -> Self {
        Self {
            inner,
            left: AtomicUsize::new(files),
            block: 4096,
        }
    }

    /// The same disk with blocks of `block` bytes (at least 1).
    pub fn with_block(mut self, block: u64) -> Self {
        self.block = block.max(1);
        self
    }

    fn full(&self) -> bool {
        self.left.load(Ordering::SeqCst) == 0
    }
}

fn enospc() -> std::io::Error {
    std::io::Error::from_raw_os_error(28)
}

impl RecordSink for DiskFullAfter {
    fn write_file(&self, path: &Path, bytes: &[u8]) -> std::io::Result<()> {
        // Frame files (`frames/<cam>/<i>.*`) take the room; the few others
        // (the `timestamps.csv` header, the manifest) fit while any is left.
        let is_frame = path
            .parent()
            .and_then(Path::parent)
            .and_then(Path::file_name)
            == Some(FRAMES_DIR.as_ref());
        let ok = if is_frame {
            self.left
                .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |n| n.checked_sub(1))
                .is_ok()
        } else {
            !self.full()
        };
        if !ok {
            return Err(enospc());
        }
        self.inner.write_file(path, bytes)
    }

    fn append(&self, path: &Path, bytes: &[u8]) -> std::io::Result<()> {
        if !self.full() {
            return self.inner.append(path, bytes);
        }
        let block = self.block;
        durable::append_whole(path, bytes, self.inner.fsync, |f, b| {
            let len = f.metadata()?.len();
            let room = ((block - len % block) % block) as usize;
            if b.len() <= room {
                return f.write_all(b);
            }
            f.write_all(&b[..room])?;
            Err(enospc())
        })
    }

    fn sync_dir(&self, dir: &Path) -> std::io::Result<()> {
        self.inner.sync_dir(dir)
    }
}

/// Why a recording could not start or finish.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// Creating the session directory failed.
    #[error("recording: {0}")]
    Session(#[from] SessionError),
    /// Writing a file failed.
    #[error("recording: cannot write {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// Settings of a [`Recorder`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecorderConfig {
    /// Writer threads (encoding and writing; default 2).
    pub threads: usize,
    /// Frames queued for the writers at most; beyond that a frame is not
    /// recorded and counted (default 512).
    pub queue: usize,
    /// Encode frames that carry no camera JPEG as JPEG at this quality
    /// (1-100; `.jpg`) instead of PNG (`None`, the default: lossless).
    pub jpeg_quality: Option<u8>,
}

impl Default for RecorderConfig {
    fn default() -> Self {
        Self {
            threads: 2,
            queue: 512,
            jpeg_quality: None,
        }
    }
}

/// Where a recording stands.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecordStatus {
    /// The session directory.
    pub dir: PathBuf,
    /// Per camera, frames written (file and timestamp line).
    pub written: Vec<u64>,
    /// Per camera, frames not recorded: the writers' queue was full, or the
    /// recording had stopped.
    pub unrecorded: Vec<u64>,
    /// Why recording stopped early (the file and the cause), if it did.
    pub failed: Option<String>,
}

impl RecordStatus {
    /// Frames written, all cameras.
    pub fn total_written(&self) -> u64 {
        self.written.iter().sum()
    }
}

struct Job {
    camera: usize,
    frame: CameraFrame,
}

struct Shared {
    dir: PathBuf,
    names: Vec<String>,
    written: Vec<AtomicU64>,
    unrecorded: Vec<AtomicU64>,
    /// Highest frame index written + 1.
    frames: AtomicUsize,
    stopped: AtomicBool,
    failed: Mutex<Option<String>>,
    /// Serializes appends to timestamps.csv.
    csv: Mutex<()>,
}

impl Shared {
    fn fail(&self, message: String) {
        let mut failed = self.failed.lock().unwrap_or_else(|e| e.into_inner());
        if failed.is_none() {
            let written: u64 = self.written.iter().map(|w| w.load(Ordering::SeqCst)).sum();
            tracing::error!(
                "recording stopped: {message}; the {written} frames written before are intact in {}",
                self.dir.display()
            );
            *failed = Some(message);
        }
        self.stopped.store(true, Ordering::SeqCst);
    }
}

/// Records the frames of a capture into a session directory.
pub struct Recorder {
    tx: Option<Sender<Job>>,
    threads: Vec<JoinHandle<()>>,
    shared: Arc<Shared>,
    writer: SessionWriter,
    sink: Arc<dyn RecordSink>,
}

impl Recorder {
    /// Create the session directory `dir` (refused when it already holds a
    /// session) with `manifest` (its `frames` is left out while recording)
    /// and `calibration`, write the clean plates `backgrounds` (camera
    /// order) and the `timestamps.csv` header, and start the writers.
    pub fn start(
        dir: &Path,
        manifest: &SessionManifest,
        calibration: &Calibration,
        backgrounds: &[Background],
        sink: Arc<dyn RecordSink>,
        config: &RecorderConfig,
    ) -> Result<Self, RecordError> {
        let mut manifest = manifest.clone();
        manifest.session.frames = None;
        // Everything but session.toml first, so that a crash during setup
        // leaves a directory that is not yet a session (and records again).
        let writer = SessionWriter::prepare(dir, &manifest, calibration)?;
        for (c, b) in backgrounds.iter().enumerate() {
            writer.write_background(c, b.image())?;
        }
        let csv = dir.join(TIMESTAMPS_FILE);
        let csv_error = |source| RecordError::Write {
            path: csv.clone(),
            source,
        };
        // Replaces the header of an earlier setup cut short.
        sink.write_file(&csv, format!("{TIMESTAMPS_HEADER}\n").as_bytes())
            .map_err(csv_error)?;
        writer.commit()?;
        let n = manifest.cameras.len();
        let shared = Arc::new(Shared {
            dir: dir.to_path_buf(),
            names: manifest.cameras.iter().map(|c| c.name.clone()).collect(),
            written: (0..n).map(|_| AtomicU64::new(0)).collect(),
            unrecorded: (0..n).map(|_| AtomicU64::new(0)).collect(),
            frames: AtomicUsize::new(0),
            stopped: AtomicBool::new(false),
            failed: Mutex::new(None),
            csv: Mutex::new(()),
        });
        let (tx, rx) = bounded::<Job>(config.queue.max(1));
        let threads = (0..config.threads.max(1))
            .map(|i| {
                let rx = rx.clone();
                let shared = shared.clone();
                let writer = writer.clone();
                let sink = sink.clone();
                let jpeg_quality = config.jpeg_quality;
                std::thread::Builder::new()
                    .name(format!("vocap-record-{i}"))
                    .spawn(move || write_loop(&rx, &shared, &writer, sink.as_ref(), jpeg_quality))
                    .expect("spawn a recorder thread")
            })
            .collect();
        tracing::info!("recording to {}", dir.display());
        Ok(Self {
            tx: Some(tx),
            threads,
            shared,
            writer,
            sink,
        })
    }

    /// Offer camera `camera`'s frame (its `frame` is the capture counter
    /// used as file index). Never waits; returns false when it will not be
    /// recorded (queue full, or recording stopped), which is counted.
    pub fn offer(&self, camera: usize, frame: &CameraFrame) -> bool {
        let Some(count) = self.shared.unrecorded.get(camera) else {
            return false;
        };
        if self.shared.stopped.load(Ordering::Relaxed) {
            count.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        let job = Job {
            camera,
            frame: frame.clone(),
        };
        match self.tx.as_ref().map(|tx| tx.try_send(job)) {
            Some(Ok(())) => true,
            Some(Err(TrySendError::Full(_))) | Some(Err(TrySendError::Disconnected(_))) | None => {
                count.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Where the recording stands now.
    pub fn status(&self) -> RecordStatus {
        let load = |v: &[AtomicU64]| v.iter().map(|a| a.load(Ordering::Relaxed)).collect();
        RecordStatus {
            dir: self.shared.dir.clone(),
            written: load(&self.shared.written),
            unrecorded: load(&self.shared.unrecorded),
            failed: self
                .shared
                .failed
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .clone(),
        }
    }

    /// Write what is queued, stop the writers and finalize `session.toml`
    /// with `frames` = the highest frame index written + 1.
    pub fn finish(mut self) -> Result<RecordStatus, RecordError> {
        drop(self.tx.take());
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
        let mut manifest = self.writer.manifest().clone();
        let frames = self.shared.frames.load(Ordering::SeqCst);
        if frames > 0 {
            manifest.session.frames = Some(frames);
            let path = self.shared.dir.join(MANIFEST_FILE);
            let written = self
                .sink
                .write_file(&path, manifest.to_toml_string().as_bytes())
                .and_then(|()| self.sink.sync_dir(&self.shared.dir));
            if let Err(source) = written {
                // The manifest without `frames` stays valid.
                self.shared.fail(format!("{}: {source}", path.display()));
            }
        }
        let status = self.status();
        tracing::info!(
            "recorded {} frames to {}",
            status.total_written(),
            status.dir.display()
        );
        Ok(status)
    }
}

/// Frames written between two appends to timestamps.csv.
const BATCH: usize = 32;

/// A frame's file bytes and extension: the camera's JPEG unchanged, or the
/// image encoded as JPEG at `jpeg_quality`, or as PNG.
fn encode_frame(
    frame: &CameraFrame,
    jpeg_quality: Option<u8>,
) -> Result<(std::borrow::Cow<'_, [u8]>, &'static str), String> {
    if let Some(jpeg) = &frame.jpeg {
        return Ok((std::borrow::Cow::Borrowed(jpeg), "jpg"));
    }
    let image = frame.pixels().map_err(|e| e.to_string())?;
    if let Some(q) = jpeg_quality {
        return super::jpeg::encode_rgb(&image, q)
            .map(|b| (b.into(), "jpg"))
            .map_err(|e| e.to_string());
    }
    let (w, h) = image.dimensions();
    let mut bytes = Vec::with_capacity(image.as_raw().len() / 2);
    PngEncoder::new_with_quality(&mut bytes, CompressionType::Fast, FilterType::Sub)
        .write_image(image.as_raw(), w, h, ExtendedColorType::Rgb8)
        .map_err(|e| e.to_string())?;
    Ok((bytes.into(), "png"))
}

fn write_loop(
    rx: &Receiver<Job>,
    shared: &Shared,
    writer: &SessionWriter,
    sink: &dyn RecordSink,
    jpeg_quality: Option<u8>,
) {
    let csv = shared.dir.join(TIMESTAMPS_FILE);
    while let Ok(first) = rx.recv() {
        let mut batch = vec![first];
        batch.extend(rx.try_iter().take(BATCH - 1));
        let mut lines = String::new();
        let mut done: Vec<(usize, usize)> = Vec::new();
        for job in batch {
            if shared.stopped.load(Ordering::Relaxed) {
                shared.unrecorded[job.camera].fetch_add(1, Ordering::Relaxed);
                continue;
            }
            let f = &job.frame;
            let path = match writer.frame_path(job.camera, f.frame) {
                Ok(p) => p,
                Err(e) => {
                    shared.fail(e.to_string());
                    continue;
                }
            };
            let (bytes, ext) = match encode_frame(f, jpeg_quality) {
                Ok(b) => b,
                Err(e) => {
                    shared.fail(format!("{}: cannot encode: {e}", path.display()));
                    continue;
                }
            };
            let path = path.with_extension(ext);
            if let Err(e) = sink.write_file(&path, &bytes) {
                shared.fail(format!("{}: {e}", path.display()));
                shared.unrecorded[job.camera].fetch_add(1, Ordering::Relaxed);
                continue;
            }
            lines.push_str(&format!(
                "{},{},{},{}\n",
                shared.names[job.camera],
                f.frame,
                f.timestamp_ns,
                f.sequence.map(|s| s.to_string()).unwrap_or_default()
            ));
            done.push((job.camera, f.frame));
        }
        if lines.is_empty() {
            continue;
        }
        // A line only once its frame's rename is on disk: flush the
        // directories of the frames first.
        let mut cameras: Vec<usize> = done.iter().map(|&(c, _)| c).collect();
        cameras.sort_unstable();
        cameras.dedup();
        if let Some(e) = cameras.iter().find_map(|&c| {
            let dir = shared.dir.join(FRAMES_DIR).join(&shared.names[c]);
            sink.sync_dir(&dir)
                .err()
                .map(|e| format!("{}: {e}", dir.display()))
        }) {
            shared.fail(e);
            continue;
        }
        let appended = {
            let _guard = shared.csv.lock().unwrap_or_else(|e| e.into_inner());
            sink.append(&csv, lines.as_bytes())
        };
        match appended {
            Ok(()) => {
                for (camera, frame) in done {
                    shared.written[camera].fetch_add(1, Ordering::Relaxed);
                    shared.frames.fetch_max(frame + 1, Ordering::SeqCst);
                }
            }
            Err(e) => shared.fail(format!("{}: {e}", csv.display())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::live::jpeg;
    use crate::session::Session;
    use crate::session::testing::{H, W, calibration, image, manifest};

    fn record(frames: &[(usize, CameraFrame)], config: &RecorderConfig) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("rec");
        let r = Recorder::start(
            &root,
            &manifest(2, None),
            &calibration(2),
            &[],
            Arc::new(DiskSink { fsync: false }),
            config,
        )
        .unwrap();
        for (c, f) in frames {
            assert!(r.offer(*c, f));
        }
        let status = r.finish().unwrap();
        assert_eq!(status.total_written(), frames.len() as u64);
        dir
    }

    fn frame(camera: usize, i: usize) -> CameraFrame {
        CameraFrame::new(
            Arc::new(image(camera, i)),
            i,
            i as u64 * 33_000_000,
            Some(i as u64),
        )
    }

    #[test]
    fn a_disk_that_fills_mid_line_leaves_whole_rows_for_every_frame_acknowledged() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("rec");
        // Blocks of 64 bytes: the batch's lines after the disk filled
        // overrun the last block and the write stops mid-line.
        let sink = DiskFullAfter::new(DiskSink { fsync: false }, 20).with_block(64);
        let config = RecorderConfig {
            threads: 1,
            ..RecorderConfig::default()
        };
        let r = Recorder::start(
            &root,
            &manifest(2, None),
            &calibration(2),
            &[],
            Arc::new(sink),
            &config,
        )
        .unwrap();
        for i in 0..15 {
            for c in 0..2 {
                r.offer(c, &frame(c, i));
            }
        }
        let status = r.finish().unwrap();
        assert!(status.failed.is_some(), "{status:?}");
        let csv = std::fs::read_to_string(root.join(TIMESTAMPS_FILE)).unwrap();
        assert!(csv.ends_with('\n'), "a torn line is cut back: {csv:?}");
        assert_eq!(
            csv.lines().count() as u64 - 1,
            status.total_written(),
            "a line for every frame acknowledged, no more"
        );
        let s = Session::open(&root).unwrap();
        let listed: usize = (0..2)
            .map(|c| s.timestamps().unwrap().camera(c).len())
            .sum();
        assert_eq!(listed as u64, status.total_written());
    }

    /// The disk, logging what is done to it.
    struct Logged(Mutex<Vec<String>>);

    impl RecordSink for Logged {
        fn write_file(&self, path: &Path, bytes: &[u8]) -> std::io::Result<()> {
            DiskSink { fsync: false }.write_file(path, bytes)
        }
        fn append(&self, path: &Path, bytes: &[u8]) -> std::io::Result<()> {
            self.0.lock().unwrap().push("append".into());
            DiskSink { fsync: false }.append(path, bytes)
        }
        fn sync_dir(&self, dir: &Path) -> std::io::Result<()> {
            let name = dir.file_name().unwrap().to_string_lossy().into_owned();
            self.0.lock().unwrap().push(format!("sync {name}"));
            Ok(())
        }
    }

    #[test]
    fn a_frame_directory_is_flushed_before_its_lines_are_appended() {
        let dir = tempfile::tempdir().unwrap();
        let log = Arc::new(Logged(Mutex::new(Vec::new())));
        let r = Recorder::start(
            &dir.path().join("rec"),
            &manifest(2, None),
            &calibration(2),
            &[],
            log.clone(),
            &RecorderConfig::default(),
        )
        .unwrap();
        for i in 0..6 {
            r.offer(i % 2, &frame(i % 2, i / 2));
        }
        r.finish().unwrap();
        let log = log.0.lock().unwrap();
        let mut synced = Vec::new();
        for op in log.iter() {
            if op == "append" {
                assert!(!synced.is_empty(), "an append before any flush: {log:?}");
                synced.clear();
            } else {
                synced.push(op.clone());
            }
        }
        assert!(log.iter().any(|op| op == "sync cam01"), "{log:?}");
    }

    #[test]
    fn a_setup_cut_short_is_not_yet_a_session_and_records_again() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("rec");
        // The state a kill during setup leaves: everything but the manifest,
        // and a header cut short.
        SessionWriter::prepare(&root, &manifest(2, None), &calibration(2)).unwrap();
        std::fs::write(root.join(TIMESTAMPS_FILE), "camera,fr").unwrap();
        assert!(matches!(
            Session::open(&root),
            Err(SessionError::NotASession { .. })
        ));
        let r = Recorder::start(
            &root,
            &manifest(2, None),
            &calibration(2),
            &[],
            Arc::new(DiskSink { fsync: true }),
            &RecorderConfig::default(),
        )
        .unwrap();
        assert!(r.offer(0, &frame(0, 0)));
        let status = r.finish().unwrap();
        assert_eq!(status.total_written(), 1);
        let s = Session::open(&root).unwrap();
        assert_eq!(s.frame_count(), 1);
        assert_eq!(s.timestamps().unwrap().camera(0).len(), 1);
    }

    #[test]
    fn a_camera_jpeg_is_recorded_byte_for_byte_and_replays() {
        // An MJPEG camera's frame: encoded once by the camera, never again.
        let bytes: Arc<[u8]> = jpeg::encode_rgb(&image(0, 0), 95).unwrap().into();
        let mut f0 = frame(0, 0);
        f0.jpeg = Some(bytes.clone());
        let dir = record(&[(0, f0), (1, frame(1, 0))], &RecorderConfig::default());
        let root = dir.path().join("rec");
        let on_disk = std::fs::read(root.join("frames/cam00/000000.jpg")).unwrap();
        assert_eq!(on_disk, &bytes[..], "stored undecoded, unchanged");
        assert!(
            root.join("frames/cam01/000000.png").is_file(),
            "a raw frame stays PNG by default"
        );
        let s = Session::open(&root).unwrap();
        assert_eq!(s.load_frame(0, 0).unwrap().unwrap().dimensions(), (W, H));
        assert_eq!(s.load_frame(1, 0).unwrap().unwrap(), image(1, 0));
    }

    #[test]
    fn raw_frames_are_jpeg_encoded_when_asked() {
        let config = RecorderConfig {
            jpeg_quality: Some(90),
            ..RecorderConfig::default()
        };
        let dir = record(&[(0, frame(0, 0)), (0, frame(0, 1))], &config);
        let root = dir.path().join("rec");
        for i in 0..2 {
            let path = root.join(format!("frames/cam00/00000{i}.jpg"));
            let bytes = std::fs::read(&path).unwrap();
            assert_eq!(jpeg::dimensions(&bytes).unwrap(), (W, H), "{path:?}");
        }
        let s = Session::open(&root).unwrap();
        assert_eq!(s.frame_count(), 2);
        assert!(s.timestamps().is_some());
    }
}
