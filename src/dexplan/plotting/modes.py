"""Figures of contact modes: the mode map over the joint space, both sheets."""

from __future__ import annotations

from typing import Any, Final

import numpy as np
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.figure import Figure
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
    contour_at,
    new_figure,
    show_grid,
)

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


def plot_mode_map(mode_map: ModeMap, *, valid: dict[str, Any] | None = None) -> Figure:
    """The contact mode at every grid point, sheet "+" left, "-" right.

    Each consistent mode has its own colour (the legend names its code, contact by
    contact in the scene's order, with its share of the points that have a pose);
    points with several consistent modes are "ambiguous", points with none "jam".

    Parameters
    ----------
    mode_map : ModeMap
    valid : dict of sheet -> bool array, optional
        The valid region of each sheet (e.g. ``maps.sheets[s].valid``), outlined in black.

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
    n_pose = int((both != NO_POSE).sum())
    for ax, sheet in zip(axes, SHEETS, strict=True):
        m = mode_map.sheets[sheet].mode
        img = np.full(m.shape, 3, dtype=np.int16)
        img[m == NO_POSE] = 0
        img[m == JAM] = 1
        img[m == AMBIGUOUS] = 2
        for v, code in lookup.items():
            img[m == v] = code
        show_grid(ax, grid, img, cmap=cmap, norm=norm)
        if valid is not None and valid.get(sheet) is not None and np.any(valid[sheet]):
            contour_at(ax, grid, np.asarray(valid[sheet], dtype=float), 0.5, colors="black",
                       linewidths=1.6, zorder=3)  # fmt: skip
        angle_axes(ax, grid)
        jam = int((m == JAM).sum())
        amb = int((m == AMBIGUOUS).sum())
        ax.set_title(f"sheet {sheet}: {jam} jam, {amb} ambiguous points", fontsize=FONT_LABEL)
    mu = ", ".join(f"{v:g}" for v in mode_map.friction)
    w = ", ".join(f"{v:.3g}" for v in mode_map.joint_velocity)
    links = ", ".join(mode_map.contact_links) if mode_map.contact_links else "contact order"
    fig.suptitle(
        f"Contact modes of scene {mode_map.scene_name!r}: mu = ({mu}), joint velocity ({w})\n"
        f"letters per contact ({links}): + slides along +t, - along -t, 0 sticks, x separates",
        fontsize=FONT_TITLE,
    )

    def share(v: int) -> str:
        return f"{100 * float((both == v).sum()) / max(n_pose, 1):.1f} %"

    handles: list[Any] = [
        Patch(facecolor=MODE_COLOURS[i], edgecolor="0.4", label=f"{mode_label(v)}  ({share(v)})")
        for i, v in enumerate(shown)
    ]
    if len(order) > len(shown):
        handles.append(Patch(facecolor="#bbbbbb", edgecolor="0.4", label="other modes"))
    handles += [
        Patch(facecolor=AMBIGUOUS_COLOUR, edgecolor="0.4", label=f"ambiguous ({share(AMBIGUOUS)})"),
        Patch(facecolor=JAM_COLOUR, edgecolor="0.4", label=f"jam: no mode ({share(JAM)})"),
        Patch(facecolor=NO_POSE_COLOUR, edgecolor="0.4", label="no pose"),
    ]
    if valid is not None:
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], color="black", lw=1.6, label="valid region (label 4)"))
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 5),
               fontsize=FONT_LEGEND, frameon=False)  # fmt: skip
    return fig
