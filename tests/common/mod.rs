//! Shared helpers of the integration tests: running the real CLI, and
//! ground-truth silhouettes made by forward projection.

#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// Run the real `vocap` binary with `args`; panics with its output when it
/// fails and `expect_success` is set.
pub fn vocap(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_vocap"))
        .args(args)
        .env("NO_COLOR", "1")
        .output()
        .expect("run the vocap binary");
    out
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

/// Fill the pixels whose centres lie inside a convex counter-clockwise
/// polygon into `mask` (row-major, `width` x `height`).
pub fn fill_convex(poly: &[[f64; 2]], width: usize, height: usize, mask: &mut [bool]) {
    if poly.len() < 3 {
        return;
    }
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for q in poly {
        x0 = x0.min(q[0]);
        y0 = y0.min(q[1]);
        x1 = x1.max(q[0]);
        y1 = y1.max(q[1]);
    }
    let clamp = |v: f64, n: usize| v.max(0.0).min(n as f64 - 1.0) as usize;
    let (i0, i1) = (clamp(x0.ceil(), width), clamp(x1.floor(), width));
    let (j0, j1) = (clamp(y0.ceil(), height), clamp(y1.floor(), height));
    if x1 < 0.0 || y1 < 0.0 || x0 > width as f64 - 1.0 || y0 > height as f64 - 1.0 {
        return;
    }
    for j in j0..=j1 {
        for i in i0..=i1 {
            let (x, y) = (i as f64, j as f64);
            let inside = (0..poly.len()).all(|k| {
                let a = poly[k];
                let b = poly[(k + 1) % poly.len()];
                (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]) >= 0.0
            });
            if inside {
                mask[j * width + i] = true;
            }
        }
    }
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

#[test]
fn hull_and_fill_of_a_square() {
    let pts = [[0.5, 0.5], [3.5, 0.5], [3.5, 2.5], [0.5, 2.5], [2.0, 1.0]];
    let hull = convex_hull(&pts);
    assert_eq!(hull.len(), 4);
    let mut mask = vec![false; 5 * 4];
    fill_convex(&hull, 5, 4, &mut mask);
    // Pixel centres (1..=3, 1..=2) are inside.
    assert_eq!(mask.iter().filter(|&&m| m).count(), 6);
    assert!(mask[1 * 5 + 1] && mask[2 * 5 + 3] && !mask[0]);
    assert_eq!(iou(&mask, &mask), 1.0);
}
