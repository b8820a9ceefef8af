//! Joint centres, bones, rest pose and per-frame rotations of the
//! articulated skeleton (module doc of [`super`], steps 2 to 4).
//!
//! The joint between a parent and a child segment is the point fixed in
//! both over the frames (O'Brien et al. 2000; Kirk, O'Brien and Forsyth
//! 2005): with the parent's frame `x -> P_t x + q_t` and the child's axis
//! `o_t + s d_t`, the unknowns `(x, s)` minimize `sum_t |P_t x + q_t - o_t -
//! s d_t|^2`, one linear least-squares solve. On a segment (a line of
//! nodes) `x` is a position along its axis, `P_t = d^A_t`, `q_t = o^A_t`;
//! on the root `x` is a 3D point of the rest pose and `(P_t, q_t)` the
//! body's rigid motion (Arun et al. 1987, [`fit_rigid`]). A weak prior
//! toward the Spine node where the segments meet (the break node, or the
//! junction) keeps a joint that hardly turns (its two axes nearly the same
//! line in every frame, so any point on the line is fixed) where the
//! nodes are.

use super::joint::{classify, interpolate_unobserved, swing};
use super::segment::segment_limb;
use super::{
    ArticulateConfig, ArticulateOutput, ArticulateReport, Articulated, ArticulatedBone,
    ArticulatedFrame, JointKind, quat_to_array,
};
use crate::geometry::line_fit::{PointSums, fit_line};
use crate::geometry::{Point3, RigidTransform, Vector3, fit_rigid};
use crate::spine::Spine;
use nalgebra::{DMatrix, DVector, UnitQuaternion};
use rayon::prelude::*;

/// Total weight of the prior toward the meeting node, against the data's
/// squared residuals summed over frames (it is spread over the frames).
const PRIOR_WEIGHT: f64 = 0.25;
/// A limb's first segment whose direction in its parent's frame spreads
/// less than this (RMS, radians: 8 degrees) and less than `FUSED_RATIO`
/// times the next segment's is fused into the parent.
const FUSED_RANGE: f64 = 0.14;
/// See `FUSED_RANGE`.
const FUSED_RATIO: f64 = 0.5;

/// A segment's axis in one frame.
#[derive(Debug, Clone, Copy)]
struct Axis {
    centroid: Point3,
    direction: Vector3,
}

/// A rigid segment: nodes `first..=last` of `limb`.
#[derive(Debug, Clone)]
struct Segment {
    limb: usize,
    first: usize,
    last: usize,
    /// Its axis in every frame.
    axes: Vec<Axis>,
}

/// Limbs in an order with parents first; `None` when the parents form a
/// cycle (every limb must descend from a limb with no parent).
fn limb_order(spine: &Spine) -> Option<Vec<usize>> {
    let mut order = Vec::with_capacity(spine.limbs.len());
    let mut placed = vec![false; spine.limbs.len()];
    while order.len() < spine.limbs.len() {
        let before = order.len();
        for l in &spine.limbs {
            if !placed[l.id] && l.parent.is_none_or(|p| placed[p]) {
                placed[l.id] = true;
                order.push(l.id);
            }
        }
        if order.len() == before {
            return None;
        }
    }
    Some(order)
}

fn node(spine: &Spine, t: usize, limb: usize, i: usize) -> Point3 {
    Point3::from(spine.poses[t].limbs[limb].nodes[i])
}

/// Frames where every limb in `limbs` was observed; all frames if none.
fn frames_observing(spine: &Spine, limbs: &[usize]) -> Vec<usize> {
    let seen: Vec<usize> = (0..spine.poses.len())
        .filter(|&t| limbs.iter().all(|&l| spine.poses[t].limbs[l].observed))
        .collect();
    if seen.is_empty() {
        (0..spine.poses.len()).collect()
    } else {
        seen
    }
}

/// A bone's world frame in every frame: rotation from the rest pose and
/// head position.
struct BoneFrames {
    rotation: Vec<UnitQuaternion<f64>>,
    head: Vec<Point3>,
}

