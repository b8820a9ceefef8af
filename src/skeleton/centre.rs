//! Re-centring junctions with the distance field (issue 4, "re-centring
//! tip and junction nodes with the distance field").
//!
//! A level set through a junction is no cross-section of any limb, so the
//! band centroid a junction starts from lies off every axis. The junction
//! is moved to the centre of the largest ball inscribed in the surface near
//! it (a point of the medial axis where the limbs' axes meet): gradient
//! ascent of the distance to the nearest mesh vertex, with a soft minimum
//! so the step follows the medial ridge. The ascent starts inside the body
//! (a band where two limbs part has its centroid between them, outside)
//! and climbs no farther than its start's depth, so the two junctions of
//! a long thick body (a quadruped's shoulders and hips) do not slide to
//! one widest ball. The limb nodes inside that ball
//! are dropped (their rings cross the junction, not a limb), and junctions
//! whose balls contain each other's centres become one node (a metanode).

use super::levels::Dsu;
use super::merge::Merged;
use crate::geometry::{Point3, PointGrid, Vector3};
use rayon::prelude::*;

/// Gradient-ascent steps of [`inscribed_centre`].
const STEPS: usize = 24;

/// The cells of the grid the distance field is sampled through
/// ([`vertex_grid`]), in mean edge lengths (8: a query near a limb's axis
/// visits a few hundred cells, empty inside the limb).
const GRID_EDGES: f64 = 8.0;

/// The mesh's vertices indexed for the nearest-vertex queries of
/// [`refine_junctions`] (`mean_edge`: the mesh's mean edge length).
pub(crate) fn vertex_grid(vertices: &[Point3], mean_edge: f64) -> PointGrid<'_> {
    PointGrid::new(vertices, GRID_EDGES * mean_edge)
}

/// The centre and radius of the largest inscribed ball found by gradient
/// ascent from `start`, moving at most `travel` (or the start's own
/// distance to the surface, if larger) and never outside the surface
/// (behind the outward `normals` of the nearest vertex), the distance
/// field sampled at the vertices of `grid` (world frame, session units).
/// `softness` (session units, about an edge length) blends the nearest
/// vertices into the ascent direction.
pub(crate) fn inscribed_centre(
    grid: &PointGrid,
    normals: &[Vector3],
    start: Point3,
    travel: f64,
    softness: f64,
) -> (Point3, f64) {
    let vertices = grid.points();
    let r0 = grid
        .nearest(&start)
        .map_or(f64::INFINITY, |(_, d2)| d2.sqrt());
    if !r0.is_finite() || r0 <= 0.0 {
        return (start, r0.max(0.0));
    }
    // Moves stay within `travel` (at least r0) of the start, so only
    // vertices within r0 + 2 travel can be nearest to a point of the search:
    // the search sees the vertices within `reach` of the start.
    let travel = travel.max(r0);
    let reach = (r0 + 2.0 * travel + 2.0 * softness).powi(2);
    let in_reach = |i: u32| (vertices[i as usize] - start).norm_squared() <= reach;
    // Distance to the nearest vertex in reach (the lowest index of equals),
    // and whether `q` is behind that vertex's outward normal (inside the
    // surface).
    let nearest = |q: &Point3| {
        let (i, d2) = grid.nearest(q).unwrap_or((0, f64::INFINITY));
        let (i, d2) = if in_reach(i as u32) {
            (i, d2)
        } else {
            // (Only where rounding defeats the bound above.)
            (0..vertices.len() as u32)
                .filter(|&k| in_reach(k))
                .map(|k| (k as usize, (vertices[k as usize] - q).norm_squared()))
                .fold((0, f64::INFINITY), |b, c| if c.1 < b.1 { c } else { b })
        };
        let inside = d2.is_finite() && (q - vertices[i]).dot(&normals[i]) <= 0.0;
        (d2.sqrt(), inside)
    };
    let mut local = Vec::new();
    grid.within(&start, reach, &mut local);
    let ascent = Ascent {
        vertices,
        local: &local,
        tau: softness.max(1e-12),
        plane: None,
        weight: |x: f64| (-x).exp(),
        stop: 1e-3,
    };
    ascent.run(start, r0, travel, nearest)
}

