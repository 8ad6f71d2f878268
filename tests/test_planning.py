"""The intra-cell planner: exactness against brute force, direction-aware mechanics,
dense verification and replanning, constraints and errors."""

from __future__ import annotations

import importlib.util
import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import fields, is_dataclass, replace
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

import dexplan.planning as planning
from dexplan.engine import NumpyEngine
from dexplan.errors import ConfigurationError, NoPathError, PlanningError, VerificationError
from dexplan.maps import MapSet, compute_maps
from dexplan.mechanics import VALID, analyse, grasp_labels
from dexplan.model import Scene
from dexplan.planning import (
    MOVES,
    OBJECTIVES,
    Kind,
    best_route,
    path_measures,
    plan_path,
    plan_paths,
    route_graph,
    smoothing,
)
from dexplan.planning.graph import solve_route
from dexplan.planning.verification import SHORTCUT_ROUNDING

START, GOAL = (105.0, 75.0), (130.0, 110.0)

# A small window of the default scene's valid band on which start and goal are grid points
# (step 2.5 degrees): small enough for brute force, large enough to have detours.
WINDOW = {"grid": (15, 19), "theta1": (100.0, 135.0), "theta2": (70.0, 115.0)}


@pytest.fixture(scope="module")
def small_maps(scene: Scene) -> MapSet:
    return compute_maps(scene, workers=1, **WINDOW)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def maps101(scene: Scene) -> MapSet:
    return compute_maps(scene, grid=101, workers=1)


# ----------------------------------------------------------------------------
# brute force references
# ----------------------------------------------------------------------------

MAXIMISED = {"mu": "mu_max", "margin": "velocity_margin_deg", "grip": "min_normal_force"}
MINIMISED = {"force": "max_normal_force", "torque": "max_abs_joint_torque"}


def simple_paths(n: int, edges: dict[tuple[int, int], int], s: int, g: int) -> list[list[int]]:
    """Every simple path from s to g as a list of edge indices (exhaustive DFS)."""
    out_edges: dict[int, list[tuple[int, int]]] = {}
    for (a, b), e in edges.items():
        out_edges.setdefault(a, []).append((b, e))
    found: list[list[int]] = []

    def dfs(v: int, seen: set[int], path: list[int]) -> None:
        if v == g:
            found.append(list(path))
            return
        for b, e in out_edges.get(v, []):
            if b not in seen:
                seen.add(b)
                path.append(e)
                dfs(b, seen, path)
                path.pop()
                seen.remove(b)

    dfs(s, {s}, [])
    return found


def lexicographic_optimum(values: dict[str, NDArray[Any]], objective: str, paths: list[list[int]]):
    """(objective value, length) of the best path: bottleneck first, then length."""
    length = values["length"]
    if objective == "length":
        return min(length[p].sum() for p in paths), None
    if objective == "mean-mu":
        w = length * values["mean_inverse_mu"]
        return min(w[p].sum() for p in paths), None
    if objective in MAXIMISED:
        v = values[MAXIMISED[objective]]
        best = max(v[p].min() for p in paths)
        return best, min(length[p].sum() for p in paths if v[p].min() >= best)
    v = values[MINIMISED[objective]]
    best = min(v[p].max() for p in paths)
    return best, min(length[p].sum() for p in paths if v[p].max() <= best)


def widest(n: int, src: NDArray[Any], dst: NDArray[Any], val: NDArray[Any], s: int):
    """Bottleneck (max-min) value from s to every node: Bellman-Ford in the (max, min) semiring."""
    best = np.full(n, -np.inf)
    best[s] = np.inf
    for _ in range(n):
        new = best.copy()
        np.maximum.at(new, dst, np.minimum(best[src], val))
        if np.array_equal(new, best):
            break
        best = new
    return best


def bellman_ford(n: int, src: NDArray[Any], dst: NDArray[Any], w: NDArray[Any], s: int):
    dist = np.full(n, np.inf)
    dist[s] = 0.0
    for _ in range(n):
        new = dist.copy()
        np.minimum.at(new, dst, dist[src] + w)
        if np.array_equal(new, dist):
            break
        dist = new
    return dist


# ----------------------------------------------------------------------------
# exactness
# ----------------------------------------------------------------------------


def test_best_route_matches_exhaustive_enumeration_on_random_graphs() -> None:
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(120):
        n = int(rng.integers(4, 8))
        pairs = [(a, b) for a in range(n) for b in range(n) if a != b]
        pick = rng.random(len(pairs)) < 0.45
        pairs = [p for p, k in zip(pairs, pick, strict=True) if k]
        if not pairs:
            continue
        m = len(pairs)
        # few distinct values, so that ties (the lexicographic part) are common
        values = {
            "length": rng.integers(1, 4, m).astype(float),
            "mu_max": rng.integers(0, 4, m) / 4.0,
            "velocity_margin_deg": rng.integers(0, 3, m).astype(float),
            "max_normal_force": rng.integers(1, 4, m).astype(float),
            "max_abs_joint_torque": rng.integers(1, 4, m).astype(float),
            "min_normal_force": rng.integers(0, 4, m).astype(float),
            "mean_inverse_mu": rng.integers(1, 5, m) / 2.0,
        }
        src = np.array([p[0] for p in pairs])
        dst = np.array([p[1] for p in pairs])
        g = route_graph(n, src, dst, **values)
        # the graph sorts its edges: brute force on its own arrays
        gv = {k: np.asarray(getattr(g, k)) for k in values}
        edges = {(int(a), int(b)): e for e, (a, b) in enumerate(zip(g.src, g.dst, strict=True))}
        paths = simple_paths(n, edges, 0, n - 1)
        for objective in OBJECTIVES:
            if not paths:
                with pytest.raises(NoPathError):
                    best_route(g, objective, 0, n - 1)
                continue
            r = best_route(g, objective, 0, n - 1)
            assert r.nodes[0] == 0 and r.nodes[-1] == n - 1
            np.testing.assert_array_equal(g.src[r.edges], r.nodes[:-1])
            np.testing.assert_array_equal(g.dst[r.edges], r.nodes[1:])
            best, best_len = lexicographic_optimum(gv, objective, paths)
            assert r.value == pytest.approx(best, abs=1e-12), objective
            if best_len is not None:
                assert gv["length"][r.edges].sum() == pytest.approx(best_len), objective
            checked += 1
    assert checked > 300