/// The joint of a child segment with its parent bone (module doc): the
/// offset `c` (rest-pose axes) from the parent's head such that `head_p(t)
/// + G_p(t) c` lies on the child's axis `o_t + s d_t` in every frame of
/// `frames`. With `along = Some(dir)`, `c = x dir` (a point on the parent's
/// axis, one unknown); otherwise `c` is a free 3D point. Returns `(c, s)`.
fn solve_joint(
    parent: &BoneFrames,
    along: Option<Vector3>,
    child: &[Axis],
    prior: &[Point3],
    frames: &[usize],
) -> (Vector3, f64) {
    let m = if along.is_some() { 2 } else { 4 };
    let mut normal = DMatrix::<f64>::zeros(m, m);
    let mut rhs = DVector::<f64>::zeros(m);
    let w = PRIOR_WEIGHT / frames.len().max(1) as f64;
    for &t in frames {
        let g = parent.rotation[t].to_rotation_matrix();
        let p: DMatrix<f64> = match along {
            Some(d) => DMatrix::from_column_slice(3, 1, (g * d).as_slice()),
            None => DMatrix::from_column_slice(3, 3, g.matrix().as_slice()),
        };
        let q = parent.head[t].coords;
        let c = child[t];
        let mut a = DMatrix::<f64>::zeros(3, m);
        a.view_mut((0, 0), (3, m - 1)).copy_from(&p);
        a.view_mut((0, m - 1), (3, 1)).copy_from(&(-c.direction));
        let b = c.centroid.coords - q;
        normal += a.transpose() * &a;
        rhs += a.transpose() * DVector::from_column_slice(b.as_slice());
        // The prior: both sides' points near the meeting node.
        let k = prior[t].coords;
        let pt = p.transpose();
        let mut pp = normal.view_mut((0, 0), (m - 1, m - 1));
        pp += &pt * &p * w;
        let pr = &pt * DVector::from_column_slice((k - q).as_slice()) * w;
        let mut top = rhs.rows_mut(0, m - 1);
        top += pr;
        normal[(m - 1, m - 1)] += w;
        rhs[m - 1] += w * c.direction.dot(&(k - c.centroid.coords));
    }
    let z = normal
        .clone()
        .cholesky()
        .map(|ch| ch.solve(&rhs))
        .or_else(|| normal.lu().solve(&rhs))
        .unwrap_or_else(|| DVector::zeros(m));
    let offset = match along {
        Some(d) => d * z[0],
        None => Vector3::new(z[0], z[1], z[2]),
    };
    (offset, z[m - 1])
}

