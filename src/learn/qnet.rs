//! The state-based low-level Q-network: the goal-conditioned self-attention
//! UVFA of paper Appendix E ("State based low-level policy").
//!
//! For k objects o₁ … o_k (rows of the observation):
//! 1. all k² ordered pairs oᵢ‖oⱼ go through one MLP f₁ → Z = {zᵢⱼ};
//! 2. the instruction embedding g̃ = f₂(g) ([`super::encoder`]) attends over
//!    them: wᵢⱼ = ⟨g̃, zᵢⱼ⟩, softmax over the k² pairs, z̄ = Σ softmax(w)ᵢⱼ zᵢⱼ
//!    (when g̃ and z differ in width a linear map brings g̃ to z's width);
//! 3. each oᵢ‖g̃‖z̄ goes through f₃ → 8 direction values; Q is the k × 8
//!    matrix, flattened to 8k actions in the world's order (object·8 + direction).
//!
//! The network is defined for any k: the same weights serve every number of
//! objects. Widths are configuration ([`NetConfig`]); the reference used
//! 512-256-64 pair layers and 512-512 heads, and a GRU encoder of 32 units
//! over 8-wide word embeddings with dropout 0.5 on both. Our defaults (64-64
//! and 64-64, GRU 64 over 32-wide embeddings, no dropout) are what makes CPU
//! training feasible; `hal train bench` measures both widths.

use super::encoder::{InstructionEncoder, Prepared};
use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

/// Layer widths of the Q-network and its encoders (the `[net]` table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetConfig {
    /// Hidden and output widths of the pair MLP f₁ (the last is the attention width). Units.
    pub pair: Vec<i64>,
    /// Hidden widths of the per-object head f₃ (its output is 8 direction values). Units.
    pub head: Vec<i64>,
    /// Word-embedding width of the GRU encoder. Units.
    pub word_embed: i64,
    /// Hidden units of the GRU encoder (the instruction embedding width). Units.
    pub gru_hidden: i64,
    /// Hidden units per layer of the one-hot and bag-of-words MLPs (paper: 64). Units.
    pub mlp_hidden: i64,
    /// Dropout on the GRU encoder's word embeddings, in training only (reference: 0.5). Probability.
    pub word_dropout: f64,
    /// Dropout on the GRU encoder's output, in training only (reference: 0.5). Probability.
    pub gru_dropout: f64,
}

impl Default for NetConfig {
    fn default() -> NetConfig {
        NetConfig {
            pair: vec![64, 64],
            head: vec![64, 64],
            word_embed: 32,
            gru_hidden: 64,
            mlp_hidden: 64,
            word_dropout: 0.0,
            gru_dropout: 0.0,
        }
    }
}

impl NetConfig {
    /// The reference widths (paper code): pair 512-256-64, head 512-512.
    pub fn reference() -> NetConfig {
        NetConfig { pair: vec![512, 256, 64], head: vec![512, 512], ..NetConfig::default() }
    }

    /// The reference's GRU encoder: word embeddings of 8 with dropout 0.5, a
    /// GRU of 32 units with dropout 0.5 on its output (other widths as `self`).
    pub fn with_reference_gru(self) -> NetConfig {
        NetConfig { word_embed: 8, word_dropout: 0.5, gru_hidden: 32, gru_dropout: 0.5, ..self }
    }
}

/// Directions per object.
pub const DIRECTIONS: i64 = 8;

fn mlp(p: nn::Path, input: i64, widths: &[i64], out: Option<i64>) -> nn::Sequential {
    let mut s = nn::seq();
    let mut d = input;
    for (i, &w) in widths.iter().enumerate() {
        s = s.add(nn::linear(&p / format!("l{i}"), d, w, Default::default())).add_fn(|x| x.relu());
        d = w;
    }
    if let Some(o) = out {
        s = s.add(nn::linear(&p / "out", d, o, Default::default()));
    }
    s
}

/// The Q-network with its instruction encoder.
#[derive(Debug)]
pub struct QNet {
    /// the instruction encoder f₂
    pub encoder: Box<dyn InstructionEncoder>,
    f1: nn::Sequential,
    proj: Option<nn::Linear>,
    f3: nn::Sequential,
    features: i64,
}

impl QNet {
    /// A Q-network over objects of `features` numbers, with `encoder` built
    /// under the same var store path.
    pub fn new(p: &nn::Path, features: usize, cfg: &NetConfig, encoder: Box<dyn InstructionEncoder>) -> QNet {
        let f = features as i64;
        let f1 = mlp(p / "f1", 2 * f, &cfg.pair, None);
        let z = *cfg.pair.last().unwrap_or(&(2 * f));
        let g = encoder.dim();
        let proj = (g != z).then(|| nn::linear(p / "proj", g, z, Default::default()));
        let f3 = mlp(p / "f3", f + g + z, &cfg.head, Some(DIRECTIONS));
        QNet { encoder, f1, proj, f3, features: f }
    }

    /// Q-values `[batch, 8k]` of states `[batch, k·features]` under the
    /// prepared goals.
    pub fn forward(&self, states: &Tensor, goals: &Prepared, train: bool) -> Tensor {
        let g = self.encoder.forward(goals, train);
        self.forward_embedded(states, &g)
    }

