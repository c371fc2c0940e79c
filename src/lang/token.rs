//! The tokenizer in front of the pest grammar: the sentence is cut into word
//! and punctuation tokens once, and pest parses the *token text* — one
//! normalised spelling per token, each followed by one space.
//!
//! # Why
//! Parsing the raw text made pest do the lexical work again at every
//! backtracking point: case-insensitive keyword matching, the word-boundary
//! checks, the "is this word a keyword?" look-ahead before every content
//! word, implicit whitespace between every pair of terms. Profiles showed
//! that work (and the state save/restore around it) as most of the parse
//! time. Cutting the words once, lowercasing keywords once, and replacing
//! every non-keyword word by the placeholder `_` leaves pest with one
//! case-sensitive string comparison per token, and
//! `grammar/instruction.pest` still decides — alone — what is a sentence
//! (paper §3–4: a grammar of instructions; docs/design.md §5.1: the grammar is the
//! spec).
//!
//! | text | token text |
//! |---|---|
//! | a keyword (`The`, `COLOUR`) | its lowercase spelling: `the `, `colour ` |
//! | any other word (`red`, `Balls`, `lefft`) | `_ ` |
//! | `?` `.` `!` `;` `,` | themselves, then a space |
//! | blanks (space, tab, CR, LF) | nothing: they only separate tokens |
//! | any other character | `# ` (no rule matches it: a located syntax error) |
//!
//! A word is a letter followed by letters, digits, `-` and `'` (as the
//! grammar's `word` rule said before tokens existed). The keyword table
//! [`KEYWORDS`] must equal the set of literals of the grammar's `k_*` rules;
//! a unit test reads the grammar file and checks it.
//!
//! Pairs of the token text are mapped back to byte spans of the original
//! sentence by [`Tokens::span`], so every AST span and every diagnostic points
//! into what the user wrote.
//!
//! ```
//! let t = hal::lang::tokenize("There is a Red ball; is it LEFT of the cube?");
//! assert_eq!(t.text(), "there is a _ _ ; is it _ of the _ ? ");
//! assert_eq!(t.span(11, 13), (11, 14)); // `Red`, in the original text
//! ```

/// Every keyword of `grammar/instruction.pest` (the literals of its `k_*`
/// rules), sorted, lowercase. A word whose lowercase form is listed here is
/// passed to pest as itself; every other word becomes `_`.
pub const KEYWORDS: &[&str] = &[
    "a", "an", "and", "another", "any", "anything", "are", "as", "big", "both", "color", "colour", "do", "does",
    "either", "else", "equal", "fewer", "get", "greater", "has", "have", "how", "in", "is", "it", "its", "less",
    "made", "many", "material", "more", "move", "number", "of", "on", "or", "other", "place", "push", "put", "same",
    "shape", "side", "size", "than", "that", "the", "there", "to", "visible", "was", "what", "where",
];

/// The longest keyword, in bytes: longer words are never looked up.
const MAX_KEYWORD: usize = 8;

/// One token: where it is in the sentence and in the token text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Token {
    /// byte range in the sentence
    start: usize,
    end: usize,
    /// byte offset of its spelling in the token text
    at: usize,
}

/// A tokenized sentence: the token text pest parses, and the way back to the
/// sentence's byte offsets.
#[derive(Debug, Clone)]
pub struct Tokens<'a> {
    source: &'a str,
    text: String,
    tokens: Vec<Token>,
}

