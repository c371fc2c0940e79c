//! The Crafting world's statements: a family file of their own
//! (`grammar/crafting/crafting.family`), Ψ over a transition, and the
//! achieved set V_t that hindsight relabeling reads.
//!
//! # The file
//! The syntax is the family-file language of the push world
//! (`grammar/family.pest`: header, `lexicon`, `phrase`, `slot`, `template`
//! with `text` and `program`); what differs is what the words mean:
//! - slot and lexicon types are `item` (a raw material or a craftable item:
//!   `item wood: wood, logs`) and `workshop` (`workshop0` … `workshop2`);
//! - `phrase v: "…" | "…"` gives a value its multi-word surface forms
//!   (`phrase workshop1: "workshop 1" | "the second workshop"`); a value
//!   with no phrase renders as its lexicon words;
//! - a template's program is one of three statements:
//!   `got[I]` (the step collected raw material I: its count rose; the
//!   `get_I` module), `made[W]` (some recipe fired at workshop W; the
//!   `makeN` module) and `have[I]` (item I is held: a statement about the
//!   state, the tasks' goals). The bracket holds a slot or a value.
//!
//! The push world's `use`, `assume`, `ground`, `where` and `split` speak of
//! scenes of objects, so here they are errors that say so. Every problem of
//! a file is reported at once, at its line and column, as
//! [`FamilyError`]s, like the push world's families; a text that two
//! templates give different meanings is one of them.
//!
//! # Why not the push world's programs
//! The push world's programs are CLEVR's functional programs over a relation
//! graph of objects; the crafting world has no objects to relate, only an
//! inventory and workshop events. Its three statements are predicates over
//! (s, outcome, s′), so a family here compiles to [`Statement`]s instead, and
//! [`CraftSupervisor`] plays the role of [`crate::supervisor::Supervisor`]:
//! Ψ of a statement, and V_t = the transition statements that hold for the
//! step together with the state statements that turned true
//! (Ψ(s_t) = 0 ∧ Ψ(s_{t+1}) = 1), as a [`MeaningSet`].
//!
//! # Reading an instruction
//! The family's language is finite, so an instruction is read by looking
//! its normalised form (lower case, single spaces, no final `.`, `!` or
//! `?`) up among every text the family expands to. A text that is not there
//! gets a [`CraftParseError`] at the first word the family does not know
//! (with the nearest known word), or, when every word is known, with the
//! nearest text the family does give.
//!
//! ```
//! use hal::crafting::family::{CraftFamily, Statement};
//! use hal::crafting::Kind;
//! let f = CraftFamily::shipped();
//! let m = f.parse_instruction("Collect some wood.").unwrap();
//! assert_eq!(f.statements()[m], Statement::Got(Kind::Wood));
//! let e = f.parse_instruction("collect some wod").unwrap_err();
//! assert_eq!(e.column, 14);
//! assert!(e.to_string().contains("`wood`"));
//! ```

use super::{CraftState, Kind, Module, StepOutcome};
use crate::family::parse::{is_token, span, string_body, text_piece, FamilyError, FamilyGrammar, Rule};
use crate::family::{FileSource, Piece};
use crate::supervisor::MeaningSet;
use miette::{NamedSource, SourceSpan};
use pest::iterators::Pair;
use pest::Parser;
use std::collections::{BTreeSet, HashMap};
use std::sync::OnceLock;

/// The shipped family's file name and text.
pub const SHIPPED: (&str, &str) = ("crafting", include_str!("../../grammar/crafting/crafting.family"));

/// What a crafting statement says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
pub enum Statement {
    /// the step collected this raw material (`got[I]`)
    Got(Kind),
    /// some recipe fired at this workshop during the step (`made[W]`)
    Made(usize),
    /// this item is held (`have[I]`)
    Have(Kind),
}

