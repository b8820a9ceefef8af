//! One round of the wand calibration over a chosen set of cameras (the
//! input checked by [`super::prepare`]): hold
//! out validation frames, build the co-observation graph and refuse a split
//! rig, screen for a wand that hardly moved, initialize ([`super::init`]),
//! bundle-adjust ([`super::ba`]) the extrinsics and then, if asked, the
//! intrinsics, reject outliers beyond `outlier_sigma` and adjust again,
//! and measure the result ([`super::stats`]).

use super::ba::{
    self, CAM_PARAMS, FIRST_DISTORTION, FIRST_INTRINSIC, Middle, Observation, Settings, WandPose,
};
use super::graph::CoObservations;
use super::init::{self, Correspondence, PairFrame};
use super::prepare::Prepared;
use super::report::CalibrationReport;
use super::solve::WandOptions;
use super::stats;
use super::{CalibError, MarkerKind};
use crate::geometry::{Camera, Point2, RigidTransform};

/// Median Euclidean norm of a 2D Gaussian residual over its per-axis
/// standard deviation: `sqrt(2 ln 2)`.
pub(crate) const RAYLEIGH_MEDIAN: f64 = 1.177_410_022_515_474_6;
/// Epipolar (Sampson) distance, pixels, within which a pair's shared
/// marker observation agrees with the pair's relative pose at
/// initialization.
const EPIPOLAR_THRESHOLD_PX: f64 = 5.0;
/// Residuals below this are never outliers, pixels.
const MIN_OUTLIER_PX: f64 = 0.01;
/// Rounds of outlier rejection after the first convergence.
const OUTLIER_ROUNDS: usize = 3;
/// A wand whose markers move less than this fraction of the image diagonal
/// (RMS about their mean, median over cameras) counts as held still.
const MIN_MOTION: f64 = 0.02;

/// The outcome of one round.
pub(crate) struct Round {
    /// The solved cameras, one per active camera, first camera's frame.
    pub cameras: Vec<Camera>,
    /// The figures (flags not yet set).
    pub report: CalibrationReport,
}

/// The frames held out of the solve: `fraction` of `candidates`, spread
/// evenly (candidate `i` is held out when `floor((i + 1) f) > floor(i f)`).
pub(crate) fn held_out(candidates: &[usize], fraction: f64) -> Vec<bool> {
    (0..candidates.len())
        .map(|i| ((i + 1) as f64 * fraction).floor() > (i as f64 * fraction).floor())
        .collect()
}

