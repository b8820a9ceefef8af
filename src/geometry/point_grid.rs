//! Points bucketed in a uniform grid of cubic cells, for exact nearest-point
//! and ball queries (a "cell list"; e.g. Bentley & Friedman 1979): a query
//! visits the cells around it instead of every point. Results are those of
//! a scan over every point in index order (ties to the lowest index, ball
//! members ascending), so a caller that scanned before gets the same bits.

use super::Point3;

/// Most cells along one axis (a point set far wider than its cell gets
/// wider cells instead).
const MAX_DIM: usize = 1 << 10;

/// An index of `points` by grid cell.
#[derive(Debug, Clone)]
pub struct PointGrid<'a> {
    points: &'a [Point3],
    /// Corner of cell (0, 0, 0).
    lo: Point3,
    /// Cell side, session units.
    cell: f64,
    /// Cells along x, y, z.
    dims: [usize; 3],
    /// Points of cell `c`: `items[start[c]..start[c + 1]]`, ascending.
    start: Vec<u32>,
    items: Vec<u32>,
}

impl<'a> PointGrid<'a> {
    /// Index `points` (finite coordinates) in cells of side about `cell`
    /// (session units; widened so no axis has more than 1024 cells).
    pub fn new(points: &'a [Point3], cell: f64) -> Self {
        let mut lo = Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut hi = -lo;
        for p in points {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        if points.is_empty() {
            (lo, hi) = (Point3::origin(), Point3::origin());
        }
        let extent = (hi - lo).max();
        let cell = if cell.is_finite() && cell > 0.0 {
            cell
        } else {
            1.0
        }
        .max(extent / (MAX_DIM - 1) as f64)
        .max(f64::MIN_POSITIVE);
        let dims = [0, 1, 2].map(|k| ((hi[k] - lo[k]) / cell) as usize + 1);
        let mut grid = Self {
            points,
            lo,
            cell,
            dims,
            start: Vec::new(),
            items: Vec::new(),
        };
        // Counting sort by cell: points ascending within each cell.
        let cells = dims[0] * dims[1] * dims[2];
        let cell_of: Vec<u32> = points
            .iter()
            .map(|p| grid.flat(grid.coords(p)) as u32)
            .collect();
        let (start, items) = super::groups::group_by_key(&cell_of, cells);
        grid.start = start;
        grid.items = items;
        grid
    }

    /// The indexed points.
    pub fn points(&self) -> &'a [Point3] {
        self.points
    }

    /// The cell holding `p`, clamped to the grid.
    fn coords(&self, p: &Point3) -> [usize; 3] {
        [0, 1, 2].map(|k| {
            // (Truncation is the floor here: only positive `x` is cast.)
            let x = (p[k] - self.lo[k]) / self.cell;
            if x > 0.0 {
                (x as usize).min(self.dims[k] - 1)
            } else {
                0
            }
        })
    }

    fn flat(&self, [x, y, z]: [usize; 3]) -> usize {
        (z * self.dims[1] + y) * self.dims[0] + x
    }

    /// The points of cell `c`.
    fn cell_items(&self, c: [usize; 3]) -> &[u32] {
        let f = self.flat(c);
        &self.items[self.start[f] as usize..self.start[f + 1] as usize]
    }

