//! glTF 2.0 binary (`.glb`) export of a Spine (Khronos glTF 2.0; opens in
//! Blender, three.js, Babylon.js and every glTF viewer): a node per Spine
//! node, in the hierarchy of the graph G, animated by translation and
//! rotation channels.
//!
//! - Node 0, `root`, sits at the root junction (node 0 of the first limb
//!   with `parent: null`), unrotated; its translation is animated.
//! - Limb `L` is the chain `LIMB<L>_NODE00 .. LIMB<L>_NODE<n-1>` (the names
//!   of [`node_name`](super::node_name), as in BVH, TRC and C3D): `NODE00`
//!   is a child of `root` (a limb with `parent: null`) or of the last node
//!   of its parent limb, `NODEk` a child of `NODE(k-1)`.
//! - Each Spine node's global orientation is its node frame (columns v1,
//!   v2, v1 x v2 = local x, y, z: local z is the central axis, pointing
//!   distally), or, for a Spine without frames, the BVH bone frame (local z
//!   along the segment to the next node). Its local translation and
//!   rotation are relative to its parent, so composing the hierarchy puts
//!   every node exactly at its Spine position with its frame, in every
//!   frame. Quaternions are normalized and kept in one hemisphere from
//!   frame to frame, so linear interpolation takes the short way.
//! - One animation, `spine`, with one LINEAR sampler per channel: input =
//!   the Spine's timestamps (session frame index / fps, seconds, shared by
//!   every sampler), outputs = each node's translation and rotation per
//!   frame. The nodes' static transforms are the first frame's.
//! - Coordinates: glTF is metres, +Y up; the Spine's world is z up in its
//!   `units`, so positions are scaled to metres and turned by x' = x,
//!   y' = z, z' = -y.
//! - Each Spine node shows a small octahedron (one shared mesh, a quarter
//!   of the median first-frame node spacing across), so viewers draw the
//!   Spine; the root has none.
//!
//! The binary container: the 12-byte header (`glTF`, version 2, length),
//! a JSON chunk padded with spaces and a BIN chunk padded with zeros, both
//! to 4 bytes.

use super::{ExportError, bone_frame, check_exportable, check_parents_first, node_name};
use crate::geometry::Vector3;
use crate::spine::{LimbPose, Spine, SpinePose};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
use serde_json::{Value, json};

/// glTF component type FLOAT.
const FLOAT: u32 = 5126;
/// glTF component type UNSIGNED_SHORT.
const UNSIGNED_SHORT: u32 = 5123;
/// Buffer view target ARRAY_BUFFER (vertex attributes).
const ARRAY_BUFFER: u32 = 34962;
/// Buffer view target ELEMENT_ARRAY_BUFFER (indices).
const ELEMENT_ARRAY_BUFFER: u32 = 34963;

/// Metres per `units` (the length units sessions use), `None` if unknown.
pub fn metres_per_unit(units: &str) -> Option<f64> {
    match units {
        "m" => Some(1.0),
        "dm" => Some(0.1),
        "cm" => Some(0.01),
        "mm" => Some(0.001),
        "in" => Some(0.0254),
        "ft" => Some(0.3048),
        _ => None,
    }
}

/// The Spine's z-up world to glTF's y-up: (x, y, z) -> (x, z, -y).
pub(crate) fn z_up_to_y_up() -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0)
}

/// The global orientation of node `i` of a limb in the Spine's world: its
/// node frame (rows v1, v2, v3 become columns), made orthonormal, or the
/// bone frame where the limb has no frames or the frame is degenerate.
fn node_orientation(lp: &LimbPose, i: usize) -> Matrix3<f64> {
    let from_frame = lp.frames.as_ref().and_then(|f| {
        let v1 = Vector3::from(f.get(i)?[0]).try_normalize(1e-9)?;
        let v2 = Vector3::from(f[i][1]);
        let v2 = (v2 - v1 * v1.dot(&v2)).try_normalize(1e-9)?;
        Some(Matrix3::from_columns(&[v1, v2, v1.cross(&v2)]))
    });
    from_frame.unwrap_or_else(|| bone_frame(&lp.nodes, lp.frames.as_ref(), i))
}

