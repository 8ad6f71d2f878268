"""Compiled kernels (numba) of :class:`dexplan.engine.compiled.CompiledEngine`.

:func:`map_chunk` computes, in one pass over a chunk of grid points, per point and per
sheet, exactly what the NumPy reference (:func:`dexplan.mechanics.analyse`) computes -
the same formulas evaluated in the same order, the same named tolerances, the same NaN /
inf rules - without the NumPy path's ~150 temporary arrays. The other kernels evaluate
arbitrary points by the same per-point stages (inlined into every kernel, so the
arithmetic is the same): :func:`points_chunk` (every field of the analysis, each point
with its own joint-velocity direction), :func:`labels_chunk` (the labels only) and
:func:`directions_chunk` (the values of many directions at each point, one evaluation
per sign pattern of the sliding velocities).

Results agree with the reference to rounding, mostly bit for bit: NumPy's SIMD acos,
atan2, asin, cbrt and power round differently from the C library's (by an ulp), and the
cubic's (p/3)^3 is a product here. ``tests/test_kernel.py`` compares the two field by
field.

The scene enters as a :class:`PackedScene` of small arrays with named columns (the
``C_*``, ``J_*`` and ``P_*`` constants below), so any contact order, finger order and
count, palm orientation, contact sides, friction ratio, gravity direction or external
wrench is handled by the same compiled functions; the three contacts of the closed-form
pose are fixed (:data:`N_CONTACTS`). The kernels are compiled lazily on first use and
cached on disk (``cache=True``); they release the GIL (``nogil=True``), so the engine's
thread pool runs chunks on every core.

Importing this module imports numba (if installed); nothing in ``import dexplan`` does.

Examples
--------
>>> from dexplan.mechanics import DEFAULT_TOLERANCES, as_friction
>>> from dexplan.model import default_scene
>>> scene = default_scene()
>>> packed = pack_scene(scene, friction=as_friction(0.0, 3), tol=DEFAULT_TOLERANCES)
>>> packed.contact_joint.tolist()  # vertex 1 on finger1, vertex 5 on the palm, vertex 3 on finger2
[0, -1, 1]
>>> packed.params[[P_GEXT_X, P_GEXT_Y, P_GEXT_M]].tolist()  # the object's weight
[0.0, -9.81, 0.0]
"""

from __future__ import annotations

import contextlib
import importlib
import math
from typing import Any, Final, NamedTuple

import numpy as np
from numpy.typing import NDArray

from dexplan.mechanics import (
    PARALLEL_TOL,
    QUANTITIES,
    Friction,
    Tolerances,
    contact_offsets,
    external_wrench,
)
from dexplan.model import PALM, Scene

__all__ = [
    "FIELDS",
    "N_CONTACTS",
    "PackedScene",
    "directions_chunk",
    "labels_chunk",
    "map_chunk",
    "pack_scene",
    "points_chunk",
]

#: Output arrays of :func:`map_chunk` and :func:`points_chunk`, in argument order: the
#: analysis quantities. Each has a leading sheet axis (index 0 is sheet "+", 1 is sheet
#: "-"; of length 1 in points_chunk) and then the flat point index.
FIELDS = tuple(q.name for q in QUANTITIES)

#: The closed-form pose takes exactly three contacts.
N_CONTACTS = 3

# --- the packed scene: named columns -------------------------------------------------
# PackedScene.contact, one row per contact:
C_DIR_X, C_DIR_Y = 0, 1  # link direction u (the palm's; fingers turn with their joint)
C_BASE_X, C_BASE_Y = 2, 3  # link base p
C_SIDE = 4  # side sign (+1 left, -1 right)
C_LENGTH = 5  # link length L
C_OFFSET_X, C_OFFSET_Y = 6, 7  # contact point relative to the centre of mass (object frame)
C_NEXT_X, C_NEXT_Y = 8, 9  # edge to the next vertex (object frame)
C_PREV_X, C_PREV_Y = 10, 11  # edge to the previous vertex (object frame)
C_RATIO = 12  # friction ratio r_i = mu_i / max mu
N_CONTACT_COLUMNS = 13
# PackedScene.joint, one row per joint:
J_BASE_X, J_BASE_Y = 0, 1  # joint position b_j
J_WEIGHT = 2  # -link_mass * link_center: the link-weight torque is J_WEIGHT * (u x g)
N_JOINT_COLUMNS = 3
# PackedScene.params:
P_GEXT_X, P_GEXT_Y, P_GEXT_M = 0, 1, 2  # external wrench on the object
P_GRAV_X, P_GRAV_Y = 3, 4  # gravity vector
P_MU = 5  # friction scale s (mu_i = s r_i)
P_SLACK = 6  # geometric slack: tol.geometry * scene.length_scale
P_DET_TOL = 7  # tol.det
P_ROLL_TOL = 8  # tol.rolling
P_PARALLEL_TOL2 = 9  # PARALLEL_TOL ** 2
P_LENGTH = 10  # scene.length_scale: the singular test measures W_n in its units
N_PARAMS = 11

# --- the per-thread work array: one column per contact, these rows --------------------
W_UX, W_UY, W_NX, W_NY = 0, 1, 2, 3  # link direction and free-side normal
W_A, W_B, W_D, W_LAM = 4, 5, 6, 7  # pose-equation coefficients a, b, d and lambda
W_RX, W_RY, W_MN, W_MT = 8, 9, 10, 11  # r = V - (x, y); r x n; r x t
W_DX, W_DY, W_DM = 12, 13, 14  # dual column D_i of W_n
W_CN0 = 15  # frictionless normal force
W_XI, W_SG = 16, 17  # sliding velocity and its sign (0: rolls)
W_EX, W_EY, W_EM = 18, 19, 20  # friction column e_i = -sign(xi_i) r_i W_t,i
W_AL0, W_AL1, W_AL2 = 21, 22, 23  # alpha_i coefficients
W_CN, W_CT = 24, 25  # forces at mu
W_K = 26  # rows W_K + j: column j of the sliding-velocity matrix K (one entry per contact)
N_WORK = 26  # rows before K's; n_joints rows of K follow, then n_joints rows whose first
# column holds a joint torque (row W_K + n_joints + j: joint j). One array of three
# columns: the compiler knows its strides and tells its rows apart (separate arrays for K
# and the torques made the map kernel ~5 % slower).