    /// The point nearest `p` and its squared distance; of equally near
    /// points the lowest index. `None` for an empty set.
    pub fn nearest(&self, p: &Point3) -> Option<(usize, f64)> {
        if self.points.is_empty() {
            return None;
        }
        let c = self.coords(p);
        let mut best = (f64::INFINITY, usize::MAX);
        let reach = self.dims.iter().copied().max().unwrap_or(1);
        for k in 0..=reach {
            // The cells at Chebyshev distance k from `c`.
            let lo = c.map(|x| x.saturating_sub(k));
            let hi = [0, 1, 2].map(|a| (c[a] + k).min(self.dims[a] - 1));
            let mut visit = |cell: [usize; 3]| {
                for &i in self.cell_items(cell) {
                    let d = (self.points[i as usize] - p).norm_squared();
                    if d < best.0 || (d == best.0 && (i as usize) < best.1) {
                        best = (d, i as usize);
                    }
                }
            };
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    if z.abs_diff(c[2]) == k || y.abs_diff(c[1]) == k {
                        (lo[0]..=hi[0]).for_each(|x| visit([x, y, z]));
                    } else {
                        // Off the shell's y and z faces only its two x
                        // faces are at distance k.
                        if c[0] >= k {
                            visit([c[0] - k, y, z]);
                        }
                        if c[0] + k < self.dims[0] {
                            visit([c[0] + k, y, z]);
                        }
                    }
                }
            }
            // Every point of a farther shell is at least k cells away.
            let bound = k as f64 * self.cell;
            if best.1 != usize::MAX && best.0 < bound * bound {
                break;
            }
        }
        Some((best.1, best.0))
    }

    /// Into `out` (cleared), ascending: every point `q` with
    /// `(q - p).norm_squared() <= r2`.
    pub fn within(&self, p: &Point3, r2: f64, out: &mut Vec<u32>) {
        out.clear();
        if self.points.is_empty() || r2.is_nan() || r2 < 0.0 {
            return;
        }
        let r = r2.sqrt();
        let lo = self.coords(&(p - nalgebra::Vector3::repeat(r)));
        let hi = self.coords(&(p + nalgebra::Vector3::repeat(r)));
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                for x in lo[0]..=hi[0] {
                    out.extend(
                        self.cell_items([x, y, z])
                            .iter()
                            .copied()
                            .filter(|&i| (self.points[i as usize] - p).norm_squared() <= r2),
                    );
                }
            }
        }
        out.sort_unstable();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::synthetic::render::noise::Stream;

    /// Points on a bumpy sphere plus a few on a grid (exact ties).
    fn cloud() -> Vec<Point3> {
        let mut pts = Vec::new();
        let mut rng = Stream::new(7);
        for _ in 0..3000 {
            let d = rng.unit_vector() * rng.range(1.0, 1.1);
            pts.push(Point3::new(d.x, d.y, 0.6 * d.z));
        }
        for i in 0..5 {
            for j in 0..5 {
                pts.push(Point3::new(i as f64 * 0.25, j as f64 * 0.25, 0.0));
                pts.push(Point3::new(i as f64 * 0.25, j as f64 * 0.25, 0.0));
            }
        }
        pts
    }

    #[test]
    fn queries_match_a_scan_over_every_point() {
        let pts = cloud();
        let mut out = Vec::new();
        for cell in [0.03, 0.2, 5.0] {
            let grid = PointGrid::new(&pts, cell);
            for (qi, q) in [
                Point3::new(0.0, 0.0, 0.0),
                Point3::new(0.25, 0.5, 0.0),
                Point3::new(0.3, -0.1, 0.2),
                Point3::new(3.0, 2.0, -4.0),
                Point3::new(-0.9, 0.1, 0.3),
            ]
            .iter()
            .enumerate()
            {
                let mut want = (f64::INFINITY, 0usize);
                for (i, p) in pts.iter().enumerate() {
                    let d = (p - q).norm_squared();
                    if d < want.0 {
                        want = (d, i);
                    }
                }
                assert_eq!(
                    grid.nearest(q),
                    Some((want.1, want.0)),
                    "cell {cell} query {qi}"
                );
                for r2 in [0.0, 0.01, 0.3, 100.0] {
                    grid.within(q, r2, &mut out);
                    let want: Vec<u32> = (0..pts.len() as u32)
                        .filter(|&i| (pts[i as usize] - q).norm_squared() <= r2)
                        .collect();
                    assert_eq!(out, want, "cell {cell} query {qi} r2 {r2}");
                }
            }
        }
        assert_eq!(PointGrid::new(&[], 1.0).nearest(&Point3::origin()), None);
    }
}
