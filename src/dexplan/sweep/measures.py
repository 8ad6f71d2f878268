"""What a sweep measures of one design, with the library's own functions.

Per design (its scene's own friction for forces, torques and plans):

* maps (:func:`~dexplan.maps.compute_maps`) on the spec's grid over the scene's analysis
  window, and from them (:func:`~dexplan.maps.region_summary`) per sheet ``pos`` / ``neg``
  the valid area fraction, the valid region's connected components and its holes;
* the range (min and max over the valid region, infinite values left out, as in the map
  command's summary) of every per-sheet map quantity: ``mu_max``,
  ``velocity_margin_deg``, ``det_wn``, ``normal_force_c<i>``, ``tangential_force_c<i>``
  (contact i, 1-based, in the scene's contact order) and ``joint_torque_j<j>``;
* with a start and goal, the best bottleneck ``best_mu`` (objective ``mu``) and
  ``best_margin_deg`` (objective ``margin``) of :func:`~dexplan.planning.plan_bounded`,
  and ``plan_sheet``; null, with the planner's reason in ``plan_error``, where the start
  or goal is not a valid grasp or the two are not connected;
* with ``formations``, ``formations_valid``: the formations with valid cells
  (:func:`~dexplan.formations.cell_atlas`);
* ``seconds``: the time taken.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from dexplan.errors import DexplanError
from dexplan.model import Scene, scene_from_toml

__all__ = [
    "MEASURE_COLUMNS",
    "RANGED",
    "SHEET_SUFFIX",
    "Settings",
    "default_backend",
    "measure_batch",
    "measure_columns",
    "measure_scene",
]

#: Column suffix per sheet.
SHEET_SUFFIX = {"+": "pos", "-": "neg"}

#: Settings shared by every design of a sweep (plain data: sent to the workers).
Settings = dict[str, Any]

#: The per-sheet quantities whose range over the valid region is measured:
#: name -> (SheetMaps field, per contact / per joint / scalar).
RANGED: dict[str, tuple[str, str]] = {
    "mu_max": ("mu_max", ""),
    "velocity_margin_deg": ("velocity_margin_deg", ""),
    "det_wn": ("det_wn", ""),
    "normal_force": ("normal_forces", "c"),
    "tangential_force": ("tangential_forces", "c"),
    "joint_torque": ("joint_torques", "j"),
}


def measure_columns(n_contacts: int = 3, n_joints: int = 2) -> list[tuple[str, str]]:
    """The measure columns in order, each ``(name, kind)`` with kind "float", "int" or
    "str" (every one nullable)."""
    cols: list[tuple[str, str]] = []
    for s in SHEET_SUFFIX.values():
        cols += [(f"valid_fraction_{s}", "float"), (f"components_{s}", "int")]
        cols.append((f"holes_{s}", "int"))
    for s in SHEET_SUFFIX.values():
        for name, (_, per) in RANGED.items():
            n = {"": 1, "c": n_contacts, "j": n_joints}[per]
            for k in range(n):
                q = name if not per else f"{name}_{per}{k + 1}"
                cols += [(f"{q}_min_{s}", "float"), (f"{q}_max_{s}", "float")]
    cols += [("plan_sheet", "str"), ("best_mu", "float"), ("best_margin_deg", "float")]
    cols += [("plan_error", "str"), ("formations_valid", "int")]
    return cols


#: The measure columns of today's scenes (three contacts, two joints).
MEASURE_COLUMNS = measure_columns()


def _range(a: np.ndarray, valid: np.ndarray) -> tuple[float | None, float | None]:
    vals = np.asarray(a, dtype=np.float64)[valid]
    fin = vals[np.isfinite(vals)]
    if not fin.size:
        return None, None
    return float(fin.min()), float(fin.max())


def _friction(scene: Scene) -> float | list[float]:
    mus = scene.friction_coefficients
    return float(mus[0]) if all(m == mus[0] for m in mus) else [float(m) for m in mus]


def map_measures(maps: Any) -> dict[str, Any]:
    """The region and range columns of a :class:`~dexplan.maps.MapSet`."""
    from dexplan.maps import region_summary

    row: dict[str, Any] = {}
    summary = region_summary(maps)
    for sheet, s in SHEET_SUFFIX.items():
        d = summary["sheets"][sheet]
        row[f"valid_fraction_{s}"] = float(d["labels"]["valid"]["area_fraction"])
        row[f"components_{s}"] = int(d["n_components"])
        row[f"holes_{s}"] = int(d["n_holes"])
    for sheet, s in SHEET_SUFFIX.items():
        sm = maps.sheets[sheet]
        valid = sm.valid
        for name, (field, per) in RANGED.items():
            arr = np.asarray(getattr(sm, field))
            if not per:
                row[f"{name}_min_{s}"], row[f"{name}_max_{s}"] = _range(arr, valid)
                continue
            for k in range(arr.shape[-1]):
                q = f"{name}_{per}{k + 1}"
                row[f"{q}_min_{s}"], row[f"{q}_max_{s}"] = _range(arr[..., k], valid)
    return row


def default_backend() -> str:
    """The engine a sweep uses: "compiled" when numba is installed (the planner's dense
    checks are 3-5x faster with it at grid 101, with the same results), else "numpy"."""
    import importlib.util

    return "compiled" if importlib.util.find_spec("numba") is not None else "numpy"


def plan_measures(
    scene: Scene,
    maps: Any,
    start: Sequence[float],
    goal: Sequence[float],
    *,
    backend: str = "auto",
) -> dict[str, Any]:
    """``best_mu``, ``best_margin_deg``, ``plan_sheet`` and ``plan_error`` (None on
    success) of the bottleneck plans from ``start`` to ``goal`` (degrees)."""
    from dexplan.planning import plan_bounded

    row: dict[str, Any] = {"plan_sheet": None, "best_mu": None, "best_margin_deg": None}
    try:
        res = plan_bounded(
            scene,
            maps,
            start_deg=list(start),
            goal_deg=list(goal),
            objectives=("mu", "margin"),
            bounds=False,
            mu=_friction(scene),
            backend=backend,
        )
    except DexplanError as exc:  # an end that is not a valid grasp, or no path
        row["plan_error"] = str(exc)
        return row
    mu_plan, margin_plan = res.paths["mu"], res.paths["margin"]
    row["plan_sheet"] = str(mu_plan.sheet)
    row["best_mu"] = float(mu_plan.objective_value)
    row["best_margin_deg"] = float(margin_plan.objective_value)
    row["plan_error"] = None
    return row


def measure_scene(scene: Scene, settings: Settings) -> dict[str, Any]:
    """Every measure column of one valid scene (``seconds``, ``status`` not included).

    ``settings``: ``grid`` (int), ``start`` and ``goal`` (degrees or None),
    ``formations`` (bool), optionally ``workers`` (threads of the maps, default 1) and
    ``backend`` (the engine of maps, plans and formations, default "auto").
    """
    from dexplan.maps import compute_maps

    workers = int(settings.get("workers", 1))
    backend = str(settings.get("backend", "auto"))
    maps = compute_maps(
        scene, grid=settings["grid"], mu=_friction(scene), workers=workers, backend=backend
    )
    row = map_measures(maps)
    start, goal = settings.get("start"), settings.get("goal")
    if start is not None and goal is not None:
        row.update(plan_measures(scene, maps, start, goal, backend=backend))
    else:
        row.update({"plan_sheet": None, "best_mu": None, "best_margin_deg": None})
        row["plan_error"] = None
    row["formations_valid"] = None
    if settings.get("formations"):
        from dexplan.formations import cell_atlas

        atlas = cell_atlas(scene, grid=settings["grid"], workers=workers, backend=backend)
        row["formations_valid"] = sum(1 for r in atlas.regions if r.any_valid)
    return row


def measure_batch(items: Sequence[tuple[str, str]], settings: Settings) -> list[dict[str, Any]]:
    """Measure a batch of designs: ``items`` are ``(key, canonical scene TOML)``. One
    dict per design: ``key``, ``status`` ("ok" / "error"), ``error``, ``seconds`` and
    the measures (an unexpected failure of one design is its error row, not the batch's).

    This is the task a sweep sends to its Dask workers.
    """
    rows = []
    for key, toml in items:
        t0 = time.perf_counter()
        row: dict[str, Any] = {"key": key}
        try:
            scene = scene_from_toml(toml, source=f"design {key[:12]}")
            row.update(measure_scene(scene, settings))
            row["status"], row["error"] = "ok", None
        except MemoryError:
            raise
        except Exception as exc:  # one design's failure must not lose its batch
            row["status"], row["error"] = "error", f"{type(exc).__name__}: {exc}"
        row["seconds"] = time.perf_counter() - t0
        rows.append(row)
    return rows
