//! Claims about the synthetic renderer, checked on the small test stage
//! (6 cameras at 160x120).

use super::*;
use crate::geometry::Capsule;
use crate::source::synthetic::stage::{StageConfig, stage_cameras};

fn stage() -> (Renderer, StageConfig) {
    let config = StageConfig {
        cameras: 6,
        width: 160,
        height: 120,
        ..StageConfig::default()
    };
    (Renderer::new(stage_cameras(&config).unwrap(), 7), config)
}

fn bone(name: &str, a: [f64; 3], b: [f64; 3], ra: f64, rb: f64, colour: [u8; 3]) -> Bone {
    Bone {
        name: name.into(),
        capsule: Capsule {
            a: Point3::from(a),
            b: Point3::from(b),
            radius_a: ra,
            radius_b: rb,
        },
        colour,
        limb: None,
    }
}

/// A small hand-built creature: a torso, a head and four two-bone legs, in
/// colours that include greys and near-background tones.
fn creature() -> Vec<Bone> {
    let mut bones = vec![
        bone(
            "torso.0",
            [-0.15, 0.0, 0.35],
            [0.1, 0.0, 0.38],
            0.08,
            0.07,
            [120, 120, 120],
        ),
        bone(
            "head.0",
            [0.1, 0.0, 0.38],
            [0.2, 0.0, 0.5],
            0.05,
            0.04,
            [100, 110, 95],
        ),
    ];
    let colours = [[20, 20, 20], [250, 250, 250], [200, 60, 40], [60, 160, 200]];
    for (i, (x, y)) in [(-0.12, 0.06), (-0.12, -0.06), (0.07, 0.06), (0.07, -0.06)]
        .into_iter()
        .enumerate()
    {
        let knee = [x + 0.03, y * 1.8, 0.18];
        bones.push(bone(
            &format!("leg{i}.0"),
            [x, y, 0.33],
            knee,
            0.03,
            0.025,
            colours[i],
        ));
        bones.push(bone(
            &format!("leg{i}.1"),
            knee,
            [x, y * 2.0, 0.03],
            0.025,
            0.02,
            colours[i],
        ));
    }
    bones
}

fn pixel(img: &RgbImage, x: u32, y: u32) -> [u8; 3] {
    img.get_pixel(x, y).0
}

fn max_channel_diff(a: [u8; 3], b: [u8; 3]) -> i16 {
    (0..3)
        .map(|c| (a[c] as i16 - b[c] as i16).abs())
        .max()
        .unwrap()
}

#[test]
fn a_bone_at_the_volume_centre_is_seen_by_every_camera_at_its_projected_centre() {
    let (renderer, config) = stage();
    let c = config.volume.centre();
    let ball = [bone(
        "ball.0",
        c.into(),
        c.into(),
        0.05,
        0.05,
        [200, 40, 40],
    )];
    for (i, cam) in renderer.cameras().iter().enumerate() {
        let (_, mask) = renderer.render_with_mask(i, &ball, 0);
        let px = cam.project(&c).unwrap();
        let (x, y) = (px.x.round() as u32, px.y.round() as u32);
        for (dx, dy) in [(0, 0), (1, 0), (0, 1), (-1, 0), (0, -1)] {
            let (xx, yy) = ((x as i32 + dx) as u32, (y as i32 + dy) as u32);
            assert_eq!(
                mask.get_pixel(xx, yy).0[0],
                255,
                "{}: ({xx}, {yy})",
                cam.name
            );
        }
        // ...and nowhere near the image border.
        assert_eq!(mask.get_pixel(0, 0).0[0], 0);
    }
}

#[test]
fn an_empty_stage_renders_the_background_within_noise() {
    let (renderer, _) = stage();
    for cam in 0..renderer.cameras().len() {
        let img = renderer.render(cam, &[], 3);
        let bg = renderer.background(cam);
        let plate = renderer.clean_plate(cam, 3);
        let mut worst_bg = 0;
        let mut worst_plate = 0;
        let mut sum = 0i64;
        for (p, (b, q)) in img.pixels().zip(bg.pixels().zip(plate.pixels())) {
            worst_bg = worst_bg.max(max_channel_diff(p.0, b.0));
            worst_plate = worst_plate.max(max_channel_diff(p.0, q.0));
            sum += (0..3).map(|c| p.0[c] as i64 - b.0[c] as i64).sum::<i64>();
        }
        assert_eq!(
            worst_bg, NOISE_AMPLITUDE,
            "camera {cam}: noise must be present and bounded"
        );
        assert!(worst_plate <= 2 * NOISE_AMPLITUDE);
        let mean = sum as f64 / (img.len() as f64);
        assert!(mean.abs() < 0.1, "camera {cam}: noise mean {mean}");
    }
}