#: Joints of a map: the map kernel's loops over joints run over this constant.
_MAP_JOINTS = 2

# Constants exactly as the NumPy path forms them (np.degrees multiplies by 180/pi;
# the cubic uses 2.0 * np.pi / 3.0 and 4.0 * np.pi / 3.0).
_RAD2DEG = 180.0 / math.pi
_TWO_PI_3 = 2.0 * math.pi / 3.0
_FOUR_PI_3 = 4.0 * math.pi / 3.0
_PI = math.pi
_TWO_PI = 2.0 * math.pi

# The engine checks that numba is installed before it uses this module; without it the
# module still imports (for doctests and tools), its functions then plain Python.
_numba: Any = None
with contextlib.suppress(ImportError):
    _numba = importlib.import_module("numba")
#: Whether numba imported (else the kernels are plain Python, for doctests and tools).
NUMBA_AVAILABLE: Final = _numba is not None


def _jit(f: Any) -> Any:
    """Compiled lazily (on first call), cached on disk, GIL released; division by zero
    gives inf / NaN as in NumPy instead of raising."""
    if _numba is None:  # pragma: no cover
        return f
    return _numba.njit(cache=True, nogil=True, error_model="numpy")(f)


def _jit_stage(f: Any) -> Any:
    """:func:`_jit` for the per-point stages: inlined into every kernel that calls them
    (numba ``inline="always"``), so that all kernels run the same arithmetic at the speed
    of one function."""
    if _numba is None:  # pragma: no cover
        return f
    return _numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")(f)


class PackedScene(NamedTuple):
    """The scene, friction and tolerances as the kernels take them (named columns above)."""

    contact: NDArray[np.float64]  # (3, N_CONTACT_COLUMNS)
    contact_joint: NDArray[np.int64]  # (3,): joint moving the contact's link, -1: the palm
    joint: NDArray[np.float64]  # (n_joints, N_JOINT_COLUMNS)
    params: NDArray[np.float64]  # (N_PARAMS,)


def pack_scene(scene: Scene, *, friction: Friction, tol: Tolerances) -> PackedScene:
    """The scene, friction coefficients and tolerances as a :class:`PackedScene`."""
    nc = scene.n_contacts
    if nc != N_CONTACTS:
        raise ValueError(f"the kernels take {N_CONTACTS} contacts, got {nc}")
    offsets, nxt, prv = contact_offsets(scene)
    contact = np.zeros((nc, N_CONTACT_COLUMNS))
    contact_joint = np.full(nc, -1, dtype=np.int64)
    ratio = friction.ratio
    for i, c in enumerate(scene.contacts):
        if c.link == PALM:
            p = scene.palm
            contact[i, [C_DIR_X, C_DIR_Y]] = p.direction
            base, sign, length = p.start, p.side_sign, p.length
        else:
            j = scene.finger_index(c.link)
            f = scene.fingers[j]
            contact_joint[i] = j
            base, sign, length = f.joint, f.side_sign, f.length
        contact[i, [C_BASE_X, C_BASE_Y]] = base
        contact[i, C_SIDE] = sign
        contact[i, C_LENGTH] = length
        contact[i, [C_OFFSET_X, C_OFFSET_Y]] = offsets[i]
        contact[i, [C_NEXT_X, C_NEXT_Y]] = nxt[i]
        contact[i, [C_PREV_X, C_PREV_Y]] = prv[i]
        contact[i, C_RATIO] = ratio[i]
    joint = np.zeros((scene.n_joints, N_JOINT_COLUMNS))
    for j, f in enumerate(scene.fingers):
        joint[j, [J_BASE_X, J_BASE_Y]] = f.joint
        joint[j, J_WEIGHT] = -f.link_mass * f.link_center
    params = np.zeros(N_PARAMS)
    params[[P_GEXT_X, P_GEXT_Y, P_GEXT_M]] = external_wrench(scene)
    params[[P_GRAV_X, P_GRAV_Y]] = scene.gravity.vector
    params[P_MU] = friction.scale
    params[P_SLACK] = tol.geometry * scene.length_scale
    params[P_DET_TOL] = tol.det
    params[P_ROLL_TOL] = tol.rolling
    params[P_PARALLEL_TOL2] = PARALLEL_TOL**2
    params[P_LENGTH] = scene.length_scale
    return PackedScene(contact, contact_joint, joint, params)


# ----------------------------------------------------------------------------
# scalar helpers (NumPy semantics: NaN propagates through clip and minimum)
# ----------------------------------------------------------------------------


@_jit
def _clip(x: float, lo: float, hi: float) -> float:
    if x != x:
        return x
    return min(max(x, lo), hi)


@_jit
def _minimum(x: float, y: float) -> float:
    if x != x or y != y:
        return math.nan
    return x if x <= y else y


@_jit
def _sign(x: float) -> float:
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    if x == 0.0:
        return 0.0
    return x


@_jit
def _det3(
    ax: float,
    ay: float,
    am: float,
    bx: float,
    by: float,
    bm: float,
    cx: float,
    cy: float,
    cm: float,
) -> float:
    """a . (b x c), summed as mechanics.statics.dot3(a, cross3(b, c))."""
    return (ax * (by * cm - bm * cy) + ay * (bm * cx - bx * cm)) + am * (bx * cy - by * cx)


