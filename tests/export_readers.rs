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
//! - the BVH is read by the `bvh` package (Python): joints, frames and
//!   frame time.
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
        for format in ["c3d", "gltf", "bvh"] {
            vocap_ok(&["--quiet", "export", s(&out), "--format", format]);
        }
        out
    })
}

fn spine() -> Spine {
    read_spine_json(&processed().join("spine.json")).unwrap()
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

/// What a C3D reader saw, compared with the Spine: labels, rate, units,
/// frames and every position; residuals follow `observed`.
fn check_c3d_reading(reader: &str, seen: &Value, spine: &Spine) {
    let names: Vec<String> = vocap::export::markers(spine)
        .iter()
        .map(|m| m.name())
        .collect();
    let labels: Vec<String> = seen["labels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap().trim().to_string())
        .collect();
    assert_eq!(labels, names, "{reader}: labels are the Spine nodes");
    assert_eq!(
        seen["used"].as_u64().unwrap() as usize,
        names.len(),
        "{reader}: POINT:USED"
    );
    assert_eq!(
        seen["rate"].as_f64().unwrap(),
        spine.fps,
        "{reader}: rate = fps"
    );
    assert_eq!(
        seen["units"].as_str().unwrap().trim(),
        spine.units,
        "{reader}: units"
    );
    assert_eq!(
        seen["first_frame"].as_u64().unwrap() as usize,
        spine.frame_indices[0] + 1,
        "{reader}: first frame"
    );
    let points = seen["points"].as_array().unwrap();
    let residuals = seen["residuals"].as_array().unwrap();
    assert_eq!(points.len(), spine.poses.len(), "{reader}: every frame");
    let mut interpolated = 0;
    for (k, pose) in spine.poses.iter().enumerate() {
        let frame = &points[k].as_array().unwrap();
        assert_eq!(frame.len(), names.len());
        for (i, m) in vocap::export::markers(spine).iter().enumerate() {
            let want = pose.limbs[m.limb].nodes[m.node];
            let got = &frame[i];
            for a in 0..3 {
                let v = got[a].as_f64().unwrap();
                assert!(
                    (v - want[a]).abs() < 1e-5,
                    "{reader}: frame {k} {} axis {a}: {v} vs {}",
                    m.name(),
                    want[a]
                );
            }
            let r = residuals[k][i].as_f64().unwrap();
            if pose.limbs[m.limb].observed {
                assert!(r > 0.0, "{reader}: observed {} has residual {r}", m.name());
            } else {
                assert_eq!(
                    r,
                    0.0,
                    "{reader}: interpolated {} is a modelled point",
                    m.name()
                );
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
    check_c3d_reading("ezc3d", &seen, &spine);
}

#[test]
fn the_c3d_package_reads_every_spine_node_as_a_named_marker() {
    let Some(python) = python_with("c3d") else {
        return;
    };
    let spine = spine();
    let path = processed().join("spine.c3d");
    let seen = run_json(&python, "-c", C3D_SCRIPT, &[s(&path)], &[]);
    check_c3d_reading("c3d", &seen, &spine);
}

const VALIDATOR_SCRIPT: &str = r#"
const fs = require("fs");
const validator = require("gltf-validator");
const bytes = new Uint8Array(fs.readFileSync(process.argv[1]));
validator.validateBytes(bytes, { maxIssues: 100 }).then(
  (report) => console.log(JSON.stringify(report)),
  (err) => { console.error(String(err)); process.exit(1); });
"#;

#[test]
fn the_khronos_validator_finds_no_error_in_the_glb() {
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
        return;
    }
    let spine = spine();
    let path = processed().join("spine.glb");
    let report = run_json(
        &node,
        "-e",
        VALIDATOR_SCRIPT,
        &[s(&path)],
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

    // The document itself (the validator has checked that the accessors'
    // min/max match their data): a node per Spine node plus the root,
    // all animated, over the Spine's time range.
    let glb = std::fs::read(&path).unwrap();
    let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let doc: Value = serde_json::from_slice(&glb[20..20 + json_len]).unwrap();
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
