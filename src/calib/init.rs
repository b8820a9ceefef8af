//! Deterministic initialization of the wand bundle adjustment: relative
//! poses of camera pairs from the essential matrix of their shared marker
//! observations (normalized eight-point algorithm, Hartley 1997, on the
//! undistorted normalized coordinates of the prior intrinsics; the four
//! decompositions told apart by cheirality, Hartley & Zisserman 9.6.3),
//! metric scale from the triangulated wand length, chained along the
//! co-observation spanning tree; then every frame's wand triangulated from
//! all cameras.

use super::ba::WandPose;
use crate::geometry::triangulate::triangulate_linear;
use crate::geometry::{Camera, LensModel, Point2, RigidTransform, Vector3};
use crate::source::synthetic::render::noise::{Stream, stream_key};
use nalgebra::{Matrix3, Rotation3, SMatrix, SymmetricEigen, Vector2};

/// Eight-point samples with the detectors' marker labelling tried by
/// [`relative_pose`]'s RANSAC.
const RANSAC_SAMPLES: usize = 200;
/// Eight-point samples with a random labelling per labelling key tried
/// after those: a sample of four frames of four keys is labelled right
/// with probability 1/16, so about 60 of them are.
const AMBIGUOUS_SAMPLES: usize = 1000;

/// One shared observation of a camera pair: the same marker's undistorted
/// normalized coordinates in the first and the second camera.
pub(crate) type Correspondence = (Vector2<f64>, Vector2<f64>);

/// Hartley's normalizing similarity of a 2D point set (centroid to the
/// origin, mean distance sqrt 2), as a 3x3 homogeneous matrix.
fn normalizer(points: impl Iterator<Item = Vector2<f64>> + Clone) -> Matrix3<f64> {
    let n = points.clone().count().max(1) as f64;
    let c = points.clone().sum::<Vector2<f64>>() / n;
    let d = points.map(|p| (p - c).norm()).sum::<f64>() / n;
    let s = if d > 1e-15 {
        std::f64::consts::SQRT_2 / d
    } else {
        1.0
    };
    Matrix3::new(s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0)
}

fn homogeneous(p: &Vector2<f64>) -> nalgebra::Vector3<f64> {
    nalgebra::Vector3::new(p.x, p.y, 1.0)
}

/// The essential matrix `E` with `x2^T E x1 = 0` from at least eight
/// correspondences (normalized eight-point, then projected onto the
/// essential manifold, singular values (1, 1, 0)).
fn essential_eight_point(corr: &[Correspondence]) -> Option<Matrix3<f64>> {
    if corr.len() < 8 {
        return None;
    }
    let t1 = normalizer(corr.iter().map(|c| c.0));
    let t2 = normalizer(corr.iter().map(|c| c.1));
    let mut m = SMatrix::<f64, 9, 9>::zeros();
    for (a, b) in corr {
        let p = t1 * homogeneous(a);
        let q = t2 * homogeneous(b);
        let row = SMatrix::<f64, 9, 1>::from_column_slice(&[
            q.x * p.x,
            q.x * p.y,
            q.x,
            q.y * p.x,
            q.y * p.y,
            q.y,
            p.x,
            p.y,
            1.0,
        ]);
        m += row * row.transpose();
    }
    let eig = SymmetricEigen::new(m);
    let k = (0..9).min_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]))?;
    let f = eig.eigenvectors.column(k);
    let f = Matrix3::new(f[0], f[1], f[2], f[3], f[4], f[5], f[6], f[7], f[8]);
    let e = t2.transpose() * f * t1;
    let svd = e.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    // Singular values come sorted descending from nalgebra's SVD for 3x3;
    // be explicit anyway.
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
    let mut sigma = Matrix3::zeros();
    sigma[(idx[0], idx[0])] = 1.0;
    sigma[(idx[1], idx[1])] = 1.0;
    let e = u * sigma * v_t;
    e.iter().all(|x| x.is_finite()).then_some(e)
}

/// Sampson distance of a correspondence to the epipolar geometry `e`
/// (normalized units).
fn sampson(e: &Matrix3<f64>, c: &Correspondence) -> f64 {
    let (x1, x2) = (homogeneous(&c.0), homogeneous(&c.1));
    let ex1 = e * x1;
    let etx2 = e.transpose() * x2;
    let num = x2.dot(&ex1);
    let den = ex1.x * ex1.x + ex1.y * ex1.y + etx2.x * etx2.x + etx2.y * etx2.y;
    if den <= 0.0 {
        f64::INFINITY
    } else {
        (num * num / den).sqrt()
    }
}

