//! The instruction language: text → spanned AST → typed [`Program`], and back.
//!
//! Parsing runs in three stages (docs/design.md §5.2): the pest grammar
//! (`grammar/instruction.pest`) gives pairs; [`ast`] turns them into a
//! spanned tree of words; the checker resolves every word through a
//! [`Lexicon`] and builds the program, collecting every problem it finds.
//! In front of pest, [`tokenize`] cuts the sentence into tokens once, and pest
//! parses the resulting token text (keywords in lowercase, other words as
//! `_`): the grammar alone still decides what a sentence is, but does no
//! lexical work, which made parsing about 3× faster (see the [`token`] module
//! docs). Spans always point into the original sentence; a syntax error
//! points at a whole token, and at the end of the sentence at its last token
//! ("expected … after this"), never at an invisible zero-width place.
//! [`render`] goes the other way, to a canonical sentence that parses back to
//! the same program.
//!
//! ```
//! use hal::lang;
//! let p = lang::parse("There is a red ball; are there any matte cyan spheres right of it?").unwrap();
//! assert_eq!(p.to_string(),
//!   "scene | filter_color[red] | filter_shape[sphere] | unique | relate[right] \
//!    | filter_color[cyan] | filter_material[rubber] | filter_shape[sphere] | exist");
//! let e = lang::parse("Is there a crimsn ball?").unwrap_err();
//! assert!(e.to_string().contains("unknown word `crimsn`"));
//! ```
//!
//! # Semantics of the sentence forms
//! - "There is a X; … it …": `it` is `unique(X)`; no X or several X: no answer.
//!   An `it` inside the introduction itself refers to nothing and is an error.
//! - Noun phrases nest at most [`MAX_NESTING`] deep; deeper sentences, and
//!   sentences whose program would outgrow 65535 operations, are refused with
//!   a located error, never a stack overflow.
//! - "the X" (an anchor): `unique(X)`.
//! - "The X is R the Y", "Push the X R the Y", "Is the X R the Y?" all mean
//!   `exist(X ∩ relate[R](unique(Y)))`, the same program as the reference's
//!   "There is a Y; are there any X R it?" — so a goal and its question are
//!   one meaning. Goals joined by "and" are `and`ed.
//! - "other", "another", "anything else" mean what CLEVR means by them: not
//!   the object compared against. `same_*` and `relate` exclude that object
//!   already, so they add no operation; a noun phrase that compares with no
//!   object ("Are there any other cubes?", "… other things are either …")
//!   is an error ([`Problem::OtherWithoutAnchor`]).

pub mod ast;
mod check;
mod lexicon;
mod render;
pub mod token;
pub mod words;

pub use lexicon::{Lexicon, Sense};
pub use render::{render, RenderError};
pub use token::{tokenize, Tokens, KEYWORDS};

/// The most noun phrases an instruction may nest inside each other ("the
/// cube left of the sphere behind the …" nests three). The syntax tree and
/// the checker recurse once per level, so deeper sentences are refused with
/// [`Problem::TooDeep`] (CLEVR's deepest questions nest 5). The same bound
/// holds for parenthesised inputs of program texts.
pub const MAX_NESTING: usize = 32;

use crate::program::Program;
use crate::scene::Attribute;
use miette::{LabeledSpan, NamedSource};
use pest::Parser;

pub(crate) mod grammar {
    #[derive(pest_derive::Parser)]
    #[grammar = "../grammar/instruction.pest"]
    pub struct InstructionGrammar;
}
use grammar::{InstructionGrammar, Rule};

