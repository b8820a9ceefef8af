//! Session directory tests: write tiny sessions with [`SessionWriter`],
//! open them, and check what [`Session`] reports and what it refuses.

use super::testing::{self, H, W};
use super::*;
use rayon::prelude::*;
use std::path::Path;

fn open_err(dir: &Path) -> String {
    match Session::open(dir) {
        Ok(_) => panic!("opened a bad session {}", dir.display()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_written_session_opens_with_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    testing::write(dir.path(), 3, 5);
    let s = Session::open(dir.path()).unwrap();
    assert_eq!((s.camera_count(), s.frame_count()), (3, 5));
    for c in 0..3 {
        assert_eq!(s.frames_present(c), 5);
        assert_eq!(s.dropped(c), DropCounts::default());
    }
    let img = s.load_frame(2, 4).unwrap().unwrap();
    assert_eq!(img, testing::image(2, 4), "PNG is lossless");
    assert_eq!(
        s.load_background(0).unwrap().unwrap(),
        testing::image(0, 99)
    );
    assert!(s.load_background(1).unwrap().is_none());
    assert_eq!(s.cameras().unwrap()[1].name, "cam01");
    assert!(s.cameras().unwrap()[1].lens.is_fisheye());
    assert_eq!(s.calibration().unwrap().metadata.error, Some(0.25));
    assert!(matches!(
        s.load_frame(3, 0),
        Err(SessionError::NoSuchCamera { index: 3, count: 3 })
    ));
    assert!(matches!(
        s.load_frame(0, 5),
        Err(SessionError::FrameOutOfRange { frame: 5, .. })
    ));
}

#[test]
fn frames_can_be_written_from_many_threads() {
    let dir = tempfile::tempdir().unwrap();
    let w = SessionWriter::create(
        dir.path(),
        &testing::manifest(4, None),
        &testing::calibration(4),
    )
    .unwrap();
    (0..4 * 12).into_par_iter().for_each(|k| {
        let (c, f) = (k % 4, k / 4);
        w.write_frame(c, f, &testing::image(c, f)).unwrap();
    });
    let s = Session::open(dir.path()).unwrap();
    assert_eq!(
        s.frame_count(),
        12,
        "highest index + 1 without a frames key"
    );
    assert_eq!(
        testing::identify(&s.load_frame(3, 11).unwrap().unwrap()),
        (3, 11)
    );
}

#[test]
fn a_deleted_frame_is_a_drop_not_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let w = testing::write(dir.path(), 3, 5);
    std::fs::remove_file(w.frame_path(1, 2).unwrap()).unwrap();
    let s = Session::open(dir.path()).unwrap();
    assert!(!s.has_frame(1, 2) && s.has_frame(0, 2));
    assert!(s.load_frame(1, 2).unwrap().is_none());
    assert_eq!(s.dropped(1).missing_files, 1);
    assert_eq!(s.frames_present(1), 4);
}

#[test]
fn without_a_frames_key_the_count_is_the_highest_index_plus_one() {
    let dir = tempfile::tempdir().unwrap();
    let w = SessionWriter::create(
        dir.path(),
        &testing::manifest(2, None),
        &testing::calibration(2),
    )
    .unwrap();
    for f in [0, 1, 4] {
        w.write_frame(0, f, &testing::image(0, f)).unwrap();
    }
    w.write_frame(1, 2, &testing::image(1, 2)).unwrap();
    let s = Session::open(dir.path()).unwrap();
    assert_eq!(s.frame_count(), 5);
    assert_eq!((s.frames_present(0), s.frames_present(1)), (3, 1));
    assert_eq!(s.dropped(1).missing_files, 4);
}

#[test]
fn stray_files_are_ignored_and_jpeg_frames_are_read() {
    let dir = tempfile::tempdir().unwrap();
    let w = testing::write(dir.path(), 2, 3);
    let cam_dir = w.frame_path(0, 0).unwrap().parent().unwrap().to_path_buf();
    std::fs::write(cam_dir.join("notes.txt"), "hello").unwrap();
    std::fs::write(cam_dir.join("000001.png.partial"), "half").unwrap();
    std::fs::create_dir_all(dir.path().join("frames/unknown_cam")).unwrap();
    std::fs::remove_file(w.frame_path(1, 2).unwrap()).unwrap();
    testing::image(1, 2)
        .save(dir.path().join("frames/cam01/000002.jpg"))
        .unwrap();
    let s = Session::open(dir.path()).unwrap();
    assert_eq!(s.frames_present(0), 3);
    let jpg = s.load_frame(1, 2).unwrap().unwrap();
    assert_eq!(jpg.dimensions(), (W, H));
}

#[test]
fn the_same_frame_as_png_and_jpg_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    testing::write(dir.path(), 2, 3);
    testing::image(1, 2)
        .save(dir.path().join("frames/cam01/000002.jpg"))
        .unwrap();
    let msg = open_err(dir.path());
    assert!(
        msg.contains("\"cam01\"") && msg.contains("000002.jpg") && msg.contains("000002.png"),
        "{msg}"
    );
}

