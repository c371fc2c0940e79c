//! The high-level agent that acts in language, and its baselines (paper
//! §4.3, §5.2, Fig. 5, App. C and H.4): configuration (`configs/high_*.toml`,
//! `configs/flat_*.toml`), the frozen low-level policy, and the
//! environments `hal train high|flat` and `hal eval high|flat` run.
//!
//! - **HAL** (`agent = "high"`): a double DQN over the state observation picks
//!   one of the low level's instructions I (the 80 meanings of
//!   `clevr_standard`, one sentence each); the frozen low-level policy of a
//!   `hal train low` run follows it greedily for T′ = 5 pushes.
//! - **Flat DDQN** (`agent = "flat"`): a double DQN with the same MLP on the
//!   40 pushes, each a step, over 100 × T′ = 500 pushes per episode; its
//!   budget is counted in low-level steps, so one HAL step costs it 5.
//! - **Random instructions**: `hal eval high --random` (uniform over I), and
//!   random pushes with `hal eval flat --random`.
//!
//! The low level is loaded from its run directory (config.toml and
//! checkpoint): its encoder reads one text per meaning, the meaning's
//! canonical sentence, and the embeddings of all of I are computed once, so
//! a low-level action costs one attention-network pass.
//!
//! **The oracle low level** (`low_policy = "oracle"`, `--low-policy oracle`):
//! the scripted oracle of [`crate::env::oracle`] carries out each
//! instruction instead of the learned network, with the same I (the
//! instruction set of the `low` run directory, so both high levels choose
//! among the same actions) and the same `low_epsilon`. Why: it separates
//! the two halves of the hierarchy. Where HAL fails over the learned low
//! level, HAL over the oracle says whether a better low level would fix it
//! (the high level learns over the oracle) or not (the high level is what
//! fails); random instructions over the oracle are the matching baseline.
//! It is a diagnostic, not the paper's agent: the oracle looks one or two
//! pushes ahead on the real backend, which a learned policy cannot.

use super::ddqn::Agent;
use super::env::{self as lenv, BackendKind, LowConfig, Setup};
use super::grounded::{programs_of, GroundedQ, Grounding, TaskQ};
use super::offpolicy::{DqnLearner, Mlp, QNet, TaskDqnConfig, TaskSchedule, TaskTrainer};
use super::per::PerConfig;
use super::sac::{AnySentenceEnv, SacConfig, SacTrainer, SentenceEnv};
use super::train::{TrainError, Trainer};
use crate::env::high::{
    FlatEnv, HighLevelConfig, HighLevelEnv, InstructionMask, LowPolicy, ObjectOrder, OraclePolicy, PushTaskEnv,
    TaskEnv, TaskStep,
};
use crate::env::{EnvError, LowLevelEnv};
use crate::program::Program;
use crate::scene::Scene;
use crate::task::Task;
use hal_kinematic::KinematicBackend;
use hal_physics::Backend;
use hal_rapier::RapierBackend;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tch::Tensor;

/// Which task learner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum AgentKind {
    /// HAL: instructions as actions over a frozen low level
    High,
    /// the flat double DQN on pushes
    Flat,
}

impl std::fmt::Display for AgentKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            AgentKind::High => "high",
            AgentKind::Flat => "flat",
        })
    }
}

/// Who carries out HAL's instructions (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum LowKind {
    /// the learned network of the `low` run directory (the paper's HAL)
    #[default]
    Learned,
    /// the scripted oracle, over the instruction set of the `low` run directory
    Oracle,
}

impl std::fmt::Display for LowKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LowKind::Learned => "learned",
            LowKind::Oracle => "oracle",
        })
    }
}

/// How HAL's high level chooses its instruction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Algo {
    /// a double DQN over the instructions of I (the paper's HAL)
    #[default]
    Dqn,
    /// SAC over the sentence generator's latent space (`generator`; App. A, Fig. 7; [`super::sac`])
    Sac,
}

impl std::fmt::Display for Algo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Algo::Dqn => "dqn",
            Algo::Sac => "sac",
        })
    }
}

