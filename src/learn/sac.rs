//! Soft actor-critic over the sentence generator's latent space: the
//! continuous high level of the paper's App. A and Fig. 7.
//!
//! **The action.** A point a ∈ [−1, 1]^(noise + code) (10 numbers for the
//! paper's generator) becomes the generator's latent z̃ = (s·a_z, a_c): the
//! code dimensions as they are (c ~ U[−1, 1] in the generator's training),
//! the noise dimensions scaled by `noise_scale` (z ~ N(0, I) there; the
//! default 1 keeps them in the central ±1σ where the generator saw most of
//! its latents). [`SentenceEnv`] decodes z̃ into a sentence
//! ([`Decoder::decode`], greedy), parses it with the grammar and, when the
//! program is one of the low level's meanings, hands that meaning to the
//! frozen low level for T′ steps.
//!
//! **The generator must write the low level's instructions**: it is trained
//! on the family of the low level's configuration (the diverse low level's
//! `clevr_diverse_colors`, not `clevr_diverse`, whose texts name the looked-for
//! object's shape and so are none of its meanings). [`SentenceEnv::new`]
//! refuses a generator whose family shares no meaning with the low level's set.
//!
//! **A sentence that names no instruction is not an error.** When the grammar
//! rejects the sentence, or its program is not a meaning of the low level's
//! instruction set, the low level receives no goal: no push happens, the
//! world stays as it is, and the step counts towards the episode's 100 and
//! costs the task's reward of the unchanged state
//! ([`HighLevelEnv::pass`]). The agent learns to avoid such latents the way
//! it learns anything else: they cost reward. The low level reads the
//! meaning's canonical text, as under the discrete high level, not the
//! generated words: two sentences with one program are one goal.
//!
//! **The learner** ([`Sac`], Haarnoja et al. 2018): a tanh-squashed Gaussian
//! policy (an MLP from the state to the mean and log σ, log σ clamped to
//! [−5, 2]); twin Q-networks over (s, a) whose minimum forms the target
//! r + γ(1 − terminated)(min Q̄(s′, a′) − α log π(a′|s′)), with Polyak-averaged
//! target copies; the entropy temperature α tuned so that the policy's
//! entropy tracks a target (−dim(a), the usual choice); Adam for all three
//! ([`super::adam`], moments in the checkpoint). Replay is uniform: the paper
//! found prioritized replay hurt SAC. Before `learning_starts` episodes the
//! actions are uniform on [−1, 1]^dim. As the discrete high level, a
//! transition is one high-level step (γ, not γ^T′).
//!
//! **Randomness.** Every episode draws from its own ChaCha8 stream (seed,
//! episode): the warm-up actions, the policy's noise when acting and the
//! reparameterisation noise of that episode's updates. Checkpoints are taken
//! at episode boundaries and hold the networks, α, Adam's moments, the replay
//! buffer and its actions, so a resumed run continues bit for bit.

use super::adam::Adam;
use super::device::upload;
use super::encoder::BUILD_DEVICE;
use super::generator::{Decoder, Sentence};
use super::high::FrozenLow;
use super::offpolicy::{summarize, EpisodeResult, Mlp, QFunction, TaskRunState, TaskSchedule};
use super::replay::{Label, ReplayBuffer};
use super::train::{cycle_rng, standard_normals, TrainError};
use crate::env::high::{HighLevelEnv, LowPolicy, PushTaskEnv, TaskEnv, TaskStep};
use crate::env::EnvError;
use crate::family::InstructionSet;
use crate::scene::Scene;
use crate::task::Task;
use hal_kinematic::KinematicBackend;
use hal_physics::Backend;
use hal_rapier::RapierBackend;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::{nn, Device, Kind, Tensor};

/// SAC's hyper-parameters (the `[sac]` table of a high-level configuration).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SacConfig {
    /// hidden widths of the policy and of each Q-network
    pub hidden: Vec<i64>,
    /// learning rate of the policy
    pub lr_actor: f64,
    /// learning rate of the Q-networks
    pub lr_critic: f64,
    /// learning rate of log α
    pub lr_alpha: f64,
    /// discount per high-level step
    pub gamma: f64,
    /// Polyak rate of the target Q-networks: Q̄ ← (1 − τ)·Q̄ + τ·Q after every update
    pub tau: f64,
    /// minibatch size
    pub batch_size: usize,
    /// α before any tuning
    pub init_alpha: f64,
    /// target entropy of the policy; 0 means −dim(a)
    pub target_entropy: f64,
    /// gradient-norm clip of every network (0: none)
    pub grad_clip_norm: f64,
    /// scale of the noise dimensions of the latent (see the module docs)
    pub noise_scale: f64,
}

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig {
            hidden: vec![256, 256],
            lr_actor: 3e-4,
            lr_critic: 3e-4,
            lr_alpha: 3e-4,
            gamma: 0.9,
            tau: 0.005,
            batch_size: 256,
            init_alpha: 0.1,
            target_entropy: 0.0,
            grad_clip_norm: 10.0,
            noise_scale: 1.0,
        }
    }
}

