"""Straightening and refinement of a verified grid path (``smooth=True``).

:func:`shortcut` shortens a path with straight pieces of any direction (greedy: the goal
if it is reachable in a straight line, else from each kept waypoint the farthest waypoint
found by galloping and bisection); a piece is taken only where
:meth:`~dexplan.planning.verification.PathChecker.pieces_ok` says it keeps the path valid,
keeps every constraint and does not worsen the objective.

:func:`refine` then raises a bottleneck path's value off the grid: the corners next to
its bottleneck are moved, or a corner added at it, by steps of :data:`REFINE_FIRST_STEP`
grid steps, halved when no move helps, down to :data:`REFINE_LAST_STEP` grid steps
(off the grid's 16 directions and cell centres the bottleneck of a direction-aware path
can still rise: on the default scene's mu plan, grid 401, 0.3887 -> 0.389x). A move is
kept only when it raises the bottleneck by more than :data:`REFINE_GAIN` (relative) and
its pieces pass the same checks as a shortcut.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

import numpy as np
from numpy.typing import NDArray

from dexplan.planning.measures import PathMeasures, measure_path
from dexplan.planning.objectives import Objective
from dexplan.planning.verification import PathChecker

__all__ = [
    "REFINE_FIRST_STEP",
    "REFINE_GAIN",
    "REFINE_LAST_STEP",
    "REFINE_MAX_ROUNDS",
    "SHORTCUT_LOOKAHEAD",
    "SHORTCUT_PASSES",
    "SHORTCUT_PREFETCH_DEPTH",
    "SHORTCUT_PREFETCH_STEPS",
    "refine",
    "shortcut",
]

Array = NDArray[np.float64]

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

#: Refinement steps: from this many grid steps ...
REFINE_FIRST_STEP: Final = 1.0
#: ... halved down to this many.
REFINE_LAST_STEP: Final = 1.0 / 64
#: A move is kept only when it raises the bottleneck by more than this (relative).
REFINE_GAIN: Final = 1e-9
#: Bound on the refinement's rounds (each evaluates up to 24 candidate moves in one batch).
REFINE_MAX_ROUNDS: Final = 120


def _bisection(lo: int, hi: int, depth: int) -> list[int]:
    """The candidates bisection of (lo, hi] tests in its next ``depth`` steps."""
    if depth == 0 or lo >= hi:
        return []
    mid = (lo + hi + 1) // 2
    return [mid, *_bisection(mid, hi, depth - 1), *_bisection(lo, mid - 1, depth - 1)]


class _Reach:
    """The pieces from one waypoint ``i``: answers tested in batches, remembered."""

    def __init__(
        self, checker: PathChecker, obj: Objective, th: Array, bound: float, cost: Array
    ) -> None:
        self.checker, self.obj, self.th, self.bound, self.cost = checker, obj, th, bound, cost
        self.h = float(checker.step.min())
        self.i = 0
        self.known: dict[int, bool] = {}

    def steps(self, j: int) -> float:
        """Length of the piece to waypoint ``j`` in grid steps."""
        return float(np.hypot(*(self.th[j] - self.th[self.i]))) / self.h

    def test(self, js: Sequence[int]) -> None:
        """Test the pieces to ``js`` (those not known yet) in one batch."""
        new = [j for j in dict.fromkeys(js) if j not in self.known]
        jj = np.asarray(new, dtype=np.int64)
        th, i = self.th, self.i
        good = self.checker.pieces_ok(
            self.obj, th[np.full(jj.size, i)], th[jj], self.bound, self.cost[jj] - self.cost[i]
        )
        self.known.update(zip(new, good.tolist(), strict=True))

    def within_budget(self, js: list[int]) -> list[int]:
        """The first of ``js`` and as many more as SHORTCUT_PREFETCH_STEPS allows."""
        out: list[int] = []
        total = 0.0
        for j in js:
            total += self.steps(j)
            if out and total > SHORTCUT_PREFETCH_STEPS:
                break
            out.append(j)
        return out

    def ok(self, j: int, lo: int, hi: int, gallop: bool) -> bool:
        """Whether the piece to ``j`` may be taken (searching (lo, hi]); on first need,
        the pieces the search may test next are tested with it."""
        if j not in self.known:
            if gallop:  # the rest of the gallop, then the first bisection it would need
                chain, c = [], lo
                while c < hi:
                    c = min(self.i + 2 * (c - self.i), hi)
                    chain.append(c)
                js = [*chain, *_bisection(lo, chain[0] - 1, SHORTCUT_PREFETCH_DEPTH)]
            else:
                js = _bisection(lo, hi, SHORTCUT_PREFETCH_DEPTH)
            self.test(self.within_budget([j, *js]))
        return self.known[j]

    def farthest(self, lo: int, hi: int) -> int:
        """The farthest waypoint in [lo, hi] reachable by one piece (lo is): gallop
        (double the reach), then bisect."""
        i = self.i
        while lo < hi:
            cand = min(i + 2 * (lo - i), hi)
            if self.ok(cand, lo, hi, gallop=True):
                lo = cand
                continue
            hi = cand - 1
            while lo < hi:
                mid = (lo + hi + 1) // 2
                if self.ok(mid, lo, hi, gallop=False):
                    lo = mid
                else:
                    hi = mid - 1
        return lo


def _lookahead(
    checker: PathChecker, obj: Objective, th: Array, bound: float, cost: Array, look: int
) -> NDArray[np.int64]:
    """How far each waypoint reaches within ``look`` waypoints: the pieces that skip up to
    that many waypoints, all with the sub-steps of the longest of them, tested farthest
    first, each shorter one only where no longer one was good."""
    k = th.shape[0]
    reach = np.ones(k, dtype=np.int64)
    if look < 2:
        return reach
    ii = np.concatenate([np.arange(k - m) for m in range(2, look + 1)])
    jj = np.concatenate([np.arange(m, k) for m in range(2, look + 1)])
    n = checker.substeps(np.hypot(*(th[jj] - th[ii]).T).max(keepdims=True))
    for m in range(look, 1, -1):  # a loop over the 2-4 lengths
        i_m = np.flatnonzero(reach[: k - m] == 1)
        if i_m.size == 0:
            continue
        good = checker.pieces_ok(
            obj, th[i_m], th[i_m + m], bound, cost[i_m + m] - cost[i_m],
            substeps=np.broadcast_to(n, i_m.shape),
        )  # fmt: skip
        reach[i_m[good]] = m
    return reach


def shortcut(checker: PathChecker, obj: Objective, th: Array, bound: float) -> Array:
    """Shorten a verified polyline with straight pieces that keep it valid, keep every
    constraint and do not worsen the objective (see the module docs; the caller verifies
    the result again).

    The pieces the search may test next (the rest of the gallop, a few levels of the
    bisection) are tested together in one batched call when one is first needed: every
    answer is that of the piece alone, so the search takes the same steps.
    """
    k = th.shape[0]
    cost = np.zeros(k)
    if obj.integrand is not None:
        cost[1:] = np.cumsum(checker.segment_costs(obj, th))
    reach = _Reach(checker, obj, th, bound, cost)
    reach.test([k - 1])
    if reach.known[k - 1]:  # the straight segment from start to goal
        return checker.piece(th[0], th[-1])
    look = min(SHORTCUT_LOOKAHEAD, k - 1)
    near = _lookahead(checker, obj, th, bound, cost, look)
    pieces = [th[:1]]
    i = 0
    while i < k - 1:  # a loop over the pieces of the shortened path
        reach.i = i
        lo = i + int(near[i])
        if near[i] == look and lo < k - 1:
            lo = reach.farthest(lo, k - 1)
        pieces.append(th[i + 1 : i + 2] if lo == i + 1 else checker.piece(th[i], th[lo])[1:])
        i = lo
        reach.known.clear()
    return np.concatenate(pieces, axis=0)


def _corners(th: Array) -> NDArray[np.int64]:
    """Indices of a polyline's corners (where its direction changes), ends included."""
    seg = np.diff(th, axis=0)
    u = seg / np.hypot(*seg.T)[:, None]
    cross = np.abs(u[1:, 0] * u[:-1, 1] - u[1:, 1] * u[:-1, 0])
    bend = (cross > 1e-12) | ((u[1:] * u[:-1]).sum(axis=1) < 0.0)
    return np.flatnonzero(np.concatenate([[True], bend, [True]]))


