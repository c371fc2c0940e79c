//! Body, table, pusher and push specifications, and their validation.
//!
//! Units: metres, kilograms, seconds. The table plane is `z = 0`; a body's
//! `position` is the centre of its shape, so a body resting on the table has
//! `position.z == shape.resting_height()` (a sphere of radius 0.13 sits at
//! `z = 0.13`, as in the reference CLEVR-Robot environment).

use nalgebra::{Point2, Point3, Vector2};

use crate::PhysicsError;

/// Radius of the five spheres of the standard setting (m).
pub const STANDARD_SPHERE_RADIUS: f64 = 0.13;

/// Penetration (m) tolerated between two bodies' footprints when validating
/// positions: contact solvers leave bodies overlapping by a fraction of a
/// millimetre, and rounding puts touching bodies a hair inside each other.
pub const CONTACT_TOLERANCE: f64 = 5e-3;

/// If the footprints of shapes `a` (at the origin) and `b` (at `(dx, dy)`)
/// overlap by more than [`CONTACT_TOLERANCE`], the smallest allowed centre
/// distance along that line (m). Cubes are axis-aligned squares.
fn footprint_overlap(a: &BodyShape, b: &BodyShape, dx: f64, dy: f64) -> Option<f64> {
    let half = |s: &BodyShape| match *s {
        BodyShape::Cube { half_extent } => Some(half_extent),
        _ => None,
    };
    let d = (dx * dx + dy * dy).sqrt();
    match (half(a), half(b)) {
        (None, None) => {
            let min = a.bounding_radius() + b.bounding_radius();
            (d < min - CONTACT_TOLERANCE).then_some(min)
        }
        (Some(h1), Some(h2)) => {
            let reach = h1 + h2 - CONTACT_TOLERANCE;
            let m = dx.abs().max(dy.abs());
            // the centre distance at which the squares would touch along this line
            (m < reach).then(|| if m > 0.0 { d * (h1 + h2) / m } else { h1 + h2 })
        }
        (Some(h), None) | (None, Some(h)) => {
            let r = if half(a).is_some() { b.bounding_radius() } else { a.bounding_radius() };
            // distance from the disc centre to the square
            let ex = (dx.abs() - h).max(0.0);
            let ey = (dy.abs() - h).max(0.0);
            let gap = (ex * ex + ey * ey).sqrt();
            (gap < r - CONTACT_TOLERANCE).then_some(d + (r - gap))
        }
    }
}

/// Tolerance (m) on a body's centre height when validating a spec.
pub const RESTING_TOLERANCE: f64 = 1e-3;

/// The shape of a body. Cubes are axis-aligned and cylinders stand upright
/// (axis along +z) when loaded or teleported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BodyShape {
    /// A ball.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// A cube.
    Cube {
        /// Half the edge length (m).
        half_extent: f64,
    },
    /// An upright cylinder.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Half the height (m).
        half_height: f64,
    },
}

impl BodyShape {
    /// Centre height (m) at which the shape rests on the table plane `z = 0`:
    /// the radius of a sphere, the half extent of a cube, the half height of a cylinder.
    pub fn resting_height(&self) -> f64 {
        match *self {
            BodyShape::Sphere { radius } => radius,
            BodyShape::Cube { half_extent } => half_extent,
            BodyShape::Cylinder { half_height, .. } => half_height,
        }
    }

    /// Radius (m) of the smallest disc in the table plane, centred on the body,
    /// that contains its footprint in any orientation about z (a cube's is
    /// `half_extent·√2`). Used for the overlap check and for body–body contact
    /// in the kinematic backend.
    pub fn bounding_radius(&self) -> f64 {
        match *self {
            BodyShape::Sphere { radius } => radius,
            BodyShape::Cube { half_extent } => half_extent * std::f64::consts::SQRT_2,
            BodyShape::Cylinder { radius, .. } => radius,
        }
    }

