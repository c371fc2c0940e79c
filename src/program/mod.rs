//! Typed functional programs: the meaning of an instruction.
//!
//! A [`Program`] is a tree of CLEVR-style operations stored as a list of
//! [`Node`]s in post-order (inputs before their consumer, the root last), the
//! same shape as CLEVR's JSON programs. Two programs are equal exactly when
//! their trees are equal, because the constructor re-emits the tree in
//! canonical post-order.
//!
//! # Types
//! [`Type::Objects`] (a set), [`Type::Object`] (one object), [`Type::Bool`],
//! [`Type::Int`], [`Type::Value`] (a value of one attribute).
//!
//! # Operations and their semantics
//! | op | signature | meaning |
//! |---|---|---|
//! | `scene` | → Objects | every object of the scene |
//! | `filter_<attr>[v]` | Objects → Objects | the members whose `<attr>` is `v` |
//! | `unique` | Objects → Object | the only member; **zero or several members: no answer** |
//! | `relate[r]` | Object → Objects | the objects standing in relation `r` to it (never itself) |
//! | `same_<attr>` | Object → Objects | the *other* objects with the same `<attr>` (never itself) |
//! | `union`, `intersect` | Objects, Objects → Objects | set union, intersection |
//! | `count` | Objects → Int | number of members |
//! | `exist` | Objects → Bool | whether there is a member |
//! | `query_<attr>` | Object → Value | the object's `<attr>` |
//! | `equal_<attr>` | Value, Value → Bool | whether two values of `<attr>` are equal |
//! | `equal_integer`, `less_than`, `greater_than` | Int, Int → Bool | integer comparison |
//! | `and`, `or` | Bool, Bool → Bool | conjunction, disjunction of goals |
//! | `not` | Bool → Bool | negation |
//! | `moved[r]` | Object → Bool | over a transition (s, s′): whether the object moved in direction `r` ("push the red ball left of where it was"); **over one scene: no answer** |
//!
//! `moved` is the one operation of a *transition*: its graph is
//! [`RelationGraph::transition`](crate::scene::RelationGraph::transition)
//! of two scenes, every other operation reads the later one. On the graph
//! of a single scene it has no answer, so Ψ of a motion statement is false
//! on any state, Ω never offers one as a goal, and only the transition that
//! makes it true can: the unary statements of hindsight relabeling (paper
//! App. F).
//!
//! "No answer" propagates: an operation with an input that has no answer has
//! none either. As a *statement* (Ψ), a program without an answer is **false**
//! — the reference engine's rule: "There is a red ball; …" is false when the
//! scene has no red ball or several. As a *question* (`hal answer`) it is an
//! error that names the `unique` that failed.
//!
//! # Text form
//! Programs print and parse as pipelines, `scene | filter_color[red] | unique | query_shape`;
//! operations with several inputs take them in parentheses, and a piped value
//! becomes the first input: `equal_color(scene | filter_shape[cube] | unique | query_color,
//! scene | filter_shape[sphere] | unique | query_color)`.
//!
//! # Spans
//! A program read from text (an instruction, or the pipeline text form)
//! remembers, for each node, the byte range of the words it came from
//! ([`Program::span`]): `unique` the noun phrase that must name one object,
//! a filter its word. A runtime error carries that span
//! ([`EvalError::span`]), so it underlines the phrase, as a parse error does
//! ([`EvalError::located`]). Programs built from nodes or from CLEVR JSON have
//! no spans. Spans are not part of a program's meaning: equality and hashing
//! look at the operations only, so paraphrases stay equal.
//!
//! ```
//! use hal::program::Program;
//! let p: Program = "scene | filter_color[red] | filter_shape[sphere] | exist".parse().unwrap();
//! assert_eq!(p.to_string(), "scene | filter_color[red] | filter_shape[sphere] | exist");
//! assert_eq!(p.output_type(), hal::program::Type::Bool);
//! ```

mod clevr_json;
mod compiled;
mod eval;
pub(crate) mod text;

pub use clevr_json::ClevrJsonError;
pub use compiled::{CompiledSet, Evaluation};
pub use eval::{EvalError, LocatedEvalError, Value};
pub use text::ProgramParseError;

use crate::scene::{AttrValue, Attribute, Relation};
use std::fmt;

/// The type of a program value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Type {
    /// a set of objects
    Objects,
    /// one object
    Object,
    /// a truth value
    Bool,
    /// a count
    Int,
    /// a value of the given attribute
    Value(Attribute),
}

