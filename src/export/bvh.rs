//! BVH (BioVision hierarchy) export of a Spine: a joint per Spine node,
//! following the graph G.
//!
//! - `ROOT root` sits at the root junction (node 0 of the first limb that
//!   starts there) and carries the six channels `Xposition Yposition
//!   Zposition Zrotation Xrotation Yrotation`; its rotation is the identity.
//! - Limb `L` is the chain `LIMB<L>_NODE00 .. LIMB<L>_NODE<n-1>` (three
//!   rotation channels each, `Zrotation Xrotation Yrotation`). `NODE00`
//!   hangs from the root (a limb with `parent: null`) or from the last node
//!   of its parent limb, at the offset between them in the first frame
//!   (zero where they coincide); `NODEk` hangs from `NODE(k-1)` at the
//!   first frame's offset between the two Spine nodes. A limb with no
//!   children ends in an `End Site` one last segment beyond its tip.
//! - Rest pose = the first frame. Joint `k` turns in frame t by the rotation
//!   taking its first-frame bone frame to frame t's: the bone frame has its
//!   central axis along the segment to the next node and v1 from the node
//!   frame, so segment directions and the node frames' twist are exact;
//!   bone lengths are the first frame's (BVH has fixed offsets), so a limb
//!   that stretches later is drawn at its first length.
//! - Coordinates are the Spine's world frame (z up) and units: in Blender,
//!   import with "Up: Z, Forward: Y" and scale to taste.
//! - `Zrotation Xrotation Yrotation` means the local rotation is
//!   `Rz(a) Rx(b) Ry(c)`, angles in degrees, as BVH readers compose them.

use super::{ExportError, bone_frame, check_exportable, check_parents_first, node_name};
use crate::geometry::Vector3;
use crate::spine::Spine;
use nalgebra::Matrix3;
use std::fmt::Write;

/// Decompose `r = Rz(a) Rx(b) Ry(c)` into `(a, b, c)` in degrees.
pub fn zxy_degrees(r: &Matrix3<f64>) -> [f64; 3] {
    let b = r[(2, 1)].clamp(-1.0, 1.0).asin();
    let (a, c) = if b.cos() > 1e-9 {
        ((-r[(0, 1)]).atan2(r[(1, 1)]), (-r[(2, 0)]).atan2(r[(2, 2)]))
    } else {
        // Gimbal lock: put the whole turn about z.
        (r[(1, 0)].atan2(r[(0, 0)]), 0.0)
    };
    [a.to_degrees(), b.to_degrees(), c.to_degrees()]
}

/// `Rz(a) Rx(b) Ry(c)` from degrees (the inverse of [`zxy_degrees`]).
pub fn zxy_matrix(angles: [f64; 3]) -> Matrix3<f64> {
    let [a, b, c] = angles.map(f64::to_radians);
    let rz = Matrix3::new(a.cos(), -a.sin(), 0.0, a.sin(), a.cos(), 0.0, 0.0, 0.0, 1.0);
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, b.cos(), -b.sin(), 0.0, b.sin(), b.cos());
    let ry = Matrix3::new(c.cos(), 0.0, c.sin(), 0.0, 1.0, 0.0, -c.sin(), 0.0, c.cos());
    rz * rx * ry
}

/// The Spine as BVH text (see the module doc). Refuses a Spine with no
/// poses or no limbs, or a limb whose parent comes after it.
pub fn to_bvh(spine: &Spine) -> Result<String, ExportError> {
    check_exportable(spine, "bvh")?;
    check_parents_first(spine, "bvh")?;
    let first = &spine.poses[0];
    let root_limb = spine
        .limbs
        .iter()
        .find(|l| l.parent.is_none())
        .map_or(0, |l| l.id);
    let root_at = |pose: &crate::spine::SpinePose| Vector3::from(pose.limbs[root_limb].nodes[0]);
    let root0 = root_at(first);
    let mut text = String::from("HIERARCHY\nROOT root\n{\n");
    let fmt3 = |v: Vector3| format!("{:.6} {:.6} {:.6}", v.x, v.y, v.z);
    let _ = writeln!(text, "\tOFFSET {}", fmt3(Vector3::zeros()));
    text.push_str("\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n");
    // Joints in output order: (limb, node, parent joint or None for root).
    let mut order: Vec<(usize, usize)> = Vec::new();
    write_children(spine, None, root0, 1, &mut text, &mut order);
    text.push_str("}\n");
    // Motion.
    let _ = writeln!(text, "MOTION\nFrames: {}", spine.poses.len());
    let _ = writeln!(text, "Frame Time: {:.8}", 1.0 / spine.fps);
    let rest: Vec<Vec<Matrix3<f64>>> = spine
        .limbs
        .iter()
        .map(|l| {
            let lp = &first.limbs[l.id];
            (0..lp.nodes.len())
                .map(|i| bone_frame(&lp.nodes, lp.frames.as_ref(), i))
                .collect()
        })
        .collect();
    for pose in &spine.poses {
        // Global rotations: current bone frame times the rest one's inverse.
        let global: Vec<Vec<Matrix3<f64>>> = spine
            .limbs
            .iter()
            .map(|l| {
                let lp = &pose.limbs[l.id];
                (0..lp.nodes.len())
                    .map(|i| {
                        bone_frame(&lp.nodes, lp.frames.as_ref(), i) * rest[l.id][i].transpose()
                    })
                    .collect()
            })
            .collect();
        let mut line = fmt3(root_at(pose));
        line.push_str(" 0.000000 0.000000 0.000000");
        for &(limb, node) in &order {
            let parent = if node > 0 {
                global[limb][node - 1]
            } else {
                match spine.limbs[limb].parent {
                    Some(p) => *global[p].last().unwrap_or(&Matrix3::identity()),
                    None => Matrix3::identity(),
                }
            };
            let local = parent.transpose() * global[limb][node];
            let [a, b, c] = zxy_degrees(&local);
            let _ = write!(line, " {a:.6} {b:.6} {c:.6}");
        }
        text.push_str(&line);
        text.push('\n');
    }
    Ok(text)
}

