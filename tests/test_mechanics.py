"""Mechanics: the worked example, the example scenes, batching, invariance, random scenes,
mu_max, sliding velocities, velocity margins, force balance, torques, argument errors."""

from __future__ import annotations

import dataclasses
import math
import warnings

import mpmath
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from dexplan.errors import ConfigurationError, DexplanError
from dexplan.mechanics import (
    DEFAULT_TOLERANCES,
    INFEASIBLE,
    SHEETS,
    SINGULAR,
    UNSTABLE,
    VALID,
    GraspAnalysis,
    Tolerances,
    analyse,
    c_functions,
    contact_forces,
    contact_frames,
    external_wrench,
    frictionless_normal_forces,
    grasp_labels,
    joint_torques,
    mu_max,
    sheet_geometry,
    sliding_velocities,
    sliding_velocity_matrix,
    velocity_margin_deg,
    wrap_angle,
)
from dexplan.model import Gravity, Scene
from strategies import (
    J,
    near_default_scenes,
    ref_external_wrench,
    ref_geometry,
    ref_torques,
    rot,
    scaled_scene,
    scenes,
    snap_theta_deg,
    torus_grid,
)

HYPO = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

#: Every array field of GraspAnalysis.
FIELDS = (
    "theta",
    "joint_velocity",
    "solvable",
    "label",
    "pose",
    "det_wn",
    "contact_points",
    "frictionless_normal_forces",
    "normal_forces",
    "tangential_forces",
    "xi",
    "mu_max",
    "velocity_margin_deg",
    "joint_torques",
)
#: Fields that do not depend on where the scene stands in the world.
INVARIANT = (
    "label",
    "det_wn",
    "frictionless_normal_forces",
    "normal_forces",
    "tangential_forces",
    "xi",
    "mu_max",
    "velocity_margin_deg",
    "joint_torques",
)


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def nominal(scene: Scene) -> np.ndarray:
    return unit(scene.window.nominal_joint_velocity)


def solvable_samples(scene: Scene, n: int, seed: int, min_det: float = 0.0) -> np.ndarray:
    """Random joint angles (radians, whole torus) with a pose, and |det W_n| > min_det."""
    rng = np.random.default_rng(seed)
    th = rng.uniform(-math.pi, math.pi, (n, 2))
    g = sheet_geometry(scene, th, sheet="+")
    ok = g.solvable & (np.abs(np.nan_to_num(g.det_wn)) > min_det)
    return th[ok]


# ----------------------------------------------------------------------------
# independent references (one configuration at a time)
# ----------------------------------------------------------------------------


