"""Figures of maps over the joint angles: labels (paper fig. 2), the valid region
(fig. 3) and the quantities over it (figs. 4, 6, 7, 8).

Every figure puts theta1 (the first finger) on x and theta2 on y, in degrees, with
one image pixel per grid cell (element ``[i, j]`` of a map is drawn at
``(theta1_deg[i], theta2_deg[j])``), and by default shows the valid region's bounding
box and a margin (:func:`view_box`) rather than the whole analysis window.

The curves that make the structure of a map are drawn over it:

* the fold, det W_n = 0, where the two sheets meet (label 2 lives on it): solid black;
* each contact's c_n,i = 0 (the frictionless normal force changes sign): dashed, in
  the contact's colour (:data:`CONTACT_COLOURS`);
* each contact's xi_i = 0 (contact i rolls for the map's joint-velocity direction, so
  the all-sliding mode and mu_max change there), on the mu_max and margin maps: dotted,
  in the contact's colour;
* the geometric limits of docs/mechanics.md section 3 (an object edge flush on a link, a
  contact at a link's end; :mod:`dexplan.maps.structure`): solid, one colour each
  (:data:`LIMIT_COLOURS`), with the infeasible cells tinted by the first limit they
  break.

Curves are dark and carry a thin white halo; planned paths (:mod:`.objectives`) are
light colours over a dark halo, so the two never look alike. Each figure's first line
says what it shows; what it is of, its ranges, colour scale and notes are in a caption
under the axes (:func:`~dexplan.plotting._common.add_caption`).
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Final, Literal

import numpy as np
from matplotlib import colormaps, patheffects
from matplotlib.axes import Axes
from matplotlib.colors import (
    BoundaryNorm,
    Colormap,
    ListedColormap,
    LogNorm,
    Normalize,
    TwoSlopeNorm,
)
from matplotlib.contour import ContourSet
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, MaxNLocator, NullLocator
from numpy.typing import NDArray

from dexplan.errors import ConfigurationError
from dexplan.maps import MapSet, SheetMaps, region_summary
from dexplan.maps.structure import GeometricLimit, MapStructure
from dexplan.mechanics import INFEASIBLE, SHEETS, SINGULAR, UNSTABLE, VALID, Sheet, check_sheet
from dexplan.plotting._common import (
    FONT_LABEL,
    FONT_LEGEND,
    FONT_TITLE,
    LABEL_COLOURS,
    NO_POSE_COLOUR,
    NOT_VALID_COLOUR,
    VALID_COLOUR,
    GridAxes,
    add_caption,
    angle_axes,
    cell_outline,
    contour_at,
    grid_extent,
    message,
    new_figure,
    show_grid,
)

__all__ = [
    "CONTACT_COLOURS",
    "CURVE_COLOURS",
    "LIMIT_COLOURS",
    "QUANTITIES",
    "fold_field",
    "plot_labels",
    "plot_quantity",
    "plot_valid_region",
    "view_box",
]

Array = NDArray[np.float64]
Handle = Patch | Line2D
Box = tuple[float, float, float, float]

#: Quantities :func:`plot_quantity` draws.
QUANTITIES: Final = ("mu_max", "velocity_margin_deg", "normal_force", "joint_torque")

Quantity = Literal["mu_max", "velocity_margin_deg", "normal_force", "joint_torque"]

#: Percentiles (over the cells drawn) that bound the colour range of forces and
#: torques, so that the few cells next to the fold, where they blow up like 1/det W_n,
#: do not wash out the rest of the map; values beyond get the colour bar's end colours.
#: mu_max and the margin are bounded and start at 0, so only their top is trimmed.
ROBUST_PERCENTILES: Final = (2.0, 98.0)
BOUNDED_TOP_PERCENTILE: Final = 99.0
#: Ticks on each half of a two-slope colour bar (at most): both halves get labels,
#: however unequal their ranges.
CBAR_TICKS_PER_HALF: Final = 5
#: Curves are traced over the view and this many cells around it (no more: a curve out
#: of view costs as much to trace as one in it).
CROP_PAD_CELLS: Final = 2
#: At most this many ticks on a log colour bar (1, 2, 5 per decade, else the decades).
CBAR_LOG_TICKS: Final = 10

#: The fold (det W_n = 0, edge of the set of joint angles with a pose).
FOLD_COLOUR: Final = "#000000"
FOLD_WIDTH: Final = 2.4
#: Each contact's curves (c_n,i = 0, xi_i = 0): dark saturated colours (Okabe-Ito blue,
#: then purple, green, brown, grey) that no path style uses (paths are light colours over
#: a dark halo) and that read on the pale label colours, vermillion and viridis alike.
CONTACT_COLOURS: Final = ("#0072b2", "#6a3d9a", "#00734d", "#8c510a", "#404040")
#: The same colours under their older name (the explorer's c_n,i = 0 curves use them).
CURVE_COLOURS: Final = CONTACT_COLOURS
#: c_n,i = 0 dashed, xi_i = 0 dotted: the two kinds of per-contact curves apart.
CN_DASH: Final = (0, (6.0, 2.5))
XI_DASH: Final = (0, (1.2, 1.2))
CURVE_WIDTH: Final = 2.2
#: The white halo under every curve (a stroke this much wider than the line).
HALO_WIDTH: Final = 2.0
#: The geometric limits (solid lines) and the tint of the infeasible cells each is the
#: first failing limit of; one pair per limit, given first to the limits in view. Colours
#: unlike the contacts' (teal, brown-orange, magenta, olive, indigo, grey, ochre, steel).
LIMIT_COLOURS: Final = (
    "#01665e", "#a6500a", "#8e0152", "#5c5c00", "#3f007d", "#3a3a3a", "#7a4d00", "#1b4f72",
)  # fmt: skip
LIMIT_TINTS: Final = (
    "#c5e6e0", "#f5d9bd", "#f1cfe3", "#e4e4ad", "#dcd2ee", "#cdcdcd", "#efe3bf", "#d3e0ea",
)  # fmt: skip
LIMIT_WIDTH: Final = 1.8
#: Drawing order: images (0), the geometric limits (thin, solid, no halo: they are dark
#: on pale cells), the valid region's outline over them, the fold and the per-contact
#: curves over those, the window-cut marks on top (6).
LIMIT_ZORDER: Final = 4.4
OUTLINE_ZORDER: Final = 4.5
FOLD_ZORDER: Final = 5.0
CURVE_ZORDER: Final = 5.5
#: Outline of the valid region.
OUTLINE_STYLE: Final[dict[str, Any]] = {"colors": "black", "linewidths": 1.3}
#: Cells of force and torque maps at mu > 0 where mu > mu_max: masked, white, hatched.
MU_LIMIT_HATCH: Final = "////"
MASKED_COLOUR: Final = "#ffffff"
#: Cells of a mu_max map where mu_max is unbounded.
UNBOUNDED_COLOUR: Final = "#ffffff"
#: Where the valid region runs into the window's edge: a black and white barber pole.
CUT_WIDTH: Final = 8.0
CUT_DASH: Final = (0, (1.5, 1.5))
CUT_LABEL: Final = "valid region cut by the window"
#: Legend entries longer than this (characters) are wrapped: two columns of 10 pt text
#: fit the 13.5 in wide label figure, one column the 7.5 in wide region figure.
LEGEND_CHARS: Final = 78
#: The zoom's margin around the valid region's bounding box: this fraction of the box's
#: larger side on each end (room for the limits that bound it; the plan figures' own
#: margin, dexplan.plotting.plan.ZOOM_PAD), at least this many grid steps.
ZOOM_PAD_FRACTION: Final = 0.12
ZOOM_PAD_STEPS: Final = 3.0
#: A c_n,i = 0 curve whose points mostly (this fraction) lie this close to the fold (deg)
#: runs along it: the fold's thick line would hide it, so it is drawn on top and named
#: in the caption with its largest distance.
FOLD_NEAR_DEG: Final = 1.0
FOLD_NEAR_SHARE: Final = 0.8


def _solvable(sm: SheetMaps) -> NDArray[np.bool_]:
    return np.isfinite(sm.det_wn)


_NEIGHBOURS: Final = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))


def fold_field(det_wn: Array) -> Array:
    """A smooth field whose zero curve is the fold (the edge of the cells with a pose).

    det W_n^2 = A^2 + B^2 - C^2 is smooth and crosses zero linearly at the fold,
    but it is only known (finite ``det_wn``) on the side with a pose. Each cell
    without a pose that touches one with a pose gets the linear extrapolation
    ``2 f(a) - f(b)`` from the two cells ``a``, ``b`` next to it in each of the 8
    grid directions (mean over the directions that have both; ``-f(a)`` where
    only one), made negative; other cells are NaN. Its zero contour then lies
    between the cells, where the fold really is, instead of at the midpoints.

    Examples
    --------
    >>> d = np.sqrt(np.clip(np.linspace(-0.35, 1.65, 5), 0, None))
    >>> d[:1] = np.nan
    >>> fold_field(d[None, :].repeat(3, 0))[1].round(3).tolist()
    [-0.35, 0.15, 0.65, 1.15, 1.65]
    """
    f = np.where(np.isfinite(det_wn), det_wn * det_wn, np.nan)
    n1, n2 = f.shape
    padded = np.pad(f, 2, constant_values=np.nan)
    total = np.zeros_like(f)
    count = np.zeros_like(f)
    single = np.full_like(f, np.nan)
    for di, dj in _NEIGHBOURS:
        a = padded[2 + di : 2 + di + n1, 2 + dj : 2 + dj + n2]
        b = padded[2 + 2 * di : 2 + 2 * di + n1, 2 + 2 * dj : 2 + 2 * dj + n2]
        both = np.isfinite(a) & np.isfinite(b)
        total += np.where(both, 2.0 * a - b, 0.0)
        count += both
        single = np.where(np.isfinite(a) & ~np.isfinite(single), -a, single)
    with np.errstate(invalid="ignore", divide="ignore"):
        est = np.where(count > 0, total / np.maximum(count, 1), single)
        # outside the pose set det^2 < 0: never let curvature push the estimate to >= 0
        est = np.minimum(est, -1e-6 * np.nanmax(np.abs(f), initial=0.0) - 1e-300)
    return np.where(np.isfinite(f), f, np.where(np.isfinite(est), est, np.nan))


def _sheet_title(sheet: str) -> str:
    return f"sheet {sheet} ({Sheet(sheet).det_relation})"


def _vec(v: Array) -> str:
    return "(" + ", ".join(f"{float(x):.3g}" for x in v) + ")"


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def _legend_below(fig: Figure, handles: Sequence[Handle], ncols: int) -> None:
    fig.legend(
        handles=list(handles),
        loc="outside lower center",
        ncols=max(1, min(ncols, len(handles))),
        fontsize=FONT_LEGEND,
        frameon=False,
        handlelength=3.0,
    )


def _wrap(text: str) -> str:
    """A legend entry broken into lines of at most :data:`LEGEND_CHARS` characters."""
    return textwrap.fill(text, width=LEGEND_CHARS, subsequent_indent="   ")


def _halo(width: float = CURVE_WIDTH) -> list[Any]:
    """A continuous white ribbon under a (dashed or dotted) curve, then the curve."""
    return [
        patheffects.Stroke(
            linewidth=width + HALO_WIDTH,
            foreground="white",
            dashes={"dash_offset": 0, "dash_list": None},
        ),
        patheffects.Normal(),
    ]


# ----------------------------------------------------------------------------
# framing: the valid region's box, what is in view, where the window cuts the region
# ----------------------------------------------------------------------------


def _step(t: Array) -> float:
    return float(np.ptp(t)) / max(t.size - 1, 1)


def view_box(maps: GridAxes, mask: NDArray[np.bool_]) -> Box | None:
    """The axes limits (x0, x1, y0, y1) in degrees that show the cells of ``mask``: a
    square (equal degrees on both axes, so that curves keep their shapes) centred on the
    cells' bounding box, its side the box's larger side plus :data:`ZOOM_PAD_FRACTION` of
    it on each end (at least :data:`ZOOM_PAD_STEPS` grid steps), cut to the window; None
    if ``mask`` is empty.

    This is the frame the plan figures zoom to (:mod:`dexplan.plotting.plan`), so the
    curves and legend entries of a map are those its path figures show.
    """
    idx = np.argwhere(mask)
    if idx.size == 0:
        return None
    t1, t2 = maps.theta1_deg, maps.theta2_deg
    lo1, hi1 = float(t1[idx[:, 0].min()]), float(t1[idx[:, 0].max()])
    lo2, hi2 = float(t2[idx[:, 1].min()]), float(t2[idx[:, 1].max()])
    span = max(hi1 - lo1, hi2 - lo2)
    half = max(
        0.5 * span * (1.0 + 2.0 * ZOOM_PAD_FRACTION),
        ZOOM_PAD_STEPS * max(_step(t1), _step(t2)),
    )
    c1, c2 = 0.5 * (lo1 + hi1), 0.5 * (lo2 + hi2)
    left, right, bottom, top = grid_extent(maps)
    return (
        max(c1 - half, left),
        min(c1 + half, right),
        max(c2 - half, bottom),
        min(c2 + half, top),
    )


def _set_view(ax: Axes, box: Box | None) -> None:
    if box is not None:
        ax.set_xlim(box[0], box[1])
        ax.set_ylim(box[2], box[3])


def _view(ax: Axes) -> Box:
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    return (min(x0, x1), max(x0, x1), min(y0, y1), max(y0, y1))


def _cells_in(maps: Any, box: Box) -> NDArray[np.bool_]:
    """The cells (of a grid with ``theta1_deg``, ``theta2_deg``) whose centres are in ``box``."""
    in1 = (maps.theta1_deg >= box[0]) & (maps.theta1_deg <= box[1])
    in2 = (maps.theta2_deg >= box[2]) & (maps.theta2_deg <= box[3])
    return np.asarray(in1[:, None] & in2[None, :])


def _points(cs: ContourSet | None) -> NDArray[np.float64]:
    """The vertices of a one-level contour, (n, 2)."""
    if cs is None:
        return np.zeros((0, 2))
    segs = [np.asarray(s) for s in cs.allsegs[0] if len(s)]
    return np.concatenate(segs) if segs else np.zeros((0, 2))


def _shows(cs: ContourSet | None, box: Box) -> bool:
    """Whether a drawn curve has a point inside ``box``."""
    p = _points(cs)
    inside = (p[:, 0] >= box[0]) & (p[:, 0] <= box[1]) & (p[:, 1] >= box[2]) & (p[:, 1] <= box[3])
    return bool(inside.any())


def _edge_cuts(maps: MapSet, valid: NDArray[np.bool_]) -> list[tuple[str, NDArray[np.bool_]]]:
    """The window edges that valid cells touch: (description, cells along that edge)."""
    t1, t2 = maps.theta1_deg, maps.theta2_deg
    edges = (
        (f"theta1 = {t1[0]:.4g} deg (left edge)", valid[0, :]),
        (f"theta1 = {t1[-1]:.4g} deg (right edge)", valid[-1, :]),
        (f"theta2 = {t2[0]:.4g} deg (bottom edge)", valid[:, 0]),
        (f"theta2 = {t2[-1]:.4g} deg (top edge)", valid[:, -1]),
    )
    return [(name, np.asarray(cells)) for name, cells in edges if cells.any()]


def _runs(cells: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """The runs of consecutive True entries: (first, last) index pairs."""
    d = np.diff(np.concatenate([[0], cells.astype(np.int8), [0]]))
    return list(
        zip(np.flatnonzero(d == 1).tolist(), (np.flatnonzero(d == -1) - 1).tolist(), strict=True)
    )


def _draw_cuts(ax: Axes, maps: MapSet, valid: NDArray[np.bool_]) -> tuple[str, Handle | None]:
    """Mark where the valid region runs into the window's edge with a black and white
    barber pole along the edge (half of it inside the axes); return the caption note and
    the legend entry (empty / None if nowhere)."""
    cuts = _edge_cuts(maps, valid)
    if not cuts:
        return "", None
    left, right, bottom, top = grid_extent(maps)
    t1, t2 = maps.theta1_deg, maps.theta2_deg
    h1, h2 = 0.5 * _step(t1), 0.5 * _step(t2)
    for name, cells in cuts:
        for a, b in _runs(cells):
            if name.startswith("theta1"):
                x = left if "left" in name else right
                xs, ys = [x, x], [t2[a] - h2, t2[b] + h2]
            else:
                y = bottom if "bottom" in name else top
                xs, ys = [t1[a] - h1, t1[b] + h1], [y, y]
            ax.plot(xs, ys, color="white", lw=CUT_WIDTH, solid_capstyle="butt", zorder=6)
            (pole,) = ax.plot(
                xs, ys, color="black", lw=CUT_WIDTH, ls=CUT_DASH, dash_capstyle="butt", zorder=6.1
            )
            pole.set_gid("window-cut")
    where = " and ".join(name for name, _ in cuts)
    note = (
        f"The valid region reaches the window's edge at {where} (marked black and white): "
        "it is cut by the analysis window and continues beyond it."
    )
    handle = Line2D([], [], color="black", lw=0.5 * CUT_WIDTH, ls=CUT_DASH, label=CUT_LABEL)
    return note, handle


# ----------------------------------------------------------------------------
# curves: the fold, c_n,i = 0, xi_i = 0, the geometric limits
# ----------------------------------------------------------------------------


def _numerators(sm: SheetMaps) -> Array:
    """c_n,i |det W_n| (n1, n2, n_contacts), NaN without a pose.

    This is +/- the Cramer numerator alpha_i: on one sheet (det W_n keeps its sign)
    it has the same zero set as c_n,i but stays smooth up to the fold.
    """
    solvable = _solvable(sm)[..., None]
    with np.errstate(invalid="ignore"):
        scaled = sm.frictionless_normal_forces * np.abs(sm.det_wn)[..., None]
    return np.where(solvable, scaled, np.nan)


def _same_curves(maps: MapSet) -> list[int]:
    """For each contact, the first contact whose c_n = 0 curve is the same curve.

    Two curves are the same when c_n,i and c_n,k have equal or opposite signs at
    every cell with a pose on both sheets (as c_n,1 and c_n,3 do when the palm's
    normal is parallel to gravity: then one finger force alone cannot balance the
    horizontal part of the other). Such curves are drawn once, named together.
    """
    nums = [_numerators(maps.sheets[sh]) for sh in SHEETS]
    nc = len(maps.contact_links)
    owner = list(range(nc))
    signs = []
    for i in range(nc):
        parts = [np.sign(n[..., i][np.isfinite(n[..., i])]) for n in nums]
        signs.append(np.concatenate(parts))
    for k in range(nc):
        for i in range(k):
            if owner[i] != i:
                continue
            a, b = signs[i], signs[k]
            both = (a != 0) & (b != 0)
            if (
                both.any()
                and (a[both] > 0).any()
                and (a[both] < 0).any()
                and (np.all(a[both] == b[both]) or np.all(a[both] == -b[both]))
            ):
                owner[k] = i
                break
    return owner


@dataclass(frozen=True)
class _SubGrid:
    """Part of a grid: its two axes (degrees)."""

    theta1_deg: Array
    theta2_deg: Array


def _contour_in(
    ax: Axes, grid: GridAxes, field_: NDArray[Any], box: Box, **kwargs: Any
) -> ContourSet | None:
    """:func:`contour_at` at level 0 over the part of the grid in ``box`` and
    :data:`CROP_PAD_CELLS` cells around it (curves out of view are not traced)."""
    t1, t2 = grid.theta1_deg, grid.theta2_deg
    i = np.flatnonzero((t1 >= box[0]) & (t1 <= box[1]))
    j = np.flatnonzero((t2 >= box[2]) & (t2 <= box[3]))
    if i.size == 0 or j.size == 0:
        return None
    a, b = max(int(i[0]) - CROP_PAD_CELLS, 0), min(int(i[-1]) + CROP_PAD_CELLS + 1, t1.size)
    c, d = max(int(j[0]) - CROP_PAD_CELLS, 0), min(int(j[-1]) + CROP_PAD_CELLS + 1, t2.size)
    sub = _SubGrid(t1[a:b], t2[c:d])
    return contour_at(ax, sub, np.asarray(field_)[a:b, c:d], 0.0, **kwargs)


def _draw_fold(ax: Axes, maps: MapSet, sm: SheetMaps, box: Box) -> ContourSet | None:
    return _contour_in(
        ax,
        maps,
        fold_field(sm.det_wn),
        box,
        colors=FOLD_COLOUR,
        linewidths=FOLD_WIDTH,
        zorder=FOLD_ZORDER,
    )


def _fold_handle() -> Line2D:
    return Line2D(
        [],
        [],
        color=FOLD_COLOUR,
        lw=FOLD_WIDTH,
        label="fold: det W_n = 0, label 2 (singular; no grid cell lies on it)",
    )


def _contact_curve(
    ax: Axes, maps: MapSet, field_: Array, box: Box, colour: str, dash: Any, zorder: float
) -> ContourSet | None:
    cs = _contour_in(
        ax,
        maps,
        field_,
        box,
        colors=colour,
        linestyles=[dash],
        linewidths=CURVE_WIDTH,
        zorder=zorder,
    )
    if cs is not None:
        cs.set_path_effects(_halo())
    return cs


def _distance_to(p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
    """For each point of ``p``, its distance to the nearest point of ``q`` (deg)."""
    out = np.empty(p.shape[0])
    for a in range(0, p.shape[0], 512):
        d = p[a : a + 512, None, :] - q[None, :, :]
        out[a : a + 512] = np.sqrt((d * d).sum(-1)).min(axis=1)
    return out


@dataclass
class _CnCurves:
    """The c_n = 0 curves of a figure: which contacts are drawn (each with the contacts
    whose curve is the same), and what was seen of them."""

    maps: MapSet
    owner: list[int]
    shown: dict[int, bool] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def drawn(self) -> list[int]:
        return [i for i in range(len(self.owner)) if self.owner[i] == i]

    def members(self, i: int) -> list[int]:
        return [k for k in range(len(self.owner)) if self.owner[k] == i]

    def name(self, i: int) -> str:
        return " = ".join(f"c_n,{k + 1}" for k in self.members(i)) + " = 0"

    def draw(
        self,
        ax: Axes,
        sheet: str,
        fold: ContourSet | None,
        box: Box,
        *,
        zorder: float = CURVE_ZORDER,
    ) -> None:
        sm = self.maps.sheets[sheet]
        nums = _numerators(sm)
        fold_pts = _points(fold)
        for i in self.drawn:
            colour = CONTACT_COLOURS[i % len(CONTACT_COLOURS)]
            cs = _contact_curve(ax, self.maps, nums[..., i], box, colour, CN_DASH, zorder)
            self.shown[i] = self.shown.get(i, False) or _shows(cs, box)
            note = self._along_fold(i, sheet, _points(cs), fold_pts, box)
            if note:
                self.notes.append(note)

    def _along_fold(
        self, i: int, sheet: str, pts: NDArray[np.float64], fold_pts: NDArray[np.float64], box: Box
    ) -> str:
        """The caption's note for a curve whose part in view runs along the fold ("" if
        it does not): the largest distance, the theta1 range and, when every cell where
        that force is negative lies that close to the fold, that it is negative only in
        the strip between them."""
        inside = (
            (pts[:, 0] >= box[0])
            & (pts[:, 0] <= box[1])
            & (pts[:, 1] >= box[2])
            & (pts[:, 1] <= box[3])
        )
        pts = pts[inside]
        if pts.shape[0] == 0 or fold_pts.shape[0] == 0:
            return ""
        d = _distance_to(pts, fold_pts)
        near = d <= FOLD_NEAR_DEG
        if near.mean() < FOLD_NEAR_SHARE:
            return ""
        on = pts[near]
        text = (
            f"{self.name(i)} ({self._who(i)}) runs along the fold here, at most "
            f"{_fmt(float(d[near].max()))} deg from it (theta1 {on[:, 0].min():.0f}.."
            f"{on[:, 0].max():.0f}, theta2 {on[:, 1].min():.0f}..{on[:, 1].max():.0f} deg): "
            "it is drawn over the fold"
        )
        if self._negative_only_near_fold(i, sheet):
            text += f", and c_n,{i + 1} < 0 only in the thin strip between them"
        return text + "."

    def _negative_only_near_fold(self, i: int, sheet: str) -> bool:
        from scipy import ndimage

        sm = self.maps.sheets[sheet]
        pose = _solvable(sm)
        with np.errstate(invalid="ignore"):
            negative = pose & (sm.frictionless_normal_forces[..., i] < 0.0)
        if not negative.any() or pose.all():
            return False
        step = min(_step(self.maps.theta1_deg), _step(self.maps.theta2_deg))
        dist = ndimage.distance_transform_edt(pose) * step
        return bool(dist[negative].max() <= FOLD_NEAR_DEG)

    def _who(self, i: int) -> str:
        return " and ".join(self.maps.contact_label(k) for k in self.members(i))

    def handles(self) -> list[Handle]:
        out: list[Handle] = []
        for i in self.drawn:
            if self.shown.get(i):
                out.append(
                    Line2D(
                        [],
                        [],
                        color=CONTACT_COLOURS[i % len(CONTACT_COLOURS)],
                        ls=CN_DASH,
                        lw=CURVE_WIDTH,
                        label=_wrap(f"{self.name(i)}: {self._who(i)}"),
                    )
                )
        return out


LimitKey = tuple[int, str]


@dataclass
class _Limits:
    """The geometric limits of a figure: one colour and tint per limit (by
    :attr:`~dexplan.maps.structure.GeometricLimit.key`, the same on both sheets), given
    in the order the limits come into a view (so that the few in view never share one),
    and which limits showed cells or curves in view."""

    structure: MapStructure
    slot: dict[LimitKey, int] = field(default_factory=dict)
    limit: dict[LimitKey, GeometricLimit] = field(default_factory=dict)
    cells_shown: set[LimitKey] = field(default_factory=set)
    #: the limits whose curve showed in a view: curve owner -> the limits on that curve
    curves: dict[LimitKey, list[LimitKey]] = field(default_factory=dict)

    def prepare(self, views: Sequence[tuple[str, Box]]) -> None:
        """Give colours to the limits of the sheets: first those with cells or a curve in
        the sheet's view, then the rest (seen only if a view is changed later)."""
        first: list[GeometricLimit] = []
        rest: list[GeometricLimit] = []
        for sheet, box in views:
            ss = self.structure.sheets[sheet]
            view = _cells_in(self.structure, box)
            for k, lim in enumerate(ss.limits):
                m = ss.margins[..., k][view]
                with np.errstate(invalid="ignore"):
                    seen = bool((ss.cause[view] == k).any() or ((m > 0).any() and (m < 0).any()))
                (first if seen else rest).append(lim)
        for lim in first + rest:
            self.limit.setdefault(lim.key, lim)
            self.slot.setdefault(lim.key, len(self.slot))

    def colour(self, key: LimitKey) -> str:
        return LIMIT_COLOURS[self.slot[key] % len(LIMIT_COLOURS)]

    def tint(self, key: LimitKey) -> str:
        return LIMIT_TINTS[self.slot[key] % len(LIMIT_TINTS)]

    def tint_cells(
        self, ax: Axes, maps: MapSet, sheet: str, box: Box
    ) -> tuple[NDArray[np.bool_], bool]:
        """Tint the infeasible cells with a pose by their first failing limit; return the
        infeasible cells with a pose left untinted (on the structure's grid) and whether
        some tinted cell is in ``box``."""
        st = self.structure
        ss = st.sheets[sheet]
        s1, s2 = st.stride
        sm = maps.sheets[sheet]
        infeasible = (sm.label[::s1, ::s2] == INFEASIBLE) & _solvable(sm)[::s1, ::s2]
        target = infeasible & (ss.cause >= 0)
        codes = np.full(ss.cause.shape, -1, dtype=np.int16)
        tints: list[str] = []
        view = _cells_in(st, box)
        seen = False
        for k, lim in enumerate(ss.limits):
            cells = target & (ss.cause == k)
            if cells.any():
                codes[cells] = len(tints)
                tints.append(self.tint(lim.key))
                if (cells & view).any():
                    self.cells_shown.add(lim.key)
                    seen = True
        if tints:
            bounds = np.arange(len(tints) + 1) - 0.5
            show_grid(
                ax,
                st,
                np.ma.masked_less(codes, 0),
                cmap=ListedColormap(tints),
                norm=BoundaryNorm(bounds, len(tints)),
            )
        return np.asarray(infeasible & ~target), seen

    def draw_curves(self, ax: Axes, sheet: str, box: Box) -> None:
        """Draw each distinct zero curve of the sheet's limits (solid, white halo)."""
        st = self.structure
        ss = st.sheets[sheet]
        for k, lim in enumerate(ss.limits):
            if ss.same_curve[k] != k:
                continue
            cs = _contour_in(
                ax,
                st,
                ss.margins[..., k],
                box,
                colors=self.colour(lim.key),
                linewidths=LIMIT_WIDTH,
                zorder=LIMIT_ZORDER,
            )
            if cs is None:
                continue
            if _shows(cs, box):
                on = self.curves.setdefault(lim.key, [])
                for m in range(len(ss.limits)):
                    if ss.same_curve[m] == k and ss.limits[m].key not in on:
                        on.append(ss.limits[m].key)

    def _curve_text(self, owner: LimitKey) -> str:
        lims = [self.limit[m] for m in self.curves[owner]]
        eq = " = ".join(f"{m.symbol}" for m in lims)
        return f"{' = '.join(m.curve for m in lims)}, {eq} = 0"

    def handles(self, *, cells: bool) -> list[Handle]:
        """Legend entries: with ``cells``, per limit whose cells are in view a tinted box
        edged in the colour of its curve (if the curve is in view too); then the curves
        of the other limits in view."""
        out: list[Handle] = []
        owner_of = {m: owner for owner, ms in self.curves.items() for m in ms}
        named: set[LimitKey] = set()
        for key in sorted(self.slot, key=self.slot.__getitem__):
            if not (cells and key in self.cells_shown):
                continue
            lim = self.limit[key]
            owner = owner_of.get(key)
            label = f"1 infeasible: {lim.violated}"
            if owner is not None:
                named.add(owner)
                label += f" (boundary: {self._curve_text(owner)})"
            out.append(
                Patch(
                    facecolor=self.tint(key),
                    edgecolor=self.colour(owner) if owner is not None else "0.4",
                    linewidth=LIMIT_WIDTH if owner is not None else 0.8,
                    label=_wrap(label),
                )
            )
        for owner in sorted(self.curves, key=self.slot.__getitem__):
            if owner not in named:
                out.append(
                    Line2D(
                        [],
                        [],
                        color=self.colour(owner),
                        lw=LIMIT_WIDTH,
                        label=_wrap(self._curve_text(owner)),
                    )
                )
        return out


