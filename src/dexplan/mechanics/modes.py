"""Contact modes: which contacts slide (and which way), stick or separate, at a given
joint velocity and per-contact friction (docs/mechanics.md, contact modes).

A mode gives each contact one letter of :data:`LETTERS`:

``+`` slides along +t, ``-`` slides along -t, ``0`` sticks (or rolls), ``x`` separates.

Codes list the contacts in the scene's contact order ("-+-": contact 1 slides along -t,
contact 2 along +t, contact 3 along -t). A mode is *consistent* when an object twist and
contact forces exist such that

* every maintained contact (not ``x``) keeps touching: zero normal relative velocity,
  and pushes: c_n >= 0;
* a sticking contact has zero tangential relative velocity and |c_t| <= mu_i c_n;
* a sliding contact slides with its sign (strictly) and carries c_t = -mu_i sign c_n;
* a separating contact opens (strictly) and carries no force;
* the contact wrenches balance the external wrench g_ext.

Relative velocities are the object's minus the hand's at the contact point: the normal
one W_n,i . q_dot - J_n,i w (> 0 opens), the tangential one xi_i = W_t,i . q_dot - J_t,i w,
for the unit joint-velocity direction w. Rigid-body Coulomb friction can give several
consistent modes (ambiguous) or none (the grasp jams); both are reported, never resolved
silently.

Two implementations, tested against each other and against a brute-force LP in the tests:

* :func:`contact_modes` at one configuration: every one of the 4^k modes decided
  exactly, the twist and the forces, or their families with bounds (small LPs, scipy);
* :func:`mode_masks` on a batch: the same decision in closed form for the modes a
  generic configuration can have (k = 3), with the points where a degenerate case
  arises (a contact rolling exactly, parallel normals, a force system without a unique
  solution) marked for the per-point reference; :func:`mode_values` combines both.

Examples
--------
The worked example of docs/mechanics.md (default scene, (105, 75) deg, direction (1, 1)):

>>> import numpy as np
>>> from dexplan.model import default_scene
>>> scene, theta = default_scene(), np.radians([105.0, 75.0])
>>> [m.code for m in contact_modes(scene, theta, [1, 1], 0.3, sheet="+").modes]
['-+-']
>>> [m.code for m in contact_modes(scene, theta, [1, 1], 0.7, sheet="+").modes]
['0+x']
>>> contact_modes(scene, theta, [1, 1], 1.5, sheet="+").jam
True
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.errors import ConfigurationError
from dexplan.mechanics.friction import Friction, as_friction
from dexplan.mechanics.geometry import as_joint_angles, check_sheet
from dexplan.mechanics.pose import SheetGeometry, sheet_geometry
from dexplan.mechanics.sliding import hand_velocities, unit_joint_velocity
from dexplan.mechanics.statics import DET_TOL, ROLLING_TOL, external_wrench
from dexplan.model import Scene

__all__ = [
    "ABOVE_MU_MAX",
    "AMBIGUOUS",
    "FORCE_TOL",
    "JAM",
    "KINEMATIC_TOL",
    "LETTERS",
    "NO_POSE",
    "ContactMode",
    "ModeInputs",
    "ModeProblem",
    "ModeSet",
    "MuMaxCause",
    "consistent_codes",
    "contact_modes",
    "mode_code",
    "mode_codes",
    "mode_index",
    "mode_inputs",
    "mode_masks",
    "mode_problem",
    "mode_values",
    "mu_max_cause",
    "problem_of",
]

Array = NDArray[np.float64]

#: The letters of a mode, one per contact, and their digits 0-3 in a mode's index
#: (index = sum_i digit_i 4^i, contact 1 the lowest digit).
LETTERS: Final = "+-0x"
SLIDE_POS, SLIDE_NEG, STICK, SEPARATE = 0, 1, 2, 3

#: Mode-map values that are not a mode index.
JAM: Final = -1  # no consistent mode: the rigid grasp jams
AMBIGUOUS: Final = -2  # more than one consistent mode
NO_POSE: Final = -3  # no pose on this sheet (or W_n singular)

#: Forces are compared in units of the load |g_ext| (the moment row divided by the
#: scene's length scale): a force balance holds, and a normal force counts as >= 0, to
#: 1e-9 of the load - far below any physical force, far above the rounding (~1e-15) of
#: the 3 x 3 solves.
FORCE_TOL: Final = 1e-9
#: Relative velocities are compared in units of length_scale * (unit joint rate): a
#: strict inequality (a contact slides, or opens) must hold by more than 1e-12 of that,
#: the rounding level of the dot products that give them (as ROLLING_TOL for xi).
KINEMATIC_TOL: Final = 1e-12


def mode_code(index: int, n_contacts: int = 3) -> str:
    """The code ("-+-") of mode ``index``.

    >>> mode_code(0), mode_code(63), mode_code(2 + 0 * 4 + 3 * 16)
    ('+++', 'xxx', '0+x')
    """
    return "".join(LETTERS[(index >> (2 * i)) & 3] for i in range(n_contacts))


def mode_index(code: str) -> int:
    """The index of the mode ``code`` (inverse of :func:`mode_code`).

    >>> mode_index("0+x")
    50
    """
    bad = [ch for ch in code if ch not in LETTERS]
    if bad or not code:
        raise ConfigurationError(f"mode code must use the letters '{LETTERS}', got {code!r}")
    return sum(LETTERS.index(ch) << (2 * i) for i, ch in enumerate(code))


def mode_codes(n_contacts: int = 3) -> tuple[str, ...]:
    """Every mode's code, by index (4 ** n_contacts of them)."""
    return tuple(mode_code(i, n_contacts) for i in range(4**n_contacts))


