"""dexplan's planner against OMPL's optimal planners on the default scene (not a test).

Both plan from (105, 75) to (130, 110) degrees on sheet "+" of the default scene, in the
same valid region: OMPL's state validity is dexplan's closed-form engine at each state
(label 4 on sheet "+"), its motions are checked at ``--resolution-deg``. Two objectives:

- path length in joint space (OMPL: ``PathLengthOptimizationObjective``; dexplan:
  ``objective="length"``);
- the largest smallest mu_max along the path (OMPL: a maximin "clearance" objective in
  the style of OMPL's ``MaximizeMinClearanceObjective``, whose clearance is mu_max
  evaluated by dexplan's engine along each motion for the motion's own joint-velocity
  direction; dexplan: ``objective="mu"``).

Every final path, OMPL's and dexplan's, is then measured the same way: densified to
``--measure-step-deg`` and evaluated with :func:`dexplan.planning.path_measures`
(direction of motion), and checked valid at every dense sample. Cost ratios are stated
so that a ratio >= 1 means dexplan is at least as good; time ratios are OMPL's solve
time over dexplan's planning time (maps excluded, as the maps are computed once and
shared by every plan; their time is reported too). The runs of one planner and budget
("seeds") differ by OMPL's random seed; each runs in its own process, stopped if it
overruns its budget by far (OMPL's multi-threaded PRM* can deadlock on Python callbacks).

Usage::

    pip install ompl            # 2.0.1, nanobind bindings
    python bench/ompl_compare.py [--grid 401] [--budgets 0.25 1 4 16] [--seeds 3]

Writes ``bench/results/ompl.json`` and prints a table. nanobind prints reference-leak
warnings when the interpreter exits; they are expected.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexplan._io import write_text_atomic
from dexplan.maps import BACKENDS, compute_maps
from dexplan.mechanics import VALID, analyse, grasp_labels
from dexplan.model import Scene, default_scene
from dexplan.planning import path_measures, plan_path

START = (105.0, 75.0)
GOAL = (130.0, 110.0)
SHEET = "+"
RESULTS = Path(__file__).parent / "results" / "ompl.json"


def densify(th: NDArray[np.float64], step: float) -> NDArray[np.float64]:
    """The polyline with extra points so that no segment is longer than ``step``."""
    out = [th[:1]]
    for a, b in itertools.pairwise(th):
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / step))
        t = (np.arange(1, n + 1) / n)[:, None]
        out.append(a + t * (b - a))
    return np.concatenate(out)


def measure(scene: Scene, th: NDArray[np.float64], step: float) -> dict[str, Any]:
    """Length, smallest mu_max (direction of motion) and validity of a polyline."""
    dense = densify(th, step)
    valid = grasp_labels(scene, np.radians(dense), sheet=SHEET) == VALID
    m = path_measures(scene, dense, sheet=SHEET)
    return {
        "length_deg": float(np.hypot(*np.diff(th, axis=0).T).sum()),
        "min_mu_max": float(m.min_mu_max),
        "dense_samples": int(dense.shape[0]),
        "invalid_samples": int((~valid).sum()),
        "waypoints": int(th.shape[0]),
    }


def run_dexplan(scene: Scene, grid: int, repeats: int, step: float, backend: str) -> dict[str, Any]:
    t0 = time.perf_counter()
    maps = compute_maps(scene, grid=grid, backend=backend)
    t_maps = time.perf_counter() - t0
    out: dict[str, Any] = {
        "grid": grid,
        "backend": backend,
        "maps_time_s": t_maps,
        "objectives": {},
    }
    for objective in ("length", "mu"):
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            p = plan_path(
                scene, maps, start_deg=START, goal_deg=GOAL, objective=objective, backend=backend
            )
            times.append(time.perf_counter() - t0)
        res = measure(scene, np.asarray(p.theta_deg), step)
        res.update(
            {
                "time_s": min(times),
                "times_s": times,
                "planner_min_mu_max": p.min_mu_max,
                "verified_samples": p.verified_samples,
            }
        )
        out["objectives"][objective] = res
    return out


def run_ompl(
    scene: Scene,
    *,
    planner_name: str,
    objective: str,
    budget: float,
    run: int,
    resolution_deg: float,
    step: float,
) -> dict[str, Any]:
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_ERROR)
    lo = (scene.window.theta1[0], scene.window.theta2[0])
    hi = (scene.window.theta1[1], scene.window.theta2[1])
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    for k in range(2):
        bounds.setLow(k, lo[k])
        bounds.setHigh(k, hi[k])
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    calls = {"validity": 0, "motion_cost": 0}

    def valid(state: Any) -> bool:
        calls["validity"] += 1
        th = np.radians([state[0], state[1]])
        return bool(int(grasp_labels(scene, th, sheet=SHEET)) == VALID)

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()
    extent = math.hypot(hi[0] - lo[0], hi[1] - lo[1])
    si.setStateValidityCheckingResolution(resolution_deg / extent)
    start, goal = space.allocState(), space.allocState()
    for k in range(2):
        start[k], goal[k] = START[k], GOAL[k]
    ss.setStartAndGoalStates(start, goal)

    if objective == "length":
        obj = ob.PathLengthOptimizationObjective(si)
    else:

        class MaxMinMu(ob.OptimizationObjective):
            """Maximin mu_max: like OMPL's MaximizeMinClearanceObjective, the cost of a
            motion is its worst (smallest) mu_max, evaluated along the motion for its own
            direction; costs combine by min; larger is better."""

            def __init__(self, si: Any) -> None:
                super().__init__(si)
                self.setCostThreshold(ob.Cost(math.inf))  # never satisfied: keep optimising

            def stateCost(self, s: Any) -> Any:
                r = analyse(scene, np.radians([s[0], s[1]]), sheet=SHEET)
                return ob.Cost(float(np.nan_to_num(r.mu_max, nan=0.0)))

            def motionCost(self, a: Any, b: Any) -> Any:
                calls["motion_cost"] += 1
                pa, pb = np.array([a[0], a[1]]), np.array([b[0], b[1]])
                d = pb - pa
                n = max(1, math.ceil(float(np.hypot(*d)) / resolution_deg))
                pts = pa + (np.arange(n + 1) / n)[:, None] * d
                w = d if np.any(d) else None
                r = analyse(scene, np.radians(pts), sheet=SHEET, joint_velocity=w)
                return ob.Cost(float(np.nan_to_num(r.mu_max, nan=0.0).min()))

            def combineCosts(self, c1: Any, c2: Any) -> Any:
                return ob.Cost(min(c1.value(), c2.value()))

            def isCostBetterThan(self, c1: Any, c2: Any) -> bool:
                return bool(c1.value() > c2.value())

            def identityCost(self) -> Any:
                return ob.Cost(math.inf)

            def infiniteCost(self) -> Any:
                return ob.Cost(-math.inf)

        obj = MaxMinMu(si)
    ss.setOptimizationObjective(obj)
    planner = getattr(og, planner_name)(si)
    ss.setPlanner(planner)
    t0 = time.perf_counter()
    status = ss.solve(budget)
    elapsed = time.perf_counter() - t0
    res: dict[str, Any] = {
        "planner": planner_name,
        "objective": objective,
        "budget_s": budget,
        "run": run,
        "time_s": elapsed,
        "status": str(status),
        "exact": bool(ss.haveExactSolutionPath()),
        "validity_calls": calls["validity"],
        "motion_cost_calls": calls["motion_cost"],
    }
    if ss.haveExactSolutionPath():
        path = ss.getSolutionPath()
        th = np.array(
            [[path.getState(i)[0], path.getState(i)[1]] for i in range(path.getStateCount())]
        )
        res["planner_cost"] = float(path.cost(obj).value())
        ends_ok = np.allclose(th[0], START, atol=1e-9) and np.allclose(th[-1], GOAL, atol=1e-6)
        if not ends_ok or th.shape[0] < 2:
            res["exact"] = False
            res["status"] = f"bogus path from {th[0].tolist()} to {th[-1].tolist()}"
        else:
            res.update(measure(scene, th, step))
            res["path_deg"] = th.tolist()
    return res


def _child(queue: Any, kwargs: dict[str, Any]) -> None:
    from ompl import util as ou

    ou.RNG.setSeed(kwargs.pop("rng_seed"))
    queue.put(run_ompl(default_scene(), **kwargs))


def run_isolated(timeout: float, **kwargs: Any) -> dict[str, Any]:
    """:func:`run_ompl` in a child process, stopped after ``timeout`` seconds: OMPL's
    multi-threaded planners (PRM*) can deadlock on the Python callbacks (the GIL against
    the planner's own locks), and a fresh process lets every run have its own seed."""
    import multiprocessing as mp
    import queue as queue_mod

    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    proc = ctx.Process(target=_child, args=(q, dict(kwargs)))
    proc.start()
    try:
        res: dict[str, Any] = q.get(timeout=timeout)
    except queue_mod.Empty:
        res = {
            "planner": kwargs["planner_name"],
            "objective": kwargs["objective"],
            "budget_s": kwargs["budget"],
            "run": kwargs["run"],
            "time_s": timeout,
            "status": f"stopped after {timeout:g} s (no answer: deadlock or overrun)",
            "exact": False,
        }
    proc.join(5.0)
    if proc.is_alive():
        proc.terminate()  # our own child, by its handle
        proc.join()
    return res


def _median(rows: list[dict[str, Any]], key: str) -> float:
    vals = [r[key] for r in rows if key in r]
    return float(statistics.median(vals)) if vals else math.nan


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grid", type=int, default=401, help="dexplan's grid (default 401)")
    ap.add_argument("--budgets", type=float, nargs="+", default=[0.25, 1.0, 4.0, 16.0])
    ap.add_argument("--seeds", type=int, default=3, help="runs per planner and budget")
    ap.add_argument("--rng-seed", type=int, default=1, help="run r uses OMPL seed this + r")
    ap.add_argument(
        "--timeout-factor", type=float, default=4.0, help="stop a run after factor*budget+30 s"
    )
    ap.add_argument(
        "--planners",
        nargs="+",
        default=["RRTstar", "InformedRRTstar", "BITstar", "PRMstar"],
        help="OMPL geometric planners for the length objective",
    )
    ap.add_argument(
        "--mu-planners",
        nargs="+",
        default=["RRTstar", "BITstar", "SORRTstar"],
        help="OMPL planners for the maximin mu_max objective (PRMstar and FMT hang on the "
        "Python cost callbacks, AORRTC returns a zero-length path)",
    )
    ap.add_argument("--resolution-deg", type=float, default=0.25, help="OMPL motion checks")
    ap.add_argument("--measure-step-deg", type=float, default=0.025, help="dense measure")
    ap.add_argument(
        "--backend",
        choices=BACKENDS,
        default="compiled",
        help="dexplan's engine (default compiled: both planners run warm in one process, so "
        "loading numba, which 'auto' avoids for one small plan, is not part of either time)",
    )
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args(argv)

    scene = default_scene()
    dex = run_dexplan(scene, args.grid, 3, args.measure_step_deg, args.backend)
    runs: list[dict[str, Any]] = []
    jobs = [("length", p) for p in args.planners] + [("mu", p) for p in args.mu_planners]
    for objective, planner in jobs:
        for budget in args.budgets:
            for run in range(1, args.seeds + 1):
                r = run_isolated(
                    args.timeout_factor * budget + 30.0,
                    planner_name=planner,
                    objective=objective,
                    budget=budget,
                    run=run,
                    resolution_deg=args.resolution_deg,
                    step=args.measure_step_deg,
                    rng_seed=args.rng_seed + run,
                )
                runs.append(r)
                write_text_atomic(
                    Path(args.out).with_suffix(".partial.json"),
                    json.dumps(runs, indent=2, default=float) + "\n",
                )
                print(
                    f"  {planner:<16} {objective:<6} budget {budget:>5g} s run {run}: "
                    f"{'solved' if r['exact'] else 'no exact solution'}"
                    + (
                        f", length {r['length_deg']:.3f}, min mu_max {r['min_mu_max']:.4f}"
                        f" ({r['time_s']:.2f} s)"
                        if r["exact"]
                        else f" ({r['status']})"
                    ),
                    file=sys.stderr,
                )

    summary = []
    for objective, planner in jobs:
        d = dex["objectives"][objective]
        for budget in args.budgets:
            rows = [
                r
                for r in runs
                if r["planner"] == planner
                and r["objective"] == objective
                and r["budget_s"] == budget
            ]
            solved = [r for r in rows if r["exact"]]
            answered = [r for r in rows if "validity_calls" in r]  # not stopped
            entry: dict[str, Any] = {
                "planner": planner,
                "objective": objective,
                "budget_s": budget,
                "solved": f"{len(solved)}/{len(rows)}",
                "time_s": _median(answered, "time_s"),
                "time_ratio": _median(answered, "time_s") / d["time_s"],
            }
            if solved:
                if objective == "length":
                    best = min(r["length_deg"] for r in solved)
                    med = _median(solved, "length_deg")
                    entry.update(
                        {
                            "median_length_deg": med,
                            "best_length_deg": best,
                            "cost_ratio_median": med / d["length_deg"],
                            "cost_ratio_best": best / d["length_deg"],
                        }
                    )
                else:
                    best = max(r["min_mu_max"] for r in solved)
                    med = _median(solved, "min_mu_max")
                    entry.update(
                        {
                            "median_min_mu_max": med,
                            "best_min_mu_max": best,
                            "cost_ratio_median": d["min_mu_max"] / med if med > 0 else math.inf,
                            "cost_ratio_best": d["min_mu_max"] / best if best > 0 else math.inf,
                        }
                    )
                entry["invalid_samples_max"] = max(r["invalid_samples"] for r in solved)
            summary.append(entry)

    doc = {
        "scene": scene.name,
        "start_deg": START,
        "goal_deg": GOAL,
        "sheet": SHEET,
        "ompl_resolution_deg": args.resolution_deg,
        "measure_step_deg": args.measure_step_deg,
        "dexplan": dex,
        "summary": summary,
        "runs": runs,
        "note": "cost_ratio >= 1: dexplan at least as good; time_ratio: OMPL time / dexplan time",
    }
    write_text_atomic(args.out, json.dumps(doc, indent=2, default=float) + "\n")

    print(
        f"dexplan (grid {args.grid}; maps {dex['maps_time_s']:.2f} s, computed once, not counted):"
    )
    for objective, d in dex["objectives"].items():
        print(
            f"  {objective:<6} plan {d['time_s']:.3f} s: length {d['length_deg']:.3f} deg, "
            f"min mu_max {d['min_mu_max']:.4f} (dense), {d['invalid_samples']} invalid of "
            f"{d['dense_samples']} dense samples"
        )
    print(
        f"{'planner':<16} {'obj':<6} {'budget':>7} {'solved':>7} {'cost (median/best)':>22} "
        f"{'cost ratio med/best':>20} {'time ratio':>11} {'invalid':>8}"
    )
    for e in summary:
        if "cost_ratio_median" in e:
            key = "length_deg" if e["objective"] == "length" else "min_mu_max"
            cost = f"{e['median_' + key]:.4g} / {e['best_' + key]:.4g}"
            ratio = f"{e['cost_ratio_median']:.3f} / {e['cost_ratio_best']:.3f}"
            inv = str(e["invalid_samples_max"])
        else:
            cost, ratio, inv = "-", "-", "-"
        print(
            f"{e['planner']:<16} {e['objective']:<6} {e['budget_s']:>6g}s {e['solved']:>7} "
            f"{cost:>22} {ratio:>20} {e['time_ratio']:>10.1f}x {inv:>8}"
        )
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