# ----------------------------------------------------------------------------
# fig. 2: labels
# ----------------------------------------------------------------------------


def plot_labels(maps: MapSet, *, zoom: bool = True) -> Figure:
    """The paper's figure 2: the label of every grid cell, both sheets side by side.

    Sheet "+" is on the left, "-" on the right. Each panel shows the labels
    (1 infeasible, 3 unstable, 4 valid; label 2 is a curve) as an image, with the
    infeasible cells that have a pose tinted by the geometric limit they break first
    (:mod:`dexplan.maps.structure`; needs the scene, so only for maps computed in this
    process), and the curves that bound the labels: the fold where the two sheets meet
    (det W_n = 0, the edge of the set of joint angles that have a pose, which is where
    label 2 lives) solid black; each contact's c_n,i = 0 (frictionless normal force zero)
    dashed in the contact's colour, curves that coincide everywhere (see
    :func:`_same_curves`) drawn once and named together; each geometric limit solid in its
    own colour. One legend below the panels names what the views show, each entry once;
    a caption under each panel gives its notes (a region cut by the window, a curve
    along the fold).

    Parameters
    ----------
    maps : MapSet
    zoom : bool, default True
        Show each sheet's valid region and a margin (:func:`view_box`) instead of the
        whole window (a sheet without valid cells shows the whole window).

    Returns
    -------
    matplotlib.figure.Figure
        Two axes (sheet "+", sheet "-") and one figure legend.
    """
    fig = new_figure(13.5, 8.2)
    axes = fig.subplots(1, 2)
    # code 0: label 1 without a pose (drawn white), codes 1-4: the labels
    cmap = ListedColormap([NO_POSE_COLOUR, *(LABEL_COLOURS[k] for k in (1, 2, 3, 4))])
    norm = BoundaryNorm([-0.5, 0.5, 1.5, 2.5, 3.5, 4.5], cmap.N)
    st = maps.structure
    limits = _Limits(st) if st is not None else None
    curves = _CnCurves(maps, _same_curves(maps))
    present: set[int] = set()
    untinted = False
    fold_shown = False
    cut_handle: Handle | None = None
    for ax, sheet in zip(axes, SHEETS, strict=True):
        angle_axes(ax, maps)
        if zoom:
            _set_view(ax, view_box(maps, maps.sheets[sheet].valid))
    if limits is not None:
        limits.prepare([(sheet, _view(ax)) for ax, sheet in zip(axes, SHEETS, strict=True)])
    for ax, sheet in zip(axes, SHEETS, strict=True):
        sm = maps.sheets[sheet]
        codes = np.where(_solvable(sm), sm.label, 0)
        show_grid(ax, maps, codes, cmap=cmap, norm=norm)
        view = _view(ax)
        in_view = _cells_in(maps, view)
        present.update(int(c) for c in np.unique(codes[in_view]))
        lines: list[str] = [_shown_text(maps, view, zoom)]
        if limits is not None:
            left, tinted = limits.tint_cells(ax, maps, sheet, view)
            s1, s2 = limits.structure.stride
            untinted |= bool((left & in_view[::s1, ::s2]).any())
            if tinted:
                lines.append("Infeasible cells are tinted by the first limit they break.")
        else:
            untinted |= bool(((codes == INFEASIBLE) & in_view).any())
            lines.append(NO_STRUCTURE_NOTE)
        fold = _draw_fold(ax, maps, sm, view)
        fold_shown |= _shows(fold, view)
        n_notes = len(curves.notes)
        curves.draw(ax, sheet, fold, view)
        if limits is not None:
            limits.draw_curves(ax, sheet, view)
        note, handle = _draw_cuts(ax, maps, sm.valid)
        cut_handle = cut_handle or handle
        n_valid = int(sm.valid.sum())
        ax.set_title(f"{_sheet_title(sheet)}: {n_valid} valid cells", fontsize=FONT_LABEL)
        if n_valid == 0:
            message(ax, f"no valid configurations on sheet {sheet}")
        add_caption(ax, [*lines, note, *curves.notes[n_notes:]])
    n1, n2 = maps.shape
    fig.suptitle(
        f"Grasp labels (paper fig. 2), frictionless: scene {maps.scene_name!r}, grid {n1} x {n2}",
        fontsize=FONT_TITLE,
    )
    handles = _label_handles(present, untinted=untinted)
    if limits is not None:
        handles += limits.handles(cells=True)
    if fold_shown:
        handles.append(_fold_handle())
    handles += curves.handles()
    if cut_handle is not None:
        handles.append(cut_handle)
    _legend_below(fig, handles, ncols=2)
    return fig


