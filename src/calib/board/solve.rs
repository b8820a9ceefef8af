//! The board solve (thesis 4.2): check the views, initialize
//! intrinsics where none are given, then one round per camera set (hold
//! out validation frames, per-view poses, home frame, pose graph, chaining,
//! adjustment, outlier views, figures); cameras flagged at twice the rig's
//! median RMS or over `max_rms` are dropped and the round repeated with
//! `exclude`.

use super::adjust::{Board, ViewObservation};
use super::measure::{self, HeldOut};
use super::{BoardObservations, BoardOptions, BoardPose, BoardSolution, BoardSpec, BoardView};
use super::{init, plane};
use crate::calib::CalibError;
use crate::calib::ba::{CAM_PARAMS, FIRST_DISTORTION, FIRST_INTRINSIC, LmSettings};
use crate::calib::graph::CoObservations;
use crate::calib::prepare::check_intrinsics;
use crate::calib::report::CalibrationReport;
use crate::calib::round::held_out;
use crate::calib::world::{move_cameras, move_pose, up_toward_cameras};
use crate::geometry::{Camera, Point2, RigidTransform};
use rayon::prelude::*;
use std::collections::BTreeMap;

/// Rounds of outlier-view rejection after the first convergence.
const OUTLIER_ROUNDS: usize = 3;

/// Solves extrinsics (and with `refine_intrinsics` the intrinsics) from
/// board views (thesis 4.2). `intrinsics`: per camera of `obs`, same
/// order, e.g. from OpenCV's `calibrateCamera` (their poses are ignored);
/// `None` = initialize them here from each camera's board homographies
/// (Zhang 2000 closed form, principal point at the image centre, no
/// distortion) and refine them. The world frame is the home board pose
/// ([`BoardOptions::home_frame`]). Deterministic.
///
/// A camera without any view is left out (named in
/// [`BoardSolution::excluded`] and warned about) as long as the rest
/// connect; with `exclude`, so is a camera whose intrinsics cannot be
/// initialized from its views. Errors name the camera and frame concerned: shapes that
/// disagree, a view with the wrong corner count, non-finite corners or
/// corners outside the image (views of mixed image sizes), unusable or
/// un-initializable intrinsics, fewer than two cameras with views, a rig
/// whose pose graph splits.
pub fn solve_board(
    obs: &BoardObservations,
    spec: &BoardSpec,
    intrinsics: Option<&[Camera]>,
    options: &BoardOptions,
) -> Result<BoardSolution, CalibError> {
    options.validate()?;
    spec.validate()?;
    let views = check(obs, spec, intrinsics)?;
    let object = spec.object_points();
    let mut excluded = Vec::new();
    let mut active = Vec::new();
    for (c, name) in obs.cameras.iter().enumerate() {
        if views[c].is_empty() {
            tracing::warn!(camera = %name, "no board view at all: left out");
            excluded.push(name.clone());
        } else {
            active.push(c);
        }
    }
    require_two(&active, obs)?;
    let mut start: Vec<Option<Camera>> = vec![None; obs.cameras.len()];
    for &c in &active {
        let name = &obs.cameras[c];
        start[c] = Some(match intrinsics {
            Some(given) => Camera {
                name: name.clone(),
                ..given[c].clone()
            },
            None => {
                let corners: Vec<&[Point2]> =
                    views[c].iter().map(|v| v.corners.as_slice()).collect();
                match plane::initial_camera(name, obs.image_sizes[c], &object, &corners) {
                    Ok(cam) => cam,
                    Err(problem) if options.exclude => {
                        tracing::warn!(camera = %name, %problem, "no intrinsics from the board: excluded");
                        excluded.push(name.clone());
                        continue;
                    }
                    Err(problem) => {
                        return Err(CalibError::BoardIntrinsics {
                            camera: name.clone(),
                            problem,
                        });
                    }
                }
            }
        });
    }
    active.retain(|&c| start[c].is_some());
    require_two(&active, obs)?;
    let refine = options.refine_intrinsics || intrinsics.is_none();
    let input = RoundInput {
        names: &obs.cameras,
        views: &views,
        start: &start,
        object: &object,
        spec,
        options,
        refine,
    };
    let mut round = solve_round(&input, &active)?;
    let mut iterations = round.report.iterations;
    round.report.flag(options.max_rms);
    let flagged: Vec<usize> = round.report.flagged().iter().map(|&i| active[i]).collect();
    if options.exclude && !flagged.is_empty() {
        if flagged.len() == active.len() {
            return Err(CalibError::AllFlagged {
                cameras: names_of(&flagged, obs),
            });
        }
        for &c in &flagged {
            tracing::warn!(camera = %obs.cameras[c], "flagged: excluded, solving again");
            excluded.push(obs.cameras[c].clone());
        }
        active.retain(|c| !flagged.contains(c));
        require_two(&active, obs)?;
        round = solve_round(&input, &active)?;
        iterations += round.report.iterations;
        round.report.flag(options.max_rms);
    }
    excluded.sort_by_key(|name| obs.cameras.iter().position(|n| n == name));
    if options.floor {
        let frame =
            up_toward_cameras(&RigidTransform::identity(), &round.cameras).ok_or_else(|| {
                CalibError::WorldFrame {
                    problem: format!(
                        "frame {}: the cameras stand in the floor board's plane",
                        round.home_frame
                    ),
                }
            })?;
        move_cameras(&mut round.cameras, &frame);
        for b in &mut round.board_poses {
            b.pose = move_pose(&b.pose, &frame);
        }
    }
    let mut report = round.report;
    report.iterations = iterations;
    report.excluded = excluded.clone();
    Ok(BoardSolution {
        cameras: round.cameras,
        report,
        excluded,
        home_frame: round.home_frame,
        board_poses: round.board_poses,
    })
}