/// Write the joints of the limbs hanging from `parent` (a limb's last node,
/// or the root) at first-frame position `at`, indented `depth` tabs.
fn write_children(
    spine: &Spine,
    parent: Option<usize>,
    at: Vector3,
    depth: usize,
    text: &mut String,
    order: &mut Vec<(usize, usize)>,
) {
    let first = &spine.poses[0];
    for limb in spine.limbs.iter().filter(|l| l.parent == parent) {
        let nodes = &first.limbs[limb.id].nodes;
        let mut prev = at;
        for (i, p) in nodes.iter().enumerate() {
            let tabs = "\t".repeat(depth + i);
            let p = Vector3::from(*p);
            let _ = writeln!(text, "{tabs}JOINT {}", node_name(limb.id, i));
            let _ = writeln!(text, "{tabs}{{");
            let o = p - prev;
            let _ = writeln!(text, "{tabs}\tOFFSET {:.6} {:.6} {:.6}", o.x, o.y, o.z);
            let _ = writeln!(text, "{tabs}\tCHANNELS 3 Zrotation Xrotation Yrotation");
            order.push((limb.id, i));
            prev = p;
        }
        let last = depth + nodes.len();
        let has_children = spine.limbs.iter().any(|c| c.parent == Some(limb.id));
        if has_children {
            write_children(spine, Some(limb.id), prev, last, text, order);
        } else {
            let n = nodes.len();
            let end = if n >= 2 {
                Vector3::from(nodes[n - 1]) - Vector3::from(nodes[n - 2])
            } else {
                Vector3::zeros()
            };
            let tabs = "\t".repeat(last);
            let _ = writeln!(
                text,
                "{tabs}End Site\n{tabs}{{\n{tabs}\tOFFSET {:.6} {:.6} {:.6}\n{tabs}}}",
                end.x, end.y, end.z
            );
        }
        for i in (0..nodes.len()).rev() {
            let _ = writeln!(text, "{}}}", "\t".repeat(depth + i));
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::source::synthetic::creature::{Creature, CreatureKind};
    use crate::spine::synthetic::{TruthSkeletonOptions, truth_skeleton};
    use crate::spine::{SpineConfig, build_spine};

    /// A BVH joint as a reader sees it.
    pub(crate) struct Joint {
        pub(crate) name: String,
        pub(crate) parent: Option<usize>,
        pub(crate) offset: Vector3,
        pub(crate) channels: Vec<String>,
    }

    /// A minimal BVH reader: the hierarchy, then per frame the world
    /// position of every joint by forward kinematics (channel order as
    /// listed, rotations composed left to right).
    pub(crate) fn read(text: &str) -> (Vec<Joint>, Vec<Vec<Vector3>>) {
        let mut tokens = text.split_whitespace().peekable();
        let mut joints: Vec<Joint> = Vec::new();
        let mut stack: Vec<Option<usize>> = Vec::new();
        let mut current: Option<usize> = None;
        let mut end_site = false;
        while let Some(t) = tokens.next() {
            match t {
                "ROOT" | "JOINT" => {
                    let name = tokens.next().unwrap().to_string();
                    joints.push(Joint {
                        name,
                        parent: current,
                        offset: Vector3::zeros(),
                        channels: vec![],
                    });
                    end_site = false;
                }
                "End" => {
                    tokens.next();
                    end_site = true;
                }
                "{" => {
                    stack.push(current);
                    if !end_site {
                        current = Some(joints.len() - 1);
                    }
                }
                "}" => {
                    current = stack.pop().unwrap();
                    end_site = false;
                }
                "OFFSET" => {
                    let v: Vec<f64> = (0..3)
                        .map(|_| tokens.next().unwrap().parse().unwrap())
                        .collect();
                    if !end_site {
                        joints.last_mut().unwrap().offset = Vector3::new(v[0], v[1], v[2]);
                    }
                }
                "CHANNELS" => {
                    let n: usize = tokens.next().unwrap().parse().unwrap();
                    joints.last_mut().unwrap().channels =
                        (0..n).map(|_| tokens.next().unwrap().to_string()).collect();
                }
                "MOTION" => break,
                _ => {}
            }
        }
        assert_eq!(tokens.next(), Some("Frames:"));
        let frames: usize = tokens.next().unwrap().parse().unwrap();
        assert_eq!(
            (tokens.next(), tokens.next()),
            (Some("Frame"), Some("Time:"))
        );
        tokens.next();
        let mut out = Vec::new();
        for _ in 0..frames {
            let mut pos = vec![Vector3::zeros(); joints.len()];
            let mut rot = vec![Matrix3::identity(); joints.len()];
            for (j, joint) in joints.iter().enumerate() {
                let mut local_t = joint.offset;
                let mut local_r = Matrix3::identity();
                for c in &joint.channels {
                    let v: f64 = tokens.next().unwrap().parse().unwrap();
                    match c.as_str() {
                        "Xposition" => local_t.x = v,
                        "Yposition" => local_t.y = v,
                        "Zposition" => local_t.z = v,
                        "Xrotation" => local_r *= zxy_matrix([0.0, v, 0.0]),
                        "Yrotation" => local_r *= zxy_matrix([0.0, 0.0, v]),
                        "Zrotation" => local_r *= zxy_matrix([v, 0.0, 0.0]),
                        _ => panic!("channel {c}"),
                    }
                }
                match joint.parent {
                    None => {
                        pos[j] = local_t;
                        rot[j] = local_r;
                    }
                    Some(p) => {
                        pos[j] = pos[p] + rot[p] * local_t;
                        rot[j] = rot[p] * local_r;
                    }
                }
            }
            out.push(pos);
        }
        assert!(tokens.next().is_none(), "values left over");
        (joints, out)
    }

    #[test]
    fn euler_angles_round_trip() {
        for angles in [
            [10.0, 20.0, 30.0],
            [-170.0, 45.0, 100.0],
            [0.0, -89.0, 5.0],
            [33.0, 0.0, -120.0],
        ] {
            let r = zxy_matrix(angles);
            let back = zxy_degrees(&r);
            assert!(
                (zxy_matrix(back) - r).norm() < 1e-9,
                "{angles:?} -> {back:?}"
            );
        }
        // Gimbal lock still reproduces the rotation.
        let r = zxy_matrix([30.0, 90.0, 20.0]);
        assert!((zxy_matrix(zxy_degrees(&r)) - r).norm() < 1e-6);
    }

    #[test]
    fn the_bvh_hierarchy_follows_g_and_its_joints_land_on_the_spine_nodes() {
        let creature = Creature::new(CreatureKind::Quadruped, 1.0).unwrap();
        let skeletons: Vec<_> = (0..20)
            .map(|f| {
                truth_skeleton(
                    &creature.pose(f as f64 / 30.0),
                    f,
                    &TruthSkeletonOptions::default(),
                )
                .skeleton
            })
            .collect();
        let spine = build_spine(&skeletons, 30.0, "m", &SpineConfig::default())
            .unwrap()
            .spine;
        let text = to_bvh(&spine).unwrap();
        let (joints, positions) = read(&text);
        // A root and a joint per Spine node.
        let nodes: usize = spine.limbs.iter().map(|l| l.samples).sum();
        assert_eq!(joints.len(), 1 + nodes);
        assert_eq!(positions.len(), spine.poses.len());
        let index = |name: &str| joints.iter().position(|j| j.name == name).unwrap();
        // Each limb's first joint hangs from the root or its parent limb's last node.
        for l in &spine.limbs {
            let first = index(&node_name(l.id, 0));
            let expected = match l.parent {
                None => 0,
                Some(p) => index(&node_name(p, spine.limbs[p].samples - 1)),
            };
            assert_eq!(joints[first].parent, Some(expected), "limb {}", l.id);
        }
        // Joints land on the nodes: exactly in the first (rest) frame, and
        // within the change of bone lengths later.
        let size = creature.rest_bounds().diagonal();
        let mut worst: f64 = 0.0;
        for (k, pose) in spine.poses.iter().enumerate() {
            for lp in &pose.limbs {
                for (i, p) in lp.nodes.iter().enumerate() {
                    let d = (positions[k][index(&node_name(lp.id, i))] - Vector3::from(*p)).norm();
                    if k == 0 {
                        assert!(d < 1e-5, "rest frame: joint off its node by {d}");
                    }
                    worst = worst.max(d / size);
                }
            }
        }
        assert!(
            worst < 0.02,
            "a joint is {:.2}% of the size off its node",
            100.0 * worst
        );
    }

    #[test]
    fn an_empty_spine_is_refused() {
        let spine = Spine {
            format: crate::spine::SPINE_FORMAT.into(),
            units: "m".into(),
            fps: 30.0,
            frame_indices: vec![],
            tip_counts: vec![],
            limbs: vec![],
            poses: vec![],
        };
        assert!(to_bvh(&spine).unwrap_err().to_string().contains("no poses"));
    }
}