impl fmt::Display for Type {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Type::Objects => f.write_str("a set of objects"),
            Type::Object => f.write_str("an object"),
            Type::Bool => f.write_str("a truth value"),
            Type::Int => f.write_str("a number"),
            Type::Value(a) => write!(f, "a {a}"),
        }
    }
}

/// One operation (see the module docs for the semantics of each).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Op {
    /// every object
    Scene,
    /// keep the members with this value
    Filter(AttrValue),
    /// the only member
    Unique,
    /// the objects in this relation to the input object
    Relate(Relation),
    /// the other objects sharing this attribute with the input object
    Same(Attribute),
    /// set union
    Union,
    /// set intersection
    Intersect,
    /// number of members
    Count,
    /// whether there is a member
    Exist,
    /// the input object's value of this attribute
    Query(Attribute),
    /// whether two values of this attribute are equal
    Equal(Attribute),
    /// integer equality
    EqualInteger,
    /// first < second
    LessThan,
    /// first > second
    GreaterThan,
    /// conjunction
    And,
    /// disjunction
    Or,
    /// negation
    Not,
    /// whether the input object moved in this direction (over a transition)
    Moved(Relation),
}

impl Op {
    /// Input types and output type.
    pub fn signature(self) -> (&'static [Type], Type) {
        use Type::*;
        match self {
            Op::Scene => (&[], Objects),
            Op::Filter(_) => (&[Objects], Objects),
            Op::Unique => (&[Objects], Object),
            Op::Relate(_) | Op::Same(_) => (&[Object], Objects),
            Op::Union | Op::Intersect => (&[Objects, Objects], Objects),
            Op::Count => (&[Objects], Int),
            Op::Exist => (&[Objects], Bool),
            Op::Query(a) => (
                match a {
                    Attribute::Size | Attribute::Color | Attribute::Material | Attribute::Shape => &[Object],
                },
                Value(a),
            ),
            Op::Equal(a) => (
                match a {
                    Attribute::Size => &[Value(Attribute::Size), Value(Attribute::Size)],
                    Attribute::Color => &[Value(Attribute::Color), Value(Attribute::Color)],
                    Attribute::Material => &[Value(Attribute::Material), Value(Attribute::Material)],
                    Attribute::Shape => &[Value(Attribute::Shape), Value(Attribute::Shape)],
                },
                Bool,
            ),
            Op::EqualInteger | Op::LessThan | Op::GreaterThan => (&[Int, Int], Bool),
            Op::And | Op::Or => (&[Bool, Bool], Bool),
            Op::Not => (&[Bool], Bool),
            Op::Moved(_) => (&[Object], Bool),
        }
    }

    /// Number of inputs.
    pub fn arity(self) -> usize {
        self.signature().0.len()
    }

    /// The CLEVR function name (`filter_color`, `relate`, `equal_integer`, …).
    pub fn function_name(self) -> String {
        match self {
            Op::Scene => "scene".into(),
            Op::Filter(v) => format!("filter_{}", v.attribute()),
            Op::Unique => "unique".into(),
            Op::Relate(_) => "relate".into(),
            Op::Same(a) => format!("same_{a}"),
            Op::Union => "union".into(),
            Op::Intersect => "intersect".into(),
            Op::Count => "count".into(),
            Op::Exist => "exist".into(),
            Op::Query(a) => format!("query_{a}"),
            Op::Equal(a) => format!("equal_{a}"),
            Op::EqualInteger => "equal_integer".into(),
            Op::LessThan => "less_than".into(),
            Op::GreaterThan => "greater_than".into(),
            Op::And => "and".into(),
            Op::Or => "or".into(),
            Op::Not => "not".into(),
            Op::Moved(_) => "moved".into(),
        }
    }

