//! Learning in the Crafting world (paper §5.3, Fig. 6 right): HAL's
//! modules trained jointly with hindsight relabeling from binary module
//! rewards, a high-level double DQN that picks a module for 5 steps, and the
//! flat double DQN on the task reward.
//!
//! # The low level: the eight modules
//! - **Networks**: one network conditioned on the module
//!   ([`ModuleNet::Shared`], the default: the module's one-hot appended to
//!   the state, as HAL's low level is one policy conditioned on its
//!   instruction), or one Q-network per module, as the paper trains them
//!   here ([`ModuleNet::Separate`]), or one network over the observation
//!   with a head of action values per module ([`ModuleNet::Heads`]). All are
//!   [`QFunction`]s over the observation followed by the module's one-hot
//!   ([`INPUT`] numbers), so one double-DQN learner ([`DqnLearner`]) trains
//!   any of them. Heads learnt worse than the shared network on the one seed
//!   measured (docs/results/crafting.md). Why the shared
//!   one is the default: on one CPU core an update at batch 64 costs about
//!   10 ms shared and 65 ms separate (eight first layers of 1076 × 128, each
//!   updated by Adam at every step), and the shared network's features of
//!   the grid (where things are, how to reach them) serve every module.
//! - **Acting**: every episode (100 steps, a scene with both treasures) the
//!   agent follows a module ε-greedily until the module completes or
//!   `steps_per_module` steps pass, then draws the next. Modules are drawn
//!   uniformly among those that apply to the state (Ω, [`draw_goal`]), as
//!   the push world draws its goals among the instructions Ω(s) offers:
//!   "make at workshop 0" with nothing to make, or the gold in a closed
//!   ring of water without a bridge, would spend the goal's steps on a
//!   reward that cannot come ([`Module::applies`]: a raw material applies
//!   when it is within reach).
//!   With `exploring_starts` = p, an episode starts with a random inventory
//!   and the treasures' rings perhaps opened, with probability p
//!   ([`exploring_start`]), so that the modules late in the sketches are
//!   drawn and rewarded as often as the first ones.
//! - **Relabeling**: a step is stored once, with the set of modules it
//!   completed ([`crate::crafting::Module::completed_by`]: the binary reward
//!   of every module at once). At sampling time each tuple gets a module:
//!   with probability `relabel_completed` one the step completed (when it
//!   completed any), else one drawn uniformly; its reward and terminal flag
//!   are whether the step completed it. Every transition thus trains every
//!   module — the relabeling with every module completed that the paper
//!   describes — and the buffer holds a step once, not eight times.
//!   With `relabel_future` = p (the default 1/2), a share p of each
//!   minibatch is drawn the other way round ([`CraftLowTrainer::future_pick`]):
//!   a module uniformly among those completed in the replay, one of its
//!   completions, one of the `steps_per_module` steps that led to it, and the
//!   tuple's reward is still whether its own step completed the module. This
//!   is the future strategy of the paper's Algorithm 3 (the push world's
//!   `[hir] future_k`, [`super::hir`]), with two differences, both
//!   deliberate: the paper stores K = 4 relabels a step with the discounted
//!   reward γ^Δ as the step's reward, where here
//!   the reward stays the true one and bootstrapping carries the value back
//!   (unbiased, as hindsight experience replay has it); and the draw is
//!   balanced over modules, because the modules' completion rates differ by
//!   a factor of thirty (wood against gold), and the rare ones learnt
//!   nothing when positives came in proportion (docs/results/crafting.md).
//! - **Target**: the double-DQN target is clipped to [0, 1]
//!   ([`RETURN_BOUNDS`]), the bounds of every return in this world, for the
//!   modules, the high level and the flat baseline alike.
//! - **Evaluation**: the ten tasks' sketches executed with the learnt
//!   modules (each module followed until it completes; success when the
//!   task's item is held within the episode), beside the same with the
//!   scripted modules of [`crate::crafting::sketch`].
//!
//! Why a trainer of its own rather than the push world's low-level loop
//! ([`super::train`] over a `GoalEnv`): that loop is built around
//! instruction texts (a GRU or bag-of-words encoder, paraphrases, cached
//! goal embeddings) and relabels whole episodes by cycles; here the goals
//! are eight modules, every module's reward is known at every step, and
//! relabeling is a draw at sampling time. The parts are shared: the replay
//! buffer, the double-DQN learner, Adam, checkpoints and metrics files.
//!
//! # The high level and the flat baseline
//! [`CraftHighEnv`] is a [`TaskEnv`] whose actions are the eight modules,
//! each run for `steps_per_module` (T′ = 5) low-level steps by a frozen
//! [`ModuleActor`] (the learnt modules, or the scripted ones); its reward is
//! the task's. With `mask = "open"` it offers only the modules Ω offers
//! ([`Module::applies`]), as the push world's high level can be restricted
//! to its open instructions. With `stop_early` a module hands back to the
//! high level on the step that completes it (the push world's
//! `[high] stop_early`; the paper's T′ is fixed, the default here). [`CraftFlatEnv`] is the same task over the five primitive
//! actions. Both train with the push world's task learner
//! ([`TaskTrainer`]): the same loop, replay, checkpoints and metrics.
//!
//! Every episode draws its random numbers from its own ChaCha8 stream (seed,
//! episode) and checkpoints hold Adam's moments, so a resumed run continues
//! bit for bit.

use super::offpolicy::{
    append_row, evaluate, evaluate_random, random_action, summarize, DqnLearner, EpisodeResult, Mlp, QFunction,
    TaskDqnConfig, TaskRunState, TaskSchedule, TaskTrainer, Tracing,
};
use super::per::PerConfig;
use super::replay::{Batch, Label, ReplayBuffer};
use super::train::{cycle_rng, find_checkpoint, write_checkpoint, TrainError};
use crate::crafting::env::{CraftEnv, EPISODE_STEPS};
use crate::crafting::sketch::ModulePolicy;
use crate::crafting::{Action, CraftState, CraftTask, Module, ACTIONS, OBS_WIDTH, TASKS};
use crate::env::high::{TaskEnv, TaskStep};
use crate::env::EnvError;
use crate::task::Check;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;
use tch::nn;
use tch::Tensor;

/// Number of modules.
pub const MODULES: usize = Module::ALL.len();
/// Width of a module network's input: the observation and the module's one-hot.
pub const INPUT: usize = OBS_WIDTH + MODULES;

/// How the modules' Q-functions are built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ModuleNet {
    /// one network per module (the paper)
    Separate,
    /// one network conditioned on the module's one-hot (the default: see the module docs)
    #[default]
    Shared,
    /// one network over the observation with one output head per module
    Heads,
}

/// How the low level draws the module to follow next among those Ω offers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ModuleDraw {
    /// uniformly
    #[default]
    Uniform,
    /// by how often each fails ([`draw_failing`]), and the failing ones explore more
    Failing,
}

/// The modules' Q-functions over [observation ‖ one-hot module] (module docs).
#[derive(Debug)]
pub enum ModuleQ {
    /// one MLP per module, each over the observation
    Separate(Vec<Mlp>),
    /// one MLP over the observation and the one-hot
    Shared(Mlp),
    /// one MLP over the observation with [`MODULES`] × [`ACTIONS`] outputs: the module picks its head
    Heads(Mlp),
}

