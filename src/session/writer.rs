//! Recording a session directory (docs/FORMATS.md section 1): the manifest and
//! calibration first, then frames, clean plates and timestamps as they
//! come. Every method takes `&self` and touches only its own file, so
//! cameras and frames can be written from many threads at once (rayon).
//! Images are written to a temporary name and renamed, so a crash never
//! leaves a truncated frame under a valid name.

use super::directory::match_calibration;
use super::durable;
use super::timestamps::{TimestampRecord, to_csv};
use super::{
    BACKGROUND_DIR, CALIBRATION_FILE, Calibration, FRAMES_DIR, MANIFEST_FILE, MAX_FRAMES,
    SessionError, SessionManifest, TIMESTAMPS_FILE, frame_file_name,
};
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder, RgbImage};
use std::path::{Path, PathBuf};

/// Writes one session directory. Create it with [`SessionWriter::create`],
/// then write frames with [`SessionWriter::write_frame`] from any thread.
#[derive(Debug, Clone)]
pub struct SessionWriter {
    root: PathBuf,
    manifest: SessionManifest,
}

fn write_error(path: &Path) -> impl FnOnce(std::io::Error) -> SessionError + '_ {
    move |source| SessionError::Write {
        path: path.to_path_buf(),
        source,
    }
}

impl SessionWriter {
    /// Create the session directory `dir` (and `frames/<camera>/`,
    /// `background/`), write `calibration.toml` and `session.toml`: the
    /// [`SessionWriter::prepare`] and [`SessionWriter::commit`] of a
    /// session that needs nothing else before it opens.
    pub fn create(
        dir: impl AsRef<Path>,
        manifest: &SessionManifest,
        calibration: &Calibration,
    ) -> Result<Self, SessionError> {
        let writer = Self::prepare(dir, manifest, calibration)?;
        writer.commit()?;
        Ok(writer)
    }

    /// Set up the session directory `dir` without making it a session yet:
    /// create it (and `frames/<camera>/`, `background/`) and write
    /// `calibration.toml` durably; `session.toml` comes last, with
    /// [`SessionWriter::commit`]. Whatever else must be there before the
    /// session opens (clean plates, the `timestamps.csv` header) is written
    /// in between, so a crash during setup leaves a directory that is not
    /// yet a session (and can be set up again), never one that fails to
    /// open. The manifest is validated and must agree with the calibration
    /// (every camera calibrated at its image size). Refuses a directory
    /// that already holds a `session.toml`.
    pub fn prepare(
        dir: impl AsRef<Path>,
        manifest: &SessionManifest,
        calibration: &Calibration,
    ) -> Result<Self, SessionError> {
        let root = dir.as_ref().to_path_buf();
        let manifest_path = root.join(MANIFEST_FILE);
        let calibration_path = root.join(CALIBRATION_FILE);
        manifest.validate(&manifest_path)?;
        match_calibration(manifest, &manifest_path, calibration, &calibration_path)?;
        if manifest_path.exists() {
            return Err(SessionError::AlreadyExists {
                path: manifest_path,
            });
        }
        for c in &manifest.cameras {
            let d = root.join(FRAMES_DIR).join(&c.name);
            std::fs::create_dir_all(&d).map_err(write_error(&d))?;
        }
        let d = root.join(BACKGROUND_DIR);
        std::fs::create_dir_all(&d).map_err(write_error(&d))?;
        durable::write_atomically(
            &calibration_path,
            calibration.to_toml_string().as_bytes(),
            true,
        )
        .map_err(write_error(&calibration_path))?;
        Ok(Self {
            root,
            manifest: manifest.clone(),
        })
    }

    /// Write `session.toml` (to a temporary name, flushed, renamed) and
    /// flush the directories that lead to it: from here on the directory
    /// opens as a session, after a crash or a power cut too.
    pub fn commit(&self) -> Result<(), SessionError> {
        let manifest_path = self.root.join(MANIFEST_FILE);
        if manifest_path.exists() {
            return Err(SessionError::AlreadyExists {
                path: manifest_path,
            });
        }
        let frames = self.root.join(FRAMES_DIR);
        for d in [frames.as_path(), self.root.join(BACKGROUND_DIR).as_path()] {
            durable::sync_dir(d).map_err(write_error(d))?;
        }
        durable::write_atomically(
            &manifest_path,
            self.manifest.to_toml_string().as_bytes(),
            true,
        )
        .map_err(write_error(&manifest_path))?;
        // The session directory's own entry, in its parent.
        if let Some(parent) = self.root.parent().filter(|p| !p.as_os_str().is_empty()) {
            durable::sync_dir(parent).map_err(write_error(parent))?;
        }
        tracing::info!(
            "created session {} ({} cameras)",
            self.root.display(),
            self.manifest.cameras.len()
        );
        Ok(())
    }

    /// The session directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The manifest written.
    pub fn manifest(&self) -> &SessionManifest {
        &self.manifest
    }

    fn camera_name(&self, camera: usize) -> Result<&str, SessionError> {
        self.manifest
            .cameras
            .get(camera)
            .map(|c| c.name.as_str())
            .ok_or(SessionError::NoSuchCamera {
                index: camera,
                count: self.manifest.cameras.len(),
            })
    }

