//! One standard push on a 5-sphere scene, and a reset (`set_positions`).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hal_kinematic::KinematicBackend;
use hal_physics::{standard_push, Backend, BodySpec, Direction, TableSpec};
use nalgebra::{Point2, Point3};

fn scene() -> Vec<BodySpec> {
    [(-0.3, 0.0), (0.0, 0.1), (0.3, 0.0), (-0.15, 0.45), (0.25, 0.45)]
        .iter()
        .map(|&(x, y)| BodySpec::standard_sphere(Point2::new(x, y)))
        .collect()
}

fn bench(c: &mut Criterion) {
    let scene = scene();
    let start: Vec<Point3<f64>> = scene.iter().map(|b| b.position).collect();
    let mut b = KinematicBackend::default();
    b.load(&TableSpec::default(), &scene).unwrap();
    c.bench_function("kinematic/push (reset + standard push, 5 spheres)", |bench| {
        bench.iter(|| {
            b.set_positions(&start).unwrap();
            b.push(black_box(&standard_push(start[1], Direction::E))).unwrap();
            black_box(b.positions()[1])
        })
    });
    c.bench_function("kinematic/set_positions (reset, 5 spheres)", |bench| {
        bench.iter(|| b.set_positions(black_box(&start)).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