impl Statement {
    /// Ψ over a transition: `before` →(`out`)→ `after`.
    pub fn holds(self, out: &StepOutcome, after: &CraftState) -> bool {
        match self {
            Statement::Got(k) => Module::Get(k).completed_by(out),
            Statement::Made(n) => Module::Make(n).completed_by(out),
            Statement::Have(k) => after.held(k) > 0,
        }
    }
    /// Ψ of a state statement in `s` (`None` for a transition statement).
    pub fn holds_in(self, s: &CraftState) -> Option<bool> {
        match self {
            Statement::Have(k) => Some(s.held(k) > 0),
            _ => None,
        }
    }
    /// The module this statement's reward trains, for `got` and `made`.
    pub fn module(self) -> Option<Module> {
        match self {
            Statement::Got(k) => Some(Module::Get(k)),
            Statement::Made(n) => Some(Module::Make(n)),
            Statement::Have(_) => None,
        }
    }
    /// The program form (`got[wood]`, `made[workshop1]`, `have[bed]`).
    pub fn program(self) -> String {
        match self {
            Statement::Got(k) => format!("got[{k}]"),
            Statement::Made(n) => format!("made[workshop{n}]"),
            Statement::Have(k) => format!("have[{k}]"),
        }
    }
}

/// A slot value of a crafting family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Value {
    Item(Kind),
    Workshop(usize),
}

impl Value {
    fn named(ty: &str, name: &str) -> Option<Value> {
        let k = Kind::from_name(name)?;
        match ty {
            "item" => k.is_item().then_some(Value::Item(k)),
            "workshop" => k.workshop().map(Value::Workshop),
            _ => None,
        }
    }
    fn ty(self) -> &'static str {
        match self {
            Value::Item(_) => "item",
            Value::Workshop(_) => "workshop",
        }
    }
    fn kind(self) -> Kind {
        match self {
            Value::Item(k) => k,
            Value::Workshop(n) => Kind::workshop_kind(n).expect("a workshop number"),
        }
    }
    fn every(ty: &str) -> Vec<Value> {
        Kind::ALL.iter().filter_map(|k| Value::named(ty, k.name())).collect()
    }
}

/// A crafting family: its statements and every text of each.
#[derive(Debug, Clone)]
pub struct CraftFamily {
    name: String,
    description: String,
    statements: Vec<Statement>,
    /// every text with its statement, in template and expansion order
    texts: Vec<(String, usize)>,
    by_text: HashMap<String, usize>,
    vocabulary: BTreeSet<String>,
}

/// An instruction the family does not give: what and where (1-based column).
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
#[error("{message}")]
#[diagnostic(code(hal::crafting::instruction))]
pub struct CraftParseError {
    /// what is wrong
    pub message: String,
    /// 1-based column (in characters) of the offending word
    pub column: usize,
    #[source_code]
    src: NamedSource<String>,
    #[label("here")]
    span: SourceSpan,
}

fn normalise(text: &str) -> String {
    let t = text.trim().trim_end_matches(['.', '!', '?']);
    t.split_whitespace().map(str::to_lowercase).collect::<Vec<_>>().join(" ")
}

