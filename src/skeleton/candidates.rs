//! A tip candidate's tests (thesis 3.2: a tip is kept when its
//! protrusion is significant relative to the body size): its end-cap
//! radius against its AGD persistence, and, for a short protrusion, its
//! girth one cap radius past the cap; from the clustered AGD, its place on
//! the mesh first. A candidate that passes has its level-set tree built in
//! the same task.

use super::geodesic::Dijkstra;
use super::graph::MeshGraph;
use super::levels::{self, LevelParams, TipLevels};
use super::{Skeletonizer, coarse, tips};

impl Skeletonizer {
    /// With `agd_cell_edges > 0`: the AGD maxima of `graph`, most
    /// persistent first, and the largest geodesic distance seen (a lower
    /// bound of the geodesic diameter), the AGD computed on the clustered
    /// graph and each maximum placed on the mesh vertex of largest
    /// carried-back AGD near it (with `tip_apex` the candidate's test then
    /// moves it to its end cap's apex, [`Skeletonizer::apex_of`]). (With
    /// `agd_cell_edges = 0` the AGD is the mesh's own, in `process`.)
    pub(super) fn tip_candidates(&self, graph: &MeshGraph) -> (Vec<tips::TipCandidate>, f64) {
        let cfg = &self.config;
        let coarse = coarse::Coarse::build(graph, cfg.agd_cell_edges * graph.mean_edge);
        let fields = tips::base_fields(&coarse.graph, cfg.agd_samples);
        let (agd, diameter) = tips::mean_field(&fields, coarse.graph.len());
        let mut seen = std::collections::BTreeSet::new();
        let candidates = tips::persistent_maxima(&coarse.graph, &agd)
            .into_iter()
            .filter_map(|c| {
                let vertex = coarse.refine_maximum(graph, &fields, c.vertex);
                seen.insert(vertex)
                    .then_some(tips::TipCandidate { vertex, ..c })
            })
            .collect();
        (candidates, diameter)
    }

    /// The apex of the end cap around mesh vertex `vertex`: of the vertices
    /// inside the cap contour ([`levels::cap_centre`]), the one farthest
    /// along the limb's axis, the axis running from the centroid of a
    /// contour further down the limb ([`APEX_AXIS_FACTOR`] times the cap's
    /// distance) to the cap contour's centroid. A planar cut of a
    /// cylinder, tilted or not, is centred on its axis, so the axis (and the
    /// apex) do not depend on where in the cap `vertex` sits. `s` is the
    /// distance of the cap contour around `vertex` ([`Skeletonizer::cap_of`]).
    /// `None` when either contour is not found (no limb around `vertex`).
    fn apex_of(
        &self,
        graph: &MeshGraph,
        dj: &mut Dijkstra,
        vertex: u32,
        s: f64,
        diameter: f64,
    ) -> Option<u32> {
        let factor = self.config.cap_factor;
        let max_s = 0.5 * diameter;
        // One Dijkstra past the axial contour, `s` being the cap contour's
        // distance (where a limb has it: a body has none, and its search
        // must not grow to the whole mesh).
        if s <= 0.0 {
            return None;
        }
        let reach = 1.5 * APEX_AXIS_FACTOR * s + 2.0 * graph.max_edge;
        dj.run_bounded(graph, &[vertex], reach);
        let [cap, axial] =
            levels::cap_centres(graph, dj, [factor, APEX_AXIS_FACTOR * factor], reach, max_s);
        let ((c1, _, s1), (c2, _, _)) = (cap?, axial?);
        let axis = (c1 - c2).try_normalize(1e-12)?;
        let mut best = (f64::NEG_INFINITY, vertex);
        for &v in &dj.order {
            if dj.dist[v as usize] >= s1 {
                continue;
            }
            let h = (graph.pos[v as usize] - c1).dot(&axis);
            if h > best.0 || (h == best.0 && v < best.1) {
                best = (h, v);
            }
        }
        Some(best.1)
    }

