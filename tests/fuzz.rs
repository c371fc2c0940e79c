//! Fuzzing the four text front ends with proptest: arbitrary unicode, and
//! shuffles of their own vocabulary. None may panic; errors must be located
//! inside the input and render without panicking.

mod common;

use common::render;
use hal::family::Family;
use hal::lang::{self, Problem};
use hal::program::Program;
use hal::scene::Scene;
use proptest::prelude::*;

/// Instruction keywords, lexicon words, relation phrases and punctuation.
const INSTRUCTION_VOCAB: &[&str] = &[
    "a",
    "an",
    "the",
    "any",
    "another",
    "other",
    "anything",
    "else",
    "there",
    "is",
    "are",
    "it",
    "its",
    "that",
    "of",
    "to",
    "on",
    "in",
    "side",
    "and",
    "or",
    "either",
    "both",
    "same",
    "as",
    "than",
    "more",
    "fewer",
    "less",
    "greater",
    "number",
    "equal",
    "how",
    "many",
    "what",
    "does",
    "do",
    "have",
    "has",
    "made",
    "size",
    "color",
    "colour",
    "material",
    "shape",
    "big",
    "push",
    "move",
    "put",
    "place",
    "get",
    "There",
    "Is",
    "Are",
    "How",
    "What",
    "The",
    "Push",
    "red",
    "blue",
    "green",
    "gray",
    "grey",
    "cyan",
    "purple",
    "brown",
    "yellow",
    "small",
    "tiny",
    "large",
    "rubber",
    "matte",
    "metal",
    "shiny",
    "metallic",
    "cube",
    "cubes",
    "block",
    "sphere",
    "spheres",
    "ball",
    "balls",
    "cylinder",
    "cylinders",
    "thing",
    "things",
    "object",
    "objects",
    "left",
    "right",
    "behind",
    "front",
    "crimsn",
    "bals",
    "lefft",
    "x",
    "é",
    "?",
    ".",
    "!",
    ";",
    ",",
    "'",
    "-",
    "",
    " ",
    "\t",
    "\n",
    "?!",
    "1",
    "ß",
    "İ",
    "\u{301}",
];

/// Family-file keywords and punctuation.
const FAMILY_VOCAB: &[&str] = &[
    "family",
    "use",
    "assume",
    "lexicon",
    "phrase",
    "slot",
    "template",
    "where",
    "ground",
    "text",
    "program",
    "split",
    "systematic",
    "heldout",
    "in",
    "clevr",
    "clevr_standard",
    "nowhere",
    "color",
    "shape",
    "size",
    "material",
    "relation",
    "noun",
    "plural",
    "thing",
    "red",
    "blue",
    "sphere",
    "ball",
    "large",
    "rubber",
    "left",
    "C",
    "C2",
    "R",
    "S",
    "X",
    "{",
    "}",
    "(",
    ")",
    "[",
    "]",
    "<",
    ">",
    "<C>",
    "<S>s",
    "<R>",
    "|",
    ":",
    ",",
    "!=",
    "==",
    "\"",
    "\"left of\"",
    "\"There is a <C> ball; are there any <C2> balls <R> it?\"",
    "#",
    "# comment\n",
    "\n",
    " ",
    "scene",
    "filter_color[C]",
    "filter_shape[sphere]",
    "unique",
    "relate[R]",
    "exist",
    "count",
    "union",
    "→",
    "->",
    "é",
    "\u{0}",
];

/// Program keywords and punctuation.
const PROGRAM_VOCAB: &[&str] = &[
    "scene",
    "unique",
    "exist",
    "count",
    "union",
    "intersect",
    "and",
    "or",
    "not",
    "equal_integer",
    "less_than",
    "greater_than",
    "filter_color",
    "filter_shape",
    "filter_size",
    "filter_material",
    "relate",
    "same_color",
    "same_shape",
    "query_color",
    "query_size",
    "equal_color",
    "equal_shape",
    "[red]",
    "[left]",
    "[sphere]",
    "[C]",
    "[<C>]",
    "[]",
    "[",
    "]",
    "(",
    ")",
    ",",
    "|",
    "→",
    "->",
    " ",
    "\n",
    "#",
    "é",
    "0",
    "_",
];

/// JSON tokens and scene-file fields.
const JSON_VOCAB: &[&str] = &[
    "{",
    "}",
    "[",
    "]",
    ":",
    ",",
    "\"objects\"",
    "\"color\"",
    "\"shape\"",
    "\"size\"",
    "\"material\"",
    "\"position\"",
    "\"3d_coords\"",
    "\"relationships\"",
    "\"directions\"",
    "\"left\"",
    "\"right\"",
    "\"behind\"",
    "\"front\"",
    "\"red\"",
    "\"reed\"",
    "\"sphere\"",
    "\"large\"",
    "\"rubber\"",
    "0",
    "1",
    "-1",
    "0.5",
    "1e999",
    "-1e999",
    "NaN",
    "Infinity",
    "null",
    "true",
    "\"é\"",
    "\"\\u00e9\"",
    "é",
    " ",
    "\n",
    "99",
    "\"",
];

fn shuffled(vocab: &'static [&'static str], sep: &'static [&'static str]) -> BoxedStrategy<String> {
    prop::collection::vec((prop::sample::select(vocab), prop::sample::select(sep)), 0..40)
        .prop_map(|ws| ws.into_iter().flat_map(|(w, s)| [w, s]).collect())
        .boxed()
}

