//! Learning the low-level, instruction-following policy π_l(a | s, g)
//! (feature `learn`, tch on libtorch 2.13): paper Section 4.2, 5.1 and
//! Appendices E–G.
//!
//! | module | what | paper |
//! |---|---|---|
//! | [`replay`] | ring replay buffer, compact, atomic save/load | App. F |
//! | [`pixels`] | the image setting's replay: byte frames, shared next frames, a byte bound | App. D, F |
//! | [`hir`] | hindsight instruction relabeling | Alg. 1, Alg. 3 |
//! | [`ddqn`] | double DQN: target, Huber, Adam, Polyak, ε-greedy | §4.3, App. F |
//! | [`encoder`] | instruction encoders: GRU, one-hot bins, bag of words, frozen latents | App. E, G |
//! | [`autoencoder`] | the non-compositional Seq2Seq auto-encoder | App. G.2 |
//! | [`qnet`] | goal-conditioned self-attention UVFA | App. E |
//! | [`convnet`] | the image Q-network: FiLM convolutions, the factorized 800-action head | App. D–E |
//! | [`train`] | cycles/episodes/updates, checkpoints, metrics | Alg. 1, App. F |
//! | [`offpolicy`] | the task learners' step loop: MLP Q-function, double DQN, schedule | Alg. 2, App. C |
//! | [`high`] | HAL's high level, the flat baseline, the frozen low level | §4.3, §5.2, App. C, H.4 |
//! | [`generator`] | the InfoGAN + VQ sentence generator | App. A |
//! | [`sac`] | soft actor-critic over the generator's latents | App. A, Fig. 7 |
//! | [`cli_task`] | `hal train high\|flat`, `hal eval high\|flat` | §5.2 |
//! | [`env`] | the low-level environment as a [`train::GoalEnv`], config, splits | §5.1 |
//! | [`cli`] | `hal train low`, `hal eval low`, `hal train bench` | §5.1 |
//! | [`bench`] | update throughput | — |
//! | [`device`] | `--device cpu\|cuda\|auto`: moving a built learner, one copy per minibatch | — |
//!
//! Learners are built on the CPU and run there unless `--device` moves them
//! ([`device`]); the random numbers come from ChaCha8 streams derived from
//! the run's seed, and libtorch's own generator (weight initialisation) is
//! seeded with it too, so a run on the CPU is reproducible bit for bit.
//!
//! ```no_run
//! use hal::learn::{hir::{EpisodeStep, Relabel, store_episode}, replay::ReplayBuffer};
//! use rand::SeedableRng;
//! let mut buffer = ReplayBuffer::new(2_000_000, 65).unwrap();
//! let episode: Vec<EpisodeStep> = Vec::new(); // recorded from an environment
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
//! store_episode(&mut buffer, &episode, &Relabel::default(), 0.9, &mut rng).unwrap();
//! ```

pub mod adam;
pub mod autoencoder;
pub mod bench;
pub mod cli;
pub mod cli_crafting;
pub mod cli_task;
pub mod convnet;
pub mod crafting;
pub mod ddqn;
pub mod device;
pub mod encoder;
pub mod env;
pub mod generator;
pub mod grounded;
pub mod high;
pub mod hir;
pub mod offpolicy;
pub mod per;
pub mod pixels;
pub mod qnet;
pub mod replay;
pub mod sac;
pub mod train;

use encoder::{BowEncoder, EncoderKind, GoalTexts, GruEncoder, InstructionEncoder, LatentEncoder, OneHotEncoder};
use qnet::{NetConfig, QNet};

/// Builds the Q-network with the encoder `kind` under `p`. `latents` (from
/// [`autoencoder::train`]) is required for [`EncoderKind::Autoencoder`].
///
/// # Panics
/// With `Autoencoder` and no latents, or zero one-hot bins: callers check
/// both when they read the configuration.
pub fn build_qnet(
    p: &tch::nn::Path,
    features: usize,
    net: &NetConfig,
    kind: EncoderKind,
    goals: &GoalTexts,
    latents: Option<&tch::Tensor>,
) -> QNet {
    QNet::new(&(p / "q"), features, net, build_encoder(p, net, kind, goals, latents))
}

/// Builds the instruction encoder `kind` under `p / "encoder"` (see [`build_qnet`]).
///
/// # Panics
/// As [`build_qnet`].
pub fn build_encoder(
    p: &tch::nn::Path,
    net: &NetConfig,
    kind: EncoderKind,
    goals: &GoalTexts,
    latents: Option<&tch::Tensor>,
) -> Box<dyn InstructionEncoder> {
    let e = p / "encoder";
    match kind {
        EncoderKind::Language => Box::new(
            GruEncoder::new(&e, goals, net.word_embed, net.gru_hidden).with_dropout(net.word_dropout, net.gru_dropout),
        ),
        EncoderKind::OneHot { bins } => {
            Box::new(OneHotEncoder::new(&e, goals.len(), bins, net.mlp_hidden).expect("bins checked by the caller"))
        }
        EncoderKind::Bow => Box::new(BowEncoder::new(&e, goals, net.mlp_hidden)),
        EncoderKind::Autoencoder => {
            Box::new(LatentEncoder::new(&e, goals, latents.expect("autoencoder latents given by the caller")))
        }
    }
}
