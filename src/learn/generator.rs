//! The sentence generator of the paper's Appendix A: an InfoGAN whose
//! generator writes sentences through a vector-quantised embedding, so that a
//! continuous 10-d vector names an instruction.
//!
//! - **Latent** z̃ = (z, c): noise z ∈ ℝ⁴ ~ N(0, I) and code c ∈ [−1, 1]⁶ (uniform).
//! - **Vocabulary embedding** E: one row per token of the family's texts
//!   plus ⟨EOS⟩ (id 0), 32 wide. Each row is kept at unit L2 norm by
//!   construction: E is a raw matrix W divided row-wise by its norm in every
//!   forward pass, so every gradient step stays on the sphere (the paper
//!   "constrains each eᵢ to the unit sphere"; projecting after each step
//!   would be the other way).
//! - **G**: a GRU cell of 128 units. z̃ enters twice: through the initial
//!   state, h₀ = tanh(W₀ z̃), and as part of every step's input, which is
//!   (z̃, the previous step's quantised token embedding; zeros at the first
//!   step), so the cell is autoregressive over its own discrete output. Each
//!   step's state is projected linearly to 32 and (our addition, switch
//!   `unit_output`) divided by its norm, so G's rows live on E's sphere; the
//!   row is then snapped to its
//!   nearest row of E, e(G⁽ⁱ⁾), with the straight-through estimator
//!   G⁽ⁱ⁾ + sg[e(G⁽ⁱ⁾) − G⁽ⁱ⁾]. m steps: the longest text plus one, so every
//!   real sentence ends in ⟨EOS⟩ and is padded with it; a generated sentence
//!   is its tokens before the first ⟨EOS⟩.
//! - **Why G's rows are normalised.** With E on the unit sphere and G's
//!   rows free, the straight-through gradient of D and Q keeps pushing a row
//!   whose token does not change, and only the commitment term pulls it
//!   back: measured on `clevr_diverse`, ℓ_VQ rose from 15 to 270 in 250
//!   steps while no sentence parsed. On the sphere ‖G⁽ⁱ⁾ − e‖² ≤ 4, the
//!   nearest row is the one of largest cosine, and the drift cannot grow
//!   (the l2-normalised codes of ViT-VQGAN, Yu et al. 2022).
//! - ℓ_VQ = (1/m) Σᵢ ‖sg[G⁽ⁱ⁾] − e(G⁽ⁱ⁾)‖² + β ‖G⁽ⁱ⁾ − sg[e(G⁽ⁱ⁾)]‖², averaged
//!   over the batch, with β = 0.25 (VQ-VAE's commitment weight; the paper
//!   leaves it open).
//! - **D and Q** read a sentence as a sequence of 32-wide rows (a real one:
//!   the rows of E of its tokens, detached, so the discriminator never moves
//!   E). A 1×1 convolution to 64 channels first (the paper's residual block
//!   adds its input to a 64-channel output, so the 32-wide input needs a
//!   projection once), then two shared residual blocks, each x + lrelu(conv₃(
//!   lrelu(conv₁(x)))) with conv₁ of window 1 to 32 channels and conv₃ of
//!   window 3 to 64 channels (leaky ReLU slope 0.2); then each branch has two
//!   more such blocks, a mean over the sentence's positions, and a linear
//!   map to a scalar (D) or to the 6 code dimensions (Q). Every convolution
//!   and D's final map are spectrally normalised (one power iteration per
//!   discriminator step, [`SnConv1d`]), so D is 1-Lipschitz in the paper's
//!   sense; Q's final map is a plain linear layer.
//! - **Pooling** (`pool`, our choice; the paper says only that each branch
//!   "reduces to a scalar"). `mean` averages the positions before the
//!   final maps; `positions` flattens every position's features into them.
//!   The blocks' windows (1 + 4·2 = 9 positions) reach across "There is a
//!   large green rubber cylinder; are there any large green …" from one
//!   position only, the one between the two colours; after a mean that
//!   position is one of 21 and D barely sees that the sentence repeats the
//!   anchor's colour, a sentence the family never holds (measured: most of
//!   `mean`'s non-family sentences are of that kind, `docs/results/generator.md`).
//!   With `positions` the final map weighs each position by itself.
//! - **Losses**: ℓ_D = E[max(0, 1 + D(G(z̃)))] + E[max(0, 1 − D(x))];
//!   ℓ_Q = Huber(Q(G(z̃)), c); ℓ_G = −E[D(G(z̃))] + Huber(Q(G(z̃)), c) + ℓ_VQ.
//!   One Adam minimises ℓ_D + ℓ_Q over D, Q and their shared trunk (the
//!   InfoGAN way: the code is learned by the discriminator's network); the
//!   other minimises ℓ_G over G and E. Adam β₁ = 0.5 for both, the usual
//!   setting for GANs. One discriminator step, then one generator step, per
//!   training step, each on its own latents.
//! - **Data**: `sentences` texts drawn uniformly, with replacement, from the
//!   family's instructions (10,000 in the paper).
//!
//! Every generated sentence goes through the pest grammar
//! ([`crate::lang::parse`]); [`Stats`] counts the sentences that parse, those
//! that are texts of the family, and the distinct programs and family
//! meanings they reach. The run directory follows `hal train low`'s:
//! `config.toml`, `metrics.csv`, `learning_curve.png`, an atomic
//! `checkpoint/` (both networks, both Adams' moments, progress) from which a
//! killed run resumes bit for bit, and `best/`, the generator of the best
//! metrics row so far as a run directory of its own ([`Best`]): each step draws its batch and latents
//! from generators seeded by (seed, step).

use super::adam::Adam;
use super::encoder::{tokenize, BUILD_DEVICE};
use super::train::{find_checkpoint, write_checkpoint, TrainError};
use crate::family::{Family, InstructionSet};
use crate::program::Program;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, HashSet};
use std::io::Write;
use std::path::{Path, PathBuf};
use tch::nn::{self, RNN};
use tch::{Device, Kind, Tensor};

/// The ⟨EOS⟩ token's id (also the padding of real sentences).
pub const EOS: i64 = 0;

/// How the critic reduces a sentence's positions (`pool` in the config).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Pool {
    /// the mean over positions, then the final map (position-blind)
    Mean,
    /// every position's features, flattened, then the final map
    Positions,
}

/// Generator settings (`configs/generator.toml`; keys as the fields).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeneratorConfig {
    /// run name
    pub name: String,
    /// a shipped family or a `.family` file the sentences are drawn from
    pub family: String,
    /// seed of the data draw, the initial weights, batches and latents
    pub seed: u64,
    /// sentences drawn from the family (paper: 10,000)
    pub sentences: usize,
    /// noise dimensions z (paper: 4)
    pub noise: i64,
    /// code dimensions c (paper: 6)
    pub code: i64,
    /// token embedding width (paper: 32)
    pub embed: i64,
    /// GRU cell units (paper: 128)
    pub hidden: i64,
    /// channels of the residual blocks' output (paper: 64)
    pub channels: i64,
    /// channels inside a residual block, after the window-1 convolution (paper: 32)
    pub bottleneck: i64,
    /// VQ commitment weight β
    pub beta: f64,
    /// project G's rows onto the unit sphere before snapping them (see the module docs)
    pub unit_output: bool,
    /// how D and Q reduce the sentence's positions before their final maps:
    /// `mean` (the mean over positions) or `positions` (every position's
    /// features, flattened; see the module docs)
    pub pool: Pool,
    /// Huber loss threshold of the code reconstruction
    pub huber_delta: f64,
    /// generator (G and E) learning rate
    pub lr_g: f64,
    /// discriminator (D, Q and their trunk) learning rate
    pub lr_d: f64,
    /// Adam β₁ of both optimisers
    pub adam_beta1: f64,
    /// sentences (real and generated) per step
    pub batch: i64,
    /// training steps (one D/Q update and one G/E update each)
    pub steps: usize,
    /// steps between metrics rows (each decodes `eval_latents` latents)
    pub log_every: usize,
    /// latents decoded for each metrics row
    pub eval_latents: usize,
    /// steps between checkpoints
    pub checkpoint_every: usize,
    /// libtorch intra-op threads (0: libtorch's default)
    pub threads: i32,
}

