"""The maps layer: every quantity of the mechanics on a grid of joint angles, both sheets.

* :mod:`.grid` - grid axes, steps, cells, the window;
* :mod:`.compute` - :func:`compute_maps`, chunked over threads by an engine;
* :mod:`.mapset` - :class:`MapSet` and :class:`SheetMaps` (frozen), ``maps.npz``;
* :mod:`.topology` - the valid region's cells, components and holes, :func:`region_summary`.

Array layout: element ``[i, j]`` of every map is at ``(theta1_deg[i], theta2_deg[j])``.
Angles in a MapSet are degrees (its field names say so), matching ``maps.npz``.

Examples
--------
>>> from dexplan.model import default_scene
>>> ms = compute_maps(default_scene(), grid=21)
>>> region_summary(ms)["sheets"]["+"]["n_components"] >= 1
True
"""

from dexplan.engine import AUTO_COMPILED_MIN_POINTS, BACKENDS, backends
from dexplan.maps import memory as memory  # estimates and limits: dexplan.maps.memory
from dexplan.maps.compute import FLOAT64_MAX_POINTS, compute_maps, resolve_dtype
from dexplan.maps.grid import GRID_UNIFORMITY_TOL, Grid, fmt_deg, grid_axes
from dexplan.maps.mapset import MapSet, SheetMaps, load_maps
from dexplan.maps.topology import ValidRegion, region_summary

__all__ = [
    "AUTO_COMPILED_MIN_POINTS",
    "BACKENDS",
    "FLOAT64_MAX_POINTS",
    "GRID_UNIFORMITY_TOL",
    "Grid",
    "MapSet",
    "SheetMaps",
    "ValidRegion",
    "backends",
    "compute_maps",
    "fmt_deg",
    "grid_axes",
    "load_maps",
    "region_summary",
    "resolve_dtype",
]
