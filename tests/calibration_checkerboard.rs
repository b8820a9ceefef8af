//! Checkerboard calibration through the real CLI (thesis 4.2): `vocap synth
//! --calibration checkerboard` renders a 9x6 board moved through a reduced
//! synthetic stage (6 cameras at 640x480, 90 frames), and `vocap calibrate
//! checkerboard` detects it (OpenCV findChessboardCornersSB), solves every
//! camera's intrinsics (OpenCV calibrateCamera) and the extrinsics, checked
//! against the truth written beside the session, and vocap's refined focal
//! lengths against OpenCV's to the 0.1% target. Bad input: a camera that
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

/// `vocap calibrate checkerboard SESSION --board 9x6:0.05` and `extra`.
fn board_args<'a>(session: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "calibrate",
        "checkerboard",
        s(session),
        "--board",
        "9x6:0.05",
    ];
    args.extend_from_slice(extra);
    args
}

#[cfg(not(feature = "opencv"))]
#[test]
fn without_opencv_the_command_says_how_to_rebuild() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = board_session(tmp.path(), "board", 2, 2, "160x120");
    let err = vocap_err(&board_args(
        &dir,
        &["--out", s(&tmp.path().join("cal.toml"))],
    ));
    assert!(err.contains("--features opencv"), "{err}");
}

#[cfg(feature = "opencv")]
mod with_opencv {
    use super::*;
    use common::calibration::{frame, report};
    use vocap::calib::accuracy::{Alignment, RigAccuracy, focal_errors, rig_accuracy};

    /// `solved` against `truth`.
    fn accuracy(solved: &Calibration, truth: &Calibration, alignment: Alignment) -> RigAccuracy {
        rig_accuracy(&solved.cameras, &truth.cameras, alignment).expect("the truth's cameras")
    }

