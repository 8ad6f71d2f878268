"""Bounds on the bottleneck objectives, ties broken by length, and the Pareto front of
length against a bottleneck.

**The best value over all directions.** mu_max and the forces and torques at friction mu
depend on the direction d of motion only through the sign pattern of the sliding
velocities K d (K: the sliding-velocity matrix,
:func:`~dexplan.mechanics.sliding_velocity_matrix`); the velocity margin is the angle
from d to the nearest of the lines K_i d = 0. Those lines cut the circle of directions
into at most 2 n_contacts sectors, and within a sector the sign pattern is constant, so
:func:`direction_bests` evaluates the sectors' bisectors at each point and takes the
best of each path quantity: for mu_max and the forces and torques the exact best over
the directions in which every contact slides, for the margin half the widest sector's
angle (the exact best). The sector edges themselves, where a contact rolls, are left
out: there mu_max = 0 and the margin is 0 (never the best), and the all-sliding forces
and torques of a friction mu > 0 = mu_max are not those of the motion (the planner warns
of them; they may even be negative), so a path that moves exactly along an edge at its
start or goal is the one exception to the force and torque bounds.

**Bounds** (:func:`objective_bounds`, :class:`ObjectiveBound`):

*endpoint*
    A path's value at its start (and at its goal) is that of its own direction there,
    so no path, continuous or not, with each point's mechanics for its own direction,
    can beat the best value over all directions at the start, or at the goal: the worse
    of the two is a **proven** bound (``objective_bound`` of a plan). It ignores the
    constraints (they only remove paths).
*connectivity*
    The largest level L at which start and goal lie in one connected component of
    ``{valid, best value over directions >= L}`` - **computed on the grid samples**: the
    widest (maximin) path over the grid graph's cells (node value: the best over
    directions at the cell), from the valid grid points around the start to those around
    the goal, combined with the endpoint values. It bounds every path that is judged at
    the grid's cells (the grid optimum, ``smooth=False``, apart from the pieces joining
    off-grid ends); it is *not* a certificate between samples: a continuous path may pass
    a narrow neck of the region that the grid does not resolve, and the off-grid
    refinement may rise above it slightly.

For minimised objectives (``force``, ``torque``) "best" is the smallest value and the
bounds are lower bounds.

**Ties** (:func:`tie_break`): bottleneck optima are not unique. With ``tie="length"``,
among paths whose bottleneck is within :data:`TIE_TOL` (relative to the optimum's
magnitude) of the optimum, a shorter one is returned: the optimal path straightened
again with the bottleneck allowed to drop to that level, and the shortest path planned
with the matching constraint (``min_mu``, ``min_margin``, ``max_force``, ``max_torque``)
at that level; the shortest of these and the optimal plan that passes the dense check.

**Pareto front** (:func:`pareto_front`): length against the bottleneck: at levels from
the shortest path's value to the optimum, the shortest path found whose bottleneck is at
least the level.

Examples
--------
>>> import numpy as np
>>> from dexplan.engine import NumpyEngine
>>> from dexplan.mechanics import DEFAULT_TOLERANCES, Sheet, as_friction
>>> from dexplan.model import default_scene
>>> eng = NumpyEngine(default_scene(), friction=as_friction(0.0, 3), tol=DEFAULT_TOLERANCES)
>>> best = direction_bests(eng, np.array([[105.0, 75.0]]), sheet=Sheet.POS)
>>> round(float(best["mu_max"][0]), 4) >= 0.4948  # at least that of direction (1, 1)
True
>>> connectivity_bound(3, [0, 1], [1, 2], np.array([0.5, 0.2, 0.9]), [0], [2])
0.2
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Final, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.engine import Engine, run_chunks, worker_count
from dexplan.errors import ConfigurationError, DexplanError, PlanningError
from dexplan.maps import MapSet
from dexplan.mechanics import Sheet, sliding_velocity_matrix, unit_joint_velocity
from dexplan.model import Scene
from dexplan.planning.measures import measure_path
from dexplan.planning.objectives import (
    CONSTRAINTS,
    PATH_QUANTITIES,
    Constraint,
    Kind,
    Objective,
    PathQuantity,
    objective,
)
from dexplan.planning.planner import Planner, PlanRequest
from dexplan.planning.result import Plan, json_float
from dexplan.planning.sectors import sector_bisectors, sector_rays
from dexplan.planning.smoothing import SHORTCUT_PASSES, shortcut

__all__ = [
    "BOUND_CHUNK",
    "PARETO_LEVELS",
    "TIES",
    "TIE_TOL",
    "BoundedPlans",
    "ObjectiveBound",
    "ParetoFront",
    "ParetoPoint",
    "TieMode",
    "connectivity_bound",
    "direction_bests",
    "objective_bounds",
    "pareto_front",
    "plan_bounded",
    "sector_directions",
    "tie_break",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
TieMode = Literal["none", "length"]

#: ``tie`` choices: "none" (the bottleneck optimum as planned) or "length".
TIES: Final = ("none", "length")
#: Ties: paths whose bottleneck is within this of the optimum, relative to its magnitude
#: (0.39 * 1e-4 for mu_max 0.39; 0.0057 deg for a margin of 57 deg), count as optimal.
TIE_TOL: Final = 1e-4
#: Default number of levels of a Pareto front.
PARETO_LEVELS: Final = 10
#: Points per batch of :func:`direction_bests` (each evaluated for 2 n_contacts directions).
BOUND_CHUNK: Final = 8192


# ----------------------------------------------------------------------------
# the best value over all directions
# ----------------------------------------------------------------------------


def sector_directions(k_mat: Array, *, edges: bool = True) -> Array:
    """Directions of motion that give every sign pattern of ``K d`` at each point.

    Parameters
    ----------
    k_mat : (..., n_contacts, 2)
        Sliding-velocity matrices (two joints).
    edges : bool
        Also the sector edges (the directions along the lines ``K_i d = 0``).

    Returns
    -------
    (..., m, 2) unit vectors
        The bisectors of the ``2 n_contacts`` sectors (some may be empty: lines that
        coincide), in increasing angle, then with ``edges`` the ``2 n_contacts`` edges.
        A point without a finite K gets arbitrary directions.
    """
    rays = sector_rays(k_mat)
    mids = sector_bisectors(rays)
    if not edges:
        return mids
    return np.concatenate([mids, np.stack([np.cos(rays), np.sin(rays)], axis=-1)], axis=-2)


def direction_bests(
    engine: Engine,
    theta_deg: ArrayLike,
    *,
    sheet: Sheet,
    direction: str = "move",
    names: Sequence[str] | None = None,
    workers: int | None = 1,
) -> dict[str, Array]:
    """The best value over all directions of motion of path quantities at points.

    Parameters
    ----------
    engine : Engine
        Scene, friction and tolerances of the evaluation (two joints).
    theta_deg : array_like (n, 2)
        Joint angles in degrees.
    sheet : Sheet
    direction : {"move", "nominal"}
        "nominal": the mechanics of the scene's nominal direction only (the value of
        that direction, the only one a plan with ``direction="nominal"`` uses).
    names : sequence of str, optional
        Path quantities (default: every one, :data:`~.objectives.PATH_QUANTITIES`).
    workers : int, optional
        Threads for the chunks of points (None: every core, at most 8).

    Returns
    -------
    dict of str to (n,) arrays
        Per quantity, its best value (largest if larger is better, else smallest) over
        every direction in which each contact slides (see the module docs): the best of
        the sector bisectors' values, half the widest sector for the margin. NaN where
        there is no pose.
    """
    th = np.asarray(theta_deg, dtype=np.float64)
    scene = engine.scene
    if th.ndim != 2 or th.shape[1] != 2 or scene.n_joints != 2:
        raise ConfigurationError(
            f"direction_bests takes (n, 2) joint angles of a two-joint scene, got {th.shape}"
        )
    qs = [PATH_QUANTITIES[n] for n in (PATH_QUANTITIES if names is None else names)]
    n = th.shape[0]
    out = {q.name: np.full(n, np.nan) for q in qs}
    chunk = max(min(BOUND_CHUNK, -(-n // worker_count(workers))), 1)

    def work(a: int) -> None:  # bounded memory; chunks in threads
        t = np.radians(th[a : a + chunk])
        if direction == "nominal":
            d = np.broadcast_to(unit_joint_velocity(scene, None), (t.shape[0], 1, 2))
        else:
            d = sector_directions(sliding_velocity_matrix(scene, t, sheet=sheet), edges=False)
        m = d.shape[1]
        r = engine.analyse(np.repeat(t, m, axis=0), d.reshape(-1, 2), sheet)
        for q in qs:
            v = q.at(r).reshape(-1, m)
            key = np.where(np.isnan(v), -np.inf, q.sign * v).max(axis=1)
            out[q.name][a : a + chunk] = np.where(key == -np.inf, np.nan, q.sign * key)

    run_chunks(work, list(range(0, n, chunk)), workers=workers)
    return out


# ----------------------------------------------------------------------------
# the connectivity bound on a graph
# ----------------------------------------------------------------------------


def connectivity_bound(
    n_nodes: int,
    src: ArrayLike,
    dst: ArrayLike,
    values: Array,
    starts: ArrayLike,
    goals: ArrayLike,
) -> float:
    """The largest level L such that some start and some goal node are connected through
    nodes whose value is at least L (a maximin, or widest, path on node values; edges
    taken both ways; the start and goal nodes' own values included).

    Parameters
    ----------
    n_nodes : int
    src, dst : array_like (E,)
        Edges.
    values : (n_nodes,)
        Node values, larger is better (NaN: never passable).
    starts, goals : array_like of node numbers

    Returns
    -------
    float
        The level (-inf if no start is connected to a goal at any level). Exact:
        the largest candidate first (the ends' own values), then bisection over the
        sorted distinct node values, each step the connected components of the nodes at
        or above it.
    """
    from scipy.sparse import coo_array
    from scipy.sparse.csgraph import connected_components

    s = np.asarray(src, dtype=np.int64).ravel()
    d = np.asarray(dst, dtype=np.int64).ravel()
    st = np.unique(np.asarray(starts, dtype=np.int64).ravel())
    go = np.unique(np.asarray(goals, dtype=np.int64).ravel())
    v = np.where(np.isnan(values), -np.inf, np.asarray(values, dtype=np.float64))
    if st.size == 0 or go.size == 0:
        return -math.inf
    edge_min = np.minimum(v[s], v[d]) if s.size else np.zeros(0)

    def joined(level: float) -> bool:
        keep = edge_min >= level
        m = coo_array(
            (np.ones(int(keep.sum())), (s[keep], d[keep])), shape=(n_nodes, n_nodes)
        ).tocsr()
        _, lab = connected_components(m, directed=True, connection="weak")
        ok_s, ok_g = st[v[st] >= level], go[v[go] >= level]
        return bool(np.intersect1d(lab[ok_s], lab[ok_g]).size)

    top = min(v[st].max(), v[go].max())
    cand = np.unique(v[np.isfinite(v) & (v <= top)])
    if cand.size == 0:
        return -math.inf
    if joined(float(cand[-1])):  # often the ends' own values decide: one test
        return float(cand[-1])
    if not joined(float(cand[0])):
        return -math.inf
    lo, hi = 0, cand.size - 2  # invariant: joined at cand[lo]
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if joined(float(cand[mid])):
            lo = mid
        else:
            hi = mid - 1
    return float(cand[lo])


# ----------------------------------------------------------------------------
# the bounds of a planning problem
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class ObjectiveBound:
    """Bounds on a bottleneck objective between a start and a goal (see the module docs).

    Attributes
    ----------
    objective : str
    sign : {+1, -1}
        +1: maximised (the bounds are upper bounds); -1: minimised (lower bounds).
    start, goal : float
        The best value over all directions at the exact start and goal.
    connectivity : float or None
        The grid's connectivity bound (not a certificate between samples), None when it
        could not be computed.
    seconds : float
        Time taken (by every bound of one :func:`objective_bounds` call together).
    """

    objective: str
    sign: int
    start: float
    goal: float
    connectivity: float | None
    seconds: float = 0.0

    @property
    def endpoint(self) -> float:
        """The proven bound: the worse of the start's and the goal's best values."""
        return self.start if self.sign * self.start <= self.sign * self.goal else self.goal

    @property
    def value(self) -> float:
        """The proven bound (:attr:`endpoint`): ``objective_bound`` of a plan."""
        return self.endpoint

    @property
    def tighter(self) -> str:
        """ "connectivity" where the grid's bound is strictly tighter, else "endpoint"."""
        c = self.connectivity
        return (
            "connectivity"
            if c is not None and self.sign * c < self.sign * self.endpoint
            else ("endpoint")
        )

    def gap(self, achieved: float) -> float:
        """|bound - achieved| / |achieved| of the proven bound (nan if undefined)."""
        b = self.endpoint
        if not (math.isfinite(b) and math.isfinite(achieved)) or achieved == 0.0:
            return math.nan
        return abs(b - achieved) / abs(achieved)

    def to_dict(self, achieved: float | None = None) -> dict[str, Any]:
        """JSON-ready (inf, nan -> None)."""
        c = self.connectivity
        out: dict[str, Any] = {
            "kind": "upper" if self.sign > 0 else "lower",
            "endpoint": json_float(self.endpoint),
            "start": json_float(self.start),
            "goal": json_float(self.goal),
            "connectivity": None if c is None else json_float(c),
            "connectivity_on_grid_samples": True,
            "tighter": self.tighter,
            "proven": "endpoint",
            "seconds": self.seconds,
        }
        if achieved is not None:
            out["gap"] = json_float(self.gap(achieved))
            out["connectivity_gap"] = (
                None
                if c is None or not math.isfinite(c) or achieved == 0.0
                else json_float(abs(c - achieved) / abs(achieved))
            )
        return out


def _around(planner: Planner, theta: Array) -> IntArray:
    """Graph nodes at the (up to 4) grid points around ``theta``; the nearest node if
    none of them is one."""
    gg, grid = planner.graph, planner.grid
    t1, t2 = grid.theta1_deg, grid.theta2_deg
    i = np.clip(np.searchsorted(t1, theta[0]) - 1, 0, t1.size - 1)
    j = np.clip(np.searchsorted(t2, theta[1]) - 1, 0, t2.size - 1)
    n2 = t2.size
    key = gg.cells[:, 0] * n2 + gg.cells[:, 1]
    want = np.array(
        [min(i + a, t1.size - 1) * n2 + min(j + b, n2 - 1) for a in (0, 1) for b in (0, 1)]
    )
    nodes = np.flatnonzero(np.isin(key, want))
    if nodes.size:
        return nodes.astype(np.int64)
    d2 = (t1[gg.cells[:, 0]] - theta[0]) ** 2 + (t2[gg.cells[:, 1]] - theta[1]) ** 2
    return np.array([int(np.argmin(d2))], dtype=np.int64)


def objective_bounds(
    planner: Planner, objectives: Sequence[str | Objective], *, connectivity: bool = True
) -> dict[str, ObjectiveBound]:
    """The bounds (:class:`ObjectiveBound`) of the bottleneck objectives among
    ``objectives`` for the planner's start and goal (others are left out). The grid's
    node values are evaluated once for all of them."""
    objs = [o for o in (objective(x) for x in objectives) if o.kind is Kind.BOTTLENECK]
    if not objs:
        return {}
    t0 = time.perf_counter()
    names = list(dict.fromkeys(o.quantity.name for o in objs if o.quantity is not None))
    kw: dict[str, Any] = {"sheet": planner.sheet, "direction": planner.request.direction}
    ends = direction_bests(
        planner.engine, np.stack([planner.start, planner.goal]), names=names, **kw
    )
    t_end = time.perf_counter() - t0
    conn: dict[str, float | None] = dict.fromkeys(names)
    t_conn = 0.0
    if connectivity:
        t1 = time.perf_counter()
        try:
            gg = planner.graph
        except DexplanError:  # no graph (different components): no grid bound
            gg = None
        if gg is not None:
            nodes = direction_bests(
                planner.engine,
                planner.grid.points_deg(gg.cells),
                names=names,
                workers=planner.request.workers,
                **kw,
            )
            s_nodes, g_nodes = _around(planner, planner.start), _around(planner, planner.goal)
            graph = gg.graph
            for name in names:
                q = PATH_QUANTITIES[name]
                e = q.sign * ends[name]
                lvl = connectivity_bound(
                    graph.n_nodes, graph.src, graph.dst, q.sign * nodes[name], s_nodes, g_nodes
                )
                conn[name] = q.sign * float(min(lvl, np.nan_to_num(e, nan=-np.inf).min()))
        t_conn = time.perf_counter() - t1
    out = {}
    for o in objs:
        oq = o.quantity
        assert oq is not None
        b0, b1 = float(ends[oq.name][0]), float(ends[oq.name][1])
        out[o.name] = ObjectiveBound(o.name, oq.sign, b0, b1, conn[oq.name], t_end + t_conn)
    return out


def with_bound(plan: Plan, bound: ObjectiveBound) -> Plan:
    """The plan with its bound attached (``objective_bound``, ``bounds``)."""
    return replace(plan, objective_bound=bound.value, bounds=bound.to_dict(plan.objective_value))


# ----------------------------------------------------------------------------
# ties and the Pareto front
# ----------------------------------------------------------------------------


def _constraint_of(q: PathQuantity) -> Constraint | None:
    """The constraint that bounds quantity ``q`` (None: there is none, e.g. grip)."""
    for c in CONSTRAINTS.values():
        if c.quantity.name == q.name:
            return c
    return None


def _level(value: float, sign: int, tol: float) -> float:
    """The worst value that counts as tied with ``value``: ``tol`` relative."""
    return value - sign * tol * abs(value)


def _as_objective(planner: Planner, plan: Plan, obj: Objective) -> Plan:
    """``plan`` (planned for another objective or constraint) as a plan of ``obj`` under
    the planner's own constraints."""
    return replace(
        plan,
        objective=obj.name,
        objective_value=float(plan.summary[obj.summary]),
        constraints=planner.request.limits,
    )


def _relaxed_shortcut(planner: Planner, obj: Objective, plan: Plan, level: float) -> Plan | None:
    """The plan's path straightened with the bottleneck allowed down to ``level`` (every
    other constraint kept), checked densely; None if not shorter or not verified."""
    if not planner.request.smooth or plan.n_waypoints < 3:
        return None
    th = plan.theta_deg
    for _ in range(SHORTCUT_PASSES):
        shorter = shortcut(planner.checker, obj, th, level)
        if shorter.shape == th.shape and np.array_equal(shorter, th):
            break
        th = shorter
    if th.shape == plan.theta_deg.shape and np.array_equal(th, plan.theta_deg):
        return None
    samples, bad_pt, bad_seg = planner.checker.verify(th)
    if bad_pt.any() or bad_seg.any():
        return None
    m = measure_path(planner.engine, th, sheet=planner.sheet, direction=planner.request.direction)
    warnings = planner._friction_warnings(m)
    if warnings and planner.request.strict:
        return None
    cells = planner.grid.nearest_index(th)
    cells.setflags(write=False)
    return replace(
        plan,
        measures=m,
        cells=cells,
        start_cell=(int(cells[0, 0]), int(cells[0, 1])),
        goal_cell=(int(cells[-1, 0]), int(cells[-1, 1])),
        objective_value=float(m.summary[obj.summary]),
        verified_samples=samples,
        smoothed=True,
        warnings=warnings,
    )


def _constrained_length(
    planner: Planner, scene: Scene, obj: Objective, level: float
) -> Plan | None:
    """The shortest path with the objective's quantity bounded by ``level`` everywhere
    (a new planner on the same maps; None if the quantity has no constraint or the
    level cannot be met on the grid)."""
    assert obj.quantity is not None
    c = _constraint_of(obj.quantity)
    if c is None:
        return None
    limits = planner.request.limits
    old = limits.get(c.name)
    if old is not None and c.quantity.sign * old > c.quantity.sign * level:
        level = old
    req = replace(planner.request, constraints={**limits, c.name: level})
    try:
        p = Planner(scene, planner.maps, req).solve("length")
    except DexplanError:  # unreachable at that level on the grid, or not verified
        return None
    return _as_objective(planner, p, obj)


def _value_key(plan: Plan, obj: Objective) -> float:
    assert obj.quantity is not None
    return obj.quantity.sign * float(plan.summary[obj.summary])


def tie_break(
    planner: Planner, scene: Scene, plan: Plan, *, tol: float = TIE_TOL
) -> tuple[Plan, dict[str, Any]]:
    """Among paths whose bottleneck is within ``tol`` (relative) of ``plan``'s, the
    shortest found (see the module docs); ``plan`` itself if none is shorter.

    Returns
    -------
    (Plan, dict)
        The plan (its ``tie`` field set) and the same record: ``by``, ``tolerance``,
        ``relative``, ``level``, ``untied_length_deg``, ``untied_value``, ``source``
        ("optimum", "straightened" or "length plan").
    """
    obj = objective(plan.objective)
    if obj.kind is not Kind.BOTTLENECK or not (tol >= 0 and math.isfinite(tol)):
        raise ConfigurationError("tie_break needs a bottleneck plan and a finite tol >= 0")
    assert obj.quantity is not None
    sign = obj.quantity.sign
    level = _level(plan.objective_value, sign, tol)
    found: list[tuple[str, Plan]] = [("optimum", plan)]
    if math.isfinite(level):  # an unbounded optimum (mu_max = inf) has no tie level
        for source, cand in (
            ("straightened", _relaxed_shortcut(planner, obj, plan, level)),
            ("length plan", _constrained_length(planner, scene, obj, level)),
        ):
            if cand is not None and _value_key(cand, obj) >= sign * level:
                found.append((source, cand))
    source, best = min(found, key=lambda sp: sp[1].length_deg)  # the first of equal ones
    record = {
        "by": "length",
        "tolerance": tol,
        "relative": True,
        "level": json_float(level),
        "untied_length_deg": plan.length_deg,
        "untied_value": json_float(plan.objective_value),
        "source": source,
    }
    return replace(best, tie=record), record


@dataclass(frozen=True)
class ParetoPoint:
    """One level of a Pareto front: the shortest path found whose bottleneck is at least
    ``level`` (at most, for a minimised objective)."""

    level: float
    length_deg: float
    value: float
    source: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "level": json_float(self.level),
            "length_deg": json_float(self.length_deg),
            "value": json_float(self.value),
            "source": self.source,
        }


@dataclass(frozen=True)
class ParetoFront:
    """Length against a bottleneck (see :func:`pareto_front`).

    Attributes
    ----------
    objective : str
    quantity : str
        The bottleneck's path quantity.
    label, unit : str
        For tables and figures.
    sign : {+1, -1}
    points : tuple of ParetoPoint
        In increasing order of strictness (length non-decreasing).
    bound : float or None
        The proven bound on the bottleneck (:class:`ObjectiveBound`), if known.
    connectivity : float or None
        The grid's connectivity bound, if known.
    seconds : float
    """

    objective: str
    quantity: str
    label: str
    unit: str
    sign: int
    points: tuple[ParetoPoint, ...]
    bound: float | None = None
    connectivity: float | None = None
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (``pareto`` of plan.json)."""
        return {
            "objective": self.objective,
            "quantity": self.quantity,
            "sign": self.sign,
            "bound": None if self.bound is None else json_float(self.bound),
            "connectivity": None if self.connectivity is None else json_float(self.connectivity),
            "seconds": self.seconds,
            "points": [p.to_dict() for p in self.points],
        }


def pareto_front(
    planner: Planner,
    scene: Scene,
    optimum: Plan,
    shortest: Plan,
    *,
    levels: int = PARETO_LEVELS,
    bound: ObjectiveBound | None = None,
) -> ParetoFront:
    """The Pareto front of length against the bottleneck of ``optimum``'s objective.

    At ``levels`` levels evenly spaced from the bottleneck of ``shortest`` (the length
    plan) to that of ``optimum`` (the bottleneck plan), candidates are planned: the
    shortest path with the bottleneck's constraint at the level (where the quantity has
    one and the grid can meet it) and ``optimum``'s path straightened with the bottleneck
    allowed down to the level. Each level's point is the shortest of all candidates (of
    every level, ``optimum`` and ``shortest`` included) that meets it, so the lengths
    never decrease as the level gets stricter.
    """
    obj = objective(optimum.objective)
    q = obj.quantity
    if obj.kind is not Kind.BOTTLENECK or q is None:
        raise ConfigurationError(
            f"a Pareto front needs a bottleneck objective, got {optimum.objective!r}"
        )
    if int(levels) < 2:
        raise ConfigurationError(f"a Pareto front needs at least 2 levels, got {levels!r}")
    t0 = time.perf_counter()
    sign = q.sign
    lo, hi = float(shortest.summary[obj.summary]), float(optimum.objective_value)
    if sign * lo > sign * hi:  # the shortest path is as good: a front of one value
        lo = hi
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise PlanningError(
            f"no Pareto front of {obj.name}: the bottleneck of the shortest or of the "
            f"optimal path is not finite ({lo:g}, {hi:g})"
        )
    grid = np.linspace(lo, hi, int(levels))
    found: list[tuple[str, Plan]] = [
        ("optimum", optimum),
        ("shortest", _as_objective(planner, shortest, obj)),
    ]
    for lvl in grid[1:-1]:
        for source, cand in (
            ("length plan", _constrained_length(planner, scene, obj, float(lvl))),
            ("straightened", _relaxed_shortcut(planner, obj, optimum, float(lvl))),
        ):
            if cand is not None:
                found.append((source, cand))
    points = []
    for lvl in grid:
        ok = [(s, p) for s, p in found if _value_key(p, obj) >= sign * lvl]
        s, p = min(ok, key=lambda sp: sp[1].length_deg)
        points.append(ParetoPoint(float(lvl), p.length_deg, float(p.summary[obj.summary]), s))
    return ParetoFront(
        obj.name,
        q.name,
        q.label,
        q.unit,
        sign,
        tuple(points),
        None if bound is None else bound.value,
        None if bound is None else bound.connectivity,
        time.perf_counter() - t0,
    )


# ----------------------------------------------------------------------------
# planning with all of it
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class BoundedPlans:
    """What :func:`plan_bounded` returns.

    Attributes
    ----------
    paths : dict of str to Plan
        By objective, in the order asked; each bottleneck plan carries its bound
        (``objective_bound``, ``bounds``) and, with ties broken, its ``tie`` record.
    bounds : dict of str to ObjectiveBound
    pareto : ParetoFront or None
    planner : Planner
    seconds : dict of str to float
        ``plans``, ``bounds``, ``ties``, ``pareto``.
    """

    paths: dict[str, Plan]
    bounds: dict[str, ObjectiveBound]
    pareto: ParetoFront | None
    planner: Planner
    seconds: dict[str, float] = field(default_factory=dict)


def plan_bounded(
    scene: Scene,
    maps: MapSet | None = None,
    *,
    start_deg: ArrayLike,
    goal_deg: ArrayLike,
    objectives: Sequence[str] = ("length", "mu"),
    tie: str = "none",
    tie_tol: float = TIE_TOL,
    bounds: bool = True,
    grid_bound: bool = True,
    pareto: str | None = None,
    pareto_levels: int = PARETO_LEVELS,
    constraints: Mapping[str, float | None] | None = None,
    **options: Any,
) -> BoundedPlans:
    """:func:`~dexplan.planning.plan_paths` with the bounds of the bottleneck plans, ties
    broken and a Pareto front.

    Parameters
    ----------
    scene, maps, start_deg, goal_deg, objectives
        As for :func:`~dexplan.planning.plan_paths`.
    tie : {"none", "length"}
        "length": each bottleneck plan is replaced by the shortest path found within
        ``tie_tol`` of its optimum (:func:`tie_break`); "none": as planned.
    bounds : bool
        Attach the bounds (:func:`objective_bounds`) to every bottleneck plan.
    grid_bound : bool
        Compute the grid's connectivity bound too (evaluates every grid cell).
    pareto : str, optional
        A bottleneck objective whose Pareto front against length is computed (it is
        planned too, with ``length``, if not among ``objectives``).
    pareto_levels : int
    constraints : mapping, optional
        By constraint name (None: not imposed).
    **options
        The other fields of :class:`~dexplan.planning.PlanRequest` (``sheet``, ``grid``,
        ``mu``, ``direction``, ``smooth``, ``connectivity``, ``backend``, ``strict``,
        ...).
    """
    if tie not in TIES:
        raise ConfigurationError(f"tie must be one of {', '.join(TIES)}, got {tie!r}")
    objs = list(dict.fromkeys(objective(o).name for o in objectives))
    if not objs:
        raise ConfigurationError("objectives must name at least one objective")
    if pareto is not None and objective(pareto).kind is not Kind.BOTTLENECK:
        raise ConfigurationError(f"a Pareto front needs a bottleneck objective, got {pareto!r}")
    request = PlanRequest(
        start_deg=start_deg, goal_deg=goal_deg, constraints=dict(constraints or {}), **options
    )
    seconds = {}
    t = time.perf_counter()
    planner = Planner(scene, maps, request)
    extra = [o for o in ((pareto, "length") if pareto is not None else ()) if o not in objs]
    raw = {o: planner.solve(o) for o in (*objs, *extra)}
    seconds["plans"] = time.perf_counter() - t
    t = time.perf_counter()
    found = objective_bounds(planner, list(raw), connectivity=grid_bound) if bounds else {}
    seconds["bounds"] = time.perf_counter() - t
    t = time.perf_counter()
    if tie == "length":
        for o, p in raw.items():
            if objective(o).kind is Kind.BOTTLENECK:
                raw[o], _ = tie_break(planner, scene, p, tol=tie_tol)
    seconds["ties"] = time.perf_counter() - t
    for o, b in found.items():
        raw[o] = with_bound(raw[o], b)
    front = None
    if pareto is not None:
        t = time.perf_counter()
        front = pareto_front(
            planner,
            scene,
            raw[pareto],
            raw["length"],
            levels=pareto_levels,
            bound=found.get(objective(pareto).name),
        )
        seconds["pareto"] = time.perf_counter() - t
    return BoundedPlans({o: raw[o] for o in objs}, found, front, planner, seconds)
