//! Hindsight instruction relabeling (HIR): paper Section 4.2, Algorithm 1
//! (the storage loop, lines 18–27) and Algorithm 3 (the future strategy 𝒮),
//! plus the unary relabeling of Appendix F.
//!
//! An episode is recorded as [`EpisodeStep`]s, each with the achieved set
//! V_t = U_t ∖ {g ∈ Ω(s_{t+1}) | Ψ(s_{t+1}, g) = 0}: the instructions that were
//! unsatisfied before the step and satisfied after it. Relabeling works on
//! these sets (docs/design.md §5.9), never on the flattened observations.
//!
//! For each step t, in this order:
//! 1. the tuple with its own goal and reward (always);
//! 2. one tuple per g′ ∈ V_t with reward 1 (Algorithm 1, lines 20–22; a g′
//!    equal to the original goal is stored again, as the algorithm reads);
//!    with `immediate_k` = k > 0, at most k of them, drawn without
//!    replacement when V_t holds more (the reference's image configuration
//!    keeps 3);
//! 3. the future strategy 𝒮(τ, t, K) (Algorithm 3): K times, a future step
//!    `f` is drawn uniformly among the later steps t+1 … T−1 whose achieved
//!    set is non-empty, g′ uniformly from V_f, reward γ^(f − t).
//!    Algorithm 3 draws `f` from all later steps and rejects empty sets; that
//!    is the same distribution, but our direct draw also terminates when no
//!    later step achieved anything (then 𝒮 returns nothing). The algorithm
//!    writes r′ = r·γ^(f−t) with r the relabeled reward at `f`, which is 1 for
//!    any g′ ∈ V_f;
//! 4. with unary relabeling on, one tuple per unary goal of the step
//!    (the name of a moved object) with reward 1.
//!
//! With relabeling off (the "no HIR" ablation) only (1) is stored. The
//! option `success_terminal` (off by default, as the reference) marks every
//! rewarded tuple terminal.
//! Relabeled tuples keep the step's `terminated` flag: termination in this
//! environment does not depend on the goal.
//!
//! ```
//! use hal::learn::hir::{EpisodeStep, Relabel, relabel};
//! use rand::SeedableRng;
//! let step = |achieved: Vec<u32>| EpisodeStep {
//!     state: vec![0.0], action: 0, goal: 9, reward: 0.0, next_state: vec![0.0],
//!     achieved, unary: vec![], terminated: false, truncated: false };
//! let episode = vec![step(vec![]), step(vec![4])];
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
//! let labels = relabel(&episode, 0, &Relabel { future_k: 1, ..Relabel::default() }, 0.9, &mut rng);
//! assert_eq!(labels.len(), 2); // the original, then goal 4 at reward 0.9 from the future
//! assert_eq!((labels[1].goal, labels[1].reward), (4, 0.9));
//! ```

use super::replay::{Label, ReplayError, StepStore};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// One recorded environment step of an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeStep {
    /// s_t
    pub state: Vec<f32>,
    /// a_t
    pub action: u32,
    /// the goal the agent was following
    pub goal: u32,
    /// r_t = Ψ(s_{t+1}, g) (the environment's reward)
    pub reward: f32,
    /// s_{t+1}
    pub next_state: Vec<f32>,
    /// V_t: meanings unsatisfied at s_t and satisfied at s_{t+1}
    pub achieved: Vec<u32>,
    /// unary goals (object names) of objects this step moved
    pub unary: Vec<u32>,
    /// s_{t+1} is terminal (no bootstrap)
    pub terminated: bool,
    /// the episode was cut after this step by its time limit (bootstrapped)
    pub truncated: bool,
}

/// Relabeling options (the `[hir]` table of a training config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Relabel {
    /// Relabel at all; `false` is the "no HIR" ablation (only original tuples).
    pub enabled: bool,
    /// K of the future strategy (Algorithm 3): future relabels per step; 0 turns it off. Count.
    pub future_k: usize,
    /// At most this many relabels a step from its own V_t, drawn without replacement (0: all of V_t). Count.
    pub immediate_k: usize,
    /// Unary relabeling (Appendix F): a reward-1 tuple per moved object's name.
    pub unary: bool,
    /// Mark every rewarded tuple (r > 0) terminal: reaching the instruction ends
    /// it (the environment then draws another), so its value is the reward itself
    /// and a future relabel's γ^(f−t) is its discounted return. Off = the reference,
    /// which always bootstraps (and clips the target to ±1/(1−γ)).
    pub success_terminal: bool,
}

impl Default for Relabel {
    fn default() -> Relabel {
        Relabel { enabled: true, future_k: 4, immediate_k: 0, unary: false, success_terminal: false }
    }
}