    /// Half-width (m) of the axis-aligned footprint along x or y: how close the
    /// centre can come to a wall (the radius, or the cube's half extent).
    pub fn wall_clearance(&self) -> f64 {
        match *self {
            BodyShape::Sphere { radius } => radius,
            BodyShape::Cube { half_extent } => half_extent,
            BodyShape::Cylinder { radius, .. } => radius,
        }
    }
}

/// One body of a scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodySpec {
    /// The shape.
    pub shape: BodyShape,
    /// Centre of the shape (m); `z` must be `shape.resting_height()`.
    pub position: Point3<f64>,
    /// Mass (kg), > 0. Used by dynamic backends; the kinematic backend ignores it.
    pub mass: f64,
    /// Coulomb friction coefficient, ≥ 0. Used by dynamic backends.
    pub friction: f64,
}

impl BodySpec {
    /// Default mass (kg) of the helper constructors.
    pub const DEFAULT_MASS: f64 = 1.0;
    /// Default friction coefficient of the helper constructors.
    pub const DEFAULT_FRICTION: f64 = 0.5;

    /// A body of `shape` resting on the table at planar position `xy`, with the
    /// default mass and friction.
    pub fn resting(shape: BodyShape, xy: Point2<f64>) -> Self {
        BodySpec {
            shape,
            position: Point3::new(xy.x, xy.y, shape.resting_height()),
            mass: Self::DEFAULT_MASS,
            friction: Self::DEFAULT_FRICTION,
        }
    }

    /// A sphere of `radius` resting at `xy`.
    pub fn sphere(radius: f64, xy: Point2<f64>) -> Self {
        Self::resting(BodyShape::Sphere { radius }, xy)
    }

    /// A cube of `half_extent` resting at `xy`.
    pub fn cube(half_extent: f64, xy: Point2<f64>) -> Self {
        Self::resting(BodyShape::Cube { half_extent }, xy)
    }

    /// An upright cylinder resting at `xy`.
    pub fn cylinder(radius: f64, half_height: f64, xy: Point2<f64>) -> Self {
        Self::resting(BodyShape::Cylinder { radius, half_height }, xy)
    }

    /// A standard-setting sphere (radius 0.13) resting at `xy`.
    pub fn standard_sphere(xy: Point2<f64>) -> Self {
        Self::sphere(STANDARD_SPHERE_RADIUS, xy)
    }
}

/// The table: a plane at `z = 0` bounded by four walls at these coordinates (m).
/// Walls stop bodies but not the pusher.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableSpec {
    /// Left wall (m).
    pub x_min: f64,
    /// Right wall (m).
    pub x_max: f64,
    /// Back wall (m).
    pub y_min: f64,
    /// Front wall (m).
    pub y_max: f64,
}

impl Default for TableSpec {
    /// The reference table: x in [−0.6, 0.6], y in [−0.3, 0.7].
    fn default() -> Self {
        TableSpec { x_min: -0.6, x_max: 0.6, y_min: -0.3, y_max: 0.7 }
    }
}

impl TableSpec {
    /// Checks that the bounds are finite and the rectangle is not empty.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        let v = [self.x_min, self.x_max, self.y_min, self.y_max];
        if v.iter().any(|x| !x.is_finite()) || self.x_min >= self.x_max || self.y_min >= self.y_max {
            return Err(PhysicsError::BadTable(format!(
                "need finite x_min < x_max and y_min < y_max, got x in [{}, {}], y in [{}, {}]",
                self.x_min, self.x_max, self.y_min, self.y_max
            )));
        }
        Ok(())
    }
}

/// The pusher: a sphere that collides with bodies only (not the table or walls).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PusherSpec {
    /// Radius (m); reference 0.05.
    pub radius: f64,
}

impl Default for PusherSpec {
    /// The reference pusher, radius 0.05.
    fn default() -> Self {
        PusherSpec { radius: 0.05 }
    }
}

/// One push: teleport the pusher to `start`, drive it along `direction` for
/// `duration`, then park it. The backend decides the speed (see its docs);
/// `direction` is not required to be a unit vector (reference diagonals have
/// length ≈ 1.131) and its length scales the push.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Push {
    /// Start of the pusher centre in the table plane (m).
    pub start: Point2<f64>,
    /// Direction of motion (dimensionless; see [`Direction`](crate::Direction)).
    pub direction: Vector2<f64>,
    /// How long the pusher is driven (s of simulated time); reference 0.4.
    pub duration: f64,
}

