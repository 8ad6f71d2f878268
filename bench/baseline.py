"""The baseline of the benchmark: the maps computed one point at a time, as a researcher
would first write them.

A Python loop over the grid; per point and sheet, the pose from ``scipy.optimize.fsolve``
started at a fixed initial guess (one guess per sheet; a solution on the wrong sheet, by
the sign of det W_n, counts as "no pose on this sheet"); NumPy for W_n, W_t, the
frictionless forces (``np.linalg.solve``), the sliding-velocity matrix, the margin, the
forces and torques at mu; mu_max from the coefficients of beta(mu) and alpha_i(mu)
(fitted exactly through 4 and 3 samples of the determinants) and ``np.roots``.

It computes every quantity of the map command on both sheets, like
:func:`dexplan.maps.compute_maps`; :func:`run` also reports how often its labels agree
with dexplan's (fsolve from a fixed guess misses or mixes up sheets near the fold).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from scipy.optimize import fsolve

from dexplan.maps import compute_maps
from dexplan.model import PALM, Scene, default_scene

#: Fixed initial guesses (x, y, phi) for the two sheets: the object above the palm,
#: turned a little one way or the other.
GUESS = {"+": np.array([0.0, 1.5, -0.3]), "-": np.array([0.0, 1.5, 0.3])}


def _frames(scene: Scene, theta: np.ndarray) -> list[dict[str, Any]]:
    out = []
    for c in scene.contacts:
        if c.link == PALM:
            p, u = scene.palm.start, scene.palm.direction
            side, length, j = scene.palm.side, scene.palm.length, None
        else:
            j = scene.finger_index(c.link)
            f = scene.fingers[j]
            p, u = f.joint, np.array([math.cos(theta[j]), math.sin(theta[j])])
            side, length = f.side, f.length
        n = np.array([-u[1], u[0]]) if side == "left" else np.array([u[1], -u[0]])
        out.append({"p": p, "u": u, "n": n, "t": np.array([-n[1], n[0]]), "L": length, "j": j})
    return out


def _world(scene: Scene, q: np.ndarray) -> np.ndarray:
    c, s = math.cos(q[2]), math.sin(q[2])
    rot = np.array([[c, -s], [s, c]])
    return q[:2] + (scene.object.vertices - scene.object.center_of_mass) @ rot.T


def _residual(q: np.ndarray, scene: Scene, frames: list[dict[str, Any]]) -> np.ndarray:
    v = _world(scene, q)
    return np.array(
        [fr["n"] @ (v[c.vertex] - fr["p"]) for c, fr in zip(scene.contacts, frames, strict=True)]
    )


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _smallest_positive_root(coeffs: np.ndarray) -> float:
    roots = np.roots(coeffs)
    real = roots[np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots))].real
    pos = real[real > 0]
    return float(pos.min()) if pos.size else math.inf


def point(
    scene: Scene, theta: np.ndarray, sheet: str, *, mu: float, w: np.ndarray
) -> dict[str, Any]:
    """Every quantity of the map command at one configuration on one sheet."""
    nan3 = np.full(3, np.nan)
    none = {
        "label": 1,
        "pose": nan3,
        "det_wn": np.nan,
        "cn0": nan3,
        "cn": nan3,
        "ct": nan3,
        "xi": nan3,
        "mu_max": np.nan,
        "margin": np.nan,
        "tau": np.full(2, np.nan),
    }
    frames = _frames(scene, theta)
    q, _info, ier, _msg = fsolve(
        _residual, GUESS[sheet], args=(scene, frames), full_output=True, xtol=1e-12
    )
    if ier != 1 or np.abs(_residual(q, scene, frames)).max() > 1e-9:
        return none
    q[2] = (q[2] + math.pi) % (2 * math.pi) - math.pi
    v = _world(scene, q)
    nv = scene.object.n_vertices
    wn = np.zeros((3, 3))
    wt = np.zeros((3, 3))
    geom_ok = True
    slack = 1e-12 * scene.length_scale
    for i, (c, fr) in enumerate(zip(scene.contacts, frames, strict=True)):
        r = v[c.vertex] - q[:2]
        wn[:, i] = [fr["n"][0], fr["n"][1], _cross(r, fr["n"])]
        wt[:, i] = [fr["t"][0], fr["t"][1], _cross(r, fr["t"])]
        f2 = fr["n"] @ (v[(c.vertex + 1) % nv] - v[c.vertex])
        f3 = fr["n"] @ (v[(c.vertex - 1) % nv] - v[c.vertex])
        ext = fr["u"] @ (v[c.vertex] - fr["p"])
        geom_ok &= bool(f2 >= -slack and f3 >= -slack and -slack <= ext <= fr["L"] + slack)
    det = float(np.linalg.det(wn))
    if (det > 0) != (sheet == "+"):
        return none  # fsolve found the other sheet's pose
    gext = np.array([*(scene.object.mass * scene.gravity.vector), 0.0])
    gext = gext + scene.object.external_wrench
    cn0 = np.linalg.solve(wn, -gext)
    if not geom_ok:
        label = 1
    elif abs(det) <= 1e-9 * np.prod(np.linalg.norm(wn, axis=0)):
        label = 2
    elif (cn0 < 0).any():
        label = 3
    else:
        label = 4
    # sliding velocities xi = K w, K = W_t^T W_n^{-T} J_n - J_t
    jn = np.zeros((3, 2))
    jt = np.zeros((3, 2))
    for i, (c, fr) in enumerate(zip(scene.contacts, frames, strict=True)):
        if fr["j"] is None:
            continue
        rel = v[c.vertex] - scene.fingers[fr["j"]].joint
        jrel = np.array([-rel[1], rel[0]])
        jn[i, fr["j"]] = fr["n"] @ jrel
        jt[i, fr["j"]] = fr["t"] @ jrel
    k = wt.T @ np.linalg.solve(wn.T, jn) - jt
    xi = k @ w
    kn = np.linalg.norm(k, axis=1)
    rolling = bool((np.abs(xi) <= 1e-12 * kn).any())
    margin = 0.0 if rolling else float(np.degrees(np.arcsin(np.abs(xi) / kn)).min())
    # mu_max: sign changes of beta(mu) = det(W_n - mu W_t Xi) and of alpha_i(mu)
    sxi = np.sign(xi)
    m_of = [wn - m * wt @ np.diag(sxi) for m in (0.0, 1.0, 2.0, 3.0)]
    beta = np.polyfit([0.0, 1.0, 2.0, 3.0], [np.linalg.det(m) for m in m_of], 3)
    mu_max = _smallest_positive_root(beta)
    for i in range(3):
        vals = []
        for m in m_of[:3]:
            mi = m.copy()
            mi[:, i] = -gext
            vals.append(np.linalg.det(mi))
        mu_max = min(mu_max, _smallest_positive_root(np.polyfit([0.0, 1.0, 2.0], vals, 2)))
    if rolling:
        mu_max = 0.0
    # forces and torques at mu (all contacts sliding, friction opposing xi)
    cn = np.linalg.solve(wn - mu * wt @ np.diag(sxi), -gext)
    ct = -mu * sxi * cn
    tau = np.zeros(2)
    for j, f in enumerate(scene.fingers):
        u = np.array([math.cos(theta[j]), math.sin(theta[j])])
        tau[j] = -f.link_mass * f.link_center * _cross(u, scene.gravity.vector)
    for i, (c, fr) in enumerate(zip(scene.contacts, frames, strict=True)):
        if fr["j"] is not None:
            force = cn[i] * fr["n"] + ct[i] * fr["t"]
            tau[fr["j"]] += _cross(v[c.vertex] - scene.fingers[fr["j"]].joint, force)
    return {
        "label": label,
        "pose": np.array([q[0], q[1], math.degrees(q[2])]),
        "det_wn": det,
        "cn0": cn0,
        "cn": cn,
        "ct": ct,
        "xi": xi,
        "mu_max": mu_max,
        "margin": margin,
        "tau": tau,
    }


def baseline_maps(scene: Scene, grid: int, *, mu: float = 0.0) -> dict[str, np.ndarray]:
    """Labels (both sheets) of the baseline over the scene's window; all else computed too."""
    a = scene.window
    t1 = np.radians(np.linspace(a.theta1[0], a.theta1[1], grid))
    t2 = np.radians(np.linspace(a.theta2[0], a.theta2[1], grid))
    w = np.asarray(a.nominal_joint_velocity, dtype=float)
    w = w / np.linalg.norm(w)
    labels = {s: np.zeros((grid, grid), dtype=np.int8) for s in "+-"}
    for i in range(grid):
        for j in range(grid):
            th = np.array([t1[i], t2[j]])
            for s in "+-":
                labels[s][i, j] = point(scene, th, s, mu=mu, w=w)["label"]
    return labels


def run(grid: int = 60, repeats: int = 1) -> dict[str, Any]:
    """Time the baseline on the default scene; compare its labels with dexplan's."""
    scene = default_scene()
    times = []
    labels: dict[str, np.ndarray] = {}
    for _ in range(max(repeats, 1)):
        t0 = time.perf_counter()
        labels = baseline_maps(scene, grid)
        times.append(time.perf_counter() - t0)
    ref = compute_maps(scene, grid=grid, backend="numpy")
    agree = np.mean(np.concatenate([(labels[s] == ref.sheets[s].label).ravel() for s in "+-"]))
    valid_ref = sum(int(ref.sheets[s].valid.sum()) for s in "+-")
    valid_agree = sum(int(((labels[s] == 4) & ref.sheets[s].valid).sum()) for s in "+-")
    med = float(np.median(times))
    return {
        "grid": grid,
        "points": grid * grid,
        "runs_s": times,
        "median_s": med,
        "us_per_point": med / (grid * grid) * 1e6,
        "label_agreement": float(agree),
        "valid_cells_found": f"{valid_agree}/{valid_ref}",
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2))
