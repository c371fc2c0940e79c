//! The language supervisor: Ψ(s, g), Ω(s), and the achieved set
//! V_t = {g : Ψ(s_t, g) = 0 ∧ Ψ(s_{t+1}, g) = 1} (paper §4.2, Appendix D.1).
//!
//! Every meaning of the loaded instruction set is compiled into one
//! [`CompiledSet`], so one scene costs one pass over a few hundred bitset
//! instructions. The supervisor keeps the truth bitset of the last state it
//! saw; [`Supervisor::step`] evaluates the new state and returns the meanings
//! that turned true, with one AND-NOT per 64 meanings.
//!
//! ```
//! use hal::family::Family;
//! use hal::supervisor::Supervisor;
//! use hal::scene::{Scene, RelationGraph, RelationRule};
//! let set = Family::shipped("clevr_standard").unwrap().instructions().unwrap();
//! let mut sup = Supervisor::new(set, RelationRule::default());
//! let scene = Scene::from_json(r#"{"objects":[
//!   {"color":"red","shape":"sphere","size":"large","material":"rubber","position":[0.0,0.0,0.13]},
//!   {"color":"blue","shape":"sphere","size":"large","material":"rubber","position":[0.3,0.0,0.13]}]}"#).unwrap();
//! let truth = sup.evaluate(&RelationGraph::new(&scene, &RelationRule::default()));
//! assert_eq!(truth.len(), 2); // blue right of red, red left of blue
//! ```

use crate::family::{AssumptionError, InstructionSet};
use crate::program::{CompiledSet, Evaluation, Program};
use crate::scene::{RelationGraph, RelationRule, Scene};

/// A set of meaning indices, as a bitset.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct MeaningSet {
    words: Vec<u64>,
}

impl MeaningSet {
    /// An empty set for `n` meanings.
    pub fn new(n: usize) -> MeaningSet {
        MeaningSet { words: vec![0; n.div_ceil(64)] }
    }
    /// Adds meaning `i`.
    ///
    /// # Panics
    /// If `i` is beyond the `n` the set was made for (rounded up to 64).
    pub fn insert(&mut self, i: usize) {
        self.words[i / 64] |= 1 << (i % 64);
    }
    /// Whether meaning `i` is in the set.
    pub fn contains(&self, i: usize) -> bool {
        self.words.get(i / 64).is_some_and(|w| w >> (i % 64) & 1 == 1)
    }
    /// Number of members.
    pub fn len(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.words.iter().all(|&w| w == 0)
    }
    /// Members in increasing order.
    pub fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        self.words.iter().enumerate().flat_map(|(k, &w)| {
            let mut bits = w;
            std::iter::from_fn(move || {
                (bits != 0).then(|| {
                    let i = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    k * 64 + i
                })
            })
        })
    }
    /// The raw words (meaning `i` is bit `i % 64` of word `i / 64`).
    pub fn words(&self) -> &[u64] {
        &self.words
    }
}

/// Ψ, Ω and V_t over one instruction set (see the module docs).
#[derive(Debug, Clone)]
pub struct Supervisor {
    set: InstructionSet,
    rule: RelationRule,
    compiled: CompiledSet,
    ev: Evaluation,
    truth: MeaningSet,
    prev: MeaningSet,
    achieved: MeaningSet,
}

impl Supervisor {
    /// A supervisor of `set` under relation rule `rule`.
    pub fn new(set: InstructionSet, rule: RelationRule) -> Supervisor {
        let mut compiled = CompiledSet::new();
        for m in set.meanings() {
            compiled.add(&m.program);
        }
        let ev = compiled.evaluation();
        let n = set.meanings().len();
        Supervisor {
            set,
            rule,
            compiled,
            ev,
            truth: MeaningSet::new(n),
            prev: MeaningSet::new(n),
            achieved: MeaningSet::new(n),
        }
    }

    /// The instruction set.
    pub fn instructions(&self) -> &InstructionSet {
        &self.set
    }

    /// The relation rule.
    pub fn rule(&self) -> &RelationRule {
        &self.rule
    }

