//! Training and evaluation of the low-level policy: the loop of paper
//! Algorithm 1 with the schedule of Appendix F (epochs → cycles → episodes →
//! steps; a cycle is 50 episodes of 100 steps; 100 updates per episode; ε and
//! the target network change at the beginning of every cycle; the first 10
//! cycles only fill the buffer).
//!
//! The loop runs against [`GoalEnv`], a small trait that the low-level
//! environment implements (see [`super::env`]); tests drive it with a toy
//! environment. Each run writes into its own directory (docs/design.md §5.10):
//!
//! ```text
//! runs/<name>__<seed>__<time>/
//!   config.toml        the frozen configuration
//!   metrics.csv        one row per cycle (names in METRICS_HEADER)
//!   learning_curve.png goals per episode vs environment steps (also .svg)
//!   checkpoint/        weights and Adam's moments (safetensors), replay buffer, state.json
//! ```
//!
//! Checkpoints are written to `checkpoint.new/`, then swapped in by renames,
//! so a kill leaves either the old or the new one whole. Resuming reads the
//! checkpoint and continues at the next cycle. Every cycle draws its random
//! numbers from its own ChaCha8 stream (seed, cycle), and the checkpoint holds
//! Adam's moments ([`super::adam`]), so a resumed run continues bit for bit as
//! the uninterrupted one would have.

use super::ddqn::{Agent, DqnConfig, UpdateStats};
use super::hir::{store_episode, EpisodeStep, Relabel};
use super::per::{PerConfig, Priorities};
use super::pixels::{LowReplay, PixelReplay};
use super::qnet::NetConfig;
use super::replay::{ReplayBuffer, ReplayError};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What a goal-conditioned environment must offer the training loop.
pub trait GoalEnv {
    /// Number of discrete actions.
    fn num_actions(&self) -> usize;
    /// Numbers per state row (the state is a flat `k × features` vector).
    fn state_width(&self) -> usize;
    /// Starts an episode; returns the state.
    fn reset(&mut self, seed: u64) -> Vec<f32>;
    /// The goal the agent follows now.
    fn goal(&self) -> u32;
    /// The text held for the current goal (an index in
    /// [`super::encoder::GoalTexts::flat`] order, a text of the goal), which
    /// the agent reads while acting; `None`: no text is held, and the agent
    /// draws a paraphrase at every action.
    fn goal_text(&self) -> Option<u32>;
    /// Takes an action.
    fn step(&mut self, action: usize) -> Result<EnvStep, String>;
}

/// One step of a [`GoalEnv`].
#[derive(Debug, Clone, PartialEq)]
pub struct EnvStep {
    /// the next state
    pub state: Vec<f32>,
    /// reward for the goal the step was taken under
    pub reward: f32,
    /// terminal (no bootstrap)
    pub terminated: bool,
    /// cut by the time limit (bootstrapped)
    pub truncated: bool,
    /// V_t (goal ids), already restricted to the goals the agent may learn
    pub achieved: Vec<u32>,
    /// unary goal ids of moved objects
    pub unary: Vec<u32>,
    /// goals reached so far in the episode
    pub goals_reached: u32,
}

/// The schedule of training (the `[schedule]` table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Schedule {
    /// Cycles to run in total (the paper stops by hand). Cycles.
    pub cycles: usize,
    /// Episodes per cycle (paper: 50). Episodes.
    pub episodes_per_cycle: usize,
    /// Gradient updates after each episode (paper: 100). Updates.
    pub updates_per_episode: usize,
    /// Cycles at ε = 1 without updates that only fill the buffer (paper: 10). Cycles.
    pub warmup_cycles: usize,
    /// Replay buffer capacity (paper: 2e6). Transitions.
    pub buffer_capacity: usize,
    /// Write a checkpoint every this many cycles (and at the end). Cycles.
    pub checkpoint_every: usize,
    /// Greedy evaluation episodes after every `eval_every` cycles (0: none). Episodes.
    pub eval_episodes: usize,
    /// Cycles between evaluations. Cycles.
    pub eval_every: usize,
    /// ε of evaluation episodes (a little noise unsticks a deterministic policy). Probability.
    pub eval_epsilon: f64,
}

impl Default for Schedule {
    fn default() -> Schedule {
        Schedule {
            cycles: 200,
            episodes_per_cycle: 50,
            updates_per_episode: 100,
            warmup_cycles: 10,
            buffer_capacity: 2_000_000,
            checkpoint_every: 5,
            eval_episodes: 0,
            eval_every: 10,
            eval_epsilon: 0.05,
        }
    }
}

