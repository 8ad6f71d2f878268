"""Exceptions raised by dexplan.

Every exception dexplan raises on purpose is a :class:`DexplanError`. Each one
also subclasses the builtin a caller would naturally catch (``ValueError`` for a
bad scene or argument, ``RuntimeError`` for a failed plan), so code that does not
know about dexplan still handles them sensibly. The command line turns any
``DexplanError`` into one line on stderr and exit code 2.
"""

from __future__ import annotations

__all__ = [
    "ConfigurationError",
    "DexplanError",
    "MemoryLimitError",
    "NoPathError",
    "OutputError",
    "PlanningError",
    "SceneError",
    "VerificationError",
]


class DexplanError(Exception):
    """Base class of every error dexplan raises on purpose."""


class SceneError(DexplanError, ValueError):
    """A scene file or scene dictionary is malformed or physically invalid.

    The message names the scene key (for example ``object.vertices``) and the
    offending value.
    """


class ConfigurationError(DexplanError, ValueError):
    """An argument is out of range: joint angles of the wrong shape, an unknown
    sheet, a negative friction coefficient, a zero joint velocity, ..."""


class PlanningError(DexplanError, RuntimeError):
    """A plan cannot be made as asked (invalid start or goal, unsatisfiable
    constraints)."""


class NoPathError(PlanningError):
    """Start and goal are valid but not connected inside the valid region."""


class VerificationError(PlanningError):
    """A computed path failed its dense re-check with the closed-form engine."""


class OutputError(DexplanError, OSError):
    """An output cannot be written as asked: the folder is being written by another run,
    holds files dexplan did not write, or an output file name is unusable."""


class MemoryLimitError(DexplanError, MemoryError):
    """A command would need more memory than the machine has available (checked before
    any work; ``--no-memory-check`` goes ahead anyway)."""
