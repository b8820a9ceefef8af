//! The sparse Levenberg-Marquardt bundle adjustment of the wand path
//! (Triggs et al. 2000, "Bundle Adjustment: A Modern Synthesis", section
//! 6.1; Hartley & Zisserman appendix A6.3): twelve parameters per camera
//! (rotation increment, translation, fx, fy, cx, cy, k1, k2; any subset
//! held fixed) and five per wand frame (the midpoint and a unit direction,
//! so the marker distance is the wand length exactly and fixes metric
//! scale). The normal equations are reduced to the cameras by the Schur
//! complement on the wand blocks, solved densely by Cholesky (a few hundred
//! unknowns), and the wand updates recovered by back-substitution. The loss
//! is Huber on each marker's Euclidean pixel error, by iteratively
//! reweighted least squares.
//!
//! Residuals are `projected - observed`, pixels; cost is
//! `1/2 sum rho(|r|^2)` over active marker observations.

use crate::geometry::basis::perpendicular_pair;
use crate::geometry::{Camera, LensModel, Point2, Point3, Vector3};
use nalgebra::{
    DMatrix, DVector, Matrix2, Matrix2x3, Matrix3, Rotation3, SMatrix, SVector, Vector2,
};
use rayon::prelude::*;

/// Parameters per camera: rotation increment (3), translation (3), fx, fy,
/// cx, cy, k1, k2.
pub(crate) const CAM_PARAMS: usize = 12;
/// Parameters per wand frame: midpoint (3), direction increment (2).
const WAND_PARAMS: usize = 5;
/// Index of the first intrinsic parameter in a camera block.
pub(crate) const FIRST_INTRINSIC: usize = 6;
/// Index of the first distortion parameter (k1) in a camera block.
pub(crate) const FIRST_DISTORTION: usize = 10;
/// Points closer than this to a camera's image plane (session units) count
/// as behind it.
const MIN_DEPTH: f64 = 1e-6;
/// Chunks the Schur complement is accumulated in (in parallel), then
/// summed in order.
const REDUCTION_CHUNKS: usize = 16;

type CamBlock = SMatrix<f64, CAM_PARAMS, CAM_PARAMS>;
type CrossBlock = SMatrix<f64, CAM_PARAMS, WAND_PARAMS>;
type WandBlock = SMatrix<f64, WAND_PARAMS, WAND_PARAMS>;
type CamVec = SVector<f64, CAM_PARAMS>;
type WandVec = SVector<f64, WAND_PARAMS>;

/// One wand position: the midpoint between the markers and the unit
/// direction from marker 1 to marker 0 (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct WandPose {
    /// Midpoint of the two marker centres, world, session units.
    pub midpoint: Point3,
    /// Unit vector from marker 1 towards marker 0.
    pub direction: Vector3,
}

impl WandPose {
    /// World position of marker `i` (0 or 1) for a wand of `length`.
    pub fn marker(&self, i: usize, length: f64) -> Point3 {
        let sign = if i == 0 { 0.5 } else { -0.5 };
        self.midpoint + self.direction * (sign * length)
    }

    /// The wand through two (triangulated) marker positions, `None` when
    /// they coincide.
    pub fn through(m0: &Point3, m1: &Point3) -> Option<Self> {
        let direction = (m0 - m1).try_normalize(1e-12)?;
        Some(Self {
            midpoint: nalgebra::center(m0, m1),
            direction,
        })
    }
}

/// One camera's detection of the wand in one frame, as the solver uses it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Observation {
    /// Index of the camera in the solve.
    pub camera: usize,
    /// The detected marker pixels, in detector order.
    pub pixels: [Point2; 2],
    /// False for a marker rejected as an outlier.
    pub active: [bool; 2],
    /// True when the detector's order is taken as swapped (slot 0 is the
    /// wand's marker 1).
    pub swapped: bool,
}

impl Observation {
    /// The wand marker seen in detection slot `slot`.
    pub fn marker_of_slot(&self, slot: usize) -> usize {
        slot ^ usize::from(self.swapped)
    }
}

/// The observations of one solved frame, sorted by camera.
pub(crate) type FrameObservations = Vec<Observation>;

/// Settings of one adjustment.
#[derive(Debug, Clone)]
pub(crate) struct Settings {
    /// Per camera, which of its [`CAM_PARAMS`] parameters are free.
    pub free: Vec<[bool; CAM_PARAMS]>,
    /// Huber threshold on a marker's pixel error, pixels.
    pub huber_px: f64,
    /// Iteration limit.
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this
    /// fraction.
    pub tolerance: f64,
    /// Re-decide each observation's marker order against the current
    /// estimate at every iteration.
    pub resolve_swaps: bool,
}