def ref_sliding_matrix(scene: Scene, theta: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """K = W_t^T W_n^{-T} J_n - J_t (docs/mechanics.md, sliding velocities)."""
    geo = ref_geometry(scene, theta, pose)
    jn = np.zeros((3, 2))
    jt = np.zeros((3, 2))
    for i, fr in enumerate(geo.frames):
        if fr.finger is not None:
            lever = J @ (geo.points[i] - scene.fingers[fr.finger].joint)
            jn[i, fr.finger] = fr.n @ lever
            jt[i, fr.finger] = fr.t @ lever
    return geo.wt.T @ np.linalg.solve(geo.wn.T, jn) - jt


def ref_friction_matrix(geo, sign_xi: np.ndarray, mu: float) -> np.ndarray:
    """W_n - mu W_t Xi."""
    return geo.wn - mu * geo.wt @ np.diag(sign_xi)


def _poly_roots(coeffs: np.ndarray) -> list[float]:
    """Real roots of odd multiplicity (all simple here) of a polynomial, highest power
    first, computed with mpmath at 50 digits."""
    c = np.asarray(coeffs, dtype=float)
    big = np.max(np.abs(c))
    while c.size > 1 and abs(c[0]) <= 1e-13 * big:
        c = c[1:]
    if c.size < 2:
        return []
    with mpmath.workdps(50):
        roots = mpmath.polyroots(
            [mpmath.mpf(float(x)) for x in c[::-1]], maxsteps=400, extraprec=300, asc=True
        )
        return [float(mpmath.re(r)) for r in roots if abs(mpmath.im(r)) <= mpmath.mpf(10) ** -30]


def ref_mu_max(geo, sign_xi: np.ndarray, gext: np.ndarray) -> float:
    """Smallest mu > 0 where beta(mu) = det(W_n - mu W_t Xi) or a Cramer numerator
    alpha_i(mu) has a real root: polynomials fitted through det samples at 4 mu values."""
    mus = np.array([-1.0, 0.0, 1.0, 2.0])
    beta = []
    alphas = [[] for _ in range(3)]
    for m in mus:
        a = ref_friction_matrix(geo, sign_xi, m)
        beta.append(np.linalg.det(a))
        for i in range(3):
            ai = a.copy()
            ai[:, i] = -gext
            alphas[i].append(np.linalg.det(ai))
    roots = _poly_roots(np.polyfit(mus, beta, 3))
    for al in alphas:
        roots += _poly_roots(np.polyfit(mus, al, 2))
    pos = [r for r in roots if r > 0]
    return min(pos) if pos else math.inf


def ref_normal_forces(geo, sign_xi: np.ndarray, gext: np.ndarray, mu: float) -> np.ndarray:
    """c_n(mu) from a direct solve of (W_n - mu W_t Xi) c_n = -g_ext."""
    return np.linalg.solve(ref_friction_matrix(geo, sign_xi, mu), -gext)


# ----------------------------------------------------------------------------
# 1. the worked example of docs/mechanics.md
# ----------------------------------------------------------------------------


def assert_table(actual, entries) -> None:
    """``actual`` rounds to each table entry at the entry's printed number of decimals
    (4-decimal entries therefore agree to 5e-5, 3-decimal ones to 5e-4)."""
    a = np.atleast_1d(np.asarray(actual, dtype=float))
    assert a.shape == (len(entries),), (a, entries)
    for x, text in zip(a, entries, strict=True):
        decimals = len(text.split(".")[1]) if "." in text else 0
        assert abs(x - float(text)) <= 0.5 * 10.0**-decimals + 1e-12, (x, text)


THETA_WORKED = np.radians([105.0, 75.0])
W_UNIT = np.array([1.0, 1.0]) / math.sqrt(2.0)


@pytest.mark.parametrize(
    "sheet,det,pose,label,cn0",
    [
        ("+", "0.7088", ("-0.0120", "1.5092", "-8.949"), 4, ("1.0471", "10.3520", "1.0471")),
        ("-", "-0.7088", ("-0.0620", "1.3956", "10.643"), 3, ("-7.7518", "5.7974", "-7.7518")),
    ],
)
def test_worked_example_both_sheets(scene, sheet, det, pose, label, cn0) -> None:
    r = analyse(scene, THETA_WORKED, sheet=sheet, joint_velocity=W_UNIT)
    assert_table(r.det_wn, [det])
    assert_table([r.pose[0], r.pose[1], math.degrees(float(r.pose[2]))], pose)
    assert int(r.label) == label
    assert_table(r.normal_forces, cn0)
    assert_table(r.frictionless_normal_forces, cn0)
    assert_table(frictionless_normal_forces(scene, THETA_WORKED, sheet=sheet), cn0)


def test_worked_example_sheet_plus(scene) -> None:
    r = analyse(scene, THETA_WORKED, sheet="+", joint_velocity=W_UNIT)
    assert_table(
        r.contact_points.ravel(), ("1.8126", "1.4460", "0.0664", "0.0000", "-1.6137", "2.1880")
    )
    assert_table(r.xi, ("-1.6218", "0.3719", "-1.7167"))
    assert_table(r.mu_max, ["0.4948"])
    assert_table(r.velocity_margin_deg, ["4.581"])
    assert_table(r.joint_torques, ("0.0441", "-0.8484"))
    assert np.all(r.tangential_forces == 0)
    # the nominal direction of the default scene is (1, 1): same answers without it
    d = analyse(scene, THETA_WORKED, sheet="+")
    np.testing.assert_allclose(d.joint_velocity, W_UNIT, rtol=1e-15)
    np.testing.assert_allclose(d.xi, r.xi, rtol=1e-14)
    f = analyse(scene, THETA_WORKED, sheet="+", mu=0.3, joint_velocity=W_UNIT)
    assert_table(f.normal_forces, ("5.6696", "12.8856", "1.1216"))
    assert_table(f.tangential_forces, ("1.7009", "-3.8657", "0.3365"))
    assert_table(f.joint_torques, ("6.9639", "-1.0173"))
    assert f.mu == 0.3
    # labels, mu_max and margins do not depend on mu
    assert int(f.label) == VALID and float(f.mu_max) == float(r.mu_max)


# ----------------------------------------------------------------------------
# 2. the example scenes
# ----------------------------------------------------------------------------


def _compare_expected(r: GraspAnalysis, p: dict, tol: float, where: str) -> None:
    def close(name, actual, expected):
        np.testing.assert_allclose(
            np.asarray(actual, dtype=float),
            np.asarray(expected, dtype=float),
            rtol=tol,
            atol=tol,
            err_msg=f"{where}: {name}",
        )

    assert int(r.label) == p["label"], where
    close("x, y", r.pose[:2], p["pose"][:2])
    dphi = (math.degrees(float(r.pose[2])) - p["pose"][2] + 180.0) % 360.0 - 180.0
    assert abs(dphi) <= tol, f"{where}: phi off by {dphi} deg"
    close("det_wn", r.det_wn, p["det_wn"])
    close("contact_points", r.contact_points, p["contact_points"])
    close("normal_forces", r.normal_forces, p["normal_forces"])
    close("tangential_forces", r.tangential_forces, p["tangential_forces"])
    close("xi", r.xi, p["xi"])
    close("mu_max", r.mu_max, math.inf if p["mu_max"] is None else p["mu_max"])
    close("velocity_margin_deg", r.velocity_margin_deg, p["velocity_margin_deg"])
    close("joint_torques", r.joint_torques, p["joint_torques"])


def test_example_scenes_snapped_grid(example) -> None:
    assert len(example.points) >= 6
    for k, p in enumerate(example.points):
        th_deg = snap_theta_deg(example.scene, p["theta_deg"])
        assert np.max(np.abs(th_deg - p["theta_deg"])) <= 5e-7, "not on the 40-point grid"
        r = analyse(example.scene, np.radians(th_deg), sheet=p["sheet"], mu=p["mu"])
        _compare_expected(r, p, 1e-9, f"{example.name} point {k} (snapped)")


def test_example_scenes_raw_theta(example) -> None:
    for k, p in enumerate(example.points):
        r = analyse(example.scene, np.radians(p["theta_deg"]), sheet=p["sheet"], mu=p["mu"])
        _compare_expected(r, p, 1e-4, f"{example.name} point {k} (raw)")


def test_example_scenes_as_one_batch(example) -> None:
    """All points of a file at once (one batch per sheet and mu) give the same answers."""
    pts = example.points
    for sheet in SHEETS:
        for mu in sorted({p["mu"] for p in pts}):
            sel = [p for p in pts if p["sheet"] == sheet and p["mu"] == mu]
            if not sel:
                continue
            th = np.radians([snap_theta_deg(example.scene, p["theta_deg"]) for p in sel])
            r = analyse(example.scene, th, sheet=sheet, mu=mu)
            for k, p in enumerate(sel):
                one = GraspAnalysis(
                    **{
                        f.name: (getattr(r, f.name)[k] if f.name in FIELDS else getattr(r, f.name))
                        for f in dataclasses.fields(r)
                    }
                )
                _compare_expected(one, p, 1e-9, f"{example.name} batch {sheet} mu={mu} #{k}")


# ----------------------------------------------------------------------------
# 6. batches equal per-point calls
# ----------------------------------------------------------------------------


def _assert_same(a, b, name: str) -> None:
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, name
    if a.dtype.kind in "biu":
        assert np.array_equal(a, b), name
    else:
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13, err_msg=name)


@pytest.mark.parametrize("mu", [0.0, 0.35])
def test_batch_equals_loop(any_scene: Scene, mu: float) -> None:
    rng = np.random.default_rng(3)
    th = rng.uniform(-math.pi, math.pi, (5, 7, 2))
    for sheet in SHEETS:
        r = analyse(any_scene, th, sheet=sheet, mu=mu)
        assert r.label.shape == (5, 7) and r.pose.shape == (5, 7, 3)
        assert r.contact_points.shape == (5, 7, 3, 2) and r.joint_torques.shape == (5, 7, 2)
        assert r.solvable.any() and not r.solvable.all()
        for i in range(5):
            for j in range(7):
                one = analyse(any_scene, th[i, j], sheet=sheet, mu=mu)
                for name in FIELDS:
                    _assert_same(getattr(r, name)[i, j], getattr(one, name), name)