/// A camera with identity intrinsics and no distortion at `pose`, so that
/// normalized coordinates are its pixels (for two-view triangulation).
fn normalized_camera(pose: RigidTransform) -> Camera {
    Camera {
        name: String::new(),
        width: 2,
        height: 2,
        matrix: Matrix3::identity(),
        lens: LensModel::ideal(),
        pose,
    }
}

/// The four (R, t) decompositions of an essential matrix.
fn decompositions(e: &Matrix3<f64>) -> Vec<RigidTransform> {
    let svd = e.svd(true, true);
    let (Some(mut u), Some(mut v_t)) = (svd.u, svd.v_t) else {
        return Vec::new();
    };
    // Column of the null singular value: the translation direction.
    let k = (0..3)
        .min_by(|&i, &j| svd.singular_values[i].total_cmp(&svd.singular_values[j]))
        .unwrap_or(2);
    if k != 2 {
        u.swap_columns(k, 2);
        v_t.swap_rows(k, 2);
    }
    if u.determinant() < 0.0 {
        u = -u;
    }
    if v_t.determinant() < 0.0 {
        v_t = -v_t;
    }
    let w = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let t: Vector3 = u.column(2).into_owned();
    let mut out = Vec::with_capacity(4);
    for r in [u * w * v_t, u * w.transpose() * v_t] {
        for sign in [1.0, -1.0] {
            // `r` is orthonormal by construction; nalgebra's iterative
            // `Rotation3::from_matrix` stalls at rotations near 180 degrees
            // from its identity guess (opposite cameras of a ring).
            out.push(RigidTransform::new(
                Rotation3::from_matrix_unchecked(r),
                t * sign,
            ));
        }
    }
    out
}

/// Number of correspondences triangulated in front of both cameras of
/// `identity` and `rel`.
fn cheirality(rel: &RigidTransform, corr: &[Correspondence]) -> usize {
    let a = normalized_camera(RigidTransform::identity());
    let b = normalized_camera(*rel);
    corr.iter()
        .filter(|(x1, x2)| {
            let views = [(&a, Point2::from(*x1)), (&b, Point2::from(*x2))];
            triangulate_linear(&views).is_some_and(|p| a.depth(&p) > 0.0 && b.depth(&p) > 0.0)
        })
        .count()
}

/// One frame shared by a camera pair: the two markers' correspondences in
/// the detectors' order (`markers[m]`: the first camera's marker `m` and
/// the second camera's marker `m`), and the frame's labelling key: frames
/// with the same key share one relative labelling (the same run of both
/// cameras' marker tracks, [`super::identity`]), frames with different
/// keys may differ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PairFrame {
    /// The correspondences as detected.
    pub markers: [Correspondence; 2],
    /// The labelling key.
    pub key: usize,
}

impl PairFrame {
    /// The frame's correspondences, with the second camera's markers
    /// swapped when `swapped`.
    pub fn labelled(&self, swapped: bool) -> [Correspondence; 2] {
        if swapped {
            [
                (self.markers[0].0, self.markers[1].1),
                (self.markers[1].0, self.markers[0].1),
            ]
        } else {
            self.markers
        }
    }
}

