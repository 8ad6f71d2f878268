"""Benchmark of the grid graph's move sets (issue 14): how close more directions of
motion bring ``plan`` to the any-angle optimum, and what they cost.

For nine start-goal pairs of the default scene (both ways along the valid band), plan
``mu`` and ``margin`` at grid 401 with every connectivity of
:data:`dexplan.planning.MOVES` (8 ... 80 directions): the exact grid optimum
(``smooth=False``) and the returned plan (straightened and refined, the default), each
with its planning time (maps computed once, outside the timing; the first plan of a
connectivity includes nothing else that is cached across plans).

Optionally (``--reference``) an independent any-angle reference: a widest path over
moves from every valid node of grid 201 to every grid node within ``R`` steps (all
primitive moves with ``max(|di|, |dj|) <= R``; ``R = 8``: 176 directions), each move's
value the worst of its mechanics sampled densely along its segment for its own direction
(``per_step`` samples per grid step; an invalid sample refuses the move), the exact start
and goal joined by straight pieces to the nodes within ``R`` steps. It judges the same
thing as a plan's reported bottleneck (the worst value along the path for its own
direction of motion), with more directions, at a coarser grid.

Run ``python bench/directions.py [--reference] [--json out.json]``.
"""

from __future__ import annotations

import argparse
import heapq
import json
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: The nine start-goal pairs (degrees): four ways out and back, one more.
PAIRS: tuple[tuple[tuple[float, float], tuple[float, float]], ...] = (
    ((105.0, 75.0), (130.0, 110.0)),
    ((130.0, 110.0), (105.0, 75.0)),
    ((110.0, 80.0), (125.0, 100.0)),
    ((125.0, 100.0), (110.0, 80.0)),
    ((100.0, 72.0), (132.0, 118.0)),
    ((132.0, 118.0), (100.0, 72.0)),
    ((115.0, 85.0), (128.0, 105.0)),
    ((128.0, 105.0), (115.0, 85.0)),
    ((108.0, 78.0), (120.0, 95.0)),
)
#: The objectives measured and the field of their reported bottleneck.
OBJECTIVES: tuple[str, ...] = ("mu", "margin")
#: Analysis field of each objective (for the reference).
FIELDS: dict[str, str] = {"mu": "mu_max", "margin": "velocity_margin_deg"}


def run_plans(
    grid: int = 401,
    connectivities: Sequence[int] | None = None,
    pairs: Sequence[tuple[tuple[float, float], tuple[float, float]]] = PAIRS,
    objectives: Sequence[str] = OBJECTIVES,
) -> list[dict[str, Any]]:
    """Plan every pair with every objective and connectivity, with and without
    smoothing.

    Parameters
    ----------
    grid : int
        Grid points per axis of the maps.
    connectivities : sequence of int, optional
        Default: every key of :data:`dexplan.planning.MOVES`.
    pairs : sequence of (start, goal)
    objectives : sequence of str

    Returns
    -------
    list of dict
        One row per (pair, objective, connectivity): ``grid_value``, ``grid_s`` (the exact
        grid optimum, ``smooth=False``) and ``value``, ``s`` (the returned plan), the
        plan's length (degrees) and replans.
    """
    from dexplan.maps import compute_maps
    from dexplan.model import default_scene
    from dexplan.planning import MOVES, plan_path

    scene = default_scene()
    maps = compute_maps(scene, grid=grid)
    conns = list(MOVES) if connectivities is None else list(connectivities)
    # load/compile whatever the first plan loads, outside the timing
    plan_path(scene, maps, start_deg=PAIRS[0][0], goal_deg=PAIRS[0][1], objective="mu")
    rows: list[dict[str, Any]] = []
    for start, goal in pairs:
        for obj in objectives:
            for c in conns:
                row: dict[str, Any] = {
                    "start": list(start),
                    "goal": list(goal),
                    "objective": obj,
                    "connectivity": c,
                }
                for smooth, key in ((False, "grid_"), (True, "")):
                    t = time.perf_counter()
                    p = plan_path(
                        scene,
                        maps,
                        start_deg=start,
                        goal_deg=goal,
                        objective=obj,
                        connectivity=c,
                        smooth=smooth,
                    )
                    row[f"{key}s"] = time.perf_counter() - t
                    row[f"{key}value"] = float(p.objective_value)
                    row[f"{key}length_deg"] = float(p.measures.length_deg)
                    row[f"{key}replans"] = int(p.replans)
                rows.append(row)
                print(
                    f"{start} -> {goal} {obj:6s} c={c:2d}: grid {row['grid_value']:.4f} "
                    f"({row['grid_s']:.2f} s), plan {row['value']:.4f} ({row['s']:.2f} s)",
                    flush=True,
                )
    return rows