#: The caption's words where the geometric limits are not known.
NO_STRUCTURE_NOTE: Final = (
    "Geometric limits and causes of infeasibility not shown: the maps were read from a "
    "file, without their scene."
)


def _shown_text(maps: MapSet, view: Box, zoom: bool) -> str:
    """The caption's words for what part of the window a panel shows."""
    left, right, bottom, top = grid_extent(maps)
    t1, t2 = maps.theta1_deg, maps.theta2_deg
    window = f"theta1 {t1[0]:.4g}..{t1[-1]:.4g}, theta2 {t2[0]:.4g}..{t2[-1]:.4g} deg"
    whole = np.allclose(view, (left, right, bottom, top))
    if whole or not zoom:
        return f"The whole window: {window}."
    return (
        f"Shown: theta1 {view[0]:.0f}..{view[1]:.0f}, theta2 {view[2]:.0f}..{view[3]:.0f} deg "
        f"(the valid region and a margin) of the window {window}."
    )


def _label_handles(present: set[int], *, untinted: bool) -> list[Handle]:
    """The label entries of the labels in view (image codes: 0 no pose, 1-4 labels)."""
    out: list[Handle] = []
    if VALID in present:
        out.append(Patch(facecolor=LABEL_COLOURS[4], edgecolor="0.4", label="4 valid"))
    if UNSTABLE in present:
        out.append(
            Patch(facecolor=LABEL_COLOURS[3], edgecolor="0.4", label="3 unstable: some c_n < 0")
        )
    if SINGULAR in present:
        out.append(Patch(facecolor=LABEL_COLOURS[2], edgecolor="0.4", label="2 singular"))
    if INFEASIBLE in present and untinted:
        out.append(
            Patch(facecolor=LABEL_COLOURS[1], edgecolor="0.4", label="1 infeasible (geometry)")
        )
    if 0 in present:
        out.append(Patch(facecolor=NO_POSE_COLOUR, edgecolor="0.4", label="1 infeasible: no pose"))
    return out


