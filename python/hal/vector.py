"""A native vector environment: ``n`` copies of ``hal/LowLevel-v0`` stepped inside Rust.

:class:`LowLevelVectorEnv` implements Gymnasium's ``VectorEnv``. A step is one
call into Rust that releases the GIL and steps every copy on a pool of
threads, each writing its rows of NumPy arrays allocated once; the step then
returns copies of those arrays (``copy=False`` returns the arrays themselves,
overwritten by the next step: the fastest form, for code that consumes them
at once).

- Observations: ``{"observation": (n, 5, 13) float32 (or (n, 64, 64, 3)),
  "instruction": (n, L) int64}``, as the single environment's without its
  ``text`` (``goal_texts()`` gives the texts).
- ``infos``: arrays, one row per copy: ``goal``, ``goal_reached``,
  ``goals_reached``, ``t``, and ``achieved``, V_t as an ``(n, meanings)``
  boolean mask.
- Autoreset: Gymnasium's default, ``AutoresetMode.NEXT_STEP``: the step after a
  copy's episode ended resets it (its action is ignored) with reward 0.
- Seeding: ``reset(seed=s)`` resets copy ``i`` with ``s + i``, exactly the single
  environment's ``reset(seed=s + i)``.

``gymnasium.make_vec("hal/LowLevel-v0", num_envs=16, vectorization_mode="vector_entry_point")``
builds one too.
"""

from __future__ import annotations

import json
import operator
from typing import Any, Optional, Sequence, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from hal import _hal
from hal.envs import _config_json, _state_space
from hal.errors import EnvError


class LowLevelVectorEnv(VectorEnv):
    """``num_envs`` low-level environments stepped in Rust (module docs).

    Takes :class:`hal.envs.LowLevelEnv`'s arguments, and ``num_threads`` (default:
    one per core, at most ``num_envs``) and ``copy``.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        backend: str = "rapier",
        setting: str = "standard",
        obs: str = "state",
        family: Union[None, str, Sequence[Any], Any] = None,
        goal_texts: Optional[Sequence[str]] = None,
        max_steps: Optional[int] = None,
        steps_per_goal: Optional[int] = None,
        reward: Optional[str] = None,
        config: Optional[dict] = None,
        actions: str = "objects",
        num_objects: Optional[int] = None,
        image_view: str = "perspective",
        image_size: int = 64,
        num_threads: Optional[int] = None,
        copy: bool = True,
    ):
        num_envs = operator.index(num_envs)
        if num_envs < 1:
            raise EnvError("num_envs must be at least 1")
        family = list(family) if isinstance(family, tuple) else family
        self._core = _hal.LowLevelVectorCore(
            num_envs,
            backend,
            setting,
            family,
            _config_json(config, max_steps, steps_per_goal, reward, obs, image_view, image_size),
            list(goal_texts) if goal_texts is not None else None,
            actions,
            num_objects,
            obs == "image",
            num_threads,
        )
        # the spaces of one copy, from a single environment of the same arguments
        probe = _hal.LowLevelCore(
            backend, setting, family, _config_json(config, max_steps, steps_per_goal, reward, obs, image_view, image_size),
            list(goal_texts) if goal_texts is not None else None, actions, num_objects, obs == "image",
        )
        if obs == "image":
            s = probe.image_size
            observation = spaces.Box(0.0, 1.0, shape=(s, s, 3), dtype=np.float32)
        else:
            observation = _state_space(probe.num_objects)
        self.num_envs = num_envs
        self.single_observation_space = spaces.Dict(
            {
                "observation": observation,
                "instruction": spaces.Box(0, probe.vocabulary_size + 1, shape=(probe.max_tokens,), dtype=np.int64),
            }
        )
        self.single_action_space = spaces.Discrete(probe.num_actions)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.copy = copy
        self.render_mode = None
        self._seeds = np.random.default_rng()

    @property
    def num_threads(self) -> int:
        return self._core.num_threads

    def _out(self, x):
        if not self.copy:
            return x
        if isinstance(x, dict):
            return {k: v.copy() for k, v in x.items()}
        return x.copy()

    def reset(self, *, seed: Union[None, int, Sequence[int]] = None, options: Optional[dict] = None):
        if options:
            raise EnvError(f"unknown reset option(s) {sorted(options)} (the vector env takes none)")
        n = self.num_envs
        if seed is None:
            seeds = [int(s) for s in self._seeds.integers(0, 2**63 - 1, size=n)]
        elif isinstance(seed, (list, tuple)):
            if len(seed) != n:
                raise EnvError(f"expected {n} seeds (one per copy), got {len(seed)}")
            seeds = [operator.index(s) for s in seed]
        else:
            s = operator.index(seed)
            seeds = [s + i for i in range(n)]
            self._seeds = np.random.default_rng(s)
        obs, info = self._core.reset(seeds)
        return self._out(obs), self._out(info)

    def step(self, actions):
        a = np.asarray(actions)
        if a.dtype.kind not in "iu":
            raise EnvError(f"actions must be integers, got an array of {a.dtype}")
        obs, reward, terminated, truncated, info = self._core.step(np.ascontiguousarray(a, dtype=np.int64).reshape(-1))
        return self._out(obs), self._out(reward), self._out(terminated), self._out(truncated), self._out(info)

    def goal_texts(self) -> list:
        """Every copy's goal text now."""
        return self._core.goal_texts()

    def bench_rust(self, steps: int, seed: int = 0) -> float:
        """Seconds for ``steps`` vector steps of random actions, looping inside Rust."""
        return self._core.bench_rust(steps, seed)


def _vector_entry_point(num_envs: int, **kwargs) -> LowLevelVectorEnv:
    return LowLevelVectorEnv(num_envs, **kwargs)


__all__ = ["LowLevelVectorEnv"]
