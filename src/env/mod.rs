//! Gym-shaped environments over a [`World`] (docs/design.md §5.7).
//!
//! [`LowLevelEnv`] is the instruction-following task of the paper's §4.2 and
//! Appendix D.1: the agent sees the state and an instruction `g`, pushes, and
//! is rewarded by the language supervisor.
//!
//! - **Goals**: a meaning drawn uniformly among the goal pool's meanings that
//!   apply to the scene (Ω) and are *not yet satisfied*; a new one is drawn
//!   when the goal is reached or after `steps_per_goal` (10) steps on it
//!   (paper Appendix D: "a 10 step time limit on each instruction"). A user
//!   can fix the goal from text ([`LowLevelEnv::set_goal_text`]); a fixed goal
//!   is kept until the next reset.
//! - **One text per goal** ([`Paraphrase::PerGoal`], the default): when a
//!   goal is drawn, one of its meaning's texts (within `text_pool`) is drawn
//!   with it and held for the goal's whole life; [`LowLevelEnv::goal_text`]
//!   and [`LowLevelEnv::goal_instruction`] give it, and a learner reads it.
//!   [`Paraphrase::PerStep`] holds no text: the goal reads as its meaning's
//!   canonical text, and a learner draws a paraphrase at every action (the
//!   behaviour before this option existed).
//! - **Reward**: Ψ(s_{t+1}, g) by default; [`RewardKind::Xor`] is the paper's
//!   variant Ψ(s_{t+1}, g) ∧ ¬Ψ(s_t, g) "to ensure that a_t is inducing the
//!   reward" (§4.2); plus `movement_bonus` when some object moved more than
//!   `movement_threshold` (the image setting's 0.25, Appendix F).
//! - **The reference's anchor conditions** (both on by default). The
//!   *anchor* of a statement is the object its program's first `unique`
//!   picks — the one after "There is" ([`crate::family::anchor_program`]),
//!   found on s_t. With `anchor_reward`, a goal counts as reached (rewarded,
//!   counted, renewed) only if Ψ(s_{t+1}, g) and its anchor moved less than
//!   `anchor_reward_max_move` (0.36 m: the reference's `min_change_th + 0.1`)
//!   during the step. With `anchor_achieved`, a newly true statement enters
//!   V_t only if its anchor moved less than `anchor_achieved_max_move`
//!   (0.26 m, the reference's `min_change_th`). A statement without an
//!   anchor, or whose anchor has no answer on s_t, passes both. The
//!   reference looks the anchor up from the program's outputs, and for the
//!   statements false before the step (those V_t is drawn from) that lookup
//!   lands on object 0 instead of the anchor; here every statement's own
//!   anchor is used. [`Info::goal_achieved`] stays Ψ(s_{t+1}, g);
//!   [`Info::goal_reached`] is the condition the reward and the goal count use.
//! - **Episodes** last `max_steps` (100) steps and end `truncated`, never
//!   `terminated`: the task has no terminal state, and truncation must be
//!   bootstrapped by learners.
//! - **Info** carries what hindsight relabeling needs (Algorithm 1): the
//!   achieved set V_t = {g : Ψ(s_t, g) = 0 ∧ Ψ(s_{t+1}, g) = 1} as meaning
//!   indices, the objects that moved more than `movement_threshold` (unary
//!   statements, named by [`crate::world::object_name`]), and every object's
//!   displacement.
//!
//! The state observation is order-invariant: one row per object of
//! [`FEATURES`] numbers — x, y, a one-hot colour (the 8 CLEVR colours) and a
//! one-hot shape (3) — the object-based representation of Appendix E. With
//! [`LowLevelConfig::image`] the observation also carries a rendered image
//! ([`crate::render`], 64 × 64 × 3 in [0, 1] by default; the pusher is not
//! drawn, since it is parked off the table between pushes).
//!
//! ```
//! use hal::env::{LowLevelConfig, LowLevelEnv};
//! use hal::family::Family;
//! use hal::supervisor::Supervisor;
//! use hal::world::{World, WorldConfig};
//! use hal_kinematic::{KinematicBackend, KinematicConfig};
//! let world = World::new(KinematicBackend::new(KinematicConfig::default()), WorldConfig::default()).unwrap();
//! let set = Family::shipped("clevr_standard").unwrap().instructions().unwrap();
//! let mut env = LowLevelEnv::new(world, Supervisor::new(set, Default::default()), LowLevelConfig::default());
//! let (obs, _info) = env.reset(1);
//! assert_eq!((obs.k, obs.f), (5, hal::env::FEATURES));
//! let step = env.step(3).unwrap();
//! assert!(step.reward == 0.0 || step.reward == 1.0);
//! ```