# ----------------------------------------------------------------------------
# fig. 3: the valid region
# ----------------------------------------------------------------------------


def _components_text(summary: dict[str, Any]) -> str:
    """The components of a sheet's region for a caption: those of several cells with their
    sizes (the largest three), then the isolated cells apart, e.g. "1 connected
    component of 6958 cells + 4 isolated cells" (the planner's connectivity: see
    :mod:`dexplan.maps.topology`)."""
    sizes = [int(c["cells"]) for c in summary["components"] if int(c["cells"]) > 1]
    isolated = int(summary["isolated_cells"])
    parts = []
    if sizes:
        shown = ", ".join(str(k) for k in sizes[:3]) + (", ..." if len(sizes) > 3 else "")
        parts.append(f"{_plural(len(sizes), 'connected component')} of {shown} cells")
    if isolated or not sizes:
        parts.append(_plural(isolated, "isolated cell"))
    return " + ".join(parts)


def plot_valid_region(maps: MapSet, *, sheet: str = "+", zoom: bool = True) -> Figure:
    """The paper's figure 3: the valid region (label 4) of one sheet at full resolution.

    Valid cells are vermillion, cells with a pose that are not valid grey, cells
    without a pose white; the outline of the valid region (holes included) is black.
    The curves that bound it are drawn as in :func:`plot_labels`: the fold, each
    contact's c_n,i = 0 and each geometric limit in view. The caption gives the
    connected components (with their sizes; single cells, which the planner can neither
    reach nor leave, counted apart as isolated cells), holes and area from
    :func:`dexplan.maps.region_summary`, and whether the window cuts the region.

    Parameters
    ----------
    maps : MapSet
    sheet : {"+", "-"}
    zoom : bool, default True
        Show the valid region and a margin (:func:`view_box`) instead of the whole window.

    Returns
    -------
    matplotlib.figure.Figure
        One axes and a figure legend.
    """
    sh = check_sheet(sheet)
    sm = maps.sheets[sh]
    fig = new_figure(7.5, 9.0)
    ax = fig.subplots()
    solvable = _solvable(sm)
    valid = sm.valid
    category = np.where(valid, 2, np.where(solvable, 1, 0))
    cmap = ListedColormap([NO_POSE_COLOUR, NOT_VALID_COLOUR, VALID_COLOUR])
    show_grid(ax, maps, category, cmap=cmap, norm=BoundaryNorm([-0.5, 0.5, 1.5, 2.5], 3))
    cell_outline(ax, maps, valid, **OUTLINE_STYLE, zorder=OUTLINE_ZORDER)
    angle_axes(ax, maps)
    if zoom:
        _set_view(ax, view_box(maps, valid))
    view = _view(ax)
    fold = _draw_fold(ax, maps, sm, view)
    curves = _CnCurves(maps, _same_curves(maps))
    curves.draw(ax, sh, fold, view)
    st = maps.structure
    limits = _Limits(st) if st is not None else None
    if limits is not None:
        limits.prepare([(sh, view)])
        limits.draw_curves(ax, sh, view)
    cut_note, cut_handle = _draw_cuts(ax, maps, valid)
    summary = region_summary(maps)["sheets"][sh]
    n_valid = int(valid.sum())
    n1, n2 = maps.shape
    if n_valid == 0:
        message(ax, f"no valid configurations on sheet {sh}")
        detail = "no valid cells"
    else:
        area = n_valid * maps.cell_area_deg2
        detail = (
            f"{n_valid} valid cells = {area:.4g} deg² ({100.0 * n_valid / (n1 * n2):.3g} % "
            f"of the window): {_components_text(summary)}, "
            f"{_plural(summary['n_holes'], 'hole')}"
        )
    ax.set_title(f"Valid region (paper fig. 3): sheet {sh}", fontsize=FONT_TITLE)
    lines = [
        f"Scene {maps.scene_name!r}, grid {n1} x {n2}: {detail}.",
        _shown_text(maps, view, zoom),
        cut_note,
        *curves.notes,
    ]
    if limits is None:
        lines.append(NO_STRUCTURE_NOTE)
    add_caption(ax, lines)
    in_view = _cells_in(maps, view)
    shown_cats = {int(c) for c in np.unique(category[in_view])}
    handles: list[Handle] = []
    if 2 in shown_cats:
        handles.append(Patch(facecolor=VALID_COLOUR, edgecolor="0.4", label="4 valid"))
    if 1 in shown_cats:
        handles.append(
            Patch(facecolor=NOT_VALID_COLOUR, edgecolor="0.4", label="pose exists, not valid (1-3)")
        )
    if 0 in shown_cats:
        handles.append(
            Patch(facecolor=NO_POSE_COLOUR, edgecolor="0.4", label=f"no pose on sheet {sh}")
        )
    if n_valid:
        handles.append(Line2D([], [], color="black", lw=1.3, label="outline of the valid region"))
    if _shows(fold, view):
        handles.append(_fold_handle())
    handles += curves.handles()
    if limits is not None:
        handles += limits.handles(cells=False)
    if cut_handle is not None:
        handles.append(cut_handle)
    _legend_below(fig, handles, ncols=1 if len(handles) > 6 else 2)
    return fig


