"""Closed-form poses on both sheets: residuals, sheet signs, agreement with numerical
solvers, uniqueness of the two solutions, rigid-motion behaviour."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import fsolve

from dexplan.mechanics import (
    DET_TOL,
    SHEETS,
    c_functions,
    contact_frames,
    contact_points,
    normal_wrench_matrix,
    object_pose,
    sheet_geometry,
    tangential_wrench_matrix,
    wrap_angle,
)
from dexplan.model import Scene
from strategies import link_frame, pose_residuals, ref_geometry, rot, scenes, torus_grid

#: |F_i1| of the closed-form pose: coordinates are O(10), so rounding gives ~1e-14.
RESIDUAL_TOL = 1e-10

HYPO = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def solvable_samples(scene: Scene, n: int = 400, seed: int = 1) -> np.ndarray:
    """Random joint angles (radians) over the whole torus where both sheets have a pose."""
    rng = np.random.default_rng(seed)
    th = rng.uniform(-math.pi, math.pi, (n, 2))
    ok = sheet_geometry(scene, th, sheet="+").solvable
    return th[ok]


def _not_singular(g) -> np.ndarray:
    norms = np.sqrt(1.0 + g.moment_n**2).prod(-1)
    return g.solvable & (np.abs(g.det_wn) > DET_TOL * norms)


# ----------------------------------------------------------------------------
# 3. residuals
# ----------------------------------------------------------------------------


def _check_residuals(scene: Scene, th: np.ndarray) -> int:
    checked = 0
    for sheet in SHEETS:
        g = sheet_geometry(scene, th, sheet=sheet)
        assert np.all(g.solvable), "solvability must not depend on the sheet"
        f = c_functions(scene, th, g.pose)
        assert f.shape == (*th.shape[:-1], 3, 3)
        assert np.max(np.abs(f[..., 0])) <= RESIDUAL_TOL
        # the SheetGeometry's own C-functions agree with the free-pose ones
        np.testing.assert_allclose(g.c_functions, f, rtol=0, atol=1e-12)
        checked += th.shape[0]
    return checked


def test_pose_residuals_default_scene(scene: Scene) -> None:
    th = solvable_samples(scene)
    assert th.shape[0] > 50
    _check_residuals(scene, th)


def test_pose_residuals_example_scenes(any_scene: Scene) -> None:
    th = solvable_samples(any_scene, seed=2)
    assert th.shape[0] > 50
    _check_residuals(any_scene, th)


@HYPO
@given(scene=scenes(), seed=st.integers(0, 2**32 - 1))
def test_pose_residuals_random_scenes(scene: Scene, seed: int) -> None:
    th = solvable_samples(scene, n=200, seed=seed)
    if th.shape[0]:
        _check_residuals(scene, th)
        # an independent residual: n_i . (V_a - p_i) from the scene's parts
        for sheet in SHEETS:
            pose = object_pose(scene, th[0], sheet=sheet)
            res = pose_residuals(scene, th[0], pose)
            assert np.max(np.abs(res)) <= RESIDUAL_TOL


def test_pose_unsolvable_is_nan_and_phi_in_range(scene: Scene) -> None:
    th = torus_grid(60).reshape(-1, 2)
    for sheet in SHEETS:
        g = sheet_geometry(scene, th, sheet=sheet)
        assert g.solvable.any() and not g.solvable.all()
        pose = object_pose(scene, th, sheet=sheet)
        assert np.array_equal(np.isnan(pose).any(-1), ~g.solvable)
        assert np.array_equal(np.isnan(pose).all(-1), ~g.solvable)
        phi = pose[g.solvable, 2]
        assert np.all(phi > -math.pi) and np.all(phi <= math.pi)
        for field in ("det_wn", "f_next", "f_prev", "extent", "rx"):
            arr = getattr(g, field)
            bad = np.isnan(arr) if arr.ndim == 1 else np.isnan(arr).any(-1)
            assert np.array_equal(bad, ~g.solvable), field


def test_parallel_normals_have_no_pose(scene: Scene) -> None:
    # both fingers along the palm: all three normals vertical, no isolated pose
    th = np.array([[0.0, 0.0], [0.0, math.pi], [math.pi, 0.0], [math.pi, math.pi]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        g = sheet_geometry(scene, th, sheet="+")
    assert not g.solvable.any()
    assert np.isnan(g.pose).all()


def test_wrap_angle() -> None:
    a = np.array([-3 * math.pi, -math.pi, -0.5, 0.0, math.pi, 2.5 * math.pi, 7.0])
    w = wrap_angle(a)
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    assert w[1] == pytest.approx(math.pi)


def test_contact_points_and_frames_match_reference(any_scene: Scene) -> None:
    th = solvable_samples(any_scene, n=60, seed=3)[:10]
    fr = contact_frames(any_scene, th)
    for sheet in SHEETS:
        g = sheet_geometry(any_scene, th, sheet=sheet)
        cp = contact_points(any_scene, g.pose)
        np.testing.assert_allclose(cp, g.contact_points, rtol=0, atol=1e-12)
        for k in range(th.shape[0]):
            ref = ref_geometry(any_scene, th[k], g.pose[k])
            np.testing.assert_allclose(cp[k], ref.points, rtol=0, atol=1e-12)
            for i in range(3):
                lf = link_frame(any_scene, th[k], i)
                np.testing.assert_allclose(fr.normal[k, i], lf.n, atol=1e-15)
                np.testing.assert_allclose(fr.direction[k, i], lf.u, atol=1e-15)
                np.testing.assert_allclose(fr.base[k, i], lf.p, atol=1e-15)
                assert fr.length[i] == pytest.approx(lf.length, rel=1e-15)
            # W_n and W_t against docs/mechanics.md, wrench matrices built from the parts
            np.testing.assert_allclose(
                normal_wrench_matrix(any_scene, th[k], sheet=sheet), ref.wn, atol=1e-12
            )
            np.testing.assert_allclose(
                tangential_wrench_matrix(any_scene, th[k], sheet=sheet), ref.wt, atol=1e-12
            )


# ----------------------------------------------------------------------------
# 4. sheets and the sign of det W_n
# ----------------------------------------------------------------------------


def _check_sheet_signs(scene: Scene, th: np.ndarray) -> None:
    for sheet, sign in (("+", 1.0), ("-", -1.0)):
        g = sheet_geometry(scene, th, sheet=sheet)
        ok = _not_singular(g)
        assert np.all(sign * g.det_wn[ok] > 0), sheet
        wn = normal_wrench_matrix(scene, th[g.solvable], sheet=sheet)
        np.testing.assert_allclose(g.det_wn[g.solvable], np.linalg.det(wn), rtol=1e-10, atol=1e-12)


def test_sheet_sign_of_det(any_scene: Scene) -> None:
    th = torus_grid(50).reshape(-1, 2)
    g = sheet_geometry(any_scene, th, sheet="+")
    assert _not_singular(g).sum() > 100
    _check_sheet_signs(any_scene, th)
    # the two sheets are distinct poses with opposite det (det = +/- sqrt(A^2+B^2-C^2))
    gp = sheet_geometry(any_scene, th, sheet="+")
    gm = sheet_geometry(any_scene, th, sheet="-")
    s = gp.solvable
    np.testing.assert_allclose(gp.det_wn[s], -gm.det_wn[s], rtol=1e-9, atol=1e-12)


@HYPO
@given(scene=scenes())
def test_sheet_sign_of_det_random_scenes(scene: Scene) -> None:
    _check_sheet_signs(scene, torus_grid(24).reshape(-1, 2))


def test_worked_example_sheets(scene: Scene) -> None:
    th = np.radians([105.0, 75.0])
    assert float(sheet_geometry(scene, th, sheet="+").det_wn) > 0
    assert float(sheet_geometry(scene, th, sheet="-").det_wn) < 0


# ----------------------------------------------------------------------------
# 5. closed form versus numerical solvers; exactly two solutions
# ----------------------------------------------------------------------------


def _consistency(scene: Scene, theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """det [N | d - R(phi)-terms]: zero iff N (x, y) = n_i . (p_i - R(phi) w_i) is solvable.

    Built from the link frames and object vertices, independently of the lambda formula.
    """
    frames = [link_frame(scene, theta, i) for i in range(3)]
    off = np.asarray(scene.object.vertices) - np.asarray(scene.object.center_of_mass)
    w = np.array([off[c.vertex] for c in scene.contacts])
    m = np.empty((*phi.shape, 3, 3))
    c, s = np.cos(phi), np.sin(phi)
    for i, fr in enumerate(frames):
        rw_x = c * w[i, 0] - s * w[i, 1]
        rw_y = s * w[i, 0] + c * w[i, 1]
        m[..., i, 0] = fr.n[0]
        m[..., i, 1] = fr.n[1]
        m[..., i, 2] = fr.n @ fr.p - (fr.n[0] * rw_x + fr.n[1] * rw_y)
    return np.linalg.det(m)


def _fsolve_cases(scene: Scene, seed: int) -> list[np.ndarray]:
    th = solvable_samples(scene, n=300, seed=seed)
    gp = sheet_geometry(scene, th, sheet="+")
    gm = sheet_geometry(scene, th, sheet="-")
    # well separated sheets (away from the fold) so each has its own basin
    sep = np.abs(wrap_angle(gp.phi - gm.phi))
    keep = sep > 0.2
    return list(th[keep][:12])


def test_closed_form_matches_fsolve(any_scene: Scene) -> None:
    rng = np.random.default_rng(7)
    cases = _fsolve_cases(any_scene, seed=11)
    assert len(cases) >= 5
    for th in cases:
        for sheet in SHEETS:
            q0 = object_pose(any_scene, th, sheet=sheet)
            start = q0 + rng.uniform(-0.02, 0.02, 3)
            sol, info, ier, msg = fsolve(
                lambda q, th=th: pose_residuals(any_scene, th, q),
                start,
                xtol=1e-13,
                full_output=True,
            )
            # ier 5 ("not making progress") is fsolve at rounding level, checked next
            assert ier in (1, 5), msg
            assert np.max(np.abs(info["fvec"])) <= 1e-12
            np.testing.assert_allclose(sol[:2], q0[:2], atol=1e-9)
            assert abs(float(wrap_angle(sol[2] - q0[2]))) <= 1e-9


def test_exactly_two_solutions_dense_phi_scan(any_scene: Scene) -> None:
    n = 20000
    phi = np.linspace(-math.pi, math.pi, n, endpoint=False)
    step = 2 * math.pi / n
    cases = _fsolve_cases(any_scene, seed=12)
    assert len(cases) >= 5
    for th in cases:
        h = _consistency(any_scene, th, phi)
        changes = np.flatnonzero(np.sign(h) != np.sign(np.roll(h, -1)))
        assert changes.size == 2, f"theta={np.degrees(th)}: {changes.size} roots"
        roots = phi[changes] + 0.5 * step
        for sheet in SHEETS:
            p = float(object_pose(any_scene, th, sheet=sheet)[2])
            assert np.min(np.abs(wrap_angle(roots - p))) <= step
            # and the consistency determinant vanishes at the closed-form phi
            assert abs(float(_consistency(any_scene, th, np.array(p)))) <= 1e-9
    # where the closed form says "no pose", the scan finds no root either
    rng = np.random.default_rng(5)
    th_all = rng.uniform(-math.pi, math.pi, (400, 2))
    bad = th_all[~sheet_geometry(any_scene, th_all, sheet="+").solvable][:5]
    assert bad.shape[0] > 0
    for th in bad:
        h = _consistency(any_scene, th, phi)
        assert np.all(np.sign(h) == np.sign(h[0]))


# ----------------------------------------------------------------------------
# 7 (geometry part). rigid motion
# ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "angle,offset", [(0.7, (1.5, -0.3)), (-2.1, (0.0, 4.0)), (math.pi, (0, 0))]
)
def test_rigid_motion_moves_pose(any_scene: Scene, angle: float, offset: tuple) -> None:
    moved = any_scene.transformed(angle, offset)
    th = solvable_samples(any_scene, n=100, seed=4)
    r = rot(angle)
    for sheet in SHEETS:
        g0 = sheet_geometry(any_scene, th, sheet=sheet)
        g1 = sheet_geometry(moved, th + angle, sheet=sheet)
        assert np.array_equal(g0.solvable, g1.solvable)
        np.testing.assert_allclose(g1.pose[:, :2], g0.pose[:, :2] @ r.T + offset, atol=1e-9)
        np.testing.assert_allclose(wrap_angle(g1.phi - g0.phi - angle), 0.0, atol=1e-9)
        np.testing.assert_allclose(
            g1.contact_points, g0.contact_points @ r.T + np.asarray(offset), atol=1e-9
        )
        np.testing.assert_allclose(g1.det_wn, g0.det_wn, rtol=1e-9, atol=1e-12)