impl Default for Push {
    /// A push from the table origin towards E (+x) for the reference 0.4 s.
    fn default() -> Self {
        Push { start: Point2::origin(), direction: Vector2::new(1.0, 0.0), duration: crate::STANDARD_PUSH_DURATION }
    }
}

impl Push {
    /// Checks that every field is finite and the duration is ≥ 0.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        let fields = [
            ("start.x", self.start.x),
            ("start.y", self.start.y),
            ("direction.x", self.direction.x),
            ("direction.y", self.direction.y),
            ("duration", self.duration),
        ];
        for (field, value) in fields {
            if !value.is_finite() {
                return Err(PhysicsError::BadPush { field, requirement: "must be finite", value });
            }
        }
        if self.duration < 0.0 {
            return Err(PhysicsError::BadPush { field: "duration", requirement: "must be >= 0", value: self.duration });
        }
        Ok(())
    }
}

fn check_finite(body: usize, field: &'static str, value: f64) -> Result<(), PhysicsError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(PhysicsError::NonFinite { body, field, value })
    }
}

fn check_positive(body: usize, field: &'static str, value: f64) -> Result<(), PhysicsError> {
    check_finite(body, field, value)?;
    if value > 0.0 {
        Ok(())
    } else {
        Err(PhysicsError::OutOfRange { body, field, requirement: "> 0", value })
    }
}

/// Validates a whole scene: the table, every body's shape, mass and friction,
/// and the positions (see [`validate_positions`]).
pub fn validate_scene(table: &TableSpec, bodies: &[BodySpec]) -> Result<(), PhysicsError> {
    table.validate()?;
    for (i, b) in bodies.iter().enumerate() {
        match b.shape {
            BodyShape::Sphere { radius } => check_positive(i, "radius", radius)?,
            BodyShape::Cube { half_extent } => check_positive(i, "half_extent", half_extent)?,
            BodyShape::Cylinder { radius, half_height } => {
                check_positive(i, "radius", radius)?;
                check_positive(i, "half_height", half_height)?;
            }
        }
        check_positive(i, "mass", b.mass)?;
        check_finite(i, "friction", b.friction)?;
        if b.friction < 0.0 {
            return Err(PhysicsError::OutOfRange {
                body: i,
                field: "friction",
                requirement: ">= 0",
                value: b.friction,
            });
        }
    }
    validate_positions(table, bodies, bodies.iter().map(|b| b.position))
}

/// Validates positions for `bodies` (their shapes; their own positions are
/// ignored): one per body, finite, centre inside the table rectangle, centre
/// height within [`RESTING_TOLERANCE`] of the resting height, and footprints
/// not overlapping by more than [`CONTACT_TOLERANCE`]. Footprints are exact
/// for axis-aligned cubes (squares), spheres and cylinders (discs), so any
/// state a push leaves behind — bodies in contact, cubes face to face — can be
/// set again (planners try a push and take it back with `set_positions`).
///
/// A body whose centre is on the table but whose footprint crosses a wall is
/// accepted: the reference reset region lets sphere centres reach the wall
/// lines (e.g. y = −0.3). Backends push such a body back inside when it moves.
pub fn validate_positions(
    table: &TableSpec,
    bodies: &[BodySpec],
    positions: impl ExactSizeIterator<Item = Point3<f64>> + Clone,
) -> Result<(), PhysicsError> {
    if positions.len() != bodies.len() {
        return Err(PhysicsError::WrongCount { expected: bodies.len(), got: positions.len() });
    }
    for (i, (b, p)) in bodies.iter().zip(positions.clone()).enumerate() {
        check_finite(i, "position.x", p.x)?;
        check_finite(i, "position.y", p.y)?;
        check_finite(i, "position.z", p.z)?;
        if p.x < table.x_min || p.x > table.x_max || p.y < table.y_min || p.y > table.y_max {
            return Err(PhysicsError::OutsideTable {
                body: i,
                x: p.x,
                y: p.y,
                x_min: table.x_min,
                x_max: table.x_max,
                y_min: table.y_min,
                y_max: table.y_max,
            });
        }
        let expected = b.shape.resting_height();
        if (p.z - expected).abs() > RESTING_TOLERANCE {
            return Err(PhysicsError::NotResting { body: i, z: p.z, expected });
        }
    }
    for (i, (bi, pi)) in bodies.iter().zip(positions.clone()).enumerate() {
        for (j, (bj, pj)) in bodies.iter().zip(positions.clone()).enumerate().skip(i + 1) {
            let (dx, dy) = (pj.x - pi.x, pj.y - pi.y);
            let distance = (dx * dx + dy * dy).sqrt();
            if let Some(min_distance) = footprint_overlap(&bi.shape, &bj.shape, dx, dy) {
                return Err(PhysicsError::Overlap { a: i, b: j, distance, min_distance });
            }
        }
    }
    Ok(())
}

