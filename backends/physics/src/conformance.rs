//! The conformance suite every [`Backend`] must pass (feature `conformance`).
//!
//! Each `check_*` function builds fresh backends with `make`, exercises one
//! property of the [`Backend`] contract and panics with a message naming the
//! backend, the scene and the values when the property fails. Use
//! [`run_all`] (default tolerances) or [`Suite::run_all`] from a backend's
//! `tests/`:
//!
//! ```ignore
//! // backends/<name>/tests/conformance.rs
//! fn conformance() {
//!     hal_physics::conformance::run_all(MyBackend::default);
//! }
//! ```
//!
//! Properties: exact read-back after `load`/`set_positions`; invalid specs are
//! rejected and leave the scene unchanged; a push that starts far from all
//! objects and heads away moves nothing; an isolated object moves within 45°
//! of the push direction; two fresh instances given the same calls agree bit
//! for bit; and (proptest over random scenes and push sequences) bodies stay
//! on the table and inside the walls.

use nalgebra::{Point2, Point3, Vector2};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

use crate::{
    standard_push, Backend, BodyShape, BodySpec, Direction, Push, ResetRegion, TableSpec, STANDARD_PUSH_DURATION,
};

/// Tolerances and sizes of the suite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Suite {
    /// Largest displacement (m) accepted for a body that should not move.
    pub motion_tolerance: f64,
    /// How far (m) a body centre may stray past its wall clearance.
    pub wall_tolerance: f64,
    /// Smallest displacement (m) of an isolated pushed object.
    pub min_push_displacement: f64,
    /// Number of proptest cases for the random push-sequence property.
    pub cases: u32,
}

impl Default for Suite {
    fn default() -> Self {
        Suite { motion_tolerance: 1e-3, wall_tolerance: 0.01, min_push_displacement: 0.02, cases: 32 }
    }
}

/// Runs every check with the default [`Suite`].
pub fn run_all<B: Backend>(make: impl Fn() -> B) {
    Suite::default().run_all(make)
}

