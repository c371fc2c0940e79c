//! The native vector environment: `n` low-level environments stepped
//! together inside Rust (`hal._hal.LowLevelVectorCore`; the Gymnasium
//! `VectorEnv` around it is `hal.vector.LowLevelVectorEnv`).
//!
//! A step takes the `n` actions, releases the GIL, and steps every copy on
//! a pool of threads (rayon; `num_threads`, by default one per core up to
//! `n`), each copy writing its observation, token ids, reward, flags and
//! info straight into its rows of NumPy arrays allocated once at
//! construction. No Python object is made per copy: the per-step cost from
//! Python is one call and, unless `copy=False`, one copy of each array.
//!
//! Autoreset follows Gymnasium's default (`AutoresetMode.NEXT_STEP`): the
//! step after a copy's episode ended resets that copy (its action is
//! ignored) and reports the first observation of the new episode with
//! reward 0 and both flags false. `reset(seed=s)` resets copy `i` with seed
//! `s + i` — the single environment's `reset(seed=s + i)` exactly — and each
//! later autoreset draws its seed from a generator seeded with `s + i`.
//!
//! The infos are arrays, one row per copy: `goal` (the meaning rewarded,
//! −1 for a fixed goal outside the set), `goal_reached`, `goals_reached`
//! (so far in the episode), `t`, and `achieved`, V_t as an `(n, meanings)`
//! boolean mask, the form hindsight relabeling of a batch wants.

use crate::backend::DynBackend;
use crate::errors::{self, plain, Kind};
use crate::low::LowSpec;
use crate::tokens::Lang;
use hal::env::{ImageConfig, LowLevelEnv, Observation};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::sync::Arc;

/// One copy and what it keeps between steps.
struct Slot {
    env: LowLevelEnv<DynBackend>,
    needs_reset: bool,
    rng: ChaCha8Rng,
    /// the goal text the ids below encode
    text: String,
    ids: Vec<i64>,
}

/// One copy's rows of the output arrays.
struct Rows<'a> {
    obs: &'a mut [f32],
    ids: &'a mut [i64],
    reward: &'a mut f64,
    terminated: &'a mut bool,
    truncated: &'a mut bool,
    goal: &'a mut i64,
    reached: &'a mut bool,
    goals_reached: &'a mut i64,
    t: &'a mut i64,
    achieved: &'a mut [bool],
}

fn write_obs(rows: &mut Rows<'_>, obs: &Observation, image: bool) {
    match (&obs.image, image) {
        (Some(img), true) => rows.obs.copy_from_slice(img.data()),
        _ => rows.obs.copy_from_slice(&obs.state),
    }
}

fn write_ids(slot: &mut Slot, lang: &Lang, rows: &mut Rows<'_>) -> Result<(), String> {
    if slot.text != slot.env.goal_text() {
        slot.text.clear();
        slot.text.push_str(slot.env.goal_text());
        slot.ids = lang.encode(&slot.text).map_err(|e| e.to_string())?;
    }
    rows.ids.copy_from_slice(&slot.ids);
    Ok(())
}

fn reset_slot(slot: &mut Slot, seed: u64, lang: &Lang, rows: &mut Rows<'_>, image: bool) -> Result<(), String> {
    let (obs, info) = slot.env.reset(seed);
    slot.needs_reset = false;
    write_obs(rows, &obs, image);
    write_ids(slot, lang, rows)?;
    *rows.reward = 0.0;
    *rows.terminated = false;
    *rows.truncated = false;
    *rows.goal = info.goal.map_or(-1, |g| g as i64);
    *rows.reached = false;
    *rows.goals_reached = 0;
    *rows.t = 0;
    rows.achieved.fill(false);
    Ok(())
}

fn step_slot(slot: &mut Slot, action: usize, lang: &Lang, rows: &mut Rows<'_>, image: bool) -> Result<(), String> {
    if slot.needs_reset {
        let seed = slot.rng.random();
        return reset_slot(slot, seed, lang, rows, image);
    }
    let step = slot.env.step(action).map_err(|e| e.to_string())?;
    slot.needs_reset = step.terminated || step.truncated;
    write_obs(rows, &step.obs, image);
    write_ids(slot, lang, rows)?;
    *rows.reward = f64::from(step.reward);
    *rows.terminated = step.terminated;
    *rows.truncated = step.truncated;
    *rows.goal = step.info.goal.map_or(-1, |g| g as i64);
    *rows.reached = step.info.goal_reached;
    *rows.goals_reached = i64::from(step.info.goals_reached);
    *rows.t = i64::from(step.info.t);
    rows.achieved.fill(false);
    for &m in &step.info.achieved {
        rows.achieved[m] = true;
    }
    Ok(())
}

