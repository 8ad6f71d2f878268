"""Compiled kernels (numba): :func:`dexplan.maps.compute_maps` and the planner with
``backend="compiled"``.

:func:`map_chunk` computes, in one pass over a chunk of grid points, per point and per
sheet, exactly what :func:`dexplan.kinematics.sheet_geometry` followed by
:func:`dexplan.mechanics.analyse_geometry` compute - the same formulas evaluated in the
same order, the same named tolerances, the same NaN / inf rules - without the ~150
temporary arrays of the NumPy path. The planner's kernels evaluate arbitrary points, each
with its own joint-velocity direction, by the same per-point stages (inlined into every
kernel, so the arithmetic is the same): :func:`points_chunk` (everything
:func:`~dexplan.mechanics.analyse` gives), :func:`labels_chunk` (the labels only, for the
dense checks) and :func:`directions_chunk` (the planner's per-direction node values);
:func:`analyse_points`, :func:`label_points` and :func:`direction_values` call them.

Results agree to rounding, mostly bit for bit: NumPy's SIMD acos, atan2, asin, cbrt and
power round differently from the C library's (by an ulp), and the cubic's (p/3)^3 is a
product here. That NumPy path stays the reference; ``tests/test_kernel.py`` compares the
two field by field.

The scene enters as small arrays (:func:`pack_scene`), so any contact order, finger
order, palm orientation, contact sides, gravity direction or external wrench is handled
by the same compiled functions. They are compiled lazily on first use and cached on
disk (``cache=True``); they release the GIL (``nogil=True``), so the thread pools of
:func:`~dexplan.maps.compute_maps` and the planner run chunks on every core.

Importing this module imports numba (if installed); nothing in ``import dexplan`` does.

Examples
--------
>>> from dexplan.mechanics import DEFAULT_TOLERANCES, unit_joint_velocity
>>> from dexplan.scene import default_scene
>>> scene = default_scene()
>>> w = unit_joint_velocity(scene, None)
>>> cpar, cfin, fpar, gpar = pack_scene(scene, mu=0.0, w=w, tol=DEFAULT_TOLERANCES)
>>> cfin.tolist()  # contacts: vertex 1 on finger1, vertex 5 on the palm, vertex 3 on finger2
[0, -1, 1]
>>> gpar[:3].tolist()  # the external wrench: the object's weight
[0.0, -9.81, 0.0]
"""

from __future__ import annotations

import contextlib
import importlib
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexplan.kinematics import PARALLEL_TOL
from dexplan.mechanics import Tolerances, external_wrench
from dexplan.scene import PALM, Scene

__all__ = [
    "FIELDS",
    "analyse_points",
    "direction_values",
    "directions_chunk",
    "label_points",
    "labels_chunk",
    "map_chunk",
    "pack_scene",
    "points_chunk",
]

#: Output arrays of :func:`map_chunk`, in argument order; each has a leading sheet axis
#: (index 0 is sheet "+", 1 is sheet "-") and then the flat grid index.
FIELDS = (
    "label",
    "pose",
    "det_wn",
    "frictionless_normal_forces",
    "normal_forces",
    "tangential_forces",
    "xi",
    "mu_max",
    "velocity_margin_deg",
    "joint_torques",
)

# Constants exactly as the NumPy path forms them (np.degrees multiplies by 180/pi;
# mechanics writes 2.0 * np.pi / 3.0 and 4.0 * np.pi / 3.0).
_RAD2DEG = 180.0 / math.pi
_TWO_PI_3 = 2.0 * math.pi / 3.0
_FOUR_PI_3 = 4.0 * math.pi / 3.0
_PI = math.pi
_TWO_PI = 2.0 * math.pi

# compute_maps checks that numba is installed before it uses this module; without it the
# module still imports (for doctests and tools), its functions then plain Python.
_numba: Any = None
with contextlib.suppress(ImportError):
    _numba = importlib.import_module("numba")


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