/// A task learner's configuration (`configs/high_paper.toml` has the paper's values).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskRunConfig {
    /// Run name; runs go to `runs/<name>__<seed>__<time>` unless `--out` is given.
    pub name: String,
    /// Seed of the run (weights, exploration, episodes).
    pub seed: u64,
    /// `high` (HAL) or `flat` (double DQN on pushes).
    pub agent: AgentKind,
    /// Task: a shipped name (`object_ordering`, …) or a path to a task file.
    pub task: String,
    /// Physics backend.
    pub backend: BackendKind,
    /// Run directory of the frozen low-level policy (`hal train low`; agent = high only).
    pub low: String,
    /// ε of the low level's actions (paper: greedy, 0). Probability.
    pub low_epsilon: f64,
    /// Who follows the instructions: `learned` (the network of `low`, the paper) or
    /// `oracle` (the scripted oracle over `low`'s instruction set; module docs).
    pub low_policy: LowKind,
    /// libtorch intra-op threads. Threads.
    pub threads: i32,
    /// The high-level environment: steps per episode, T′ (the flat agent gets max_steps × T′ pushes).
    pub high: HighLevelConfig,
    /// Steps, learning start, replay size, logging, checkpoints, evaluation.
    pub schedule: TaskSchedule,
    /// Double DQN and the MLP's widths.
    pub dqn: TaskDqnConfig,
    /// Minibatch sampling: uniform (the standard tasks) or prioritized (the diverse ones).
    pub replay: PerConfig,
    /// HAL's learner: `dqn` over I, or `sac` over the sentence generator's latents.
    pub algo: Algo,
    /// Run directory of the sentence generator (`hal train generator`; algo = sac only).
    pub generator: String,
    /// SAC's settings (algo = sac).
    pub sac: SacConfig,
}

impl Default for TaskRunConfig {
    fn default() -> Self {
        TaskRunConfig {
            name: "high".into(),
            seed: 0,
            agent: AgentKind::High,
            task: "object_ordering".into(),
            backend: BackendKind::Rapier,
            low: String::new(),
            low_epsilon: 0.0,
            low_policy: LowKind::Learned,
            threads: 1,
            high: HighLevelConfig::default(),
            schedule: TaskSchedule::default(),
            dqn: TaskDqnConfig::default(),
            replay: PerConfig::default(),
            algo: Algo::Dqn,
            generator: String::new(),
            sac: SacConfig::default(),
        }
    }
}

/// Named presets (`--preset`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TaskPreset {
    /// a few minutes on one core: 4,000 steps, learning after 10 episodes,
    /// the DQN's lr 1e-3, batches of 64 and MLPs of 128-128 (DQN and SAC)
    Quick,
}

impl TaskRunConfig {
    /// Reads a TOML file; errors name the file and the offending key.
    pub fn load(path: &Path) -> Result<TaskRunConfig, TrainError> {
        let text = std::fs::read_to_string(path)
            .map_err(|error| TrainError::Io { path: path.display().to_string(), error })?;
        TaskRunConfig::parse(&text).map_err(|e| TrainError::Config(format!("{}: {e}", path.display())))
    }

    /// Parses TOML text.
    pub fn parse(text: &str) -> Result<TaskRunConfig, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    /// The TOML text (the frozen copy in a run directory).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a config serializes")
    }

    /// Applies a preset.
    pub fn apply_preset(&mut self, p: TaskPreset) {
        match p {
            TaskPreset::Quick => {
                self.name = format!("quick_{}", self.agent);
                self.schedule = TaskSchedule {
                    total_steps: 4_000,
                    learning_starts: 10,
                    train_every: 1,
                    buffer_capacity: 20_000,
                    log_every: 5,
                    checkpoint_every: 10,
                    eval_every: 0,
                    eval_episodes: 0,
                    eval_epsilon: 0.0,
                };
                self.dqn.lr = 1e-3;
                self.dqn.batch_size = 64;
                self.dqn.hidden = vec![128, 128];
                self.dqn.target_every = 100;
                self.sac.batch_size = 64;
                self.sac.hidden = vec![128, 128];
            }
        }
    }

    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), TrainError> {
        let c = |s: String| TrainError::Config(s);
        self.schedule.validate().map_err(c)?;
        self.dqn.validate().map_err(c)?;
        self.replay.validate().map_err(c)?;
        self.high.validate().map_err(c)?;
        if self.agent == AgentKind::High && self.low.is_empty() {
            return Err(c("agent = high needs `low`, the run directory of a trained low level (--low)".into()));
        }
        if self.agent == AgentKind::Flat && self.low_policy == LowKind::Oracle {
            return Err(c("low_policy = \"oracle\" is HAL's low level: a flat agent acts on pushes itself".into()));
        }
        if self.agent == AgentKind::Flat && self.high.order != ObjectOrder::Scene {
            return Err(c(format!(
                "high.order = \"{}\" is for HAL: a flat agent's pushes name objects by their row, so its rows keep the scene's order",
                if self.high.order == ObjectOrder::Sorted { "sorted" } else { "kinds" }
            )));
        }
        if self.dqn.net == QNet::Grounded {
            if self.agent != AgentKind::High {
                return Err(c(
                    "dqn.net = \"grounded\" is HAL's: a flat agent's actions are pushes, not instructions".into()
                ));
            }
            if self.high.order == ObjectOrder::Kinds {
                return Err(c(
                    "dqn.net = \"grounded\" reads the object rows (it builds the kind slots itself): use high.order = \"scene\" or \"sorted\"".into(),
                ));
            }
        }
        if self.algo == Algo::Sac {
            if self.agent != AgentKind::High {
                return Err(c("algo = sac is a high level over the generator: it needs agent = high".into()));
            }
            if self.generator.is_empty() {
                return Err(c(
                    "algo = sac needs `generator`, the run directory of a trained sentence generator (--generator)"
                        .into(),
                ));
            }
            if self.replay.prioritized {
                return Err(c("algo = sac samples its replay uniformly (replay.prioritized = false)".into()));
            }
            self.sac.validate().map_err(c)?;
        }
        if !(0.0..=1.0).contains(&self.low_epsilon) {
            return Err(c(format!("low_epsilon = {} must be in [0, 1]", self.low_epsilon)));
        }
        if self.threads < 1 {
            return Err(c(format!("threads = {} must be at least 1", self.threads)));
        }
        Ok(())
    }

    /// The task.
    pub fn load_task(&self) -> Result<Task, TrainError> {
        Task::resolve(&self.task).map_err(|e| TrainError::Config(format!("task: {e}")))
    }
}

