"""Figures of planned paths: over the label map, the valid region and the quantity maps
(the paper's figures 2, 3, 4, 6, 7 and 8 with paths from I to G), a strip of hand
drawings along a path, and a comparison of several objectives with a table of measures.

Every function takes :class:`~dexplan.planning.Plan` results and returns a
:class:`~matplotlib.figure.Figure` (no ``pyplot``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Final, Literal

import numpy as np
from matplotlib import patheffects
from matplotlib.axes import Axes
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from numpy.typing import NDArray

from dexplan.errors import ConfigurationError
from dexplan.maps import MapSet, SheetMaps
from dexplan.mechanics import Sheet, analyse, check_sheet
from dexplan.model import Scene
from dexplan.planning import OBJECTIVES, PATH_QUANTITIES, InterCellPlan, Plan
from dexplan.plotting._common import (
    FONT_LABEL,
    FONT_LEGEND,
    FONT_TEXT,
    FONT_TITLE,
    NO_POSE_COLOUR,
    NOT_VALID_COLOUR,
    VALID_COLOUR,
    add_caption,
    angle_axes,
    grid_extent,
    new_figure,
    show_grid,
)
from dexplan.plotting.hand import draw_configuration
from dexplan.plotting.maps import plot_labels, plot_quantity, plot_valid_region
from dexplan.plotting.objectives import (
    PATH_COLOURS,
    PathStyle,
    bottleneck_index,
    bottleneck_text,
    format_measure,
    objective_title,
    path_label,
    path_measure,
    path_styles,
    table_rows,
    worst_name,
)
from dexplan.plotting.scene_artist import COLOURS

__all__ = [
    "PATH_COLOURS",
    "draw_paths",
    "mark_transitions",
    "path_label",
    "plot_hand_strip",
    "plot_intercell_segments",
    "plot_path_comparison",
    "plot_paths_on_labels",
    "plot_paths_on_quantity",
    "plot_paths_on_region",
]

Array = NDArray[np.float64]

#: Width of the coloured line and of the black stroke under it (points).
PATH_WIDTH: Final = 2.4
STROKE_WIDTH: Final = 4.6
#: Extra width of each earlier path, so that paths sharing a stretch show nested (points).
NEST_WIDTH: Final = 1.4
#: Where the direction arrowheads sit (fractions of a path's arc length) and the
#: stretch whose chord gives each its direction (fraction of the length).
ARROW_AT: Final = (0.2, 0.5, 0.8)
ARROW_CHORD: Final = 0.04
#: Room around the paths and the valid region when a figure zooms in (fraction of span).
ZOOM_PAD: Final = 0.12


def _sheet_maps(maps: MapSet, path: Plan) -> SheetMaps:
    return maps.sheets[check_sheet(path.sheet)]


def _check_paths(paths: Sequence[Plan]) -> list[Plan]:
    ps = list(paths)
    if not ps:
        raise ConfigurationError("at least one path is needed")
    sheets = {p.sheet for p in ps}
    if len(sheets) != 1:
        raise ConfigurationError(f"paths must be on one sheet, got sheets {sorted(sheets)}")
    return ps


def draw_paths(
    ax: Axes,
    paths: Sequence[Plan],
    *,
    legend: bool = True,
    maps: MapSet | None = None,
    labels: Sequence[str] | None = None,
) -> list[Line2D]:
    """Draw paths (theta1 on x, theta2 on y, degrees) with the start I and the goal G.

    Returns the legend handles (one per path, labelled ``labels`` or by
    :func:`path_label`, then I and G); with ``legend`` an axes legend with them is added
    in the corner with the fewest valid cells of ``maps`` (if given) and path points
    (call it after setting the axes limits). Each path is styled by its objective
    (:func:`dexplan.plotting.objectives.path_styles`: the same style in every figure),
    with a few arrowheads pointing from I to G, and its bottleneck (the waypoint where
    its objective's value is worst) marked with the value (artist gids
    ``"path:<objective>"`` and ``"bottleneck:<objective>"``).
    """
    ps = _check_paths(paths)
    names = [path_label(p) for p in ps] if labels is None else list(labels)
    if len(names) != len(ps):
        raise ConfigurationError(f"labels must have one entry per path ({len(ps)})")
    handles: list[Line2D] = []
    n = len(ps)
    for k, (p, style) in enumerate(zip(ps, path_styles(ps), strict=True)):
        # earlier paths wider: paths that share a stretch show as nested lines
        lw = PATH_WIDTH + NEST_WIDTH * (n - 1 - k)
        (line,) = ax.plot(
            p.theta_deg[:, 0],
            p.theta_deg[:, 1],
            color=style.colour,
            ls=style.dash,
            lw=lw,
            solid_capstyle="round",
            zorder=8 + k,
            label=names[k],
        )
        line.set_path_effects(_halo(lw, style.stroke))
        line.set_gid(f"path:{p.objective}")
        handles.append(line)
        _direction_arrows(ax, p, style.colour, style.stroke, zorder=8 + k)
        _mark_bottleneck(ax, p, style, zorder=30 + k, slot=k)
    handles.extend(_start_and_goal(ax, ps[0]))
    if legend:
        ax.legend(
            handles=handles,
            loc=_free_corner(ax, ps, maps),
            fontsize=FONT_LEGEND,
            framealpha=0.92,
            edgecolor="0.3",
        )
    return handles


def _halo(lw: float, colour: str) -> list[patheffects.AbstractPathEffect]:
    return [
        patheffects.Stroke(linewidth=lw + STROKE_WIDTH - PATH_WIDTH, foreground=colour),
        patheffects.Normal(),
    ]


def _arc_length(path: Plan) -> Array:
    """Cumulative arc length of the waypoints in joint space (degrees), (k,)."""
    th = path.theta_deg
    if th.shape[0] < 2:
        return np.zeros(th.shape[0])
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(th, axis=0).T))])


def _point_at(path: Plan, s: Array, at: float) -> Array:
    th = path.theta_deg
    return np.array([np.interp(at, s, th[:, 0]), np.interp(at, s, th[:, 1])])


def _direction_arrows(ax: Axes, path: Plan, colour: str, stroke: str, *, zorder: int) -> None:
    """A few arrowheads along a path pointing from I to G (each along the chord of a
    short stretch of the path, so a zigzag of grid moves does not turn it)."""
    s = _arc_length(path)
    total = float(s[-1]) if s.size else 0.0
    if total <= 0:
        return
    for frac in ARROW_AT:
        tip = _point_at(path, s, frac * total)
        tail = _point_at(path, s, max(0.0, frac * total - ARROW_CHORD * total))
        if np.allclose(tip, tail):
            continue
        arrow = ax.annotate(
            "",
            xy=(float(tip[0]), float(tip[1])),
            xytext=(float(tail[0]), float(tail[1])),
            arrowprops={
                "arrowstyle": "-|>,head_length=0.8,head_width=0.4",
                "color": colour,
                "lw": 0.0,
                "mutation_scale": 11,
                "shrinkA": 0,
                "shrinkB": 0,
            },
            zorder=zorder + 0.5,
        )
        if arrow.arrow_patch is not None:
            arrow.arrow_patch.set_edgecolor(stroke)
            arrow.arrow_patch.set_linewidth(1.2)


def _mark_bottleneck(ax: Axes, path: Plan, style: PathStyle, *, zorder: int, slot: int = 0) -> None:
    """Mark the waypoint where the path's objective's value is worst, with its value
    (the label of the ``slot``-th path further out, so that labels do not overlap)."""
    i = bottleneck_index(path)
    if i is None:
        return
    x, y = (float(v) for v in path.theta_deg[i])
    (m,) = ax.plot(
        x,
        y,
        marker=style.marker,
        ms=11,
        mfc=style.colour,
        mec=style.stroke,
        mew=1.8,
        ls="none",
        zorder=zorder,
    )
    m.set_gid(f"bottleneck:{path.objective}")
    ax.annotate(
        f"{path.objective} worst: {bottleneck_text(path, i)}",
        xy=(x, y),
        xytext=(10, -10 - 14 * slot),
        textcoords="offset points",
        va="top",
        fontsize=FONT_TEXT,
        bbox={"boxstyle": "round,pad=0.2", "facecolor": style.colour, "edgecolor": style.stroke},
        arrowprops={"arrowstyle": "-", "color": style.stroke, "lw": 1.0},
        zorder=zorder,
    )


def _start_and_goal(ax: Axes, path: Plan) -> list[Line2D]:
    """Mark the path's start I and goal G; return their legend entries."""
    th = path.theta_deg
    handles = []
    for where, marker, name, what in ((th[0], "o", "I", "start"), (th[-1], "*", "G", "goal")):
        start = name == "I"
        ax.plot(
            *where,
            marker=marker,
            ms=10 if start else 13,
            mfc="white",
            mec="black",
            mew=1.6,
            ls="none",
            zorder=20,
        )
        ax.annotate(
            name,
            xy=(float(where[0]), float(where[1])),
            xytext=(9, -9) if start else (-9, 9),
            textcoords="offset points",
            ha="left" if start else "right",
            va="top" if start else "bottom",
            fontsize=FONT_LABEL + 1,
            fontweight="bold",
            bbox={"boxstyle": "round,pad=0.15", "facecolor": "white", "edgecolor": "black"},
            zorder=21,
        )
        handles.append(
            Line2D(
                [],
                [],
                marker=marker,
                ms=9 if start else 12,
                mfc="white",
                mec="black",
                ls="none",
                label=f"{name}: {what} ({where[0]:.4g}, {where[1]:.4g})",
            )
        )
    return handles