/// Solve the cameras `active` (indices into the observations).
pub(crate) fn solve_round(
    prep: &Prepared,
    prior: &[Camera],
    active: &[usize],
    options: &WandOptions,
) -> Result<Round, CalibError> {
    let obs = prep.obs;
    let names: Vec<String> = active.iter().map(|&c| obs.cameras[c].clone()).collect();
    let dets: Vec<&Vec<Option<[Point2; 2]>>> =
        active.iter().map(|&c| &prep.detections[c]).collect();
    let n_frames = obs.frames.len();
    let seen_by = |k: usize| dets.iter().filter(|d| d[k].is_some()).count();
    let usable: Vec<usize> = (0..n_frames).filter(|&k| seen_by(k) >= 2).collect();
    let hold = held_out(&usable, options.holdout_fraction);
    let solve_frames: Vec<usize> = usable
        .iter()
        .zip(&hold)
        .filter(|(_, h)| !**h)
        .map(|(&k, _)| k)
        .collect();
    let holdout_frames: Vec<usize> = usable
        .iter()
        .zip(&hold)
        .filter(|(_, h)| **h)
        .map(|(&k, _)| k)
        .collect();

    // The co-observation graph over the solved frames.
    let seen: Vec<Vec<bool>> = dets
        .iter()
        .map(|d| solve_frames.iter().map(|&k| d[k].is_some()).collect())
        .collect();
    let graph = CoObservations::count(&seen);
    let min_shared = options.min_shared_frames;
    let root = graph.best_connected(min_shared);
    let groups = graph.groups(root, min_shared);
    if groups.len() > 1 {
        let named = |g: &Vec<usize>| g.iter().map(|&c| names[c].clone()).collect::<Vec<_>>();
        return Err(CalibError::Disconnected {
            target: "wand",
            reference: names[root].clone(),
            disconnected: groups[1..].iter().flat_map(named).collect(),
            groups: groups.iter().map(named).collect(),
            min_shared,
        });
    }
    check_motion(&names, &dets, &solve_frames, prior, active)?;

    // Initial poses chained along the spanning tree, in the root's frame.
    let prior_cams: Vec<&Camera> = active.iter().map(|&c| &prior[c]).collect();
    let mut poses = vec![RigidTransform::identity(); active.len()];
    for (parent, child) in graph.spanning_tree(root, min_shared) {
        let frames: Vec<PairFrame> = solve_frames
            .iter()
            .filter_map(|&k| {
                let (a, b) = (dets[parent][k]?, dets[child][k]?);
                let u = |cam: &Camera, p: &Point2| cam.undistort_pixel(p);
                let markers =
                    [0, 1].map(|m| (u(prior_cams[parent], &a[m]), u(prior_cams[child], &b[m])));
                let key = match &prep.runs {
                    None => k,
                    Some(runs) => {
                        let (ra, rb) = (runs[active[parent]][k]?, runs[active[child]][k]?);
                        ra * n_frames + rb
                    }
                };
                Some(PairFrame { markers, key })
            })
            .collect();
        let pair_error = |problem: String| CalibError::RelativePose {
            first: names[parent].clone(),
            second: names[child].clone(),
            problem,
        };
        let focal = 0.25
            * (prior_cams[parent].fx()
                + prior_cams[parent].fy()
                + prior_cams[child].fx()
                + prior_cams[child].fy());
        let threshold = EPIPOLAR_THRESHOLD_PX / focal;
        let (mut rel, swaps) = init::relative_pose(&frames, threshold).map_err(pair_error)?;
        let labelled: Vec<[Correspondence; 2]> = frames
            .iter()
            .zip(swaps)
            .map(|(f, swapped)| f.labelled(swapped))
            .collect();
        rel.translation *=
            init::metric_scale(&rel, &labelled, obs.wand_length).map_err(pair_error)?;
        poses[child] = rel.compose(&poses[parent]);
    }
    let mut cams: Vec<Camera> = prior_cams
        .iter()
        .zip(&names)
        .zip(poses)
        .map(|((cam, name), pose)| Camera {
            name: name.clone(),
            pose,
            ..(*cam).clone()
        })
        .collect();

    // Wands triangulated by the initial cameras. A three-marker wand's
    // middle marker sits `middle_offset` from the midpoint along the
    // direction (marker 1 to marker 0).
    let middle_offset = obs.middle.map(|s| 0.5 * obs.wand_length - s);
    let mut frames = Vec::with_capacity(solve_frames.len());
    let mut wands = Vec::with_capacity(solve_frames.len());
    let mut frame_ids = Vec::with_capacity(solve_frames.len());
    for &k in &solve_frames {
        let seen: Vec<usize> = (0..active.len())
            .filter(|&c| dets[c][k].is_some())
            .collect();
        let views: Vec<(&Camera, [Point2; 2])> = seen
            .iter()
            .filter_map(|&c| Some((&cams[c], dets[c][k]?)))
            .collect();
        let Some((markers, labels)) = init::triangulate_wand(&views) else {
            tracing::debug!(
                frame = obs.frames[k],
                "wand does not triangulate at initialization"
            );
            continue;
        };
        let Some(mut wand) = init::wand_from_markers(&markers) else {
            continue;
        };
        let mut labels = labels;
        let middles: Vec<(&Camera, Point2)> = seen
            .iter()
            .filter_map(|&c| Some((&cams[c], prep.middles[active[c]][k]?)))
            .collect();
        if let Some(offset) = middle_offset
            && init::reversed_by_middle(&wand, &middles, offset)
        {
            // The middle marker says marker 0 is the other end.
            wand.direction = -wand.direction;
            labels.iter_mut().flatten().for_each(|l| *l = !*l);
        }
        let observations: Vec<Observation> = seen
            .iter()
            .zip(labels)
            .filter_map(|(&c, label)| {
                Some(Observation {
                    camera: c,
                    pixels: dets[c][k]?,
                    middle: middle_offset.and_then(|offset| {
                        Some(Middle {
                            pixel: prep.middles[active[c]][k]?,
                            offset,
                        })
                    }),
                    active: [true; 3],
                    swapped: label.unwrap_or(false),
                })
            })
            .collect();
        frames.push(observations);
        wands.push(wand);
        frame_ids.push(k);
    }
    if frames.len() < min_shared {
        return Err(CalibError::DegenerateMotion(format!(
            "only {} frames triangulate from the initial cameras",
            frames.len()
        )));
    }

    // The world frame: the first active camera.
    let to_ref = cams[0].pose;
    let from_ref = to_ref.inverse();
    for cam in &mut cams {
        cam.pose = cam.pose.compose(&from_ref);
    }
    for w in &mut wands {
        *w = WandPose {
            midpoint: to_ref.apply(&w.midpoint),
            direction: to_ref.apply_vector(&w.direction),
        };
    }

    // Extrinsics first, then intrinsics, then outlier rounds.
    let mut settings = Settings {
        free: (0..cams.len())
            .map(|c| {
                let mut f = [false; CAM_PARAMS];
                if c != 0 {
                    f[..FIRST_INTRINSIC].fill(true);
                }
                f
            })
            .collect(),
        huber_px: options.huber_px,
        max_iterations: options.max_iterations,
        tolerance: options.tolerance,
        // Equal markers have no order to keep: always re-decided.
        resolve_swaps: options.resolve_swaps || obs.markers == MarkerKind::Equal,
    };
    let length = obs.wand_length;
    let run = |frames: &mut Vec<Vec<Observation>>,
               cams: &mut Vec<Camera>,
               wands: &mut Vec<WandPose>,
               s: &Settings| {
        ba::adjust(frames, cams, wands, length, s).map_err(CalibError::Solver)
    };
    let mut outcome = run(&mut frames, &mut cams, &mut wands, &settings)?;
    let mut iterations = outcome.iterations;
    if options.refine_intrinsics {
        for f in &mut settings.free {
            let end = if options.refine_distortion {
                CAM_PARAMS
            } else {
                FIRST_DISTORTION
            };
            f[FIRST_INTRINSIC..end].fill(true);
        }
        outcome = run(&mut frames, &mut cams, &mut wands, &settings)?;
        iterations += outcome.iterations;
    }
    for _ in 0..OUTLIER_ROUNDS {
        let rejected = reject_outliers(&mut frames, &cams, &wands, length, options.outlier_sigma);
        if rejected == 0 {
            break;
        }
        tracing::debug!(rejected, "outliers rejected, solving again");
        outcome = run(&mut frames, &mut cams, &mut wands, &settings)?;
        iterations += outcome.iterations;
    }
    if cams.iter().any(|c| {
        !c.pose
            .translation
            .iter()
            .chain(c.matrix.iter())
            .all(|v| v.is_finite())
    }) {
        return Err(CalibError::Solver("the solution is not finite".into()));
    }

    let report = stats::measure(&stats::Input {
        names: &names,
        cams: &cams,
        dets: &dets,
        frames: &frames,
        wands: &wands,
        frame_ids: &frame_ids,
        holdout_frames: &holdout_frames,
        graph: &graph,
        root,
        min_shared,
        length,
        iterations,
        converged: outcome.converged,
        refined_intrinsics: options.refine_intrinsics,
        dropped: prep.dropped,
    });
    Ok(Round {
        cameras: cams,
        report,
    })
}

