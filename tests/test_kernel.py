"""The compiled engine (dexplan.engine.compiled, numba kernels in dexplan.engine._kernel)
against the NumPy reference engine.

Every field of both sheets is compared on the default scene, the example scenes and random
scenes: labels identical (a mismatch is allowed only at a point within rounding of a label
boundary, and fewer than 1e-4 of the points), floats equal to ~1e-9 relative where finite,
the same NaN and infinity pattern. Also: backend and dtype selection, the fallback without
numba, threads and chunks, and that ``import dexplan`` / ``dexplan point`` never load numba.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

import dexplan.maps.compute as compute_mod
from dexplan.engine import CompiledEngine, NumpyEngine
from dexplan.errors import ConfigurationError
from dexplan.maps import MapSet, compute_maps
from dexplan.mechanics import SHEETS, Sheet, Tolerances, as_friction
from dexplan.model import Scene
from strategies import near_default_scenes, scenes

numba = pytest.importorskip("numba", reason="the compiled backend needs numba")

FLOAT_FIELDS = (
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
#: Relative agreement required of every finite float (the two paths evaluate the same
#: formulas in the same order; only a few transcendental functions round differently).
RTOL = 1e-9
#: Label (or solvability) mismatches allowed, as a fraction of the grid points.
MISMATCH_FRACTION = 1e-4
#: Absolute agreement of v = 1 / mu_max (v is of order 0.1-10 where it means something).
V_ATOL = 1e-12
#: Relative agreement of v: near a double root of beta or alpha_i (two sign changes of a
#: force close together) a root is fixed by the coefficients only to about sqrt(rounding)
#: = 1e-8 relative, whatever the formula, and the two engines round differently there
#: (hypothesis found a random scene with 1.0e-8 at v = 2854).
V_RTOL = 1e-7
#: Floats are compared where the object sits within this distance of the origin (the scenes
#: here are of size ~1-10). Farther out two contact lines are nearly parallel (a grid point
#: exactly on a degenerate joint angle of a scene tilted by 1e-9 puts the object ~1e9 away,
#: on no link, label 1): forces and torques reach 1e9-1e18 and lose digits in proportion,
#: and the friction polynomial's coefficients cancel at ~1e18, so that both engines return
#: rounding noise for mu_max, e.g. 0.58 against 0.41 (cases hypothesis found).
FAR_POSE = 1e6


@dataclasses.dataclass(frozen=True)
class Node:
    """Per (point, direction) values the planner's graph takes from an engine."""

    mu_max: NDArray[np.float64]
    margin: NDArray[np.float64]
    force: NDArray[np.float64]
    torque: NDArray[np.float64]


HYPO = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _both(scene: Scene, **kw: Any) -> tuple[MapSet, MapSet]:
    return (
        compute_maps(scene, backend="compiled", **kw),
        compute_maps(scene, backend="numpy", **kw),
    )


def _near_boundary(ref: NDArray[Any], got: NDArray[Any], i: int, j: int) -> bool:
    """The value ``got[i, j]`` of the kernel occurs among the reference's 8 neighbours of
    (i, j): the point sits on the edge between two regions of the reference map."""
    n1, n2 = ref.shape
    nb = ref[max(i - 1, 0) : min(i + 2, n1), max(j - 1, 0) : min(j + 2, n2)]
    return bool((nb == got[i, j]).any())


def _assert_mu_max_match(a: NDArray[np.float64], b: NDArray[np.float64], where: str) -> None:
    """mu_max = 1 / v for the largest root v of a polynomial in v = 1/mu; rounding moves v
    by ~1e-16 of the coefficients, so compare v: where v is at rounding level of 0, mu_max
    is huge (1e14 and more) and its digits, even whether it is finite, are rounding noise."""
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=where)
    np.testing.assert_array_equal(a == 0, b == 0, err_msg=where)  # rolling / degenerate
    ok = ~np.isnan(b) & (b != 0)
    with np.errstate(divide="ignore"):
        va, vb = 1.0 / a[ok], 1.0 / b[ok]  # unbounded: v = 0
    np.testing.assert_allclose(va, vb, rtol=V_RTOL, atol=V_ATOL, err_msg=where)