/// A gradient ascent of the distance to a surface sampled at vertices
/// (the junctions' inscribed balls, the limb nodes' cross-sections): each
/// step moves away from the vertices `local` nearest the current point,
/// weighted by `weight((d - r) / tau)` for those within `3 tau` of the
/// nearest distance `r` (a soft minimum, so the step follows the medial
/// ridge), held to the plane normal to `plane` when given; a step that
/// does not increase the distance or leaves the surface is halved, and the
/// ascent stops once it is below `stop` times the allowed travel.
struct Ascent<'a, W: Fn(f64) -> f64> {
    vertices: &'a [Point3],
    local: &'a [u32],
    tau: f64,
    plane: Option<&'a Vector3>,
    weight: W,
    stop: f64,
}

impl<W: Fn(f64) -> f64> Ascent<'_, W> {
    /// From `start` at distance `r0`, at most `travel` away from it;
    /// `nearest(q)` is the distance from `q` to the surface and whether `q`
    /// is inside. Returns the end point and its distance.
    fn run(
        &self,
        start: Point3,
        r0: f64,
        travel: f64,
        nearest: impl Fn(&Point3) -> (f64, bool),
    ) -> (Point3, f64) {
        let tau = self.tau;
        let mut p = start;
        let mut r = r0;
        let mut step = 0.3 * travel;
        for _ in 0..STEPS {
            let mut dir = Vector3::zeros();
            for &i in self.local {
                let v = &self.vertices[i as usize];
                let d = (p - v).norm();
                if d < r + 3.0 * tau && d > 0.0 {
                    dir += (p - v) / d * (self.weight)((d - r) / tau);
                }
            }
            if let Some(n) = self.plane {
                dir -= n * n.dot(&dir);
            }
            let Some(dir) = dir.try_normalize(1e-12) else {
                break;
            };
            let q = p + dir * step;
            if (q - start).norm() > travel {
                step *= 0.5;
                continue;
            }
            let (rq, inside) = nearest(&q);
            if rq > r && inside {
                p = q;
                r = rq;
            } else {
                step *= 0.5;
            }
            if step < self.stop * travel {
                break;
            }
        }
        (p, r)
    }
}

/// Depth of `p` inside the surface sampled at the vertices of `grid`: the
/// distance to the nearest vertex, negative when `p` is in front of that
/// vertex's outward normal (outside).
fn depth(grid: &PointGrid, normals: &[Vector3], p: &Point3) -> f64 {
    let Some((k, d2)) = grid.nearest(p) else {
        return 0.0;
    };
    let d = d2.sqrt();
    if (p - grid.points()[k]).dot(&normals[k]) <= 0.0 {
        d
    } else {
        -d
    }
}

/// Where each junction's ascent starts, with that point's depth: the
/// junction itself, or the deepest of its non-tip neighbours where that is
/// more than twice as deep. A junction made from the band where two limbs
/// part (a crotch, the notch between two arms) has its vertex centroid
/// between the limbs, outside the surface or just inside it, where an
/// ascent cannot reach the axis; the ring on the body side of the split is
/// inside, on the axis.
fn start_points(
    skel: &Merged,
    adj: &[Vec<u32>],
    is_tip: &[bool],
    junctions: &[usize],
    grid: &PointGrid,
    normals: &[Vector3],
) -> Vec<(Point3, f64)> {
    junctions
        .par_iter()
        .map(|&j| {
            let own = (skel.nodes[j], depth(grid, normals, &skel.nodes[j]));
            adj[j]
                .iter()
                .filter(|&&u| !is_tip[u as usize])
                .map(|&u| {
                    let p = skel.nodes[u as usize];
                    (p, depth(grid, normals, &p))
                })
                .fold(own, |best, c| {
                    if c.1 > best.1 && own.1 < 0.5 * c.1 {
                        c
                    } else {
                        best
                    }
                })
        })
        .collect()
}

/// A limb's nodes are searched for a fold back into its junction's ball
/// out to this many ball radii from the junction
/// ([`refine_junctions`]).
const FOLD: f64 = 2.0;