    /// The end-cap radius around `vertex` and the geodesic distance of its
    /// cap contour ([`levels::cap_centre`]), from a Dijkstra bounded to the
    /// cap (doubled until the cap's equator is inside); `(0, 0)` when no
    /// contour meets the condition within the mesh. The search gives up
    /// once the cap is known to be wider than `CAP_BOUND` times
    /// `max_radius` (every contour up to `s` is below the condition, so
    /// the cap's radius exceeds about `s / (cap_factor pi / 2)`): it then
    /// returns that bound as the radius and `f64::INFINITY` as the
    /// distance (a wide body part, whose search would grow into the body).
    fn cap_of(
        &self,
        graph: &MeshGraph,
        dj: &mut Dijkstra,
        vertex: u32,
        diameter: f64,
        max_radius: f64,
    ) -> (f64, f64) {
        let per_radius = self.config.cap_factor * std::f64::consts::FRAC_PI_2;
        let give_up = CAP_BOUND * max_radius * per_radius;
        let max_s = (0.5 * diameter).min(give_up);
        let mut reach = 24.0 * graph.mean_edge + 2.0 * graph.max_edge;
        loop {
            let reach_now = reach.min(max_s + 2.0 * graph.max_edge);
            dj.run_bounded(graph, &[vertex], reach_now);
            if let Some((_, info, s)) =
                levels::cap_centre(graph, dj, self.config.cap_factor, reach_now, max_s)
            {
                return (info.radius, s);
            }
            if reach_now >= max_s + 2.0 * graph.max_edge {
                return if give_up < 0.5 * diameter {
                    (give_up / per_radius, f64::INFINITY)
                } else {
                    (0.0, 0.0)
                };
            }
            reach *= 2.0;
        }
    }

    /// A tip candidate's own tests and, when it passes them, its level-set
    /// tree: its end-cap radius (and, from the clustered AGD, its place on
    /// the mesh, then the cap again from there) and the girth one cap
    /// radius past its cap. Returns the candidate's vertex, cap radius,
    /// girth and tree.
    pub(super) fn test_candidate(
        &self,
        graph: &MeshGraph,
        dj: &mut Dijkstra,
        c: &tips::TipCandidate,
        diameter: f64,
        params: &LevelParams,
    ) -> Tested {
        let cfg = &self.config;
        let clustered = cfg.agd_cell_edges > 0.0;
        // Caps wider than the persistence allows are not searched for in
        // full: such a candidate is no limb.
        let max_radius = c.persistence / cfg.tip_radii;
        let (mut vertex, (mut cap, mut s_cap)) = (
            c.vertex,
            self.cap_of(graph, dj, c.vertex, diameter, max_radius),
        );
        // With `tip_apex`, the clustered maximum is moved to its cap's apex,
        // unless it is clearly no limb there already (a cap wider than twice
        // the cap test allows), which spares the search past a wide cap.
        if clustered
            && cfg.tip_apex
            && s_cap.is_finite()
            && cap <= 2.0 * max_radius
            && let Some(apex) = self.apex_of(graph, dj, vertex, s_cap, diameter)
        {
            vertex = apex;
            (cap, s_cap) = self.cap_of(graph, dj, vertex, diameter, max_radius);
        }
        // A short protrusion (persistence within BASE_TEST times the cap
        // test) is also measured one cap radius past its cap: a limb keeps
        // its girth there (or narrows, at a neck), while a bump on a wide
        // body part (a hump, a rump) has its small cap on a contour that
        // keeps growing into the body.
        let base = if s_cap.is_finite()
            && cap > 0.0
            && c.persistence >= cfg.tip_radii * cap
            && c.persistence < BASE_TEST * cfg.tip_radii * cap
        {
            let s = s_cap + cap;
            dj.run_bounded(graph, &[vertex], s + 2.0 * graph.max_edge);
            levels::contour_radius(graph, dj, s).unwrap_or(0.0)
        } else {
            0.0
        };
        let tree = self.passes(c.persistence, cap, base).then(|| {
            dj.run(graph, &[vertex]);
            levels::tip_levels(graph, dj, vertex, params)
        });
        (vertex, cap, base, tree)
    }

    /// A candidate's own tests: persistence against its cap radius, and the
    /// girth one cap radius past its cap.
    pub(super) fn passes(&self, persistence: f64, cap: f64, base: f64) -> bool {
        persistence >= self.config.tip_radii * cap && base <= BASE_GROWTH * cap
    }
}

/// A tip candidate tested ([`Skeletonizer::test_candidate`]): its vertex,
/// cap radius, girth past the cap, and level-set tree if it passed.
pub(super) type Tested = (u32, f64, f64, Option<TipLevels>);

/// The end-cap search of a tip candidate stops once the cap is known to be
/// this many times wider than the candidate's persistence allows
/// ([`Skeletonizer::cap_of`]; a margin over the contour-by-contour bound).
const CAP_BOUND: f64 = 2.0;

/// The axial contour of [`Skeletonizer::apex_of`] lies this many times
/// farther from the tip than the cap contour (about 1.6 limb radii past the
/// cap's equator, on the limb's cylinder).
const APEX_AXIS_FACTOR: f64 = 2.0;

/// Tip candidates whose persistence is below this many times the cap test
/// (`tip_radii` cap radii) are also measured one cap radius past the cap.
const BASE_TEST: f64 = 2.0;

/// ... and are no limb where the contour there is wider than this many cap
/// radii (a limb tapering to its tip grows by ~1.35 there: the starfish's
/// arms; a bump on the quadruped's rump or hump by 1.6 or more).
const BASE_GROWTH: f64 = 1.5;