impl Default for GeneratorConfig {
    fn default() -> GeneratorConfig {
        GeneratorConfig {
            name: "generator".into(),
            family: "clevr_diverse".into(),
            seed: 0,
            sentences: 10_000,
            noise: 4,
            code: 6,
            embed: 32,
            hidden: 128,
            channels: 64,
            bottleneck: 32,
            beta: 0.25,
            unit_output: true,
            pool: Pool::Mean,
            huber_delta: 1.0,
            lr_g: 1e-4,
            lr_d: 1e-4,
            adam_beta1: 0.5,
            batch: 64,
            steps: 20_000,
            log_every: 250,
            eval_latents: 1000,
            checkpoint_every: 1000,
            threads: 1,
        }
    }
}

impl GeneratorConfig {
    /// Reads a TOML file (unknown keys are errors naming the key).
    pub fn load(path: &Path) -> Result<GeneratorConfig, TrainError> {
        let text = std::fs::read_to_string(path)
            .map_err(|error| TrainError::Io { path: path.display().to_string(), error })?;
        toml::from_str(&text).map_err(|e| TrainError::Config(format!("{}: {e}", path.display())))
    }

    /// The `quick` preset: a first look in a few minutes on one core.
    pub fn quick(mut self) -> GeneratorConfig {
        self.steps = 3000;
        self.log_every = 250;
        self.checkpoint_every = 500;
        self.eval_latents = 500;
        self
    }

    /// Checks every value, naming the key at fault.
    pub fn validate(&self) -> Result<(), TrainError> {
        let bad = |k: &str, why: &str| Err(TrainError::Config(format!("generator.{k}: {why}")));
        for (k, v) in [
            ("noise", self.noise),
            ("code", self.code),
            ("embed", self.embed),
            ("hidden", self.hidden),
            ("channels", self.channels),
            ("bottleneck", self.bottleneck),
            ("batch", self.batch),
        ] {
            if v < 1 {
                return bad(k, &format!("must be at least 1, got {v}"));
            }
        }
        for (k, v) in [
            ("sentences", self.sentences),
            ("steps", self.steps),
            ("log_every", self.log_every),
            ("eval_latents", self.eval_latents),
            ("checkpoint_every", self.checkpoint_every),
        ] {
            if v == 0 {
                return bad(k, "must be at least 1");
            }
        }
        for (k, v) in [("lr_g", self.lr_g), ("lr_d", self.lr_d), ("huber_delta", self.huber_delta)] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(k, &format!("must be positive, got {v}"));
            }
        }
        if !(self.beta >= 0.0 && self.beta.is_finite()) {
            return bad("beta", &format!("must be at least 0, got {}", self.beta));
        }
        if !(0.0..1.0).contains(&self.adam_beta1) {
            return bad("adam_beta1", &format!("must be in [0, 1), got {}", self.adam_beta1));
        }
        Ok(())
    }

    /// Latent width (noise + code).
    pub fn latent(&self) -> i64 {
        self.noise + self.code
    }
}

/// The family's words: id 0 is ⟨EOS⟩, then the sorted tokens of its texts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Vocabulary {
    /// the tokens, index = id (index 0 is `<eos>`)
    pub words: Vec<String>,
    /// sentence length m (the longest text plus one ⟨EOS⟩)
    pub length: i64,
}

impl Vocabulary {
    /// The vocabulary of an instruction set's texts.
    pub fn of(set: &InstructionSet) -> Vocabulary {
        let mut words: Vec<String> = set.instructions().iter().flat_map(|i| tokenize(&i.text)).collect();
        words.sort();
        words.dedup();
        let longest = set.instructions().iter().map(|i| tokenize(&i.text).len()).max().unwrap_or(0);
        words.insert(0, "<eos>".into());
        Vocabulary { words, length: longest as i64 + 1 }
    }

    /// Number of tokens, ⟨EOS⟩ included.
    pub fn len(&self) -> i64 {
        self.words.len() as i64
    }

    /// Always false (⟨EOS⟩ is a token).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The ids of a text, ⟨EOS⟩-padded to the sentence length; `None` when a
    /// word is not in the vocabulary or the text is too long.
    pub fn encode(&self, text: &str) -> Option<Vec<i64>> {
        let ids: HashMap<&str, i64> = self.words.iter().enumerate().map(|(i, w)| (w.as_str(), i as i64)).collect();
        let mut out: Vec<i64> = tokenize(text).iter().map(|w| ids.get(w.as_str()).copied()).collect::<Option<_>>()?;
        if out.len() as i64 >= self.length {
            return None;
        }
        out.resize(self.length as usize, EOS);
        Some(out)
    }

    /// The tokens before the first ⟨EOS⟩.
    pub fn tokens<'a>(&'a self, ids: &[i64]) -> Vec<&'a str> {
        ids.iter().take_while(|&&i| i != EOS).map(|&i| self.words[i as usize].as_str()).collect()
    }
}

/// Writes tokens as a sentence: punctuation joined to the word before it, the
/// first letter upper-cased ("there is a red cube ; are …" → "There is a red cube; are …").
pub fn detokenize(tokens: &[&str]) -> String {
    let mut s = String::new();
    for t in tokens {
        let punct = matches!(*t, ";" | "," | "?" | "." | "!");
        if !s.is_empty() && !punct {
            s.push(' ');
        }
        s.push_str(t);
    }
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().chain(c).collect(),
        None => s,
    }
}

/// Rows of `w` divided by their L2 norms.
fn unit_rows(w: &Tensor) -> Tensor {
    w / w.norm_scalaropt_dim(2, [1], true).clamp_min(1e-12)
}

/// For each row of `g` (`[n, d]`), the index of the nearest row of `e`
/// (`[v, d]`, Euclidean) and that row.
pub fn nearest(g: &Tensor, e: &Tensor) -> (Tensor, Tensor) {
    let d2 = g.pow_tensor_scalar(2).sum_dim_intlist(1i64, true, Kind::Float) - g.matmul(&e.tr()) * 2.0
        + e.pow_tensor_scalar(2).sum_dim_intlist(1i64, false, Kind::Float).unsqueeze(0);
    let idx = d2.argmin(1, false);
    let rows = e.index_select(0, &idx);
    (idx, rows)
}

/// The VQ loss of rows `g` snapped to `q` (both `[.., d]`): the mean over
/// rows of ‖sg[g] − q‖² + β ‖g − sg[q]‖².
pub fn vq_loss(g: &Tensor, q: &Tensor, beta: f64) -> Tensor {
    let codebook = (g.detach() - q).pow_tensor_scalar(2).sum_dim_intlist(-1i64, false, Kind::Float);
    let commit = (g - q.detach()).pow_tensor_scalar(2).sum_dim_intlist(-1i64, false, Kind::Float);
    (codebook + commit * beta).mean(Kind::Float)
}

/// The straight-through estimate of `q` for `g`: equals `q` forward, passes
/// the gradient to `g` unchanged.
pub fn straight_through(g: &Tensor, q: &Tensor) -> Tensor {
    g + (q - g).detach()
}

/// The hinge loss of the discriminator: mean(max(0, 1 + D(fake))) + mean(max(0, 1 − D(real))).
pub fn hinge_d(d_fake: &Tensor, d_real: &Tensor) -> Tensor {
    (d_fake + 1.0).relu().mean(Kind::Float) + (-d_real + 1.0).relu().mean(Kind::Float)
}

/// The Huber loss, mean over every element: ½x² where |x| ≤ δ, δ(|x| − ½δ) beyond.
pub fn huber(pred: &Tensor, target: &Tensor, delta: f64) -> Tensor {
    pred.huber_loss(target, tch::Reduction::Mean, delta)
}

/// A 1-D convolution (SAME padding, odd window) whose weight is divided by
/// its largest singular value, estimated by power iteration (Miyato et al.
/// 2018): the vector `u` is a non-trained variable of the var store, so it is
/// checkpointed with the weights.
#[derive(Debug)]
pub struct SnConv1d {
    w: Tensor,
    b: Tensor,
    u: Tensor,
    pad: i64,
}

impl SnConv1d {
    /// `cin` → `cout` channels, window `k` (odd).
    pub fn new(p: nn::Path, cin: i64, cout: i64, k: i64) -> SnConv1d {
        assert!(k % 2 == 1, "odd windows only");
        let w = p.var("weight", &[cout, cin, k], nn::init::DEFAULT_KAIMING_UNIFORM);
        let b = p.zeros("bias", &[cout]);
        let u = p.zeros_no_train("u", &[cout]);
        tch::no_grad(|| {
            let r = Tensor::randn([cout], (Kind::Float, BUILD_DEVICE));
            u.shallow_clone().copy_(&(&r / r.norm()));
        });
        SnConv1d { w, b, u, pad: k / 2 }
    }

