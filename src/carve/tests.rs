//! Carving claims on the synthetic stage: 20 cameras at 320x240, exact
//! masks from the renderer, the true solid from the bones' capsules.

use super::synthetic::exact_masks;
use super::*;
use crate::geometry::{Aabb, Camera, RigidTransform};
use crate::segment::{Masks, Silhouette};
use crate::source::synthetic::Bone;
use crate::source::synthetic::creature::measure::pose_bounds;
use crate::source::synthetic::creature::{Creature, CreatureKind};
use crate::source::synthetic::render::Renderer;
use crate::source::synthetic::stage::{StageConfig, stage_cameras};
use nalgebra::{Rotation3, Vector3};

fn stage() -> (Vec<Camera>, Aabb) {
    let config = StageConfig {
        width: 320,
        height: 240,
        ..StageConfig::default()
    };
    (stage_cameras(&config).unwrap(), config.volume)
}

/// The exact silhouette of `bones` in every camera of `cameras`.
fn render_masks(cameras: &[Camera], bones: &[Bone], frame: usize) -> Masks {
    exact_masks(&Renderer::new(cameras.to_vec(), 7), bones, frame)
}

/// Per voxel of `occ`'s block, the signed distance from its centre to the
/// creature (minimum over bones; `+inf` far from every bone).
fn truth(occ: &Occupancy, bones: &[Bone]) -> Vec<f64> {
    let mut t = vec![f64::INFINITY; occ.data.len()];
    for bone in bones {
        let b = bone.capsule.bounding_box();
        let lo = [0, 1, 2].map(|a| {
            (((b.min[a] - occ.origin[a]) / occ.voxel).floor().max(0.0) as usize).min(occ.dims[a])
        });
        let hi = [0, 1, 2].map(|a| {
            (((b.max[a] - occ.origin[a]) / occ.voxel).ceil().max(0.0) as usize).min(occ.dims[a])
        });
        for k in lo[2]..hi[2] {
            for j in lo[1]..hi[1] {
                for i in lo[0]..hi[0] {
                    let at = occ.index(i, j, k);
                    t[at] = t[at].min(bone.capsule.sdf(&occ.centre(i, j, k)));
                }
            }
        }
    }
    t
}

/// The world size of the widest pixel over the capture volume: half its
/// diagonal at the farthest point of the volume from each camera.
fn pixel_reach(cameras: &[Camera], volume: &Aabb) -> f64 {
    cameras
        .iter()
        .map(|c| {
            let far = (c.centre() - volume.centre()).norm() + 0.5 * volume.diagonal();
            far / c.fx().min(c.fy()) * std::f64::consts::FRAC_1_SQRT_2
        })
        .fold(0.0, f64::max)
}

/// Scores of a carving against the truth.
struct Score {
    /// Fraction of the voxels deeper than `reach` inside the creature
    /// that were carved away (pixel discretisation cannot excuse them).
    missed_deep: f64,
    /// Fraction of all voxels inside the creature carved away (a shell
    /// within a pixel of the surface may go: the mask samples pixel
    /// centres).
    missed: f64,
    /// Volume IoU against the voxels whose centre is inside the creature.
    iou: f64,
}

fn score(occ: &Occupancy, truth: &[f64], reach: f64) -> Score {
    let (mut both, mut either, mut missed, mut solid) = (0usize, 0usize, 0usize, 0usize);
    let (mut deep, mut missed_deep) = (0usize, 0usize);
    for (&o, &d) in occ.data.iter().zip(truth) {
        let (o, t) = (o != 0, d < 0.0);
        both += (o && t) as usize;
        either += (o || t) as usize;
        solid += t as usize;
        missed += (t && !o) as usize;
        deep += (d < -reach) as usize;
        missed_deep += (d < -reach && !o) as usize;
    }
    Score {
        missed_deep: missed_deep as f64 / deep.max(1) as f64,
        missed: missed as f64 / solid.max(1) as f64,
        iou: both as f64 / either.max(1) as f64,
    }
}

fn contains_box(outer: &Aabb, inner: &Aabb) -> bool {
    (0..3).all(|a| outer.min[a] <= inner.min[a] && outer.max[a] >= inner.max[a])
}

