"""Statics: the external wrench, W_n and its dual columns, frictionless contact forces,
the four labels and joint torques (docs/mechanics.md, wrench matrices, labels, torques).

Wrenches are about the object's centre of mass; ``W_n c_n + g_ext = 0`` throughout.

Examples
--------
>>> import numpy as np
>>> from dexplan.model import default_scene
>>> scene = default_scene()
>>> grasp_labels(scene, np.radians([[105, 75], [60, 140]]), sheet="+").tolist()
[4, 1]
>>> frictionless_normal_forces(scene, np.radians([105, 75]), sheet="+").round(4).tolist()
[1.0471, 10.352, 1.0471]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.mechanics.pose import SheetGeometry, sheet_geometry
from dexplan.model import Scene

__all__ = [
    "DEFAULT_TOLERANCES",
    "DET_TOL",
    "GEOMETRY_TOL",
    "INFEASIBLE",
    "LABEL_NAMES",
    "ROLLING_TOL",
    "SINGULAR",
    "UNSTABLE",
    "VALID",
    "Tolerances",
    "Vec3",
    "cross3",
    "dot3",
    "dual_columns",
    "external_wrench",
    "frictionless_forces",
    "frictionless_normal_forces",
    "grasp_labels",
    "joint_torques_of",
    "labels_of",
    "normal_columns",
    "normal_wrench_matrix",
    "tangential_columns",
    "tangential_wrench_matrix",
]

Array = NDArray[np.float64]
#: A batch of 3-vectors as three component arrays (wrenches: fx, fy, moment).
Vec3 = tuple[Array, Array, Array]

#: Label codes (paper figure 2), tested in this order.
INFEASIBLE: Final = 1
SINGULAR: Final = 2
UNSTABLE: Final = 3
VALID: Final = 4
LABEL_NAMES: Final = {1: "infeasible", 2: "singular", 3: "unstable", 4: "valid"}

#: Slack on the geometric inequalities F_B2, F_B3 >= 0 and 0 <= extent <= L, as a
#: fraction of the scene's size (:attr:`Scene.length_scale`, so it scales with the
#: scene): an edge lying flat on a link gives F = 0 up to rounding (~1e-16 of the size);
#: 1e-12 absorbs that and nothing visible.
GEOMETRY_TOL: Final = 1e-12
#: W_n is singular where |det W_n| <= DET_TOL * (product of its column norms), both
#: measured with lengths in units of the scene's length scale l (the moment row divided
#: by l: columns (n_i ; (r_i x n_i) / l), det W_n / l): invariant under scaling the
#: scene, independent of its unit, and far below any grid cell's det (~1e-2).
DET_TOL: Final = 1e-9
#: A contact rolls (xi_i = 0) where |xi_i| <= ROLLING_TOL * |K_i| (K_i: row i of the
#: sliding-velocity matrix, w a unit vector): rounding level for a dot product.
ROLLING_TOL: Final = 1e-12


@dataclass(frozen=True)
class Tolerances:
    """The named tolerances used by the labels and the friction analysis."""

    geometry: float = GEOMETRY_TOL
    det: float = DET_TOL
    rolling: float = ROLLING_TOL


DEFAULT_TOLERANCES: Final = Tolerances()


def cross3(p: Vec3, q: Vec3) -> Vec3:
    """p x q for batches of 3-vectors."""
    return (p[1] * q[2] - p[2] * q[1], p[2] * q[0] - p[0] * q[2], p[0] * q[1] - p[1] * q[0])


def dot3(p: Vec3, q: Vec3) -> Array:
    """p . q for batches of 3-vectors."""
    return p[0] * q[0] + p[1] * q[1] + p[2] * q[2]


def _roll(p: Vec3, k: int) -> Vec3:
    return (np.roll(p[0], -k, -1), np.roll(p[1], -k, -1), np.roll(p[2], -k, -1))


def normal_columns(g: SheetGeometry) -> Vec3:
    """The columns of W_n, (n_i ; r_i x n_i), as three (..., n_contacts) arrays."""
    return (g.nx, g.ny, g.moment_n)


def tangential_columns(g: SheetGeometry) -> Vec3:
    """The columns of W_t, (t_i ; r_i x t_i) with t = J n, as three arrays."""
    return (-g.ny, g.nx, g.moment_t)


def external_wrench(scene: Scene) -> Array:
    """g_ext = (m g_vec ; 0) + the scene's extra external wrench, shape (3,).

    Examples
    --------
    >>> from dexplan.model import default_scene
    >>> external_wrench(default_scene()).tolist()
    [0.0, -9.81, 0.0]
    """
    gv = scene.object.mass * scene.gravity.vector
    return np.array([gv[0], gv[1], 0.0]) + scene.object.external_wrench


def dual_columns(g: SheetGeometry) -> Vec3:
    """D_i = W_{i+1} x W_{i+2}: W_n^{-T} = D / det W_n (column i of the result is D_i)."""
    w = normal_columns(g)
    return cross3(_roll(w, 1), _roll(w, 2))


def frictionless_forces(g: SheetGeometry, gext: Array, dual: Vec3) -> Array:
    """c_n = -W_n^{-1} g_ext from the dual columns, (..., n_contacts)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        det = g.det_wn[..., None]
        return -dot3((gext[0], gext[1], gext[2]), dual) / det