    /// The weight over its spectral norm; `update` runs one power iteration first.
    pub fn weight(&self, update: bool) -> Tensor {
        let cout = self.w.size()[0];
        let wm = self.w.view([cout, -1]);
        let normalize = |t: Tensor| &t / t.norm().clamp_min(1e-12);
        let (u, v) = tch::no_grad(|| {
            let wd = wm.detach();
            if update {
                let v = normalize(wd.tr().mv(&self.u));
                let u = normalize(wd.mv(&v));
                self.u.shallow_clone().copy_(&u);
            }
            let v = normalize(wd.tr().mv(&self.u));
            (self.u.detach().copy(), v)
        });
        let sigma = u.dot(&wm.mv(&v));
        &self.w / sigma
    }

    /// `[B, cin, L]` → `[B, cout, L]`. Written as one matrix product over the
    /// window's shifted copies of the input, not libtorch's `conv1d`: at these
    /// sizes (64 channels, 21 positions) a step of the generator's training,
    /// which calls about 135 of them, took 3.3× the wall-clock with oneDNN's
    /// convolution on the loaded 2-core machine (docs/results/generator.md).
    pub fn forward(&self, x: &Tensor, update: bool) -> Tensor {
        let w = self.weight(update);
        let (cout, cin, k) = (w.size()[0], w.size()[1], w.size()[2]);
        let (b, l) = (x.size()[0], x.size()[2]);
        let cols = if k == 1 {
            x.shallow_clone()
        } else {
            let padded = x.constant_pad_nd([self.pad, self.pad]);
            // [B, cin, k, L] → [B, cin·k, L], in the order of the weight's view
            Tensor::stack(&(0..k).map(|j| padded.narrow(2, j, l)).collect::<Vec<_>>(), 2).view([b, cin * k, l])
        };
        w.view([cout, cin * k]).matmul(&cols) + self.b.view([1, cout, 1])
    }
}

/// Leaky ReLU of slope 0.2: max(x, 0.2 x).
fn lrelu(x: &Tensor) -> Tensor {
    x.maximum(&(x * 0.2))
}

/// x + lrelu(conv₃(lrelu(conv₁(x)))): window 1 to `bottleneck` channels, window 3 back.
#[derive(Debug)]
struct ResBlock {
    c1: SnConv1d,
    c3: SnConv1d,
}

impl ResBlock {
    fn new(p: nn::Path, channels: i64, bottleneck: i64) -> ResBlock {
        ResBlock {
            c1: SnConv1d::new(&p / "c1", channels, bottleneck, 1),
            c3: SnConv1d::new(&p / "c3", bottleneck, channels, 3),
        }
    }
    fn forward(&self, x: &Tensor, update: bool) -> Tensor {
        let h = lrelu(&self.c1.forward(x, update));
        x + lrelu(&self.c3.forward(&h, update))
    }
}

/// D and Q over a shared trunk (see the module docs).
#[derive(Debug)]
pub struct Critic {
    stem: SnConv1d,
    shared: Vec<ResBlock>,
    d_blocks: Vec<ResBlock>,
    d_out: SnConv1d,
    q_blocks: Vec<ResBlock>,
    q_out: nn::Linear,
    pool: Pool,
}

impl Critic {
    /// The critic for `cfg`, over sentences of `length` positions.
    pub fn new(p: &nn::Path, cfg: &GeneratorConfig, length: i64) -> Critic {
        let (c, b) = (cfg.channels, cfg.bottleneck);
        let blocks = |name: &str| (0..2).map(|i| ResBlock::new(p / name / i, c, b)).collect::<Vec<_>>();
        let width = match cfg.pool {
            Pool::Mean => c,
            Pool::Positions => c * length,
        };
        Critic {
            stem: SnConv1d::new(p / "stem", cfg.embed, c, 1),
            shared: blocks("shared"),
            d_blocks: blocks("d"),
            d_out: SnConv1d::new(p / "d_out", width, 1, 1),
            q_blocks: blocks("q"),
            q_out: nn::linear(p / "q_out", width, cfg.code, Default::default()),
            pool: cfg.pool,
        }
    }

    /// `[B, channels, m]` → `[B, width, 1]` by the configured pooling.
    fn reduce(&self, h: &Tensor) -> Tensor {
        match self.pool {
            Pool::Mean => h.mean_dim(2i64, true, Kind::Float),
            Pool::Positions => h.reshape([h.size()[0], -1, 1]),
        }
    }

    /// Sentences as rows `[B, m, embed]` → (D `[B]`, Q `[B, code]`); `update`
    /// advances every spectral norm's power iteration.
    pub fn forward(&self, x: &Tensor, update: bool) -> (Tensor, Tensor) {
        let mut h = self.stem.forward(&x.transpose(1, 2), update);
        for blk in &self.shared {
            h = blk.forward(&h, update);
        }
        let mut d = h.shallow_clone();
        for blk in &self.d_blocks {
            d = blk.forward(&d, update);
        }
        let d = self.d_out.forward(&self.reduce(&d), update).view([-1]);
        let mut q = h;
        for blk in &self.q_blocks {
            q = blk.forward(&q, update);
        }
        let q = self.reduce(&q).squeeze_dim(2).apply(&self.q_out);
        (d, q)
    }
}

/// What the generator writes for a batch of latents.
#[derive(Debug)]
pub struct Generated {
    /// token ids `[B, m]`
    pub ids: Tensor,
    /// straight-through quantised rows `[B, m, embed]` (what D reads)
    pub rows: Tensor,
    /// ℓ_VQ of the batch
    pub vq: Tensor,
}

/// G and the embedding E.
#[derive(Debug)]
pub struct SentenceGenerator {
    w: Tensor,
    init: nn::Linear,
    cell: nn::GRU,
    proj: nn::Linear,
    length: i64,
    beta: f64,
    unit_output: bool,
}

impl SentenceGenerator {
    /// The generator for `cfg` over `vocab`.
    pub fn new(p: &nn::Path, cfg: &GeneratorConfig, vocab: &Vocabulary) -> SentenceGenerator {
        let z = cfg.latent();
        SentenceGenerator {
            w: p.var("embed", &[vocab.len(), cfg.embed], nn::Init::Randn { mean: 0.0, stdev: 1.0 }),
            init: nn::linear(p / "init", z, cfg.hidden, Default::default()),
            cell: nn::gru(p / "cell", z + cfg.embed, cfg.hidden, Default::default()),
            proj: nn::linear(p / "proj", cfg.hidden, cfg.embed, Default::default()),
            length: vocab.length,
            beta: cfg.beta,
            unit_output: cfg.unit_output,
        }
    }

    /// E: the embedding, unit rows `[V, embed]`.
    pub fn embedding(&self) -> Tensor {
        unit_rows(&self.w)
    }

    /// Writes a sentence for each latent `[B, noise + code]`.
    pub fn generate(&self, latents: &Tensor) -> Generated {
        let e = self.embedding();
        let b = latents.size()[0];
        let mut state = nn::GRUState(latents.apply(&self.init).tanh().unsqueeze(0));
        let mut prev = Tensor::zeros([b, e.size()[1]], (Kind::Float, latents.device()));
        let (mut ids, mut rows, mut raw, mut snapped) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for _ in 0..self.length {
            state = self.cell.step(&Tensor::cat(&[latents, &prev], 1), &state);
            let g = state.value().squeeze_dim(0).apply(&self.proj);
            let g = if self.unit_output { unit_rows(&g) } else { g };
            let (idx, q) = nearest(&g, &e);
            let st = straight_through(&g, &q);
            prev = st.shallow_clone();
            ids.push(idx);
            rows.push(st);
            raw.push(g);
            snapped.push(q);
        }
        let vq = vq_loss(&Tensor::stack(&raw, 1), &Tensor::stack(&snapped, 1), self.beta);
        Generated { ids: Tensor::stack(&ids, 1), rows: Tensor::stack(&rows, 1), vq }
    }
}

