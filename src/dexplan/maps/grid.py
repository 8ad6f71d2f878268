"""Regular grids of two joint angles: axes in degrees, steps, cells, the window.

Element ``[i, j]`` of every map is at ``(theta1_deg[i], theta2_deg[j])``; its flat index
is ``i * n2 + j``.

Examples
--------
>>> g = Grid.of_axes(np.linspace(60, 160, 101), np.linspace(40, 140, 51))
>>> g.shape, g.step.tolist()
((101, 51), [1.0, 2.0])
>>> g.nearest_index([[105.2, 75.9]]).tolist()
[[45, 18]]
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan._arrays import frozen_copy
from dexplan.errors import ConfigurationError, PlanningError
from dexplan.model import Scene

__all__ = ["GRID_UNIFORMITY_TOL", "Grid", "fmt_deg", "grid_axes"]

Array = NDArray[np.float64]

#: Relative tolerance on the uniformity of a map's grid axes: linspace spacing varies by
#: rounding only (~1e-15 relative); anything larger means a non-uniform axis.
GRID_UNIFORMITY_TOL: Final = 1e-9


def fmt_deg(theta: ArrayLike) -> str:
    """``(105, 75)``: joint angles (degrees) as messages print them."""
    t = np.asarray(theta, dtype=np.float64)
    return f"({t[0]:.6g}, {t[1]:.6g})"


def grid_axes(
    scene: Scene,
    grid: int | Sequence[int] | None,
    theta1: Sequence[float] | None,
    theta2: Sequence[float] | None,
) -> tuple[Array, Array]:
    """The axes (degrees) of a grid over the scene's window (or the given windows)."""
    if scene.n_joints != 2:
        raise ConfigurationError(
            f"maps are over two joint angles; this scene has {scene.n_joints} joints"
        )
    if grid is None:
        n1 = n2 = scene.window.grid
    elif isinstance(grid, int | np.integer):
        n1 = n2 = int(grid)
    else:
        n1, n2 = (int(g) for g in grid)
    if n1 < 2 or n2 < 2:
        raise ConfigurationError(f"grid must be at least 2 points per axis, got {grid!r}")
    w1 = scene.window.theta1 if theta1 is None else tuple(theta1)
    w2 = scene.window.theta2 if theta2 is None else tuple(theta2)
    for name, w in (("theta1", w1), ("theta2", w2)):
        if len(w) != 2 or not np.all(np.isfinite(w)) or not w[0] < w[1]:
            raise ConfigurationError(f"{name} window must be (low, high) with low < high, got {w}")
    return np.linspace(w1[0], w1[1], n1), np.linspace(w2[0], w2[1], n2)


@dataclass(frozen=True, eq=False)
class Grid:
    """A regular grid of two joint angles (degrees): its axes and derived geometry."""

    theta1_deg: Array
    theta2_deg: Array

    @classmethod
    def of_axes(cls, theta1_deg: ArrayLike, theta2_deg: ArrayLike) -> Grid:
        """A grid from its two axes (copied, read-only)."""
        return cls(frozen_copy(theta1_deg), frozen_copy(theta2_deg))

    @property
    def shape(self) -> tuple[int, int]:
        """(n1, n2)."""
        return (int(self.theta1_deg.size), int(self.theta2_deg.size))

    @cached_property
    def step(self) -> Array:
        """The step of each axis in degrees, (2,).

        Raises
        ------
        ConfigurationError
            If an axis is not uniform (the planner's moves need one step per axis).
        """
        steps = []
        for name, ax in (("theta1", self.theta1_deg), ("theta2", self.theta2_deg)):
            dd = np.diff(ax)
            if ax.size < 2 or np.ptp(dd) > GRID_UNIFORMITY_TOL * abs(float(dd.mean())):
                raise ConfigurationError(f"the maps' {name} axis is not a uniform grid")
            steps.append(float(dd.mean()))
        return frozen_copy(steps)

    @property
    def origin(self) -> Array:
        """(theta1_deg[0], theta2_deg[0])."""
        return np.array([self.theta1_deg[0], self.theta2_deg[0]])

    @property
    def cell_area_deg2(self) -> float:
        """Area of one grid cell in square degrees."""
        d1 = float(np.ptp(self.theta1_deg)) / max(self.theta1_deg.size - 1, 1)
        d2 = float(np.ptp(self.theta2_deg)) / max(self.theta2_deg.size - 1, 1)
        return d1 * d2

    def points_deg(self, cells: ArrayLike) -> Array:
        """Joint angles (degrees) of grid cells given as index pairs (..., 2)."""
        c = np.asarray(cells, dtype=np.int64)
        return np.stack([self.theta1_deg[c[..., 0]], self.theta2_deg[c[..., 1]]], axis=-1)

    def nearest_index(self, theta_deg: ArrayLike) -> NDArray[np.int64]:
        """Index pairs (..., 2) of the cells nearest to joint angles (degrees), unclipped."""
        t = np.asarray(theta_deg, dtype=np.float64)
        return np.rint((t - self.origin) / self.step).astype(np.int64)

    def wrap_into_window(self, theta_deg: ArrayLike, name: str) -> Array:
        """Joint angles (degrees) moved by whole turns into the grid's window (the joint
        space is a torus), the window widened by half a cell on each side.

        Raises
        ------
        PlanningError
            If no turn brings them into the window.
        """
        theta = np.asarray(theta_deg, dtype=np.float64)
        t1, t2 = self.theta1_deg, self.theta2_deg
        lo = np.array([t1[0], t2[0]]) - 0.5 * self.step
        hi = np.array([t1[-1], t2[-1]]) + 0.5 * self.step
        shifted = lo + np.mod(theta - lo, 360.0)
        out = np.where((theta >= lo) & (theta <= hi), theta, shifted)
        if np.any(out < lo) or np.any(out > hi):
            raise PlanningError(
                f"{name} {fmt_deg(theta)} lies outside the map window theta1 "
                f"[{t1[0]:g}, {t1[-1]:g}], theta2 [{t2[0]:g}, {t2[-1]:g}] deg"
            )
        return np.asarray(out)
