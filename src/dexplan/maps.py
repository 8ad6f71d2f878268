"""Maps: every quantity of :mod:`dexplan.mechanics` on a grid of joint angles, both sheets.

:func:`compute_maps` evaluates the closed-form engine over a regular grid in
chunks (bounded memory, spread over worker threads: NumPy's kernels release the
GIL) and returns a :class:`MapSet`. :func:`region_summary` describes the valid
region (label counts, connected components, holes).

Array layout: element ``[i, j]`` of every map is at ``(theta1_deg[i], theta2_deg[j])``.
Angles in a MapSet are degrees (its field names say so), matching ``maps.npz``.

Examples
--------
>>> from dexplan.scene import default_scene
>>> ms = compute_maps(default_scene(), grid=21)
>>> ms.sheets["+"].label.shape
(21, 21)
>>> bool((ms.sheets["+"].label == 4).any())
True
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan._io import atomic_path
from dexplan.errors import ConfigurationError
from dexplan.kinematics import SHEETS, sheet_geometry
from dexplan.mechanics import (
    DEFAULT_TOLERANCES,
    LABEL_NAMES,
    VALID,
    Tolerances,
    analyse_geometry,
    check_mu,
    unit_joint_velocity,
)
from dexplan.scene import Scene

__all__ = [
    "SHEET_KEYS",
    "MapSet",
    "SheetMaps",
    "compute_maps",
    "load_maps",
    "region_summary",
]

Array = NDArray[np.float64]

#: Suffixes used for the sheets in ``maps.npz`` keys.
SHEET_KEYS = {"+": "pos", "-": "neg"}

#: Grid points evaluated per work item: large enough that NumPy's per-call overhead
#: is small, small enough that a chunk's temporaries (~150 arrays) stay in cache-sized
#: blocks and peak memory stays bounded whatever the grid.
DEFAULT_CHUNK = 32768


@dataclass(frozen=True)
class SheetMaps:
    """All maps of one sheet; shape (n1, n2) or (n1, n2, k). NaN where there is no pose.

    Attributes
    ----------
    label : int8 (n1, n2)
    pose : (n1, n2, 3) x, y, phi in degrees
    det_wn : (n1, n2)
    frictionless_normal_forces : (n1, n2, n_contacts)
    normal_forces, tangential_forces : (n1, n2, n_contacts) at the map set's mu
    xi : (n1, n2, n_contacts)
    mu_max : (n1, n2) inf where unbounded
    velocity_margin_deg : (n1, n2)
    joint_torques : (n1, n2, n_joints) at the map set's mu
    """

    label: NDArray[np.int8]
    pose: Array
    det_wn: Array
    frictionless_normal_forces: Array
    normal_forces: Array
    tangential_forces: Array
    xi: Array
    mu_max: Array
    velocity_margin_deg: Array
    joint_torques: Array

    @property
    def valid(self) -> NDArray[np.bool_]:
        """Boolean mask of label 4."""
        return self.label == VALID


@dataclass(frozen=True)
class MapSet:
    """Maps of every quantity on both sheets over a grid of joint angles.

    Attributes
    ----------
    scene_name : str
    theta1_deg, theta2_deg : (n1,), (n2,) grid axes in degrees
    mu : float
    joint_velocity : (2,) unit joint-velocity direction used for xi, mu_max, margins
    contact_links : tuple of str, the link of each contact (for labelling figures)
    contact_vertices : tuple of int, the object vertex of each contact, 1-based as in files
    finger_names : tuple of str
    sheets : dict {"+": SheetMaps, "-": SheetMaps}
    """

    scene_name: str
    theta1_deg: Array
    theta2_deg: Array
    mu: float
    joint_velocity: Array
    contact_links: tuple[str, ...]
    contact_vertices: tuple[int, ...]
    finger_names: tuple[str, ...]
    sheets: dict[str, SheetMaps]

    def contact_label(self, i: int) -> str:
        """Human-readable name of contact ``i``, e.g. ``'vertex 1 on finger1'``."""
        return f"vertex {self.contact_vertices[i]} on {self.contact_links[i]}"

    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape (n1, n2)."""
        return (self.theta1_deg.size, self.theta2_deg.size)

    @property
    def cell_area_deg2(self) -> float:
        """Area of one grid cell in square degrees."""
        d1 = float(np.ptp(self.theta1_deg)) / max(self.theta1_deg.size - 1, 1)
        d2 = float(np.ptp(self.theta2_deg)) / max(self.theta2_deg.size - 1, 1)
        return d1 * d2

    def to_arrays(self) -> dict[str, NDArray[Any]]:
        """Flat dictionary of arrays with the ``maps.npz`` key names."""
        out: dict[str, NDArray[Any]] = {
            "theta1_deg": self.theta1_deg,
            "theta2_deg": self.theta2_deg,
            "mu": np.asarray(self.mu),
            "joint_velocity": self.joint_velocity,
            "scene_name": np.asarray(self.scene_name),
            "contact_links": np.asarray(self.contact_links),
            "contact_vertices": np.asarray(self.contact_vertices),
            "finger_names": np.asarray(self.finger_names),
        }
        for sheet, maps in self.sheets.items():
            suffix = SHEET_KEYS[sheet]
            for f in fields(maps):
                out[f"{f.name}_{suffix}"] = getattr(maps, f.name)
        return out

    def save(self, path: str | Path, *, compress: bool = False) -> None:
        """Write ``maps.npz`` atomically (temporary file, then rename)."""
        arrays = self.to_arrays()
        with atomic_path(path, suffix=".npz") as tmp:
            if compress:
                np.savez_compressed(tmp, **arrays)  # type: ignore[arg-type]
            else:
                np.savez(tmp, **arrays)  # type: ignore[arg-type]


