"""Intra-cell planning: optimal joint trajectories through the valid region of one sheet.

The planner works on a map set's grid (MECHANICS.md; paper sections 2.2 and 3-7). The
valid cells (label 4) of one sheet are the nodes of a directed graph whose edges are
moves to other valid cells: the 8 neighbours and (with the default ``connectivity=16``)
the 8 knight moves (2, 1), (1, 2), ..., which need the two cells they pass between to
be valid as well. A move has a joint-velocity direction (its step in degrees,
``(di * dtheta1, dj * dtheta2)``; cells may be non-square), and the mode of motion
depends on it, so every edge carries the mechanics *for its own direction*: mu_max,
the velocity margin and the friction-dependent forces and torques are evaluated with
the closed-form engine (:func:`dexplan.mechanics.analyse`) at both end cells of the
move with the move's joint velocity, and an edge's value is the worse of its two end
values. Moving backwards reverses every sliding direction, so the graph is directed.
With ``direction="nominal"`` every move uses the scene's nominal joint velocity
instead, as the paper does.

Objectives (all exact on the grid graph):

``length``
    Shortest path in joint space (degrees), Dijkstra.
``mu``
    Largest smallest mu_max along the path (a bottleneck path); the optimal
    bottleneck value is found exactly by bisection over the sorted distinct edge
    values with a reachability test, then the shortest path among the edges at or
    above it is returned (the lexicographic optimum).
``mean-mu``
    Smallest path integral of 1/mu_max (the well-posed form of "the best average
    mu_max": a path average would reward detours), Dijkstra with edge weight
    ``length * (1/mu_a + 1/mu_b) / 2``.
``margin``
    Largest smallest velocity margin (bottleneck, ties by length).
``force``
    Smallest largest normal contact force (bottleneck, ties by length).
``torque``
    Smallest largest absolute joint torque (bottleneck, ties by length).

Constraints (``min_mu``, ``min_margin``, ``max_force``, ``max_torque``) remove the
edges that violate them before any objective is optimised. The resulting path is
checked densely with the closed-form engine (``samples_per_step`` samples per grid
step); an edge whose straight segment leaves the valid region is removed and the
plan is redone.

With ``smooth=True`` (the default) the verified grid optimum is then shortened by
straight pieces of any direction (greedy shortcuts, each checked densely, with every
constraint and the objective re-evaluated for the piece's own direction at points at
most one grid step apart; a piece is taken only if the objective does not get worse).
For the bottleneck objectives it is then refined off the grid: the corners next to the
bottleneck are moved, or a corner added at it, by steps from one grid step down to 1/64
of one, wherever that raises the bottleneck (each new piece checked as a shortcut is;
the result is kept only if it is strictly better). This can lengthen the path (ties are
broken by length only among equal bottlenecks). ``smooth=False`` returns the exact grid
optimum.

Waypoint values: at a waypoint where the direction changes, each quantity is the worse
of its values for the arriving and the leaving move (forces and torques: the vector of
the move with the larger maximum), so the summary of a path is exactly the extreme of
its waypoint values and equals the planner's objective.

The engine: ``backend="numpy"`` is the reference (:mod:`dexplan.mechanics`);
``"compiled"`` runs the same formulas in the numba kernels of :mod:`dexplan._kernel`
(every node, piece and dense sample, results equal to rounding, so plans equal up to
floating-point ties); ``"auto"`` chooses as :func:`~dexplan.maps.compute_maps` does.
What depends on the maps' labels only (valid cells, components, the one-cell dilation
of the valid region) is kept per label array and shared by every plan on the maps.

Examples
--------
>>> import numpy as np
>>> from dexplan.maps import compute_maps
>>> from dexplan.scene import default_scene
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
import threading
import weakref
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields, replace
from typing import Any, Final, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.errors import ConfigurationError, NoPathError, PlanningError, VerificationError
from dexplan.kinematics import SHEETS, check_sheet, sheet_geometry
from dexplan.maps import DEFAULT_CHUNK, MapSet, _resolve_backend, compute_maps, worker_count
from dexplan.mechanics import (
    DEFAULT_TOLERANCES,
    LABEL_NAMES,
    SINGULAR,
    UNSTABLE,
    VALID,
    Tolerances,
    analyse,
    analyse_geometry,
    check_mu,
    grasp_labels,
    sliding_velocity_matrix,
    unit_joint_velocity,
)
from dexplan.scene import Scene

__all__ = [
    "BOTTLENECK_OBJECTIVES",
    "CONSTRAINTS",
    "DEFAULT_CONNECTIVITY",
    "DEFAULT_SAMPLES_PER_STEP",
    "DIRECTION_MODES",
    "KNIGHT_MOVES",
    "MAX_REPLANS",
    "MOVES",
    "MOVES_8",
    "OBJECTIVES",
    "OBJECTIVE_FIELDS",
    "SUMMARY_KEYS",
    "Path",
    "PathMeasures",
    "Route",
    "RouteGraph",
    "best_route",
    "check_direction",
    "check_objective",
    "path_measures",
    "plan_path",
    "plan_paths",
    "route_graph",
    "route_value",
    "why_invalid",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
DirectionMode = Literal["move", "nominal"]

#: The objectives, in the order the command line lists them.
OBJECTIVES: Final = ("length", "mu", "mean-mu", "margin", "force", "torque")

#: Bottleneck objectives: edge attribute and sign (+1: maximise its smallest value,
#: -1: minimise its largest value).
BOTTLENECK_OBJECTIVES: Final[Mapping[str, tuple[str, int]]] = {
    "mu": ("mu_max", 1),
    "margin": ("velocity_margin_deg", 1),
    "force": ("max_normal_force", -1),
    "torque": ("max_abs_joint_torque", -1),
}

#: Constraints: edge attribute, sign as in :data:`BOTTLENECK_OBJECTIVES`, command-line
#: option and a human description of the bottleneck value.
CONSTRAINTS: Final[Mapping[str, tuple[str, int, str, str]]] = {
    "min_mu": ("mu_max", 1, "--min-mu", "smallest mu_max"),
    "min_margin": ("velocity_margin_deg", 1, "--min-margin", "smallest velocity margin (deg)"),
    "max_force": ("max_normal_force", -1, "--max-force", "largest normal contact force"),
    "max_torque": ("max_abs_joint_torque", -1, "--max-torque", "largest absolute joint torque"),
}

#: How the joint-velocity direction of the mechanics is chosen: "move" (the direction
#: of each grid move; the default) or "nominal" (the scene's fixed nominal direction
#: for every move, as in the paper).
DIRECTION_MODES: Final = ("move", "nominal")

#: The 8 grid moves (di, dj) in (theta1 index, theta2 index), counter-clockwise from +theta1.
MOVES_8: Final = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))
#: The 8 knight moves that a 16-connected grid adds: they give the moves 16 directions
#: instead of 8, which matters because the mode of motion depends on the direction.
KNIGHT_MOVES: Final = ((2, 1), (1, 2), (-1, 2), (-2, 1), (-2, -1), (-1, -2), (1, -2), (2, -1))
#: Moves of each supported connectivity.
MOVES: Final[Mapping[int, tuple[tuple[int, int], ...]]] = {8: MOVES_8, 16: MOVES_8 + KNIGHT_MOVES}
#: Default connectivity of the grid graph.
DEFAULT_CONNECTIVITY: Final = 16

#: Default number of dense verification samples per grid step (the issue asks >= 10).
DEFAULT_SAMPLES_PER_STEP: Final = 10

#: Bound on verification-driven replanning rounds (each round removes every edge and
#: cell the last path's dense check found invalid); a thin invalid sliver crossed by
#: a path is normally avoided after one or two rounds.
MAX_REPLANS: Final = 25

#: A straight shortcut is cut into ceil(length / grid step) sub-steps; this relative
#: slack keeps a piece exactly one grid step long (e.g. an axis move) from being cut in
#: two by rounding of its length.
SHORTCUT_ROUNDING: Final = 1e-9

#: The shortcut pass tests, in one batch, every piece that skips up to this many
#: waypoints; only a waypoint that reaches that far is then extended one test at a time.
SHORTCUT_LOOKAHEAD: Final = 4

#: When the shortcut pass first needs a piece from a waypoint, it tests in the same batch
#: the pieces its search may need next: the rest of the gallop and this many levels of
#: the bisection that would follow (2^levels - 1 pieces)...
SHORTCUT_PREFETCH_DEPTH: Final = 3
#: ... as long as their total length stays within this many grid steps (the first is
#: always tested): speculative tests cost work, a call costs ~0.5 ms (more with NumPy).
SHORTCUT_PREFETCH_STEPS: Final = 400

#: Rounds of the shortcut pass (the second one straightens what the first left bent,
#: e.g. where the first greedy choice stopped short; more rarely gain anything).
SHORTCUT_PASSES: Final = 2

#: Refinement of a bottleneck path after straightening (``smooth=True``): the corners of
#: the path next to its bottleneck are moved, and corners added at the bottleneck point,
#: by steps of REFINE_FIRST_STEP grid steps, halved when no move helps, down to
#: REFINE_LAST_STEP grid steps: off the grid's 16 directions and cell centres the
#: bottleneck of a direction-aware path can still rise (on the default scene's mu plan,
#: grid 401: 0.3887 -> 0.389x). A move is kept only when it raises the path's bottleneck
#: by more than REFINE_GAIN (relative) and its pieces pass the same dense and constraint
#: checks as a shortcut.
REFINE_FIRST_STEP: Final = 1.0
REFINE_LAST_STEP: Final = 1.0 / 64
REFINE_GAIN: Final = 1e-9
#: Bound on the refinement's rounds (each evaluates up to 24 candidate moves in one batch).
REFINE_MAX_ROUNDS: Final = 120

#: Relative tolerance on the uniformity of a map's grid axes: linspace spacing varies
#: by rounding only (~1e-15 relative); anything larger means a non-uniform axis.
GRID_UNIFORMITY_TOL: Final = 1e-9


# ----------------------------------------------------------------------------
# the graph and exact route optimisation
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class RouteGraph:
    """A directed graph of moves with the mechanics of each move (edges sorted by (src, dst)).

    Attributes
    ----------
    n_nodes : int
    src, dst : int arrays (E,)
        Edge ends; no parallel edges, no self loops.
    length : (E,) edge length (degrees in joint space)
    mu_max, velocity_margin_deg : (E,) the smaller of the two end values
    max_normal_force, max_abs_joint_torque : (E,) the larger of the two end values
    mean_inverse_mu : (E,) mean of 1/mu_max at the two ends (inf where an end has mu_max = 0)
    """

    n_nodes: int
    src: IntArray
    dst: IntArray
    length: Array
    mu_max: Array
    velocity_margin_deg: Array
    max_normal_force: Array
    max_abs_joint_torque: Array
    mean_inverse_mu: Array

    @property
    def n_edges(self) -> int:
        """Number of (directed) edges."""
        return int(self.src.size)

    def edge_ids(self, nodes: ArrayLike) -> IntArray:
        """Edge indices of consecutive node pairs of a route, shape (k - 1,).

        Raises
        ------
        ConfigurationError
            If two consecutive nodes are not joined by an edge.
        """
        v = np.asarray(nodes, dtype=np.int64)
        if v.size < 2:
            return np.zeros(0, dtype=np.int64)
        key = self.src * self.n_nodes + self.dst
        want = v[:-1] * self.n_nodes + v[1:]
        pos = np.searchsorted(key, want)
        ok = (pos < key.size) & (key[np.minimum(pos, key.size - 1)] == want)
        if not np.all(ok):
            k = int(np.flatnonzero(~ok)[0])
            raise ConfigurationError(f"no edge from node {v[k]} to node {v[k + 1]}")
        return pos.astype(np.int64)


def route_graph(
    n_nodes: int,
    src: ArrayLike,
    dst: ArrayLike,
    *,
    length: ArrayLike,
    mu_max: ArrayLike | None = None,
    velocity_margin_deg: ArrayLike | None = None,
    max_normal_force: ArrayLike | None = None,
    max_abs_joint_torque: ArrayLike | None = None,
    mean_inverse_mu: ArrayLike | None = None,
) -> RouteGraph:
    """Build a :class:`RouteGraph` from edge arrays (any order; missing values are zeros).

    NaN values count as the worst possible (-inf for maximised, +inf for minimised ones).

    Examples
    --------
    >>> g = route_graph(3, [0, 1, 0], [1, 2, 2], length=[1, 1, 3], mu_max=[0.5, 0.4, 0.1])
    >>> best_route(g, "mu", 0, 2).nodes.tolist(), best_route(g, "length", 0, 2).value
    ([0, 1, 2], 2.0)
    """
    s = np.asarray(src, dtype=np.int64).ravel()
    d = np.asarray(dst, dtype=np.int64).ravel()
    n = int(n_nodes)
    if s.shape != d.shape:
        raise ConfigurationError(f"src and dst must have the same length, got {s.size}, {d.size}")
    if s.size and (min(s.min(), d.min()) < 0 or max(s.max(), d.max()) >= n):
        raise ConfigurationError(f"edge ends must be node numbers in [0, {n}), got out of range")
    if np.any(s == d):
        raise ConfigurationError("self loops are not allowed in a route graph")

    def col(v: ArrayLike | None) -> Array:
        a = np.zeros(s.size) if v is None else np.asarray(v, dtype=np.float64).ravel()
        if a.shape != s.shape:
            raise ConfigurationError(f"edge values must have one entry per edge ({s.size})")
        return a

    length_a = col(length)
    if np.any(length_a < 0):
        raise ConfigurationError("edge lengths must not be negative")
    key = s * n + d
    order: IntArray | None = None
    if s.size > 1 and not bool(np.all(key[1:] > key[:-1])):  # not sorted yet
        order = np.lexsort((d, s))
        key = key[order]
    if np.any(np.diff(key) == 0):
        raise ConfigurationError("parallel edges are not allowed in a route graph")
    values = {
        "length": length_a,
        "mu_max": col(mu_max),
        "velocity_margin_deg": col(velocity_margin_deg),
        "max_normal_force": col(max_normal_force),
        "max_abs_joint_torque": col(max_abs_joint_torque),
        "mean_inverse_mu": col(mean_inverse_mu),
    }
    if order is None:  # sorted already: copy once, so that the graph owns its arrays
        return _sorted_graph(n, s.copy(), d.copy(), {k: v.copy() for k, v in values.items()})
    return _sorted_graph(n, s[order], d[order], {k: v[order] for k, v in values.items()})


#: Value of a NaN edge attribute in a route graph: the worst possible.
_NAN_EDGE_VALUE: Final[Mapping[str, float]] = {
    "length": np.inf,
    "mu_max": -np.inf,
    "velocity_margin_deg": -np.inf,
    "max_normal_force": np.inf,
    "max_abs_joint_torque": np.inf,
    "mean_inverse_mu": np.inf,
}


def _sorted_graph(n: int, src: IntArray, dst: IntArray, values: Mapping[str, Array]) -> RouteGraph:
    """A :class:`RouteGraph` of edges already sorted by (src, dst) and checked, taking
    ownership of the (fresh, contiguous) arrays: NaN values become the worst ones."""

    def frozen(a: NDArray[Any]) -> NDArray[Any]:
        out = np.ascontiguousarray(a)
        out.setflags(write=False)
        return out

    cols = {}
    for name, bad in _NAN_EDGE_VALUE.items():
        a = values[name]
        nan = np.isnan(a)
        if nan.any():
            a = np.where(nan, bad, a)
        cols[name] = frozen(a)
    return RouteGraph(n_nodes=n, src=frozen(src), dst=frozen(dst), **cols)


@dataclass(frozen=True)
class Route:
    """An optimal route: node sequence, edge sequence and objective value.

    ``value`` is the objective over the route's edges: the sum for ``length`` and
    ``mean-mu``, the smallest edge value for ``mu``/``margin``, the largest for
    ``force``/``torque`` (the empty route of one node: 0, +inf and -inf respectively).
    """

    nodes: IntArray
    edges: IntArray
    value: float


class _Adjacency:
    """CSR matrices of subsets of a route graph's edges for scipy.sparse.csgraph.

    The edges are sorted by (src, dst), so a subset's rows stay contiguous: its row
    pointers are where each row's first edge falls among the subset's edges (no counting
    or sorting), and its column indices are taken from one int32 copy of ``dst`` (the
    index type csgraph works with). Reachability needs no subset at all (:meth:`reaches`).
    """

    def __init__(self, graph: RouteGraph) -> None:
        self.graph = graph
        n = graph.n_nodes
        self.row_start = np.searchsorted(graph.src, np.arange(n + 1))
        small = max(n, graph.n_edges) < np.iinfo(np.int32).max
        self.index_type = np.int32 if small else np.int64
        self.dst = graph.dst.astype(self.index_type)
        self._reach_parts: tuple[Array, NDArray[Any]] | None = None

    def csr(self, mask: NDArray[np.bool_], weights: Array) -> Any:
        """The masked edges with their ``weights``."""
        from scipy.sparse import csr_array

        idx = np.flatnonzero(mask)
        indptr = np.searchsorted(idx, self.row_start).astype(self.index_type)
        n = self.graph.n_nodes
        return csr_array((weights.take(idx), self.dst.take(idx), indptr), shape=(n, n))

    def reaches(self, mask: NDArray[np.bool_], start: int, goal: int) -> bool:
        """Whether ``goal`` is reachable from ``start`` on the masked edges.

        One breadth-first search on every edge, the masked-out ones redirected to an extra
        node without edges of its own: the same reachability between the graph's nodes,
        without building the subset's CSR.
        """
        from scipy.sparse import csr_array
        from scipy.sparse.csgraph import breadth_first_order

        if self._reach_parts is None:
            ptr = np.append(self.row_start, self.row_start[-1]).astype(self.index_type)
            self._reach_parts = (np.ones(self.graph.n_edges), ptr)
        ones, indptr = self._reach_parts
        n = self.graph.n_nodes
        indices = np.where(mask, self.dst, self.index_type(n))
        matrix = csr_array((ones, indices, indptr), shape=(n + 1, n + 1))
        order = breadth_first_order(matrix, start, directed=True, return_predecessors=False)
        return bool(np.any(order == goal))


def _reachable(adj: _Adjacency, mask: NDArray[np.bool_], start: int, goal: int) -> bool:
    return start == goal or adj.reaches(mask, start, goal)


def _bottleneck_key(graph: RouteGraph, attribute: str, sign: int) -> Array:
    return sign * np.asarray(getattr(graph, attribute), dtype=np.float64)


def _best_bottleneck(
    adj: _Adjacency, key: Array, mask: NDArray[np.bool_], start: int, goal: int
) -> float:
    """Largest t such that goal is reachable from start on the masked edges with key >= t.

    Exact: bisection over the sorted distinct key values of the masked edges, each step
    a breadth-first reachability test. The caller guarantees reachability at -inf.
    """
    graph = adj.graph
    values = key[mask]
    # No path can beat the best edge leaving the start or entering the goal.
    out_best = values[graph.src[mask] == start].max(initial=-np.inf)
    in_best = values[graph.dst[mask] == goal].max(initial=-np.inf)
    cand = np.unique(values[values <= min(out_best, in_best)])
    lo, hi = 0, cand.size - 1  # invariant: reachable at cand[lo]
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if _reachable(adj, mask & (key >= cand[mid]), start, goal):
            lo = mid
        else:
            hi = mid - 1
    return float(cand[lo])


def _shortest(
    adj: _Adjacency, mask: NDArray[np.bool_], weights: Array, start: int, goal: int
) -> IntArray:
    from scipy.sparse.csgraph import dijkstra

    dist, pred = dijkstra(
        adj.csr(mask, weights), directed=True, indices=start, return_predecessors=True
    )
    if not np.isfinite(dist[goal]):
        raise NoPathError(f"node {goal} is not reachable from node {start}")
    nodes = [goal]
    while nodes[-1] != start:  # walk the path back (a loop over the path, not the grid)
        nodes.append(int(pred[nodes[-1]]))
    return np.asarray(nodes[::-1], dtype=np.int64)


def route_value(graph: RouteGraph, objective: str, edges: IntArray) -> float:
    """The objective's value over a sequence of edges (see :class:`Route`)."""
    if objective == "length":
        return float(graph.length[edges].sum())
    if objective == "mean-mu":
        return float((graph.length[edges] * graph.mean_inverse_mu[edges]).sum())
    attribute, sign = BOTTLENECK_OBJECTIVES[objective]
    vals = np.asarray(getattr(graph, attribute))[edges]
    if sign > 0:
        return float(vals.min(initial=np.inf))
    return float(vals.max(initial=-np.inf))