/// How an adjustment ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Outcome {
    /// Iterations (linearizations) performed.
    pub iterations: usize,
    /// True when the relative cost decrease fell below the tolerance (or
    /// no step could lower the cost any more), false at the iteration limit.
    pub converged: bool,
    /// Final cost `1/2 sum rho`.
    pub cost: f64,
}

/// Huber: `(rho(e^2), weight)` of a residual of squared norm `e2`.
fn huber(e2: f64, delta: f64) -> (f64, f64) {
    if e2 <= delta * delta {
        (e2, 1.0)
    } else {
        let e = e2.sqrt();
        (2.0 * delta * e - delta * delta, delta / e)
    }
}

/// Project a camera-frame point with the Jacobians with respect to the
/// point (2x3) and to the intrinsics fx, fy, cx, cy, k1, k2 (2x6). The lens
/// Jacobian comes from central differences of [`LensModel::distort`]
/// (shared with rendering, not re-derived here); the coefficient
/// derivatives are analytic for both lens models.
fn project_with_jacobians(
    cam: &Camera,
    pc: &Point3,
) -> Option<(Point2, Matrix2x3<f64>, SMatrix<f64, 2, 6>)> {
    if pc.z <= MIN_DEPTH {
        return None;
    }
    let iz = 1.0 / pc.z;
    let n = Vector2::new(pc.x * iz, pc.y * iz);
    let dn_dp = Matrix2x3::new(iz, 0.0, -n.x * iz, 0.0, iz, -n.y * iz);
    let d = cam.lens.distort(n);
    let h = 1e-7;
    let mut dd_dn = Matrix2::zeros();
    for k in 0..2 {
        let mut e = Vector2::zeros();
        e[k] = h;
        dd_dn.set_column(
            k,
            &((cam.lens.distort(n + e) - cam.lens.distort(n - e)) / (2.0 * h)),
        );
    }
    let kmat = Matrix2::new(cam.fx(), cam.skew(), 0.0, cam.fy());
    let pixel = Point2::new(
        cam.fx() * d.x + cam.skew() * d.y + cam.cx(),
        cam.fy() * d.y + cam.cy(),
    );
    let dp = kmat * dd_dn * dn_dp;
    let (dk1, dk2) = match cam.lens {
        LensModel::Pinhole { .. } => {
            let r2 = n.norm_squared();
            (n * r2, n * (r2 * r2))
        }
        LensModel::Fisheye { .. } => {
            let r = n.norm();
            if r < 1e-15 {
                (Vector2::zeros(), Vector2::zeros())
            } else {
                let t = r.atan();
                let t3 = t * t * t;
                (n * (t3 / r), n * (t3 * t * t / r))
            }
        }
    };
    let mut di = SMatrix::<f64, 2, 6>::zeros();
    di[(0, 0)] = d.x;
    di[(1, 1)] = d.y;
    di[(0, 2)] = 1.0;
    di[(1, 3)] = 1.0;
    di.set_column(4, &(kmat * dk1));
    di.set_column(5, &(kmat * dk2));
    Some((pixel, dp, di))
}

/// The pixel error of detection slot `slot` of `obs` against the wand
/// `wand` seen by `cam`; `None` when the marker is behind the camera.
pub(crate) fn slot_residual(
    cam: &Camera,
    wand: &WandPose,
    length: f64,
    obs: &Observation,
    slot: usize,
) -> Option<Vector2<f64>> {
    let x = wand.marker(obs.marker_of_slot(slot), length);
    let pc = cam.pose.apply(&x);
    if pc.z <= MIN_DEPTH {
        return None;
    }
    Some(cam.project_camera_point(&pc)? - obs.pixels[slot])
}

/// Robust cost of one frame; infinite when an active marker is behind a
/// camera.
fn frame_cost(
    cams: &[Camera],
    wand: &WandPose,
    obs: &[Observation],
    length: f64,
    huber_px: f64,
) -> f64 {
    let mut cost = 0.0;
    for o in obs {
        for slot in 0..2 {
            if !o.active[slot] {
                continue;
            }
            match slot_residual(&cams[o.camera], wand, length, o, slot) {
                Some(r) => cost += 0.5 * huber(r.norm_squared(), huber_px).0,
                None => return f64::INFINITY,
            }
        }
    }
    cost
}