/// The frozen low-level policy of a `hal train low` run: greedy (or ε-greedy)
/// actions of its Q-network, each goal read as its meaning's canonical text.
pub struct LearnedLow {
    agent: Agent,
    table: Tensor,
    epsilon: f64,
    rng: ChaCha8Rng,
    label: String,
}

impl std::fmt::Debug for LearnedLow {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LearnedLow").field("label", &self.label).finish()
    }
}

impl LearnedLow {
    /// Loads the low level of run directory `dir`; returns it with its
    /// configuration and instruction set.
    pub fn load(dir: &Path, epsilon: f64, seed: u64) -> Result<(LearnedLow, LowConfig, Setup), TrainError> {
        let cfg_path = dir.join("config.toml");
        if !cfg_path.exists() {
            return Err(TrainError::Config(format!(
                "{} is not a low-level run directory (no config.toml); train one with `hal train low`",
                dir.display()
            )));
        }
        let cfg = LowConfig::load(&cfg_path)?;
        let setup = Setup::new(&cfg)?;
        let features = crate::env::FEATURES;
        let mut agent = lenv::make_agent(&cfg, &setup, features, None)?;
        let ck = Trainer::<lenv::AnyEnv>::checkpoint_dir(dir).ok_or_else(|| TrainError::Checkpoint {
            path: dir.display().to_string(),
            reason: "no checkpoint in this low-level run directory".into(),
        })?;
        agent.load(&ck)?;
        // one text per meaning: its canonical sentence (the first of its texts)
        let (texts, first) = setup.goals.flat();
        let mut mask = vec![false; texts.len()];
        first.iter().for_each(|&f| mask[f] = true);
        agent.restrict_texts(&mask);
        let meanings: Vec<u32> = (0..setup.set.meanings().len() as u32).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let table = tch::no_grad(|| {
            let p = agent.online.encoder().prepare(&meanings, &mut rng);
            agent.online.encoder().forward(&p, false)
        });
        let label = format!("{} ({:?}, encoder {})", dir.display(), cfg.backend, cfg.encoder);
        Ok((LearnedLow { agent, table, epsilon, rng: ChaCha8Rng::seed_from_u64(seed ^ 0x10E), label }, cfg, setup))
    }

    /// Greedy action of a state under meaning `m`.
    pub fn greedy(&self, state: &[f32], m: usize) -> usize {
        tch::no_grad(|| {
            let s = Tensor::from_slice(state).view([1, -1]);
            let g = self.table.get(m as i64).unsqueeze(0);
            self.agent.online.forward_embedded(&s, &g, false).argmax(1, false).int64_value(&[0]) as usize
        })
    }
}

impl<B: Backend> LowPolicy<B> for LearnedLow {
    fn act(&mut self, env: &mut LowLevelEnv<B>) -> Result<usize, EnvError> {
        let n = env.num_actions();
        if self.epsilon > 0.0 && self.rng.random::<f64>() < self.epsilon {
            return Ok(self.rng.random_range(0..n));
        }
        let m =
            env.goal().ok_or_else(|| EnvError::Config("the low level's goal is not a meaning of its set".into()))?;
        Ok(self.greedy(&env.observation().state, m))
    }
    fn name(&self) -> String {
        format!("learned low level {}", self.label)
    }
}

