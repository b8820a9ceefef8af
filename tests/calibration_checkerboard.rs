//! Checkerboard calibration through the real CLI (issue 6): `vocap synth
//! --calibration checkerboard` renders a 9x6 board moved through a reduced
//! synthetic stage (6 cameras at 640x480, 40 frames), and `vocap calibrate
//! checkerboard` detects it (OpenCV findChessboardCornersSB), solves every
//! camera's intrinsics (OpenCV calibrateCamera) and the extrinsics, checked
//! against the truth written beside the session. Bad input: a camera that
//! never sees the board, no board anywhere, images of mixed sizes, a
//! symmetric board, a build without OpenCV. The full twenty-camera figures
//! come from `cargo run --release --features opencv --example
//! checkerboard_calibration`.

mod common;

use common::{s, vocap_err, vocap_ok};
use std::path::{Path, PathBuf};
use vocap::session::Calibration;

/// A synthetic checkerboard session `<tmp>/<name>` of `cameras` x
/// `frames` at `size`.
fn board_session(tmp: &Path, name: &str, cameras: usize, frames: usize, size: &str) -> PathBuf {
    let dir = tmp.join(name);
    let stdout = vocap_ok(&[
        "synth",
        "--calibration",
        "checkerboard",
        "--frames",
        &frames.to_string(),
        "--cameras",
        &cameras.to_string(),
        "--size",
        size,
        "--out",
        s(&dir),
        "-q",
    ]);
    assert!(stdout.contains("--board 9x6:0.05"), "{stdout}");
    dir
}

#[test]
fn synthetic_board_footage_is_a_session_with_a_prior_and_the_truth_beside_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = board_session(tmp.path(), "board", 3, 4, "320x240");
    let truth = Calibration::load(tmp.path().join("board.calibration-truth.toml")).unwrap();
    let prior = Calibration::load(dir.join("calibration.toml")).unwrap();
    assert_eq!(truth.cameras.len(), 3);
    for (t, p) in truth.cameras.iter().zip(&prior.cameras) {
        assert!((p.fx() / t.fx() - 1.0).abs() > 0.004, "{}", t.name);
    }
    assert!(tmp.path().join("board.truth.json").is_file());
    assert!(dir.join("frames/cam02/000003.png").is_file());
    // A symmetric board is refused with the reason.
    let err = vocap_err(&[
        "synth",
        "--calibration",
        "checkerboard",
        "--board",
        "8x6:0.05",
        "--out",
        s(&tmp.path().join("sym")),
        "-q",
    ]);
    assert!(err.contains("asymmetric"), "{err}");
}

#[cfg(not(feature = "opencv"))]
#[test]
fn without_opencv_the_command_says_how_to_rebuild() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = board_session(tmp.path(), "board", 2, 2, "160x120");
    let err = vocap_err(&[
        "calibrate",
        "checkerboard",
        s(&dir),
        "--board",
        "9x6:0.05",
        "--out",
        s(&tmp.path().join("cal.toml")),
    ]);
    assert!(err.contains("--features opencv"), "{err}");
}

#[cfg(feature = "opencv")]
mod with_opencv {
    use super::*;
    use vocap::geometry::Point3;
    use vocap::geometry::align::umeyama;

