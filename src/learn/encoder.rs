//! Instruction encoders f₂ (paper Appendix E, "a recurrent neural network
//! with GRU … embeds the instruction g"; the alternatives of Appendix G).
//!
//! All encoders sit behind [`InstructionEncoder`], in two stages:
//! [`InstructionEncoder::prepare`] turns goal ids into parameter-free inputs
//! (it draws the random choices: which paraphrase of a meaning, which one-hot
//! bin), and [`InstructionEncoder::forward`] embeds them with the encoder's
//! weights. The double-DQN update prepares a batch once and runs the online
//! and the target network on the same inputs.
//!
//! - [`GruEncoder`] (*language*): word embedding → GRU; the last hidden state at
//!   each text's length. A meaning with several texts (paraphrases) is
//!   encoded from one drawn uniformly each time ([`InstructionEncoder::prepare`]),
//!   or from a given one ([`InstructionEncoder::prepare_texts`]: the text an
//!   environment holds for its goal). Optional dropout on the word
//!   embeddings and on the GRU's output, active only in training mode
//!   (the reference's encoder: embedding 8, dropout 0.5, GRU 32, dropout 0.5).
//! - [`OneHotEncoder`]: N bins per goal (Appendix G.1: 1, 4, 10, 20); every
//!   encoding drops the goal uniformly into one of its bins; the one-hot
//!   vector goes through a 2-layer MLP of 64 units (the first layer is an
//!   embedding lookup, which equals a linear layer on a one-hot vector).
//! - [`BowEncoder`]: token counts divided by the text length (Appendix G.3),
//!   then a 2-layer MLP of 64 units.
//! - [`LatentEncoder`] (*non-compositional*, Appendix G.2): a fixed table of
//!   vectors, one per text, from the sequence auto-encoder of
//!   [`super::autoencoder`]; frozen, it is not trained with the policy.
//!
//! Goal ids are meaning indices (`0..texts.len()`), each with at least one
//! text. The tokenizer lower-cases, splits on white space and keeps `;` `,`
//! `?` `.` as tokens of their own; the vocabulary is sorted, id 0 is padding.

use super::device::indices;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use tch::nn::{self, Module, RNN};
use tch::{Device, Kind, Tensor};

/// The texts of every goal (meaning), indexed by goal id.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalTexts {
    texts: Vec<Vec<String>>,
}

/// Errors building encoders.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum EncoderError {
    /// No goals.
    #[error("instruction encoder: the goal set is empty")]
    NoGoals,
    /// A goal without text.
    #[error("instruction encoder: goal {0} has no text")]
    NoText(usize),
    /// A text without tokens.
    #[error("instruction encoder: goal {goal} has an empty text")]
    EmptyText {
        /// goal id
        goal: usize,
    },
    /// An unsupported number of one-hot bins.
    #[error("instruction encoder: one-hot bins must be at least 1, got {0}")]
    Bins(usize),
    /// A spec string that names no encoder.
    #[error("unknown encoder `{0}` (expected language, onehot:N, bow or autoencoder)")]
    Unknown(String),
}

/// The encoders' tokenizer (see the module docs); it lives in the core, so
/// that code without libtorch (the Python package) splits texts the same way.
pub use crate::lang::words::tokenize;

impl GoalTexts {
    /// Goal `i` has the texts `texts[i]`.
    pub fn new(texts: Vec<Vec<String>>) -> Result<GoalTexts, EncoderError> {
        if texts.is_empty() {
            return Err(EncoderError::NoGoals);
        }
        for (g, t) in texts.iter().enumerate() {
            if t.is_empty() {
                return Err(EncoderError::NoText(g));
            }
            if t.iter().any(|s| tokenize(s).is_empty()) {
                return Err(EncoderError::EmptyText { goal: g });
            }
        }
        Ok(GoalTexts { texts })
    }

    /// These goals, then `more`'s, which take the ids after this set's.
    pub fn followed_by(&self, more: &GoalTexts) -> GoalTexts {
        GoalTexts { texts: self.texts.iter().chain(&more.texts).cloned().collect() }
    }

