//! One off-policy loop for the task learners: the high-level double DQN
//! that acts in language (paper §4.3, Algorithm 2, App. C) and the flat
//! double-DQN baseline on pushes (App. H.4), both over a
//! [`TaskEnv`](crate::env::high::TaskEnv).
//!
//! - **Q-function**: a [`QFunction`] maps a batch of states to Q(s, ·); the
//!   shipped one is an [`Mlp`] (the flat baseline's 2 × 512 of App. H.4; the
//!   high level uses the same shape over the same state observation).
//! - **Double DQN** ([`DqnLearner`]): the target r + γ·(1 − terminated)·
//!   Q_target(s′, argmax Q_online(s′, ·)) of [`super::ddqn::double_dqn_target`],
//!   clipped to [r_min/(1 − γ), r_max/(1 − γ)] of the task's rewards (−100 to
//!   0 for −10 per step at γ 0.9); Huber loss, Adam ([`super::adam`]),
//!   gradient-norm clipping, and a target network copied (or Polyak-averaged)
//!   every `target_every` updates. A high-level transition is one step: γ,
//!   not γ^T′ (App. C).
//! - **Schedule** (step-based, as App. C gives it): ε linear from 1 to 0.05
//!   over the first 15 % of the steps, learning after 100 episodes, one
//!   update per `train_every` steps, uniform replay of 1e5 (or prioritized,
//!   [`super::per`]).
//!
//! Why a second loop beside [`super::train`]: the low level's loop is built
//! around goal-conditioned networks (paraphrase draws, cached target goal
//! embeddings) and hindsight relabeling by cycles of 50 episodes; the task
//! learners have neither goals nor relabeling and count their budget in
//! steps, as the paper's App. C does. They share the replay buffer, the
//! double-DQN target, Adam and the checkpoint layout.
//!
//! - **Action masks**: where the environment offers only some actions
//!   ([`TaskEnv::action_mask`], the high level's open instructions), ε-greedy
//!   picks among them, and the double-DQN target's argmax at s′ ranges over
//!   the actions s′ offered: each transition keeps its next state's mask, as
//!   bits, beside the replay buffer (and in the checkpoint).
//!
//! Every episode draws its random numbers from its own ChaCha8 stream (seed,
//! episode), checkpoints are taken at episode boundaries and hold Adam's
//! moments, so a resumed run continues bit for bit.

use super::adam::Adam;
use super::ddqn::double_dqn_target;
use super::device::{upload_batch, DeviceBatch};
use super::encoder::BUILD_DEVICE;
use super::per::{PerConfig, Priorities};
use super::replay::{Batch, Label, ReplayBuffer};
use super::train::{cycle_rng, TrainError};
use crate::env::high::{progress_of, TaskEnv, TaskStep};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::nn::{self, Module};
use tch::{Device, Kind, Tensor};

/// Q(s, ·) for a batch of states, without goals.
pub trait QFunction {
    /// Q-values `[B, A]` of states `[B, width]`.
    fn forward(&self, states: &Tensor) -> Tensor;
    /// Q(s, a) `[B]` of states `[B, width]` and actions `[B, 1]` (int64):
    /// the Q-values the loss needs. By default a gather from [`Self::forward`];
    /// a network whose actions cost a pass each computes only these.
    fn forward_at(&self, states: &Tensor, actions: &Tensor) -> Tensor {
        self.forward(states).gather(1, actions, false).squeeze_dim(1)
    }
    /// Q(s_rows[p], actions[p]) `[P]` for pairs of state rows and actions
    /// (`[P]` int64 each). By default read off [`Self::forward`].
    fn forward_pairs(&self, states: &Tensor, rows: &Tensor, actions: &Tensor) -> Tensor {
        self.forward(states).index(&[Some(rows), Some(actions)])
    }
    /// Whether the learner should ask for the (state, action) pairs it needs
    /// ([`Self::forward_pairs`]) rather than every Q-value: true for a
    /// network whose cost grows with the actions it evaluates.
    fn by_pairs(&self) -> bool {
        false
    }
    /// Moves tensors the network holds outside its var store to `device`
    /// (none by default: [`nn::VarStore::set_device`] moves the weights).
    fn to_device(&mut self, _device: Device) {}
}

/// A multi-layer perceptron with ReLU between layers.
#[derive(Debug)]
pub struct Mlp {
    layers: Vec<nn::Linear>,
}

impl Mlp {
    /// `input` → hidden widths → `outputs`.
    pub fn new(p: &nn::Path, input: i64, hidden: &[i64], outputs: i64) -> Mlp {
        let mut d = input;
        let mut layers = Vec::new();
        for (i, &h) in hidden.iter().chain(std::iter::once(&outputs)).enumerate() {
            layers.push(nn::linear(p / format!("l{i}"), d, h, Default::default()));
            d = h;
        }
        Mlp { layers }
    }
}

impl QFunction for Mlp {
    fn forward(&self, states: &Tensor) -> Tensor {
        let n = self.layers.len();
        let mut x = states.shallow_clone();
        for (i, l) in self.layers.iter().enumerate() {
            x = l.forward(&x);
            if i + 1 < n {
                x = x.relu();
            }
        }
        x
    }
}

/// Double-DQN hyper-parameters of the task learners (the `[dqn]` table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskDqnConfig {
    /// Discount factor γ per step (paper: 0.9). Unitless, in [0, 1).
    pub gamma: f64,
    /// Minibatch size (paper: 256). Transitions.
    pub batch_size: usize,
    /// Adam learning rate (paper: 1e-4). Per update.
    pub lr: f64,
    /// Step changes of the learning rate: `[[step, lr], …]`, each from that
    /// agent step on (high-level steps for the high level), steps increasing
    /// (empty: `lr` throughout). Steps, per update.
    pub lr_schedule: Vec<(u64, f64)>,
    /// Huber loss threshold δ. Q units.
    pub huber_delta: f64,
    /// Updates between target-network updates (OpenAI baselines' deepq: 500). Updates.
    pub target_every: u64,
    /// τ of a target update, target ← τ·target + (1 − τ)·online (0: a copy). Unitless.
    pub polyak: f64,
    /// ε at the first step (paper: 1). Probability.
    pub eps_start: f64,
    /// ε after the decay (paper: 0.05). Probability.
    pub eps_end: f64,
    /// Share of the total steps over which ε falls linearly (paper: 0.15, 3e5 of 2e6). Unitless.
    pub eps_fraction: f64,
    /// Clip the global gradient norm to this (0: off; baselines: 10). Gradient units.
    pub grad_clip_norm: f64,
    /// Hidden layer widths of the MLP (App. H.4: 512, 512); of the scene code
    /// with `net = "grounded"`. Units.
    pub hidden: Vec<i64>,
    /// The Q-network: `mlp` (the paper's: state → one Q per action) or
    /// `grounded` (HAL only: [`super::grounded`]).
    pub net: QNet,
    /// Widths of the grounded network's pair layers (`net = "grounded"`). Units.
    pub pair_hidden: Vec<i64>,
    /// What the grounded network's φ(s, g) holds (`net = "grounded"`):
    /// `positions` (where the instruction's objects are) or `attributes`
    /// (and what they are). See [`super::grounded::Grounding`].
    pub grounding: super::grounded::Grounding,
    /// Where the Q-values start: `zero` (the network's own output at
    /// initialisation, near 0) or `floor` (a constant offset of the target
    /// clip's lower end, r_min/(1 − γ), added to every output). See
    /// [`QStart`].
    pub q_start: QStart,
    /// Steps of reward in each stored transition: 1 (the paper's one-step
    /// target) or n, the target r_t + γ r_{t+1} + … + γⁿ⁻¹ r_{t+n−1} +
    /// γⁿ Q(s_{t+n}, ·). See [`TaskTrainer`]. Steps.
    pub n_step: usize,
    /// Potential-based shaping (Ng, Harada & Russell 1999) of the rewards the
    /// learner stores, c: r + c·(γ·Φ(s′) − Φ(s)), Φ the share of the task's
    /// constraint parts that hold ([`TaskEnv::progress`]), 0 after a success
    /// that ends the episode. 0 (the paper's): off. The optimal policies stay
    /// the task's; the metrics and evaluations count the task's own reward.
    /// Reward units.
    pub shaping: f64,
}

