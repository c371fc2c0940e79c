//! The CLEVR v1.0 question templates (all 90 families) and synonyms, read from
//! the shipped data file `data/clevr/clevr_1.0_templates.txt`.
//!
//! The data file is a transcription of CLEVR's `CLEVR_1.0_templates/*.json` and
//! `synonyms.json` (BSD licence, notice in the file) into a compact line form;
//! its header documents the format. Keeping the templates as data (not code)
//! means a user can read exactly which phrasings are tested, and a new family is
//! a new paragraph of the file.

use std::collections::BTreeMap;
use std::sync::OnceLock;

/// The shipped template file.
pub const TEMPLATE_FILE: &str = include_str!("../../data/clevr/clevr_1.0_templates.txt");

/// The type of a template parameter (CLEVR's `<Z>`, `<C>`, `<M>`, `<S>`, `<R>`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ParamType {
    /// `<Z…>`
    Size,
    /// `<C…>`
    Color,
    /// `<M…>`
    Material,
    /// `<S…>`
    Shape,
    /// `<R…>`
    Relation,
}

impl ParamType {
    fn from_letter(c: char) -> Option<ParamType> {
        Some(match c {
            'Z' => ParamType::Size,
            'C' => ParamType::Color,
            'M' => ParamType::Material,
            'S' => ParamType::Shape,
            'R' => ParamType::Relation,
            _ => return None,
        })
    }
}

/// One node of a program template: a CLEVR function name (possibly one of the
/// template-only composites `filter_unique`, `relate_filter_count`, …), its
/// input node indices, and the names of its parameters (`<Z2>`, `<R>`, …).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TemplateNode {
    /// function name as in CLEVR's templates
    pub function: String,
    /// indices of input template nodes
    pub inputs: Vec<usize>,
    /// parameter names, with angle brackets (`<Z2>`)
    pub params: Vec<String>,
}

/// A template constraint (CLEVR's `constraints`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Constraint {
    /// the parameter must be left out of the question (no filter on it)
    Null(String),
    /// the outputs of these two template nodes must differ
    OutNeq(usize, usize),
    /// the two parameters must not have different values
    Neq(String, String),
}

/// One question family: a program template, its constraints and text variants.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Template {
    /// template file it comes from (`zero_hop.json`)
    pub file: String,
    /// 0-based position in that file (CLEVR's `question_family_index`)
    pub index: usize,
    /// parameter name → type, in order of first use
    pub params: Vec<(String, ParamType)>,
    /// the program template
    pub nodes: Vec<TemplateNode>,
    /// constraints on instantiations
    pub constraints: Vec<Constraint>,
    /// text templates, verbatim
    pub texts: Vec<String>,
}

impl Template {
    /// `zero_hop.json #3`: the family's name as used in reports.
    pub fn name(&self) -> String {
        format!("{} #{}", self.file, self.index)
    }

    /// The type of parameter `name`.
    pub fn param_type(&self, name: &str) -> Option<ParamType> {
        self.params.iter().find(|(n, _)| n == name).map(|p| p.1)
    }
}

/// All families and synonyms of a template file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Templates {
    /// the families, in file order (90 for CLEVR v1.0)
    pub families: Vec<Template>,
    /// canonical value → its surface forms (`metal` → `metallic`, `metal`, `shiny`)
    pub synonyms: BTreeMap<String, Vec<String>>,
}

/// A template file that cannot be read: what is wrong, and on which line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error, miette::Diagnostic)]
#[error("template file, line {line}: {message}")]
#[diagnostic(code(hal::clevr::templates))]
pub struct TemplateError {
    /// 1-based line number
    pub line: usize,
    /// what is wrong
    pub message: String,
}

/// The shipped CLEVR v1.0 templates (parsed once).
pub fn clevr_templates() -> &'static Templates {
    static T: OnceLock<Templates> = OnceLock::new();
    T.get_or_init(|| Templates::parse(TEMPLATE_FILE).expect("the shipped template file parses (tested)"))
}

