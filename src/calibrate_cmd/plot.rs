//! The calibration plot `NAME.png` (users look
//! before they read): on the left, each camera's RMS reprojection error
//! as a bar (flagged cameras red), with the rig's 2 x median line (grey)
//! and the `--max-rms` line (orange); on the right, the camera layout seen
//! from above: camera centres with their viewing directions, and the
//! triangulated wand markers (or the board's corners) as a faint cloud. "Above" is the mean of the
//! cameras' image-up directions (cameras stand upright on a stage), so the
//! view is from above whatever the calibration's world frame (e.g. the
//! first camera's); the first camera lies towards the bottom of the panel.
//!
//! Drawn with the `image` crate alone (no fonts on CI): text is drawn with
//! a built-in 3x5 pixel font of digits and capitals (camera indices, the
//! error scale's gridlines in pixels, axis titles and the legends).

use image::{Rgb, RgbImage};
use vocap::calib::WandObservations;
use vocap::calib::report::CalibrationReport;
use vocap::calib::solve::{WandSolution, triangulate_wand_markers};
use vocap::geometry::triangulate::triangulate;
use vocap::geometry::{Camera, Point3, Vector3};

const WIDTH: u32 = 1200;
const HEIGHT: u32 = 520;
const PANEL: i64 = 600;
const MARGIN: i64 = 50;
const BAR: Rgb<u8> = Rgb([66, 110, 200]);
const FLAGGED: Rgb<u8> = Rgb([210, 55, 45]);
const LIMIT: Rgb<u8> = Rgb([240, 150, 0]);
const GRID: Rgb<u8> = Rgb([215, 215, 215]);
const INK: Rgb<u8> = Rgb([40, 40, 40]);
const MEDIAN: Rgb<u8> = Rgb([120, 120, 120]);
const CLOUD: Rgb<u8> = Rgb([90, 150, 90]);

/// The 3x5 glyphs of `0-9`, `A-Z` (either case), `.`, `-` and `+`, one
/// row per `u8` (bit 2 = left); `None` (a space) for anything else.
fn glyph(c: char) -> Option<[u8; 5]> {
    Some(match c.to_ascii_uppercase() {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 3, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 2, 2],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        '.' => [0, 0, 0, 0, 2],
        '-' => [0, 0, 7, 0, 0],
        '+' => [0, 2, 7, 2, 0],
        'A' => [2, 5, 7, 5, 5],
        'B' => [6, 5, 6, 5, 6],
        'C' => [3, 4, 4, 4, 3],
        'D' => [6, 5, 5, 5, 6],
        'E' => [7, 4, 6, 4, 7],
        'F' => [7, 4, 6, 4, 4],
        'G' => [3, 4, 5, 5, 3],
        'H' => [5, 5, 7, 5, 5],
        'I' => [7, 2, 2, 2, 7],
        'J' => [1, 1, 1, 5, 2],
        'K' => [5, 5, 6, 5, 5],
        'L' => [4, 4, 4, 4, 7],
        'M' => [5, 7, 7, 5, 5],
        'N' => [6, 5, 5, 5, 5],
        'O' => [2, 5, 5, 5, 2],
        'P' => [6, 5, 6, 4, 4],
        'Q' => [2, 5, 5, 6, 3],
        'R' => [6, 5, 6, 5, 5],
        'S' => [3, 4, 2, 1, 6],
        'T' => [7, 2, 2, 2, 2],
        'U' => [5, 5, 5, 5, 7],
        'V' => [5, 5, 5, 5, 2],
        'W' => [5, 5, 7, 7, 5],
        'X' => [5, 5, 2, 5, 5],
        'Y' => [5, 5, 2, 2, 2],
        'Z' => [7, 1, 2, 4, 7],
        _ => return None,
    })
}

/// A canvas with clipped drawing primitives.
struct Canvas {
    image: RgbImage,
}