/// Where a task learner's Q-values start.
///
/// A task's reward is −10 at every step until it is solved, so the value of
/// a state the policy does not solve is near r_min/(1 − γ) (−500 at γ 0.98),
/// and a network that starts near 0 is optimistic by that much. The target
/// network pulls the values down by a factor of γ per target update, so at γ
/// 0.98 and a copy every 500 updates they take about 160 copies (80,000
/// updates) to reach the floor; until then, the hypothesis behind `floor`
/// went, an action the policy has taken less often keeps a higher value
/// than the ones it has learnt about, and the greedy policy moves to it.
/// With `floor` the network learns Q −
/// r_min/(1 − γ) instead: the values start where an unsolved state's are,
/// and what the updates carry is how much closer to success an action
/// brings, back from the solved states. The constant changes no argmax, so
/// acting is the same function of the network's output; only the update's
/// targets see it. Measured on the diverse tasks (docs/results/high.md), it
/// learns less than the zero start: what the zero start learns there, it
/// learns while its values are still optimistic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum QStart {
    /// the network's output is the Q-value
    #[default]
    Zero,
    /// the Q-value is the network's output plus the floor r_min/(1 − γ)
    Floor,
}

/// Which Q-network a task learner uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum QNet {
    /// an MLP from the state to one Q-value per action (paper)
    #[default]
    Mlp,
    /// one function of the scene and each instruction's grounding ([`super::grounded`])
    Grounded,
}

impl Default for TaskDqnConfig {
    fn default() -> Self {
        TaskDqnConfig {
            gamma: 0.9,
            batch_size: 256,
            lr: 1e-4,
            lr_schedule: Vec::new(),
            huber_delta: 1.0,
            target_every: 500,
            polyak: 0.0,
            eps_start: 1.0,
            eps_end: 0.05,
            eps_fraction: 0.15,
            grad_clip_norm: 10.0,
            hidden: vec![512, 512],
            net: QNet::Mlp,
            pair_hidden: vec![64],
            grounding: super::grounded::Grounding::Positions,
            q_start: QStart::Zero,
            n_step: 1,
            shaping: 0.0,
        }
    }
}

impl TaskDqnConfig {
    /// Checks the values; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        let in01 = |x: f64| (0.0..=1.0).contains(&x);
        if !(0.0..1.0).contains(&self.gamma) {
            return Err(format!("dqn.gamma = {} must be in [0, 1)", self.gamma));
        }
        if self.batch_size == 0 {
            return Err("dqn.batch_size must be at least 1".into());
        }
        if self.lr.is_nan() || self.lr <= 0.0 {
            return Err(format!("dqn.lr = {} must be positive", self.lr));
        }
        for (i, &(t, lr)) in self.lr_schedule.iter().enumerate() {
            if lr.is_nan() || lr <= 0.0 {
                return Err(format!("dqn.lr_schedule[{i}] = [{t}, {lr}]: the learning rate must be positive"));
            }
            if i > 0 && t <= self.lr_schedule[i - 1].0 {
                return Err(format!("dqn.lr_schedule[{i}] = [{t}, {lr}]: steps must increase"));
            }
        }
        if self.huber_delta.is_nan() || self.huber_delta <= 0.0 {
            return Err(format!("dqn.huber_delta = {} must be positive", self.huber_delta));
        }
        if self.target_every == 0 {
            return Err("dqn.target_every must be at least 1".into());
        }
        for (name, v) in [
            ("polyak", self.polyak),
            ("eps_start", self.eps_start),
            ("eps_end", self.eps_end),
            ("eps_fraction", self.eps_fraction),
        ] {
            if !in01(v) {
                return Err(format!("dqn.{name} = {v} must be in [0, 1]"));
            }
        }
        if self.grad_clip_norm.is_nan() || self.grad_clip_norm < 0.0 {
            return Err(format!("dqn.grad_clip_norm = {} must not be negative", self.grad_clip_norm));
        }
        if self.hidden.iter().any(|&h| h < 1) {
            return Err("dqn.hidden: every width must be at least 1".into());
        }
        if self.pair_hidden.iter().any(|&h| h < 1) {
            return Err("dqn.pair_hidden: every width must be at least 1".into());
        }
        if !self.shaping.is_finite() || self.shaping < 0.0 {
            return Err(format!("dqn.shaping = {} must be 0 (off) or positive", self.shaping));
        }
        if self.n_step == 0 || self.n_step > 100 {
            return Err(format!("dqn.n_step = {} must be in 1..=100", self.n_step));
        }
        if self.net != QNet::Grounded && self.grounding != super::grounded::Grounding::Positions {
            return Err("dqn.grounding is the grounded network's: set dqn.net = \"grounded\" too".into());
        }
        if self.net == QNet::Grounded && (self.hidden.is_empty() || self.pair_hidden.is_empty()) {
            return Err("dqn.net = \"grounded\" needs dqn.hidden and dqn.pair_hidden of at least one layer each".into());
        }
        Ok(())
    }

    /// The learning rate at agent step `t` (`lr`, then the schedule's steps).
    pub fn lr_at(&self, t: u64) -> f64 {
        super::ddqn::scheduled_lr(self.lr, &self.lr_schedule, t)
    }

    /// The discount of the bootstrapped value in a stored transition: γⁿ
    /// for n-step transitions (γ for the paper's one-step ones).
    pub fn bootstrap_discount(&self) -> f64 {
        self.gamma.powi(self.n_step as i32)
    }

    /// ε at step `t` of `total`: linear from `eps_start` to `eps_end` over
    /// the first `eps_fraction` of the steps.
    pub fn epsilon(&self, t: u64, total: u64) -> f64 {
        let span = (self.eps_fraction * total as f64).max(1.0);
        let f = (t as f64 / span).min(1.0);
        self.eps_start + f * (self.eps_end - self.eps_start)
    }
}