def load_maps(path: str | Path) -> MapSet:
    """Read a ``maps.npz`` written by :meth:`MapSet.save`."""
    with np.load(path, allow_pickle=False) as z:
        sheets = {}
        for sheet, suffix in SHEET_KEYS.items():
            sheets[sheet] = SheetMaps(
                **{f.name: z[f"{f.name}_{suffix}"] for f in fields(SheetMaps)}
            )
        return MapSet(
            scene_name=str(z["scene_name"]),
            theta1_deg=z["theta1_deg"],
            theta2_deg=z["theta2_deg"],
            mu=float(z["mu"]),
            joint_velocity=z["joint_velocity"],
            contact_links=tuple(str(s) for s in z["contact_links"]),
            contact_vertices=tuple(int(v) for v in z["contact_vertices"]),
            finger_names=tuple(str(s) for s in z["finger_names"]),
            sheets=sheets,
        )


def _grid_axes(
    scene: Scene,
    grid: int | Sequence[int] | None,
    theta1: Sequence[float] | None,
    theta2: Sequence[float] | None,
) -> tuple[Array, Array]:
    if grid is None:
        n1 = n2 = scene.analysis.grid
    elif isinstance(grid, int | np.integer):
        n1 = n2 = int(grid)
    else:
        n1, n2 = (int(g) for g in grid)
    if n1 < 2 or n2 < 2:
        raise ConfigurationError(f"grid must be at least 2 points per axis, got {grid!r}")
    w1 = scene.analysis.theta1 if theta1 is None else tuple(theta1)
    w2 = scene.analysis.theta2 if theta2 is None else tuple(theta2)
    for name, w in (("theta1", w1), ("theta2", w2)):
        if len(w) != 2 or not np.all(np.isfinite(w)) or not w[0] < w[1]:
            raise ConfigurationError(f"{name} window must be (low, high) with low < high, got {w}")
    return np.linspace(w1[0], w1[1], n1), np.linspace(w2[0], w2[1], n2)


#: Backends of :func:`compute_maps`: "numpy" is the reference (kinematics.sheet_geometry +
#: mechanics.analyse_geometry on chunks); "compiled" is dexplan._kernel (numba), the same
#: formulas in one pass per point; "auto" takes "compiled" when numba is installed and the
#: grid is large enough to repay loading it.
BACKENDS = ("auto", "numpy", "compiled")