impl Canvas {
    fn new() -> Self {
        Self {
            image: RgbImage::from_pixel(WIDTH, HEIGHT, Rgb([255, 255, 255])),
        }
    }

    /// Blend `colour` into pixel (x, y) with opacity `alpha` (clipped).
    fn blend(&mut self, x: i64, y: i64, colour: Rgb<u8>, alpha: f64) {
        if x < 0 || y < 0 || x >= WIDTH as i64 || y >= HEIGHT as i64 {
            return;
        }
        let p = self.image.get_pixel_mut(x as u32, y as u32);
        for c in 0..3 {
            p.0[c] = (p.0[c] as f64 * (1.0 - alpha) + colour.0[c] as f64 * alpha).round() as u8;
        }
    }

    fn rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, colour: Rgb<u8>) {
        for y in y0.min(y1)..=y0.max(y1) {
            for x in x0.min(x1)..=x0.max(x1) {
                self.blend(x, y, colour, 1.0);
            }
        }
    }

    /// A line from (x0, y0) to (x1, y1), every `dash`-th segment of 4 px
    /// left out when `dash` is set.
    fn line(&mut self, a: (f64, f64), b: (f64, f64), colour: Rgb<u8>, dash: bool) {
        let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as i64).max(1);
        for s in 0..=steps {
            if dash && (s / 4) % 2 == 1 {
                continue;
            }
            let t = s as f64 / steps as f64;
            let x = a.0 + t * (b.0 - a.0);
            let y = a.1 + t * (b.1 - a.1);
            self.blend(x.round() as i64, y.round() as i64, colour, 1.0);
        }
    }

    fn disc(&mut self, cx: f64, cy: f64, r: f64, colour: Rgb<u8>, alpha: f64) {
        let (x0, x1) = ((cx - r).floor() as i64, (cx + r).ceil() as i64);
        let (y0, y1) = ((cy - r).floor() as i64, (cy + r).ceil() as i64);
        for y in y0..=y1 {
            for x in x0..=x1 {
                if (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2) <= r * r {
                    self.blend(x, y, colour, alpha);
                }
            }
        }
    }

    /// `text` (see [`glyph`]) with its top-left corner at (x, y), each
    /// font pixel `scale` pixels wide.
    fn text(&mut self, x: i64, y: i64, text: &str, scale: i64, colour: Rgb<u8>) {
        let mut cx = x;
        for c in text.chars() {
            if let Some(rows) = glyph(c) {
                for (r, bits) in rows.iter().enumerate() {
                    for col in 0..3 {
                        if bits & (4 >> col) != 0 {
                            let px = cx + col * scale;
                            let py = y + r as i64 * scale;
                            self.rect(px, py, px + scale - 1, py + scale - 1, colour);
                        }
                    }
                }
            }
            cx += 4 * scale;
        }
    }

    /// Width of `text` drawn at `scale`.
    fn text_width(text: &str, scale: i64) -> i64 {
        (4 * text.chars().count() as i64 - 1).max(0) * scale
    }
}

/// A "nice" gridline step (1, 2 or 5 times a power of ten) giving about
/// four lines up to `top`.
fn grid_step(top: f64) -> f64 {
    let raw = top / 4.0;
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p)
}

/// Format a gridline value with the decimals its step needs.
fn label(value: f64, step: f64) -> String {
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    format!("{value:.decimals$}")
}

/// The plot of `solution` (cameras and report) with the wand cloud
/// triangulated from `obs`; `max_rms` draws the absolute limit.
pub fn render(solution: &WandSolution, obs: &WandObservations, max_rms: Option<f64>) -> RgbImage {
    let cloud = wand_cloud(solution, obs);
    render_rig(&solution.report, &solution.cameras, &cloud, max_rms)
}

