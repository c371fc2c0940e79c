//! Fuzzing the four text front ends with proptest: arbitrary unicode, and
//! shuffles of their own vocabulary. None may panic; errors must be located
//! inside the input and render without panicking.

use crate::common;

use common::render;
use hal::family::Family;
use hal::lang::{self, Problem};
use hal::program::Program;
use hal::scene::Scene;
use proptest::prelude::*;

/// Lexicon words, capitalised keywords, misspellings and punctuation; the
/// keywords themselves come from the one table, [`lang::KEYWORDS`].
const OTHER_VOCAB: &[&str] = &[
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

/// The instruction vocabulary: the grammar's keywords and [`OTHER_VOCAB`].
static INSTRUCTION_VOCAB: std::sync::LazyLock<Vec<&'static str>> =
    std::sync::LazyLock::new(|| lang::KEYWORDS.iter().chain(OTHER_VOCAB).copied().collect());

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
    prop_oneof![any::<String>(), "\\PC{0,60}", shuffled(&INSTRUCTION_VOCAB[..], &[" ", " ", " ", "", "  "]),].boxed()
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
        | Problem::TooLarge { span }
        | Problem::OtherWithoutAnchor { span } => vec![*span],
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

// ─────────────────────────────── the campaign ───────────────────────────────
//
// A coverage-free fuzzer on stable Rust: for each front end, a generator that
// knows its grammar (every production, recursion through `it`, long chains,
// conjunctions, odd spacing, case, punctuation and Unicode) and byte-level
// mutation of the shipped texts. Every input runs under `catch_unwind`; the
// campaign counts panics (which must be 0), property violations (0), and the
// slowest input. An abort (a stack overflow) would end the process, so a
// campaign that reports at all had none.
//
// The short version runs in the normal test suite (`fuzz_short_*`); the full
// campaign, 1,000,000 inputs per target, is
//
//     cargo test -p hal --no-default-features --release --test fuzz -- --ignored fuzz_campaign --nocapture
//
// (`HAL_FUZZ_CASES=N` changes the count per target, `HAL_FUZZ_SEED` the seed,
// `HAL_FUZZ_ONLY=family` runs the targets whose name contains `family`).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};

/// SplitMix64: small, fast, and seeded, so that a failing input is reproducible.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn chance(&mut self, p: f64) -> bool {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64 <= p
    }
    fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[self.below(xs.len())]
    }
    fn choose<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }
}

const SIZES: &[&str] = &["small", "tiny", "large", "big"];
const COLORS: &[&str] = &["red", "blue", "green", "gray", "grey", "cyan", "purple", "brown", "yellow"];
const MATERIALS: &[&str] = &["rubber", "matte", "metal", "shiny", "metallic"];
const ADJECTIVES: &[&str] = &[
    "red", "blue", "green", "gray", "grey", "cyan", "purple", "brown", "yellow", "small", "tiny", "large", "big",
    "rubber", "matte", "metal", "shiny", "metallic",
];
const NOUNS: &[&str] = &["cube", "block", "sphere", "ball", "cylinder", "thing", "object"];
const PLURALS: &[&str] = &["cubes", "blocks", "spheres", "balls", "cylinders", "things", "objects"];
const HEADS: &[&str] = &["left", "right", "front", "behind"];
const ATTRIBUTES: &[&str] = &["size", "color", "colour", "material", "shape"];
const ODD_WORDS: &[&str] = &["crimsn", "bals", "lefft", "push", "the", "and", "it", "of", "x", "3"];
const UNICODE: &[&str] = &["é", "ß", "İ", "\u{301}", "日本", "🙂", "\u{200b}", "\u{feff}", "Ω", "\u{0}", "ﬁ"];

/// A grammar-aware generator of instructions (`grammar/instruction.pest`).
struct Sentences<'r> {
    rng: &'r mut Rng,
    /// the nesting still allowed (a few inputs nest past `MAX_NESTING`)
    depth: usize,
    /// whether there is an introduction for `it` (without one, `it` is rare)
    intro: bool,
}

