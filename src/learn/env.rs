//! The low-level environment as a [`GoalEnv`], the training configuration
//! (`configs/low_state.toml`), splits, and the construction of agents —
//! everything `hal train low` and `hal eval low` share (paper §5.1).
//!
//! - Goals are meaning ids of the instruction set; an encoder reads the
//!   texts of a meaning ([`GoalTexts::of_set`]), drawing one paraphrase per
//!   use.
//! - Splits (Table 1) are splits of the instruction *texts*
//!   ([`crate::family::Split`]). Training draws goals among the meanings that
//!   have a training text, and the encoders only ever read training texts;
//!   relabeling is restricted to the same meanings, so no test instruction
//!   enters the buffer through V_t. Evaluation on `test` draws goals among the
//!   meanings with a test text and reads only test texts. Under the
//!   systematic split (held-out word `red` in the first half) the two meaning
//!   sets are disjoint; under the standard split (70/30 of the texts) a
//!   meaning may be reached through either kind of text (paraphrase
//!   generalisation).
//! - Unary relabeling needs goals that name objects; the instruction set of
//!   the state setting has none, so `hir.unary = true` is refused here.

use super::autoencoder::{self, AutoencoderConfig};
use super::ddqn::{Agent, DqnConfig};
use super::encoder::{EncoderKind, GoalTexts};
use super::hir::Relabel;
use super::per::PerConfig;
use super::qnet::NetConfig;
use super::train::{EnvStep, GoalEnv, Schedule, TrainError};
use crate::env::{LowLevelConfig, LowLevelEnv};
use crate::family::{Family, InstructionSet, Split, SplitKind};
use crate::supervisor::Supervisor;
use crate::world::{Setting, World, WorldConfig};
use hal_kinematic::{KinematicBackend, KinematicConfig};
use hal_physics::Backend;
use hal_rapier::RapierBackend;
use serde::{Deserialize, Serialize};

/// Which physics backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    /// the analytic push model (its drive model): fast, exact, deterministic
    Kinematic,
    /// rapier3d rigid-body physics
    Rapier,
    /// the kinematic backend's first push model, which the earliest figures
    /// of docs/results/learn.md used (see hal_kinematic::PushModel)
    #[serde(rename = "kinematic-transfer")]
    #[value(name = "kinematic-transfer")]
    KinematicTransfer,
    /// the drive model without friction, which the first drive-model kinematic
    /// figures used (see hal_kinematic::KinematicConfig::friction)
    #[serde(rename = "kinematic-frictionless")]
    #[value(name = "kinematic-frictionless")]
    KinematicFrictionless,
}

impl BackendKind {
    /// The kinematic backend's parameters for a kinematic kind, `None` for rapier.
    pub fn kinematic_config(self) -> Option<KinematicConfig> {
        match self {
            BackendKind::Kinematic => Some(KinematicConfig::default()),
            BackendKind::KinematicTransfer => Some(KinematicConfig::transfer()),
            BackendKind::KinematicFrictionless => Some(KinematicConfig { friction: 0.0, ..Default::default() }),
            BackendKind::Rapier => None,
        }
    }
}

/// Which instruction split.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum SplitChoice {
    /// train and evaluate on every instruction
    None,
    /// random 70/30 split of the texts
    Standard,
    /// the held-out word in the first half goes to test
    Systematic,
}

/// Which part of a split to evaluate on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Part {
    /// training instructions
    Train,
    /// test instructions
    Test,
}