# ----------------------------------------------------------------------------
# the data of a mode problem, in scale-free units


@dataclass(frozen=True)
class ModeProblem:
    """The wrench matrices, the hand's contact velocities and the load at a batch of
    configurations, scaled so that lengths are in units of the scene's ``length`` and
    forces in units of the ``load`` (the tolerances are then plain numbers).

    Attributes
    ----------
    wn, wt : ndarray (..., 3, k)
        W_n and W_t, moment rows divided by ``length``.
    bn, bt : ndarray (..., k)
        J_n w and J_t w: the hand's normal and tangential velocity at each contact for the
        unit joint velocity w, divided by ``length``.
    k_norm : ndarray (..., k)
        |K_i| (row norms of the sliding-velocity matrix, divided by ``length``).
    g : ndarray (3,)
        g_ext / ``load`` (moment / (``load`` * ``length``)).
    solvable : ndarray of bool (...)
        A pose exists on the sheet and W_n is not singular.
    length, load : float
    """

    wn: Array
    wt: Array
    bn: Array
    bt: Array
    k_norm: Array
    g: Array
    solvable: NDArray[np.bool_]
    length: float
    load: float

    @property
    def shape(self) -> tuple[int, ...]:
        """The batch shape."""
        return self.solvable.shape

    @property
    def n_contacts(self) -> int:
        """k."""
        return int(self.wn.shape[-1])


def _hand_jacobians(scene: Scene, g: SheetGeometry) -> tuple[Array, Array]:
    """J_n and J_t (..., k, n_joints): the hand's normal and tangential velocity at each
    contact point per unit joint rate (t = J n), dense (0 for joints that do not move a
    contact's link), from :func:`~dexplan.mechanics.sliding.hand_velocities`."""
    shape = (*g.det_wn.shape, scene.n_contacts, scene.n_joints)
    jn, jt = np.zeros(shape), np.zeros(shape)
    for i, per_joint in enumerate(hand_velocities(scene, g)):
        for j, jn_ij, jt_ij in per_joint:
            jn[..., i, j] = jn_ij
            jt[..., i, j] = jt_ij
    return jn, jt


@dataclass(frozen=True)
class ModeInputs:
    """What the mode tests need at a batch of configurations, before the joint velocity
    is applied: the scaled W_n, W_t (..., 3, k), the scaled hand Jacobians J_n, J_t
    (..., k, n_joints), the scaled load g (3,), which points are regular, and the scales.
    The compiled kernel (:mod:`dexplan.engine._mode_kernel`) takes exactly these."""

    wn: Array
    wt: Array
    jn: Array
    jt: Array
    g: Array
    solvable: NDArray[np.bool_]
    length: float
    load: float


def mode_inputs(scene: Scene, theta: ArrayLike, *, sheet: str) -> ModeInputs:
    """The :class:`ModeInputs` at joint angles ``theta`` (radians, (..., n_joints))."""
    s = check_sheet(sheet)
    th = as_joint_angles(theta, scene.n_joints)
    g = sheet_geometry(scene, th, sheet=s)
    length = scene.length_scale
    gext = external_wrench(scene)
    load = float(np.hypot(np.hypot(gext[0], gext[1]), gext[2] / length))
    if load == 0:
        raise ConfigurationError("contact modes need a load: the external wrench is zero")
    with np.errstate(invalid="ignore", divide="ignore"):
        wn = g.normal_wrench_matrix
        wt = g.tangential_wrench_matrix
        wn[..., 2, :] /= length
        wt[..., 2, :] /= length
        jn, jt = _hand_jacobians(scene, g)
        jn /= length
        jt /= length
        colnorm = np.sqrt((wn * wn).sum(-2)).prod(-1)
        det = (
            wn[..., 0, 0] * (wn[..., 1, 1] * wn[..., 2, 2] - wn[..., 2, 1] * wn[..., 1, 2])
            - wn[..., 0, 1] * (wn[..., 1, 0] * wn[..., 2, 2] - wn[..., 2, 0] * wn[..., 1, 2])
            + wn[..., 0, 2] * (wn[..., 1, 0] * wn[..., 2, 1] - wn[..., 2, 0] * wn[..., 1, 1])
        )
        regular = g.solvable & (np.abs(det) > DET_TOL * colnorm)
    gn = np.array([gext[0], gext[1], gext[2] / length]) / load
    return ModeInputs(wn, wt, jn, jt, gn, regular, length, load)