# ----------------------------------------------------------------------------
# figs. 4, 6, 7, 8: quantities over the valid region
# ----------------------------------------------------------------------------


def _check_index(index: int | None, n: int, what: str, default: int) -> int:
    if index is None:
        return default
    if isinstance(index, bool) or not isinstance(index, int | np.integer) or not 0 <= index < n:
        raise ConfigurationError(f"index must be a {what} index in 0..{n - 1}, got {index!r}")
    return int(index)


def _select(
    maps: MapSet, sm: SheetMaps, quantity: str, index: int | None
) -> tuple[Array, str, str]:
    """(values, figure title, colour-bar label) for one quantity."""
    if quantity == "mu_max":
        if index is not None:
            raise ConfigurationError(f"index is not used for quantity 'mu_max', got {index!r}")
        return sm.mu_max, "Friction bound mu_max (paper fig. 4)", "mu_max (dimensionless)"
    if quantity == "velocity_margin_deg":
        if index is not None:
            raise ConfigurationError(
                f"index is not used for quantity 'velocity_margin_deg', got {index!r}"
            )
        return (
            sm.velocity_margin_deg,
            "Velocity margin (paper fig. 6)",
            "velocity margin (deg): joint-velocity error bound",
        )
    if quantity == "normal_force":
        nc = len(maps.contact_links)
        palm = [i for i, link in enumerate(maps.contact_links) if link == "palm"]
        i = _check_index(index, nc, "contact", palm[0] if palm else 0)
        return (
            sm.normal_forces[..., i],
            f"Normal force at {maps.contact_label(i)} (fig. 7)",
            f"normal force c_n,{i + 1} (N; scene units), log scale",
        )
    if quantity == "joint_torque":
        nj = len(maps.finger_names)
        j = _check_index(index, nj, "finger", nj - 1)
        return (
            sm.joint_torques[..., j],
            f"Joint torque, {maps.finger_names[j]} (fig. 8)",
            f"joint torque tau_{j + 1} (N m; scene units), counter-clockwise > 0",
        )
    raise ConfigurationError(f"quantity must be one of {', '.join(QUANTITIES)}, got {quantity!r}")