/// The step-based schedule of the task learners (the `[schedule]` table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskSchedule {
    /// Agent steps to train for (high-level steps for the high level, pushes for flat; paper: 2e6). Steps.
    pub total_steps: u64,
    /// Episodes of pure collection before the first update (paper: 100). Episodes.
    pub learning_starts: u64,
    /// Agent steps between updates. Steps.
    pub train_every: u64,
    /// Replay capacity (paper: 1e5 uniform; 1e6 prioritized for the diverse tasks). Transitions.
    pub buffer_capacity: usize,
    /// Episodes per metrics row. Episodes.
    pub log_every: u64,
    /// Episodes between checkpoints (rounded up to whole rows). Episodes.
    pub checkpoint_every: u64,
    /// Episodes between greedy evaluations (0: none; rounded up to whole rows). Episodes.
    pub eval_every: u64,
    /// Episodes of one evaluation. Episodes.
    pub eval_episodes: u64,
    /// ε of evaluation episodes. Probability.
    pub eval_epsilon: f64,
}

impl Default for TaskSchedule {
    fn default() -> Self {
        TaskSchedule {
            total_steps: 2_000_000,
            learning_starts: 100,
            train_every: 1,
            buffer_capacity: 100_000,
            log_every: 20,
            checkpoint_every: 100,
            eval_every: 100,
            eval_episodes: 20,
            eval_epsilon: 0.0,
        }
    }
}

impl TaskSchedule {
    /// Whether metrics row `row` ends with an evaluation (one every
    /// `eval_every` episodes, at the row that crosses the multiple).
    pub fn evaluates_after(&self, row: u64) -> bool {
        self.eval_every > 0
            && self.eval_episodes > 0
            && (row + 1) * self.log_every / self.eval_every > row * self.log_every / self.eval_every
    }

    /// The environment seed of training episode `episode` of a run seeded
    /// `seed` (every task learner meets the same scenes in the same order).
    pub fn episode_seed(seed: u64, episode: u64) -> u64 {
        seed.wrapping_mul(1_000_003) ^ episode.wrapping_mul(0x9E37_79B9)
    }

    /// The first episode seed of the evaluation after metrics row `row` of a run seeded `seed`.
    pub fn eval_seed(&self, seed: u64, row: u64) -> u64 {
        seed ^ 0xE7A1 ^ row << 32
    }

    /// Checks the values; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("total_steps", self.total_steps),
            ("train_every", self.train_every),
            ("log_every", self.log_every),
            ("checkpoint_every", self.checkpoint_every),
            ("buffer_capacity", self.buffer_capacity as u64),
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

/// What one update reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskUpdate {
    /// Huber loss
    pub loss: f64,
    /// mean Q_online(s, a)
    pub q_mean: f64,
}

/// Double DQN over a [`QFunction`]: online and target networks and Adam.
pub struct DqnLearner<Q: QFunction> {
    /// online weights
    pub online_vs: nn::VarStore,
    /// target weights
    pub target_vs: nn::VarStore,
    online: Q,
    target: Q,
    opt: Adam,
    cfg: TaskDqnConfig,
    clip: (f64, f64),
    /// updates done
    pub updates: u64,
    device: Device,
}

impl<Q: QFunction> std::fmt::Debug for DqnLearner<Q> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DqnLearner").field("updates", &self.updates).finish()
    }
}

impl<Q: QFunction> DqnLearner<Q> {
    /// A learner whose networks `build` makes (once per var store); the target
    /// starts as a copy. `rewards` = (r_min, r_max) of the task sets the clip
    /// (its lower end lowered by `dqn.shaping`).
    pub fn new(
        cfg: TaskDqnConfig,
        rewards: (f64, f64),
        build: impl Fn(&nn::Path) -> Q,
    ) -> Result<DqnLearner<Q>, TrainError> {
        cfg.validate().map_err(TrainError::Config)?;
        let online_vs = nn::VarStore::new(BUILD_DEVICE);
        let online = build(&online_vs.root());
        let mut target_vs = nn::VarStore::new(BUILD_DEVICE);
        let target = build(&target_vs.root());
        target_vs.copy(&online_vs)?;
        let opt = Adam::new(&online_vs, cfg.lr);
        let h = 1.0 / (1.0 - cfg.gamma);
        // a shaped return is the task's minus c·Φ(s) (the shaping telescopes), Φ in [0, 1]
        let clip = (rewards.0.min(rewards.1).min(0.0) * h - cfg.shaping, rewards.0.max(rewards.1).max(0.0) * h);
        Ok(DqnLearner { online_vs, target_vs, online, target, opt, cfg, clip, updates: 0, device: BUILD_DEVICE })
    }

    /// Moves both networks and Adam's moments to `device` ([`super::device`]).
    pub fn to_device(&mut self, device: Device) {
        self.online_vs.set_device(device);
        self.target_vs.set_device(device);
        self.online.to_device(device);
        self.target.to_device(device);
        self.opt.to_device(device);
        self.device = device;
    }

    /// Where the networks run.
    pub fn device(&self) -> Device {
        self.device
    }

    /// The configuration.
    pub fn config(&self) -> &TaskDqnConfig {
        &self.cfg
    }

    /// The clipping interval of the target.
    pub fn clip(&self) -> (f64, f64) {
        self.clip
    }

    /// The constant the Q-values add to the network's output
    /// ([`QStart`]): 0, or the target clip's lower end.
    pub fn q_offset(&self) -> f64 {
        match self.cfg.q_start {
            QStart::Zero => 0.0,
            QStart::Floor => self.clip.0,
        }
    }

    /// Sets Adam's learning rate to the schedule's at agent step `step`
    /// ([`TaskDqnConfig::lr_at`]); the trainers call it before each update,
    /// so a resumed run picks the schedule up where it was.
    pub fn follow_lr_schedule(&mut self, step: u64) {
        let lr = self.cfg.lr_at(step);
        if lr != self.opt.lr() {
            self.opt.set_lr(lr);
        }
    }

    /// Adam's learning rate now.
    pub fn lr(&self) -> f64 {
        self.opt.lr()
    }

    /// The same learner with its target clipped to `clip` = (lo, hi) instead
    /// of the reward range times 1/(1 − γ): for tasks whose return has a
    /// tighter bound, such as one reward of at most 1 on a terminal step,
    /// where any target above 1 is an overestimate that only feeds on itself.
    pub fn with_clip(mut self, clip: (f64, f64)) -> Result<DqnLearner<Q>, TrainError> {
        if clip.0.is_nan() || clip.1.is_nan() || clip.0 >= clip.1 {
            return Err(TrainError::Config(format!("the target clip [{}, {}] is empty", clip.0, clip.1)));
        }
        self.clip = clip;
        Ok(self)
    }