Corner = Literal["upper left", "upper right", "lower left", "lower right"]


def _free_corner(ax: Axes, paths: Sequence[Plan], maps: MapSet | None) -> Corner:
    """The corner of the axes' view with the fewest valid cells and path points."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    pts = [np.concatenate([p.theta_deg for p in paths])]
    if maps is not None:
        i, j = np.nonzero(_sheet_maps(maps, paths[0]).valid)
        pts.append(np.stack([maps.theta1_deg[i], maps.theta2_deg[j]], axis=-1))
    weights = [np.full(pts[0].shape[0], 50.0)] + [np.ones(q.shape[0]) for q in pts[1:]]
    allp, w = np.concatenate(pts), np.concatenate(weights)
    u = (allp[:, 0] - x0) / (x1 - x0)
    v = (allp[:, 1] - y0) / (y1 - y0)
    # a legend of a few lines covers about half the width and a third of the height
    boxes: dict[Corner, NDArray[np.bool_]] = {
        "upper left": (u < 0.6) & (v > 0.62),
        "upper right": (u > 0.4) & (v > 0.62),
        "lower left": (u < 0.6) & (v < 0.38),
        "lower right": (u > 0.4) & (v < 0.38),
    }
    inside = (u >= 0) & (u <= 1) & (v >= 0) & (v <= 1)
    return min(boxes, key=lambda k: float(w[boxes[k] & inside].sum()))


def _zoom(ax: Axes, maps: MapSet, paths: Sequence[Plan]) -> None:
    """Zoom onto the valid region of the paths' sheet and the paths, keeping the aspect."""
    sm = _sheet_maps(maps, paths[0])
    i, j = np.nonzero(sm.valid)
    pts = [np.concatenate([p.theta_deg for p in paths])]
    if i.size:
        pts.append(np.stack([maps.theta1_deg[i], maps.theta2_deg[j]], axis=-1))
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = float((hi - lo).max()) or 1.0
    centre = 0.5 * (lo + hi)
    half = 0.5 * span * (1.0 + 2.0 * ZOOM_PAD)
    left, right, bottom, top = grid_extent(maps)
    x0, x1 = max(centre[0] - half, left), min(centre[0] + half, right)
    y0, y1 = max(centre[1] - half, bottom), min(centre[1] + half, top)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)


