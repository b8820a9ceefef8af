//! Opening a session directory (docs/FORMATS.md section 1): the manifest, the
//! calibration when present, the frame files of every camera, the clean
//! plates and `timestamps.csv`, all checked against each other before any
//! frame is decoded.

use super::{
    BACKGROUND_DIR, CALIBRATION_FILE, Calibration, FRAMES_DIR, MANIFEST_FILE, MAX_FRAMES,
    SessionError, SessionManifest, TIMESTAMPS_FILE, Timestamps,
};
use crate::geometry::Camera;
use image::RgbImage;
use rayon::prelude::*;
use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

/// How many frames one camera lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DropCounts {
    /// Frame indices with no file for this camera: below the frame count
    /// without `timestamps.csv` (frame set i needs frame i of every
    /// camera); with it, only up to the camera's last frame on disk or
    /// listed (each camera's counter is its own, and one that stopped
    /// earlier dropped nothing).
    pub missing_files: usize,
    /// Frames the driver dropped: gaps in `sequence` of `timestamps.csv`.
    pub sequence_gaps: u64,
}

impl DropCounts {
    /// All frames lost, on disk or by the driver.
    pub fn total(&self) -> u64 {
        self.missing_files as u64 + self.sequence_gaps
    }
}

/// An opened, validated session directory. Cameras are indexed in the
/// order of the manifest's `[[cameras]]`; frames are decoded on demand.
#[derive(Debug, Clone)]
pub struct Session {
    root: PathBuf,
    manifest: SessionManifest,
    calibration: Option<Calibration>,
    /// The calibrated cameras in manifest order (empty without calibration).
    cameras: Vec<Camera>,
    /// `frames[camera]`: frame index -> file, indices below `frame_count`;
    /// a dropped frame has no entry (sparse: memory follows the files).
    frames: Vec<BTreeMap<usize, PathBuf>>,
    backgrounds: Vec<Option<PathBuf>>,
    timestamps: Option<Timestamps>,
    frame_count: usize,
}

/// The calibrated cameras of `manifest`, in manifest order, after checking
/// that every manifest camera is calibrated at the manifest's image size.
/// Calibrated cameras absent from the manifest are ignored (warned).
pub(super) fn match_calibration(
    manifest: &SessionManifest,
    manifest_path: &Path,
    calibration: &Calibration,
    calibration_path: &Path,
) -> Result<Vec<Camera>, SessionError> {
    let mut cameras = Vec::with_capacity(manifest.cameras.len());
    for mc in &manifest.cameras {
        let cam =
            calibration
                .camera(&mc.name)
                .ok_or_else(|| SessionError::CameraNotCalibrated {
                    camera: mc.name.clone(),
                    manifest: manifest_path.to_path_buf(),
                    calibration: calibration_path.to_path_buf(),
                })?;
        if (cam.width, cam.height) != (mc.width, mc.height) {
            return Err(SessionError::CalibrationSize {
                camera: mc.name.clone(),
                manifest: manifest_path.to_path_buf(),
                manifest_size: (mc.width, mc.height),
                calibration: calibration_path.to_path_buf(),
                calibration_size: (cam.width, cam.height),
            });
        }
        cameras.push(cam.clone());
    }
    for cam in &calibration.cameras {
        if manifest.camera_index(&cam.name).is_none() {
            tracing::warn!(
                "camera {:?} of {} is not in {}; ignored",
                cam.name,
                calibration_path.display(),
                manifest_path.display()
            );
        }
    }
    Ok(cameras)
}

/// The frame index of a file name `NNNNNN.png|.jpg|.jpeg` (6 digits or
/// more, zero-padded), `None` for anything else.
fn frame_index(name: &str) -> Option<usize> {
    let (stem, ext) = name.rsplit_once('.')?;
    let ext = ext.to_ascii_lowercase();
    if !matches!(ext.as_str(), "png" | "jpg" | "jpeg") || !stem.bytes().all(|b| b.is_ascii_digit())
    {
        return None;
    }
    let i: usize = stem.parse().ok()?;
    (format!("{i:06}") == stem).then_some(i)
}

fn read_dir(dir: &Path) -> Result<Vec<(String, PathBuf)>, SessionError> {
    let err = |source| SessionError::Read {
        path: dir.to_path_buf(),
        source,
    };
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(err)? {
        let entry = entry.map_err(err)?;
        out.push((
            entry.file_name().to_string_lossy().into_owned(),
            entry.path(),
        ));
    }
    out.sort();
    Ok(out)
}

