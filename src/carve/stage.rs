//! The carving stage: [`Carver`] with its [`CarveConfig`], the per-frame
//! [`Carving`] and the [`CarveError`]s (thesis 4.2, DESIGN.md stages 2-3).

use super::bounds::Bounds;
use super::footprint::{LensBound, MAX_PIXELS};
use super::lattice::Lattice;
use super::sat::SummedArea;
use super::{Occupancy, bounds, hierarchy, per_voxel};
use crate::geometry::{Aabb, Camera};
use crate::segment::{Masks, Silhouette};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// [`CarveConfig::pixel_margin`] must stay below this, pixels (at half a
/// pixel every neighbour of a foreground pixel would count).
pub const MAX_PIXEL_MARGIN: f64 = 0.5;
/// Default [`CarveConfig::pixel_margin`], pixels.
pub const DEFAULT_PIXEL_MARGIN: f64 = 0.25;
/// Largest allowed [`CarveConfig::resolution`].
pub const MAX_RESOLUTION: usize = 512;
/// A fixed [`Carving::inconsistent_cameras`] threshold: 5% of the voxels
/// the other cameras keep (the first default; it flags good cameras of
/// small rigs, so the default is now [`inconsistency_threshold`]).
pub const DEFAULT_INCONSISTENCY: f64 = 0.05;
/// Floor of [`inconsistency_threshold`]: a camera rejecting at most 2% of
/// the voxels all others keep is never flagged.
pub const MIN_INCONSISTENCY: f64 = 0.02;
/// [`inconsistency_threshold`]'s factor over the rig's median rejected
/// fraction.
pub const INCONSISTENCY_FACTOR: f64 = 3.0;

/// The default threshold on [`CameraConsistency::rejected_fraction`] above
/// which a camera is called inconsistent, from the fractions of all the
/// rig's cameras: `max(MIN_INCONSISTENCY, INCONSISTENCY_FACTOR * median)`.
///
/// Every good camera carves some voxels the others keep (its silhouette's
/// pixel rounding, occlusion-free views of concavities), and how many
/// grows as the rig shrinks: with fewer cameras the hull of the others is
/// fatter, so each camera alone carves more of it (measured on the
/// synthetic quadruped at 320x240: ~1% per good camera with 12-20
/// cameras, up to ~6% with 6). A fixed 5% flags good cameras of a 6-camera
/// rig; relative to the median, the rig's own good cameras set the scale
/// and a miscalibrated one (a 2-3 degree turn rejects 5-30%) stands out on
/// 6 and on 20 cameras alike. The median assumes most cameras are good
/// (fewer than half flagged). 0 for no fractions.
pub fn inconsistency_threshold(fractions: impl IntoIterator<Item = f64>) -> f64 {
    let mut f: Vec<f64> = fractions.into_iter().filter(|v| v.is_finite()).collect();
    if f.is_empty() {
        return MIN_INCONSISTENCY;
    }
    f.sort_by(f64::total_cmp);
    let n = f.len();
    let median = if n % 2 == 1 {
        f[n / 2]
    } else {
        0.5 * (f[n / 2 - 1] + f[n / 2])
    };
    MIN_INCONSISTENCY.max(INCONSISTENCY_FACTOR * median)
}

/// Configuration of the carving stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CarveConfig {
    /// Voxels along the longest side of the first non-empty frame's
    /// bounding volume, which fixes the session's voxel (default 128, the
    /// thesis' choice; 1 to 512). Ignored when `voxel` is given.
    pub resolution: usize,
    /// Explicit voxel edge, session units (default none: from
    /// `resolution`).
    pub voxel: Option<f64>,
    /// How many seeing cameras may put a voxel on background and still not
    /// carve it (default 0: every camera that sees it must agree).
    pub tolerate: usize,
    /// Cameras (session order) left out of carving, e.g. those
    /// [`Carving::inconsistent_cameras`] flagged (default none).
    pub exclude: Vec<usize>,
    /// Sub-pixel margin of the foreground test, pixels, in `[0, 0.5)`
    /// (default [`DEFAULT_PIXEL_MARGIN`], 0.25): a voxel centre is on a
    /// camera's foreground when it projects within this margin of a
    /// foreground pixel's square ([`PixelHit`]). 0 is the plain test (the
    /// pixel the centre falls in). Silhouettes sample pixel centres, so each
    /// camera's outline is uncertain by a pixel; with the plain test the
    /// hull of twenty cameras keeps only what the most pessimistic one
    /// keeps, and limbs 1-2 pixels wide (the tarantula at 640x480) lose
    /// half their volume. Measured with exact masks, 20 cameras at 640x480
    /// (`examples/volume_accuracy.rs`): volume IoU of the tarantula 0.52 at
    /// 0, 0.73 at 0.25, 0.48 at 0.5 (too fat); quadruped 0.957 / 0.950 /
    /// 0.914; true voxels carved away 2% / 0.3% / 0%.
    ///
    /// [`PixelHit`]: super::footprint::PixelHit
    pub pixel_margin: f64,
}

