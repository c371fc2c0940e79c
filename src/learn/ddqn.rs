//! Double DQN (van Hasselt et al. 2016), as the paper's low-level learner
//! 𝒜_l (Section 4.3, Appendix F "Training the low-level policy").
//!
//! - Target: y = r + γ·(1 − terminated)·Q_target(s′, argmax_a Q_online(s′, a)),
//!   then clamped to [`DqnConfig::clip`]: [`DqnConfig::target_min`] and
//!   [`DqnConfig::target_max`] when set, else −1/(1−γ) and 1/(1−γ) (with
//!   γ = 0.9: [−10, 10]). The clamp applies to the whole target, reward
//!   included, with or without bootstrap. Truncated transitions are
//!   bootstrapped like any other (docs/design.md §5.7); only `terminated`
//!   stops the bootstrap.
//! - Loss: Huber (δ = 1) between Q_online(s, a) and y; Adam.
//! - Target network: a Polyak average target ← τ·target + (1 − τ)·online with
//!   τ = 0.95, applied once at the beginning of every cycle.
//! - Exploration: ε-greedy; ε starts at 1 and is multiplied by 0.993 at the
//!   beginning of every cycle, down to 0.1.
//!
//! The defaults of [`DqnConfig`] are the paper's Appendix B/F values.

use super::adam::Adam;
use super::device::{upload_batch, DeviceBatch};
use super::encoder::{Prepared, BUILD_DEVICE};
use super::qnet::LowNet;
use super::replay::Batch;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::nn;
use tch::{Device, Kind, Tensor};

/// Double-DQN hyper-parameters (the `[dqn]` table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DqnConfig {
    /// Discount factor γ (paper: 0.9). Unitless, in [0, 1).
    pub gamma: f64,
    /// Minibatch size (paper: 128). Transitions.
    pub batch_size: usize,
    /// Adam learning rate (paper: 1e-4). Per update.
    pub lr: f64,
    /// Step changes of the learning rate: `[[cycle, lr], …]`, each from that
    /// cycle on, cycles increasing (empty: `lr` throughout). Cycles, per update.
    pub lr_schedule: Vec<(usize, f64)>,
    /// Huber loss threshold δ. Q units.
    pub huber_delta: f64,
    /// Polyak factor τ of the target update, target ← τ·target + (1−τ)·online (paper: 0.95). Unitless.
    pub polyak: f64,
    /// Initial exploration rate ε (paper: 1). Probability.
    pub eps_start: f64,
    /// Factor applied to ε at the beginning of each cycle (paper: 0.993). Unitless.
    pub eps_decay: f64,
    /// Smallest ε (paper: 0.1). Probability.
    pub eps_min: f64,
    /// Lower clip of the target; `None`: −1/(1−γ). Q units.
    pub target_min: Option<f64>,
    /// Upper clip of the target; `None`: 1/(1−γ) (= 10 at γ 0.9). Q units.
    pub target_max: Option<f64>,
    /// Clip the global gradient norm to this (0: off). Gradient units.
    pub grad_clip_norm: f64,
}

impl Default for DqnConfig {
    fn default() -> DqnConfig {
        DqnConfig {
            gamma: 0.9,
            batch_size: 128,
            lr: 1e-4,
            lr_schedule: Vec::new(),
            huber_delta: 1.0,
            polyak: 0.95,
            eps_start: 1.0,
            eps_decay: 0.993,
            eps_min: 0.1,
            target_min: None,
            target_max: None,
            grad_clip_norm: 0.0,
        }
    }
}

/// The rate of a step schedule at `t`: `lr`, then each `(from, rate)` from
/// `from` on (`from` increasing). Cycles here, agent steps for the task
/// learners ([`super::offpolicy::TaskDqnConfig::lr_at`]).
pub fn scheduled_lr<T: PartialOrd + Copy>(lr: f64, schedule: &[(T, f64)], t: T) -> f64 {
    schedule.iter().take_while(|(from, _)| *from <= t).last().map_or(lr, |&(_, rate)| rate)
}