    /// The bracketed argument (`red`, `left`), if the op has one.
    pub fn value_input(self) -> Option<&'static str> {
        match self {
            Op::Filter(v) => Some(v.name()),
            Op::Relate(r) | Op::Moved(r) => Some(r.name()),
            _ => None,
        }
    }

    /// The op named `name` with bracketed argument `arg` (CLEVR names).
    pub fn from_name(name: &str, arg: Option<&str>) -> Result<Op, String> {
        fn need_arg<'x>(name: &str, a: Option<&'x str>) -> Result<&'x str, String> {
            a.ok_or_else(|| format!("`{name}` needs a value in brackets, e.g. `{name}[…]`"))
        }
        let no_arg = |op: Op| match arg {
            None => Ok(op),
            Some(a) => Err(format!("`{name}` takes no value, found `[{a}]`")),
        };
        if let Some(a) = name.strip_prefix("filter_") {
            let attr: Attribute = a.parse().map_err(|_| format!("unknown operation `{name}`"))?;
            let v = need_arg(name, arg)?;
            return AttrValue::parse_in(attr, v).map(Op::Filter).map_err(|e| e.to_string());
        }
        for (prefix, mk) in [
            ("same_", Op::Same as fn(Attribute) -> Op),
            ("query_", Op::Query as fn(Attribute) -> Op),
            ("equal_", Op::Equal as fn(Attribute) -> Op),
        ] {
            if let Some(a) = name.strip_prefix(prefix) {
                if let Ok(attr) = a.parse::<Attribute>() {
                    return no_arg(mk(attr));
                }
            }
        }
        match name {
            "scene" => no_arg(Op::Scene),
            "unique" => no_arg(Op::Unique),
            "relate" => {
                need_arg(name, arg)?.parse().map(Op::Relate).map_err(|e: crate::scene::UnknownValue| e.to_string())
            }
            "moved" => {
                need_arg(name, arg)?.parse().map(Op::Moved).map_err(|e: crate::scene::UnknownValue| e.to_string())
            }
            "union" => no_arg(Op::Union),
            "intersect" => no_arg(Op::Intersect),
            "count" => no_arg(Op::Count),
            "exist" => no_arg(Op::Exist),
            "equal_integer" => no_arg(Op::EqualInteger),
            "less_than" => no_arg(Op::LessThan),
            "greater_than" => no_arg(Op::GreaterThan),
            "and" => no_arg(Op::And),
            "or" => no_arg(Op::Or),
            "not" => no_arg(Op::Not),
            _ => Err(format!("unknown operation `{name}`")),
        }
    }
}

impl fmt::Display for Op {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.function_name())?;
        if let Some(v) = self.value_input() {
            write!(f, "[{v}]")?;
        }
        Ok(())
    }
}

/// One node: an operation and the indices of its inputs (earlier nodes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Node {
    /// the operation
    pub op: Op,
    /// input node indices; only the first `op.arity()` are meaningful (the rest are 0)
    pub inputs: [u16; 2],
}

impl Node {
    /// The meaningful inputs.
    pub fn inputs(&self) -> &[u16] {
        &self.inputs[..self.op.arity()]
    }
}

/// A program that is not well-formed: an input of the wrong type, a node
/// referring forward, or an empty program.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProgramError {
    /// no nodes
    #[error("the program is empty")]
    Empty,
    /// a node's input is not an earlier node
    #[error("node {node} ({op}) takes input {input}, which is not an earlier node")]
    BadInput {
        /// node index
        node: usize,
        /// its op
        op: Op,
        /// the bad input index
        input: usize,
    },
    /// an input has the wrong type
    #[error("`{op}` expects {expected} as input {position}, but gets {found}")]
    TypeMismatch {
        /// the consuming op
        op: Op,
        /// 1-based input position
        position: usize,
        /// expected type
        expected: Type,
        /// actual type
        found: Type,
    },
    /// too many nodes for the u16 indices
    #[error("a program holds at most 65535 nodes")]
    TooLarge,
    /// the node list shares sub-programs, and as a tree it would outgrow the u16 indices
    #[error(
        "the program shares sub-programs: written out as a tree it has {expanded} nodes, \
         but a program holds at most 65535"
    )]
    TooLargeExpanded {
        /// the node count of the tree (saturating at `u64::MAX`)
        expanded: u64,
    },
}

/// A byte range `(start, end)` of the text a program was read from.
pub type Span = (usize, usize);

/// A well-typed program tree (see the module docs). Equality and hashing
/// compare the operations only, never the spans.
#[derive(Clone)]
pub struct Program {
    nodes: Vec<Node>,
    /// empty, or one entry per node: where in its text the node was said
    spans: Vec<Option<Span>>,
}

impl PartialEq for Program {
    fn eq(&self, other: &Program) -> bool {
        self.nodes == other.nodes
    }
}

impl Eq for Program {}

impl std::hash::Hash for Program {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.nodes.hash(state);
    }
}