impl Sentences<'_> {
    fn np(&mut self, plural: bool) -> String {
        let r = &mut *self.rng;
        let mut w: Vec<String> = vec![];
        if r.chance(0.05) {
            w.push("anything else".into());
        } else {
            if r.chance(0.1) {
                w.push(r.pick(&["a", "an", "any", "another"]).to_string());
            }
            if r.chance(0.1) {
                w.push("other".into());
            }
            // at most one word per attribute, in CLEVR's order; rarely a clash
            for group in [SIZES, COLORS, MATERIALS] {
                if r.chance(0.35) {
                    w.push(r.pick(group).to_string());
                }
            }
            if r.chance(0.03) {
                w.push(r.pick(ADJECTIVES).to_string());
            }
            if r.chance(0.02) {
                w.push(r.pick(ODD_WORDS).to_string());
            }
            w.push(if plural { r.pick(PLURALS) } else { r.pick(NOUNS) }.to_string());
        }
        if self.depth > 0 && self.rng.chance(0.45) {
            w.push(self.post(plural));
        }
        w.join(" ")
    }

    fn relation(&mut self) -> String {
        let h = self.rng.pick(HEADS);
        match self.rng.below(5) {
            0 => format!("to the {h} of"),
            1 => format!("on the {h} side of"),
            2 => format!("in {h} of"),
            3 => h.to_string(),
            _ => format!("{h} of"),
        }
    }

    fn anchor(&mut self) -> String {
        if self.rng.chance(if self.intro { 0.3 } else { 0.02 }) {
            return "it".into();
        }
        self.depth = self.depth.saturating_sub(1);
        let s = format!("the {}", self.np(false));
        self.depth += 1;
        s
    }

    fn same(&mut self) -> String {
        let a = self.rng.pick(ATTRIBUTES);
        format!("the same {a} as {}", self.anchor())
    }

    fn post(&mut self, plural: bool) -> String {
        let be = if plural { "are" } else { "is" };
        let that = if self.rng.chance(0.4) { format!("that {be} ") } else { String::new() };
        match self.rng.below(6) {
            0 => format!("{that}both {} {} and {} {}", self.relation(), self.anchor(), self.relation(), self.anchor()),
            1 => format!("{that}{} {} and {} {}", self.relation(), self.anchor(), self.relation(), self.anchor()),
            2 => {
                let v = self.rng.pick(&["is", "are", "has", "have"]);
                let made = if self.rng.chance(0.3) { "made of " } else { "" };
                format!("that {v} {made}{}", self.same())
            }
            3 => format!("{} {}", self.rng.pick(&["made of", "of"]), self.same()),
            _ => format!("{that}{} {}", self.relation(), self.anchor()),
        }
    }

    /// A long chain of relations: "left of the cube left of the sphere …".
    fn chain(&mut self) -> String {
        let n = if self.rng.chance(0.1) { 20 + self.rng.below(30) } else { 1 + self.rng.below(8) };
        (0..n).map(|_| format!("{} the {}", self.relation(), self.rng.pick(NOUNS))).collect::<Vec<_>>().join(" ")
    }

    fn question(&mut self) -> String {
        let a = self.rng.pick(ATTRIBUTES);
        match self.rng.below(20) {
            0 => format!("Are there any {}", self.np(true)),
            1 => format!("Is there a {}", self.np(false)),
            2 => format!("Are any {} visible", self.np(true)),
            3 => format!("How many {} are there", self.np(true)),
            4 => format!("What number of {} are there {}", self.np(true), self.same()),
            5 => format!("How many {} are either {} or {}", self.np(true), self.np(true), self.np(true)),
            6 => format!("How many {} are {} {}", self.np(true), self.relation(), self.anchor()),
            7 => format!("How many {} have {}", self.np(true), self.same()),
            8 if self.intro => format!("What is its {a}"),
            8 => format!("What is the {a} of {}", self.anchor()),
            9 => format!("What is the {a} of {}", self.anchor()),
            10 => format!("What {a} is {} made of", self.anchor()),
            11 => format!("How big is {}", self.anchor()),
            12 => format!("{} is made of what {a}", self.anchor()),
            13 => format!("Do {} and {} have the same {a}", self.anchor(), self.anchor()),
            14 if self.intro => format!("Is its {a} the same as {}", self.anchor()),
            14 => format!("Is the {a} of {} the same as {}", self.anchor(), self.anchor()),
            15 => format!("Is {} made of the same {a} as {}", self.anchor(), self.anchor()),
            16 => {
                let cmp = self.rng.pick(&["an equal number of", "the same number of", "more", "fewer", "less"]);
                let join = self.rng.pick(&["and", "than"]);
                format!("Are there {cmp} {} {join} {}", self.np(true), self.np(true))
            }
            17 => {
                let cmp =
                    self.rng.pick(&["the same as", "greater than", "more than", "less than", "fewer than", "equal to"]);
                format!("Is the number of {} {cmp} the number of {}", self.np(true), self.np(true))
            }
            18 => format!("Is the {} {} {}", self.np(false), self.relation(), self.anchor()),
            _ => format!("Are there any {} {}", self.rng.pick(PLURALS), self.chain()),
        }
    }

    fn goal(&mut self) -> String {
        let subject = if self.rng.chance(0.2) {
            format!("{} that is {} {}", self.rng.pick(NOUNS), self.relation(), self.anchor())
        } else {
            let mut w: Vec<&str> = (0..self.rng.below(3)).map(|_| self.rng.pick(ADJECTIVES)).collect();
            w.push(self.rng.pick(NOUNS));
            w.join(" ")
        };
        if self.rng.chance(0.5) {
            let v = self.rng.pick(&["push", "move", "put", "place", "get"]);
            format!("{v} the {subject} {} {}", self.relation(), self.anchor())
        } else {
            format!("the {subject} is {} {}", self.relation(), self.anchor())
        }
    }

    fn sentence(&mut self) -> String {
        if self.rng.chance(0.3) {
            let n = if self.rng.chance(0.05) { 10 + self.rng.below(60) } else { 1 + self.rng.below(3) };
            let goals: Vec<String> = (0..n).map(|_| self.goal()).collect();
            let mut s = String::new();
            for (k, g) in goals.iter().enumerate() {
                if k > 0 {
                    s.push_str(self.rng.pick(&[" and ", ", and ", "; ", ", "]));
                }
                s.push_str(g);
            }
            let end = self.rng.pick(&["", ".", "!"]);
            return format!("{s}{end}");
        }
        let mut s = String::new();
        if self.rng.chance(0.5) {
            // an introduction; rarely with `it` inside it
            let np = if self.rng.chance(0.05) {
                format!("{} {} it", self.rng.pick(NOUNS), self.relation())
            } else {
                self.np(false)
            };
            s.push_str(&format!("There is a {np}{} ", self.rng.pick(&[";", ","])));
            self.intro = true;
        }
        s.push_str(&self.question());
        s.push_str(self.rng.pick(&["?", "?", "", " ?"]));
        s
    }
}

