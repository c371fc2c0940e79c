//! Seeded scenes following the reference reset rules (docs/design.md §3): objects of
//! radius 0.13 at x ~ U(−0.5, 0.5), y ~ U(−0.3, 0.5), at least 0.1 apart
//! surface to surface (rejection sampling).

use super::{Color, Object, Scene, Shape};
use nalgebra::Point3;
use rand::Rng;

/// Radius of every CLEVR-Robot object.
pub const RADIUS: f64 = 0.13;

/// The five colours of the standard setting, in the reference's order.
pub const STANDARD_COLORS: [Color; 5] = [Color::Red, Color::Blue, Color::Green, Color::Purple, Color::Cyan];

/// Positions for `n` objects under the reference reset rule.
pub fn positions(rng: &mut impl Rng, n: usize) -> Vec<Point3<f64>> {
    'retry: loop {
        let mut ps: Vec<Point3<f64>> = Vec::with_capacity(n);
        for _ in 0..n {
            let mut ok = false;
            for _ in 0..1000 {
                let p = Point3::new(rng.random_range(-0.5..0.5), rng.random_range(-0.3..0.5), RADIUS);
                if ps.iter().all(|q| (p - q).norm() >= 2.0 * RADIUS + 0.1) {
                    ps.push(p);
                    ok = true;
                    break;
                }
            }
            if !ok {
                continue 'retry;
            }
        }
        return ps;
    }
}

/// The standard setting: five large rubber spheres in the five colours.
pub fn standard(rng: &mut impl Rng) -> Scene {
    let ps = positions(rng, 5);
    let objects = STANDARD_COLORS.iter().zip(ps).map(|(&c, p)| Object::large_rubber(c, Shape::Sphere, p)).collect();
    Scene::new(objects).expect("five finite objects")
}

/// The diverse setting: five distinct (colour, shape) pairs out of 5 × 3.
pub fn diverse(rng: &mut impl Rng) -> Scene {
    let mut kinds: Vec<(Color, Shape)> =
        STANDARD_COLORS.iter().flat_map(|&c| Shape::ALL.iter().map(move |&s| (c, s))).collect();
    for i in 0..5 {
        let j = rng.random_range(i..kinds.len());
        kinds.swap(i, j);
    }
    let ps = positions(rng, 5);
    let objects = kinds[..5].iter().zip(ps).map(|(&(c, s), p)| Object::large_rubber(c, s, p)).collect();
    Scene::new(objects).expect("five finite objects")
}
