//! The wand as a [`Structure`] of the shared bundle adjustment: five
//! parameters per wand frame (the midpoint and a unit direction, so the
//! marker distance is the wand length exactly and fixes metric scale; a
//! three-marker wand's middle marker sits at its known place on the same
//! line, a second known length), and the re-decision of each detection's
//! marker order against the current estimate.

use super::{
    CAM_PARAMS, FrameBlocks, LmSettings, MIN_DEPTH, Outcome, Structure, huber, levenberg_marquardt,
    view_point,
};
use crate::geometry::basis::perpendicular_pair;
use crate::geometry::{Camera, Point2, Point3, Vector3};
use nalgebra::{Rotation3, SMatrix, SVector, Vector2};
use rayon::prelude::*;

/// Parameters per wand frame: midpoint (3), direction increment (2).
const WAND_PARAMS: usize = 5;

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

/// The middle marker of a three-marker wand as one camera saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Middle {
    /// The detected pixel.
    pub pixel: Point2,
    /// Where the marker sits on the wand: its signed distance from the
    /// wand's midpoint along [`WandPose::direction`], session units.
    pub offset: f64,
}

/// One camera's detection of the wand in one frame, as the solver uses it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Observation {
    /// Index of the camera in the solve.
    pub camera: usize,
    /// The detected (end) marker pixels, in detector order.
    pub pixels: [Point2; 2],
    /// A three-marker wand's middle marker (detection slot 2).
    pub middle: Option<Middle>,
    /// False for a marker (slot 0, 1, or 2 the middle) rejected as an
    /// outlier.
    pub active: [bool; 3],
    /// True when the detector's order is taken as swapped (slot 0 is the
    /// wand's marker 1).
    pub swapped: bool,
}

impl Observation {
    /// The wand marker seen in detection slot `slot` (0 or 1).
    pub fn marker_of_slot(&self, slot: usize) -> usize {
        slot ^ usize::from(self.swapped)
    }

    /// The detection slots: 0 and 1 (the end markers), and 2 for a
    /// three-marker wand's middle marker.
    pub fn slots(&self) -> std::ops::Range<usize> {
        0..2 + usize::from(self.middle.is_some())
    }

    /// Slot `slot`'s detected pixel and the signed distance of its marker
    /// from the wand's midpoint along the wand's direction.
    fn slot_target(&self, slot: usize, length: f64) -> (Point2, f64) {
        match (slot, self.middle) {
            (2, Some(m)) => (m.pixel, m.offset),
            _ => {
                let sign = if self.marker_of_slot(slot) == 0 {
                    0.5
                } else {
                    -0.5
                };
                (self.pixels[slot], sign * length)
            }
        }
    }
}

/// The observations of one solved frame, sorted by camera.
pub(crate) type FrameObservations = Vec<Observation>;

/// Settings of one wand adjustment.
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

/// The pixel error of detection slot `slot` of `obs` against the wand
/// `wand` seen by `cam`; `None` when the marker is behind the camera.
pub(crate) fn slot_residual(
    cam: &Camera,
    wand: &WandPose,
    length: f64,
    obs: &Observation,
    slot: usize,
) -> Option<Vector2<f64>> {
    let (pixel, along) = obs.slot_target(slot, length);
    let x = wand.midpoint + wand.direction * along;
    let pc = cam.pose.apply(&x);
    if pc.z <= MIN_DEPTH {
        return None;
    }
    Some(cam.project_camera_point(&pc)? - pixel)
}

/// The wand frames of a solve as a [`Structure`].
struct Wand<'a> {
    frames: &'a mut [FrameObservations],
    length: f64,
    resolve_swaps: bool,
}

impl Structure<WAND_PARAMS> for Wand<'_> {
    type Param = WandPose;

    fn frame_cost(&self, k: usize, cams: &[Camera], wand: &WandPose, huber_px: f64) -> f64 {
        let mut cost = 0.0;
        for o in &self.frames[k] {
            for slot in o.slots() {
                if !o.active[slot] {
                    continue;
                }
                match slot_residual(&cams[o.camera], wand, self.length, o, slot) {
                    Some(r) => cost += 0.5 * huber(r.norm_squared(), huber_px).0,
                    None => return f64::INFINITY,
                }
            }
        }
        cost
    }

    fn linearize(
        &self,
        k: usize,
        cams: &[Camera],
        wand: &WandPose,
        free: &[[bool; CAM_PARAMS]],
        huber_px: f64,
    ) -> FrameBlocks<WAND_PARAMS> {
        let obs = &self.frames[k];
        let (e1, e2) = perpendicular_pair(&wand.direction);
        let mut blocks = FrameBlocks::with_capacity(obs.len());
        for o in obs {
            blocks.begin_camera(o.camera);
            for slot in o.slots() {
                if !o.active[slot] {
                    continue;
                }
                let (pixel, sign) = o.slot_target(slot, self.length);
                let x = wand.midpoint + wand.direction * sign;
                let Some(view) = view_point(&cams[o.camera], &x, &free[o.camera]) else {
                    continue;
                };
                let r = view.pixel - pixel;
                let (_, weight) = huber(r.norm_squared(), huber_px);
                let mut jw = SMatrix::<f64, 2, WAND_PARAMS>::zeros();
                jw.fixed_view_mut::<2, 3>(0, 0).copy_from(&view.jx);
                jw.set_column(3, &(view.jx * (e1.cross(&wand.direction) * sign)));
                jw.set_column(4, &(view.jx * (e2.cross(&wand.direction) * sign)));
                blocks.add(&view.jc, &jw, &r, weight);
            }
        }
        blocks
    }

    fn update(wand: &WandPose, d: &SVector<f64, WAND_PARAMS>) -> WandPose {
        let (e1, e2) = perpendicular_pair(&wand.direction);
        let turn = Rotation3::new(e1 * d[3] + e2 * d[4]);
        WandPose {
            midpoint: wand.midpoint + Vector3::new(d[0], d[1], d[2]),
            direction: (turn * wand.direction).normalize(),
        }
    }

    fn refresh(&mut self, cams: &[Camera], wands: &[WandPose], huber_px: f64) -> bool {
        if !self.resolve_swaps {
            return false;
        }
        resolve_swaps(self.frames, cams, wands, self.length, huber_px);
        true
    }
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
                    // The middle marker's error does not depend on the
                    // ends' order.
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
    let mut wand = Wand {
        frames,
        length,
        resolve_swaps: settings.resolve_swaps,
    };
    let lm = LmSettings {
        square_pixels: false,
        free: settings.free.clone(),
        huber_px: settings.huber_px,
        max_iterations: settings.max_iterations,
        tolerance: settings.tolerance,
    };
    levenberg_marquardt(&mut wand, cams, wands, &lm)
}
