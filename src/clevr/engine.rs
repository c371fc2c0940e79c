//! A small, independent executor for CLEVR programs: the semantics of CLEVR's
//! `question_engine.py` (CLEVR v1.0 functions, `metadata.json`), written over
//! plain index lists and the scene's `relationships` table.
//!
//! It deliberately shares nothing with [`crate::program`]'s evaluators except
//! the attribute enums: the generated-question tests compare the two, so a
//! shared bug would hide. Sets are `u32` masks (bit i = object i), so a value
//! is `Copy` and the generator's search can keep every partial result cheaply;
//! `unique` on zero or several objects yields [`Val::Invalid`], which
//! propagates (execution stops there, as in the reference).

use crate::scene::{AttrValue, Attribute, Directions, Object, Relation, Relationships, Scene};
use std::fmt;

/// A CLEVR v1.0 function (CLEVR's `metadata.json`, without the template-only composites).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Func {
    /// `scene`
    Scene,
    /// `filter_<attr>[v]`
    Filter(AttrValue),
    /// `unique`
    Unique,
    /// `relate[r]`
    Relate(Relation),
    /// `union`
    Union,
    /// `intersect`
    Intersect,
    /// `count`
    Count,
    /// `exist`
    Exist,
    /// `query_<attr>`
    Query(Attribute),
    /// `same_<attr>`
    Same(Attribute),
    /// `equal_<attr>`
    Equal(Attribute),
    /// `equal_integer`
    EqualInteger,
    /// `less_than`
    LessThan,
    /// `greater_than`
    GreaterThan,
}

impl Func {
    /// CLEVR's function name.
    pub fn name(self) -> String {
        match self {
            Func::Scene => "scene".into(),
            Func::Filter(v) => format!("filter_{}", v.attribute()),
            Func::Unique => "unique".into(),
            Func::Relate(_) => "relate".into(),
            Func::Union => "union".into(),
            Func::Intersect => "intersect".into(),
            Func::Count => "count".into(),
            Func::Exist => "exist".into(),
            Func::Query(a) => format!("query_{a}"),
            Func::Same(a) => format!("same_{a}"),
            Func::Equal(a) => format!("equal_{a}"),
            Func::EqualInteger => "equal_integer".into(),
            Func::LessThan => "less_than".into(),
            Func::GreaterThan => "greater_than".into(),
        }
    }

    /// The value input (`red`, `left`), if the function takes one.
    pub fn value_input(self) -> Option<&'static str> {
        match self {
            Func::Filter(v) => Some(v.name()),
            Func::Relate(r) => Some(r.name()),
            _ => None,
        }
    }

    /// The function named `name` (no value input), if there is one.
    pub fn plain(name: &str) -> Option<Func> {
        let attr = |s: &str| s.parse::<Attribute>().ok();
        Some(match name {
            "scene" => Func::Scene,
            "unique" => Func::Unique,
            "union" => Func::Union,
            "intersect" => Func::Intersect,
            "count" => Func::Count,
            "exist" => Func::Exist,
            "equal_integer" => Func::EqualInteger,
            "less_than" => Func::LessThan,
            "greater_than" => Func::GreaterThan,
            _ => {
                if let Some(a) = name.strip_prefix("query_") {
                    Func::Query(attr(a)?)
                } else if let Some(a) = name.strip_prefix("same_") {
                    Func::Same(attr(a)?)
                } else if let Some(a) = name.strip_prefix("equal_") {
                    Func::Equal(attr(a)?)
                } else {
                    return None;
                }
            }
        })
    }
}

impl Func {
    /// Number of inputs.
    pub fn arity(self) -> usize {
        match self {
            Func::Scene => 0,
            Func::Union
            | Func::Intersect
            | Func::Equal(_)
            | Func::EqualInteger
            | Func::LessThan
            | Func::GreaterThan => 2,
            _ => 1,
        }
    }
}

/// The kind of a node's output, for checking programs read from JSON.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Set,
    Obj,
    Int,
    Bool,
    Attr(Attribute),
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Kind::Set => f.write_str("a set of objects"),
            Kind::Obj => f.write_str("an object"),
            Kind::Int => f.write_str("a number"),
            Kind::Bool => f.write_str("a truth value"),
            Kind::Attr(a) => write!(f, "a {a}"),
        }
    }
}