    /// The texts of an instruction set, grouped by meaning.
    pub fn of_set(set: &crate::family::InstructionSet) -> Result<GoalTexts, EncoderError> {
        let mut texts = vec![Vec::new(); set.meanings().len()];
        for i in set.instructions() {
            texts[i.meaning].push(i.text.clone());
        }
        GoalTexts::new(texts)
    }

    /// Number of goals.
    pub fn len(&self) -> usize {
        self.texts.len()
    }
    /// Always false (a goal set has at least one goal).
    pub fn is_empty(&self) -> bool {
        self.texts.is_empty()
    }
    /// The texts of goal `g`.
    pub fn texts(&self, g: usize) -> &[String] {
        &self.texts[g]
    }
    /// All texts in goal order, with the index of the first text of each goal.
    pub fn flat(&self) -> (Vec<&str>, Vec<usize>) {
        let mut all = Vec::new();
        let mut first = Vec::new();
        for t in &self.texts {
            first.push(all.len());
            all.extend(t.iter().map(String::as_str));
        }
        (all, first)
    }
    /// The sorted vocabulary (token → id, ids from 1; 0 is padding).
    pub fn vocabulary(&self) -> BTreeMap<String, i64> {
        let mut words: Vec<String> = self.texts.iter().flatten().flat_map(|t| tokenize(t)).collect();
        words.sort();
        words.dedup();
        words.into_iter().enumerate().map(|(i, w)| (w, i as i64 + 1)).collect()
    }
}

/// Parameter-free encoder input for a batch of goals.
#[derive(Debug)]
pub struct Prepared(pub Tensor);

impl Prepared {
    /// A shallow copy (shares storage).
    pub fn shallow_clone(&self) -> Prepared {
        Prepared(self.0.shallow_clone())
    }
}

/// An instruction encoder f₂: goal ids → embeddings `[batch, dim]`.
pub trait InstructionEncoder: std::fmt::Debug + Send {
    /// Width of the embedding.
    fn dim(&self) -> i64;
    /// Parameter-free inputs for `goals`, drawing paraphrases / bins from `rng`.
    fn prepare(&self, goals: &[u32], rng: &mut ChaCha8Rng) -> Prepared;
    /// Parameter-free inputs for `goals` read through the given texts (one
    /// index per goal, in [`GoalTexts::flat`] order, a text of that goal):
    /// the text held for a goal's life. An encoder that reads no text
    /// (one-hot) puts text `t` of goal `g` into bin `t mod bins` of `g`, so a
    /// held text holds its bin too.
    fn prepare_texts(&self, goals: &[u32], texts: &[u32]) -> Prepared;
    /// The embeddings of prepared inputs: `train` switches dropout on, and
    /// `false` (acting, evaluation, the target network) makes the encoding a
    /// function of its input; encoders without dropout ignore it.
    fn forward(&self, input: &Prepared, train: bool) -> Tensor;
    /// Whether [`Self::forward`] in training mode draws random numbers
    /// (dropout, from libtorch's generator).
    fn stochastic(&self) -> bool;
    /// Number of distinct prepared ids (texts, or one-hot rows): a prepared
    /// input is a vector of ids in `0..rows()`, and `forward` of it equals
    /// the rows of `forward` over all ids (the target network caches that).
    fn rows(&self) -> i64;
    /// Restrict the paraphrases drawn to texts with `allowed[text]`
    /// ([`TokenTable::restrict`]); encoders that do not read texts (one-hot)
    /// have nothing to restrict.
    fn restrict_texts(&mut self, allowed: &[bool]);
    /// Moves the encoder's tensors that are not variables of its var store
    /// (token tables, histograms) to `device`, where [`Self::prepare`] then
    /// makes its inputs; the var store's own [`nn::VarStore::set_device`]
    /// moves the weights ([`super::device`]).
    fn to_device(&mut self, device: Device);
}

/// Which encoder, as given on the command line (`language`, `onehot:N`, `bow`, `autoencoder`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum EncoderKind {
    /// GRU over tokens
    Language,
    /// one-hot with `bins` bins per goal
    OneHot {
        /// bins per goal
        bins: usize,
    },
    /// bag of words + MLP
    Bow,
    /// frozen sequence auto-encoder latents (non-compositional)
    Autoencoder,
}

