//! Train/test splits of an instruction set (paper §5.1, Table 1).
//!
//! - **standard**: a seeded random 70/30 split of the texts; every meaning
//!   is usually on both sides (paraphrase generalisation).
//! - **systematic** (the default systematic split): the paper holds out the
//!   instructions with the held-out word (`red`) in their first half. Over
//!   the reference's question, "There is a <C> …; are there any <C2> … <R>
//!   it?", that is exactly the meanings whose *anchor* — the object after
//!   "There is", the one the program's first `unique` picks — is described
//!   with the held-out word: in clevr_standard the 16 meanings anchored on
//!   red. This split holds those meanings out, as whole meanings: the test
//!   texts are their texts with the word in the first half, the training
//!   texts are the other meanings' texts without it (so the word still
//!   appears in training, as the target, "… are there any red balls …").
//!   For clevr_standard: 64 training and 16 test meanings.
//! - **systematic_any_form**: the paper's rule applied to every text of
//!   the set: a text is a test text when the word is in its first half.
//!   With declarative and imperative paraphrases ("The red ball is left of
//!   the blue ball") the word reaches the first half in other roles too,
//!   and a training run that keeps no meaning with a test text (as `hal
//!   train low` does) trains on 48 meanings and tests on 32 of
//!   clevr_standard; "red" is then never seen in training at all.

use super::InstructionSet;
use crate::program::{Op, Program};
use crate::scene::{AttrValue, Attribute};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Which split.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SplitKind {
    /// a seeded random 70/30 split of the instructions
    Standard,
    /// the meanings anchored on the held-out word are the test set (see the module docs)
    Systematic,
    /// every text with the held-out word in its first half is a test text
    SystematicAnyForm,
}

impl std::str::FromStr for SplitKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "standard" => Ok(SplitKind::Standard),
            "systematic" => Ok(SplitKind::Systematic),
            "systematic_any_form" | "systematic-any-form" => Ok(SplitKind::SystematicAnyForm),
            _ => Err(format!("unknown split `{s}` (expected standard, systematic or systematic_any_form)")),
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

/// The sub-program that picks a statement's anchor object: the one rooted at
/// the program's first `unique` (in post-order, i.e. the one written first:
/// the object after "There is"). `None` when the program has no `unique`.
pub fn anchor_program(program: &Program) -> Option<Program> {
    let i = program.nodes().iter().position(|n| n.op == Op::Unique)?;
    Some(program.subprogram(i))
}

/// Whether the anchor of `program` is described with `value` (a filter on it
/// before the first `unique`).
pub fn anchored_on(program: &Program, value: AttrValue) -> bool {
    anchor_program(program).is_some_and(|a| a.nodes().iter().any(|n| n.op == Op::Filter(value)))
}

/// The attribute value a held-out word names by its canonical name (`red`).
pub fn value_named(word: &str) -> Option<AttrValue> {
    Attribute::ALL.iter().find_map(|&a| AttrValue::parse_in(a, &word.to_ascii_lowercase()).ok())
}

impl Split {
    /// Split `set`. `seed` drives the standard split; `heldout` is the word of
    /// the systematic splits (for [`SplitKind::Systematic`] it must name a
    /// value by its canonical name; [`Split::of_family`] also reads synonyms).
    pub fn new(set: &InstructionSet, kind: SplitKind, seed: u64, heldout: &str) -> Split {
        Split::with_value(set, kind, seed, heldout, value_named(heldout))
    }

    /// Split `set`, an instruction set of `family`, resolving the held-out
    /// word through the family's lexicon.
    pub fn of_family(family: &super::Family, set: &InstructionSet, kind: SplitKind, seed: u64) -> Split {
        let value = match family.lexicon.content(&family.heldout) {
            Some(crate::lang::Sense::Value(v)) => Some(v),
            _ => value_named(&family.heldout),
        };
        Split::with_value(set, kind, seed, &family.heldout, value)
    }

