//! A tip's protrusion beyond the body part it hangs from, in its own radii
//! (the limb test on the merged skeleton S_t).
//!
//! Persistence of the AGD (thesis 3.2) tells how far a maximum stands out
//! of the average geodesic distance, which grows along a long body as it
//! does along a limb: a rounded body end, a rump or a chest past the last
//! limb root has a persistence of the body's length, not of a limb's. The
//! shape tells them apart: a limb runs from its tip to the junction where
//! it meets the rest of the creature, and protrudes beyond that
//! junction's inscribed ball by several of its own radii; a body end, or a
//! bulge, reaches only a little past the ball of the junction nearest it.
//! This is the visibility rule of the synthetic truth (a tip counts when
//! its limb protrudes two of its own radii beyond the rest of the body)
//! measured on the skeleton: the path from the tip node (the end-cap
//! centre, about one cap radius inside the end) to its junction, plus that
//! cap radius, less the junction's ball radius, over the median ring radius
//! of the limb's nodes.

use super::merge::Merged;

/// The default limit of `tip_protrusion`, in the tip's own radii: the
/// truth's two radii less a margin for the carved surface (a limb's
/// measured protrusion rarely falls under 2; body ends and rumps reach
/// 0.35-1.45 on the zoo's development seeds 0-31, 6 frames each, while
/// 99% of true limb tips measure 2.9 or more).
pub(crate) const TIP_PROTRUSION: f64 = 1.5;

/// One tip's protrusion ([`protrusions`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Protrusion {
    /// Length along the skeleton from the tip node to its junction, plus
    /// the tip's cap radius, less the junction's ball radius (session
    /// units).
    pub beyond_ball: f64,
    /// Median ring radius of the limb's nodes (tip included, junction
    /// excluded), session units.
    pub radius: f64,
}

impl Protrusion {
    /// The protrusion in the limb's own radii.
    pub fn radii(&self) -> f64 {
        if self.radius > 0.0 {
            self.beyond_ball / self.radius
        } else {
            f64::INFINITY
        }
    }
}

/// Per tip of `m` (in tip order): its protrusion beyond the ball of the
/// first junction (node of three or more neighbours) on its way in, or
/// `None` where the way in reaches another tip first (a skeleton that is
/// one chain has no body to protrude from). Needs the junctions' ball radii
/// in `m.info` ([`super::centre::refine_junctions`]).
pub(crate) fn protrusions(m: &Merged) -> Vec<Option<Protrusion>> {
    let n = m.nodes.len();
    let mut adj = vec![Vec::new(); n];
    for &[a, b] in &m.edges {
        adj[a as usize].push(b as usize);
        adj[b as usize].push(a as usize);
    }
    m.tips
        .iter()
        .map(|&tip| {
            let tip = tip as usize;
            let (mut prev, mut v) = (usize::MAX, tip);
            let mut length = 0.0;
            let mut radii = vec![m.info[tip].radius];
            loop {
                let next = adj[v].iter().copied().find(|&u| u != prev)?;
                length += (m.nodes[next] - m.nodes[v]).norm();
                (prev, v) = (v, next);
                match adj[v].len() {
                    2 => radii.push(m.info[v].radius),
                    d if d >= 3 => break,
                    _ => return None,
                }
            }
            radii.sort_by(f64::total_cmp);
            let radius = radii[radii.len() / 2];
            Some(Protrusion {
                beyond_ball: length + m.info[tip].radius - m.info[v].radius,
                radius,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point3;
    use crate::skeleton::NodeInfo;

    fn info(radius: f64) -> NodeInfo {
        NodeInfo {
            cost: 0.0,
            frame: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            radius,
        }
    }

    /// A junction at the origin (ball radius 1) with a limb of radius 0.2
    /// along +x to a tip at `long`, and two body chains of radius 1 along
    /// -x and +y ending at `short`.
    fn star(long: f64, short: f64) -> Merged {
        let mut nodes = vec![Point3::origin()];
        let mut infos = vec![info(1.0)];
        let mut edges = Vec::new();
        let mut tips = Vec::new();
        for (dir, len, r) in [
            (Point3::new(1.0, 0.0, 0.0), long, 0.2),
            (Point3::new(-1.0, 0.0, 0.0), short, 1.0),
            (Point3::new(0.0, 1.0, 0.0), short, 1.0),
        ] {
            let mut prev = 0u32;
            for k in 1..=4 {
                nodes.push(Point3::from(dir.coords * (len * k as f64 / 4.0)));
                infos.push(info(r));
                edges.push([prev, nodes.len() as u32 - 1]);
                prev = nodes.len() as u32 - 1;
            }
            tips.push(prev);
        }
        Merged {
            nodes,
            info: infos,
            edges,
            tips,
        }
    }

    #[test]
    fn a_limb_protrudes_in_its_own_radii_and_a_body_end_does_not() {
        let p = protrusions(&star(2.0, 1.5));
        // The limb: 2 + 0.2 - 1 = 1.2 beyond the ball, 6 of its radii.
        let limb = p[0].expect("a junction");
        assert!((limb.beyond_ball - 1.2).abs() < 1e-12, "{limb:?}");
        assert!((limb.radii() - 6.0).abs() < 1e-9);
        // A body end 1.5 from the junction: 1.5 of its radii.
        let end = p[1].expect("a junction");
        assert!((end.radii() - 1.5).abs() < 1e-9, "{end:?}");
    }

    #[test]
    fn a_chain_has_no_protrusion() {
        let mut m = star(2.0, 1.5);
        // Drop the third arm: the junction becomes a chain node.
        m.nodes.truncate(9);
        m.info.truncate(9);
        m.edges.truncate(8);
        m.tips.truncate(2);
        assert_eq!(protrusions(&m), vec![None, None]);
    }
}
