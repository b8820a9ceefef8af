//! Tip correspondence over time (thesis 3.3, made to scale): identities are
//! propagated frame to frame, forward and then backward from the reference
//! frame, by an optimal assignment ([`assign_gated`], the Hungarian method,
//! O(n^3) in the tip count instead of the thesis' n! permutations) of each
//! frame's tips to predicted tip positions, limbs compared as chains (a tip
//! is close to a track when it is near the predicted tip or on the distal
//! part of the track's limb chain, or the other way round: a leg whose
//! foot the carving lost is the same leg); the assignment is then checked
//! against the least-squares rigid alignment (Arun et al. 1987) of the
//! tracked limbs' body-frame references and replaced by the rigid one when
//! that explains the frame much better (a swap after a gap). Tips left over
//! start candidate limbs; missing tips leave their limb unobserved.
//! [`count::consolidate`] then joins and culls the candidates.
//!
//! A limb's prediction is its own constant-velocity motion while it was seen
//! in the last `max_gap` frames, otherwise its body-frame reference moved by
//! the body's rigid motion (the fit of the other tips), so a tucked arm is
//! found again where the body carries it.

use super::assign::assign_gated;
use super::count::{self, Candidate};
use super::limbs::{FrameTree, MAX_LIMBS, limb_distance};
use super::{SpineConfig, SpineReport};
use crate::geometry::{Point3, RigidTransform, Vector3, fit_rigid};

/// The rigid assignment replaces the temporal one when its rigid residual
/// is below this fraction of the temporal one's.
const REPAIR_FACTOR: f64 = 0.5;
/// Body-frame references are running means over at most this many
/// observations (older ones fade, so slow drift of the subject's shape is
/// followed).
const REFERENCE_WINDOW: usize = 30;
/// Weight of the newest velocity estimate (exponential smoothing).
const VELOCITY_WEIGHT: f64 = 0.5;
/// A tip's limb chain ([`FrameTree::tip_chain`]) is followed inward for at
/// most this fraction of the subject's size.
const CHAIN_LENGTH: f64 = 0.75;
/// A tip is on a limb chain within this many limb radii (the median ring
/// radius of its own chain; no chain matching without radii).
const CHAIN_RADII: f64 = 3.0;
/// The tips of a sequence with their limbs identified.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracking {
    /// Per frame, per tip (skeleton `tips` order): the tip limb label
    /// (`0..k`), `None` where the tip was culled or not matched.
    pub labels: Vec<Vec<Option<usize>>>,
    /// Number of tip limbs K.
    pub k: usize,
    /// Per frame: the body's rigid motion from the reference frame's body
    /// frame to this frame (world coordinates).
    pub body: Vec<RigidTransform>,
    /// The subject's size the gates are relative to, session units.
    pub size: f64,
}

#[derive(Debug, Clone)]
struct Track {
    canonical: Point3,
    references: usize,
    /// Body-frame tip position in each frame it was seen in.
    seen: Vec<Option<Point3>>,
    /// Last observation in the current pass: (frame index, position).
    last: Option<(usize, Point3)>,
    velocity: Option<Vector3>,
    /// The limb chain of the last observation, body frame.
    chain: Vec<Point3>,
}

/// Median of the frames' sizes (frames with at least two nodes); 1 when
/// none has any extent.
fn subject_size(trees: &[FrameTree]) -> f64 {
    let mut sizes: Vec<f64> = trees.iter().map(|t| t.size).filter(|s| *s > 0.0).collect();
    if sizes.is_empty() {
        return 1.0;
    }
    sizes.sort_by(f64::total_cmp);
    sizes[sizes.len() / 2]
}

/// Sum over tracks of the squared rigid residual of an assignment, each
/// capped at `cap^2`, an unmatched track costing `cap^2`.
fn rigid_score(
    tracks: &[Track],
    tips: &[Point3],
    a: &[Option<usize>],
    cap: f64,
) -> (f64, Option<RigidTransform>) {
    let (src, dst): (Vec<Point3>, Vec<Point3>) = a
        .iter()
        .enumerate()
        .filter_map(|(j, i)| i.map(|i| (tracks[j].canonical, tips[i])))
        .unzip();
    if src.len() < 3 {
        return (f64::INFINITY, None);
    }
    let Some(fit) = fit_rigid(&src, &dst) else {
        return (f64::INFINITY, None);
    };
    let score = a
        .iter()
        .enumerate()
        .map(|(j, i)| match i {
            Some(i) => (fit.transform.apply(&tracks[j].canonical) - tips[*i])
                .norm_squared()
                .min(cap * cap),
            None => cap * cap,
        })
        .sum();
    (score, Some(fit.transform))
}