def pack_scene(
    scene: Scene, *, mu: float, w: NDArray[np.float64], tol: Tolerances
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """The scene, friction coefficient, joint-velocity direction and tolerances as arrays.

    Returns
    -------
    cpar : (n_contacts, 12) float64
        Per contact: palm direction (ux, uy; used for the palm only), link base (px, py),
        side sign, link length, contact vertex offset from the centre of mass (wx, wy),
        edge to the next vertex and edge to the previous vertex (each x, y).
    cfin : (n_contacts,) int64
        Joint index of the finger each contact touches, -1 for the palm.
    fpar : (n_joints, 3) float64
        Per finger: joint position (bx, by) and ``-link_mass * link_center``.
    gpar : (12,) float64
        External wrench (3), gravity vector (2), unit joint velocity (2), mu, geometric
        slack (``tol.geometry * scene.length_scale``), ``tol.det``, ``tol.rolling`` and
        ``PARALLEL_TOL ** 2``.
    """
    nc, nv = scene.n_contacts, scene.object.n_vertices
    off = scene.object.offsets
    verts = scene.object.vertices
    cpar = np.zeros((nc, 12))
    cfin = np.full(nc, -1, dtype=np.int64)
    for i, c in enumerate(scene.contacts):
        a = c.vertex
        en = verts[(a + 1) % nv] - verts[a]
        ep = verts[(a - 1) % nv] - verts[a]
        if c.link == PALM:
            u = scene.palm.direction
            base, sign, length = scene.palm.start, scene.palm.side_sign, scene.palm.length
            cpar[i, 0:2] = u
        else:
            j = scene.finger_index(c.link)
            f = scene.fingers[j]
            cfin[i] = j
            base, sign, length = f.joint, f.side_sign, f.length
        cpar[i, 2:4] = base
        cpar[i, 4] = sign
        cpar[i, 5] = length
        cpar[i, 6:8] = off[a]
        cpar[i, 8:10] = en
        cpar[i, 10:12] = ep
    fpar = np.array([[f.joint[0], f.joint[1], -f.link_mass * f.link_center] for f in scene.fingers])
    gext = external_wrench(scene)
    gv = scene.gravity.vector
    gpar = np.array(
        [
            gext[0],
            gext[1],
            gext[2],
            gv[0],
            gv[1],
            w[0],
            w[1],
            mu,
            tol.geometry * scene.length_scale,
            tol.det,
            tol.rolling,
            PARALLEL_TOL**2,
        ]
    )
    return cpar, cfin, fpar, gpar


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
    """a . (b x c), summed as mechanics._dot(a, mechanics._cross(b, c))."""
    return (ax * (by * cm - bm * cy) + ay * (bm * cx - bx * cm)) + am * (bx * cy - by * cx)


@_jit
def _quadratic_mu(c0: float, c1: float, c2: float) -> float:
    """mechanics._smallest_positive_root_quadratic for one point."""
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
    """Two guarded Newton steps on v^3 + a v^2 + b v + c, as mechanics._real_cubic_roots."""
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
    """mechanics._smallest_positive_root_cubic for one point (only the branch in use)."""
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

# Rows of the per-thread work array ``ws`` (shape (_N_WORK, 3), one column per contact).
_UX, _UY, _NX, _NY, _A, _B, _D, _LAM = 0, 1, 2, 3, 4, 5, 6, 7
_RX, _RY, _MN, _MT, _DX, _DY, _DM, _CN0 = 8, 9, 10, 11, 12, 13, 14, 15
_K0, _K1, _XI, _SG, _EX, _EY, _EM = 16, 17, 18, 19, 20, 21, 22
_AL0, _AL1, _AL2, _CN, _CT, _TAU = 23, 24, 25, 26, 27, 28
_N_WORK = 29


@_jit_stage
def _frames(cos_t: Any, sin_t: Any, cpar: Any, cfin: Any, gpar: Any, ws: Any) -> Any:
    """kinematics.sheet_geometry, the part both sheets share: link frames, the pose
    equation's coefficients and the two branches of phi.

    Fills rows ux, uy, nx, ny, a, b, d, lam of ``ws``; returns ``(solvable, atan2(B, A),
    acos(C / rho), sxx, syy, sxy, lam2)`` (the last six are 0 where not solvable).
    """
    par_tol2 = gpar[11]
    for i in range(3):
        j = cfin[i]
        if j < 0:
            ws[_UX, i] = cpar[i, 0]
            ws[_UY, i] = cpar[i, 1]
        else:
            ws[_UX, i] = cos_t[j]
            ws[_UY, i] = sin_t[j]
        s = cpar[i, 4]
        ws[_NX, i] = -s * ws[_UY, i]
        ws[_NY, i] = s * ws[_UX, i]
        ws[_A, i] = ws[_NX, i] * cpar[i, 6] + ws[_NY, i] * cpar[i, 7]
        ws[_B, i] = ws[_NY, i] * cpar[i, 6] - ws[_NX, i] * cpar[i, 7]
        ws[_D, i] = ws[_NX, i] * cpar[i, 2] + ws[_NY, i] * cpar[i, 3]
    for i in range(3):
        i1 = (i + 1) % 3
        i2 = (i + 2) % 3
        ws[_LAM, i] = ws[_NX, i1] * ws[_NY, i2] - ws[_NX, i2] * ws[_NY, i1]
    big_a = (ws[_LAM, 0] * ws[_A, 0] + ws[_LAM, 1] * ws[_A, 1]) + ws[_LAM, 2] * ws[_A, 2]
    big_b = (ws[_LAM, 0] * ws[_B, 0] + ws[_LAM, 1] * ws[_B, 1]) + ws[_LAM, 2] * ws[_B, 2]
    big_c = (ws[_LAM, 0] * ws[_D, 0] + ws[_LAM, 1] * ws[_D, 1]) + ws[_LAM, 2] * ws[_D, 2]
    rho2 = big_a * big_a + big_b * big_b
    lam2 = (ws[_LAM, 0] * ws[_LAM, 0] + ws[_LAM, 1] * ws[_LAM, 1]) + ws[_LAM, 2] * ws[_LAM, 2]
    solvable = (rho2 - big_c * big_c >= 0.0) and (lam2 > par_tol2) and (rho2 > 0.0)
    if not solvable:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    ratio = _clip(big_c / math.sqrt(rho2), -1.0, 1.0)
    at = math.atan2(big_b, big_a)
    ac = math.acos(ratio)
    sxx = (ws[_NX, 0] * ws[_NX, 0] + ws[_NX, 1] * ws[_NX, 1]) + ws[_NX, 2] * ws[_NX, 2]
    syy = (ws[_NY, 0] * ws[_NY, 0] + ws[_NY, 1] * ws[_NY, 1]) + ws[_NY, 2] * ws[_NY, 2]
    sxy = (ws[_NX, 0] * ws[_NY, 0] + ws[_NX, 1] * ws[_NY, 1]) + ws[_NX, 2] * ws[_NY, 2]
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
    cpar: Any,
    gpar: Any,
    ws: Any,
) -> Any:
    """The pose on sheet ``sh`` (0: "+", 1: "-"), the C-function checks, det W_n, the dual
    columns of W_n, the frictionless normal forces and the label (kinematics.sheet_geometry
    and the first part of mechanics.analyse_geometry).

    Needs the rows :func:`_frames` fills; fills rx, ry, mn, mt, dx, dy, dm, cn0. Returns
    ``(label, x, y, phi, det)``.
    """
    gx, gy, gm = gpar[0], gpar[1], gpar[2]
    slack, det_tol = gpar[8], gpar[9]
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
    e0 = (ws[_D, 0] - cp * ws[_A, 0]) - sp * ws[_B, 0]
    e1 = (ws[_D, 1] - cp * ws[_A, 1]) - sp * ws[_B, 1]
    e2 = (ws[_D, 2] - cp * ws[_A, 2]) - sp * ws[_B, 2]
    bx = (ws[_NX, 0] * e0 + ws[_NX, 1] * e1) + ws[_NX, 2] * e2
    by = (ws[_NY, 0] * e0 + ws[_NY, 1] * e1) + ws[_NY, 2] * e2
    x = (syy * bx - sxy * by) / lam2
    y = (sxx * by - sxy * bx) / lam2
    geom_bad = False
    for i in range(3):
        wx = cpar[i, 6]
        wy = cpar[i, 7]
        ws[_RX, i] = cp * wx - sp * wy
        ws[_RY, i] = sp * wx + cp * wy
        ws[_MN, i] = ws[_RX, i] * ws[_NY, i] - ws[_RY, i] * ws[_NX, i]
        ws[_MT, i] = ws[_RX, i] * ws[_NX, i] + ws[_RY, i] * ws[_NY, i]
        enx = cpar[i, 8]
        eny = cpar[i, 9]
        epx = cpar[i, 10]
        epy = cpar[i, 11]
        f_next = cp * (ws[_NX, i] * enx + ws[_NY, i] * eny) + sp * (
            ws[_NY, i] * enx - ws[_NX, i] * eny
        )
        f_prev = cp * (ws[_NX, i] * epx + ws[_NY, i] * epy) + sp * (
            ws[_NY, i] * epx - ws[_NX, i] * epy
        )
        extent = ws[_UX, i] * ((x + ws[_RX, i]) - cpar[i, 2]) + ws[_UY, i] * (
            (y + ws[_RY, i]) - cpar[i, 3]
        )
        if f_next < -slack or f_prev < -slack or extent < -slack or extent > cpar[i, 5] + slack:
            geom_bad = True
    det = (ws[_LAM, 0] * ws[_MN, 0] + ws[_LAM, 1] * ws[_MN, 1]) + ws[_LAM, 2] * ws[_MN, 2]

    # --- mechanics: dual columns, frictionless forces, label
    unstable = False
    for i in range(3):
        j = (i + 1) % 3
        m = (i + 2) % 3
        ws[_DX, i] = ws[_NY, j] * ws[_MN, m] - ws[_MN, j] * ws[_NY, m]
        ws[_DY, i] = ws[_MN, j] * ws[_NX, m] - ws[_NX, j] * ws[_MN, m]
        ws[_DM, i] = ws[_NX, j] * ws[_NY, m] - ws[_NY, j] * ws[_NX, m]
        num = (gx * ws[_DX, i] + gy * ws[_DY, i]) + gm * ws[_DM, i]
        ws[_CN0, i] = -num / det
        if ws[_CN0, i] < 0:
            unstable = True
    if geom_bad:
        lab = 1
    elif abs(det) <= det_tol * (
        (math.sqrt(1.0 + ws[_MN, 0] * ws[_MN, 0]) * math.sqrt(1.0 + ws[_MN, 1] * ws[_MN, 1]))
        * math.sqrt(1.0 + ws[_MN, 2] * ws[_MN, 2])
    ):  # the product of W_n's column norms
        lab = 2
    elif unstable:
        lab = 3
    else:
        lab = 4
    return lab, x, y, phi, det