/// A glTF node of the export: the root or a Spine node, with its parent.
struct Joint {
    name: String,
    /// `None` for the root; otherwise (limb, node).
    spine_node: Option<(usize, usize)>,
    /// Index of the parent joint (`None` for the root).
    parent: Option<usize>,
}

/// The joints of `spine` in output order: the root, then each limb's
/// nodes in id order (parents come first: [`check_parents_first`]).
fn joints(spine: &Spine) -> Vec<Joint> {
    let mut joints = vec![Joint {
        name: "root".into(),
        spine_node: None,
        parent: None,
    }];
    let mut first_of = vec![0usize; spine.limbs.len()];
    for l in &spine.limbs {
        first_of[l.id] = joints.len();
        for i in 0..l.samples {
            let parent = if i > 0 {
                joints.len() - 1
            } else {
                match l.parent {
                    None => 0,
                    Some(p) => first_of[p] + spine.limbs[p].samples - 1,
                }
            };
            joints.push(Joint {
                name: node_name(l.id, i),
                spine_node: Some((l.id, i)),
                parent: Some(parent),
            });
        }
    }
    joints
}

/// Global position (glTF world, metres) and orientation of every joint in
/// one pose.
fn globals(
    pose: &SpinePose,
    joints: &[Joint],
    root_limb: usize,
    metres: f64,
) -> Vec<(Vector3, Matrix3<f64>)> {
    let c = z_up_to_y_up();
    joints
        .iter()
        .map(|j| match j.spine_node {
            None => (
                c * Vector3::from(pose.limbs[root_limb].nodes[0]) * metres,
                Matrix3::identity(),
            ),
            Some((l, i)) => {
                let lp = &pose.limbs[l];
                (
                    c * Vector3::from(lp.nodes[i]) * metres,
                    c * node_orientation(lp, i),
                )
            }
        })
        .collect()
}

/// The Spine as a glTF 2.0 binary (see the module doc). Refuses a Spine
/// with no poses or limbs, limbs whose parents come after them, poses not
/// in increasing frame order, or units that are not a known length.
pub fn to_glb(spine: &Spine) -> Result<Vec<u8>, ExportError> {
    check_exportable(spine, "gltf")?;
    check_parents_first(spine, "gltf")?;
    let unsupported = |what: String| ExportError::Unsupported {
        format: "gltf",
        what,
    };
    if spine.poses.windows(2).any(|w| w[1].frame <= w[0].frame) {
        return Err(unsupported(
            "pose frames are not in increasing order".into(),
        ));
    }
    if !(spine.fps.is_finite() && spine.fps > 0.0) {
        return Err(unsupported(format!("fps {} is not positive", spine.fps)));
    }
    let metres = metres_per_unit(&spine.units).ok_or_else(|| {
        unsupported(format!(
            "units `{}`: expected one of m, dm, cm, mm, in, ft (glTF is in metres)",
            spine.units
        ))
    })?;
    let root_limb = spine
        .limbs
        .iter()
        .find(|l| l.parent.is_none())
        .map_or(0, |l| l.id);
    let joints = joints(spine);
    let frames = spine.poses.len();

    // Local translation and rotation of every joint in every frame.
    let mut translations = vec![Vec::with_capacity(frames); joints.len()];
    let mut rotations: Vec<Vec<[f32; 4]>> = vec![Vec::with_capacity(frames); joints.len()];
    for pose in &spine.poses {
        let g = globals(pose, &joints, root_limb, metres);
        for (j, joint) in joints.iter().enumerate() {
            let (t, r) = match joint.parent {
                None => (g[j].0, Matrix3::identity()),
                Some(p) => {
                    let (pp, pr) = g[p];
                    (pr.transpose() * (g[j].0 - pp), pr.transpose() * g[j].1)
                }
            };
            // r is a product of orthonormal frames: convert it directly
            // (Shepperd's method; an iterative projection can stall near
            // half turns).
            let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
            let mut q = [q.i as f32, q.j as f32, q.k as f32, q.w as f32];
            let norm = q.iter().map(|v| v * v).sum::<f32>().sqrt();
            q.iter_mut().for_each(|v| *v /= norm);
            if let Some(prev) = rotations[j].last() {
                let dot: f32 = prev.iter().zip(&q).map(|(a, b)| a * b).sum();
                if dot < 0.0 {
                    q.iter_mut().for_each(|v| *v = -*v);
                }
            }
            translations[j].push([t.x as f32, t.y as f32, t.z as f32]);
            rotations[j].push(q);
        }
    }

    let tree = NodeTree {
        names: joints.iter().map(|j| j.name.clone()).collect(),
        parents: joints.iter().map(|j| j.parent).collect(),
        animate_translation: vec![true; joints.len()],
        translations,
        rotations,
        times: spine
            .poses
            .iter()
            .map(|p| (p.frame as f64 / spine.fps) as f32)
            .collect(),
        radius: marker_radius(spine, metres) as f32,
        name: "spine",
        generator: concat!(
            "vocap ",
            env!("CARGO_PKG_VERSION"),
            " (vocap export --format gltf-nodes)"
        ),
        extras: json!({
            "format": spine.format,
            "units": spine.units,
            "fps": spine.fps,
            "frame_indices": spine.frame_indices,
        }),
    };
    node_tree_glb(&tree)
}

