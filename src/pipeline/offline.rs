//! `vocap process`: a recorded (or synthetic) session through segmentation
//! -> carving -> surface -> skeleton, frame set by frame set, with
//! `skeletons/<i>.json`, meshes and `report.json` written to an output
//! directory (docs/FORMATS.md section 3).
//!
//! Frame sets are decoded in order and handled in batches: segmentation,
//! surfaces, skeletons and writing run in parallel across the frames of a batch
//! (rayon); carving runs frame by frame because the carver keeps the
//! session lattice and its lookup tables, and parallelizes inside.

use super::report::{
    ArticulatedSummary, CameraConsistencyReport, FrameReport, FrameSkeletonReport, ProcessReport,
    SkippedFrame, SpineSummary, StageTimes,
};
use super::skeleton_file::{skeleton_path, write_skeleton};
use crate::articulate::{ArticulateConfig, articulate, write_articulated_json};
use crate::carve::{CarveConfig, CarveError, Carver, inconsistency_threshold};
use crate::geometry::rig::estimate_capture_volume;
use crate::segment::{Background, SegmentConfig, SegmentError, Segmenter};
use crate::session::{Session, SessionError};
use crate::skeleton::{Skeleton, SkeletonConfig, SkeletonError, Skeletonizer};
use crate::source::replay::{ReplayOptions, ReplaySource};
use crate::source::{FrameSet, FrameSource, SourceError};
use crate::spine::{SpineConfig, build_spine, write_spine_json};
use crate::surface::ply::write_ply;
use crate::surface::{SurfaceConfig, SurfaceError, Surfacer};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `vocap process` does, with the stages' configurations.
#[derive(Debug, Clone, Default)]
pub struct ProcessOptions {
    /// Segmentation (threshold, blob filter, hole filling).
    pub segment: SegmentConfig,
    /// Carving (resolution or voxel, tolerance).
    pub carve: CarveConfig,
    /// Surface (prefilter, iso level).
    pub surface: SurfaceConfig,
    /// Skeleton (level sets per tip).
    pub skeleton: SkeletonConfig,
    /// The Spine over the whole sequence (samples per limb, tracking gates).
    pub spine: SpineConfig,
    /// The articulated skeleton fitted to the Spine (`articulated.json`).
    pub articulate: ArticulateConfig,
    /// Write `meshes/<i>.ply`.
    pub save_meshes: bool,
    /// Leave out cameras that the consistency report flags on the first
    /// frames (`--exclude-inconsistent`).
    pub exclude_inconsistent: bool,
    /// Only these frame indices (default all).
    pub frames: Option<std::ops::Range<usize>>,
}

/// Errors of offline processing, naming the file, camera or frame.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The session could not be read.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// A frame could not be read.
    #[error(transparent)]
    Source(#[from] SourceError),
    /// Segmentation failed.
    #[error(transparent)]
    Segment(#[from] SegmentError),
    /// Carving failed.
    #[error(transparent)]
    Carve(#[from] CarveError),
    /// The surface failed.
    #[error(transparent)]
    Surface(#[from] SurfaceError),
    /// The skeleton stage refused its configuration.
    #[error(transparent)]
    Skeleton(#[from] SkeletonError),
    /// A mesh file has no skeleton (`vocap skeleton`): it cannot be a
    /// surface.
    #[error("{}: {source}", path.display())]
    Mesh {
        /// The mesh file.
        path: PathBuf,
        /// Why it has no skeleton.
        source: SkeletonError,
    },
    /// A mesh file could not be read.
    #[error(transparent)]
    Ply(#[from] crate::surface::ply::PlyError),
    /// The session has no background: neither clean plates nor empty frames.
    #[error(
        "{}: camera {camera} has no background: add background/{camera}.png or list empty frames (session.empty_frames)",
        session.display()
    )]
    NoBackground {
        /// Session directory.
        session: PathBuf,
        /// Camera name.
        camera: String,
    },
    /// Options that cannot work with this session.
    #[error("{0}")]
    Options(String),
    /// No `[volume]` and the cameras do not look at a common region.
    #[error(
        "{}: session.toml has no [volume] and the cameras do not look at a common region; add [volume] min, max",
        session.display()
    )]
    NoVolume {
        /// Session directory.
        session: PathBuf,
    },
    /// No frame set of the session reached the stages (none recorded, all
    /// listed as empty, or each with fewer than 2 cameras): there is no
    /// Spine, and a run that writes none is a failure, not a success
    /// without its output.
    #[error(
        "{}: no frame set to process ({reason}); no spine.json written",
        session.display()
    )]
    NothingToProcess {
        /// Session directory.
        session: PathBuf,
        /// Why none could be.
        reason: String,
    },
    /// Writing an output failed.
    #[error("cannot write {}: {message}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// The background of every camera: its clean plate, or the temporal median
