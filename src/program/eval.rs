//! The reference evaluator: a direct tree walk over a [`RelationGraph`],
//! written for obviousness; [`super::CompiledSet`] is the fast path and is
//! tested against this one.

use super::{Op, Program, Span};
use crate::scene::{AttrValue, ObjSet, RelationGraph};
use miette::{LabeledSpan, NamedSource};
use std::fmt;

/// The value of a program or sub-program.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Value {
    /// a set of objects
    Objects(ObjSet),
    /// one object (its index)
    Object(usize),
    /// a truth value
    Bool(bool),
    /// a count
    Int(u32),
    /// an attribute value
    Attr(AttrValue),
}

impl fmt::Display for Value {
    /// The answer as CLEVR writes it: `yes`/`no`, an integer, a value name;
    /// sets and objects print as index lists.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Bool(true) => f.write_str("yes"),
            Value::Bool(false) => f.write_str("no"),
            Value::Int(n) => write!(f, "{n}"),
            Value::Attr(v) => write!(f, "{v}"),
            Value::Object(i) => write!(f, "object {i}"),
            Value::Objects(s) => write!(f, "{s:?}"),
        }
    }
}

/// Why a program has no answer on a scene. Like programs, errors compare
/// without their spans: a paraphrase fails with an equal error.
#[derive(Debug, Clone, Copy, thiserror::Error)]
pub enum EvalError {
    /// `unique` met a set that does not have exactly one member
    #[error("`unique` (node {node}) needs exactly one object, but {matches} match")]
    NotUnique {
        /// index of the `unique` node
        node: usize,
        /// how many objects matched
        matches: usize,
        /// the words of the `unique` (the noun phrase that must name one
        /// object), when the program was read from text
        span: Option<Span>,
    },
    /// `moved` met the graph of one scene, where it needs a transition
    #[error("`moved` (node {node}) needs a transition, a scene before and after, but has one scene")]
    NoTransition {
        /// index of the `moved` node
        node: usize,
        /// the words of the motion goal, when the program was read from text
        span: Option<Span>,
    },
}

impl PartialEq for EvalError {
    fn eq(&self, other: &EvalError) -> bool {
        match (self, other) {
            (EvalError::NotUnique { node: a, matches: m, .. }, EvalError::NotUnique { node: b, matches: n, .. }) => {
                (a, m) == (b, n)
            }
            (EvalError::NoTransition { node: a, .. }, EvalError::NoTransition { node: b, .. }) => a == b,
            _ => false,
        }
    }
}

impl Eq for EvalError {}

impl EvalError {
    /// Where, in the text the program was read from, the failing operation
    /// was said (see [`Program::span`]).
    pub fn span(&self) -> Option<Span> {
        match self {
            EvalError::NotUnique { span, .. } | EvalError::NoTransition { span, .. } => *span,
        }
    }

    /// This error against `text`, the text the program was read from, for
    /// display: a [`miette::Diagnostic`] that underlines the words of the
    /// failing operation. `name` labels the text (`question`, a file name).
    pub fn located(self, name: &str, text: &str) -> LocatedEvalError {
        // a span that does not fit the text (a program read from another text) is dropped
        let span = self
            .span()
            .filter(|&(a, b)| a <= b && b <= text.len() && text.is_char_boundary(a) && text.is_char_boundary(b));
        LocatedEvalError { error: self, span, src: NamedSource::new(name, text.to_string()) }
    }
}

/// An [`EvalError`] shown against the text of its program: the message names
/// the words, and the diagnostic underlines them.
///
/// ```
/// use hal::scene::{RelationGraph, RelationRule, Scene};
/// let scene = Scene::from_json(r#"{"objects":[
///   {"color":"red","shape":"cube","size":"small","material":"metal","position":[0,0,0]},
///   {"color":"blue","shape":"cube","size":"small","material":"metal","position":[1,0,0]}]}"#).unwrap();
/// let q = "What color is the small cube?";
/// let e = hal::lang::parse(q).unwrap().eval(&RelationGraph::new(&scene, &RelationRule::default())).unwrap_err();
/// assert_eq!(e.span(), Some((14, 28)));
/// assert_eq!(e.located("question", q).to_string(), "`the small cube` must name exactly one object, but 2 match");
/// ```
#[derive(Debug, thiserror::Error)]
#[error("{}", self.message())]
pub struct LocatedEvalError {
    /// the error
    pub error: EvalError,
    span: Option<Span>,
    src: NamedSource<String>,
}

impl LocatedEvalError {
    fn words(&self) -> Option<&str> {
        let (a, b) = self.span?;
        Some(&self.src.inner()[a..b])
    }

    fn message(&self) -> String {
        match (self.error, self.words()) {
            (EvalError::NotUnique { matches, .. }, Some(w)) => match matches {
                0 => format!("`{w}` must name exactly one object, but none matches"),
                n => format!("`{w}` must name exactly one object, but {n} match"),
            },
            (EvalError::NoTransition { .. }, Some(w)) => {
                format!("`{w}` is said of a transition, a scene before and after, but there is one scene")
            }
            (e, None) => e.to_string(),
        }
    }
}

