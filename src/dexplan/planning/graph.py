"""The exact graph core: directed graphs of moves with values per edge, and exact optima.

Sum objectives are solved by Dijkstra (scipy.sparse.csgraph); bottleneck objectives by
the exact bottleneck value (bisection over the sorted distinct edge values, each step a
breadth-first reachability test), then the shortest route among the edges at least that
good (the lexicographic optimum: best bottleneck, then shortest).

Examples
--------
>>> g = route_graph(3, [0, 1, 0], [1, 2, 2], length=[1, 1, 3], mu_max=[0.5, 0.4, 0.1])
>>> best_route(g, "mu", 0, 2).nodes.tolist(), best_route(g, "length", 0, 2).value
([0, 1, 2], 2.0)
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan._arrays import read_only_view
from dexplan.errors import ConfigurationError, NoPathError
from dexplan.planning.objectives import (
    Kind,
    Objective,
    edge_value_names,
    integrands,
    objective,
    path_quantity,
)

__all__ = [
    "Adjacency",
    "Route",
    "RouteGraph",
    "best_bottleneck",
    "best_route",
    "nan_edge_value",
    "reachable",
    "route_graph",
    "route_value",
    "shortest_route",
    "solve_route",
    "sorted_graph",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]


def _frozen_contiguous(a: NDArray[Any]) -> NDArray[Any]:
    return read_only_view(np.ascontiguousarray(a))


def nan_edge_value(name: str) -> float:
    """What a NaN edge value of ``name`` counts as: the worst possible."""
    if name in ("length", *integrands()):
        return np.inf
    return path_quantity(name).nan_value


@dataclass(frozen=True, eq=False)
class RouteGraph:
    """A directed graph of moves with values per edge (edges sorted by (src, dst)).

    Attributes
    ----------
    n_nodes : int
    src, dst : int arrays (E,)
        Edge ends; no parallel edges, no self loops.
    length : (E,) edge length (degrees in joint space)
    values : mapping of name to (E,) arrays
        Per edge, for each path quantity the worse of its two end values and for each
        integrand the mean of them; also readable as attributes (``graph.mu_max``).
    """

    n_nodes: int
    src: IntArray
    dst: IntArray
    length: Array
    values: Mapping[str, Array]

    def __getattr__(self, name: str) -> Array:
        values = self.__dict__.get("values", {})
        if name in values:
            return values[name]
        raise AttributeError(name)

    @property
    def n_edges(self) -> int:
        """Number of (directed) edges."""
        return int(self.src.size)

    def value(self, name: str) -> Array:
        """The edge values ``name`` ("length" included)."""
        return self.length if name == "length" else self.values[name]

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


def sorted_graph(
    n: int, src: IntArray, dst: IntArray, length: Array, values: Mapping[str, Array]
) -> RouteGraph:
    """A :class:`RouteGraph` of edges already sorted by (src, dst) and checked, taking
    ownership of the (fresh, contiguous) arrays: NaN values become the worst ones."""
    cols = {}
    for name, a in {"length": length, **values}.items():
        nan = np.isnan(a)
        cols[name] = _frozen_contiguous(np.where(nan, nan_edge_value(name), a) if nan.any() else a)
    length_c = cols.pop("length")
    return RouteGraph(n, _frozen_contiguous(src), _frozen_contiguous(dst), length_c, cols)


def route_graph(
    n_nodes: int, src: ArrayLike, dst: ArrayLike, *, length: ArrayLike, **values: ArrayLike
) -> RouteGraph:
    """Build a :class:`RouteGraph` from edge arrays (any order).

    ``values`` are edge values by name (:func:`~dexplan.planning.objectives.edge_value_names`);
    missing ones are zeros. NaN values count as the worst possible (-inf for maximised,
    +inf for minimised ones).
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
    known = edge_value_names()
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ConfigurationError(
            f"unknown edge values {', '.join(unknown)} (known: {', '.join(known)})"
        )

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
    cols = {name: col(values.get(name)) for name in known}
    if order is None:  # sorted already: copy once, so that the graph owns its arrays
        return sorted_graph(
            n, s.copy(), d.copy(), length_a.copy(), {k: v.copy() for k, v in cols.items()}
        )
    return sorted_graph(
        n, s[order], d[order], length_a[order], {k: v[order] for k, v in cols.items()}
    )


@dataclass(frozen=True)
class Route:
    """An optimal route: node sequence, edge sequence and objective value.

    ``value`` is the objective over the route's edges: the sum for sum objectives, the
    worst edge value for bottleneck objectives (the empty route of one node: 0 for sums,
    the best possible value for bottlenecks).
    """

    nodes: IntArray
    edges: IntArray
    value: float


class Adjacency:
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


