"""Inter-cell plans (issue 13): a path through a chain of contact formations, joined at
edge-flush transition points, through the API and ``dexplan plan --goal-contacts``."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from dexplan.cli import main
from dexplan.errors import PlanningError
from dexplan.formations import CellAtlas, cell_atlas
from dexplan.mechanics import VALID
from dexplan.mechanics.pose import object_pose
from dexplan.mechanics.statics import grasp_labels
from dexplan.model import Scene
from dexplan.planning import InterCellPlan, plan_intercell

GRID = 201
START, GOAL = (105.0, 75.0), (136.0, 123.0)
QUERY = ["--start", "105", "75", "--goal", "136", "123", "--grid", str(GRID)]


@pytest.fixture(scope="module")
def atlas(scene: Scene) -> CellAtlas:
    return cell_atlas(scene, grid=GRID)


@pytest.fixture(scope="module")
def length_plan(scene: Scene, atlas: CellAtlas) -> InterCellPlan:
    return plan_intercell(
        scene, start_deg=START, goal_deg=GOAL, goal_contacts=(1, 5, 4), atlas=atlas
    )


@pytest.fixture(scope="module")
def mu_plan(scene: Scene, atlas: CellAtlas) -> InterCellPlan:
    return plan_intercell(
        scene, start_deg=START, goal_deg=GOAL, goal_contacts=(1, 5, 4), atlas=atlas, objective="mu"
    )


def test_default_scene_one_transition_on_finger2(length_plan: InterCellPlan) -> None:
    p = length_plan
    assert [s.formation.label for s in p.segments] == ["1-5-3", "1-5-4"]
    assert p.n_transitions == 1
    t = p.transitions[0]
    assert t.link == "finger2" and t.edge == (2, 3)  # vertex 3 -> 4, 1-based
    assert t.theta_deg[0] == pytest.approx(134.0, abs=1.0)
    np.testing.assert_array_equal(p.path.theta_deg[0], START)
    np.testing.assert_array_equal(p.path.theta_deg[-1], GOAL)
    # the straight line is the lower bound; the transition point costs little
    assert np.hypot(31, 48) <= p.length_deg < np.hypot(31, 48) + 0.5


@pytest.mark.parametrize("which", ["length_plan", "mu_plan"])
def test_segments_share_the_transition_point_and_its_pose(
    request: pytest.FixtureRequest, scene: Scene, which: str
) -> None:
    p: InterCellPlan = request.getfixturevalue(which)
    for i, t in enumerate(p.transitions):
        a, b = p.segments[i], p.segments[i + 1]
        np.testing.assert_array_equal(a.plan.theta_deg[-1], b.plan.theta_deg[0])
        np.testing.assert_array_equal(a.plan.theta_deg[-1], t.theta_deg)
        th = np.radians(t.theta_deg)
        pa = object_pose(a.formation.scene_of(scene), th, sheet=a.plan.sheet)
        pb = object_pose(b.formation.scene_of(scene), th, sheet=b.plan.sheet)
        assert np.abs(pa - pb).max() < 1e-9


@pytest.mark.parametrize("which", ["length_plan", "mu_plan"])
def test_every_segment_densely_valid_in_its_formation(
    request: pytest.FixtureRequest, scene: Scene, which: str
) -> None:
    """Dense samples (100 per piece, every waypoint) valid in the segment's own formation
    and sheet; an end on the flush curve is the one exception (F = 0 there up to
    rounding): its samples are taken from 1e-6 deg away."""
    p: InterCellPlan = request.getfixturevalue(which)
    for s in p.segments:
        th = s.plan.theta_deg
        u = np.linspace(0.0, 1.0, 101)[:, None, None]
        pts = (th[:-1] + u * (th[1:] - th[:-1])).reshape(-1, 2)
        keep = np.ones(pts.shape[0], dtype=bool)
        for end, step in ((th[0], s.start_step_deg), (th[-1], s.goal_step_deg)):
            if step:
                keep &= np.hypot(*(pts - end).T) > 1e-6
        labels = grasp_labels(
            s.formation.scene_of(scene), np.radians(pts[keep]), sheet=s.plan.sheet
        )
        assert (labels == VALID).all(), s.formation.label


def test_whole_plan_measures(length_plan: InterCellPlan, mu_plan: InterCellPlan) -> None:
    for p in (length_plan, mu_plan):
        segs = [s.plan for s in p.segments]
        assert p.length_deg == pytest.approx(sum(s.length_deg for s in segs), rel=1e-12)
        assert p.path.min_mu_max == min(s.min_mu_max for s in segs)
        assert p.path.max_normal_force == max(s.max_normal_force for s in segs)
        assert p.path.integral_inverse_mu == pytest.approx(
            sum(s.integral_inverse_mu for s in segs), rel=1e-12
        )
        n = sum(s.n_waypoints for s in segs) - (len(segs) - 1)
        assert p.path.n_waypoints == n == len(p.formation_labels)
        assert p.formation_labels[0] == "1-5-3" and p.formation_labels[-1] == "1-5-4"
    assert mu_plan.objective_value == mu_plan.path.min_mu_max
    assert mu_plan.objective_value > length_plan.path.min_mu_max


def test_transition_penalty(scene: Scene, atlas: CellAtlas, length_plan: InterCellPlan) -> None:
    p = plan_intercell(
        scene,
        start_deg=START,
        goal_deg=GOAL,
        goal_contacts=(1, 5, 4),
        atlas=atlas,
        transition_penalty=10.0,
    )
    assert p.penalised_objective_value == pytest.approx(p.length_deg + 10.0)
    assert p.length_deg == pytest.approx(length_plan.length_deg)


def test_cli_writes_segments(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "ic"
    code = main(["plan", *QUERY, "--goal-contacts", "1", "5", "4", "--out", str(out), "--quiet"])
    assert code == 0
    doc = json.loads((out / "plan.json").read_text())
    segs = doc["segments"]
    assert [s["contacts"] for s in segs] == [
        [[1, "finger1"], [5, "palm"], [3, "finger2"]],
        [[1, "finger1"], [5, "palm"], [4, "finger2"]],
    ]
    assert segs[0]["sheet"] == segs[1]["sheet"] == "+"
    assert segs[0]["waypoints"][-1]["theta_deg"] == segs[1]["waypoints"][0]["theta_deg"]
    (t,) = doc["transitions"]
    assert t["link"] == "finger2" and t["edge"] == [3, 4]
    assert t["theta_deg"] == segs[1]["waypoints"][0]["theta_deg"]
    assert doc["length_deg"] == pytest.approx(sum(s["length_deg"] for s in segs))
    assert doc["waypoints"][0]["theta_deg"] == [105.0, 75.0]
    rows = list(csv.DictReader((out / "trajectory.csv").open()))
    assert len(rows) == doc["n_waypoints"] == len(doc["waypoints"])
    assert rows[0]["formation"] == "1-5-3" and rows[-1]["formation"] == "1-5-4"
    assert any("|" in r["formation"] for r in rows)
    for name in ("paths_region.png", "paths_labels.png", "segments_region.png"):
        assert (out / name).stat().st_size > 0


@pytest.mark.parametrize(
    ("contacts", "goal", "needle"),
    [
        (["1", "1", "4"], ["136", "123"], "vertex 1 is repeated"),
        (["1", "5", "9"], ["136", "123"], "vertex 9 does not exist"),
        (["1", "2", "3"], ["136", "123"], "is never valid"),
        (["2", "1", "4"], ["115.5", "73.5"], "nearest reachable formation"),
    ],
)
def test_cli_errors(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    contacts: list[str],
    goal: list[str],
    needle: str,
) -> None:
    code = main(
        [
            "plan",
            "--start",
            "105",
            "75",
            "--goal",
            *goal,
            "--grid",
            str(GRID),
            "--goal-contacts",
            *contacts,
            "--out",
            str(tmp_path / "e"),
            "--no-figures",
        ]
    )
    _, err = capsys.readouterr()
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err


def test_unreachable_goal_names_the_nearest_formation(scene: Scene, atlas: CellAtlas) -> None:
    # 2-1-4 is valid on sheet + but no valid transition leads there from 1-5-3
    f = atlas.index_of((1, 0, 3))
    i, j = np.argwhere(atlas.regions[f].valid["+"])[0]
    goal = (float(atlas.theta1_deg[i]), float(atlas.theta2_deg[j]))
    with pytest.raises(PlanningError, match=r"nearest reachable formation is 1-5-[34]"):
        plan_intercell(scene, start_deg=START, goal_deg=goal, goal_contacts=(2, 1, 4), atlas=atlas)


def test_an_example_scene_plans_across_its_transition() -> None:
    """examples/example2.toml: from formation 4-1-3 onto 4-1-2 by rolling on left_finger."""
    from dexplan.model import load_scene

    scene = load_scene(Path(__file__).resolve().parents[1] / "examples" / "example2.toml")
    plan = plan_intercell(
        scene,
        start_deg=(43.766666666666666, 46.333333333333336),
        goal_deg=(36.53333333333333, 38.06666666666667),
        goal_contacts=(4, 1, 2),
        grid=151,
    )
    assert [s.formation.label for s in plan.segments] == ["4-1-3", "4-1-2"]
    (t,) = plan.transitions
    assert t.link == "left_finger"
    # the transition lies on the known flush curve (theta1 20..53, theta2 41..46 at grid 201)
    assert 20.0 <= float(t.theta_deg[0]) <= 53.0 and 40.5 <= float(t.theta_deg[1]) <= 46.0
    a, b = plan.segments
    assert np.array_equal(a.plan.theta_deg[-1], b.plan.theta_deg[0])
    assert plan.path.length_deg == pytest.approx(a.plan.length_deg + b.plan.length_deg)
