//! Episodes in the Crafting world: a task (or none, for training modules),
//! a seeded scene, [`EPISODE_STEPS`] steps.
//!
//! - **Reset**: the scene is drawn from a ChaCha8 stream seeded by the
//!   episode's seed ([`CraftState::sample`]), with the task's treasure
//!   ([`Treasure::for_goal`]) or, with no task, both treasures, so that every
//!   module can be learnt in one scene.
//! - **Task reward**: 1 at the step the task's item is first held, and the
//!   episode ends there (`terminated`); otherwise 0, and the episode is cut
//!   (`truncated`) after `max_steps`.
//! - **Modules**: every step reports which of the eight modules it completed
//!   ([`Module::completed_by`]): the binary rewards HAL's modules learn from.
//!
//! ```
//! use hal::crafting::env::CraftEnv;
//! use hal::crafting::{Action, CraftTask};
//! let mut env = CraftEnv::new(CraftTask::named("plank"), 100);
//! let obs = env.reset(3).to_vec();
//! assert_eq!(obs.len(), hal::crafting::OBS_WIDTH);
//! let step = env.step(Action::Use);
//! assert_eq!(step.reward, 0.0);
//! ```

use super::{Action, CraftState, CraftTask, Module, StepOutcome, Treasure};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Steps in an episode (the reference's limit).
pub const EPISODE_STEPS: u32 = 100;

/// One step of a [`CraftEnv`].
#[derive(Debug, Clone, PartialEq)]
pub struct CraftStep {
    /// what the action did
    pub outcome: StepOutcome,
    /// the modules the step completed, in [`Module::ALL`] order
    pub modules: Vec<Module>,
    /// the task's reward
    pub reward: f32,
    /// the task's item is held: the episode ends here
    pub terminated: bool,
    /// the step limit was reached
    pub truncated: bool,
}

/// A Crafting-world episode (module docs).
#[derive(Debug, Clone)]
pub struct CraftEnv {
    task: Option<&'static CraftTask>,
    max_steps: u32,
    state: CraftState,
    steps: u32,
    done: bool,
    obs: Vec<f32>,
}

impl CraftEnv {
    /// An environment for `task` (`None`: no task, every module's scene).
    pub fn new(task: Option<&'static CraftTask>, max_steps: u32) -> CraftEnv {
        let state = CraftState::empty((1, 1));
        let obs = state.observation();
        CraftEnv { task, max_steps: max_steps.max(1), state, steps: 0, done: false, obs }
    }
    /// The treasure this environment's scenes hold.
    pub fn treasure(&self) -> Treasure {
        self.task.map_or(Treasure::Both, |t| Treasure::for_goal(t.goal))
    }
    /// A new episode; returns the observation.
    pub fn reset(&mut self, seed: u64) -> &[f32] {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.state = CraftState::sample(self.treasure(), &mut rng);
        self.steps = 0;
        self.done = false;
        self.state.observe(&mut self.obs);
        &self.obs
    }
    /// Takes an action. A step after the episode ended starts nothing new:
    /// it acts on the final state and reports the end again.
    pub fn step(&mut self, action: Action) -> CraftStep {
        let outcome = self.state.step(action);
        self.steps += 1;
        self.state.observe(&mut self.obs);
        let modules = Module::ALL.into_iter().filter(|m| m.completed_by(&outcome)).collect();
        let reached = self.task.is_some_and(|t| self.state.held(t.goal) > 0);
        let reward = if reached && !self.done { 1.0 } else { 0.0 };
        let terminated = reached;
        let truncated = !terminated && self.steps >= self.max_steps;
        self.done |= terminated || truncated;
        CraftStep { outcome, modules, reward, terminated, truncated }
    }
    /// The state now.
    pub fn state(&self) -> &CraftState {
        &self.state
    }
    /// The state, to edit (a hand-made scene; the observation follows at the next step).
    pub fn state_mut(&mut self) -> &mut CraftState {
        &mut self.state
    }
    /// The observation now.
    pub fn observation(&self) -> &[f32] {
        &self.obs
    }
    /// The task.
    pub fn task(&self) -> Option<&'static CraftTask> {
        self.task
    }
    /// Steps taken in this episode.
    pub fn steps(&self) -> u32 {
        self.steps
    }
    /// The step limit.
    pub fn max_steps(&self) -> u32 {
        self.max_steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episodes_are_seeded_and_end_on_time() {
        let mut a = CraftEnv::new(None, 7);
        let mut b = CraftEnv::new(None, 7);
        assert_eq!(a.reset(5), b.reset(5));
        assert_eq!(a.treasure(), Treasure::Both);
        for t in 0..7 {
            let s = a.step(Action::ALL[t % 5]);
            assert_eq!(s, b.step(Action::ALL[t % 5]));
            assert_eq!(s.truncated, t == 6);
            assert!(!s.terminated);
        }
        let c = CraftEnv::new(None, 7).reset(6).to_vec();
        assert_ne!(a.reset(5).to_vec(), c);
    }

    #[test]
    fn the_task_rewards_once_when_its_item_is_held() {
        let mut env = CraftEnv::new(CraftTask::named("stick"), 100);
        env.reset(1);
        // a hand-made scene: wood held, workshop 1 faced
        let mut s = CraftState::empty((4, 4));
        s.step(Action::Up);
        s.set(4, 6, Some(super::super::Kind::Workshop1));
        s.give(super::super::Kind::Wood, 1);
        env.state = s;
        let step = env.step(Action::Use);
        assert_eq!((step.reward, step.terminated), (1.0, true));
        assert_eq!(step.modules, vec![Module::Make(1)]);
        assert_eq!(env.step(Action::Use).reward, 0.0, "the reward comes once");
    }
}
