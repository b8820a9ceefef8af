//! Tests of the wand marker detector: blob geometry on drawn images, the
//! rejection reasons, accuracy on the synthetic stage's rendered wand
//! against the true projections of the ball centres, and a whole session.

use super::*;
use crate::source::synthetic::render::Renderer;
use crate::source::synthetic::stage::{StageConfig, stage_cameras};
use crate::source::synthetic::wand::{
    WandConfig, WandSynthOptions, synthesize_wand_session, wand_motion,
};
use image::Rgb;

/// A grey image with white discs `(cx, cy, r)` (pixel centres within `r`).
fn discs(w: u32, h: u32, discs: &[(f64, f64, f64)], colour: [u8; 3]) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| {
        let inside = discs
            .iter()
            .any(|&(cx, cy, r)| (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2) <= r * r);
        if inside {
            Rgb(colour)
        } else {
            Rgb([120, 110, 100])
        }
    })
}

#[test]
fn a_symmetric_blob_is_found_at_its_centre() {
    let image = discs(64, 48, &[(20.0, 15.0, 4.0), (41.5, 30.5, 3.0)], [255; 3]);
    let blobs = WandDetector::default().blobs(&image);
    assert_eq!(blobs.len(), 2);
    assert!((blobs[0].centroid[0] - 20.0).abs() < 1e-12);
    assert!((blobs[0].centroid[1] - 15.0).abs() < 1e-12);
    assert!((blobs[1].centroid[0] - 41.5).abs() < 1e-12);
    assert!((blobs[1].centroid[1] - 30.5).abs() < 1e-12);
    assert_eq!(blobs[0].area, 49);
}

#[test]
fn the_larger_marker_comes_first_wherever_it_is() {
    let d = WandDetector::default();
    let image = discs(128, 96, &[(10.0, 10.0, 2.0), (40.0, 30.0, 4.0)], [250; 3]);
    let w = d.process(&image).unwrap();
    assert!((w.markers[0][0] - 40.0).abs() < 1e-9, "{w:?}");
    assert!((w.markers[1][0] - 10.0).abs() < 1e-9, "{w:?}");
    let image = discs(128, 96, &[(10.0, 10.0, 4.0), (40.0, 30.0, 2.0)], [250; 3]);
    let w = d.process(&image).unwrap();
    assert!((w.markers[0][0] - 10.0).abs() < 1e-9, "{w:?}");
}

#[test]
fn a_three_marker_wand_is_three_blobs_in_line_ordered_by_their_spacing() {
    let d = WandDetector::new(DetectConfig {
        middle_fraction: Some(0.3),
        ..DetectConfig::default()
    });
    assert_eq!(d.config().marker_kind(), MarkerKind::Ordered);
    // Marker 0 at the right, the middle 0.3 of the way to marker 1.
    let balls = [(20.0, 20.0, 3.0), (86.0, 53.0, 3.0), (110.0, 65.0, 3.0)];
    let w = d.process(&discs(128, 96, &balls, [250; 3])).unwrap();
    assert!((w.markers[0][0] - 110.0).abs() < 1e-9, "{w:?}");
    assert!((w.markers[1][0] - 20.0).abs() < 1e-9, "{w:?}");
    assert!(
        (w.middle.expect("a middle")[0] - 86.0).abs() < 1e-9,
        "{w:?}"
    );
    let white = [255; 3];
    assert_eq!(
        d.process(&discs(128, 96, &balls[..2], white)),
        Err(Rejection::TooFew(2))
    );
    let bent = [(20.0, 20.0, 3.0), (60.0, 70.0, 3.0), (110.0, 20.0, 3.0)];
    assert_eq!(
        d.process(&discs(128, 96, &bent, white)),
        Err(Rejection::NotInLine)
    );
    let four = [balls[0], balls[1], balls[2], (60.0, 80.0, 3.0)];
    assert_eq!(
        d.process(&discs(128, 96, &four, white)),
        Err(Rejection::TooMany(4))
    );
    // A centred middle marker leaves the ends alike.
    let centred = DetectConfig {
        middle_fraction: Some(0.5),
        ..DetectConfig::default()
    };
    assert_eq!(centred.marker_kind(), MarkerKind::Equal);
}

