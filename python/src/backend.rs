//! Physics backends by name, behind one type.
//!
//! The environments of the core are generic over the [`Backend`] trait. A
//! Python class cannot be generic, so the extension puts the backend behind
//! [`DynBackend`], a boxed trait object: one monomorphisation of every
//! environment serves every backend. The virtual call costs nothing next to
//! a push (a few nanoseconds against microseconds). The names are the CLI's
//! `--backend` values.

use crate::errors::{plain, Kind};
use hal_kinematic::{KinematicBackend, KinematicConfig};
use hal_physics::{Backend, BodySpec, PhysicsError, Push, TableSpec};
use hal_rapier::RapierBackend;
use nalgebra::{Point3, Vector3};
use pyo3::PyResult;

/// The backend names, as `hal rollout --backend` spells them.
pub const NAMES: [&str; 4] = ["rapier", "kinematic", "kinematic-transfer", "kinematic-frictionless"];

/// Any backend, boxed (see the module docs).
pub struct DynBackend(Box<dyn Backend + Send + Sync>);

impl DynBackend {
    /// The backend called `name`; an unknown name is an error that lists the known ones.
    pub fn named(name: &str) -> PyResult<DynBackend> {
        let b: Box<dyn Backend + Send + Sync> = match name {
            "rapier" => Box::new(RapierBackend::default()),
            "kinematic" => Box::new(KinematicBackend::new(KinematicConfig::default())),
            "kinematic-transfer" | "kinematic_transfer" => Box::new(KinematicBackend::new(KinematicConfig::transfer())),
            "kinematic-frictionless" | "kinematic_frictionless" => {
                Box::new(KinematicBackend::new(KinematicConfig { friction: 0.0, ..Default::default() }))
            }
            other => {
                return Err(plain(
                    Kind::Env,
                    format!("unknown backend `{other}` (expected one of: {})", NAMES.join(", ")),
                ))
            }
        };
        Ok(DynBackend(b))
    }
}

impl Backend for DynBackend {
    fn name(&self) -> &'static str {
        self.0.name()
    }
    fn load(&mut self, table: &TableSpec, bodies: &[BodySpec]) -> Result<(), PhysicsError> {
        self.0.load(table, bodies)
    }
    fn set_positions(&mut self, positions: &[Point3<f64>]) -> Result<(), PhysicsError> {
        self.0.set_positions(positions)
    }
    fn push(&mut self, push: &Push) -> Result<(), PhysicsError> {
        self.0.push(push)
    }
    fn positions(&self) -> &[Point3<f64>] {
        self.0.positions()
    }
    fn velocities(&self) -> &[Vector3<f64>] {
        self.0.velocities()
    }
    fn num_bodies(&self) -> usize {
        self.0.num_bodies()
    }
}

/// The setting called `name` (`standard` or `diverse`).
pub fn setting(name: &str) -> PyResult<hal::world::Setting> {
    name.parse().map_err(|e: String| plain(Kind::Env, e))
}
