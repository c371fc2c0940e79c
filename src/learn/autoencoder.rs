//! The non-compositional instruction representation (paper Appendix G.2): a
//! Seq2Seq GRU auto-encoder with 64 hidden units, trained on the instruction
//! texts until it reconstructs every token (zero reconstruction error), whose
//! bottleneck vectors then replace the GRU instruction embedding (frozen, see
//! [`super::encoder::LatentEncoder`]).
//!
//! Encoder: word embedding → GRU; the last hidden state at the text's length
//! is the latent z. Decoder: a GRU started from z (optionally after dropout,
//! the paper's "dropout 0.5" variant of Fig. 4), fed the previous token
//! (teacher forcing; a start token first), → linear → vocabulary. Training is
//! full-batch Adam on cross-entropy over real tokens; every `check_every`
//! epochs a greedy decode of all texts is compared token by token, and
//! training stops at the first epoch with no error (or fails after
//! `max_epochs`).

use super::encoder::{GoalTexts, TokenTable, BUILD_DEVICE};
use serde::{Deserialize, Serialize};
use tch::nn::{self, Module, OptimizerConfig, RNN};
use tch::{Kind, Tensor};

/// Auto-encoder settings (the `[autoencoder]` table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutoencoderConfig {
    /// Bottleneck (GRU hidden) width (paper: 64). Units.
    pub hidden: i64,
    /// Word-embedding width. Units.
    pub embed: i64,
    /// Dropout on the latent while training (paper: 0 for Table 1, 0.5 for Fig. 4). Probability.
    pub dropout: f64,
    /// Adam learning rate. Per step.
    pub lr: f64,
    /// Give up after this many epochs without zero error. Epochs.
    pub max_epochs: usize,
    /// Check the reconstruction every this many epochs. Epochs.
    pub check_every: usize,
}

impl Default for AutoencoderConfig {
    fn default() -> AutoencoderConfig {
        AutoencoderConfig { hidden: 64, embed: 32, dropout: 0.0, lr: 3e-3, max_epochs: 3000, check_every: 25 }
    }
}

/// The result of training.
#[derive(Debug)]
pub struct Trained {
    /// `[n_texts, hidden]` latents in [`GoalTexts::flat`] order
    pub latents: Tensor,
    /// epochs run
    pub epochs: usize,
    /// wrongly reconstructed tokens at the end (0 on success)
    pub token_errors: i64,
    /// final cross-entropy
    pub loss: f64,
}

struct Seq2Seq {
    embed: nn::Embedding,
    enc: nn::GRU,
    dec: nn::GRU,
    out: nn::Linear,
    hidden: i64,
    start: i64,
}

impl Seq2Seq {
    fn latent(&self, tokens: &Tensor, lengths: &Tensor) -> Tensor {
        let (out, _) = self.enc.seq(&self.embed.forward(tokens));
        let at = (lengths - 1).view([-1, 1, 1]).expand([-1, 1, self.hidden], false);
        out.gather(1, &at, false).squeeze_dim(1)
    }

    /// Logits `[B, L, V]` with teacher forcing.
    fn decode_teacher(&self, z: &Tensor, tokens: &Tensor) -> Tensor {
        let b = tokens.size()[0];
        let start = Tensor::full([b, 1], self.start, (Kind::Int64, BUILD_DEVICE));
        let l = tokens.size()[1];
        let inp = Tensor::cat(&[start, tokens.narrow(1, 0, l - 1)], 1);
        let (out, _) = self.dec.seq_init(&self.embed.forward(&inp), &nn::GRUState(z.unsqueeze(0)));
        out.apply(&self.out)
    }

    /// Greedy decode of `len` tokens.
    fn decode_greedy(&self, z: &Tensor, len: i64) -> Tensor {
        let b = z.size()[0];
        let mut state = nn::GRUState(z.unsqueeze(0));
        let mut tok = Tensor::full([b], self.start, (Kind::Int64, BUILD_DEVICE));
        let mut out = Vec::new();
        for _ in 0..len {
            state = self.dec.step(&self.embed.forward(&tok), &state);
            let h = state.value().squeeze_dim(0);
            tok = h.apply(&self.out).argmax(1, false);
            out.push(tok.shallow_clone());
        }
        Tensor::stack(&out, 1)
    }
}

