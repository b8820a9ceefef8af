//! `vocap capture` through the real CLI: the live service on the synthetic
//! stage and on replayed sessions, its HTTP API, recording under `kill -9`
//! and SIGINT, and the reliability checks (a camera ending, a
//! camera that stops delivering and is reconnected, wrong-size frames, timestamps going backwards, a full disk, overload).
//! Small sizes (4 cameras, 160x120, 32 voxels) so CI's 2 cores cope.

mod common;

use common::live::{SMALL, get_bytes, interrupt, post, request, start, try_request, vocap};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::Duration;

fn run(args: &[&str]) -> Output {
    vocap().args(args).output().expect("run vocap")
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "vocap failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn synth(dir: &Path, frames: usize) {
    ok(&run(&[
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
        dir.to_str().unwrap(),
    ]));
}

/// Capture with `extra` arguments until it ends by itself; the final
/// status JSON.
fn capture_to_end(extra: &[&str]) -> Value {
    let tmp = tempfile::tempdir().unwrap();
    let json = tmp.path().join("status.json");
    let mut args: Vec<&str> = SMALL.to_vec();
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--status-json", json.to_str().unwrap()]);
    let (success, out, err) = start(&args).wait();
    assert!(success, "{out}\n{err}");
    assert!(out.contains("capture summary"), "{out}");
    serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap()
}

#[test]
fn synthetic_capture_serves_a_status_that_advances_and_stops_on_request() {
    let r = start(&[SMALL, &["--duration", "60"]].concat());
    let first = r.wait_for("frames processed", |s| {
        s["frames_processed"].as_u64().unwrap() >= 2
    });
    let cameras = first["cameras"].as_array().unwrap();
    assert_eq!(cameras.len(), 4);
    for key in ["name", "fps", "drops", "sync_skew_ms", "last_error"] {
        assert!(cameras[0].get(key).is_some(), "camera lacks {key}: {first}");
    }
    for key in ["depth", "capacity", "dropped"] {
        assert!(first["queue"].get(key).is_some(), "queue lacks {key}");
    }
    assert!(first["latency_ms"]["end_to_end"]["p95"].as_f64().unwrap() > 0.0);
    let n = first["frames_processed"].as_u64().unwrap();
    r.wait_for("more frames processed", |s| {
        s["frames_processed"].as_u64().unwrap() > n
    });
    let (code, metrics) = request(r.addr, "GET /metrics HTTP/1.1\r\n\r\n");
    assert_eq!(code, 200);
    assert!(
        metrics.contains("vocap_frames_processed_total "),
        "{metrics}"
    );
    assert!(
        metrics.contains("vocap_camera_fps{camera=\"cam00\"}"),
        "{metrics}"
    );
    for line in metrics
        .lines()
        .filter(|l| !l.starts_with('#') && !l.is_empty())
    {
        assert!(line.starts_with("vocap_"), "unprefixed metric {line}");
    }
    let (code, page) = request(r.addr, "GET / HTTP/1.1\r\n\r\n");
    assert_eq!(code, 200);
    assert!(page.contains("<title>vocap capture</title>") && page.contains("/app.js"));
    for asset in ["/app.js", "/view3d.js", "/style.css"] {
        let (code, body) = request(r.addr, &format!("GET {asset} HTTP/1.1\r\n\r\n"));
        assert_eq!(code, 200, "{asset}");
        assert!(
            !body.contains("http://") && !body.contains("https://"),
            "{asset}: no CDN, served offline"
        );
    }
    assert!(
        request(r.addr, "GET /app.js HTTP/1.1\r\n\r\n")
            .1
            .contains("fetch(\"/status\"")
    );
    assert!(
        !page.contains("http://") && !page.contains("https://"),
        "no CDN: served offline"
    );
    assert_eq!(
        post(r.addr, "/session/start", None),
        409,
        "one session per process"
    );
    assert_eq!(post(r.addr, "/session/stop", None), 202);
    let (success, out, _) = r.wait();
    assert!(success);
    assert!(
        out.contains("capture summary") && out.contains("cam03"),
        "{out}"
    );
}

