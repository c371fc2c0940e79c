//! The spanned syntax tree of an instruction: pest pairs → AST, one
//! `from_pair` per rule. Words are still words here; the checker resolves them.

use super::grammar::Rule;
use super::token::Tokens;
use crate::scene::Attribute;
use pest::iterators::Pair;

/// A byte range of the instruction text.
pub type Span = (usize, usize);

fn span(cx: &Tokens<'_>, p: &Pair<'_, Rule>) -> Span {
    cx.span(p.as_span().start(), p.as_span().end())
}

/// A word and where it is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Word<'a> {
    /// the text as written
    pub text: &'a str,
    /// where
    pub span: Span,
}

impl<'a> Word<'a> {
    fn from_pair(cx: &Tokens<'a>, p: Pair<'_, Rule>) -> Word<'a> {
        let span = span(cx, &p);
        Word { text: &cx.source()[span.0..span.1], span }
    }
}

/// A whole instruction.
#[allow(clippy::large_enum_variant)] // built once per parse, never stored in bulk
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Sentence<'a> {
    /// a question, with its optional introduction ("There is a red ball;")
    Question {
        /// the introduced noun phrase, that `it` refers to
        intro: Option<Np<'a>>,
        /// the question
        body: Question<'a>,
    },
    /// goals that must all hold
    Goals(Vec<Goal<'a>>),
}

/// A relation goal: `subject` stands in `relation` to `target`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Goal<'a> {
    /// what must move
    pub subject: Np<'a>,
    /// where the subject is said, from its `the`
    pub subject_at: Span,
    /// the relation
    pub relation: RelPhrase<'a>,
    /// what it is relative to
    pub target: Target<'a>,
}

/// What a goal's subject is placed relative to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target<'a> {
    /// an object: "… left of the blue ball"
    Anchor(Anchor<'a>),
    /// the subject's own place before the step: "… left of where it was"
    WhereItWas(Span),
}

/// The question forms.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Question<'a> {
    /// is there such an object
    Exist(Np<'a>),
    /// how many; the optional trailing predicate restricts the noun phrase
    Count(Np<'a>, Option<PostMod<'a>>),
    /// what value of an attribute
    Query(Attribute, Anchor<'a>),
    /// whether two objects share an attribute
    CompareAttr(Attribute, Anchor<'a>, Anchor<'a>),
    /// comparing two counts
    CompareCount(CountCmp, Np<'a>, Np<'a>),
    /// whether a relation holds
    Relation(Goal<'a>),
}

/// A count comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CountCmp {
    /// the same number
    Equal,
    /// more
    Greater,
    /// fewer
    Less,
}

/// What a relation or comparison is anchored on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Anchor<'a> {
    /// `it`/`its`: the introduced object
    It(Span),
    /// "the …"
    The {
        /// where, from `the` to the end of the noun phrase
        span: Span,
        /// the noun phrase after `the`
        np: Box<Np<'a>>,
    },
}

impl Anchor<'_> {
    /// Where the anchor is said: `it`, or `the …` with its noun phrase.
    pub fn span(&self) -> Span {
        match self {
            Anchor::It(span) | Anchor::The { span, .. } => *span,
        }
    }
}

/// A noun phrase.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Np<'a> {
    /// where
    pub span: Span,
    /// adjectives and noun, in order
    pub words: Vec<Word<'a>>,
    /// "other"/"another"/"anything else" was said
    pub other: bool,
    /// where it was said
    pub other_at: Option<Span>,
    /// "anything else"
    pub anything: bool,
    /// the restriction after the words
    pub post: Option<Box<PostMod<'a>>>,
}

/// A restriction after a noun phrase's words.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PostMod<'a> {
    /// "left of the cube"
    Relation(RelPhrase<'a>, Anchor<'a>),
    /// "both left of the cube and behind the sphere"
    Both(RelPhrase<'a>, Anchor<'a>, RelPhrase<'a>, Anchor<'a>),
    /// "the same size as the cube"
    Same(Attribute, Anchor<'a>),
    /// "either red cubes or spheres"
    Either(Np<'a>, Np<'a>),
}