impl CraftFamily {
    /// The shipped family (`grammar/crafting/crafting.family`).
    pub fn shipped() -> &'static CraftFamily {
        static F: OnceLock<CraftFamily> = OnceLock::new();
        F.get_or_init(|| CraftFamily::parse(SHIPPED.0, SHIPPED.1).expect("the shipped crafting family parses"))
    }
    /// The shipped family by name (`crafting`), or a family file by path.
    pub fn resolve(name_or_path: &str) -> Result<CraftFamily, FamilyError> {
        if name_or_path == SHIPPED.0 {
            return Ok(CraftFamily::shipped().clone());
        }
        CraftFamily::load(std::path::Path::new(name_or_path))
    }
    /// Reads and parses a family file.
    pub fn load(path: &std::path::Path) -> Result<CraftFamily, FamilyError> {
        let text = crate::input::read_text(path).map_err(|e| FamilyError::io(path, e))?;
        CraftFamily::parse(&path.display().to_string(), &text)
    }
    /// Parses a family file's text (`name` names it in errors).
    pub fn parse(name: &str, text: &str) -> Result<CraftFamily, FamilyError> {
        let file = FileSource { name: name.to_string(), text: text.to_string() };
        let mut pairs = FamilyGrammar::parse(Rule::family_file, text).map_err(|e| {
            let (sp, m) = crate::program::text::pest_error_parts(&e, crate::family::parse::rule_name);
            FamilyError::at(&file, sp, m, "here")
        })?;
        let mut b = Builder { file: &file, words: HashMap::new(), slots: HashMap::new(), problems: vec![], f: None };
        let mut name = String::new();
        let mut description = String::new();
        let mut templates = vec![];
        for p in pairs.next().expect("grammar: family_file").into_inner() {
            match p.as_rule() {
                Rule::header => {
                    let mut it = p.into_inner().filter(|q| !is_token(q.as_rule()));
                    name = it.next().expect("grammar: name").as_str().to_string();
                    description = it.next().map(string_body).unwrap_or_default();
                }
                Rule::item => {
                    let item = p.into_inner().next().expect("grammar: item");
                    if let Some(t) = b.item(item) {
                        templates.push(t);
                    }
                }
                _ => {}
            }
        }
        let mut f = CraftFamily {
            name,
            description,
            statements: vec![],
            texts: vec![],
            by_text: HashMap::new(),
            vocabulary: BTreeSet::new(),
        };
        if b.problems.is_empty() {
            b.f = Some(&mut f);
            for t in &templates {
                b.expand(t);
            }
        }
        if !b.problems.is_empty() {
            return Err(FamilyError::collect(b.problems));
        }
        Ok(f)
    }

    /// The family's name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Its description.
    pub fn description(&self) -> &str {
        &self.description
    }
    /// Its statements (meanings), in the order their first text appears.
    pub fn statements(&self) -> &[Statement] {
        &self.statements
    }
    /// Every text with its statement's index.
    pub fn texts(&self) -> &[(String, usize)] {
        &self.texts
    }
    /// The texts of statement `m`.
    pub fn texts_of(&self, m: usize) -> Vec<&str> {
        self.texts.iter().filter(|(_, s)| *s == m).map(|(t, _)| t.as_str()).collect()
    }
    /// Statement `m`'s first text (its canonical reading).
    pub fn text_of(&self, m: usize) -> &str {
        self.texts.iter().find(|(_, s)| *s == m).map_or("", |(t, _)| t.as_str())
    }
    /// The index of this statement, if the family says it.
    pub fn statement_index(&self, s: Statement) -> Option<usize> {
        self.statements.iter().position(|&x| x == s)
    }
    /// The statement a text of the family means (after normalising it).
    pub fn find(&self, text: &str) -> Option<usize> {
        self.by_text.get(&normalise(text)).copied()
    }

    /// Reads an instruction (module docs).
    pub fn parse_instruction(&self, text: &str) -> Result<usize, CraftParseError> {
        if let Some(m) = self.find(text) {
            return Ok(m);
        }
        let err = |message: String, start: usize, len: usize| CraftParseError {
            message,
            column: text[..start].chars().count() + 1,
            src: NamedSource::new("instruction", text.to_string()),
            span: (start, len).into(),
        };
        let mut at = 0;
        for w in text.split_whitespace() {
            let start = at + text[at..].find(w).expect("the word is in the text");
            at = start + w.len();
            let bare = w.trim_end_matches(['.', '!', '?']).to_lowercase();
            if bare.is_empty() || self.vocabulary.contains(&bare) {
                continue;
            }
            let near = nearest(&bare, self.vocabulary.iter().map(String::as_str)).filter(|(d, _)| *d >= 0.5);
            let hint = near.map(|(_, n)| format!(" (did you mean `{n}`?)")).unwrap_or_default();
            let column = text[..start].chars().count() + 1;
            return Err(err(
                format!("instruction:1:{column}: the family `{}` has no word `{w}`{hint}", self.name),
                start,
                w.len(),
            ));
        }
        let n = normalise(text);
        let near = nearest(&n, self.texts.iter().map(|(t, _)| t.as_str()));
        let hint = near.map(|(_, t)| format!("; the nearest it says is `{t}`")).unwrap_or_default();
        Err(err(
            format!("instruction:1:1: the family `{}` knows every word but does not say this{hint}", self.name),
            0,
            text.len(),
        ))
    }
}

