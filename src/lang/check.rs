//! The checker: spanned AST → typed [`Program`], resolving every word through
//! the lexicon and collecting *all* problems before reporting.

use super::ast::{Anchor, CountCmp, Goal, Np, PostMod, Question, RelPhrase, Sentence, Span, Target};
use super::{Lexicon, Problem, Sense};
use crate::program::{Node, Op, Program};
use crate::scene::{AttrValue, Relation};

pub(super) struct Checker<'l, 'a> {
    lex: &'l Lexicon,
    nodes: Vec<Node>,
    /// where each node was said (see `Program::span`)
    spans: Vec<Option<Span>>,
    problems: Vec<Problem>,
    intro: Option<&'a Np<'a>>,
    /// resolving the introduction itself: an `it` here refers to nothing
    in_intro: bool,
    /// some `it` resolved the introduction
    intro_used: bool,
    /// the node list outgrew the program's u16 indices
    too_large: bool,
}

type Id = u16;

/// The most nodes a checked program may have (its node indices are `u16`).
const MAX_NODES: usize = u16::MAX as usize;

impl<'l, 'a> Checker<'l, 'a> {
    /// Check `s`; `whole` is the span of the whole sentence (for problems of the whole).
    pub(super) fn check(lex: &'l Lexicon, s: &'a Sentence<'a>, whole: Span) -> Result<Program, Vec<Problem>> {
        let mut c = Checker {
            lex,
            nodes: Vec::with_capacity(32),
            spans: Vec::with_capacity(32),
            problems: Vec::new(),
            intro: None,
            in_intro: false,
            intro_used: false,
            too_large: false,
        };
        match s {
            Sentence::Question { intro, body } => {
                c.intro = intro.as_ref();
                c.question(body);
                if let (Some(np), false) = (intro, c.intro_used) {
                    // no `it` refers to it: still check its words
                    c.in_intro = true;
                    c.np_set(np, None);
                    c.in_intro = false;
                }
            }
            Sentence::Goals(goals) => {
                let mut acc = c.goal(&goals[0]);
                for g in &goals[1..] {
                    let b = c.goal(g);
                    acc = c.push(Op::And, &[acc, b], None);
                    if c.too_large {
                        c.problems.push(Problem::TooLarge { span: g.subject.span });
                        break;
                    }
                }
            }
        }
        if c.too_large && !c.problems.iter().any(|p| matches!(p, Problem::TooLarge { .. })) {
            c.problems.push(Problem::TooLarge { span: whole });
        }
        if !c.problems.is_empty() {
            return Err(c.problems);
        }
        Ok(Program::from_spanned_nodes(c.nodes, c.spans).expect("the checker builds well-typed trees"))
    }

    /// Add a node said at `span` (the words it stands for).
    fn push(&mut self, op: Op, inputs: &[Id], span: Option<Span>) -> Id {
        if self.nodes.len() >= MAX_NODES {
            // keep checking the words, but build nothing more
            self.too_large = true;
            return 0;
        }
        let mut ins = [0u16; 2];
        ins[..inputs.len()].copy_from_slice(inputs);
        self.nodes.push(Node { op, inputs: ins });
        self.spans.push(span);
        (self.nodes.len() - 1) as Id
    }

    fn question(&mut self, q: &Question<'a>) -> Id {
        match q {
            Question::Exist(np) => {
                let s = self.np_set(np, None);
                self.push(Op::Exist, &[s], Some(np.span))
            }
            Question::Count(np, tail) => {
                if let (Some(_), Some(t)) = (&np.post, tail) {
                    self.problems.push(Problem::DoubleRestriction { span: np.span, second: post_span(t) });
                }
                let s = self.np_set(np, tail.as_ref());
                self.push(Op::Count, &[s], Some(np.span))
            }
            Question::Query(a, anchor) => {
                let o = self.anchor(anchor);
                self.push(Op::Query(*a), &[o], Some(anchor.span()))
            }
            Question::CompareAttr(a, x, y) => {
                let ox = self.anchor(x);
                let qx = self.push(Op::Query(*a), &[ox], Some(x.span()));
                let oy = self.anchor(y);
                let qy = self.push(Op::Query(*a), &[oy], Some(y.span()));
                self.push(Op::Equal(*a), &[qx, qy], None)
            }
            Question::CompareCount(cmp, x, y) => {
                let sx = self.np_set(x, None);
                let cx = self.push(Op::Count, &[sx], Some(x.span));
                let sy = self.np_set(y, None);
                let cy = self.push(Op::Count, &[sy], Some(y.span));
                let op = match cmp {
                    CountCmp::Equal => Op::EqualInteger,
                    CountCmp::Greater => Op::GreaterThan,
                    CountCmp::Less => Op::LessThan,
                };
                self.push(op, &[cx, cy], None)
            }
            Question::Relation(g) => self.goal(g),
        }
    }