/// The body's motion from the matched pairs: the rigid fit with three or
/// more, otherwise `previous` shifted so the matched tips' centroids agree.
fn body_motion(
    tracks: &[Track],
    tips: &[Point3],
    a: &[Option<usize>],
    previous: &RigidTransform,
) -> RigidTransform {
    let (src, dst): (Vec<Point3>, Vec<Point3>) = a
        .iter()
        .enumerate()
        .filter_map(|(j, i)| i.map(|i| (tracks[j].canonical, tips[i])))
        .unzip();
    if src.len() >= 3
        && let Some(fit) = fit_rigid(&src, &dst)
    {
        return fit.transform;
    }
    if src.is_empty() {
        return *previous;
    }
    let n = src.len() as f64;
    let moved: Vector3 = src
        .iter()
        .map(|p| previous.apply(p).coords)
        .sum::<Vector3>()
        / n;
    let target: Vector3 = dst.iter().map(|p| p.coords).sum::<Vector3>() / n;
    RigidTransform::new(previous.rotation, previous.translation + (target - moved))
}

/// One pass over `order` (frame indices, starting next to the reference).
#[allow(clippy::too_many_arguments)]
fn pass(
    trees: &[FrameTree],
    order: impl Iterator<Item = usize>,
    usable: &[bool],
    tracks: &mut Vec<Track>,
    assigned: &mut [Vec<Option<usize>>],
    body: &mut [RigidTransform],
    start_body: RigidTransform,
    config: &SpineConfig,
    size: f64,
) {
    let frames = trees.len();
    let mut prev_body = start_body;
    for k in order {
        if !usable[k] {
            body[k] = prev_body;
            continue;
        }
        let tree = &trees[k];
        let frame = tree.frame as f64;
        let tips: Vec<Point3> = (0..tree.tips.len()).map(|t| tree.tip_point(t)).collect();
        let chains: Vec<Vec<Point3>> = (0..tree.tips.len())
            .map(|t| tree.tip_chain(t, CHAIN_LENGTH * size))
            .collect();
        let reach: Vec<f64> = (0..tree.tips.len())
            .map(|t| CHAIN_RADII * tree.chain_radius(t, CHAIN_LENGTH * size))
            .collect();
        // Temporal predictions, or rigid ones for limbs unseen too long;
        // limbs compared as chains, so a tip that moved along its own limb
        // (a foot lost or found again) is not taken for another limb.
        let (rows, cols) = (tracks.len(), tips.len());
        let mut costs = vec![0.0; rows * cols];
        let mut along_chain = vec![false; rows * cols];
        for (j, track) in tracks.iter().enumerate() {
            let (pred, gate, recent) = match track.last {
                Some((f, p)) if (frame - trees[f].frame as f64).abs() <= config.max_gap as f64 => {
                    let dt = frame - trees[f].frame as f64;
                    let v = track.velocity.unwrap_or_else(Vector3::zeros);
                    (p + v * dt, config.gate * size, true)
                }
                _ => (
                    prev_body.apply(&nearest_seen(&track.seen, k).unwrap_or(track.canonical)),
                    config.reacquire_gate * size,
                    false,
                ),
            };
            // A chain is only as good as it is recent: a limb found again
            // after a gap is matched by its tip, as the thesis does.
            let pred_chain: Vec<Point3> = if recent {
                track.chain.iter().map(|p| prev_body.apply(p)).collect()
            } else {
                Vec::new()
            };
            for (i, x) in tips.iter().enumerate() {
                let tip = (x - pred).norm();
                // On the chain means within a few limb radii of it: a tip
                // beside a limb (a bump, a neighbour) is not on it.
                let on_chain = if recent {
                    limb_distance(x, &chains[i], &pred, &pred_chain)
                } else {
                    f64::INFINITY
                };
                let d = if on_chain < reach[i] { on_chain } else { tip };
                costs[j * cols + i] = d / gate;
                along_chain[j * cols + i] = d < tip;
            }
        }
        let mut a = assign_gated(rows, cols, &costs, 1.0);
        // Verify against the rigid alignment of the references; repair.
        let cap = config.reacquire_gate * size;
        let (score, fit) = rigid_score(tracks, &tips, &a, cap);
        let guess = fit.unwrap_or(prev_body);
        let mut rigid_costs = vec![0.0; rows * cols];
        for (j, track) in tracks.iter().enumerate() {
            let pred = guess.apply(&track.canonical);
            for (i, x) in tips.iter().enumerate() {
                rigid_costs[j * cols + i] = (x - pred).norm() / cap;
            }
        }
        let b = assign_gated(rows, cols, &rigid_costs, 1.0);
        if b != a {
            let (score_b, _) = rigid_score(tracks, &tips, &b, cap);
            if score_b < REPAIR_FACTOR * score {
                tracing::debug!(
                    "spine: frame {}: rigid alignment repaired the tip assignment",
                    tree.frame
                );
                a = b;
            }
        }
        let motion = body_motion(tracks, &tips, &a, &prev_body);
        let inverse = motion.inverse();
        let mut tip_used = vec![false; cols];
        for (j, i) in a.iter().enumerate() {
            let Some(i) = *i else { continue };
            tip_used[i] = true;
            let track = &mut tracks[j];
            let x = tips[i];
            if let Some((f, p)) = track.last {
                let dt = frame - trees[f].frame as f64;
                // A tip that moved along its limb (a foot lost or found)
                // says nothing of the limb's velocity.
                if along_chain[j * cols + i] {
                    track.velocity = None;
                } else if dt != 0.0 && dt.abs() <= config.max_gap as f64 {
                    let v = (x - p) / dt;
                    track.velocity = Some(match track.velocity {
                        Some(old) => old * (1.0 - VELOCITY_WEIGHT) + v * VELOCITY_WEIGHT,
                        None => v,
                    });
                } else {
                    track.velocity = None;
                }
            }
            track.last = Some((k, x));
            track.chain = chains[i].iter().map(|p| inverse.apply(p)).collect();
            let c = inverse.apply(&x);
            track.seen[k] = Some(c);
            track.references += 1;
            let w = 1.0 / track.references.min(REFERENCE_WINDOW) as f64;
            track.canonical += (c - track.canonical) * w;
            assigned[k][i] = Some(j);
        }
        for (i, x) in tips.iter().enumerate() {
            if tip_used[i] {
                continue;
            }
            let mut seen = vec![None; frames];
            seen[k] = Some(inverse.apply(x));
            assigned[k][i] = Some(tracks.len());
            tracks.push(Track {
                canonical: inverse.apply(x),
                references: 1,
                seen,
                last: Some((k, *x)),
                velocity: None,
                chain: chains[i].iter().map(|p| inverse.apply(p)).collect(),
            });
        }
        body[k] = motion;
        prev_body = motion;
    }
}