/// A tree of animated nodes, what [`node_tree_glb`] writes: glTF axes (+Y
/// up) and metres, local transforms relative to the parent node.
pub(crate) struct NodeTree {
    /// Node names.
    pub names: Vec<String>,
    /// Parent of each node (parents first; node 0 the one root).
    pub parents: Vec<Option<usize>>,
    /// Per node, per frame: local translation.
    pub translations: Vec<Vec<[f32; 3]>>,
    /// Per node, per frame: local rotation `[x, y, z, w]`.
    pub rotations: Vec<Vec<[f32; 4]>>,
    /// Per node: whether its translation is animated (else it is the first
    /// frame's, constant); the root's rotation is always animated when
    /// this is true for it.
    pub animate_translation: Vec<bool>,
    /// Time of each frame, seconds.
    pub times: Vec<f32>,
    /// Radius of the octahedron drawn at every node but the root, metres.
    pub radius: f32,
    /// Scene and animation name.
    pub name: &'static str,
    /// `asset.generator`.
    pub generator: &'static str,
    /// `extras.vocap`.
    pub extras: Value,
}

/// The `.glb` of a node tree: a node per entry, the octahedron mesh at each
/// non-root node, one animation with a rotation channel per node (the root's
/// too when its translation is animated) and a translation channel where
/// asked.
pub(crate) fn node_tree_glb(tree: &NodeTree) -> Result<Vec<u8>, ExportError> {
    let unsupported = |what: String| ExportError::Unsupported {
        format: "gltf",
        what,
    };
    let frames = tree.times.len();
    let translations = &tree.translations;
    let rotations = &tree.rotations;
    let mut bin = Binary::default();
    let mut accessors: Vec<Value> = Vec::new();
    // The marker mesh: an octahedron.
    let radius = tree.radius;
    let vertices: Vec<[f32; 3]> = vec![
        [radius, 0.0, 0.0],
        [-radius, 0.0, 0.0],
        [0.0, radius, 0.0],
        [0.0, -radius, 0.0],
        [0.0, 0.0, radius],
        [0.0, 0.0, -radius],
    ];
    let indices: [u16; 24] = [
        0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5,
    ];
    // Views: 0 the mesh's vertices, 1 its indices, 2 the animation data.
    const ANIMATION_VIEW: usize = 2;
    let vertex_view = bin.view(vertices.iter().flatten().copied(), Some(ARRAY_BUFFER));
    let index_view = bin.view_u16(&indices, ELEMENT_ARRAY_BUFFER);
    accessors.push(json!({
        "bufferView": vertex_view, "byteOffset": 0, "componentType": FLOAT,
        "count": vertices.len(), "type": "VEC3",
        "min": [-radius, -radius, -radius], "max": [radius, radius, radius],
    }));
    accessors.push(json!({
        "bufferView": index_view, "byteOffset": 0, "componentType": UNSIGNED_SHORT,
        "count": indices.len(), "type": "SCALAR",
    }));

    // Animation data: one view, accessors at offsets into it.
    let mut animation = Vec::new();
    let times = &tree.times;
    animation.extend_from_slice(times);
    let time_accessor = accessors.len();
    accessors.push(json!({
        "bufferView": ANIMATION_VIEW, "byteOffset": 0, "componentType": FLOAT,
        "count": frames, "type": "SCALAR",
        "min": [times[0]], "max": [times[frames - 1]],
    }));
    let mut channels = Vec::new();
    let mut samplers = Vec::new();
    for j in 0..tree.names.len() {
        let mut outputs: Vec<(&str, &str, usize)> = Vec::new();
        if tree.animate_translation[j] {
            let offset = 4 * animation.len();
            animation.extend(translations[j].iter().flatten());
            outputs.push(("translation", "VEC3", offset));
        }
        if tree.parents[j].is_some() || tree.rotations[j].iter().any(|q| q != &[0.0, 0.0, 0.0, 1.0])
        {
            let offset = 4 * animation.len();
            animation.extend(rotations[j].iter().flatten());
            outputs.push(("rotation", "VEC4", offset));
        }
        for (path, kind, offset) in outputs {
            let accessor = accessors.len();
            accessors.push(json!({
                "bufferView": ANIMATION_VIEW, "byteOffset": offset, "componentType": FLOAT,
                "count": frames, "type": kind,
            }));
            channels.push(json!({
                "sampler": samplers.len(),
                "target": {"node": j, "path": path},
            }));
            samplers.push(json!({
                "input": time_accessor, "output": accessor, "interpolation": "LINEAR",
            }));
        }
    }
    let animation_view = bin.view(animation.iter().copied(), None);
    debug_assert_eq!(animation_view, ANIMATION_VIEW);

    let count = tree.names.len();
    let nodes: Vec<Value> = (0..count)
        .map(|j| {
            let children: Vec<usize> = (0..count).filter(|&c| tree.parents[c] == Some(j)).collect();
            let mut node = json!({
                "name": tree.names[j],
                "translation": translations[j][0],
                "rotation": rotations[j][0],
            });
            if tree.parents[j].is_some() {
                node["mesh"] = json!(0);
            }
            if !children.is_empty() {
                node["children"] = json!(children);
            }
            node
        })
        .collect();
    let document = json!({
        "asset": {
            "version": "2.0",
            "generator": tree.generator,
        },
        "scene": 0,
        "scenes": [{"name": tree.name, "nodes": [0]}],
        "nodes": nodes,
        "meshes": [{
            "name": "marker",
            "primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "mode": 4}],
        }],
        "animations": [{"name": tree.name, "channels": channels, "samplers": samplers}],
        "accessors": accessors,
        "bufferViews": bin.views,
        "buffers": [{"byteLength": bin.bytes.len()}],
        "extras": {"vocap": tree.extras},
    });
    let json_text = serde_json::to_vec(&document).map_err(|e| unsupported(e.to_string()))?;
    Ok(glb(json_text, bin.bytes))
}