/// Total robust cost.
pub(crate) fn total_cost(
    frames: &[FrameObservations],
    cams: &[Camera],
    wands: &[WandPose],
    length: f64,
    huber_px: f64,
) -> f64 {
    // Collected in order, summed sequentially: the same sum whatever the
    // thread count (the solve is deterministic).
    let costs: Vec<f64> = frames
        .par_iter()
        .zip(wands)
        .map(|(obs, wand)| frame_cost(cams, wand, obs, length, huber_px))
        .collect();
    costs.iter().sum()
}

/// For every observation, keep the marker order (as detected or swapped)
/// with the lower robust error against the current estimate. Returns how
/// many observations are now taken as swapped.
pub(crate) fn resolve_swaps(
    frames: &mut [FrameObservations],
    cams: &[Camera],
    wands: &[WandPose],
    length: f64,
    huber_px: f64,
) -> usize {
    frames
        .par_iter_mut()
        .zip(wands)
        .map(|(obs, wand)| {
            let mut swapped = 0;
            for o in obs.iter_mut() {
                let mut cost = [0.0f64; 2];
                for (k, c) in cost.iter_mut().enumerate() {
                    let trial = Observation {
                        swapped: k == 1,
                        ..o.clone()
                    };
                    for slot in 0..2 {
                        *c += match slot_residual(&cams[o.camera], wand, length, &trial, slot) {
                            Some(r) => huber(r.norm_squared(), huber_px).0,
                            None => f64::INFINITY,
                        };
                    }
                }
                o.swapped = cost[1] < cost[0];
                swapped += usize::from(o.swapped);
            }
            swapped
        })
        .sum()
}

/// The linearized normal-equation blocks of one frame.
struct FrameBlocks {
    /// Camera index of each observation.
    cams: Vec<usize>,
    /// `J_c^T W J_c` per observation.
    u: Vec<CamBlock>,
    /// `J_c^T W J_w` per observation.
    w: Vec<CrossBlock>,
    /// `J_c^T W r` per observation.
    gc: Vec<CamVec>,
    /// `J_w^T W J_w` summed over the frame.
    v: WandBlock,
    /// `J_w^T W r` summed over the frame.
    gw: WandVec,
}

fn skew(v: &Vector3) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

fn linearize_frame(
    cams: &[Camera],
    wand: &WandPose,
    obs: &[Observation],
    length: f64,
    settings: &Settings,
) -> FrameBlocks {
    let (e1, e2) = perpendicular_pair(&wand.direction);
    let mut blocks = FrameBlocks {
        cams: Vec::with_capacity(obs.len()),
        u: Vec::with_capacity(obs.len()),
        w: Vec::with_capacity(obs.len()),
        gc: Vec::with_capacity(obs.len()),
        v: WandBlock::zeros(),
        gw: WandVec::zeros(),
    };
    for o in obs {
        let cam = &cams[o.camera];
        let free = &settings.free[o.camera];
        let (mut u, mut w, mut gc) = (CamBlock::zeros(), CrossBlock::zeros(), CamVec::zeros());
        for slot in 0..2 {
            if !o.active[slot] {
                continue;
            }
            let marker = o.marker_of_slot(slot);
            let sign = if marker == 0 {
                0.5 * length
            } else {
                -0.5 * length
            };
            let x = wand.midpoint + wand.direction * sign;
            let v = cam.pose.rotation * x.coords;
            let pc = Point3::from(v + cam.pose.translation);
            let Some((pixel, dp, di)) = project_with_jacobians(cam, &pc) else {
                continue;
            };
            let r = pixel - o.pixels[slot];
            let (_, weight) = huber(r.norm_squared(), settings.huber_px);
            let mut jc = SMatrix::<f64, 2, CAM_PARAMS>::zeros();
            jc.fixed_view_mut::<2, 3>(0, 0).copy_from(&(dp * -skew(&v)));
            jc.fixed_view_mut::<2, 3>(0, 3).copy_from(&dp);
            jc.fixed_view_mut::<2, 6>(0, FIRST_INTRINSIC).copy_from(&di);
            for (k, &f) in free.iter().enumerate() {
                if !f {
                    jc.column_mut(k).fill(0.0);
                }
            }
            let dpr = dp * cam.pose.rotation.matrix();
            let mut jw = SMatrix::<f64, 2, WAND_PARAMS>::zeros();
            jw.fixed_view_mut::<2, 3>(0, 0).copy_from(&dpr);
            jw.set_column(3, &(dpr * (e1.cross(&wand.direction) * sign)));
            jw.set_column(4, &(dpr * (e2.cross(&wand.direction) * sign)));
            let jct = jc.transpose() * weight;
            u += jct * jc;
            w += jct * jw;
            gc += jct * r;
            let jwt = jw.transpose() * weight;
            blocks.v += jwt * jw;
            blocks.gw += jwt * r;
        }
        blocks.cams.push(o.camera);
        blocks.u.push(u);
        blocks.w.push(w);
        blocks.gc.push(gc);
    }
    blocks
}

