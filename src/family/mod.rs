//! Instruction families: files that declare vocabulary, paraphrases, typed
//! slots and templates, each template with its program. Enumerating a family
//! gives its instruction set; enumerating it *over a scene* gives Ω(s).
//!
//! # The file format (`grammar/family.pest`)
//! ```text
//! family clevr_standard "CLEVR-Robot: five large rubber spheres"
//! use clevr                                # base vocabulary
//! assume size large, material rubber       # true of every object here
//! lexicon { shape sphere: orb }            # more words (kind value: words)
//! phrase left: "left of" | "to the left of" | "left"
//! slot C: color in {red, blue, green, purple, cyan}
//! slot R: relation
//! template one_hop {
//!     where C != C2
//!     ground C, C2                         # Ω: each names a distinct object
//!     text "There is a [rubber|matte] <C> (sphere|ball); are there any <C2> (spheres|balls) <R> it?"
//!     program scene | filter_color[C] | filter_shape[sphere] | unique | relate[R]
//!           | filter_color[C2] | filter_shape[sphere] | exist
//! }
//! split systematic: heldout red
//! ```
//! Inside a `text`: `<C>` is a slot (rendered with every word the lexicon or
//! the `phrase` rules give its value), `<S>s` its plural, `(a|b)` a choice and
//! `[a|b]` an optional choice. Every expanded text must parse, through the
//! family's lexicon, to the template's program (modulo the `assume`d values):
//! [`Family::verify`] checks every expansion, and the test suite runs it on
//! every shipped family. Because programs leave out filters on `assume`d
//! values, a family applies only to scenes whose objects all have them:
//! [`Family::check_scene`] says which object breaks which `assume`, and where
//! the file declares it (the [`assume`] module docs).
//!
//! Loading a family ([`Family::parse`], [`Family::load`]) checks the file
//! whole and reports every problem at once, each at its line and column
//! ([`FamilyError::problems`]): a template, `phrase` or `split` declared
//! twice, a second `program` in a template, a lexicon word that is a keyword
//! of the instruction grammar or that already means something else (in
//! either order of `use` and `lexicon`), `<C>s` on a slot that is not a
//! shape, more than [`MAX_GROUND`] ground items, a template larger than
//! [`MAX_INSTRUCTIONS`], and — the fast part of `verify` — a few expansions
//! of every text that together use every alternative, phrase and slot value
//! must parse to the template's program. [`Family::instructions`] refuses a
//! text that two expansions give with different programs.
//!
//! ```
//! use hal::family::Family;
//! let f = Family::shipped("clevr_standard").unwrap();
//! let set = f.instructions().unwrap();
//! assert_eq!(set.meanings().len(), 80);
//! assert!(set.len() >= 20_000);
//! ```

pub mod assume;
pub(crate) mod parse;
mod split;

pub use assume::{Assumption, AssumptionError};
pub use parse::FamilyError;
pub use split::{anchor_program, anchored_on, in_first_half, Split, SplitKind};

use crate::lang::Lexicon;
use crate::program::{Domain, Program};
use crate::scene::{AttrValue, Attribute, Relation, Scene};
use std::collections::HashMap;
use std::sync::{Arc, OnceLock};

/// The families that ship with the library: `(name, file text)`.
pub const SHIPPED: &[(&str, &str)] = &[
    ("clevr", include_str!("../../grammar/families/clevr.family")),
    ("clevr_standard", include_str!("../../grammar/families/clevr_standard.family")),
    ("clevr_diverse", include_str!("../../grammar/families/clevr_diverse.family")),
    ("clevr_diverse_colors", include_str!("../../grammar/families/clevr_diverse_colors.family")),
    ("clevr_motion", include_str!("../../grammar/families/clevr_motion.family")),
    ("clevr_diverse_motion", include_str!("../../grammar/families/clevr_diverse_motion.family")),
];

/// The most ground items (objects) one template may name for Ω.
pub const MAX_GROUND: usize = 8;

/// The most instructions one template may expand to (slot bindings × texts),
/// checked when the family is loaded.
pub const MAX_INSTRUCTIONS: u64 = 1_000_000;

