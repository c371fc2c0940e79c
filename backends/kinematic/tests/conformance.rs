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
fn shared_conformance_suite_frictionless_drive() {
    conformance::Suite { motion_tolerance: 0.0, wall_tolerance: 1e-12, cases: 256, ..Default::default() }
        .run_all(|| KinematicBackend::new(KinematicConfig { friction: 0.0, ..Default::default() }));
}

#[test]
fn shared_conformance_suite_transfer_model() {
    conformance::Suite { motion_tolerance: 0.0, wall_tolerance: 1e-12, cases: 256, ..Default::default() }
        .run_all(transfer);
}

fn transfer() -> KinematicBackend {
    KinematicBackend::new(KinematicConfig::transfer())
}

// ---- The drive model (the default) ----

/// Where a lone standard sphere ends under a cardinal push with the defaults:
/// the pusher's 0.03 start overlap, 0.44 m/s for 0.4 s, and a coast of 0.08 · 0.44².
const FREE_CARDINAL: f64 = 0.03 + 0.176 + 0.08 * 0.44 * 0.44;

fn overlaps(b: &KinematicBackend) -> f64 {
    let p = b.positions();
    let mut worst = 0.0f64;
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            let reach = b.bodies()[i].shape.bounding_radius() + b.bodies()[j].shape.bounding_radius();
            worst = worst.max(reach - ((p[i].x - p[j].x).powi(2) + (p[i].y - p[j].y).powi(2)).sqrt());
        }
    }
    worst
}

#[test]
fn drive_lone_sphere_moves_the_start_overlap_plus_the_drive_plus_the_coast() {
    let ball = BodySpec::standard_sphere(Point2::new(-0.1, 0.2));
    let mut b = KinematicBackend::default();
    b.load(&TableSpec::default(), &[ball]).unwrap();
    b.push(&standard_push(ball.position, Direction::E)).unwrap();
    let p = b.positions()[0];
    assert!((p.x - (-0.1 + FREE_CARDINAL)).abs() < 1e-9, "{p:?}");
    assert_eq!(p.y, 0.2, "a head-on push stays on its line");
    assert_eq!(b.velocities()[0].norm(), 0.0, "pushes end at rest");
}

#[test]
fn drive_pushes_a_train_of_touching_balls_together() {
    // Unlike the transfer model, the pusher keeps driving the first ball, so all three move.
    let r = 0.13;
    let balls: Vec<BodySpec> =
        (0..3).map(|i| BodySpec::sphere(r, Point2::new(-0.45 + 2.0 * r * i as f64, 0.2))).collect();
    let mut b = KinematicBackend::default();
    b.load(&TableSpec::default(), &balls).unwrap();
    b.push(&standard_push(balls[0].position, Direction::E)).unwrap();
    for (i, (p, s)) in b.positions().iter().zip(&balls).enumerate() {
        assert!((p.x - s.position.x - FREE_CARDINAL).abs() < 1e-6, "ball {i}: {p:?}");
        assert!((p.y - 0.2).abs() < 1e-9, "ball {i}: {p:?}");
    }
    assert!(overlaps(&b) < 1e-6);
}

/// A ball at (−0.3, 0.2) pushed east (default backend) into a touching ball `dy` north of its line.
fn glancing_push(dy: f64) -> (KinematicBackend, [BodySpec; 2]) {
    let dx = (0.26f64 * 0.26 - dy * dy).sqrt();
    let balls = [
        BodySpec::standard_sphere(Point2::new(-0.3, 0.2)),
        BodySpec::standard_sphere(Point2::new(-0.3 + dx, 0.2 + dy)),
    ];
    let mut b = KinematicBackend::default();
    b.load(&TableSpec::default(), &balls).unwrap();
    b.push(&standard_push(balls[0].position, Direction::E)).unwrap();
    (b, balls)
}

#[test]
fn drive_with_friction_carries_a_glancing_ball_along_while_the_contact_sticks() {
    // Contact normal 22.6° off the push (tan 0.42 < μ 0.5): the hit ball is carried east.
    let (b, balls) = glancing_push(0.1);
    let p = b.positions();
    assert_eq!(p[0].y, 0.2, "the pushed ball keeps its course");
    // (the coast hands a little travel on along the line of centres: 1 mm)
    assert!((p[1].y - 0.3).abs() < 2e-3, "the carried ball keeps its line: {:?}", p[1]);
    assert!(p[1].x - balls[1].position.x > 0.15, "and is carried east: {:?}", p[1]);
    assert!(overlaps(&b) < 1e-6);
}