/// A low-level training configuration (`configs/low_state.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LowConfig {
    /// Run name; runs go to `runs/<name>__<seed>__<time>` unless `--out` is given.
    pub name: String,
    /// Seed of the run (weights, exploration, episodes, sampling).
    pub seed: u64,
    /// Physics backend: `kinematic` (the drive push model), `rapier`, `kinematic-transfer`
    /// (the first kinematic push model, which the earliest figures used) or
    /// `kinematic-frictionless` (the drive model without friction, the first drive-model figures).
    pub backend: BackendKind,
    /// World objects: `standard` (5 spheres) or `diverse`.
    pub setting: Setting,
    /// Instruction family of the goals (shipped name or path).
    pub family: String,
    /// Instruction split: `none`, `standard` or `systematic`.
    pub split: SplitChoice,
    /// Seed of the standard split's shuffle.
    pub split_seed: u64,
    /// Instruction encoder: `language`, `onehot:N`, `bow` or `autoencoder`.
    pub encoder: EncoderKind,
    /// Texts kept per meaning, the first in enumeration order (0: all; clevr_standard has 720 per
    /// meaning; the auto-encoder needs a small set, 8 per meaning ≈ the reference's 640 texts). Texts.
    pub texts_per_meaning: usize,
    /// libtorch intra-op threads (1 is fastest on a shared 2-core machine). Threads.
    pub threads: i32,
    /// The environment (steps per episode, steps per goal, reward); `goal_pool` comes from `split`.
    pub env: LowLevelConfig,
    /// Cycles, episodes, updates, buffer, checkpoints, evaluation.
    pub schedule: Schedule,
    /// Double DQN.
    pub dqn: DqnConfig,
    /// Hindsight instruction relabeling.
    pub hir: Relabel,
    /// Network widths.
    pub net: NetConfig,
    /// The non-compositional auto-encoder (encoder = `autoencoder`).
    pub autoencoder: AutoencoderConfig,
    /// Minibatch sampling: uniform (the paper) or prioritized.
    pub replay: PerConfig,
}

impl Default for LowConfig {
    fn default() -> LowConfig {
        LowConfig {
            name: "low_state".into(),
            seed: 0,
            backend: BackendKind::Kinematic,
            setting: Setting::Standard,
            family: "clevr_standard".into(),
            split: SplitChoice::None,
            split_seed: 0,
            encoder: EncoderKind::Language,
            texts_per_meaning: 0,
            threads: 1,
            env: LowLevelConfig::default(),
            schedule: Schedule::default(),
            dqn: DqnConfig::default(),
            hir: Relabel::default(),
            net: NetConfig::default(),
            autoencoder: AutoencoderConfig::default(),
            replay: PerConfig::default(),
        }
    }
}

/// Named presets (`--preset`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// a few minutes on two CPU cores that visibly learns (short cycles, fast ε
    /// decay, lr 1e-3, rewarded tuples terminal)
    Quick,
    /// the paper's Appendix F schedule (50 episodes per cycle, 100 updates per episode)
    Paper,
}

impl LowConfig {
    /// Reads a TOML file; errors name the file and the offending key.
    pub fn load(path: &std::path::Path) -> Result<LowConfig, TrainError> {
        let text = std::fs::read_to_string(path)
            .map_err(|error| TrainError::Io { path: path.display().to_string(), error })?;
        LowConfig::parse(&text).map_err(|e| TrainError::Config(format!("{}: {e}", path.display())))
    }