impl miette::Diagnostic for LocatedEvalError {
    fn code<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        Some(Box::new("hal::no_answer"))
    }
    fn source_code(&self) -> Option<&dyn miette::SourceCode> {
        self.span.is_some().then_some(&self.src as &dyn miette::SourceCode)
    }
    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        let (a, b) = self.span?;
        let label = match self.error {
            EvalError::NotUnique { matches: 0, .. } => "no object matches".to_string(),
            EvalError::NotUnique { matches, .. } => format!("{matches} objects match"),
            EvalError::NoTransition { .. } => "needs a scene before and after".to_string(),
        };
        Some(Box::new(std::iter::once(LabeledSpan::new(Some(label), a, b - a))))
    }
}

impl Program {
    /// Evaluate on a scene's relation graph (reference semantics, module docs
    /// of [`crate::program`]).
    pub fn eval(&self, g: &RelationGraph) -> Result<Value, EvalError> {
        // The nodes are in post-order, inputs before their consumer: one pass
        // in order evaluates the tree (without recursion, so deep programs
        // evaluate too). A node with an input that has no answer has none
        // either: the first such input's, as a walk from the root finds it.
        let mut values: Vec<Result<Value, EvalError>> = Vec::with_capacity(self.nodes().len());
        for i in 0..self.nodes().len() {
            let v = eval_node(self, i, &values, g);
            values.push(v);
        }
        values.pop().expect("programs are never empty")
    }

    /// Ψ: whether the program, read as a statement, holds. A program with no
    /// answer, or whose answer is not `true`, does not hold.
    pub fn holds(&self, g: &RelationGraph) -> bool {
        matches!(self.eval(g), Ok(Value::Bool(true)))
    }

    /// [`Self::holds`] for a caller that must not read a motion statement
    /// over one scene as false ("is the red ball left of where it was?"
    /// has no answer without the scene before): that is
    /// [`EvalError::NoTransition`]; every other program is Ψ, as `holds`.
    pub fn try_holds(&self, g: &RelationGraph) -> Result<bool, EvalError> {
        match self.eval(g) {
            Err(e @ EvalError::NoTransition { .. }) => Err(e),
            v => Ok(matches!(v, Ok(Value::Bool(true)))),
        }
    }
}

