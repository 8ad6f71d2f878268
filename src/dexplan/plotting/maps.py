"""Figures of maps over the joint angles: labels (paper fig. 2), the valid region
(fig. 3) and the quantities over it (figs. 4, 6, 7, 8).

Every figure puts theta1 (the first finger) on x and theta2 on y, in degrees, with
one image pixel per grid cell (element ``[i, j]`` of a map is drawn at
``(theta1_deg[i], theta2_deg[j])``).
"""

from __future__ import annotations

from typing import Any, Final, Literal

import numpy as np
from matplotlib import colormaps, patheffects
from matplotlib.axes import Axes
from matplotlib.colors import BoundaryNorm, Colormap, ListedColormap, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from numpy.typing import NDArray

from dexplan.errors import ConfigurationError
from dexplan.maps import MapSet, SheetMaps, region_summary
from dexplan.mechanics import SHEETS, Sheet, check_sheet
from dexplan.plotting._common import (
    FONT_LABEL,
    FONT_LEGEND,
    FONT_TEXT,
    FONT_TITLE,
    LABEL_COLOURS,
    LABEL_LEGEND_NAMES,
    NO_POSE_COLOUR,
    NOT_VALID_COLOUR,
    VALID_COLOUR,
    angle_axes,
    cell_outline,
    contour_at,
    message,
    new_figure,
    show_grid,
)

__all__ = ["QUANTITIES", "plot_labels", "plot_quantity", "plot_valid_region"]

Array = NDArray[np.float64]

#: Quantities :func:`plot_quantity` draws.
QUANTITIES: Final = ("mu_max", "velocity_margin_deg", "normal_force", "joint_torque")

Quantity = Literal["mu_max", "velocity_margin_deg", "normal_force", "joint_torque"]

#: Percentiles (over the valid region) that bound the colour range, so that the
#: few cells next to the fold, where forces and torques blow up like 1/det W_n, do
#: not wash out the rest of the map; values beyond get the colour bar's end colours.
#: mu_max and the margin are bounded and start at 0, so only their top is trimmed.
ROBUST_PERCENTILES: Final = (2.0, 98.0)
BOUNDED_TOP_PERCENTILE: Final = 99.0

#: The fold (det W_n = 0, edge of the set of joint angles with a pose).
FOLD_STYLE: Final[dict[str, Any]] = {"colors": "black", "linewidths": 2.4, "linestyles": "solid"}
#: The c_n,i = 0 curves, one style per contact (Okabe-Ito colours, distinct dashes).
CURVE_COLOURS: Final = ("#0072b2", "#cc79a7", "#009e73", "#e69f00", "#56b4e9")
CURVE_DASHES: Final = ("dashed", "dashdot", "dotted", (0, (5, 1, 1, 1, 1, 1)), (0, (8, 2)))
#: Outline of the valid region.
OUTLINE_STYLE: Final[dict[str, Any]] = {"colors": "black", "linewidths": 1.3}
#: Hatching of the cells of force and torque maps at mu > 0 where mu_max < mu.
MU_LIMIT_HATCH: Final = "////"
#: Cells of a mu_max map where mu_max is unbounded.
UNBOUNDED_COLOUR: Final = "#ffffff"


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


def _legend_below(fig: Figure, handles: list[Patch | Line2D], ncols: int) -> None:
    fig.legend(
        handles=handles,
        loc="outside lower center",
        ncols=ncols,
        fontsize=FONT_LEGEND,
        frameon=False,
        handlelength=3.0,
    )


# ----------------------------------------------------------------------------
# fig. 2: labels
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