    /// Parses TOML text.
    pub fn parse(text: &str) -> Result<LowConfig, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    /// The TOML text (for the frozen copy in a run directory).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a config serializes")
    }

    /// Applies a preset's schedule.
    pub fn apply_preset(&mut self, p: Preset) {
        match p {
            Preset::Quick => {
                self.name = "quick".into();
                self.schedule = Schedule {
                    cycles: 36,
                    episodes_per_cycle: 10,
                    updates_per_episode: 40,
                    warmup_cycles: 2,
                    buffer_capacity: 300_000,
                    checkpoint_every: 4,
                    eval_episodes: 0,
                    eval_every: 8,
                    eval_epsilon: 0.05,
                };
                self.dqn.eps_decay = 0.9;
                self.dqn.polyak = 0.8;
                self.dqn.lr = 1e-3;
                // measured: without it 1.80 vs 1.75 random after 5k updates, with it 2.60
                self.hir.success_terminal = true;
            }
            Preset::Paper => {
                self.schedule = Schedule::default();
                self.dqn = DqnConfig::default();
            }
        }
    }

    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), TrainError> {
        let c = |s: String| TrainError::Config(s);
        self.schedule.validate().map_err(c)?;
        self.dqn.validate().map_err(c)?;
        self.replay.validate().map_err(c)?;
        if self.hir.unary {
            return Err(c(
                "hir.unary = true: the state setting's instruction set has no object-name goals to relabel with".into(),
            ));
        }
        if self.split != SplitChoice::None && self.env.goal_pool.is_some() {
            return Err(c("env.goal_pool is set by `split`; remove one of them".into()));
        }
        if self.encoder == EncoderKind::Autoencoder && self.texts_per_meaning == 0 {
            return Err(c(
                "encoder = autoencoder needs texts_per_meaning (e.g. 8): it must reconstruct every text exactly".into(),
            ));
        }
        if self.threads < 1 {
            return Err(c(format!("threads = {} must be at least 1", self.threads)));
        }
        if self.net.pair.is_empty() || self.net.pair.iter().chain(&self.net.head).any(|&w| w < 1) {
            return Err(c("net.pair must have at least one layer and every width must be at least 1".into()));
        }
        if self.net.gru_hidden < 1 || self.net.word_embed < 1 || self.net.mlp_hidden < 1 {
            return Err(c("net.gru_hidden, net.word_embed and net.mlp_hidden must be at least 1".into()));
        }
        if self.env.max_steps == 0 || self.env.steps_per_goal == 0 {
            return Err(c("env.max_steps and env.steps_per_goal must be at least 1".into()));
        }
        Ok(())
    }
}

/// The instruction set, its goal texts and the split, resolved.
#[derive(Debug, Clone)]
pub struct Setup {
    /// the instruction set (goals are its meanings)
    pub set: InstructionSet,
    /// texts per meaning
    pub goals: GoalTexts,
    /// meanings with a training text
    pub train_meanings: Vec<usize>,
    /// meanings with a test text
    pub test_meanings: Vec<usize>,
    /// per text in [`GoalTexts::flat`] order: a training text
    pub train_texts: Vec<bool>,
    /// per text: a test text
    pub test_texts: Vec<bool>,
}