@_jit
def _quadratic_mu(c0: float, c1: float, c2: float) -> float:
    """mechanics.friction.smallest_positive_root_quadratic for one point."""
    b = c1 / c0
    c = c2 / c0
    disc = b * b - 4.0 * c
    sq = math.sqrt(disc) if disc > 0 else 0.0
    q = -0.5 * (b + math.copysign(sq, b))
    r1 = q
    r2 = c / q if q != 0 else 0.0
    v1 = r1 if r1 > 0 else 0.0
    v2 = r2 if r2 > 0 else 0.0
    v = v1 if v1 >= v2 else v2
    if not disc > 0:
        v = 0.0
    return 1.0 / v if v > 0 else math.inf


@_jit
def _polish(r: float, a: float, b: float, c: float) -> float:
    """Two guarded Newton steps on v^3 + a v^2 + b v + c (as mechanics.friction does)."""
    for _ in range(2):
        f = ((r + a) * r + b) * r + c
        df = (3.0 * r + 2.0 * a) * r + b
        step = f / df if df != 0 else 0.0
        cand = r - step
        fc = ((cand + a) * cand + b) * cand + c
        if abs(fc) <= abs(f):
            r = cand
    return r


@_jit
def _cubic_mu(c0: float, c1: float, c2: float, c3: float) -> float:
    """mechanics.friction.smallest_positive_root_cubic for one point (only the branch in use)."""
    if c3 == 0.0:  # a quadratic (see there)
        return _quadratic_mu(c0, c1, c2)
    a = c1 / c0
    b = c2 / c0
    c = c3 / c0
    p = b - a * a / 3.0
    q = (2.0 * a * a * a) / 27.0 - a * b / 3.0 + c
    h = q / 2.0
    t = p / 3.0
    delta = h * h + t * t * t  # NumPy: (p / 3.0) ** 3, i.e. pow(), equal to about an ulp
    shift = -a / 3.0
    v = 0.0
    if delta > 0:
        s = -q / 2.0
        u = np.cbrt(s + math.copysign(math.sqrt(delta), s))
        t_one = u - p / (3.0 * u) if u != 0 else 0.0
        r = _polish(t_one + shift, a, b, c)
        if r > v:
            v = r
    else:
        m = 2.0 * math.sqrt(-p / 3.0 if p < 0 else 0.0)
        arg = _clip(3.0 * q / (p * m), -1.0, 1.0) if m > 0 else 0.0
        ang = math.acos(arg) / 3.0
        r = _polish(m * math.cos(ang) + shift, a, b, c)
        if r > v:
            v = r
        r = _polish(m * math.cos(ang - _TWO_PI_3) + shift, a, b, c)
        if r > v:
            v = r
        r = _polish(m * math.cos(ang - _FOUR_PI_3) + shift, a, b, c)
        if r > v:
            v = r
    return 1.0 / v if v > 0 else math.inf


@_jit
def _maximum(x: float, y: float) -> float:
    """np.maximum for one pair (NaN propagates)."""
    if x != x or y != y:
        return math.nan
    return x if x >= y else y


# ----------------------------------------------------------------------------
# the per-point stages, shared by every kernel below
# ----------------------------------------------------------------------------


@_jit_stage
def _frames(
    cos_t: Any, sin_t: Any, row: int, contact: Any, cjoint: Any, joint: Any, params: Any, ws: Any
) -> Any:
    """The pose's first half, shared by both sheets (mechanics.pose.sheet_geometry): link
    frames, the pose equation's coefficients and the two branches of phi.

    Fills rows ux, uy, nx, ny, a, b, d, lam of ``ws``; returns ``(solvable, atan2(B, A),
    acos(C / rho), sxx, syy, sxy, lam2)`` (the last six are 0 where not solvable).
    """
    for i in range(3):
        j = cjoint[i]
        if j < 0:
            ws[W_UX, i] = contact[i, C_DIR_X]
            ws[W_UY, i] = contact[i, C_DIR_Y]
        else:
            ws[W_UX, i] = cos_t[row, j]
            ws[W_UY, i] = sin_t[row, j]
        s = contact[i, C_SIDE]
        ws[W_NX, i] = -s * ws[W_UY, i]
        ws[W_NY, i] = s * ws[W_UX, i]
        ox, oy = contact[i, C_OFFSET_X], contact[i, C_OFFSET_Y]
        ws[W_A, i] = ws[W_NX, i] * ox + ws[W_NY, i] * oy
        ws[W_B, i] = ws[W_NY, i] * ox - ws[W_NX, i] * oy
        ws[W_D, i] = ws[W_NX, i] * contact[i, C_BASE_X] + ws[W_NY, i] * contact[i, C_BASE_Y]
    for i in range(3):
        i1 = (i + 1) % 3
        i2 = (i + 2) % 3
        ws[W_LAM, i] = ws[W_NX, i1] * ws[W_NY, i2] - ws[W_NX, i2] * ws[W_NY, i1]
    l0, l1, l2 = ws[W_LAM, 0], ws[W_LAM, 1], ws[W_LAM, 2]
    big_a = (l0 * ws[W_A, 0] + l1 * ws[W_A, 1]) + l2 * ws[W_A, 2]
    big_b = (l0 * ws[W_B, 0] + l1 * ws[W_B, 1]) + l2 * ws[W_B, 2]
    big_c = (l0 * ws[W_D, 0] + l1 * ws[W_D, 1]) + l2 * ws[W_D, 2]
    rho2 = big_a * big_a + big_b * big_b
    lam2 = (l0 * l0 + l1 * l1) + l2 * l2
    solvable = (rho2 - big_c * big_c >= 0.0) and (lam2 > params[P_PARALLEL_TOL2]) and (rho2 > 0.0)
    if not solvable:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    ratio = _clip(big_c / math.sqrt(rho2), -1.0, 1.0)
    at = math.atan2(big_b, big_a)
    ac = math.acos(ratio)
    x0, x1, x2 = ws[W_NX, 0], ws[W_NX, 1], ws[W_NX, 2]
    y0, y1, y2 = ws[W_NY, 0], ws[W_NY, 1], ws[W_NY, 2]
    sxx = (x0 * x0 + x1 * x1) + x2 * x2
    syy = (y0 * y0 + y1 * y1) + y2 * y2
    sxy = (x0 * y0 + x1 * y1) + x2 * y2
    return True, at, ac, sxx, syy, sxy, lam2


