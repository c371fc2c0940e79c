//! Train/test splits of an instruction set (paper §5.1, Table 1).

use super::InstructionSet;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Which split.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SplitKind {
    /// a seeded random 70/30 split of the instructions
    Standard,
    /// training never sees an instruction whose first half contains the
    /// held-out word (`red` in the paper); those form the test set
    Systematic,
}

impl std::str::FromStr for SplitKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "standard" => Ok(SplitKind::Standard),
            "systematic" => Ok(SplitKind::Systematic),
            _ => Err(format!("unknown split `{s}` (expected standard or systematic)")),
        }
    }
}

/// Instruction indices of the training and test sets.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Split {
    /// training instructions (indices into the set), sorted
    pub train: Vec<usize>,
    /// test instructions, sorted
    pub test: Vec<usize>,
}

/// Whether `word` occurs among the first half of the words of `text`.
pub fn in_first_half(text: &str, word: &str) -> bool {
    let words: Vec<&str> = text.split(|c: char| !c.is_alphanumeric()).filter(|w| !w.is_empty()).collect();
    words[..words.len() / 2].iter().any(|w| w.eq_ignore_ascii_case(word))
}

impl Split {
    /// Split `set`. `seed` drives the standard split; `heldout` is the word of
    /// the systematic split.
    pub fn new(set: &InstructionSet, kind: SplitKind, seed: u64, heldout: &str) -> Split {
        let n = set.len();
        let (mut train, mut test): (Vec<usize>, Vec<usize>) = match kind {
            SplitKind::Standard => {
                let mut idx: Vec<usize> = (0..n).collect();
                idx.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
                let k = (n * 7).div_ceil(10);
                (idx[..k].to_vec(), idx[k..].to_vec())
            }
            SplitKind::Systematic => (0..n).partition(|&i| !in_first_half(&set.instructions()[i].text, heldout)),
        };
        train.sort_unstable();
        test.sort_unstable();
        Split { train, test }
    }
}