def assert_maps_match(got: MapSet, ref: MapSet) -> None:
    """Every field of both sheets agrees (see the module docstring)."""
    assert got.shape == ref.shape
    np.testing.assert_array_equal(got.theta1_deg, ref.theta1_deg)
    np.testing.assert_array_equal(got.theta2_deg, ref.theta2_deg)
    np.testing.assert_array_equal(got.joint_velocity, ref.joint_velocity)
    npts = ref.shape[0] * ref.shape[1]
    for sheet in SHEETS:
        g, r = got.sheets[sheet], ref.sheets[sheet]
        assert g.label.dtype == np.int8
        # labels, and solvability (det_wn is NaN exactly where there is no pose)
        g_solv, r_solv = ~np.isnan(g.det_wn), ~np.isnan(r.det_wn)
        bad = (g.label != r.label) | (g_solv != r_solv)
        assert bad.sum() <= MISMATCH_FRACTION * npts, (
            f"sheet {sheet}: {int(bad.sum())} label/solvability mismatches in {npts} points"
        )
        for i, j in np.argwhere(bad):
            assert _near_boundary(r.label, g.label, i, j) or _near_boundary(r_solv, g_solv, i, j), (
                f"sheet {sheet}: label mismatch at {(i, j)} away from any boundary"
            )
        near = ~(np.hypot(r.pose[..., 0], r.pose[..., 1]) > FAR_POSE)  # NaN: no pose, kept
        keep = ~bad & near
        _assert_mu_max_match(g.mu_max[keep], r.mu_max[keep], f"sheet {sheet} mu_max")
        for name in FLOAT_FIELDS:
            if name == "mu_max":
                continue
            a, b = getattr(g, name), getattr(r, name)
            assert a.dtype == b.dtype == np.float64, name
            assert a.shape == b.shape, name
            k = keep.reshape(keep.shape + (1,) * (a.ndim - 2))
            k = np.broadcast_to(k, a.shape)
            where = f"sheet {sheet} {name}"
            np.testing.assert_array_equal(np.isnan(a[k]), np.isnan(b[k]), err_msg=where)
            np.testing.assert_array_equal(np.isposinf(a[k]), np.isposinf(b[k]), err_msg=where)
            np.testing.assert_array_equal(np.isneginf(a[k]), np.isneginf(b[k]), err_msg=where)
            fin = k & np.isfinite(b)
            if not fin.any():
                continue
            scale = max(1.0, float(np.percentile(np.abs(b[fin]), 99)))
            np.testing.assert_allclose(a[fin], b[fin], rtol=RTOL, atol=1e-12 * scale, err_msg=where)


# ----------------------------------------------------------------------------
# equality with the reference
# ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs",
    [
        {"grid": 64},
        {"grid": (40, 57), "mu": 0.3, "joint_velocity": (1.0, -0.4)},
        {"grid": 48, "theta1": (-180.0, 180.0), "theta2": (-180.0, 180.0), "mu": 0.7},
    ],
)
def test_kernel_matches_numpy(any_scene: Scene, kwargs: dict[str, Any]) -> None:
    got, ref = _both(any_scene, **kwargs)
    assert_maps_match(got, ref)
    # the comparison means something: the grids hold valid and infeasible points
    labels = np.concatenate([ref.sheets[s].label.ravel() for s in SHEETS])
    assert (labels == 1).any()
    if "theta1" not in kwargs:
        assert (labels == 4).any()


@pytest.mark.parametrize("mu", [(0.2, 0.4, 0.1), (0.0, 0.5, 0.5), (0.3, 0.0, 0.0)])
def test_kernel_matches_numpy_with_per_contact_friction(any_scene: Scene, mu: Any) -> None:
    """Friction coefficients per contact: the same ratios, scale and mu_max in both."""
    got, ref = _both(any_scene, grid=(33, 41), mu=mu, joint_velocity=(1.0, -0.2))
    assert_maps_match(got, ref)
    np.testing.assert_array_equal(got.friction, mu)
    # the ratio matters: equal friction at the same scale gives other forces
    equal = compute_maps(any_scene, grid=(33, 41), mu=max(mu), joint_velocity=(1.0, -0.2))
    valid = ref.sheets["+"].valid
    if valid.any() and min(mu) < max(mu):
        a, b = ref.sheets["+"].tangential_forces[valid], equal.sheets["+"].tangential_forces[valid]
        assert not np.allclose(a, b, equal_nan=True)


