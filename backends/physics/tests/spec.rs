//! Directions, the standard push and spec validation.

use hal_physics::{standard_push, validate_scene, BodySpec, Direction, PhysicsError, ResetRegion, TableSpec};
use nalgebra::{Point2, Vector2};

#[test]
fn directions_round_trip_in_reference_order() {
    let names = ["E", "N", "W", "S", "NE", "NW", "SE", "SW"];
    for (i, d) in Direction::ALL.iter().enumerate() {
        assert_eq!(d.index(), i);
        assert_eq!(Direction::from_index(i), Some(*d));
        assert_eq!(d.to_string(), names[i]);
        assert_eq!(names[i].parse::<Direction>().unwrap(), *d);
        assert_eq!(names[i].to_lowercase().parse::<Direction>().unwrap(), *d);
    }
    assert_eq!("north-east".parse::<Direction>().unwrap(), Direction::NE);
    assert!("up".parse::<Direction>().is_err());
    assert_eq!(Direction::SW.vector(), Vector2::new(-0.8, -0.8));
}

#[test]
fn standard_push_starts_behind_the_object() {
    let ball = BodySpec::standard_sphere(Point2::new(0.1, 0.2));
    let p = standard_push(ball.position, Direction::NW);
    assert!((p.start - Point2::new(0.1 + 0.12, 0.2 - 0.12)).norm() < 1e-12);
    assert_eq!(p.direction, Vector2::new(-0.8, 0.8));
    assert_eq!(p.duration, 0.4);
}

#[test]
fn errors_name_the_body_and_value() {
    let t = TableSpec::default();
    let mut b =
        vec![BodySpec::standard_sphere(Point2::new(0.0, 0.0)), BodySpec::standard_sphere(Point2::new(0.3, 0.0))];
    assert_eq!(validate_scene(&t, &b), Ok(()));
    b[1].position.x = 0.1;
    let e = validate_scene(&t, &b).unwrap_err();
    assert!(matches!(e, PhysicsError::Overlap { a: 0, b: 1, .. }), "{e}");
    assert!(e.to_string().contains("bodies 0 and 1 overlap"), "{e}");
    b[1].position.x = 0.9;
    let e = validate_scene(&t, &b).unwrap_err();
    assert!(e.to_string().starts_with("body 1: centre (0.9, 0)"), "{e}");
    b[1].position.x = f64::NAN;
    let e = validate_scene(&t, &b).unwrap_err();
    assert_eq!(e.to_string(), "body 1: position.x must be finite, got NaN");
}

#[test]
fn reset_region_keeps_the_gap() {
    let mut state = 1u64;
    let mut u01 = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut out = Vec::new();
    for _ in 0..100 {
        ResetRegion::default().sample_into(&[0.13; 5], &mut u01, &mut out);
        assert_eq!(out.len(), 5);
        for i in 0..5 {
            assert!(out[i].x >= -0.5 && out[i].x <= 0.5 && out[i].y >= -0.3 && out[i].y <= 0.5);
            for j in 0..i {
                assert!((out[i] - out[j]).norm() >= 0.36 - 1e-12);
            }
        }
    }
}
