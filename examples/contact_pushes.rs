//! Two-ball contact pushes side by side on rapier and on the kinematic push
//! models: ball A at (−0.3, 0.2) is pushed east (a standard push) into ball B,
//! placed `gap` beyond contact and `dy` to the north of A's line. Prints where
//! both balls end. This is where the kinematic models differ most (see `hal
//! physics`), and what the drive model's friction was fitted on.
//!
//! `cargo run --release --example contact_pushes`

use hal_kinematic::{KinematicBackend, KinematicConfig};
use hal_physics::{standard_push, Backend, BodySpec, Direction, TableSpec};
use hal_rapier::RapierBackend;
use nalgebra::Point2;

fn ends<B: Backend>(mut b: B, balls: &[BodySpec]) -> String {
    b.load(&TableSpec::default(), balls).expect("a valid scene");
    b.push(&standard_push(balls[0].position, Direction::E)).expect("a valid push");
    let p = b.positions();
    format!("A ({:+.3}, {:+.3})  B ({:+.3}, {:+.3})", p[0].x, p[0].y, p[1].x, p[1].y)
}

fn main() {
    for (gap, dy) in [(0.0, 0.0), (0.05, 0.0), (0.0, 0.1), (0.05, 0.1), (0.0, 0.2), (0.05, 0.2), (0.1, 0.2)] {
        let dx = ((0.26f64 + gap).powi(2) - dy * dy).sqrt();
        let a = BodySpec::standard_sphere(Point2::new(-0.3, 0.2));
        let b = BodySpec::standard_sphere(Point2::new(-0.3 + dx, 0.2 + dy));
        let balls = [a, b];
        println!("gap {gap:.2}, dy {dy:.2}: B starts at ({:+.3}, {:+.3})", b.position.x, b.position.y);
        println!("  rapier                  {}", ends(RapierBackend::default(), &balls));
        println!("  kinematic (friction)    {}", ends(KinematicBackend::default(), &balls));
        let frictionless = KinematicConfig { friction: 0.0, ..Default::default() };
        println!("  kinematic-frictionless  {}", ends(KinematicBackend::new(frictionless), &balls));
        println!("  kinematic-transfer      {}", ends(KinematicBackend::new(KinematicConfig::transfer()), &balls));
    }
}