def _subtitle(paths: Sequence[Plan], *, on_map: bool = False) -> str:
    p = paths[0]
    if p.direction_mode == "move":
        mode = "path measures for each move's own direction"
        if on_map:
            mode += "\n(the colours: the map's fixed direction)"
    else:
        mode = "path measures for the fixed nominal direction"
    return f"paths on sheet {p.sheet}, mu = {p.mu:g}; {mode}"


def _legend_with_figure(fig: Figure, handles: Sequence[Line2D]) -> None:
    """Put the path entries first in the figure's legend below the panels (replacing the
    legend the map figure already has), so that no legend covers the map."""
    hs: list[object] = list(handles)
    labels = [str(h.get_label()) for h in handles]
    for leg in list(fig.legends):
        hs.extend(leg.legend_handles)
        labels.extend(t.get_text() for t in leg.get_texts())
        leg.remove()
    fig.legend(
        handles=hs,
        labels=labels,
        loc="outside lower center",
        ncols=2,
        fontsize=FONT_LEGEND,
        frameon=False,
    )


def plot_paths_on_labels(maps: MapSet, paths: Sequence[Plan]) -> Figure:
    """The label map (paper fig. 2) with the paths drawn on their sheet's panel."""
    ps = _check_paths(paths)
    fig = plot_labels(maps)
    ax = fig.axes[Sheet(ps[0].sheet).ordinal]  # plot_labels: one panel per sheet, in order
    _legend_with_figure(
        fig, draw_paths(ax, ps, legend=False, labels=[path_label(p, short=True) for p in ps])
    )
    suptitle = fig.get_suptitle()
    fig.suptitle(f"{suptitle}\n{_subtitle(ps)}", fontsize=FONT_TITLE)
    return fig


