//! The image-based low-level Q-network: a FiLM-conditioned convolutional
//! encoder and the factorized head over the 800 grid actions (paper
//! Appendix D–E, "Image based low-level policy", with the reference code's
//! sizes).
//!
//! A frame is 64 × 64 × 3 bytes (what the pixel replay stores); the network
//! scales it to [0, 1] and reads it channels first.
//!
//! 1. **Encoder.** Three convolutions with TensorFlow's SAME padding (the
//!    reference's framework; for an even kernel or a stride of 2 SAME pads
//!    one more row and column after than before, so the padding is explicit
//!    here): 48 channels 8 × 8 stride 2 (64² → 32²), 128 channels 5 × 5
//!    stride 2 (→ 16²), 64 channels 3 × 3 stride 1 (→ 16²). After each:
//!    batch normalisation without its own scale and centre, then FiLM from
//!    the instruction embedding g̃ (out·γ + β, with γ and β linear in g̃ and
//!    γ used raw, not as 1 + γ), then ReLU. Batch norm follows TensorFlow's
//!    defaults too: running averages with decay 0.99 (momentum 0.01 in
//!    libtorch's convention) and ε = 0.001. The convolutions keep their bias,
//!    as TensorFlow's layers do by default.
//! 2. **Factorized head.** The 16 × 16 × 64 feature map, channels last, is
//!    read as 256 positions × 64 features; a learned 28 × 256 matrix (no
//!    bias) mixes the positions into 28 rows of 64: 8 direction rows, 10 x
//!    cell rows, 10 y cell rows. Every (d, i, j) triple concatenates its
//!    three rows (192) and a 64-wide projection of g̃ (→ 256), and one MLP
//!    256 → 100 → ReLU → 32 → ReLU → 1, shared by the 800 actions, gives its
//!    Q-value. The output's order is the world's grid order,
//!    `100·d + 10·i + j` (`world::ActionSpace::Grid`).
//!
//!    The MLP's first layer is linear in a concatenation, so it is computed
//!    as the sum of its parts, W·[d ‖ i ‖ j ‖ g] + b = W_d·d + W_i·i +
//!    W_j·j + (W_g·g + b), each product taken once per factor row (28 rows
//!    and the goal, not 800 concatenations), then broadcast over the 800
//!    triples.
//!    The function and the parameters are the reference's; the first
//!    layer's cost falls from 800 products of 256 numbers to 29, which made
//!    an update at batch 128 about ten times faster on a CPU core
//!    (`hal train bench --obs image`). A test checks it against the
//!    concatenation.
//!
//! The widths are configuration ([`ConvNetConfig`]): the reference's are the
//! default, and [`ConvNetConfig::cpu`] narrows the channels for CPU
//! training. The instruction encoder is any [`InstructionEncoder`]; the
//! reference's is a GRU of 32 units over 8-wide word embeddings.

use super::encoder::{InstructionEncoder, Prepared};
use serde::{Deserialize, Serialize};
use tch::nn::{self, Module, ModuleT};
use tch::{Kind, Tensor};

/// Side of the square frame the network reads. Pixels.
pub const FRAME: i64 = 64;
/// Colour channels of a frame.
pub const CHANNELS: i64 = 3;
/// Bytes of one frame (64 · 64 · 3).
pub const FRAME_BYTES: usize = (FRAME * FRAME * CHANNELS) as usize;
/// Rows of the factorized head: directions, x cells, y cells.
pub const FACTORS: [i64; 3] = [8, 10, 10];
/// Grid actions: 8 directions × 10 × 10 start cells.
pub const GRID_ACTIONS: i64 = 800;

/// Widths of the image Q-network (the `[conv]` table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConvNetConfig {
    /// Output channels of the three convolutions (reference: 48, 128, 64).
    pub channels: [i64; 3],
    /// Width of the goal's projection appended to each action's factors (reference: 64).
    pub goal_proj: i64,
    /// Hidden widths of the per-action MLP, whose output is one Q-value (reference: 100, 32).
    pub head: Vec<i64>,
}