@_jit_stage
def _statics(
    sh: int,
    at: float,
    ac: float,
    sxx: float,
    syy: float,
    sxy: float,
    lam2: float,
    contact: Any,
    cjoint: Any,
    joint: Any,
    params: Any,
    ws: Any,
) -> Any:
    """The pose on sheet ``sh`` (0: "+", 1: "-"), the C-function checks, det W_n, the dual
    columns of W_n, the frictionless normal forces and the label (the rest of
    mechanics.pose.sheet_geometry and mechanics.statics).

    Needs the rows :func:`_frames` fills; fills rx, ry, mn, mt, dx, dy, dm, cn0. Returns
    ``(label, x, y, phi, det)``.
    """
    gx, gy, gm = params[P_GEXT_X], params[P_GEXT_Y], params[P_GEXT_M]
    slack, det_tol = params[P_SLACK], params[P_DET_TOL]
    # sheet "+" takes the "-" branch of the acos
    phi = at - ac if sh == 0 else at + ac
    # wrap_angle: pi - mod(pi - phi, 2 pi), with pi - phi in [-pi, 3 pi]; the
    # subtraction is exact there (Sterbenz), as fmod is, so this equals np.mod
    v = _PI - phi
    if v < 0.0:
        v = v + _TWO_PI
    elif v >= _TWO_PI:
        v = v - _TWO_PI
    phi = _PI - v
    cp = math.cos(phi)
    sp = math.sin(phi)
    e0 = (ws[W_D, 0] - cp * ws[W_A, 0]) - sp * ws[W_B, 0]
    e1 = (ws[W_D, 1] - cp * ws[W_A, 1]) - sp * ws[W_B, 1]
    e2 = (ws[W_D, 2] - cp * ws[W_A, 2]) - sp * ws[W_B, 2]
    bx = (ws[W_NX, 0] * e0 + ws[W_NX, 1] * e1) + ws[W_NX, 2] * e2
    by = (ws[W_NY, 0] * e0 + ws[W_NY, 1] * e1) + ws[W_NY, 2] * e2
    x = (syy * bx - sxy * by) / lam2
    y = (sxx * by - sxy * bx) / lam2
    geom_bad = False
    for i in range(3):
        wx = contact[i, C_OFFSET_X]
        wy = contact[i, C_OFFSET_Y]
        nx, ny = ws[W_NX, i], ws[W_NY, i]
        ws[W_RX, i] = cp * wx - sp * wy
        ws[W_RY, i] = sp * wx + cp * wy
        ws[W_MN, i] = ws[W_RX, i] * ny - ws[W_RY, i] * nx
        ws[W_MT, i] = ws[W_RX, i] * nx + ws[W_RY, i] * ny
        enx, eny = contact[i, C_NEXT_X], contact[i, C_NEXT_Y]
        epx, epy = contact[i, C_PREV_X], contact[i, C_PREV_Y]
        f_next = cp * (nx * enx + ny * eny) + sp * (ny * enx - nx * eny)
        f_prev = cp * (nx * epx + ny * epy) + sp * (ny * epx - nx * epy)
        extent = ws[W_UX, i] * ((x + ws[W_RX, i]) - contact[i, C_BASE_X]) + ws[W_UY, i] * (
            (y + ws[W_RY, i]) - contact[i, C_BASE_Y]
        )
        length = contact[i, C_LENGTH]
        if f_next < -slack or f_prev < -slack or extent < -slack or extent > length + slack:
            geom_bad = True
    m0, m1, m2 = ws[W_MN, 0], ws[W_MN, 1], ws[W_MN, 2]
    det = (ws[W_LAM, 0] * m0 + ws[W_LAM, 1] * m1) + ws[W_LAM, 2] * m2
    ell = params[P_LENGTH]
    q0, q1, q2 = m0 / ell, m1 / ell, m2 / ell

    # --- dual columns, frictionless forces, label
    unstable = False
    for i in range(3):
        j = (i + 1) % 3
        m = (i + 2) % 3
        ws[W_DX, i] = ws[W_NY, j] * ws[W_MN, m] - ws[W_MN, j] * ws[W_NY, m]
        ws[W_DY, i] = ws[W_MN, j] * ws[W_NX, m] - ws[W_NX, j] * ws[W_MN, m]
        ws[W_DM, i] = ws[W_NX, j] * ws[W_NY, m] - ws[W_NY, j] * ws[W_NX, m]
        num = (gx * ws[W_DX, i] + gy * ws[W_DY, i]) + gm * ws[W_DM, i]
        ws[W_CN0, i] = -num / det
        if ws[W_CN0, i] < 0:
            unstable = True
    if geom_bad:
        lab = 1
    elif abs(det) / ell <= det_tol * (
        (math.sqrt(1.0 + q0 * q0) * math.sqrt(1.0 + q1 * q1)) * math.sqrt(1.0 + q2 * q2)
    ):  # det and the product of W_n's column norms, lengths in units of the scene's size
        lab = 2
    elif unstable:
        lab = 3
    else:
        lab = 4
    return lab, x, y, phi, det