#[test]
fn frames_with_the_wrong_blob_count_are_rejected_by_reason() {
    let d = WandDetector::default();
    let white = [255; 3];
    assert_eq!(
        d.process(&discs(64, 48, &[], white)),
        Err(Rejection::NoBlob)
    );
    assert_eq!(
        d.process(&discs(64, 48, &[(30.0, 20.0, 3.0)], white)),
        Err(Rejection::OneBlob)
    );
    let three = [(10.0, 10.0, 3.0), (30.0, 20.0, 3.0), (50.0, 40.0, 3.0)];
    assert_eq!(
        d.process(&discs(64, 48, &three, white)),
        Err(Rejection::TooMany(3))
    );
    // A lamp: a blob above 1% of the image.
    let lamp = [(10.0, 10.0, 2.0), (40.0, 25.0, 6.0)];
    assert!(matches!(
        d.process(&discs(64, 48, &lamp, white)),
        Err(Rejection::TooLarge(_))
    ));
}

#[test]
fn specks_and_coloured_highlights_are_not_markers() {
    let d = WandDetector::default();
    // Two markers plus a one-pixel speck: still a wand.
    let mut image = discs(64, 48, &[(10.0, 10.0, 3.0), (40.0, 30.0, 2.0)], [255; 3]);
    image.put_pixel(60, 5, Rgb([255, 255, 255]));
    assert!(d.process(&image).is_ok());
    // A saturated red patch is bright but not white.
    let mut image = discs(64, 48, &[(10.0, 10.0, 3.0), (40.0, 30.0, 2.0)], [255; 3]);
    for x in 50..56 {
        for y in 20..26 {
            image.put_pixel(x, y, Rgb([255, 40, 40]));
        }
    }
    assert!(d.process(&image).is_ok());
}

/// Detection error (pixels) of every rendered marker whose two balls'
/// images are well apart, per camera and frame, and the number of frames
/// where detection failed although they were apart, and of swapped pairs.
/// The error includes the perspective offset of a sphere's image (an
/// ellipse whose centre lies outward of the projected ball centre, by
/// about `f tan(theta) (r / depth)^2`: up to ~0.1 px for the large ball
/// near the image border at 640x480), which no detector can undo without
/// knowing the depth.
fn rendered_errors(stage: &StageConfig, frames: usize) -> (Vec<f64>, usize, usize, usize) {
    let cameras = stage_cameras(stage).unwrap();
    let wand = WandConfig::default();
    let poses = wand_motion(&wand, &stage.volume, frames, 1);
    let renderer = Renderer::new(cameras.clone(), 1).emissive();
    let detector = WandDetector::default();
    let (mut errors, mut failed, mut swapped, mut apart) = (Vec::new(), 0, 0, 0);
    for (i, pose) in poses.iter().enumerate() {
        let images = renderer.render_frame_set(&pose.bones(&wand), i);
        for (cam, image) in cameras.iter().zip(&images) {
            let truth: Vec<_> = pose
                .markers
                .iter()
                .map(|m| cam.project(m).unwrap())
                .collect();
            // Projected radii (upper bound): f r / depth.
            let radius = |m: usize| cam.fx() * wand.radius(m) / cam.depth(&pose.markers[m]);
            let gap = (truth[0] - truth[1]).norm() - radius(0) - radius(1);
            if gap < 3.0 {
                continue;
            }
            apart += 1;
            match detector.process(image) {
                Ok(d) => {
                    let e = |k: usize, m: usize| (d.marker(k) - truth[m]).norm();
                    if e(0, 1) + e(1, 0) < e(0, 0) + e(1, 1) {
                        swapped += 1;
                    } else {
                        errors.push(e(0, 0));
                        errors.push(e(1, 1));
                    }
                }
                Err(_) => failed += 1,
            }
        }
    }
    (errors, failed, swapped, apart)
}