impl Default for CarveConfig {
    fn default() -> Self {
        Self {
            resolution: 128,
            voxel: None,
            tolerate: 0,
            exclude: Vec::new(),
            pixel_margin: DEFAULT_PIXEL_MARGIN,
        }
    }
}

/// How often one camera alone disagrees with the others.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraConsistency {
    /// Camera index, session order.
    pub camera: usize,
    /// Of the voxels every other camera keeps, the fraction this camera
    /// carves away (0 to 1; 0 when the others keep nothing).
    pub rejected_fraction: f64,
}

/// The carving of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Carving {
    /// Session frame index.
    pub frame: usize,
    /// Nominal time of the frame set, ns.
    pub timestamp_ns: u64,
    /// The visual hull on the lattice sub-block covering `bounds` (empty,
    /// dims `[0, 0, 0]`, when nothing is carved).
    pub occupancy: Occupancy,
    /// The bounding volume (world, session units): the bounds of the
    /// intersection of the cameras' 2D-bbox frusta with the capture volume
    /// (each bbox grown by a pixel, the outline's uncertainty); or, with
    /// `tolerate` > 0 or cameras that see only part of the volume, the
    /// face search's box plus one voxel, clipped to the capture volume.
    /// [`Aabb::empty`] for an empty frame.
    pub bounds: Aabb,
    /// Per camera used (not excluded, with a silhouette), its agreement.
    pub consistency: Vec<CameraConsistency>,
}

impl Carving {
    /// The default inconsistency threshold of this frame's cameras
    /// ([`inconsistency_threshold`] of their rejected fractions).
    pub fn inconsistency_threshold(&self) -> f64 {
        inconsistency_threshold(self.consistency.iter().map(|c| c.rejected_fraction))
    }

    /// The cameras whose `rejected_fraction` exceeds `threshold` (e.g.
    /// [`Carving::inconsistency_threshold`]), worst first: candidates for
    /// [`CarveConfig::exclude`].
    pub fn inconsistent_cameras(&self, threshold: f64) -> Vec<usize> {
        let mut bad: Vec<_> = self
            .consistency
            .iter()
            .filter(|c| c.rejected_fraction > threshold)
            .collect();
        bad.sort_by(|a, b| b.rejected_fraction.total_cmp(&a.rejected_fraction));
        bad.iter().map(|c| c.camera).collect()
    }
}

/// Why a frame cannot be carved or a carver built.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CarveError {
    /// A configuration value is out of range.
    #[error("carve configuration: `{field}` {problem}")]
    Config {
        /// The [`CarveConfig`] field (or `volume`, `cameras`).
        field: &'static str,
        /// What is wrong with it.
        problem: String,
    },
    /// The masks do not have one entry per camera.
    #[error("frame {frame}: {silhouettes} silhouettes for {cameras} cameras")]
    SilhouetteCount {
        /// Session frame index.
        frame: usize,
        /// Entries in the masks.
        silhouettes: usize,
        /// Cameras of the carver.
        cameras: usize,
    },
    /// Fewer than two usable cameras: no hull can be carved.
    #[error(
        "frame {frame}: only {usable} usable camera(s) (silhouette present, not excluded); carving needs at least 2"
    )]
    TooFewCameras {
        /// Session frame index.
        frame: usize,
        /// Cameras with a silhouette and not excluded.
        usable: usize,
    },
    /// A silhouette does not match its camera.
    #[error("frame {frame}, camera {camera} ({name}): {problem}")]
    BadSilhouette {
        /// Session frame index.
        frame: usize,
        /// Camera index.
        camera: usize,
        /// Camera name.
        name: String,
        /// What is wrong.
        problem: String,
    },
}

