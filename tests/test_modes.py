"""Contact modes (issue 12): the worked example, self-consistency of every reported mode on
random scenes, a brute-force LP reference, the compiled kernel against NumPy, rigid-motion
invariance, mu_max against the all-sliding mode, the CLI, and what follows mu_max.

The checks recompute relative velocities and force balances here, from the sheet geometry
(``sheet_geometry``) and the hand's ``point_jacobian``, never through
``dexplan.mechanics.modes`` internals. The reference LP (:func:`ref_margin`) decides each of
the 4^3 modes with one scipy LP over twist and forces together and shares no code with
``modes.py``.
"""

from __future__ import annotations

import itertools
import json
import math
import tomllib
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.optimize import linprog

from conftest import cli_usage_error
from dexplan.cli import main
from dexplan.maps import grid_axes
from dexplan.maps.modes import compute_mode_map
from dexplan.mechanics import (
    UNSTABLE,
    VALID,
    analyse,
    as_friction,
    external_wrench,
    frictionless_normal_forces,
    grasp_labels,
    normal_wrench_matrix,
    sheet_geometry,
    sliding_velocity_matrix,
    tangential_wrench_matrix,
    unit_joint_velocity,
)
from dexplan.mechanics.modes import (
    ABOVE_MU_MAX,
    AMBIGUOUS,
    JAM,
    ContactMode,
    consistent_codes,
    contact_modes,
    mode_code,
    mode_index,
    mode_inputs,
    mode_values,
    mu_max_cause,
)
from dexplan.model import DEFAULT_SCENE_TOML, Scene, scene_from_dict
from strategies import near_default_scenes, rot, scenes

Array = NDArray[np.float64]

#: every mode code, contact 1 first ("+-0x" per contact)
CODES = tuple("".join(p) for p in itertools.product("+-0x", repeat=3))
WORKED = np.radians([105.0, 75.0])
HYPO = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)

#: the reference decides "consistent" when its margin exceeds DECIDE; a margin within NEAR of
#: zero is a boundary point, where the library's tolerances may decide either way
DECIDE = 1e-9
NEAR = 1e-6


def codes_of(mask: int) -> set[str]:
    return {mode_code(i) for i in range(64) if int(mask) >> i & 1}


# ----------------------------------------------------------------------------
# the reference: W_n, W_t, J_n, J_t rebuilt from the sheet geometry, one LP per mode
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Ref:
    """The mode data at one configuration, in scene units: W_n, W_t (3, 3), the hand's
    normal and tangential contact velocities b_n = J_n w, b_t = J_t w (3,), g_ext, L."""

    wn: Array
    wt: Array
    jn: Array
    jt: Array
    bn: Array
    bt: Array
    gext: Array
    length: float

    @property
    def load(self) -> float:
        return float(np.linalg.norm(self.gext * [1.0, 1.0, 1.0 / self.length]))


def ref_data(scene: Scene, theta: Array, w: Array, sheet: str) -> Ref | None:
    """docs/mechanics.md sections 5 and 7, from the sheet's normals and contact points:
    W_n[:, i] = (n_i ; r_i x n_i), W_t[:, i] = (t_i ; r_i x t_i) with t = J n, and the
    hand's point velocity v = point_jacobian per joint, J_n = n . v, J_t = t . v."""
    g = sheet_geometry(scene, np.asarray(theta, dtype=float), sheet=sheet)
    if not bool(g.solvable):
        return None
    k, nj = scene.n_contacts, scene.n_joints
    wn, wt = np.zeros((3, k)), np.zeros((3, k))
    jn, jt = np.zeros((k, nj)), np.zeros((k, nj))
    centre = np.array([float(g.x), float(g.y)])
    for i, contact in enumerate(scene.contacts):
        n = np.array([float(g.nx[i]), float(g.ny[i])])
        t = np.array([-n[1], n[0]])
        r = np.array([float(g.rx[i]), float(g.ry[i])])
        wn[:, i] = [n[0], n[1], r[0] * n[1] - r[1] * n[0]]
        wt[:, i] = [t[0], t[1], r[0] * t[1] - r[1] * t[0]]
        c = centre + r
        for j, vx, vy in scene.hand.point_jacobian(contact.link, np.array(c[0]), np.array(c[1])):
            v = np.array([float(vx), float(vy)])
            jn[i, j], jt[i, j] = n @ v, t @ v
    return Ref(wn, wt, jn, jt, jn @ w, jt @ w, external_wrench(scene), scene.length_scale)