@_jit_stage
def _sliding(
    x: float,
    y: float,
    det: float,
    contact: Any,
    cjoint: Any,
    joint: Any,
    params: Any,
    ws: Any,
    nj: int,
) -> None:
    """The sliding-velocity matrix K (mechanics.sliding.sliding_matrix) into rows W_K + j
    of ``ws``; ``nj`` = n_joints (a constant in the map kernel, so that the compiler
    unrolls these loops). Needs the rows :func:`_statics` fills."""
    for r in range(3):
        for j in range(nj):
            ws[W_K + j, r] = 0.0
    for i in range(3):
        j = cjoint[i]
        if j < 0:
            continue
        vx = (x + ws[W_RX, i]) - joint[j, J_BASE_X]
        vy = (y + ws[W_RY, i]) - joint[j, J_BASE_Y]
        jn = vx * ws[W_NY, i] - vy * ws[W_NX, i]
        jt = ws[W_NX, i] * vx + ws[W_NY, i] * vy
        for r in range(3):
            gki = (
                ((-ws[W_NY, r]) * ws[W_DX, i] + ws[W_NX, r] * ws[W_DY, i])
                + ws[W_MT, r] * ws[W_DM, i]
            ) / det
            ws[W_K + j, r] += gki * jn
        ws[W_K + j, i] -= jt


@_jit_stage
def _motion(w: Any, row: int, params: Any, ws: Any, nj: int) -> Any:
    """xi = K w for the unit direction ``w[row]`` (n_joints,), its sign pattern (0 where a
    contact rolls) and the velocity margin: fills rows xi, sg; returns ``(rolling,
    margin_deg)``."""
    roll_tol = params[P_ROLL_TOL]
    rolling = False
    low = 0.0  # min_i |xi_i| / |K_i|; asin is monotonic, so asin(min) = min(asin)
    for r in range(3):
        xr = ws[W_K, r] * w[row, 0]
        kk = ws[W_K, r] * ws[W_K, r]
        for j in range(1, nj):
            xr += ws[W_K + j, r] * w[row, j]
            kk += ws[W_K + j, r] * ws[W_K + j, r]
        ws[W_XI, r] = xr
        kn = math.sqrt(kk)
        rolls = abs(xr) <= roll_tol * kn
        if rolls:
            rolling = True
            ws[W_SG, r] = 0.0
        else:
            ws[W_SG, r] = _sign(xr)
        ratio_r = abs(xr) / kn if kn > 0 else 0.0
        low = ratio_r if r == 0 else _minimum(low, ratio_r)
    margin = 0.0 if rolling else math.asin(_clip(low, 0.0, 1.0)) * _RAD2DEG
    return rolling, margin


@_jit_stage
def _polynomials(contact: Any, cjoint: Any, joint: Any, params: Any, ws: Any) -> Any:
    """The friction polynomials of the sign pattern in row sg (mechanics.friction): the
    friction columns (rows ex, ey, em), alpha_i's coefficients (rows al0-al2) and beta's;
    returns ``(b0, b1, b2, b3, degenerate)``, degenerate where beta(0) or some alpha_i(0)
    is exactly 0."""
    mgx, mgy, mgm = -params[P_GEXT_X], -params[P_GEXT_Y], -params[P_GEXT_M]
    # the friction ratios, read once (contact may alias ws for the compiler: reading them
    # between the stores below would reload them every time)
    ratio = (contact[0, C_RATIO], contact[1, C_RATIO], contact[2, C_RATIO])
    # --- friction polynomials beta(s) (cubic) and alpha_i(s) (quadratics)
    for i in range(3):
        ns = -(ws[W_SG, i] * ratio[i])
        ws[W_EX, i] = ns * (-ws[W_NY, i])
        ws[W_EY, i] = ns * ws[W_NX, i]
        ws[W_EM, i] = ns * ws[W_MT, i]
    # beta's coefficients: det with each column W_n's (n) or the friction column (e)
    b0 = _det3(
        ws[W_NX, 0], ws[W_NY, 0], ws[W_MN, 0],
        ws[W_NX, 1], ws[W_NY, 1], ws[W_MN, 1],
        ws[W_NX, 2], ws[W_NY, 2], ws[W_MN, 2],
    )  # fmt: skip
    b1 = (
        _det3(
            ws[W_EX, 0], ws[W_EY, 0], ws[W_EM, 0],
            ws[W_NX, 1], ws[W_NY, 1], ws[W_MN, 1],
            ws[W_NX, 2], ws[W_NY, 2], ws[W_MN, 2],
        )
        + _det3(
            ws[W_NX, 0], ws[W_NY, 0], ws[W_MN, 0],
            ws[W_EX, 1], ws[W_EY, 1], ws[W_EM, 1],
            ws[W_NX, 2], ws[W_NY, 2], ws[W_MN, 2],
        )
    ) + _det3(
        ws[W_NX, 0], ws[W_NY, 0], ws[W_MN, 0],
        ws[W_NX, 1], ws[W_NY, 1], ws[W_MN, 1],
        ws[W_EX, 2], ws[W_EY, 2], ws[W_EM, 2],
    )  # fmt: skip
    b2 = (
        _det3(
            ws[W_NX, 0], ws[W_NY, 0], ws[W_MN, 0],
            ws[W_EX, 1], ws[W_EY, 1], ws[W_EM, 1],
            ws[W_EX, 2], ws[W_EY, 2], ws[W_EM, 2],
        )
        + _det3(
            ws[W_EX, 0], ws[W_EY, 0], ws[W_EM, 0],
            ws[W_NX, 1], ws[W_NY, 1], ws[W_MN, 1],
            ws[W_EX, 2], ws[W_EY, 2], ws[W_EM, 2],
        )
    ) + _det3(
        ws[W_EX, 0], ws[W_EY, 0], ws[W_EM, 0],
        ws[W_EX, 1], ws[W_EY, 1], ws[W_EM, 1],
        ws[W_NX, 2], ws[W_NY, 2], ws[W_MN, 2],
    )  # fmt: skip
    b3 = _det3(
        ws[W_EX, 0], ws[W_EY, 0], ws[W_EM, 0],
        ws[W_EX, 1], ws[W_EY, 1], ws[W_EM, 1],
        ws[W_EX, 2], ws[W_EY, 2], ws[W_EM, 2],
    )  # fmt: skip
    degenerate = b0 == 0
    for i in range(3):
        j = (i + 1) % 3
        m = (i + 2) % 3
        # cross(w_j, w_m) is the dual column D_i
        ws[W_AL0, i] = (mgx * ws[W_DX, i] + mgy * ws[W_DY, i]) + mgm * ws[W_DM, i]
        # cross(e_j, w_m) + cross(w_j, e_m)
        sx = (ws[W_EY, j] * ws[W_MN, m] - ws[W_EM, j] * ws[W_NY, m]) + (
            ws[W_NY, j] * ws[W_EM, m] - ws[W_MN, j] * ws[W_EY, m]
        )
        sy = (ws[W_EM, j] * ws[W_NX, m] - ws[W_EX, j] * ws[W_MN, m]) + (
            ws[W_MN, j] * ws[W_EX, m] - ws[W_NX, j] * ws[W_EM, m]
        )
        sm = (ws[W_EX, j] * ws[W_NY, m] - ws[W_EY, j] * ws[W_NX, m]) + (
            ws[W_NX, j] * ws[W_EY, m] - ws[W_NY, j] * ws[W_EX, m]
        )
        ws[W_AL1, i] = (mgx * sx + mgy * sy) + mgm * sm
        # cross(e_j, e_m)
        ws[W_AL2, i] = (
            mgx * (ws[W_EY, j] * ws[W_EM, m] - ws[W_EM, j] * ws[W_EY, m])
            + mgy * (ws[W_EM, j] * ws[W_EX, m] - ws[W_EX, j] * ws[W_EM, m])
        ) + mgm * (ws[W_EX, j] * ws[W_EY, m] - ws[W_EY, j] * ws[W_EX, m])
        if ws[W_AL0, i] == 0:
            degenerate = True
    return b0, b1, b2, b3, degenerate


