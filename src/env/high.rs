//! The high-level environment of the paper's §4.3 and Algorithm 2, and the
//! flat baseline's environment (Appendix H.4), both over a [`Task`].
//!
//! - [`HighLevelEnv`]: a high-level action picks one instruction of a fixed
//!   set I (meanings of the low level's instruction set, one sentence each);
//!   the frozen low-level policy then acts for T′ = 5 steps with that
//!   instruction as its goal (the paper's fixed T′; [`HighLevelConfig::stop_early`]
//!   ends the T′ loop once the instruction holds, off by default). The
//!   transition the learner sees is one step (γ, not γ⁵, App. C).
//! - [`FlatEnv`]: the same task with the low-level actions (40 pushes) as
//!   actions, each a step; its episodes last T′ × the high level's steps, so
//!   both spend the same low-level budget.
//!
//! Both reset by the task's rule (redraw until at most n constraint parts
//! hold), reward every step with the task's reward (0 when all hold, −10
//! otherwise), end `terminated` on success when the task says so, and
//! `truncated` at the step limit (100 high-level steps).
//!
//! **Open instructions** ([`InstructionMask::Open`], off by default: the
//! paper's I is fixed). With it, the high level may pick, at each step, only
//! the instructions of I that Ω(s) applies to (their objects are in the
//! scene) and that do not hold in s: [`TaskEnv::action_mask`]. Why: those are
//! the only goals the low level was trained on (its environment draws a goal
//! among the applicable statements that are false), so a held or
//! inapplicable instruction asks it for something it never learned, and in
//! practice does nothing. Two failures of the fixed I come from them: a
//! greedy high level whose Q-values are nearly flat repeats one instruction
//! that already holds for the rest of the episode, and in the diverse
//! setting two thirds of the 240 instructions name objects that are absent.
//! When no instruction is open, every instruction of I is offered.
//!
//! **Sorted objects** ([`ObjectOrder::Sorted`], off by default: the paper's
//! high level sees the low level's observation as it is). With it, the rows of
//! the state the high level sees are sorted by colour, then shape (the
//! one-hot columns of [`super::FEATURES`]), so a row's place says which
//! object it is likely to be. Why: in the diverse setting each episode draws
//! five of the fifteen (colour, shape) kinds in a random order, and a task
//! such as color_ordering is a statement about the objects' colours, so over
//! scene-ordered rows an MLP must learn the same value once per assignment of
//! kinds to rows; over sorted rows the ordering tasks read "x increases down
//! the rows". The actions (instructions of I) name objects by their
//! attributes, not by row, so the order changes nothing else; the low level
//! keeps its own observation. Only HAL reads it: a flat agent's pushes name
//! objects by their row. Measured on color_ordering it did not help (12 %
//! against 14–23 % for scene order, random instructions 30 %;
//! docs/results/high.md): the row order was not what held the diverse tasks
//! back, and the paper's default stays.
//!
//! **Kind-keyed objects** ([`ObjectOrder::Kinds`], off by default). With it,
//! the high level's state has one slot per (colour, shape) kind of the
//! observation's one-hots ([`KIND_SLOTS`] = 24), each (present, x, y): the
//! object of that kind, or zeros. Why: sorting fixes where a kind's row
//! lands only up to which other kinds are present (a red cube is row 0 or
//! row 2), so each of the 240 instructions, which names its objects by kind,
//! still reads a different row from one scene to the next. Over the slots an
//! instruction's anchor and its targets sit at the same inputs in every
//! scene, and an MLP can read "the red cube is right of the green objects"
//! at fixed places. It needs objects of distinct kinds (the diverse setting
//! draws them so, the standard one has five colours of one shape): a scene
//! with two objects of one kind is refused at reset, with the kind named.
//! Only HAL reads it, as with sorted rows. Measured over the oracle, it did
//! not help the MLP (color_ordering 3 %, as over scene rows;
//! docs/results/high.md); a network that shares one function across the
//! instructions did (src/learn/grounded.rs reads these slots as its
//! scene code).
//!
//! The high level sees the low level only through [`LowPolicy`]: act on the
//! low-level environment's observation and goal. The learned policy of
//! `hal train low` implements it in `learn`; [`OraclePolicy`] (the scripted
//! oracle) and [`RandomPolicy`] implement it here, so the hierarchy runs and
//! is tested without libtorch.
//!
//! ```
//! use hal::env::high::{HighLevelConfig, HighLevelEnv, OraclePolicy, TaskEnv};
//! use hal::family::Family;
//! use hal::task::Task;
//! use hal_kinematic::{KinematicBackend, KinematicConfig};
//! let set = Family::shipped("clevr_standard").unwrap().instructions().unwrap();
//! let task = Task::shipped("object_sorting").unwrap().clone();
//! let backend = KinematicBackend::new(KinematicConfig::default());
//! let mut env = HighLevelEnv::new(backend, set, task, OraclePolicy::default(), HighLevelConfig::default()).unwrap();
//! let _state = env.reset(3).unwrap();
//! let step = env.step(0).unwrap(); // instruction 0 for T′ = 5 pushes
//! assert_eq!(step.low_steps, 5);
//! assert!(step.reward == 0.0 || step.reward == -10.0);
//! ```