/// The neighbour of a two-neighbour node (`adj`, its neighbours) that is
/// not `prev`: one step on along a limb.
fn onward(adj: &[u32], prev: u32) -> u32 {
    if adj[0] == prev { adj[1] } else { adj[0] }
}

/// Re-centre every junction (node of three neighbours or more) of
/// `skel` on its inscribed ball, drop the limb nodes inside the ball
/// (`ball` scales its radius) and those before a limb folds back into it,
/// and merge junctions joined by a limb no
/// longer than `metanode` times the sum of their ball radii. Tips are
/// never dropped.
pub(crate) fn refine_junctions(
    skel: Merged,
    grid: &PointGrid,
    normals: &[Vector3],
    softness: f64,
    ball: f64,
    metanode: f64,
) -> Merged {
    let n = skel.nodes.len();
    let mut adj = vec![Vec::new(); n];
    for &[a, b] in &skel.edges {
        adj[a as usize].push(b);
        adj[b as usize].push(a);
    }
    let is_tip: Vec<bool> = {
        let mut t = vec![false; n];
        for &x in &skel.tips {
            t[x as usize] = true;
        }
        t
    };
    let junctions: Vec<usize> = (0..n)
        .filter(|&v| adj[v].len() >= 3 && !is_tip[v])
        .collect();
    let mut nodes = skel.nodes.clone();
    let mut info = skel.info.clone();
    let mut radius = vec![0.0; n];
    let starts = start_points(&skel, &adj, &is_tip, &junctions, grid, normals);
    // The ascent climbs the medial ridge at most the start's own depth:
    // far enough to reach the centre of the cross-section the split lies
    // in, not so far that two junctions of one thick body (a quadruped's
    // shoulders and hips) slide to the same widest ball. (Each junction on
    // its own, in parallel, collected in order.)
    let balls: Vec<(Point3, f64)> = starts
        .par_iter()
        .map(|&(start, depth)| inscribed_centre(grid, normals, start, depth, softness))
        .collect();
    for (&j, &(c, r)) in junctions.iter().zip(&balls) {
        nodes[j] = c;
        radius[j] = r;
        info[j].radius = r;
    }
    // Drop limb nodes inside a junction's ball, walking out along each
    // limb (through nodes another ball already dropped), and any node
    // before the last one inside: a limb whose first nodes lie just
    // outside the re-centred ball and then fold back through it (the level
    // sets of a torso continue to the crotch, where the legs part, below
    // the hip junction's ball) starts where it leaves the ball for good.
    let mut removed = vec![false; n];
    let mut chain = Vec::new();
    for &j in &junctions {
        for &first in &adj[j] {
            let (mut prev, mut v) = (j as u32, first);
            chain.clear();
            let mut last_inside = None;
            loop {
                let vi = v as usize;
                let dist = (nodes[vi] - nodes[j]).norm();
                if adj[vi].len() != 2 || is_tip[vi] || dist >= FOLD * ball * radius[j] {
                    break;
                }
                if dist < ball * radius[j] || removed[vi] {
                    last_inside = Some(chain.len());
                }
                chain.push(v);
                (prev, v) = (v, onward(&adj[vi], prev));
            }
            if let Some(m) = last_inside {
                for &x in &chain[..=m] {
                    removed[x as usize] = true;
                }
            }
        }
    }
    // Each run of dropped nodes (all of two neighbours) becomes one edge
    // between the kept nodes at its ends.
    let mut edges: Vec<[u32; 2]> = Vec::new();
    for &[a, b] in &skel.edges {
        if !removed[a as usize] && !removed[b as usize] {
            edges.push([a, b]);
        }
    }
    let mut seen = vec![false; n];
    for v in 0..n {
        if !removed[v] || seen[v] {
            continue;
        }
        let mut ends = [u32::MAX; 2];
        for (side, end) in ends.iter_mut().enumerate() {
            let (mut prev, mut cur) = (v as u32, adj[v][side]);
            seen[v] = true;
            while removed[cur as usize] {
                seen[cur as usize] = true;
                (prev, cur) = (cur, onward(&adj[cur as usize], prev));
            }
            *end = cur;
        }
        edges.push(ends);
    }
    // Junctions joined by a limb whose re-centred ends lie within the
    // larger of their ball radii (the larger ball holds the other's centre)
    // are one metanode, at the centre of the larger ball; the nodes of that
    // limb go.
    let mut adj2 = vec![Vec::new(); n];
    for &[a, b] in &edges {
        adj2[a as usize].push(b);
        adj2[b as usize].push(a);
    }
    let mut dsu = Dsu::new(n);
    let mut gone = vec![false; n];
    for &j in &junctions {
        for &first in &adj2[j] {
            let (mut prev, mut v) = (j as u32, first);
            let mut run = Vec::new();
            let mut length = (nodes[first as usize] - nodes[j]).norm();
            while adj2[v as usize].len() == 2 && !is_tip[v as usize] {
                run.push(v);
                let vi = v as usize;
                let next = onward(&adj2[vi], prev);
                length += (nodes[next as usize] - nodes[vi]).norm();
                prev = v;
                v = next;
            }
            let k = v as usize;
            let apart = (nodes[k] - nodes[j]).norm().min(length);
            if k != j && radius[k] > 0.0 && apart <= metanode * radius[j].max(radius[k]) {
                dsu.union(j as u32, k as u32);
                for x in run {
                    gone[x as usize] = true;
                }
            }
        }
    }
    for (g, r) in gone.iter().zip(removed.iter_mut()) {
        *r |= *g;
    }
    edges.retain(|e| !gone[e[0] as usize] && !gone[e[1] as usize]);
    let mut rep_best = vec![u32::MAX; n];
    for &j in &junctions {
        let root = dsu.find(j as u32) as usize;
        let cur = rep_best[root];
        if cur == u32::MAX || radius[j] > radius[cur as usize] {
            rep_best[root] = j as u32;
        }
    }
    let mut out = Merged::default();
    let mut new_id = vec![u32::MAX; n];
    for v in 0..n {
        if removed[v] {
            continue;
        }
        let root = dsu.find(v as u32) as usize;
        if root != v {
            continue;
        }
        new_id[v] = out.nodes.len() as u32;
        let src = if rep_best[root] != u32::MAX {
            rep_best[root] as usize
        } else {
            v
        };
        out.nodes.push(nodes[src]);
        out.info.push(info[src].clone());
    }
    let id = |v: u32, dsu: &mut Dsu| new_id[dsu.find(v) as usize];
    for &[a, b] in &edges {
        let (x, y) = (id(a, &mut dsu), id(b, &mut dsu));
        if x != y && x != u32::MAX && y != u32::MAX {
            out.edges.push([x.min(y), x.max(y)]);
        }
    }
    out.edges.sort_unstable();
    out.edges.dedup();
    out.tips = skel.tips.iter().map(|&t| id(t, &mut dsu)).collect();
    out
}

