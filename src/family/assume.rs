//! `assume`: values a family takes to be true of every object, checked
//! against the scenes the family is applied to.
//!
//! A family's programs leave out the filters on assumed values (under
//! `assume material rubber`, "the rubber ball" and "the ball" are one
//! meaning), so on a scene with a metal object they would answer for a
//! different question than the one asked. [`Family::check_scene`] (and
//! [`InstructionSet::check_scene`], [`crate::supervisor::Supervisor::check_scene`]
//! for the families an instruction set came from) refuses such a scene with
//! an [`AssumptionError`] that names the object and points at the `assume`
//! in the family file.
//!
//! ```
//! use hal::family::Family;
//! use hal::scene::Scene;
//! let f = Family::shipped("clevr_standard").unwrap();
//! let metal = Scene::from_json(r#"{"objects":[
//!   {"color":"red","shape":"sphere","size":"large","material":"metal","position":[0,0,0.13]}]}"#).unwrap();
//! let e = f.check_scene(&metal).unwrap_err();
//! assert_eq!(e.object, 0);
//! // `material rubber` in clevr_standard.family
//! assert_eq!(e.file, "grammar/families/clevr_standard.family");
//! assert_eq!(e.column, 20);
//! assert!(e.to_string().starts_with("object 0 (large red metal sphere) is metal"));
//! ```

use super::{Family, FileSource, InstructionSet};
use crate::scene::{AttrValue, Object, Scene};
use miette::{NamedSource, SourceSpan};
use std::sync::Arc;

/// A value `assume`d of every object, and where a family file says so.
#[derive(Debug, Clone)]
pub struct Assumption {
    /// the value every object has
    pub value: AttrValue,
    /// the file that declares it (a shipped family's for an assumption that came with `use`)
    pub file: String,
    /// 1-based line of the value in its `assume` declaration
    pub line: usize,
    /// 1-based column
    pub column: usize,
    /// byte span of the value (`material rubber`) in the file
    pub(crate) span: (usize, usize),
    pub(crate) source: Arc<FileSource>,
}

impl Assumption {
    pub(crate) fn new(value: AttrValue, source: &Arc<FileSource>, span: (usize, usize)) -> Assumption {
        let (line, column) = line_col(&source.text, span.0);
        Assumption { value, file: source.name.clone(), line, column, span, source: source.clone() }
    }

    /// The same declaration (value and place).
    fn same(&self, other: &Assumption) -> bool {
        self.value == other.value && self.file == other.file && self.span == other.span
    }
}

/// 1-based line and column (in characters) of byte `offset` of `text`.
pub(crate) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.chars().count() - before.rfind('\n').map_or(0, |p| before[..=p].chars().count()) + 1;
    (line, column)
}

/// A scene with an object that breaks an assumption of the family applied to
/// it: which object, which assumption, and where the family file declares it
/// (`file`, `line`, `column`; the diagnostic underlines it). The scene's other
/// such objects are in [`Self::others`].
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
#[error("{message}")]
#[diagnostic(code(hal::family::assumption))]
pub struct AssumptionError {
    /// the object's index in the scene (from 0)
    pub object: usize,
    /// the object's value of the assumed attribute
    pub found: AttrValue,
    /// the assumed value
    pub assumed: AttrValue,
    /// what is wrong, in words
    pub message: String,
    /// the family file that declares the assumption
    pub file: String,
    /// 1-based line of the assumption
    pub line: usize,
    /// 1-based column
    pub column: usize,
    #[source_code]
    src: NamedSource<String>,
    #[label("every object is assumed to be {assumed}")]
    span: SourceSpan,
    /// what to do (on the first problem only)
    #[help]
    help: Option<String>,
    /// the scene's other objects that break an assumption
    #[related]
    pub others: Vec<AssumptionError>,
}

impl AssumptionError {
    fn new(index: usize, o: &Object, a: &Assumption) -> AssumptionError {
        let found = o.value(a.value.attribute());
        let message = format!(
            "object {index} ({} {} {} {}) is {found}, but {}:{}:{} assumes {} {} of every object",
            o.size,
            o.color,
            o.material,
            o.shape,
            a.file,
            a.line,
            a.column,
            a.value.attribute(),
            a.value
        );
        AssumptionError {
            object: index,
            found,
            assumed: a.value,
            message,
            file: a.file.clone(),
            line: a.line,
            column: a.column,
            src: NamedSource::new(a.source.name.clone(), a.source.text.clone()),
            span: (a.span.0, a.span.1 - a.span.0).into(),
            help: None,
            others: vec![],
        }
    }

    /// This problem and the others, in object order.
    pub fn problems(&self) -> impl Iterator<Item = &AssumptionError> {
        std::iter::once(self).chain(self.others.iter())
    }
}

/// Every object of `scene` that breaks one of `assumptions` (one problem per
/// object and attribute), as one error.
fn check(assumptions: &[Assumption], scene: &Scene) -> Result<(), AssumptionError> {
    let mut problems = Vec::new();
    for (i, o) in scene.objects.iter().enumerate() {
        let mut seen = Vec::new();
        for a in assumptions {
            let attr = a.value.attribute();
            if !o.has(a.value) && !seen.contains(&attr) {
                seen.push(attr);
                problems.push(AssumptionError::new(i, o, a));
            }
        }
    }
    if problems.is_empty() {
        return Ok(());
    }
    let mut first = problems.remove(0);
    first.others = problems;
    first.help = Some(
        "the family's programs leave out filters on the values it assumes, so its answers on this scene \
         would be wrong: give a scene whose objects all have them, or a family that does not assume them"
            .into(),
    );
    Err(first)
}

