//! The reference evaluator: a direct tree walk over a [`RelationGraph`],
//! written for obviousness; [`super::CompiledSet`] is the fast path and is
//! tested against this one.

use super::{Op, Program};
use crate::scene::{AttrValue, ObjSet, RelationGraph};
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

/// Why a program has no answer on a scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum EvalError {
    /// `unique` met a set that does not have exactly one member
    #[error("`unique` (node {node}) needs exactly one object, but {matches} match")]
    NotUnique {
        /// index of the `unique` node
        node: usize,
        /// how many objects matched
        matches: usize,
    },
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
                return Err(EvalError::NotUnique { node: i, matches: m.len() });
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
    })
}
