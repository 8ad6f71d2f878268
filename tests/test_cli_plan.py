"""``dexplan plan`` and the demo's plan, run in-process through ``main([...])``."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from dexplan.cli import main
from dexplan.cli.plan import run_plan_demo
from dexplan.maps import compute_maps
from dexplan.model import Scene
from dexplan.planning import plan_path

START = ["--start", "105", "75", "--goal", "130", "110"]


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_plan_json_csv_and_the_api_agree(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, scene: Scene
) -> None:
    out = tmp_path / "p"
    code, stdout, err = run(
        capsys,
        "plan",
        *START,
        "--objective",
        "mu",
        "--grid",
        "101",
        "--speed",
        "5",
        "--out",
        str(out),
        "--json",
        "--no-figures",
        "--quiet",
    )
    assert code == 0 and err == ""
    doc = json.loads(stdout)
    assert json.loads((out / "plan.json").read_text()) == doc
    assert doc["sheet"] == "+" and doc["objective"] == "mu"
    p = plan_path(
        scene,
        compute_maps(scene, grid=101),
        start_deg=(105, 75),
        goal_deg=(130, 110),
        objective="mu",
    )
    assert doc["min_mu_max"] == pytest.approx(p.min_mu_max, rel=1e-12)
    assert doc["length_deg"] == pytest.approx(p.length_deg, rel=1e-12)
    assert doc["verified_samples"] == p.verified_samples >= 10 * (p.n_waypoints - 1)
    assert len(doc["waypoints"]) == p.n_waypoints
    wp = doc["waypoints"][0]
    assert wp["theta_deg"] == [105.0, 75.0]
    assert len(wp["normal_forces"]) == 3 and len(wp["joint_torques"]) == 2
    # the figure partner of "mu" is "length"
    assert [c["objective"] for c in doc["compared"]] == ["length"]
    assert doc["duration_s"] == pytest.approx(p.length_deg / 5.0)

    rows = list(csv.DictReader((out / "trajectory.csv").open()))
    assert len(rows) == p.n_waypoints
    assert list(rows[0])[:4] == ["index", "time_s", "theta1_deg", "theta2_deg"]
    assert "torque_finger2" in rows[0] and "normal_force_2_vertex5_palm" in rows[0]
    t = np.array([float(r["time_s"]) for r in rows])
    th = np.array([[float(r["theta1_deg"]), float(r["theta2_deg"])] for r in rows])
    step = np.hypot(*np.diff(th, axis=0).T)
    np.testing.assert_allclose(np.diff(t), step / 5.0, rtol=1e-12)
    mm = np.array([float(r["mu_max"]) for r in rows])
    assert mm.min() == pytest.approx(doc["min_mu_max"], rel=1e-12)


def test_plan_compare_writes_every_figure(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "c"
    code, stdout, err = run(
        capsys, "plan", *START, "--grid", "61", "--compare", "length", "mu", "force",
        "--out", str(out), "--quiet",
    )  # fmt: skip
    assert code == 0 and err == "" and stdout == ""
    names = {f.name for f in out.iterdir()}
    expected = {
        "plan.json",
        "trajectory.csv",
        "trajectory_mu.csv",
        "trajectory_force.csv",
        "paths_labels.png",
        "paths_region.png",
        "paths_mu_max.png",
        "paths_velocity_margin.png",
        "paths_contact_force_palm.png",
        "paths_contact_force_finger1.png",
        "paths_contact_force_finger2.png",
        "paths_joint_torque_finger1.png",
        "paths_joint_torque_finger2.png",
        "hand_strip.png",
        "comparison.png",
    }
    assert expected <= names
    assert {n for n in names if n.startswith(".")} == {".dexplan-set"}  # no temporary files
    for n in expected:
        if n.endswith(".png"):
            assert (out / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads((out / "plan.json").read_text())
    assert doc["objective"] == "length"
    assert [c["objective"] for c in doc["compared"]] == ["mu", "force"]


def test_plan_prints_a_table(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, stdout, _ = run(
        capsys, "plan", *START, "--grid", "61", "--no-figures", "--out", str(tmp_path)
    )
    assert code == 0
    assert "min mu_max" in stdout and "* length" in stdout and "  mu " in stdout


def test_plan_reads_maps_from_a_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, scene: Scene
) -> None:
    maps = compute_maps(scene, grid=61)
    maps.save(tmp_path / "maps.npz", scene=scene)  # with the scene's fingerprint (issue 11)
    code, stdout, err = run(
        capsys, "plan", *START, "--maps", str(tmp_path / "maps.npz"), "--json",
        "--no-figures", "--out", str(tmp_path / "o"),
    )  # fmt: skip
    assert code == 0, err
    p = plan_path(scene, maps, start_deg=(105, 75), goal_deg=(130, 110))
    assert json.loads(stdout)["length_deg"] == pytest.approx(p.length_deg, rel=1e-12)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--start", "60", "140", "--goal", "130", "110"], "not a valid grasp"),
        ([*START, "--min-mu", "0.9"], "min_mu (--min-mu) >= 0.9 makes the goal unreachable"),
        ([*START, "--speed", "0"], "--speed"),
        ([*START, "--sheet", "-"], "sheet '-'"),
        ([*START, "--maps", "/nonexistent/maps.npz"], "--maps"),
    ],
)
def test_plan_errors_are_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, argv: list[str], needle: str
) -> None:
    code, stdout, err = run(
        capsys, "plan", *argv, "--grid", "61", "--no-figures", "--quiet", "--out", str(tmp_path)
    )
    assert code == 2 and stdout == ""
    assert err.count("\n") == 1 and err.startswith("dexplan plan: error: ")
    assert needle in err


def test_run_plan_demo(tmp_path: Path, scene: Scene) -> None:
    maps = compute_maps(scene, grid=61)
    res = run_plan_demo(scene, tmp_path, maps=maps, quiet=True)
    assert {"plan.json", "trajectory.csv", "comparison.png", "hand_strip.png"} <= set(res["files"])
    assert all((tmp_path / f).is_file() for f in res["files"])
    s = res["summary"]
    assert s["mu"]["min_mu_max"] >= s["length"]["min_mu_max"]
    assert s["length"]["length_deg"] <= s["mu"]["length_deg"]
    assert any("length" in line for line in res["lines"])


def test_path_figures_name_the_paths_and_tabulate_their_measures(scene: Scene) -> None:
    from dexplan.errors import ConfigurationError
    from dexplan.planning import plan_paths
    from dexplan.plotting import plan as pplot

    maps = compute_maps(scene, grid=61)
    paths = plan_paths(
        scene, maps, start_deg=(105, 75), goal_deg=(130, 110), objectives=("length", "mu")
    )
    fig = pplot.plot_paths_on_quantity(maps, list(paths.values()), "mu_max")
    texts = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert f"mu: smallest mu_max {paths['mu'].min_mu_max:.4g}" in texts
    assert any(t.startswith("length: length") and "smallest mu_max" in t for t in texts)
    assert "not valid (labels 1-3)" in texts  # the map's own legend is kept
    assert not fig.axes[0].get_legend()  # nothing covers the map
    cmp = pplot.plot_path_comparison(maps, paths)
    table = cmp.axes[1].tables[0]
    cells = table.get_celld()
    assert cells[(0, 0)].get_text().get_text() == "length"
    assert cells[(1, 0)].get_text().get_text() == f"{paths['length'].length_deg:.4g}"
    assert cells[(2, 1)].get_text().get_text() == f"{paths['mu'].min_mu_max:.4g}"
    assert cells[(2, 1)].get_text().get_fontweight() == "bold"
    strip = pplot.plot_hand_strip(scene, paths["mu"], frames=3)
    assert sum(ax.get_visible() for ax in strip.axes) == 3
    other = plan_path(scene, maps, start_deg=(105, 75), goal_deg=(130, 110))
    object.__setattr__(other, "sheet", "-")
    with pytest.raises(ConfigurationError, match="one sheet"):
        pplot.plot_path_comparison(maps, [paths["mu"], other])


def test_plan_objective_grip_reports_the_smallest_normal_force(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, scene: Scene
) -> None:
    """The registry's grip objective on the command line: a choice of --objective and of
    --compare, optimised and reported as min_normal_force (every compared plan has it too)."""
    argv = ["plan", "--start", "120", "90", "--goal", "105", "75", "--grid", "101"]
    code, stdout, err = run(
        capsys, *argv, "--objective", "grip", "--compare", "length", "--mu", "0.1",
        "--out", str(tmp_path / "g"), "--json", "--no-figures", "--quiet",
    )  # fmt: skip
    # mu = 0.1 is above the length plan's mu_max at its start (0.097): a note says so
    assert code == 0 and err.count("\n") == 1
    assert err.startswith("dexplan plan: note: length plan: friction mu = 0.1 is above mu_max")
    doc = json.loads(stdout)
    assert doc["objective"] == "grip" and doc["warnings"] == []
    assert doc["compared"][0]["warnings"] == [err.split("length plan: ", 1)[1].rstrip("\n")]
    assert doc["objective_value"] == doc["min_normal_force"] > 0
    other = doc["compared"][0]
    assert other["objective"] == "length" and other["min_normal_force"] < doc["min_normal_force"]
    ref = plan_path(
        scene, compute_maps(scene, grid=101), start_deg=(120, 90), goal_deg=(105, 75),
        objective="grip", mu=0.1,
    )  # fmt: skip
    assert doc["min_normal_force"] == pytest.approx(ref.min_normal_force, rel=1e-12)
