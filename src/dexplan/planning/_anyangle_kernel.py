"""The compiled search of the any-angle planner (:mod:`dexplan.planning.anyangle`).

One function, :func:`search`: a best-first search (Dijkstra's algorithm; for a bottleneck
objective its widest-path form) over the valid grid cells with the moves of
:func:`dexplan.planning.anyangle.moves_within` as implicit edges, each edge evaluated when
it is first relaxed from per-cell sector tables. The pure-Python reference it is tested
against is :func:`dexplan.planning.anyangle.reference_search`, which shares no code with
it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

TWO_PI = 2.0 * math.pi


@njit(cache=True, nogil=True)
def _sector(rays: np.ndarray, x: int, phi: float) -> int:
    """The sector of direction ``phi`` at cell ``x``: rays[x, s] <= phi < rays[x, s + 1]
    (cyclically; one sector when there is one ray)."""
    s_n = rays.shape[1]
    if s_n == 1:
        return 0
    for i in range(s_n):
        if rays[x, i] > phi:
            return i - 1 if i > 0 else s_n - 1
    return s_n - 1


@njit(cache=True, nogil=True)
def _margin(rays: np.ndarray, x: int, phi: float) -> float:
    """The angle (degrees) from ``phi`` to the nearest ray at cell ``x``."""
    best = math.inf
    for i in range(rays.shape[1]):
        a = abs(phi - rays[x, i]) % TWO_PI
        if a > math.pi:
            a = TWO_PI - a
        best = min(best, a)
    return math.degrees(best)


@njit(cache=True, nogil=True)
def _zig_reaches(
    rays: np.ndarray, vals: np.ndarray, x: int, phi: float, level: float, zig: np.ndarray
) -> bool:
    """Whether a zigzag reaches ``level`` at cell ``x`` in direction ``phi``: the nearest
    sectors reaching it clockwise and counter-clockwise of phi, their legs
    ``min(pull, fraction * width)`` inside them (``zig`` = (pull, fraction, detour)),
    less than pi apart, the legs' length at most ``detour`` times the advance (the rule
    :func:`dexplan.planning.zigzag.realise` builds by)."""
    s_n = rays.shape[1]
    cw_off = math.inf  # from the clockwise leg to phi
    ccw_off = math.inf  # from phi to the counter-clockwise leg
    for s in range(s_n):
        if vals[x, s] < level:
            continue
        r0 = rays[x, s]
        r1 = rays[x, s + 1] if s + 1 < s_n else rays[x, 0] + TWO_PI
        inset = min(zig[0], zig[1] * (r1 - r0))
        ccw_off = min(ccw_off, (r0 - phi) % TWO_PI + inset)
        cw_off = min(cw_off, (phi - r1) % TWO_PI + inset)
    gamma = cw_off + ccw_off
    if not gamma < math.pi:
        return False
    return math.sin(cw_off) + math.sin(ccw_off) <= zig[2] * math.sin(gamma)


@njit(cache=True, nogil=True)
def _value(
    rays: np.ndarray,
    vals: np.ndarray,
    margin: bool,
    zig: np.ndarray,
    x: int,
    phi: float,
    cap: float,
) -> float:
    """``min(value, cap)``: the maximised value (sign * value) at cell ``x`` moving in
    direction ``phi`` (with ``zig`` non-empty: realised by the best zigzag where that is
    better, :func:`_zig_reaches`)."""
    if margin:
        return min(_margin(rays, x, phi), cap)
    v = vals[x, _sector(rays, x, phi)]
    if v >= cap:
        return cap
    if zig.size == 0 or rays.shape[1] == 1:
        return v
    if _zig_reaches(rays, vals, x, phi, cap, zig):
        return cap
    best = v
    while True:  # the next level below the last one tried, above the plain value
        level = -math.inf
        for s in range(rays.shape[1]):
            w = vals[x, s]
            if best < w < cap and w > level:
                level = w
        if level == -math.inf:
            return best
        if _zig_reaches(rays, vals, x, phi, level, zig):
            return level
        cap = level


@njit(cache=True, nogil=True)
def _reaches(
    rays: np.ndarray,
    vals: np.ndarray,
    margin: bool,
    zig: np.ndarray,
    x: int,
    phi: float,
    level: float,
) -> bool:
    """Whether the value at cell ``x`` in direction ``phi`` reaches ``level``."""
    if level == -math.inf:
        return True
    if margin:
        return _margin(rays, x, phi) >= level
    if vals[x, _sector(rays, x, phi)] >= level:
        return True
    return zig.size > 0 and rays.shape[1] > 1 and _zig_reaches(rays, vals, x, phi, level, zig)


@njit(cache=True, nogil=True, parallel=True)
def move_values(
    rays: np.ndarray, vals: np.ndarray, margin: bool, zig: np.ndarray, angle: np.ndarray
) -> np.ndarray:
    """:func:`_value` of every (cell, move direction), (n, m): computed once, on every
    core, so that the search looks each sample up instead of evaluating it again."""
    n, m = rays.shape[0], angle.shape[0]
    out = np.empty((n, m))
    for x in prange(n):
        for k in range(m):
            out[x, k] = _value(rays, vals, margin, zig, x, angle[k], math.inf)
    return out


@njit(cache=True, nogil=True)
def _at(
    table: np.ndarray,
    rays: np.ndarray,
    vals: np.ndarray,
    margin: bool,
    zig: np.ndarray,
    x: int,
    k: int,
    phi: float,
    cap: float,
) -> float:
    """``min(value, cap)`` of cell ``x`` and move ``k``: from ``table``
    (:func:`move_values`) when it has rows, else evaluated."""
    if table.shape[0]:
        return min(table[x, k], cap)
    return _value(rays, vals, margin, zig, x, phi, cap)


@njit(cache=True, nogil=True)
def _at_least(
    table: np.ndarray,
    rays: np.ndarray,
    vals: np.ndarray,
    margin: bool,
    zig: np.ndarray,
    x: int,
    k: int,
    phi: float,
    level: float,
) -> bool:
    """Whether the value of cell ``x`` and move ``k`` reaches ``level``."""
    if table.shape[0]:
        return table[x, k] >= level
    return _reaches(rays, vals, margin, zig, x, phi, level)


@njit(cache=True, nogil=True)
def _allowed(rays: np.ndarray, ok: np.ndarray, min_margin: float, x: int, phi: float) -> bool:
    """Whether cell ``x`` moving in direction ``phi`` meets every constraint."""
    if not ok[x, _sector(rays, x, phi)]:
        return False
    return min_margin == -math.inf or _margin(rays, x, phi) >= min_margin


@njit(cache=True, nogil=True)
def _banned(keys: np.ndarray, key: int) -> bool:
    if keys.size == 0:
        return False
    i = np.searchsorted(keys, key)
    return bool(i < keys.size and keys[i] == key)


@njit(cache=True, nogil=True)
def search(
    ids: np.ndarray,
    cells: np.ndarray,
    rays: np.ndarray,
    vals: np.ndarray,
    margin: bool,
    zig: np.ndarray,
    table: np.ndarray,
    costs: np.ndarray,
    use_costs: bool,
    ok: np.ndarray,
    min_margin: float,
    threshold: float,
    check_ok: bool,
    moves: np.ndarray,
    passed: np.ndarray,
    n_passed: np.ndarray,
    angle: np.ndarray,
    length: np.ndarray,
    banned_cell: np.ndarray,
    banned_keys: np.ndarray,
    start: int,
    start_value: float,
    goal: int,
    bottleneck: bool,
    step: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Best-first search from ``start`` to ``goal`` over implicit any-angle edges.

    An edge is the move ``k`` from cell ``u`` to cell ``w = u + moves[k]``; it exists when
    ``w`` and every cell of ``passed[k]`` are valid (``ids >= 0``), none is banned, the
    key ``u * len(moves) + k`` is not in ``banned_keys`` (sorted), and at every one of
    those cells and ``u`` (its *samples*) the direction ``angle[k]`` meets the
    constraints (``ok`` per sector, ``min_margin`` in degrees) and has a value
    (``vals`` per sector, or with ``margin`` the angle to the nearest ray) of at least
    ``threshold``. ``check_ok`` False: no constraint to check (``ok`` all true, no
    ``min_margin``).

    ``table`` (n, len(moves)), or (0, 0): every (cell, move)'s value, :func:`move_values`.

    ``zig`` (pull, fraction, detour), or empty: a value is that of the best zigzag
    (:func:`_zig_reaches`); the constraints are then expected folded into ``vals``
    (``ok`` all true).

    ``bottleneck``: maximise the smallest sample value (the widest path; ``start_value``
    caps the start), else minimise the sum of ``length[k]`` (times the mean of ``costs``
    over the samples with ``use_costs``).

    A length search (not ``bottleneck``, no ``costs``) is A*: the straight distance to
    the goal (``step``: the grid's step per axis, the units of ``length``) is a consistent
    lower bound of what remains.

    Returns ``(best, previous cell, previous move)`` per cell: the best value (-inf /
    inf: not reached) and the search tree; the search stops once ``goal`` is settled.
    """
    n = cells.shape[0]
    n1, n2 = ids.shape
    m = moves.shape[0]
    sign = 1.0 if bottleneck else -1.0  # the heap is a min-heap of -sign * value
    best = np.full(n, -math.inf if bottleneck else math.inf)
    prev = np.full(n, -1, dtype=np.int64)
    prev_k = np.full(n, -1, dtype=np.int64)
    done = np.zeros(n, dtype=np.bool_)
    cap = 1024
    h_key = np.empty(cap)
    h_node = np.empty(cap, dtype=np.int64)
    size = 0
    best[start] = start_value if bottleneck else 0.0
    astar = not bottleneck and not use_costs
    gi, gj = cells[goal, 0], cells[goal, 1]
    h_key[0] = -sign * best[start]
    h_node[0] = start
    size = 1
    while size > 0:
        u = h_node[0]
        size -= 1
        h_key[0] = h_key[size]
        h_node[0] = h_node[size]
        i = 0
        while True:  # sift down
            c = 2 * i + 1
            if c >= size:
                break
            if c + 1 < size and h_key[c + 1] < h_key[c]:
                c += 1
            if h_key[c] < h_key[i]:
                h_key[c], h_key[i] = h_key[i], h_key[c]
                h_node[c], h_node[i] = h_node[i], h_node[c]
                i = c
            else:
                break
        if done[u]:
            continue
        done[u] = True
        if u == goal:
            break
        bu = best[u]
        ci, cj = cells[u, 0], cells[u, 1]
        for k in range(m):
            ti, tj = ci + moves[k, 0], cj + moves[k, 1]
            if ti < 0 or tj < 0 or ti >= n1 or tj >= n2:
                continue
            w = ids[ti, tj]
            if w < 0 or done[w] or banned_cell[w]:
                continue
            phi = angle[k]
            if check_ok and not _allowed(rays, ok, min_margin, u, phi):
                continue
            if check_ok and not _allowed(rays, ok, min_margin, w, phi):
                continue
            good = True
            if bottleneck:
                # the edge's value, capped by the start's: each sample can only lower it
                e = _at(table, rays, vals, margin, zig, w, k, phi, bu)
                if e <= best[w]:
                    continue
                e = _at(table, rays, vals, margin, zig, u, k, phi, e)
                if e <= best[w]:
                    continue
                for p in range(n_passed[k]):
                    x = ids[ci + passed[k, p, 0], cj + passed[k, p, 1]]
                    if x < 0 or banned_cell[x]:
                        good = False
                        break
                    if check_ok and not _allowed(rays, ok, min_margin, x, phi):
                        good = False
                        break
                    e = _at(table, rays, vals, margin, zig, x, k, phi, e)
                    if e <= best[w]:
                        good = False
                        break
            else:
                if not use_costs and not bu + length[k] < best[w]:
                    continue  # no shorter: the samples need not be looked at
                reach_ok = _at_least(table, rays, vals, margin, zig, u, k, phi, threshold) and (
                    _at_least(table, rays, vals, margin, zig, w, k, phi, threshold)
                )
                if not reach_ok:
                    continue
                cost_sum = 0.0
                if use_costs:
                    cost_sum = costs[u, _sector(rays, u, phi)] + costs[w, _sector(rays, w, phi)]
                for p in range(n_passed[k]):
                    x = ids[ci + passed[k, p, 0], cj + passed[k, p, 1]]
                    if x < 0 or banned_cell[x]:
                        good = False
                        break
                    if check_ok and not _allowed(rays, ok, min_margin, x, phi):
                        good = False
                        break
                    if not _at_least(table, rays, vals, margin, zig, x, k, phi, threshold):
                        good = False
                        break
                    if use_costs:
                        cost_sum += costs[x, _sector(rays, x, phi)]
                if good:
                    f = length[k]
                    if use_costs:
                        f *= cost_sum / (n_passed[k] + 2)
                    e = bu + f
                    if not e < best[w]:
                        continue
            if not good:
                continue
            if _banned(banned_keys, u * m + k):
                continue
            best[w] = e
            prev[w] = u
            prev_k[w] = k
            if size == cap:  # grow the heap
                cap *= 2
                nk = np.empty(cap)
                nn = np.empty(cap, dtype=np.int64)
                nk[:size] = h_key[:size]
                nn[:size] = h_node[:size]
                h_key, h_node = nk, nn
            j = size
            h_key[j] = -sign * e
            if astar:
                h_key[j] += math.hypot((ti - gi) * step[0], (tj - gj) * step[1])
            h_node[j] = w
            size += 1
            while j > 0:  # sift up
                pj = (j - 1) // 2
                if h_key[pj] > h_key[j]:
                    h_key[pj], h_key[j] = h_key[j], h_key[pj]
                    h_node[pj], h_node[j] = h_node[j], h_node[pj]
                    j = pj
                else:
                    break
    return best, prev, prev_k
