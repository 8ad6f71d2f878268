"""Issue 11: plans on grids without a valid cell, maps of another scene, plans that end
exactly at the requested angles, and plans at a friction above their mu_max."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

import dexplan
from dexplan.cli import main
from dexplan.engine import NumpyEngine
from dexplan.errors import ConfigurationError, PlanningError
from dexplan.maps import MapSet, compute_maps, load_maps
from dexplan.maps.mapset import FINGERPRINT_SHORT, scene_fingerprint
from dexplan.mechanics import VALID, grasp_labels
from dexplan.model import Scene, scene_from_dict, scene_to_dict, scene_to_toml
from dexplan.planning import OBJECTIVES, path_measures, plan_path

START, GOAL = (105.0, 75.0), (130.0, 110.0)
# off the grid of 101 points per axis (step 1 deg): formerly planned from cell (111, 78)
# to cell (130, 111), 0.361 and 0.566 deg from what was asked
OFF_START, OFF_GOAL = (111.3, 78.2), (130.4, 110.6)


@pytest.fixture(scope="module")
def maps101(scene: Scene) -> MapSet:
    return compute_maps(scene, grid=101, workers=1)


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err: str, command: str) -> str:
    assert err.count("\n") == 1 and err.startswith(f"dexplan {command}: error: "), err
    return err


# ----------------------------------------------------------------------------
# A. a grid without a valid cell
# ----------------------------------------------------------------------------


def test_a_grid_without_a_valid_cell_is_a_planning_error(scene: Scene) -> None:
    maps = compute_maps(scene, grid=5, workers=1)
    assert not maps.sheets["+"].valid.any()  # yet start and goal are valid grasps
    with pytest.raises(PlanningError, match=r"no valid cell on sheet '\+' of the 5x5 grid"):
        plan_path(scene, maps, start_deg=START, goal_deg=GOAL)


def test_plan_on_a_grid_without_a_valid_cell_says_so_and_writes_nothing(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "p"
    code, stdout, err = run(
        capsys, "plan", "--start", "105", "75", "--goal", "130", "110", "--grid", "5",
        "--out", str(out), "--quiet",
    )  # fmt: skip
    assert code == 2 and stdout == ""
    assert "no valid cell on sheet '+' of the 5x5 grid" in one_error_line(err, "plan")
    assert "finer grid (--grid)" in err
    assert not out.exists()


def test_explore_plan_on_a_grid_without_a_valid_cell_says_so(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    pytest.importorskip("plotly")
    out = tmp_path / "e.html"
    code, _, err = run(
        capsys, "explore", "--grid", "5", "--plan", "105", "75", "130", "110",
        "--out", str(out), "--quiet",
    )  # fmt: skip
    assert code == 2
    assert "no valid cell on sheet '+' of the 5x5 grid" in one_error_line(err, "explore")
    assert not out.exists()


def test_demo_on_a_grid_without_a_valid_cell_fails_before_writing(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "d"
    code, stdout, err = run(capsys, "demo", "--grid", "2", "--out", str(out), "--quiet")
    assert code == 2 and stdout == ""
    assert "no valid cell on sheet '+' of the 2x2 grid" in one_error_line(err, "demo")
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no staging folder left either


# ----------------------------------------------------------------------------
# B. maps of another scene
# ----------------------------------------------------------------------------


def heavier(scene: Scene) -> Scene:
    """The same scene, name included, with an object twice as heavy."""
    d = scene_to_dict(scene)
    d["object"]["mass"] = 2.0 * d["object"]["mass"]
    return scene_from_dict(d)


def without_fingerprint(src: Path, dst: Path) -> None:
    """A maps file as dexplan wrote it before the fingerprint was stored."""
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files if k != "scene_fingerprint"}
    np.savez(dst, **arrays)


def test_the_fingerprint_is_of_the_whole_canonical_scene(scene: Scene) -> None:
    fp = scene_fingerprint(scene)
    assert len(fp) == 64 and int(fp, 16) >= 0
    # the scene written back and read again (canonical form) has the same fingerprint
    assert scene_fingerprint(dexplan.model.scene_from_toml(scene_to_toml(scene))) == fp
    other = heavier(scene)
    assert other.name == scene.name and scene_fingerprint(other) != fp


def test_maps_files_keep_the_scene_fingerprint_and_their_path(scene: Scene, tmp_path: Path) -> None:
    maps = compute_maps(scene, grid=21, workers=1)
    path = tmp_path / "maps.npz"
    maps.save(path, scene=scene)
    back = load_maps(path)
    assert back.scene_fingerprint == scene_fingerprint(scene)
    assert back.source == str(path)
    back.check_scene(scene)  # no error
    renamed = scene_from_dict({**scene_to_dict(scene), "name": "other"})
    with pytest.raises(ConfigurationError, match="not the scene of the maps"):
        maps.save(tmp_path / "x.npz", scene=renamed)
    with pytest.raises(ConfigurationError, match="another scene"):  # same name, not the scene
        back.check_scene(heavier(scene))


def test_maps_of_another_scene_of_the_same_name_are_refused(
    capsys: pytest.CaptureFixture[str], scene: Scene, tmp_path: Path
) -> None:
    maps = compute_maps(scene, grid=61, workers=1)
    path = tmp_path / "maps.npz"
    maps.save(path, scene=scene)
    other = heavier(scene)
    scene_file = tmp_path / "heavier.toml"
    scene_file.write_text(scene_to_toml(other))
    code, stdout, err = run(
        capsys, "plan", str(scene_file), "--start", "105", "75", "--goal", "130", "110",
        "--maps", str(path), "--no-figures", "--quiet", "--out", str(tmp_path / "o"),
    )  # fmt: skip
    assert code == 2 and stdout == ""
    one_error_line(err, "plan")
    short = FINGERPRINT_SHORT
    assert scene_fingerprint(scene)[:short] in err and scene_fingerprint(other)[:short] in err
    assert str(path) in err and "another scene" in err
    assert not (tmp_path / "o").exists()
    # the library refuses them the same way
    with pytest.raises(ConfigurationError, match="another scene"):
        plan_path(other, load_maps(path), start_deg=START, goal_deg=GOAL)


def test_maps_files_without_a_fingerprint_are_refused(
    capsys: pytest.CaptureFixture[str], scene: Scene, tmp_path: Path
) -> None:
    maps = compute_maps(scene, grid=61, workers=1)
    maps.save(tmp_path / "new.npz", scene=scene)
    old = tmp_path / "old.npz"
    without_fingerprint(tmp_path / "new.npz", old)
    assert load_maps(old).scene_fingerprint is None
    code, _, err = run(
        capsys, "plan", "--start", "105", "75", "--goal", "130", "110", "--maps", str(old),
        "--no-figures", "--quiet", "--out", str(tmp_path / "o"),
    )  # fmt: skip
    assert code == 2
    assert "no scene fingerprint" in one_error_line(err, "plan")
    assert str(old) in err and "recompute them with dexplan map" in err


@pytest.mark.parametrize("kind", ["text", "npy", "zip"])
def test_a_file_that_is_not_a_maps_file_is_named(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, kind: str
) -> None:
    path = tmp_path / f"notes.{kind}"
    if kind == "text":
        path.write_text("theta1 = 105\n")
    elif kind == "npy":
        with path.open("wb") as f:
            np.save(f, np.arange(3.0))
    else:
        with zipfile.ZipFile(path, "w") as z:
            z.writestr("readme.txt", "hello")
    with pytest.raises(ConfigurationError, match="is not a dexplan maps file"):
        load_maps(path)
    code, _, err = run(
        capsys, "plan", "--start", "105", "75", "--goal", "130", "110", "--maps", str(path),
        "--no-figures", "--quiet", "--out", str(tmp_path / "o"),
    )  # fmt: skip
    assert code == 2
    assert f"--maps: {path} is not a dexplan maps file" in one_error_line(err, "plan")
    assert "pickle" not in err


def test_maps_of_dexplan_map_plan_with_their_scene(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, _, err = run(
        capsys, "map", "--grid", "41", "--no-figures", "--quiet", "--out", str(tmp_path / "m")
    )
    assert code == 0, err
    code, stdout, err = run(
        capsys, "plan", "--start", "105", "75", "--goal", "130", "110",
        "--maps", str(tmp_path / "m" / "maps.npz"), "--no-figures", "--quiet", "--json",
        "--out", str(tmp_path / "o"),
    )  # fmt: skip
    assert code == 0, err
    assert json.loads(stdout)["waypoints"][0]["theta_deg"] == [105.0, 75.0]


# ----------------------------------------------------------------------------
# C. exact start and goal
# ----------------------------------------------------------------------------


def dense_labels(scene: Scene, th: NDArray[np.float64], per: int = 50) -> NDArray[np.int8]:
    t = np.linspace(0.0, 1.0, per, endpoint=False)
    seg = th[:-1, None] + t[None, :, None] * np.diff(th, axis=0)[:, None]
    pts = np.concatenate([seg.reshape(-1, 2), th[-1:]])
    return np.asarray(grasp_labels(scene, np.radians(pts), sheet="+"))


@pytest.mark.parametrize("obj", list(OBJECTIVES))
def test_plans_start_and_end_exactly_where_asked(scene: Scene, maps101: MapSet, obj: str) -> None:
    p = plan_path(scene, maps101, start_deg=OFF_START, goal_deg=OFF_GOAL, objective=obj)
    assert p.theta_deg[0].tolist() == list(OFF_START)
    assert p.theta_deg[-1].tolist() == list(OFF_GOAL)
    assert (dense_labels(scene, p.theta_deg) == VALID).all()
    # the measures are of the whole path, the joining pieces included: the first
    # waypoint's mu_max is the exact start's, for the direction it leaves in
    d = p.theta_deg[1] - p.theta_deg[0]
    mm = dexplan.mu_max(scene, np.radians(OFF_START), sheet="+", joint_velocity=d)
    assert p.mu_max[0] == pytest.approx(float(mm), rel=1e-9)
    again = path_measures(scene, p.theta_deg, sheet="+")
    assert dict(again.summary) == pytest.approx(dict(p.summary), rel=1e-12)
    assert p.objective_value == p.summary[OBJECTIVES[obj].summary]


def test_unsmoothed_plans_join_the_exact_ends_to_the_grid_path(
    scene: Scene, maps101: MapSet
) -> None:
    p = plan_path(scene, maps101, start_deg=OFF_START, goal_deg=OFF_GOAL, smooth=False)
    th = p.theta_deg
    assert th[0].tolist() == list(OFF_START) and th[-1].tolist() == list(OFF_GOAL)
    # the second and the second-to-last waypoints are the nearest valid cells, joined to
    assert th[1].tolist() == [111.0, 78.0] and th[-2].tolist() == [130.0, 111.0]
    assert p.verified_samples >= 10 * (p.n_waypoints - 1)
    # a bottleneck objective joins the cell whose piece is best for it (the mechanics
    # are those of the direction of motion), here not the nearest one
    q = plan_path(
        scene, maps101, start_deg=OFF_START, goal_deg=OFF_GOAL, objective="mu", smooth=False
    )
    assert q.theta_deg[0].tolist() == list(OFF_START)
    assert q.theta_deg[-1].tolist() == list(OFF_GOAL)
    assert q.theta_deg[1].tolist() != [111.0, 78.0]
    assert q.min_mu_max > p.min_mu_max


def test_plan_json_starts_and_ends_at_the_requested_angles(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, stdout, err = run(
        capsys, "plan", "--grid", "101", "--start", *map(str, OFF_START),
        "--goal", *map(str, OFF_GOAL), "--json", "--no-figures", "--quiet",
        "--out", str(tmp_path / "p"),
    )  # fmt: skip
    assert code == 0 and err == ""
    doc = json.loads(stdout)
    for d in (doc, *doc["compared"]):
        assert d["waypoints"][0]["theta_deg"] == list(OFF_START)
        assert d["waypoints"][-1]["theta_deg"] == list(OFF_GOAL)


def _with_invalid(monkeypatch: pytest.MonkeyPatch, bad: Any) -> None:
    real = NumpyEngine.labels

    def fake(self: NumpyEngine, theta: Any, sheet: Any) -> NDArray[np.int8]:
        lab = np.array(real(self, theta, sheet))
        lab[bad(np.degrees(theta))] = 3
        return lab

    monkeypatch.setattr(NumpyEngine, "labels", fake)


def test_another_nearby_cell_is_joined_when_the_nearest_ones_piece_fails(
    scene: Scene, maps101: MapSet, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a sliver between the start and its nearest valid cell (111, 78)
    def blob(th: NDArray[np.float64]) -> NDArray[np.bool_]:
        return np.hypot(th[..., 0] - 111.15, th[..., 1] - 78.1) < 0.05

    _with_invalid(monkeypatch, blob)
    p = plan_path(
        scene, maps101, start_deg=OFF_START, goal_deg=OFF_GOAL, smooth=False, backend="numpy"
    )
    th = p.theta_deg
    assert th[0].tolist() == list(OFF_START)
    assert th[1].tolist() != [111.0, 78.0]  # another cell
    t = np.linspace(0.0, 1.0, 401)
    seg = th[:-1, None] + t[None, :, None] * np.diff(th, axis=0)[:, None]
    assert not blob(seg.reshape(-1, 2)).any()


def test_an_end_that_no_piece_joins_to_the_grid_is_a_planning_error(
    scene: Scene, maps101: MapSet, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a ring round the start that every straight piece to a nearby cell crosses
    def ring(th: NDArray[np.float64]) -> NDArray[np.bool_]:
        r = np.hypot(th[..., 0] - OFF_START[0], th[..., 1] - OFF_START[1])
        return (r > 0.1) & (r < 0.2)

    _with_invalid(monkeypatch, ring)
    with pytest.raises(PlanningError, match=r"start \(111.3, 78.2\) cannot be joined"):
        plan_path(scene, maps101, start_deg=OFF_START, goal_deg=OFF_GOAL, backend="numpy")


# ----------------------------------------------------------------------------
# D. friction above mu_max
# ----------------------------------------------------------------------------


def test_a_plan_at_a_friction_above_its_mu_max_says_where(scene: Scene, maps101: MapSet) -> None:
    p = plan_path(scene, maps101, start_deg=START, goal_deg=GOAL, mu=0.3)
    assert p.mu_max[0] < 0.3 and p.normal_forces[0].min() < 0  # the issue's -2.87 N
    (w,) = p.warnings
    assert "friction mu = 0.3 is above mu_max" in w
    assert "first at waypoint 0, theta = (105, 75) deg" in w
    assert f"mu_max = {p.mu_max[0]:.4g}" in w
    assert f"at {int((p.mu_max < 0.3).sum())} of {p.n_waypoints} waypoints" in w
    assert p.to_dict()["warnings"] == [w]
    # at or below the path's mu_max everywhere: nothing to say
    assert plan_path(scene, maps101, start_deg=START, goal_deg=GOAL).warnings == ()
    q = plan_path(scene, maps101, start_deg=START, goal_deg=GOAL, mu=0.3, objective="mu")
    assert q.min_mu_max >= 0.3 and q.warnings == ()


def test_strict_refuses_a_plan_at_a_friction_above_its_mu_max(
    scene: Scene, maps101: MapSet
) -> None:
    with pytest.raises(PlanningError, match=r"objective length: friction mu = 0.3 .*strict"):
        plan_path(scene, maps101, start_deg=START, goal_deg=GOAL, mu=0.3, strict=True)
    q = plan_path(
        scene, maps101, start_deg=START, goal_deg=GOAL, mu=0.3, objective="mu", strict=True
    )
    assert q.warnings == ()


def test_plan_cli_notes_a_friction_above_mu_max_and_strict_refuses_it(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    argv = ["plan", "--start", "105", "75", "--goal", "130", "110", "--grid", "101", "--mu", "0.3"]
    out = tmp_path / "p"
    code, stdout, err = run(capsys, *argv, "--json", "--no-figures", "--quiet", "--out", str(out))
    assert code == 0
    assert err.count("\n") == 1  # the length plan's note; the mu plan keeps mu_max >= 0.3
    assert err.startswith("dexplan plan: note: length plan: friction mu = 0.3 is above mu_max")
    assert "first at waypoint 0, theta = (105, 75) deg, where mu_max = 0.04277" in err
    doc = json.loads((out / "plan.json").read_text())
    assert doc["objective"] == "length" and len(doc["warnings"]) == 1
    assert doc["warnings"][0] in err and doc["compared"][0]["warnings"] == []
    strict = tmp_path / "s"
    code, stdout, err = run(
        capsys, *argv, "--strict", "--no-figures", "--quiet", "--out", str(strict)
    )
    assert code == 2 and stdout == ""
    assert "refused: strict" in one_error_line(err, "plan")
    assert not strict.exists()
