"""Computing map sets: every quantity on both sheets over a grid, in chunks, by an engine.

Examples
--------
>>> from dexplan.model import default_scene
>>> ms = compute_maps(default_scene(), grid=21)
>>> ms.sheets["+"].label.shape, bool((ms.sheets["+"].label == 4).any())
((21, 21), True)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.engine import DEFAULT_CHUNK, MapBlock, make_engine, run_chunks
from dexplan.errors import ConfigurationError
from dexplan.maps.grid import grid_axes
from dexplan.maps.mapset import MapSet, SheetMaps, scene_fingerprint
from dexplan.mechanics import (
    DEFAULT_TOLERANCES,
    QUANTITIES,
    SHEETS,
    Friction,
    Tolerances,
    as_friction,
    unit_joint_velocity,
)
from dexplan.model import Scene, VertexOnLink

__all__ = ["FLOAT64_MAX_POINTS", "compute_maps", "resolve_dtype"]

#: dtype="auto" stores the float maps as float64 up to this many grid points (512 x 512,
#: the scenes' usual grids of 301-401 included) and as float32 above it. float32 keeps 7
#: significant digits (relative rounding <= 6e-8), far below what the grid itself resolves
#: (on the default scene at 1024 x 1024, mu_max changes from one grid point to the next by
#: 2e-3 relative at the median, 1e-4 at the 10th percentile), and more than any figure,
#: summary or plan uses (region_summary is identical there to float64's); the labels
#: (int8) are computed in float64 either way, and `dexplan point` and the planner evaluate
#: in float64. It halves what a large map set writes and holds: ~169 MB instead of ~338 MB
#: for 1024 x 1024, ~2.7 GB instead of ~5.4 GB for 4096 x 4096. dtype="float64" keeps
#: full precision at any size.
FLOAT64_MAX_POINTS: Final = 512 * 512


def resolve_dtype(dtype: Any, npts: int) -> np.dtype[Any]:
    """The float dtype of a map of ``npts`` points: ``"auto"`` (see
    :data:`FLOAT64_MAX_POINTS`), float64 or float32."""
    if isinstance(dtype, str) and dtype == "auto":
        return np.dtype(np.float64 if npts <= FLOAT64_MAX_POINTS else np.float32)
    try:
        dt = np.dtype(dtype)
    except TypeError:
        dt = None
    if dt is None or dt not in (np.dtype(np.float64), np.dtype(np.float32)):
        raise ConfigurationError(f"dtype must be 'auto', float64 or float32, got {dtype!r}")
    return dt


def compute_maps(
    scene: Scene,
    *,
    grid: int | Sequence[int] | None = None,
    theta1: Sequence[float] | None = None,
    theta2: Sequence[float] | None = None,
    mu: float | Sequence[float] | Friction = 0.0,
    joint_velocity: ArrayLike | None = None,
    tol: Tolerances = DEFAULT_TOLERANCES,
    chunk: int = DEFAULT_CHUNK,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    backend: str = "auto",
    dtype: Any = "auto",
) -> MapSet:
    """Compute every map on both sheets.

    Parameters
    ----------
    scene : Scene
    grid : int or (int, int), optional
        Points per axis (default: the scene's ``analysis.grid``).
    theta1, theta2 : (low, high) in degrees, optional
        Windows (default: the scene's analysis windows).
    mu : float or sequence of float
        Friction coefficient (or one per contact) for forces and torques.
    joint_velocity : array_like (2,), optional
        Joint-velocity direction (default: the scene's nominal one).
    tol : Tolerances
    chunk : int
        Grid points per work item (memory stays bounded by the chunk, whatever the grid).
    workers : int, optional
        Threads (default: the number of CPUs, at most 8).
    progress : callable(done, total), optional
        Called after each work item with the number of grid points done so far.
    backend : {"auto", "numpy", "compiled"}
        The engine (:data:`dexplan.engine.BACKENDS`): "numpy" is the reference;
        "compiled" the numba kernels (same formulas, same tolerances, results equal to
        rounding; ConfigurationError if numba is not installed); "auto" (default) takes
        "compiled" for grids of at least
        :data:`~dexplan.engine.AUTO_COMPILED_MIN_POINTS` points when it can, else "numpy".
    dtype : {"auto", float64, float32}
        Storage of the float maps (labels are int8 and everything is computed in float64
        whatever this says). "auto": float64 up to :data:`FLOAT64_MAX_POINTS` grid
        points, float32 above.

    Returns
    -------
    MapSet
    """
    t1, t2 = grid_axes(scene, grid, theta1, theta2)
    friction = as_friction(mu, scene.n_contacts)
    w = unit_joint_velocity(scene, joint_velocity)
    if w.ndim != 1:
        raise ConfigurationError("compute_maps takes one joint-velocity direction, shape (2,)")
    n1, n2 = t1.size, t2.size
    npts = n1 * n2
    nc, nj = scene.n_contacts, scene.n_joints
    engine = make_engine(backend, scene, npoints=npts, friction=friction, tol=tol)
    fdt = resolve_dtype(dtype, npts)

    # Every map of both sheets: leading axis the sheet (Sheet.ordinal), then the flat grid
    # index; each SheetMaps field is a contiguous view of one sheet's slab.
    arrays: dict[str, NDArray[Any]] = {
        q.name: np.empty((2, npts, *q.trailing_shape(nc, nj)), dtype=np.int8 if q.integer else fdt)
        for q in QUANTITIES
    }
    block = MapBlock(np.radians(t1), np.radians(t2), w, arrays)
    step = max(int(chunk), 1)
    starts = list(range(0, npts, step))
    engine.prepare_map(block)
    run_chunks(
        lambda a: engine.map_chunk(block, a, min(a + step, npts)),
        starts,
        workers=workers,
        sizes=[min(a + step, npts) - a for a in starts],
        progress=progress,
    )
    sheets: dict[str, SheetMaps] = {
        sheet: SheetMaps(
            **{k: v[sheet.ordinal].reshape((n1, n2, *v.shape[2:])) for k, v in arrays.items()}
        )
        for sheet in SHEETS
    }
    return MapSet(
        scene_name=scene.name,
        scene_fingerprint=scene_fingerprint(scene),
        theta1_deg=t1,
        theta2_deg=t2,
        friction=friction.coefficients,
        joint_velocity=w,
        contact_links=tuple(c.link for c in scene.contacts),
        contact_vertices=tuple(
            c.vertex + 1 if isinstance(c, VertexOnLink) else 0 for c in scene.contacts
        ),
        finger_names=tuple(f.name for f in scene.fingers),
        sheets=sheets,
        scene=scene,
        tolerances=tol,
    )