impl ModuleQ {
    /// The networks of `kind` with `hidden` widths under `p`.
    pub fn new(p: &nn::Path, kind: ModuleNet, hidden: &[i64]) -> ModuleQ {
        let a = ACTIONS as i64;
        match kind {
            ModuleNet::Separate => ModuleQ::Separate(
                (0..MODULES).map(|m| Mlp::new(&(p / format!("m{m}")), OBS_WIDTH as i64, hidden, a)).collect(),
            ),
            ModuleNet::Shared => ModuleQ::Shared(Mlp::new(&(p / "shared"), INPUT as i64, hidden, a)),
            ModuleNet::Heads => ModuleQ::Heads(Mlp::new(&(p / "heads"), OBS_WIDTH as i64, hidden, a * MODULES as i64)),
        }
    }
}

impl QFunction for ModuleQ {
    fn forward(&self, x: &Tensor) -> Tensor {
        match self {
            ModuleQ::Shared(n) => n.forward(x),
            ModuleQ::Heads(n) => {
                let s = x.narrow(1, 0, OBS_WIDTH as i64);
                let module = x.narrow(1, OBS_WIDTH as i64, MODULES as i64).argmax(1, false);
                let a = ACTIONS as i64;
                let heads = n.forward(&s).view([-1, MODULES as i64, a]);
                heads.gather(1, &module.view([-1, 1, 1]).expand([-1, 1, a], false), false).squeeze_dim(1)
            }
            ModuleQ::Separate(nets) => {
                // each row goes through its own module's network only: the rows are
                // grouped by module, run, and put back in their places
                let s = x.narrow(1, 0, OBS_WIDTH as i64);
                let module = x.narrow(1, OBS_WIDTH as i64, MODULES as i64).argmax(1, false);
                let ms = Vec::<i64>::try_from(&module).expect("module indices");
                let mut rows: Vec<Vec<i64>> = vec![vec![]; MODULES];
                for (i, &m) in ms.iter().enumerate() {
                    rows[m as usize].push(i as i64);
                }
                let mut parts = vec![];
                let mut order = vec![];
                for (m, r) in rows.iter().enumerate().filter(|(_, r)| !r.is_empty()) {
                    let idx = Tensor::from_slice(r).to_device(x.device());
                    parts.push(nets[m].forward(&s.index_select(0, &idx)));
                    order.extend_from_slice(r);
                }
                // rows in grouped order → rows in batch order
                let mut inverse = vec![0i64; order.len()];
                for (k, &i) in order.iter().enumerate() {
                    inverse[i as usize] = k as i64;
                }
                Tensor::cat(&parts, 0).index_select(0, &Tensor::from_slice(&inverse).to_device(x.device()))
            }
        }
    }
}

/// `obs` followed by the one-hot of module `m`.
pub fn module_input(obs: &[f32], m: usize) -> Vec<f32> {
    let mut v = Vec::with_capacity(INPUT);
    v.extend_from_slice(obs);
    v.extend((0..MODULES).map(|k| if k == m { 1.0 } else { 0.0 }));
    v
}

/// A low level the high level can call: the action for `module` in a state.
pub trait ModuleActor {
    /// The action for module `m` (an index in [`Module::ALL`]).
    fn act(&self, state: &CraftState, obs: &[f32], m: usize, rng: &mut ChaCha8Rng) -> Action;
}

/// The scripted modules ([`ModulePolicy`]): the oracle low level.
#[derive(Debug, Clone, Copy, Default)]
pub struct ScriptedModules;

impl ModuleActor for ScriptedModules {
    fn act(&self, state: &CraftState, _obs: &[f32], m: usize, _rng: &mut ChaCha8Rng) -> Action {
        ModulePolicy { module: Module::ALL[m] }.act(state)
    }
}

/// The learnt modules, ε-greedy.
pub struct LearntModules {
    /// the learner (its online network acts)
    pub learner: DqnLearner<ModuleQ>,
    /// ε of acting
    pub epsilon: f64,
}

impl std::fmt::Debug for LearntModules {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LearntModules").field("epsilon", &self.epsilon).finish()
    }
}

impl ModuleActor for LearntModules {
    fn act(&self, _state: &CraftState, obs: &[f32], m: usize, rng: &mut ChaCha8Rng) -> Action {
        let a = self.learner.act(&module_input(obs, m), ACTIONS, None, self.epsilon, rng);
        Action::ALL[a]
    }
}

/// Runs `task`'s sketch with `actor`'s modules from scene `seed`: each module
/// until it completes; whether the task's item was held within the episode.
pub fn run_sketch(task: &'static CraftTask, actor: &impl ModuleActor, seed: u64, rng: &mut ChaCha8Rng) -> bool {
    let mut env = CraftEnv::new(Some(task), EPISODE_STEPS);
    env.reset(seed);
    for module in task.sketch {
        let m = Module::ALL.iter().position(|x| x == module).expect("a module of the sketches");
        loop {
            let a = actor.act(env.state(), env.observation(), m, rng);
            let step = env.step(a);
            if step.terminated {
                return true;
            }
            if step.truncated {
                return false;
            }
            if module.completed_by(&step.outcome) {
                break;
            }
        }
    }
    false
}

/// Success rate of every task's sketch over `episodes` scenes each (seeds
/// `seed`, `seed + 1`, …), in [`TASKS`] order.
pub fn sketch_success(actor: &impl ModuleActor, episodes: u64, seed: u64) -> Vec<f64> {
    let mut rng = cycle_rng(seed, 3, 0);
    TASKS
        .iter()
        .map(|t| {
            (0..episodes).filter(|&e| run_sketch(t, actor, seed + e, &mut rng)).count() as f64 / episodes.max(1) as f64
        })
        .collect()
}

/// Steps a module is given in [`module_success`].
pub const MODULE_STEPS: u32 = 50;

/// Each module alone, from the states the sketches need it in: for module
/// `m` and scene `seed + e`, a task whose sketch holds `m` (the tasks that do
/// take turns) has the modules before `m` executed by the scripted modules,
/// then `actor` follows `m` for at most [`MODULE_STEPS`] steps. Returns, in
/// [`Module::ALL`] order, the share of scenes where `m` completed and the
/// mean steps it took when it did (NaN when it never did). Scenes where the
/// scripted prefix does not finish within an episode are not counted.
pub fn module_success(actor: &impl ModuleActor, episodes: u64, seed: u64) -> Vec<(f64, f64)> {
    let mut rng = cycle_rng(seed, 4, 0);
    Module::ALL
        .iter()
        .enumerate()
        .map(|(m, module)| {
            let tasks: Vec<&'static CraftTask> = TASKS.iter().filter(|t| t.sketch.contains(module)).collect();
            let (mut tried, mut done, mut steps) = (0u64, 0u64, 0u64);
            for e in 0..episodes {
                let task = tasks[e as usize % tasks.len()];
                let mut env = CraftEnv::new(Some(task), EPISODE_STEPS);
                env.reset(seed + e);
                let prefix = &task.sketch[..task.sketch.iter().position(|x| x == module).expect("in the sketch")];
                let mut ready = true;
                for before in prefix {
                    let policy = ModulePolicy { module: *before };
                    ready = (0..EPISODE_STEPS).any(|_| before.completed_by(&env.step(policy.act(env.state())).outcome));
                    if !ready {
                        break;
                    }
                }
                if !ready {
                    continue;
                }
                tried += 1;
                let mut obs = env.state().observation();
                for k in 1..=MODULE_STEPS {
                    let step = env.step(actor.act(env.state(), &obs, m, &mut rng));
                    if module.completed_by(&step.outcome) {
                        done += 1;
                        steps += u64::from(k);
                        break;
                    }
                    obs.copy_from_slice(env.observation());
                }
            }
            let rate = done as f64 / tried.max(1) as f64;
            (rate, if done == 0 { f64::NAN } else { steps as f64 / done as f64 })
        })
        .collect()
}