/// Identify the limb of every tip of `trees` (see the module doc), filling
/// the count decisions of `report`. The trees must not all be tipless.
pub fn track(trees: &[FrameTree], config: &SpineConfig, report: &mut SpineReport) -> Tracking {
    let frames = trees.len();
    let size = subject_size(trees);
    let counts: Vec<usize> = trees.iter().map(|t| t.tips.len()).collect();
    let usable: Vec<bool> = counts.iter().map(|&c| c <= config.max_tips).collect();
    for (k, t) in trees.iter().enumerate() {
        if !usable[k] {
            report.skipped_frames.push(t.frame);
            report.warnings.push(format!(
                "frame {}: {} tips, more than max_tips = {}: not matched, its limbs are interpolated",
                t.frame, counts[k], config.max_tips
            ));
        }
    }
    let (mode, ties) = count::tip_count_mode(&counts, &usable).unwrap_or((0, Vec::new()));
    if !ties.is_empty() {
        report.warnings.push(format!(
            "the mode of |E_t| is tied between {ties:?} and {mode} tips: {mode} taken"
        ));
    }
    let masked: Vec<usize> = (0..frames)
        .map(|k| if usable[k] { counts[k] } else { usize::MAX })
        .collect();
    let reference = count::reference_frame(&masked, mode).unwrap_or(0);
    report.mode = mode;
    report.mode_ties = ties;
    report.reference_frame = trees[reference].frame;

    let mut tracks: Vec<Track> = Vec::new();
    let mut assigned: Vec<Vec<Option<usize>>> =
        trees.iter().map(|t| vec![None; t.tips.len()]).collect();
    let mut body = vec![RigidTransform::identity(); frames];
    if usable[reference] {
        for (t, slot) in assigned[reference].iter_mut().enumerate() {
            let x = trees[reference].tip_point(t);
            let mut seen = vec![None; frames];
            seen[reference] = Some(x);
            *slot = Some(tracks.len());
            tracks.push(Track {
                canonical: x,
                references: 1,
                seen,
                last: Some((reference, x)),
                velocity: None,
                chain: trees[reference].tip_chain(t, CHAIN_LENGTH * size),
            });
        }
    }
    pass(
        trees,
        reference + 1..frames,
        &usable,
        &mut tracks,
        &mut assigned,
        &mut body,
        RigidTransform::identity(),
        config,
        size,
    );
    // The backward pass starts again from the reference observations.
    for tr in tracks.iter_mut() {
        tr.last = None;
        tr.velocity = None;
    }
    for (t, j) in assigned_reference(&assigned, reference) {
        tracks[j].last = Some((reference, trees[reference].tip_point(t)));
        tracks[j].chain = trees[reference].tip_chain(t, CHAIN_LENGTH * size);
    }
    pass(
        trees,
        (0..reference).rev(),
        &usable,
        &mut tracks,
        &mut assigned,
        &mut body,
        RigidTransform::identity(),
        config,
        size,
    );
    // A lost limb matched for a moment, far from any other sighting, is
    // more likely a stray tip than the limb: drop such blips.
    let mut candidates: Vec<Candidate> = tracks
        .iter()
        .map(|t| Candidate {
            canonical: t.canonical,
            chain: t.chain.clone(),
            observed: t.seen.iter().map(Option::is_some).collect(),
        })
        .collect();
    for (j, cand) in candidates.iter_mut().enumerate() {
        for k in count::drop_blips(&mut cand.observed, config.min_run, config.max_gap) {
            for slot in assigned[k].iter_mut() {
                if *slot == Some(j) {
                    *slot = None;
                }
            }
        }
    }
    if tracing::enabled!(tracing::Level::DEBUG) {
        for (j, cand) in candidates.iter().enumerate() {
            let seen: String = cand
                .observed
                .iter()
                .map(|&o| if o { '#' } else { '.' })
                .collect();
            tracing::debug!(candidate = j, %seen, "limb candidate");
        }
    }
    let c = count::consolidate(
        &candidates,
        config.reacquire_gate * size,
        config.min_run,
        config.max_gap,
        MAX_LIMBS,
    );
    for &(j, k) in &c.dropped {
        for slot in assigned[k].iter_mut() {
            if *slot == Some(j) {
                *slot = None;
            }
        }
    }
    if tracks.len() > MAX_LIMBS && c.kept == MAX_LIMBS {
        report.warnings.push(format!(
            "more than {MAX_LIMBS} consistent limbs: the {MAX_LIMBS} most observed are kept"
        ));
    }
    report.limbs_with_tips = c.kept;
    report.culled_candidates = c.culled;
    report.joined_candidates = c.joined;
    let labels = assigned
        .iter()
        .map(|frame| frame.iter().map(|j| j.and_then(|j| c.label[j])).collect())
        .collect();
    Tracking {
        labels,
        k: c.kept,
        body,
        size,
    }
}

/// The body-frame position of the sighting nearest in time to frame `k`.
fn nearest_seen(seen: &[Option<Point3>], k: usize) -> Option<Point3> {
    (1..seen.len()).find_map(|d| {
        let before = k.checked_sub(d).and_then(|i| seen[i]);
        before.or_else(|| seen.get(k + d).copied().flatten())
    })
}

/// `(tip, track)` pairs of the reference frame.
fn assigned_reference(assigned: &[Vec<Option<usize>>], reference: usize) -> Vec<(usize, usize)> {
    assigned[reference]
        .iter()
        .enumerate()
        .filter_map(|(t, j)| j.map(|j| (t, j)))
        .collect()
}
