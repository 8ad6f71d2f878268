"""The contact-mode map: which mode the grasp moves in at each grid point, both sheets,
for one friction vector and one joint-velocity direction (docs/mechanics.md, contact modes).

Each point holds the index of its one consistent mode (:func:`~dexplan.mechanics.modes.mode_code`
gives the code), or :data:`~dexplan.mechanics.modes.AMBIGUOUS` (several),
:data:`~dexplan.mechanics.modes.JAM` (none: the rigid grasp cannot move that way, or
is not held) or :data:`~dexplan.mechanics.modes.NO_POSE`; and the mask of every
consistent mode (bit ``index``).

Examples
--------
>>> from dexplan.model import default_scene
>>> mm = compute_mode_map(default_scene(), grid=21, mu=0.3, joint_velocity=[1, 1])
>>> mm.sheets["+"].mode.shape, "-+-" in mm.counts("+")
((21, 21), True)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.engine import make_engine, run_chunks, worker_count
from dexplan.errors import ConfigurationError
from dexplan.maps.grid import grid_axes
from dexplan.mechanics import SHEETS, Friction, Sheet, as_friction, unit_joint_velocity
from dexplan.mechanics.modes import (
    AMBIGUOUS,
    JAM,
    NO_POSE,
    ModeInputs,
    _modes_at,
    _values_of,
    mode_code,
    mode_inputs,
    problem_of,
)
from dexplan.model import Scene

__all__ = [
    "MODE_CHUNK_ROWS_POINTS",
    "ModeMap",
    "SheetModes",
    "compute_mode_map",
    "load_mode_map",
    "mode_label",
]

#: Grid points per work item: large enough that NumPy's per-call overhead vanishes,
#: small enough that a chunk's ~1 kB per point of temporaries stays in tens of MB.
MODE_CHUNK_ROWS_POINTS: Final = 16384


def mode_label(value: int, n_contacts: int = 3) -> str:
    """A mode-map value in words: the mode's code, "ambiguous", "jam" or "no pose".

    >>> mode_label(50), mode_label(-1), mode_label(-2), mode_label(-3)
    ('0+x', 'jam', 'ambiguous', 'no pose')
    """
    special = {JAM: "jam", AMBIGUOUS: "ambiguous", NO_POSE: "no pose"}
    return special.get(int(value)) or mode_code(int(value), n_contacts)


@dataclass(frozen=True)
class SheetModes:
    """The mode map of one sheet: ``mode`` (n1, n2) int16 and ``mask`` (n1, n2) uint64."""

    mode: NDArray[np.int16]
    mask: NDArray[np.uint64]

    def __post_init__(self) -> None:
        for a in (self.mode, self.mask):
            a.setflags(write=False)


@dataclass(frozen=True)
class ModeMap:
    """Contact-mode maps of both sheets over a grid (element [i, j] at (theta1[i], theta2[j]))."""

    scene_name: str
    theta1_deg: NDArray[np.float64]
    theta2_deg: NDArray[np.float64]
    friction: NDArray[np.float64]
    joint_velocity: NDArray[np.float64]
    n_contacts: int
    sheets: dict[str, SheetModes]
    reference_points: int
    contact_links: tuple[str, ...] = ()
    finger_names: tuple[str, ...] = ()

    def counts(self, sheet: str) -> dict[str, int]:
        """Points per mode-map value of ``sheet``, by :func:`mode_label`, largest first."""
        values, n = np.unique(self.sheets[sheet].mode, return_counts=True)
        pairs = sorted(zip(values.tolist(), n.tolist(), strict=True), key=lambda p: -p[1])
        return {mode_label(v, self.n_contacts): c for v, c in pairs}

    def to_arrays(self) -> dict[str, NDArray[Any]]:
        """The arrays maps.npz keeps: ``mode_pos``, ``mode_neg``, ``mode_mask_pos``, ...,
        ``mode_friction``, ``mode_joint_velocity``."""
        out: dict[str, NDArray[Any]] = {}
        for s, sm in self.sheets.items():
            suffix = Sheet(s).file_key
            out[f"mode_{suffix}"] = np.asarray(sm.mode)
            out[f"mode_mask_{suffix}"] = np.asarray(sm.mask)
        out["mode_friction"] = np.asarray(self.friction)
        out["mode_joint_velocity"] = np.asarray(self.joint_velocity)
        return out


def compute_mode_map(
    scene: Scene,
    *,
    grid: int | Sequence[int] | None = None,
    theta1: Sequence[float] | None = None,
    theta2: Sequence[float] | None = None,
    mu: float | ArrayLike | Friction = 0.0,
    joint_velocity: ArrayLike | None = None,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    backend: str = "auto",
) -> ModeMap:
    """The contact-mode map of both sheets.

    Parameters
    ----------
    scene : Scene
    grid, theta1, theta2
        As :func:`~dexplan.maps.compute_maps`.
    mu : float or array_like (k,) or Friction
        Friction coefficient of every contact, or one per contact.
    joint_velocity : array_like (2,), optional
        The joint-velocity direction (default: the scene's nominal one).
    workers, progress, backend
        As :func:`~dexplan.maps.compute_maps`; the compiled engine evaluates the closed
        forms in a numba kernel, the NumPy engine in NumPy (the reference). Points where a
        degenerate case arises are decided by the exact per-point reference either way
        (``reference_points`` says how many).

    Returns
    -------
    ModeMap
    """
    if scene.n_contacts != 3:
        raise ConfigurationError(f"mode maps need 3 contacts, got {scene.n_contacts}")
    t1, t2 = grid_axes(scene, grid, theta1, theta2)
    friction = as_friction(mu, scene.n_contacts)
    w = unit_joint_velocity(scene, joint_velocity)
    if w.ndim != 1:
        raise ConfigurationError("compute_mode_map takes one joint-velocity direction, shape (2,)")
    n1, n2 = t1.size, t2.size
    engine = make_engine(backend, scene, npoints=n1 * n2, friction=friction)
    th1, th2 = np.radians(t1), np.radians(t2)
    rows = max(1, MODE_CHUNK_ROWS_POINTS // n2)
    if worker_count(workers) > 1:
        rows = max(1, min(rows, -(-n1 // (2 * worker_count(workers)))))
    starts = list(range(0, n1, rows))
    mode = np.empty((2, n1, n2), dtype=np.int16)
    mask = np.empty((2, n1, n2), dtype=np.uint64)
    n_ref = [0]
    mu_vec = friction.coefficients

    def work(a: int) -> None:
        b = min(a + rows, n1)
        theta = np.stack(np.meshgrid(th1[a:b], th2, indexing="ij"), axis=-1)
        for sheet in SHEETS:
            mi = mode_inputs(scene, theta, sheet=sheet)
            m, flag = engine.mode_masks(mi, w, mu_vec)
            m = np.array(m, dtype=np.uint64)
            if flag.any():
                # the exact reference, on the flagged points only
                sel = np.nonzero(flag)
                sub = ModeInputs(
                    mi.wn[sel], mi.wt[sel], mi.jn[sel], mi.jt[sel], mi.g, mi.solvable[sel],
                    mi.length, mi.load,
                )  # fmt: skip
                p = problem_of(sub, w)
                for k, pos in enumerate(zip(*sel, strict=True)):
                    found = _modes_at(p, (k,), mu_vec)
                    m[pos] = np.uint64(sum(1 << mm.index for mm in found))
                n_ref[0] += int(flag.sum())
            mask[sheet.ordinal, a:b] = m
            mode[sheet.ordinal, a:b] = _values_of(m, mi.solvable)

    run_chunks(
        work,
        starts,
        workers=workers,
        sizes=[(min(a + rows, n1) - a) * n2 * 2 for a in starts],
        progress=progress,
    )
    return ModeMap(
        scene_name=scene.name,
        theta1_deg=t1,
        theta2_deg=t2,
        friction=mu_vec,
        joint_velocity=w,
        n_contacts=scene.n_contacts,
        sheets={s: SheetModes(mode[s.ordinal], mask[s.ordinal]) for s in SHEETS},
        reference_points=n_ref[0],
        contact_links=tuple(c.link for c in scene.contacts),
        finger_names=tuple(f.name for f in scene.fingers),
    )


def load_mode_map(path: str | Path) -> ModeMap | None:
    """The mode map kept in a ``maps.npz`` by ``dexplan map``, or None if it has none."""
    from dexplan.maps.mapset import load_maps

    maps = load_maps(path)  # refuses files that are not maps files, in one line
    with np.load(path, allow_pickle=False) as z:
        if "mode_pos" not in z.files:
            return None
        sheets = {
            str(s): SheetModes(z[f"mode_{s.file_key}"], z[f"mode_mask_{s.file_key}"])
            for s in SHEETS
        }
        friction = z["mode_friction"]
        w = z["mode_joint_velocity"]
    return ModeMap(
        scene_name=maps.scene_name,
        theta1_deg=maps.theta1_deg,
        theta2_deg=maps.theta2_deg,
        friction=friction,
        joint_velocity=w,
        n_contacts=len(maps.contact_links),
        sheets=sheets,
        reference_points=0,
        contact_links=maps.contact_links,
        finger_names=maps.finger_names,
    )