/// The type of a template slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SlotType {
    /// a value of this attribute
    Attr(Attribute),
    /// a relation
    Relation,
}

/// A slot's value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SlotValue {
    /// an attribute value
    Attr(AttrValue),
    /// a relation
    Relation(Relation),
}

impl SlotValue {
    /// The canonical name (what a program's brackets hold).
    pub fn name(self) -> &'static str {
        match self {
            SlotValue::Attr(v) => v.name(),
            SlotValue::Relation(r) => r.name(),
        }
    }
}

/// A declared slot.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Slot {
    /// its name (`C2`)
    pub name: String,
    /// its type
    pub ty: SlotType,
    /// the values it ranges over
    pub values: Vec<SlotValue>,
}

/// A piece of a surface template.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Piece {
    /// literal text
    Text(String),
    /// a slot (index into the family's slots), plural or not
    Slot(usize, bool),
    /// one of these sequences
    Choice(Vec<Vec<Piece>>),
    /// one of these sequences, or nothing
    Optional(Vec<Vec<Piece>>),
}

/// An instruction template.
#[derive(Debug, Clone)]
pub struct Template {
    /// its name
    pub name: String,
    /// slot indices the template uses, in declaration order
    pub slots: Vec<usize>,
    /// constraints: (slot, slot, must be equal)
    pub constraints: Vec<(usize, usize, bool)>,
    /// Ω grounding: tuples of slots, each naming a distinct scene object
    pub ground: Vec<Vec<usize>>,
    /// surface templates
    pub texts: Vec<Vec<Piece>>,
    /// the program with slots, as written
    pub program_text: String,
    pub(crate) program: crate::program::text::PipelineAst,
    pub(crate) program_src: Arc<str>,
    /// byte offset of the program in the family file, and the file
    pub(crate) program_at: (usize, Arc<FileSource>),
    /// byte span of each text (inside its quotes) in the family file
    pub(crate) text_at: Vec<(usize, usize)>,
}

/// A family file's name and text, kept for error messages.
#[derive(Debug)]
pub struct FileSource {
    /// the file name
    pub name: String,
    /// its text
    pub text: String,
}

/// A parsed family file.
#[derive(Debug, Clone)]
pub struct Family {
    /// its name
    pub name: String,
    /// its description
    pub description: String,
    /// the full lexicon (its base's words and its own)
    pub lexicon: Lexicon,
    /// surface forms of each relation in templates
    pub phrases: HashMap<Relation, Vec<String>>,
    /// the values `assume`d of every object
    pub domain: Domain,
    /// the same values with where they are declared, for [`Family::check_scene`]
    pub assumptions: Vec<Assumption>,
    /// slots
    pub slots: Vec<Slot>,
    /// templates
    pub templates: Vec<Template>,
    /// the word held out by the systematic split (default `red`)
    pub heldout: String,
}

/// One instruction: a surface text and the index of its meaning.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Instruction {
    /// the text
    pub text: String,
    /// index into [`InstructionSet::meanings`]
    pub meaning: usize,
}

/// One meaning: a program, and the object descriptions it must ground on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Meaning {
    /// the program (simplified under the family's domain)
    pub program: Program,
    /// the template it came from
    pub template: String,
    /// its slot binding, `(slot name, value)`
    pub binding: Vec<(String, SlotValue)>,
    /// for Ω: each entry describes a distinct scene object
    pub ground: Vec<Vec<AttrValue>>,
}

impl Meaning {
    /// Whether every grounding tuple names a distinct object of `scene`.
    pub fn applies(&self, scene: &Scene) -> bool {
        self.applies_in(&crate::scene::RelationGraph::new(scene, &Default::default()))
    }

    /// [`Self::applies`] on a scene's relation graph (only its attribute sets are read).
    pub fn applies_in(&self, g: &crate::scene::RelationGraph) -> bool {
        let mut sets = [crate::scene::ObjSet::EMPTY; MAX_GROUND];
        if self.ground.len() > sets.len() {
            return false;
        }
        for (k, tuple) in self.ground.iter().enumerate() {
            sets[k] = tuple.iter().fold(g.all(), |s, &v| s & g.with_value(v));
            if sets[k].is_empty() {
                return false;
            }
        }
        // a system of distinct representatives, by search over bitsets
        fn go(sets: &[crate::scene::ObjSet], used: u32) -> bool {
            let Some((first, rest)) = sets.split_first() else { return true };
            first.iter().any(|i| used >> i & 1 == 0 && go(rest, used | 1 << i))
        }
        go(&sets[..self.ground.len()], 0)
    }
}