    /// Refuse a frame index that [`super::Session::open`] would ignore: at
    /// or beyond the manifest's `frames` (or [`MAX_FRAMES`] without it).
    fn check_frame(&self, camera: usize, frame: usize) -> Result<(), SessionError> {
        let name = self.camera_name(camera)?;
        let frames = self.manifest.frames().unwrap_or(MAX_FRAMES);
        if frame >= frames {
            return Err(SessionError::FrameOutOfRange {
                camera: name.to_string(),
                frame,
                frames,
            });
        }
        Ok(())
    }

    /// Where [`SessionWriter::write_frame`] puts a frame:
    /// `frames/<camera>/<frame:06>.png`.
    pub fn frame_path(&self, camera: usize, frame: usize) -> Result<PathBuf, SessionError> {
        let name = self.camera_name(camera)?;
        Ok(self
            .root
            .join(FRAMES_DIR)
            .join(name)
            .join(frame_file_name(frame, "png")))
    }

    /// Write camera `camera`'s frame `frame` as PNG (fast compression).
    /// The image must have the camera's size and `frame` must lie below
    /// the manifest's `frames`. Returns the file written.
    pub fn write_frame(
        &self,
        camera: usize,
        frame: usize,
        image: &RgbImage,
    ) -> Result<PathBuf, SessionError> {
        self.check_frame(camera, frame)?;
        let path = self.frame_path(camera, frame)?;
        self.write_png(camera, &path, image, false)?;
        Ok(path)
    }

    /// Write frame `frame` of every camera (`images[c]` for camera `c`) as
    /// PNG, the cameras in parallel; returns the bytes written.
    pub fn write_frame_set(&self, frame: usize, images: &[RgbImage]) -> Result<u64, SessionError> {
        use rayon::prelude::*;
        let written: Vec<PathBuf> = images
            .par_iter()
            .enumerate()
            .map(|(c, image)| self.write_frame(c, frame, image))
            .collect::<Result<_, _>>()?;
        Ok(written
            .iter()
            .filter_map(|p| std::fs::metadata(p).ok())
            .map(|m| m.len())
            .sum())
    }

    /// Store an already encoded JPEG (a camera's MJPEG frame, with Huffman
    /// tables) as `frames/<camera>/<frame:06>.jpg`, unchanged. Its header
    /// must decode and give the camera's size, and `frame` must lie below
    /// the manifest's `frames`. Returns the file written.
    pub fn write_jpeg_frame(
        &self,
        camera: usize,
        frame: usize,
        jpeg: &[u8],
    ) -> Result<PathBuf, SessionError> {
        self.check_frame(camera, frame)?;
        let png = self.frame_path(camera, frame)?;
        let path = png.with_extension("jpg");
        let mc = &self.manifest.cameras[camera];
        let image_error = |source| SessionError::Image {
            camera: mc.name.clone(),
            path: path.clone(),
            source,
        };
        let found =
            image::ImageReader::with_format(std::io::Cursor::new(jpeg), image::ImageFormat::Jpeg)
                .into_dimensions()
                .map_err(image_error)?;
        mc.check_size(&path, found)?;
        durable::write_atomically(&path, jpeg, false).map_err(write_error(&path))?;
        Ok(path)
    }

    /// Write camera `camera`'s clean plate `background/<camera>.png`
    /// (flushed to disk: a session has one per camera).
    pub fn write_background(
        &self,
        camera: usize,
        image: &RgbImage,
    ) -> Result<PathBuf, SessionError> {
        let name = self.camera_name(camera)?;
        let path = self.root.join(BACKGROUND_DIR).join(format!("{name}.png"));
        self.write_png(camera, &path, image, true)?;
        Ok(path)
    }

    /// Write `timestamps.csv` (header, then `records` in order). Every
    /// record's camera must be a camera of the manifest.
    pub fn write_timestamps(&self, records: &[TimestampRecord]) -> Result<PathBuf, SessionError> {
        let path = self.root.join(TIMESTAMPS_FILE);
        if let Some((i, r)) = records
            .iter()
            .enumerate()
            .find(|(_, r)| self.manifest.camera_index(&r.camera).is_none())
        {
            return Err(SessionError::Timestamps {
                path,
                line: i + 2,
                problem: format!("camera {:?} is not in {MANIFEST_FILE}", r.camera),
            });
        }
        std::fs::write(&path, to_csv(records)).map_err(write_error(&path))?;
        Ok(path)
    }

    fn write_png(
        &self,
        camera: usize,
        path: &Path,
        image: &RgbImage,
        fsync: bool,
    ) -> Result<(), SessionError> {
        let mc = &self.manifest.cameras[camera];
        mc.check_size(path, image.dimensions())?;
        // Encode in memory, then one write: every I/O error is reported
        // (a BufWriter would drop errors of its final flush).
        let mut bytes = Vec::with_capacity(image.as_raw().len() / 2);
        PngEncoder::new_with_quality(&mut bytes, CompressionType::Fast, FilterType::Sub)
            .write_image(image.as_raw(), mc.width, mc.height, ExtendedColorType::Rgb8)
            .map_err(|source| SessionError::Image {
                camera: mc.name.clone(),
                path: path.to_path_buf(),
                source,
            })?;
        durable::write_atomically(path, &bytes, fsync).map_err(write_error(path))
    }
}
