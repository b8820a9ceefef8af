//! Test helpers: tiny calibrated sessions written with [`SessionWriter`].

use super::{
    Calibration, CalibrationMetadata, ManifestCamera, SessionInfo, SessionManifest, SessionWriter,
};
use crate::geometry::{Camera, LensModel, Point3, RigidTransform, Vector3};
use image::{Rgb, RgbImage};
use nalgebra::Matrix3;
use std::path::Path;

/// Image width of the tiny sessions, pixels.
pub const W: u32 = 8;
/// Image height of the tiny sessions, pixels.
pub const H: u32 = 6;

/// `n` cameras `cam00..` of `W`x`H` on a ring of radius 2 looking at the
/// origin; camera 1 is a fisheye.
pub fn calibration(n: usize) -> Calibration {
    let cameras = (0..n)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / n as f64;
            let eye = Point3::new(2.0 * a.cos(), 2.0 * a.sin(), 1.0);
            Camera {
                name: format!("cam{i:02}"),
                width: W,
                height: H,
                matrix: Matrix3::new(10.0, 0.0, 3.5, 0.0, 10.0, 2.5, 0.0, 0.0, 1.0),
                lens: if i == 1 {
                    LensModel::Fisheye {
                        coefficients: [0.01, 0.0, 0.0, 0.0],
                    }
                } else {
                    LensModel::Pinhole {
                        coefficients: [-0.1, 0.01, 0.0, 0.0, 0.0],
                    }
                },
                pose: RigidTransform::look_at(&eye, &Point3::origin(), &Vector3::z()).unwrap(),
            }
        })
        .collect();
    Calibration {
        cameras,
        metadata: CalibrationMetadata {
            adjusted: Some(true),
            error: Some(0.25),
            extra: toml::Table::new(),
        },
    }
}

/// The manifest of `n` cameras at 10 fps.
pub fn manifest(n: usize, frames: Option<usize>) -> SessionManifest {
    SessionManifest {
        session: SessionInfo {
            name: "tiny".into(),
            fps: 10.0,
            frames,
            units: "m".into(),
            empty_frames: None,
        },
        cameras: (0..n)
            .map(|i| ManifestCamera {
                name: format!("cam{i:02}"),
                width: W,
                height: H,
            })
            .collect(),
        volume: None,
    }
}

/// An image that says which camera and frame it is: pixel (0, 0) is
/// `[camera, frame, 7]`, the rest a gradient.
pub fn image(camera: usize, frame: usize) -> RgbImage {
    RgbImage::from_fn(W, H, |x, y| {
        if (x, y) == (0, 0) {
            Rgb([camera as u8, frame as u8, 7])
        } else {
            Rgb([(x * 30) as u8, (y * 40) as u8, (camera * 50 + frame) as u8])
        }
    })
}

/// Which (camera, frame) an image of [`image`] is.
pub fn identify(img: &RgbImage) -> (usize, usize) {
    let p = img.get_pixel(0, 0);
    (p[0] as usize, p[1] as usize)
}

/// Write a session of `n` cameras x `frames` frames into `dir` (frames
/// key given), with a background for camera 0 only.
pub fn write(dir: &Path, n: usize, frames: usize) -> SessionWriter {
    let w = SessionWriter::create(dir, &manifest(n, Some(frames)), &calibration(n)).unwrap();
    for c in 0..n {
        for f in 0..frames {
            w.write_frame(c, f, &image(c, f)).unwrap();
        }
    }
    w.write_background(0, &image(0, 99)).unwrap();
    w
}
