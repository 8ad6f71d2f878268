"""Figures of the mu-space at one configuration (:mod:`dexplan.mechanics.muspace`):
(mu_1, mu_2) slices of the contact-mode regions at fixed mu_3, and the modes along
equal friction.

Both figures colour a mode set the same way (:func:`mode_set_colours`): the empty set
(the grasp jams) pale grey, every other set a colour of a colour-blind-safe palette, in
the order the sets are listed.

Examples
--------
>>> import numpy as np
>>> from dexplan.model import default_scene
>>> from dexplan.mechanics.muspace import mu_space
>>> space = mu_space(default_scene(), np.radians([105.0, 75.0]), [1, 1], volume_grid=8)
>>> fig = plot_equal_mu(space)
>>> len(fig.axes)
1
>>> mode_set_label(("-+-", "0+x")), mode_set_label(())
('-+- and 0+x (ambiguous)', 'no mode (jam)')
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any, Final

import numpy as np
from matplotlib import patheffects
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from dexplan.mechanics.muspace import MuSlices, MuSpace
from dexplan.plotting._common import FONT_LABEL, FONT_LEGEND, FONT_TEXT, FONT_TITLE, new_figure

__all__ = [
    "JAM_COLOUR",
    "MODE_SET_COLOURS",
    "mode_set_colours",
    "mode_set_label",
    "plot_equal_mu",
    "plot_mu_slices",
]

ModeSetCodes = tuple[str, ...]

#: The colour of the empty mode set: no mode is consistent, the grasp jams.
JAM_COLOUR: Final = "#d9d9d9"
#: Colours of the other mode sets, in order: pale enough for black curves on top, and
#: distinct for the common colour-vision deficiencies (Okabe-Ito hues, lightened).
MODE_SET_COLOURS: Final = (
    "#7fbfe6",  # sky blue
    "#f2b85c",  # orange
    "#6cc5a4",  # bluish green
    "#e3a1c8",  # reddish purple
    "#efe77a",  # yellow
    "#e88c5a",  # vermillion
    "#6f9fcf",  # blue
    "#b8b8e8",  # lavender
    "#a5d48e",  # green
    "#d9b38c",  # tan
)
_BOUNDARY_COLOUR: Final = "#1a1a1a"
_CUBE_COLOUR: Final = "#c0003c"


def mode_set_label(modes: ModeSetCodes) -> str:
    """How a mode set is named in legends: its codes, or "no mode (jam)"."""
    if not modes:
        return "no mode (jam)"
    if len(modes) == 1:
        return modes[0]
    return ", ".join(modes[:-1]) + f" and {modes[-1]} (ambiguous)"


def mode_set_colours(sets: Iterable[ModeSetCodes]) -> dict[ModeSetCodes, str]:
    """A colour for each distinct mode set, in the order given (cycling the palette)."""
    out: dict[ModeSetCodes, str] = {}
    k = 0
    for s in sets:
        if s in out:
            continue
        if not s:
            out[s] = JAM_COLOUR
        else:
            out[s] = MODE_SET_COLOURS[k % len(MODE_SET_COLOURS)]
            k += 1
    return out


def _fmt(x: float) -> str:
    if not np.isfinite(x):
        return "unbounded"
    return f"{x:.4g}"


def _mu_name(i: int, contact_names: Sequence[str]) -> str:
    return rf"$\mu_{i + 1}$ ({contact_names[i]})"


def _legend_below(fig: Figure, handles: list[Any], ncols: int) -> None:
    fig.legend(
        handles=handles,
        loc="outside lower center",
        ncols=max(1, ncols),
        fontsize=FONT_LEGEND,
        frameon=False,
        handlelength=2.4,
    )


def _draw_slice(
    ax: Axes,
    slices: MuSlices,
    k: int,
    colours: dict[ModeSetCodes, str],
) -> bool:
    """One (mu_1, mu_2) slice; whether the cube's square was drawn."""
    axis = slices.mu_axis
    h = 0.5 * (axis[1] - axis[0])
    lut = ListedColormap([colours[s] for s in slices.mode_sets])
    ax.imshow(
        slices.set_index[k].T,
        origin="lower",
        extent=(axis[0] - h, axis[-1] + h, axis[0] - h, axis[-1] + h),
        cmap=lut,
        vmin=-0.5,
        vmax=len(slices.mode_sets) - 0.5,
        interpolation="nearest",
        aspect="equal",
    )
    for j in range(len(slices.boundary_modes)):
        f = slices.boundaries[k, j]
        if np.nanmin(f) < 0.0 < np.nanmax(f):
            ax.contour(
                axis,
                axis,
                f.T,
                levels=[0.0],
                colors=_BOUNDARY_COLOUR,
                linewidths=1.3,
            )
    drawn = False
    m = slices.cube
    if m > 0 and slices.mu3[k] <= m:
        side = min(m, float(axis[-1]) + h)
        ax.add_patch(
            Rectangle(
                (0.0, 0.0),
                side,
                side,
                fill=False,
                edgecolor=_CUBE_COLOUR,
                linewidth=2.0,
                linestyle=(0, (5, 2)),
                zorder=5,
            )
        )
        drawn = True
    ax.set_xlim(axis[0] - h, axis[-1] + h)
    ax.set_ylim(axis[0] - h, axis[-1] + h)
    at_cube = " = cube" if slices.mu3[k] == m else ""
    ax.set_title(
        rf"$\mu_3$ = {slices.mu3[k]:.3g}{at_cube} ({slices.contact_names[2]})",
        fontsize=FONT_LABEL,
    )
    ax.set_xlabel(_mu_name(0, slices.contact_names), fontsize=FONT_LABEL)
    ax.set_ylabel(_mu_name(1, slices.contact_names), fontsize=FONT_LABEL)
    ax.tick_params(labelsize=FONT_TEXT)
    return drawn