/// One problem with an instruction.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Problem {
    /// the text does not fit the grammar
    Syntax {
        /// what was expected
        expected: String,
        /// where
        span: (usize, usize),
    },
    /// a content word the lexicon does not know
    UnknownWord {
        /// the word
        word: String,
        /// where
        span: (usize, usize),
        /// the nearest known word
        suggestion: Option<String>,
        /// the word is a relation word, misplaced
        relation: bool,
    },
    /// a relation head word the lexicon does not know
    NotARelation {
        /// the word
        word: String,
        /// where
        span: (usize, usize),
        /// the nearest known relation word
        suggestion: Option<String>,
    },
    /// an adjective after the noun
    AfterNoun {
        /// the adjective
        word: String,
        /// where
        span: (usize, usize),
    },
    /// a noun that is not the last word of its phrase
    NounNotLast {
        /// the noun
        word: String,
        /// where
        span: (usize, usize),
    },
    /// adjectives without a noun
    MissingNoun {
        /// the phrase
        span: (usize, usize),
    },
    /// two different values of one attribute ("red blue ball")
    TwoValues {
        /// the attribute
        attribute: Attribute,
        /// the first value's span
        first: (usize, usize),
        /// the second value's span
        second: (usize, usize),
        /// the second word
        word: String,
    },
    /// `it`/`its` without "There is a …;" before it
    DanglingIt {
        /// where
        span: (usize, usize),
    },
    /// `it` inside the introduction that `it` refers to ("There is a ball left of it; …")
    ItInIntro {
        /// where
        span: (usize, usize),
    },
    /// noun phrases nested deeper than [`MAX_NESTING`]
    TooDeep {
        /// the first noun phrase past the limit
        span: (usize, usize),
    },
    /// "other", "another" or "anything else" in a noun phrase that is not
    /// compared with an object (by a relation or `the same … as`)
    OtherWithoutAnchor {
        /// the word(s)
        span: (usize, usize),
    },
    /// more operations than a program holds (65535)
    TooLarge {
        /// where the program outgrew the limit
        span: (usize, usize),
    },
    /// a noun phrase restricted twice ("how many cubes left of X are left of Y")
    DoubleRestriction {
        /// the noun phrase
        span: (usize, usize),
        /// the second restriction
        second: (usize, usize),
    },
}

impl Problem {
    fn message(&self) -> String {
        match self {
            Problem::Syntax { expected, .. } => {
                format!("this is not an instruction I can read: {expected}")
            }
            Problem::UnknownWord { word, relation: true, .. } => {
                format!("`{word}` is a relation, but here a noun phrase ends; write e.g. `{word} of the …`")
            }
            Problem::UnknownWord { word, suggestion: Some(s), .. } => {
                format!("unknown word `{word}` (did you mean `{s}`?)")
            }
            Problem::UnknownWord { word, .. } => format!("unknown word `{word}`"),
            Problem::NotARelation { word, suggestion: Some(s), .. } => {
                format!("`{word}` is not a relation (did you mean `{s}`?)")
            }
            Problem::NotARelation { word, .. } => format!("`{word}` is not a relation"),
            Problem::AfterNoun { word, .. } => {
                format!("`{word}` comes after the noun; adjectives go before it")
            }
            Problem::NounNotLast { word, .. } => {
                format!("`{word}` is a noun, so it must end its noun phrase")
            }
            Problem::MissingNoun { .. } => "this noun phrase has no noun (add `thing`, `sphere`, `cube`, …)".into(),
            Problem::TwoValues { attribute, word, .. } => {
                format!("two {attribute}s for one object: `{word}` is the second")
            }
            Problem::DanglingIt { .. } => "`it` refers to nothing: begin with \"There is a …;\"".into(),
            Problem::DoubleRestriction { .. } => "this noun phrase is restricted twice".into(),
            Problem::ItInIntro { .. } => {
                "`it` inside \"There is a …;\" refers to the introduction itself: name the object instead (`the …`)"
                    .into()
            }
            Problem::TooDeep { .. } => {
                format!("nesting deeper than {MAX_NESTING}: at most {MAX_NESTING} noun phrases inside each other")
            }
            Problem::TooLarge { .. } => {
                format!("this instruction means a program of more than {} operations", u16::MAX)
            }
            Problem::OtherWithoutAnchor { .. } => "other than what? this noun phrase is compared with no object: \
                 say e.g. `… left of the cube` or `… of the same size as the cube`"
                .into(),
        }
    }