fn names_of(cams: &[usize], obs: &BoardObservations) -> String {
    cams.iter()
        .map(|&c| obs.cameras[c].clone())
        .collect::<Vec<_>>()
        .join(", ")
}

fn require_two(active: &[usize], obs: &BoardObservations) -> Result<(), CalibError> {
    if active.len() < 2 {
        return Err(CalibError::TooFewCameras {
            cameras: names_of(active, obs),
        });
    }
    Ok(())
}

/// Check shapes, intrinsics and every view; the views per camera sorted by
/// frame.
fn check<'a>(
    obs: &'a BoardObservations,
    spec: &BoardSpec,
    intrinsics: Option<&[Camera]>,
) -> Result<Vec<Vec<&'a BoardView>>, CalibError> {
    let n = obs.cameras.len();
    let inconsistent = |msg: String| Err(CalibError::Inconsistent(msg));
    if obs.image_sizes.len() != n || obs.views.len() != n {
        return inconsistent(format!(
            "board observations: {n} cameras but {} image sizes and {} view lists",
            obs.image_sizes.len(),
            obs.views.len()
        ));
    }
    if let Some(given) = intrinsics {
        if given.len() != n {
            return inconsistent(format!(
                "board observations: {n} cameras but {} intrinsics given",
                given.len()
            ));
        }
        for (c, cam) in given.iter().enumerate() {
            let name = &obs.cameras[c];
            if (cam.width, cam.height) != obs.image_sizes[c] {
                return inconsistent(format!(
                    "camera {name}: images are {}x{} but its intrinsics are for {}x{}",
                    obs.image_sizes[c].0, obs.image_sizes[c].1, cam.width, cam.height
                ));
            }
            check_intrinsics(name, cam)?;
        }
    }
    let expected = spec.corner_count();
    let mut out = Vec::with_capacity(n);
    for (c, name) in obs.cameras.iter().enumerate() {
        let (w, h) = obs.image_sizes[c];
        let mut views: Vec<&BoardView> = obs.views[c].iter().collect();
        views.sort_by_key(|v| v.frame);
        for (i, v) in views.iter().enumerate() {
            let bad = |problem: String| CalibError::BoardView {
                camera: name.clone(),
                frame: v.frame,
                problem,
            };
            if i > 0 && views[i - 1].frame == v.frame {
                return Err(bad("the frame has two board views".into()));
            }
            if v.corners.len() != expected {
                return Err(CalibError::CornerCount {
                    camera: name.clone(),
                    frame: v.frame,
                    found: v.corners.len(),
                    expected,
                });
            }
            if let Some(p) = v
                .corners
                .iter()
                .find(|p| !(p.x.is_finite() && p.y.is_finite()))
            {
                return Err(bad(format!("corner ({}, {}) is not finite", p.x, p.y)));
            }
            let outside = |p: &&Point2| {
                p.x < -0.5 || p.y < -0.5 || p.x > w as f64 - 0.5 || p.y > h as f64 - 0.5
            };
            if let Some(p) = v.corners.iter().find(outside) {
                return Err(bad(format!(
                    "corner ({:.1}, {:.1}) lies outside the camera's {w}x{h} image \
                     (are the camera's views of mixed image sizes?)",
                    p.x, p.y
                )));
            }
        }
        out.push(views);
    }
    Ok(out)
}

