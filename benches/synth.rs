//! Benchmark of the synthetic renderer: one frame set (every camera of the
//! stage) of a hand-built quadruped of 32 tapered capsules filling a ~50 cm
//! region near the volume centre. Throughput is in frame sets per second.
//! The target is >= 10 frame sets/s for the thesis' stage (20 cameras at
//! 640x480) on a 2-core machine.
//!
//! Run: `cargo bench --bench synth`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use vocap::geometry::{Capsule, Point3};
use vocap::source::synthetic::Bone;
use vocap::source::synthetic::render::Renderer;
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};

/// A chain of bones through `points` with radii interpolated from `r0` to
/// `r1`.
fn chain(
    bones: &mut Vec<Bone>,
    part: &str,
    points: &[[f64; 3]],
    r0: f64,
    r1: f64,
    colour: [u8; 3],
) {
    let n = points.len() - 1;
    for k in 0..n {
        let r = |i: usize| r0 + (r1 - r0) * i as f64 / n as f64;
        bones.push(Bone {
            name: format!("{part}.{k}"),
            capsule: Capsule {
                a: Point3::from(points[k]),
                b: Point3::from(points[k + 1]),
                radius_a: r(k),
                radius_b: r(k + 1),
            },
            colour,
            limb: None,
        });
    }
}

/// Torso (5), neck and head (3), tail (6), four legs (4 each), two ears:
/// 32 bones spanning ~0.55 x 0.3 x 0.6 m.
pub fn quadruped() -> Vec<Bone> {
    let mut bones = Vec::new();
    let spine: Vec<[f64; 3]> = (0..6)
        .map(|i| [-0.2 + 0.08 * i as f64, 0.0, 0.36 + 0.01 * i as f64])
        .collect();
    chain(&mut bones, "torso", &spine, 0.08, 0.065, [150, 110, 80]);
    chain(
        &mut bones,
        "head",
        &[
            [0.2, 0.0, 0.41],
            [0.24, 0.0, 0.5],
            [0.27, 0.0, 0.57],
            [0.33, 0.0, 0.55],
        ],
        0.04,
        0.03,
        [170, 130, 90],
    );
    let tail: Vec<[f64; 3]> = (0..7)
        .map(|i| {
            [
                -0.2 - 0.035 * i as f64,
                0.015 * (i as f64 * 0.9).sin(),
                0.36 + 0.02 * i as f64,
            ]
        })
        .collect();
    chain(&mut bones, "tail", &tail, 0.025, 0.01, [90, 60, 40]);
    for (i, (x, y)) in [(-0.16, 0.06), (-0.16, -0.06), (0.14, 0.06), (0.14, -0.06)]
        .into_iter()
        .enumerate()
    {
        let leg = [
            [x, y, 0.33],
            [x + 0.02, y * 1.3, 0.24],
            [x - 0.01, y * 1.4, 0.13],
            [x + 0.01, y * 1.4, 0.03],
            [x + 0.05, y * 1.4, 0.02],
        ];
        chain(
            &mut bones,
            &format!("leg{i}"),
            &leg,
            0.035,
            0.018,
            [60, 140, 190],
        );
    }
    for (i, y) in [0.025, -0.025].into_iter().enumerate() {
        chain(
            &mut bones,
            &format!("ear{i}"),
            &[[0.26, y, 0.58], [0.25, y * 1.6, 0.63]],
            0.012,
            0.006,
            [200, 80, 80],
        );
    }
    bones
}

fn bench_render(c: &mut Criterion) {
    let bones = quadruped();
    let mut group = c.benchmark_group("synth");
    group.throughput(Throughput::Elements(1));
    group.sample_size(10);
    let stages = [
        ("frame_set_20x640x480", StageConfig::default()),
        (
            "frame_set_6x160x120",
            StageConfig {
                cameras: 6,
                width: 160,
                height: 120,
                ..StageConfig::default()
            },
        ),
    ];
    for (name, config) in stages {
        let renderer = Renderer::new(stage_cameras(&config).expect("default stage"), 1);
        let mut frame = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                frame += 1;
                black_box(renderer.render_frame_set(black_box(&bones), frame))
            })
        });
        // The floor: background and noise alone, no creature.
        group.bench_function(format!("{name}_empty"), |b| {
            b.iter(|| {
                frame += 1;
                black_box(renderer.render_frame_set(black_box(&[]), frame))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_render);
criterion_main!(benches);