/// One camera taking part in a frame's carving.
pub(crate) struct Usable<'a> {
    /// Camera index, session order.
    pub index: usize,
    pub camera: &'a Camera,
    pub bound: &'a LensBound,
    pub silhouette: &'a Silhouette,
    /// The foreground rule's pixel margin ([`CarveConfig::pixel_margin`]).
    pub margin: f64,
}

/// Voxel tallies for the consistency report.
#[derive(Debug, Clone, Default)]
pub(crate) struct Tally {
    /// Voxels no camera rejects.
    pub kept: u64,
    /// Per camera index, voxels that camera alone rejects.
    pub alone: Vec<u64>,
}

impl Tally {
    pub fn new(cameras: usize) -> Self {
        Self {
            kept: 0,
            alone: vec![0; cameras],
        }
    }

    pub fn merge(&mut self, other: &Tally) {
        self.kept += other.kept;
        for (a, b) in self.alone.iter_mut().zip(&other.alone) {
            *a += b;
        }
    }

    /// Count `n` voxels with `rejections` rejections, the first by
    /// `first`.
    #[inline]
    pub fn add(&mut self, n: u64, rejections: usize, first: usize) {
        match rejections {
            0 => self.kept += n,
            1 => self.alone[first] += n,
            _ => {}
        }
    }
}

/// The silhouette-carving stage (thesis 4.2): bounding volume, then the
/// visual hull on the session lattice. Keeps the lattice (fixed by the
/// first non-empty frame) and its lookup tables between frames.
#[derive(Debug)]
pub struct Carver {
    config: CarveConfig,
    cameras: Vec<Camera>,
    bounds: Vec<LensBound>,
    volume: Aabb,
    lattice: Option<Lattice>,
}

/// Which carving path to run.
#[derive(Clone, Copy)]
enum Method {
    Hierarchical,
    PerVoxel,
}