impl DqnConfig {
    /// The target's clipping interval.
    pub fn clip(&self) -> (f64, f64) {
        let b = 1.0 / (1.0 - self.gamma);
        (self.target_min.unwrap_or(-b), self.target_max.unwrap_or(b))
    }

    /// The learning rate of cycle `cycle` (`lr`, then the schedule's steps).
    pub fn lr_at(&self, cycle: usize) -> f64 {
        scheduled_lr(self.lr, &self.lr_schedule, cycle)
    }

    /// Checks the values; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        let in01 = |x: f64| (0.0..=1.0).contains(&x);
        for (i, &(c, lr)) in self.lr_schedule.iter().enumerate() {
            if lr.is_nan() || lr <= 0.0 {
                return Err(format!("dqn.lr_schedule[{i}] = [{c}, {lr}]: the learning rate must be positive"));
            }
            if i > 0 && c <= self.lr_schedule[i - 1].0 {
                return Err(format!("dqn.lr_schedule[{i}] = [{c}, {lr}]: cycles must increase"));
            }
        }
        if !(0.0..1.0).contains(&self.gamma) {
            return Err(format!("dqn.gamma = {} must be in [0, 1)", self.gamma));
        }
        if self.batch_size == 0 {
            return Err("dqn.batch_size must be at least 1".into());
        }
        if self.lr.is_nan() || self.lr <= 0.0 {
            return Err(format!("dqn.lr = {} must be positive", self.lr));
        }
        if self.huber_delta.is_nan() || self.huber_delta <= 0.0 {
            return Err(format!("dqn.huber_delta = {} must be positive", self.huber_delta));
        }
        for (name, v) in [
            ("polyak", self.polyak),
            ("eps_start", self.eps_start),
            ("eps_decay", self.eps_decay),
            ("eps_min", self.eps_min),
        ] {
            if !in01(v) {
                return Err(format!("dqn.{name} = {v} must be in [0, 1]"));
            }
        }
        let (lo, hi) = self.clip();
        if lo.is_nan() || hi.is_nan() || lo >= hi {
            return Err(format!("dqn target clip [{lo}, {hi}] is empty"));
        }
        Ok(())
    }
}

/// The double-DQN target y (see the module docs), without gradient.
///
/// `q_next_online` and `q_next_target` are `[B, A]`; `rewards` and
/// `terminated` are `[B]`.
pub fn double_dqn_target(
    rewards: &Tensor,
    terminated: &Tensor,
    q_next_online: &Tensor,
    q_next_target: &Tensor,
    gamma: f64,
    clip: (f64, f64),
) -> Tensor {
    tch::no_grad(|| {
        let a = q_next_online.argmax(1, true);
        let q = q_next_target.gather(1, &a, false).squeeze_dim(1);
        let not_done: Tensor = 1.0 - terminated;
        (rewards + not_done * q * gamma).clamp(clip.0, clip.1)
    })
}

/// Largest number of encoder ids whose target embeddings are cached.
pub const TARGET_CACHE_ROWS: i64 = 8192;

/// What one update reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateStats {
    /// Huber loss
    pub loss: f64,
    /// mean Q_online(s, a) of the batch
    pub q_mean: f64,
    /// mean target
    pub target_mean: f64,
}

/// The learner: online and target networks, Adam, ε.
pub struct Agent {
    /// online network weights
    pub online_vs: nn::VarStore,
    /// target network weights
    pub target_vs: nn::VarStore,
    /// online network
    pub online: LowNet,
    /// target network
    pub target: LowNet,
    opt: Adam,
    cfg: DqnConfig,
    /// current exploration rate
    pub epsilon: f64,
    /// updates done
    pub updates: u64,
    /// the target encoder's embedding of every prepared id (the target is
    /// fixed between Polyak updates, so this saves a GRU pass per update)
    target_table: Tensor,
    /// where the networks run ([`Self::to_device`])
    device: Device,
}

impl std::fmt::Debug for Agent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Agent").field("epsilon", &self.epsilon).field("updates", &self.updates).finish()
    }
}