#[test]
fn rendered_markers_are_found_within_a_fraction_of_a_pixel() {
    for (w, h, mean_max, worst_max) in [(320, 240, 0.15, 0.5), (640, 480, 0.12, 0.4)] {
        let stage = StageConfig {
            cameras: 6,
            width: w,
            height: h,
            ..StageConfig::default()
        };
        let (errors, failed, swapped, apart) = rendered_errors(&stage, 40);
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let worst = errors.iter().copied().fold(0.0, f64::max);
        eprintln!(
            "{w}x{h}: {} markers, mean {mean:.3} px, max {worst:.3} px, {failed} failed, {swapped} swapped of {apart}",
            errors.len()
        );
        assert_eq!(
            failed, 0,
            "{w}x{h}: frames with the balls apart but no detection"
        );
        assert_eq!(swapped, 0, "{w}x{h}: the larger ball was not first");
        assert!(apart >= 200, "{apart}");
        assert!(mean < mean_max, "{w}x{h}: mean error {mean} px");
        assert!(worst < worst_max, "{w}x{h}: worst error {worst} px");
    }
}

#[test]
fn a_session_gives_one_observation_per_camera_and_frame_set_and_counts_the_rest() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("wand");
    let options = WandSynthOptions {
        frames: 12,
        stage: StageConfig {
            cameras: 4,
            width: 320,
            height: 240,
            ..StageConfig::default()
        },
        ..WandSynthOptions::default()
    };
    synthesize_wand_session(&options, &dir, &|_| {}).unwrap();
    // Camera 2 sees nothing (blank frames); camera 3 dropped frame 5.
    let blank = RgbImage::from_pixel(320, 240, Rgb([90, 90, 90]));
    for i in 0..12 {
        blank
            .save(dir.join(format!("frames/cam02/{i:06}.png")))
            .unwrap();
    }
    std::fs::remove_file(dir.join("frames/cam03/000005.png")).unwrap();
    let session = Session::open(&dir).unwrap();
    let footage = detect_session(&session, &WandDetector::default(), 0.5, &|_, _| {}).unwrap();
    let o = &footage.observations;
    assert_eq!(o.cameras, ["cam00", "cam01", "cam02", "cam03"]);
    assert_eq!(o.frames, (0..12).collect::<Vec<_>>());
    assert_eq!(o.image_sizes, vec![(320, 240); 4]);
    assert_eq!(o.wand_length, 0.5);
    for (c, counts) in footage.cameras.iter().enumerate() {
        assert_eq!(counts.frames, 12);
        assert_eq!(
            counts.detected + counts.dropped + counts.rejected(),
            12,
            "{counts:?}"
        );
        assert_eq!(o.detections[c].iter().flatten().count(), counts.detected);
    }
    assert_eq!(footage.cameras[2].no_blob, 12);
    assert_eq!(footage.cameras[3].dropped, 1);
    assert!(o.detections[3][5].is_none());
    assert!(footage.cameras[0].detected >= 9, "{:?}", footage.cameras[0]);
    assert_eq!(footage.cameras_without_wand(), ["cam02"]);
    let err = footage.require_every_camera().unwrap_err().to_string();
    assert!(
        err.contains("camera cam02: no wand found in any of 12 frames (12 no bright blob)"),
        "{err}"
    );
    let rest = footage.without(&["cam02".to_string()]);
    assert_eq!(rest.observations.cameras, ["cam00", "cam01", "cam03"]);
    assert!(rest.require_every_camera().is_ok());
    assert!(rest.require_motion().is_ok());
}

#[test]
fn a_wand_held_still_is_degenerate_motion() {
    let still = WandDetection::pair([[100.0, 80.0], [140.0, 90.0]]);
    let footage = WandFootage {
        observations: WandObservations {
            cameras: vec!["a".into(), "b".into()],
            image_sizes: vec![(320, 240); 2],
            frames: (0..30).collect(),
            detections: vec![vec![Some(still); 30]; 2],
            wand_length: 0.5,
            middle: None,
            markers: crate::calib::MarkerKind::Ordered,
        },
        cameras: Vec::new(),
    };
    let err = footage.require_motion().unwrap_err().to_string();
    assert!(err.starts_with("the wand hardly moved"), "{err}");
}