def mode_problem(
    scene: Scene, theta: ArrayLike, joint_velocity: ArrayLike | None = None, *, sheet: str
) -> ModeProblem:
    """The :class:`ModeProblem` at joint angles ``theta`` (radians, (..., n_joints)) for the
    joint-velocity direction ``joint_velocity`` (default: the scene's nominal one)."""
    w = unit_joint_velocity(scene, joint_velocity)
    return problem_of(mode_inputs(scene, theta, sheet=sheet), w)


def problem_of(mi: ModeInputs, w: Array) -> ModeProblem:
    """The :class:`ModeProblem` of ``mi`` for the unit joint velocity ``w``."""
    with np.errstate(invalid="ignore", divide="ignore"):
        wn, wt = mi.wn, mi.wt
        bn = (mi.jn * w[..., None, :]).sum(-1)
        bt = (mi.jt * w[..., None, :]).sum(-1)
        # K = W_t^T W_n^{-T} J_n - J_t, for |K_i| (the rolling test of docs/mechanics.md)
        wn_inv_t = np.linalg.inv(np.where(mi.solvable[..., None, None], wn, np.eye(3)))
        wn_inv_t = np.swapaxes(wn_inv_t, -1, -2)
        k_mat = np.swapaxes(wt, -1, -2) @ wn_inv_t @ mi.jn - mi.jt
        k_norm = np.sqrt((k_mat * k_mat).sum(-1))
    return ModeProblem(wn, wt, bn, bt, k_norm, mi.g, mi.solvable, mi.length, mi.load)


# ----------------------------------------------------------------------------
# one configuration: every mode decided exactly (the reference)


@dataclass(frozen=True)
class ContactMode:
    """One consistent contact mode at one configuration.

    Attributes
    ----------
    code : str
        One letter per contact (:data:`LETTERS`), in the scene's contact order.
    determinate : bool
        The twist and the forces are unique.
    twist : ndarray (3,)
        An object twist (x_dot, y_dot, phi_dot) per unit joint rate (lengths in scene
        units per radian) of the mode; the unique one when ``twist_family`` is empty.
    twist_family : ndarray (d, 3)
        Directions along which the twist may move (d = 0: unique). Every twist
        ``twist + z @ twist_family`` that keeps the mode's strict inequalities is one.
    normal_forces, tangential_forces : ndarray (k,) or None
        The contact forces (N) when they are unique, else None.
    normal_force_bounds, tangential_force_bounds : ndarray (k, 2)
        The smallest and largest value of each force over the mode's force family
        (equal when unique; 0 at a separating contact).
    """

    code: str
    determinate: bool
    twist: Array
    twist_family: Array
    normal_forces: Array | None
    tangential_forces: Array | None
    normal_force_bounds: Array
    tangential_force_bounds: Array

    @property
    def index(self) -> int:
        """The mode's index (:func:`mode_index`)."""
        return mode_index(self.code)


@dataclass(frozen=True)
class ModeSet:
    """Every consistent mode at one configuration (empty: the grasp jams)."""

    modes: tuple[ContactMode, ...]
    solvable: bool

    @property
    def codes(self) -> tuple[str, ...]:
        """The consistent modes' codes, in index order."""
        return tuple(m.code for m in self.modes)

    @property
    def jam(self) -> bool:
        """A pose exists and no mode is consistent."""
        return self.solvable and not self.modes

    @property
    def ambiguous(self) -> bool:
        """More than one consistent mode."""
        return len(self.modes) > 1

    @property
    def mask(self) -> int:
        """The consistent modes as bits of an integer (bit ``index`` set)."""
        return sum(1 << m.index for m in self.modes)


def _nullspace(a: Array, tol: float = 1e-10) -> tuple[Array, int]:
    """(orthonormal basis of the null space of ``a`` as rows, rank)."""
    if a.shape[0] == 0:
        return np.eye(a.shape[1]), 0
    _, sv, vt = np.linalg.svd(a)
    rank = int((sv > tol * max(sv[0], 1.0)).sum())
    return vt[rank:], rank


def _linprog(
    c: Array,
    a_ub: Array | None,
    b_ub: Array | None,
    a_eq: Array | None,
    b_eq: Array | None,
    bounds: Sequence[tuple[float | None, float | None]],
) -> Array | None:
    from scipy.optimize import linprog

    res = linprog(
        c,
        A_ub=a_ub,
        b_ub=b_ub,
        A_eq=a_eq,
        b_eq=b_eq,
        bounds=bounds,
        method="highs",
        options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10},
    )
    if res.status == 3:  # unbounded: only asked of objectives on a feasible set
        return np.full(len(c), np.nan)
    return res.x if res.status == 0 else None


