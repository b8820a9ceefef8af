//! The real `vocap` binary on small synthetic sessions and on bad input:
//! every failure is one clear line naming the file, camera or key.

mod common;

use common::{s, vocap_err, vocap_ok};
use std::fs;
use std::path::Path;

/// A small synthetic session (3 cameras at 64x48, 2 frames) in `dir`.
fn small_session(dir: &Path) {
    vocap_ok(&[
        "--quiet",
        "synth",
        "--creature",
        "starfish",
        "--frames",
        "2",
        "--cameras",
        "3",
        "--size",
        "64x48",
        "--out",
        s(dir),
    ]);
}

#[test]
fn demo_writes_a_session_and_says_where() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("demo");
    let stdout = vocap_ok(&[
        "--quiet",
        "demo",
        "--frames",
        "3",
        "--cameras",
        "4",
        "--size",
        "160x120",
        "--out",
        s(&out),
    ]);
    assert!(out.join("session.toml").is_file());
    assert!(tmp.path().join("demo.truth.json").is_file());
    for cam in ["cam00", "cam01", "cam02", "cam03"] {
        assert!(
            out.join("frames").join(cam).join("000002.png").is_file(),
            "{cam}"
        );
        assert!(
            out.join("background").join(format!("{cam}.png")).is_file(),
            "{cam}"
        );
    }
    // The summary table, the timings and where the outputs are.
    assert!(stdout.contains("cam03"), "{stdout}");
    assert!(stdout.contains("frame sets/s"), "{stdout}");
    assert!(stdout.contains(s(&out)), "{stdout}");
    // The volume stages ran on the replayed session: meshes and report.
    assert!(stdout.contains("processed 3 of 3 frame sets"), "{stdout}");
    assert!(stdout.contains("meshes             3 (mean"), "{stdout}");
    let processed = tmp.path().join("demo-out");
    assert!(processed.join("report.json").is_file());
    for i in 0..3 {
        assert!(
            processed.join(format!("meshes/{i:06}.ply")).is_file(),
            "mesh {i}"
        );
    }
    // A second run replaces its own previous output.
    vocap_ok(&[
        "--quiet",
        "demo",
        "--frames",
        "2",
        "--cameras",
        "4",
        "--size",
        "160x120",
        "--out",
        s(&out),
    ]);
}

#[test]
fn inspect_reports_frames_and_drops_per_camera() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    small_session(&dir);
    fs::remove_file(dir.join("frames/cam01/000001.png")).unwrap();
    let stdout = vocap_ok(&["inspect", s(&dir)]);
    let line = stdout
        .lines()
        .find(|l| l.starts_with("cam01"))
        .expect("cam01 row");
    let cols: Vec<&str> = line.split_whitespace().collect();
    assert_eq!(&cols[..4], &["cam01", "64x48", "1", "1"], "{line}");
    let line = stdout
        .lines()
        .find(|l| l.starts_with("cam00"))
        .expect("cam00 row");
    let cols: Vec<&str> = line.split_whitespace().collect();
    assert_eq!(&cols[..4], &["cam00", "64x48", "2", "0"], "{line}");
}

#[test]
fn synth_refuses_bad_options_naming_them() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("x");
    let o = s(&out);
    let err = vocap_err(&["synth", "--creature", "dragon", "--out", o]);
    assert!(err.contains("dragon") && err.contains("tarantula"), "{err}");
    let err = vocap_err(&["synth", "--size", "0x0", "--out", o]);
    assert!(err.contains("0x0"), "{err}");
    let err = vocap_err(&["synth", "--size", "abc", "--out", o]);
    assert!(err.contains("WIDTHxHEIGHT"), "{err}");
    let err = vocap_err(&["synth", "--frames", "0", "--out", o]);
    assert!(err.contains("--frames"), "{err}");
    let err = vocap_err(&["synth", "--cameras", "1", "--out", o]);
    assert!(err.contains("--cameras"), "{err}");
    let err = vocap_err(&["synth", "--scale=-2", "--out", o]);
    assert!(err.contains("--scale"), "{err}");
    assert!(!out.exists(), "nothing written on bad options");
    // An existing directory is not overwritten without --force.
    small_session(&out);
    let err = vocap_err(&[
        "synth",
        "--frames",
        "1",
        "--cameras",
        "3",
        "--size",
        "64x48",
        "--out",
        o,
    ]);
    assert!(
        err.contains("already exists") && err.contains("--force"),
        "{err}"
    );
    assert!(
        out.join("frames/cam00/000001.png").exists(),
        "the old session is intact"
    );
}