impl Schedule {
    /// Checks the values; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("cycles", self.cycles),
            ("episodes_per_cycle", self.episodes_per_cycle),
            ("buffer_capacity", self.buffer_capacity),
            ("checkpoint_every", self.checkpoint_every),
            ("eval_every", self.eval_every),
        ] {
            if v == 0 {
                return Err(format!("schedule.{name} must be at least 1"));
            }
        }
        if !(0.0..=1.0).contains(&self.eval_epsilon) {
            return Err(format!("schedule.eval_epsilon = {} must be in [0, 1]", self.eval_epsilon));
        }
        Ok(())
    }
}

/// Errors of training.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum TrainError {
    /// A bad configuration value.
    #[error("configuration: {0}")]
    Config(String),
    /// The environment failed.
    #[error("environment: {0}")]
    Env(String),
    /// The replay buffer failed.
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// libtorch failed.
    #[error("tch: {0}")]
    Tch(#[from] tch::TchError),
    /// A file could not be read or written.
    #[error("{path}: {error}")]
    Io {
        /// the file
        path: String,
        /// the cause
        error: std::io::Error,
    },
    /// A chart could not be written.
    #[error(transparent)]
    Plot(#[from] crate::viz::plot::PlotError),
    /// A checkpoint that cannot be resumed.
    #[error("checkpoint {path}: {reason}")]
    Checkpoint {
        /// the checkpoint directory
        path: String,
        /// what is wrong
        reason: String,
    },
}

/// The [`TrainError::Io`] of an operation on `path`, for `map_err`.
pub(crate) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |error| TrainError::Io { path: path.display().to_string(), error }
}

/// Writes `value` as pretty JSON to `path` (a checkpoint's `state.json`, a `best.json`).
pub(crate) fn write_json(path: &Path, value: &impl Serialize) -> Result<(), TrainError> {
    std::fs::write(path, serde_json::to_string_pretty(value).expect("a JSON value")).map_err(io_err(path))
}

/// The random stream of one cycle (`stream` separates uses).
pub fn cycle_rng(seed: u64, stream: u64, cycle: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    r.set_stream(cycle);
    r
}

/// The mean of `f` over `items` (NaN when there are none: a row without updates).
pub fn mean_by<T>(items: &[T], f: impl Fn(&T) -> f64) -> f64 {
    if items.is_empty() {
        f64::NAN
    } else {
        items.iter().map(f).sum::<f64>() / items.len() as f64
    }
}

/// `n` draws of N(0, 1) from `rng` (Box–Muller: two normals from two uniforms).
pub fn standard_normals(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    let mut z = Vec::with_capacity(n + 1);
    while z.len() < n {
        let (u1, u2): (f64, f64) = (rng.random::<f64>().max(f64::MIN_POSITIVE), rng.random());
        let r = (-2.0 * u1.ln()).sqrt();
        z.push((r * (std::f64::consts::TAU * u2).cos()) as f32);
        z.push((r * (std::f64::consts::TAU * u2).sin()) as f32);
    }
    z.truncate(n);
    z
}

/// The per-cycle metrics, one CSV row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CycleMetrics {
    /// cycle index (0-based)
    pub cycle: usize,
    /// environment steps so far
    pub env_steps: u64,
    /// gradient updates so far
    pub updates: u64,
    /// ε during the cycle
    pub epsilon: f64,
    /// mean goals reached per episode during the cycle (ε-greedy)
    pub goals_per_episode: f64,
    /// mean Huber loss of the cycle's updates (NaN without updates)
    pub loss: f64,
    /// mean Q(s, a) of the cycle's batches
    pub q_mean: f64,
    /// transitions held
    pub buffer_len: usize,
    /// transitions stored per environment step (relabeling factor)
    pub transitions_per_step: f64,
    /// greedy evaluation: mean goals per episode (NaN when not evaluated)
    pub eval_goals_per_episode: f64,
    /// wall-clock seconds since the start of the run
    pub wall_s: f64,
    /// environment steps per second of collection in this cycle
    pub env_steps_per_s: f64,
    /// updates per second in this cycle
    pub updates_per_s: f64,
}

/// The metrics CSV header (namespaced as docs/design.md §5.11 asks).
pub const METRICS_HEADER: &str = "cycle,charts/env_steps,charts/updates,charts/epsilon,charts/goals_per_episode,losses/huber,losses/q_mean,charts/buffer_len,charts/transitions_per_step,charts/eval_goals_per_episode,perf/wall_s,perf/env_steps_per_s,perf/updates_per_s";

impl CycleMetrics {
    /// The CSV row.
    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{:.5},{:.4},{:.6},{:.5},{},{:.3},{:.4},{:.2},{:.1},{:.1}",
            self.cycle,
            self.env_steps,
            self.updates,
            self.epsilon,
            self.goals_per_episode,
            self.loss,
            self.q_mean,
            self.buffer_len,
            self.transitions_per_step,
            self.eval_goals_per_episode,
            self.wall_s,
            self.env_steps_per_s,
            self.updates_per_s
        )
    }
}