/// Odd spacing, case, punctuation, Unicode, and dropped, doubled or swapped words.
fn noise(rng: &mut Rng, s: String) -> String {
    if rng.chance(0.5) {
        return s;
    }
    let mut words: Vec<String> = s.split(' ').map(str::to_string).collect();
    for _ in 0..1 + rng.below(4) {
        let k = rng.below(words.len());
        match rng.below(9) {
            0 => words[k] = words[k].to_uppercase(),
            1 => {
                words[k] = words[k].chars().map(|c| if rng.chance(0.5) { c.to_ascii_uppercase() } else { c }).collect()
            }
            2 => {
                words.remove(k);
                if words.is_empty() {
                    words.push(String::new());
                }
            }
            3 => {
                let w = words[k].clone();
                words.insert(k, w);
            }
            4 => {
                let j = rng.below(words.len());
                words.swap(k, j);
            }
            5 => words[k].push_str(rng.pick(&["?", ".", ";", ",", "!", "'", "-", "?!"])),
            6 => words.insert(k, rng.pick(UNICODE).to_string()),
            7 => words[k].push_str(rng.pick(UNICODE)),
            _ => words[k] = rng.pick(ODD_WORDS).to_string(),
        }
    }
    let sep = rng.pick(&[" ", "  ", "\t", "\n", " \r\n "]);
    words.join(sep)
}