def test_single_point_shapes(scene: Scene) -> None:
    r = analyse(scene, THETA_WORKED, sheet="+", mu=0.2)
    shapes = {
        "theta": (2,),
        "joint_velocity": (2,),
        "solvable": (),
        "label": (),
        "pose": (3,),
        "det_wn": (),
        "contact_points": (3, 2),
        "frictionless_normal_forces": (3,),
        "normal_forces": (3,),
        "tangential_forces": (3,),
        "xi": (3,),
        "mu_max": (),
        "velocity_margin_deg": (),
        "joint_torques": (2,),
    }
    for name, shape in shapes.items():
        assert np.shape(getattr(r, name)) == shape, name
    assert r.label.dtype == np.int8
    # a batch of one keeps its batch axis
    b = analyse(scene, THETA_WORKED[None, :], sheet="+", mu=0.2)
    assert b.label.shape == (1,) and b.xi.shape == (1, 3)
    # empty batch
    e = analyse(scene, np.zeros((0, 2)), sheet="+")
    assert e.label.shape == (0,) and e.pose.shape == (0, 3)


def test_batched_joint_velocity(scene: Scene) -> None:
    """A (..., 2) batch of joint-velocity directions equals one call per direction."""
    ang = np.linspace(0, 2 * math.pi, 9, endpoint=False)
    w = np.stack([np.cos(ang), np.sin(ang)], -1) * 3.0
    th = np.broadcast_to(THETA_WORKED, w.shape)
    r = analyse(scene, th, sheet="+", mu=0.2, joint_velocity=w)
    for k in range(ang.size):
        one = analyse(scene, THETA_WORKED, sheet="+", mu=0.2, joint_velocity=w[k])
        for name in INVARIANT:
            _assert_same(getattr(r, name)[k], getattr(one, name), name)
        np.testing.assert_allclose(one.joint_velocity, w[k] / 3.0, rtol=1e-15)


def test_convenience_functions_match_analyse(any_scene: Scene) -> None:
    th = torus_grid(12)
    w = np.array([0.3, -1.0])
    for sheet in SHEETS:
        r = analyse(any_scene, th, sheet=sheet, mu=0.4, joint_velocity=w)
        eq = np.testing.assert_array_equal
        eq(grasp_labels(any_scene, th, sheet=sheet), r.label)
        eq(frictionless_normal_forces(any_scene, th, sheet=sheet), r.frictionless_normal_forces)
        eq(sliding_velocities(any_scene, th, sheet=sheet, joint_velocity=w), r.xi)
        eq(mu_max(any_scene, th, sheet=sheet, joint_velocity=w), r.mu_max)
        eq(velocity_margin_deg(any_scene, th, sheet=sheet, joint_velocity=w), r.velocity_margin_deg)
        cf = contact_forces(any_scene, th, sheet=sheet, mu=0.4, joint_velocity=w)
        eq(cf.normal, r.normal_forces)
        eq(cf.tangential, r.tangential_forces)
        eq(cf.magnitude, np.hypot(r.normal_forces, r.tangential_forces))
        eq(joint_torques(any_scene, th, sheet=sheet, mu=0.4, joint_velocity=w), r.joint_torques)
    np.testing.assert_array_equal(external_wrench(any_scene), ref_external_wrench(any_scene))


# ----------------------------------------------------------------------------
# 7. rigid motion
# ----------------------------------------------------------------------------


def _robust_mask(r: GraspAnalysis) -> np.ndarray:
    """Solvable points well away from the fold (|det W_n| not small)."""
    return r.solvable & (np.abs(np.nan_to_num(r.det_wn)) > 0.05)


def _compare_invariant(a: GraspAnalysis, b: GraspAnalysis, fields, mask) -> None:
    for name in fields:
        x, y = getattr(a, name), getattr(b, name)
        if name == "label":
            np.testing.assert_array_equal(x, y)
            continue
        x, y = x[mask], y[mask]
        scale = max(1.0, float(np.max(np.abs(np.nan_to_num(y, posinf=0.0)), initial=0.0)))
        np.testing.assert_allclose(x, y, rtol=1e-8, atol=1e-9 * scale, err_msg=name)


@pytest.mark.parametrize(
    "angle,offset", [(0.6, (1.0, -2.0)), (-2.3, (0.0, 0.5)), (math.pi, (3.0, 3.0))]
)
def test_rigid_motion_invariance(any_scene: Scene, angle: float, offset) -> None:
    moved = any_scene.transformed(angle, offset)
    th = torus_grid(30)
    for sheet in SHEETS:
        for mu in (0.0, 0.25):
            a = analyse(any_scene, th, sheet=sheet, mu=mu)
            b = analyse(moved, th + angle, sheet=sheet, mu=mu)
            assert a.solvable.sum() > 50
            _compare_invariant(b, a, INVARIANT, _robust_mask(a))
            np.testing.assert_allclose(
                wrap_angle(b.pose[..., 2] - a.pose[..., 2] - angle)[a.solvable], 0, atol=1e-9
            )