/// The frame files of one camera's directory, by index.
fn scan_camera(camera: &str, dir: &Path) -> Result<BTreeMap<usize, PathBuf>, SessionError> {
    let mut files = BTreeMap::new();
    if !dir.is_dir() {
        tracing::warn!(
            "camera {camera:?}: no directory {}; every frame is dropped",
            dir.display()
        );
        return Ok(files);
    }
    for (name, path) in read_dir(dir)? {
        match frame_index(&name) {
            Some(i) if i >= MAX_FRAMES => {
                return Err(SessionError::FrameIndexTooLarge {
                    camera: camera.to_string(),
                    path,
                    frame: i,
                });
            }
            Some(i) => {
                if let Some(first) = files.insert(i, path.clone()) {
                    return Err(SessionError::DuplicateFrame {
                        camera: camera.to_string(),
                        frame: i,
                        first,
                        second: path,
                    });
                }
            }
            None => tracing::warn!("camera {camera:?}: stray file {} ignored", path.display()),
        }
    }
    Ok(files)
}

impl Session {
    /// Open and validate the session directory `dir`: the manifest, the
    /// calibration when present (its cameras must cover the manifest's at
    /// the same image sizes), every frame and background file (the size in
    /// its header must be the camera's; headers are read in parallel) and
    /// `timestamps.csv` when present. `dir` may also be the session's
    /// `session.toml` itself.
    pub fn open(dir: impl AsRef<Path>) -> Result<Self, SessionError> {
        let given = dir.as_ref();
        let root = match given.parent() {
            Some(parent)
                if given.is_file() && given.file_name() == Some(MANIFEST_FILE.as_ref()) =>
            {
                if parent.as_os_str().is_empty() {
                    PathBuf::from(".")
                } else {
                    parent.to_path_buf()
                }
            }
            _ => given.to_path_buf(),
        };
        let manifest_path = root.join(MANIFEST_FILE);
        if !root.exists() {
            return Err(SessionError::NoSuchSession { path: root });
        }
        if root.is_dir() && !manifest_path.exists() {
            return Err(SessionError::NotASession { path: root });
        }
        let manifest = SessionManifest::load(&manifest_path)?;
        let calibration_path = root.join(CALIBRATION_FILE);
        let (calibration, cameras) = if calibration_path.exists() {
            let c = Calibration::load(&calibration_path)?;
            let cams = match_calibration(&manifest, &manifest_path, &c, &calibration_path)?;
            (Some(c), cams)
        } else {
            tracing::info!("{} has no {CALIBRATION_FILE}", root.display());
            (None, Vec::new())
        };

        let frames_dir = root.join(FRAMES_DIR);
        let mut scanned = Vec::with_capacity(manifest.cameras.len());
        for mc in &manifest.cameras {
            scanned.push(scan_camera(&mc.name, &frames_dir.join(&mc.name))?);
        }
        if frames_dir.is_dir() {
            let known: HashSet<&str> = manifest.cameras.iter().map(|c| c.name.as_str()).collect();
            for (name, path) in read_dir(&frames_dir)? {
                if !known.contains(name.as_str()) {
                    tracing::warn!(
                        "{} is not a camera of {MANIFEST_FILE}; ignored",
                        path.display()
                    );
                }
            }
        }
        let highest = scanned
            .iter()
            .filter_map(|m| m.keys().next_back())
            .max()
            .copied();
        let frame_count = match manifest.frames() {
            Some(n) => {
                if let Some(h) = highest.filter(|&h| h >= n) {
                    tracing::warn!("frame files up to {h} exist beyond frames = {n}; ignored");
                }
                n
            }
            None => highest.map_or(0, |h| h + 1),
        };
        let frames: Vec<BTreeMap<usize, PathBuf>> = scanned
            .into_iter()
            .map(|mut files| {
                files.split_off(&frame_count);
                files
            })
            .collect();

        let background_dir = root.join(BACKGROUND_DIR);
        let backgrounds: Vec<Option<PathBuf>> = manifest
            .cameras
            .iter()
            .map(|c| Some(background_dir.join(format!("{}.png", c.name))).filter(|p| p.is_file()))
            .collect();
        if background_dir.is_dir() {
            for (name, path) in read_dir(&background_dir)? {
                let camera = name
                    .strip_suffix(".png")
                    .and_then(|n| manifest.camera_index(n));
                if camera.is_none() {
                    tracing::warn!(
                        "stray file {} ignored (expected background/<camera>.png)",
                        path.display()
                    );
                }
            }
        }

        let timestamps_path = root.join(TIMESTAMPS_FILE);
        let timestamps = if timestamps_path.exists() {
            let names: Vec<&str> = manifest.cameras.iter().map(|c| c.name.as_str()).collect();
            Some(Timestamps::load(&timestamps_path, &names)?)
        } else {
            None
        };

        let mut session = Self {
            root,
            manifest,
            calibration,
            cameras,
            frames,
            backgrounds,
            timestamps,
            frame_count,
        };
        session.check_image_sizes()?;
        Ok(session)
    }

