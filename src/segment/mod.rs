//! Background segmentation (thesis 4.2; DESIGN.md stage 1): per camera, the
//! pixels whose colour differs from the background by more than a
//! threshold, cleaned by blob-size filtering and hole filling, with their
//! 2D bounding box.

/// An inclusive pixel rectangle `[x0, x1] x [y0, y1]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelBox {
    /// Leftmost column.
    pub x0: u32,
    /// Top row.
    pub y0: u32,
    /// Rightmost column (inclusive).
    pub x1: u32,
    /// Bottom row (inclusive).
    pub y1: u32,
}

/// One camera's foreground mask: `data[y * width + x]` is 1 where the
/// subject is, 0 elsewhere.
#[derive(Debug, Clone, PartialEq)]
pub struct Silhouette {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Row-major mask, 1 = foreground.
    pub data: Vec<u8>,
    /// Bounding box of the foreground; `None` when there is none.
    pub bbox: Option<PixelBox>,
}

impl Silhouette {
    /// True when pixel (x, y) is foreground (false outside the image).
    pub fn get(&self, x: i64, y: i64) -> bool {
        x >= 0
            && y >= 0
            && (x as u64) < self.width as u64
            && (y as u64) < self.height as u64
            && self.data[y as usize * self.width as usize + x as usize] != 0
    }

    /// Number of foreground pixels.
    pub fn area(&self) -> usize {
        self.data.iter().filter(|&&v| v != 0).count()
    }
}

/// The segmentation of one frame set: one silhouette per camera (`None`
/// where the camera has no frame in this set).
#[derive(Debug, Clone, PartialEq)]
pub struct Masks {
    /// Session frame index.
    pub frame: usize,
    /// Nominal time of the set, ns.
    pub timestamp_ns: u64,
    /// Per camera, in the session's camera order.
    pub silhouettes: Vec<Option<Silhouette>>,
}
