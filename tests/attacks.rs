//! vocap attacked as a careless user, a failing disk and a hostile client
//! would, through the real CLI: a `timestamps.csv` row cut short by a full
//! disk, `kill -9` at any moment of a recording (its setup included),
//! PLY counts beyond the bytes present, a mesh at 1e-37 scale, numbers
//! beyond any physical range, a flood of idle connections, `..` in a
//! session name, a damaged frame header and a session with nothing to
//! process. Small sizes (4 cameras, 160x120) so CI's 2 cores cope.

mod common;

use common::live::{self, SMALL, interrupt};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Run `vocap ARGS`, killed (and the test failed) after `limit`: a hang is
/// a failure, not a stuck CI job.
fn run_within(args: &[&str], limit: Duration) -> Output {
    let mut child = live::vocap()
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + limit;
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("vocap {args:?} still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn run(args: &[&str]) -> Output {
    run_within(args, Duration::from_secs(120))
}

/// Success required; (stdout, stderr).
fn ok(args: &[&str]) -> (String, String) {
    let out = run(args);
    let (o, e) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert!(out.status.success(), "vocap {args:?} failed:\n{o}\n{e}");
    (o, e)
}

/// Failure required, without a panic; stderr.
fn fails(args: &[&str]) -> String {
    let out = run(args);
    let e = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "vocap {args:?} succeeded:\n{e}");
    assert!(!e.contains("panicked"), "{e}");
    e
}

fn synth(dir: &Path, frames: usize) {
    ok(&[
        "synth",
        "--creature",
        "starfish",
        "--cameras",
        "4",
        "--size",
        "160x120",
        "--frames",
        &frames.to_string(),
        "--out",
        s(dir),
    ]);
}

fn process(dir: &Path, out: &Path) -> Output {
    run(&["process", s(dir), "--out", s(out), "--resolution", "32"])
}

