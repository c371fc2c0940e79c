//! CLEVR v1.0 scenes and questions, generated as CLEVR's own tools do, to test
//! the language against the whole CLEVR question language (`tests/integration/clevr_generated.rs`).
//!
//! The paper grounds statements by "a functional program that is executed on
//! s_t similar to CLEVR" (§4.1) and, for the experiments, uses "a smaller subset
//! of question family defined in CLEVR that only involves pair-wise
//! relationships (one-hop)", planning "to scale up to full CLEVR complexity"
//! (appendix, Environment and Implementation, "Language supervisor"). This module
//! is that scale-up's test bed: all 90 families, on scenes drawn by CLEVR's rules.
//!
//! - [`SceneConfig`]: seeded scenes by the placement rules of CLEVR's
//!   `render_images.py` (3–10 objects, 8 colours × 3 shapes × 2 sizes × 2
//!   materials, positions in [−3, 3]², minimum distance and directional margins),
//!   with CLEVR's `relationships` computed by the dot-product rule (margin 0.2).
//! - [`Templates`] / [`clevr_templates`]: the 90 question families of CLEVR v1.0
//!   and their synonyms, shipped as data (`data/clevr/clevr_1.0_templates.txt`).
//! - [`QuestionGenerator`]: seeded instantiation of a family on a scene, as
//!   `generate_questions.py` does it, giving text, CLEVR program and answer.
//! - [`DatasetConfig`] / [`Dataset`]: many scenes with their questions, as the
//!   JSON-lines files `hal answer` reads in batch mode (`hal clevr generate`).
//! - [`SceneView`]: a small CLEVR program executor, independent of
//!   [`crate::program`]'s evaluators, which computes the generator's answers —
//!   so tests can compare two implementations of the semantics.
//!
//! ```
//! use hal::clevr::{clevr_templates, QuestionGenerator, SceneConfig};
//! use rand::SeedableRng;
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
//! let scene = SceneConfig::default().generate(&mut rng).unwrap();
//! let mut generator = QuestionGenerator::new(clevr_templates());
//! let questions = generator.questions_for_scene(&scene, 10, &mut rng);
//! assert!(!questions.is_empty());
//! for q in &questions {
//!     println!("{}: {} -> {}", q.family_name, q.text, q.answer);
//! }
//! ```

mod dataset;
mod engine;
mod question;
mod scene_gen;
mod templates;

pub use dataset::{Dataset, DatasetConfig};
pub use engine::{
    clevr_relationships, mask, parse_program_json, program_json, Answer, Func, Node, ProgramJsonError, SceneView, Val,
};
pub use question::{Question, QuestionGenerator, MAX_PARAMS, MAX_TEMPLATE_NODES};
pub use scene_gen::{size_radius, SceneConfig, SceneConfigError};
pub use templates::{
    clevr_templates, Constraint, ParamType, Template, TemplateError, TemplateNode, Templates, TEMPLATE_FILE,
};