#[test]
fn the_hull_contains_the_creature_and_fits_it_tightly() {
    let (cameras, volume) = stage();
    let reach = pixel_reach(&cameras, &volume);
    for (kind, t) in [
        (CreatureKind::Quadruped, 0.7),
        (CreatureKind::Starfish, 1.3),
    ] {
        let pose = Creature::new(kind, 1.0).unwrap().pose(t);
        let masks = render_masks(&cameras, &pose.bones, 3);
        let mut carver = Carver::new(CarveConfig::default(), cameras.clone(), volume).unwrap();
        let carving = carver.process(&masks).unwrap();
        let occ = &carving.occupancy;
        let true_box = pose_bounds(&pose);
        assert!(
            contains_box(&carving.bounds, &true_box),
            "{kind}: {:?} misses {true_box:?}",
            carving.bounds
        );
        let slack = (0..3)
            .flat_map(|a| {
                [
                    true_box.min[a] - carving.bounds.min[a],
                    carving.bounds.max[a] - true_box.max[a],
                ]
            })
            .fold(0.0, f64::max)
            / occ.voxel;
        let Score {
            missed_deep,
            missed,
            iou,
        } = score(occ, &truth(occ, &pose.bones), reach);
        let per_axis: Vec<String> = (0..3)
            .map(|a| {
                format!(
                    "{:.1}/{:.1}",
                    (true_box.min[a] - carving.bounds.min[a]) / occ.voxel,
                    (carving.bounds.max[a] - true_box.max[a]) / occ.voxel
                )
            })
            .collect();
        let search = carver
            .bounding_volume_by_search(&masks)
            .unwrap()
            .unwrap()
            .inflated(occ.voxel);
        let search_axis: Vec<String> = (0..3)
            .map(|a| {
                format!(
                    "{:.1}/{:.1}",
                    (true_box.min[a] - search.min[a]) / occ.voxel,
                    (search.max[a] - true_box.max[a]) / occ.voxel
                )
            })
            .collect();
        eprintln!("{kind}: search slack {search_axis:?}");
        eprintln!(
            "{kind}: IoU {iou:.3}, true voxels carved {missed:.4} (deeper than {:.2} voxels: {missed_deep:.5}), bounds slack {per_axis:?} voxels, dims {:?}",
            reach / occ.voxel,
            occ.dims
        );
        // The frusta's box is the exact optimum of the 2D-box definition:
        // never looser than the face search's box (with its voxel margin)
        // by more than the quarter pixel it adds to contain the outline.
        let quarter_px = 0.25 * reach / std::f64::consts::FRAC_1_SQRT_2;
        for a in 0..3 {
            assert!(
                carving.bounds.min[a] >= search.min[a] - quarter_px
                    && carving.bounds.max[a] <= search.max[a] + quarter_px,
                "{kind} axis {a}: {:?} vs search {search:?}",
                carving.bounds
            );
        }
        // What the definition leaves (frusta of 2D boxes, not of the
        // silhouettes): measured 7.2 voxels (quadruped, x) and 8.3
        // (starfish, z top) at 320x240; the face search + voxel gave 7.5
        // and 8.4 on the same frames.
        assert!(
            slack <= 9.0,
            "{kind}: bounding volume {slack:.2} voxels beyond the creature"
        );
        let dims_longest = *occ.dims.iter().max().unwrap();
        assert!(
            (128..=131).contains(&dims_longest),
            "{kind}: {:?}",
            occ.dims
        );
        assert!(
            missed_deep < 0.001,
            "{kind}: {missed_deep} of the solid deeper than a pixel carved away"
        );
        assert!(iou >= 0.85, "{kind}: IoU {iou}");
    }
}

#[test]
fn hierarchical_carving_equals_per_voxel_carving() {
    let (cameras, volume) = stage();
    let pose = Creature::new(CreatureKind::Quadruped, 1.0)
        .unwrap()
        .pose(2.1);
    let mut masks = render_masks(&cameras, &pose.bones, 5);
    for tolerate in [0, 1] {
        if tolerate == 1 {
            let s = masks.silhouettes[4].as_mut().unwrap();
            let half = s.data.len() / 2;
            s.data[..half].fill(0);
        }
        let config = CarveConfig {
            tolerate,
            ..CarveConfig::default()
        };
        let mut carver = Carver::new(config, cameras.clone(), volume).unwrap();
        let fast = carver.process(&masks).unwrap();
        let slow = carver.process_per_voxel(&masks).unwrap();
        assert!(fast.occupancy.count() > 10_000);
        assert_eq!(fast.occupancy, slow.occupancy, "tolerate {tolerate}");
        assert_eq!(fast.consistency, slow.consistency, "tolerate {tolerate}");
        assert!(carver.lattice().unwrap().table_bytes() > 0);
    }
}

