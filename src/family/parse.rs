//! Family files: pest pairs → [`Family`], with located errors.

use super::{Family, FileSource, Piece, Slot, SlotType, SlotValue, Template};
use crate::lang::Lexicon;
use crate::program::text::{pest_error_parts, pipeline_from_pair, ProgramGrammar, ProgramParseError, ProgramRule};
use crate::program::Domain;
use crate::scene::{AttrValue, Attribute, Relation, Shape};
use miette::{NamedSource, SourceSpan};
use pest::iterators::Pair;
use pest::Parser;
use std::collections::HashMap;
use std::sync::Arc;

#[derive(pest_derive::Parser)]
#[grammar = "../grammar/program.pest"]
#[grammar = "../grammar/family.pest"]
pub(crate) struct FamilyGrammar;

/// A family file that cannot be used: what is wrong and where (file, line, column).
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
#[error("{file}:{line}:{column}: {message}")]
#[diagnostic(code(hal::family))]
pub struct FamilyError {
    /// What is wrong.
    pub message: String,
    /// The file.
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    #[source_code]
    src: NamedSource<String>,
    #[label("{label}")]
    span: SourceSpan,
    label: String,
    /// The file's other problems, in file order (a file is checked whole).
    #[related]
    pub others: Vec<FamilyError>,
}

impl FamilyError {
    /// This problem and the others, in file order.
    pub fn problems(&self) -> impl Iterator<Item = &FamilyError> {
        std::iter::once(self).chain(self.others.iter())
    }

    /// One error of several problems (at least one), in file order.
    pub(crate) fn collect(mut problems: Vec<FamilyError>) -> FamilyError {
        problems.sort_by_key(|p| (p.line, p.column));
        let mut first = problems.remove(0);
        first.others = problems;
        first
    }

    pub(crate) fn at(file: &FileSource, span: (usize, usize), message: String, label: &str) -> FamilyError {
        let (line, column) = super::assume::line_col(&file.text, span.0);
        FamilyError {
            message,
            file: file.name.clone(),
            line,
            column,
            src: NamedSource::new(file.name.clone(), file.text.clone()),
            span: (span.0, span.1.saturating_sub(span.0)).into(),
            label: label.into(),
            others: vec![],
        }
    }

    pub(crate) fn io(path: &std::path::Path, e: crate::input::InputError) -> FamilyError {
        use crate::input::InputError;
        let f = FileSource { name: path.display().to_string(), text: String::new() };
        let mut err = FamilyError::at(&f, (0, 0), format!("cannot read the family file: {}", e.reason()), "");
        if let InputError::NotText { line, column, .. } = e {
            (err.line, err.column) = (line, column);
        }
        err
    }

    /// `text` comes from two text statements (template, text index) with different meanings.
    pub(crate) fn two_meanings(
        f: &Family,
        text: &str,
        first: (usize, usize),
        second: (usize, usize),
        a: &super::Meaning,
        b: &super::Meaning,
    ) -> FamilyError {
        let (t1, t2) = (&f.templates[first.0], &f.templates[second.0]);
        let file = &t2.program_at.1;
        let line = file.text[..t1.text_at[first.1].0.min(file.text.len())].matches('\n').count() + 1;
        let whence = |t: &super::Template, m: &super::Meaning| {
            let b: Vec<String> = m.binding.iter().map(|(n, v)| format!("{n} = {}", v.name())).collect();
            if b.is_empty() {
                format!("template `{}`", t.name)
            } else {
                format!("template `{}`, {}", t.name, b.join(", "))
            }
        };
        let message = format!(
            "the text `{text}` has two meanings: here ({}) it is\n  {}\nbut from line {line} ({}) it is\n  {}",
            whence(t2, b),
            b.program,
            whence(t1, a),
            a.program
        );
        FamilyError::at(file, t2.text_at[second.1], message, "this text")
    }

