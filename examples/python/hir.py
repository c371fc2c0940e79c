"""Hindsight instruction relabeling (HIR) in Python, over ``info``'s V_t.

The paper's Algorithm 1 (lines 18-27) with the future strategy of Algorithm 3,
as ``hal::learn::hir`` implements it in Rust, written against the Gymnasium
environment's ``info``: for every step t of an episode, in this order,

1. the tuple with its own goal and reward;
2. one tuple per g' in V_t (``info["achieved"]``, the meanings that turned true
   in the step), reward 1;
3. K times, a later step f among those whose V_f is not empty, g' drawn from
   V_f, reward gamma^(f - t).

Run it to relabel random episodes and check the relabeled goals against the
supervisor (``hal.check``: every g' of V_t holds after step t)::

    python examples/python/hir.py --episodes 20
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import List

import gymnasium as gym
import numpy as np

import hal


@dataclass
class Step:
    """One recorded step: s_t, a_t, the goal and reward, s_{t+1}, V_t."""

    state: np.ndarray
    action: int
    goal: int
    reward: float
    next_state: np.ndarray
    achieved: List[int]
    terminated: bool


def relabel(episode: List[Step], rng: np.random.Generator, k: int = 4, gamma: float = 0.9):
    """Tuples ``(state, action, goal, reward, next_state, terminated)`` of one episode, with HIR."""
    out = []
    later = [i for i, s in enumerate(episode) if s.achieved]
    for t, s in enumerate(episode):
        out.append((s.state, s.action, s.goal, s.reward, s.next_state, s.terminated))
        for g in s.achieved:  # V_t: reached in this very step
            out.append((s.state, s.action, g, 1.0, s.next_state, s.terminated))
        future = [f for f in later if f > t]
        for _ in range(k if future else 0):  # the future strategy
            f = future[rng.integers(len(future))]
            g = episode[f].achieved[rng.integers(len(episode[f].achieved))]
            out.append((s.state, s.action, g, gamma ** (f - t), s.next_state, s.terminated))
    return out


def record_episode(env: gym.Env, seed: int, act) -> List[Step]:
    """One episode of ``act(obs) -> action``, as HIR's input."""
    obs, info = env.reset(seed=seed)
    steps = []
    while True:
        a = act(obs)
        nxt, r, term, trunc, info = env.step(a)
        # info["goal"]: the meaning this step was rewarded for (the goal of obs)
        steps.append(Step(obs["observation"], a, info["goal"], r, nxt["observation"], info["achieved"], term))
        obs = nxt
        if term or trunc:
            return steps


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--backend", default="kinematic")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    env = gym.make("hal/LowLevel-v0", backend=args.backend)
    rng = np.random.default_rng(args.seed)
    real = hindsight = rewarded_real = 0
    for e in range(args.episodes):
        episode = record_episode(env, args.seed + e, lambda obs: int(rng.integers(40)))
        tuples = relabel(episode, rng)
        real += len(episode)
        rewarded_real += sum(s.reward > 0 for s in episode)
        hindsight += sum(1 for t in tuples if t[3] > 0)
    # V_t is exact: replay one episode and check every achieved statement with the supervisor
    obs, _ = env.reset(seed=args.seed)
    checked = 0
    for _ in range(100):
        _, _, _, trunc, info = env.step(int(rng.integers(40)))
        for text in info["achieved_texts"]:
            assert hal.check(env.unwrapped.scene(), text), text
            checked += 1
        if trunc:
            break
    print(f"{args.episodes} random episodes, {real} steps: {rewarded_real} rewarded by their own goal, "
          f"{hindsight} rewarded tuples after relabeling ({hindsight / max(rewarded_real, 1):.0f}x); "
          f"{checked} achieved statements re-checked with hal.check, all hold")


if __name__ == "__main__":
    main()