def reachable(adj: Adjacency, mask: NDArray[np.bool_], start: int, goal: int) -> bool:
    """Whether ``goal`` can be reached from ``start`` on the masked edges."""
    return start == goal or adj.reaches(mask, start, goal)


def best_bottleneck(
    adj: Adjacency, key: Array, mask: NDArray[np.bool_], start: int, goal: int
) -> float:
    """Largest t such that goal is reachable from start on the masked edges with key >= t.

    Exact: bisection over the sorted distinct key values of the masked edges, each step a
    breadth-first reachability test. The caller guarantees reachability at -inf.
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
        if reachable(adj, mask & (key >= cand[mid]), start, goal):
            lo = mid
        else:
            hi = mid - 1
    return float(cand[lo])


def shortest_route(
    adj: Adjacency, mask: NDArray[np.bool_], weights: Array, start: int, goal: int
) -> IntArray:
    """The nodes of a shortest route on the masked edges (Dijkstra)."""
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


def _weights(graph: RouteGraph, obj: Objective) -> Array:
    if obj.integrand is None:
        return graph.length
    return graph.length * graph.value(obj.integrand.name)


def route_value(graph: RouteGraph, obj: str | Objective, edges: IntArray) -> float:
    """The objective's value over a sequence of edges (see :class:`Route`)."""
    o = objective(obj)
    if o.kind is Kind.SUM:
        return float(_weights(graph, o)[edges].sum())
    assert o.quantity is not None
    vals = graph.value(o.quantity.name)[edges]
    if o.quantity.sign > 0:
        return float(vals.min(initial=np.inf))
    return float(vals.max(initial=-np.inf))


def solve_route(
    adj: Adjacency,
    obj: str | Objective,
    start: int,
    goal: int,
    allowed: NDArray[np.bool_],
    *,
    cap: float = np.inf,
) -> Route:
    """:func:`best_route` on the graph of ``adj`` (edges ``allowed``, checked).

    ``cap`` (bottleneck objectives; the maximised form ``sign * value``): a bound on the
    value of the whole path set from outside the graph, e.g. by straight pieces joining
    the route to off-grid ends. No route can make the path better than it, so a route
    whose bottleneck is at least ``cap`` is as good as the best one and the shortest of
    those is returned (the lexicographic optimum of the whole path).
    """
    graph = adj.graph
    o = objective(obj)
    if start == goal:
        nodes = np.array([start], dtype=np.int64)
        edges = np.zeros(0, dtype=np.int64)
        return Route(nodes, edges, route_value(graph, o, edges))
    mask = allowed
    weights = _weights(graph, o)
    if o.integrand is not None:
        mask = mask & np.isfinite(weights)
        if not reachable(adj, mask, start, goal):
            raise NoPathError(
                f"node {goal} is not reachable from node {start} without passing through a "
                f"configuration where {o.integrand.label} is infinite"
            )
    else:
        if not reachable(adj, mask, start, goal):
            raise NoPathError(f"node {goal} is not reachable from node {start}")
        if o.kind is Kind.BOTTLENECK:
            assert o.quantity is not None
            key = o.quantity.sign * graph.value(o.quantity.name)
            if cap < np.inf and reachable(adj, mask & (key >= cap), start, goal):
                best = cap  # the best bottleneck is at least the cap: no need to find it
            else:
                best = best_bottleneck(adj, key, mask, start, goal)
            mask = mask & (key >= best)
            weights = graph.length
    nodes = shortest_route(adj, mask, weights, start, goal)
    edges = graph.edge_ids(nodes)
    return Route(nodes, edges, route_value(graph, o, edges))


def best_route(
    graph: RouteGraph,
    obj: str | Objective,
    start: int,
    goal: int,
    *,
    allowed: NDArray[np.bool_] | None = None,
) -> Route:
    """The exact optimum of an objective from node ``start`` to node ``goal``.

    Parameters
    ----------
    graph : RouteGraph
    obj : objective name or :class:`~dexplan.planning.objectives.Objective`
    start, goal : int
        Node numbers.
    allowed : bool array (E,), optional
        Edges that may be used (default: all).

    Raises
    ------
    NoPathError
        If goal cannot be reached on the allowed edges (for a sum objective with an
        integrand: without an edge where the integrand is infinite, e.g. 1/mu_max at
        mu_max = 0).
    """
    o = objective(obj)
    n = graph.n_nodes
    for name, v in (("start", start), ("goal", goal)):
        if not 0 <= int(v) < n:
            raise ConfigurationError(f"{name} node must be in [0, {n}), got {v}")
    mask = np.ones(graph.n_edges, dtype=bool) if allowed is None else np.asarray(allowed, bool)
    if mask.shape != (graph.n_edges,):
        raise ConfigurationError(f"allowed must have one entry per edge ({graph.n_edges})")
    return solve_route(Adjacency(graph), o, int(start), int(goal), mask)