/// The relative pose `x_second = R x_first + t` with `|t| = 1` from the
/// shared frames of a camera pair, and per frame whether the second
/// camera's markers are taken as swapped.
///
/// Marker labels are not trusted (two equal markers, or a detector that
/// confuses them now and then): a deterministic RANSAC over eight-point
/// samples of four frames draws, for the first [`RANSAC_SAMPLES`] samples,
/// the detectors' labelling (the hint: marker size, or continuity within
/// a camera), then [`AMBIGUOUS_SAMPLES`] more with a random labelling per
/// labelling key. Each candidate essential matrix is scored with every
/// frame in its better labelling (the most markers within `threshold`,
/// Sampson distance in normalized units); the best is refit on its
/// inliers until the set settles.
pub(crate) fn relative_pose(
    frames: &[PairFrame],
    threshold: f64,
) -> Result<(RigidTransform, Vec<bool>), String> {
    let total = 2 * frames.len();
    if total < 8 {
        return Err(format!(
            "only {total} shared marker observations (at least 8)"
        ));
    }
    // Per frame, the labelling with more inliers (ties: the smaller sum of
    // distances), and the inliers of that labelling.
    let label = |e: &Matrix3<f64>| -> (Vec<bool>, Vec<Correspondence>) {
        let mut swaps = Vec::with_capacity(frames.len());
        let mut kept = Vec::new();
        for f in frames {
            let score = |swapped: bool| {
                let d = f.labelled(swapped).map(|c| sampson(e, &c));
                let n = d.iter().filter(|&&d| d <= threshold).count();
                (n, d[0].min(threshold) + d[1].min(threshold))
            };
            let (a, b) = (score(false), score(true));
            let swapped = b.0 > a.0 || (b.0 == a.0 && b.1 < a.1);
            swaps.push(swapped);
            kept.extend(
                f.labelled(swapped)
                    .into_iter()
                    .filter(|c| sampson(e, c) <= threshold),
            );
        }
        (swaps, kept)
    };
    let mut rng = Stream::new(stream_key(frames.len() as u64, &[0xE55E]));
    let mut best: (Vec<bool>, Vec<Correspondence>) = (Vec::new(), Vec::new());
    let hinted: Vec<Correspondence> = frames.iter().flat_map(|f| f.markers).collect();
    if let Some(e) = essential_eight_point(&hinted) {
        best = label(&e);
    }
    for sample in 0..RANSAC_SAMPLES + AMBIGUOUS_SAMPLES {
        if best.1.len() == total {
            break;
        }
        let picked: Vec<&PairFrame> = (0..4)
            .map(|_| &frames[(rng.next_u64() % frames.len() as u64) as usize])
            .collect();
        // One random bit per labelling key of the sample (none: the hint).
        let mut bits: Vec<(usize, bool)> = Vec::new();
        let corr: Vec<Correspondence> = picked
            .iter()
            .flat_map(|f| {
                let swapped = sample >= RANSAC_SAMPLES
                    && match bits.iter().find(|(k, _)| *k == f.key) {
                        Some(&(_, b)) => b,
                        None => {
                            let b = rng.next_u64() & 1 == 1;
                            bits.push((f.key, b));
                            b
                        }
                    };
                f.labelled(swapped)
            })
            .collect();
        if let Some(e) = essential_eight_point(&corr) {
            let found = label(&e);
            if found.1.len() > best.1.len() {
                best = found;
            }
        }
    }
    // Refit on the inliers until the set settles.
    for _ in 0..3 {
        let e = essential_eight_point(&best.1)
            .ok_or("fewer than 8 correspondences agree on one epipolar geometry")?;
        let refit = label(&e);
        if refit.1.len() < 8 || refit.1 == best.1 {
            break;
        }
        best = refit;
    }
    let (swaps, kept) = best;
    if kept.len() * 2 < total {
        return Err(format!(
            "only {} of {} shared marker observations agree on one epipolar geometry \
             (with either labelling of the two markers)",
            kept.len(),
            total
        ));
    }
    let e =
        essential_eight_point(&kept).ok_or("the inliers do not determine an essential matrix")?;
    let best = decompositions(&e)
        .into_iter()
        .map(|rel| (cheirality(&rel, &kept), rel))
        .max_by_key(|(n, _)| *n)
        .ok_or("the essential matrix could not be decomposed")?;
    if best.0 * 10 < kept.len() * 9 {
        return Err(format!(
            "only {} of {} shared markers lie in front of both cameras",
            best.0,
            kept.len()
        ));
    }
    Ok((best.1, swaps))
}