/// Refuse a wand that hardly moved: each marker's RMS distance from its
/// own mean position (each detection labelled the way nearer the camera's
/// first detection, so that an arbitrary marker order counts as no
/// motion), median over cameras, under [`MIN_MOTION`] of the image
/// diagonal.
fn check_motion(
    names: &[String],
    dets: &[&Vec<Option<[Point2; 2]>>],
    frames: &[usize],
    prior: &[Camera],
    active: &[usize],
) -> Result<(), CalibError> {
    let mut spreads: Vec<(f64, f64)> = Vec::new();
    for (c, d) in dets.iter().enumerate() {
        let seen: Vec<[Point2; 2]> = frames.iter().filter_map(|&k| d[k]).collect();
        let Some(&first) = seen.first() else {
            continue;
        };
        let labelled: Vec<[Point2; 2]> = seen
            .iter()
            .map(|p| {
                let keep = (p[0] - first[0]).norm() + (p[1] - first[1]).norm();
                let swap = (p[1] - first[0]).norm() + (p[0] - first[1]).norm();
                if swap < keep { [p[1], p[0]] } else { *p }
            })
            .collect();
        let n = labelled.len() as f64;
        let variance: f64 = (0..2)
            .map(|m| {
                let mean = labelled
                    .iter()
                    .map(|p| p[m].coords)
                    .sum::<nalgebra::Vector2<f64>>()
                    / n;
                labelled
                    .iter()
                    .map(|p| (p[m].coords - mean).norm_squared())
                    .sum::<f64>()
                    / n
            })
            .sum();
        let spread = (0.5 * variance).sqrt();
        let cam = &prior[active[c]];
        let diag = ((cam.width as f64).powi(2) + (cam.height as f64).powi(2)).sqrt();
        spreads.push((spread, diag));
    }
    spreads.sort_by(|a, b| (a.0 / a.1).total_cmp(&(b.0 / b.1)));
    let Some(&(spread, diag)) = spreads.get(spreads.len() / 2) else {
        return Ok(());
    };
    if spread < MIN_MOTION * diag {
        return Err(CalibError::DegenerateMotion(format!(
            "the markers stay within {spread:.1} px (RMS) of one place in half of the cameras \
             ({}); wave the wand through the volume, at least {:.0} px of motion is needed",
            names.join(", "),
            MIN_MOTION * diag
        )));
    }
    Ok(())
}