Extend = Literal["neither", "both", "min", "max"]


def _extend(vals: Array, lo: float, hi: float) -> Extend:
    below = bool(vals.size and vals.min() < lo)
    above = bool(vals.size and vals.max() > hi)
    return "both" if below and above else "min" if below else "max" if above else "neither"


def _widen(lo: float, hi: float) -> tuple[float, float]:
    if hi > lo:
        return lo, hi
    pad = abs(hi) * 0.05 or 1.0
    return lo - pad, hi + pad


def _nth(p: float) -> str:
    """``"2nd"``, ``"98th"``, ``"99th"``: a percentile as words say it."""
    n = f"{p:g}"
    if n.endswith("1") and not n.endswith("11"):
        return n + "st"
    if n.endswith("2") and not n.endswith("12"):
        return n + "nd"
    if n.endswith("3") and not n.endswith("13"):
        return n + "rd"
    return n + "th"


def _colour_scale(quantity: str, vals: Array) -> tuple[Normalize, Colormap, Extend, str]:
    """The norm, colour map, colour-bar arrows and the caption's words for the scale.

    mu_max and the margin: linear from 0 to the 99th percentile. Normal forces: a log
    scale between the 2nd and 98th percentiles of the positive values (forces span
    orders of magnitude: ~1e-3 to ~300 N in the default scene). Joint torques: a
    two-slope scale centred at 0 (red counter-clockwise, blue clockwise) between the
    2nd and 98th percentiles, so that a small negative range and a large positive one
    each get half the colours; one-signed torques get a linear scale.
    """
    viridis = colormaps["viridis"]
    lo_p, hi_p = ROBUST_PERCENTILES
    if vals.size == 0:
        return Normalize(0.0, 1.0), viridis, "neither", ""
    if quantity in ("mu_max", "velocity_margin_deg"):
        lo, hi = _widen(0.0, float(np.percentile(vals, BOUNDED_TOP_PERCENTILE)))
        ext = _extend(vals, lo, hi)
        words = f"linear colour scale from 0 to the {_nth(BOUNDED_TOP_PERCENTILE)} percentile"
        return Normalize(lo, hi), viridis, ext, f"{words} ({_fmt(hi)})"
    if quantity == "normal_force":
        pos = vals[vals > 0.0]
        if pos.size == 0:
            lo, hi = 1e-3, 1.0
        else:
            lo, hi = (float(p) for p in np.percentile(pos, ROBUST_PERCENTILES))
            if not hi > lo:
                lo, hi = lo / 2.0, lo * 2.0
        ext = _extend(vals, lo, hi)
        words = (
            f"log colour scale, {_nth(lo_p)} to {_nth(hi_p)} percentile ({_fmt(lo)} to {_fmt(hi)})"
        )
        return LogNorm(lo, hi), viridis, ext, words
    lo, hi = (float(p) for p in np.percentile(vals, ROBUST_PERCENTILES))
    if vals.min() < 0.0 < vals.max():
        lo = lo if lo < 0.0 else float(vals.min())
        hi = hi if hi > 0.0 else float(vals.max())
        words = (
            f"two-slope colour scale centred at 0: {_fmt(lo)} to 0 and 0 to {_fmt(hi)} "
            f"({_nth(lo_p)} to {_nth(hi_p)} percentile) each take half of the colours"
        )
        return TwoSlopeNorm(0.0, lo, hi), colormaps["RdBu_r"], _extend(vals, lo, hi), words
    lo, hi = _widen(lo, hi)
    # one sign only: the red (counter-clockwise) or the blue half of the diverging map
    cmap = colormaps["Reds"] if lo >= 0.0 else colormaps["Blues_r"] if hi <= 0.0 else viridis
    words = f"linear colour scale, {_nth(lo_p)} to {_nth(hi_p)} percentile"
    return Normalize(lo, hi), cmap, _extend(vals, lo, hi), words


