//! The wands labs use besides the two-size one: two equal markers (Argus /
//! easyWand style), whose order no detector can give, and three markers
//! in a line (the optical mocap wand), identified by their spacing.

use super::*;

/// The same wand twice: as detected with markers told apart by size, and
/// as two equal markers whose order is drawn at random per camera and per
/// frame (the wand's positions independent from frame to frame, so no
/// continuity helps: every label comes from the geometry). The noise is
/// the same in both.
fn sized_and_equal(truth: &[Camera], motion: WandMotion) -> (SyntheticWand, SyntheticWand) {
    let sized = synthesize_wand(truth, &motion);
    let equal = synthesize_wand(
        truth,
        &WandMotion {
            equal_markers: true,
            ..motion
        },
    );
    assert_eq!(equal.observations.markers, crate::calib::MarkerKind::Equal);
    let detections: usize = equal
        .observations
        .detections
        .iter()
        .flatten()
        .flatten()
        .count();
    let reversed = equal.swapped.len();
    assert!(
        reversed * 3 > detections && reversed * 3 < 2 * detections,
        "{reversed} of {detections} detections reversed"
    );
    (sized, equal)
}

/// Largest distance between the camera centres of two solves, metres.
fn largest_centre_difference(a: &WandSolution, b: &WandSolution) -> f64 {
    a.cameras
        .iter()
        .zip(&b.cameras)
        .map(|(x, y)| (x.centre() - y.centre()).norm())
        .fold(0.0, f64::max)
}

#[test]
fn a_wand_of_two_equal_markers_in_arbitrary_order_solves_as_if_they_were_labelled() {
    let truth = stage(8);
    let (sized, equal) = sized_and_equal(
        &truth,
        WandMotion {
            frames: 200,
            noise_px: NOISE,
            ..WandMotion::default()
        },
    );
    let prior = unposed_prior(&truth, 0.0, 0.0, 7);
    let options = WandOptions::default();
    let labelled = solve_wand(&sized.observations, &prior, &options).expect("solves");
    let solution = solve_wand(&equal.observations, &prior, &options).expect("solves");
    assert_accurate(&solution, &truth, 6);
    let r = &solution.report;
    assert!(r.excluded.is_empty() && r.cameras.iter().all(|c| !c.flagged));
    assert_eq!(r.outliers, labelled.report.outliers, "{}", r.table());
    let d = largest_centre_difference(&solution, &labelled);
    assert!(d < 1e-6, "centres differ from the labelled solve by {d} m");
    // Declared ordered (the size a hint in every frame), the arbitrary
    // order is caught all the same: the order is never the only cue.
    let mut declared = equal.observations.clone();
    declared.markers = crate::calib::MarkerKind::Ordered;
    let solution = solve_wand(&declared, &prior, &options).expect("solves");
    assert_accurate(&solution, &truth, 6);
}

/// The equal-marker wand at the figures' size (20 cameras, 300 frames, a
/// prior 1% off in focal length, waved over the fields of view): every
/// camera solved, RMS within 15% of the noise, focal lengths within 0.5%,
/// and the same cameras as the labelled wand (whose centres are within
/// 2 mm at 600 frames, above; 300 frames of 0.3 px noise leave up to
/// 2.8 mm, `examples/wand_accuracy.rs`).
#[test]
fn twenty_cameras_are_recovered_from_equal_markers_with_refined_intrinsics() {
    let truth = stage(20);
    let (sized, equal) = sized_and_equal(
        &truth,
        WandMotion {
            frames: 300,
            noise_px: NOISE,
            volume: crate::geometry::Aabb::new([-0.6, -0.6, 0.0], [0.6, 0.6, 1.0]),
            ..WandMotion::default()
        },
    );
    let prior = unposed_prior(&truth, 0.01, 3.0, 7);
    let options = WandOptions {
        refine_intrinsics: true,
        ..WandOptions::default()
    };
    let solution = solve_wand(&equal.observations, &prior, &options).expect("solves");
    assert_eq!(solution.cameras.len(), 20);
    assert_accurate(&solution, &truth, 12);
    let labelled = solve_wand(&sized.observations, &prior, &options).expect("solves");
    let d = largest_centre_difference(&solution, &labelled);
    assert!(d < 1e-6, "centres differ from the labelled solve by {d} m");
}

