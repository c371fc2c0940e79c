//! The world's oracle: a scripted policy that follows a task's sketch
//! greedily, module by module.
//!
//! For the current module it plans, by a shortest-path search over the grid
//! from the agent, to a cell beside a target (the nearest cell holding the
//! raw material, or the workshop), then faces the target and uses it. The
//! search may pass through things it can clear on the way: raw materials
//! (collected, 2 steps), water while a bridge is held and stone while an
//! axe is held (costly, so taken only when needed: the treasure's ring).
//! A module ends when a step completes it ([`Module::completed_by`]); the
//! policy then goes on to the next. [`ModulePolicy`] runs one module alone,
//! which is also what a random-module baseline or a high level over a
//! scripted low level executes.
//!
//! ```
//! use hal::crafting::env::CraftEnv;
//! use hal::crafting::sketch::SketchPolicy;
//! use hal::crafting::CraftTask;
//! let task = CraftTask::named("gem").unwrap();
//! let mut env = CraftEnv::new(Some(task), 100);
//! env.reset(0);
//! let mut policy = SketchPolicy::new(task);
//! let mut reward = 0.0;
//! for _ in 0..100 {
//!     let step = env.step(policy.act(env.state()));
//!     policy.observe(&step.outcome);
//!     reward += step.reward;
//!     if step.terminated { break; }
//! }
//! assert_eq!(reward, 1.0);
//! ```