/// The plot of any calibration: `report`'s per-camera errors, the solved
/// `cameras` from above and `cloud` (target points, world) as a faint
/// cloud; `max_rms` draws the absolute limit.
pub fn render_rig(
    report: &CalibrationReport,
    cameras: &[Camera],
    cloud: &[Point3],
    max_rms: Option<f64>,
) -> RgbImage {
    let mut canvas = Canvas::new();
    bars(&mut canvas, report, max_rms);
    layout(&mut canvas, report, cameras, cloud);
    canvas.image
}

/// Left panel: one bar per camera.
fn bars(canvas: &mut Canvas, report: &CalibrationReport, max_rms: Option<f64>) {
    let n = report.cameras.len().max(1) as f64;
    let twice_median = 2.0 * report.median_camera_rms_px;
    let highest = report
        .cameras
        .iter()
        .map(|c| c.rms_px)
        .chain(max_rms)
        .chain([twice_median])
        .filter(|v| v.is_finite())
        .fold(1e-3, f64::max);
    let top = 1.15 * highest;
    let (left, right) = (MARGIN + 10, PANEL - MARGIN / 2);
    let (bottom, upper) = (HEIGHT as i64 - MARGIN, MARGIN / 2);
    let y_of = |v: f64| bottom as f64 - (v / top).min(1.0) * (bottom - upper) as f64;
    let step = grid_step(top);
    let mut v = 0.0;
    while v <= top + 1e-12 {
        let y = y_of(v);
        canvas.line((left as f64, y), (right as f64, y), GRID, false);
        let text = label(v, step);
        canvas.text(
            left - 6 - Canvas::text_width(&text, 2),
            y.round() as i64 - 5,
            &text,
            2,
            INK,
        );
        v += step;
    }
    let slot = (right - left) as f64 / n;
    for (i, cam) in report.cameras.iter().enumerate() {
        let x0 = left as f64 + slot * (i as f64 + 0.15);
        let x1 = left as f64 + slot * (i as f64 + 0.85);
        let colour = if cam.flagged { FLAGGED } else { BAR };
        if cam.rms_px.is_finite() {
            canvas.rect(
                x0.round() as i64,
                y_of(cam.rms_px).round() as i64,
                x1.round() as i64,
                bottom,
                colour,
            );
        }
        let text = i.to_string();
        let centre = 0.5 * (x0 + x1);
        canvas.text(
            centre.round() as i64 - Canvas::text_width(&text, 2) / 2,
            bottom + 8,
            &text,
            2,
            INK,
        );
    }
    canvas.line(
        (left as f64, bottom as f64),
        (right as f64, bottom as f64),
        INK,
        false,
    );
    canvas.line(
        (left as f64, bottom as f64),
        (left as f64, upper as f64),
        INK,
        false,
    );
    if twice_median.is_finite() && twice_median > 0.0 {
        let y = y_of(twice_median);
        canvas.line((left as f64, y), (right as f64, y), MEDIAN, true);
    }
    if let Some(m) = max_rms {
        let y = y_of(m);
        for dy in [-1.0, 0.0, 1.0] {
            canvas.line((left as f64, y + dy), (right as f64, y + dy), LIMIT, false);
        }
    }
    // Axis titles and the legend (what each colour and line means).
    canvas.text(8, 6, "RMS PX", 2, INK);
    let title = "CAMERA";
    canvas.text(
        (left + right) / 2 - Canvas::text_width(title, 2) / 2,
        bottom + 26,
        title,
        2,
        INK,
    );
    let mut x = left + 90;
    let mut key = |canvas: &mut Canvas, swatch: &dyn Fn(&mut Canvas, i64), name: &str| {
        swatch(canvas, x);
        canvas.text(x + 20, 6, name, 2, INK);
        x += 20 + Canvas::text_width(name, 2) + 18;
    };
    key(canvas, &|c, x| c.rect(x, 6, x + 12, 15, BAR), "RMS");
    key(canvas, &|c, x| c.rect(x, 6, x + 12, 15, FLAGGED), "FLAGGED");
    key(
        canvas,
        &|c, x| c.line((x as f64, 11.0), ((x + 14) as f64, 11.0), MEDIAN, true),
        "2X MEDIAN",
    );
    if max_rms.is_some() {
        key(canvas, &|c, x| c.rect(x, 10, x + 14, 12, LIMIT), "MAX-RMS");
    }
}

