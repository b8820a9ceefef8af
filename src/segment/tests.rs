//! Segmentation of the synthetic stage against its exact masks, and the
//! stage's behaviour on crafted frames (black subjects, holes, noise
//! blobs, empty frames, wrong sizes).

use super::*;
use crate::source::synthetic::creature::{Creature, CreatureKind};
use crate::source::synthetic::render::Renderer;
use crate::source::synthetic::stage::{StageConfig, stage_cameras};
use crate::source::{CameraFrame, FrameSet};
use image::{GrayImage, Rgb, RgbImage};
use std::sync::Arc;

fn small_stage() -> Renderer {
    let config = StageConfig {
        cameras: 6,
        width: 160,
        height: 120,
        ..StageConfig::default()
    };
    Renderer::new(stage_cameras(&config).expect("valid stage"), 5)
}

fn frame_set(index: usize, images: Vec<Option<RgbImage>>) -> FrameSet {
    FrameSet {
        index,
        timestamp_ns: index as u64 * 1000,
        frames: images
            .into_iter()
            .map(|i| {
                i.map(|image| CameraFrame {
                    image: Arc::new(image).into(),
                    frame: index,
                    timestamp_ns: index as u64 * 1000,
                    sequence: None,
                    jpeg: None,
                })
            })
            .collect(),
    }
}

fn plates(renderer: &Renderer) -> Vec<Background> {
    renderer
        .cameras()
        .iter()
        .enumerate()
        .map(|(c, cam)| Background::from_plate(cam.name.clone(), renderer.clean_plate(c, 77)))
        .collect()
}

fn iou(s: &Silhouette, truth: &GrayImage) -> f64 {
    let (mut inter, mut union) = (0usize, 0usize);
    for (&a, &b) in s.data.iter().zip(truth.as_raw()) {
        let (a, b) = (a != 0, b != 0);
        inter += (a && b) as usize;
        union += (a || b) as usize;
    }
    if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    }
}

/// The rendered creature at `time_s` on every camera, with true masks.
fn render(
    renderer: &Renderer,
    kind: CreatureKind,
    time_s: f64,
    frame: usize,
) -> (FrameSet, Vec<GrayImage>) {
    let pose = Creature::new(kind, 1.0).unwrap().pose(time_s);
    let (images, masks): (Vec<_>, Vec<_>) = (0..renderer.cameras().len())
        .map(|c| renderer.render_with_mask(c, &pose.bones, frame as u64))
        .map(|(i, m)| (Some(i), m))
        .unzip();
    (frame_set(frame, images), masks)
}

#[test]
fn every_creature_is_segmented_as_its_true_silhouette() {
    let renderer = small_stage();
    let segmenter = Segmenter::new(SegmentConfig::default(), plates(&renderer));
    for kind in CreatureKind::ALL {
        for (k, t) in [0.0, 0.9, 1.7, 2.6, 3.3].into_iter().enumerate() {
            let (set, truth) = render(&renderer, kind, t, k);
            let masks = segmenter.process(&set).unwrap();
            for (c, (s, m)) in masks.silhouettes.iter().zip(&truth).enumerate() {
                let s = s.as_ref().expect("every camera has a frame");
                let score = iou(s, m);
                assert!(
                    score >= 0.99,
                    "{kind} at {t} s, camera {c}: IoU {score:.4} < 0.99"
                );
            }
        }
    }
}

#[test]
fn the_tarantulas_thin_legs_survive_the_default_blob_filter_at_full_resolution() {
    let renderer = Renderer::new(stage_cameras(&StageConfig::default()).unwrap(), 5);
    let segmenter = Segmenter::new(SegmentConfig::default(), Vec::new());
    let pose = Creature::new(CreatureKind::Tarantula, 1.0)
        .unwrap()
        .pose(1.3);
    for c in [0, 7, 13] {
        let cam = &renderer.cameras()[c];
        let (image, truth) = renderer.render_with_mask(c, &pose.bones, 3);
        let plate = Background::from_plate(cam.name.clone(), renderer.clean_plate(c, 77));
        let s = segmenter.segment(&image, &plate, 3).unwrap();
        let score = iou(&s, &truth);
        assert!(score >= 0.99, "camera {}: IoU {score:.4}", cam.name);
    }
}