def ref_margin(ref: Ref, code: str, mu: Array) -> float | None:
    """One LP over (q_dot (3), c_n (3), c_t (3), t): maximise t in [-1, 1] subject to

    * maintained: W_n,i . q - b_n,i = 0 and c_n,i >= t;
    * sticking: W_t,i . q - b_t,i = 0 and |c_t,i| <= mu_i c_n,i - t (c_t,i = 0 if mu_i = 0);
    * sliding with sign s: s (W_t,i . q - b_t,i) >= t and c_t,i = -mu_i s c_n,i;
    * separating: W_n,i . q - b_n,i >= t and c_n,i = c_t,i = 0;
    * W_n c_n + W_t c_t + g_ext = 0.

    Lengths in units of the scene's length scale, forces in units of the load. Returns the
    optimal t (the mode's robustness: > 0 consistent, < 0 not, ~0 on a boundary), or None
    when the equalities alone (or with t = -1) are infeasible (a value below -1e-4 may be
    an upper bound of t rather than its optimum: the verdict is the same).
    """
    sc = np.array([1.0, 1.0, 1.0 / ref.length])
    wn, wt = ref.wn * sc[:, None], ref.wt * sc[:, None]
    bn, bt = ref.bn / ref.length, ref.bt / ref.length
    gl = ref.gext * sc / ref.load
    k = len(code)
    nv = 3 + 2 * k + 1
    tv = nv - 1
    aeq: list[Array] = []
    beq: list[float] = []
    aub: list[Array] = []
    bub: list[float] = []

    def row() -> Array:
        return np.zeros(nv)

    for i, ch in enumerate(code):
        cn, ct = 3 + i, 3 + k + i
        if ch == "x":
            a = row()
            a[:3], a[tv] = -wn[:, i], 1.0
            aub.append(a)
            bub.append(-bn[i])
            for var in (cn, ct):
                a = row()
                a[var] = 1.0
                aeq.append(a)
                beq.append(0.0)
            continue
        a = row()
        a[:3] = wn[:, i]
        aeq.append(a)
        beq.append(bn[i])
        a = row()
        a[cn], a[tv] = -1.0, 1.0
        aub.append(a)
        bub.append(0.0)
        if ch == "0":
            a = row()
            a[:3] = wt[:, i]
            aeq.append(a)
            beq.append(bt[i])
            if mu[i] > 0:
                for s in (1.0, -1.0):
                    a = row()
                    a[ct], a[cn], a[tv] = s, -mu[i], 1.0
                    aub.append(a)
                    bub.append(0.0)
            else:
                a = row()
                a[ct] = 1.0
                aeq.append(a)
                beq.append(0.0)
        else:
            s = 1.0 if ch == "+" else -1.0
            a = row()
            a[:3], a[tv] = -s * wt[:, i], 1.0
            aub.append(a)
            bub.append(-s * bt[i])
            a = row()
            a[ct], a[cn] = 1.0, mu[i] * s
            aeq.append(a)
            beq.append(0.0)
    for r in range(3):
        a = row()
        a[3 : 3 + k], a[3 + k : 3 + 2 * k] = wn[r], wt[r]
        aeq.append(a)
        beq.append(-gl[r])
    a_eq, b_eq = np.array(aeq), np.array(beq)
    a_ub, b_ub = np.array(aub), np.array(bub)
    # Shortcuts that cannot change the verdict (they only skip LPs whose optimum is far
    # below 0): equalities that contradict each other (most 4-equation twists), and an
    # inequality whose left side the equalities fix, bounding t from above by its slack.
    x, *_ = np.linalg.lstsq(a_eq[:, :-1], b_eq, rcond=None)
    if np.abs(a_eq[:, :-1] @ x - b_eq).max() > 1e-7:
        return None
    _, sv, vt = np.linalg.svd(a_eq[:, :-1])
    null = vt[int((sv > 1e-10 * sv[0]).sum()) :]
    fixed = np.abs(a_ub[:, :-1] @ null.T).max(axis=1, initial=0.0) <= 1e-12
    if fixed.any():
        bound = float((b_ub - a_ub[:, :-1] @ x)[fixed].min())
        if bound < -100 * NEAR:
            return bound
    c = row()
    c[tv] = -1.0
    res = linprog(
        c,
        A_ub=a_ub,
        b_ub=b_ub,
        A_eq=a_eq,
        b_eq=b_eq,
        bounds=[(None, None)] * (3 + 2 * k) + [(-1.0, 1.0)],
        method="highs",
    )
    if res.status == 2:
        return None
    assert res.status == 0, res.message
    return float(res.x[tv])


def ref_modes(ref: Ref, mu: Array) -> tuple[set[str], set[str]]:
    """(the modes the reference finds consistent, the modes on a boundary)."""
    margins = {c: ref_margin(ref, c, mu) for c in CODES}
    cons = {c for c, t in margins.items() if t is not None and t > DECIDE}
    near = {c for c, t in margins.items() if t is not None and abs(t) <= NEAR}
    return cons, near