#[test]
fn malformed_requests_get_4xx_and_the_service_keeps_going() {
    let r = start(&[SMALL, &["--duration", "60"]].concat());
    let garbage = request(r.addr, "\x16\x03\x01 this is not http\r\n\r\n").0;
    assert_eq!(garbage, 400, "not HTTP at all");
    assert_eq!(request(r.addr, "GET /nope HTTP/1.1\r\n\r\n").0, 404);
    assert_eq!(request(r.addr, "DELETE /status HTTP/1.1\r\n\r\n").0, 405);
    assert_eq!(request(r.addr, "GET /session/stop HTTP/1.1\r\n\r\n").0, 405);
    let bad_length = "POST /session/stop HTTP/1.1\r\nContent-Length: lots\r\n\r\n";
    assert_eq!(request(r.addr, bad_length).0, 400, "a malformed header");
    r.wait_for("frames processed after the junk", |s| {
        s["frames_processed"].as_u64().unwrap() >= 1
    });
    assert_eq!(post(r.addr, "/session/stop", None), 202);
    assert!(r.wait().0);
}

#[test]
fn with_a_token_the_control_endpoints_answer_401_without_it() {
    let r = start(&[SMALL, &["--duration", "60", "--token", "s3cret"]].concat());
    assert_eq!(post(r.addr, "/session/stop", None), 401);
    assert_eq!(post(r.addr, "/session/stop", Some("wrong")), 401);
    assert_eq!(post(r.addr, "/session/start", None), 401);
    r.status(); // reading the status needs no token
    assert_eq!(post(r.addr, "/session/stop", Some("s3cret")), 202);
    assert!(r.wait().0);
}

#[test]
fn a_non_loopback_address_without_a_token_is_refused_at_start() {
    let out = run(&[
        "capture",
        "--synthetic",
        "starfish",
        "--cameras",
        "2",
        "--size",
        "32x24",
        "--listen",
        "0.0.0.0:0",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("0.0.0.0") && err.contains("--token"), "{err}");
}

fn camera<'a>(status: &'a Value, name: &str) -> &'a Value {
    status["cameras"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == name)
        .unwrap()
}

#[test]
fn a_camera_stream_ending_mid_session_is_reported_and_the_rest_go_on() {
    let s = capture_to_end(&["--frames", "40", "--ring", "64", "--inject", "end:cam01@10"]);
    let gone = camera(&s, "cam01");
    assert_eq!(gone["ended"], true);
    assert_eq!(gone["frames"], 10);
    assert_eq!(gone["missing"], 0, "an ended camera is not counted missing");
    assert_eq!(
        camera(&s, "cam00")["frames"],
        40,
        "the others deliver every frame"
    );
    assert!(s["frames_processed"].as_u64().unwrap() >= 30, "{s}");
}

#[test]
fn wrong_size_frames_are_reported_skipped_and_the_session_goes_on() {
    let s = capture_to_end(&[
        "--frames",
        "40",
        "--ring",
        "64",
        "--inject",
        "wrong-size:cam02@5",
    ]);
    let bad = camera(&s, "cam02");
    assert_eq!(bad["bad_frames"], 35, "{bad}");
    let error = bad["last_error"].as_str().unwrap();
    assert!(
        error.contains("cam02") && error.contains("80x60") && error.contains("160x120"),
        "{error}"
    );
    assert_eq!(bad["frames"], 5, "only the right-size frames are delivered");
    // Each skipped frame is one drop, not also a set "missing" the camera.
    let n = |k: &str| bad[k].as_u64().unwrap();
    assert_eq!(n("missing"), 0, "every absence is a bad frame: {bad}");
    assert_eq!(n("drops"), 35 + n("late") + n("overflow"), "{bad}");
    assert!(s["frames_processed"].as_u64().unwrap() >= 30, "{s}");
}