impl std::str::FromStr for EncoderKind {
    type Err = EncoderError;
    fn from_str(s: &str) -> Result<Self, EncoderError> {
        match s {
            "language" | "gru" => Ok(EncoderKind::Language),
            "bow" => Ok(EncoderKind::Bow),
            "autoencoder" | "noncompositional" | "non-compositional" => Ok(EncoderKind::Autoencoder),
            "onehot" => Ok(EncoderKind::OneHot { bins: 1 }),
            _ => match s.strip_prefix("onehot:") {
                Some(n) => match n.parse::<usize>() {
                    Ok(b) if b >= 1 => Ok(EncoderKind::OneHot { bins: b }),
                    _ => Err(EncoderError::Bins(n.parse().unwrap_or(0))),
                },
                None => Err(EncoderError::Unknown(s.to_string())),
            },
        }
    }
}

impl TryFrom<String> for EncoderKind {
    type Error = EncoderError;
    fn try_from(s: String) -> Result<Self, EncoderError> {
        s.parse()
    }
}

impl From<EncoderKind> for String {
    fn from(k: EncoderKind) -> String {
        k.to_string()
    }
}

impl std::fmt::Display for EncoderKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EncoderKind::Language => f.write_str("language"),
            EncoderKind::OneHot { bins } => write!(f, "onehot:{bins}"),
            EncoderKind::Bow => f.write_str("bow"),
            EncoderKind::Autoencoder => f.write_str("autoencoder"),
        }
    }
}

/// Token table of all texts: `[n_texts, max_len]` ids (0-padded) and lengths.
#[derive(Debug)]
pub struct TokenTable {
    /// padded token ids
    pub tokens: Tensor,
    /// token count of each text
    pub lengths: Vec<i64>,
    /// first text index of each goal
    pub first: Vec<usize>,
    /// text count of each goal
    pub count: Vec<usize>,
    /// vocabulary size including padding
    pub vocab: i64,
    /// longest text
    pub max_len: i64,
    /// per goal, the text indices paraphrases are drawn from (all by default)
    pub pool: Vec<Vec<i64>>,
}

impl TokenTable {
    /// Tokenizes every text of `goals`.
    pub fn new(goals: &GoalTexts) -> TokenTable {
        let vocab = goals.vocabulary();
        let (all, first) = goals.flat();
        let toks: Vec<Vec<i64>> = all.iter().map(|t| tokenize(t).iter().map(|w| vocab[w]).collect()).collect();
        let max_len = toks.iter().map(Vec::len).max().unwrap_or(1) as i64;
        let mut flat = vec![0i64; toks.len() * max_len as usize];
        for (i, t) in toks.iter().enumerate() {
            flat[i * max_len as usize..i * max_len as usize + t.len()].copy_from_slice(t);
        }
        let pool =
            (0..goals.len()).map(|g| (first[g]..first[g] + goals.texts(g).len()).map(|i| i as i64).collect()).collect();
        TokenTable {
            pool,
            tokens: Tensor::from_slice(&flat).reshape([toks.len() as i64, max_len]),
            lengths: toks.iter().map(|t| t.len() as i64).collect(),
            first,
            count: (0..goals.len()).map(|g| goals.texts(g).len()).collect(),
            vocab: vocab.len() as i64 + 1,
            max_len,
        }
    }

    /// Draw paraphrases only among texts with `allowed[text]` (in
    /// [`GoalTexts::flat`] order); a goal without allowed text keeps all of its
    /// texts. Used to keep a split's test texts out of training.
    pub fn restrict(&mut self, allowed: &[bool]) {
        for g in 0..self.first.len() {
            let all: Vec<i64> = (self.first[g]..self.first[g] + self.count[g]).map(|i| i as i64).collect();
            let some: Vec<i64> =
                all.iter().copied().filter(|&i| allowed.get(i as usize).copied().unwrap_or(false)).collect();
            self.pool[g] = if some.is_empty() { all } else { some };
        }
    }

    /// The given text of each goal, checked (in debug builds) to be one of its texts.
    pub fn held(&self, goals: &[u32], texts: &[u32]) -> Vec<i64> {
        assert_eq!(goals.len(), texts.len(), "one text per goal");
        goals
            .iter()
            .zip(texts)
            .map(|(&g, &t)| {
                let (f, c) = (self.first[g as usize], self.count[g as usize]);
                debug_assert!((f..f + c).contains(&(t as usize)), "text {t} is not one of goal {g}'s");
                t as i64
            })
            .collect()
    }