use super::oracle::Oracle;
use super::{EnvError, LowLevelConfig, LowLevelEnv, Observation};
use crate::family::InstructionSet;
use crate::scene::{Color, RelationGraph, RelationRule, Scene, Shape};
use crate::supervisor::Supervisor;
use crate::task::{Check, Task};
use crate::world::{World, WorldConfig};
use hal_physics::{Backend, Push};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A low-level policy the high level can call: the action for the low-level
/// environment's current observation and goal.
pub trait LowPolicy<B: Backend> {
    /// The action to take now (the environment's state must be left as it is).
    fn act(&mut self, env: &mut LowLevelEnv<B>) -> Result<usize, EnvError>;
    /// A short name for reports.
    fn name(&self) -> String;
}

/// The scripted oracle ([`Oracle`]), sparing the anchor, as a low-level
/// policy; a uniformly random push when the goal is not a relation goal it
/// understands or one no push can meet.
#[derive(Debug, Clone)]
pub struct OraclePolicy {
    oracle: Oracle,
    rng: ChaCha8Rng,
}

impl Default for OraclePolicy {
    fn default() -> Self {
        OraclePolicy {
            oracle: Oracle::new(RelationRule::default()).sparing_the_anchor(),
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }
}

impl OraclePolicy {
    /// The oracle, its random pushes (where it sees no goal it understands) drawn from `seed`.
    pub fn seeded(seed: u64) -> OraclePolicy {
        OraclePolicy { rng: ChaCha8Rng::seed_from_u64(seed), ..OraclePolicy::default() }
    }
}

impl<B: Backend> LowPolicy<B> for OraclePolicy {
    fn act(&mut self, env: &mut LowLevelEnv<B>) -> Result<usize, EnvError> {
        Ok(match env.oracle_action(&self.oracle) {
            Some(a) => a,
            None => self.rng.random_range(0..env.num_actions()),
        })
    }
    fn name(&self) -> String {
        "oracle".into()
    }
}

/// Uniformly random pushes.
#[derive(Debug, Clone)]
pub struct RandomPolicy(pub ChaCha8Rng);

impl<B: Backend> LowPolicy<B> for RandomPolicy {
    fn act(&mut self, env: &mut LowLevelEnv<B>) -> Result<usize, EnvError> {
        Ok(self.0.random_range(0..env.num_actions()))
    }
    fn name(&self) -> String {
        "random".into()
    }
}

/// One step of a task environment, gym-shaped.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskStep {
    /// the state observation after the step (`k` rows of [`super::FEATURES`])
    pub state: Vec<f32>,
    /// the task's reward
    pub reward: f32,
    /// the task succeeded and ends there
    pub terminated: bool,
    /// the step limit was reached
    pub truncated: bool,
    /// every constraint part holds now
    pub success: bool,
    /// which constraint parts hold now
    pub check: Check,
    /// low-level environment steps this step took
    pub low_steps: u32,
    /// the pushes executed, in order
    pub pushes: Vec<Push>,
    /// HAL: whether the instruction holds after its T′ steps (`None` for flat)
    pub instruction_holds: Option<bool>,
}

