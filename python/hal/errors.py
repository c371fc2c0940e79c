"""The exceptions hal raises.

Every error of the Rust core is a located diagnostic. The exception's message
(``str(e)``) is that diagnostic rendered exactly as the ``hal`` command line
prints it: the problem, then the offending line with the words underlined
and labelled. ``e.summary`` is its one-line form, for code that matches on it.

The four errors about bad input (instructions, scenes, family and task files)
are also ``ValueError``\\ s, so ``except ValueError`` catches them.
"""


class HalError(Exception):
    """Every error of hal. ``str(e)`` is the located diagnostic; ``e.summary`` its first line."""

    summary: str = ""

    def __init__(self, message: str):
        super().__init__(message)
        self.summary = message.strip().splitlines()[0] if message.strip() else message


class InstructionError(HalError, ValueError):
    """An instruction, question or program text that cannot be read; the message underlines the words."""


class SceneError(HalError, ValueError):
    """A scene (a dict or JSON text) that cannot be read; the message points at its line and column."""


class FamilyError(HalError, ValueError):
    """An instruction family file that cannot be read: every problem, at its line and column."""


class TaskError(HalError, ValueError):
    """A task file that cannot be read: every problem, at its line and column."""


class NoAnswerError(HalError):
    """A question without an answer on this scene (``the cube`` when there are two cubes)."""


class EnvError(HalError):
    """An environment error: an unknown name or a bad configuration, an action out of range, a step after the end."""


__all__ = [
    "HalError",
    "InstructionError",
    "SceneError",
    "FamilyError",
    "TaskError",
    "NoAnswerError",
    "EnvError",
]