/// Cut `source` into tokens (module docs).
pub fn tokenize(source: &str) -> Tokens<'_> {
    let b = source.as_bytes();
    let mut text = String::with_capacity(source.len() + 8);
    let mut tokens = Vec::with_capacity(source.len() / 4 + 2);
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        let start = i;
        let at = text.len();
        match c {
            b' ' | b'\t' | b'\r' | b'\n' => {
                i += 1;
                continue;
            }
            b'?' | b'.' | b'!' | b';' | b',' => {
                i += 1;
                text.push(c as char);
            }
            c if c.is_ascii_alphabetic() => {
                i += 1;
                while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'-' || b[i] == b'\'') {
                    i += 1;
                }
                match keyword(&b[start..i]) {
                    Some(k) => text.push_str(k),
                    None => text.push('_'),
                }
            }
            _ => {
                // one character (all of its UTF-8 bytes)
                i += source[i..].chars().next().map_or(1, char::len_utf8);
                text.push('#');
            }
        }
        text.push(' ');
        tokens.push(Token { start, end: i, at });
    }
    Tokens { source, text, tokens }
}

/// A word of at most 8 bytes as a big-endian number, zero-padded: numeric
/// order of codes is the lexicographic order of the words, so the sorted
/// [`KEYWORDS`] give sorted codes, and a lookup is a binary search over
/// integers instead of string comparisons (measured: the string search was a
/// fifth of the parse time).
const fn code(word: &[u8]) -> u64 {
    let mut c = 0u64;
    let mut i = 0;
    while i < MAX_KEYWORD {
        let b = if i < word.len() { word[i].to_ascii_lowercase() } else { 0 };
        c = (c << 8) | b as u64;
        i += 1;
    }
    c
}

/// The codes of [`KEYWORDS`], in the same (sorted) order.
const CODES: [u64; KEYWORDS.len()] = {
    let mut c = [0u64; KEYWORDS.len()];
    let mut i = 0;
    while i < KEYWORDS.len() {
        c[i] = code(KEYWORDS[i].as_bytes());
        i += 1;
    }
    c
};

/// The keyword spelled by `word` (any case), if it is one.
fn keyword(word: &[u8]) -> Option<&'static str> {
    if word.len() > MAX_KEYWORD {
        return None;
    }
    CODES.binary_search(&code(word)).ok().map(|i| KEYWORDS[i])
}

