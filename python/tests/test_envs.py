"""The Gymnasium environments: the checker on every registered id, rollouts, rendering, bad arguments."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hal
from hal.envs import REGISTERED


def make(env_id, **kwargs):
    # the kinematic backend keeps the checker's rollouts fast; rapier is checked below
    kwargs.setdefault("backend", "kinematic")
    return gym.make(env_id, **kwargs)


@pytest.mark.parametrize("env_id", REGISTERED)
def test_every_registered_env_passes_the_checker(env_id):
    env = make(env_id, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a checker warning fails the test
        check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("kwargs", [{"obs": "image"}, {"backend": "rapier"}, {"setting": "diverse"}, {"actions": "grid"}])
def test_low_level_variants_pass_the_checker(kwargs):
    env = make("hal/LowLevel-v0", render_mode="rgb_array", **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_ids_cover_the_shipped_tasks():
    assert "hal/LowLevel-v0" in REGISTERED
    for task in hal.TASKS:
        assert f"hal/HighLevel-{task}-v0" in REGISTERED and f"hal/Flat-{task}-v0" in REGISTERED
    assert len(hal.TASKS) == 6


def test_a_short_random_rollout():
    env = make("hal/LowLevel-v0")
    obs, info = env.reset(seed=3)
    assert obs["observation"].shape == (5, 13) and obs["observation"].dtype == np.float32
    assert obs["instruction"].dtype == np.int64 and obs["text"] == info["goal_text"]
    assert np.array_equal(env.unwrapped.encode(obs["text"]), obs["instruction"])
    steps, achieved, rewards = 0, 0, 0.0
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        steps += 1
        rewards += reward
        achieved += len(info["achieved"])
        assert env.observation_space.contains(obs)
        assert info["achieved_texts"] == [env.unwrapped.meaning_text(m) for m in info["achieved"]]
        for text in info["achieved_texts"]:  # V_t holds after the step (Psi = 1)
            assert hal.check(env.unwrapped.scene(), text)
        assert info["displacement"].shape == (5,) and info["t"] == steps
    assert steps == 100 and truncated and not terminated
    assert achieved > 0
    with pytest.raises(hal.EnvError, match="episode is over"):
        env.step(0)


def test_the_oracle_reaches_goals_on_rapier():
    env = gym.make("hal/LowLevel-v0", backend="rapier")
    env.reset(seed=1)
    u = env.unwrapped
    total = 0
    for _ in range(20):
        a = u.oracle_action()
        assert a is not None
        _, r, _, _, info = env.step(a)
        total += r
        if info["goal_reached"]:
            assert hal.check(u.scene(), info["goal_text"])
    assert total >= 3, total  # the oracle reaches most goals within a few pushes


def test_reset_options_scene_and_goal(scene_dict):
    env = make("hal/LowLevel-v0")
    goal = "Push the blue ball to the left of the red ball"
    obs, info = env.reset(seed=0, options={"scene": scene_dict, "goal": goal})
    assert obs["text"] == goal and env.unwrapped.goal()[1] == goal
    assert env.unwrapped.scene() == hal.Scene(scene_dict)
    with pytest.raises(hal.InstructionError, match="unknown word `crimsn`"):
        env.reset(seed=0, options={"goal": "Push the crimsn ball left of the blue ball"})
    with pytest.raises(hal.EnvError, match=r"unknown reset option\(s\) \['goals'\]"):
        env.reset(options={"goals": goal})


def test_render_returns_the_64_frame():
    env = make("hal/LowLevel-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # a scene, not a blank
    env.step(0)
    assert not np.array_equal(env.render(), frame)  # the push moved something
    img = make("hal/LowLevel-v0", obs="image")
    obs, _ = img.reset(seed=0)
    assert obs["observation"].shape == (64, 64, 3)
    assert np.abs(obs["observation"] * 255 - frame.astype(np.float32)).mean() < 1.0


def test_bad_arguments_name_the_problem():
    with pytest.raises(hal.EnvError, match="unknown backend `rapir` \\(expected one of: rapier, kinematic"):
        gym.make("hal/LowLevel-v0", backend="rapir")
    with pytest.raises(hal.EnvError, match="unknown setting `divers`"):
        gym.make("hal/LowLevel-v0", setting="divers")
    with pytest.raises(hal.EnvError, match="unknown field `rewrd`"):
        gym.make("hal/LowLevel-v0", config={"rewrd": "xor"})
    with pytest.raises(hal.EnvError, match="unknown observation `pixels`"):
        gym.make("hal/LowLevel-v0", obs="pixels")
    with pytest.raises(hal.FamilyError, match="no_such.family"):
        gym.make("hal/LowLevel-v0", family="no_such.family")
    with pytest.raises(hal.EnvError, match="is not a text of the instruction set"):
        gym.make("hal/LowLevel-v0", goal_texts=["Is there a ball?"])
    with pytest.raises(hal.TaskError, match="unknown task `object_sortng`"):
        gym.make("hal/HighLevel-object_ordering-v0", task="object_sortng")
    with pytest.raises(hal.EnvError, match="unknown low-level policy `orcale`"):
        gym.make("hal/HighLevel-object_sorting-v0", low_policy="orcale")
    env = make("hal/LowLevel-v0")
    env.reset(seed=0)
    with pytest.raises(hal.EnvError, match="action 40 is out of range: this world has 40 actions"):
        env.step(40)
    with pytest.raises(TypeError):
        env.step(1.5)


def test_goal_texts_restrict_the_goals():
    fam = hal.Family("clevr_standard")
    train, _ = fam.split("systematic")
    env = make("hal/LowLevel-v0", goal_texts=train)
    allowed = set(train)
    obs, _ = env.reset(seed=0)
    for _ in range(100):
        assert obs["text"] in allowed
        obs, _, _, truncated, _ = env.step(env.action_space.sample())
        if truncated:
            obs, _ = env.reset()


def test_high_level_with_a_python_low_policy():
    calls = []

    def policy(obs):
        calls.append(obs["text"])
        assert obs["observation"].shape == (5, 13)
        return 3

    env = gym.make("hal/HighLevel-object_sorting-v0", backend="kinematic", low_policy=policy)
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(7)
    assert len(calls) == 5  # T' = 5 pushes under the instruction
    assert set(calls) == {env.unwrapped.instruction_text(7)}
    assert info["instruction"] == calls[0] and reward in (0.0, -10.0)

    def broken(obs):
        raise KeyError("from the policy")

    env = gym.make("hal/HighLevel-object_sorting-v0", backend="kinematic", low_policy=broken)
    env.reset(seed=0)
    with pytest.raises(KeyError, match="from the policy"):
        env.step(0)
    env = gym.make("hal/HighLevel-object_sorting-v0", backend="kinematic", low_policy=lambda obs: 99)
    env.reset(seed=0)
    with pytest.raises(hal.EnvError, match="returned action 99, out of range"):
        env.step(0)


def test_high_level_open_mask():
    env = gym.make("hal/HighLevel-object_ordering-v0", backend="kinematic", mask="open")
    _, info = env.reset(seed=2)
    mask = info["action_mask"]
    assert mask.shape == (80,) and 0 < mask.sum() < 80
    _, _, _, _, info = env.step(int(np.flatnonzero(mask)[0]))
    assert "action_mask" in info


def test_high_level_sorted_rows():
    kind = lambda row: (int(np.argmax(row[2:10])), int(np.argmax(row[10:13])))
    sorted_env = gym.make("hal/HighLevel-color_ordering-v0", backend="kinematic", order="sorted")
    scene_env = gym.make("hal/HighLevel-color_ordering-v0", backend="kinematic")
    moved = 0
    for seed in range(4):
        a, _ = sorted_env.reset(seed=seed)
        b, _ = scene_env.reset(seed=seed)
        assert [kind(r) for r in a] == sorted(kind(r) for r in b)
        assert sorted(map(tuple, a)) == sorted(map(tuple, b))
        moved += int(not np.array_equal(a, b))
    assert moved > 0
    with pytest.raises(hal.EnvError, match="unknown order `by_colour`"):
        gym.make("hal/HighLevel-color_ordering-v0", backend="kinematic", order="by_colour")


def test_flat_env_rollout():
    env = gym.make("hal/Flat-object_sorting-v0", backend="kinematic", max_steps=20)
    env.reset(seed=0)
    n = 0
    while True:
        _, r, term, trunc, info = env.step(env.action_space.sample())
        n += 1
        assert r in (0.0, -10.0) and isinstance(info["constraints"], list)
        if term or trunc:
            break
    assert n <= 20
