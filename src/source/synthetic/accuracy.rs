//! Accuracy of a reconstruction against the synthetic ground truth: how far
//! mesh vertices lie from the true surface and how well the carved volume
//! overlaps the true solid (the volume figures, normalized by
//! the voxel size as the thesis sized its grid by voxels across a limb).

use crate::carve::Occupancy;
use crate::geometry::{Capsule, Point3};
use rayon::prelude::*;

/// Signed distance to a creature made of `capsules` (negative inside):
/// the minimum of the capsules' exact signed distances, session units.
pub fn creature_sdf(capsules: &[Capsule], p: &Point3) -> f64 {
    capsules
        .iter()
        .map(|c| c.sdf(p))
        .fold(f64::INFINITY, f64::min)
}

/// How a reconstruction compares with the truth of its frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VolumeAccuracy {
    /// Mean |signed distance| of mesh vertices to the true surface, voxels.
    pub mean_vertex_distance: f64,
    /// 95th percentile of the same, voxels.
    pub p95_vertex_distance: f64,
    /// Intersection over union of carved voxels and voxels whose centre is
    /// inside the true solid, over the occupancy block.
    pub volume_iou: f64,
    /// Fraction of true voxels that were carved away (should be ~0: the
    /// visual hull contains the solid).
    pub missed_fraction: f64,
    /// Voxels inside the true solid.
    pub true_voxels: usize,
    /// Voxels carved as occupied.
    pub carved_voxels: usize,
}

/// Compare `occupancy` and the mesh `vertices` made from it with the true
/// solid `capsules` of the same frame.
pub fn volume_accuracy(
    occupancy: &Occupancy,
    vertices: &[Point3],
    capsules: &[Capsule],
) -> VolumeAccuracy {
    let [nx, ny, nz] = occupancy.dims;
    let (inter, truth, carved) = (0..nz)
        .into_par_iter()
        .map(|k| {
            let (mut inter, mut truth, mut carved) = (0usize, 0usize, 0usize);
            for j in 0..ny {
                for i in 0..nx {
                    let inside = creature_sdf(capsules, &occupancy.centre(i, j, k)) < 0.0;
                    let occ = occupancy.data[occupancy.index(i, j, k)] != 0;
                    inter += (inside && occ) as usize;
                    truth += inside as usize;
                    carved += occ as usize;
                }
            }
            (inter, truth, carved)
        })
        .reduce(|| (0, 0, 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
    let union = truth + carved - inter;
    let mut distances: Vec<f64> = vertices
        .par_iter()
        .map(|v| creature_sdf(capsules, v).abs() / occupancy.voxel)
        .collect();
    distances.sort_by(f64::total_cmp);
    let mean = if distances.is_empty() {
        f64::NAN
    } else {
        distances.iter().sum::<f64>() / distances.len() as f64
    };
    let p95 = distances
        .get(((distances.len() as f64 * 0.95) as usize).min(distances.len().saturating_sub(1)))
        .copied()
        .unwrap_or(f64::NAN);
    VolumeAccuracy {
        mean_vertex_distance: mean,
        p95_vertex_distance: p95,
        volume_iou: if union == 0 {
            0.0
        } else {
            inter as f64 / union as f64
        },
        missed_fraction: if truth == 0 {
            0.0
        } else {
            (truth - inter) as f64 / truth as f64
        },
        true_voxels: truth,
        carved_voxels: carved,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_perfect_voxelization_scores_iou_one_and_distance_zero() {
        let ball = Capsule::new(
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(0.0, 0.0, 0.0),
            0.5,
            0.5,
        );
        let mut occ = Occupancy {
            origin: Point3::new(-1.0, -1.0, -1.0),
            voxel: 0.1,
            dims: [20, 20, 20],
            data: vec![0; 8000],
        };
        for k in 0..20 {
            for j in 0..20 {
                for i in 0..20 {
                    let idx = occ.index(i, j, k);
                    occ.data[idx] = (ball.sdf(&occ.centre(i, j, k)) < 0.0) as u8;
                }
            }
        }
        let on_surface = [Point3::new(0.5, 0.0, 0.0), Point3::new(0.0, -0.5, 0.0)];
        let acc = volume_accuracy(&occ, &on_surface, &[ball]);
        assert_eq!(acc.volume_iou, 1.0);
        assert_eq!(acc.missed_fraction, 0.0);
        assert!(acc.mean_vertex_distance < 1e-12);
        // Half the voxels carved away: IoU drops, misses counted, and a
        // vertex one voxel off reads 1.
        for v in occ.data.iter_mut().step_by(2) {
            *v = 0;
        }
        let acc = volume_accuracy(&occ, &[Point3::new(0.6, 0.0, 0.0)], &[ball]);
        assert!(acc.volume_iou > 0.4 && acc.volume_iou < 0.6, "{acc:?}");
        assert!(acc.missed_fraction > 0.4);
        assert!((acc.mean_vertex_distance - 1.0).abs() < 1e-9);
    }
}