impl Agent {
    /// An agent whose networks `build` makes (called twice, once per var
    /// store); the target starts as a copy of the online network.
    pub fn new<N: Into<LowNet>>(cfg: DqnConfig, build: impl Fn(&nn::Path) -> N) -> Result<Agent, tch::TchError> {
        let online_vs = nn::VarStore::new(BUILD_DEVICE);
        let online = build(&online_vs.root()).into();
        let mut target_vs = nn::VarStore::new(BUILD_DEVICE);
        let target = build(&target_vs.root()).into();
        target_vs.copy(&online_vs)?;
        let opt = Adam::new(&online_vs, cfg.lr);
        let epsilon = cfg.eps_start;
        let target_table = Tensor::zeros([1], (Kind::Float, BUILD_DEVICE));
        let mut a = Agent {
            online_vs,
            target_vs,
            online,
            target,
            opt,
            cfg,
            epsilon,
            updates: 0,
            target_table,
            device: BUILD_DEVICE,
        };
        a.refresh_target_table();
        Ok(a)
    }

    /// Moves both networks, their encoders' tables and Adam's moments to
    /// `device` ([`super::device`]); acting and updates then run there.
    pub fn to_device(&mut self, device: Device) {
        self.online_vs.set_device(device);
        self.target_vs.set_device(device);
        self.online.encoder_mut().to_device(device);
        self.target.encoder_mut().to_device(device);
        self.opt.to_device(device);
        self.device = device;
        self.refresh_target_table();
    }

    /// Where the networks run.
    pub fn device(&self) -> Device {
        self.device
    }

    /// Recomputes the cached target goal embeddings (after the target
    /// changed); encoders with more than [`TARGET_CACHE_ROWS`] ids (e.g. all
    /// 70,400 paraphrases of clevr_standard) are run per batch instead.
    fn refresh_target_table(&mut self) {
        let rows = self.target.encoder().rows();
        self.target_table = if rows <= TARGET_CACHE_ROWS {
            let ids = Tensor::arange(rows, (Kind::Int64, self.device));
            tch::no_grad(|| self.target.encoder().forward(&Prepared(ids), false)).detach()
        } else {
            Tensor::zeros([0], (Kind::Float, self.device))
        };
    }

    fn target_goals(&self, goals: &Prepared) -> Tensor {
        if self.target_table.numel() > 0 {
            self.target_table.index_select(0, &goals.0)
        } else {
            self.target.encoder().forward(goals, false)
        }
    }

    /// Restrict the paraphrases both networks draw (see
    /// [`super::encoder::InstructionEncoder::restrict_texts`]).
    pub fn restrict_texts(&mut self, allowed: &[bool]) {
        self.online.encoder_mut().restrict_texts(allowed);
        self.target.encoder_mut().restrict_texts(allowed);
    }

    /// The configuration.
    pub fn config(&self) -> &DqnConfig {
        &self.cfg
    }

    /// Greedy actions for `states` (`[B, width]` flat) under `goals`, a
    /// paraphrase of each drawn from `rng`.
    pub fn greedy(&self, states: &[f32], goals: &[u32], rng: &mut ChaCha8Rng) -> Vec<usize> {
        let g = self.online.encoder().prepare(goals, rng);
        self.greedy_prepared(states, &g)
    }

    /// Greedy actions for `states` under `goals` read through the given
    /// texts ([`super::encoder::InstructionEncoder::prepare_texts`]).
    pub fn greedy_texts(&self, states: &[f32], goals: &[u32], texts: &[u32]) -> Vec<usize> {
        let g = self.online.encoder().prepare_texts(goals, texts);
        self.greedy_prepared(states, &g)
    }

    fn greedy_prepared(&self, states: &[f32], goals: &Prepared) -> Vec<usize> {
        let b = goals.0.size()[0];
        tch::no_grad(|| {
            let s = Tensor::from_slice(states).to_device(self.device).view([b, -1]);
            let q = self.online.forward(&s, goals, false);
            Vec::<i64>::try_from(q.argmax(1, false)).expect("int64 argmax").into_iter().map(|a| a as usize).collect()
        })
    }