def mode_problems(ref: Ref, mode: ContactMode, mu: Array, tol: float = 1e-8) -> list[str]:
    """Everything wrong with ``mode`` measured against its own conditions (empty: none)."""
    out = []
    length, load = ref.length, ref.load
    q = np.asarray(mode.twist, dtype=float)
    vn = ref.wn.T @ q - ref.bn  # relative normal velocity, > 0 opens
    vt = ref.wt.T @ q - ref.bt  # relative tangential velocity xi
    for i, ch in enumerate(mode.code):
        if ch == "x":
            if not vn[i] > 0:
                out.append(f"contact {i} separates but v_n = {vn[i]:.3g}")
        elif abs(vn[i]) > tol * length:
            out.append(f"contact {i} maintained but v_n = {vn[i]:.3g}")
        if ch == "0" and abs(vt[i]) > tol * length:
            out.append(f"contact {i} sticks but xi = {vt[i]:.3g}")
        if ch in "+-" and not (1.0 if ch == "+" else -1.0) * vt[i] > 0:
            out.append(f"contact {i} slides {ch} but xi = {vt[i]:.3g}")
    for d in np.asarray(mode.twist_family, dtype=float).reshape(-1, 3):
        nd = float(np.linalg.norm(d))
        for i, ch in enumerate(mode.code):
            if ch != "x" and abs(ref.wn[:, i] @ d) > tol * length * nd:
                out.append(f"family direction moves contact {i} off its link")
            if ch == "0" and abs(ref.wt[:, i] @ d) > tol * length * nd:
                out.append(f"family direction slides sticking contact {i}")
    if mode.determinate and (mode.normal_forces is None or np.size(mode.twist_family)):
        out.append("determinate but twist or forces not unique")
    cnb = np.asarray(mode.normal_force_bounds, dtype=float)
    ctb = np.asarray(mode.tangential_force_bounds, dtype=float)
    if np.any(cnb[:, 0] > cnb[:, 1] + tol * load) or np.any(ctb[:, 0] > ctb[:, 1] + tol * load):
        out.append("force bounds out of order")
    for i, ch in enumerate(mode.code):
        if ch == "x" and (np.any(cnb[i] != 0) or np.any(ctb[i] != 0)):
            out.append(f"separating contact {i} has force bounds {cnb[i]}, {ctb[i]}")
        if ch != "x" and cnb[i, 0] < -tol * load:
            out.append(f"contact {i} may pull: c_n >= {cnb[i, 0]:.3g}")
    if mode.normal_forces is None:
        return out
    cn = np.asarray(mode.normal_forces, dtype=float)
    ct = np.asarray(mode.tangential_forces, dtype=float)
    if not (
        np.allclose(cnb, cn[:, None], atol=tol * load)
        and np.allclose(ctb, ct[:, None], atol=tol * load)
    ):
        out.append("unique forces but bounds differ")
    res = (ref.wn @ cn + ref.wt @ ct + ref.gext) * [1.0, 1.0, 1.0 / length]
    if np.abs(res).max() > tol * load:
        out.append(f"forces do not balance g_ext: residual {res}")
    for i, ch in enumerate(mode.code):
        if ch == "x":
            if cn[i] != 0 or ct[i] != 0:
                out.append(f"separating contact {i} carries force")
            continue
        if cn[i] < -tol * load:
            out.append(f"contact {i} pulls: c_n = {cn[i]:.3g}")
        if ch == "0" and abs(ct[i]) > mu[i] * cn[i] + tol * load:
            out.append(f"sticking contact {i} outside its cone")
        if ch in "+-":
            s = 1.0 if ch == "+" else -1.0
            if abs(ct[i] + mu[i] * s * cn[i]) > tol * load:
                out.append(f"sliding contact {i}: c_t = {ct[i]:.6g} != -mu s c_n")
    return out


def window_samples(scene: Scene, n: int, seed: int) -> Array:
    rng = np.random.default_rng(seed)
    a = scene.window
    return np.radians(np.stack([rng.uniform(*a.theta1, n), rng.uniform(*a.theta2, n)], axis=-1))


def test_reference_matrices_match_the_library(scene: Scene) -> None:
    """The test's own W_n, W_t equal normal/tangential_wrench_matrix, and its J_n is the
    docs' (c_i - b_j) x n_i; at the worked example the frictionless motion W_n^{-T} J_n w
    gives docs/mechanics.md's xi."""
    w = unit_joint_velocity(scene, [1.0, 1.0])
    ref = ref_data(scene, WORKED, w, "+")
    assert ref is not None
    np.testing.assert_allclose(ref.wn, normal_wrench_matrix(scene, WORKED, sheet="+"), atol=1e-12)
    np.testing.assert_allclose(
        ref.wt, tangential_wrench_matrix(scene, WORKED, sheet="+"), atol=1e-12
    )
    g = sheet_geometry(scene, WORKED, sheet="+")
    for i, c in enumerate(scene.contacts):
        pt = np.array([float(g.x + g.rx[i]), float(g.y + g.ry[i])])
        n = np.array([float(g.nx[i]), float(g.ny[i])])
        for j, f in enumerate(scene.fingers):
            lever = pt - np.asarray(f.joint)
            want = lever[0] * n[1] - lever[1] * n[0] if c.link == f.name else 0.0
            assert ref.jn[i, j] == pytest.approx(want, abs=1e-12)
    np.testing.assert_allclose(ref.jt, 0.0, atol=1e-12)  # J_t = 0 for vertex-on-link
    q = np.linalg.solve(ref.wn.T, ref.bn)
    np.testing.assert_allclose(ref.wt.T @ q - ref.bt, [-1.6218, 0.3719, -1.7167], atol=1e-4)