use super::{Action, CraftState, CraftTask, Kind, Module, StepOutcome, HEIGHT, WIDTH};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Follows one module (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModulePolicy {
    /// the module followed
    pub module: Module,
}

const MOVES: [Action; 4] = [Action::Down, Action::Up, Action::Left, Action::Right];

fn neighbour((x, y): (usize, usize), a: Action) -> Option<(usize, usize)> {
    let (dx, dy) = a.delta();
    let (nx, ny) = (x.checked_add_signed(dx)?, y.checked_add_signed(dy)?);
    (nx < WIDTH && ny < HEIGHT).then_some((nx, ny))
}

impl ModulePolicy {
    /// The cells this module acts on.
    fn targets(&self, s: &CraftState) -> Vec<(usize, usize)> {
        let kind = match self.module {
            Module::Get(k) => k,
            Module::Make(n) => Kind::workshop_kind(n).expect("a workshop"),
        };
        s.things().filter(|&(_, k)| k == kind).map(|(c, _)| c).collect()
    }

    /// The cost of stepping onto a cell and whether that uses a bridge;
    /// `None` where the agent cannot.
    fn cost(s: &CraftState, c: (usize, usize)) -> Option<(u32, bool)> {
        match s.at(c.0, c.1) {
            None => Some((1, false)),
            Some(k) if k.is_raw() => Some((3, false)),
            Some(Kind::Water) => Some((12, true)),
            Some(Kind::Stone) if s.held(Kind::Axe) > 0 => Some((12, false)),
            _ => None,
        }
    }

    /// The next action: use the target if faced, turn to it if beside it,
    /// else one step along the cheapest path to beside it (clearing what is
    /// in the way, crossing no more water than the bridges held). With no
    /// target reachable, `use` (which leaves a free cell as it is).
    pub fn act(&self, s: &CraftState) -> Action {
        self.towards(s).unwrap_or(Action::Use)
    }

    /// Whether some target can be reached from `s` by this policy's paths:
    /// over free cells and raw materials (collected on the way), water
    /// while bridges are held (one a cell) and stone while an axe is held.
    pub fn can_reach(&self, s: &CraftState) -> bool {
        self.towards(s).is_some()
    }

    /// [`Self::act`], `None` where no target is reachable.
    fn towards(&self, s: &CraftState) -> Option<Action> {
        let targets = self.targets(s);
        let beside = |c: (usize, usize)| MOVES.iter().find(|&&a| neighbour(c, a).is_some_and(|n| targets.contains(&n)));
        if let Some(&a) = beside(s.pos()) {
            return Some(if s.facing() == a && targets.contains(&s.faced()) { Action::Use } else { a });
        }
        // Dijkstra over (cell, bridges used) to the nearest cell beside a target
        const B: usize = 3;
        let bridges = (s.held(Kind::Bridge) as usize).min(B);
        let idx = |(x, y): (usize, usize), b: usize| (x * HEIGHT + y) * (B + 1) + b;
        let mut dist = [u32::MAX; WIDTH * HEIGHT * (B + 1)];
        let mut first = [None::<Action>; WIDTH * HEIGHT * (B + 1)];
        let mut heap = BinaryHeap::new();
        dist[idx(s.pos(), 0)] = 0;
        heap.push(Reverse((0u32, s.pos(), 0usize)));
        while let Some(Reverse((d, c, b))) = heap.pop() {
            if d > dist[idx(c, b)] {
                continue;
            }
            if c != s.pos() && beside(c).is_some() {
                let a = first[idx(c, b)].expect("a first move");
                let (nx, ny) = neighbour(s.pos(), a).expect("inside the grid");
                // onto a free cell: move; onto something to clear: face it, then use it
                return Some(if s.at(nx, ny).is_none() || s.facing() != a { a } else { Action::Use });
            }
            for a in MOVES {
                let Some(n) = neighbour(c, a) else { continue };
                let Some((w, bridge)) = Self::cost(s, n) else { continue };
                let nb = b + usize::from(bridge);
                if nb > bridges {
                    continue;
                }
                if d + w < dist[idx(n, nb)] {
                    dist[idx(n, nb)] = d + w;
                    first[idx(n, nb)] = Some(first[idx(c, b)].unwrap_or(a));
                    heap.push(Reverse((d + w, n, nb)));
                }
            }
        }
        None
    }
}

/// Follows a task's sketch, module after module (module docs).
#[derive(Debug, Clone)]
pub struct SketchPolicy {
    task: &'static CraftTask,
    next: usize,
}

impl SketchPolicy {
    /// A policy at the start of `task`'s sketch.
    pub fn new(task: &'static CraftTask) -> SketchPolicy {
        SketchPolicy { task, next: 0 }
    }
    /// The module being followed (`None` when the sketch is done).
    pub fn module(&self) -> Option<Module> {
        self.task.sketch.get(self.next).copied()
    }
    /// How many of the sketch's modules are still to be completed.
    pub fn remaining(&self) -> usize {
        self.task.sketch.len() - self.next
    }
    /// The next action.
    pub fn act(&self, s: &CraftState) -> Action {
        self.module().map_or(Action::Use, |module| ModulePolicy { module }.act(s))
    }
    /// Advances past the module when `out` completed it.
    pub fn observe(&mut self, out: &StepOutcome) {
        if self.module().is_some_and(|m| m.completed_by(out)) {
            self.next += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::env::CraftEnv;
    use super::super::TASKS;
    use super::*;

    /// Whether the scene as drawn walls off something the task needs: a
    /// workshop of its sketch, or (for gold and gem) every ring cell beside
    /// the treasure, out of reach of the agent through free cells and raw
    /// materials (checked without the planner).
    fn walled_off(s: &CraftState, task: &CraftTask) -> bool {
        let mut seen = [[false; HEIGHT]; WIDTH];
        let mut stack = vec![s.pos()];
        while let Some((x, y)) = stack.pop() {
            if std::mem::replace(&mut seen[x][y], true) {
                continue;
            }
            for a in MOVES {
                if let Some(n) = neighbour((x, y), a) {
                    if s.at(n.0, n.1).is_none_or(Kind::is_raw) && !seen[n.0][n.1] {
                        stack.push(n);
                    }
                }
            }
        }
        let reachable_beside =
            |c: (usize, usize)| MOVES.iter().any(|&a| neighbour(c, a).is_some_and(|n| seen[n.0][n.1]));
        let cells_of = |k: Kind| s.things().filter(move |&(_, x)| x == k).map(|(c, _)| c);
        task.sketch.iter().any(|m| match *m {
            Module::Make(n) => !cells_of(Kind::workshop_kind(n).unwrap()).any(reachable_beside),
            Module::Get(k) if k == Kind::Gold || k == Kind::Gem => !cells_of(k).any(|g| {
                MOVES
                    .iter()
                    .filter_map(|&a| neighbour(g, a))
                    .any(|r| s.at(r.0, r.1) != Some(Kind::Boundary) && reachable_beside(r))
            }),
            Module::Get(k) => !cells_of(k).any(reachable_beside),
        })
    }

    #[test]
    fn the_sketch_finishes_every_task_it_can_on_every_seed() {
        let (mut steps, mut walled) = (vec![], 0);
        for task in &TASKS {
            for seed in 0..300 {
                let mut env = CraftEnv::new(Some(task), 100);
                env.reset(seed);
                let scene = env.state().clone();
                let mut p = SketchPolicy::new(task);
                let mut done = None;
                for t in 0..100 {
                    let step = env.step(p.act(env.state()));
                    p.observe(&step.outcome);
                    if step.terminated {
                        assert_eq!(step.reward, 1.0);
                        done = Some(t + 1);
                        break;
                    }
                }
                match done {
                    Some(n) => {
                        assert!(!walled_off(&scene, task), "{} seed {seed}: done, yet walled off", task.name);
                        steps.push(n);
                    }
                    None if walled_off(&scene, task) => walled += 1,
                    None => panic!(
                        "{} seed {seed}: not done, at {:?}\n{}",
                        task.name,
                        p.module(),
                        env.state().render_text()
                    ),
                }
            }
        }
        let mean = steps.iter().sum::<usize>() as f64 / steps.len() as f64;
        assert!(mean < 50.0, "the oracle is slow: {mean} steps a task");
        // the reference's scenes wall a needed thing off now and then, not often
        assert!(walled * 100 <= 3000, "{walled} of 3000 scenes walled off");
        assert!(walled > 0, "no walled-off scene in 3000: the check above cannot fail");
    }

    #[test]
    fn every_module_alone_completes_in_a_scene_of_both_treasures() {
        for seed in 0..100 {
            let mut env = CraftEnv::new(None, 100);
            env.reset(seed);
            // tools first, so the treasure rings can be crossed (and a workshop walled in by water reached)
            env.state_mut().give(Kind::Bridge, 3);
            env.state_mut().give(Kind::Axe, 1);
            env.state_mut().give(Kind::Wood, 1);
            for module in Module::ALL {
                let p = ModulePolicy { module };
                let mut ok = false;
                for _ in 0..60 {
                    if module.completed_by(&env.step(p.act(env.state())).outcome) {
                        ok = true;
                        break;
                    }
                }
                assert!(ok, "seed {seed}: {module} not completed\n{}", env.state().render_text());
                env.state_mut().give(Kind::Wood, 1); // so that every workshop has something to fire
                env.state_mut().give(Kind::Grass, 1);
            }
        }
    }
}
