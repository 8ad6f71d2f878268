"""The engine interface: one contract, interchangeable implementations.

An :class:`Engine` evaluates the closed-form mechanics of one scene, at one friction and
with one set of tolerances, for batches of points: the labels, the full analysis for
given joint-velocity directions, the values of many directions at once (the planner's
nodes) and blocks of a map grid. :class:`~dexplan.engine.numpy_engine.NumpyEngine` is the
reference; :class:`~dexplan.engine.compiled.CompiledEngine` runs the same formulas in
numba kernels. Both return the same types, equal to rounding.

:func:`run_chunks` is the one driver of chunked numerical work: the maps and the
planner's node values both run their chunks through it (NumPy and the kernels release
the GIL, so threads use every core). The only other thread pool, in ``cli/map_cmd.py``,
overlaps writing ``maps.npz`` with the summary.

Examples
--------
>>> worker_count(1), worker_count(None) >= 1
(1, True)
>>> run_chunks(lambda a: None, [0, 10, 20], workers=2, sizes=[10, 10, 5])
25
"""

from __future__ import annotations

import os
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from dexplan.errors import ConfigurationError
from dexplan.mechanics import (
    Friction,
    QuantityFields,
    Sheet,
    Tolerances,
    modes,
    unit_joint_velocity,
)
from dexplan.mechanics.modes import ModeInputs
from dexplan.model import Scene

__all__ = [
    "DEFAULT_CHUNK",
    "MAX_SLOTS",
    "DirectionalValues",
    "Engine",
    "MapBlock",
    "PointValues",
    "run_chunks",
    "worker_count",
]

Array = NDArray[np.float64]

#: Points per work item: large enough that NumPy's per-call overhead is small, small
#: enough that a chunk's temporaries stay in cache-sized blocks and peak memory stays
#: bounded whatever the grid.
DEFAULT_CHUNK = 32768

#: Directions whose length is 1 within this are taken as unit vectors as given (the
#: planner's moves, divided by their lengths, are within a few ulps of 1); any other
#: length is divided out first.
UNIT_TOL = 1e-12

#: Most worker threads used when none is asked for.
MAX_DEFAULT_WORKERS = 8


def worker_count(workers: int | None) -> int:
    """Threads for chunked work: ``workers``, or with None every core (at most 8)."""
    if workers is None:
        return min(os.cpu_count() or 1, MAX_DEFAULT_WORKERS)
    return max(int(workers), 1)