@pytest.mark.parametrize(
    ("mu", "want"),
    [(0.0, {"-+-"}), (0.3, {"-+-"}), (0.49, {"-+-"}), (0.5, {"0+x"}), (1.2, {"0+x"}), (1.5, set())],
)
def test_reference_lp_reproduces_the_worked_example(
    scene: Scene, mu: float, want: set[str]
) -> None:
    """The brute-force reference alone, against docs/mechanics.md section 12: "-+-" up to
    mu_max = 0.4948, then finger1 sticks, the palm slides and finger2 separates."""
    ref = ref_data(scene, WORKED, unit_joint_velocity(scene, [1, 1]), "+")
    assert ref is not None
    cons, near = ref_modes(ref, np.full(3, mu))
    assert cons == want and not near


# ----------------------------------------------------------------------------
# 1. the worked example
# ----------------------------------------------------------------------------


def test_worked_example_mu_03_is_minus_plus_minus(scene: Scene) -> None:
    ms = contact_modes(scene, WORKED, [1, 1], 0.3, sheet="+")
    assert ms.solvable and not ms.jam and not ms.ambiguous
    assert ms.codes == ("-+-",)
    m = ms.modes[0]
    assert m.determinate and m.index == mode_index("-+-")
    assert m.normal_forces is not None and m.tangential_forces is not None
    np.testing.assert_allclose(m.normal_forces, [5.6696, 12.8856, 1.1216], rtol=1e-4)
    np.testing.assert_allclose(m.tangential_forces, [1.7009, -3.8657, 0.3365], rtol=1e-4)
    sign_xi = np.array([-1.0, 1.0, -1.0])  # the code "-+-"
    np.testing.assert_allclose(m.tangential_forces, -0.3 * sign_xi * m.normal_forces, rtol=1e-12)
    # the all-sliding forces of the analysis (docs/mechanics.md section 10) are the same
    r = analyse(scene, WORKED, sheet="+", mu=0.3, joint_velocity=[1, 1])
    np.testing.assert_allclose(m.normal_forces, r.normal_forces, rtol=1e-9)
    np.testing.assert_allclose(m.tangential_forces, r.tangential_forces, rtol=1e-9)
    assert consistent_codes(scene, WORKED, [1, 1], 0.3, sheet="+") == ("-+-",)


def test_worked_example_mu_0_gives_frictionless_forces(scene: Scene) -> None:
    ms = contact_modes(scene, WORKED, [1, 1], 0.0, sheet="+")
    assert ms.codes == ("-+-",)
    m = ms.modes[0]
    assert m.determinate and m.normal_forces is not None and m.tangential_forces is not None
    np.testing.assert_allclose(
        m.normal_forces, frictionless_normal_forces(scene, WORKED, sheet="+"), rtol=1e-9
    )
    np.testing.assert_allclose(m.normal_forces, [1.0471, 10.3520, 1.0471], rtol=1e-4)
    np.testing.assert_allclose(m.tangential_forces, 0.0, atol=1e-12)
    # the twist is the frictionless one: q = W_n^{-T} J_n w
    ref = ref_data(scene, WORKED, unit_joint_velocity(scene, [1, 1]), "+")
    assert ref is not None
    np.testing.assert_allclose(m.twist, np.linalg.solve(ref.wn.T, ref.bn), rtol=1e-9)


@pytest.mark.parametrize("mu", [0.5, 0.6, 0.7, 0.85, 1.0, 1.2])
def test_worked_example_stick_slide_separate_between_05_and_12(scene: Scene, mu: float) -> None:
    ms = contact_modes(scene, WORKED, [1, 1], mu, sheet="+")
    assert ms.codes == ("0+x",)
    m = ms.modes[0]
    assert m.determinate and m.normal_forces is not None and m.tangential_forces is not None
    cn, ct = m.normal_forces, m.tangential_forces
    assert cn[2] == 0.0 and ct[2] == 0.0  # finger2 separates
    assert cn[0] > 0 and abs(ct[0]) <= mu * cn[0]  # finger1 sticks inside its cone
    assert cn[1] > 0 and ct[1] == pytest.approx(-mu * cn[1], rel=1e-12)  # palm slides +t
    mode, mask = mode_values(scene, WORKED[None], [1, 1], mu, sheet="+")
    assert int(mode[0]) == mode_index("0+x") and codes_of(int(mask[0])) == {"0+x"}


def test_worked_example_jams_at_mu_15(scene: Scene) -> None:
    ms = contact_modes(scene, WORKED, [1, 1], 1.5, sheet="+")
    assert ms.solvable and ms.jam and ms.modes == () and ms.mask == 0
    mode, mask = mode_values(scene, WORKED[None], [1, 1], 1.5, sheet="+")
    assert int(mode[0]) == JAM and int(mask[0]) == 0


def test_worked_example_mu_max_cause(scene: Scene) -> None:
    c = mu_max_cause(scene, WORKED, [1, 1], sheet="+")
    assert c.mu_max == pytest.approx(0.4948, rel=1e-4)
    assert c.cause == "separation" and c.contact == 2
    assert c.modes_above == ("0+x",)
    # the bound brackets the switch from "-+-" to "0+x"
    assert contact_modes(scene, WORKED, [1, 1], c.mu_max * 0.999, sheet="+").codes == ("-+-",)
    assert contact_modes(scene, WORKED, [1, 1], c.mu_max * 1.001, sheet="+").codes == ("0+x",)


