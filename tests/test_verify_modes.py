"""``dexplan verify --modes``: the analysis' contact modes (dexplan.mechanics.contact_modes)
checked in MuJoCo (dexplan.sim.check_modes).

The worked example at mu = 0.3, the per-pair friction mapping and one CLI run are quick;
the other points carry the ``slow`` marker. Everything is skipped without MuJoCo.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import load_example
from dexplan import sim
from dexplan.cli import main
from dexplan.mechanics import sheet_geometry
from dexplan.model import default_scene

WORKED = np.radians([105.0, 75.0])


@pytest.fixture
def mujoco():
    return pytest.importorskip("mujoco")


def test_worked_example_slides_minus_plus_minus(mujoco):
    c = sim.check_modes(default_scene(), WORKED, sheet="+", mu=0.3, joint_velocity=[1, 1])
    assert c.analysis_codes == ("-+-",)
    assert c.observed == "-+-" and c.observed_fraction == 1.0
    assert c.force_error <= sim.MODE_FORCE_RTOL  # at theta, dexplan's three-contact pose
    assert c.state_force_error <= sim.MODE_FORCE_RTOL
    np.testing.assert_allclose(c.normal_forces, [5.6696, 12.8856, 1.1216], rtol=1e-3)
    np.testing.assert_allclose(c.tangential_forces, [1.7009, -3.8657, 0.3365], rtol=1e-3)
    # the observed slip is the analysis' xi (docs/mechanics.md, worked example)
    np.testing.assert_allclose(np.median(c.slip[c.judged], axis=0), c.predicted_slip, rtol=2e-3)
    assert c.friction_mapped and c.agrees
    doc = c.to_dict()
    assert doc["observed"] == "-+-" and doc["agrees"] is True
    json.dumps(doc)


@pytest.mark.parametrize(
    ("name", "theta_deg", "sheet"),
    [
        ("default", (105.0, 75.0), "+"),
        ("example2", (35.897436, 48.717949), "+"),  # palm first, right finger listed first
    ],
)
def test_friction_is_set_per_contact_pair(mujoco, name, theta_deg, sheet):
    scene = default_scene() if name == "default" else load_example(name).scene
    theta = np.radians(theta_deg)
    xml = sim.model_xml(scene, theta, sheet=sheet)
    lines = xml.splitlines()
    pair_lines = [i for i, line in enumerate(lines) if line.strip().startswith("<pair ")]
    # MuJoCo's pair order and geom order need not be the scene's: reverse both
    swapped = [
        lines[i]
        .replace('geom1="', 'geomA="')
        .replace('geom2="', 'geom1="')
        .replace('geomA="', 'geom2="')
        for i in reversed(pair_lines)
    ]
    for i, line in zip(pair_lines, swapped, strict=True):
        lines[i] = line
    model = mujoco.MjModel.from_xml_string("\n".join(lines))
    pairs = sim.contact_pairs(model, scene)
    for i, c in enumerate(scene.contacts):  # each contact's own pair, by its geoms
        geoms = {int(model.pair_geom1[pairs[i]]), int(model.pair_geom2[pairs[i]])}
        assert geoms == {int(model.geom(c.link).id), int(model.geom(f"vertex{i}").id)}
    if name == "default":  # MuJoCo sorts the pairs (palm first): not the scene's order
        assert pairs != tuple(range(scene.n_contacts))
    mu = np.array([0.11, 0.22, 0.33])
    sim.set_contact_friction(model, pairs, mu)
    data = mujoco.MjData(model)
    g = sheet_geometry(scene, theta, sheet=sheet)
    for j, f in enumerate(scene.fingers):
        data.qpos[model.joint(f.name).qposadr[0]] = theta[j]
    for k, jn in enumerate(("object_x", "object_y", "object_phi")):
        data.qpos[model.joint(jn).qposadr[0]] = g.pose[k]
    model.pair_margin[:] = 1e-3  # every pair active at the touching pose
    mujoco.mj_forward(model, data)
    spheres = {int(model.geom(f"vertex{i}").id): i for i in range(scene.n_contacts)}
    seen = {}
    for k in range(data.ncon):
        con = data.contact[k]
        i = spheres.get(int(con.geom1), spheres.get(int(con.geom2)))
        seen[i] = float(con.friction[0])
    assert sorted(seen) == list(range(scene.n_contacts))
    for i, m in seen.items():
        assert m == pytest.approx(mu[i], rel=1e-12)
    sim.set_contact_friction(model, pairs, [0.0, 0.5, 0.5])
    assert model.pair_dim[pairs[0]] == 1 and model.pair_dim[pairs[1]] == 3


def test_cli_modes_at_a_point(mujoco, tmp_path, capsys):
    out = tmp_path / "v"
    rc = main(
        ["verify", "--modes", "--theta", "105", "75", "--mu", "0.3", "--out", str(out), "--quiet"]
    )
    text = capsys.readouterr().out
    assert rc == 0
    assert "-+-" in text and "agrees" in text
    doc = json.loads((out / "verify.json").read_text(encoding="utf-8"))
    assert doc["agrees"] is True
    assert [m["observed"] for m in doc["modes"]] == ["-+-"]
    assert doc["modes"][0]["force_error"] <= sim.MODE_FORCE_RTOL


def test_cli_modes_usage(capsys):
    assert main(["verify", "--modes", "--contact-mu", "0.1", "0.2", "0.3"]) == 2
    assert "--contact-mu needs --theta" in capsys.readouterr().err


# ----------------------------------------------------------------------------
# slow
# ----------------------------------------------------------------------------


@pytest.mark.slow
def test_worked_example_above_mu_max_sticks_slides_separates(mujoco):
    c = sim.check_modes(default_scene(), WORKED, mu=0.7, joint_velocity=[1, 1])
    assert c.analysis_codes == ("0+x",)
    assert c.observed == "0+x"
    assert c.state_force_error <= sim.MODE_FORCE_RTOL
    # contact 3 opens: MuJoCo drops it, and its vertex leaves the link
    assert not c.active[c.judged, 2].any()
    assert np.all(c.gap[c.judged, 2] > 0)
    assert np.isnan(c.pair_friction[2]) and c.pair_friction[:2].tolist() == [0.7, 0.7]
    assert c.agrees


@pytest.mark.slow
def test_unequal_friction(mujoco):
    c = sim.check_modes(default_scene(), WORKED, mu=[0.2, 0.5, 0.3], joint_velocity=[1, 1])
    assert c.analysis_codes == ("-+-",) and c.observed == "-+-"
    np.testing.assert_allclose(c.pair_friction, [0.2, 0.5, 0.3], rtol=1e-12)
    assert c.force_error <= sim.MODE_FORCE_RTOL
    # the friction of each contact is on its own cone
    sel = c.judged
    ratio = np.abs(c.tangential[sel]) / (c.mu * c.normal[sel])
    np.testing.assert_allclose(ratio, 1.0, atol=1e-3)
    assert c.agrees


@pytest.mark.slow
def test_jam_moves_only_through_compliance(mujoco):
    c = sim.check_modes(default_scene(), WORKED, mu=1.5, joint_velocity=[1, 1])
    assert c.jam and c.analysis_codes == ()
    assert c.observed not in ("", "-+-", "0+x")
    # hundreds of newtons on a 10 N grasp, sub-millimetre penetration
    assert c.force_peak > 100.0 and c.force_peak > 10 * c.frictionless_force
    assert 1e-5 < c.penetration_end < 1e-3
    assert c.compliant_slip > sim.JAM_SLIP
    assert c.mode_agrees and c.agrees
    doc = c.to_dict()
    for key in ("penetration_start", "penetration_end", "force_growth", "force_peak"):
        assert doc[key] is not None


@pytest.mark.slow
def test_cli_default_points(mujoco, capsys):
    rc = main(["verify", "--modes", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["modes"]) == len(sim.DEFAULT_MODE_POINTS) >= 11
    assert rc == 0 and doc["agrees"] is True
    assert {m["observed"] for m in doc["modes"]} >= {"-+-", "-++", "0+x"}
    assert sum(m["jam"] for m in doc["modes"]) >= 1