def run_chunks(
    work: Callable[[int], Any],
    starts: Sequence[int],
    *,
    workers: int | None,
    sizes: Sequence[int] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> int:
    """Run ``work(start)`` for every chunk start, on ``workers`` threads (in order with
    one). ``progress(done, total)`` is called after each chunk with the summed ``sizes``
    (default: one per chunk) done so far. Returns the total."""
    sz = [1] * len(starts) if sizes is None else list(sizes)
    total = int(sum(sz))
    done = 0
    n = worker_count(workers)
    if n == 1 or len(starts) <= 1:
        for s, k in zip(starts, sz, strict=True):
            work(s)
            done += k
            if progress is not None:
                progress(done, total)
        return total
    with ThreadPoolExecutor(max_workers=n) as pool:
        for _, k in zip(pool.map(work, starts), sz, strict=True):
            done += k
            if progress is not None:
                progress(done, total)
    return total


@dataclass(frozen=True)
class PointValues(QuantityFields):
    """The analysis quantities at a batch of points (the pose's phi in radians), as both
    engines' :meth:`Engine.analyse` return them."""

    @classmethod
    def of(cls, r: Any) -> PointValues:
        """The fields of a :class:`~dexplan.mechanics.GraspAnalysis` (or alike)."""
        return cls(**{f.name: getattr(r, f.name) for f in fields(QuantityFields)})

    def take(self, index: Any) -> PointValues:
        """The values at ``index`` of the batch axes."""
        return PointValues(**{f.name: getattr(self, f.name)[index] for f in fields(self)})


#: Evaluations kept per point by :class:`DirectionalValues`: one per sign pattern of the
#: sliding velocities (three contacts: at most 2^3 patterns, of which a plane of
#: directions meets at most six); a point that needs more (directions on which a contact
#: rolls are evaluated on their own) has its extra directions evaluated apart.
MAX_SLOTS = 8


@dataclass(frozen=True)
class DirectionalValues:
    """The values of m directions at n points, as the planner's graph needs them.

    mu_max, the forces and the torques depend on a direction only through the sign
    pattern of its sliding velocities, so each is evaluated once per pattern at each
    point and kept in one of ``S`` slots: ``slot[p, d]`` is the slot holding direction
    d's values at point p (-1: evaluated apart, in ``extra``). The velocity margin
    depends on the direction itself and is given for every (p, d).

    A field read from these values (``lambda f: f.mu_max``) is therefore (n, S), except
    a field that depends on the direction itself (the velocity margin), which is (n, m);
    :class:`~dexplan.planning.objectives.PathQuantity` says which by ``directional``.

    Attributes
    ----------
    velocity_margin_deg : (n, m) velocity margin, degrees
    slot : (n, m) int8
    mu_max : (n, S)
    normal_forces : (n, S, n_contacts)
    joint_torques : (n, S, n_joints)
    extra_points, extra_directions : (k,) int, the (p, d) pairs without a slot
    extra : PointValues or None, their values
    """

    velocity_margin_deg: Array
    slot: NDArray[np.int8]
    mu_max: Array
    normal_forces: Array
    joint_torques: Array
    extra_points: NDArray[np.int64]
    extra_directions: NDArray[np.int64]
    extra: PointValues | None = None

    def per_direction(self, of: Callable[[Any], Array]) -> Array:
        """A per-point value of the fields (``of``: e.g. ``lambda f: f.mu_max``) for every
        (point, direction), shape (n, m)."""
        with np.errstate(all="ignore"):  # unused slots hold no values
            per_slot = np.asarray(of(self))
        out = np.take_along_axis(per_slot, self.slot.astype(np.intp).clip(0), axis=1)
        if self.extra is not None and self.extra_points.size:
            out[self.extra_points, self.extra_directions] = np.asarray(of(self.extra))
        return out


@dataclass(frozen=True)
class MapBlock:
    """The output arrays of a map over a regular grid of two joint angles.

    ``arrays`` maps each quantity name to an array with a leading sheet axis (index
    ``Sheet.ordinal``) and then the flat grid index ``i * n2 + j`` (the pose's phi in
    degrees); ``theta1``, ``theta2`` are the grid axes in radians.
    """

    theta1: Array
    theta2: Array
    joint_velocity: Array
    arrays: dict[str, NDArray[Any]]

    @property
    def n2(self) -> int:
        """Points along the second axis."""
        return int(self.theta2.size)


class Engine(ABC):
    """Evaluates the mechanics of one scene at one friction with one set of tolerances.

    Subclasses register under :attr:`name` in :data:`dexplan.engine.ENGINES`. Every
    method takes joint angles in radians and releases its work to :func:`run_chunks`
    where it is large.
    """

    #: The name by which ``backend=`` chooses this engine.
    name: ClassVar[str]
    #: Evaluations kept per point by :meth:`directional` (:data:`MAX_SLOTS`).
    max_slots: ClassVar[int] = MAX_SLOTS
    #: ``backend="auto"`` considers this engine for work of at least this many points
    #: (None: never; among those considered, the largest threshold wins).
    auto_min_points: ClassVar[int | None] = None

    def __init__(self, scene: Scene, *, friction: Friction, tol: Tolerances) -> None:
        self.scene = scene
        self.friction = friction
        self.tol = tol

    @classmethod
    def unavailable_reason(cls) -> str | None:
        """Why this engine cannot run on this machine (a missing package), or None."""
        return None

    @classmethod
    def unsupported_reason(cls, scene: Scene) -> str | None:
        """Why this engine cannot evaluate ``scene``, or None."""
        return None

    @abstractmethod
    def labels(self, theta: Array, sheet: Sheet) -> NDArray[np.int8]:
        """Labels 1-4 at joint angles (..., n_joints), shape (...)."""

    @abstractmethod
    def analyse(self, theta: Array, w: Array | None, sheet: Sheet) -> PointValues:
        """The analysis for joint-velocity direction(s) ``w`` ((n_joints,) or broadcasting
        with ``theta``, any length; None: the scene's nominal one)."""

    def analyse_both(
        self, theta: Array, w_a: Array, w_b: Array, sheet: Sheet
    ) -> tuple[PointValues, PointValues]:
        """:meth:`analyse` at the same joint angles (k, n_joints) for two sets of directions
        (each (k, n_joints)): the values an engine may share (the pose) computed once."""
        both = self.analyse(np.stack([theta, theta]), np.stack([w_a, w_b]), sheet)
        return both.take(0), both.take(1)

    def directional(
        self, theta: Array, directions: Array, *, sheet: Sheet, workers: int | None
    ) -> DirectionalValues:
        """The values of each direction (m, n_joints; any non-zero length: each is used as
        its unit vector) at joint angles (n, n_joints): one evaluation per sign pattern at
        each point."""
        theta = np.asarray(theta, dtype=np.float64)
        d = np.asarray(directions, dtype=np.float64)
        nj = self.scene.n_joints
        if theta.ndim != 2 or theta.shape[1] != nj or d.ndim != 2 or d.shape[1] != nj:
            raise ConfigurationError(
                f"directional takes joint angles (n, {nj}) and directions (m, {nj}), got "
                f"{theta.shape} and {d.shape}"
            )
        with np.errstate(over="ignore", under="ignore"):  # huge or tiny: normalised below
            norm = np.sqrt((d * d).sum(-1))
        if not np.all(np.abs(norm - 1.0) <= UNIT_TOL):  # unit directions are used as given
            d = unit_joint_velocity(self.scene, d)
        return self._directional(theta, d, sheet=sheet, workers=workers)

    @abstractmethod
    def _directional(
        self, theta: Array, directions: Array, *, sheet: Sheet, workers: int | None
    ) -> DirectionalValues:
        """:meth:`directional` for unit ``directions``."""

    @abstractmethod
    def map_chunk(self, block: MapBlock, start: int, stop: int) -> None:
        """Fill flat grid points ``start:stop`` of ``block``'s arrays, both sheets."""

    def _with_extra(
        self,
        theta: Array,
        directions: Array,
        sheet: Sheet,
        velocity_margin_deg: Array,
        slot: NDArray[np.int8],
        slots: tuple[Array, Array, Array],
    ) -> DirectionalValues:
        """:class:`DirectionalValues` of the slot arrays, the (point, direction) pairs
        without a slot evaluated apart (by :meth:`analyse`, as the slots are)."""
        p, d = np.nonzero(slot < 0)
        extra = self.analyse(theta[p], directions[d], sheet) if p.size else None
        mu, cn, tau = slots
        return DirectionalValues(
            velocity_margin_deg, slot, mu, cn, tau, p.astype(np.int64), d.astype(np.int64), extra
        )

    def mode_masks(
        self, inputs: ModeInputs, w: Array, mu: Array
    ) -> tuple[NDArray[np.uint64], NDArray[np.bool_]]:
        """Contact-mode masks and reference flags at the points of ``inputs`` (any batch
        shape) for the unit joint velocity ``w`` and friction ``mu`` (k,): the NumPy
        closed forms of :func:`dexplan.mechanics.modes.mode_masks` (the reference)."""
        return modes.mode_masks(modes.problem_of(inputs, w), mu)

    def prepare_map(self, block: MapBlock) -> None:  # noqa: B027 - optional hook
        """Called once before the chunks of a map run in threads (e.g. to compile)."""