    fn labels(&self) -> Vec<LabeledSpan> {
        let l = |s: &(usize, usize), t: &str| LabeledSpan::new(Some(t.to_string()), s.0, s.1 - s.0);
        match self {
            Problem::Syntax { span, expected } => vec![l(span, expected)],
            Problem::UnknownWord { span, .. } => vec![l(span, "not in the lexicon")],
            Problem::NotARelation { span, .. } => vec![l(span, "expected a relation")],
            Problem::AfterNoun { span, .. } => vec![l(span, "after the noun")],
            Problem::NounNotLast { span, .. } => vec![l(span, "noun")],
            Problem::MissingNoun { span } => vec![l(span, "no noun")],
            Problem::TwoValues { first, second, .. } => {
                vec![l(first, "first"), l(second, "second")]
            }
            Problem::DanglingIt { span } => vec![l(span, "refers to nothing")],
            Problem::DoubleRestriction { span, second } => {
                vec![l(span, "restricted"), l(second, "again")]
            }
            Problem::ItInIntro { span } => vec![l(span, "inside its own introduction")],
            Problem::TooDeep { span } => vec![l(span, "too deep")],
            Problem::TooLarge { span } => vec![l(span, "too large")],
            Problem::OtherWithoutAnchor { span } => vec![l(span, "other than what?")],
        }
    }
}

/// An instruction that cannot be read: every problem, located.
#[derive(Debug, thiserror::Error)]
#[error("{}", self.summary())]
pub struct InstructionError {
    /// the problems, in text order
    pub problems: Vec<Problem>,
    src: NamedSource<String>,
}

impl InstructionError {
    fn summary(&self) -> String {
        let mut s = self.problems[0].message();
        if self.problems.len() > 1 {
            s.push_str(&format!(
                " (and {} more problem{})",
                self.problems.len() - 1,
                if self.problems.len() > 2 { "s" } else { "" }
            ));
        }
        s
    }
}

impl miette::Diagnostic for InstructionError {
    fn code<'a>(&'a self) -> Option<Box<dyn std::fmt::Display + 'a>> {
        Some(Box::new("hal::instruction"))
    }
    fn source_code(&self) -> Option<&dyn miette::SourceCode> {
        Some(&self.src)
    }
    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        Some(Box::new(self.problems[0].labels().into_iter()))
    }
    fn related<'a>(&'a self) -> Option<Box<dyn Iterator<Item = &'a dyn miette::Diagnostic> + 'a>> {
        None
    }
    fn help<'a>(&'a self) -> Option<Box<dyn std::fmt::Display + 'a>> {
        if self.problems.len() < 2 {
            return None;
        }
        let rest: Vec<String> = self.problems[1..].iter().map(|p| p.message()).collect();
        Some(Box::new(format!("also: {}", rest.join("; "))))
    }
}

/// Plain phrases for grammar rules in syntax errors.
fn rule_phrase(r: &Rule) -> &'static str {
    match r {
        Rule::sentence | Rule::question | Rule::question_body | Rule::goals | Rule::goal => "a question or a goal",
        Rule::question_mark => "`?`",
        Rule::full_stop => "`.`",
        Rule::separator => "`;` or `,`",
        Rule::np | Rule::np_words | Rule::content_word => "a noun phrase",
        Rule::definite_np | Rule::k_the => "`the …`",
        Rule::anchor | Rule::k_it => "`it` or `the …`",
        Rule::where_it_was => "`where it was`",
        Rule::relation_phrase | Rule::relation_word => "a relation (`left of`, `behind`, …)",
        Rule::post_modifier | Rule::relation_mod | Rule::same_mod => "a relation or `the same … as`",
        Rule::attribute_name => "an attribute (size, color, material, shape)",
        Rule::count_tail => "`are there` or a predicate",
        Rule::either_or => "`either … or …`",
        Rule::EOI => "the end of the instruction",
        Rule::k_and => "`and`",
        Rule::k_or => "`or`",
        Rule::k_of => "`of`",
        Rule::k_as => "`as`",
        Rule::k_than => "`than`",
        Rule::k_same => "`same`",
        Rule::k_is | Rule::k_are => "`is` or `are`",
        Rule::k_there => "`there`",
        Rule::k_made => "`made`",
        Rule::k_what => "`what`",
        Rule::k_number => "`number`",
        Rule::k_have | Rule::k_has => "`have`",
        Rule::verb => "a verb (push, move, put)",
        _ => "more words",
    }
}