impl Program {
    /// Check and canonicalise a node list (root last). Nodes not reachable
    /// from the root are dropped; shared sub-trees are duplicated, so that
    /// equal trees give equal programs. The tree's size is counted before it
    /// is written out: a list that shares inputs and would expand past 65535
    /// nodes is refused ([`ProgramError::TooLargeExpanded`]) in time linear in
    /// the list, however large the tree.
    pub fn from_nodes(nodes: Vec<Node>) -> Result<Program, ProgramError> {
        Program::from_spanned_nodes(nodes, Vec::new())
    }

    /// [`Self::from_nodes`], with the span of each node in the text it was
    /// read from (`spans` is empty, or has one entry per node; a node without
    /// a span has `None`). The spans follow their nodes into canonical order.
    ///
    /// # Panics
    /// When `spans` is neither empty nor as long as `nodes`.
    pub fn from_spanned_nodes(nodes: Vec<Node>, spans: Vec<Option<Span>>) -> Result<Program, ProgramError> {
        assert!(
            spans.is_empty() || spans.len() == nodes.len(),
            "{} spans for {} nodes: give one per node, or none",
            spans.len(),
            nodes.len()
        );
        if nodes.is_empty() {
            return Err(ProgramError::Empty);
        }
        if nodes.len() > u16::MAX as usize {
            return Err(ProgramError::TooLarge);
        }
        let mut types = Vec::with_capacity(nodes.len());
        for (i, n) in nodes.iter().enumerate() {
            let (ins, out) = n.op.signature();
            for (k, (&inp, &want)) in n.inputs().iter().zip(ins).enumerate() {
                let inp = inp as usize;
                if inp >= i {
                    return Err(ProgramError::BadInput { node: i, op: n.op, input: inp });
                }
                if types[inp] != want {
                    return Err(ProgramError::TypeMismatch {
                        op: n.op,
                        position: k + 1,
                        expected: want,
                        found: types[inp],
                    });
                }
            }
            types.push(out);
        }
        // A node list may share inputs (a DAG); the program is its tree, which
        // can be exponentially larger. Count the tree first (each node's size
        // once, from its inputs'), and refuse it before writing it out.
        let mut size: Vec<u64> = Vec::with_capacity(nodes.len());
        for n in &nodes {
            let s = n.inputs().iter().fold(1u64, |acc, &i| acc.saturating_add(size[i as usize]));
            size.push(s);
        }
        let expanded = size[nodes.len() - 1];
        if expanded > u16::MAX as u64 {
            return Err(ProgramError::TooLargeExpanded { expanded });
        }
        let mut out = Program { nodes: Vec::with_capacity(expanded as usize), spans: Vec::new() };
        emit(&nodes, &spans, nodes.len() - 1, &mut out);
        Ok(out)
    }

    /// The nodes, in canonical post-order; the root is last.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// Where node `i` was said in the text the program was read from (a byte
    /// range), if the program was read from text and the node stands for words.
    pub fn span(&self, i: usize) -> Option<Span> {
        self.spans.get(i).copied().flatten()
    }

    /// Whether any node has a span.
    pub fn has_spans(&self) -> bool {
        self.spans.iter().any(Option::is_some)
    }

    /// The same program without spans.
    pub fn without_spans(&self) -> Program {
        Program { nodes: self.nodes.clone(), spans: Vec::new() }
    }

    /// The root node.
    pub fn root(&self) -> &Node {
        self.nodes.last().expect("programs are never empty")
    }

    /// The type of the program's result.
    pub fn output_type(&self) -> Type {
        self.root().op.signature().1
    }

    /// The sub-program rooted at node `i`.
    pub fn subprogram(&self, i: usize) -> Program {
        let mut out = Program { nodes: Vec::new(), spans: Vec::new() };
        emit(&self.nodes, &self.spans, i, &mut out);
        out
    }

    /// Combine programs under a new root `op` (which must take them, in
    /// order). The arguments keep their spans; the new root has none.
    pub fn apply(op: Op, args: &[&Program]) -> Result<Program, ProgramError> {
        let mut nodes = Vec::new();
        let mut spans = Vec::new();
        let spanned = args.iter().any(|a| !a.spans.is_empty());
        let mut inputs = [0u16; 2];
        for (k, a) in args.iter().enumerate() {
            let base = nodes.len();
            nodes.extend(a.nodes.iter().map(|n| shift(n, base)));
            if spanned {
                spans.extend((0..a.nodes.len()).map(|i| a.span(i)));
            }
            if k < 2 {
                inputs[k] = (nodes.len() - 1) as u16;
            }
        }
        if args.len() != op.arity() {
            return Err(ProgramError::BadInput { node: nodes.len(), op, input: args.len() });
        }
        nodes.push(Node { op, inputs });
        if spanned {
            spans.push(None);
        }
        Program::from_spanned_nodes(nodes, spans)
    }