@_jit_stage
def _friction(
    rolling: bool,
    x: float,
    y: float,
    cos_t: Any,
    sin_t: Any,
    row: int,
    contact: Any,
    cjoint: Any,
    joint: Any,
    params: Any,
    ws: Any,
    nj: int,
) -> float:
    """mu_max, then the forces at mu (rows cn, ct) and the joint torques (rows
    W_K + nj + j, first column) for the
    sign pattern in row sg (mechanics.friction and mechanics.statics); returns mu_max."""
    gvx, gvy = params[P_GRAV_X], params[P_GRAV_Y]
    mu = params[P_MU]
    # the friction ratios, read once (contact may alias ws for the compiler: reading them
    # between the stores below would reload them every time)
    ratio = (contact[0, C_RATIO], contact[1, C_RATIO], contact[2, C_RATIO])
    b0, b1, b2, b3, degenerate = _polynomials(contact, cjoint, joint, params, ws)
    mm = _cubic_mu(b0, b1, b2, b3)
    for i in range(3):
        mm = _minimum(mm, _quadratic_mu(ws[W_AL0, i], ws[W_AL1, i], ws[W_AL2, i]))
    if rolling or degenerate:
        mm = 0.0

    # --- forces at mu and joint torques
    if mu == 0.0:
        for i in range(3):
            ws[W_CN, i] = ws[W_CN0, i]
    else:
        beta = ((b3 * mu + b2) * mu + b1) * mu + b0
        for i in range(3):
            ws[W_CN, i] = ((ws[W_AL2, i] * mu + ws[W_AL1, i]) * mu + ws[W_AL0, i]) / beta
    for i in range(3):
        ws[W_CT, i] = (-(mu * ratio[i]) * ws[W_SG, i]) * ws[W_CN, i]
    for j in range(nj):
        t = joint[j, J_WEIGHT] * (cos_t[row, j] * gvy - sin_t[row, j] * gvx)
        for i in range(3):
            if cjoint[i] == j:
                fx = ws[W_CN, i] * ws[W_NX, i] - ws[W_CT, i] * ws[W_NY, i]
                fy = ws[W_CN, i] * ws[W_NY, i] + ws[W_CT, i] * ws[W_NX, i]
                vx = (x + ws[W_RX, i]) - joint[j, J_BASE_X]
                vy = (y + ws[W_RY, i]) - joint[j, J_BASE_Y]
                t = (t + vx * fy) - vy * fx
        ws[W_K + nj + j, 0] = t
    return mm


@_jit_stage
def _store_no_pose(sh: int, k: int, out: Any, nj: int) -> None:
    """Write point ``k`` of sheet ``sh`` of the :data:`FIELDS` arrays (the tuple ``out``)
    where there is no pose: label 1, NaN everywhere else."""
    label, pose, det_wn, cn0_out, cn_out, ct_out, xi_out, mu_max, margin_out, tau_out = out
    nan = math.nan
    label[sh, k] = 1
    det_wn[sh, k] = nan
    mu_max[sh, k] = nan
    margin_out[sh, k] = nan
    for i in range(3):
        pose[sh, k, i] = nan
        cn0_out[sh, k, i] = nan
        cn_out[sh, k, i] = nan
        ct_out[sh, k, i] = nan
        xi_out[sh, k, i] = nan
    for j in range(nj):
        tau_out[sh, k, j] = nan