/// What the learners of `learn` need of a task environment.
pub trait TaskEnv {
    /// Number of actions.
    fn num_actions(&self) -> usize;
    /// Numbers in a state observation.
    fn state_width(&self) -> usize;
    /// A new episode, drawn by the task's reset rule from `seed`.
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError>;
    /// Takes an action.
    fn step(&mut self, action: usize) -> Result<TaskStep, EnvError>;
    /// Which actions may be taken now (`None`: all of them). A mask always
    /// allows at least one action. (No default: an environment that wraps
    /// another must pass its mask on.)
    fn action_mask(&self) -> Option<&[bool]>;
    /// The share of the task's constraint parts that hold now, in [0, 1]
    /// (`None`: a task without parts). A wrapper must pass it on.
    fn progress(&self) -> Option<f64> {
        None
    }
}

/// The share of `check`'s parts that hold (`None` without parts).
pub fn progress_of(check: &Check) -> Option<f64> {
    let total = check.total();
    (total > 0).then(|| check.holding() as f64 / total as f64)
}

/// A [`TaskEnv`] of the push world: a task file's task over a scene of
/// objects. (The learners need only [`TaskEnv`]; the Crafting world's task
/// environments implement that alone.)
pub trait PushTaskEnv: TaskEnv {
    /// The task.
    fn task(&self) -> &Task;
    /// The scene now.
    fn scene(&self) -> &Scene;
}

/// Which instructions of I the high level may pick at a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InstructionMask {
    /// every instruction of I, always (the paper's fixed set)
    #[default]
    All,
    /// the instructions that Ω(s) applies to and that do not hold in s (module docs)
    Open,
}

/// The order of the object rows in the state the high level sees.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObjectOrder {
    /// the scene's order, the low level's observation as it is (paper)
    #[default]
    Scene,
    /// sorted by colour, then shape, then scene order (module docs)
    Sorted,
    /// one slot per (colour, shape) kind, present or not (module docs)
    Kinds,
}

/// Parameters of the high-level environment (defaults: the paper's App. C–D).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HighLevelConfig {
    /// high-level steps per episode (paper: 100)
    pub max_steps: u32,
    /// low-level steps per instruction, T′ (paper: 5)
    pub steps_per_instruction: u32,
    /// end an instruction's T′ steps as soon as it holds (paper: no)
    pub stop_early: bool,
    /// which instructions may be picked: "all" (paper) or "open" (module docs)
    pub mask: InstructionMask,
    /// the object rows of the high level's state: "scene" (paper), "sorted" or "kinds" (module docs)
    pub order: ObjectOrder,
}

impl Default for HighLevelConfig {
    fn default() -> Self {
        HighLevelConfig {
            max_steps: 100,
            steps_per_instruction: 5,
            stop_early: false,
            mask: InstructionMask::All,
            order: ObjectOrder::Scene,
        }
    }
}

impl HighLevelConfig {
    /// Checks the values; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        if self.max_steps == 0 {
            return Err("high.max_steps must be at least 1".into());
        }
        if self.steps_per_instruction == 0 {
            return Err("high.steps_per_instruction must be at least 1".into());
        }
        Ok(())
    }
}

/// The rows of a state observation ([`super::FEATURES`] numbers each: x, y,
/// the colour one-hot, the shape one-hot) sorted by colour, then shape (in
/// the order of `Color::ALL` and `Shape::ALL`); a stable sort, so objects of
/// one kind keep the scene's order.
pub fn sorted_rows(state: &[f32]) -> Vec<f32> {
    let hot = |r: &[f32]| r.iter().position(|&v| v > 0.5).unwrap_or(r.len());
    let key = |r: &[f32]| (hot(&r[2..10]), hot(&r[10..13]));
    let mut rows: Vec<&[f32]> = state.chunks_exact(super::FEATURES).collect();
    rows.sort_by_key(|r| key(r));
    rows.concat()
}