/// Runs one episode with ε-greedy actions; returns its steps and the goals reached.
pub fn collect_episode<E: GoalEnv>(
    env: &mut E,
    agent: &Agent,
    epsilon: f64,
    env_seed: u64,
    rng: &mut ChaCha8Rng,
) -> Result<(Vec<EpisodeStep>, u32), TrainError> {
    let mut state = env.reset(env_seed);
    let mut steps = Vec::new();
    let n = env.num_actions();
    loop {
        let goal = env.goal();
        let a = match env.goal_text() {
            Some(text) => agent.act_texts(&state, &[goal], &[text], n, epsilon, rng)[0],
            None => agent.act_with(&state, &[goal], n, epsilon, rng)[0],
        };
        let s = env.step(a).map_err(TrainError::Env)?;
        let done = s.terminated || s.truncated;
        let reached = s.goals_reached;
        steps.push(EpisodeStep {
            state: std::mem::replace(&mut state, s.state.clone()),
            action: a as u32,
            goal,
            reward: s.reward,
            next_state: s.state,
            achieved: s.achieved,
            unary: s.unary,
            terminated: s.terminated,
            truncated: s.truncated,
        });
        if done {
            return Ok((steps, reached));
        }
    }
}

/// Goals per episode of `episodes` episodes at `epsilon` (seeds `seed`, `seed+1`, …).
pub fn evaluate<E: GoalEnv>(
    env: &mut E,
    agent: &Agent,
    episodes: usize,
    epsilon: f64,
    seed: u64,
) -> Result<Vec<f64>, TrainError> {
    let mut rng = cycle_rng(seed, 3, 0);
    (0..episodes as u64)
        .map(|i| collect_episode(env, agent, epsilon, seed.wrapping_add(i), &mut rng).map(|(_, g)| g as f64))
        .collect()
}

/// Mean and (population) standard deviation.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64;
    (m, var.sqrt())
}

/// Saved progress of a run (`checkpoint/state.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunState {
    /// next cycle to run
    pub next_cycle: usize,
    /// ε at that point (written as exact text: a resumed run continues bit for bit)
    #[serde(with = "exact_f64")]
    pub epsilon: f64,
    /// updates done
    pub updates: u64,
    /// environment steps done
    pub env_steps: u64,
    /// wall-clock seconds spent so far
    #[serde(with = "exact_f64")]
    pub wall_s: f64,
}

/// f64 as its shortest round-trip decimal text (serde_json's default float
/// parser may be off by one ulp).
mod exact_f64 {
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&x.to_string())
    }
    /// Text, or a plain JSON number (checkpoints written before the text form).
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Either {
        Text(String),
        Number(f64),
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        match Either::deserialize(d)? {
            Either::Text(t) => t.parse().map_err(|_| serde::de::Error::custom(format!("`{t}` is not a number"))),
            Either::Number(x) => Ok(x),
        }
    }
}

/// A training run over an environment.
pub struct Trainer<E: GoalEnv> {
    /// the environment
    pub env: E,
    /// the learner
    pub agent: Agent,
    /// the replay buffer (state rows, or frames: [`Self::with_pixel_replay`])
    pub buffer: LowReplay,
    /// HIR options
    pub relabel: Relabel,
    /// schedule
    pub schedule: Schedule,
    /// the run's seed
    pub seed: u64,
    /// progress
    pub state: RunState,
    /// metrics of the cycles run in this process
    pub history: Vec<CycleMetrics>,
    /// evaluation environment (for `eval_episodes`), if any
    pub eval_env: Option<E>,
    /// prioritized replay ([`Self::with_prioritized`]); `None` samples uniformly
    pub priorities: Option<(PerConfig, Priorities)>,
}

impl<E: GoalEnv> std::fmt::Debug for Trainer<E> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Trainer").field("state", &self.state).finish()
    }
}

impl<E: GoalEnv> Trainer<E> {
    /// A fresh run.
    pub fn new(
        env: E,
        agent: Agent,
        relabel: Relabel,
        schedule: Schedule,
        seed: u64,
    ) -> Result<Trainer<E>, TrainError> {
        schedule.validate().map_err(TrainError::Config)?;
        agent.config().validate().map_err(TrainError::Config)?;
        let buffer = LowReplay::Rows(ReplayBuffer::new(schedule.buffer_capacity, env.state_width())?);
        let state = RunState { next_cycle: 0, epsilon: agent.epsilon, updates: 0, env_steps: 0, wall_s: 0.0 };
        Ok(Trainer {
            env,
            agent,
            buffer,
            relabel,
            schedule,
            seed,
            state,
            history: Vec::new(),
            eval_env: None,
            priorities: None,
        })
    }