    /// Read the header of every frame and background file (in parallel).
    /// A frame whose header does not decode or gives another size than its
    /// camera's is damaged: it is dropped with a warning naming camera and
    /// file (as a frame whose body does not decode is, when loaded), so one
    /// damaged frame never makes the session unopenable. A camera none of
    /// whose frames fit, or a clean plate that does not, is refused with
    /// the first such error: that is a wrong manifest, not damage.
    fn check_image_sizes(&mut self) -> Result<(), SessionError> {
        for (c, b) in self.backgrounds.iter().enumerate() {
            if let Some(b) = b {
                self.check_header(c, b)?;
            }
        }
        let files: Vec<(usize, usize, &Path)> = (0..self.camera_count())
            .flat_map(|c| {
                self.frames[c]
                    .iter()
                    .map(move |(&i, p)| (c, i, p.as_path()))
            })
            .collect();
        let bad: Vec<(usize, usize, SessionError)> = files
            .par_iter()
            .filter_map(|&(c, i, path)| self.check_header(c, path).err().map(|e| (c, i, e)))
            .collect();
        let mut bad_per_camera = vec![0usize; self.camera_count()];
        for (c, _, _) in &bad {
            bad_per_camera[*c] += 1;
        }
        for (c, i, e) in bad {
            if bad_per_camera[c] == self.frames[c].len() {
                return Err(e);
            }
            tracing::warn!("{e}; frame {i} of camera {:?} dropped", self.camera_name(c));
            self.frames[c].remove(&i);
        }
        Ok(())
    }

    fn check_header(&self, camera: usize, path: &Path) -> Result<(), SessionError> {
        let found = image::image_dimensions(path).map_err(|source| SessionError::Image {
            camera: self.camera_name(camera).to_string(),
            path: path.to_path_buf(),
            source,
        })?;
        self.manifest.cameras[camera].check_size(path, found)
    }

    /// Decode an image file as 8-bit RGB and check its size.
    fn decode(&self, camera: usize, path: &Path) -> Result<RgbImage, SessionError> {
        let image = image::open(path)
            .map_err(|source| SessionError::Image {
                camera: self.camera_name(camera).to_string(),
                path: path.to_path_buf(),
                source,
            })?
            .into_rgb8();
        self.manifest.cameras[camera].check_size(path, image.dimensions())?;
        Ok(image)
    }

    fn check_camera(&self, camera: usize) -> Result<(), SessionError> {
        if camera >= self.camera_count() {
            return Err(SessionError::NoSuchCamera {
                index: camera,
                count: self.camera_count(),
            });
        }
        Ok(())
    }

    /// The session directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The manifest.
    pub fn manifest(&self) -> &SessionManifest {
        &self.manifest
    }

    /// Nominal frame rate, frames per second.
    pub fn fps(&self) -> f64 {
        self.manifest.session.fps
    }

    /// Number of frame indices, `0..frame_count()`: the manifest's `frames`,
    /// or the highest index present + 1 when it is absent.
    pub fn frame_count(&self) -> usize {
        self.frame_count
    }

    /// Number of cameras (manifest order).
    pub fn camera_count(&self) -> usize {
        self.manifest.cameras.len()
    }

    /// Name of camera `camera` (manifest index).
    ///
    /// Panics when `camera >= camera_count()`.
    pub fn camera_name(&self, camera: usize) -> &str {
        &self.manifest.cameras[camera].name
    }

    /// The calibration, when the session has a `calibration.toml`.
    pub fn calibration(&self) -> Option<&Calibration> {
        self.calibration.as_ref()
    }

