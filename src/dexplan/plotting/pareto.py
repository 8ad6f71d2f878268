"""The Pareto front of path length against a bottleneck (``dexplan plan --pareto``).

Examples
--------
>>> from dexplan.planning import ParetoFront, ParetoPoint
>>> front = ParetoFront("mu", "mu_max", "mu_max", "", 1,
...                     (ParetoPoint(0.1, 43.0, 0.1, "shortest"),
...                      ParetoPoint(0.3, 48.9, 0.389, "optimum")), bound=0.416)
>>> fig = plot_pareto(front)
>>> len(fig.axes)
1
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from dexplan.plotting._common import FONT_LABEL, FONT_LEGEND, FONT_TITLE, new_figure

if TYPE_CHECKING:  # not at run time: importing the figures does not load the planner
    from dexplan.planning import ParetoFront

__all__ = ["plot_pareto"]


def plot_pareto(front: ParetoFront, *, title: str | None = None) -> Figure:
    """Length against the bottleneck: the front as a step line over the levels (the
    shortest length found at each level), the paths found as points at their achieved
    bottleneck, the proven bound as a vertical line (and the grid's connectivity bound,
    dashed, where it differs).

    Parameters
    ----------
    front : ParetoFront
    title : str, optional
        Default: names the objective.
    """
    fig = new_figure(7.0, 4.6)
    ax = fig.add_subplot()
    levels = np.array([p.level for p in front.points])
    lengths = np.array([p.length_deg for p in front.points])
    values = np.array([p.value for p in front.points])
    # the front as a function of the level: the shortest path found whose bottleneck
    # meets it, so it steps where a path's achieved value is passed
    pts = sorted({(front.sign * v, ln) for v, ln in zip(values, lengths, strict=True)})
    x = front.sign * np.array([levels.min() * front.sign, *(v for v, _ in pts)])
    if front.sign < 0:
        x[0] = levels.max()
    y = np.array([pts[0][1], *(ln for _, ln in pts)])
    ax.step(x, y, where="pre", color="#0072b2", lw=2.0, label="front (shortest path found)")
    ax.plot(values, lengths, "o", color="#0072b2", ms=6, label="paths (achieved bottleneck)")
    ax.plot(levels, lengths, "|", color="#555555", ms=10, label="levels planned")
    unit = f" ({front.unit})" if front.unit else ""
    if front.bound is not None and math.isfinite(front.bound):
        ax.axvline(front.bound, color="#d55e00", lw=1.6, label=f"proven bound {front.bound:.4g}")
    c = front.connectivity
    if c is not None and math.isfinite(c) and (front.bound is None or c != front.bound):
        ax.axvline(c, color="#d55e00", lw=1.2, ls="--", label=f"grid connectivity {c:.4g}")
    worst = "smallest" if front.sign > 0 else "largest"
    what = (
        front.label
        if front.label.split()[0] in ("smallest", "largest")
        else (f"{worst} {front.label}")
    )
    if front.unit and f"({front.unit})" in what:
        unit = ""
    ax.set_xlabel(f"{what} along the path{unit}", fontsize=FONT_LABEL)
    ax.set_ylabel("path length (deg)", fontsize=FONT_LABEL)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=FONT_LEGEND, loc="best")
    ax.set_title(
        title or f"Pareto front: length against {front.objective} ({len(front.points)} levels)",
        fontsize=FONT_TITLE,
    )
    return fig