/// The labels (goal, reward, terminated) stored for step `t` of `episode`,
/// in the order of the module docs. `gamma` discounts the future strategy.
pub fn relabel(episode: &[EpisodeStep], t: usize, cfg: &Relabel, gamma: f32, rng: &mut ChaCha8Rng) -> Vec<Label> {
    if cfg.success_terminal {
        // applied to every label on return
        let mut labels = relabel(episode, t, &Relabel { success_terminal: false, ..cfg.clone() }, gamma, rng);
        labels.iter_mut().for_each(|l| l.terminated |= l.reward > 0.0);
        return labels;
    }
    let s = &episode[t];
    let terminated = s.terminated;
    let mut out = vec![Label { goal: s.goal, reward: s.reward, terminated }];
    if !cfg.enabled {
        return out;
    }
    if cfg.immediate_k == 0 || s.achieved.len() <= cfg.immediate_k {
        out.extend(s.achieved.iter().map(|&goal| Label { goal, reward: 1.0, terminated }));
    } else {
        let picks = rand::seq::index::sample(rng, s.achieved.len(), cfg.immediate_k);
        out.extend(picks.iter().map(|i| Label { goal: s.achieved[i], reward: 1.0, terminated }));
    }
    if cfg.future_k > 0 {
        let futures: Vec<usize> = (t + 1..episode.len()).filter(|&f| !episode[f].achieved.is_empty()).collect();
        if !futures.is_empty() {
            for _ in 0..cfg.future_k {
                let f = futures[rng.random_range(0..futures.len())];
                let v = &episode[f].achieved;
                let goal = v[rng.random_range(0..v.len())];
                out.push(Label { goal, reward: gamma.powi((f - t) as i32), terminated });
            }
        }
    }
    if cfg.unary {
        out.extend(s.unary.iter().map(|&goal| Label { goal, reward: 1.0, terminated }));
    }
    out
}