@pytest.mark.parametrize("angle", [0.6, -2.3])
def test_rigid_motion_without_rotating_gravity(any_scene: Scene, angle: float) -> None:
    moved = any_scene.transformed(angle, (0.4, -1.1))
    fixed_g = dataclasses.replace(moved, gravity=any_scene.gravity)
    g_vec = np.asarray(any_scene.gravity.vector)
    # the same physics seen from the original frame: gravity turned back by -angle
    back = dataclasses.replace(
        any_scene,
        gravity=Gravity(any_scene.gravity.magnitude, rot(-angle) @ any_scene.gravity.direction),
    )
    th = torus_grid(20)
    for sheet in SHEETS:
        for mu in (0.0, 0.3):
            a = analyse(back, th, sheet=sheet, mu=mu)
            b = analyse(fixed_g, th + angle, sheet=sheet, mu=mu)
            _compare_invariant(b, a, INVARIANT, _robust_mask(a))
            rotated = analyse(moved, th + angle, sheet=sheet, mu=mu)
            # kinematics do not see gravity
            m = _robust_mask(a)
            np.testing.assert_allclose(b.det_wn[m], rotated.det_wn[m], rtol=1e-12)
            np.testing.assert_allclose(b.xi[m], rotated.xi[m], rtol=1e-10, atol=1e-10)
            # torques do: they follow the formula with the unrotated gravity vector
            idx = np.argwhere(m)[:15]
            assert idx.shape[0] > 5
            for i, j in idx:
                thm = th[i, j] + angle
                geo = ref_geometry(fixed_g, thm, b.pose[i, j])
                sx = np.sign(b.xi[i, j])
                gext = ref_external_wrench(fixed_g, g_vec)
                cn = ref_normal_forces(geo, sx, gext, mu)
                ct = -mu * sx * cn
                np.testing.assert_allclose(b.normal_forces[i, j], cn, rtol=1e-9, atol=1e-9)
                tau = ref_torques(fixed_g, thm, geo, cn, ct, g_vec)
                np.testing.assert_allclose(b.joint_torques[i, j], tau, rtol=1e-9, atol=1e-9)
            diff = np.abs(b.joint_torques[m] - rotated.joint_torques[m])
            assert np.max(diff) > 1e-3, "gravity direction must matter"


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    scene=scenes(),
    angle=st.floats(-math.pi, math.pi, allow_nan=False),
    offset=st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)),
    mu=st.floats(0.0, 1.0),
)
def test_rigid_motion_invariance_random_scenes(scene, angle, offset, mu) -> None:
    """Random scenes (some with an extra external wrench, which turns with the scene)."""
    moved = scene.transformed(angle, offset)
    a0 = scene.window
    assert moved.window.theta1 == pytest.approx(
        (a0.theta1[0] + math.degrees(angle), a0.theta1[1] + math.degrees(angle))
    )
    th = torus_grid(24)
    for sheet in SHEETS:
        a = analyse(scene, th, sheet=sheet, mu=mu)
        b = analyse(moved, th + angle, sheet=sheet, mu=mu)
        _compare_invariant(b, a, INVARIANT, _robust_mask(a))


# ----------------------------------------------------------------------------
# 7b. change of units: every length, or every force, times a constant
# ----------------------------------------------------------------------------

#: Factors of the change-of-units tests (issue 11: 1e6 or 1e-9 turned points singular).
UNIT_FACTORS = (1e-6, 1e-3, 1e3, 1e6)


