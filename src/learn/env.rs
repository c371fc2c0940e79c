//! The low-level environment as a [`GoalEnv`], the training configuration
//! (`configs/low_state.toml`), splits, and the construction of agents —
//! everything `hal train low` and `hal eval low` share (paper §5.1).
//!
//! - Goals are meaning ids of the instruction set; an encoder reads the
//!   texts of a meaning ([`GoalTexts::of_set`]). While acting, the policy
//!   reads the text the environment holds for the goal (`[env] paraphrase =
//!   "per_goal"`, the default; [`GoalEnv::goal_text`]) or draws a paraphrase
//!   at every action (`"per_step"`). The replay buffer stores meanings, and
//!   HIR relabels with meanings: an update draws one of the meaning's texts
//!   for every tuple.
//! - Splits (Table 1) are splits of the instruction *texts*
//!   ([`crate::family::Split`]). Training draws goals among the meanings that
//!   have a training text, and the encoders only ever read training texts;
//!   relabeling is restricted to the same meanings, so no test instruction
//!   enters the buffer through V_t. Evaluation on `test` draws goals among the
//!   meanings with a test text and reads only test texts. Under the
//!   systematic splits the two meaning sets are disjoint: `systematic` holds
//!   out the meanings anchored on the held-out word (64 training and 16 test
//!   meanings of clevr_standard), `systematic_any_form` every meaning with a
//!   text that has the word in its first half (48 and 32). Under the
//!   standard split (70/30 of the texts) a meaning may be reached through
//!   either kind of text (paraphrase generalisation).
//! - A run directory's `config.toml` is frozen: [`LowConfig::load_frozen`]
//!   reads one written before `[env] paraphrase` existed with the choices
//!   that run was made with (a paraphrase per step, no anchor conditions, the
//!   `systematic_any_form` split for `systematic`, and clevr_standard's
//!   `one_hop` texts only), so older runs resume and evaluate as they were.
//! - **Unary relabeling** (`hir.unary`, paper App. F): the statements of
//!   which object moved and in which direction, a family of motion
//!   statements (`unary_family`; by default `clevr_motion` in the standard
//!   setting, `clevr_diverse_motion` in the diverse one). They are goals of
//!   the agent's goal table after the family's own (ids from the number of
//!   meanings on), never drawn as goals nor evaluated: each step adds a
//!   reward-1 tuple for every one that holds of its transition
//!   ([`crate::env::Info::motion`]). The reference names the object only
//!   ("large rubber red ball") in the paper and says the direction in its
//!   code; these statements say both, "push the red ball left of where it
//!   was".
//! - **Observations** (`obs`): `state`, the object rows and 8 pushes an
//!   object; or `image`, the rendered 64 × 64 × 3 frame and the 800 grid
//!   actions (paper App. D–E), learnt by the FiLM convolutional network of
//!   [`super::convnet`] (`[conv]` widths) from a pixel replay of at most
//!   `replay_bytes` ([`super::pixels`]). A frame travels as a row of 12,288
//!   numbers, its bytes' values 0–255, so the acting loop, HIR and the
//!   double-DQN update are the state setting's; only the network and the
//!   buffer differ. The environment renders every step (58 µs a frame).

use super::autoencoder::{self, AutoencoderConfig};
use super::convnet::{ConvNetConfig, ConvQNet, FRAME, FRAME_BYTES};
use super::ddqn::{Agent, DqnConfig};
use super::encoder::{EncoderKind, GoalTexts};
use super::hir::Relabel;
use super::per::PerConfig;
use super::qnet::NetConfig;
use super::train::{EnvStep, GoalEnv, Schedule, TrainError};
use crate::env::{LowLevelConfig, LowLevelEnv};
use crate::family::{Family, InstructionSet, Split, SplitKind};
use crate::supervisor::Supervisor;
use crate::world::{ActionSpace, Setting, World, WorldConfig};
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

/// What the low level observes (`obs`; module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ObsKind {
    /// the object rows, 8 pushes an object
    #[default]
    State,
    /// the rendered 64 × 64 × 3 frame, the 800 grid actions
    Image,
}

impl std::fmt::Display for ObsKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ObsKind::State => "state",
            ObsKind::Image => "image",
        })
    }
}

