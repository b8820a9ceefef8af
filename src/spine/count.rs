//! How many limbs (thesis 3.3): K0 = the mode of |E_t|, the reference frame
//! in the middle of the longest run of K0-tip frames, and, once tips are
//! tracked, the limbs that appear consistently. The thesis stopped at the
//! mode, which loses a limb tucked half the time (its adult human came out
//! with 4 limbs of 5); here every candidate tracked for a long enough run of
//! frames is kept, and candidates that are one limb lost and found again are
//! joined.

use super::limbs::limb_distance;
use crate::geometry::Point3;

/// The mode of the tip counts of the frames that have at least one tip
/// (`counts` per frame; `usable[k]` false leaves frame `k` out). Returns
/// `(mode, other counts tied with it)`. A tie is broken toward the larger
/// count: an extra candidate limb is culled later if it is not consistent,
/// while a limb missing from the reference must be found again. `None` when
/// no usable frame has a tip.
pub fn tip_count_mode(counts: &[usize], usable: &[bool]) -> Option<(usize, Vec<usize>)> {
    let mut freq: std::collections::BTreeMap<usize, usize> = Default::default();
    for (k, &c) in counts.iter().enumerate() {
        if c > 0 && usable.get(k).copied().unwrap_or(true) {
            *freq.entry(c).or_default() += 1;
        }
    }
    let best = *freq.values().max()?;
    let mut tied: Vec<usize> = freq
        .iter()
        .filter(|(_, f)| **f == best)
        .map(|(c, _)| *c)
        .collect();
    let mode = tied.pop()?;
    Some((mode, tied))
}

/// The reference frame (index into `counts`): the middle of the longest run
/// of consecutive frames with `k` tips (ties: the earliest run). `None`
/// when no frame has `k` tips.
pub fn reference_frame(counts: &[usize], k: usize) -> Option<usize> {
    let mut best: Option<(usize, usize)> = None; // (start, length)
    let mut start = None;
    for i in 0..=counts.len() {
        let inside = i < counts.len() && counts[i] == k;
        match (inside, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                let len = i - s;
                if best.is_none_or(|(_, l)| len > l) {
                    best = Some((s, len));
                }
                start = None;
            }
            _ => {}
        }
    }
    best.map(|(s, len)| s + (len - 1) / 2)
}

/// A candidate limb as the tracker left it.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// Its tip's mean position in the reference body frame.
    pub canonical: Point3,
    /// Its limb chain as last seen, reference body frame, tip first
    /// ([`super::limbs::FrameTree::tip_chain`]); may be empty.
    pub chain: Vec<Point3>,
    /// Whether it was observed in each frame (parallel to the frames).
    pub observed: Vec<bool>,
}

/// Longest run of consecutive `true`.
pub fn longest_run(observed: &[bool]) -> usize {
    let (mut best, mut cur) = (0, 0);
    for &o in observed {
        cur = if o { cur + 1 } else { 0 };
        best = best.max(cur);
    }
    best
}

/// Clear the short runs of `observed` (fewer than `min_run` frames, capped
/// at the sequence length) that are isolated: more than `max_gap` unseen
/// frames on both sides. Returns the frames cleared. A limb that flickers
/// (short gaps) keeps every sighting, and so does a run at either end of
/// the sequence.
pub fn drop_blips(observed: &mut [bool], min_run: usize, max_gap: usize) -> Vec<usize> {
    let n = observed.len();
    let need = min_run.min(n);
    let mut runs: Vec<(usize, usize)> = Vec::new();
    let mut start = None;
    for (i, &o) in observed.iter().chain(std::iter::once(&false)).enumerate() {
        match (o, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                runs.push((s, i));
                start = None;
            }
            _ => {}
        }
    }
    let mut cleared = Vec::new();
    for (r, &(s, e)) in runs.iter().enumerate() {
        if e - s >= need {
            continue;
        }
        // A run at either end of the sequence may be a limb coming or going
        // out of view: never a blip.
        if s == 0 || e == n {
            continue;
        }
        let gap_before = if r == 0 { s } else { s - runs[r - 1].1 };
        let gap_after = runs.get(r + 1).map_or(n - e, |next| next.0 - e);
        if gap_before > max_gap && gap_after > max_gap {
            for (i, o) in observed.iter_mut().enumerate().take(e).skip(s) {
                *o = false;
                cleared.push(i);
            }
        }
    }
    cleared
}

