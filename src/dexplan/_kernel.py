"""Compiled map kernel (numba): :func:`dexplan.maps.compute_maps` with ``backend="compiled"``.

One pass over a chunk of grid points computes, per point and per sheet, exactly what
:func:`dexplan.kinematics.sheet_geometry` followed by
:func:`dexplan.mechanics.analyse_geometry` compute - the same formulas evaluated in the
same order, the same named tolerances, the same NaN / inf rules - without the ~150
temporary arrays of the NumPy path. Results agree to rounding, mostly bit for bit: NumPy's
SIMD acos, atan2, asin, cbrt and power round differently from the C library's (by an ulp),
and the cubic's (p/3)^3 is a product here. That NumPy path stays the reference;
``tests/test_kernel.py`` compares the two field by field.

The scene enters as small arrays (:func:`pack_scene`), so any contact order, finger
order, palm orientation, contact sides, gravity direction or external wrench is handled
by the one compiled function. The kernel is compiled lazily on first use and cached on
disk (``cache=True``); it releases the GIL (``nogil=True``), so the thread pool of
:func:`~dexplan.maps.compute_maps` runs chunks on every core.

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

__all__ = ["FIELDS", "map_chunk", "pack_scene"]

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


# ----------------------------------------------------------------------------
# the kernel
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
    nan = math.nan
    gx, gy, gm = gpar[0], gpar[1], gpar[2]
    gvx, gvy = gpar[3], gpar[4]
    w0, w1 = gpar[5], gpar[6]
    mu = gpar[7]
    slack, det_tol, roll_tol, par_tol2 = gpar[8], gpar[9], gpar[10], gpar[11]
    mgx, mgy, mgm = -gx, -gy, -gm

    cos_t = np.empty(2)
    sin_t = np.empty(2)
    ux = np.empty(3)
    uy = np.empty(3)
    nx = np.empty(3)
    ny = np.empty(3)
    a = np.empty(3)
    b = np.empty(3)
    d = np.empty(3)
    lam = np.empty(3)
    rx = np.empty(3)
    ry = np.empty(3)
    mn = np.empty(3)
    mt = np.empty(3)
    dx = np.empty(3)
    dy = np.empty(3)
    dm = np.empty(3)
    cn0 = np.empty(3)
    k0 = np.empty(3)
    k1 = np.empty(3)
    xi = np.empty(3)
    sg = np.empty(3)
    ex = np.empty(3)
    ey = np.empty(3)
    em = np.empty(3)
    al0 = np.empty(3)
    al1 = np.empty(3)
    al2 = np.empty(3)
    cn = np.empty(3)
    ct = np.empty(3)

    for k in range(start, stop):
        k1_ = k // n2
        k2_ = k % n2
        cos_t[0] = cos1[k1_]
        sin_t[0] = sin1[k1_]
        cos_t[1] = cos2[k2_]
        sin_t[1] = sin2[k2_]

        # --- kinematics.sheet_geometry: frames and the sheet-independent part
        for i in range(3):
            j = cfin[i]
            if j < 0:
                ux[i] = cpar[i, 0]
                uy[i] = cpar[i, 1]
            else:
                ux[i] = cos_t[j]
                uy[i] = sin_t[j]
            s = cpar[i, 4]
            nx[i] = -s * uy[i]
            ny[i] = s * ux[i]
            a[i] = nx[i] * cpar[i, 6] + ny[i] * cpar[i, 7]
            b[i] = ny[i] * cpar[i, 6] - nx[i] * cpar[i, 7]
            d[i] = nx[i] * cpar[i, 2] + ny[i] * cpar[i, 3]
        for i in range(3):
            i1 = (i + 1) % 3
            i2 = (i + 2) % 3
            lam[i] = nx[i1] * ny[i2] - nx[i2] * ny[i1]
        big_a = (lam[0] * a[0] + lam[1] * a[1]) + lam[2] * a[2]
        big_b = (lam[0] * b[0] + lam[1] * b[1]) + lam[2] * b[2]
        big_c = (lam[0] * d[0] + lam[1] * d[1]) + lam[2] * d[2]
        rho2 = big_a * big_a + big_b * big_b
        lam2 = (lam[0] * lam[0] + lam[1] * lam[1]) + lam[2] * lam[2]
        solvable = (rho2 - big_c * big_c >= 0.0) and (lam2 > par_tol2) and (rho2 > 0.0)
        if not solvable:
            for sh in range(2):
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
            continue
        ratio = _clip(big_c / math.sqrt(rho2), -1.0, 1.0)
        at = math.atan2(big_b, big_a)
        ac = math.acos(ratio)
        sxx = (nx[0] * nx[0] + nx[1] * nx[1]) + nx[2] * nx[2]
        syy = (ny[0] * ny[0] + ny[1] * ny[1]) + ny[2] * ny[2]
        sxy = (nx[0] * ny[0] + nx[1] * ny[1]) + nx[2] * ny[2]

        for sh in range(2):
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
            e0 = (d[0] - cp * a[0]) - sp * b[0]
            e1 = (d[1] - cp * a[1]) - sp * b[1]
            e2 = (d[2] - cp * a[2]) - sp * b[2]
            bx = (nx[0] * e0 + nx[1] * e1) + nx[2] * e2
            by = (ny[0] * e0 + ny[1] * e1) + ny[2] * e2
            x = (syy * bx - sxy * by) / lam2
            y = (sxx * by - sxy * bx) / lam2
            geom_bad = False
            for i in range(3):
                wx = cpar[i, 6]
                wy = cpar[i, 7]
                rx[i] = cp * wx - sp * wy
                ry[i] = sp * wx + cp * wy
                mn[i] = rx[i] * ny[i] - ry[i] * nx[i]
                mt[i] = rx[i] * nx[i] + ry[i] * ny[i]
                enx = cpar[i, 8]
                eny = cpar[i, 9]
                epx = cpar[i, 10]
                epy = cpar[i, 11]
                f_next = cp * (nx[i] * enx + ny[i] * eny) + sp * (ny[i] * enx - nx[i] * eny)
                f_prev = cp * (nx[i] * epx + ny[i] * epy) + sp * (ny[i] * epx - nx[i] * epy)
                extent = ux[i] * ((x + rx[i]) - cpar[i, 2]) + uy[i] * ((y + ry[i]) - cpar[i, 3])
                if (
                    f_next < -slack
                    or f_prev < -slack
                    or extent < -slack
                    or extent > cpar[i, 5] + slack
                ):
                    geom_bad = True
            det = (lam[0] * mn[0] + lam[1] * mn[1]) + lam[2] * mn[2]

            # --- mechanics: dual columns, frictionless forces, label
            unstable = False
            for i in range(3):
                j = (i + 1) % 3
                m = (i + 2) % 3
                dx[i] = ny[j] * mn[m] - mn[j] * ny[m]
                dy[i] = mn[j] * nx[m] - nx[j] * mn[m]
                dm[i] = nx[j] * ny[m] - ny[j] * nx[m]
                num = (gx * dx[i] + gy * dy[i]) + gm * dm[i]
                cn0[i] = -num / det
                if cn0[i] < 0:
                    unstable = True
            if geom_bad:
                lab = 1
            elif abs(det) <= det_tol * (
                (math.sqrt(1.0 + mn[0] * mn[0]) * math.sqrt(1.0 + mn[1] * mn[1]))
                * math.sqrt(1.0 + mn[2] * mn[2])
            ):  # the product of W_n's column norms
                lab = 2
            elif unstable:
                lab = 3
            else:
                lab = 4

            # --- sliding matrix K (columns k0, k1), xi, rolling, margin
            for i in range(3):
                k0[i] = 0.0
                k1[i] = 0.0
            for i in range(3):
                j = cfin[i]
                if j < 0:
                    continue
                vx = (x + rx[i]) - fpar[j, 0]
                vy = (y + ry[i]) - fpar[j, 1]
                jn = vx * ny[i] - vy * nx[i]
                jt = nx[i] * vx + ny[i] * vy
                for r in range(3):
                    gki = (((-ny[r]) * dx[i] + nx[r] * dy[i]) + mt[r] * dm[i]) / det
                    if j == 0:
                        k0[r] += gki * jn
                    else:
                        k1[r] += gki * jn
                if j == 0:
                    k0[i] -= jt
                else:
                    k1[i] -= jt
            rolling = False
            low = 0.0  # min_i |xi_i| / |K_i|; asin is monotonic, so asin(min) = min(asin)
            for r in range(3):
                xr = k0[r] * w0 + k1[r] * w1
                xi[r] = xr
                kn = math.sqrt(k0[r] * k0[r] + k1[r] * k1[r])
                rolls = abs(xr) <= roll_tol * kn
                if rolls:
                    rolling = True
                    sg[r] = 0.0
                else:
                    sg[r] = _sign(xr)
                ratio_r = abs(xr) / kn if kn > 0 else 0.0
                low = ratio_r if r == 0 else _minimum(low, ratio_r)
            margin = 0.0 if rolling else math.asin(_clip(low, 0.0, 1.0)) * _RAD2DEG

            # --- friction polynomials beta(mu) (cubic) and alpha_i(mu) (quadratics)
            for i in range(3):
                ns = -sg[i]
                ex[i] = ns * (-ny[i])
                ey[i] = ns * nx[i]
                em[i] = ns * mt[i]
            b0 = _det3(nx[0], ny[0], mn[0], nx[1], ny[1], mn[1], nx[2], ny[2], mn[2])
            b1 = (
                _det3(ex[0], ey[0], em[0], nx[1], ny[1], mn[1], nx[2], ny[2], mn[2])
                + _det3(nx[0], ny[0], mn[0], ex[1], ey[1], em[1], nx[2], ny[2], mn[2])
            ) + _det3(nx[0], ny[0], mn[0], nx[1], ny[1], mn[1], ex[2], ey[2], em[2])
            b2 = (
                _det3(nx[0], ny[0], mn[0], ex[1], ey[1], em[1], ex[2], ey[2], em[2])
                + _det3(ex[0], ey[0], em[0], nx[1], ny[1], mn[1], ex[2], ey[2], em[2])
            ) + _det3(ex[0], ey[0], em[0], ex[1], ey[1], em[1], nx[2], ny[2], mn[2])
            b3 = _det3(ex[0], ey[0], em[0], ex[1], ey[1], em[1], ex[2], ey[2], em[2])
            degenerate = b0 == 0
            for i in range(3):
                j = (i + 1) % 3
                m = (i + 2) % 3
                # cross(w_j, w_m) is the dual column D_i
                al0[i] = (mgx * dx[i] + mgy * dy[i]) + mgm * dm[i]
                # cross(e_j, w_m) + cross(w_j, e_m)
                sx = (ey[j] * mn[m] - em[j] * ny[m]) + (ny[j] * em[m] - mn[j] * ey[m])
                sy = (em[j] * nx[m] - ex[j] * mn[m]) + (mn[j] * ex[m] - nx[j] * em[m])
                sm = (ex[j] * ny[m] - ey[j] * nx[m]) + (nx[j] * ey[m] - ny[j] * ex[m])
                al1[i] = (mgx * sx + mgy * sy) + mgm * sm
                # cross(e_j, e_m)
                al2[i] = (
                    mgx * (ey[j] * em[m] - em[j] * ey[m]) + mgy * (em[j] * ex[m] - ex[j] * em[m])
                ) + mgm * (ex[j] * ey[m] - ey[j] * ex[m])
                if al0[i] == 0:
                    degenerate = True
            mm = _cubic_mu(b0, b1, b2, b3)
            for i in range(3):
                mm = _minimum(mm, _quadratic_mu(al0[i], al1[i], al2[i]))
            if rolling or degenerate:
                mm = 0.0

            # --- forces at mu and joint torques
            if mu == 0.0:
                for i in range(3):
                    cn[i] = cn0[i]
            else:
                beta = ((b3 * mu + b2) * mu + b1) * mu + b0
                for i in range(3):
                    cn[i] = ((al2[i] * mu + al1[i]) * mu + al0[i]) / beta
            for i in range(3):
                ct[i] = ((-mu) * sg[i]) * cn[i]
            for j in range(2):
                tau = fpar[j, 2] * (cos_t[j] * gvy - sin_t[j] * gvx)
                for i in range(3):
                    if cfin[i] == j:
                        fx = cn[i] * nx[i] - ct[i] * ny[i]
                        fy = cn[i] * ny[i] + ct[i] * nx[i]
                        vx = (x + rx[i]) - fpar[j, 0]
                        vy = (y + ry[i]) - fpar[j, 1]
                        tau = (tau + vx * fy) - vy * fx
                tau_out[sh, k, j] = tau

            label[sh, k] = lab
            pose[sh, k, 0] = x
            pose[sh, k, 1] = y
            pose[sh, k, 2] = phi * _RAD2DEG
            det_wn[sh, k] = det
            mu_max[sh, k] = mm
            margin_out[sh, k] = margin
            for i in range(3):
                cn0_out[sh, k, i] = cn0[i]
                cn_out[sh, k, i] = cn[i]
                ct_out[sh, k, i] = ct[i]
                xi_out[sh, k, i] = xi[i]
