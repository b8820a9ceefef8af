//! The world frame's claims: a rig solved in its own frame and moved into
//! the frame of three wand points or of a floor board lands on the
//! synthetic stage's own world frame (floor at z = 0), to the solver's
//! accuracy, with no alignment to the truth.

use super::*;
use crate::calib::board::{BoardOptions, solve_board};
use crate::calib::solve::{WandOptions, solve_wand};
use crate::calib::synthetic::{
    BoardMotion, WandMotion, synthesize_board, synthesize_wand, unposed_prior,
};
use crate::source::synthetic::checkerboard::floor_board_pose;
use crate::source::synthetic::stage::{StageConfig, stage_cameras};
use crate::source::synthetic::wand::FLOOR_MARK_FRAMES;

fn stage(cameras: usize) -> Vec<Camera> {
    stage_cameras(&StageConfig {
        cameras,
        ..StageConfig::default()
    })
    .expect("valid stage")
}

/// Largest camera-centre distance and largest rotation angle (radians)
/// between solved and true cameras, compared as they are (no alignment).
fn rig_error(solved: &[Camera], truth: &[Camera]) -> (f64, f64) {
    solved
        .iter()
        .zip(truth)
        .map(|(s, t)| {
            (
                (s.centre() - t.centre()).norm(),
                s.pose.rotation.angle_to(&t.pose.rotation),
            )
        })
        .fold((0.0, 0.0), |(d, a), (e, b)| {
            (f64::max(d, e), f64::max(a, b))
        })
}

#[test]
fn three_points_make_a_right_handed_frame_with_z_toward_the_cameras() {
    let cams = stage(4);
    let o = Point3::new(0.1, 0.2, 0.0);
    let f = frame_from_points(
        &o,
        &Point3::new(0.5, 0.2, 0.0),
        &Point3::new(0.3, 0.6, 0.0),
        &cams,
    )
    .expect("a frame");
    assert!((f.translation - o.coords).norm() < 1e-12);
    let r = f.rotation.matrix();
    assert!(
        (r.column(0) - Vector3::x()).norm() < 1e-12,
        "x along the first two points"
    );
    assert!(
        (r.column(2) - Vector3::z()).norm() < 1e-12,
        "z up toward the cameras"
    );
    // The same three points with the third on the other side: y flips so
    // z still points up, x is kept.
    let g = frame_from_points(
        &o,
        &Point3::new(0.5, 0.2, 0.0),
        &Point3::new(0.3, -0.6, 0.0),
        &cams,
    )
    .expect("a frame");
    assert!((g.rotation.matrix().column(2) - Vector3::z()).norm() < 1e-12);
    assert!((g.rotation.matrix().column(1) - Vector3::y()).norm() < 1e-12);
    // Collinear points set no frame.
    assert!(
        frame_from_points(
            &o,
            &Point3::new(0.5, 0.2, 0.0),
            &Point3::new(0.9, 0.2, 0.0),
            &cams
        )
        .is_none()
    );
}

#[test]
fn three_wand_points_put_the_solved_rig_on_the_stage_frame() {
    let truth = stage(20);
    let synth = synthesize_wand(
        &truth,
        &WandMotion {
            frames: 300,
            floor_marks: true,
            ..WandMotion::default()
        },
    );
    let prior = unposed_prior(&truth, 0.0, 0.0, 7);
    let [origin, x_axis, xy_plane] = FLOOR_MARK_FRAMES;
    let options = WandOptions {
        world_frame: WorldFrame::WandPoints {
            origin,
            x_axis,
            xy_plane,
        },
        ..WandOptions::default()
    };
    let solution = solve_wand(&synth.observations, &prior, &options).expect("solves");
    let (centre, angle) = rig_error(&solution.cameras, &truth);
    eprintln!(
        "unaligned: centres within {:.3} mm, rotations within {:.3} mrad",
        centre * 1e3,
        angle * 1e3
    );
    // The wand points are triangulated to ~0.1 mm; the axis over the
    // marks' 0.3 m spread carries that to ~1 mm at the ring's 1.5 m.
    assert!(
        centre < 0.003,
        "camera centres {:.2} mm from the truth",
        centre * 1e3
    );
    assert!(
        angle < 2e-3,
        "camera rotations {:.3} mrad from the truth",
        angle * 1e3
    );
}