    /// A text index for each goal: a paraphrase drawn uniformly.
    pub fn draw(&self, goals: &[u32], rng: &mut ChaCha8Rng) -> Vec<i64> {
        goals
            .iter()
            .map(|&g| {
                let p = &self.pool[g as usize];
                if p.len() > 1 {
                    p[rng.random_range(0..p.len())]
                } else {
                    p[0]
                }
            })
            .collect()
    }
}

/// The language encoder: embedding → GRU, last hidden state.
#[derive(Debug)]
pub struct GruEncoder {
    table: TokenTable,
    /// `table.lengths` as a tensor on `device`
    lengths: Tensor,
    device: Device,
    embed: nn::Embedding,
    gru: nn::GRU,
    hidden: i64,
    word_dropout: f64,
    gru_dropout: f64,
}

impl GruEncoder {
    /// Word embeddings of width `embed`, a GRU of `hidden` units.
    pub fn new(p: &nn::Path, goals: &GoalTexts, embed: i64, hidden: i64) -> GruEncoder {
        let table = TokenTable::new(goals);
        let embed = nn::embedding(p / "embed", table.vocab, embed, Default::default());
        let gru =
            nn::gru(p / "gru", embed.ws.size()[1], hidden, nn::RNNConfig { batch_first: true, ..Default::default() });
        let lengths = Tensor::from_slice(&table.lengths);
        GruEncoder { table, lengths, device: BUILD_DEVICE, embed, gru, hidden, word_dropout: 0.0, gru_dropout: 0.0 }
    }

    /// With dropout of probability `word` on the word embeddings and `gru`
    /// on the GRU's output (training mode only).
    pub fn with_dropout(self, word: f64, gru: f64) -> GruEncoder {
        GruEncoder { word_dropout: word, gru_dropout: gru, ..self }
    }
}

fn dropout(x: Tensor, p: f64, train: bool) -> Tensor {
    if p > 0.0 && train {
        x.dropout(p, true)
    } else {
        x
    }
}

impl InstructionEncoder for GruEncoder {
    fn stochastic(&self) -> bool {
        self.word_dropout > 0.0 || self.gru_dropout > 0.0
    }
    fn rows(&self) -> i64 {
        self.table.lengths.len() as i64
    }
    fn dim(&self) -> i64 {
        self.hidden
    }
    fn prepare(&self, goals: &[u32], rng: &mut ChaCha8Rng) -> Prepared {
        Prepared(indices(&self.table.draw(goals, rng), self.device))
    }
    fn prepare_texts(&self, goals: &[u32], texts: &[u32]) -> Prepared {
        Prepared(indices(&self.table.held(goals, texts), self.device))
    }
    fn restrict_texts(&mut self, allowed: &[bool]) {
        self.table.restrict(allowed);
    }
    fn forward(&self, input: &Prepared, train: bool) -> Tensor {
        let idx = &input.0;
        let tokens = self.table.tokens.index_select(0, idx);
        let lengths = self.lengths.index_select(0, idx);
        // Run only as far as the longest text of the batch.
        let max = lengths.max().int64_value(&[]);
        let tokens = tokens.narrow(1, 0, max);
        let words = dropout(self.embed.forward(&tokens), self.word_dropout, train);
        let (out, _) = self.gru.seq(&words);
        // output at position length-1 of each row: [B, 1, H] → [B, H]
        let at = (lengths - 1).view([-1, 1, 1]).expand([-1, 1, self.hidden], false);
        dropout(out.gather(1, &at, false).squeeze_dim(1), self.gru_dropout, train)
    }
    fn to_device(&mut self, device: Device) {
        self.table.tokens = self.table.tokens.to_device(device);
        self.lengths = self.lengths.to_device(device);
        self.device = device;
    }
}

/// One-hot with `bins` bins per goal, then a 2-layer MLP.
#[derive(Debug)]
pub struct OneHotEncoder {
    bins: usize,
    device: Device,
    embed: nn::Embedding,
    bias: Tensor,
    out: nn::Linear,
}