impl Func {
    /// The kinds of the inputs (`None`: any kind, as `equal_<attr>` compares
    /// values of its attribute) and of the output.
    fn kinds(self) -> (Kind, Kind) {
        match self {
            Func::Scene => (Kind::Set, Kind::Set),
            Func::Filter(_) | Func::Union | Func::Intersect => (Kind::Set, Kind::Set),
            Func::Unique => (Kind::Set, Kind::Obj),
            Func::Relate(_) | Func::Same(_) => (Kind::Obj, Kind::Set),
            Func::Count => (Kind::Set, Kind::Int),
            Func::Exist => (Kind::Set, Kind::Bool),
            Func::Query(a) => (Kind::Obj, Kind::Attr(a)),
            Func::Equal(a) => (Kind::Attr(a), Kind::Bool),
            Func::EqualInteger | Func::LessThan | Func::GreaterThan => (Kind::Int, Kind::Bool),
        }
    }
}

/// One node of a CLEVR program: a function and the indices of its input nodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Node {
    /// the function
    pub func: Func,
    slots: [usize; 2],
}

impl Node {
    /// A node of `func` reading `inputs` (earlier node indices, as many as its arity).
    pub fn new(func: Func, inputs: &[usize]) -> Node {
        assert_eq!(inputs.len(), func.arity(), "{} takes {} inputs", func.name(), func.arity());
        let mut slots = [0; 2];
        slots[..inputs.len()].copy_from_slice(inputs);
        Node { func, slots }
    }

    /// The input node indices.
    pub fn inputs(&self) -> &[usize] {
        &self.slots[..self.func.arity()]
    }
}

/// A CLEVR program as JSON nodes `{"function", "inputs", "value_inputs"}`, the
/// form of CLEVR's released question files.
pub fn program_json(nodes: &[Node]) -> serde_json::Value {
    serde_json::Value::Array(
        nodes
            .iter()
            .map(|n| {
                serde_json::json!({
                    "function": n.func.name(),
                    "inputs": n.inputs(),
                    "value_inputs": n.func.value_input().map(|v| vec![v]).unwrap_or_default(),
                })
            })
            .collect(),
    )
}

/// A CLEVR JSON program that this executor cannot read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error, miette::Diagnostic)]
#[error("CLEVR program, node {node}: {message}")]
#[diagnostic(code(hal::clevr::program))]
pub struct ProgramJsonError {
    /// index of the offending node (0 when the whole text is wrong)
    pub node: usize,
    /// what is wrong
    pub message: String,
}

/// Read a CLEVR JSON program (a list of `{"function"|"type", "inputs",
/// "value_inputs"|"side_inputs"}` nodes) into this executor's nodes, checking
/// that every input names an earlier node, arities match, and every input has
/// the kind its function takes (so that executing it cannot fail).
pub fn parse_program_json(text: &str) -> Result<Vec<Node>, ProgramJsonError> {
    let err = |node: usize, message: String| ProgramJsonError { node, message };
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| err(0, e.to_string()))?;
    let list = v.as_array().ok_or_else(|| err(0, "expected a JSON list of nodes".into()))?;
    let mut nodes = Vec::with_capacity(list.len());
    let mut kinds: Vec<Kind> = Vec::with_capacity(list.len());
    for (i, n) in list.iter().enumerate() {
        let name = n
            .get("function")
            .or_else(|| n.get("type"))
            .and_then(|f| f.as_str())
            .ok_or_else(|| err(i, "no `function` name".into()))?;
        let values: Vec<&str> = n
            .get("value_inputs")
            .or_else(|| n.get("side_inputs"))
            .and_then(|v| v.as_array())
            .map(|a| a.iter().filter_map(|x| x.as_str()).collect())
            .unwrap_or_default();
        let inputs: Vec<usize> = match n.get("inputs") {
            None => Vec::new(),
            Some(a) => a
                .as_array()
                .ok_or_else(|| err(i, "`inputs` is not a list".into()))?
                .iter()
                .map(|x| x.as_u64().map(|x| x as usize).ok_or_else(|| err(i, format!("bad input `{x}`"))))
                .collect::<Result<_, _>>()?,
        };
        let func = if let Some(a) = name.strip_prefix("filter_") {
            let attr: Attribute = a.parse().map_err(|_| err(i, format!("unknown function `{name}`")))?;
            let [v] = values.as_slice() else { return Err(err(i, format!("`{name}` needs one value input"))) };
            Func::Filter(AttrValue::parse_in(attr, v).map_err(|e| err(i, e.to_string()))?)
        } else if name == "relate" {
            let [v] = values.as_slice() else { return Err(err(i, "`relate` needs one value input".into())) };
            Func::Relate(v.parse().map_err(|e: crate::scene::UnknownValue| err(i, e.to_string()))?)
        } else {
            let f = Func::plain(name).ok_or_else(|| err(i, format!("unknown function `{name}`")))?;
            if !values.is_empty() {
                return Err(err(i, format!("`{name}` takes no value input")));
            }
            f
        };
        if inputs.len() != func.arity() {
            return Err(err(i, format!("`{name}` takes {} inputs, found {}", func.arity(), inputs.len())));
        }
        if let Some(&x) = inputs.iter().find(|&&x| x >= i) {
            return Err(err(i, format!("input {x} is not an earlier node")));
        }
        let (want, out) = func.kinds();
        for (k, &x) in inputs.iter().enumerate() {
            let got = kinds[x];
            if got != want {
                return Err(err(i, format!("`{name}` takes {want} as input {}, but node {x} gives {got}", k + 1)));
            }
        }
        kinds.push(out);
        nodes.push(Node::new(func, &inputs));
    }
    if nodes.is_empty() {
        return Err(err(0, "the program has no nodes".into()));
    }
    Ok(nodes)
}