def plot_paths_on_region(maps: MapSet, paths: Sequence[Plan], *, zoom: bool = True) -> Figure:
    """The valid region (paper fig. 3, "intra-cell planning") with the paths from I to G."""
    ps = _check_paths(paths)
    fig = plot_valid_region(maps, sheet=ps[0].sheet)
    ax = fig.axes[0]
    if zoom:
        _zoom(ax, maps, ps)
    _legend_with_figure(
        fig, draw_paths(ax, ps, legend=False, labels=[path_label(p, short=True) for p in ps])
    )
    add_caption(ax, [_subtitle(ps)])  # the title stays the map's (at most two lines)
    return fig


def plot_paths_on_quantity(
    maps: MapSet,
    paths: Sequence[Plan],
    quantity: str,
    *,
    index: int | None = None,
    zoom: bool = True,
) -> Figure:
    """A quantity map (paper figs. 4, 6, 7, 8) with the paths from I to G.

    ``quantity`` and ``index`` are those of :func:`dexplan.plotting.plot_quantity`. The
    map shows the map set's (nominal-direction) values; each path's legend entry gives
    its own measure, evaluated for its direction of motion.
    """
    ps = _check_paths(paths)
    fig = plot_quantity(maps, quantity, sheet=ps[0].sheet, index=index)
    ax = fig.axes[0]
    if zoom:
        _zoom(ax, maps, ps)
    if index is None and quantity == "normal_force":
        palm = [i for i, link in enumerate(maps.contact_links) if link == "palm"]
        index = palm[0] if palm else 0
    if index is None and quantity == "joint_torque":
        index = len(maps.finger_names) - 1
    labels = []
    for p in ps:
        own, here = path_label(p, short=True), _measure_on_map(p, quantity, index)
        labels.append(own if here.split(": ", 1)[-1] in own else f"{own}; {here}")
    _legend_with_figure(fig, draw_paths(ax, ps, legend=False, labels=labels))
    directional = quantity in ("mu_max", "velocity_margin_deg") or maps.mu > 0 or ps[0].mu > 0
    add_caption(ax, [_subtitle(ps, on_map=directional)])  # the title stays the map's
    return fig


def _measure_on_map(path: Plan, quantity: str, index: int | None) -> str:
    """The path's own extreme of the quantity a map shows (for its legend entry): a path
    quantity's worst value, or the range of a contact's force or a joint's torque."""
    q = PATH_QUANTITIES.get(quantity)
    if q is not None:
        return f"on it: {format_measure(worst_name(q), q.unit, float(path.summary[q.summary]))}"
    if quantity == "normal_force":
        i = 0 if index is None else index
        v = path.normal_forces[:, i]
        return f"on it: c_n,{i + 1} {v.min():.4g} to {v.max():.4g}"
    if quantity == "joint_torque":
        j = index if index is not None else path.joint_torques.shape[1] - 1
        v = path.joint_torques[:, j]
        return f"on it: tau_{j + 1} {v.min():.4g} to {v.max():.4g}"
    return ""