impl OneHotEncoder {
    /// `n_goals × bins` one-hot rows, an MLP of `hidden` units per layer.
    pub fn new(p: &nn::Path, n_goals: usize, bins: usize, hidden: i64) -> Result<OneHotEncoder, EncoderError> {
        if bins == 0 {
            return Err(EncoderError::Bins(0));
        }
        let embed = nn::embedding(p / "onehot", (n_goals * bins) as i64, hidden, Default::default());
        let bias = p.zeros("bias", &[hidden]);
        let out = nn::linear(p / "out", hidden, hidden, Default::default());
        Ok(OneHotEncoder { bins, device: BUILD_DEVICE, embed, bias, out })
    }
}

impl InstructionEncoder for OneHotEncoder {
    fn stochastic(&self) -> bool {
        false
    }
    fn rows(&self) -> i64 {
        self.embed.ws.size()[0]
    }
    fn dim(&self) -> i64 {
        self.out.ws.size()[0]
    }
    fn prepare(&self, goals: &[u32], rng: &mut ChaCha8Rng) -> Prepared {
        let rows: Vec<i64> = goals
            .iter()
            .map(|&g| (g as usize * self.bins + if self.bins > 1 { rng.random_range(0..self.bins) } else { 0 }) as i64)
            .collect();
        Prepared(indices(&rows, self.device))
    }
    fn prepare_texts(&self, goals: &[u32], texts: &[u32]) -> Prepared {
        assert_eq!(goals.len(), texts.len(), "one text per goal");
        let rows: Vec<i64> =
            goals.iter().zip(texts).map(|(&g, &t)| (g as usize * self.bins + t as usize % self.bins) as i64).collect();
        Prepared(indices(&rows, self.device))
    }
    fn restrict_texts(&mut self, _allowed: &[bool]) {
        // one row per (goal, bin): no texts are read
    }
    fn to_device(&mut self, device: Device) {
        self.device = device;
    }
    fn forward(&self, input: &Prepared, _train: bool) -> Tensor {
        (self.embed.forward(&input.0) + &self.bias).relu().apply(&self.out).relu()
    }
}

/// Bag of words (counts / length), then a 2-layer MLP.
#[derive(Debug)]
pub struct BowEncoder {
    table: TokenTable,
    device: Device,
    bow: Tensor,
    l1: nn::Linear,
    l2: nn::Linear,
}

impl BowEncoder {
    /// An MLP of `hidden` units per layer over the normalised token histogram.
    pub fn new(p: &nn::Path, goals: &GoalTexts, hidden: i64) -> BowEncoder {
        let table = TokenTable::new(goals);
        let n = table.lengths.len();
        let v = table.vocab as usize;
        let tokens: Vec<i64> = Vec::<i64>::try_from(table.tokens.reshape([-1])).expect("int64 tokens");
        let mut bow = vec![0f32; n * v];
        for i in 0..n {
            let len = table.lengths[i] as usize;
            for &t in &tokens[i * table.max_len as usize..i * table.max_len as usize + len] {
                bow[i * v + t as usize] += 1.0 / len as f32;
            }
        }
        let bow = Tensor::from_slice(&bow).reshape([n as i64, v as i64]);
        let l1 = nn::linear(p / "l1", v as i64, hidden, Default::default());
        let l2 = nn::linear(p / "l2", hidden, hidden, Default::default());
        BowEncoder { table, device: BUILD_DEVICE, bow, l1, l2 }
    }
}

impl InstructionEncoder for BowEncoder {
    fn stochastic(&self) -> bool {
        false
    }
    fn rows(&self) -> i64 {
        self.table.lengths.len() as i64
    }
    fn dim(&self) -> i64 {
        self.l2.ws.size()[0]
    }
    fn prepare(&self, goals: &[u32], rng: &mut ChaCha8Rng) -> Prepared {
        Prepared(indices(&self.table.draw(goals, rng), self.device))
    }
    fn prepare_texts(&self, goals: &[u32], texts: &[u32]) -> Prepared {
        Prepared(indices(&self.table.held(goals, texts), self.device))
    }
    fn restrict_texts(&mut self, allowed: &[bool]) {
        self.table.restrict(allowed);
    }
    fn forward(&self, input: &Prepared, _train: bool) -> Tensor {
        self.bow.index_select(0, &input.0).apply(&self.l1).relu().apply(&self.l2).relu()
    }
    fn to_device(&mut self, device: Device) {
        self.bow = self.bow.to_device(device);
        self.device = device;
    }
}