def test_kernel_matches_numpy_with_other_tolerances(scene: Scene) -> None:
    tol = Tolerances(geometry=1e-3, det=1e-2, rolling=1e-3)
    got, ref = _both(scene, grid=50, mu=0.2, tol=tol)
    assert_maps_match(got, ref)
    default = compute_maps(scene, grid=50, mu=0.2, backend="numpy")
    # these tolerances change labels and mu_max: the kernel really uses the ones passed
    assert (ref.sheets["+"].label != default.sheets["+"].label).any()
    assert not np.array_equal(ref.sheets["+"].mu_max, default.sheets["+"].mu_max, equal_nan=True)


@HYPO
@given(
    scene=st.one_of(scenes(), near_default_scenes()),
    mu=st.sampled_from([0.0, 0.15, 0.6]),
    vel=st.floats(-math.pi, math.pi),
)
def test_kernel_matches_numpy_on_random_scenes(scene: Scene, mu: float, vel: float) -> None:
    kw: dict[str, Any] = {
        "grid": (24, 31),
        "mu": mu,
        "joint_velocity": (math.cos(vel), math.sin(vel)),
    }
    if scene.name == "hypothesis":  # a random scene: look at the whole torus
        kw.update(theta1=(-180.0, 180.0), theta2=(-180.0, 180.0))
    got, ref = _both(scene, **kw)
    assert_maps_match(got, ref)


def test_worked_example_point(scene: Scene) -> None:
    """The worked example of docs/mechanics.md at (105, 75), as grid point (0, 0) of a tiny
    window."""
    ms = compute_maps(
        scene, grid=2, theta1=(105.0, 106.0), theta2=(75.0, 76.0), mu=0.3, backend="compiled"
    )
    p, m = ms.sheets["+"], ms.sheets["-"]
    assert p.label[0, 0] == 4 and m.label[0, 0] == 3
    np.testing.assert_allclose(p.det_wn[0, 0], 0.7088, atol=1e-4)
    np.testing.assert_allclose(p.pose[0, 0], [-0.0120, 1.5092, -8.949], atol=1e-3)
    np.testing.assert_allclose(m.pose[0, 0], [-0.0620, 1.3956, 10.643], atol=1e-3)
    np.testing.assert_allclose(
        p.frictionless_normal_forces[0, 0], [1.0471, 10.3520, 1.0471], atol=1e-4
    )
    np.testing.assert_allclose(p.normal_forces[0, 0], [5.6696, 12.8856, 1.1216], atol=1e-4)
    np.testing.assert_allclose(p.tangential_forces[0, 0], [1.7009, -3.8657, 0.3365], atol=1e-4)
    np.testing.assert_allclose(p.joint_torques[0, 0], [6.9639, -1.0173], atol=1e-4)
    np.testing.assert_allclose(p.xi[0, 0], [-1.6218, 0.3719, -1.7167], atol=1e-4)
    np.testing.assert_allclose(p.mu_max[0, 0], 0.4948, atol=1e-4)
    np.testing.assert_allclose(p.velocity_margin_deg[0, 0], 4.581, atol=1e-3)


# ----------------------------------------------------------------------------
# threads, chunks, dtype
# ----------------------------------------------------------------------------


def test_kernel_threads_and_chunks_are_bitwise_equal(scene: Scene) -> None:
    a = compute_maps(scene, grid=37, mu=0.2, backend="compiled", workers=1)
    seen: list[tuple[int, int]] = []
    b = compute_maps(
        scene,
        grid=37,
        mu=0.2,
        backend="compiled",
        workers=2,
        chunk=101,
        progress=lambda d, t: seen.append((d, t)),
    )
    for name, x in a.to_arrays().items():
        np.testing.assert_array_equal(x, b.to_arrays()[name], err_msg=name)
    assert seen[-1] == (37 * 37, 37 * 37) and len(seen) == math.ceil(37 * 37 / 101)


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_float32_storage_is_the_rounded_float64(scene: Scene, backend: str) -> None:
    a = compute_maps(scene, grid=33, mu=0.2, backend=backend)
    b = compute_maps(scene, grid=33, mu=0.2, backend=backend, dtype="float32")
    for sheet in SHEETS:
        np.testing.assert_array_equal(a.sheets[sheet].label, b.sheets[sheet].label)
        for name in FLOAT_FIELDS:
            x = getattr(b.sheets[sheet], name)
            assert x.dtype == np.float32, name
            np.testing.assert_array_equal(
                x, getattr(a.sheets[sheet], name).astype(np.float32), err_msg=name
            )


