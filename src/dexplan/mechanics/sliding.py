"""Kinematics of sliding: the sliding-velocity matrix K, the sliding velocities xi = K w,
their sign pattern and the velocity margin (docs/mechanics.md, sliding velocities and
velocity margin).

Keeping every contact gives W_n^T q_dot = J_n theta_dot; the object then slides relative
to the hand along each contact tangent at xi = W_t^T q_dot - J_t theta_dot = K theta_dot.

Examples
--------
>>> import numpy as np
>>> from dexplan.model import default_scene
>>> scene = default_scene()
>>> sliding_velocities(scene, np.radians([105, 75]), sheet="+").round(4).tolist()
[-1.6218, 0.3719, -1.7167]
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.errors import ConfigurationError
from dexplan.mechanics.pose import SheetGeometry, sheet_geometry
from dexplan.mechanics.statics import Vec3, dot3, dual_columns, tangential_columns
from dexplan.model import Scene

__all__ = [
    "hand_velocities",
    "motion_of",
    "sliding_matrix",
    "sliding_velocities",
    "sliding_velocity_matrix",
    "unit_joint_velocity",
]

Array = NDArray[np.float64]


def unit_joint_velocity(scene: Scene, joint_velocity: ArrayLike | None) -> Array:
    """The joint-velocity direction as a unit vector (default: the scene's nominal one).

    Accepts shape (n_joints,) or any (..., n_joints) that broadcasts against the joint
    angles. Any finite non-zero vector is accepted, however large or small its entries
    (it is divided by its largest entry before its norm is taken, so the norm neither
    overflows nor underflows).

    Raises
    ------
    ConfigurationError
        On the wrong shape, an entry that is NaN or infinite, or a zero vector.
    """
    w = np.asarray(
        scene.window.nominal_joint_velocity if joint_velocity is None else joint_velocity,
        dtype=np.float64,
    )
    if w.ndim == 0 or w.shape[-1] != scene.n_joints:
        raise ConfigurationError(
            f"joint velocity must have shape (..., {scene.n_joints}), got shape {w.shape}"
        )
    if not np.all(np.isfinite(w)):
        raise ConfigurationError(f"joint velocity must be finite, got {w.tolist()}")
    big = np.abs(w).max(-1, keepdims=True)
    if np.any(big == 0):
        raise ConfigurationError(f"joint velocity must be non-zero, got {w.tolist()}")
    v = w / big  # largest entry +-1: the sum of squares is in [1, n_joints]
    return v / np.sqrt((v * v).sum(-1, keepdims=True))


def hand_velocities(
    scene: Scene, g: SheetGeometry
) -> tuple[tuple[tuple[int, Array, Array], ...], ...]:
    """Per contact, ``(j, J_n[i, j], J_t[i, j])`` for each joint j that moves its link: the
    hand's normal and tangential velocity at the contact point per unit joint rate (t = J n;
    other joints contribute nothing, the palm's contact no entry)."""
    cx = g.x[..., None] + g.rx
    cy = g.y[..., None] + g.ry
    out = []
    for i, c in enumerate(scene.contacts):
        nx, ny = g.nx[..., i], g.ny[..., i]
        out.append(
            tuple(
                (j, nx * vx + ny * vy, (-ny) * vx + nx * vy)
                for j, vx, vy in scene.hand.point_jacobian(c.link, cx[..., i], cy[..., i])
            )
        )
    return tuple(out)


def sliding_matrix(scene: Scene, g: SheetGeometry, dual: Vec3) -> Array:
    """K (..., n_contacts, n_joints) with xi = K theta_dot.

    Column j collects, for each contact on a link that joint j moves, the object's
    response to the hand's normal velocity there (through W_n^{-T}) minus the hand's
    tangential velocity at that contact.
    """
    wt = tangential_columns(g)
    det = g.det_wn[..., None]
    nc = scene.n_contacts
    k_mat = np.zeros((*g.det_wn.shape, nc, scene.n_joints))
    for i, per_joint in enumerate(hand_velocities(scene, g)):
        for j, jn, jt in per_joint:
            d_i = (dual[0][..., i : i + 1], dual[1][..., i : i + 1], dual[2][..., i : i + 1])
            gki = dot3(wt, d_i) / det  # (..., nc): Wt_k . D_i / det for all k
            k_mat[..., :, j] += gki * jn[..., None]
            k_mat[..., i, j] -= jt
    return k_mat


def motion_of(k_mat: Array, w: Array, rolling_tol: float) -> tuple[Array, Array, Any, Array]:
    """For the unit direction(s) ``w`` (..., n_joints): xi = K w, its sign pattern (0 where
    a contact rolls), whether any contact rolls, and the velocity margin in degrees
    (min_i asin(|K_i . w| / |K_i|); 0 where a contact rolls)."""
    xi = (k_mat * w[..., None, :]).sum(-1)
    k_norm = np.sqrt((k_mat * k_mat).sum(-1))
    with np.errstate(invalid="ignore"):
        rolls = np.abs(xi) <= rolling_tol * k_norm
        rolling = rolls.any(-1)
        sign_xi = np.where(rolls, 0.0, np.sign(xi))
        ratio = np.where(k_norm > 0, np.abs(xi) / np.where(k_norm > 0, k_norm, 1.0), 0.0)
        margin = np.degrees(np.arcsin(np.clip(ratio, 0.0, 1.0))).min(-1)
    margin = np.where(rolling, 0.0, margin)
    return xi, sign_xi, rolling, margin


def sliding_velocity_matrix(scene: Scene, theta: ArrayLike, *, sheet: str) -> Array:
    """K with xi = K theta_dot, shape (..., n_contacts, n_joints)."""
    g = sheet_geometry(scene, theta, sheet=sheet)
    with np.errstate(invalid="ignore", divide="ignore"):
        return sliding_matrix(scene, g, dual_columns(g))


def sliding_velocities(
    scene: Scene, theta: ArrayLike, *, sheet: str, joint_velocity: ArrayLike | None = None
) -> Array:
    """xi = K w for the unit joint-velocity direction w, shape (..., n_contacts)."""
    k_mat = sliding_velocity_matrix(scene, theta, sheet=sheet)
    w = unit_joint_velocity(scene, joint_velocity)
    return (k_mat * w[..., None, :]).sum(-1)
