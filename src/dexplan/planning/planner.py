"""Planning: a :class:`PlanRequest` (what is asked, checked), a :class:`Planner` (one
problem, shared by several objectives) and the functions :func:`plan_path` and
:func:`plan_paths`.

The planner works on a map set's grid: it chooses the sheet (:mod:`.diagnosis`), builds
the grid graph of the start's component (:mod:`.grid_graph`), solves the objective
exactly on it (:mod:`.graph`), checks the path densely and replans around anything the
check rejects (:mod:`.verification`), then straightens and refines it
(:mod:`.smoothing`) and measures it (:mod:`.measures`) into a :class:`~.result.Plan`.

Examples
--------
>>> from dexplan.maps import compute_maps
>>> from dexplan.model import default_scene
>>> scene = default_scene()
>>> maps = compute_maps(scene, grid=101)
>>> p = plan_path(scene, maps, start_deg=(105, 75), goal_deg=(130, 110), objective="mu")
>>> p.sheet, p.theta_deg[0].tolist(), p.theta_deg[-1].tolist()
('+', [105.0, 75.0], [130.0, 110.0])
>>> bool(p.min_mu_max == p.mu_max.min()), p.verified_samples > 10 * (p.n_waypoints - 1)
(True, True)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan._arrays import frozen_copy
from dexplan.engine import Engine, make_engine
from dexplan.errors import (
    ConfigurationError,
    DexplanError,
    NoPathError,
    PlanningError,
    VerificationError,
)
from dexplan.maps import MapSet, compute_maps, fmt_deg
from dexplan.mechanics import DEFAULT_TOLERANCES, Friction, Tolerances, as_friction
from dexplan.model import Scene
from dexplan.planning.anyangle import (
    DEFAULT_REACH,
    METHODS,
    AnyAngleRoute,
    AnyAngleSearch,
    moves_within,
    route_points,
    sector_tables,
)
from dexplan.planning.diagnosis import choose_sheet
from dexplan.planning.graph import best_bottleneck, reachable, solve_route
from dexplan.planning.grid_graph import DEFAULT_CONNECTIVITY, MOVES, GridGraph
from dexplan.planning.measures import DirectionMode, PathMeasures, check_direction, measure_path
from dexplan.planning.objectives import OBJECTIVES, Kind, Objective, constraint, objective
from dexplan.planning.result import Plan
from dexplan.planning.smoothing import SHORTCUT_PASSES, refine, shortcut
from dexplan.planning.verification import DEFAULT_SAMPLES_PER_STEP, PathChecker
from dexplan.planning.zigzag import realise

__all__ = [
    "JOIN_CANDIDATES",
    "JOIN_SNAP",
    "MAX_REPLANS",
    "PlanRequest",
    "Planner",
    "plan_path",
    "plan_paths",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Bound on verification-driven replanning rounds (each round removes every edge and
#: cell the last path's dense check found invalid); a thin invalid sliver crossed by a
#: path is normally avoided after one or two rounds.
MAX_REPLANS: Final = 25

#: The valid grid cells nearest to an off-grid start or goal that are tried, nearest
#: first, for the straight piece joining the end to the grid path.
JOIN_CANDIDATES: Final = 16

#: An end this close to its cell (relative to the grid step) is that cell's waypoint
#: moved onto the end rather than joined by a piece (a piece so short has no reliable
#: direction of motion).
JOIN_SNAP: Final = 1e-9

#: The any-angle search's widest-path tree route replaces the shortest of the widest when
#: it is better densely by more than this (relative; the tables judge both alike).
ALTERNATIVE_GAIN: Final = 1e-4


def _as_point(value: ArrayLike, name: str) -> Array:
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise ConfigurationError(
            f"{name} must be two finite joint angles in degrees, got {value!r}"
        )
    return a


@dataclass(frozen=True)
class PlanRequest:
    """What a plan is asked to do, checked on construction (ConfigurationError otherwise).

    Parameters are those of :func:`plan_path`; ``constraints`` maps constraint names
    (:data:`~dexplan.planning.objectives.CONSTRAINTS`) to limits (None: not imposed).
    """

    start_deg: Any
    goal_deg: Any
    sheet: str | None = None
    grid: int | None = None
    mu: Any = 0.0
    constraints: Mapping[str, float | None] = field(default_factory=dict)
    samples_per_step: int = DEFAULT_SAMPLES_PER_STEP
    direction: str = "move"
    tol: Tolerances = DEFAULT_TOLERANCES
    max_replans: int = MAX_REPLANS
    smooth: bool = True
    connectivity: int = DEFAULT_CONNECTIVITY
    workers: int | None = None
    backend: str = "auto"
    strict: bool = False
    method: str = "any-angle"
    reach: int = DEFAULT_REACH
    zigzag: bool = True

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "start_deg", _as_point(self.start_deg, "start_deg"))
        set_(self, "goal_deg", _as_point(self.goal_deg, "goal_deg"))
        set_(self, "direction", check_direction(self.direction))
        if int(self.samples_per_step) < 1:
            raise ConfigurationError(
                f"samples_per_step must be >= 1, got {self.samples_per_step!r}"
            )
        if int(self.max_replans) < 0:
            raise ConfigurationError(f"max_replans must be >= 0, got {self.max_replans!r}")
        if self.connectivity not in MOVES:
            raise ConfigurationError(
                f"connectivity must be one of {', '.join(map(str, MOVES))}, "
                f"got {self.connectivity!r}"
            )
        if self.method not in METHODS:
            raise ConfigurationError(
                f"method must be one of {', '.join(METHODS)}, got {self.method!r}"
            )
        moves_within(self.reach)  # checks the reach
        limits: dict[str, float] = {}
        for name, value in self.constraints.items():
            constraint(name)
            if value is None:
                continue
            v = float(value)
            if math.isnan(v):
                raise ConfigurationError(f"constraint {name} must be a number, got {value!r}")
            limits[name] = v
        set_(self, "constraints", limits)

    @property
    def limits(self) -> dict[str, float]:
        """The imposed constraints' limits, by name."""
        return dict(self.constraints)  # type: ignore[arg-type]


