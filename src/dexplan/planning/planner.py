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
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan._arrays import frozen_copy
from dexplan.engine import Engine, make_engine
from dexplan.errors import ConfigurationError, NoPathError, PlanningError, VerificationError
from dexplan.maps import MapSet, compute_maps, fmt_deg
from dexplan.mechanics import DEFAULT_TOLERANCES, Friction, Tolerances, as_friction
from dexplan.model import Scene
from dexplan.planning.diagnosis import choose_sheet
from dexplan.planning.graph import best_bottleneck, reachable, solve_route
from dexplan.planning.grid_graph import DEFAULT_CONNECTIVITY, MOVES, GridGraph
from dexplan.planning.measures import DirectionMode, PathMeasures, check_direction, measure_path
from dexplan.planning.objectives import Kind, Objective, constraint, objective
from dexplan.planning.result import Plan
from dexplan.planning.smoothing import SHORTCUT_PASSES, refine, shortcut
from dexplan.planning.verification import DEFAULT_SAMPLES_PER_STEP, PathChecker

__all__ = ["MAX_REPLANS", "PlanRequest", "Planner", "plan_path", "plan_paths"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Bound on verification-driven replanning rounds (each round removes every edge and
#: cell the last path's dense check found invalid); a thin invalid sliver crossed by a
#: path is normally avoided after one or two rounds.
MAX_REPLANS: Final = 25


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
            if maps.scene_name != scene.name:
                raise ConfigurationError(
                    f"the maps are of scene {maps.scene_name!r}, not of scene {scene.name!r}"
                )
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
        cells = self.region.cells
        self._s_cell = self._nearest_cell(self.start, cells)
        self._g_cell = self._nearest_cell(self.goal, cells)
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
        self._allowed: NDArray[np.bool_] | None = None

    def _nearest_cell(self, theta: Array, cells: IntArray) -> int:
        t1, t2 = self.grid.theta1_deg, self.grid.theta2_deg
        d2 = (t1[cells[:, 0]] - theta[0]) ** 2 + (t2[cells[:, 1]] - theta[1]) ** 2
        return int(np.argmin(d2))

    # -- the graph ----------------------------------------------------------------

    @property
    def graph(self) -> GridGraph:
        """The grid graph of the start's component (built on first use)."""
        if self._graph is None:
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
            parts.append(
                f"constraint {name} ({c.option}) {c.relation} {limit:g} makes the goal "
                f"unreachable: the best achievable {c.what} on a path from start to goal is "
                f"{best:.6g}"
            )
        if not parts:
            names = ", ".join(f"{k}={v:g}" for k, v in limits.items())
            parts.append(
                f"the constraints {names} can each be met alone but not together on one path "
                "from start to goal"
            )
        return PlanningError("; ".join(parts))

    # -- solving ------------------------------------------------------------------

    def _straight(self, obj: Objective) -> Plan | None:
        """The straight segment from the start cell to the goal cell when it is valid and
        meets every constraint: then it is the exact shortest path (no grid needed)."""
        if obj.kind is not Kind.SUM or obj.integrand is not None or not self.request.smooth:
            return None
        cells = self.region.cells
        a = self.grid.points_deg(cells[self._s_cell])
        b = self.grid.points_deg(cells[self._g_cell])
        if np.array_equal(a, b):
            return None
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

    def _smoothed(self, obj: Objective, th: Array, value: float, replans: int) -> Plan:
        """Straighten (and for a bottleneck objective refine) a verified grid path."""
        for _ in range(SHORTCUT_PASSES):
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
        samples, bad_pt, bad_seg = self.checker.verify(th)
        if bad_pt.any() or bad_seg.any():  # cannot happen: every piece was checked
            raise VerificationError(
                f"the shortened path failed its dense check on sheet '{self.sheet}'"
            )
        return self._make_plan(obj, th, samples, replans)

    def solve(self, name: str | Objective) -> Plan:
        """The optimal plan for one objective (see :func:`plan_path`)."""
        obj = objective(name)
        straight = self._straight(obj)
        if straight is not None:
            return straight
        gg = self.graph
        s, g = gg.s_node, gg.g_node
        if not reachable(gg.adj, self.allowed, s, g):
            raise self._constraint_error()
        allowed = self.allowed.copy()
        replans = 0
        n1, n2 = self.grid.shape
        while True:
            try:
                route = solve_route(gg.adj, obj, s, g, allowed)
            except NoPathError as exc:
                if replans == 0:
                    raise PlanningError(
                        f"objective {obj.name}: no path from start to goal on sheet "
                        f"'{self.sheet}' ({exc})"
                    ) from None
                raise VerificationError(
                    f"after removing the moves whose straight segments leave the valid region "
                    f"({replans} replans) the goal is unreachable on the {n1}x{n2} grid; "
                    "a finer grid may help"
                ) from None
            th = gg.theta_deg(self.grid, route.nodes)
            samples, bad_pt, bad_seg = self.checker.verify(th)
            if not bad_pt.any() and not bad_seg.any():
                if self.request.smooth and th.shape[0] > 2:
                    return self._smoothed(obj, th, route.value, replans)
                return self._make_plan(obj, th, samples, replans)
            if replans >= self.request.max_replans or bad_pt[0] or bad_pt[-1]:
                where = (
                    th[int(np.flatnonzero(bad_pt)[0])]
                    if bad_pt.any()
                    else th[int(np.flatnonzero(bad_seg)[0])]
                )
                raise VerificationError(
                    f"the planned path is not valid everywhere on sheet '{self.sheet}' (near "
                    f"theta = {fmt_deg(where)} deg) and could not be repaired in {replans} "
                    "replans; a finer grid may help"
                )
            allowed &= ~self._rejected(route.nodes[bad_pt], route.edges[bad_seg])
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
        cells = self.grid.nearest_index(th_deg)
        cells.setflags(write=False)
        return Plan(
            scene_name=self.scene.name,
            sheet=self.sheet,
            objective=obj.name,
            mu=self.friction.scale,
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
        Both must be valid grasps; the path runs between the valid grid cells nearest to
        them.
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
    connectivity : {8, 16}
        Moves of the grid graph: to the 8 neighbours, or (default) also the 8 knight moves
        (2, 1), ..., which give 16 directions of motion.
    backend : str
        The engine (:data:`dexplan.engine.BACKENDS`) of the plan and of the maps it
        computes when ``maps`` is None, chosen as :func:`~dexplan.maps.compute_maps`
        chooses.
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
        nearest valid configuration), lies outside the map window, or the constraints
        cannot be met (the message names the constraint and its best achievable value).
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
        **constraints,
    )
    return paths[objective]
