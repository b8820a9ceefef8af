//! Geometry shared by every stage: the camera model, rigid transforms,
//! axis-aligned boxes, convex polyhedra, tapered capsules, fitted lines and triangle meshes. Written once here and reused
//! (STYLE.md); conventions are OpenCV calib3d's (world-to-camera R, t;
//! x right, y down, z forward; pixel centres at integer coordinates).

pub mod aabb;
pub mod align;
pub mod basis;
pub mod camera;
pub mod capsule;
pub mod groups;
pub mod line_fit;
pub mod mesh;
pub mod point_grid;
pub mod polyhedron;
pub mod ray_capsule;
pub mod rig;
pub mod rigid;
pub mod rigid_fit;
pub mod triangulate;

pub use aabb::Aabb;
pub use camera::{Camera, LensModel, Ray};
pub use capsule::Capsule;
pub use mesh::Mesh;
pub use point_grid::PointGrid;
pub use polyhedron::{ConvexPolyhedron, HalfSpace};
pub use rigid::RigidTransform;
pub use rigid_fit::{RigidFit, fit_rigid};

/// World point, in session units (docs/FORMATS.md: `units`, usually metres).
pub type Point3 = nalgebra::Point3<f64>;
/// 3-vector in session units.
pub type Vector3 = nalgebra::Vector3<f64>;
/// Pixel coordinates (x right, y down); pixel (i, j) has its centre at (i, j).
pub type Point2 = nalgebra::Point2<f64>;