#[test]
fn a_camera_that_stops_delivering_is_reported_reconnected_and_the_session_goes_on() {
    // cam01 stops at its 30th frame; its first reconnect attempt fails
    // (after 0.25 s), the second (0.5 s later) brings it back.
    let mut args: Vec<&str> = SMALL.to_vec();
    args.extend_from_slice(&["--duration", "5", "--inject", "stall:cam01@30/1"]);
    let tmp = tempfile::tempdir().unwrap();
    let json = tmp.path().join("status.json");
    args.extend_from_slice(&["--status-json", json.to_str().unwrap()]);
    let r = start(&args);
    let down = r.wait_for("cam01 reported down", |s| {
        camera(s, "cam01")["down"] == true || camera(s, "cam01")["reconnects"] == 1
    });
    let error = camera(&down, "cam01")["last_error"]
        .as_str()
        .unwrap()
        .to_string();
    assert!(
        error.contains("cam01"),
        "the error names the camera: {error}"
    );
    let back = r.wait_for("cam01 reconnected and delivering", |s| {
        let c = camera(s, "cam01");
        c["reconnects"] == 1 && c["down"] == false && c["frames"].as_u64().unwrap() > 40
    });
    let (code, metrics) = request(r.addr, "GET /metrics HTTP/1.1\r\n\r\n");
    assert_eq!(code, 200);
    assert!(
        metrics.contains("vocap_camera_reconnects_total{camera=\"cam01\"} 1"),
        "{metrics}"
    );
    assert!(metrics.contains("vocap_camera_reconnects_total{camera=\"cam00\"} 0"));
    assert!(metrics.contains("vocap_camera_down{camera=\"cam01\"} 0"));
    let processed = back["frames_processed"].as_u64().unwrap();
    let (success, out, err) = r.wait();
    assert!(success, "{out}\n{err}");
    assert!(out.contains("1 reconnect(s)"), "the summary says so: {out}");
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let cam = camera(&s, "cam01");
    assert_eq!(cam["ended"], false, "reconnected, not given up: {cam}");
    assert!(
        cam["last_error"]
            .as_str()
            .unwrap()
            .contains("reconnected after"),
        "{cam}"
    );
    // About 0.75 s away at 30 fps: its frames of the outage are a gap in
    // its sequence and absent from their sets, counted once as drops (the
    // gap, not also "missing"), and the others lost nothing.
    let n = |k: &str| cam[k].as_u64().unwrap();
    let missed = n("sequence_gaps");
    assert!((10..=60).contains(&missed), "{cam}");
    assert!(n("absent") >= 10, "{cam}");
    assert_eq!(
        n("missing"),
        0,
        "every absence is a frame of the gap: {cam}"
    );
    assert_eq!(
        n("drops"),
        missed + n("late") + n("overflow") + n("bad_frames"),
        "{cam}"
    );
    let other = camera(&s, "cam00");
    assert_eq!(other["sequence_gaps"], 0, "{other}");
    assert_eq!(other["reconnects"], 0, "{other}");
    let total = s["frames_processed"].as_u64().unwrap();
    assert!(total > processed, "processing went on after the reconnect");
}

#[test]
fn timestamps_jumping_backwards_are_counted_and_capture_goes_on() {
    let s = capture_to_end(&[
        "--frames",
        "60",
        "--ring",
        "64",
        "--inject",
        "backwards:cam03@40",
    ]);
    let cam = camera(&s, "cam03");
    assert!(cam["backwards"].as_u64().unwrap() >= 1, "{cam}");
    assert_eq!(cam["frames"], 60);
    assert!(s["frames_processed"].as_u64().unwrap() >= 45, "{s}");
}

fn manifest_frames(dir: &Path) -> Option<i64> {
    let text = std::fs::read_to_string(dir.join("session.toml")).unwrap();
    let v: toml::Value = toml::from_str(&text).unwrap();
    v["session"].get("frames").and_then(|f| f.as_integer())
}

fn process_ok(dir: &Path, out: &Path) -> Value {
    ok(&run(&[
        "process",
        dir.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--resolution",
        "32",
    ]));
    serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap()
}

#[test]
fn kill_9_while_recording_leaves_a_session_that_inspects_and_processes() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("rec");
    let mut r = start(
        &[
            SMALL,
            &["--duration", "60", "--record", rec.to_str().unwrap()],
        ]
        .concat(),
    );
    r.wait_for("frames recorded", |s| {
        s["recording"]["frames_written"].as_u64().unwrap_or(0) >= 40
    });
    r.child.kill().unwrap(); // SIGKILL
    r.child.wait().unwrap();
    assert_eq!(
        manifest_frames(&rec),
        None,
        "not finalized: the count is the files'"
    );
    let inspect = ok(&run(&["inspect", rec.to_str().unwrap()]));
    assert!(inspect.contains("cam00"), "{inspect}");
    let report = process_ok(&rec, &tmp.path().join("out"));
    assert!(report["frames"].as_array().unwrap().len() >= 5, "{report}");
}

