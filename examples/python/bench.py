"""Steps per second of the hal environments from Python, beside the Rust env's.

    python examples/python/bench.py            # the README's speed table (about a minute)
    python examples/python/bench.py --scale 0.1  # a quick look

For each configuration it times the same environment three ways, with uniformly
random actions drawn beforehand and a reset after every 100-step episode:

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


def single(backend: str, obs: str, steps: int):
    env = gym.make("hal/LowLevel-v0", backend=backend, obs=obs)
    actions = [int(a) for a in np.random.default_rng(0).integers(0, 40, size=steps)]
    made = time_env(env.step, lambda s: env.reset(seed=s), actions)
    raw = env.unwrapped
    itself = time_env(raw.step, lambda s: raw.reset(seed=s), actions)
    c = time.thread_time()
    rust_wall = _hal.bench_rust_low(backend, "standard", obs == "image", steps, 0)
    rust = (rust_wall, time.thread_time() - c)
    return made, itself, rust


def vector(n: int, steps: int, copy: bool, threads):
    venv = LowLevelVectorEnv(n, backend="kinematic", copy=copy, num_threads=threads)
    actions = np.random.default_rng(0).integers(0, 40, size=(steps, n))
    venv.reset(seed=0)
    w = time.perf_counter()
    for a in actions:
        venv.step(a)
    py = time.perf_counter() - w
    rust = venv.bench_rust(steps, 0)
    return py, rust, venv.num_threads


def rate(steps, seconds):
    return f"{steps / seconds:,.0f}"


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scale", type=float, default=1.0, help="multiply every step count (default 1)")
    p.add_argument("--copies", type=int, default=16, help="copies of the vector env (16)")
    p.add_argument("--threads", type=int, default=None, help="threads of the vector env (default: one per core)")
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
        n = max(200, int(steps * s))
        made, itself, rust = single(backend, obs, n)
        cols = []
        for wall, cpu in (made, itself, rust):
            cols.append(f"{rate(n, wall)} (CPU {rate(n, cpu)})")
        print(f"| single, {backend}, {obs} | {cols[0]} | {cols[1]} | {cols[2]} | "
              f"{made[0] / rust[0]:.2f} (CPU {made[1] / max(rust[1], 1e-9):.2f}) |")
    n = args.copies
    vsteps = max(100, int(20_000 * s))
    for copy in (True, False):
        py, rust, threads = vector(n, vsteps, copy, args.threads)
        total = n * vsteps
        print(f"| vector, {n} copies, kinematic, state, {threads} threads{'' if copy else ', copy=False'} | "
              f"{rate(total, py)} | — | {rate(total, rust)} | {py / rust:.2f} |")
    print()
    print("steps/s are environment steps (a vector step of n copies counts n); wall-clock, "
          "with the measuring thread's CPU time in brackets.")


if __name__ == "__main__":
    main()