/// Points of a tapered capsule's spheres (axis point t, radius r(t) + grow),
/// the capsule being the union of those spheres by definition.
fn sphere_samples(c: &Capsule, grow: f64, steps: usize, per_sphere: usize) -> Vec<Point3> {
    let mut out = Vec::new();
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    for i in 0..=steps {
        let t = i as f64 / steps as f64;
        let centre = c.a + (c.b - c.a) * t;
        let r = c.radius_a + (c.radius_b - c.radius_a) * t + grow;
        if r <= 0.0 {
            out.push(centre);
            continue;
        }
        // Fibonacci sphere.
        for k in 0..per_sphere {
            let z = 1.0 - 2.0 * (k as f64 + 0.5) / per_sphere as f64;
            let s = (1.0 - z * z).sqrt();
            let phi = golden * k as f64;
            out.push(centre + Vector3::new(s * phi.cos(), s * phi.sin(), z) * r);
        }
    }
    out
}

#[test]
fn silhouettes_agree_with_an_independent_forward_projection() {
    // A two-bone tapered limb. Fair at silhouette edges: a point inside
    // the capsule by more than 1.5 pixel footprints must colour the pixel
    // it projects nearest to, and every body pixel must lie within one
    // pixel of the projection of the capsule grown by 1.5 footprints.
    let (renderer, _) = stage();
    let bones = [
        bone(
            "arm.0",
            [-0.1, 0.05, 0.3],
            [0.1, -0.03, 0.42],
            0.06,
            0.04,
            [200, 60, 40],
        ),
        bone(
            "arm.1",
            [0.1, -0.03, 0.42],
            [0.2, 0.1, 0.55],
            0.04,
            0.025,
            [200, 60, 40],
        ),
    ];
    for (i, cam) in renderer.cameras().iter().enumerate() {
        let (_, mask) = renderer.render_with_mask(i, &bones, 0);
        let far = bones
            .iter()
            .flat_map(|b| [b.capsule.a, b.capsule.b])
            .map(|p| cam.depth(&p))
            .fold(0.0, f64::max)
            + 0.1;
        let footprint = far / cam.fx();
        let margin = 1.5 * footprint;
        let (w, h) = (cam.width as i64, cam.height as i64);
        let mut inside_checked = 0;
        let mut cover = vec![false; (w * h) as usize];
        for b in &bones {
            for p in sphere_samples(&b.capsule, -margin, 40, 1500) {
                let px = cam.project(&p).unwrap();
                let (x, y) = (px.x.round() as i64, px.y.round() as i64);
                if (0..w).contains(&x) && (0..h).contains(&y) {
                    inside_checked += 1;
                    assert_eq!(
                        mask.get_pixel(x as u32, y as u32).0[0],
                        255,
                        "{}: inner point {p:?} at ({x}, {y})",
                        cam.name
                    );
                }
            }
            for p in sphere_samples(&b.capsule, margin, 60, 4000) {
                let px = cam.project(&p).unwrap();
                let (x, y) = (px.x.round() as i64, px.y.round() as i64);
                for (dx, dy) in [
                    (0, 0),
                    (1, 0),
                    (-1, 0),
                    (0, 1),
                    (0, -1),
                    (1, 1),
                    (1, -1),
                    (-1, 1),
                    (-1, -1),
                ] {
                    let (xx, yy) = (x + dx, y + dy);
                    if (0..w).contains(&xx) && (0..h).contains(&yy) {
                        cover[(yy * w + xx) as usize] = true;
                    }
                }
            }
        }
        assert!(inside_checked > 1000);
        let mut body = 0;
        for (k, m) in mask.pixels().enumerate() {
            if m.0[0] == 255 {
                body += 1;
                assert!(
                    cover[k],
                    "{}: body pixel ({}, {}) outside the grown capsule",
                    cam.name,
                    k as i64 % w,
                    k as i64 / w
                );
            }
        }
        assert!(body > 40, "{}: only {body} body pixels", cam.name);
    }
}

