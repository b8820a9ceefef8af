//! The co-observation graph of a wand or board calibration: which camera
//! pairs saw the target in the same frames, its connected groups, and the spanning tree
//! along which initial poses are chained (the graph anipose and Kalibr
//! build, whose splitting is their users' most common failure).

/// Shared-frame counts between cameras: `shared[a][b]` is the number of
/// frames both `a` and `b` detected the wand in.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CoObservations {
    /// Symmetric count matrix, zero diagonal.
    pub shared: Vec<Vec<usize>>,
}

impl CoObservations {
    /// Count shared frames from per-camera "saw the wand" flags
    /// (`seen[c][k]` for camera `c`, frame `k`).
    pub fn count(seen: &[Vec<bool>]) -> Self {
        let n = seen.len();
        let mut shared = vec![vec![0; n]; n];
        for a in 0..n {
            for b in a + 1..n {
                let s = seen[a]
                    .iter()
                    .zip(&seen[b])
                    .filter(|(x, y)| **x && **y)
                    .count();
                shared[a][b] = s;
                shared[b][a] = s;
            }
        }
        Self { shared }
    }

    /// Number of cameras.
    pub fn len(&self) -> usize {
        self.shared.len()
    }

    /// The camera with the most shared frames over its edges (pairs with at
    /// least `min_shared` frames); ties go to the lower index.
    pub fn best_connected(&self, min_shared: usize) -> usize {
        (0..self.len())
            .max_by_key(|&a| {
                let total: usize = self.shared[a].iter().filter(|&&s| s >= min_shared).sum();
                (total, std::cmp::Reverse(a))
            })
            .unwrap_or(0)
    }

    /// Connected groups over edges of at least `min_shared` frames, the
    /// group of `root` first, each group sorted by index.
    pub fn groups(&self, root: usize, min_shared: usize) -> Vec<Vec<usize>> {
        let n = self.len();
        let mut group_of = vec![usize::MAX; n];
        let mut groups = Vec::new();
        let order = std::iter::once(root).chain((0..n).filter(|&c| c != root));
        for start in order {
            if group_of[start] != usize::MAX {
                continue;
            }
            let g = groups.len();
            let mut members = vec![start];
            group_of[start] = g;
            let mut i = 0;
            while i < members.len() {
                let a = members[i];
                for (b, group) in group_of.iter_mut().enumerate() {
                    if *group == usize::MAX && self.shared[a][b] >= min_shared {
                        *group = g;
                        members.push(b);
                    }
                }
                i += 1;
            }
            members.sort_unstable();
            groups.push(members);
        }
        groups
    }

    /// The maximum spanning tree (by shared frames) from `root` over edges
    /// of at least `min_shared` frames, as `(parent, child)` edges in the
    /// order cameras join (Prim). Cameras not reachable are left out.
    pub fn spanning_tree(&self, root: usize, min_shared: usize) -> Vec<(usize, usize)> {
        self.spanning_forest_from(&[root], min_shared)
    }

    /// The maximum spanning tree grown from every camera of `roots` at
    /// once (cameras placed already, e.g. all that saw a board's home
    /// pose): `(parent, child)` edges in joining order, children never in
    /// `roots`.
    pub fn spanning_forest_from(&self, roots: &[usize], min_shared: usize) -> Vec<(usize, usize)> {
        let n = self.len();
        let mut in_tree = vec![false; n];
        for &r in roots {
            in_tree[r] = true;
        }
        let mut edges = Vec::new();
        loop {
            let best = (0..n)
                .filter(|&a| in_tree[a])
                .flat_map(|a| (0..n).filter(|&b| !in_tree[b]).map(move |b| (a, b)))
                .filter(|&(a, b)| self.shared[a][b] >= min_shared)
                .max_by_key(|&(a, b)| (self.shared[a][b], std::cmp::Reverse((a, b))));
            let Some((a, b)) = best else { break };
            in_tree[b] = true;
            edges.push((a, b));
        }
        edges
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Cameras 0-2 share frames 0..10; cameras 3-4 share frames 10..20.
    fn split() -> CoObservations {
        let seen: Vec<Vec<bool>> = (0..5)
            .map(|c| (0..20).map(|k| (k < 10) == (c < 3)).collect())
            .collect();
        CoObservations::count(&seen)
    }

    #[test]
    fn a_split_rig_has_two_groups_and_a_tree_over_the_first() {
        let g = split();
        assert_eq!(g.shared[0][1], 10);
        assert_eq!(g.shared[0][3], 0);
        assert_eq!(g.groups(0, 5), vec![vec![0, 1, 2], vec![3, 4]]);
        assert_eq!(g.groups(4, 5), vec![vec![3, 4], vec![0, 1, 2]]);
        let tree = g.spanning_tree(0, 5);
        assert_eq!(tree.len(), 2);
        assert!(tree.iter().all(|&(a, b)| a < 3 && b < 3));
    }

    #[test]
    fn too_few_shared_frames_make_no_edge() {
        let g = split();
        assert_eq!(g.groups(0, 11).len(), 5);
        assert!(g.spanning_tree(0, 11).is_empty());
    }
}
