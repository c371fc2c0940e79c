//! Instruction sets with their token vocabulary, shared by the environments.
//!
//! An environment observes its goal as text and as token ids. The tokenizer
//! is the core's (`hal::lang::words`, the one the learning code's encoders
//! use) and the vocabulary is built the way `hal::learn::encoder` builds it:
//! lower-case, split on white space, `;` `,` `?` `.` `!` are tokens of their
//! own; the vocabulary is every token of every text of the instruction set,
//! sorted, with ids from 1; 0 is padding. A policy trained in Rust on the
//! same instruction set reads the same ids. A word outside the set's texts
//! (a goal the user fixed) gets id `len(vocabulary) + 1`.
//!
//! Enumerating a family and building its vocabulary takes tens of
//! milliseconds (70,400 texts for `clevr_standard`), so the tables of the
//! shipped families are built once per process and shared by every
//! environment ([`Arc`]).

use crate::errors::{plain, Kind};
use hal::family::{Family, InstructionSet};
use pyo3::PyResult;
use std::collections::{BTreeSet, HashMap};
use std::sync::{Arc, Mutex, OnceLock};

/// An instruction set and its vocabulary.
pub struct Lang {
    /// the instructions (the environment's goal space)
    pub set: InstructionSet,
    /// token → id (from 1)
    pub vocab: HashMap<String, i64>,
    /// the tokens, by id − 1
    pub words: Vec<String>,
    /// the most tokens of one text of the set (the width of the id arrays)
    pub max_len: usize,
    /// the most characters of one text
    pub max_chars: usize,
    /// every character of every text, sorted
    pub charset: String,
    /// the families, by name (for reports)
    pub families: Vec<String>,
}

/// The encoders' tokenizer, from the core.
pub use hal::lang::words::tokenize;

impl Lang {
    fn new(set: InstructionSet, families: Vec<String>) -> PyResult<Lang> {
        if set.is_empty() {
            return Err(plain(Kind::Env, "the instruction set is empty"));
        }
        let mut words = BTreeSet::new();
        let mut chars = BTreeSet::new();
        let (mut max_len, mut max_chars) = (0, 0);
        for i in set.instructions() {
            let t = tokenize(&i.text);
            max_len = max_len.max(t.len());
            max_chars = max_chars.max(i.text.chars().count());
            chars.extend(i.text.chars());
            words.extend(t);
        }
        let words: Vec<String> = words.into_iter().collect();
        let vocab = words.iter().enumerate().map(|(i, w)| (w.clone(), i as i64 + 1)).collect();
        Ok(Lang { set, vocab, words, max_len, max_chars, charset: chars.into_iter().collect(), families })
    }

    /// The id of an out-of-vocabulary token.
    pub fn unknown_id(&self) -> i64 {
        self.words.len() as i64 + 1
    }

    /// `text` as `max_len` ids, padded with 0; a text longer than that is an error.
    pub fn encode_into(&self, text: &str, out: &mut [i64]) -> PyResult<()> {
        let t = tokenize(text);
        if t.len() > out.len() {
            return Err(plain(
                Kind::Env,
                format!(
                    "the instruction `{text}` has {} tokens; the observation holds at most {} \
                     (the longest text of the instruction set)",
                    t.len(),
                    out.len()
                ),
            ));
        }
        out.fill(0);
        for (o, w) in out.iter_mut().zip(&t) {
            *o = self.vocab.get(w).copied().unwrap_or_else(|| self.unknown_id());
        }
        Ok(())
    }

    /// `text` as ids (see [`Self::encode_into`]).
    pub fn encode(&self, text: &str) -> PyResult<Vec<i64>> {
        let mut v = vec![0; self.max_len];
        self.encode_into(text, &mut v)?;
        Ok(v)
    }
}

/// The tables of `families`; with `shipped` (the families are shipped ones,
/// named by name), built once per process and shared.
pub fn lang_of(families: &[Family], shipped: bool) -> PyResult<Arc<Lang>> {
    static CACHE: OnceLock<Mutex<HashMap<Vec<String>, Arc<Lang>>>> = OnceLock::new();
    let names: Vec<String> = families.iter().map(|f| f.name.clone()).collect();
    let cache = CACHE.get_or_init(Default::default);
    if shipped {
        if let Some(l) = cache.lock().expect("lang cache").get(&names) {
            return Ok(l.clone());
        }
    }
    let set = crate::lang::instruction_set(families)?;
    let lang = Arc::new(Lang::new(set, names.clone())?);
    if shipped {
        cache.lock().expect("lang cache").insert(names, lang.clone());
    }
    Ok(lang)
}