/// A quarter of the median distance between consecutive Spine nodes in the
/// first frame, metres (a hundredth of a metre-scaled unit if all coincide).
fn marker_radius(spine: &Spine, metres: f64) -> f64 {
    let mut gaps: Vec<f64> = spine.poses[0]
        .limbs
        .iter()
        .flat_map(|lp| {
            lp.nodes
                .windows(2)
                .map(|w| (Vector3::from(w[1]) - Vector3::from(w[0])).norm())
        })
        .filter(|d| *d > 0.0)
        .collect();
    if gaps.is_empty() {
        return 0.01;
    }
    gaps.sort_by(f64::total_cmp);
    0.25 * gaps[gaps.len() / 2] * metres
}

/// The BIN chunk being filled, and its buffer views.
#[derive(Default)]
struct Binary {
    bytes: Vec<u8>,
    views: Vec<Value>,
}

impl Binary {
    /// Append floats as a new buffer view (4-byte aligned); its index.
    fn view(&mut self, values: impl Iterator<Item = f32>, target: Option<u32>) -> usize {
        let start = self.bytes.len();
        for v in values {
            self.bytes.extend_from_slice(&v.to_le_bytes());
        }
        self.push_view(start, target)
    }

    /// Append 16-bit indices as a new buffer view; its index.
    fn view_u16(&mut self, values: &[u16], target: u32) -> usize {
        let start = self.bytes.len();
        for v in values {
            self.bytes.extend_from_slice(&v.to_le_bytes());
        }
        self.push_view(start, Some(target))
    }