    fn with_value(set: &InstructionSet, kind: SplitKind, seed: u64, heldout: &str, value: Option<AttrValue>) -> Split {
        let n = set.len();
        let first_half = |i: usize| in_first_half(&set.instructions()[i].text, heldout);
        let (mut train, mut test): (Vec<usize>, Vec<usize>) = match kind {
            SplitKind::Standard => {
                let mut idx: Vec<usize> = (0..n).collect();
                idx.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
                let k = (n * 7).div_ceil(10);
                (idx[..k].to_vec(), idx[k..].to_vec())
            }
            SplitKind::SystematicAnyForm => (0..n).partition(|&i| !first_half(i)),
            SplitKind::Systematic => {
                let anchored: Vec<bool> =
                    set.meanings().iter().map(|m| value.is_some_and(|v| anchored_on(&m.program, v))).collect();
                let held = |i: usize| anchored[set.instructions()[i].meaning];
                let train = (0..n).filter(|&i| !held(i) && !first_half(i)).collect();
                let test = (0..n).filter(|&i| held(i) && first_half(i)).collect();
                (train, test)
            }
        };
        train.sort_unstable();
        test.sort_unstable();
        Split { train, test }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::family::Family;
    use std::collections::BTreeSet;

    fn meanings(set: &InstructionSet, idx: &[usize]) -> BTreeSet<usize> {
        idx.iter().map(|&i| set.instructions()[i].meaning).collect()
    }

    #[test]
    fn the_systematic_split_holds_out_exactly_the_meanings_anchored_on_red() {
        let f = Family::shipped("clevr_standard").unwrap();
        let set = f.instructions().unwrap();
        let s = Split::of_family(f, &set, SplitKind::Systematic, 0);
        let (train, test) = (meanings(&set, &s.train), meanings(&set, &s.test));
        assert_eq!((train.len(), test.len()), (64, 16));
        assert!(train.is_disjoint(&test));
        let red = value_named("red").unwrap();
        let anchored: BTreeSet<usize> =
            (0..set.meanings().len()).filter(|&m| anchored_on(&set.meanings()[m].program, red)).collect();
        assert_eq!(test, anchored);
        // the anchors of the test meanings are red, of no training meaning
        for m in &test {
            let b = &set.meanings()[*m].binding;
            assert!(b.contains(&("C".to_string(), super::super::SlotValue::Attr(red))), "{b:?}");
        }
        // red is still read in training, as the target, never in a text's first half
        let texts: Vec<&str> = s.train.iter().map(|&i| set.instructions()[i].text.as_str()).collect();
        assert!(texts.contains(&"There is a blue ball; are there any red balls left of it?"));
        assert!(texts.iter().all(|t| !in_first_half(t, "red")));
        assert!(s.test.iter().all(|&i| in_first_half(&set.instructions()[i].text, "red")));
        // every text of the reference question of a red-anchored meaning is a test text
        let t = set.find("There is a red rubber sphere; are there any blue matte balls to the left of it?").unwrap();
        assert!(s.test.contains(&t));
        // the same split by the canonical name
        assert_eq!(Split::new(&set, SplitKind::Systematic, 0, "red"), s);
    }

    #[test]
    fn the_any_form_split_is_the_first_half_rule_on_every_text() {
        let f = Family::shipped("clevr_standard").unwrap();
        let set = f.instructions().unwrap();
        let s = Split::of_family(f, &set, SplitKind::SystematicAnyForm, 0);
        assert_eq!(s.train.len() + s.test.len(), set.len());
        for (i, ins) in set.instructions().iter().enumerate() {
            assert_eq!(s.test.binary_search(&i).is_ok(), in_first_half(&ins.text, "red"), "{}", ins.text);
        }
        // meanings with a held-out text: the 16 anchored on red and the 16 whose target is red
        assert_eq!(meanings(&set, &s.test).len(), 32);
        assert_eq!("systematic_any_form".parse::<SplitKind>().unwrap(), SplitKind::SystematicAnyForm);
        assert!("systematic-anchor".parse::<SplitKind>().is_err());
    }
}
