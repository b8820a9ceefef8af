//! Tests of the synthetic wand footage: motion, prior, validation, the
//! session written.

use super::*;
use crate::session::Calibration;
use crate::source::synthetic::stage::stage_cameras;

fn stage() -> StageConfig {
    StageConfig {
        cameras: 8,
        width: 320,
        height: 240,
        ..StageConfig::default()
    }
}

#[test]
fn the_wand_keeps_its_length_and_stays_inside_the_volume() {
    let config = WandConfig::default();
    let volume = StageConfig::default().volume;
    let poses = wand_motion(&config, &volume, 600, 0);
    for (i, p) in poses.iter().enumerate() {
        assert!(((p.markers[0] - p.markers[1]).norm() - config.length).abs() < 1e-12);
        for (m, c) in p.markers.iter().enumerate() {
            let r = config.radius(m);
            for k in 0..3 {
                assert!(
                    c[k] - r >= volume.min[k] - 1e-12 && c[k] + r <= volume.max[k] + 1e-12,
                    "frame {i}: marker {m} at {c:?} leaves the volume"
                );
            }
        }
    }
}

#[test]
fn the_wand_covers_the_volume_in_varied_orientations_smoothly() {
    let config = WandConfig::default();
    let volume = StageConfig::default().volume;
    let poses = wand_motion(&config, &volume, 600, 3);
    let centres: Vec<Point3> = poses
        .iter()
        .map(|p| nalgebra::center(&p.markers[0], &p.markers[1]))
        .collect();
    // Every octant of the volume is visited by the wand's centre.
    let mid = volume.centre();
    let mut octants = [0usize; 8];
    for c in &centres {
        let o =
            (c.x > mid.x) as usize | ((c.y > mid.y) as usize) << 1 | ((c.z > mid.z) as usize) << 2;
        octants[o] += 1;
    }
    assert!(octants.iter().all(|&n| n >= 20), "{octants:?}");
    // Directions span the sphere: near-horizontal and steep, every
    // azimuth quadrant.
    let dirs: Vec<Vector3> = poses
        .iter()
        .map(|p| (p.markers[0] - p.markers[1]).normalize())
        .collect();
    assert!(dirs.iter().any(|d| d.z.abs() < 0.1));
    assert!(dirs.iter().any(|d| d.z > 0.8) && dirs.iter().any(|d| d.z < -0.8));
    for q in 0..4 {
        let lo = q as f64 * std::f64::consts::FRAC_PI_2 - std::f64::consts::PI;
        assert!(dirs.iter().any(|d| {
            let a = d.y.atan2(d.x);
            a >= lo && a < lo + std::f64::consts::FRAC_PI_2 && d.z.abs() < 0.7
        }));
    }
    // Smooth: no marker jumps more than 5 cm between frames.
    for w in poses.windows(2) {
        for m in 0..2 {
            assert!((w[1].markers[m] - w[0].markers[m]).norm() < 0.05);
        }
    }
    // Deterministic from the seed, different across seeds.
    assert_eq!(poses, wand_motion(&config, &volume, 600, 3));
    assert_ne!(poses, wand_motion(&config, &volume, 600, 4));
}