impl SacConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), String> {
        if self.hidden.is_empty() || self.hidden.iter().any(|&h| h < 1) {
            return Err(format!("sac.hidden = {:?} must be one or more positive widths", self.hidden));
        }
        for (k, v) in
            [("sac.lr_actor", self.lr_actor), ("sac.lr_critic", self.lr_critic), ("sac.lr_alpha", self.lr_alpha)]
        {
            if !(v > 0.0 && v.is_finite()) {
                return Err(format!("{k} = {v} must be positive"));
            }
        }
        if !(0.0..1.0).contains(&self.gamma) {
            return Err(format!("sac.gamma = {} must be in [0, 1)", self.gamma));
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return Err(format!("sac.tau = {} must be in (0, 1]", self.tau));
        }
        if self.batch_size == 0 {
            return Err("sac.batch_size must be at least 1".into());
        }
        if !(self.init_alpha > 0.0 && self.init_alpha.is_finite()) {
            return Err(format!("sac.init_alpha = {} must be positive", self.init_alpha));
        }
        if !self.target_entropy.is_finite() {
            return Err(format!("sac.target_entropy = {} must be a number", self.target_entropy));
        }
        if self.grad_clip_norm < 0.0 {
            return Err(format!("sac.grad_clip_norm = {} must be 0 (off) or positive", self.grad_clip_norm));
        }
        if !(self.noise_scale > 0.0 && self.noise_scale.is_finite()) {
            return Err(format!("sac.noise_scale = {} must be positive", self.noise_scale));
        }
        Ok(())
    }
}

/// A minibatch of continuous-action transitions.
#[derive(Debug, Clone, PartialEq)]
pub struct SacBatch {
    /// `[B × width]` states
    pub states: Vec<f32>,
    /// `[B × dim]` actions in [−1, 1]
    pub actions: Vec<f32>,
    /// rewards
    pub rewards: Vec<f32>,
    /// `[B × width]` next states
    pub next_states: Vec<f32>,
    /// 1.0 where the next state is terminal (no bootstrap)
    pub terminated: Vec<f32>,
}

impl SacBatch {
    /// Number of tuples.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }
}

/// What one update measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SacUpdate {
    /// ½(MSE of Q₁ + MSE of Q₂) against the soft target
    pub critic_loss: f64,
    /// E[α log π(ã|s) − min Q(s, ã)]
    pub actor_loss: f64,
    /// α after the update
    pub alpha: f64,
    /// −E[log π(ã|s)] of the batch (the policy's entropy estimate)
    pub entropy: f64,
    /// mean Q₁(s, a) of the batch
    pub q_mean: f64,
}

/// log(1 − tanh(u)²), computed stably: 2(log 2 − u − softplus(−2u)).
fn log_squash_derivative(u: &Tensor) -> Tensor {
    (std::f64::consts::LN_2 - u - (u * -2.0).softplus()) * 2.0
}

/// log π(a|s) of the tanh-squashed Gaussian with pre-squash sample
/// u = μ + σ·ε: Σᵢ [log N(εᵢ) − log σᵢ − log(1 − tanh(uᵢ)²)], one per row.
pub fn tanh_gaussian_log_prob(eps: &Tensor, log_std: &Tensor, u: &Tensor) -> Tensor {
    let half_log_2pi = 0.5 * (std::f64::consts::TAU).ln();
    let gauss = eps.pow_tensor_scalar(2) * -0.5 - log_std - half_log_2pi;
    (gauss - log_squash_derivative(u)).sum_dim_intlist(-1i64, false, Kind::Float)
}

/// The soft actor-critic learner over states of `width` numbers and actions of `dim`.
pub struct Sac {
    cfg: SacConfig,
    dim: i64,
    actor_vs: nn::VarStore,
    actor: Mlp,
    critic_vs: nn::VarStore,
    q1: Mlp,
    q2: Mlp,
    target_vs: nn::VarStore,
    q1_target: Mlp,
    q2_target: Mlp,
    alpha_vs: nn::VarStore,
    log_alpha: Tensor,
    opt_actor: Adam,
    opt_critic: Adam,
    opt_alpha: Adam,
    /// updates done
    pub updates: u64,
    device: Device,
}

impl std::fmt::Debug for Sac {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sac").field("dim", &self.dim).field("updates", &self.updates).finish()
    }
}

const LOG_STD_MIN: f64 = -5.0;
const LOG_STD_MAX: f64 = 2.0;

impl Sac {
    /// A fresh learner (weights from libtorch's generator: seed it first).
    pub fn new(cfg: SacConfig, width: i64, dim: i64) -> Result<Sac, TrainError> {
        cfg.validate().map_err(TrainError::Config)?;
        let actor_vs = nn::VarStore::new(BUILD_DEVICE);
        let actor = Mlp::new(&(actor_vs.root() / "pi"), width, &cfg.hidden, 2 * dim);
        let critic_vs = nn::VarStore::new(BUILD_DEVICE);
        let q1 = Mlp::new(&(critic_vs.root() / "q1"), width + dim, &cfg.hidden, 1);
        let q2 = Mlp::new(&(critic_vs.root() / "q2"), width + dim, &cfg.hidden, 1);
        let mut target_vs = nn::VarStore::new(BUILD_DEVICE);
        let q1_target = Mlp::new(&(target_vs.root() / "q1"), width + dim, &cfg.hidden, 1);
        let q2_target = Mlp::new(&(target_vs.root() / "q2"), width + dim, &cfg.hidden, 1);
        target_vs.copy(&critic_vs)?;
        target_vs.freeze();
        let alpha_vs = nn::VarStore::new(BUILD_DEVICE);
        let log_alpha = alpha_vs.root().var("log_alpha", &[1], nn::Init::Const(cfg.init_alpha.ln()));
        let opt_actor = Adam::new(&actor_vs, cfg.lr_actor);
        let opt_critic = Adam::new(&critic_vs, cfg.lr_critic);
        let opt_alpha = Adam::new(&alpha_vs, cfg.lr_alpha);
        Ok(Sac {
            cfg,
            dim,
            actor_vs,
            actor,
            critic_vs,
            q1,
            q2,
            target_vs,
            q1_target,
            q2_target,
            alpha_vs,
            log_alpha,
            opt_actor,
            opt_critic,
            opt_alpha,
            updates: 0,
            device: BUILD_DEVICE,
        })
    }

