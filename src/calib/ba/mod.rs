//! The sparse Levenberg-Marquardt bundle adjustment shared by the wand and
//! the checkerboard paths (Triggs et al. 2000, "Bundle Adjustment: A Modern
//! Synthesis", section 6.1; Hartley & Zisserman appendix A6.3): twelve
//! parameters per camera (rotation increment, translation, fx, fy, cx, cy,
//! k1, k2; any subset held fixed) and `P` per frame of the target (a
//! [`Structure`]: five for a wand, six for a rigid board pose). The normal
//! equations are reduced to the cameras by the Schur complement on the
//! frame blocks, solved densely by Cholesky (a few hundred unknowns), and
//! the frame updates recovered by back-substitution. The loss is Huber on
//! each point's Euclidean pixel error, by iteratively reweighted least
//! squares.
//!
//! Residuals are `projected - observed`, pixels; cost is
//! `1/2 sum rho(|r|^2)` over active point observations. The wand's
//! structure is [`wand`].

mod wand;

pub(crate) use wand::{Middle, Observation, Settings, WandPose, adjust, slot_residual};

use crate::geometry::{Camera, LensModel, Point2, Point3, Vector3};
use nalgebra::{
    DMatrix, DVector, Matrix2, Matrix2x3, Matrix3, Rotation3, SMatrix, SVector, Vector2,
};
use rayon::prelude::*;

/// Parameters per camera: rotation increment (3), translation (3), fx, fy,
/// cx, cy, k1, k2.
pub(crate) const CAM_PARAMS: usize = 12;
/// Index of the first intrinsic parameter in a camera block.
pub(crate) const FIRST_INTRINSIC: usize = 6;
/// Index of the first distortion parameter (k1) in a camera block.
pub(crate) const FIRST_DISTORTION: usize = 10;
/// Points closer than this to a camera's image plane (session units) count
/// as behind it.
pub(crate) const MIN_DEPTH: f64 = 1e-6;
/// Chunks the Schur complement is accumulated in (in parallel), then
/// summed in order.
const REDUCTION_CHUNKS: usize = 16;

type CamBlock = SMatrix<f64, CAM_PARAMS, CAM_PARAMS>;
type CamVec = SVector<f64, CAM_PARAMS>;
/// The Jacobian of one pixel with respect to one camera block.
pub(crate) type CamJacobian = SMatrix<f64, 2, CAM_PARAMS>;