#[test]
fn a_damaged_frame_is_dropped_and_the_session_opens() {
    let dir = tempfile::tempdir().unwrap();
    let w = testing::write(dir.path(), 3, 5);
    // A header of another size, and a header that does not decode.
    image::RgbImage::new(W + 1, H)
        .save(w.frame_path(2, 3).unwrap())
        .unwrap();
    let garbled = w.frame_path(1, 0).unwrap();
    let mut bytes = std::fs::read(&garbled).unwrap();
    bytes[12..20].fill(0xff);
    std::fs::write(&garbled, bytes).unwrap();
    let s = Session::open(dir.path()).unwrap();
    assert!(!s.has_frame(2, 3) && !s.has_frame(1, 0));
    assert_eq!((s.frames_present(0), s.frames_present(1)), (5, 4));
    assert_eq!(s.frame_count(), 5);
}

#[test]
fn a_camera_none_of_whose_frames_fit_is_refused_naming_camera_and_file() {
    let dir = tempfile::tempdir().unwrap();
    let w = testing::write(dir.path(), 3, 2);
    for i in 0..2 {
        image::RgbImage::new(W + 1, H)
            .save(w.frame_path(2, i).unwrap())
            .unwrap();
    }
    let msg = open_err(dir.path());
    assert!(
        msg.contains("\"cam02\"") && msg.contains("cam02/000000.png"),
        "{msg}"
    );
    assert!(msg.contains("9x6") && msg.contains("8x6"), "{msg}");
}

#[test]
fn a_background_of_the_wrong_size_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    testing::write(dir.path(), 2, 2);
    image::RgbImage::new(W, H + 2)
        .save(dir.path().join("background/cam01.png"))
        .unwrap();
    let msg = open_err(dir.path());
    assert!(
        msg.contains("\"cam01\"") && msg.contains("background/cam01.png"),
        "{msg}"
    );
}

#[test]
fn a_frame_resized_after_open_is_refused_when_loaded() {
    let dir = tempfile::tempdir().unwrap();
    let w = testing::write(dir.path(), 2, 2);
    let s = Session::open(dir.path()).unwrap();
    image::RgbImage::new(4, 4)
        .save(w.frame_path(0, 1).unwrap())
        .unwrap();
    let msg = s.load_frame(0, 1).unwrap_err().to_string();
    assert!(
        msg.contains("\"cam00\"") && msg.contains("000001.png") && msg.contains("4x4"),
        "{msg}"
    );
}

#[test]
fn a_camera_missing_from_the_calibration_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    testing::write(dir.path(), 3, 1);
    let mut cal = testing::calibration(3);
    cal.cameras.remove(2);
    cal.save(dir.path().join(CALIBRATION_FILE)).unwrap();
    let msg = open_err(dir.path());
    assert!(
        msg.contains("\"cam02\"")
            && msg.contains("session.toml")
            && msg.contains("calibration.toml"),
        "{msg}"
    );
    // The writer refuses the same mismatch up front.
    let other = tempfile::tempdir().unwrap();
    let err = SessionWriter::create(other.path(), &testing::manifest(3, None), &cal).unwrap_err();
    assert!(err.to_string().contains("\"cam02\""), "{err}");
}

#[test]
fn a_calibration_size_other_than_the_manifest_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    testing::write(dir.path(), 2, 1);
    let mut cal = testing::calibration(2);
    cal.cameras[1].width = 16;
    cal.save(dir.path().join(CALIBRATION_FILE)).unwrap();
    let msg = open_err(dir.path());
    assert!(
        msg.contains("\"cam01\"") && msg.contains("8x6") && msg.contains("16x6"),
        "{msg}"
    );
}