/// Store a finished episode in `buffer` with HIR (Algorithm 1, lines 18–27).
/// Returns the number of transitions added.
pub fn store_episode(
    buffer: &mut impl StepStore,
    episode: &[EpisodeStep],
    cfg: &Relabel,
    gamma: f32,
    rng: &mut ChaCha8Rng,
) -> Result<usize, ReplayError> {
    let mut n = 0;
    for t in 0..episode.len() {
        let labels = relabel(episode, t, cfg, gamma, rng);
        let s = &episode[t];
        n += buffer.push_step(&s.state, s.action, &s.next_state, s.truncated, &labels)?;
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::replay::ReplayBuffer;
    use rand::SeedableRng;

    fn step(t: usize, goal: u32, reward: f32, achieved: Vec<u32>, unary: Vec<u32>) -> EpisodeStep {
        EpisodeStep {
            state: vec![t as f32],
            action: t as u32,
            goal,
            reward,
            next_state: vec![t as f32 + 1.0],
            achieved,
            unary,
            terminated: false,
            truncated: t == 4,
        }
    }

    /// t=0: nothing achieved; t=1: achieves {7, 3} incl. its goal 3; t=2: nothing;
    /// t=3: achieves {5}; t=4: nothing.
    fn episode() -> Vec<EpisodeStep> {
        vec![
            step(0, 3, 0.0, vec![], vec![20]),
            step(1, 3, 1.0, vec![7, 3], vec![21]),
            step(2, 8, 0.0, vec![], vec![]),
            step(3, 8, 0.0, vec![5], vec![22, 23]),
            step(4, 8, 0.0, vec![], vec![]),
        ]
    }

    fn l(goal: u32, reward: f32) -> Label {
        Label { goal, reward, terminated: false }
    }

    #[test]
    fn at_most_immediate_k_relabels_from_a_steps_own_achieved_set() {
        let ep = vec![step(0, 3, 0.0, vec![10, 11, 12, 13, 14], vec![])];
        let cfg = Relabel { future_k: 0, immediate_k: 3, ..Relabel::default() };
        let mut seen = std::collections::BTreeSet::new();
        for seed in 0..50 {
            let labels = relabel(&ep, 0, &cfg, 0.9, &mut ChaCha8Rng::seed_from_u64(seed));
            let goals: Vec<u32> = labels[1..].iter().map(|l| l.goal).collect();
            assert_eq!(goals.len(), 3, "{goals:?}");
            let distinct: std::collections::BTreeSet<_> = goals.iter().collect();
            assert_eq!(distinct.len(), 3, "drawn without replacement: {goals:?}");
            assert!(goals.iter().all(|g| (10..15).contains(g)));
            seen.extend(goals);
        }
        assert_eq!(seen.len(), 5, "every member of V_t is drawn sometimes");
        // no more than V_t holds, and 0 keeps all
        let all = Relabel { immediate_k: 0, ..cfg.clone() };
        assert_eq!(relabel(&ep, 0, &all, 0.9, &mut ChaCha8Rng::seed_from_u64(0)).len(), 6);
        let many = Relabel { immediate_k: 9, ..cfg };
        assert_eq!(relabel(&ep, 0, &many, 0.9, &mut ChaCha8Rng::seed_from_u64(0)).len(), 6);
    }

    #[test]
    fn no_hir_stores_only_the_original() {
        let ep = episode();
        let cfg = Relabel { enabled: false, future_k: 4, unary: true, success_terminal: false, immediate_k: 0 };
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        for (t, s) in ep.iter().enumerate() {
            assert_eq!(relabel(&ep, t, &cfg, 0.9, &mut rng), vec![l(s.goal, s.reward)]);
        }
    }

    #[test]
    fn achieved_set_relabels_with_reward_one() {
        let ep = episode();
        let cfg = Relabel { enabled: true, future_k: 0, unary: false, success_terminal: false, immediate_k: 0 };
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        assert_eq!(relabel(&ep, 1, &cfg, 0.9, &mut rng), vec![l(3, 1.0), l(7, 1.0), l(3, 1.0)]);
        assert_eq!(relabel(&ep, 2, &cfg, 0.9, &mut rng), vec![l(8, 0.0)]);
        assert_eq!(relabel(&ep, 3, &cfg, 0.9, &mut rng), vec![l(8, 0.0), l(5, 1.0)]);
    }

    #[test]
    fn future_strategy_draws_only_later_non_empty_steps() {
        let ep = episode();
        let cfg = Relabel { enabled: true, future_k: 4, unary: false, success_terminal: false, immediate_k: 0 };
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let g = 0.9f32;
        // t = 2: the only later step with a non-empty set is 3 → four copies of (5, γ^1)
        assert_eq!(relabel(&ep, 2, &cfg, g, &mut rng), vec![l(8, 0.0), l(5, g), l(5, g), l(5, g), l(5, g)]);
        // t = 3, 4: nothing achieved later → no future tuples
        assert_eq!(relabel(&ep, 3, &cfg, g, &mut rng), vec![l(8, 0.0), l(5, 1.0)]);
        assert_eq!(relabel(&ep, 4, &cfg, g, &mut rng), vec![l(8, 0.0)]);
        // t = 0: futures are step 1 (goals 7 or 3, γ^1) and step 3 (goal 5, γ^3)
        let mut seen = std::collections::BTreeSet::new();
        for seed in 0..200 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let labels = relabel(&ep, 0, &cfg, g, &mut rng);
            assert_eq!(labels.len(), 5);
            assert_eq!(labels[0], l(3, 0.0));
            for x in &labels[1..] {
                let want = match x.goal {
                    7 | 3 => g,
                    5 => g * g * g,
                    other => panic!("goal {other} is not achieved after t=0"),
                };
                assert!((x.reward - want).abs() < 1e-7);
                seen.insert(x.goal);
            }
        }
        assert_eq!(seen.into_iter().collect::<Vec<_>>(), vec![3, 5, 7]);
    }

    #[test]
    fn success_terminal_marks_exactly_the_rewarded_tuples() {
        let ep = episode();
        let cfg = Relabel { success_terminal: true, ..Relabel::default() };
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let labels = relabel(&ep, 1, &cfg, 0.9, &mut rng);
        assert_eq!(labels.len(), 1 + 2 + 4);
        assert!(labels.iter().all(|l| l.terminated == (l.reward > 0.0)));
        assert_eq!(relabel(&ep, 4, &cfg, 0.9, &mut rng), vec![l(8, 0.0)]);
    }

    #[test]
    fn unary_relabeling_comes_last() {
        let ep = episode();
        let cfg = Relabel { enabled: true, future_k: 0, unary: true, success_terminal: false, immediate_k: 0 };
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        assert_eq!(relabel(&ep, 3, &cfg, 0.9, &mut rng), vec![l(8, 0.0), l(5, 1.0), l(22, 1.0), l(23, 1.0)]);
    }

    #[test]
    fn store_episode_puts_exactly_these_tuples_in_the_buffer() {
        let ep = episode();
        let cfg = Relabel::default();
        let mut buf = ReplayBuffer::new(1000, 1).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = store_episode(&mut buf, &ep, &cfg, 0.9, &mut rng).unwrap();
        // t0: 1 + 0 + 4; t1: 1 + 2 + 4; t2: 1 + 0 + 4; t3: 1 + 1; t4: 1
        assert_eq!(n, 5 + 7 + 5 + 2 + 1);
        assert_eq!(buf.len(), n);
        assert_eq!(buf.steps(), 5);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut i = 0;
        for t in 0..ep.len() {
            for label in relabel(&ep, t, &cfg, 0.9, &mut rng) {
                let tr = buf.get(i).unwrap();
                assert_eq!(tr.label, label);
                assert_eq!(tr.state, ep[t].state);
                assert_eq!(tr.next_state, ep[t].next_state);
                assert_eq!(tr.action, ep[t].action);
                assert_eq!(tr.truncated, t == 4);
                i += 1;
            }
        }
    }
}