/// Slots of the kind-keyed state ([`ObjectOrder::Kinds`]): one per (colour, shape) of the observation's one-hots.
pub const KIND_SLOTS: usize = 8 * 3;

/// Numbers per slot of the kind-keyed state: present (0 or 1), x, y.
pub const SLOT_FEATURES: usize = 3;

/// The kind of an observation row ([`super::FEATURES`] numbers: x, y, the
/// colour one-hot, the shape one-hot) as its slot of the kind-keyed state,
/// colour-major (`colour · 3 + shape`, in the order of `Color::ALL` and
/// `Shape::ALL`); `None` for a row without both one-hots.
fn kind_slot(row: &[f32]) -> Option<usize> {
    let hot = |r: &[f32]| r.iter().position(|&v| v > 0.5);
    Some(hot(&row[2..10])? * 3 + hot(&row[10..13])?)
}

/// The kind-keyed state of an observation: [`KIND_SLOTS`] slots of
/// [`SLOT_FEATURES`] numbers, slot `colour · 3 + shape` holding (1, x, y) of
/// the object of that kind and zeros where the scene has none. Errs, naming
/// the kind, when two objects share one (the slots could not tell them
/// apart) or a row has no kind.
pub fn kind_slots(state: &[f32]) -> Result<Vec<f32>, EnvError> {
    let mut out = vec![0.0; KIND_SLOTS * SLOT_FEATURES];
    for (i, row) in state.chunks_exact(super::FEATURES).enumerate() {
        let k = kind_slot(row).ok_or_else(|| {
            EnvError::Config(format!("high.order = \"kinds\": object {i} of the observation has no colour and shape"))
        })?;
        let slot = &mut out[k * SLOT_FEATURES..(k + 1) * SLOT_FEATURES];
        if slot[0] != 0.0 {
            let (c, s) = (Color::ALL[k / 3], Shape::ALL[k % 3]);
            return Err(EnvError::Config(format!(
                "high.order = \"kinds\" needs objects of distinct kinds, and this scene has two {} {}s: use order = \"scene\" or \"sorted\"",
                c.name(),
                s.name()
            )));
        }
        slot.copy_from_slice(&[1.0, row[0], row[1]]);
    }
    Ok(out)
}

/// Draws initial scenes by the task's reset rule: `draw(k)` loads the k-th
/// candidate and returns its check; the first accepted one is kept, or the
/// last after `tries`. Returns the number of draws.
fn reset_by_rule(task: &Task, mut draw: impl FnMut(u64) -> Result<Check, EnvError>) -> Result<u32, EnvError> {
    let tries = task.reset.tries.max(1);
    for k in 0..tries {
        let check = draw(k as u64)?;
        if task.accepts_initial(&check) {
            return Ok(k as u32 + 1);
        }
    }
    Ok(tries as u32)
}

/// The seed of the k-th candidate scene of an episode.
fn candidate_seed(seed: u64, k: u64) -> u64 {
    if k == 0 {
        seed
    } else {
        seed ^ k.wrapping_mul(0xD6E8_FEB8_6659_FD93).rotate_left(17)
    }
}

/// The high-level environment. See the module docs.
pub struct HighLevelEnv<B: Backend, P: LowPolicy<B>> {
    low: LowLevelEnv<B>,
    policy: P,
    task: Task,
    instructions: Vec<usize>,
    config: HighLevelConfig,
    t: u32,
    draws: u32,
    done: bool,
    /// per action: Ω(s) applies to its instruction (fixed within an episode:
    /// it reads only the objects' attributes)
    applies: Vec<bool>,
    /// per action: open now (with [`InstructionMask::Open`])
    open: Vec<bool>,
}