    /// Number of distinct compiled instructions (after sharing sub-programs).
    pub fn compiled_size(&self) -> usize {
        self.compiled.instructions()
    }

    /// The relation graph of `scene` under this supervisor's rule.
    pub fn graph(&self, scene: &Scene) -> RelationGraph {
        RelationGraph::new(scene, &self.rule)
    }

    /// Ψ of every meaning on `g`.
    pub fn evaluate(&mut self, g: &RelationGraph) -> &MeaningSet {
        self.compiled.run(g, &mut self.ev);
        self.truth.words.copy_from_slice(self.ev.truth_words());
        &self.truth
    }

    /// Ψ(s, g) of one program (any program, not only the set's).
    pub fn psi(&self, g: &RelationGraph, program: &Program) -> bool {
        match self.set.find_meaning(program) {
            Some(m) => {
                let mut ev = self.ev.clone();
                self.compiled.run(g, &mut ev);
                ev.holds(m)
            }
            None => program.holds(g),
        }
    }

    /// Whether `scene` satisfies what the set's families `assume` of every
    /// object ([`InstructionSet::check_scene`]). Ψ on a scene that does not
    /// is not the Ψ of the instructions' words: their programs leave out the
    /// filters on assumed values. [`Self::describe`] checks; the per-step
    /// methods (`evaluate`, `reset`, `step`, `psi`), which see only a relation
    /// graph, leave it to the caller, once per scene's objects.
    pub fn check_scene(&self, scene: &Scene) -> Result<(), AssumptionError> {
        self.set.check_scene(scene)
    }

    /// Ω(s) over meanings: every meaning that applies to `scene` (its
    /// grounding names distinct objects of the scene) with its truth value,
    /// in set order. Each meaning stands for all its surface forms
    /// ([`InstructionSet::text_of`] gives the canonical one). A scene with an
    /// object that breaks an assumption of the set's families is an error
    /// ([`Self::check_scene`]).
    pub fn describe(&mut self, scene: &Scene) -> Result<Vec<(usize, bool)>, AssumptionError> {
        self.check_scene(scene)?;
        let g = self.graph(scene);
        self.compiled.run(&g, &mut self.ev);
        self.truth.words.copy_from_slice(self.ev.truth_words());
        let truth = &self.truth;
        Ok(self
            .set
            .meanings()
            .iter()
            .enumerate()
            .filter(|(_, m)| m.applies_in(&g))
            .map(|(i, _)| (i, truth.contains(i)))
            .collect())
    }

    /// Ω(s) over every surface form: `(instruction index, truth)` for each
    /// instruction whose meaning applies (an error as for [`Self::describe`]).
    pub fn describe_texts(&mut self, scene: &Scene) -> Result<Vec<(usize, bool)>, AssumptionError> {
        let meanings = self.describe(scene)?;
        let mut applies = MeaningSet::new(self.set.meanings().len());
        for &(m, _) in &meanings {
            applies.words[m / 64] |= 1 << (m % 64);
        }
        Ok(self
            .set
            .instructions()
            .iter()
            .enumerate()
            .filter(|(_, ins)| applies.contains(ins.meaning))
            .map(|(i, ins)| (i, self.truth.contains(ins.meaning)))
            .collect())
    }

    /// Start an episode at state `g`: remember which meanings hold.
    pub fn reset(&mut self, g: &RelationGraph) {
        self.evaluate(g);
        self.prev.words.copy_from_slice(&self.truth.words);
    }

    /// Move to state `g`: the meanings that were false before and are true
    /// now (V_t), computed against the state of the last `reset`/`step`.
    pub fn step(&mut self, g: &RelationGraph) -> &MeaningSet {
        self.compiled.run(g, &mut self.ev);
        let now = self.ev.truth_words();
        for ((a, p), &n) in self.achieved.words.iter_mut().zip(self.prev.words.iter_mut()).zip(now) {
            *a = n & !*p;
            *p = n;
        }
        self.truth.words.copy_from_slice(now);
        &self.achieved
    }

    /// Ψ of every meaning at the last state seen by `evaluate`, `reset` or `step`.
    pub fn truth(&self) -> &MeaningSet {
        &self.truth
    }
}