/// The output arrays, allocated once.
struct Buffers {
    obs: Py<PyAny>,
    ids: Py<PyArray2<i64>>,
    reward: Py<PyArray1<f64>>,
    terminated: Py<PyArray1<bool>>,
    truncated: Py<PyArray1<bool>>,
    goal: Py<PyArray1<i64>>,
    reached: Py<PyArray1<bool>>,
    goals_reached: Py<PyArray1<i64>>,
    t: Py<PyArray1<i64>>,
    achieved: Py<PyArray2<bool>>,
}

/// The native vector environment (see the module docs).
#[pyclass(name = "LowLevelVectorCore", module = "hal._hal")]
pub struct VecCore {
    slots: Vec<Slot>,
    lang: Arc<Lang>,
    image: bool,
    obs_len: usize,
    buffers: Buffers,
    pool: Option<rayon::ThreadPool>,
    threads: usize,
}

/// Runs `f(slot, rows)` on every copy, on the pool when there is one.
/// Returns the first error.
fn for_each<F>(
    slots: &mut [Slot],
    rows: Vec<Rows<'_>>,
    pool: Option<&rayon::ThreadPool>,
    threads: usize,
    f: F,
) -> Result<(), String>
where
    F: Fn(usize, &mut Slot, &mut Rows<'_>) -> Result<(), String> + Sync,
{
    let mut jobs: Vec<(usize, &mut Slot, Rows<'_>)> =
        slots.iter_mut().zip(rows).enumerate().map(|(i, (s, r))| (i, s, r)).collect();
    let run = |chunk: &mut [(usize, &mut Slot, Rows<'_>)]| -> Result<(), String> {
        for (i, s, r) in chunk.iter_mut() {
            f(*i, s, r)?;
        }
        Ok(())
    };
    match pool {
        Some(p) if jobs.len() > 1 => {
            let per = jobs.len().div_ceil(threads.max(1));
            p.install(|| jobs.par_chunks_mut(per).map(run).collect::<Result<Vec<()>, String>>()).map(|_| ())
        }
        _ => run(&mut jobs),
    }
}

impl VecCore {
    /// Splits the buffers into per-copy rows and runs `f` on every copy
    /// without the GIL.
    fn run<F>(&mut self, py: Python<'_>, f: F) -> PyResult<()>
    where
        F: Fn(usize, &mut Slot, &mut Rows<'_>) -> Result<(), String> + Sync + Send,
    {
        let VecCore { slots, buffers: b, pool, threads, obs_len, lang, .. } = self;
        let n = slots.len();
        let m = lang.set.meanings().len();
        let l = lang.max_len;
        let obs_any = b.obs.bind(py);
        let obs = obs_any.cast::<numpy::PyArrayDyn<f32>>().map_err(PyErr::from)?;
        let mut obs = obs.readwrite();
        let mut ids = b.ids.bind(py).readwrite();
        let mut reward = b.reward.bind(py).readwrite();
        let mut term = b.terminated.bind(py).readwrite();
        let mut trunc = b.truncated.bind(py).readwrite();
        let mut goal = b.goal.bind(py).readwrite();
        let mut reached = b.reached.bind(py).readwrite();
        let mut gr = b.goals_reached.bind(py).readwrite();
        let mut t = b.t.bind(py).readwrite();
        let mut ach = b.achieved.bind(py).readwrite();
        let rows: Vec<Rows<'_>> = obs
            .as_slice_mut()?
            .chunks_mut(*obs_len)
            .zip(ids.as_slice_mut()?.chunks_mut(l))
            .zip(reward.as_slice_mut()?)
            .zip(term.as_slice_mut()?)
            .zip(trunc.as_slice_mut()?)
            .zip(goal.as_slice_mut()?)
            .zip(reached.as_slice_mut()?)
            .zip(gr.as_slice_mut()?)
            .zip(t.as_slice_mut()?)
            .zip(ach.as_slice_mut()?.chunks_mut(m))
            .map(
                |(
                    ((((((((obs, ids), reward), terminated), truncated), goal), reached), goals_reached), t),
                    achieved,
                )| {
                    Rows { obs, ids, reward, terminated, truncated, goal, reached, goals_reached, t, achieved }
                },
            )
            .collect();
        debug_assert_eq!(rows.len(), n);
        let pool = pool.as_ref();
        let threads = *threads;
        py.detach(|| for_each(slots, rows, pool, threads, f)).map_err(|e| plain(Kind::Env, e))
    }

    fn outputs<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
        let b = &self.buffers;
        let obs = PyDict::new(py);
        obs.set_item("observation", b.obs.bind(py))?;
        obs.set_item("instruction", b.ids.bind(py))?;
        let info = PyDict::new(py);
        info.set_item("goal", b.goal.bind(py))?;
        info.set_item("goal_reached", b.reached.bind(py))?;
        info.set_item("goals_reached", b.goals_reached.bind(py))?;
        info.set_item("t", b.t.bind(py))?;
        info.set_item("achieved", b.achieved.bind(py))?;
        Ok((obs, info))
    }
}

#[pymethods]
impl VecCore {
    #[new]
    #[pyo3(signature = (num_envs, backend, setting, family, config_json, goal_texts, actions, num_objects, image, num_threads))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        num_envs: usize,
        backend: &str,
        setting: &str,
        family: Option<&Bound<'_, PyAny>>,
        config_json: Option<&str>,
        goal_texts: Option<Vec<String>>,
        actions: &str,
        num_objects: Option<usize>,
        image: bool,
        num_threads: Option<usize>,
    ) -> PyResult<VecCore> {
        if num_envs == 0 {
            return Err(plain(Kind::Env, "num_envs must be at least 1"));
        }
        let mut spec = LowSpec::new(backend, setting, family, config_json, goal_texts, actions, num_objects)?;
        if image && spec.config.image.is_none() {
            spec.config.image = Some(ImageConfig::default());
        }
        let slots = (0..num_envs)
            .map(|i| {
                Ok(Slot {
                    env: spec.build()?,
                    needs_reset: true,
                    rng: ChaCha8Rng::seed_from_u64(i as u64),
                    text: String::new(),
                    ids: vec![0; spec.lang.max_len],
                })
            })
            .collect::<PyResult<Vec<_>>>()?;
        let k = spec.k();
        let obs_shape: Vec<usize> = match (image, spec.config.image) {
            (true, Some(c)) => vec![num_envs, c.size, c.size, 3],
            _ => vec![num_envs, k, hal::env::FEATURES],
        };
        let obs_len = obs_shape[1..].iter().product();
        let m = spec.lang.set.meanings().len();
        let l = spec.lang.max_len;
        let buffers = Buffers {
            obs: numpy::PyArrayDyn::<f32>::zeros(py, obs_shape, false).into_any().unbind(),
            ids: PyArray2::zeros(py, [num_envs, l], false).unbind(),
            reward: PyArray1::zeros(py, num_envs, false).unbind(),
            terminated: PyArray1::from_vec(py, vec![false; num_envs]).unbind(),
            truncated: PyArray1::from_vec(py, vec![false; num_envs]).unbind(),
            goal: PyArray1::zeros(py, num_envs, false).unbind(),
            reached: PyArray1::from_vec(py, vec![false; num_envs]).unbind(),
            goals_reached: PyArray1::zeros(py, num_envs, false).unbind(),
            t: PyArray1::zeros(py, num_envs, false).unbind(),
            achieved: PyArray2::from_vec2(py, &vec![vec![false; m]; num_envs]).map_err(PyErr::from)?.unbind(),
        };
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let threads = num_threads.unwrap_or(cores).clamp(1, num_envs);
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .thread_name(|i| format!("hal-vector-{i}"))
                    .build()
                    .map_err(|e| plain(Kind::Env, format!("cannot start the vector environment's threads: {e}")))?,
            )
        } else {
            None
        };
        Ok(VecCore { slots, lang: spec.lang.clone(), image, obs_len, buffers, pool, threads })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.slots.len()
    }

    #[getter]
    fn num_threads(&self) -> usize {
        self.threads
    }

    #[getter]
    fn num_actions(&self) -> usize {
        self.slots[0].env.num_actions()
    }

    #[getter]
    fn num_meanings(&self) -> usize {
        self.lang.set.meanings().len()
    }

    /// Resets copy `i` with `seeds[i]` (see the module docs); returns the
    /// buffers `(obs, info)`.
    fn reset<'py>(&mut self, py: Python<'py>, seeds: Vec<u64>) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
        let n = self.slots.len();
        if seeds.len() != n {
            return Err(plain(Kind::Env, format!("expected {n} seeds (one per copy), got {}", seeds.len())));
        }
        let lang = self.lang.clone();
        let image = self.image;
        self.run(py, |i, slot, rows| {
            let s = seeds[i];
            slot.rng = ChaCha8Rng::seed_from_u64(s);
            reset_slot(slot, s, &lang, rows, image)
        })?;
        self.outputs(py)
    }

    /// Steps every copy; returns the buffers `(obs, reward, terminated,
    /// truncated, info)` (overwritten by the next call).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: numpy::PyReadonlyArray1<'py, i64>,
    ) -> PyResult<(
        Bound<'py, PyDict>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyDict>,
    )> {
        let n = self.slots.len();
        let na = self.num_actions();
        if actions.len() != n {
            return Err(plain(Kind::Env, format!("expected {n} actions (one per copy), got {}", actions.len())));
        }
        let actions: Vec<i64> = actions.as_array().iter().copied().collect();
        if let Some((i, a)) = actions.iter().enumerate().find(|(_, &a)| a < 0 || a as usize >= na) {
            return Err(plain(
                Kind::Env,
                format!("action {a} of copy {i} is out of range: this world has {na} actions"),
            ));
        }
        let lang = self.lang.clone();
        let image = self.image;
        self.run(py, |i, slot, rows| step_slot(slot, actions[i] as usize, &lang, rows, image))?;
        let (obs, info) = self.outputs(py)?;
        let b = &self.buffers;
        Ok((obs, b.reward.bind(py).clone(), b.terminated.bind(py).clone(), b.truncated.bind(py).clone(), info))
    }

    /// The goal text of every copy now.
    fn goal_texts(&self) -> Vec<String> {
        self.slots.iter().map(|s| s.env.goal_text().to_string()).collect()
    }

    /// Times `steps` vector steps with uniformly random actions inside Rust
    /// (no Python between steps; the same code path as `step`), after a reset
    /// with `seed`: the Rust side of the benchmark. Returns seconds.
    fn bench_rust(&mut self, py: Python<'_>, steps: usize, seed: u64) -> PyResult<f64> {
        let n = self.slots.len();
        self.reset(py, (0..n as u64).map(|i| seed + i).collect())?;
        let na = self.num_actions();
        let lang = self.lang.clone();
        let image = self.image;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut actions = vec![0usize; n];
        let start = std::time::Instant::now();
        for _ in 0..steps {
            for a in actions.iter_mut() {
                *a = rng.random_range(0..na);
            }
            let acts = &actions;
            self.run(py, |i, slot, rows| step_slot(slot, acts[i], &lang, rows, image))?;
        }
        Ok(start.elapsed().as_secs_f64())
    }
}