/// A frozen table of latent vectors, one per text (the non-compositional
/// representation).
#[derive(Debug)]
pub struct LatentEncoder {
    table: TokenTable,
    device: Device,
    latents: Tensor,
}

impl LatentEncoder {
    /// `latents` is `[n_texts, dim]`, in the order of [`GoalTexts::flat`].
    /// It is stored in the var store (frozen) so checkpoints carry it.
    pub fn new(p: &nn::Path, goals: &GoalTexts, latents: &Tensor) -> LatentEncoder {
        let table = TokenTable::new(goals);
        let size = latents.size();
        let mut v = p.var("latents", &size, nn::Init::Const(0.0)).set_requires_grad(false);
        tch::no_grad(|| v.copy_(latents));
        LatentEncoder { table, device: BUILD_DEVICE, latents: v }
    }
}

impl InstructionEncoder for LatentEncoder {
    fn stochastic(&self) -> bool {
        false
    }
    fn rows(&self) -> i64 {
        self.table.lengths.len() as i64
    }
    fn dim(&self) -> i64 {
        self.latents.size()[1]
    }
    fn prepare(&self, goals: &[u32], rng: &mut ChaCha8Rng) -> Prepared {
        Prepared(indices(&self.table.draw(goals, rng), self.device))
    }
    fn prepare_texts(&self, goals: &[u32], texts: &[u32]) -> Prepared {
        Prepared(indices(&self.table.held(goals, texts), self.device))
    }
    fn restrict_texts(&mut self, allowed: &[bool]) {
        self.table.restrict(allowed);
    }
    fn forward(&self, input: &Prepared, _train: bool) -> Tensor {
        self.latents.index_select(0, &input.0).detach()
    }
    fn to_device(&mut self, device: Device) {
        // the latents are a variable of the var store, moved with it
        self.device = device;
    }
}

