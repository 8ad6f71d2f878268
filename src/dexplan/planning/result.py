"""The result of planning: :class:`Plan`, a joint trajectory on one sheet and its mechanics.

Examples
--------
>>> from dexplan.maps import compute_maps
>>> from dexplan.model import default_scene
>>> from dexplan.planning import plan_path
>>> scene = default_scene()
>>> p = plan_path(scene, compute_maps(scene, grid=61), start_deg=(105, 75),
...               goal_deg=(130, 110), objective="grip")
>>> bool(p.objective_value == p.min_normal_force == p.values["min_normal_force"].min())
True
>>> "min_normal_force" in p.to_dict()
True
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexplan.planning.measures import PathMeasures
from dexplan.planning.objectives import PATH_QUANTITIES, integrands

__all__ = ["Plan", "json_float", "summary_keys"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]


def json_float(x: float) -> float | None:
    """JSON has no infinity: unbounded (inf) and undefined (nan) values become null."""
    return float(x) if math.isfinite(x) else None


def summary_keys() -> tuple[str, ...]:
    """The summary fields of every plan, in the order of ``plan.json``: the length, the
    mean mu_max, each path quantity's worst value, each integrand's path integral."""
    return (
        "length_deg",
        "mean_mu_max",
        *(q.summary for q in PATH_QUANTITIES.values()),
        *(f.summary for f in integrands().values()),
    )


@dataclass(frozen=True, eq=False)
class Plan:
    """A planned joint trajectory on one sheet and its mechanics.

    Per-waypoint arrays have ``k = n_waypoints`` rows, from the requested start exactly to
    the requested goal exactly: the centres of the grid cells of the optimal grid path,
    joined to the start and the goal by straight pieces (waypoints at most one grid step
    apart), or, when ``smoothed``, points of its straightened version at most one grid
    step apart. Each quantity is for the direction of motion (see
    :mod:`dexplan.planning.measures` for waypoints where it changes), the joining pieces'
    included. Angles in degrees.

    Attributes
    ----------
    scene_name, sheet, objective : str
    mu : float
        Friction coefficient of ``normal_forces``, ``tangential_forces``, ``joint_torques``.
    direction_mode : {"move", "nominal"}
    constraints : mapping of str to float (read-only)
        The constraints that were imposed, by name (``min_mu``, ``max_force``, ...).
    start_deg, goal_deg : (2,) the requested start and goal (moved by whole turns into
        the maps' window), the first and last waypoint
    start_cell, goal_cell : (int, int) grid indices of the cells nearest to the first and
        last waypoint
    cells : int (k, 2) grid indices of every waypoint (of its nearest cell when smoothed)
    measures : PathMeasures
        The mechanics along the path; its fields are the plan's own: ``theta_deg`` (k,
        2), ``pose`` (k, 3) x, y, phi (degrees), ``normal_forces`` and
        ``tangential_forces`` (k, n_contacts), ``mu_max`` (k,) inf where unbounded,
        ``velocity_margin_deg`` (k,), ``joint_torques`` (k, n_joints); ``values``: every
        path quantity's waypoint values (the worse of arriving and leaving: their worst
        is the summary's); ``summary``: the path's numbers (:func:`summary_keys`), each
        also an attribute (``plan.min_mu_max``).
    objective_value : float
        The objective's value (the summary field that the objective optimises).
    verified_samples : int
        Configurations checked valid on ``sheet`` by the dense verification.
    replans : int
        Verification rounds that removed an edge or a cell and planned again.
    smoothed : bool
        Whether the grid path was shortened by straight pieces and, for a bottleneck
        objective, refined off the grid.
    warnings : tuple of str
        What the plan's numbers do not show by themselves, one sentence each: a friction
        ``mu`` above the path's mu_max at some waypoint (there the all-sliding forces and
        torques are not those of the planned motion; the first such waypoint is named).
    friction : tuple of float
        The friction coefficient of each contact (``mu`` is the largest; mu_max along the
        path is the bound on that scale for these ratios).
    objective_bound : float, optional
        A bottleneck plan's proven bound (:mod:`dexplan.planning.bounds`): no path from
        start to goal can do better (an upper bound for a maximised objective, a lower
        one for a minimised one). None: not computed.
    bounds : mapping, optional
        The bound's details (endpoint and grid connectivity bounds, which is tighter,
        the gap): :meth:`~dexplan.planning.bounds.ObjectiveBound.to_dict`.
    tie : mapping, optional
        How a tie was broken (:func:`~dexplan.planning.bounds.tie_break`), if it was.
    method : {"any-angle", "grid"}
        The search that planned it (:data:`~dexplan.planning.anyangle.METHODS`).
    """

    scene_name: str
    sheet: str
    objective: str
    mu: float
    direction_mode: str
    constraints: Mapping[str, float]
    start_deg: Array
    goal_deg: Array
    start_cell: tuple[int, int]
    goal_cell: tuple[int, int]
    cells: IntArray
    measures: PathMeasures
    objective_value: float
    verified_samples: int
    replans: int = 0
    smoothed: bool = False
    warnings: tuple[str, ...] = ()
    friction: tuple[float, ...] = ()
    objective_bound: float | None = None
    bounds: Mapping[str, Any] | None = None
    tie: Mapping[str, Any] | None = None
    method: str = "grid"

    def __post_init__(self) -> None:
        object.__setattr__(self, "constraints", MappingProxyType(dict(self.constraints)))
        object.__setattr__(self, "warnings", tuple(self.warnings))

    def __getattr__(self, name: str) -> Any:
        # the measures' fields and summary numbers (called only for names not found)
        measures = self.__dict__.get("measures")
        if measures is not None and not name.startswith("__"):
            return getattr(measures, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @property
    def theta_deg(self) -> Array:
        """Joint angles of the waypoints, degrees (k, 2)."""
        return self.measures.theta_deg

    @property
    def pose(self) -> Array:
        """Object pose at the waypoints (k, 3): x, y, phi (degrees)."""
        return self.measures.pose

    @property
    def tangential_forces(self) -> Array:
        """Tangential contact forces (k, n_contacts), of the same move as the normal ones."""
        return self.measures.tangential_forces

    @property
    def normal_forces(self) -> Array:
        """Normal contact forces (k, n_contacts): at each waypoint those of the move
        (arriving or leaving) whose largest force is larger."""
        return self.measures.normal_forces

    @property
    def mu_max(self) -> Array:
        """mu_max at the waypoints (k,), the smaller of arriving and leaving."""
        return self.measures.mu_max

    @property
    def velocity_margin_deg(self) -> Array:
        """Velocity margin at the waypoints (k,), degrees, the smaller of the two moves."""
        return self.measures.velocity_margin_deg

    @property
    def joint_torques(self) -> Array:
        """Joint torques (k, n_joints): those of the move whose largest one is larger."""
        return self.measures.joint_torques

    @property
    def values(self) -> Mapping[str, Array]:
        """Every path quantity's waypoint values (read-only mapping)."""
        return self.measures.values

    @property
    def summary(self) -> Mapping[str, float]:
        """The path's numbers (read-only mapping; :func:`summary_keys`)."""
        return self.measures.summary

    @property
    def length_deg(self) -> float:
        """Path length in joint space (degrees)."""
        return float(self.summary["length_deg"])

    @property
    def n_waypoints(self) -> int:
        """Number of waypoints k."""
        return int(self.theta_deg.shape[0])

    def summary_dict(self) -> dict[str, float | None]:
        """The summary measures and the objective's value (JSON-ready: inf, nan -> None)."""
        out = {k: json_float(self.summary[k]) for k in summary_keys()}
        out["objective_value"] = json_float(self.objective_value)
        return out

    def to_dict(self) -> dict[str, Any]:
        """The JSON document of the plan (``plan.json``); inf and nan become None."""
        waypoints = []
        for k in range(self.n_waypoints):
            waypoints.append(
                {
                    "theta_deg": self.theta_deg[k].tolist(),
                    "pose": self.pose[k].tolist(),
                    "normal_forces": self.normal_forces[k].tolist(),
                    "tangential_forces": self.tangential_forces[k].tolist(),
                    "mu_max": json_float(float(self.mu_max[k])),
                    "velocity_margin_deg": json_float(float(self.velocity_margin_deg[k])),
                    "joint_torques": self.joint_torques[k].tolist(),
                    # the worse of the two moves, per path quantity: the summary's worst
                    # values are these waypoints' worst
                    "path_values": {
                        name: json_float(float(v[k])) for name, v in self.values.items()
                    },
                }
            )
        return {
            "scene": self.scene_name,
            "sheet": str(self.sheet),
            "objective": self.objective,
            "mu": self.mu,
            "friction": list(self.friction),
            "direction_mode": self.direction_mode,
            "method": self.method,
            "constraints": dict(self.constraints),
            "start_deg": self.start_deg.tolist(),
            "goal_deg": self.goal_deg.tolist(),
            "start_cell": list(self.start_cell),
            "goal_cell": list(self.goal_cell),
            "n_waypoints": self.n_waypoints,
            **self.summary_dict(),
            "verified_samples": self.verified_samples,
            "replans": self.replans,
            "smoothed": self.smoothed,
            "warnings": list(self.warnings),
            "objective_bound": (
                None if self.objective_bound is None else json_float(self.objective_bound)
            ),
            **({"bounds": dict(self.bounds)} if self.bounds is not None else {}),
            **({"tie": dict(self.tie)} if self.tie is not None else {}),
            "waypoints": waypoints,
        }