@_jit_stage
def _store(
    sh: int,
    k: int,
    lab: int,
    x: float,
    y: float,
    phi: float,
    det: float,
    mm: float,
    margin: float,
    ws: Any,
    out: Any,
    nj: int,
) -> None:
    """Write point ``k`` of sheet ``sh`` of the :data:`FIELDS` arrays (the tuple ``out``):
    the stages' results, the rows cn0, cn, ct, xi of ``ws`` and the joint torques."""
    label, pose, det_wn, cn0_out, cn_out, ct_out, xi_out, mu_max, margin_out, tau_out = out
    label[sh, k] = lab
    pose[sh, k, 0] = x
    pose[sh, k, 1] = y
    pose[sh, k, 2] = phi
    det_wn[sh, k] = det
    mu_max[sh, k] = mm
    margin_out[sh, k] = margin
    for i in range(3):
        cn0_out[sh, k, i] = ws[W_CN0, i]
        cn_out[sh, k, i] = ws[W_CN, i]
        ct_out[sh, k, i] = ws[W_CT, i]
        xi_out[sh, k, i] = ws[W_XI, i]
    for j in range(nj):
        tau_out[sh, k, j] = ws[W_K + nj + j, 0]


# ----------------------------------------------------------------------------
# the kernels
# ----------------------------------------------------------------------------


@_jit
def map_chunk(
    start: int,
    stop: int,
    n2: int,
    cos1: Any,
    sin1: Any,
    cos2: Any,
    sin2: Any,
    w: Any,
    sc: Any,
    out: Any,
) -> None:
    """Fill flat grid points ``start:stop`` of every output array, both sheets.

    Point ``k`` has joint angles ``(theta1[k // n2], theta2[k % n2])``, given by their
    cosines and sines along each grid axis (``cos1 = np.cos(theta1)``, ...); ``w`` is the
    unit joint velocity (2,), ``sc`` the :class:`PackedScene`. ``out`` is the tuple of the
    :data:`FIELDS` arrays, shaped ``(2, n_points)`` or ``(2, n_points, k)``, of any float
    dtype (``label`` int8); the pose's phi is stored in degrees.
    """
    contact, cjoint, joint, params = sc
    cos_t = np.empty((1, _MAP_JOINTS))
    sin_t = np.empty((1, _MAP_JOINTS))
    w1 = w.reshape((1, _MAP_JOINTS))
    ws = np.empty((N_WORK + 2 * _MAP_JOINTS, 3))
    for k in range(start, stop):
        k1_ = k // n2
        k2_ = k % n2
        cos_t[0, 0] = cos1[k1_]
        sin_t[0, 0] = sin1[k1_]
        cos_t[0, 1] = cos2[k2_]
        sin_t[0, 1] = sin2[k2_]
        solvable, at, ac, sxx, syy, sxy, lam2 = _frames(
            cos_t, sin_t, 0, contact, cjoint, joint, params, ws
        )
        for sh in range(2):
            if not solvable:
                _store_no_pose(sh, k, out, _MAP_JOINTS)
                continue
            lab, x, y, phi, det = _statics(
                sh, at, ac, sxx, syy, sxy, lam2, contact, cjoint, joint, params, ws
            )
            _sliding(x, y, det, contact, cjoint, joint, params, ws, _MAP_JOINTS)
            rolling, margin = _motion(w1, 0, params, ws, _MAP_JOINTS)
            mm = _friction(
                rolling, x, y, cos_t, sin_t, 0, contact, cjoint, joint, params, ws, _MAP_JOINTS
            )
            _store(sh, k, lab, x, y, phi * _RAD2DEG, det, mm, margin, ws, out, _MAP_JOINTS)


@_jit
def points_chunk(
    start: int, stop: int, sheet: int, cos_t: Any, sin_t: Any, w: Any, sc: Any, out: Any
) -> None:
    """Fill points ``start:stop`` of every output array on one sheet (0: "+", 1: "-"):
    :func:`dexplan.mechanics.analyse` at arbitrary joint angles, each with its own unit
    joint-velocity direction, by the per-point stages :func:`map_chunk` uses.

    ``cos_t``, ``sin_t`` are ``np.cos(theta)``, ``np.sin(theta)`` of the joint angles
    (n, n_joints), ``w`` the unit directions (n, n_joints). ``out`` is the tuple of the
    :data:`FIELDS` arrays with a sheet axis of length 1: (1, n) or (1, n, k); the pose's
    phi in radians as ``analyse`` gives it.
    """
    nj = cos_t.shape[1]
    if nj == _MAP_JOINTS:  # the usual hand: loops over joints of constant length unroll
        _points(start, stop, sheet, cos_t, sin_t, w, sc, out, _MAP_JOINTS)
    else:
        _points(start, stop, sheet, cos_t, sin_t, w, sc, out, nj)


@_jit_stage
def _points(
    start: int,
    stop: int,
    sheet: int,
    cos_t: Any,
    sin_t: Any,
    w: Any,
    sc: Any,
    out: Any,
    nj: int,
) -> None:
    """The body of :func:`points_chunk` for ``nj`` joints."""
    contact, cjoint, joint, params = sc
    ws = np.empty((N_WORK + 2 * nj, 3))
    for k in range(start, stop):
        solvable, at, ac, sxx, syy, sxy, lam2 = _frames(
            cos_t, sin_t, k, contact, cjoint, joint, params, ws
        )
        if not solvable:
            _store_no_pose(0, k, out, nj)
            continue
        lab, x, y, phi, det = _statics(
            sheet, at, ac, sxx, syy, sxy, lam2, contact, cjoint, joint, params, ws
        )
        _sliding(x, y, det, contact, cjoint, joint, params, ws, nj)
        rolling, margin = _motion(w, k, params, ws, nj)
        mm = _friction(rolling, x, y, cos_t, sin_t, k, contact, cjoint, joint, params, ws, nj)
        _store(0, k, lab, x, y, phi, det, mm, margin, ws, out, nj)