impl Default for ConvNetConfig {
    fn default() -> ConvNetConfig {
        ConvNetConfig { channels: [48, 128, 64], goal_proj: 64, head: vec![100, 32] }
    }
}

impl ConvNetConfig {
    /// The CPU-scale widths: a third of the reference's channels (16, 32,
    /// 32), a 32-wide goal projection and a 64-32 head.
    pub fn cpu() -> ConvNetConfig {
        ConvNetConfig { channels: [16, 32, 32], goal_proj: 32, head: vec![64, 32] }
    }
}

/// One convolution of the encoder: the layer, its kernel and stride (for
/// the SAME padding) and its batch norm and FiLM generator.
#[derive(Debug)]
struct FilmConv {
    conv: nn::Conv2D,
    norm: nn::BatchNorm,
    film: nn::Linear,
    kernel: i64,
    stride: i64,
    channels: i64,
}

impl FilmConv {
    fn new(p: nn::Path, input: i64, channels: i64, kernel: i64, stride: i64, goal: i64) -> FilmConv {
        let conv = nn::conv2d(&p / "conv", input, channels, kernel, nn::ConvConfig { stride, ..Default::default() });
        let norm = nn::batch_norm2d(
            &p / "bn",
            channels,
            nn::BatchNormConfig { affine: false, momentum: 0.01, eps: 1e-3, ..Default::default() },
        );
        let film = nn::linear(&p / "film", goal, 2 * channels, Default::default());
        FilmConv { conv, norm, film, kernel, stride, channels }
    }

    /// `x` `[B, C, H, W]` under goal embeddings `g` `[B, G]`.
    fn forward(&self, x: &Tensor, g: &Tensor, train: bool) -> Tensor {
        let h = x.size()[2];
        let w = x.size()[3];
        let (top, bottom) = same_padding(h, self.kernel, self.stride);
        let (left, right) = same_padding(w, self.kernel, self.stride);
        let x = x.constant_pad_nd([left, right, top, bottom]);
        let y = self.norm.forward_t(&self.conv.forward(&x), train);
        let film = self.film.forward(g).view([-1, 2, self.channels, 1, 1]);
        let gamma = film.select(1, 0);
        let beta = film.select(1, 1);
        (y * gamma + beta).relu()
    }
}

/// TensorFlow's SAME padding of one axis of `size` under `kernel` and
/// `stride`: (before, after), the odd one after.
pub fn same_padding(size: i64, kernel: i64, stride: i64) -> (i64, i64) {
    let out = (size + stride - 1) / stride;
    let total = ((out - 1) * stride + kernel - size).max(0);
    (total / 2, total - total / 2)
}

/// The image Q-network with its instruction encoder.
#[derive(Debug)]
pub struct ConvQNet {
    /// the instruction encoder
    pub encoder: Box<dyn InstructionEncoder>,
    convs: [FilmConv; 3],
    mix: Tensor,
    goal: nn::Linear,
    /// the per-action MLP's first layer (over [d ‖ i ‖ j ‖ goal]), and whether a ReLU follows it
    first: nn::Linear,
    first_relu: bool,
    /// the rest of the per-action MLP
    rest: nn::Sequential,
}