#: "auto" uses the compiled kernel from this many grid points (512 x 512) on. Its first
#: use in a process costs ~0.5 s (importing numba, which initialises its NumPy support and
#: with it scipy.linalg, and loading the cached machine code): what the NumPy path (~2.3 us
#: per point on 2 cores, ~0.2 us compiled) spends on about this many points. Smaller maps
#: stay bit-for-bit the reference's.
AUTO_COMPILED_MIN_POINTS = 512 * 512

#: dtype="auto" stores the float maps as float64 up to this many grid points (512 x 512,
#: the scenes' usual grids of 301-401 included) and as float32 above it. float32 keeps 7
#: significant digits (relative rounding <= 6e-8), far below what the grid itself resolves
#: (on the default scene at 1024 x 1024, mu_max changes from one grid point to the next by
#: 2e-3 relative at the median, 1e-4 at the 10th percentile), and more than any figure,
#: summary or plan uses (region_summary is identical there to float64's); the
#: labels (int8) are computed in float64 either way, and `dexplan point` and the planner
#: evaluate in float64. It halves what a large map set writes and holds: ~169 MB instead of
#: ~338 MB for 1024 x 1024 (writing maps.npz was most of `dexplan map --grid 1024`), ~2.7 GB
#: instead of ~5.4 GB for 4096 x 4096. dtype="float64" keeps full precision at any size.
FLOAT64_MAX_POINTS = 512 * 512

#: GraspAnalysis fields stored in the maps as they are (the pose's phi becomes degrees).
_FIELDS_AS_COMPUTED = (
    "det_wn",
    "frictionless_normal_forces",
    "normal_forces",
    "tangential_forces",
    "xi",
    "mu_max",
    "velocity_margin_deg",
    "joint_torques",
)


def _kernel_module() -> Any:
    """dexplan._kernel if numba imports, else None (imports numba: call only when needed)."""
    from dexplan import _kernel

    return _kernel if _kernel._numba is not None else None


def worker_count(workers: int | None) -> int:
    """Threads for chunked work: ``workers``, or with None every core (at most 8)."""
    return min(os.cpu_count() or 1, 8) if workers is None else max(int(workers), 1)


def _resolve_backend(backend: str, scene: Scene, npts: int) -> Any:
    """The kernel module for the compiled backend, None for the NumPy path."""
    if backend not in BACKENDS:
        raise ConfigurationError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "numpy" or (backend == "auto" and npts < AUTO_COMPILED_MIN_POINTS):
        return None
    if (scene.n_contacts, scene.n_joints) != (3, 2):  # what scene files allow
        if backend == "auto":
            return None
        raise ConfigurationError(
            "backend='compiled' handles 3 contacts and 2 fingers, got "
            f"{scene.n_contacts} and {scene.n_joints}"
        )
    kernel = _kernel_module()
    if kernel is None and backend == "compiled":
        raise ConfigurationError(
            "backend='compiled' needs numba, which is not installed (or does not import): "
            "install it with 'pip install numba', or use backend='numpy'"
        )
    return kernel


