//! The exports read by outside readers (a format is checked with a reader
//! vocap did not write): a small synthetic session goes through the CLI
//! (`vocap synth`, `vocap process`, `vocap export`), then
//!
//! - the C3D is read by `ezc3d` and by the `c3d` package (Python): marker
//!   count, labels, frame count, rate, units, positions and residuals
//!   against spine.json;
//! - the .glb is validated by the Khronos glTF validator (npm
//!   `gltf-validator`, `validateBytes`): zero errors, one animation whose
//!   channels drive a node per Spine node over the Spine's time range;
//! - the BVH of the Spine's nodes (`bvh-nodes`) is read by the `bvh`
//!   package (Python): joints, frames and frame time; the articulated
//!   skeleton's BVH (`bvh`) too, and forward kinematics over the values it
//!   reads gives every bone the same length in every frame, the length in
//!   articulated.json.
//!
//! Tools: `VOCAP_PYTHON` (default `python3`) with `ezc3d`, `c3d` and `bvh`;
//! `node` (or `VOCAP_NODE`) with `gltf-validator` in `VOCAP_NODE_MODULES`
//! (default `$HOME/.cache/vocap-npm/node_modules`). `.ci/run` installs them;
//! a missing tool skips its test locally and fails it under `CI=true`.

mod common;

use common::{s, vocap_ok};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use vocap::articulate::{Articulated, read_articulated_json};
use vocap::export::MarkerSet;
use vocap::spine::{Spine, read_spine_json};

/// Frames of the session (the starfish's whole cycle at this rate).
const FRAMES: usize = 10;

/// The processed session, made once for all tests: its output directory.
fn processed() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("export_readers");
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(&root).unwrap();
        let session = root.join("starfish");
        let out = root.join("out");
        vocap_ok(&[
            "--quiet",
            "synth",
            "--creature",
            "starfish",
            "--frames",
            &FRAMES.to_string(),
            "--cameras",
            "12",
            "--size",
            "240x180",
            "--out",
            s(&session),
        ]);
        vocap_ok(&["--quiet", "process", s(&session), "--out", s(&out)]);
        for format in ["c3d-nodes", "gltf-nodes", "bvh-nodes", "bvh", "c3d", "gltf"] {
            vocap_ok(&["--quiet", "export", s(&out), "--format", format]);
        }
        out
    })
}

fn spine() -> Spine {
    read_spine_json(&processed().join("spine.json")).unwrap()
}

fn articulated() -> Articulated {
    read_articulated_json(&processed().join("articulated.json")).unwrap()
}

/// Skip (saying why) or, under `CI=true`, fail.
fn missing(msg: String) -> Option<String> {
    common::skip_unless_ci(&msg);
    None
}