    /// Holds frames as bytes ([`PixelReplay`], at most `max_bytes` of
    /// them) instead of rows of numbers: for an environment whose states are
    /// 64 × 64 × 3 frames. Call before training; prioritized replay needs rows.
    pub fn with_pixel_replay(mut self, max_bytes: usize) -> Result<Trainer<E>, TrainError> {
        if self.priorities.is_some() {
            return Err(TrainError::Config("prioritized replay needs state rows, not the pixel replay".into()));
        }
        self.buffer = LowReplay::Pixels(PixelReplay::new(self.schedule.buffer_capacity, max_bytes)?);
        Ok(self)
    }

    /// Samples minibatches by priority ([`super::per`]) when `cfg.prioritized`.
    pub fn with_prioritized(mut self, cfg: &PerConfig) -> Result<Trainer<E>, TrainError> {
        cfg.validate().map_err(TrainError::Config)?;
        if cfg.prioritized && self.buffer.rows().is_none() {
            return Err(TrainError::Config("replay.prioritized = true needs state rows, not the pixel replay".into()));
        }
        self.priorities = cfg.prioritized.then(|| (cfg.clone(), Priorities::new(self.buffer.capacity(), cfg)));
        Ok(self)
    }

    /// Whether all cycles are done.
    pub fn finished(&self) -> bool {
        self.state.next_cycle >= self.schedule.cycles
    }

    /// Runs the next cycle; `on_episode(goals_reached)` is called after each episode.
    pub fn run_cycle(&mut self, mut on_episode: impl FnMut(u32)) -> Result<CycleMetrics, TrainError> {
        let c = self.state.next_cycle;
        let warm = c < self.schedule.warmup_cycles;
        if !warm && c > 0 {
            // beginning of a learning cycle: Polyak target update, ε decay
            self.agent.start_cycle();
        }
        let lr = self.agent.config().lr_at(c);
        self.agent.set_lr(lr);
        if self.agent.online.encoder().stochastic() {
            // libtorch's generator draws the dropout masks: seeded per cycle,
            // so that a resumed run continues bit for bit with dropout too
            tch::manual_seed((self.seed ^ (c as u64).wrapping_mul(0x2545_F491_4F6C_DD1D)) as i64);
        }
        let epsilon = if warm { 1.0 } else { self.agent.epsilon };
        let mut rng = cycle_rng(self.seed, 1, c as u64);
        let gamma = self.agent.config().gamma as f32;
        let batch = self.agent.config().batch_size;
        let (mut t_env, mut t_upd) = (0.0f64, 0.0f64);
        let (mut goals, mut steps, mut stored) = (0u64, 0u64, 0u64);
        let mut stats: Vec<UpdateStats> = Vec::new();
        for e in 0..self.schedule.episodes_per_cycle {
            let t0 = Instant::now();
            let env_seed = self.seed.wrapping_mul(1_000_003) ^ ((c as u64) << 20 | e as u64);
            let (episode, reached) = collect_episode(&mut self.env, &self.agent, epsilon, env_seed, &mut rng)?;
            let n = store_episode(&mut self.buffer, &episode, &self.relabel, gamma, &mut rng)?;
            if let Some((_, pr)) = &mut self.priorities {
                let rows = self.buffer.rows().expect("prioritized replay holds rows");
                pr.on_push(&rows.last_slots(n.min(rows.len())));
            }
            stored += n as u64;
            t_env += t0.elapsed().as_secs_f64();
            steps += episode.len() as u64;
            goals += reached as u64;
            if !warm {
                let t1 = Instant::now();
                for _ in 0..self.schedule.updates_per_episode {
                    match &mut self.priorities {
                        None => {
                            let b = self.buffer.sample(batch, &mut rng)?;
                            stats.push(self.agent.update(&b, &mut rng));
                        }
                        Some((cfg, pr)) => {
                            let w = self.schedule.warmup_cycles;
                            let progress = (c - w) as f64 / (self.schedule.cycles.saturating_sub(w + 1)).max(1) as f64;
                            let rows = self.buffer.rows().expect("prioritized replay holds rows");
                            let (slots, weights) = pr.sample(rows, batch, cfg.beta(progress), &mut rng)?;
                            let b = rows.gather(&slots);
                            let (st, td) = self.agent.update_weighted(&b, Some(&weights), &mut rng);
                            pr.update(&slots, &td);
                            stats.push(st);
                        }
                    }
                }
                t_upd += t1.elapsed().as_secs_f64();
            }
            on_episode(reached);
        }
        let eval = if self.schedule.eval_episodes > 0 && (c + 1).is_multiple_of(self.schedule.eval_every) {
            let seed = self.seed ^ 0xE7A1 ^ (c as u64) << 32;
            let eps = self.schedule.eval_epsilon;
            let n = self.schedule.eval_episodes;
            let g = match &mut self.eval_env {
                Some(env) => evaluate(env, &self.agent, n, eps, seed)?,
                None => evaluate(&mut self.env, &self.agent, n, eps, seed)?,
            };
            mean_std(&g).0
        } else {
            f64::NAN
        };
        self.state.env_steps += steps;
        self.state.updates += stats.len() as u64;
        self.state.wall_s += t_env + t_upd;
        self.state.next_cycle = c + 1;
        self.state.epsilon = self.agent.epsilon;
        let mean = |f: fn(&UpdateStats) -> f64| mean_by(&stats, f);
        let m = CycleMetrics {
            cycle: c,
            env_steps: self.state.env_steps,
            updates: self.state.updates,
            epsilon,
            goals_per_episode: goals as f64 / self.schedule.episodes_per_cycle as f64,
            loss: mean(|s| s.loss),
            q_mean: mean(|s| s.q_mean),
            buffer_len: self.buffer.len(),
            transitions_per_step: stored as f64 / steps.max(1) as f64,
            eval_goals_per_episode: eval,
            wall_s: self.state.wall_s,
            env_steps_per_s: steps as f64 / t_env.max(1e-9),
            updates_per_s: if stats.is_empty() { 0.0 } else { stats.len() as f64 / t_upd.max(1e-9) },
        };
        self.history.push(m.clone());
        Ok(m)
    }

