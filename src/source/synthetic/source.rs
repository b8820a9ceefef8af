//! The synthetic stage as a live-like [`FrameSource`]: frame sets rendered
//! in memory, no disk, each carrying its nominal timestamp and sequence.

use super::creature::Creature;
use super::render::Renderer;
use crate::geometry::Camera;
use crate::source::{CameraFrame, FrameSet, FrameSource, SourceError, nominal_timestamp_ns};
use std::sync::Arc;

/// Renders `frames` frame sets of a creature on a stage, frame i posed at
/// `i / fps` seconds (the same poses `vocap synth` records and the truth
/// lists).
pub struct SyntheticSource {
    creature: Creature,
    renderer: Arc<Renderer>,
    fps: f64,
    frames: usize,
    next: usize,
}

impl SyntheticSource {
    /// A source over frame sets `0..frames` at `fps` frames per second.
    pub fn new(creature: Creature, renderer: Arc<Renderer>, fps: f64, frames: usize) -> Self {
        Self {
            creature,
            renderer,
            fps,
            frames,
            next: 0,
        }
    }

    /// The creature being rendered (its poses are the ground truth).
    pub fn creature(&self) -> &Creature {
        &self.creature
    }
}

impl FrameSource for SyntheticSource {
    fn cameras(&self) -> &[Camera] {
        self.renderer.cameras()
    }

    fn fps(&self) -> f64 {
        self.fps
    }

    fn remaining(&self) -> Option<usize> {
        Some(self.frames - self.next)
    }

    fn next_frame_set(&mut self) -> Result<Option<FrameSet>, SourceError> {
        if self.next >= self.frames {
            return Ok(None);
        }
        let index = self.next;
        self.next += 1;
        let pose = self.creature.pose(index as f64 / self.fps);
        let timestamp_ns = nominal_timestamp_ns(index, self.fps);
        let frames = self
            .renderer
            .render_frame_set(&pose.bones, index)
            .into_iter()
            .map(|image| {
                Some(CameraFrame {
                    image: Arc::new(image).into(),
                    frame: index,
                    timestamp_ns,
                    sequence: Some(index as u64),
                    jpeg: None,
                })
            })
            .collect();
        Ok(Some(FrameSet {
            index,
            timestamp_ns,
            frames,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::synthetic::creature::CreatureKind;
    use crate::source::synthetic::stage::{StageConfig, stage_cameras};

    #[test]
    fn yields_every_frame_set_with_its_timestamp_and_the_recorded_images() {
        let stage = StageConfig {
            cameras: 3,
            width: 64,
            height: 48,
            ..StageConfig::default()
        };
        let renderer = Arc::new(Renderer::new(stage_cameras(&stage).unwrap(), 7));
        let creature = Creature::new(CreatureKind::Biped, 1.0).unwrap();
        let mut source = SyntheticSource::new(creature.clone(), renderer.clone(), 25.0, 3);
        assert_eq!(source.cameras().len(), 3);
        assert_eq!(source.remaining(), Some(3));
        let mut seen = 0;
        while let Some(set) = source.next_frame_set().unwrap() {
            assert_eq!(set.index, seen);
            assert_eq!(set.timestamp_ns, seen as u64 * 40_000_000);
            assert_eq!(set.present(), 3);
            let expected =
                renderer.render_frame_set(&creature.pose(seen as f64 / 25.0).bones, seen);
            for (frame, image) in set.frames.iter().zip(&expected) {
                let frame = frame.as_ref().unwrap();
                assert_eq!(frame.sequence, Some(seen as u64));
                assert_eq!(frame.timestamp_ns, set.timestamp_ns);
                assert!(
                    *frame.pixels().unwrap() == *image,
                    "same pose and seed, same image"
                );
            }
            seen += 1;
            assert_eq!(source.remaining(), Some(3 - seen));
        }
        assert_eq!(seen, 3);
        assert!(source.next_frame_set().unwrap().is_none());
    }
}