impl<'a> Tokens<'a> {
    /// The token text pest parses.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// The sentence.
    pub fn source(&self) -> &'a str {
        self.source
    }

    /// Number of tokens.
    pub fn len(&self) -> usize {
        self.tokens.len()
    }

    /// Whether the sentence has no token.
    pub fn is_empty(&self) -> bool {
        self.tokens.is_empty()
    }

    /// Index of the token whose spelling covers token-text offset `pos`
    /// (the last token when `pos` is at or past the end).
    fn index(&self, pos: usize) -> usize {
        self.tokens.partition_point(|t| t.at <= pos).saturating_sub(1)
    }

    /// The byte span in the sentence of token-text range `start..end`. Pest
    /// pairs always start at a token and end after a token's space; an empty
    /// range maps to an empty span before the token at `start` (or at the end
    /// of the sentence).
    pub fn span(&self, start: usize, end: usize) -> (usize, usize) {
        if start >= end {
            let p = if start >= self.text.len() { self.source.len() } else { self.tokens[self.index(start)].start };
            return (p, p);
        }
        let a = self.tokens[self.index(start)];
        let b = self.tokens[self.index(end - 1)];
        (a.start, b.end)
    }

    /// The sentence text of token-text range `start..end`.
    pub fn str(&self, start: usize, end: usize) -> &'a str {
        let (a, b) = self.span(start, end);
        &self.source[a..b]
    }

    /// Where a syntax error found at token-text offset `pos` should point: the
    /// whole token there, or — at the end of the sentence — the last token
    /// (with `true`: "after this"). An empty sentence gives an empty span.
    pub fn error_span(&self, pos: usize) -> ((usize, usize), bool) {
        if pos < self.text.len() {
            let t = self.tokens[self.index(pos)];
            ((t.start, t.end), false)
        } else {
            match self.tokens.last() {
                Some(t) => ((t.start, t.end), true),
                None => ((0, 0), false),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keywords_are_sorted_and_lowercase() {
        assert!(KEYWORDS.windows(2).all(|w| w[0] < w[1]), "KEYWORDS must be sorted");
        assert!(KEYWORDS.iter().all(|k| k.bytes().all(|b| b.is_ascii_lowercase())));
        assert_eq!(KEYWORDS.iter().map(|k| k.len()).max(), Some(MAX_KEYWORD));
        assert!(CODES.windows(2).all(|w| w[0] < w[1]), "codes keep the order");
    }

    /// The tokenizer's table is exactly the grammar's keyword literals.
    #[test]
    fn keywords_match_the_grammar() {
        let g = include_str!("../../grammar/instruction.pest");
        let mut lits: Vec<&str> = vec![];
        for line in g.lines().filter(|l| l.starts_with("k_")) {
            let mut rest = line;
            while let Some(a) = rest.find('"') {
                let b = rest[a + 1..].find('"').expect("closed literal") + a + 1;
                let lit = &rest[a + 1..b];
                lits.push(lit.strip_suffix(' ').expect("keyword literals end with a space"));
                rest = &rest[b + 1..];
            }
        }
        lits.sort_unstable();
        lits.dedup();
        assert_eq!(lits, KEYWORDS);
    }

    #[test]
    fn token_text_and_spans() {
        let s = "Is\tthere a  RED\nball?";
        let t = tokenize(s);
        assert_eq!(t.text(), "is there a _ _ ? ");
        assert_eq!(t.len(), 6);
        assert_eq!(t.span(0, 3), (0, 2));
        assert_eq!(t.str(11, 15), "RED\nball");
        assert_eq!(t.span(15, 17), (20, 21));
        assert_eq!(t.span(17, 17), (21, 21));
        assert_eq!(t.error_span(17), ((20, 21), true));
        assert_eq!(t.error_span(11), ((12, 15), false));
    }

    #[test]
    fn odd_characters_are_tokens() {
        let t = tokenize("is there a 3 rød-ball's?");
        assert_eq!(t.text(), "is there a # _ # _ ? ");
        assert_eq!(t.str(13, 15), "r");
        assert_eq!(t.str(15, 17), "ø");
        assert_eq!(t.str(17, 19), "d-ball's");
        assert!(tokenize("  ").is_empty());
        assert_eq!(tokenize("").error_span(0), ((0, 0), false));
    }

    proptest::proptest! {
        /// Any text: the spans are increasing, disjoint, on character
        /// boundaries, cover every non-blank character, and each token's
        /// spelling is what the module docs say it is.
        #[test]
        fn tokens_cover_the_text(src in "[a-zA-Z ?;,.!'\\-0-9\t\né#]{0,40}") {
            let t = tokenize(&src);
            let mut covered = 0;
            for (k, tok) in t.tokens.iter().enumerate() {
                proptest::prop_assert!(src[covered..tok.start].chars().all(|c| " \t\r\n".contains(c)));
                proptest::prop_assert!(tok.start < tok.end && src.is_char_boundary(tok.end));
                let next = t.tokens.get(k + 1).map_or(t.text.len(), |n| n.at);
                let spelling = &t.text[tok.at..next - 1];
                let word = &src[tok.start..tok.end];
                let expect = match keyword(word.as_bytes()) {
                    Some(kw) => kw.to_string(),
                    None if word.as_bytes()[0].is_ascii_alphabetic() => "_".to_string(),
                    None if word.len() == 1 && "?;,.!".contains(word) => word.to_string(),
                    None => "#".to_string(),
                };
                proptest::prop_assert_eq!(spelling, expect.as_str(), "token {:?}", word);
                proptest::prop_assert_eq!(t.span(tok.at, next), (tok.start, tok.end));
                covered = tok.end;
            }
            proptest::prop_assert!(src[covered..].chars().all(|c| " \t\r\n".contains(c)));
        }
    }

    #[test]
    fn keyword_lookup() {
        assert_eq!(keyword(b"ThE"), Some("the"));
        assert_eq!(keyword(b"colour"), Some("colour"));
        assert_eq!(keyword(b"theres"), None);
        assert_eq!(keyword(b"anythingg"), None);
    }
}