@_jit_stage
def _sliding(x: float, y: float, det: float, cfin: Any, fpar: Any, ws: Any) -> None:
    """The sliding-velocity matrix K (mechanics._sliding_matrix): rows k0, k1 of ``ws``
    are its two columns. Needs the rows :func:`_statics` fills."""
    for i in range(3):
        ws[_K0, i] = 0.0
        ws[_K1, i] = 0.0
    for i in range(3):
        j = cfin[i]
        if j < 0:
            continue
        vx = (x + ws[_RX, i]) - fpar[j, 0]
        vy = (y + ws[_RY, i]) - fpar[j, 1]
        jn = vx * ws[_NY, i] - vy * ws[_NX, i]
        jt = ws[_NX, i] * vx + ws[_NY, i] * vy
        for r in range(3):
            gki = (
                ((-ws[_NY, r]) * ws[_DX, i] + ws[_NX, r] * ws[_DY, i]) + ws[_MT, r] * ws[_DM, i]
            ) / det
            if j == 0:
                ws[_K0, r] += gki * jn
            else:
                ws[_K1, r] += gki * jn
        if j == 0:
            ws[_K0, i] -= jt
        else:
            ws[_K1, i] -= jt


@_jit_stage
def _motion(w0: float, w1: float, gpar: Any, ws: Any) -> Any:
    """xi = K w for the unit direction (w0, w1), its sign pattern (0 where a contact
    rolls) and the velocity margin: fills rows xi, sg; returns ``(rolling, margin_deg)``."""
    roll_tol = gpar[10]
    rolling = False
    low = 0.0  # min_i |xi_i| / |K_i|; asin is monotonic, so asin(min) = min(asin)
    for r in range(3):
        xr = ws[_K0, r] * w0 + ws[_K1, r] * w1
        ws[_XI, r] = xr
        kn = math.sqrt(ws[_K0, r] * ws[_K0, r] + ws[_K1, r] * ws[_K1, r])
        rolls = abs(xr) <= roll_tol * kn
        if rolls:
            rolling = True
            ws[_SG, r] = 0.0
        else:
            ws[_SG, r] = _sign(xr)
        ratio_r = abs(xr) / kn if kn > 0 else 0.0
        low = ratio_r if r == 0 else _minimum(low, ratio_r)
    margin = 0.0 if rolling else math.asin(_clip(low, 0.0, 1.0)) * _RAD2DEG
    return rolling, margin