    /// "the X is R the Y" ≡ "there is a Y; are there any X R it?":
    /// exist(filter_X(relate[R](unique(Y)))). A subject with its own
    /// restriction intersects it with the relation.
    ///
    /// A motion goal, "the X is R where it was", is moved[R](unique(X)):
    /// X must name one object, and it holds of a transition in which that
    /// object moved in direction R.
    fn goal(&mut self, g: &Goal<'a>) -> Id {
        let anchor = match &g.target {
            Target::Anchor(a) => a,
            Target::WhereItWas(span) => {
                let rel = self.relation(&g.relation);
                let s = self.np_set(&g.subject, None);
                let o = self.push(Op::Unique, &[s], Some(g.subject_at));
                return self.push(Op::Moved(rel), &[o], Some(*span));
            }
        };
        let pm = PostMod::Relation(g.relation.clone(), anchor.clone());
        // The goal's relation is the base; the subject's own post-modifier (if any) intersects it.
        let base = match &g.subject.post {
            None => self.post_set(&pm),
            Some(own) => {
                let a = self.post_set(own);
                let b = self.post_set(&pm);
                self.push(Op::Intersect, &[a, b], None)
            }
        };
        let s = self.filters(&g.subject, base);
        self.push(Op::Exist, &[s], Some(g.subject.span))
    }

    fn anchor(&mut self, a: &Anchor<'a>) -> Id {
        match a {
            Anchor::It(span) if self.in_intro => {
                self.problems.push(Problem::ItInIntro { span: *span });
                let s = self.push(Op::Scene, &[], Some(*span));
                self.push(Op::Unique, &[s], Some(*span))
            }
            Anchor::It(span) => match self.intro {
                Some(np) => {
                    let np: &'a Np<'a> = np;
                    // the introduction is resolved afresh for every `it`; an
                    // `it` inside it would refer to itself
                    self.in_intro = true;
                    self.intro_used = true;
                    let s = self.np_set(np, None);
                    self.in_intro = false;
                    // `it` is the object the introduction names: a failing
                    // `unique` points at the introduction's words
                    self.push(Op::Unique, &[s], Some(np.span))
                }
                None => {
                    self.problems.push(Problem::DanglingIt { span: *span });
                    let s = self.push(Op::Scene, &[], Some(*span));
                    self.push(Op::Unique, &[s], Some(*span))
                }
            },
            Anchor::The { span, np } => {
                let s = self.np_set(np, None);
                self.push(Op::Unique, &[s], Some(*span))
            }
        }
    }

    fn relation(&mut self, r: &RelPhrase<'_>) -> Relation {
        match self.lex.relation(r.word.text) {
            Some(rel) => rel,
            None => {
                self.problems.push(Problem::NotARelation {
                    word: r.word.text.to_string(),
                    span: r.word.span,
                    suggestion: self.lex.suggest_relation(r.word.text).map(str::to_string),
                });
                Relation::Left
            }
        }
    }