/// What every round shares.
struct RoundInput<'a> {
    names: &'a [String],
    /// Checked views per camera of the observations, by frame.
    views: &'a [Vec<&'a BoardView>],
    /// Starting intrinsics per camera of the observations (`None` for a
    /// camera without views).
    start: &'a [Option<Camera>],
    object: &'a [crate::geometry::Point3],
    spec: &'a BoardSpec,
    options: &'a BoardOptions,
    refine: bool,
}

/// The outcome of one round.
struct Round {
    cameras: Vec<Camera>,
    report: CalibrationReport,
    home_frame: usize,
    board_poses: Vec<BoardPose>,
}

/// Solve the cameras `active` (indices into the observations).
fn solve_round(input: &RoundInput, active: &[usize]) -> Result<Round, CalibError> {
    let options = input.options;
    let names: Vec<String> = active.iter().map(|&c| input.names[c].clone()).collect();
    let start: Vec<Camera> = active
        .iter()
        .map(|&c| {
            input.start[c]
                .clone()
                .expect("active cameras have intrinsics")
        })
        .collect();
    // Every frame seen by an active camera, and each camera's view of it.
    let mut index: BTreeMap<usize, Vec<Option<&BoardView>>> = BTreeMap::new();
    for (i, &c) in active.iter().enumerate() {
        for v in &input.views[c] {
            index
                .entry(v.frame)
                .or_insert_with(|| vec![None; active.len()])[i] = Some(*v);
        }
    }
    let frame_ids: Vec<usize> = index.keys().copied().collect();
    let table: Vec<Vec<Option<&BoardView>>> = index.into_values().collect();
    let seen_by = |k: usize| table[k].iter().flatten().count();
    let home = match options.home_frame {
        Some(f) => frame_ids.binary_search(&f).map_err(|_| {
            if options.floor {
                CalibError::WorldFrame {
                    problem: format!(
                        "frame {f}: no camera being solved sees the whole floor board there"
                    ),
                }
            } else {
                CalibError::Option {
                    field: "home_frame",
                    problem: format!("frame {f} has no board view in any camera being solved"),
                }
            }
        })?,
        None => (0..frame_ids.len())
            .max_by_key(|&k| (seen_by(k), std::cmp::Reverse(k)))
            .expect("active cameras have views"),
    };
    let usable: Vec<usize> = (0..frame_ids.len())
        .filter(|&k| k != home && seen_by(k) >= 2)
        .collect();
    let hold = held_out(&usable, options.holdout_fraction);
    let held: Vec<usize> = usable
        .iter()
        .zip(&hold)
        .filter(|(_, h)| **h)
        .map(|(&k, _)| k)
        .collect();
    let solve: Vec<usize> = (0..frame_ids.len())
        .filter(|k| held.binary_search(k).is_err())
        .collect();
    let solve_home = solve.binary_search(&home).expect("home is solved");

    // Per-view board-to-camera poses (planar solvePnP).
    let pnp: Vec<Vec<Option<RigidTransform>>> = (0..active.len())
        .into_par_iter()
        .map(|i| {
            solve
                .iter()
                .map(|&k| {
                    let v = table[k][i]?;
                    let pose = plane::board_pose(&start[i], input.object, &v.corners, options.huber_px);
                    if pose.is_none() {
                        tracing::warn!(camera = %names[i], frame = v.frame, "no board pose from the view: dropped");
                    }
                    pose.map(|(p, _)| p)
                })
                .collect()
        })
        .collect();
    let dropped = active
        .iter()
        .enumerate()
        .map(|(i, _)| {
            solve.iter().filter(|&&k| table[k][i].is_some()).count()
                - pnp[i].iter().flatten().count()
        })
        .sum::<usize>();
    let seen: Vec<Vec<bool>> = pnp
        .iter()
        .map(|row| row.iter().map(Option::is_some).collect())
        .collect();
    let graph = CoObservations::count(&seen);
    let min_shared = options.min_shared_views;
    let poses = init::chain_cameras(&pnp, solve_home, &graph, min_shared);
    let at_home: Vec<usize> = (0..active.len())
        .filter(|&i| pnp[i][solve_home].is_some())
        .collect();
    let root = *at_home
        .iter()
        .max_by_key(|&&i| {
            let total: usize = graph.shared[i].iter().filter(|&&s| s >= min_shared).sum();
            (total, std::cmp::Reverse(i))
        })
        .ok_or_else(|| {
            CalibError::Solver(format!(
                "no camera has a usable view of the home frame {}",
                frame_ids[home]
            ))
        })?;
    if poses.iter().any(Option::is_none) {
        let placed: Vec<usize> = (0..active.len()).filter(|&i| poses[i].is_some()).collect();
        let named = |g: &Vec<usize>| g.iter().map(|&c| names[c].clone()).collect::<Vec<_>>();
        let mut groups = vec![placed];
        for g in graph.groups(root, min_shared) {
            if g.iter().all(|&c| poses[c].is_none()) {
                groups.push(g);
            }
        }
        return Err(CalibError::Disconnected {
            target: "board",
            reference: names[root].clone(),
            disconnected: groups[1..].iter().flat_map(named).collect(),
            groups: groups.iter().map(named).collect(),
            min_shared,
        });
    }
    let mut cams: Vec<Camera> = start
        .iter()
        .zip(&poses)
        .zip(&names)
        .map(|((cam, pose), name)| Camera {
            name: name.clone(),
            pose: pose.expect("every camera placed"),
            ..cam.clone()
        })
        .collect();
    let placed: Vec<Option<RigidTransform>> = poses.clone();
    let mut boards: Vec<RigidTransform> = init::board_poses(&pnp, &placed, solve_home, solve.len())
        .into_iter()
        .map(|p| p.unwrap_or_else(RigidTransform::identity))
        .collect();
    let mut board = Board {
        object: input.object,
        frames: solve
            .iter()
            .enumerate()
            .map(|(s, &k)| {
                (0..active.len())
                    .filter(|&i| pnp[i][s].is_some())
                    .map(|i| ViewObservation {
                        camera: i,
                        corners: table[k][i].expect("a posed view exists").corners.clone(),
                        active: true,
                    })
                    .collect()
            })
            .collect(),
        home: solve_home,
    };

    // Extrinsics first, then intrinsics, then outlier rounds.
    let mut settings = LmSettings {
        free: vec![
            {
                let mut f = [false; CAM_PARAMS];
                f[..FIRST_INTRINSIC].fill(true);
                f
            };
            cams.len()
        ],
        square_pixels: options.square_pixels,
        huber_px: options.huber_px,
        max_iterations: options.max_iterations,
        tolerance: options.tolerance,
    };
    let run =
        |board: &mut Board,
         cams: &mut Vec<Camera>,
         boards: &mut Vec<RigidTransform>,
         s: &LmSettings| { board.adjust(cams, boards, s).map_err(CalibError::Solver) };
    let mut outcome = run(&mut board, &mut cams, &mut boards, &settings)?;
    let mut iterations = outcome.iterations;
    if input.refine {
        let end = if options.refine_distortion {
            CAM_PARAMS
        } else {
            FIRST_DISTORTION
        };
        for f in &mut settings.free {
            f[FIRST_INTRINSIC..end].fill(true);
        }
        if options.square_pixels {
            // One focal length from here on: start from the mean.
            for c in cams.iter_mut() {
                let f = 0.5 * (c.fx() + c.fy());
                c.matrix[(0, 0)] = f;
                c.matrix[(1, 1)] = f;
            }
        }
        outcome = run(&mut board, &mut cams, &mut boards, &settings)?;
        iterations += outcome.iterations;
    }
    for _ in 0..OUTLIER_ROUNDS {
        let rejected = board.reject_outliers(&cams, &boards, options.outlier_sigma);
        if rejected == 0 {
            break;
        }
        tracing::debug!(rejected, "outlier board views rejected, solving again");
        outcome = run(&mut board, &mut cams, &mut boards, &settings)?;
        iterations += outcome.iterations;
    }
    if cams.iter().any(|c| {
        !c.pose
            .translation
            .iter()
            .chain(c.matrix.iter())
            .chain(c.lens.coefficients())
            .all(|v| v.is_finite())
    }) {
        return Err(CalibError::Solver(
            "the board solution is not finite".into(),
        ));
    }
    let held_out: Vec<HeldOut> = held
        .iter()
        .map(|&k| HeldOut {
            views: (0..active.len())
                .filter_map(|i| Some((i, table[k][i]?.corners.as_slice())))
                .collect(),
        })
        .collect();
    let report = measure::measure(&measure::Input {
        names: &names,
        cams: &cams,
        board: &board,
        poses: &boards,
        held_out: &held_out,
        graph: &graph,
        root,
        min_shared,
        square: input.spec.square,
        cols: input.spec.cols,
        home_frame: frame_ids[home],
        iterations,
        converged: outcome.converged,
        refined_intrinsics: input.refine,
        dropped,
    });
    let board_poses = solve
        .iter()
        .zip(&boards)
        .map(|(&k, pose)| BoardPose {
            frame: frame_ids[k],
            pose: *pose,
        })
        .collect();
    Ok(Round {
        cameras: cams,
        report,
        home_frame: frame_ids[home],
        board_poses,
    })
}