impl Setup {
    /// Resolves the family and the split of `cfg`.
    pub fn new(cfg: &LowConfig) -> Result<Setup, TrainError> {
        let fam = Family::resolve(&cfg.family).map_err(|e| TrainError::Config(format!("family: {e}")))?;
        let full = fam.instructions().map_err(|e| TrainError::Config(format!("family {}: {e}", cfg.family)))?;
        let set = if cfg.texts_per_meaning == 0 {
            full
        } else {
            let mut kept = vec![0usize; full.meanings().len()];
            let mut set = InstructionSet::default();
            for i in full.instructions() {
                if kept[i.meaning] < cfg.texts_per_meaning {
                    kept[i.meaning] += 1;
                    set.push(i.text.clone(), full.meanings()[i.meaning].clone());
                }
            }
            set
        };
        let goals = GoalTexts::of_set(&set).map_err(|e| TrainError::Config(e.to_string()))?;
        // flat text index of every instruction (texts grouped by meaning, in order)
        let mut next: Vec<usize> = goals.flat().1;
        let flat_of: Vec<usize> = set
            .instructions()
            .iter()
            .map(|i| {
                next[i.meaning] += 1;
                next[i.meaning] - 1
            })
            .collect();
        let n = set.len();
        let (train, test): (Vec<usize>, Vec<usize>) = match cfg.split {
            SplitChoice::None => ((0..n).collect(), (0..n).collect()),
            SplitChoice::Standard => {
                let s = Split::new(&set, SplitKind::Standard, cfg.split_seed, &fam.heldout);
                (s.train, s.test)
            }
            SplitChoice::Systematic => {
                let s = Split::new(&set, SplitKind::Systematic, cfg.split_seed, &fam.heldout);
                (s.train, s.test)
            }
        };
        let mut train_texts = vec![false; n];
        let mut test_texts = vec![false; n];
        let meanings = |idx: &[usize], mask: &mut Vec<bool>| {
            let mut m: Vec<usize> = idx.iter().map(|&i| set.instructions()[i].meaning).collect();
            idx.iter().for_each(|&i| mask[flat_of[i]] = true);
            m.sort_unstable();
            m.dedup();
            m
        };
        let mut train_meanings = meanings(&train, &mut train_texts);
        let test_meanings = meanings(&test, &mut test_texts);
        if cfg.split == SplitChoice::Systematic {
            // zero-shot: no meaning with a held-out text is trained, through any of its texts
            train_meanings.retain(|m| test_meanings.binary_search(m).is_err());
            let first = goals.flat().1;
            for (g, t) in train_texts.iter_mut().enumerate() {
                let m = first.partition_point(|&f| f <= g) - 1;
                *t &= train_meanings.binary_search(&m).is_ok();
            }
        }
        if train_meanings.is_empty() || test_meanings.is_empty() {
            return Err(TrainError::Config(format!(
                "split {:?} of {} leaves {} training and {} test meanings",
                cfg.split,
                cfg.family,
                train_meanings.len(),
                test_meanings.len()
            )));
        }
        Ok(Setup { set, goals, train_meanings, test_meanings, train_texts, test_texts })
    }

    /// Meanings and text mask of a part.
    pub fn part(&self, p: Part) -> (&[usize], &[bool]) {
        match p {
            Part::Train => (&self.train_meanings, &self.train_texts),
            Part::Test => (&self.test_meanings, &self.test_texts),
        }
    }
}

/// The low-level environment with its goals restricted to a pool.
pub struct LowGoalEnv<B: Backend> {
    /// the environment
    pub env: LowLevelEnv<B>,
    learnable: Vec<bool>,
}

impl<B: Backend> LowGoalEnv<B> {
    /// Wraps `env`; achieved sets are restricted to `pool`.
    pub fn new(env: LowLevelEnv<B>, pool: &[usize]) -> LowGoalEnv<B> {
        let n = env.supervisor().instructions().meanings().len();
        let mut learnable = vec![false; n];
        pool.iter().for_each(|&m| learnable[m] = true);
        LowGoalEnv { env, learnable }
    }
}

impl<B: Backend> GoalEnv for LowGoalEnv<B> {
    fn num_actions(&self) -> usize {
        self.env.num_actions()
    }
    fn state_width(&self) -> usize {
        self.env.observation().state.len()
    }
    fn reset(&mut self, seed: u64) -> Vec<f32> {
        self.env.reset(seed).0.state
    }
    fn goal(&self) -> u32 {
        self.env.goal().unwrap_or(0) as u32
    }
    fn step(&mut self, action: usize) -> Result<EnvStep, String> {
        let s = self.env.step(action).map_err(|e| e.to_string())?;
        Ok(EnvStep {
            state: s.obs.state,
            reward: s.reward,
            terminated: s.terminated,
            truncated: s.truncated,
            achieved: s.info.achieved.iter().filter(|&&m| self.learnable[m]).map(|&m| m as u32).collect(),
            unary: Vec::new(),
            goals_reached: s.info.goals_reached,
        })
    }
}

/// The environment on either backend.
pub enum AnyEnv {
    /// on the kinematic backend (boxed, as the rapier one: environments are large)
    Kinematic(Box<LowGoalEnv<KinematicBackend>>),
    /// on rapier
    Rapier(Box<LowGoalEnv<RapierBackend>>),
}