    /// The program with the filters that `domain` makes redundant removed: in a
    /// world where every object is large and rubber, `filter_material[rubber]`
    /// is the identity. Used to compare paraphrases that mention such values
    /// with those that do not.
    pub fn simplify(&self, domain: &Domain) -> Program {
        if domain.fixed.is_empty() {
            return self.clone();
        }
        // Map each node to its replacement index in the new list.
        let mut map: Vec<u16> = Vec::with_capacity(self.nodes.len());
        let mut out: Vec<Node> = Vec::with_capacity(self.nodes.len());
        let mut spans: Vec<Option<Span>> = Vec::with_capacity(self.spans.len());
        for (i, n) in self.nodes.iter().enumerate() {
            if let Op::Filter(v) = n.op {
                if domain.fixed.contains(&v) {
                    map.push(map[n.inputs[0] as usize]);
                    continue;
                }
            }
            let mut m = *n;
            for k in 0..n.op.arity() {
                m.inputs[k] = map[n.inputs[k] as usize];
            }
            out.push(m);
            if !self.spans.is_empty() {
                spans.push(self.span(i));
            }
            map.push((out.len() - 1) as u16);
        }
        Program::from_spanned_nodes(out, spans).expect("removing identity filters keeps types")
    }
}

fn shift(n: &Node, base: usize) -> Node {
    let mut m = *n;
    for k in 0..n.op.arity() {
        m.inputs[k] += base as u16;
    }
    m
}

/// Post-order emission of the tree rooted at `root` (inputs in order, then
/// the node), with an explicit stack: programs may be deep (long chains of
/// goals), and the walk must not run out of the thread's stack. The caller
/// checks that the tree fits the u16 indices. `spans` (empty, or one per
/// node) follow their nodes into `out`.
fn emit(nodes: &[Node], spans: &[Option<Span>], root: usize, out: &mut Program) -> u16 {
    // (node, how many of its inputs are already emitted)
    let mut todo: Vec<(usize, usize)> = vec![(root, 0)];
    // the new indices of emitted inputs whose consumer is not emitted yet
    let mut done: Vec<u16> = Vec::new();
    while let Some(top) = todo.last_mut() {
        let (i, k) = *top;
        let n = nodes[i];
        if k < n.op.arity() {
            top.1 += 1;
            todo.push((n.inputs[k] as usize, 0));
            continue;
        }
        todo.pop();
        let mut m = n;
        let a = n.op.arity();
        let first = done.len() - a;
        m.inputs[..a].copy_from_slice(&done[first..]);
        done.truncate(first);
        out.nodes.push(m);
        if !spans.is_empty() {
            out.spans.push(spans[i]);
        }
        done.push((out.nodes.len() - 1) as u16);
    }
    done[0]
}

impl Program {
    /// The depth of the program's tree: 1 for `scene`, one more for each
    /// operation above the deepest input.
    pub fn depth(&self) -> usize {
        let mut depth: Vec<usize> = Vec::with_capacity(self.nodes.len());
        for n in &self.nodes {
            depth.push(1 + n.inputs().iter().map(|&i| depth[i as usize]).max().unwrap_or(0));
        }
        *depth.last().expect("programs are never empty")
    }
}

/// Attribute values that every object of a world has (e.g. CLEVR-Robot's
/// "large" and "rubber"). Filters on them are identities there.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Domain {
    /// the fixed values
    pub fixed: Vec<AttrValue>,
}

impl fmt::Debug for Program {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Program({self})")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Color, Material, Shape};

    #[test]
    fn type_errors_are_reported() {
        let nodes =
            vec![Node { op: Op::Scene, inputs: [0, 0] }, Node { op: Op::Relate(Relation::Left), inputs: [0, 0] }];
        let e = Program::from_nodes(nodes).unwrap_err();
        assert_eq!(e.to_string(), "`relate[left]` expects an object as input 1, but gets a set of objects");
    }