    /// Q-values `[B, A]` of states (flat `[B·width]`).
    pub fn q_values(&self, states: &[f32], batch: usize) -> Tensor {
        tch::no_grad(|| {
            self.online.forward(&Tensor::from_slice(states).to_device(self.device).view([batch as i64, -1]))
                + self.q_offset()
        })
    }

    /// The greedy action of one state, among the actions `mask` allows (all
    /// without one; the first of equal Q-values).
    pub fn greedy(&self, state: &[f32], mask: Option<&[bool]>) -> usize {
        let q = self.q_values(state, 1);
        match mask {
            None => q.argmax(1, false).int64_value(&[0]) as usize,
            Some(m) => {
                let q = Vec::<f32>::try_from(q.view([-1])).expect("f32 Q-values");
                masked_argmax(&q, m)
            }
        }
    }

    /// ε-greedy action of one state among `n` actions (those `mask` allows).
    pub fn act(&self, state: &[f32], n: usize, mask: Option<&[bool]>, epsilon: f64, rng: &mut ChaCha8Rng) -> usize {
        if rng.random::<f64>() < epsilon {
            random_action(n, mask, rng)
        } else {
            self.greedy(state, mask)
        }
    }

    /// One gradient step; with importance `weights`, returns every tuple's |TD
    /// error| too. `next_masks` (`[B × A]`, row-major) restricts the target's
    /// argmax at each next state to the actions it offered.
    pub fn update(
        &mut self,
        b: &Batch,
        weights: Option<&[f32]>,
        next_masks: Option<&[bool]>,
    ) -> (TaskUpdate, Vec<f32>) {
        let n = b.len() as i64;
        let masks: Vec<f32> = next_masks.map_or(Vec::new(), |m| m.iter().map(|&x| x as u8 as f32).collect());
        let DeviceBatch { states: s, next_states: s2, actions: a, rewards: r, terminated: done, extra } =
            upload_batch(b, &[weights.unwrap_or(&[]), &masks], self.device);
        let [w, masks]: [Tensor; 2] = extra.try_into().expect("the weights and masks");
        let offset = self.q_offset();
        let discount = self.cfg.bootstrap_discount();
        let y = tch::no_grad(|| {
            if next_masks.is_some() && self.online.by_pairs() {
                // the online network at the actions s′ offered only, the target at their argmax
                let offered = masks.view([n, -1]).ne(0.0);
                let pairs = offered.nonzero();
                let (rows, acts) = (pairs.select(1, 0), pairs.select(1, 1));
                let mut on = Tensor::full(offered.size(), f64::NEG_INFINITY, (Kind::Float, self.device));
                let _ =
                    on.index_put_(&[Some(&rows), Some(&acts)], &self.online.forward_pairs(&s2, &rows, &acts), false);
                let best = on.argmax(1, true);
                let not_done: Tensor = 1.0 - &done;
                let q = self.target.forward_at(&s2, &best) + offset;
                return (&r + not_done * q * discount).clamp(self.clip.0, self.clip.1);
            }
            let mut on = self.online.forward(&s2);
            if next_masks.is_some() {
                on = on.masked_fill(&masks.view([n, -1]).eq(0.0), f64::NEG_INFINITY);
            }
            let tg = self.target.forward(&s2) + offset;
            double_dqn_target(&r, &done, &on, &tg, discount, self.clip)
        });
        let q = self.online.forward_at(&s, &a) + offset;
        let loss = match weights {
            None => q.huber_loss(&y, tch::Reduction::Mean, self.cfg.huber_delta),
            Some(_) => (q.huber_loss(&y, tch::Reduction::None, self.cfg.huber_delta) * w).mean(Kind::Float),
        };
        self.opt.zero_grad();
        loss.backward();
        if self.cfg.grad_clip_norm > 0.0 {
            self.opt.clip_grad_norm(self.cfg.grad_clip_norm);
        }
        self.opt.step();
        self.updates += 1;
        if self.updates.is_multiple_of(self.cfg.target_every) {
            self.update_target();
        }
        let td = match weights {
            None => Vec::new(),
            Some(_) => Vec::<f32>::try_from((q.detach() - &y).abs()).expect("f32 TD errors"),
        };
        let stats = TaskUpdate { loss: loss.double_value(&[]), q_mean: q.mean(Kind::Float).double_value(&[]) };
        (stats, td)
    }

    /// target ← τ·target + (1 − τ)·online (τ = `polyak`; 0 copies).
    pub fn update_target(&mut self) {
        let tau = self.cfg.polyak;
        let src = self.online_vs.variables();
        tch::no_grad(|| {
            for (name, mut t) in self.target_vs.variables() {
                let o = &src[&name];
                t.copy_(&(&t * tau + o * (1.0 - tau)));
            }
        });
    }

    /// Writes both networks and Adam's moments into `dir`, each atomically.
    pub fn save(&self, dir: &Path) -> Result<(), tch::TchError> {
        for (name, vs) in [("online", &self.online_vs), ("target", &self.target_vs)] {
            let tmp = dir.join(format!(".{name}.tmp.safetensors"));
            vs.save(&tmp)?;
            std::fs::rename(&tmp, dir.join(format!("{name}.safetensors")))?;
        }
        let tmp = dir.join(".adam.tmp.safetensors");
        self.opt.save(&tmp)?;
        std::fs::rename(&tmp, dir.join("adam.safetensors"))?;
        Ok(())
    }

    /// Reads what [`Self::save`] wrote.
    pub fn load(&mut self, dir: &Path) -> Result<(), tch::TchError> {
        self.online_vs.load(dir.join("online.safetensors"))?;
        self.target_vs.load(dir.join("target.safetensors"))?;
        let adam = dir.join("adam.safetensors");
        if adam.exists() {
            self.opt.load(&adam)?;
        }
        Ok(())
    }
}

/// The first action of highest `q` among those `mask` allows (the first
/// action when it allows none).
pub fn masked_argmax(q: &[f32], mask: &[bool]) -> usize {
    let mut best: Option<usize> = None;
    for (i, (&v, &ok)) in q.iter().zip(mask).enumerate() {
        if ok && best.is_none_or(|b| v > q[b]) {
            best = Some(i);
        }
    }
    best.unwrap_or(0)
}

/// A uniformly random action among `n` (among those `mask` allows; all of
/// them when it allows none). Without a mask it draws as `random_range(0..n)`.
pub fn random_action(n: usize, mask: Option<&[bool]>, rng: &mut ChaCha8Rng) -> usize {
    match mask {
        Some(m) if m.contains(&true) => {
            let k = rng.random_range(0..m.iter().filter(|&&b| b).count());
            m.iter().enumerate().filter(|(_, &b)| b).nth(k).map(|(i, _)| i).expect("k < allowed")
        }
        _ => rng.random_range(0..n),
    }
}

/// The next-state action masks of the replay buffer's transitions, as bits,
/// by ring slot.
#[derive(Debug, Clone, PartialEq)]
pub struct MaskRing {
    actions: usize,
    words: usize,
    bits: Vec<u64>,
}

impl MaskRing {
    const MAGIC: &'static [u8; 8] = b"HALMASK1";