/// What [`consolidate`] decided.
#[derive(Debug, Clone, PartialEq)]
pub struct Consolidation {
    /// For each candidate: the kept limb it became (labels `0..kept`), or
    /// `None` when it was culled.
    pub label: Vec<Option<usize>>,
    /// Limbs kept (K).
    pub kept: usize,
    /// Candidates joined into another.
    pub joined: usize,
    /// Candidates culled.
    pub culled: usize,
    /// Sightings `(candidate, frame)` given up where a candidate was joined
    /// to one seen in the same frame (the less observed one's sighting there
    /// is a stray tip, not the limb).
    pub dropped: Vec<(usize, usize)>,
}

/// Join candidates that are one limb lost and found again (closer than
/// `join_distance` in the body frame by [`limb_distance`]: tip to tip, or
/// one's tip to the other's limb chain; closest pairs first), then keep
/// every joined limb tracked for at least `min_run` consecutive frames
/// (capped at the number of frames), at most `max_limbs` of them (the most
/// observed). Two candidates seen in the same frames are two limbs, unless
/// they share at most `max_overlap` frames and fewer than half of either's
/// sightings: a stray tip next to a limb started a track that then took
/// the limb over (a tip from one frame must not make a limb). They are
/// joined, and in the shared frames the less observed one's sightings are
/// given up ([`Consolidation::dropped`]). Labels follow the body-frame
/// position of each kept limb (x, then y, then z).
pub fn consolidate(
    candidates: &[Candidate],
    join_distance: f64,
    min_run: usize,
    max_overlap: usize,
    max_limbs: usize,
) -> Consolidation {
    let n = candidates.len();
    let frames = candidates.first().map_or(0, |c| c.observed.len());
    // Union-find over candidates, each group's observation mask and members.
    let mut group: Vec<usize> = (0..n).collect();
    let mut mask: Vec<Vec<bool>> = candidates.iter().map(|c| c.observed.clone()).collect();
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            let (ca, cb) = (&candidates[a], &candidates[b]);
            let d = limb_distance(&ca.canonical, &ca.chain, &cb.canonical, &cb.chain);
            if d < join_distance {
                pairs.push((d, a, b));
            }
        }
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    let find = |group: &Vec<usize>, mut v: usize| {
        while group[v] != v {
            v = group[v];
        }
        v
    };
    let mut joined = 0;
    let mut dropped = Vec::new();
    let seen = |m: &[bool]| m.iter().filter(|o| **o).count();
    for (_, a, b) in pairs {
        let (ra, rb) = (find(&group, a), find(&group, b));
        if ra == rb {
            continue;
        }
        let shared: Vec<usize> = (0..frames)
            .filter(|&f| mask[ra][f] && mask[rb][f])
            .collect();
        let (na, nb) = (seen(&mask[ra]), seen(&mask[rb]));
        if !shared.is_empty() && (shared.len() > max_overlap || 2 * shared.len() >= na.min(nb)) {
            continue;
        }
        // The less observed group gives up its sightings in the shared
        // frames (ties: the later root).
        let minor = if (nb, rb) < (na, ra) { rb } else { ra };
        for &f in &shared {
            for v in (0..n).filter(|&v| find(&group, v) == minor && candidates[v].observed[f]) {
                dropped.push((v, f));
            }
        }
        let (keep, gone) = (ra.min(rb), ra.max(rb));
        group[gone] = keep;
        let other = std::mem::take(&mut mask[gone]);
        for (m, o) in mask[keep].iter_mut().zip(other) {
            *m |= o;
        }
        joined += 1;
    }
    let need = min_run.min(frames).max(1);
    let mut roots: Vec<usize> = (0..n)
        .filter(|&v| group[v] == v && longest_run(&mask[v]) >= need)
        .collect();
    if roots.len() > max_limbs {
        let count = |v: usize| mask[v].iter().filter(|o| **o).count();
        roots.sort_by_key(|&v| (std::cmp::Reverse(count(v)), v));
        roots.truncate(max_limbs);
        roots.sort_unstable();
    }
    // Labels in order of body-frame position, so they do not depend on the
    // order the skeletons list their tips in.
    roots.sort_by(|&a, &b| {
        let (p, q) = (candidates[a].canonical, candidates[b].canonical);
        p.x.total_cmp(&q.x)
            .then(p.y.total_cmp(&q.y))
            .then(p.z.total_cmp(&q.z))
            .then(a.cmp(&b))
    });
    let label: Vec<Option<usize>> = (0..n)
        .map(|v| {
            let r = find(&group, v);
            roots.iter().position(|&x| x == r)
        })
        .collect();
    let groups = (0..n).filter(|&v| group[v] == v).count();
    Consolidation {
        label,
        kept: roots.len(),
        joined,
        culled: groups - roots.len(),
        dropped,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mode_ignores_empty_frames_and_breaks_ties_upward() {
        assert_eq!(tip_count_mode(&[5, 5, 4, 0, 0, 0], &[]), Some((5, vec![])));
        // 4 and 5 tips equally often: 5, with the tie reported.
        assert_eq!(tip_count_mode(&[4, 5, 4, 5, 3], &[]), Some((5, vec![4])));
        assert_eq!(tip_count_mode(&[0, 0], &[]), None);
        assert_eq!(tip_count_mode(&[], &[]), None);
        // An unusable frame does not vote.
        assert_eq!(
            tip_count_mode(&[30, 4, 30], &[false, true, false]),
            Some((4, vec![]))
        );
    }

    #[test]
    fn the_reference_is_the_middle_of_the_longest_run() {
        //            0  1  2  3  4  5  6  7  8
        let counts = [5, 5, 4, 5, 5, 5, 5, 5, 4];
        assert_eq!(reference_frame(&counts, 5), Some(5));
        assert_eq!(reference_frame(&counts, 4), Some(2));
        assert_eq!(reference_frame(&counts, 7), None);
        assert_eq!(reference_frame(&[3], 3), Some(0));
    }

    fn candidate(x: f64, observed: &str) -> Candidate {
        Candidate {
            canonical: Point3::new(x, 0.0, 0.0),
            chain: Vec::new(),
            observed: observed.chars().map(|c| c == '#').collect(),
        }
    }

    #[test]
    fn a_limb_lost_and_found_again_is_one_limb_and_flicker_is_culled() {
        let c = [
            candidate(0.0, "##########"),
            candidate(1.0, "#####....."),  // an arm that tucks ...
            candidate(1.1, "........##"),  // ... and comes back: joined
            candidate(1.05, "......#..."), // seen together with nobody: joined too
            candidate(5.0, "..#.#....."),  // flicker: culled
        ];
        let r = consolidate(&c, 0.5, 3, 0, 128);
        assert_eq!(r.kept, 2);
        assert_eq!(r.label, vec![Some(0), Some(1), Some(1), Some(1), None]);
        assert_eq!((r.joined, r.culled), (2, 1));
    }

    #[test]
    fn an_isolated_blip_is_dropped_but_a_flickering_limb_is_not() {
        let mut o: Vec<bool> = "######.........#.........####"
            .chars()
            .map(|c| c == '#')
            .collect();
        assert_eq!(drop_blips(&mut o, 5, 3), vec![15]);
        // The run of 4 at the end may be a limb coming into view: kept.
        let mut o: Vec<bool> = "#.#.#.#.#.#".chars().map(|c| c == '#').collect();
        assert!(drop_blips(&mut o, 5, 3).is_empty());
        // A single frame is a whole sequence, not a blip.
        assert!(drop_blips(&mut [true], 5, 3).is_empty());
    }

    #[test]
    fn a_stray_tip_that_took_a_limb_over_is_one_limb() {
        let c = [
            candidate(0.0, "##########...."),
            // A stray tip beside the limb at frame 8, whose track then
            // carries the limb on: one limb, the stray sighting given up.
            candidate(0.05, "........#.####"),
            candidate(3.0, "##############"),
        ];
        let r = consolidate(&c, 0.5, 3, 3, 128);
        assert_eq!(r.kept, 2);
        assert_eq!(r.label[0], r.label[1]);
        assert_eq!(r.dropped, vec![(1, 8)]);
        // Without the overlap allowance they stay two limbs.
        assert_eq!(consolidate(&c, 0.5, 3, 0, 128).kept, 3);
    }

    #[test]
    fn limbs_seen_together_are_never_joined() {
        let c = [candidate(0.0, "####"), candidate(0.01, "..##")];
        let r = consolidate(&c, 0.5, 2, 3, 128);
        assert_eq!(r.label, vec![Some(0), Some(1)]);
        // A single frame: every candidate is a run of one, and kept.
        let c = [candidate(0.0, "#"), candidate(3.0, "#")];
        assert_eq!(consolidate(&c, 0.5, 5, 3, 128).kept, 2);
        // The limb cap keeps the most observed.
        let c = [candidate(0.0, "##.."), candidate(3.0, "####")];
        assert_eq!(consolidate(&c, 0.5, 1, 0, 1).label, vec![None, Some(0)]);
    }
}
