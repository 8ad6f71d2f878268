"""The engine layer: interchangeable implementations of the closed-form mechanics.

:data:`ENGINES` maps a name to an :class:`~dexplan.engine.base.Engine` class; a new
engine is one module and one :func:`register_engine` line. :func:`engine_class` picks one
by name, or ``"auto"`` by the size of the work: the compiled engine from
:data:`AUTO_COMPILED_MIN_POINTS` grid points on, when numba is installed and the scene
is one it handles, else the NumPy reference.

Examples
--------
>>> BACKENDS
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

#: What ``backend=`` accepts: "auto" and every registered engine.
BACKENDS: tuple[str, ...] = ("auto", *ENGINES)

#: "auto" uses the compiled engine from this many grid points (512 x 512) on. Its first
#: use in a process costs ~0.5 s (importing numba, which initialises its NumPy support and
#: with it scipy.linalg, and loading the cached machine code): what the NumPy path (~2.3 us
#: per point on 2 cores, ~0.2 us compiled) spends on about this many points. Smaller maps
#: stay bit-for-bit the reference's.
AUTO_COMPILED_MIN_POINTS: Final = 512 * 512


def engine_class(backend: str, scene: Scene, *, npoints: int) -> type[Engine]:
    """The engine ``backend`` names for work of ``npoints`` points on ``scene``.

    Raises
    ------
    ConfigurationError
        For an unknown name, or a named engine that cannot run here or cannot evaluate
        the scene (the message says why and what to do).
    """
    if backend == "auto":
        fast = ENGINES["compiled"]
        if (
            npoints >= AUTO_COMPILED_MIN_POINTS
            and fast.unsupported_reason(scene) is None
            and fast.unavailable_reason() is None
        ):
            return fast
        return ENGINES["numpy"]
    cls = ENGINES.get(backend)
    if cls is None:
        raise ConfigurationError(f"backend must be one of {BACKENDS}, got {backend!r}")
    why = cls.unsupported_reason(scene)
    if why is not None:
        raise ConfigurationError(f"backend={backend!r} cannot evaluate this scene: {why}")
    why = cls.unavailable_reason()
    if why is not None:
        hint = " install it with 'pip install numba', or use backend='numpy'"
        raise ConfigurationError(f"backend={backend!r} cannot run here: {why};{hint}")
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