    /// ε-greedy actions with the current ε among `num_actions`.
    pub fn act(&self, states: &[f32], goals: &[u32], num_actions: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
        self.act_with(states, goals, num_actions, self.epsilon, rng)
    }

    /// ε-greedy actions with a given ε.
    pub fn act_with(
        &self,
        states: &[f32],
        goals: &[u32],
        num_actions: usize,
        epsilon: f64,
        rng: &mut ChaCha8Rng,
    ) -> Vec<usize> {
        self.act_inner(states, goals, None, num_actions, epsilon, rng)
    }

    /// ε-greedy actions with a given ε, the greedy ones reading each goal
    /// through the given text (the text an environment holds for its goal).
    pub fn act_texts(
        &self,
        states: &[f32],
        goals: &[u32],
        texts: &[u32],
        num_actions: usize,
        epsilon: f64,
        rng: &mut ChaCha8Rng,
    ) -> Vec<usize> {
        self.act_inner(states, goals, Some(texts), num_actions, epsilon, rng)
    }

    fn act_inner(
        &self,
        states: &[f32],
        goals: &[u32],
        texts: Option<&[u32]>,
        num_actions: usize,
        epsilon: f64,
        rng: &mut ChaCha8Rng,
    ) -> Vec<usize> {
        let explore: Vec<bool> = goals.iter().map(|_| rng.random::<f64>() < epsilon).collect();
        let mut out: Vec<usize> = if explore.iter().all(|&e| e) {
            vec![0; goals.len()]
        } else {
            match texts {
                None => self.greedy(states, goals, rng),
                Some(t) => self.greedy_texts(states, goals, t),
            }
        };
        for (a, &e) in out.iter_mut().zip(&explore) {
            if e {
                *a = rng.random_range(0..num_actions);
            }
        }
        out
    }

    /// One gradient step on `batch`.
    pub fn update(&mut self, batch: &Batch, rng: &mut ChaCha8Rng) -> UpdateStats {
        self.update_weighted(batch, None, rng).0
    }

    /// One gradient step on `batch`, each tuple's Huber loss scaled by its
    /// importance weight when `weights` are given (prioritized replay,
    /// [`super::per`]); returns the statistics and, with weights, every
    /// tuple's |Q(s, a) − y| for its new priority.
    pub fn update_weighted(
        &mut self,
        batch: &Batch,
        weights: Option<&[f32]>,
        rng: &mut ChaCha8Rng,
    ) -> (UpdateStats, Vec<f32>) {
        if let Some(w) = weights {
            assert_eq!(w.len(), batch.len(), "one weight per tuple");
        }
        let DeviceBatch { states: s, next_states: s2, actions: a, rewards: r, terminated: done, extra } =
            upload_batch(batch, &[weights.unwrap_or(&[])], self.device);
        let [w]: [Tensor; 1] = extra.try_into().expect("the weights");
        let goals: Prepared = self.online.encoder().prepare(&batch.goals, rng);
        // one online encoder pass serves Q(s, ·) (with gradient) and the argmax at s′
        let g = self.online.encoder().forward(&goals, true);
        let y = tch::no_grad(|| {
            let qn_on = self.online.forward_embedded(&s2, &g.detach(), false);
            let g_tg = self.target_goals(&goals);
            let qn_tg = self.target.forward_embedded(&s2, &g_tg, false);
            double_dqn_target(&r, &done, &qn_on, &qn_tg, self.cfg.gamma, self.cfg.clip())
        });
        let q = self.online.forward_embedded(&s, &g, true).gather(1, &a, false).squeeze_dim(1);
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
        let td = match weights {
            None => Vec::new(),
            Some(_) => Vec::<f32>::try_from((q.detach() - &y).abs()).expect("f32 TD errors"),
        };
        let stats = UpdateStats {
            loss: loss.double_value(&[]),
            q_mean: q.mean(Kind::Float).double_value(&[]),
            target_mean: y.mean(Kind::Float).double_value(&[]),
        };
        (stats, td)
    }

