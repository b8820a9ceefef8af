//! Camera model throughput: `project` and `unproject` (iterative
//! undistortion) of one camera with realistic distortion.
//!
//! Run: `cargo bench --bench geometry`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Matrix3;
use std::hint::black_box;
use vocap::geometry::{Camera, LensModel, Point2, Point3, RigidTransform, Vector3};

fn camera() -> Camera {
    Camera {
        name: "cam00".into(),
        width: 640,
        height: 480,
        matrix: Matrix3::new(800.0, 0.0, 321.0, 0.0, 800.0, 239.0, 0.0, 0.0, 1.0),
        lens: LensModel::Pinhole {
            coefficients: [-0.08, 0.02, 1e-4, -1e-4, 0.0],
        },
        pose: RigidTransform::look_at(
            &Point3::new(1.5, 0.0, 1.2),
            &Point3::new(0.0, 0.0, 0.375),
            &Vector3::z(),
        )
        .expect("valid pose"),
    }
}

fn bench(c: &mut Criterion) {
    let cam = camera();
    let pixels: Vec<Point2> = (0..480)
        .step_by(4)
        .flat_map(|y| {
            (0..640)
                .step_by(4)
                .map(move |x| Point2::new(x as f64, y as f64))
        })
        .collect();
    let points: Vec<Point3> = pixels.iter().map(|p| cam.unproject(p).at(1.6)).collect();

    let mut group = c.benchmark_group("camera");
    group.throughput(Throughput::Elements(points.len() as u64));
    group.bench_function("project", |b| {
        b.iter(|| {
            for p in &points {
                black_box(cam.project(black_box(p)));
            }
        })
    });
    group.bench_function("unproject", |b| {
        b.iter(|| {
            for p in &pixels {
                black_box(cam.unproject(black_box(p)));
            }
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