def test_dtype_auto_switches_to_float32_above_the_threshold(
    scene: Scene, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert compute_maps(scene, grid=10).sheets["+"].mu_max.dtype == np.float64
    monkeypatch.setattr(compute_mod, "FLOAT64_MAX_POINTS", 99)
    ms = compute_maps(scene, grid=10)
    assert all(getattr(ms.sheets["-"], n).dtype == np.float32 for n in FLOAT_FIELDS)
    assert ms.sheets["-"].label.dtype == np.int8
    assert compute_maps(scene, grid=10, dtype=np.float64).sheets["+"].xi.dtype == np.float64


def test_compiled_backend_needs_three_contacts_and_two_fingers(scene: Scene) -> None:
    two = dataclasses.replace(scene, contacts=scene.contacts[:2])
    with pytest.raises(ConfigurationError, match="3 contacts, got 2"):
        compute_maps(two, grid=5, backend="compiled")


@pytest.mark.parametrize("kwargs", [{"backend": "fast"}, {"dtype": "int32"}, {"dtype": "half"}])
def test_bad_backend_or_dtype(scene: Scene, kwargs: dict[str, Any]) -> None:
    with pytest.raises(ConfigurationError, match=next(iter(kwargs))):
        compute_maps(scene, grid=5, **kwargs)


# ----------------------------------------------------------------------------
# backend selection and the fallback without numba
# ----------------------------------------------------------------------------


def test_auto_backend_picks_by_size(scene: Scene, monkeypatch: pytest.MonkeyPatch) -> None:
    small = compute_maps(scene, grid=20)
    ref = compute_maps(scene, grid=20, backend="numpy")
    for name, x in ref.to_arrays().items():  # small grids: the reference itself
        np.testing.assert_array_equal(small.to_arrays()[name], x, err_msg=name)
    monkeypatch.setattr(CompiledEngine, "auto_min_points", 100)
    big = compute_maps(scene, grid=20)
    kernel = compute_maps(scene, grid=20, backend="compiled")
    for name, x in kernel.to_arrays().items():
        np.testing.assert_array_equal(big.to_arrays()[name], x, err_msg=name)


def test_without_numba(scene: Scene, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(
        CompiledEngine, "unavailable_reason", classmethod(lambda cls: "it needs numba")
    )
    monkeypatch.setattr(CompiledEngine, "auto_min_points", 1)
    with pytest.raises(ConfigurationError, match="numba"):
        compute_maps(scene, grid=5, backend="compiled")
    auto = compute_maps(scene, grid=12, mu=0.1)  # silently the NumPy path
    ref = compute_maps(scene, grid=12, mu=0.1, backend="numpy")
    for name, x in ref.to_arrays().items():
        np.testing.assert_array_equal(auto.to_arrays()[name], x, err_msg=name)


def test_numba_is_imported_only_when_the_kernel_runs() -> None:
    code = (
        "import sys, contextlib, io\n"
        "import dexplan\n"
        "from dexplan.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    main(['point', '--theta', '105', '75', '--json'])\n"
        "assert 'numba' not in sys.modules, 'numba imported'\n"
        "from dexplan.maps import compute_maps\n"
        "compute_maps(dexplan.default_scene(), grid=8)\n"
        "assert 'numba' not in sys.modules, 'numba imported for a tiny map'\n"
        "compute_maps(dexplan.default_scene(), grid=8, backend='compiled')\n"
        "assert 'numba' in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


# ----------------------------------------------------------------------------
# arbitrary points: points_chunk, labels_chunk, directions_chunk
# ----------------------------------------------------------------------------

#: Fields of the compiled engine's analyse compared with mechanics.analyse.
POINT_FIELDS = FLOAT_FIELDS
#: Step of the nudges that tell a point within rounding of a label boundary (radians).
NUDGE = 1e-9
DEFAULT_TOL = Tolerances()


def _compiled(scene: Scene, mu: float, tol: Tolerances = DEFAULT_TOL) -> CompiledEngine:
    return CompiledEngine(scene, friction=as_friction(mu, scene.n_contacts), tol=tol)


def _random_points(
    scene: Scene, n: int, seed: int, *, torus: bool = False
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Joint angles (radians) in the scene's analysis window (or anywhere on the torus)
    and random unit joint-velocity directions, (n, 2) each."""
    rng = np.random.default_rng(seed)
    if torus:
        lo, hi = np.full(2, -math.pi), np.full(2, math.pi)
    else:
        lo = np.radians([scene.window.theta1[0], scene.window.theta2[0]])
        hi = np.radians([scene.window.theta1[1], scene.window.theta2[1]])
    theta = rng.uniform(lo, hi, (n, 2))
    ang = rng.uniform(-math.pi, math.pi, n)
    return theta, np.stack([np.cos(ang), np.sin(ang)], axis=-1)


def _near_label_boundary(
    scene: Scene, theta: NDArray[np.float64], sheet: str, label: int, tol: Tolerances
) -> bool:
    """Some nudge of ``theta`` by NUDGE gives ``label`` on the reference path."""
    from dexplan.mechanics import grasp_labels

    ang = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
    nudged = theta + NUDGE * np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    return bool((grasp_labels(scene, nudged, sheet=sheet, tol=tol) == label).any())


def assert_points_match(
    scene: Scene,
    theta: NDArray[np.float64],
    w: NDArray[np.float64],
    *,
    mu: float,
    tol: Tolerances = DEFAULT_TOL,
) -> int:
    """The compiled engine's analyse equals mechanics.analyse field by field on both
    sheets (labels identical except within rounding of a boundary; floats as in
    assert_maps_match). Returns the number of valid points seen."""
    from dexplan.mechanics import analyse, grasp_labels

    engine = _compiled(scene, mu, tol)
    n_valid = 0
    for sheet in SHEETS:
        got = dataclasses.asdict(engine.analyse(theta, w, sheet))
        ref = analyse(scene, theta, sheet=sheet, mu=mu, joint_velocity=w, tol=tol)
        # the label-only kernel runs the same stages: bit for bit the same labels
        np.testing.assert_array_equal(engine.labels(theta, sheet), got["label"])
        np.testing.assert_array_equal(grasp_labels(scene, theta, sheet=sheet, tol=tol), ref.label)
        solvable = ~np.isnan(got["det_wn"])
        bad = (got["label"] != ref.label) | (solvable != ref.solvable)
        assert bad.sum() <= max(1, MISMATCH_FRACTION * theta.shape[0]), (
            f"sheet {sheet}: {int(bad.sum())} label mismatches in {theta.shape[0]} points"
        )
        for k in np.flatnonzero(bad):
            assert _near_label_boundary(scene, theta[k], sheet, int(got["label"][k]), tol), (
                f"sheet {sheet}: label mismatch at theta = {theta[k].tolist()} rad"
            )
        keep = ~bad
        n_valid += int((ref.label[keep] == 4).sum())
        _assert_mu_max_match(got["mu_max"][keep], ref.mu_max[keep], f"sheet {sheet} mu_max")
        for name in POINT_FIELDS:
            if name == "mu_max":
                continue
            a, b = got[name][keep], getattr(ref, name)[keep]
            assert a.shape == b.shape, name
            where = f"sheet {sheet} {name}"
            np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=where)
            np.testing.assert_array_equal(np.isposinf(a), np.isposinf(b), err_msg=where)
            np.testing.assert_array_equal(np.isneginf(a), np.isneginf(b), err_msg=where)
            fin = np.isfinite(b)
            if not fin.any():
                continue
            scale = max(1.0, float(np.percentile(np.abs(b[fin]), 99)))
            np.testing.assert_allclose(a[fin], b[fin], rtol=RTOL, atol=1e-12 * scale, err_msg=where)
    return n_valid


@pytest.mark.parametrize("mu", [0.0, 0.3])
def test_point_kernel_matches_analyse(any_scene: Scene, mu: float) -> None:
    theta, w = _random_points(any_scene, 4000, seed=1)
    assert assert_points_match(any_scene, theta, w, mu=mu) > 0  # valid grasps among them
    theta, w = _random_points(any_scene, 2000, seed=2, torus=True)
    assert_points_match(any_scene, theta, w, mu=mu)


def test_point_kernel_matches_analyse_with_other_tolerances(scene: Scene) -> None:
    theta, w = _random_points(scene, 3000, seed=3)
    assert_points_match(scene, theta, w, mu=0.2, tol=Tolerances(1e-3, 1e-2, 1e-3))


def test_point_kernel_one_direction_and_rolling(scene: Scene) -> None:
    """One direction (2,) for every point; and directions along which a contact rolls
    (xi_i = 0 exactly: w orthogonal to row i of K), where mu_max and the margin are 0."""
    from dexplan.mechanics import analyse, sliding_velocity_matrix

    theta, _ = _random_points(scene, 500, seed=4)
    assert_points_match(scene, theta, np.array([0.6, -0.8]), mu=0.1)
    valid = robust_interior(scene)
    k_mat = sliding_velocity_matrix(scene, valid, sheet="+")
    w = np.stack([-k_mat[:, 0, 1], k_mat[:, 0, 0]], axis=-1)  # K_0 . w = 0 (up to rounding)
    w /= np.hypot(w[:, 0], w[:, 1])[:, None]
    got = _compiled(scene, 0.1).analyse(valid, w, Sheet.POS)
    ref = analyse(scene, valid, sheet="+", mu=0.1, joint_velocity=w)
    assert np.all(ref.mu_max == 0) and np.all(ref.velocity_margin_deg == 0)
    np.testing.assert_array_equal(got.mu_max, ref.mu_max)
    np.testing.assert_array_equal(got.velocity_margin_deg, ref.velocity_margin_deg)
    np.testing.assert_allclose(got.normal_forces, ref.normal_forces, rtol=RTOL)


def robust_interior(scene: Scene) -> NDArray[np.float64]:
    """Valid configurations on sheet "+" well inside the valid region (radians)."""
    from conftest import robust_valid_points

    pts = robust_valid_points(scene, grid=101, per_sheet=40)["+"]
    assert pts.shape[0] > 10
    return pts


@HYPO
@given(
    scene=st.one_of(scenes(), near_default_scenes()),
    mu=st.sampled_from([0.0, 0.15, 0.6]),
    seed=st.integers(0, 2**16),
)
def test_point_kernel_matches_analyse_on_random_scenes(scene: Scene, mu: float, seed: int) -> None:
    theta, w = _random_points(scene, 300, seed=seed, torus=scene.name == "hypothesis")
    assert_points_match(scene, theta, w, mu=mu)


def test_point_kernel_runs_the_map_kernels_arithmetic(scene: Scene) -> None:
    """At the grid points of a map, the engine's analyse (points_chunk) gives map_chunk's
    numbers bit for bit (phi in radians instead of degrees): both run the same per-point
    stages."""
    from dexplan.mechanics import QUANTITIES

    ms = compute_maps(scene, grid=(23, 29), mu=0.25, joint_velocity=(1.0, -0.3), backend="compiled")
    t1, t2 = np.meshgrid(np.radians(ms.theta1_deg), np.radians(ms.theta2_deg), indexing="ij")
    theta = np.stack([t1.ravel(), t2.ravel()], axis=-1)
    engine = _compiled(scene, 0.25)
    for sheet in SHEETS:
        got = engine.analyse_unit(theta, ms.joint_velocity, sheet)
        sm = ms.sheets[sheet]
        for name in (q.name for q in QUANTITIES):
            a = getattr(got, name).reshape(getattr(sm, name).shape)
            b = getattr(sm, name)
            if name == "pose":
                a = a.copy()
                a[..., 2] = a[..., 2] * (180.0 / math.pi)  # map_chunk's phi * _RAD2DEG
            np.testing.assert_array_equal(a, b, err_msg=f"{sheet} {name}")


@pytest.mark.parametrize(("mu", "direction"), [(0.0, "move"), (0.2, "move"), (0.2, "nominal")])
def test_direction_kernel_matches_the_numpy_node_values(
    scene: Scene, mu: float, direction: str
) -> None:
    """The planner's per-direction node values: compiled kernel against the NumPy path."""
    import dexplan.planning as planning
    from dexplan.mechanics import DEFAULT_TOLERANCES, unit_joint_velocity

    ms = compute_maps(scene, grid=61, backend="numpy")
    cells = np.argwhere(ms.sheets["+"].valid)
    theta = np.radians(np.stack([ms.theta1_deg[cells[:, 0]], ms.theta2_deg[cells[:, 1]]], -1))
    if direction == "move":
        moves = np.array(planning.MOVES[16], dtype=np.float64)
        dirs = moves / np.hypot(moves[:, 0], moves[:, 1])[:, None]
    else:
        dirs = unit_joint_velocity(scene, None)[None, :]
    values = {}
    for name, cls in (("numpy", NumpyEngine), ("compiled", CompiledEngine)):
        engine = cls(scene, friction=as_friction(mu, 3), tol=DEFAULT_TOLERANCES)
        v = engine.directional(theta, dirs, sheet=Sheet.POS, workers=2)
        values[name] = Node(
            mu_max=v.per_direction(lambda f: f.mu_max),
            margin=v.velocity_margin_deg,
            force=v.per_direction(lambda f: f.normal_forces.max(-1)),
            torque=v.per_direction(lambda f: np.abs(f.joint_torques).max(-1)),
        )
        # the same sign patterns, so the same directions are evaluated
        values[name + " slot"] = v.slot
    np.testing.assert_array_equal(values["numpy slot"], values["compiled slot"])
    got, ref = values["compiled"], values["numpy"]
    assert ref.mu_max.shape == (theta.shape[0], dirs.shape[0])
    _assert_mu_max_match(got.mu_max, ref.mu_max, "mu_max")
    for name in ("margin", "force", "torque"):
        a, b = getattr(got, name), getattr(ref, name)
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=name)
        np.testing.assert_allclose(a, b, rtol=RTOL, atol=1e-12, err_msg=name)
    # the values really depend on the direction (16 directions: several sign patterns)
    if direction == "move":
        assert (np.ptp(ref.mu_max, axis=1) > 1e-3).mean() > 0.5
    # directions of any length are their unit vectors (the margin included)
    for name, cls in (("numpy", NumpyEngine), ("compiled", CompiledEngine)):
        engine = cls(scene, friction=as_friction(mu, 3), tol=DEFAULT_TOLERANCES)
        unit = engine.directional(theta[:50], dirs, sheet=Sheet.POS, workers=1)
        long = engine.directional(theta[:50], 2.5 * dirs, sheet=Sheet.POS, workers=1)
        np.testing.assert_allclose(
            long.velocity_margin_deg, unit.velocity_margin_deg, rtol=1e-12, err_msg=name
        )
        np.testing.assert_array_equal(long.slot, unit.slot, err_msg=name)


@pytest.mark.parametrize("cls", [NumpyEngine, CompiledEngine])
def test_directions_beyond_the_slots_are_evaluated_apart(
    scene: Scene, monkeypatch: pytest.MonkeyPatch, cls: Any
) -> None:
    """With fewer slots than a point's sign patterns, the directions without a slot are
    evaluated on their own: the same values for every (point, direction)."""
    from dexplan.mechanics import DEFAULT_TOLERANCES

    ms = compute_maps(scene, grid=41, backend="numpy")
    cells = np.argwhere(ms.sheets["+"].valid)
    theta = np.radians(np.stack([ms.theta1_deg[cells[:, 0]], ms.theta2_deg[cells[:, 1]]], -1))
    ang = np.radians(np.arange(0.0, 360.0, 22.5))
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    engine = cls(scene, friction=as_friction(0.2, 3), tol=DEFAULT_TOLERANCES)

    def values(v: Any) -> list[NDArray[np.float64]]:
        return [
            v.per_direction(lambda f: f.mu_max),
            v.per_direction(lambda f: f.normal_forces.min(-1)),
            v.per_direction(lambda f: f.joint_torques[..., 1]),
        ]

    full = engine.directional(theta, dirs, sheet=Sheet.POS, workers=1)
    assert full.extra is None and (full.slot >= 0).all()
    monkeypatch.setattr(cls, "max_slots", 2)
    tight = engine.directional(theta, dirs, sheet=Sheet.POS, workers=2)
    assert tight.extra_points.size > theta.shape[0]  # most points need more than 2
    for a, b in zip(values(full), values(tight), strict=True):
        np.testing.assert_array_equal(a, b)