/// The figures of a batch of generated sentences.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stats {
    /// sentences
    pub sentences: usize,
    /// that the grammar parses
    pub parsed: usize,
    /// that are texts of the family
    pub in_family: usize,
    /// distinct programs among the parsed
    pub programs: usize,
    /// distinct family meanings among the family's texts
    pub meanings: usize,
    /// the family's meanings
    pub family_meanings: usize,
    /// distinct sentences
    pub distinct: usize,
}

impl Stats {
    /// Share of sentences that parse.
    pub fn parse_rate(&self) -> f64 {
        self.parsed as f64 / self.sentences.max(1) as f64
    }
    /// Share of sentences that are texts of the family.
    pub fn family_rate(&self) -> f64 {
        self.in_family as f64 / self.sentences.max(1) as f64
    }
    /// Share of the family's meanings reached.
    pub fn coverage(&self) -> f64 {
        self.meanings as f64 / self.family_meanings.max(1) as f64
    }
}

/// One generated sentence, read by the grammar and looked up in the family.
#[derive(Debug, Clone, PartialEq)]
pub struct Sentence {
    /// the text
    pub text: String,
    /// its program, or the grammar's located error
    pub program: Result<Program, String>,
    /// the family meaning, when the text is one of the family's
    pub meaning: Option<usize>,
}

/// A trained generator with its vocabulary and family, for decoding.
pub struct Decoder {
    /// the configuration it was trained with
    pub config: GeneratorConfig,
    /// its vocabulary
    pub vocab: Vocabulary,
    /// the family's instructions
    pub set: InstructionSet,
    /// G and E
    pub gen: SentenceGenerator,
    by_tokens: HashMap<Vec<i64>, usize>,
    _vs: nn::VarStore,
}

impl std::fmt::Debug for Decoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Decoder").field("family", &self.config.family).field("vocab", &self.vocab.len()).finish()
    }
}

fn family_set(name: &str) -> Result<InstructionSet, TrainError> {
    let fam = Family::resolve(name).map_err(|e| TrainError::Config(format!("family `{name}`: {e}")))?;
    fam.instructions().map_err(|e| TrainError::Config(format!("family `{name}`: {e}")))
}

fn by_tokens(set: &InstructionSet, vocab: &Vocabulary) -> HashMap<Vec<i64>, usize> {
    set.instructions().iter().filter_map(|i| Some((vocab.encode(&i.text)?, i.meaning))).collect()
}

impl Decoder {
    /// Loads the generator of a run directory (its `config.toml` and checkpoint).
    pub fn load(run: &Path) -> Result<Decoder, TrainError> {
        let dir =
            if run.ends_with("checkpoint") { run.parent().unwrap_or(run).to_path_buf() } else { run.to_path_buf() };
        let config = GeneratorConfig::load(&dir.join("config.toml"))?;
        let ck = find_checkpoint(&dir).ok_or_else(|| TrainError::Checkpoint {
            path: dir.display().to_string(),
            reason: "no checkpoint (checkpoint/state.json) in this run directory".into(),
        })?;
        let state = RunState::read(&ck)?;
        let set = family_set(&config.family)?;
        let mut vs = nn::VarStore::new(BUILD_DEVICE);
        let gen = SentenceGenerator::new(&vs.root(), &config, &state.vocab);
        vs.load(ck.join("generator.safetensors"))?;
        Ok(Decoder { by_tokens: by_tokens(&set, &state.vocab), config, vocab: state.vocab, set, gen, _vs: vs })
    }

    /// Decodes latents `[B, noise + code]` into sentences.
    pub fn decode(&self, latents: &Tensor) -> Vec<Sentence> {
        let ids = tch::no_grad(|| self.gen.generate(latents).ids);
        read_sentences(&ids, &self.vocab, &self.by_tokens)
    }

    /// `n` latents from the prior, seeded.
    pub fn sample_latents(&self, n: i64, seed: u64) -> Tensor {
        sample_latents(&self.config, n, seed).0
    }
}

fn read_sentences(ids: &Tensor, vocab: &Vocabulary, by_tokens: &HashMap<Vec<i64>, usize>) -> Vec<Sentence> {
    let (b, m) = (ids.size()[0], ids.size()[1]);
    let flat: Vec<i64> = Vec::try_from(ids.reshape([-1])).expect("int64 ids");
    (0..b as usize)
        .map(|r| {
            let row = &flat[r * m as usize..(r + 1) * m as usize];
            let toks = vocab.tokens(row);
            let text = detokenize(&toks);
            let mut key: Vec<i64> = row.iter().copied().take_while(|&i| i != EOS).collect();
            key.resize(m as usize, EOS);
            let program = crate::lang::parse(&text).map_err(|e| e.to_string());
            Sentence { meaning: by_tokens.get(&key).copied(), program, text }
        })
        .collect()
}

/// The figures of decoded sentences against a family of `family_meanings` meanings.
pub fn stats(sentences: &[Sentence], family_meanings: usize) -> Stats {
    let mut programs = HashSet::new();
    let mut meanings = HashSet::new();
    let mut distinct = HashSet::new();
    let mut s = Stats { sentences: sentences.len(), family_meanings, ..Default::default() };
    for x in sentences {
        distinct.insert(x.text.as_str());
        if let Ok(p) = &x.program {
            s.parsed += 1;
            programs.insert(p.clone());
        }
        if let Some(m) = x.meaning {
            s.in_family += 1;
            meanings.insert(m);
        }
    }
    s.programs = programs.len();
    s.meanings = meanings.len();
    s.distinct = distinct.len();
    s
}

/// `n` latents (z ~ N(0, I), c ~ U[−1, 1]) and their codes, from a generator seeded by `seed`.
pub fn sample_latents(cfg: &GeneratorConfig, n: i64, seed: u64) -> (Tensor, Tensor) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let z = super::train::standard_normals(&mut rng, (n * cfg.noise) as usize);
    let c: Vec<f32> = (0..n * cfg.code).map(|_| rng.random_range(-1.0f32..=1.0)).collect();
    let z = Tensor::from_slice(&z).view([n, cfg.noise]);
    let c = Tensor::from_slice(&c).view([n, cfg.code]);
    (Tensor::cat(&[&z, &c], 1), c)
}

/// Progress of a run (`checkpoint/state.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunState {
    /// steps done
    pub steps: usize,
    /// the vocabulary the networks were built for
    pub vocab: Vocabulary,
    /// wall-clock seconds spent so far
    pub wall_s: f64,
}

impl RunState {
    fn read(ck: &Path) -> Result<RunState, TrainError> {
        let p = ck.join("state.json");
        let text =
            std::fs::read_to_string(&p).map_err(|error| TrainError::Io { path: p.display().to_string(), error })?;
        serde_json::from_str(&text)
            .map_err(|e| TrainError::Checkpoint { path: p.display().to_string(), reason: e.to_string() })
    }
}

/// Losses of one training step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepLosses {
    /// ℓ_D
    pub d: f64,
    /// ℓ_Q (at the discriminator step)
    pub q: f64,
    /// ℓ_G (all three terms)
    pub g: f64,
    /// ℓ_VQ (at the generator step)
    pub vq: f64,
    /// mean D of real sentences
    pub d_real: f64,
    /// mean D of generated sentences
    pub d_fake: f64,
}

/// The generator, the critic, their optimisers and the data.
pub struct GeneratorTrainer {
    /// the configuration
    pub cfg: GeneratorConfig,
    /// vocabulary
    pub vocab: Vocabulary,
    /// the family's instructions
    pub set: InstructionSet,
    /// real sentences `[sentences, m]`
    pub data: Tensor,
    /// G and E
    pub gen: SentenceGenerator,
    /// D and Q
    pub critic: Critic,
    vs_g: nn::VarStore,
    vs_d: nn::VarStore,
    adam_g: Adam,
    adam_d: Adam,
    by_tokens: HashMap<Vec<i64>, usize>,
    /// progress
    pub state: RunState,
    device: Device,
}

impl std::fmt::Debug for GeneratorTrainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GeneratorTrainer").field("steps", &self.state.steps).finish()
    }
}