/// Which learner a crafting run trains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CraftAgent {
    /// the modules
    #[default]
    Low,
    /// the high level over frozen modules
    High,
    /// the flat double DQN on primitive actions
    Flat,
}

impl std::fmt::Display for CraftAgent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            CraftAgent::Low => "low",
            CraftAgent::High => "high",
            CraftAgent::Flat => "flat",
        })
    }
}

/// A crafting run's configuration (`configs/crafting_*.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CraftRunConfig {
    /// run name (the start of the run directory's name)
    pub name: String,
    /// what is trained
    pub agent: CraftAgent,
    /// the task (high, flat): one of the ten of policy sketches
    pub task: String,
    /// run directory of the frozen modules (high); `scripted`: the sketch's scripted modules
    pub low: String,
    /// seed
    pub seed: u64,
    /// libtorch intra-op threads (0: libtorch's default)
    pub threads: i32,
    /// the modules' networks (low)
    pub net: ModuleNet,
    /// low: steps on one module before another is drawn; high: T′, the steps a chosen module runs. Steps.
    pub steps_per_module: u32,
    /// low: probability of relabeling a tuple with a module its step completed. Probability.
    pub relabel_completed: f64,
    /// low: share of each minibatch drawn by future relabeling ([`CraftLowTrainer::future_pick`]):
    /// a module, then one of its completions, then one of the `steps_per_module` steps up to it. Probability.
    pub relabel_future: f64,
    /// ε of the frozen modules: in the low level's sketch evaluation (0.05), under the high level (0.25). Probability.
    pub low_epsilon: f64,
    /// low: probability that a training episode starts with a random inventory ([`exploring_start`]);
    /// 0: every episode starts empty-handed, as every task does. Probability.
    pub exploring_starts: f64,
    /// low: how the next module is drawn among those Ω offers
    pub module_draw: ModuleDraw,
    /// high: which modules may be picked: "all" (the paper) or "open" (those Ω offers, [`Module::applies`])
    pub mask: crate::env::high::InstructionMask,
    /// high: a chosen module stops on the step that completes it, before its T′ steps are up
    /// (false: it runs T′ steps whatever happens, the paper's fixed T′). The push world's
    /// `[high] stop_early`.
    pub stop_early: bool,
    /// the double DQN (`hidden`: each network's widths)
    pub dqn: TaskDqnConfig,
    /// steps, replay, rows, checkpoints, evaluations (`total_steps`: primitive steps for low and flat,
    /// high-level steps for high; `eval_episodes`: per task for low)
    pub schedule: TaskSchedule,
}

impl Default for CraftRunConfig {
    fn default() -> Self {
        CraftRunConfig::defaults(CraftAgent::Low)
    }
}

impl CraftRunConfig {
    /// The defaults for `agent` (the values of `configs/crafting_<agent>.toml`).
    pub fn defaults(agent: CraftAgent) -> CraftRunConfig {
        let dqn = TaskDqnConfig {
            gamma: 0.95,
            batch_size: 64,
            lr: 5e-4,
            target_every: 500,
            eps_end: 0.1,
            eps_fraction: 0.3,
            hidden: vec![128, 128],
            ..TaskDqnConfig::default()
        };
        let schedule = TaskSchedule {
            total_steps: 300_000,
            learning_starts: 20,
            train_every: 2,
            buffer_capacity: 100_000,
            log_every: 100,
            checkpoint_every: 500,
            eval_every: 500,
            eval_episodes: 20,
            eval_epsilon: 0.0,
        };
        let base = CraftRunConfig {
            name: format!("crafting_{agent}"),
            agent,
            task: "gem".into(),
            low: String::new(),
            seed: 0,
            threads: 1,
            net: ModuleNet::Shared,
            steps_per_module: 20,
            relabel_completed: 0.5,
            relabel_future: 0.0,
            low_epsilon: 0.05,
            exploring_starts: 0.0,
            module_draw: ModuleDraw::Uniform,
            mask: crate::env::high::InstructionMask::All,
            stop_early: false,
            dqn,
            schedule,
        };
        match agent {
            // ε reaches its floor after 90,000 steps, as in the 300,000-step runs these extend
            CraftAgent::Low => CraftRunConfig {
                exploring_starts: 0.5,
                relabel_future: 0.5,
                dqn: TaskDqnConfig { eps_fraction: 0.09, ..base.dqn.clone() },
                schedule: TaskSchedule { total_steps: 1_000_000, ..base.schedule.clone() },
                ..base
            },
            // the modules at ε 0.25 under the high level: it breaks a greedy module's loops
            // (along the sketches, 88 % at ε 0.05 and 94 % at 0.25; docs/results/crafting.md)
            CraftAgent::High => CraftRunConfig {
                steps_per_module: 5,
                low: "scripted".into(),
                low_epsilon: 0.25,
                schedule: TaskSchedule {
                    total_steps: 40_000,
                    learning_starts: 50,
                    train_every: 1,
                    ..base.schedule.clone()
                },
                ..base
            },
            CraftAgent::Flat => CraftRunConfig {
                steps_per_module: 1,
                schedule: TaskSchedule {
                    total_steps: 200_000,
                    learning_starts: 50,
                    train_every: 1,
                    ..base.schedule.clone()
                },
                ..base
            },
        }
    }

    /// Reads a configuration file (fields it leaves out keep the low level's defaults
    /// unless its `agent` names another learner: then that learner's).
    pub fn load(path: &Path) -> Result<CraftRunConfig, TrainError> {
        let text = std::fs::read_to_string(path)
            .map_err(|error| TrainError::Io { path: path.display().to_string(), error })?;
        CraftRunConfig::parse(&text).map_err(|e| TrainError::Config(format!("{}: {e}", path.display())))
    }

    /// Parses a configuration's text.
    pub fn parse(text: &str) -> Result<CraftRunConfig, String> {
        #[derive(Deserialize)]
        struct AgentOnly {
            #[serde(default)]
            agent: CraftAgent,
        }
        let a: AgentOnly = toml::from_str(text).map_err(|e| e.to_string())?;
        let mut v: toml::Value = toml::Value::try_from(CraftRunConfig::defaults(a.agent)).map_err(|e| e.to_string())?;
        let over: toml::Value = toml::from_str(text).map_err(|e| e.to_string())?;
        merge(&mut v, over);
        v.try_into().map_err(|e: toml::de::Error| e.to_string())
    }

