"""The grid graph of one sheet: valid cells as nodes, grid moves as edges, and the
direction-aware mechanics of every move.

The valid cells (label 4) of one component are the nodes; the edges are moves to other
valid cells: the 8 neighbours, with ``connectivity=16`` also the 8 knight moves (2, 1),
(1, 2), ..., and with 32, 48 or 80 every primitive move (di, dj) (gcd 1) with
``max(|di|, |dj|)`` at most 3, 4 or 5 (:data:`MOVES`). A move is an edge only if every
cell its straight segment passes through is valid (:data:`PASSED_CELLS`, a supercover of
the segment on the cell grid: the cells whose interior it enters; a knight move's two
cells it passes between, none for the 8 neighbours, whose diagonals only touch corners).
The more directions, the closer the grid's direction-aware optimum comes to a path that
may move in any direction (the mode of motion, and with it mu_max, changes only across
the lines K_i d = 0, so narrow sectors of good directions need many moves). A move has
a joint-velocity direction (its step in degrees, ``(di * dtheta1, dj * dtheta2)``; cells
may be non-square), and the mode of motion depends on it, so every edge carries the
mechanics *for its own direction*: each path quantity is evaluated by the engine at both
end cells with the move's joint velocity, and an edge's value is the worse of its two
end values (an integrand's: their mean). Moving backwards reverses every sliding
direction, so the graph is directed. With ``direction="nominal"`` every move uses the
scene's nominal joint velocity instead, as the paper does.

Edge values are computed when an objective or a constraint first asks for them, from one
engine evaluation of every (cell, direction) pair shared by all of them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator, Mapping
from fractions import Fraction
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from dexplan.engine import DirectionalValues, Engine
from dexplan.maps import Grid, ValidRegion
from dexplan.mechanics import Sheet, unit_joint_velocity
from dexplan.planning.graph import Adjacency, RouteGraph, nan_edge_value
from dexplan.planning.objectives import PATH_QUANTITIES, edge_value_names, integrands

__all__ = [
    "DEFAULT_CONNECTIVITY",
    "KNIGHT_MOVES",
    "MOVES",
    "MOVES_8",
    "PASSED_CELLS",
    "GridGraph",
    "passed_cells",
    "primitive_moves",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: The 8 grid moves (di, dj) in (theta1 index, theta2 index), counter-clockwise from +theta1.
MOVES_8: Final = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))
#: The 8 knight moves that a 16-connected grid adds: they give the moves 16 directions
#: instead of 8, which matters because the mode of motion depends on the direction.
KNIGHT_MOVES: Final = ((2, 1), (1, 2), (-1, 2), (-2, 1), (-2, -1), (-1, -2), (1, -2), (2, -1))


def primitive_moves(reach: int) -> tuple[tuple[int, int], ...]:
    """The primitive grid moves (di, dj) (``gcd(|di|, |dj|) = 1``) with
    ``max(|di|, |dj|) == reach``, counter-clockwise from the +theta1 axis.

    Parameters
    ----------
    reach : int
        The moves' length in the maximum norm, >= 1.

    Returns
    -------
    tuple of (int, int)
        ``8 * phi(reach)`` moves (phi: Euler's totient): 8 for reach 1, 8 for 2 (the
        knight moves), 16 for 3, 16 for 4, 32 for 5.

    Examples
    --------
    >>> primitive_moves(2)[:3]
    ((2, 1), (1, 2), (-1, 2))
    """
    if reach < 1:
        raise ValueError(f"reach must be >= 1, got {reach!r}")
    found = [
        (di, dj)
        for di in range(-reach, reach + 1)
        for dj in range(-reach, reach + 1)
        if max(abs(di), abs(dj)) == reach and math.gcd(di, dj) == 1
    ]
    return tuple(sorted(found, key=lambda m: math.atan2(m[1], m[0]) % math.tau))


def passed_cells(di: int, dj: int) -> tuple[tuple[int, int], ...]:
    """The cells, other than its two ends, whose interior the straight segment from cell
    (0, 0) to cell (di, dj) enters (each cell a unit square around its grid point).

    This is the supercover of the segment on the cell grid without the cells it only
    touches at a corner: for a knight move (2, 1) the two cells (1, 0) and (1, 1) it
    passes between, for the diagonal (1, 1) none (as an 8-connected grid allows), for
    (3, 1) the cells (1, 0) and (2, 1) (it crosses the corner between them and (1, 1),
    (2, 0)). Exact (rational arithmetic).

    Parameters
    ----------
    di, dj : int
        The move, in grid indices.

    Returns
    -------
    tuple of (int, int)
        The cells' offsets from the start cell, in order along the segment.

    Examples
    --------
    >>> passed_cells(2, 1)
    ((1, 0), (1, 1))
    >>> passed_cells(1, 1)
    ()
    """
    # the segment t (di, dj), t in [0, 1], crosses a cell border where t di or t dj is
    # half an odd integer; between two such t it is inside one cell: the one around the
    # point at the middle
    ts = {Fraction(0), Fraction(1)}
    for d in (di, dj):
        if d:
            ts.update(Fraction(2 * k + 1, 2 * abs(d)) for k in range(abs(d)))
    knots = sorted(ts)
    out: list[tuple[int, int]] = []
    for a, b in itertools.pairwise(knots):
        t = (a + b) / 2
        c = (round(t * di), round(t * dj))  # never a half: t is off every border
        if c not in ((0, 0), (di, dj)) and c not in out:
            out.append(c)
    return tuple(out)


#: Moves of each supported connectivity: the 8 neighbours, then the primitive moves of
#: maximum-norm length 2 (the knight moves, 16), 3 (32), 4 (48) and 5 (80 directions).
MOVES: Final[Mapping[int, tuple[tuple[int, int], ...]]] = {
    8: MOVES_8,
    16: MOVES_8 + KNIGHT_MOVES,
    32: MOVES_8 + KNIGHT_MOVES + primitive_moves(3),
    48: MOVES_8 + KNIGHT_MOVES + primitive_moves(3) + primitive_moves(4),
    80: MOVES_8 + KNIGHT_MOVES + primitive_moves(3) + primitive_moves(4) + primitive_moves(5),
}
#: The cells each move passes through (:func:`passed_cells`), which must be valid too.
PASSED_CELLS: Final[Mapping[tuple[int, int], tuple[tuple[int, int], ...]]] = {
    m: passed_cells(*m) for m in MOVES[max(MOVES)]
}
#: Default connectivity of the grid graph: 32 directions. Measured on nine start-goal pairs
#: of the default scene at grid 401 (``bench/directions.py``): against 16 the ``mu`` plans
#: gain up to 3.4x (0.120 -> 0.412) and the ``margin`` plans 1-11 % on every pair, for
#: about 0.1 s per plan; 48 and 80 directions add at most 4 % more, for more time and
#: memory (at grid 2048 the plan's peak is 1.36 GB with 16, 1.72 with 32, 2.72 with 80).
DEFAULT_CONNECTIVITY: Final = 32


def _pad(connectivity: int) -> int:
    """Border of the padded grid: the longest move of ``connectivity`` (maximum norm)."""
    return max(max(abs(di), abs(dj)) for di, dj in MOVES[connectivity])


class _EdgeValues(Mapping[str, Array]):
    """The edge values of a grid graph, each computed on first access (NaN: the worst
    value), read-only, from one engine evaluation of every (node, direction) pair.

    It holds the edges' arrays, not the graph (the graph holds it: no reference cycle, so
    a plan's graph is freed as soon as the plan is done, not at the next garbage
    collection).
    """

    def __init__(
        self,
        engine: Engine,
        theta: Array,
        directions: Array,
        *,
        sheet: Sheet,
        workers: int | None,
        src: IntArray,
        dst: IntArray,
        col: IntArray,
    ) -> None:
        self._engine, self._sheet, self._workers = engine, sheet, workers
        self._theta, self._directions = theta, directions
        self._src, self._dst, self._col = src, dst, col
        self._names = edge_value_names()
        self._done: dict[str, Array] = {}
        self._node_values: DirectionalValues | None = None
        self._dir_ends: tuple[IntArray, IntArray] | None = None
        self._slot_ends: tuple[IntArray, IntArray] | None = None
        self._scratch: Array | None = None

    def __getitem__(self, name: str) -> Array:
        if name not in self._done:
            if name not in self._names:
                raise KeyError(name)
            a = np.asarray(self._compute(name), dtype=np.float64)  # a new array: ours
            nan = np.isnan(a)
            if nan.any():
                a[nan] = nan_edge_value(name)
            a.setflags(write=False)
            self._done[name] = a
        return self._done[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    @property
    def node_values(self) -> DirectionalValues:
        """The engine's values of every (node, direction): one evaluation per pattern."""
        if self._node_values is None:
            self._node_values = self._engine.directional(
                self._theta, self._directions, sheet=self._sheet, workers=self._workers
            )
        return self._node_values

    def _dir_index(self) -> tuple[IntArray, IntArray]:
        """Per edge, flat indices ``p * m + d`` at its two ends into (n, m) per-direction
        arrays of :attr:`node_values` (computed once per graph, when first needed)."""
        if self._dir_ends is None:
            m = self.node_values.slot.shape[1]
            ends = []
            for p in (self._src, self._dst):
                idx = p * m
                idx += self._col
                ends.append(idx)
            self._dir_ends = (ends[0], ends[1])
        return self._dir_ends

    def _slot_index(self) -> tuple[IntArray, IntArray]:
        """Per edge, flat indices ``p * S + slot`` at its two ends into (n, S) per-slot
        arrays of :attr:`node_values` (computed once per graph: every quantity but the
        margin reads them). Fresh memory is slow to touch, so each end is built in one
        buffer and the planner's graph holds only these two index arrays (and, for the
        margin, the two of :meth:`_dir_index`)."""
        if self._slot_ends is None:
            v = self.node_values
            m, n_slots = v.slot.shape[1], v.mu_max.shape[1]
            slot = v.slot.ravel()
            ends = []
            for p in (self._src, self._dst):
                idx = p * m
                idx += self._col
                s = slot.take(idx)  # int8; -1 only where per_direction is used instead
                np.multiply(p, n_slots, out=idx)
                idx += s
                ends.append(idx)
            self._slot_ends = (ends[0], ends[1])
        return self._slot_ends

    def _end_values(self, of: Callable[[Any], Array], directional: bool) -> tuple[Array, Array]:
        """A per-point value (``of`` the node values: (n, m) if ``directional``, else
        (n, S)) at the two ends of every edge, for the edge's direction. The second array
        is a scratch buffer of the graph, valid until the next call."""
        v = self.node_values
        if self._scratch is None:
            self._scratch = np.empty(self._src.size)
        with np.errstate(all="ignore"):  # unused slots hold no values
            if directional or (v.extra is not None and v.extra_points.size):
                # per direction (some directions have no slot: their values apart)
                per = np.asarray(of(v)) if directional else v.per_direction(of)
                i_src, i_dst = self._dir_index()
            else:
                per = np.asarray(of(v))
                i_src, i_dst = self._slot_index()
            flat = np.ascontiguousarray(per, dtype=np.float64).ravel()
        return flat.take(i_src), flat.take(i_dst, out=self._scratch)

    def _compute(self, name: str) -> Array:
        """The edge values ``name``: a path quantity's worse end value, an integrand's mean."""
        fs = integrands()
        if name in fs:
            a, b = self._end_values(fs[name].of, False)
            with np.errstate(invalid="ignore"):
                a += b
                a *= 0.5
            return a
        q = PATH_QUANTITIES[name]
        a, b = self._end_values(q.of, q.directional)
        return np.asarray(q.worse(a, b, out=a))


