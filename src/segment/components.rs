//! Connected components of a binary mask on scanline runs: the blob filter
//! and hole filling of segmentation (thesis 4.2).
//!
//! A mask row is cut into runs of equal pixels; runs of adjacent rows are
//! joined with a union-find (path halving) where they touch, so the cost is
//! one scan of the pixels plus work proportional to the number of runs,
//! which for a silhouette is a few per row. Foreground runs touch with
//! 8-connectivity (they overlap or meet diagonally), background runs with
//! 4-connectivity (they overlap), the dual pair of digital topology.

use super::PixelBox;

/// A horizontal run of pixels of row `y`, columns `x0..x1` (half open).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Run {
    pub y: u32,
    pub x0: u32,
    pub x1: u32,
}

/// Runs of one image, row by row: `rows[y]..rows[y + 1]` indexes the runs
/// of row `y`, left to right.
#[derive(Debug, Default, Clone)]
pub(crate) struct Runs {
    pub runs: Vec<Run>,
    pub rows: Vec<usize>,
}

impl Runs {
    /// The runs of non-zero pixels of a row-major `width x height` mask.
    pub fn foreground(mask: &[u8], width: usize, height: usize) -> Self {
        let mut out = Runs {
            runs: Vec::new(),
            rows: Vec::with_capacity(height + 1),
        };
        for y in 0..height {
            out.rows.push(out.runs.len());
            let row = &mask[y * width..(y + 1) * width];
            let mut x = 0;
            while x < width {
                // Skip background eight pixels at a time.
                while x + 8 <= width
                    && u64::from_ne_bytes(row[x..x + 8].try_into().expect("8 bytes")) == 0
                {
                    x += 8;
                }
                while x < width && row[x] == 0 {
                    x += 1;
                }
                if x == width {
                    break;
                }
                let x0 = x;
                while x < width && row[x] != 0 {
                    x += 1;
                }
                out.runs.push(Run {
                    y: y as u32,
                    x0: x0 as u32,
                    x1: x as u32,
                });
            }
        }
        out.rows.push(out.runs.len());
        out
    }

    /// The runs of the pixels of a `width x height` image that are in no
    /// run of `self` (the complement, row by row).
    pub fn complement(&self, width: usize) -> Self {
        let height = self.rows.len().saturating_sub(1);
        let mut out = Runs {
            runs: Vec::with_capacity(self.runs.len() + height),
            rows: Vec::with_capacity(height + 1),
        };
        for y in 0..height {
            out.rows.push(out.runs.len());
            let mut x = 0u32;
            for r in &self.runs[self.rows[y]..self.rows[y + 1]] {
                if r.x0 > x {
                    out.runs.push(Run {
                        y: y as u32,
                        x0: x,
                        x1: r.x0,
                    });
                }
                x = r.x1;
            }
            if (x as usize) < width {
                out.runs.push(Run {
                    y: y as u32,
                    x0: x,
                    x1: width as u32,
                });
            }
        }
        out.rows.push(out.runs.len());
        out
    }

    /// Keep only the runs for which `keep(run index)` holds.
    pub fn retain(&self, mut keep: impl FnMut(usize) -> bool) -> Self {
        let height = self.rows.len().saturating_sub(1);
        let mut out = Runs {
            runs: Vec::with_capacity(self.runs.len()),
            rows: Vec::with_capacity(height + 1),
        };
        for y in 0..height {
            out.rows.push(out.runs.len());
            for i in self.rows[y]..self.rows[y + 1] {
                if keep(i) {
                    out.runs.push(self.runs[i]);
                }
            }
        }
        out.rows.push(out.runs.len());
        out
    }