/// The metric scale of a unit-baseline relative pose: the wand length over
/// the median triangulated marker distance of the pair's shared frames
/// (`frames[k]` holds the two markers' correspondences of one frame).
/// Fails when the triangulated lengths disagree (degenerate geometry).
pub(crate) fn metric_scale(
    rel: &RigidTransform,
    frames: &[[Correspondence; 2]],
    length: f64,
) -> Result<f64, String> {
    let a = normalized_camera(RigidTransform::identity());
    let b = normalized_camera(*rel);
    let mut lengths: Vec<f64> = frames
        .iter()
        .filter_map(|pair| {
            let tri = |c: &Correspondence| {
                triangulate_linear(&[(&a, Point2::from(c.0)), (&b, Point2::from(c.1))])
            };
            Some((tri(&pair[0])? - tri(&pair[1])?).norm())
        })
        .filter(|l| l.is_finite() && *l > 0.0)
        .collect();
    if lengths.len() < 4 {
        return Err("fewer than 4 shared frames triangulate".into());
    }
    lengths.sort_by(f64::total_cmp);
    let median = lengths[lengths.len() / 2];
    let mut dev: Vec<f64> = lengths.iter().map(|l| (l - median).abs()).collect();
    dev.sort_by(f64::total_cmp);
    let spread = dev[dev.len() / 2] / median;
    if spread > 0.25 {
        return Err(format!(
            "the triangulated wand lengths disagree by {:.0}% (median absolute deviation): \
             the shared frames do not determine the pair's geometry",
            100.0 * spread
        ));
    }
    Ok(length / median)
}

/// Both markers' world positions and, per view, whether its detection was
/// taken as swapped (`None`: the view was dropped as inconsistent).
pub(crate) type WandTriangulation = ([nalgebra::Point3<f64>; 2], Vec<Option<bool>>);

/// Triangulate a frame's wand from `views` (camera, detected marker
/// pixels). The first view's marker order is the reference; every other
/// view starts in the order that fits the reference view better (its
/// detected order unless the swapped one reprojects at least twice as
/// well from the two views' triangulation: the detected order is only a
/// hint). Marker order per view is then re-decided against the estimate
/// from all views (a view whose swapped order reprojects better is taken
/// as swapped) and views far off the consensus are dropped before the
/// final estimate.
/// Returns the two marker positions and, per view, whether it was taken as
/// swapped (`None` for a dropped view).
pub(crate) fn triangulate_wand(views: &[(&Camera, [Point2; 2])]) -> Option<WandTriangulation> {
    use crate::geometry::triangulate::triangulate;
    let solve = |labels: &[Option<bool>]| -> Option<[nalgebra::Point3<f64>; 2]> {
        let marker = |m: usize| {
            let v: Vec<(&Camera, Point2)> = views
                .iter()
                .zip(labels)
                .filter_map(|((cam, px), l)| l.map(|s| (*cam, px[m ^ usize::from(s)])))
                .collect();
            triangulate(&v)
        };
        Some([marker(0)?, marker(1)?])
    };
    let mut labels: Vec<Option<bool>> = vec![Some(false); views.len()];
    if let Some(&(reference, ref_px)) = views.first() {
        for ((cam, px), label) in views.iter().zip(labels.iter_mut()).skip(1) {
            let two_view = |swapped: bool| -> f64 {
                (0..2)
                    .map(|m| {
                        let other = px[m ^ usize::from(swapped)];
                        let pair = [(reference, ref_px[m]), (*cam, other)];
                        triangulate_linear(&pair)
                            .and_then(|x| {
                                let a = reference.project(&x)?;
                                let b = cam.project(&x)?;
                                Some((a - ref_px[m]).norm().max((b - other).norm()))
                            })
                            .unwrap_or(f64::INFINITY)
                    })
                    .fold(0.0, f64::max)
            };
            *label = Some(two_view(true) < 0.5 * two_view(false));
        }
    }
    let mut points = solve(&labels)?;
    for _ in 0..2 {
        let mut errors = Vec::with_capacity(views.len());
        for ((cam, px), label) in views.iter().zip(labels.iter_mut()) {
            let err = |swapped: bool| -> f64 {
                (0..2)
                    .map(|m| match cam.project(&points[m]) {
                        Some(p) => (p - px[m ^ usize::from(swapped)]).norm(),
                        None => f64::INFINITY,
                    })
                    .fold(0.0, f64::max)
            };
            let (straight, swapped) = (err(false), err(true));
            *label = Some(swapped < straight);
            errors.push(straight.min(swapped));
        }
        let mut sorted = errors.clone();
        sorted.sort_by(f64::total_cmp);
        let cut = (5.0 * sorted[sorted.len() / 2]).max(2.0);
        for (label, e) in labels.iter_mut().zip(&errors) {
            if *e > cut {
                *label = None;
            }
        }
        if labels.iter().flatten().count() < 2 {
            return None;
        }
        points = solve(&labels)?;
    }
    Some((points, labels))
}

