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
        Grid points per work item.
    workers : int, optional
        Threads (default: the number of CPUs, at most 8).
    progress : callable(done, total), optional
        Called after each work item with the number of grid points done so far.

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

    out: dict[str, dict[str, NDArray[Any]]] = {}
    for sheet in SHEETS:
        out[sheet] = {
            "label": np.empty(npts, dtype=np.int8),
            "pose": np.empty((npts, 3)),
            "det_wn": np.empty(npts),
            "frictionless_normal_forces": np.empty((npts, nc)),
            "normal_forces": np.empty((npts, nc)),
            "tangential_forces": np.empty((npts, nc)),
            "xi": np.empty((npts, nc)),
            "mu_max": np.empty(npts),
            "velocity_margin_deg": np.empty(npts),
            "joint_torques": np.empty((npts, nj)),
        }

    starts = list(range(0, npts, max(int(chunk), 1)))

    def work(start: int) -> int:
        stop = min(start + chunk, npts)
        flat = np.arange(start, stop)
        theta = np.stack([th1r[flat // n2], th2r[flat % n2]], axis=-1)
        for sheet in SHEETS:
            g = sheet_geometry(scene, theta, sheet=sheet)
            r = analyse_geometry(scene, g, mu=mu_f, w=w, tol=tol)
            o = out[sheet]
            o["label"][start:stop] = r.label
            pose = r.pose.copy()
            pose[:, 2] = np.degrees(pose[:, 2])
            o["pose"][start:stop] = pose
            o["det_wn"][start:stop] = r.det_wn
            o["frictionless_normal_forces"][start:stop] = r.frictionless_normal_forces
            o["normal_forces"][start:stop] = r.normal_forces
            o["tangential_forces"][start:stop] = r.tangential_forces
            o["xi"][start:stop] = r.xi
            o["mu_max"][start:stop] = r.mu_max
            o["velocity_margin_deg"][start:stop] = r.velocity_margin_deg
            o["joint_torques"][start:stop] = r.joint_torques
        return stop - start

    nworkers = min(os.cpu_count() or 1, 8) if workers is None else max(int(workers), 1)
    done = 0
    if nworkers == 1 or len(starts) == 1:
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

    sheets = {}
    for sheet in SHEETS:
        o = out[sheet]
        shaped = {k: v.reshape((n1, n2, *v.shape[1:])) for k, v in o.items()}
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
        border = np.unique(
            np.concatenate([holes_lab[0], holes_lab[-1], holes_lab[:, 0], holes_lab[:, -1]])
        )
        hole_owner: dict[int, int] = {}
        for h in range(1, nholes_raw + 1):
            if h in border:
                continue
            mask = holes_lab == h
            ring = ndimage.binary_dilation(mask, structure=eight) & ~mask
            owners = np.unique(comp[ring])
            owners = owners[owners > 0]
            if owners.size == 1:
                hole_owner[h] = int(owners[0])
        components = []
        for k in range(1, ncomp + 1):
            idx = np.argwhere(comp == k)
            i0, j0 = idx.min(0)
            i1, j1 = idx.max(0)
            ci, cj = idx.mean(0)
            hs = [h for h, o in hole_owner.items() if o == k]
            components.append(
                {
                    "id": k,
                    "cells": int(idx.shape[0]),
                    "area_fraction": idx.shape[0] / total,
                    "area_deg2": idx.shape[0] * maps.cell_area_deg2,
                    "theta1_deg": [float(maps.theta1_deg[i0]), float(maps.theta1_deg[i1])],
                    "theta2_deg": [float(maps.theta2_deg[j0]), float(maps.theta2_deg[j1])],
                    "centroid_deg": [
                        float(np.interp(ci, np.arange(n1), maps.theta1_deg)),
                        float(np.interp(cj, np.arange(n2), maps.theta2_deg)),
                    ],
                    "holes": len(hs),
                    "hole_cells": int(sum(int((holes_lab == h).sum()) for h in hs)),
                }
            )
        components.sort(key=lambda c: -c["cells"])
        res["sheets"][sheet] = {
            "labels": labels,
            "n_components": ncomp,
            "n_holes": len(hole_owner),
            "components": components,
        }
    return res