impl Carver {
    /// A carver for `cameras` (session order) over the capture volume
    /// `volume` (world, session units). Checks the configuration.
    pub fn new(
        config: CarveConfig,
        cameras: Vec<Camera>,
        volume: Aabb,
    ) -> Result<Self, CarveError> {
        let invalid = |field, problem: String| Err(CarveError::Config { field, problem });
        if !(1..=MAX_RESOLUTION).contains(&config.resolution) {
            return invalid(
                "resolution",
                format!("{} must be 1 to {MAX_RESOLUTION}", config.resolution),
            );
        }
        if let Some(&bad) = config.exclude.iter().find(|&&c| c >= cameras.len()) {
            return invalid(
                "exclude",
                format!("camera {bad} does not exist ({} cameras)", cameras.len()),
            );
        }
        if !(0.0..MAX_PIXEL_MARGIN).contains(&config.pixel_margin) {
            return invalid(
                "pixel_margin",
                format!(
                    "{} pixels must be at least 0 and below {MAX_PIXEL_MARGIN}",
                    config.pixel_margin
                ),
            );
        }
        if let Some(c) = cameras
            .iter()
            .find(|c| c.width as u64 * c.height as u64 > MAX_PIXELS)
        {
            return invalid(
                "cameras",
                format!(
                    "camera {} has {}x{} pixels, more than the {MAX_PIXELS} carving can index",
                    c.name, c.width, c.height
                ),
            );
        }
        if volume.is_empty() || volume.min.iter().chain(&volume.max).any(|v| !v.is_finite()) {
            return invalid("volume", format!("{volume:?} is empty or not finite"));
        }
        let lattice = match config.voxel {
            Some(v) => Some(Lattice::new(
                &volume,
                v,
                cameras.len(),
                config.pixel_margin,
            )?),
            None => None,
        };
        let bounds = cameras.iter().map(LensBound::new).collect();
        Ok(Self {
            config,
            cameras,
            bounds,
            volume,
            lattice,
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &CarveConfig {
        &self.config
    }

    /// Leave `cameras` out of every later carving (replaces the previous
    /// list; indices in session order).
    pub fn set_exclude(&mut self, cameras: Vec<usize>) -> Result<(), CarveError> {
        if let Some(&bad) = cameras.iter().find(|&&c| c >= self.cameras.len()) {
            return Err(CarveError::Config {
                field: "exclude",
                problem: format!(
                    "camera {bad} does not exist ({} cameras)",
                    self.cameras.len()
                ),
            });
        }
        self.config.exclude = cameras;
        Ok(())
    }

    /// The session lattice, once fixed (by `voxel` or the first non-empty
    /// frame).
    pub fn lattice(&self) -> Option<&Lattice> {
        self.lattice.as_ref()
    }

    /// The frame's bounding volume alone (world, session units; before
    /// the one-voxel margin of the face search): `None` when nothing can
    /// survive carving. Checks the masks like [`Carver::process`].
    pub fn bounding_volume(&self, masks: &Masks) -> Result<Option<Aabb>, CarveError> {
        let usable = self.usable(masks)?;
        Ok(
            match bounds::bounding_volume(&usable, &self.volume, self.config.tolerate) {
                Bounds::Empty => None,
                Bounds::Frusta(b) | Bounds::Search(b) => Some(b),
            },
        )
    }

    /// The bounding volume by the face search alone (the method before the
    /// frusta; world, session units, before its one-voxel margin): `None`
    /// when nothing can survive. For comparisons (tests, benches).
    pub fn bounding_volume_by_search(&self, masks: &Masks) -> Result<Option<Aabb>, CarveError> {
        let usable = self.usable(masks)?;
        Ok(
            match bounds::search_bounds(&usable, &self.volume, self.config.tolerate) {
                Bounds::Empty => None,
                Bounds::Frusta(b) | Bounds::Search(b) => Some(b),
            },
        )
    }

    fn usable<'a>(&'a self, masks: &'a Masks) -> Result<Vec<Usable<'a>>, CarveError> {
        usable(
            &self.cameras,
            &self.bounds,
            &self.config.exclude,
            self.config.pixel_margin,
            masks,
        )
    }

    /// Carve one frame hierarchically (octree against summed-area tables).
    pub fn process(&mut self, masks: &Masks) -> Result<Carving, CarveError> {
        self.run(masks, Method::Hierarchical)
    }

    /// Carve one frame the straightforward way: every voxel centre of the
    /// bounding volume projected into every camera. Same result as
    /// [`Carver::process`], exactly; the reference for tests and benches.
    pub fn process_per_voxel(&mut self, masks: &Masks) -> Result<Carving, CarveError> {
        self.run(masks, Method::PerVoxel)
    }

    fn run(&mut self, masks: &Masks, method: Method) -> Result<Carving, CarveError> {
        let usable = usable(
            &self.cameras,
            &self.bounds,
            &self.config.exclude,
            self.config.pixel_margin,
            masks,
        )?;
        carve_frame(
            &self.config,
            &self.cameras,
            &usable,
            &self.volume,
            &mut self.lattice,
            masks,
            method,
        )
    }
}

/// The cameras of `masks` that take part in carving, after checking every
/// silhouette against its camera.
fn usable<'a>(
    cameras: &'a [Camera],
    bounds: &'a [LensBound],
    exclude: &[usize],
    margin: f64,
    masks: &'a Masks,
) -> Result<Vec<Usable<'a>>, CarveError> {
    let frame = masks.frame;
    if masks.silhouettes.len() != cameras.len() {
        return Err(CarveError::SilhouetteCount {
            frame,
            silhouettes: masks.silhouettes.len(),
            cameras: cameras.len(),
        });
    }
    let mut usable = Vec::new();
    for (index, (sil, camera)) in masks.silhouettes.iter().zip(cameras).enumerate() {
        let Some(silhouette) = sil else { continue };
        let bad = |problem: String| CarveError::BadSilhouette {
            frame,
            camera: index,
            name: camera.name.clone(),
            problem,
        };
        if (silhouette.width, silhouette.height) != (camera.width, camera.height) {
            return Err(bad(format!(
                "silhouette is {}x{}, the camera {}x{}",
                silhouette.width, silhouette.height, camera.width, camera.height
            )));
        }
        if silhouette.data.len() != camera.width as usize * camera.height as usize {
            return Err(bad(format!(
                "silhouette has {} bytes, expected {}",
                silhouette.data.len(),
                camera.width as usize * camera.height as usize
            )));
        }
        if let Some(b) = silhouette.bbox
            && (b.x0 > b.x1 || b.y0 > b.y1 || b.x1 >= camera.width || b.y1 >= camera.height)
        {
            return Err(bad(format!("bbox {b:?} is inverted or leaves the image")));
        }
        if exclude.contains(&index) {
            continue;
        }
        usable.push(Usable {
            index,
            camera,
            bound: &bounds[index],
            silhouette,
            margin,
        });
    }
    if usable.len() < 2 {
        return Err(CarveError::TooFewCameras {
            frame,
            usable: usable.len(),
        });
    }
    Ok(usable)
}

/// Bounding volume, lattice (fixed here on the first non-empty frame) and
/// carving of one frame.
fn carve_frame(
    config: &CarveConfig,
    cameras: &[Camera],
    usable: &[Usable<'_>],
    volume: &Aabb,
    slot: &mut Option<Lattice>,
    masks: &Masks,
    method: Method,
) -> Result<Carving, CarveError> {
    let tolerate = config.tolerate;
    let found = bounds::bounding_volume(usable, volume, tolerate);
    let empty = |consistency| Carving {
        frame: masks.frame,
        timestamp_ns: masks.timestamp_ns,
        occupancy: Occupancy {
            origin: crate::geometry::Point3::from(volume.min),
            voxel: slot.as_ref().map_or(0.0, |l| l.voxel()),
            dims: [0, 0, 0],
            data: Vec::new(),
        },
        bounds: Aabb::empty(),
        consistency,
    };
    let (Bounds::Frusta(tight) | Bounds::Search(tight)) = found else {
        let consistency = usable
            .iter()
            .map(|u| CameraConsistency {
                camera: u.index,
                rejected_fraction: 0.0,
            })
            .collect();
        tracing::debug!(
            frame = masks.frame,
            "empty bounding volume: nothing to carve"
        );
        return Ok(empty(consistency));
    };
    if slot.is_none() {
        let s = tight.size();
        let longest = s[0].max(s[1]).max(s[2]).max(f64::MIN_POSITIVE);
        let voxel = longest / config.resolution as f64;
        tracing::info!(
            frame = masks.frame,
            voxel,
            "session lattice fixed by the first non-empty frame"
        );
        *slot = Some(Lattice::new(
            volume,
            voxel,
            cameras.len(),
            config.pixel_margin,
        )?);
    }
    let lattice = slot.as_ref().expect("lattice fixed above");
    let voxel = lattice.voxel();
    // The frusta contain the subject's outline; the face search only the
    // centres carving keeps, so a voxel more holds the outline too.
    let bounds = match found {
        Bounds::Search(_) => clip(&tight.inflated(voxel), volume),
        _ => tight,
    };
    let range = lattice.range_of(&bounds);
    let mut tally = Tally::new(cameras.len());
    let data = match method {
        Method::Hierarchical => {
            let sats: Vec<SummedArea> = usable
                .par_iter()
                .map(|u| SummedArea::new(u.silhouette))
                .collect();
            hierarchy::carve(
                lattice, cameras, usable, &sats, &range, tolerate, &mut tally,
            )
        }
        Method::PerVoxel => per_voxel::carve(lattice, usable, &range, tolerate, &mut tally),
    };
    let occupancy = Occupancy {
        origin: lattice.corner(range.lo),
        voxel,
        dims: range.dims(),
        data,
    };
    let consistency = consistency(usable, &tally);
    Ok(Carving {
        frame: masks.frame,
        timestamp_ns: masks.timestamp_ns,
        occupancy,
        bounds,
        consistency,
    })
}

/// `b` clipped to `volume`.
fn clip(b: &Aabb, volume: &Aabb) -> Aabb {
    Aabb::new(
        [0, 1, 2].map(|a| b.min[a].max(volume.min[a])),
        [0, 1, 2].map(|a| b.max[a].min(volume.max[a])),
    )
}

fn consistency(usable: &[Usable<'_>], tally: &Tally) -> Vec<CameraConsistency> {
    usable
        .iter()
        .map(|u| {
            let alone = tally.alone[u.index];
            let total = tally.kept + alone;
            CameraConsistency {
                camera: u.index,
                rejected_fraction: if total == 0 {
                    0.0
                } else {
                    alone as f64 / total as f64
                },
            }
        })
        .collect()
}