impl ConvQNet {
    /// The network with `encoder` built under the same var store path.
    pub fn new(p: &nn::Path, cfg: &ConvNetConfig, encoder: Box<dyn InstructionEncoder>) -> ConvQNet {
        let g = encoder.dim();
        let [c1, c2, c3] = cfg.channels;
        let convs = [
            FilmConv::new(p / "c1", CHANNELS, c1, 8, 2, g),
            FilmConv::new(p / "c2", c1, c2, 5, 2, g),
            FilmConv::new(p / "c3", c2, c3, 3, 1, g),
        ];
        let positions = (FRAME / 4) * (FRAME / 4);
        let rows: i64 = FACTORS.iter().sum();
        let mix = p.var("mix", &[rows, positions], nn::init::DEFAULT_KAIMING_UNIFORM);
        let goal = nn::linear(p / "goal", g, cfg.goal_proj, Default::default());
        let input = 3 * c3 + cfg.goal_proj;
        let (first, first_relu, mut rest, mut d) = match cfg.head.first() {
            Some(&w) => (nn::linear(p / "head" / "l0", input, w, Default::default()), true, nn::seq(), w),
            None => (nn::linear(p / "head" / "out", input, 1, Default::default()), false, nn::seq(), 1),
        };
        if let Some((_, widths)) = cfg.head.split_first() {
            for (i, &w) in widths.iter().enumerate() {
                rest = rest
                    .add(nn::linear(p / "head" / format!("l{}", i + 1), d, w, Default::default()))
                    .add_fn(|x| x.relu());
                d = w;
            }
            rest = rest.add(nn::linear(p / "head" / "out", d, 1, Default::default()));
        }
        ConvQNet { encoder, convs, mix, goal, first, first_relu, rest }
    }

    /// Q-values `[B, 800]` of frames `[B, 64, 64, 3]` (bytes, `Kind::Uint8`)
    /// under the prepared goals. `train` puts batch norm in training mode
    /// (batch statistics, running averages updated) and switches the
    /// encoder's dropout on; `false` makes the values a function of the
    /// inputs.
    pub fn forward(&self, frames: &Tensor, goals: &Prepared, train: bool) -> Tensor {
        let g = self.encoder.forward(goals, train);
        self.forward_embedded(frames, &g, train)
    }

    /// [`Self::forward`] with a precomputed goal embedding `[B, dim]`.
    pub fn forward_embedded(&self, frames: &Tensor, g: &Tensor, train: bool) -> Tensor {
        let (rows, goal) = self.factors(frames, g, train);
        let b = rows.size()[0];
        let c = rows.size()[2];
        let [nd, ni, nj] = FACTORS;
        // the first layer, part by part (module docs)
        let w = &self.first.ws;
        let h = w.size()[0];
        let part = |from: i64, n: i64, width: i64| rows.narrow(1, from, n).matmul(&w.narrow(1, width, c).tr());
        let d = part(0, nd, 0).view([b, nd, 1, 1, h]);
        let i = part(nd, ni, c).view([b, 1, ni, 1, h]);
        let j = part(nd + ni, nj, 2 * c).view([b, 1, 1, nj, h]);
        let gw = goal.size()[1];
        let mut gpart = goal.matmul(&w.narrow(1, 3 * c, gw).tr());
        if let Some(bias) = &self.first.bs {
            gpart += bias;
        }
        let mut x = d + i + j + gpart.view([b, 1, 1, 1, h]);
        if self.first_relu {
            x = x.relu();
        }
        self.rest.forward(&x.view([b, GRID_ACTIONS, h])).view([b, GRID_ACTIONS])
    }

