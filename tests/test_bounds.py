"""Bounds on the bottleneck objectives, ties broken by length and the Pareto front
(:mod:`dexplan.planning.bounds`, ``dexplan plan --tie/--pareto``)."""

from __future__ import annotations

import json
import re
from collections import deque
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from dexplan.cli import main
from dexplan.engine import NumpyEngine
from dexplan.maps import MapSet, compute_maps
from dexplan.mechanics import DEFAULT_TOLERANCES, Sheet, analyse, as_friction
from dexplan.model import Scene
from dexplan.planning import (
    OBJECTIVES,
    connectivity_bound,
    direction_bests,
    plan_bounded,
    plan_paths,
)
from dexplan.planning.bounds import sector_directions

PAIRS = [((105, 75), (130, 110)), ((110, 80), (125, 100)), ((130, 110), (105, 75))]
BOTTLENECKS = ("mu", "margin", "force", "torque", "grip")


@pytest.fixture(scope="module")
def maps101(scene: Scene) -> MapSet:
    return compute_maps(scene, grid=101)


def _random_valid_points(maps: MapSet, n: int, seed: int) -> NDArray[np.float64]:
    """Valid cells of sheet '+' (jittered by a tenth of a grid step)."""
    rng = np.random.default_rng(seed)
    cells = maps.sheets[Sheet.POS].region.cells
    pick = cells[rng.choice(cells.shape[0], size=n, replace=False)]
    pts = maps.grid.points_deg(pick)
    return pts + rng.uniform(-0.1, 0.1, pts.shape) * maps.grid.step


# ----------------------------------------------------------------------------
# the best over directions
# ----------------------------------------------------------------------------