/// Damped wand block inverse: `(V + lambda diag V + eps I)^-1`.
fn damped_inverse(v: &WandBlock, lambda: f64) -> Option<WandBlock> {
    let mut d = *v;
    for k in 0..WAND_PARAMS {
        d[(k, k)] += lambda * v[(k, k)] + 1e-12;
    }
    d.cholesky().map(|c| c.inverse())
}

/// Solve the damped normal equations for the camera and wand updates.
fn solve_step(
    blocks: &[FrameBlocks],
    n_cams: usize,
    free: &[[bool; CAM_PARAMS]],
    lambda: f64,
) -> Option<(DVector<f64>, Vec<WandVec>)> {
    let dim = n_cams * CAM_PARAMS;
    let zero = || (DMatrix::<f64>::zeros(dim, dim), DVector::<f64>::zeros(dim));
    // Fixed chunks reduced in order keep the sums deterministic.
    let chunk = blocks.len().div_ceil(REDUCTION_CHUNKS).max(1);
    let partial: Vec<(DMatrix<f64>, DVector<f64>)> = blocks
        .par_chunks(chunk)
        .map(|chunk| {
            chunk.iter().fold(zero(), |(mut s, mut b), fb| {
                let Some(vinv) = damped_inverse(&fb.v, lambda) else {
                    return (s, b);
                };
                let ys: Vec<CrossBlock> = fb.w.iter().map(|w| w * vinv).collect();
                for (i, y) in ys.iter().enumerate() {
                    let ci = fb.cams[i] * CAM_PARAMS;
                    let mut diag = s.fixed_view_mut::<CAM_PARAMS, CAM_PARAMS>(ci, ci);
                    diag += fb.u[i];
                    let mut bi = b.fixed_rows_mut::<CAM_PARAMS>(ci);
                    bi += y * fb.gw - fb.gc[i];
                    for (&cj, w) in fb.cams[i..].iter().zip(&fb.w[i..]) {
                        let cj = cj * CAM_PARAMS;
                        let mut block = s.fixed_view_mut::<CAM_PARAMS, CAM_PARAMS>(ci, cj);
                        block -= y * w.transpose();
                    }
                }
                (s, b)
            })
        })
        .collect();
    let (mut s, mut b) = partial
        .into_iter()
        .reduce(|(s1, b1), (s2, b2)| (s1 + s2, b1 + b2))
        .unwrap_or_else(zero);
    // Marquardt damping on the cameras' own curvature, summed over frames.
    let mut udiag = DVector::<f64>::zeros(dim);
    for fb in blocks {
        for (i, &c) in fb.cams.iter().enumerate() {
            for k in 0..CAM_PARAMS {
                udiag[c * CAM_PARAMS + k] += fb.u[i][(k, k)];
            }
        }
    }
    s.fill_lower_triangle_with_upper_triangle();
    for (c, flags) in free.iter().enumerate().take(n_cams) {
        for (k, &is_free) in flags.iter().enumerate() {
            let i = c * CAM_PARAMS + k;
            if is_free && udiag[i] > 0.0 {
                s[(i, i)] += lambda * udiag[i] + 1e-12;
            } else {
                s.row_mut(i).fill(0.0);
                s.column_mut(i).fill(0.0);
                s[(i, i)] = 1.0;
                b[i] = 0.0;
            }
        }
    }
    let dc = s.cholesky()?.solve(&b);
    if !dc.iter().all(|x| x.is_finite()) {
        return None;
    }
    let dw: Option<Vec<WandVec>> = blocks
        .par_iter()
        .map(|fb| {
            let vinv = damped_inverse(&fb.v, lambda)?;
            let mut rhs = -fb.gw;
            for (i, &c) in fb.cams.iter().enumerate() {
                rhs -= fb.w[i].transpose() * dc.fixed_rows::<CAM_PARAMS>(c * CAM_PARAMS);
            }
            Some(vinv * rhs)
        })
        .collect();
    Some((dc, dw?))
}

