//! The task environments as native objects: `HighLevelCore` (HAL's high
//! level, Algorithm 2: an action is an instruction, followed for T′ pushes
//! by a frozen low-level policy) and `FlatCore` (the same task over pushes).
//!
//! The frozen low level. The learned low level of `hal train low` is a
//! libtorch network, and the extension does not link libtorch, so in Python
//! the low-level policy is one of:
//! - `"oracle"` (the default): the scripted oracle (`OraclePolicy`), which
//!   looks one push ahead on the real backend and reaches 96–100 % of
//!   sampled goals within 10 pushes: a near-perfect low level, so that the
//!   high level is what is studied;
//! - `"random"`: uniform random pushes;
//! - any Python callable `policy(obs) -> int`, called at every low-level
//!   step with the low-level observation dict (`observation`, `instruction`
//!   token ids, `text`), as `hal/LowLevel-v0` observes it: a policy trained
//!   in Python on the low-level environment plugs in unchanged. An exception
//!   it raises propagates out of `step()` as itself.

use crate::backend::DynBackend;
use crate::errors::{self, plain, Kind};
use crate::low::{env_families, obs_dict, state_array, Frames, GoalCache, StepTuple};
use crate::tokens::{lang_of, Lang};
use hal::env::high::{
    FlatEnv, HighLevelConfig, HighLevelEnv, InstructionMask, LowPolicy, ObjectOrder, OraclePolicy, PushTaskEnv,
    RandomPolicy, TaskEnv, TaskStep,
};
use hal::env::{EnvError, LowLevelEnv};
use hal::task::Task;
use numpy::{PyArray1, PyArray2};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::{Arc, Mutex};

/// The task called `name` (shipped) or the task file at that path.
pub fn task_arg(name: &str) -> PyResult<Task> {
    Task::resolve(name).map_err(|e| {
        if Task::shipped(name).is_none() && !std::path::Path::new(name).exists() {
            let names: Vec<&str> = hal::task::shipped_names().collect();
            plain(
                Kind::Task,
                format!("unknown task `{name}`: not a shipped task ({}) nor a task file", names.join(", ")),
            )
        } else {
            errors::err(Kind::Task, &e)
        }
    })
}

/// A low-level policy chosen in Python (see the module docs), reseeded at
/// every reset so that one seed gives one episode.
pub struct PyLowPolicy {
    kind: PyLow,
    /// the seed the next `act` restarts the policy's generator from
    reseed: Mutex<Option<u64>>,
}

/// Which low-level policy.
pub enum PyLow {
    Oracle(OraclePolicy),
    Random(RandomPolicy),
    Callable {
        f: Py<PyAny>,
        lang: Arc<Lang>,
        cache: GoalCache,
        /// the exception the callable raised, handed back by `step()`
        error: Mutex<Option<PyErr>>,
    },
}

impl LowPolicy<DynBackend> for PyLowPolicy {
    fn act(&mut self, env: &mut LowLevelEnv<DynBackend>) -> Result<usize, EnvError> {
        if let Some(seed) = self.reseed.lock().expect("reseed").take() {
            match &mut self.kind {
                PyLow::Oracle(p) => *p = OraclePolicy::default(),
                PyLow::Random(p) => p.0 = ChaCha8Rng::seed_from_u64(seed),
                PyLow::Callable { .. } => {}
            }
        }
        match &mut self.kind {
            PyLow::Oracle(p) => p.act(env),
            PyLow::Random(p) => p.act(env),
            PyLow::Callable { f, lang, cache, error } => Python::attach(|py| {
                let mut call = || -> PyResult<usize> {
                    let obs = obs_dict(py, env, env.observation(), lang, cache, false)?;
                    let a = f.bind(py).call1((obs,))?;
                    let a: i64 = a.call_method0(intern!(py, "__index__")).and_then(|i| i.extract()).map_err(|_| {
                        plain(Kind::Env, format!("the low-level policy returned {a}, not an action index"))
                    })?;
                    let n = env.num_actions();
                    if a < 0 || a as usize >= n {
                        return Err(plain(
                            Kind::Env,
                            format!(
                                "the low-level policy returned action {a}, out of range: the world has {n} actions"
                            ),
                        ));
                    }
                    Ok(a as usize)
                };
                call().map_err(|e| {
                    *error.get_mut().expect("policy error") = Some(e);
                    EnvError::Config("the low-level policy raised an exception".into())
                })
            }),
        }
    }

    fn name(&self) -> String {
        match &self.kind {
            PyLow::Oracle(_) => "oracle".into(),
            PyLow::Random(_) => "random".into(),
            PyLow::Callable { .. } => "python".into(),
        }
    }
}