pub mod high;
pub mod oracle;

use crate::family::InstructionSet;
use crate::lang;
use crate::program::Program;
use crate::render::{Camera, Image, RenderOptions, Renderer};
use crate::scene::{Color, RelationGraph, Scene, Shape};
use crate::supervisor::{MeaningSet, Supervisor};
use crate::world::{PushOutcome, World, WorldError};
use hal_physics::Backend;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Numbers per object in the state observation: x, y, 8 colours, 3 shapes.
pub const FEATURES: usize = 2 + 8 + 3;

/// How the low-level reward is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RewardKind {
    /// Ψ(s_{t+1}, g)
    #[default]
    Psi,
    /// Ψ(s_{t+1}, g) ∧ ¬Ψ(s_t, g)
    Xor,
}

/// Which text of a goal's meaning a learner reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Paraphrase {
    /// one text, drawn with the goal and held for its whole life
    #[default]
    PerGoal,
    /// no held text: a learner draws a paraphrase at every action
    PerStep,
}

/// Parameters of the low-level environment (defaults: the paper's Appendix D
/// and the reference's reward conditions).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LowLevelConfig {
    /// steps per episode; the last step is `truncated` (paper: 100)
    pub max_steps: u32,
    /// steps on one instruction before a new one is drawn (paper: 10)
    pub steps_per_goal: u32,
    /// reward function
    pub reward: RewardKind,
    /// reward added when some object moved more than `movement_threshold` (image setting: 0.25)
    pub movement_bonus: f32,
    /// displacement (m) above which an object counts as moved (0.05)
    pub movement_threshold: f64,
    /// meanings goals are drawn from (e.g. a training split); `None`: all
    pub goal_pool: Option<Vec<usize>>,
    /// `per_goal`: one text drawn with each goal and held for its life; `per_step`: none held
    pub paraphrase: Paraphrase,
    /// instructions (indices into the set) a goal's text is drawn from (e.g. a split's
    /// training texts; a meaning with none of them keeps all of its texts); `None`: all
    pub text_pool: Option<Vec<usize>>,
    /// a goal counts as reached only if its anchor moved less than `anchor_reward_max_move`
    pub anchor_reward: bool,
    /// the anchor's largest displacement (m) in a rewarded step (reference: 0.36)
    pub anchor_reward_max_move: f64,
    /// a statement enters V_t only if its anchor moved less than `anchor_achieved_max_move`
    pub anchor_achieved: bool,
    /// the anchor's largest displacement (m) for a statement of V_t (reference: 0.26)
    pub anchor_achieved_max_move: f64,
    /// also observe a rendered image (the image setting); `None`: state only
    pub image: Option<ImageConfig>,
}

/// Which view an image observation shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum View {
    /// the reference's perspective camera
    #[default]
    Perspective,
    /// straight down onto the table
    Top,
}

/// The image observation (paper Appendix D: 64 × 64 × 3 in [0, 1]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImageConfig {
    /// camera
    pub view: View,
    /// width and height in pixels (64)
    pub size: usize,
    /// rays per pixel along each axis (2)
    pub supersampling: usize,
}

impl Default for ImageConfig {
    fn default() -> Self {
        ImageConfig { view: View::Perspective, size: 64, supersampling: 2 }
    }
}