    /// Moves the networks, α and the optimisers' moments to `device` ([`super::device`]).
    pub fn to_device(&mut self, device: Device) {
        for vs in [&mut self.actor_vs, &mut self.critic_vs, &mut self.target_vs, &mut self.alpha_vs] {
            vs.set_device(device);
        }
        for opt in [&mut self.opt_actor, &mut self.opt_critic, &mut self.opt_alpha] {
            opt.to_device(device);
        }
        self.device = device;
    }

    /// Where the networks run.
    pub fn device(&self) -> Device {
        self.device
    }

    /// The configuration.
    pub fn config(&self) -> &SacConfig {
        &self.cfg
    }

    /// Action dimensions.
    pub fn dim(&self) -> usize {
        self.dim as usize
    }

    /// The entropy temperature α.
    pub fn alpha(&self) -> f64 {
        self.log_alpha.exp().double_value(&[0])
    }

    fn target_entropy(&self) -> f64 {
        if self.cfg.target_entropy == 0.0 {
            -(self.dim as f64)
        } else {
            self.cfg.target_entropy
        }
    }

    /// (μ, log σ) of states `[B, width]`.
    fn gaussian(&self, s: &Tensor) -> (Tensor, Tensor) {
        let out = self.actor.forward(s);
        let mu = out.narrow(1, 0, self.dim);
        let log_std = out.narrow(1, self.dim, self.dim).clamp(LOG_STD_MIN, LOG_STD_MAX);
        (mu, log_std)
    }

    /// A reparameterised sample a = tanh(μ + σ·ε) and its log π, for noise `eps` `[B, dim]`.
    fn sample(&self, s: &Tensor, eps: &Tensor) -> (Tensor, Tensor) {
        let (mu, log_std) = self.gaussian(s);
        let u = &mu + log_std.exp() * eps;
        let logp = tanh_gaussian_log_prob(eps, &log_std, &u);
        (u.tanh(), logp)
    }

    fn noise(&self, rows: usize, rng: &mut ChaCha8Rng) -> Tensor {
        Tensor::from_slice(&standard_normals(rng, rows * self.dim as usize))
            .to_device(self.device)
            .view([rows as i64, self.dim])
    }

    /// The action for one state: a sample of π, or with `deterministic` its
    /// mode's image tanh(μ) (evaluations).
    pub fn act(&self, state: &[f32], deterministic: bool, rng: &mut ChaCha8Rng) -> Vec<f32> {
        let s = Tensor::from_slice(state).to_device(self.device).view([1, -1]);
        let a = tch::no_grad(|| {
            if deterministic {
                self.gaussian(&s).0.tanh()
            } else {
                let eps = self.noise(1, rng);
                self.sample(&s, &eps).0
            }
        });
        Vec::<f32>::try_from(a.view([-1])).expect("f32 actions")
    }

    /// Q₁ and Q₂ of states and actions, `[B]` each.
    pub fn q_values(&self, s: &Tensor, a: &Tensor) -> (Tensor, Tensor) {
        let sa = Tensor::cat(&[s, a], 1);
        (self.q1.forward(&sa).view([-1]), self.q2.forward(&sa).view([-1]))
    }

    /// One update of the Q-networks, the policy and α on `b`, with the
    /// reparameterisation noise drawn from `rng`; then the targets move by τ.
    pub fn update(&mut self, b: &SacBatch, rng: &mut ChaCha8Rng) -> SacUpdate {
        let n = b.len() as i64;
        let noise = b.len() * self.dim as usize;
        let (eps_next, eps_now) = (standard_normals(rng, noise), standard_normals(rng, noise));
        let parts =
            [&b.states[..], &b.actions[..], &b.rewards[..], &b.terminated[..], &b.next_states[..], &eps_next, &eps_now];
        let [s, a, r, done, s2, eps_next, eps_now]: [Tensor; 7] =
            upload(&parts, self.device).try_into().expect("seven parts");
        let (s, a, s2) = (s.view([n, -1]), a.view([n, self.dim]), s2.view([n, -1]));
        let (eps_next, eps_now) = (eps_next.view([n, self.dim]), eps_now.view([n, self.dim]));
        let alpha = self.log_alpha.exp().detach();
        // the critics against the soft target of the twin minimum
        let y = tch::no_grad(|| {
            let (a2, logp2) = self.sample(&s2, &eps_next);
            let sa2 = Tensor::cat(&[&s2, &a2], 1);
            let q_next = self.q1_target.forward(&sa2).view([-1]).minimum(&self.q2_target.forward(&sa2).view([-1]));
            &r + (1.0 - &done) * self.cfg.gamma * (q_next - &alpha * logp2)
        });
        let (q1, q2) = self.q_values(&s, &a);
        let critic_loss = (q1.mse_loss(&y, tch::Reduction::Mean) + q2.mse_loss(&y, tch::Reduction::Mean)) * 0.5;
        self.opt_critic.zero_grad();
        critic_loss.backward();
        if self.cfg.grad_clip_norm > 0.0 {
            self.opt_critic.clip_grad_norm(self.cfg.grad_clip_norm);
        }
        self.opt_critic.step();
        // the policy against the critics it was just given
        let (a_new, logp) = self.sample(&s, &eps_now);
        let (p1, p2) = self.q_values(&s, &a_new);
        let actor_loss = (&alpha * &logp - p1.minimum(&p2)).mean(Kind::Float);
        self.opt_actor.zero_grad();
        actor_loss.backward();
        if self.cfg.grad_clip_norm > 0.0 {
            self.opt_actor.clip_grad_norm(self.cfg.grad_clip_norm);
        }
        self.opt_actor.step();
        // α towards the target entropy
        let logp = logp.detach();
        let alpha_loss = -(&self.log_alpha * (&logp + self.target_entropy())).mean(Kind::Float);
        self.opt_alpha.zero_grad();
        alpha_loss.backward();
        self.opt_alpha.step();
        self.soft_update();
        self.updates += 1;
        SacUpdate {
            critic_loss: critic_loss.double_value(&[]),
            actor_loss: actor_loss.double_value(&[]),
            alpha: self.alpha(),
            entropy: -logp.mean(Kind::Float).double_value(&[]),
            q_mean: q1.mean(Kind::Float).double_value(&[]),
        }
    }

