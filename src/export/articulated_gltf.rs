//! glTF 2.0 binary (`.glb`) export of the articulated skeleton: the bones'
//! tree as a skin-less node tree, a node per bone (`root`,
//! `LIMB<L>_BONE<k>`) at its joint, a small octahedron marking each joint.
//! One animation `articulated`: the root's translation and rotation, every
//! bone's rotation relative to its parent (each bone's translation is its
//! constant rest offset from its parent's joint, so bone lengths never
//! change). Metres, +Y up (x' = x, y' = z, z' = -y), as glTF requires.

use super::ExportError;
use super::gltf::{NodeTree, metres_per_unit, node_tree_glb, z_up_to_y_up};
use crate::articulate::{Articulated, quat_from_array};
use crate::geometry::Vector3;
use nalgebra::{Rotation3, UnitQuaternion};
use serde_json::json;

/// The articulated skeleton as a `.glb` (see the module doc). Refuses a
/// skeleton with no frames or bones, frames not in increasing order, or
/// units glTF cannot convert to metres.
pub fn articulated_to_glb(art: &Articulated) -> Result<Vec<u8>, ExportError> {
    let unsupported = |what: String| ExportError::Unsupported {
        format: "gltf",
        what,
    };
    if art.frames.is_empty() || art.bones.is_empty() {
        return Err(unsupported(format!(
            "the articulated skeleton has {} bones and {} frames",
            art.bones.len(),
            art.frames.len()
        )));
    }
    if art.frames.windows(2).any(|w| w[1].frame <= w[0].frame) {
        return Err(unsupported("frames are not in increasing order".into()));
    }
    let metres = metres_per_unit(&art.units).ok_or_else(|| {
        unsupported(format!(
            "units `{}`: expected one of m, dm, cm, mm, in, ft (glTF is in metres)",
            art.units
        ))
    })?;
    let c = Rotation3::from_matrix_unchecked(z_up_to_y_up());
    let cq = UnitQuaternion::from_rotation_matrix(&c);
    let to_y_up = |v: Vector3| {
        let w = c * v * metres;
        [w.x as f32, w.y as f32, w.z as f32]
    };
    let quat = |q: UnitQuaternion<f64>, prev: Option<&[f32; 4]>| {
        let q = cq * q * cq.inverse();
        let mut a = [q.i as f32, q.j as f32, q.k as f32, q.w as f32];
        // Keep consecutive keys in one hemisphere (linear interpolation).
        if let Some(p) = prev
            && p.iter().zip(&a).map(|(x, y)| x * y).sum::<f32>() < 0.0
        {
            a.iter_mut().for_each(|v| *v = -*v);
        }
        a
    };
    let n = art.bones.len();
    let mut translations = vec![Vec::with_capacity(art.frames.len()); n];
    let mut rotations: Vec<Vec<[f32; 4]>> = vec![Vec::with_capacity(art.frames.len()); n];
    for f in &art.frames {
        for (b, bone) in art.bones.iter().enumerate() {
            let t = match bone.parent {
                None => Vector3::from(f.root_position),
                Some(p) => Vector3::from(bone.head) - Vector3::from(art.bones[p].head),
            };
            translations[b].push(to_y_up(t));
            let q = quat(quat_from_array(f.rotations[b]), rotations[b].last());
            rotations[b].push(q);
        }
    }
    let mut lengths: Vec<f64> = art.bones.iter().skip(1).map(|b| b.length).collect();
    lengths.sort_by(|a, b| a.total_cmp(b));
    let median = lengths.get(lengths.len() / 2).copied().unwrap_or(0.01);
    let tree = NodeTree {
        names: art.bones.iter().map(|b| b.name.clone()).collect(),
        parents: art.bones.iter().map(|b| b.parent).collect(),
        animate_translation: art.bones.iter().map(|b| b.parent.is_none()).collect(),
        translations,
        rotations,
        times: art
            .frames
            .iter()
            .map(|f| (f.frame as f64 / art.fps) as f32)
            .collect(),
        radius: (0.1 * median * metres).max(1e-4) as f32,
        name: "articulated",
        generator: concat!(
            "vocap ",
            env!("CARGO_PKG_VERSION"),
            " (vocap export --format gltf)"
        ),
        extras: json!({
            "format": art.format,
            "units": art.units,
            "fps": art.fps,
            "frame_indices": art.frames.iter().map(|f| f.frame).collect::<Vec<_>>(),
            "lengths": art.bones.iter().map(|b| b.length).collect::<Vec<_>>(),
        }),
    };
    node_tree_glb(&tree)
}