/// A relation phrase; `word` is its head word.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RelPhrase<'a> {
    /// the head word ("left", "front")
    pub word: Word<'a>,
}

fn attribute(p: &Pair<'_, Rule>) -> Attribute {
    let inner = p.clone().into_inner().next().expect("grammar: attribute_name");
    match inner.as_rule() {
        Rule::k_size => Attribute::Size,
        Rule::k_color => Attribute::Color,
        Rule::k_material => Attribute::Material,
        Rule::k_shape => Attribute::Shape,
        r => unreachable!("grammar: {r:?} as attribute"),
    }
}

/// Drop keyword tokens, keep structure.
fn structural(p: Pair<'_, Rule>) -> impl Iterator<Item = Pair<'_, Rule>> {
    p.into_inner().filter(|q| !is_keyword(q.as_rule()))
}

/// Whether a rule is a keyword of the grammar. The grammar names every
/// keyword rule `k_<word>` (and `lang::KEYWORDS` is tested against those
/// rules' literals), so the table is read off the grammar's rule names once,
/// not written out a second time.
fn is_keyword(r: Rule) -> bool {
    static KEYWORD: std::sync::OnceLock<Vec<bool>> = std::sync::OnceLock::new();
    let table = KEYWORD.get_or_init(|| {
        // (`all_rules` leaves out `EOI`, so size the table by the largest index)
        let n = Rule::all_rules().iter().map(|&r| r as usize + 1).max().unwrap_or(0);
        let mut t = vec![false; n.max(Rule::EOI as usize + 1)];
        for &rule in Rule::all_rules() {
            t[rule as usize] = format!("{rule:?}").starts_with("k_");
        }
        t
    });
    table.get(r as usize).copied().unwrap_or(false)
}

impl<'a> Sentence<'a> {
    /// From an `instruction` pair.
    pub(crate) fn from_pair(cx: &Tokens<'a>, p: Pair<'_, Rule>) -> Sentence<'a> {
        let sentence = p.into_inner().next().expect("grammar: sentence");
        let first = sentence.into_inner().next().expect("grammar: question or goals");
        match first.as_rule() {
            Rule::question => {
                let mut intro = None;
                let mut body = None;
                for q in first.into_inner() {
                    match q.as_rule() {
                        Rule::intro => intro = Some(Np::from_pair(cx, structural(q).next().expect("grammar: np"))),
                        Rule::separator => {}
                        Rule::question_body => {
                            body = Some(Question::from_pair(cx, q.into_inner().next().expect("grammar")))
                        }
                        r => unreachable!("grammar: {r:?} in question"),
                    }
                }
                Sentence::Question { intro, body: body.expect("grammar: question_body") }
            }
            Rule::goals => Sentence::Goals(
                first
                    .into_inner()
                    .filter(|g| g.as_rule() == Rule::goal)
                    .map(|g| Goal::from_pair(cx, g.into_inner().next().expect("grammar")))
                    .collect(),
            ),
            r => unreachable!("grammar: {r:?} as sentence"),
        }
    }
}

impl<'a> Goal<'a> {
    fn from_pair(cx: &Tokens<'a>, p: Pair<'_, Rule>) -> Goal<'a> {
        let mut it = structural(p).filter(|q| q.as_rule() != Rule::verb);
        let s = it.next().expect("grammar: subject");
        let subject_at = span(cx, &s);
        let subject = Np::from_definite(cx, s);
        let relation = RelPhrase::from_pair(cx, it.next().expect("grammar: relation"));
        let t = it.next().expect("grammar: anchor");
        let target = match t.as_rule() {
            Rule::where_it_was => Target::WhereItWas(span(cx, &t)),
            _ => Target::Anchor(Anchor::from_pair(cx, t)),
        };
        Goal { subject, subject_at, relation, target }
    }
}