    /// Q̄ ← (1 − τ)·Q̄ + τ·Q.
    fn soft_update(&mut self) {
        let tau = self.cfg.tau;
        let src = self.critic_vs.variables();
        tch::no_grad(|| {
            for (name, mut t) in self.target_vs.variables() {
                t.copy_(&(&t * (1.0 - tau) + &src[&name] * tau));
            }
        });
    }

    /// Writes the networks, α and the optimisers' moments into `dir`.
    pub fn save(&self, dir: &Path) -> Result<(), tch::TchError> {
        self.actor_vs.save(dir.join("actor.safetensors"))?;
        self.critic_vs.save(dir.join("critic.safetensors"))?;
        self.target_vs.save(dir.join("critic_target.safetensors"))?;
        self.alpha_vs.save(dir.join("alpha.safetensors"))?;
        self.opt_actor.save(&dir.join("adam_actor.safetensors"))?;
        self.opt_critic.save(&dir.join("adam_critic.safetensors"))?;
        self.opt_alpha.save(&dir.join("adam_alpha.safetensors"))
    }

    /// Reads what [`Self::save`] wrote.
    pub fn load(&mut self, dir: &Path) -> Result<(), tch::TchError> {
        self.actor_vs.load(dir.join("actor.safetensors"))?;
        self.critic_vs.load(dir.join("critic.safetensors"))?;
        self.target_vs.load(dir.join("critic_target.safetensors"))?;
        self.alpha_vs.load(dir.join("alpha.safetensors"))?;
        self.opt_actor.load(&dir.join("adam_actor.safetensors"))?;
        self.opt_critic.load(&dir.join("adam_critic.safetensors"))?;
        self.opt_alpha.load(&dir.join("adam_alpha.safetensors"))
    }
}

/// The continuous actions of the replay buffer's transitions, by ring slot.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionRing {
    dim: usize,
    rows: Vec<f32>,
}

impl ActionRing {
    const MAGIC: &'static [u8; 8] = b"HALACTS1";

    /// Room for `capacity` actions of `dim` numbers.
    pub fn new(capacity: usize, dim: usize) -> ActionRing {
        ActionRing { dim, rows: vec![0.0; capacity * dim] }
    }

    /// Stores `action` at `slot`.
    pub fn set(&mut self, slot: usize, action: &[f32]) {
        self.rows[slot * self.dim..(slot + 1) * self.dim].copy_from_slice(action);
    }

    /// The actions of `slots`, one row after another.
    pub fn gather(&self, slots: &[usize]) -> Vec<f32> {
        slots.iter().flat_map(|&j| self.rows[j * self.dim..(j + 1) * self.dim].iter().copied()).collect()
    }

    /// Writes the ring to `path`.
    pub fn save(&self, path: &Path) -> Result<(), TrainError> {
        let mut bytes = Vec::with_capacity(24 + self.rows.len() * 4);
        bytes.extend_from_slice(Self::MAGIC);
        bytes.extend_from_slice(&(self.dim as u64).to_le_bytes());
        bytes.extend_from_slice(&((self.rows.len() / self.dim.max(1)) as u64).to_le_bytes());
        for v in &self.rows {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        std::fs::write(path, bytes).map_err(|error| TrainError::Io { path: path.display().to_string(), error })
    }

    /// Reads what [`Self::save`] wrote; the ring must hold `capacity` actions of `dim` numbers.
    pub fn load(path: &Path, capacity: usize, dim: usize) -> Result<ActionRing, TrainError> {
        let bad = |reason: String| TrainError::Checkpoint { path: path.display().to_string(), reason };
        let bytes = std::fs::read(path).map_err(|e| bad(format!("cannot read the actions ({e})")))?;
        if bytes.len() < 24 || &bytes[..8] != Self::MAGIC {
            return Err(bad("not an action file".into()));
        }
        let word = |k: usize| u64::from_le_bytes(bytes[8 + 8 * k..16 + 8 * k].try_into().expect("8 bytes")) as usize;
        let (d, c) = (word(0), word(1));
        if (d, c) != (dim, capacity) {
            return Err(bad(format!(
                "{c} actions of {d} numbers; the run has room for {capacity} actions of {dim} numbers"
            )));
        }
        if bytes.len() != 24 + capacity * dim * 4 {
            return Err(bad(format!("{} bytes, expected {}", bytes.len(), 24 + capacity * dim * 4)));
        }
        let rows = bytes[24..].chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes"))).collect();
        Ok(ActionRing { dim, rows })
    }
}

/// One step of a [`LatentTaskEnv`]: the task step and what the latent said.
#[derive(Debug, Clone, PartialEq)]
pub struct LatentStep {
    /// the high-level step
    pub step: TaskStep,
    /// the generator's latent the action became
    pub latent: Vec<f32>,
    /// the decoded sentence, its program or the grammar's error
    pub sentence: Sentence,
    /// the low level's meaning the program is, if any (the goal it received)
    pub goal: Option<usize>,
}

/// A task environment whose actions are points of [−1, 1]^dim.
pub trait LatentTaskEnv {
    /// Action dimensions.
    fn action_dim(&self) -> usize;
    /// Numbers in a state observation.
    fn state_width(&self) -> usize;
    /// Starts an episode; returns its state.
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError>;
    /// One high-level step.
    fn step(&mut self, action: &[f32]) -> Result<LatentStep, EnvError>;
    /// The task.
    fn task(&self) -> &Task;
    /// The scene now.
    fn scene(&self) -> &Scene;
}

/// The high-level environment with the sentence generator in front: see the module docs.
pub struct SentenceEnv<B: Backend, P: LowPolicy<B>> {
    env: HighLevelEnv<B, P>,
    decoder: Decoder,
    noise_scale: f32,
}

impl<B: Backend, P: LowPolicy<B>> std::fmt::Debug for SentenceEnv<B, P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SentenceEnv").field("decoder", &self.decoder).finish()
    }
}

