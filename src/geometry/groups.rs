//! Indices grouped by a small integer key, as compressed rows (a counting
//! sort; Knuth, TAOCP vol. 3, 5.2): the members of group `g` are
//! `members[start[g]..start[g + 1]]`, ascending. Used wherever elements are
//! bucketed once and read back by bucket (grid cells, vertex clusters).

/// Group the indices `0..keys.len()` by `keys[i] < groups`: returns
/// `(start, members)` with `start.len() == groups + 1`.
pub fn group_by_key(keys: &[u32], groups: usize) -> (Vec<u32>, Vec<u32>) {
    let mut start = vec![0u32; groups + 1];
    for &k in keys {
        start[k as usize + 1] += 1;
    }
    for g in 0..groups {
        start[g + 1] += start[g];
    }
    let mut fill = start.clone();
    let mut members = vec![0u32; keys.len()];
    for (i, &k) in keys.iter().enumerate() {
        members[fill[k as usize] as usize] = i as u32;
        fill[k as usize] += 1;
    }
    (start, members)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn members_are_grouped_ascending_with_empty_groups_kept() {
        let (start, members) = group_by_key(&[2, 0, 2, 2, 0], 4);
        assert_eq!(start, vec![0, 2, 2, 5, 5]);
        assert_eq!(members, vec![1, 4, 0, 2, 3]);
    }
}