def _frame_indices(path: Plan, n: int) -> NDArray[np.int64]:
    """Indices of ``n`` waypoints evenly spaced by arc length (first and last included)."""
    k = path.n_waypoints
    if k <= n:
        return np.arange(k)
    seg = np.hypot(*np.diff(path.theta_deg, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    targets = np.linspace(0.0, s[-1], n)
    idx = np.clip(np.searchsorted(s, targets), 0, k - 1)
    idx[0], idx[-1] = 0, k - 1
    return np.unique(idx)


def _force_scale(ax: Axes) -> str:
    """The force scale named in a drawing's legend ("1 length unit = 5 N"), or ""."""
    leg = ax.get_legend()
    if leg is None:
        return ""
    for t in leg.get_texts():
        m = re.search(r"1 length unit = [^\s]+ N", t.get_text())
        if m:
            return m.group(0)
    return ""


def plot_hand_strip(scene: Scene, path: Plan, *, frames: int = 5) -> Figure:
    """Drawings of the hand and the object at ``frames`` waypoints evenly spaced along a path.

    Each panel is :func:`dexplan.plotting.draw_configuration` at the waypoint (forces at
    the path's mu for the direction of the move leaving it), made compact for a strip:
    the per-panel legend and tip labels give way to a title with the joint angles,
    the normal forces, mu_max and the force scale, and one legend below names the
    arrows. Every panel has the same x- and y-range (the union of the panels' own) and
    the same force scale (the scene's), so that panels compare at a glance.
    """
    if int(frames) < 2:
        raise ConfigurationError(f"frames must be at least 2, got {frames!r}")
    idx = _frame_indices(path, int(frames))
    n = idx.size
    fig = new_figure(3.9 * n + 0.4, 6.6)
    axes = np.atleast_1d(fig.subplots(1, n)).ravel()
    th = path.theta_deg
    handles: list[Line2D] = []
    for a, k in enumerate(int(i) for i in idx):
        kk = min(k, path.n_waypoints - 2)
        w = th[kk + 1] - th[kk] if path.n_waypoints > 1 and path.direction_mode == "move" else None
        r = analyse(scene, np.radians(th[k]), sheet=path.sheet, mu=path.mu, joint_velocity=w)
        ax = axes[a]
        draw_configuration(scene, r, ax=ax)
        scale = _force_scale(ax)
        leg = ax.get_legend()
        if leg is not None:
            if not handles:
                handles = [
                    h
                    for h in leg.legend_handles
                    if isinstance(h, Line2D)
                    and h.get_marker() not in ("None", None, "")
                    and not str(h.get_label()).startswith("contact force")
                ]
            leg.remove()
        for t in list(ax.texts):
            if "\nθ" in t.get_text():  # the finger-tip labels crowd a small panel
                t.remove()
        mark = " (I)" if k == 0 else " (G)" if k == path.n_waypoints - 1 else ""
        cn = ", ".join(f"{c:.3g}" for c in path.normal_forces[k])
        ax.set_title(
            f"waypoint {k + 1} of {path.n_waypoints}{mark}\n"
            f"θ = ({th[k, 0]:.1f}, {th[k, 1]:.1f}) deg\n"
            f"c_n = ({cn}) N\nmu_max {path.mu_max[k]:.3g}; arrows: {scale}",
            fontsize=FONT_TEXT,
        )
        if a:
            ax.set_ylabel("")
    lo = np.array([[ax.get_xlim()[0], ax.get_ylim()[0]] for ax in axes]).min(axis=0)
    hi = np.array([[ax.get_xlim()[1], ax.get_ylim()[1]] for ax in axes]).max(axis=0)
    for ax in axes:
        ax.set_xlim(float(lo[0]), float(hi[0]))
        ax.set_ylim(float(lo[1]), float(hi[1]))
    handles.insert(
        min(2, len(handles)),
        Line2D(
            [],
            [],
            color=COLOURS["force"],
            lw=2.6,
            label="contact force on the object (scale above)",
        ),
    )
    fig.legend(
        handles=handles,
        loc="outside lower center",
        ncols=len(handles),
        fontsize=FONT_LEGEND,
        frameon=False,
    )
    measures = f"length {path.length_deg:.4g} deg, smallest mu_max {path.min_mu_max:.4g}, "
    measures += f"largest normal force {path.max_normal_force:.4g}"
    o = OBJECTIVES.get(path.objective)
    if o is not None and o.summary not in ("length_deg", "min_mu_max", "max_normal_force"):
        measures = f"{path_measure(path)}; {measures}"  # what this path optimises, first
    fig.suptitle(
        f"The hand along the {path.objective} path ({objective_title(path.objective)}): "
        f"scene {path.scene_name!r}, sheet {path.sheet}, mu = {path.mu:g}\n{measures}",
        fontsize=FONT_TITLE,
    )
    return fig


def _cell(value: float | int, fmt: str) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return "unbounded" if value > 0 else "-"
    return fmt.format(value)


def _comparison_table(ax: Axes, paths: Sequence[Plan]) -> None:
    """The table of measures: one column per path (headed in its colour), one row per
    measure (:func:`dexplan.plotting.objectives.table_rows`), the best of a row bold."""
    rows = table_rows()
    text = []
    bold: list[list[int]] = []
    for row in rows:
        vals = [getattr(p, row.attr) for p in paths]
        text.append([_cell(v, row.fmt) for v in vals])
        best = None if row.best is None else row.best(vals)
        bold.append([] if best is None else [c for c, v in enumerate(vals) if v == best])
    ax.axis("off")
    table = ax.table(
        cellText=text,
        rowLabels=[r.heading for r in rows],
        colLabels=[p.objective for p in paths],
        loc="upper center",
        cellLoc="center",
    )
    table.auto_set_font_size(False)
    table.set_fontsize(FONT_TEXT)
    table.scale(1.0, 1.45)
    for c, style in enumerate(path_styles(paths)):
        head = table[0, c]
        head.set_facecolor(style.colour)
        head.get_text().set_fontweight("bold")
        head.get_text().set_color(style.stroke)
    for r, best_cols in enumerate(bold):
        for b in best_cols:
            table[r + 1, b].get_text().set_fontweight("bold")
    ax.set_title("Measures along each path (bold: the best in its row)", fontsize=FONT_LABEL, pad=2)


#: Height of the comparison's map panel and of one table row (figure inches).
_MAP_HEIGHT: Final = 8.6
_ROW_HEIGHT: Final = 0.36


def plot_path_comparison(
    maps: MapSet, paths: Mapping[str, Plan] | Sequence[Plan], *, zoom: bool = True
) -> Figure:
    """All paths over the valid region, with a table of their measures below.

    Each column of the table is one path (objective); each row a measure: the length,
    every path quantity of the registry (:data:`dexplan.planning.PATH_QUANTITIES`), the
    mean mu_max, every path integral and the counts; the best value of each row is bold.
    """
    ps = _check_paths(list(paths.values()) if isinstance(paths, Mapping) else paths)
    n = len(ps)
    table_h = _ROW_HEIGHT * (len(table_rows()) + 1)
    fig = new_figure(max(8.5, 2.0 + 1.9 * n), _MAP_HEIGHT + table_h + 0.5)
    ax_map, ax_tab = fig.subplots(2, 1, height_ratios=[_MAP_HEIGHT, table_h])
    sm = _sheet_maps(maps, ps[0])
    category = np.where(sm.valid, 2, np.where(np.isfinite(sm.det_wn), 1, 0))
    show_grid(
        ax_map,
        maps,
        category,
        cmap=ListedColormap([NO_POSE_COLOUR, NOT_VALID_COLOUR, VALID_COLOUR]),
        norm=BoundaryNorm([-0.5, 0.5, 1.5, 2.5], 3),
    )
    angle_axes(ax_map, maps)
    if zoom:
        _zoom(ax_map, maps, ps)
    draw_paths(ax_map, ps, maps=maps)
    ax_map.set_title(
        f"Paths of {n} objectives: scene {maps.scene_name!r}, valid region (vermillion)\n"
        f"{_subtitle(ps)}",
        fontsize=FONT_TITLE,
    )
    _comparison_table(ax_tab, ps)
    return fig


# ----------------------------------------------------------------------------
# inter-cell plans
# ----------------------------------------------------------------------------

#: Colours of an inter-cell plan's segments (each over its own formation's region).
SEGMENT_COLOURS: Final = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00")


def mark_transitions(ax: Axes, plan: InterCellPlan) -> list[Line2D]:
    """Mark each transition point of an inter-cell plan (a diamond labelled "T1: vertex a
    -> b on link") on axes of joint angles; return the legend entries."""
    handles: list[Line2D] = []
    for k, t in enumerate(plan.transitions):
        x, y = float(t.theta_deg[0]), float(t.theta_deg[1])
        ax.plot(x, y, marker="D", ms=9, mfc="#F0E442", mec="black", mew=1.5, ls="none", zorder=22)
        ax.annotate(
            f"T{k + 1}",
            xy=(x, y),
            xytext=(9, 7),
            textcoords="offset points",
            fontsize=FONT_LABEL,
            fontweight="bold",
            bbox={"boxstyle": "round,pad=0.15", "facecolor": "#F0E442", "edgecolor": "black"},
            zorder=23,
        )
        handles.append(
            Line2D(
                [],
                [],
                marker="D",
                ms=8,
                mfc="#F0E442",
                mec="black",
                ls="none",
                label=f"T{k + 1}: vertex {t.edge[0] + 1} -> {t.edge[1] + 1} on {t.link}, "
                f"{t.source.label} -> {t.target.label} ({x:.4g}, {y:.4g})",
            )
        )
    return handles


def plot_intercell_segments(
    maps: Sequence[MapSet], plan: InterCellPlan, *, zoom: bool = True
) -> Figure:
    """One panel per segment of an inter-cell plan, each over its own formation's valid
    region on its sheet (``maps[i]``: the maps of segment i's formation), with the whole
    plan drawn thin and the segment thick, and the transitions marked."""
    segs = plan.segments
    if len(maps) != len(segs):
        raise ConfigurationError(f"maps must have one map set per segment ({len(segs)})")
    n = len(segs)
    fig = new_figure(6.2 * n + 0.4, 7.2)
    axes = np.atleast_1d(fig.subplots(1, n)).ravel()
    whole = plan.path.theta_deg
    handles: list[Line2D] = []
    for i, (ax, m, seg) in enumerate(zip(axes, maps, segs, strict=True)):
        sm = m.sheets[check_sheet(seg.plan.sheet)]
        category = np.where(sm.valid, 2, np.where(np.isfinite(sm.det_wn), 1, 0))
        show_grid(
            ax,
            m,
            category,
            cmap=ListedColormap([NO_POSE_COLOUR, NOT_VALID_COLOUR, VALID_COLOUR]),
            norm=BoundaryNorm([-0.5, 0.5, 1.5, 2.5], 3),
        )
        angle_axes(ax, m)
        if zoom:
            _zoom(ax, m, [seg.plan])
        ax.plot(whole[:, 0], whole[:, 1], color="0.15", lw=1.0, ls="--", zorder=7)
        colour = SEGMENT_COLOURS[i % len(SEGMENT_COLOURS)]
        th = seg.plan.theta_deg
        (line,) = ax.plot(th[:, 0], th[:, 1], color=colour, lw=PATH_WIDTH + 0.6, zorder=9)
        line.set_path_effects(
            [
                patheffects.Stroke(linewidth=STROKE_WIDTH + 0.6, foreground="black"),
                patheffects.Normal(),
            ]
        )
        line.set_label(
            f"segment {i + 1}: formation {seg.formation.label}, sheet {seg.plan.sheet}, "
            f"{seg.plan.length_deg:.4g} deg"
        )
        handles.append(line)
        marks = mark_transitions(ax, plan)
        ends = _start_and_goal(ax, plan.path)
        f = seg.formation
        ax.set_title(
            f"segment {i + 1}: formation {f.label} ({f.description})\n"
            f"its own valid region (vermillion), sheet {seg.plan.sheet}",
            fontsize=FONT_TEXT,
        )
    fig.legend(
        handles=[*handles, *marks, *ends],
        loc="outside lower center",
        ncols=2,
        fontsize=FONT_LEGEND,
        frameon=False,
    )
    p = plan.path
    fig.suptitle(
        f"Inter-cell {p.objective} plan of scene {p.scene_name!r}: {n} segments, "
        f"{plan.n_transitions} transitions, length {p.length_deg:.4g} deg, "
        f"min mu_max {p.min_mu_max:.4g}",
        fontsize=FONT_TITLE,
    )
    return fig