#[test]
fn a_malformed_manifest_is_refused_naming_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    testing::write(dir.path(), 2, 1);
    let path = dir.path().join(MANIFEST_FILE);
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replace("fps = 10.0", "fps = \"ten\"")).unwrap();
    let msg = open_err(dir.path());
    assert!(
        msg.contains("session.toml") && msg.contains("`session.fps`"),
        "{msg}"
    );
    std::fs::write(&path, text.replace("width = 8", "width = 0")).unwrap();
    let msg = open_err(dir.path());
    assert!(
        msg.contains("session.toml") && msg.contains("`cameras[0].width`"),
        "{msg}"
    );
    std::fs::remove_file(&path).unwrap();
    let msg = open_err(dir.path());
    assert!(msg.contains("session.toml"), "{msg}");
}

#[test]
fn without_calibration_the_session_opens_but_cannot_be_processed() {
    let dir = tempfile::tempdir().unwrap();
    testing::write(dir.path(), 2, 2);
    std::fs::remove_file(dir.path().join(CALIBRATION_FILE)).unwrap();
    let s = Session::open(dir.path()).unwrap();
    assert!(s.calibration().is_none());
    let msg = s.require_calibration().unwrap_err().to_string();
    assert!(msg.contains("calibration.toml"), "{msg}");
    assert!(s.cameras().is_err());
    assert!(SessionSummary::new(&s).to_string().contains("none"));
}

#[test]
fn the_writer_refuses_wrong_sizes_and_existing_sessions() {
    let dir = tempfile::tempdir().unwrap();
    let w = SessionWriter::create(
        dir.path(),
        &testing::manifest(2, None),
        &testing::calibration(2),
    )
    .unwrap();
    let msg = w
        .write_frame(1, 7, &image::RgbImage::new(3, 3))
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("\"cam01\"") && msg.contains("000007.png") && msg.contains("3x3"),
        "{msg}"
    );
    assert!(!w.frame_path(1, 7).unwrap().exists());
    assert!(w.write_frame(2, 0, &testing::image(0, 0)).is_err());
    let again = SessionWriter::create(
        dir.path(),
        &testing::manifest(2, None),
        &testing::calibration(2),
    );
    assert!(matches!(again, Err(SessionError::AlreadyExists { .. })));
}

#[test]
fn timestamps_are_read_and_sequence_gaps_count_as_drops() {
    let dir = tempfile::tempdir().unwrap();
    let w = testing::write(dir.path(), 2, 3);
    let rec = |camera: &str, frame, timestamp_ns, sequence| TimestampRecord {
        camera: camera.into(),
        stamp: FrameTimestamp {
            frame,
            timestamp_ns,
            sequence,
        },
    };
    w.write_timestamps(&[
        rec("cam00", 0, 1_000, Some(10)),
        rec("cam00", 1, 101_000, Some(11)),
        rec("cam00", 2, 401_000, Some(14)),
        rec("cam01", 0, 2_000, None),
    ])
    .unwrap();
    let s = Session::open(dir.path()).unwrap();
    let t = s.timestamps().unwrap();
    assert_eq!(t.get(0, 2).unwrap().timestamp_ns, 401_000);
    assert_eq!(
        s.dropped(0),
        DropCounts {
            missing_files: 0,
            sequence_gaps: 2
        }
    );
    assert_eq!(s.dropped(0).total(), 2);
    let err = w.write_timestamps(&[rec("cam09", 0, 0, None)]).unwrap_err();
    assert!(err.to_string().contains("\"cam09\""), "{err}");
}

#[test]
fn the_summary_reports_what_inspect_needs_in_aligned_columns() {
    let dir = tempfile::tempdir().unwrap();
    let w = testing::write(dir.path(), 3, 4);
    std::fs::remove_file(w.frame_path(2, 1).unwrap()).unwrap();
    let s = Session::open(dir.path()).unwrap();
    let summary = SessionSummary::new(&s);
    assert_eq!(summary.cameras[2].frames_present, 3);
    assert_eq!(
        (summary.cameras[2].missing, summary.cameras[2].sequence_gaps),
        (1, 0)
    );
    assert!(summary.cameras[0].background && !summary.cameras[1].background);
    assert_eq!(summary.cameras[1].lens, Some("fisheye"));
    let c = summary.cameras[0].centre.unwrap();
    assert!((c[0] - 2.0).abs() < 1e-9 && c[1].abs() < 1e-9 && (c[2] - 1.0).abs() < 1e-9);
    let text = summary.to_string();
    for want in [
        "tiny",
        "RMS 0.250 px",
        "estimated",
        "8x6",
        "fisheye",
        "(2.000, 0.000, 1.000)",
    ] {
        assert!(text.contains(want), "{want:?} missing from\n{text}");
    }
    let rows: Vec<&str> = text
        .lines()
        .skip_while(|l| !l.starts_with("camera"))
        .take_while(|l| !l.is_empty())
        .collect();
    assert_eq!(rows.len(), 4);
    let column = |l: &str| {
        l.find("pinhole")
            .or_else(|| l.find("fisheye"))
            .or_else(|| l.find("lens"))
    };
    let first = column(rows[0]);
    assert!(
        rows.iter().all(|r| column(r) == first),
        "lens column misaligned:\n{text}"
    );
}