impl<B: Backend, P: LowPolicy<B>> SentenceEnv<B, P> {
    /// `env` must offer every meaning of its low level's set, in order
    /// ([`HighLevelEnv::new`]), so that a meaning is its action.
    pub fn new(env: HighLevelEnv<B, P>, decoder: Decoder, noise_scale: f64) -> Result<SentenceEnv<B, P>, TrainError> {
        let n = env.low().supervisor().instructions().meanings().len();
        if env.instructions().len() != n || env.instructions().iter().enumerate().any(|(i, &m)| i != m) {
            return Err(TrainError::Config(
                "the generator's high level needs every meaning of the low level's set as its instructions".into(),
            ));
        }
        let low_set = env.low().supervisor().instructions();
        let shared = decoder.set.meanings().iter().filter(|m| low_set.meaning_of(&m.program).is_some()).count();
        if shared == 0 {
            return Err(TrainError::Config(format!(
                "the generator writes the family `{}`, which shares no meaning with the low level's {} \
                 instructions: none of its sentences could name one; train a generator on the low level's \
                 family (`hal train generator --family <the family of the low level's config.toml>`)",
                decoder.config.family,
                low_set.meanings().len()
            )));
        }
        if env.action_mask().is_some() {
            return Err(TrainError::Config(
                "high.mask = \"open\" restricts a discrete choice; the generator's continuous high level has none \
                 (use mask = \"all\")"
                    .into(),
            ));
        }
        Ok(SentenceEnv { env, decoder, noise_scale: noise_scale as f32 })
    }

    /// The high-level environment underneath.
    pub fn high(&self) -> &HighLevelEnv<B, P> {
        &self.env
    }

    /// The generator.
    pub fn decoder(&self) -> &Decoder {
        &self.decoder
    }

    /// The latent of an action.
    pub fn latent(&self, action: &[f32]) -> Vec<f32> {
        latent_of(&self.decoder, self.noise_scale, action)
    }

    /// The latent, sentence and low-level goal of an action.
    pub fn read(&self, action: &[f32]) -> (Vec<f32>, Sentence, Option<usize>) {
        read_action(&self.decoder, self.noise_scale, self.env.low().supervisor().instructions(), action)
    }

    /// The text a recording shows for an action: the sentence, its program
    /// (or the grammar's error) and the latent; with the goal it gives.
    pub fn label(&self, action: &[f32]) -> (Option<usize>, String) {
        label_of(&self.decoder, self.noise_scale, self.env.low().supervisor().instructions(), action)
    }

    /// Runs and records one episode ([`crate::rollout::record_high_episode_with`]):
    /// `act(state)` gives each step's action, the recording shows its label.
    pub fn record_episode(
        &mut self,
        episode: u64,
        seed: u64,
        high_step0: u64,
        mut act: impl FnMut(&[f32]) -> Vec<f32>,
        log: &mut dyn crate::viz::TaskLogger,
    ) -> Result<crate::rollout::TaskEpisode, crate::rollout::TaskRolloutError> {
        let (decoder, scale) = (&self.decoder, self.noise_scale);
        crate::rollout::record_high_episode_with(
            &mut self.env,
            episode,
            seed,
            high_step0,
            |env, state| {
                let (instruction, label) = label_of(decoder, scale, env.low().supervisor().instructions(), &act(state));
                crate::rollout::HighChoice { instruction, label }
            },
            log,
        )
    }
}

fn latent_of(decoder: &Decoder, scale: f32, action: &[f32]) -> Vec<f32> {
    let k = decoder.config.noise as usize;
    action.iter().enumerate().map(|(i, &a)| if i < k { a * scale } else { a }).collect()
}

/// Decodes an action and looks its program up among the meanings of `set`.
fn read_action(
    decoder: &Decoder,
    scale: f32,
    set: &InstructionSet,
    action: &[f32],
) -> (Vec<f32>, Sentence, Option<usize>) {
    let latent = latent_of(decoder, scale, action);
    let t = Tensor::from_slice(&latent).view([1, -1]);
    let sentence = decoder.decode(&t).pop().expect("one latent, one sentence");
    let goal = sentence.program.as_ref().ok().and_then(|p| set.meaning_of(p));
    (latent, sentence, goal)
}