/// The Python that imports `module`, if any.
fn python_with(module: &str) -> Option<String> {
    let python = std::env::var("VOCAP_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&python)
        .args(["-c", &format!("import {module}")])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if ok {
        Some(python)
    } else {
        missing(format!(
            "{python} cannot import {module} (set VOCAP_PYTHON or `pip install {module}`)"
        ))
    }
}

/// Run `script` with `args`; its stdout as JSON.
fn run_json(
    program: &str,
    script_flag: &str,
    script: &str,
    args: &[&str],
    env: &[(&str, &str)],
) -> Value {
    let mut cmd = Command::new(program);
    cmd.args([script_flag, script]).args(args);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{program} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{program} printed no JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

/// What a C3D reader saw, compared with the markers vocap meant to write
/// (the Spine's nodes or the articulated skeleton's joint centres):
/// labels, rate, units, frames and every position; residuals follow
/// `observed`.
fn check_c3d_reading(reader: &str, seen: &Value, want: &MarkerSet) {
    let names = &want.names;
    let labels: Vec<String> = seen["labels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap().trim().to_string())
        .collect();
    assert_eq!(&labels, names, "{reader}: labels");
    assert_eq!(
        seen["used"].as_u64().unwrap() as usize,
        names.len(),
        "{reader}: POINT:USED"
    );
    assert_eq!(
        seen["rate"].as_f64().unwrap(),
        want.fps,
        "{reader}: rate = fps"
    );
    assert_eq!(
        seen["units"].as_str().unwrap().trim(),
        want.units,
        "{reader}: units"
    );
    assert_eq!(
        seen["first_frame"].as_u64().unwrap() as usize,
        want.frames[0].frame + 1,
        "{reader}: first frame"
    );
    let points = seen["points"].as_array().unwrap();
    let residuals = seen["residuals"].as_array().unwrap();
    assert_eq!(points.len(), want.frames.len(), "{reader}: every frame");
    let mut interpolated = 0;
    for (k, f) in want.frames.iter().enumerate() {
        let frame = &points[k].as_array().unwrap();
        assert_eq!(frame.len(), names.len());
        for (i, name) in names.iter().enumerate() {
            let got = &frame[i];
            for a in 0..3 {
                let v = got[a].as_f64().unwrap();
                assert!(
                    (v - f.positions[i][a]).abs() < 1e-5,
                    "{reader}: frame {k} {name} axis {a}: {v} vs {}",
                    f.positions[i][a]
                );
            }
            let r = residuals[k][i].as_f64().unwrap();
            if f.observed[i] {
                assert!(r > 0.0, "{reader}: observed {name} has residual {r}");
            } else {
                assert_eq!(r, 0.0, "{reader}: interpolated {name} is a modelled point");
                interpolated += 1;
            }
        }
    }
    eprintln!(
        "{reader}: {} markers x {} frames, {interpolated} interpolated",
        names.len(),
        points.len()
    );
}

const EZC3D_SCRIPT: &str = r#"
import json, sys
import ezc3d
c = ezc3d.c3d(sys.argv[1])
p = c["parameters"]["POINT"]
pts = c["data"]["points"]            # 4 x markers x frames
res = c["data"]["meta_points"]["residuals"]  # 1 x markers x frames
print(json.dumps({
    "labels": list(p["LABELS"]["value"]),
    "used": int(p["USED"]["value"][0]),
    "rate": float(p["RATE"]["value"][0]),
    "units": p["UNITS"]["value"][0],
    "first_frame": int(c["header"]["points"]["first_frame"]) + 1,
    "points": pts[:3].transpose(2, 1, 0).tolist(),
    "residuals": res[0].T.tolist(),
}))
"#;

const C3D_SCRIPT: &str = r#"
import json, sys, warnings
import c3d
with open(sys.argv[1], "rb") as f:
    r = c3d.Reader(f)
    points, residuals = [], []
    for _, p, _ in r.read_frames():
        points.append(p[:, :3].tolist())
        residuals.append(p[:, 3].tolist())
    print(json.dumps({
        "labels": [l.strip() for l in r.point_labels],
        "used": int(r.point_used),
        "rate": float(r.point_rate),
        "units": r.get("POINT:UNITS").string_value,
        "first_frame": int(r.first_frame),
        "points": points,
        "residuals": residuals,
    }))
"#;

#[test]
fn ezc3d_reads_every_spine_node_as_a_named_marker() {
    let Some(python) = python_with("ezc3d") else {
        return;
    };
    let spine = spine();
    let path = processed().join("spine.c3d");
    let seen = run_json(&python, "-c", EZC3D_SCRIPT, &[s(&path)], &[]);
    check_c3d_reading("ezc3d", &seen, &MarkerSet::of_spine(&spine));
}

#[test]
fn ezc3d_and_the_c3d_package_read_the_joint_centres_as_named_markers() {
    let art = articulated();
    let want = MarkerSet::of_articulated(&art);
    // A marker per joint (the root's and every bone's) and per limb end.
    let ends = (1..art.bones.len())
        .filter(|&b| !art.bones.iter().any(|c| c.parent == Some(b)))
        .count();
    assert_eq!(want.names.len(), art.bones.len() + ends);
    assert!(
        want.names.iter().any(|n| n == "LIMB00_JOINT01"),
        "{:?}",
        want.names
    );
    let path = processed().join("articulated.c3d");
    for (module, script) in [("ezc3d", EZC3D_SCRIPT), ("c3d", C3D_SCRIPT)] {
        let Some(python) = python_with(module) else {
            continue;
        };
        let seen = run_json(&python, "-c", script, &[s(&path)], &[]);
        check_c3d_reading(module, &seen, &want);
    }
}

#[test]
fn the_c3d_package_reads_every_spine_node_as_a_named_marker() {
    let Some(python) = python_with("c3d") else {
        return;
    };
    let spine = spine();
    let path = processed().join("spine.c3d");
    let seen = run_json(&python, "-c", C3D_SCRIPT, &[s(&path)], &[]);
    check_c3d_reading("c3d", &seen, &MarkerSet::of_spine(&spine));
}

const VALIDATOR_SCRIPT: &str = r#"
const fs = require("fs");
const validator = require("gltf-validator");
const bytes = new Uint8Array(fs.readFileSync(process.argv[1]));
validator.validateBytes(bytes, { maxIssues: 100 }).then(
  (report) => console.log(JSON.stringify(report)),
  (err) => { console.error(String(err)); process.exit(1); });
"#;

/// The Khronos validator's report on `path` (zero errors asserted), or
/// `None` where the validator is missing.
fn validated(path: &Path) -> Option<Value> {
    let node = std::env::var("VOCAP_NODE").unwrap_or_else(|_| "node".into());
    let modules = std::env::var("VOCAP_NODE_MODULES").unwrap_or_else(|_| {
        format!(
            "{}/.cache/vocap-npm/node_modules",
            std::env::var("HOME").unwrap_or_default()
        )
    });
    let ok = Command::new(&node)
        .args(["-e", "require('gltf-validator')"])
        .env("NODE_PATH", &modules)
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        missing(format!(
            "{node} cannot load gltf-validator from {modules} (set VOCAP_NODE_MODULES or `npm install gltf-validator`)"
        ));
        return None;
    }
    let report = run_json(
        &node,
        "-e",
        VALIDATOR_SCRIPT,
        &[s(path)],
        &[("NODE_PATH", &modules)],
    );
    let issues = &report["issues"];
    assert_eq!(
        issues["numErrors"].as_u64(),
        Some(0),
        "validator errors: {}",
        issues["messages"]
    );
    eprintln!(
        "gltf-validator: {} errors, {} warnings, {} infos, {} hints",
        issues["numErrors"], issues["numWarnings"], issues["numInfos"], issues["numHints"]
    );
    assert_eq!(report["info"]["animationCount"].as_u64(), Some(1));
    Some(report)
}

/// The JSON chunk of a .glb.
fn glb_document(path: &Path) -> Value {
    let glb = std::fs::read(path).unwrap();
    let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    serde_json::from_slice(&glb[20..20 + json_len]).unwrap()
}

#[test]
fn the_khronos_validator_finds_no_error_in_the_articulated_glb() {
    let path = processed().join("articulated.glb");
    if validated(&path).is_none() {
        return;
    }
    let art = articulated();
    let doc = glb_document(&path);
    let nodes = doc["nodes"].as_array().unwrap();
    assert_eq!(nodes.len(), art.bones.len(), "a node per bone");
    assert!(doc.get("skins").is_none(), "a skin-less node tree");
    for (b, bone) in art.bones.iter().enumerate() {
        assert_eq!(nodes[b]["name"], bone.name.as_str());
        let children: Vec<u64> = nodes[b]["children"]
            .as_array()
            .map(|c| c.iter().map(|v| v.as_u64().unwrap()).collect())
            .unwrap_or_default();
        let want: Vec<u64> = (0..art.bones.len())
            .filter(|&c| art.bones[c].parent == Some(b))
            .map(|c| c as u64)
            .collect();
        assert_eq!(children, want, "{}: children", bone.name);
        // Along a limb, a bone's node sits its parent's constant length
        // from the parent's node (metres).
        if let Some(p) = bone.parent.filter(|&p| art.bones[p].limb == bone.limb) {
            let t: Vec<f64> = (0..3)
                .map(|i| nodes[b]["translation"][i].as_f64().unwrap())
                .collect();
            let len = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
            assert!((len - art.bones[p].length).abs() < 1e-5, "{}", bone.name);
        }
    }
    // Rotation channels for every bone, translation only for the root.
    let anim = &doc["animations"][0];
    for c in anim["channels"].as_array().unwrap() {
        let node = c["target"]["node"].as_u64().unwrap();
        if c["target"]["path"] == "translation" {
            assert_eq!(node, 0, "only the root moves by translation");
        }
    }
    let rotated = anim["channels"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["target"]["path"] == "rotation")
        .count();
    assert_eq!(rotated, art.bones.len());
}

#[test]
fn the_khronos_validator_finds_no_error_in_the_glb() {
    let spine = spine();
    let path = processed().join("spine.glb");
    if validated(&path).is_none() {
        return;
    }

    // The document itself (the validator has checked that the accessors'
    // min/max match their data): a node per Spine node plus the root,
    // all animated, over the Spine's time range.
    let doc = glb_document(&path);
    let spine_nodes: usize = spine.limbs.iter().map(|l| l.samples).sum();
    assert_eq!(doc["nodes"].as_array().unwrap().len(), spine_nodes + 1);
    let anim = &doc["animations"][0];
    let mut animated: Vec<u64> = anim["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["target"]["node"].as_u64().unwrap())
        .collect();
    animated.sort_unstable();
    animated.dedup();
    assert_eq!(animated.len(), spine_nodes + 1, "every node is animated");
    for sampler in anim["samplers"].as_array().unwrap() {
        let input = &doc["accessors"][sampler["input"].as_u64().unwrap() as usize];
        assert_eq!(input["count"].as_u64().unwrap() as usize, spine.poses.len());
        let (min, max) = (
            input["min"][0].as_f64().unwrap(),
            input["max"][0].as_f64().unwrap(),
        );
        let first = spine.frame_indices[0] as f64 / spine.fps;
        let last = *spine.frame_indices.last().unwrap() as f64 / spine.fps;
        assert!(
            (min - first).abs() < 1e-6 && (max - last).abs() < 1e-6,
            "time {min}..{max}"
        );
    }
}

const BVH_SCRIPT: &str = r#"
import json, sys
from bvh import Bvh
with open(sys.argv[1]) as f:
    m = Bvh(f.read())
print(json.dumps({
    "joints": m.get_joints_names(),
    "frames": m.nframes,
    "frame_time": m.frame_time,
    "channels": sum(len(m.joint_channels(j)) for j in m.get_joints_names()),
    "row": len(m.frames[0]),
}))
"#;

#[test]
fn the_bvh_package_reads_a_joint_per_spine_node() {
    let Some(python) = python_with("bvh") else {
        return;
    };
    let spine = spine();
    let path = processed().join("spine.bvh");
    assert!(path.is_file(), "`--format bvh-nodes` writes spine.bvh");
    let seen = run_json(&python, "-c", BVH_SCRIPT, &[s(&path)], &[]);
    let names: Vec<String> = vocap::export::markers(&spine)
        .iter()
        .map(|m| m.name())
        .collect();
    let joints: Vec<String> = seen["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j.as_str().unwrap().to_string())
        .collect();
    assert_eq!(joints[0], "root");
    let mut sorted = joints[1..].to_vec();
    sorted.sort();
    let mut want = names.clone();
    want.sort();
    assert_eq!(sorted, want, "a joint per Spine node");
    assert_eq!(seen["frames"].as_u64().unwrap() as usize, spine.poses.len());
    assert!((seen["frame_time"].as_f64().unwrap() - 1.0 / spine.fps).abs() < 1e-6);
    let channels = seen["channels"].as_u64().unwrap() as usize;
    assert_eq!(channels, 6 + 3 * names.len());
    assert_eq!(
        seen["row"].as_u64().unwrap() as usize,
        channels,
        "every motion row complete"
    );
}

/// Joints, offsets and end sites as the `bvh` package reads them, and the
/// distance of each joint (and end site) from its parent in every frame by
/// forward kinematics over the channel values it reads (`Rz Rx Ry`,
/// degrees, composed in channel order).
const ARTICULATED_BVH_SCRIPT: &str = r#"
import json, math, sys
from bvh import Bvh
with open(sys.argv[1]) as f:
    m = Bvh(f.read())
names = m.get_joints_names()
def rot(axis, deg):
    a = math.radians(deg); c, s = math.cos(a), math.sin(a)
    if axis == "X": return [[1,0,0],[0,c,-s],[0,s,c]]
    if axis == "Y": return [[c,0,s],[0,1,0],[-s,0,c]]
    return [[c,-s,0],[s,c,0],[0,0,1]]
def mul(a, b): return [[sum(a[i][k]*b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
def app(a, v): return [sum(a[i][k]*v[k] for k in range(3)) for i in range(3)]
parent = {n: (m.joint_parent(n).name if m.joint_parent(n) else None) for n in names}
end = {}
for n in names:
    for c in m.get_joint(n).children:
        if c.value and c.value[0] == "End":
            end[n] = [float(x) for x in c.children[0].value[1:]]
lengths = {n: [] for n in names}
ends = {n: [] for n in end}
for k in range(m.nframes):
    pos, R = {}, {}
    for n in names:
        chans = m.joint_channels(n)
        vals = m.frame_joint_channels(k, n, chans)
        r = [[1,0,0],[0,1,0],[0,0,1]]
        t = list(m.joint_offset(n))
        for c, v in zip(chans, vals):
            if c.endswith("position"): t["XYZ".index(c[0])] = v
            else: r = mul(r, rot(c[0], v))
        p = parent[n]
        if p is None:
            pos[n], R[n] = t, r
        else:
            o = app(R[p], t)
            pos[n] = [pos[p][i] + o[i] for i in range(3)]
            R[n] = mul(R[p], r)
            lengths[n].append(math.dist(pos[n], pos[p]))
        if n in end:
            e = app(R[n], end[n])
            ends[n].append(math.dist([pos[n][i] + e[i] for i in range(3)], pos[n]))
print(json.dumps({
    "joints": names,
    "parents": [parent[n] for n in names],
    "frames": m.nframes,
    "frame_time": m.frame_time,
    "to_parent": [lengths[n] for n in names],
    "end_sites": {n: ends[n] for n in end},
}))
"#;

#[test]
fn the_bvh_package_reads_the_articulated_skeleton_with_constant_bone_lengths() {
    let Some(python) = python_with("bvh") else {
        return;
    };
    let art = read_articulated_json(&processed().join("articulated.json")).unwrap();
    let path = processed().join("articulated.bvh");
    let seen = run_json(&python, "-c", ARTICULATED_BVH_SCRIPT, &[s(&path)], &[]);
    let joints: Vec<&str> = seen["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j.as_str().unwrap())
        .collect();
    let mut names: Vec<&str> = art.bones.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(joints[0], "root");
    let mut sorted = joints.clone();
    sorted.sort();
    names.sort();
    assert_eq!(sorted, names, "a joint per bone");
    assert_eq!(seen["frames"].as_u64().unwrap() as usize, art.frames.len());
    assert!((seen["frame_time"].as_f64().unwrap() - 1.0 / art.fps).abs() < 1e-6);
    let bone = |name: &str| art.bones.iter().find(|b| b.name == name).unwrap();
    let mut checked = 0;
    for (j, name) in joints.iter().enumerate() {
        let b = bone(name);
        let Some(p) = seen["parents"][j].as_str() else {
            continue;
        };
        assert_eq!(Some(p), b.parent.map(|i| art.bones[i].name.as_str()));
        let parent = bone(p);
        let lengths: Vec<f64> = seen["to_parent"][j]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(lengths.len(), art.frames.len());
        let (lo, hi) = lengths
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), &l| {
                (lo.min(l), hi.max(l))
            });
        assert!(hi - lo < 1e-5, "{name}: distance to {p} varies {lo}..{hi}");
        // Within a limb, the joint sits at its parent bone's tail.
        if parent.limb.is_some() && parent.limb == b.limb {
            assert!(
                (lo - parent.length).abs() < 1e-5,
                "{p}: {lo} vs {}",
                parent.length
            );
            checked += 1;
        }
    }
    for (name, lengths) in seen["end_sites"].as_object().unwrap() {
        let b = bone(name);
        for l in lengths.as_array().unwrap() {
            assert!(
                (l.as_f64().unwrap() - b.length).abs() < 1e-5,
                "{name} end site"
            );
            checked += 1;
        }
    }
    assert!(
        checked >= art.bones.len() - 1,
        "every bone's length read back"
    );
}