#[test]
fn a_timestamps_row_cut_short_by_a_full_disk_is_dropped_and_the_session_processes() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    synth(&dir, 3);
    let mut csv = String::from("camera,frame,timestamp_ns,sequence\n");
    for i in 0..3u64 {
        for c in 0..4u64 {
            csv += &format!("cam{c:02},{i},{},{i}\n", i * 33_333_333 + c);
        }
    }
    // The write stopped at a page boundary, inside a number.
    csv += "cam00,3,99";
    std::fs::write(dir.join("timestamps.csv"), csv).unwrap();
    let (_, err) = ok(&["inspect", s(&dir)]);
    assert!(
        err.contains("timestamps.csv") && err.contains("line 14"),
        "{err}"
    );
    let out = process(&dir, &tmp.path().join("out"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn kill_9_at_any_moment_of_a_recording_leaves_a_session_or_a_directory_that_records_again() {
    let tmp = tempfile::tempdir().unwrap();
    // After the directory appears: inside the setup, then among the frames.
    let delays_us = [
        0u64, 100, 300, 1_000, 3_000, 10_000, 30_000, 100_000, 300_000, 1_000_000, 2_000_000,
    ];
    let mut not_yet = Vec::new();
    let mut sessions = 0;
    for (k, &d) in delays_us.iter().enumerate() {
        let rec = tmp.path().join(format!("rec{k}"));
        let mut child = live::vocap()
            .arg("capture")
            .args(SMALL)
            .args(["--duration", "60", "--record", s(&rec)])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(60);
        while !rec.exists() {
            assert!(child.try_wait().unwrap().is_none(), "capture ended");
            assert!(Instant::now() < deadline, "never started recording");
            std::thread::sleep(Duration::from_micros(50));
        }
        std::thread::sleep(Duration::from_micros(d));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        if rec.join("session.toml").exists() {
            let out = run(&["inspect", s(&rec)]);
            assert!(
                out.status.success(),
                "killed {d} us into the recording: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            sessions += 1;
        } else {
            not_yet.push(rec);
        }
    }
    eprintln!(
        "kill -9: {sessions} sessions that open, {} directories not yet a session",
        not_yet.len()
    );
    // A directory left by a kill during setup is recorded into again.
    if let Some(rec) = not_yet.first() {
        let mut args: Vec<&str> = SMALL.to_vec();
        args.extend_from_slice(&["--frames", "3", "--record", s(rec)]);
        let (success, out, err) = live::start(&args).wait();
        assert!(success, "{out}\n{err}");
        ok(&["inspect", s(rec)]);
    }
}

/// A PLY header of three vertices (binary), then `rest` of the header.
fn ply(rest: &str, body_extra: &[u8]) -> Vec<u8> {
    let mut b = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex 3\n\
         property float x\nproperty float y\nproperty float z\n{rest}end_header\n"
    )
    .into_bytes();
    for i in 0..9 {
        b.extend_from_slice(&(i as f32).to_le_bytes());
    }
    b.extend_from_slice(body_extra);
    b
}

#[test]
fn ply_counts_beyond_the_bytes_present_are_refused_naming_file_and_element() {
    let tmp = tempfile::tempdir().unwrap();
    let cases = [
        (
            "list",
            ply(
                "element face 1\nproperty list uint int vertex_indices\n",
                &[&(1u32 << 31).to_le_bytes()[..], &[0; 12]].concat(),
            ),
            "element `face`",
        ),
        (
            "faces",
            ply(
                "element face 4294967296\nproperty list uchar int vertex_indices\n",
                &[],
            ),
            "element `face`",
        ),
        (
            "endless",
            ply("element junk 18446744073709551615\n", &[]),
            "endless.ply",
        ),
    ];
    for (name, bytes, expected) in cases {
        let path = tmp.path().join(format!("{name}.ply"));
        std::fs::write(&path, bytes).unwrap();
        let out = tmp.path().join(format!("{name}.json"));
        let out = run_within(
            &["skeleton", s(&path), "--out", s(&out)],
            Duration::from_secs(30),
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && !err.contains("panicked"),
            "{name}: {err}"
        );
        assert!(
            err.contains(&format!("{name}.ply")) && err.contains(expected),
            "{name}: {err}"
        );
    }
}

#[test]
fn a_mesh_at_1e_minus_37_scale_gets_the_skeleton_of_the_same_mesh_at_unit_scale() {
    use vocap::geometry::Capsule;
    use vocap::source::synthetic::creature::measure::default_voxel;
    use vocap::source::synthetic::creature::{Creature, CreatureKind};
    use vocap::source::synthetic::sdf_mesh::sdf_mesh;
    let tmp = tempfile::tempdir().unwrap();
    let pose = Creature::new(CreatureKind::Starfish, 1.0)
        .unwrap()
        .pose(0.4);
    let capsules: Vec<Capsule> = pose.bones.iter().map(|b| b.capsule).collect();
    let mesh = sdf_mesh(&capsules, default_voxel(&pose));
    let mut tips = Vec::new();
    for scale in [1.0, 1e-37] {
        let mut m = mesh.clone();
        for v in &mut m.vertices {
            *v *= scale;
        }
        let path = tmp.path().join(format!("m{scale}.ply"));
        vocap::surface::ply::write_ply(&path, &m).unwrap();
        let json = tmp.path().join(format!("m{scale}.json"));
        let out = run_within(
            &["--quiet", "skeleton", s(&path), "--out", s(&json)],
            Duration::from_secs(60),
        );
        assert!(out.status.success(), "scale {scale}: {out:?}");
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        tips.push(v["tips"].as_array().unwrap().len());
    }
    assert_eq!(tips[0], 5, "the starfish's arms");
    assert_eq!(tips[1], tips[0], "the same tips at 1e-37");
}

/// Replace `from` by `to` in `file`, which must hold it.
fn edit(file: &Path, from: &str, to: &str) {
    let text = std::fs::read_to_string(file).unwrap();
    assert!(text.contains(from), "{file:?} lacks {from:?}");
    std::fs::write(file, text.replacen(from, to, 1)).unwrap();
}

#[test]
fn numbers_beyond_any_physical_range_are_refused_naming_file_and_key() {
    let tmp = tempfile::tempdir().unwrap();
    let clean = tmp.path().join("clean");
    synth(&clean, 1);
    let cal = std::fs::read_to_string(clean.join("calibration.toml")).unwrap();
    let cam0 = cal.split("[cam_1]").next().unwrap().to_string();
    let matrix = cam0.lines().find(|l| l.starts_with("matrix")).unwrap();
    let rotation = cam0.lines().find(|l| l.starts_with("rotation")).unwrap();
    let cases: [(&str, &str, String, &str); 6] = [
        (
            "session.toml",
            "max = [0.375, 0.375, 0.75]",
            "max = [1e300, 1e300, 1e300]".into(),
            "volume",
        ),
        (
            "session.toml",
            "fps = 30.0",
            "fps = 1e308".into(),
            "session.fps",
        ),
        (
            "session.toml",
            "fps = 30.0",
            "fps = 5e-324".into(),
            "session.fps",
        ),
        (
            "session.toml",
            "units = \"m\"",
            "units = \"m\"\nempty_frames = [0, 1, 2]".into(),
            "session.empty_frames",
        ),
        (
            "calibration.toml",
            matrix,
            "matrix = [[1e300, 0.0, 80.0], [0.0, 151.0, 60.0], [0.0, 0.0, 1.0]]".into(),
            "matrix[0]",
        ),
        (
            "calibration.toml",
            rotation,
            "rotation = [1e308, 0.0, 0.0]".into(),
            "rotation[0]",
        ),
    ];
    for (k, (file, from, to, key)) in cases.iter().enumerate() {
        let dir = tmp.path().join(format!("s{k}"));
        synth(&dir, 1);
        edit(&dir.join(file), from, to);
        let err = fails(&["inspect", s(&dir)]);
        assert!(err.contains(file) && err.contains(key), "{to}: {err}");
    }
}

#[test]
fn a_flood_of_idle_connections_stops_neither_the_recording_nor_the_status() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("rec");
    // The usual limit of open files, lowered so a few hundred connections
    // would exhaust it without a cap.
    let mut command = Command::new("sh");
    command
        .env("RUST_LOG", "vocap=warn")
        .args([
            "-c",
            "ulimit -n 400 && exec \"$0\" \"$@\"",
            env!("CARGO_BIN_EXE_vocap"),
            "capture",
        ])
        .args(SMALL)
        .args(["--duration", "120", "--record", s(&rec)]);
    let r = live::start_command(command);
    let written = |s: &serde_json::Value| s["recording"]["frames_written"].as_u64().unwrap_or(0);
    r.wait_for("frames recorded", |s| written(s) >= 8);
    let idle: Vec<TcpStream> = (0..500)
        .filter_map(|_| TcpStream::connect_timeout(&r.addr, Duration::from_secs(2)).ok())
        .collect();
    assert!(idle.len() > 400, "{} connected", idle.len());
    std::thread::sleep(Duration::from_millis(500));
    let before = written(&r.status());
    let s = r.wait_for("more frames recorded", |s| written(s) >= before + 8);
    assert!(s["recording"]["failed"].is_null(), "{s}");
    drop(idle);
    interrupt(&r);
    let (success, out, err) = r.wait();
    assert!(success, "{out}\n{err}");
}

#[test]
fn a_session_name_with_dotdot_records_inside_the_record_root() {
    let tmp = tempfile::tempdir().unwrap();
    let session = tmp.path().join("src");
    synth(&session, 45);
    edit(
        &session.join("session.toml"),
        "name = \"synthetic-starfish\"",
        "name = \"x/../../../escaped\"",
    );
    let root = tmp.path().join("a/b/root");
    let r = live::start(&[
        "--replay",
        s(&session),
        "--realtime",
        "--resolution",
        "32",
        "--listen",
        "127.0.0.1:0",
        "--idle",
        "--record-root",
        s(&root),
    ]);
    assert_eq!(live::post(r.addr, "/session/start", None), 202);
    std::thread::sleep(Duration::from_millis(500));
    live::post(r.addr, "/session/stop", None);
    interrupt(&r);
    let (_, out, err) = r.wait();
    assert!(!tmp.path().join("a/escaped-001").exists(), "{out}\n{err}");
    let dirs: Vec<String> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        dirs.iter().any(|d| d == "capture-x_.._.._.._escaped-001")
            && dirs
                .iter()
                .all(|d| d.starts_with("capture-x_.._.._.._escaped-001")),
        "{dirs:?}\n{err}"
    );
}