#[test]
fn inspect_names_the_culprit_of_bad_sessions() {
    let tmp = tempfile::tempdir().unwrap();

    // No such directory / no manifest.
    let missing = tmp.path().join("nope");
    let err = vocap_err(&["inspect", s(&missing)]);
    assert!(
        err.contains("nope") && err.contains("no such session directory"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let err = vocap_err(&["inspect", s(&empty)]);
    assert!(err.contains("session.toml"), "{err}");

    // Each case: a small session broken one way; `inspect` must fail with
    // one line naming every culprit.
    let case = |name: &str, expect: &[&str], spoil: &dyn Fn(&Path)| {
        let dir = tmp.path().join(name);
        small_session(&dir);
        spoil(&dir);
        let err = vocap_err(&["inspect", s(&dir)]);
        for e in expect {
            assert!(err.contains(e), "{name}: expected `{e}` in: {err}");
        }
        assert_eq!(err.trim().lines().count(), 1, "{name}: one line: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
    };
    let edit = |dir: &Path, file: &str, f: &dyn Fn(String) -> String| {
        let text = fs::read_to_string(dir.join(file)).unwrap();
        fs::write(dir.join(file), f(text)).unwrap();
    };
    case("syntax", &["session.toml", "line 1"], &|d| {
        fs::write(d.join("session.toml"), "[session\nname = 1\n").unwrap()
    });
    case("missing-key", &["session.toml", "fps"], &|d| {
        edit(d, "session.toml", &|t| {
            t.lines()
                .filter(|l| !l.starts_with("fps"))
                .map(|l| format!("{l}\n"))
                .collect()
        })
    });
    case("matrix", &["calibration.toml", "cam_0", "matrix"], &|d| {
        edit(d, "calibration.toml", &|t| {
            let start = t.find("matrix = ").unwrap();
            let end = start + t[start..].find('\n').unwrap();
            format!(
                "{}matrix = [[100.0, 0.0, 32.0], [0.0, 100.0, 24.0]]{}",
                &t[..start],
                &t[end..]
            )
        })
    });
    case("uncalibrated", &["cam02", "calibration.toml"], &|d| {
        edit(d, "calibration.toml", &|t| {
            let (start, end) = (t.find("[cam_2]").unwrap(), t.find("[metadata]").unwrap());
            format!("{}{}", &t[..start], &t[end..])
        })
    });
    // A damaged frame (of another size, or not an image) costs that frame
    // only: the session opens, with a warning naming camera and file.
    let dropped = |name: &str, expect: &[&str], spoil: &dyn Fn(&Path)| {
        let dir = tmp.path().join(name);
        small_session(&dir);
        spoil(&dir);
        let out = common::vocap(&["inspect", s(&dir)]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{name}: {err}");
        for e in expect.iter().chain(&["dropped"]) {
            assert!(err.contains(e), "{name}: expected `{e}` in: {err}");
        }
    };
    dropped("size", &["cam01", "000000.png", "32x24"], &|d| {
        image::RgbImage::new(32, 24)
            .save(d.join("frames/cam01/000000.png"))
            .unwrap()
    });
    dropped("garbage", &["cam02", "000001.png"], &|d| {
        fs::write(d.join("frames/cam02/000001.png"), b"not a png at all").unwrap()
    });
}

#[test]
fn one_q_keeps_the_summary_and_two_drop_it() {
    let tmp = tempfile::tempdir().unwrap();
    let args = |q: &'static str, out: &Path| {
        let mut a: Vec<String> = vec![q.into(), "synth".into()];
        for x in [
            "--frames",
            "1",
            "--cameras",
            "3",
            "--size",
            "64x48",
            "--out",
        ] {
            a.push(x.into());
        }
        a.push(s(out).into());
        a
    };
    let one = tmp.path().join("one");
    let a = args("-q", &one);
    let stdout = vocap_ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(stdout.contains(s(&one)), "-q still says where: {stdout}");
    let two = tmp.path().join("two");
    let a = args("-qq", &two);
    let stdout = vocap_ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(stdout.is_empty(), "-qq prints nothing: {stdout}");
    assert!(two.join("session.toml").is_file(), "but writes the session");
}

#[test]
fn the_help_names_every_export_format() {
    let help = vocap_ok(&["--help"]);
    let line = help
        .lines()
        .find(|l| l.trim_start().starts_with("export"))
        .expect("an export line");
    for f in ["BVH", "TRC", "C3D", "glTF"] {
        assert!(line.contains(f), "{line}");
    }
}

#[test]
fn synth_films_the_sparse_rig_from_one_side() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sparse");
    vocap_ok(&[
        "synth",
        "--rig",
        "sparse12",
        "--creature",
        "starfish",
        "--frames",
        "1",
        "--out",
        s(&out),
        "--quiet",
    ]);
    let session = vocap::session::Session::open(&out).unwrap();
    let cameras = session.cameras().unwrap();
    assert_eq!(cameras.len(), 12);
    assert!(cameras.iter().all(|c| (c.width, c.height) == (720, 540)));
    // One side of the volume: the widest empty arc between neighbouring
    // cameras is over a third of the circle.
    let mut azimuths: Vec<f64> = cameras
        .iter()
        .map(|c| {
            let p = c.centre();
            p.y.atan2(p.x)
        })
        .collect();
    azimuths.sort_by(f64::total_cmp);
    let tau = std::f64::consts::TAU;
    let widest = azimuths
        .windows(2)
        .map(|w| w[1] - w[0])
        .chain([azimuths[0] + tau - azimuths[11]])
        .fold(0.0, f64::max);
    assert!(widest > tau / 3.0, "widest gap {widest}");
    // --cameras and --size still override the rig's.
    let small = tmp.path().join("small");
    vocap_ok(&[
        "synth",
        "--rig",
        "sparse12",
        "--cameras",
        "5",
        "--size",
        "96x72",
        "--frames",
        "1",
        "--out",
        s(&small),
        "--quiet",
    ]);
    let cameras = vocap::session::Session::open(&small)
        .unwrap()
        .cameras()
        .unwrap()
        .to_vec();
    assert_eq!(cameras.len(), 5);
    assert!(cameras.iter().all(|c| (c.width, c.height) == (96, 72)));
    let err = vocap_err(&["synth", "--rig", "ring7", "--out", s(&small)]);
    assert!(err.contains("ring7") && err.contains("sparse12"), "{err}");
}