impl GeneratorTrainer {
    /// Draws the data and builds fresh networks.
    pub fn new(cfg: GeneratorConfig) -> Result<GeneratorTrainer, TrainError> {
        cfg.validate()?;
        let set = family_set(&cfg.family)?;
        if set.is_empty() {
            return Err(TrainError::Config(format!("family `{}` has no instructions", cfg.family)));
        }
        let vocab = Vocabulary::of(&set);
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let mut rows = Vec::with_capacity(cfg.sentences * vocab.length as usize);
        for _ in 0..cfg.sentences {
            let i = rng.random_range(0..set.len());
            rows.extend(vocab.encode(&set.instructions()[i].text).expect("the vocabulary holds every text"));
        }
        let data = Tensor::from_slice(&rows).view([cfg.sentences as i64, vocab.length]);
        tch::manual_seed(cfg.seed as i64);
        let vs_g = nn::VarStore::new(BUILD_DEVICE);
        let gen = SentenceGenerator::new(&vs_g.root(), &cfg, &vocab);
        let vs_d = nn::VarStore::new(BUILD_DEVICE);
        let critic = Critic::new(&vs_d.root(), &cfg, vocab.length);
        let adam_g = Adam::new(&vs_g, cfg.lr_g).with_betas(cfg.adam_beta1, 0.999);
        let adam_d = Adam::new(&vs_d, cfg.lr_d).with_betas(cfg.adam_beta1, 0.999);
        let by_tokens = by_tokens(&set, &vocab);
        let state = RunState { steps: 0, vocab: vocab.clone(), wall_s: 0.0 };
        Ok(GeneratorTrainer {
            cfg,
            vocab,
            set,
            data,
            gen,
            critic,
            vs_g,
            vs_d,
            adam_g,
            adam_d,
            by_tokens,
            state,
            device: BUILD_DEVICE,
        })
    }

    /// Moves G, E, D, Q, the data and the optimisers' moments to `device` ([`super::device`]).
    pub fn to_device(&mut self, device: Device) {
        self.vs_g.set_device(device);
        self.vs_d.set_device(device);
        self.adam_g.to_device(device);
        self.adam_d.to_device(device);
        self.data = self.data.to_device(device);
        self.device = device;
    }

    /// Where the networks run.
    pub fn device(&self) -> Device {
        self.device
    }

    /// One discriminator step and one generator step.
    pub fn step(&mut self) -> StepLosses {
        let seed = self.cfg.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ self.state.steps as u64;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n = self.data.size()[0];
        let rows: Vec<i64> = (0..self.cfg.batch).map(|_| rng.random_range(0..n)).collect();
        let real_ids = self.data.index_select(0, &super::device::indices(&rows, self.device));
        let (lat_d, c_d) = sample_latents(&self.cfg, self.cfg.batch, rng.random());
        let (lat_g, c_g) = sample_latents(&self.cfg, self.cfg.batch, rng.random());
        let on = |t: Tensor| t.to_device(self.device);
        let (lat_d, c_d, lat_g, c_g) = (on(lat_d), on(c_d), on(lat_g), on(c_g));

        // D and Q
        let fake = tch::no_grad(|| self.gen.generate(&lat_d).rows);
        let e = tch::no_grad(|| self.gen.embedding());
        let real = e.index_select(0, &real_ids.view([-1])).view([self.cfg.batch, self.vocab.length, self.cfg.embed]);
        // one pass over the generated and the real sentences together
        let (d_both, q_both) = self.critic.forward(&Tensor::cat(&[&fake, &real], 0), true);
        let b = self.cfg.batch;
        let (d_fake, d_real, q_fake) = (d_both.narrow(0, 0, b), d_both.narrow(0, b, b), q_both.narrow(0, 0, b));
        let l_d = hinge_d(&d_fake, &d_real);
        let l_q = huber(&q_fake, &c_d, self.cfg.huber_delta);
        self.adam_d.zero_grad();
        (&l_d + &l_q).backward();
        self.adam_d.step();

        // G and E
        let out = self.gen.generate(&lat_g);
        let (d_gen, q_gen) = self.critic.forward(&out.rows, false);
        let l_g = -d_gen.mean(Kind::Float) + huber(&q_gen, &c_g, self.cfg.huber_delta) + &out.vq;
        self.adam_g.zero_grad();
        l_g.backward();
        self.adam_g.step();
        self.state.steps += 1;
        StepLosses {
            d: l_d.double_value(&[]),
            q: l_q.double_value(&[]),
            g: l_g.double_value(&[]),
            vq: out.vq.double_value(&[]),
            d_real: d_real.mean(Kind::Float).double_value(&[]),
            d_fake: d_fake.mean(Kind::Float).double_value(&[]),
        }
    }

    /// Decodes `n` latents drawn with `seed` and counts what they are.
    pub fn evaluate(&self, n: usize, seed: u64) -> Stats {
        let (lat, _) = sample_latents(&self.cfg, n as i64, seed);
        let ids = tch::no_grad(|| self.gen.generate(&lat.to_device(self.device)).ids);
        stats(&read_sentences(&ids, &self.vocab, &self.by_tokens), self.set.meanings().len())
    }

    /// Writes both networks, both optimisers and the progress atomically.
    pub fn save_checkpoint(&self, dir: &Path) -> Result<(), TrainError> {
        write_checkpoint(dir, |new| {
            self.vs_g.save(new.join("generator.safetensors"))?;
            self.vs_d.save(new.join("critic.safetensors"))?;
            self.adam_g.save(&new.join("adam_g.safetensors"))?;
            self.adam_d.save(&new.join("adam_d.safetensors"))?;
            let p = new.join("state.json");
            std::fs::write(&p, serde_json::to_string_pretty(&self.state).expect("state serializes"))
                .map_err(|error| TrainError::Io { path: p.display().to_string(), error })
        })
    }

    /// Restores what [`Self::save_checkpoint`] wrote.
    pub fn load_checkpoint(&mut self, dir: &Path) -> Result<(), TrainError> {
        let ck = find_checkpoint(dir).ok_or_else(|| TrainError::Checkpoint {
            path: dir.display().to_string(),
            reason: "no checkpoint (checkpoint/state.json) in this run directory".into(),
        })?;
        let state = RunState::read(&ck)?;
        if state.vocab != self.vocab {
            return Err(TrainError::Checkpoint {
                path: ck.display().to_string(),
                reason: format!(
                    "its vocabulary ({} tokens) is not the family's ({})",
                    state.vocab.len(),
                    self.vocab.len()
                ),
            });
        }
        self.vs_g.load(ck.join("generator.safetensors"))?;
        self.vs_d.load(ck.join("critic.safetensors"))?;
        self.adam_g.load(&ck.join("adam_g.safetensors"))?;
        self.adam_d.load(&ck.join("adam_d.safetensors"))?;
        self.state = state;
        Ok(())
    }
}

/// The best metrics row so far, kept as a run directory of its own in
/// `<run>/best/` (`config.toml`, `checkpoint/`, `best.json`), so that
/// `hal generate --checkpoint <run>/best` and `--generator <run>/best` read
/// it like any run. GAN training swings (the shares of a row can fall by
/// half in 250 steps, `docs/results/generator.md`), so the last step is not
/// the generator to use. Best is the largest product of the row's share of
/// family texts and its share of the family's meanings reached: a generator
/// for a high level must both name instructions and cover them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Best {
    /// the step after which the row was written
    pub step: usize,
    /// its share of generated sentences that are texts of the family
    pub family_rate: f64,
    /// its share of the family's meanings reached
    pub coverage: f64,
}

impl Best {
    /// family share × coverage
    pub fn score(&self) -> f64 {
        self.family_rate * self.coverage
    }

    /// The best row recorded in `run/best/best.json`, if any.
    pub fn read(run: &Path) -> Option<Best> {
        let text = std::fs::read_to_string(run.join("best").join("best.json")).ok()?;
        serde_json::from_str(&text).ok()
    }

    fn save(&self, t: &GeneratorTrainer, run: &Path) -> Result<(), TrainError> {
        use super::train::io_err;
        let dir = run.join("best");
        std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
        t.save_checkpoint(&dir)?;
        let cfg = dir.join("config.toml");
        std::fs::write(&cfg, toml::to_string(&t.cfg).expect("config serializes")).map_err(io_err(&cfg))?;
        // written last: a kill before it leaves the previous row's score, never a better one
        let json = dir.join("best.json");
        std::fs::write(&json, serde_json::to_string_pretty(self).expect("serializes")).map_err(io_err(&json))
    }
}

/// The metrics CSV header.
pub const METRICS_HEADER: &str =
    "step,loss_d,loss_q,loss_g,loss_vq,d_real,d_fake,parse_rate,family_rate,programs,meanings,coverage,distinct,wall_s";