/// Byte-level mutations: flips, inserts, deletes, duplicated and spliced
/// ranges, dictionary tokens, truncation.
fn mutate(rng: &mut Rng, mut b: Vec<u8>, dict: &[&str], corpus: &[String]) -> Vec<u8> {
    for _ in 0..1 + rng.below(8) {
        let n = b.len();
        let at = rng.below(n + 1);
        match rng.below(10) {
            0 if n > 0 => b[at.min(n - 1)] ^= 1 << rng.below(8),
            1 if n > 0 => b[at.min(n - 1)] = rng.next() as u8,
            2 => b.insert(at, rng.pick(&[0u8, 0xff, b'(', b')', b'"', b'\n', b'[', b'{', b'<', b'|', b'#', 0xc3])),
            3 if n > 0 => {
                let len = rng.below(16.min(n - at.min(n - 1)) + 1);
                b.drain(at.min(n - 1)..(at.min(n - 1) + len).min(n));
            }
            4 if n > 0 => {
                let a = rng.below(n);
                let len = rng.below(64.min(n - a) + 1);
                let piece = b[a..a + len].to_vec();
                let times = if rng.chance(0.05) { 200 } else { 3 };
                for _ in 0..1 + rng.below(times) {
                    b.splice(at..at, piece.iter().copied());
                }
            }
            5 => {
                b.splice(at..at, rng.pick(dict).bytes());
            }
            6 if !corpus.is_empty() => {
                let other = rng.choose(corpus).as_bytes();
                let from = rng.below(other.len() + 1);
                b.truncate(at);
                b.extend_from_slice(&other[from..]);
            }
            7 => b.truncate(at),
            8 => {
                b.splice(at..at, rng.pick(UNICODE).bytes());
            }
            _ => {}
        }
    }
    b
}

/// One target's figures.
#[derive(Debug, Default)]
struct Report {
    inputs: u64,
    /// inputs the front end accepted (the rest were refused with an error)
    accepted: u64,
    panics: u64,
    violations: u64,
    max: Duration,
    slowest: String,
    first_failures: Vec<String>,
    wall: Duration,
}

thread_local! {
    static QUIET: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Silence the panic message of inputs under test (they are counted and the
/// first few reported instead); panics elsewhere print as usual.
fn quiet_panics() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(|q| q.get()) {
                default(info)
            }
        }));
    });
}

/// Run `check` on `n` inputs from `input`; `check` returns a property violation as `Err`.
fn campaign(
    name: &str,
    n: u64,
    seed: u64,
    mut input: impl FnMut(&mut Rng) -> String,
    check: impl Fn(&str) -> Result<bool, String>,
) -> Report {
    quiet_panics();
    let mut rng =
        Rng(seed ^ name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3)));
    let mut r = Report::default();
    // warm up (the shipped families load on first use), untimed and uncounted
    let _ = catch_unwind(AssertUnwindSafe(|| check("")));
    let start = Instant::now();
    for _ in 0..n {
        let s = input(&mut rng);
        let t = Instant::now();
        QUIET.with(|q| q.set(true));
        let out = catch_unwind(AssertUnwindSafe(|| check(&s)));
        QUIET.with(|q| q.set(false));
        let took = t.elapsed();
        r.inputs += 1;
        if took > r.max {
            r.max = took;
            r.slowest = s.chars().take(120).collect();
        }
        let failure = match out {
            Ok(Ok(accepted)) => {
                r.accepted += u64::from(accepted);
                None
            }
            Ok(Err(v)) => {
                r.violations += 1;
                Some(format!("violation: {v}"))
            }
            Err(p) => {
                r.panics += 1;
                let msg =
                    p.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| p.downcast_ref::<String>().cloned());
                Some(format!("panic: {}", msg.unwrap_or_default()))
            }
        };
        if let Some(f) = failure {
            if r.first_failures.len() < 5 {
                r.first_failures.push(format!("{f}\n  input: {s:?}"));
            }
        }
    }
    r.wall = start.elapsed();
    println!(
        "| {name} | {} | {:.1} % | {} | {} | {:.1} s | {:.1} µs | {:.2} ms |",
        r.inputs,
        100.0 * r.accepted as f64 / r.inputs.max(1) as f64,
        r.panics,
        r.violations,
        r.wall.as_secs_f64(),
        r.wall.as_secs_f64() * 1e6 / r.inputs.max(1) as f64,
        r.max.as_secs_f64() * 1e3
    );
    r
}