@_jit_stage
def _friction(
    rolling: bool,
    x: float,
    y: float,
    cos_t: Any,
    sin_t: Any,
    cfin: Any,
    fpar: Any,
    gpar: Any,
    ws: Any,
) -> float:
    """mu_max, then the forces at mu (rows cn, ct) and the joint torques (row tau, first
    two entries) for the sign pattern in row sg; returns mu_max."""
    gvx, gvy = gpar[3], gpar[4]
    mu = gpar[7]
    mgx, mgy, mgm = -gpar[0], -gpar[1], -gpar[2]

    # --- friction polynomials beta(mu) (cubic) and alpha_i(mu) (quadratics)
    for i in range(3):
        ns = -ws[_SG, i]
        ws[_EX, i] = ns * (-ws[_NY, i])
        ws[_EY, i] = ns * ws[_NX, i]
        ws[_EM, i] = ns * ws[_MT, i]
    b0 = _det3(
        ws[_NX, 0],
        ws[_NY, 0],
        ws[_MN, 0],
        ws[_NX, 1],
        ws[_NY, 1],
        ws[_MN, 1],
        ws[_NX, 2],
        ws[_NY, 2],
        ws[_MN, 2],
    )
    b1 = (
        _det3(
            ws[_EX, 0],
            ws[_EY, 0],
            ws[_EM, 0],
            ws[_NX, 1],
            ws[_NY, 1],
            ws[_MN, 1],
            ws[_NX, 2],
            ws[_NY, 2],
            ws[_MN, 2],
        )
        + _det3(
            ws[_NX, 0],
            ws[_NY, 0],
            ws[_MN, 0],
            ws[_EX, 1],
            ws[_EY, 1],
            ws[_EM, 1],
            ws[_NX, 2],
            ws[_NY, 2],
            ws[_MN, 2],
        )
    ) + _det3(
        ws[_NX, 0],
        ws[_NY, 0],
        ws[_MN, 0],
        ws[_NX, 1],
        ws[_NY, 1],
        ws[_MN, 1],
        ws[_EX, 2],
        ws[_EY, 2],
        ws[_EM, 2],
    )
    b2 = (
        _det3(
            ws[_NX, 0],
            ws[_NY, 0],
            ws[_MN, 0],
            ws[_EX, 1],
            ws[_EY, 1],
            ws[_EM, 1],
            ws[_EX, 2],
            ws[_EY, 2],
            ws[_EM, 2],
        )
        + _det3(
            ws[_EX, 0],
            ws[_EY, 0],
            ws[_EM, 0],
            ws[_NX, 1],
            ws[_NY, 1],
            ws[_MN, 1],
            ws[_EX, 2],
            ws[_EY, 2],
            ws[_EM, 2],
        )
    ) + _det3(
        ws[_EX, 0],
        ws[_EY, 0],
        ws[_EM, 0],
        ws[_EX, 1],
        ws[_EY, 1],
        ws[_EM, 1],
        ws[_NX, 2],
        ws[_NY, 2],
        ws[_MN, 2],
    )
    b3 = _det3(
        ws[_EX, 0],
        ws[_EY, 0],
        ws[_EM, 0],
        ws[_EX, 1],
        ws[_EY, 1],
        ws[_EM, 1],
        ws[_EX, 2],
        ws[_EY, 2],
        ws[_EM, 2],
    )
    degenerate = b0 == 0
    for i in range(3):
        j = (i + 1) % 3
        m = (i + 2) % 3
        # cross(w_j, w_m) is the dual column D_i
        ws[_AL0, i] = (mgx * ws[_DX, i] + mgy * ws[_DY, i]) + mgm * ws[_DM, i]
        # cross(e_j, w_m) + cross(w_j, e_m)
        sx = (ws[_EY, j] * ws[_MN, m] - ws[_EM, j] * ws[_NY, m]) + (
            ws[_NY, j] * ws[_EM, m] - ws[_MN, j] * ws[_EY, m]
        )
        sy = (ws[_EM, j] * ws[_NX, m] - ws[_EX, j] * ws[_MN, m]) + (
            ws[_MN, j] * ws[_EX, m] - ws[_NX, j] * ws[_EM, m]
        )
        sm = (ws[_EX, j] * ws[_NY, m] - ws[_EY, j] * ws[_NX, m]) + (
            ws[_NX, j] * ws[_EY, m] - ws[_NY, j] * ws[_EX, m]
        )
        ws[_AL1, i] = (mgx * sx + mgy * sy) + mgm * sm
        # cross(e_j, e_m)
        ws[_AL2, i] = (
            mgx * (ws[_EY, j] * ws[_EM, m] - ws[_EM, j] * ws[_EY, m])
            + mgy * (ws[_EM, j] * ws[_EX, m] - ws[_EX, j] * ws[_EM, m])
        ) + mgm * (ws[_EX, j] * ws[_EY, m] - ws[_EY, j] * ws[_EX, m])
        if ws[_AL0, i] == 0:
            degenerate = True
    mm = _cubic_mu(b0, b1, b2, b3)
    for i in range(3):
        mm = _minimum(mm, _quadratic_mu(ws[_AL0, i], ws[_AL1, i], ws[_AL2, i]))
    if rolling or degenerate:
        mm = 0.0

    # --- forces at mu and joint torques
    if mu == 0.0:
        for i in range(3):
            ws[_CN, i] = ws[_CN0, i]
    else:
        beta = ((b3 * mu + b2) * mu + b1) * mu + b0
        for i in range(3):
            ws[_CN, i] = ((ws[_AL2, i] * mu + ws[_AL1, i]) * mu + ws[_AL0, i]) / beta
    for i in range(3):
        ws[_CT, i] = ((-mu) * ws[_SG, i]) * ws[_CN, i]
    for j in range(2):
        tau = fpar[j, 2] * (cos_t[j] * gvy - sin_t[j] * gvx)
        for i in range(3):
            if cfin[i] == j:
                fx = ws[_CN, i] * ws[_NX, i] - ws[_CT, i] * ws[_NY, i]
                fy = ws[_CN, i] * ws[_NY, i] + ws[_CT, i] * ws[_NX, i]
                vx = (x + ws[_RX, i]) - fpar[j, 0]
                vy = (y + ws[_RY, i]) - fpar[j, 1]
                tau = (tau + vx * fy) - vy * fx
        ws[_TAU, j] = tau
    return mm