impl PyLowPolicy {
    fn take_error(&self) -> Option<PyErr> {
        match &self.kind {
            PyLow::Callable { error, .. } => error.lock().expect("policy error").take(),
            _ => None,
        }
    }
}

/// The info dict of a task step.
fn task_info<'py>(py: Python<'py>, s: &TaskStep, mask: Option<&[bool]>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item(intern!(py, "success"), s.success)?;
    d.set_item(intern!(py, "constraints"), PyList::new(py, s.check.constraints())?)?;
    d.set_item(intern!(py, "holding"), s.check.holding())?;
    d.set_item(intern!(py, "parts"), s.check.total())?;
    d.set_item(intern!(py, "low_steps"), s.low_steps)?;
    if let Some(h) = s.instruction_holds {
        d.set_item(intern!(py, "instruction_holds"), h)?;
    }
    if let Some(m) = mask {
        d.set_item(intern!(py, "action_mask"), PyArray1::from_iter(py, m.iter().map(|&b| b as i8)))?;
    }
    Ok(d)
}

fn state<'py>(py: Python<'py>, state: &[f32], k: usize) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let obs = hal::env::Observation { state: state.to_vec(), k, f: hal::env::FEATURES, image: None };
    Ok(state_array(py, &obs))
}

/// The high-level environment of a task (see the module docs).
#[pyclass(name = "HighLevelCore", module = "hal._hal", unsendable)]
pub struct HighCore {
    env: HighLevelEnv<DynBackend, PyLowPolicy>,
    frames: Frames,
    k: usize,
    over: bool,
}

#[pymethods]
impl HighCore {
    #[new]
    #[pyo3(signature = (task, backend, low_policy, family, max_steps, steps_per_instruction, mask, stop_early, order))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        task: &str,
        backend: &str,
        low_policy: &Bound<'_, PyAny>,
        family: Option<&Bound<'_, PyAny>>,
        max_steps: u32,
        steps_per_instruction: u32,
        mask: &str,
        stop_early: bool,
        order: &str,
    ) -> PyResult<HighCore> {
        let task = task_arg(task)?;
        let backend = DynBackend::named(backend)?;
        let default_family;
        let family = match family {
            Some(f) if !f.is_none() => Some(f),
            _ => {
                let name = match task.setting {
                    hal::world::Setting::Standard => "clevr_standard",
                    hal::world::Setting::Diverse => "clevr_diverse_colors",
                };
                default_family = pyo3::types::PyString::new(py, name).into_any();
                Some(&default_family)
            }
        };
        let (families, shipped) = env_families(family, task.setting)?;
        let lang = lang_of(&families, shipped)?;
        let policy = if let Ok(name) = low_policy.extract::<String>() {
            match name.as_str() {
                "oracle" => PyLow::Oracle(OraclePolicy::default()),
                "random" => PyLow::Random(RandomPolicy(ChaCha8Rng::seed_from_u64(0))),
                other => {
                    return Err(plain(
                        Kind::Env,
                        format!("unknown low-level policy `{other}` (expected `oracle`, `random` or a callable)"),
                    ))
                }
            }
        } else if low_policy.is_callable() {
            PyLow::Callable {
                f: low_policy.clone().unbind(),
                lang: lang.clone(),
                cache: GoalCache::new(),
                error: Mutex::new(None),
            }
        } else {
            return Err(plain(Kind::Env, "low_policy must be `oracle`, `random` or a callable obs -> action"));
        };
        let mask = match mask {
            "all" => InstructionMask::All,
            "open" => InstructionMask::Open,
            other => return Err(plain(Kind::Env, format!("unknown mask `{other}` (expected `all` or `open`)"))),
        };
        let order = match order {
            "scene" => ObjectOrder::Scene,
            "sorted" => ObjectOrder::Sorted,
            other => return Err(plain(Kind::Env, format!("unknown order `{other}` (expected `scene` or `sorted`)"))),
        };
        let policy = PyLowPolicy { kind: policy, reseed: Mutex::new(None) };
        let config = HighLevelConfig { max_steps, steps_per_instruction, stop_early, mask, order };
        let env = HighLevelEnv::new(backend, lang.set.clone(), task, policy, config).map_err(|e| errors::env(&e))?;
        let k = env.low().world().config().num_objects;
        Ok(HighCore { env, frames: Frames::new(64), k, over: true })
    }

    #[getter]
    fn num_actions(&self) -> usize {
        self.env.num_actions()
    }

    #[getter]
    fn num_objects(&self) -> usize {
        self.k
    }

    /// Whether the action mask is on (`mask="open"`).
    #[getter]
    fn masked(&self) -> bool {
        self.env.action_mask().is_some()
    }

    /// The sentence of high-level action `i`.
    fn instruction_text(&self, i: usize) -> PyResult<String> {
        let n = self.env.num_actions();
        if i >= n {
            return Err(plain(Kind::Env, format!("instruction {i} is out of range: I has {n}")));
        }
        Ok(self.env.instruction_text(i).to_string())
    }

    /// The task's name, description and number of constraints.
    fn task(&self) -> (String, String, usize) {
        let t = self.env.task();
        (t.name.clone(), t.description.clone(), t.constraints.len())
    }

    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyDict>)> {
        let s = self.env.reset(seed).map_err(|e| errors::env(&e))?;
        *self.env.policy().reseed.lock().expect("reseed") = Some(seed);
        self.over = false;
        let info = PyDict::new(py);
        let check = self.env.check();
        info.set_item(intern!(py, "success"), check.all())?;
        info.set_item(intern!(py, "constraints"), PyList::new(py, check.constraints())?)?;
        info.set_item(intern!(py, "reset_draws"), self.env.reset_draws())?;
        if let Some(m) = self.env.action_mask() {
            info.set_item(intern!(py, "action_mask"), PyArray1::from_iter(py, m.iter().map(|&b| b as i8)))?;
        }
        Ok((state(py, &s, self.k)?, info))
    }

    fn step<'py>(&mut self, py: Python<'py>, action: i64) -> PyResult<StepTuple<'py, Bound<'py, PyArray2<f32>>>> {
        if self.over {
            return Err(plain(Kind::Env, "the episode is over: call reset() before step()"));
        }
        let n = self.env.num_actions();
        if action < 0 || action as usize >= n {
            return Err(plain(Kind::Env, format!("action {action} is out of range: I has {n} instructions")));
        }
        let s = match self.env.step(action as usize) {
            Ok(s) => s,
            Err(e) => return Err(self.env.policy().take_error().unwrap_or_else(|| errors::env(&e))),
        };
        self.over = s.terminated || s.truncated;
        let info = task_info(py, &s, self.env.action_mask())?;
        info.set_item(intern!(py, "instruction"), self.env.instruction_text(action as usize))?;
        Ok((state(py, &s.state, self.k)?, f64::from(s.reward), s.terminated, s.truncated, info))
    }

    fn scene(&self) -> crate::lang::PyScene {
        crate::lang::PyScene { scene: self.env.scene().clone() }
    }

    fn render<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray3<u8>>> {
        let sizes = self.env.low().world().config().sizes;
        self.frames.render(py, self.env.scene(), sizes)
    }
}