fn assert_clean(r: &Report, max_per_input: Duration) {
    assert!(
        r.panics == 0 && r.violations == 0,
        "{} panics, {} violations; the first:\n{}",
        r.panics,
        r.violations,
        r.first_failures.join("\n")
    );
    assert!(r.max <= max_per_input, "slowest input took {:?} (limit {max_per_input:?}): {:?}", r.max, r.slowest);
}

// ── the targets ──

fn check_instruction(s: &str) -> Result<bool, String> {
    match lang::parse(s) {
        Ok(p) => {
            let again: Program = p.to_string().parse().map_err(|e| format!("{p} does not parse back: {e}"))?;
            if again != p {
                return Err(format!("{p} prints as {again}"));
            }
            if let Ok(text) = lang::render(&p) {
                match lang::parse(&text) {
                    Ok(q) if q == p => {}
                    other => return Err(format!("{p} renders as {text:?}, which parses to {other:?}")),
                }
            }
            Ok(true)
        }
        Err(e) => {
            if e.problems.is_empty() {
                return Err("an error without problems".into());
            }
            for p in &e.problems {
                for sp in spans(p) {
                    if !within(s, sp) {
                        return Err(format!("span {sp:?} of {p:?} outside the text"));
                    }
                }
            }
            let _ = e.to_string();
            let _ = render(&e);
            Ok(false)
        }
    }
}

fn check_program_text(s: &str) -> Result<bool, String> {
    match s.parse::<Program>() {
        Ok(p) => {
            let again: Program = p.to_string().parse().map_err(|e| format!("{p} does not parse back: {e}"))?;
            if again != p {
                return Err(format!("{p} prints as {again}"));
            }
            let g = fuzz_graph();
            if p.eval(&g).ok() != p.eval_compiled(&g) {
                return Err(format!("{p}: the evaluators disagree"));
            }
            Ok(true)
        }
        Err(e) => {
            if !within(s, e.span()) {
                return Err(format!("span {:?} outside the text", e.span()));
            }
            let _ = render(&e);
            Ok(false)
        }
    }
}

fn check_clevr_json(s: &str) -> Result<bool, String> {
    let parsed = Program::from_clevr_json(s);
    let accepted = parsed.is_ok();
    if let Ok(p) = parsed {
        let back = Program::from_clevr_json(&p.to_clevr_json().to_string()).map_err(|e| e.to_string())?;
        if back != p {
            return Err(format!("{p} does not round-trip through JSON"));
        }
        let g = fuzz_graph();
        if p.eval(&g).ok() != p.eval_compiled(&g) {
            return Err(format!("{p}: the evaluators disagree"));
        }
    }
    if let Ok(nodes) = hal::clevr::parse_program_json(s) {
        let scene = Scene::from_json(FUZZ_SCENE).unwrap();
        let _ = hal::clevr::SceneView::new(&scene).answer(&nodes);
    }
    Ok(accepted)
}

fn check_scene(s: &str) -> Result<bool, String> {
    match Scene::from_json(s) {
        Ok(scene) => {
            let back = Scene::from_json(&scene.to_json()).map_err(|e| format!("to_json does not read back: {e}"))?;
            if back != scene {
                return Err("the scene does not round-trip through to_json".into());
            }
            for rule in [hal::scene::RelationRule::default(), hal::scene::RelationRule::clevr()] {
                let g = hal::scene::RelationGraph::new(&scene, &rule);
                let p = lang::parse("There is a red ball; are there any cubes left of it?").unwrap();
                let _ = p.eval(&g);
            }
            Ok(true)
        }
        Err(e) => {
            let _ = render(&e);
            let _ = e.line_col();
            Ok(false)
        }
    }
}

fn check_family(s: &str) -> Result<bool, String> {
    match Family::parse("fuzz.family", s) {
        Ok(f) => {
            // small families are expanded too
            if f.templates.iter().map(|t| f.bindings(t).len()).sum::<usize>() <= 64 {
                let _ = f.instructions();
            }
            Ok(true)
        }
        Err(e) => {
            if e.line < 1 || e.column < 1 || e.line > s.matches('\n').count() + 1 {
                return Err(format!("located at {}:{} outside the file", e.line, e.column));
            }
            let _ = render(&e);
            Ok(false)
        }
    }
}

