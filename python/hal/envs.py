"""The hal environments as Gymnasium (>= 1.0) environments.

Three kinds, registered on ``import hal``:

``hal/LowLevel-v0`` (:class:`LowLevelEnv`)
    Instruction following (the paper's section 4.2): five objects on a table,
    40 pushes (object x 8 directions), a goal instruction drawn among the
    applicable statements that do not hold, renewed when reached or after 10
    steps; reward Psi(s', g) from the language supervisor; 100-step episodes
    that end ``truncated``.

    Observation: a ``Dict`` of ``observation`` (the object state, ``(5, 13)``
    float32 rows of x, y, a one-hot colour and a one-hot shape; or with
    ``obs="image"`` the ``(64, 64, 3)`` float32 image in [0, 1]),
    ``instruction`` (the goal's token ids, int64, padded with 0) and
    ``text`` (the goal as text). ``info`` carries what hindsight relabeling
    needs: ``achieved`` (V_t, the meanings that turned true in the step) and
    ``achieved_texts`` (their canonical texts), ``goal`` (the meaning this
    step was rewarded for) and ``goal_text``, ``goal_achieved``,
    ``goal_reached``, ``moved`` (the objects that moved), ``displacement``,
    ``goals_reached`` and ``t``.

``hal/HighLevel-<task>-v0`` (:class:`HighLevelEnv`)
    HAL's high level on a task (Algorithm 2): an action is one of the low
    level's instructions (80 meanings for the standard tasks, 240 for the
    diverse ones), followed for T' = 5 pushes by a frozen low-level policy:
    the scripted oracle by default, ``"random"``, or any Python callable
    ``policy(obs) -> action`` over :class:`LowLevelEnv`'s observation dict.
    (The learned low level of ``hal train low`` needs libtorch, which the
    package does not link.)

``hal/Flat-<task>-v0`` (:class:`FlatEnv`)
    The same task over the 40 pushes, 500 per episode (the flat baseline).

Seeding: ``reset(seed=s)`` is the Rust environment's ``reset(s)``, so one seed
gives the same rollout as the Rust library and the CLI; ``reset()`` without a
seed draws the next seed from the environment's ``np_random``.
"""

from __future__ import annotations

import json
import operator
import string
from typing import Any, Callable, Optional, Sequence, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hal import _hal
from hal.errors import EnvError

#: characters a fixed goal may use besides those of the instruction set's texts
_EXTRA_CHARS = string.ascii_letters + string.digits + " ;,?.!'-"


def _seed_from(env: gym.Env, seed: Optional[int]) -> int:
    """The Rust reset seed: the one given, or the next one of ``env.np_random``."""
    if seed is not None:
        return operator.index(seed)
    return int(env.np_random.integers(0, 2**63 - 1))


def _state_space(k: int) -> spaces.Box:
    low = np.zeros((k, _hal.FEATURES), dtype=np.float32)
    high = np.ones((k, _hal.FEATURES), dtype=np.float32)
    # x and y: the table lies within [-0.6, 0.6] x [-0.3, 0.7]
    low[:, :2] = -1.0
    return spaces.Box(low=low, high=high, dtype=np.float32)


def _config_json(
    config: Optional[dict],
    max_steps: Optional[int],
    steps_per_goal: Optional[int],
    reward: Optional[str],
    obs: str,
    image_view: str,
    image_size: int,
) -> Optional[str]:
    """The Rust ``LowLevelConfig`` as JSON: ``config``'s fields, then the keywords."""
    if obs not in ("state", "image"):
        raise EnvError(f"unknown observation `{obs}` (expected `state` or `image`)")
    c = dict(config or {})
    for key, value in (("max_steps", max_steps), ("steps_per_goal", steps_per_goal), ("reward", reward)):
        if value is not None:
            c[key] = value
    if obs == "image" and c.get("image") is None:
        c["image"] = {"view": image_view, "size": image_size, "supersampling": 2}
    return json.dumps(c) if c else None