impl Default for LowLevelConfig {
    fn default() -> Self {
        LowLevelConfig {
            max_steps: 100,
            steps_per_goal: 10,
            reward: RewardKind::Psi,
            movement_bonus: 0.0,
            movement_threshold: 0.05,
            goal_pool: None,
            paraphrase: Paraphrase::PerGoal,
            text_pool: None,
            anchor_reward: true,
            anchor_reward_max_move: 0.36,
            anchor_achieved: true,
            anchor_achieved_max_move: 0.26,
            image: None,
        }
    }
}

impl LowLevelConfig {
    /// The environment as it was before one text per goal and the anchor
    /// conditions: a paraphrase per step, no anchor conditions.
    pub fn without_reference_conditions(self) -> LowLevelConfig {
        LowLevelConfig { paraphrase: Paraphrase::PerStep, anchor_reward: false, anchor_achieved: false, ..self }
    }
}

/// An observation: the order-invariant object state.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// `k` rows of `f` numbers, row-major (see [`FEATURES`])
    pub state: Vec<f32>,
    /// number of objects
    pub k: usize,
    /// numbers per object
    pub f: usize,
    /// the rendered image, when the environment observes one
    pub image: Option<Image>,
}

impl Observation {
    /// The object state of `scene`.
    pub fn of(scene: &Scene) -> Observation {
        let mut o = Observation { state: Vec::new(), k: 0, f: FEATURES, image: None };
        o.fill(scene);
        o
    }

    fn fill(&mut self, scene: &Scene) {
        self.k = scene.len();
        self.state.clear();
        self.state.resize(self.k * FEATURES, 0.0);
        for (row, obj) in self.state.chunks_exact_mut(FEATURES).zip(&scene.objects) {
            row[0] = obj.position.x as f32;
            row[1] = obj.position.y as f32;
            row[2 + Color::ALL.iter().position(|&c| c == obj.color).expect("a colour")] = 1.0;
            row[10 + Shape::ALL.iter().position(|&s| s == obj.shape).expect("a shape")] = 1.0;
        }
    }

    /// The flat position vector (x₀, y₀, x₁, y₁, …).
    pub fn flat(&self) -> Vec<f32> {
        self.state.chunks_exact(self.f).flat_map(|r| [r[0], r[1]]).collect()
    }
}

/// What a step or reset reports besides the observation.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Info {
    /// the goal meaning this transition was rewarded for (`None` for a fixed
    /// goal outside the instruction set)
    pub goal: Option<usize>,
    /// whether Ψ(s_{t+1}, g) = 1
    pub goal_achieved: bool,
    /// whether the goal counts as reached: Ψ(s_{t+1}, g) = 1 and, with
    /// `anchor_reward`, its anchor moved less than `anchor_reward_max_move`
    pub goal_reached: bool,
    /// the instruction (index into the set) the goal was read as, when a text is held
    pub text: Option<usize>,
    /// V_t: meanings that turned true in this step (with `anchor_achieved`,
    /// only those whose anchor moved less than `anchor_achieved_max_move`)
    pub achieved: Vec<usize>,
    /// objects that moved more than the threshold (unary statements)
    pub unary: Vec<usize>,
    /// the motion statements (meanings of the set given to
    /// [`LowLevelEnv::with_motion`]) that hold of this step's transition:
    /// which object moved, and in which direction; empty without one
    pub motion: Vec<usize>,
    /// planar displacement (m) of every object
    pub displacement: Vec<f64>,
    /// the push executed (`None` after a reset)
    pub push: Option<hal_physics::Push>,
    /// the object the action aimed at (object actions only)
    pub object: Option<usize>,
    /// goals achieved so far in this episode
    pub goals_reached: u32,
    /// steps taken in this episode
    pub t: u32,
}

/// One environment step, gym-shaped.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// observation after the action
    pub obs: Observation,
    /// reward of the transition
    pub reward: f32,
    /// always false: the task has no terminal state
    pub terminated: bool,
    /// true on the last step of the episode
    pub truncated: bool,
    /// relabeling information
    pub info: Info,
}