/// Distance from `p` to the segment `a`-`b`.
fn to_segment(p: &Point3, a: &Point3, b: &Point3) -> f64 {
    let d = b - a;
    let t = if d.norm_squared() > 0.0 {
        ((p - a).dot(&d) / d.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + d * t - p).norm()
}

/// The articulated skeleton of a checked, non-empty Spine. `None` when the
/// limbs' parents form a cycle.
pub(super) fn fit(spine: &Spine, config: &ArticulateConfig) -> Option<ArticulateOutput> {
    let order = limb_order(spine)?;
    let t_count = spine.poses.len();
    let mut report = ArticulateReport::default();
    // 1. Rigid segments of every limb, from its observed frames.
    let breaks: Vec<Vec<usize>> = (0..spine.limbs.len())
        .into_par_iter()
        .map(|l| {
            let frames: Vec<Vec<Point3>> = frames_observing(spine, &[l])
                .into_iter()
                .map(|t| {
                    spine.poses[t].limbs[l]
                        .nodes
                        .iter()
                        .map(|p| Point3::from(*p))
                        .collect()
                })
                .collect();
            segment_limb(&frames, config)
        })
        .collect();
    // Segments in limb order (parents first), each with its axis per frame.
    let mut segments: Vec<Segment> = Vec::new();
    let mut limb_segments: Vec<Vec<usize>> = vec![Vec::new(); spine.limbs.len()];
    for &l in &order {
        for w in breaks[l].windows(2) {
            limb_segments[l].push(segments.len());
            segments.push(Segment {
                limb: l,
                first: w[0],
                last: w[1],
                axes: Vec::new(),
            });
        }
    }
    segments.par_iter_mut().for_each(|s| {
        s.axes = (0..t_count)
            .map(|t| {
                // The first node and a break at the end are where the
                // joints are, on the neighbour's line as much as on this
                // one's: left out of the axis when enough nodes remain.
                let n = spine.limbs[s.limb].samples;
                let mut first = s.first;
                let mut last = s.last;
                if last - first >= 3 {
                    first += 1;
                }
                if last + 1 < n && last - first >= 2 {
                    last -= 1;
                }
                let pts: Vec<Point3> = (first..=last).map(|i| node(spine, t, s.limb, i)).collect();
                let fit = fit_line(&PointSums::of(&pts), &(pts[pts.len() - 1] - pts[0]));
                Axis {
                    centroid: fit.centroid,
                    direction: fit.direction,
                }
            })
            .collect();
    });
    // 2. The rest frame: the most limbs observed, nearest the middle.
    let observed_count = |t: usize| spine.poses[t].limbs.iter().filter(|l| l.observed).count();
    let most = (0..t_count).map(observed_count).max().unwrap_or(0);
    let middle = t_count / 2;
    let rest = (0..t_count)
        .filter(|&t| observed_count(t) == most)
        .min_by_key(|&t| t.abs_diff(middle))
        .unwrap_or(0);
    // 3. The root: the rigid motion of the root limbs' first segments.
    let root_limbs: Vec<usize> = spine
        .limbs
        .iter()
        .filter(|l| l.parent.is_none())
        .map(|l| l.id)
        .collect();
    let root_points = |t: usize, limbs: &[usize]| -> Vec<Point3> {
        limbs
            .iter()
            .flat_map(|&l| {
                let s = &segments[limb_segments[l][0]];
                (s.first..=s.last).map(move |i| node(spine, t, l, i))
            })
            .collect()
    };
    let root_rest: Point3 = Point3::from(
        root_limbs
            .iter()
            .map(|&l| node(spine, rest, l, 0).coords)
            .sum::<Vector3>()
            / root_limbs.len().max(1) as f64,
    );
    let root_observed: Vec<bool> = (0..t_count)
        .map(|t| root_limbs.iter().any(|&l| spine.poses[t].limbs[l].observed))
        .collect();
    let fit_root = |limbs: &[usize]| -> Vec<RigidTransform> {
        (0..t_count)
            .into_par_iter()
            .map(|t| {
                let seen: Vec<usize> = limbs
                    .iter()
                    .copied()
                    .filter(|&l| spine.poses[t].limbs[l].observed)
                    .collect();
                let use_limbs = if seen.is_empty() { limbs } else { &seen };
                fit_rigid(&root_points(rest, use_limbs), &root_points(t, use_limbs))
                    .map(|f| f.transform)
                    .unwrap_or_default()
            })
            .collect()
    };
    // The body is what does not move in the body's frame: fit once with
    // every root limb's first segment, then again with only those that
    // stay put in it (at least the two stillest), so a limb swinging from
    // the root junction does not turn the root.
    let mut root_motion = fit_root(&root_limbs);
    if root_limbs.len() > 2 {
        let mut ranges: Vec<(f64, usize)> = root_limbs
            .iter()
            .map(|&l| {
                let s = &segments[limb_segments[l][0]];
                let dirs: Vec<Vector3> = frames_observing(spine, &[l])
                    .iter()
                    .map(|&t| root_motion[t].rotation.inverse() * s.axes[t].direction)
                    .collect();
                (classify(&dirs).2, l)
            })
            .collect();
        ranges.sort_by(|a, b| a.0.total_cmp(&b.0));
        let still: Vec<usize> = ranges
            .iter()
            .enumerate()
            .filter(|(i, (r, _))| *i < 2 || *r < FUSED_RANGE)
            .map(|(_, (_, l))| *l)
            .collect();
        if still.len() < root_limbs.len() {
            root_motion = fit_root(&still);
        }
    }
    // 4. Bones, parents first: each segment's joint with its parent bone
    // (solved against the parent's world frame over the frames), its rest
    // pose and its world frame in every frame. A limb's first segment that
    // does not turn relative to its parent (the part of a limb inside the
    // body, from the junction to where the limb really hangs) is fused
    // into the parent: the next segment's joint is then a 3D point of the
    // parent's frame.
    let mut bones: Vec<ArticulatedBone> = vec![ArticulatedBone {
        name: "root".into(),
        parent: None,
        limb: None,
        nodes: [0, 0],
        length: 0.0,
        head: root_rest.coords.into(),
        direction: [0.0, 0.0, 1.0],
        joint: JointKind::Free,
        axis: None,
        range_deg: 0.0,
    }];
    let root_rotation: Vec<UnitQuaternion<f64>> = root_motion
        .iter()
        .map(|m| UnitQuaternion::from_rotation_matrix(&m.rotation))
        .collect();
    let mut world: Vec<BoneFrames> = vec![BoneFrames {
        rotation: root_rotation.clone(),
        head: root_motion.iter().map(|m| m.apply(&root_rest)).collect(),
    }];
    let mut local: Vec<Vec<UnitQuaternion<f64>>> = vec![root_rotation];
    // The segment each bone was fitted to (`None` for the root), and the
    // last bone of each limb.
    let mut bone_segment: Vec<Option<usize>> = vec![None];
    let mut last_bone: Vec<usize> = vec![0; spine.limbs.len()];
    for &l in &order {
        let segs = &limb_segments[l];
        let mut parent = spine.limbs[l].parent.map_or(0, |p| last_bone[p]);
        let mut full = parent == 0;
        let mut from = 0;
        if segs.len() >= 2 {
            let frames = frames_observing(spine, &[l]);
            let range = |s: usize| {
                let dirs: Vec<Vector3> = frames
                    .iter()
                    .map(|&t| world[parent].rotation[t].inverse() * segments[s].axes[t].direction)
                    .collect();
                classify(&dirs).2
            };
            let (first, next) = (range(segs[0]), range(segs[1]));
            if first < FUSED_RANGE && first < FUSED_RATIO * next {
                from = 1;
                full = true;
            }
        }
        for (k, &s) in segs.iter().enumerate().skip(from) {
            let seg = &segments[s];
            let frames = match bones[parent].limb {
                Some(pl) if pl != l => frames_observing(spine, &[l, pl]),
                _ => frames_observing(spine, &[l]),
            };
            let prior: Vec<Point3> = (0..t_count).map(|t| node(spine, t, l, seg.first)).collect();
            let parent_dir = Vector3::from(bones[parent].direction);
            let (offset, _) = solve_joint(
                &world[parent],
                if full { None } else { Some(parent_dir) },
                &seg.axes,
                &prior,
                &frames,
            );
            if !full && k > from {
                // The joint sits on the previous bone of this limb, at its
                // tail: its length.
                bones[parent].length = offset.dot(&parent_dir);
            }
            let rest_dir = seg.axes[rest].direction;
            let head_rest = Point3::from(bones[parent].head) + offset;
            let mut rotation = Vec::with_capacity(t_count);
            let mut head = Vec::with_capacity(t_count);
            let mut turn = Vec::with_capacity(t_count);
            for t in 0..t_count {
                let g = world[parent].rotation[t];
                let q = swing(&rest_dir, &(g.inverse() * seg.axes[t].direction));
                head.push(world[parent].head[t] + g * offset);
                rotation.push(g * q);
                turn.push(q);
            }
            // Until a next bone says otherwise, the bone ends at the
            // segment's distal node along its axis (mean over the observed
            // frames): the tip of a tip limb, the junction of a body limb.
            let length = {
                let frames = frames_observing(spine, &[l]);
                frames
                    .iter()
                    .map(|&t| (node(spine, t, l, seg.last) - head[t]).dot(&seg.axes[t].direction))
                    .sum::<f64>()
                    / frames.len() as f64
            };
            let first = if k == from {
                segments[segs[0]].first
            } else {
                seg.first
            };
            bones.push(ArticulatedBone {
                name: format!("LIMB{l:02}_BONE{:02}", k - from),
                parent: Some(parent),
                limb: Some(l),
                nodes: [first, seg.last],
                length,
                head: head_rest.coords.into(),
                direction: rest_dir.into(),
                joint: JointKind::Ball,
                axis: None,
                range_deg: 0.0,
            });
            world.push(BoneFrames { rotation, head });
            local.push(turn);
            bone_segment.push(Some(s));
            parent = bones.len() - 1;
            full = false;
        }
        last_bone[l] = bones.len() - 1;
    }
    // Bone lengths squeezed to nothing by their joints (a degenerate fit).
    for b in 1..bones.len() {
        let Some(s) = bone_segment[b] else { continue };
        let seg = &segments[s];
        let span =
            (node(spine, rest, seg.limb, seg.last) - node(spine, rest, seg.limb, seg.first)).norm();
        if bones[b].length.is_nan() || bones[b].length <= 0.1 * span {
            report.warnings.push(format!(
                "{}: its joints came {:.4} apart on a segment {:.4} long; the bone is given a tenth of the segment",
                bones[b].name, bones[b].length, span
            ));
            bones[b].length = 0.1 * span;
        }
    }
    // 5. Rotations per frame, and interpolation where a limb was not
    // observed: its bones' rotations between the nearest observed frames
    // (by session frame index), the root's where no root limb was seen.
    let mut rotations: Vec<Vec<UnitQuaternion<f64>>> = (0..t_count)
        .map(|t| local.iter().map(|q| q[t]).collect())
        .collect();
    let mut bone_observed: Vec<Vec<bool>> = vec![vec![true; bones.len()]; t_count];
    for (t, row) in bone_observed.iter_mut().enumerate() {
        row[0] = root_observed[t];
        for (b, bone) in bones.iter().enumerate().skip(1) {
            row[b] = bone.limb.is_none_or(|l| spine.poses[t].limbs[l].observed);
        }
    }
    for b in 0..bones.len() {
        interpolate_unobserved(spine, &mut rotations, &bone_observed, b);
    }
    // 6. Joint kinds from the spread of the bones' directions in their
    // parents' frames.
    for b in 1..bones.len() {
        let rest_dir = Vector3::from(bones[b].direction);
        let frames = frames_observing(spine, &[bones[b].limb.unwrap_or(0)]);
        let dirs: Vec<Vector3> = frames.iter().map(|&t| rotations[t][b] * rest_dir).collect();
        let (kind, axis, range) = classify(&dirs);
        let parent_dir = Vector3::from(bones[bones[b].parent.unwrap_or(0)].direction);
        bones[b].joint = kind;
        bones[b].axis = axis.map(|a| {
            let bend = parent_dir.cross(&rest_dir);
            if a.dot(&bend) < 0.0 { -a } else { a }.into()
        });
        bones[b].range_deg = range.to_degrees();
    }
    let frames: Vec<ArticulatedFrame> = (0..t_count)
        .map(|t| ArticulatedFrame {
            frame: spine.poses[t].frame,
            root_position: root_motion[t].apply(&root_rest).coords.into(),
            rotations: rotations[t].iter().map(quat_to_array).collect(),
            residual: 0.0,
            observed: spine.poses[t].limbs.iter().map(|l| l.observed).collect(),
        })
        .collect();
    let mut articulated = Articulated {
        format: super::ARTICULATED_FORMAT.into(),
        units: spine.units.clone(),
        fps: spine.fps,
        rest_frame: spine.poses[rest].frame,
        bones,
        frames,
    };
    // 7. Residuals: observed nodes to their bones.
    let residuals: Vec<f64> = (0..t_count)
        .into_par_iter()
        .map(|t| residual(spine, &articulated, &segments, &bone_segment, t))
        .collect();
    for (f, r) in articulated.frames.iter_mut().zip(residuals) {
        f.residual = r;
    }
    report.bones = articulated.bones.len();
    report.hinges = articulated
        .bones
        .iter()
        .filter(|b| b.joint == JointKind::Hinge)
        .count();
    report.balls = articulated
        .bones
        .iter()
        .filter(|b| b.joint == JointKind::Ball)
        .count();
    report.mean_residual =
        articulated.frames.iter().map(|f| f.residual).sum::<f64>() / t_count as f64;
    report.interpolated = spine
        .poses
        .iter()
        .flat_map(|p| &p.limbs)
        .filter(|l| !l.observed)
        .count();
    Some(ArticulateOutput {
        articulated,
        report,
    })
}

/// RMS distance of frame `t`'s observed Spine nodes (all nodes if none
/// was observed) from the bones fitted to their segments (the nodes of a
/// segment fused into its parent are not counted).
fn residual(
    spine: &Spine,
    art: &Articulated,
    segments: &[Segment],
    bone_segment: &[Option<usize>],
    t: usize,
) -> f64 {
    let pose = art.world_pose(t);
    let any = spine.poses[t].limbs.iter().any(|l| l.observed);
    let (mut sum, mut count) = (0.0, 0usize);
    for (b, s) in bone_segment.iter().enumerate() {
        let Some(seg) = s.map(|s| &segments[s]) else {
            continue;
        };
        if any && !spine.poses[t].limbs[seg.limb].observed {
            continue;
        }
        let bp = pose[b];
        // A break node belongs to the later segment (its joint).
        let last = if seg.last + 1 == spine.limbs[seg.limb].samples {
            seg.last
        } else {
            seg.last - 1
        };
        for i in seg.first..=last.max(seg.first) {
            let d = to_segment(&node(spine, t, seg.limb, i), &bp.head, &bp.tail);
            sum += d * d;
            count += 1;
        }
    }
    if count == 0 {
        0.0
    } else {
        (sum / count as f64).sqrt()
    }
}