def independent_grid_graph(
    scene: Scene, maps: MapSet, sheet: str, mu: float, connectivity: int
) -> tuple[dict[tuple[int, int], int], dict[str, NDArray[Any]]]:
    """The planner's graph rebuilt the slow, obvious way: a loop over cells and moves, one
    engine call per (cell, direction). A knight move also needs the two cells it passes
    between to be valid."""
    valid = maps.sheets[sheet].valid
    t1, t2 = maps.theta1_deg, maps.theta2_deg
    step = np.array([t1[1] - t1[0], t2[1] - t2[0]])
    cells = [tuple(c) for c in np.argwhere(valid)]
    index = {c: k for k, c in enumerate(cells)}

    def at(c: tuple[int, int], w: NDArray[Any]) -> Any:
        th = np.radians([t1[c[0]], t2[c[1]]])
        return analyse(scene, th, sheet=sheet, mu=mu, joint_velocity=w)

    edges: dict[tuple[int, int], int] = {}
    cols: dict[str, list[float]] = {
        k: [] for k in ("length", "mu", "margin", "force", "torque", "grip")
    }
    cols["inv"] = []
    for c in cells:
        for di, dj in MOVES[connectivity]:
            b = (c[0] + di, c[1] + dj)
            if b not in index:
                continue
            if abs(di) == 2 and not (
                (c[0] + di // 2, c[1]) in index and (c[0] + di // 2, b[1]) in index
            ):
                continue
            if abs(dj) == 2 and not (
                (c[0], c[1] + dj // 2) in index and (b[0], c[1] + dj // 2) in index
            ):
                continue
            w = np.array([di, dj], dtype=float) * step
            ra, rb = at(c, w), at(b, w)
            edges[(index[c], index[b])] = len(cols["length"])
            cols["length"].append(float(np.hypot(*w)))
            cols["mu"].append(min(float(ra.mu_max), float(rb.mu_max)))
            cols["margin"].append(min(float(ra.velocity_margin_deg), float(rb.velocity_margin_deg)))
            cols["force"].append(max(ra.normal_forces.max(), rb.normal_forces.max()))
            cols["grip"].append(min(ra.normal_forces.min(), rb.normal_forces.min()))
            cols["torque"].append(
                max(np.abs(ra.joint_torques).max(), np.abs(rb.joint_torques).max())
            )
            cols["inv"].append(0.5 * (1 / float(ra.mu_max) + 1 / float(rb.mu_max)))
    return edges, {k: np.array(v) for k, v in cols.items()} | {"cells": np.array(cells)}


@pytest.mark.parametrize(("mu", "connectivity"), [(0.0, 8), (0.2, 8), (0.0, 16), (0.2, 16)])
def test_plans_are_optimal_against_brute_force_on_a_small_grid(
    scene: Scene, small_maps: MapSet, mu: float, connectivity: int
) -> None:
    edges, v = independent_grid_graph(scene, small_maps, "+", mu, connectivity)
    cells = v["cells"]
    n = cells.shape[0]
    assert n > 40 and len(edges) > 200  # the window really has room for detours
    pairs = np.array(list(edges))
    src, dst = pairs[:, 0], pairs[:, 1]
    t1, t2 = small_maps.theta1_deg, small_maps.theta2_deg
    s = int(np.flatnonzero((t1[cells[:, 0]] == START[0]) & (t2[cells[:, 1]] == START[1]))[0])
    g = int(np.flatnonzero((t1[cells[:, 0]] == GOAL[0]) & (t2[cells[:, 1]] == GOAL[1]))[0])
    paths = plan_paths(
        scene,
        small_maps,
        start_deg=START,
        goal_deg=GOAL,
        objectives=OBJECTIVES,
        mu=mu,
        smooth=False,
        connectivity=connectivity,
        method="grid",
    )
    length = v["length"]
    refs = {
        "length": bellman_ford(n, src, dst, length, s)[g],
        "mean-mu": bellman_ford(n, src, dst, length * v["inv"], s)[g],
    }
    lex = {}
    for objective, key, sign in (
        ("mu", "mu", 1),
        ("margin", "margin", 1),
        ("force", "force", -1),
        ("torque", "torque", -1),
        ("grip", "grip", 1),
    ):
        best = sign * widest(n, src, dst, sign * v[key], s)[g]
        refs[objective] = best
        ok = sign * v[key] >= sign * best
        lex[objective] = bellman_ford(n, src[ok], dst[ok], length[ok], s)[g]
    for objective, p in paths.items():
        assert p.objective_value == pytest.approx(refs[objective], rel=1e-12), objective
        if objective in lex:
            assert p.length_deg == pytest.approx(lex[objective], rel=1e-12), objective
        # the optimised value is also what the path's waypoints say
        field = planning.objective(objective).summary
        assert getattr(p, field) == p.objective_value
    # the bottleneck objectives are not all the same path as the shortest one
    assert paths["margin"].length_deg > paths["length"].length_deg


@pytest.mark.parametrize("smooth", [False, True])
def test_path_summary_is_the_extreme_of_its_waypoints(
    scene: Scene, maps101: MapSet, smooth: bool
) -> None:
    paths = plan_paths(
        scene,
        maps101,
        start_deg=START,
        goal_deg=GOAL,
        objectives=OBJECTIVES,
        mu=0.1,
        smooth=smooth,
        connectivity=16,
        method="grid",
    )
    for p in paths.values():
        assert p.smoothed == smooth
        assert p.min_mu_max == p.mu_max.min()
        assert p.min_velocity_margin_deg == p.velocity_margin_deg.min()
        assert p.max_normal_force == p.normal_forces.max()
        assert p.max_abs_joint_torque == np.abs(p.joint_torques).max()
        seg = np.hypot(*np.diff(p.theta_deg, axis=0).T)
        assert p.length_deg == pytest.approx(seg.sum())
        if not smooth:
            # grid moves between cells (1 deg apart here), knight moves included
            steps = {tuple(s) for s in np.abs(np.diff(p.cells, axis=0)).tolist()}
            assert steps <= {(1, 0), (0, 1), (1, 1), (2, 1), (1, 2)}
            assert (2, 1) in steps or (1, 2) in steps
            assert np.all(maps101.sheets["+"].valid[p.cells[:, 0], p.cells[:, 1]])
        else:
            assert seg.max() <= np.sqrt(5.0) + 1e-9  # at most one (knight) grid move
        lab = grasp_labels(scene, np.radians(p.theta_deg), sheet="+")
        assert np.all(lab == VALID)
        assert min(p.mu_max.min(), 1.0) <= p.mean_mu_max
    if smooth:
        return
    # the objectives beat each other where they should
    assert paths["length"].length_deg <= min(q.length_deg for q in paths.values())
    assert paths["mu"].min_mu_max >= max(q.min_mu_max for q in paths.values())
    assert paths["force"].max_normal_force <= min(q.max_normal_force for q in paths.values())


def test_waypoint_mechanics_are_for_the_direction_of_motion(scene: Scene, maps101: MapSet) -> None:
    p = plan_path(scene, maps101, start_deg=START, goal_deg=GOAL, objective="mu", mu=0.2)
    th = p.theta_deg
    steps = np.diff(th, axis=0)
    for k in range(p.n_waypoints):
        dirs = [steps[max(k - 1, 0)], steps[min(k, p.n_waypoints - 2)]]
        rs = [analyse(scene, np.radians(th[k]), sheet="+", mu=0.2, joint_velocity=d) for d in dirs]
        assert p.mu_max[k] == pytest.approx(min(float(r.mu_max) for r in rs), rel=1e-12)
        assert p.velocity_margin_deg[k] == pytest.approx(
            min(float(r.velocity_margin_deg) for r in rs), rel=1e-9
        )  # a zigzag's legs are short: their directions carry rounding
        worst = max(rs, key=lambda r: r.normal_forces.max())
        np.testing.assert_allclose(p.normal_forces[k], worst.normal_forces, rtol=1e-12)
        np.testing.assert_allclose(p.tangential_forces[k], worst.tangential_forces, rtol=1e-12)
    # at mu > 0 the forces depend on the direction: the frictionless ones differ
    r0 = analyse(scene, np.radians(th), sheet="+", mu=0.0)
    assert np.abs(p.normal_forces - r0.normal_forces).max() > 1e-3


def test_nominal_mode_reproduces_the_papers_fixed_direction_maps(
    scene: Scene, maps101: MapSet
) -> None:
    p = plan_path(
        scene,
        maps101,
        start_deg=START,
        goal_deg=GOAL,
        objective="mu",
        direction="nominal",
        smooth=False,
        connectivity=8,
        method="grid",
    )
    sm = maps101.sheets["+"]
    np.testing.assert_allclose(p.mu_max, sm.mu_max[p.cells[:, 0], p.cells[:, 1]], rtol=1e-12)
    np.testing.assert_allclose(
        p.velocity_margin_deg, sm.velocity_margin_deg[p.cells[:, 0], p.cells[:, 1]], rtol=1e-12
    )
    # Direction matters: the fixed-direction optimum is optimistic about its own path, and
    # the direction-aware optimum differs from it.
    honest = path_measures(scene, p.theta_deg, sheet="+")
    assert honest.min_mu_max < p.min_mu_max
    q = plan_path(
        scene, maps101, start_deg=START, goal_deg=GOAL, objective="mu", smooth=False,
        connectivity=8,
        method="grid",
    )  # fmt: skip
    assert q.min_mu_max >= honest.min_mu_max
    assert not np.array_equal(p.cells, q.cells)


def test_plan_paths_shares_work_but_equals_plan_path(scene: Scene, small_maps: MapSet) -> None:
    both = plan_paths(scene, small_maps, start_deg=START, goal_deg=GOAL, objectives=("mu", "mu"))
    assert list(both) == ["mu"]
    one = plan_path(scene, small_maps, start_deg=START, goal_deg=GOAL, objective="mu")
    np.testing.assert_array_equal(both["mu"].cells, one.cells)


def test_start_equal_to_goal_is_a_one_waypoint_path(scene: Scene, small_maps: MapSet) -> None:
    p = plan_path(scene, small_maps, start_deg=START, goal_deg=START, objective="mu")
    assert p.n_waypoints == 1 and p.length_deg == 0.0
    assert p.theta_deg.tolist() == [list(START)]
    assert p.verified_samples == 1
    r = analyse(scene, np.radians(START), sheet="+")
    assert p.min_mu_max == pytest.approx(float(r.mu_max), rel=1e-12)
    # a goal in the start's cell is no longer the start's cell (issue 11): the plan ends
    # exactly at it, by a straight piece of its own direction
    q = plan_path(scene, small_maps, start_deg=START, goal_deg=(105.3, 74.6), objective="mu")
    assert q.theta_deg.tolist() == [list(START), [105.3, 74.6]]
    assert q.length_deg == pytest.approx(0.5, rel=1e-12)
    assert q.verified_samples == 11  # 10 per grid step and the last point


def test_plans_end_exactly_at_the_requested_start_and_goal(
    scene: Scene, small_maps: MapSet
) -> None:
    """Formerly the path ran between the nearest valid cells, (105, 75) and (130, 110)."""
    p = plan_path(scene, small_maps, start_deg=(105.9, 75.4), goal_deg=(129.2, 110.8))
    assert p.theta_deg[0].tolist() == [105.9, 75.4] and p.theta_deg[-1].tolist() == [129.2, 110.8]
    assert p.start_deg.tolist() == [105.9, 75.4]
    # angles are on a torus: 360 degrees more is the same configuration
    q = plan_path(scene, small_maps, start_deg=(465.0, 75.0), goal_deg=GOAL)
    np.testing.assert_array_equal(
        q.cells, plan_path(scene, small_maps, start_deg=START, goal_deg=GOAL).cells
    )


def test_plan_json_document(scene: Scene, small_maps: MapSet) -> None:
    p = plan_path(scene, small_maps, start_deg=START, goal_deg=GOAL, objective="mean-mu")
    doc = json.loads(json.dumps(p.to_dict(), allow_nan=False))
    for key in (
        "sheet",
        "objective",
        "length_deg",
        "min_mu_max",
        "mean_mu_max",
        "min_velocity_margin_deg",
        "max_normal_force",
        "max_abs_joint_torque",
        "verified_samples",
    ):
        assert key in doc
    assert doc["sheet"] == "+" and doc["objective"] == "mean-mu"
    assert len(doc["waypoints"]) == p.n_waypoints
    w = doc["waypoints"][3]
    assert set(w) >= {
        "theta_deg",
        "pose",
        "normal_forces",
        "mu_max",
        "velocity_margin_deg",
        "joint_torques",
    }
    assert w["pose"][2] == pytest.approx(p.pose[3, 2])  # phi in degrees
    assert abs(w["pose"][2]) < 180
    assert planning.json_float(float("inf")) is None


def test_plan_json_reproduces_every_summary_number(scene: Scene, maps101: MapSet) -> None:
    """With friction a waypoint's two moves have different forces; the waypoint's
    path_values are the worse of them, so the document's own waypoints give every summary
    number (the smallest normal force included, which the force vectors alone miss)."""
    p = plan_path(scene, maps101, start_deg=(120, 90), goal_deg=GOAL, objective="force", mu=0.3)
    doc = p.to_dict()
    for name, q in planning.PATH_QUANTITIES.items():
        column = np.array([w["path_values"][name] for w in doc["waypoints"]], dtype=float)
        assert q.worst(column) == doc[q.summary], name
    forces = np.array([w["normal_forces"] for w in doc["waypoints"]])
    assert doc["max_normal_force"] == forces.max()  # the vectors are of the worse move


def test_plans_and_maps_are_read_only(scene: Scene, small_maps: MapSet) -> None:
    p = plan_path(scene, small_maps, start_deg=START, goal_deg=GOAL, objective="mu", min_mu=0.01)
    for mapping in (p.summary, p.values, p.constraints, small_maps.sheets):
        with pytest.raises(TypeError):
            mapping["x"] = 1  # type: ignore[index]
    with pytest.raises(ValueError, match="read-only"):
        p.theta_deg[0, 0] = 0.0
    assert p.min_mu_max == p.summary["min_mu_max"] == p.objective_value


def test_a_finished_plans_graph_is_freed_at_once(scene: Scene, small_maps: MapSet) -> None:
    """No reference cycle between the grid graph and its lazy edge values: a planner's
    graph (tens of MB on fine grids) goes when the planner does, not at the next garbage
    collection (which let repeated plans touch fresh memory every time)."""
    import gc
    import weakref

    gc.disable()
    try:
        planner = _problem(scene, small_maps)
        planner.solve("mean-mu")
        ref = weakref.ref(planner.graph)
        del planner
        assert ref() is None
    finally:
        gc.enable()


# ----------------------------------------------------------------------------
# constraints
# ----------------------------------------------------------------------------


def test_constraints_hold_everywhere_along_the_path(scene: Scene, maps101: MapSet) -> None:
    free = plan_path(scene, maps101, start_deg=START, goal_deg=GOAL, smooth=False)
    best_mu = plan_path(
        scene, maps101, start_deg=START, goal_deg=GOAL, objective="mu", smooth=False
    )
    limit = 0.5 * (free.min_mu_max + best_mu.min_mu_max)
    assert free.min_mu_max < limit
    p = plan_path(scene, maps101, start_deg=START, goal_deg=GOAL, min_mu=limit, smooth=False)
    assert p.min_mu_max >= limit and p.length_deg >= free.length_deg
    q = plan_path(scene, maps101, start_deg=START, goal_deg=GOAL, min_mu=limit)
    assert q.min_mu_max >= limit and q.length_deg <= p.length_deg
    assert p.constraints == {"min_mu": limit}
    f = plan_path(scene, maps101, start_deg=START, goal_deg=GOAL, objective="mu", max_force=12.0)
    assert f.max_normal_force <= 12.0


def test_unsatisfiable_constraint_names_itself_and_the_best_value(
    scene: Scene, maps101: MapSet
) -> None:
    best = plan_path(scene, maps101, start_deg=START, goal_deg=GOAL, objective="mu").min_mu_max
    with pytest.raises(PlanningError, match="min_mu") as exc:
        plan_path(scene, maps101, start_deg=START, goal_deg=GOAL, min_mu=best + 0.01)
    assert f"{best:.6g}" in str(exc.value)
    assert not isinstance(exc.value, NoPathError)
    low = plan_path(scene, maps101, start_deg=START, goal_deg=GOAL, objective="force")
    with pytest.raises(PlanningError, match="max_force") as exc:
        plan_path(
            scene,
            maps101,
            start_deg=START,
            goal_deg=GOAL,
            max_force=low.max_normal_force * 0.99,
            min_margin=0.0,
        )
    msg = str(exc.value)
    assert f"{low.max_normal_force:.6g}" in msg and "min_margin" not in msg


# ----------------------------------------------------------------------------
# errors
# ----------------------------------------------------------------------------


def test_invalid_start_says_label_reason_and_nearest_valid(scene: Scene, maps101: MapSet) -> None:
    with pytest.raises(PlanningError) as exc:
        plan_path(scene, maps101, start_deg=(105, 75), goal_deg=GOAL, sheet="-")
    msg = str(exc.value)
    assert "unstable" in msg and "c_n of contact 1" in msg and "nearest valid" in msg
    assert "valid on sheet '+'" in msg
    with pytest.raises(PlanningError) as exc:
        plan_path(scene, maps101, start_deg=(60, 140), goal_deg=GOAL)
    msg = str(exc.value)
    assert msg.startswith("start (60, 140) is not a valid grasp")
    assert "infeasible" in msg and "nearest valid configuration on the grid: (" in msg
    with pytest.raises(PlanningError, match=r"goal .* not a valid grasp"):
        plan_path(scene, maps101, start_deg=START, goal_deg=(160, 40))
    with pytest.raises(PlanningError, match="outside the map window"):
        plan_path(scene, maps101, start_deg=START, goal_deg=(250, 110))


def test_goal_on_the_other_sheet_is_no_path(scene: Scene, maps101: MapSet) -> None:
    minus = maps101.sheets["-"].valid & ~maps101.sheets["+"].valid
    i, j = np.argwhere(minus)[0]
    goal = (maps101.theta1_deg[i], maps101.theta2_deg[j])
    with pytest.raises(NoPathError, match="sheet '-'"):
        plan_path(scene, maps101, start_deg=START, goal_deg=goal)


def test_different_components_is_no_path(scene: Scene) -> None:
    maps = compute_maps(scene, grid=256, workers=1)
    from scipy import ndimage

    comp, n = ndimage.label(maps.sheets["+"].valid, structure=np.ones((3, 3)))
    sizes = np.bincount(comp.ravel())
    assert n > 1
    small = int(np.argmin(np.where(np.arange(n + 1) == 0, 10**9, sizes)))
    i, j = np.argwhere(comp == small)[0]
    start = (maps.theta1_deg[i], maps.theta2_deg[j])
    # The smallest component is a one-cell fragment of a thin sliver that the straight
    # piece joining the exact start to the grid (checked densely in closed form) crosses
    # into the main component: formerly a NoPathError of the grid alone, now a plan.
    p = plan_path(scene, maps, start_deg=start, goal_deg=GOAL)
    assert p.theta_deg[0].tolist() == [float(start[0]), float(start[1])]
    assert p.theta_deg[-1].tolist() == list(GOAL)
    # a wall of cells that the maps (not the engine) call unstable cuts the grid in two
    plus = maps.sheets["+"]
    label = np.array(plus.label)
    label[(maps.theta1_deg > 117.0) & (maps.theta1_deg < 119.0)] = 3
    walled = replace(maps, sheets={"+": replace(plus, label=label), "-": maps.sheets["-"]})
    with pytest.raises(NoPathError, match="different connected components"):
        plan_path(scene, walled, start_deg=START, goal_deg=GOAL)


# ----------------------------------------------------------------------------
# dense verification and replanning
# ----------------------------------------------------------------------------


def _with_invalid(monkeypatch: pytest.MonkeyPatch, bad: Any) -> None:
    """Make the planner's dense check see extra invalid configurations (a thin sliver the
    grid does not resolve) where ``bad(theta_deg) `` is True."""
    real = NumpyEngine.labels

    def fake(self: NumpyEngine, theta: Any, sheet: Any) -> NDArray[np.int8]:
        lab = np.array(real(self, theta, sheet))
        lab[bad(np.degrees(theta))] = 3
        return lab

    monkeypatch.setattr(NumpyEngine, "labels", fake)


def test_a_segment_crossing_an_invalid_sliver_is_removed_and_replanned(
    scene: Scene, maps101: MapSet, monkeypatch: pytest.MonkeyPatch
) -> None:
    p0 = plan_path(scene, maps101, start_deg=START, goal_deg=GOAL, smooth=False)
    assert p0.replans == 0
    mid = 0.5 * (p0.theta_deg[6] + p0.theta_deg[7])  # between two cells, 0.5+ deg from both

    def blob(th: NDArray[np.float64]) -> NDArray[np.bool_]:
        return np.hypot(th[..., 0] - mid[0], th[..., 1] - mid[1]) < 0.3

    _with_invalid(monkeypatch, blob)
    p = plan_path(scene, maps101, start_deg=START, goal_deg=GOAL, smooth=False)
    assert p.replans >= 1
    assert p.length_deg >= p0.length_deg - 1e-12
    # the straightened path steers clear of the sliver too (its pieces are checked densely)
    q = plan_path(scene, maps101, start_deg=START, goal_deg=GOAL)
    t = np.linspace(0, 1, 201)
    for path in (p, q):
        th = path.theta_deg
        seg = th[:-1, None] + t[None, :, None] * np.diff(th, axis=0)[:, None]
        assert not blob(seg.reshape(-1, 2)).any()


def test_a_sliver_wall_across_the_band_fails_verification(
    scene: Scene, maps101: MapSet, monkeypatch: pytest.MonkeyPatch
) -> None:
    # theta1 = 118.5 +/- 0.3 lies strictly between grid columns 118 and 119 (step 1 deg)
    _with_invalid(monkeypatch, lambda th: np.abs(th[..., 0] - 118.5) < 0.3)
    with pytest.raises(VerificationError, match="replans"):
        plan_path(scene, maps101, start_deg=START, goal_deg=GOAL)


def test_cells_the_engine_rejects_are_removed(scene: Scene, small_maps: MapSet) -> None:
    # The band bends between these two cells: the true shortest path is longer than the
    # straight diagonal, whose cells are not valid.
    start, goal = (100.0, 72.5), (112.5, 85.0)
    kw: dict[str, Any] = {
        "start_deg": start, "goal_deg": goal, "smooth": False, "connectivity": 8, "method": "grid"
    }  # fmt: skip
    truth = plan_path(scene, small_maps, **kw)
    sm = small_maps.sheets["+"]
    diagonal = (np.arange(6), np.arange(6) + 1)  # cell indices from start to goal
    assert not sm.valid[diagonal].all()
    label = sm.label.copy()
    label[diagonal] = VALID  # a corrupted map with a shortcut
    bad = replace(small_maps, sheets={**small_maps.sheets, "+": replace(sm, label=label)})
    p = plan_path(scene, bad, **kw)
    assert p.replans >= 1
    assert np.all(grasp_labels(scene, np.radians(p.theta_deg), sheet="+") == VALID)
    assert p.length_deg == pytest.approx(truth.length_deg)
    assert truth.length_deg > 5 * np.hypot(2.5, 2.5) + 1e-9


@pytest.mark.parametrize("objective", ["mu", "margin"])
def test_refinement_raises_the_bottleneck_off_the_grid(
    scene: Scene, maps101: MapSet, objective: str
) -> None:
    """Moving corners off the grid raises these bottlenecks on the default scene; the
    result is valid at a far denser sampling than the planner's and its reported value
    is that of an independent evaluation of its waypoints."""
    kw: dict[str, Any] = {"start_deg": START, "goal_deg": GOAL, "objective": objective}
    kw["method"] = "grid"  # the grid's optimum, refined off the grid
    grid = plan_path(scene, maps101, smooth=False, **kw)
    refined = plan_path(scene, maps101, **kw)
    assert refined.objective_value > grid.objective_value * (1 + 1e-4)
    th = np.asarray(refined.theta_deg)
    t = np.linspace(0.0, 1.0, 101)[:, None, None]
    dense = (th[:-1] + t * np.diff(th, axis=0)).reshape(-1, 2)
    assert np.all(grasp_labels(scene, np.radians(dense), sheet="+") == VALID)
    m = path_measures(scene, th, sheet="+")
    got = m.min_mu_max if objective == "mu" else m.min_velocity_margin_deg
    assert got == refined.objective_value


def test_straightening_never_worsens_the_objective_or_a_constraint(
    scene: Scene, maps101: MapSet
) -> None:
    kw: dict[str, Any] = {"start_deg": START, "goal_deg": GOAL, "objectives": OBJECTIVES}
    kw["connectivity"] = 16  # the grid's 16 directions: its length plan is not straight
    kw["method"] = "grid"
    grid = plan_paths(scene, maps101, smooth=False, mu=0.1, **kw)
    smooth = plan_paths(scene, maps101, mu=0.1, **kw)
    for o in OBJECTIVES:
        better = -1 if o in ("length", "mean-mu", "force", "torque") else 1
        assert better * smooth[o].objective_value >= better * grid[o].objective_value - 1e-12
        refined = smooth[o].objective_value != grid[o].objective_value
        if OBJECTIVES[o].kind is Kind.BOTTLENECK and refined:
            continue  # refined off the grid: a better bottleneck may take a longer path
        assert smooth[o].length_deg <= grid[o].length_deg + 1e-12
    # the straight segment from start to goal is valid: the shortest path is that segment
    assert smooth["length"].length_deg == pytest.approx(np.hypot(25.0, 35.0), rel=1e-3)
    assert grid["length"].length_deg > 1.01 * np.hypot(25.0, 35.0)
    # 16 directions of motion instead of 8: far better mu_max
    grid8 = plan_path(
        scene, maps101, start_deg=START, goal_deg=GOAL, objective="mu", smooth=False, mu=0.1,
        connectivity=8,
        method="grid",
    )  # fmt: skip
    assert grid["mu"].min_mu_max > 2 * grid8.min_mu_max
    limited = plan_path(
        scene, maps101, start_deg=START, goal_deg=GOAL, min_mu=0.05, max_force=13.0, mu=0.1
    )
    assert limited.smoothed and limited.min_mu_max >= 0.05 and limited.max_normal_force <= 13.0
    limited_grid = plan_path(
        scene, maps101, start_deg=START, goal_deg=GOAL, min_mu=0.05, max_force=13.0, mu=0.1,
        smooth=False,
    )  # fmt: skip
    assert limited.length_deg < limited_grid.length_deg


def test_shortest_path_bends_where_the_straight_segment_is_invalid(
    scene: Scene, small_maps: MapSet
) -> None:
    start, goal = (100.0, 72.5), (112.5, 85.0)  # the band bends between them
    p = plan_path(scene, small_maps, start_deg=start, goal_deg=goal)
    grid = plan_path(scene, small_maps, start_deg=start, goal_deg=goal, smooth=False)
    assert np.hypot(12.5, 12.5) < p.length_deg <= grid.length_deg
    assert np.all(grasp_labels(scene, np.radians(p.theta_deg), sheet="+") == VALID)


def test_samples_per_step_sets_the_density(scene: Scene, small_maps: MapSet) -> None:
    for n in (10, 25):
        p = plan_path(scene, small_maps, start_deg=START, goal_deg=GOAL, samples_per_step=n)
        cells_crossed = np.ceil(
            (np.abs(np.diff(p.theta_deg, axis=0)) / 2.5).max(axis=1) - 1e-9
        ).clip(min=1)
        assert p.verified_samples == n * int(cells_crossed.sum()) + 1
        assert p.verified_samples >= n * p.length_deg / (2.5 * np.sqrt(2))


def test_route_graph_rejects_bad_input() -> None:
    from dexplan.errors import ConfigurationError

    with pytest.raises(ConfigurationError, match="parallel"):
        route_graph(2, [0, 0], [1, 1], length=[1, 1])
    with pytest.raises(ConfigurationError, match="self loops"):
        route_graph(2, [0], [0], length=[1])
    g = route_graph(3, [0], [1], length=[1])
    with pytest.raises(ConfigurationError, match="objective"):
        best_route(g, "speed", 0, 1)
    with pytest.raises(NoPathError):
        best_route(g, "length", 0, 2)
    assert list(itertools.chain(best_route(g, "length", 1, 1).nodes)) == [1]


# ----------------------------------------------------------------------------
# engines, batching, caches
# ----------------------------------------------------------------------------


def _problem(scene: Scene, maps: MapSet, **kw: Any) -> planning.Planner:
    """The planning problem of START -> GOAL with plan_path's defaults."""
    return planning.Planner(scene, maps, planning.PlanRequest(START, GOAL, **kw))


def _same_paths(a: Any, b: Any) -> None:
    """Every field of two plans (and of their measures) equal, NaN equal to NaN."""
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if is_dataclass(x):
            _same_paths(x, y)
        elif isinstance(x, Mapping):
            assert set(x) == set(y), f.name
            for k in x:
                np.testing.assert_array_equal(x[k], y[k], err_msg=f"{f.name} {k}")
        elif isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert x == y or (x != x and y != y), f.name


@pytest.mark.parametrize("kw", [{"mu": 0.1}, {"mu": 0.2, "min_mu": 0.05, "max_force": 13.0}])
def test_compiled_engine_plans_as_the_numpy_engine(
    scene: Scene, maps101: MapSet, kw: dict[str, Any]
) -> None:
    """The same grid optima, with values equal to rounding (the kernel's numbers differ
    from NumPy's by an ulp here and there, e.g. in acos). The greedy straightening may
    settle a tie (a piece exactly as good as what it replaces) the other way and then
    go on differently: its results agree to within what one such choice changes."""
    pytest.importorskip("numba")
    common = {"start_deg": START, "goal_deg": GOAL, "objectives": OBJECTIVES, **kw}
    for smooth in (False, True):
        ref = plan_paths(scene, maps101, backend="numpy", smooth=smooth, **common)
        got = plan_paths(scene, maps101, backend="compiled", smooth=smooth, **common)
        for o in OBJECTIVES:
            if smooth:
                assert got[o].objective_value == pytest.approx(ref[o].objective_value, rel=0.02)
                assert np.all(grasp_labels(scene, np.radians(got[o].theta_deg), sheet="+") == VALID)
                continue
            np.testing.assert_array_equal(got[o].cells, ref[o].cells, err_msg=o)
            assert got[o].objective_value == pytest.approx(ref[o].objective_value, rel=1e-9), o
            assert got[o].verified_samples == ref[o].verified_samples
            np.testing.assert_allclose(got[o].normal_forces, ref[o].normal_forces, rtol=1e-9)
            np.testing.assert_allclose(got[o].mu_max, ref[o].mu_max, rtol=1e-9)
            np.testing.assert_allclose(
                got[o].velocity_margin_deg, ref[o].velocity_margin_deg, rtol=1e-9
            )


def test_backend_auto_and_the_fallback_without_numba(
    scene: Scene, small_maps: MapSet, monkeypatch: pytest.MonkeyPatch
) -> None:
    import dexplan.engine as engine_mod

    kw: dict[str, Any] = {"start_deg": START, "goal_deg": GOAL, "objective": "margin", "mu": 0.1}
    numpy_plan = plan_path(scene, small_maps, backend="numpy", **kw)
    _same_paths(plan_path(scene, small_maps, **kw), numpy_plan)  # small maps: NumPy
    if importlib.util.find_spec("numba") is not None:
        monkeypatch.setattr(engine_mod.CompiledEngine, "auto_min_points", 100)
        _same_paths(
            plan_path(scene, small_maps, **kw),
            plan_path(scene, small_maps, backend="compiled", **kw),
        )
    monkeypatch.setattr(engine_mod.CompiledEngine, "auto_min_points", 1)
    monkeypatch.setattr(
        engine_mod.CompiledEngine, "unavailable_reason", classmethod(lambda cls: "it needs numba")
    )
    _same_paths(plan_path(scene, small_maps, **kw), numpy_plan)  # no numba: NumPy
    with pytest.raises(ConfigurationError, match="numba"):
        plan_path(scene, small_maps, backend="compiled", **kw)
    with pytest.raises(ConfigurationError, match="backend"):
        plan_path(scene, small_maps, backend="fast", **kw)


def sequential_shortcut(pr: planning.Planner, name: str, th: Any, bound: float) -> Any:
    """The straightening pass as defined: every piece of the gallop and the bisection tested
    on its own, when the search reaches it. Returns (path, number of those tests)."""
    objective = planning.objective(name)
    checker = pr.checker
    k = th.shape[0]
    cost = np.zeros(k)
    if objective.integrand is not None:
        cost[1:] = np.cumsum(checker.segment_costs(objective, th))
    calls = 0

    def ok(i: int, j: int) -> bool:
        nonlocal calls
        calls += 1
        one = checker.pieces_ok(
            objective, th[i : i + 1], th[j : j + 1], bound, cost[j : j + 1] - cost[i]
        )
        return bool(one[0])

    if ok(0, k - 1):
        return checker.piece(th[0], th[-1]), calls
    look = min(smoothing.SHORTCUT_LOOKAHEAD, k - 1)
    reach = np.ones(k, dtype=np.int64)
    if look >= 2:
        ii = np.concatenate([np.arange(k - m) for m in range(2, look + 1)])
        jj = np.concatenate([np.arange(m, k) for m in range(2, look + 1)])
        length = np.hypot(*(th[jj] - th[ii]).T)
        n = max(
            1,
            math.ceil(float(length.max()) / checker.step.min() * (1 - SHORTCUT_ROUNDING)),
        )
        good = checker.pieces_ok(
            objective, th[ii], th[jj], bound, cost[jj] - cost[ii], substeps=np.full(ii.size, n)
        )
        np.maximum.at(reach, ii[good], (jj - ii)[good])
    pieces = [th[:1]]
    i = 0
    while i < k - 1:
        lo = i + int(reach[i])
        if reach[i] == look and lo < k - 1:
            hi = k - 1
            while lo < hi:
                cand = min(i + 2 * (lo - i), hi)
                if ok(i, cand):
                    lo = cand
                    continue
                hi = cand - 1
                while lo < hi:
                    mid = (lo + hi + 1) // 2
                    if ok(i, mid):
                        lo = mid
                    else:
                        hi = mid - 1
        pieces.append(th[i + 1 : i + 2] if lo == i + 1 else checker.piece(th[i], th[lo])[1:])
        i = lo
    return np.concatenate(pieces, axis=0), calls


@pytest.mark.parametrize(("depth", "steps"), [(0, 0), (3, 400), (8, 10**6)])
def test_batched_straightening_takes_the_steps_of_one_piece_at_a_time(
    scene: Scene, maps101: MapSet, monkeypatch: pytest.MonkeyPatch, depth: int, steps: int
) -> None:
    """However many pieces the pass tests ahead in one call, it shortens the path exactly
    as testing each piece alone, when the search reaches it, does."""
    monkeypatch.setattr(smoothing, "SHORTCUT_PREFETCH_DEPTH", depth)
    monkeypatch.setattr(smoothing, "SHORTCUT_PREFETCH_STEPS", steps)
    pr = _problem(scene, maps101, mu=0.1, constraints={"min_mu": 0.02})
    searched = 0
    for objective in OBJECTIVES:
        pr.solve("mu")  # builds the graph
        gg = pr.graph
        route = solve_route(gg.adj, objective, gg.s_node, gg.g_node, pr.allowed)
        th = gg.theta_deg(pr.grid, route.nodes)
        for _ in range(smoothing.SHORTCUT_PASSES):
            ref, calls = sequential_shortcut(pr, objective, th, route.value)
            got = smoothing.shortcut(pr.checker, planning.objective(objective), th, route.value)
            np.testing.assert_array_equal(got, ref)
            searched += calls
            th = ref
    assert searched > 30  # the searches really galloped and bisected


def test_a_batch_of_pieces_answers_as_each_piece_alone(scene: Scene, maps101: MapSet) -> None:
    pr = _problem(scene, maps101, mu=0.1, constraints={"max_force": 13.0})
    rng = np.random.default_rng(5)
    a = rng.uniform([100.0, 70.0], [135.0, 115.0], (60, 2))
    b = a + rng.uniform(-6.0, 6.0, (60, 2))
    old_cost = rng.uniform(0.0, 60.0, 60)
    for name, bound in (
        ("mean-mu", 0.0), ("mu", 0.1), ("margin", 1.0), ("force", 12.0), ("grip", 0.5)
    ):  # fmt: skip
        objective = planning.objective(name)
        ok = pr.checker.pieces_ok
        batch = ok(objective, a, b, bound, old_cost)
        alone = [
            ok(objective, a[p : p + 1], b[p : p + 1], bound, old_cost[p : p + 1])[0]
            for p in range(60)
        ]
        np.testing.assert_array_equal(batch, alone, err_msg=name)
        assert 0 < batch.sum() < 60, name  # both answers occur


def test_the_valid_region_is_kept_on_the_read_only_maps(scene: Scene) -> None:
    """What the planner derives from the labels alone lives on the map set (computed once,
    shared by every plan on it): the map arrays are read-only, so it cannot go stale."""
    ms = compute_maps(scene, grid=41, workers=1)
    sm = ms.sheets["+"]
    assert sm.region is sm.region  # shared by the plans on these maps
    np.testing.assert_array_equal(sm.region.valid, sm.label == VALID)
    with pytest.raises(ValueError, match="read-only"):
        sm.label[0, 0] = 1
    plan_path(scene, ms, start_deg=START, goal_deg=GOAL, smooth=False)
    first = sm.region.padded_ids(2), sm.region.component_of_cell
    plan_path(scene, ms, start_deg=START, goal_deg=(125.0, 100.0), smooth=False)
    again = sm.region.padded_ids(2), sm.region.component_of_cell
    assert again[0] is first[0] and again[1] is first[1]  # built once, then reused
    changed = replace(ms, sheets={**ms.sheets, "+": replace(sm, label=np.full_like(sm.label, 3))})
    assert not changed.sheets["+"].region.valid.any()  # a changed copy has its own region


def test_route_graph_sorted_input_keeps_the_callers_arrays(scene: Scene) -> None:
    src, dst = np.array([0, 0, 1, 2]), np.array([1, 2, 2, 0])
    length = np.array([1.0, 2.0, np.nan, 3.0])
    g = route_graph(3, src, dst, length=length, mu_max=[0.1, np.nan, 0.3, 0.4])
    h = route_graph(3, src[::-1], dst[::-1], length=length[::-1], mu_max=[0.4, 0.3, np.nan, 0.1])
    for name in ("src", "dst", "length", "mu_max", "max_normal_force"):
        np.testing.assert_array_equal(getattr(g, name), getattr(h, name), err_msg=name)
        assert not getattr(g, name).flags.writeable
    assert g.length[2] == np.inf and g.mu_max[1] == -np.inf  # NaN: the worst value
    assert src.flags.writeable and length.flags.writeable and np.isnan(length[2])


def test_reachability_on_every_edge_equals_the_masked_subgraph() -> None:
    from scipy.sparse.csgraph import breadth_first_order

    rng = np.random.default_rng(11)
    for _ in range(40):
        n = int(rng.integers(3, 30))
        pairs = np.array([(a, b) for a in range(n) for b in range(n) if a != b])
        pairs = pairs[rng.random(len(pairs)) < 0.15]
        if pairs.size == 0:
            continue
        g = route_graph(n, pairs[:, 0], pairs[:, 1], length=np.ones(len(pairs)))
        adj = planning.Adjacency(g)
        mask = rng.random(g.n_edges) < 0.6
        sub = breadth_first_order(
            adj.csr(mask, g.length), 0, directed=True, return_predecessors=False
        )
        for goal in range(1, n):
            assert adj.reaches(mask, 0, goal) == (goal in set(sub.tolist()))


# ----------------------------------------------------------------------------
# grip: an objective added only through the registry
# ----------------------------------------------------------------------------


def test_grip_maximises_the_smallest_normal_force_along_the_path(
    scene: Scene, maps101: MapSet
) -> None:
    """``grip`` keeps every contact as far from opening as possible: its plan's smallest
    normal force (each waypoint for its own directions of motion) is at least every other
    objective's, it is densely valid, every plan reports ``min_normal_force``, and the
    value is what an independent evaluation of the waypoints gives."""
    mu = 0.1
    start, goal = (120.0, 90.0), START  # moving back: the other objectives' paths open contacts
    paths = plan_paths(
        scene, maps101, start_deg=start, goal_deg=goal, objectives=OBJECTIVES, mu=mu,
        smooth=False,
    )  # fmt: skip
    grip = paths["grip"]
    assert grip.objective_value == grip.min_normal_force
    for o, p in paths.items():
        assert "min_normal_force" in p.to_dict(), o
        assert p.min_normal_force <= grip.min_normal_force + 1e-12, o
    assert grip.min_normal_force > 0 > paths["length"].min_normal_force  # it really differs
    assert grip.min_normal_force > paths["mu"].min_normal_force
    # the waypoint values, recomputed one waypoint and one direction at a time
    th = grip.theta_deg
    steps = np.diff(th, axis=0)
    for k in range(grip.n_waypoints):
        dirs = [steps[max(k - 1, 0)], steps[min(k, grip.n_waypoints - 2)]]
        low = min(
            float(analyse(scene, np.radians(th[k]), sheet="+", mu=mu, joint_velocity=d)
                  .normal_forces.min())
            for d in dirs
        )  # fmt: skip
        assert grip.values["min_normal_force"][k] == pytest.approx(low, rel=1e-12)
    smooth = plan_path(scene, maps101, start_deg=start, goal_deg=goal, objective="grip", mu=mu)
    assert smooth.min_normal_force >= grip.min_normal_force - 1e-12  # refinement never loses
    t = np.linspace(0.0, 1.0, 41)[:, None, None]
    dense = (smooth.theta_deg[:-1] + t * np.diff(smooth.theta_deg, axis=0)).reshape(-1, 2)
    assert np.all(grasp_labels(scene, np.radians(dense), sheet="+") == VALID)
