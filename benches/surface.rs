//! Surface stage throughput: Gaussian prefilter and marching cubes of a
//! 128^3 occupancy of a creature-like union of capsules (a body, four legs,
//! a neck and a tail, limbs ~10 voxels across as in thesis 4.2).
//!
//! Run: `cargo bench --bench surface`.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vocap::carve::Occupancy;
use vocap::geometry::{Capsule, Point3};
use vocap::surface::{SurfaceConfig, Surfacer, filter, march};

/// 128^3 voxels of 1 unit; the creature spans most of the grid.
fn creature_occupancy() -> Occupancy {
    let p = Point3::new;
    let bones = [
        Capsule::new(p(30.0, 64.0, 70.0), p(95.0, 64.0, 72.0), 16.0, 14.0),
        Capsule::new(p(35.0, 52.0, 62.0), p(32.0, 50.0, 6.0), 6.0, 4.0),
        Capsule::new(p(35.0, 76.0, 62.0), p(38.0, 78.0, 6.0), 6.0, 4.0),
        Capsule::new(p(90.0, 52.0, 62.0), p(94.0, 48.0, 6.0), 6.0, 4.0),
        Capsule::new(p(90.0, 76.0, 62.0), p(86.0, 80.0, 6.0), 6.0, 4.0),
        Capsule::new(p(95.0, 64.0, 78.0), p(118.0, 64.0, 112.0), 7.0, 5.0),
        Capsule::new(p(118.0, 64.0, 112.0), p(124.0, 64.0, 104.0), 6.0, 4.0),
        Capsule::new(p(30.0, 64.0, 70.0), p(6.0, 64.0, 90.0), 5.0, 2.0),
    ];
    let n = 128;
    let mut occ = Occupancy {
        origin: Point3::origin(),
        voxel: 1.0,
        dims: [n; 3],
        data: vec![0; n * n * n],
    };
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let c = occ.centre(i, j, k);
                if bones.iter().any(|b| b.sdf(&c) < 0.0) {
                    let idx = occ.index(i, j, k);
                    occ.data[idx] = 1;
                }
            }
        }
    }
    occ
}

fn bench(c: &mut Criterion) {
    let occ = creature_occupancy();
    let surfacer = Surfacer::new(SurfaceConfig::default()).expect("default config");
    let out = surfacer.process(&occ).expect("surface");
    eprintln!(
        "creature: {} occupied voxels -> {} vertices, {} triangles, {} components dropped",
        occ.count(),
        out.mesh.vertices.len(),
        out.mesh.triangles.len(),
        out.components_dropped
    );
    // The shared machine is noisy: also quote the fastest of 30 calls.
    let mut times: Vec<f64> = (0..30)
        .map(|_| {
            let start = std::time::Instant::now();
            black_box(surfacer.process(&occ).expect("surface"));
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    eprintln!(
        "surface 128^3 creature: fastest {:.2} ms, median {:.2} ms of 30 calls ({} rayon threads)",
        times[0],
        times[15],
        rayon::current_num_threads()
    );
    c.bench_function("surface 128^3 creature", |b| {
        b.iter(|| surfacer.process(black_box(&occ)).expect("surface"))
    });
    // The parts: bounds scan, prefilter, marching cubes, components.
    let kernel = filter::gaussian_kernel(5, 1.0);
    c.bench_function("surface part: occupied bounds", |b| {
        b.iter(|| filter::occupied_bounds(black_box(&occ)))
    });
    let bounds = filter::occupied_bounds(&occ).expect("occupied");
    c.bench_function("surface part: prefilter", |b| {
        b.iter(|| filter::prefilter(black_box(&occ), bounds, 3, &kernel))
    });
    let field = filter::prefilter(&occ, bounds, 3, &kernel);
    c.bench_function("surface part: march", |b| {
        b.iter(|| march::march(black_box(&field), 0.5))
    });
    c.bench_function("surface part: components", |b| {
        b.iter(|| black_box(&out.mesh).components())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
