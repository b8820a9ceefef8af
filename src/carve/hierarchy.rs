//! Hierarchical (octree) silhouette carving (thesis 4.2, after Szeliski
//! 1993's octree visual hulls). The frame's block is split into top cells
//! aligned to the lattice ([`TOP_CELL`] voxels, in parallel with rayon);
//! each cell's conservative footprint ([`Footprint::of_box`]) is tested
//! against each camera's summed-area table:
//!
//! - inside the image and all background: the camera rejects the whole
//!   cell;
//! - all foreground (or outside the image): the camera accepts it;
//! - otherwise the camera stays undecided.
//!
//! A cell is carved as soon as enough cameras reject it (`tolerate + 1`,
//! and at least 2 so the consistency tally stays exact), filled or
//! tallied as a whole when no camera is undecided, and otherwise split in
//! eight; children only re-test the parent's undecided cameras. Cells of
//! [`LEAF_CELL`] voxels test their voxel centres through the lattice's
//! lookup tables. The result equals the per-voxel carving exactly.

use super::footprint::{CornerView, Footprint};
use super::lattice::{CORNER_STEP, IndexRange, LUT_BLOCK, Lattice, MAX_CELL_STEPS};
use super::sat::SummedArea;
use super::stage::{Tally, Usable};
use crate::geometry::Camera;
use rayon::prelude::*;

/// Edge of a top cell, voxels (a power of two).
pub const TOP_CELL: usize = 32;
/// Edge of a leaf cell, voxels: the lattice's corner step, so every
/// cell's corners are lattice points projected once per session, and a
/// leaf lies inside one lookup-table block.
pub const LEAF_CELL: usize = CORNER_STEP;
const _: () =
    assert!(TOP_CELL == CORNER_STEP * MAX_CELL_STEPS && LUT_BLOCK.is_multiple_of(LEAF_CELL));

/// What one camera says about a whole cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Verdict {
    Reject,
    Accept,
    Undecided,
}

/// Camera `u`'s verdict on a cell whose corners it sees as `views`, with
/// the foreground rule of pixel margin `margin` (`footprint::PixelHit`).
fn classify(
    u: &Usable<'_>,
    sat: &SummedArea,
    views: &[Option<CornerView>; 8],
    margin: f64,
) -> Verdict {
    let footprint = Footprint::of_views(u.camera, u.bound, views);
    let (Some(near), Some(reach)) = (footprint.nearest(), footprint.reach(margin)) else {
        return Verdict::Undecided;
    };
    let (w, h) = (u.camera.width as i64, u.camera.height as i64);
    let (cx0, cy0) = (near.x0.max(0), near.y0.max(0));
    let (cx1, cy1) = (near.x1.min(w - 1), near.y1.min(h - 1));
    // Every point unseen (outside the image): no vote.
    if cx0 > cx1 || cy0 > cy1 {
        return Verdict::Accept;
    }
    // Reject: every point seen (its nearest pixel in the image) and no
    // pixel the rule may consult is foreground.
    if sat.count(reach.x0, reach.y0, reach.x1, reach.y1) == 0 {
        return if near.inside(u.camera.width, u.camera.height) {
            Verdict::Reject
        } else {
            Verdict::Undecided
        };
    }
    // Accept: every point unseen or its nearest pixel foreground.
    let fg = sat.count(cx0, cy0, cx1, cy1);
    if fg == ((cx1 - cx0 + 1) * (cy1 - cy0 + 1)) as u64 {
        Verdict::Accept
    } else {
        Verdict::Undecided
    }
}

struct Ctx<'a> {
    lattice: &'a Lattice,
    cameras: &'a [Camera],
    usable: &'a [Usable<'a>],
    sats: &'a [SummedArea],
    tolerate: usize,
    /// Rejections after which a cell or voxel is settled.
    stop: usize,
}

/// One top cell's output: its range and occupancy (x fastest).
struct Local {
    range: IndexRange,
    data: Vec<u8>,
}

impl Local {
    fn fill(&mut self, r: &IndexRange) {
        let [nx, ny, _] = self.range.dims();
        for k in r.lo[2]..r.hi[2] {
            for j in r.lo[1]..r.hi[1] {
                let row = ((k - self.range.lo[2]) * ny + (j - self.range.lo[1])) * nx;
                self.data[row + r.lo[0] - self.range.lo[0]..row + r.hi[0] - self.range.lo[0]]
                    .fill(1);
            }
        }
    }
}

fn intersect(a: &IndexRange, b: &IndexRange) -> IndexRange {
    IndexRange {
        lo: [0, 1, 2].map(|i| a.lo[i].max(b.lo[i])),
        hi: [0, 1, 2].map(|i| a.hi[i].min(b.hi[i]).max(a.lo[i].max(b.lo[i]))),
    }
}