#[test]
fn a_damaged_frame_header_drops_that_frame_and_the_session_processes() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    synth(&dir, 3);
    // A PNG whose IHDR is garbled (its CRC fails).
    let png = dir.join("frames/cam01/000001.png");
    let mut bytes = std::fs::read(&png).unwrap();
    bytes[16..24].fill(0xff);
    std::fs::write(&png, bytes).unwrap();
    // A JPEG whose frame header (SOF0) says 0 rows.
    let frame = dir.join("frames/cam02/000002.png");
    let jpg = frame.with_extension("jpg");
    image::open(&frame).unwrap().to_rgb8().save(&jpg).unwrap();
    std::fs::remove_file(&frame).unwrap();
    let mut bytes = std::fs::read(&jpg).unwrap();
    let sof = bytes.windows(2).position(|w| w == [0xff, 0xc0]).unwrap();
    bytes[sof + 5..sof + 7].fill(0);
    std::fs::write(&jpg, bytes).unwrap();
    let (_, err) = ok(&["inspect", s(&dir)]);
    assert!(
        err.contains("cam01/000001.png") && err.contains("cam02/000002.jpg"),
        "{err}"
    );
    let out = process(&dir, &tmp.path().join("out"));
    assert!(out.status.success(), "{out:?}");
}

#[test]
fn processing_a_session_without_a_frame_fails_saying_so() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    synth(&dir, 2);
    for c in 0..4 {
        let d = dir.join(format!("frames/cam{c:02}"));
        std::fs::remove_dir_all(&d).unwrap();
        std::fs::create_dir(&d).unwrap();
    }
    let out = process(&dir, &tmp.path().join("out"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("no frame set to process"), "{err}");
    assert!(!tmp.path().join("out/spine.json").exists());
}