    /// The calibration, or an error naming the missing `calibration.toml`
    /// (processing requires it).
    pub fn require_calibration(&self) -> Result<&Calibration, SessionError> {
        self.calibration
            .as_ref()
            .ok_or_else(|| SessionError::NoCalibration {
                path: self.root.join(CALIBRATION_FILE),
            })
    }

    /// The calibrated cameras in manifest order (the order of frame sets),
    /// or an error naming the missing `calibration.toml`.
    pub fn cameras(&self) -> Result<&[Camera], SessionError> {
        self.require_calibration()?;
        Ok(&self.cameras)
    }

    /// The file of one camera's frame, `None` when it was dropped or the
    /// indices are out of range.
    pub fn frame_path(&self, camera: usize, frame: usize) -> Option<&Path> {
        self.frames.get(camera)?.get(&frame).map(PathBuf::as_path)
    }

    /// True when the camera has a file for that frame.
    pub fn has_frame(&self, camera: usize, frame: usize) -> bool {
        self.frame_path(camera, frame).is_some()
    }

    /// Number of frames camera `camera` has on disk.
    pub fn frames_present(&self, camera: usize) -> usize {
        self.frames.get(camera).map_or(0, BTreeMap::len)
    }

    /// The frame indices camera `camera` has on disk, ascending.
    pub fn frame_indices(&self, camera: usize) -> impl DoubleEndedIterator<Item = usize> + '_ {
        self.frames
            .get(camera)
            .into_iter()
            .flat_map(|f| f.keys().copied())
    }

    /// Frames camera `camera` lost, on disk and (with timestamps) by the
    /// driver; see [`DropCounts`] for what counts as missing.
    pub fn dropped(&self, camera: usize) -> DropCounts {
        let present = self.frames_present(camera);
        let missing_files = match &self.timestamps {
            None => self.frame_count - present,
            Some(t) => {
                let last_file = self.frame_indices(camera).next_back();
                let last_listed = t
                    .camera(camera)
                    .iter()
                    .rev()
                    .map(|s| s.frame)
                    .find(|&f| f < self.frame_count);
                last_file
                    .max(last_listed)
                    .map_or(0, |last| last + 1 - present)
            }
        };
        DropCounts {
            missing_files,
            sequence_gaps: self
                .timestamps
                .as_ref()
                .map_or(0, |t| t.sequence_gaps(camera)),
        }
    }

    /// The clean plate file of camera `camera`, when present.
    pub fn background_path(&self, camera: usize) -> Option<&Path> {
        self.backgrounds.get(camera)?.as_deref()
    }

    /// `timestamps.csv`, when present.
    pub fn timestamps(&self) -> Option<&Timestamps> {
        self.timestamps.as_ref()
    }

    /// True when frame `frame` lies in the manifest's `empty_frames`.
    pub fn is_empty_frame(&self, frame: usize) -> bool {
        self.manifest.is_empty_frame(frame)
    }

    /// Decode camera `camera`'s frame `frame` (8-bit RGB); `Ok(None)` when
    /// it was dropped. Errors name camera and file: undecodable image, or a
    /// size that is not the camera's.
    pub fn load_frame(
        &self,
        camera: usize,
        frame: usize,
    ) -> Result<Option<RgbImage>, SessionError> {
        self.check_camera(camera)?;
        if frame >= self.frame_count {
            return Err(SessionError::FrameOutOfRange {
                camera: self.camera_name(camera).to_string(),
                frame,
                frames: self.frame_count,
            });
        }
        match self.frame_path(camera, frame) {
            Some(path) => self.decode(camera, path).map(Some),
            None => Ok(None),
        }
    }

    /// Decode camera `camera`'s clean plate; `Ok(None)` when absent.
    pub fn load_background(&self, camera: usize) -> Result<Option<RgbImage>, SessionError> {
        self.check_camera(camera)?;
        match self.background_path(camera) {
            Some(path) => self.decode(camera, path).map(Some),
            None => Ok(None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_file_names_are_six_digit_indices() {
        assert_eq!(frame_index("000042.png"), Some(42));
        assert_eq!(frame_index("000042.JPG"), Some(42));
        assert_eq!(frame_index("1234567.jpeg"), Some(1234567));
        assert_eq!(frame_index("42.png"), None);
        assert_eq!(frame_index("0000042.png"), None);
        assert_eq!(frame_index("000042.png.tmp"), None);
        assert_eq!(frame_index("000042.bmp"), None);
        assert_eq!(frame_index("thumbs.db"), None);
    }
}
