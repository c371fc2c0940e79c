"""The native vector environment."""

import gymnasium as gym
import numpy as np
import pytest

import hal
from hal.vector import LowLevelVectorEnv


def test_spaces_and_a_random_rollout():
    venv = LowLevelVectorEnv(8, backend="kinematic")
    assert venv.num_envs == 8 and venv.num_threads >= 1
    obs, info = venv.reset(seed=0)
    assert venv.observation_space.contains(obs)
    assert info["achieved"].shape == (8, 80) and info["achieved"].dtype == bool
    total = 0
    for _ in range(120):
        obs, reward, term, trunc, info = venv.step(venv.action_space.sample())
        assert venv.observation_space.contains(obs)
        assert reward.shape == (8,) and trunc.dtype == bool
        total += int(info["achieved"].sum())
    assert total > 0
    assert len(venv.goal_texts()) == 8


def test_copy_false_returns_the_buffers():
    venv = LowLevelVectorEnv(2, backend="kinematic", copy=False)
    obs, _ = venv.reset(seed=0)
    first = obs["observation"]
    before = first.copy()
    obs2, *_ = venv.step(np.array([0, 8]))
    assert obs2["observation"] is first and not np.array_equal(before, first)
    copying = LowLevelVectorEnv(2, backend="kinematic")
    a, _ = copying.reset(seed=0)
    b, *_ = copying.step(np.array([0, 8]))
    assert a["observation"] is not b["observation"]


def test_threads_do_not_change_the_rollout():
    runs = []
    for threads in (1, 2, 3):
        venv = LowLevelVectorEnv(6, backend="kinematic", num_threads=threads)
        obs, _ = venv.reset(seed=9)
        rng = np.random.default_rng(1)
        trace = [obs["observation"].copy()]
        for _ in range(30):
            obs, r, *_ = venv.step(rng.integers(0, 40, size=6))
            trace.append(obs["observation"].copy())
            trace.append(r.copy())
        runs.append(trace)
    for other in runs[1:]:
        assert all(np.array_equal(x, y) for x, y in zip(runs[0], other))


def test_image_vector():
    venv = LowLevelVectorEnv(2, backend="kinematic", obs="image")
    obs, _ = venv.reset(seed=0)
    assert obs["observation"].shape == (2, 64, 64, 3)
    assert venv.observation_space.contains(obs)


def test_make_vec_and_bad_input():
    venv = gym.make_vec("hal/LowLevel-v0", num_envs=3, vectorization_mode="vector_entry_point", backend="kinematic")
    assert isinstance(venv.unwrapped, LowLevelVectorEnv)
    venv.reset(seed=0)
    with pytest.raises(hal.EnvError, match="expected 3 actions"):
        venv.step(np.array([0, 1]))
    with pytest.raises(hal.EnvError, match="action 41 of copy 1 is out of range"):
        venv.step(np.array([0, 41, 2]))
    with pytest.raises(hal.EnvError, match="actions must be integers"):
        venv.step(np.array([0.5, 1, 2]))
    with pytest.raises(hal.EnvError, match="num_envs must be at least 1"):
        LowLevelVectorEnv(0)