/// Whether a three-marker wand's middle marker, triangulated from
/// `views` (camera, middle marker pixel), lies nearer the place `offset`
/// from the midpoint against `wand.direction` than along it: then the
/// wand's marker 0 is the other end. False when the middle does not
/// triangulate or sits at the midpoint.
pub(crate) fn reversed_by_middle(
    wand: &WandPose,
    views: &[(&Camera, Point2)],
    offset: f64,
) -> bool {
    if views.len() < 2 || offset == 0.0 {
        return false;
    }
    let Some(x) = crate::geometry::triangulate::triangulate(views) else {
        return false;
    };
    let along = (x - (wand.midpoint + wand.direction * offset)).norm();
    let against = (x - (wand.midpoint - wand.direction * offset)).norm();
    against < along
}

/// The wand of a frame from its triangulated markers.
pub(crate) fn wand_from_markers(m: &[nalgebra::Point3<f64>; 2]) -> Option<WandPose> {
    WandPose::through(&m[0], &m[1])
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    /// 40 points seen by two cameras as 20 two-marker frames, each its
    /// own labelling key.
    fn scene() -> (RigidTransform, Vec<PairFrame>) {
        let rel = RigidTransform::from_rodrigues(
            Vector3::new(0.1, -0.6, 0.05),
            Vector3::new(1.2, 0.1, 0.4),
        );
        let corr: Vec<Correspondence> = (0..40)
            .map(|i| {
                let f = i as f64;
                let p = Point3::new(
                    (f * 0.37).sin() * 0.4,
                    (f * 0.71).cos() * 0.3,
                    2.0 + (f * 0.13).sin() * 0.4,
                );
                let q = rel.apply(&p);
                (
                    Vector2::new(p.x / p.z, p.y / p.z),
                    Vector2::new(q.x / q.z, q.y / q.z),
                )
            })
            .collect();
        let frames = corr
            .chunks(2)
            .enumerate()
            .map(|(key, c)| PairFrame {
                markers: [c[0], c[1]],
                key,
            })
            .collect();
        (rel, frames)
    }

    fn rotation_error(est: &RigidTransform, rel: &RigidTransform) -> f64 {
        (est.rotation.matrix() - rel.rotation.matrix()).norm()
    }

    #[test]
    fn the_relative_pose_of_exact_correspondences_is_recovered_up_to_scale() {
        let (rel, frames) = scene();
        let (est, swaps) = relative_pose(&frames, 1e-6).expect("well posed");
        let dr = rotation_error(&est, &rel);
        assert!(dr < 1e-9, "rotation off by {dr}");
        assert!((est.translation - rel.translation.normalize()).norm() < 1e-9);
        assert!(swaps.iter().all(|s| !s), "{swaps:?}");
    }

    #[test]
    fn a_few_mismatched_correspondences_are_trimmed() {
        let (rel, mut frames) = scene();
        for i in [3, 11, 17] {
            let other = frames[(i + 5) % frames.len()].markers[1].1;
            frames[i].markers[0].1 = other;
        }
        let (est, _) = relative_pose(&frames, 1e-6).expect("well posed");
        let dr = rotation_error(&est, &rel);
        assert!(dr < 1e-6, "rotation off by {dr}");
    }

    #[test]
    fn equal_markers_labelled_at_random_are_relabelled_by_the_epipolar_geometry() {
        let (rel, mut frames) = scene();
        // Half of the frames (in no pattern) have the second camera's
        // markers the other way round, as two equal markers would.
        let flipped: Vec<bool> = (0..frames.len())
            .map(|i| (i * 7 + 3) % 5 < 2 || i % 2 == 1)
            .collect();
        for (f, &flip) in frames.iter_mut().zip(&flipped) {
            if flip {
                f.markers = f.labelled(true);
            }
        }
        assert!(flipped.iter().filter(|f| **f).count() * 3 > frames.len());
        let (est, swaps) = relative_pose(&frames, 1e-6).expect("well posed");
        let dr = rotation_error(&est, &rel);
        assert!(dr < 1e-9, "rotation off by {dr}");
        assert_eq!(swaps, flipped);
    }

    #[test]
    fn too_few_correspondences_are_refused() {
        let (_, frames) = scene();
        assert!(relative_pose(&frames[..3], 1e-6).is_err());
    }
}