#[test]
fn sigint_while_recording_finalizes_a_session_that_replays() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("rec");
    let r = start(
        &[
            SMALL,
            &["--duration", "60", "--record", rec.to_str().unwrap()],
        ]
        .concat(),
    );
    r.wait_for("frames recorded", |s| {
        s["recording"]["frames_written"].as_u64().unwrap_or(0) >= 24
    });
    interrupt(&r);
    let (success, out, err) = r.wait();
    assert!(success, "{out}\n{err}");
    assert!(err.contains("interrupted (SIGINT)"), "{err}");
    assert!(
        out.contains("recorded") && out.contains("capture summary"),
        "{out}"
    );
    let frames = manifest_frames(&rec).expect("finalized: session.toml has frames");
    assert!(frames >= 6, "{frames}");
    let ts = std::fs::read_to_string(rec.join("timestamps.csv")).unwrap();
    assert!(ts.starts_with("camera,frame,timestamp_ns,sequence\n"));
    assert!(ts.lines().count() > 24);
    assert!(
        !walk(&rec)
            .iter()
            .any(|p| p.to_string_lossy().ends_with(".partial"))
    );
    // The recording replays through the very same service.
    let json = tmp.path().join("replay.json");
    let replay = ok(&run(&[
        "capture",
        "--replay",
        rec.to_str().unwrap(),
        "--resolution",
        "32",
        "--listen",
        "127.0.0.1:0",
        "--status-json",
        json.to_str().unwrap(),
    ]));
    assert!(replay.contains("capture summary"), "{replay}");
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(s["frames_processed"].as_u64().unwrap() >= 5, "{s}");
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn a_full_disk_stops_recording_with_a_clear_message_and_keeps_earlier_frames() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("rec");
    let mut args: Vec<&str> = SMALL.to_vec();
    args.extend_from_slice(&["--frames", "30", "--record", rec.to_str().unwrap()]);
    args.extend_from_slice(&["--inject", "disk-full@20"]);
    let (success, out, err) = start(&args).wait();
    assert!(
        success,
        "capture goes on without the recording: {out}\n{err}"
    );
    assert!(
        err.contains("recording stopped early") && err.contains("os error 28"),
        "{err}"
    );
    let frames = walk(&rec.join("frames"))
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .count();
    assert_eq!(frames, 20, "the frames written before the disk filled");
    ok(&run(&["inspect", rec.to_str().unwrap()]));
    process_ok(&rec, &tmp.path().join("out"));
}

#[test]
fn replay_at_4x_realtime_stays_bounded_counts_every_set_and_answers() {
    let tmp = tempfile::tempdir().unwrap();
    let session = tmp.path().join("s");
    synth(&session, 90);
    let json = tmp.path().join("status.json");
    let mut r = start(&[
        "--replay",
        session.to_str().unwrap(),
        "--rate",
        "4",
        "--workers",
        "1",
        "--ring",
        "2",
        "--resolution",
        "48",
        "--listen",
        "127.0.0.1:0",
        "--status-json",
        json.to_str().unwrap(),
    ]);
    let mut answered = 0;
    // Poll while it runs: the status answers and the ring never holds more
    // than its capacity.
    while r.child.try_wait().unwrap().is_none() {
        // Refused or not 200: the service has just stopped.
        let Some((200, body)) = try_request(r.addr, "GET /status HTTP/1.1\r\n\r\n") else {
            break;
        };
        let s: Value = serde_json::from_str(&body).unwrap();
        assert!(
            s["queue"]["depth"].as_u64() <= s["queue"]["capacity"].as_u64(),
            "{s}"
        );
        answered += 1;
        std::thread::sleep(Duration::from_millis(100));
    }
    let (success, out, err) = r.wait();
    assert!(success, "{out}\n{err}");
    assert!(answered > 0, "the status answered while replaying");
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let n = |v: &Value| v.as_u64().unwrap();
    assert_eq!(
        n(&s["frames_processed"]) + n(&s["frames_skipped"]) + n(&s["queue"]["dropped"]),
        n(&s["frame_sets"]),
        "every frame set is processed, skipped or counted as dropped: {s}"
    );
    let delivered: u64 = s["cameras"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| n(&c["frames"]))
        .sum();
    assert_eq!(delivered, 4 * 90, "every recorded frame was delivered");
    assert!(out.contains("ring dropped"), "{out}");
}