/// Parse an instruction with the CLEVR lexicon (read once, by
/// [`Lexicon::from_lexicon_blocks`], from `grammar/families/clevr.family`:
/// the language does not depend on the family module).
pub fn parse(text: &str) -> Result<Program, InstructionError> {
    parse_with(text, clevr_lexicon())
}

fn clevr_lexicon() -> &'static Lexicon {
    lexicon::clevr()
}

/// Parse an instruction, resolving words through `lexicon`.
pub fn parse_with(text: &str, lexicon: &Lexicon) -> Result<Program, InstructionError> {
    let tokens = tokenize(text);
    let sentence = syntax(&tokens)?;
    let whole = tokens.span(0, tokens.text().len());
    check::Checker::check(lexicon, &sentence, whole).map_err(|mut ps| {
        ps.sort_by_key(|p| p.labels()[0].offset());
        // the introduction is resolved once per `it`: report its problems once
        let mut seen: Vec<Problem> = Vec::with_capacity(ps.len());
        ps.retain(|p| {
            let new = !seen.contains(p);
            if new {
                seen.push(p.clone());
            }
            new
        });
        InstructionError { problems: ps, src: NamedSource::new("instruction", text.to_string()) }
    })
}

/// Parse to the spanned syntax tree only (no lexicon).
pub fn parse_ast(text: &str) -> Result<ast::Sentence<'_>, InstructionError> {
    syntax(&tokenize(text))
}

/// Run the grammar over the token text and build the spanned AST, whose spans
/// point into the sentence (not the token text).
fn syntax<'a>(tokens: &Tokens<'a>) -> Result<ast::Sentence<'a>, InstructionError> {
    let too_deep = |span| InstructionError {
        problems: vec![Problem::TooDeep { span }],
        src: NamedSource::new("instruction", tokens.source().to_string()),
    };
    let mut pairs = InstructionGrammar::parse(Rule::instruction, tokens.text()).map_err(|e| {
        let (at, expected) = crate::program::text::pest_error_parts(&e, rule_phrase);
        if crate::program::text::is_limit_error(&e) {
            // the parser guards its own stack: a sentence nested far too deep
            return too_deep(tokens.error_span(at.0).0);
        }
        // point at the whole offending token; at the end, at the last word ("after this")
        let (span, at_end) = tokens.error_span(at.0);
        let expected = if at_end { format!("{expected} after this") } else { expected };
        InstructionError {
            problems: vec![Problem::Syntax { expected, span }],
            src: NamedSource::new("instruction", tokens.source().to_string()),
        }
    })?;
    // The syntax tree is built by recursion, one level per noun phrase:
    // measure the nesting first, on the flat token list of the parse.
    let mut depth = 0;
    for t in pairs.clone().tokens() {
        match t {
            pest::Token::Start { rule: Rule::np | Rule::subject_np | Rule::relation_np, pos } => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Err(too_deep(tokens.error_span(pos.pos()).0));
                }
            }
            pest::Token::End { rule: Rule::np | Rule::subject_np | Rule::relation_np, .. } => depth -= 1,
            _ => {}
        }
    }
    Ok(ast::Sentence::from_pair(tokens, pairs.next().expect("grammar: instruction")))
}