#[test]
fn median_of_empty_frames_equals_the_clean_plate_within_the_noise() {
    let renderer = small_stage();
    for c in [0, 3] {
        let frames: Vec<RgbImage> = (0..9).map(|i| renderer.render(c, &[], i)).collect();
        let refs: Vec<&RgbImage> = frames.iter().collect();
        let bg = Background::median("cam", &refs).unwrap();
        let clean = renderer.background(c);
        let worst = bg
            .image()
            .as_raw()
            .iter()
            .zip(clean.as_raw())
            .map(|(&a, &b)| a.abs_diff(b))
            .max()
            .unwrap();
        // The noise of one frame reaches NOISE_AMPLITUDE (4); the median of
        // nine stays within it and, on average, much closer than one frame.
        assert!(worst <= 4, "camera {c}: median off by {worst}");
        let mean_error = |image: &RgbImage| {
            let total: u64 = image
                .as_raw()
                .iter()
                .zip(clean.as_raw())
                .map(|(&a, &b)| a.abs_diff(b) as u64)
                .sum();
            total as f64 / clean.as_raw().len() as f64
        };
        let (median, single) = (mean_error(bg.image()), mean_error(&frames[0]));
        assert!(
            median < 0.6 * single,
            "camera {c}: median error {median:.3} vs one frame {single:.3}"
        );
    }
}

fn grey(w: u32, h: u32) -> RgbImage {
    RgbImage::from_pixel(w, h, Rgb([120, 110, 100]))
}

fn one_camera(background: RgbImage) -> Segmenter {
    Segmenter::new(
        SegmentConfig::default(),
        vec![Background::from_plate("cam00", background)],
    )
}

fn paint_rect(
    image: &mut RgbImage,
    x: std::ops::Range<u32>,
    y: std::ops::Range<u32>,
    colour: [u8; 3],
) {
    for yy in y {
        for xx in x.clone() {
            image.put_pixel(xx, yy, Rgb(colour));
        }
    }
}

#[test]
fn a_pure_black_subject_is_foreground() {
    let mut frame = grey(64, 48);
    paint_rect(&mut frame, 10..30, 5..25, [0, 0, 0]);
    let masks = one_camera(grey(64, 48))
        .process(&frame_set(0, vec![Some(frame)]))
        .unwrap();
    let s = masks.silhouettes[0].as_ref().unwrap();
    assert_eq!(s.area(), 20 * 20);
    assert!(s.get(10, 5) && s.get(29, 24) && !s.get(30, 24));
    assert_eq!(
        s.bbox,
        Some(PixelBox {
            x0: 10,
            y0: 5,
            x1: 29,
            y1: 24
        })
    );
}

#[test]
fn holes_where_the_subject_matches_the_background_are_filled() {
    let mut frame = grey(64, 48);
    paint_rect(&mut frame, 10..40, 10..40, [250, 30, 30]);
    // A patch of the subject coloured close to the background (15
    // levels off: under the threshold, over the hole difference).
    paint_rect(&mut frame, 20..28, 18..30, [135, 110, 100]);
    let set = frame_set(0, vec![Some(frame)]);
    let filled = one_camera(grey(64, 48)).process(&set).unwrap();
    assert_eq!(filled.silhouettes[0].as_ref().unwrap().area(), 30 * 30);
    let open = Segmenter::new(
        SegmentConfig {
            fill_holes: false,
            ..SegmentConfig::default()
        },
        vec![Background::from_plate("cam00", grey(64, 48))],
    )
    .process(&set)
    .unwrap();
    assert_eq!(
        open.silhouettes[0].as_ref().unwrap().area(),
        30 * 30 - 8 * 12
    );
}

#[test]
fn background_seen_through_the_subject_stays_background() {
    let mut frame = grey(64, 48);
    paint_rect(&mut frame, 10..40, 10..40, [250, 30, 30]);
    // A window onto the background itself (within its noise).
    paint_rect(&mut frame, 20..28, 18..30, [122, 108, 101]);
    let masks = one_camera(grey(64, 48))
        .process(&frame_set(0, vec![Some(frame)]))
        .unwrap();
    let s = masks.silhouettes[0].as_ref().unwrap();
    assert_eq!(s.area(), 30 * 30 - 8 * 12);
    assert!(!s.get(24, 24));
}