# ----------------------------------------------------------------------------
# 2. every reported mode satisfies its own conditions (random scenes)
# ----------------------------------------------------------------------------


@HYPO
@given(
    scene=st.one_of(scenes(), near_default_scenes()),
    seed=st.integers(0, 2**32 - 1),
    mu=st.lists(
        st.one_of(st.just(0.0), st.floats(0.0, 1.5, allow_nan=False)), min_size=3, max_size=3
    ),
    sheet=st.sampled_from(["+", "-"]),
)
def test_reported_modes_satisfy_their_conditions(
    scene: Scene, seed: int, mu: list[float], sheet: str
) -> None:
    rng = np.random.default_rng(seed)
    th = rng.uniform(-math.pi, math.pi, (300, 2))
    if rng.uniform() < 0.5:  # half the time near the scene's own window
        th = window_samples(scene, 300, seed)
    w = unit_joint_velocity(scene, rng.normal(size=2))
    g = sheet_geometry(scene, th, sheet=sheet)
    ok = np.flatnonzero(g.solvable)
    assume(ok.size > 0)
    th = th[ok[:60]]
    # prefer a point with consistent modes (most have none), the most modes first
    _, masks = mode_values(scene, th, w, mu, sheet=sheet)
    counts = np.array([bin(int(m)).count("1") for m in masks])
    p = th[int(np.argmax(counts))]
    ms = contact_modes(scene, p, w, mu, sheet=sheet)
    assert ms.solvable
    assert list(ms.codes) == sorted(ms.codes, key=mode_index)
    ref = ref_data(scene, p, w, sheet)
    assert ref is not None
    mu_arr = np.asarray(mu, dtype=float)
    event(f"consistent modes: {len(ms.modes) if len(ms.modes) < 2 else '2 or more'}")
    for m in ms.modes:
        problems = mode_problems(ref, m, mu_arr)
        assert not problems, (m.code, problems)
    # both implementations and the brute-force reference find the same set (up to
    # modes on a boundary, where the tolerances may decide either way)
    cons, near = ref_modes(ref, mu_arr)
    assert set(ms.codes) ^ cons <= near, (sorted(ms.codes), sorted(cons))
    assert codes_of(int(masks[int(np.argmax(counts))])) ^ cons <= near


# ----------------------------------------------------------------------------
# 3. the brute-force LP reference against contact_modes and mode_values
# ----------------------------------------------------------------------------

MU_VECTORS = (
    np.array([0.2, 0.2, 0.2]),
    np.array([0.6, 0.6, 0.6]),
    np.array([0.1, 0.5, 0.3]),
    np.array([0.9, 0.2, 0.4]),
)


@pytest.mark.parametrize("sheet", ["+", "-"])
def test_modes_match_brute_force_lp(scene: Scene, sheet: str) -> None:
    th = window_samples(scene, 4000, seed=12 + ord(sheet))
    lab = grasp_labels(scene, th, sheet=sheet)
    th = th[(lab == VALID) | (lab == UNSTABLE)][:75]
    assert th.shape[0] == 75
    w = unit_joint_velocity(scene, None)
    refs = [ref_data(scene, p, w, sheet) for p in th]
    pairs, disagree, near_points, ambiguous, jams = 0, 0, 0, 0, 0
    seen: set[str] = set()
    for k, mu in enumerate(MU_VECTORS):
        _, masks = mode_values(scene, th, w, mu, sheet=sheet)  # the batch
        for n, (p, ref) in enumerate(zip(th, refs, strict=True)):
            assert ref is not None
            cons, near = ref_modes(ref, mu)
            got = {"mode_values": codes_of(int(masks[n]))}
            if n % 8 == 2 * k:  # the per-point reference: a different eighth at each mu
                got["contact_modes"] = set(contact_modes(scene, p, w, mu, sheet=sheet).codes)
            pairs += 1
            near_points += bool(near)
            seen |= cons
            ambiguous += len(cons) > 1
            jams += not cons
            for name, codes in got.items():
                assert codes ^ cons <= near, (
                    f"{name} at theta {np.degrees(p)} deg, mu {mu}: {sorted(codes)}, "
                    f"reference {sorted(cons)}"
                )
            disagree += any(codes != cons for codes in got.values())
    print(
        f"\nsheet {sheet}: {pairs} (point, mu) pairs, {disagree} disagreements, "
        f"{near_points} near a boundary, {ambiguous} ambiguous, {jams} jams, modes {sorted(seen)}"
    )
    assert disagree < 0.02 * pairs
    # the comparison is not trivial: several distinct modes, and jams
    assert len(seen) >= 4 and jams > 0