def _primitive_moves(reach: int) -> list[tuple[int, int]]:
    """Every primitive (di, dj) with ``max(|di|, |dj|) <= reach`` (independent of the
    library's move sets)."""
    return [
        (di, dj)
        for di in range(-reach, reach + 1)
        for dj in range(-reach, reach + 1)
        if (di, dj) != (0, 0) and math.gcd(di, dj) == 1
    ]


def any_angle_reference(
    start: tuple[float, float],
    goal: tuple[float, float],
    *,
    grid: int = 201,
    reach: int = 8,
    per_step: int = 4,
    objectives: Sequence[str] = OBJECTIVES,
) -> dict[str, Any]:
    """The any-angle reference of one pair (see the module docs).

    Parameters
    ----------
    start, goal : (float, float)
        Degrees.
    grid : int
        Grid points per axis.
    reach : int
        Longest move, grid steps (maximum norm).
    per_step : int
        Samples per grid step along each move (along the axis it advances most on).
    objectives : sequence of str
        Objectives of :data:`FIELDS` (all maximised).

    Returns
    -------
    dict
        Per objective the widest path's bottleneck, and the seconds it took (the
        evaluation shared by the objectives counted once, in ``s``).
    """
    from dexplan.maps import compute_maps
    from dexplan.mechanics import VALID
    from dexplan.model import default_scene
    from dexplan.planning.planner import Planner, PlanRequest

    t0 = time.perf_counter()
    scene = default_scene()
    maps = compute_maps(scene, grid=grid)
    pl = Planner(scene, maps, PlanRequest(start_deg=start, goal_deg=goal))
    engine, sheet, g = pl.engine, pl.sheet, pl.grid
    valid = maps.sheets[str(sheet)].valid
    cells = np.argwhere(valid)
    n = cells.shape[0]
    index = np.full(valid.shape, -1, dtype=np.int64)
    index[cells[:, 0], cells[:, 1]] = np.arange(n)
    pos = g.points_deg(cells)  # (n, 2) degrees
    step = np.asarray(g.step, dtype=np.float64)
    s_node, g_node = n, n + 1
    src: list[NDArray[np.int64]] = []
    dst: list[NDArray[np.int64]] = []
    vals: dict[str, list[Array]] = {o: [] for o in objectives}

    def worst_along(a: Array, b: Array) -> dict[str, Array]:
        """Per straight piece a[p] -> b[p] (degrees): the worst value of each objective
        over dense samples for its own direction (-inf if a sample is not valid)."""
        d = b - a
        cells_long = np.max(np.abs(d) / step, axis=1)
        still = cells_long == 0.0  # an end on a node: no motion, no limit
        if still.any():
            d = np.where(still[:, None], 1.0, d)  # any direction, overwritten below
        k = max(1, math.ceil(float(cells_long.max()) * per_step - 1e-9))
        ts = np.linspace(0.0, 1.0, k + 1)
        pts = a[:, None, :] + ts[None, :, None] * d[:, None, :]  # (m, k + 1, 2)
        w = np.radians(np.broadcast_to(d[:, None, :], pts.shape)).reshape(-1, 2)
        r = engine.analyse(np.radians(pts.reshape(-1, 2)), w, sheet)
        ok = (np.asarray(r.label) == VALID).reshape(pts.shape[:2])
        out = {}
        for o in objectives:
            v = np.asarray(getattr(r, FIELDS[o]), dtype=np.float64).reshape(pts.shape[:2])
            v = np.where(ok & ~np.isnan(v), v, -np.inf)
            out[o] = np.where(still, np.inf, v.min(axis=1))
        return out

    n1, n2 = valid.shape
    for di, dj in _primitive_moves(reach):
        ti, tj = cells[:, 0] + di, cells[:, 1] + dj
        inside = (ti >= 0) & (ti < n1) & (tj >= 0) & (tj < n2)
        tgt = np.full(n, -1, dtype=np.int64)
        tgt[inside] = index[ti[inside], tj[inside]]
        p = np.flatnonzero(tgt >= 0)
        if not p.size:
            continue
        w = worst_along(pos[p], pos[tgt[p]])
        src.append(p)
        dst.append(tgt[p])
        for o in objectives:
            vals[o].append(w[o])
    # the exact ends, joined to the nodes within `reach` steps
    sp, gp = np.asarray(start, dtype=np.float64), np.asarray(goal, dtype=np.float64)
    for end, node in ((sp, s_node), (gp, g_node)):
        near = np.flatnonzero(np.max(np.abs(pos - end) / step, axis=1) <= reach)
        if not near.size:
            continue
        if node == s_node:
            w = worst_along(np.broadcast_to(end, (near.size, 2)), pos[near])
            src.append(np.full(near.size, node, dtype=np.int64))
            dst.append(near)
        else:
            w = worst_along(pos[near], np.broadcast_to(end, (near.size, 2)))
            src.append(near)
            dst.append(np.full(near.size, node, dtype=np.int64))
        for o in objectives:
            vals[o].append(w[o])
    s_all, d_all = np.concatenate(src), np.concatenate(dst)
    out: dict[str, Any] = {"grid": grid, "reach": reach, "per_step": per_step, "edges": 0}
    for o in objectives:
        v = np.concatenate(vals[o])
        keep = v > -np.inf
        out[o] = _widest(n + 2, s_all[keep], d_all[keep], v[keep], s_node, g_node)
        out["edges"] = int(keep.sum())
    out["s"] = time.perf_counter() - t0
    return out