fn instruction_text() -> BoxedStrategy<String> {
    prop_oneof![any::<String>(), "\\PC{0,60}", shuffled(INSTRUCTION_VOCAB, &[" ", " ", " ", "", "  "]),].boxed()
}

fn spans(p: &Problem) -> Vec<(usize, usize)> {
    match p {
        Problem::Syntax { span, .. }
        | Problem::UnknownWord { span, .. }
        | Problem::NotARelation { span, .. }
        | Problem::AfterNoun { span, .. }
        | Problem::NounNotLast { span, .. }
        | Problem::MissingNoun { span }
        | Problem::DanglingIt { span }
        | Problem::ItInIntro { span }
        | Problem::TooDeep { span }
        | Problem::TooLarge { span } => vec![*span],
        Problem::TwoValues { first, second, .. } => vec![*first, *second],
        Problem::DoubleRestriction { span, second } => vec![*span, *second],
    }
}

fn within(s: &str, (a, b): (usize, usize)) -> bool {
    a <= b && b <= s.len() && s.is_char_boundary(a) && s.is_char_boundary(b)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn instructions_never_panic(s in instruction_text()) {
        match lang::parse(&s) {
            Ok(p) => {
                // what parses has a well-formed program
                let again: Program = p.to_string().parse().unwrap();
                prop_assert_eq!(again, p);
            }
            Err(e) => {
                prop_assert!(!e.problems.is_empty());
                prop_assert!(
                    e.problems.iter().any(|p| spans(p).iter().all(|&sp| within(&s, sp))),
                    "no problem located inside {:?}: {:?}", s, e.problems
                );
                for p in &e.problems {
                    for sp in spans(p) {
                        prop_assert!(within(&s, sp), "span {:?} of {:?} outside {:?}", sp, p, s);
                    }
                }
                let _ = e.to_string();
                let _ = render(&e);
            }
        }
        let _ = lang::parse_ast(&s);
    }

    #[test]
    fn programs_never_panic(s in prop_oneof![
        any::<String>(),
        shuffled(PROGRAM_VOCAB, &[" ", "", " | ", "\n"]),
    ]) {
        match s.parse::<Program>() {
            Ok(p) => {
                let again: Program = p.to_string().parse().unwrap();
                prop_assert_eq!(again, p);
            }
            Err(e) => {
                prop_assert!(within(&s, e.span()), "span {:?} outside {:?}", e.span(), s);
                let _ = render(&e);
            }
        }
        let _ = Program::from_clevr_json(&s);
    }

    #[test]
    fn family_files_never_panic(s in prop_oneof![
        any::<String>(),
        shuffled(FAMILY_VOCAB, &[" ", " ", "\n", ""]),
        // a valid header, then noise: gets past the first token
        shuffled(FAMILY_VOCAB, &[" ", "\n"]).prop_map(|t| format!("family fuzz\nuse clevr\n{t}")),
    ]) {
        if let Err(e) = Family::parse("fuzz.family", &s) {
            prop_assert!(e.line >= 1 && e.column >= 1);
            prop_assert!(e.line <= s.matches('\n').count() + 1, "line {} of {:?}", e.line, s);
            let _ = e.to_string();
            let _ = render(&e);
        }
    }

    #[test]
    fn scene_json_never_panics(s in prop_oneof![
        any::<String>(),
        shuffled(JSON_VOCAB, &["", " ", ","]),
        // a valid prefix, then noise
        shuffled(JSON_VOCAB, &["", ","]).prop_map(|t| format!(
            "{{\"objects\":[{{\"color\":\"red\",\"shape\":\"sphere\",\"size\":\"large\",\"material\":\"rubber\",\"position\":[0,0,{t}"
        )),
    ]) {
        if let Err(e) = Scene::from_json(&s) {
            let _ = e.to_string();
            let _ = render(&e);
            let _ = e.line_col();
        }
    }
}

/// Found by `scene_json_never_panics`: for the unterminated string `"Σ`
/// serde_json reports column 3, i.e. byte offset 2, inside the two-byte `Σ`,
/// and `SceneError::line_col` sliced the text there and panicked.
#[test]
fn scene_line_col_mid_char() {
    let e = Scene::from_json("\"Σ").unwrap_err();
    assert!(e.line_col().is_some());
}

/// Hand-picked edge cases for the scene reader's error locations.
#[test]
fn scene_json_edge_cases_do_not_panic() {
    for s in [
        "",
        "é",
        "{\"objects\":[{\"color\":\"réd\"}]}",
        "{\"objects\":[{\"color\":é}]}",
        "{\"objects\":é}",
        "{\"é\":1}",
        "{\"objects\":[{\"color\":\"red\",\"shape\":\"sphere\",\"size\":\"large\",\"material\":\"rubber\",\"position\":[0,0,é]}]}",
        "{\"objects\":[{\"color\":\"red\",\"shape\":\"sphere\",\"size\":\"large\",\"material\":\"rubber\",\"position\":[0,0,0]}],\"relationships\":{\"lefté\":[]}}",
        "{\"objects\":[],\"relationships\":{\"left\":[[5]]}}",
        "\"",
        "{\"objects\":[{\"color\":\"\"}]}",
    ] {
        if let Err(e) = Scene::from_json(s) {
            let _ = e.line_col();
            let _ = render(&e);
        }
    }
}
