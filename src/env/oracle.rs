//! A scripted oracle for relation goals: the proof that every sampled
//! instruction is achievable (`tests/integration/world.rs`: `oracle_achieves_sampled_goals_on_rapier`), and the `--policy oracle` of
//! `hal rollout`.
//!
//! It understands the one-hop statements of the CLEVR-Robot families and
//! conjunctions of them — `exist(T ∩ relate[R](unique(A)))` in any of its
//! program shapes — as [`RelationGoal`]s: "some object matching `T` stands in
//! relation `R` to the only object matching `A`".
//!
//! Policy: lookahead on the real backend. For each action it pushes, reads
//! the result and takes the push back ([`World::restore`]); an action after
//! which the program holds wins, otherwise the one with the least potential;
//! when no single push lowers the potential (a local minimum, e.g. the target
//! blocked by the anchor), it looks two pushes ahead. Once the program
//! holds, it keeps it: of the pushes after which it still holds, the one that
//! moves the objects least (a push against a wall moves nothing). A goal no
//! push can meet (no unique anchor, no target besides it) gets no action at
//! once, without a search. The potential of a goal is the planar distance
//! from the nearest target object to the nearest point of a *slot*: points at 0.3–0.55 m from
//! the anchor within ±30° of `R`'s axis that lie on the table. When the anchor
//! is too close to the wall on `R`'s side for any slot point to exist, the
//! potential is 1 m plus how far the anchor must move away from that wall.
//! On the kinematic backend a decision costs 40 pushes (≈ 10 µs); on rapier
//! about 10 ms (and 40× that when it has to look two pushes ahead).
//!
//! [`Oracle::sparing_the_anchor`] makes a second oracle, for goals inside a
//! larger arrangement (a high-level task, [`crate::env::high::OraclePolicy`]):
//! of the pushes that help, it takes one of a target object before one of
//! the anchor, since moving the anchor moves all its other relations. On
//! object_sorting, naming the first unmet constraint at each high-level step
//! solves 29 of 40 episodes of 100 steps over it and none over the plain
//! oracle, which pushes whichever object is quickest (kinematic); on single
//! goals the plain oracle is the faster, 36.6 goals per rapier episode of
//! `hal rollout` against 29.4.

use crate::program::{Op, Program};
use crate::scene::{AttrValue, ObjSet, Relation, RelationGraph, RelationRule, Scene};
use crate::world::World;
use hal_physics::Backend;

/// "Some object matching `target` is `relation` of the only object matching `anchor`".
#[derive(Debug, Clone, PartialEq)]
pub struct RelationGoal {
    /// attribute values the target must have
    pub target: Vec<AttrValue>,
    /// the relation
    pub relation: Relation,
    /// attribute values of the anchor (it must match exactly one object)
    pub anchor: Vec<AttrValue>,
}

/// A set expression: filters, and at most one relation to a unique anchor.
#[derive(Debug, Clone, Default)]
struct SetDesc {
    filters: Vec<AttrValue>,
    relate: Option<(Relation, Vec<AttrValue>)>,
}

fn set_desc(p: &Program, i: usize) -> Option<SetDesc> {
    let node = p.nodes()[i];
    let input = |k: usize| node.inputs()[k] as usize;
    match node.op {
        Op::Scene => Some(SetDesc::default()),
        Op::Filter(v) => {
            let mut d = set_desc(p, input(0))?;
            d.filters.push(v);
            Some(d)
        }
        Op::Intersect => {
            let (a, b) = (set_desc(p, input(0))?, set_desc(p, input(1))?);
            if a.relate.is_some() && b.relate.is_some() {
                return None;
            }
            let mut d = SetDesc { filters: a.filters, relate: a.relate.or(b.relate) };
            d.filters.extend(b.filters);
            Some(d)
        }
        Op::Relate(r) => {
            let u = p.nodes()[input(0)];
            if u.op != Op::Unique {
                return None;
            }
            let anchor = set_desc(p, u.inputs()[0] as usize)?;
            if anchor.relate.is_some() {
                return None;
            }
            Some(SetDesc { filters: Vec::new(), relate: Some((r, anchor.filters)) })
        }
        _ => None,
    }
}

/// The relation goals of the conjunction rooted at node `i`, in text order.
/// Iterative (an explicit stack), so a conjunction of any length is safe.
fn goals_at(p: &Program, i: usize, out: &mut Vec<RelationGoal>) -> Option<()> {
    let mut stack = vec![i];
    while let Some(i) = stack.pop() {
        let node = p.nodes()[i];
        match node.op {
            Op::And => {
                // the left operand first: push it last
                stack.push(node.inputs()[1] as usize);
                stack.push(node.inputs()[0] as usize);
            }
            Op::Exist => {
                let d = set_desc(p, node.inputs()[0] as usize)?;
                let (relation, anchor) = d.relate?;
                out.push(RelationGoal { target: d.filters, relation, anchor });
            }
            _ => return None,
        }
    }
    Some(())
}

