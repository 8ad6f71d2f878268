"""The any-angle planner: moves to every grid cell within a reach, each judged for its own
direction from per-cell sector tables.

**Why sectors.** mu_max, the forces and the torques depend on the direction of motion d
only through the sign pattern of the sliding velocities K d, and the velocity margin is
the angle from d to the nearest line K_i d = 0. Those n_contacts lines cut the circle of
directions into 2 n_contacts sectors (:func:`sector_rays`); within a sector every
pattern-dependent quantity is constant. So one engine evaluation per sector and cell (at
the sector's bisector) gives every quantity for *every* direction at that cell: the
*sector tables* (:func:`sector_tables`). The set of good directions at a cell is a union
of sectors, and an optimal continuous path runs along their edges, in directions a fixed
set of 16 or 32 grid moves does not have.

**The search** (:class:`AnyAngleSearch`) is Dijkstra's algorithm (for a bottleneck
objective its widest-path form) over the valid cells, with an implicit edge for every
primitive move (di, dj) of maximum-norm length at most ``reach`` (:func:`moves_within`:
368 directions for the default reach 12), evaluated when it is first relaxed: the move's
direction looked up in the tables of its start cell, its end cell and every cell its
segment passes through (:func:`~dexplan.planning.grid_graph.passed_cells`), the worst of
them its value. Nothing per edge is stored, so memory is a few arrays per cell, and the
compiled search (:mod:`._anyangle_kernel`) relaxes millions of edges per second. A
bottleneck objective is solved in two passes: the widest path's value, then the shortest
path whose every sample reaches it (ties broken by length, as on the grid graph).

The planner checks the path densely, replans around what the check rejects, then
straightens and refines it off the grid as it does grid paths
(:class:`~dexplan.planning.planner.Planner`, ``method="any-angle"``, the default).
:func:`reference_search` is a pure-Python brute force (a breadth-first search per level)
that the tests compare the compiled search with.

Examples
--------
>>> moves = moves_within(2)
>>> len(moves), moves[:3]
(16, ((1, 0), (2, 1), (1, 1)))
>>> len(moves_within(DEFAULT_REACH))
368
"""

from __future__ import annotations

import functools
import heapq
import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.errors import ConfigurationError
from dexplan.maps import Grid, ValidRegion
from dexplan.planning.grid_graph import passed_cells
from dexplan.planning.objectives import (
    Kind,
    Objective,
    constraint,
)
from dexplan.planning.sectors import TABLE_CHUNK, SectorTables, sector_tables
from dexplan.planning.zigzag import kernel_rule

