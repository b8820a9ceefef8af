//! Claims about the zoo, checked over the seeds [`SEEDS`] (drawn once,
//! in parallel, for every test). Seeds 1000-1049 are held out for the
//! evaluation and never drawn here.

use super::super::measure::{
    DEFAULT_GRID, body_distance, default_voxel, fairness, pose_bounds, tip_protrusion,
};
use super::super::{Creature, CreatureKind};
use super::*;
use crate::source::synthetic::render::Renderer;
use crate::source::synthetic::stage::{StageConfig, centre_pixel_size, stage_cameras};
use std::sync::OnceLock;

/// The seeds every claim is checked on.
const SEEDS: std::ops::Range<u64> = 0..24;

/// The creatures of [`SEEDS`], drawn once.
fn zoo() -> &'static [Creature] {
    static ZOO: OnceLock<Vec<Creature>> = OnceLock::new();
    ZOO.get_or_init(|| {
        SEEDS
            .into_par_iter()
            .map(|seed| Creature::new(CreatureKind::Zoo(seed), 1.0).expect("scale 1"))
            .collect()
    })
}

fn spec(c: &Creature) -> &ZooSpec {
    c.zoo_spec().expect("a zoo creature")
}

/// The frames of one cycle at `fps`.
fn cycle(c: &Creature, fps: f64) -> Vec<CreaturePose> {
    cycle_times(fps).into_iter().map(|t| c.pose(t)).collect()
}

