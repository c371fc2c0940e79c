//! The pipeline text form of programs: printing and parsing (with template
//! slots, for family files).

use super::{Node, Op, Program, ProgramError, Span};
use miette::{NamedSource, SourceSpan};
use pest::iterators::Pair;
use pest::Parser;
use std::fmt;

#[derive(pest_derive::Parser)]
#[grammar = "../grammar/program.pest"]
pub(crate) struct ProgramGrammar;

pub(crate) use Rule as ProgramRule;

/// A program text that does not parse or does not type-check.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
#[error("invalid program: {message}")]
#[diagnostic(code(hal::program))]
pub struct ProgramParseError {
    /// What is wrong.
    pub message: String,
    #[source_code]
    src: NamedSource<String>,
    #[label("{label}")]
    span: SourceSpan,
    label: String,
}

impl ProgramParseError {
    pub(crate) fn new(src: &str, span: (usize, usize), message: String, label: &str) -> Self {
        ProgramParseError {
            message,
            src: NamedSource::new("program", src.to_string()),
            span: (span.0, span.1 - span.0).into(),
            label: label.into(),
        }
    }
    /// Byte span of the error in the text.
    pub fn span(&self) -> (usize, usize) {
        (self.span.offset(), self.span.offset() + self.span.len())
    }
}

/// A parsed program whose values may still be template slots.
#[derive(Debug, Clone)]
pub(crate) struct StageAst {
    pub name: String,
    pub name_span: (usize, usize),
    pub value: Option<(String, (usize, usize))>,
    /// further inputs, each a pipeline
    pub inputs: Vec<PipelineAst>,
}

/// Stages in pipe order.
#[derive(Debug, Clone)]
pub(crate) struct PipelineAst {
    pub stages: Vec<StageAst>,
    pub span: (usize, usize),
}

fn span_of(p: &Pair<'_, Rule>) -> (usize, usize) {
    (p.as_span().start(), p.as_span().end())
}

pub(crate) fn pipeline_from_pair(p: Pair<'_, Rule>) -> PipelineAst {
    debug_assert_eq!(p.as_rule(), Rule::pipeline);
    let span = span_of(&p);
    let stages = p.into_inner().map(stage_from_pair).collect();
    PipelineAst { stages, span }
}

fn stage_from_pair(p: Pair<'_, Rule>) -> StageAst {
    let mut it = p.into_inner();
    let name = it.next().expect("grammar: stage starts with op_name");
    let mut st = StageAst { name: name.as_str().to_string(), name_span: span_of(&name), value: None, inputs: vec![] };
    for q in it {
        match q.as_rule() {
            Rule::op_value => {
                let w = q.into_inner().next().expect("grammar: value_word");
                st.value = Some((w.as_str().to_string(), span_of(&w)));
            }
            Rule::op_inputs => st.inputs = q.into_inner().map(pipeline_from_pair).collect(),
            r => unreachable!("grammar: unexpected {r:?} in stage"),
        }
    }
    st
}

/// Plain-language names for the program grammar's rules, for error messages.
pub(crate) fn rule_name(r: &Rule) -> &'static str {
    match r {
        Rule::program_text | Rule::pipeline => "a program",
        Rule::stage | Rule::op_name => "an operation name",
        Rule::op_value | Rule::value_word => "a value in brackets",
        Rule::op_inputs => "inputs in parentheses",
        Rule::EOI => "the end of the program",
        _ => "a program",
    }
}

/// Turn a pest error into (span, message).
pub(crate) fn pest_error_parts<R: pest::RuleType>(
    e: &pest::error::Error<R>,
    name: impl Fn(&R) -> &'static str,
) -> ((usize, usize), String) {
    use pest::error::{ErrorVariant, InputLocation};
    let span = match e.location {
        InputLocation::Pos(p) => (p, p),
        InputLocation::Span((a, b)) => (a, b),
    };
    let message = match &e.variant {
        ErrorVariant::ParsingError { positives, .. } => {
            let mut names: Vec<&str> = positives.iter().map(&name).collect();
            names.sort();
            names.dedup();
            match names.len() {
                0 => "unexpected input".to_string(),
                1 => format!("expected {}", names[0]),
                _ => {
                    let last = names.pop().expect("len ≥ 2");
                    format!("expected {} or {}", names.join(", "), last)
                }
            }
        }
        ErrorVariant::CustomError { message } => message.clone(),
    };
    (span, message)
}