#[test]
fn a_wand_point_in_a_frame_without_the_wand_is_named() {
    let truth = stage(6);
    let mut synth = synthesize_wand(
        &truth,
        &WandMotion {
            frames: 80,
            floor_marks: true,
            ..WandMotion::default()
        },
    );
    for row in &mut synth.observations.detections {
        row[1] = None;
    }
    row_only_in_one_camera(&mut synth.observations.detections, 2);
    let prior = unposed_prior(&truth, 0.0, 0.0, 7);
    let solve = |origin, x_axis, xy_plane| {
        let options = WandOptions {
            world_frame: WorldFrame::WandPoints {
                origin,
                x_axis,
                xy_plane,
            },
            ..WandOptions::default()
        };
        solve_wand(&synth.observations, &prior, &options)
            .unwrap_err()
            .to_string()
    };
    let none = solve(0, 1, 3);
    assert!(
        none.contains("frame 1") && none.contains("seen by 0"),
        "{none}"
    );
    let one = solve(0, 3, 2);
    assert!(
        one.contains("frame 2") && one.contains("seen by 1"),
        "{one}"
    );
    let missing = solve(0, 3, 500);
    assert!(missing.contains("frame 500"), "{missing}");
}

/// Keep frame `k`'s detection in the first camera that has one only.
fn row_only_in_one_camera(detections: &mut [Vec<Option<crate::calib::WandDetection>>], k: usize) {
    let mut kept = false;
    for row in detections {
        if row[k].is_some() {
            if kept {
                row[k] = None;
            }
            kept = true;
        }
    }
}

#[test]
fn a_floor_board_puts_a_wand_rig_on_the_stage_frame() {
    let truth = stage(20);
    let synth = synthesize_wand(
        &truth,
        &WandMotion {
            frames: 300,
            ..WandMotion::default()
        },
    );
    let prior = unposed_prior(&truth, 0.0, 0.0, 7);
    let mut solution =
        solve_wand(&synth.observations, &prior, &WandOptions::default()).expect("solves");
    // The floor board seen by the true cameras, with 0.3 px noise.
    let board = synthesize_board(
        &truth,
        &BoardMotion {
            frames: 1,
            floor_board: true,
            ..BoardMotion::default()
        },
    );
    let spec = BoardMotion::default().spec;
    let views: Vec<Option<&[Point2]>> = board
        .observations
        .views
        .iter()
        .map(|v| v.first().map(|v| v.corners.as_slice()))
        .collect();
    assert!(
        views.iter().flatten().count() >= 2,
        "the stage sees the floor"
    );
    let frame = floor_board_frame(&solution.cameras, &spec, &views, 0).expect("a frame");
    move_cameras(&mut solution.cameras, &frame);
    let (centre, angle) = rig_error(&solution.cameras, &truth);
    eprintln!(
        "unaligned: centres within {:.3} mm, rotations within {:.3} mrad",
        centre * 1e3,
        angle * 1e3
    );
    assert!(
        centre < 0.003,
        "camera centres {:.2} mm from the truth",
        centre * 1e3
    );
    assert!(
        angle < 2e-3,
        "camera rotations {:.3} mrad from the truth",
        angle * 1e3
    );

    let blind: Vec<Option<&[Point2]>> = vec![None; truth.len()];
    let err = floor_board_frame(&solution.cameras, &spec, &blind, 7).unwrap_err();
    assert!(err.to_string().contains("frame 7"), "{err}");
}

#[test]
fn a_floor_board_as_home_pose_puts_a_board_rig_on_the_stage_frame() {
    let truth = stage(20);
    let motion = BoardMotion {
        frames: 120,
        floor_board: true,
        ..BoardMotion::default()
    };
    let board = synthesize_board(&truth, &motion);
    assert_eq!(board.poses[0], floor_board_pose());
    let exact = unposed_prior(&truth, 0.0, 0.0, 7);
    let options = BoardOptions {
        home_frame: Some(0),
        floor: true,
        ..BoardOptions::default()
    };
    let solution =
        solve_board(&board.observations, &motion.spec, Some(&exact), &options).expect("solves");
    let solved: Vec<&Camera> = solution.cameras.iter().collect();
    let matched: Vec<Camera> = solved
        .iter()
        .map(|s| {
            truth
                .iter()
                .find(|t| t.name == s.name)
                .expect("named")
                .clone()
        })
        .collect();
    let (centre, angle) = rig_error(&solution.cameras, &matched);
    eprintln!(
        "unaligned: centres within {:.3} mm, rotations within {:.3} mrad",
        centre * 1e3,
        angle * 1e3
    );
    assert!(
        centre < 0.003,
        "camera centres {:.2} mm from the truth",
        centre * 1e3
    );
    assert!(
        angle < 2e-3,
        "camera rotations {:.3} mrad from the truth",
        angle * 1e3
    );
    let floor = solution
        .board_poses
        .iter()
        .find(|p| p.frame == 0)
        .expect("the floor board is solved");
    assert!(
        floor.pose.translation.norm() < 1e-12,
        "the floor board is the origin"
    );

    let err = BoardOptions {
        floor: true,
        ..BoardOptions::default()
    }
    .validate()
    .unwrap_err();
    assert!(err.to_string().contains("home_frame"), "{err}");
}
