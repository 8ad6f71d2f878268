"""Figures of a design sweep: each measure against the varied parameters, and the best
designs' valid regions side by side."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any, Final

import numpy as np
from matplotlib.figure import Figure

from dexplan.maps import MapSet
from dexplan.plotting._common import angle_axes, new_figure, show_grid

__all__ = ["plot_sweep_best", "plot_sweep_measures"]


def _label(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return "(" + ", ".join(_label(x) for x in v) + ")"
    return str(v)


def _axis(values: Sequence[Any]) -> tuple[list[Any], np.ndarray, bool]:
    """Distinct values in order, each row's position, and whether they are numbers."""
    keys = [json.dumps(v, sort_keys=True) for v in values]
    distinct = list(dict.fromkeys(keys))
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
    if numeric:
        distinct.sort(key=lambda k: float(json.loads(k)))
    pos = np.array([distinct.index(k) for k in keys])
    return [json.loads(k) for k in distinct], pos, numeric


#: Units of the measures whose name does not say it (others: counts and fractions).
MEASURE_UNITS: Final = {"best_mu": "mu_max", "seconds": "s"}


def plot_sweep_measures(
    columns: Mapping[str, Sequence[Any]],
    keys: Sequence[str],
    measures: Sequence[str],
) -> Figure:
    """One panel per measure: a line against the first varied key (one line per value of
    the second key, if any, when there are two), or with two keys a heat map over both.
    More than two keys: the best (largest) value over the others.

    Parameters
    ----------
    columns : mapping
        Column name -> values, one per design (the sweep's results table as lists;
        error rows have None measures).
    keys : sequence of str
        The varied keys (columns).
    measures : sequence of str
        The measure columns to draw.
    """
    n = max(len(measures), 1)
    ncol = min(n, 3)
    nrow = math.ceil(n / ncol)
    fig = new_figure(4.2 * ncol, 3.4 * nrow)
    if not keys:
        ax = fig.add_subplot(1, 1, 1)
        ax.text(0.5, 0.5, "nothing varied: one design", ha="center", va="center")
        ax.set_axis_off()
        return fig
    xs, xpos, xnum = _axis(columns[keys[0]])
    heat = len(keys) >= 2
    if heat:
        ys, ypos, _ = _axis(columns[keys[1]])
    for k, m in enumerate(measures):
        ax = fig.add_subplot(nrow, ncol, k + 1)
        vals = np.array([np.nan if v is None else float(v) for v in columns[m]], dtype=float)
        if heat:
            grid = np.full((len(xs), len(ys)), np.nan)
            for i, j, v in zip(xpos, ypos, vals, strict=True):
                if np.isfinite(v) and not (np.isfinite(grid[i, j]) and grid[i, j] >= v):
                    grid[i, j] = v
            im = ax.imshow(
                np.ma.masked_invalid(grid).T, origin="lower", aspect="auto", cmap="viridis"
            )
            ax.set_xticks(range(len(xs)), [_label(x) for x in xs], fontsize=7, rotation=45)
            ax.set_yticks(range(len(ys)), [_label(y) for y in ys], fontsize=7)
            ax.set_ylabel(keys[1], fontsize=8)
            fig.colorbar(im, ax=ax, shrink=0.85)
        else:
            best = np.full(len(xs), np.nan)
            for i, v in zip(xpos, vals, strict=True):
                if np.isfinite(v) and not (np.isfinite(best[i]) and best[i] >= v):
                    best[i] = v
            xv = np.array([float(x) for x in xs]) if xnum else np.arange(len(xs))
            ax.plot(xv, best, "o-", ms=3)
            if not xnum:
                ax.set_xticks(xv, [_label(x) for x in xs], fontsize=7, rotation=45)
            ax.grid(alpha=0.3)
        ax.set_xlabel(keys[0], fontsize=8)
        more = " (best over the other keys)" if len(keys) > (2 if heat else 1) else ""
        unit = MEASURE_UNITS.get(m, "")
        ax.set_title(m + (f" ({unit})" if unit else "") + more, fontsize=9)
        if heat and np.isnan(grid).any():
            ax.set_facecolor("#dddddd")
    if heat:
        fig.text(  # below the axes (figures are saved with a tight bounding box)
            0.5,
            -0.02,
            "grey: no value (the design failed, or no plan: start or goal not valid, or not "
            "connected; see the error and plan_error columns)",
            ha="center",
            va="top",
            fontsize=8,
        )
    return fig


def plot_sweep_best(designs: Sequence[tuple[str, MapSet]], *, sheet: str = "+") -> Figure:
    """The valid region (``sheet``) of each of a few designs side by side, each titled
    with its text (its varied values and measure)."""
    n = max(len(designs), 1)
    fig = new_figure(3.6 * n, 3.6)
    for k, (title, maps) in enumerate(designs):
        ax = fig.add_subplot(1, n, k + 1)
        valid = maps.sheets[sheet].valid.astype(float)
        show_grid(ax, maps, np.ma.masked_equal(valid, 0.0), cmap="Greens", vmin=0, vmax=1.3)
        angle_axes(ax, maps)
        ax.set_title(title, fontsize=8)
    fig.suptitle(f"best designs: valid region, sheet {sheet}", fontsize=10)
    return fig