    #[test]
    fn canonical_post_order() {
        // a shared scene node is duplicated; node order is canonical
        let nodes = vec![
            Node { op: Op::Scene, inputs: [0, 0] },
            Node { op: Op::Filter(AttrValue::Color(Color::Red)), inputs: [0, 0] },
            Node { op: Op::Union, inputs: [1, 0] },
        ];
        let p = Program::from_nodes(nodes).unwrap();
        assert_eq!(p.nodes().len(), 4);
        assert_eq!(p.to_string(), "union(scene | filter_color[red], scene)");
    }

    #[test]
    fn simplify_drops_domain_filters() {
        let p: Program = "scene | filter_material[rubber] | filter_shape[sphere] | exist".parse().unwrap();
        let d = Domain { fixed: vec![AttrValue::Material(Material::Rubber)] };
        let q: Program = "scene | filter_shape[sphere] | exist".parse().unwrap();
        assert_eq!(p.simplify(&d), q);
        let _ = Shape::Sphere;
    }
}

#[cfg(test)]
mod span_tests {
    use super::*;
    use std::collections::hash_map::DefaultHasher;
    use std::hash::{Hash, Hasher};

    fn hash(p: &Program) -> u64 {
        let mut h = DefaultHasher::new();
        p.hash(&mut h);
        h.finish()
    }

    #[test]
    fn paraphrases_are_equal_and_hash_alike_whatever_their_spans() {
        let a = crate::lang::parse("Is the red ball left of the blue ball?").unwrap();
        let b = crate::lang::parse("There is a blue ball; are there any red balls to the left of it?").unwrap();
        assert!(a.has_spans() && b.has_spans());
        assert_ne!(a.span(a.nodes().len() - 1), b.span(b.nodes().len() - 1));
        assert_eq!(a, b);
        assert_eq!(hash(&a), hash(&b));
        assert_eq!(a, a.without_spans());
        assert_eq!(hash(&a), hash(&a.without_spans()));
        assert!(!a.without_spans().has_spans());
    }

    #[test]
    fn spans_follow_their_nodes_through_canonical_order_simplify_and_apply() {
        let t = "There is a large red rubber ball; are there any cubes right of it?";
        let p = crate::lang::parse(t).unwrap();
        let words = |p: &Program, op: Op| {
            let i = p.nodes().iter().position(|n| n.op == op).unwrap();
            p.span(i).map(|(a, b)| &t[a..b])
        };
        let rubber = Op::Filter(AttrValue::Material(crate::scene::Material::Rubber));
        assert_eq!(words(&p, rubber), Some("rubber"));
        assert_eq!(words(&p, Op::Unique), Some("a large red rubber ball"));
        assert_eq!(words(&p, Op::Relate(Relation::Right)), Some("right"));
        let d = Domain { fixed: vec![AttrValue::Material(crate::scene::Material::Rubber)] };
        let s = p.simplify(&d);
        assert!(s.nodes().iter().all(|n| n.op != rubber));
        assert_eq!(words(&s, Op::Unique), Some("a large red rubber ball"));
        assert_eq!(words(&s, Op::Relate(Relation::Right)), Some("right"));
        let n = Program::apply(Op::Not, &[&p]).unwrap();
        assert_eq!(n.span(n.nodes().len() - 1), None);
        assert_eq!(words(&n, Op::Unique), Some("a large red rubber ball"));
        let sub = p.subprogram(p.nodes().iter().position(|n| n.op == Op::Unique).unwrap());
        assert_eq!(words(&sub, Op::Unique), Some("a large red rubber ball"));
        // a node list in any order: the spans move with the nodes
        let nodes = vec![
            Node { op: Op::Scene, inputs: [0, 0] },
            Node { op: Op::Filter(AttrValue::Color(crate::scene::Color::Red)), inputs: [0, 0] },
            Node { op: Op::Union, inputs: [1, 0] },
        ];
        let q = Program::from_spanned_nodes(nodes, vec![Some((0, 1)), Some((2, 3)), None]).unwrap();
        assert_eq!(q.to_string(), "union(scene | filter_color[red], scene)");
        assert_eq!((0..4).map(|i| q.span(i)).collect::<Vec<_>>(), [Some((0, 1)), Some((2, 3)), Some((0, 1)), None]);
    }

    #[test]
    fn json_programs_have_no_spans() {
        let p: Program = "scene | filter_shape[cube] | count".parse().unwrap();
        assert!(p.has_spans());
        let j = Program::from_clevr_json(&p.to_clevr_json().to_string()).unwrap();
        assert_eq!(j, p);
        assert!(!j.has_spans());
    }
}
