"""The engine layer: interchangeable implementations of the closed-form mechanics.

:data:`ENGINES` maps a name to an :class:`~dexplan.engine.base.Engine` class; a new
engine is one module and one :func:`register_engine` line. :func:`engine_class` picks one
by name, or ``"auto"`` by the size of the work: of the engines that run here and handle
the scene, the one with the largest :attr:`~Engine.auto_min_points` not above the work's
points (the compiled engine from :data:`AUTO_COMPILED_MIN_POINTS` on, else the NumPy
reference, whose threshold is 0).

Examples
--------
>>> backends()
('auto', 'numpy', 'compiled')
>>> from dexplan.model import default_scene
>>> engine_class("auto", default_scene(), npoints=100).name
'numpy'
"""

from __future__ import annotations

from typing import Final, TypeVar

from dexplan.engine.base import (
    DEFAULT_CHUNK,
    DirectionalValues,
    Engine,
    MapBlock,
    PointValues,
    run_chunks,
    worker_count,
)
from dexplan.engine.compiled import CompiledEngine
from dexplan.engine.numpy_engine import NumpyEngine
from dexplan.errors import ConfigurationError
from dexplan.mechanics import DEFAULT_TOLERANCES, Friction, Tolerances
from dexplan.model import Scene

__all__ = [
    "AUTO_COMPILED_MIN_POINTS",
    "BACKENDS",
    "DEFAULT_CHUNK",
    "ENGINES",
    "CompiledEngine",
    "DirectionalValues",
    "Engine",
    "MapBlock",
    "NumpyEngine",
    "PointValues",
    "backends",
    "engine_class",
    "make_engine",
    "register_engine",
    "run_chunks",
    "worker_count",
]

#: Registered engines by name.
ENGINES: dict[str, type[Engine]] = {}

_E = TypeVar("_E", bound=type[Engine])


def register_engine(cls: _E) -> _E:
    """Register an engine class under its ``name``."""
    if cls.name in ENGINES or cls.name == "auto":
        raise ValueError(f"engine name {cls.name!r} is taken")
    ENGINES[cls.name] = cls
    return cls


register_engine(NumpyEngine)
register_engine(CompiledEngine)


def backends() -> tuple[str, ...]:
    """What ``backend=`` accepts: "auto" and every engine registered so far."""
    return ("auto", *ENGINES)


#: The names of the engines registered with dexplan itself ("auto" first); an engine
#: registered later is in :func:`backends`.
BACKENDS: Final[tuple[str, ...]] = backends()

#: The compiled engine's :attr:`~Engine.auto_min_points`.
AUTO_COMPILED_MIN_POINTS: Final = CompiledEngine.auto_min_points


def engine_class(backend: str, scene: Scene, *, npoints: int) -> type[Engine]:
    """The engine ``backend`` names for work of ``npoints`` points on ``scene``.

    Raises
    ------
    ConfigurationError
        For an unknown name, or a named engine that cannot run here or cannot evaluate
        the scene (the message says why and what to do).
    """
    if backend == "auto":
        usable = [
            cls
            for cls in ENGINES.values()
            if cls.auto_min_points is not None
            and npoints >= cls.auto_min_points
            and cls.unsupported_reason(scene) is None
            and cls.unavailable_reason() is None
        ]
        if not usable:
            raise ConfigurationError("no registered engine can evaluate this scene")
        return max(usable, key=lambda cls: cls.auto_min_points or 0)
    cls = ENGINES.get(backend)
    if cls is None:
        raise ConfigurationError(f"backend must be one of {backends()}, got {backend!r}")
    why = cls.unsupported_reason(scene)
    if why is not None:
        raise ConfigurationError(f"backend={backend!r} cannot evaluate this scene: {why}")
    why = cls.unavailable_reason()
    if why is not None:
        raise ConfigurationError(f"backend={backend!r} cannot run here: {why}")
    return cls


def make_engine(
    backend: str,
    scene: Scene,
    *,
    npoints: int,
    friction: Friction,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> Engine:
    """An engine instance for ``scene`` (see :func:`engine_class`)."""
    return engine_class(backend, scene, npoints=npoints)(scene, friction=friction, tol=tol)