/// Trains (or resumes) a generator in `dir` on `device`, writing metrics,
/// curves and checkpoints.
pub fn train(
    cfg: GeneratorConfig,
    dir: &Path,
    device: Device,
    quiet: bool,
    out: &mut impl Write,
) -> Result<GeneratorTrainer, TrainError> {
    let io = |p: &Path| {
        let p = p.display().to_string();
        move |error| TrainError::Io { path: p.clone(), error }
    };
    if cfg.threads > 0 {
        tch::set_num_threads(cfg.threads);
    }
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let cfg_path = dir.join("config.toml");
    let mut t = GeneratorTrainer::new(cfg.clone())?;
    t.to_device(device);
    let metrics = dir.join("metrics.csv");
    if find_checkpoint(dir).is_some() {
        let saved = GeneratorConfig::load(&cfg_path)?;
        if (GeneratorConfig { steps: cfg.steps, ..saved.clone() }) != cfg {
            return Err(TrainError::Checkpoint {
                path: dir.display().to_string(),
                reason: "this run was made with another configuration (only `steps` may change on resume)".into(),
            });
        }
        t.load_checkpoint(dir)?;
        // rows are numbered by the step after which they were written
        super::train::truncate_metrics(&metrics, t.state.steps + 1)?;
        writeln!(out, "resuming {} at step {}", dir.display(), t.state.steps).map_err(io(dir))?;
    } else {
        std::fs::write(&cfg_path, toml::to_string(&cfg).expect("config serializes")).map_err(io(&cfg_path))?;
    }
    writeln!(
        out,
        "generator {}: family {} ({} texts, {} meanings, {} tokens, sentences of {}), {} sentences drawn, {} steps, \
         device {}",
        dir.display(),
        cfg.family,
        t.set.len(),
        t.set.meanings().len(),
        t.vocab.len(),
        t.vocab.length,
        cfg.sentences,
        cfg.steps,
        super::device::name(device)
    )
    .map_err(io(dir))?;
    let mut best = Best::read(dir);
    let bar = if quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(cfg.steps as u64) };
    bar.set_position(t.state.steps as u64);
    let start = std::time::Instant::now();
    let wall0 = t.state.wall_s;
    while t.state.steps < cfg.steps {
        let l = t.step();
        bar.inc(1);
        let s = t.state.steps;
        if s % cfg.log_every == 0 || s == cfg.steps {
            t.state.wall_s = wall0 + start.elapsed().as_secs_f64();
            let st = t.evaluate(cfg.eval_latents, 1_000_000 + s as u64);
            let new = !metrics.exists();
            let mut f = std::fs::OpenOptions::new().create(true).append(true).open(&metrics).map_err(io(&metrics))?;
            if new {
                writeln!(f, "{METRICS_HEADER}").map_err(io(&metrics))?;
            }
            writeln!(
                f,
                "{s},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.4},{:.4},{},{},{:.4},{},{:.1}",
                l.d,
                l.q,
                l.g,
                l.vq,
                l.d_real,
                l.d_fake,
                st.parse_rate(),
                st.family_rate(),
                st.programs,
                st.meanings,
                st.coverage(),
                st.distinct,
                t.state.wall_s
            )
            .map_err(io(&metrics))?;
            let line = format!(
                "step {s:>6}  ℓ_D {:.3}  ℓ_G {:.3}  ℓ_VQ {:.4}  parse {:>5.1} %  family {:>5.1} %  meanings {}/{}",
                l.d,
                l.g,
                l.vq,
                100.0 * st.parse_rate(),
                100.0 * st.family_rate(),
                st.meanings,
                st.family_meanings
            );
            if quiet {
                writeln!(out, "{line}").map_err(io(dir))?;
            } else {
                bar.set_message(line);
            }
            let row = Best { step: s, family_rate: st.family_rate(), coverage: st.coverage() };
            if row.score() > best.as_ref().map_or(0.0, Best::score) {
                row.save(&t, dir)?;
                best = Some(row);
            }
        }
        if s % cfg.checkpoint_every == 0 || s == cfg.steps {
            t.state.wall_s = wall0 + start.elapsed().as_secs_f64();
            t.save_checkpoint(dir)?;
        }
    }
    bar.finish_and_clear();
    write_curve(&metrics, dir, &format!("sentence generator, {}", cfg.family))?;
    Ok(t)
}

/// `learning_curve.png/.svg`: the shares that parse and that are family texts,
/// and the meanings reached, against training steps.
pub fn write_curve(csv: &Path, dir: &Path, title: &str) -> Result<(), TrainError> {
    use crate::viz::plot::{read_columns, Chart, Series};
    let cols = read_columns(csv, &["step", "parse_rate", "family_rate", "coverage"])?;
    let pts = |y: &[f64]| -> Vec<(f64, f64)> { cols[0].iter().copied().zip(y.iter().map(|v| v * 100.0)).collect() };
    let chart = Chart {
        title: title.to_string(),
        x_label: "training steps".into(),
        y_label: "% of generated sentences / of meanings".into(),
        series: vec![
            Series::line("parse", pts(&cols[1])),
            Series::line("texts of the family", pts(&cols[2])),
            Series::line("meanings reached", pts(&cols[3])),
        ],
    };
    chart.write(&dir.join("learning_curve.png"), 720, 440)?;
    chart.write(&dir.join("learning_curve.svg"), 720, 440)?;
    Ok(())
}

/// Arguments of `hal train generator`.
#[derive(Debug, clap::Args)]
pub struct TrainGeneratorArgs {
    /// configuration file (TOML; default: the built-in values = configs/generator.toml)
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// the family to draw sentences from (a shipped name or a .family file)
    #[arg(long)]
    pub family: Option<String>,
    /// `quick`: 3,000 steps, a first look in minutes
    #[arg(long, value_parser = ["quick"])]
    pub preset: Option<String>,
    /// seed
    #[arg(long)]
    pub seed: Option<u64>,
    /// training steps (overrides the configuration)
    #[arg(long)]
    pub steps: Option<usize>,
    /// run directory (an existing run there is resumed)
    #[arg(long)]
    pub out: PathBuf,
    /// no progress bar (a line per metrics row instead)
    #[arg(long)]
    pub quiet: bool,
    /// where the networks run
    #[arg(long, value_enum, default_value = "cpu")]
    pub device: super::device::DeviceChoice,
}

/// Runs `hal train generator`.
pub fn train_cli(args: &TrainGeneratorArgs, out: &mut impl Write) -> miette::Result<()> {
    let mut cfg = match &args.config {
        Some(p) => GeneratorConfig::load(p)?,
        None => GeneratorConfig::default(),
    };
    if args.preset.as_deref() == Some("quick") {
        cfg = cfg.quick();
    }
    if let Some(f) = &args.family {
        cfg.family = f.clone();
    }
    if let Some(s) = args.seed {
        cfg.seed = s;
    }
    if let Some(s) = args.steps {
        cfg.steps = s;
    }
    let device = args.device.resolve().map_err(|e| miette::miette!("{e}"))?;
    let t = train(cfg, &args.out, device, args.quiet, out)?;
    let st = t.evaluate(10_000, 7);
    writeln!(out, "{}", describe(&st)).map_err(|e| miette::miette!("{e}"))?;
    writeln!(out, "run directory {} ({:.0} s)", args.out.display(), t.state.wall_s)
        .map_err(|e| miette::miette!("{e}"))?;
    if let Some(b) = Best::read(&args.out) {
        writeln!(
            out,
            "best metrics row: step {} ({:.1} % family texts, {:.1} % of the meanings), kept in {}",
            b.step,
            100.0 * b.family_rate,
            100.0 * b.coverage,
            args.out.join("best").display()
        )
        .map_err(|e| miette::miette!("{e}"))?;
    }
    Ok(())
}

/// One line of figures.
pub fn describe(s: &Stats) -> String {
    format!(
        "{} latents: {:.1} % parse, {:.1} % are texts of the family, {} distinct programs, {} of {} meanings ({:.1} %), {} distinct sentences",
        s.sentences,
        100.0 * s.parse_rate(),
        100.0 * s.family_rate(),
        s.programs,
        s.meanings,
        s.family_meanings,
        100.0 * s.coverage(),
        s.distinct
    )
}