/// The instructions of one or more families: distinct texts, each pointing
/// at one of the distinct meanings.
#[derive(Debug, Clone, Default)]
pub struct InstructionSet {
    instructions: Vec<Instruction>,
    meanings: Vec<Meaning>,
    by_text: HashMap<String, usize>,
    by_program: HashMap<Program, usize>,
    first_text: Vec<usize>,
    /// what the families it came from assume of every object
    assumptions: Vec<Assumption>,
}

impl InstructionSet {
    /// The instructions, in enumeration order.
    pub fn instructions(&self) -> &[Instruction] {
        &self.instructions
    }
    /// The distinct meanings.
    pub fn meanings(&self) -> &[Meaning] {
        &self.meanings
    }
    /// Number of instructions (distinct texts).
    pub fn len(&self) -> usize {
        self.instructions.len()
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.instructions.is_empty()
    }
    /// The instruction with this exact text.
    pub fn find(&self, text: &str) -> Option<usize> {
        self.by_text.get(text).copied()
    }
    /// The first (canonical) text of meaning `m`.
    pub fn text_of(&self, m: usize) -> &str {
        &self.instructions[self.first_text[m]].text
    }
    /// The meaning with this program.
    pub fn find_meaning(&self, p: &Program) -> Option<usize> {
        self.by_program.get(p).copied()
    }

    /// The meaning of a parsed sentence's program: as it is, or without the
    /// filters the set's assumptions make redundant ("There is a large red
    /// rubber cube …" in a world of large rubber objects is a meaning whose
    /// program filters on colour and shape only).
    pub fn meaning_of(&self, p: &Program) -> Option<usize> {
        self.find_meaning(p).or_else(|| {
            let domain = crate::program::Domain { fixed: self.assumptions.iter().map(|a| a.value).collect() };
            self.find_meaning(&p.simplify(&domain))
        })
    }

    /// Add an instruction; returns its index (an existing text is not added twice).
    pub fn push(&mut self, text: String, meaning: Meaning) -> usize {
        if let Some(&i) = self.by_text.get(&text) {
            return i;
        }
        let m = match self.by_program.get(&meaning.program) {
            Some(&m) => m,
            None => {
                self.by_program.insert(meaning.program.clone(), self.meanings.len());
                self.meanings.push(meaning);
                self.first_text.push(self.instructions.len());
                self.meanings.len() - 1
            }
        };
        self.by_text.insert(text.clone(), self.instructions.len());
        self.instructions.push(Instruction { text, meaning: m });
        self.instructions.len() - 1
    }

    /// Append every instruction of `other` (and its assumptions).
    pub fn extend(&mut self, other: &InstructionSet) {
        for a in &other.assumptions {
            assume::add(&mut self.assumptions, a);
        }
        for i in &other.instructions {
            self.push(i.text.clone(), other.meanings[i.meaning].clone());
        }
    }
}

impl Family {
    /// Parse a family file. `name` labels errors (usually the path).
    pub fn parse(name: &str, text: &str) -> Result<Family, FamilyError> {
        parse::parse_family(name, text, &|n| Family::shipped(n).cloned())
    }

    /// Read and parse a family file.
    pub fn load(path: &std::path::Path) -> Result<Family, FamilyError> {
        let text = crate::input::read_text(path).map_err(|e| FamilyError::io(path, e))?;
        Family::parse(&path.display().to_string(), &text)
    }