def _resolve_dtype(dtype: Any, npts: int) -> np.dtype[Any]:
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
    mu: float = 0.0,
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
    mu : float
        Friction coefficient for forces and torques.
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
        "numpy" is the reference implementation; "compiled" the numba kernel of
        :mod:`dexplan._kernel` (same formulas, same tolerances, results equal to
        rounding; raises ConfigurationError if numba is not installed); "auto" (default)
        takes "compiled" for grids of at least :data:`AUTO_COMPILED_MIN_POINTS` points
        when numba is installed, else "numpy".
    dtype : {"auto", float64, float32}
        Storage of the float maps (labels are int8 and everything is computed in
        float64 whatever this says). "auto": float64 up to :data:`FLOAT64_MAX_POINTS`
        grid points, float32 above.

    Returns
    -------
    MapSet
    """
    t1, t2 = _grid_axes(scene, grid, theta1, theta2)
    mu_f = check_mu(mu)
    w = unit_joint_velocity(scene, joint_velocity)
    if w.ndim != 1:
        raise ConfigurationError("compute_maps takes one joint-velocity direction, shape (2,)")
    n1, n2 = t1.size, t2.size
    npts = n1 * n2
    nc, nj = scene.n_contacts, scene.n_joints
    th1r, th2r = np.radians(t1), np.radians(t2)
    kernel = _resolve_backend(backend, scene, npts)
    fdt = _resolve_dtype(dtype, npts)

    # Every map of both sheets: leading axis the sheet (SHEETS order), then the flat grid
    # index; each SheetMaps field is a contiguous view of one sheet's slab.
    out: dict[str, NDArray[Any]] = {
        "label": np.empty((2, npts), dtype=np.int8),
        "pose": np.empty((2, npts, 3), dtype=fdt),
        "det_wn": np.empty((2, npts), dtype=fdt),
        "frictionless_normal_forces": np.empty((2, npts, nc), dtype=fdt),
        "normal_forces": np.empty((2, npts, nc), dtype=fdt),
        "tangential_forces": np.empty((2, npts, nc), dtype=fdt),
        "xi": np.empty((2, npts, nc), dtype=fdt),
        "mu_max": np.empty((2, npts), dtype=fdt),
        "velocity_margin_deg": np.empty((2, npts), dtype=fdt),
        "joint_torques": np.empty((2, npts, nj), dtype=fdt),
    }
    step = max(int(chunk), 1)
    starts = list(range(0, npts, step))

    if kernel is not None:
        packed = kernel.pack_scene(scene, mu=mu_f, w=w, tol=tol)
        # np.cos / np.sin of the grid axes: the values the NumPy path computes per point
        trig = (np.cos(th1r), np.sin(th1r), np.cos(th2r), np.sin(th2r))
        arrays = tuple(out[name] for name in kernel.FIELDS)

        def work(start: int) -> int:
            stop = min(start + step, npts)
            kernel.map_chunk(start, stop, n2, *trig, *packed, *arrays)
            return stop - start

        # compile (first use after installation) or load the cached machine code here,
        # once, before any worker thread calls it
        kernel.map_chunk(0, 0, n2, *trig, *packed, *arrays)
    else:

        def work(start: int) -> int:
            stop = min(start + step, npts)
            flat = np.arange(start, stop)
            theta = np.stack([th1r[flat // n2], th2r[flat % n2]], axis=-1)
            for s, sheet in enumerate(SHEETS):
                g = sheet_geometry(scene, theta, sheet=sheet)
                r = analyse_geometry(scene, g, mu=mu_f, w=w, tol=tol)
                out["label"][s, start:stop] = r.label
                pose = r.pose
                out["pose"][s, start:stop] = pose
                out["pose"][s, start:stop, 2] = np.degrees(pose[:, 2])
                for name in _FIELDS_AS_COMPUTED:
                    out[name][s, start:stop] = getattr(r, name)
            return stop - start

    nworkers = worker_count(workers)
    done = 0
    if nworkers == 1 or len(starts) <= 1:
        for s in starts:
            done += work(s)
            if progress is not None:
                progress(done, npts)
    else:
        with ThreadPoolExecutor(max_workers=nworkers) as pool:
            for n in pool.map(work, starts):
                done += n
                if progress is not None:
                    progress(done, npts)

    sheets: dict[str, SheetMaps] = {}
    for s, sheet in enumerate(SHEETS):
        shaped = {k: v[s].reshape((n1, n2, *v.shape[2:])) for k, v in out.items()}
        sheets[sheet] = SheetMaps(**shaped)
    return MapSet(
        scene_name=scene.name,
        theta1_deg=t1,
        theta2_deg=t2,
        mu=mu_f,
        joint_velocity=w,
        contact_links=tuple(c.link for c in scene.contacts),
        contact_vertices=tuple(c.vertex + 1 for c in scene.contacts),
        finger_names=tuple(f.name for f in scene.fingers),
        sheets=sheets,
    )


def region_summary(maps: MapSet) -> dict[str, Any]:
    """Label counts and area fractions per sheet, and the valid region's topology.

    The valid region's connected components are 8-connected (as the planner moves);
    holes are the 4-connected components of the non-valid cells that touch neither
    the grid border nor another component (the dual connectivity), each assigned to
    the component that surrounds it.

    Returns
    -------
    dict
        ``{"grid": [n1, n2], "cell_area_deg2": float, "sheets": {"+": {...}, "-": {...}}}``
        with, per sheet, ``labels`` (name -> count and area fraction), ``components``
        (list with cells, area in square degrees, bounding box, centroid, holes) and
        the totals ``n_components`` and ``n_holes``.
    """
    from scipy import ndimage

    n1, n2 = maps.shape
    total = n1 * n2
    eight = np.ones((3, 3), dtype=bool)
    four = ndimage.generate_binary_structure(2, 1)
    res: dict[str, Any] = {
        "grid": [n1, n2],
        "cell_area_deg2": maps.cell_area_deg2,
        "theta1_deg": [float(maps.theta1_deg[0]), float(maps.theta1_deg[-1])],
        "theta2_deg": [float(maps.theta2_deg[0]), float(maps.theta2_deg[-1])],
        "sheets": {},
    }
    for sheet, sm in maps.sheets.items():
        labels = {}
        for code, name in LABEL_NAMES.items():
            cnt = int((sm.label == code).sum())
            labels[name] = {"label": code, "count": cnt, "area_fraction": cnt / total}
        valid = sm.valid
        comp, ncomp = ndimage.label(valid, structure=eight)
        holes_lab, nholes_raw = ndimage.label(~valid, structure=four)
        border = set(
            np.unique(
                np.concatenate([holes_lab[0], holes_lab[-1], holes_lab[:, 0], holes_lab[:, -1]])
            ).tolist()
        )
        # A hole is enclosed; the cell directly above its first cell (row-major order) is
        # valid (else it would belong to the hole) and lies in the surrounding component.
        labels_found, first = np.unique(holes_lab.ravel(), return_index=True)
        hole_sizes = np.bincount(holes_lab.ravel(), minlength=nholes_raw + 1)
        hole_owner: dict[int, int] = {}
        for h, f in zip(labels_found.tolist(), first.tolist(), strict=True):
            if h == 0 or h in border:
                continue
            hole_owner[h] = int(comp.flat[f - n2])
        components: list[dict[str, Any]] = []
        # per-component statistics without a pass over the grid per component
        cells = np.bincount(comp.ravel(), minlength=ncomp + 1)
        ii, jj = np.indices(comp.shape)
        sum_i = np.bincount(comp.ravel(), weights=ii.ravel(), minlength=ncomp + 1)
        sum_j = np.bincount(comp.ravel(), weights=jj.ravel(), minlength=ncomp + 1)
        boxes = ndimage.find_objects(comp)
        holes_of: dict[int, list[int]] = {}
        for h, o in hole_owner.items():
            holes_of.setdefault(o, []).append(h)
        for k in range(1, ncomp + 1):
            box = boxes[k - 1]
            assert box is not None
            i0, i1 = box[0].start, box[0].stop - 1
            j0, j1 = box[1].start, box[1].stop - 1
            ci, cj = sum_i[k] / cells[k], sum_j[k] / cells[k]
            hs = holes_of.get(k, [])
            components.append(
                {
                    "id": k,
                    "cells": int(cells[k]),
                    "area_fraction": int(cells[k]) / total,
                    "area_deg2": int(cells[k]) * maps.cell_area_deg2,
                    "theta1_deg": [float(maps.theta1_deg[i0]), float(maps.theta1_deg[i1])],
                    "theta2_deg": [float(maps.theta2_deg[j0]), float(maps.theta2_deg[j1])],
                    "centroid_deg": [
                        float(np.interp(ci, np.arange(n1), maps.theta1_deg)),
                        float(np.interp(cj, np.arange(n2), maps.theta2_deg)),
                    ],
                    "holes": len(hs),
                    "hole_cells": int(sum(int(hole_sizes[h]) for h in hs)),
                }
            )
        components.sort(key=lambda c: -int(c["cells"]))
        res["sheets"][sheet] = {
            "labels": labels,
            "n_components": ncomp,
            "n_holes": len(hole_owner),
            "components": components,
        }
    return res
