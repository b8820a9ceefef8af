//! The live page in a real browser (the live service's page): headless Chromium
//! loads the page of `vocap capture --synthetic` (4 cameras, 160x120),
//! the test waits until the page's frame counter has advanced, saves a
//! screenshot and checks its pixels: the WebGL view of the mesh and the
//! Spine is not blank, and the camera thumbnails differ from each other.
//!
//! Chromium is Debian's `chromium` (or `$VOCAP_CHROMIUM`), with WebGL on
//! SwiftShader (`--use-angle=swiftshader --enable-unsafe-swiftshader`: no
//! GPU in CI). Without it the test is skipped, except under `CI=true`,
//! where it fails (`.ci/run` installs it).

mod common;

use common::live::{Running, SMALL, post, start};
use image::RgbImage;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// The browser window, CSS pixels (the page's layout is written for it).
const WINDOW: (u32, u32) = (1280, 1400);

fn chromium() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("VOCAP_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .flat_map(|name| std::env::split_paths(&path).map(move |d| d.join(name)))
        .find(|p| p.is_file())
}

/// Headless Chromium on `url`, with `mode` (`--dump-dom` or
/// `--screenshot=FILE`), after `budget_ms` of virtual time.
fn headless(browser: &Path, profile: &Path, url: &str, mode: &str, budget_ms: u32) -> String {
    let out = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu-sandbox",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--hide-scrollbars",
            "--no-first-run",
            "--disable-extensions",
            &format!("--user-data-dir={}", profile.display()),
            &format!("--window-size={},{}", WINDOW.0, WINDOW.1),
            &format!("--virtual-time-budget={budget_ms}"),
            mode,
            url,
        ])
        .output()
        .expect("run chromium");
    assert!(
        out.status.success(),
        "chromium {mode} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The `data-NAME` attribute of the page's `<body>` in a DOM dump.
fn body_data(dom: &str, name: &str) -> Option<String> {
    let body = &dom[dom.find("<body")?..];
    let tag = &body[..body.find('>')?];
    let key = format!("data-{name}=\"");
    let at = tag.find(&key)? + key.len();
    let value = &tag[at..];
    Some(
        value[..value.find('"')?]
            .replace("&quot;", "\"")
            .replace("&amp;", "&"),
    )
}

/// A rectangle `[left, top, width, height]` from the page's layout.
type Rect = [u32; 4];

/// Mean and standard deviation of the luminance inside `r`.
fn luminance_stats(img: &RgbImage, r: Rect) -> (f64, f64) {
    let values: Vec<f64> = (r[1]..(r[1] + r[3]).min(img.height()))
        .flat_map(|y| (r[0]..(r[0] + r[2]).min(img.width())).map(move |x| (x, y)))
        .map(|(x, y)| {
            let p = img.get_pixel(x, y).0;
            0.299 * p[0] as f64 + 0.587 * p[1] as f64 + 0.114 * p[2] as f64
        })
        .collect();
    let n = values.len().max(1) as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// Pixels inside `r` with a channel above 170: the lit surface and the
/// Spine's limb colours (the background, floor grid and volume box of
/// the view stay below).
fn bright_pixels(img: &RgbImage, r: Rect) -> usize {
    (r[1]..(r[1] + r[3]).min(img.height()))
        .flat_map(|y| (r[0]..(r[0] + r[2]).min(img.width())).map(move |x| (x, y)))
        .filter(|&(x, y)| img.get_pixel(x, y).0.iter().any(|&v| v > 170))
        .count()
}

/// Mean absolute RGB difference of two same-size rectangles.
fn difference(img: &RgbImage, a: Rect, b: Rect) -> f64 {
    let (w, h) = (a[2].min(b[2]), a[3].min(b[3]));
    let mut sum = 0u64;
    for y in 0..h {
        for x in 0..w {
            let p = img.get_pixel(a[0] + x, a[1] + y).0;
            let q = img.get_pixel(b[0] + x, b[1] + y).0;
            sum += (0..3).map(|k| p[k].abs_diff(q[k]) as u64).sum::<u64>();
        }
    }
    sum as f64 / (3 * w * h).max(1) as f64
}

fn rect(v: &Value) -> Rect {
    let a = v.as_array().expect("a rectangle");
    std::array::from_fn(|k| a[k].as_f64().unwrap().max(0.0).round() as u32)
}

#[test]
fn the_live_page_shows_a_3d_view_and_distinct_camera_thumbnails_in_chromium() {
    let Some(browser) = chromium() else {
        common::skip_unless_ci(
            "no chromium (install Debian's `chromium`, as .ci/run does, or set VOCAP_CHROMIUM)",
        );
        return;
    };
    let r: Running = start(&[SMALL, &["--duration", "300"]].concat());
    // The page has something to draw once a surface and a skeleton exist.
    r.wait_for("a surface in the preview", |s| {
        s["preview"]["triangles"].as_u64().unwrap_or(0) > 0
    });
    let tmp = tempfile::tempdir().unwrap();
    let url = format!("http://{}/", r.addr);
    // A loaded machine may be too slow for the page within one virtual
    // time budget: try again until a deadline, then fail with the reason.
    let deadline = Instant::now() + Duration::from_secs(240);
    let mut attempt = 0;
    loop {
        attempt += 1;
        match look(&browser, tmp.path(), &url, attempt) {
            Ok(()) => break,
            Err(why) if Instant::now() < deadline => {
                eprintln!("attempt {attempt}: {why}; trying again")
            }
            Err(why) => panic!("after {attempt} attempts: {why}"),
        }
    }
    assert_eq!(post(r.addr, "/session/stop", None), 202);
    assert!(r.wait().0, "the capture stops cleanly");
}

/// One look at the page: the DOM (layout, frame counters), then a
/// screenshot whose pixels are checked; `Err` says what was wrong.
fn look(browser: &Path, tmp: &Path, url: &str, attempt: usize) -> Result<(), String> {
    // The page writes its layout and the frame counters it saw into
    // <body data-*>.
    let profile = |k: &str| tmp.join(format!("{k}-{attempt}"));
    let dom = headless(browser, &profile("dom"), url, "--dump-dom", 8000);
    let data = |k| body_data(&dom, k);
    let (first, last) = (
        data("frames-first").and_then(|v| v.parse::<u64>().ok()),
        data("frames-last").and_then(|v| v.parse::<u64>().ok()),
    );
    if !matches!((first, last), (Some(a), Some(b)) if b > a) {
        return Err(format!(
            "the frame counter did not advance: {first:?} -> {last:?}"
        ));
    }
    if data("webgl").as_deref() != Some("yes") {
        return Err("no WebGL".into());
    }
    let parse = |k| -> Result<Value, String> {
        serde_json::from_str(&data(k).ok_or(format!("no data-{k}"))?).map_err(|e| e.to_string())
    };
    let view = rect(&parse("view3d")?);
    let thumbs: Vec<Rect> = parse("thumbnails")?
        .as_array()
        .ok_or("data-thumbnails is not a list")?
        .iter()
        .map(rect)
        .collect();
    if thumbs.len() != 4 {
        return Err(format!("{} of 4 thumbnails loaded", thumbs.len()));
    }

    let shot = tmp.join(format!("page-{attempt}.png"));
    headless(
        browser,
        &profile("shot"),
        url,
        &format!("--screenshot={}", shot.display()),
        8000,
    );
    if let Ok(dir) = std::env::var("VOCAP_SCREENSHOT_DIR") {
        let _ = std::fs::copy(&shot, Path::new(&dir).join("live-page.png"));
    }
    let img = image::open(&shot).map_err(|e| e.to_string())?.to_rgb8();
    assert_eq!(img.dimensions(), WINDOW, "screenshot size");
    let (mean, std) = luminance_stats(&img, view);
    if std <= 6.0 {
        return Err(format!(
            "the 3D view's canvas {view:?} is blank: luminance {mean:.1} +- {std:.1}"
        ));
    }
    let drawn = bright_pixels(&img, view);
    if drawn < 100 {
        return Err(format!(
            "the 3D view shows no surface or Spine: {drawn} pixels brighter than the rig's lines"
        ));
    }
    for (i, a) in thumbs.iter().enumerate() {
        let (_, std) = luminance_stats(&img, *a);
        if std <= 6.0 {
            return Err(format!("thumbnail {i} at {a:?} is blank ({std:.1})"));
        }
        for (j, b) in thumbs.iter().enumerate().skip(i + 1) {
            let d = difference(&img, *a, *b);
            if d <= 3.0 {
                return Err(format!(
                    "thumbnails {i} and {j} look alike (mean |diff| {d:.1})"
                ));
            }
        }
    }
    Ok(())
}
