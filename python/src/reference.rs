//! A rollout of the Rust environment made with the library's own API, for
//! the tests' seed-equality check (`hal._hal._reference_rollout`).
//!
//! It builds the environment the way the library's documentation and `hal
//! rollout` do — `World::new` on the named backend, the setting's shipped
//! family, `Supervisor::new`, `LowLevelEnv::new` with the default
//! configuration — without any of the extension's environment code
//! (`LowSpec`, the Gymnasium classes, the observation dicts), so that the
//! Python environment driven through Gymnasium's `reset(seed=…)` and
//! `step()` can be compared with it number for number.

use crate::backend::DynBackend;
use crate::errors::{self, Kind};
use hal::env::{LowLevelConfig, LowLevelEnv};
use hal::family::Family;
use hal::scene::RelationRule;
use hal::supervisor::Supervisor;
use hal::world::{World, WorldConfig};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Resets with `seed`, takes `actions`, and records every step: the goal
/// text before it, the reward, the flags, V_t's texts and the state after.
#[pyfunction]
#[pyo3(name = "_reference_rollout")]
pub fn reference_rollout<'py>(
    py: Python<'py>,
    backend: &str,
    setting: &str,
    seed: u64,
    actions: Vec<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let setting = crate::backend::setting(setting)?;
    let family = match setting {
        hal::world::Setting::Standard => "clevr_standard",
        hal::world::Setting::Diverse => "clevr_diverse",
    };
    let world = World::new(DynBackend::named(backend)?, WorldConfig { setting, ..WorldConfig::default() })
        .map_err(|e| errors::err(Kind::Env, &e))?;
    let set = Family::shipped(family).expect("ships").instructions().map_err(|e| errors::err(Kind::Family, &e))?;
    let mut env = LowLevelEnv::new(world, Supervisor::new(set, RelationRule::default()), LowLevelConfig::default());
    let (obs, _) = env.reset(seed);
    let (mut goals, mut rewards, mut truncated, mut achieved, mut states) = (vec![], vec![], vec![], vec![], vec![]);
    for a in actions {
        goals.push(env.goal_text().to_string());
        let s = env.step(a).map_err(|e| errors::env(&e))?;
        let set = env.supervisor().instructions();
        rewards.push(s.reward);
        truncated.push(s.truncated);
        achieved.push(s.info.achieved.iter().map(|&m| set.text_of(m).to_string()).collect::<Vec<_>>());
        states.push(s.obs.state);
        if s.truncated {
            break;
        }
    }
    let d = PyDict::new(py);
    d.set_item("initial_state", obs.state)?;
    d.set_item("goal_texts", goals)?;
    d.set_item("rewards", rewards)?;
    d.set_item("truncated", truncated)?;
    d.set_item("achieved_texts", achieved)?;
    d.set_item("states", states)?;
    Ok(d)
}