impl RelationGoal {
    /// The relation goals whose conjunction `program` is, or `None` when the
    /// program is not of that form.
    pub fn from_program(program: &Program) -> Option<Vec<RelationGoal>> {
        let mut out = Vec::new();
        goals_at(program, program.nodes().len() - 1, &mut out)?;
        Some(out)
    }

    fn matching(values: &[AttrValue], g: &RelationGraph) -> ObjSet {
        values.iter().fold(g.all(), |s, &v| s & g.with_value(v))
    }

    /// The potential (m) of this goal in `scene` (0 is not reached: holding
    /// is decided by Ψ, see the module docs); `None` when no object could
    /// ever satisfy it (no unique anchor, or no target besides the anchor).
    pub fn potential(&self, scene: &Scene, g: &RelationGraph, rule: &RelationRule) -> Option<f64> {
        let anchor = Self::matching(&self.anchor, g).only()?;
        let targets = Self::matching(&self.target, g).without(anchor);
        if targets.is_empty() {
            return None;
        }
        let (near, far) = match *rule {
            RelationRule::Cone { max_dist, .. } => (0.3f64.min(max_dist * 0.45), 0.55f64.min(max_dist * 0.8)),
            RelationRule::Clevr { margin } => (margin + 0.1, margin + 0.35),
        };
        let a = scene.objects[anchor].position;
        let (ux, uy) = axis(self.relation);
        // the table region where an object centre can be (reference walls, ball clearance)
        let (x0, x1, y0, y1) = (-0.47, 0.47, -0.17, 0.57);
        let inside = |x: f64, y: f64| (x0..=x1).contains(&x) && (y0..=y1).contains(&y);
        let mut slots = [(0.0, 0.0); 24];
        let mut n = 0;
        for ri in 0..4 {
            let r = near + (far - near) * ri as f64 / 3.0;
            for ai in 0..6 {
                let t = (-30.0 + 12.0 * ai as f64).to_radians();
                let (c, s) = (t.cos(), t.sin());
                let (dx, dy) = (r * (c * ux - s * uy), r * (s * ux + c * uy));
                if inside(a.x + dx, a.y + dy) {
                    slots[n] = (a.x + dx, a.y + dy);
                    n += 1;
                }
            }
        }
        if n == 0 {
            // the anchor must first move away from the wall on the relation's side
            let (tx, ty) = (a.x + near * ux, a.y + near * uy);
            let deficit = (x0 - tx).max(0.0) + (tx - x1).max(0.0) + (y0 - ty).max(0.0) + (ty - y1).max(0.0);
            return Some(1.0 + deficit);
        }
        targets
            .iter()
            .map(|j| {
                let p = scene.objects[j].position;
                slots[..n].iter().map(|&(x, y)| ((p.x - x).powi(2) + (p.y - y).powi(2)).sqrt()).fold(f64::MAX, f64::min)
            })
            .reduce(f64::min)
    }
}

/// The unit axis of a relation in the table plane (left −x, right +x, behind −y, front +y).
pub fn axis(r: Relation) -> (f64, f64) {
    match r {
        Relation::Left => (-1.0, 0.0),
        Relation::Right => (1.0, 0.0),
        Relation::Behind => (0.0, -1.0),
        Relation::Front => (0.0, 1.0),
    }
}

/// The scripted oracle. See the module docs.
#[derive(Debug, Clone, Default)]
pub struct Oracle {
    rule: RelationRule,
    spare_anchor: bool,
}

impl Oracle {
    /// An oracle judging relations by `rule` (the supervisor's).
    pub fn new(rule: RelationRule) -> Oracle {
        Oracle { rule, spare_anchor: false }
    }

    /// This oracle, pushing a target before the anchor where both help (module docs).
    pub fn sparing_the_anchor(self) -> Oracle {
        Oracle { spare_anchor: true, ..self }
    }