#[test]
fn the_prior_is_off_by_what_a_board_calibration_and_a_tape_measure_leave() {
    let truth = stage_cameras(&StageConfig::default()).unwrap();
    let error = PriorError::default();
    let prior = prior_cameras(&truth, &error, 0);
    let (mut longer, mut shorter) = (0, 0);
    for (t, p) in truth.iter().zip(&prior) {
        let rel = p.fx() / t.fx() - 1.0;
        assert!(
            rel.abs() >= 0.006 - 1e-12 && rel.abs() <= 0.012 + 1e-12,
            "{rel}"
        );
        assert!((p.fy() / t.fy() - 1.0 - rel).abs() < 1e-12);
        if rel > 0.0 {
            longer += 1;
        } else {
            shorter += 1;
        }
        let dp = ((p.cx() - t.cx()).powi(2) + (p.cy() - t.cy()).powi(2)).sqrt();
        assert!((dp - 3.0).abs() < 1e-9, "{dp}");
        let dc = (p.centre() - t.centre()).norm();
        assert!((0.025 - 1e-12..=0.05 + 1e-12).contains(&dc), "{dc}");
        let turn = (p.pose.rotation * t.pose.rotation.inverse())
            .angle()
            .to_degrees();
        assert!((1.0 - 1e-9..=2.0 + 1e-9).contains(&turn), "{turn}");
        assert_eq!(p.lens, t.lens);
        assert_eq!(p.name, t.name);
    }
    assert!(longer > 0 && shorter > 0);
    assert_eq!(prior, prior_cameras(&truth, &error, 0));
}

#[test]
fn impossible_wands_are_refused_by_what_is_wrong() {
    let volume = StageConfig::default().volume;
    let err = |w: WandConfig| w.validate(&volume).unwrap_err().to_string();
    let e = err(WandConfig {
        length: 0.9,
        ..WandConfig::default()
    });
    assert!(e.contains("does not fit the capture volume"), "{e}");
    let e = err(WandConfig {
        small_diameter: 0.06,
        ..WandConfig::default()
    });
    assert!(e.contains("must be smaller"), "{e}");
    let e = err(WandConfig {
        colour: [200, 40, 40],
        ..WandConfig::default()
    });
    assert!(e.contains("not brighter"), "{e}");
    let e = err(WandConfig {
        length: f64::NAN,
        ..WandConfig::default()
    });
    assert!(e.contains("must be positive"), "{e}");
    assert!(WandConfig::default().validate(&volume).is_ok());
}

#[test]
fn a_wand_session_holds_the_prior_and_the_truth_lies_beside_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("wand");
    let options = WandSynthOptions {
        frames: 3,
        stage: StageConfig {
            cameras: 3,
            width: 160,
            height: 120,
            ..stage()
        },
        ..WandSynthOptions::default()
    };
    let report = synthesize_wand_session(&options, &dir, &|_| {}).unwrap();
    let session = crate::session::Session::open(&dir).unwrap();
    assert_eq!(session.frame_count(), 3);
    assert_eq!(session.camera_count(), 3);
    let truth = Calibration::load(&report.calibration_truth_path).unwrap();
    // The truth file is the stage (up to the Rodrigues round trip);
    // the session's calibration is not.
    let stage_cams = stage_cameras(&options.stage).unwrap();
    for ((t, s), p) in truth
        .cameras
        .iter()
        .zip(&stage_cams)
        .zip(session.cameras().unwrap())
    {
        assert_eq!(t.matrix, s.matrix);
        assert!((t.centre() - s.centre()).norm() < 1e-12);
        assert!((p.centre() - s.centre()).norm() > 0.02);
        assert_ne!(p.matrix, s.matrix);
    }
    assert!(!report.calibration_truth_path.starts_with(&dir));
    let wand = Truth::load(&report.truth_path).unwrap();
    assert_eq!(wand.creature, WAND_CREATURE);
    assert_eq!(wand.frames.len(), 3);
    assert_eq!(wand.tip_names, ["large", "small"]);
    // The frames show two bright discs where the truth says.
    let image = session.load_frame(0, 1).unwrap().unwrap();
    for tip in &wand.frames[1].tips {
        let px = truth.cameras[0]
            .project(&Point3::from(tip.position))
            .unwrap();
        let p = image.get_pixel(px.x.round() as u32, px.y.round() as u32);
        assert!(
            p.0.iter().all(|&v| v >= 240),
            "{} at {px:?}: {p:?}",
            tip.name
        );
    }
    // A second synthesis into the same directory is refused.
    assert!(synthesize_wand_session(&options, &dir, &|_| {}).is_err());
}