@_jit_stage
def _store_no_pose(sh: int, k: int, out: Any) -> None:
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
    for j in range(2):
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
) -> None:
    """Write point ``k`` of sheet ``sh`` of the :data:`FIELDS` arrays (the tuple ``out``):
    the stages' results and the rows cn0, cn, ct, xi, tau of ``ws``."""
    label, pose, det_wn, cn0_out, cn_out, ct_out, xi_out, mu_max, margin_out, tau_out = out
    label[sh, k] = lab
    pose[sh, k, 0] = x
    pose[sh, k, 1] = y
    pose[sh, k, 2] = phi
    det_wn[sh, k] = det
    mu_max[sh, k] = mm
    margin_out[sh, k] = margin
    for i in range(3):
        cn0_out[sh, k, i] = ws[_CN0, i]
        cn_out[sh, k, i] = ws[_CN, i]
        ct_out[sh, k, i] = ws[_CT, i]
        xi_out[sh, k, i] = ws[_XI, i]
    for j in range(2):
        tau_out[sh, k, j] = ws[_TAU, j]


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
    cpar: Any,
    cfin: Any,
    fpar: Any,
    gpar: Any,
    label: Any,
    pose: Any,
    det_wn: Any,
    cn0_out: Any,
    cn_out: Any,
    ct_out: Any,
    xi_out: Any,
    mu_max: Any,
    margin_out: Any,
    tau_out: Any,
) -> None:
    """Fill flat grid points ``start:stop`` of every output array, both sheets.

    Point ``k`` has joint angles ``(theta1[k // n2], theta2[k % n2])``, given by their
    cosines and sines along each grid axis (``cos1 = np.cos(theta1)``, ...). Outputs are
    the :data:`FIELDS` arrays, shaped ``(2, n_points)`` or ``(2, n_points, k)``, of any
    float dtype (``label`` int8); the scene comes from :func:`pack_scene`.
    """
    w0, w1 = gpar[5], gpar[6]
    cos_t = np.empty(2)
    sin_t = np.empty(2)
    ws = np.empty((_N_WORK, 3))
    out = (label, pose, det_wn, cn0_out, cn_out, ct_out, xi_out, mu_max, margin_out, tau_out)
    for k in range(start, stop):
        k1_ = k // n2
        k2_ = k % n2
        cos_t[0] = cos1[k1_]
        sin_t[0] = sin1[k1_]
        cos_t[1] = cos2[k2_]
        sin_t[1] = sin2[k2_]
        solvable, at, ac, sxx, syy, sxy, lam2 = _frames(cos_t, sin_t, cpar, cfin, gpar, ws)
        for sh in range(2):
            if not solvable:
                _store_no_pose(sh, k, out)
                continue
            lab, x, y, phi, det = _statics(sh, at, ac, sxx, syy, sxy, lam2, cpar, gpar, ws)
            _sliding(x, y, det, cfin, fpar, ws)
            rolling, margin = _motion(w0, w1, gpar, ws)
            mm = _friction(rolling, x, y, cos_t, sin_t, cfin, fpar, gpar, ws)
            _store(sh, k, lab, x, y, phi * _RAD2DEG, det, mm, margin, ws, out)