/// HAL's frozen low level: the learned network or the scripted oracle
/// (module docs), each ε-greedy with the run's `low_epsilon`.
#[derive(Debug)]
pub enum FrozenLow {
    /// the network of a `hal train low` run
    Learned(LearnedLow),
    /// the scripted oracle; its ε-random pushes come from `rng`
    Oracle {
        /// the oracle
        oracle: OraclePolicy,
        /// probability of a uniformly random push
        epsilon: f64,
        /// the draws of ε
        rng: ChaCha8Rng,
    },
}

impl<B: Backend> LowPolicy<B> for FrozenLow {
    fn act(&mut self, env: &mut LowLevelEnv<B>) -> Result<usize, EnvError> {
        match self {
            FrozenLow::Learned(l) => l.act(env),
            FrozenLow::Oracle { oracle, epsilon, rng } => {
                if *epsilon > 0.0 && rng.random::<f64>() < *epsilon {
                    return Ok(rng.random_range(0..env.num_actions()));
                }
                LowPolicy::<B>::act(oracle, env)
            }
        }
    }
    fn name(&self) -> String {
        match self {
            FrozenLow::Learned(l) => LowPolicy::<B>::name(l),
            FrozenLow::Oracle { .. } => "the scripted oracle".into(),
        }
    }
}

/// A task environment of either agent on either backend.
pub enum AnyTaskEnv {
    /// HAL on the kinematic backend
    HighKinematic(Box<HighLevelEnv<KinematicBackend, FrozenLow>>),
    /// HAL on rapier
    HighRapier(Box<HighLevelEnv<RapierBackend, FrozenLow>>),
    /// flat on the kinematic backend
    FlatKinematic(Box<FlatEnv<KinematicBackend>>),
    /// flat on rapier
    FlatRapier(Box<FlatEnv<RapierBackend>>),
}

macro_rules! each {
    ($s:expr, $e:ident => $body:expr) => {
        match $s {
            AnyTaskEnv::HighKinematic($e) => $body,
            AnyTaskEnv::HighRapier($e) => $body,
            AnyTaskEnv::FlatKinematic($e) => $body,
            AnyTaskEnv::FlatRapier($e) => $body,
        }
    };
}

impl TaskEnv for AnyTaskEnv {
    fn num_actions(&self) -> usize {
        each!(self, e => e.num_actions())
    }
    fn state_width(&self) -> usize {
        each!(self, e => e.state_width())
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        each!(self, e => e.reset(seed))
    }
    fn step(&mut self, action: usize) -> Result<TaskStep, EnvError> {
        each!(self, e => e.step(action))
    }
    fn action_mask(&self) -> Option<&[bool]> {
        each!(self, e => e.action_mask())
    }
}

impl PushTaskEnv for AnyTaskEnv {
    fn task(&self) -> &Task {
        each!(self, e => e.task())
    }
    fn scene(&self) -> &Scene {
        each!(self, e => e.scene())
    }
}

impl AnyTaskEnv {
    /// HAL's instructions, in action order, with their texts (`None` for the flat agent).
    pub fn instruction_programs(&self) -> Option<Vec<(Program, String)>> {
        fn of<B: Backend>(e: &HighLevelEnv<B, FrozenLow>) -> Vec<(Program, String)> {
            programs_of(e.low().supervisor().instructions(), e.instructions().iter().copied())
        }
        match self {
            AnyTaskEnv::HighKinematic(e) => Some(of(e)),
            AnyTaskEnv::HighRapier(e) => Some(of(e)),
            AnyTaskEnv::FlatKinematic(_) | AnyTaskEnv::FlatRapier(_) => None,
        }
    }

    /// The text of action `a`: the instruction for HAL, the push for flat.
    pub fn action_text(&self, a: usize) -> String {
        match self {
            AnyTaskEnv::HighKinematic(e) => e.instruction_text(a).to_string(),
            AnyTaskEnv::HighRapier(e) => e.instruction_text(a).to_string(),
            AnyTaskEnv::FlatKinematic(_) | AnyTaskEnv::FlatRapier(_) => {
                let d = hal_physics::Direction::ALL[a % 8];
                format!("push object {} {d:?}", a / 8)
            }
        }
    }
}

/// The frozen low level of `cfg.low` (or the oracle over its instruction
/// set, with `low_policy = "oracle"`) and that set; it must have been trained
/// in the task's setting.
fn load_low(cfg: &TaskRunConfig, task: &Task) -> Result<(FrozenLow, crate::family::InstructionSet), TrainError> {
    let (low, low_cfg, setup) = LearnedLow::load(Path::new(&cfg.low), cfg.low_epsilon, cfg.seed)?;
    if low_cfg.setting != task.setting {
        return Err(TrainError::Config(format!(
            "the task {} is set in the {} setting, the low level {} was trained in the {} setting",
            task.name, task.setting, cfg.low, low_cfg.setting
        )));
    }
    let low = match cfg.low_policy {
        LowKind::Learned => FrozenLow::Learned(low),
        LowKind::Oracle => FrozenLow::Oracle {
            oracle: OraclePolicy::seeded(cfg.seed ^ 0x0AC1E),
            epsilon: cfg.low_epsilon,
            rng: ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x10E),
        },
    };
    Ok((low, setup.set))
}

