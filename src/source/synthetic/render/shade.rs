//! Shading of body pixels and the contrast guarantee that makes the
//! synthetic stage fair to segmentation (thesis 4.2: foreground where the
//! colour difference to the background exceeds a threshold, 20/255 by
//! default).
//!
//! Bodies are Lambert-shaded with one fixed directional light plus ambient.
//! A shaded colour that comes within [`MIN_CONTRAST`] of the background
//! pixel behind it (on every channel) is pushed away on the channel where
//! it already differs most, so every body pixel differs from the clean
//! plate by at least `MIN_CONTRAST - 2 * NOISE_AMPLITUDE` on some channel
//! while background pixels differ by at most `2 * NOISE_AMPLITUDE`.

use crate::geometry::Vector3;

/// Smallest largest-channel difference between a body pixel and the
/// noise-free background behind it, 8-bit levels.
pub const MIN_CONTRAST: u8 = 54;
/// Ambient share of the lighting.
pub const AMBIENT: f64 = 0.35;
/// Diffuse (Lambert) share of the lighting.
pub const DIFFUSE: f64 = 0.65;

/// Direction towards the light, world coordinates (from above, slightly
/// off the vertical so the ring of cameras sees lit and shaded sides).
pub fn light_direction() -> Vector3 {
    Vector3::new(0.35, -0.25, 0.9).normalize()
}

/// Lambert shading of a base colour for an outward unit normal `normal`
/// (world) and unit light direction `light`.
#[inline]
pub fn lambert(colour: [u8; 3], normal: &Vector3, light: &Vector3) -> [u8; 3] {
    let k = AMBIENT + DIFFUSE * normal.dot(light).max(0.0);
    colour.map(|c| (c as f64 * k).round().clamp(0.0, 255.0) as u8)
}

/// Ensure `max_c |colour_c - background_c| >= MIN_CONTRAST`: if not, move
/// the channel that differs most (first one on ties) to exactly
/// `MIN_CONTRAST` away from the background, in the direction it already
/// differs (or the feasible one near the ends of the range).
#[inline]
pub fn ensure_contrast(colour: [u8; 3], background: [u8; 3]) -> [u8; 3] {
    let diff = [0, 1, 2].map(|c| colour[c] as i16 - background[c] as i16);
    let mut best = 0;
    for c in 1..3 {
        if diff[c].abs() > diff[best].abs() {
            best = c;
        }
    }
    let m = MIN_CONTRAST as i16;
    if diff[best].abs() >= m {
        return colour;
    }
    let bg = background[best] as i16;
    let up_ok = bg + m <= 255;
    let down_ok = bg - m >= 0;
    let up = match (up_ok, down_ok) {
        (true, true) => diff[best] > 0 || (diff[best] == 0 && bg < 128),
        (up, _) => up,
    };
    let mut out = colour;
    out[best] = if up {
        (bg + m) as u8
    } else {
        (bg - m).max(0) as u8
    };
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contrast(a: [u8; 3], b: [u8; 3]) -> i16 {
        (0..3)
            .map(|c| (a[c] as i16 - b[c] as i16).abs())
            .max()
            .unwrap()
    }

    #[test]
    fn every_colour_ends_up_far_enough_from_every_background() {
        for bg in [
            [72u8, 72, 72],
            [168, 168, 168],
            [120, 90, 150],
            [0, 255, 128],
        ] {
            for r in (0..=255).step_by(15) {
                for g in (0..=255).step_by(15) {
                    for b in (0..=255).step_by(15) {
                        let out = ensure_contrast([r as u8, g as u8, b as u8], bg);
                        assert!(
                            contrast(out, bg) >= MIN_CONTRAST as i16,
                            "{r} {g} {b} on {bg:?}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn colours_that_already_stand_out_are_untouched() {
        assert_eq!(
            ensure_contrast([200, 40, 40], [120, 120, 120]),
            [200, 40, 40]
        );
        // Close in every channel: only the most different one moves.
        assert_eq!(
            ensure_contrast([130, 118, 121], [120, 120, 120]),
            [174, 118, 121]
        );
    }

    #[test]
    fn the_lit_side_is_brighter_than_the_shaded_side() {
        let l = light_direction();
        let lit = lambert([200, 100, 60], &l, &l);
        let dark = lambert([200, 100, 60], &-l, &l);
        assert_eq!(lit, [200, 100, 60]);
        assert_eq!(dark, [70, 35, 21]);
    }
}