    /// Writes weights, buffer and progress to `dir/checkpoint/` atomically.
    pub fn save_checkpoint(&self, dir: &Path) -> Result<(), TrainError> {
        write_checkpoint(dir, |new| {
            self.agent.save(new)?;
            self.buffer.save(&new.join("replay.bin"))?;
            if let Some((_, pr)) = &self.priorities {
                pr.save(&new.join("priorities.bin"))?;
            }
            let state = serde_json::to_string_pretty(&self.state).expect("state serializes");
            let sp = new.join("state.json");
            std::fs::write(&sp, state).map_err(io_err(&sp))
        })
    }

    /// The checkpoint directory of a run, if one was written (after a kill
    /// between the two renames, the previous one).
    pub fn checkpoint_dir(dir: &Path) -> Option<PathBuf> {
        find_checkpoint(dir)
    }

    /// Restores weights, buffer and progress from a run directory.
    pub fn load_checkpoint(&mut self, dir: &Path) -> Result<(), TrainError> {
        let ck = Self::checkpoint_dir(dir).ok_or_else(|| TrainError::Checkpoint {
            path: dir.display().to_string(),
            reason: "no checkpoint (checkpoint/state.json) in this run directory".into(),
        })?;
        let sp = ck.join("state.json");
        let text = std::fs::read_to_string(&sp).map_err(io_err(&sp))?;
        let state: RunState = serde_json::from_str(&text)
            .map_err(|e| TrainError::Checkpoint { path: sp.display().to_string(), reason: e.to_string() })?;
        self.agent.load(&ck)?;
        let buffer = match &self.buffer {
            LowReplay::Rows(_) => LowReplay::Rows(load_replay(&ck, self.env.state_width())?),
            LowReplay::Pixels(_) => LowReplay::Pixels(PixelReplay::load(&ck.join("replay.bin"))?),
        };
        if let Some((_, pr)) = &mut self.priorities {
            let p = ck.join("priorities.bin");
            if !p.exists() {
                return Err(TrainError::Checkpoint {
                    path: ck.display().to_string(),
                    reason: "replay.prioritized = true, but the checkpoint has no priorities.bin".into(),
                });
            }
            *pr = Priorities::load(&p)?;
        }
        self.buffer = buffer;
        self.agent.epsilon = state.epsilon;
        self.agent.updates = state.updates;
        self.state = state;
        Ok(())
    }
}

/// The replay buffer of the checkpoint directory `ck` (`replay.bin`), whose
/// rows must be `width` numbers wide (the environment's state).
pub fn load_replay(ck: &Path, width: usize) -> Result<ReplayBuffer, TrainError> {
    let buffer = ReplayBuffer::load(&ck.join("replay.bin"))?;
    if buffer.width() != width {
        return Err(TrainError::Checkpoint {
            path: ck.display().to_string(),
            reason: format!("replay rows of {} numbers, the environment has {width}", buffer.width()),
        });
    }
    Ok(buffer)
}