/// The value of node `i`, from the values of the nodes before it.
fn eval_node(
    p: &Program,
    i: usize,
    values: &[Result<Value, EvalError>],
    g: &RelationGraph,
) -> Result<Value, EvalError> {
    let n = p.nodes()[i];
    let arg = |k: usize| values[n.inputs[k] as usize];
    let set = |k: usize| match arg(k)? {
        Value::Objects(s) => Ok(s),
        v => unreachable!("type-checked program: expected a set, got {v:?}"),
    };
    let obj = |k: usize| match arg(k)? {
        Value::Object(o) => Ok(o),
        v => unreachable!("type-checked program: expected an object, got {v:?}"),
    };
    let int = |k: usize| match arg(k)? {
        Value::Int(x) => Ok(x),
        v => unreachable!("type-checked program: expected a number, got {v:?}"),
    };
    let boolean = |k: usize| match arg(k)? {
        Value::Bool(b) => Ok(b),
        v => unreachable!("type-checked program: expected a truth value, got {v:?}"),
    };
    let members = |s: ObjSet| (0..g.len()).filter(move |&j| s.contains(j));
    Ok(match n.op {
        Op::Scene => Value::Objects(ObjSet::first(g.len())),
        Op::Filter(v) => {
            let mut out = ObjSet::EMPTY;
            for j in members(set(0)?) {
                if g.value(j, v.attribute()) == v {
                    out.insert(j);
                }
            }
            Value::Objects(out)
        }
        Op::Unique => {
            let s = set(0)?;
            let m: Vec<usize> = members(s).collect();
            if m.len() != 1 {
                return Err(EvalError::NotUnique { node: i, matches: m.len(), span: p.span(i) });
            }
            Value::Object(m[0])
        }
        Op::Relate(r) => {
            let o = obj(0)?;
            let mut out = ObjSet::EMPTY;
            for j in 0..g.len() {
                if j != o && g.related(r, o).contains(j) {
                    out.insert(j);
                }
            }
            Value::Objects(out)
        }
        Op::Same(a) => {
            let o = obj(0)?;
            let mut out = ObjSet::EMPTY;
            for j in 0..g.len() {
                if j != o && g.value(j, a) == g.value(o, a) {
                    out.insert(j);
                }
            }
            Value::Objects(out)
        }
        Op::Union | Op::Intersect => {
            let (a, b) = (set(0)?, set(1)?);
            let mut out = ObjSet::EMPTY;
            for j in 0..g.len() {
                let keep =
                    if n.op == Op::Union { a.contains(j) || b.contains(j) } else { a.contains(j) && b.contains(j) };
                if keep {
                    out.insert(j);
                }
            }
            Value::Objects(out)
        }
        Op::Count => Value::Int(members(set(0)?).count() as u32),
        Op::Exist => Value::Bool(members(set(0)?).next().is_some()),
        Op::Query(a) => Value::Attr(g.value(obj(0)?, a)),
        Op::Equal(_) => {
            let (a, b) = (arg(0)?, arg(1)?);
            Value::Bool(a == b)
        }
        Op::EqualInteger => Value::Bool(int(0)? == int(1)?),
        Op::LessThan => Value::Bool(int(0)? < int(1)?),
        Op::GreaterThan => Value::Bool(int(0)? > int(1)?),
        Op::And => {
            let (a, b) = (boolean(0)?, boolean(1)?);
            Value::Bool(a && b)
        }
        Op::Or => {
            let (a, b) = (boolean(0)?, boolean(1)?);
            Value::Bool(a || b)
        }
        Op::Not => Value::Bool(!boolean(0)?),
        Op::Moved(r) => {
            let o = obj(0)?;
            match g.moved(r) {
                Some(m) => Value::Bool(m.contains(o)),
                None => return Err(EvalError::NoTransition { node: i, span: p.span(i) }),
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{RelationRule, Scene};

    /// Two small cubes (red left of blue), a large red sphere and a large blue sphere.
    fn scene() -> RelationGraph {
        let s = Scene::from_json(
            r#"{"objects":[
            {"color":"red","shape":"cube","size":"small","material":"metal","position":[-0.3,0,0.1]},
            {"color":"blue","shape":"cube","size":"small","material":"rubber","position":[0.3,0,0.1]},
            {"color":"red","shape":"sphere","size":"large","material":"rubber","position":[0,0.3,0.13]},
            {"color":"red","shape":"sphere","size":"large","material":"metal","position":[0,-0.3,0.13]}]}"#,
        )
        .unwrap();
        RelationGraph::new(&s, &RelationRule::default())
    }

    /// The words a failing evaluation of `text` underlines, and how many objects matched.
    fn failing(text: &str) -> (&str, usize) {
        let e = crate::lang::parse(text).unwrap().eval(&scene()).unwrap_err();
        let EvalError::NotUnique { matches, span: Some((a, b)), .. } = e else { panic!("no span: {e:?}") };
        (&text[a..b], matches)
    }

    #[test]
    fn a_failing_unique_carries_the_span_of_its_noun_phrase() {
        assert_eq!(failing("What color is the small cube?"), ("the small cube", 2));
        assert_eq!(failing("What color is the green cube?"), ("the green cube", 0));
        // the inner phrase, not the whole anchor, when the inner one fails
        assert_eq!(failing("What size is the cube left of the red sphere?"), ("the red sphere", 2));
        // and the whole phrase when the restriction leaves several
        assert_eq!(failing("What color is the thing right of the red cube?"), ("the thing right of the red cube", 3));
        // `it` fails where the introduction names the object
        assert_eq!(failing("There is a red sphere; what material is it?"), ("a red sphere", 2));
        // a comparison: the second anchor fails
        assert_eq!(failing("Is the red cube the same size as the sphere?"), ("the sphere", 2));
        // these words answer
        assert!(crate::lang::parse("What color is the small metal cube?").unwrap().eval(&scene()).is_ok());
    }

    #[test]
    fn the_located_error_names_and_underlines_the_words() {
        let q = "What shape is the red large thing?";
        let e = crate::lang::parse(q).unwrap().eval(&scene()).unwrap_err().located("question", q);
        assert_eq!(e.to_string(), "`the red large thing` must name exactly one object, but 2 match");
        let labels: Vec<_> = miette::Diagnostic::labels(&e).unwrap().collect();
        assert_eq!(labels.len(), 1);
        assert_eq!((labels[0].offset(), labels[0].len()), (14, 19));
        assert_eq!(labels[0].label(), Some("2 objects match"));
        // without a span (a program built from nodes or JSON), the plain message and no source
        let p: Program =
            "scene | filter_shape[cube] | unique | query_color".parse::<Program>().unwrap().without_spans();
        let e = p.eval(&scene()).unwrap_err();
        assert_eq!(e.span(), None);
        let e = e.located("program", "");
        assert_eq!(e.to_string(), "`unique` (node 2) needs exactly one object, but 2 match");
        assert!(miette::Diagnostic::source_code(&e).is_none());
    }

    #[test]
    fn errors_of_paraphrases_are_equal_whatever_their_spans() {
        let a = crate::lang::parse("What color is the small cube?").unwrap().eval(&scene());
        let b = crate::lang::parse("What is the color of the small cube?").unwrap().eval(&scene());
        assert_ne!(a.unwrap_err().span(), b.unwrap_err().span());
        assert_eq!(a, b);
    }

    #[test]
    fn a_program_text_points_at_its_operation() {
        let t = "scene | filter_shape[cube] | unique | query_color";
        let e = t.parse::<Program>().unwrap().eval(&scene()).unwrap_err();
        assert_eq!(e.span().map(|(a, b)| &t[a..b]), Some("unique"));
        let p: Program = t.parse().unwrap();
        assert_eq!(p.span(1).map(|(a, b)| &t[a..b]), Some("filter_shape[cube]"));
    }
}