def _twist_of(
    p: ModeProblem, idx: tuple[int, ...], digits: tuple[int, ...]
) -> tuple[Array, Array] | None:
    """A twist of the mode (scaled units) and its family directions, or None."""
    wn = p.wn[idx]
    wt = p.wt[idx]
    bn = p.bn[idx]
    bt = p.bt[idx]
    rows, rhs, strict_a, strict_c = [], [], [], []
    for i, d in enumerate(digits):
        if d == SEPARATE:
            strict_a.append(wn[:, i])
            strict_c.append(bn[i])
            continue
        rows.append(wn[:, i])
        rhs.append(bn[i])
        if d == STICK:
            rows.append(wt[:, i])
            rhs.append(bt[i])
        else:
            s = 1.0 if d == SLIDE_POS else -1.0
            strict_a.append(s * wt[:, i])
            strict_c.append(s * bt[i])
    a = np.array(rows).reshape(-1, 3)
    b = np.array(rhs)
    if a.shape[0]:
        q0, *_ = np.linalg.lstsq(a, b, rcond=None)
        if np.abs(a @ q0 - b).max() > KINEMATIC_TOL * max(1.0, float(np.abs(b).max())):
            return None  # the equalities contradict each other
    else:
        q0 = np.zeros(3)
    null, _ = _nullspace(a)
    if not strict_a:
        return q0, null
    sa = np.array(strict_a)
    sc = np.array(strict_c)
    margin0 = sa @ q0 - sc
    if null.shape[0] == 0:
        return (q0, null) if margin0.min() > KINEMATIC_TOL else None
    # maximise t with sa (q0 + N^T z) - sc >= t, t <= 1
    an = sa @ null.T
    nz = null.shape[0]
    c = np.zeros(nz + 1)
    c[-1] = -1.0
    a_ub = np.hstack([-an, np.ones((an.shape[0], 1))])
    x = _linprog(c, a_ub, margin0, None, None, [(None, None)] * nz + [(None, 1.0)])
    if x is None or x[-1] <= KINEMATIC_TOL:
        return None
    return q0 + null.T @ x[:-1], null


def _forces_of(
    p: ModeProblem, idx: tuple[int, ...], digits: tuple[int, ...], mu: Array
) -> tuple[Array | None, Array | None, Array, Array] | None:
    """Forces of the mode (scaled units): unique (cn, ct) or None, and their bounds; None
    if no admissible forces balance the load."""
    wn = p.wn[idx]
    wt = p.wt[idx]
    k = len(digits)
    # unknowns: c_n,i for maintained contacts, then c_t,i for sticking ones
    kept = [i for i, d in enumerate(digits) if d != SEPARATE]
    stick = [i for i, d in enumerate(digits) if d == STICK]
    if not kept:
        return None  # no force against a non-zero load
    cols = []
    for i in kept:
        d = digits[i]
        if d == STICK:
            cols.append(wn[:, i])
        else:
            s = 1.0 if d == SLIDE_POS else -1.0
            cols.append(wn[:, i] - mu[i] * s * wt[:, i])
    cols += [wt[:, i] for i in stick]
    e = np.array(cols).T  # (3, u)
    u = e.shape[1]
    nk = len(kept)
    a_ub, b_ub = [], []
    for j, i in enumerate(stick):  # |c_t| <= mu c_n
        row = np.zeros(u)
        row[nk + j], row[kept.index(i)] = 1.0, -mu[i]
        a_ub.append(row.copy())
        row[nk + j] = -1.0
        a_ub.append(row)
        b_ub += [FORCE_TOL, FORCE_TOL]
    bounds: list[tuple[float | None, float | None]] = [(-FORCE_TOL, None)] * nk
    bounds += [(None, None)] * len(stick)
    aub = np.array(a_ub) if a_ub else None
    bub = np.array(b_ub) if b_ub else None
    x = _linprog(np.zeros(u), aub, bub, e, -p.g, bounds)
    if x is None:
        return None

    def expand(v: Array) -> tuple[Array, Array]:
        cn, ct = np.zeros(k), np.zeros(k)
        for j, i in enumerate(kept):
            cn[i] = v[j]
            d = digits[i]
            if d in (SLIDE_POS, SLIDE_NEG):
                ct[i] = -mu[i] * (1.0 if d == SLIDE_POS else -1.0) * v[j]
        for j, i in enumerate(stick):
            ct[i] = v[nk + j]
        return cn, ct

    null, _ = _nullspace(e)
    if null.shape[0] == 0:
        cn, ct = expand(np.linalg.lstsq(e, -p.g, rcond=None)[0])
        return cn, ct, np.stack([cn, cn], -1), np.stack([ct, ct], -1)
    # a family: the range of each unknown by two LPs (infinite where unbounded)
    rng = np.zeros((u, 2))
    for j in range(u):
        for side, sign in enumerate((1.0, -1.0)):
            c = np.zeros(u)
            c[j] = sign
            xj = _linprog(c, aub, bub, e, -p.g, bounds)
            rng[j, side] = -sign * np.inf if xj is None or np.isnan(xj[j]) else xj[j]
    cn_b = np.zeros((k, 2))
    ct_b = np.zeros((k, 2))
    for j, i in enumerate(kept):
        cn_b[i] = rng[j]
        d = digits[i]
        if d in (SLIDE_POS, SLIDE_NEG):
            with np.errstate(invalid="ignore"):
                ct_b[i] = np.sort(-mu[i] * (1.0 if d == SLIDE_POS else -1.0) * rng[j])
            # 0 * inf (mu_i = 0 on an unbounded c_n) is 0; infinities stay infinite
            ct_b[i] = np.nan_to_num(ct_b[i], nan=0.0, posinf=np.inf, neginf=-np.inf)
    for j, i in enumerate(stick):
        ct_b[i] = rng[nk + j]
    return None, None, cn_b, ct_b