    /// The configuration as TOML (what a run directory's `config.toml` holds).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a configuration serializes")
    }

    /// The task.
    pub fn task(&self) -> Result<&'static CraftTask, TrainError> {
        CraftTask::named(&self.task).ok_or_else(|| {
            TrainError::Config(format!(
                "task = `{}` is not a crafting task; the tasks are {}",
                self.task,
                CraftTask::names()
            ))
        })
    }

    /// Checks the values; the error names the field.
    pub fn validate(&self) -> Result<(), TrainError> {
        self.dqn.validate().map_err(TrainError::Config)?;
        self.schedule.validate().map_err(TrainError::Config)?;
        if self.dqn.net != super::offpolicy::QNet::Mlp {
            return Err(TrainError::Config(
                "dqn.net = \"grounded\" reads relation instructions in a CLEVR scene; the Crafting learners take `net` at the top level".into(),
            ));
        }
        if self.dqn.shaping != 0.0 {
            return Err(TrainError::Config(format!(
                "dqn.shaping = {}: a Crafting task has no constraint parts to shape by (shaping is the push-world task learners', src/learn/offpolicy.rs)",
                self.dqn.shaping
            )));
        }
        if self.dqn.n_step != 1 {
            return Err(TrainError::Config(format!(
                "dqn.n_step = {}: the Crafting learners store one-step transitions (n-step returns are the push-world task learners', src/learn/offpolicy.rs)",
                self.dqn.n_step
            )));
        }
        if self.agent != CraftAgent::Low {
            self.task()?;
        }
        if self.steps_per_module == 0 {
            return Err(TrainError::Config("steps_per_module must be at least 1".into()));
        }
        for (name, p) in [
            ("relabel_completed", self.relabel_completed),
            ("relabel_future", self.relabel_future),
            ("low_epsilon", self.low_epsilon),
            ("exploring_starts", self.exploring_starts),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(TrainError::Config(format!("{name} = {p} must be in [0, 1]")));
            }
        }
        if self.agent == CraftAgent::High && self.low.is_empty() {
            return Err(TrainError::Config(
                "low = \"\": the high level needs modules (a `hal train low --world crafting` run, or \"scripted\")"
                    .into(),
            ));
        }
        Ok(())
    }
}

fn merge(base: &mut toml::Value, over: toml::Value) {
    match (base, over) {
        (toml::Value::Table(b), toml::Value::Table(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (slot, v) => *slot = v,
    }
}

/// The bounds of every return in this world, to which the double-DQN target
/// is clipped ([`DqnLearner::with_clip`]): a module's reward is a single 1 on
/// the step that completes it, which ends the module's episode, and a task's
/// a single 1 on the step that ends the episode with the item held, so no
/// return exceeds 1. The generic clip of [0, r_max/(1 − γ)] = [0, 20] at
/// γ 0.95 let the Q-values of a diverging run climb above 1 (to 1.19 mean;
/// docs/results/crafting.md).
pub const RETURN_BOUNDS: (f64, f64) = (0.0, 1.0);

/// The modules' learner of a configuration.
pub fn module_learner(cfg: &CraftRunConfig) -> Result<DqnLearner<ModuleQ>, TrainError> {
    tch::manual_seed(cfg.seed as i64);
    let (net, hidden) = (cfg.net, cfg.dqn.hidden.clone());
    DqnLearner::new(cfg.dqn.clone(), RETURN_BOUNDS, |p| ModuleQ::new(&(p / "q"), net, &hidden))?
        .with_clip(RETURN_BOUNDS)
}

/// Loads the modules of a `hal train low --world crafting` run (its final checkpoint).
pub fn load_modules(dir: &Path, epsilon: f64) -> Result<LearntModules, TrainError> {
    let cfg = CraftRunConfig::load(&dir.join("config.toml"))?;
    if cfg.agent != CraftAgent::Low {
        return Err(TrainError::Config(format!("{} is a crafting {} run, not a low level", dir.display(), cfg.agent)));
    }
    let ck = find_checkpoint(dir).ok_or_else(|| TrainError::Checkpoint {
        path: dir.display().to_string(),
        reason: "no checkpoint (checkpoint/state.json) in this run directory".into(),
    })?;
    let mut learner = module_learner(&cfg)?;
    learner.load(&ck)?;
    Ok(LearntModules { learner, epsilon })
}

/// The column names of a low-level run's `metrics.csv`.
pub fn low_metrics_header() -> String {
    let mut h = "row,charts/episodes,charts/steps,charts/updates,charts/epsilon,charts/goals_per_episode,\
                 charts/completions_per_episode,charts/eval_sketch_success,losses/huber,losses/q_mean,\
                 charts/buffer_len,perf/wall_s,perf/steps_per_s"
        .to_string();
    for t in &TASKS {
        h.push_str(&format!(",eval/{}", t.name));
    }
    h
}

/// The modules' training run (module docs).
pub struct CraftLowTrainer {
    /// the configuration
    pub cfg: CraftRunConfig,
    /// the learner
    pub learner: DqnLearner<ModuleQ>,
    /// replay: one tuple per step, its label's `goal` the bits of the modules it completed
    pub buffer: ReplayBuffer,
    /// progress
    pub state: TaskRunState,
    /// each module's running success rate when followed ([`SUCCESS_RATE`] per attempt), for
    /// `module_draw = "failing"`
    pub success: [f64; MODULES],
    /// every held completion of each module: (its step's index among all steps pushed, the index of
    /// its episode's first step), oldest first, for [`Self::future_pick`]
    pub completions: [std::collections::VecDeque<(u64, u64)>; MODULES],
    env: CraftEnv,
}

impl std::fmt::Debug for CraftLowTrainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CraftLowTrainer").field("state", &self.state).finish()
    }
}

/// What a low-level metrics row holds.
#[derive(Debug, Clone, PartialEq)]
pub struct CraftLowMetrics {
    /// row index
    pub row: u64,
    /// the run's progress after the row
    pub state: TaskRunState,
    /// ε at the row's end
    pub epsilon: f64,
    /// drawn modules completed per episode
    pub goals_per_episode: f64,
    /// module completions of any kind per episode
    pub completions_per_episode: f64,
    /// per task, the sketch's success with the learnt modules (empty without an evaluation)
    pub eval: Vec<f64>,
    /// mean Huber loss
    pub loss: f64,
    /// mean Q of the updates
    pub q_mean: f64,
    /// tuples held
    pub buffer_len: usize,
    /// steps per second in this row
    pub steps_per_s: f64,
}

impl CraftLowMetrics {
    /// The CSV row ([`low_metrics_header`]).
    pub fn csv(&self) -> String {
        let mean = if self.eval.is_empty() { f64::NAN } else { self.eval.iter().sum::<f64>() / self.eval.len() as f64 };
        let mut r = format!(
            "{},{},{},{},{:.4},{:.4},{:.4},{:.4},{:.6},{:.4},{},{:.1},{:.1}",
            self.row,
            self.state.episodes,
            self.state.steps,
            self.state.updates,
            self.epsilon,
            self.goals_per_episode,
            self.completions_per_episode,
            mean,
            self.loss,
            self.q_mean,
            self.buffer_len,
            self.state.wall_s,
            self.steps_per_s
        );
        for t in 0..TASKS.len() {
            r.push_str(&format!(",{:.4}", self.eval.get(t).copied().unwrap_or(f64::NAN)));
        }
        r
    }
}

/// The module to follow next: one drawn uniformly among those Ω offers
/// ([`Module::applies`]), or among all when none applies.
pub fn draw_goal(s: &CraftState, rng: &mut ChaCha8Rng) -> usize {
    let open: Vec<usize> = (0..MODULES).filter(|&m| Module::ALL[m].applies(s)).collect();
    if open.is_empty() {
        rng.random_range(0..MODULES)
    } else {
        open[rng.random_range(0..open.len())]
    }
}