    pub(crate) fn program(at: &(usize, Arc<FileSource>), e: ProgramParseError) -> FamilyError {
        let (a, b) = e.span();
        FamilyError::at(&at.1, (at.0 + a, at.0 + b), e.message, "in this program")
    }
}

pub(crate) fn rule_name(r: &Rule) -> &'static str {
    match r {
        Rule::header | Rule::kw_family => "`family <name>`",
        Rule::item => "a declaration (use, assume, lexicon, phrase, slot, template, split)",
        Rule::use_decl | Rule::kw_use => "`use`",
        Rule::assume_decl | Rule::kw_assume => "`assume`",
        Rule::lexicon_block | Rule::kw_lexicon => "`lexicon`",
        Rule::lexicon_entry => "a lexicon entry (`color red: red, crimson`)",
        Rule::phrase_decl | Rule::kw_phrase => "`phrase`",
        Rule::slot_decl | Rule::kw_slot => "`slot`",
        Rule::template_block | Rule::kw_template => "`template`",
        Rule::template_stmt => "a template statement (where, ground, text, program)",
        Rule::split_decl | Rule::kw_split => "`split`",
        Rule::ident | Rule::typed_value => "a name",
        Rule::lex_word => "a word",
        Rule::string => "a quoted string",
        Rule::constraint | Rule::comparison => "a constraint (`A != B`)",
        Rule::ground_item => "a slot or (slot, slot)",
        Rule::pipeline | Rule::stage | Rule::op_name => "a program",
        Rule::op_value | Rule::value_word => "a value in brackets",
        Rule::colon => "`:`",
        Rule::open_brace => "`{`",
        Rule::close_brace => "`}`",
        Rule::EOI => "the end of the file",
        _ => "something else",
    }
}

