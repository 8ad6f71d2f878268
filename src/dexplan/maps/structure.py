"""The geometric limits behind label 1 (infeasible), on a grid: which inequality of
docs/mechanics.md section 3 fails at each cell, and the signed value of each inequality,
whose zero curve is that limit in the joint-angle plane.

A configuration with a pose is infeasible when one of the per-contact inequalities
fails (the conditions of :func:`dexplan.mechanics.why_invalid`, with its slack
``tol.geometry * scene.length_scale``):

========  ===============================  =============================================
kind      inequality                       its zero curve
========  ===============================  =============================================
``next``  ``F_B2 = n . (V_{a+1} - V_a)``   the edge ``a``-``a+1`` lies flush on the link
``prev``  ``F_B3 = n . (V_{a-1} - V_a)``   the edge ``a-1``-``a`` lies flush on the link
``start`` ``extent = u . (V_a - p) >= 0``  the contact at the link's start (palm: its
                                           ``from`` end; finger: its joint)
``end``   ``L - extent >= 0``              the contact at the link's end (palm: its
                                           ``to`` end; finger: its tip)
========  ===============================  =============================================

:func:`compute_structure` evaluates them with the NumPy mechanics
(:func:`~dexplan.mechanics.sheet_geometry`) at the cells of a map set that have a pose,
in chunks. Each cell with a pose gets the first failing limit, in contact order and then
in the order of the table (the cause a figure names), and the limits that fail somewhere
keep their signed values (float32: figures draw their zero curves). Grids larger than
:data:`STRUCTURE_MAX_AXIS` points per axis are sampled every few points.

Examples
--------
>>> from dexplan.maps import compute_maps
>>> from dexplan.model import default_scene
>>> scene = default_scene()
>>> ms = compute_maps(scene, grid=41)
>>> st = compute_structure(scene, ms)
>>> sp = st.sheets["+"]
>>> sp.limits[0].curve
'edge 1-2 flush on finger1'
>>> bool(((ms.sheets["+"].label == 1) & (sp.cause >= 0)).any())
True
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Final, Literal

import numpy as np
from numpy.typing import NDArray

from dexplan._arrays import read_only_view
from dexplan.mechanics import DEFAULT_TOLERANCES, SHEETS, Tolerances, sheet_geometry
from dexplan.model import PALM, Scene, VertexOnLink

if TYPE_CHECKING:
    from dexplan.maps.mapset import MapSet

__all__ = [
    "LIMIT_KINDS",
    "NO_CAUSE",
    "NO_POSE_CAUSE",
    "STRUCTURE_MAX_AXIS",
    "GeometricLimit",
    "MapStructure",
    "SheetStructure",
    "compute_structure",
]

LimitKind = Literal["next", "prev", "start", "end"]

#: The inequalities of one contact, in the order in which a cell's cause is chosen.
LIMIT_KINDS: Final[tuple[LimitKind, ...]] = ("next", "prev", "start", "end")

#: ``SheetStructure.cause`` where no limit fails (the cell is geometrically feasible).
NO_CAUSE: Final = -1
#: ``SheetStructure.cause`` where the cell has no pose on the sheet.
NO_POSE_CAUSE: Final = -2

#: Largest number of points per axis at which the limits are evaluated: figures are about
#: a thousand pixels wide, so a finer grid would not change a drawn curve; larger map
#: grids are sampled every ``ceil(n / STRUCTURE_MAX_AXIS)`` points (memory and time stay
#: those of a 1024 x 1024 grid whatever the map's size).
STRUCTURE_MAX_AXIS: Final = 1024

#: Points per call of the NumPy mechanics: small enough for the temporaries to stay in
#: cache (8192 points evaluate ~1.6x faster than the whole 401 x 401 grid at once).
STRUCTURE_CHUNK: Final = 8192


@dataclass(frozen=True)
class GeometricLimit:
    """One inequality of one contact (docs/mechanics.md, section 3), named for figures.

    Attributes
    ----------
    contact : int
        Contact index (0-based, the scene's contact order).
    kind : {"next", "prev", "start", "end"}
    symbol : str
        The function that must be >= 0: ``"F_B2"``, ``"F_B3"``, ``"extent"`` or
        ``"L - extent"``.
    curve : str
        What its zero curve is, e.g. ``"edge 3-4 flush on finger2"``.
    violated : str
        What fails beyond it, e.g. ``"vertex 4 cuts into finger2"``.
    """

    contact: int
    kind: LimitKind
    symbol: str
    curve: str
    violated: str

    @property
    def key(self) -> tuple[int, str]:
        """(contact, kind): the same limit on either sheet."""
        return (self.contact, self.kind)


def _limit(scene: Scene, i: int, kind: LimitKind) -> GeometricLimit:
    c = scene.contacts[i]
    link = c.link
    nv = scene.object.n_vertices
    a = c.vertex if isinstance(c, VertexOnLink) else None
    me = "the contact vertex" if a is None else f"vertex {a + 1}"
    palm = link == PALM
    if kind in ("next", "prev"):
        step = 1 if kind == "next" else -1
        other = "its neighbour" if a is None else f"vertex {(a + step) % nv + 1}"
        edge = (
            "an edge"
            if a is None
            else "edge " + "-".join(str(v + 1) for v in sorted((a, (a + step) % nv)))
        )
        if a is not None and {a, (a + step) % nv} == {0, nv - 1}:
            edge = f"edge {nv}-1"
        return GeometricLimit(
            i,
            kind,
            "F_B2" if kind == "next" else "F_B3",
            f"{edge} flush on {link}",
            f"{other} cuts into {link}",
        )
    if kind == "start":
        where = "the palm's 'from' end" if palm else f"the joint of {link}"
        return GeometricLimit(
            i, kind, "extent", f"{me} at {where}", f"{me} off {link}, past {where}"
        )
    where = "the palm's 'to' end" if palm else f"the tip of {link}"
    return GeometricLimit(
        i, kind, "L - extent", f"{me} at {where}", f"{me} off {link}, past {where}"
    )


@dataclass(frozen=True, eq=False)
class SheetStructure:
    """The geometric limits of one sheet on the structure's grid.

    Attributes
    ----------
    limits : tuple of GeometricLimit
        The limits that fail at some cell with a pose, in cause order.
    margins : ndarray (n1, n2, len(limits)), float32
        Each limit's signed value (>= 0 where it holds; scene length units), NaN without
        a pose.
    cause : ndarray (n1, n2), int8
        Index into ``limits`` of the first failing limit, :data:`NO_CAUSE` where none
        fails, :data:`NO_POSE_CAUSE` without a pose.
    same_curve : tuple of int
        For each limit, the first limit with the same zero curve (its own index if none):
        two limits whose values have equal or opposite signs at every cell with a pose
        (in the default scene, vertex 1 at finger1's joint is also vertex 1 on the palm's
        line, so those two limits are one curve).
    """

    limits: tuple[GeometricLimit, ...]
    margins: NDArray[np.float32]
    cause: NDArray[np.int8]
    same_curve: tuple[int, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "margins", read_only_view(np.asarray(self.margins)))
        object.__setattr__(self, "cause", read_only_view(np.asarray(self.cause)))


@dataclass(frozen=True, eq=False)
class MapStructure:
    """The geometric limits of both sheets of a map set.

    Attributes
    ----------
    theta1_deg, theta2_deg : (n1,), (n2,)
        The structure's grid: the map set's, or every ``stride``-th point of it.
    stride : (int, int)
    slack : float
        The tolerance of the inequalities (``tol.geometry * scene.length_scale``).
    sheets : {"+": SheetStructure, "-": SheetStructure}
    """

    theta1_deg: NDArray[np.float64]
    theta2_deg: NDArray[np.float64]
    stride: tuple[int, int]
    slack: float
    sheets: Mapping[str, SheetStructure]

    def __post_init__(self) -> None:
        for name in ("theta1_deg", "theta2_deg"):
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            object.__setattr__(self, name, read_only_view(arr))
        object.__setattr__(self, "sheets", MappingProxyType(dict(self.sheets)))

    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape (n1, n2)."""
        return (self.theta1_deg.size, self.theta2_deg.size)


def _same_curves(margins: NDArray[np.float32], slack: float) -> tuple[int, ...]:
    """For each limit, the first limit whose values have the same (or the opposite) sign
    at every cell with a pose where both are clear of zero."""
    k = margins.shape[-1]
    if k == 0:
        return ()
    flat = margins.reshape(-1, k)
    with np.errstate(invalid="ignore"):
        signs = np.where(flat > slack, 1, np.where(flat < -slack, -1, 0)).astype(np.int8)
    signs[np.isnan(flat)] = 0
    owner = list(range(k))
    for b in range(k):
        for a in range(b):
            if owner[a] != a:
                continue
            both = (signs[:, a] != 0) & (signs[:, b] != 0)
            sa, sb = signs[both, a], signs[both, b]
            if sa.size and (np.array_equal(sa, sb) or np.array_equal(sa, -sb)):
                owner[b] = a
                break
    return tuple(owner)


def _sheet_structure(
    scene: Scene, theta: NDArray[np.float64], pose: NDArray[np.bool_], sheet: str, slack: float
) -> SheetStructure:
    """The limits of one sheet at the points ``theta`` (n1, n2, 2; radians) with a pose."""
    n1, n2 = pose.shape
    nc = scene.n_contacts
    nk = len(LIMIT_KINDS)
    idx = np.flatnonzero(pose)
    pts = theta.reshape(-1, 2)[idx]
    values = np.empty((idx.size, nc, nk), dtype=np.float32)
    for a in range(0, idx.size, STRUCTURE_CHUNK):
        g = sheet_geometry(scene, pts[a : a + STRUCTURE_CHUNK], sheet=sheet)
        block = values[a : a + STRUCTURE_CHUNK]
        block[..., 0] = g.f_next
        block[..., 1] = g.f_prev
        block[..., 2] = g.extent
        block[..., 3] = g.length - g.extent
    per_limit = values.reshape(idx.size, nc * nk)
    with np.errstate(invalid="ignore"):
        failing = per_limit < -slack  # NaN (a pose lost to rounding) fails nothing
    used = np.flatnonzero(failing.any(axis=0))
    first = np.where(failing.any(axis=1), np.argmax(failing, axis=1), -1)
    # renumber the first failing limit among the limits kept
    renumber = np.full(nc * nk + 1, NO_CAUSE, dtype=np.int8)
    renumber[used] = np.arange(used.size, dtype=np.int8)
    cause = np.full(n1 * n2, NO_POSE_CAUSE, dtype=np.int8)
    cause[idx] = renumber[first]  # first = -1 picks the last entry: NO_CAUSE
    flat = np.full((n1 * n2, used.size), np.nan, dtype=np.float32)
    flat[idx] = per_limit[:, used]
    margins = flat.reshape(n1, n2, used.size)
    limits = tuple(_limit(scene, int(k) // nk, LIMIT_KINDS[int(k) % nk]) for k in used)
    return SheetStructure(
        limits=limits,
        margins=margins,
        cause=cause.reshape(n1, n2),
        same_curve=_same_curves(margins, slack),
    )


def compute_structure(
    scene: Scene, maps: MapSet, *, tol: Tolerances = DEFAULT_TOLERANCES
) -> MapStructure:
    """The geometric limits of both sheets at the cells of ``maps`` that have a pose.

    Parameters
    ----------
    scene : Scene
        The scene of the maps.
    maps : MapSet
    tol : Tolerances
        Its ``geometry`` tolerance sets the slack of the inequalities (as for the labels).

    Returns
    -------
    MapStructure
    """
    n1, n2 = maps.shape
    s1 = max(1, math.ceil(n1 / STRUCTURE_MAX_AXIS))
    s2 = max(1, math.ceil(n2 / STRUCTURE_MAX_AXIS))
    t1, t2 = maps.theta1_deg[::s1], maps.theta2_deg[::s2]
    theta = np.stack(np.meshgrid(np.radians(t1), np.radians(t2), indexing="ij"), axis=-1)
    slack = tol.geometry * scene.length_scale
    sheets: dict[str, SheetStructure] = {}
    for sheet in SHEETS:
        pose = np.isfinite(maps.sheets[sheet].det_wn[::s1, ::s2])
        sheets[sheet] = _sheet_structure(scene, theta, pose, sheet, slack)
    return MapStructure(theta1_deg=t1, theta2_deg=t2, stride=(s1, s2), slack=slack, sheets=sheets)