def test_sector_directions_bisect_the_sectors() -> None:
    k = np.array([[[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]])  # lines at 90, 0 and 135 deg
    d = sector_directions(k, edges=True)
    assert d.shape == (1, 12, 2)
    ang = np.degrees(np.arctan2(d[0, :, 1], d[0, :, 0])) % 360
    np.testing.assert_allclose(ang[:6], [45, 112.5, 157.5, 225, 292.5, 337.5], atol=1e-9)
    np.testing.assert_allclose(np.sort(ang[6:]), [0, 90, 135, 180, 270, 315], atol=1e-9)
    np.testing.assert_allclose(np.hypot(*d[0].T), 1.0)


@pytest.mark.parametrize("mu", [0.0, 0.25])
def test_best_over_directions_against_3600_directions(
    scene: Scene, maps101: MapSet, mu: float
) -> None:
    """At random valid points: the sector argument gives exactly the best mu_max (and the
    forces' and torques' best) over 3600 directions, and the margin within the brute
    force's resolution (half of 0.1 deg) above it."""
    pts = _random_valid_points(maps101, 12, seed=14)
    eng = NumpyEngine(scene, friction=as_friction(mu, scene.n_contacts), tol=DEFAULT_TOLERANCES)
    best = direction_bests(eng, pts, sheet=Sheet.POS)
    ang = np.arange(3600) * (2 * np.pi / 3600)
    w = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    for k, p in enumerate(pts):
        r = analyse(
            scene,
            np.radians(np.broadcast_to(p, (3600, 2))),
            sheet="+",
            mu=mu,
            joint_velocity=w,
        )
        brute = {
            "mu_max": r.mu_max.max(),
            "velocity_margin_deg": r.velocity_margin_deg.max(),
            "max_normal_force": r.normal_forces.max(-1).min(),
            "max_abs_joint_torque": np.abs(r.joint_torques).max(-1).min(),
            "min_normal_force": r.normal_forces.min(-1).max(),
        }
        for name in ("mu_max", "max_normal_force", "max_abs_joint_torque", "min_normal_force"):
            assert best[name][k] == pytest.approx(brute[name], rel=1e-9, abs=1e-12), (p, name)
        m = best["velocity_margin_deg"][k]
        assert brute["velocity_margin_deg"] - 1e-9 <= m <= brute["velocity_margin_deg"] + 0.05


def test_nominal_direction_bests_are_the_nominal_values(scene: Scene) -> None:
    eng = NumpyEngine(scene, friction=as_friction(0.0, 3), tol=DEFAULT_TOLERANCES)
    pts = np.array([[105.0, 75.0], [130.0, 110.0]])
    best = direction_bests(eng, pts, sheet=Sheet.POS, direction="nominal")
    r = analyse(scene, np.radians(pts), sheet="+")
    np.testing.assert_array_equal(best["mu_max"], r.mu_max)
    np.testing.assert_array_equal(best["velocity_margin_deg"], r.velocity_margin_deg)


# ----------------------------------------------------------------------------
# the connectivity bound
# ----------------------------------------------------------------------------


def _flood_fill_bound(
    n: int, src: NDArray[np.int64], dst: NDArray[np.int64], v: NDArray[np.float64],
    starts: list[int], goals: list[int],
) -> float:  # fmt: skip
    """The largest level whose flood fill from the starts reaches a goal (brute force)."""
    nbrs: list[list[int]] = [[] for _ in range(n)]
    for a, b in zip(src.tolist(), dst.tolist(), strict=True):
        nbrs[a].append(b)
        nbrs[b].append(a)
    best = -np.inf
    for level in np.unique(v[np.isfinite(v)]):
        seen = {s for s in starts if v[s] >= level}
        todo = deque(seen)
        while todo:
            a = todo.popleft()
            for b in nbrs[a]:
                if b not in seen and v[b] >= level:
                    seen.add(b)
                    todo.append(b)
        if any(g in seen for g in goals):
            best = max(best, float(level))
    return best


@pytest.mark.parametrize("seed", range(6))
def test_connectivity_bound_against_flood_fill(seed: int) -> None:
    rng = np.random.default_rng(seed)
    side = 9
    valid = rng.random((side, side)) < 0.75
    ids = -np.ones((side, side), dtype=np.int64)
    ids[valid] = np.arange(int(valid.sum()))
    n = int(valid.sum())
    src, dst = [], []
    for i, j in zip(*np.nonzero(valid), strict=True):
        for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
            a, b = i + di, j + dj
            if 0 <= a < side and 0 <= b < side and valid[a, b]:
                src.append(ids[i, j])
                dst.append(ids[a, b])
    s, d = np.array(src, dtype=np.int64), np.array(dst, dtype=np.int64)
    v = np.round(rng.random(n), 2)  # ties among the values
    v[rng.random(n) < 0.05] = np.nan  # never passable
    starts = rng.choice(n, size=2, replace=False).tolist()
    goals = rng.choice(n, size=2, replace=False).tolist()
    want = _flood_fill_bound(n, s, d, v, starts, goals)
    assert connectivity_bound(n, s, d, v, starts, goals) == want


def test_connectivity_bound_of_disconnected_ends_is_minus_infinity() -> None:
    v = np.array([1.0, 1.0, 1.0, 1.0])
    assert connectivity_bound(4, [0, 2], [1, 3], v, [0], [3]) == -np.inf
    assert connectivity_bound(4, [0, 1, 2], [1, 2, 3], v, [0], [3]) == 1.0


# ----------------------------------------------------------------------------
# bounds of plans
# ----------------------------------------------------------------------------


@pytest.mark.parametrize(("start", "goal"), PAIRS)
def test_no_plan_beats_its_bound(
    scene: Scene, maps101: MapSet, start: tuple[int, int], goal: tuple[int, int]
) -> None:
    r = plan_bounded(scene, maps101, start_deg=start, goal_deg=goal, objectives=BOTTLENECKS)
    for o in BOTTLENECKS:
        p, b = r.paths[o], r.bounds[o]
        sign = OBJECTIVES[o].sign
        assert p.objective_bound == b.endpoint == b.value
        assert sign * p.objective_value <= sign * b.endpoint + 1e-12, (o, start, goal)
        assert b.connectivity is not None
        assert sign * b.connectivity <= sign * b.endpoint  # it includes the ends
        assert b.endpoint in (b.start, b.goal)
        doc = p.to_dict()
        assert doc["objective_bound"] == b.endpoint
        assert doc["bounds"]["kind"] == ("upper" if sign > 0 else "lower")
        assert doc["bounds"]["tighter"] in ("endpoint", "connectivity")
        assert doc["bounds"]["gap"] == pytest.approx(b.gap(p.objective_value))
    # the sum objectives have none
    q = plan_bounded(scene, maps101, start_deg=start, goal_deg=goal, objectives=["length"])
    assert q.paths["length"].objective_bound is None and q.bounds == {}
    assert q.paths["length"].to_dict()["objective_bound"] is None


def test_untied_plans_are_todays_plans(scene: Scene, maps101: MapSet) -> None:
    """tie="none" (the default) returns exactly what plan_paths returns."""
    kw = {"start_deg": (105, 75), "goal_deg": (130, 110), "objectives": ["mu", "length"]}
    a = plan_bounded(scene, maps101, **kw).paths  # type: ignore[arg-type]
    b = plan_paths(scene, maps101, **kw)  # type: ignore[arg-type]
    for o in ("mu", "length"):
        np.testing.assert_array_equal(a[o].theta_deg, b[o].theta_deg)
        assert a[o].summary == b[o].summary and a[o].tie is None


@pytest.mark.parametrize("obj", ["mu", "margin", "force"])
def test_tie_length_is_no_longer_and_within_the_tolerance(
    scene: Scene, maps101: MapSet, obj: str
) -> None:
    kw = {"start_deg": (105, 75), "goal_deg": (130, 110), "objectives": [obj]}
    untied = plan_bounded(scene, maps101, **kw).paths[obj]  # type: ignore[arg-type]
    tied = plan_bounded(scene, maps101, tie="length", **kw).paths[obj]  # type: ignore[arg-type]
    assert tied.length_deg <= untied.length_deg
    sign = OBJECTIVES[obj].sign
    opt = untied.objective_value
    assert sign * tied.objective_value >= sign * opt - 1e-4 * abs(opt) - 1e-12
    assert tied.objective_value == tied.summary[OBJECTIVES[obj].summary]
    assert tied.tie is not None and tied.tie["untied_length_deg"] == untied.length_deg
    assert tied.tie["source"] in ("optimum", "straightened", "length plan")
    assert tied.constraints == untied.constraints == {}
    assert tied.verified_samples >= 10 * (tied.n_waypoints - 1)
    # still bounded
    assert sign * tied.objective_value <= sign * tied.objective_bound  # type: ignore[operator]


def test_tie_length_shortens_the_margin_plan(scene: Scene, maps101: MapSet) -> None:
    # on the 16-direction grid the margin optimum wanders (32 directions find a shorter one)
    kw = {
        "start_deg": (105, 75), "goal_deg": (130, 110), "objectives": ["margin"],
        "connectivity": 16, "method": "grid",
    }  # fmt: skip
    untied = plan_bounded(scene, maps101, **kw).paths["margin"]  # type: ignore[arg-type]
    tied = plan_bounded(scene, maps101, tie="length", **kw).paths["margin"]  # type: ignore[arg-type]
    assert tied.length_deg < untied.length_deg


@pytest.mark.parametrize("obj", ["mu", "margin", "force"])
def test_pareto_front_is_monotone(scene: Scene, maps101: MapSet, obj: str) -> None:
    r = plan_bounded(
        scene, maps101, start_deg=(105, 75), goal_deg=(130, 110), objectives=[obj],
        pareto=obj, pareto_levels=8,
    )  # fmt: skip
    front = r.pareto
    assert front is not None and len(front.points) == 8
    sign = front.sign
    levels = np.array([p.level for p in front.points])
    lengths = np.array([p.length_deg for p in front.points])
    values = np.array([p.value for p in front.points])
    assert np.all(np.diff(sign * levels) >= 0)  # stricter and stricter
    assert np.all(np.diff(lengths) >= 0)  # never shorter
    assert np.all(sign * values >= sign * levels)  # each path meets its level
    assert values[-1] == r.paths[obj].objective_value
    assert front.bound == r.bounds[obj].endpoint
    assert np.all(sign * values <= sign * front.bound)
    doc = front.to_dict()
    assert [p["length_deg"] for p in doc["points"]] == lengths.tolist()


# ----------------------------------------------------------------------------
# the command line
# ----------------------------------------------------------------------------

START = ["--start", "105", "75", "--goal", "130", "110"]


def test_cli_prints_the_bound_and_its_gap(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code = main(
        ["plan", *START, "--objective", "mu", "--grid", "101", "--no-figures",
         "--out", str(tmp_path / "p")]
    )  # fmt: skip
    out, _ = capsys.readouterr()
    assert code == 0
    m = re.search(r"^  mu (0\.\d+), at most (0\.\d+) \(gap (\d+\.\d) %\)", out, re.MULTILINE)
    assert m is not None, out
    value, bound, gap = (float(g) for g in m.groups())
    assert value <= bound and gap == pytest.approx(100 * (bound - value) / value, abs=0.2)
    doc = json.loads((tmp_path / "p" / "plan.json").read_text())
    assert doc["objective_bound"] == pytest.approx(bound, abs=1e-4)
    assert doc["compared"][0]["objective_bound"] is None  # the length plan


def test_cli_pareto_writes_table_figure_and_json(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out_dir = tmp_path / "q"
    code = main(
        ["plan", *START, "--objective", "margin", "--grid", "61", "--pareto",
         "--pareto-levels", "5", "--tie", "length", "--out", str(out_dir)]
    )  # fmt: skip
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "Pareto front, length against margin (deg):" in out
    rows = [ln.split() for ln in out.splitlines() if re.match(r"^\s+-?\d+\.?\d*\s+\d", ln)]
    assert len(rows) == 5
    lengths = [float(r[1]) for r in rows]
    assert lengths == sorted(lengths)
    assert (out_dir / "pareto.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads((out_dir / "plan.json").read_text())
    assert len(doc["pareto"]["points"]) == 5 and doc["tie"]["by"] == "length"
    assert doc["pareto"]["bound"] == doc["objective_bound"]


def test_cli_pareto_needs_a_bottleneck_objective(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code = main(["plan", *START, "--grid", "61", "--pareto", "--out", str(tmp_path)])
    _, err = capsys.readouterr()
    assert code == 2 and "--pareto needs a bottleneck --objective" in err