impl<'a> Question<'a> {
    fn from_pair(cx: &Tokens<'a>, p: Pair<'_, Rule>) -> Question<'a> {
        let rule = p.as_rule();
        // the common forms first, without collecting the children
        match rule {
            Rule::exist_q => return Question::Exist(Np::from_pair(cx, structural(p).next().expect("grammar: np"))),
            Rule::count_q => {
                let mut it = structural(p);
                let np = Np::from_pair(cx, it.next().expect("grammar: np"));
                let tail = it.next().and_then(|t| {
                    structural(t).next().map(|m| match m.as_rule() {
                        Rule::same_phrase => PostMod::from_same_phrase(cx, m),
                        _ => PostMod::from_pair(cx, m),
                    })
                });
                return Question::Count(np, tail);
            }
            Rule::relation_q => {
                let mut it = structural(p);
                let s = it.next().expect("grammar: subject");
                let subject_at = span(cx, &s);
                let subject = Np::from_definite(cx, s);
                let relation = RelPhrase::from_pair(cx, it.next().expect("grammar: relation"));
                let anchor = Anchor::from_pair(cx, it.next().expect("grammar: anchor"));
                return Question::Relation(Goal { subject, subject_at, relation, target: Target::Anchor(anchor) });
            }
            _ => {}
        }
        let raw: Vec<Pair<'_, Rule>> = p.into_inner().collect();
        let has = |r: Rule| raw.iter().any(|q| q.as_rule() == r);
        let parts: Vec<Pair<'_, Rule>> = raw.iter().filter(|q| !is_keyword(q.as_rule())).cloned().collect();
        match rule {
            Rule::query_q => {
                let attr = parts.iter().find(|q| q.as_rule() == Rule::attribute_name).map(attribute);
                let attr = match attr {
                    Some(a) => a,
                    None if has(Rule::k_big) => Attribute::Size,
                    None => Attribute::Material, // "what is … made of"
                };
                let anchor = match parts.iter().find(|q| q.as_rule() == Rule::anchor) {
                    Some(a) => Anchor::from_pair(cx, a.clone()),
                    None => {
                        let its = raw.iter().find(|q| q.as_rule() == Rule::k_its).expect("grammar: its");
                        Anchor::It(span(cx, its))
                    }
                };
                Question::Query(attr, anchor)
            }
            Rule::compare_attr => {
                let attr = attribute(parts.iter().find(|q| q.as_rule() == Rule::attribute_name).expect("grammar"));
                let mut anchors: Vec<Anchor<'a>> = parts
                    .iter()
                    .filter_map(|q| match q.as_rule() {
                        Rule::anchor | Rule::relation_anchor => Some(Anchor::from_pair(cx, q.clone())),
                        _ => None,
                    })
                    .collect();
                if anchors.len() == 1 {
                    let its = raw.iter().find(|q| q.as_rule() == Rule::k_its).expect("grammar: its");
                    anchors.insert(0, Anchor::It(span(cx, its)));
                }
                let b = anchors.pop().expect("grammar: two anchors");
                let a = anchors.pop().expect("grammar: two anchors");
                Question::CompareAttr(attr, a, b)
            }
            Rule::compare_count => {
                let nps: Vec<Np<'a>> =
                    parts.iter().filter(|q| q.as_rule() == Rule::np).map(|q| Np::from_pair(cx, q.clone())).collect();
                let cmp = if has(Rule::equal_number) {
                    CountCmp::Equal
                } else if let Some(m) = parts.iter().find(|q| q.as_rule() == Rule::more_or_fewer) {
                    // "more" is the one visible keyword of `more_or_fewer`
                    if m.clone().into_inner().next().is_some_and(|k| k.as_rule() == Rule::k_more) {
                        CountCmp::Greater
                    } else {
                        CountCmp::Less
                    }
                } else {
                    let c = parts.iter().find(|q| q.as_rule() == Rule::count_comparator).expect("grammar: comparator");
                    let ks: Vec<Rule> = c.clone().into_inner().map(|k| k.as_rule()).collect();
                    if ks.contains(&Rule::k_same) || ks.contains(&Rule::k_equal) {
                        CountCmp::Equal
                    } else if ks.contains(&Rule::k_greater) || ks.contains(&Rule::k_more) {
                        CountCmp::Greater
                    } else {
                        CountCmp::Less
                    }
                };
                let mut it = nps.into_iter();
                let a = it.next().expect("grammar: np");
                let b = it.next().expect("grammar: np");
                Question::CompareCount(cmp, a, b)
            }
            r => unreachable!("grammar: {r:?} as question body"),
        }
    }
}

