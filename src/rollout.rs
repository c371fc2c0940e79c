//! Rollouts of a fixed policy in the low-level environment: what
//! `hal rollout` runs and records.
//!
//! A rollout is a sequence of seeded episodes (episode `e` is reset with
//! seed `seed + e`); the policy's own randomness comes from a `ChaCha8Rng`
//! seeded with `seed`, so one seed gives one rollout, bit for bit, on one
//! backend. Each event is handed to an observer (a recorder, a printer).

use crate::env::oracle::Oracle;
use crate::env::{EnvError, LowLevelEnv, Observation, Step};
use crate::scene::Scene;
use crate::viz::{ImageView, Logger, PushView, ShapeSizes, StepRecord, TableView, VizError};
use hal_physics::Backend;
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt;
use std::str::FromStr;

/// A scripted policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Policy {
    /// uniform random actions
    Random,
    /// the scripted oracle ([`Oracle`]), random when it does not understand the goal
    #[default]
    Oracle,
}

impl fmt::Display for Policy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Policy::Random => "random",
            Policy::Oracle => "oracle",
        })
    }
}

impl FromStr for Policy {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "random" => Ok(Policy::Random),
            "oracle" => Ok(Policy::Oracle),
            _ => Err(format!("unknown policy `{s}` (expected `random` or `oracle`)")),
        }
    }
}

/// One thing that happened in a rollout.
#[derive(Debug)]
pub enum Event<'a> {
    /// an episode began
    EpisodeStart {
        /// episode number, from 0
        episode: u64,
        /// the reset's seed
        seed: u64,
        /// the first observation
        obs: &'a Observation,
        /// the scene after the reset
        scene: &'a Scene,
        /// the first goal's text
        goal: &'a str,
    },
    /// a step was taken
    Step {
        /// episode number
        episode: u64,
        /// the action taken
        action: usize,
        /// what the environment returned
        step: &'a Step,
        /// the scene after the step
        scene: &'a Scene,
        /// the text of the goal this step was rewarded for
        goal: &'a str,
        /// the canonical texts of the achieved set V_t
        achieved: Vec<&'a str>,
    },
}

/// The result of one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSummary {
    /// episode number
    pub episode: u64,
    /// the reset's seed
    pub seed: u64,
    /// goals achieved in the episode
    pub goals: u32,
    /// sum of rewards
    pub reward: f64,
    /// steps taken
    pub steps: u32,
}