    /// Room for `capacity` masks of `actions` actions.
    pub fn new(capacity: usize, actions: usize) -> MaskRing {
        let words = actions.div_ceil(64).max(1);
        MaskRing { actions, words, bits: vec![0; capacity * words] }
    }

    /// Stores `mask` at `slot`.
    pub fn set(&mut self, slot: usize, mask: &[bool]) {
        let row = &mut self.bits[slot * self.words..(slot + 1) * self.words];
        row.fill(0);
        for (i, _) in mask.iter().enumerate().filter(|(_, &b)| b) {
            row[i / 64] |= 1 << (i % 64);
        }
    }

    /// The masks of `slots`, one row of `actions` after another.
    pub fn gather(&self, slots: &[usize]) -> Vec<bool> {
        let mut out = Vec::with_capacity(slots.len() * self.actions);
        for &j in slots {
            let row = &self.bits[j * self.words..(j + 1) * self.words];
            out.extend((0..self.actions).map(|i| row[i / 64] >> (i % 64) & 1 == 1));
        }
        out
    }

    /// Writes the ring to `path`.
    pub fn save(&self, path: &Path) -> Result<(), TrainError> {
        let mut bytes = Vec::with_capacity(24 + self.bits.len() * 8);
        bytes.extend_from_slice(Self::MAGIC);
        bytes.extend_from_slice(&(self.actions as u64).to_le_bytes());
        bytes.extend_from_slice(&((self.bits.len() / self.words) as u64).to_le_bytes());
        for w in &self.bits {
            bytes.extend_from_slice(&w.to_le_bytes());
        }
        std::fs::write(path, bytes).map_err(|error| TrainError::Io { path: path.display().to_string(), error })
    }

    /// Reads what [`Self::save`] wrote; the ring must be of `capacity` masks of `actions` actions.
    pub fn load(path: &Path, capacity: usize, actions: usize) -> Result<MaskRing, TrainError> {
        let bad = |reason: String| TrainError::Checkpoint { path: path.display().to_string(), reason };
        let bytes = std::fs::read(path).map_err(|e| {
            bad(format!("cannot read the action masks ({e}); a run trained without `high.mask = \"open\"` has none"))
        })?;
        let word = |k: usize| u64::from_le_bytes(bytes[8 + 8 * k..16 + 8 * k].try_into().expect("8 bytes"));
        if bytes.len() < 24 || &bytes[..8] != Self::MAGIC {
            return Err(bad("not an action-mask file".into()));
        }
        let (a, c) = (word(0) as usize, word(1) as usize);
        if a != actions || c != capacity {
            return Err(bad(format!(
                "masks of {a} actions for {c} transitions; the run has {actions} actions and room for {capacity}"
            )));
        }
        let mut ring = MaskRing::new(capacity, actions);
        if bytes.len() != 24 + ring.bits.len() * 8 {
            return Err(bad(format!("{} bytes, expected {}", bytes.len(), 24 + ring.bits.len() * 8)));
        }
        for (k, w) in ring.bits.iter_mut().enumerate() {
            *w = word(2 + k);
        }
        Ok(ring)
    }
}

/// How one episode went.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeResult {
    /// every constraint held at some step (the episode ended on success, or its last step succeeded)
    pub success: bool,
    /// sum of rewards
    pub ret: f64,
    /// agent steps
    pub steps: u64,
    /// low-level environment steps
    pub low_steps: u64,
    /// HAL: high-level steps after which the instruction held
    pub instructions_held: u64,
}

impl EpisodeResult {
    /// An episode before its first step.
    pub fn new() -> EpisodeResult {
        EpisodeResult { success: false, ret: 0.0, steps: 0, low_steps: 0, instructions_held: 0 }
    }

    /// Counts one step.
    pub fn add(&mut self, s: &TaskStep) {
        self.instructions_held += u64::from(s.instruction_holds == Some(true));
        self.ret += f64::from(s.reward);
        self.steps += 1;
        self.low_steps += u64::from(s.low_steps);
        self.success |= s.success;
    }
}

impl Default for EpisodeResult {
    fn default() -> Self {
        EpisodeResult::new()
    }
}

/// Runs one episode, choosing actions with `choose(state, mask, rng)`.
pub fn run_episode<E: TaskEnv>(
    env: &mut E,
    seed: u64,
    rng: &mut ChaCha8Rng,
    mut choose: impl FnMut(&[f32], Option<&[bool]>, &mut ChaCha8Rng) -> usize,
) -> Result<EpisodeResult, TrainError> {
    let mut state = env.reset(seed).map_err(|e| TrainError::Env(e.to_string()))?;
    let mut r = EpisodeResult::new();
    loop {
        let a = choose(&state, env.action_mask(), rng);
        let s = env.step(a).map_err(|e| TrainError::Env(e.to_string()))?;
        r.add(&s);
        if s.terminated || s.truncated {
            return Ok(r);
        }
        state = s.state;
    }
}

/// `episodes` episodes at ε `epsilon` (seeds `seed`, `seed + 1`, …).
pub fn evaluate<E: TaskEnv, Q: QFunction>(
    env: &mut E,
    learner: &DqnLearner<Q>,
    episodes: u64,
    epsilon: f64,
    seed: u64,
) -> Result<Vec<EpisodeResult>, TrainError> {
    let n = env.num_actions();
    let mut rng = cycle_rng(seed, 3, 0);
    (0..episodes)
        .map(|i| run_episode(env, seed.wrapping_add(i), &mut rng, |s, m, rng| learner.act(s, n, m, epsilon, rng)))
        .collect()
}

/// Uniformly random actions: the random baseline (random instructions for
/// the high level, random pushes for flat; among the open instructions when
/// the environment masks them).
pub fn evaluate_random<E: TaskEnv>(env: &mut E, episodes: u64, seed: u64) -> Result<Vec<EpisodeResult>, TrainError> {
    let n = env.num_actions();
    let mut rng = cycle_rng(seed, 3, 0);
    (0..episodes)
        .map(|i| run_episode(env, seed.wrapping_add(i), &mut rng, |_, m, rng| random_action(n, m, rng)))
        .collect()
}

/// One evaluated episode written down step by step: what `hal eval
/// high|flat --failures N` prints, in either world.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeTrace<T> {
    /// the episode's seed
    pub seed: u64,
    /// the task succeeded
    pub success: bool,
    /// each agent step: its action, whether the action's instruction (or
    /// module) was met in it (`None` for a flat agent), its low-level steps
    pub steps: Vec<(usize, Option<bool>, u32)>,
    /// the state at the end, as the tracer's summary saw it after the last step
    pub end: T,
}

impl<T> EpisodeTrace<T> {
    /// Low-level steps of the episode.
    pub fn low_steps(&self) -> u64 {
        self.steps.iter().map(|s| u64::from(s.2)).sum()
    }