/// A tiny deterministic U[0, 1) generator (splitmix64), so the suite needs no
/// random-number crate.
pub fn splitmix_u01(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Shapes of a "diverse" test scene: spheres, cubes and cylinders.
pub fn diverse_shapes() -> [BodyShape; 5] {
    [
        BodyShape::Sphere { radius: 0.13 },
        BodyShape::Cube { half_extent: 0.1 },
        BodyShape::Cylinder { radius: 0.11, half_height: 0.12 },
        BodyShape::Cube { half_extent: 0.09 },
        BodyShape::Sphere { radius: 0.1 },
    ]
}

/// A random scene of `shapes` whose footprints are inside the walls of the
/// reference table (reference gap rule, region shrunk by the wall clearance).
pub fn random_scene(shapes: &[BodyShape], seed: u64) -> Vec<BodySpec> {
    let table = TableSpec::default();
    let c = shapes.iter().map(BodyShape::wall_clearance).fold(0.0, f64::max);
    let region =
        ResetRegion { x: (table.x_min + c, table.x_max - c), y: (table.y_min + c, table.y_max - c), min_gap: 0.1 };
    let radii: Vec<f64> = shapes.iter().map(BodyShape::bounding_radius).collect();
    let mut xy = Vec::new();
    region.sample_into(&radii, splitmix_u01(seed), &mut xy);
    shapes.iter().zip(xy).map(|(&s, p)| BodySpec::resting(s, p)).collect()
}

/// Five standard spheres at random valid positions.
pub fn standard_scene(seed: u64) -> Vec<BodySpec> {
    random_scene(&[BodyShape::Sphere { radius: 0.13 }; 5], seed)
}

fn displacement(a: &Point3<f64>, b: &Point3<f64>) -> f64 {
    (b - a).norm()
}

impl Suite {
    /// Runs every check.
    pub fn run_all<B: Backend>(&self, make: impl Fn() -> B) {
        self.check_load_readback(&make);
        self.check_set_positions_exact(&make);
        self.check_invalid_specs(&make);
        self.check_idle_push_moves_nothing(&make);
        self.check_push_direction(&make);
        self.check_determinism(&make);
        self.check_stays_on_table(&make);
    }

    /// After `load`, positions equal the specs' bit for bit, velocities are
    /// zero, and a second `load` replaces the scene.
    pub fn check_load_readback<B: Backend>(&self, make: impl Fn() -> B) {
        let mut b = make();
        let table = TableSpec::default();
        let scene = standard_scene(1);
        b.load(&table, &scene).expect("valid standard scene rejected");
        let name = b.name();
        assert_eq!(b.num_bodies(), 5, "{name}: num_bodies after load");
        for (i, (p, s)) in b.positions().iter().zip(&scene).enumerate() {
            assert_eq!(*p, s.position, "{name}: body {i} position after load");
        }
        assert_eq!(b.velocities().len(), 5, "{name}: velocities().len()");
        assert!(
            b.velocities().iter().all(|v| v.norm() == 0.0),
            "{name}: velocities after load must be zero: {:?}",
            b.velocities()
        );
        let small = &standard_scene(2)[..3];
        b.load(&table, small).expect("valid 3-body scene rejected");
        assert_eq!(b.num_bodies(), 3, "{name}: load must replace the scene");
        assert_eq!(b.positions().len(), 3, "{name}: positions().len()");
    }

    /// `set_positions` then `positions` is exact, also after pushes.
    pub fn check_set_positions_exact<B: Backend>(&self, make: impl Fn() -> B) {
        let mut b = make();
        let table = TableSpec::default();
        let scene = standard_scene(3);
        b.load(&table, &scene).unwrap();
        let name = b.name();
        for seed in 10..15 {
            let target: Vec<Point3<f64>> = standard_scene(seed).iter().map(|s| s.position).collect();
            b.push(&standard_push(b.positions()[0], Direction::E)).unwrap();
            b.set_positions(&target).unwrap_or_else(|e| panic!("{name}: valid set_positions rejected: {e}"));
            assert_eq!(b.positions(), &target[..], "{name}: set_positions read-back");
            assert!(
                b.velocities().iter().all(|v| v.norm() == 0.0),
                "{name}: velocities after set_positions must be zero"
            );
        }
    }

    /// Invalid scenes, positions and pushes are errors and change nothing.
    pub fn check_invalid_specs<B: Backend>(&self, make: impl Fn() -> B) {
        let mut b = make();
        let table = TableSpec::default();
        let good = standard_scene(4);
        b.load(&table, &good).unwrap();
        let name = b.name();
        let mut bad_scenes: Vec<(&str, TableSpec, Vec<BodySpec>)> = Vec::new();
        let mut s = good.clone();
        s[2].position.x = f64::NAN;
        bad_scenes.push(("NaN x", table, s));
        let mut s = good.clone();
        s[1].position.y = 5.0;
        bad_scenes.push(("outside the table", table, s));
        let mut s = good.clone();
        s[3].position = s[0].position;
        bad_scenes.push(("overlapping bodies", table, s));
        let mut s = good.clone();
        s[0].shape = BodyShape::Sphere { radius: -0.1 };
        bad_scenes.push(("negative radius", table, s));
        let mut s = good.clone();
        s[4].mass = 0.0;
        bad_scenes.push(("zero mass", table, s));
        let mut s = good.clone();
        s[4].position.z = 0.0;
        bad_scenes.push(("sunk into the table", table, s));
        let empty = TableSpec { x_min: 1.0, x_max: -1.0, ..table };
        bad_scenes.push(("empty table", empty, good.clone()));
        for (what, t, s) in &bad_scenes {
            assert!(b.load(t, s).is_err(), "{name}: load accepted a scene with {what}");
            assert_eq!(b.num_bodies(), 5, "{name}: failed load ({what}) changed the scene");
        }
        let before: Vec<Point3<f64>> = b.positions().to_vec();
        let mut p = before.clone();
        p.pop();
        assert!(b.set_positions(&p).is_err(), "{name}: set_positions accepted 4 of 5");
        let mut p = before.clone();
        p[1].x = f64::INFINITY;
        assert!(b.set_positions(&p).is_err(), "{name}: set_positions accepted inf");
        let mut p = before.clone();
        p[1] = p[0];
        assert!(b.set_positions(&p).is_err(), "{name}: set_positions accepted overlap");
        let bad_push = Push { duration: f64::NAN, ..Push::default() };
        assert!(b.push(&bad_push).is_err(), "{name}: push accepted NaN duration");
        let bad_push = Push { duration: -1.0, ..Push::default() };
        assert!(b.push(&bad_push).is_err(), "{name}: push accepted a negative duration");
        assert_eq!(b.positions(), &before[..], "{name}: rejected calls moved bodies");
    }

    /// A push that starts far from all objects and heads away moves nothing.
    pub fn check_idle_push_moves_nothing<B: Backend>(&self, make: impl Fn() -> B) {
        let mut b = make();
        let table = TableSpec::default();
        let scene = standard_scene(5);
        b.load(&table, &scene).unwrap();
        let name = b.name();
        let pushes = [
            Push {
                start: Point2::new(0.0, -0.8),
                direction: Vector2::new(0.0, -1.0),
                duration: STANDARD_PUSH_DURATION,
            },
            Push { start: Point2::new(1.0, 0.2), direction: Vector2::new(0.8, 0.8), duration: STANDARD_PUSH_DURATION },
            Push { start: Point2::new(-1.0, 0.2), direction: Vector2::new(-1.0, 0.0), duration: 2.0 },
        ];
        for push in &pushes {
            b.push(push).unwrap();
            for (i, (p, s)) in b.positions().iter().zip(&scene).enumerate() {
                let d = displacement(&s.position, p);
                assert!(
                    d <= self.motion_tolerance,
                    "{name}: body {i} moved {d} m during a push that never reaches it ({push:?})"
                );
            }
        }
    }

    /// An isolated object pushed along each direction moves within 45° of it.
    pub fn check_push_direction<B: Backend>(&self, make: impl Fn() -> B) {
        let table = TableSpec::default();
        let shapes = [
            BodyShape::Sphere { radius: 0.13 },
            BodyShape::Cube { half_extent: 0.1 },
            BodyShape::Cylinder { radius: 0.11, half_height: 0.12 },
        ];
        for shape in shapes {
            let body = BodySpec::resting(shape, Point2::new(0.0, 0.2));
            for dir in Direction::ALL {
                let mut b = make();
                b.load(&table, &[body]).unwrap();
                let name = b.name();
                b.push(&standard_push(body.position, dir)).unwrap();
                let delta = b.positions()[0] - body.position;
                let planar = Vector2::new(delta.x, delta.y);
                let moved = planar.norm();
                assert!(moved >= self.min_push_displacement, "{name}: {shape:?} pushed {dir} moved only {moved} m");
                let cos = planar.dot(&dir.vector()) / (moved * dir.vector().norm());
                assert!(
                    cos > std::f64::consts::FRAC_1_SQRT_2,
                    "{name}: {shape:?} pushed {dir} moved by {planar:?}, {:.1}° off the push direction",
                    cos.clamp(-1.0, 1.0).acos().to_degrees()
                );
            }
        }
    }

    /// Two fresh instances given the same calls agree bit for bit.
    pub fn check_determinism<B: Backend>(&self, make: impl Fn() -> B) {
        let table = TableSpec::default();
        for (seed, shapes) in [(6, [BodyShape::Sphere { radius: 0.13 }; 5]), (7, diverse_shapes())] {
            let scene = random_scene(&shapes, seed);
            let mut a = make();
            let mut b = make();
            a.load(&table, &scene).unwrap();
            b.load(&table, &scene).unwrap();
            let name = a.name();
            let mut u = splitmix_u01(seed);
            for step in 0..12 {
                let k = (u() * 5.0) as usize;
                let d = Direction::ALL[(u() * 8.0) as usize];
                let push = standard_push(a.positions()[k], d);
                a.push(&push).unwrap();
                b.push(&push).unwrap();
                let bits = |x: &[Point3<f64>]| -> Vec<[u64; 3]> {
                    x.iter().map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]).collect()
                };
                assert_eq!(
                    bits(a.positions()),
                    bits(b.positions()),
                    "{name}: two fresh instances diverged after push {step} (seed {seed})"
                );
            }
        }
    }

    /// Proptest: after any sequence of pushes (standard pushes on objects and
    /// grid pushes from the reference 10 × 10 start grid), every body is
    /// finite, on the table and inside the walls.
    pub fn check_stays_on_table<B: Backend>(&self, make: impl Fn() -> B) {
        let table = TableSpec::default();
        let push_strategy = (0usize..5, 0usize..8, proptest::option::of((0u8..10, 0u8..10)));
        let strategy = (any::<u64>(), any::<bool>(), proptest::collection::vec(push_strategy, 1..10));
        let mut runner = TestRunner::new(Config { cases: self.cases, failure_persistence: None, ..Config::default() });
        let result = runner.run(&strategy, |(seed, diverse, pushes)| {
            let shapes = if diverse { diverse_shapes() } else { [BodyShape::Sphere { radius: 0.13 }; 5] };
            let scene = random_scene(&shapes, seed);
            let mut b = make();
            b.load(&table, &scene).unwrap();
            for (step, &(k, d, grid)) in pushes.iter().enumerate() {
                let dir = Direction::ALL[d];
                let push = match grid {
                    None => standard_push(b.positions()[k], dir),
                    Some((i, j)) => Push {
                        start: Point2::new(-0.7 + 0.14 * i as f64, -0.35 + 0.12 * j as f64),
                        direction: dir.vector(),
                        duration: STANDARD_PUSH_DURATION,
                    },
                };
                b.push(&push).unwrap();
                for (i, (p, s)) in b.positions().iter().zip(&scene).enumerate() {
                    let c = s.shape.wall_clearance() - self.wall_tolerance;
                    let rest = s.shape.resting_height();
                    let ok = p.x.is_finite()
                        && p.y.is_finite()
                        && p.z.is_finite()
                        && p.x >= table.x_min + c
                        && p.x <= table.x_max - c
                        && p.y >= table.y_min + c
                        && p.y <= table.y_max - c
                        && p.z >= -self.wall_tolerance
                        && p.z <= rest + 0.05;
                    prop_assert!(
                        ok,
                        "{}: after push {} ({:?}) body {} ({:?}) left the table: {:?}",
                        b.name(),
                        step,
                        push,
                        i,
                        s.shape,
                        p
                    );
                }
            }
            Ok(())
        });
        if let Err(e) = result {
            panic!("stays-on-table property failed: {e}");
        }
    }
}
