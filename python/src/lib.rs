//! `hal._hal`: the native half of the `hal` Python package.
//!
//! The package is two layers. This crate links the Rust core (language,
//! scenes, supervisor, worlds, renderer, both physics backends; without the
//! `learn` feature, so without libtorch) and exposes it as a few native
//! classes and functions; `hal/` (Python) puts the Gymnasium classes, the
//! space declarations and the registration on top, where Gymnasium's
//! conventions live. The split keeps every per-step path in Rust — a step
//! of `hal/LowLevel-v0` is one call into [`low::LowCore::step`], which
//! returns the whole Gymnasium tuple — while the parts users read and
//! subclass stay Python.
//!
//! - [`lang`]: `parse`, `check` (Ψ), `describe` (Ω), `answer`, `Program`,
//!   `Scene`, `Family`;
//! - [`low`]: the low-level environment; [`task`]: the high-level and flat
//!   task environments; [`vector`]: the vector environment that steps its
//!   copies without the GIL;
//! - [`errors`]: every error is raised with the located diagnostic the CLI
//!   prints.

mod backend;
mod errors;
mod lang;
mod low;
mod reference;
mod task;
mod tokens;
mod vector;

use pyo3::prelude::*;

#[pymodule]
fn _hal(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<lang::PyProgram>()?;
    m.add_class::<lang::PyScene>()?;
    m.add_class::<lang::PyFamily>()?;
    m.add_function(wrap_pyfunction!(lang::parse, m)?)?;
    m.add_function(wrap_pyfunction!(lang::check, m)?)?;
    m.add_function(wrap_pyfunction!(lang::describe, m)?)?;
    m.add_function(wrap_pyfunction!(lang::answer, m)?)?;
    m.add_class::<low::LowCore>()?;
    m.add_class::<task::HighCore>()?;
    m.add_class::<task::FlatCore>()?;
    m.add_class::<vector::VecCore>()?;
    m.add_function(wrap_pyfunction!(vector::bench_rust_low, m)?)?;
    m.add_function(wrap_pyfunction!(reference::reference_rollout, m)?)?;
    m.add("BACKENDS", backend::NAMES.to_vec())?;
    m.add("SHIPPED_TASKS", hal::task::shipped_names().collect::<Vec<_>>())?;
    m.add("FEATURES", hal::env::FEATURES)?;
    Ok(())
}