const FUZZ_SCENE: &str = r#"{"objects":[
 {"color":"red","shape":"sphere","size":"large","material":"rubber","position":[0,0,0.1]},
 {"color":"blue","shape":"cube","size":"small","material":"metal","position":[0.4,0.1,0.1]},
 {"color":"red","shape":"cylinder","size":"small","material":"rubber","position":[-0.3,0.5,0.1]}]}"#;

fn fuzz_graph() -> hal::scene::RelationGraph {
    hal::scene::RelationGraph::new(&Scene::from_json(FUZZ_SCENE).unwrap(), &hal::scene::RelationRule::default())
}

// ── the inputs ──

/// Shipped and example texts: the corpus byte mutation starts from.
fn instruction_corpus() -> Vec<String> {
    let mut c: Vec<String> = Family::shipped("clevr_diverse")
        .unwrap()
        .instructions()
        .unwrap()
        .instructions()
        .iter()
        .step_by(97)
        .map(|i| i.text.clone())
        .collect();
    let mut rng = Rng(7);
    c.extend((0..200).map(|_| Sentences { rng: &mut rng, depth: 3, intro: false }.sentence()));
    c
}

fn instruction_input(corpus: &[String]) -> impl FnMut(&mut Rng) -> String + '_ {
    move |rng| {
        if rng.chance(0.6) {
            let depth = if rng.chance(0.02) { 40 } else { rng.below(4) };
            let s = Sentences { rng: &mut *rng, depth, intro: false }.sentence();
            noise(rng, s)
        } else {
            let base = rng.choose(corpus).clone().into_bytes();
            String::from_utf8_lossy(&mutate(rng, base, &INSTRUCTION_VOCAB, corpus)).into_owned()
        }
    }
}

/// A random well-typed program text (`grammar/program.pest`), of the given type.
fn program_text(rng: &mut Rng, ty: u8, depth: usize) -> String {
    let set = |rng: &mut Rng, d: usize| program_text(rng, 0, d);
    let obj = |rng: &mut Rng, d: usize| format!("{} | unique", program_text(rng, 0, d));
    let d = depth.saturating_sub(1);
    match ty {
        // a set
        0 => match if depth == 0 { 0 } else { rng.below(7) } {
            0 => "scene".into(),
            1 => format!("{} | filter_color[{}]", set(rng, d), rng.pick(&["red", "blue", "green", "cyan"])),
            2 => format!("{} | filter_shape[{}]", set(rng, d), rng.pick(&["cube", "sphere", "cylinder"])),
            3 => format!("{} | relate[{}]", obj(rng, d), rng.pick(HEADS)),
            4 => format!("{} | same_{}", obj(rng, d), rng.pick(&["size", "color", "material", "shape"])),
            5 => format!("{}({}, {})", rng.pick(&["union", "intersect"]), set(rng, d), set(rng, d)),
            _ => format!("{} | filter_size[{}] | filter_material[metal]", set(rng, d), rng.pick(&["small", "large"])),
        },
        // a truth value
        _ => match if depth == 0 { 0 } else { rng.below(6) } {
            0 => format!("{} | exist", set(rng, d)),
            1 => format!(
                "{}({} | count, {} | count)",
                rng.pick(&["equal_integer", "less_than", "greater_than"]),
                set(rng, d),
                set(rng, d)
            ),
            2 => format!("{}({}, {})", rng.pick(&["and", "or"]), program_text(rng, 1, d), program_text(rng, 1, d)),
            3 => format!("{} | not", program_text(rng, 1, d)),
            4 => {
                let a = rng.pick(&["size", "color", "material", "shape"]);
                format!("equal_{a}({} | query_{a}, {} | query_{a})", obj(rng, d), obj(rng, d))
            }
            _ => format!("{} | exist", set(rng, d)),
        },
    }
}