/// Writes a run's checkpoint atomically: `write` fills `dir/checkpoint.new/`,
/// which then replaces `dir/checkpoint/` by two renames (the old one kept as
/// `checkpoint.old/` in between), so a kill leaves one whole checkpoint.
pub fn write_checkpoint(dir: &Path, write: impl FnOnce(&Path) -> Result<(), TrainError>) -> Result<(), TrainError> {
    let (new, cur, old) = (dir.join("checkpoint.new"), dir.join("checkpoint"), dir.join("checkpoint.old"));
    if new.exists() {
        std::fs::remove_dir_all(&new).map_err(io_err(&new))?;
    }
    std::fs::create_dir_all(&new).map_err(io_err(&new))?;
    write(&new)?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(io_err(&old))?;
    }
    if cur.exists() {
        std::fs::rename(&cur, &old).map_err(io_err(&cur))?;
    }
    std::fs::rename(&new, &cur).map_err(io_err(&new))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(io_err(&old))?;
    }
    Ok(())
}

/// The checkpoint directory of a run directory, if one was written (after a
/// kill between the two renames of [`write_checkpoint`], the previous one).
pub fn find_checkpoint(dir: &Path) -> Option<PathBuf> {
    [dir.join("checkpoint"), dir.join("checkpoint.old")].into_iter().find(|d| d.join("state.json").exists())
}

/// Appends a metrics row, creating the file with its header.
pub fn append_metrics(path: &Path, m: &CycleMetrics) -> Result<(), TrainError> {
    let new = !path.exists();
    let mut f = std::fs::OpenOptions::new().create(true).append(true).open(path).map_err(io_err(path))?;
    if new {
        writeln!(f, "{METRICS_HEADER}").map_err(io_err(path))?;
    }
    writeln!(f, "{}", m.csv()).map_err(io_err(path))
}

/// Drops metrics rows of cycles ≥ `next_cycle` (rows written after the
/// checkpoint a resumed run starts from).
pub fn truncate_metrics(path: &Path, next_cycle: usize) -> Result<(), TrainError> {
    if !path.exists() {
        return Ok(());
    }
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let kept: Vec<&str> = text
        .lines()
        .enumerate()
        .filter(|(i, l)| {
            *i == 0 || l.split(',').next().and_then(|c| c.parse::<usize>().ok()).is_some_and(|c| c < next_cycle)
        })
        .map(|(_, l)| l)
        .collect();
    let tmp = super::replay::tmp_path(path);
    std::fs::write(&tmp, kept.join("\n") + "\n").map_err(io_err(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io_err(path))
}

/// Network + learner settings in one place, for building agents.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct LearnerConfig {
    /// double DQN
    pub dqn: DqnConfig,
    /// network widths
    pub net: NetConfig,
}

#[cfg(test)]
pub(crate) mod toy {
    //! A toy goal environment for tests: two objects on a line, pushed left
    //! or right; goal 0 = "object 0 is right of object 1", goal 1 = the
    //! reverse; goal 2 = "object 0 is beyond 0.5", goal 3 = "object 1 is
    //! beyond 0.5".
    use super::*;

    pub struct Toy {
        pub x: [f32; 2],
        pub goal: u32,
        pub t: u32,
        pub reached: u32,
        pub max_steps: u32,
        rng: ChaCha8Rng,
    }

    impl Toy {
        pub fn new() -> Toy {
            Toy { x: [0.0; 2], goal: 0, t: 0, reached: 0, max_steps: 20, rng: ChaCha8Rng::seed_from_u64(0) }
        }
        fn truth(x: &[f32; 2]) -> [bool; 4] {
            [x[0] > x[1], x[0] < x[1], x[0] > 0.5, x[1] > 0.5]
        }
        fn obs(&self) -> Vec<f32> {
            vec![self.x[0], 1.0, self.x[1], -1.0]
        }
        fn draw(&mut self) {
            use rand::Rng;
            let t = Self::truth(&self.x);
            let open: Vec<u32> = (0..4).filter(|&g| !t[g as usize]).collect();
            self.goal = if open.is_empty() { 0 } else { open[self.rng.random_range(0..open.len())] };
        }
    }