/// The output of one node.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Val {
    /// a set of objects: bit i is object i
    Set(u32),
    /// one object index
    Obj(usize),
    /// a count
    Int(usize),
    /// a truth value
    Bool(bool),
    /// an attribute value
    Attr(AttrValue),
    /// no answer (`unique` met zero or several objects)
    Invalid,
}

/// A question's answer, as CLEVR writes it (`yes`/`no`, an integer, a value name).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Answer {
    /// `yes` / `no`
    Bool(bool),
    /// a count
    Int(usize),
    /// an attribute value
    Attr(AttrValue),
}

impl Answer {
    /// The answer of a terminal value, if it is one.
    pub fn from_val(v: &Val) -> Option<Answer> {
        match *v {
            Val::Bool(b) => Some(Answer::Bool(b)),
            Val::Int(n) => Some(Answer::Int(n)),
            Val::Attr(a) => Some(Answer::Attr(a)),
            _ => None,
        }
    }
}

impl fmt::Display for Answer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Answer::Bool(true) => f.write_str("yes"),
            Answer::Bool(false) => f.write_str("no"),
            Answer::Int(n) => write!(f, "{n}"),
            Answer::Attr(v) => f.write_str(v.name()),
        }
    }
}

/// CLEVR's `compute_all_relationships`: j is R of i iff dot(p_j − p_i, u_R) > `eps`,
/// with u_left, u_behind from `dirs` and right = −left, front = −behind.
pub fn clevr_relationships(objects: &[Object], dirs: &Directions, eps: f64) -> Relationships {
    let axes = [dirs.left, -dirs.left, dirs.behind, -dirs.behind];
    let mut lists: [Vec<Vec<usize>>; 4] = Default::default();
    for (k, u) in axes.iter().enumerate() {
        debug_assert_eq!(Relation::ALL[k].index(), k);
        for (i, a) in objects.iter().enumerate() {
            let related: Vec<usize> =
                (0..objects.len()).filter(|&j| j != i && (objects[j].position - a.position).dot(u) > eps).collect();
            lists[k].push(related);
        }
    }
    Relationships { lists }
}

/// The mask of a list of object indices.
pub fn mask(objects: &[usize]) -> u32 {
    objects.iter().fold(0, |m, &i| m | 1 << i)
}

/// The scene as the executor reads it: attributes and the relation table.
#[derive(Debug, Clone)]
pub struct SceneView<'s> {
    objects: &'s [Object],
    relationships: std::borrow::Cow<'s, Relationships>,
}

