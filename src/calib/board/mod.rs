//! PLACEHOLDER of the board-solve branch's contract (`calib::board`), so
//! the detection side builds before that branch lands; replaced by the
//! real module at the merge.

use crate::geometry::{Point2, Point3};

/// A checkerboard: `cols x rows` inner corners, `square` apart.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardSpec {
    /// Inner corners per row.
    pub cols: usize,
    /// Inner corners per column.
    pub rows: usize,
    /// Square side, session units.
    pub square: f64,
}

impl BoardSpec {
    /// `COLSxROWS:SQUARE`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let (grid, square) = text.split_once(':').ok_or("expected COLSxROWS:SQUARE")?;
        let (c, r) = grid.split_once('x').ok_or("expected COLSxROWS:SQUARE")?;
        Ok(Self {
            cols: c.parse().map_err(|_| "bad cols")?,
            rows: r.parse().map_err(|_| "bad rows")?,
            square: square.parse().map_err(|_| "bad square")?,
        })
    }

    /// Row-major object points.
    pub fn object_points(&self) -> Vec<Point3> {
        (0..self.rows * self.cols)
            .map(|k| {
                Point3::new(
                    (k % self.cols) as f64 * self.square,
                    (k / self.cols) as f64 * self.square,
                    0.0,
                )
            })
            .collect()
    }
}

/// One camera's view of the board.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardView {
    /// Frame (set) index.
    pub frame: usize,
    /// All corners, object-point order, pixels.
    pub corners: Vec<Point2>,
}

/// Every camera's board views.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardObservations {
    /// Camera names.
    pub cameras: Vec<String>,
    /// Image sizes.
    pub image_sizes: Vec<(u32, u32)>,
    /// Views per camera.
    pub views: Vec<Vec<BoardView>>,
}