def plot_labels(maps: MapSet) -> Figure:
    """The paper's figure 2: the label of every grid cell, both sheets side by side.

    Sheet "+" is on the left, "-" on the right. Each panel shows the labels
    (1 infeasible, 2 singular, 3 unstable, 4 valid) as an image, the fold where the
    two sheets meet (det W_n = 0: the edge of the set of joint angles that have a
    pose, which is where label 2 lives) as a solid black curve, and for each
    contact i the curve c_n,i = 0 (frictionless normal force zero) over the cells
    with a pose, as a dashed coloured curve. Curves that coincide everywhere (see
    :func:`_same_curves`) are drawn once and named together. One legend below the
    panels names everything.

    Parameters
    ----------
    maps : MapSet

    Returns
    -------
    matplotlib.figure.Figure
        Two axes (sheet "+", sheet "-") and one figure legend with 5 label entries
        (the 4 labels and "no pose"), the fold and one entry per distinct c_n = 0
        curve.
    """
    fig = new_figure(13.5, 7.4)
    axes = fig.subplots(1, 2)
    # code 0: label 1 without a pose (drawn white), codes 1-4: the labels
    cmap = ListedColormap([NO_POSE_COLOUR, *(LABEL_COLOURS[k] for k in (1, 2, 3, 4))])
    norm = BoundaryNorm([-0.5, 0.5, 1.5, 2.5, 3.5, 4.5], cmap.N)
    nc = len(maps.contact_links)
    owner = _same_curves(maps)
    curves = [i for i in range(nc) if owner[i] == i]
    curve_found = dict.fromkeys(curves, False)
    fold_found = False
    for ax, sheet in zip(axes, SHEETS, strict=True):
        sm = maps.sheets[sheet]
        show_grid(ax, maps, np.where(_solvable(sm), sm.label, 0), cmap=cmap, norm=norm)
        fold = contour_at(ax, maps, fold_field(sm.det_wn), 0.0, **FOLD_STYLE, zorder=4)
        fold_found |= fold is not None
        nums = _numerators(sm)
        for n, i in enumerate(curves):
            cs = contour_at(
                ax,
                maps,
                nums[..., i],
                0.0,
                colors=CURVE_COLOURS[n % len(CURVE_COLOURS)],
                linestyles=[CURVE_DASHES[n % len(CURVE_DASHES)]],
                linewidths=2.0,
                zorder=3,
            )
            curve_found[i] |= cs is not None
        angle_axes(ax, maps)
        n_valid = int(sm.valid.sum())
        ax.set_title(f"{_sheet_title(sheet)}: {n_valid} valid cells", fontsize=FONT_LABEL)
        if n_valid == 0:
            message(ax, f"no valid configurations on sheet {sheet}")
    n1, n2 = maps.shape
    fig.suptitle(
        f"Grasp labels (paper fig. 2), frictionless: scene {maps.scene_name!r}, grid {n1} x {n2}",
        fontsize=FONT_TITLE,
    )
    handles: list[Patch | Line2D] = [
        Patch(facecolor=LABEL_COLOURS[k], edgecolor="0.4", label=LABEL_LEGEND_NAMES[k])
        for k in (1, 2, 3, 4)
    ]
    handles.insert(
        1, Patch(facecolor=NO_POSE_COLOUR, edgecolor="0.4", label="1 infeasible: no pose")
    )
    none = "" if fold_found else " (none in window)"
    handles.append(
        Line2D([], [], color="black", lw=2.4, label=f"2 singular: fold, det W_n = 0{none}")
    )
    for n, i in enumerate(curves):
        members = [k for k in range(nc) if owner[k] == i]
        eq = " = ".join(f"c_n,{k + 1}" for k in members)
        who = " and ".join(maps.contact_label(k) for k in members)
        none = "" if curve_found[i] else " (none in window)"
        handles.append(
            Line2D(
                [],
                [],
                color=CURVE_COLOURS[n % len(CURVE_COLOURS)],
                ls=CURVE_DASHES[n % len(CURVE_DASHES)],
                lw=2.0,
                label=f"{eq} = 0: {who}{none}",
            )
        )
    _legend_below(fig, handles, ncols=(len(handles) + 1) // 2)
    return fig


# ----------------------------------------------------------------------------
# fig. 3: the valid region
# ----------------------------------------------------------------------------


def _zoom_to(ax: Axes, maps: MapSet, mask: NDArray[np.bool_]) -> None:
    """Limit the axes to the cells of ``mask`` plus a margin (a tenth of their span, at
    least 3 grid steps), inside the window; nothing happens if ``mask`` is empty."""
    idx = np.argwhere(mask)
    if idx.size == 0:
        return
    for axis, t, set_lim in ((0, maps.theta1_deg, ax.set_xlim), (1, maps.theta2_deg, ax.set_ylim)):
        step = float(np.ptp(t)) / max(t.size - 1, 1)
        lo, hi = float(t[idx[:, axis].min()]), float(t[idx[:, axis].max()])
        pad = max(0.1 * (hi - lo), 3.0 * step)
        set_lim(max(lo - pad, float(t[0]) - 0.5 * step), min(hi + pad, float(t[-1]) + 0.5 * step))


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def _components_text(summary: dict[str, Any]) -> str:
    """The components of a sheet's region for a title: those of several cells with their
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


def plot_valid_region(maps: MapSet, *, sheet: str = "+", zoom: bool = False) -> Figure:
    """The paper's figure 3: the valid region (label 4) of one sheet at full resolution.

    Valid cells are vermillion, cells with a pose that are not valid grey, cells
    without a pose white; the outline of the valid region (holes included) is
    drawn in black and the fold (edge of the cells with a pose) dashed. The title
    gives the connected components (with their sizes; single cells, which the planner
    can neither reach nor leave, counted apart as isolated cells) and holes from
    :func:`dexplan.maps.region_summary`.

    Parameters
    ----------
    maps : MapSet
    sheet : {"+", "-"}
    zoom : bool, default False
        Show only the neighbourhood of the valid region instead of the whole window.

    Returns
    -------
    matplotlib.figure.Figure
        One axes and a figure legend with 5 entries.
    """
    sh = check_sheet(sheet)
    sm = maps.sheets[sh]
    fig = new_figure(7.5, 8.0)
    ax = fig.subplots()
    solvable = _solvable(sm)
    valid = sm.valid
    category = np.where(valid, 2, np.where(solvable, 1, 0))
    cmap = ListedColormap([NO_POSE_COLOUR, NOT_VALID_COLOUR, VALID_COLOUR])
    show_grid(ax, maps, category, cmap=cmap, norm=BoundaryNorm([-0.5, 0.5, 1.5, 2.5], 3))
    cell_outline(ax, maps, valid, **OUTLINE_STYLE, zorder=4)
    contour_at(
        ax,
        maps,
        fold_field(sm.det_wn),
        0.0,
        colors="0.3",
        linewidths=1.2,
        linestyles="dashed",
        zorder=3,
    )
    angle_axes(ax, maps)
    if zoom:
        _zoom_to(ax, maps, valid)
    summary = region_summary(maps)["sheets"][sh]
    n_valid = int(valid.sum())
    n1, n2 = maps.shape
    if n_valid == 0:
        message(ax, f"no valid configurations on sheet {sh}")
        detail = "no valid cells"
    else:
        area = n_valid * maps.cell_area_deg2
        detail = (
            f"{_components_text(summary)}, "
            f"{_plural(summary['n_holes'], 'hole')}\n{n_valid} valid cells = "
            f"{area:.4g} deg² ({100.0 * n_valid / (n1 * n2):.3g} % of the window)"
        )
    ax.set_title(
        f"Valid region (paper fig. 3): scene {maps.scene_name!r}, sheet {sh}\n"
        f"grid {n1} x {n2}: {detail}",
        fontsize=FONT_TITLE,
    )
    handles: list[Patch | Line2D] = [
        Patch(facecolor=VALID_COLOUR, edgecolor="0.4", label="4 valid"),
        Patch(facecolor=NOT_VALID_COLOUR, edgecolor="0.4", label="pose exists, not valid (1-3)"),
        Patch(facecolor=NO_POSE_COLOUR, edgecolor="0.4", label=f"no pose on sheet {sh}"),
        Line2D([], [], color="black", lw=1.3, label="outline of the valid region"),
        Line2D([], [], color="0.3", lw=1.2, ls="dashed", label="fold (det W_n = 0)"),
    ]
    _legend_below(fig, handles, ncols=2)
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
) -> tuple[Array, str, str, bool]:
    """(values, figure title, colour-bar label, signed) for one quantity."""
    if quantity == "mu_max":
        if index is not None:
            raise ConfigurationError(f"index is not used for quantity 'mu_max', got {index!r}")
        return sm.mu_max, "Friction bound mu_max (paper fig. 4)", "mu_max (dimensionless)", False
    if quantity == "velocity_margin_deg":
        if index is not None:
            raise ConfigurationError(
                f"index is not used for quantity 'velocity_margin_deg', got {index!r}"
            )
        return (
            sm.velocity_margin_deg,
            "Joint-velocity error bound: velocity margin (paper fig. 6)",
            "velocity margin (deg)",
            False,
        )
    if quantity == "normal_force":
        nc = len(maps.contact_links)
        palm = [i for i, link in enumerate(maps.contact_links) if link == "palm"]
        i = _check_index(index, nc, "contact", palm[0] if palm else 0)
        return (
            sm.normal_forces[..., i],
            f"Normal force at {maps.contact_label(i)} (fig. 7)",
            f"normal force c_n,{i + 1} (N; scene units)",
            True,
        )
    if quantity == "joint_torque":
        nj = len(maps.finger_names)
        j = _check_index(index, nj, "finger", nj - 1)
        return (
            sm.joint_torques[..., j],
            f"Joint torque, {maps.finger_names[j]} (fig. 8)",
            f"joint torque tau_{j + 1} (N m; scene units), counter-clockwise > 0",
            True,
        )
    raise ConfigurationError(f"quantity must be one of {', '.join(QUANTITIES)}, got {quantity!r}")


def _colour_range(
    vals: Array, *, signed: bool, zero_floor: bool
) -> tuple[Normalize, Colormap, Literal["neither", "both", "min", "max"]]:
    if vals.size == 0:
        return Normalize(0.0, 1.0), colormaps["viridis"], "neither"
    if zero_floor:
        lo, hi = 0.0, float(np.percentile(vals, BOUNDED_TOP_PERCENTILE))
    else:
        lo, hi = (float(p) for p in np.percentile(vals, ROBUST_PERCENTILES))
    if signed and vals.min() < 0.0 < vals.max():
        a = max(abs(lo), abs(hi))
        lo, hi = -a, a
        cmap = colormaps["RdBu_r"]
    else:
        cmap = colormaps["viridis"]
    if not hi > lo:
        pad = abs(hi) * 0.05 or 1.0
        lo, hi = lo - pad, hi + pad
    below = bool(vals.min() < lo)
    above = bool(vals.max() > hi)
    extend: Literal["neither", "both", "min", "max"] = (
        "both" if below and above else "min" if below else "max" if above else "neither"
    )
    return Normalize(lo, hi), cmap, extend


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def _mark_beyond_mu_max(ax: Axes, maps: MapSet, sm: SheetMaps, valid: NDArray[np.bool_]) -> None:
    """Hatch the valid cells where mu_max < mu and outline them (black on a white halo)."""
    with np.errstate(invalid="ignore"):
        # mu_max - mu, with unbounded mu_max capped so that the field stays finite
        excess = np.where(valid, np.minimum(sm.mu_max, 2.0 * maps.mu + 1.0) - maps.mu, np.nan)
    z = np.ma.masked_invalid(excess)
    if z.count() == 0 or not (z < 0).any():
        return
    ax.contourf(
        maps.theta1_deg,
        maps.theta2_deg,
        z.T,
        levels=[float(z.min()) - 1.0, 0.0],
        colors="none",
        hatches=[MU_LIMIT_HATCH],
        zorder=3,
    )
    cs = contour_at(ax, maps, excess, 0.0, colors="black", linewidths=1.2, zorder=4)
    if cs is not None:
        cs.set_path_effects([patheffects.withStroke(linewidth=3.0, foreground="white")])


def plot_quantity(
    maps: MapSet,
    quantity: str,
    *,
    sheet: str = "+",
    index: int | None = None,
    zoom: bool = False,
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
    zoom : bool, default False
        Show only the neighbourhood of the valid region instead of the whole window.

    Returns
    -------
    matplotlib.figure.Figure
        Two axes (the map and its colour bar) and a figure legend.

    Notes
    -----
    Cells outside the valid region are light grey. The colour range is the 2nd to
    98th percentile over the valid region (0 to the 99th for ``mu_max`` and the
    margin), the colour bar's arrows marking values beyond it; a signed quantity
    that changes sign over the valid region gets a symmetric diverging map, and its
    zero curve is drawn dashed. Cells where mu_max is unbounded are white, outlined, and named in
    the legend.
    """
    sh = check_sheet(sheet)
    sm = maps.sheets[sh]
    values, heading, cbar_label, signed = _select(maps, sm, quantity, index)
    valid = sm.valid
    with np.errstate(invalid="ignore"):
        finite = valid & np.isfinite(values)
        unbounded = valid & np.isposinf(values)
    vals = values[finite]
    zero_floor = quantity in ("mu_max", "velocity_margin_deg")
    norm, cmap, extend = _colour_range(vals, signed=signed, zero_floor=zero_floor)

    fig = new_figure(7.5, 8.0)
    ax: Axes = fig.subplots()
    ax.set_facecolor(NOT_VALID_COLOUR)
    shown = np.ma.masked_where(~finite, np.where(finite, values, 0.0))
    im = show_grid(ax, maps, shown, cmap=cmap, norm=norm)
    handles: list[Patch | Line2D] = [
        Patch(facecolor=NOT_VALID_COLOUR, edgecolor="0.4", label="not valid (labels 1-3)"),
        Line2D([], [], color="black", lw=1.3, label="outline of the valid region"),
    ]
    if quantity == "mu_max":
        handles.append(_draw_unbounded(ax, maps, unbounded))
    if signed:
        handles += _draw_zero_curve(ax, maps, sm, values, finite, vals)
    if signed and maps.mu > 0.0:
        _mark_beyond_mu_max(ax, maps, sm, valid)
        handles.append(
            Patch(
                facecolor="white",
                edgecolor="black",
                hatch=MU_LIMIT_HATCH,
                label=f"mu_max < mu = {maps.mu:g}: the 3S forces\nare not physical here",
            )
        )
    cell_outline(ax, maps, valid, **OUTLINE_STYLE, zorder=4)
    angle_axes(ax, maps)
    if zoom:
        _zoom_to(ax, maps, valid)
    _colour_bar(fig, ax, im, extend, norm, vals, cbar_label)
    if not valid.any():
        message(ax, f"no valid configurations on sheet {sh}")
    title = _quantity_title(maps, quantity, heading, sh, vals, bool(unbounded.any()))
    ax.set_title(title, fontsize=FONT_TITLE)
    _legend_below(fig, handles, ncols=2)
    return fig


def _draw_unbounded(ax: Axes, maps: MapSet, unbounded: NDArray[np.bool_]) -> Patch:
    """The cells where mu_max is unbounded, white and outlined; their legend entry."""
    if unbounded.any():
        show_grid(
            ax,
            maps,
            np.ma.masked_where(~unbounded, np.ones(unbounded.shape)),
            cmap=ListedColormap([UNBOUNDED_COLOUR]),
            norm=Normalize(0.0, 2.0),
        )
        cell_outline(
            ax, maps, unbounded, colors="0.25", linewidths=0.9, linestyles="dotted", zorder=3
        )
    return Patch(
        facecolor=UNBOUNDED_COLOUR,
        edgecolor="0.25",
        linestyle="dotted",
        label=f"mu_max unbounded ({int(unbounded.sum())} cells)",
    )


def _draw_zero_curve(
    ax: Axes,
    maps: MapSet,
    sm: SheetMaps,
    values: Array,
    finite: NDArray[np.bool_],
    vals: Array,
) -> list[Patch | Line2D]:
    """The zero curve of a signed quantity that changes sign; its legend entry."""
    if not (vals.size and vals.min() < 0.0 < vals.max()):
        return []
    with np.errstate(invalid="ignore"):
        # At mu > 0 the 3S forces have poles (beta(mu) = 0) where mu_max < mu; keep the
        # zero curve to where mu < mu_max, so that it does not trace the poles.
        physical = finite & (sm.mu_max > maps.mu) if maps.mu > 0.0 else finite
    cs = contour_at(
        ax,
        maps,
        np.where(physical, values, np.nan),
        0.0,
        colors="0.15",
        linewidths=1.0,
        linestyles="dashed",
        zorder=3,
    )
    if cs is None:
        return []
    return [Line2D([], [], color="0.15", lw=1.0, ls="dashed", label="zero")]


def _colour_bar(
    fig: Figure, ax: Axes, im: Any, extend: str, norm: Any, vals: Array, label: str
) -> None:
    """The colour bar, saying where the colours are clipped."""
    cbar = fig.colorbar(im, ax=ax, extend=extend, fraction=0.06, pad=0.03)
    if extend != "neither" and vals.size:
        lo, hi = float(norm.vmin or 0.0), float(norm.vmax or 0.0)
        label += f"\ncolours clipped to [{_fmt(lo)}, {_fmt(hi)}]"
    cbar.set_label(label, fontsize=FONT_LABEL)
    cbar.ax.tick_params(labelsize=FONT_TEXT)


def _quantity_title(
    maps: MapSet, quantity: str, heading: str, sheet: str, vals: Array, unbounded: bool
) -> str:
    """The title of a quantity map: what, where, for which motion, and its range."""
    direction = f"joint velocity direction {_vec(maps.joint_velocity)}"
    if quantity in ("mu_max", "velocity_margin_deg"):
        context = direction
    elif maps.mu == 0.0:
        context = "mu = 0 (frictionless)"
    else:
        context = f"mu = {maps.mu:g}, 3S mode for the {direction}"
    where = f"scene {maps.scene_name!r}, sheet {sheet}"
    lines = [
        heading,
        *([f"{where}, {context}"] if len(where + context) <= 66 else [where, context]),
    ]
    if vals.size:
        stats = (
            f"over the valid region: min {_fmt(float(vals.min()))}, "
            f"median {_fmt(float(np.median(vals)))}, max {_fmt(float(vals.max()))}"
        )
        if unbounded:
            stats += " (finite cells)"
        lines.append(stats)
    return "\n".join(lines)
