//! Placeholder while the renderer is written.
fn main() {}