    fn report(path: &Path) -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    }

    fn frame(dir: &Path, camera: &str, i: usize) -> PathBuf {
        dir.join(format!("frames/{camera}/{i:06}.png"))
    }

    /// Largest relative focal-length error of `solved` against `truth`.
    fn focal_error(solved: &Calibration, truth: &Calibration) -> f64 {
        solved
            .cameras
            .iter()
            .map(|c| {
                let t = truth.camera(&c.name).expect("a true camera");
                (c.fx() / t.fx() - 1.0)
                    .abs()
                    .max((c.fy() / t.fy() - 1.0).abs())
            })
            .fold(0.0, f64::max)
    }

    /// Largest and mean camera-centre error after the best similarity
    /// (Umeyama) of the solved centres onto the true ones, metres.
    fn centre_errors(solved: &Calibration, truth: &Calibration) -> (f64, f64) {
        let (from, to): (Vec<Point3>, Vec<Point3>) = solved
            .cameras
            .iter()
            .map(|c| (c.centre(), truth.camera(&c.name).unwrap().centre()))
            .unzip();
        let align = umeyama(&from, &to, true).expect("an alignment");
        let errors: Vec<f64> = from
            .iter()
            .zip(&to)
            .map(|(a, b)| (align.apply(a) - b).norm())
            .collect();
        (
            errors.iter().copied().fold(0.0, f64::max),
            errors.iter().sum::<f64>() / errors.len() as f64,
        )
    }

    #[test]
    fn intrinsics_and_the_rig_match_the_truth_from_a_session_and_intrinsics_from_a_folder() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = board_session(tmp.path(), "board", 6, 40, "640x480");
        let truth = Calibration::load(tmp.path().join("board.calibration-truth.toml")).unwrap();
        let out = tmp.path().join("intr/calibration.toml");
        let stdout = vocap_ok(&[
            "calibrate",
            "checkerboard",
            s(&dir),
            "--board",
            "9x6:0.05",
            "--intrinsics-only",
            "--out",
            s(&out),
            "-q",
        ]);
        assert!(
            stdout.contains("cam05") && stdout.contains("coverage"),
            "{stdout}"
        );
        let solved = Calibration::load(&out).unwrap();
        assert_eq!(solved.cameras.len(), 6);
        let focal = focal_error(&solved, &truth);
        let json = report(&tmp.path().join("intr/calibration.report.json"));
        let rms = solved.metadata.error.unwrap();
        eprintln!(
            "intrinsics: focal within {:.3}%, rms {rms:.3} px",
            100.0 * focal
        );
        assert!(focal < 0.005, "focal lengths off by {focal}");
        assert!(rms < 0.2, "rms {rms} px");
        let intrinsics = json["intrinsics"].as_array().unwrap();
        assert_eq!(intrinsics.len(), 6);
        for cam in intrinsics {
            assert!(cam["views_used"].as_u64().unwrap() >= 5, "{cam}");
            assert!(cam["coverage"].as_f64().unwrap() > 0.1, "{cam}");
            assert_eq!(
                cam["views"].as_array().unwrap().len() as u64,
                cam["views_used"].as_u64().unwrap() + cam["views_rejected"].as_u64().unwrap()
            );
        }

        // The whole rig: extrinsics from the board poses, intrinsics
        // refined by vocap's bundle adjustment.
        let full = tmp.path().join("full/calibration.toml");
        let stdout = vocap_ok(&[
            "calibrate",
            "checkerboard",
            s(&dir),
            "--board",
            "9x6:0.05",
            "--refine-intrinsics",
            "--out",
            s(&full),
            "-q",
        ]);
        assert!(
            stdout.contains("world frame = the board in frame"),
            "{stdout}"
        );
        let rig = Calibration::load(&full).unwrap();
        assert_eq!(rig.cameras.len(), 6);
        let (centre, mean_centre) = centre_errors(&rig, &truth);
        let rig_focal = focal_error(&rig, &truth);
        // vocap's refined focal lengths against OpenCV's on the same
        // detections.
        let agree = rig
            .cameras
            .iter()
            .map(|c| {
                let o = solved.camera(&c.name).unwrap();
                (c.fx() / o.fx() - 1.0)
                    .abs()
                    .max((c.fy() / o.fy() - 1.0).abs())
            })
            .fold(0.0, f64::max);
        let rig_rms = rig.metadata.error.unwrap();
        eprintln!(
            "rig: centres within {:.2} mm (mean {:.2} mm), focal within {:.3}%, \
             vs OpenCV {:.3}%, rms {rig_rms:.3} px",
            centre * 1e3,
            mean_centre * 1e3,
            100.0 * rig_focal,
            100.0 * agree
        );
        assert!(rig_rms < 0.2, "rms {rig_rms} px");
        assert!(rig_focal < 0.005, "focal lengths off by {rig_focal}");
        // The 2 mm target is for the full stage (the example); 6 cameras
        // and 40 frames hold it to a few mm.
        assert!(centre < 0.006, "camera centres off by up to {centre} m");
        assert!(
            agree < 0.005,
            "refined focal lengths differ from OpenCV's by {agree}"
        );
        let json = report(&tmp.path().join("full/calibration.report.json"));
        assert_eq!(json["method"], "checkerboard");
        assert_eq!(json["solve"]["cameras"].as_array().unwrap().len(), 6);
        let plot = image::open(tmp.path().join("full/calibration.png")).unwrap();
        assert!(plot.width() >= 800);

        // One camera's frames as a plain folder of images.
        let folder = dir.join("frames/cam02");
        let out = tmp.path().join("cam02.toml");
        vocap_ok(&[
            "calibrate",
            "checkerboard",
            s(&folder),
            "--board",
            "9x6:0.05",
            "--intrinsics-only",
            "--out",
            s(&out),
            "-q",
        ]);
        let single = Calibration::load(&out).unwrap();
        assert_eq!(single.cameras.len(), 1);
        assert_eq!(single.cameras[0].name, "cam02");
        assert!(focal_error(&single, &truth) < 0.005);
        // A folder holds one camera: extrinsics need a session.
        let err = vocap_err(&[
            "calibrate",
            "checkerboard",
            s(&folder),
            "--board",
            "9x6:0.05",
            "--out",
            s(&out),
        ]);
        assert!(err.contains("--intrinsics-only"), "{err}");
    }

    #[test]
    fn a_blind_camera_is_named_and_left_out_and_no_board_anywhere_is_an_error() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = board_session(tmp.path(), "blind", 4, 30, "640x480");
        // cam01 sees only its background.
        let blank = image::RgbImage::from_pixel(640, 480, image::Rgb([120, 120, 120]));
        for i in 0..30 {
            blank.save(frame(&dir, "cam01", i)).unwrap();
        }
        let out = tmp.path().join("cal.toml");
        let stdout = vocap_ok(&[
            "calibrate",
            "checkerboard",
            s(&dir),
            "--board",
            "9x6:0.05",
            "--intrinsics-only",
            "--out",
            s(&out),
            "-q",
        ]);
        assert!(
            stdout.contains("cam01") && stdout.contains("no board found"),
            "{stdout}"
        );
        let solved = Calibration::load(&out).unwrap();
        assert_eq!(solved.cameras.len(), 3);
        assert!(solved.camera("cam01").is_none());

        // No board in any image.
        for c in 0..4 {
            for i in 0..30 {
                blank.save(frame(&dir, &format!("cam{c:02}"), i)).unwrap();
            }
        }
        let err = vocap_err(&[
            "calibrate",
            "checkerboard",
            s(&dir),
            "--board",
            "9x6:0.05",
            "--out",
            s(&tmp.path().join("none.toml")),
            "-q",
        ]);
        assert!(err.contains("no 9x6 board found in any image"), "{err}");
    }

    #[test]
    fn images_of_mixed_sizes_and_symmetric_boards_are_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = board_session(tmp.path(), "mixed", 2, 3, "320x240");
        image::RgbImage::new(160, 120)
            .save(frame(&dir, "cam01", 2))
            .unwrap();
        let out = tmp.path().join("cal.toml");
        let err = vocap_err(&[
            "calibrate",
            "checkerboard",
            s(&dir),
            "--board",
            "9x6:0.05",
            "--out",
            s(&out),
        ]);
        assert!(
            err.contains("cam01") && err.contains("000002.png") && err.contains("160x120"),
            "{err}"
        );
        // The same in a folder of one camera.
        let folder = dir.join("frames/cam01");
        let err = vocap_err(&[
            "calibrate",
            "checkerboard",
            s(&folder),
            "--board",
            "9x6:0.05",
            "--intrinsics-only",
            "--out",
            s(&out),
        ]);
        assert!(
            err.contains("camera cam01") && err.contains("000002.png") && err.contains("160x120"),
            "{err}"
        );
        let err = vocap_err(&[
            "calibrate",
            "checkerboard",
            s(&dir),
            "--board",
            "7x7:0.05",
            "--out",
            s(&out),
        ]);
        assert!(err.contains("asymmetric"), "{err}");
        assert!(!out.exists());
    }

    #[test]
    fn a_floor_board_puts_the_rig_in_the_stage_frame_without_alignment() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("floor");
        vocap_ok(&[
            "synth",
            "--calibration",
            "checkerboard",
            "--floor-marks",
            "--frames",
            "40",
            "--cameras",
            "6",
            "--size",
            "640x480",
            "--out",
            s(&dir),
            "-q",
        ]);
        let truth = Calibration::load(tmp.path().join("floor.calibration-truth.toml")).unwrap();
        let out = tmp.path().join("cal.toml");
        let stdout = vocap_ok(&[
            "calibrate",
            "checkerboard",
            s(&dir),
            "--board",
            "9x6:0.05",
            "--refine-intrinsics",
            "--world",
            "floor-board:0",
            "--out",
            s(&out),
            "-q",
        ]);
        assert!(
            stdout.contains("world frame = the floor board in frame 0"),
            "{stdout}"
        );
        let rig = Calibration::load(&out).unwrap();
        let (from, to): (Vec<Point3>, Vec<Point3>) = rig
            .cameras
            .iter()
            .map(|c| (c.centre(), truth.camera(&c.name).unwrap().centre()))
            .unzip();
        let centre = from
            .iter()
            .zip(&to)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        // The best rigid alignment of the solved centres onto the true
        // ones is the identity when the frames agree. (Camera rotations one
        // by one are no measure of the frame: with refined intrinsics a
        // principal point a few pixels off turns its camera by mrad.)
        let align = umeyama(&from, &to, false).unwrap();
        let (angle, shift) = (align.rigid.rotation.angle(), align.rigid.translation.norm());
        let (aligned, _) = centre_errors(&rig, &truth);
        eprintln!(
            "floor board: centres within {:.2} mm unaligned ({:.2} mm after Umeyama); the \
             frame is {:.2} mrad and {:.2} mm from the truth's",
            centre * 1e3,
            aligned * 1e3,
            angle * 1e3,
            shift * 1e3
        );
        // 6 cameras and 40 frames hold the rig to about a millimetre (the
        // test above); the floor board's pose adds little.
        assert!(centre < 0.003, "camera centres {centre} m from the truth");
        assert!(
            angle < 0.002,
            "the frame is turned {angle} rad from the truth's"
        );
        assert!(
            shift < 0.002,
            "the frame is moved {shift} m from the truth's"
        );

        let err = vocap_err(&[
            "calibrate",
            "checkerboard",
            s(&dir),
            "--board",
            "9x6:0.05",
            "--world",
            "floor-board:900",
            "--out",
            s(&out),
        ]);
        assert!(err.contains("frame 900"), "{err}");
    }
}