def test_ambiguous_points_match_brute_force_lp(scene: Scene) -> None:
    """Where the mode map says "ambiguous", the reference finds the same several modes."""
    mu = np.array([0.3, 0.3, 0.3])
    mm = compute_mode_map(scene, grid=61, mu=mu, backend="numpy", workers=1)
    w = unit_joint_velocity(scene, None)
    checked = 0
    for s in ("+", "-"):
        idx = np.argwhere(mm.sheets[s].mode == AMBIGUOUS)[:6]
        for i, j in idx:
            p = np.radians([mm.theta1_deg[i], mm.theta2_deg[j]])
            ref = ref_data(scene, p, w, s)
            assert ref is not None
            cons, near = ref_modes(ref, mu)
            assert len(cons) > 1 and not near
            assert codes_of(int(mm.sheets[s].mask[i, j])) == cons
            checked += 1
    assert checked >= 8


# ----------------------------------------------------------------------------
# 4. the compiled kernel against the NumPy closed forms
# ----------------------------------------------------------------------------

GRID_MUS = ([0.3, 0.3, 0.3], [0.1, 0.5, 0.3], [0.8, 0.0, 0.45])


@pytest.mark.parametrize("mu", GRID_MUS, ids=str)
def test_compiled_mode_map_equals_numpy(scene: Scene, mu: list[float]) -> None:
    a = compute_mode_map(scene, grid=61, mu=mu, backend="compiled", workers=1)
    b = compute_mode_map(scene, grid=61, mu=mu, backend="numpy", workers=1)
    assert a.reference_points == b.reference_points
    th = np.radians(np.stack(np.meshgrid(a.theta1_deg, a.theta2_deg, indexing="ij"), -1))
    for s in ("+", "-"):
        np.testing.assert_array_equal(a.sheets[s].mask, b.sheets[s].mask)
        np.testing.assert_array_equal(a.sheets[s].mode, b.sheets[s].mode)
        mode, mask = mode_values(scene, th, None, mu, sheet=s)
        np.testing.assert_array_equal(mask, a.sheets[s].mask)
        np.testing.assert_array_equal(mode, a.sheets[s].mode)
    # something to compare: several modes on sheet "+"
    assert len([k for k in a.counts("+") if k not in ("jam", "no pose", "ambiguous")]) >= 3