/// The candidate nearest to `word` (normalised Damerau–Levenshtein, so a
/// swapped pair of letters counts once) with its similarity; the first of equals.
fn nearest<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<(f64, &'a str)> {
    let mut best: Option<(f64, &str)> = None;
    for c in candidates {
        let d = strsim::normalized_damerau_levenshtein(word, c);
        if best.is_none_or(|b| d > b.0) {
            best = Some((d, c));
        }
    }
    best
}

/// Ψ and V_t over a crafting family (module docs).
#[derive(Debug, Clone)]
pub struct CraftSupervisor {
    statements: Vec<Statement>,
}

impl CraftSupervisor {
    /// A supervisor for `family`'s statements.
    pub fn new(family: &CraftFamily) -> CraftSupervisor {
        CraftSupervisor { statements: family.statements.clone() }
    }
    /// Number of statements.
    pub fn len(&self) -> usize {
        self.statements.len()
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.statements.is_empty()
    }
    /// Ψ of statement `m` for the transition `before` →(`out`)→ `after`.
    pub fn psi(&self, m: usize, out: &StepOutcome, after: &CraftState) -> bool {
        self.statements[m].holds(out, after)
    }
    /// V_t: the transition statements that hold for the step, and the state
    /// statements false in `before` and true in `after`.
    pub fn achieved(&self, before: &CraftState, out: &StepOutcome, after: &CraftState) -> MeaningSet {
        let mut v = MeaningSet::new(self.statements.len());
        for (m, s) in self.statements.iter().enumerate() {
            let new = match s.holds_in(before) {
                Some(was) => !was && s.holds(out, after),
                None => s.holds(out, after),
            };
            if new {
                v.insert(m);
            }
        }
        v
    }
}

/// A template as read, before expansion.
struct Template {
    texts: Vec<(Vec<Piece>, (usize, usize))>,
    /// `(function, slot or value)`
    program: Option<(String, Arg)>,
    name: String,
    at: (usize, usize),
}

enum Arg {
    Slot(usize),
    Value(Value),
}

struct SlotDecl {
    name: String,
    values: Vec<Value>,
}

struct Builder<'a> {
    file: &'a FileSource,
    /// every value's surface forms: phrases first (they replace words), then lexicon words
    words: HashMap<Value, (Vec<String>, Vec<String>)>,
    slots: HashMap<String, (usize, SlotDecl)>,
    problems: Vec<FamilyError>,
    f: Option<&'a mut CraftFamily>,
}