/// The environment of `cfg` (for HAL, with the frozen low level loaded from `cfg.low`).
pub fn make_task_env(cfg: &TaskRunConfig) -> Result<AnyTaskEnv, TrainError> {
    let task = cfg.load_task()?;
    let env_err = |e: EnvError| TrainError::Config(e.to_string());
    Ok(match cfg.agent {
        AgentKind::High => {
            let (low, set) = load_low(cfg, &task)?;
            match cfg.backend.kinematic_config() {
                Some(k) => AnyTaskEnv::HighKinematic(Box::new(
                    HighLevelEnv::new(KinematicBackend::new(k), set, task, low, cfg.high).map_err(env_err)?,
                )),
                None => AnyTaskEnv::HighRapier(Box::new(
                    HighLevelEnv::new(RapierBackend::default(), set, task, low, cfg.high).map_err(env_err)?,
                )),
            }
        }
        AgentKind::Flat => {
            let steps = cfg.high.max_steps * cfg.high.steps_per_instruction;
            match cfg.backend.kinematic_config() {
                Some(k) => AnyTaskEnv::FlatKinematic(Box::new(
                    FlatEnv::new(KinematicBackend::new(k), task, steps).map_err(env_err)?,
                )),
                None => AnyTaskEnv::FlatRapier(Box::new(
                    FlatEnv::new(RapierBackend::default(), task, steps).map_err(env_err)?,
                )),
            }
        }
    })
}

/// The generator's high level of `cfg` (algo = sac): the frozen low level of
/// `cfg.low` behind the sentence generator of `cfg.generator`.
pub fn make_sentence_env(cfg: &TaskRunConfig) -> Result<AnySentenceEnv, TrainError> {
    let task = cfg.load_task()?;
    let env_err = |e: EnvError| TrainError::Config(e.to_string());
    let (low, set) = load_low(cfg, &task)?;
    let decoder = super::generator::Decoder::load(Path::new(&cfg.generator))?;
    let scale = cfg.sac.noise_scale;
    Ok(match cfg.backend.kinematic_config() {
        Some(k) => AnySentenceEnv::Kinematic(Box::new(SentenceEnv::new(
            HighLevelEnv::new(KinematicBackend::new(k), set, task, low, cfg.high).map_err(env_err)?,
            decoder,
            scale,
        )?)),
        None => AnySentenceEnv::Rapier(Box::new(SentenceEnv::new(
            HighLevelEnv::new(RapierBackend::default(), set, task, low, cfg.high).map_err(env_err)?,
            decoder,
            scale,
        )?)),
    })
}

/// A SAC trainer for `cfg` (algo = sac).
pub fn make_sac_trainer(cfg: &TaskRunConfig) -> Result<SacTrainer<AnySentenceEnv>, TrainError> {
    SacTrainer::new(make_sentence_env(cfg)?, cfg.sac.clone(), cfg.schedule.clone(), cfg.seed)
}

/// The learner of `cfg` for an environment.
pub fn make_learner(cfg: &TaskRunConfig, env: &AnyTaskEnv) -> Result<DqnLearner<TaskQ>, TrainError> {
    tch::manual_seed(cfg.seed as i64);
    let t = env.task();
    let rewards = (t.reward_otherwise as f64, t.reward_success as f64);
    let (w, n) = (env.state_width() as i64, env.num_actions() as i64);
    let hidden = cfg.dqn.hidden.clone();
    match cfg.dqn.net {
        QNet::Mlp => DqnLearner::new(cfg.dqn.clone(), rewards, |p| TaskQ::Mlp(Mlp::new(&(p / "q"), w, &hidden, n))),
        QNet::Grounded => {
            let programs = env.instruction_programs().ok_or_else(|| {
                TrainError::Config("dqn.net = \"grounded\" is HAL's: a flat agent's actions are pushes".into())
            })?;
            let named: Vec<(&Program, &str)> = programs.iter().map(|(p, t)| (p, t.as_str())).collect();
            let objects = env.state_width() / crate::env::FEATURES;
            let (pair, grounding) = (cfg.dqn.pair_hidden.clone(), cfg.dqn.grounding);
            let build = |p: &tch::nn::Path| GroundedQ::new(&(p / "q"), &named, objects, &hidden, &pair, grounding);
            // build once outside the learner to report a bad instruction as an error
            build(&tch::nn::VarStore::new(tch::Device::Cpu).root()).map_err(TrainError::Config)?;
            DqnLearner::new(cfg.dqn.clone(), rewards, |p| TaskQ::Grounded(build(p).expect("checked above")))
        }
    }
}

