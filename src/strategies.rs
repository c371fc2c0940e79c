//! proptest strategies for property-testing instruction families (feature
//! `proptest`): arbitrary scenes of a setting, arbitrary meanings and texts of
//! a family, paraphrase pairs of one meaning, and scenes with one object
//! moved. `examples/family_properties.rs` uses them to check a family file.
//!
//! ```
//! use hal::strategies;
//! use proptest::prelude::*;
//! let family = hal::family::Family::shipped("clevr_standard").unwrap();
//! let set = std::sync::Arc::new(family.instructions().unwrap());
//! let mut runner = proptest::test_runner::TestRunner::default();
//! runner
//!     .run(&(strategies::scene(strategies::Setting::Standard), strategies::meaning(set.clone())), |(scene, m)| {
//!         let g = hal::scene::RelationGraph::new(&scene, &Default::default());
//!         let p = &set.meanings()[m].program;
//!         prop_assert_eq!(p.holds(&g), p.eval_compiled(&g) == Some(hal::program::Value::Bool(true)));
//!         Ok(())
//!     })
//!     .unwrap();
//! ```

use crate::family::InstructionSet;
use crate::scene::{generate, Scene};
use proptest::prelude::*;
use rand::SeedableRng;
use std::sync::Arc;

/// The object settings of CLEVR-Robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Setting {
    /// five large rubber spheres in the five colours
    Standard,
    /// five distinct (colour, shape) pairs, large rubber
    Diverse,
}

/// Scenes of `setting`, placed by the setting's reset rule from an arbitrary
/// seed (shrinking shrinks the seed).
pub fn scene(setting: Setting) -> impl Strategy<Value = Scene> {
    any::<u64>().prop_map(move |seed| {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        match setting {
            Setting::Standard => generate::standard(&mut rng),
            Setting::Diverse => generate::diverse(&mut rng),
        }
    })
}

/// The scene with one object moved by up to `reach` in x and y (as a push
/// would move it, without the physics).
pub fn moved(scene: Scene, reach: f64) -> impl Strategy<Value = Scene> {
    let n = scene.objects.len().max(1);
    (0..n, -reach..=reach, -reach..=reach).prop_map(move |(i, dx, dy)| {
        let mut s = scene.clone();
        if let Some(o) = s.objects.get_mut(i) {
            o.position.x += dx;
            o.position.y += dy;
        }
        s
    })
}

/// An arbitrary meaning of `set` (an index into [`InstructionSet::meanings`]).
pub fn meaning(set: Arc<InstructionSet>) -> impl Strategy<Value = usize> {
    let n = set.meanings().len();
    assert!(n > 0, "the instruction set has no meanings");
    0..n
}

/// An arbitrary instruction of `set` (an index into [`InstructionSet::instructions`]).
pub fn instruction(set: Arc<InstructionSet>) -> impl Strategy<Value = usize> {
    let n = set.len();
    assert!(n > 0, "the instruction set is empty");
    0..n
}

/// Two texts of one meaning (paraphrases; the same text when a meaning has one).
pub fn paraphrases(set: Arc<InstructionSet>) -> impl Strategy<Value = (String, String)> {
    let mut by_meaning: Vec<Vec<usize>> = vec![vec![]; set.meanings().len()];
    for (i, ins) in set.instructions().iter().enumerate() {
        by_meaning[ins.meaning].push(i);
    }
    let by_meaning = Arc::new(by_meaning);
    let texts = set.clone();
    (0..by_meaning.len(), any::<prop::sample::Index>(), any::<prop::sample::Index>()).prop_map(move |(m, a, b)| {
        let ids = &by_meaning[m];
        let text = |ix: prop::sample::Index| texts.instructions()[ids[ix.index(ids.len())]].text.clone();
        (text(a), text(b))
    })
}