impl<B: Backend, P: LowPolicy<B>> HighLevelEnv<B, P> {
    /// The environment of `task` over a world on `backend`, with the low
    /// level's instruction set `set` (I is all its meanings) and `policy`.
    pub fn new(
        backend: B,
        set: InstructionSet,
        task: Task,
        policy: P,
        config: HighLevelConfig,
    ) -> Result<HighLevelEnv<B, P>, EnvError> {
        let instructions = (0..set.meanings().len()).collect();
        Self::with_instructions(backend, set, instructions, task, policy, config)
    }

    /// As [`Self::new`] with I given as meaning indices of `set`.
    pub fn with_instructions(
        backend: B,
        set: InstructionSet,
        instructions: Vec<usize>,
        task: Task,
        policy: P,
        config: HighLevelConfig,
    ) -> Result<HighLevelEnv<B, P>, EnvError> {
        config.validate().map_err(EnvError::Config)?;
        if instructions.is_empty() {
            return Err(EnvError::Config("the high level's instruction set is empty".into()));
        }
        if let Some(&m) = instructions.iter().find(|&&m| m >= set.meanings().len()) {
            return Err(EnvError::Config(format!(
                "instruction {m} is not a meaning of the low level's set ({} meanings)",
                set.meanings().len()
            )));
        }
        let world = World::new(backend, WorldConfig { setting: task.setting, ..WorldConfig::default() })?;
        let steps = config.max_steps.saturating_mul(config.steps_per_instruction);
        // goals are set by the high level; the low level never draws its own
        let lc = LowLevelConfig { max_steps: steps, steps_per_goal: u32::MAX, ..LowLevelConfig::default() };
        let low = LowLevelEnv::new(world, Supervisor::new(set, RelationRule::default()), lc);
        let n = instructions.len();
        Ok(HighLevelEnv {
            low,
            policy,
            task,
            instructions,
            config,
            t: 0,
            draws: 0,
            done: true,
            applies: vec![true; n],
            open: vec![true; n],
        })
    }

    /// Recomputes the open instructions of the current state (after a
    /// reset, `reset_applies` first recomputes which ones Ω(s) applies to).
    fn refresh_open(&mut self, reset_applies: bool) {
        if self.config.mask == InstructionMask::All {
            return;
        }
        if reset_applies {
            let mut applicable = vec![false; self.low.supervisor().instructions().meanings().len()];
            for &m in self.low.applicable_goals() {
                applicable[m] = true;
            }
            for (a, &m) in self.applies.iter_mut().zip(&self.instructions) {
                *a = applicable[m];
            }
        }
        let truth = self.low.supervisor().truth();
        for ((o, &a), &m) in self.open.iter_mut().zip(&self.applies).zip(&self.instructions) {
            *o = a && !truth.contains(m);
        }
        if !self.open.contains(&true) {
            self.open.fill(true);
        }
    }

    /// The state the high level sees: the low level's observation, its rows
    /// in the configured [`ObjectOrder`].
    pub fn state(&self) -> Vec<f32> {
        let obs = self.low.observation();
        match self.config.order {
            ObjectOrder::Scene => obs.state.clone(),
            ObjectOrder::Sorted => sorted_rows(&obs.state),
            // kinds never change within an episode, and `reset` checked them
            ObjectOrder::Kinds => kind_slots(&obs.state).unwrap_or_else(|_| vec![0.0; KIND_SLOTS * SLOT_FEATURES]),
        }
    }

    /// The low-level environment (its world, supervisor and observation).
    pub fn low(&self) -> &LowLevelEnv<B> {
        &self.low
    }

    /// The low-level policy.
    pub fn policy(&self) -> &P {
        &self.policy
    }

    /// I: the meaning of every high-level action.
    pub fn instructions(&self) -> &[usize] {
        &self.instructions
    }

