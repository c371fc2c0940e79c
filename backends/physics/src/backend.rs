//! The [`Backend`] trait: the whole contract between the world and a physics engine.

use nalgebra::{Point3, Vector3};

use crate::{BodySpec, PhysicsError, Push, TableSpec};

/// A physics engine that can hold a scene of bodies on a walled table and
/// execute pushes on it.
///
/// Contract (checked by [`conformance`](crate) when the `conformance` feature is on):
/// - [`load`](Backend::load) validates its input with
///   [`validate_scene`](crate::validate_scene) and, on error, keeps the previous
///   scene unchanged.
/// - After `load` or `set_positions`, [`positions`](Backend::positions) returns
///   exactly (bit for bit) the given centres and every velocity is zero.
/// - Bodies move only during [`push`](Backend::push); after a push the scene
///   has come to rest (or nearly so: see the backend's docs), bodies are inside
///   the walls and on the table.
/// - The same sequence of calls on two fresh instances gives bit-identical
///   positions.
/// - Readers never allocate: positions and velocities are borrowed slices
///   indexed like the `bodies` given to `load`.
pub trait Backend {
    /// A short, stable name such as `"rapier"` or `"kinematic"`.
    fn name(&self) -> &'static str;

    /// Replaces the whole scene with `bodies` on `table`; every body starts at
    /// rest at its `position`.
    fn load(&mut self, table: &TableSpec, bodies: &[BodySpec]) -> Result<(), PhysicsError>;

    /// Teleports the loaded bodies to `positions` (one per body, same order),
    /// at rest and in their initial orientation (cubes axis-aligned, cylinders
    /// upright). Used by reset rules; much cheaper than [`load`](Backend::load).
    /// Validated like `load`'s positions; on error nothing changes.
    fn set_positions(&mut self, positions: &[Point3<f64>]) -> Result<(), PhysicsError>;

    /// Executes one push: the pusher appears at `push.start`, is driven along
    /// `push.direction` for `push.duration`, and is then removed; the call
    /// returns once the scene has settled. Fails only if the push has a
    /// non-finite field or a negative duration (nothing changes then).
    fn push(&mut self, push: &Push) -> Result<(), PhysicsError>;

    /// The current body centres (m), indexed like the loaded bodies.
    fn positions(&self) -> &[Point3<f64>];

    /// The current linear velocities (m/s), indexed like the loaded bodies.
    fn velocities(&self) -> &[Vector3<f64>];

    /// Number of loaded bodies.
    fn num_bodies(&self) -> usize {
        self.positions().len()
    }
}