/// What an exploring start may put in the inventory: every ingredient and
/// tool a module needs (the raw materials, the intermediate plank and stick,
/// the bridge and the axe that open the treasures' rings).
pub const START_ITEMS: [crate::crafting::Kind; 7] = {
    use crate::crafting::Kind::*;
    [Wood, Iron, Grass, Plank, Stick, Bridge, Axe]
};

/// An exploring start: each of [`START_ITEMS`] is put in `s`'s inventory
/// (one of it) with probability 1/2, and each treasure's ring is opened with
/// probability 1/2 (the water or stone cell above the treasure cleared, as a
/// bridge or an axe would clear it).
///
/// Why: an episode that starts empty-handed reaches the states a late module
/// starts from (a bridge held before the gold, a plank and grass before the
/// bed) only after earlier modules happen to succeed, so those modules are
/// drawn and learnt last and least. And the treasures are two acts deep: the
/// ring is cleared, then the treasure is taken, and a module that has never
/// taken one learns nothing from clearing the ring. An opened ring makes the
/// second act an ordinary walk-and-use, whose value the first act then
/// learns from by bootstrapping. The tasks and the evaluations still start
/// empty-handed with the rings closed.
pub fn exploring_start(s: &mut CraftState, rng: &mut ChaCha8Rng) {
    use crate::crafting::Kind;
    for k in START_ITEMS {
        if rng.random::<bool>() {
            s.give(k, 1);
        }
    }
    let treasures: Vec<(usize, usize)> =
        s.things().filter(|&(_, k)| k == Kind::Gold || k == Kind::Gem).map(|(c, _)| c).collect();
    for (x, y) in treasures {
        if rng.random::<bool>() && matches!(s.at(x, y + 1), Some(Kind::Water | Kind::Stone)) {
            s.set(x, y + 1, None);
        }
    }
}

/// What a low-level checkpoint keeps besides the learner, the replay and the
/// run's progress (`checkpoint/modules.json`).
#[derive(Serialize, Deserialize)]
struct ModuleProgress {
    success: [f64; MODULES],
    completions: [std::collections::VecDeque<(u64, u64)>; MODULES],
}

/// The weight of a running success rate per attempt in [`CraftLowTrainer::success`].
pub const SUCCESS_RATE: f64 = 0.02;

/// The module to follow next, drawn among those Ω offers with weight
/// 1.1 − its running success rate, so that a module that rarely completes
/// is drawn up to 11 times as often as one that always does.
///
/// Why (with [`failing_epsilon`]): a module whose reward has never come has
/// a greedy policy that is some other module's, and its few tries repeat
/// that; drawing it more often, and acting more randomly in it, buys the
/// first completions that relabeling then trains every module from.
pub fn draw_failing(s: &CraftState, success: &[f64; MODULES], rng: &mut ChaCha8Rng) -> usize {
    let open: Vec<usize> = (0..MODULES).filter(|&m| Module::ALL[m].applies(s)).collect();
    let open = if open.is_empty() { (0..MODULES).collect() } else { open };
    let w: Vec<f64> = open.iter().map(|&m| 1.1 - success[m].clamp(0.0, 1.0)).collect();
    let mut x = rng.random::<f64>() * w.iter().sum::<f64>();
    for (k, wk) in w.iter().enumerate() {
        if x < *wk {
            return open[k];
        }
        x -= wk;
    }
    open[open.len() - 1]
}

/// ε of a module with running success rate `success` under `module_draw =
/// "failing"`: at least half its failure rate, and never below the schedule's `eps`.
pub fn failing_epsilon(eps: f64, success: f64) -> f64 {
    eps.max(0.5 * (1.0 - success.clamp(0.0, 1.0)))
}

/// A uniformly drawn set bit of `bits` (which is not 0).
fn some_bit(bits: u32, rng: &mut ChaCha8Rng) -> usize {
    let k = rng.random_range(0..bits.count_ones());
    (0..32).filter(|b| bits >> b & 1 == 1).nth(k as usize).expect("k < the number of set bits")
}

/// The relabeled, module-conditioned minibatch of stored steps (module docs).
pub fn relabel(b: &Batch, p_completed: f64, rng: &mut ChaCha8Rng) -> Batch {
    relabel_with(b, &vec![None; b.len()], p_completed, rng)
}

/// [`relabel`], but tuple `i` gets module `given[i]` where that is `Some`
/// (a future relabel), its reward and terminal flag still whether its own
/// step completed that module.
pub fn relabel_with(b: &Batch, given: &[Option<usize>], p_completed: f64, rng: &mut ChaCha8Rng) -> Batch {
    assert_eq!(given.len(), b.len(), "one module or None per tuple");
    let w = OBS_WIDTH;
    let mut out = Batch::with_capacity(b.len(), INPUT);
    for (i, given) in given.iter().enumerate() {
        let bits = b.goals[i];
        let m = match *given {
            Some(m) => m,
            None if bits != 0 && rng.random::<f64>() < p_completed => some_bit(bits, rng),
            None => rng.random_range(0..MODULES),
        };
        let done = bits >> m & 1 == 1;
        let s = module_input(&b.states[i * w..(i + 1) * w], m);
        let s2 = module_input(&b.next_states[i * w..(i + 1) * w], m);
        let label = Label { goal: m as u32, reward: if done { 1.0 } else { 0.0 }, terminated: done };
        out.push(&s, b.actions[i], &s2, b.truncated[i] > 0.5, label);
    }
    out
}

impl CraftLowTrainer {
    /// A fresh run.
    pub fn new(cfg: CraftRunConfig) -> Result<CraftLowTrainer, TrainError> {
        cfg.validate()?;
        let learner = module_learner(&cfg)?;
        let buffer = ReplayBuffer::new(cfg.schedule.buffer_capacity, OBS_WIDTH)?;
        let state = TaskRunState { episodes: 0, steps: 0, low_steps: 0, updates: 0, rows: 0, wall_s: 0.0 };
        Ok(CraftLowTrainer {
            cfg,
            learner,
            buffer,
            state,
            success: [0.0; MODULES],
            completions: Default::default(),
            env: CraftEnv::new(None, EPISODE_STEPS),
        })
    }

    /// Whether the step budget is spent.
    pub fn finished(&self) -> bool {
        self.state.steps >= self.cfg.schedule.total_steps
    }

    /// A future relabel: a module drawn uniformly among those with a
    /// completion held, one of its completions drawn uniformly, and one of
    /// the `steps_per_module` steps of that episode up to and including it
    /// (none before the episode's start or the oldest step held). Returns
    /// the step's ring slot and the module; `None` while nothing has been
    /// completed.
    ///
    /// Why: relabeling a step only with what that very step completed
    /// teaches a module its last action, and leaves the steps that led there
    /// to bootstrapping from uniformly drawn modules; it also hands every
    /// module positives in proportion to how often it completes, so the gold
    /// (a few dozen completions in a thousand episodes) is drowned by the wood
    /// (a thousand). Here every module that has been completed at all is
    /// relabeled equally often, along the steps that reached it: the
    /// "future" relabeling of hindsight experience replay, the instructions
    /// an episode went on to satisfy (the paper's hindsight instruction relabeling).
    pub fn future_pick(&self, rng: &mut ChaCha8Rng) -> Option<(usize, usize)> {
        let held: Vec<usize> = (0..MODULES).filter(|&m| !self.completions[m].is_empty()).collect();
        if held.is_empty() {
            return None;
        }
        let m = held[rng.random_range(0..held.len())];
        let list = &self.completions[m];
        let (c, start) = list[rng.random_range(0..list.len())];
        let oldest = self.buffer.total_pushed() - self.buffer.len() as u64;
        let horizon = u64::from(self.cfg.steps_per_module.max(1)) - 1;
        let first = start.max(oldest).max(c.saturating_sub(horizon));
        let g = rng.random_range(first..=c);
        // one transition per step, written in order around the ring: step g is in slot g mod capacity
        Some(((g % self.buffer.capacity() as u64) as usize, m))
    }