#[test]
fn small_noise_blobs_are_dropped_and_the_box_ignores_them() {
    // 640x480: small means under 31 pixels by default.
    let mut frame = grey(640, 480);
    paint_rect(&mut frame, 50..90, 40..80, [20, 200, 20]);
    // Noise far from the subject: a lone pixel, a pair, an L of three, a
    // 5x5 square.
    frame.put_pixel(3, 3, Rgb([255, 255, 255]));
    paint_rect(&mut frame, 150..152, 100..101, [0, 0, 255]);
    paint_rect(&mut frame, 120..122, 10..11, [255, 0, 0]);
    frame.put_pixel(120, 11, Rgb([255, 0, 0]));
    paint_rect(&mut frame, 600..605, 400..405, [0, 0, 0]);
    // A fragment two pixels off the subject's edge is kept (blob reach).
    frame.put_pixel(91, 60, Rgb([20, 200, 20]));
    let masks = one_camera(grey(640, 480))
        .process(&frame_set(0, vec![Some(frame)]))
        .unwrap();
    let s = masks.silhouettes[0].as_ref().unwrap();
    assert_eq!(s.area(), 40 * 40 + 1);
    assert!(s.get(91, 60));
    assert_eq!(
        s.bbox,
        Some(PixelBox {
            x0: 50,
            y0: 40,
            x1: 91,
            y1: 79
        })
    );
}

#[test]
fn an_all_background_frame_gives_an_empty_silhouette() {
    let renderer = small_stage();
    let segmenter = Segmenter::new(SegmentConfig::default(), plates(&renderer));
    let images = (0..6).map(|c| Some(renderer.render(c, &[], 4))).collect();
    let masks = segmenter.process(&frame_set(4, images)).unwrap();
    assert_eq!(masks.frame, 4);
    assert_eq!(masks.timestamp_ns, 4000);
    for s in &masks.silhouettes {
        let s = s.as_ref().unwrap();
        assert_eq!((s.width, s.height), (160, 120));
        assert_eq!(s.area(), 0);
        assert_eq!(s.bbox, None);
    }
}

#[test]
fn a_missing_frame_gives_no_silhouette_for_that_camera() {
    let segmenter = Segmenter::new(
        SegmentConfig::default(),
        vec![
            Background::from_plate("cam00", grey(8, 6)),
            Background::from_plate("cam01", grey(8, 6)),
        ],
    );
    let masks = segmenter
        .process(&frame_set(2, vec![None, Some(grey(8, 6))]))
        .unwrap();
    assert!(masks.silhouettes[0].is_none());
    assert!(masks.silhouettes[1].is_some());
}

#[test]
fn a_frame_of_the_wrong_size_is_an_error_naming_the_camera() {
    let segmenter = Segmenter::new(
        SegmentConfig::default(),
        vec![
            Background::from_plate("cam00", grey(64, 48)),
            Background::from_plate("cam01", grey(64, 48)),
        ],
    );
    let err = segmenter
        .process(&frame_set(9, vec![Some(grey(64, 48)), Some(grey(48, 64))]))
        .unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(err, SegmentError::FrameSize { ref camera, frame: 9, .. } if camera == "cam01")
    );
    assert!(
        text.contains("cam01") && text.contains("48x64") && text.contains("64x48"),
        "{text}"
    );
}

#[test]
fn a_frame_set_with_the_wrong_camera_count_is_an_error() {
    let err = one_camera(grey(8, 6))
        .process(&frame_set(3, vec![Some(grey(8, 6)), Some(grey(8, 6))]))
        .unwrap_err();
    assert!(matches!(
        err,
        SegmentError::CameraCount {
            frame: 3,
            expected: 1,
            found: 2,
            ..
        }
    ));
    assert!(err.to_string().contains("cam00"));
}

#[test]
fn without_blob_reach_the_default_area_would_cut_the_tarantulas_legs() {
    // The claim behind `blob_reach`: at 640x480 the tarantula's thinnest
    // leg segments are detached fragments smaller than the default blob
    // area, so the area filter alone loses them on some camera.
    let renderer = Renderer::new(stage_cameras(&StageConfig::default()).unwrap(), 5);
    let no_reach = Segmenter::new(
        SegmentConfig {
            blob_reach: 0,
            ..SegmentConfig::default()
        },
        Vec::new(),
    );
    let pose = Creature::new(CreatureKind::Tarantula, 1.0)
        .unwrap()
        .pose(0.0);
    let worst = (0..20)
        .map(|c| {
            let cam = &renderer.cameras()[c];
            let (image, truth) = renderer.render_with_mask(c, &pose.bones, 3);
            let plate = Background::from_plate(cam.name.clone(), renderer.clean_plate(c, 77));
            iou(&no_reach.segment(&image, &plate, 3).unwrap(), &truth)
        })
        .fold(1.0, f64::min);
    assert!(worst < 0.99, "worst IoU without reach {worst:.4}");
}