/// Whether a pest error is the parser's own resource limit (its stack guard,
/// or a call limit), not a syntax error.
pub(crate) fn is_limit_error<R: pest::RuleType>(e: &pest::error::Error<R>) -> bool {
    matches!(&e.variant, pest::error::ErrorVariant::CustomError { message }
        if message == "stack limit reached" || message == "call limit reached")
}

/// Resolve a pipeline into nodes, substituting slot values with `slot`.
/// `slot(name)` returns the value of a template slot, or `None` when `name`
/// is not a slot (then it is taken literally).
pub(crate) fn lower(
    src: &str,
    pipe: &PipelineAst,
    slot: &dyn Fn(&str) -> Option<String>,
) -> Result<Program, ProgramParseError> {
    let mut nodes = Vec::new();
    let mut spans = Vec::new();
    lower_into(src, pipe, None, slot, &mut nodes, &mut spans)?;
    Program::from_spanned_nodes(nodes, spans)
        .map_err(|e| ProgramParseError::new(src, pipe.span, e.to_string(), "in this program"))
}

/// Where a stage is written: its name and its bracketed value (`filter_color[red]`).
fn stage_span(src: &str, st: &StageAst) -> Span {
    match &st.value {
        Some((_, (_, end))) => {
            let close = src[*end..].find(']').map_or(*end, |k| end + k + 1);
            (st.name_span.0, close)
        }
        None => st.name_span,
    }
}

fn lower_into(
    src: &str,
    pipe: &PipelineAst,
    mut prev: Option<u16>,
    slot: &dyn Fn(&str) -> Option<String>,
    nodes: &mut Vec<Node>,
    spans: &mut Vec<Option<Span>>,
) -> Result<u16, ProgramParseError> {
    for st in &pipe.stages {
        // the value, with a slot replaced by the slot's value
        let mut from_slot = None;
        let value = st.value.as_ref().map(|(v, sp)| {
            let bare = v.trim_start_matches('<').trim_end_matches('>');
            match slot(bare) {
                Some(val) => {
                    from_slot = Some(bare);
                    (val, *sp)
                }
                None => (bare.to_string(), *sp),
            }
        });
        let op = Op::from_name(&st.name, value.as_ref().map(|v| v.0.as_str())).map_err(|m| {
            let sp = if m.starts_with("unknown operation") {
                st.name_span
            } else {
                value.as_ref().map_or(st.name_span, |v| v.1)
            };
            ProgramParseError::new(src, sp, m, "here")
        })?;
        // the operation as the user wrote it: `relate[R]` names the slot, not
        // the value it stands for in this expansion
        let written = match (from_slot, &value) {
            (Some(name), Some((val, _))) => format!("`{}[{name}]` (with {name} = {val})", st.name),
            _ => format!("`{op}`"),
        };
        let mut ins: Vec<u16> = prev.into_iter().collect();
        for p in &st.inputs {
            ins.push(lower_into(src, p, None, slot, nodes, spans)?);
        }
        if ins.len() != op.arity() {
            let msg = format!("{written} takes {} input(s), but gets {}", op.arity(), ins.len());
            return Err(ProgramParseError::new(src, st.name_span, msg, "here"));
        }
        let mut inputs = [0u16; 2];
        inputs[..ins.len()].copy_from_slice(&ins);
        let (want, _) = op.signature();
        for (k, (&i, &w)) in ins.iter().zip(want).enumerate() {
            let got = nodes[i as usize].op.signature().1;
            if got != w {
                let e = ProgramError::TypeMismatch { op, position: k + 1, expected: w, found: got };
                let msg = e.to_string().replacen(&format!("`{op}`"), &written, 1);
                return Err(ProgramParseError::new(src, st.name_span, msg, "here"));
            }
        }
        if nodes.len() >= u16::MAX as usize {
            return Err(ProgramParseError::new(src, st.name_span, ProgramError::TooLarge.to_string(), "here"));
        }
        nodes.push(Node { op, inputs });
        spans.push(Some(stage_span(src, st)));
        prev = Some((nodes.len() - 1) as u16);
    }
    Ok(prev.expect("grammar: a pipeline has a stage"))
}