macro_rules! both {
    ($s:expr, $e:ident => $body:expr) => {
        match $s {
            AnyEnv::Kinematic($e) => $body,
            AnyEnv::Rapier($e) => $body,
        }
    };
}

impl GoalEnv for AnyEnv {
    fn num_actions(&self) -> usize {
        both!(self, e => e.num_actions())
    }
    fn state_width(&self) -> usize {
        both!(self, e => e.state_width())
    }
    fn reset(&mut self, seed: u64) -> Vec<f32> {
        both!(self, e => e.reset(seed))
    }
    fn goal(&self) -> u32 {
        both!(self, e => e.goal())
    }
    fn step(&mut self, action: usize) -> Result<EnvStep, String> {
        both!(self, e => e.step(action))
    }
}

impl AnyEnv {
    /// Numbers per object of the observation.
    pub fn features(&self) -> usize {
        both!(self, e => e.env.observation().f)
    }
}

/// The environment of `cfg` with goals drawn from `pool`.
pub fn make_env(cfg: &LowConfig, set: &InstructionSet, pool: &[usize]) -> Result<AnyEnv, TrainError> {
    let wc = WorldConfig { setting: cfg.setting, ..WorldConfig::default() };
    let sup = || Supervisor::new(set.clone(), Default::default());
    let ec = LowLevelConfig { goal_pool: Some(pool.to_vec()), ..cfg.env.clone() };
    let werr = |e: crate::world::WorldError| TrainError::Config(format!("world: {e}"));
    Ok(match cfg.backend.kinematic_config() {
        Some(k) => {
            let w = World::new(KinematicBackend::new(k), wc).map_err(werr)?;
            AnyEnv::Kinematic(Box::new(LowGoalEnv::new(LowLevelEnv::new(w, sup(), ec), pool)))
        }
        None => {
            let w = World::new(RapierBackend::default(), wc).map_err(werr)?;
            AnyEnv::Rapier(Box::new(LowGoalEnv::new(LowLevelEnv::new(w, sup(), ec), pool)))
        }
    })
}

/// The agent of `cfg` over objects of `features` numbers. For the
/// auto-encoder, `latents` are the trained ones (a fresh run) or `None` (the
/// weights are loaded from a checkpoint afterwards).
pub fn make_agent(
    cfg: &LowConfig,
    setup: &Setup,
    features: usize,
    latents: Option<&tch::Tensor>,
) -> Result<Agent, TrainError> {
    tch::manual_seed(cfg.seed as i64);
    let zeros;
    let latents = match (cfg.encoder, latents) {
        (EncoderKind::Autoencoder, None) => {
            zeros = tch::Tensor::zeros(
                [setup.set.len() as i64, cfg.autoencoder.hidden],
                (tch::Kind::Float, tch::Device::Cpu),
            );
            Some(&zeros)
        }
        (_, l) => l,
    };
    Ok(Agent::new(cfg.dqn.clone(), |p| super::build_qnet(p, features, &cfg.net, cfg.encoder, &setup.goals, latents))?)
}

/// Trains the auto-encoder on every text of the set (for encoder = `autoencoder`).
pub fn train_autoencoder(
    cfg: &AutoencoderConfig,
    setup: &Setup,
    seed: u64,
) -> Result<autoencoder::Trained, TrainError> {
    autoencoder::train(&setup.goals, cfg, seed as i64).map_err(TrainError::Config)
}

/// Builds an agent for evaluation and narrows it to the part's texts.
pub fn restrict(agent: &mut Agent, setup: &Setup, part: Part) {
    agent.restrict_texts(setup.part(part).1);
}

