"""Compiled kernel (numba) of the contact-mode masks: :func:`dexplan.mechanics.modes.mode_masks`
one point at a time in registers.

The NumPy function is the reference; ``tests/test_modes.py`` checks that both give the
same masks and the same flagged points. Imported only when the compiled mode map runs.
"""

from __future__ import annotations

import importlib
import math
from typing import Any, Final

import numpy as np

__all__ = ["NUMBA_AVAILABLE", "masks_chunk"]

_numba: Any = None
try:
    _numba = importlib.import_module("numba")
except ImportError:  # pragma: no cover - numba is a core dependency
    _numba = None
NUMBA_AVAILABLE: Final = _numba is not None


def _jit(f: Any) -> Any:
    if _numba is None:  # pragma: no cover
        return f
    return _numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")(f)


def _jit_kernel(f: Any) -> Any:
    if _numba is None:  # pragma: no cover
        return f
    return _numba.njit(cache=True, nogil=True, error_model="numpy")(f)


@_jit
def _cross(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> Any:
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@_jit
def _dot(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> float:
    return a0 * b0 + a1 * b1 + a2 * b2


@_jit
def _solve3(c: Any, g0: float, g1: float, g2: float, dettol: float) -> Any:
    """x with x0 c0 + x1 c1 + x2 c2 = -g (Cramer, as the reference), and regularity."""
    c0, c1, c2 = c[0], c[1], c[2]
    x12 = _cross(c1[0], c1[1], c1[2], c2[0], c2[1], c2[2])
    det = _dot(c0[0], c0[1], c0[2], x12[0], x12[1], x12[2])
    norm = math.sqrt(
        _dot(c0[0], c0[1], c0[2], c0[0], c0[1], c0[2])
        * _dot(c1[0], c1[1], c1[2], c1[0], c1[1], c1[2])
        * _dot(c2[0], c2[1], c2[2], c2[0], c2[1], c2[2])
    )
    regular = abs(det) > dettol * norm
    safe = det if regular else 1.0
    m0, m1, m2 = -g0, -g1, -g2
    x0 = _dot(m0, m1, m2, x12[0], x12[1], x12[2]) / safe
    y = _cross(m0, m1, m2, c2[0], c2[1], c2[2])
    x1 = _dot(c0[0], c0[1], c0[2], y[0], y[1], y[2]) / safe
    z = _cross(c1[0], c1[1], c1[2], m0, m1, m2)
    x2 = _dot(c0[0], c0[1], c0[2], z[0], z[1], z[2]) / safe
    return x0, x1, x2, regular


@_jit
def _in_span2(a: Any, b: Any, g0: float, g1: float, g2: float, gnorm: float, ftol: float) -> bool:
    n = _cross(a[0], a[1], a[2], b[0], b[1], b[2])
    nn = math.sqrt(_dot(n[0], n[1], n[2], n[0], n[1], n[2]))
    return abs(_dot(n[0], n[1], n[2], g0, g1, g2)) <= ftol * max(nn, 1e-300) * gnorm


@_jit
def _interval(lo: float, hi: float, ok: bool, c0: float, c1: float, ktol: float) -> Any:
    """Intersect (lo, hi) with {z: c0 + c1 z > 0} (as the reference's _kin_free)."""
    if c1 > ktol:
        lo = max(lo, -c0 / c1)
    elif c1 < -ktol:
        hi = min(hi, -c0 / c1)
    else:
        ok = ok and c0 > ktol
    return lo, hi, ok


@_jit_kernel
def masks_chunk(
    wn: Any,
    wt: Any,
    jn: Any,
    jt: Any,
    solvable: Any,
    w: Any,
    g: Any,
    mu: Any,
    tols: Any,
    masks: Any,
    flags: Any,
) -> None:
    """Mode masks and reference flags of points ``0 .. len(solvable)``.

    ``wn``, ``wt``: (n, 3, 3) scaled W_n, W_t (columns = contacts); ``jn``, ``jt``:
    (n, 3, n_joints) scaled hand Jacobians; ``w`` unit joint velocity; ``g`` scaled load;
    ``mu`` (3,); ``tols`` = (KINEMATIC_TOL, FORCE_TOL, DET_TOL, ROLLING_TOL).
    """
    ktol, ftol, dettol, rolltol = tols[0], tols[1], tols[2], tols[3]
    g0, g1, g2 = g[0], g[1], g[2]
    gnorm = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
    nj = jn.shape[2]
    for p in range(solvable.shape[0]):
        masks[p] = 0
        flags[p] = False
        if not solvable[p]:
            continue
        flag = False
        mask = np.uint64(0)
        wnc = (
            (wn[p, 0, 0], wn[p, 1, 0], wn[p, 2, 0]),
            (wn[p, 0, 1], wn[p, 1, 1], wn[p, 2, 1]),
            (wn[p, 0, 2], wn[p, 1, 2], wn[p, 2, 2]),
        )
        wtc = (
            (wt[p, 0, 0], wt[p, 1, 0], wt[p, 2, 0]),
            (wt[p, 0, 1], wt[p, 1, 1], wt[p, 2, 1]),
            (wt[p, 0, 2], wt[p, 1, 2], wt[p, 2, 2]),
        )
        bn0 = bn1 = bn2 = 0.0
        bt0 = bt1 = bt2 = 0.0
        for j in range(nj):
            bn0 += jn[p, 0, j] * w[j]
            bn1 += jn[p, 1, j] * w[j]
            bn2 += jn[p, 2, j] * w[j]
            bt0 += jt[p, 0, j] * w[j]
            bt1 += jt[p, 1, j] * w[j]
            bt2 += jt[p, 2, j] * w[j]
        bn = (bn0, bn1, bn2)
        bt = (bt0, bt1, bt2)
        a, b, c = wnc[0], wnc[1], wnc[2]
        d0 = _cross(b[0], b[1], b[2], c[0], c[1], c[2])
        d1 = _cross(c[0], c[1], c[2], a[0], a[1], a[2])
        d2 = _cross(a[0], a[1], a[2], b[0], b[1], b[2])
        det = _dot(a[0], a[1], a[2], d0[0], d0[1], d0[2])
        # --- all maintained: q = W_n^{-T} b_n, xi = W_t^T q - b_t, |K_i| for the rolling test
        q0 = (bn0 * d0[0] + bn1 * d1[0] + bn2 * d2[0]) / det
        q1 = (bn0 * d0[1] + bn1 * d1[1] + bn2 * d2[1]) / det
        q2 = (bn0 * d0[2] + bn1 * d1[2] + bn2 * d2[2]) / det
        any_roll = False
        sg = [1.0, 1.0, 1.0]
        for i in range(3):
            ti = wtc[i]
            xi = _dot(ti[0], ti[1], ti[2], q0, q1, q2) - bt[i]
            kn2 = 0.0
            for j in range(nj):
                e0 = (jn[p, 0, j] * d0[0] + jn[p, 1, j] * d1[0] + jn[p, 2, j] * d2[0]) / det
                e1 = (jn[p, 0, j] * d0[1] + jn[p, 1, j] * d1[1] + jn[p, 2, j] * d2[1]) / det
                e2 = (jn[p, 0, j] * d0[2] + jn[p, 1, j] * d1[2] + jn[p, 2, j] * d2[2]) / det
                kij = _dot(ti[0], ti[1], ti[2], e0, e1, e2) - jt[p, i, j]
                kn2 += kij * kij
            if abs(xi) <= rolltol * math.sqrt(kn2):
                any_roll = True
            sg[i] = 1.0 if xi > 0 else -1.0
        if any_roll:
            flag = True
        else:
            cols = (
                (
                    wnc[0][0] - mu[0] * sg[0] * wtc[0][0],
                    wnc[0][1] - mu[0] * sg[0] * wtc[0][1],
                    wnc[0][2] - mu[0] * sg[0] * wtc[0][2],
                ),
                (
                    wnc[1][0] - mu[1] * sg[1] * wtc[1][0],
                    wnc[1][1] - mu[1] * sg[1] * wtc[1][1],
                    wnc[1][2] - mu[1] * sg[1] * wtc[1][2],
                ),
                (
                    wnc[2][0] - mu[2] * sg[2] * wtc[2][0],
                    wnc[2][1] - mu[2] * sg[2] * wtc[2][1],
                    wnc[2][2] - mu[2] * sg[2] * wtc[2][2],
                ),
            )
            x0, x1, x2, reg = _solve3(cols, g0, g1, g2, dettol)
            if reg and x0 >= -ftol and x1 >= -ftol and x2 >= -ftol:
                idx = 0
                for i in range(3):
                    idx += (0 if sg[i] > 0 else 1) << (2 * i)
                mask |= np.uint64(1) << np.uint64(idx)
        # --- one contact (k) separates, i and j maintained: q = qp + z uh
        for k in range(3):
            i = (k + 1) % 3
            j = (k + 2) % 3
            a, b = wnc[i], wnc[j]
            u = _cross(a[0], a[1], a[2], b[0], b[1], b[2])
            uu = _dot(u[0], u[1], u[2], u[0], u[1], u[2])
            aa = _dot(a[0], a[1], a[2], a[0], a[1], a[2])
            bb = _dot(b[0], b[1], b[2], b[0], b[1], b[2])
            if uu <= dettol * dettol * aa * bb:
                flag = True
                continue
            bu = _cross(b[0], b[1], b[2], u[0], u[1], u[2])
            ua = _cross(u[0], u[1], u[2], a[0], a[1], a[2])
            qp0 = (bn[i] * bu[0] + bn[j] * ua[0]) / uu
            qp1 = (bn[i] * bu[1] + bn[j] * ua[1]) / uu
            qp2 = (bn[i] * bu[2] + bn[j] * ua[2]) / uu
            un = math.sqrt(uu)
            uh0, uh1, uh2 = u[0] / un, u[1] / un, u[2] / un
            wk = wnc[k]
            sep0 = _dot(wk[0], wk[1], wk[2], qp0, qp1, qp2) - bn[k]
            sep1 = _dot(wk[0], wk[1], wk[2], uh0, uh1, uh2)
            ti, tj = wtc[i], wtc[j]
            xi0_i = _dot(ti[0], ti[1], ti[2], qp0, qp1, qp2) - bt[i]
            xi1_i = _dot(ti[0], ti[1], ti[2], uh0, uh1, uh2)
            xi0_j = _dot(tj[0], tj[1], tj[2], qp0, qp1, qp2) - bt[j]
            xi1_j = _dot(tj[0], tj[1], tj[2], uh0, uh1, uh2)
            for di in range(3):
                for dj in range(3):
                    idx = (di << (2 * i)) + (dj << (2 * j)) + (3 << (2 * k))
                    if di != 2 and dj != 2:
                        si = 1.0 if di == 0 else -1.0
                        sj = 1.0 if dj == 0 else -1.0
                        ci = (
                            a[0] - mu[i] * si * ti[0],
                            a[1] - mu[i] * si * ti[1],
                            a[2] - mu[i] * si * ti[2],
                        )
                        cj = (
                            b[0] - mu[j] * sj * tj[0],
                            b[1] - mu[j] * sj * tj[1],
                            b[2] - mu[j] * sj * tj[2],
                        )
                        if _in_span2(ci, cj, g0, g1, g2, gnorm, ftol):
                            lo, hi, ok = -np.inf, np.inf, True
                            lo, hi, ok = _interval(lo, hi, ok, sep0, sep1, ktol)
                            lo, hi, ok = _interval(lo, hi, ok, si * xi0_i, si * xi1_i, ktol)
                            lo, hi, ok = _interval(lo, hi, ok, sj * xi0_j, sj * xi1_j, ktol)
                            if ok and hi > lo:
                                flag = True
                        continue
                    if di == 2 and dj == 2:
                        zi = -xi0_i / (xi1_i if abs(xi1_i) > 0 else 1.0)
                        if abs(xi0_j + xi1_j * zi) <= ktol * (1.0 + abs(xi0_j)):
                            flag = True
                        continue
                    if di == 2:
                        s_c, o = i, j
                        x0s, x1s, x0o, x1o, do = xi0_i, xi1_i, xi0_j, xi1_j, dj
                    else:
                        s_c, o = j, i
                        x0s, x1s, x0o, x1o, do = xi0_j, xi1_j, xi0_i, xi1_i, di
                    if abs(x1s) <= ktol:
                        flag = True
                        continue
                    z = -x0s / x1s
                    so = 1.0 if do == 0 else -1.0
                    if not (sep0 + sep1 * z > ktol and so * (x0o + x1o * z) > ktol):
                        continue
                    wo, to = wnc[o], wtc[o]
                    co = (
                        wo[0] - mu[o] * so * to[0],
                        wo[1] - mu[o] * so * to[1],
                        wo[2] - mu[o] * so * to[2],
                    )
                    x0, x1, x2, reg = _solve3((wnc[s_c], wtc[s_c], co), g0, g1, g2, dettol)
                    if not reg:
                        flag = True
                        continue
                    if x0 >= -ftol and x2 >= -ftol and abs(x1) <= mu[s_c] * x0 + ftol:
                        mask |= np.uint64(1) << np.uint64(idx)
        # --- one or no maintained contact: forces span at most the plane of W_n,i, W_t,i
        for i in range(3):
            if _in_span2(wnc[i], wtc[i], g0, g1, g2, gnorm, ftol):
                flag = True
        masks[p] = mask
        flags[p] = flag
