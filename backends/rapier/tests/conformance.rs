//! The shared conformance suite plus rapier-specific tests.

use hal_physics::{conformance, standard_push, Backend, BodySpec, Direction, TableSpec};
use hal_rapier::RapierBackend;
use nalgebra::Point2;

#[test]
fn shared_conformance_suite() {
    conformance::run_all(RapierBackend::default);
}

#[test]
fn pushed_ball_hits_and_moves_a_neighbour() {
    let balls = [BodySpec::standard_sphere(Point2::new(-0.2, 0.2)), BodySpec::standard_sphere(Point2::new(0.07, 0.2))];
    let mut b = RapierBackend::default();
    b.load(&TableSpec::default(), &balls).unwrap();
    b.push(&standard_push(balls[0].position, Direction::E)).unwrap();
    let p = b.positions();
    assert!(p[1].x > balls[1].position.x + 0.02, "neighbour not moved: {p:?}");
}

#[test]
fn walls_stop_bodies_but_not_the_pusher() {
    let table = TableSpec::default();
    let ball = BodySpec::standard_sphere(Point2::new(0.45, 0.2));
    let mut b = RapierBackend::default();
    b.load(&table, &[ball]).unwrap();
    for _ in 0..3 {
        let p = b.positions()[0];
        b.push(&standard_push(p, Direction::E)).unwrap();
    }
    let p = b.positions()[0];
    assert!(p.x <= table.x_max - 0.13 + 0.005, "ball went through the wall: {p:?}");
    assert!(p.x >= table.x_max - 0.13 - 0.02, "ball did not reach the wall: {p:?}");
    // A push that starts outside the walls still reaches a ball near them.
    let mut b = RapierBackend::default();
    let ball = BodySpec::standard_sphere(Point2::new(-0.45, 0.2));
    b.load(&table, &[ball]).unwrap();
    let mut push = standard_push(ball.position, Direction::E);
    push.start.x = -0.7;
    b.push(&push).unwrap();
    assert!(b.positions()[0].x > ball.position.x + 0.02, "{:?}", b.positions()[0]);
}

#[test]
fn bodies_come_to_rest_on_the_table() {
    let mut b = RapierBackend::default();
    let ball = BodySpec::standard_sphere(Point2::new(0.0, 0.2));
    b.load(&TableSpec::default(), &[ball]).unwrap();
    b.push(&standard_push(ball.position, Direction::N)).unwrap();
    let p = b.positions()[0];
    assert!((p.z - 0.13).abs() < 1e-3, "ball is not resting: {p:?}");
    assert!(b.velocities()[0].norm() < 0.01, "{:?}", b.velocities()[0]);
    // Read-back positions are valid set_positions input.
    let ps = b.positions().to_vec();
    b.set_positions(&ps).unwrap();
}