fn program_input(rng: &mut Rng) -> String {
    let depth = if rng.chance(0.02) { 12 } else { rng.below(5) };
    let ty = rng.below(2) as u8;
    let mut s = program_text(rng, ty, depth);
    if rng.chance(0.02) {
        // a long pipeline or deep parentheses
        let k = 1 + rng.below(3000);
        s = if rng.chance(0.5) {
            format!("scene{} | count", " | filter_color[red]".repeat(k))
        } else {
            format!("{}scene{}", "union(scene, ".repeat(k / 50), ")".repeat(k / 50))
        };
    }
    if rng.chance(0.2) {
        s = s.replace(" | ", rng.pick(&["|", " → ", "->", "\n| ", " | # note\n"]));
    }
    if rng.chance(0.4) {
        s = String::from_utf8_lossy(&mutate(rng, s.into_bytes(), PROGRAM_VOCAB, &[])).into_owned();
    }
    s
}

fn clevr_json_input(rng: &mut Rng) -> String {
    if rng.chance(0.15) {
        // a DAG: node k takes inputs anywhere before it (shared inputs)
        let n = 1 + rng.below(80);
        let mut nodes = vec![r#"{"function":"scene","inputs":[],"value_inputs":[]}"#.to_string()];
        for k in 1..n {
            let (a, b) = (rng.below(k), rng.below(k));
            nodes.push(match rng.below(4) {
                0 => format!(r#"{{"function":"union","inputs":[{a},{b}]}}"#),
                1 => format!(r#"{{"function":"intersect","inputs":[{a},{b}]}}"#),
                2 => format!(r#"{{"function":"filter_color","inputs":[{a}],"value_inputs":["red"]}}"#),
                _ => format!(r#"{{"type":"unique","inputs":[{a}]}}"#),
            });
        }
        return format!("[{}]", nodes.join(","));
    }
    let depth = rng.below(6);
    let ty = rng.below(2) as u8;
    let p: Program = program_text(rng, ty, depth).parse().unwrap();
    let mut v = p.to_clevr_json();
    if rng.chance(0.5) {
        // structural mutations of the node list
        let list = v.as_array_mut().unwrap();
        for _ in 0..1 + rng.below(3) {
            let k = rng.below(list.len());
            match rng.below(6) {
                0 => list[k]["inputs"] = serde_json::json!([rng.below(list.len() + 2)]),
                1 => list[k]["inputs"] = serde_json::json!([k, k]),
                2 => {
                    list[k]["function"] =
                        serde_json::json!(rng.pick(&["relate", "exist", "same_size", "nope", "scene"]))
                }
                3 => list[k]["value_inputs"] = serde_json::json!([rng.pick(&["red", "left", "", "x"])]),
                4 => {
                    let n = list[k].clone();
                    list.insert(k, n);
                }
                _ => {
                    list.remove(k);
                    if list.is_empty() {
                        break;
                    }
                }
            }
        }
    }
    let s = if rng.chance(0.3) { serde_json::json!({ "program": v }).to_string() } else { v.to_string() };
    if rng.chance(0.3) {
        String::from_utf8_lossy(&mutate(rng, s.into_bytes(), JSON_VOCAB, &[])).into_owned()
    } else {
        s
    }
}

fn scene_input(rng: &mut Rng) -> String {
    let n = if rng.chance(0.05) { rng.below(80) } else { rng.below(8) };
    let num = |rng: &mut Rng| -> String {
        match rng.below(12) {
            0 => "1e308".into(),
            1 => "-0.0".into(),
            2 => "1e-320".into(),
            _ => format!("{:.3}", (rng.next() % 2000) as f64 / 1000.0 - 1.0),
        }
    };
    let mut objs = vec![];
    for _ in 0..n {
        let key = rng.pick(&["position", "position", "3d_coords"]);
        objs.push(format!(
            r#"{{"color":"{}","shape":"{}","size":"{}","material":"{}","{key}":[{},{},{}]}}"#,
            rng.pick(&["red", "blue", "green", "gray", "cyan", "purple", "brown", "yellow"]),
            rng.pick(&["cube", "sphere", "cylinder"]),
            rng.pick(&["small", "large"]),
            rng.pick(&["rubber", "metal"]),
            num(rng),
            num(rng),
            num(rng)
        ));
    }
    let mut s = format!(r#"{{"objects":[{}]"#, objs.join(","));
    if rng.chance(0.3) {
        let lists: Vec<String> = (0..4)
            .map(|_| {
                let per: Vec<String> = (0..n)
                    .map(|_| format!("[{}]", if n > 0 { rng.below(n + 1).to_string() } else { String::new() }))
                    .collect();
                format!("[{}]", per.join(","))
            })
            .collect();
        s.push_str(&format!(
            r#","relationships":{{"left":{},"right":{},"behind":{},"front":{}}}"#,
            lists[0], lists[1], lists[2], lists[3]
        ));
    }
    if rng.chance(0.3) {
        s.push_str(&format!(
            r#","directions":{{"left":[{},{},0],"behind":[0,{},{}]}}"#,
            num(rng),
            num(rng),
            num(rng),
            num(rng)
        ));
    }
    s.push('}');
    if rng.chance(0.4) {
        s = String::from_utf8_lossy(&mutate(rng, s.into_bytes(), JSON_VOCAB, &[])).into_owned();
    }
    s
}

fn family_corpus() -> Vec<String> {
    let mut c: Vec<String> = hal::family::SHIPPED.iter().map(|(_, t)| t.to_string()).collect();
    c.push(include_str!("../../examples/custom.family").to_string());
    c
}

fn family_input(corpus: &[String]) -> impl FnMut(&mut Rng) -> String + '_ {
    move |rng| {
        let base = rng.choose(corpus).clone();
        if rng.chance(0.5) {
            // line-level: drop, duplicate, swap, or insert vocabulary
            let mut lines: Vec<String> = base.lines().map(str::to_string).collect();
            for _ in 0..1 + rng.below(4) {
                let k = rng.below(lines.len());
                match rng.below(4) {
                    0 => {
                        lines.remove(k);
                    }
                    1 => {
                        let l = lines[k].clone();
                        lines.insert(k, l);
                    }
                    2 => {
                        let j = rng.below(lines.len());
                        lines.swap(k, j);
                    }
                    _ => lines.insert(k, format!("{} {}", rng.pick(FAMILY_VOCAB), rng.pick(FAMILY_VOCAB))),
                }
                if lines.is_empty() {
                    lines.push(String::new());
                }
            }
            lines.join("\n")
        } else {
            String::from_utf8_lossy(&mutate(rng, base.into_bytes(), FAMILY_VOCAB, corpus)).into_owned()
        }
    }
}

fn cases(default: u64) -> u64 {
    std::env::var("HAL_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn seed() -> u64 {
    std::env::var("HAL_FUZZ_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(0)
}

/// Every target, `n` inputs each.
fn all_targets(n: u64, limit: Duration) {
    println!("| target | inputs | accepted | panics | violations | wall | mean per input | slowest input |");
    println!("|---|---|---|---|---|---|---|---|");
    let ic = instruction_corpus();
    let fc = family_corpus();
    // `HAL_FUZZ_ONLY=family` runs the targets whose name contains `family`
    let only = std::env::var("HAL_FUZZ_ONLY").unwrap_or_default();
    let run = |name: &str| name.contains(only.as_str());
    let mut reports = vec![];
    if run("instructions") {
        reports.push(campaign("instructions", n, seed(), instruction_input(&ic), check_instruction));
    }
    if run("program texts") {
        reports.push(campaign("program texts", n, seed(), program_input, check_program_text));
    }
    if run("CLEVR JSON programs") {
        reports.push(campaign("CLEVR JSON programs", n, seed(), clevr_json_input, check_clevr_json));
    }
    if run("scene JSON") {
        reports.push(campaign("scene JSON", n, seed(), scene_input, check_scene));
    }
    if run("family files") {
        reports.push(campaign("family files", n, seed(), family_input(&fc), check_family));
    }
    for r in &reports {
        assert_clean(r, limit);
    }
    if let Ok(status) = std::fs::read_to_string("/proc/self/status") {
        if let Some(l) = status.lines().find(|l| l.starts_with("VmHWM")) {
            println!("peak memory of the process: {}", l.trim_start_matches("VmHWM:").trim());
        }
    }
}

#[test]
fn fuzz_short_all_targets() {
    all_targets(cases(2_000), Duration::from_secs(2));
}

#[test]
#[ignore = "the full campaign: 1,000,000 inputs per target (see the comment above `Rng`)"]
fn fuzz_campaign() {
    all_targets(cases(1_000_000), Duration::from_secs(2));
}