/// Deactivate marker observations beyond `sigma` robust standard
/// deviations; returns how many were newly rejected.
fn reject_outliers(
    frames: &mut [Vec<Observation>],
    cams: &[Camera],
    wands: &[WandPose],
    length: f64,
    sigma: f64,
) -> usize {
    let mut norms: Vec<f64> = Vec::new();
    for (obs, wand) in frames.iter().zip(wands) {
        for o in obs {
            for slot in o.slots() {
                if o.active[slot]
                    && let Some(r) = ba::slot_residual(&cams[o.camera], wand, length, o, slot)
                {
                    norms.push(r.norm());
                }
            }
        }
    }
    if norms.is_empty() {
        return 0;
    }
    let median = super::report::quantile(&norms, 0.5);
    // The floor keeps noise-free data from rejecting rounding errors.
    let cut = (sigma * median / RAYLEIGH_MEDIAN).max(MIN_OUTLIER_PX);
    let mut rejected = 0;
    for (obs, wand) in frames.iter_mut().zip(wands) {
        for o in obs.iter_mut() {
            for slot in o.slots() {
                if !o.active[slot] {
                    continue;
                }
                let far = ba::slot_residual(&cams[o.camera], wand, length, o, slot)
                    .is_none_or(|r| r.norm() > cut);
                if far {
                    o.active[slot] = false;
                    rejected += 1;
                }
            }
        }
    }
    rejected
}
