//! Program → canonical sentence. The sentence parses (with any lexicon that
//! uses `clevr`) back to the same program; programs outside the sentence
//! forms of the grammar are refused with the reason.

use crate::program::{Node, Op, Program};
use crate::scene::{AttrValue, Relation};

/// A program that no sentence of the grammar expresses.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("no sentence expresses this program: {0}")]
pub struct RenderError(pub String);

type R<T> = Result<T, RenderError>;

fn no<T>(why: impl Into<String>) -> R<T> {
    Err(RenderError(why.into()))
}

fn phrase(r: Relation) -> &'static str {
    match r {
        Relation::Left => "left of",
        Relation::Right => "right of",
        Relation::Behind => "behind",
        Relation::Front => "in front of",
    }
}

struct Ctx<'p> {
    p: &'p Program,
}

impl Ctx<'_> {
    fn node(&self, i: u16) -> Node {
        self.p.nodes()[i as usize]
    }

    /// Filters from `i` downward: (values in canonical order, base node).
    fn split_filters(&self, mut i: u16) -> R<(Vec<AttrValue>, u16)> {
        let mut vals = vec![];
        while let Op::Filter(v) = self.node(i).op {
            vals.push(v);
            i = self.node(i).inputs[0];
        }
        vals.reverse(); // innermost first = application order
        let mut seen = [false; 4];
        for v in &vals {
            let k = v.attribute().index();
            if seen[k] {
                return no(format!("two {} filters on one set", v.attribute()));
            }
            seen[k] = true;
        }
        let mut sorted = vals.clone();
        sorted.sort_by_key(|v| v.attribute().index());
        if sorted != vals {
            return no("filters out of canonical order (size, color, material, shape)");
        }
        Ok((vals, i))
    }

    fn words(vals: &[AttrValue], plural: bool) -> String {
        let mut out: Vec<&str> = vec![];
        let mut noun = "thing";
        for v in vals {
            match v {
                AttrValue::Shape(s) => noun = s.name(),
                v => out.push(v.name()),
            }
        }
        let mut s = out.join(" ");
        if !s.is_empty() {
            s.push(' ');
        }
        s.push_str(noun);
        if plural {
            s.push('s');
        }
        s
    }

    /// "the <np>" for an object node (must be `unique`).
    fn object(&self, i: u16) -> R<String> {
        let n = self.node(i);
        if n.op != Op::Unique {
            return no(format!("`{}` where a definite object is needed", n.op));
        }
        Ok(format!("the {}", self.np(n.inputs[0], false)?))
    }

    /// Whether the object node `i` is `unique` of a set with a post-modifier.
    fn anchor_is_modified(&self, i: u16) -> bool {
        let n = self.node(i);
        n.op == Op::Unique && self.split_filters(n.inputs[0]).is_ok_and(|(_, base)| self.node(base).op != Op::Scene)
    }

    /// A noun phrase for a set node, with its post-modifier.
    fn np(&self, i: u16, plural: bool) -> R<String> {
        let (vals, base) = self.split_filters(i)?;
        let head = Self::words(&vals, plural);
        let be = if plural { "are" } else { "is" };
        let post = self.post(base, be)?;
        Ok(match post {
            None => head,
            Some(p) => format!("{head} {p}"),
        })
    }

    /// The post-modifier text of a base set node (`None` for `scene`).
    fn post(&self, base: u16, be: &str) -> R<Option<String>> {
        let n = self.node(base);
        Ok(match n.op {
            Op::Scene => None,
            Op::Relate(r) => Some(format!("{} {}", phrase(r), self.object(n.inputs[0])?)),
            Op::Same(a) => Some(format!("that {be} the same {a} as {}", self.object(n.inputs[0])?)),
            Op::Intersect => {
                let (x, y) = (self.node(n.inputs[0]), self.node(n.inputs[1]));
                match (x.op, y.op) {
                    // "both R1 the X R3 the Z and R2 the Y" would attach "and R2 the Y"
                    // to the inner anchor: no sentence says it unambiguously.
                    (Op::Relate(_), Op::Relate(_)) if self.anchor_is_modified(x.inputs[0]) => {
                        return no("an intersection whose first anchor has its own restriction")
                    }
                    (Op::Relate(r1), Op::Relate(r2)) => Some(format!(
                        "that {be} both {} {} and {} {}",
                        phrase(r1),
                        self.object(x.inputs[0])?,
                        phrase(r2),
                        self.object(y.inputs[0])?
                    )),
                    _ => return no("an intersection of sets that are not both relations"),
                }
            }
            Op::Union => return no("a union outside a count"),
            op => return no(format!("`{op}` where a set is needed")),
        })
    }

    fn count_question(&self, set: u16) -> R<String> {
        let (vals, base) = self.split_filters(set)?;
        let head = Self::words(&vals, true);
        let n = self.node(base);
        Ok(match n.op {
            Op::Scene => format!("How many {head} are there?"),
            Op::Union => format!(
                "How many {head} are either {} or {}?",
                self.np(n.inputs[0], true)?,
                self.np(n.inputs[1], true)?
            ),
            Op::Same(a) => format!("How many {head} have the same {a} as {}?", self.object(n.inputs[0])?),
            _ => format!(
                "How many {head} are {}?",
                self.post(base, "are")?.expect("not scene").trim_start_matches("that are ")
            ),
        })
    }

    fn count_operand(&self, i: u16) -> R<String> {
        let n = self.node(i);
        if n.op != Op::Count {
            return no("a comparison of numbers that are not counts");
        }
        self.np(n.inputs[0], true)
    }

    fn goal(&self, i: u16) -> R<String> {
        let n = self.node(i);
        if let Op::Moved(r) = n.op {
            let o = self.node(n.inputs[0]);
            let (vals, base) = self.split_filters(o.inputs[0])?;
            if o.op != Op::Unique || self.node(base).op != Op::Scene {
                return no("a motion goal whose subject is not a plain noun phrase");
            }
            return Ok(format!("the {} is {} where it was", Self::words(&vals, false), phrase(r)));
        }
        if n.op != Op::Exist {
            return no(format!("`{}` cannot be said as a goal", n.op));
        }
        let (vals, base) = self.split_filters(n.inputs[0])?;
        let b = self.node(base);
        match b.op {
            Op::Relate(r) => {
                Ok(format!("the {} is {} {}", Self::words(&vals, false), phrase(r), self.object(b.inputs[0])?))
            }
            _ => no("a goal whose base is not a relation"),
        }
    }

    fn sentence(&self) -> R<String> {
        let root = (self.p.nodes().len() - 1) as u16;
        let n = self.node(root);
        let (a, b) = (n.inputs[0], n.inputs[1]);
        Ok(match n.op {
            Op::Exist => {
                let (_, base) = self.split_filters(a)?;
                if self.node(base).op == Op::Union {
                    return no("an existence question over a union");
                }
                format!("Are there any {}?", self.np(a, true)?)
            }
            Op::Count => self.count_question(a)?,
            Op::Query(at) => format!("What {at} is {}?", self.object(a)?),
            Op::Equal(at) => {
                let (x, y) = (self.node(a), self.node(b));
                if x.op != Op::Query(at) || y.op != Op::Query(at) {
                    return no("an equality of values that are not queries");
                }
                format!("Is {} the same {at} as {}?", self.object(x.inputs[0])?, self.object(y.inputs[0])?)
            }
            Op::EqualInteger => {
                format!("Are there the same number of {} and {}?", self.count_operand(a)?, self.count_operand(b)?)
            }
            Op::LessThan => format!("Are there fewer {} than {}?", self.count_operand(a)?, self.count_operand(b)?),
            Op::GreaterThan => format!("Are there more {} than {}?", self.count_operand(a)?, self.count_operand(b)?),
            Op::Moved(_) => capitalised(&self.goal(root)?),
            Op::And => {
                let mut goals = vec![];
                let mut stack = vec![root];
                while let Some(i) = stack.pop() {
                    let m = self.node(i);
                    if m.op == Op::And {
                        stack.push(m.inputs[1]);
                        stack.push(m.inputs[0]);
                    } else {
                        goals.push(self.goal(i)?);
                    }
                }
                // "and" is left-associative in the checker: and(and(g1, g2), g3)
                if !left_assoc(self.p, root) {
                    return no("a conjunction that is not left-nested");
                }
                capitalised(&goals.join(" and "))
            }
            op => return no(format!("`{op}` at the top")),
        })
    }
}