@_jit
def points_chunk(
    start: int,
    stop: int,
    sheet: int,
    cos_t: Any,
    sin_t: Any,
    w: Any,
    cpar: Any,
    cfin: Any,
    fpar: Any,
    gpar: Any,
    label: Any,
    pose: Any,
    det_wn: Any,
    cn0_out: Any,
    cn_out: Any,
    ct_out: Any,
    xi_out: Any,
    mu_max: Any,
    margin_out: Any,
    tau_out: Any,
) -> None:
    """Fill points ``start:stop`` of every output array on one sheet (0: "+", 1: "-"):
    :func:`dexplan.mechanics.analyse` at arbitrary joint angles, each with its own unit
    joint-velocity direction, by the per-point stages :func:`map_chunk` uses.

    ``cos_t``, ``sin_t`` are ``np.cos(theta)``, ``np.sin(theta)`` of the joint angles
    (n, 2), ``w`` the unit directions (n, 2); the scene, mu and tolerances come from
    :func:`pack_scene` (its joint velocity is not used). Outputs are the :data:`FIELDS`
    arrays with a sheet axis of length 1, as :func:`map_chunk`'s: (1, n) or (1, n, k),
    ``pose``'s phi in radians as ``analyse`` gives it.
    """
    ws = np.empty((_N_WORK, 3))
    out = (label, pose, det_wn, cn0_out, cn_out, ct_out, xi_out, mu_max, margin_out, tau_out)
    for k in range(start, stop):
        ct_k = cos_t[k]
        st_k = sin_t[k]
        solvable, at, ac, sxx, syy, sxy, lam2 = _frames(ct_k, st_k, cpar, cfin, gpar, ws)
        if not solvable:
            _store_no_pose(0, k, out)
            continue
        lab, x, y, phi, det = _statics(sheet, at, ac, sxx, syy, sxy, lam2, cpar, gpar, ws)
        _sliding(x, y, det, cfin, fpar, ws)
        rolling, margin = _motion(w[k, 0], w[k, 1], gpar, ws)
        mm = _friction(rolling, x, y, ct_k, st_k, cfin, fpar, gpar, ws)
        _store(0, k, lab, x, y, phi, det, mm, margin, ws, out)