    /// [`Self::forward`] with a precomputed goal embedding `[batch, dim]`.
    pub fn forward_embedded(&self, states: &Tensor, g: &Tensor) -> Tensor {
        let b = states.size()[0];
        let o = states.view([b, -1, self.features]);
        let k = o.size()[1];
        // pairs oᵢ‖oⱼ: [B, k, k, 2F]
        let oi = o.unsqueeze(2).expand([b, k, k, self.features], false);
        let oj = o.unsqueeze(1).expand([b, k, k, self.features], false);
        let pairs = Tensor::cat(&[oi, oj], 3).view([b, k * k, 2 * self.features]);
        let z = self.f1.forward(&pairs); // [B, k², Z]
        let q = match &self.proj {
            Some(l) => l.forward(g),
            None => g.shallow_clone(),
        };
        let w = z.matmul(&q.unsqueeze(2)).squeeze_dim(2); // [B, k²]
        let a = w.softmax(1, Kind::Float).unsqueeze(1); // [B, 1, k²]
        let zbar = a.matmul(&z).squeeze_dim(1); // [B, Z]
        let gd = g.size()[1];
        let zd = zbar.size()[1];
        let per =
            Tensor::cat(&[o, g.unsqueeze(1).expand([b, k, gd], false), zbar.unsqueeze(1).expand([b, k, zd], false)], 2);
        self.f3.forward(&per).view([b, k * DIRECTIONS])
    }
}

/// The low level's Q-network over either observation: object rows
/// ([`QNet`], 8 actions an object) or 64 × 64 × 3 frames
/// ([`ConvQNet`](super::convnet::ConvQNet), the 800 grid actions). One
/// double-DQN learner ([`super::ddqn::Agent`]) trains either; a frame
/// travels as a row of 12,288 numbers, its bytes' values 0–255, so that
/// the replay, the relabeling and the acting loop are the state setting's.
#[derive(Debug)]
pub enum LowNet {
    /// over object rows
    Objects(QNet),
    /// over frames
    Image(Box<super::convnet::ConvQNet>),
}

impl From<QNet> for LowNet {
    fn from(q: QNet) -> LowNet {
        LowNet::Objects(q)
    }
}

impl From<super::convnet::ConvQNet> for LowNet {
    fn from(q: super::convnet::ConvQNet) -> LowNet {
        LowNet::Image(Box::new(q))
    }
}

impl LowNet {
    /// The instruction encoder.
    pub fn encoder(&self) -> &dyn InstructionEncoder {
        match self {
            LowNet::Objects(q) => q.encoder.as_ref(),
            LowNet::Image(q) => q.encoder.as_ref(),
        }
    }

    /// The instruction encoder, mutably.
    pub fn encoder_mut(&mut self) -> &mut dyn InstructionEncoder {
        match self {
            LowNet::Objects(q) => q.encoder.as_mut(),
            LowNet::Image(q) => q.encoder.as_mut(),
        }
    }

    /// Q-values `[B, A]` of states `[B, width]` under the prepared goals;
    /// `train` switches dropout and batch norm to training.
    pub fn forward(&self, states: &Tensor, goals: &Prepared, train: bool) -> Tensor {
        let g = self.encoder().forward(goals, train);
        self.forward_embedded(states, &g, train)
    }

    /// [`Self::forward`] with a precomputed goal embedding `[B, dim]`.
    pub fn forward_embedded(&self, states: &Tensor, g: &Tensor, train: bool) -> Tensor {
        match self {
            LowNet::Objects(q) => q.forward_embedded(states, g),
            LowNet::Image(q) => {
                use super::convnet::{CHANNELS, FRAME};
                q.forward_embedded(&states.view([-1, FRAME, FRAME, CHANNELS]), g, train)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::encoder::{GoalTexts, GruEncoder, BUILD_DEVICE};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn net(vs: &nn::VarStore, cfg: &NetConfig) -> QNet {
        let goals = GoalTexts::new(vec![vec!["a red ball".into()], vec!["a blue ball left".into()]]).unwrap();
        let enc = GruEncoder::new(&(vs.root() / "enc"), &goals, 8, cfg.gru_hidden);
        QNet::new(&(vs.root() / "q"), 4, cfg, Box::new(enc))
    }

    #[test]
    fn any_number_of_objects_and_permutation_equivariance() {
        tch::manual_seed(1);
        let vs = nn::VarStore::new(BUILD_DEVICE);
        let q = net(&vs, &NetConfig { pair: vec![16, 8], head: vec![16], gru_hidden: 12, ..NetConfig::default() });
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let goals = q.encoder.prepare(&[0, 1], &mut rng);
        for k in [1i64, 3, 5, 7] {
            let s = Tensor::randn([2, k * 4], (Kind::Float, BUILD_DEVICE));
            assert_eq!(q.forward(&s, &goals, false).size(), vec![2, 8 * k]);
        }
        // swapping objects 0 and 2 swaps their 8 action values
        let s = Tensor::randn([2, 3, 4], (Kind::Float, BUILD_DEVICE));
        let perm = Tensor::from_slice(&[2i64, 1, 0]);
        let a = q.forward(&s.view([2, 12]), &goals, false).view([2, 3, 8]);
        let b = q.forward(&s.index_select(1, &perm).reshape([2, 12]), &goals, false).view([2, 3, 8]);
        let d = (a.index_select(1, &perm) - b).abs().max().double_value(&[]);
        assert!(d < 1e-5, "not equivariant: {d}");
    }

    #[test]
    fn the_goal_changes_the_values() {
        tch::manual_seed(2);
        let vs = nn::VarStore::new(BUILD_DEVICE);
        let q = net(&vs, &NetConfig::default());
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let s = Tensor::randn([1, 20], (Kind::Float, BUILD_DEVICE)).repeat([2, 1]);
        let v = q.forward(&s, &q.encoder.prepare(&[0, 1], &mut rng), false);
        assert!((v.get(0) - v.get(1)).abs().max().double_value(&[]) > 1e-6);
    }
}
