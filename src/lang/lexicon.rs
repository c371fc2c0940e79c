//! The lexicon: which word means which attribute value, noun or relation.
//!
//! The grammar knows only the *shape* of a sentence; every content word is
//! looked up here. Lexicons are written in family files (`lexicon { … }`
//! blocks, see [`crate::family`]); the CLEVR vocabulary ships as
//! `grammar/families/clevr.family` and is the base of every other family.
//!
//! ```
//! use hal::lang::{Lexicon, Sense};
//! use hal::scene::{AttrValue, Shape};
//! let lex = Lexicon::clevr();
//! assert_eq!(lex.content("balls"), Some(Sense::Noun(Some(Shape::Sphere))));
//! assert_eq!(lex.content("MATTE"), Some(Sense::Value(AttrValue::Material(hal::scene::Material::Rubber))));
//! ```

use crate::scene::{AttrValue, Relation, Shape};
use std::collections::HashMap;

/// The lexicon's tables: foldhash's fixed-seed hasher. A lookup per content
/// word is on the parse path, and SipHash (std's default) was a visible part
/// of it; a fixed seed also makes iteration order — and so the tie-breaking
/// of "did you mean" suggestions — the same in every run.
type Map<K, V> = HashMap<K, V, foldhash::fast::FixedState>;

/// What a content word means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Sense {
    /// an adjective: keep objects with this value ("red", "matte", "big")
    Value(AttrValue),
    /// a noun: objects of this shape, or any object ("thing", "object")
    Noun(Option<Shape>),
}

impl std::fmt::Display for Sense {
    /// As a family file's lexicon writes it: `color red`, `shape cube`, `noun thing`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Sense::Value(v) => write!(f, "{} {v}", v.attribute()),
            Sense::Noun(Some(s)) => write!(f, "shape {s}"),
            Sense::Noun(None) => f.write_str("noun thing"),
        }
    }
}

/// Word → meaning tables (all keys lowercase).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Lexicon {
    content: Map<String, Sense>,
    relations: Map<String, Relation>,
    /// preferred surface word of each value/noun, for rendering (first declared)
    nouns_singular: Map<Option<Shape>, Vec<String>>,
    value_words: Map<AttrValue, Vec<String>>,
    relation_words: Map<Relation, Vec<String>>,
}

impl Lexicon {
    /// An empty lexicon.
    pub fn new() -> Lexicon {
        Lexicon::default()
    }

    /// The shipped CLEVR v1.0 vocabulary (`grammar/families/clevr.family`).
    pub fn clevr() -> Lexicon {
        clevr().clone()
    }