class LowLevelEnv(gym.Env):
    """``hal/LowLevel-v0``: instruction following on the CLEVR-Robot table (module docs).

    Args:
        backend: ``rapier`` (rigid-body physics), ``kinematic`` (the analytic
            push model, about 60x faster), ``kinematic-transfer`` or
            ``kinematic-frictionless``.
        setting: ``standard`` (five rubber spheres) or ``diverse`` (five of 15
            colour-shape kinds, drawn at every reset).
        obs: ``state`` or ``image`` (the 64 x 64 view of the reference camera).
        family: the goals' instruction families (names, paths or
            :class:`hal.Family`); default ``clevr_standard`` or ``clevr_diverse``.
        goal_texts: draw goals and their texts only among these texts of the
            set (e.g. a split's training texts, ``Family.split(...)[0]``).
        max_steps, steps_per_goal, reward: the episode length (100), the
            steps on one goal (10), the reward (``psi`` or ``xor``).
        config: any field of the Rust ``LowLevelConfig`` (``movement_bonus``,
            ``anchor_reward``, ``paraphrase``, ...); an unknown field is an error.
        actions: ``objects`` (40 pushes) or ``grid`` (the image setting's 800).
        num_objects: objects on the table (default 5).
        render_mode: ``rgb_array`` for :meth:`render`'s 64 x 64 frames.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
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
        render_mode: Optional[str] = None,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvError(f"unknown render_mode `{render_mode}` (expected `rgb_array` or None)")
        self.render_mode = render_mode
        family = list(family) if isinstance(family, tuple) else family
        self._core = _hal.LowLevelCore(
            backend,
            setting,
            family,
            _config_json(config, max_steps, steps_per_goal, reward, obs, image_view, image_size),
            list(goal_texts) if goal_texts is not None else None,
            actions,
            num_objects,
            obs == "image",
        )
        core = self._core
        if obs == "image":
            s = core.image_size
            observation = spaces.Box(0.0, 1.0, shape=(s, s, 3), dtype=np.float32)
        else:
            observation = _state_space(core.num_objects)
        chars, longest = core.charset()
        self.observation_space = spaces.Dict(
            {
                "observation": observation,
                "instruction": spaces.Box(0, core.vocabulary_size + 1, shape=(core.max_tokens,), dtype=np.int64),
                "text": spaces.Text(max_length=max(256, longest), min_length=1, charset=frozenset(chars + _EXTRA_CHARS)),
            }
        )
        self.action_space = spaces.Discrete(core.num_actions)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        """A new episode. ``seed`` is the Rust ``reset(seed)``; ``options`` may
        give ``scene`` (a :class:`hal.Scene`, dict or JSON text to start from)
        and ``goal`` (a statement to pursue until the next reset)."""
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - {"scene", "goal"}
        if unknown:
            raise EnvError(f"unknown reset option(s) {sorted(unknown)} (expected `scene`, `goal`)")
        return self._core.reset(_seed_from(self, seed), options.get("scene"), options.get("goal"))

    def step(self, action):
        return self._core.step(operator.index(action))

    def render(self):
        """The 64 x 64 x 3 uint8 frame (``render_mode="rgb_array"``), else ``None``."""
        if self.render_mode == "rgb_array":
            return self._core.render()
        return None

    # ---- the language around the environment ----

    def scene(self) -> "_hal.Scene":
        """The scene now (for :func:`hal.check`, :func:`hal.describe`, ...)."""
        return self._core.scene()

    def goal(self) -> tuple:
        """The goal now: ``(meaning or None, text)``."""
        return self._core.goal()

    def set_goal(self, text: str) -> None:
        """Pursue this statement (any the grammar accepts) until the next reset."""
        self._core.set_goal(text)

    def oracle_action(self) -> Optional[int]:
        """The scripted oracle's push for the current goal (``None`` if it has none)."""
        return self._core.oracle_action()

    def encode(self, text: str) -> np.ndarray:
        """``text`` as the token ids an observation would carry."""
        return self._core.encode(text)

    def vocabulary(self) -> dict:
        """Token -> id (0 is padding; ``len + 1`` an unknown word)."""
        return self._core.vocabulary()

    def meaning_text(self, m: int) -> str:
        """The canonical text of meaning ``m`` (what ``achieved_texts`` reports)."""
        return self._core.meaning_text(m)

    def meaning_texts(self, m: int) -> list:
        """Every paraphrase of meaning ``m``."""
        return self._core.meaning_texts(m)

    def meaning_of(self, text: str) -> Optional[int]:
        """The meaning of a text of the instruction set."""
        return self._core.meaning_of(text)

    @property
    def num_meanings(self) -> int:
        return self._core.num_meanings

    def holding(self) -> list:
        """The meanings that hold now."""
        return self._core.holding()

    def applicable_goals(self) -> list:
        """The meanings Omega(s) applies to, within the goal pool."""
        return self._core.applicable_goals()


