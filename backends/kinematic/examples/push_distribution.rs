//! Displacement of the pushed object under random reference pushes.
//!
//! Random 5-sphere scenes (reference reset rule: x ~ U(−0.5, 0.5),
//! y ~ U(−0.3, 0.5), surface gap ≥ 0.1, resampled until valid; seeded
//! ChaCha8), one random standard push each (object k, direction d); prints
//! the p10 / median / p90 of the pushed object's planar displacement. The
//! reference (MuJoCo) median is 0.217 m. With `HIST=1` set, also prints a
//! histogram in centimetres.
//!
//! `cargo run --release -p hal-kinematic --example kinematic_push_distribution [N]`

use std::time::Instant;

use hal_kinematic::KinematicBackend;
use hal_physics::{standard_push, Backend, BodySpec, Direction, ResetRegion, TableSpec};
use nalgebra::{Point2, Point3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(20_000);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let region = ResetRegion::default();
    let radii = [0.13; 5];
    let mut xy: Vec<Point2<f64>> = Vec::new();
    let scene: Vec<BodySpec> =
        (0..5).map(|i| BodySpec::standard_sphere(Point2::new(-0.54 + 0.27 * i as f64, 0.2))).collect();
    let mut backend = KinematicBackend::default();
    backend.load(&TableSpec::default(), &scene).unwrap();
    let mut positions: Vec<Point3<f64>> = Vec::with_capacity(5);
    let mut moved = Vec::with_capacity(n);
    let mut push_time = 0.0;
    for _ in 0..n {
        region.sample_into(&radii, || rng.gen::<f64>(), &mut xy);
        positions.clear();
        positions.extend(xy.iter().map(|p| Point3::new(p.x, p.y, 0.13)));
        backend.set_positions(&positions).unwrap();
        let k = rng.gen_range(0..5);
        let d = Direction::ALL[rng.gen_range(0..8)];
        let before = backend.positions()[k];
        let t = Instant::now();
        backend.push(&standard_push(before, d)).unwrap();
        push_time += t.elapsed().as_secs_f64();
        let after = backend.positions()[k];
        moved.push(((after.x - before.x).powi(2) + (after.y - before.y).powi(2)).sqrt());
    }
    if std::env::var_os("HIST").is_some() {
        let mut h = std::collections::BTreeMap::new();
        for m in &moved {
            *h.entry((m * 100.0).round() as i64).or_insert(0) += 1;
        }
        println!("{h:?}");
    }
    report(backend.name(), &mut moved, push_time);
}

fn report(name: &str, moved: &mut [f64], push_time: f64) {
    moved.sort_by(f64::total_cmp);
    let q = |f: f64| moved[((moved.len() - 1) as f64 * f).round() as usize];
    println!(
        "{name}: {} pushes, pushed-object displacement p10 {:.3}  median {:.3}  p90 {:.3} m \
         (reference median 0.217); {:.2} µs per push",
        moved.len(),
        q(0.1),
        q(0.5),
        q(0.9),
        push_time / moved.len() as f64 * 1e6
    );
}
