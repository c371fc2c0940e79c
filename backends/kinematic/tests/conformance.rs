//! The shared conformance suite plus model-specific tests for the kinematic backend.

use hal_kinematic::{KinematicBackend, KinematicConfig};
use hal_physics::{conformance, standard_push, Backend, BodySpec, Direction, TableSpec};
use nalgebra::Point2;

#[test]
fn shared_conformance_suite() {
    conformance::Suite { motion_tolerance: 0.0, wall_tolerance: 1e-12, cases: 256, ..Default::default() }
        .run_all(KinematicBackend::default);
}

#[test]
fn chain_of_three_touching_balls_moves_the_last() {
    let r = 0.13;
    let balls: Vec<BodySpec> =
        (0..3).map(|i| BodySpec::sphere(r, Point2::new(-0.3 + 2.0 * r * i as f64, 0.2))).collect();
    let mut b = KinematicBackend::default();
    b.load(&TableSpec::default(), &balls).unwrap();
    b.push(&standard_push(balls[0].position, Direction::E)).unwrap();
    let p = b.positions();
    assert_eq!(p[0], balls[0].position, "first ball must stay in contact");
    assert_eq!(p[1], balls[1].position, "middle ball must stay");
    assert!((p[2].x - (balls[2].position.x + 0.22)).abs() < 1e-12, "{:?}", p[2]);
    assert_eq!(p[2].y, balls[2].position.y);
}

#[test]
fn gap_then_contact_splits_the_travel() {
    // Ball 1 sits 0.05 beyond contact with ball 0: ball 0 slides 0.05, ball 1 the rest.
    let balls = [BodySpec::standard_sphere(Point2::new(-0.2, 0.2)), BodySpec::standard_sphere(Point2::new(0.11, 0.2))];
    let mut b = KinematicBackend::default();
    b.load(&TableSpec::default(), &balls).unwrap();
    b.push(&standard_push(balls[0].position, Direction::E)).unwrap();
    let p = b.positions();
    assert!((p[0].x + 0.15).abs() < 1e-12, "{:?}", p[0]);
    assert!((p[1].x - 0.28).abs() < 1e-12, "{:?}", p[1]);
}

#[test]
fn walls_stop_bodies() {
    let table = TableSpec::default();
    let ball = BodySpec::standard_sphere(Point2::new(0.4, 0.3));
    let mut b = KinematicBackend::default();
    b.load(&table, &[ball]).unwrap();
    b.push(&standard_push(ball.position, Direction::NE)).unwrap();
    let p = b.positions()[0];
    assert!((p.x - (table.x_max - 0.13)).abs() < 1e-12, "stopped at the right wall: {p:?}");
    assert!((p.y - (0.3 + (0.47 - 0.4))).abs() < 1e-12, "stopped after the same travel in y: {p:?}");
    assert!(p.y <= table.y_max - 0.13);
    // Pushing further into the corner changes nothing.
    let q = b.positions()[0];
    b.push(&standard_push(q, Direction::E)).unwrap();
    assert_eq!(b.positions()[0], q);
}

#[test]
fn diagonal_pushes_travel_further_and_speed_scales() {
    let ball = BodySpec::standard_sphere(Point2::new(0.0, 0.2));
    let mut b = KinematicBackend::default();
    b.load(&TableSpec::default(), &[ball]).unwrap();
    b.push(&standard_push(ball.position, Direction::SW)).unwrap();
    let d = (b.positions()[0] - ball.position).norm();
    assert!((d - 0.22 * 0.8 * 2f64.sqrt()).abs() < 1e-12, "{d}");

    let mut fast = KinematicBackend::new(KinematicConfig { pusher_speed: 1.0, ..Default::default() });
    fast.load(&TableSpec::default(), &[ball]).unwrap();
    fast.push(&standard_push(ball.position, Direction::W)).unwrap();
    assert!((fast.positions()[0].x + 0.4).abs() < 1e-12);
}

#[test]
fn pusher_sweep_reaches_a_distant_body() {
    // The pusher starts 0.1 m short of contact: the ball moves 0.22 − 0.1.
    let ball = BodySpec::standard_sphere(Point2::new(0.0, 0.2));
    let mut b = KinematicBackend::default();
    b.load(&TableSpec::default(), &[ball]).unwrap();
    let mut push = standard_push(ball.position, Direction::N);
    push.start.y = 0.2 - 0.18 - 0.1;
    b.push(&push).unwrap();
    assert!((b.positions()[0].y - 0.32).abs() < 1e-12, "{:?}", b.positions()[0]);
}