/// Trains the auto-encoder on every text of `goals`; errors if it does not
/// reach zero reconstruction error within `max_epochs`.
pub fn train(goals: &GoalTexts, cfg: &AutoencoderConfig, seed: i64) -> Result<Trained, String> {
    if cfg.hidden < 1 || cfg.embed < 1 || cfg.max_epochs == 0 || cfg.check_every == 0 {
        return Err("autoencoder: hidden, embed, max_epochs and check_every must be at least 1".into());
    }
    if !(0.0..1.0).contains(&cfg.dropout) {
        return Err(format!("autoencoder.dropout = {} must be in [0, 1)", cfg.dropout));
    }
    tch::manual_seed(seed);
    let table = TokenTable::new(goals);
    let vs = nn::VarStore::new(BUILD_DEVICE);
    let p = vs.root();
    // the start token is one past the vocabulary
    let vocab = table.vocab + 1;
    let embed = nn::embedding(&p / "embed", vocab, cfg.embed, Default::default());
    let rc = nn::RNNConfig { batch_first: true, ..Default::default() };
    let enc = nn::gru(&p / "enc", cfg.embed, cfg.hidden, rc);
    let dec = nn::gru(&p / "dec", cfg.embed, cfg.hidden, rc);
    let out = nn::linear(&p / "out", cfg.hidden, vocab, Default::default());
    let m = Seq2Seq { embed, enc, dec, out, hidden: cfg.hidden, start: table.vocab };
    let mut opt = nn::Adam::default().build(&vs, cfg.lr).map_err(|e| e.to_string())?;
    let tokens = &table.tokens;
    let lengths = Tensor::from_slice(&table.lengths);
    let mask = tokens.ne(0);
    let n_real = mask.sum(Kind::Int64).int64_value(&[]);
    let (mut loss_v, mut errors) = (f64::NAN, i64::MAX);
    let mut epochs = 0;
    while epochs < cfg.max_epochs {
        epochs += 1;
        let z = m.latent(tokens, &lengths).dropout(cfg.dropout, true);
        let logits = m.decode_teacher(&z, tokens);
        let v = logits.size()[2];
        let ce =
            logits.view([-1, v]).cross_entropy_loss::<Tensor>(&tokens.view([-1]), None, tch::Reduction::None, 0, 0.0);
        let loss = (ce * mask.view([-1]).to_kind(Kind::Float)).sum(Kind::Float) / n_real as f64;
        opt.backward_step(&loss);
        loss_v = loss.double_value(&[]);
        if epochs % cfg.check_every == 0 || epochs == cfg.max_epochs {
            errors = tch::no_grad(|| {
                let z = m.latent(tokens, &lengths);
                let dec = m.decode_greedy(&z, table.max_len);
                dec.ne_tensor(tokens).logical_and(&mask).sum(Kind::Int64).int64_value(&[])
            });
            if errors == 0 {
                break;
            }
        }
    }
    if errors != 0 {
        return Err(format!(
            "autoencoder: {errors} of {n_real} tokens still wrong after {epochs} epochs (loss {loss_v:.4}); raise autoencoder.max_epochs or hidden"
        ));
    }
    let latents = tch::no_grad(|| m.latent(tokens, &lengths)).detach();
    Ok(Trained { latents, epochs, token_errors: errors, loss: loss_v })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reconstructs_a_small_set_exactly_and_latents_differ() {
        let texts = [
            "there is a red ball ; are there any blue balls left of it ?",
            "there is a blue ball ; are there any red balls left of it ?",
            "there is a red ball ; are there any blue balls right of it ?",
            "is the cyan ball behind the red ball ?",
        ];
        let goals = GoalTexts::new(texts.iter().map(|t| vec![t.to_string()]).collect()).unwrap();
        let cfg = AutoencoderConfig { hidden: 32, embed: 16, max_epochs: 1500, check_every: 10, ..Default::default() };
        let t = train(&goals, &cfg, 0).unwrap();
        assert_eq!(t.token_errors, 0);
        assert_eq!(t.latents.size(), vec![4, 32]);
        let d = (t.latents.get(0) - t.latents.get(1)).abs().sum(Kind::Float).double_value(&[]);
        assert!(d > 1e-3);
        let bad = AutoencoderConfig { max_epochs: 1, check_every: 1, ..cfg };
        assert!(train(&goals, &bad, 0).unwrap_err().contains("tokens still wrong"));
    }
}
