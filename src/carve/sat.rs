//! Summed-area tables of silhouettes (Crow 1984), restricted to each
//! silhouette's bounding box: the number of foreground pixels in any pixel
//! rectangle in constant time, for the hierarchical carver.

use crate::segment::Silhouette;

/// Foreground counts of one silhouette over its bounding box.
#[derive(Debug, Clone)]
pub struct SummedArea {
    x0: i64,
    y0: i64,
    w: usize,
    h: usize,
    /// `(w + 1) * (h + 1)` prefix sums, row-major, first row and column 0.
    table: Vec<u32>,
}

impl SummedArea {
    /// The table of `silhouette` (an empty table when it has no bbox).
    /// The bbox must lie inside the image (checked by the carver).
    pub fn new(silhouette: &Silhouette) -> Self {
        let Some(b) = silhouette.bbox else {
            return Self {
                x0: 0,
                y0: 0,
                w: 0,
                h: 0,
                table: vec![0],
            };
        };
        let (w, h) = ((b.x1 - b.x0 + 1) as usize, (b.y1 - b.y0 + 1) as usize);
        let stride = silhouette.width as usize;
        let mut table = vec![0u32; (w + 1) * (h + 1)];
        for y in 0..h {
            let row = &silhouette.data[(b.y0 as usize + y) * stride + b.x0 as usize..][..w];
            let mut run = 0u32;
            for (x, &v) in row.iter().enumerate() {
                run += (v != 0) as u32;
                table[(y + 1) * (w + 1) + x + 1] = table[y * (w + 1) + x + 1] + run;
            }
        }
        Self {
            x0: b.x0 as i64,
            y0: b.y0 as i64,
            w,
            h,
            table,
        }
    }

    /// Foreground pixels in the inclusive rectangle `[x0, x1] x [y0, y1]`
    /// (pixel indices; any part outside the bbox counts nothing).
    #[inline]
    pub fn count(&self, x0: i64, y0: i64, x1: i64, y1: i64) -> u64 {
        let ax = (x0 - self.x0).max(0);
        let ay = (y0 - self.y0).max(0);
        let bx = (x1 - self.x0 + 1).min(self.w as i64);
        let by = (y1 - self.y0 + 1).min(self.h as i64);
        if ax >= bx || ay >= by {
            return 0;
        }
        let s = self.w + 1;
        let at = |x: i64, y: i64| self.table[y as usize * s + x as usize] as i64;
        (at(bx, by) - at(ax, by) - at(bx, ay) + at(ax, ay)) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segment::PixelBox;

    #[test]
    fn counts_match_brute_force() {
        let (w, h) = (13u32, 9u32);
        let data: Vec<u8> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                ((3..=10).contains(&x) && (2..=7).contains(&y) && (x * 7 + y * 3) % 5 != 0) as u8
            })
            .collect();
        let sil = Silhouette {
            width: w,
            height: h,
            data,
            bbox: Some(PixelBox {
                x0: 3,
                y0: 2,
                x1: 10,
                y1: 7,
            }),
        };
        let sat = SummedArea::new(&sil);
        for (x0, y0, x1, y1) in [
            (0, 0, 12, 8),
            (4, 3, 4, 3),
            (-5, -5, 5, 4),
            (9, 6, 20, 20),
            (11, 0, 12, 8),
        ] {
            let brute = (y0..=y1)
                .flat_map(|y| (x0..=x1).map(move |x| (x, y)))
                .filter(|&(x, y)| sil.get(x, y))
                .count() as u64;
            assert_eq!(sat.count(x0, y0, x1, y1), brute, "{x0} {y0} {x1} {y1}");
        }
    }
}
