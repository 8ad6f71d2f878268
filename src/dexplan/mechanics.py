"""Mechanics: wrench matrices, contact forces, labels, sliding velocities, mu_max,
velocity margins and joint torques (MECHANICS.md sections 5-10).

Every function follows the batch contract of :mod:`dexplan.kinematics`: joint
angles ``theta`` of shape ``(..., 2)`` in radians in, arrays ``(..., k)`` out.
:func:`analyse` computes everything at once and is what the maps use; the other
functions are conveniences that compute one quantity.

Examples
--------
>>> import numpy as np
>>> from dexplan.scene import default_scene
>>> scene = default_scene()
>>> r = analyse(scene, np.radians([105.0, 75.0]), sheet="+")
>>> int(r.label), LABEL_NAMES[int(r.label)]
(4, 'valid')
>>> np.round(r.normal_forces, 4).tolist()
[1.0471, 10.352, 1.0471]
>>> round(float(r.mu_max), 4), round(float(r.velocity_margin_deg), 3)
(0.4948, 4.581)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.errors import ConfigurationError
from dexplan.kinematics import SheetGeometry, as_joint_angles, sheet_geometry
from dexplan.scene import Scene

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
    "ContactForces",
    "GraspAnalysis",
    "Tolerances",
    "analyse",
    "analyse_geometry",
    "check_mu",
    "contact_forces",
    "external_wrench",
    "frictionless_normal_forces",
    "grasp_labels",
    "joint_torques",
    "mu_max",
    "normal_wrench_matrix",
    "sliding_velocities",
    "sliding_velocity_matrix",
    "tangential_wrench_matrix",
    "unit_joint_velocity",
    "velocity_margin_deg",
]

Array = NDArray[np.float64]
Vec3 = tuple[Array, Array, Array]

#: Label codes (paper figure 2), tested in this order.
INFEASIBLE: Final = 1
SINGULAR: Final = 2
UNSTABLE: Final = 3
VALID: Final = 4
LABEL_NAMES: Final = {1: "infeasible", 2: "singular", 3: "unstable", 4: "valid"}

#: Slack on the geometric inequalities F_B2, F_B3 >= 0 and 0 <= extent <= L, as a
#: fraction of the scene's size: an edge lying flat on a link gives F = 0 up to
#: rounding (~1e-16 of the size); 1e-12 absorbs that and nothing visible.
GEOMETRY_TOL: Final = 1e-12
#: W_n is singular where |det W_n| <= DET_TOL * (product of its column norms)
#: (MECHANICS section 6): scale-free, and far below any grid cell's det.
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


# ----------------------------------------------------------------------------
# small vector helpers on tuples of component arrays
# ----------------------------------------------------------------------------


def _cross(p: Vec3, q: Vec3) -> Vec3:
    return (p[1] * q[2] - p[2] * q[1], p[2] * q[0] - p[0] * q[2], p[0] * q[1] - p[1] * q[0])


def _dot(p: Vec3, q: Vec3) -> Array:
    return p[0] * q[0] + p[1] * q[1] + p[2] * q[2]


def _roll(p: Vec3, k: int) -> Vec3:
    return (np.roll(p[0], -k, -1), np.roll(p[1], -k, -1), np.roll(p[2], -k, -1))


def _add(p: Vec3, q: Vec3) -> Vec3:
    return (p[0] + q[0], p[1] + q[1], p[2] + q[2])


def _wn(g: SheetGeometry) -> Vec3:
    return (g.nx, g.ny, g.moment_n)


def _wt(g: SheetGeometry) -> Vec3:
    return (-g.ny, g.nx, g.moment_t)


def external_wrench(scene: Scene) -> Array:
    """g_ext = (m g_vec ; 0) + the scene's extra external wrench, shape (3,).

    Examples
    --------
    >>> from dexplan.scene import default_scene
    >>> external_wrench(default_scene()).tolist()
    [0.0, -9.81, 0.0]
    """
    gv = scene.object.mass * scene.gravity.vector
    return np.array([gv[0], gv[1], 0.0]) + scene.object.external_wrench


def unit_joint_velocity(scene: Scene, joint_velocity: ArrayLike | None) -> Array:
    """The joint-velocity direction as a unit vector (default: the scene's nominal one).

    Accepts shape (2,) or any (..., 2) that broadcasts against the joint angles.
    """
    w = np.asarray(
        scene.analysis.nominal_joint_velocity if joint_velocity is None else joint_velocity,
        dtype=np.float64,
    )
    if w.ndim == 0 or w.shape[-1] != scene.n_joints:
        raise ConfigurationError(
            f"joint velocity must have shape (..., {scene.n_joints}), got shape {w.shape}"
        )
    norm = np.sqrt((w * w).sum(-1, keepdims=True))
    if not np.all(np.isfinite(w)) or np.any(norm == 0):
        raise ConfigurationError(f"joint velocity must be finite and non-zero, got {w.tolist()}")
    return w / norm


def check_mu(mu: float) -> float:
    m = float(mu)
    if not np.isfinite(m) or m < 0:
        raise ConfigurationError(f"friction coefficient mu must be finite and >= 0, got {mu!r}")
    return m


# ----------------------------------------------------------------------------
# frictionless statics and labels
# ----------------------------------------------------------------------------


def _dual_columns(g: SheetGeometry) -> Vec3:
    """D_i = W_{i+1} x W_{i+2}: W_n^{-T} = D / det W_n (column i of the result is D_i)."""
    w = _wn(g)
    return _cross(_roll(w, 1), _roll(w, 2))


def _labels(scene: Scene, g: SheetGeometry, cn: Array, tol: Tolerances) -> NDArray[np.int8]:
    slack = tol.geometry * scene.length_scale
    with np.errstate(invalid="ignore"):
        geom_bad = (
            (g.f_next < -slack)
            | (g.f_prev < -slack)
            | (g.extent < -slack)
            | (g.extent > g.length + slack)
        ).any(-1)
        infeasible = ~g.solvable | geom_bad
        col_norms = np.sqrt(1.0 + g.moment_n * g.moment_n).prod(-1)
        singular = np.abs(g.det_wn) <= tol.det * col_norms
        unstable = (cn < 0).any(-1)
    lab = np.full(g.det_wn.shape, VALID, dtype=np.int8)
    lab[unstable] = UNSTABLE
    lab[singular] = SINGULAR
    lab[infeasible] = INFEASIBLE
    return lab


# ----------------------------------------------------------------------------
# kinematics of sliding
# ----------------------------------------------------------------------------


def _sliding_matrix(scene: Scene, g: SheetGeometry, dual: Vec3) -> Array:
    """K (..., n_contacts, n_joints) with xi = K theta_dot (MECHANICS section 7)."""
    wt = _wt(g)
    det = g.det_wn[..., None]
    # G[k, i] = Wt_k . D_i / det W_n
    cx = g.x[..., None] + g.rx
    cy = g.y[..., None] + g.ry
    nc = scene.n_contacts
    k_mat = np.zeros((*g.det_wn.shape, nc, scene.n_joints))
    for i in range(nc):
        j = scene.contact_finger(i)
        if j is None:
            continue
        vx, vy = cx[..., i] - scene.fingers[j].joint[0], cy[..., i] - scene.fingers[j].joint[1]
        jn = vx * g.ny[..., i] - vy * g.nx[..., i]  # n . J(c - b) = (c - b) x n
        jt = g.nx[..., i] * vx + g.ny[..., i] * vy  # t . J(c - b) = n . (c - b)
        d_i = (dual[0][..., i : i + 1], dual[1][..., i : i + 1], dual[2][..., i : i + 1])
        gki = _dot(wt, d_i) / det  # (..., nc): Wt_k . D_i / det for all k
        k_mat[..., :, j] += gki * jn[..., None]
        k_mat[..., i, j] -= jt
    return k_mat


# ----------------------------------------------------------------------------
# closed-form polynomial roots (vectorised)
# ----------------------------------------------------------------------------


def _smallest_positive_root_quadratic(c0: Array, c1: Array, c2: Array) -> Array:
    """Smallest mu > 0 where c0 + c1 mu + c2 mu^2 changes sign; inf if none.

    Solved for v = 1/mu (c0 v^2 + c1 v + c2 = 0), whose leading coefficient c0 is
    the value at mu = 0 and is non-zero wherever the question is posed.
    """
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        b = c1 / c0
        c = c2 / c0
        disc = b * b - 4.0 * c
        sq = np.sqrt(np.where(disc > 0, disc, 0.0))
        q = -0.5 * (b + np.copysign(sq, b))
        r1 = q
        r2 = np.where(q != 0, c / q, 0.0)
        v = np.maximum(np.where(r1 > 0, r1, 0.0), np.where(r2 > 0, r2, 0.0))
        v = np.where(disc > 0, v, 0.0)
        return np.where(v > 0, 1.0 / v, np.inf)


def _real_cubic_roots(a: Array, b: Array, c: Array) -> tuple[Array, Array, Array]:
    """Real roots of v^3 + a v^2 + b v + c (NaN for complex ones), Newton-polished."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        p = b - a * a / 3.0
        q = (2.0 * a * a * a) / 27.0 - a * b / 3.0 + c
        delta = (q / 2.0) ** 2 + (p / 3.0) ** 3
        shift = -a / 3.0
        # one real root (delta > 0): Cardano without cancellation
        s = -q / 2.0
        u = np.cbrt(s + np.copysign(np.sqrt(np.where(delta > 0, delta, 0.0)), s))
        t_one = np.where(u != 0, u - p / (3.0 * u), 0.0)
        # three real roots (delta <= 0): trigonometric form
        m = 2.0 * np.sqrt(np.where(p < 0, -p / 3.0, 0.0))
        # cos(3 angle) = (3 q / (2 p)) sqrt(-3 / p) = 3 q / (p m)
        arg = np.where(m > 0, np.clip(3.0 * q / (p * m), -1.0, 1.0), 0.0)
        ang = np.arccos(arg) / 3.0
        t0 = m * np.cos(ang)
        t1 = m * np.cos(ang - 2.0 * np.pi / 3.0)
        t2 = m * np.cos(ang - 4.0 * np.pi / 3.0)
        one = delta > 0
        roots = [
            np.where(one, t_one, t0) + shift,
            np.where(one, np.nan, t1 + shift),
            np.where(one, np.nan, t2 + shift),
        ]
        polished = []
        for r in roots:
            for _ in range(2):
                f = ((r + a) * r + b) * r + c
                df = (3.0 * r + 2.0 * a) * r + b
                step = np.where(df != 0, f / df, 0.0)
                cand = r - step
                fc = ((cand + a) * cand + b) * cand + c
                r = np.where(np.abs(fc) <= np.abs(f), cand, r)
            polished.append(r)
    return polished[0], polished[1], polished[2]


def _smallest_positive_root_cubic(c0: Array, c1: Array, c2: Array, c3: Array) -> Array:
    """Smallest mu > 0 where c0 + c1 mu + c2 mu^2 + c3 mu^3 changes sign; inf if none.

    Solved for v = 1/mu: v^3 + (c1/c0) v^2 + (c2/c0) v + c3/c0 = 0 (monic because
    c0 = det W_n != 0 at every non-singular point); mu = 1 / (largest positive v).
    """
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        r = _real_cubic_roots(c1 / c0, c2 / c0, c3 / c0)
        v = np.zeros_like(c0)
        for x in r:
            v = np.where(x > v, x, v)  # NaN compares False
        return np.where(v > 0, 1.0 / v, np.inf)


def _friction_polynomials(
    g: SheetGeometry, sign_xi: Array, gext: Array
) -> tuple[tuple[Array, Array, Array, Array], list[tuple[Array, Array, Array]]]:
    """Coefficients of beta(mu) = det(W_n - mu W_t Xi) and alpha_i(mu) (Cramer numerators).

    Returns ``(beta0, beta1, beta2, beta3)`` and, per contact, ``(a0, a1, a2)``, each
    of the batch shape; c_n,i(mu) = alpha_i(mu) / beta(mu).
    """
    wn = _wn(g)
    wt = _wt(g)
    e: Vec3 = (-sign_xi * wt[0], -sign_xi * wt[1], -sign_xi * wt[2])
    nc = g.nx.shape[-1]

    def col(v: Vec3, i: int) -> Vec3:
        return (v[0][..., i], v[1][..., i], v[2][..., i])

    w = [col(wn, i) for i in range(nc)]
    ee = [col(e, i) for i in range(nc)]

    def det(c0: Vec3, c1: Vec3, c2: Vec3) -> Array:
        return _dot(c0, _cross(c1, c2))

    b0 = det(w[0], w[1], w[2])
    b1 = det(ee[0], w[1], w[2]) + det(w[0], ee[1], w[2]) + det(w[0], w[1], ee[2])
    b2 = det(w[0], ee[1], ee[2]) + det(ee[0], w[1], ee[2]) + det(ee[0], ee[1], w[2])
    b3 = det(ee[0], ee[1], ee[2])
    mg = (-gext[0], -gext[1], -gext[2])
    alphas = []
    for i in range(nc):
        j, k = (i + 1) % nc, (i + 2) % nc
        # det with column i replaced by -g: (-g) . (M_j x M_k)
        a0 = _dot(mg, _cross(w[j], w[k]))
        a1 = _dot(mg, _add(_cross(ee[j], w[k]), _cross(w[j], ee[k])))
        a2 = _dot(mg, _cross(ee[j], ee[k]))
        alphas.append((a0, a1, a2))
    return (b0, b1, b2, b3), alphas


# ----------------------------------------------------------------------------
# the full analysis
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class GraspAnalysis:
    """Everything dexplan knows at a batch of joint angles on one sheet.

    Shapes: batch ``(...)``; per contact ``(..., n_contacts)``; NaN where there is no
    pose on the sheet. Angles are radians except where the name says ``_deg``.

    Attributes
    ----------
    sheet : {"+", "-"}
    theta : (..., 2) joint angles (radians)
    mu : float
        Friction coefficient used for ``normal_forces``, ``tangential_forces`` and
        ``joint_torques`` (3S mode in the direction ``joint_velocity``).
    joint_velocity : (..., 2) unit joint-velocity direction used for xi and everything after.
    solvable : (...) bool
    label : (...) int8, 1-4 (see :data:`LABEL_NAMES`); from the frictionless forces.
    pose : (..., 3) x, y, phi
    det_wn : (...)
    contact_points : (..., n_contacts, 2)
    frictionless_normal_forces : (..., n_contacts)
    normal_forces, tangential_forces : (..., n_contacts) at ``mu``
    xi : (..., n_contacts) sliding velocities for the unit ``joint_velocity``
    mu_max : (...) inf where unbounded, 0 where a contact rolls
    velocity_margin_deg : (...)
    joint_torques : (..., n_joints) at ``mu``
    """

    sheet: str
    theta: Array
    mu: float
    joint_velocity: Array
    solvable: NDArray[np.bool_]
    label: NDArray[np.int8]
    pose: Array
    det_wn: Array
    contact_points: Array
    frictionless_normal_forces: Array
    normal_forces: Array
    tangential_forces: Array
    xi: Array
    mu_max: Array
    velocity_margin_deg: Array
    joint_torques: Array


def analyse_geometry(
    scene: Scene,
    g: SheetGeometry,
    *,
    mu: float,
    w: Array,
    tol: Tolerances,
) -> GraspAnalysis:
    gext = external_wrench(scene)
    dual = _dual_columns(g)
    with np.errstate(invalid="ignore", divide="ignore"):
        det = g.det_wn[..., None]
        cn0 = -_dot((gext[0], gext[1], gext[2]), dual) / det
    label = _labels(scene, g, cn0, tol)

    k_mat = _sliding_matrix(scene, g, dual)
    xi = (k_mat * w[..., None, :]).sum(-1)
    k_norm = np.sqrt((k_mat * k_mat).sum(-1))
    with np.errstate(invalid="ignore"):
        rolling = (np.abs(xi) <= tol.rolling * k_norm).any(-1)
        sign_xi = np.where(np.abs(xi) <= tol.rolling * k_norm, 0.0, np.sign(xi))
        ratio = np.where(k_norm > 0, np.abs(xi) / np.where(k_norm > 0, k_norm, 1.0), 0.0)
        margin = np.degrees(np.arcsin(np.clip(ratio, 0.0, 1.0))).min(-1)
    margin = np.where(rolling, 0.0, margin)

    (b0, b1, b2, b3), alphas = _friction_polynomials(g, sign_xi, gext)
    mm = _smallest_positive_root_cubic(b0, b1, b2, b3)
    for a0, a1, a2 in alphas:
        mm = np.minimum(mm, _smallest_positive_root_quadratic(a0, a1, a2))
    with np.errstate(invalid="ignore"):
        degenerate = (b0 == 0) | np.any(np.stack([a[0] for a in alphas], -1) == 0, axis=-1)
    mm = np.where(rolling | degenerate, 0.0, mm)
    mm = np.where(g.solvable, mm, np.nan)
    margin = np.where(g.solvable, margin, np.nan)

    if mu == 0.0:
        cn = cn0
    else:
        with np.errstate(invalid="ignore", divide="ignore"):
            beta = ((b3 * mu + b2) * mu + b1) * mu + b0
            cn = np.stack([((a2 * mu + a1) * mu + a0) / beta for a0, a1, a2 in alphas], -1)
    with np.errstate(invalid="ignore"):  # forces are inf exactly on a pole of beta(mu)
        ct = -mu * sign_xi * cn
        torques = _torques(scene, g, cn, ct)
    return GraspAnalysis(
        sheet=g.sheet,
        theta=g.theta,
        mu=mu,
        joint_velocity=np.broadcast_to(w, g.theta.shape),
        solvable=g.solvable,
        label=label,
        pose=g.pose,
        det_wn=g.det_wn,
        contact_points=g.contact_points,
        frictionless_normal_forces=cn0,
        normal_forces=cn,
        tangential_forces=ct,
        xi=xi,
        mu_max=mm,
        velocity_margin_deg=margin,
        joint_torques=torques,
    )


def _torques(scene: Scene, g: SheetGeometry, cn: Array, ct: Array) -> Array:
    """tau_j = sum over contacts i on finger j of (c_i - b_j) x f_i, plus the link weight."""
    gv = scene.gravity.vector
    # f = c_n n + c_t t with t = J n = (-ny, nx)
    fx = cn * g.nx - ct * g.ny
    fy = cn * g.ny + ct * g.nx
    cx = g.x[..., None] + g.rx
    cy = g.y[..., None] + g.ry
    cos_t, sin_t = np.cos(g.theta), np.sin(g.theta)
    out = []
    for j, f in enumerate(scene.fingers):
        # the joint holds its link's weight: -m l (u x g_vec)
        tau = -f.link_mass * f.link_center * (cos_t[..., j] * gv[1] - sin_t[..., j] * gv[0])
        for i in range(scene.n_contacts):
            if scene.contact_finger(i) == j:
                vx, vy = cx[..., i] - f.joint[0], cy[..., i] - f.joint[1]
                tau = tau + vx * fy[..., i] - vy * fx[..., i]
        out.append(tau)
    return np.stack(out, axis=-1)


def analyse(
    scene: Scene,
    theta: ArrayLike,
    *,
    sheet: str,
    mu: float = 0.0,
    joint_velocity: ArrayLike | None = None,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> GraspAnalysis:
    """Everything at joint angles ``theta`` (radians, shape (..., 2)) on one sheet.

    Parameters
    ----------
    scene : Scene
    theta : array_like, shape (..., 2)
    sheet : {"+", "-"}
    mu : float, default 0
        Friction coefficient for the forces and torques (3S mode).
    joint_velocity : array_like, shape (2,) or (..., 2), optional
        Direction of the joint velocity (default: the scene's nominal one). Only its
        direction matters; it fixes the sliding directions, hence Xi.
    tol : Tolerances

    Returns
    -------
    GraspAnalysis
    """
    t = as_joint_angles(theta, scene)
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
    return analyse_geometry(scene, g, mu=check_mu(mu), w=w, tol=tol)


# ----------------------------------------------------------------------------
# one-quantity conveniences
# ----------------------------------------------------------------------------


def normal_wrench_matrix(scene: Scene, theta: ArrayLike, *, sheet: str) -> Array:
    """W_n, shape (..., 3, n_contacts): column i = (n_i ; r_i x n_i)."""
    return sheet_geometry(scene, theta, sheet=sheet).normal_wrench_matrix


def tangential_wrench_matrix(scene: Scene, theta: ArrayLike, *, sheet: str) -> Array:
    """W_t, shape (..., 3, n_contacts): column i = (t_i ; r_i x t_i), t = J n."""
    return sheet_geometry(scene, theta, sheet=sheet).tangential_wrench_matrix


def frictionless_normal_forces(scene: Scene, theta: ArrayLike, *, sheet: str) -> Array:
    """c_n = -W_n^{-1} g_ext, shape (..., n_contacts)."""
    g = sheet_geometry(scene, theta, sheet=sheet)
    gext = external_wrench(scene)
    with np.errstate(invalid="ignore", divide="ignore"):
        return -_dot((gext[0], gext[1], gext[2]), _dual_columns(g)) / g.det_wn[..., None]


def grasp_labels(
    scene: Scene, theta: ArrayLike, *, sheet: str, tol: Tolerances = DEFAULT_TOLERANCES
) -> NDArray[np.int8]:
    """Labels 1-4 (infeasible, singular, unstable, valid), shape (...).

    Examples
    --------
    >>> import numpy as np
    >>> from dexplan.scene import default_scene
    >>> grasp_labels(default_scene(), np.radians([[105, 75], [60, 140]]), sheet="+").tolist()
    [4, 1]
    """
    g = sheet_geometry(scene, theta, sheet=sheet)
    gext = external_wrench(scene)
    with np.errstate(invalid="ignore", divide="ignore"):
        cn = -_dot((gext[0], gext[1], gext[2]), _dual_columns(g)) / g.det_wn[..., None]
    return _labels(scene, g, cn, tol)


def sliding_velocity_matrix(scene: Scene, theta: ArrayLike, *, sheet: str) -> Array:
    """K with xi = K theta_dot, shape (..., n_contacts, n_joints)."""
    g = sheet_geometry(scene, theta, sheet=sheet)
    with np.errstate(invalid="ignore", divide="ignore"):
        return _sliding_matrix(scene, g, _dual_columns(g))


def sliding_velocities(
    scene: Scene, theta: ArrayLike, *, sheet: str, joint_velocity: ArrayLike | None = None
) -> Array:
    """xi = K w for the unit joint-velocity direction w, shape (..., n_contacts)."""
    k_mat = sliding_velocity_matrix(scene, theta, sheet=sheet)
    w = unit_joint_velocity(scene, joint_velocity)
    return (k_mat * w[..., None, :]).sum(-1)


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
    mu: float = 0.0,
    joint_velocity: ArrayLike | None = None,
) -> ContactForces:
    """Normal and tangential contact forces at ``mu`` in the 3S mode of the direction."""
    r = analyse(scene, theta, sheet=sheet, mu=mu, joint_velocity=joint_velocity)
    return ContactForces(r.normal_forces, r.tangential_forces)


def joint_torques(
    scene: Scene,
    theta: ArrayLike,
    *,
    sheet: str,
    mu: float = 0.0,
    joint_velocity: ArrayLike | None = None,
) -> Array:
    """Quasi-static joint torques tau = J^T f + G(theta), shape (..., n_joints)."""
    return analyse(scene, theta, sheet=sheet, mu=mu, joint_velocity=joint_velocity).joint_torques