/// `session` (written by `synth`) with every frame re-encoded as a JPEG
/// (quality 90, as recorded) in place of its PNG: a recorded JPEG session.
fn to_jpeg_session(session: &Path) {
    for cam in std::fs::read_dir(session.join("frames")).unwrap() {
        for f in std::fs::read_dir(cam.unwrap().path()).unwrap() {
            let png = f.unwrap().path();
            let image = image::open(&png).unwrap().into_rgb8();
            let jpeg = vocap::live::jpeg::encode_rgb(&image, 90).unwrap();
            std::fs::write(png.with_extension("jpg"), jpeg).unwrap();
            std::fs::remove_file(&png).unwrap();
        }
    }
}

#[test]
fn a_jpeg_replay_at_16x_realtime_processes_its_sets_and_counts_every_frame_once() {
    // 4 cameras at 640x480 offered at 16 x 30 fps: 1920 frames/s, more
    // than 2 cores decode while carving, so frames and sets are lost; how
    // many depends on what else the machine runs. What must hold however
    // starved the threads are: every frame is in one emitted set or lost
    // under one cause, every set is processed, skipped or dropped once, and
    // the sets left in the ring at the end are processed. (JPEG frames stay
    // encoded until a worker takes their set, so the ring's drops cost no
    // decode; the throughput this buys is measured, not asserted: see the
    // live replay figures in docs/LIVE.md.)
    let tmp = tempfile::tempdir().unwrap();
    let session = tmp.path().join("s");
    ok(&run(&[
        "synth",
        "--creature",
        "starfish",
        "--cameras",
        "4",
        "--size",
        "640x480",
        "--frames",
        "90",
        "--out",
        session.to_str().unwrap(),
    ]));
    to_jpeg_session(&session);
    let json = tmp.path().join("status.json");
    ok(&run(&[
        "capture",
        "--replay",
        session.to_str().unwrap(),
        "--rate",
        "16",
        "--workers",
        "1",
        "--ring",
        "2",
        "--resolution",
        "48",
        "--listen",
        "127.0.0.1:0",
        "--status-json",
        json.to_str().unwrap(),
    ]));
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let n = |v: &Value| v.as_u64().unwrap();
    let (sets, processed, skipped, dropped) = (
        n(&s["frame_sets"]),
        n(&s["frames_processed"]),
        n(&s["frames_skipped"]),
        n(&s["queue"]["dropped"]),
    );
    assert_eq!(
        processed + skipped + dropped,
        sets,
        "every frame set is processed, skipped or dropped by the ring, once: {s}"
    );
    for c in s["cameras"].as_array().unwrap() {
        let k = |key: &str| n(&c[key]);
        assert_eq!(k("frames"), 90, "every recorded frame delivered: {c}");
        assert_eq!(k("bad_frames"), 0, "640x480 from the JPEG headers: {c}");
        // Each frame is in one emitted set or lost under one cause.
        assert_eq!(
            k("frames"),
            sets - k("absent") + k("late") + k("overflow"),
            "{c}"
        );
        assert_eq!(
            k("drops"),
            k("late") + k("missing") + k("overflow") + k("bad_frames") + k("sequence_gaps"),
            "{c}"
        );
    }
    eprintln!(
        "{processed} of {sets} sets processed, {skipped} skipped, {dropped} dropped by the ring"
    );
    assert!(
        processed >= 1,
        "the worker processes what the ring holds at the end: {s}"
    );
}

