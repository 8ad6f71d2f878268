"""Benchmark of the any-angle planner (issue 14): values against the grid graph, the
proven bound and an independent dense reference; time against grid size; the compiled
search against its pure-Python brute force.

For the nine start-goal pairs of ``bench/directions.py`` on the default scene:

1. ``values``: at each grid size, ``plan --objective mu`` (and ``margin``) with
   ``method="grid"`` (32 directions) and ``method="any-angle"`` (the default: reach 12,
   368 directions, zigzags), each plan's reported bottleneck (measured along the path
   for its own direction of motion), the endpoint bound, the gap, and the planning time
   (maps computed once per grid, outside the timing; the first plan warms numba).
2. ``reference`` (``--reference``): ``bench/directions.py``'s independent any-angle
   reference (widest path over moves to every node within 8 steps at grid 201, each move
   sampled densely with the closed-form engine) on the same pairs.
3. ``kernel``: the compiled search against :func:`dexplan.planning.anyangle.reference_search`
   (a breadth-first search per level over explicitly listed edges) on a small grid, the
   same answer in both, and the ratio of their times.

Run ``python bench/anyangle.py [--grids 101 201 401 801] [--reference] [--json out.json]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).parent))

from dexplan.maps import compute_maps
from dexplan.model import default_scene
from dexplan.planning import plan_bounded
from directions import PAIRS, any_angle_reference

OBJECTIVES = ("mu", "margin")


def values(grids: list[int], objectives: tuple[str, ...] = OBJECTIVES) -> list[dict[str, Any]]:
    """Per grid, pair, objective and method: the plan's value, bound and time."""
    scene = default_scene()
    rows: list[dict[str, Any]] = []
    for g in grids:
        maps = compute_maps(scene, grid=g)
        # warm both searches' compiled code (not timed)
        plan_bounded(scene, maps, start_deg=PAIRS[0][0], goal_deg=PAIRS[0][1], objectives=["mu"])
        for start, goal in PAIRS:
            for method in ("grid", "any-angle"):
                t = time.perf_counter()
                out = plan_bounded(
                    scene,
                    maps,
                    start_deg=start,
                    goal_deg=goal,
                    objectives=list(objectives),
                    method=method,
                    grid_bound=False,
                )
                seconds = time.perf_counter() - t
                for o in objectives:
                    p, b = out.paths[o], out.bounds[o]
                    rows.append(
                        {
                            "grid": g,
                            "start": start,
                            "goal": goal,
                            "objective": o,
                            "method": method,
                            "value": p.objective_value,
                            "bound": b.endpoint,
                            "gap_percent": 100.0 * b.gap(p.objective_value),
                            "plan_s": out.seconds["plans"],
                            "total_s": seconds,
                        }
                    )
        print(f"grid {g} done", file=sys.stderr, flush=True)
    return rows


def kernel_ratio(grid: int = 61, reach: int = 6) -> dict[str, Any]:
    """The compiled search and the brute force on one small problem."""
    from dexplan.planning.anyangle import reference_search
    from dexplan.planning.objectives import objective
    from dexplan.planning.planner import Planner, PlanRequest

    scene = default_scene()
    maps = compute_maps(scene, grid=grid, backend="numpy")
    pl = Planner(scene, maps, PlanRequest(start_deg=PAIRS[1][0], goal_deg=PAIRS[1][1], reach=reach))
    sa, obj = pl.search, objective("mu")
    s, g = pl._s_cell, pl._g_cell
    sa.route(obj, s, g)  # compile
    t = time.perf_counter()
    r = sa.route(obj, s, g)
    t_kernel = time.perf_counter() - t
    t = time.perf_counter()
    want = reference_search(sa, obj, s, g)
    t_ref = time.perf_counter() - t
    assert r is not None
    return {
        "grid": grid,
        "reach": reach,
        "cells": int(sa.region.cells.shape[0]),
        "value_kernel": r.value,
        "value_reference": want,
        "kernel_s": t_kernel,
        "reference_s": t_ref,
        "speedup": t_ref / t_kernel,
    }


def table(rows: list[dict[str, Any]], refs: dict[str, Any] | None) -> str:
    out = []
    for g in sorted({r["grid"] for r in rows}):
        for o in sorted({r["objective"] for r in rows}):
            out.append(f"grid {g}, {o}: pair  grid(32)  any-angle  bound  gap%  ref  t_grid  t_any")
            sel = [r for r in rows if r["grid"] == g and r["objective"] == o]
            for start, goal in PAIRS:
                a = {r["method"]: r for r in sel if r["start"] == start and r["goal"] == goal}
                key = f"{start}->{goal}"
                ref = refs.get(key, {}).get(o) if refs else None
                out.append(
                    f"  {key}  {a['grid']['value']:.4f}  {a['any-angle']['value']:.4f}  "
                    f"{a['any-angle']['bound']:.4f}  {a['any-angle']['gap_percent']:.1f}  "
                    f"{'' if ref is None else f'{ref:.4f}'}  {a['grid']['plan_s']:.2f}  "
                    f"{a['any-angle']['plan_s']:.2f}"
                )
            t_any = [r["plan_s"] for r in sel if r["method"] == "any-angle"]
            t_grid = [r["plan_s"] for r in sel if r["method"] == "grid"]
            out.append(
                f"  median planning time: grid {statistics.median(t_grid):.2f} s, any-angle "
                f"{statistics.median(t_any):.2f} s (both objectives of a pair together)"
            )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grids", type=int, nargs="+", default=[101, 201, 401])
    ap.add_argument("--reference", action="store_true")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    res: dict[str, Any] = {"kernel": kernel_ratio()}
    print(json.dumps(res["kernel"]), flush=True)
    res["values"] = values(args.grids)
    refs = None
    if args.reference:
        refs = {}
        for start, goal in PAIRS:
            r = any_angle_reference(start, goal)
            refs[f"{start}->{goal}"] = {o: float(r[o]) for o in OBJECTIVES if o in r}
        res["reference"] = refs
    print(table(res["values"], refs))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