/// The wand markers, triangulated by the solved cameras (each camera's
/// marker order decided against the others', as equal markers have none;
/// a three-marker wand's middle marker too).
fn wand_cloud(solution: &WandSolution, obs: &WandObservations) -> Vec<Point3> {
    let index: Vec<Option<usize>> = obs
        .cameras
        .iter()
        .map(|name| solution.cameras.iter().position(|c| &c.name == name))
        .collect();
    let mut cloud = Vec::new();
    for k in 0..obs.frames.len() {
        let seen: Vec<_> = obs
            .detections
            .iter()
            .zip(&index)
            .filter_map(|(dets, idx)| Some((&solution.cameras[(*idx)?], dets[k]?)))
            .collect();
        let ends: Vec<_> = seen
            .iter()
            .map(|(cam, d)| (*cam, [d.marker(0), d.marker(1)]))
            .collect();
        if ends.len() >= 2
            && let Some(markers) = triangulate_wand_markers(&ends)
        {
            cloud.extend(markers);
        }
        let middles: Vec<_> = seen
            .iter()
            .filter_map(|(cam, d)| Some((*cam, d.middle_marker()?)))
            .collect();
        if middles.len() >= 2
            && let Some(p) = triangulate(&middles)
        {
            cloud.push(p);
        }
    }
    cloud
}

/// Right panel: the rig from above.
fn layout(canvas: &mut Canvas, report: &CalibrationReport, cameras: &[Camera], cloud: &[Point3]) {
    let centres: Vec<_> = cameras.iter().map(|c| c.centre()).collect();
    let Some((e1, e2)) = ground_axes(cameras) else {
        return;
    };
    let ground = |p: &Vector3| [p.dot(&e1), p.dot(&e2)];
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in centres.iter().chain(cloud) {
        let g = ground(&p.coords);
        for k in 0..2 {
            lo[k] = lo[k].min(g[k]);
            hi[k] = hi[k].max(g[k]);
        }
    }
    if !(lo[0].is_finite() && hi[0].is_finite()) {
        return;
    }
    let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-9);
    let (x0, y0) = ((PANEL + MARGIN) as f64, MARGIN as f64);
    let size = (HEIGHT as i64 - 2 * MARGIN).min(PANEL - 2 * MARGIN) as f64;
    let mid = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
    let to_px = |x: f64, y: f64| {
        (
            x0 + 0.5 * size + (x - mid[0]) / extent * size,
            y0 + 0.5 * size - (y - mid[1]) / extent * size,
        )
    };
    canvas.line(
        (PANEL as f64, 10.0),
        (PANEL as f64, HEIGHT as f64 - 10.0),
        GRID,
        false,
    );
    canvas.text(PANEL + 20, 6, "RIG FROM ABOVE", 2, INK);
    let legend_y = HEIGHT as i64 - 22;
    canvas.disc((PANEL + 26) as f64, (legend_y + 5) as f64, 5.0, BAR, 1.0);
    canvas.text(PANEL + 40, legend_y, "CAMERA + VIEW", 2, INK);
    canvas.disc(
        (PANEL + 200) as f64,
        (legend_y + 5) as f64,
        5.0,
        FLAGGED,
        1.0,
    );
    canvas.text(PANEL + 214, legend_y, "FLAGGED", 2, INK);
    canvas.disc((PANEL + 320) as f64, (legend_y + 5) as f64, 3.0, CLOUD, 0.6);
    canvas.text(PANEL + 332, legend_y, "TARGET POINTS", 2, INK);
    for p in cloud {
        let g = ground(&p.coords);
        let (x, y) = to_px(g[0], g[1]);
        canvas.disc(x, y, 1.5, CLOUD, 0.2);
    }
    let flagged: Vec<bool> = cameras
        .iter()
        .map(|c| report.cameras.iter().any(|r| r.name == c.name && r.flagged))
        .collect();
    for (i, (cam, c)) in cameras.iter().zip(&centres).enumerate() {
        let axis = ground(&(cam.pose.rotation.inverse() * Vector3::z()));
        let g = ground(&c.coords);
        let from = to_px(g[0], g[1]);
        let to = to_px(
            g[0] + axis[0] * 0.12 * extent,
            g[1] + axis[1] * 0.12 * extent,
        );
        let colour = if flagged[i] { FLAGGED } else { BAR };
        canvas.line(from, to, colour, false);
        canvas.disc(from.0, from.1, 5.0, colour, 1.0);
        // The index, on the side away from the rig's middle.
        let (mx, my) = to_px(mid[0], mid[1]);
        let away = ((from.0 - mx), (from.1 - my));
        let norm = (away.0 * away.0 + away.1 * away.1).sqrt().max(1e-9);
        let text = i.to_string();
        let tx = from.0 + 16.0 * away.0 / norm - Canvas::text_width(&text, 2) as f64 / 2.0;
        let ty = from.1 + 16.0 * away.1 / norm - 5.0;
        canvas.text(tx.round() as i64, ty.round() as i64, &text, 2, INK);
    }
}