    /// Connected components: per run, a component id in `0..count`, and
    /// `count`. `diagonal` selects 8-connectivity (runs of adjacent rows
    /// that meet at a corner touch), else 4-connectivity.
    pub fn components(&self, diagonal: bool) -> (Vec<u32>, usize) {
        let n = self.runs.len();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        let slack = diagonal as u32;
        for y in 1..self.rows.len().saturating_sub(1) {
            let (mut i, pe) = (self.rows[y - 1], self.rows[y]);
            let (mut j, ce) = (self.rows[y], self.rows[y + 1]);
            while i < pe && j < ce {
                let (a, b) = (self.runs[i], self.runs[j]);
                if a.x0 < b.x1 + slack && b.x0 < a.x1 + slack {
                    union(&mut parent, i as u32, j as u32);
                }
                if a.x1 <= b.x1 {
                    i += 1;
                } else {
                    j += 1;
                }
            }
        }
        // Dense ids in order of first appearance.
        let mut id = vec![u32::MAX; n];
        let mut count = 0usize;
        let mut labels = vec![0u32; n];
        for (k, label) in labels.iter_mut().enumerate() {
            let root = find(&mut parent, k as u32) as usize;
            if id[root] == u32::MAX {
                id[root] = count as u32;
                count += 1;
            }
            *label = id[root];
        }
        (labels, count)
    }

    /// The bounding box of all runs, `None` when there are none.
    pub fn bbox(&self) -> Option<PixelBox> {
        let first = self.runs.first()?;
        let last = self.runs.last()?;
        let x0 = self.runs.iter().map(|r| r.x0).min()?;
        let x1 = self.runs.iter().map(|r| r.x1).max()?;
        Some(PixelBox {
            x0,
            y0: first.y,
            x1: x1 - 1,
            y1: last.y,
        })
    }
}

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        let grand = parent[parent[x as usize] as usize];
        parent[x as usize] = grand;
        x = grand;
    }
    x
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        // The smaller index is the root: stable and keeps trees shallow
        // enough with path halving.
        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
        parent[hi as usize] = lo;
    }
}

/// Set the pixels of `runs` to `value` in a row-major mask of `width`.
pub(super) fn paint(mask: &mut [u8], width: usize, runs: &[Run], value: u8) {
    for r in runs {
        let start = r.y as usize * width;
        mask[start + r.x0 as usize..start + r.x1 as usize].fill(value);
    }
}

/// How [`clean`] filters blobs and fills holes.
#[derive(Debug, Clone, Copy)]
pub(super) struct Cleaning {
    /// Foreground components of fewer pixels are noise...
    pub min_area: usize,
    /// ...unless within this many pixels (Chebyshev) of a kept component.
    pub reach: u32,
    /// Fill enclosed background components...
    pub fill_holes: bool,
    /// ...whose mean difference to the background exceeds this.
    pub hole_difference: u8,
}

/// The blob filter and hole filling in place on a row-major 0/1 `mask`
/// with `diff(i)` the background difference of pixel `i`:
///
/// 1. 8-connected foreground components of at least `min_area` pixels are
///    kept; so, repeatedly, is any smaller one within `reach` pixels of a
///    kept one (the detached fragments of a thin part drawn at pixel
///    centres); the rest become background.
/// 2. When `fill_holes`, 4-connected background components that touch no
///    image border and whose mean `diff` exceeds `hole_difference` (they do
///    not look like the background: the subject's colour came close to it)
///    become foreground; enclosed components that look like the
///    background are the background seen between parts and stay.
///
/// Returns the bounding box of the resulting foreground.
pub(super) fn clean(
    mask: &mut [u8],
    diff: impl Fn(usize) -> u8,
    width: usize,
    height: usize,
    cleaning: Cleaning,
) -> Option<PixelBox> {
    let fg = Runs::foreground(mask, width, height);
    let (labels, count) = fg.components(true);
    let mut area = vec![0usize; count];
    for (r, &l) in fg.runs.iter().zip(&labels) {
        area[l as usize] += (r.x1 - r.x0) as usize;
    }
    let mut kept: Vec<bool> = area.iter().map(|&a| a >= cleaning.min_area).collect();
    let kept_runs = if kept.iter().all(|&k| k) {
        fg
    } else {
        keep_near(&fg, &labels, &mut kept, cleaning.reach);
        let dropped: Vec<Run> = fg
            .runs
            .iter()
            .zip(&labels)
            .filter(|&(_, &l)| !kept[l as usize])
            .map(|(r, _)| *r)
            .collect();
        paint(mask, width, &dropped, 0);
        fg.retain(|i| kept[labels[i] as usize])
    };
    if cleaning.fill_holes && !kept_runs.runs.is_empty() {
        let bg = kept_runs.complement(width);
        let (labels, count) = bg.components(false);
        let mut border = vec![false; count];
        let mut sum = vec![0u64; count];
        let mut pixels = vec![0u64; count];
        for (r, &l) in bg.runs.iter().zip(&labels) {
            let l = l as usize;
            if r.y == 0 || r.y as usize + 1 == height || r.x0 == 0 || r.x1 as usize == width {
                border[l] = true;
            }
            if !border[l] {
                let start = r.y as usize * width;
                sum[l] += (start + r.x0 as usize..start + r.x1 as usize)
                    .map(|i| diff(i) as u64)
                    .sum::<u64>();
                pixels[l] += (r.x1 - r.x0) as u64;
            }
        }
        let fill: Vec<bool> = (0..count)
            .map(|l| !border[l] && sum[l] > cleaning.hole_difference as u64 * pixels[l])
            .collect();
        let holes: Vec<Run> = bg
            .runs
            .iter()
            .zip(&labels)
            .filter(|&(_, &l)| fill[l as usize])
            .map(|(r, _)| *r)
            .collect();
        paint(mask, width, &holes, 1);
    }
    // Holes lie inside the foreground's box, so it bounds the result.
    kept_runs.bbox()
}