def _candidates(
    corners: Array, b: int, tb: float, h: float, dirs: Array
) -> list[tuple[int, int, Array]]:
    """Moves around bottleneck piece ``b`` (reached at ``tb`` along it): each replaces
    corners first .. first + span - 1 by its 3 points."""
    cands: list[tuple[int, int, Array]] = []
    for j in (b, b + 1):
        if 0 < j < corners.shape[0] - 1:
            c0, c1, c2 = corners[j - 1], corners[j], corners[j + 1]
            cands += [(j - 1, 3, np.stack([c0, c1 + h * dv, c2])) for dv in dirs]
    if 0.0 < tb < 1.0:
        c0, c2 = corners[b], corners[b + 1]
        p = c0 + tb * (c2 - c0)
        cands += [(b, 2, np.stack([c0, p + h * dv, c2])) for dv in dirs]
    return cands


def refine(checker: PathChecker, obj: Objective, th: Array) -> tuple[Array, PathMeasures | None]:
    """Raise the bottleneck of a verified path (degrees, waypoints at most one grid step
    apart) off the grid (see the module docs). Start and goal stay; every new piece
    passes :meth:`~PathChecker.pieces_ok` and the pieces left alone keep their
    waypoints. Returns the new waypoints and their measures, or ``(th, None)`` unless the
    result is strictly better (the caller's dense verification follows)."""
    q = obj.quantity
    assert q is not None
    sign = q.sign
    orig = _corners(th)  # corner -> waypoint
    corners = th[orig]
    values, where = checker.piece_values(obj, corners[:-1], corners[1:])
    if not np.isfinite(values).all():  # cannot happen on a verified path
        return th, None
    h = REFINE_FIRST_STEP * float(checker.step.min())
    h_min = REFINE_LAST_STEP * float(checker.step.min())
    ang = np.arange(8) * (np.pi / 4)
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    changed = False
    for _ in range(REFINE_MAX_ROUNDS):  # a loop over rounds of 8-24 batched moves
        if h < h_min:
            break
        b = int(np.argmin(values))
        cur = float(values[b])
        cands = _candidates(corners, b, float(where[b]), h, dirs)
        if not cands:
            break
        pts = np.stack([c[2] for c in cands])  # (n, 3, 2)
        v, w_at = checker.piece_values(obj, pts[:, :-1].reshape(-1, 2), pts[:, 1:].reshape(-1, 2))
        v2, w2 = v.reshape(-1, 2), w_at.reshape(-1, 2)
        score = v2.min(axis=1)
        gain = REFINE_GAIN * max(abs(cur), 1e-300)
        accepted = False
        for c in np.argsort(-score, kind="stable"):
            if not score[c] > cur + gain:
                break
            first, span, new = cands[c]
            if not checker.pieces_ok(
                obj, new[:-1], new[1:], sign * float(score[c]), np.zeros(2)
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
            parts.append(checker.piece(corners[i], corners[i + 1])[1:])
    out = np.concatenate(parts)
    # the pieces' values were found at the waypoints of re-cut pieces, so compare the
    # paths as measured (a piece left alone keeps its own waypoints)
    kw = {"sheet": checker.sheet, "direction": checker.direction}
    before = measure_path(checker.engine, th, **kw)  # type: ignore[arg-type]
    after = measure_path(checker.engine, out, **kw)  # type: ignore[arg-type]
    better = obj.better(after.summary[obj.summary], before.summary[obj.summary])
    return (out, after) if better else (th, None)
