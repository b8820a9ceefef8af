//! The static background of each synthetic camera: a smooth gradient with
//! clutter (rectangles and discs, like furniture and props around a real
//! stage), all in muted colours. Segmentation (thesis 4.2) must cope with
//! a non-uniform background; the muted range leaves room for every body
//! colour to stand out (see `shade`).

use super::noise::{Stream, stream_key};

/// Smallest channel value of any background pixel.
pub const BACKGROUND_MIN: u8 = 72;
/// Largest channel value of any background pixel.
pub const BACKGROUND_MAX: u8 = 168;

/// A muted colour: a grey level with a small tint, inside
/// `[BACKGROUND_MIN, BACKGROUND_MAX]` on every channel.
fn muted(rng: &mut Stream) -> [f64; 3] {
    let grey = rng.range(84.0, 156.0);
    [0, 1, 2].map(|_| grey + rng.range(-12.0, 12.0))
}

/// One piece of clutter, in pixel coordinates.
enum Shape {
    Rect { x0: f64, y0: f64, x1: f64, y1: f64 },
    Disc { cx: f64, cy: f64, r: f64 },
}

impl Shape {
    /// Pixel bounding box `(x0, y0, x1, y1)`, half-open, clipped.
    fn pixel_box(&self, w: usize, h: usize) -> (usize, usize, usize, usize) {
        let (x0, y0, x1, y1) = match *self {
            Shape::Rect { x0, y0, x1, y1 } => (x0, y0, x1, y1),
            Shape::Disc { cx, cy, r } => (cx - r, cy - r, cx + r, cy + r),
        };
        let clip = |v: f64, n: usize| v.clamp(0.0, n as f64) as usize;
        (
            clip(x0.floor(), w),
            clip(y0.floor(), h),
            clip(x1.ceil() + 1.0, w),
            clip(y1.ceil() + 1.0, h),
        )
    }

    fn contains(&self, x: f64, y: f64) -> bool {
        match *self {
            Shape::Rect { x0, y0, x1, y1 } => x >= x0 && x <= x1 && y >= y0 && y <= y1,
            Shape::Disc { cx, cy, r } => (x - cx).powi(2) + (y - cy).powi(2) <= r * r,
        }
    }
}

/// The noise-free background of camera `camera` (interleaved RGB, row
/// major, `width * height * 3` bytes), a pure function of `seed` and the
/// camera index. Every channel lies in `[BACKGROUND_MIN, BACKGROUND_MAX]`.
pub fn static_background(width: u32, height: u32, seed: u64, camera: usize) -> Vec<u8> {
    let (w, h) = (width as usize, height as usize);
    let mut rng = Stream::new(stream_key(seed, &[0xBAC6, camera as u64]));
    // Vertical gradient between two muted colours, with a gentle
    // horizontal undulation.
    let top = muted(&mut rng);
    let bottom = muted(&mut rng);
    let waves = rng.range(0.5, 2.0);
    let wave_phase = rng.range(0.0, std::f64::consts::TAU);
    let mut img = vec![0f64; w * h * 3];
    for y in 0..h {
        let s = y as f64 / (h.max(2) - 1) as f64;
        for x in 0..w {
            let wave =
                8.0 * (std::f64::consts::TAU * waves * x as f64 / w as f64 + wave_phase).sin();
            for c in 0..3 {
                img[(y * w + x) * 3 + c] = top[c] + (bottom[c] - top[c]) * s + wave;
            }
        }
    }
    // Clutter, sized relative to the image so it scales with resolution.
    let count = 14 + (rng.next_u64() % 10) as usize;
    let size = w.min(h) as f64;
    for _ in 0..count {
        let shape = if rng.unit() < 0.5 {
            let (cx, cy) = (rng.range(0.0, w as f64), rng.range(0.0, h as f64));
            let (hw, hh) = (rng.range(0.03, 0.2) * size, rng.range(0.03, 0.2) * size);
            Shape::Rect {
                x0: cx - hw,
                y0: cy - hh,
                x1: cx + hw,
                y1: cy + hh,
            }
        } else {
            Shape::Disc {
                cx: rng.range(0.0, w as f64),
                cy: rng.range(0.0, h as f64),
                r: rng.range(0.03, 0.15) * size,
            }
        };
        let colour = muted(&mut rng);
        let (x0, y0, x1, y1) = shape.pixel_box(w, h);
        for y in y0..y1 {
            for x in x0..x1 {
                if shape.contains(x as f64, y as f64) {
                    img[(y * w + x) * 3..][..3].copy_from_slice(&colour);
                }
            }
        }
    }
    img.iter()
        .map(|&v| {
            v.round()
                .clamp(BACKGROUND_MIN as f64, BACKGROUND_MAX as f64) as u8
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_background_is_muted_cluttered_and_deterministic() {
        let bg = static_background(160, 120, 3, 2);
        assert_eq!(bg.len(), 160 * 120 * 3);
        assert!(
            bg.iter()
                .all(|&v| (BACKGROUND_MIN..=BACKGROUND_MAX).contains(&v))
        );
        assert_eq!(bg, static_background(160, 120, 3, 2));
        assert_ne!(bg, static_background(160, 120, 3, 1));
        assert_ne!(bg, static_background(160, 120, 4, 2));
        // Not uniform: many distinct colours and a real spread.
        let mut colours: Vec<&[u8]> = bg.chunks(3).collect();
        colours.sort();
        colours.dedup();
        assert!(colours.len() > 50, "only {} colours", colours.len());
        let mean = bg.iter().map(|&v| v as f64).sum::<f64>() / bg.len() as f64;
        let var = bg.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / bg.len() as f64;
        assert!(var.sqrt() > 8.0, "std dev {}", var.sqrt());
    }
}
