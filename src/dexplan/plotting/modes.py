"""Figures of contact modes: the mode map over the joint space, both sheets."""

from __future__ import annotations

from typing import Any, Final

import numpy as np
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from dexplan.maps.modes import ModeMap, mode_label
from dexplan.mechanics import SHEETS
from dexplan.mechanics.modes import AMBIGUOUS, JAM, NO_POSE
from dexplan.plotting._common import (
    FONT_LABEL,
    FONT_LEGEND,
    FONT_TITLE,
    NO_POSE_COLOUR,
    angle_axes,
    cell_outline,
    new_figure,
    show_grid,
)
from dexplan.plotting.maps import view_box

__all__ = ["MODE_COLOURS", "plot_mode_map"]

#: Colours of the modes, in order of their area (Okabe-Ito, then tab10 for more); the
#: special values have fixed ones: a jam dark grey, ambiguous points hatched light pink.
MODE_COLOURS: Final = (
    "#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00", "#CC79A7",
    "#8c564b", "#bcbd22", "#17becf", "#7f7f7f", "#9467bd",
)  # fmt: skip
JAM_COLOUR: Final = "#444444"
AMBIGUOUS_COLOUR: Final = "#f4c2d7"
#: At most this many modes get their own colour; the rest are drawn as "other modes".
MAX_MODE_COLOURS: Final = len(MODE_COLOURS)


def plot_mode_map(
    mode_map: ModeMap, *, valid: dict[str, Any] | None = None, zoom: bool = True
) -> Figure:
    """The contact mode at every grid point, sheet "+" left, "-" right.

    Each consistent mode has its own colour (the legend names its code, contact by
    contact in the scene's order, with its share of the valid points when ``valid`` is
    given, else of the points that have a pose); points with several consistent modes
    are "ambiguous", points with none "jam". The legend names only what the panels show,
    each entry once.

    Parameters
    ----------
    mode_map : ModeMap
    valid : dict of sheet -> bool array, optional
        The valid region of each sheet (e.g. ``maps.sheets[s].valid``), outlined in black.
    zoom : bool, default True
        With ``valid``, show each sheet's valid region and a margin
        (:func:`dexplan.plotting.maps.view_box`) instead of the whole window.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = new_figure(13.5, 7.6)
    axes = fig.subplots(1, 2)
    grid: Any = mode_map  # the grid helpers read theta1_deg, theta2_deg, finger_names
    both = np.concatenate([mode_map.sheets[s].mode.ravel() for s in SHEETS])
    values, counts = np.unique(both[both >= 0], return_counts=True)
    order = [int(v) for v in values[np.argsort(-counts, kind="stable")]]
    shown = order[:MAX_MODE_COLOURS]
    # image codes: 0 no pose, 1 jam, 2 ambiguous, 3 other modes, 4.. the shown modes
    colours = [NO_POSE_COLOUR, JAM_COLOUR, AMBIGUOUS_COLOUR, "#bbbbbb"]
    colours += [MODE_COLOURS[i] for i in range(len(shown))]
    cmap = ListedColormap(colours)
    norm = BoundaryNorm(np.arange(len(colours) + 1) - 0.5, cmap.N)
    lookup = {v: 4 + i for i, v in enumerate(shown)}
    # the shares: of the valid points when the valid region is given, else of those with a pose
    if valid is not None and all(valid.get(s) is not None for s in SHEETS):
        counted = np.concatenate([mode_map.sheets[s].mode[np.asarray(valid[s])] for s in SHEETS])
        of = "valid points"
    else:
        counted, of = both[both != NO_POSE], "points with a pose"
    present: set[int] = set()
    for ax, sheet in zip(axes, SHEETS, strict=True):
        m = mode_map.sheets[sheet].mode
        img = np.full(m.shape, 3, dtype=np.int16)
        img[m == NO_POSE] = 0
        img[m == JAM] = 1
        img[m == AMBIGUOUS] = 2
        for v, code in lookup.items():
            img[m == v] = code
        show_grid(ax, grid, img, cmap=cmap, norm=norm)
        region = None if valid is None else valid.get(sheet)
        if region is not None and np.any(region):
            cell_outline(ax, grid, np.asarray(region, dtype=bool), colors="black",
                         linewidths=1.6, zorder=3)  # fmt: skip
        angle_axes(ax, grid)
        if zoom and region is not None:
            box = view_box(grid, np.asarray(region, dtype=bool))
            if box is not None:
                ax.set_xlim(box[0], box[1])
                ax.set_ylim(box[2], box[3])
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        in1 = (mode_map.theta1_deg >= x0) & (mode_map.theta1_deg <= x1)
        in2 = (mode_map.theta2_deg >= y0) & (mode_map.theta2_deg <= y1)
        present.update(int(c) for c in np.unique(img[np.ix_(in1, in2)]))
        jam = int((m == JAM).sum())
        amb = int((m == AMBIGUOUS).sum())
        ax.set_title(
            f"sheet {sheet}: {jam} jam, {amb} ambiguous points in the window", fontsize=FONT_LABEL
        )
    mu = ", ".join(f"{v:g}" for v in mode_map.friction)
    w = ", ".join(f"{v:.3g}" for v in mode_map.joint_velocity)
    links = ", ".join(mode_map.contact_links) if mode_map.contact_links else "contact order"
    fig.suptitle(
        f"Contact modes of scene {mode_map.scene_name!r}: mu = ({mu}), joint velocity ({w})\n"
        f"letters per contact ({links}): + slides along +t, - along -t, 0 sticks, x separates",
        fontsize=FONT_TITLE,
    )

    def share(v: int) -> str:
        return f"{100 * float((counted == v).sum()) / max(counted.size, 1):.1f} % of {of}"

    handles: list[Any] = [
        Patch(facecolor=MODE_COLOURS[i], edgecolor="0.4", label=f"{mode_label(v)}  ({share(v)})")
        for i, v in enumerate(shown)
        if lookup[v] in present
    ]
    if 3 in present:
        handles.append(Patch(facecolor="#bbbbbb", edgecolor="0.4", label="other modes"))
    if 2 in present:
        handles.append(
            Patch(
                facecolor=AMBIGUOUS_COLOUR, edgecolor="0.4", label=f"ambiguous ({share(AMBIGUOUS)})"
            )
        )
    if 1 in present:
        handles.append(
            Patch(facecolor=JAM_COLOUR, edgecolor="0.4", label=f"jam: no mode ({share(JAM)})")
        )
    if 0 in present:
        handles.append(Patch(facecolor=NO_POSE_COLOUR, edgecolor="0.4", label="no pose"))
    if valid is not None:
        handles.append(Line2D([], [], color="black", lw=1.6, label="valid region (label 4)"))
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 5),
               fontsize=FONT_LEGEND, frameon=False)  # fmt: skip
    return fig
