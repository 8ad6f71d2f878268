"""Dense checks of paths and of straight pieces: what every returned plan passes.

A :class:`PathChecker` knows a plan's engine, sheet, grid, constraints and sampling
density. :meth:`~PathChecker.verify` checks a polyline's labels densely (``samples`` per
grid step); :meth:`~PathChecker.pieces_ok` answers, for a batch of straight pieces at once,
whether each may replace part of a path (valid everywhere, every constraint met for its
own direction, the objective not worse); :meth:`~PathChecker.piece_values` gives each
piece's bottleneck; :meth:`~PathChecker.joins_ok` checks the pieces that join off-grid
ends to the grid. Every piece's answer depends on its own ends and sub-steps only, so a
batch answers exactly as one call per piece would.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Final

import numpy as np
from numpy.typing import NDArray

from dexplan.engine import Engine, PointValues
from dexplan.maps import Grid, ValidRegion
from dexplan.mechanics import VALID, Sheet
from dexplan.planning.objectives import Kind, Objective, constraint

__all__ = [
    "DEFAULT_SAMPLES_PER_STEP",
    "SHORTCUT_ROUNDING",
    "PathChecker",
    "piece_points",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Default number of dense verification samples per grid step (at least 10).
DEFAULT_SAMPLES_PER_STEP: Final = 10

#: A straight piece is cut into ceil(length / grid step) sub-steps; this relative slack
#: keeps a piece exactly one grid step long (e.g. an axis move) from being cut in two by
#: rounding of its length.
SHORTCUT_ROUNDING: Final = 1e-9


def piece_points(a: Array, d: Array, per: IntArray) -> tuple[IntArray, IntArray, Array, Array]:
    """Points a[p] + (q / per[p]) d[p], q = 0 .. per[p], of m straight pieces, in order:
    the piece of each point, the index of each piece's first point, each point's q / per
    and the points."""
    m = a.shape[0]
    piece = np.repeat(np.arange(m), per + 1)
    first = np.concatenate([[0], np.cumsum(per + 1)[:-1]])
    t = (np.arange(piece.size) - first[piece]) / per[piece]
    return piece, first, t, a[piece] + t[:, None] * d[piece]


class PathChecker:
    """The checks of one planning problem (see the module docs)."""

    def __init__(
        self,
        engine: Engine,
        *,
        sheet: Sheet,
        grid: Grid,
        region: ValidRegion,
        samples: int,
        direction: str,
        constraints: Mapping[str, float],
    ) -> None:
        self.engine = engine
        self.sheet = sheet
        self.grid = grid
        self.step = grid.step
        self.region = region
        self.samples = samples
        self.direction = direction
        self.constraints = dict(constraints)

    # -- geometry of pieces -----------------------------------------------------

    def substeps(self, length: Array) -> IntArray:
        """Sub-steps of straight pieces of these lengths (degrees): ceil(length / grid step),
        at least 1 (the waypoints of :meth:`piece`)."""
        h = float(self.step.min())
        return np.maximum(1, np.ceil(length / h * (1.0 - SHORTCUT_ROUNDING))).astype(np.int64)

    def piece(self, a: Array, b: Array) -> Array:
        """Waypoints of the straight piece a -> b, at most one grid step apart."""
        h = float(self.step.min())
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / h * (1.0 - SHORTCUT_ROUNDING)))
        return np.asarray(a + (np.arange(n + 1) / n)[:, None] * (b - a))

    def on_valid_cells(self, pts: Array) -> NDArray[np.bool_]:
        """Cheap pre-check, shape pts.shape[:-1]: the point's nearest grid cell is valid or
        next to a valid one (so that points just inside the region's edge pass)."""
        near = self.region.near_valid_padded  # a border of False cells all round
        n1, n2 = self.grid.shape
        idx = self.grid.nearest_index(pts)
        # off the grid: onto the border
        i = np.clip(idx[..., 0], -1, n1)
        j = np.clip(idx[..., 1], -1, n2)
        return np.asarray(near.take((i + 1) * (n2 + 2) + (j + 1)))

    # -- the dense check --------------------------------------------------------

    def verify(self, th: Array) -> tuple[int, NDArray[np.bool_], NDArray[np.bool_]]:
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

    # -- mechanics along pieces ---------------------------------------------------

    def _analyse(self, pts: Array, d: Array) -> PointValues:
        """The engine at points (degrees) for the directions ``d`` (degrees, per point)."""
        w = np.radians(d) if self.direction == "move" else None
        return self.engine.analyse(np.radians(pts), w, self.sheet)

    def meets_constraints(self, r: PointValues) -> NDArray[np.bool_]:
        """Per point: every constraint holds."""
        ok = np.ones(np.shape(r.mu_max), dtype=bool)
        for name, limit in self.constraints.items():
            c = constraint(name)
            ok &= c.holds(c.quantity.at(r), limit)
        return ok

    def segment_costs(self, obj: Objective, th: Array) -> Array:
        """Per segment of a polyline: its integral of the objective's integrand
        (trapezoid, own direction)."""
        assert obj.integrand is not None
        a, b = th[:-1], th[1:]
        w = np.radians(b - a) if self.direction == "move" else None
        ends = self.engine.analyse(
            np.radians(np.stack([a, b])), None if w is None else np.stack([w, w]), self.sheet
        )
        with np.errstate(divide="ignore"):
            f = np.asarray(obj.integrand.of(ends))
        return np.asarray(np.hypot(*(b - a).T) * 0.5 * (f[0] + f[1]))

    @staticmethod
    def _integrals(
        obj: Objective, r: PointValues, piece: IntArray, n: IntArray, length: Array, m: int
    ) -> Array:
        """Per piece (m; inf where not evaluated): the trapezoid integral of the integrand
        over its n + 1 waypoints (``r`` at the evaluated pieces' waypoints, in order),
        summed as NumPy sums the rows of an array (pieces of one length in one block)."""
        assert obj.integrand is not None
        out = np.full(m, np.inf)
        if piece.size == 0:
            return out
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.asarray(obj.integrand.of(r))
            starts = np.flatnonzero(np.concatenate([[True], piece[1:] != piece[:-1]]))
            pieces = piece[starts]
            for per in np.unique(n[pieces]):  # a loop over the distinct sub-step counts
                sel = n[pieces] == per
                idx = starts[sel][:, None] + np.arange(per + 1)
                v = f[idx]
                out[pieces[sel]] = (
                    length[pieces[sel]] / per * 0.5 * (v[:, :-1] + v[:, 1:]).sum(axis=1)
                )
        return out

    def pieces_ok(
        self,
        obj: Objective,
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
        (bottleneck) or ``old_cost[p]`` (the replaced part's integral, sum objectives with
        an integrand).

        Piece p is cut into ``substeps[p]`` equal sub-steps (default: its own,
        :meth:`substeps`): its waypoints, where the mechanics are evaluated, and
        ``samples`` dense points per sub-step. One batched evaluation, cheapest tests
        first; ``labels=False`` leaves out the dense label check (the caller checks
        densely itself).
        """
        m = a.shape[0]
        d = b - a
        length = np.hypot(*d.T)
        n = self.substeps(length) if substeps is None else np.asarray(substeps, np.int64)

        def all_of(good: NDArray[np.bool_], piece: IntArray) -> NDArray[np.bool_]:
            """Per piece: every one of its points is good."""
            return np.asarray(np.bincount(piece[~good], minlength=m) == 0)

        dense_piece, _, _, dense = piece_points(a, d, n * self.samples)
        ok = all_of(self.on_valid_cells(dense), dense_piece)
        if not ok.any():
            return ok
        if obj.kind is Kind.BOTTLENECK or obj.integrand is not None or self.constraints:
            piece, _, _, pts = piece_points(a, d, n)
            sel = ok[piece]
            piece, pts = piece[sel], pts[sel]
            r = self._analyse(pts, d[piece])
            ok = ok & all_of(self.meets_constraints(r), piece)
            if obj.kind is Kind.BOTTLENECK:
                q = obj.quantity
                assert q is not None
                ok = ok & all_of(q.sign * q.at(r) >= q.sign * bound, piece)
            elif obj.integrand is not None:
                ok = ok & (self._integrals(obj, r, piece, n, length, m) <= old_cost)
            if not ok.any():
                return ok
        if not labels:
            return ok
        sel = ok[dense_piece]
        lab = self.engine.labels(np.radians(dense[sel]), self.sheet)
        return ok & all_of(lab == VALID, dense_piece[sel])

    def joins_ok(self, a: Array, b: Array) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """For m straight pieces a[p] -> b[p] (degrees, (m, 2)) that join an off-grid end
        of a plan to a grid cell: per piece, whether it is valid everywhere (``samples``
        dense label checks per sub-step of :meth:`substeps`, no grid pre-check: an end
        may lie where the grid has no valid cell) and whether every constraint holds at
        its waypoints for the piece's own direction of motion. A zero-length piece is
        both (there is nothing to join)."""
        m = a.shape[0]
        d = b - a
        length = np.hypot(*d.T)
        moving = length > 0.0
        valid = np.ones(m, dtype=bool)
        meets = np.ones(m, dtype=bool)
        if not moving.any():
            return valid, meets
        am, dm = a[moving], d[moving]
        n = self.substeps(length[moving])
        dense_piece, _, _, dense = piece_points(am, dm, n * self.samples)
        lab = self.engine.labels(np.radians(dense), self.sheet)
        bad = np.bincount(dense_piece[lab != VALID], minlength=am.shape[0]) > 0
        valid[moving] = ~bad
        if self.constraints:
            piece, _, _, pts = piece_points(am, dm, n)
            r = self._analyse(pts, dm[piece])
            miss = np.bincount(piece[~self.meets_constraints(r)], minlength=am.shape[0]) > 0
            meets[moving] = ~miss
        return valid, meets

    def piece_values(
        self, obj: Objective, a: Array, b: Array, *, grid_check: bool = True
    ) -> tuple[Array, Array]:
        """For m straight pieces a[p] -> b[p] (degrees, (m, 2)), cut into sub-steps as
        :meth:`pieces_ok` cuts them: the objective's bottleneck over each piece's
        waypoints in the maximised form ``sign * value`` (-inf where a waypoint is not
        valid or misses a constraint, or with ``grid_check`` is not on or next to a valid
        grid cell; no dense check), and where on the piece (0-1) it is reached."""
        q = obj.quantity
        assert q is not None
        d = b - a
        length = np.hypot(*d.T)
        piece, first, t, pts = piece_points(a, d, self.substeps(length))
        empty = length == 0.0  # no direction: not a piece a path may take
        d_move = np.where(empty[:, None], 1.0, d)
        r = self._analyse(pts, d_move[piece])
        good = (r.label == VALID) & ~empty[piece]
        if grid_check:
            good &= self.on_valid_cells(pts)
        good &= self.meets_constraints(r)
        v = np.where(good, np.nan_to_num(q.sign * q.at(r), nan=-np.inf), -np.inf)
        order = np.lexsort((v, piece))  # per piece, its smallest value first
        lowest = order[first]
        return np.asarray(v[lowest]), np.asarray(t[lowest])
