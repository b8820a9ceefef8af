//! Shared helpers of the integration tests: running the real CLI, and
//! ground-truth silhouettes made by forward projection.

#![allow(dead_code)]

pub mod calibration;
pub mod live;

use std::io::Write;
use std::path::Path;
use std::process::{Command, Output};
use vocap::geometry::basis::perpendicular_pair;
use vocap::geometry::{Camera, Capsule, Point2};

/// A test needs an outside tool (a browser, a Python package, a validator)
/// that is missing. Under `CI=true`, where `.ci/run` installs every such
/// tool, that is a failure (panics with `why`). Elsewhere the test is
/// skipped and says so: the line `SKIPPED <test>: <why>` goes straight to
/// the terminal, past the test harness' output capture, so a plain
/// `cargo test` shows it (the harness still reports the test `ok`).
pub fn skip_unless_ci(why: &str) {
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("CI=true and {why}");
    }
    let test = std::thread::current()
        .name()
        .filter(|n| *n != "main")
        .unwrap_or("a test")
        .to_string();
    // `eprintln!` would be captured; a direct write to stderr is not.
    let _ = writeln!(std::io::stderr(), "SKIPPED {test}: {why}");
}

/// Run the real `vocap` binary with `args`; panics with its output when it
/// fails and `expect_success` is set.
pub fn vocap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vocap"))
        .args(args)
        .env("NO_COLOR", "1")
        .output()
        .expect("run the vocap binary")
}

/// Run `vocap` and require success, returning stdout.
pub fn vocap_ok(args: &[&str]) -> String {
    let out = vocap(args);
    assert!(
        out.status.success(),
        "vocap {args:?} failed ({}):\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Run `vocap`, require failure, and return stderr.
pub fn vocap_err(args: &[&str]) -> String {
    let out = vocap(args);
    assert!(
        !out.status.success(),
        "vocap {args:?} should have failed:\nstdout:\n{}",
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Path as &str (tests use UTF-8 temp paths).
pub fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// Convex hull of 2D points (Andrew's monotone chain), counter-clockwise,
/// without collinear points.
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// True when `p` lies inside (or on) a convex counter-clockwise polygon.
pub fn inside_convex(poly: &[[f64; 2]], p: [f64; 2]) -> bool {
    poly.len() >= 3
        && (0..poly.len()).all(|k| {
            let a = poly[k];
            let b = poly[(k + 1) % poly.len()];
            (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0
        })
}

/// Ground-truth silhouette of capsules in one camera, by forward
/// projection of dense samples: for each capsule, the rims (tangent
/// circles seen from the camera centre) of 33 spheres along its axis,
/// which lie in the capsule's solid and whose hull is the capsule's
/// outline, are projected by the pinhole part of the camera model into
/// normalized image coordinates, where a capsule's projection is exactly
/// convex (perspective maps the convex hull of the two end spheres to the
/// convex hull of their images). A pixel is foreground when its centre,
/// mapped through the lens model into normalized coordinates, falls in
/// some capsule's hull. Independent of the renderer's ray casting.
pub fn projected_silhouette(camera: &Camera, capsules: &[Capsule]) -> Vec<bool> {
    const SPHERES: usize = 32;
    const RIM: usize = 512;
    let (w, h) = (camera.width as usize, camera.height as usize);
    let centre = camera.centre();
    let hulls: Vec<(Vec<[f64; 2]>, [f64; 4])> = capsules
        .iter()
        .filter_map(|c| {
            let mut pts = Vec::with_capacity((SPHERES + 1) * RIM);
            for k in 0..=SPHERES {
                let t = k as f64 / SPHERES as f64;
                let s = c.a + (c.b - c.a) * t;
                let r = c.radius_a + (c.radius_b - c.radius_a) * t;
                let to_cam = centre - s;
                let d = to_cam.norm();
                if d <= r {
                    return None; // camera inside the capsule: not a stage case
                }
                let axis = to_cam / d;
                let rim_centre = s + axis * (r * r / d);
                let rim_radius = r * (d * d - r * r).sqrt() / d;
                let (u, v) = perpendicular_pair(&axis);
                for m in 0..RIM {
                    let phi = std::f64::consts::TAU * m as f64 / RIM as f64;
                    let p = rim_centre + (u * phi.cos() + v * phi.sin()) * rim_radius;
                    let q = camera.pose.apply(&p);
                    if q.z <= 0.0 {
                        return None;
                    }
                    pts.push([q.x / q.z, q.y / q.z]);
                }
            }
            let hull = convex_hull(&pts);
            let mut bb = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
            for q in &hull {
                bb = [
                    bb[0].min(q[0]),
                    bb[1].min(q[1]),
                    bb[2].max(q[0]),
                    bb[3].max(q[1]),
                ];
            }
            Some((hull, bb))
        })
        .collect();
    let mut mask = vec![false; w * h];
    for j in 0..h {
        for i in 0..w {
            let n = camera.undistort_pixel(&Point2::new(i as f64, j as f64));
            let p = [n.x, n.y];
            mask[j * w + i] = hulls.iter().any(|(hull, bb)| {
                p[0] >= bb[0]
                    && p[0] <= bb[2]
                    && p[1] >= bb[1]
                    && p[1] <= bb[3]
                    && inside_convex(hull, p)
            });
        }
    }
    mask
}

/// Intersection over union of two masks; 0 when both are empty.
pub fn iou(a: &[bool], b: &[bool]) -> f64 {
    let (mut inter, mut union) = (0usize, 0usize);
    for (&x, &y) in a.iter().zip(b) {
        inter += (x && y) as usize;
        union += (x || y) as usize;
    }
    if union == 0 {
        0.0
    } else {
        inter as f64 / union as f64
    }
}