/// Add `a` to `to` unless the same declaration is there.
pub(crate) fn add(to: &mut Vec<Assumption>, a: &Assumption) {
    if !to.iter().any(|b| b.same(a)) {
        to.push(a.clone());
    }
}

impl Family {
    /// Whether every object of `scene` has every value the family assumes
    /// (its own `assume` and those of the families it uses). Apply a family
    /// only to scenes that pass: its programs leave out filters on assumed
    /// values.
    pub fn check_scene(&self, scene: &Scene) -> Result<(), AssumptionError> {
        check(&self.assumptions, scene)
    }
}

impl InstructionSet {
    /// The assumptions of the families the set came from.
    pub fn assumptions(&self) -> &[Assumption] {
        &self.assumptions
    }

    /// [`Family::check_scene`] for every family the set came from.
    pub fn check_scene(&self, scene: &Scene) -> Result<(), AssumptionError> {
        check(&self.assumptions, scene)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Material, Size};

    /// A family with its own `assume` on line 3, after a base that assumes the same and more.
    const RUBBER: &str = "family rubber_pairs\nuse clevr_standard\nassume material rubber\n\
        template t {\n    text \"Is there a rubber ball?\"\n    program scene | filter_material[rubber] | filter_shape[sphere] | exist\n}\n";

    fn scene(objects: &[(&str, &str, &str)]) -> Scene {
        let o: Vec<String> = objects
            .iter()
            .enumerate()
            .map(|(i, (color, size, material))| {
                format!(
                    r#"{{"color":"{color}","shape":"sphere","size":"{size}","material":"{material}","position":[{},0,0.13]}}"#,
                    0.3 * i as f64
                )
            })
            .collect();
        Scene::from_json(&format!(r#"{{"objects":[{}]}}"#, o.join(","))).unwrap()
    }

    #[test]
    fn a_metal_sphere_under_a_rubber_family_is_named_with_the_assumption() {
        let f = Family::parse("rubber.family", RUBBER).unwrap();
        let metal = scene(&[("red", "large", "rubber"), ("blue", "large", "metal")]);
        let e = f.check_scene(&metal).unwrap_err();
        assert_eq!(
            (e.object, e.found, e.assumed),
            (1, AttrValue::Material(Material::Metal), AttrValue::Material(Material::Rubber))
        );
        // the family's own declaration, not the one that came with `use`
        assert_eq!((e.file.as_str(), e.line, e.column), ("rubber.family", 3, 8));
        assert_eq!(
            e.to_string(),
            "object 1 (large blue metal sphere) is metal, but rubber.family:3:8 assumes material rubber of every object"
        );
        let labels: Vec<_> = miette::Diagnostic::labels(&e).unwrap().collect();
        let at = labels[0].offset();
        assert_eq!(&RUBBER[at..at + labels[0].len()], "material rubber");
        assert!(e.others.is_empty());
        // a scene that satisfies the assumptions passes, and its answers are the family's
        let rubber = scene(&[("red", "large", "rubber"), ("blue", "large", "rubber")]);
        f.check_scene(&rubber).unwrap();
        let set = f.instructions().unwrap();
        let mut sup = crate::supervisor::Supervisor::new(set, Default::default());
        assert_eq!(sup.describe(&rubber).unwrap(), [(0, true)]);
        // Ω refuses the metal scene instead of calling "Is there a rubber ball?" true of it
        let e = sup.describe(&metal).unwrap_err();
        assert_eq!((e.object, e.line), (1, 3));
        assert!(sup.describe_texts(&metal).is_err());
        assert!(sup.check_scene(&metal).is_err());
    }

    #[test]
    fn every_object_that_breaks_an_assumption_is_reported_and_inherited_ones_point_at_their_file() {
        let f = Family::parse("rubber.family", RUBBER).unwrap();
        let s = scene(&[("red", "small", "rubber"), ("blue", "large", "rubber"), ("green", "small", "metal")]);
        let e = f.check_scene(&s).unwrap_err();
        let std_text = include_str!("../../grammar/families/clevr_standard.family");
        let line = 1 + std_text.lines().position(|l| l.starts_with("assume ")).expect("clevr_standard assumes");
        let found: Vec<(usize, AttrValue, &str, usize)> =
            e.problems().map(|p| (p.object, p.found, p.file.as_str(), p.line)).collect();
        assert_eq!(
            found,
            [
                (0, AttrValue::Size(Size::Small), "grammar/families/clevr_standard.family", line),
                (2, AttrValue::Size(Size::Small), "grammar/families/clevr_standard.family", line),
                (2, AttrValue::Material(Material::Metal), "rubber.family", 3),
            ]
        );
        // a family without assumptions takes any scene
        Family::clevr().check_scene(&s).unwrap();
        // a set made of several families keeps every family's assumptions
        let mut set = Family::clevr().instructions().unwrap();
        set.check_scene(&s).unwrap();
        set.extend(&f.instructions().unwrap());
        assert_eq!(set.assumptions().len(), 2);
        assert_eq!(set.check_scene(&s).unwrap_err().problems().count(), 3);
    }
}