#[test]
fn a_rotated_camera_is_the_one_flagged_inconsistent_on_small_and_large_rigs() {
    for (cameras_n, bad) in [(20, 7), (12, 5), (6, 2)] {
        let config = StageConfig {
            width: 320,
            height: 240,
            cameras: cameras_n,
            ..StageConfig::default()
        };
        let (cameras, volume) = (stage_cameras(&config).unwrap(), config.volume);
        for t in [1.0, 2.3] {
            let pose = Creature::new(CreatureKind::Quadruped, 1.0).unwrap().pose(t);
            // A good rig flags nobody.
            let masks = render_masks(&cameras, &pose.bones, 1);
            let mut carver = Carver::new(CarveConfig::default(), cameras.clone(), volume).unwrap();
            let good = carver.process(&masks).unwrap();
            let fractions: Vec<String> = good
                .consistency
                .iter()
                .map(|c| format!("{:.3}", c.rejected_fraction))
                .collect();
            eprintln!("{cameras_n} cameras, t {t}, good rig: {fractions:?}");
            assert_eq!(
                good.inconsistent_cameras(good.inconsistency_threshold()),
                Vec::<usize>::new(),
                "{cameras_n} cameras: threshold {:.3}",
                good.inconsistency_threshold()
            );
            // One camera turned by 2 degrees: the footage no longer matches
            // its calibration.
            let mut moved = cameras.clone();
            let tilt = Rotation3::from_axis_angle(&Vector3::x_axis(), 2f64.to_radians());
            moved[bad].pose = RigidTransform::new(tilt, Vector3::zeros()).compose(&moved[bad].pose);
            let masks = render_masks(&moved, &pose.bones, 1);
            let carving = carver.process(&masks).unwrap();
            let fractions: Vec<String> = carving
                .consistency
                .iter()
                .map(|c| format!("{:.3}", c.rejected_fraction))
                .collect();
            eprintln!("{cameras_n} cameras, t {t}, camera {bad} turned: {fractions:?}");
            let flagged = carving.inconsistent_cameras(carving.inconsistency_threshold());
            assert_eq!(flagged, vec![bad], "{cameras_n} cameras");
            let mut cleaned = Carver::new(CarveConfig::default(), cameras.clone(), volume).unwrap();
            cleaned.set_exclude(flagged).unwrap();
            let cleaned = cleaned.process(&masks).unwrap();
            assert!(cleaned.occupancy.count() > carving.occupancy.count());
            assert!(cleaned.consistency.iter().all(|c| c.camera != bad));
        }
    }
}

#[test]
fn the_inconsistency_threshold_follows_the_rig_median_above_a_floor() {
    assert_eq!(inconsistency_threshold([]), MIN_INCONSISTENCY);
    assert_eq!(
        inconsistency_threshold([0.001, 0.002, 0.5]),
        MIN_INCONSISTENCY
    );
    let t = inconsistency_threshold([0.04, 0.05, 0.06, 0.30]);
    assert!((t - INCONSISTENCY_FACTOR * 0.055).abs() < 1e-12, "{t}");
}

#[test]
fn tolerating_one_camera_survives_a_blank_mask() {
    let (cameras, volume) = stage();
    let pose = Creature::new(CreatureKind::Starfish, 1.0)
        .unwrap()
        .pose(0.4);
    let mut masks = render_masks(&cameras, &pose.bones, 2);
    let s = masks.silhouettes[11].as_mut().unwrap();
    s.data.fill(0);
    s.bbox = None;
    let mut strict = Carver::new(CarveConfig::default(), cameras.clone(), volume).unwrap();
    assert_eq!(strict.process(&masks).unwrap().occupancy.count(), 0);
    let config = CarveConfig {
        tolerate: 1,
        ..CarveConfig::default()
    };
    let mut lenient = Carver::new(config, cameras.clone(), volume).unwrap();
    let carving = lenient.process(&masks).unwrap();
    let reference = lenient.process_per_voxel(&masks).unwrap();
    assert_eq!(carving.occupancy, reference.occupancy);
    assert!(contains_box(&carving.bounds, &pose_bounds(&pose)));
    let reach = pixel_reach(&cameras, &volume);
    let occ = &carving.occupancy;
    let Score {
        missed_deep, iou, ..
    } = score(occ, &truth(occ, &pose.bones), reach);
    assert!(
        missed_deep < 0.001 && iou > 0.8,
        "missed {missed_deep} of the deep solid, IoU {iou}"
    );
}

#[test]
fn empty_masks_carve_nothing_and_bad_masks_name_the_culprit() {
    let (cameras, volume) = stage();
    let blank = Silhouette {
        width: 320,
        height: 240,
        data: vec![0; 320 * 240],
        bbox: None,
    };
    let mut masks = Masks {
        frame: 9,
        timestamp_ns: 0,
        silhouettes: vec![Some(blank.clone()); cameras.len()],
    };
    let mut carver = Carver::new(CarveConfig::default(), cameras.clone(), volume).unwrap();
    let carving = carver.process(&masks).unwrap();
    assert_eq!(carving.occupancy.count(), 0);
    assert!(carving.bounds.is_empty());
    assert!(
        carver.lattice().is_none(),
        "an empty frame does not fix the lattice"
    );

    masks.silhouettes[3] = Some(Silhouette {
        width: 640,
        height: 480,
        data: vec![0; 640 * 480],
        bbox: None,
    });
    let err = carver.process(&masks).unwrap_err().to_string();
    assert!(
        err.contains("frame 9") && err.contains("camera 3") && err.contains("cam03"),
        "{err}"
    );

    let mut one = vec![None; cameras.len()];
    one[0] = Some(blank);
    let err = carver
        .process(&Masks {
            frame: 4,
            timestamp_ns: 0,
            silhouettes: one,
        })
        .unwrap_err();
    assert_eq!(
        err,
        CarveError::TooFewCameras {
            frame: 4,
            usable: 1
        }
    );
    assert!(err.to_string().contains("frame 4"));

    let bad = CarveConfig {
        resolution: 0,
        ..CarveConfig::default()
    };
    assert!(Carver::new(bad, cameras, volume).is_err());
}