def _unreachable(name: str, limit: float, best: str) -> str:
    """The message part of a constraint that alone makes the goal unreachable."""
    c = constraint(name)
    return (
        f"constraint {name} ({c.option}) {c.relation} {limit:g} makes the goal "
        f"unreachable: the best achievable {c.what} on a path from start to goal is {best}"
    )


def _constraints_error(parts: list[str], limits: Mapping[str, float]) -> PlanningError:
    """The constraint error: the parts, or, with none, that they cannot be met together."""
    if not parts:
        names = ", ".join(f"{k}={v:g}" for k, v in limits.items())
        parts = [
            f"the constraints {names} can each be met alone but not together on one path "
            "from start to goal"
        ]
    return PlanningError("; ".join(parts))


class Planner:
    """One planning problem: the maps, the engine, the sheet and the ends, shared by
    every objective :meth:`solve` is asked for (the graph and its mechanics are built
    once, when first needed)."""

    def __init__(self, scene: Scene, maps: MapSet | None, request: PlanRequest) -> None:
        self.scene = scene
        self.request = request
        friction: Friction = as_friction(request.mu, scene.n_contacts)
        self.friction = friction
        if maps is None:
            maps = compute_maps(
                scene,
                grid=request.grid,
                mu=friction,
                tol=request.tol,
                workers=request.workers,
                backend=request.backend,
            )
        else:
            maps.check_scene(scene)
            g = request.grid
            if g is not None and maps.shape != (int(g), int(g)):
                raise ConfigurationError(f"grid={g} does not match the maps' grid {maps.shape}")
        self.maps = maps
        n1, n2 = maps.shape
        self.engine: Engine = make_engine(
            request.backend, scene, npoints=n1 * n2, friction=friction, tol=request.tol
        )
        self.grid = maps.grid
        _ = self.grid.step  # a non-uniform axis is refused here
        self.start = self.grid.wrap_into_window(request.start_deg, "start")
        self.goal = self.grid.wrap_into_window(request.goal_deg, "goal")
        self.sheet = choose_sheet(self.engine, maps, self.start, self.goal, request.sheet)
        self.region = maps.sheets[self.sheet].region
        if self.region.cells.shape[0] == 0:
            raise PlanningError(
                f"no valid cell on sheet '{self.sheet}' of the {n1}x{n2} grid (theta1 "
                f"{self.grid.theta1_deg[0]:g} to {self.grid.theta1_deg[-1]:g}, theta2 "
                f"{self.grid.theta2_deg[0]:g} to {self.grid.theta2_deg[-1]:g} deg), though "
                f"start and goal are valid grasps: the grid is too coarse to plan on; try a "
                "finer grid (--grid)"
            )
        self.checker = PathChecker(
            self.engine,
            sheet=self.sheet,
            grid=self.grid,
            region=self.region,
            samples=int(request.samples_per_step),
            direction=request.direction,
            constraints=request.limits,
        )
        self._graph: GridGraph | None = None
        self._search: AnyAngleSearch | None = None
        self._allowed: NDArray[np.bool_] | None = None
        self._s_cell, self._g_cell = self._join_cells()

    # -- the ends -----------------------------------------------------------------

    def _candidates(self, theta: Array) -> IntArray:
        """The :data:`JOIN_CANDIDATES` valid cells nearest to ``theta`` (indices into
        ``region.cells``), nearest first, ties in cell order."""
        cells = self.region.cells
        t1, t2 = self.grid.theta1_deg, self.grid.theta2_deg
        d2 = (t1[cells[:, 0]] - theta[0]) ** 2 + (t2[cells[:, 1]] - theta[1]) ** 2
        k = min(JOIN_CANDIDATES, d2.size)
        idx = np.argpartition(d2, k - 1)[:k]
        return np.asarray(idx[np.lexsort((idx, d2[idx]))], dtype=np.int64)

    def _join_error(
        self, name: str, theta: Array, cand: IntArray, valid: NDArray[np.bool_]
    ) -> PlanningError:
        """No straight piece joins this end to any of its candidate cells."""
        near = self.grid.points_deg(self.region.cells[cand[0]])
        if valid.any():
            names = ", ".join(f"{k}={v:g}" for k, v in self.request.limits.items())
            why = f"breaks the constraints ({names}) on every piece that stays valid"
        else:
            why = "leaves the valid region on every one"
        n1, n2 = self.grid.shape
        return PlanningError(
            f"{name} {fmt_deg(theta)} cannot be joined to the {n1}x{n2} grid on sheet "
            f"'{self.sheet}': the straight piece to each of its {cand.size} nearest valid "
            f"cells (the nearest {fmt_deg(near)}, "
            f"{float(np.hypot(*(near - theta))):.3g} deg away) {why}; a finer grid may help"
        )

    def _join_cells(self) -> tuple[int, int]:
        """The valid cells (indices into ``region.cells``) the exact start and goal are
        joined to by straight pieces: of the nearest cells whose piece is valid
        everywhere and meets every constraint (:meth:`PathChecker.joins_ok`, each piece
        checked for its own direction: from the start to its cell, from its cell to the
        goal), the nearest start cell that has such a goal cell in its component, and
        the nearest such goal cell.

        Raises
        ------
        PlanningError
            No candidate piece of an end passes.
        """
        cells = self.region.cells
        s_cand, g_cand = self._candidates(self.start), self._candidates(self.goal)
        s_pts = self.grid.points_deg(cells[s_cand])
        g_pts = self.grid.points_deg(cells[g_cand])
        m = s_cand.size
        a = np.concatenate([np.broadcast_to(self.start, s_pts.shape), g_pts])
        b = np.concatenate([s_pts, np.broadcast_to(self.goal, g_pts.shape)])
        valid, meets = self.checker.joins_ok(a, b)
        ok = valid & meets
        for name, theta, cand, sl in (
            ("start", self.start, s_cand, slice(0, m)),
            ("goal", self.goal, g_cand, slice(m, None)),
        ):
            if not ok[sl].any():
                raise self._join_error(name, theta, cand, valid[sl])
        s_ok, g_ok = s_cand[ok[:m]], g_cand[ok[m:]]
        self._s_ok, self._g_ok = s_ok, g_ok
        comp = self.region.component_of_cell
        for s in s_ok:  # a loop over at most JOIN_CANDIDATES cells
            same = g_ok[comp[g_ok] == comp[s]]
            if same.size:
                return int(s), int(same[0])
        return int(s_ok[0]), int(g_ok[0])  # different components: the graph says so

    def _with_joins(self, th: Array) -> Array:
        """A grid path (degrees, from the start cell to the goal cell) with the exact
        start and goal joined to its ends by straight pieces (waypoints at most one grid
        step apart); an end within :data:`JOIN_SNAP` grid steps of its cell replaces
        the cell's waypoint."""
        snap = JOIN_SNAP * float(self.grid.step.min())
        th = np.array(th, dtype=np.float64)
        parts = []
        if float(np.hypot(*(th[0] - self.start))) <= snap:
            th[0] = self.start
        else:
            parts.append(self.checker.piece(self.start, th[0])[:-1])
        parts.append(th)
        if float(np.hypot(*(th[-1] - self.goal))) <= snap:
            th[-1] = self.goal
        else:
            parts.append(self.checker.piece(th[-1], self.goal)[1:])
        return np.concatenate(parts, axis=0)

    def _ends(self, obj: Objective) -> tuple[int, int, float]:
        """The graph nodes of the cells the ends are joined to for one objective, and
        the joins' worst value ``sign * value`` (inf for a sum objective, or without
        pieces): no grid route can make the plan better than this
        (:func:`~dexplan.planning.graph.solve_route`).

        For a sum objective the nearest cells (:meth:`_join_cells`). For a bottleneck
        objective the direction of a join matters (the mechanics are those of the
        direction of motion), so of the candidate cells whose pieces passed, in the
        graph's component, the one whose piece has the best bottleneck is taken (the
        nearest of equal ones; a zero-length join is the best).
        """
        gg = self.graph
        comp = self.region.component_of_cell
        keep = comp == comp[self._s_cell]

        def node(c: int) -> int:
            return int(np.count_nonzero(keep[:c]))

        if obj.kind is not Kind.BOTTLENECK:
            return gg.s_node, gg.g_node, math.inf
        s_c, g_c = self._s_ok[keep[self._s_ok]], self._g_ok[keep[self._g_ok]]
        vs, vg = self._join_values(obj, s_c, g_c)
        i, j = int(np.argmax(vs)), int(np.argmax(vg))  # the first: the nearest of ties
        return node(int(s_c[i])), node(int(g_c[j])), float(min(vs[i], vg[j]))

    def _join_values(self, obj: Objective, s_c: IntArray, g_c: IntArray) -> tuple[Array, Array]:
        """The bottleneck ``sign * value`` of the pieces joining the start to the cells
        ``s_c`` and the cells ``g_c`` to the goal (indices into ``region.cells``; inf for
        a zero-length join)."""
        cells = self.region.cells
        s_pts, g_pts = self.grid.points_deg(cells[s_c]), self.grid.points_deg(cells[g_c])
        a = np.concatenate([np.broadcast_to(self.start, s_pts.shape), g_pts])
        b = np.concatenate([s_pts, np.broadcast_to(self.goal, g_pts.shape)])
        snap = JOIN_SNAP * float(self.grid.step.min())
        moving = np.hypot(*(b - a).T) > snap
        values = np.full(a.shape[0], np.inf)
        if moving.any():
            values[moving], _ = self.checker.piece_values(
                obj, a[moving], b[moving], grid_check=False
            )
        return values[: s_c.size], values[s_c.size :]

    # -- the graph ----------------------------------------------------------------

    def _check_components(self) -> None:
        """NoPathError when the start's and the goal's cells lie in different components."""
        comp = self.region.component_of_cell
        s, g = self._s_cell, self._g_cell
        if comp[s] != comp[g]:
            n1, n2 = self.grid.shape
            raise NoPathError(
                f"start {fmt_deg(self.start)} and goal {fmt_deg(self.goal)} lie in "
                f"different connected components of the valid region on sheet "
                f"'{self.sheet}' ({int((comp == comp[s]).sum())} and "
                f"{int((comp == comp[g]).sum())} cells of {self.region.n_components} "
                f"components on the {n1}x{n2} grid): no path"
            )

    @property
    def search(self) -> AnyAngleSearch:
        """The any-angle search of the sheet (its sector tables built on first use)."""
        if self._search is None:
            tables = sector_tables(
                self.engine,
                self.grid.points_deg(self.region.cells),
                sheet=self.sheet,
                direction=self.request.direction,
                workers=self.request.workers,
            )
            self._search = AnyAngleSearch(
                self.region, self.grid, tables, self.request.reach, zigzag=self.request.zigzag
            )
        return self._search

    @property
    def graph(self) -> GridGraph:
        """The grid graph of the start's component (built on first use)."""
        if self._graph is None:
            self._check_components()
            s, g = self._s_cell, self._g_cell
            self._graph = GridGraph(
                self.engine,
                self.region,
                self.grid,
                sheet=self.sheet,
                start=s,
                goal=g,
                connectivity=self.request.connectivity,
                direction=self.request.direction,
                workers=self.request.workers,
            )
        return self._graph

    def _satisfies(self, name: str, limit: float) -> NDArray[np.bool_]:
        c = constraint(name)
        return c.holds(self.graph.graph.value(c.quantity.name), limit)

    @property
    def allowed(self) -> NDArray[np.bool_]:
        """The edges that meet every constraint."""
        if self._allowed is None:
            ok = np.ones(self.graph.graph.n_edges, dtype=bool)
            for name, limit in self.request.limits.items():
                ok &= self._satisfies(name, limit)
            self._allowed = ok
        return self._allowed

    def _constraint_error(self) -> PlanningError:
        gg = self.graph
        s, g = gg.s_node, gg.g_node
        everything = np.ones(gg.graph.n_edges, dtype=bool)
        parts = []
        limits = self.request.limits
        for name, limit in limits.items():
            if reachable(gg.adj, self._satisfies(name, limit), s, g):
                continue
            c = constraint(name)
            sign = c.quantity.sign
            key = sign * gg.graph.value(c.quantity.name)
            best = sign * best_bottleneck(gg.adj, key, everything, s, g)
            parts.append(_unreachable(name, limit, f"{best:.6g}"))
        return _constraints_error(parts, limits)

    # -- solving ------------------------------------------------------------------

    def _straight(self, obj: Objective) -> Plan | None:
        """The straight segment from the start to the goal when it is valid and meets
        every constraint: then it is the exact shortest path (no grid needed)."""
        if obj.kind is not Kind.SUM or obj.integrand is not None or not self.request.smooth:
            return None
        a, b = self.start, self.goal
        # cheap tests and constraints first; the dense check is the path's verification
        if not self.checker.pieces_ok(obj, a[None], b[None], math.inf, np.zeros(1), labels=False)[
            0
        ]:
            return None
        th = self.checker.piece(a, b)
        samples, bad_pt, bad_seg = self.checker.verify(th)
        if bad_pt.any() or bad_seg.any():
            return None
        return self._make_plan(obj, th, samples, 0)

    def _smoothed(
        self, obj: Objective, th: Array, value: float, replans: int, *, passes: int = -1
    ) -> Plan:
        """Straighten (``passes`` rounds, -1: :data:`SHORTCUT_PASSES`) and for a bottleneck
        objective refine a verified grid path."""
        passes = SHORTCUT_PASSES if passes < 0 else passes
        for _ in range(passes):
            shorter = shortcut(self.checker, obj, th, value)
            if shorter.shape == th.shape and np.array_equal(shorter, th):
                break
            th = shorter
        if obj.kind is Kind.BOTTLENECK:
            refined, measures = refine(self.checker, obj, th)
            if measures is not None:
                samples, bad_pt, bad_seg = self.checker.verify(refined)
                if not bad_pt.any() and not bad_seg.any():
                    return self._make_plan(obj, refined, samples, replans, measures=measures)
        return self._verified(obj, th, replans)

    def _verified(self, obj: Objective, th: Array, replans: int) -> Plan:
        """The plan of a path whose pieces were all checked: checked densely once more as
        a whole (``verified_samples`` counts every sample of it)."""
        samples, bad_pt, bad_seg = self.checker.verify(th)
        if bad_pt.any() or bad_seg.any():  # cannot happen: every piece was checked
            raise VerificationError(
                f"the planned path failed its dense check on sheet '{self.sheet}'"
            )
        return self._make_plan(obj, th, samples, replans)

    def _replanned_away(self, replans: int) -> VerificationError:
        """The goal became unreachable by removing what dense checks rejected."""
        n1, n2 = self.grid.shape
        return VerificationError(
            f"after removing the moves whose straight segments leave the valid region "
            f"({replans} replans) the goal is unreachable on the {n1}x{n2} grid; "
            "a finer grid may help"
        )

    def _unrepaired(
        self, th: Array, bad_pt: NDArray[np.bool_], bad_seg: NDArray[np.bool_], replans: int
    ) -> VerificationError:
        """A path still failing its dense check when replanning must stop."""
        where = (
            th[int(np.flatnonzero(bad_pt)[0])]
            if bad_pt.any()
            else th[int(np.flatnonzero(bad_seg)[0])]
        )
        return VerificationError(
            f"the planned path is not valid everywhere on sheet '{self.sheet}' (near "
            f"theta = {fmt_deg(where)} deg) and could not be repaired in {replans} "
            "replans; a finer grid may help"
        )

    def solve(self, name: str | Objective) -> Plan:
        """The optimal plan for one objective (see :func:`plan_path`)."""
        obj = objective(name)
        if np.array_equal(self.start, self.goal):
            return self._verified(obj, self.start[None], 0)
        straight = self._straight(obj)
        if straight is not None:
            return straight
        if self.request.method == "any-angle":
            return self._solve_any_angle(obj)
        gg = self.graph
        s, g, cap = self._ends(obj)
        if not reachable(gg.adj, self.allowed, s, g):
            s, g, cap = gg.s_node, gg.g_node, math.inf  # the nearest ends
            if obj.kind is Kind.BOTTLENECK:
                pair = np.array([self._s_cell]), np.array([self._g_cell])
                cap = float(min(v[0] for v in self._join_values(obj, *pair)))
            if not reachable(gg.adj, self.allowed, s, g):
                raise self._constraint_error()
        allowed = self.allowed.copy()
        replans = 0
        while True:
            try:
                route = solve_route(gg.adj, obj, s, g, allowed, cap=cap)
            except NoPathError as exc:
                if replans == 0:
                    raise PlanningError(
                        f"objective {obj.name}: no path from start to goal on sheet "
                        f"'{self.sheet}' ({exc})"
                    ) from None
                raise self._replanned_away(replans) from None
            th = gg.theta_deg(self.grid, route.nodes)
            _, bad_pt, bad_seg = self.checker.verify(th)
            if not bad_pt.any() and not bad_seg.any():
                th = self._with_joins(th)  # the joins were checked when they were chosen
                if self.request.smooth and th.shape[0] > 2:
                    value = route.value
                    if obj.kind is Kind.BOTTLENECK:  # the path's value: the joins' too
                        assert obj.quantity is not None
                        sign = obj.quantity.sign
                        value = sign * min(sign * value, cap)
                    return self._smoothed(obj, th, value, replans)
                return self._verified(obj, th, replans)
            if replans >= self.request.max_replans or bad_pt[0] or bad_pt[-1]:
                raise self._unrepaired(th, bad_pt, bad_seg, replans)
            allowed &= ~self._rejected(route.nodes[bad_pt], route.edges[bad_seg])
            replans += 1

    def _any_angle_ends(self, obj: Objective) -> tuple[int, int, float]:
        """The cells (indices into ``region.cells``) the ends are joined to and the joins'
        worst value, as :meth:`_ends` chooses them for the grid graph."""
        self._check_components()
        if obj.kind is not Kind.BOTTLENECK:
            return self._s_cell, self._g_cell, math.inf
        comp = self.region.component_of_cell
        keep = comp == comp[self._s_cell]
        # the join's direction matters: besides the nearest cells, every valid cell within
        # the moves' reach of the end (their directions), each join checked densely
        s_c = self._reach_candidates(self.start, self._s_ok, keep, to_cell=True)
        g_c = self._reach_candidates(self.goal, self._g_ok, keep, to_cell=False)
        vs, vg = self._join_values(obj, s_c, g_c)
        i, j = int(np.argmax(vs)), int(np.argmax(vg))  # the first: the nearest of ties
        return int(s_c[i]), int(g_c[j]), float(min(vs[i], vg[j]))

    def _reach_candidates(
        self, end: Array, nearest: IntArray, keep: NDArray[np.bool_], *, to_cell: bool
    ) -> IntArray:
        """The nearest join cells that passed, then the valid cells of ``keep`` within the
        any-angle reach of ``end`` whose straight join is valid everywhere and meets every
        constraint (nearest first)."""
        cells = self.region.cells
        near = nearest[keep[nearest]]
        idx = self.grid.nearest_index(end)
        r = int(self.request.reach)
        box = np.flatnonzero(
            keep
            & (np.abs(cells[:, 0] - idx[0]) <= r)
            & (np.abs(cells[:, 1] - idx[1]) <= r)
            & ~np.isin(np.arange(cells.shape[0]), near)
        )
        if box.size:
            pts = self.grid.points_deg(cells[box])
            ends = np.broadcast_to(end, pts.shape)
            a, b = (ends, pts) if to_cell else (pts, ends)
            valid, meets = self.checker.joins_ok(np.ascontiguousarray(a), np.ascontiguousarray(b))
            d2 = np.sum((pts - end) ** 2, axis=1)
            ok = box[valid & meets]
            box = ok[np.argsort(d2[valid & meets], kind="stable")]
        return np.concatenate([near, box]).astype(np.int64)

    def _route_waypoints(
        self, obj: Objective, route: AnyAngleRoute, cap: float
    ) -> tuple[Array, IntArray]:
        """A route's waypoints (at most one grid step apart, zigzags realised where the
        route counted them) and per waypoint -1 at a corner, else its piece."""
        corners = route_points(self.search, route)
        if route.zigzag:
            assert obj.quantity is not None
            return realise(
                self.engine,
                self.sheet,
                obj.quantity,
                corners,
                min(route.value, cap),
                float(self.grid.step.min()),
            )
        parts, piece_of = [corners[:1]], [-1]
        for p in range(corners.shape[0] - 1):
            w = self.checker.piece(corners[p], corners[p + 1])[1:]
            parts.append(w)
            piece_of.extend([p] * (w.shape[0] - 1) + [-1])
        return np.concatenate(parts, axis=0), np.asarray(piece_of, dtype=np.int64)

    def _dense_bottleneck(self, obj: Objective, th: Array) -> float:
        """A bottleneck objective's value (maximised form) over a polyline's pieces."""
        v, _ = self.checker.piece_values(obj, th[:-1], th[1:])
        return float(v.min())

    def _any_angle_constraint_error(self, s: int, g: int) -> PlanningError:
        """What :meth:`_constraint_error` says, for the any-angle search: each constraint
        that alone makes the goal unreachable, with the best value a plan reaches (that
        quantity's bottleneck plan, without constraints)."""
        sa = self.search
        limits = self.request.limits
        shortest = objective("length")
        parts = []
        free: Planner | None = None
        for name, limit in limits.items():
            if sa.route(shortest, s, g, limits={name: limit}) is not None:
                continue
            c = constraint(name)
            obj_c = next(
                o
                for o in OBJECTIVES.values()
                if o.quantity is not None and o.quantity.name == c.quantity.name
            )
            if free is None:
                free = Planner(self.scene, self.maps, replace(self.request, constraints={}))
            try:
                best = f"{free.solve(obj_c).objective_value:.6g}"
            except DexplanError:
                best = "not known (no plan without the constraints either)"
            parts.append(_unreachable(name, limit, best))
        return _constraints_error(parts, limits)

    def _solve_any_angle(self, obj: Objective) -> Plan:
        """:meth:`solve` with the any-angle search (:mod:`.anyangle`): search, check the
        path densely, ban what the check rejects and search again, then straighten and
        refine it as a grid path."""
        sa = self.search
        s, g, cap = self._any_angle_ends(obj)
        limits = self.request.limits
        banned_cells: list[int] = []
        banned_edges: list[int] = []
        replans = 0
        while True:
            route = sa.route(
                obj,
                s,
                g,
                start_value=cap,
                limits=limits,
                banned_cells=banned_cells,
                banned_edges=banned_edges,
            )
            if route is None and replans == 0 and (s, g) != (self._s_cell, self._g_cell):
                s, g = self._s_cell, self._g_cell  # the nearest ends
                if obj.kind is Kind.BOTTLENECK:
                    pair = np.array([s]), np.array([g])
                    cap = float(min(v[0] for v in self._join_values(obj, *pair)))
                continue
            if route is None:
                if replans == 0:
                    if limits:
                        raise self._any_angle_constraint_error(s, g)
                    raise PlanningError(
                        f"objective {obj.name}: no path from start to goal on sheet "
                        f"'{self.sheet}' (the goal's cell is not reachable with a value)"
                    )
                raise self._replanned_away(replans)
            th, at = self._route_waypoints(obj, route, cap)
            alt = route.alternative
            if alt is not None and obj.quantity is not None:
                # the widest-path tree's route against the shortest of the widest: the
                # better one densely (they tie on the tables), the shortest on a tie
                th_alt, at_alt = self._route_waypoints(obj, alt, cap)
                _, bad_a, bad_s = self.checker.verify(th_alt)
                if not bad_a.any() and not bad_s.any():
                    mine = self._dense_bottleneck(obj, th)
                    other = self._dense_bottleneck(obj, th_alt)
                    if other > mine + ALTERNATIVE_GAIN * max(abs(mine), 1e-300):
                        route, th, at = alt, th_alt, at_alt
            seg_piece = np.concatenate([[0], np.cumsum(at[1:] == -1)])[
                :-1
            ]  # the piece of each segment of th
            _, bad_pt, bad_seg = self.checker.verify(th)
            if not bad_pt.any() and not bad_seg.any():
                th = self._with_joins(th)  # the joins were checked when they were chosen
                if self.request.smooth and th.shape[0] > 2:
                    value = route.value
                    if obj.kind is Kind.BOTTLENECK:
                        # the path's own dense bottleneck (the tables judge a piece by
                        # the cells it passes): straightening must not fall below it
                        assert obj.quantity is not None
                        dense, _ = self.checker.piece_values(obj, th[:-1], th[1:])
                        value = obj.quantity.sign * max(min(value, cap), float(dense.min()))
                        a, b = self.start, self.goal
                        if self.checker.pieces_ok(obj, a[None], b[None], value, np.zeros(1))[0]:
                            th = self.checker.piece(a, b)  # as good, and the shortest
                        # the route is already the shortest of the widest on the tables:
                        # only the refinement (straightening would trade the bottleneck
                        # down to the tables' level, and costs 2 s on a long margin path)
                        return self._smoothed(obj, th, value, replans, passes=0)
                    return self._smoothed(obj, th, value, replans)
                return self._verified(obj, th, replans)
            if replans >= self.request.max_replans or bad_pt[0] or bad_pt[-1]:
                raise self._unrepaired(th, bad_pt, bad_seg, replans)
            corner_idx = np.flatnonzero(at == -1)  # the corners' positions in th
            bad_corner = bad_pt[corner_idx]
            banned_cells.extend(int(c) for c in route.cells[bad_corner])
            bad_pieces = {int(p) for p in at[bad_pt & (at >= 0)]}
            bad_pieces.update(int(p) for p in seg_piece[bad_seg])
            for p in sorted(bad_pieces):  # each rejected piece, both ways
                k = int(route.moves[p])
                banned_edges.append(sa.edge_key(int(route.cells[p]), k))
                banned_edges.append(sa.edge_key(int(route.cells[p + 1]), sa.reverse_move(k)))
            replans += 1

    def _rejected(self, dead: IntArray, edges: IntArray) -> NDArray[np.bool_]:
        """Edges to remove after a failed dense check: every edge at a node the check
        rejected, and the rejected segments both ways (a segment is invalid both ways)."""
        graph = self.graph.graph
        out = np.isin(graph.src, dead) | np.isin(graph.dst, dead)
        rev_key = graph.dst[edges] * graph.n_nodes + graph.src[edges]
        key = graph.src * graph.n_nodes + graph.dst
        out[edges] = True
        out[np.isin(key, rev_key)] = True
        return out

    def _make_plan(
        self,
        obj: Objective,
        th_deg: Array,
        samples: int,
        replans: int,
        *,
        measures: PathMeasures | None = None,
    ) -> Plan:
        m = (
            measure_path(self.engine, th_deg, sheet=self.sheet, direction=self.request.direction)
            if measures is None
            else measures
        )
        warnings = self._friction_warnings(m)
        if warnings and self.request.strict:
            raise PlanningError(f"objective {obj.name}: {warnings[0]} (refused: strict)")
        cells = self.grid.nearest_index(th_deg)
        cells.setflags(write=False)
        return Plan(
            scene_name=self.scene.name,
            sheet=self.sheet,
            objective=obj.name,
            mu=self.friction.scale,
            friction=tuple(float(c) for c in self.friction.coefficients),
            direction_mode=self.request.direction,
            constraints=self.request.limits,
            start_deg=frozen_copy(self.start),
            goal_deg=frozen_copy(self.goal),
            start_cell=(int(cells[0, 0]), int(cells[0, 1])),
            goal_cell=(int(cells[-1, 0]), int(cells[-1, 1])),
            cells=cells,
            measures=m,
            objective_value=float(m.summary[obj.summary]),
            verified_samples=samples,
            replans=replans,
            smoothed=self.request.smooth and th_deg.shape[0] > 2,
            warnings=warnings,
            method=self.request.method,
        )

    def _friction_warnings(self, m: PathMeasures) -> tuple[str, ...]:
        """What a plan must say about its friction: the forces and torques are those of
        the all-sliding mode at friction ``mu``, which is the planned motion only where
        ``mu <= mu_max``; one sentence naming the first waypoint where it is not."""
        mu = self.friction.scale
        above = np.flatnonzero(m.mu_max < mu)  # NaN (no pose) cannot be on a valid path
        if above.size == 0:
            return ()
        k = int(above[0])
        return (
            f"friction mu = {mu:g} is above mu_max at {above.size} of {m.mu_max.size} "
            f"waypoints, first at waypoint {k}, theta = {fmt_deg(m.theta_deg[k])} deg, where "
            f"mu_max = {float(m.mu_max[k]):.4g}: there the all-sliding forces and torques "
            "are not those of the planned motion (a normal force may be negative); the "
            f"constraint min_mu (--min-mu) {mu:g} keeps mu_max >= mu along the path",
        )