/// of the session's empty frames (thesis 4.2).
pub fn session_backgrounds(session: &Session) -> Result<Vec<Background>, PipelineError> {
    let empty: Vec<usize> = match session.manifest().session.empty_frames {
        Some([a, b]) => (a..=b.min(session.frame_count().saturating_sub(1))).collect(),
        None => Vec::new(),
    };
    (0..session.camera_count())
        .into_par_iter()
        .map(|c| {
            let name = session.camera_name(c).to_string();
            if let Some(plate) = session.load_background(c)? {
                return Ok(Background::from_plate(name, plate));
            }
            let frames: Vec<_> = empty
                .iter()
                .filter_map(|&i| session.load_frame(c, i).transpose())
                .collect::<Result<_, _>>()?;
            if frames.is_empty() {
                return Err(PipelineError::NoBackground {
                    session: session.root().to_path_buf(),
                    camera: name,
                });
            }
            let refs: Vec<_> = frames.iter().collect();
            Ok(Background::median(name, &refs)?)
        })
        .collect()
}

/// The skeleton of one frame's surface, and what to report about it. A
/// frame without a surface, or whose surface is too small to be one, gets
/// an empty skeleton (no nodes, 0 tips) and a warning: the frame is not
/// lost, `skeletons/<i>.json` always exists.
fn frame_skeleton(
    skeletonizer: &Skeletonizer,
    mesh: &crate::geometry::Mesh,
    frame: usize,
    warnings: &mut Vec<String>,
) -> (Skeleton, FrameSkeletonReport) {
    let empty = || Skeleton {
        frame,
        nodes: Vec::new(),
        edges: Vec::new(),
        tips: Vec::new(),
        flags: Vec::new(),
        info: Vec::new(),
    };
    if mesh.triangles.is_empty() {
        return (empty(), FrameSkeletonReport::default());
    }
    match skeletonizer.process(mesh, frame) {
        Ok(out) => {
            let report = FrameSkeletonReport {
                tips: out.skeleton.tips.len(),
                nodes: out.skeleton.nodes.len(),
                levels: out.levels,
                genus: out.genus,
                flags: out.skeleton.flags.clone(),
                timings: out.timings,
            };
            (out.skeleton, report)
        }
        Err(e) => {
            warnings.push(format!("no skeleton: {e}"));
            (empty(), FrameSkeletonReport::default())
        }
    }
}

/// Frame sets handled together (segmented, meshed and written in parallel).
const BATCH: usize = 8;