impl Builder<'_> {
    fn err(&mut self, sp: (usize, usize), message: String) {
        self.problems.push(FamilyError::at(self.file, sp, message, "here"));
    }

    fn value(&mut self, ty: &str, v: &Pair<'_, Rule>) -> Option<Value> {
        let r = Value::named(ty, v.as_str());
        if r.is_none() {
            let known: Vec<&str> = Value::every(ty).iter().map(|v| v.kind().name()).collect();
            self.err(span(v), format!("`{}` is not a crafting {ty}; the {ty}s are {}", v.as_str(), known.join(", ")));
        }
        r
    }

    fn ty(&mut self, t: &Pair<'_, Rule>) -> Option<&'static str> {
        match t.as_str() {
            "item" => Some("item"),
            "workshop" => Some("workshop"),
            other => {
                self.err(span(t), format!("`{other}` is not a crafting type; the types are item and workshop"));
                None
            }
        }
    }

    fn item(&mut self, p: Pair<'_, Rule>) -> Option<Template> {
        let sp = span(&p);
        let rule = p.as_rule();
        let mut it = p.into_inner().filter(|q| !is_token(q.as_rule()));
        match rule {
            Rule::lexicon_block => {
                for e in it {
                    let mut e = e.into_inner().filter(|q| !is_token(q.as_rule()));
                    let (t, v) = (e.next().expect("grammar: kind"), e.next().expect("grammar: value"));
                    let Some(ty) = self.ty(&t) else { continue };
                    let Some(v) = self.value(ty, &v) else { continue };
                    for w in e {
                        let word = w.as_str().to_lowercase();
                        self.words.entry(v).or_default().1.push(word);
                    }
                }
            }
            Rule::phrase_decl => {
                let v = it.next().expect("grammar: value");
                let value = Value::named("item", v.as_str()).or_else(|| Value::named("workshop", v.as_str()));
                let Some(value) = value else {
                    self.err(span(&v), format!("`{}` is neither a crafting item nor a workshop", v.as_str()));
                    return None;
                };
                let forms: Vec<String> = it.map(|s| normalise(&string_body(s))).collect();
                let entry = &mut self.words.entry(value).or_default().0;
                let twice = !entry.is_empty();
                *entry = forms;
                if twice {
                    self.err(span(&v), format!("`{}` has a phrase already", v.as_str()));
                }
            }
            Rule::slot_decl => {
                let name = it.next().expect("grammar: slot name");
                let t = it.next().expect("grammar: slot type");
                let ty = self.ty(&t)?;
                let mut values = vec![];
                for v in it {
                    if let Some(v) = self.value(ty, &v) {
                        values.push(v);
                    }
                }
                if values.is_empty() {
                    values = Value::every(ty);
                }
                let n = self.slots.len();
                if self
                    .slots
                    .insert(name.as_str().to_string(), (n, SlotDecl { name: name.as_str().into(), values }))
                    .is_some()
                {
                    self.err(span(&name), format!("slot `{}` is declared twice", name.as_str()));
                }
            }
            Rule::template_block => return self.template(it, sp),
            Rule::use_decl | Rule::assume_decl | Rule::split_decl => {
                let what = match rule {
                    Rule::use_decl => "`use` (a base vocabulary of the push world)",
                    Rule::assume_decl => "`assume` (attributes of every object)",
                    _ => "`split` (held-out words of the push world)",
                };
                self.err(sp, format!("{what} has no meaning in a crafting family"));
            }
            r => unreachable!("grammar: {r:?} as an item"),
        }
        None
    }

    fn template<'i>(&mut self, mut it: impl Iterator<Item = Pair<'i, Rule>>, at: (usize, usize)) -> Option<Template> {
        let name = it.next().expect("grammar: template name").as_str().to_string();
        let mut t = Template { texts: vec![], program: None, name, at };
        let (mut texts, mut programs) = (0, 0);
        for s in it {
            let s = s.into_inner().next().expect("grammar: template statement");
            let sp = span(&s);
            match s.as_rule() {
                Rule::text_stmt => {
                    texts += 1;
                    let body = s.into_inner().find(|q| q.as_rule() == Rule::string).expect("grammar: text string");
                    let b = body.into_inner().next();
                    let (off, text) = b.map_or((sp.1, ""), |b| (b.as_span().start(), b.as_str()));
                    if let Some(pieces) = self.text(text, off) {
                        t.texts.push((pieces, (off, off + text.len())));
                    }
                }
                Rule::program_stmt => {
                    programs += 1;
                    if programs > 1 {
                        self.err(sp, format!("template `{}` has a second program", t.name));
                        continue;
                    }
                    t.program = self.program(s);
                }
                Rule::where_stmt | Rule::ground_stmt => {
                    let w = if s.as_rule() == Rule::where_stmt { "where" } else { "ground" };
                    self.err(sp, format!("`{w}` speaks of objects of a scene and has no meaning in a crafting family"));
                }
                r => unreachable!("grammar: {r:?} in a template"),
            }
        }
        if programs == 0 {
            self.err(at, format!("template `{}` has no program (got[…], made[…] or have[…])", t.name));
        }
        if texts == 0 {
            self.err(at, format!("template `{}` has no text", t.name));
        }
        Some(t)
    }

    fn program(&mut self, s: Pair<'_, Rule>) -> Option<(String, Arg)> {
        let pipeline = s.into_inner().find(|q| q.as_rule() == Rule::pipeline).expect("grammar: pipeline");
        let psp = span(&pipeline);
        let stages: Vec<Pair<'_, Rule>> = pipeline.into_inner().collect();
        if stages.len() != 1 {
            self.err(psp, "a crafting program is one statement: got[…], made[…] or have[…]".into());
            return None;
        }
        let mut parts = stages[0].clone().into_inner();
        let op = parts.next().expect("grammar: op name");
        let (fun, ty) = match op.as_str() {
            "got" => ("got", "item"),
            "made" => ("made", "workshop"),
            "have" => ("have", "item"),
            other => {
                self.err(span(&op), format!("`{other}` is not a crafting statement; they are got, made and have"));
                return None;
            }
        };
        let (arg, inputs) = (parts.next(), parts.next());
        let Some(arg) = arg.filter(|a| a.as_rule() == Rule::op_value) else {
            self.err(span(&stages[0]), format!("`{fun}` needs a {ty} in brackets: {fun}[…]"));
            return None;
        };
        if let Some(i) = inputs {
            self.err(span(&i), format!("`{fun}` takes no further inputs"));
            return None;
        }
        let word = arg.into_inner().next().expect("grammar: value word");
        let w = word.as_str().trim_start_matches('<').trim_end_matches('>');
        let a = if let Some((k, slot)) = self.slots.get(w) {
            let bad = slot.values.iter().find(|v| v.ty() != ty || (fun == "got" && !v.kind().is_raw()));
            if let Some(v) = bad {
                let message = if v.ty() != ty {
                    format!("`{fun}[{w}]` needs a {ty} slot, and `{w}` is a {} slot", v.ty())
                } else {
                    format!("`got[{w}]` needs raw materials, and slot `{w}` holds `{}`, which is not one", v.kind())
                };
                self.err(span(&word), message);
                return None;
            }
            Arg::Slot(*k)
        } else {
            let v = self.value(ty, &word)?;
            if fun == "got" && !v.kind().is_raw() {
                self.err(span(&word), format!("`got[{w}]`: only raw materials are collected"));
                return None;
            }
            Arg::Value(v)
        };
        Some((fun.to_string(), a))
    }

    fn text(&mut self, body: &str, off: usize) -> Option<Vec<Piece>> {
        let parsed = FamilyGrammar::parse(Rule::text_template, body);
        let top = match parsed {
            Ok(mut p) => p.next().expect("grammar: text_template"),
            Err(e) => {
                let ((x, y), m) = crate::program::text::pest_error_parts(&e, crate::family::parse::rule_name);
                self.err((off + x, off + y), format!("in this text template: {m}"));
                return None;
            }
        };
        let mut out = vec![];
        for p in top.into_inner() {
            if p.as_rule() != Rule::EOI {
                out.push(text_piece(p, &mut |q| self.slot_piece(q, off).ok_or(())).ok()?);
            }
        }
        Some(out)
    }

    /// A slot reference of a text: its slot index (no plurals here).
    fn slot_piece(&mut self, p: Pair<'_, Rule>, off: usize) -> Option<Piece> {
        let (a, b) = span(&p);
        let mut it = p.into_inner();
        let id = it.next().expect("grammar: ident");
        if it.next().is_some() {
            self.err((off + a, off + b), "a crafting family has no plurals (`<…>s`)".into());
            return None;
        }
        let Some((k, _)) = self.slots.get(id.as_str()) else {
            let (a, b) = span(&id);
            self.err((off + a, off + b), format!("unknown slot `{}` in the text", id.as_str()));
            return None;
        };
        Some(Piece::Slot(*k, false))
    }

    fn forms(&self, v: Value) -> Vec<String> {
        let (phrases, words) = self.words.get(&v).cloned().unwrap_or_default();
        if phrases.is_empty() {
            words
        } else {
            phrases
        }
    }

    /// Every text of `t` for every value of its program's slot.
    fn expand(&mut self, t: &Template) {
        let Some((fun, arg)) = &t.program else { return };
        let slot_of = |k: usize| self.slots.values().find(|(i, _)| *i == k).map(|(_, s)| s);
        let (slot, values) = match arg {
            Arg::Slot(k) => (Some(*k), slot_of(*k).expect("a declared slot").values.clone()),
            Arg::Value(v) => (None, vec![*v]),
        };
        for (pieces, text_at) in &t.texts {
            for used in slots_in(pieces) {
                if Some(used) != slot {
                    let n = slot_of(used).map_or(String::new(), |s| s.name.clone());
                    let arg_name = slot.and_then(slot_of).map_or("a value".to_string(), |s| format!("`{}`", s.name));
                    self.err(*text_at, format!("the text uses slot `{n}`, but the program `{fun}` uses {arg_name}"));
                    return;
                }
            }
        }
        for v in values {
            let forms = self.forms(v);
            if forms.is_empty() && t.texts.iter().any(|(p, _)| !slots_in(p).is_empty()) {
                self.err(
                    t.at,
                    format!("template `{}`: `{}` has no words (give it lexicon words or a phrase)", t.name, v.kind()),
                );
                return;
            }
            let statement = match (fun.as_str(), v) {
                ("got", Value::Item(k)) => Statement::Got(k),
                ("made", Value::Workshop(n)) => Statement::Made(n),
                ("have", Value::Item(k)) => Statement::Have(k),
                _ => unreachable!("checked when the program was read"),
            };
            for (pieces, text_at) in &t.texts {
                let mut acc = vec![String::new()];
                expand_pieces(pieces, &forms, &mut acc);
                for text in acc {
                    let text = normalise(&text);
                    self.add(text, statement, *text_at);
                }
            }
        }
    }

    fn add(&mut self, text: String, statement: Statement, at: (usize, usize)) {
        let f = self.f.as_deref_mut().expect("expanding into a family");
        let m = match f.statements.iter().position(|&s| s == statement) {
            Some(m) => m,
            None => {
                f.statements.push(statement);
                f.statements.len() - 1
            }
        };
        match f.by_text.get(&text) {
            Some(&old) if old != m => {
                let message = format!(
                    "the text `{text}` has two meanings: {} here and {} before",
                    statement.program(),
                    f.statements[old].program()
                );
                self.err(at, message);
            }
            Some(_) => {}
            None => {
                f.vocabulary.extend(text.split(' ').map(str::to_string));
                f.by_text.insert(text.clone(), m);
                f.texts.push((text, m));
            }
        }
    }
}

