//! The synthetic stage as a live-like [`FrameSource`]: frame sets rendered
//! in memory, no disk, each carrying its nominal timestamp and sequence.

use super::creature::Creature;
use super::render::Renderer;
use crate::geometry::Camera;
use crate::source::{CameraFrame, FrameSet, FrameSource, SourceError};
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

/// Nominal capture time of frame `i` at `fps`, nanoseconds.
pub fn frame_timestamp_ns(i: usize, fps: f64) -> u64 {
    (i as f64 * 1e9 / fps).round() as u64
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
        let timestamp_ns = frame_timestamp_ns(index, self.fps);
        let frames = self
            .renderer
            .render_frame_set(&pose.bones, index)
            .into_iter()
            .map(|image| {
                Some(CameraFrame {
                    image: Arc::new(image),
                    timestamp_ns,
                    sequence: Some(index as u64),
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