@_jit
def labels_chunk(
    start: int, stop: int, sheet: int, cos_t: Any, sin_t: Any, sc: Any, label: Any
) -> None:
    """Labels only (:func:`dexplan.mechanics.grasp_labels`) at points ``start:stop`` on
    one sheet: the first two stages of :func:`points_chunk`, nothing after the label."""
    contact, cjoint, joint, params = sc
    ws = np.empty((N_WORK, 3))
    for k in range(start, stop):
        solvable, at, ac, sxx, syy, sxy, lam2 = _frames(
            cos_t, sin_t, k, contact, cjoint, joint, params, ws
        )
        if not solvable:
            label[k] = 1
            continue
        lab, _x, _y, _phi, _det = _statics(
            sheet, at, ac, sxx, syy, sxy, lam2, contact, cjoint, joint, params, ws
        )
        label[k] = lab


@_jit
def directions_chunk(
    start: int,
    stop: int,
    sheet: int,
    cos_t: Any,
    sin_t: Any,
    raw: Any,
    unit: Any,
    sc: Any,
    margin_out: Any,
    slot_out: Any,
    mu_max: Any,
    cn_out: Any,
    tau_out: Any,
) -> None:
    """The values of every direction ``raw[d]`` (m, n_joints) at points ``start:stop``.

    Per (point k, direction d): the velocity margin (deg) into ``margin_out[k, d]`` and
    into ``slot_out[k, d]`` the slot holding its other values. mu_max, the normal forces
    and the joint torques at mu depend on the direction only through the sign pattern of
    xi = K d, so they are evaluated (as ``analyse`` does for the unit direction
    ``unit[d]``) once per distinct pattern, at the first direction with it, and written
    at ``[k, slot]`` of ``mu_max`` (n, S), ``cn_out`` (n, S, 3) and ``tau_out`` (n, S,
    n_joints); a direction on which a contact rolls is evaluated on its own. A direction
    that finds the S slots taken gets slot -1 (the caller evaluates it apart). Where there
    is no pose every direction takes slot 0, holding NaN.
    """
    nj = cos_t.shape[1]
    if nj == _MAP_JOINTS:  # the usual hand: loops over joints of constant length unroll
        _directions(
            start,
            stop,
            sheet,
            cos_t,
            sin_t,
            raw,
            unit,
            sc,
            margin_out,
            slot_out,
            mu_max,
            cn_out,
            tau_out,
            _MAP_JOINTS,
        )
    else:
        _directions(
            start,
            stop,
            sheet,
            cos_t,
            sin_t,
            raw,
            unit,
            sc,
            margin_out,
            slot_out,
            mu_max,
            cn_out,
            tau_out,
            nj,
        )


@_jit_stage
def _directions(
    start: int,
    stop: int,
    sheet: int,
    cos_t: Any,
    sin_t: Any,
    raw: Any,
    unit: Any,
    sc: Any,
    margin_out: Any,
    slot_out: Any,
    mu_max: Any,
    cn_out: Any,
    tau_out: Any,
    nj: int,
) -> None:
    """The body of :func:`directions_chunk` for ``nj`` joints."""
    contact, cjoint, joint, params = sc
    nan = math.nan
    m = raw.shape[0]
    n_slots = mu_max.shape[1]
    ws = np.empty((N_WORK + 2 * nj, 3))
    first = np.empty(8, dtype=np.int64)  # slot of each sign pattern's evaluation
    for k in range(start, stop):
        solvable, at, ac, sxx, syy, sxy, lam2 = _frames(
            cos_t, sin_t, k, contact, cjoint, joint, params, ws
        )
        if not solvable:
            mu_max[k, 0] = nan
            for i in range(3):
                cn_out[k, 0, i] = nan
            for j in range(nj):
                tau_out[k, 0, j] = nan
            for d in range(m):
                margin_out[k, d] = nan
                slot_out[k, d] = 0
            continue
        _lab, x, y, _phi, det = _statics(
            sheet, at, ac, sxx, syy, sxy, lam2, contact, cjoint, joint, params, ws
        )
        _sliding(x, y, det, contact, cjoint, joint, params, ws, nj)
        k_finite = True
        for r in range(3):
            kk = 0.0
            for j in range(nj):
                kk += ws[W_K + j, r] * ws[W_K + j, r]
            if not math.isfinite(math.sqrt(kk)):
                k_finite = False
        for c in range(8):
            first[c] = -1
        used = 0
        for d in range(m):
            rolling, margin = _motion(raw, d, params, ws, nj)
            margin_out[k, d] = margin if k_finite else nan
            code = -1
            if not rolling:
                code = 0
                for r in range(3):
                    xr = ws[W_XI, r]
                    if not math.isfinite(xr):
                        code = -1
                        break
                    if xr > 0:
                        code += 1 << r
            if code >= 0 and first[code] >= 0:
                slot_out[k, d] = first[code]
                continue
            if used == n_slots:
                slot_out[k, d] = -1
                continue
            if code >= 0:
                first[code] = used
            slot_out[k, d] = used
            rolling_u, _margin_u = _motion(unit, d, params, ws, nj)
            mu_max[k, used] = _friction(
                rolling_u, x, y, cos_t, sin_t, k, contact, cjoint, joint, params, ws, nj
            )
            for i in range(3):
                cn_out[k, used, i] = ws[W_CN, i]
            for j in range(nj):
                tau_out[k, used, j] = ws[W_K + nj + j, 0]
            used += 1
