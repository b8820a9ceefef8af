//! The per-frame stages as one unit: a [`FrameWorker`] owns the stages of a
//! session (segmentation -> carving -> surface -> skeleton, DESIGN.md 1-5)
//! and turns one [`FrameSet`] into its outcome, timing each stage. The live
//! service runs several frame sets through it at once from a pool of
//! threads; it does no I/O and owns no threads (rayon inside the stages).
//!
//! The carver keeps the session lattice and its lookup tables, so carving
//! is serialized behind a mutex (it parallelizes inside, as offline);
//! segmentation, surface and skeleton of different frame sets overlap.
//!
//! Live, the skeleton may run on a coarser mesh than the carve's
//! ([`FrameWorker::with_skeleton_coarsening`]): the occupancy is reduced by
//! an integer factor (majority vote of each block, [`coarsen`]) and
//! surfaced again, so the per-frame skeleton (thesis 3.2), whose cost
//! grows with the mesh's triangles, keeps up with the cameras; the page's
//! mesh and the recording keep the carve's full resolution, and `vocap
//! process` never coarsens.

use crate::carve::{CarveError, Carver, Occupancy};
use crate::geometry::{Aabb, Camera, Mesh};
use crate::pipeline::ProcessOptions;
use crate::segment::{Background, Masks, SegmentError, Segmenter};
use crate::skeleton::{Skeleton, SkeletonError, Skeletonizer};
use crate::source::FrameSet;
use crate::surface::{SurfaceError, Surfacer};
use std::sync::{Arc, Mutex};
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
    /// Skeleton (0 when the stage is not run), including the coarser
    /// surface it runs on when the worker coarsens.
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
    /// Triangles of the mesh the skeleton ran on (the surface's own count,
    /// or the coarser surface's when the worker coarsens); 0 when the
    /// skeleton stage did not run.
    pub skeleton_triangles: usize,
    /// |E_t|, the limb tips of the frame's skeleton (thesis 3.2), when the
    /// skeleton stage runs.
    pub tips: Option<usize>,
    /// Time per stage.
    pub times: WorkerTimes,
}

/// The intermediate results of one frame set, for whoever shows or
/// integrates them (the live page, the online Spine): moved out of the
/// stages, not copied, and shared (`Arc`) so a tap that keeps them (the
/// live page's preview) keeps a reference, never a copy.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameProducts {
    /// The silhouettes (thesis 4.2), camera order.
    pub masks: Arc<Masks>,
    /// The surface mesh, world coordinates, session units.
    pub mesh: Arc<Mesh>,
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
    /// The skeleton's occupancy is the carve's reduced by this factor.
    skeleton_coarsening: usize,
}