/// The device every network is built on: the CPU, whose generator initialises
/// the weights; [`super::device`] moves a built learner to its `--device`.
pub const BUILD_DEVICE: Device = Device::Cpu;
/// The float kind of all networks.
pub const KIND: Kind = Kind::Float;

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn goals() -> GoalTexts {
        GoalTexts::new(vec![
            vec!["There is a red ball; are there any blue balls left of it?".into()],
            vec!["Is the cyan ball right of the red ball?".into(), "The cyan ball is right of the red ball.".into()],
            vec!["Red?".into()],
        ])
        .unwrap()
    }

    #[test]
    fn tokenizer_and_vocabulary() {
        assert_eq!(tokenize("There is a Red ball; any?"), vec!["there", "is", "a", "red", "ball", ";", "any", "?"]);
        let v = goals().vocabulary();
        assert_eq!(v["."], 1);
        assert!(v.values().all(|&i| i >= 1));
        assert!(GoalTexts::new(vec![vec![]]).is_err());
        assert!(GoalTexts::new(vec![]).is_err());
        assert!(GoalTexts::new(vec![vec!["  ".into()]]).is_err());
    }

    #[test]
    fn encoder_specs_parse() {
        assert_eq!("onehot:20".parse::<EncoderKind>().unwrap(), EncoderKind::OneHot { bins: 20 });
        assert_eq!("language".parse::<EncoderKind>().unwrap(), EncoderKind::Language);
        assert!("onehot:0".parse::<EncoderKind>().is_err());
        assert!("lstm".parse::<EncoderKind>().unwrap_err().to_string().contains("unknown encoder `lstm`"));
    }

    #[test]
    fn gru_reads_each_text_up_to_its_length() {
        tch::manual_seed(0);
        let vs = nn::VarStore::new(BUILD_DEVICE);
        let g = goals();
        let enc = GruEncoder::new(&vs.root(), &g, 8, 16);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        // the short text alone equals the short text batched with a long one
        let alone = enc.forward(&enc.prepare(&[2], &mut rng), false);
        let both = enc.forward(&enc.prepare(&[0, 2], &mut rng), false);
        assert_eq!(both.size(), vec![2, 16]);
        let d = (alone.get(0) - both.get(1)).abs().max().double_value(&[]);
        assert!(d < 1e-6, "padding changed the encoding by {d}");
        // paraphrases of goal 1 are both drawn
        let idx: Vec<i64> = Vec::try_from(enc.prepare(&[1; 64], &mut rng).0).unwrap();
        assert!(idx.contains(&1) && idx.contains(&2) && idx.iter().all(|&i| i == 1 || i == 2));
        // restricted to text 2, goal 1 only draws text 2; goal 0 (no allowed text) keeps its own
        let mut enc = enc;
        enc.restrict_texts(&[false, false, true, false]);
        let idx: Vec<i64> = Vec::try_from(enc.prepare(&[1, 1, 1, 0, 2], &mut rng).0).unwrap();
        assert_eq!(idx, vec![2, 2, 2, 0, 3]);
    }

    #[test]
    fn gru_dropout_is_on_in_training_and_off_in_evaluation() {
        tch::manual_seed(3);
        let vs = nn::VarStore::new(BUILD_DEVICE);
        let enc = GruEncoder::new(&vs.root(), &goals(), 8, 32).with_dropout(0.5, 0.5);
        let input = Prepared(Tensor::from_slice(&[0i64, 1, 2, 3]));
        let diff = |a: &Tensor, b: &Tensor| (a - b).abs().max().double_value(&[]);
        let (t1, t2) = (enc.forward(&input, true), enc.forward(&input, true));
        assert!(diff(&t1, &t2) > 1e-3, "two training passes drew the same dropout masks");
        let (e1, e2) = (enc.forward(&input, false), enc.forward(&input, false));
        assert_eq!(diff(&e1, &e2), 0.0, "evaluation passes must be identical");
        // without dropout, training and evaluation agree
        let plain = GruEncoder::new(&(vs.root() / "plain"), &goals(), 8, 32);
        assert_eq!(diff(&plain.forward(&input, true), &plain.forward(&input, false)), 0.0);
        // in training, dropout 0.5 on the output zeroes some units
        let some_zero = Vec::<f32>::try_from(t1.flatten(0, -1)).unwrap().iter().filter(|&&x| x == 0.0).count();
        assert!(some_zero > 0);
    }

    #[test]
    fn held_texts_are_read_as_given() {
        let vs = nn::VarStore::new(BUILD_DEVICE);
        let enc = GruEncoder::new(&vs.root(), &goals(), 8, 16);
        let idx: Vec<i64> = Vec::try_from(enc.prepare_texts(&[1, 1, 0, 2], &[2, 1, 0, 3]).0).unwrap();
        assert_eq!(idx, vec![2, 1, 0, 3]);
        let one = OneHotEncoder::new(&(vs.root() / "one"), 3, 4, 8).unwrap();
        let rows: Vec<i64> = Vec::try_from(one.prepare_texts(&[2, 2, 0], &[5, 6, 0]).0).unwrap();
        assert_eq!(rows, vec![8 + 1, 8 + 2, 0]);
    }

    #[test]
    fn onehot_bins_and_bow_shapes() {
        let vs = nn::VarStore::new(BUILD_DEVICE);
        let enc = OneHotEncoder::new(&vs.root(), 3, 4, 64).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let rows: Vec<i64> = Vec::try_from(enc.prepare(&[2; 100], &mut rng).0).unwrap();
        assert!(rows.iter().all(|&r| (8..12).contains(&r)));
        assert_eq!(rows.iter().collect::<std::collections::BTreeSet<_>>().len(), 4);
        assert_eq!(enc.forward(&enc.prepare(&[0, 1], &mut rng), true).size(), vec![2, 64]);
        let bow = BowEncoder::new(&(vs.root() / "bow"), &goals(), 64);
        // the histogram of a text sums to one
        let s = bow.bow.sum_dim_intlist(1, false, Kind::Float);
        assert!((s - 1.0).abs().max().double_value(&[]) < 1e-6);
        assert_eq!(bow.forward(&bow.prepare(&[0, 1, 2], &mut rng), true).size(), vec![3, 64]);
    }
}