#[test]
fn body_pixels_stand_out_from_the_clean_plate_and_background_pixels_do_not() {
    let (renderer, _) = stage();
    let bones = creature();
    for cam in 0..renderer.cameras().len() {
        let (img, mask) = renderer.render_with_mask(cam, &bones, 11);
        let plate = renderer.clean_plate(cam, 11);
        let (mut body, mut weakest_body, mut strongest_bg) = (0, i16::MAX, 0);
        for ((p, q), m) in img.pixels().zip(plate.pixels()).zip(mask.pixels()) {
            let d = max_channel_diff(p.0, q.0);
            if m.0[0] == 255 {
                body += 1;
                weakest_body = weakest_body.min(d);
            } else {
                strongest_bg = strongest_bg.max(d);
            }
        }
        assert!(body > 150, "camera {cam}: {body} body pixels");
        assert!(
            weakest_body >= 45,
            "camera {cam}: a body pixel differs by only {weakest_body}"
        );
        assert!(
            strongest_bg <= 8,
            "camera {cam}: a background pixel differs by {strongest_bg}"
        );
        // So thresholding at 20/255 recovers the silhouette exactly.
    }
}

#[test]
fn the_nearest_bone_hides_the_ones_behind_it() {
    let (renderer, config) = stage();
    let cam = &renderer.cameras()[0];
    let centre = config.volume.centre();
    let towards = (cam.centre() - centre).normalize();
    let front = centre + towards * 0.15;
    let bones = [
        bone(
            "back.0",
            centre.into(),
            centre.into(),
            0.08,
            0.08,
            [40, 40, 220],
        ),
        bone(
            "front.0",
            front.into(),
            front.into(),
            0.04,
            0.04,
            [220, 40, 40],
        ),
    ];
    let img = renderer.render(0, &bones, 0);
    let px = cam.project(&front).unwrap();
    let [r, _, b] = pixel(&img, px.x.round() as u32, px.y.round() as u32);
    assert!(r > b + 30, "front sphere should be red, got r {r} b {b}");
    // The back sphere's rim, beside the front sphere, is blue.
    let side = centre + towards.cross(&Vector3::z()).normalize() * 0.07;
    let px = cam.project(&side).unwrap();
    let [r, _, b] = pixel(&img, px.x.round() as u32, px.y.round() as u32);
    assert!(
        b > r + 30,
        "back sphere rim should be blue, got r {r} b {b}"
    );
}

#[test]
fn culling_changes_nothing() {
    // Every pixel against every bone, with the renderer's own rays: the
    // tile culling must find exactly the same silhouette.
    let (renderer, _) = stage();
    let cam0 = renderer.cameras()[0].centre();
    let mut bones = creature();
    let mut rng = noise::Stream::new(99);
    for k in 0..30 {
        let a = [
            rng.range(-0.6, 0.6),
            rng.range(-0.6, 0.6),
            rng.range(-0.1, 0.9),
        ];
        let b = [
            a[0] + rng.range(-0.2, 0.2),
            a[1] + rng.range(-0.2, 0.2),
            a[2] + rng.range(-0.2, 0.2),
        ];
        bones.push(bone(
            &format!("r{k}"),
            a,
            b,
            rng.range(0.005, 0.06),
            rng.range(0.005, 0.06),
            [90, 200, 90],
        ));
    }
    // Close to camera 0, straddling its image plane, and behind it.
    let toward = (Point3::new(0.0, 0.0, 0.4) - cam0).normalize();
    let side = toward.cross(&Vector3::z()).normalize();
    let near = cam0 + toward * 0.3;
    bones.push(bone(
        "near",
        near.into(),
        (near + side * 0.1).into(),
        0.05,
        0.05,
        [250, 250, 0],
    ));
    let (s0, s1) = (
        cam0 - toward * 0.3 + side * 0.2,
        cam0 + toward * 0.5 + side * 0.2,
    );
    bones.push(bone(
        "straddle",
        s0.into(),
        s1.into(),
        0.04,
        0.04,
        [250, 0, 250],
    ));
    let behind = cam0 - toward * 0.5;
    bones.push(bone(
        "behind",
        behind.into(),
        behind.into(),
        0.2,
        0.2,
        [0, 250, 250],
    ));

    for (i, view) in renderer.views.iter().enumerate() {
        let (_, labels) = renderer.render_with_labels(i, &bones, 0);
        let casters: Vec<CapsuleFromOrigin> = bones
            .iter()
            .map(|b| CapsuleFromOrigin::new(&b.capsule, &view.origin))
            .collect();
        let mut body = 0;
        for (k, d) in view.directions.iter().enumerate() {
            let dir = Vector3::new(d[0] as f64, d[1] as f64, d[2] as f64);
            let nearest = casters
                .iter()
                .enumerate()
                .filter_map(|(j, c)| c.distance(&dir).map(|(t, _)| (t, j as u32 + 1)))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map_or(0, |(_, label)| label);
            let (x, y) = (k % view.width, k / view.width);
            assert_eq!(labels[k], nearest, "camera {i}, pixel ({x}, {y})");
            body += (nearest > 0) as usize;
        }
        assert!(body > 100, "camera {i}: {body} body pixels");
    }
    // The bone right in front of camera 0 is seen there, the one behind it
    // nowhere.
    let (_, labels) = renderer.render_with_labels(0, &bones, 0);
    let n = bones.len() as u32;
    assert!(labels.contains(&(n - 2)), "the near bone is seen");
    assert!(!labels.contains(&n), "the bone behind the camera is not");
}