def plot_mu_slices(slices: MuSlices, space: MuSpace | None = None) -> Figure:
    """The contact-mode regions on (mu_1, mu_2) slices at each fixed mu_3.

    Parameters
    ----------
    slices : MuSlices
        From :func:`dexplan.mechanics.muspace.mu_slices`.
    space : MuSpace, optional
        The same configuration's :func:`~dexplan.mechanics.muspace.mu_space`: its mode
        sets come first in the colour order (so that both figures agree) and its
        configuration is named in the title.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per slice (two columns), a legend of the mode sets, the boundary
        curves and the all-sliding cube (dashed square where mu_3 <= cube).
    """
    order = [*(space.mode_sets if space is not None else ()), *slices.mode_sets]
    colours = mode_set_colours(order)
    n = slices.mu3.size
    ncols = 1 if n == 1 else 2
    nrows = (n + ncols - 1) // ncols
    fig = new_figure(5.0 * ncols + 0.4, 4.6 * nrows + 1.4)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    cube_drawn = False
    for k in range(nrows * ncols):
        ax = axes[k // ncols][k % ncols]
        if k >= n:
            ax.set_axis_off()
            continue
        cube_drawn |= _draw_slice(ax, slices, k, colours)
    title = "contact modes over per-contact friction"
    if space is not None:
        deg = ", ".join(f"{t:g}" for t in space.theta_deg)
        vel = ", ".join(f"{v:g}" for v in space.joint_velocity)
        title += (
            f"\nscene {space.scene_name!r}, theta = ({deg}) deg, sheet {space.sheet}, "
            f"joint velocity ({vel})"
        )
    fig.suptitle(title, fontsize=FONT_TITLE)
    present = list(dict.fromkeys(s for s in order if s in slices.mode_sets))
    handles: list[Any] = [
        Patch(facecolor=colours[s], edgecolor="0.4", label=mode_set_label(s)) for s in present
    ]
    if slices.boundary_modes:
        handles.append(
            Line2D([], [], color=_BOUNDARY_COLOUR, linewidth=1.3, label="mode region boundary")
        )
    if cube_drawn:
        handles.append(
            Line2D(
                [],
                [],
                color=_CUBE_COLOUR,
                linewidth=2.0,
                linestyle=(0, (5, 2)),
                label=f"all-sliding cube, m = {_fmt(slices.cube)}",
            )
        )
    _legend_below(fig, handles, ncols=min(len(handles), 3))
    return fig


def plot_equal_mu(space: MuSpace) -> Figure:
    """The consistent modes along equal friction mu_1 = mu_2 = mu_3 = mu, 0 to max_mu:
    one coloured band per interval, each breakpoint marked and labelled.

    Parameters
    ----------
    space : MuSpace

    Returns
    -------
    matplotlib.figure.Figure
        One axes (mu on x) and a legend of the mode sets.
    """
    colours = mode_set_colours(space.mode_sets)
    fig = new_figure(9.5, 3.2)
    ax = fig.add_subplot()
    top = space.max_mu
    for iv in space.equal_mu:
        ax.broken_barh(
            [(iv.lower, iv.upper - iv.lower)],
            (0.0, 1.0),
            facecolors=colours[iv.modes],
            edgecolors="0.35",
            linewidth=0.8,
        )
        width = (iv.upper - iv.lower) / top
        text = mode_set_label(iv.modes) if iv.modes else "jam"
        if width * 9.0 * 72 / FONT_TEXT >= 0.65 * len(text) + 1:  # fits in the band
            ax.text(
                0.5 * (iv.lower + iv.upper),
                0.5,
                text,
                ha="center",
                va="center",
                fontsize=FONT_TEXT,
                family="monospace",
            )
    breaks = [iv.upper for iv in space.equal_mu[:-1]]
    halo = [patheffects.withStroke(linewidth=3, foreground="white")]
    level = 0
    for j, b in enumerate(breaks):
        level = 1 - level if _close(breaks, j, top) else 0
        ax.vlines(b, 0.0, 1.02 + 0.16 * level, color="black", linewidth=1.4)
        ax.text(
            b,
            1.04 + 0.16 * level,
            f"{b:.6g}",
            ha="center",
            va="bottom",
            fontsize=FONT_TEXT,
            path_effects=halo,
        )
    ax.set_xlim(0.0, top)
    ax.set_ylim(0.0, 1.45)
    ax.set_yticks([])
    for side in ("left", "right", "top"):
        ax.spines[side].set_visible(False)
    ax.set_xlabel(r"equal friction $\mu$ = $\mu_1$ = $\mu_2$ = $\mu_3$", fontsize=FONT_LABEL)
    ax.tick_params(labelsize=FONT_TEXT)
    deg = ", ".join(f"{t:g}" for t in space.theta_deg)
    ax.set_title(
        f"contact modes along equal friction - scene {space.scene_name!r}, theta = ({deg}) "
        f"deg, sheet {space.sheet}\nmu_max = {_fmt(space.mu_max)} (all-sliding "
        f"{space.all_sliding}), cube = {_fmt(space.cube)}",
        fontsize=FONT_LABEL,
    )
    present = list(dict.fromkeys(iv.modes for iv in space.equal_mu))
    handles: list[Any] = [
        Patch(facecolor=colours[s], edgecolor="0.4", label=mode_set_label(s)) for s in present
    ]
    _legend_below(fig, handles, ncols=min(len(handles), 4))
    return fig


def _close(breaks: Sequence[float], j: int, top: float) -> bool:
    """Breakpoint j is within 6 % of the axis of its left neighbour (labels would touch)."""
    return j > 0 and breaks[j] - breaks[j - 1] < 0.06 * top
