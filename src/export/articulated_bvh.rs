//! BVH (BioVision hierarchy) export of the articulated skeleton
//! ([`Articulated`], `articulated.json`): a joint per bone, the bones' tree
//! as the hierarchy.
//!
//! - `ROOT root` is the root joint (bone 0) with the six channels
//!   `Xposition Yposition Zposition Zrotation Xrotation Yrotation`: its
//!   world position (`OFFSET` zero) and orientation per frame.
//! - Every other bone is `JOINT <name>` (`LIMB03_BONE01`) with three
//!   rotation channels `Zrotation Xrotation Yrotation`; its `OFFSET` is its
//!   rest head minus its parent's (world axes of the rest pose), so the
//!   offset of a bone's next bone along the limb is exactly the parent's
//!   constant length; a bone with no children ends in an `End Site` at its
//!   tail (direction times length).
//! - The rest pose (all rotations zero) is `articulated.json`'s; a joint's
//!   channels are its rotation relative to its parent
//!   (`Rz(a) Rx(b) Ry(c)`, degrees), so the bones keep their lengths in
//!   every frame by construction.
//! - Coordinates are the session's world frame (z up) and units: in
//!   Blender, import with "Up: Z, Forward: Y".

use super::ExportError;
use super::bvh::zxy_degrees;
use crate::articulate::{Articulated, quat_from_array};
use crate::geometry::Vector3;
use std::fmt::Write;

/// The articulated skeleton as BVH text (see the module doc). Refuses a
/// skeleton with no frames or no bones.
pub fn articulated_to_bvh(art: &Articulated) -> Result<String, ExportError> {
    if art.frames.is_empty() || art.bones.is_empty() {
        return Err(ExportError::Unsupported {
            format: "bvh",
            what: format!(
                "the articulated skeleton has {} bones and {} frames",
                art.bones.len(),
                art.frames.len()
            ),
        });
    }
    let mut text = String::from("HIERARCHY\nROOT root\n{\n\tOFFSET 0.000000 0.000000 0.000000\n");
    text.push_str("\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n");
    let mut order = Vec::new();
    write_children(art, 0, 1, &mut text, &mut order);
    if !art.bones.iter().any(|b| b.parent == Some(0)) {
        text.push_str("\tEnd Site\n\t{\n\t\tOFFSET 0.000000 0.000000 0.000000\n\t}\n");
    }
    text.push_str("}\n");
    let _ = writeln!(text, "MOTION\nFrames: {}", art.frames.len());
    let _ = writeln!(text, "Frame Time: {:.8}", 1.0 / art.fps);
    for f in &art.frames {
        let p = f.root_position;
        let mut line = format!("{:.6} {:.6} {:.6}", p[0], p[1], p[2]);
        for &b in std::iter::once(&0).chain(&order) {
            let r = quat_from_array(f.rotations[b]).to_rotation_matrix();
            let [a, x, y] = zxy_degrees(r.matrix());
            let _ = write!(line, " {a:.6} {x:.6} {y:.6}");
        }
        text.push_str(&line);
        text.push('\n');
    }
    Ok(text)
}

/// Write the joints of the bones whose parent is `parent`, `depth` tabs in.
fn write_children(
    art: &Articulated,
    parent: usize,
    depth: usize,
    text: &mut String,
    order: &mut Vec<usize>,
) {
    for (b, bone) in art.bones.iter().enumerate() {
        if bone.parent != Some(parent) {
            continue;
        }
        let tabs = "\t".repeat(depth);
        let o = Vector3::from(bone.head) - Vector3::from(art.bones[parent].head);
        let _ = writeln!(text, "{tabs}JOINT {}\n{tabs}{{", bone.name);
        let _ = writeln!(text, "{tabs}\tOFFSET {:.6} {:.6} {:.6}", o.x, o.y, o.z);
        let _ = writeln!(text, "{tabs}\tCHANNELS 3 Zrotation Xrotation Yrotation");
        order.push(b);
        if art.bones.iter().any(|c| c.parent == Some(b)) {
            write_children(art, b, depth + 1, text, order);
        } else {
            let e = Vector3::from(bone.direction) * bone.length;
            let _ = writeln!(
                text,
                "{tabs}\tEnd Site\n{tabs}\t{{\n{tabs}\t\tOFFSET {:.6} {:.6} {:.6}\n{tabs}\t}}",
                e.x, e.y, e.z
            );
        }
        let _ = writeln!(text, "{tabs}}}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::articulate::{ArticulateConfig, articulate};
    use crate::export::bvh::tests::read;
    use crate::source::synthetic::creature::{Creature, CreatureKind};
    use crate::spine::synthetic::{TruthSkeletonOptions, truth_skeleton};
    use crate::spine::{SpineConfig, build_spine};

    #[test]
    fn the_bvh_joints_land_on_the_articulated_joints_and_keep_their_lengths() {
        let creature = Creature::new(CreatureKind::Quadruped, 1.0).unwrap();
        let skeletons: Vec<_> = (0..30)
            .map(|f| {
                truth_skeleton(
                    &creature.pose(f as f64 / 30.0),
                    f,
                    &TruthSkeletonOptions::noisy(3),
                )
                .skeleton
            })
            .collect();
        let spine = build_spine(&skeletons, 30.0, "m", &SpineConfig::default())
            .unwrap()
            .spine;
        let art = articulate(&spine, &ArticulateConfig::default())
            .unwrap()
            .articulated;
        let text = articulated_to_bvh(&art).unwrap();
        let (joints, positions) = read(&text);
        assert_eq!(joints.len(), art.bones.len(), "a joint per bone");
        assert_eq!(positions.len(), art.frames.len());
        for (k, frame) in positions.iter().enumerate() {
            let pose = art.world_pose(k);
            for (j, joint) in joints.iter().enumerate() {
                let b = art.bones.iter().position(|b| b.name == joint.name).unwrap();
                let d = (frame[j] - pose[b].head.coords).norm();
                assert!(d < 1e-5, "frame {k} joint {}: {d} off", joint.name);
                // Constant length: the distance to the parent joint is the
                // rest offset's in every frame.
                if let Some(p) = joint.parent {
                    let len = (frame[j] - frame[p]).norm();
                    assert!((len - joint.offset.norm()).abs() < 1e-5);
                }
            }
        }
    }
}
