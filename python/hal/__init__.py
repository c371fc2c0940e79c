"""hal: language as an abstraction for hierarchical RL, from Python.

The CLEVR-Robot environments of the Rust library ``hal`` as Gymnasium
environments, and its instruction language as plain functions::

    import gymnasium as gym
    import hal

    env = gym.make("hal/LowLevel-v0", backend="kinematic")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    print(obs["text"], info["achieved_texts"])          # the goal, and V_t

    scene = env.unwrapped.scene()
    hal.check(scene, "The red ball is left of the blue ball")      # Ψ
    hal.describe(scene, true_only=True)                            # Ω
    hal.parse("Is there a crimsn ball?")   # raises hal.InstructionError, underlining `crimsn`

Registered ids: ``hal/LowLevel-v0`` (instruction following, 40 pushes),
``hal/HighLevel-<task>-v0`` (an action is an instruction, followed by a frozen
low-level policy) and ``hal/Flat-<task>-v0`` (the task over pushes), for the
six shipped tasks. ``hal.vector.LowLevelVectorEnv`` steps many copies inside
Rust without the GIL. ``docs/python.md`` in the repository is the guide.
"""

from hal import _hal
from hal._hal import Family, Program, Scene, answer, check, describe, parse
from hal.errors import (
    EnvError,
    FamilyError,
    HalError,
    InstructionError,
    NoAnswerError,
    SceneError,
    TaskError,
)

#: the physics backends, as ``hal rollout --backend`` names them
BACKENDS = tuple(_hal.BACKENDS)
#: the shipped high-level tasks
TASKS = tuple(_hal.SHIPPED_TASKS)

from hal import envs, vector  # noqa: E402  (registers the environments)

__all__ = [
    "BACKENDS",
    "TASKS",
    "EnvError",
    "Family",
    "FamilyError",
    "HalError",
    "InstructionError",
    "NoAnswerError",
    "Program",
    "Scene",
    "SceneError",
    "TaskError",
    "answer",
    "check",
    "describe",
    "envs",
    "parse",
    "vector",
]