    /// The steps as one line, repeats merged, each action named by `name`:
    /// `get_iron ×2 ✓, make2 ✗` (✓ when the instruction was met in one of
    /// the repeats, ✗ when in none), or `down ×3, use` (a flat agent's
    /// steps, which carry no instruction).
    pub fn steps_line(&self, name: impl Fn(usize) -> String) -> String {
        let mut parts: Vec<String> = vec![];
        let mut k = 0;
        while k < self.steps.len() {
            let a = self.steps[k].0;
            let n = self.steps[k..].iter().take_while(|s| s.0 == a).count();
            let run = &self.steps[k..k + n];
            let mark = match (run.iter().any(|s| s.1.is_some()), run.iter().any(|s| s.1 == Some(true))) {
                (false, _) => "",
                (true, true) => " ✓",
                (true, false) => " ✗",
            };
            let times = if n > 1 { format!(" ×{n}") } else { String::new() };
            parts.push(format!("{}{times}{mark}", name(a)));
            k += n;
        }
        parts.join(", ")
    }
}

/// A [`TaskEnv`] that writes down every episode run through it, summarising
/// the state after each step with `end(env, step)` (the last summary is kept).
/// Evaluating through it runs the same episodes as evaluating the wrapped
/// environment: it draws nothing.
pub struct Tracing<'a, E, T, F> {
    env: &'a mut E,
    end: F,
    traces: Vec<EpisodeTrace<T>>,
}

impl<'a, E: TaskEnv, T: Default, F: FnMut(&E, &TaskStep) -> T> Tracing<'a, E, T, F> {
    /// Wraps `env`.
    pub fn new(env: &'a mut E, end: F) -> Self {
        Tracing { env, end, traces: vec![] }
    }
    /// The episodes run so far.
    pub fn into_traces(self) -> Vec<EpisodeTrace<T>> {
        self.traces
    }
}

impl<E: TaskEnv, T: Default, F: FnMut(&E, &TaskStep) -> T> TaskEnv for Tracing<'_, E, T, F> {
    fn num_actions(&self) -> usize {
        self.env.num_actions()
    }
    fn state_width(&self) -> usize {
        self.env.state_width()
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, crate::env::EnvError> {
        self.traces.push(EpisodeTrace { seed, success: false, steps: vec![], end: T::default() });
        self.env.reset(seed)
    }
    fn step(&mut self, action: usize) -> Result<TaskStep, crate::env::EnvError> {
        let s = self.env.step(action)?;
        let end = (self.end)(self.env, &s);
        let t = self.traces.last_mut().expect("a step follows a reset");
        t.steps.push((action, s.instruction_holds, s.low_steps));
        t.success |= s.success;
        t.end = end;
        Ok(s)
    }
    fn action_mask(&self) -> Option<&[bool]> {
        self.env.action_mask()
    }
    fn progress(&self) -> Option<f64> {
        self.env.progress()
    }
}

/// Success rate and mean return of some episodes.
pub fn summarize(r: &[EpisodeResult]) -> (f64, f64) {
    if r.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = r.len() as f64;
    (r.iter().filter(|e| e.success).count() as f64 / n, r.iter().map(|e| e.ret).sum::<f64>() / n)
}

/// Saved progress (`checkpoint/state.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskRunState {
    /// episodes done
    pub episodes: u64,
    /// agent steps done
    pub steps: u64,
    /// low-level steps done
    pub low_steps: u64,
    /// updates done
    pub updates: u64,
    /// metrics rows written
    pub rows: u64,
    /// seconds of training so far
    pub wall_s: f64,
}

/// The best greedy check of a run so far, kept as a run directory of its
/// own in `<run>/best/` (`config.toml`, `checkpoint/` without the replay,
/// `best.json`), so that `hal eval high --checkpoint <run>/best` and `hal
/// rollout` read it like any run. Double DQN over a task can learn it and
/// then lose it (`docs/results/high.md`: a seed at 80 % of its checks by
/// 24,000 steps and at 20 % by 100,000), so the last step is not the
/// only policy worth keeping. Best is the highest success rate of a check,
/// then the highest return. The checks use their own episode seeds
/// ([`TaskSchedule::eval_seed`]), not the ones `hal eval` starts from, so a
/// 100-episode evaluation of the kept policy is not the one that chose it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BestCheck {
    /// the metrics row the check ended
    pub row: u64,
    /// agent steps at the check
    pub steps: u64,
    /// low-level steps at the check
    pub low_steps: u64,
    /// the check's success rate
    pub success_rate: f64,
    /// the check's mean return
    pub ret: f64,
}

impl BestCheck {
    /// Whether this check is better than `best` (none: always).
    pub fn beats(&self, best: Option<&BestCheck>) -> bool {
        best.is_none_or(|b| (self.success_rate, self.ret) > (b.success_rate, b.ret))
    }

    /// The best check recorded in `run/best/best.json`, if any.
    pub fn read(run: &Path) -> Option<BestCheck> {
        let text = std::fs::read_to_string(run.join("best").join("best.json")).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Writes `best.json` into `best_dir` (after its checkpoint and config:
    /// a kill before it leaves the previous check's record, never a better one).
    pub fn write(&self, best_dir: &Path) -> Result<(), TrainError> {
        super::train::write_json(&best_dir.join("best.json"), self)
    }
}

/// One metrics row: `log_every` episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskMetrics {
    /// row index
    pub row: u64,
    /// episodes so far
    pub episodes: u64,
    /// agent steps so far
    pub steps: u64,
    /// low-level steps so far (Fig. 5's x-axis)
    pub low_steps: u64,
    /// updates so far
    pub updates: u64,
    /// ε at the end of the row
    pub epsilon: f64,
    /// success rate of the row's training episodes
    pub success_rate: f64,
    /// mean return of the row's training episodes
    pub ret: f64,
    /// greedy evaluation success rate (NaN when none ran)
    pub eval_success_rate: f64,
    /// greedy evaluation mean return (NaN when none ran)
    pub eval_return: f64,
    /// mean Huber loss (NaN without updates)
    pub loss: f64,
    /// mean Q of the batches
    pub q_mean: f64,
    /// transitions held
    pub buffer_len: usize,
    /// seconds of training so far
    pub wall_s: f64,
    /// agent steps per second in this row (collection and updates)
    pub steps_per_s: f64,
}

/// The metrics CSV header.
pub const TASK_METRICS_HEADER: &str = "row,charts/episodes,charts/steps,charts/low_steps,charts/updates,charts/epsilon,charts/success_rate,charts/return,charts/eval_success_rate,charts/eval_return,losses/huber,losses/q_mean,charts/buffer_len,perf/wall_s,perf/steps_per_s";

impl TaskMetrics {
    /// The CSV row.
    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{:.5},{:.4},{:.3},{:.4},{:.3},{:.6},{:.4},{},{:.2},{:.1}",
            self.row,
            self.episodes,
            self.steps,
            self.low_steps,
            self.updates,
            self.epsilon,
            self.success_rate,
            self.ret,
            self.eval_success_rate,
            self.eval_return,
            self.loss,
            self.q_mean,
            self.buffer_len,
            self.wall_s,
            self.steps_per_s
        )
    }
}