/// CPU time of this thread so far, in seconds (Linux: `/proc/thread-self/schedstat`,
/// as `hal bench` reads it).
fn thread_cpu() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    Some(s.split_whitespace().next()?.parse::<u64>().ok()? as f64 * 1e-9)
}

/// Times `steps` steps of one Rust low-level environment built exactly as
/// `hal.envs.LowLevelEnv` builds its own, with uniformly random actions and a
/// reset (seed + episode) after every episode: the Rust side of the
/// benchmark. Returns (wall-clock seconds, the thread's CPU seconds or NaN).
#[pyfunction]
#[pyo3(signature = (backend, setting, image, steps, seed = 0))]
pub fn bench_rust_low(
    py: Python<'_>,
    backend: &str,
    setting: &str,
    image: bool,
    steps: usize,
    seed: u64,
) -> PyResult<(f64, f64)> {
    let mut spec = LowSpec::new(backend, setting, None, None, None, "objects", None)?;
    if image {
        spec.config.image = Some(ImageConfig::default());
    }
    let mut env = spec.build()?;
    let na = env.num_actions();
    py.detach(|| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut episode = 0;
        env.reset(seed);
        let cpu = thread_cpu();
        let start = std::time::Instant::now();
        for _ in 0..steps {
            let s = env.step(rng.random_range(0..na)).map_err(|e| e.to_string())?;
            if s.truncated || s.terminated {
                episode += 1;
                env.reset(seed + episode);
            }
        }
        let wall = start.elapsed().as_secs_f64();
        let cpu = match (cpu, thread_cpu()) {
            (Some(a), Some(b)) => b - a,
            _ => f64::NAN,
        };
        Ok::<(f64, f64), String>((wall, cpu))
    })
    .map_err(|e| errors::plain(Kind::Env, e))
}