/// One piece of a text template (`grammar/family.pest`'s `text_template`):
/// literal text, a choice or optional choice of sequences, or a slot
/// reference, which `slot` turns into a piece (or refuses).
pub(crate) fn text_piece<E>(
    p: Pair<'_, Rule>,
    slot: &mut dyn FnMut(Pair<'_, Rule>) -> Result<Piece, E>,
) -> Result<Piece, E> {
    Ok(match p.as_rule() {
        Rule::literal | Rule::literal_in_choice => Piece::Text(p.as_str().to_string()),
        Rule::slot_ref => slot(p)?,
        Rule::choice | Rule::optional => {
            let opt = p.as_rule() == Rule::optional;
            let mut alts = vec![];
            for a in p.into_inner() {
                let mut seq = vec![];
                for q in a.into_inner() {
                    seq.push(text_piece(q, slot)?);
                }
                alts.push(seq);
            }
            if opt {
                Piece::Optional(alts)
            } else {
                Piece::Choice(alts)
            }
        }
        r => unreachable!("grammar: {r:?} in text"),
    })
}

/// Keywords and punctuation: pairs that carry no content.
pub(crate) fn is_token(r: Rule) -> bool {
    use Rule::*;
    matches!(
        r,
        kw_family
            | kw_use
            | kw_assume
            | kw_lexicon
            | kw_phrase
            | kw_slot
            | kw_in
            | kw_template
            | kw_where
            | kw_ground
            | kw_text
            | kw_program
            | kw_split
            | colon
            | open_brace
            | close_brace
    )
}

pub(crate) fn span(p: &Pair<'_, Rule>) -> (usize, usize) {
    (p.as_span().start(), p.as_span().end())
}

struct Builder<'s> {
    bases: &'s dyn Fn(&str) -> Option<Family>,
    file: Arc<FileSource>,
    src: &'s str,
    family: Family,
    slot_index: HashMap<String, usize>,
    /// every problem found so far (the file is checked whole)
    problems: Vec<FamilyError>,
    /// where this file declared each template, phrase and split (for "declared twice")
    declared: HashMap<(&'static str, String), usize>,
}

pub(super) fn parse_family(
    name: &str,
    text: &str,
    bases: &dyn Fn(&str) -> Option<Family>,
) -> Result<Family, FamilyError> {
    let file = Arc::new(FileSource { name: name.to_string(), text: text.to_string() });
    if let Some(sp) = crate::program::text::too_deep(text, crate::lang::MAX_NESTING) {
        let m = crate::program::text::too_deep_message(crate::lang::MAX_NESTING);
        return Err(FamilyError::at(&file, sp, m, "too deep"));
    }
    let mut pairs = FamilyGrammar::parse(Rule::family_file, text).map_err(|e| {
        let (sp, m) = pest_error_parts(&e, rule_name);
        FamilyError::at(&file, sp, m, "here")
    })?;
    let top = pairs.next().expect("grammar: family_file");
    let mut b = Builder {
        bases,
        file: file.clone(),
        src: text,
        family: Family {
            name: String::new(),
            description: String::new(),
            lexicon: Lexicon::new(),
            phrases: HashMap::new(),
            domain: Domain::default(),
            assumptions: vec![],
            slots: vec![],
            templates: vec![],
            heldout: "red".into(),
        },
        slot_index: HashMap::new(),
        problems: vec![],
        declared: HashMap::new(),
    };
    for p in top.into_inner() {
        match p.as_rule() {
            Rule::header => {
                let mut it = p.into_inner();
                it.next(); // kw
                b.family.name = it.next().expect("grammar: name").as_str().to_string();
                if let Some(d) = it.next() {
                    b.family.description = string_body(d);
                }
            }
            Rule::item => {
                if let Err(e) = b.item(p.into_inner().next().expect("grammar: item")) {
                    b.problems.push(e);
                }
            }
            Rule::EOI => {}
            r => unreachable!("grammar: {r:?} at top level"),
        }
    }
    if b.problems.is_empty() {
        b.verify_templates();
    }
    if !b.problems.is_empty() {
        return Err(FamilyError::collect(b.problems));
    }
    Ok(b.family)
}

pub(crate) fn string_body(p: Pair<'_, Rule>) -> String {
    p.into_inner().next().map_or(String::new(), |b| b.as_str().to_string())
}

impl Builder<'_> {
    fn err(&self, sp: (usize, usize), message: String) -> FamilyError {
        FamilyError::at(&self.file, sp, message, "here")
    }

    fn line_of(&self, offset: usize) -> usize {
        self.src[..offset.min(self.src.len())].matches('\n').count() + 1
    }

    /// Record that `what` (`template`, `phrase`, `split`) named `name` is
    /// declared at `sp`; a second declaration is a problem.
    fn declare(&mut self, what: &'static str, name: &str, sp: (usize, usize)) {
        match self.declared.get(&(what, name.to_string())) {
            Some(&first) => {
                let line = self.line_of(first);
                let e = self.err(sp, format!("{what} `{name}` is declared twice (first on line {line})"));
                self.problems.push(e);
            }
            None => {
                self.declared.insert((what, name.to_string()), sp.0);
            }
        }
    }

    /// Check a lexicon word before it is added with meaning `sense`: not a
    /// grammar keyword, and not a word that already means something else
    /// (which `use` order would then decide).
    fn check_word(&mut self, w: &Pair<'_, Rule>, sense: &str, now: Option<String>) {
        let word = w.as_str().to_ascii_lowercase();
        // `big` is a keyword ("how big is …") that the grammar also reads as a content word
        if word != "big" && crate::lang::KEYWORDS.contains(&word.as_str()) {
            let e = self.err(span(w), format!("`{word}` is a word of the instruction grammar, not a lexicon word"));
            self.problems.push(e);
        } else if let Some(old) = now.filter(|old| old != sense) {
            let e = self.err(span(w), format!("`{word}` already means {old}; a word has one meaning (here: {sense})"));
            self.problems.push(e);
        }
    }

    fn item(&mut self, p: Pair<'_, Rule>) -> Result<(), FamilyError> {
        let sp = span(&p);
        let rule = p.as_rule();
        let mut it = p.into_inner().filter(|q| !is_token(q.as_rule())).peekable();
        match rule {
            Rule::use_decl => {
                let n = it.next().expect("grammar: name");
                let base = (self.bases)(n.as_str()).ok_or_else(|| {
                    self.err(
                        span(&n),
                        format!("unknown family `{}` (shipped: clevr, clevr_standard, clevr_diverse)", n.as_str()),
                    )
                })?;
                // a base word that this file's lexicon already gave another meaning
                let mut clashes: Vec<String> = vec![];
                for (w, sense) in base.lexicon.content_words() {
                    if let Some(old) = self.family.lexicon.content(w).filter(|old| *old != sense) {
                        clashes.push(format!("`{w}` ({old} here, {sense} in `{}`)", n.as_str()));
                    }
                }
                for (w, r) in base.lexicon.relation_entries() {
                    if let Some(old) = self.family.lexicon.relation(w).filter(|old| *old != r) {
                        clashes.push(format!("`{w}` (relation {old} here, relation {r} in `{}`)", n.as_str()));
                    }
                }
                if !clashes.is_empty() {
                    clashes.sort();
                    let e = self.err(
                        sp,
                        format!(
                            "`use {}` after the lexicon gives words another meaning: {}; put `use` first and keep one meaning per word",
                            n.as_str(),
                            clashes.join(", ")
                        ),
                    );
                    self.problems.push(e);
                }
                self.family.lexicon.extend(&base.lexicon);
                for (r, ph) in &base.phrases {
                    self.family.phrases.entry(*r).or_insert_with(|| ph.clone());
                }
                for v in &base.domain.fixed {
                    if !self.family.domain.fixed.contains(v) {
                        self.family.domain.fixed.push(*v);
                    }
                }
                // a value this file assumes already keeps this file's declaration
                for a in &base.assumptions {
                    if !self.family.assumptions.iter().any(|b| b.value == a.value) {
                        self.family.assumptions.push(a.clone());
                    }
                }
            }
            Rule::assume_decl => {
                for tv in it {
                    let at = span(&tv);
                    let v = self.typed_value(tv)?;
                    match v {
                        SlotValue::Attr(a) => {
                            if !self.family.domain.fixed.contains(&a) {
                                self.family.domain.fixed.push(a);
                            }
                            // the file's own declaration replaces one that came with `use`
                            let own = super::assume::Assumption::new(a, &self.file, at);
                            match self.family.assumptions.iter_mut().find(|b| b.value == a) {
                                Some(b) if b.file != self.file.name => *b = own,
                                Some(_) => {}
                                None => self.family.assumptions.push(own),
                            }
                        }
                        SlotValue::Relation(_) => {
                            return Err(self.err(sp, "only attribute values can be assumed".into()))
                        }
                    }
                }
            }
            Rule::lexicon_block => {
                for e in it {
                    self.lexicon_entry(e)?;
                }
            }
            Rule::phrase_decl => {
                let r = it.next().expect("grammar: relation");
                let rel: Relation =
                    r.as_str().parse().map_err(|e: crate::scene::UnknownValue| self.err(span(&r), e.to_string()))?;
                self.declare("phrase", rel.name(), span(&r));
                let forms: Vec<String> = it.map(string_body).collect();
                self.family.phrases.insert(rel, forms);
            }
            Rule::slot_decl => {
                let n = it.next().expect("grammar: slot name");
                let t = it.next().expect("grammar: slot type");
                let ty = match t.as_str() {
                    "relation" => SlotType::Relation,
                    a => SlotType::Attr(a.parse().map_err(|_| {
                        self.err(
                            span(&t),
                            format!("unknown slot type `{a}` (expected size, color, material, shape or relation)"),
                        )
                    })?),
                };
                let values: Vec<SlotValue> = if it.peek().is_some() {
                    it.map(|v| self.value_of(ty, &v)).collect::<Result<_, _>>()?
                } else {
                    match ty {
                        SlotType::Relation => Relation::ALL.iter().map(|&r| SlotValue::Relation(r)).collect(),
                        SlotType::Attr(a) => (0..a.cardinality())
                            .map(|i| SlotValue::Attr(AttrValue::from_parts(a, i).expect("in range")))
                            .collect(),
                    }
                };
                if self.slot_index.contains_key(n.as_str()) {
                    return Err(self.err(span(&n), format!("slot `{}` is declared twice", n.as_str())));
                }
                self.slot_index.insert(n.as_str().to_string(), self.family.slots.len());
                self.family.slots.push(Slot { name: n.as_str().to_string(), ty, values });
            }
            Rule::template_block => self.template(it)?,
            Rule::split_decl => {
                let kind = it.next().expect("grammar");
                let key = it.next().expect("grammar");
                let word = it.next().expect("grammar");
                if kind.as_str() != "systematic" || key.as_str() != "heldout" {
                    return Err(self.err(sp, "expected `split systematic: heldout <word>`".into()));
                }
                self.declare("split", kind.as_str(), span(&kind));
                self.family.heldout = word.as_str().to_ascii_lowercase();
            }
            r => unreachable!("grammar: {r:?} as item"),
        }
        Ok(())
    }

    fn value_of(&self, ty: SlotType, v: &Pair<'_, Rule>) -> Result<SlotValue, FamilyError> {
        match ty {
            SlotType::Relation => v.as_str().parse().map(SlotValue::Relation),
            SlotType::Attr(a) => AttrValue::parse_in(a, v.as_str()).map(SlotValue::Attr),
        }
        .map_err(|e| self.err(span(v), e.to_string()))
    }

    fn typed_value(&self, p: Pair<'_, Rule>) -> Result<SlotValue, FamilyError> {
        let mut it = p.into_inner();
        let k = it.next().expect("grammar: kind");
        let v = it.next().expect("grammar: value");
        let ty = match k.as_str() {
            "relation" => SlotType::Relation,
            a => SlotType::Attr(a.parse().map_err(|e: crate::scene::UnknownValue| self.err(span(&k), e.to_string()))?),
        };
        self.value_of(ty, &v)
    }

    fn lexicon_entry(&mut self, p: Pair<'_, Rule>) -> Result<(), FamilyError> {
        use crate::lang::Sense;
        let mut it = p.into_inner().filter(|q| !is_token(q.as_rule()));
        let kind = it.next().expect("grammar: kind");
        let value = it.next().expect("grammar: value");
        let words: Vec<Pair<'_, Rule>> = it.collect();
        let bad = |this: &Self, e: String| this.err(span(&value), e);
        let content = |this: &Self, w: &Pair<'_, Rule>| this.family.lexicon.content(w.as_str()).map(|s| s.to_string());
        match kind.as_str() {
            "noun" | "shape" => {
                let shape = match (kind.as_str(), value.as_str()) {
                    ("noun", "thing") => None,
                    ("noun", s) => Some(
                        s.parse::<Shape>().map_err(|e| bad(self, format!("{e}; a noun names a shape or `thing`")))?,
                    ),
                    (_, s) => Some(s.parse::<Shape>().map_err(|e| bad(self, e.to_string()))?),
                };
                let sense = Sense::Noun(shape).to_string();
                for w in &words {
                    let now = content(self, w);
                    self.check_word(w, &sense, now);
                    self.family.lexicon.add_noun(shape, w.as_str(), None);
                }
            }
            "plural" => {
                let shape = match self.family.lexicon.content(value.as_str()) {
                    Some(Sense::Noun(shape)) => shape,
                    _ => {
                        return Err(bad(
                            self,
                            format!(
                                "`plural {}`: `{}` is not a noun of the lexicon yet",
                                value.as_str(),
                                value.as_str()
                            ),
                        ))
                    }
                };
                let sense = Sense::Noun(shape).to_string();
                for w in &words {
                    let now = content(self, w);
                    self.check_word(w, &sense, now);
                    self.family.lexicon.add_noun(shape, value.as_str(), Some(w.as_str()));
                }
            }
            "relation" => {
                let r: Relation =
                    value.as_str().parse().map_err(|e: crate::scene::UnknownValue| bad(self, e.to_string()))?;
                let sense = format!("relation {r}");
                for w in &words {
                    let now = self.family.lexicon.relation(w.as_str()).map(|r| format!("relation {r}"));
                    self.check_word(w, &sense, now);
                    self.family.lexicon.add_relation(r, w.as_str());
                }
            }
            k => {
                let a: Attribute = k.parse().map_err(|_| {
                    self.err(span(&kind), format!("unknown lexicon kind `{k}` (expected size, color, material, shape, noun, plural or relation)"))
                })?;
                let v = AttrValue::parse_in(a, value.as_str()).map_err(|e| bad(self, e.to_string()))?;
                let sense = Sense::Value(v).to_string();
                for w in &words {
                    let now = content(self, w);
                    self.check_word(w, &sense, now);
                    self.family.lexicon.add_value(v, w.as_str());
                }
            }
        }
        Ok(())
    }

    fn slot_ref(&self, p: &Pair<'_, Rule>) -> Result<usize, FamilyError> {
        self.slot_index.get(p.as_str()).copied().ok_or_else(|| {
            let names: Vec<&str> = self.slot_index.keys().map(String::as_str).collect();
            let hint =
                crate::scene::nearest(p.as_str(), names).map_or(String::new(), |n| format!(" (did you mean `{n}`?)"));
            self.err(
                span(p),
                format!("unknown slot `{}`{hint}; declare it with `slot {}: <type>`", p.as_str(), p.as_str()),
            )
        })
    }

    fn template<'a>(&mut self, mut it: impl Iterator<Item = Pair<'a, Rule>>) -> Result<(), FamilyError> {
        let name = it.next().expect("grammar: template name");
        self.declare("template", name.as_str(), span(&name));
        let mut t = Template {
            name: name.as_str().to_string(),
            slots: vec![],
            constraints: vec![],
            ground: vec![],
            texts: vec![],
            program_text: String::new(),
            program: crate::program::text::PipelineAst { stages: vec![], span: (0, 0) },
            program_src: Arc::from(""),
            program_at: (0, self.file.clone()),
            text_at: vec![],
        };
        let mut used = std::collections::BTreeSet::new();
        let mut have_program = false;
        let mut ground_at = None;
        for stmt in it {
            let s = stmt.into_inner().next().expect("grammar: template_stmt");
            let sp = span(&s);
            let rule = s.as_rule();
            let parts: Vec<Pair<'_, Rule>> = s.into_inner().filter(|q| !is_token(q.as_rule())).collect();
            match rule {
                Rule::where_stmt => {
                    for c in parts {
                        let mut ci = c.into_inner();
                        let a = ci.next().expect("grammar");
                        let op = ci.next().expect("grammar");
                        let b2 = ci.next().expect("grammar");
                        let (x, y) = (self.slot_ref(&a)?, self.slot_ref(&b2)?);
                        if self.family.slots[x].ty != self.family.slots[y].ty {
                            return Err(self.err(
                                span(&op),
                                format!("`{}` and `{}` have different types", a.as_str(), b2.as_str()),
                            ));
                        }
                        used.insert(x);
                        used.insert(y);
                        t.constraints.push((x, y, op.as_str() == "=="));
                    }
                }
                Rule::ground_stmt => {
                    ground_at.get_or_insert(sp);
                    for g in parts {
                        let mut tuple = vec![];
                        for s2 in g.into_inner() {
                            let k = self.slot_ref(&s2)?;
                            if self.family.slots[k].ty == SlotType::Relation {
                                return Err(self.err(
                                    span(&s2),
                                    format!("`{}` is a relation; only attribute slots ground objects", s2.as_str()),
                                ));
                            }
                            used.insert(k);
                            tuple.push(k);
                        }
                        t.ground.push(tuple);
                    }
                }
                Rule::text_stmt => {
                    let str_pair = parts.into_iter().next().expect("grammar: string");
                    let body = str_pair.into_inner().next().expect("grammar: body");
                    let off = body.as_span().start();
                    let pieces = self.text_template(body.as_str(), off, &mut used)?;
                    t.texts.push(pieces);
                    t.text_at.push((off, off + body.as_str().len()));
                }
                Rule::program_stmt if have_program => {
                    let line = self.line_of(t.program_at.0);
                    let e = self.err(
                        sp,
                        format!("a second `program` in template `{}` (its program is on line {line})", name.as_str()),
                    );
                    self.problems.push(e);
                }
                Rule::program_stmt => {
                    let pipe = parts.into_iter().next().expect("grammar: pipeline");
                    let (a, b2) = span(&pipe);
                    let text = &self.src[a..b2];
                    let mut pp = ProgramGrammar::parse(ProgramRule::pipeline, text).map_err(|e| {
                        let ((x, y), m) = pest_error_parts(&e, crate::program::text::rule_name);
                        self.err((a + x, a + y), m)
                    })?;
                    t.program = pipeline_from_pair(pp.next().expect("grammar: pipeline"));
                    t.program_src = Arc::from(text);
                    t.program_text = text.split_whitespace().collect::<Vec<_>>().join(" ");
                    t.program_at = (a, self.file.clone());
                    for st in all_stages(&t.program) {
                        if let Some((v, vsp)) = &st.value {
                            let bare = v.trim_start_matches('<').trim_end_matches('>');
                            if let Some(&k) = self.slot_index.get(bare) {
                                used.insert(k);
                            } else if v.starts_with('<') || bare.chars().next().is_some_and(|c| c.is_ascii_uppercase())
                            {
                                return Err(
                                    self.err((a + vsp.0, a + vsp.1), format!("unknown slot `{bare}` in the program"))
                                );
                            }
                        }
                    }
                    have_program = true;
                }
                r => unreachable!("grammar: {r:?} in template at {sp:?}"),
            }
        }
        if !have_program {
            return Err(self.err(span(&name), format!("template `{}` has no `program`", name.as_str())));
        }
        if t.texts.is_empty() {
            return Err(self.err(span(&name), format!("template `{}` has no `text`", name.as_str())));
        }
        t.slots = used.into_iter().collect();
        if t.ground.len() > super::MAX_GROUND {
            return Err(self.err(
                ground_at.unwrap_or(span(&name)),
                format!("{} ground items; Ω grounds at most {} objects", t.ground.len(), super::MAX_GROUND),
            ));
        }
        // Bound the expansion before enumerating anything: every later step
        // (bindings, texts, Ω) is linear in it.
        let bindings =
            t.slots.iter().fold(1u64, |acc, &s| acc.saturating_mul(self.family.slots[s].values.len() as u64));
        let texts = t.texts.iter().fold(0u64, |acc, pieces| acc.saturating_add(self.family.text_count(pieces)));
        let size = bindings.saturating_mul(texts);
        if size > super::MAX_INSTRUCTIONS {
            return Err(self.err(
                span(&name),
                format!(
                    "template `{}` expands to up to {size} instructions ({bindings} slot bindings × {texts} texts); \
                     a family holds at most {}",
                    name.as_str(),
                    super::MAX_INSTRUCTIONS
                ),
            ));
        }
        // Check the program with the first binding, so type errors surface at load time.
        let fam = &self.family;
        if let Some(b0) = fam.bindings(&t).into_iter().next() {
            fam.meaning(&t, &b0)?;
        } else {
            return Err(self
                .err(span(&name), format!("template `{}`: no slot binding satisfies its constraints", name.as_str())));
        }
        self.family.templates.push(t);
        Ok(())
    }

    fn text_template(
        &self,
        body: &str,
        off: usize,
        used: &mut std::collections::BTreeSet<usize>,
    ) -> Result<Vec<Piece>, FamilyError> {
        let mut pairs = FamilyGrammar::parse(Rule::text_template, body).map_err(|e| {
            let ((x, y), m) = pest_error_parts(&e, rule_name);
            self.err((off + x, off + y), format!("in this text template: {m}"))
        })?;
        let top = pairs.next().expect("grammar: text_template");
        let mut out = vec![];
        for p in top.into_inner() {
            if p.as_rule() == Rule::EOI {
                continue;
            }
            out.push(text_piece(p, &mut |q| self.slot_piece(q, off, used))?);
        }
        Ok(out)
    }

    /// A slot reference of a text: its slot index, checked.
    fn slot_piece(
        &self,
        p: Pair<'_, Rule>,
        off: usize,
        used: &mut std::collections::BTreeSet<usize>,
    ) -> Result<Piece, FamilyError> {
        let p_span = p.clone();
        let mut it = p.into_inner();
        let id = it.next().expect("grammar: ident");
        let plural = it.next().is_some();
        let k = self.slot_index.get(id.as_str()).copied().ok_or_else(|| {
            let (a, b) = span(&id);
            self.err((off + a, off + b), format!("unknown slot `{}` in the text", id.as_str()))
        })?;
        if plural {
            let slot = &self.family.slots[k];
            if slot.ty != SlotType::Attr(Attribute::Shape) {
                let (a, b) = span(&p_span);
                let kind = match slot.ty {
                    SlotType::Relation => "relation".to_string(),
                    SlotType::Attr(a) => a.to_string(),
                };
                return Err(self.err(
                    (off + a, off + b),
                    format!("`<{0}>s`: only a shape slot has a plural, and `{0}` is a {kind} slot", id.as_str()),
                ));
            }
        }
        used.insert(k);
        Ok(Piece::Slot(k, plural))
    }
}