def check_objective(objective: str) -> str:
    """Return ``objective`` if it is one of :data:`OBJECTIVES`, else raise ConfigurationError."""
    if objective not in OBJECTIVES:
        raise ConfigurationError(
            f"objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}"
        )
    return objective


def check_direction(direction: str) -> DirectionMode:
    """Return ``direction`` if it is one of :data:`DIRECTION_MODES`, else raise."""
    if direction == "move":
        return "move"
    if direction == "nominal":
        return "nominal"
    raise ConfigurationError(
        f"direction must be one of {', '.join(DIRECTION_MODES)}, got {direction!r}"
    )


def best_route(
    graph: RouteGraph,
    objective: str,
    start: int,
    goal: int,
    *,
    allowed: NDArray[np.bool_] | None = None,
) -> Route:
    """The exact optimum of ``objective`` from node ``start`` to node ``goal``.

    Sum objectives (``length``, ``mean-mu``) by Dijkstra; bottleneck objectives by the
    exact bottleneck value, then the shortest route among edges at least as good
    (lexicographic optimum: best bottleneck, then shortest).

    Parameters
    ----------
    graph : RouteGraph
    objective : one of :data:`OBJECTIVES`
    start, goal : int
        Node numbers.
    allowed : bool array (E,), optional
        Edges that may be used (default: all).

    Raises
    ------
    NoPathError
        If goal cannot be reached on the allowed edges (for ``mean-mu``: without an
        edge touching mu_max = 0, where 1/mu_max is infinite).
    """
    return _best_route(_Adjacency(graph), objective, start, goal, allowed=allowed)


def _best_route(
    adj: _Adjacency,
    objective: str,
    start: int,
    goal: int,
    *,
    allowed: NDArray[np.bool_] | None = None,
) -> Route:
    """:func:`best_route` on the graph of ``adj``."""
    graph = adj.graph
    check_objective(objective)
    n = graph.n_nodes
    for name, v in (("start", start), ("goal", goal)):
        if not 0 <= int(v) < n:
            raise ConfigurationError(f"{name} node must be in [0, {n}), got {v}")
    s, g = int(start), int(goal)
    mask = np.ones(graph.n_edges, dtype=bool) if allowed is None else np.asarray(allowed, bool)
    if mask.shape != (graph.n_edges,):
        raise ConfigurationError(f"allowed must have one entry per edge ({graph.n_edges})")
    if s == g:
        nodes = np.array([s], dtype=np.int64)
        edges = np.zeros(0, dtype=np.int64)
        return Route(nodes, edges, route_value(graph, objective, edges))
    if objective == "mean-mu":
        weights = graph.length * graph.mean_inverse_mu
        mask = mask & np.isfinite(weights)
        if not _reachable(adj, mask, s, g):
            raise NoPathError(
                f"node {g} is not reachable from node {s} without passing through a "
                "configuration with mu_max = 0 (where 1/mu_max is infinite)"
            )
    else:
        if not _reachable(adj, mask, s, g):
            raise NoPathError(f"node {g} is not reachable from node {s}")
        weights = graph.length
        if objective in BOTTLENECK_OBJECTIVES:
            attribute, sign = BOTTLENECK_OBJECTIVES[objective]
            key = _bottleneck_key(graph, attribute, sign)
            best = _best_bottleneck(adj, key, mask, s, g)
            mask = mask & (key >= best)
    nodes = _shortest(adj, mask, weights, s, g)
    edges = graph.edge_ids(nodes)
    return Route(nodes, edges, route_value(graph, objective, edges))