@_jit
def labels_chunk(
    start: int,
    stop: int,
    sheet: int,
    cos_t: Any,
    sin_t: Any,
    cpar: Any,
    cfin: Any,
    gpar: Any,
    label: Any,
) -> None:
    """Labels only (:func:`dexplan.mechanics.grasp_labels`) at points ``start:stop`` on
    one sheet: the first two stages of :func:`points_chunk`, nothing after the label."""
    ws = np.empty((_N_WORK, 3))
    for k in range(start, stop):
        solvable, at, ac, sxx, syy, sxy, lam2 = _frames(cos_t[k], sin_t[k], cpar, cfin, gpar, ws)
        if not solvable:
            label[k] = 1
            continue
        lab, _x, _y, _phi, _det = _statics(sheet, at, ac, sxx, syy, sxy, lam2, cpar, gpar, ws)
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
    cpar: Any,
    cfin: Any,
    fpar: Any,
    gpar: Any,
    mu_max: Any,
    margin_out: Any,
    force_out: Any,
    torque_out: Any,
) -> None:
    """Per point ``start:stop`` and per direction d: mu_max, velocity margin (deg), largest
    normal force and largest absolute joint torque at mu; outputs are (n, m).

    This is the planner's node evaluation (``dexplan.planning._Engine.node_values``) in
    one pass: the geometry and K once per point; the margin and the sign pattern of xi for
    the direction ``raw[d]``; mu_max, forces and torques (which depend on the direction
    only through that pattern) evaluated, as ``analyse`` does for the unit direction
    ``unit[d]``, once per distinct pattern and shared by the later directions with the
    same one (a direction on which a contact rolls is evaluated on its own).
    """
    nan = math.nan
    m = raw.shape[0]
    ws = np.empty((_N_WORK, 3))
    first = np.empty(8, dtype=np.int64)  # direction that first had each sign pattern
    for k in range(start, stop):
        ct_k = cos_t[k]
        st_k = sin_t[k]
        solvable, at, ac, sxx, syy, sxy, lam2 = _frames(ct_k, st_k, cpar, cfin, gpar, ws)
        if not solvable:
            for d in range(m):
                mu_max[k, d] = nan
                margin_out[k, d] = nan
                force_out[k, d] = nan
                torque_out[k, d] = nan
            continue
        _lab, x, y, _phi, det = _statics(sheet, at, ac, sxx, syy, sxy, lam2, cpar, gpar, ws)
        _sliding(x, y, det, cfin, fpar, ws)
        k_finite = True
        for r in range(3):
            kn = math.sqrt(ws[_K0, r] * ws[_K0, r] + ws[_K1, r] * ws[_K1, r])
            if not math.isfinite(kn):
                k_finite = False
        for c in range(8):
            first[c] = -1
        for d in range(m):
            rolling, margin = _motion(raw[d, 0], raw[d, 1], gpar, ws)
            margin_out[k, d] = margin if k_finite else nan
            code = -1
            if not rolling:
                code = 0
                for r in range(3):
                    xr = ws[_XI, r]
                    if not math.isfinite(xr):
                        code = -1
                        break
                    if xr > 0:
                        code += 1 << r
            if code >= 0 and first[code] >= 0:
                f = first[code]
                mu_max[k, d] = mu_max[k, f]
                force_out[k, d] = force_out[k, f]
                torque_out[k, d] = torque_out[k, f]
                continue
            if code >= 0:
                first[code] = d
            rolling_u, _margin_u = _motion(unit[d, 0], unit[d, 1], gpar, ws)
            mu_max[k, d] = _friction(rolling_u, x, y, ct_k, st_k, cfin, fpar, gpar, ws)
            force_out[k, d] = _maximum(_maximum(ws[_CN, 0], ws[_CN, 1]), ws[_CN, 2])
            torque_out[k, d] = _maximum(abs(ws[_TAU, 0]), abs(ws[_TAU, 1]))


