"""Figures of contact formations: the atlas of their valid regions and the graph between them."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any, Final

import numpy as np
from matplotlib import patheffects
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, PathPatch
from matplotlib.path import Path as MplPath
from numpy.typing import NDArray

from dexplan.formations import CellAtlas, Transition
from dexplan.mechanics import SHEETS
from dexplan.plotting._common import (
    FONT_LABEL,
    FONT_LEGEND,
    FONT_TEXT,
    FONT_TITLE,
    angle_axes,
    cell_outline,
    message,
    new_figure,
    show_grid,
)

__all__ = ["FORMATION_COLOURS", "formation_colours", "plot_cell_atlas", "plot_formation_graph"]

#: Colours of the formations with valid cells, in atlas order (the scene's own first):
#: Okabe-Ito, then the rest of tab20; beyond that they repeat.
FORMATION_COLOURS: Final = (
    "#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00", "#CC79A7",
    "#8c564b", "#bcbd22", "#17becf", "#9467bd", "#ff9896", "#98df8a", "#c5b0d5",
    "#c49c94", "#f7b6d2", "#dbdb8d", "#9edae5", "#aec7e8", "#ffbb78", "#7f7f7f",
)  # fmt: skip
#: The transitions' valid parts, and the rest of their flush curves.
TRANSITION_COLOUR: Final = "#b2182b"
FLUSH_COLOUR: Final = "#666666"
#: How far the graph's edges bend (the control point's offset over the chord's length):
#: off the straight line, so
#: that an edge passing a third node does not seem to end there.
_BEND: Final = 0.15
_HALO: Final = [patheffects.withStroke(linewidth=4.0, foreground="white")]


def _grid(atlas: CellAtlas) -> Any:
    """What the grid helpers read (theta1_deg, theta2_deg, finger_names, shape)."""
    return SimpleNamespace(
        theta1_deg=atlas.theta1_deg,
        theta2_deg=atlas.theta2_deg,
        finger_names=tuple(f.name for f in atlas.scene.fingers),
        shape=(atlas.theta1_deg.size, atlas.theta2_deg.size),
    )


def formation_colours(atlas: CellAtlas) -> dict[int, str]:
    """The colour of each formation with valid cells (atlas index -> colour)."""
    live = [k for k, r in enumerate(atlas.regions) if r.any_valid]
    return {k: FORMATION_COLOURS[n % len(FORMATION_COLOURS)] for n, k in enumerate(live)}


def _pieces(points: NDArray[np.float64], keep: NDArray[np.bool_], step: float) -> list[Any]:
    """Runs of consecutive points (ordered along the curve) with ``keep``, split where two
    neighbours are more than three grid steps apart (another branch of the curve)."""
    out: list[Any] = []
    run: list[int] = []
    for k in range(points.shape[0]):
        near = bool(run) and float(np.hypot(*(points[k] - points[run[-1]]))) <= 3.0 * step
        if keep[k] and (not run or near):
            run.append(k)
            continue
        if len(run) > 1:
            out.append(points[run])
        run = [k] if keep[k] else []
    if len(run) > 1:
        out.append(points[run])
    return out


def _step(atlas: CellAtlas) -> float:
    return float(max(np.diff(atlas.theta1_deg).max(), np.diff(atlas.theta2_deg).max()))


def _transition_tag(atlas: CellAtlas, t: Transition) -> str:
    return f"{t.link} {t.edge[0] + 1}\u2192{t.edge[1] + 1}"


def _transition_name(atlas: CellAtlas, t: Transition) -> str:
    """``"source\u2192target"``: the formation labels."""
    return f"{atlas.formations[t.source].label}\u2192{atlas.formations[t.target].label}"


def _legend(
    fig: Figure, atlas: CellAtlas, handles: list[Any], *, ncol: int, what: str, note: str = ""
) -> None:
    """The figure's legend below the axes, titled "``what`` = vertex on <the contact
    links> (1-based)``note``"."""
    links = ", ".join(c.link for c in atlas.scene.contacts)
    fig.legend(
        handles=handles,
        loc="outside lower center",
        ncol=ncol,
        fontsize=FONT_LEGEND,
        title=f"{what} = vertex on {links} (1-based){note}",
        title_fontsize=FONT_LEGEND,
        frameon=False,
    )