def test_engine_mode_masks_compiled_equals_numpy(scene: Scene) -> None:
    """Engine.mode_masks directly: same masks and the same reference flags."""
    from dexplan.engine import make_engine

    t1, t2 = grid_axes(scene, 61, None, None)
    th = np.radians(np.stack(np.meshgrid(t1, t2, indexing="ij"), -1))
    w = unit_joint_velocity(scene, [1.0, -0.4])
    for mu in GRID_MUS:
        f = as_friction(mu, 3)
        comp = make_engine("compiled", scene, npoints=th.size // 2, friction=f)
        nump = make_engine("numpy", scene, npoints=th.size // 2, friction=f)
        for s in ("+", "-"):
            mi = mode_inputs(scene, th, sheet=s)
            m1, f1 = comp.mode_masks(mi, w, f.coefficients)
            m2, f2 = nump.mode_masks(mi, w, f.coefficients)
            np.testing.assert_array_equal(m1, m2)
            np.testing.assert_array_equal(f1, f2)


# ----------------------------------------------------------------------------
# 5. invariance under a rigid motion of the whole scene
# ----------------------------------------------------------------------------


def _wrench_scene() -> Scene:
    """The default scene with an extra external wrench (force and moment) and tilted
    gravity: what a rigid motion must rotate (the forces) and keep (the moment)."""
    data = tomllib.loads(DEFAULT_SCENE_TOML)
    data["object"]["external_wrench"] = [0.8, -0.5, 0.3]
    data["gravity"]["direction"] = [0.1, -1.0]
    return scene_from_dict(data)


@pytest.mark.parametrize("kind", ["default", "wrench"])
@pytest.mark.parametrize(("angle", "offset"), [(0.7, (1.5, -0.4)), (-2.3, (-3.0, 2.0))])
def test_modes_invariant_under_rigid_motion(
    scene: Scene, kind: str, angle: float, offset: tuple[float, float]
) -> None:
    if kind == "wrench":
        scene = _wrench_scene()
    moved = scene.transformed(angle, offset)
    rm = rot(angle)
    # transformed rotates gravity (and the extra wrench's force) with the scene
    np.testing.assert_allclose(moved.gravity.vector, rm @ scene.gravity.vector, atol=1e-12)
    ge, gm = external_wrench(scene), external_wrench(moved)
    np.testing.assert_allclose(gm, [*(rm @ ge[:2]), ge[2]], atol=1e-12)
    rng = np.random.default_rng(5)
    th = window_samples(scene, 400, seed=5)
    mu = np.array([0.35, 0.15, 0.6])
    n_modes = 0
    for s in ("+", "-"):
        for vel in ([1.0, 1.0], [-0.3, 1.0]):
            _, m0 = mode_values(scene, th, vel, mu, sheet=s)
            _, m1 = mode_values(moved, th + angle, vel, mu, sheet=s)
            np.testing.assert_array_equal(m0, m1)
            n_modes += int(np.count_nonzero(m0))
        # the full modes too, where there are some: same codes and forces, the twist
        # rotated with the scene
        idx = rng.choice(np.flatnonzero(m0), 2, replace=False)
        for p in th[idx]:
            a = contact_modes(scene, p, vel, mu, sheet=s)
            b = contact_modes(moved, p + angle, vel, mu, sheet=s)
            assert a.codes == b.codes and a.codes
            for ma, mb in zip(a.modes, b.modes, strict=True):
                np.testing.assert_allclose(mb.twist[:2], rm @ ma.twist[:2], atol=1e-9)
                assert mb.twist[2] == pytest.approx(ma.twist[2], abs=1e-9)
                if ma.normal_forces is not None:
                    assert mb.normal_forces is not None and mb.tangential_forces is not None
                    assert ma.tangential_forces is not None
                    np.testing.assert_allclose(mb.normal_forces, ma.normal_forces, atol=1e-8)
                    np.testing.assert_allclose(
                        mb.tangential_forces, ma.tangential_forces, atol=1e-8
                    )
                else:
                    assert mb.normal_forces is None
    assert n_modes > 50


# ----------------------------------------------------------------------------
# 6. mu_max against the all-sliding mode
# ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("sheet", "vel", "mu"),
    [
        ("+", [1.0, 1.0], [1.0, 1.0, 1.0]),
        ("+", [1.0, -0.3], [0.2, 0.5, 0.4]),
        ("+", [-0.5, -1.0], [0.9, 0.3, 0.6]),
        ("-", [1.0, 1.0], [0.5, 1.0, 0.25]),
        ("-", [-1.0, 0.2], [1.0, 1.0, 1.0]),
    ],
)
def test_all_sliding_mode_ends_at_mu_max(
    scene: Scene, sheet: str, vel: list[float], mu: list[float]
) -> None:
    f = as_friction(mu, 3)
    th = window_samples(scene, 6000, seed=6)
    th = th[grasp_labels(scene, th, sheet=sheet) == VALID][:40]
    assert th.shape[0] >= 10
    r = analyse(scene, th, sheet=sheet, mu=f, joint_velocity=vel)
    checked = 0
    for n, p in enumerate(th):
        mm = float(r.mu_max[n])
        if not (0 < mm < np.inf):
            continue
        code = "".join("+" if x > 0 else "-" for x in r.xi[n])
        below = consistent_codes(scene, p, vel, f.ratio * (0.999 * mm), sheet=sheet)
        above = consistent_codes(scene, p, vel, f.ratio * (1.001 * mm), sheet=sheet)
        assert code in below, (np.degrees(p), mm, below)
        assert code not in above, (np.degrees(p), mm, above)
        if checked < 2:  # the per-point reference agrees
            lo = contact_modes(scene, p, vel, f.ratio * (0.999 * mm), sheet=sheet)
            hi = contact_modes(scene, p, vel, f.ratio * (1.001 * mm), sheet=sheet)
            assert code in lo.codes and code not in hi.codes
        checked += 1
    assert checked >= 10


# ----------------------------------------------------------------------------
# 7. the command line
# ----------------------------------------------------------------------------


def _json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict:
    assert main(argv) == 0
    out, _ = capsys.readouterr()
    return json.loads(out)


def test_cli_modes_json(capsys: pytest.CaptureFixture[str]) -> None:
    doc = _json(
        capsys, ["modes", "--theta", "105", "75", "--velocity", "1", "1", "--mu", "0.3", "--json"]
    )
    for key in (
        "scene",
        "theta_deg",
        "sheet",
        "mu",
        "joint_velocity",
        "joint_velocity_unit",
        "contacts",
        "solvable",
        "modes",
        "jam",
        "ambiguous",
    ):
        assert key in doc
    assert doc["sheet"] == "+" and doc["mu"] == [0.3, 0.3, 0.3] and doc["theta_deg"] == [105, 75]
    assert doc["solvable"] is True and doc["jam"] is False and doc["ambiguous"] is False
    assert len(doc["modes"]) == 1
    m = doc["modes"][0]
    assert m["code"] == "-+-" and m["determinate"] is True and m["twist_family"] == []
    np.testing.assert_allclose(m["normal_forces"], [5.6696, 12.8856, 1.1216], rtol=1e-4)
    np.testing.assert_allclose(m["tangential_forces"], [1.7009, -3.8657, 0.3365], rtol=1e-4)
    np.testing.assert_allclose(np.asarray(m["normal_force_bounds"])[:, 0], m["normal_forces"])
    assert len(m["twist"]) == 3


def test_cli_modes_jam_and_text(capsys: pytest.CaptureFixture[str]) -> None:
    doc = _json(
        capsys, ["modes", "--theta", "105", "75", "--velocity", "1", "1", "--mu", "1.5", "--json"]
    )
    assert doc["modes"] == [] and doc["jam"] is True and doc["solvable"] is True
    assert main(["modes", "--theta", "105", "75", "--velocity", "1", "1", "--mu", "0.7"]) == 0
    out, _ = capsys.readouterr()
    assert "mode 0+x" in out and "-+-" not in out


def test_cli_modes_wrong_mu_count(capsys: pytest.CaptureFixture[str]) -> None:
    line = cli_usage_error(capsys, ["modes", "--theta", "105", "75", "--mu", "0.1", "0.5"])
    assert "mu" in line and "(3)" in line and "got 2" in line


def test_cli_point_mu_max_cause(capsys: pytest.CaptureFixture[str]) -> None:
    doc = _json(capsys, ["point", "--theta", "105", "75", "--velocity", "1", "1", "--json"])
    d = doc["sheets"]["+"]
    assert d["mu_max_cause"] == "separation"
    assert d["mu_max_contact"] == 3  # 1-based in output
    assert d["modes_above_mu_max"] == ["0+x"]
    assert d["modes"] == ["-+-"]  # at the default mu = 0
    assert d["mu_max"] == pytest.approx(0.4948, rel=1e-4)


def test_cli_point_accepts_per_contact_mu(scene: Scene, capsys: pytest.CaptureFixture[str]) -> None:
    mu = [0.1, 0.5, 0.3]
    doc = _json(
        capsys,
        ["point", "--theta", "105", "75", "--velocity", "1", "1", "--mu", *map(str, mu), "--json"],
    )
    assert doc["friction"] == mu and doc["mu"] == 0.5
    d = doc["sheets"]["+"]
    assert d["modes"] == list(contact_modes(scene, WORKED, [1, 1], mu, sheet="+").codes)
    c = mu_max_cause(scene, WORKED, [1, 1], mu, sheet="+")
    assert d["mu_max_cause"] == c.cause and d["modes_above_mu_max"] == list(c.modes_above)
    assert d["mu_max"] == pytest.approx(c.mu_max)


# ----------------------------------------------------------------------------
# 8. where mu_max is a pole
# ----------------------------------------------------------------------------


def test_pole_fraction_and_jams_on_the_default_grid(scene: Scene) -> None:
    t1, t2 = grid_axes(scene, 101, None, None)
    th = np.radians(np.stack(np.meshgrid(t1, t2, indexing="ij"), -1))
    valid = th[grasp_labels(scene, th, sheet="+") == VALID]
    assert valid.shape[0] > 100
    causes = [mu_max_cause(scene, p, None, sheet="+") for p in valid]
    pole = [c.cause in ("jam", "pole") for c in causes]
    frac = float(np.mean(pole))
    print(f"\npole fraction: {sum(pole)} of {valid.shape[0]} valid points = {frac:.4f}")
    assert 0 < frac < 1
    assert 0.05 < frac < 0.2  # docs/mechanics.md section 12: "roughly one valid point in ten"
    seps = 0
    for p, c in zip(valid, causes, strict=True):
        assert c.cause in ("separation", "jam", "pole"), c
        if c.cause == "jam":
            assert c.modes_above == () and c.contact is None
            assert contact_modes(scene, p, None, c.mu_max * (1 + ABOVE_MU_MAX), sheet="+").jam
        elif c.cause == "separation":
            # that contact opens (docs/mechanics.md section 12)
            assert c.contact is not None and c.modes_above
            assert any(m[c.contact] == "x" for m in c.modes_above), c
            if seps < 8:
                above = contact_modes(scene, p, None, c.mu_max * (1 + ABOVE_MU_MAX), sheet="+")
                assert above.codes == c.modes_above
            seps += 1


# ----------------------------------------------------------------------------
# a contact that rolls exactly: mu_max = 0
# ----------------------------------------------------------------------------


def _rolling_direction(scene: Scene) -> Array:
    """A joint-velocity direction at the worked example along which contact 1 rolls:
    perpendicular to row 1 of K, so xi_1 = K_1 . w = 0 (to rounding)."""
    k = sliding_velocity_matrix(scene, WORKED, sheet="+")
    return np.array([-k[0, 1], k[0, 0]])


def test_rolling_contact_sticks(scene: Scene) -> None:
    w = _rolling_direction(scene)
    c = mu_max_cause(scene, WORKED, w, sheet="+")
    assert c.mu_max == 0.0 and c.cause == "rolling" and c.contact == 0
    # the rolling contact sticks, the others slide as xi says; the degenerate point goes
    # through the per-point reference in mode_values, and the LP agrees
    ref = ref_data(scene, WORKED, unit_joint_velocity(scene, w), "+")
    assert ref is not None
    for mu in (0.0, 1e-6, 0.3):
        assert consistent_codes(scene, WORKED, w, mu, sheet="+") == ("0++",)
        ms = contact_modes(scene, WORKED, w, mu, sheet="+")
        assert ms.codes == ("0++",)
        assert not mode_problems(ref, ms.modes[0], np.full(3, mu))
        cons, _ = ref_modes(ref, np.full(3, mu))
        assert cons == {"0++"}


def test_rolling_point_reports_the_modes_above_mu_max(scene: Scene) -> None:
    w = _rolling_direction(scene)
    c = mu_max_cause(scene, WORKED, w, sheet="+")
    # "modes_above: the consistent modes just above mu_max; () for a jam" - this is no jam
    assert c.modes_above == consistent_codes(scene, WORKED, w, 1e-6, sheet="+")