/// A trainer for `cfg`, resumed from `dir` when it holds a checkpoint.
pub fn make_trainer(cfg: &TaskRunConfig) -> Result<TaskTrainer<AnyTaskEnv, TaskQ>, TrainError> {
    let env = make_task_env(cfg)?;
    let learner = make_learner(cfg, &env)?;
    TaskTrainer::new(env, learner, cfg.schedule.clone(), &cfg.replay, cfg.seed)
}

/// The run directory of a checkpoint argument (the run, or its checkpoint/).
pub fn run_dir(p: &Path) -> PathBuf {
    if p.join("state.json").exists() {
        p.parent().map(Path::to_path_buf).unwrap_or_else(|| p.to_path_buf())
    } else {
        p.to_path_buf()
    }
}

/// `hal bench --suite high`: a HAL step (T′ = 5 greedy passes of the
/// low level's attention network and 5 pushes, then the task's check) and
/// a flat step (a push and the check), on both backends, and a HAL step with
/// the open-instruction mask on kinematic; with an untrained low level of the
/// default widths (training does not change the cost) and random actions
/// (among the open ones under the mask); and one double-DQN update of each
/// learner (HAL's 128-128 MLP over 80 instructions, the flat agent's 512-512
/// over 40 pushes) on a fixed batch of 256.
pub fn bench(seconds: f64) -> Result<crate::bench::Report, TrainError> {
    use crate::bench::{measure, Figure, Report};
    // one libtorch thread, as every training run uses by default
    tch::set_num_threads(1);
    fn stepping<E: TaskEnv>(env: &mut E, seconds: f64) -> crate::bench::Timing {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let n = env.num_actions();
        let mut episode = 0;
        env.reset(0).expect("the task resets");
        measure(seconds, |_| {
            let a = super::offpolicy::random_action(n, env.action_mask(), &mut rng);
            let done = env.step(a).map_or(true, |s| s.terminated || s.truncated);
            if done {
                episode += 1;
                env.reset(episode).expect("the task resets");
            }
        })
    }
    let task = Task::shipped("object_ordering").expect("ships").clone();
    let low = || -> Result<LearnedLow, TrainError> {
        let cfg = LowConfig::default();
        let setup = Setup::new(&cfg)?;
        let agent = lenv::make_agent(&cfg, &setup, crate::env::FEATURES, None)?;
        let meanings: Vec<u32> = (0..setup.set.meanings().len() as u32).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let table = tch::no_grad(|| {
            let p = agent.online.encoder().prepare(&meanings, &mut rng);
            agent.online.encoder().forward(&p, false)
        });
        Ok(LearnedLow { agent, table, epsilon: 0.0, rng, label: "untrained".into() })
    };
    let set = || crate::family::Family::shipped("clevr_standard").expect("ships").instructions().expect("valid");
    let err = |e: EnvError| TrainError::Config(e.to_string());
    let kin = || KinematicBackend::new(Default::default());
    let mut hk = HighLevelEnv::new(kin(), set(), task.clone(), low()?, HighLevelConfig::default()).map_err(err)?;
    let mut hr = HighLevelEnv::new(RapierBackend::default(), set(), task.clone(), low()?, HighLevelConfig::default())
        .map_err(err)?;
    let open = HighLevelConfig { mask: InstructionMask::Open, ..HighLevelConfig::default() };
    let mut hko = HighLevelEnv::new(kin(), set(), task.clone(), low()?, open).map_err(err)?;
    let mut fk = FlatEnv::new(kin(), task.clone(), 500).map_err(err)?;
    let mut fr = FlatEnv::new(RapierBackend::default(), task, 500).map_err(err)?;
    let fig = |name, timing, target| Figure { name, timing, reference: "—", target };
    // a batch of 256 transitions of states `state()` over `actions` actions
    let batch_of = |actions: u32, state: &mut dyn FnMut() -> Vec<f32>| {
        let n = TaskDqnConfig::default().batch_size;
        let mut draw = |_| state();
        super::replay::Batch {
            states: (0..n).flat_map(&mut draw).collect(),
            next_states: (0..n).flat_map(&mut draw).collect(),
            actions: (0..n).map(|i| (i as u32 * 7) % actions).collect(),
            goals: vec![0; n],
            rewards: (0..n).map(|i| if i % 9 == 0 { 0.0 } else { -10.0 }).collect(),
            terminated: (0..n).map(|i| if i % 9 == 0 { 1.0 } else { 0.0 }).collect(),
            truncated: vec![0.0; n],
        }
    };
    let updating = |hidden: Vec<i64>, actions: i64| -> Result<crate::bench::Timing, TrainError> {
        tch::manual_seed(0);
        let width = (5 * crate::env::FEATURES) as i64;
        let cfg = TaskDqnConfig { hidden: hidden.clone(), ..TaskDqnConfig::default() };
        let mut learner = DqnLearner::new(cfg, (-10.0, 0.0), |p| Mlp::new(p, width, &hidden, actions))?;
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let batch =
            batch_of(actions as u32, &mut || (0..width).map(|_| rng.random_range(-0.5f32..0.5)).collect::<Vec<_>>());
        Ok(measure(seconds, |_| {
            learner.update(&batch, None, None);
        }))
    };
    let high_update = updating(vec![128, 128], 80)?;
    let flat_update = updating(vec![512, 512], 40)?;
    // the grounded network over the 240 diverse instructions, with the open
    // instructions' share of the next states' masks (42 of 240) or without masks
    let grounded_updating = |masked: bool| -> Result<crate::bench::Timing, TrainError> {
        tch::manual_seed(0);
        let set = crate::family::Family::shipped("clevr_diverse_colors").expect("ships").instructions().expect("valid");
        let programs = programs_of(&set, 0..set.meanings().len());
        let named: Vec<(&Program, &str)> = programs.iter().map(|(p, t)| (p, t.as_str())).collect();
        let cfg = TaskDqnConfig { hidden: vec![128, 128], ..TaskDqnConfig::default() };
        let build = |p: &tch::nn::Path| {
            GroundedQ::new(p, &named, 5, &[128, 128], &[64], Grounding::Positions).expect("one-hop")
        };
        let mut learner = DqnLearner::new(cfg, (-10.0, 0.0), build)?;
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let a = named.len();
        let batch = batch_of(a as u32, &mut || {
            let mut rows = vec![0.0f32; 5 * crate::env::FEATURES];
            for r in rows.chunks_exact_mut(crate::env::FEATURES) {
                r[0] = rng.random_range(-0.5..0.5);
                r[1] = rng.random_range(-0.5..0.5);
                r[2 + rng.random_range(0..8)] = 1.0;
                r[10 + rng.random_range(0..3)] = 1.0;
            }
            rows
        });
        let masks: Vec<bool> = (0..batch.actions.len() * a).map(|_| rng.random_range(0..240) < 42).collect();
        Ok(measure(seconds, |_| {
            learner.update(&batch, None, masked.then_some(&masks[..]));
        }))
    };
    let grounded_pairs = grounded_updating(true)?;
    let grounded_all = grounded_updating(false)?;
    Ok(Report {
        figures: vec![
            fig("HAL step, kinematic (5 low-level passes + 5 pushes)", stepping(&mut hk, seconds), "—"),
            fig("HAL step, rapier (5 low-level passes + 5 pushes)", stepping(&mut hr, seconds), "—"),
            fig(
                "HAL step, kinematic, open instructions (the above + Ψ of I for the mask)",
                stepping(&mut hko, seconds),
                "—",
            ),
            fig("flat step, kinematic (1 push + the task's check)", stepping(&mut fk, seconds), "—"),
            fig("flat step, rapier (1 push + the task's check)", stepping(&mut fr, seconds), "—"),
            fig("high-level DQN update (batch 256, MLP 128-128, 80 actions)", high_update, "—"),
            fig("flat DQN update (batch 256, MLP 512-512, 40 actions)", flat_update, "—"),
            fig(
                "grounded DQN update (batch 256, 240 instructions, 42 open at s′: the pairs it needs)",
                grounded_pairs,
                "—",
            ),
            fig("grounded DQN update, every Q-value (the same, no masks)", grounded_all, "—"),
        ],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_round_trips_and_names_bad_keys() {
        let c = TaskRunConfig { low: "runs/x".into(), ..TaskRunConfig::default() };
        assert_eq!(TaskRunConfig::parse(&c.to_toml()).unwrap(), c);
        let e = TaskRunConfig::parse("[dqn]\ngama = 0.9\n").unwrap_err();
        assert!(e.contains("gama"), "{e}");
        let e = TaskRunConfig::default().validate().unwrap_err().to_string();
        assert!(e.contains("--low"), "{e}");
        let flat = TaskRunConfig { agent: AgentKind::Flat, ..TaskRunConfig::default() };
        flat.validate().unwrap();
        let sorted = HighLevelConfig { order: ObjectOrder::Sorted, ..HighLevelConfig::default() };
        let e = TaskRunConfig { high: sorted, ..flat.clone() }.validate().unwrap_err().to_string();
        assert!(e.contains("high.order") && e.contains("flat"), "{e}");
        TaskRunConfig { high: sorted, ..c.clone() }.validate().unwrap();
        assert!(TaskRunConfig::parse("[high]\norder = \"sorted\"\n").is_ok());
        let kinds = HighLevelConfig { order: ObjectOrder::Kinds, ..HighLevelConfig::default() };
        let e = TaskRunConfig { high: kinds, ..flat.clone() }.validate().unwrap_err().to_string();
        assert!(e.contains("\"kinds\"") && e.contains("flat"), "{e}");
        assert!(TaskRunConfig::parse("[high]\norder = \"kinds\"\n").is_ok());
        let grounded = TaskDqnConfig { net: QNet::Grounded, ..TaskDqnConfig::default() };
        let e = TaskRunConfig { dqn: grounded.clone(), ..flat.clone() }.validate().unwrap_err().to_string();
        assert!(e.contains("grounded") && e.contains("flat"), "{e}");
        let e = TaskRunConfig { dqn: grounded.clone(), high: kinds, ..c.clone() }.validate().unwrap_err().to_string();
        assert!(e.contains("grounded") && e.contains("high.order"), "{e}");
        TaskRunConfig { dqn: grounded, ..c }.validate().unwrap();
        let e = TaskRunConfig::parse("[dqn]\nnet = \"attention\"\n").unwrap_err();
        assert!(e.contains("attention"), "{e}");
        let e = TaskRunConfig::parse("[high]\norder = \"by_colour\"\n").unwrap_err();
        assert!(e.contains("by_colour"), "{e}");
        let bad = TaskRunConfig { dqn: TaskDqnConfig { eps_fraction: 2.0, ..TaskDqnConfig::default() }, ..flat };
        assert!(bad.validate().unwrap_err().to_string().contains("dqn.eps_fraction"));
    }

    #[test]
    fn the_shipped_task_configs_load() {
        let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/configs"));
        let mut n = 0;
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().to_string();
            if (name.starts_with("high_") || name.starts_with("flat_")) && name.ends_with(".toml") {
                let c = TaskRunConfig::load(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
                let c = TaskRunConfig { low: "runs/x".into(), generator: "runs/g".into(), ..c };
                c.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
                c.load_task().unwrap();
                n += 1;
            }
        }
        assert!(n >= 3, "{n} task configs");
        // SAC over the generator on the schedule of its comparison, the discrete high level with uniform replay
        let sac = TaskRunConfig::load(&dir.join("high_sac.toml")).unwrap();
        let uniform = TaskRunConfig::load(&dir.join("high_diverse_uniform.toml")).unwrap();
        let diverse = TaskRunConfig::load(&dir.join("high_diverse.toml")).unwrap();
        assert_eq!((sac.algo, uniform.algo), (Algo::Sac, Algo::Dqn));
        assert_eq!((&sac.schedule, sac.high, &sac.task), (&uniform.schedule, uniform.high, &uniform.task));
        assert!(!sac.replay.prioritized && !uniform.replay.prioritized && diverse.replay.prioritized);
        assert_eq!(sac.sac.gamma, uniform.dqn.gamma);
        let u = TaskRunConfig { name: diverse.name.clone(), replay: diverse.replay.clone(), ..uniform };
        assert_eq!(u, diverse, "high_diverse_uniform is high_diverse with uniform replay");
        // the paper's values, App. C
        let p = TaskRunConfig::load(&dir.join("high_paper.toml")).unwrap();
        assert_eq!((p.dqn.lr, p.dqn.gamma, p.dqn.batch_size), (1e-4, 0.9, 256));
        assert_eq!(
            (p.schedule.total_steps, p.schedule.buffer_capacity, p.schedule.learning_starts),
            (2_000_000, 100_000, 100)
        );
        assert_eq!((p.dqn.eps_start, p.dqn.eps_end, p.dqn.eps_fraction), (1.0, 0.05, 0.15));
        assert_eq!((p.high.steps_per_instruction, p.high.max_steps), (5, 100));
        // the paper's I is fixed; the open-instruction configs differ from their bases only there
        assert_eq!(p.high.mask, InstructionMask::All);
        for (open, base) in [("high_standard_open", "high_standard_lr1e-4"), ("high_diverse_open", "high_diverse")] {
            let o = TaskRunConfig::load(&dir.join(format!("{open}.toml"))).unwrap();
            let b = TaskRunConfig::load(&dir.join(format!("{base}.toml"))).unwrap();
            assert_eq!((o.high.mask, b.high.mask), (InstructionMask::Open, InstructionMask::All), "{open}");
            let o = TaskRunConfig {
                name: b.name.clone(),
                high: b.high,
                schedule: TaskSchedule { total_steps: b.schedule.total_steps, ..o.schedule.clone() },
                ..o
            };
            assert_eq!(o, b, "{open} is {base} with the mask");
        }
    }
}