    /// The words of a family file's `lexicon { … }` blocks, and nothing else
    /// of the file (no `use`, phrases or templates): the reader the language
    /// needs for its base vocabulary, without the family machinery. Entries
    /// mean what they mean in a family file (`grammar/family.pest`).
    pub fn from_lexicon_blocks(text: &str) -> Result<Lexicon, String> {
        let mut lex = Lexicon::new();
        // tokens of the blocks: words, `:` and `,`, with their line numbers
        let mut tokens: Vec<(usize, &str)> = vec![];
        let mut inside = false;
        for (n, line) in text.lines().enumerate() {
            let line = match line.find('#') {
                Some(k) if !line[..k].contains('"') => &line[..k],
                _ => line,
            };
            let mut rest = line.trim();
            if !inside {
                match rest.strip_prefix("lexicon") {
                    Some(r) if r.trim_start().starts_with('{') => {
                        inside = true;
                        rest = r.trim_start()[1..].trim_start();
                    }
                    _ => continue,
                }
            }
            let body = match rest.find('}') {
                Some(k) => {
                    inside = false;
                    &rest[..k]
                }
                None => rest,
            };
            let mut word_start = None;
            for (i, c) in body.char_indices().chain([(body.len(), ' ')]) {
                let sep = c.is_whitespace() || c == ':' || c == ',';
                match (sep, word_start) {
                    (false, None) => word_start = Some(i),
                    (true, Some(a)) => {
                        tokens.push((n + 1, &body[a..i]));
                        word_start = None;
                    }
                    _ => {}
                }
                if c == ':' || c == ',' {
                    tokens.push((n + 1, &body[i..i + 1]));
                }
            }
        }
        let mut it = tokens.into_iter().peekable();
        while let Some((line, kind)) = it.next() {
            let bad = |what: &str| format!("line {line}: {what} in the lexicon entry `{kind} …`");
            let (_, value) = it.next().ok_or_else(|| bad("no value"))?;
            if it.next().map(|t| t.1) != Some(":") {
                return Err(bad("no `:`"));
            }
            let mut words = vec![];
            loop {
                let (_, w) = it.next().ok_or_else(|| bad("no word"))?;
                words.push(w);
                if it.peek().map(|t| t.1) != Some(",") {
                    break;
                }
                it.next();
            }
            let unknown = |e: crate::scene::UnknownValue| bad(&e.to_string());
            match kind {
                "noun" | "shape" => {
                    let shape = match (kind, value) {
                        ("noun", "thing") => None,
                        (_, v) => Some(v.parse::<Shape>().map_err(unknown)?),
                    };
                    for w in words {
                        lex.add_noun(shape, w, None);
                    }
                }
                "plural" => {
                    let Some(Sense::Noun(shape)) = lex.content(value) else {
                        return Err(bad(&format!("`{value}` is not a noun yet")));
                    };
                    for w in words {
                        lex.add_noun(shape, value, Some(w));
                    }
                }
                "relation" => {
                    let r: Relation = value.parse().map_err(unknown)?;
                    for w in words {
                        lex.add_relation(r, w);
                    }
                }
                k => {
                    let a: crate::scene::Attribute = k.parse().map_err(unknown)?;
                    let v = AttrValue::parse_in(a, value).map_err(unknown)?;
                    for w in words {
                        lex.add_value(v, w);
                    }
                }
            }
        }
        Ok(lex)
    }

    /// Declare `word` as an adjective for `v`.
    pub fn add_value(&mut self, v: AttrValue, word: &str) {
        let w = word.to_ascii_lowercase();
        self.content.insert(w.clone(), Sense::Value(v));
        push_unique(self.value_words.entry(v).or_default(), w);
    }

    /// Declare `word` as a noun for `shape` (`None`: any object); its plural
    /// (`word` + "s", or `plural`) is added too.
    pub fn add_noun(&mut self, shape: Option<Shape>, word: &str, plural: Option<&str>) {
        let w = word.to_ascii_lowercase();
        let p = plural.map_or_else(|| format!("{w}s"), str::to_ascii_lowercase);
        self.content.insert(w.clone(), Sense::Noun(shape));
        self.content.insert(p, Sense::Noun(shape));
        push_unique(self.nouns_singular.entry(shape).or_default(), w);
    }

    /// Declare `word` as the head word of relation `r` ("left", "front").
    pub fn add_relation(&mut self, r: Relation, word: &str) {
        let w = word.to_ascii_lowercase();
        self.relations.insert(w.clone(), r);
        push_unique(self.relation_words.entry(r).or_default(), w);
    }

    /// Add every entry of `other` (later entries win on conflicts).
    pub fn extend(&mut self, other: &Lexicon) {
        for (v, ws) in &other.value_words {
            for w in ws {
                self.add_value(*v, w);
            }
        }
        for (s, ws) in &other.nouns_singular {
            for w in ws {
                self.add_noun(*s, w, None);
            }
        }
        // plurals that were given explicitly
        for (w, s) in &other.content {
            self.content.entry(w.clone()).or_insert(*s);
        }
        for (r, ws) in &other.relation_words {
            for w in ws {
                self.add_relation(*r, w);
            }
        }
    }

    /// The meaning of a content word (case-insensitive).
    pub fn content(&self, word: &str) -> Option<Sense> {
        lookup(&self.content, word)
    }

    /// The relation a head word names (case-insensitive).
    pub fn relation(&self, word: &str) -> Option<Relation> {
        lookup(&self.relations, word)
    }

    /// The known content word nearest to `word`, for "did you mean".
    pub fn suggest_content(&self, word: &str) -> Option<&str> {
        crate::scene::nearest(&word.to_ascii_lowercase(), self.content.keys().map(String::as_str))
    }