    /// The sentence of high-level action `i` (its meaning's canonical text).
    pub fn instruction_text(&self, i: usize) -> &str {
        self.low.supervisor().instructions().text_of(self.instructions[i])
    }

    /// The configuration.
    pub fn config(&self) -> &HighLevelConfig {
        &self.config
    }

    /// Scene draws the last reset took.
    pub fn reset_draws(&self) -> u32 {
        self.draws
    }

    /// High-level steps taken in this episode.
    pub fn t(&self) -> u32 {
        self.t
    }

    /// Which constraint parts hold now.
    pub fn check(&self) -> Check {
        self.task.check_graph(self.low.world().scene(), self.low.graph())
    }

    /// [`TaskEnv::step`], calling `on_low(env, step)` after each of the T′
    /// low-level steps (to record them).
    pub fn step_with(
        &mut self,
        action: usize,
        mut on_low: impl FnMut(&LowLevelEnv<B>, &super::Step) -> Result<(), EnvError>,
    ) -> Result<TaskStep, EnvError> {
        if self.done {
            return Err(EnvError::EpisodeOver(self.t));
        }
        let &m = self.instructions.get(action).ok_or_else(|| {
            EnvError::Config(format!("high-level action {action} out of range (I has {})", self.instructions.len()))
        })?;
        self.low.set_goal(m);
        let mut pushes = Vec::with_capacity(self.config.steps_per_instruction as usize);
        for _ in 0..self.config.steps_per_instruction {
            let a = self.policy.act(&mut self.low)?;
            let s = self.low.step(a)?;
            on_low(&self.low, &s)?;
            pushes.extend(s.info.push);
            if self.config.stop_early && s.info.goal_achieved {
                break;
            }
        }
        let holds = self.low.goal_program().holds(self.low.graph());
        Ok(self.end_step(pushes, Some(holds)))
    }

    /// A high-level step in which the low level receives no instruction: no
    /// push, the world stays as it is, and the step counts towards the
    /// episode's limit and earns the task's reward of the unchanged state.
    /// What a high level whose action names no instruction of the low
    /// level's set gets (a generated sentence the grammar rejects, or whose
    /// program is not one of the set's meanings); `instruction_holds` is `None`.
    pub fn pass(&mut self) -> Result<TaskStep, EnvError> {
        if self.done {
            return Err(EnvError::EpisodeOver(self.t));
        }
        Ok(self.end_step(Vec::new(), None))
    }

    /// Counts the step, checks the task and ends the episode on success or at the limit.
    fn end_step(&mut self, pushes: Vec<Push>, instruction_holds: Option<bool>) -> TaskStep {
        self.t += 1;
        let check = self.check();
        let success = check.all();
        let terminated = success && self.task.end_on_success;
        let truncated = !terminated && self.t >= self.config.max_steps;
        self.done = terminated || truncated;
        self.refresh_open(false);
        TaskStep {
            state: self.state(),
            reward: self.task.reward(&check),
            terminated,
            truncated,
            success,
            check,
            low_steps: pushes.len() as u32,
            pushes,
            instruction_holds,
        }
    }
}

impl<B: Backend, P: LowPolicy<B>> TaskEnv for HighLevelEnv<B, P> {
    fn num_actions(&self) -> usize {
        self.instructions.len()
    }
    fn state_width(&self) -> usize {
        match self.config.order {
            ObjectOrder::Kinds => KIND_SLOTS * SLOT_FEATURES,
            _ => self.low.observation().state.len(),
        }
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        let (low, task) = (&mut self.low, &self.task);
        self.draws = reset_by_rule(task, |k| {
            low.reset(candidate_seed(seed, k));
            Ok(task.check_graph(low.world().scene(), low.graph()))
        })?;
        if self.config.order == ObjectOrder::Kinds {
            kind_slots(&self.low.observation().state)?;
        }
        self.t = 0;
        self.done = false;
        self.refresh_open(true);
        Ok(self.state())
    }
    fn step(&mut self, action: usize) -> Result<TaskStep, EnvError> {
        self.step_with(action, |_, _| Ok(()))
    }
    fn action_mask(&self) -> Option<&[bool]> {
        (self.config.mask == InstructionMask::Open).then_some(&self.open[..])
    }
    fn progress(&self) -> Option<f64> {
        progress_of(&self.check())
    }
}

