//! The synthetic stage, end to end through the real CLI: `vocap synth`
//! writes a session that replays, whose rendered foreground agrees with
//! the ground truth in every camera, and whose limb tips are seen.

mod common;

use common::{convex_hull, inside_convex, iou, projected_silhouette, s, vocap_ok};
use vocap::session::Session;
use vocap::source::FrameSource;
use vocap::source::replay::{ReplayOptions, ReplaySource};
use vocap::source::synthetic::truth::Truth;

/// Foreground threshold of the segmentation stage (thesis 4.2: 20/255).
const THRESHOLD: i16 = 20;

#[test]
fn every_creature_renders_its_truth_in_every_camera() {
    let tmp = tempfile::tempdir().unwrap();
    for creature in ["starfish", "quadruped", "biped", "tarantula"] {
        let dir = tmp.path().join(creature);
        vocap_ok(&[
            "--quiet",
            "synth",
            "--creature",
            creature,
            "--frames",
            "4",
            "--cameras",
            "6",
            "--size",
            "160x120",
            "--out",
            s(&dir),
        ]);
        let truth = Truth::load(&tmp.path().join(format!("{creature}.truth.json"))).unwrap();
        assert_eq!(truth.frames.len(), 4, "{creature}: truth frames");
        let session = Session::open(&dir).unwrap();
        let cameras = session.cameras().unwrap().to_vec();
        assert_eq!(cameras.len(), 6);
        let plates: Vec<_> = (0..6)
            .map(|c| session.load_background(c).unwrap().expect("clean plate"))
            .collect();
        let mut source = ReplaySource::new(session, ReplayOptions::default()).unwrap();
        let mut sets = 0;
        let mut worst_iou = f64::INFINITY;
        while let Some(set) = source.next_frame_set().unwrap() {
            sets += 1;
            let frame = &truth.frames[set.index];
            assert_eq!(frame.frame, set.index);
            // Every limb tip projects inside at least 4 of the 6 images.
            for tip in &frame.tips {
                let p = vocap::geometry::Point3::from(tip.position);
                let seen = cameras
                    .iter()
                    .filter(|c| c.project(&p).is_some_and(|px| c.in_image(&px)))
                    .count();
                assert!(
                    seen >= 4,
                    "{creature} frame {}: tip {} inside only {seen} images",
                    set.index,
                    tip.name
                );
            }
            // Foreground (differs from the clean plate) vs the projected truth.
            for (c, camera) in cameras.iter().enumerate() {
                let image = &set.frames[c]
                    .as_ref()
                    .expect("no drops in synthetic sessions")
                    .pixels()
                    .expect("synthetic frames are decoded");
                let plate = &plates[c];
                let differs: Vec<bool> = image
                    .pixels()
                    .zip(plate.pixels())
                    .map(|(a, b)| (0..3).any(|k| (a[k] as i16 - b[k] as i16).abs() > THRESHOLD))
                    .collect();
                let capsules: Vec<_> = frame.bones.iter().map(|b| b.capsule()).collect();
                let truth_mask = projected_silhouette(camera, &capsules);
                let fg = truth_mask.iter().filter(|&&m| m).count();
                assert!(
                    fg > 0 && fg < truth_mask.len(),
                    "{creature}: truth silhouette empty or full in {}",
                    camera.name
                );
                let score = iou(&differs, &truth_mask);
                worst_iou = worst_iou.min(score);
                assert!(
                    score >= 0.98,
                    "{creature} frame {} camera {}: IoU {score:.4} (rendered {} px, truth {fg} px)",
                    set.index,
                    camera.name,
                    differs.iter().filter(|&&m| m).count()
                );
            }
        }
        assert_eq!(sets, 4, "{creature}: replayed frame sets");
        eprintln!("{creature}: lowest foreground IoU over 4 frames x 6 cameras: {worst_iou:.4}");
    }
}

#[test]
fn hull_of_a_square_and_points_inside() {
    let pts = [[0.5, 0.5], [3.5, 0.5], [3.5, 2.5], [0.5, 2.5], [2.0, 1.0]];
    let hull = convex_hull(&pts);
    assert_eq!(hull.len(), 4);
    assert!(inside_convex(&hull, [1.0, 1.0]));
    assert!(inside_convex(&hull, [3.0, 2.0]));
    assert!(!inside_convex(&hull, [0.0, 0.0]));
    assert!(!inside_convex(&hull, [4.0, 1.0]));
    let mask = [true, false, true];
    assert!((iou(&mask, &[true, true, true]) - 2.0 / 3.0).abs() < 1e-12);
}
