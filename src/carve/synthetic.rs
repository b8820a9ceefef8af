//! Exact silhouettes of the synthetic stage, for carving tests and
//! benchmarks that must not depend on segmentation: the renderer's true
//! mask (ray through each pixel centre hits a bone) as a [`Masks`].

use crate::segment::{Masks, PixelBox, Silhouette};
use crate::source::synthetic::Bone;
use crate::source::synthetic::render::Renderer;
use rayon::prelude::*;

/// The true silhouette of `bones` in every camera of `renderer`, for
/// session frame `frame` (timestamp 0), with each mask's bbox.
pub fn exact_masks(renderer: &Renderer, bones: &[Bone], frame: usize) -> Masks {
    let silhouettes = (0..renderer.cameras().len())
        .into_par_iter()
        .map(|c| {
            let (_, mask) = renderer.render_with_mask(c, bones, frame as u64);
            let (width, height) = mask.dimensions();
            let data: Vec<u8> = mask.into_raw().iter().map(|&v| (v != 0) as u8).collect();
            Some(Silhouette {
                width,
                height,
                bbox: bbox_of(&data, width),
                data,
            })
        })
        .collect();
    Masks {
        frame,
        timestamp_ns: 0,
        silhouettes,
    }
}

/// The bounding box of the non-zero pixels of a row-major mask of `width`
/// columns; `None` when there is none.
fn bbox_of(data: &[u8], width: u32) -> Option<PixelBox> {
    let mut bbox: Option<PixelBox> = None;
    for (i, _) in data.iter().enumerate().filter(|(_, v)| **v != 0) {
        let (x, y) = (i as u32 % width, i as u32 / width);
        let b = bbox.get_or_insert(PixelBox {
            x0: x,
            y0: y,
            x1: x,
            y1: y,
        });
        b.x0 = b.x0.min(x);
        b.y0 = b.y0.min(y);
        b.x1 = b.x1.max(x);
        b.y1 = b.y1.max(y);
    }
    bbox
}
