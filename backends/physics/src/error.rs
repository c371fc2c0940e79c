//! Errors for invalid scene specifications and push requests.

use thiserror::Error;

/// Why a scene, a set of positions or a push was rejected.
///
/// Every variant that concerns one body names its index in the slice given to
/// [`Backend::load`](crate::Backend::load) or
/// [`Backend::set_positions`](crate::Backend::set_positions).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PhysicsError {
    /// A number that must be finite is NaN or infinite.
    #[error("body {body}: {field} must be finite, got {value}")]
    NonFinite {
        /// Index of the offending body.
        body: usize,
        /// Which field (e.g. `"position.x"`, `"radius"`).
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A size or mass is zero or negative, or a friction coefficient is negative.
    #[error("body {body}: {field} must be {requirement}, got {value}")]
    OutOfRange {
        /// Index of the offending body.
        body: usize,
        /// Which field (e.g. `"mass"`).
        field: &'static str,
        /// What was expected, in words (e.g. `"> 0"`).
        requirement: &'static str,
        /// The offending value.
        value: f64,
    },
    /// The body's centre lies outside the table rectangle.
    #[error(
        "body {body}: centre ({x}, {y}) lies outside the table \
         x in [{x_min}, {x_max}], y in [{y_min}, {y_max}]"
    )]
    OutsideTable {
        /// Index of the offending body.
        body: usize,
        /// Centre x (m).
        x: f64,
        /// Centre y (m).
        y: f64,
        /// Table bound (m).
        x_min: f64,
        /// Table bound (m).
        x_max: f64,
        /// Table bound (m).
        y_min: f64,
        /// Table bound (m).
        y_max: f64,
    },
    /// The body's centre height is not its resting height on the table plane.
    #[error(
        "body {body}: centre z = {z} but a body of this shape rests at z = {expected} \
         (use BodyShape::resting_height)"
    )]
    NotResting {
        /// Index of the offending body.
        body: usize,
        /// Given centre height (m).
        z: f64,
        /// Expected centre height (m).
        expected: f64,
    },
    /// Two bodies' footprints overlap.
    #[error(
        "bodies {a} and {b} overlap: centre distance {distance} < {min_distance} \
         (where their footprints would touch)"
    )]
    Overlap {
        /// Index of the first body.
        a: usize,
        /// Index of the second body.
        b: usize,
        /// Planar distance between the centres (m).
        distance: f64,
        /// Smallest allowed planar distance (m).
        min_distance: f64,
    },
    /// The number of positions does not match the number of loaded bodies.
    #[error("expected {expected} positions (one per loaded body), got {got}")]
    WrongCount {
        /// Number of loaded bodies.
        expected: usize,
        /// Number of positions given.
        got: usize,
    },
    /// The table rectangle is empty or not finite.
    #[error("invalid table: {0}")]
    BadTable(String),
    /// A push has a non-finite or negative field.
    #[error("invalid push: {field} = {value} ({requirement})")]
    BadPush {
        /// Which field (e.g. `"duration"`).
        field: &'static str,
        /// What was expected, in words.
        requirement: &'static str,
        /// The offending value.
        value: f64,
    },
}