/// Carve the aligned cube at `lo` of edge `size` (clipped to the top cell).
/// `rejects` and `undecided` are positions in `ctx.usable`.
fn visit(
    ctx: &Ctx<'_>,
    lo: [usize; 3],
    size: usize,
    rejects: &[usize],
    undecided: &[usize],
    out: &mut Local,
    tally: &mut Tally,
) {
    let cube = IndexRange {
        lo,
        hi: lo.map(|v| v + size),
    };
    let range = intersect(&cube, &out.range);
    if range.is_empty() {
        return;
    }
    // The whole aligned cube's corners (lattice points); its verdicts hold
    // for the clipped range inside it.
    let corners: [&[Option<CornerView>]; 8] = std::array::from_fn(|n| {
        let b = [0, 1, 2].map(|a| (lo[a] + if n >> a & 1 == 1 { size } else { 0 }) / CORNER_STEP);
        ctx.lattice.cell_corner(ctx.cameras, b)
    });
    let mut rej: Vec<usize> = rejects.to_vec();
    let mut und = Vec::with_capacity(undecided.len());
    for &c in undecided {
        let index = ctx.usable[c].index;
        let views = corners.map(|v| v[index]);
        match classify(&ctx.usable[c], &ctx.sats[c], &views, ctx.lattice.margin()) {
            Verdict::Reject => {
                rej.push(c);
                if rej.len() >= ctx.stop {
                    return;
                }
            }
            Verdict::Accept => {}
            Verdict::Undecided => und.push(c),
        }
    }
    if und.is_empty() {
        if rej.len() <= ctx.tolerate {
            out.fill(&range);
        }
        let first = rej.first().map_or(0, |&c| ctx.usable[c].index);
        tally.add(range.len() as u64, rej.len(), first);
    } else if size <= LEAF_CELL {
        leaf(ctx, &range, &rej, &und, out, tally);
    } else {
        let half = size / 2;
        for child in 0..8 {
            let clo = [0, 1, 2].map(|a| lo[a] + if child >> a & 1 == 1 { half } else { 0 });
            visit(ctx, clo, half, &rej, &und, out, tally);
        }
    }
}

/// Test every voxel centre of `range` (inside one lookup-table block)
/// against the `undecided` cameras.
fn leaf(
    ctx: &Ctx<'_>,
    range: &IndexRange,
    rejects: &[usize],
    undecided: &[usize],
    out: &mut Local,
    tally: &mut Tally,
) {
    let block = range.lo.map(|v| v / LUT_BLOCK);
    let table = ctx.lattice.table(ctx.cameras, block);
    let ncams = ctx.cameras.len();
    let [nx, ny, _] = out.range.dims();
    let first0 = rejects.first().map(|&c| ctx.usable[c].index);
    for k in range.lo[2]..range.hi[2] {
        for j in range.lo[1]..range.hi[1] {
            for i in range.lo[0]..range.hi[0] {
                let local = ((k - block[2] * LUT_BLOCK) * LUT_BLOCK + (j - block[1] * LUT_BLOCK))
                    * LUT_BLOCK
                    + (i - block[0] * LUT_BLOCK);
                let entries = &table[local * ncams..][..ncams];
                let mut rejections = rejects.len();
                let mut first = first0;
                for &c in undecided {
                    let u = &ctx.usable[c];
                    if entries[u.index].rejects(&u.silhouette.data, u.silhouette.width) {
                        rejections += 1;
                        first.get_or_insert(u.index);
                        if rejections >= ctx.stop {
                            break;
                        }
                    }
                }
                if rejections <= ctx.tolerate {
                    let at = ((k - out.range.lo[2]) * ny + (j - out.range.lo[1])) * nx
                        + (i - out.range.lo[0]);
                    out.data[at] = 1;
                }
                tally.add(1, rejections, first.unwrap_or(0));
            }
        }
    }
}

/// Carve `range` of `lattice` hierarchically: 1 where at most `tolerate`
/// usable cameras see the voxel centre on background (x fastest).
pub(crate) fn carve(
    lattice: &Lattice,
    cameras: &[Camera],
    usable: &[Usable<'_>],
    sats: &[SummedArea],
    range: &IndexRange,
    tolerate: usize,
    tally: &mut Tally,
) -> Vec<u8> {
    let ctx = Ctx {
        lattice,
        cameras,
        usable,
        sats,
        tolerate,
        stop: (tolerate + 1).max(2),
    };
    let first = range.lo.map(|v| v / TOP_CELL);
    let last = range.hi.map(|v| v.div_ceil(TOP_CELL));
    let tops: Vec<[usize; 3]> = (first[2]..last[2])
        .flat_map(|k| {
            (first[1]..last[1]).flat_map(move |j| (first[0]..last[0]).map(move |i| [i, j, k]))
        })
        .collect();
    let all: Vec<usize> = (0..usable.len()).collect();
    let cells: Vec<(Local, Tally)> = tops
        .par_iter()
        .map(|t| {
            let lo = t.map(|v| v * TOP_CELL);
            let cell = intersect(
                &IndexRange {
                    lo,
                    hi: lo.map(|v| v + TOP_CELL),
                },
                range,
            );
            let mut local = Local {
                range: cell,
                data: vec![0; cell.len()],
            };
            let mut t = Tally::new(cameras.len());
            if !cell.is_empty() {
                visit(&ctx, lo, TOP_CELL, &[], &all, &mut local, &mut t);
            }
            (local, t)
        })
        .collect();
    let [nx, ny, nz] = range.dims();
    let mut data = vec![0u8; nx * ny * nz];
    for (local, t) in &cells {
        tally.merge(t);
        let r = &local.range;
        let [lx, ly, _] = r.dims();
        if lx == 0 {
            continue;
        }
        for k in r.lo[2]..r.hi[2] {
            for j in r.lo[1]..r.hi[1] {
                let src = ((k - r.lo[2]) * ly + (j - r.lo[1])) * lx;
                let dst =
                    ((k - range.lo[2]) * ny + (j - range.lo[1])) * nx + (r.lo[0] - range.lo[0]);
                data[dst..dst + lx].copy_from_slice(&local.data[src..src + lx]);
            }
        }
    }
    data
}