/// Arguments of `hal generate`.
#[derive(Debug, clap::Args)]
pub struct GenerateArgs {
    /// a run of `hal train generator`
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// a latent to decode: noise then code, comma-separated (10 numbers by default)
    #[arg(long, allow_hyphen_values = true)]
    pub latent: Option<String>,
    /// sentences from latents drawn from the prior
    #[arg(short = 'n', long, default_value_t = 20)]
    pub n: usize,
    /// seed of the drawn latents
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// print each sentence's program (or the grammar's error) after a tab
    #[arg(long)]
    pub programs: bool,
    /// print the figures of N drawn latents instead of sentences
    #[arg(long, value_name = "N")]
    pub stats: Option<usize>,
    /// sweep each code dimension over −1 … 1 with the rest of the latent at 0
    #[arg(long)]
    pub sweep: bool,
}

/// Parses `--latent`.
pub fn parse_latent(text: &str, width: i64) -> Result<Tensor, String> {
    let v: Vec<f32> = text
        .split(',')
        .enumerate()
        .map(|(i, s)| {
            s.trim().parse::<f32>().map_err(|_| format!("--latent: item {} `{}` is not a number", i + 1, s.trim()))
        })
        .collect::<Result<_, _>>()?;
    if v.len() as i64 != width {
        return Err(format!(
            "--latent: {} numbers given, the generator's latent has {width} (noise then code)",
            v.len()
        ));
    }
    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
        return Err(format!("--latent: {x} is not finite"));
    }
    Ok(Tensor::from_slice(&v).view([1, width]))
}

fn print_sentences(
    d: &Decoder,
    lat: &Tensor,
    programs: bool,
    prefix: &[String],
    out: &mut impl Write,
) -> std::io::Result<()> {
    for (i, s) in d.decode(lat).iter().enumerate() {
        let head = prefix.get(i).map(|p| format!("{p}\t")).unwrap_or_default();
        if programs {
            let prog = match &s.program {
                Ok(p) => p.to_string(),
                Err(e) => format!("error: {}", e.lines().next().unwrap_or("")),
            };
            writeln!(out, "{head}{}\t{prog}", s.text)?;
        } else {
            writeln!(out, "{head}{}", s.text)?;
        }
    }
    Ok(())
}