#[test]
fn encoded_jpeg_frames_are_stored_unchanged_and_checked() {
    let dir = tempfile::tempdir().unwrap();
    let w = SessionWriter::create(
        dir.path(),
        &testing::manifest(2, None),
        &testing::calibration(2),
    )
    .unwrap();
    let jpeg = |img: &image::RgbImage| {
        let mut bytes = Vec::new();
        image::codecs::jpeg::JpegEncoder::new(&mut bytes)
            .encode_image(img)
            .unwrap();
        bytes
    };
    let bytes = jpeg(&testing::image(1, 0));
    let path = w.write_jpeg_frame(1, 0, &bytes).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
    w.write_frame(0, 0, &testing::image(0, 0)).unwrap();
    let s = Session::open(dir.path()).unwrap();
    assert_eq!(s.load_frame(1, 0).unwrap().unwrap().dimensions(), (W, H));
    let msg = w
        .write_jpeg_frame(0, 1, &jpeg(&image::RgbImage::new(W, H + 1)))
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("\"cam00\"") && msg.contains("000001.jpg") && msg.contains("8x7"),
        "{msg}"
    );
    let msg = w
        .write_jpeg_frame(0, 2, b"garbage")
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("\"cam00\"") && msg.contains("000002.jpg"),
        "{msg}"
    );
    assert!(!dir.path().join("frames/cam00/000002.jpg").exists());
}

#[test]
fn a_stray_file_with_a_huge_frame_index_is_refused_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    testing::write(dir.path(), 2, 2);
    let stray = dir.path().join("frames/cam00/1000000000000.png");
    std::fs::write(&stray, b"not read").unwrap();
    let msg = open_err(dir.path());
    assert!(
        msg.contains("\"cam00\"") && msg.contains("1000000000000.png"),
        "{msg}"
    );
    std::fs::remove_file(&stray).unwrap();
    // Just below the limit: opens, without a dense table of that size.
    let edge = dir.path().join("frames/cam01/9999999.png");
    testing::image(1, 0).save(&edge).unwrap();
    let s = Session::open(dir.path()).unwrap();
    assert_eq!(s.frame_count(), 2, "beyond frames = 2: ignored");
}

#[test]
fn an_absurd_frames_key_is_refused_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    testing::write(dir.path(), 2, 2);
    let path = dir.path().join(MANIFEST_FILE);
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replace("frames = 2", "frames = 10000000000")).unwrap();
    let msg = open_err(dir.path());
    assert!(
        msg.contains("session.toml") && msg.contains("`session.frames`"),
        "{msg}"
    );
}

fn stamp(camera: &str, frame: usize, timestamp_ns: u64) -> TimestampRecord {
    TimestampRecord {
        camera: camera.into(),
        stamp: FrameTimestamp {
            frame,
            timestamp_ns,
            sequence: Some(frame as u64),
        },
    }
}