def labels_of(scene: Scene, g: SheetGeometry, cn: Array, tol: Tolerances) -> NDArray[np.int8]:
    """Labels 1-4 from the geometry and the frictionless forces, in the documented order."""
    slack = tol.geometry * scene.length_scale
    with np.errstate(invalid="ignore"):
        geom_bad = (
            (g.f_next < -slack)
            | (g.f_prev < -slack)
            | (g.extent < -slack)
            | (g.extent > g.length + slack)
        ).any(-1)
        infeasible = ~g.solvable | geom_bad
        # W_n in units of the length scale (see DET_TOL): scale-invariant
        ell = scene.length_scale
        m = g.moment_n / ell
        col_norms = np.sqrt(1.0 + m * m).prod(-1)
        singular = np.abs(g.det_wn) / ell <= tol.det * col_norms
        unstable = (cn < 0).any(-1)
    lab = np.full(g.det_wn.shape, VALID, dtype=np.int8)
    lab[unstable] = UNSTABLE
    lab[singular] = SINGULAR
    lab[infeasible] = INFEASIBLE
    return lab


def joint_torques_of(scene: Scene, g: SheetGeometry, cn: Array, ct: Array) -> Array:
    """tau = J^T f + G(theta): per joint, the moment about its base of the forces on the
    links it moves, plus holding its link's own weight; (..., n_joints)."""
    # f = c_n n + c_t t with t = J n = (-ny, nx)
    fx = cn * g.nx - ct * g.ny
    fy = cn * g.ny + ct * g.nx
    cx = g.x[..., None] + g.rx
    cy = g.y[..., None] + g.ry
    hand = scene.hand
    tau = hand.gravity_torques(np.cos(g.theta), np.sin(g.theta), scene.gravity.vector)
    out = [tau[..., j] for j in range(scene.n_joints)]
    for i, c in enumerate(scene.contacts):
        for j in hand.moving_joints(c.link):
            b = hand.joint_base(j)
            vx, vy = cx[..., i] - b[0], cy[..., i] - b[1]
            out[j] = out[j] + vx * fy[..., i] - vy * fx[..., i]
    return np.stack(out, axis=-1)


def normal_wrench_matrix(scene: Scene, theta: ArrayLike, *, sheet: str) -> Array:
    """W_n, shape (..., 3, n_contacts): column i = (n_i ; r_i x n_i)."""
    return sheet_geometry(scene, theta, sheet=sheet).normal_wrench_matrix


def tangential_wrench_matrix(scene: Scene, theta: ArrayLike, *, sheet: str) -> Array:
    """W_t, shape (..., 3, n_contacts): column i = (t_i ; r_i x t_i), t = J n."""
    return sheet_geometry(scene, theta, sheet=sheet).tangential_wrench_matrix


def frictionless_normal_forces(scene: Scene, theta: ArrayLike, *, sheet: str) -> Array:
    """c_n = -W_n^{-1} g_ext, shape (..., n_contacts)."""
    g = sheet_geometry(scene, theta, sheet=sheet)
    return frictionless_forces(g, external_wrench(scene), dual_columns(g))


def grasp_labels(
    scene: Scene, theta: ArrayLike, *, sheet: str, tol: Tolerances = DEFAULT_TOLERANCES
) -> NDArray[np.int8]:
    """Labels 1-4 (infeasible, singular, unstable, valid), shape (...)."""
    g = sheet_geometry(scene, theta, sheet=sheet)
    cn = frictionless_forces(g, external_wrench(scene), dual_columns(g))
    return labels_of(scene, g, cn, tol)