    /// The known relation word nearest to `word`.
    pub fn suggest_relation(&self, word: &str) -> Option<&str> {
        crate::scene::nearest(&word.to_ascii_lowercase(), self.relations.keys().map(String::as_str))
    }

    /// Every word for value `v`, preferred first.
    pub fn value_words(&self, v: AttrValue) -> &[String] {
        self.value_words.get(&v).map_or(&[], Vec::as_slice)
    }

    /// Every singular noun for `shape` (`None`: any object), preferred first.
    pub fn noun_words(&self, shape: Option<Shape>) -> &[String] {
        self.nouns_singular.get(&shape).map_or(&[], Vec::as_slice)
    }

    /// Every head word of relation `r`, preferred first.
    pub fn relation_words(&self, r: Relation) -> &[String] {
        self.relation_words.get(&r).map_or(&[], Vec::as_slice)
    }

    /// Every content word (plurals included) and its meaning, in no particular order.
    pub fn content_words(&self) -> impl Iterator<Item = (&str, Sense)> + '_ {
        self.content.iter().map(|(w, s)| (w.as_str(), *s))
    }

    /// Every relation head word and its relation, in no particular order.
    pub fn relation_entries(&self) -> impl Iterator<Item = (&str, Relation)> + '_ {
        self.relations.iter().map(|(w, r)| (w.as_str(), *r))
    }

    /// Number of content and relation words.
    pub fn len(&self) -> usize {
        self.content.len() + self.relations.len()
    }

    /// Whether the lexicon has no words.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The CLEVR vocabulary, read once from the shipped `clevr` family's lexicon.
pub(crate) fn clevr() -> &'static Lexicon {
    static CLEVR: std::sync::OnceLock<Lexicon> = std::sync::OnceLock::new();
    CLEVR.get_or_init(|| {
        Lexicon::from_lexicon_blocks(include_str!("../../grammar/families/clevr.family"))
            .unwrap_or_else(|e| panic!("grammar/families/clevr.family: {e}"))
    })
}

fn push_unique(v: &mut Vec<String>, w: String) {
    if !v.contains(&w) {
        v.push(w);
    }
}

fn lookup<T: Copy>(map: &Map<String, T>, word: &str) -> Option<T> {
    if let Some(v) = map.get(word) {
        return Some(*v);
    }
    if word.bytes().any(|b| b.is_ascii_uppercase()) {
        let mut buf = [0u8; 64];
        if word.len() <= buf.len() {
            let b = &mut buf[..word.len()];
            b.copy_from_slice(word.as_bytes());
            b.make_ascii_lowercase();
            return map.get(std::str::from_utf8(b).ok()?).copied();
        }
        return map.get(&word.to_ascii_lowercase()).copied();
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lexicon_reader_reads_what_the_family_reader_reads() {
        for (name, text) in crate::family::SHIPPED {
            let lex = Lexicon::from_lexicon_blocks(text).unwrap();
            let own = crate::family::Family::parse(name, &format!("family {name}\n{}", lexicon_only(text))).unwrap();
            assert_eq!(lex, own.lexicon, "{name}");
        }
        assert_eq!(clevr(), &crate::family::Family::clevr().lexicon);
        let e = Lexicon::from_lexicon_blocks("lexicon {\n  color red crimson\n}").unwrap_err();
        assert_eq!(e, "line 2: no `:` in the lexicon entry `color …`");
        let custom =
            Lexicon::from_lexicon_blocks("lexicon { color red: crimson }  # one line\nphrase left: \"x\"").unwrap();
        assert_eq!(custom.content("crimson"), Some(Sense::Value(AttrValue::Color(crate::scene::Color::Red))));
    }

    /// The lexicon blocks of a family file, for the family reader.
    fn lexicon_only(text: &str) -> String {
        let mut out = String::new();
        let mut inside = false;
        for line in text.lines() {
            inside |= line.trim_start().starts_with("lexicon");
            if inside {
                out.push_str(line);
                out.push('\n');
            }
            inside &= !line.contains('}');
        }
        out
    }
}