impl<B: Backend, P: LowPolicy<B>> PushTaskEnv for HighLevelEnv<B, P> {
    fn task(&self) -> &Task {
        &self.task
    }
    fn scene(&self) -> &Scene {
        self.low.world().scene()
    }
}

/// The flat baseline's environment: the task over the low-level actions.
pub struct FlatEnv<B: Backend> {
    world: World<B>,
    task: Task,
    rule: RelationRule,
    graph: RelationGraph,
    obs: Observation,
    max_steps: u32,
    t: u32,
    draws: u32,
    done: bool,
}

impl<B: Backend> FlatEnv<B> {
    /// The flat environment of `task` on `backend`; episodes last `max_steps`
    /// pushes (the high level's 100 × T′ = 500 for an equal budget).
    pub fn new(backend: B, task: Task, max_steps: u32) -> Result<FlatEnv<B>, EnvError> {
        if max_steps == 0 {
            return Err(EnvError::Config("flat.max_steps must be at least 1".into()));
        }
        let world = World::new(backend, WorldConfig { setting: task.setting, ..WorldConfig::default() })?;
        let rule = RelationRule::default();
        let graph = RelationGraph::new(world.scene(), &rule);
        let obs = Observation::of(world.scene());
        Ok(FlatEnv { world, task, rule, graph, obs, max_steps, t: 0, draws: 0, done: true })
    }

    /// The world.
    pub fn world(&self) -> &World<B> {
        &self.world
    }

    /// Steps taken in this episode.
    pub fn t(&self) -> u32 {
        self.t
    }

    /// Scene draws the last reset took.
    pub fn reset_draws(&self) -> u32 {
        self.draws
    }

    fn refresh(&mut self) -> Check {
        self.graph = RelationGraph::new(self.world.scene(), &self.rule);
        self.obs = Observation::of(self.world.scene());
        self.task.check_graph(self.world.scene(), &self.graph)
    }
}

impl<B: Backend> TaskEnv for FlatEnv<B> {
    fn num_actions(&self) -> usize {
        self.world.num_actions()
    }
    fn state_width(&self) -> usize {
        self.obs.state.len()
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        let (world, task, rule) = (&mut self.world, &self.task, &self.rule);
        self.draws = reset_by_rule(task, |k| {
            world.reset(candidate_seed(seed, k))?;
            Ok(task.check_graph(world.scene(), &RelationGraph::new(world.scene(), rule)))
        })?;
        self.refresh();
        self.t = 0;
        self.done = false;
        Ok(self.obs.state.clone())
    }
    fn step(&mut self, action: usize) -> Result<TaskStep, EnvError> {
        if self.done {
            return Err(EnvError::EpisodeOver(self.t));
        }
        let out = self.world.step(action)?;
        self.t += 1;
        let check = self.refresh();
        let success = check.all();
        let terminated = success && self.task.end_on_success;
        let truncated = !terminated && self.t >= self.max_steps;
        self.done = terminated || truncated;
        Ok(TaskStep {
            state: self.obs.state.clone(),
            reward: self.task.reward(&check),
            terminated,
            truncated,
            success,
            check,
            low_steps: 1,
            pushes: vec![out.push],
            instruction_holds: None,
        })
    }
    fn action_mask(&self) -> Option<&[bool]> {
        None
    }
    fn progress(&self) -> Option<f64> {
        progress_of(&self.task.check_graph(self.world.scene(), &self.graph))
    }
}

impl<B: Backend> PushTaskEnv for FlatEnv<B> {
    fn task(&self) -> &Task {
        &self.task
    }
    fn scene(&self) -> &Scene {
        self.world.scene()
    }
}

#[cfg(test)]
mod tests;