    fn push_view(&mut self, start: usize, target: Option<u32>) -> usize {
        let mut view = json!({
            "buffer": 0, "byteOffset": start, "byteLength": self.bytes.len() - start,
        });
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        self.bytes.resize(self.bytes.len().div_ceil(4) * 4, 0);
        self.views.push(view);
        self.views.len() - 1
    }
}

/// The GLB container around a JSON document and its binary buffer.
fn glb(mut json_text: Vec<u8>, mut bin: Vec<u8>) -> Vec<u8> {
    json_text.resize(json_text.len().div_ceil(4) * 4, b' ');
    bin.resize(bin.len().div_ceil(4) * 4, 0);
    let total = 12 + 8 + json_text.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json_text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json_text);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::c3d::tests::starfish_spine;

    /// The JSON document and BIN chunk of a GLB, checking the container.
    fn open(glb: &[u8]) -> (Value, Vec<u8>) {
        let word = |at: usize| u32::from_le_bytes(glb[at..at + 4].try_into().unwrap()) as usize;
        assert_eq!(&glb[..4], b"glTF");
        assert_eq!(word(4), 2, "version 2");
        assert_eq!(word(8), glb.len(), "length in the header");
        let json_len = word(12);
        assert_eq!(&glb[16..20], b"JSON");
        assert_eq!(json_len % 4, 0);
        let doc: Value = serde_json::from_slice(&glb[20..20 + json_len]).unwrap();
        let at = 20 + json_len;
        assert_eq!(&glb[at + 4..at + 8], b"BIN\0");
        let bin = glb[at + 8..at + 8 + word(at)].to_vec();
        assert_eq!(at + 8 + bin.len(), glb.len());
        (doc, bin)
    }

    /// The floats of accessor `a`.
    fn floats(doc: &Value, bin: &[u8], a: usize) -> Vec<f32> {
        let acc = &doc["accessors"][a];
        let view = &doc["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
        let start =
            (view["byteOffset"].as_u64().unwrap() + acc["byteOffset"].as_u64().unwrap()) as usize;
        let width = match acc["type"].as_str().unwrap() {
            "SCALAR" => 1,
            "VEC3" => 3,
            _ => 4,
        };
        let n = acc["count"].as_u64().unwrap() as usize * width;
        (0..n)
            .map(|i| f32::from_le_bytes(bin[start + 4 * i..start + 4 * i + 4].try_into().unwrap()))
            .collect()
    }

    #[test]
    fn composing_the_animated_hierarchy_puts_every_node_on_the_spine() {
        let spine = starfish_spine(&[0, 1, 2, 4, 5, 6]);
        let (doc, bin) = open(&to_glb(&spine).unwrap());
        let nodes = doc["nodes"].as_array().unwrap();
        assert_eq!(
            nodes.len(),
            1 + 5 * 15,
            "the root and a node per Spine node"
        );
        assert_eq!(nodes[0]["name"], "root");
        assert_eq!(nodes[1]["name"], "LIMB00_NODE00");
        // The animation: its input is the Spine's timestamps.
        let anim = &doc["animations"][0];
        let samplers = anim["samplers"].as_array().unwrap();
        let input = samplers[0]["input"].as_u64().unwrap() as usize;
        let times = floats(&doc, &bin, input);
        assert_eq!(times.len(), 6);
        assert!((times[3] - 4.0 / 30.0).abs() < 1e-6, "frame 4 at 4/30 s");
        assert_eq!(
            doc["accessors"][input]["max"][0].as_f64().unwrap() as f32,
            times[5]
        );
        // Every frame's channels, composed down the hierarchy.
        let k = 3;
        let mut local = vec![(Vector3::zeros(), UnitQuaternion::identity()); nodes.len()];
        for ch in anim["channels"].as_array().unwrap() {
            let node = ch["target"]["node"].as_u64().unwrap() as usize;
            let s = &samplers[ch["sampler"].as_u64().unwrap() as usize];
            let out = floats(&doc, &bin, s["output"].as_u64().unwrap() as usize);
            match ch["target"]["path"].as_str().unwrap() {
                "translation" => {
                    let v = &out[3 * k..3 * k + 3];
                    local[node].0 = Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64);
                }
                "rotation" => {
                    let v = &out[4 * k..4 * k + 4];
                    let q = nalgebra::Quaternion::new(v[3], v[0], v[1], v[2]);
                    assert!((q.norm() - 1.0).abs() < 1e-6, "normalized");
                    local[node].1 = UnitQuaternion::from_quaternion(q.cast::<f64>());
                }
                other => panic!("unexpected path {other}"),
            }
        }
        let mut parent = vec![None; nodes.len()];
        for (j, n) in nodes.iter().enumerate() {
            for c in n["children"].as_array().into_iter().flatten() {
                parent[c.as_u64().unwrap() as usize] = Some(j);
            }
        }
        let mut global = vec![(Vector3::zeros(), UnitQuaternion::identity()); nodes.len()];
        for j in 0..nodes.len() {
            // Parents come first.
            global[j] = match parent[j] {
                None => local[j],
                Some(p) => {
                    assert!(p < j);
                    let (pp, pq) = global[p];
                    (pp + pq * local[j].0, pq * local[j].1)
                }
            };
        }
        let c = z_up_to_y_up();
        let pose = &spine.poses[k];
        for (j, n) in nodes.iter().enumerate().skip(1) {
            let name = n["name"].as_str().unwrap();
            let (l, i) = (
                name[4..6].parse::<usize>().unwrap(),
                name[11..].parse::<usize>().unwrap(),
            );
            let want = c * Vector3::from(pose.limbs[l].nodes[i]);
            assert!(
                (global[j].0 - want).norm() < 1e-5,
                "{name}: {:?} vs {want:?}",
                global[j].0
            );
            // The node's local z is the frame's central axis (distal).
            if let Some(f) = &pose.limbs[l].frames {
                let axis = global[j].1 * Vector3::z();
                assert!(
                    (axis - c * Vector3::from(f[i][2])).norm() < 1e-4,
                    "{name} axis"
                );
            }
        }
        // Limb 0 hangs from the root; every POSITION accessor has min/max.
        assert_eq!(parent[1], Some(0));
        assert!(doc["accessors"][0]["min"].is_array() && doc["accessors"][0]["max"].is_array());
    }

    #[test]
    fn unknown_units_and_empty_spines_are_refused() {
        let mut spine = starfish_spine(&[0, 1, 2, 3, 4, 5]);
        spine.units = "furlong".into();
        let err = to_glb(&spine).unwrap_err().to_string();
        assert!(
            err.contains("gltf export") && err.contains("furlong"),
            "{err}"
        );
        spine.units = "mm".into();
        let (doc, bin) = open(&to_glb(&spine).unwrap());
        let t0 = floats(&doc, &bin, 3);
        let want = z_up_to_y_up() * Vector3::from(spine.poses[0].limbs[0].nodes[0]) * 0.001;
        assert!(
            (t0[1] as f64 - want.y).abs() < 1e-7,
            "millimetres become metres"
        );
        spine.poses.clear();
        assert!(to_glb(&spine).unwrap_err().to_string().contains("no poses"));
    }
}