/// The occupancy `occ` reduced by the integer `factor` along each axis:
/// a coarse voxel (edge `factor` times the fine one, same origin) is
/// occupied when at least half of the fine voxels of its block that lie in
/// the grid are. A majority, not any: thin gaps between limbs stay open
/// and a coarse limb is not fatter than the fine one. `factor` 0 or 1
/// gives a copy.
pub fn coarsen(occ: &Occupancy, factor: usize) -> Occupancy {
    let f = factor.max(1);
    let dims = occ.dims.map(|d| d.div_ceil(f));
    let mut counts = vec![0u32; dims[0] * dims[1] * dims[2]];
    let [nx, ny, nz] = occ.dims;
    for k in 0..nz {
        let ck = k / f;
        for j in 0..ny {
            let cj = j / f;
            let row = &occ.data[(k * ny + j) * nx..(k * ny + j + 1) * nx];
            let base = (ck * dims[1] + cj) * dims[0];
            for (i, &v) in row.iter().enumerate() {
                counts[base + i / f] += (v != 0) as u32;
            }
        }
    }
    // Fine voxels of a block inside the grid (fewer at the far faces).
    let span = |c: usize, d: usize| (d - c * f).min(f) as u32;
    let mut data = vec![0u8; counts.len()];
    for ck in 0..dims[2] {
        let sz = span(ck, nz);
        for cj in 0..dims[1] {
            let syz = sz * span(cj, ny);
            for ci in 0..dims[0] {
                let idx = (ck * dims[1] + cj) * dims[0] + ci;
                let inside = syz * span(ci, nx);
                data[idx] = (counts[idx] > 0 && 2 * counts[idx] >= inside) as u8;
            }
        }
    }
    Occupancy {
        origin: occ.origin,
        voxel: occ.voxel * f as f64,
        dims,
        data,
    }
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
            skeleton_coarsening: 1,
        })
    }

    /// Run the skeleton on the carve's occupancy reduced by `factor`
    /// ([`coarsen`]), surfaced again with the same surface settings: about
    /// `factor`^2 times fewer triangles. 1 (or 0): the carve's own surface,
    /// as offline. The live setting (`vocap capture --skeleton-coarsen`).
    pub fn with_skeleton_coarsening(mut self, factor: usize) -> Self {
        self.skeleton_coarsening = factor.max(1);
        self
    }

    /// The factor the skeleton's occupancy is reduced by (1: none).
    pub fn skeleton_coarsening(&self) -> usize {
        self.skeleton_coarsening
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
        let (skeleton, skeleton_triangles) = match &self.skeletonizer {
            Some(s) if !surface.mesh.triangles.is_empty() => {
                let coarse;
                let mesh = if self.skeleton_coarsening > 1 {
                    coarse = self
                        .surfacer
                        .process(&coarsen(&carving.occupancy, self.skeleton_coarsening))
                        .map_err(|source| WorkerError::Surface { frame, source })?
                        .mesh;
                    &coarse
                } else {
                    &surface.mesh
                };
                if mesh.triangles.is_empty() {
                    // Nothing left at the coarse grid (a subject a few
                    // voxels across): no skeleton for this frame.
                    (None, 0)
                } else {
                    let skeleton = s
                        .process(mesh, frame)
                        .map_err(|source| WorkerError::Skeleton { frame, source })?
                        .skeleton;
                    (Some(skeleton), mesh.triangles.len())
                }
            }
            _ => (None, 0),
        };
        let skeleton_s = t.elapsed().as_secs_f64();
        let outcome = FrameOutcome {
            frame,
            cameras: set.present(),
            voxels: carving.occupancy.count(),
            triangles: surface.mesh.triangles.len(),
            skeleton_triangles,
            tips: skeleton.as_ref().map(|s| s.tips.len()),
            times: WorkerTimes {
                segment_s,
                carve_s,
                surface_s,
                skeleton_s,
            },
        };
        let products = FrameProducts {
            masks: Arc::new(masks),
            mesh: Arc::new(surface.mesh),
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

    fn block(dims: [usize; 3], fill: impl Fn(usize, usize, usize) -> bool) -> Occupancy {
        let mut data = vec![0u8; dims[0] * dims[1] * dims[2]];
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    data[(k * dims[1] + j) * dims[0] + i] = fill(i, j, k) as u8;
                }
            }
        }
        Occupancy {
            origin: crate::geometry::Point3::new(1.0, 2.0, 3.0),
            voxel: 0.01,
            dims,
            data,
        }
    }

    #[test]
    fn coarsening_keeps_a_majority_of_each_block_and_the_grid_s_frame() {
        // A 9x8x8 grid: a solid 6x6x6 cube at the corner, a one-voxel-thin
        // wall at x = 8 (the partial last block along x is 1 voxel wide).
        let occ = block([9, 8, 8], |i, j, k| (i < 6 && j < 6 && k < 6) || i == 8);
        let c = coarsen(&occ, 2);
        assert_eq!(c.dims, [5, 4, 4], "ceil of each axis / 2");
        assert_eq!(c.voxel, 0.02, "voxels twice as large");
        assert_eq!(c.origin, occ.origin, "same minimum corner");
        assert!(c.get(0, 0, 0) && c.get(2, 2, 2), "the cube's blocks stay");
        assert!(!c.get(3, 3, 3), "empty blocks stay empty");
        assert!(
            c.get(4, 0, 0),
            "the partial block is judged on its own voxels"
        );
        // A block with 3 of 8 fine voxels is no majority.
        let sparse = block([2, 2, 2], |i, j, k| i + j + k == 1);
        assert!(!coarsen(&sparse, 2).get(0, 0, 0), "3 of 8: empty");
        let half = block([2, 2, 2], |_, _, k| k == 0);
        assert!(coarsen(&half, 2).get(0, 0, 0), "4 of 8: occupied");
        assert_eq!(coarsen(&occ, 1), occ, "factor 1 is a copy");
    }

    #[test]
    fn a_coarsened_skeleton_runs_on_fewer_triangles_and_finds_the_starfish_arms() {
        let stage = StageConfig {
            cameras: 8,
            width: 320,
            height: 240,
            ..StageConfig::default()
        };
        let cameras = stage_cameras(&stage).unwrap();
        let renderer = Arc::new(Renderer::new(cameras.clone(), stage.seed));
        let backgrounds: Vec<Background> = (0..cameras.len())
            .map(|c| Background::from_plate(cameras[c].name.clone(), renderer.clean_plate(c, 0)))
            .collect();
        let mut options = ProcessOptions::default();
        options.carve.resolution = 96;
        let skeleton = || Some(Skeletonizer::new(Default::default()).unwrap());
        let full = FrameWorker::new(
            &options,
            cameras.clone(),
            backgrounds.clone(),
            stage.volume,
            skeleton(),
        )
        .unwrap();
        let coarse = FrameWorker::new(&options, cameras, backgrounds, stage.volume, skeleton())
            .unwrap()
            .with_skeleton_coarsening(2);
        assert_eq!(coarse.skeleton_coarsening(), 2);
        let creature = Creature::new(CreatureKind::Starfish, 1.0).unwrap();
        let mut source = SyntheticSource::new(creature, renderer, 30.0, 1);
        let set = source.next_frame_set().unwrap().unwrap();
        let a = full.process(&set).unwrap();
        let (b, products) = coarse.process_keeping(&set).unwrap();
        assert_eq!(
            a.skeleton_triangles, a.triangles,
            "full: the carve's surface"
        );
        assert_eq!(b.triangles, a.triangles, "the page's mesh is not coarsened");
        assert_eq!(products.mesh.triangles.len(), a.triangles);
        assert!(
            b.skeleton_triangles * 3 < a.triangles,
            "about a quarter of the triangles: {} of {}",
            b.skeleton_triangles,
            a.triangles
        );
        assert_eq!(a.tips, Some(5), "five arms at full resolution");
        assert_eq!(b.tips, Some(5), "and on the coarse mesh");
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