    /// A shipped family by name (`clevr`, `clevr_standard`, `clevr_diverse`).
    pub fn shipped(name: &str) -> Option<&'static Family> {
        static CACHE: OnceLock<Vec<Family>> = OnceLock::new();
        let all = CACHE.get_or_init(|| {
            // Parse in order; a shipped family may `use` the ones before it.
            let mut done: Vec<Family> = Vec::new();
            for (n, t) in SHIPPED {
                let f = parse::parse_family(&format!("grammar/families/{n}.family"), t, &|u| {
                    done.iter().find(|f| f.name == u).cloned()
                })
                .unwrap_or_else(|e| panic!("shipped family {n} is invalid: {e:?}"));
                done.push(f);
            }
            done
        });
        all.iter().find(|f| f.name == name)
    }

    /// The CLEVR base vocabulary.
    pub fn clevr() -> &'static Family {
        Family::shipped("clevr").expect("clevr ships")
    }

    /// A shipped family by name, or a family file by path.
    pub fn resolve(name_or_path: &str) -> Result<Family, FamilyError> {
        match Family::shipped(name_or_path) {
            Some(f) => Ok(f.clone()),
            None => Family::load(std::path::Path::new(name_or_path)),
        }
    }

    /// Surface forms of a slot value: every `phrase` of a relation; the
    /// preferred lexicon word of an attribute value (synonyms of attribute
    /// words are written as explicit choices in the text, so that a family
    /// controls exactly which texts it has).
    fn slot_renderings(&self, slot: usize, value: SlotValue, plural: bool) -> Vec<String> {
        match value {
            SlotValue::Relation(r) => {
                self.phrases.get(&r).cloned().unwrap_or_else(|| {
                    self.lexicon.relation_words(r).iter().take(1).map(|w| format!("{w} of")).collect()
                })
            }
            SlotValue::Attr(AttrValue::Shape(s)) if self.slots[slot].ty == SlotType::Attr(Attribute::Shape) => {
                let w = self.lexicon.noun_words(Some(s)).first().cloned().unwrap_or_else(|| s.name().to_string());
                vec![if plural { format!("{w}s") } else { w }]
            }
            SlotValue::Attr(v) => {
                vec![self.lexicon.value_words(v).first().cloned().unwrap_or_else(|| v.name().to_string())]
            }
        }
    }

    /// An upper bound on the number of texts `pieces` expands to (under any
    /// binding), saturating.
    pub(crate) fn text_count(&self, pieces: &[Piece]) -> u64 {
        let relation_forms = self.phrases.values().map(Vec::len).max().unwrap_or(1).max(1) as u64;
        pieces.iter().fold(1u64, |acc, p| {
            let n = match p {
                Piece::Text(_) => 1,
                Piece::Slot(s, _) => match self.slots[*s].ty {
                    SlotType::Relation => relation_forms,
                    SlotType::Attr(_) => 1,
                },
                Piece::Choice(alts) | Piece::Optional(alts) => alts
                    .iter()
                    .fold(u64::from(matches!(p, Piece::Optional(_))), |a, alt| a.saturating_add(self.text_count(alt))),
            };
            acc.saturating_mul(n)
        })
    }

    /// How many expansions [`Self::expand_nth`] needs so that every
    /// alternative and every slot rendering of `pieces` appears in one.
    pub(crate) fn choices(&self, pieces: &[Piece]) -> usize {
        let relation_forms = self.phrases.values().map(Vec::len).max().unwrap_or(1);
        pieces
            .iter()
            .map(|p| match p {
                Piece::Text(_) => 1,
                Piece::Slot(s, _) if self.slots[*s].ty == SlotType::Relation => relation_forms,
                Piece::Slot(..) => 1,
                Piece::Choice(alts) | Piece::Optional(alts) => {
                    let inner = alts.iter().map(|a| self.choices(a)).max().unwrap_or(1);
                    (alts.len() + usize::from(matches!(p, Piece::Optional(_)))).max(inner)
                }
            })
            .max()
            .unwrap_or(1)
    }

    /// The `i`-th covering expansion of `pieces`: alternative `i` (modulo
    /// their number) of every choice, rendering `i` of every slot.
    pub(crate) fn expand_nth(&self, pieces: &[Piece], binding: &HashMap<usize, SlotValue>, i: usize) -> String {
        let mut out = String::new();
        for p in pieces {
            match p {
                Piece::Text(t) => out.push_str(t),
                Piece::Slot(s, plural) => {
                    let r = self.slot_renderings(*s, binding[s], *plural);
                    if !r.is_empty() {
                        out.push_str(&r[i % r.len()]);
                    }
                }
                Piece::Choice(alts) => out.push_str(&self.expand_nth(&alts[i % alts.len()], binding, i)),
                Piece::Optional(alts) => match i % (alts.len() + 1) {
                    0 => {}
                    k => out.push_str(&self.expand_nth(&alts[k - 1], binding, i)),
                },
            }
        }
        out
    }

    /// Every surface text of `template` under `binding` (slot index → value).
    pub fn expand_texts(&self, template: &Template, binding: &HashMap<usize, SlotValue>) -> Vec<String> {
        let mut out = Vec::new();
        for t in &template.texts {
            let mut partial = vec![String::new()];
            self.expand_pieces(t, binding, &mut partial);
            out.extend(partial.into_iter().map(|s| normalise(&s)));
        }
        let mut seen = std::collections::HashSet::new();
        out.retain(|s| seen.insert(s.clone()));
        out
    }

    fn expand_pieces(&self, pieces: &[Piece], binding: &HashMap<usize, SlotValue>, acc: &mut Vec<String>) {
        for p in pieces {
            let options: Vec<String> = match p {
                Piece::Text(t) => vec![t.clone()],
                Piece::Slot(s, plural) => self.slot_renderings(*s, binding[s], *plural),
                Piece::Choice(alts) | Piece::Optional(alts) => {
                    let mut opts = Vec::new();
                    if matches!(p, Piece::Optional(_)) {
                        opts.push(String::new());
                    }
                    for a in alts {
                        let mut sub = vec![String::new()];
                        self.expand_pieces(a, binding, &mut sub);
                        opts.extend(sub);
                    }
                    opts
                }
            };
            let mut next = Vec::with_capacity(acc.len() * options.len());
            for a in acc.iter() {
                for o in &options {
                    next.push(format!("{a}{o}"));
                }
            }
            *acc = next;
        }
    }

    /// Every slot binding of `template` that satisfies its constraints.
    pub fn bindings(&self, template: &Template) -> Vec<HashMap<usize, SlotValue>> {
        let mut out = vec![HashMap::new()];
        for &s in &template.slots {
            let mut next = Vec::new();
            for b in &out {
                for &v in &self.slots[s].values {
                    let mut b2 = b.clone();
                    b2.insert(s, v);
                    let ok = template.constraints.iter().all(|&(x, y, eq)| match (b2.get(&x), b2.get(&y)) {
                        (Some(a), Some(c)) => (a == c) == eq,
                        _ => true,
                    });
                    if ok {
                        next.push(b2);
                    }
                }
            }
            out = next;
        }
        out
    }

    /// The meaning of `template` under `binding`.
    pub fn meaning(&self, template: &Template, binding: &HashMap<usize, SlotValue>) -> Result<Meaning, FamilyError> {
        let by_name: HashMap<&str, SlotValue> =
            binding.iter().map(|(&s, &v)| (self.slots[s].name.as_str(), v)).collect();
        let program = crate::program::text::lower(&template.program_src, &template.program, &|n| {
            by_name.get(n).map(|v| v.name().to_string())
        })
        .map_err(|e| FamilyError::program(&template.program_at, e))?
        .simplify(&self.domain);
        let ground = template
            .ground
            .iter()
            .map(|tuple| {
                tuple
                    .iter()
                    .filter_map(|s| match binding.get(s) {
                        Some(SlotValue::Attr(v)) => Some(*v),
                        _ => None,
                    })
                    .collect()
            })
            .collect();
        let mut names: Vec<(String, SlotValue)> =
            binding.iter().map(|(&s, &v)| (self.slots[s].name.clone(), v)).collect();
        names.sort();
        Ok(Meaning { program, template: template.name.clone(), binding: names, ground })
    }

    /// The family's whole instruction set.
    /// A text that two expansions give with different programs is an error,
    /// located at the text statement of the second (one text, one meaning).
    pub fn instructions(&self) -> Result<InstructionSet, FamilyError> {
        let mut set = InstructionSet { assumptions: self.assumptions.clone(), ..InstructionSet::default() };
        // the template and text statement each instruction first came from
        let mut origin: Vec<(usize, usize)> = Vec::new();
        for (ti, t) in self.templates.iter().enumerate() {
            for b in self.bindings(t) {
                let m = self.meaning(t, &b)?;
                for (k, pieces) in t.texts.iter().enumerate() {
                    let mut partial = vec![String::new()];
                    self.expand_pieces(pieces, &b, &mut partial);
                    for text in partial.into_iter().map(|s| normalise(&s)) {
                        if let Some(i) = set.find(&text) {
                            let first = &set.meanings()[set.instructions()[i].meaning];
                            if first.program != m.program {
                                let (ft, fk) = origin[i];
                                return Err(FamilyError::two_meanings(self, &text, (ft, fk), (ti, k), first, &m));
                            }
                            continue;
                        }
                        set.push(text, m.clone());
                        origin.push((ti, k));
                    }
                }
            }
        }
        Ok(set)
    }

    /// Check that every surface form parses, through this family's lexicon,
    /// to its template's program (modulo the domain). Returns the number of
    /// texts checked, or the first mismatch.
    pub fn verify(&self) -> Result<usize, String> {
        let set = self.instructions().map_err(|e| e.to_string())?;
        for ins in set.instructions() {
            let want = &set.meanings()[ins.meaning].program;
            let got = crate::lang::parse_with(&ins.text, &self.lexicon)
                .map_err(|e| format!("`{}` does not parse: {e}", ins.text))?
                .simplify(&self.domain);
            if &got != want {
                return Err(format!("`{}` parses to\n  {got}\nbut its template says\n  {want}", ins.text));
            }
        }
        Ok(set.len())
    }
}

