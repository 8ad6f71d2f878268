"""Zigzags: moving in a direction between two good sectors of directions.

mu_max (and the forces and torques) depend on the direction of motion only through its
sector (:mod:`.anyangle`). Where the direction a path must take lies in a poor sector
between two good ones, a fine zigzag - short legs alternately in the two good sectors -
advances in that direction with the good sectors' values: the set of directions a path
can realise at a level is the convex cone of the sectors reaching it. The any-angle
search judges moves that way (``zigzag=True``); :func:`realise` turns each such move
into legs: the move is cut into sub-pieces of :data:`ZIGZAG_STEP` grid steps, and each
sub-piece whose own sector (at its middle, exact mechanics) falls below the route's
level becomes two legs, in the nearest sectors clockwise and counter-clockwise of its
direction that reach the level (:data:`EDGE_FRACTION` of their width inside them), or
the best level that can be reached there. The dense check and the measures judge every
leg by its own direction, as any piece.

Examples
--------
>>> import numpy as np
>>> legs = zig_legs(np.array([1.0, 0.0]), np.radians(-30.0), np.radians(30.0))
>>> legs.round(4).tolist()
[[0.5, -0.2887], [1.0, 0.0]]
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from numpy.typing import NDArray

from dexplan.engine import Engine
from dexplan.mechanics import Sheet
from dexplan.planning.objectives import PathQuantity
from dexplan.planning.sectors import sector_tables

__all__ = [
    "EDGE_FRACTION",
    "EDGE_PULL_DEG",
    "MAX_DETOUR",
    "ZIGZAG_STEP",
    "kernel_rule",
    "realise",
    "zig_legs",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Length of one zigzag period along the move, in grid steps: short enough that the
#: sectors barely move over it, long enough to keep the waypoints few.
ZIGZAG_STEP: Final = 0.5
#: A leg runs EDGE_PULL_DEG inside its sector, away from the edge, or this fraction of
#: the sector's width if that is less (the edges move with the joint angles, about 0.3
#: deg per grid step at grid 401 on the default scene; at an edge a contact rolls).
EDGE_FRACTION: Final = 0.25
#: See EDGE_FRACTION (degrees).
EDGE_PULL_DEG: Final = 1.0
#: Largest ratio of a zigzag's legs to the distance it advances (legs nearly opposite
#: would wander far from the move).
MAX_DETOUR: Final = 4.0


def kernel_rule() -> Array:
    """The zigzag rule as the any-angle search's kernel takes it: (pull in radians,
    fraction, detour)."""
    return np.array([math.radians(EDGE_PULL_DEG), EDGE_FRACTION, MAX_DETOUR])


def zig_legs(d: Array, a: float, b: float) -> Array:
    """The two legs' ends (relative to the sub-piece's start) that advance by ``d`` with
    a first leg in direction ``a`` and a second in direction ``b`` (radians, ``d``
    strictly between them, less than pi apart)."""
    ea = np.array([math.cos(a), math.sin(a)])
    eb = np.array([math.cos(b), math.sin(b)])
    det = ea[0] * eb[1] - ea[1] * eb[0]
    alpha = (d[0] * eb[1] - d[1] * eb[0]) / det
    return np.stack([alpha * ea, d])


def _exact_sectors(
    engine: Engine, sheet: Sheet, q: PathQuantity, pts_deg: Array
) -> tuple[Array, Array]:
    """Rays (n, S) and sector values (n, S, maximised form) at points, exact: the sector
    tables (:func:`~.sectors.sector_tables`) of the points themselves."""
    t = sector_tables(engine, pts_deg, sheet=sheet)
    return np.asarray(t.rays), np.asarray(t.values[q.name])


def _legs_at(
    rays: Array, vals: Array, phi: float, level: float, floor: float, d: Array
) -> Array | None:
    """The zigzag legs of one sub-piece: the nearest sectors on both sides of ``phi``
    that reach a level (``level``, else the best reachable one above ``floor``, the
    straight sub-piece's value), None if no zigzag beats it."""
    widths = np.diff(rays, append=rays[0] + 2 * math.pi)
    inset = np.minimum(math.radians(EDGE_PULL_DEG), EDGE_FRACTION * widths)
    start_off = (rays - phi) % (2 * math.pi) + inset  # to each sector's counter-clockwise leg
    end_off = (phi - (rays + widths)) % (2 * math.pi) + inset  # to its clockwise leg
    for thr in sorted({min(float(v), level) for v in vals if v > floor}, reverse=True):
        ok = vals >= thr
        ccw = float(np.where(ok, start_off, np.inf).min())
        cw = float(np.where(ok, end_off, np.inf).min())
        if not ccw + cw < math.pi:
            continue
        legs = zig_legs(d, phi - cw, phi + ccw)
        length = float(np.hypot(*legs[0]) + np.hypot(*(legs[1] - legs[0])))
        if length <= MAX_DETOUR * float(np.hypot(*d)) * (1.0 + 1e-9):
            return legs
    return None


def realise(
    engine: Engine,
    sheet: Sheet,
    quantity: PathQuantity,
    corners: Array,
    level: float,
    step: float,
) -> tuple[Array, IntArray]:
    """Waypoints of a route whose moves were judged with zigzags.

    Parameters
    ----------
    engine : Engine
    sheet : Sheet
    quantity : PathQuantity
        The bottleneck objective's quantity.
    corners : (k, 2) degrees
        The route's corners.
    level : float
        The route's value (maximised form): sub-pieces whose own sector reaches it stay
        straight.
    step : float
        The grid step (degrees).

    Returns
    -------
    waypoints : (w, 2) degrees
        At most one grid step apart.
    at : int (w,)
        -1 at the route's corners, else the route piece the waypoint lies on.
    """
    h = float(step)
    pts: list[Array] = [corners[:1]]
    at: list[int] = [-1]
    for p in range(corners.shape[0] - 1):  # a loop over the route's pieces
        a, b = corners[p], corners[p + 1]
        d = b - a
        n_sub = max(1, math.ceil(float(np.hypot(*d)) / (ZIGZAG_STEP * h)))
        starts = a + (np.arange(n_sub) / n_sub)[:, None] * d
        sub = d / n_sub
        phi = math.atan2(float(sub[1]), float(sub[0])) % (2 * math.pi)
        rays, vals = _exact_sectors(engine, sheet, quantity, starts + 0.5 * sub)
        own = (np.sum(rays <= phi, axis=1) - 1) % rays.shape[1]
        own_v = vals[np.arange(n_sub), own]
        if (own_v >= level).all():  # straight: waypoints one grid step apart
            n = max(1, math.ceil(float(np.hypot(*d)) / h * (1.0 - 1e-9)))
            w = a + (np.arange(1, n + 1) / n)[:, None] * d
            pts.append(w)
            at.extend([p] * (n - 1) + [-1])
            continue
        for i in range(n_sub):  # a loop over the piece's sub-pieces
            legs = None
            if own_v[i] < level:
                legs = _legs_at(rays[i], vals[i], phi, level, float(own_v[i]), sub)
            if legs is None:
                pts.append(starts[i : i + 1] + sub)
                at.append(p if i < n_sub - 1 else -1)
            else:
                pts.append(starts[i] + legs)
                at.extend([p, p if i < n_sub - 1 else -1])
    th = np.concatenate(pts, axis=0)
    th[-1] = corners[-1]
    return th, np.asarray(at, dtype=np.int64)