def _beyond_mu_max(maps: MapSet, sm: SheetMaps) -> NDArray[np.bool_]:
    """Valid cells where the map set's mu exceeds mu_max (there the all-sliding mode at
    that mu is not the motion: its forces are not the grasp's)."""
    if maps.mu <= 0.0:
        return np.zeros(sm.label.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        return np.asarray(sm.valid & ~(sm.mu_max >= maps.mu))


def _draw_masked(ax: Axes, maps: MapSet, masked: NDArray[np.bool_]) -> None:
    """The masked cells: white, hatched, outlined (black on a white halo)."""
    show_grid(
        ax,
        maps,
        np.ma.masked_where(~masked, np.ones(masked.shape)),
        cmap=ListedColormap([MASKED_COLOUR]),
        norm=Normalize(0.0, 2.0),
    )
    z = np.where(masked, 1.0, 0.0)
    ax.contourf(
        maps.theta1_deg,
        maps.theta2_deg,
        z.T,
        levels=[0.5, 1.5],
        colors="none",
        hatches=[MU_LIMIT_HATCH],
        zorder=3,
    )
    cell_outline(ax, maps, masked, colors="0.3", linewidths=0.8, zorder=4)


def plot_quantity(
    maps: MapSet,
    quantity: str,
    *,
    sheet: str = "+",
    index: int | None = None,
    zoom: bool = True,
) -> Figure:
    """A quantity over the valid region of one sheet (paper figs. 4, 6, 7, 8).

    Parameters
    ----------
    maps : MapSet
    quantity : {"mu_max", "velocity_margin_deg", "normal_force", "joint_torque"}
        ``mu_max``: friction bound (fig. 4); ``velocity_margin_deg``: joint-velocity
        error bound (fig. 6); ``normal_force``: c_n of contact ``index`` at the map
        set's mu (fig. 7); ``joint_torque``: torque of finger ``index`` at the map
        set's mu (fig. 8).
    sheet : {"+", "-"}
    index : int, optional
        Contact index (0-based) for ``normal_force`` (default: the palm contact, as
        in the paper's fig. 7, else contact 0); finger index for ``joint_torque``
        (default: the last finger, the paper's joint 2). Must be None otherwise.
    zoom : bool, default True
        Show the valid region and a margin (:func:`view_box`) instead of the whole window.

    Returns
    -------
    matplotlib.figure.Figure
        Two axes (the map and its colour bar), a caption and a figure legend.

    Notes
    -----
    Cells outside the valid region are light grey. The colour scale
    (:func:`_colour_scale`): mu_max and the margin linear from 0 to the 99th percentile
    over the valid region, normal forces logarithmic and joint torques two-slope about 0,
    both between the 2nd and 98th percentiles; the colour bar's arrows mark values beyond.
    The mu_max and margin maps draw each contact's xi_i = 0 (the contact rolls for the map's
    direction: the all-sliding mode does not exist there, mu_max and the margin are 0 on
    it and jump across it). Forces and torques at mu > 0 are those of the all-sliding mode
    of the map's direction, which is the motion only where mu <= mu_max: elsewhere the
    cells are masked (white, hatched), out of the colour scale. Cells where mu_max is
    unbounded are white, outlined.
    """
    sh = check_sheet(sheet)
    sm = maps.sheets[sh]
    values, heading, cbar_label = _select(maps, sm, quantity, index)
    valid = sm.valid
    friction = quantity in ("normal_force", "joint_torque")
    masked = _beyond_mu_max(maps, sm) if friction else np.zeros(valid.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        drawn = valid & np.isfinite(values) & ~masked
        unbounded = valid & np.isposinf(values)
    vals = values[drawn]
    norm, cmap, extend, scale_words = _colour_scale(quantity, vals)

    fig = new_figure(7.5, 9.0)
    ax: Axes = fig.subplots()
    ax.set_facecolor(NOT_VALID_COLOUR)
    shown = np.where(drawn, values, 0.0)
    if isinstance(norm, LogNorm) and norm.vmin is not None:
        # zero or negative forces (none at a valid point below mu_max) get the "under" colour
        shown = np.where(drawn & (shown <= 0.0), 0.5 * norm.vmin, shown)
    im = show_grid(ax, maps, np.ma.masked_where(~drawn, shown), cmap=cmap, norm=norm)
    handles: list[Handle] = [
        Patch(facecolor=NOT_VALID_COLOUR, edgecolor="0.4", label="not valid (labels 1-3)"),
        Line2D([], [], color="black", lw=1.3, label="outline of the valid region"),
    ]
    angle_axes(ax, maps)
    if zoom:
        _set_view(ax, view_box(maps, valid))
    view = _view(ax)
    if unbounded.any():
        handles.append(_draw_unbounded(ax, maps, unbounded))
    if quantity == "joint_torque":
        handles += _draw_zero_curve(ax, maps, values, drawn, vals, view)
    notes: list[str] = []
    if masked.any():
        _draw_masked(ax, maps, masked)
        n_masked, n_valid = int(masked.sum()), int(valid.sum())
        handles.append(
            Patch(
                facecolor=MASKED_COLOUR,
                edgecolor="0.2",
                hatch=MU_LIMIT_HATCH,
                label=f"masked: mu = {maps.mu:g} > mu_max",
            )
        )
        notes.append(
            f"Masked (white, hatched): {n_masked} of {n_valid} valid cells "
            f"({100.0 * n_masked / max(n_valid, 1):.0f} %) where mu = {maps.mu:g} > mu_max; "
            "there the all-sliding mode at this mu is not the motion (a contact sticks or "
            "separates, or the grasp jams: see the contact-mode map), so its forces and "
            "torques are not drawn."
        )
    if quantity in ("mu_max", "velocity_margin_deg"):
        xi_handles = _draw_rolling_curves(ax, maps, sm, view)
        handles += xi_handles
        if xi_handles and quantity == "mu_max":
            notes.append(
                "Dotted: xi_i = 0, where contact i rolls for this direction: the all-sliding "
                "mode does not exist there (mu_max = 0), and across it the slip and the "
                "friction of contact i reverse, so mu_max jumps."
            )
        elif xi_handles:
            notes.append(
                "Dotted: xi_i = 0, where contact i rolls for this direction: the margin (how "
                "far the joint-velocity direction may turn before some xi_i changes sign) is "
                "0 there."
            )
    cell_outline(ax, maps, valid, **OUTLINE_STYLE, zorder=OUTLINE_ZORDER)
    cut_note, cut_handle = _draw_cuts(ax, maps, valid)
    if cut_handle is not None:
        handles.append(cut_handle)
    _colour_bar(fig, ax, im, extend, cbar_label)
    if not valid.any():
        message(ax, f"no valid configurations on sheet {sh}")
    ax.set_title(f"{heading}: sheet {sh}", fontsize=FONT_TITLE)
    lines = [
        _context(maps, quantity, vals, bool(unbounded.any()), scale_words),
        *notes,
        cut_note,
    ]
    add_caption(ax, lines)
    _legend_below(fig, handles, ncols=2)
    return fig


def _context(maps: MapSet, quantity: str, vals: Array, unbounded: bool, scale: str) -> str:
    """The caption's first paragraph: what the map is of, its range and colour scale."""
    direction = f"joint velocity direction {_vec(maps.joint_velocity)}"
    if quantity in ("mu_max", "velocity_margin_deg"):
        context = f"for the {direction}"
    elif maps.mu == 0.0:
        context = "mu = 0 (frictionless; the same for every joint velocity)"
    else:
        context = (
            f"mu = {maps.mu:g}, in the all-sliding (3S) mode of the {direction} (friction "
            "opposing each contact's slip)"
        )
    text = f"Scene {maps.scene_name!r}, {context}."
    if vals.size:
        where = "the valid region" + (" (finite cells)" if unbounded else "")
        if quantity in ("normal_force", "joint_torque") and maps.mu > 0.0:
            where += ", unmasked"
        text += (
            f" Over {where}: min {_fmt(float(vals.min()))}, median "
            f"{_fmt(float(np.median(vals)))}, max {_fmt(float(vals.max()))}; {scale}."
        )
    return text


def _draw_unbounded(ax: Axes, maps: MapSet, unbounded: NDArray[np.bool_]) -> Patch:
    """The cells where mu_max is unbounded, white and outlined; their legend entry."""
    show_grid(
        ax,
        maps,
        np.ma.masked_where(~unbounded, np.ones(unbounded.shape)),
        cmap=ListedColormap([UNBOUNDED_COLOUR]),
        norm=Normalize(0.0, 2.0),
    )
    cell_outline(ax, maps, unbounded, colors="0.25", linewidths=0.9, linestyles="dotted", zorder=3)
    return Patch(
        facecolor=UNBOUNDED_COLOUR,
        edgecolor="0.25",
        linestyle="dotted",
        label=f"mu_max unbounded ({int(unbounded.sum())} cells)",
    )


def _near(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``mask`` and its 8 neighbours."""
    from scipy import ndimage

    return np.asarray(ndimage.binary_dilation(mask, structure=np.ones((3, 3), dtype=bool)))


def _draw_rolling_curves(ax: Axes, maps: MapSet, sm: SheetMaps, view: Box) -> list[Handle]:
    """Each contact's xi_i = 0 over the valid region (and one cell around it, so that the
    curves reach its outline); the legend entries of those in view."""
    near = _near(sm.valid)
    out: list[Handle] = []
    for i in range(sm.xi.shape[-1]):
        colour = CONTACT_COLOURS[i % len(CONTACT_COLOURS)]
        xi = np.where(near, sm.xi[..., i], np.nan)
        cs = _contact_curve(ax, maps, xi, view, colour, XI_DASH, CURVE_ZORDER)
        if _shows(cs, view):
            out.append(
                Line2D(
                    [],
                    [],
                    color=colour,
                    ls=XI_DASH,
                    lw=CURVE_WIDTH,
                    label=f"xi_{i + 1} = 0: {maps.contact_label(i)} rolls",
                )
            )
    return out


def _draw_zero_curve(
    ax: Axes, maps: MapSet, values: Array, drawn: NDArray[np.bool_], vals: Array, box: Box
) -> list[Handle]:
    """The zero curve of a torque that changes sign over the cells drawn; its legend entry."""
    if not (vals.size and vals.min() < 0.0 < vals.max()):
        return []
    cs = _contour_in(
        ax,
        maps,
        np.where(drawn, values, np.nan),
        box,
        colors="0.15",
        linewidths=1.0,
        linestyles="dashed",
        zorder=3,
    )
    if cs is None:
        return []
    return [Line2D([], [], color="0.15", lw=1.0, ls="dashed", label="zero torque")]


def _log_ticks(lo: float, hi: float) -> list[float]:
    """1, 2 and 5 times the powers of ten in [lo, hi] (only the powers of ten if that gives
    more than :data:`CBAR_LOG_TICKS`; lo and hi themselves if none fall between).

    Examples
    --------
    >>> _log_ticks(0.09, 15.3)
    [0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0]
    """
    ticks: list[float] = []
    for subs in ((1.0, 2.0, 5.0), (1.0,)):
        ticks = [
            float(f"{m * 10.0**e:.12g}")
            for e in range(math.floor(math.log10(lo)), math.ceil(math.log10(hi)) + 1)
            for m in subs
            if lo <= m * 10.0**e <= hi
        ]
        if len(ticks) <= CBAR_LOG_TICKS:
            break
    return ticks or [lo, hi]


def _colour_bar(fig: Figure, ax: Axes, im: Any, extend: str, label: str) -> None:
    """The colour bar (its arrows: values beyond the scale, named in the caption); a
    two-slope scale gets ticks on both halves, a log scale at 1, 2 and 5 per decade."""
    cbar = fig.colorbar(im, ax=ax, extend=extend, fraction=0.06, pad=0.03)
    norm = im.norm
    if isinstance(norm, TwoSlopeNorm) and norm.vmin is not None and norm.vmax is not None:
        below = MaxNLocator(CBAR_TICKS_PER_HALF).tick_values(norm.vmin, 0.0)
        above = MaxNLocator(CBAR_TICKS_PER_HALF).tick_values(0.0, norm.vmax)
        ticks = np.unique(np.concatenate([below, above]))
        cbar.set_ticks(ticks[(ticks >= norm.vmin) & (ticks <= norm.vmax)].tolist())
        cbar.ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    elif isinstance(norm, LogNorm) and norm.vmin is not None and norm.vmax is not None:
        # fixed ticks (computing the log locator's minor ticks costs more than the map)
        cbar.set_ticks(_log_ticks(float(norm.vmin), float(norm.vmax)))
        cbar.ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        cbar.ax.yaxis.set_minor_locator(NullLocator())
    cbar.set_label(label, fontsize=FONT_LABEL)
    cbar.ax.tick_params(labelsize=FONT_LEGEND)