/// Two orthonormal horizontal axes (right, forward) of the view from
/// above: up is the mean image-up direction of the cameras, "forward"
/// points from the first camera towards the centroid of all cameras.
/// `None` when the cameras do not agree on an up direction.
fn ground_axes(cams: &[Camera]) -> Option<(Vector3, Vector3)> {
    let up: Vector3 = cams
        .iter()
        .map(|c| c.pose.rotation.inverse() * -Vector3::y())
        .sum();
    let up = up.try_normalize(1e-9)?;
    let n = cams.len() as f64;
    let centroid: Vector3 = cams.iter().map(|c| c.centre().coords).sum::<Vector3>() / n;
    let mut forward = centroid - cams.first()?.centre().coords;
    forward -= up * forward.dot(&up);
    // A single camera or one at the centroid: any horizontal direction.
    let forward = forward
        .try_normalize(1e-9)
        .or_else(|| up.cross(&Vector3::x()).try_normalize(1e-9))
        .or_else(|| up.cross(&Vector3::y()).try_normalize(1e-9))?;
    let right = forward.cross(&up);
    Some((right, forward))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gridlines_fall_on_round_values() {
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(grid_step(1.0), 0.5));
        assert!(close(grid_step(0.4), 0.1));
        assert!(close(grid_step(3.0), 1.0));
        assert!(close(grid_step(0.9), 0.5));
        assert_eq!(label(0.2, 0.1), "0.2");
        assert_eq!(label(2.0, 1.0), "2");
    }

    #[test]
    fn every_letter_of_the_labels_has_a_glyph() {
        for c in ('A'..='Z').chain('0'..='9').chain(['.', '-', '+']) {
            assert!(glyph(c).is_some_and(|g| g.iter().any(|r| *r != 0)), "{c}");
        }
        assert_eq!(glyph('x'), glyph('X'));
        assert_eq!(glyph(' '), None);
    }

    #[test]
    fn digits_are_drawn_and_clipped_at_the_border() {
        let mut canvas = Canvas::new();
        canvas.text(10, 10, "0.5", 2, INK);
        canvas.text(WIDTH as i64 - 3, HEIGHT as i64 - 3, "88", 2, INK);
        let inked = canvas.image.pixels().filter(|p| **p == INK).count();
        // "0" has 12 of 15 font pixels, "." 1, "5" 11: 24 x 4 pixels, plus
        // a clipped corner of the second text.
        assert!((96..110).contains(&inked), "{inked}");
    }
}
