//! The compiled evaluator: many programs merged into one straight-line
//! bitset program.
//!
//! Programs added to a [`CompiledSet`] are hash-consed: a sub-program shared
//! by several instructions (`scene | filter_color[red] | filter_shape[sphere] | unique`
//! is the anchor of twelve standard statements) is computed once per scene.
//! Evaluation is one pass over a flat instruction array; every value is a
//! `u64` register (a set's bitmask, an object index, a count, a value index or
//! a truth value), with one sentinel for "no answer".
//!
//! ```
//! use hal::program::{CompiledSet, Program};
//! use hal::scene::{RelationGraph, RelationRule, Scene};
//! let scene = Scene::from_json(r#"{"objects":[{"color":"red","shape":"cube","size":"small","material":"metal","position":[0,0,0]}]}"#).unwrap();
//! let g = RelationGraph::new(&scene, &RelationRule::default());
//! let mut set = CompiledSet::new();
//! let a = set.add(&"scene | filter_shape[cube] | exist".parse::<Program>().unwrap());
//! let b = set.add(&"scene | filter_color[blue] | exist".parse::<Program>().unwrap());
//! let mut ev = set.evaluation();
//! set.run(&g, &mut ev);
//! assert!(ev.holds(a) && !ev.holds(b));
//! ```

use super::{Op, Program, Type, Value};
use crate::scene::graph::{attr_offset, value_slot};
use crate::scene::{AttrValue, Attribute, ObjSet, RelationGraph};
use std::collections::HashMap;