/// Mark as kept, until nothing changes, every component with a run within
/// `reach` pixels (Chebyshev distance) of a run of a kept component.
fn keep_near(runs: &Runs, labels: &[u32], kept: &mut [bool], reach: u32) {
    let height = runs.rows.len().saturating_sub(1) as u32;
    loop {
        let mut changed = false;
        for (i, r) in runs.runs.iter().enumerate() {
            if kept[labels[i] as usize] {
                continue;
            }
            let (lo, hi) = (r.y.saturating_sub(reach), (r.y + reach).min(height - 1));
            let near = (lo..=hi).any(|y| {
                runs.runs[runs.rows[y as usize]..runs.rows[y as usize + 1]]
                    .iter()
                    .zip(&labels[runs.rows[y as usize]..])
                    .any(|(o, &l)| kept[l as usize] && o.x0 < r.x1 + reach && r.x0 < o.x1 + reach)
            });
            if near {
                kept[labels[i] as usize] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A mask from rows of text: `#` foreground, anything else background.
    fn mask(rows: &[&str]) -> (Vec<u8>, usize, usize) {
        let w = rows[0].len();
        let data = rows
            .iter()
            .flat_map(|r| r.bytes().map(|b| (b == b'#') as u8))
            .collect();
        (data, w, rows.len())
    }

    /// Blobs of `min_area`, no reach; holes filled whatever their colour
    /// (the tests' difference is 1 everywhere).
    fn cleaning(min_area: usize, fill_holes: bool) -> Cleaning {
        Cleaning {
            min_area,
            reach: 0,
            fill_holes,
            hole_difference: 0,
        }
    }

    #[test]
    fn a_diagonal_chain_is_one_foreground_component() {
        let (m, w, h) = mask(&["#...", ".#..", "..#.", "...#"]);
        let (_, count) = Runs::foreground(&m, w, h).components(true);
        assert_eq!(count, 1);
        let (_, count) = Runs::foreground(&m, w, h).components(false);
        assert_eq!(count, 4);
    }

    #[test]
    fn separate_blobs_are_separate_components_with_their_areas() {
        let (m, w, h) = mask(&["##....#", "##....#", ".......", "...###."]);
        let fg = Runs::foreground(&m, w, h);
        let (labels, count) = fg.components(true);
        assert_eq!(count, 3);
        let mut area = vec![0; count];
        for (r, &l) in fg.runs.iter().zip(&labels) {
            area[l as usize] += r.x1 - r.x0;
        }
        assert_eq!(area, vec![4, 2, 3]);
    }

    #[test]
    fn a_u_shape_joins_its_arms_through_the_bottom_row() {
        let (m, w, h) = mask(&["#...#", "#...#", "#####"]);
        let (_, count) = Runs::foreground(&m, w, h).components(true);
        assert_eq!(count, 1);
    }

    #[test]
    fn complement_covers_exactly_the_other_pixels() {
        let (m, w, h) = mask(&["..##..#", "#######", "......."]);
        let bg = Runs::foreground(&m, w, h).complement(w);
        let mut painted = vec![0u8; w * h];
        paint(&mut painted, w, &bg.runs, 1);
        let inverse: Vec<u8> = m.iter().map(|&v| 1 - v).collect();
        assert_eq!(painted, inverse);
    }

    #[test]
    fn small_blobs_are_dropped_and_large_ones_kept() {
        let (mut m, w, h) = mask(&["##.....", "##.....", "......#", "......."]);
        let bbox = clean(&mut m, |_| 1, w, h, cleaning(3, true));
        let (expected, _, _) = mask(&["##.....", "##.....", ".......", "......."]);
        assert_eq!(m, expected);
        assert_eq!(
            bbox,
            Some(PixelBox {
                x0: 0,
                y0: 0,
                x1: 1,
                y1: 1
            })
        );
    }

    #[test]
    fn enclosed_holes_are_filled_but_open_bays_are_not() {
        let (mut m, w, h) = mask(&[
            ".......", //
            ".#####.", //
            ".#..#..", //
            ".####..", //
            ".......",
        ]);
        clean(&mut m, |_| 1, w, h, cleaning(1, true));
        let (expected, _, _) = mask(&[
            ".......", //
            ".#####.", //
            ".####..", //
            ".####..", //
            ".......",
        ]);
        assert_eq!(m, expected);
    }

    #[test]
    fn a_diagonal_gap_does_not_open_a_hole() {
        // The hole's only way out is between two diagonal foreground
        // pixels, which 4-connected background cannot pass.
        let (mut m, w, h) = mask(&[
            "......", //
            ".###..", //
            ".#.#..", //
            ".##.#.", //
            "......",
        ]);
        clean(&mut m, |_| 1, w, h, cleaning(1, true));
        assert_eq!(m[2 * w + 2], 1, "enclosed pixel filled");
        assert_eq!(m[3 * w + 3], 0, "diagonal notch stays open");
    }

    #[test]
    fn holes_stay_when_filling_is_off() {
        let (mut m, w, h) = mask(&["#####", "#...#", "#####"]);
        let before = m.clone();
        clean(&mut m, |_| 1, w, h, cleaning(1, false));
        assert_eq!(m, before);
    }

    #[test]
    fn small_fragments_near_a_kept_blob_are_kept_in_a_chain() {
        // A body, a fragment two pixels off it, another two pixels off that
        // fragment (a thin leg), and a far speck.
        let (mut m, w, h) = mask(&[
            "###.......#", //
            "###.#......", //
            "###...#....", //
        ]);
        let reach = Cleaning {
            reach: 2,
            ..cleaning(4, false)
        };
        clean(&mut m, |_| 1, w, h, reach);
        let (expected, _, _) = mask(&[
            "###........", //
            "###.#......", //
            "###...#....", //
        ]);
        assert_eq!(m, expected);
        // Without reach, the fragments go too.
        let (mut m, _, _) = mask(&["###.......#", "###.#......", "###...#...."]);
        clean(&mut m, |_| 1, w, h, cleaning(4, false));
        assert_eq!(m.iter().filter(|&&v| v == 1).count(), 9);
    }

    #[test]
    fn a_hole_is_filled_only_when_it_differs_from_the_background() {
        let rows = ["#####", "#...#", "#####"];
        let look = |d: u8| {
            let (mut m, w, h) = mask(&rows);
            let fill = Cleaning {
                hole_difference: 10,
                ..cleaning(1, true)
            };
            clean(&mut m, |_| d, w, h, fill);
            m.iter().filter(|&&v| v == 1).count()
        };
        assert_eq!(look(15), 15, "subject-coloured hole filled");
        assert_eq!(look(10), 12, "background-coloured hole stays");
    }

    #[test]
    fn an_empty_mask_has_no_box() {
        let mut m = vec![0u8; 12];
        assert_eq!(clean(&mut m, |_| 1, 4, 3, cleaning(1, true)), None);
        assert!(m.iter().all(|&v| v == 0));
    }
}