def _widest(
    n: int, src: NDArray[np.int64], dst: NDArray[np.int64], v: Array, s: int, g: int
) -> float:
    """The widest-path (largest bottleneck) value from s to g in a directed graph, by a
    max-heap Dijkstra (-inf: unreachable)."""
    order = np.argsort(src, kind="stable")
    src, dst, v = src[order], dst[order], v[order]
    first = np.searchsorted(src, np.arange(n + 1))
    best = np.full(n, -np.inf)
    best[s] = np.inf
    heap = [(-np.inf, s)]
    done = np.zeros(n, dtype=bool)
    while heap:
        neg, u = heapq.heappop(heap)
        if done[u]:
            continue
        done[u] = True
        if u == g:
            return float(-neg)
        lo, hi = first[u], first[u + 1]
        cand = np.minimum(-neg, v[lo:hi])
        for t, c in zip(dst[lo:hi].tolist(), cand.tolist(), strict=True):
            if c > best[t]:
                best[t] = c
                heapq.heappush(heap, (-c, t))
    return -math.inf


def table(rows: list[dict[str, Any]], refs: dict[str, dict[str, Any]] | None = None) -> str:
    """A Markdown table: per pair and objective, the plan's bottleneck (and the grid
    optimum's) and time per connectivity, and the reference if computed."""
    conns = sorted({r["connectivity"] for r in rows})
    head = "| pair | obj | " + " | ".join(f"c={c}: plan / grid (s)" for c in conns)
    head += " | any-angle ref (s) |" if refs else " |"
    lines = [head, "|" + "---|" * (2 + len(conns) + (1 if refs else 0))]
    keys = list(dict.fromkeys((tuple(r["start"]), tuple(r["goal"]), r["objective"]) for r in rows))
    for start, goal, obj in keys:
        cells = []
        for c in conns:
            (r,) = [
                x
                for x in rows
                if tuple(x["start"]) == start
                and tuple(x["goal"]) == goal
                and x["objective"] == obj
                and x["connectivity"] == c
            ]
            f = ".4f" if obj == "mu" else ".2f"
            cells.append(
                f"{r['value']:{f}} / {r['grid_value']:{f}} ({r['s']:.2f} / {r['grid_s']:.2f})"
            )
        name = f"({start[0]:g}, {start[1]:g}) -> ({goal[0]:g}, {goal[1]:g})"
        line = f"| {name} | {obj} | " + " | ".join(cells)
        if refs:
            ref = refs[name]
            line += f" | {ref[obj]:.4g} ({ref['s']:.1f}) |"
        else:
            line += " |"
        lines.append(line)
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    """Command line: plan the pairs, print the table, optionally write JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--grid", type=int, default=401)
    ap.add_argument("--connectivity", type=int, nargs="*", default=None)
    ap.add_argument("--reference", action="store_true", help="the any-angle reference too")
    ap.add_argument("--ref-grid", type=int, default=201)
    ap.add_argument("--reach", type=int, default=8)
    ap.add_argument("--per-step", type=int, default=4)
    ap.add_argument("--json", default=None, help="write the rows and references here")
    ap.add_argument("--no-plans", action="store_true", help="only the reference")
    a = ap.parse_args(argv)
    rows = [] if a.no_plans else run_plans(a.grid, a.connectivity)
    if a.json:
        with open(a.json, "w", encoding="utf-8") as fh:
            json.dump({"rows": rows, "references": None}, fh, indent=1)
    refs: dict[str, dict[str, Any]] | None = None
    if a.reference:
        refs = {}
        for start, goal in PAIRS:
            name = f"({start[0]:g}, {start[1]:g}) -> ({goal[0]:g}, {goal[1]:g})"
            refs[name] = any_angle_reference(
                start, goal, grid=a.ref_grid, reach=a.reach, per_step=a.per_step
            )
            print(name, refs[name], flush=True)
    if rows:
        print(table(rows, refs))
    if a.json:
        with open(a.json, "w", encoding="utf-8") as fh:
            json.dump({"rows": rows, "references": refs}, fh, indent=1)


if __name__ == "__main__":  # pragma: no cover
    main()
