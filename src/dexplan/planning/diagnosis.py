"""Diagnosis of a planning request: the sheet of start and goal, and why an end cannot be
planned from (its label, the reason, the nearest valid configuration).

Examples
--------
>>> from dexplan.engine import NumpyEngine
>>> from dexplan.maps import compute_maps
>>> from dexplan.mechanics import DEFAULT_TOLERANCES, as_friction
>>> from dexplan.model import default_scene
>>> scene = default_scene()
>>> maps = compute_maps(scene, grid=41)
>>> eng = NumpyEngine(scene, friction=as_friction(0.0, 3), tol=DEFAULT_TOLERANCES)
>>> str(choose_sheet(eng, maps, np.array([105.0, 75.0]), np.array([130.0, 110.0]), None))
'+'
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from dexplan.engine import Engine
from dexplan.errors import NoPathError, PlanningError
from dexplan.maps import MapSet, fmt_deg
from dexplan.mechanics import SHEETS, VALID, Sheet, check_sheet, why_invalid

__all__ = ["choose_sheet", "invalid_end", "nearest_valid"]

Array = NDArray[np.float64]


def nearest_valid(maps: MapSet, theta: Array, sheets: Sequence[Sheet]) -> str:
    """A sentence naming the valid grid configuration nearest to ``theta`` (degrees)."""
    best: tuple[float, Sheet, Array] | None = None
    t1, t2 = maps.theta1_deg, maps.theta2_deg
    for s in sheets:
        i, j = np.nonzero(maps.sheets[s].valid)
        if i.size == 0:
            continue
        d2 = (t1[i] - theta[0]) ** 2 + (t2[j] - theta[1]) ** 2
        k = int(np.argmin(d2))
        if best is None or d2[k] < best[0]:
            best = (float(d2[k]), s, np.array([t1[i[k]], t2[j[k]]]))
    if best is None:
        return f"no valid configuration on sheet(s) {', '.join(sheets)} of the grid"
    return f"nearest valid configuration on the grid: {fmt_deg(best[2])} on sheet '{best[1]}'"


def invalid_end(
    engine: Engine, maps: MapSet, name: str, theta: Array, sheets: Sequence[Sheet]
) -> PlanningError:
    """The error for an end (``name``: "start" or "goal") that is not a valid grasp on
    any of ``sheets``."""
    reasons = "; ".join(
        f"sheet '{s}': {why_invalid(engine.scene, theta, sheet=s, tol=engine.tol)}" for s in sheets
    )
    return PlanningError(
        f"{name} {fmt_deg(theta)} is not a valid grasp ({reasons}); "
        f"{nearest_valid(maps, theta, sheets)}"
    )


def _valid_ends(
    engine: Engine, start: Array, goal: Array, sheets: Sequence[Sheet]
) -> dict[Sheet, NDArray[np.bool_]]:
    """Per sheet: whether start and goal are valid grasps on it, shape (2,)."""
    ends = np.radians(np.stack([start, goal]))
    return {s: engine.labels(ends, s) == VALID for s in sheets}


def choose_sheet(
    engine: Engine, maps: MapSet, start: Array, goal: Array, sheet: str | None
) -> Sheet:
    """The sheet to plan on: ``sheet``, or the first on which both ends are valid grasps.

    Raises
    ------
    PlanningError
        An end is not a valid grasp (on ``sheet``, or on any sheet).
    NoPathError
        Start and goal are valid only on different sheets (they meet only at the fold).
    """
    first = SHEETS[0] if sheet is None else check_sheet(sheet)
    valid = _valid_ends(engine, start, goal, [first])
    if valid[first].all():  # the usual case: the sheet looked at first is the answer
        return first
    valid.update(_valid_ends(engine, start, goal, [s for s in SHEETS if s != first]))
    s_ok = [s for s in SHEETS if valid[s][0]]
    g_ok = [s for s in SHEETS if valid[s][1]]
    if sheet is not None:
        for name, th, ok in (("start", start, s_ok), ("goal", goal, g_ok)):
            if first not in ok:
                err = invalid_end(engine, maps, name, th, [first])
                if ok:
                    msg = f"{err} (it is valid on sheet '{ok[0]}')"
                    if name == "goal" and s_ok and ok[0] not in s_ok:
                        raise NoPathError(msg)
                    raise PlanningError(msg)
                raise err
        return first
    if not s_ok:
        raise invalid_end(engine, maps, "start", start, SHEETS)
    common = [s for s in s_ok if s in g_ok]
    if common:
        return common[0]
    if g_ok:
        raise NoPathError(
            f"start {fmt_deg(start)} is valid only on sheet '{s_ok[0]}' and goal "
            f"{fmt_deg(goal)} only on sheet '{g_ok[0]}': the sheets meet only at the "
            "singular fold, so no path inside one sheet joins them"
        )
    raise invalid_end(engine, maps, "goal", goal, s_ok)