def _random_angles(scene: Scene, n: int, seed: int) -> np.ndarray:
    """``n`` random joint angles (radians): half inside the scene's analysis window, where
    its valid region is, half anywhere on the torus."""
    rng = np.random.default_rng(seed)
    w = scene.window
    lo = np.radians([w.theta1[0], w.theta2[0]])
    hi = np.radians([w.theta1[1], w.theta2[1]])
    inside = rng.uniform(lo, hi, (n // 2, 2))
    anywhere = rng.uniform(-math.pi, math.pi, (n - n // 2, 2))
    return np.concatenate([inside, anywhere])


def _check_units(a: GraspAnalysis, b: GraspAnalysis, length: float, force: float) -> None:
    """``b`` is ``a`` in units where lengths are ``length`` times and forces ``force``
    times larger: identical labels, scale-free quantities equal, the rest scaled."""
    changed = int((a.label != b.label).sum())
    assert changed == 0, f"{changed} of {a.label.size} labels changed"
    np.testing.assert_array_equal(a.solvable, b.solvable)
    m = _robust_mask(a)
    for name, factor in (
        ("det_wn", length),
        ("frictionless_normal_forces", force),
        ("normal_forces", force),
        ("tangential_forces", force),
        ("xi", length),
        ("mu_max", 1.0),
        ("velocity_margin_deg", 1.0),
        ("joint_torques", force * length),
    ):
        x, y = getattr(a, name)[m] * factor, getattr(b, name)[m]
        scale = float(np.max(np.abs(np.nan_to_num(x, posinf=0.0)), initial=0.0))
        np.testing.assert_allclose(y, x, rtol=1e-8, atol=1e-10 * scale, err_msg=name)
    np.testing.assert_allclose(
        b.pose[m][:, :2],
        a.pose[m][:, :2] * length,
        rtol=1e-9,
        atol=1e-9 * length * max(1.0, float(np.abs(a.pose[m][:, :2]).max(initial=0.0))),
    )
    np.testing.assert_allclose(b.pose[m][:, 2], a.pose[m][:, 2], rtol=0, atol=1e-9)


@pytest.mark.parametrize("force", (1e-6, 1.0, 1e6))
@pytest.mark.parametrize("length", UNIT_FACTORS)
def test_labels_do_not_depend_on_units(any_scene: Scene, length: float, force: float) -> None:
    """4000 random joint angles on both sheets: not one label changes when every length
    (gravity's moment arms and the centre of mass included) is multiplied by 1e-6 .. 1e6,
    and every force by 1e-6 .. 1e6; mu_max and the margin do not change, the rest scales."""
    scaled = scaled_scene(any_scene, length, force)
    assert scaled.length_scale == pytest.approx(any_scene.length_scale * length, rel=1e-12)
    th = _random_angles(any_scene, 4000, seed=11)
    for sheet in SHEETS:
        a = analyse(any_scene, th, sheet=sheet, mu=0.3)
        b = analyse(scaled, th, sheet=sheet, mu=0.3)
        assert a.solvable.sum() > 100
        _check_units(a, b, length, force)


@pytest.mark.parametrize("length", (1e-9, *UNIT_FACTORS))
def test_worked_example_is_not_singular_in_other_units(scene: Scene, length: float) -> None:
    """Issue 11: with the default scene in micrometres (or nanometres), (105, 75) was
    "singular" on both sheets; it is valid on "+" and unstable on "-" in any unit."""
    scaled = scaled_scene(scene, length)
    th = np.radians([105.0, 75.0])
    assert int(analyse(scaled, th, sheet="+").label) == VALID
    assert int(analyse(scaled, th, sheet="-").label) == UNSTABLE


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    scene=scenes(),
    length=st.sampled_from(UNIT_FACTORS),
    force=st.sampled_from((1e-6, 1e-3, 1.0, 1e3, 1e6)),
    seed=st.integers(0, 2**16),
)
def test_labels_do_not_depend_on_units_random_scenes(scene, length, force, seed) -> None:
    th = np.concatenate([torus_grid(30).reshape(-1, 2), _random_angles(scene, 1000, seed)])
    scaled = scaled_scene(scene, length, force)
    for sheet in SHEETS:
        _check_units(
            analyse(scene, th, sheet=sheet, mu=0.2),
            analyse(scaled, th, sheet=sheet, mu=0.2),
            length,
            force,
        )


# ----------------------------------------------------------------------------
# 8. random scenes (Hypothesis)
# ----------------------------------------------------------------------------

_FLOAT_FIELDS = (
    "pose",
    "det_wn",
    "contact_points",
    "frictionless_normal_forces",
    "normal_forces",
    "tangential_forces",
    "xi",
    "mu_max",
    "velocity_margin_deg",
    "joint_torques",
)


def ref_labels(scene: Scene, r: GraspAnalysis, tol: Tolerances = DEFAULT_TOLERANCES):
    """Labels 1-4 by docs/mechanics.md, labels from the C-functions, the link frames, the
    columns of W_n and the frictionless forces (NaN compares False: unsolvable -> 1)."""
    fr = contact_frames(scene, r.theta)
    f = c_functions(scene, r.theta, r.pose)
    extent = ((r.contact_points - fr.base) * fr.direction).sum(-1)
    slack = tol.geometry * scene.length_scale
    geom_ok = (
        (f[..., 1] >= -slack)
        & (f[..., 2] >= -slack)
        & (extent >= -slack)
        & (extent <= fr.length + slack)
    ).all(-1)
    lever = r.contact_points - r.pose[..., None, :2]
    moment = lever[..., 0] * fr.normal[..., 1] - lever[..., 1] * fr.normal[..., 0]
    # W_n with lengths in units of the scene's size (the largest spread of the hand's
    # points or of the vertices, or finger length): columns (n_i ; (r_i x n_i) / l)
    hand_pts = np.array([scene.palm.start, scene.palm.end, *(f.joint for f in scene.fingers)])
    ell = max(
        float(np.ptp(hand_pts, axis=0).max()),
        float(np.ptp(scene.object.vertices, axis=0).max()),
        *(f.length for f in scene.fingers),
    )
    norms = np.sqrt(1.0 + (moment / ell) ** 2).prod(-1)  # |n_i| = 1
    lab = np.full(r.label.shape, VALID, dtype=np.int8)
    lab[(r.frictionless_normal_forces < 0).any(-1)] = UNSTABLE
    lab[np.abs(r.det_wn) / ell <= tol.det * norms] = SINGULAR
    lab[~(r.solvable & geom_ok)] = INFEASIBLE
    return lab


def _check_total(scene: Scene, th: np.ndarray, sheet: str, mu: float, w: np.ndarray) -> int:
    """analyse() on a batch: no exception, no warning, consistent labels and NaNs."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = analyse(scene, th, sheet=sheet, mu=mu, joint_velocity=w)
        r0 = analyse(scene, th, sheet=sheet)
    assert set(np.unique(r.label)) <= {1, 2, 3, 4}
    np.testing.assert_array_equal(r.label, r0.label)  # labels are frictionless
    np.testing.assert_array_equal(r.label, ref_labels(scene, r))
    assert np.all(r.label[~r.solvable] == INFEASIBLE)
    for name in _FLOAT_FIELDS:
        arr = getattr(r, name)
        nan = np.isnan(arr).reshape(th.shape[0], -1)
        assert np.array_equal(nan.any(-1), ~r.solvable), name
        assert np.array_equal(nan.all(-1), ~r.solvable), name
    for name in ("pose", "det_wn", "contact_points", "xi", "velocity_margin_deg"):
        assert np.all(np.isfinite(getattr(r, name)[r.solvable])), name
    assert np.all(r.mu_max[r.solvable] >= 0)
    m = r.velocity_margin_deg[r.solvable]
    assert np.all((m >= 0) & (m <= 90))
    valid = r.label == VALID
    assert np.all(r.frictionless_normal_forces[valid] > 0)
    if valid.any():
        # a valid grasp: contacts on their lines and the object on the free side
        f = c_functions(scene, th[valid], r.pose[valid])
        slack = 1e-9 * scene.length_scale
        assert np.all(np.abs(f[..., 0]) <= slack)
        assert np.all(f[..., 1:] >= -slack)
    return int(valid.sum())


_EXTRA_THETA = arrays(
    np.float64,
    st.tuples(st.integers(0, 20), st.just(2)),
    elements=st.floats(-20.0, 20.0, allow_nan=False, allow_infinity=False),
)


@HYPO
@given(
    scene=scenes(),
    extra=_EXTRA_THETA,
    sheet=st.sampled_from(SHEETS),
    mu=st.floats(0.0, 1.5, allow_nan=False),
    velocity_angle=st.floats(-math.pi, math.pi, allow_nan=False),
)
def test_random_scenes_are_total(scene, extra, sheet, mu, velocity_angle) -> None:
    th = np.concatenate([torus_grid(36).reshape(-1, 2), extra])
    w = np.array([math.cos(velocity_angle), math.sin(velocity_angle)])
    _check_total(scene, th, sheet, mu, w)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    scene=near_default_scenes(),
    extra=_EXTRA_THETA,
    mu=st.floats(0.0, 1.5, allow_nan=False),
    velocity_angle=st.floats(-math.pi, math.pi, allow_nan=False),
)
def test_random_graspable_scenes_are_total(scene, extra, mu, velocity_angle) -> None:
    """Perturbed default scenes, so that the valid-grasp properties are exercised."""
    th = np.concatenate([torus_grid(48).reshape(-1, 2), extra])
    w = np.array([math.cos(velocity_angle), math.sin(velocity_angle)])
    assert sum(_check_total(scene, th, sheet, mu, w) for sheet in SHEETS) > 0


def test_labels_with_a_wide_singular_tolerance(scene) -> None:
    """tol.det decides label 2 exactly as docs/mechanics.md, labels says, below label 1."""
    th = torus_grid(90)
    counts = np.zeros(5, dtype=int)
    for det_tol in (1e-9, 0.02, 0.2):
        tol = Tolerances(det=det_tol)
        for sheet in SHEETS:
            r = analyse(scene, th, sheet=sheet, tol=tol)
            np.testing.assert_array_equal(r.label, ref_labels(scene, r, tol))
            np.testing.assert_array_equal(r.label, grasp_labels(scene, th, sheet=sheet, tol=tol))
            if det_tol == 0.2:
                counts += np.bincount(r.label.ravel(), minlength=5)
    assert counts[SINGULAR] > 0 and counts[VALID] > 0 and counts[UNSTABLE] > 0


# ----------------------------------------------------------------------------
# 9. mu_max
# ----------------------------------------------------------------------------


def test_mu_max_against_direct_solves_and_polynomial_roots(any_scene, valid_points) -> None:
    w = nominal(any_scene)
    gext = ref_external_wrench(any_scene)
    checked = finite = 0
    for sheet, pts in valid_points.items():
        for th in pts:
            r = analyse(any_scene, th, sheet=sheet)
            assert int(r.label) == VALID
            geo = ref_geometry(any_scene, th, r.pose)
            sx = np.sign(r.xi)
            mm = float(r.mu_max)
            ref = ref_mu_max(geo, sx, gext)
            if math.isinf(ref):
                assert math.isinf(mm)
            else:
                assert mm == pytest.approx(ref, rel=1e-9)
            # c_n stays positive on (0, mu_max) and a component turns negative after it
            top = mm * (1 - 1e-6) if math.isfinite(mm) else 10.0
            for m in np.linspace(0.0, top, 25):
                assert np.all(ref_normal_forces(geo, sx, gext, m) > 0), (sheet, th, m)
            if math.isfinite(mm):
                finite += 1
                assert np.any(ref_normal_forces(geo, sx, gext, mm * (1 + 1e-6)) < 0)
            # the Xi used is the one of the nominal direction
            np.testing.assert_allclose(r.joint_velocity, w, rtol=1e-15)
            checked += 1
    assert checked >= 3 and finite >= 1


@pytest.mark.parametrize(
    "mu", [(0.2, 0.4, 0.1), (0.5, 0.0, 0.25), (0.3, 0.0, 0.0), (0.0, 0.0, 0.7)]
)
def test_mu_max_with_per_contact_friction(any_scene, valid_points, mu) -> None:
    """Per-contact friction mu = s r: mu_max is the largest scale s of the ratio r that
    keeps every contact sliding (direct solves and polynomial roots with diag(sign r));
    forces at mu are the direct solve's, friction forces -mu_i sign(xi_i) c_n,i. Zero
    entries of r make beta a quadratic or a line in s: still exact."""
    mu = np.asarray(mu)
    ratio = mu / mu.max()
    gext = ref_external_wrench(any_scene)
    checked = 0
    for sheet, pts in valid_points.items():
        for th in pts:
            r = analyse(any_scene, th, sheet=sheet, mu=mu)
            geo = ref_geometry(any_scene, th, r.pose)
            sr = np.sign(r.xi) * ratio
            ref = ref_mu_max(geo, sr, gext)
            mm = float(r.mu_max)
            if math.isinf(ref):
                assert math.isinf(mm) or mm > 1e8, (sheet, th, mm)
            else:
                assert mm == pytest.approx(ref, rel=1e-9), (sheet, th)
            cn = ref_normal_forces(geo, sr, gext, float(mu.max()))
            np.testing.assert_allclose(r.normal_forces, cn, rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(
                r.tangential_forces, -mu * np.sign(r.xi) * cn, rtol=1e-9, atol=1e-12
            )
            checked += 1
    assert checked >= 3


def test_mu_max_zero_where_a_contact_rolls(any_scene, valid_points) -> None:
    done = 0
    for sheet, pts in valid_points.items():
        for th in pts[:3]:
            k = sliding_velocity_matrix(any_scene, th, sheet=sheet)
            for i in range(3):
                for sign in (1.0, -1.0):
                    w = sign * (J @ k[i])  # orthogonal to row K_i: contact i rolls
                    r = analyse(any_scene, th, sheet=sheet, mu=0.2, joint_velocity=w)
                    assert abs(float(r.xi[i])) <= 1e-12 * np.linalg.norm(k[i])
                    assert float(r.mu_max) == 0.0
                    assert float(r.velocity_margin_deg) == 0.0
                    assert float(r.tangential_forces[i]) == 0.0
                    # a slightly different direction slides again: mu_max > 0
                    w2 = rot(1e-3) @ w
                    r2 = analyse(any_scene, th, sheet=sheet, joint_velocity=w2)
                    if (np.abs(r2.xi) > 1e-9).all():
                        assert float(r2.mu_max) > 0
                        assert float(r2.velocity_margin_deg) > 0
                    done += 1
    assert done >= 6


def test_mu_max_depends_on_direction_only(scene) -> None:
    a = analyse(scene, THETA_WORKED, sheet="+", joint_velocity=[2.0, 2.0])
    b = analyse(scene, THETA_WORKED, sheet="+", joint_velocity=[1.0, 1.0])
    c = analyse(scene, THETA_WORKED, sheet="+", joint_velocity=[-1.0, -1.0])
    assert float(a.mu_max) == float(b.mu_max)
    np.testing.assert_allclose(c.xi, -b.xi, rtol=1e-14)
    assert float(c.velocity_margin_deg) == pytest.approx(float(b.velocity_margin_deg))


# ----------------------------------------------------------------------------
# 10. sliding velocities by finite differences
# ----------------------------------------------------------------------------


def _fd_relative_velocity(scene, theta, w, sheet, h=1e-6):
    """Central difference of (object point - hand point) at each contact along +/- h w.

    The object's material point is the contact vertex (fixed in the object frame); the
    hand's is the link point that coincides with it at ``theta`` (fixed on the link).
    Returns (velocity (3, 2), tangents (3, 2), normals (3, 2)).
    """
    g0 = sheet_geometry(scene, theta, sheet=sheet)
    c0 = g0.contact_points
    geo0 = ref_geometry(scene, theta, g0.pose)
    out = np.zeros((2, 3, 2))
    for s_idx, s in enumerate((1.0, -1.0)):
        th = theta + s * h * w
        g = sheet_geometry(scene, th, sheet=sheet)
        obj = g.contact_points
        for i, fr in enumerate(geo0.frames):
            if fr.finger is None:
                hand = c0[i]
            else:
                b = np.asarray(scene.fingers[fr.finger].joint)
                along = fr.u @ (c0[i] - b)
                ang = th[fr.finger]
                hand = b + along * np.array([math.cos(ang), math.sin(ang)])
            out[s_idx, i] = obj[i] - hand
    vel = (out[0] - out[1]) / (2 * h)
    return (
        vel,
        np.array([fr.t for fr in geo0.frames]),
        np.array([fr.n for fr in geo0.frames]),
    )


def test_xi_finite_differences_worked_example(scene) -> None:
    vel, t, n = _fd_relative_velocity(scene, THETA_WORKED, W_UNIT, "+")
    xi_fd = (vel * t).sum(-1)
    r = analyse(scene, THETA_WORKED, sheet="+", joint_velocity=W_UNIT)
    np.testing.assert_allclose(r.xi, xi_fd, atol=1e-6)
    assert_table(xi_fd, ("-1.6218", "0.3719", "-1.7167"))
    np.testing.assert_allclose((vel * n).sum(-1), 0.0, atol=1e-6)  # contacts are kept


def test_xi_finite_differences(any_scene, valid_points) -> None:
    rng = np.random.default_rng(9)
    count = 0
    for sheet, pts in valid_points.items():
        for th in pts:
            for w in (nominal(any_scene), unit(rng.normal(size=2))):
                vel, t, n = _fd_relative_velocity(any_scene, th, w, sheet)
                r = analyse(any_scene, th, sheet=sheet, joint_velocity=w)
                np.testing.assert_allclose(r.xi, (vel * t).sum(-1), atol=1e-6)
                np.testing.assert_allclose((vel * n).sum(-1), 0.0, atol=1e-6)
                # and the matrix K against docs/mechanics.md (sliding velocities), from the parts
                k_ref = ref_sliding_matrix(any_scene, th, r.pose)
                k = sliding_velocity_matrix(any_scene, th, sheet=sheet)
                np.testing.assert_allclose(k, k_ref, rtol=1e-9, atol=1e-10)
                count += 1
    assert count >= 6


# ----------------------------------------------------------------------------
# 11. velocity margin by brute force
# ----------------------------------------------------------------------------

SWEEP_DEG = 1e-3


def _brute_margin_deg(k: np.ndarray, w: np.ndarray) -> float:
    """Smallest |delta| (on a 1e-3 degree grid) at which sign(K w(delta)) changes."""
    base = math.atan2(w[1], w[0])
    steps = np.arange(1, round(90.0 / SWEEP_DEG) + 2) * SWEEP_DEG
    ref = np.sign(k @ w)
    best = math.inf
    for direction in (1.0, -1.0):
        a = base + direction * np.radians(steps)
        dirs = np.stack([np.cos(a), np.sin(a)], -1)
        changed = (np.sign(dirs @ k.T) != ref).any(-1)
        first = np.flatnonzero(changed)
        if first.size:
            best = min(best, float(steps[first[0]]))
    return best


def test_velocity_margin_brute_force(any_scene, valid_points) -> None:
    rng = np.random.default_rng(13)
    count = 0
    for sheet, pts in valid_points.items():
        for th in pts:
            k = sliding_velocity_matrix(any_scene, th, sheet=sheet)
            for w in (nominal(any_scene), unit(rng.normal(size=2))):
                margin = float(
                    analyse(any_scene, th, sheet=sheet, joint_velocity=w).velocity_margin_deg
                )
                brute = _brute_margin_deg(k, w)
                # the first changed sample lies within one step beyond the true edge
                assert brute - SWEEP_DEG - 1e-9 <= margin <= brute + 1e-9, (margin, brute)
                count += 1
    assert count >= 6


# ----------------------------------------------------------------------------
# 12. force and moment balance with friction; torques
# ----------------------------------------------------------------------------


def _check_balance(scene: Scene, theta: np.ndarray, sheet: str, mu: float, w) -> None:
    r = analyse(scene, theta, sheet=sheet, mu=mu, joint_velocity=w)
    geo = ref_geometry(scene, theta, r.pose)
    gext = ref_external_wrench(scene)
    cn, ct = r.normal_forces, r.tangential_forces
    scale = 1.0 + np.max(np.abs(cn))
    resid = geo.wn @ cn + geo.wt @ ct + gext
    assert np.max(np.abs(resid)) <= 1e-9 * scale, resid
    np.testing.assert_allclose(ct, -mu * np.sign(r.xi) * cn, rtol=1e-15, atol=0)
    tau = ref_torques(scene, theta, geo, cn, ct)
    np.testing.assert_allclose(r.joint_torques, tau, rtol=1e-9, atol=1e-9 * scale)


def test_force_balance_and_torques(any_scene, valid_points) -> None:
    rng = np.random.default_rng(17)
    for sheet, pts in valid_points.items():
        for th in pts:
            _check_balance(any_scene, th, sheet, float(rng.uniform(0, 1)), None)
    # anywhere a pose exists (also unstable / infeasible), any direction
    for th in solvable_samples(any_scene, 200, 19, min_det=0.05)[:12]:
        for sheet in SHEETS:
            w = unit(rng.normal(size=2))
            _check_balance(any_scene, th, sheet, float(rng.uniform(0, 1)), w)


@HYPO
@given(scene=scenes(), seed=st.integers(0, 2**32 - 1), mu=st.floats(0.0, 1.0))
def test_force_balance_random_scenes(scene, seed, mu) -> None:
    for th in solvable_samples(scene, 100, seed, min_det=0.05)[:3]:
        for sheet in SHEETS:
            _check_balance(scene, th, sheet, mu, None)


def test_link_weight_term_default_gravity(scene) -> None:
    """With g = (0, -|g|) the weight term is m |g| l cos(theta) (docs/mechanics.md, forces
    and torques with friction)."""
    r = analyse(scene, THETA_WORKED, sheet="+")
    geo = ref_geometry(scene, THETA_WORKED, r.pose)
    contact = np.zeros(2)
    for i, fr in enumerate(geo.frames):
        if fr.finger is not None:
            lever = geo.points[i] - scene.fingers[fr.finger].joint
            f = r.normal_forces[i] * fr.n
            contact[fr.finger] += lever[0] * f[1] - lever[1] * f[0]
    weight = np.array(
        [
            f.link_mass * 9.81 * f.link_center * math.cos(t)
            for f, t in zip(scene.fingers, THETA_WORKED, strict=True)
        ]
    )
    np.testing.assert_allclose(r.joint_torques, contact + weight, rtol=1e-12, atol=1e-12)


# ----------------------------------------------------------------------------
# 14. argument errors
# ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"theta": [1.0, 2.0, 3.0]}, r"joint angles.*\(3,\)"),
        ({"theta": 1.0}, r"joint angles.*shape"),
        ({"theta": np.zeros((4, 3))}, r"joint angles.*\(4, 3\)"),
        ({"theta": [0.5, np.nan]}, r"joint angles.*finite"),
        ({"theta": [[0.5, 0.1], [np.inf, 0.2]]}, r"joint angles.*finite"),
        ({"sheet": "x"}, r"sheet.*'x'"),
        ({"sheet": "+-"}, r"sheet"),
        ({"mu": -0.1}, r"mu.*-0\.1"),
        ({"mu": float("nan")}, r"mu"),
        ({"joint_velocity": [0.0, 0.0]}, r"joint velocity.*non-zero"),
        ({"joint_velocity": [1.0, 2.0, 3.0]}, r"joint velocity.*shape"),
        ({"joint_velocity": [np.inf, 1.0]}, r"joint velocity.*finite"),
    ],
)
def test_argument_errors(scene, kwargs, match) -> None:
    args = {"theta": THETA_WORKED, "sheet": "+", **kwargs}
    with pytest.raises(ConfigurationError, match=match) as info:
        analyse(scene, args.pop("theta"), **args)
    assert isinstance(info.value, ValueError) and isinstance(info.value, DexplanError)


@pytest.mark.parametrize("theta_shape", [(4, 2), (2,)])
def test_joint_velocity_batch_not_matching_theta(scene, theta_shape) -> None:
    """A (5, 2) batch of directions against 4 (or 1) joint-angle pairs: the result must be
    either well defined (batch (5,) for the single theta, one direction per theta) or a
    ConfigurationError naming the joint velocity, never a bare NumPy broadcasting error."""
    th = np.broadcast_to(THETA_WORKED, theta_shape)
    w = np.stack([np.ones(5), np.linspace(0.5, 2.0, 5)], -1)
    try:
        r = analyse(scene, th, sheet="+", joint_velocity=w)
    except ConfigurationError as exc:
        assert "joint velocity" in str(exc)
        return
    assert theta_shape == (2,), "4 angles with 5 directions cannot be paired"
    for k in range(5):
        one = analyse(scene, THETA_WORKED, sheet="+", joint_velocity=w[k])
        np.testing.assert_allclose(r.xi[k], one.xi, rtol=1e-13)
        np.testing.assert_allclose(r.mu_max[k], one.mu_max, rtol=1e-13)


def test_the_sheets_meet_on_the_fold(scene) -> None:
    """Where solvability ends (C^2 = A^2 + B^2) the two sheets' poses meet and det W_n -> 0:
    label 2 there under a det tolerance wider than the distance to the fold."""
    t2 = np.radians(np.linspace(40.0, 140.0, 4001))
    th = np.stack([np.full_like(t2, math.radians(105.0)), t2], -1)
    g = sheet_geometry(scene, th, sheet="+")
    edge = np.flatnonzero(np.diff(g.solvable.astype(int)) != 0)
    assert edge.size > 0
    k = int(edge[0])
    lo, hi = (th[k, 1], th[k + 1, 1]) if g.solvable[k] else (th[k + 1, 1], th[k, 1])
    for _ in range(200):  # bisection onto the fold
        mid = 0.5 * (lo + hi)
        if bool(sheet_geometry(scene, np.array([th[0, 0], mid]), sheet="+").solvable):
            lo = mid
        else:
            hi = mid
    p = np.array([th[0, 0], lo])
    gp, gm = (sheet_geometry(scene, p, sheet=s) for s in SHEETS)
    assert 0 <= float(gp.det_wn) < 1e-6 and -1e-6 < float(gm.det_wn) <= 0
    np.testing.assert_allclose(gp.pose, gm.pose, atol=1e-6)
    tol = Tolerances(det=1e-5)
    for sheet in SHEETS:
        r = analyse(scene, p, sheet=sheet, tol=tol)
        assert int(r.label) in (INFEASIBLE, SINGULAR)
        np.testing.assert_array_equal(r.label, ref_labels(scene, r, tol))
        r = analyse(scene, p, sheet=sheet)
        np.testing.assert_array_equal(r.label, ref_labels(scene, r))


@pytest.mark.parametrize("size", [1e-320, 1e-170, 1e-30, 1e30, 1e160, 1e300, 1.7e308])
def test_joint_velocity_of_any_finite_size_is_normalised(scene, size: float) -> None:
    """Issue 11: (1e160, 1e160) gave a zero unit velocity (the sum of squares overflowed)
    and so mu_max 0 and margin 0; (1e-170, 1e-170) was refused as zero (it underflowed).
    Only the direction matters, so every finite non-zero size gives the same answer."""
    ref = analyse(scene, THETA_WORKED, sheet="+", joint_velocity=[1.0, 2.0])
    for w, direction in (([size / 2, size], [1.0, 2.0]), ([-size, size / 2], [-2.0, 1.0])):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            r = analyse(scene, THETA_WORKED, sheet="+", joint_velocity=w)
        np.testing.assert_allclose(r.joint_velocity, unit(direction), rtol=1e-15)
    r = analyse(scene, THETA_WORKED, sheet="+", joint_velocity=[size / 2, size])
    np.testing.assert_allclose(r.joint_velocity, ref.joint_velocity, rtol=1e-15)
    assert float(r.mu_max) == pytest.approx(float(ref.mu_max), rel=1e-12)
    assert float(r.velocity_margin_deg) == pytest.approx(float(ref.velocity_margin_deg), rel=1e-9)
    assert float(r.mu_max) > 0 and float(r.velocity_margin_deg) > 0
    # the nominal velocity of a scene, too
    nominal = dataclasses.replace(
        scene, window=dataclasses.replace(scene.window, nominal_joint_velocity=(size / 2, size))
    )
    n = analyse(nominal, THETA_WORKED, sheet="+")
    np.testing.assert_allclose(n.joint_velocity, ref.joint_velocity, rtol=1e-15)


@pytest.mark.parametrize(
    "w,match",
    [
        ([0.0, 0.0], "non-zero"),
        ([-0.0, 0.0], "non-zero"),
        ([np.nan, 1.0], "finite"),
        ([1.0, -np.inf], "finite"),
        ([[1.0, 1.0], [0.0, 0.0]], "non-zero"),
    ],
)
def test_only_zero_nan_and_inf_joint_velocities_are_refused(scene, w, match) -> None:
    with pytest.raises(ConfigurationError, match=match) as info:
        analyse(scene, THETA_WORKED, sheet="+", joint_velocity=w)
    assert "np." not in str(info.value)