__all__ = [
    "DEFAULT_REACH",
    "MAX_REACH",
    "METHODS",
    "MOVE_TABLE_BYTES",
    "TABLE_CHUNK",
    "AnyAngleRoute",
    "AnyAngleSearch",
    "SectorTables",
    "moves_within",
    "reference_search",
    "route_points",
    "sector_tables",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: Planning methods: "any-angle" (this module, the default) or "grid" (the exact optimum
#: of the 8- to 80-connected grid graph, :mod:`.grid_graph`).
METHODS: Final = ("any-angle", "grid")
#: Default reach of the any-angle moves (maximum norm, grid steps): 368 directions.
#: Measured on the default scene at grid 401 (``bench/anyangle.py``): from (105, 75) to
#: (130, 110) the mu plan reaches 0.4074 with reach 12 against 0.3892 with the 32-direction
#: grid; reach 20 and 30 add nothing on that pair (0.4074, 0.4047) for 3-6x the moves.
DEFAULT_REACH: Final = 12
#: Largest reach accepted (2,224 moves per cell at 30; more only costs time).
MAX_REACH: Final = 40
#: Largest table of every (cell, move)'s value that a bottleneck search builds first (8
#: bytes each, on every core) instead of evaluating each sample whenever it is met: 32 MB
#: on the default scene at grid 512 (11,000 valid cells, 368 moves), where it makes the
#: search 4-8x faster; beyond it the samples are evaluated as met.
MOVE_TABLE_BYTES: Final = 256 * 2**20


def moves_within(reach: int) -> tuple[tuple[int, int], ...]:
    """The primitive grid moves (di, dj) (gcd 1) with ``max(|di|, |dj|) <= reach``, by
    angle counter-clockwise from +theta1 (shorter first among equal angles cannot occur:
    a primitive move is the only one of its direction).

    Parameters
    ----------
    reach : int
        Largest move in the maximum norm, 1 .. :data:`MAX_REACH`.

    Returns
    -------
    tuple of (int, int)
    """
    r = int(reach)
    if not 1 <= r <= MAX_REACH:
        raise ConfigurationError(f"reach must be an integer in 1..{MAX_REACH}, got {reach!r}")
    found = [
        (di, dj)
        for di in range(-r, r + 1)
        for dj in range(-r, r + 1)
        if (di or dj) and math.gcd(di, dj) == 1
    ]
    return tuple(sorted(found, key=lambda m: math.atan2(m[1], m[0]) % math.tau))


def _walk(prev: IntArray, prev_k: IntArray, start: int, goal: int) -> tuple[IntArray, IntArray]:
    """The cells and moves of a search tree's route from ``start`` to ``goal``."""
    nodes, ks = [int(goal)], []
    while nodes[-1] != start:  # a loop over the route, not the grid
        ks.append(int(prev_k[nodes[-1]]))
        nodes.append(int(prev[nodes[-1]]))
    return np.asarray(nodes[::-1], dtype=np.int64), np.asarray(ks[::-1], dtype=np.int64)


@functools.lru_cache(maxsize=8)
def _move_arrays(reach: int) -> tuple[IntArray, IntArray, IntArray]:
    """The moves within ``reach`` (m, 2), the cells each passes (m, P, 2) and how many
    (m,), computed once per reach (exact rational arithmetic is slow), read-only."""
    moves = moves_within(reach)
    mv = np.array(moves, dtype=np.int64)
    pcs = [passed_cells(di, dj) for di, dj in moves]
    width = max(1, max(len(p) for p in pcs))
    passed = np.zeros((len(pcs), width, 2), dtype=np.int64)
    n_passed = np.array([len(p) for p in pcs], dtype=np.int64)
    for k, p in enumerate(pcs):
        if p:
            passed[k, : len(p)] = p
    for a in (mv, passed, n_passed):
        a.setflags(write=False)
    return mv, passed, n_passed


@dataclass(frozen=True)
class AnyAngleRoute:
    """A route of the any-angle search.

    Attributes
    ----------
    cells : int (k,)
        Indices into the region's valid cells, start to goal.
    moves : int (k - 1,)
        The move (index into the search's moves) of each piece.
    value : float
        A bottleneck objective's value on the tables (maximised form ``sign * value``,
        the start's cap included), or a sum objective's sum.
    zigzag : bool
        The value counts zigzags (:meth:`AnyAngleSearch.relaxes`): pieces may need to be
        realised by :func:`~.zigzag.realise`.
    alternative : AnyAngleRoute, optional
        A bottleneck objective's widest-path tree route, of the same value on the tables
        (the route itself is the shortest of those): judged densely, either may be better.
    """

    cells: IntArray
    moves: IntArray
    value: float
    zigzag: bool = False
    alternative: AnyAngleRoute | None = None


class AnyAngleSearch:
    """The any-angle search of one sheet's valid cells (see the module docs).

    Parameters
    ----------
    region : ValidRegion
    grid : Grid
    tables : SectorTables
        Of ``region.cells``, in that order.
    reach : int
    zigzag : bool
        Bottleneck objectives of the sector quantities (mu_max, forces, torques): judge a
        move in a direction between two good sectors by the zigzag between them
        (:mod:`.zigzag` realises it), not by its own sector.
    """

    def __init__(
        self,
        region: ValidRegion,
        grid: Grid,
        tables: SectorTables,
        reach: int,
        *,
        zigzag: bool = True,
    ) -> None:
        self.region, self.grid, self.tables = region, grid, tables
        self.zigzag = bool(zigzag)
        self.moves = moves_within(reach)
        self._mv, self._passed, self._n_passed = _move_arrays(int(reach))
        step, mv = grid.step, self._mv
        self._step = np.ascontiguousarray(step, dtype=np.float64)
        self.angle = np.mod(np.arctan2(mv[:, 1] * step[1], mv[:, 0] * step[0]), 2 * np.pi)
        self.length = np.hypot(mv[:, 0] * step[0], mv[:, 1] * step[1])
        cells = region.cells
        self._cells = np.ascontiguousarray(cells, dtype=np.int64)
        ids = np.full(region.valid.shape, -1, dtype=np.int64)
        ids[cells[:, 0], cells[:, 1]] = np.arange(cells.shape[0])
        self._ids = ids
        self._reverse = {m: k for k, m in enumerate(self.moves)}
        self._last_table: tuple[object, Array] | None = None

    def reverse_move(self, k: int) -> int:
        """The move opposite to move ``k``."""
        di, dj = self.moves[k]
        return self._reverse[(-di, -dj)]

    def relaxes(self, obj: Objective, limits: Mapping[str, float]) -> bool:
        """Whether moves of this problem are judged by their best zigzag: a bottleneck
        objective of a sector quantity, moves judged by their own direction, and no
        velocity-margin constraint (a zigzag's legs have other margins)."""
        q = obj.quantity
        return (
            self.zigzag
            and obj.kind is Kind.BOTTLENECK
            and q is not None
            and not q.directional
            and not self.tables.nominal
            and self.tables.n_sectors > 1
            and not any(constraint(c).quantity.directional for c in limits)
        )

    def _problem(
        self, obj: Objective, limits: Mapping[str, float]
    ) -> tuple[Array, bool, Array, bool, BoolArray, float]:
        """The kernel's view of an objective and constraints: (values, margin, costs,
        use_costs, ok, min_margin)."""
        t = self.tables
        n = self._cells.shape[0]
        ok = np.ones((n, t.n_sectors), dtype=bool)
        min_margin = -math.inf
        for name, limit in limits.items():
            cq = constraint(name).quantity
            if cq.directional and not t.nominal:
                min_margin = max(min_margin, float(limit))
            else:
                ok &= t.values[cq.name] >= cq.sign * float(limit)
        empty = np.zeros((n, t.n_sectors))
        if obj.kind is Kind.BOTTLENECK:
            q = obj.quantity
            assert q is not None
            margin = q.directional and not t.nominal
            vals = empty if margin else np.asarray(t.values[q.name])
            if self.relaxes(obj, limits):  # the constraints in the values: zigzags too
                vals = np.where(ok, vals, -np.inf)
                ok = np.ones_like(ok)
            return vals, margin, empty, False, ok, min_margin
        if obj.integrand is not None:
            return empty, False, np.asarray(t.costs[obj.integrand.name]), True, ok, min_margin
        return empty, False, empty, False, ok, min_margin

    def route(
        self,
        obj: Objective,
        start: int,
        goal: int,
        *,
        start_value: float = math.inf,
        limits: Mapping[str, float] | None = None,
        banned_cells: ArrayLike = (),
        banned_edges: ArrayLike = (),
    ) -> AnyAngleRoute | None:
        """The optimal route from cell ``start`` to cell ``goal`` (indices into the
        region's cells), None if the goal cannot be reached.

        Parameters
        ----------
        obj : Objective
        start, goal : int
        start_value : float
            Bottleneck objectives: a cap on the route's value (maximised form) from
            outside the search (the pieces joining off-grid ends).
        limits : mapping of str to float
            Constraints (:data:`~.objectives.CONSTRAINTS`) and their limits.
        banned_cells : array_like of int
            Cells no route may use (the dense check rejected them).
        banned_edges : array_like of int
            Edges no route may use, as keys ``cell * len(moves) + move``.
        """
        from dexplan.planning._anyangle_kernel import move_values, search

        lim = dict(limits or {})
        vals, margin, costs, use_costs, ok, min_margin = self._problem(obj, lim)
        zig = kernel_rule() if self.relaxes(obj, lim) else np.zeros(0)
        relax = bool(zig.size)
        check = bool(min_margin > -math.inf or not ok.all())
        n, m = self._cells.shape[0], len(self.moves)
        table = np.zeros((0, 0))
        if obj.kind is Kind.BOTTLENECK and n * m * 8 <= MOVE_TABLE_BYTES:
            # the last problem's table is kept: replanning asks the same problem again
            key = (obj.name, tuple(sorted(lim.items())), relax)
            if self._last_table is None or self._last_table[0] != key:
                self._last_table = None  # one table at a time (up to MOVE_TABLE_BYTES)
                rays_t = np.asarray(self.tables.rays)
                self._last_table = (key, move_values(rays_t, vals, margin, zig, self.angle))
            table = self._last_table[1]
        banned = np.zeros(self._cells.shape[0], dtype=bool)
        banned[np.asarray(banned_cells, dtype=np.int64)] = True
        keys = np.unique(np.asarray(banned_edges, dtype=np.int64))
        rays = np.asarray(self.tables.rays)
        args = (self._ids, self._cells, rays)
        tail = (self._mv, self._passed, self._n_passed, self.angle, self.length, banned, keys)
        if banned[start] or banned[goal]:
            return None
        bottleneck = obj.kind is Kind.BOTTLENECK
        if bottleneck:
            best, prev1, prev_k1 = search(
                *args, vals, margin, zig, table, costs, False, ok, min_margin, -math.inf, check,
                *tail, int(start), float(start_value), int(goal), True, self._step,
            )  # fmt: skip
            level = float(best[goal])
            if level == -math.inf:
                return None
            widest = _walk(prev1, prev_k1, start, goal)
            # the shortest of the routes whose every sample reaches the level
            best, prev, prev_k = search(
                *args, vals, margin, zig, table, costs, False, ok, min_margin, level, check, *tail,
                int(start), 0.0, int(goal), False, self._step,
            )  # fmt: skip
            value = level
        else:
            best, prev, prev_k = search(
                *args, vals, margin, np.zeros(0), np.zeros((0, 0)), costs, use_costs, ok,
                min_margin, -math.inf, check, *tail, int(start), 0.0, int(goal), False, self._step,
            )  # fmt: skip
            value = float(best[goal])
            widest = None
        if not math.isfinite(float(best[goal])):
            return None
        cells, moves = _walk(prev, prev_k, start, goal)
        alternative = None
        if widest is not None and not np.array_equal(widest[0], cells):
            alternative = AnyAngleRoute(widest[0], widest[1], value, relax)
        return AnyAngleRoute(cells, moves, value, relax, alternative)

    def edge_key(self, cell: int, move: int) -> int:
        """The key of an edge in ``banned_edges``."""
        return int(cell) * len(self.moves) + int(move)


# ----------------------------------------------------------------------------
# the brute-force reference (tests)
# ----------------------------------------------------------------------------


def _ref_value(rays: Array, table: Array | None, x: int, phi: float) -> float:
    if table is None:  # the margin: the angle to the nearest ray
        diff = np.abs((rays[x] - phi + np.pi) % (2 * np.pi) - np.pi)
        return float(np.degrees(diff.min()))
    s = (int(np.searchsorted(rays[x], phi, side="right")) - 1) % rays.shape[1]
    return float(table[x, s])


def _ref_hull_value(rays: Array, table: Array, x: int, phi: float) -> float:
    """The best zigzag's value, by trying every pair of legs: each good sector's two
    edges moved inside it (:data:`~.zigzag.EDGE_PULL_DEG`, :data:`~.zigzag.EDGE_FRACTION`);
    phi must lie strictly between the two legs, less than pi apart, and the legs'
    length (a 2x2 solve) be at most :data:`~.zigzag.MAX_DETOUR` times the advance."""
    from dexplan.planning import zigzag

    r = rays[x]
    s_n = r.size
    u = np.array([math.cos(phi), math.sin(phi)])
    best = _ref_value(rays, table, x, phi)
    for level in sorted({float(v) for v in table[x]}, reverse=True):
        if level <= best:
            break
        legs = []
        for s in range(s_n):
            if table[x, s] >= level:
                lo, hi = r[s], (r[s + 1] if s + 1 < s_n else r[0] + 2 * np.pi)
                inset = min(math.radians(zigzag.EDGE_PULL_DEG), zigzag.EDGE_FRACTION * (hi - lo))
                legs += [lo + inset, hi - inset]
        for a in legs:
            for b in legs:
                m = np.array([[math.cos(a), math.cos(b)], [math.sin(a), math.sin(b)]])
                if abs(np.linalg.det(m)) < 1e-12 or np.linalg.det(m) < 0:
                    continue  # b must be counter-clockwise of a, less than pi
                coef = np.linalg.solve(m, u)
                if (coef > 0).all() and coef.sum() <= zigzag.MAX_DETOUR * (1 + 1e-9):
                    return level
    return best


def reference_search(
    search: AnyAngleSearch,
    obj: Objective,
    start: int,
    goal: int,
    *,
    limits: Mapping[str, float] | None = None,
) -> float:
    """The optimal value by brute force, for tests: every edge listed explicitly, then for
    a bottleneck objective a breadth-first search at each distinct edge value (the largest
    reachable level), for a sum objective Dijkstra's algorithm with :mod:`heapq`.

    Returns the maximised form ``sign * value`` of a bottleneck objective (-inf: no
    route), the smallest sum of a sum objective (inf: none).
    """
    t = search.tables
    rays = np.asarray(t.rays)
    cells = search.region.cells
    ids: dict[tuple[int, int], int] = {(int(i), int(j)): c for c, (i, j) in enumerate(cells)}
    q = obj.quantity
    margin_obj = q is not None and q.directional and not t.nominal
    table = None if (q is None or margin_obj) else np.asarray(t.values[q.name])
    cost = None if obj.integrand is None else np.asarray(t.costs[obj.integrand.name])
    lim = dict(limits or {})
    relax = search.relaxes(obj, lim)
    if relax and table is not None:  # the constraints select the zigzag's sectors
        table = table.copy()
        for name, limit in lim.items():
            cq = constraint(name).quantity
            bad = ~(np.asarray(t.values[cq.name]) >= cq.sign * limit)
            table[bad] = -np.inf
        lim = {}
    edges: list[tuple[int, int, float, float]] = []  # (u, w, value, cost)
    for u, (ci, cj) in enumerate(cells):
        for k, (di, dj) in enumerate(search.moves):
            w = ids.get((int(ci) + di, int(cj) + dj))
            if w is None:
                continue
            samples = [u, w]
            for hi, hj in passed_cells(di, dj):
                x = ids.get((int(ci) + hi, int(cj) + hj))
                if x is None:
                    break
                samples.append(x)
            else:
                phi = float(search.angle[k])
                good = True
                for name, limit in lim.items():
                    cq = constraint(name).quantity
                    ctab = (
                        None
                        if (cq.directional and not t.nominal)
                        else np.asarray(t.values[cq.name])
                    )
                    sgn = 1.0 if ctab is None else float(cq.sign)
                    if min(_ref_value(rays, ctab, x, phi) for x in samples) < sgn * limit:
                        good = False
                if not good:
                    continue
                if relax and table is not None:
                    v = min(_ref_hull_value(rays, table, x, phi) for x in samples)
                elif table is not None or margin_obj:
                    v = min(_ref_value(rays, table, x, phi) for x in samples)
                else:
                    v = 0.0
                c = float(search.length[k])
                if cost is not None:
                    c *= float(np.mean([_ref_value(rays, cost, x, phi) for x in samples]))
                edges.append((u, w, v, c))
    n = cells.shape[0]
    out: list[list[tuple[int, float, float]]] = [[] for _ in range(n)]
    for u, w, v, c in edges:
        out[u].append((w, v, c))
    if obj.kind is Kind.BOTTLENECK:

        def reaches(level: float) -> bool:
            seen = {start}
            todo = deque([start])
            while todo:
                u = todo.popleft()
                if u == goal:
                    return True
                for w, v, _ in out[u]:
                    if v >= level and w not in seen:
                        seen.add(w)
                        todo.append(w)
            return False

        for level in sorted({e[2] for e in edges}, reverse=True):
            if reaches(level):
                return level
        return -math.inf
    dist = {start: 0.0}
    heap = [(0.0, start)]
    while heap:
        d, u = heapq.heappop(heap)
        if u == goal:
            return d
        if d > dist.get(u, math.inf):
            continue
        for w, _, c in out[u]:
            if d + c < dist.get(w, math.inf):
                dist[w] = d + c
                heapq.heappush(heap, (d + c, w))
    return math.inf


def route_points(search: AnyAngleSearch, route: AnyAngleRoute) -> Array:
    """The route's corners in degrees."""
    return search.grid.points_deg(search.region.cells[route.cells])