/// A training run of a task learner over an environment.
pub struct TaskTrainer<E: TaskEnv, Q: QFunction> {
    /// the environment
    pub env: E,
    /// the learner
    pub learner: DqnLearner<Q>,
    /// replay
    pub buffer: ReplayBuffer,
    /// prioritized replay, if on
    pub priorities: Option<(PerConfig, Priorities)>,
    /// the next-state action masks, when the environment masks actions
    pub masks: Option<MaskRing>,
    /// the schedule
    pub schedule: TaskSchedule,
    /// the run's seed
    pub seed: u64,
    /// progress
    pub state: TaskRunState,
    /// a second environment for evaluations (else the training one)
    pub eval_env: Option<E>,
    /// the episode's last steps not yet stored, with `dqn.n_step` > 1:
    /// (state, action, reward)
    pending: VecDeque<(Vec<f32>, usize, f32)>,
}

impl<E: TaskEnv, Q: QFunction> TaskTrainer<E, Q> {
    /// A fresh run.
    pub fn new(
        env: E,
        learner: DqnLearner<Q>,
        schedule: TaskSchedule,
        replay: &PerConfig,
        seed: u64,
    ) -> Result<TaskTrainer<E, Q>, TrainError> {
        schedule.validate().map_err(TrainError::Config)?;
        replay.validate().map_err(TrainError::Config)?;
        let buffer = ReplayBuffer::new(schedule.buffer_capacity, env.state_width())?;
        let priorities =
            replay.prioritized.then(|| (replay.clone(), Priorities::new(schedule.buffer_capacity, replay)));
        let masks = env.action_mask().map(|_| MaskRing::new(schedule.buffer_capacity, env.num_actions()));
        let state = TaskRunState { episodes: 0, steps: 0, low_steps: 0, updates: 0, rows: 0, wall_s: 0.0 };
        let pending = VecDeque::new();
        Ok(TaskTrainer { env, learner, buffer, priorities, masks, schedule, seed, state, eval_env: None, pending })
    }

    /// Whether the step budget is spent.
    pub fn finished(&self) -> bool {
        self.state.steps >= self.schedule.total_steps
    }

    /// Runs one metrics row of episodes; `on_episode` is called after each.
    pub fn run_row(&mut self, mut on_episode: impl FnMut(&EpisodeResult)) -> Result<TaskMetrics, TrainError> {
        let t0 = Instant::now();
        let steps0 = self.state.steps;
        let (mut results, mut losses, mut qs) = (Vec::new(), Vec::new(), Vec::new());
        let n = self.env.num_actions();
        let total = self.schedule.total_steps;
        let batch = self.learner.config().batch_size;
        for _ in 0..self.schedule.log_every {
            if self.finished() {
                break;
            }
            let e = self.state.episodes;
            let mut rng = cycle_rng(self.seed, 1, e);
            let env_seed = TaskSchedule::episode_seed(self.seed, e);
            let learning = e >= self.schedule.learning_starts;
            let mut state = self.env.reset(env_seed).map_err(|e| TrainError::Env(e.to_string()))?;
            let mut r = EpisodeResult::new();
            let (c, gamma) = (self.learner.config().shaping, self.learner.config().gamma);
            let mut phi = if c > 0.0 { self.env.progress().unwrap_or(0.0) } else { 0.0 };
            loop {
                let eps = self.learner.config().epsilon(self.state.steps, total);
                let a = self.learner.act(&state, n, self.env.action_mask(), eps, &mut rng);
                let s = self.env.step(a).map_err(|e| TrainError::Env(e.to_string()))?;
                let mut reward = s.reward;
                if c > 0.0 {
                    let next = if s.terminated { 0.0 } else { progress_of(&s.check).unwrap_or(0.0) };
                    reward += (c * (gamma * next - phi)) as f32;
                    phi = next;
                }
                self.store(&state, a, reward, &s)?;
                r.add(&s);
                if learning && self.state.steps.is_multiple_of(self.schedule.train_every) && self.buffer.len() >= batch
                {
                    let u = self.train_step(&mut rng)?;
                    losses.push(u.loss);
                    qs.push(u.q_mean);
                }
                if s.terminated || s.truncated {
                    break;
                }
                state = s.state;
            }
            self.state.episodes += 1;
            on_episode(&r);
            results.push(r);
        }
        let (eval_success_rate, eval_return) = if self.schedule.evaluates_after(self.state.rows) {
            let seed = self.schedule.eval_seed(self.seed, self.state.rows);
            let (n, eps) = (self.schedule.eval_episodes, self.schedule.eval_epsilon);
            let r = match &mut self.eval_env {
                Some(env) => evaluate(env, &self.learner, n, eps, seed)?,
                None => evaluate(&mut self.env, &self.learner, n, eps, seed)?,
            };
            summarize(&r)
        } else {
            (f64::NAN, f64::NAN)
        };
        let dt = t0.elapsed().as_secs_f64();
        self.state.wall_s += dt;
        self.state.updates = self.learner.updates;
        let (success_rate, ret) = summarize(&results);
        let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
        let m = TaskMetrics {
            row: self.state.rows,
            episodes: self.state.episodes,
            steps: self.state.steps,
            low_steps: self.state.low_steps,
            updates: self.state.updates,
            epsilon: self.learner.config().epsilon(self.state.steps, total),
            success_rate,
            ret,
            eval_success_rate,
            eval_return,
            loss: mean(&losses),
            q_mean: mean(&qs),
            buffer_len: self.buffer.len(),
            wall_s: self.state.wall_s,
            steps_per_s: (self.state.steps - steps0) as f64 / dt.max(1e-9),
        };
        self.state.rows += 1;
        Ok(m)
    }

    /// Counts a step and stores what it completes, `reward` being the step's
    /// reward as the learner sees it (shaped, with `dqn.shaping`; no
    /// relabeling: a task has no goals to relabel with).
    ///
    /// With `dqn.n_step` = n > 1 a step waits until n − 1 more have followed
    /// it and is stored with their discounted rewards and the state after
    /// them, so every stored transition that bootstraps does so after exactly
    /// n steps (γⁿ, [`TaskDqnConfig::bootstrap_discount`]). At a success the
    /// waiting steps are stored with the rewards they have, as terminal: no
    /// value follows. At the step limit the last n − 1 steps are dropped,
    /// since their bootstrap would be after fewer than n steps (4 % of the
    /// steps of a failed 100-step episode at n = 5). Episodes end inside a
    /// metrics row, so nothing waits at a checkpoint.
    fn store(&mut self, state: &[f32], a: usize, reward: f32, s: &TaskStep) -> Result<(), TrainError> {
        self.state.steps += 1;
        self.state.low_steps += s.low_steps as u64;
        let n = self.learner.config().n_step;
        if n == 1 {
            return self.push(state, a, reward, s);
        }
        let gamma = self.learner.config().gamma;
        self.pending.push_back((state.to_vec(), a, reward));
        let ret = |p: &VecDeque<(Vec<f32>, usize, f32)>| {
            p.iter().rev().fold(0.0f64, |acc, &(_, _, r)| f64::from(r) + gamma * acc) as f32
        };
        if self.pending.len() == n {
            let r = ret(&self.pending);
            let (s0, a0, _) = self.pending.pop_front().expect("n steps wait");
            self.push(&s0, a0, r, s)?;
        }
        if s.terminated {
            while !self.pending.is_empty() {
                let r = ret(&self.pending);
                let (s0, a0, _) = self.pending.pop_front().expect("a step waits");
                self.push(&s0, a0, r, s)?;
            }
        } else if s.truncated {
            self.pending.clear();
        }
        Ok(())
    }