#[test]
fn drive_with_friction_sends_a_ball_off_along_the_friction_cone_when_it_slips() {
    // Contact normal 50° off the push (tan 1.19 > μ 0.5): the hit ball slips north-east.
    let (b, balls) = glancing_push(0.2);
    let (dx, dy) = (balls[1].position.x - balls[0].position.x, balls[1].position.y - balls[0].position.y);
    let p = b.positions();
    assert_eq!(p[0].y, 0.2, "the pushed ball keeps its course");
    let (mx, my) = (p[1].x - balls[1].position.x, p[1].y - balls[1].position.y);
    assert!(mx > 0.02 && my > 0.02, "pushed north-east: {mx} {my}");
    // Sliding along the cone's edge: the direction is between the normal and the push.
    let normal_angle = dy.atan2(dx);
    assert!(my.atan2(mx) < normal_angle, "turned towards the push by friction: {mx} {my}");
    assert!(overlaps(&b) < 1e-6);
}

#[test]
fn drive_without_friction_off_centre_contact_deflects_both_balls() {
    // The second ball sits ahead and 0.1 to the north of the pushed ball's line.
    let balls = [BodySpec::standard_sphere(Point2::new(-0.3, 0.2)), BodySpec::standard_sphere(Point2::new(-0.05, 0.3))];
    let mut b = KinematicBackend::new(KinematicConfig { friction: 0.0, ..Default::default() });
    b.load(&TableSpec::default(), &balls).unwrap();
    b.push(&standard_push(balls[0].position, Direction::E)).unwrap();
    let p = b.positions();
    assert!(p[1].x > -0.05 + 0.01 && p[1].y > 0.3 + 0.01, "hit ball pushed east and north: {:?}", p[1]);
    assert!(p[0].y < 0.2 - 0.001, "pushed ball slides off to the south: {:?}", p[0]);
    assert!(p[0].x > -0.3 + 0.1, "pushed ball keeps going: {:?}", p[0]);
    assert!(overlaps(&b) < 1e-6);
}

#[test]
fn drive_ball_pinned_against_a_wall_stops_the_pusher() {
    let table = TableSpec::default();
    let ball = BodySpec::standard_sphere(Point2::new(table.x_max - 0.13, 0.2));
    let mut b = KinematicBackend::default();
    b.load(&table, &[ball]).unwrap();
    b.push(&standard_push(ball.position, Direction::E)).unwrap();
    assert_eq!(b.positions()[0], ball.position);
    // Pushed north-east, it slides north along the wall instead (and, once the
    // pusher passes its centre, a little off the wall).
    b.push(&standard_push(ball.position, Direction::NE)).unwrap();
    let p = b.positions()[0];
    assert!(p.x <= table.x_max - 0.13 && p.x > table.x_max - 0.13 - 0.01, "{p:?}");
    assert!(p.y > 0.2 + 0.1, "{p:?}");
}

#[test]
fn drive_ball_squeezed_between_a_ball_and_a_wall_leaves_no_overlap() {
    let table = TableSpec::default();
    let balls = [
        BodySpec::standard_sphere(Point2::new(table.x_max - 0.13, 0.2)),
        BodySpec::standard_sphere(Point2::new(table.x_max - 0.13 - 0.28, 0.2)),
    ];
    let mut b = KinematicBackend::default();
    b.load(&table, &balls).unwrap();
    b.push(&standard_push(balls[1].position, Direction::E)).unwrap();
    let p = b.positions();
    assert_eq!(p[0], balls[0].position, "the walled ball cannot move");
    assert!(p[1].x > balls[1].position.x && p[1].x <= balls[1].position.x + 0.02 + 1e-6, "{:?}", p[1]);
    assert!(overlaps(&b) < 1e-6, "{}", overlaps(&b));
}

#[test]
fn drive_random_pushes_leave_no_overlaps() {
    for friction in [0.5, 0.0] {
        random_pushes_leave_no_overlaps(KinematicConfig { friction, ..Default::default() });
    }
}