def _check_point_theta(scene: Scene, theta: ArrayLike) -> Array:
    th = np.asarray(theta, dtype=np.float64)
    if th.shape != (scene.n_joints,):
        raise ConfigurationError(
            f"theta must be one configuration of {scene.n_joints} joint angles, got shape "
            f"{th.shape}"
        )
    return th


def contact_modes(
    scene: Scene,
    theta: ArrayLike,
    joint_velocity: ArrayLike | None = None,
    mu: float | ArrayLike | Friction = 0.0,
    *,
    sheet: str = "+",
) -> ModeSet:
    """Every consistent contact mode at one configuration.

    Parameters
    ----------
    scene : Scene
    theta : array_like (n_joints,)
        Joint angles in radians.
    joint_velocity : array_like (n_joints,), optional
        The joint-velocity direction (default: the scene's nominal one); only its
        direction matters.
    mu : float or array_like (k,) or Friction
        Friction coefficient of every contact, or one per contact (scene order).
    sheet : {"+", "-"}

    Returns
    -------
    ModeSet
        The consistent modes in index order, each with its twist and forces (or their
        families); empty (``jam``) when the rigid grasp cannot move at all.
    """
    th = _check_point_theta(scene, theta)
    friction = as_friction(mu, scene.n_contacts)
    p = mode_problem(scene, th, joint_velocity, sheet=sheet)
    if not bool(p.solvable):
        return ModeSet((), False)
    return ModeSet(tuple(_modes_at(p, (), friction.coefficients)), True)


def _modes_at(
    p: ModeProblem, idx: tuple[int, ...], mu: Array, candidates: range | list[int] | None = None
) -> list[ContactMode]:
    k = p.n_contacts
    out = []
    scale = np.array([p.length, p.length, 1.0])
    for index in range(4**k) if candidates is None else candidates:
        digits = tuple((index >> (2 * i)) & 3 for i in range(k))
        tw = _twist_of(p, idx, digits)
        if tw is None:
            continue
        f = _forces_of(p, idx, digits, mu)
        if f is None:
            continue
        q, null = tw
        cn, ct, cnb, ctb = f
        out.append(
            ContactMode(
                code=mode_code(index, k),
                determinate=null.shape[0] == 0 and cn is not None,
                twist=q * scale,
                twist_family=null * scale,
                normal_forces=None if cn is None else cn * p.load,
                tangential_forces=None if ct is None else ct * p.load,
                normal_force_bounds=cnb * p.load,
                tangential_force_bounds=ctb * p.load,
            )
        )
    return out


# ----------------------------------------------------------------------------
# batches: closed forms for the generic cases


def _cross(a: Array, b: Array) -> Array:
    return np.cross(a, b, axis=-1)


def _dot(a: Array, b: Array) -> Array:
    return (a * b).sum(-1)