/// A three-marker wand of 0.3 m whose middle marker is 0.1 m from marker 0
/// (a third of the way), waved as `motion` says.
fn three_markers(truth: &[Camera], motion: WandMotion) -> SyntheticWand {
    let synth = synthesize_wand(
        truth,
        &WandMotion {
            middle: Some(0.1),
            ..motion
        },
    );
    let with_middle = synth
        .observations
        .detections
        .iter()
        .flatten()
        .flatten()
        .filter(|d| d.middle.is_some())
        .count();
    let all = synth
        .observations
        .detections
        .iter()
        .flatten()
        .flatten()
        .count();
    assert!(
        all > 0 && with_middle == all,
        "{with_middle} of {all} with a middle"
    );
    synth
}

#[test]
fn a_three_marker_wand_uses_its_middle_marker_and_places_the_cameras_to_the_noise() {
    let truth = stage(8);
    let motion = WandMotion {
        frames: 200,
        noise_px: NOISE,
        ..WandMotion::default()
    };
    let synth = three_markers(&truth, motion.clone());
    let prior = unposed_prior(&truth, 0.0, 0.0, 7);
    let solution =
        solve_wand(&synth.observations, &prior, &WandOptions::default()).expect("solves");
    assert_accurate(&solution, &truth, 6);
    // The same detections without their middle markers: the middle marker
    // adds half as many observations again to the adjustment.
    let mut ends = synth.observations.clone();
    ends.middle = None;
    ends.detections
        .iter_mut()
        .flatten()
        .flatten()
        .for_each(|d| d.middle = None);
    let two = solve_wand(&ends, &prior, &WandOptions::default()).expect("solves");
    let count = |s: &WandSolution| -> usize {
        s.report
            .cameras
            .iter()
            .map(|c| c.observations + c.outliers)
            .sum()
    };
    assert_eq!(2 * count(&solution), 3 * count(&two));
}

#[test]
fn a_three_marker_wand_with_its_ends_in_arbitrary_order_is_oriented_by_its_middle_marker() {
    let truth = stage(8);
    let motion = WandMotion {
        frames: 200,
        noise_px: NOISE,
        ..WandMotion::default()
    };
    let ordered = three_markers(&truth, motion.clone());
    let arbitrary = three_markers(
        &truth,
        WandMotion {
            equal_markers: true,
            ..motion
        },
    );
    assert!(
        arbitrary.swapped.len() > 100,
        "{} reversed",
        arbitrary.swapped.len()
    );
    let prior = unposed_prior(&truth, 0.0, 0.0, 7);
    let options = WandOptions::default();
    let a = solve_wand(&ordered.observations, &prior, &options).expect("solves");
    let b = solve_wand(&arbitrary.observations, &prior, &options).expect("solves");
    assert_accurate(&b, &truth, 6);
    let d = largest_centre_difference(&a, &b);
    assert!(d < 1e-6, "centres differ from the ordered solve by {d} m");
}

/// The three-marker wand at the figures' size (20 cameras, 300 frames,
/// refined intrinsics from a prior 1% off, waved over the fields of view).
#[test]
fn twenty_cameras_are_recovered_from_a_three_marker_wand_with_refined_intrinsics() {
    let truth = stage(20);
    let synth = three_markers(
        &truth,
        WandMotion {
            frames: 300,
            noise_px: NOISE,
            volume: crate::geometry::Aabb::new([-0.6, -0.6, 0.0], [0.6, 0.6, 1.0]),
            ..WandMotion::default()
        },
    );
    let prior = unposed_prior(&truth, 0.01, 3.0, 7);
    let options = WandOptions {
        refine_intrinsics: true,
        ..WandOptions::default()
    };
    let solution = solve_wand(&synth.observations, &prior, &options).expect("solves");
    assert_eq!(solution.cameras.len(), 20);
    assert_accurate(&solution, &truth, 12);
}

#[test]
fn a_middle_marker_off_the_rod_is_refused_naming_it() {
    let truth = stage(4);
    let mut synth = three_markers(
        &truth,
        WandMotion {
            frames: 40,
            ..WandMotion::default()
        },
    );
    synth.observations.middle = Some(0.4);
    let prior = unposed_prior(&truth, 0.0, 0.0, 7);
    let err = solve_wand(&synth.observations, &prior, &WandOptions::default()).unwrap_err();
    assert!(err.to_string().contains("middle marker at 0.4"), "{err}");
}