#[test]
fn rendering_is_a_function_of_the_seeds() {
    let (renderer, config) = stage();
    let bones = creature();
    let again = Renderer::new(stage_cameras(&config).unwrap(), 7);
    assert_eq!(renderer.render(2, &bones, 4), again.render(2, &bones, 4));
    assert_eq!(renderer.clean_plate(2, 4), again.clean_plate(2, 4));
    let set = renderer.render_frame_set(&bones, 4);
    assert_eq!(set.len(), 6);
    assert_eq!(set[2], renderer.render(2, &bones, 4));
    let other = Renderer::new(stage_cameras(&config).unwrap(), 8);
    assert_ne!(renderer.background(2), other.background(2));
}

#[test]
fn every_frame_has_its_own_noise() {
    let (renderer, _) = stage();
    let fraction_differing = |a: &RgbImage, b: &RgbImage| {
        a.as_raw()
            .iter()
            .zip(b.as_raw())
            .filter(|(x, y)| x != y)
            .count() as f64
            / a.as_raw().len() as f64
    };
    let f0 = renderer.render(1, &[], 0);
    let f1 = renderer.render(1, &[], 1);
    let plate = renderer.clean_plate(1, 0);
    // Independent uniform noise over 9 levels agrees 1/9 of the time.
    for (what, other) in [
        ("next frame", &f1),
        ("clean plate", &plate),
        ("other camera", &renderer.render(2, &[], 0)),
    ] {
        let d = fraction_differing(&f0, other);
        assert!(d > 0.8, "{what}: only {d} of the bytes differ");
    }
    // The noise of one camera and frame is not correlated with the next
    // frame's: the correlation of the two noise fields is near zero.
    let bg = renderer.background(1);
    let noise = |img: &RgbImage| {
        img.as_raw()
            .iter()
            .zip(bg.as_raw())
            .map(|(&p, &b)| p as f64 - b as f64)
            .collect::<Vec<_>>()
    };
    let (n0, n1) = (noise(&f0), noise(&f1));
    let dot: f64 = n0.iter().zip(&n1).map(|(a, b)| a * b).sum();
    let norm =
        (n0.iter().map(|a| a * a).sum::<f64>() * n1.iter().map(|b| b * b).sum::<f64>()).sqrt();
    assert!((dot / norm).abs() < 0.02, "correlation {}", dot / norm);
}

#[test]
fn broken_bones_are_skipped_not_fatal() {
    let (renderer, _) = stage();
    let mut bones = creature();
    bones.push(bone(
        "nan",
        [f64::NAN, 0.0, 0.3],
        [0.0, 0.0, 0.3],
        0.05,
        0.05,
        [0, 0, 0],
    ));
    bones.push(bone(
        "negative",
        [0.0, 0.0, 0.3],
        [0.1, 0.0, 0.3],
        -0.05,
        0.05,
        [0, 0, 0],
    ));
    let img = renderer.render(0, &bones, 0);
    assert_eq!(img, renderer.render(0, &creature(), 0));
}