    /// One metrics row of `log_every` episodes (and an evaluation when due).
    pub fn run_row(&mut self) -> Result<CraftLowMetrics, TrainError> {
        let t0 = Instant::now();
        let steps0 = self.state.steps;
        let sch = self.cfg.schedule.clone();
        let (mut goals, mut completions, mut episodes) = (0u64, 0u64, 0u64);
        let (mut losses, mut qs) = (vec![], vec![]);
        for _ in 0..sch.log_every {
            if self.finished() {
                break;
            }
            let e = self.state.episodes;
            let mut rng = cycle_rng(self.cfg.seed, 1, e);
            let mut obs = self.env.reset(TaskSchedule::episode_seed(self.cfg.seed, e)).to_vec();
            let start = self.buffer.total_pushed();
            // drawn only when asked for, so that a run without them keeps its random stream
            if self.cfg.exploring_starts > 0.0 && rng.random::<f64>() < self.cfg.exploring_starts {
                exploring_start(self.env.state_mut(), &mut rng);
                obs = self.env.state().observation();
            }
            let failing = self.cfg.module_draw == ModuleDraw::Failing;
            let draw = |s: &CraftState, success: &[f64; MODULES], rng: &mut ChaCha8Rng| {
                if failing {
                    draw_failing(s, success, rng)
                } else {
                    draw_goal(s, rng)
                }
            };
            let mut goal = draw(self.env.state(), &self.success, &mut rng);
            let mut on_goal = 0;
            loop {
                let mut eps = self.cfg.dqn.epsilon(self.state.steps, sch.total_steps);
                if failing {
                    eps = failing_epsilon(eps, self.success[goal]);
                }
                let a = self.learner.act(&module_input(&obs, goal), ACTIONS, None, eps, &mut rng);
                let step = self.env.step(Action::ALL[a]);
                let bits = step
                    .modules
                    .iter()
                    .fold(0u32, |acc, m| acc | 1 << Module::ALL.iter().position(|x| x == m).expect("a module"));
                let next = self.env.observation().to_vec();
                let label = Label { goal: bits, reward: 0.0, terminated: false };
                let g = self.buffer.total_pushed();
                self.buffer.push_step(&obs, a as u32, &next, step.truncated, &[label])?;
                let oldest = self.buffer.total_pushed() - self.buffer.len() as u64;
                for (m, list) in self.completions.iter_mut().enumerate() {
                    if bits >> m & 1 == 1 {
                        list.push_back((g, start));
                    }
                    while list.front().is_some_and(|&(c, _)| c < oldest) {
                        list.pop_front();
                    }
                }
                self.state.steps += 1;
                self.state.low_steps += 1;
                completions += u64::from(bits.count_ones());
                on_goal += 1;
                if bits >> goal & 1 == 1 || on_goal >= self.cfg.steps_per_module {
                    let done = bits >> goal & 1;
                    goals += u64::from(done);
                    self.success[goal] += SUCCESS_RATE * (done as f64 - self.success[goal]);
                    goal = draw(self.env.state(), &self.success, &mut rng);
                    on_goal = 0;
                }
                let batch = self.cfg.dqn.batch_size;
                if e >= sch.learning_starts
                    && self.state.steps.is_multiple_of(sch.train_every)
                    && self.buffer.len() >= batch
                {
                    let n = self.buffer.len();
                    let mut slots = Vec::with_capacity(batch);
                    let mut given = Vec::with_capacity(batch);
                    for _ in 0..batch {
                        // drawn only when asked for, so that a run without it keeps its random stream
                        let future = (self.cfg.relabel_future > 0.0 && rng.random::<f64>() < self.cfg.relabel_future)
                            .then(|| self.future_pick(&mut rng))
                            .flatten();
                        let (slot, m) = future.map_or_else(|| (rng.random_range(0..n), None), |(j, m)| (j, Some(m)));
                        slots.push(slot);
                        given.push(m);
                    }
                    let b = relabel_with(&self.buffer.gather(&slots), &given, self.cfg.relabel_completed, &mut rng);
                    self.learner.follow_lr_schedule(self.state.steps);
                    let (u, _) = self.learner.update(&b, None, None);
                    losses.push(u.loss);
                    qs.push(u.q_mean);
                }
                if step.terminated || step.truncated {
                    break;
                }
                obs = next;
            }
            self.state.episodes += 1;
            episodes += 1;
        }
        let eval = if sch.evaluates_after(self.state.rows) {
            self.evaluate(sch.eval_episodes, sch.eval_seed(self.cfg.seed, self.state.rows))
        } else {
            vec![]
        };
        let dt = t0.elapsed().as_secs_f64();
        self.state.wall_s += dt;
        self.state.updates = self.learner.updates;
        let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
        let per = |x: u64| x as f64 / episodes.max(1) as f64;
        let m = CraftLowMetrics {
            row: self.state.rows,
            state: self.state.clone(),
            epsilon: self.cfg.dqn.epsilon(self.state.steps, sch.total_steps),
            goals_per_episode: per(goals),
            completions_per_episode: per(completions),
            eval,
            loss: mean(&losses),
            q_mean: mean(&qs),
            buffer_len: self.buffer.len(),
            steps_per_s: (self.state.steps - steps0) as f64 / dt.max(1e-9),
        };
        self.state.rows += 1;
        Ok(m)
    }

    /// Every task's sketch with the learnt modules (at the run's `low_epsilon`).
    pub fn evaluate(&self, episodes: u64, seed: u64) -> Vec<f64> {
        sketch_success(&Borrowed(&self.learner, self.cfg.low_epsilon), episodes, seed)
    }

    /// Writes weights, Adam, replay and progress to `dir/checkpoint/` atomically.
    pub fn save_checkpoint(&self, dir: &Path) -> Result<(), TrainError> {
        write_checkpoint(dir, |new| {
            self.learner.save(new)?;
            self.buffer.save(&new.join("replay.bin"))?;
            let mp = new.join("modules.json");
            let progress = ModuleProgress { success: self.success, completions: self.completions.clone() };
            std::fs::write(&mp, serde_json::to_string(&progress).expect("module progress serializes"))
                .map_err(|error| TrainError::Io { path: mp.display().to_string(), error })?;
            let sp = new.join("state.json");
            std::fs::write(&sp, serde_json::to_string_pretty(&self.state).expect("state serializes"))
                .map_err(|error| TrainError::Io { path: sp.display().to_string(), error })
        })
    }