    /// The best action for `program` in `world`'s current state, or `None`
    /// when the program is not a conjunction of relation goals or one of its
    /// goals can never be met (no unique anchor, no target besides it: no
    /// push changes that). Where the program holds, the push that keeps it
    /// holding and moves the objects least, found one push ahead. The world
    /// is left exactly as it was (positions restored, at rest).
    pub fn choose<B: Backend>(&self, world: &mut World<B>, program: &Program) -> Option<usize> {
        let goals = RelationGoal::from_program(program)?;
        let parts: Vec<Program> = goals.iter().map(goal_program).collect();
        let score_in = |scene: &Scene, g: &RelationGraph| {
            if program.holds(g) {
                return -1.0;
            }
            goals
                .iter()
                .zip(&parts)
                .filter(|(_, part)| !part.holds(g))
                .map(|(goal, _)| goal.potential(scene, g, &self.rule).unwrap_or(10.0))
                .sum::<f64>()
        };
        let score = |world: &World<B>| score_in(world.scene(), &RelationGraph::new(world.scene(), &self.rule));
        let g = RelationGraph::new(world.scene(), &self.rule);
        // a goal no push can ever meet (no unique anchor, no target): no action is better
        if goals.iter().any(|goal| goal.potential(world.scene(), &g, &self.rule).is_none()) {
            return None;
        }
        // the anchors, which stay put where a push of another object does as well (sparing_the_anchor)
        let anchors: Vec<usize> = if self.spare_anchor {
            goals.iter().filter_map(|goal| RelationGoal::matching(&goal.anchor, &g).only()).collect()
        } else {
            Vec::new()
        };
        let now = score_in(world.scene(), &g);
        let start = world.positions();
        let n = world.num_actions();
        // one step ahead; where the program holds, the push that keeps it
        // holding and moves the objects least (the others' relations with it)
        let holds = now < 0.0;
        let moved = |world: &World<B>| -> f64 {
            world.positions().iter().zip(&start).map(|(p, q)| (p.x - q.x).hypot(p.y - q.y)).sum()
        };
        let mut best = (f64::MAX, 0);
        let mut best_free = (f64::MAX, 0);
        let mut keep = (f64::MAX, None);
        for a in 0..n {
            if let Ok(out) = world.step(a) {
                let s = score(world);
                if s < best.0 {
                    best = (s, a);
                }
                if s < best_free.0 && !out.object.is_some_and(|o| anchors.contains(&o)) {
                    best_free = (s, a);
                }
                if holds && s < 0.0 {
                    let m = moved(world);
                    if m < keep.0 {
                        keep = (m, Some(a));
                    }
                }
                world.restore(&start).expect("restoring the start positions");
            }
        }
        if let (_, Some(a)) = keep {
            return Some(a);
        }
        if best_free.0 < now - 1e-3 {
            return Some(best_free.1);
        }
        if best.0 < now - 1e-3 {
            return Some(best.1);
        }
        // stuck in a local minimum: two steps ahead
        let mut best2 = (f64::MAX, best.1);
        for a in 0..n {
            if world.step(a).is_err() {
                continue;
            }
            let middle = world.positions();
            for b in 0..n {
                if world.step(b).is_ok() {
                    let s = score(world);
                    if s < best2.0 {
                        best2 = (s, a);
                    }
                    world.restore(&middle).expect("restoring the middle positions");
                }
            }
            world.restore(&start).expect("restoring the start positions");
        }
        Some(best2.1)
    }
}

/// The program of one relation goal: exist(T ∩ relate[R](unique(A))).
pub fn goal_program(goal: &RelationGoal) -> Program {
    let filtered = |values: &[AttrValue]| {
        values.iter().fold(Program::apply(Op::Scene, &[]).expect("scene"), |p, &v| {
            Program::apply(Op::Filter(v), &[&p]).expect("filter of a set")
        })
    };
    let anchor = Program::apply(Op::Unique, &[&filtered(&goal.anchor)]).expect("unique of a set");
    let related = Program::apply(Op::Relate(goal.relation), &[&anchor]).expect("relate of an object");
    let target = goal.target.iter().fold(related, |p, &v| Program::apply(Op::Filter(v), &[&p]).expect("filter"));
    Program::apply(Op::Exist, &[&target]).expect("exist of a set")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Color;

    #[test]
    fn a_long_conjunction_is_read_without_recursion() {
        let goal = RelationGoal {
            target: vec![AttrValue::Color(Color::Blue)],
            relation: Relation::Left,
            anchor: vec![AttrValue::Color(Color::Red)],
        };
        let one = goal_program(&goal);
        // 4,000 conjuncts, nested to the left as the parser builds "A and B and …"
        let mut p = one.clone();
        for _ in 1..4000 {
            p = Program::apply(Op::And, &[&p, &one]).unwrap();
        }
        let goals = RelationGoal::from_program(&p).unwrap();
        assert_eq!(goals.len(), 4000);
        assert!(goals.iter().all(|g| *g == goal));
    }
}