    /// The 28 factor rows `[B, 28, C]` of the frames and the goal's projection `[B, goal_proj]`.
    fn factors(&self, frames: &Tensor, g: &Tensor, train: bool) -> (Tensor, Tensor) {
        let b = frames.size()[0];
        let mut x = frames.to_kind(Kind::Float).permute([0, 3, 1, 2]) / 255.0;
        for conv in &self.convs {
            x = conv.forward(&x, g, train);
        }
        let c = x.size()[1];
        // channels last, positions × features: [B, 256, C]
        let x = x.permute([0, 2, 3, 1]).reshape([b, -1, c]);
        (self.mix.matmul(&x), self.goal.forward(g))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::encoder::{GoalTexts, GruEncoder, BUILD_DEVICE};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn goals() -> GoalTexts {
        GoalTexts::new(vec![
            vec!["There is a red ball; are there any blue balls left of it?".into()],
            vec!["There is a cyan ball; are there any green balls in front of it?".into()],
        ])
        .unwrap()
    }

    /// The CPU-scale network with a GRU encoder of 32 units over `goals()`.
    fn cpu_net(vs: &nn::VarStore) -> ConvQNet {
        let enc = GruEncoder::new(&(vs.root() / "enc"), &goals(), 8, 32);
        ConvQNet::new(&(vs.root() / "q"), &ConvNetConfig::cpu(), Box::new(enc))
    }

    fn frames(b: i64, seed: i64) -> Tensor {
        tch::manual_seed(seed);
        Tensor::randint(256, [b, FRAME, FRAME, CHANNELS], (Kind::Uint8, BUILD_DEVICE))
    }

    #[test]
    fn same_padding_is_tensorflows() {
        // 64 under 8 × 8 stride 2 → 32: 6 rows of padding, 3 and 3
        assert_eq!(same_padding(64, 8, 2), (3, 3));
        // 32 under 5 × 5 stride 2 → 16: 3 rows, the odd one after
        assert_eq!(same_padding(32, 5, 2), (1, 2));
        // 16 under 3 × 3 stride 1 → 16
        assert_eq!(same_padding(16, 3, 1), (1, 1));
        // a kernel no larger than the stride pads nothing
        assert_eq!(same_padding(16, 2, 2), (0, 0));
    }

    #[test]
    fn the_reference_shapes_and_parameter_count() {
        let vs = nn::VarStore::new(BUILD_DEVICE);
        let g = goals();
        let enc = GruEncoder::new(&(vs.root() / "enc"), &g, 8, 32);
        let encoder_params: i64 = vs.trainable_variables().iter().map(|t| t.numel() as i64).sum();
        let q = ConvQNet::new(&(vs.root() / "q"), &ConvNetConfig::default(), Box::new(enc));
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let goals = q.encoder.prepare(&[0, 1, 0], &mut rng);
        let g = q.encoder.forward(&goals, false);
        assert_eq!(g.size(), vec![3, 32]);
        // the encoder's maps: 32² × 48 → 16² × 128 → 16² × 64
        let mut x = frames(3, 0).to_kind(Kind::Float).permute([0, 3, 1, 2]) / 255.0;
        let mut shapes = Vec::new();
        for conv in &q.convs {
            x = conv.forward(&x, &g, false);
            shapes.push(x.size());
        }
        assert_eq!(shapes, vec![vec![3, 48, 32, 32], vec![3, 128, 16, 16], vec![3, 64, 16, 16]]);
        assert_eq!(q.mix.size(), vec![28, 256]);
        assert_eq!(q.forward(&frames(3, 0), &goals, false).size(), vec![3, 800]);
        // trainable parameters, layer by layer (weights + biases)
        let convs = (8 * 8 * 3 * 48 + 48) + (5 * 5 * 48 * 128 + 128) + (3 * 3 * 128 * 64 + 64);
        let film = (32 * 96 + 96) + (32 * 256 + 256) + (32 * 128 + 128);
        let mix = 28 * 256;
        let goal = 32 * 64 + 64;
        let head = (256 * 100 + 100) + (100 * 32 + 32) + (32 + 1);
        let total: i64 = vs.trainable_variables().iter().map(|t| t.numel() as i64).sum();
        assert_eq!(total - encoder_params, convs + film + mix + goal + head);
        // batch norm has no scale or centre, only running statistics
        let vars = vs.variables();
        assert!(vars.keys().any(|k| k.ends_with("c1.bn.running_mean")));
        assert!(!vars.keys().any(|k| k.contains(".bn.weight") || k.contains(".bn.bias")));
    }

    #[test]
    fn the_first_layer_part_by_part_is_the_layer_on_the_concatenation() {
        let vs = nn::VarStore::new(BUILD_DEVICE);
        let q = cpu_net(&vs);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let goals = q.encoder.prepare(&[0, 1, 1], &mut rng);
        let f = frames(3, 4);
        let g = q.encoder.forward(&goals, false);
        let fast = q.forward_embedded(&f, &g, false);
        // the reference's way: every (d, i, j) triple concatenated with the goal, then the MLP
        let (rows, goal) = q.factors(&f, &g, false);
        let (b, c) = (3, rows.size()[2]);
        let [nd, ni, nj] = FACTORS;
        let d = rows.narrow(1, 0, nd).view([b, nd, 1, 1, c]).expand([b, nd, ni, nj, c], false);
        let i = rows.narrow(1, nd, ni).view([b, 1, ni, 1, c]).expand([b, nd, ni, nj, c], false);
        let j = rows.narrow(1, nd + ni, nj).view([b, 1, 1, nj, c]).expand([b, nd, ni, nj, c], false);
        let gw = goal.size()[1];
        let goal = goal.view([b, 1, 1, 1, gw]).expand([b, nd, ni, nj, gw], false);
        let per = Tensor::cat(&[d, i, j, goal], 4).view([b, GRID_ACTIONS, 3 * c + gw]);
        let slow = q.rest.forward(&q.first.forward(&per).relu()).view([b, GRID_ACTIONS]);
        let diff = (&fast - &slow).abs().max().double_value(&[]);
        let scale = slow.abs().max().double_value(&[]);
        assert!(diff <= 1e-5 * scale.max(1.0), "{diff} against values up to {scale}");
    }

    #[test]
    fn evaluation_is_a_function_of_frame_and_instruction() {
        let vs = nn::VarStore::new(BUILD_DEVICE);
        let q = cpu_net(&vs);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let f = frames(1, 1).repeat([2, 1, 1, 1]);
        let g = q.encoder.prepare(&[0, 1], &mut rng);
        // a training pass moves the running statistics; evaluation reads them
        let _ = q.forward(&frames(4, 2), &q.encoder.prepare(&[0, 1, 1, 0], &mut rng), true);
        let a = q.forward(&f, &g, false);
        let b = q.forward(&f, &g, false);
        assert_eq!((&a - &b).abs().max().double_value(&[]), 0.0);
        // one frame, two instructions: two rows of values
        assert!((a.get(0) - a.get(1)).abs().max().double_value(&[]) > 1e-7);
        // in evaluation a row does not depend on the rest of the batch
        let alone = q.forward(&f.narrow(0, 0, 1), &Prepared(g.0.narrow(0, 0, 1)), false);
        assert!((alone.get(0) - a.get(0)).abs().max().double_value(&[]) < 1e-5);
    }

    #[test]
    fn the_output_follows_the_worlds_grid_order() {
        // scaling one row of the mixing matrix moves exactly the actions that
        // read it: direction row 2 the block 200..=299, x-cell row 4 the
        // actions with i = 4 (tens digit), y-cell row 7 those with j = 7
        let vs = nn::VarStore::new(BUILD_DEVICE);
        let q = cpu_net(&vs);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let g = q.encoder.prepare(&[0], &mut rng);
        let f = frames(1, 3);
        let base = q.forward(&f, &g, false);
        // (row of the mixing matrix, the actions that read it)
        type Case = (i64, fn(i64) -> bool);
        let cases: [Case; 3] = [(2, |a| a / 100 == 2), (8 + 4, |a| a / 10 % 10 == 4), (8 + 10 + 7, |a| a % 10 == 7)];
        for (row, expect) in cases {
            let saved = q.mix.get(row).copy();
            tch::no_grad(|| {
                let _ = q.mix.get(row).f_mul_(&Tensor::from(3.0)).unwrap();
            });
            let moved = (q.forward(&f, &g, false) - &base).abs().get(0);
            tch::no_grad(|| q.mix.get(row).copy_(&saved));
            for a in 0..GRID_ACTIONS {
                let changed = moved.double_value(&[a]) > 1e-7;
                assert_eq!(changed, expect(a), "row {row}, action {a}");
            }
        }
    }
}
