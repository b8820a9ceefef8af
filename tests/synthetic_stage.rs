//! The synthetic stage, end to end through the real CLI: `vocap synth`
//! writes a session that replays, whose rendered foreground agrees with
//! the ground truth in every camera, and whose limb tips are seen.

mod common;

use common::{convex_hull, fill_convex, iou, s, vocap_ok};
use vocap::session::Session;
use vocap::source::FrameSource;
use vocap::source::replay::{ReplayOptions, ReplaySource};
use vocap::source::synthetic::truth::Truth;

/// Foreground threshold of the segmentation stage (thesis 4.2: 20/255).
const THRESHOLD: i16 = 20;

/// Silhouette of the truth's capsules in one camera, built only from the
/// forward camera model: dense surface samples of each capsule are
/// projected with `Camera::project`, and the pixel centres inside the
/// convex hull of each capsule's projected samples are foreground (a
/// capsule is convex; lens distortion bends its outline by far less than a
/// pixel over one bone).
fn projected_mask(
    camera: &vocap::geometry::Camera,
    truth: &vocap::source::synthetic::truth::TruthFrame,
) -> Vec<bool> {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut mask = vec![false; w * h];
    for bone in &truth.bones {
        let capsule = bone.capsule();
        let spacing = 0.25 * capsule.radius_a.min(capsule.radius_b);
        let projected: Vec<[f64; 2]> = capsule
            .surface_samples(spacing)
            .iter()
            .filter_map(|p| camera.project(p))
            .map(|p| [p.x, p.y])
            .collect();
        fill_convex(&convex_hull(&projected), w, h, &mut mask);
    }
    mask
}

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
                    .image;
                let plate = &plates[c];
                let differs: Vec<bool> = image
                    .pixels()
                    .zip(plate.pixels())
                    .map(|(a, b)| (0..3).any(|k| (a[k] as i16 - b[k] as i16).abs() > THRESHOLD))
                    .collect();
                let truth_mask = projected_mask(camera, frame);
                let fg = truth_mask.iter().filter(|&&m| m).count();
                assert!(
                    fg > 0 && fg < truth_mask.len(),
                    "{creature}: truth silhouette empty or full in {}",
                    camera.name
                );
                let score = iou(&differs, &truth_mask);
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
    }
}