#[test]
fn with_timestamps_a_camera_that_stopped_early_dropped_nothing() {
    // cam01's counter ends at 1 (listed and on disk), cam00 records 0..4;
    // cam01's frame 0 is listed but its file was lost.
    let dir = tempfile::tempdir().unwrap();
    let w = SessionWriter::create(
        dir.path(),
        &testing::manifest(2, None),
        &testing::calibration(2),
    )
    .unwrap();
    let mut records = Vec::new();
    for f in 0..5 {
        w.write_frame(0, f, &testing::image(0, f)).unwrap();
        records.push(stamp("cam00", f, 1_000 + f as u64 * 100));
    }
    w.write_frame(1, 1, &testing::image(1, 1)).unwrap();
    records.push(stamp("cam01", 0, 1_010));
    records.push(stamp("cam01", 1, 1_110));
    w.write_timestamps(&records).unwrap();
    let s = Session::open(dir.path()).unwrap();
    assert_eq!(s.frame_count(), 5);
    assert_eq!(s.dropped(1).missing_files, 1, "frame 0 only, not 2..5");
    assert_eq!(s.dropped(0).missing_files, 0);
    let text = SessionSummary::new(&s).to_string();
    let cells: Vec<&str> = text
        .lines()
        .find(|l| l.starts_with("cam01"))
        .unwrap()
        .split_whitespace()
        .collect();
    assert_eq!(cells[2..5], ["1", "1", "0"], "{text}");
    assert!(
        text.contains("missing: ") && text.contains("seq gaps: "),
        "{text}"
    );
    // Without timestamps.csv frame set i needs frame i: 4 are missing.
    std::fs::remove_file(dir.path().join(TIMESTAMPS_FILE)).unwrap();
    let s = Session::open(dir.path()).unwrap();
    assert_eq!(s.dropped(1).missing_files, 4);
}

#[test]
fn timestamps_of_a_camera_removed_from_the_manifest_are_ignored() {
    let dir = tempfile::tempdir().unwrap();
    let w = testing::write(dir.path(), 2, 2);
    std::fs::write(
        dir.path().join(TIMESTAMPS_FILE),
        "camera,frame,timestamp_ns,sequence\ncam00,0,10,0\ncam07,0,11,0\ncam01,0,12,0\n",
    )
    .unwrap();
    let s = Session::open(dir.path()).unwrap();
    assert_eq!(s.timestamps().unwrap().camera(1)[0].timestamp_ns, 12);
    // The writer still refuses to write such a line.
    assert!(w.write_timestamps(&[stamp("cam07", 0, 0)]).is_err());
}

#[test]
fn the_writer_refuses_frames_beyond_the_manifest_frames() {
    let dir = tempfile::tempdir().unwrap();
    let w = testing::write(dir.path(), 2, 3);
    let msg = w
        .write_frame(1, 3, &testing::image(1, 3))
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("\"cam01\"") && msg.contains("frame 3") && msg.contains("3 frames"),
        "{msg}"
    );
    assert!(!w.frame_path(1, 3).unwrap().exists());
    let jpeg = {
        let mut bytes = Vec::new();
        image::codecs::jpeg::JpegEncoder::new(&mut bytes)
            .encode_image(&testing::image(0, 5))
            .unwrap();
        bytes
    };
    let msg = w.write_jpeg_frame(0, 5, &jpeg).unwrap_err().to_string();
    assert!(
        msg.contains("\"cam00\"") && msg.contains("frame 5"),
        "{msg}"
    );
}

#[test]
fn camera_names_that_break_timestamps_csv_are_refused_by_the_writer() {
    for bad in ["cam,00", " cam00", "cam00 "] {
        let dir = tempfile::tempdir().unwrap();
        let mut manifest = testing::manifest(2, None);
        let mut calibration = testing::calibration(2);
        manifest.cameras[0].name = bad.into();
        calibration.cameras[0].name = bad.into();
        let msg = SessionWriter::create(dir.path(), &manifest, &calibration)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("`cameras[0].name`"), "{bad:?}: {msg}");
    }
    assert!(valid_camera_name("cam00").is_ok());
    assert!(valid_camera_name("cam\n00").is_err());
}

#[test]
fn a_session_opens_from_its_manifest_path_and_other_directories_are_named() {
    let dir = tempfile::tempdir().unwrap();
    testing::write(dir.path(), 2, 2);
    let s = Session::open(dir.path().join(MANIFEST_FILE)).unwrap();
    assert_eq!(s.root(), dir.path());
    assert_eq!(s.frame_count(), 2);
    let other = tempfile::tempdir().unwrap();
    let msg = open_err(other.path());
    assert_eq!(
        msg,
        format!(
            "{} is not a vocap session directory (no session.toml)",
            other.path().display()
        )
    );
}

#[test]
fn a_session_name_makes_one_directory_that_stays_under_its_root() {
    for (name, want) in [
        ("camel-walk", "camel-walk"),
        ("x/../../../escaped", "x_.._.._.._escaped"),
        ("..", "_."),
        ("a\\b\n", "a_b"),
        ("", "session"),
    ] {
        let got = super::directory_name(name);
        assert_eq!(got, want, "{name:?}");
        let path = Path::new("/root").join(format!("{got}-001"));
        assert_eq!(path.parent(), Some(Path::new("/root")), "{name:?}");
    }
}