fn random_pushes_leave_no_overlaps(config: KinematicConfig) {
    let mut b = KinematicBackend::new(config);
    let mut worst = 0.0f64;
    for seed in 0..200 {
        let scene = conformance::standard_scene(seed);
        b.load(&TableSpec::default(), &scene).unwrap();
        let mut u = conformance::splitmix_u01(seed + 1000);
        for _ in 0..20 {
            let k = (u() * 5.0) as usize;
            let d = Direction::ALL[(u() * 8.0) as usize];
            b.push(&standard_push(b.positions()[k], d)).unwrap();
            worst = worst.max(overlaps(&b));
        }
    }
    // The relaxation stops short of exact; the worst case is a ball pushed into a
    // column of balls packed against two walls (0.7 mm with friction, seed 83).
    assert!(worst < 1e-3, "{config:?}: worst overlap after a push: {worst} m");
}

// ---- The transfer model ----

#[test]
fn transfer_chain_of_three_touching_balls_moves_the_last() {
    let r = 0.13;
    let balls: Vec<BodySpec> =
        (0..3).map(|i| BodySpec::sphere(r, Point2::new(-0.3 + 2.0 * r * i as f64, 0.2))).collect();
    let mut b = transfer();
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
    let mut b = transfer();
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
    let mut b = transfer();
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
    let mut b = transfer();
    b.load(&TableSpec::default(), &[ball]).unwrap();
    b.push(&standard_push(ball.position, Direction::SW)).unwrap();
    let d = (b.positions()[0] - ball.position).norm();
    assert!((d - 0.22 * 0.8 * 2f64.sqrt()).abs() < 1e-12, "{d}");

    let mut fast = KinematicBackend::new(KinematicConfig { pusher_speed: 1.0, ..KinematicConfig::transfer() });
    fast.load(&TableSpec::default(), &[ball]).unwrap();
    fast.push(&standard_push(ball.position, Direction::W)).unwrap();
    assert!((fast.positions()[0].x + 0.4).abs() < 1e-12);
}

#[test]
fn pusher_sweep_reaches_a_distant_body() {
    // The pusher starts 0.1 m short of contact: the ball moves 0.22 − 0.1.
    let ball = BodySpec::standard_sphere(Point2::new(0.0, 0.2));
    let mut b = transfer();
    b.load(&TableSpec::default(), &[ball]).unwrap();
    let mut push = standard_push(ball.position, Direction::N);
    push.start.y = 0.2 - 0.18 - 0.1;
    b.push(&push).unwrap();
    assert!((b.positions()[0].y - 0.32).abs() < 1e-12, "{:?}", b.positions()[0]);
}

// ---- The model's exact output ----

/// FNV-1a over the bits of every position after every push of 200 scenes × 20
/// random pushes: speed work on the model must leave this unchanged.
fn rollout_fingerprint(config: KinematicConfig) -> u64 {
    let mut b = KinematicBackend::new(config);
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for seed in 0..200 {
        b.load(&TableSpec::default(), &conformance::standard_scene(seed)).unwrap();
        let mut u = conformance::splitmix_u01(seed + 2000);
        for _ in 0..20 {
            let k = (u() * 5.0) as usize;
            let d = Direction::ALL[(u() * 8.0) as usize];
            b.push(&standard_push(b.positions()[k], d)).unwrap();
            for p in b.positions() {
                for v in [p.x, p.y, p.z] {
                    h = (h ^ v.to_bits()).wrapping_mul(0x100_0000_01b3);
                }
            }
        }
    }
    h
}

#[test]
fn the_models_output_is_pinned_bit_for_bit() {
    let got = [
        rollout_fingerprint(KinematicConfig::default()),
        rollout_fingerprint(KinematicConfig { friction: 0.0, ..Default::default() }),
        rollout_fingerprint(KinematicConfig::transfer()),
    ];
    // pinned on the model as of 2026-12-22 (before and after the relaxation's early end)
    assert_eq!(
        got,
        [0x233e_d544_7499_7162, 0xcd42_0655_770b_7019, 0x5948_c712_7e8a_b6a1],
        "a change of the model's output (intended? then pin the new values)"
    );
}
