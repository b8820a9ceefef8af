//! One camera and one planar board: the plane-to-image homography (DLT
//! with Hartley normalization, Hartley & Zisserman section 4.4), the board
//! pose it implies for known intrinsics (Zhang 2000, section 3.1) refined
//! by Gauss-Newton on the view's reprojection error (a planar solvePnP),
//! and the closed-form focal lengths from a camera's homographies (Zhang
//! 2000 section 3.1 with the principal point at the image centre and no
//! skew, as OpenCV's `calibrateCamera` initializes them).

use crate::calib::ba::{CAM_PARAMS, FIRST_INTRINSIC, huber, update_camera, view_point};
use crate::geometry::rigid::nearest_rotation;
use crate::geometry::{Camera, LensModel, Point2, Point3, RigidTransform};
use nalgebra::{Matrix3, Matrix6, SMatrix, SymmetricEigen, Vector2, Vector3, Vector6};

/// Gauss-Newton iterations of the per-view pose refinement.
const PNP_ITERATIONS: usize = 20;

/// The similarity that moves `points` to zero mean and RMS distance
/// `sqrt 2` (Hartley normalization), as a 3x3 homogeneous matrix.
fn normalizer(points: &[Vector2<f64>]) -> Option<Matrix3<f64>> {
    let n = points.len() as f64;
    let mean = points.iter().sum::<Vector2<f64>>() / n;
    let rms = (points
        .iter()
        .map(|p| (p - mean).norm_squared())
        .sum::<f64>()
        / n)
        .sqrt();
    if !(rms.is_finite() && rms > 1e-12) {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / rms;
    Some(Matrix3::new(
        s,
        0.0,
        -s * mean.x,
        0.0,
        s,
        -s * mean.y,
        0.0,
        0.0,
        1.0,
    ))
}

/// The homography `H` with `image ~ H [x, y, 1]^T` from board-plane points
/// `(x, y)` to image points (any 2D coordinates: pixels or normalized),
/// scaled to unit Frobenius norm. `None` with fewer than four points or a
/// degenerate (collinear) configuration.
pub(crate) fn homography(plane: &[Vector2<f64>], image: &[Vector2<f64>]) -> Option<Matrix3<f64>> {
    if plane.len() < 4 || plane.len() != image.len() {
        return None;
    }
    let (ta, tb) = (normalizer(plane)?, normalizer(image)?);
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    for (p, q) in plane.iter().zip(image) {
        let a = ta * Vector3::new(p.x, p.y, 1.0);
        let b = tb * Vector3::new(q.x, q.y, 1.0);
        let rows = [
            [0.0, 0.0, 0.0, -a.x, -a.y, -1.0, b.y * a.x, b.y * a.y, b.y],
            [a.x, a.y, 1.0, 0.0, 0.0, 0.0, -b.x * a.x, -b.x * a.y, -b.x],
        ];
        for r in rows {
            let r = SMatrix::<f64, 1, 9>::from_row_slice(&r);
            ata += r.transpose() * r;
        }
    }
    let eig = SymmetricEigen::new(ata);
    let mut order: Vec<usize> = (0..9).collect();
    order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
    // A second near-zero eigenvalue: the points do not fix the homography.
    if eig.eigenvalues[order[1]] <= 1e-12 * eig.eigenvalues[order[8]].max(1e-300) {
        return None;
    }
    let h = eig.eigenvectors.column(order[0]);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let h = tb.try_inverse()? * hn * ta;
    let norm = h.norm();
    (norm.is_finite() && norm > 0.0).then(|| h / norm)
}

/// The board's plane coordinates `(x, y)` of its object points.
pub(crate) fn plane_points(object: &[Point3]) -> Vec<Vector2<f64>> {
    object.iter().map(|p| Vector2::new(p.x, p.y)).collect()
}

/// The board-to-camera pose from a homography to normalized undistorted
/// coordinates (`H ~ [r1 r2 t]`), the board in front of the camera. `None`
/// when the homography is degenerate.
pub(crate) fn pose_from_homography(h: &Matrix3<f64>) -> Option<RigidTransform> {
    let (h1, h2, h3) = (h.column(0), h.column(1), h.column(2));
    let mut s = 0.5 * (h1.norm() + h2.norm());
    if !(s.is_finite() && s > 1e-15) {
        return None;
    }
    if h3.z < 0.0 {
        s = -s;
    }
    let (r1, r2) = (h1 / s, h2 / s);
    let r = Matrix3::from_columns(&[r1.into_owned(), r2.into_owned(), r1.cross(&r2)]);
    Some(RigidTransform::new(nearest_rotation(&r), h3 / s))
}

/// The board-to-camera pose of one view for camera `cam` (intrinsics and
/// lens used, its pose ignored): the homography's pose refined by
/// Gauss-Newton on the Huber-weighted pixel error; with the RMS pixel
/// error. `None` when the view is degenerate or the board ends behind the
/// camera.
pub(crate) fn board_pose(
    cam: &Camera,
    object: &[Point3],
    corners: &[Point2],
    huber_px: f64,
) -> Option<(RigidTransform, f64)> {
    let image: Vec<Vector2<f64>> = corners.iter().map(|p| cam.undistort_pixel(p)).collect();
    let h = homography(&plane_points(object), &image)?;
    let mut view = Camera {
        pose: pose_from_homography(&h)?,
        ..cam.clone()
    };
    let mut free = [false; CAM_PARAMS];
    free[..FIRST_INTRINSIC].fill(true);
    let cost = |c: &Camera| -> Option<f64> {
        object.iter().zip(corners).try_fold(0.0, |acc, (x, px)| {
            let pc = c.pose.apply(x);
            (pc.z > 0.0).then_some(())?;
            let r = c.project_camera_point(&pc)? - px;
            Some(acc + huber(r.norm_squared(), huber_px).0)
        })
    };
    let mut current = cost(&view)?;
    let mut lambda = 1e-6;
    for _ in 0..PNP_ITERATIONS {
        let mut jtj = Matrix6::<f64>::zeros();
        let mut jtr = Vector6::<f64>::zeros();
        for (x, px) in object.iter().zip(corners) {
            let v = view_point(&view, x, &free)?;
            let r = v.pixel - px;
            let (_, w) = huber(r.norm_squared(), huber_px);
            let j = v.jc.fixed_view::<2, 6>(0, 0).into_owned();
            jtj += j.transpose() * j * w;
            jtr += j.transpose() * r * w;
        }
        let mut improved = false;
        while lambda < 1e6 {
            let mut a = jtj;
            for k in 0..6 {
                a[(k, k)] *= 1.0 + lambda;
            }
            let Some(d) = a.cholesky().map(|c| c.solve(&-jtr)) else {
                lambda *= 10.0;
                continue;
            };
            let mut step = [0.0; CAM_PARAMS];
            step[..6].copy_from_slice(d.as_slice());
            let trial = update_camera(&view, &step);
            match cost(&trial) {
                Some(c) if c <= current => {
                    let gain = current - c;
                    view = trial;
                    current = c;
                    lambda = (lambda * 0.1).max(1e-12);
                    improved = gain > 1e-12 * current.max(1e-12);
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        if !improved {
            break;
        }
    }
    let sum: f64 = object
        .iter()
        .zip(corners)
        .map(|(x, px)| {
            view.project(x)
                .map_or(f64::INFINITY, |p| (p - px).norm_squared())
        })
        .sum();
    let rms = (sum / object.len() as f64).sqrt();
    rms.is_finite().then_some((view.pose, rms))
}

/// Focal lengths `(fx, fy)` from a camera's board homographies (board
/// plane to pixels, lens distortion ignored), the principal point taken at
/// `centre` and the skew at zero: Zhang's two constraints per view
/// (`h1^T B h2 = 0`, `h1^T B h1 = h2^T B h2` with `B = K^-T K^-1`) solved
/// for `1/fx^2, 1/fy^2` by least squares. `Err` names what is wrong: fewer
/// than three views, views all parallel, no positive focal length.
pub(crate) fn focal_from_homographies(
    homographies: &[Matrix3<f64>],
    centre: Vector2<f64>,
) -> Result<(f64, f64), String> {
    if homographies.len() < 3 {
        return Err(format!(
            "{} board views, at least 3 in different orientations are needed",
            homographies.len()
        ));
    }
    let shift = Matrix3::new(1.0, 0.0, -centre.x, 0.0, 1.0, -centre.y, 0.0, 0.0, 1.0);
    let mut ata = nalgebra::Matrix2::<f64>::zeros();
    let mut atb = Vector2::<f64>::zeros();
    for h in homographies {
        let h = shift * h;
        let h = h / h.norm();
        let (a, b) = (h.column(0), h.column(1));
        let rows = [
            (Vector2::new(a.x * b.x, a.y * b.y), -a.z * b.z),
            (
                Vector2::new(a.x * a.x - b.x * b.x, a.y * a.y - b.y * b.y),
                -(a.z * a.z - b.z * b.z),
            ),
        ];
        for (row, rhs) in rows {
            // Equal weight per equation whatever the view's scale.
            let w = 1.0 / row.norm().max(1e-300);
            ata += row * row.transpose() * (w * w);
            atb += row * (rhs * w * w);
        }
    }
    let eig = SymmetricEigen::new(ata);
    let (lo, hi) = (eig.eigenvalues.min(), eig.eigenvalues.max());
    if lo.is_nan() || lo <= 1e-10 * hi {
        return Err("the board views are (nearly) parallel to each other: \
                    tilt the board differently between views"
            .into());
    }
    let x = ata
        .cholesky()
        .map(|c| c.solve(&atb))
        .ok_or("the focal-length equations are singular")?;
    if !(x.x > 0.0 && x.y > 0.0 && x.iter().all(|v| v.is_finite())) {
        return Err(format!(
            "no positive focal length fits the board views (1/fx^2 = {:.3e}, 1/fy^2 = {:.3e})",
            x.x, x.y
        ));
    }
    Ok((1.0 / x.x.sqrt(), 1.0 / x.y.sqrt()))
}

/// A camera named `name` with `width x height` images, intrinsics from the
/// homographies of its board views (principal point at the image centre,
/// zero skew, no distortion), pose the identity.
pub(crate) fn initial_camera(
    name: &str,
    (width, height): (u32, u32),
    object: &[Point3],
    views: &[&[Point2]],
) -> Result<Camera, String> {
    let plane = plane_points(object);
    let homographies: Vec<Matrix3<f64>> = views
        .iter()
        .filter_map(|corners| {
            let image: Vec<Vector2<f64>> = corners.iter().map(|p| p.coords).collect();
            homography(&plane, &image)
        })
        .collect();
    let centre = Vector2::new(0.5 * (width as f64 - 1.0), 0.5 * (height as f64 - 1.0));
    let (fx, fy) = focal_from_homographies(&homographies, centre)?;
    let diag = (width as f64).hypot(height as f64);
    if !(fx > 0.05 * diag && fx < 100.0 * diag && fy > 0.05 * diag && fy < 100.0 * diag) {
        return Err(format!(
            "implausible focal lengths fx = {fx:.1} px, fy = {fy:.1} px for {width}x{height} images"
        ));
    }
    Ok(Camera {
        name: name.to_string(),
        width,
        height,
        matrix: Matrix3::new(fx, 0.0, centre.x, 0.0, fy, centre.y, 0.0, 0.0, 1.0),
        lens: LensModel::Pinhole {
            coefficients: [0.0; 5],
        },
        pose: RigidTransform::identity(),
    })
}