def plan_paths(
    scene: Scene,
    maps: MapSet | None = None,
    *,
    start_deg: ArrayLike,
    goal_deg: ArrayLike,
    objectives: Sequence[str] = ("length", "mu"),
    sheet: str | None = None,
    grid: int | None = None,
    mu: Any = 0.0,
    samples_per_step: int = DEFAULT_SAMPLES_PER_STEP,
    direction: DirectionMode = "move",
    tol: Tolerances = DEFAULT_TOLERANCES,
    max_replans: int = MAX_REPLANS,
    smooth: bool = True,
    connectivity: int = DEFAULT_CONNECTIVITY,
    backend: str = "auto",
    strict: bool = False,
    method: str = "any-angle",
    reach: int = DEFAULT_REACH,
    zigzag: bool = True,
    **constraints: float | None,
) -> dict[str, Plan]:
    """Plan with several objectives, sharing the graph and the direction-aware mechanics.

    Parameters are those of :func:`plan_path`; ``objectives`` lists the objectives
    (duplicates are planned once). Returns ``{objective: Plan}`` in the given order.
    """
    objs = list(dict.fromkeys(objective(o).name for o in objectives))
    if not objs:
        raise ConfigurationError("objectives must name at least one objective")
    request = PlanRequest(
        start_deg=start_deg,
        goal_deg=goal_deg,
        sheet=sheet,
        grid=grid,
        mu=mu,
        constraints=constraints,
        samples_per_step=samples_per_step,
        direction=direction,
        tol=tol,
        max_replans=max_replans,
        smooth=smooth,
        connectivity=connectivity,
        backend=backend,
        strict=strict,
        method=method,
        reach=reach,
        zigzag=zigzag,
    )
    planner = Planner(scene, maps, request)
    return {o: planner.solve(o) for o in objs}