/// Runs `hal generate`.
pub fn generate_cli(args: &GenerateArgs, out: &mut impl Write) -> miette::Result<()> {
    let d = Decoder::load(&args.checkpoint)?;
    let width = d.config.latent();
    let io = |e: std::io::Error| miette::miette!("{e}");
    if let Some(n) = args.stats {
        let lat = d.sample_latents(n as i64, args.seed);
        let st = stats(&d.decode(&lat), d.set.meanings().len());
        writeln!(out, "{}", describe(&st)).map_err(io)?;
        return Ok(());
    }
    if args.sweep {
        let steps = [-1.0f32, -0.5, 0.0, 0.5, 1.0];
        for k in 0..d.config.code {
            writeln!(out, "code {k}:").map_err(io)?;
            let mut v = vec![0f32; (width * steps.len() as i64) as usize];
            for (r, x) in steps.iter().enumerate() {
                v[r * width as usize + (d.config.noise + k) as usize] = *x;
            }
            let lat = Tensor::from_slice(&v).view([steps.len() as i64, width]);
            let labels: Vec<String> = steps.iter().map(|x| format!("  c{k} = {x:+.1}")).collect();
            print_sentences(&d, &lat, args.programs, &labels, out).map_err(io)?;
        }
        return Ok(());
    }
    let lat = match &args.latent {
        Some(t) => parse_latent(t, width).map_err(|e| miette::miette!("{e}"))?,
        None => d.sample_latents(args.n as i64, args.seed),
    };
    print_sentences(&d, &lat, args.programs, &[], out).map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(v: &[f32], shape: &[i64]) -> Tensor {
        Tensor::from_slice(v).view(shape)
    }

    #[test]
    fn the_shipped_config_spells_out_the_defaults() {
        let p = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/generator.toml"));
        let c = GeneratorConfig::load(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert_eq!(c, GeneratorConfig::default());
    }

    #[test]
    fn nearest_picks_the_closest_row() {
        let e = t(&[1.0, 0.0, 0.0, 1.0, -1.0, 0.0], &[3, 2]);
        let g = t(&[0.9, 0.2, 0.1, 0.8, -0.7, -0.1, 0.0, -1.0], &[4, 2]);
        let (idx, rows) = nearest(&g, &e);
        assert_eq!(Vec::<i64>::try_from(&idx).unwrap(), vec![0, 1, 2, 0]);
        assert_eq!(Vec::<f32>::try_from(rows.reshape([-1])).unwrap(), vec![1.0, 0.0, 0.0, 1.0, -1.0, 0.0, 1.0, 0.0]);
    }

    #[test]
    fn the_straight_through_estimate_is_the_row_forward_and_the_identity_backward() {
        let g = t(&[0.3, -0.2], &[1, 2]).set_requires_grad(true);
        let q = t(&[1.0, 0.0], &[1, 2]);
        let st = straight_through(&g, &q);
        assert_eq!(Vec::<f32>::try_from(st.reshape([-1])).unwrap(), vec![1.0, 0.0]);
        (&st * t(&[2.0, 3.0], &[1, 2])).sum(Kind::Float).backward();
        assert_eq!(Vec::<f32>::try_from(g.grad().reshape([-1])).unwrap(), vec![2.0, 3.0]);
    }

    #[test]
    fn the_vq_loss_matches_hand_computed_values_and_splits_its_gradients() {
        // g = (0.5, 0), q = (1, 0): ‖g − q‖² = 0.25; loss = 0.25 + β·0.25
        let g = t(&[0.5, 0.0], &[1, 2]).set_requires_grad(true);
        let q = t(&[1.0, 0.0], &[1, 2]).set_requires_grad(true);
        let l = vq_loss(&g, &q, 0.25);
        assert!((l.double_value(&[]) - 0.3125).abs() < 1e-6);
        l.backward();
        // d/dq of ‖sg[g] − q‖² = 2(q − g) = (1, 0); d/dg of β‖g − sg[q]‖² = 2β(g − q) = (−0.25, 0)
        assert_eq!(Vec::<f32>::try_from(q.grad().reshape([-1])).unwrap(), vec![1.0, 0.0]);
        assert_eq!(Vec::<f32>::try_from(g.grad().reshape([-1])).unwrap(), vec![-0.25, 0.0]);
    }

    #[test]
    fn hinge_and_huber_match_hand_computed_values() {
        // fake D = (−2, 0.5): max(0, 1 + d) = (0, 1.5), mean 0.75; real D = (2, 0): max(0, 1 − d) = (0, 1), mean 0.5
        let l = hinge_d(&t(&[-2.0, 0.5], &[2]), &t(&[2.0, 0.0], &[2]));
        assert!((l.double_value(&[]) - 1.25).abs() < 1e-6);
        // errors 0.5 and 3 with δ = 1: 0.5·0.25 = 0.125 and 1·(3 − 0.5) = 2.5, mean 1.3125
        let h = huber(&t(&[0.5, 3.0], &[2]), &t(&[0.0, 0.0], &[2]), 1.0);
        assert!((h.double_value(&[]) - 1.3125).abs() < 1e-6);
    }

    #[test]
    fn the_embedding_has_unit_rows_after_training_steps() {
        let cfg = GeneratorConfig { sentences: 64, batch: 8, hidden: 16, ..Default::default() };
        let mut tr = GeneratorTrainer::new(cfg).unwrap();
        for _ in 0..3 {
            tr.step();
        }
        let norms = tr.gen.embedding().norm_scalaropt_dim(2, [1], false);
        let v: Vec<f32> = Vec::try_from(norms).unwrap();
        assert!(v.iter().all(|n| (n - 1.0).abs() < 1e-5), "{v:?}");
    }

    #[test]
    fn the_positions_pool_weighs_each_position_and_the_mean_weighs_all_alike() {
        // D's final map over the pooled block output h [1, channels, m]: under
        // the mean, ∂D/∂h is the same at every position (W/m); under the
        // positions pool each position has its own weights.
        let vs = nn::VarStore::new(BUILD_DEVICE);
        tch::manual_seed(2);
        let base = GeneratorConfig { embed: 4, channels: 6, bottleneck: 3, code: 2, ..Default::default() };
        for pool in [Pool::Mean, Pool::Positions] {
            let c = Critic::new(&(vs.root() / format!("{pool:?}")), &GeneratorConfig { pool, ..base.clone() }, 9);
            let (d, q) = c.forward(&Tensor::randn([3, 9, 4], (Kind::Float, BUILD_DEVICE)), false);
            assert_eq!((d.size(), q.size()), (vec![3], vec![3, 2]));
            let h = Tensor::randn([1, 6, 9], (Kind::Float, BUILD_DEVICE)).set_requires_grad(true);
            c.d_out.forward(&c.reduce(&h), false).sum(Kind::Float).backward();
            let g = h.grad();
            let spread = (&g - g.narrow(2, 0, 1)).abs().max().double_value(&[]);
            match pool {
                Pool::Mean => assert!(spread < 1e-6, "one weight for all positions: {spread}"),
                Pool::Positions => assert!(spread > 1e-3, "a weight per position: {spread}"),
            }
        }
        let e = toml::from_str::<GeneratorConfig>("pool = \"max\"").unwrap_err().to_string();
        assert!(e.contains("max") && e.contains("mean") && e.contains("positions"), "{e}");
    }

    #[test]
    fn the_window_convolution_equals_libtorchs() {
        let vs = nn::VarStore::new(BUILD_DEVICE);
        tch::manual_seed(5);
        for k in [1, 3] {
            let c = SnConv1d::new(vs.root() / format!("c{k}"), 4, 6, k);
            tch::no_grad(|| c.b.shallow_clone().copy_(&Tensor::randn([6], (Kind::Float, BUILD_DEVICE))));
            let x = Tensor::randn([2, 4, 9], (Kind::Float, BUILD_DEVICE));
            let ours = c.forward(&x, false);
            let theirs = x.conv1d(&c.weight(false), Some(&c.b), [1], [k / 2], [1], 1);
            assert_eq!(ours.size(), vec![2, 6, 9]);
            let diff = (ours - theirs).abs().max().double_value(&[]);
            assert!(diff < 1e-5, "window {k}: {diff}");
        }
    }

    #[test]
    fn spectral_normalisation_brings_the_largest_singular_value_to_one() {
        let vs = nn::VarStore::new(BUILD_DEVICE);
        tch::manual_seed(3);
        let c = SnConv1d::new(vs.root() / "c", 5, 7, 3);
        let _ = tch::no_grad(|| c.w.shallow_clone().g_mul_scalar_(10.0));
        let mut w = c.weight(true);
        for _ in 0..50 {
            w = c.weight(true);
        }
        // the largest singular value of the normalised weight, by 500 power iterations in f64
        let wm = w.view([7, -1]).to_kind(Kind::Double).detach();
        let mut v = Tensor::ones([15], (Kind::Double, BUILD_DEVICE));
        for _ in 0..500 {
            let x = wm.tr().mv(&wm.mv(&v));
            v = &x / x.norm();
        }
        let top = wm.mv(&v).norm().double_value(&[]);
        assert!((top - 1.0).abs() < 1e-3, "largest singular value {top}");
    }

    #[test]
    fn sentences_round_trip_through_the_vocabulary_and_the_grammar() {
        let set = family_set("clevr_diverse").unwrap();
        let vocab = Vocabulary::of(&set);
        let text = &set.instructions()[17].text;
        let ids = vocab.encode(text).unwrap();
        assert_eq!(ids.len() as i64, vocab.length);
        assert_eq!(*ids.last().unwrap(), EOS);
        let back = detokenize(&vocab.tokens(&ids));
        assert_eq!(&back, text);
        let s = read_sentences(&Tensor::from_slice(&ids).view([1, -1]), &vocab, &by_tokens(&set, &vocab));
        assert_eq!(s[0].meaning, Some(set.instructions()[17].meaning));
        assert!(s[0].program.is_ok());
        // an empty sentence and word salad: neither parses nor is in the family
        let mut salad = vec![EOS; vocab.length as usize];
        let salad_txt = read_sentences(&Tensor::from_slice(&salad).view([1, -1]), &vocab, &by_tokens(&set, &vocab));
        assert!(salad_txt[0].program.is_err() && salad_txt[0].meaning.is_none());
        salad[0] = 3;
        salad[1] = 3;
        let s = read_sentences(&Tensor::from_slice(&salad).view([1, -1]), &vocab, &by_tokens(&set, &vocab));
        assert!(s[0].program.is_err() && s[0].meaning.is_none());
        let st = stats(&s, set.meanings().len());
        assert_eq!((st.sentences, st.parsed, st.in_family), (1, 0, 0));
    }

    #[test]
    fn a_resumed_run_continues_bit_for_bit() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = GeneratorConfig {
            sentences: 64,
            batch: 8,
            hidden: 16,
            steps: 4,
            log_every: 2,
            checkpoint_every: 2,
            eval_latents: 16,
            ..Default::default()
        };
        let whole = train(cfg.clone(), &dir.path().join("a"), Device::Cpu, true, &mut Vec::new()).unwrap();
        let half = GeneratorConfig { steps: 2, ..cfg.clone() };
        train(half, &dir.path().join("b"), Device::Cpu, true, &mut Vec::new()).unwrap();
        let resumed = train(cfg, &dir.path().join("b"), Device::Cpu, true, &mut Vec::new()).unwrap();
        let (a, b) = (whole.gen.embedding(), resumed.gen.embedding());
        assert!(a.equal(&b), "the resumed run's embedding differs");
        let lat = sample_latents(&whole.cfg, 8, 5).0;
        assert!(whole.gen.generate(&lat).ids.equal(&resumed.gen.generate(&lat).ids));
        let rows = std::fs::read_to_string(dir.path().join("b/metrics.csv")).unwrap();
        assert_eq!(rows.lines().count(), 3, "{rows}");
    }

    #[test]
    fn the_best_row_is_a_run_directory_that_decodes_like_the_trainer() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = GeneratorConfig { sentences: 64, batch: 8, hidden: 16, steps: 2, ..Default::default() };
        let mut t = GeneratorTrainer::new(cfg).unwrap();
        t.step();
        assert_eq!(Best::read(dir.path()), None);
        let row = Best { step: 1, family_rate: 0.5, coverage: 0.25 };
        row.save(&t, dir.path()).unwrap();
        assert_eq!(Best::read(dir.path()), Some(row));
        assert_eq!(row.score(), 0.125);
        let d = Decoder::load(&dir.path().join("best")).unwrap();
        let lat = sample_latents(&t.cfg, 8, 3).0;
        let texts = |s: Vec<Sentence>| s.into_iter().map(|x| x.text).collect::<Vec<_>>();
        let ours = read_sentences(&tch::no_grad(|| t.gen.generate(&lat).ids), &t.vocab, &t.by_tokens);
        assert_eq!(texts(d.decode(&lat)), texts(ours), "the best copy decodes as the trainer did");
    }

    #[test]
    fn the_shipped_generators_decode_to_their_recorded_figures() {
        // 1,000 latents of seed 0, as `hal generate --checkpoint <model> --stats 1000` prints
        // them (here: 338 family texts and 98 meanings; 646 and 161). Another CPU's float
        // kernels may snap a borderline row to another token, so a margin of 2 %.
        let mut got = vec![];
        for (model, family, meanings) in
            [("generator-diverse-colors-s0", 338, 98), ("generator-diverse-colors-positions-s0", 646, 161)]
        {
            let d = Decoder::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("models").join(model)).unwrap();
            let st = stats(&d.decode(&d.sample_latents(1000, 0)), d.set.meanings().len());
            assert_eq!(st.family_meanings, 240);
            assert!(st.in_family.abs_diff(family) <= 20 && st.meanings.abs_diff(meanings) <= 5, "{model}: {st:?}");
            got.push(st.in_family);
        }
        assert!(got[1] > got[0], "the positions pool writes more family texts: {got:?}");
    }

    #[test]
    fn bad_latents_and_configs_are_named() {
        assert!(parse_latent("1,2", 10).unwrap_err().contains("2 numbers given"));
        assert!(parse_latent("1,x,3", 3).unwrap_err().contains("item 2 `x`"));
        let e = GeneratorConfig { beta: -1.0, ..Default::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("generator.beta"), "{e}");
        let e = GeneratorTrainer::new(GeneratorConfig { family: "no_such_family".into(), ..Default::default() })
            .unwrap_err()
            .to_string();
        assert!(e.contains("no_such_family"), "{e}");
    }
}