    /// Restores what [`Self::save_checkpoint`] wrote.
    pub fn load_checkpoint(&mut self, dir: &Path) -> Result<(), TrainError> {
        let (ck, state) = super::offpolicy::read_checkpoint_state(dir)?;
        self.learner.load(&ck)?;
        self.learner.updates = state.updates;
        let buffer = ReplayBuffer::load(&ck.join("replay.bin"))?;
        if buffer.width() != OBS_WIDTH {
            return Err(TrainError::Checkpoint {
                path: ck.display().to_string(),
                reason: format!("replay rows of {} numbers, a crafting observation has {OBS_WIDTH}", buffer.width()),
            });
        }
        let mp = ck.join("modules.json");
        let text =
            std::fs::read_to_string(&mp).map_err(|error| TrainError::Io { path: mp.display().to_string(), error })?;
        let progress: ModuleProgress = serde_json::from_str(&text)
            .map_err(|e| TrainError::Checkpoint { path: mp.display().to_string(), reason: e.to_string() })?;
        (self.success, self.completions) = (progress.success, progress.completions);
        self.buffer = buffer;
        self.state = state;
        Ok(())
    }
}

/// The trainer's learner as a [`ModuleActor`] without moving it.
struct Borrowed<'a>(&'a DqnLearner<ModuleQ>, f64);

impl ModuleActor for Borrowed<'_> {
    fn act(&self, _state: &CraftState, obs: &[f32], m: usize, rng: &mut ChaCha8Rng) -> Action {
        Action::ALL[self.0.act(&module_input(obs, m), ACTIONS, None, self.1, rng)]
    }
}

/// Appends a low-level metrics row.
pub fn append_low_metrics(path: &Path, m: &CraftLowMetrics) -> Result<(), TrainError> {
    append_row(path, &low_metrics_header(), &m.csv())
}

fn task_step(
    env: &CraftEnv,
    reward: f32,
    terminated: bool,
    truncated: bool,
    low_steps: u32,
    held: Option<bool>,
) -> TaskStep {
    TaskStep {
        state: env.observation().to_vec(),
        reward,
        terminated,
        truncated,
        success: terminated,
        check: Check { parts: vec![vec![terminated]] },
        low_steps,
        pushes: vec![],
        instruction_holds: held,
    }
}

/// The high level's environment: a module per action, run for T′ steps
/// by a frozen [`ModuleActor`] (module docs).
#[derive(Debug)]
pub struct CraftHighEnv<L: ModuleActor> {
    env: CraftEnv,
    low: L,
    steps_per_module: u32,
    /// stop a module on the step that completes it
    stop_early: bool,
    rng: ChaCha8Rng,
    /// with the open mask: which modules Ω offers now
    open: Option<Vec<bool>>,
}

impl<L: ModuleActor> CraftHighEnv<L> {
    /// `task` over the modules of `low`, each chosen module run for `steps_per_module` steps.
    pub fn new(task: &'static CraftTask, low: L, steps_per_module: u32) -> CraftHighEnv<L> {
        CraftHighEnv {
            env: CraftEnv::new(Some(task), EPISODE_STEPS),
            low,
            steps_per_module,
            stop_early: false,
            rng: cycle_rng(0, 5, 0),
            open: None,
        }
    }
    /// With `stop`, a chosen module hands back to the high level on the step
    /// that completes it ([`Module::completed_by`]) rather than running its
    /// T′ steps whatever happens. A module that completes and runs on is
    /// outside what it was trained for (its training episodes draw the next
    /// module on completion), and it spends steps of the episode's 100.
    pub fn with_stop_early(mut self, stop: bool) -> CraftHighEnv<L> {
        self.stop_early = stop;
        self
    }
    /// Offers only the modules Ω offers at each step ([`Module::applies`];
    /// all of them where none applies).
    pub fn with_open_mask(mut self) -> CraftHighEnv<L> {
        self.open = Some(vec![true; MODULES]);
        self.refresh_mask();
        self
    }
    fn refresh_mask(&mut self) {
        if let Some(m) = &mut self.open {
            for (k, slot) in m.iter_mut().enumerate() {
                *slot = Module::ALL[k].applies(self.env.state());
            }
            if !m.iter().any(|&b| b) {
                m.fill(true);
            }
        }
    }
    /// The world now.
    pub fn env(&self) -> &CraftEnv {
        &self.env
    }
    /// The frozen modules.
    pub fn low(&self) -> &L {
        &self.low
    }
    /// [`TaskEnv::step`], calling `on_low(env, step)` after every low-level step.
    pub fn step_with(
        &mut self,
        action: usize,
        mut on_low: impl FnMut(&CraftEnv, &crate::crafting::env::CraftStep),
    ) -> TaskStep {
        let module = Module::ALL[action];
        let (mut reward, mut held, mut n) = (0.0, false, 0);
        for _ in 0..self.steps_per_module {
            let a = self.low.act(self.env.state(), self.env.observation(), action, &mut self.rng);
            let s = self.env.step(a);
            on_low(&self.env, &s);
            n += 1;
            reward += s.reward;
            held |= module.completed_by(&s.outcome);
            if s.terminated || s.truncated {
                self.refresh_mask();
                return task_step(&self.env, reward, s.terminated, s.truncated, n, Some(held));
            }
            if held && self.stop_early {
                break;
            }
        }
        self.refresh_mask();
        task_step(&self.env, reward, false, false, n, Some(held))
    }
}

impl<L: ModuleActor> TaskEnv for CraftHighEnv<L> {
    fn num_actions(&self) -> usize {
        MODULES
    }
    fn state_width(&self) -> usize {
        OBS_WIDTH
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        self.rng = cycle_rng(seed, 5, 0);
        let obs = self.env.reset(seed).to_vec();
        self.refresh_mask();
        Ok(obs)
    }
    fn step(&mut self, action: usize) -> Result<TaskStep, EnvError> {
        Ok(self.step_with(action, |_, _| {}))
    }
    fn action_mask(&self) -> Option<&[bool]> {
        self.open.as_deref()
    }
}

/// The flat baseline's environment: the task over the five primitive actions.
#[derive(Debug, Clone)]
pub struct CraftFlatEnv {
    env: CraftEnv,
}

impl CraftFlatEnv {
    /// `task` over primitive actions.
    pub fn new(task: &'static CraftTask) -> CraftFlatEnv {
        CraftFlatEnv { env: CraftEnv::new(Some(task), EPISODE_STEPS) }
    }
    /// The world now.
    pub fn env(&self) -> &CraftEnv {
        &self.env
    }
}

impl TaskEnv for CraftFlatEnv {
    fn num_actions(&self) -> usize {
        ACTIONS
    }
    fn state_width(&self) -> usize {
        OBS_WIDTH
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        Ok(self.env.reset(seed).to_vec())
    }
    fn step(&mut self, action: usize) -> Result<TaskStep, EnvError> {
        let s = self.env.step(Action::ALL[action]);
        Ok(task_step(&self.env, s.reward, s.terminated, s.truncated, 1, None))
    }
    fn action_mask(&self) -> Option<&[bool]> {
        None
    }
}

/// The modules a high-level run stands on.
#[derive(Debug)]
pub enum AnyModules {
    /// the scripted modules
    Scripted(ScriptedModules),
    /// learnt ones
    Learnt(Box<LearntModules>),
}

impl ModuleActor for AnyModules {
    fn act(&self, state: &CraftState, obs: &[f32], m: usize, rng: &mut ChaCha8Rng) -> Action {
        match self {
            AnyModules::Scripted(s) => s.act(state, obs, m, rng),
            AnyModules::Learnt(l) => l.act(state, obs, m, rng),
        }
    }
}