impl<'a> Anchor<'a> {
    fn from_pair(cx: &Tokens<'a>, p: Pair<'_, Rule>) -> Anchor<'a> {
        let sp = span(cx, &p);
        let inner = p.into_inner().next().expect("grammar: anchor");
        match inner.as_rule() {
            Rule::k_it => Anchor::It(sp),
            Rule::definite_np | Rule::relation_definite => {
                Anchor::The { span: sp, np: Box::new(Np::from_definite(cx, inner)) }
            }
            r => unreachable!("grammar: {r:?} as anchor"),
        }
    }
}

impl<'a> Np<'a> {
    fn from_definite(cx: &Tokens<'a>, p: Pair<'_, Rule>) -> Np<'a> {
        Np::from_pair(cx, structural(p).next().expect("grammar: np"))
    }

    fn from_pair(cx: &Tokens<'a>, p: Pair<'_, Rule>) -> Np<'a> {
        let mut np =
            Np { span: span(cx, &p), words: vec![], other: false, other_at: None, anything: false, post: None };
        for q in p.into_inner() {
            match q.as_rule() {
                Rule::anything_else => {
                    np.anything = true;
                    np.other = true;
                    np.other_at = Some(span(cx, &q));
                }
                Rule::determiner => {
                    if q.clone().into_inner().next().is_some_and(|k| k.as_rule() == Rule::k_another) {
                        np.other = true;
                        np.other_at = Some(span(cx, &q));
                    }
                }
                Rule::other => {
                    np.other = true;
                    np.other_at = Some(span(cx, &q));
                }
                Rule::np_words => np.words = q.into_inner().map(|w| Word::from_pair(cx, w)).collect(),
                Rule::post_modifier => {
                    np.post = Some(Box::new(PostMod::from_pair(cx, q.into_inner().next().expect("grammar"))))
                }
                Rule::relation_only_mod | Rule::that_same_mod => np.post = Some(Box::new(PostMod::from_pair(cx, q))),
                r => unreachable!("grammar: {r:?} in np"),
            }
        }
        np
    }
}

impl<'a> PostMod<'a> {
    fn from_pair(cx: &Tokens<'a>, p: Pair<'_, Rule>) -> PostMod<'a> {
        let rule = p.as_rule();
        let mut it = structural(p);
        match rule {
            Rule::relation_mod | Rule::relation_only_mod => {
                let r1 = RelPhrase::from_pair(cx, it.next().expect("grammar: relation"));
                let a1 = Anchor::from_pair(cx, it.next().expect("grammar: anchor"));
                match it.next() {
                    None => PostMod::Relation(r1, a1),
                    Some(r2) => PostMod::Both(
                        r1,
                        a1,
                        RelPhrase::from_pair(cx, r2),
                        Anchor::from_pair(cx, it.next().expect("grammar: second anchor")),
                    ),
                }
            }
            Rule::same_mod | Rule::that_same_mod => {
                PostMod::from_same_phrase(cx, it.last().expect("grammar: same_phrase"))
            }
            Rule::either_or => {
                let x = Np::from_pair(cx, it.next().expect("grammar: np"));
                PostMod::Either(x, Np::from_pair(cx, it.next().expect("grammar: np")))
            }
            r => unreachable!("grammar: {r:?} as post-modifier"),
        }
    }

    fn from_same_phrase(cx: &Tokens<'a>, p: Pair<'_, Rule>) -> PostMod<'a> {
        let mut it = structural(p);
        let attr = attribute(&it.next().expect("grammar: attribute_name"));
        PostMod::Same(attr, Anchor::from_pair(cx, it.next().expect("grammar: anchor")))
    }
}

impl<'a> RelPhrase<'a> {
    fn from_pair(cx: &Tokens<'a>, p: Pair<'_, Rule>) -> RelPhrase<'a> {
        let w = p.into_inner().find(|q| q.as_rule() == Rule::relation_word).expect("grammar: relation_word");
        RelPhrase { word: Word::from_pair(cx, w) }
    }
}