/// Limb nodes move at most this fraction of their ring's radius onto the
/// medial axis ([`centre_limb_nodes`]): enough to undo the pull of a bulge
/// or a skewed ring, not so much that a node by a junction slides into the
/// body.
pub(crate) const MEDIAL_SHIFT: f64 = 0.5;

/// A limb node whose depth is within this fraction of its ring radius is
/// taken as centred already ([`centre_limb_nodes`]).
const CENTRED: f64 = 0.05;

/// Move every limb node (two neighbours, not a tip) of `skel` to the
/// centre of the largest ball inscribed in the surface whose centre lies
/// in the node's cross-section: the plane through the node normal to the
/// chain there (from the node before to the node after), within
/// `shift` times the node's ring radius. A level-set ring's centroid
/// follows the surface: a bulge, or a ring skewed where the surface
/// bends, pulls it off the medial axis, which the inscribed ball does not
/// follow (the thesis' rings approximate cross-sections, section 3.2; the
/// medial axis is what they stand for, section 6.2). A node that is not
/// inside the surface stays where it is. Returns how many nodes moved.
pub(crate) fn centre_limb_nodes(
    skel: &mut Merged,
    grid: &PointGrid,
    normals: &[Vector3],
    softness: f64,
    shift: f64,
) -> usize {
    let n = skel.nodes.len();
    let mut adj = vec![Vec::new(); n];
    for &[a, b] in &skel.edges {
        adj[a as usize].push(b);
        adj[b as usize].push(a);
    }
    let mut is_tip = vec![false; n];
    for &t in &skel.tips {
        is_tip[t as usize] = true;
    }
    let nodes = &skel.nodes;
    let info = &skel.info;
    let moved: Vec<Option<Point3>> = (0..n)
        .into_par_iter()
        .map(|v| {
            if adj[v].len() != 2 || is_tip[v] {
                return None;
            }
            let r = info[v].radius;
            let axis = nodes[adj[v][1] as usize] - nodes[adj[v][0] as usize];
            let axis = axis.try_normalize(1e-12)?;
            let p = nodes[v];
            // A node as deep as its ring is wide is at the centre of a
            // round cross-section already (off it by `e`, the depth is
            // about `r - e`).
            let d = depth(grid, normals, &p);
            if !(r > 0.0) || d <= 0.0 || d >= (1.0 - CENTRED) * r {
                return None;
            }
            let c = cross_section_centre(grid, normals, p, &axis, shift * r, softness);
            (c != p).then_some(c)
        })
        .collect();
    let mut count = 0;
    for (v, c) in moved.into_iter().enumerate() {
        if let Some(c) = c {
            skel.nodes[v] = c;
            count += 1;
        }
    }
    count
}