/// Process `session` into `out` (created if missing); `on_frame(done,
/// total)` after each frame set, for progress display.
pub fn process_session(
    session: Session,
    options: &ProcessOptions,
    out: &Path,
    on_frame: &(dyn Fn(usize, usize) + Sync),
) -> Result<ProcessReport, PipelineError> {
    let started = Instant::now();
    let write_err = |path: &Path, e: &dyn std::fmt::Display| PipelineError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let meshes_dir = out.join("meshes");
    let skeletons_dir = out.join("skeletons");
    std::fs::create_dir_all(&skeletons_dir).map_err(|e| write_err(&skeletons_dir, &e))?;
    if options.save_meshes {
        std::fs::create_dir_all(&meshes_dir).map_err(|e| write_err(&meshes_dir, &e))?;
    }
    let cameras = session.cameras()?.to_vec();
    let names: Vec<String> = cameras.iter().map(|c| c.name.clone()).collect();
    let mut run_warnings = Vec::new();
    let volume = match session.manifest().volume {
        Some(v) => v,
        None => {
            let v = estimate_capture_volume(&cameras).ok_or_else(|| PipelineError::NoVolume {
                session: session.root().to_path_buf(),
            })?;
            let msg = format!(
                "session.toml has no [volume]: using the region all cameras look at, ({:.3}, {:.3}, {:.3}) to ({:.3}, {:.3}, {:.3})",
                v.min[0], v.min[1], v.min[2], v.max[0], v.max[1], v.max[2]
            );
            tracing::warn!("{msg}");
            run_warnings.push(msg);
            v
        }
    };
    if options.carve.tolerate + 2 > cameras.len() {
        return Err(PipelineError::Options(format!(
            "--tolerate {} leaves fewer than 2 of the session's {} cameras to agree on a voxel",
            options.carve.tolerate,
            cameras.len()
        )));
    }
    for (c, name) in names.iter().enumerate() {
        if session.frames_present(c) == 0 {
            let msg = format!("camera {name}: no frames in the session, not used");
            tracing::warn!("{msg}");
            run_warnings.push(msg);
        }
    }
    let segmenter = Segmenter::new(options.segment.clone(), session_backgrounds(&session)?);
    let mut carver = Carver::new(options.carve.clone(), cameras.clone(), volume)?;
    let surfacer = Surfacer::new(options.surface)?;
    let skeletonizer = Skeletonizer::new(options.skeleton.clone())?;
    let session_name = session.manifest().session.name.clone();
    let (fps, units) = (
        session.manifest().session.fps,
        session.manifest().session.units.clone(),
    );
    // Every frame's skeleton, for the Spine over the sequence (small: a
    // few hundred nodes each).
    let mut skeletons: Vec<Skeleton> = Vec::new();

    let session_root = session.root().to_path_buf();
    let mut source = ReplaySource::new(
        session,
        ReplayOptions {
            frames: options.frames.clone(),
            // A corrupt file costs that camera's vote, not the session.
            unreadable_as_dropped: true,
            ..ReplayOptions::default()
        },
    )?;
    let total = source.remaining().unwrap_or(0);
    if total == 0 {
        return Err(PipelineError::NothingToProcess {
            session: session_root,
            reason: "no frame set in the range asked for, outside the empty frames".into(),
        });
    }
    let mut frames = Vec::new();
    let mut skipped = Vec::new();
    let mut rejected: Vec<Vec<f64>> = vec![Vec::new(); cameras.len()];
    let mut excluded: Vec<usize> = Vec::new();
    let mut done = 0usize;
    let mut times = StageTimes::default();

    loop {
        // Decode a batch in order.
        let t = Instant::now();
        let mut batch: Vec<FrameSet> = Vec::with_capacity(BATCH);
        while batch.len() < BATCH {
            match source.next_frame_set()? {
                Some(set) => batch.push(set),
                None => break,
            }
        }
        if batch.is_empty() {
            break;
        }
        let decode_s = t.elapsed().as_secs_f64() / batch.len() as f64;
        let (usable, few): (Vec<FrameSet>, Vec<FrameSet>) =
            batch.into_iter().partition(|s| s.present() >= 2);
        for set in few {
            skipped.push(SkippedFrame {
                frame: set.index,
                reason: format!(
                    "only {} camera(s) delivered a frame (need 2)",
                    set.present()
                ),
            });
            done += 1;
            on_frame(done, total);
        }
        // Segment in parallel across frames.
        let segmented: Vec<_> = usable
            .par_iter()
            .map(|set| {
                let t = Instant::now();
                segmenter
                    .process(set)
                    .map(|m| (m, t.elapsed().as_secs_f64()))
            })
            .collect::<Result<_, _>>()?;
        // Carve frame by frame (the carver keeps the lattice).
        let mut carved = Vec::with_capacity(segmented.len());
        for (masks, segment_s) in segmented {
            let t = Instant::now();
            let carving = carver.process(&masks)?;
            let carve_s = t.elapsed().as_secs_f64();
            for c in &carving.consistency {
                rejected[c.camera].push(c.rejected_fraction);
            }
            // The first carved frames decide which cameras disagree.
            if options.exclude_inconsistent && excluded.is_empty() && carving.occupancy.count() > 0
            {
                let bad = carving.inconsistent_cameras(carving.inconsistency_threshold());
                if !bad.is_empty() {
                    tracing::warn!(
                        "excluding inconsistent cameras {:?}",
                        bad.iter().map(|&c| names[c].as_str()).collect::<Vec<_>>()
                    );
                    carver.set_exclude(bad.clone())?;
                    excluded = bad;
                }
            }
            carved.push((masks, carving, segment_s, carve_s));
        }
        // Surfaces and outputs in parallel across frames.
        let results: Vec<(FrameReport, Skeleton)> = carved
            .par_iter()
            .map(|(masks, carving, segment_s, carve_s)| {
                let t = Instant::now();
                let surface = surfacer.process(&carving.occupancy)?;
                let surface_s = t.elapsed().as_secs_f64();
                let mut warnings = Vec::new();
                let t = Instant::now();
                let (skeleton, skeleton_report) =
                    frame_skeleton(&skeletonizer, &surface.mesh, masks.frame, &mut warnings);
                let skeleton_s = t.elapsed().as_secs_f64();
                let t = Instant::now();
                let path = skeleton_path(out, masks.frame);
                write_skeleton(&path, &skeleton)?;
                if options.save_meshes {
                    let path = meshes_dir.join(format!("{:06}.ply", masks.frame));
                    write_ply(&path, &surface.mesh).map_err(|e| write_err(&path, &e))?;
                }
                let write_s = t.elapsed().as_secs_f64();
                if carving.occupancy.count() == 0 {
                    warnings.push("no foreground: empty volume and mesh".to_string());
                } else if surface.mesh.triangles.is_empty() {
                    warnings.push(format!(
                        "{} voxels carved but no surface: the voxel ({:.4}) is too coarse",
                        carving.occupancy.count(),
                        carving.occupancy.voxel
                    ));
                }
                let kept = surface.mesh.triangles.len().max(1);
                if surface.triangles_dropped * 100 > kept {
                    warnings.push(format!(
                        "{} detached pieces ({:.0}% of the surface) dropped, keeping the largest: thin parts may be lost; try a larger image or --resolution",
                        surface.components_dropped,
                        100.0 * surface.triangles_dropped as f64 / kept as f64
                    ));
                }
                let report = FrameReport {
                    frame: masks.frame,
                    cameras: masks.silhouettes.iter().filter(|s| s.is_some()).count(),
                    voxels: carving.occupancy.count(),
                    voxel: carving.occupancy.voxel,
                    vertices: surface.mesh.vertices.len(),
                    triangles: surface.mesh.triangles.len(),
                    components_dropped: surface.components_dropped,
                    skeleton: skeleton_report,
                    warnings,
                    times: StageTimes {
                        decode_s,
                        segment_s: *segment_s,
                        carve_s: *carve_s,
                        surface_s,
                        skeleton_s,
                        write_s,
                    },
                };
                Ok((report, skeleton))
            })
            .collect::<Result<_, PipelineError>>()?;
        for (r, skeleton) in results {
            if !skeleton.nodes.is_empty() {
                skeletons.push(skeleton);
            }
            times.add(&r.times);
            for w in &r.warnings {
                tracing::warn!("frame {}: {w}", r.frame);
            }
            frames.push(r);
            done += 1;
            on_frame(done, total);
        }
    }
    for u in source.unreadable() {
        run_warnings.push(format!(
            "camera {}, frame {}: unreadable, treated as dropped: {}",
            u.camera, u.frame, u.message
        ));
    }
    let mean_of = |r: &Vec<f64>| r.iter().sum::<f64>() / r.len() as f64;
    let threshold = inconsistency_threshold(rejected.iter().filter(|r| !r.is_empty()).map(mean_of));
    let consistency = rejected
        .iter()
        .enumerate()
        .map(|(c, r)| {
            let mean = if r.is_empty() { 0.0 } else { mean_of(r) };
            let max = r.iter().copied().fold(0.0, f64::max);
            CameraConsistencyReport {
                camera: names[c].clone(),
                mean_rejected_fraction: mean,
                max_rejected_fraction: max,
                inconsistent: !r.is_empty() && mean > threshold,
                frames: r.len(),
                excluded: excluded.contains(&c),
            }
        })
        .collect();
    skipped.sort_by_key(|s| s.frame);
    // The Spine over the whole sequence (thesis 3.3-3.4): limb
    // correspondence, the single graph G, resampled limbs.
    skeletons.sort_by_key(|s| s.frame);
    let t = Instant::now();
    let mut articulated = None;
    let spine = if skeletons.is_empty() {
        run_warnings.push("no frame has a skeleton: no Spine".to_string());
        None
    } else {
        match build_spine(&skeletons, fps, &units, &options.spine) {
            Ok(built) => {
                let path = out.join("spine.json");
                write_spine_json(&path, &built.spine).map_err(|e| write_err(&path, &e))?;
                for w in &built.report.warnings {
                    run_warnings.push(format!("spine: {w}"));
                }
                // The articulated skeleton over the same sequence.
                let started = Instant::now();
                articulated = match articulate(&built.spine, &options.articulate) {
                    Ok(art) => {
                        let path = out.join("articulated.json");
                        write_articulated_json(&path, &art.articulated)
                            .map_err(|e| write_err(&path, &e))?;
                        for w in &art.report.warnings {
                            run_warnings.push(format!("articulate: {w}"));
                        }
                        Some(ArticulatedSummary {
                            seconds: started.elapsed().as_secs_f64(),
                            report: art.report,
                        })
                    }
                    Err(e) => {
                        run_warnings.push(format!("no articulated skeleton: {e}"));
                        None
                    }
                };
                Some(SpineSummary {
                    limbs: built.spine.limbs.len(),
                    tip_limbs: built.spine.tip_limbs().len(),
                    frames: built.spine.frame_indices.len(),
                    samples: options.spine.samples,
                    seconds: t.elapsed().as_secs_f64(),
                    report: built.report,
                })
            }
            Err(e) => {
                run_warnings.push(format!("no Spine: {e}"));
                None
            }
        }
    };
    let report = ProcessReport {
        session: session_name,
        frame_sets: total,
        frames,
        skipped,
        consistency,
        consistency_threshold: threshold,
        times,
        wall_s: started.elapsed().as_secs_f64(),
        warnings: run_warnings,
        spine,
        articulated,
    };
    let path = out.join("report.json");
    let json = serde_json::to_string_pretty(&report).expect("report serializes");
    std::fs::write(&path, json).map_err(|e| write_err(&path, &e))?;
    if report.frames.is_empty() {
        return Err(PipelineError::NothingToProcess {
            session: session_root,
            reason: format!(
                "all {} frame sets were skipped, see {}",
                report.skipped.len(),
                path.display()
            ),
        });
    }
    Ok(report)
}