    /// Stores one transition from `state` by `a`, with return `reward`, to the
    /// state after `s`, and the action mask there.
    fn push(&mut self, state: &[f32], a: usize, reward: f32, s: &TaskStep) -> Result<(), TrainError> {
        let label = Label { goal: 0, reward, terminated: s.terminated };
        self.buffer.push_step(state, a as u32, &s.state, s.truncated, &[label])?;
        let slot = self.buffer.last_slots(1);
        if let Some((_, pr)) = &mut self.priorities {
            pr.on_push(&slot);
        }
        if let (Some(ring), Some(mask)) = (&mut self.masks, self.env.action_mask()) {
            ring.set(slot[0], mask);
        }
        Ok(())
    }

    /// One double-DQN update on a minibatch (uniform, or by priority).
    fn train_step(&mut self, rng: &mut ChaCha8Rng) -> Result<TaskUpdate, TrainError> {
        let batch = self.learner.config().batch_size;
        let masks = |ring: &Option<MaskRing>, slots: &[usize]| ring.as_ref().map(|r| r.gather(slots));
        self.learner.follow_lr_schedule(self.state.steps);
        Ok(match &mut self.priorities {
            None => {
                // as ReplayBuffer::sample draws them
                let n = self.buffer.len();
                let slots: Vec<usize> = (0..batch).map(|_| rng.random_range(0..n)).collect();
                let b = self.buffer.gather(&slots);
                self.learner.update(&b, None, masks(&self.masks, &slots).as_deref()).0
            }
            Some((cfg, pr)) => {
                let progress = self.state.steps as f64 / self.schedule.total_steps.max(1) as f64;
                let (slots, w) = pr.sample(&self.buffer, batch, cfg.beta(progress), rng)?;
                let b = self.buffer.gather(&slots);
                let (u, td) = self.learner.update(&b, Some(&w), masks(&self.masks, &slots).as_deref());
                pr.update(&slots, &td);
                u
            }
        })
    }

    /// Writes weights, replay, priorities and progress to `dir/checkpoint/`
    /// atomically (`checkpoint.new/`, then renames).
    pub fn save_checkpoint(&self, dir: &Path) -> Result<(), TrainError> {
        super::train::write_checkpoint(dir, |new| {
            self.learner.save(new)?;
            self.buffer.save(&new.join("replay.bin"))?;
            if let Some((_, pr)) = &self.priorities {
                pr.save(&new.join("priorities.bin"))?;
            }
            if let Some(ring) = &self.masks {
                ring.save(&new.join("masks.bin"))?;
            }
            super::train::write_json(&new.join("state.json"), &self.state)
        })
    }

    /// Writes what acting needs to `dir/checkpoint/` atomically: the weights
    /// (with Adam's moments) and the progress, not the replay. A run
    /// directory's `best/` holds one ([`Self::load_policy`] reads it).
    pub fn save_policy(&self, dir: &Path) -> Result<(), TrainError> {
        super::train::write_checkpoint(dir, |new| {
            self.learner.save(new)?;
            super::train::write_json(&new.join("state.json"), &self.state)
        })
    }

    /// The checkpoint directory of a run, if one was written.
    pub fn checkpoint_dir(dir: &Path) -> Option<PathBuf> {
        super::train::find_checkpoint(dir)
    }

    /// Restores what acting needs: the weights (and Adam's moments, when
    /// saved) and the progress, not the replay, which a checkpoint holds by
    /// the hundreds of megabytes. For evaluations and rollouts; a run shipped
    /// without its replay evaluates too.
    pub fn load_policy(&mut self, dir: &Path) -> Result<(), TrainError> {
        let (ck, state) = read_checkpoint_state(dir)?;
        self.learner.load(&ck)?;
        self.learner.updates = state.updates;
        self.state = state;
        Ok(())
    }

    /// Restores weights, Adam, replay (with its priorities and masks) and
    /// progress: everything a resumed run needs.
    pub fn load_checkpoint(&mut self, dir: &Path) -> Result<(), TrainError> {
        let (ck, state) = read_checkpoint_state(dir)?;
        self.learner.load(&ck)?;
        self.learner.updates = state.updates;
        let buffer = super::train::load_replay(&ck, self.env.state_width())?;
        if let Some((_, pr)) = &mut self.priorities {
            *pr = Priorities::load(&ck.join("priorities.bin"))?;
        }
        if let Some(ring) = &mut self.masks {
            *ring = MaskRing::load(&ck.join("masks.bin"), self.schedule.buffer_capacity, self.env.num_actions())?;
        }
        self.buffer = buffer;
        self.state = state;
        Ok(())
    }
}

/// The checkpoint directory of run `dir` and the progress it saved (`state.json`).
pub fn read_checkpoint_state(dir: &Path) -> Result<(PathBuf, TaskRunState), TrainError> {
    let ck = super::train::find_checkpoint(dir).ok_or_else(|| TrainError::Checkpoint {
        path: dir.display().to_string(),
        reason: "no checkpoint (checkpoint/state.json) in this run directory".into(),
    })?;
    let sp = ck.join("state.json");
    let text =
        std::fs::read_to_string(&sp).map_err(|error| TrainError::Io { path: sp.display().to_string(), error })?;
    let state: TaskRunState = serde_json::from_str(&text)
        .map_err(|e| TrainError::Checkpoint { path: sp.display().to_string(), reason: e.to_string() })?;
    Ok((ck, state))
}

/// Appends a metrics row, creating the file with its header.
pub fn append_task_metrics(path: &Path, m: &TaskMetrics) -> Result<(), TrainError> {
    append_row(path, TASK_METRICS_HEADER, &m.csv())
}

/// Appends a CSV row, creating the file with `header`.
pub fn append_row(path: &Path, header: &str, row: &str) -> Result<(), TrainError> {
    let io = |error| TrainError::Io { path: path.display().to_string(), error };
    let new = !path.exists();
    let mut f = std::fs::OpenOptions::new().create(true).append(true).open(path).map_err(io)?;
    if new {
        writeln!(f, "{header}").map_err(io)?;
    }
    writeln!(f, "{row}").map_err(io)
}

/// Drops metrics rows at or after `rows` (written after the checkpoint a
/// resumed run starts from).
pub fn truncate_task_metrics(path: &Path, rows: u64) -> Result<(), TrainError> {
    super::train::truncate_metrics(path, rows as usize)
}

#[cfg(test)]
mod tests;
