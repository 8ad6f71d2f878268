"""The mechanics along a polyline of joint angles, measured the way the planner judges it.

With ``direction="move"`` each segment's quantities are those for its own joint velocity
(a zero-length segment and a one-point path use the scene's nominal one); a waypoint gets
the worse of its arriving and leaving segment's values. With ``direction="nominal"``
everything is for the scene's nominal joint velocity (the paper's evaluation). Forces
and torques at a waypoint are the vectors of the move with the larger maximum; every
path quantity's waypoint value is the worse of the two moves' values, so a path's
summary of a quantity is exactly the worst of its waypoint values.

Examples
--------
>>> from dexplan.model import default_scene
>>> scene = default_scene()
>>> along = path_measures(scene, [(105, 75), (106, 76)], sheet="+")
>>> nominal = path_measures(scene, [(105, 75), (106, 75)], sheet="+", direction="nominal")
>>> round(float(along.mu_max[0]), 4), round(float(nominal.mu_max[0]), 4)
(0.4948, 0.4948)
>>> path_measures(scene, [(105, 75), (106, 75)], sheet="+").mu_max.round(4).tolist()
[0.1727, 0.2117]
>>> sorted(along.summary)[:3]
['integral_inverse_mu', 'length_deg', 'max_abs_joint_torque']
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Final, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan._arrays import frozen_copy
from dexplan.engine import Engine, NumpyEngine
from dexplan.errors import ConfigurationError
from dexplan.mechanics import (
    DEFAULT_TOLERANCES,
    Sheet,
    Tolerances,
    as_friction,
    check_sheet,
    unit_joint_velocity,
)
from dexplan.model import Scene
from dexplan.planning.objectives import PATH_QUANTITIES, integrands

__all__ = ["DIRECTION_MODES", "DirectionMode", "PathMeasures", "measure_path", "path_measures"]

Array = NDArray[np.float64]
DirectionMode = Literal["move", "nominal"]

#: How the joint-velocity direction of the mechanics is chosen: "move" (the direction of
#: each move; the default) or "nominal" (the scene's fixed nominal direction for every
#: move, as in the paper).
DIRECTION_MODES: Final = ("move", "nominal")


def check_direction(direction: str) -> DirectionMode:
    """Return ``direction`` if it is one of :data:`DIRECTION_MODES`, else raise."""
    if direction == "move":
        return "move"
    if direction == "nominal":
        return "nominal"
    raise ConfigurationError(
        f"direction must be one of {', '.join(DIRECTION_MODES)}, got {direction!r}"
    )


@dataclass(frozen=True, eq=False)
class PathMeasures:
    """The mechanics along a polyline of joint angles (degrees) on one sheet.

    Per-waypoint arrays have k rows. ``values`` holds every path quantity's waypoint
    values (:data:`~dexplan.planning.objectives.PATH_QUANTITIES`), ``summary`` the path's
    numbers: ``length_deg``, ``mean_mu_max`` (length-weighted, trapezoid rule per move),
    each path quantity's worst value and each integrand's path integral; both are also
    readable as attributes (``m.min_mu_max``, ``m.integral_inverse_mu``).
    """

    theta_deg: Array
    pose: Array
    normal_forces: Array
    tangential_forces: Array
    mu_max: Array
    velocity_margin_deg: Array
    joint_torques: Array
    values: Mapping[str, Array]
    summary: Mapping[str, float]

    def __getattr__(self, name: str) -> float:
        summary = self.__dict__.get("summary", {})
        if name in summary:
            return float(summary[name])
        raise AttributeError(name)

    @property
    def length_deg(self) -> float:
        """Path length in joint space (degrees)."""
        return float(self.summary["length_deg"])


def _directions(scene: Scene, theta: Array, direction: str) -> tuple[Array, Array]:
    """Arriving and leaving unit directions at each waypoint (radians in), (k, n_joints)."""
    k = theta.shape[0]
    nominal = unit_joint_velocity(scene, None)
    if direction == "move" and k > 1:
        steps = np.diff(theta, axis=0)
        # np.hypot for two joints: the very numbers the planner's moves use
        norm = (
            np.hypot(steps[:, 0], steps[:, 1])
            if steps.shape[1] == 2
            else np.sqrt((steps * steps).sum(-1))
        )[:, None]
        w = np.where(norm > 0, steps / np.where(norm > 0, norm, 1.0), nominal)
        return np.concatenate([w[:1], w], axis=0), np.concatenate([w, w[-1:]], axis=0)
    both = np.broadcast_to(nominal, (k, scene.n_joints))
    return both, both


def measure_path(engine: Engine, th_deg: Array, *, sheet: Sheet, direction: str) -> PathMeasures:
    """:func:`path_measures` with a given engine (``th_deg`` checked, (k, n_joints))."""
    k = th_deg.shape[0]
    theta = np.radians(th_deg)
    w_in, w_out = _directions(engine.scene, theta, direction)
    arr, lea = engine.analyse_both(theta, np.asarray(w_in), np.asarray(w_out), sheet)
    idx = np.arange(k)
    fsel = (lea.normal_forces.max(-1) > arr.normal_forces.max(-1)).astype(np.int64)
    tsel = (np.abs(lea.joint_torques).max(-1) > np.abs(arr.joint_torques).max(-1)).astype(np.int64)
    normal = np.stack([arr.normal_forces, lea.normal_forces])[fsel, idx]
    tangential = np.stack([arr.tangential_forces, lea.tangential_forces])[fsel, idx]
    torques = np.stack([arr.joint_torques, lea.joint_torques])[tsel, idx]
    pose = np.array(arr.pose, dtype=np.float64)
    pose[:, 2] = np.degrees(pose[:, 2])

    values = {
        name: frozen_copy(q.worse(q.at(arr), q.at(lea))) for name, q in PATH_QUANTITIES.items()
    }
    seg_len = np.hypot(*np.diff(th_deg, axis=0).T) if k > 1 else np.zeros(0)
    length = float(seg_len.sum())
    summary: dict[str, float] = {"length_deg": length}
    mu_max = values["mu_max"]
    moving = k > 1 and length > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        if moving:
            mu_a, mu_b = lea.mu_max[:-1], arr.mu_max[1:]  # leaving k, arriving k + 1
            summary["mean_mu_max"] = float((seg_len * 0.5 * (mu_a + mu_b)).sum() / length)
        else:
            summary["mean_mu_max"] = float(mu_max.min())
        for name, q in PATH_QUANTITIES.items():
            summary[q.summary] = q.worst(values[name])
        for f in integrands().values():
            if moving:
                f_a, f_b = np.asarray(f.of(lea))[:-1], np.asarray(f.of(arr))[1:]
                summary[f.summary] = float((seg_len * 0.5 * (f_a + f_b)).sum())
            else:
                summary[f.summary] = 0.0
    return PathMeasures(
        theta_deg=frozen_copy(th_deg),
        pose=frozen_copy(pose),
        normal_forces=frozen_copy(normal),
        tangential_forces=frozen_copy(tangential),
        mu_max=mu_max,
        velocity_margin_deg=values["velocity_margin_deg"],
        joint_torques=frozen_copy(torques),
        values=MappingProxyType(values),
        summary=MappingProxyType(summary),
    )


def path_measures(
    scene: Scene,
    theta_deg: ArrayLike,
    *,
    sheet: str,
    mu: Any = 0.0,
    direction: DirectionMode = "move",
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> PathMeasures:
    """Evaluate the mechanics along any polyline of joint angles, the way the planner does
    (see the module docs). The polyline is not checked for validity here.

    Parameters
    ----------
    scene : Scene
    theta_deg : array_like (k, n_joints)
        Waypoints in degrees.
    sheet : {"+", "-"}
    mu : float or sequence of float
        Friction coefficient (or one per contact) of the forces and torques.
    direction : {"move", "nominal"}
    tol : Tolerances
    """
    th_deg = np.asarray(theta_deg, dtype=np.float64)
    if th_deg.ndim != 2 or th_deg.shape[1] != scene.n_joints or th_deg.shape[0] < 1:
        raise ConfigurationError(
            f"theta_deg must have shape (k, {scene.n_joints}) with k >= 1, got {th_deg.shape}"
        )
    engine = NumpyEngine(scene, friction=as_friction(mu, scene.n_contacts), tol=tol)
    return measure_path(
        engine, th_deg, sheet=check_sheet(sheet), direction=check_direction(direction)
    )