#[test]
fn unpaced_replay_loses_no_frame_while_sync_waits_for_the_workers() {
    // One worker and a one-set ring: sync is blocked on the ring most of
    // the time, the cameras' frames queued behind it. That time must not
    // count against the 100 ms a set waits for its cameras (it did: sets
    // went out incomplete, their frames counted late).
    let tmp = tempfile::tempdir().unwrap();
    let session = tmp.path().join("s");
    synth(&session, 30);
    let json = tmp.path().join("status.json");
    ok(&run(&[
        "capture",
        "--replay",
        session.to_str().unwrap(),
        "--resolution",
        "48",
        "--ring",
        "1",
        "--workers",
        "1",
        "--sync-wait",
        "100",
        "--listen",
        "127.0.0.1:0",
        "--status-json",
        json.to_str().unwrap(),
    ]));
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for c in s["cameras"].as_array().unwrap() {
        assert_eq!(c["drops"], 0, "{c}");
        assert_eq!(c["absent"], 0, "{c}");
    }
    assert_eq!(s["frames_processed"], 30, "{s}");
}

#[test]
fn replay_decoded_at_half_size_runs_the_stages_on_reduced_cameras() {
    let tmp = tempfile::tempdir().unwrap();
    let session = tmp.path().join("s");
    synth(&session, 12);
    let json = tmp.path().join("status.json");
    let out = ok(&run(&[
        "capture",
        "--replay",
        session.to_str().unwrap(),
        "--decode-scale",
        "2",
        "--resolution",
        "32",
        "--no-skeleton",
        "--listen",
        "127.0.0.1:0",
        "--status-json",
        json.to_str().unwrap(),
    ]));
    assert!(out.contains("capture summary"), "{out}");
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for c in s["cameras"].as_array().unwrap() {
        // 80x60 frames against 80x60 cameras: none refused for its size.
        assert_eq!(c["bad_frames"], 0, "{c}");
        assert_eq!(c["frames"], 12, "{c}");
    }
    assert!(s["frames_processed"].as_u64().unwrap() >= 10, "{s}");
    // The subject is segmented on the 80x60 images and carved.
    assert!(s["preview"]["triangles"].as_u64().unwrap() > 0, "{s}");
    let area = s["preview"]["silhouette_px"][0].as_u64().unwrap();
    assert!(area > 0 && area < 80 * 60, "{s}");
    // A recording needs the full frames: refused, naming both flags.
    let refused = run(&[
        "capture",
        "--replay",
        session.to_str().unwrap(),
        "--decode-scale",
        "2",
        "--record",
        tmp.path().join("rec").to_str().unwrap(),
    ]);
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        err.contains("--decode-scale") && err.contains("--record"),
        "{err}"
    );
    let bad = run(&[
        "capture",
        "--replay",
        session.to_str().unwrap(),
        "--decode-scale",
        "3",
    ]);
    assert!(!bad.status.success());
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("1, 2, 4 or 8"),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
}

/// The body of a JSON answer.
fn json_body(r: &common::live::Running, path: &str) -> (u16, Value) {
    let (code, body) = request(r.addr, &format!("GET {path} HTTP/1.1\r\n\r\n"));
    (code, serde_json::from_str(&body).unwrap_or(Value::Null))
}

