"""The MuJoCo check of dexplan's predictions (dexplan.sim, its CLI and figure).

Fast tests (a short settle and one short slide below and one above mu_max on the
default scene, plus the model geometry on scenes with other finger/contact orders and
tilted gravity) run in ``make test``; the brackets and a plan replay carry the
``slow`` marker. Everything that simulates is skipped when MuJoCo is not installed.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np
import pytest

from conftest import load_example
from dexplan import sim
from dexplan.errors import ConfigurationError, DexplanError
from dexplan.mechanics import analyse, sheet_geometry
from dexplan.model import default_scene
from dexplan.sim import experiments

DEFAULT_THETA = np.radians([105.0, 75.0])
# docs/mechanics.md, the worked example, theta = (105, 75), sheet "+"
MU_MAX = 0.4948
XI_SIGNS = (-1, 1, -1)


@pytest.fixture
def mujoco():
    return pytest.importorskip("mujoco")


def _example(name: str):
    return load_example(name).scene


# ----------------------------------------------------------------------------
# no simulation needed
# ----------------------------------------------------------------------------


def test_missing_mujoco_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # makes "import mujoco" fail
    assert not sim.mujoco_available()
    with pytest.raises(ConfigurationError, match=r"pip install 'dexplan\[sim\]'"):
        sim.require_mujoco()
    with pytest.raises(ConfigurationError, match="MuJoCo"):
        sim.settle(default_scene(), DEFAULT_THETA, sheet="+")


def test_mujoco_is_imported_lazily():
    import subprocess

    code = (
        "import sys, dexplan.sim, dexplan.plotting.verify, dexplan.cli.verify; "
        "print('mujoco' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_segments_merge_collinear_moves_and_drop_repeats():
    pts = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 1.0], [2.0, 2.0], [2.0, 3.0], [2.0, 5.0]])
    segs = experiments._segments(pts)
    assert [(a.tolist(), b.tolist()) for a, b in segs] == [
        ([0.0, 0.0], [2.0, 2.0]),
        ([2.0, 2.0], [2.0, 5.0]),
    ]


def test_legs_split_the_friction_ramp_across_segments():
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    legs = experiments._legs(pts, lead=1.5)
    assert [leg.ramp for leg in legs] == [(0.0, 2.0 / 3.0), (2.0 / 3.0, 1.0), None]
    assert [leg.new_direction for leg in legs] == [True, True, False]
    assert legs[1].end.tolist() == [1.0, 0.5]
    # the ramp profile: no friction at first, then a smoothstep to 1
    assert experiments._ramp(0.0) == 0.0
    assert experiments._ramp(sim.FRICTIONLESS_LEAD) == 0.0
    assert experiments._ramp(1.0) == 1.0
    assert 0.0 < experiments._ramp(0.6) < 1.0


def test_bound_kind_tells_a_vanishing_force_from_a_pole():
    scene = default_scene()
    w = np.array([1.0, 1.0]) / math.sqrt(2.0)
    mm = float(analyse(scene, DEFAULT_THETA, sheet="+").mu_max)
    kind, contact, bias = experiments._bound_kind(scene, DEFAULT_THETA, "+", w, mm, 5e-4, 0.6)
    # docs/mechanics.md, the worked example: finger2's force (contact 3) is the one that vanishes
    assert (kind, contact) == ("zero", 2)
    assert 0 < bias < 1e-4
    ex2 = _example("example2")
    th = np.radians([119.358974, 100.384615])
    mm2 = float(analyse(ex2, th, sheet="+").mu_max)
    w2 = np.array([2.0, 1.0]) / math.sqrt(5.0)
    assert experiments._bound_kind(ex2, th, "+", w2, mm2, 5e-4, 0.6)[:2] == ("pole", None)


def test_bracket_verdicts_from_the_tested_values():
    b = sim.MuBracket(
        scene_name="s",
        sheet="+",
        theta=DEFAULT_THETA,
        joint_velocity=np.array([1.0, 1.0]) / math.sqrt(2.0),
        speed=5e-4,
        mu_max=0.4948,
        mu_max_range=np.array([0.4946, 0.4948]),
        kind="zero",
        vanishing_contact=2,
        low=0.4947,
        high=0.4948,
        tol=1e-4,
        bias=0.0,
        tested_mu=np.array([0.48, 0.51, 0.4947, 0.4948]),
        sliding_fraction=np.array([1.0, 0.0, 0.9, 0.1]),
    )
    assert b.converged and b.consistent and b.agrees
    assert b.estimate == pytest.approx(0.49475)
    far = sim.MuBracket(**{**b.__dict__, "mu_max_range": np.array([0.4960, 0.4970])})
    assert far.consistent and not far.agrees
    # a mu below the bracket that did not slide: the switch is not clean
    messy = sim.MuBracket(**{**b.__dict__, "sliding_fraction": np.array([0.2, 0, 0.9, 0.1])})
    assert not messy.consistent and not messy.agrees
    doc = json.loads(json.dumps(b.to_dict()))
    assert doc["vanishing_contact"] == 3 and doc["agrees"] is True


def test_plot_bracket_without_simulation():
    pytest.importorskip("matplotlib")
    from dexplan.plotting.verify import plot_bracket

    b = sim.MuBracket(
        scene_name="s",
        sheet="+",
        theta=DEFAULT_THETA,
        joint_velocity=np.array([1.0, 0.0]),
        speed=5e-4,
        mu_max=0.4948,
        mu_max_range=np.array([0.4946, 0.4948]),
        kind="zero",
        vanishing_contact=2,
        low=0.4947,
        high=0.4948,
        tol=1e-4,
        bias=0.0,
        tested_mu=np.array([0.48, 0.51, 0.4947, 0.4948]),
        sliding_fraction=np.array([1.0, 0.0, 0.9, 0.1]),
    )
    fig = plot_bracket(b)
    assert len(fig.axes) == 1
    assert len(fig.axes[0].lines) >= 2


# ----------------------------------------------------------------------------
# the model
# ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "theta_deg", "sheet"),
    [
        ("default", (105.0, 75.0), "+"),
        ("example2", (35.897436, 48.717949), "+"),  # palm first, right finger listed first
        ("example3", (99.487179, 52.692308), "-"),  # sheet "-"
    ],
)
def test_model_places_the_object_and_links_as_dexplan(mujoco, name, theta_deg, sheet):
    scene = default_scene() if name == "default" else _example(name)
    theta = np.radians(theta_deg)
    g = sheet_geometry(scene, theta, sheet=sheet)
    model = mujoco.MjModel.from_xml_string(sim.model_xml(scene, theta, sheet=sheet))
    data = mujoco.MjData(model)
    for j, f in enumerate(scene.fingers):
        data.qpos[model.joint(f.name).qposadr[0]] = theta[j]
    for k, jn in enumerate(("object_x", "object_y", "object_phi")):
        data.qpos[model.joint(jn).qposadr[0]] = g.pose[k]
    mujoco.mj_forward(model, data)
    gv = scene.gravity.vector
    np.testing.assert_allclose(model.opt.gravity, [gv[0], 0.0, gv[1]], atol=1e-12)
    points = g.contact_points
    for i, c in enumerate(scene.contacts):
        n = np.array([g.nx[i], g.ny[i]])
        sphere = model.geom(f"vertex{i}")
        centre = data.geom_xpos[sphere.id]
        radius = float(sphere.size[0])
        # the sphere's lowest point along the link normal is the contact vertex ...
        np.testing.assert_allclose(centre[[0, 2]] - radius * n, points[i], atol=1e-12)
        assert centre[1] == pytest.approx(0.0, abs=1e-12)
        # ... and the link box's contact face lies on the link line (distance 0 along n)
        box = model.geom(c.link)
        rot = data.geom_xmat[box.id].reshape(3, 3)
        face = data.geom_xpos[box.id] + rot[:, 2] * box.size[2] * np.sign(rot[[0, 2], 2] @ n)
        assert float(n @ (face[[0, 2]] - points[i])) == pytest.approx(0.0, abs=1e-12)
        np.testing.assert_allclose(np.abs(rot[[0, 2], 2] @ n), 1.0, atol=1e-12)


def test_invalid_start_is_rejected(mujoco):
    with pytest.raises(ConfigurationError, match="not a valid grasp on sheet '-'"):
        sim.settle(default_scene(), DEFAULT_THETA, sheet="-")
    with pytest.raises(ConfigurationError, match="theta must be 2 finite joint angles"):
        sim.settle(default_scene(), [1.0, 2.0, 3.0], sheet="+")


# ----------------------------------------------------------------------------
# settle and slides (seconds each)
# ----------------------------------------------------------------------------


def test_frictionless_settle_reproduces_normal_forces(mujoco):
    st = sim.settle(default_scene(), DEFAULT_THETA, sheet="+")
    np.testing.assert_allclose(st.predicted_normal_forces, [1.0471, 10.3520, 1.0471], atol=1e-4)
    # soft contacts shift the pose by ~1e-5; the forces agree to ~6e-4 relative ...
    assert st.max_relative_error < 1e-3
    assert st.agrees()
    # ... and at the simulated pose the engine's statics are dexplan's formula exactly
    np.testing.assert_allclose(st.normal_forces, st.normal_forces_at_pose, rtol=1e-6)
    np.testing.assert_allclose(st.pose[:2], st.predicted_pose[:2], atol=1e-4)
    assert st.contact_points.tolist() == [1, 1, 1]
    assert st.residual_speed < 1e-6
    assert np.all(st.penetration < 1e-4)


def test_settle_on_other_scenes(mujoco):
    # palm listed first, right finger first, tilted gravity; and a sheet "-" grasp
    for name, theta_deg, sheet in (
        ("example2", (35.897436, 48.717949), "+"),
        ("example3", (99.487179, 52.692308), "-"),
    ):
        st = sim.settle(_example(name), np.radians(theta_deg), sheet=sheet)
        assert st.max_relative_error < 1e-3, (name, st.relative_error)
        np.testing.assert_allclose(st.normal_forces, st.normal_forces_at_pose, rtol=1e-5)


def test_slide_below_mu_max_keeps_all_contacts_sliding(mujoco):
    m = sim.slide(default_scene(), DEFAULT_THETA, sheet="+", mu=0.45, distance=math.radians(0.15))
    sel = m.judged
    assert sel.sum() >= 30
    assert m.keeps_mode and m.first_mismatch is None
    assert m.mode_summary == ("slide-", "slide+", "slide-")
    assert np.all(m.modes[sel] == XI_SIGNS)
    assert np.all(m.predicted_sliding[sel])
    # Coulomb sliding friction: |c_t| = mu c_n against the slip, on every contact
    np.testing.assert_allclose(m.friction_ratio[sel], 1.0, atol=1e-3)
    assert np.all(np.sign(m.tangential_forces[sel]) == -np.array(XI_SIGNS))
    # forces and sliding velocities agree with dexplan at the simulated state
    err = np.abs(m.normal_forces[sel] - m.predicted_normal_forces[sel])
    assert err.max() < 5e-3, err.max()
    np.testing.assert_allclose(m.xi[sel], m.predicted_xi[sel], rtol=1e-2)
    # the engine's separating push stays far below the smallest normal force
    assert m.separating_push[sel].max() < 1e-2 * m.normal_forces[sel].min()
    doc = json.loads(json.dumps(m.to_dict(every=10), allow_nan=True))
    assert doc["keeps_mode"] is True and doc["mode_summary"] == ["slide-", "slide+", "slide-"]
    assert len(doc["samples"]["time"]) <= m.n_samples // 10 + 2


def test_slide_above_mu_max_leaves_all_sliding(mujoco):
    m = sim.slide(default_scene(), DEFAULT_THETA, sheet="+", mu=0.55, distance=math.radians(0.15))
    sel = m.judged
    assert sel.sum() >= 30
    assert not m.predicted_sliding[sel].any()  # mu > mu_max: no all-sliding mode
    assert not m.all_sliding[sel].any()
    assert m.keeps_mode  # i.e. the simulation agrees that the mode does not exist
    # finger1 sticks, the palm slides, finger2 separates (the observation)
    assert m.mode_summary == ("stick", "slide+", "separate")
    assert np.all(m.normal_forces[sel, 2] == 0.0)
    assert np.all(m.friction_ratio[sel, 0] < 0.99)


def test_plot_motion(mujoco):
    pytest.importorskip("matplotlib")
    from dexplan.plotting.verify import plot_motion

    m = sim.slide(
        default_scene(),
        DEFAULT_THETA,
        sheet="+",
        mu=0.3,
        distance=math.radians(0.02),
        speed=0.004,
    )
    fig = plot_motion(m)
    assert len(fig.axes) == 3
    # per contact: the simulated and the predicted curve
    assert all(len(ax.lines) >= 2 * 3 for ax in fig.axes)


# ----------------------------------------------------------------------------
# command line
# ----------------------------------------------------------------------------


def _cli(argv: list[str]) -> int:
    from dexplan.cli.verify import register

    parser = argparse.ArgumentParser(prog="dexplan")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-q", "--quiet", action="store_true")
    sub = parser.add_subparsers(dest="command", required=True)
    register(sub, [common])
    args = parser.parse_args(argv)
    try:
        return int(args.run(args))
    except DexplanError as exc:
        print(f"dexplan {args.command}: error: {exc}", file=sys.stderr)
        return 2


def test_cli_slide_json(mujoco, capsys):
    rc = _cli(["verify", "--theta", "105", "75", "--mu", "0.45", "--degrees", "0.1", "--json"])
    out = capsys.readouterr().out
    doc = json.loads(out)
    assert rc == 0 and doc["agrees"] is True
    assert doc["settle"]["max_relative_error"] < 1e-3
    assert doc["slides"][0]["mode_summary"] == ["slide-", "slide+", "slide-"]
    assert doc["bracket"] is None and doc["replays"] == []


def test_cli_usage_errors(capsys):
    assert _cli(["verify"]) == 2
    assert "give --theta" in capsys.readouterr().err
    assert _cli(["verify", "--start", "105", "75", "--goal", "110", "80"]) == 2
    assert "needs --mu" in capsys.readouterr().err


# ----------------------------------------------------------------------------
# slow: brackets and a plan replay
# ----------------------------------------------------------------------------


@pytest.mark.slow
def test_bracket_default_scene(mujoco):
    b = sim.bracket_mu_max(default_scene(), DEFAULT_THETA, sheet="+")
    assert b.kind == "zero" and b.vanishing_contact == 2
    assert b.converged and b.consistent and b.agrees
    assert b.high - b.low <= sim.BRACKET_TOL * (1 + 1e-9)
    assert abs(b.estimate - MU_MAX) < 3e-4
    assert b.mu_max_range[0] <= b.mu_max <= b.mu_max_range[1]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "theta_deg", "sheet"),
    [
        ("example1", (28.846154, 47.820513), "+"),  # tilted gravity, velocity (2, 1)
        ("example3", (99.487179, 52.692308), "-"),  # sheet "-", velocity margin 1.1 deg
    ],
)
def test_bracket_example_scenes(mujoco, name, theta_deg, sheet):
    b = sim.bracket_mu_max(_example(name), np.radians(theta_deg), sheet=sheet)
    assert b.kind == "zero"
    assert b.agrees, b.to_dict()


@pytest.mark.slow
def test_replay_short_plan(mujoco, tmp_path, capsys):
    from dexplan.planning import plan_path

    scene = default_scene()
    # the shortest path (a straight 11 degree move); "mu" would detour by 30 degrees
    path = plan_path(scene, start_deg=(105, 75), goal_deg=(112, 84), objective="length", grid=101)
    mu = 0.034  # 0.8 x the path's smallest mu_max
    assert path.min_mu_max > mu / 0.8 - 1e-3
    m = sim.replay_path(scene, path, mu=mu)
    assert m.keeps_mode, m.first_mismatch
    assert m.mode_summary == ("slide-", "slide+", "slide-")
    assert m.judged.sum() > 0.8 * m.n_samples
    np.testing.assert_allclose(m.theta[-1], np.radians(path.theta_deg[-1]), atol=1e-9)
    # the same through the command line, from the plan's JSON file
    plan_file = tmp_path / "plan.json"
    doc = path.to_dict()
    doc["waypoints"] = doc["waypoints"][:4]  # a shorter replay: 3.5 degrees
    plan_file.write_text(json.dumps(doc), encoding="utf-8")
    rc = _cli(
        ["verify", "--plan", str(plan_file), "--mu", str(mu), "-q", "--out", str(tmp_path / "v")]
    )
    assert rc == 0
    assert f"plan replay at mu = {mu:g}: agrees" in capsys.readouterr().out
    doc = json.loads((tmp_path / "v" / "verify.json").read_text(encoding="utf-8"))
    assert doc["agrees"] is True and doc["replays"][0]["keeps_mode"] is True
    assert (tmp_path / "v" / f"replay_mu{mu:g}.png").exists()