/// The modules `low` names: `scripted`, or a low-level run directory.
pub fn modules(low: &str, epsilon: f64) -> Result<AnyModules, TrainError> {
    if low == "scripted" {
        Ok(AnyModules::Scripted(ScriptedModules))
    } else {
        Ok(AnyModules::Learnt(Box::new(load_modules(Path::new(low), epsilon)?)))
    }
}

/// A crafting task environment: the high level's or the flat one's.
#[derive(Debug)]
pub enum AnyCraftEnv {
    /// modules as actions
    High(Box<CraftHighEnv<AnyModules>>),
    /// primitive actions
    Flat(CraftFlatEnv),
}

impl TaskEnv for AnyCraftEnv {
    fn num_actions(&self) -> usize {
        match self {
            AnyCraftEnv::High(e) => e.num_actions(),
            AnyCraftEnv::Flat(e) => e.num_actions(),
        }
    }
    fn state_width(&self) -> usize {
        OBS_WIDTH
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        match self {
            AnyCraftEnv::High(e) => e.reset(seed),
            AnyCraftEnv::Flat(e) => e.reset(seed),
        }
    }
    fn step(&mut self, action: usize) -> Result<TaskStep, EnvError> {
        match self {
            AnyCraftEnv::High(e) => e.step(action),
            AnyCraftEnv::Flat(e) => e.step(action),
        }
    }
    fn action_mask(&self) -> Option<&[bool]> {
        match self {
            AnyCraftEnv::High(e) => e.action_mask(),
            AnyCraftEnv::Flat(e) => e.action_mask(),
        }
    }
}

/// The task environment of a high or flat configuration.
pub fn task_env(cfg: &CraftRunConfig) -> Result<AnyCraftEnv, TrainError> {
    let task = cfg.task()?;
    Ok(match cfg.agent {
        CraftAgent::High => {
            let env = CraftHighEnv::new(task, modules(&cfg.low, cfg.low_epsilon)?, cfg.steps_per_module)
                .with_stop_early(cfg.stop_early);
            let open = cfg.mask == crate::env::high::InstructionMask::Open;
            AnyCraftEnv::High(Box::new(if open { env.with_open_mask() } else { env }))
        }
        CraftAgent::Flat => AnyCraftEnv::Flat(CraftFlatEnv::new(task)),
        CraftAgent::Low => return Err(TrainError::Config("the low level has no task environment".into())),
    })
}

/// The task learner of a high or flat configuration.
pub fn task_trainer(cfg: &CraftRunConfig) -> Result<TaskTrainer<AnyCraftEnv, Mlp>, TrainError> {
    let env = task_env(cfg)?;
    tch::manual_seed(cfg.seed as i64);
    let (w, n, hidden) = (OBS_WIDTH as i64, env.num_actions() as i64, cfg.dqn.hidden.clone());
    let learner = DqnLearner::new(cfg.dqn.clone(), RETURN_BOUNDS, |p| Mlp::new(&(p / "q"), w, &hidden, n))?
        .with_clip(RETURN_BOUNDS)?;
    TaskTrainer::new(env, learner, cfg.schedule.clone(), &PerConfig::default(), cfg.seed)
}

/// A success rate and a mean return.
pub type SuccessAndReturn = (f64, f64);

/// Success rate and mean return of a task learner over `episodes` episodes, and of uniform random actions.
pub fn evaluate_task(
    trainer: &mut TaskTrainer<AnyCraftEnv, Mlp>,
    episodes: u64,
    epsilon: f64,
    seed: u64,
) -> Result<(SuccessAndReturn, SuccessAndReturn), TrainError> {
    let learned: Vec<EpisodeResult> = evaluate(&mut trainer.env, &trainer.learner, episodes, epsilon, seed)?;
    Ok((summarize(&learned), random_task(trainer, episodes, seed)?))
}

/// Success rate and mean return of uniform random actions in a task
/// learner's environment, over the episodes [`evaluate_task`] evaluates.
pub fn random_task(
    trainer: &mut TaskTrainer<AnyCraftEnv, Mlp>,
    episodes: u64,
    seed: u64,
) -> Result<SuccessAndReturn, TrainError> {
    Ok(summarize(&evaluate_random(&mut trainer.env, episodes, seed)?))
}

impl AnyCraftEnv {
    /// The world now.
    pub fn world(&self) -> &CraftEnv {
        match self {
            AnyCraftEnv::High(e) => e.env(),
            AnyCraftEnv::Flat(e) => e.env(),
        }
    }
}

/// One evaluated episode, step by step: what `hal eval high|flat --world
/// crafting --failures N` prints; at the end, what was held: (item, count),
/// the non-zero counts in kind order.
pub type EpisodeTrace = super::offpolicy::EpisodeTrace<Vec<(crate::crafting::Kind, u32)>>;

/// The steps of a crafting episode as one line (modules or actions by name; see
/// [`super::offpolicy::EpisodeTrace::steps_line`]).
pub fn steps_line(e: &EpisodeTrace, high: bool) -> String {
    e.steps_line(|a| if high { Module::ALL[a].name() } else { format!("{:?}", Action::ALL[a]).to_lowercase() })
}

/// What was held at the end, `wood 1, bridge 1` (or `nothing`).
pub fn held_line(e: &EpisodeTrace) -> String {
    if e.end.is_empty() {
        return "nothing".into();
    }
    e.end.iter().map(|(k, n)| format!("{k} {n}")).collect::<Vec<_>>().join(", ")
}

/// The episodes [`evaluate_task`] runs for the learner (the same seeds and
/// draws, so the same episodes), each written down step by step.
pub fn trace_task(
    trainer: &mut TaskTrainer<AnyCraftEnv, Mlp>,
    episodes: u64,
    epsilon: f64,
    seed: u64,
) -> Result<(Vec<EpisodeTrace>, SuccessAndReturn), TrainError> {
    let held = |env: &AnyCraftEnv, _: &TaskStep| {
        let inventory = *env.world().state().inventory();
        crate::crafting::Kind::ALL
            .iter()
            .filter(|k| inventory[k.index()] > 0)
            .map(|&k| (k, inventory[k.index()]))
            .collect()
    };
    let mut env = Tracing::new(&mut trainer.env, held);
    let results = evaluate(&mut env, &trainer.learner, episodes, epsilon, seed)?;
    Ok((env.into_traces(), summarize(&results)))
}

/// A uniformly random module (or action) sequence's success on `task`, as
/// a reference line (modules: scripted, T′ = 5, among those Ω offers with `open`).
pub fn random_success(task: &'static CraftTask, high: bool, open: bool, episodes: u64, seed: u64) -> f64 {
    let mut env: AnyCraftEnv = if high {
        let e = CraftHighEnv::new(task, AnyModules::Scripted(ScriptedModules), 5);
        AnyCraftEnv::High(Box::new(if open { e.with_open_mask() } else { e }))
    } else {
        AnyCraftEnv::Flat(CraftFlatEnv::new(task))
    };
    let mut rng = cycle_rng(seed, 7, 0);
    let mut wins = 0;
    for e in 0..episodes {
        env.reset(seed + e).expect("a crafting reset does not fail");
        loop {
            let a = random_action(env.num_actions(), env.action_mask(), &mut rng);
            let s = env.step(a).expect("a crafting step does not fail");
            if s.terminated {
                wins += 1;
            }
            if s.terminated || s.truncated {
                break;
            }
        }
    }
    wins as f64 / episodes.max(1) as f64
}

#[cfg(test)]
mod tests;