fn label_of(decoder: &Decoder, scale: f32, set: &InstructionSet, action: &[f32]) -> (Option<usize>, String) {
    let (latent, s, goal) = read_action(decoder, scale, set, action);
    let program = match (&s.program, goal) {
        (Ok(p), Some(_)) => format!("program: {p}"),
        (Ok(p), None) => format!("program: {p} (not an instruction of the low level: no goal)"),
        (Err(e), _) => format!("the grammar rejects it (no goal): {}", e.lines().next().unwrap_or_default()),
    };
    let z: Vec<String> = latent.iter().map(|v| format!("{v:+.2}")).collect();
    (goal, format!("{}\n{program}\nlatent: ({})", s.text, z.join(", ")))
}

impl<B: Backend, P: LowPolicy<B>> LatentTaskEnv for SentenceEnv<B, P> {
    fn action_dim(&self) -> usize {
        self.decoder.config.latent() as usize
    }
    fn state_width(&self) -> usize {
        self.env.state_width()
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        self.env.reset(seed)
    }
    fn step(&mut self, action: &[f32]) -> Result<LatentStep, EnvError> {
        if action.len() != self.action_dim() {
            return Err(EnvError::Config(format!(
                "an action of {} numbers; the generator's latent has {}",
                action.len(),
                self.action_dim()
            )));
        }
        let (latent, sentence, goal) = self.read(action);
        let step = match goal {
            Some(m) => self.env.step(m)?,
            None => self.env.pass()?,
        };
        Ok(LatentStep { step, latent, sentence, goal })
    }
    fn task(&self) -> &Task {
        self.env.task()
    }
    fn scene(&self) -> &Scene {
        self.env.scene()
    }
}

/// The generator's high level on either backend, over the learned low level.
#[derive(Debug)]
pub enum AnySentenceEnv {
    /// on the kinematic backend
    Kinematic(Box<SentenceEnv<KinematicBackend, FrozenLow>>),
    /// on rapier
    Rapier(Box<SentenceEnv<RapierBackend, FrozenLow>>),
}

macro_rules! each {
    ($s:expr, $e:ident => $body:expr) => {
        match $s {
            AnySentenceEnv::Kinematic($e) => $body,
            AnySentenceEnv::Rapier($e) => $body,
        }
    };
}

impl LatentTaskEnv for AnySentenceEnv {
    fn action_dim(&self) -> usize {
        each!(self, e => e.action_dim())
    }
    fn state_width(&self) -> usize {
        each!(self, e => e.state_width())
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        each!(self, e => e.reset(seed))
    }
    fn step(&mut self, action: &[f32]) -> Result<LatentStep, EnvError> {
        each!(self, e => e.step(action))
    }
    fn task(&self) -> &Task {
        each!(self, e => LatentTaskEnv::task(&**e))
    }
    fn scene(&self) -> &Scene {
        each!(self, e => LatentTaskEnv::scene(&**e))
    }
}

/// How the sentences of some steps went.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SentenceCount {
    /// steps
    pub steps: u64,
    /// steps whose sentence the grammar parsed
    pub parsed: u64,
    /// steps whose sentence named an instruction of the low level (its goal)
    pub goals: u64,
    /// the distinct goals named
    pub meanings: HashSet<usize>,
}

impl SentenceCount {
    /// Counts one step.
    pub fn add(&mut self, s: &LatentStep) {
        self.steps += 1;
        self.parsed += s.sentence.program.is_ok() as u64;
        if let Some(m) = s.goal {
            self.goals += 1;
            self.meanings.insert(m);
        }
    }

    /// Share of steps that gave the low level a goal.
    pub fn goal_rate(&self) -> f64 {
        self.goals as f64 / self.steps.max(1) as f64
    }
}

/// Runs one episode with `choose(state, rng)` picking the actions.
pub fn run_latent_episode<E: LatentTaskEnv>(
    env: &mut E,
    seed: u64,
    rng: &mut ChaCha8Rng,
    count: &mut SentenceCount,
    mut choose: impl FnMut(&[f32], &mut ChaCha8Rng) -> Vec<f32>,
) -> Result<EpisodeResult, TrainError> {
    let mut state = env.reset(seed).map_err(|e| TrainError::Env(e.to_string()))?;
    let mut r = EpisodeResult::new();
    loop {
        let a = choose(&state, rng);
        let s = env.step(&a).map_err(|e| TrainError::Env(e.to_string()))?;
        count.add(&s);
        r.add(&s.step);
        if s.step.terminated || s.step.truncated {
            return Ok(r);
        }
        state = s.step.state;
    }
}

/// `episodes` episodes of the deterministic policy (tanh μ), from seed `seed` on.
pub fn evaluate_sac<E: LatentTaskEnv>(
    env: &mut E,
    agent: &Sac,
    episodes: u64,
    seed: u64,
) -> Result<(Vec<EpisodeResult>, SentenceCount), TrainError> {
    let mut count = SentenceCount::default();
    let mut rng = cycle_rng(seed, 3, 0);
    let r = (0..episodes)
        .map(|e| run_latent_episode(env, seed.wrapping_add(e), &mut rng, &mut count, |s, g| agent.act(s, true, g)))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((r, count))
}

/// `episodes` episodes of uniform actions on [−1, 1]^dim (random latents).
pub fn evaluate_random_latents<E: LatentTaskEnv>(
    env: &mut E,
    episodes: u64,
    seed: u64,
) -> Result<(Vec<EpisodeResult>, SentenceCount), TrainError> {
    let mut count = SentenceCount::default();
    let mut rng = cycle_rng(seed, 4, 0);
    let dim = env.action_dim();
    let r = (0..episodes)
        .map(|e| run_latent_episode(env, seed.wrapping_add(e), &mut rng, &mut count, |_, g| uniform(dim, g)))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((r, count))
}

