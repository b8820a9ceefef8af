//! The session files through the public library API: a recorded session
//! built around a calibration written by aniposelib and images written by
//! OpenCV (fixtures/sessions/aniposelib_rig, see its make script), opened,
//! summarized and replayed.

use std::path::PathBuf;
use vocap::session::{Session, SessionSummary, SessionWriter};
use vocap::source::FrameSource;
use vocap::source::replay::{ReplayOptions, ReplaySource};

fn rig() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/sessions/aniposelib_rig")
}

#[test]
fn the_aniposelib_rig_opens_with_its_drops_and_clean_plate() {
    let s = Session::open(rig()).unwrap();
    assert_eq!(s.camera_count(), 4);
    assert_eq!(s.frame_count(), 3, "no frames key: highest index + 1");
    assert_eq!(s.fps(), 30.0);
    assert_eq!(s.cameras().unwrap()[3].width, 1920);
    assert_eq!(s.frames_present(2), 2);
    assert_eq!(s.dropped(2).missing_files, 1);
    assert_eq!(s.dropped(3).sequence_gaps, 2);
    assert!(s.background_path(0).is_some() && s.background_path(1).is_none());
    // OpenCV wrote BGR (7, 2, 0) at pixel (0, 0): RGB (0, 2, 7).
    let png = s.load_frame(0, 2).unwrap().unwrap();
    assert_eq!(png.get_pixel(0, 0).0, [0, 2, 7]);
    let jpg = s.load_frame(1, 0).unwrap().unwrap();
    assert_eq!(jpg.dimensions(), (1280, 720));
    assert!(s.load_frame(2, 1).unwrap().is_none());
}

#[test]
fn the_summary_shows_rms_volume_and_drops() {
    let text = SessionSummary::new(&Session::open(rig()).unwrap()).to_string();
    for want in [
        "aniposelib-rig",
        "RMS 0.317 px",
        "(-0.500, -0.500, 0.000) to (0.500, 0.500, 1.000) m",
        "1920x1080",
        "timestamps   yes",
    ] {
        assert!(text.contains(want), "{want:?} missing from\n{text}");
    }
    let cam02 = text.lines().find(|l| l.starts_with("cam02")).unwrap();
    let cam03 = text.lines().find(|l| l.starts_with("cam03")).unwrap();
    let cells = |l: &str| l.split_whitespace().map(String::from).collect::<Vec<_>>();
    // frames, missing files, sequence gaps.
    assert_eq!(cells(cam02)[2..5], ["2", "1", "0"], "{cam02}");
    assert_eq!(cells(cam03)[2..5], ["3", "0", "2"], "{cam03}");
}

#[test]
fn the_rig_replays_by_timestamp() {
    let mut source =
        ReplaySource::new(Session::open(rig()).unwrap(), ReplayOptions::default()).unwrap();
    assert_eq!(source.remaining(), Some(3));
    let mut present = Vec::new();
    while let Some(set) = source.next_frame_set().unwrap() {
        assert_eq!(set.frames.len(), 4);
        present.push(set.present());
        let cam03 = set.frames[3].as_ref().unwrap();
        assert_eq!(
            cam03.sequence,
            Some(100 + set.index as u64 + if set.index == 2 { 2 } else { 0 })
        );
    }
    assert_eq!(present, [4, 3, 4]);
}

#[test]
fn a_session_written_with_the_rig_calibration_reopens_identically() {
    let original = Session::open(rig()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let writer = SessionWriter::create(
        dir.path(),
        original.manifest(),
        original.calibration().unwrap(),
    )
    .unwrap();
    for c in 0..original.camera_count() {
        for f in 0..original.frame_count() {
            if let Some(img) = original.load_frame(c, f).unwrap() {
                writer.write_frame(c, f, &img).unwrap();
            }
        }
    }
    let copy = Session::open(dir.path()).unwrap();
    assert_eq!(copy.manifest(), original.manifest());
    assert_eq!(copy.frame_count(), 3);
    assert_eq!(copy.dropped(2).missing_files, 1);
    assert_eq!(
        copy.load_frame(1, 2).unwrap(),
        original.load_frame(1, 2).unwrap()
    );
    let (a, b) = (copy.cameras().unwrap(), original.cameras().unwrap());
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x.matrix, y.matrix);
        assert!((x.centre() - y.centre()).norm() < 1e-12);
    }
}