def mode_masks(p: ModeProblem, mu: ArrayLike) -> tuple[NDArray[np.uint64], NDArray[np.bool_]]:
    """The consistent modes at every point of ``p`` as bit masks, in closed form (k = 3).

    ``mu`` is (..., 3): one friction vector, or a batch that broadcasts against the
    points (many friction vectors at one configuration: the mu-space).

    Returns
    -------
    masks : ndarray of uint64 (...)
        Bit ``index`` set where mode ``index`` is consistent (0 where no pose).
    needs_reference : ndarray of bool (...)
        Points where a degenerate case arose (a contact rolls exactly, two normals are
        parallel, a force system has no unique solution while it might balance): their
        masks are incomplete; :func:`mode_values` decides them with the reference.
    """
    if p.n_contacts != 3:
        raise ConfigurationError(f"mode_masks needs 3 contacts, got {p.n_contacts}")
    mu_arr = np.asarray(mu, dtype=np.float64)
    if mu_arr.ndim == 0 or mu_arr.shape[-1] != 3:
        raise ConfigurationError(f"mu must have shape (..., 3), got shape {mu_arr.shape}")
    shape = np.broadcast_shapes(p.shape, mu_arr.shape[:-1])
    m = [np.broadcast_to(mu_arr[..., i], shape) for i in range(3)]
    ok = np.broadcast_to(p.solvable, shape)
    # (..., k, 3): row i = column i of W_n, W_t
    wn = np.broadcast_to(np.swapaxes(np.nan_to_num(p.wn), -1, -2), (*shape, 3, 3))
    wt = np.broadcast_to(np.swapaxes(np.nan_to_num(p.wt), -1, -2), (*shape, 3, 3))
    bn = np.broadcast_to(np.nan_to_num(p.bn), (*shape, 3))
    bt = np.broadcast_to(np.nan_to_num(p.bt), (*shape, 3))
    k_norm = np.broadcast_to(p.k_norm, (*shape, 3))
    g = p.g
    masks = np.zeros(shape, dtype=np.uint64)
    flag = np.zeros(shape, dtype=bool)
    ktol, ftol = KINEMATIC_TOL, FORCE_TOL
    gnorm = float(np.sqrt(g @ g))

    def add(mode: int, where: NDArray[np.bool_]) -> None:
        masks[where & ok] |= np.uint64(1 << mode)

    def solve3(c0: Array, c1: Array, c2: Array) -> tuple[Array, NDArray[np.bool_]]:
        """x with x0 c0 + x1 c1 + x2 c2 = -g (Cramer), and whether the system is regular."""
        det = _dot(c0, _cross(c1, c2))
        norm = np.sqrt(_dot(c0, c0) * _dot(c1, c1) * _dot(c2, c2))
        regular = np.abs(det) > DET_TOL * norm
        safe = np.where(regular, det, 1.0)
        mg = -g
        x = np.stack(
            [
                _dot(mg, _cross(c1, c2)) / safe,
                _dot(c0, _cross(mg, c2)) / safe,
                _dot(c0, _cross(c1, mg)) / safe,
            ],
            -1,
        )
        return x, regular

    def in_span2(c0: Array, c1: Array) -> NDArray[np.bool_]:
        """-g may lie in the plane of c0, c1 (then the point needs the reference)."""
        n = _cross(c0, c1)
        nn = np.sqrt(_dot(n, n))
        return np.abs(n @ g) <= ftol * np.maximum(nn, 1e-300) * gnorm

    # --- all three maintained: the twist is unique, q = W_n^{-T} b_n; xi = W_t^T q - b_t
    d0 = _cross(wn[..., 1, :], wn[..., 2, :])
    d1 = _cross(wn[..., 2, :], wn[..., 0, :])
    d2 = _cross(wn[..., 0, :], wn[..., 1, :])
    det = _dot(wn[..., 0, :], d0)
    safe = np.where(ok, det, 1.0)
    q = (bn[..., 0, None] * d0 + bn[..., 1, None] * d1 + bn[..., 2, None] * d2) / safe[..., None]
    xi = (wt * q[..., None, :]).sum(-1) - bt
    rolls = np.abs(xi) <= ROLLING_TOL * k_norm
    flag |= ok & rolls.any(-1)  # a sticking contact with all maintained: the reference
    sgn = np.where(xi > 0, 1.0, -1.0)
    cols = [wn[..., i, :] - (m[i] * sgn[..., i])[..., None] * wt[..., i, :] for i in range(3)]
    cn, regular = solve3(*cols)
    good = regular & (cn >= -ftol).all(-1) & ~rolls.any(-1)
    digit = np.where(sgn > 0, SLIDE_POS, SLIDE_NEG)
    index = digit[..., 0] + 4 * digit[..., 1] + 16 * digit[..., 2]
    for mode in range(8):  # the 8 all-sliding sign patterns
        dd = [(mode >> i) & 1 for i in range(3)]
        idx = dd[0] + 4 * dd[1] + 16 * dd[2]
        add(idx, good & (index == idx))

    # --- one contact separates (k), two maintained (i, j): a one-parameter twist family
    for k in range(3):
        i, j = (k + 1) % 3, (k + 2) % 3
        a, b = wn[..., i, :], wn[..., j, :]
        u = _cross(a, b)
        uu = _dot(u, u)
        para = uu <= (DET_TOL**2) * _dot(a, a) * _dot(b, b)
        flag |= ok & para
        uu_s = np.where(para, 1.0, uu)
        qp = (bn[..., i, None] * _cross(b, u) + bn[..., j, None] * _cross(u, a)) / uu_s[..., None]
        uh = u / np.sqrt(uu_s)[..., None]
        # linear functions c0 + c1 z along q = qp + z uh
        sep0 = _dot(wn[..., k, :], qp) - bn[..., k]
        sep1 = _dot(wn[..., k, :], uh)
        xi0 = {c: _dot(wt[..., c, :], qp) - bt[..., c] for c in (i, j)}
        xi1 = {c: _dot(wt[..., c, :], uh) for c in (i, j)}
        for di, dj in itertools.product((SLIDE_POS, SLIDE_NEG, STICK), repeat=2):
            digits = {i: di, j: dj, k: SEPARATE}
            idx = digits[0] + 4 * digits[1] + 16 * digits[2]
            sticking = [c for c in (i, j) if digits[c] == STICK]
            sliding = [c for c in (i, j) if digits[c] != STICK]
            # forces first: they rule out most modes everywhere
            if not sticking:
                si = 1.0 if di == SLIDE_POS else -1.0
                sj = 1.0 if dj == SLIDE_POS else -1.0
                c_i = wn[..., i, :] - (m[i] * si)[..., None] * wt[..., i, :]
                c_j = wn[..., j, :] - (m[j] * sj)[..., None] * wt[..., j, :]
                flag |= (
                    ok
                    & ~para
                    & in_span2(c_i, c_j)
                    & _kin_free(sep0, sep1, xi0, xi1, digits, sliding)
                )
                continue
            if len(sticking) == 2:
                # two sticking contacts fix z twice: consistent only by coincidence
                zi = -xi0[i] / np.where(np.abs(xi1[i]) > 0, xi1[i], 1.0)
                resid = np.abs(xi0[j] + xi1[j] * zi)
                flag |= ok & ~para & (resid <= ktol * (1.0 + np.abs(xi0[j])))
                continue
            s_c = sticking[0]
            o = sliding[0]
            tiny = np.abs(xi1[s_c]) <= ktol
            flag |= ok & ~para & tiny
            z = -xi0[s_c] / np.where(tiny, 1.0, xi1[s_c])
            so = 1.0 if digits[o] == SLIDE_POS else -1.0
            kin = (sep0 + sep1 * z > ktol) & (so * (xi0[o] + xi1[o] * z) > ktol) & ~tiny & ~para
            # forces: unknowns c_n,s, c_t,s, c_n,o
            c_o = wn[..., o, :] - (m[o] * so)[..., None] * wt[..., o, :]
            x, reg = solve3(wn[..., s_c, :], wt[..., s_c, :], c_o)
            flag |= ok & kin & ~reg
            fok = (
                reg
                & (x[..., 0] >= -ftol)
                & (x[..., 2] >= -ftol)
                & (np.abs(x[..., 1]) <= m[s_c] * x[..., 0] + ftol)
            )
            add(idx, kin & fok)

    # --- one or no maintained contact: the forces span at most a plane
    for i in range(3):
        others = [c for c in range(3) if c != i]
        sep_idx = sum(SEPARATE << (2 * c) for c in others)
        # sticking: c_n n + c_t t spans the plane of W_n,i and W_t,i
        flag |= ok & in_span2(wn[..., i, :], wt[..., i, :])
        _ = sep_idx  # sliding (one column) lies in that plane too: covered by the flag
    return masks, flag


