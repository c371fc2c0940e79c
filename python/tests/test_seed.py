"""Same seed, same rollout: the Python environments against the Rust ones.

Two references, both produced outside the Python environment's code:
- the Rust `LowLevelEnv` built by `hal._hal._reference_rollout` straight from
  the library's API (World::new, the shipped family, Supervisor, LowLevelEnv);
- the CLI: `hal rollout --policy oracle --csv DIR` writes every step's goal
  text, reward and |V_t|; the Python environment, driven by the oracle
  through `reset(seed=…)` and `step()`, must write the same table.
"""

import csv
import subprocess

import gymnasium as gym
import numpy as np
import pytest

import hal
from hal.vector import LowLevelVectorEnv


@pytest.mark.parametrize("backend", ["kinematic", "rapier"])
@pytest.mark.parametrize("setting", ["standard", "diverse"])
def test_same_seed_same_rollout_as_the_rust_env(backend, setting):
    seed = 11
    rng = np.random.default_rng(5)
    actions = [int(a) for a in rng.integers(0, 40, size=100 if backend == "kinematic" else 30)]
    ref = hal._hal._reference_rollout(backend, setting, seed, actions)

    env = gym.make("hal/LowLevel-v0", backend=backend, setting=setting)
    obs, _ = env.reset(seed=seed)
    assert obs["observation"].ravel().tolist() == ref["initial_state"]
    for t, a in enumerate(actions):
        assert obs["text"] == ref["goal_texts"][t], t
        obs, reward, terminated, truncated, info = env.step(a)
        assert reward == ref["rewards"][t], t
        assert truncated == ref["truncated"][t] and not terminated
        assert info["achieved_texts"] == ref["achieved_texts"][t], t
        assert obs["observation"].ravel().tolist() == ref["states"][t], t  # bit for bit
    assert sum(ref["rewards"]) >= 0 and any(ref["achieved_texts"])


def test_the_reference_differs_across_seeds():
    """The check above can fail: another seed gives another rollout."""
    a = hal._hal._reference_rollout("kinematic", "standard", 1, [0, 8, 16])
    b = hal._hal._reference_rollout("kinematic", "standard", 2, [0, 8, 16])
    assert a["initial_state"] != b["initial_state"]


def test_reset_without_seed_continues_the_seeded_sequence():
    e1, e2 = (gym.make("hal/LowLevel-v0", backend="kinematic") for _ in range(2))
    e1.reset(seed=4)
    e2.reset(seed=4)
    o1, _ = e1.reset()
    o2, _ = e2.reset()
    assert np.array_equal(o1["observation"], o2["observation"]) and o1["text"] == o2["text"]


@pytest.mark.parametrize("backend", ["kinematic", "rapier"])
def test_same_rollout_as_the_cli(cli, tmp_path, backend):
    seed, steps = 7, 100 if backend == "kinematic" else 25
    subprocess.run(
        [cli, "rollout", "--backend", backend, "--policy", "oracle", "--episodes", "1", "--seed", str(seed),
         "--steps", str(steps), "--csv", str(tmp_path)],
        check=True, capture_output=True,
    )
    with open(tmp_path / "steps.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == steps

    env = gym.make("hal/LowLevel-v0", backend=backend, max_steps=steps)
    obs, _ = env.reset(seed=seed)
    goals = 0
    for row in rows:
        assert obs["text"] == row["instruction"]
        obs, reward, _, truncated, info = env.step(env.unwrapped.oracle_action())
        assert reward == float(row["reward"])
        assert len(info["achieved"]) == int(row["achieved"])
        goals = info["goals_reached"]
    assert truncated and goals == sum(float(r["reward"]) for r in rows)


def test_vector_copies_are_the_single_env_with_seed_plus_i():
    n, seed = 4, 20
    venv = LowLevelVectorEnv(n, backend="kinematic", num_threads=2)
    obs, info = venv.reset(seed=seed)
    singles = [gym.make("hal/LowLevel-v0", backend="kinematic") for _ in range(n)]
    sobs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    for i in range(n):
        assert np.array_equal(obs["observation"][i], sobs[i]["observation"])
        assert np.array_equal(obs["instruction"][i], sobs[i]["instruction"])
    rng = np.random.default_rng(0)
    for t in range(150):  # past the end of the first episode: autoreset
        actions = rng.integers(0, 40, size=n)
        obs, reward, term, trunc, info = venv.step(actions)
        if t < 100:
            for i, e in enumerate(singles):
                o, r, te, tr, inf = e.step(int(actions[i]))
                assert np.array_equal(obs["observation"][i], o["observation"])
                assert np.array_equal(obs["instruction"][i], o["instruction"])
                assert reward[i] == r and trunc[i] == tr and term[i] == te
                assert sorted(np.flatnonzero(info["achieved"][i]).tolist()) == sorted(inf["achieved"])
                assert info["goals_reached"][i] == inf["goals_reached"]
        if t == 99:
            assert trunc.all()
        if t == 100:  # the next step reset every copy, ignoring the actions
            assert not trunc.any() and (reward == 0).all() and (info["t"] == 0).all()