fn uniform(dim: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..dim).map(|_| rng.random_range(-1.0f32..=1.0)).collect()
}

/// One metrics row of a SAC run.
#[derive(Debug, Clone, PartialEq)]
pub struct SacMetrics {
    /// row index
    pub row: u64,
    /// episodes so far
    pub episodes: u64,
    /// high-level steps so far
    pub steps: u64,
    /// low-level steps so far
    pub low_steps: u64,
    /// updates so far
    pub updates: u64,
    /// success rate of the row's training episodes
    pub success_rate: f64,
    /// mean return of the row's training episodes
    pub ret: f64,
    /// deterministic-policy evaluation success rate (NaN when none ran)
    pub eval_success_rate: f64,
    /// deterministic-policy evaluation mean return (NaN when none ran)
    pub eval_return: f64,
    /// mean critic loss of the row's updates
    pub critic_loss: f64,
    /// mean actor loss
    pub actor_loss: f64,
    /// α at the end of the row
    pub alpha: f64,
    /// mean entropy estimate
    pub entropy: f64,
    /// mean Q of the batches
    pub q_mean: f64,
    /// share of the row's steps whose sentence named an instruction
    pub goal_rate: f64,
    /// distinct instructions named in the row
    pub meanings: usize,
    /// transitions held
    pub buffer_len: usize,
    /// seconds of training so far
    pub wall_s: f64,
    /// high-level steps per second in this row
    pub steps_per_s: f64,
}

/// The metrics CSV header of a SAC run (the columns a DQN run has keep their names).
pub const SAC_METRICS_HEADER: &str = "row,charts/episodes,charts/steps,charts/low_steps,charts/updates,charts/success_rate,charts/return,charts/eval_success_rate,charts/eval_return,losses/critic,losses/actor,sac/alpha,sac/entropy,losses/q_mean,sentences/goal_rate,sentences/meanings,charts/buffer_len,perf/wall_s,perf/steps_per_s";

impl SacMetrics {
    /// The CSV row.
    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{:.4},{:.3},{:.4},{:.3},{:.6},{:.6},{:.6},{:.4},{:.4},{:.4},{},{},{:.2},{:.1}",
            self.row,
            self.episodes,
            self.steps,
            self.low_steps,
            self.updates,
            self.success_rate,
            self.ret,
            self.eval_success_rate,
            self.eval_return,
            self.critic_loss,
            self.actor_loss,
            self.alpha,
            self.entropy,
            self.q_mean,
            self.goal_rate,
            self.meanings,
            self.buffer_len,
            self.wall_s,
            self.steps_per_s
        )
    }
}

/// A SAC training run over a latent-action environment.
pub struct SacTrainer<E: LatentTaskEnv> {
    /// the environment
    pub env: E,
    /// the learner
    pub agent: Sac,
    /// replay (states, rewards, ends; the actions are in `actions`)
    pub buffer: ReplayBuffer,
    /// the continuous action of every transition
    pub actions: ActionRing,
    /// the schedule
    pub schedule: TaskSchedule,
    /// the run's seed
    pub seed: u64,
    /// progress
    pub state: TaskRunState,
    /// a second environment for evaluations (else the training one)
    pub eval_env: Option<E>,
}

impl<E: LatentTaskEnv> SacTrainer<E> {
    /// A fresh run (seeds libtorch's generator with `seed` for the weights).
    pub fn new(env: E, cfg: SacConfig, schedule: TaskSchedule, seed: u64) -> Result<SacTrainer<E>, TrainError> {
        schedule.validate().map_err(TrainError::Config)?;
        tch::manual_seed(seed as i64);
        let agent = Sac::new(cfg, env.state_width() as i64, env.action_dim() as i64)?;
        let buffer = ReplayBuffer::new(schedule.buffer_capacity, env.state_width())?;
        let actions = ActionRing::new(schedule.buffer_capacity, env.action_dim());
        let state = TaskRunState { episodes: 0, steps: 0, low_steps: 0, updates: 0, rows: 0, wall_s: 0.0 };
        Ok(SacTrainer { env, agent, buffer, actions, schedule, seed, state, eval_env: None })
    }

    /// Whether the step budget is spent.
    pub fn finished(&self) -> bool {
        self.state.steps >= self.schedule.total_steps
    }