#[test]
#[ignore = "diagnostic: prints the drawn creatures of seeds 0..N (N from ZOO_SEEDS, default 12)"]
fn print_zoo() {
    let n: u64 = std::env::var("ZOO_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(12);
    for seed in 0..n.min(1000) {
        let started = std::time::Instant::now();
        let spec = ZooSpec::draw(seed);
        println!("{spec}\n  ({:.2} s)\n", started.elapsed().as_secs_f64());
    }
}

#[test]
fn the_same_seed_draws_the_same_creature_bit_for_bit_and_seeds_differ() {
    let a = ZooSpec::draw(5);
    let b = ZooSpec::draw(5);
    assert_eq!(a, b);
    assert_eq!(a.pose(1.37, 1.0), b.pose(1.37, 1.0));
    let c = Creature::new(CreatureKind::Zoo(5), 1.0).unwrap();
    assert_eq!(c.zoo_spec(), Some(&a));
    let specs: Vec<&ZooSpec> = zoo().iter().map(spec).collect();
    for (i, x) in specs.iter().enumerate() {
        for y in &specs[..i] {
            assert_ne!(
                x.pose(0.0, 1.0),
                y.pose(0.0, 1.0),
                "zoo:{} and zoo:{}",
                x.seed,
                y.seed
            );
        }
    }
}

#[test]
fn drawn_creatures_keep_the_zoo_ranges() {
    let mut counts = std::collections::BTreeSet::new();
    for c in zoo() {
        let z = spec(c);
        let n = z.limbs().len();
        assert!(
            (LIMB_RANGE.0..=LIMB_RANGE.1).contains(&n),
            "zoo:{}: {n} limbs",
            z.seed
        );
        counts.insert(n);
        assert!(
            (SIZE_RANGE.0..=SIZE_RANGE.1).contains(&z.size),
            "zoo:{}: size {}",
            z.seed,
            z.size
        );
        assert!((z.size - c.rest_bounds().diagonal()).abs() < 1e-9 * z.size);
        assert!((1..=4).contains(&z.body.segments));
        for l in z.limbs() {
            let what = format!("zoo:{} {}", z.seed, l.name);
            assert!(
                (LENGTH_RANGE.0..=LENGTH_RANGE.1).contains(&l.length_radii),
                "{what}: {} base radii long",
                l.length_radii
            );
            assert!(
                (RADIUS_RANGE.0..=RADIUS_RANGE.1).contains(&l.radius_ratio)
                    && (l.base_radius / z.body.radius - l.radius_ratio).abs() < 1e-9,
                "{what}: radius {} body radii",
                l.radius_ratio
            );
            assert!(
                l.end_radius <= l.base_radius + 1e-12 && l.end_radius > 0.0,
                "{what}"
            );
            assert!((1..=3).contains(&l.segments), "{what}");
            if let Some(r) = l.end_part_radius {
                assert!(r > l.end_radius, "{what}: an end part is wider");
            }
        }
        for b in &z.body.bulges {
            assert!(
                b.size > 0.0 && b.size <= MAX_BULGE,
                "zoo:{} {}: {}",
                z.seed,
                b.name,
                b.size
            );
            assert!(
                b.protrusion > 0.0 && b.protrusion <= b.size + 1e-9,
                "zoo:{} {}",
                z.seed,
                b.name
            );
        }
    }
    assert!(counts.len() >= 5, "limb counts drawn: {counts:?}");
}

#[test]
fn kinds_of_limbs_bulges_end_parts_and_motions_are_mixed() {
    let specs: Vec<&ZooSpec> = zoo().iter().map(spec).collect();
    for kind in [
        LimbKind::Leg,
        LimbKind::Arm,
        LimbKind::Tail,
        LimbKind::Neck,
        LimbKind::Palp,
    ] {
        assert!(
            specs
                .iter()
                .any(|z| z.limbs().iter().any(|l| l.kind == kind)),
            "no {kind:?}"
        );
    }
    for part in [EndPart::Head, EndPart::Fist, EndPart::Paw] {
        assert!(
            specs
                .iter()
                .any(|z| z.limbs().iter().any(|l| l.end_part == Some(part))),
            "no {part:?}"
        );
    }
    for kind in [
        BulgeKind::Hump,
        BulgeKind::Belly,
        BulgeKind::Rump,
        BulgeKind::Chest,
    ] {
        assert!(
            specs
                .iter()
                .any(|z| z.body.bulges.iter().any(|b| b.kind == kind)),
            "no {kind:?}"
        );
    }
    for motion in [
        MotionKind::Gait,
        MotionKind::Undulation,
        MotionKind::ReachAndTuck,
        MotionKind::Turning,
        MotionKind::Sway,
    ] {
        assert!(
            specs.iter().any(|z| z.motions.contains(&motion)),
            "no {motion:?}"
        );
    }
    for posture in [Posture::Level, Posture::Upright] {
        assert!(
            specs.iter().any(|z| z.body.posture == posture),
            "no {posture:?}"
        );
    }
    assert!(specs.iter().any(|z| z.size < 0.3) && specs.iter().any(|z| z.size > 1.0));
}

#[test]
fn every_pose_stays_inside_the_fitted_volume_and_loops() {
    for c in zoo() {
        let stage = StageConfig::default().fitted_to(c);
        stage.validate().unwrap();
        let volume = stage.volume.inflated(1e-9);
        for fps in [30.0, 25.0] {
            for (f, pose) in cycle(c, fps).iter().enumerate() {
                let b = pose_bounds(pose);
                assert!(
                    volume.contains(&Point3::from(b.min)) && volume.contains(&Point3::from(b.max)),
                    "{} frame {f} at {fps} fps leaves {:?}: {b:?}",
                    c.kind(),
                    stage.volume
                );
            }
        }
        // The creature stands on the floor and fills a good part of it.
        let cycle_box = c.cycle_bounds();
        assert!(
            cycle_box.min[2].abs() < 1e-6,
            "{}: lowest point {}",
            c.kind(),
            cycle_box.min[2]
        );
        let side = stage.volume.size()[0];
        let extent = cycle_box.size().iter().copied().fold(0.0, f64::max);
        assert!(
            extent > 0.5 * side,
            "{}: {extent} m in a {side} m volume",
            c.kind()
        );
        for t in [-0.3, 0.9, 2.71] {
            let (p, q) = (c.pose(t), c.pose(t + 2.0 * CYCLE_S));
            for (a, b) in p.bones.iter().zip(&q.bones) {
                assert!(
                    (a.capsule.a - b.capsule.a).norm() < 1e-9 * extent.max(1.0),
                    "{}",
                    a.name
                );
                assert!(
                    (a.capsule.b - b.capsule.b).norm() < 1e-9 * extent.max(1.0),
                    "{}",
                    a.name
                );
            }
        }
    }
}

#[test]
fn limbs_never_interpenetrate_and_keep_two_voxels_apart_outside_the_body() {
    let poses: Vec<(String, CreaturePose)> = zoo()
        .iter()
        .flat_map(|c| {
            cycle(c, 15.0)
                .into_iter()
                .map(|p| (c.kind().to_string(), p))
        })
        .collect();
    poses.par_iter().enumerate().for_each(|(f, (name, pose))| {
        let r = fairness(pose);
        assert!(
            r.limb_clearance > 0.0,
            "{name} pose {f}: {:?} touch",
            r.tightest
        );
        assert!(
            r.gap_voxels() >= 2.0,
            "{name} pose {f}: {:?} only {:.2} voxels apart",
            r.closest,
            r.gap_voxels()
        );
    });
}

#[test]
fn the_thinnest_limb_is_two_voxels_and_two_pixels_across() {
    for c in zoo() {
        let stage = StageConfig::default().fitted_to(c);
        let pixel = centre_pixel_size(&stage).unwrap();
        let voxel =
            c.cycle_bounds().size().iter().copied().fold(0.0, f64::max) / DEFAULT_GRID as f64;
        for l in spec(c).limbs() {
            assert!(
                l.end_radius >= pixel && l.end_radius >= voxel,
                "{} {}: radius {} m, pixel {pixel} m, voxel {voxel} m",
                c.kind(),
                l.name,
                l.end_radius
            );
        }
    }
}

#[test]
fn a_tip_is_visible_when_it_protrudes_two_base_radii_and_a_bulge_is_never_a_tip() {
    let mut hidden = 0;
    for c in zoo() {
        let z = spec(c);
        let names = c.tip_names();
        for b in &z.body.bulges {
            assert!(!names.iter().any(|n| n.starts_with(b.kind.name())));
        }
        let mut shown = vec![0usize; names.len()];
        let poses = cycle(c, 30.0);
        for pose in &poses {
            assert_eq!(
                pose.tips.iter().map(|t| t.name.clone()).collect::<Vec<_>>(),
                names
            );
            for bone in &pose.bones {
                let part = bone.name.rsplit_once('.').unwrap().0;
                match bone.limb {
                    None => assert!(!names.iter().any(|n| n == part), "{}", bone.name),
                    Some(k) => assert_eq!(part, names[k], "limb bones are named after their tip"),
                }
            }
            for (k, tip) in pose.tips.iter().enumerate() {
                let protrusion = tip_protrusion(&pose.bones, k).unwrap();
                let base = z.limbs()[k].base_radius;
                assert_eq!(
                    tip.visible,
                    protrusion >= VISIBLE_RADII * base,
                    "{} {}",
                    c.kind(),
                    tip.name
                );
                if tip.visible {
                    shown[k] += 1;
                } else {
                    hidden += 1;
                    // Tucked: the tip lies within two base radii of the body.
                    assert!(body_distance(&pose.bones, &tip.position) < VISIBLE_RADII * base);
                }
            }
        }
        // Each limb is visible on most of the cycle, and the expected
        // Spine limb count counts those visible on a quarter of it.
        for (k, l) in z.limbs().iter().enumerate() {
            let fraction = shown[k] as f64 / poses.len() as f64;
            assert!(
                fraction >= 0.45,
                "{} {}: visible {fraction}",
                c.kind(),
                l.name
            );
            assert!(
                (fraction - l.visible_fraction).abs() < 0.1,
                "{} {}",
                c.kind(),
                l.name
            );
        }
        assert_eq!(
            z.expected_limb_count(),
            z.limbs()
                .iter()
                .filter(|l| l.visible_fraction >= EXPECTED_VISIBLE)
                .count()
        );
    }
    assert!(hidden > 0, "some limb tucks out of sight");
}

#[test]
fn a_limb_pushed_into_the_body_is_not_visible() {
    // Sink the first limb of a creature into its body until it protrudes
    // less than two base radii: the rule marks it hidden.
    let c = &zoo()[0];
    let z = spec(c);
    let mut pose = c.pose(0.0);
    let base = z.limbs()[0].base_radius;
    let last = pose.bones.iter().rposition(|b| b.limb == Some(0)).unwrap();
    let root = pose.bones.iter().position(|b| b.limb == Some(0)).unwrap();
    let anchor = pose.bones[root].capsule.a;
    let tip = pose.bones[last].capsule.b;
    let shrink = |p: Point3| anchor + (p - anchor) * 0.01;
    for b in pose.bones.iter_mut().filter(|b| b.limb == Some(0)) {
        b.capsule.a = shrink(b.capsule.a);
        b.capsule.b = shrink(b.capsule.b);
    }
    assert!(tip_protrusion(&pose.bones, 0).unwrap() < VISIBLE_RADII * base);
    assert!(tip_protrusion(&c.pose(0.0).bones, 0).unwrap() >= VISIBLE_RADII * base);
    assert_ne!(tip, pose.bones[last].capsule.b);
}

#[test]
fn a_zoo_creature_renders_on_its_fitted_stage() {
    for c in &zoo()[..3] {
        let stage = StageConfig {
            cameras: 3,
            width: 64,
            height: 48,
            ..StageConfig::default()
        }
        .fitted_to(c);
        let renderer = Renderer::new(stage_cameras(&stage).unwrap(), 1);
        let pose = c.pose(0.5);
        let with = renderer.render_frame_set(&pose.bones, 2);
        let without = renderer.render_frame_set(&[], 2);
        for (cam, (a, b)) in with.iter().zip(&without).enumerate() {
            let differ = a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count();
            assert!(
                differ >= 10,
                "{} camera {cam}: {differ} pixels show it",
                c.kind()
            );
            assert!(
                differ < a.pixels().len() / 2,
                "{} camera {cam}: fills the view",
                c.kind()
            );
        }
    }
}

#[test]
fn zoo_names_parse_and_print_and_the_builtins_are_untouched() {
    let kind: CreatureKind = "zoo:17".parse().unwrap();
    assert_eq!(kind, CreatureKind::Zoo(17));
    assert_eq!(kind.to_string(), "zoo:17");
    assert_eq!(" ZOO:17 ".parse::<CreatureKind>(), Ok(kind));
    for bad in ["zoo:", "zoo:x", "zoo:-1", "zoo:1.5"] {
        let err = bad.parse::<CreatureKind>().unwrap_err().to_string();
        assert!(err.contains(bad) && err.contains("zoo:SEED"), "{err}");
    }
    for builtin in CreatureKind::ALL {
        assert!(Creature::new(builtin, 1.0).unwrap().zoo_spec().is_none());
    }
    // The default stage is unchanged by fitting's new field.
    assert_eq!(StageConfig::default().camera_heights, [0.4, 2.0]);
    let c = &zoo()[1];
    let z = spec(c);
    let text = z.to_string();
    assert!(text.starts_with(&format!("zoo:{}", z.seed)));
    for l in z.limbs() {
        assert!(text.contains(&l.name), "{text}");
    }
    // Scale enlarges a zoo creature like a built-in one.
    let big = Creature::new(c.kind(), 2.0).unwrap();
    let (p, q) = (c.pose(0.4), big.pose(0.4));
    for (a, b) in p.bones.iter().zip(&q.bones) {
        assert!((a.capsule.b.coords * 2.0 - b.capsule.b.coords).norm() < 1e-12);
    }
    assert_eq!(
        p.tips.iter().map(|t| t.visible).collect::<Vec<_>>(),
        q.tips.iter().map(|t| t.visible).collect::<Vec<_>>()
    );
    assert!(default_voxel(&q) > default_voxel(&p));
}