/// Which instruction split.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum SplitChoice {
    /// train and evaluate on every instruction
    None,
    /// random 70/30 split of the texts
    Standard,
    /// the meanings anchored on the held-out word go to test (the paper's split over the
    /// reference's texts: 64/16 meanings of clevr_standard)
    Systematic,
    /// every meaning with a text that has the held-out word in its first half goes to test
    /// (48/32 meanings of clevr_standard; the systematic split before the anchor-role one)
    #[value(name = "systematic_any_form")]
    SystematicAnyForm,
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
    /// Templates of the family whose texts are used (empty: all). `["one_hop"]` keeps
    /// clevr_standard's 57,600 texts from before the reference's own wording was added.
    pub templates: Vec<String>,
    /// Instruction split: `none`, `standard`, `systematic` or `systematic_any_form`.
    pub split: SplitChoice,
    /// Seed of the standard split's shuffle.
    pub split_seed: u64,
    /// Instruction encoder: `language`, `onehot:N`, `bow` or `autoencoder`.
    pub encoder: EncoderKind,
    /// Texts kept per meaning, the first in enumeration order (0: all; clevr_standard has 352 to
    /// 1,408 per meaning; the auto-encoder needs a small set, 8 per meaning ≈ the reference's 640
    /// texts). Texts.
    pub texts_per_meaning: usize,
    /// libtorch intra-op threads (1 is fastest on a shared 2-core machine). Threads.
    pub threads: i32,
    /// What the agent observes: `state` (object rows) or `image` (64 × 64 frames, 800 grid actions).
    pub obs: ObsKind,
    /// With `obs = "image"`: the most bytes the pixel replay's frames take (12,288 a frame). Bytes.
    pub replay_bytes: usize,
    /// The environment (steps per episode, steps per goal, reward); `goal_pool` comes from `split`.
    pub env: LowLevelConfig,
    /// Cycles, episodes, updates, buffer, checkpoints, evaluation.
    pub schedule: Schedule,
    /// Double DQN.
    pub dqn: DqnConfig,
    /// Hindsight instruction relabeling.
    pub hir: Relabel,
    /// Network widths (the instruction encoder's in either setting; the rest for `obs = "state"`).
    pub net: NetConfig,
    /// The image network's widths (`obs = "image"`).
    pub conv: ConvNetConfig,
    /// The non-compositional auto-encoder (encoder = `autoencoder`).
    pub autoencoder: AutoencoderConfig,
    /// With `hir.unary`: the family of motion statements relabeled with (shipped name or
    /// path; empty: `clevr_motion` in the standard setting, `clevr_diverse_motion` in the diverse).
    pub unary_family: String,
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
            templates: Vec::new(),
            split: SplitChoice::None,
            split_seed: 0,
            encoder: EncoderKind::Language,
            texts_per_meaning: 0,
            threads: 1,
            obs: ObsKind::State,
            replay_bytes: 1 << 30,
            env: LowLevelConfig::default(),
            schedule: Schedule::default(),
            dqn: DqnConfig::default(),
            hir: Relabel::default(),
            net: NetConfig::default(),
            conv: ConvNetConfig::default(),
            autoencoder: AutoencoderConfig::default(),
            unary_family: String::new(),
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

    /// Reads a run directory's frozen `config.toml`. One written before
    /// `[env] paraphrase` existed (every frozen config since has it) is read
    /// with the choices its run was made with, where the defaults changed
    /// since: a paraphrase per step, no anchor conditions, `split =
    /// "systematic"` as `systematic_any_form`, and for clevr_standard only
    /// its `one_hop` texts. Returns the config and whether that happened.
    pub fn load_frozen(path: &std::path::Path) -> Result<(LowConfig, bool), TrainError> {
        let text = std::fs::read_to_string(path)
            .map_err(|error| TrainError::Io { path: path.display().to_string(), error })?;
        LowConfig::parse_frozen(&text).map_err(|e| TrainError::Config(format!("{}: {e}", path.display())))
    }

    /// [`Self::load_frozen`] of TOML text.
    pub fn parse_frozen(text: &str) -> Result<(LowConfig, bool), String> {
        let mut c = LowConfig::parse(text)?;
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| e.to_string())?;
        let has_paraphrase = table.get("env").and_then(|e| e.get("paraphrase")).is_some();
        if has_paraphrase {
            return Ok((c, false));
        }
        c.env = c.env.without_reference_conditions();
        if c.split == SplitChoice::Systematic {
            c.split = SplitChoice::SystematicAnyForm;
        }
        if table.get("templates").is_none() && c.family == "clevr_standard" {
            c.templates = vec!["one_hop".into()];
        }
        Ok((c, true))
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
        if self.split != SplitChoice::None && self.env.goal_pool.is_some() {
            return Err(c("env.goal_pool is set by `split`; remove one of them".into()));
        }
        if self.env.text_pool.is_some() {
            return Err(c("env.text_pool is set by `split`; remove it".into()));
        }
        for (name, v) in [
            ("anchor_reward_max_move", self.env.anchor_reward_max_move),
            ("anchor_achieved_max_move", self.env.anchor_achieved_max_move),
        ] {
            if v.is_nan() || v <= 0.0 {
                return Err(c(format!("env.{name} = {v} must be positive")));
            }
        }
        for (name, v) in [("word_dropout", self.net.word_dropout), ("gru_dropout", self.net.gru_dropout)] {
            if !(0.0..1.0).contains(&v) {
                return Err(c(format!("net.{name} = {v} must be in [0, 1)")));
            }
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
        if self.obs == ObsKind::Image {
            if let Some(i) = self.env.image.filter(|i| i.size != FRAME as usize) {
                return Err(c(format!(
                    "env.image.size = {}: the image network reads {FRAME} × {FRAME} frames",
                    i.size
                )));
            }
            if self.replay_bytes < 2 * FRAME_BYTES {
                return Err(c(format!(
                    "replay_bytes = {} holds fewer than two frames of {FRAME_BYTES} bytes",
                    self.replay_bytes
                )));
            }
            if self.replay.prioritized {
                return Err(c("replay.prioritized = true needs state rows; obs = \"image\" keeps frames".into()));
            }
            if self.conv.channels.iter().chain(&self.conv.head).any(|&w| w < 1) || self.conv.goal_proj < 1 {
                return Err(c("conv: every width must be at least 1".into()));
            }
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
    /// per instruction of `set`, its index in [`GoalTexts::flat`] order
    pub flat_of: Vec<usize>,
    /// with `hir.unary`, the motion statements; their goal ids follow the
    /// set's meanings in `goals`
    pub motion: Option<InstructionSet>,
}

/// The motion statements of `hir.unary` (module docs): `unary_family`, or the
/// setting's shipped one. Every meaning must be a statement of a transition.
fn motion_set(cfg: &LowConfig) -> Result<InstructionSet, TrainError> {
    let name = match (cfg.unary_family.as_str(), cfg.setting) {
        ("", Setting::Standard) => "clevr_motion",
        ("", Setting::Diverse) => "clevr_diverse_motion",
        (n, _) => n,
    };
    let err = |e: String| TrainError::Config(format!("unary_family {name}: {e}"));
    let set = Family::resolve(name).and_then(|f| f.instructions()).map_err(|e| err(e.to_string()))?;
    let of_transition =
        |m: &crate::family::Meaning| m.program.nodes().iter().any(|n| matches!(n.op, crate::program::Op::Moved(_)));
    if let Some(m) = set.meanings().iter().position(|m| !of_transition(m)) {
        return Err(err(format!(
            "`{}` is a statement of a state; unary relabels are statements of a transition (`moved[R]`)",
            set.text_of(m)
        )));
    }
    Ok(set)
}

/// The index of every instruction of `set` in [`GoalTexts::flat`] order
/// (texts grouped by meaning, in instruction order).
pub fn flat_text_indices(set: &InstructionSet) -> Vec<usize> {
    let mut count = vec![0usize; set.meanings().len()];
    set.instructions().iter().for_each(|i| count[i.meaning] += 1);
    let mut next: Vec<usize> = count
        .iter()
        .scan(0, |acc, &c| {
            let first = *acc;
            *acc += c;
            Some(first)
        })
        .collect();
    set.instructions()
        .iter()
        .map(|i| {
            next[i.meaning] += 1;
            next[i.meaning] - 1
        })
        .collect()
}

impl Setup {
    /// Resolves the family and the split of `cfg`.
    pub fn new(cfg: &LowConfig) -> Result<Setup, TrainError> {
        let mut fam = Family::resolve(&cfg.family).map_err(|e| TrainError::Config(format!("family: {e}")))?;
        if !cfg.templates.is_empty() {
            if let Some(t) = cfg.templates.iter().find(|t| !fam.templates.iter().any(|x| &x.name == *t)) {
                let names: Vec<&str> = fam.templates.iter().map(|x| x.name.as_str()).collect();
                return Err(TrainError::Config(format!(
                    "templates: family {} has no template `{t}` (it has {})",
                    cfg.family,
                    names.join(", ")
                )));
            }
            fam.templates.retain(|x| cfg.templates.contains(&x.name));
        }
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
        let mut goals = GoalTexts::of_set(&set).map_err(|e| TrainError::Config(e.to_string()))?;
        let motion = if cfg.hir.unary { Some(motion_set(cfg)?) } else { None };
        let flat_of = flat_text_indices(&set);
        let n = set.len();
        let kind = match cfg.split {
            SplitChoice::None => None,
            SplitChoice::Standard => Some(SplitKind::Standard),
            SplitChoice::Systematic => Some(SplitKind::Systematic),
            SplitChoice::SystematicAnyForm => Some(SplitKind::SystematicAnyForm),
        };
        let (train, test): (Vec<usize>, Vec<usize>) = match kind {
            None => ((0..n).collect(), (0..n).collect()),
            Some(k) => {
                let s = Split::of_family(&fam, &set, k, cfg.split_seed);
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
        if cfg.split == SplitChoice::SystematicAnyForm {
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
        if let Some(m) = &motion {
            // the motion goals' texts come after the set's: allowed in training, never tested
            goals = goals.followed_by(&GoalTexts::of_set(m).map_err(|e| TrainError::Config(e.to_string()))?);
            train_texts.resize(train_texts.len() + m.len(), true);
            test_texts.resize(test_texts.len() + m.len(), false);
        }
        Ok(Setup { set, goals, train_meanings, test_meanings, train_texts, test_texts, flat_of, motion })
    }

    /// Meanings and text mask of a part.
    pub fn part(&self, p: Part) -> (&[usize], &[bool]) {
        match p {
            Part::Train => (&self.train_meanings, &self.train_texts),
            Part::Test => (&self.test_meanings, &self.test_texts),
        }
    }

    /// The instructions (indices into `set`) of a part's texts.
    pub fn part_instructions(&self, p: Part) -> Vec<usize> {
        let mask = self.part(p).1;
        (0..self.set.len()).filter(|&i| mask[self.flat_of[i]]).collect()
    }
}

/// The low-level environment with its goals restricted to a pool.
pub struct LowGoalEnv<B: Backend> {
    /// the environment
    pub env: LowLevelEnv<B>,
    /// states are the rendered frames (the environment must render them)
    image: bool,
    learnable: Vec<bool>,
    /// per instruction, its index in [`GoalTexts::flat`] order (what encoders read)
    flat_of: Vec<usize>,
}

impl<B: Backend> LowGoalEnv<B> {
    /// Wraps `env`; achieved sets are restricted to `pool`.
    pub fn new(env: LowLevelEnv<B>, pool: &[usize]) -> LowGoalEnv<B> {
        let n = env.supervisor().instructions().meanings().len();
        let mut learnable = vec![false; n];
        pool.iter().for_each(|&m| learnable[m] = true);
        let flat_of = flat_text_indices(env.supervisor().instructions());
        LowGoalEnv { env, image: false, learnable, flat_of }
    }

    /// With `on`, states are the rendered frames as rows of 12,288 numbers
    /// 0–255 (module docs).
    ///
    /// # Panics
    /// With `on`, if the environment renders no image.
    pub fn with_image_states(mut self, on: bool) -> LowGoalEnv<B> {
        assert!(!on || self.env.config().image.is_some(), "image states need an environment that renders");
        self.image = on;
        self
    }

    fn state_of(&self, obs: crate::env::Observation) -> Vec<f32> {
        match (self.image, &obs.image) {
            (true, Some(img)) => frame_state(img),
            _ => obs.state,
        }
    }
}

impl<B: Backend> GoalEnv for LowGoalEnv<B> {
    fn num_actions(&self) -> usize {
        self.env.num_actions()
    }
    fn state_width(&self) -> usize {
        if self.image {
            FRAME_BYTES
        } else {
            self.env.observation().state.len()
        }
    }
    fn reset(&mut self, seed: u64) -> Vec<f32> {
        let obs = self.env.reset(seed).0;
        self.state_of(obs)
    }
    fn goal(&self) -> u32 {
        self.env.goal().unwrap_or(0) as u32
    }
    fn goal_text(&self) -> Option<u32> {
        self.env.goal_instruction().map(|i| self.flat_of[i] as u32)
    }
    fn step(&mut self, action: usize) -> Result<EnvStep, String> {
        let s = self.env.step(action).map_err(|e| e.to_string())?;
        Ok(EnvStep {
            state: self.state_of(s.obs),
            reward: s.reward,
            terminated: s.terminated,
            truncated: s.truncated,
            achieved: s.info.achieved.iter().filter(|&&m| self.learnable[m]).map(|&m| m as u32).collect(),
            // the motion statements' goal ids follow the set's meanings (module docs)
            unary: s.info.motion.iter().map(|&k| (self.learnable.len() + k) as u32).collect(),
            goals_reached: s.info.goals_reached,
        })
    }
}

/// A rendered frame as the image network's state: a row of 12,288 numbers,
/// its bytes' values 0–255 (module docs).
pub fn frame_state(img: &crate::render::Image) -> Vec<f32> {
    img.to_rgb8().into_iter().map(f32::from).collect()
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
    fn goal_text(&self) -> Option<u32> {
        both!(self, e => e.goal_text())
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

/// The environment of `cfg` on a part of its split: goals drawn among the
/// part's meanings, their texts among the part's texts, V_t restricted to
/// the part's meanings.
pub fn make_env(cfg: &LowConfig, setup: &Setup, part: Part) -> Result<AnyEnv, TrainError> {
    let pool = setup.part(part).0;
    let image = cfg.obs == ObsKind::Image;
    let actions = if image { ActionSpace::Grid } else { ActionSpace::Objects };
    let wc = WorldConfig { setting: cfg.setting, actions, ..WorldConfig::default() };
    fn low<B: Backend>(w: World<B>, setup: &Setup, ec: LowLevelConfig) -> LowLevelEnv<B> {
        let env = LowLevelEnv::new(w, Supervisor::new(setup.set.clone(), Default::default()), ec);
        match &setup.motion {
            Some(m) => env.with_motion(m.clone()),
            None => env,
        }
    }
    let ec = LowLevelConfig {
        goal_pool: Some(pool.to_vec()),
        text_pool: Some(setup.part_instructions(part)),
        image: if image { Some(cfg.env.image.unwrap_or_default()) } else { cfg.env.image },
        ..cfg.env.clone()
    };
    let werr = |e: crate::world::WorldError| TrainError::Config(format!("world: {e}"));
    Ok(match cfg.backend.kinematic_config() {
        Some(k) => {
            let w = World::new(KinematicBackend::new(k), wc).map_err(werr)?;
            AnyEnv::Kinematic(Box::new(LowGoalEnv::new(low(w, setup, ec), pool).with_image_states(image)))
        }
        None => {
            let w = World::new(RapierBackend::default(), wc).map_err(werr)?;
            AnyEnv::Rapier(Box::new(LowGoalEnv::new(low(w, setup, ec), pool).with_image_states(image)))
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
    Ok(match cfg.obs {
        ObsKind::State => Agent::new(cfg.dqn.clone(), |p| {
            super::build_qnet(p, features, &cfg.net, cfg.encoder, &setup.goals, latents)
        })?,
        ObsKind::Image => Agent::new(cfg.dqn.clone(), |p| {
            let enc = super::build_encoder(p, &cfg.net, cfg.encoder, &setup.goals, latents);
            ConvQNet::new(&(p / "q"), &cfg.conv, enc)
        })?,
    })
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

/// The image network's widths and its encoder's (for reports).
pub fn describe_conv(cfg: &LowConfig) -> String {
    let c = &cfg.conv;
    format!(
        "conv {:?}, goal projection {}, head {:?}, gru {}, word {}",
        c.channels, c.goal_proj, c.head, cfg.net.gru_hidden, cfg.net.word_embed
    )
}

/// The network widths in use (for reports).
pub fn describe_net(n: &NetConfig) -> String {
    let dropout = if n.word_dropout > 0.0 || n.gru_dropout > 0.0 {
        format!(" (dropout {} / {})", n.word_dropout, n.gru_dropout)
    } else {
        String::new()
    };
    format!(
        "pair {:?}, head {:?}, gru {}, word {}{dropout}, mlp {}",
        n.pair, n.head, n.gru_hidden, n.word_embed, n.mlp_hidden
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::family::in_first_half;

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
    }

    #[test]
    fn unary_relabels_append_the_motion_statements_to_the_goals_and_report_them() {
        let mut cfg = LowConfig { hir: Relabel { unary: true, ..Relabel::default() }, ..LowConfig::default() };
        cfg.validate().unwrap();
        let setup = Setup::new(&cfg).unwrap();
        let motion = setup.motion.as_ref().unwrap();
        assert_eq!((setup.set.meanings().len(), motion.meanings().len(), setup.goals.len()), (80, 20, 100));
        assert_eq!(setup.goals.texts(80)[0], motion.instructions()[0].text);
        assert_eq!(setup.train_texts.len(), setup.goals.flat().0.len());
        assert!(setup.train_meanings.iter().all(|&m| m < 80), "motion statements are never drawn as goals");
        // a step's unary goals are the motion statements of the objects that moved, one each
        let AnyEnv::Kinematic(mut env) = make_env(&cfg, &setup, Part::Train).unwrap() else { panic!("kinematic") };
        env.reset(3);
        let mut seen = 0;
        for a in 0..40 {
            let s = env.env.step(a).unwrap();
            // every object that moved moved in one direction
            assert_eq!(s.info.motion.len(), s.info.unary.len());
            seen += s.info.motion.len();
        }
        assert!(seen > 0, "forty pushes moved nothing");
        let mut ids = Vec::new();
        for a in 0..40 {
            ids.extend(env.step(a).unwrap().unary);
        }
        assert!(!ids.is_empty());
        for g in ids {
            assert!((80..100).contains(&g), "{g}");
            let text = &setup.goals.texts(g as usize)[0];
            assert!(text.contains("where it was"), "{text}");
        }
        // without unary relabels the goals are the family's
        let plain = Setup::new(&LowConfig::default()).unwrap();
        assert_eq!((plain.goals.len(), plain.motion.is_none()), (80, true));
        // a family of state statements is refused by name
        cfg.unary_family = "clevr_standard".into();
        let e = Setup::new(&cfg).err().unwrap().to_string();
        assert!(e.contains("unary_family clevr_standard") && e.contains("statement of a state"), "{e}");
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
            // the high level, the flat baseline, the sentence generator and the crafting
            // world's learners have their own loaders and tests
            let other_config = p.file_name().is_some_and(|n| {
                let n = n.to_string_lossy();
                ["high_", "flat_", "generator", "crafting_"].iter().any(|pre| n.starts_with(pre))
            });
            if p.extension().is_some_and(|x| x == "toml") && !other_config {
                let c = LowConfig::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                c.validate().unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                n += 1;
            }
        }
        assert!(n >= 4, "{n} configs");
        let decay = LowConfig::load(&dir.join("long_language_decay.toml")).unwrap();
        assert_eq!((decay.dqn.lr_at(299), decay.dqn.lr_at(300)), (1e-3, 2e-4));
        // the configs of the figures in docs/results keep the environment and texts they were made with
        for f in ["long_language", "long_language_640", "long_language_decay", "long_language_wide", "low_state_medium"]
        {
            let c = LowConfig::load(&dir.join(format!("{f}.toml"))).unwrap();
            assert_eq!(c.env, LowLevelConfig::default().without_reference_conditions(), "{f}");
            assert_eq!(c.templates, vec!["one_hop".to_string()], "{f}");
        }
    }

    #[test]
    fn the_image_configs_have_the_references_values_and_say_what_the_cpu_one_reduces() {
        let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/configs"));
        let r = LowConfig::load(&dir.join("low_image.toml")).unwrap();
        r.validate().unwrap();
        assert_eq!((r.obs, r.conv.clone()), (ObsKind::Image, ConvNetConfig::default()));
        assert_eq!((r.dqn.lr, r.dqn.gamma, r.dqn.polyak, r.dqn.batch_size), (1e-3, 0.9, 0.95, 128));
        assert_eq!((r.schedule.episodes_per_cycle, r.schedule.updates_per_episode), (50, 100));
        assert_eq!((r.hir.immediate_k, r.hir.future_k, r.hir.unary, r.env.movement_bonus), (3, 4, true, 0.25));
        assert_eq!((r.net.word_embed, r.net.gru_hidden), (8, 32));
        let c = LowConfig::load(&dir.join("low_image_cpu.toml")).unwrap();
        c.validate().unwrap();
        assert_eq!((c.obs, c.conv.clone()), (ObsKind::Image, ConvNetConfig::cpu()));
        // the same learning values and HIR
        assert_eq!((c.dqn.lr, c.dqn.gamma, c.dqn.polyak), (r.dqn.lr, r.dqn.gamma, r.dqn.polyak));
        assert_eq!((c.hir.clone(), c.env.clone(), c.net.clone()), (r.hir.clone(), r.env.clone(), r.net.clone()));
        // a frame size the network cannot read is refused
        let mut bad = c.clone();
        bad.env.image = Some(crate::env::ImageConfig { size: 32, ..Default::default() });
        assert!(bad.validate().unwrap_err().to_string().contains("env.image.size = 32"));
        let tiny = LowConfig { replay_bytes: 100, ..c };
        assert!(tiny.validate().unwrap_err().to_string().contains("replay_bytes = 100"));
    }

    #[test]
    fn the_paper_config_has_the_papers_values() {
        let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/configs"));
        let p = LowConfig::load(&dir.join("low_paper.toml")).unwrap();
        p.validate().unwrap();
        let s = &p.schedule;
        assert_eq!((s.episodes_per_cycle, s.updates_per_episode, s.warmup_cycles), (50, 100, 10));
        assert_eq!(s.buffer_capacity, 2_000_000);
        assert_eq!((p.dqn.lr, p.dqn.polyak, p.dqn.eps_decay, p.dqn.eps_min), (1e-4, 0.95, 0.993, 0.1));
        assert_eq!((p.dqn.gamma, p.dqn.batch_size, p.hir.future_k), (0.9, 128, 4));
        assert!(!p.hir.success_terminal && p.hir.enabled && p.dqn.lr_schedule.is_empty());
        assert_eq!(p.net, NetConfig::reference().with_reference_gru());
        assert_eq!(p.env, LowLevelConfig::default());
        assert_eq!((p.split, p.templates.len(), p.texts_per_meaning), (SplitChoice::None, 0, 0));
        // the reference GRU on the tuned schedule
        let g = LowConfig::load(&dir.join("low_reference_gru.toml")).unwrap();
        let tuned = LowConfig::load(&dir.join("long_language.toml")).unwrap();
        assert_eq!(g.net, NetConfig::default().with_reference_gru());
        assert_eq!((&g.schedule, &g.dqn, &g.hir), (&tuned.schedule, &tuned.dqn, &tuned.hir));
        assert_eq!(g.env, LowLevelConfig::default());
        // the diverse low level: as its figures were made, and the same under the paper's protocol for 150 cycles
        let d = LowConfig::load(&dir.join("low_diverse.toml")).unwrap();
        assert_eq!(d.env, LowLevelConfig::default().without_reference_conditions());
        let dp = LowConfig::load(&dir.join("low_diverse_protocol.toml")).unwrap();
        assert_eq!((&dp.env, dp.schedule.cycles), (&LowLevelConfig::default(), 150));
        assert_eq!(
            (&dp.dqn, &dp.hir, &dp.net, &dp.family, &dp.setting),
            (&d.dqn, &d.hir, &d.net, &d.family, &d.setting)
        );
        assert_eq!(Schedule { cycles: d.schedule.cycles, ..dp.schedule.clone() }, d.schedule);
        // Table 1's config: the tuned schedule and network, the paper's environment, the reference's wording
        let t = LowConfig::load(&dir.join("low_protocol.toml")).unwrap();
        assert_eq!((&t.schedule, &t.dqn, &t.hir, &t.net), (&tuned.schedule, &tuned.dqn, &tuned.hir, &tuned.net));
        assert_eq!(t.env, LowLevelConfig::default());
        assert_eq!(t.templates, vec!["one_hop_reference".to_string()]);
    }

    #[test]
    fn systematic_any_form_split_keeps_every_red_first_half_meaning_out_of_training() {
        let cfg = LowConfig { split: SplitChoice::SystematicAnyForm, ..LowConfig::default() };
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
        // "red" is never read in training
        assert!(texts.iter().enumerate().all(|(i, t)| !s.train_texts[i] || !t.to_lowercase().contains("red")));
        // relabeling is restricted to training meanings, goals' texts to training texts
        let env = make_env(&cfg, &s, Part::Train).unwrap();
        let mut env = match env {
            AnyEnv::Kinematic(e) => e,
            AnyEnv::Rapier(_) => unreachable!(),
        };
        env.reset(3);
        for a in 0..40 {
            let st = env.step(a % env.num_actions()).unwrap();
            assert!(st.achieved.iter().all(|m| s.train_meanings.contains(&(*m as usize))));
            assert!(s.train_meanings.contains(&(env.goal() as usize)));
            assert!(s.train_texts[env.goal_text().unwrap() as usize]);
        }
    }

    #[test]
    fn the_systematic_split_holds_out_the_16_meanings_anchored_on_red() {
        let cfg = LowConfig { split: SplitChoice::Systematic, ..LowConfig::default() };
        let s = Setup::new(&cfg).unwrap();
        assert_eq!((s.train_meanings.len(), s.test_meanings.len()), (64, 16));
        assert!(s.train_meanings.iter().all(|m| !s.test_meanings.contains(m)));
        let red = crate::scene::AttrValue::Color(crate::scene::Color::Red);
        for m in 0..s.set.meanings().len() {
            let anchored = crate::family::anchored_on(&s.set.meanings()[m].program, red);
            assert_eq!(s.test_meanings.contains(&m), anchored, "{}", s.set.text_of(m));
        }
        let (texts, first) = s.goals.flat();
        let mut red_as_target = 0;
        for (i, t) in texts.iter().enumerate() {
            let m = first.partition_point(|&f| f <= i) - 1;
            if s.train_texts[i] {
                assert!(!in_first_half(t, "red") && !s.test_meanings.contains(&m), "{t}");
                red_as_target += t.contains(" red ") as usize;
            }
            if s.test_texts[i] {
                assert!(in_first_half(t, "red") && s.test_meanings.contains(&m), "{t}");
            }
        }
        // red is still read in training, as C2: "… are there any red balls …"
        assert!(red_as_target > 0);
        let i = s.set.find("There is a blue ball; are there any red balls left of it?").unwrap();
        assert!(s.train_texts[s.flat_of[i]]);
        // evaluation on the test part reads only test texts of the 16 meanings
        let env = make_env(&cfg, &s, Part::Test).unwrap();
        let mut env = match env {
            AnyEnv::Kinematic(e) => e,
            AnyEnv::Rapier(_) => unreachable!(),
        };
        for seed in 0..5 {
            env.reset(seed);
            for a in 0..20 {
                assert!(s.test_meanings.contains(&(env.goal() as usize)));
                assert!(s.test_texts[env.goal_text().unwrap() as usize]);
                env.step(a).unwrap();
            }
        }
    }

    /// An encoder that records the ids it encodes.
    #[derive(Debug)]
    struct Spy {
        inner: crate::learn::encoder::GruEncoder,
        seen: std::sync::Arc<std::sync::Mutex<Vec<i64>>>,
    }

    impl crate::learn::encoder::InstructionEncoder for Spy {
        fn dim(&self) -> i64 {
            self.inner.dim()
        }
        fn prepare(&self, goals: &[u32], rng: &mut rand_chacha::ChaCha8Rng) -> crate::learn::encoder::Prepared {
            self.inner.prepare(goals, rng)
        }
        fn prepare_texts(&self, goals: &[u32], texts: &[u32]) -> crate::learn::encoder::Prepared {
            self.inner.prepare_texts(goals, texts)
        }
        fn forward(&self, input: &crate::learn::encoder::Prepared, train: bool) -> tch::Tensor {
            self.seen.lock().unwrap().extend(Vec::<i64>::try_from(&input.0).unwrap());
            self.inner.forward(input, train)
        }
        fn stochastic(&self) -> bool {
            false
        }
        fn rows(&self) -> i64 {
            self.inner.rows()
        }
        fn restrict_texts(&mut self, allowed: &[bool]) {
            self.inner.restrict_texts(allowed)
        }
        fn to_device(&mut self, device: tch::Device) {
            self.inner.to_device(device)
        }
    }

    /// The texts the policy read at each step of one greedy episode, and the
    /// texts the environment held for the goal at each step.
    fn texts_read(paraphrase: crate::env::Paraphrase) -> (Vec<i64>, Vec<Option<u32>>, Vec<u32>) {
        use rand::SeedableRng;
        let cfg = LowConfig {
            env: LowLevelConfig { paraphrase, ..LowLevelConfig::default() },
            split: SplitChoice::Standard,
            ..LowConfig::default()
        };
        let s = Setup::new(&cfg).unwrap();
        let mut env = make_env(&cfg, &s, Part::Train).unwrap();
        let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let built = std::cell::Cell::new(0);
        let net = NetConfig { pair: vec![16], head: vec![16], ..NetConfig::default() };
        let mut agent = crate::learn::ddqn::Agent::new(cfg.dqn.clone(), |p| {
            let inner = crate::learn::encoder::GruEncoder::new(&(p / "enc"), &s.goals, 8, 8);
            // the online network (built first) records; the target's encoder gets a list of its own
            let log = if built.replace(built.get() + 1) == 0 { seen.clone() } else { Default::default() };
            crate::learn::qnet::QNet::new(&(p / "q"), env.features(), &net, Box::new(Spy { inner, seen: log }))
        })
        .unwrap();
        agent.restrict_texts(s.part(Part::Train).1);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let (steps, _) = super::super::train::collect_episode(&mut env, &agent, 0.0, 5, &mut rng).unwrap();
        env.reset(5);
        let mut held = Vec::new();
        for st in &steps {
            held.push(env.goal_text());
            env.step(st.action as usize).unwrap();
        }
        let read = seen.lock().unwrap().clone();
        assert!(read.iter().all(|&t| s.train_texts[t as usize]), "only training texts are read");
        (read, held, steps.iter().map(|st| st.goal).collect())
    }

    #[test]
    fn the_policy_reads_the_text_held_for_its_goal() {
        let (read, held, goals) = texts_read(crate::env::Paraphrase::PerGoal);
        assert_eq!(read.len(), 100, "one encoding per greedy action");
        let held: Vec<i64> = held.iter().map(|t| t.expect("a held text") as i64).collect();
        assert_eq!(read, held);
        // one text for a goal's whole life
        assert!(goals.windows(2).zip(held.windows(2)).any(|(g, t)| g[0] == g[1] && t[0] == t[1]));
        // per_step: no text held, and the policy draws a paraphrase at every action
        let (read, held, goals) = texts_read(crate::env::Paraphrase::PerStep);
        assert!(held.iter().all(Option::is_none));
        assert_eq!(read.len(), 100);
        let changed = (1..100).filter(|&t| goals[t] == goals[t - 1] && read[t] != read[t - 1]).count();
        assert!(changed > 10, "{changed} paraphrase changes within a goal");
    }

    #[test]
    fn templates_keep_the_earlier_texts_and_frozen_configs_keep_their_choices() {
        let all = Setup::new(&LowConfig::default()).unwrap();
        assert_eq!(all.set.len(), 70_400);
        let cfg = LowConfig { templates: vec!["one_hop".into()], ..LowConfig::default() };
        let old = Setup::new(&cfg).unwrap();
        assert_eq!((old.set.len(), old.set.meanings().len()), (57_600, 80));
        // the same texts in the same order as the family gave before one_hop_reference
        assert!(old.set.instructions().iter().zip(all.set.instructions()).all(|(a, b)| a == b));
        let bad = LowConfig { templates: vec!["two_hop".into()], ..LowConfig::default() };
        assert!(Setup::new(&bad).unwrap_err().to_string().contains("no template `two_hop`"));
        // a frozen config from before `[env] paraphrase`: the choices its run was made with
        let old_text = "family = \"clevr_standard\"\nsplit = \"systematic\"\n[env]\nmax_steps = 100\n";
        let (c, legacy) = LowConfig::parse_frozen(old_text).unwrap();
        assert!(legacy);
        assert_eq!(c.env, LowLevelConfig::default().without_reference_conditions());
        assert_eq!((c.split, c.templates.clone()), (SplitChoice::SystematicAnyForm, vec!["one_hop".to_string()]));
        // one written now is read as written
        let now = LowConfig { split: SplitChoice::Systematic, ..LowConfig::default() };
        assert_eq!(LowConfig::parse_frozen(&now.to_toml()).unwrap(), (now, false));
        // as plain configs, files without the new keys take the new defaults
        assert_eq!(LowConfig::parse(old_text).unwrap().env.paraphrase, crate::env::Paraphrase::PerGoal);
    }
}