fn slots_in(pieces: &[Piece]) -> Vec<usize> {
    let mut out = vec![];
    for p in pieces {
        match p {
            Piece::Slot(k, _) => out.push(*k),
            Piece::Choice(alts) | Piece::Optional(alts) => alts.iter().for_each(|a| out.extend(slots_in(a))),
            Piece::Text(_) => {}
        }
    }
    out
}

fn expand_pieces(pieces: &[Piece], forms: &[String], acc: &mut Vec<String>) {
    for p in pieces {
        let options: Vec<String> = match p {
            Piece::Text(t) => vec![t.clone()],
            Piece::Slot(..) => forms.to_vec(),
            Piece::Choice(alts) | Piece::Optional(alts) => {
                let mut opts = if matches!(p, Piece::Optional(_)) { vec![String::new()] } else { vec![] };
                for a in alts {
                    let mut sub = vec![String::new()];
                    expand_pieces(a, forms, &mut sub);
                    opts.extend(sub);
                }
                opts
            }
        };
        *acc = acc.iter().flat_map(|a| options.iter().map(move |o| format!("{a}{o}"))).collect();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn problems(text: &str) -> Vec<String> {
        match CraftFamily::parse("t.family", text) {
            Ok(_) => vec![],
            Err(e) => e.problems().map(|p| format!("{}:{}: {}", p.line, p.column, p.message)).collect(),
        }
    }

    #[test]
    fn the_shipped_family_says_every_module_and_goal() {
        let f = CraftFamily::shipped();
        assert_eq!(f.name(), "crafting");
        for m in Module::ALL {
            let s = match m {
                Module::Get(k) => Statement::Got(k),
                Module::Make(n) => Statement::Made(n),
            };
            let i = f.statement_index(s).unwrap_or_else(|| panic!("{m} has no statement"));
            assert_eq!(f.statements()[i].module(), Some(m));
        }
        for t in super::super::TASKS {
            assert!(f.statement_index(Statement::Have(t.goal)).is_some(), "{}", t.name);
        }
        assert_eq!(f.statements().len(), 8 + 11);
        assert_eq!(f.find("Make something at workshop 1"), f.statement_index(Statement::Made(1)));
        assert_eq!(f.find("use the second workshop"), f.statement_index(Statement::Made(1)));
        assert_eq!(f.find("have a bed"), f.statement_index(Statement::Have(Kind::Bed)));
        assert_eq!(f.text_of(f.statement_index(Statement::Got(Kind::Wood)).unwrap()), "get wood");
        // every text reads back to its own statement
        for (t, m) in f.texts() {
            assert_eq!(f.parse_instruction(t).unwrap(), *m, "{t}");
        }
    }

    #[test]
    fn unknown_words_and_unsaid_texts_are_located() {
        let f = CraftFamily::shipped();
        let e = f.parse_instruction("pick up the gme").unwrap_err();
        assert_eq!(e.column, 13);
        assert!(e.message.contains("no word `gme`") && e.message.contains("`gem`"), "{}", e.message);
        let e = f.parse_instruction("have wood workshop").unwrap_err();
        assert_eq!(e.column, 1);
        assert!(e.message.contains("does not say this"), "{}", e.message);
    }

    #[test]
    fn the_supervisor_gives_psi_and_the_achieved_set() {
        let f = CraftFamily::shipped();
        let sup = CraftSupervisor::new(f);
        let mut s = CraftState::empty((4, 4));
        s.step(super::super::Action::Right);
        s.set(6, 4, Some(Kind::Workshop1));
        s.give(Kind::Wood, 1);
        let before = s.clone();
        let out = s.step(super::super::Action::Use);
        let v: Vec<Statement> = sup.achieved(&before, &out, &s).iter().map(|m| f.statements()[m]).collect();
        assert_eq!(v, vec![Statement::Made(1), Statement::Have(Kind::Stick)]);
        let have_stick = f.statement_index(Statement::Have(Kind::Stick)).unwrap();
        assert!(sup.psi(have_stick, &out, &s));
        // a second use: the recipe does not fire again (no wood), nothing is achieved
        let before = s.clone();
        let out = s.step(super::super::Action::Use);
        assert!(sup.achieved(&before, &out, &s).is_empty());
        assert!(sup.psi(have_stick, &out, &s), "still held");
    }

    #[test]
    fn bad_files_get_every_problem_at_its_place() {
        let p = problems(
            "family t\nuse clevr\nlexicon { item wod: wood\n color red: red }\nslot I: item in {plank}\n\
             template a { text \"get <I>\"\n program got[I] }\ntemplate b { text \"x <J>\"\n program make[I] }\n",
        );
        assert_eq!(p.len(), 6, "{p:#?}");
        assert!(p[0].starts_with("2:1: `use`"), "{p:#?}");
        assert!(p[1].starts_with("3:16: `wod` is not a crafting item"), "{p:#?}");
        assert!(p[2].starts_with("4:2: `color` is not a crafting type"), "{p:#?}");
        assert!(p[3].contains("`got[I]` needs raw materials, and slot `I` holds `plank`"), "{p:#?}");
        assert!(p[4].contains("unknown slot `J`"), "{p:#?}");
        assert!(p[5].contains("`make` is not a crafting statement"), "{p:#?}");
    }

    #[test]
    fn a_text_with_two_meanings_is_refused() {
        let p = problems(
            "family t\nlexicon { item gold: gold }\nslot R: item in {gold}\nslot I: item in {gold}\n\
             template a { text \"get the <R>\"\n program got[R] }\ntemplate b { text \"get the <I>\"\n program have[I] }\n",
        );
        assert_eq!(p.len(), 1, "{p:#?}");
        assert!(
            p[0].starts_with("7:20:") && p[0].contains("two meanings: have[gold] here and got[gold] before"),
            "{p:#?}"
        );
    }

    #[test]
    fn a_syntax_error_is_located() {
        let p = problems("family t\ntemplate a { text \"get wood\" programme got[wood] }\n");
        assert_eq!(p.len(), 1);
        assert!(p[0].starts_with("2:30: expected `}` or a template statement"), "{p:#?}");
    }
}