/// The span of the first `(` nested deeper than `limit` in a program text or
/// a family file, if there is one. Only parenthesised inputs nest in the
/// program grammar, and its parser recurses once per level, so deeper texts
/// are refused before parsing. `#` comments and `"…"` strings (family files)
/// are skipped.
pub(crate) fn too_deep(text: &str, limit: usize) -> Option<(usize, usize)> {
    let b = text.as_bytes();
    let mut depth = 0usize;
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'#' | b'"' => {
                let close: &[u8] = if b[i] == b'#' { b"\n" } else { b"\"\n" };
                i += 1;
                while i < b.len() && !close.contains(&b[i]) {
                    i += 1;
                }
            }
            b'(' => {
                depth += 1;
                if depth > limit {
                    return Some((i, i + 1));
                }
            }
            b')' => depth = depth.saturating_sub(1),
            _ => {}
        }
        i += 1;
    }
    None
}

/// The message for a text refused by [`too_deep`].
pub(crate) fn too_deep_message(limit: usize) -> String {
    format!("nesting deeper than {limit}: at most {limit} parenthesised inputs inside each other")
}

impl std::str::FromStr for Program {
    type Err = ProgramParseError;
    fn from_str(s: &str) -> Result<Program, ProgramParseError> {
        if let Some(sp) = too_deep(s, crate::lang::MAX_NESTING) {
            return Err(ProgramParseError::new(s, sp, too_deep_message(crate::lang::MAX_NESTING), "too deep"));
        }
        let mut pairs = ProgramGrammar::parse(Rule::program_text, s).map_err(|e| {
            let (sp, m) = pest_error_parts(&e, rule_name);
            ProgramParseError::new(s, sp, m, "here")
        })?;
        let top = pairs.next().expect("grammar: program_text");
        let pipe = top.into_inner().next().expect("grammar: pipeline");
        lower(s, &pipeline_from_pair(pipe), &|_| None)
    }
}

impl fmt::Display for Program {
    /// The pipeline text. Written with an explicit stack rather than by
    /// recursion, so that deep programs (long chains of goals) print too.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        enum Step {
            /// print the sub-program rooted at this node
            Node(usize),
            /// ` | op` after a piped input
            Pipe(Op),
            /// punctuation
            Text(&'static str),
        }
        let mut todo = vec![Step::Node(self.nodes().len() - 1)];
        while let Some(step) = todo.pop() {
            match step {
                Step::Text(t) => f.write_str(t)?,
                Step::Pipe(op) => write!(f, " | {op}")?,
                Step::Node(i) => {
                    let n = self.nodes()[i];
                    match n.op.arity() {
                        0 => write!(f, "{}", n.op)?,
                        1 => {
                            todo.push(Step::Pipe(n.op));
                            todo.push(Step::Node(n.inputs[0] as usize));
                        }
                        _ => {
                            write!(f, "{}(", n.op)?;
                            todo.push(Step::Text(")"));
                            todo.push(Step::Node(n.inputs[1] as usize));
                            todo.push(Step::Text(", "));
                            todo.push(Step::Node(n.inputs[0] as usize));
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_print_round_trip() {
        for s in [
            "scene | filter_color[red] | filter_shape[sphere] | unique | relate[left] | filter_color[blue] | exist",
            "equal_color(scene | filter_shape[cube] | unique | query_color, scene | filter_shape[sphere] | unique | query_color)",
            "greater_than(scene | filter_color[red] | count, scene | filter_shape[cube] | count)",
            "intersect(scene | filter_shape[cube] | unique | relate[left], scene | filter_shape[sphere] | unique | relate[front]) | count",
        ] {
            let p: Program = s.parse().unwrap();
            assert_eq!(p.to_string(), s);
        }
        let piped: Program = "scene | filter_color[red] | union(scene | filter_shape[cube]) | count".parse().unwrap();
        assert_eq!(piped.to_string(), "union(scene | filter_color[red], scene | filter_shape[cube]) | count");
    }

    #[test]
    fn errors_name_the_problem() {
        let e = "scene | filter_colour[red]".parse::<Program>().unwrap_err();
        assert_eq!(e.message, "unknown operation `filter_colour`");
        assert_eq!(e.span(), (8, 21));
        let e = "scene | filter_color[redd]".parse::<Program>().unwrap_err();
        assert_eq!(e.message, "unknown color `redd` (did you mean `red`?)");
        let e = "scene | relate[left]".parse::<Program>().unwrap_err();
        assert!(e.message.contains("expects an object"), "{}", e.message);
        let e = "scene |".parse::<Program>().unwrap_err();
        assert_eq!(e.message, "expected an operation name");
    }
}
