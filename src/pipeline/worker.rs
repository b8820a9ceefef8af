//! The per-frame stages as one unit: a [`FrameWorker`] owns the stages of a
//! session (segmentation -> carving -> surface -> skeleton, DESIGN.md 1-5)
//! and turns one [`FrameSet`] into its outcome, timing each stage. The live
//! service runs several frame sets through it at once from a pool of
//! threads; it does no I/O and owns no threads (rayon inside the stages).
//!
//! The carver keeps the session lattice and its lookup tables, so carving
//! is serialized behind a mutex (it parallelizes inside, as offline);
//! segmentation, surface and skeleton of different frame sets overlap.

use crate::carve::{CarveError, Carver};
use crate::geometry::{Aabb, Camera, Mesh};
use crate::pipeline::ProcessOptions;
use crate::segment::{Background, Masks, SegmentError, Segmenter};
use crate::skeleton::{Skeleton, SkeletonError, Skeletonizer};
use crate::source::FrameSet;
use crate::surface::{SurfaceError, Surfacer};
use std::sync::Mutex;
use std::time::Instant;

/// Why a frame set could not be processed (or a worker built), naming the
/// frame.
#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    /// Segmentation failed.
    #[error("frame set {frame}: {source}")]
    Segment {
        /// Frame set index.
        frame: usize,
        /// The stage's error.
        source: SegmentError,
    },
    /// Carving failed (or the carver could not be built: frame 0).
    #[error("frame set {frame}: {source}")]
    Carve {
        /// Frame set index.
        frame: usize,
        /// The stage's error.
        source: CarveError,
    },
    /// The surface failed (or could not be built: frame 0).
    #[error("frame set {frame}: {source}")]
    Surface {
        /// Frame set index.
        frame: usize,
        /// The stage's error.
        source: SurfaceError,
    },
    /// The skeleton failed.
    #[error("frame set {frame}: skeleton: {source}")]
    Skeleton {
        /// Frame set index.
        frame: usize,
        /// The stage's error.
        source: SkeletonError,
    },
    /// The backgrounds do not match the cameras.
    #[error("{backgrounds} backgrounds for {cameras} cameras")]
    Backgrounds {
        /// Backgrounds given.
        backgrounds: usize,
        /// Cameras.
        cameras: usize,
    },
}

/// Wall-clock time of each stage for one frame set, seconds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WorkerTimes {
    /// Segmentation.
    pub segment_s: f64,
    /// Carving (including the wait for the carver).
    pub carve_s: f64,
    /// Surface.
    pub surface_s: f64,
    /// Skeleton (0 when the stage is not run).
    pub skeleton_s: f64,
}

/// What one frame set gave.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameOutcome {
    /// Frame set index.
    pub frame: usize,
    /// Cameras that delivered a frame.
    pub cameras: usize,
    /// Occupied voxels of the visual hull.
    pub voxels: usize,
    /// Triangles of the surface.
    pub triangles: usize,
    /// |E_t|, the limb tips of the frame's skeleton (thesis 3.2), when the
    /// skeleton stage runs.
    pub tips: Option<usize>,
    /// Time per stage.
    pub times: WorkerTimes,
}

/// The intermediate results of one frame set, for whoever shows or
/// integrates them (the live page, the online Spine): moved out of the
/// stages, not copied.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameProducts {
    /// The silhouettes (thesis 4.2), camera order.
    pub masks: Masks,
    /// The surface mesh, world coordinates, session units.
    pub mesh: Mesh,
    /// The frame's skeleton S_t (thesis 3.2), when the skeleton stage ran
    /// on a non-empty surface.
    pub skeleton: Option<Skeleton>,
}

/// The stages of one session, ready for frame sets.
pub struct FrameWorker {
    segmenter: Segmenter,
    carver: Mutex<Carver>,
    surfacer: Surfacer,
    skeletonizer: Option<Skeletonizer>,
}

impl FrameWorker {
    /// Build the stages from `options` (segment, carve and surface
    /// settings) for `cameras` (session order), their `backgrounds` and the
    /// capture `volume` (world, session units). `skeletonizer`: the
    /// skeleton stage, or `None` to stop at the surface.
    pub fn new(
        options: &ProcessOptions,
        cameras: Vec<Camera>,
        backgrounds: Vec<Background>,
        volume: Aabb,
        skeletonizer: Option<Skeletonizer>,
    ) -> Result<Self, WorkerError> {
        if backgrounds.len() != cameras.len() {
            return Err(WorkerError::Backgrounds {
                backgrounds: backgrounds.len(),
                cameras: cameras.len(),
            });
        }
        let carver = Carver::new(options.carve.clone(), cameras, volume)
            .map_err(|source| WorkerError::Carve { frame: 0, source })?;
        let surfacer = Surfacer::new(options.surface)
            .map_err(|source| WorkerError::Surface { frame: 0, source })?;
        Ok(Self {
            segmenter: Segmenter::new(options.segment.clone(), backgrounds),
            carver: Mutex::new(carver),
            surfacer,
            skeletonizer,
        })
    }