fn capitalised(s: &str) -> String {
    let mut c = s.chars();
    c.next().map(|f| f.to_uppercase().chain(c).collect()).unwrap_or_default()
}

fn left_assoc(p: &Program, mut i: u16) -> bool {
    loop {
        let n = p.nodes()[i as usize];
        if n.op != Op::And {
            return true;
        }
        if p.nodes()[n.inputs[1] as usize].op == Op::And {
            return false;
        }
        i = n.inputs[0];
    }
}

/// The deepest chain of operations other than `and` (goals joined by `and`
/// are rendered in a loop; everything else by recursion, one level per
/// noun phrase).
fn nesting(p: &Program) -> usize {
    let mut depth: Vec<usize> = Vec::with_capacity(p.nodes().len());
    for n in p.nodes() {
        let below = n.inputs().iter().map(|&i| depth[i as usize]).max().unwrap_or(0);
        depth.push(below + usize::from(n.op != Op::And));
    }
    depth.into_iter().max().unwrap_or(0)
}

/// The deepest [`nesting`] that [`render`] renders; a sentence of the grammar
/// holds at most [`super::MAX_NESTING`] nested noun phrases, each a few
/// operations deep.
const MAX_RENDER_DEPTH: usize = 8 * super::MAX_NESTING;

/// The canonical sentence of `p` (see the module docs).
///
/// ```
/// let p = hal::lang::parse("What color is the cylinder left of the red ball?").unwrap();
/// let text = hal::lang::render(&p).unwrap();
/// assert_eq!(text, "What color is the cylinder left of the red sphere?");
/// assert_eq!(hal::lang::parse(&text).unwrap(), p);
/// ```
pub fn render(p: &Program) -> Result<String, RenderError> {
    let depth = nesting(p);
    if depth > MAX_RENDER_DEPTH {
        return no(format!("nesting deeper than {MAX_RENDER_DEPTH} operations ({depth})"));
    }
    Ctx { p }.sentence()
}