/// The reference reset rule: centres uniform in a rectangle, with a minimum
/// surface gap between every two bodies, resampled until valid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResetRegion {
    /// Range of centre x (m); reference [−0.5, 0.5].
    pub x: (f64, f64),
    /// Range of centre y (m); reference [−0.3, 0.5].
    pub y: (f64, f64),
    /// Minimum gap (m) between bounding discs; reference 0.1.
    pub min_gap: f64,
}

impl Default for ResetRegion {
    fn default() -> Self {
        ResetRegion { x: (-0.5, 0.5), y: (-0.3, 0.5), min_gap: 0.1 }
    }
}

impl ResetRegion {
    /// Samples planar centres for bodies with the given bounding radii.
    /// `u01` must return uniform samples in [0, 1) (e.g. `|| rng.gen()`), so this
    /// crate needs no random-number dependency. Each body is resampled until it
    /// keeps the gap to the bodies placed before it; after 1000 failures the
    /// whole scene is restarted. Writes into `out` (cleared first).
    pub fn sample_into(&self, radii: &[f64], mut u01: impl FnMut() -> f64, out: &mut Vec<Point2<f64>>) {
        'scene: loop {
            out.clear();
            for &r in radii {
                let mut tries = 0;
                loop {
                    let p =
                        Point2::new(self.x.0 + (self.x.1 - self.x.0) * u01(), self.y.0 + (self.y.1 - self.y.0) * u01());
                    let ok = out.iter().zip(radii).all(|(q, &rq)| (p - q).norm() >= r + rq + self.min_gap);
                    if ok {
                        out.push(p);
                        break;
                    }
                    tries += 1;
                    if tries >= 1000 {
                        continue 'scene;
                    }
                }
            }
            return;
        }
    }
}

#[cfg(test)]
mod footprint_tests {
    use super::*;

    const BALL: BodyShape = BodyShape::Sphere { radius: 0.13 };
    const CUBE: BodyShape = BodyShape::Cube { half_extent: 0.11 };

    #[test]
    fn touching_and_overlapping_footprints() {
        // balls: touching (within tolerance) is fine, 1 cm inside is not
        assert_eq!(footprint_overlap(&BALL, &BALL, 0.26 - 1e-4, 0.0), None);
        assert_eq!(footprint_overlap(&BALL, &BALL, 0.25, 0.0), Some(0.26));
        // cubes face to face are closer than their bounding discs, and fine
        assert_eq!(footprint_overlap(&CUBE, &CUBE, 0.22, 0.05), None);
        assert!(footprint_overlap(&CUBE, &CUBE, 0.2, 0.05).is_some());
        // a ball at a cube's corner diagonal may come closer than along an axis
        let d = 0.11 + 0.13 / std::f64::consts::SQRT_2;
        assert_eq!(footprint_overlap(&CUBE, &BALL, d, d), None);
        assert!(footprint_overlap(&BALL, &CUBE, 0.2, 0.0).is_some());
        assert_eq!(footprint_overlap(&BALL, &CUBE, 0.24, 0.0), None);
    }
}