/// The network widths in use (for reports).
pub fn describe_net(n: &NetConfig) -> String {
    format!("pair {:?}, head {:?}, gru {}, word {}, mlp {}", n.pair, n.head, n.gru_hidden, n.word_embed, n.mlp_hidden)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// as `crate::family`'s (private) split rule: `red` among the first half of the words
    fn in_first_half(text: &str, word: &str) -> bool {
        let w: Vec<&str> = text.split(|c: char| !c.is_alphanumeric()).filter(|w| !w.is_empty()).collect();
        w[..w.len() / 2].iter().any(|x| x.eq_ignore_ascii_case(word))
    }

    #[test]
    fn config_round_trips_and_rejects_unknown_keys() {
        let c = LowConfig::default();
        assert_eq!(LowConfig::parse(&c.to_toml()).unwrap(), c);
        let e = LowConfig::parse("[dqn]\ngama = 0.9\n").unwrap_err();
        assert!(e.contains("gama"), "{e}");
        let e = LowConfig::parse("encoder = \"onehot:0\"\n").unwrap_err();
        assert!(e.contains("bins"), "{e}");
        let c = LowConfig::parse("encoder = \"onehot:20\"\nbackend = \"rapier\"\n").unwrap();
        assert_eq!((c.encoder, c.backend), (EncoderKind::OneHot { bins: 20 }, BackendKind::Rapier));
        let c = LowConfig::parse("backend = \"kinematic-transfer\"\n").unwrap();
        assert_eq!(c.backend, BackendKind::KinematicTransfer);
        assert_eq!(LowConfig::parse(&c.to_toml()).unwrap(), c);
        let bad = LowConfig { hir: Relabel { unary: true, ..Relabel::default() }, ..LowConfig::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("hir.unary"));
    }

    #[test]
    fn the_shipped_config_parses() {
        let c = LowConfig::load(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/low_state.toml")))
            .unwrap();
        c.validate().unwrap();
        // the shipped file spells out exactly the built-in defaults
        assert_eq!(c, LowConfig::default());
        // and every other shipped config loads and validates
        let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/configs"));
        let mut n = 0;
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            let task_config = p.file_name().is_some_and(|n| {
                let n = n.to_string_lossy();
                n.starts_with("high_") || n.starts_with("flat_")
            });
            if p.extension().is_some_and(|x| x == "toml") && !task_config {
                let c = LowConfig::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                c.validate().unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                n += 1;
            }
        }
        assert!(n >= 4, "{n} configs");
        let decay = LowConfig::load(&dir.join("long_language_decay.toml")).unwrap();
        assert_eq!((decay.dqn.lr_at(299), decay.dqn.lr_at(300)), (1e-3, 2e-4));
    }

    #[test]
    fn systematic_split_keeps_red_anchors_out_of_training() {
        let cfg = LowConfig { split: SplitChoice::Systematic, ..LowConfig::default() };
        let s = Setup::new(&cfg).unwrap();
        assert!(s.train_meanings.iter().all(|m| !s.test_meanings.contains(m)));
        assert_eq!((s.train_meanings.len(), s.test_meanings.len()), (48, 32));
        let (texts, first) = s.goals.flat();
        for (i, t) in texts.iter().enumerate() {
            assert_eq!(s.test_texts[i], in_first_half(t, "red"), "{t}");
            let m = first.partition_point(|&f| f <= i) - 1;
            // a training text: red never in its first half, and its meaning is never tested
            assert_eq!(s.train_texts[i], !s.test_meanings.contains(&m), "{t}");
            if s.train_texts[i] {
                assert!(!in_first_half(t, "red"));
            }
        }
        // relabeling is restricted to training meanings
        let env = make_env(&cfg, &s.set, &s.train_meanings).unwrap();
        let mut env = match env {
            AnyEnv::Kinematic(e) => e,
            AnyEnv::Rapier(_) => unreachable!(),
        };
        env.reset(3);
        for a in 0..40 {
            let st = env.step(a % env.num_actions()).unwrap();
            assert!(st.achieved.iter().all(|m| s.train_meanings.contains(&(*m as usize))));
            assert!(s.train_meanings.contains(&(env.goal() as usize)));
        }
    }
}