/// The register value meaning "no answer".
const NONE: u64 = u64::MAX;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Code {
    Scene,
    Filter(u8),
    Unique,
    Relate(u8),
    Same(u8),
    Union,
    Intersect,
    Count,
    Exist,
    Query(u8),
    Equal,
    Less,
    Greater,
    And,
    Or,
    Not,
    Moved(u8),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct Instr {
    code: Code,
    a: u32,
    b: u32,
}

/// Many programs compiled together (see the module docs).
#[derive(Debug, Clone, Default)]
pub struct CompiledSet {
    code: Vec<Instr>,
    /// instruction → its index, for sharing
    dedup: HashMap<Instr, u32>,
    roots: Vec<u32>,
    types: Vec<Type>,
}

/// Scratch registers and results of one evaluation; reuse it across scenes.
#[derive(Debug, Clone)]
pub struct Evaluation {
    regs: Vec<u64>,
    roots: Vec<u32>,
    types: Vec<Type>,
    truth: Vec<u64>,
}

impl Evaluation {
    /// Ψ of program `id`: its value is `true` (no answer counts as false).
    #[inline]
    pub fn holds(&self, id: usize) -> bool {
        self.truth[id / 64] >> (id % 64) & 1 == 1
    }

    /// Ψ of every program, as a bitset (program `id` is bit `id % 64` of word `id / 64`).
    pub fn truth_words(&self) -> &[u64] {
        &self.truth
    }

    /// The value of program `id` (`None` when it has no answer).
    pub fn value(&self, id: usize) -> Option<Value> {
        let r = self.regs[self.roots[id] as usize];
        if r == NONE {
            return None;
        }
        Some(match self.types[id] {
            Type::Objects => Value::Objects(ObjSet(r as u32)),
            Type::Object => Value::Object(r as usize),
            Type::Bool => Value::Bool(r == 1),
            Type::Int => Value::Int(r as u32),
            Type::Value(a) => Value::Attr(AttrValue::from_parts(a, r as usize).expect("valid index")),
        })
    }
}

impl CompiledSet {
    /// An empty set.
    pub fn new() -> CompiledSet {
        CompiledSet::default()
    }

    /// Number of programs added.
    pub fn len(&self) -> usize {
        self.roots.len()
    }

    /// Whether no program was added.
    pub fn is_empty(&self) -> bool {
        self.roots.is_empty()
    }

    /// Number of distinct instructions after sharing.
    pub fn instructions(&self) -> usize {
        self.code.len()
    }

    /// Add a program; returns its id (ids count up from 0).
    pub fn add(&mut self, p: &Program) -> usize {
        let mut map: Vec<u32> = Vec::with_capacity(p.nodes().len());
        for n in p.nodes() {
            let a = if n.op.arity() > 0 { map[n.inputs[0] as usize] } else { 0 };
            let b = if n.op.arity() > 1 { map[n.inputs[1] as usize] } else { 0 };
            let code = match n.op {
                Op::Scene => Code::Scene,
                Op::Filter(v) => Code::Filter(value_slot(v) as u8),
                Op::Unique => Code::Unique,
                Op::Relate(r) => Code::Relate(r.index() as u8),
                Op::Same(at) => Code::Same(at.index() as u8),
                Op::Union => Code::Union,
                Op::Intersect => Code::Intersect,
                Op::Count => Code::Count,
                Op::Exist => Code::Exist,
                Op::Query(at) => Code::Query(at.index() as u8),
                Op::Equal(_) | Op::EqualInteger => Code::Equal,
                Op::LessThan => Code::Less,
                Op::GreaterThan => Code::Greater,
                Op::And => Code::And,
                Op::Or => Code::Or,
                Op::Not => Code::Not,
                Op::Moved(r) => Code::Moved(r.index() as u8),
            };
            // Commutative ops share regardless of input order.
            let (a, b) = match code {
                Code::Union | Code::Intersect | Code::Equal | Code::And | Code::Or if b < a => (b, a),
                _ => (a, b),
            };
            let ins = Instr { code, a, b };
            let id = *self.dedup.entry(ins).or_insert_with(|| {
                self.code.push(ins);
                (self.code.len() - 1) as u32
            });
            map.push(id);
        }
        self.roots.push(*map.last().expect("programs are never empty"));
        self.types.push(p.output_type());
        self.roots.len() - 1
    }

    /// Fresh scratch space sized for this set.
    pub fn evaluation(&self) -> Evaluation {
        Evaluation {
            regs: vec![0; self.code.len()],
            roots: self.roots.clone(),
            types: self.types.clone(),
            truth: vec![0; self.roots.len().div_ceil(64)],
        }
    }

    /// Evaluate every program on `g`, writing values and Ψ into `ev`
    /// (which must come from [`Self::evaluation`] of this set, after the last `add`).
    pub fn run(&self, g: &RelationGraph, ev: &mut Evaluation) {
        if ev.regs.len() != self.code.len() || ev.roots.len() != self.roots.len() {
            *ev = self.evaluation();
        }
        let regs = &mut ev.regs[..];
        let all = ObjSet::first(g.n).0 as u64;
        for k in 0..self.code.len() {
            let ins = self.code[k];
            let a = if k > 0 { regs[ins.a as usize] } else { 0 };
            let b = if k > 0 { regs[ins.b as usize] } else { 0 };
            regs[k] = match ins.code {
                Code::Scene => all,
                Code::Filter(slot) => {
                    if a == NONE {
                        NONE
                    } else {
                        a & g.values[slot as usize].0 as u64
                    }
                }
                Code::Unique => {
                    if a != NONE && a.count_ones() == 1 {
                        a.trailing_zeros() as u64
                    } else {
                        NONE
                    }
                }
                Code::Relate(r) => {
                    if a == NONE {
                        NONE
                    } else {
                        g.rel[r as usize][a as usize].0 as u64
                    }
                }
                Code::Same(at) => {
                    if a == NONE {
                        NONE
                    } else {
                        let attr = Attribute::ALL[at as usize];
                        let v = g.attrs[a as usize][at as usize] as usize;
                        (g.values[attr_offset(attr) + v].0 as u64) & !(1u64 << a)
                    }
                }
                Code::Union | Code::Intersect | Code::Equal | Code::Less | Code::Greater | Code::And | Code::Or
                    if a == NONE || b == NONE =>
                {
                    NONE
                }
                Code::Union => a | b,
                Code::Intersect => a & b,
                Code::Equal => (a == b) as u64,
                Code::Less => (a < b) as u64,
                Code::Greater => (a > b) as u64,
                Code::And => a & b,
                Code::Or => a | b,
                Code::Count | Code::Exist | Code::Query(_) | Code::Not | Code::Moved(_) if a == NONE => NONE,
                Code::Count => a.count_ones() as u64,
                Code::Exist => (a != 0) as u64,
                Code::Query(at) => g.attrs[a as usize][at as usize] as u64,
                Code::Not => a ^ 1,
                Code::Moved(r) => match g.moved {
                    Some(m) => m[r as usize].contains(a as usize) as u64,
                    None => NONE,
                },
            };
        }
        for w in ev.truth.iter_mut() {
            *w = 0;
        }
        for (id, &r) in self.roots.iter().enumerate() {
            if regs[r as usize] == 1 && self.types[id] == Type::Bool {
                ev.truth[id / 64] |= 1 << (id % 64);
            }
        }
    }
}

impl Program {
    /// Evaluate through the compiled path (one program); equals [`Program::eval`]
    /// except that the failing `unique` is not located.
    pub fn eval_compiled(&self, g: &RelationGraph) -> Option<Value> {
        let mut s = CompiledSet::new();
        let id = s.add(self);
        let mut ev = s.evaluation();
        s.run(g, &mut ev);
        ev.value(id)
    }
}