/// The flat baseline's environment of a task: the task over pushes.
#[pyclass(name = "FlatCore", module = "hal._hal")]
pub struct FlatCore {
    env: FlatEnv<DynBackend>,
    frames: Frames,
    k: usize,
    over: bool,
}

#[pymethods]
impl FlatCore {
    #[new]
    fn new(task: &str, backend: &str, max_steps: u32) -> PyResult<FlatCore> {
        let task = task_arg(task)?;
        let env = FlatEnv::new(DynBackend::named(backend)?, task, max_steps).map_err(|e| errors::env(&e))?;
        let k = env.world().config().num_objects;
        Ok(FlatCore { env, frames: Frames::new(64), k, over: true })
    }

    #[getter]
    fn num_actions(&self) -> usize {
        self.env.num_actions()
    }

    #[getter]
    fn num_objects(&self) -> usize {
        self.k
    }

    fn task(&self) -> (String, String, usize) {
        let t = self.env.task();
        (t.name.clone(), t.description.clone(), t.constraints.len())
    }

    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyDict>)> {
        let s = self.env.reset(seed).map_err(|e| errors::env(&e))?;
        self.over = false;
        let info = PyDict::new(py);
        info.set_item(intern!(py, "reset_draws"), self.env.reset_draws())?;
        Ok((state(py, &s, self.k)?, info))
    }

    fn step<'py>(&mut self, py: Python<'py>, action: i64) -> PyResult<StepTuple<'py, Bound<'py, PyArray2<f32>>>> {
        if self.over {
            return Err(plain(Kind::Env, "the episode is over: call reset() before step()"));
        }
        let n = self.env.num_actions();
        if action < 0 || action as usize >= n {
            return Err(plain(Kind::Env, format!("action {action} is out of range: this world has {n} actions")));
        }
        let s = self.env.step(action as usize).map_err(|e| errors::env(&e))?;
        self.over = s.terminated || s.truncated;
        let info = task_info(py, &s, None)?;
        Ok((state(py, &s.state, self.k)?, f64::from(s.reward), s.terminated, s.truncated, info))
    }

    fn scene(&self) -> crate::lang::PyScene {
        crate::lang::PyScene { scene: self.env.scene().clone() }
    }

    fn render<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray3<u8>>> {
        let sizes = self.env.world().config().sizes;
        self.frames.render(py, self.env.scene(), sizes)
    }
}