def _kin_free(
    sep0: Array,
    sep1: Array,
    xi0: dict[int, Array],
    xi1: dict[int, Array],
    digits: dict[int, int],
    sliding: list[int],
) -> NDArray[np.bool_]:
    """Some z satisfies the strict inequalities (separation, sliding signs) on the line."""
    lo = np.full(sep0.shape, -np.inf)
    hi = np.full(sep0.shape, np.inf)
    feasible = np.ones(sep0.shape, dtype=bool)
    terms = [(sep0, sep1)] + [
        (
            (1.0 if digits[c] == SLIDE_POS else -1.0) * xi0[c],
            (1.0 if digits[c] == SLIDE_POS else -1.0) * xi1[c],
        )
        for c in sliding
    ]
    for c0, c1 in terms:  # c0 + c1 z > 0
        pos = c1 > KINEMATIC_TOL
        neg = c1 < -KINEMATIC_TOL
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = -c0 / np.where(pos | neg, c1, 1.0)
        lo = np.where(pos, np.maximum(lo, bound), lo)
        hi = np.where(neg, np.minimum(hi, bound), hi)
        feasible &= pos | neg | (c0 > KINEMATIC_TOL)
    return feasible & (hi > lo)


def mode_values(
    scene: Scene,
    theta: ArrayLike,
    joint_velocity: ArrayLike | None = None,
    mu: float | ArrayLike | Friction = 0.0,
    *,
    sheet: str,
) -> tuple[NDArray[np.int16], NDArray[np.uint64]]:
    """The mode map at a batch of joint angles (radians, (..., n_joints)).

    Returns
    -------
    mode : ndarray of int16 (...)
        The index of the one consistent mode (:func:`mode_code` gives its code), or
        :data:`JAM`, :data:`AMBIGUOUS` or :data:`NO_POSE`.
    mask : ndarray of uint64 (...)
        Every consistent mode as bit ``index``.

    Examples
    --------
    >>> import numpy as np
    >>> from dexplan.model import default_scene
    >>> mode, mask = mode_values(default_scene(), np.radians([[105.0, 75.0]]), [1, 1], 0.7,
    ...                          sheet="+")
    >>> mode_code(int(mode[0])), bin(int(mask[0])).count("1")
    ('0+x', 1)
    """
    friction = as_friction(mu, scene.n_contacts)
    p = mode_problem(scene, theta, joint_velocity, sheet=sheet)
    masks, flag = mode_masks(p, friction.coefficients)
    masks = masks.copy()
    for pos in zip(*np.nonzero(flag), strict=True):
        found = _modes_at(p, tuple(int(x) for x in pos), friction.coefficients)
        masks[pos] = np.uint64(sum(1 << mm.index for mm in found))
    return _values_of(masks, p.solvable), masks


def _values_of(masks: NDArray[np.uint64], solvable: NDArray[np.bool_]) -> NDArray[np.int16]:
    """Mode index where exactly one bit is set; JAM, AMBIGUOUS, NO_POSE otherwise."""
    m = masks.astype(np.uint64)
    single = (m != 0) & ((m & (m - np.uint64(1))) == 0)
    with np.errstate(divide="ignore"):
        index = np.where(single, np.log2(np.where(single, m, 1).astype(np.float64)), 0)
    out = np.where(single, np.rint(index), np.where(m == 0, JAM, AMBIGUOUS)).astype(np.int16)
    return np.where(solvable, out, NO_POSE).astype(np.int16)


# ----------------------------------------------------------------------------
# what happens at mu_max

#: "Just above mu_max": the friction scale mu_max * (1 + ABOVE_MU_MAX), far enough above
#: the bound that rounding cannot put it below (mu_max is exact to ~1e-14 relative),
#: close enough that no other breakpoint of the mode set lies in between at any point
#: of the example scenes (their breakpoints are at least 1e-4 relative apart).
ABOVE_MU_MAX: Final = 1e-6