impl Templates {
    /// Parse a template file in the format its header describes.
    pub fn parse(text: &str) -> Result<Templates, TemplateError> {
        #[derive(PartialEq)]
        enum Section {
            None,
            Synonyms,
            Templates,
        }
        let mut section = Section::None;
        let mut synonyms = BTreeMap::new();
        let mut families: Vec<Template> = Vec::new();
        let mut has_prog = false;
        for (k, raw) in text.lines().enumerate() {
            let line_no = k + 1;
            let err = |m: String| TemplateError { line: line_no, message: m };
            let line = raw.trim_end();
            if line.is_empty() || (line.starts_with('#') && !line.starts_with("##")) {
                continue;
            }
            match line {
                "@synonyms" => {
                    section = Section::Synonyms;
                    continue;
                }
                "@templates" => {
                    section = Section::Templates;
                    continue;
                }
                _ => {}
            }
            match section {
                Section::None => return Err(err(format!("expected `@synonyms` or `@templates`, found `{line}`"))),
                Section::Synonyms => {
                    let (word, forms) =
                        line.split_once('=').ok_or_else(|| err(format!("expected `word = a | b`, found `{line}`")))?;
                    let forms: Vec<String> = forms.split('|').map(|s| s.trim().to_string()).collect();
                    if forms.iter().any(String::is_empty) {
                        return Err(err("an empty synonym".into()));
                    }
                    synonyms.insert(word.trim().to_string(), forms);
                }
                Section::Templates => {
                    if let Some(head) = line.strip_prefix("## ") {
                        if let Some(t) = families.last() {
                            check_complete(t, has_prog, line_no)?;
                        }
                        let (file, idx) = head
                            .split_once(" #")
                            .ok_or_else(|| err(format!("expected `## FILE #N`, found `{line}`")))?;
                        let index = idx.trim().parse().map_err(|_| err(format!("bad family index `{idx}`")))?;
                        families.push(Template {
                            file: file.trim().to_string(),
                            index,
                            params: Vec::new(),
                            nodes: Vec::new(),
                            constraints: Vec::new(),
                            texts: Vec::new(),
                        });
                        has_prog = false;
                        continue;
                    }
                    let t = families.last_mut().ok_or_else(|| err("a line before the first `## FILE #N`".into()))?;
                    if let Some(p) = line.strip_prefix("prog: ") {
                        t.nodes = parse_prog(p).map_err(err)?;
                        for n in &t.nodes {
                            for p in &n.params {
                                let letter = p.chars().nth(1).unwrap_or(' ');
                                let ty = ParamType::from_letter(letter)
                                    .ok_or_else(|| err(format!("parameter `{p}` has no known type letter")))?;
                                if t.params.iter().all(|(n, _)| n != p) {
                                    t.params.push((p.clone(), ty));
                                }
                            }
                        }
                        has_prog = true;
                    } else if let Some(c) = line.strip_prefix("cons: ") {
                        t.constraints = parse_constraints(c).map_err(err)?;
                    } else if let Some(s) = line.strip_prefix("- ") {
                        t.texts.push(s.to_string());
                    } else {
                        return Err(err(format!("expected `prog:`, `cons:` or `- text`, found `{line}`")));
                    }
                }
            }
        }
        if let Some(t) = families.last() {
            check_complete(t, has_prog, text.lines().count())?;
        }
        for t in &families {
            let (params, nodes) = (t.params.len(), t.nodes.len());
            if params > super::question::MAX_PARAMS || nodes > super::question::MAX_TEMPLATE_NODES {
                return Err(TemplateError {
                    line: 0,
                    message: format!(
                        "{}: {params} parameters and {nodes} nodes; at most {} and {} are supported",
                        t.name(),
                        super::question::MAX_PARAMS,
                        super::question::MAX_TEMPLATE_NODES
                    ),
                });
            }
            for c in &t.constraints {
                let known = |p: &String| t.param_type(p).is_some();
                let ok = match c {
                    Constraint::Null(p) => known(p),
                    Constraint::Neq(a, b) => known(a) && known(b),
                    Constraint::OutNeq(i, j) => *i < t.nodes.len() && *j < t.nodes.len(),
                };
                if !ok {
                    return Err(TemplateError {
                        line: 0,
                        message: format!("{}: constraint {c:?} names an unknown parameter or node", t.name()),
                    });
                }
            }
        }
        Ok(Templates { families, synonyms })
    }
}

fn check_complete(t: &Template, has_prog: bool, line: usize) -> Result<(), TemplateError> {
    if !has_prog || t.texts.is_empty() {
        return Err(TemplateError { line, message: format!("family {} needs a `prog:` line and a text", t.name()) });
    }
    Ok(())
}