    impl GoalEnv for Toy {
        fn num_actions(&self) -> usize {
            16
        }
        fn state_width(&self) -> usize {
            4
        }
        fn reset(&mut self, seed: u64) -> Vec<f32> {
            use rand::Rng;
            self.rng = ChaCha8Rng::seed_from_u64(seed);
            self.x = [self.rng.random_range(-0.4..0.4), self.rng.random_range(-0.4..0.4)];
            self.t = 0;
            self.reached = 0;
            self.draw();
            self.obs()
        }
        fn goal(&self) -> u32 {
            self.goal
        }
        fn goal_text(&self) -> Option<u32> {
            None
        }
        fn step(&mut self, action: usize) -> Result<EnvStep, String> {
            if action >= 16 {
                return Err(format!("action {action} out of range"));
            }
            let before = Self::truth(&self.x);
            let (obj, dir) = (action / 8, action % 8);
            let dx = match dir {
                0 => 0.3,
                2 => -0.3,
                _ => 0.0,
            };
            self.x[obj] = (self.x[obj] + dx).clamp(-1.0, 1.0);
            let after = Self::truth(&self.x);
            let achieved: Vec<u32> = (0..4).filter(|&g| !before[g as usize] && after[g as usize]).collect();
            let r = after[self.goal as usize];
            self.t += 1;
            if r {
                self.reached += 1;
                self.draw();
            }
            Ok(EnvStep {
                state: self.obs(),
                reward: r as u8 as f32,
                terminated: false,
                truncated: self.t >= self.max_steps,
                achieved,
                unary: if dx != 0.0 { vec![4 + obj as u32] } else { vec![] },
                goals_reached: self.reached,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::toy::Toy;
    use super::*;
    use crate::learn::encoder::OneHotEncoder;
    use crate::learn::qnet::QNet;

    fn trainer(seed: u64, relabel: Relabel) -> Trainer<Toy> {
        tch::manual_seed(seed as i64);
        let net = NetConfig { pair: vec![32, 32], head: vec![32], mlp_hidden: 32, ..NetConfig::default() };
        let dqn = DqnConfig { lr: 1e-3, batch_size: 64, eps_decay: 0.8, polyak: 0.5, ..DqnConfig::default() };
        let agent = Agent::new(dqn, |p| {
            let enc = OneHotEncoder::new(&(p / "enc"), 6, 1, net.mlp_hidden).unwrap();
            QNet::new(&(p / "q"), 2, &net, Box::new(enc))
        })
        .unwrap();
        let schedule = Schedule {
            cycles: 12,
            episodes_per_cycle: 5,
            updates_per_episode: 20,
            warmup_cycles: 1,
            buffer_capacity: 100_000,
            checkpoint_every: 1,
            eval_episodes: 0,
            eval_every: 1,
            eval_epsilon: 0.0,
        };
        Trainer::new(Toy::new(), agent, relabel, schedule, seed).unwrap()
    }

    #[test]
    fn buffer_fills_as_specified_and_loss_falls() {
        let mut t = trainer(1, Relabel::default());
        let m0 = t.run_cycle(|_| {}).unwrap();
        // warm-up: 5 episodes × 20 steps, no updates, ε = 1
        assert_eq!((m0.env_steps, m0.updates, m0.epsilon), (100, 0, 1.0));
        assert!(m0.loss.is_nan());
        assert!(m0.buffer_len >= 100 && m0.transitions_per_step >= 1.0);
        let mut losses = Vec::new();
        while !t.finished() {
            let m = t.run_cycle(|_| {}).unwrap();
            assert_eq!(m.updates, 100 * m.cycle as u64);
            losses.push(m.loss);
        }
        assert_eq!(t.buffer.total_pushed() as usize, t.buffer.len());
        assert!(losses.iter().all(|l| l.is_finite()));
        // ε decayed once per learning cycle after the first, floored
        assert!((t.agent.epsilon - (0.8f64.powi(11)).max(0.1)).abs() < 1e-12);
        let greedy = evaluate(&mut Toy::new(), &t.agent, 20, 0.0, 99).unwrap();
        let random = evaluate(&mut Toy::new(), &t.agent, 20, 1.0, 99).unwrap();
        assert!(mean_std(&greedy).0 > mean_std(&random).0, "{greedy:?} vs {random:?}");
    }

    #[test]
    fn learning_curve_png_and_svg_are_written() {
        let dir = std::env::temp_dir().join(format!("hal-svg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut t = trainer(4, Relabel::default());
        for _ in 0..2 {
            let m = t.run_cycle(|_| {}).unwrap();
            append_metrics(&dir.join("metrics.csv"), &m).unwrap();
        }
        write_learning_curve(&dir.join("metrics.csv"), &dir, "toy").unwrap();
        let svg = std::fs::read_to_string(dir.join("learning_curve.svg")).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("polyline") && svg.contains("toy"));
        assert!(std::fs::read(dir.join("learning_curve.png")).unwrap().starts_with(b"\x89PNG"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn prioritized_replay_learns_and_resumes() {
        let cfg = PerConfig { prioritized: true, ..PerConfig::default() };
        let mut t = trainer(5, Relabel::default()).with_prioritized(&cfg).unwrap();
        let dir = std::env::temp_dir().join(format!("hal-train-per-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        while t.state.next_cycle < 6 {
            t.run_cycle(|_| {}).unwrap();
        }
        t.save_checkpoint(&dir).unwrap();
        // priorities moved away from the initial max for replayed tuples
        let pr = &t.priorities.as_ref().unwrap().1;
        let w: Vec<f64> = (0..t.buffer.len()).map(|i| pr.weight(i)).collect();
        let max = w.iter().copied().fold(0.0, f64::max);
        assert!(w.iter().any(|&x| x < 0.5 * max), "priorities were updated from TD errors");
        let mut r = trainer(5, Relabel::default()).with_prioritized(&cfg).unwrap();
        r.load_checkpoint(&dir).unwrap();
        assert_eq!(r.priorities.as_ref().unwrap().1, *pr);
        let (ma, mb) = (t.run_cycle(|_| {}).unwrap(), r.run_cycle(|_| {}).unwrap());
        assert_eq!(ma.loss.to_bits(), mb.loss.to_bits(), "a resumed prioritized run continues bit for bit");
        while !t.finished() {
            t.run_cycle(|_| {}).unwrap();
        }
        let greedy = evaluate(&mut Toy::new(), &t.agent, 20, 0.0, 99).unwrap();
        let random = evaluate(&mut Toy::new(), &t.agent, 20, 1.0, 99).unwrap();
        assert!(mean_std(&greedy).0 > mean_std(&random).0, "{greedy:?} vs {random:?}");
        // a uniform run's checkpoint cannot be resumed as a prioritized one
        let mut u = trainer(5, Relabel::default());
        u.run_cycle(|_| {}).unwrap();
        u.save_checkpoint(&dir).unwrap();
        let mut p = trainer(5, Relabel::default()).with_prioritized(&cfg).unwrap();
        let e = p.load_checkpoint(&dir).unwrap_err().to_string();
        assert!(e.contains("no priorities.bin"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn no_hir_stores_one_transition_per_step() {
        let mut t = trainer(2, Relabel { enabled: false, ..Relabel::default() });
        let m = t.run_cycle(|_| {}).unwrap();
        assert_eq!(m.buffer_len, 100);
        assert_eq!(m.transitions_per_step, 1.0);
    }

    #[test]
    fn a_resumed_run_continues_where_it_stopped() {
        let dir = std::env::temp_dir().join(format!("hal-train-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let mut a = trainer(3, Relabel::default());
        for _ in 0..3 {
            let m = a.run_cycle(|_| {}).unwrap();
            append_metrics(&dir.join("metrics.csv"), &m).unwrap();
        }
        a.save_checkpoint(&dir).unwrap();
        let m = a.run_cycle(|_| {}).unwrap(); // a cycle after the checkpoint, "lost" by a kill
        append_metrics(&dir.join("metrics.csv"), &m).unwrap();
        let mut b = trainer(3, Relabel::default());
        b.load_checkpoint(&dir).unwrap();
        truncate_metrics(&dir.join("metrics.csv"), b.state.next_cycle).unwrap();
        assert_eq!(b.state.next_cycle, 3);
        assert_eq!(std::fs::read_to_string(dir.join("metrics.csv")).unwrap().lines().count(), 4);
        let mb = b.run_cycle(|_| {}).unwrap();
        // the same progress counters as the uninterrupted run
        assert_eq!((mb.cycle, mb.env_steps, mb.updates), (m.cycle, m.env_steps, m.updates));
        assert_eq!(mb.epsilon, m.epsilon);
        // weights, Adam's moments, buffer and random streams all came back: the same cycle, bit for bit
        assert_eq!(mb.loss.to_bits(), m.loss.to_bits());
        let w = |t: &Trainer<Toy>| {
            let mut v: Vec<_> = t.agent.online_vs.variables().into_iter().collect();
            v.sort_by(|x, y| x.0.cmp(&y.0));
            v.iter().flat_map(|(_, t)| Vec::<f32>::try_from(t.flatten(0, -1)).unwrap()).collect::<Vec<f32>>()
        };
        assert_eq!(w(&a), w(&b));
        assert!(Trainer::<Toy>::checkpoint_dir(&dir).is_some());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// Writes the learning curve of a metrics CSV to `dir/learning_curve.png` and
/// `.svg`: goals per episode of the ε-greedy training episodes, and of the
/// evaluation episodes where there are any, against environment steps.
pub fn write_learning_curve(csv: &Path, dir: &Path, title: &str) -> Result<(), TrainError> {
    use crate::viz::plot::{read_metrics, Chart, Series};
    let m = read_metrics(csv)?;
    let pts = |y: &[f64]| m.env_steps.iter().copied().zip(y.iter().copied()).filter(|p| p.1.is_finite()).collect();
    let mut series = vec![Series::line("training (ε-greedy)", pts(&m.goals_per_episode))];
    let eval: Vec<(f64, f64)> = pts(&m.eval_goals_per_episode);
    if !eval.is_empty() {
        series.push(Series::dots("evaluation", eval));
    }
    let chart = Chart {
        title: title.to_string(),
        x_label: "environment steps".into(),
        y_label: "goals per episode".into(),
        series,
    };
    chart.write(&dir.join("learning_curve.png"), 720, 440)?;
    chart.write(&dir.join("learning_curve.svg"), 720, 440)?;
    Ok(())
}