/// Collapse runs of blanks, drop blanks before punctuation, capitalise.
fn normalise(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for w in s.split_whitespace() {
        if !out.is_empty() && !w.starts_with([';', ',', '?', '.', '!']) {
            out.push(' ');
        }
        out.push_str(w);
    }
    let mut c = out.chars();
    match c.next() {
        Some(f) => f.to_uppercase().chain(c).collect(),
        None => out,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_text_with_two_meanings_is_refused_where_it_is_written() {
        let text = "family two\nuse clevr_standard\n\
            template t {\n    text \"Is there a ball?\"\n    program scene | filter_shape[sphere] | exist\n}\n\
            template u {\n    text \"Is there a [rubber] ball?\"\n    program scene | filter_shape[sphere] | exist\n}\n\
            template w {\n    text \"Is there a cube?\"\n    program scene | filter_shape[cube] | exist\n}\n";
        let mut f = Family::parse("two.family", text).unwrap();
        assert_eq!(f.instructions().unwrap().len(), 3, "one text shared by t and u, with one meaning");
        // give u another meaning (the check at load rules this out for texts it expands)
        f.templates[1].program = f.templates[2].program.clone();
        f.templates[1].program_src = f.templates[2].program_src.clone();
        let e = f.instructions().unwrap_err();
        assert_eq!((e.line, e.column), (8, 11), "at u's text");
        assert!(e.message.starts_with("the text `Is there a ball?` has two meanings"), "{}", e.message);
        assert!(e.message.contains("from line 4 (template `t`)"), "{}", e.message);
    }

    #[test]
    fn a_parsed_text_finds_its_meaning_modulo_the_assumptions() {
        let set = Family::shipped("clevr_diverse_colors").unwrap().instructions().unwrap();
        for i in set.instructions() {
            let p = crate::lang::parse(&i.text).unwrap();
            assert_eq!(set.meaning_of(&p), Some(i.meaning), "{}", i.text);
        }
        // the texts name size and material, the meanings do not filter on them
        let p = crate::lang::parse(&set.instructions()[0].text).unwrap();
        assert_eq!(set.find_meaning(&p), None);
        // a program outside the set stays outside
        let p = crate::lang::parse("Is there a large red rubber cube?").unwrap();
        assert_eq!(set.meaning_of(&p), None);
    }
}