impl Builder<'_> {
    /// The fast check at load: for every text of every template, a few
    /// expansions that together use every alternative of every choice, every
    /// relation phrase and every value of every slot must parse, through the
    /// family's lexicon, to the template's program. (`Family::verify` checks
    /// every expansion.)
    fn verify_templates(&mut self) {
        let fam = &self.family;
        let mut problems = vec![];
        for t in &fam.templates {
            let bindings = fam.bindings(t);
            // bindings that together give every slot every one of its values
            let mut seen = std::collections::HashSet::new();
            let mut cover: Vec<&HashMap<usize, SlotValue>> =
                bindings.iter().filter(|b| b.iter().fold(false, |new, (&s, &v)| seen.insert((s, v)) || new)).collect();
            if cover.is_empty() {
                // no slots: the one empty binding
                cover.extend(bindings.first());
            }
            if cover.is_empty() {
                continue;
            }
            for (k, pieces) in t.texts.iter().enumerate() {
                let n = cover.len().max(fam.choices(pieces));
                for i in 0..n {
                    let b = cover[i % cover.len()];
                    let text = super::normalise(&fam.expand_nth(pieces, b, i));
                    let want = match fam.meaning(t, b) {
                        Ok(m) => m.program,
                        Err(e) => {
                            problems.push(e);
                            break;
                        }
                    };
                    let got = crate::lang::parse_with(&text, &fam.lexicon).map(|p| p.simplify(&fam.domain));
                    let message = match got {
                        Ok(p) if p == want => continue,
                        Ok(p) => format!("the text `{text}` means\n  {p}\nbut template `{}` says\n  {want}", t.name),
                        Err(e) => format!("the text `{text}` does not parse: {e}"),
                    };
                    problems.push(FamilyError::at(&self.file, t.text_at[k], message, "this text"));
                    break;
                }
            }
        }
        self.problems.extend(problems);
    }
}

fn all_stages(p: &crate::program::text::PipelineAst) -> Vec<&crate::program::text::StageAst> {
    let mut out = vec![];
    for s in &p.stages {
        out.push(s);
        for i in &s.inputs {
            out.extend(all_stages(i));
        }
    }
    out
}