/// Runs `episodes` episodes of `policy`, handing every event to `observe`;
/// with `goal`, every episode pursues that statement instead of sampled goals.
pub fn run<B: Backend, E>(
    env: &mut LowLevelEnv<B>,
    policy: Policy,
    episodes: u64,
    seed: u64,
    goal: Option<&str>,
    observe: impl FnMut(&Event<'_>) -> Result<(), E>,
) -> Result<Vec<EpisodeSummary>, E>
where
    E: From<EnvError>,
{
    let oracle = Oracle::new(*env.supervisor().rule());
    run_with(
        env,
        |env, _| match policy {
            Policy::Oracle => env.oracle_action(&oracle),
            Policy::Random => None,
        },
        episodes,
        seed,
        goal,
        observe,
    )
}

/// [`run`] with any policy: `act` sees the environment before each step and
/// returns an action, or `None` for a uniform random one drawn from the
/// rollout's generator (the second argument, seeded with `seed`).
pub fn run_with<B: Backend, E>(
    env: &mut LowLevelEnv<B>,
    mut act: impl FnMut(&mut LowLevelEnv<B>, &mut ChaCha8Rng) -> Option<usize>,
    episodes: u64,
    seed: u64,
    goal: Option<&str>,
    mut observe: impl FnMut(&Event<'_>) -> Result<(), E>,
) -> Result<Vec<EpisodeSummary>, E>
where
    E: From<EnvError>,
{
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for episode in 0..episodes {
        let s = seed.wrapping_add(episode);
        let (obs, _) = env.reset(s);
        // the world's objects must be what the instruction set's families assume
        env.supervisor().check_scene(env.world().scene()).map_err(EnvError::from)?;
        if let Some(g) = goal {
            env.set_goal_text(g)?;
        }
        observe(&Event::EpisodeStart {
            episode,
            seed: s,
            obs: &obs,
            scene: env.world().scene(),
            goal: env.goal_text(),
        })?;
        let mut summary = EpisodeSummary { episode, seed: s, goals: 0, reward: 0.0, steps: 0 };
        loop {
            let action = act(env, &mut rng).unwrap_or_else(|| rng.random_range(0..env.num_actions()));
            let goal = env.goal_text().to_string();
            let step = env.step(action)?;
            summary.steps += 1;
            summary.reward += f64::from(step.reward);
            summary.goals = step.info.goals_reached;
            let set = env.supervisor().instructions();
            let achieved = step.info.achieved.iter().map(|&m| set.text_of(m)).collect();
            observe(&Event::Step { episode, action, step: &step, scene: env.world().scene(), goal: &goal, achieved })?;
            if step.truncated || step.terminated {
                break;
            }
        }
        out.push(summary);
    }
    Ok(out)
}

/// Turns rollout [`Event`]s into [`Logger`] calls: an episode per reset, a
/// step record per step (scene, push, instruction, reward, V_t, image), and
/// `charts/goals_per_episode` at the end of each episode. Steps are numbered
/// globally, `episode × steps_per_episode + t − 1`.
pub struct Recorder<'l> {
    log: &'l mut dyn Logger,
    table: TableView,
    sizes: ShapeSizes,
    steps_per_episode: u64,
}

impl<'l> Recorder<'l> {
    /// A recorder for rollouts of `env` into `log`.
    pub fn new<B: Backend>(env: &LowLevelEnv<B>, log: &'l mut dyn Logger) -> Recorder<'l> {
        let c = env.world().config();
        Recorder {
            log,
            table: TableView { x: (c.table.x_min, c.table.x_max), y: (c.table.y_min, c.table.y_max) },
            sizes: c.sizes,
            steps_per_episode: u64::from(env.config().max_steps),
        }
    }

    /// Logs one event.
    pub fn observe(&mut self, e: &Event<'_>) -> Result<(), VizError> {
        match e {
            Event::EpisodeStart { episode, .. } => self.log.begin_episode(*episode, &self.table),
            Event::Step { episode, step, scene, goal, achieved, .. } => {
                let global = episode * self.steps_per_episode + u64::from(step.info.t) - 1;
                let image =
                    step.obs.image.as_ref().map(|i| ImageView { width: i.width(), height: i.height(), rgb: i.data() });
                let push = step.info.push.map(|p| PushView {
                    start: Point3::new(p.start.x, p.start.y, self.sizes.sphere_radius),
                    direction: p.direction,
                    object: step.info.object,
                });
                self.log.log_step(&StepRecord {
                    episode: *episode,
                    step: global,
                    scene,
                    sizes: self.sizes,
                    push,
                    instruction: goal,
                    reward: f64::from(step.reward),
                    achieved,
                    image,
                })?;
                if step.truncated || step.terminated {
                    self.log.log_scalar("charts/goals_per_episode", global, f64::from(step.info.goals_reached))?;
                }
                Ok(())
            }
        }
    }

    /// Flushes the logger.
    pub fn flush(&mut self) -> Result<(), VizError> {
        self.log.flush()
    }
}

/// Mean and (population) standard deviation of the goals per episode.
pub fn goals_mean_std(summaries: &[EpisodeSummary]) -> (f64, f64) {
    let n = summaries.len().max(1) as f64;
    let mean = summaries.iter().map(|s| f64::from(s.goals)).sum::<f64>() / n;
    let var = summaries.iter().map(|s| (f64::from(s.goals) - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// An error of a recorded task rollout.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum TaskRolloutError {
    /// the environment failed
    #[error(transparent)]
    #[diagnostic(transparent)]
    Env(#[from] EnvError),
    /// the logger failed
    #[error(transparent)]
    #[diagnostic(transparent)]
    Viz(#[from] VizError),
}

/// How one recorded task episode went.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskEpisode {
    /// every constraint held at some step
    pub success: bool,
    /// sum of the task's rewards
    pub ret: f64,
    /// agent steps (high-level steps, or pushes for the flat agent)
    pub steps: u32,
    /// low-level steps
    pub low_steps: u32,
}

/// Logs the end of a task step (its constraints and reward) and counts it in
/// `out`; returns whether the episode is over.
fn end_task_step(
    task: &crate::task::Task,
    step: &crate::env::high::TaskStep,
    high_step: u64,
    t: u32,
    action: &str,
    log: &mut dyn crate::viz::TaskLogger,
    out: &mut TaskEpisode,
) -> Result<bool, VizError> {
    let constraints: Vec<(String, bool)> =
        task.constraints.iter().zip(step.check.constraints()).map(|(c, h)| (c.text.clone(), h)).collect();
    log.log_task_step(&crate::viz::TaskRecord {
        high_step,
        t,
        action,
        constraints: &constraints,
        reward: step.reward,
        success: step.success,
    })?;
    out.ret += f64::from(step.reward);
    out.steps += 1;
    out.low_steps += step.low_steps;
    out.success |= step.success;
    Ok(step.terminated || step.truncated)
}

fn push_view(p: &hal_physics::Push, object: Option<usize>, sizes: &ShapeSizes) -> PushView {
    PushView { start: Point3::new(p.start.x, p.start.y, sizes.sphere_radius), direction: p.direction, object }
}

/// Runs and records one episode of the high-level environment: for every
/// high-level step the instruction `choose(state, mask)` picks, the T′ low-level
/// steps under it (scene, push, the instruction as the low level's goal,
/// V_t), and the constraints after it. High-level steps are numbered from
/// `high_step0` on the `high_step` timeline; low-level steps from
/// `episode × max_steps × T′` on the `step` timeline.
pub fn record_high_episode<B: Backend, P: crate::env::high::LowPolicy<B>>(
    env: &mut crate::env::high::HighLevelEnv<B, P>,
    episode: u64,
    seed: u64,
    high_step0: u64,
    mut choose: impl FnMut(&[f32], Option<&[bool]>) -> usize,
    log: &mut dyn crate::viz::TaskLogger,
) -> Result<TaskEpisode, TaskRolloutError> {
    use crate::env::high::TaskEnv;
    record_high_episode_with(
        env,
        episode,
        seed,
        high_step0,
        |env, state| {
            let a = choose(state, env.action_mask());
            HighChoice { instruction: Some(a), label: env.instruction_text(a).to_string() }
        },
        log,
    )
}

/// What a high level does at one step of a recorded episode.
#[derive(Debug, Clone, PartialEq)]
pub struct HighChoice {
    /// the high-level action (an index into I), or `None`: the low level
    /// receives no instruction this step ([`crate::env::high::HighLevelEnv::pass`])
    pub instruction: Option<usize>,
    /// what the recording shows for the step (the instruction; a generated
    /// sentence with its program and latent)
    pub label: String,
}

/// [`record_high_episode`] for a high level that may name no instruction:
/// `choose(env, state)` returns the step's action and its label.
pub fn record_high_episode_with<B: Backend, P: crate::env::high::LowPolicy<B>>(
    env: &mut crate::env::high::HighLevelEnv<B, P>,
    episode: u64,
    seed: u64,
    high_step0: u64,
    mut choose: impl FnMut(&crate::env::high::HighLevelEnv<B, P>, &[f32]) -> HighChoice,
    log: &mut dyn crate::viz::TaskLogger,
) -> Result<TaskEpisode, TaskRolloutError> {
    use crate::env::high::{PushTaskEnv, TaskEnv};
    let c = env.low().world().config();
    let (table, sizes) = (TableView { x: (c.table.x_min, c.table.x_max), y: (c.table.y_min, c.table.y_max) }, c.sizes);
    let per_episode = u64::from(env.config().max_steps) * u64::from(env.config().steps_per_instruction);
    log.begin_episode(episode, &table)?;
    let mut state = env.reset(seed)?;
    let mut out = TaskEpisode { success: false, ret: 0.0, steps: 0, low_steps: 0 };
    loop {
        let choice = choose(env, &state);
        let t = env.t();
        log.begin_task_step(high_step0 + u64::from(t), t, &choice.label)?;
        let step = match choice.instruction {
            Some(a) => {
                // the low level reads the instruction's text
                let text = env.instruction_text(a).to_string();
                let mut logged: Result<(), VizError> = Ok(());
                let step = env.step_with(a, |low, s| {
                    let achieved: Vec<&str> =
                        s.info.achieved.iter().map(|&m| low.supervisor().instructions().text_of(m)).collect();
                    let r = log.log_step(&StepRecord {
                        episode,
                        step: episode * per_episode + u64::from(s.info.t) - 1,
                        scene: low.world().scene(),
                        sizes,
                        push: s.info.push.as_ref().map(|p| push_view(p, s.info.object, &sizes)),
                        instruction: &text,
                        reward: f64::from(s.reward),
                        achieved: &achieved,
                        image: None,
                    });
                    if let Err(e) = r {
                        logged = Err(e);
                    }
                    Ok(())
                })?;
                logged?;
                step
            }
            None => env.pass()?,
        };
        if end_task_step(env.task(), &step, high_step0 + u64::from(t), t, &choice.label, log, &mut out)? {
            return Ok(out);
        }
        state = step.state;
    }
}

/// Runs and records one episode of the flat environment: every push is a
/// step of both timelines.
pub fn record_flat_episode<B: Backend>(
    env: &mut crate::env::high::FlatEnv<B>,
    episode: u64,
    seed: u64,
    high_step0: u64,
    mut choose: impl FnMut(&[f32], Option<&[bool]>) -> usize,
    log: &mut dyn crate::viz::TaskLogger,
) -> Result<TaskEpisode, TaskRolloutError> {
    use crate::env::high::{PushTaskEnv, TaskEnv};
    let c = env.world().config();
    let (table, sizes) = (TableView { x: (c.table.x_min, c.table.x_max), y: (c.table.y_min, c.table.y_max) }, c.sizes);
    log.begin_episode(episode, &table)?;
    let mut state = env.reset(seed)?;
    let mut out = TaskEpisode { success: false, ret: 0.0, steps: 0, low_steps: 0 };
    loop {
        let a = choose(&state, env.action_mask());
        let t = env.t();
        let d = hal_physics::Direction::ALL[a % 8];
        let text = format!("push object {} {d:?}", a / 8);
        log.begin_task_step(high_step0 + u64::from(t), t, &text)?;
        let step = env.step(a)?;
        log.log_step(&StepRecord {
            episode,
            step: high_step0 + u64::from(t),
            scene: env.scene(),
            sizes,
            push: step.pushes.first().map(|p| push_view(p, Some(a / 8), &sizes)),
            instruction: &text,
            reward: f64::from(step.reward),
            achieved: &[],
            image: None,
        })?;
        if end_task_step(env.task(), &step, high_step0 + u64::from(t), t, &text, log, &mut out)? {
            return Ok(out);
        }
        state = step.state;
    }
}