    /// Sets Adam's learning rate.
    pub fn set_lr(&mut self, lr: f64) {
        self.opt.set_lr(lr);
    }

    /// The beginning of a cycle: Polyak target update and ε decay.
    pub fn start_cycle(&mut self) {
        self.polyak_update(self.cfg.polyak);
        self.epsilon = (self.epsilon * self.cfg.eps_decay).max(self.cfg.eps_min);
    }

    /// target ← τ·target + (1 − τ)·online.
    pub fn polyak_update(&mut self, tau: f64) {
        let src = self.online_vs.variables();
        tch::no_grad(|| {
            for (name, mut t) in self.target_vs.variables() {
                let o = &src[&name];
                t.copy_(&(&t * tau + o * (1.0 - tau)));
            }
        });
        self.refresh_target_table();
    }

    /// Writes the online and target weights to `dir/{online,target}.safetensors`
    /// and Adam's moments to `dir/adam.safetensors`, atomically (temporary
    /// file + rename each).
    pub fn save(&self, dir: &std::path::Path) -> Result<(), tch::TchError> {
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

    /// Reads weights and Adam's moments written by [`Self::save`]. A
    /// checkpoint from before the moments were saved (no `adam.safetensors`)
    /// loads with fresh moments.
    pub fn load(&mut self, dir: &std::path::Path) -> Result<(), tch::TchError> {
        self.online_vs.load(dir.join("online.safetensors"))?;
        self.target_vs.load(dir.join("target.safetensors"))?;
        let adam = dir.join("adam.safetensors");
        if adam.exists() {
            self.opt.load(&adam)?;
        }
        self.refresh_target_table();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::encoder::{GoalTexts, GruEncoder};
    use crate::learn::qnet::NetConfig;
    use crate::learn::qnet::QNet;
    use crate::learn::replay::{Label, ReplayBuffer};
    use rand::SeedableRng;

    #[test]
    fn double_dqn_target_by_hand() {
        // Two next-state rows over three actions.
        // row 0: online argmax is action 2; target value there 4.0 → 0 + 0.9·4 = 3.6
        // row 1: online argmax is action 0; target value there 20 → 1 + 0.9·20 = 19 → clipped to 10
        // row 2: terminated: only the reward 1.0 (although target values are large)
        // row 3: online argmax action 1, target −30 → 0.5 − 27 = −26.5 → clipped to −10
        let on = Tensor::from_slice(&[1.0f32, 2.0, 3.0, 9.0, 1.0, 0.0, 5.0, 0.0, 0.0, 0.0, 1.0, 0.0]).view([4, 3]);
        let tg = Tensor::from_slice(&[7.0f32, 7.0, 4.0, 20.0, 0.0, 0.0, 9.0, 9.0, 9.0, 0.0, -30.0, 50.0]).view([4, 3]);
        let r = Tensor::from_slice(&[0.0f32, 1.0, 1.0, 0.5]);
        let done = Tensor::from_slice(&[0.0f32, 0.0, 1.0, 0.0]);
        let cfg = DqnConfig::default();
        assert_eq!(cfg.clip(), (-10.000000000000002, 10.000000000000002));
        let y = Vec::<f32>::try_from(double_dqn_target(&r, &done, &on, &tg, 0.9, cfg.clip())).unwrap();
        let want = [3.6f32, 10.0, 1.0, -10.0];
        for (a, b) in y.iter().zip(want) {
            assert!((a - b).abs() < 1e-5, "{y:?} vs {want:?}");
        }
        // plain DQN would have used max of the target row 0 (7.0): double DQN does not
        assert!((y[0] - 0.9 * 7.0).abs() > 1.0);
    }

    #[test]
    fn config_validation_names_the_field() {
        let bad = DqnConfig { gamma: 1.0, ..DqnConfig::default() };
        assert!(bad.validate().unwrap_err().contains("dqn.gamma"));
        let bad = DqnConfig { eps_decay: 1.5, ..DqnConfig::default() };
        assert!(bad.validate().unwrap_err().contains("dqn.eps_decay"));
        DqnConfig::default().validate().unwrap();
    }

    fn agent(seed: i64) -> Agent {
        tch::manual_seed(seed);
        let goals = GoalTexts::new(vec![vec!["go left".into()], vec!["go right".into()]]).unwrap();
        let cfg =
            NetConfig { pair: vec![16, 16], head: vec![16], gru_hidden: 16, word_embed: 8, ..NetConfig::default() };
        Agent::new(DqnConfig { lr: 3e-3, batch_size: 32, ..DqnConfig::default() }, |p| {
            let enc = GruEncoder::new(&(p / "enc"), &goals, cfg.word_embed, cfg.gru_hidden);
            QNet::new(&(p / "q"), 2, &cfg, Box::new(enc))
        })
        .unwrap()
    }

    /// A one-step bandit: goal 0 rewards action 3, goal 1 rewards action 12;
    /// every step is terminal; the objects are told apart by a marker feature. The loss falls and the greedy policy learns it.
    #[test]
    fn learns_a_goal_conditioned_bandit_and_is_seeded() {
        let mut buf = ReplayBuffer::new(10_000, 4).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        for _ in 0..400 {
            // object 0 is marked 1 in its first feature, object 1 is marked −1
            let s: Vec<f32> = vec![1.0, rng.random_range(-1.0..1.0), -1.0, rng.random_range(-1.0..1.0)];
            let a: u32 = rng.random_range(0..16);
            let labels = [
                Label { goal: 0, reward: (a == 3) as u8 as f32, terminated: true },
                Label { goal: 1, reward: (a == 12) as u8 as f32, terminated: true },
            ];
            buf.push_step(&s, a, &s, false, &labels).unwrap();
        }
        // `moved`: through `to_device` (to the CPU, the device here) first
        let run = |seed, moved: bool| {
            let mut ag = agent(seed);
            if moved {
                ag.to_device(tch::Device::Cpu);
            }
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            let mut losses = Vec::new();
            for i in 0..300 {
                let b = buf.sample(32, &mut rng).unwrap();
                losses.push(ag.update(&b, &mut rng).loss);
                if i % 50 == 0 {
                    ag.start_cycle();
                }
            }
            (ag, losses)
        };
        let (ag, losses) = run(3, false);
        let first: f64 = losses[..20].iter().sum::<f64>() / 20.0;
        let last: f64 = losses[losses.len() - 20..].iter().sum::<f64>() / 20.0;
        assert!(last < first * 0.5, "loss {first} -> {last}");
        let s = [1.0f32, -0.2, -1.0, 0.0, 1.0, 0.5, -1.0, 0.3];
        assert_eq!(ag.greedy(&s, &[0, 1], &mut rng), vec![3, 12]);
        assert!(ag.epsilon < 1.0 && ag.epsilon >= 0.1);
        // same seeds → bit-identical losses, for a learner moved to its device too
        let (moved, moved_losses) = run(3, true);
        assert_eq!(moved.device(), tch::Device::Cpu);
        assert_eq!(losses, moved_losses);
    }

    #[test]
    fn unit_weights_give_the_plain_update_and_td_errors_match_the_target() {
        let mut buf = ReplayBuffer::new(100, 4).unwrap();
        for a in 0..20u32 {
            let s = [1.0, a as f32 / 20.0, -1.0, 0.0];
            buf.push_step(
                &s,
                a % 16,
                &s,
                false,
                &[Label { goal: a % 2, reward: (a % 3 == 0) as u8 as f32, terminated: a % 4 == 0 }],
            )
            .unwrap();
        }
        let b = buf.sample(16, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
        let (mut x, mut y) = (agent(9), agent(9));
        let plain = x.update(&b, &mut ChaCha8Rng::seed_from_u64(1));
        let (weighted, td) = y.update_weighted(&b, Some(&[1.0; 16]), &mut ChaCha8Rng::seed_from_u64(1));
        assert!((plain.loss - weighted.loss).abs() < 1e-7, "{} vs {}", plain.loss, weighted.loss);
        assert_eq!(td.len(), 16);
        // with |δ| ≤ δ_Huber everywhere, the Huber loss is the mean of δ²/2
        if td.iter().all(|&d| d <= 1.0) {
            let half_sq = td.iter().map(|&d| 0.5 * (d as f64).powi(2)).sum::<f64>() / 16.0;
            assert!((half_sq - weighted.loss).abs() < 1e-6, "{half_sq} vs {}", weighted.loss);
        }
        // zero weights: zero gradients, and Adam leaves the weights as they were
        let mut z = agent(9);
        let name = z.online_vs.variables().keys().next().unwrap().clone();
        let w = |z: &Agent| Vec::<f32>::try_from(z.online_vs.variables()[&name].flatten(0, -1)).unwrap();
        let before = w(&z);
        let (zs, _) = z.update_weighted(&b, Some(&[0.0; 16]), &mut ChaCha8Rng::seed_from_u64(1));
        assert_eq!(zs.loss, 0.0);
        assert_eq!(w(&z), before);
    }

    #[test]
    fn the_learning_rate_follows_its_schedule() {
        let c = DqnConfig { lr: 1e-3, lr_schedule: vec![(300, 2e-4), (600, 5e-5)], ..DqnConfig::default() };
        assert!(c.validate().is_ok());
        let at: Vec<f64> = [0, 299, 300, 599, 600, 10_000].iter().map(|&k| c.lr_at(k)).collect();
        assert_eq!(at, vec![1e-3, 1e-3, 2e-4, 2e-4, 5e-5, 5e-5]);
        let bad = DqnConfig { lr_schedule: vec![(300, 2e-4), (300, 1e-4)], ..DqnConfig::default() };
        assert!(bad.validate().unwrap_err().contains("dqn.lr_schedule[1] = [300, 0.0001]: cycles must increase"));
        let bad = DqnConfig { lr_schedule: vec![(3, 0.0)], ..DqnConfig::default() };
        assert!(bad.validate().unwrap_err().contains("must be positive"));
        let t: DqnConfig = toml::from_str("lr = 1e-3\nlr_schedule = [[300, 2e-4]]").unwrap();
        assert_eq!(t.lr_at(301), 2e-4);
    }

    #[test]
    fn cached_target_embeddings_equal_the_target_encoder() {
        let mut ag = agent(4);
        ag.polyak_update(0.0); // target := online, refreshes the cache
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let p = ag.target.encoder().prepare(&[1, 0, 1], &mut rng);
        let direct = ag.target.encoder().forward(&p, false);
        let cached = ag.target_goals(&p);
        assert!(ag.target_table.numel() > 0);
        assert!((direct - cached).abs().max().double_value(&[]) < 1e-6);
    }

    #[test]
    fn polyak_moves_the_target_by_one_minus_tau() {
        let mut ag = agent(5);
        let name = ag.online_vs.variables().keys().next().unwrap().clone();
        tch::no_grad(|| {
            let mut o = ag.online_vs.variables()[&name].shallow_clone();
            let mut t = ag.target_vs.variables()[&name].shallow_clone();
            o.copy_(&o.ones_like());
            t.copy_(&t.zeros_like());
        });
        ag.polyak_update(0.95);
        let t = ag.target_vs.variables()[&name].mean(Kind::Float).double_value(&[]);
        assert!((t - 0.05).abs() < 1e-6, "{t}");
    }

    #[test]
    fn save_and_load_restore_the_weights() {
        let dir = std::env::temp_dir().join(format!("hal-agent-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let a = agent(7);
        a.save(&dir).unwrap();
        let mut b = agent(8);
        b.load(&dir).unwrap();
        for (n, t) in a.online_vs.variables() {
            assert!(t.equal(&b.online_vs.variables()[&n]), "{n}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