#: More valid transitions than this: the atlas numbers them and lists them below.
_MAX_INLINE_LABELS: Final = 8


def _valid_numbers(atlas: CellAtlas) -> dict[int, int]:
    """1-based numbers of the transitions with valid points (index in atlas.transitions)."""
    live = [k for k, t in enumerate(atlas.transitions) if t.valid.any()]
    return {k: n + 1 for n, k in enumerate(live)}


def _draw_transitions(ax: Axes, atlas: CellAtlas, sheet: str, step: float) -> int:
    """The flush curves of the transitions whose source is on ``sheet``: the rest thin and
    dotted, the valid parts solid with their link and edge named (or numbered when there
    are many); how many valid ones."""
    n_valid = 0
    ordinal = SHEETS.index(sheet)
    numbers = _valid_numbers(atlas)
    inline = len(numbers) <= _MAX_INLINE_LABELS
    for k_t, t in enumerate(atlas.transitions):
        on = t.source_sheet == ordinal
        if not on.any():
            continue
        pts, valid = t.points[on], t.valid[on]
        for piece in _pieces(pts, ~valid, step):
            ax.plot(piece[:, 0], piece[:, 1], ls=":", lw=0.9, color=FLUSH_COLOUR, zorder=3)
        pieces = _pieces(pts, valid, step)
        for piece in pieces:
            ax.plot(
                piece[:, 0],
                piece[:, 1],
                lw=2.6,
                color=TRANSITION_COLOUR,
                solid_capstyle="round",
                path_effects=_HALO,
                zorder=5,
            )
        if pieces:
            n_valid += 1
            longest = max(pieces, key=lambda p: float(np.hypot(*np.diff(p, axis=0).T).sum()))
            mid = longest[longest.shape[0] // 2]
            # the label goes towards the middle of the panel, so that it stays inside
            right = mid[0] < 0.5 * (atlas.theta1_deg[0] + atlas.theta1_deg[-1])
            up = mid[1] < 0.5 * (atlas.theta2_deg[0] + atlas.theta2_deg[-1])
            text = (
                f"{_transition_name(atlas, t)}\n{_transition_tag(atlas, t)}"
                if inline
                else f"{numbers[k_t]}"
            )
            ax.annotate(
                text,
                xy=(float(mid[0]), float(mid[1])),
                xytext=(24 if right else -24, 18 if up else -18) if inline else (10, 6),
                textcoords="offset points",
                fontsize=FONT_TEXT - 1,
                ha="left" if right else "right",
                va="bottom" if up else "top",
                bbox={"boxstyle": "round,pad=0.25", "facecolor": "white", "alpha": 0.85,
                      "edgecolor": "0.4", "lw": 0.6},
                arrowprops={"arrowstyle": "-", "color": "0.3", "lw": 0.7},
                zorder=7,
            )  # fmt: skip
    return n_valid


def plot_cell_atlas(atlas: CellAtlas) -> Figure:
    """Every formation's valid region in joint space, sheet "+" left, "-" right.

    Each formation with valid cells has its own colour (translucent, outlined in it, so
    that overlapping formations, which hold the object in different poses, both show);
    the scene's own formation is outlined in black. The transitions' flush curves are
    drawn on the sheet of their source formation: solid black where the grasp is valid on
    both sides (labelled "source -> target" and "link a -> b", the vertices of the edge
    that lies flush), dotted grey elsewhere.

    Parameters
    ----------
    atlas : CellAtlas

    Returns
    -------
    matplotlib.figure.Figure
    """
    grid = _grid(atlas)
    colours = formation_colours(atlas)
    step = _step(atlas)
    fig = new_figure(15.0, 8.8)
    axes = fig.subplots(1, 2)
    for ax, sheet in zip(axes, SHEETS, strict=True):
        s = str(sheet)
        drawn = 0
        for k, colour in colours.items():
            v = atlas.regions[k].valid[s]
            if not v.any():
                continue
            drawn += 1
            show_grid(
                ax,
                grid,
                np.ma.masked_where(~v, np.ones(v.shape)),
                cmap=ListedColormap([colour]),
                vmin=0,
                vmax=1,
                alpha=0.55,
                zorder=1,
            )
            cell_outline(ax, grid, v, colors=[colour], linewidths=0.9, zorder=2)
        own = atlas.regions[0].valid[s]
        if own.any():
            cell_outline(ax, grid, own, colors=["black"], linewidths=1.8, zorder=4)
        n_t = _draw_transitions(ax, atlas, s, step)
        angle_axes(ax, grid)
        ax.set_title(
            f"sheet {s}: {drawn} formation(s) valid, {n_t} transition(s) valid",
            fontsize=FONT_TITLE,
        )
        ax.grid(True, lw=0.3, color="0.85", zorder=0)
        if drawn == 0:
            message(ax, "no formation is valid on this sheet")
    handles: list[Any] = []
    for k, colour in colours.items():
        f = atlas.formations[k]
        own_tag = "  (scene's own)" if k == 0 else ""
        handles.append(
            Patch(
                facecolor=colour,
                alpha=0.8,
                edgecolor="black" if k == 0 else colour,
                lw=1.8 if k == 0 else 0.8,
                label=f"{f.label}{own_tag}",
            )
        )
    handles.append(Line2D([], [], color=TRANSITION_COLOUR, lw=2.6, label="transition (valid)"))
    handles.append(Line2D([], [], color=FLUSH_COLOUR, lw=0.9, ls=":", label="flush, not valid"))
    numbers = _valid_numbers(atlas)
    if len(numbers) > _MAX_INLINE_LABELS:  # the numbered transitions, as legend entries
        for k, n in numbers.items():
            t = atlas.transitions[k]
            name = f"{_transition_name(atlas, t)} ({_transition_tag(atlas, t)})"
            handles.append(Line2D([], [], ls="", label=f"{n}: {name}"))
    _legend(fig, atlas, handles, ncol=min(6, len(handles)), what="formation")
    fig.suptitle(
        f"contact formations of scene {atlas.scene.name!r}: valid regions and transitions",
        fontsize=FONT_TITLE + 1,
    )
    return fig


def _centroids(atlas: CellAtlas, live: list[int]) -> NDArray[np.float64]:
    """Mean joint angles (degrees) of each formation's valid cells, both sheets."""
    t1, t2 = np.meshgrid(atlas.theta1_deg, atlas.theta2_deg, indexing="ij")
    out = np.zeros((len(live), 2))
    for n, k in enumerate(live):
        v = np.zeros(t1.shape, dtype=bool)
        for s in SHEETS:
            v |= atlas.regions[k].valid[str(s)]
        out[n] = (t1[v].mean(), t2[v].mean())
    return out


def _spread(p: NDArray[np.float64], min_dist: float, box: Any) -> NDArray[np.float64]:
    """Move points apart until no two are closer than ``min_dist`` (a few relaxation
    sweeps; the points stay inside ``box`` = (x0, x1, y0, y1))."""
    p = p.copy()
    rng = np.random.default_rng(0)
    for _ in range(200):
        moved = False
        for i in range(p.shape[0]):
            for j in range(i + 1, p.shape[0]):
                d = p[j] - p[i]
                r = float(np.hypot(*d))
                if r >= min_dist:
                    continue
                moved = True
                u = d / r if r > 1e-9 else rng.normal(size=2)
                u = u / float(np.hypot(*u))
                push = 0.5 * (min_dist - r) + 1e-6
                p[i] -= push * u
                p[j] += push * u
        p[:, 0] = np.clip(p[:, 0], box[0], box[1])
        p[:, 1] = np.clip(p[:, 1], box[2], box[3])
        if not moved:
            break
    return p


def plot_formation_graph(atlas: CellAtlas) -> Figure:
    """The graph of formations: a node per formation with valid cells, an edge per
    transition with valid flush points.

    Nodes sit near the centroid of their valid region in joint space (both sheets; moved
    apart where they would overlap), sized by their valid area, in the atlas's colours;
    the scene's own formation has a thick black rim. Each edge is a slight arc (where the
    valid flush curve lies is shown in the atlas, not here); its width grows with the
    curve's valid length, and it is labelled with the link, the edge's vertices (source ->
    target) and that length.

    Parameters
    ----------
    atlas : CellAtlas

    Returns
    -------
    matplotlib.figure.Figure
    """
    grid = _grid(atlas)
    colours = formation_colours(atlas)
    live = list(colours)
    fig = new_figure(11.5, 9.5)
    ax = fig.subplots()
    angle_axes(ax, grid)
    ax.grid(True, lw=0.3, color="0.85", zorder=0)
    ax.set_title(
        f"formation graph of scene {atlas.scene.name!r}: {len(live)} formation(s) with valid cells",
        fontsize=FONT_TITLE,
    )
    if not live:
        message(ax, "no formation has valid cells")
        return fig
    t1, t2 = atlas.theta1_deg, atlas.theta2_deg
    span = min(float(np.ptp(t1)), float(np.ptp(t2)))
    pad = 0.04 * span
    box = (t1[0] + pad, t1[-1] - pad, t2[0] + pad, t2[-1] - pad)
    pos = _spread(_centroids(atlas, live), 0.09 * span, box)
    where = {k: pos[n] for n, k in enumerate(live)}
    npts = t1.size * t2.size
    area = np.array([sum(atlas.regions[k].valid_cells(str(s)) for s in SHEETS) for k in live])
    frac = area / npts
    sizes = 250.0 + 2600.0 * np.sqrt(frac / frac.max())
    size_of = {k: float(sizes[n]) for n, k in enumerate(live)}
    valid_t = [t for t in atlas.transitions if t.valid.any()]
    lmax = max((t.valid_length_deg for t in valid_t), default=1.0) or 1.0
    for t in valid_t:
        a, b = where.get(t.source), where.get(t.target)
        if a is None or b is None:
            continue
        width = 1.2 + 6.0 * t.valid_length_deg / lmax
        # a quadratic Bezier in data coordinates, bent by _BEND x the chord
        chord = b - a
        ctrl = 0.5 * (a + b) + _BEND * np.array([chord[1], -chord[0]])
        path = MplPath([tuple(a), tuple(ctrl), tuple(b)], [1, 3, 3])
        ax.add_patch(
            PathPatch(path, fill=False, lw=width, edgecolor=TRANSITION_COLOUR, alpha=0.8,
                      capstyle="round", zorder=2)
        )  # fmt: skip
        mid = 0.25 * a + 0.5 * ctrl + 0.25 * b
        ax.annotate(
            f"{_transition_tag(atlas, t)}\n{t.valid_length_deg:.1f}\u00b0",
            xy=(float(mid[0]), float(mid[1])),
            ha="center",
            va="center",
            fontsize=FONT_TEXT - 1,
            bbox={"boxstyle": "round,pad=0.2", "facecolor": "white", "alpha": 0.9,
                  "edgecolor": TRANSITION_COLOUR, "lw": 0.6},
            zorder=6,
        )  # fmt: skip
    for k in live:
        p = where[k]
        ax.scatter(
            [p[0]],
            [p[1]],
            s=size_of[k],
            color=colours[k],
            edgecolors="black" if k == 0 else "0.35",
            linewidths=2.6 if k == 0 else 0.8,
            zorder=4,
        )
        ax.text(
            float(p[0]),
            float(p[1]),
            atlas.formations[k].label,
            ha="center",
            va="center",
            fontsize=FONT_LABEL - 1,
            fontweight="bold" if k == 0 else "normal",
            path_effects=[patheffects.withStroke(linewidth=2.5, foreground="white")],
            zorder=7,  # above the edge labels: a node is never hidden
        )
    handles = [
        Line2D([], [], marker="o", ls="", ms=9, mfc="0.8", mec="black", mew=2.4,
               label=f"scene's own formation ({atlas.formations[0].label})"),
        Line2D([], [], marker="o", ls="", ms=6, mfc="0.8", mec="0.35",
               label="node area ~ valid area (both sheets)"),
        Line2D([], [], color=TRANSITION_COLOUR, lw=4, label="transition: width ~ valid length"),
    ]  # fmt: skip
    _legend(fig, atlas, handles, ncol=3, what="label", note="; edges labelled link a\u2192b")
    return fig
