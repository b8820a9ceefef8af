//! Optimal assignment (the Hungarian method, Kuhn 1955 / Munkres 1957, in
//! the O(n^3) shortest-augmenting-path form with dual potentials) with a
//! gate: rows and columns may stay unassigned, so tracked limbs whose tip
//! is missing and tips that belong to no tracked limb are both allowed.

/// A cost that never pairs: larger than any real cost, finite so the dual
/// potentials stay finite.
const FORBIDDEN: f64 = 1e15;

/// Minimum-cost square assignment: `costs` is `n x n`, row-major. Returns
/// `col_of_row`. Costs must be finite.
fn hungarian_square(n: usize, costs: &[f64]) -> Vec<usize> {
    // 1-based potentials and matching as in the classic formulation; index 0
    // is the virtual start column.
    let inf = f64::INFINITY;
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; n + 1];
    let mut row_of_col = vec![0usize; n + 1];
    let mut way = vec![0usize; n + 1];
    for i in 1..=n {
        row_of_col[0] = i;
        let mut j0 = 0usize;
        let mut min_to = vec![inf; n + 1];
        let mut used = vec![false; n + 1];
        loop {
            used[j0] = true;
            let i0 = row_of_col[j0];
            let mut delta = inf;
            let mut j1 = 0usize;
            for j in 1..=n {
                if used[j] {
                    continue;
                }
                let cur = costs[(i0 - 1) * n + (j - 1)] - u[i0] - v[j];
                if cur < min_to[j] {
                    min_to[j] = cur;
                    way[j] = j0;
                }
                if min_to[j] < delta {
                    delta = min_to[j];
                    j1 = j;
                }
            }
            for j in 0..=n {
                if used[j] {
                    u[row_of_col[j]] += delta;
                    v[j] -= delta;
                } else {
                    min_to[j] -= delta;
                }
            }
            j0 = j1;
            if row_of_col[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            row_of_col[j0] = row_of_col[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut col_of_row = vec![0usize; n];
    for j in 1..=n {
        if row_of_col[j] > 0 {
            col_of_row[row_of_col[j] - 1] = j - 1;
        }
    }
    col_of_row
}

/// The assignment of `rows` to `cols` (costs `cost(r, c)`, row-major in
/// `costs`, non-negative) that minimizes the total cost of its pairs plus
/// `gate / 2` for every row and every column left unassigned: a pair is
/// made only when it costs less than `gate` and it does not spoil a better
/// overall assignment. A non-finite cost or one `>= gate` never pairs.
/// Returns, for each row, its column or `None`.
pub fn assign_gated(rows: usize, cols: usize, costs: &[f64], gate: f64) -> Vec<Option<usize>> {
    debug_assert_eq!(costs.len(), rows * cols);
    if rows == 0 {
        return Vec::new();
    }
    if cols == 0 {
        return vec![None; rows];
    }
    let n = rows + cols;
    let half = gate / 2.0;
    let mut m = vec![FORBIDDEN; n * n];
    for r in 0..rows {
        for c in 0..cols {
            let x = costs[r * cols + c];
            if x.is_finite() && x < gate {
                m[r * n + c] = x.max(0.0);
            }
        }
        // Row r left unassigned: its own dummy column.
        m[r * n + cols + r] = half;
    }
    for c in 0..cols {
        // Column c left unassigned: its own dummy row.
        let dummy_row = rows + c;
        m[dummy_row * n + c] = half;
        for r in 0..rows {
            // Dummy rows take dummy columns for free.
            m[dummy_row * n + cols + r] = 0.0;
        }
    }
    let col_of_row = hungarian_square(n, &m);
    (0..rows)
        .map(|r| {
            let c = col_of_row[r];
            (c < cols && m[r * n + c] < FORBIDDEN).then_some(c)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every assignment of `rows` to `cols` by brute force (rows <= 6).
    fn brute_force(rows: usize, cols: usize, costs: &[f64], gate: f64) -> f64 {
        fn go(
            r: usize,
            rows: usize,
            cols: usize,
            costs: &[f64],
            gate: f64,
            used: &mut Vec<bool>,
        ) -> f64 {
            if r == rows {
                return used.iter().filter(|u| !**u).count() as f64 * gate / 2.0;
            }
            let mut best = gate / 2.0 + go(r + 1, rows, cols, costs, gate, used);
            for c in 0..cols {
                let x = costs[r * cols + c];
                if !used[c] && x < gate {
                    used[c] = true;
                    best = best.min(x + go(r + 1, rows, cols, costs, gate, used));
                    used[c] = false;
                }
            }
            best
        }
        go(0, rows, cols, costs, gate, &mut vec![false; cols])
    }

    fn total(rows: usize, cols: usize, costs: &[f64], gate: f64, a: &[Option<usize>]) -> f64 {
        let paired: f64 = (0..rows)
            .filter_map(|r| a[r].map(|c| costs[r * cols + c]))
            .sum();
        let unpaired = rows - a.iter().flatten().count() + cols - a.iter().flatten().count();
        paired + unpaired as f64 * gate / 2.0
    }

    #[test]
    fn the_hungarian_method_finds_the_optimum_a_greedy_choice_misses() {
        // Greedy would pair row 0 with column 0 (cost 1) and force row 1 onto
        // 10; the optimum crosses them (2 + 2).
        let costs = [1.0, 2.0, 2.0, 10.0];
        let a = assign_gated(2, 2, &costs, 100.0);
        assert_eq!(a, vec![Some(1), Some(0)]);
    }

    #[test]
    fn assignments_match_brute_force_on_pseudo_random_rectangles() {
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for rows in 0..=5 {
            for cols in 0..=5 {
                for _ in 0..6 {
                    let costs: Vec<f64> = (0..rows * cols).map(|_| next() * 10.0).collect();
                    let gate = 2.0 + next() * 10.0;
                    let a = assign_gated(rows, cols, &costs, gate);
                    // A column is used at most once; pairs are under the gate.
                    let mut seen = vec![false; cols];
                    for (r, c) in a.iter().enumerate() {
                        if let Some(c) = *c {
                            assert!(!seen[c]);
                            seen[c] = true;
                            assert!(costs[r * cols + c] < gate);
                        }
                    }
                    let best = brute_force(rows, cols, &costs, gate);
                    let got = total(rows, cols, &costs, gate, &a);
                    assert!((got - best).abs() < 1e-9, "{rows}x{cols}: {got} vs {best}");
                }
            }
        }
    }

    #[test]
    fn costs_beyond_the_gate_leave_rows_unassigned() {
        let costs = [5.0, f64::NAN, f64::INFINITY, 0.5];
        assert_eq!(assign_gated(2, 2, &costs, 1.0), vec![None, Some(1)]);
        assert_eq!(assign_gated(3, 0, &[], 1.0), vec![None, None, None]);
        assert!(assign_gated(0, 4, &[], 1.0).is_empty());
    }
}