/// A goal: one of the set's meanings, or a program given by the user.
#[derive(Debug, Clone, PartialEq)]
enum Goal {
    /// a drawn meaning, with the instruction it is read as when a text is held
    Meaning { meaning: usize, text: Option<usize> },
    Fixed {
        meaning: Option<usize>,
        program: Program,
        text: String,
        instruction: Option<usize>,
        anchor: Option<Program>,
    },
}

/// Errors of the environments.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum EnvError {
    /// the world refused the action
    #[error(transparent)]
    #[diagnostic(transparent)]
    World(#[from] WorldError),
    /// the goal text does not parse
    #[error(transparent)]
    #[diagnostic(transparent)]
    Instruction(#[from] lang::InstructionError),
    /// a goal that is not a Boolean statement
    #[error("the goal `{0}` is a question whose answer is not yes/no; a goal must be a statement")]
    #[diagnostic(code(hal::env::goal_type))]
    NotAStatement(String),
    /// the scene has an object that breaks an assumption of the instruction set's families
    /// (boxed: the error carries the family file, and `EnvError` stays small)
    #[error(transparent)]
    #[diagnostic(transparent)]
    Assumption(Box<crate::family::AssumptionError>),
    /// the goal pool holds no meaning applicable to the scene
    #[error("no goal of the pool applies to this scene ({pool} meanings in the pool)")]
    #[diagnostic(code(hal::env::no_goal))]
    NoGoal {
        /// size of the pool
        pool: usize,
    },
    /// a bad environment configuration
    #[error("environment configuration: {0}")]
    #[diagnostic(code(hal::env::config))]
    Config(String),
    /// stepping after the episode ended
    #[error("the episode is over (step {0}); call reset")]
    #[diagnostic(code(hal::env::over))]
    EpisodeOver(u32),
}

impl From<crate::family::AssumptionError> for EnvError {
    fn from(e: crate::family::AssumptionError) -> EnvError {
        EnvError::Assumption(Box::new(e))
    }
}

/// The low-level instruction-following environment. See the module docs.
pub struct LowLevelEnv<B: Backend> {
    world: World<B>,
    sup: Supervisor,
    config: LowLevelConfig,
    rng: ChaCha8Rng,
    pool: Vec<usize>,
    /// per meaning, the instructions its held text is drawn from
    texts: Vec<Vec<usize>>,
    /// per meaning, the program of its anchor
    anchors: Vec<Option<Program>>,
    applicable: Vec<usize>,
    scratch: Vec<usize>,
    goal: Goal,
    steps_on_goal: u32,
    t: u32,
    reached: u32,
    obs: Observation,
    graph: RelationGraph,
    renderer: Option<Renderer>,
    /// the supervisor of the motion statements ([`Self::with_motion`])
    motion: Option<Supervisor>,
}

impl<B: Backend> LowLevelEnv<B> {
    /// An environment over `world`, supervised by `sup` (whose instruction set
    /// is the goal space), reset with seed 0.
    pub fn new(world: World<B>, sup: Supervisor, config: LowLevelConfig) -> LowLevelEnv<B> {
        let n = sup.instructions().meanings().len();
        let pool = match &config.goal_pool {
            Some(p) => p.iter().copied().filter(|&m| m < n).collect(),
            None => (0..n).collect(),
        };
        let set = sup.instructions();
        let mut texts = vec![Vec::new(); n];
        let mut all = vec![Vec::new(); n];
        let allowed: Option<std::collections::HashSet<usize>> =
            config.text_pool.as_ref().map(|p| p.iter().copied().collect());
        for (i, ins) in set.instructions().iter().enumerate() {
            all[ins.meaning].push(i);
            if allowed.as_ref().is_none_or(|a| a.contains(&i)) {
                texts[ins.meaning].push(i);
            }
        }
        for (t, a) in texts.iter_mut().zip(all) {
            if t.is_empty() {
                *t = a;
            }
        }
        let anchors = set.meanings().iter().map(|m| crate::family::anchor_program(&m.program)).collect();
        let graph = sup.graph(world.scene());
        let renderer = config.image.map(|c| {
            let camera = match c.view {
                View::Perspective => Camera::reference(),
                View::Top => Camera::top_down(),
            };
            let options =
                RenderOptions { supersampling: c.supersampling, sizes: world.config().sizes, ..Default::default() };
            Renderer::with_options(camera, c.size, c.size, options).expect("a valid image configuration")
        });
        let mut env = LowLevelEnv {
            world,
            sup,
            config,
            rng: ChaCha8Rng::seed_from_u64(0),
            pool,
            texts,
            anchors,
            applicable: Vec::new(),
            scratch: Vec::new(),
            goal: Goal::Meaning { meaning: 0, text: None },
            steps_on_goal: 0,
            t: 0,
            reached: 0,
            obs: Observation { state: Vec::new(), k: 0, f: FEATURES, image: None },
            graph,
            renderer,
            motion: None,
        };
        env.reset(0);
        env
    }

    /// Also says, at every step, which statements of `motion` hold of the
    /// transition (s_t, s_{t+1}) ([`Info::motion`]): statements of which
    /// object moved and where (`moved[R]`, e.g. the shipped
    /// `clevr_motion` family), over
    /// [`RelationGraph::transition`] with this environment's
    /// `movement_threshold`, the unary statements of relabeling.
    pub fn with_motion(mut self, motion: InstructionSet) -> LowLevelEnv<B> {
        self.motion = Some(Supervisor::new(motion, *self.sup.rule()));
        self
    }

    /// The motion statements' set, if any ([`Self::with_motion`]).
    pub fn motion(&self) -> Option<&InstructionSet> {
        self.motion.as_ref().map(Supervisor::instructions)
    }

    /// The world.
    pub fn world(&self) -> &World<B> {
        &self.world
    }

    /// The supervisor.
    pub fn supervisor(&self) -> &Supervisor {
        &self.sup
    }

    /// The configuration.
    pub fn config(&self) -> &LowLevelConfig {
        &self.config
    }

    /// Number of actions.
    pub fn num_actions(&self) -> usize {
        self.world.num_actions()
    }

    /// The current goal's meaning (`None` for a fixed goal outside the set).
    pub fn goal(&self) -> Option<usize> {
        match &self.goal {
            Goal::Meaning { meaning, .. } => Some(*meaning),
            Goal::Fixed { meaning, .. } => *meaning,
        }
    }

    /// The current goal's text: the text held for it (one text per goal), a
    /// fixed goal's own text, or else the canonical text of its meaning.
    pub fn goal_text(&self) -> &str {
        match &self.goal {
            Goal::Meaning { text: Some(i), .. } => &self.sup.instructions().instructions()[*i].text,
            Goal::Meaning { meaning, text: None } => self.sup.instructions().text_of(*meaning),
            Goal::Fixed { text, .. } => text,
        }
    }

    /// The instruction (index into the set) the current goal is read as:
    /// its held text under [`Paraphrase::PerGoal`], a fixed goal's text when
    /// it is one of the set's; `None` under [`Paraphrase::PerStep`].
    pub fn goal_instruction(&self) -> Option<usize> {
        match &self.goal {
            Goal::Meaning { text, .. } => *text,
            Goal::Fixed { instruction, .. } => *instruction,
        }
    }

    /// The current goal's program.
    pub fn goal_program(&self) -> &Program {
        match &self.goal {
            Goal::Meaning { meaning, .. } => &self.sup.instructions().meanings()[*meaning].program,
            Goal::Fixed { program, .. } => program,
        }
    }

    /// The program of the current goal's anchor (see the module docs).
    fn goal_anchor(&self) -> Option<&Program> {
        match &self.goal {
            Goal::Meaning { meaning, .. } | Goal::Fixed { meaning: Some(meaning), .. } => {
                self.anchors[*meaning].as_ref()
            }
            Goal::Fixed { anchor, .. } => anchor.as_ref(),
        }
    }

    /// The current observation.
    pub fn observation(&self) -> &Observation {
        &self.obs
    }

    /// The current relation graph.
    pub fn graph(&self) -> &RelationGraph {
        &self.graph
    }

    /// Meanings applicable to the current scene within the goal pool.
    pub fn applicable_goals(&self) -> &[usize] {
        &self.applicable
    }

    /// A new episode: the world is reset with `seed`, and goals are drawn from
    /// a generator derived from the same seed.
    pub fn reset(&mut self, seed: u64) -> (Observation, Info) {
        self.rng = ChaCha8Rng::seed_from_u64(seed ^ 0x9E37_79B9_7F4A_7C15);
        // resetting a configured world cannot fail: the reset rule produces valid scenes
        self.world.reset(seed).expect("a valid world resets");
        self.start()
    }

    /// A new episode on a given scene (e.g. read from JSON); goals drawn with `seed`.
    /// A scene that breaks an assumption of the instruction set's families
    /// is refused ([`Supervisor::check_scene`]).
    pub fn reset_to(&mut self, scene: &Scene, seed: u64) -> Result<(Observation, Info), EnvError> {
        self.sup.check_scene(scene)?;
        self.rng = ChaCha8Rng::seed_from_u64(seed ^ 0x9E37_79B9_7F4A_7C15);
        self.world.set_scene(scene)?;
        Ok(self.start())
    }

    fn start(&mut self) -> (Observation, Info) {
        self.graph = self.sup.graph(self.world.scene());
        self.sup.reset(&self.graph);
        let meanings = self.sup.instructions().meanings();
        self.applicable.clear();
        self.applicable.extend(self.pool.iter().copied().filter(|&m| meanings[m].applies_in(&self.graph)));
        self.t = 0;
        self.reached = 0;
        self.draw_goal();
        self.observe();
        let info = Info {
            goal: self.goal(),
            text: self.goal_instruction(),
            displacement: vec![0.0; self.world.scene().len()],
            ..Info::default()
        };
        (self.obs.clone(), info)
    }

    /// Draws a goal among the applicable meanings not satisfied now (any
    /// applicable one when all are satisfied; meaning 0 when none applies).
    fn draw_goal(&mut self) {
        self.steps_on_goal = 0;
        let truth = self.sup.truth();
        self.scratch.clear();
        self.scratch.extend(self.applicable.iter().copied().filter(|&m| !truth.contains(m)));
        let from = if self.scratch.is_empty() { &self.applicable } else { &self.scratch };
        let m = if from.is_empty() {
            self.pool.first().copied().unwrap_or(0)
        } else {
            from[self.rng.random_range(0..from.len())]
        };
        let text = match self.config.paraphrase {
            Paraphrase::PerStep => None,
            Paraphrase::PerGoal => {
                let t = &self.texts[m];
                Some(if t.len() > 1 { t[self.rng.random_range(0..t.len())] } else { t[0] })
            }
        };
        self.goal = Goal::Meaning { meaning: m, text };
    }

    fn observe(&mut self) {
        self.obs.fill(self.world.scene());
        if let Some(r) = &mut self.renderer {
            let image = self.obs.image.get_or_insert_with(|| Image::new(r.width(), r.height()));
            r.render_into(&self.world.scene().objects, None, image).expect("the renderer's own image size");
        }
    }

    /// Fixes the goal to `m` (a meaning index) until the next reset.
    pub fn set_goal(&mut self, m: usize) {
        let set = self.sup.instructions();
        let program = set.meanings()[m].program.clone();
        let text = set.text_of(m).to_string();
        let instruction = set.find(&text);
        self.goal = Goal::Fixed { meaning: Some(m), program, text, instruction, anchor: None };
        self.steps_on_goal = 0;
    }

    /// Fixes the goal from text until the next reset. The text may be any
    /// statement the grammar accepts; when it means one of the set's meanings
    /// that meaning is reported in [`Info::goal`].
    pub fn set_goal_text(&mut self, text: &str) -> Result<(), EnvError> {
        let set = self.sup.instructions();
        let instruction = set.find(text);
        let meaning = instruction.map(|i| set.instructions()[i].meaning);
        let program = match meaning {
            Some(m) => set.meanings()[m].program.clone(),
            None => lang::parse(text)?,
        };
        if program.output_type() != crate::program::Type::Bool {
            return Err(EnvError::NotAStatement(text.to_string()));
        }
        let meaning = meaning.or_else(|| set.find_meaning(&program));
        let anchor = crate::family::anchor_program(&program);
        self.goal = Goal::Fixed { meaning, program, text: text.to_string(), instruction, anchor };
        self.steps_on_goal = 0;
        Ok(())
    }

    fn goal_holds(&self, truth: &MeaningSet) -> bool {
        match &self.goal {
            Goal::Meaning { meaning: m, .. } | Goal::Fixed { meaning: Some(m), .. } => truth.contains(*m),
            Goal::Fixed { program, .. } => program.holds(&self.graph),
        }
    }

    /// The action `oracle` chooses for the current goal (`None` when the goal
    /// is not a conjunction of relation goals). The state is left unchanged.
    pub fn oracle_action(&mut self, oracle: &oracle::Oracle) -> Option<usize> {
        let program = self.goal_program().clone();
        oracle.choose(&mut self.world, &program)
    }

    /// Takes action `action`.
    pub fn step(&mut self, action: usize) -> Result<Step, EnvError> {
        if self.t >= self.config.max_steps {
            return Err(EnvError::EpisodeOver(self.t));
        }
        let before = self.goal_holds(self.sup.truth());
        let text = self.goal_instruction();
        let scene_before = self.motion.is_some().then(|| self.world.scene().clone());
        let PushOutcome { displacement, push, object } = self.world.step(action)?;
        let motion: Vec<usize> = match (&mut self.motion, &scene_before) {
            (Some(m), Some(before)) => {
                let tg =
                    RelationGraph::transition(before, self.world.scene(), m.rule(), self.config.movement_threshold);
                m.evaluate(&tg).iter().collect()
            }
            _ => Vec::new(),
        };
        let graph = self.sup.graph(self.world.scene());
        let prev = std::mem::replace(&mut self.graph, graph);
        // whether `anchor` (found on s_t) moved less than `max` in this step
        let still = |anchor: Option<&Program>, max: f64| match anchor.map(|a| a.eval(&prev)) {
            Some(Ok(crate::program::Value::Object(i))) => displacement.get(i).is_none_or(|&d| d < max),
            _ => true,
        };
        let mut achieved: Vec<usize> = self.sup.step(&self.graph).iter().collect();
        if self.config.anchor_achieved {
            let max = self.config.anchor_achieved_max_move;
            achieved.retain(|&m| still(self.anchors[m].as_ref(), max));
        }
        let now = self.goal_holds(self.sup.truth());
        let reached =
            now && (!self.config.anchor_reward || still(self.goal_anchor(), self.config.anchor_reward_max_move));
        let mut reward = match self.config.reward {
            RewardKind::Psi => reached as u8 as f32,
            RewardKind::Xor => (reached && !before) as u8 as f32,
        };
        let unary: Vec<usize> =
            (0..displacement.len()).filter(|&i| displacement[i] > self.config.movement_threshold).collect();
        if !unary.is_empty() {
            reward += self.config.movement_bonus;
        }
        self.t += 1;
        self.steps_on_goal += 1;
        if reached {
            self.reached += 1;
        }
        let info = Info {
            goal: self.goal(),
            goal_achieved: now,
            goal_reached: reached,
            text,
            achieved,
            unary,
            motion,
            displacement,
            push: Some(push),
            object,
            goals_reached: self.reached,
            t: self.t,
        };
        if matches!(self.goal, Goal::Meaning { .. }) && (reached || self.steps_on_goal >= self.config.steps_per_goal) {
            self.draw_goal();
        }
        self.observe();
        Ok(Step { obs: self.obs.clone(), reward, terminated: false, truncated: self.t >= self.config.max_steps, info })
    }
}
