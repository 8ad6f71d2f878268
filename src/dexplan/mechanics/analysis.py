"""Everything at once: the per-point analysis the maps, the planner and the command line
use, and :data:`QUANTITIES`, the one list of its per-point fields.

:func:`analyse` runs the pose, statics, sliding and friction stages on a batch of joint
angles for one sheet and returns a :class:`GraspAnalysis`. The engines
(:mod:`dexplan.engine`) compute exactly the fields of :data:`QUANTITIES`; map sets store
them, in that order, under those names.

Examples
--------
>>> import numpy as np
>>> from dexplan.mechanics import LABEL_NAMES
>>> from dexplan.model import default_scene
>>> scene = default_scene()
>>> r = analyse(scene, np.radians([105.0, 75.0]), sheet="+")
>>> int(r.label), LABEL_NAMES[int(r.label)]
(4, 'valid')
>>> np.round(r.normal_forces, 4).tolist()
[1.0471, 10.352, 1.0471]
>>> round(float(r.mu_max), 4), round(float(r.velocity_margin_deg), 3)
(0.4948, 4.581)
>>> [q.name for q in QUANTITIES][:3]
['label', 'pose', 'det_wn']
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any, Final, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.errors import ConfigurationError
from dexplan.mechanics.friction import (
    Friction,
    as_friction,
    forces_at,
    friction_polynomials,
    mu_max_of,
)
from dexplan.mechanics.geometry import as_joint_angles
from dexplan.mechanics.pose import SheetGeometry, sheet_geometry
from dexplan.mechanics.sliding import motion_of, sliding_matrix, unit_joint_velocity
from dexplan.mechanics.statics import (
    DEFAULT_TOLERANCES,
    Tolerances,
    dual_columns,
    external_wrench,
    frictionless_forces,
    joint_torques_of,
    labels_of,
)
from dexplan.model import Scene

__all__ = [
    "QUANTITIES",
    "ContactForces",
    "GraspAnalysis",
    "Quantity",
    "QuantityFields",
    "analyse",
    "analyse_geometry",
    "contact_forces",
    "joint_torques",
    "mu_max",
    "quantity",
    "velocity_margin_deg",
]

Array = NDArray[np.float64]
#: What a quantity has per point: one value, one per contact, one per joint, or a pose.
Per = Literal["point", "contact", "joint", "pose"]


@dataclass(frozen=True)
class Quantity:
    """A per-point field of the analysis.

    Attributes
    ----------
    name : str
        Field name (of :class:`GraspAnalysis`, of the maps, of the ``maps.npz`` keys).
    per : {"point", "contact", "joint", "pose"}
        Trailing shape: none, (n_contacts,), (n_joints,) or (3,) (x, y, phi).
    unit : str
        Unit of the values ("" for pure numbers; forces and torques are in the scene's).
    description : str
        One line for documentation and figure titles.
    integer : bool
        Stored as int8 (the label) rather than as floats.
    """

    name: str
    per: Per
    unit: str
    description: str
    integer: bool = False

    def trailing_shape(self, n_contacts: int, n_joints: int) -> tuple[int, ...]:
        """The per-point shape of this field for a scene's contact and joint counts."""
        return {"point": (), "contact": (n_contacts,), "joint": (n_joints,), "pose": (3,)}[self.per]


def _meta(per: Per, unit: str, description: str, *, integer: bool = False) -> dict[str, Any]:
    """A :class:`QuantityFields` field's :class:`Quantity` description (its metadata)."""
    return {"per": per, "unit": unit, "description": description, "integer": integer}


@dataclass(frozen=True)
class QuantityFields:
    """The per-point fields of the analysis, in storage order: the one list of them.

    Shapes: batch ``(...)``, per contact ``(..., n_contacts)``, per joint
    ``(..., n_joints)``, a pose ``(..., 3)``; NaN where there is no pose on the sheet. The
    pose's phi is radians in an analysis and degrees in maps. :class:`GraspAnalysis`, the
    engines' point values and the map sets' sheets all have these fields;
    :data:`QUANTITIES` describes them.

    Attributes
    ----------
    label : int8, 1-4 (infeasible, singular, unstable, valid), from the frictionless forces
    pose : x, y, phi
    det_wn : det W_n (> 0 on sheet +, < 0 on sheet -)
    frictionless_normal_forces : normal contact forces at mu = 0
    normal_forces, tangential_forces : contact forces at the friction (all sliding)
    xi : sliding velocities for the unit joint velocity
    mu_max : friction bound of the all-sliding mode; inf where unbounded, 0 where a contact
        rolls (for unequal friction: the largest scale of the friction ratio that keeps
        every contact sliding)
    velocity_margin_deg : joint-velocity error margin (degrees)
    joint_torques : quasi-static joint torques at the friction
    """

    label: NDArray[np.int8] = field(
        metadata=_meta(
            "point", "", "label 1-4: infeasible, singular, unstable, valid", integer=True
        )
    )
    pose: Array = field(metadata=_meta("pose", "", "object pose x, y, phi"))
    det_wn: Array = field(metadata=_meta("point", "", "det W_n (> 0 on sheet +, < 0 on sheet -)"))
    frictionless_normal_forces: Array = field(
        metadata=_meta("contact", "N", "normal contact forces at mu = 0")
    )
    normal_forces: Array = field(
        metadata=_meta("contact", "N", "normal contact forces at mu (all sliding)")
    )
    tangential_forces: Array = field(
        metadata=_meta("contact", "N", "friction forces at mu (all sliding)")
    )
    xi: Array = field(
        metadata=_meta("contact", "", "sliding velocities for the unit joint velocity")
    )
    mu_max: Array = field(metadata=_meta("point", "", "friction bound of the all-sliding mode"))
    velocity_margin_deg: Array = field(
        metadata=_meta("point", "deg", "joint-velocity error margin")
    )
    joint_torques: Array = field(metadata=_meta("joint", "N m", "quasi-static joint torques at mu"))


#: The per-point fields, in storage order (from :class:`QuantityFields`).
QUANTITIES: Final[tuple[Quantity, ...]] = tuple(
    Quantity(f.name, **f.metadata) for f in fields(QuantityFields)
)

_BY_NAME: Final = {q.name: q for q in QUANTITIES}


def quantity(name: str) -> Quantity:
    """The :class:`Quantity` called ``name``."""
    try:
        return _BY_NAME[name]
    except KeyError:
        known = ", ".join(_BY_NAME)
        raise ConfigurationError(f"unknown quantity {name!r} (known: {known})") from None


@dataclass(frozen=True)
class GraspAnalysis(QuantityFields):
    """Everything dexplan knows at a batch of joint angles on one sheet: the
    :class:`QuantityFields` (phi in radians) and these.

    Attributes
    ----------
    sheet : {"+", "-"}
    theta : (..., n_joints) joint angles (radians)
    friction : Friction
        Per-contact friction coefficients of ``normal_forces``, ``tangential_forces`` and
        ``joint_torques`` (all-sliding mode in the direction ``joint_velocity``); ``mu``
        is their scale (the one coefficient when they are equal).
    joint_velocity : (..., n_joints) unit joint-velocity direction used for xi and after
    solvable : (...) bool, a pose exists on the sheet
    contact_points : (..., n_contacts, 2)
    """

    sheet: str
    theta: Array
    friction: Friction
    joint_velocity: Array
    solvable: NDArray[np.bool_]
    contact_points: Array

    @property
    def mu(self) -> float:
        """The friction scale (the coefficient, when every contact has the same one)."""
        return self.friction.scale


def analyse_geometry(
    scene: Scene,
    g: SheetGeometry,
    *,
    friction: Friction,
    w: Array,
    tol: Tolerances,
) -> GraspAnalysis:
    """:func:`analyse` from an already computed sheet geometry and unit direction(s) ``w``."""
    gext = external_wrench(scene)
    dual = dual_columns(g)
    cn0 = frictionless_forces(g, gext, dual)
    label = labels_of(scene, g, cn0, tol)
    with np.errstate(invalid="ignore", divide="ignore"):
        k_mat = sliding_matrix(scene, g, dual)
    xi, sign_xi, rolling, margin = motion_of(k_mat, w, tol.rolling)
    poly = friction_polynomials(g, sign_xi, gext, friction.ratio)
    mm = np.where(g.solvable, mu_max_of(poly, rolling), np.nan)
    margin = np.where(g.solvable, margin, np.nan)
    cn, ct = forces_at(poly, cn0, sign_xi, friction)
    with np.errstate(invalid="ignore"):  # forces are inf exactly on a pole of beta(mu)
        torques = joint_torques_of(scene, g, cn, ct)
    return GraspAnalysis(
        sheet=g.sheet,
        theta=g.theta,
        friction=friction,
        joint_velocity=np.broadcast_to(w, g.theta.shape),
        solvable=g.solvable,
        label=label,
        pose=g.pose,
        det_wn=g.det_wn,
        frictionless_normal_forces=cn0,
        normal_forces=cn,
        tangential_forces=ct,
        xi=xi,
        mu_max=mm,
        velocity_margin_deg=margin,
        joint_torques=torques,
        contact_points=g.contact_points,
    )


def analyse(
    scene: Scene,
    theta: ArrayLike,
    *,
    sheet: str,
    mu: float | Sequence[float] | Friction = 0.0,
    joint_velocity: ArrayLike | None = None,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> GraspAnalysis:
    """Everything at joint angles ``theta`` (radians, shape (..., n_joints)) on one sheet.

    Parameters
    ----------
    scene : Scene
    theta : array_like, shape (..., n_joints)
    sheet : {"+", "-"}
    mu : float or sequence of float, default 0
        Friction coefficient (every contact) or one per contact, for the forces and
        torques in the all-sliding mode.
    joint_velocity : array_like, shape (n_joints,) or (..., n_joints), optional
        Direction of the joint velocity (default: the scene's nominal one). Only its
        direction matters; it fixes the sliding directions, hence Xi.
    tol : Tolerances

    Returns
    -------
    GraspAnalysis
    """
    t = as_joint_angles(theta, scene.n_joints)
    w = unit_joint_velocity(scene, joint_velocity)
    try:
        batch = np.broadcast_shapes(t.shape[:-1], w.shape[:-1])
    except ValueError:
        raise ConfigurationError(
            f"joint velocity batch shape {w.shape} does not broadcast with joint angles of "
            f"shape {t.shape}"
        ) from None
    if batch != t.shape[:-1]:
        t = np.broadcast_to(t, (*batch, t.shape[-1]))
    g = sheet_geometry(scene, t, sheet=sheet)
    return analyse_geometry(scene, g, friction=as_friction(mu, scene.n_contacts), w=w, tol=tol)


def mu_max(
    scene: Scene,
    theta: ArrayLike,
    *,
    sheet: str,
    joint_velocity: ArrayLike | None = None,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> Array:
    """Friction bound mu_max, shape (...): inf where unbounded, 0 where a contact rolls."""
    return analyse(scene, theta, sheet=sheet, joint_velocity=joint_velocity, tol=tol).mu_max


def velocity_margin_deg(
    scene: Scene,
    theta: ArrayLike,
    *,
    sheet: str,
    joint_velocity: ArrayLike | None = None,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> Array:
    """Angle (degrees) from the joint-velocity direction to the edge of its sign cone, (...)."""
    r = analyse(scene, theta, sheet=sheet, joint_velocity=joint_velocity, tol=tol)
    return r.velocity_margin_deg


@dataclass(frozen=True)
class ContactForces:
    """Contact forces on the object, per contact (..., n_contacts)."""

    normal: Array
    tangential: Array

    @property
    def magnitude(self) -> Array:
        """|f_i| = sqrt(c_n^2 + c_t^2)."""
        return np.hypot(self.normal, self.tangential)


def contact_forces(
    scene: Scene,
    theta: ArrayLike,
    *,
    sheet: str,
    mu: float | Sequence[float] = 0.0,
    joint_velocity: ArrayLike | None = None,
) -> ContactForces:
    """Normal and tangential contact forces at ``mu`` in the all-sliding mode."""
    r = analyse(scene, theta, sheet=sheet, mu=mu, joint_velocity=joint_velocity)
    return ContactForces(r.normal_forces, r.tangential_forces)


def joint_torques(
    scene: Scene,
    theta: ArrayLike,
    *,
    sheet: str,
    mu: float | Sequence[float] = 0.0,
    joint_velocity: ArrayLike | None = None,
) -> Array:
    """Quasi-static joint torques tau = J^T f + G(theta), shape (..., n_joints)."""
    return analyse(scene, theta, sheet=sheet, mu=mu, joint_velocity=joint_velocity).joint_torques