/// `a; b[P,Q]; c` (linear) or `0 a; 1 b[P](0); …` (numbered).
fn parse_prog(p: &str) -> Result<Vec<TemplateNode>, String> {
    let mut nodes = Vec::new();
    for (i, part) in p.split(';').map(str::trim).enumerate() {
        let (numbered, rest) = match part.split_once(' ') {
            Some((n, rest)) if n.chars().all(|c| c.is_ascii_digit()) => {
                let n: usize = n.parse().map_err(|_| format!("bad node number in `{part}`"))?;
                if n != i {
                    return Err(format!("node `{part}` is numbered {n} but is node {i}"));
                }
                (true, rest.trim())
            }
            _ => (false, part),
        };
        let name_end = rest.find(['[', '(']).unwrap_or(rest.len());
        let function = rest[..name_end].to_string();
        if function.is_empty() || !function.chars().all(|c| c.is_ascii_lowercase() || c == '_') {
            return Err(format!("bad function name in `{part}`"));
        }
        let mut tail = &rest[name_end..];
        let mut params = Vec::new();
        if let Some(t) = tail.strip_prefix('[') {
            let close = t.find(']').ok_or_else(|| format!("unclosed `[` in `{part}`"))?;
            params = t[..close].split(',').map(|s| format!("<{}>", s.trim())).collect();
            tail = &t[close + 1..];
        }
        let inputs = if let Some(t) = tail.strip_prefix('(') {
            let close = t.find(')').ok_or_else(|| format!("unclosed `(` in `{part}`"))?;
            let ins: Result<Vec<usize>, _> = t[..close].split(',').map(|s| s.trim().parse::<usize>()).collect();
            tail = &t[close + 1..];
            ins.map_err(|_| format!("bad inputs in `{part}`"))?
        } else if numbered || i == 0 {
            Vec::new()
        } else {
            vec![i - 1]
        };
        if !tail.trim().is_empty() {
            return Err(format!("unexpected `{tail}` in `{part}`"));
        }
        if inputs.iter().any(|&x| x >= i) {
            return Err(format!("node {i} `{part}` takes a later node as input"));
        }
        nodes.push(TemplateNode { function, inputs, params });
    }
    Ok(nodes)
}

/// `NULL(Z) OUT_NEQ(1,3) NEQ(C,C2)` or `-`.
fn parse_constraints(c: &str) -> Result<Vec<Constraint>, String> {
    let c = c.trim();
    if c == "-" {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for item in c.split_whitespace() {
        let (kind, args) =
            item.strip_suffix(')').and_then(|s| s.split_once('(')).ok_or_else(|| format!("bad constraint `{item}`"))?;
        let args: Vec<&str> = args.split(',').map(str::trim).collect();
        let p = |s: &str| format!("<{s}>");
        out.push(match (kind, args.as_slice()) {
            ("NULL", [a]) => Constraint::Null(p(a)),
            ("NEQ", [a, b]) => Constraint::Neq(p(a), p(b)),
            ("OUT_NEQ", [a, b]) => Constraint::OutNeq(
                a.parse().map_err(|_| format!("bad node `{a}` in `{item}`"))?,
                b.parse().map_err(|_| format!("bad node `{b}` in `{item}`"))?,
            ),
            _ => return Err(format!("unknown constraint `{item}`")),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_file_has_all_90_families() {
        let t = clevr_templates();
        assert_eq!(t.families.len(), 90);
        let mut per_file = BTreeMap::new();
        for f in &t.families {
            *per_file.entry(f.file.as_str()).or_insert(0) += 1;
        }
        let want = [
            ("compare_integer.json", 9),
            ("comparison.json", 16),
            ("one_hop.json", 6),
            ("same_relate.json", 28),
            ("single_and.json", 5),
            ("single_or.json", 8),
            ("three_hop.json", 6),
            ("two_hop.json", 6),
            ("zero_hop.json", 6),
        ];
        assert_eq!(per_file.into_iter().collect::<Vec<_>>(), want);
        let texts: usize = t.families.iter().map(|f| f.texts.len()).sum();
        assert!(texts >= 400, "{texts} text templates");
        assert_eq!(t.synonyms["metal"], ["metallic", "metal", "shiny"]);
    }

    #[test]
    fn numbered_and_linear_programs() {
        let t = clevr_templates();
        let ci = t.families.iter().find(|f| f.name() == "compare_integer.json #3").unwrap();
        assert_eq!(ci.nodes[5].function, "equal_integer");
        assert_eq!(ci.nodes[5].inputs, [2, 4]);
        assert_eq!(ci.param_type("<R>"), Some(ParamType::Relation));
        let one = t.families.iter().find(|f| f.name() == "one_hop.json #2").unwrap();
        assert_eq!(one.nodes[2].inputs, [1]);
        assert_eq!(one.nodes[2].params, ["<R>", "<Z2>", "<C2>", "<M2>", "<S2>"]);
        assert_eq!(one.constraints, [Constraint::Null("<Z2>".into())]);
    }

    #[test]
    fn bad_files_name_the_line() {
        let e = Templates::parse("@templates\n## a.json #0\nprog: scene; filter_unique[Q]\n- x").unwrap_err();
        assert_eq!(e.line, 3);
        assert!(e.message.contains("`<Q>`"), "{e}");
        let e = Templates::parse("@templates\n## a.json #0\nprog: scene\ncons: MAYBE(Z)\n- x").unwrap_err();
        assert!(e.message.contains("unknown constraint"), "{e}");
        let e = Templates::parse("@templates\n## a.json #0\n- x\n## a.json #1\nprog: scene\n- y").unwrap_err();
        assert!(e.message.contains("needs a `prog:`"), "{e}");
    }
}