    /// Whether the skeleton stage runs.
    pub fn has_skeleton(&self) -> bool {
        self.skeletonizer.is_some()
    }

    /// Run the stages on one frame set (callable from many threads).
    pub fn process(&self, set: &FrameSet) -> Result<FrameOutcome, WorkerError> {
        self.process_keeping(set).map(|(outcome, _)| outcome)
    }

    /// As [`FrameWorker::process`], also handing back the silhouettes, the
    /// mesh and the skeleton.
    pub fn process_keeping(
        &self,
        set: &FrameSet,
    ) -> Result<(FrameOutcome, FrameProducts), WorkerError> {
        let frame = set.index;
        let t = Instant::now();
        let masks = self
            .segmenter
            .process(set)
            .map_err(|source| WorkerError::Segment { frame, source })?;
        let segment_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let carving = {
            let mut carver = self.carver.lock().unwrap_or_else(|e| e.into_inner());
            carver.process(&masks)
        }
        .map_err(|source| WorkerError::Carve { frame, source })?;
        let carve_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let surface = self
            .surfacer
            .process(&carving.occupancy)
            .map_err(|source| WorkerError::Surface { frame, source })?;
        let surface_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let skeleton = match &self.skeletonizer {
            Some(s) if !surface.mesh.triangles.is_empty() => Some(
                s.process(&surface.mesh, frame)
                    .map_err(|source| WorkerError::Skeleton { frame, source })?
                    .skeleton,
            ),
            _ => None,
        };
        let skeleton_s = t.elapsed().as_secs_f64();
        let outcome = FrameOutcome {
            frame,
            cameras: set.present(),
            voxels: carving.occupancy.count(),
            triangles: surface.mesh.triangles.len(),
            tips: skeleton.as_ref().map(|s| s.tips.len()),
            times: WorkerTimes {
                segment_s,
                carve_s,
                surface_s,
                skeleton_s,
            },
        };
        let products = FrameProducts {
            masks,
            mesh: surface.mesh,
            skeleton,
        };
        Ok((outcome, products))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::FrameSource;
    use crate::source::synthetic::SyntheticSource;
    use crate::source::synthetic::creature::{Creature, CreatureKind};
    use crate::source::synthetic::render::Renderer;
    use crate::source::synthetic::stage::{StageConfig, stage_cameras};
    use std::sync::Arc;

    #[test]
    fn a_synthetic_frame_set_becomes_a_surface() {
        let stage = StageConfig {
            cameras: 4,
            width: 160,
            height: 120,
            ..StageConfig::default()
        };
        let cameras = stage_cameras(&stage).unwrap();
        let renderer = Arc::new(Renderer::new(cameras.clone(), stage.seed));
        let backgrounds = (0..cameras.len())
            .map(|c| Background::from_plate(cameras[c].name.clone(), renderer.clean_plate(c, 0)))
            .collect();
        let mut options = ProcessOptions::default();
        options.carve.resolution = 32;
        let worker = FrameWorker::new(&options, cameras, backgrounds, stage.volume, None).unwrap();
        let creature = Creature::new(CreatureKind::Starfish, 1.0).unwrap();
        let mut source = SyntheticSource::new(creature, renderer, 30.0, 1);
        let set = source.next_frame_set().unwrap().unwrap();
        let out = worker.process(&set).unwrap();
        assert_eq!(out.cameras, 4);
        assert!(out.voxels > 0, "the starfish is carved");
        assert!(out.triangles > 0, "and has a surface");
        assert_eq!(out.tips, None, "no skeleton stage given");
    }

    #[test]
    fn backgrounds_must_match_the_cameras() {
        let stage = StageConfig {
            cameras: 2,
            width: 32,
            height: 24,
            ..StageConfig::default()
        };
        let cameras = stage_cameras(&stage).unwrap();
        let err = FrameWorker::new(
            &ProcessOptions::default(),
            cameras,
            vec![],
            stage.volume,
            None,
        )
        .err()
        .unwrap();
        assert!(
            err.to_string().contains("0 backgrounds for 2 cameras"),
            "{err}"
        );
    }
}
