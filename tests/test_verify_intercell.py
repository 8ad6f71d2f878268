"""The MuJoCo replay of inter-cell plans (dexplan.sim.intercell, ``dexplan verify
--goal-contacts``; issue 13).

Fast tests: the whole-polygon model (its text, the inscribed corners, which vertex touches
which link after a settle), a short replay across the edge-flush curve of the default
scene (vertex 3 -> 4 on finger2) from a hand-made plan document, the command line on
that document and its refusals. The replay of the planned default-scene plan from (105,
75) to (136, 123) in formation 1-5-4 is ``slow``. Everything that simulates is skipped
when MuJoCo is not installed.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from dexplan import sim
from dexplan.cli import main
from dexplan.errors import ConfigurationError
from dexplan.formations import Formation
from dexplan.mechanics import contact_frames, sheet_geometry, why_invalid, world_points
from dexplan.model import default_scene
from dexplan.sim.intercell import _PolygonSimulation, corner_centres

# the default scene's contacts are vertex 1 on finger1, 5 on the palm, 3 on finger2
START_153 = (134.0, 108.0)  # valid in 1-5-3, before the flush curve
END_154 = (134.8, 108.0)  # valid in 1-5-4, beyond it
GOAL_CONTACTS = [[1, "finger1"], [5, "palm"], [4, "finger2"]]
# the plan of issue 13 (README, docs/mechanics.md section 14a)
ISSUE_13 = ["--start", "105", "75", "--goal", "136", "123", "--goal-contacts", "1", "5", "4"]


@pytest.fixture
def mujoco():
    return pytest.importorskip("mujoco")


def _formation_154(scene):
    return Formation((0, 4, 3), tuple(c.link for c in scene.contacts)).scene_of(scene)


def _flush_theta1(theta2: float) -> float:
    """theta1 (degrees) where edge 3-4 lies flush on finger2 along theta2 = const, in 1-5-3:
    n . (V4 - V3) = 0 (docs/mechanics.md, section 14a), by bisection."""
    scene = default_scene()
    v = scene.object.offsets

    def flush(t1: float) -> float:
        th = np.radians([t1, theta2])
        q = sheet_geometry(scene, th, sheet="+").pose
        x, y = world_points(q[0], q[1], math.cos(q[2]), math.sin(q[2]), v[:, 0], v[:, 1])
        n = contact_frames(scene, th).normal[2]
        return float(n[0] * (x[3] - x[2]) + n[1] * (y[3] - y[2]))

    lo, hi = START_153[0], END_154[0]
    assert flush(lo) > 0 > flush(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if flush(mid) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def _short_plan() -> dict:
    """A plan document across the flush curve: 1-5-3 up to the transition, then 1-5-4."""
    t = [_flush_theta1(108.0), 108.0]
    own = [[1, "finger1"], [5, "palm"], [3, "finger2"]]
    return {
        "waypoints": [{"theta_deg": list(START_153)}, {"theta_deg": t}, {"theta_deg": END_154}],
        "segments": [{"contacts": own, "sheet": "+"}, {"contacts": GOAL_CONTACTS, "sheet": "+"}],
        "transitions": [{"link": "finger2", "edge": [3, 4], "theta_deg": t}],
    }


# ----------------------------------------------------------------------------
# no simulation needed
# ----------------------------------------------------------------------------


def test_polygon_model_pairs_every_link_with_every_vertex():
    scene = default_scene()
    xml = sim.polygon_model_xml(scene)
    assert xml.count("<pair ") == 3 * scene.object.n_vertices
    assert xml.count('type="sphere"') == scene.object.n_vertices
    assert 'name="finger2_vertex3"' in xml and 'condim="1"' in xml


def test_corner_spheres_lie_one_radius_inside_both_edges():
    v = default_scene().object.offsets
    r = 1e-3
    c = corner_centres(v, r)
    for k in range(v.shape[0]):
        for j in (k - 1, (k + 1) % v.shape[0]):  # the corner's two neighbours
            e = v[j] - v[k]
            d = c[k] - v[k]
            assert abs(abs(e[0] * d[1] - e[1] * d[0]) / np.hypot(*e) - r) < 1e-12
    # inside the polygon: centres on the inner side of every edge (counter-clockwise)
    e = np.roll(v, -1, axis=0) - v
    for k in range(v.shape[0]):
        rel = c[k] - v
        assert np.all(e[:, 0] * rel[:, 1] - e[:, 1] * rel[:, 0] > 0)


# ----------------------------------------------------------------------------
# the model in MuJoCo
# ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("theta", "formation", "vertices"),
    [((105.0, 75.0), "own", (0, 4, 2)), ((136.0, 123.0), "154", (0, 4, 3))],
)
def test_settled_object_touches_with_its_formation_vertices(mujoco, theta, formation, vertices):
    scene = default_scene()
    fs = scene if formation == "own" else _formation_154(scene)
    th = np.radians(theta)
    s = _PolygonSimulation(scene, sim.DEFAULT_SETTINGS)
    s.place(th, sheet_geometry(fs, th, sheet="+").pose)
    s.hold(0.2)
    force, count = s.vertex_forces()
    links = s.links  # palm, finger1, finger2
    for contact, v in zip(scene.contacts, vertices, strict=True):
        row = force[links.index(contact.link)]
        assert row[v] > 0.1, (contact.link, row)
        assert np.all(np.delete(row, v) == 0.0), (contact.link, row)
    assert int((count > 0).sum()) == 3


def test_short_replay_switches_at_the_flush_curve(mujoco):
    scene = default_scene()
    doc = _short_plan()
    r = sim.replay_intercell(scene, doc, speed=0.01)
    assert r.observed_chain == ("1-5-3", "1-5-4") == r.chain
    (sw,) = r.switches
    assert (sw.link, sw.edge) == ("finger2", (2, 3))
    assert sw.error_deg < 0.05
    assert sw.last_touch_deg <= sw.first_touch_deg + 0.01
    assert r.final_position_error < 1e-4
    assert r.final_angle_error_deg < 0.05
    assert r.agrees
    out = r.to_dict(every=10)
    assert out["switches"][0]["edge"] == [3, 4]
    assert out["agrees"] and out["samples"]["every"] == 10
    assert r.theta.flags.writeable is False
    assert why_invalid(_formation_154(scene), END_154, sheet="+") == "valid"


def test_replay_refuses_bad_documents(mujoco):
    scene = default_scene()
    with pytest.raises(ConfigurationError, match="not an inter-cell plan document"):
        sim.replay_intercell(scene, {"waypoints": []})
    doc = _short_plan()
    doc["transitions"][0]["link"] = "finger9"
    with pytest.raises(ConfigurationError, match="does not fit scene"):
        sim.replay_intercell(scene, doc)
    doc = _short_plan()
    doc["waypoints"][0]["theta_deg"] = [160.0, 40.0]
    with pytest.raises(ConfigurationError, match="not a valid grasp"):
        sim.replay_intercell(scene, doc)
    with pytest.raises(ConfigurationError, match="speed"):
        sim.replay_intercell(scene, _short_plan(), speed=0.0)


# ----------------------------------------------------------------------------
# the command line
# ----------------------------------------------------------------------------


def test_cli_replays_an_intercell_plan_file(mujoco, tmp_path, capsys):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(_short_plan()), encoding="utf-8")
    out = tmp_path / "out"
    rc = main(["verify", "--plan", str(path), "--speed", "0.573", "--out", str(out), "-q"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "inter-cell replay" in text and "3 -> 4 on finger2" in text
    doc = json.loads((out / "verify.json").read_text(encoding="utf-8"))
    assert doc["agrees"] and doc["intercell"]["agrees"]
    assert doc["intercell"]["observed_chain"] == ["1-5-3", "1-5-4"]
    assert doc["replays"] == []


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--theta", "105", "75", "--goal-contacts", "1", "5", "4"], "needs --start"),
        ([*ISSUE_13, "--mu", "0.3"], "frictionless"),
    ],
)
def test_cli_refuses_inconsistent_intercell_options(mujoco, capsys, argv, message):
    assert main(["verify", *argv]) == 2
    assert message in capsys.readouterr().err


# ----------------------------------------------------------------------------
# slow: the planned plan of issue 13
# ----------------------------------------------------------------------------


@pytest.mark.slow
def test_cli_replays_the_default_intercell_plan(mujoco, capsys):
    rc = main(["verify", *ISSUE_13, "--json"])
    doc = json.loads(capsys.readouterr().out)
    ic = doc["intercell"]
    assert rc == 0, ic
    assert ic["chain"] == ic["observed_chain"] == ["1-5-3", "1-5-4"]
    (sw,) = ic["switches"]
    assert sw["link"] == "finger2" and sw["edge"] == [3, 4]
    assert 133.5 < sw["predicted_theta_deg"][0] < 135.0  # near theta1 = 134 (section 14a)
    assert sw["error_deg"] <= sim.INTERCELL_SWITCH_TOL_DEG
    assert ic["final_position_error"] <= sim.INTERCELL_POSITION_RTOL
    assert ic["final_angle_error_deg"] <= sim.INTERCELL_ANGLE_TOL_DEG