/// The centre of the largest ball inscribed in the surface whose centre
/// lies in the plane through `start` normal to `axis` (unit), by gradient
/// ascent from `start` moving at most `travel` in that plane and never
/// outside the surface; `start` itself where it is not inside. Only the
/// vertices near the plane are seen (a slab a third of the start's depth
/// thick each side, the cross-section of a limb tapering by up to ~18
/// degrees), each step measuring all of them: a few hundred for a limb, so
/// one node costs about what one of its level sets did.
fn cross_section_centre(
    grid: &PointGrid,
    normals: &[Vector3],
    start: Point3,
    axis: &Vector3,
    travel: f64,
    softness: f64,
) -> Point3 {
    let vertices = grid.points();
    let Some((k0, d2)) = grid.nearest(&start) else {
        return start;
    };
    let r0 = d2.sqrt();
    if !(r0 > 0.0 && travel > 0.0) || (start - vertices[k0]).dot(&normals[k0]) > 0.0 {
        return start;
    }
    let reach = r0 + 2.0 * travel + 2.0 * softness;
    let slab = (r0 / 3.0).max(2.0 * softness);
    let mut local = Vec::new();
    grid.within_slab(&start, reach * reach, axis, slab, &mut local);
    if local.is_empty() {
        return start;
    }
    // Distance to the nearest seen vertex, and whether `q` is behind its
    // outward normal (inside).
    let nearest = |q: &Point3| {
        let (i, d2) = local
            .iter()
            .map(|&i| (i as usize, (vertices[i as usize] - q).norm_squared()))
            .fold((0, f64::INFINITY), |b, c| if c.1 < b.1 { c } else { b });
        (d2.sqrt(), (q - vertices[i]).dot(&normals[i]) <= 0.0)
    };
    let ascent = Ascent {
        vertices,
        local: &local,
        tau: softness.max(1e-12),
        plane: Some(axis),
        // A linear soft minimum: the exponential's cost for a look the
        // cross-section does not need.
        weight: |x: f64| 1.0 - x / 3.0,
        stop: 1e-2,
    };
    ascent.run(start, nearest(&start).0, travel, nearest).0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_inside_a_sphere_moves_to_its_centre() {
        let mut pts = Vec::new();
        for i in 0..40 {
            for j in 0..80 {
                let th = std::f64::consts::PI * (i as f64 + 0.5) / 40.0;
                let ph = std::f64::consts::TAU * j as f64 / 80.0;
                pts.push(Point3::new(
                    th.sin() * ph.cos(),
                    th.sin() * ph.sin(),
                    th.cos(),
                ));
            }
        }
        let normals: Vec<Vector3> = pts.iter().map(|p| p.coords).collect();
        let grid = PointGrid::new(&pts, 0.15);
        let (c, r) = inscribed_centre(&grid, &normals, Point3::new(0.3, -0.2, 0.25), 0.1, 0.05);
        assert!(c.coords.norm() < 0.08, "{c}");
        assert!(r > 0.92, "{r}");
    }
}