    /// Runs one metrics row of episodes; `on_episode` is called after each.
    pub fn run_row(&mut self, mut on_episode: impl FnMut(&EpisodeResult)) -> Result<SacMetrics, TrainError> {
        let t0 = Instant::now();
        let steps0 = self.state.steps;
        let mut results = Vec::new();
        let mut updates: Vec<SacUpdate> = Vec::new();
        let mut count = SentenceCount::default();
        let batch = self.agent.config().batch_size;
        let dim = self.env.action_dim();
        for _ in 0..self.schedule.log_every {
            if self.finished() {
                break;
            }
            let e = self.state.episodes;
            let mut rng = cycle_rng(self.seed, 1, e);
            // the scenes of the discrete high level's episode e
            let env_seed = TaskSchedule::episode_seed(self.seed, e);
            let learning = e >= self.schedule.learning_starts;
            let mut state = self.env.reset(env_seed).map_err(|e| TrainError::Env(e.to_string()))?;
            let mut r = EpisodeResult::new();
            loop {
                let a = if learning { self.agent.act(&state, false, &mut rng) } else { uniform(dim, &mut rng) };
                let s = self.env.step(&a).map_err(|e| TrainError::Env(e.to_string()))?;
                self.store(&state, &a, &s.step)?;
                count.add(&s);
                r.add(&s.step);
                if learning && self.state.steps.is_multiple_of(self.schedule.train_every) && self.buffer.len() >= batch
                {
                    let n = self.buffer.len();
                    let slots: Vec<usize> = (0..batch).map(|_| rng.random_range(0..n)).collect();
                    let b = self.buffer.gather(&slots);
                    let b = SacBatch {
                        states: b.states,
                        actions: self.actions.gather(&slots),
                        rewards: b.rewards,
                        next_states: b.next_states,
                        terminated: b.terminated,
                    };
                    updates.push(self.agent.update(&b, &mut rng));
                }
                if s.step.terminated || s.step.truncated {
                    break;
                }
                state = s.step.state;
            }
            self.state.episodes += 1;
            on_episode(&r);
            results.push(r);
        }
        let (eval_success_rate, eval_return) = if self.schedule.evaluates_after(self.state.rows) {
            let seed = self.schedule.eval_seed(self.seed, self.state.rows);
            let n = self.schedule.eval_episodes;
            let r = match &mut self.eval_env {
                Some(env) => evaluate_sac(env, &self.agent, n, seed)?,
                None => evaluate_sac(&mut self.env, &self.agent, n, seed)?,
            };
            summarize(&r.0)
        } else {
            (f64::NAN, f64::NAN)
        };
        let dt = t0.elapsed().as_secs_f64();
        self.state.wall_s += dt;
        self.state.updates = self.agent.updates;
        let (success_rate, ret) = summarize(&results);
        let mean = |f: fn(&SacUpdate) -> f64| super::train::mean_by(&updates, f);
        let m = SacMetrics {
            row: self.state.rows,
            episodes: self.state.episodes,
            steps: self.state.steps,
            low_steps: self.state.low_steps,
            updates: self.state.updates,
            success_rate,
            ret,
            eval_success_rate,
            eval_return,
            critic_loss: mean(|u| u.critic_loss),
            actor_loss: mean(|u| u.actor_loss),
            alpha: self.agent.alpha(),
            entropy: mean(|u| u.entropy),
            q_mean: mean(|u| u.q_mean),
            goal_rate: count.goal_rate(),
            meanings: count.meanings.len(),
            buffer_len: self.buffer.len(),
            wall_s: self.state.wall_s,
            steps_per_s: (self.state.steps - steps0) as f64 / dt.max(1e-9),
        };
        self.state.rows += 1;
        Ok(m)
    }

    fn store(&mut self, state: &[f32], a: &[f32], s: &TaskStep) -> Result<(), TrainError> {
        self.state.steps += 1;
        self.state.low_steps += u64::from(s.low_steps);
        let label = Label { goal: 0, reward: s.reward, terminated: s.terminated };
        self.buffer.push_step(state, 0, &s.state, s.truncated, &[label])?;
        let slot = self.buffer.last_slots(1)[0];
        self.actions.set(slot, a);
        Ok(())
    }

    /// Writes the learner, the replay buffer with its actions and the
    /// progress to `dir/checkpoint/` atomically.
    pub fn save_checkpoint(&self, dir: &Path) -> Result<(), TrainError> {
        super::train::write_checkpoint(dir, |new| {
            self.agent.save(new)?;
            self.buffer.save(&new.join("replay.bin"))?;
            self.actions.save(&new.join("actions.bin"))?;
            super::train::write_json(&new.join("state.json"), &self.state)
        })
    }

    /// Writes the agent and the progress, not the replay, to
    /// `dir/checkpoint/` atomically (a run directory's `best/`; [`Self::load_agent`] reads it).
    pub fn save_policy(&self, dir: &Path) -> Result<(), TrainError> {
        super::train::write_checkpoint(dir, |new| {
            self.agent.save(new)?;
            super::train::write_json(&new.join("state.json"), &self.state)
        })
    }

    /// The checkpoint directory of a run, if one was written.
    pub fn checkpoint_dir(dir: &Path) -> Option<PathBuf> {
        super::train::find_checkpoint(dir)
    }

    /// Restores the learner only (evaluation and recording need no replay).
    pub fn load_agent(&mut self, dir: &Path) -> Result<PathBuf, TrainError> {
        let ck = Self::checkpoint_dir(dir).ok_or_else(|| TrainError::Checkpoint {
            path: dir.display().to_string(),
            reason: "no checkpoint (checkpoint/state.json) in this run directory".into(),
        })?;
        self.agent.load(&ck)?;
        Ok(ck)
    }

    /// Restores the learner, the replay buffer and the progress.
    pub fn load_checkpoint(&mut self, dir: &Path) -> Result<(), TrainError> {
        let ck = self.load_agent(dir)?;
        let sp = ck.join("state.json");
        let text =
            std::fs::read_to_string(&sp).map_err(|error| TrainError::Io { path: sp.display().to_string(), error })?;
        let state: TaskRunState = serde_json::from_str(&text)
            .map_err(|e| TrainError::Checkpoint { path: sp.display().to_string(), reason: e.to_string() })?;
        let buffer = super::train::load_replay(&ck, self.env.state_width())?;
        self.actions = ActionRing::load(&ck.join("actions.bin"), self.schedule.buffer_capacity, self.env.action_dim())?;
        self.agent.updates = state.updates;
        self.buffer = buffer;
        self.state = state;
        Ok(())
    }
}

/// Appends a SAC metrics row, creating the file with its header.
pub fn append_sac_metrics(path: &Path, m: &SacMetrics) -> Result<(), TrainError> {
    super::offpolicy::append_row(path, SAC_METRICS_HEADER, &m.csv())
}

#[cfg(test)]
mod tests;
