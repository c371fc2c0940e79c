"""Steps per second of the hal environments from Python, beside the Rust env's.

    python examples/python/bench.py            # the README's speed table (about a minute)
    python examples/python/bench.py --scale 0.1  # a quick look

For each configuration it times the same environment three ways, in interleaved
rounds (the median is printed), with uniformly random actions drawn beforehand
and a reset after every 100-step episode:

- ``gym.make``: through Gymnasium's wrappers (what ``gym.make`` returns);
- ``env``: the environment class itself (``env.unwrapped``);
- ``Rust``: the same Rust environment stepped in a Rust loop, no Python at all
  (``hal._hal.bench_rust_low``; for the vector env, ``bench_rust``, the same
  threaded step as from Python).

``overhead`` is the Python boundary's cost: the time of a step through
``gym.make`` over the time of a Rust step. Both wall-clock and the measuring
thread's CPU time are printed for the single environments; on a machine shared
with other jobs the CPU figure is the steadier one. The vector env uses several
threads, so only wall-clock is meaningful for it.
"""

from __future__ import annotations

import argparse
import platform
import time

import gymnasium as gym
import numpy as np

import hal  # noqa: F401  (registers the environments)
from hal import _hal
from hal.vector import LowLevelVectorEnv


def time_env(step, reset, actions):
    """Seconds (wall, thread CPU) for len(actions) steps with resets."""
    reset(0)
    episode = 0
    w, c = time.perf_counter(), time.thread_time()
    for a in actions:
        _, _, term, trunc, _ = step(a)
        if term or trunc:
            episode += 1
            reset(episode)
    return time.perf_counter() - w, time.thread_time() - c


def single(backend: str, obs: str, steps: int, rounds: int):
    """Median (wall, CPU) seconds per step of the three ways, measured in
    interleaved rounds, so that a change in the machine's load hits all three."""
    env = gym.make("hal/LowLevel-v0", backend=backend, obs=obs)
    raw = env.unwrapped
    per = max(100, steps // rounds)
    actions = [int(a) for a in np.random.default_rng(0).integers(0, 40, size=per)]
    made, itself, rust = [], [], []
    for _ in range(rounds):
        made.append(time_env(env.step, lambda s: env.reset(seed=s), actions))
        itself.append(time_env(raw.step, lambda s: raw.reset(seed=s), actions))
        rust.append(_hal.bench_rust_low(backend, "standard", obs == "image", per, 0))
    med = lambda xs: tuple(float(np.median([x[i] for x in xs])) / per for i in (0, 1))  # noqa: E731
    return med(made), med(itself), med(rust)


def vector(n: int, steps: int, copy: bool, threads, rounds: int):
    """Median wall seconds per vector step from Python and in Rust (interleaved rounds)."""
    venv = LowLevelVectorEnv(n, backend="kinematic", copy=copy, num_threads=threads)
    per = max(50, steps // rounds)
    actions = np.random.default_rng(0).integers(0, 40, size=(per, n))
    py, rust = [], []
    for _ in range(rounds):
        venv.reset(seed=0)
        w = time.perf_counter()
        for a in actions:
            venv.step(a)
        py.append((time.perf_counter() - w) / per)
        rust.append(venv.bench_rust(per, 0) / per)
    return float(np.median(py)), float(np.median(rust)), venv.num_threads


def rate(seconds_per_step):
    return f"{1 / seconds_per_step:,.0f}"


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scale", type=float, default=1.0, help="multiply every step count (default 1)")
    p.add_argument("--copies", type=int, default=16, help="copies of the vector env (16)")
    p.add_argument("--threads", type=int, default=None, help="threads of the vector env (default: one per core)")
    p.add_argument("--rounds", type=int, default=7, help="interleaved rounds per figure; the median is printed (7)")
    args = p.parse_args()
    s = args.scale

    print(f"# hal environments from Python: {platform.python_implementation()} {platform.python_version()}, "
          f"gymnasium {gym.__version__}, numpy {np.__version__}, {time.strftime('%Y-%m-%d')}")
    print()
    print("| environment | gym.make steps/s | env steps/s | Rust steps/s | overhead (gym.make / Rust step time) |")
    print("|---|---|---|---|---|")
    for backend, obs, steps in [
        ("kinematic", "state", 200_000),
        ("kinematic", "image", 20_000),
        ("rapier", "state", 6_000),
        ("rapier", "image", 4_000),
    ]:
        made, itself, rust = single(backend, obs, max(200, int(steps * s)), args.rounds)
        cols = [f"{rate(wall)} (CPU {rate(cpu)})" for wall, cpu in (made, itself, rust)]
        print(f"| single, {backend}, {obs} | {cols[0]} | {cols[1]} | {cols[2]} | "
              f"{made[0] / rust[0]:.2f} (CPU {made[1] / rust[1]:.2f}) |", flush=True)
    n = args.copies
    for copy in (True, False):
        py, rust, threads = vector(n, max(100, int(20_000 * s)), copy, args.threads, args.rounds)
        print(f"| vector, {n} copies, kinematic, state, {threads} threads{'' if copy else ', copy=False'} | "
              f"{rate(py / n)} | — | {rate(rust / n)} | {py / rust:.2f} |", flush=True)
    print()
    print(f"steps/s are environment steps (a vector step of n copies counts n), the median of {args.rounds} "
          "interleaved rounds; wall-clock, with the measuring thread's CPU time in brackets.")


if __name__ == "__main__":
    main()
