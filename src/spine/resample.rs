//! Spine nodes (thesis 3.4): each limb of G, found in a frame as the tree
//! path between the images of its end points, is resampled by arc length to
//! `samples` nodes; frames where it is not seen (its tip missing, tucked, or
//! its end points merged) get nodes interpolated between the nearest frames
//! that saw it, in the body frame (moved with the body's rigid motion), and
//! `observed: false`. Node frames follow docs/FORMATS.md: the central axis is the
//! distal tangent, and v1 is carried along the limb, and from each frame to
//! the next, by the least rotation (parallel transport), so frames neither
//! flip nor spin where rings are round.

use super::correspond::Tracking;
use super::graph::{SingleGraph, tip_nodes};
use super::limbs::FrameTree;
use super::{LimbPose, SpineConfig, SpinePose, SpineReport};
use crate::geometry::basis::perpendicular_pair;
use crate::geometry::{Point3, Vector3};

/// `points` resampled to `n >= 2` points evenly spaced in arc length, both
/// ends included. `None` when the polyline has no length.
pub fn resample_polyline(points: &[Point3], n: usize) -> Option<Vec<Point3>> {
    let mut cumulative = Vec::with_capacity(points.len());
    let mut total = 0.0;
    for (i, p) in points.iter().enumerate() {
        if i > 0 {
            total += (p - points[i - 1]).norm();
        }
        cumulative.push(total);
    }
    if total.is_nan() || total <= 0.0 || n < 2 {
        return None;
    }
    let mut out = Vec::with_capacity(n);
    let mut seg = 0;
    for j in 0..n {
        let s = total * j as f64 / (n - 1) as f64;
        while seg + 2 < points.len() && cumulative[seg + 1] < s {
            seg += 1;
        }
        let len = cumulative[seg + 1] - cumulative[seg];
        let t = if len > 0.0 {
            ((s - cumulative[seg]) / len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push(points[seg] + (points[seg + 1] - points[seg]) * t);
    }
    *out.last_mut()? = *points.last()?;
    Some(out)
}

/// `v` carried from a frame with axis `from` to one with axis `to` by the
/// least rotation, made exactly perpendicular to `to` and unit.
pub fn transport(v: &Vector3, from: &Vector3, to: &Vector3) -> Vector3 {
    // Rodrigues' formula about from x to (unit axes assumed); nalgebra's
    // rotation_between takes acos of a dot that rounding can push past 1.
    let axis = from.cross(to);
    let s = axis.norm();
    let c = from.dot(to).clamp(-1.0, 1.0);
    let rotated = if s > 1e-12 {
        let k = axis / s;
        v * c + k.cross(v) * s + k * (k.dot(v) * (1.0 - c))
    } else {
        *v
    };
    (rotated - to * rotated.dot(to))
        .try_normalize(1e-9)
        .unwrap_or_else(|| perpendicular_pair(to).0)
}

/// Unit distal tangents of a resampled limb (central differences, one-sided
/// at the ends); a zero tangent repeats the previous one (or +z).
fn tangents(nodes: &[Point3]) -> Vec<Vector3> {
    let n = nodes.len();
    let mut out: Vec<Vector3> = Vec::with_capacity(n);
    for i in 0..n {
        let d = nodes[(i + 1).min(n - 1)] - nodes[i.saturating_sub(1)];
        let t = d
            .try_normalize(1e-12)
            .unwrap_or_else(|| out.last().copied().unwrap_or_else(Vector3::z));
        out.push(t);
    }
    out
}

/// Node frames of one limb over all frames (rows v1, v2, v1 x v2 = the
/// tangent); `nodes[k]` is the limb's nodes in frame `k`.
pub fn node_frames(nodes: &[Vec<Point3>]) -> Vec<Vec<[[f64; 3]; 3]>> {
    let mut previous: Option<(Vector3, Vector3)> = None; // first node's (v1, tangent)
    nodes
        .iter()
        .map(|limb| {
            let ts = tangents(limb);
            let mut v1 = match previous {
                Some((v, t)) => transport(&v, &t, &ts[0]),
                None => perpendicular_pair(&ts[0]).0,
            };
            previous = Some((v1, ts[0]));
            let mut out = Vec::with_capacity(limb.len());
            for i in 0..limb.len() {
                if i > 0 {
                    v1 = transport(&v1, &ts[i - 1], &ts[i]);
                }
                let t = ts[i];
                let v2 = t.cross(&v1);
                out.push([[v1.x, v1.y, v1.z], [v2.x, v2.y, v2.z], [t.x, t.y, t.z]]);
            }
            out
        })
        .collect()
}

/// The poses of every frame, and each tip's Spine limb (see the module
/// doc); counts interpolated limb poses in `report`.
pub fn spine_poses(
    trees: &[FrameTree],
    tracking: &Tracking,
    graph: &SingleGraph,
    config: &SpineConfig,
    report: &mut SpineReport,
) -> (Vec<SpinePose>, Vec<Vec<Option<usize>>>) {
    let frames = trees.len();
    let n = config.samples;
    // Observed nodes per limb and frame, in the body frame.
    let mut body_nodes: Vec<Vec<Option<Vec<Point3>>>> = vec![vec![None; frames]; graph.limbs.len()];
    for (f, tree) in trees.iter().enumerate() {
        let tips = tip_nodes(tree, &tracking.labels[f], tracking.k);
        let images = graph.images(tree, &tips);
        let inverse = tracking.body[f].inverse();
        for (id, limb) in graph.limbs.iter().enumerate() {
            let (Some(a), Some(b)) = (images[limb.proximal], images[limb.distal]) else {
                continue;
            };
            if a == b {
                continue;
            }
            let Some(path) = tree.path(a, b) else {
                continue;
            };
            let points: Vec<Point3> = path.iter().map(|&v| tree.nodes[v as usize]).collect();
            if let Some(r) = resample_polyline(&points, n) {
                body_nodes[id][f] = Some(r.iter().map(|p| inverse.apply(p)).collect());
            }
        }
    }
    // Interpolate the gaps, move back to the world, compute frames.
    let mut per_limb: Vec<(Vec<bool>, Vec<Vec<Point3>>)> = Vec::with_capacity(graph.limbs.len());
    for (id, seen) in body_nodes.iter().enumerate() {
        let observed: Vec<bool> = seen.iter().map(Option::is_some).collect();
        let mut world = Vec::with_capacity(frames);
        for f in 0..frames {
            let body = match &seen[f] {
                Some(b) => b.clone(),
                None => {
                    report.interpolated += 1;
                    interpolate(seen, trees, f).unwrap_or_else(|| {
                        report.warnings.push(format!(
                            "limb {id} is never seen: its nodes are placed at the body origin"
                        ));
                        vec![Point3::origin(); n]
                    })
                }
            };
            world.push(body.iter().map(|p| tracking.body[f].apply(p)).collect());
        }
        per_limb.push((observed, world));
    }
    report.warnings.dedup();
    let frames_per_limb: Vec<Vec<Vec<[[f64; 3]; 3]>>> =
        per_limb.iter().map(|(_, w)| node_frames(w)).collect();
    let poses = (0..frames)
        .map(|f| SpinePose {
            frame: trees[f].frame,
            limbs: per_limb
                .iter()
                .zip(&frames_per_limb)
                .enumerate()
                .map(|(id, ((observed, world), fr))| LimbPose {
                    id,
                    observed: observed[f],
                    nodes: world[f].iter().map(|p| [p.x, p.y, p.z]).collect(),
                    frames: Some(fr[f].clone()),
                })
                .collect(),
        })
        .collect();
    let tip_limbs = tracking
        .labels
        .iter()
        .map(|frame| frame.iter().map(|l| l.map(|l| graph.tip_limb[l])).collect())
        .collect();
    (poses, tip_limbs)
}

/// Body-frame nodes for unseen frame `f`: linear in frame index between the
/// nearest seen frames before and after, or a copy of the one seen side.
fn interpolate(seen: &[Option<Vec<Point3>>], trees: &[FrameTree], f: usize) -> Option<Vec<Point3>> {
    let before = (0..f).rev().find(|&g| seen[g].is_some());
    let after = (f + 1..seen.len()).find(|&g| seen[g].is_some());
    match (before, after) {
        (Some(b), Some(a)) => {
            let (fb, fa, ff) = (
                trees[b].frame as f64,
                trees[a].frame as f64,
                trees[f].frame as f64,
            );
            let w = (ff - fb) / (fa - fb);
            let (nb, na) = (seen[b].as_ref()?, seen[a].as_ref()?);
            Some(nb.iter().zip(na).map(|(p, q)| p + (q - p) * w).collect())
        }
        (Some(g), None) | (None, Some(g)) => seen[g].clone(),
        (None, None) => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resampling_spaces_nodes_evenly_along_the_arc() {
        // An L of legs 3 and 1: 5 nodes every 1 unit of arc.
        let l = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(3.0, 0.0, 0.0),
            Point3::new(3.0, 1.0, 0.0),
        ];
        let r = resample_polyline(&l, 5).unwrap();
        let want = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [3.0, 1.0]];
        for (p, w) in r.iter().zip(want) {
            assert!(
                (p.x - w[0]).abs() < 1e-12 && (p.y - w[1]).abs() < 1e-12,
                "{p}"
            );
        }
        // Repeated points do not disturb it; a zero-length limb has no nodes.
        let d = [l[0], l[0], l[1], l[1], l[2]];
        assert_eq!(resample_polyline(&d, 5).unwrap(), r);
        assert!(resample_polyline(&[l[0], l[0]], 5).is_none());
    }

    #[test]
    fn node_frames_are_orthonormal_point_distally_and_do_not_spin() {
        // A helix-free arc bending in a plane, over three frames that rotate
        // slightly: frames must stay right-handed, central axis distal,
        // and v1 must change only as much as the limb turns.
        let arc = |phase: f64| -> Vec<Point3> {
            (0..15)
                .map(|i| {
                    let a = phase + 0.1 * i as f64;
                    Point3::new(a.sin(), 1.0 - a.cos(), 0.2 * i as f64)
                })
                .collect()
        };
        let limb = vec![arc(0.0), arc(0.02), arc(0.04)];
        let frames = node_frames(&limb);
        for (k, f) in frames.iter().enumerate() {
            for (i, m) in f.iter().enumerate() {
                let v1 = Vector3::from(m[0]);
                let v2 = Vector3::from(m[1]);
                let t = Vector3::from(m[2]);
                assert!((v1.norm() - 1.0).abs() < 1e-9 && (v2.norm() - 1.0).abs() < 1e-9);
                assert!(v1.dot(&t).abs() < 1e-9 && v1.cross(&v2).dot(&t) > 1.0 - 1e-9);
                let next = limb[k][(i + 1).min(14)] - limb[k][i.saturating_sub(1)];
                assert!(t.dot(&next) > 0.0, "central axis must point distally");
                if i > 0 {
                    let prev = Vector3::from(f[i - 1][0]);
                    assert!(prev.dot(&v1) > 0.95, "v1 spun between nodes");
                }
            }
            if k > 0 {
                let prev = Vector3::from(frames[k - 1][0][0]);
                assert!(
                    prev.dot(&Vector3::from(f[0][0])) > 0.99,
                    "v1 spun between frames"
                );
            }
        }
    }

    #[test]
    fn transport_keeps_a_perpendicular_vector_perpendicular() {
        let v = transport(&Vector3::x(), &Vector3::z(), &Vector3::y());
        assert!((v - Vector3::x()).norm() < 1e-12);
        let v = transport(&Vector3::y(), &Vector3::z(), &Vector3::y());
        assert!((v - (-Vector3::z())).norm() < 1e-12);
        // Antiparallel axes: still a unit vector perpendicular to the new axis.
        let v = transport(&Vector3::x(), &Vector3::z(), &-Vector3::z());
        assert!(v.dot(&Vector3::z()).abs() < 1e-12 && (v.norm() - 1.0).abs() < 1e-12);
    }
}