class GridGraph:
    """The graph of the valid cells of one component of a sheet (see the module docs).

    Attributes
    ----------
    cells : int (n, 2) grid indices of the nodes (row-major)
    s_node, g_node : int node numbers of the start and goal cells
    graph : RouteGraph (edge values lazy)
    adj : Adjacency
    """

    def __init__(
        self,
        engine: Engine,
        region: ValidRegion,
        grid: Grid,
        *,
        sheet: Sheet,
        start: int,
        goal: int,
        connectivity: int,
        direction: str,
        workers: int | None = None,
    ) -> None:
        """``start``, ``goal``: indices into ``region.cells``, in one component."""
        comp = region.component_of_cell
        keep = comp == comp[start]
        new_id = np.cumsum(keep) - 1
        self.cells: IntArray = region.cells[keep]
        self.s_node, self.g_node = int(new_id[start]), int(new_id[goal])
        src, dst, dirs = self._edges(region, keep, new_id, connectivity)
        moves = np.array(MOVES[connectivity], dtype=np.float64) * grid.step  # (m, 2) degrees
        move_len = np.hypot(moves[:, 0], moves[:, 1])
        if direction == "move":
            directions = moves / move_len[:, None]
            col = dirs
        else:
            directions = unit_joint_velocity(engine.scene, None)[None, :]
            col = np.zeros_like(dirs)
        length = move_len[dirs]
        for a in (length, src, dst, col):
            a.setflags(write=False)
        self._values = _EdgeValues(
            engine,
            np.radians(grid.points_deg(self.cells)),
            directions,
            sheet=sheet,
            workers=workers,
            src=src,
            dst=dst,
            col=col,  # the direction of each edge's move (a column of the node values)
        )
        self.graph = RouteGraph(int(self.cells.shape[0]), src, dst, length, self._values)
        self.adj = Adjacency(self.graph)

    @property
    def node_values(self) -> DirectionalValues:
        """The engine's values of every (node, direction): one evaluation per pattern."""
        return self._values.node_values

    def theta_deg(self, grid: Grid, nodes: IntArray) -> Array:
        """Joint angles (degrees) of nodes."""
        return grid.points_deg(self.cells[nodes])

    @staticmethod
    def _edges(
        region: ValidRegion, keep: NDArray[np.bool_], new_id: IntArray, connectivity: int
    ) -> tuple[IntArray, IntArray, IntArray]:
        """The moves between the kept valid cells (node numbers ``new_id``), sorted by
        (src, dst): (src, dst, index of the move in MOVES[connectivity])."""
        pad = _pad(connectivity)
        ids, valid = region.padded_ids(pad)
        width = region.valid.shape[1] + 2 * pad
        cells = region.cells[keep]
        base = (cells[:, 0] + pad) * width + (cells[:, 1] + pad)
        moves_i = MOVES[connectivity]
        # moves in lexicographic (di, dj) order: then, as node numbers follow the row-major
        # order of the cells, every cell's targets come out in increasing node order
        order = sorted(range(len(moves_i)), key=lambda d: moves_i[d])
        targets = np.empty((base.size, len(order)), dtype=np.int64)
        for c, d in enumerate(order):  # a loop over the moves
            di, dj = moves_i[d]
            t = ids.take(base + (di * width + dj))  # -1: not a valid cell
            ok = t >= 0
            t = np.where(ok, t, 0)
            ok &= keep.take(t)  # the same component
            # every cell the move's segment passes through must be valid as well (a
            # knight move: the two it passes between)
            for hi, hj in PASSED_CELLS[(di, dj)]:
                ok &= valid.take(base + (hi * width + hj))
            targets[:, c] = np.where(ok, new_id.take(t), -1)
        has = targets >= 0
        src, c_idx = np.nonzero(has)  # strided views of one (E, 2) array
        return (
            np.ascontiguousarray(src, dtype=np.int64),
            targets[has],
            np.asarray(order, dtype=np.int64).take(c_idx),
        )