/// Apply a camera update (in [`CAM_PARAMS`] order) to a camera.
fn update_camera(cam: &Camera, d: &[f64]) -> Camera {
    let mut out = cam.clone();
    let dr = Rotation3::new(Vector3::new(d[0], d[1], d[2]));
    out.pose.rotation = dr * cam.pose.rotation;
    out.pose.translation += Vector3::new(d[3], d[4], d[5]);
    out.matrix[(0, 0)] += d[6];
    out.matrix[(1, 1)] += d[7];
    out.matrix[(0, 2)] += d[8];
    out.matrix[(1, 2)] += d[9];
    match &mut out.lens {
        LensModel::Pinhole { coefficients } => {
            coefficients[0] += d[10];
            coefficients[1] += d[11];
        }
        LensModel::Fisheye { coefficients } => {
            coefficients[0] += d[10];
            coefficients[1] += d[11];
        }
    }
    out
}

/// Apply a wand update (midpoint, direction increment) to a wand.
fn update_wand(wand: &WandPose, d: &WandVec) -> WandPose {
    let (e1, e2) = perpendicular_pair(&wand.direction);
    let turn = Rotation3::new(e1 * d[3] + e2 * d[4]);
    WandPose {
        midpoint: wand.midpoint + Vector3::new(d[0], d[1], d[2]),
        direction: (turn * wand.direction).normalize(),
    }
}

/// Run Levenberg-Marquardt from the given cameras and wands, updating them
/// in place. Marker orders are re-decided per iteration when
/// `settings.resolve_swaps`. Fails only when the starting point has an
/// active marker behind a camera or values turn non-finite.
pub(crate) fn adjust(
    frames: &mut [FrameObservations],
    cams: &mut Vec<Camera>,
    wands: &mut Vec<WandPose>,
    length: f64,
    settings: &Settings,
) -> Result<Outcome, String> {
    let huber_px = settings.huber_px;
    if settings.resolve_swaps {
        resolve_swaps(frames, cams, wands, length, huber_px);
    }
    let mut cost = total_cost(frames, cams, wands, length, huber_px);
    if !cost.is_finite() {
        return Err("the starting point puts wand markers behind a camera that saw them".into());
    }
    let mut lambda = 1e-4;
    let mut iterations = 0;
    let mut converged = false;
    while iterations < settings.max_iterations {
        iterations += 1;
        let blocks: Vec<FrameBlocks> = frames
            .par_iter()
            .zip(wands.par_iter())
            .map(|(obs, wand)| linearize_frame(cams, wand, obs, length, settings))
            .collect();
        let mut accepted = None;
        while lambda < 1e12 {
            if let Some((dc, dw)) = solve_step(&blocks, cams.len(), &settings.free, lambda) {
                let new_cams: Vec<Camera> = cams
                    .iter()
                    .enumerate()
                    .map(|(c, cam)| {
                        update_camera(cam, &dc.as_slice()[c * CAM_PARAMS..(c + 1) * CAM_PARAMS])
                    })
                    .collect();
                let new_wands: Vec<WandPose> = wands
                    .iter()
                    .zip(&dw)
                    .map(|(w, d)| update_wand(w, d))
                    .collect();
                let new_cost = total_cost(frames, &new_cams, &new_wands, length, huber_px);
                if new_cost < cost {
                    accepted = Some((new_cams, new_wands, new_cost));
                    lambda = (lambda / 3.0).max(1e-12);
                    break;
                }
            }
            lambda *= 4.0;
        }
        let Some((new_cams, new_wands, new_cost)) = accepted else {
            converged = true;
            break;
        };
        let decrease = (cost - new_cost) / cost.max(1e-300);
        *cams = new_cams;
        *wands = new_wands;
        cost = new_cost;
        if settings.resolve_swaps {
            resolve_swaps(frames, cams, wands, length, huber_px);
            cost = total_cost(frames, cams, wands, length, huber_px);
        }
        if !cost.is_finite() {
            return Err("the cost became non-finite".into());
        }
        if decrease < settings.tolerance {
            converged = true;
            break;
        }
    }
    Ok(Outcome {
        iterations,
        converged,
        cost,
    })
}