    /// The largest relative disagreement of the rig's focal lengths (fx
    /// and fy) with OpenCV's `calibrateCamera` on the same detections, as
    /// the report beside the rig lists them (`intrinsics[].focal_px`).
    fn opencv_disagreement(rig: &Calibration, json: &serde_json::Value) -> f64 {
        let opencv = json["intrinsics"].as_array().unwrap();
        rig.cameras
            .iter()
            .map(|c| {
                let o = opencv
                    .iter()
                    .find(|o| o["camera"] == c.name.as_str())
                    .expect("OpenCV's intrinsics of every solved camera");
                let f = |i: usize| o["focal_px"][i].as_f64().unwrap();
                (c.fx() / f(0) - 1.0).abs().max((c.fy() / f(1) - 1.0).abs())
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn the_rig_matches_the_truth_and_refined_focal_lengths_agree_with_opencv() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = board_session(tmp.path(), "board", 6, 90, "640x480");
        let truth = Calibration::load(tmp.path().join("board.calibration-truth.toml")).unwrap();
        // The whole rig: OpenCV's intrinsics per camera, the extrinsics
        // from the board poses, the intrinsics refined by vocap's bundle
        // adjustment on the views OpenCV kept.
        let full = tmp.path().join("full/calibration.toml");
        let stdout = vocap_ok(&board_args(
            &dir,
            &["--refine-intrinsics", "--out", s(&full), "-q"],
        ));
        assert!(
            stdout.contains("world frame = the board in frame") && stdout.contains("coverage"),
            "{stdout}"
        );
        let rig = Calibration::load(&full).unwrap();
        assert_eq!(rig.cameras.len(), 6);
        let json = report(&tmp.path().join("full/calibration.report.json"));
        assert_eq!(json["method"], "checkerboard");
        assert_eq!(json["solve"]["cameras"].as_array().unwrap().len(), 6);
        let intrinsics = json["intrinsics"].as_array().unwrap();
        assert_eq!(intrinsics.len(), 6);
        for cam in intrinsics {
            assert!(cam["views_used"].as_u64().unwrap() >= 10, "{cam}");
            assert!(cam["coverage"].as_f64().unwrap() > 0.3, "{cam}");
            assert_eq!(
                cam["views"].as_array().unwrap().len() as u64,
                cam["views_used"].as_u64().unwrap() + cam["views_rejected"].as_u64().unwrap()
            );
        }
        let fit = accuracy(&rig, &truth, Alignment::Similarity);
        let agree = opencv_disagreement(&rig, &json);
        let rig_rms = rig.metadata.error.unwrap();
        eprintln!(
            "rig: centres within {:.2} mm (mean {:.2} mm) after Umeyama, focal within {:.3}% \
             of the truth, within {:.3}% of OpenCV's, rms {rig_rms:.3} px",
            fit.centre_max * 1e3,
            fit.centre_mean * 1e3,
            100.0 * fit.focal_max,
            100.0 * agree
        );
        assert!(rig_rms < 0.2, "rms {rig_rms} px");
        assert!(
            fit.focal_max < 0.005,
            "focal lengths off by {}",
            fit.focal_max
        );
        // The 2 mm target is for the full stage (the example); 6 cameras
        // and 90 frames hold it to about a millimetre.
        assert!(
            fit.centre_max < 0.002,
            "camera centres off by up to {} m",
            fit.centre_max
        );
        // The 0.1% target, at the reduced size too.
        assert!(
            agree <= 0.001,
            "refined focal lengths differ from OpenCV's by up to {agree}"
        );
        let plot = image::open(tmp.path().join("full/calibration.png")).unwrap();
        assert!(plot.width() >= 800);

        // One camera's frames as a plain folder of images.
        let folder = dir.join("frames/cam02");
        let out = tmp.path().join("cam02.toml");
        vocap_ok(&board_args(
            &folder,
            &["--intrinsics-only", "--out", s(&out), "-q"],
        ));
        let single = Calibration::load(&out).unwrap();
        assert_eq!(single.cameras.len(), 1);
        assert_eq!(single.cameras[0].name, "cam02");
        let opencv = intrinsics.iter().find(|c| c["camera"] == "cam02").unwrap();
        // The same images give about OpenCV's same focal length (they
        // differ by 1e-5 of it: not chased).
        assert!(focal_errors(&single.cameras, &truth.cameras).unwrap().0 < 0.005);
        let (alone, in_rig) = (
            single.cameras[0].fx(),
            opencv["focal_px"][0].as_f64().unwrap(),
        );
        assert!(
            (alone / in_rig - 1.0).abs() < 1e-4,
            "cam02's focal length {alone} px from its folder, {in_rig} px in the session"
        );
        // A folder holds one camera: extrinsics need a session.
        let err = vocap_err(&board_args(&folder, &["--out", s(&out)]));
        assert!(err.contains("--intrinsics-only"), "{err}");
    }

    #[test]
    fn a_blind_camera_is_named_and_left_out_and_no_board_anywhere_is_an_error() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = board_session(tmp.path(), "blind", 4, 30, "640x480");
        let truth = Calibration::load(tmp.path().join("blind.calibration-truth.toml")).unwrap();
        // cam01 sees only its background.
        let blank = image::RgbImage::from_pixel(640, 480, image::Rgb([120, 120, 120]));
        for i in 0..30 {
            blank.save(frame(&dir, "cam01", i)).unwrap();
        }
        let out = tmp.path().join("cal.toml");
        let stdout = vocap_ok(&board_args(
            &dir,
            &["--intrinsics-only", "--out", s(&out), "-q"],
        ));
        assert!(
            stdout.contains("cam01") && stdout.contains("no board found"),
            "{stdout}"
        );
        let solved = Calibration::load(&out).unwrap();
        assert_eq!(solved.cameras.len(), 3);
        assert!(solved.camera("cam01").is_none());
        let (focal, _) = focal_errors(&solved.cameras, &truth.cameras).unwrap();
        let rms = solved.metadata.error.unwrap();
        eprintln!(
            "intrinsics only: focal within {:.3}%, rms {rms:.3} px",
            100.0 * focal
        );
        assert!(focal < 0.005, "focal lengths off by {focal}");
        assert!(rms < 0.2, "rms {rms} px");
        let json = report(&tmp.path().join("cal.report.json"));
        assert_eq!(json["method"], "checkerboard-intrinsics");
        assert_eq!(json["intrinsics"].as_array().unwrap().len(), 3);

        // No board in any image.
        for c in 0..4 {
            for i in 0..30 {
                blank.save(frame(&dir, &format!("cam{c:02}"), i)).unwrap();
            }
        }
        let err = vocap_err(&board_args(
            &dir,
            &["--out", s(&tmp.path().join("none.toml")), "-q"],
        ));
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
        let err = vocap_err(&board_args(&dir, &["--out", s(&out)]));
        assert!(
            err.contains("cam01") && err.contains("000002.png") && err.contains("160x120"),
            "{err}"
        );
        // The same in a folder of one camera.
        let folder = dir.join("frames/cam01");
        let err = vocap_err(&board_args(
            &folder,
            &["--intrinsics-only", "--out", s(&out)],
        ));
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
        let stdout = vocap_ok(&board_args(
            &dir,
            &[
                "--refine-intrinsics",
                "--world",
                "floor-board:0",
                "--out",
                s(&out),
                "-q",
            ],
        ));
        assert!(
            stdout.contains("world frame = the floor board in frame 0"),
            "{stdout}"
        );
        let rig = Calibration::load(&out).unwrap();
        let unaligned = accuracy(&rig, &truth, Alignment::None);
        let aligned = accuracy(&rig, &truth, Alignment::Similarity);
        let (centre, angle, shift) = (
            unaligned.centre_max,
            unaligned.frame_angle,
            unaligned.frame_shift,
        );
        eprintln!(
            "floor board: centres within {:.2} mm unaligned ({:.2} mm after Umeyama); the \
             frame is {:.2} mrad and {:.2} mm from the truth's",
            centre * 1e3,
            aligned.centre_max * 1e3,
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

        let err = vocap_err(&board_args(
            &dir,
            &["--world", "floor-board:900", "--out", s(&out)],
        ));
        assert!(err.contains("frame 900"), "{err}");
    }
}