@dataclass(frozen=True)
class MuMaxCause:
    """Why the all-sliding mode ends at mu_max, and what follows it.

    Attributes
    ----------
    mu_max : float
        The bound (the friction scale along the friction ratio; inf if unbounded).
    cause : str or None
        "separation" (a normal force reaches zero: ``contact`` lets go), "jam" (a pole:
        the forces pass through infinity and no rigid mode follows), "pole" (a pole after
        which some mode is consistent), "rolling" (a contact rolls: mu_max = 0), or None
        (unbounded, or no pose).
    contact : int or None
        The contact (0-based) that separates or rolls.
    modes_above : tuple of str
        The consistent modes just above mu_max (:data:`ABOVE_MU_MAX`); () for a jam.
    """

    mu_max: float
    cause: str | None
    contact: int | None
    modes_above: tuple[str, ...]


def mu_max_cause(
    scene: Scene,
    theta: ArrayLike,
    joint_velocity: ArrayLike | None = None,
    mu: float | ArrayLike | Friction = 0.0,
    *,
    sheet: str = "+",
) -> MuMaxCause:
    """Why mu_max ends the all-sliding mode at one configuration (for the ratio of ``mu``).

    Examples
    --------
    >>> import numpy as np
    >>> from dexplan.model import default_scene
    >>> c = mu_max_cause(default_scene(), np.radians([105.0, 75.0]), [1, 1], sheet="+")
    >>> round(c.mu_max, 6), c.cause, c.contact, c.modes_above
    (0.494774, 'separation', 2, ('0+x',))
    """
    from dexplan.mechanics.analysis import analyse_geometry
    from dexplan.mechanics.friction import (
        friction_polynomials,
        smallest_positive_root_cubic,
        smallest_positive_root_quadratic,
    )
    from dexplan.mechanics.statics import DEFAULT_TOLERANCES

    th = _check_point_theta(scene, theta)
    friction = as_friction(mu, scene.n_contacts)
    w = unit_joint_velocity(scene, joint_velocity)
    g = sheet_geometry(scene, th, sheet=check_sheet(sheet))
    r = analyse_geometry(scene, g, friction=friction, w=w, tol=DEFAULT_TOLERANCES)
    mm = float(r.mu_max)
    if not bool(r.solvable) or np.isnan(mm):
        return MuMaxCause(float("nan"), None, None, ())
    xi = np.asarray(r.xi)
    if mm == 0.0:
        # a contact rolls (or a frictionless force is exactly 0): the modes just above are
        # those of a friction a hair above 0 along the ratio
        from dexplan.mechanics.sliding import sliding_velocity_matrix

        k_norm = np.sqrt((sliding_velocity_matrix(scene, th, sheet=sheet) ** 2).sum(-1))
        rolls = np.abs(xi) <= DEFAULT_TOLERANCES.rolling * k_norm
        above0 = consistent_codes(scene, th, w, friction.ratio * ABOVE_MU_MAX, sheet=sheet)
        if rolls.any():
            return MuMaxCause(0.0, "rolling", int(np.argmax(rolls)), above0)
        return MuMaxCause(
            0.0, "separation", int(np.argmin(np.abs(r.frictionless_normal_forces))), above0
        )
    if np.isinf(mm):
        return MuMaxCause(mm, None, None, ())
    sign_xi = np.sign(xi)
    with np.errstate(all="ignore"):
        poly = friction_polynomials(g, sign_xi, external_wrench(scene), friction.ratio)
        b0, b1, b2, b3 = (float(c) for c in poly.beta)
        pole = float(smallest_positive_root_cubic(*(np.array(c) for c in (b0, b1, b2, b3))))
        a0, a1, a2 = poly.alpha
        zeros = [
            float(smallest_positive_root_quadratic(a0[i], a1[i], a2[i]))
            for i in range(scene.n_contacts)
        ]
    above = consistent_codes(
        scene, th, w, friction.ratio * (mm * (1.0 + ABOVE_MU_MAX)), sheet=sheet
    )
    first = int(np.argmin(zeros))
    if zeros[first] <= pole:
        return MuMaxCause(mm, "separation", first, above)
    return MuMaxCause(mm, "jam" if not above else "pole", None, above)


def consistent_codes(
    scene: Scene,
    theta: ArrayLike,
    joint_velocity: ArrayLike | None = None,
    mu: float | ArrayLike | Friction = 0.0,
    *,
    sheet: str = "+",
) -> tuple[str, ...]:
    """The codes of the consistent modes at one configuration, in index order: the same
    set as :func:`contact_modes` without the twists and forces (closed forms, the
    reference only at a degenerate point), so much faster.

    >>> import numpy as np
    >>> from dexplan.model import default_scene
    >>> consistent_codes(default_scene(), np.radians([105.0, 75.0]), [1, 1], 0.3)
    ('-+-',)
    """
    th = _check_point_theta(scene, theta)
    _, mask = mode_values(scene, th[None, :], joint_velocity, mu, sheet=sheet)
    m = int(mask[0])
    return tuple(mode_code(i, scene.n_contacts) for i in range(4**scene.n_contacts) if m >> i & 1)
