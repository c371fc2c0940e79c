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
struct FamilyGrammar;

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
}

impl FamilyError {
    fn at(file: &FileSource, span: (usize, usize), message: String, label: &str) -> FamilyError {
        let before = &file.text[..span.0.min(file.text.len())];
        let line = before.matches('\n').count() + 1;
        let column = before.chars().count() - before.rfind('\n').map_or(0, |p| before[..=p].chars().count()) + 1;
        FamilyError {
            message,
            file: file.name.clone(),
            line,
            column,
            src: NamedSource::new(file.name.clone(), file.text.clone()),
            span: (span.0, span.1.saturating_sub(span.0)).into(),
            label: label.into(),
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

    pub(crate) fn program(at: &(usize, Arc<FileSource>), e: ProgramParseError) -> FamilyError {
        let (a, b) = e.span();
        FamilyError::at(&at.1, (at.0 + a, at.0 + b), e.message, "in this program")
    }
}

fn rule_name(r: &Rule) -> &'static str {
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

/// Keywords and punctuation: pairs that carry no content.
fn is_token(r: Rule) -> bool {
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

fn span(p: &Pair<'_, Rule>) -> (usize, usize) {
    (p.as_span().start(), p.as_span().end())
}

struct Builder<'s> {
    bases: &'s dyn Fn(&str) -> Option<Family>,
    file: Arc<FileSource>,
    src: &'s str,
    family: Family,
    slot_index: HashMap<String, usize>,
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
            slots: vec![],
            templates: vec![],
            heldout: "red".into(),
        },
        slot_index: HashMap::new(),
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
            Rule::item => b.item(p.into_inner().next().expect("grammar: item"))?,
            Rule::EOI => {}
            r => unreachable!("grammar: {r:?} at top level"),
        }
    }
    Ok(b.family)
}

fn string_body(p: Pair<'_, Rule>) -> String {
    p.into_inner().next().map_or(String::new(), |b| b.as_str().to_string())
}

impl Builder<'_> {
    fn err(&self, sp: (usize, usize), message: String) -> FamilyError {
        FamilyError::at(&self.file, sp, message, "here")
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
                self.family.lexicon.extend(&base.lexicon);
                for (r, ph) in &base.phrases {
                    self.family.phrases.entry(*r).or_insert_with(|| ph.clone());
                }
                for v in &base.domain.fixed {
                    if !self.family.domain.fixed.contains(v) {
                        self.family.domain.fixed.push(*v);
                    }
                }
            }
            Rule::assume_decl => {
                for tv in it {
                    let v = self.typed_value(tv)?;
                    match v {
                        SlotValue::Attr(a) => self.family.domain.fixed.push(a),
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
        let mut it = p.into_inner().filter(|q| !is_token(q.as_rule()));
        let kind = it.next().expect("grammar: kind");
        let value = it.next().expect("grammar: value");
        let words: Vec<&str> = it.map(|w| w.as_str()).collect();
        let bad = |this: &Self, e: String| this.err(span(&value), e);
        match kind.as_str() {
            "noun" => {
                let shape = match value.as_str() {
                    "thing" => None,
                    s => Some(
                        s.parse::<Shape>().map_err(|e| bad(self, format!("{e}; a noun names a shape or `thing`")))?,
                    ),
                };
                for w in words {
                    self.family.lexicon.add_noun(shape, w, None);
                }
            }
            "shape" => {
                let s: Shape =
                    value.as_str().parse().map_err(|e: crate::scene::UnknownValue| bad(self, e.to_string()))?;
                for w in words {
                    self.family.lexicon.add_noun(Some(s), w, None);
                }
            }
            "plural" => {
                let shape = match self.family.lexicon.content(value.as_str()) {
                    Some(crate::lang::Sense::Noun(shape)) => shape,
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
                for w in words {
                    self.family.lexicon.add_noun(shape, value.as_str(), Some(w));
                }
            }
            "relation" => {
                let r: Relation =
                    value.as_str().parse().map_err(|e: crate::scene::UnknownValue| bad(self, e.to_string()))?;
                for w in words {
                    self.family.lexicon.add_relation(r, w);
                }
            }
            k => {
                let a: Attribute = k.parse().map_err(|_| {
                    self.err(span(&kind), format!("unknown lexicon kind `{k}` (expected size, color, material, shape, noun, plural or relation)"))
                })?;
                let v = AttrValue::parse_in(a, value.as_str()).map_err(|e| bad(self, e.to_string()))?;
                for w in words {
                    self.family.lexicon.add_value(v, w);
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
            out.push(self.piece(p, off, used)?);
        }
        Ok(out)
    }

    fn piece(
        &self,
        p: Pair<'_, Rule>,
        off: usize,
        used: &mut std::collections::BTreeSet<usize>,
    ) -> Result<Piece, FamilyError> {
        Ok(match p.as_rule() {
            Rule::literal | Rule::literal_in_choice => Piece::Text(p.as_str().to_string()),
            Rule::slot_ref => {
                let mut it = p.into_inner();
                let id = it.next().expect("grammar: ident");
                let plural = it.next().is_some();
                let k = self.slot_index.get(id.as_str()).copied().ok_or_else(|| {
                    let (a, b) = span(&id);
                    self.err((off + a, off + b), format!("unknown slot `{}` in the text", id.as_str()))
                })?;
                used.insert(k);
                Piece::Slot(k, plural)
            }
            Rule::choice | Rule::optional => {
                let opt = p.as_rule() == Rule::optional;
                let mut alts = vec![];
                for a in p.into_inner() {
                    let mut seq = vec![];
                    for q in a.into_inner() {
                        seq.push(self.piece(q, off, used)?);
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
