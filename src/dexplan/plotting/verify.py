"""Figures of the physics-engine check (:mod:`dexplan.sim`): simulated against
predicted contact forces and sliding velocities along a motion, and a mu bracket.

Both functions return a :class:`~matplotlib.figure.Figure` (object-oriented API, no
``pyplot``).
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from numpy.typing import NDArray

from dexplan.plotting._common import FONT_LABEL, FONT_LEGEND, FONT_TEXT, FONT_TITLE, new_figure
from dexplan.sim import Motion, MuBracket

__all__ = ["CONTACT_COLOURS", "plot_bracket", "plot_motion"]

#: One colour per contact (Okabe-Ito: distinct for every common colour-vision deficiency).
CONTACT_COLOURS: Final = ("#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00")
#: Background of samples that are not judged (ramp, transients, tiny velocity margin).
UNJUDGED_COLOUR: Final = "#ececec"
#: Background of judged samples whose simulated mode disagrees with dexplan.
MISMATCH_COLOUR: Final = "#f4b6b6"


def _spans(ax: Axes, x: NDArray[np.float64], mask: NDArray[np.bool_], colour: str) -> None:
    """Shade the x-ranges of consecutive True samples."""
    if not mask.any():
        return
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    half = 0.5 * (float(np.median(np.diff(x))) if x.size > 1 else 0.0)
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(x[a] - half, x[b - 1] + half, color=colour, lw=0, zorder=0)


def plot_motion(motion: Motion) -> Figure:
    """Simulated (solid) against predicted (dashed) normal forces, friction forces and
    sliding velocities along a simulated motion.

    The x axis is the joint-space distance travelled (degrees). Grey background: samples
    that are not judged (friction ramp, transients after friction comes on or the
    direction changes, tiny velocity margin); red background: judged samples whose
    simulated mode disagrees with dexplan's prediction. Predictions are dexplan's
    all-sliding (3S) values at the simulated joint angles; they are drawn only where
    dexplan predicts that mode.

    Parameters
    ----------
    motion : Motion

    Returns
    -------
    Figure
    """
    fig = new_figure(8.0, 8.6)
    axes = fig.subplots(3, 1, sharex=True)
    x = np.degrees(motion.travel)
    pred = motion.predicted_sliding
    rows = (
        ("normal force c_n", motion.normal_forces, motion.predicted_normal_forces),
        ("friction force c_t", motion.tangential_forces, motion.predicted_tangential_forces),
        ("sliding velocity xi\n(per unit joint speed)", motion.xi, motion.predicted_xi),
    )
    for ax, (name, sim, predicted) in zip(axes, rows, strict=True):
        _spans(ax, x, ~motion.judged, UNJUDGED_COLOUR)
        _spans(ax, x, motion.judged & ~motion.matches, MISMATCH_COLOUR)
        for i in range(sim.shape[1]):
            colour = CONTACT_COLOURS[i % len(CONTACT_COLOURS)]
            ax.plot(x, sim[:, i], color=colour, lw=1.8)
            ax.plot(x, np.where(pred, predicted[:, i], np.nan), color=colour, lw=1.4, ls="--")
        ax.axhline(0.0, color="0.4", lw=0.8, zorder=1)
        ax.set_ylabel(name, fontsize=FONT_LABEL)
        ax.tick_params(labelsize=FONT_TEXT)
        ax.grid(True, color="0.85", lw=0.6)
    axes[-1].set_xlabel("joint-space distance travelled (deg)", fontsize=FONT_LABEL)
    handles: list[Line2D] = [
        Line2D([], [], color=CONTACT_COLOURS[i % len(CONTACT_COLOURS)], lw=1.8, label=lab)
        for i, lab in enumerate(motion.contact_labels)
    ]
    handles += [
        Line2D([], [], color="0.2", lw=1.8, label="MuJoCo"),
        Line2D([], [], color="0.2", lw=1.4, ls="--", label="dexplan (3S)"),
    ]
    fig.legend(handles=handles, fontsize=FONT_LEGEND, loc="outside lower center", ncol=3)
    verdict = "keeps the predicted mode" if motion.keeps_mode else "leaves the predicted mode"
    modes = ", ".join(motion.mode_summary)
    fig.suptitle(
        f"{motion.scene_name}, sheet {motion.sheet}: mu = {motion.mu:g}, "
        f"{math.degrees(motion.speed):.3g} deg/s - {verdict}\nsimulated modes: {modes}",
        fontsize=FONT_TITLE,
    )
    return fig


def plot_bracket(bracket: MuBracket) -> Figure:
    """The bisection on mu: fraction of judged samples with every contact sliding with
    dexplan's signs at each tested mu, the simulated bracket and dexplan's mu_max.

    Parameters
    ----------
    bracket : MuBracket

    Returns
    -------
    Figure
    """
    fig = new_figure(7.0, 4.4)
    ax = fig.subplots()
    lo, hi = bracket.mu_max_range
    ax.axvspan(lo, hi, color="#9fd3f2", alpha=0.6, lw=0, label="dexplan mu_max (simulated joints)")
    ax.axvline(
        bracket.mu_max, color="#0072b2", lw=1.6, label=f"dexplan mu_max = {bracket.mu_max:.5f}"
    )
    if bracket.converged:
        ax.axvspan(
            bracket.low,
            bracket.high,
            color="#d55e00",
            alpha=0.35,
            lw=0,
            label=f"MuJoCo bracket [{bracket.low:.5f}, {bracket.high:.5f}]",
        )
    order = np.argsort(bracket.tested_mu)
    ax.plot(
        bracket.tested_mu[order],
        bracket.sliding_fraction[order],
        color="0.2",
        marker="o",
        ms=5,
        lw=1.0,
        label="MuJoCo: fraction all sliding",
    )
    ax.set_xlabel("friction coefficient mu", fontsize=FONT_LABEL)
    ax.set_ylabel("fraction of judged samples\nwith all contacts sliding", fontsize=FONT_LABEL)
    ax.set_ylim(-0.05, 1.05)
    ax.tick_params(labelsize=FONT_TEXT)
    ax.grid(True, color="0.85", lw=0.6)
    ax.legend(fontsize=FONT_LEGEND, loc="center right", framealpha=0.9)
    t1, t2 = np.degrees(bracket.theta)
    ax.set_title(
        f"{bracket.scene_name}, sheet {bracket.sheet}, theta = ({t1:.4g}, {t2:.4g}) deg",
        fontsize=FONT_TITLE,
    )
    return fig