#[test]
fn the_live_page_gets_thumbnails_the_mesh_and_the_online_spine_of_the_latest_frame() {
    let r = start(&[SMALL, &["--duration", "120"]].concat());
    let s = r.wait_for("the online Spine tracking", |s| {
        s["spine"]["state"] == "tracking" && s["preview"]["triangles"].as_u64().unwrap_or(0) > 0
    });
    let k = s["spine"]["k"].as_u64().unwrap();
    assert!(k >= 1, "{s}");
    assert_eq!(
        s["spine"]["limbs"].as_object().unwrap().len() as u64,
        k,
        "one identity per tip limb: {s}"
    );
    assert!(
        s["tip_histogram"]
            .as_object()
            .is_some_and(|h| !h.is_empty())
    );
    assert_eq!(s["session"]["mode"], "single");

    // Thumbnails: a PNG per camera at the reduced size, 404 for others.
    let (code, png) = get_bytes(r.addr, "/camera/0.png");
    assert_eq!(code, 200);
    let thumb = image::load_from_memory(&png).expect("a PNG").to_rgb8();
    assert_eq!(
        thumb.dimensions(),
        (160, 120),
        "192 px at most: 160x120 kept"
    );
    assert_eq!(get_bytes(r.addr, "/camera/4.png").0, 404, "4 cameras: 0-3");
    assert_eq!(get_bytes(r.addr, "/camera/one.png").0, 404);

    // The mesh: the VOCM binary, every index inside the vertices.
    let (code, mesh) = get_bytes(r.addr, "/mesh");
    assert_eq!(code, 200);
    assert_eq!(&mesh[..4], b"VOCM");
    let word = |i: usize| u32::from_le_bytes(mesh[4 * i..4 * i + 4].try_into().unwrap()) as usize;
    let (nv, nt) = (word(2), word(3));
    assert!(nt > 0 && nv > 0);
    assert_eq!(mesh.len(), 16 + 12 * nv + 12 * nt);
    let indices = &mesh[16 + 12 * nv..];
    assert!(
        indices
            .chunks_exact(4)
            .all(|b| (u32::from_le_bytes(b.try_into().unwrap()) as usize) < nv)
    );

    // The Spine: limbs with identities, and the frame's skeleton.
    let (code, spine) = json_body(&r, "/spine");
    assert_eq!(code, 200);
    let limbs = spine["spine"]["limbs"].as_array().unwrap();
    assert!(limbs.iter().filter(|l| !l["id"].is_null()).count() as u64 >= k.min(1));
    assert!(
        limbs
            .iter()
            .all(|l| l["nodes"].as_array().unwrap().len() == 15)
    );
    assert!(!spine["skeleton"]["nodes"].as_array().unwrap().is_empty());
    let (code, rig) = json_body(&r, "/rig");
    assert_eq!(code, 200);
    assert_eq!(rig["cameras"].as_array().unwrap().len(), 4);
    assert_eq!(post(r.addr, "/session/stop", None), 202);
    assert_eq!(post(r.addr, "/session/stop", None), 409, "already stopping");
    assert!(r.wait().0);
}

#[test]
fn idle_sessions_start_and_stop_on_request_each_recording_its_own_directory() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("sessions");
    let r = start(
        &[
            SMALL,
            &[
                "--duration",
                "300",
                "--idle",
                "--record-root",
                root.to_str().unwrap(),
                "--token",
                "s3cret",
            ],
        ]
        .concat(),
    );
    let s = r.status();
    assert_eq!(s["session"]["state"], "idle", "{s}");
    assert!(s["recording"].is_null(), "nothing recorded while idle");
    assert_eq!(post(r.addr, "/session/start", None), 401, "token required");
    assert_eq!(
        post(r.addr, "/session/stop", Some("s3cret")),
        409,
        "not running"
    );
    for n in 1..=2 {
        assert_eq!(post(r.addr, "/session/start", Some("s3cret")), 202);
        assert_eq!(
            post(r.addr, "/session/start", Some("s3cret")),
            409,
            "already started"
        );
        r.wait_for("frames recorded", |s| {
            s["recording"]["frames_written"].as_u64().unwrap_or(0) >= 60
        });
        assert_eq!(post(r.addr, "/session/stop", Some("s3cret")), 202);
        let s = r.status();
        assert_eq!(s["session"]["state"], "idle", "{s}");
        assert_eq!(s["session"]["sessions"], n);
        let dir = root.join(format!("capture-starfish-{n:03}"));
        let frames = manifest_frames(&dir).expect("finalized: frames written in session.toml");
        assert!(frames >= 15, "session {n}: {frames} frames");
        let inspect = ok(&run(&["inspect", dir.to_str().unwrap()]));
        assert!(inspect.contains("cam03"), "{inspect}");
        // Each session's frames are numbered from 0.
        assert!(
            dir.join("frames/cam00/000000.png").is_file()
                || dir.join("frames/cam00/000000.jpg").is_file()
        );
        let last = &s["session"]["last"]["outputs"];
        assert!(
            last["k"].as_u64().is_some() || last["error"].is_string(),
            "the final Spine was attempted: {last}"
        );
    }
    assert_eq!(
        post(r.addr, "/session/stop", Some("s3cret")),
        409,
        "stopped already"
    );
    interrupt(&r);
    let (success, out, err) = r.wait();
    assert!(success, "{out}\n{err}");
}