    fn post_set(&mut self, pm: &PostMod<'a>) -> Id {
        match pm {
            PostMod::Relation(r, a) => {
                let rel = self.relation(r);
                let o = self.anchor(a);
                self.push(Op::Relate(rel), &[o], Some(r.word.span))
            }
            PostMod::Both(r1, a1, r2, a2) => {
                let rel1 = self.relation(r1);
                let o1 = self.anchor(a1);
                let s1 = self.push(Op::Relate(rel1), &[o1], Some(r1.word.span));
                let rel2 = self.relation(r2);
                let o2 = self.anchor(a2);
                let s2 = self.push(Op::Relate(rel2), &[o2], Some(r2.word.span));
                self.push(Op::Intersect, &[s1, s2], None)
            }
            PostMod::Same(attr, a) => {
                let o = self.anchor(a);
                self.push(Op::Same(*attr), &[o], None)
            }
            PostMod::Either(x, y) => {
                let sx = self.np_set(x, None);
                let sy = self.np_set(y, None);
                self.push(Op::Union, &[sx, sy], None)
            }
        }
    }

    /// The set a noun phrase denotes; `extra` is a trailing predicate
    /// ("how many cubes *are left of …*") that restricts it like a post-modifier.
    fn np_set(&mut self, np: &Np<'a>, extra: Option<&PostMod<'a>>) -> Id {
        // "other", "another", "anything else": CLEVR says them with `same_*`
        // and `relate`, which exclude the object compared against already;
        // without such an object there is nothing to be other than
        if let Some(at) = np.other_at {
            let restriction = np.post.as_deref().or(extra);
            if matches!(restriction, None | Some(PostMod::Either(..))) {
                self.problems.push(Problem::OtherWithoutAnchor { span: at });
            }
        }
        let base = match (np.post.as_deref(), extra) {
            (Some(pm), _) | (None, Some(pm)) => self.post_set(pm),
            (None, None) => self.push(Op::Scene, &[], Some(np.span)),
        };
        self.filters(np, base)
    }

    /// Resolve the words and apply their filters, in CLEVR's order
    /// (size, colour, material, shape), to `base`.
    fn filters(&mut self, np: &Np<'_>, base: Id) -> Id {
        let mut values: [Option<(AttrValue, Span)>; 4] = [None; 4];
        let n = np.words.len();
        let mut saw_noun = np.anything;
        for (k, w) in np.words.iter().enumerate() {
            match self.lex.content(w.text) {
                None => self.problems.push(Problem::UnknownWord {
                    word: w.text.to_string(),
                    span: w.span,
                    suggestion: self.lex.suggest_content(w.text).map(str::to_string),
                    relation: self.lex.relation(w.text).is_some(),
                }),
                Some(Sense::Value(v)) => {
                    if saw_noun {
                        self.problems.push(Problem::AfterNoun { word: w.text.to_string(), span: w.span });
                    }
                    self.set_value(&mut values, v, w.span, w.text);
                }
                Some(Sense::Noun(shape)) => {
                    if k + 1 != n {
                        self.problems.push(Problem::NounNotLast { word: w.text.to_string(), span: w.span });
                    }
                    saw_noun = true;
                    if let Some(s) = shape {
                        self.set_value(&mut values, AttrValue::Shape(s), w.span, w.text);
                    }
                }
            }
        }
        if !saw_noun && !np.words.is_empty() {
            let last = &np.words[n - 1];
            if self.lex.content(last.text).is_some() {
                self.problems.push(Problem::MissingNoun { span: (np.words[0].span.0, last.span.1) });
            }
        }
        let mut id = base;
        for (v, span) in values.into_iter().flatten() {
            id = self.push(Op::Filter(v), &[id], Some(span));
        }
        id
    }

    fn set_value(&mut self, values: &mut [Option<(AttrValue, Span)>; 4], v: AttrValue, span: Span, word: &str) {
        let slot = &mut values[v.attribute().index()];
        match slot {
            Some((old, old_span)) if *old != v => self.problems.push(Problem::TwoValues {
                attribute: v.attribute(),
                first: *old_span,
                second: span,
                word: word.to_string(),
            }),
            _ => *slot = Some((v, span)),
        }
    }
}

fn post_span(pm: &PostMod<'_>) -> Span {
    match pm {
        PostMod::Relation(r, _) | PostMod::Both(r, ..) => r.word.span,
        PostMod::Same(_, a) => match a {
            Anchor::It(s) => *s,
            Anchor::The { np, .. } => np.span,
        },
        PostMod::Either(a, _) => a.span,
    }
}