# ----------------------------------------------------------------------------
# arbitrary points: Python entry points
# ----------------------------------------------------------------------------

Packed = tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]


def _trig(theta: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
    """np.cos, np.sin of joint angles (..., 2) as (n, 2) arrays (the values the NumPy path
    computes) and n."""
    t = np.ascontiguousarray(theta, dtype=np.float64).reshape(-1, 2)
    return np.cos(t), np.sin(t), t.shape[0]


def analyse_points(
    packed: Packed, theta: NDArray[np.float64], w: NDArray[np.float64], *, sheet: int
) -> dict[str, NDArray[Any]]:
    """:func:`dexplan.mechanics.analyse` at joint angles ``theta`` (n, 2), radians, each with
    its unit joint-velocity direction ``w`` ((n, 2) or (2,)), on sheet 0 ("+") or 1 ("-").

    Returns the :data:`FIELDS` arrays, shape (n,) or (n, k), pose's phi in radians.

    Examples
    --------
    >>> from dexplan.mechanics import DEFAULT_TOLERANCES, unit_joint_velocity
    >>> from dexplan.scene import default_scene
    >>> scene = default_scene()
    >>> w = unit_joint_velocity(scene, None)
    >>> packed = pack_scene(scene, mu=0.0, w=w, tol=DEFAULT_TOLERANCES)
    >>> r = analyse_points(packed, np.radians([[105.0, 75.0]]), w, sheet=0)
    >>> int(r["label"][0]), round(float(r["mu_max"][0]), 4)
    (4, 0.4948)
    """
    cos_t, sin_t, n = _trig(theta)
    ww = np.ascontiguousarray(np.broadcast_to(w, (n, 2)), dtype=np.float64)
    out: dict[str, NDArray[Any]] = {  # with the kernels' sheet axis, of length 1 here
        "label": np.empty((1, n), dtype=np.int8),
        "pose": np.empty((1, n, 3)),
        "det_wn": np.empty((1, n)),
        "frictionless_normal_forces": np.empty((1, n, 3)),
        "normal_forces": np.empty((1, n, 3)),
        "tangential_forces": np.empty((1, n, 3)),
        "xi": np.empty((1, n, 3)),
        "mu_max": np.empty((1, n)),
        "velocity_margin_deg": np.empty((1, n)),
        "joint_torques": np.empty((1, n, 2)),
    }
    points_chunk(0, n, sheet, cos_t, sin_t, ww, *packed, *(out[f] for f in FIELDS))
    return {f: a[0] for f, a in out.items()}


def label_points(packed: Packed, theta: NDArray[np.float64], *, sheet: int) -> NDArray[np.int8]:
    """:func:`dexplan.mechanics.grasp_labels` at joint angles ``theta`` (..., 2), radians, on
    sheet 0 ("+") or 1 ("-"); shape (...)."""
    cos_t, sin_t, n = _trig(theta)
    label = np.empty(n, dtype=np.int8)
    cpar, cfin, _fpar, gpar = packed
    labels_chunk(0, n, sheet, cos_t, sin_t, cpar, cfin, gpar, label)
    return label.reshape(np.shape(theta)[:-1])


def direction_values(
    packed: Packed,
    theta: NDArray[np.float64],
    raw: NDArray[np.float64],
    unit: NDArray[np.float64],
    *,
    sheet: int,
    out: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
    start: int,
    stop: int,
) -> None:
    """:func:`directions_chunk` on points ``start:stop`` of ``theta`` (n, 2), radians, for the
    directions ``raw`` (m, 2) (their unit versions ``unit``): fills rows ``start:stop`` of
    the (n, m) arrays ``out`` = (mu_max, margin (deg), max normal force, max |torque|).
    Releases the GIL."""
    t = theta[start:stop]
    cos_t, sin_t, _n = _trig(t)
    views = tuple(o[start:stop] for o in out)
    directions_chunk(
        0,
        stop - start,
        sheet,
        cos_t,
        sin_t,
        np.ascontiguousarray(raw, dtype=np.float64),
        np.ascontiguousarray(unit, dtype=np.float64),
        *packed,
        *views,
    )