impl<'s> SceneView<'s> {
    /// A view of `scene`: its `relationships` table when given, else CLEVR's rule
    /// with margin 0.2 over the scene's (or CLEVR's default) camera directions.
    pub fn new(scene: &'s Scene) -> SceneView<'s> {
        let relationships = match &scene.relationships {
            Some(r) => std::borrow::Cow::Borrowed(r),
            None => {
                std::borrow::Cow::Owned(clevr_relationships(&scene.objects, &scene.directions.unwrap_or_default(), 0.2))
            }
        };
        SceneView { objects: &scene.objects, relationships }
    }

    /// Number of objects.
    pub fn len(&self) -> usize {
        self.objects.len()
    }

    /// Whether there are no objects.
    pub fn is_empty(&self) -> bool {
        self.objects.is_empty()
    }

    /// Object `i`'s value of attribute `a`.
    pub fn value(&self, i: usize, a: Attribute) -> AttrValue {
        self.objects[i].value(a)
    }

    /// The objects in relation `r` to object `i` (sorted).
    pub fn related(&self, r: Relation, i: usize) -> &[usize] {
        &self.relationships.lists[r.index()][i]
    }

    /// Run `nodes`; the outputs of every node up to the first invalid one
    /// (that one included), as the reference's `answer_question(all_outputs=True)`.
    /// Panics on an ill-typed program (the generator only builds typed ones).
    pub fn execute(&self, nodes: &[Node]) -> Vec<Val> {
        let mut out: Vec<Val> = Vec::with_capacity(nodes.len());
        self.execute_from(nodes, &mut out);
        out
    }

    /// Continue an execution: `out` holds the outputs of a prefix of `nodes`
    /// (none invalid); run the rest, stopping after an invalid output.
    pub fn execute_from(&self, nodes: &[Node], out: &mut Vec<Val>) {
        for n in &nodes[out.len()..] {
            let v = self.step(n, out);
            out.push(v);
            if v == Val::Invalid {
                break;
            }
        }
    }

    /// The set of all objects.
    pub fn all(&self) -> u32 {
        if self.len() >= 32 {
            u32::MAX
        } else {
            (1u32 << self.len()) - 1
        }
    }

    /// The answer of a program, or `None` when it has none.
    pub fn answer(&self, nodes: &[Node]) -> Option<Answer> {
        self.execute(nodes).last().and_then(Answer::from_val)
    }

    fn step(&self, n: &Node, out: &[Val]) -> Val {
        let input = |k: usize| out[n.inputs()[k]];
        let set = |k: usize| match input(k) {
            Val::Set(s) => s,
            v => panic!("{}: input {k} is {v:?}, not a set", n.func.name()),
        };
        let obj = |k: usize| match input(k) {
            Val::Obj(o) => o,
            v => panic!("{}: input {k} is {v:?}, not an object", n.func.name()),
        };
        let int = |k: usize| match input(k) {
            Val::Int(x) => x,
            v => panic!("{}: input {k} is {v:?}, not a number", n.func.name()),
        };
        let members = |s: u32| (0..self.len()).filter(move |&i| s >> i & 1 == 1);
        let collect = |it: &mut dyn Iterator<Item = usize>| it.fold(0u32, |m, i| m | 1 << i);
        match n.func {
            Func::Scene => Val::Set(self.all()),
            Func::Filter(v) => Val::Set(collect(&mut members(set(0)).filter(|&i| self.value(i, v.attribute()) == v))),
            Func::Unique => {
                let s = set(0);
                if s.count_ones() == 1 {
                    Val::Obj(s.trailing_zeros() as usize)
                } else {
                    Val::Invalid
                }
            }
            Func::Relate(r) => Val::Set(mask(self.related(r, obj(0)))),
            Func::Union | Func::Intersect => {
                let (a, b) = (set(0), set(1));
                let keep = |i: &usize| {
                    let (x, y) = (a >> i & 1 == 1, b >> i & 1 == 1);
                    if n.func == Func::Union {
                        x || y
                    } else {
                        x && y
                    }
                };
                Val::Set(collect(&mut (0..self.len()).filter(keep)))
            }
            Func::Count => Val::Int(members(set(0)).count()),
            Func::Exist => Val::Bool(members(set(0)).next().is_some()),
            Func::Query(a) => Val::Attr(self.value(obj(0), a)),
            Func::Same(a) => {
                let o = obj(0);
                let v = self.value(o, a);
                Val::Set(collect(&mut (0..self.len()).filter(|&j| j != o && self.value(j, a) == v)))
            }
            Func::Equal(_) => Val::Bool(input(0) == input(1)),
            Func::EqualInteger => Val::Bool(int(0) == int(1)),
            Func::LessThan => Val::Bool(int(0) < int(1)),
            Func::GreaterThan => Val::Bool(int(0) > int(1)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Color, Material, Shape, Size};
    use nalgebra::Point3;

    fn obj(color: Color, shape: Shape, x: f64, y: f64) -> Object {
        Object { color, shape, size: Size::Large, material: Material::Metal, position: Point3::new(x, y, 0.7) }
    }

    #[test]
    fn relationships_follow_the_dot_rule() {
        let objs = [obj(Color::Red, Shape::Cube, 0.0, 0.0), obj(Color::Blue, Shape::Sphere, -1.0, -1.0)];
        let r = clevr_relationships(&objs, &Directions::default(), 0.2);
        // (−1,−1)·left = 0.656 + 0.754 > 0.2: blue is left of red
        assert_eq!(r.lists[Relation::Left.index()], [vec![1], Vec::<usize>::new()]);
        assert_eq!(r.lists[Relation::Right.index()], [Vec::<usize>::new(), vec![0]]);
        // (−1,−1)·behind = 0.754 − 0.656 = 0.098 < 0.2: neither behind nor front
        assert_eq!(r.lists[Relation::Behind.index()], [Vec::<usize>::new(), vec![]]);
    }

    #[test]
    fn ill_typed_json_programs_are_refused() {
        let e = parse_program_json(
            r#"[{"function":"scene"},{"function":"count","inputs":[0]},{"function":"count","inputs":[1]}]"#,
        )
        .unwrap_err();
        assert_eq!(e.node, 2);
        assert_eq!(e.message, "`count` takes a set of objects as input 1, but node 1 gives a number");
        let e =
            parse_program_json(r#"[{"function":"scene"},{"function":"relate","inputs":[0],"value_inputs":["left"]}]"#)
                .unwrap_err();
        assert!(e.message.contains("takes an object"), "{}", e.message);
    }

    #[test]
    fn executes_and_invalidates() {
        let s = Scene::new(vec![
            obj(Color::Red, Shape::Cube, 0.0, 0.0),
            obj(Color::Blue, Shape::Sphere, -1.0, -1.0),
            obj(Color::Blue, Shape::Cube, 2.0, 0.0),
        ])
        .unwrap();
        let v = SceneView::new(&s);
        let n = |func, inputs: &[usize]| Node::new(func, inputs);
        let red_cube = [
            n(Func::Scene, &[]),
            n(Func::Filter(AttrValue::Color(Color::Red)), &[0]),
            n(Func::Unique, &[1]),
            n(Func::Relate(Relation::Left), &[2]),
            n(Func::Count, &[3]),
        ];
        assert_eq!(v.answer(&red_cube), Some(Answer::Int(1)));
        let blue = [n(Func::Scene, &[]), n(Func::Filter(AttrValue::Color(Color::Blue)), &[0]), n(Func::Unique, &[1])];
        assert_eq!(v.execute(&blue).last(), Some(&Val::Invalid));
        let same = [
            n(Func::Scene, &[]),
            n(Func::Filter(AttrValue::Shape(Shape::Sphere)), &[0]),
            n(Func::Unique, &[1]),
            n(Func::Same(Attribute::Color), &[2]),
            n(Func::Count, &[3]),
        ];
        assert_eq!(v.answer(&same), Some(Answer::Int(1)));
        assert_eq!(Answer::Bool(true).to_string(), "yes");
        let j = program_json(&red_cube);
        assert_eq!(parse_program_json(&j.to_string()).unwrap(), red_cube);
        let e = parse_program_json(r#"[{"function":"scene"},{"function":"filter_colour","inputs":[0]}]"#).unwrap_err();
        assert_eq!(e.node, 1);
        assert!(e.message.contains("unknown function"), "{e}");
        let e = parse_program_json(r#"[{"function":"scene","inputs":[0]}]"#).unwrap_err();
        assert!(e.message.contains("takes 0 inputs"), "{e}");
        assert_eq!(j[3]["function"], "relate");
        assert_eq!(j[3]["value_inputs"][0], "left");
        assert_eq!(j[1]["function"], "filter_color");
    }
}