def plan_path(
    scene: Scene,
    maps: MapSet | None = None,
    *,
    start_deg: ArrayLike,
    goal_deg: ArrayLike,
    objective: str = "length",
    sheet: str | None = None,
    grid: int | None = None,
    mu: Any = 0.0,
    samples_per_step: int = DEFAULT_SAMPLES_PER_STEP,
    direction: DirectionMode = "move",
    tol: Tolerances = DEFAULT_TOLERANCES,
    max_replans: int = MAX_REPLANS,
    smooth: bool = True,
    connectivity: int = DEFAULT_CONNECTIVITY,
    backend: str = "auto",
    strict: bool = False,
    method: str = "any-angle",
    reach: int = DEFAULT_REACH,
    zigzag: bool = True,
    **constraints: float | None,
) -> Plan:
    """An optimal joint trajectory from ``start_deg`` to ``goal_deg`` in one sheet's valid
    region.

    Parameters
    ----------
    scene : Scene
    maps : MapSet, optional
        Maps of the scene (only their labels and grid are used). Default: computed with
        :func:`~dexplan.maps.compute_maps` on ``grid``.
    start_deg, goal_deg : (2,) joint angles in degrees
        Both must be valid grasps; the path starts and ends exactly there. Each is
        joined to the grid path by a straight piece to the nearest valid grid cell whose
        piece is valid everywhere and meets every constraint (dense check, the piece's
        own direction of motion; of the :data:`JOIN_CANDIDATES` nearest cells), and the
        path's measures include these pieces.
    objective : str
        One of :data:`~dexplan.planning.objectives.OBJECTIVES`.
    sheet : {"+", "-"}, optional
        Default: the sheet on which the start (and the goal) is valid.
    grid : int, optional
        Grid points per axis when ``maps`` is None (default: the scene's).
    mu : float or sequence of float
        Friction coefficient (or one per contact) of the forces and torques (all-sliding
        mode of each move).
    samples_per_step : int
        Dense verification samples per grid step.
    direction : {"move", "nominal"}
        Mechanics for each move's own direction (default) or, as in the paper, for the
        scene's nominal joint velocity everywhere.
    tol : Tolerances
    max_replans : int
        Bound on verification-driven replanning rounds.
    smooth : bool
        Shorten the optimal grid path with straight pieces (any angle, waypoints at most
        one grid step apart) wherever that keeps it valid (dense check), keeps every
        constraint and does not worsen the objective, then for the bottleneck objectives
        move its corners off the grid where that raises the bottleneck
        (:mod:`~dexplan.planning.smoothing`); False returns the exact grid optimum.
    method : {"any-angle", "grid"}
        "any-angle" (default): moves to every cell within ``reach``, each judged for its
        own direction from per-cell sector tables (:mod:`~dexplan.planning.anyangle`);
        "grid": the exact optimum of the grid graph of ``connectivity``.
    reach : int
        The any-angle moves' largest length in grid steps (maximum norm; default 12: 368
        directions).
    zigzag : bool
        Any-angle bottleneck plans of mu_max, forces and torques: a move between two good
        sectors of directions is made as a fine zigzag between them
        (:mod:`~dexplan.planning.zigzag`); False: every move by its own direction.
    connectivity : {8, 16, 32, 48, 80}
        With ``method="grid"``: directions of the moves of the grid graph
        (:data:`~dexplan.planning.MOVES`): the 8 neighbours, also the 8 knight moves
        (2, 1), ... (16), or every primitive move of at most 3 (32, default), 4 (48) or
        5 (80) cells; a move only where every cell its segment passes through is valid.
        More directions come closer to the any-angle optimum (``bench/directions.py``).
    backend : str
        The engine (:data:`dexplan.engine.BACKENDS`) of the plan and of the maps it
        computes when ``maps`` is None, chosen as :func:`~dexplan.maps.compute_maps`
        chooses.
    strict : bool
        Refuse a plan whose friction ``mu`` is above its mu_max at some waypoint
        (PlanningError); by default such a plan is returned with a warning
        (:attr:`Plan.warnings`).
    **constraints : float, optional
        Bounds that must hold everywhere along the path, by constraint name
        (:data:`~dexplan.planning.objectives.CONSTRAINTS`: ``min_mu``, ``min_margin``,
        ``max_force``, ``max_torque``).

    Returns
    -------
    Plan

    Raises
    ------
    PlanningError
        Start or goal is not a valid grasp (the message gives its label, why, and the
        nearest valid configuration), lies outside the map window, or cannot be joined
        to the grid by a valid straight piece; the grid has no valid cell on the sheet;
        the constraints cannot be met (the message names the constraint and its best
        achievable value); with ``strict``, ``mu`` is above the path's mu_max somewhere.
    ConfigurationError
        ``maps`` are not of ``scene`` (:meth:`~dexplan.maps.MapSet.check_scene`).
    NoPathError
        Start and goal are on different sheets or in different components.
    VerificationError
        The dense check fails and replanning cannot repair it.
    """
    paths = plan_paths(
        scene,
        maps,
        start_deg=start_deg,
        goal_deg=goal_deg,
        objectives=(objective,),
        sheet=sheet,
        grid=grid,
        mu=mu,
        samples_per_step=samples_per_step,
        direction=direction,
        tol=tol,
        max_replans=max_replans,
        smooth=smooth,
        connectivity=connectivity,
        backend=backend,
        strict=strict,
        method=method,
        reach=reach,
        zigzag=zigzag,
        **constraints,
    )
    return paths[objective]