class _TaskEnv(gym.Env):
    """What the high-level and the flat environments share: a core object
    (``HighLevelCore`` or ``FlatCore``) that resets, steps, renders and holds
    the scene and the task."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}
    _kind = "task"

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if options:
            raise EnvError(f"unknown reset option(s) {sorted(options)} (the {self._kind} env takes none)")
        return self._core.reset(_seed_from(self, seed))

    def step(self, action):
        return self._core.step(operator.index(action))

    def render(self):
        if self.render_mode == "rgb_array":
            return self._core.render()
        return None

    def scene(self) -> "_hal.Scene":
        return self._core.scene()

    @property
    def task(self) -> tuple:
        """``(name, description, number of constraints)``."""
        return self._core.task()


class HighLevelEnv(_TaskEnv):
    """``hal/HighLevel-<task>-v0``: HAL's high level on a task (module docs).

    Args:
        task: a shipped task (``hal.TASKS``) or a task file.
        backend: as for :class:`LowLevelEnv`.
        low_policy: ``oracle`` (default), ``random``, or a callable
            ``policy(obs) -> action`` over the low-level observation dict.
        family: the instruction set I (default ``clevr_standard`` for standard
            tasks, ``clevr_diverse_colors`` for diverse ones).
        max_steps: high-level steps per episode (100).
        steps_per_instruction: T' (5).
        mask: ``all`` (the paper's fixed I) or ``open`` (only the applicable
            instructions that do not hold: ``info["action_mask"]``).
        stop_early: end the T' pushes once the instruction holds.
        order: ``scene`` (the paper) or ``sorted``: the rows of the
            observation sorted by colour, then shape (``[high] order`` of
            ``hal train high``; the low level keeps the scene's order).
    """

    _kind = "high-level"

    def __init__(
        self,
        task: str,
        backend: str = "rapier",
        low_policy: Union[str, Callable[[dict], int]] = "oracle",
        family: Union[None, str, Sequence[Any], Any] = None,
        max_steps: int = 100,
        steps_per_instruction: int = 5,
        mask: str = "all",
        stop_early: bool = False,
        order: str = "scene",
        render_mode: Optional[str] = None,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvError(f"unknown render_mode `{render_mode}` (expected `rgb_array` or None)")
        self.render_mode = render_mode
        family = list(family) if isinstance(family, tuple) else family
        self._core = _hal.HighLevelCore(
            task, backend, low_policy, family, max_steps, steps_per_instruction, mask, stop_early, order
        )
        self.observation_space = _state_space(self._core.num_objects)
        self.action_space = spaces.Discrete(self._core.num_actions)

    def instruction_text(self, i: int) -> str:
        """The sentence of action ``i``."""
        return self._core.instruction_text(i)


class FlatEnv(_TaskEnv):
    """``hal/Flat-<task>-v0``: the task over the 40 pushes (the flat baseline).

    Args:
        task: a shipped task or a task file.
        backend: as for :class:`LowLevelEnv`.
        max_steps: pushes per episode (500: the high level's 100 x T').
    """

    _kind = "flat"

    def __init__(self, task: str, backend: str = "rapier", max_steps: int = 500, render_mode: Optional[str] = None):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvError(f"unknown render_mode `{render_mode}` (expected `rgb_array` or None)")
        self.render_mode = render_mode
        self._core = _hal.FlatCore(task, backend, max_steps)
        self.observation_space = _state_space(self._core.num_objects)
        self.action_space = spaces.Discrete(self._core.num_actions)



def _register() -> list:
    ids = ["hal/LowLevel-v0"]
    gym.register(
        id="hal/LowLevel-v0",
        entry_point="hal.envs:LowLevelEnv",
        vector_entry_point="hal.vector:_vector_entry_point",
    )
    for task in _hal.SHIPPED_TASKS:
        gym.register(id=f"hal/HighLevel-{task}-v0", entry_point="hal.envs:HighLevelEnv", kwargs={"task": task})
        gym.register(id=f"hal/Flat-{task}-v0", entry_point="hal.envs:FlatEnv", kwargs={"task": task})
        ids += [f"hal/HighLevel-{task}-v0", f"hal/Flat-{task}-v0"]
    return ids


#: every id registered
REGISTERED = tuple(_register())

__all__ = ["LowLevelEnv", "HighLevelEnv", "FlatEnv", "REGISTERED"]