/// Huber: `(rho(e^2), weight)` of a residual of squared norm `e2`.
pub(crate) fn huber(e2: f64, delta: f64) -> (f64, f64) {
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

/// The cross-product matrix `[v]x`.
pub(crate) fn skew(v: &Vector3) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// One world point seen by one camera, linearized: the projected pixel,
/// its Jacobian with respect to the camera block (columns of parameters
/// not `free` zeroed) and with respect to the world point.
pub(crate) struct PointView {
    /// The projected pixel.
    pub pixel: Point2,
    /// `d pixel / d camera block`, 2 x [`CAM_PARAMS`].
    pub jc: CamJacobian,
    /// `d pixel / d world point`, 2 x 3.
    pub jx: Matrix2x3<f64>,
}

/// Project world point `x` through `cam` with its Jacobians; `None` when
/// the point is behind the camera. The rotation increment is applied on
/// the left (`R <- exp([d]x) R`, as [`update_camera`] does).
pub(crate) fn view_point(cam: &Camera, x: &Point3, free: &[bool; CAM_PARAMS]) -> Option<PointView> {
    let v = cam.pose.rotation * x.coords;
    let pc = Point3::from(v + cam.pose.translation);
    let (pixel, dp, di) = project_with_jacobians(cam, &pc)?;
    let mut jc = CamJacobian::zeros();
    jc.fixed_view_mut::<2, 3>(0, 0).copy_from(&(dp * -skew(&v)));
    jc.fixed_view_mut::<2, 3>(0, 3).copy_from(&dp);
    jc.fixed_view_mut::<2, 6>(0, FIRST_INTRINSIC).copy_from(&di);
    for (k, &f) in free.iter().enumerate() {
        if !f {
            jc.column_mut(k).fill(0.0);
        }
    }
    Some(PointView {
        pixel,
        jc,
        jx: dp * cam.pose.rotation.matrix(),
    })
}

/// The linearized normal-equation blocks of one frame of the target with
/// `P` parameters: one entry per camera that saw it.
pub(crate) struct FrameBlocks<const P: usize> {
    /// Camera index of each entry.
    cams: Vec<usize>,
    /// `J_c^T W J_c` per entry.
    u: Vec<CamBlock>,
    /// `J_c^T W J_f` per entry.
    w: Vec<SMatrix<f64, CAM_PARAMS, P>>,
    /// `J_c^T W r` per entry.
    gc: Vec<CamVec>,
    /// `J_f^T W J_f` summed over the frame.
    v: SMatrix<f64, P, P>,
    /// `J_f^T W r` summed over the frame.
    gf: SVector<f64, P>,
}

impl<const P: usize> FrameBlocks<P> {
    /// Empty blocks with room for `cameras` entries.
    pub fn with_capacity(cameras: usize) -> Self {
        Self {
            cams: Vec::with_capacity(cameras),
            u: Vec::with_capacity(cameras),
            w: Vec::with_capacity(cameras),
            gc: Vec::with_capacity(cameras),
            v: SMatrix::zeros(),
            gf: SVector::zeros(),
        }
    }

    /// Start the entry of camera `camera` (each camera once per frame).
    pub fn begin_camera(&mut self, camera: usize) {
        self.cams.push(camera);
        self.u.push(CamBlock::zeros());
        self.w.push(SMatrix::zeros());
        self.gc.push(CamVec::zeros());
    }

    /// Add one pixel residual `r` of the current camera with Jacobians `jc`
    /// (camera) and `jf` (frame) and IRLS weight `weight`.
    pub fn add(
        &mut self,
        jc: &CamJacobian,
        jf: &SMatrix<f64, 2, P>,
        r: &Vector2<f64>,
        weight: f64,
    ) {
        let i = self.cams.len() - 1;
        let jct = jc.transpose() * weight;
        self.u[i] += jct * jc;
        self.w[i] += jct * jf;
        self.gc[i] += jct * r;
        let jft = jf.transpose() * weight;
        self.v += jft * jf;
        self.gf += jft * r;
    }
}

/// A target seen over frames, whose per-frame parameters the adjustment
/// refines together with the cameras: `P` parameters per frame.
pub(crate) trait Structure<const P: usize>: Sync {
    /// One frame's parameters (a wand position, a board pose).
    type Param: Clone + Send + Sync;
    /// Robust cost `1/2 sum rho` of frame `k`; infinite when an active
    /// point is behind a camera that saw it.
    fn frame_cost(&self, k: usize, cams: &[Camera], param: &Self::Param, huber_px: f64) -> f64;
    /// The normal-equation blocks of frame `k` at the current estimate.
    fn linearize(
        &self,
        k: usize,
        cams: &[Camera],
        param: &Self::Param,
        free: &[[bool; CAM_PARAMS]],
        huber_px: f64,
    ) -> FrameBlocks<P>;
    /// Apply an update to one frame's parameters.
    fn update(param: &Self::Param, d: &SVector<f64, P>) -> Self::Param;
    /// Re-decide discrete choices (e.g. marker order) against the current
    /// estimate; returns true when anything changed. Default: nothing.
    fn refresh(&mut self, _cams: &[Camera], _params: &[Self::Param], _huber_px: f64) -> bool {
        false
    }
}

/// Settings of one Levenberg-Marquardt run.
#[derive(Debug, Clone)]
pub(crate) struct LmSettings {
    /// Per camera, which of its [`CAM_PARAMS`] parameters are free.
    pub free: Vec<[bool; CAM_PARAMS]>,
    /// Square pixels: where fx and fy are both free, they move together
    /// as one focal length (the cameras must start with fx = fy).
    pub square_pixels: bool,
    /// Huber threshold on a point's pixel error, pixels.
    pub huber_px: f64,
    /// Iteration limit.
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this
    /// fraction.
    pub tolerance: f64,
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

/// Total robust cost over every frame, summed in order (the same sum
/// whatever the thread count: the solve is deterministic).
pub(crate) fn total_cost<const P: usize, S: Structure<P>>(
    s: &S,
    cams: &[Camera],
    params: &[S::Param],
    huber_px: f64,
) -> f64 {
    let costs: Vec<f64> = params
        .par_iter()
        .enumerate()
        .map(|(k, p)| s.frame_cost(k, cams, p, huber_px))
        .collect();
    costs.iter().sum()
}

/// Damped frame block inverse: `(V + lambda diag V + eps I)^-1`.
fn damped_inverse<const P: usize>(
    v: &SMatrix<f64, P, P>,
    lambda: f64,
) -> Option<SMatrix<f64, P, P>> {
    let mut d = *v;
    for k in 0..P {
        d[(k, k)] += lambda * v[(k, k)] + 1e-12;
    }
    d.cholesky().map(|c| c.inverse())
}

/// Solve the damped normal equations for the camera and frame updates.
/// With `square_pixels`, a camera whose fx and fy are both free gets one
/// focal update: the reduced system is restricted to `d_fy = d_fx`
/// (`S' = T^T S T`), solved, and `d_fy` set to `d_fx`.
fn solve_step<const P: usize>(
    blocks: &[FrameBlocks<P>],
    n_cams: usize,
    free: &[[bool; CAM_PARAMS]],
    square_pixels: bool,
    lambda: f64,
) -> Option<(DVector<f64>, Vec<SVector<f64, P>>)> {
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
                let ys: Vec<SMatrix<f64, CAM_PARAMS, P>> = fb.w.iter().map(|w| w * vinv).collect();
                for (i, y) in ys.iter().enumerate() {
                    let ci = fb.cams[i] * CAM_PARAMS;
                    let mut diag = s.fixed_view_mut::<CAM_PARAMS, CAM_PARAMS>(ci, ci);
                    diag += fb.u[i];
                    let mut bi = b.fixed_rows_mut::<CAM_PARAMS>(ci);
                    bi += y * fb.gf - fb.gc[i];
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
    let (fx, fy) = (FIRST_INTRINSIC, FIRST_INTRINSIC + 1);
    let tied: Vec<bool> = free
        .iter()
        .take(n_cams)
        .map(|f| square_pixels && f[fx] && f[fy])
        .collect();
    for (c, _) in tied.iter().enumerate().filter(|(_, t)| **t) {
        let (i, j) = (c * CAM_PARAMS + fx, c * CAM_PARAMS + fy);
        let row = s.row(j).clone_owned();
        let mut ri = s.row_mut(i);
        ri += row;
        let col = s.column(j).clone_owned();
        let mut ci = s.column_mut(i);
        ci += col;
        b[i] += b[j];
        udiag[i] += udiag[j];
    }
    for (c, flags) in free.iter().enumerate().take(n_cams) {
        let mut flags = *flags;
        if tied[c] {
            flags[fy] = false;
        }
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
    let mut dc = s.cholesky()?.solve(&b);
    for (c, _) in tied.iter().enumerate().filter(|(_, t)| **t) {
        dc[c * CAM_PARAMS + fy] = dc[c * CAM_PARAMS + fx];
    }
    if !dc.iter().all(|x| x.is_finite()) {
        return None;
    }
    let df: Option<Vec<SVector<f64, P>>> = blocks
        .par_iter()
        .map(|fb| {
            let vinv = damped_inverse(&fb.v, lambda)?;
            let mut rhs = -fb.gf;
            for (i, &c) in fb.cams.iter().enumerate() {
                rhs -= fb.w[i].transpose() * dc.fixed_rows::<CAM_PARAMS>(c * CAM_PARAMS);
            }
            Some(vinv * rhs)
        })
        .collect();
    Some((dc, df?))
}

/// Apply a camera update (in [`CAM_PARAMS`] order) to a camera.
pub(crate) fn update_camera(cam: &Camera, d: &[f64]) -> Camera {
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

/// Run Levenberg-Marquardt from the given cameras and frame parameters,
/// updating them in place; [`Structure::refresh`] runs before the first
/// and after every accepted step. Fails only when the starting point has an
/// active point behind a camera or values turn non-finite.
pub(crate) fn levenberg_marquardt<const P: usize, S: Structure<P>>(
    structure: &mut S,
    cams: &mut Vec<Camera>,
    params: &mut Vec<S::Param>,
    settings: &LmSettings,
) -> Result<Outcome, String> {
    let huber_px = settings.huber_px;
    structure.refresh(cams, params, huber_px);
    let mut cost = total_cost(structure, cams, params, huber_px);
    if !cost.is_finite() {
        return Err("the starting point puts observed points behind a camera that saw them".into());
    }
    let mut lambda = 1e-4;
    let mut iterations = 0;
    let mut converged = false;
    while iterations < settings.max_iterations {
        iterations += 1;
        let s = &*structure;
        let blocks: Vec<FrameBlocks<P>> = params
            .par_iter()
            .enumerate()
            .map(|(k, p)| s.linearize(k, cams, p, &settings.free, huber_px))
            .collect();
        let mut accepted = None;
        while lambda < 1e12 {
            if let Some((dc, df)) = solve_step(
                &blocks,
                cams.len(),
                &settings.free,
                settings.square_pixels,
                lambda,
            ) {
                let new_cams: Vec<Camera> = cams
                    .iter()
                    .enumerate()
                    .map(|(c, cam)| {
                        update_camera(cam, &dc.as_slice()[c * CAM_PARAMS..(c + 1) * CAM_PARAMS])
                    })
                    .collect();
                let new_params: Vec<S::Param> = params
                    .iter()
                    .zip(&df)
                    .map(|(p, d)| S::update(p, d))
                    .collect();
                let new_cost = total_cost(structure, &new_cams, &new_params, huber_px);
                if new_cost < cost {
                    accepted = Some((new_cams, new_params, new_cost));
                    lambda = (lambda / 3.0).max(1e-12);
                    break;
                }
            }
            lambda *= 4.0;
        }
        let Some((new_cams, new_params, new_cost)) = accepted else {
            converged = true;
            break;
        };
        let decrease = (cost - new_cost) / cost.max(1e-300);
        *cams = new_cams;
        *params = new_params;
        cost = new_cost;
        if structure.refresh(cams, params, huber_px) {
            cost = total_cost(structure, cams, params, huber_px);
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