# ----------------------------------------------------------------------------
# the result
# ----------------------------------------------------------------------------

#: The field of a :class:`Path` that each objective optimises.
OBJECTIVE_FIELDS: Final[Mapping[str, str]] = {
    "length": "length_deg",
    "mu": "min_mu_max",
    "mean-mu": "integral_inverse_mu",
    "margin": "min_velocity_margin_deg",
    "force": "max_normal_force",
    "torque": "max_abs_joint_torque",
}

#: The summary fields of a :class:`Path`, in the order of ``plan.json``.
SUMMARY_KEYS: Final = (
    "length_deg",
    "min_mu_max",
    "mean_mu_max",
    "integral_inverse_mu",
    "min_velocity_margin_deg",
    "max_normal_force",
    "max_abs_joint_torque",
    "objective_value",
)


def _frozen(a: ArrayLike, dtype: Any = np.float64) -> NDArray[Any]:
    arr = np.array(a, dtype=dtype)
    arr.setflags(write=False)
    return arr


def _json_float(x: float) -> float | None:
    """JSON has no infinity: unbounded (inf) and undefined (nan) values become null."""
    return float(x) if math.isfinite(x) else None


@dataclass(frozen=True)
class Path:
    """A planned joint trajectory on one sheet and its mechanics.

    Per-waypoint arrays have ``k = n_waypoints`` rows, from the start cell to the goal
    cell: the centres of the grid cells of the optimal grid path, or, when ``smoothed``,
    points of its straightened version at most one grid step apart. Each quantity is for
    the direction of motion (see the module docstring for waypoints where it changes).
    Angles in degrees.

    Attributes
    ----------
    scene_name, sheet, objective : str
    mu : float
        Friction coefficient of ``normal_forces``, ``tangential_forces``, ``joint_torques``.
    direction_mode : {"move", "nominal"}
    constraints : dict
        The constraints that were imposed (``min_mu``, ``min_margin``, ``max_force``,
        ``max_torque``).
    start_deg, goal_deg : (2,) the requested start and goal
    start_cell, goal_cell : (int, int) grid indices of the first and last waypoint
    cells : int (k, 2) grid indices of every waypoint (of its nearest cell when smoothed)
    theta_deg : (k, 2)
    pose : (k, 3) x, y, phi (degrees)
    normal_forces, tangential_forces : (k, n_contacts)
    mu_max : (k,) inf where unbounded
    velocity_margin_deg : (k,)
    joint_torques : (k, n_joints)
    length_deg : float
        Path length in joint space.
    min_mu_max, mean_mu_max : float
        Smallest mu_max and its length-weighted mean along the path (trapezoid rule per
        move, with each move's direction; a one-waypoint path: the waypoint's value).
    integral_inverse_mu : float
        Path integral of 1/mu_max (degrees), the ``mean-mu`` objective.
    min_velocity_margin_deg, max_normal_force, max_abs_joint_torque : float
    objective_value : float
        The objective's value (the field above that the objective optimises).
    verified_samples : int
        Configurations checked valid on ``sheet`` by the dense verification.
    replans : int
        Verification rounds that removed an edge or a cell and planned again.
    smoothed : bool
        Whether the grid path was shortened by straight pieces and, for a bottleneck
        objective, refined off the grid (``smooth=True``).
    """

    scene_name: str
    sheet: str
    objective: str
    mu: float
    direction_mode: str
    constraints: dict[str, float]
    start_deg: Array
    goal_deg: Array
    start_cell: tuple[int, int]
    goal_cell: tuple[int, int]
    cells: IntArray
    theta_deg: Array
    pose: Array
    normal_forces: Array
    tangential_forces: Array
    mu_max: Array
    velocity_margin_deg: Array
    joint_torques: Array
    length_deg: float
    min_mu_max: float
    mean_mu_max: float
    integral_inverse_mu: float
    min_velocity_margin_deg: float
    max_normal_force: float
    max_abs_joint_torque: float
    objective_value: float
    verified_samples: int
    replans: int = 0
    smoothed: bool = False

    @property
    def n_waypoints(self) -> int:
        """Number of waypoints k."""
        return int(self.theta_deg.shape[0])

    def summary(self) -> dict[str, float | None]:
        """The summary measures (JSON-ready: inf and nan become None)."""
        return {k: _json_float(getattr(self, k)) for k in SUMMARY_KEYS}

    def to_dict(self) -> dict[str, Any]:
        """The JSON document of the plan (``plan.json``); inf and nan become None."""
        waypoints = []
        for k in range(self.n_waypoints):
            waypoints.append(
                {
                    "theta_deg": self.theta_deg[k].tolist(),
                    "pose": self.pose[k].tolist(),
                    "normal_forces": self.normal_forces[k].tolist(),
                    "tangential_forces": self.tangential_forces[k].tolist(),
                    "mu_max": _json_float(float(self.mu_max[k])),
                    "velocity_margin_deg": _json_float(float(self.velocity_margin_deg[k])),
                    "joint_torques": self.joint_torques[k].tolist(),
                }
            )
        return {
            "scene": self.scene_name,
            "sheet": self.sheet,
            "objective": self.objective,
            "mu": self.mu,
            "direction_mode": self.direction_mode,
            "constraints": dict(self.constraints),
            "start_deg": self.start_deg.tolist(),
            "goal_deg": self.goal_deg.tolist(),
            "start_cell": list(self.start_cell),
            "goal_cell": list(self.goal_cell),
            "n_waypoints": self.n_waypoints,
            **self.summary(),
            "verified_samples": self.verified_samples,
            "replans": self.replans,
            "smoothed": self.smoothed,
            "waypoints": waypoints,
        }


# ----------------------------------------------------------------------------
# start / goal diagnosis
# ----------------------------------------------------------------------------


def _contact_name(scene: Scene, i: int) -> str:
    c = scene.contacts[i]
    return f"contact {i + 1} (vertex {c.vertex + 1} on {c.link})"


def why_invalid(scene: Scene, theta_deg: ArrayLike, *, sheet: str, tol: Tolerances) -> str:
    """Why joint angles (degrees) are not a valid grasp on ``sheet``: label and reason.

    Examples
    --------
    >>> from dexplan.scene import default_scene
    >>> print(why_invalid(default_scene(), (105, 75), sheet="-", tol=DEFAULT_TOLERANCES))
    ... # doctest: +NORMALIZE_WHITESPACE
    unstable: c_n of contact 1 (vertex 1 on finger1) = -7.752 < 0,
              c_n of contact 3 (vertex 3 on finger2) = -7.752 < 0
    >>> why_invalid(default_scene(), (105, 75), sheet="+", tol=DEFAULT_TOLERANCES)
    'valid'
    """
    th = np.radians(np.asarray(theta_deg, dtype=np.float64))
    r = analyse(scene, th, sheet=sheet, tol=tol)
    label = int(r.label)
    name = LABEL_NAMES[label]
    if label == VALID:
        return name
    if label == UNSTABLE:
        cn = r.frictionless_normal_forces
        bad = [
            f"c_n of {_contact_name(scene, i)} = {cn[i]:.4g} < 0"
            for i in range(scene.n_contacts)
            if cn[i] < 0
        ]
        return f"{name}: " + ", ".join(bad)
    if label == SINGULAR:
        return f"{name}: W_n is singular (det W_n = {float(r.det_wn):.3g}, the fold of the sheets)"
    g = sheet_geometry(scene, th, sheet=sheet)
    if not bool(g.solvable):
        return f"{name}: no pose on sheet '{sheet}'"
    slack = tol.geometry * scene.length_scale
    nv = scene.object.n_vertices
    reasons = []
    for i, c in enumerate(scene.contacts):
        cname = _contact_name(scene, i)
        if g.f_next[i] < -slack:
            reasons.append(
                f"F_B2 of {cname} = {g.f_next[i]:.4g} < 0 (vertex {(c.vertex + 1) % nv + 1} "
                f"would penetrate {c.link})"
            )
        if g.f_prev[i] < -slack:
            reasons.append(
                f"F_B3 of {cname} = {g.f_prev[i]:.4g} < 0 (vertex {(c.vertex - 1) % nv + 1} "
                f"would penetrate {c.link})"
            )
        if g.extent[i] < -slack:
            reasons.append(f"{cname} lies off its link, {-g.extent[i]:.4g} before its start")
        elif g.extent[i] > g.length[i] + slack:
            reasons.append(
                f"{cname} lies off its link, {g.extent[i] - g.length[i]:.4g} beyond its end"
            )
    return f"{name}: " + ("; ".join(reasons) if reasons else "geometrically infeasible")


# ----------------------------------------------------------------------------
# direction-specific mechanics at the valid cells
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class _NodeValues:
    """Per point and direction (n, m): mu_max, margin (deg), max normal force, max |tau|."""

    mu_max: Array
    margin: Array
    force: Array
    torque: Array


@dataclass(frozen=True)
class _Mechanics:
    """What the planner uses of :class:`~dexplan.mechanics.GraspAnalysis` (same shapes)."""

    label: NDArray[np.int8]
    pose: Array
    normal_forces: Array
    tangential_forces: Array
    mu_max: Array
    velocity_margin_deg: Array
    joint_torques: Array

    def attributes(self) -> dict[str, Array]:
        """The per-point values that objectives and constraints bound, by attribute name
        (:data:`BOTTLENECK_OBJECTIVES`, :data:`CONSTRAINTS`)."""
        return {
            "mu_max": self.mu_max,
            "velocity_margin_deg": self.velocity_margin_deg,
            "max_normal_force": self.normal_forces.max(-1),
            "max_abs_joint_torque": np.abs(self.joint_torques).max(-1),
        }

    @classmethod
    def of(cls, r: Any) -> _Mechanics:
        """The fields of a :class:`~dexplan.mechanics.GraspAnalysis` (or alike)."""
        return cls(**{f.name: getattr(r, f.name) for f in fields(cls)})