#[test]
fn a_recorded_session_gets_its_final_spine_when_it_stops() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("rec");
    let r = start(
        &[
            SMALL,
            &["--duration", "120", "--record", rec.to_str().unwrap()],
        ]
        .concat(),
    );
    r.wait_for("skeletons kept", |s| {
        s["spine"]["session_frames"].as_u64().unwrap_or(0) >= 30
    });
    assert_eq!(post(r.addr, "/session/stop", None), 202);
    let (success, out, err) = r.wait();
    assert!(success, "{out}\n{err}");
    assert!(out.contains("final Spine"), "{out}");
    let out_dir = tmp.path().join("rec-out");
    let spine: Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("spine.json")).unwrap())
            .unwrap();
    assert_eq!(spine["format"], "vocap.spine/1");
    assert!(spine["frame_indices"].as_array().unwrap().len() >= 30);
    assert!(out_dir.join("skeletons").is_dir());
    // `vocap export` reads it like `vocap process` output.
    ok(&run(&[
        "export",
        out_dir.to_str().unwrap(),
        "--format",
        "bvh",
    ]));
}

#[test]
fn wand_calibration_capture_counts_detections_links_cameras_and_solves_at_stop() {
    let tmp = tempfile::tempdir().unwrap();
    let cal = tmp.path().join("cal/calibration.toml");
    let r = start(&[
        "--synthetic-wand",
        "--calibrate",
        "wand",
        "--calibration-out",
        cal.to_str().unwrap(),
        "--cameras",
        "4",
        "--size",
        "320x240",
        "--loop-frames",
        "60",
        "--frames",
        "90",
        "--listen",
        "127.0.0.1:0",
    ]);
    let s = r.wait_for("wand frames", |s| {
        s["calibration"]["usable_frames"].as_u64().unwrap_or(0) >= 20
    });
    let c = &s["calibration"];
    assert_eq!(c["mode"], "wand");
    let cams = c["cameras"].as_array().unwrap();
    assert_eq!(cams.len(), 4);
    for cam in cams {
        assert!(cam["detected"].as_u64().unwrap() > 0, "{cam}");
        assert_eq!(cam["heat"].as_array().unwrap().len(), 10);
        assert!(cam["coverage"].as_f64().unwrap() > 0.0);
    }
    assert!(!c["pairs"].as_array().unwrap().is_empty());
    let (success, out, err) = r.wait();
    assert!(success, "{out}\n{err}");
    assert!(out.contains("wand capture"), "{out}");
    let text = std::fs::read_to_string(&cal).unwrap();
    assert!(
        text.contains("[cam_0]") && text.contains("[metadata]"),
        "{text}"
    );
    let report: Value = serde_json::from_str(
        &std::fs::read_to_string(cal.with_file_name("calibration.report.json")).unwrap(),
    )
    .unwrap();
    let rms = report["solve"]["rms_px"].as_f64().unwrap();
    assert!(rms < 1.0, "the solve fits the detections: {rms} px");
    assert_eq!(report["live"]["connected"], true);
}

#[test]
fn checkerboard_capture_says_it_needs_opencv() {
    let out = run(&[
        "capture",
        "--synthetic-wand",
        "--calibrate",
        "checkerboard",
        "--calibration-out",
        "/nonexistent/c.toml",
        "--cameras",
        "2",
        "--size",
        "32x24",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("opencv"), "{err}");
}

#[test]
fn a_host_name_is_a_listen_address_and_the_live_page_url_is_printed() {
    let mut args: Vec<&str> = vec!["capture"];
    args.extend_from_slice(SMALL);
    let i = args.iter().position(|a| *a == "--listen").unwrap();
    args[i + 1] = "localhost:0";
    args.extend_from_slice(&["--frames", "2"]);
    let out = run(&args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("live page on http://127.0.0.1:"), "{err}");
    // Not a host name: refused, saying what is expected.
    args[i + 1] = "localhost";
    let out = run(&args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("HOST:PORT"), "{err}");
}
