//! The physics layer of `hal`: the [`Backend`] trait, body and push
//! specifications, and the reference push helpers. It knows nothing of language.
//!
//! Conventions (shared by every backend):
//! - Units are metres, kilograms and seconds; the core math types are
//!   nalgebra `f64` points and vectors.
//! - The table is the plane `z = 0`, bounded by walls at [`TableSpec`]'s
//!   coordinates; left = −x, right = +x, behind = −y, front = +y.
//! - A body's position is the centre of its shape; resting on the table it
//!   has `z = shape.resting_height()` (a sphere's radius).
//! - A push is the reference "perfect" push of CLEVR-Robot: the pusher (a
//!   sphere of radius 0.05, [`PusherSpec`]) starts at `p_k − 0.15·d` and is driven
//!   along `d` for 0.4 s ([`standard_push`], [`Direction`]).
//!
//! ```
//! use hal_physics::{standard_push, BodySpec, Direction, TableSpec};
//! use nalgebra::Point2;
//!
//! let table = TableSpec::default();
//! let ball = BodySpec::standard_sphere(Point2::new(0.0, 0.2));
//! hal_physics::validate_scene(&table, &[ball]).unwrap();
//! let push = standard_push(ball.position, Direction::N);
//! assert!((push.start.y - 0.05).abs() < 1e-12);
//! ```
//!
//! With the `conformance` feature, [`conformance`] holds the property suite
//! every backend's tests run.
#![warn(missing_docs)]

mod backend;
mod direction;
mod error;
mod spec;

#[cfg(feature = "conformance")]
pub mod conformance;

pub use backend::Backend;
pub use direction::{standard_push, Direction, ParseDirectionError, STANDARD_PUSH_DURATION, STANDARD_PUSH_OFFSET};
pub use error::PhysicsError;
pub use spec::{
    validate_positions, validate_scene, BodyShape, BodySpec, Push, PusherSpec, ResetRegion, TableSpec,
    CONTACT_TOLERANCE, RESTING_TOLERANCE, STANDARD_SPHERE_RADIUS,
};

pub use nalgebra;