class _Engine:
    """The closed-form engine of a plan: the NumPy reference (:mod:`dexplan.mechanics`) or,
    with ``kernel`` (:mod:`dexplan._kernel`), the compiled kernel - the same formulas with
    results equal to rounding (:func:`dexplan.maps.compute_maps` chooses the same way).

    Every method takes joint angles in radians of shape (..., 2).
    """

    def __init__(self, scene: Scene, kernel: Any, *, mu: float, tol: Tolerances) -> None:
        self.scene = scene
        self.kernel = kernel
        self.mu = mu
        self.tol = tol
        self.packed = (
            None
            if kernel is None
            else kernel.pack_scene(scene, mu=mu, w=unit_joint_velocity(scene, None), tol=tol)
        )

    def labels(self, theta: Array, sheet: str) -> NDArray[np.int8]:
        """Labels 1-4 (:func:`~dexplan.mechanics.grasp_labels`), shape (...)."""
        if self.kernel is None:
            return np.asarray(grasp_labels(self.scene, theta, sheet=sheet, tol=self.tol))
        return np.asarray(
            self.kernel.label_points(self.packed, theta, sheet=SHEETS.index(check_sheet(sheet)))
        )

    def analyse(self, theta: Array, w: Array | None, sheet: str) -> _Mechanics:
        """:func:`~dexplan.mechanics.analyse` at ``mu`` for the joint-velocity direction(s)
        ``w`` ((2,) or (..., 2), any length; None: the scene's nominal one)."""
        if self.kernel is None:
            r = analyse(self.scene, theta, sheet=sheet, mu=self.mu, joint_velocity=w, tol=self.tol)
            return _Mechanics.of(r)
        t = np.asarray(theta, dtype=np.float64)
        u = unit_joint_velocity(self.scene, w)
        shape = np.broadcast_shapes(t.shape, u.shape)
        d = self.kernel.analyse_points(
            self.packed,
            np.broadcast_to(t, shape).reshape(-1, 2),
            np.broadcast_to(u, shape).reshape(-1, 2),
            sheet=SHEETS.index(check_sheet(sheet)),
        )
        batch = shape[:-1]
        return _Mechanics(
            **{
                f.name: np.asarray(d[f.name].reshape(batch + d[f.name].shape[1:]))
                for f in fields(_Mechanics)
            }
        )

    def analyse_twice(self, theta: Array, w_in: Array, w_out: Array, sheet: str) -> _Mechanics:
        """:meth:`analyse` at ``stack([theta, theta])`` for ``stack([w_in, w_out])`` (all
        (k, 2)), the pose computed once: the same numbers, as every step is elementwise."""
        w = np.stack([w_in, w_out])
        if self.kernel is not None:
            return self.analyse(np.stack([theta, theta]), w, sheet)
        g = sheet_geometry(self.scene, theta, sheet=sheet)
        # every array of the geometry has the batch shape in front, except the links'
        # lengths (one per contact)
        both: dict[str, Any] = {
            f.name: np.broadcast_to(v, (2, *np.shape(v)))
            for f in fields(g)
            if isinstance(v := getattr(g, f.name), np.ndarray) and f.name != "length"
        }
        g2 = replace(g, **both)
        u = unit_joint_velocity(self.scene, w)
        r = analyse_geometry(self.scene, g2, mu=self.mu, w=u, tol=self.tol)
        return _Mechanics.of(r)

    def node_values(
        self, theta: Array, directions: Array, *, sheet: str, workers: int | None
    ) -> _NodeValues:
        """Mechanics at joint angles ``theta`` (n, 2) for each unit direction (m, 2), (n, m).

        mu_max and the forces and torques at ``mu`` depend on the direction only through
        the sign pattern of the sliding velocities xi = K w (MECHANICS sections 7, 8), so
        the engine is run once per distinct pattern at each point (at most 6 of any
        number of directions: 3 lines through the origin cut the plane of directions into
        6 cones) with a representative direction; the velocity margin, which depends on
        the direction itself, is computed from K for every direction with the engine's
        formula (section 9). A point where some direction makes a contact roll is
        evaluated for that direction directly. Both engines follow exactly these rules.
        """
        n, m = theta.shape[0], directions.shape[0]
        nworkers = worker_count(workers)
        chunk = max(min(DEFAULT_CHUNK, -(-n // nworkers)), 1)
        starts = list(range(0, n, chunk))
        if self.kernel is None:
            work, out = self._node_values_numpy(theta, directions, sheet=sheet, chunk=chunk)
        else:
            kernel = self.kernel
            unit = unit_joint_velocity(self.scene, directions)
            arrays = tuple(np.empty((n, m)) for _ in range(4))
            sh = SHEETS.index(check_sheet(sheet))
            out = dict(zip(("mu_max", "margin", "force", "torque"), arrays, strict=True))

            def work(a: int) -> None:
                kernel.direction_values(
                    self.packed, theta, directions, unit, sheet=sh, out=arrays, start=a,
                    stop=min(a + chunk, n),
                )  # fmt: skip

        if nworkers == 1 or len(starts) <= 1:
            for a in starts:
                work(a)
        else:
            with ThreadPoolExecutor(max_workers=nworkers) as pool:
                list(pool.map(work, starts))
        return _NodeValues(out["mu_max"], out["margin"], out["force"], out["torque"])

    def _node_values_numpy(
        self, theta: Array, directions: Array, *, sheet: str, chunk: int
    ) -> tuple[Any, dict[str, Array]]:
        """The work function of :meth:`node_values` on the NumPy path and its outputs."""
        scene, mu, tol = self.scene, self.mu, self.tol
        n, m = theta.shape[0], directions.shape[0]
        out = {k: np.empty((n, m)) for k in ("mu_max", "margin", "force", "torque")}
        bits = 1 << np.arange(scene.n_contacts)

        def work(a: int) -> None:
            b = min(a + chunk, n)
            th = theta[a:b]
            k_mat = sliding_velocity_matrix(scene, th, sheet=sheet)  # (c, 3, 2)
            k_norm = np.sqrt((k_mat * k_mat).sum(-1))  # (c, 3)
            xi = np.einsum("cij,dj->dci", k_mat, directions)  # (m, c, 3)
            with np.errstate(invalid="ignore"):
                rolling = np.abs(xi) <= tol.rolling * k_norm
                ratio = np.where(k_norm > 0, np.abs(xi) / np.where(k_norm > 0, k_norm, 1.0), 0.0)
                margin = np.degrees(np.arcsin(np.clip(ratio, 0.0, 1.0))).min(-1)
            margin = np.where(rolling.any(-1), 0.0, margin)
            out["margin"][a:b].T[...] = np.where(np.isfinite(k_norm).all(-1), margin, np.nan)
            # pattern code per (direction, point); -1 where a contact rolls (or no pose)
            code = np.where(rolling.any(-1) | ~np.isfinite(xi).all(-1), -1, (xi > 0) @ bits)
            # the direction whose values each (direction, point) takes: the first one with
            # its pattern at that point (itself where a contact rolls)
            source = np.broadcast_to(np.arange(m)[:, None], code.shape).copy()
            for c in range(1 << scene.n_contacts):  # a loop over the 8 sign patterns
                has = code == c
                source[has] = np.broadcast_to(has.argmax(axis=0), code.shape)[has]
            # every (direction, point) that is its own source: one engine run per pattern
            d_eval, p_eval = np.nonzero(source == np.arange(m)[:, None])
            slot = np.full(code.shape, -1, dtype=np.int64)
            slot[d_eval, p_eval] = np.arange(d_eval.size)
            vals = np.empty((3, d_eval.size))
            for e in range(0, d_eval.size, DEFAULT_CHUNK):  # bounded memory
                sel = slice(e, e + DEFAULT_CHUNK)
                r = analyse(
                    scene, th[p_eval[sel]], sheet=sheet, mu=mu,
                    joint_velocity=directions[d_eval[sel]], tol=tol,
                )  # fmt: skip
                vals[0, sel] = r.mu_max
                vals[1, sel] = r.normal_forces.max(-1)
                vals[2, sel] = np.abs(r.joint_torques).max(-1)
            take = slot[source, np.arange(b - a)]  # (m, b - a)
            for key, v in zip(("mu_max", "force", "torque"), vals, strict=True):
                out[key][a:b].T[...] = v[take]

        return work, out


@dataclass(frozen=True)
class PathMeasures:
    """The mechanics along a polyline of joint angles (degrees) on one sheet.

    Per-waypoint arrays have k rows; see :class:`Path` for the meaning of every field
    and for how a waypoint where the direction changes is treated.
    """

    theta_deg: Array
    pose: Array
    normal_forces: Array
    tangential_forces: Array
    mu_max: Array
    velocity_margin_deg: Array
    joint_torques: Array
    length_deg: float
    min_mu_max: float
    mean_mu_max: float
    integral_inverse_mu: float
    min_velocity_margin_deg: float
    max_normal_force: float
    max_abs_joint_torque: float


def path_measures(
    scene: Scene,
    theta_deg: ArrayLike,
    *,
    sheet: str,
    mu: float = 0.0,
    direction: DirectionMode = "move",
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> PathMeasures:
    """Evaluate the mechanics along any polyline of joint angles, the way the planner does.

    With ``direction="move"`` each segment's quantities are those for its own joint
    velocity (a zero-length segment and a one-point path use the scene's nominal one);
    a waypoint gets the worse of its arriving and leaving segment's values. With
    ``direction="nominal"`` everything is for the scene's nominal joint velocity (the
    paper's evaluation). The polyline is not checked for validity here.

    Parameters
    ----------
    scene : Scene
    theta_deg : array_like (k, 2)
        Waypoints in degrees.
    sheet : {"+", "-"}
    mu : float
    direction : {"move", "nominal"}
    tol : Tolerances

    Examples
    --------
    >>> from dexplan.scene import default_scene
    >>> scene = default_scene()
    >>> along = path_measures(scene, [(105, 75), (106, 76)], sheet="+")
    >>> nominal = path_measures(scene, [(105, 75), (106, 75)], sheet="+", direction="nominal")
    >>> round(float(along.mu_max[0]), 4), round(float(nominal.mu_max[0]), 4)
    (0.4948, 0.4948)
    >>> path_measures(scene, [(105, 75), (106, 75)], sheet="+").mu_max.round(4).tolist()
    [0.1727, 0.2117]
    """
    th_deg = np.asarray(theta_deg, dtype=np.float64)
    if th_deg.ndim != 2 or th_deg.shape[1] != scene.n_joints or th_deg.shape[0] < 1:
        raise ConfigurationError(
            f"theta_deg must have shape (k, {scene.n_joints}) with k >= 1, got {th_deg.shape}"
        )
    engine = _Engine(scene, None, mu=check_mu(mu), tol=tol)
    return _measures(engine, th_deg, sheet=sheet, direction=check_direction(direction))


def _measures(engine: _Engine, th_deg: Array, *, sheet: str, direction: str) -> PathMeasures:
    """:func:`path_measures` with the given engine (``th_deg`` checked, (k, 2))."""
    scene = engine.scene
    k = th_deg.shape[0]
    theta = np.radians(th_deg)
    nominal = unit_joint_velocity(scene, None)
    if direction == "move" and k > 1:
        steps = np.diff(theta, axis=0)
        norm = np.hypot(steps[:, 0], steps[:, 1])[:, None]
        w = np.where(norm > 0, steps / np.where(norm > 0, norm, 1.0), nominal)
        w_in = np.concatenate([w[:1], w], axis=0)
        w_out = np.concatenate([w, w[-1:]], axis=0)
    else:
        w_in = w_out = np.broadcast_to(nominal, (k, 2))
    both = engine.analyse_twice(theta, np.asarray(w_in), np.asarray(w_out), sheet)
    idx = np.arange(k)
    mu_max = np.minimum(both.mu_max[0], both.mu_max[1])
    margin = np.minimum(both.velocity_margin_deg[0], both.velocity_margin_deg[1])
    fsel = (both.normal_forces[1].max(-1) > both.normal_forces[0].max(-1)).astype(np.int64)
    tabs = np.abs(both.joint_torques).max(-1)
    tsel = (tabs[1] > tabs[0]).astype(np.int64)
    normal = both.normal_forces[fsel, idx]
    tangential = both.tangential_forces[fsel, idx]
    torques = both.joint_torques[tsel, idx]
    pose = both.pose[0].copy()
    pose[:, 2] = np.degrees(pose[:, 2])

    seg_len = np.hypot(*np.diff(th_deg, axis=0).T) if k > 1 else np.zeros(0)
    length = float(seg_len.sum())
    if k > 1 and length > 0:
        mu_a, mu_b = both.mu_max[1, :-1], both.mu_max[0, 1:]  # leaving k, arriving k + 1
        with np.errstate(divide="ignore", invalid="ignore"):
            mean_mu = float((seg_len * 0.5 * (mu_a + mu_b)).sum() / length)
            integral = float((seg_len * 0.5 * (1.0 / mu_a + 1.0 / mu_b)).sum())
    else:
        mean_mu, integral = float(mu_max.min()), 0.0
    return PathMeasures(
        theta_deg=_frozen(th_deg),
        pose=_frozen(pose),
        normal_forces=_frozen(normal),
        tangential_forces=_frozen(tangential),
        mu_max=_frozen(mu_max),
        velocity_margin_deg=_frozen(margin),
        joint_torques=_frozen(torques),
        length_deg=length,
        min_mu_max=float(mu_max.min()),
        mean_mu_max=mean_mu,
        integral_inverse_mu=integral,
        min_velocity_margin_deg=float(margin.min()),
        max_normal_force=float(normal.max()),
        max_abs_joint_torque=float(np.abs(torques).max()),
    )


def _piece_points(a: Array, d: Array, per: IntArray) -> tuple[IntArray, IntArray, Array, Array]:
    """Points a[p] + (q / per[p]) d[p], q = 0 .. per[p], of m straight pieces, in order:
    the piece of each point, the index of each piece's first point, each point's q / per
    and the points."""
    m = a.shape[0]
    piece = np.repeat(np.arange(m), per + 1)
    first = np.concatenate([[0], np.cumsum(per + 1)[:-1]])
    t = (np.arange(piece.size) - first[piece]) / per[piece]
    return piece, first, t, a[piece] + t[:, None] * d[piece]


# ----------------------------------------------------------------------------
# the planning problem (shared by several objectives)
# ----------------------------------------------------------------------------


def _as_point(value: ArrayLike, name: str) -> Array:
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise ConfigurationError(
            f"{name} must be two finite joint angles in degrees, got {value!r}"
        )
    return a


def _check_limit(value: float | None, name: str) -> float | None:
    if value is None:
        return None
    v = float(value)
    if math.isnan(v):
        raise ConfigurationError(f"constraint {name} must be a number, got {value!r}")
    return v


def _fmt_deg(theta: ArrayLike) -> str:
    t = np.asarray(theta, dtype=np.float64)
    return f"({t[0]:.6g}, {t[1]:.6g})"


#: Border of the padded grid of :class:`_SheetCache` (the longest move: a knight's 2).
_PAD: Final = 2


class _SheetCache:
    """What the planner derives from one sheet's labels alone, shared by every plan on the
    same maps: the valid mask, the valid cells (row-major), their node numbers, the
    8-connected components of the valid region and the valid mask dilated by one cell."""

    def __init__(self, label: NDArray[np.int8]) -> None:
        self.label = np.array(label, copy=True)  # to notice a label array changed in place
        self.label.setflags(write=False)
        self.valid: NDArray[np.bool_] = np.asarray(self.label == VALID)
        self.cells: IntArray = np.argwhere(self.valid).astype(np.int64)
        self._padded: tuple[NDArray[np.int32], NDArray[np.bool_]] | None = None
        self._components: tuple[IntArray, int] | None = None
        self._near_valid: NDArray[np.bool_] | None = None

    @property
    def padded(self) -> tuple[NDArray[np.int32], NDArray[np.bool_]]:
        """The grid with a border of :data:`_PAD` cells, flattened: the node number of
        each valid cell (-1 elsewhere) and the valid mask. A move of at most _PAD cells
        from a cell is then one offset, ``di * (n2 + 2 _PAD) + dj``, without bounds tests."""
        if self._padded is None:
            p = _PAD
            # int32: half the memory (a grid has fewer than 2^31 cells)
            ids = np.full(tuple(k + 2 * p for k in self.valid.shape), -1, dtype=np.int32)
            ids[self.cells[:, 0] + p, self.cells[:, 1] + p] = np.arange(self.cells.shape[0])
            self._padded = (ids.ravel(), ids.ravel() >= 0)
        return self._padded

    @property
    def components(self) -> tuple[IntArray, int]:
        """Component number (1, 2, ...) of each valid cell in :attr:`cells` order and the
        number of components: 8-connected, as region_summary counts them and as the
        planner's 8 neighbour moves connect cells."""
        if self._components is None:
            from scipy import ndimage

            comp, n = ndimage.label(self.valid, structure=np.ones((3, 3), dtype=bool))
            self._components = (comp[self.cells[:, 0], self.cells[:, 1]].astype(np.int64), n)
        return self._components

    @property
    def near_valid_padded(self) -> NDArray[np.bool_]:
        """Valid cells and their 8 neighbours, on the grid with a border of one cell (which
        is not), flattened."""
        if self._near_valid is None:
            from scipy import ndimage

            near = ndimage.binary_dilation(self.valid, structure=np.ones((3, 3), dtype=bool))
            self._near_valid = np.pad(near, 1).ravel()
        return self._near_valid


#: :class:`_SheetCache` per label array (keyed by id, dropped with the array).
_SHEET_CACHES: dict[int, tuple[weakref.ref[NDArray[np.int8]], _SheetCache]] = {}
_SHEET_CACHES_LOCK = threading.Lock()


def _sheet_cache(label: NDArray[np.int8]) -> _SheetCache:
    """The :class:`_SheetCache` of a sheet's label array (built on first use; rebuilt if the
    array was changed in place since)."""
    key = id(label)
    with _SHEET_CACHES_LOCK:
        hit = _SHEET_CACHES.get(key)
    if hit is not None and hit[0]() is label and np.array_equal(hit[1].label, label):
        return hit[1]
    entry = _SheetCache(label)

    def drop(ref: weakref.ref[NDArray[np.int8]], key: int = key) -> None:
        with _SHEET_CACHES_LOCK:
            if _SHEET_CACHES.get(key, (None,))[0] is ref:
                del _SHEET_CACHES[key]

    with _SHEET_CACHES_LOCK:
        _SHEET_CACHES[key] = (weakref.ref(label, drop), entry)
    return entry


class _Problem:
    """Everything the objectives share: sheet, graph, direction-specific mechanics."""

    def __init__(
        self,
        scene: Scene,
        maps: MapSet | None,
        *,
        start_deg: ArrayLike,
        goal_deg: ArrayLike,
        sheet: str | None,
        grid: int | None,
        mu: float,
        constraints: Mapping[str, float | None],
        samples_per_step: int,
        direction: str,
        tol: Tolerances,
        max_replans: int,
        smooth: bool,
        connectivity: int,
        workers: int | None,
        backend: str,
    ) -> None:
        self.scene = scene
        self.tol = tol
        self.mu = check_mu(mu)
        self.direction = check_direction(direction)
        if int(samples_per_step) < 1:
            raise ConfigurationError(f"samples_per_step must be >= 1, got {samples_per_step!r}")
        self.samples = int(samples_per_step)
        if int(max_replans) < 0:
            raise ConfigurationError(f"max_replans must be >= 0, got {max_replans!r}")
        self.max_replans = int(max_replans)
        self.smooth = bool(smooth)
        if connectivity not in MOVES:
            raise ConfigurationError(
                f"connectivity must be one of {', '.join(map(str, MOVES))}, got {connectivity!r}"
            )
        self.connectivity = int(connectivity)
        self.constraints = {
            k: v
            for k, v in ((k, _check_limit(v, k)) for k, v in constraints.items())
            if v is not None
        }
        start = _as_point(start_deg, "start_deg")
        goal = _as_point(goal_deg, "goal_deg")

        if maps is None:
            maps = compute_maps(
                scene, grid=grid, mu=self.mu, tol=tol, workers=workers, backend=backend
            )
        else:
            if maps.scene_name != scene.name:
                raise ConfigurationError(
                    f"the maps are of scene {maps.scene_name!r}, not of scene {scene.name!r}"
                )
            if grid is not None and maps.shape != (int(grid), int(grid)):
                raise ConfigurationError(f"grid={grid} does not match the maps' grid {maps.shape}")
        self.maps = maps
        n1, n2 = maps.shape
        self.engine = _Engine(scene, _resolve_backend(backend, scene, n1 * n2), mu=self.mu, tol=tol)
        self.t1 = np.asarray(maps.theta1_deg, dtype=np.float64)
        self.t2 = np.asarray(maps.theta2_deg, dtype=np.float64)
        steps = []
        for name, ax in (("theta1", self.t1), ("theta2", self.t2)):
            dd = np.diff(ax)
            if ax.size < 2 or np.ptp(dd) > GRID_UNIFORMITY_TOL * abs(float(dd.mean())):
                raise ConfigurationError(f"the maps' {name} axis is not a uniform grid")
            steps.append(float(dd.mean()))
        self.step = np.array(steps)

        self.start = self._wrap_into_window(start, "start")
        self.goal = self._wrap_into_window(goal, "goal")
        self.sheet = self._choose_sheet(sheet)
        self.cache = _sheet_cache(self.maps.sheets[self.sheet].label)
        valid_cells = self.cache.cells
        self.start_cell = valid_cells[self._nearest_cell(self.start, valid_cells)]
        self.goal_cell = valid_cells[self._nearest_cell(self.goal, valid_cells)]
        self._graph_built = False  # built when an objective first needs it

    # -- start, goal, sheet -------------------------------------------------

    def _wrap_into_window(self, theta: Array, name: str) -> Array:
        lo = np.array([self.t1[0], self.t2[0]]) - 0.5 * self.step
        hi = np.array([self.t1[-1], self.t2[-1]]) + 0.5 * self.step
        shifted = lo + np.mod(theta - lo, 360.0)  # the joint space is a torus
        out = np.where((theta >= lo) & (theta <= hi), theta, shifted)
        if np.any(out < lo) or np.any(out > hi):
            raise PlanningError(
                f"{name} {_fmt_deg(theta)} lies outside the map window theta1 "
                f"[{self.t1[0]:g}, {self.t1[-1]:g}], theta2 [{self.t2[0]:g}, {self.t2[-1]:g}] deg"
            )
        return out

    def _valid_ends(self, sheets: Sequence[str]) -> dict[str, NDArray[np.bool_]]:
        """Per sheet: whether start and goal are valid grasps on it, shape (2,)."""
        ends = np.radians(np.stack([self.start, self.goal]))
        return {s: self.engine.labels(ends, s) == VALID for s in sheets}

    def _nearest_valid(self, theta: Array, sheets: Sequence[str]) -> str:
        best: tuple[float, str, Array] | None = None
        for s in sheets:
            i, j = np.nonzero(self.maps.sheets[s].valid)
            if i.size == 0:
                continue
            d2 = (self.t1[i] - theta[0]) ** 2 + (self.t2[j] - theta[1]) ** 2
            k = int(np.argmin(d2))
            if best is None or d2[k] < best[0]:
                best = (float(d2[k]), s, np.array([self.t1[i[k]], self.t2[j[k]]]))
        if best is None:
            return f"no valid configuration on sheet(s) {', '.join(sheets)} of the grid"
        return f"nearest valid configuration on the grid: {_fmt_deg(best[2])} on sheet '{best[1]}'"

    def _invalid(self, name: str, theta: Array, sheets: Sequence[str]) -> PlanningError:
        reasons = "; ".join(
            f"sheet '{s}': {why_invalid(self.scene, theta, sheet=s, tol=self.tol)}" for s in sheets
        )
        return PlanningError(
            f"{name} {_fmt_deg(theta)} is not a valid grasp ({reasons}); "
            f"{self._nearest_valid(theta, sheets)}"
        )

    def _choose_sheet(self, sheet: str | None) -> str:
        first = SHEETS[0] if sheet is None else check_sheet(sheet)
        valid = self._valid_ends([first])
        if valid[first].all():  # the usual case: the sheet looked at first is the answer
            return first
        valid.update(self._valid_ends([s for s in SHEETS if s != first]))
        s_ok = [s for s in SHEETS if valid[s][0]]
        g_ok = [s for s in SHEETS if valid[s][1]]
        if sheet is not None:
            sh = check_sheet(sheet)
            for name, th, ok in (("start", self.start, s_ok), ("goal", self.goal, g_ok)):
                if sh not in ok:
                    err = self._invalid(name, th, [sh])
                    if ok:
                        msg = f"{err} (it is valid on sheet '{ok[0]}')"
                        if name == "goal" and s_ok and ok[0] not in s_ok:
                            raise NoPathError(msg)
                        raise PlanningError(msg)
                    raise err
            return sh
        if not s_ok:
            raise self._invalid("start", self.start, SHEETS)
        common = [s for s in s_ok if s in g_ok]
        if common:
            return common[0]
        if g_ok:
            raise NoPathError(
                f"start {_fmt_deg(self.start)} is valid only on sheet '{s_ok[0]}' and goal "
                f"{_fmt_deg(self.goal)} only on sheet '{g_ok[0]}': the sheets meet only at the "
                "singular fold, so no path inside one sheet joins them"
            )
        raise self._invalid("goal", self.goal, s_ok)

    # -- graph ---------------------------------------------------------------

    def _nearest_cell(self, theta: Array, cells: IntArray) -> int:
        d2 = (self.t1[cells[:, 0]] - theta[0]) ** 2 + (self.t2[cells[:, 1]] - theta[1]) ** 2
        return int(np.argmin(d2))

    def _build_graph(self) -> None:
        cache = self.cache
        n1, n2 = cache.valid.shape
        cells = cache.cells
        s_node = self._nearest_cell(self.start, cells)
        g_node = self._nearest_cell(self.goal, cells)
        comp, ncomp = cache.components
        if comp[s_node] != comp[g_node]:
            size_s = int((comp == comp[s_node]).sum())
            size_g = int((comp == comp[g_node]).sum())
            raise NoPathError(
                f"start {_fmt_deg(self.start)} and goal {_fmt_deg(self.goal)} lie in different "
                f"connected components of the valid region on sheet '{self.sheet}' "
                f"({size_s} and {size_g} cells of {ncomp} components on the "
                f"{n1}x{n2} grid): no path"
            )
        # Keep only the start's component (a knight move may not jump to another one).
        keep = comp == comp[s_node]
        new_id = np.cumsum(keep) - 1
        self.cells = cells[keep]
        self.s_node, self.g_node = int(new_id[s_node]), int(new_id[g_node])
        n = self.cells.shape[0]
        src, dst, dirs = self._edges(keep, new_id)

        moves_i = MOVES[self.connectivity]
        moves = np.array(moves_i, dtype=np.float64) * self.step  # (m, 2) degrees
        move_len = np.hypot(moves[:, 0], moves[:, 1])
        if self.direction == "move":
            dir_vectors = moves / move_len[:, None]
            col = dirs
        else:
            dir_vectors = unit_joint_velocity(self.scene, None)[None, :]
            col = np.zeros_like(dirs)
        theta = np.radians(np.stack([self.t1[self.cells[:, 0]], self.t2[self.cells[:, 1]]], -1))
        v = self.engine.node_values(theta, dir_vectors, sheet=self.sheet, workers=None)
        m = dir_vectors.shape[0]
        at_src, at_dst = src * m + col, dst * m + col  # flat indices into the (n, m) values
        other = np.empty(src.size)  # the far end's values, one attribute after the other

        def edge_values(values: Array, worse: Any) -> Array:
            """Per edge, the worse of its two end values (``worse``: np.minimum/maximum)."""
            out = values.ravel().take(at_src)
            return np.asarray(worse(out, values.ravel().take(at_dst, out=other), out=out))

        mu_a, mu_b = v.mu_max.ravel().take(at_src), v.mu_max.ravel().take(at_dst)
        with np.errstate(divide="ignore"):
            mean_inv = np.divide(1.0, mu_a)
            mean_inv += np.divide(1.0, mu_b, out=other)
        mean_inv *= 0.5  # 0.5 * (1 / mu_a + 1 / mu_b)
        self.graph = _sorted_graph(
            n,
            src,
            dst,
            {
                "length": move_len[dirs],
                "mu_max": np.minimum(mu_a, mu_b, out=mu_a),
                "velocity_margin_deg": edge_values(v.margin, np.minimum),
                "max_normal_force": edge_values(v.force, np.maximum),
                "max_abs_joint_torque": edge_values(v.torque, np.maximum),
                "mean_inverse_mu": mean_inv,
            },
        )
        self.adj = _Adjacency(self.graph)
        allowed = np.ones(self.graph.n_edges, dtype=bool)
        for name, limit in self.constraints.items():
            allowed &= self._satisfies(name, limit)
        self.allowed = allowed

    def _edges(self, keep: NDArray[np.bool_], new_id: IntArray) -> tuple[IntArray, ...]:
        """The moves between the kept valid cells (:attr:`cells`, node numbers ``new_id``),
        sorted by (src, dst): (src, dst, index of the move in MOVES[connectivity])."""
        ids, valid = self.cache.padded
        width = self.cache.valid.shape[1] + 2 * _PAD
        base = (self.cells[:, 0] + _PAD) * width + (self.cells[:, 1] + _PAD)
        moves_i = MOVES[self.connectivity]
        # moves in lexicographic (di, dj) order: then, as node numbers follow the row-major
        # order of the cells, every cell's targets come out in increasing node order
        order = sorted(range(len(moves_i)), key=lambda d: moves_i[d])
        targets = np.empty((base.size, len(order)), dtype=np.int64)
        for c, d in enumerate(order):  # a loop over the 8 or 16 moves
            di, dj = moves_i[d]
            t = ids.take(base + (di * width + dj))  # -1: not a valid cell
            ok = t >= 0
            t = np.where(ok, t, 0)
            ok &= keep.take(t)  # the same component
            if max(abs(di), abs(dj)) == 2:
                # a knight move passes half-way between two cells: both must be valid
                if abs(di) == 2:
                    h1, h2 = (di // 2, 0), (di // 2, dj)
                else:
                    h1, h2 = (0, dj // 2), (di, dj // 2)
                for hi, hj in (h1, h2):
                    ok &= valid.take(base + (hi * width + hj))
            targets[:, c] = np.where(ok, new_id.take(t), -1)
        has = targets >= 0
        src, c_idx = np.nonzero(has)
        return (
            np.asarray(src, dtype=np.int64),
            targets[has],
            np.asarray(order, dtype=np.int64).take(c_idx),
        )

    def _satisfies(self, name: str, limit: float) -> NDArray[np.bool_]:
        attribute, sign, _, _ = CONSTRAINTS[name]
        vals = np.asarray(getattr(self.graph, attribute))
        return np.asarray(vals >= limit if sign > 0 else vals <= limit)

    # -- constraints ------------------------------------------------------------

    def _constraint_error(self) -> PlanningError:
        s, g = self.s_node, self.g_node
        everything = np.ones(self.graph.n_edges, dtype=bool)
        parts = []
        for name, limit in self.constraints.items():
            if _reachable(self.adj, self._satisfies(name, limit), s, g):
                continue
            attribute, sign, option, what = CONSTRAINTS[name]
            key = _bottleneck_key(self.graph, attribute, sign)
            best = sign * _best_bottleneck(self.adj, key, everything, s, g)
            rel = ">=" if sign > 0 else "<="
            parts.append(
                f"constraint {name} ({option}) {rel} {limit:g} makes the goal unreachable: "
                f"the best achievable {what} on a path from start to goal is {best:.6g}"
            )
        if not parts:
            names = ", ".join(f"{k}={v:g}" for k, v in self.constraints.items())
            parts.append(
                f"the constraints {names} can each be met alone but not together on one path "
                "from start to goal"
            )
        return PlanningError("; ".join(parts))

    # -- verification and result -----------------------------------------------

    def _theta_deg(self, nodes: IntArray) -> Array:
        c = self.cells[nodes]
        return np.stack([self.t1[c[:, 0]], self.t2[c[:, 1]]], axis=-1)

    def _verify(self, th: Array) -> tuple[int, NDArray[np.bool_], NDArray[np.bool_]]:
        """Dense check of a polyline (degrees): ``samples`` per grid step, i.e. per cell a
        segment advances along the axis where it advances most (a knight move: two).
        Returns (samples, bad waypoint mask (k,), bad segment-interior mask (k - 1,))."""
        k, s = th.shape[0], self.samples
        if k == 1:
            ok = self.engine.labels(np.radians(th), self.sheet) == VALID
            return 1, ~ok, np.zeros(0, dtype=bool)
        delta = np.diff(th, axis=0)
        cells = np.abs(delta) / self.step
        per = s * np.maximum(1, np.ceil(cells.max(axis=1) * (1.0 - SHORTCUT_ROUNDING))).astype(
            np.int64
        )
        seg = np.repeat(np.arange(k - 1), per)
        first = np.concatenate([[0], np.cumsum(per)[:-1]])
        t = (np.arange(seg.size) - first[seg]) / per[seg]
        pts = np.concatenate([th[seg] + t[:, None] * delta[seg], th[-1:]], axis=0)
        ok = self.engine.labels(np.radians(pts), self.sheet) == VALID
        bad_pt = np.concatenate([~ok[first], ~ok[-1:]])
        interior = np.ones(seg.size, dtype=bool)
        interior[first] = False
        bad_seg = np.zeros(k - 1, dtype=bool)
        np.logical_or.at(bad_seg, seg[interior], ~ok[:-1][interior])
        return int(pts.shape[0]), bad_pt, bad_seg

    def _piece(self, a: Array, b: Array) -> Array:
        """Waypoints of the straight piece a -> b, at most one grid step apart."""
        h = float(self.step.min())
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / h * (1.0 - SHORTCUT_ROUNDING)))
        return np.asarray(a + (np.arange(n + 1) / n)[:, None] * (b - a))

    def _on_valid_cells(self, pts: Array) -> NDArray[np.bool_]:
        """Cheap pre-check, shape pts.shape[:-1]: the point's nearest grid cell is valid or
        next to a valid one (so that points just inside the region's edge pass)."""
        near = self.cache.near_valid_padded  # a border of False cells all round
        n1, n2 = self.cache.valid.shape
        t0 = np.array([self.t1[0], self.t2[0]])
        idx = np.rint((pts - t0) / self.step).astype(np.int64)
        # off the grid: onto the border
        i = np.clip(idx[..., 0], -1, n1)
        j = np.clip(idx[..., 1], -1, n2)
        return np.asarray(near.take((i + 1) * (n2 + 2) + (j + 1)))

    def _segment_costs(self, th: Array) -> Array:
        """Per segment of a polyline: its integral of 1/mu_max (trapezoid, own direction)."""
        a, b = th[:-1], th[1:]
        w = np.radians(b - a) if self.direction == "move" else None
        ends = self.engine.analyse(
            np.radians(np.stack([a, b])), None if w is None else np.stack([w, w]), self.sheet
        )
        with np.errstate(divide="ignore"):
            inv = 1.0 / ends.mu_max
        return np.asarray(np.hypot(*(b - a).T) * 0.5 * (inv[0] + inv[1]))

    def _substeps(self, length: Array) -> IntArray:
        """Sub-steps of straight pieces of these lengths (degrees): ceil(length / grid step),
        at least 1 (the waypoints of :meth:`_piece`)."""
        h = float(self.step.min())
        return np.maximum(1, np.ceil(length / h * (1.0 - SHORTCUT_ROUNDING))).astype(np.int64)

    def _meets_constraints(self, values: Mapping[str, Array]) -> NDArray[np.bool_]:
        """Per point: every constraint holds for these values (:meth:`_Mechanics.attributes`)."""
        ok = np.ones(np.shape(values["mu_max"]), dtype=bool)
        for name, limit in self.constraints.items():
            attribute, sign, _, _ = CONSTRAINTS[name]
            ok &= sign * values[attribute] >= sign * limit
        return ok

    def _pieces_ok(
        self,
        objective: str,
        a: Array,
        b: Array,
        bound: float,
        old_cost: Array,
        *,
        substeps: IntArray | None = None,
        labels: bool = True,
    ) -> NDArray[np.bool_]:
        """For m straight pieces a[p] -> b[p] (degrees, (m, 2)), whether each may replace
        the path between its ends: valid everywhere (dense check), every constraint met at
        its waypoints (for its own direction) and the objective not worse than ``bound``
        (bottleneck) or ``old_cost[p]`` (the replaced part's integral of 1/mu_max).

        Piece p is cut into ``substeps[p]`` equal sub-steps (default: its own,
        :meth:`_substeps`): its waypoints, where the mechanics are evaluated, and
        ``samples`` dense points per sub-step. Every piece's answer depends on its own
        ends and sub-steps only, so one call on many pieces answers exactly as one call
        per piece would. One batched evaluation, cheapest tests first; ``labels=False``
        leaves out the dense label check (the caller checks densely itself).
        """
        m = a.shape[0]
        d = b - a
        length = np.hypot(*d.T)
        n = self._substeps(length) if substeps is None else np.asarray(substeps, np.int64)

        def all_of(good: NDArray[np.bool_], piece: IntArray) -> NDArray[np.bool_]:
            """Per piece: every one of its points is good."""
            return np.asarray(np.bincount(piece[~good], minlength=m) == 0)

        dense_piece, _, _, dense = _piece_points(a, d, n * self.samples)
        ok = all_of(self._on_valid_cells(dense), dense_piece)
        if not ok.any():
            return ok
        if objective != "length" or self.constraints:
            piece, _, _, pts = _piece_points(a, d, n)
            sel = ok[piece]
            piece, pts = piece[sel], pts[sel]
            w = np.radians(d)[piece] if self.direction == "move" else None
            r = self.engine.analyse(np.radians(pts), w, self.sheet)
            values = r.attributes()
            ok = ok & all_of(self._meets_constraints(values), piece)
            if objective in BOTTLENECK_OBJECTIVES:
                attribute, sign = BOTTLENECK_OBJECTIVES[objective]
                ok = ok & all_of(sign * values[attribute] >= sign * bound, piece)
            elif objective == "mean-mu":
                ok = ok & (self._integral_inverse_mu(r.mu_max, piece, n, length, m) <= old_cost)
            if not ok.any():
                return ok
        if not labels:
            return ok
        sel = ok[dense_piece]
        lab = self.engine.labels(np.radians(dense[sel]), self.sheet)
        return ok & all_of(lab == VALID, dense_piece[sel])

    @staticmethod
    def _integral_inverse_mu(
        mu_max: Array, piece: IntArray, n: IntArray, length: Array, m: int
    ) -> Array:
        """Per piece (m; inf where not evaluated): the trapezoid integral of 1/mu_max over
        its n + 1 waypoints (``mu_max`` of the evaluated pieces' waypoints, in order),
        summed as NumPy sums the rows of an array (pieces of one length in one block)."""
        out = np.full(m, np.inf)
        if piece.size == 0:
            return out
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / mu_max
            starts = np.flatnonzero(np.concatenate([[True], piece[1:] != piece[:-1]]))
            pieces = piece[starts]
            for per in np.unique(n[pieces]):  # a loop over the distinct sub-step counts
                sel = n[pieces] == per
                idx = starts[sel][:, None] + np.arange(per + 1)
                v = inv[idx]
                out[pieces[sel]] = (
                    length[pieces[sel]] / per * 0.5 * (v[:, :-1] + v[:, 1:]).sum(axis=1)
                )
        return out

    def _shortcut(self, objective: str, th: Array, bound: float) -> Array:
        """Shorten a verified polyline with straight pieces that keep it valid, keep every
        constraint and do not worsen the objective (greedy: the goal if it is reachable
        from the start in a straight line, else from each kept waypoint the farthest
        waypoint found by galloping and bisection; the caller verifies the result again).

        The pieces the search may test next (the rest of the gallop, a few levels of the
        bisection) are tested together in one batched call when one is first needed:
        every answer is that of the piece alone, so the search takes the same steps.
        """
        k = th.shape[0]
        cost = np.zeros(k)
        if objective == "mean-mu":
            cost[1:] = np.cumsum(self._segment_costs(th))
        h = float(self.step.min())
        known: dict[int, bool] = {}  # answers for pieces from the current waypoint i

        def steps(i: int, j: int) -> float:
            return float(np.hypot(*(th[j] - th[i]))) / h

        def test(i: int, js: Sequence[int]) -> None:
            new = [j for j in dict.fromkeys(js) if j not in known]
            jj = np.asarray(new, dtype=np.int64)
            good = self._pieces_ok(
                objective, th[np.full(jj.size, i)], th[jj], bound, cost[jj] - cost[i]
            )
            known.update(zip(new, good.tolist(), strict=True))

        def within_budget(i: int, js: list[int]) -> list[int]:
            """The first of ``js`` and as many more as SHORTCUT_PREFETCH_STEPS allows."""
            out: list[int] = []
            total = 0.0
            for j in js:
                total += steps(i, j)
                if out and total > SHORTCUT_PREFETCH_STEPS:
                    break
                out.append(j)
            return out

        def bisection(lo: int, hi: int, depth: int) -> list[int]:
            """The candidates bisection of (lo, hi] tests in its next ``depth`` steps."""
            if depth == 0 or lo >= hi:
                return []
            mid = (lo + hi + 1) // 2
            return [mid, *bisection(mid, hi, depth - 1), *bisection(lo, mid - 1, depth - 1)]

        def ok(i: int, j: int, lo: int, hi: int, gallop: bool) -> bool:
            if j not in known:
                if gallop:  # the rest of the gallop, then the first bisection it would need
                    chain, c = [], lo
                    while c < hi:
                        c = min(i + 2 * (c - i), hi)
                        chain.append(c)
                    js = [*chain, *bisection(lo, chain[0] - 1, SHORTCUT_PREFETCH_DEPTH)]
                else:
                    js = bisection(lo, hi, SHORTCUT_PREFETCH_DEPTH)
                test(i, within_budget(i, [j, *js]))
            return known[j]

        test(0, [k - 1])
        if known[k - 1]:  # the straight segment from start to goal
            return self._piece(th[0], th[-1])
        # how far each waypoint reaches within SHORTCUT_LOOKAHEAD waypoints: the pieces that
        # skip up to that many waypoints, all with the sub-steps of the longest of them,
        # tested farthest first, each shorter one only where no longer one was good
        look = min(SHORTCUT_LOOKAHEAD, k - 1)
        reach = np.ones(k, dtype=np.int64)
        if look >= 2:
            ii = np.concatenate([np.arange(k - m) for m in range(2, look + 1)])
            jj = np.concatenate([np.arange(m, k) for m in range(2, look + 1)])
            n = self._substeps(np.hypot(*(th[jj] - th[ii]).T).max(keepdims=True))
            for m in range(look, 1, -1):  # a loop over the 2-4 lengths
                i_m = np.flatnonzero(reach[: k - m] == 1)
                if i_m.size == 0:
                    continue
                good = self._pieces_ok(
                    objective, th[i_m], th[i_m + m], bound, cost[i_m + m] - cost[i_m],
                    substeps=np.broadcast_to(n, i_m.shape),
                )  # fmt: skip
                reach[i_m[good]] = m
        pieces = [th[:1]]
        i = 0
        while i < k - 1:  # a loop over the pieces of the shortened path
            lo = i + int(reach[i])
            if reach[i] == look and lo < k - 1:
                hi = k - 1  # reachable: lo; not known beyond hi
                while lo < hi:  # gallop (double the reach), then bisect
                    cand = min(i + 2 * (lo - i), hi)
                    if ok(i, cand, lo, hi, gallop=True):
                        lo = cand
                        continue
                    hi = cand - 1
                    while lo < hi:
                        mid = (lo + hi + 1) // 2
                        if ok(i, mid, lo, hi, gallop=False):
                            lo = mid
                        else:
                            hi = mid - 1
            pieces.append(th[i + 1 : i + 2] if lo == i + 1 else self._piece(th[i], th[lo])[1:])
            i = lo
            known.clear()
        return np.concatenate(pieces, axis=0)

    def _piece_values(self, objective: str, a: Array, b: Array) -> tuple[Array, Array]:
        """For m straight pieces a[p] -> b[p] (degrees, (m, 2)), cut into sub-steps as
        :meth:`_pieces_ok` cuts them: the objective's bottleneck over each piece's
        waypoints in the maximised form ``sign * value`` (-inf where a waypoint is not
        valid or misses a constraint; no dense check), and where on the piece (0-1) it
        is reached."""
        attribute, sign = BOTTLENECK_OBJECTIVES[objective]
        d = b - a
        length = np.hypot(*d.T)
        piece, first, t, pts = _piece_points(a, d, self._substeps(length))
        empty = length == 0.0  # no direction: not a piece a path may take
        d_move = np.where(empty[:, None], 1.0, d)
        w = np.radians(d_move)[piece] if self.direction == "move" else None
        r = self.engine.analyse(np.radians(pts), w, self.sheet)
        values = r.attributes()
        good = (r.label == VALID) & self._on_valid_cells(pts) & ~empty[piece]
        good &= self._meets_constraints(values)
        v = np.where(good, np.nan_to_num(sign * values[attribute], nan=-np.inf), -np.inf)
        order = np.lexsort((v, piece))  # per piece, its smallest value first
        lowest = order[first]
        return np.asarray(v[lowest]), np.asarray(t[lowest])

    def _refine(self, objective: str, th: Array) -> tuple[Array, PathMeasures | None]:
        """Raise the bottleneck of a verified path (degrees, waypoints at most one grid
        step apart) by moving the corners next to its bottleneck piece, or adding one at
        the bottleneck point, off the grid (see :data:`REFINE_FIRST_STEP`). Start and goal
        stay; every new piece passes :meth:`_pieces_ok` (dense check, constraints) and
        the pieces left alone keep their waypoints. Returns the new waypoints and their
        :func:`path_measures`, or ``(th, None)`` unless the result is strictly better (the
        caller's dense verification follows)."""
        _, sign = BOTTLENECK_OBJECTIVES[objective]
        seg = np.diff(th, axis=0)
        u = seg / np.hypot(*seg.T)[:, None]
        cross = np.abs(u[1:, 0] * u[:-1, 1] - u[1:, 1] * u[:-1, 0])
        bend = (cross > 1e-12) | ((u[1:] * u[:-1]).sum(axis=1) < 0.0)
        orig = np.flatnonzero(np.concatenate([[True], bend, [True]]))  # corner -> waypoint
        corners = th[orig]
        values, where = self._piece_values(objective, corners[:-1], corners[1:])
        if not np.isfinite(values).all():  # cannot happen on a verified path
            return th, None
        h = REFINE_FIRST_STEP * float(self.step.min())
        h_min = REFINE_LAST_STEP * float(self.step.min())
        ang = np.arange(8) * (np.pi / 4)
        dirs = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
        changed = False
        for _ in range(REFINE_MAX_ROUNDS):  # a loop over rounds of 8-24 batched moves
            if h < h_min:
                break
            b = int(np.argmin(values))
            cur = float(values[b])
            # a candidate replaces corners first .. first + span - 1 by its 3 points
            cands: list[tuple[int, int, Array]] = []
            for j in (b, b + 1):
                if 0 < j < corners.shape[0] - 1:
                    c0, c1, c2 = corners[j - 1], corners[j], corners[j + 1]
                    cands += [(j - 1, 3, np.stack([c0, c1 + h * dv, c2])) for dv in dirs]
            tb = float(where[b])
            if 0.0 < tb < 1.0:
                c0, c2 = corners[b], corners[b + 1]
                p = c0 + tb * (c2 - c0)
                cands += [(b, 2, np.stack([c0, p + h * dv, c2])) for dv in dirs]
            if not cands:
                break
            pts = np.stack([c[2] for c in cands])  # (n, 3, 2)
            v, w_at = self._piece_values(
                objective, pts[:, :-1].reshape(-1, 2), pts[:, 1:].reshape(-1, 2)
            )
            v2, w2 = v.reshape(-1, 2), w_at.reshape(-1, 2)
            score = v2.min(axis=1)
            gain = REFINE_GAIN * max(abs(cur), 1e-300)
            accepted = False
            for c in np.argsort(-score, kind="stable"):
                if not score[c] > cur + gain:
                    break
                first, span, new = cands[c]
                if not self._pieces_ok(
                    objective, new[:-1], new[1:], sign * float(score[c]), np.zeros(2)
                ).all():
                    continue
                rest = slice(first + span, None)
                corners = np.concatenate([corners[:first], new, corners[rest]])
                orig = np.concatenate(
                    [orig[:first], [orig[first], -1, orig[first + span - 1]], orig[rest]]
                )
                done = slice(first + span - 1, None)  # the pieces after the replaced ones
                values = np.concatenate([values[:first], v2[c], values[done]])
                where = np.concatenate([where[:first], w2[c], where[done]])
                accepted = changed = True
                break
            if not accepted:
                h /= 2.0
        if not changed:
            return th, None
        parts = [corners[:1]]
        for i in range(corners.shape[0] - 1):  # a loop over the path's few corners
            if orig[i] >= 0 and orig[i + 1] >= 0:  # a piece left alone: its own waypoints
                parts.append(th[orig[i] + 1 : orig[i + 1] + 1])
            else:
                parts.append(self._piece(corners[i], corners[i + 1])[1:])
        out = np.concatenate(parts)
        # the pieces' values were found at the waypoints of re-cut pieces, so compare the
        # paths as measured (a piece left alone keeps its own waypoints)
        field = OBJECTIVE_FIELDS[objective]
        before = _measures(self.engine, th, sheet=self.sheet, direction=self.direction)
        after = _measures(self.engine, out, sheet=self.sheet, direction=self.direction)
        better = sign * float(getattr(after, field)) > sign * float(getattr(before, field))
        return (out, after) if better else (th, None)

    def _straight(self, objective: str) -> Path | None:
        """The straight segment from the start cell to the goal cell when it is valid and
        meets every constraint: then it is the exact shortest path (no grid needed)."""
        if objective != "length" or not self.smooth:
            return None
        a = np.array([self.t1[self.start_cell[0]], self.t2[self.start_cell[1]]])
        b = np.array([self.t1[self.goal_cell[0]], self.t2[self.goal_cell[1]]])
        if np.array_equal(a, b):
            return None
        # cheap tests and constraints first; the dense check is the path's verification
        if not self._pieces_ok("length", a[None], b[None], math.inf, np.zeros(1), labels=False)[0]:
            return None
        th = self._piece(a, b)
        samples, bad_pt, bad_seg = self._verify(th)
        if bad_pt.any() or bad_seg.any():
            return None
        return self._make_path(objective, th, samples, 0)

    def solve(self, objective: str) -> Path:
        check_objective(objective)
        straight = self._straight(objective)
        if straight is not None:
            return straight
        if not self._graph_built:
            self._build_graph()
            self._graph_built = True
        s, g = self.s_node, self.g_node
        if not _reachable(self.adj, self.allowed, s, g):
            raise self._constraint_error()
        allowed = self.allowed.copy()
        replans = 0
        while True:
            try:
                route = _best_route(self.adj, objective, s, g, allowed=allowed)
            except NoPathError as exc:
                if replans == 0:
                    raise PlanningError(
                        f"objective {objective}: no path from start to goal on sheet "
                        f"'{self.sheet}' ({exc})"
                    ) from None
                raise VerificationError(
                    f"after removing the moves whose straight segments leave the valid region "
                    f"({replans} replans) the goal is unreachable on the "
                    f"{self.maps.shape[0]}x{self.maps.shape[1]} grid; a finer grid may help"
                ) from None
            th = self._theta_deg(route.nodes)
            samples, bad_pt, bad_seg = self._verify(th)
            if not bad_pt.any() and not bad_seg.any():
                if self.smooth and th.shape[0] > 2:
                    for _ in range(SHORTCUT_PASSES):
                        shorter = self._shortcut(objective, th, route.value)
                        if shorter.shape == th.shape and np.array_equal(shorter, th):
                            break
                        th = shorter
                    if objective in BOTTLENECK_OBJECTIVES:
                        refined, measures = self._refine(objective, th)
                        if measures is not None:
                            samples, bad_pt, bad_seg = self._verify(refined)
                            if not bad_pt.any() and not bad_seg.any():
                                return self._make_path(
                                    objective, refined, samples, replans, measures=measures
                                )
                    samples, bad_pt, bad_seg = self._verify(th)
                    if bad_pt.any() or bad_seg.any():  # cannot happen: every piece was checked
                        raise VerificationError(
                            f"the shortened path failed its dense check on sheet '{self.sheet}'"
                        )
                return self._make_path(objective, th, samples, replans)
            if replans >= self.max_replans or bad_pt[0] or bad_pt[-1]:
                where = (
                    th[int(np.flatnonzero(bad_pt)[0])]
                    if bad_pt.any()
                    else th[int(np.flatnonzero(bad_seg)[0])]
                )
                raise VerificationError(
                    f"the planned path is not valid everywhere on sheet '{self.sheet}' (near "
                    f"theta = {_fmt_deg(where)} deg) and could not be repaired in {replans} "
                    "replans; a finer grid may help"
                )
            dead = route.nodes[bad_pt]
            allowed &= ~(np.isin(self.graph.src, dead) | np.isin(self.graph.dst, dead))
            e = route.edges[bad_seg]
            # A segment is invalid both ways: remove the reverse moves too.
            rev_key = self.graph.dst[e] * self.graph.n_nodes + self.graph.src[e]
            key = self.graph.src * self.graph.n_nodes + self.graph.dst
            allowed[e] = False
            allowed[np.isin(key, rev_key)] = False
            replans += 1

    def _make_path(
        self,
        objective: str,
        th_deg: Array,
        samples: int,
        replans: int,
        *,
        measures: PathMeasures | None = None,
    ) -> Path:
        m = (
            _measures(self.engine, th_deg, sheet=self.sheet, direction=self.direction)
            if measures is None
            else measures
        )
        t0 = np.array([self.t1[0], self.t2[0]])
        cells = np.rint((th_deg - t0) / self.step).astype(np.int64)
        return Path(
            scene_name=self.scene.name,
            sheet=self.sheet,
            objective=objective,
            mu=self.mu,
            direction_mode=self.direction,
            constraints=dict(self.constraints),
            start_deg=_frozen(self.start),
            goal_deg=_frozen(self.goal),
            start_cell=(int(cells[0, 0]), int(cells[0, 1])),
            goal_cell=(int(cells[-1, 0]), int(cells[-1, 1])),
            cells=_frozen(cells, np.int64),
            objective_value=float(getattr(m, OBJECTIVE_FIELDS[objective])),
            verified_samples=samples,
            replans=replans,
            smoothed=self.smooth and th_deg.shape[0] > 2,
            **{f.name: getattr(m, f.name) for f in fields(m)},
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
    mu: float = 0.0,
    min_mu: float | None = None,
    min_margin: float | None = None,
    max_force: float | None = None,
    max_torque: float | None = None,
    samples_per_step: int = DEFAULT_SAMPLES_PER_STEP,
    direction: DirectionMode = "move",
    tol: Tolerances = DEFAULT_TOLERANCES,
    max_replans: int = MAX_REPLANS,
    smooth: bool = True,
    connectivity: int = DEFAULT_CONNECTIVITY,
    backend: str = "auto",
) -> dict[str, Path]:
    """Plan with several objectives, sharing the graph and the direction-aware mechanics.

    Parameters are those of :func:`plan_path`; ``objectives`` lists the objectives
    (duplicates are planned once). Returns ``{objective: Path}`` in the given order.
    """
    objs = list(dict.fromkeys(check_objective(o) for o in objectives))
    if not objs:
        raise ConfigurationError("objectives must name at least one objective")
    problem = _Problem(
        scene,
        maps,
        start_deg=start_deg,
        goal_deg=goal_deg,
        sheet=sheet,
        grid=grid,
        mu=mu,
        constraints={
            "min_mu": min_mu,
            "min_margin": min_margin,
            "max_force": max_force,
            "max_torque": max_torque,
        },
        samples_per_step=samples_per_step,
        direction=direction,
        tol=tol,
        max_replans=max_replans,
        smooth=smooth,
        connectivity=connectivity,
        workers=None,
        backend=backend,
    )
    return {o: problem.solve(o) for o in objs}


def plan_path(
    scene: Scene,
    maps: MapSet | None = None,
    *,
    start_deg: ArrayLike,
    goal_deg: ArrayLike,
    objective: str = "length",
    sheet: str | None = None,
    grid: int | None = None,
    mu: float = 0.0,
    min_mu: float | None = None,
    min_margin: float | None = None,
    max_force: float | None = None,
    max_torque: float | None = None,
    samples_per_step: int = DEFAULT_SAMPLES_PER_STEP,
    direction: DirectionMode = "move",
    tol: Tolerances = DEFAULT_TOLERANCES,
    max_replans: int = MAX_REPLANS,
    smooth: bool = True,
    connectivity: int = DEFAULT_CONNECTIVITY,
    backend: str = "auto",
) -> Path:
    """An optimal joint trajectory from ``start_deg`` to ``goal_deg`` in one sheet's valid region.

    Parameters
    ----------
    scene : Scene
    maps : MapSet, optional
        Maps of the scene (only their labels and grid are used). Default: computed with
        :func:`~dexplan.maps.compute_maps` on ``grid``.
    start_deg, goal_deg : (2,) joint angles in degrees
        Both must be valid grasps; the path runs between the valid grid cells nearest to them.
    objective : one of :data:`OBJECTIVES`
    sheet : {"+", "-"}, optional
        Default: the sheet on which the start (and the goal) is valid.
    grid : int, optional
        Grid points per axis when ``maps`` is None (default: the scene's).
    mu : float
        Friction coefficient of the forces and torques (3S mode of each move).
    min_mu, min_margin, max_force, max_torque : float, optional
        Constraints that must hold everywhere along the path.
    samples_per_step : int
        Dense verification samples per grid step.
    direction : {"move", "nominal"}
        Mechanics for each move's own direction (default) or, as in the paper, for the
        scene's nominal joint velocity everywhere.
    tol : Tolerances
    max_replans : int
        Bound on verification-driven replanning rounds.
    smooth : bool
        Shorten the optimal grid path with straight pieces (any angle, waypoints at
        most one grid step apart) wherever that keeps it valid (dense check), keeps
        every constraint and does not worsen the objective, then for the bottleneck
        objectives move its corners off the grid where that raises the bottleneck
        (see the module docs); False returns the exact grid optimum.
    connectivity : {8, 16}
        Moves of the grid graph: to the 8 neighbours, or (default) also the 8 knight
        moves (2, 1), ..., which give 16 directions of motion (a knight move needs the
        two cells it passes between to be valid too).
    backend : {"auto", "numpy", "compiled"}
        The closed-form engine of the plan (and of the maps it computes when ``maps`` is
        None), chosen as :func:`~dexplan.maps.compute_maps` chooses: "numpy" is the
        reference; "compiled" the numba kernel of :mod:`dexplan._kernel` (same formulas,
        results equal to rounding, so plans equal up to floating-point ties; raises
        ConfigurationError without numba); "auto" (default) takes "compiled" for maps of
        at least :data:`~dexplan.maps.AUTO_COMPILED_MIN_POINTS` grid points when numba
        is installed.

    Returns
    -------
    Path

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
        min_mu=min_mu,
        min_margin=min_margin,
        max_force=max_force,
        max_torque=max_torque,
        samples_per_step=samples_per_step,
        direction=direction,
        tol=tol,
        max_replans=max_replans,
        smooth=smooth,
        connectivity=connectivity,
        backend=backend,
    )
    return paths[objective]
