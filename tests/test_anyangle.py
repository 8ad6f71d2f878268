"""The any-angle planner: sector tables against the engine, the compiled search against a
brute force, closed-form optima of synthetic sector fields, zigzags, the planner and the
command line."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from dexplan.cli import main
from dexplan.engine import NumpyEngine
from dexplan.errors import ConfigurationError, PlanningError
from dexplan.maps import Grid, MapSet, ValidRegion, compute_maps
from dexplan.mechanics import DEFAULT_TOLERANCES, VALID, Sheet, as_friction, sliding_velocity_matrix
from dexplan.model import Scene, default_scene
from dexplan.planning import plan_path
from dexplan.planning.anyangle import (
    AnyAngleSearch,
    SectorTables,
    moves_within,
    reference_search,
    sector_tables,
)
from dexplan.planning.objectives import PATH_QUANTITIES, objective
from dexplan.planning.planner import Planner, PlanRequest
from dexplan.planning.sectors import sector_bisectors, sector_rays
from dexplan.planning.zigzag import zig_legs


@pytest.fixture(scope="module")
def scene() -> Scene:
    return default_scene()


@pytest.fixture(scope="module")
def maps61(scene: Scene) -> MapSet:
    return compute_maps(scene, grid=61, backend="numpy")


# ----------------------------------------------------------------------------
# moves and sectors
# ----------------------------------------------------------------------------


def test_moves_within_are_every_primitive_move_once() -> None:
    for reach, count in ((1, 8), (2, 16), (3, 32), (5, 80), (12, 368)):
        moves = moves_within(reach)
        assert len(moves) == count == len(set(moves))
        assert all(math.gcd(a, b) == 1 and max(abs(a), abs(b)) <= reach for a, b in moves)
        ang = [math.atan2(b, a) % math.tau for a, b in moves]
        assert ang == sorted(ang)
    with pytest.raises(ConfigurationError, match=r"reach must be an integer in 1\.\.40, got 0"):
        moves_within(0)


def test_sector_values_are_constant_within_a_sector(scene: Scene) -> None:
    # random valid points and directions: the engine's value equals the table's value of
    # the direction's sector (the premise of the tables), and the margin is the angle to
    # the nearest ray
    rng = np.random.default_rng(3)
    eng = NumpyEngine(scene, friction=as_friction(0.2, 3), tol=DEFAULT_TOLERANCES)
    pts = np.column_stack([rng.uniform(100, 135, 400), rng.uniform(70, 120, 400)])
    ok = eng.labels(np.radians(pts), Sheet.POS) == VALID
    pts = pts[ok][:60]
    tables = sector_tables(eng, pts, sheet=Sheet.POS)
    rays = np.asarray(tables.rays)
    phi = rng.uniform(0, 2 * np.pi, pts.shape[0])
    d = np.column_stack([np.cos(phi), np.sin(phi)])
    r = eng.analyse(np.radians(pts), d, Sheet.POS)
    sec = (np.sum(rays <= phi[:, None], axis=1) - 1) % rays.shape[1]
    for name, q in PATH_QUANTITIES.items():
        got = q.at(r)
        if q.directional:
            diff = np.abs((rays - phi[:, None] + np.pi) % (2 * np.pi) - np.pi).min(axis=1)
            np.testing.assert_allclose(got, np.degrees(diff), atol=1e-9)
            continue
        want = q.sign * np.asarray(tables.values[name])[np.arange(pts.shape[0]), sec]
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12, err_msg=name)


def test_sector_rays_are_the_rolling_directions(scene: Scene) -> None:
    t = np.radians([[105.0, 75.0], [130.0, 110.0]])  # valid grasps on sheet +
    k = sliding_velocity_matrix(scene, t, sheet=Sheet.POS)
    rays = sector_rays(k)
    assert rays.shape == (2, 6)
    # each ray is a zero of one contact's sliding velocity; antipodal pairs
    for p in range(2):
        d = np.column_stack([np.cos(rays[p]), np.sin(rays[p])])
        assert np.all(np.abs(k[p] @ d.T).min(axis=0) < 1e-12)
        opposite = np.mod(rays[p] + np.pi, 2 * np.pi)
        assert np.allclose(np.sort(opposite), rays[p], atol=1e-12)
    b = sector_bisectors(rays)
    ang = np.mod(np.arctan2(b[..., 1], b[..., 0]), 2 * np.pi)
    upper = np.concatenate([rays[:, 1:], rays[:, :1] + 2 * np.pi], axis=1)
    assert np.all(((ang - rays) % (2 * np.pi)) < (upper - rays))


# ----------------------------------------------------------------------------
# the compiled search against brute force
# ----------------------------------------------------------------------------

CASES = [
    ("mu", {}, True),
    ("mu", {}, False),
    ("margin", {}, True),
    ("force", {}, True),
    ("torque", {"min_mu": 0.2}, True),
    ("grip", {}, True),
    ("mu", {"max_force": 30.0}, True),
    ("mu", {"min_margin": 5.0}, True),
    ("length", {}, True),
    ("length", {"min_mu": 0.3}, True),
    ("mean-mu", {}, True),
]


@pytest.mark.parametrize(("name", "limits", "zigzag"), CASES)
@pytest.mark.parametrize("reach", [3, 6])
def test_search_equals_brute_force(
    scene: Scene, maps61: MapSet, name: str, limits: dict[str, float], zigzag: bool, reach: int
) -> None:
    pl = Planner(
        scene, maps61, PlanRequest(start_deg=(105, 75), goal_deg=(130, 110), mu=0.3, reach=reach)
    )
    sa = pl.search
    sa = AnyAngleSearch(sa.region, sa.grid, sa.tables, reach, zigzag=zigzag)
    obj = objective(name)
    s, g = pl._s_cell, pl._g_cell
    want = reference_search(sa, obj, s, g, limits=limits)
    route = sa.route(obj, s, g, limits=limits)
    if not math.isfinite(want):
        assert route is None
        return
    assert route is not None
    assert route.value == pytest.approx(want, rel=1e-12, abs=1e-12)
    # the route is made of the search's moves between its cells
    cells = sa.region.cells[route.cells]
    steps = {tuple(x) for x in np.diff(cells, axis=0).tolist()}
    assert steps <= set(sa.moves)
    assert route.cells[0] == s and route.cells[-1] == g


def test_zigzags_raise_the_search_on_a_reverse_pair(scene: Scene, maps61: MapSet) -> None:
    pl = Planner(scene, maps61, PlanRequest(start_deg=(130, 110), goal_deg=(105, 75)))
    base = pl.search
    obj = objective("mu")
    plain = AnyAngleSearch(base.region, base.grid, base.tables, 12, zigzag=False)
    s, g = pl._s_cell, pl._g_cell
    r0, r1 = plain.route(obj, s, g), base.route(obj, s, g)
    assert r0 is not None and r1 is not None
    assert r1.value >= r0.value and r1.zigzag and not r0.zigzag


# ----------------------------------------------------------------------------
# synthetic sector fields with closed-form optima
# ----------------------------------------------------------------------------


def _field(
    n: int, rays_of: object, values_of: object, extent: float = 10.0
) -> tuple[AnyAngleSearch, Grid]:
    axis = np.linspace(0.0, extent, n)
    grid = Grid.of_axes(axis, axis)
    region = ValidRegion(np.full((n, n), VALID, dtype=np.int8))
    pts = grid.points_deg(region.cells)
    rays = np.sort(np.mod(rays_of(pts), 2 * np.pi), axis=1)  # type: ignore[operator]
    vals = values_of(pts, rays)  # type: ignore[operator]
    tables = SectorTables(rays, {"mu_max": vals}, {}, False)
    return AnyAngleSearch(region, grid, tables, 12), grid


def _cell(grid: Grid, p: tuple[float, float]) -> int:
    i, j = grid.nearest_index(np.array(p))
    return int(i) * grid.shape[1] + int(j)


def test_closed_form_straight_up_needs_a_zigzag() -> None:
    # lines at 60 and 120 deg everywhere: sectors up (60-120) and down (240-300) are poor
    # (0.1), left and right good with f = 1 - 0.5 |x1 - 5|. From (5, 1) straight up to
    # (5, 9) a zigzag between the good sectors keeps x1 = 5: the optimum is exactly 1 (no
    # path can beat f at its start); moves in good sectors only must leave x1 = 5.
    def rays_of(p: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.radians([60.0, 120.0, 240.0, 300.0]), (p.shape[0], 4))

    def values_of(p: np.ndarray, rays: np.ndarray) -> np.ndarray:
        f = 1.0 - 0.5 * np.abs(p[:, 0] - 5.0)
        v = np.empty((p.shape[0], 4))
        v[:, 0] = 0.1  # 60-120
        v[:, 1] = f  # 120-240
        v[:, 2] = 0.1  # 240-300
        v[:, 3] = f  # 300-420
        return v

    sa, grid = _field(101, rays_of, values_of)
    obj = objective("mu")
    r = sa.route(obj, _cell(grid, (5, 1)), _cell(grid, (5, 9)))
    assert r is not None and r.zigzag
    assert r.value == pytest.approx(1.0, rel=5e-3)
    plain = AnyAngleSearch(sa.region, sa.grid, sa.tables, 12, zigzag=False)
    r0 = plain.route(obj, _cell(grid, (5, 1)), _cell(grid, (5, 9)))
    assert r0 is not None and r0.value < r.value


@pytest.mark.parametrize("n", [201, 301])
def test_closed_form_spiral_follows_a_rotating_cone(n: int) -> None:
    # around c = (5, 5) the only good directions at a point of radius r, polar angle a
    # are those from the counter-clockwise tangent (a + 90 deg) to 30 deg outwards of it:
    # a path spirals out, its radius never decreasing. With value 1 - 0.2 (r - 2) there,
    # from radius 2 at a = 0 to radius 2.5 at a = 90 deg the optimum is the goal's value
    # 1 - 0.2 * 0.5 = 0.9: every admissible path ends at its largest radius. (At 101
    # points the cells are too coarse for the narrow rotating cone: no path at all.)
    c = np.array([5.0, 5.0])

    def rays_of(p: np.ndarray) -> np.ndarray:
        a = np.arctan2(p[:, 1] - c[1], p[:, 0] - c[0])
        t = a + np.pi / 2
        return np.column_stack([t - np.radians(30), t, t + np.pi - np.radians(30), t + np.pi])

    def values_of(p: np.ndarray, rays: np.ndarray) -> np.ndarray:
        r = np.hypot(*(p - c).T)
        a = np.arctan2(p[:, 1] - c[1], p[:, 0] - c[0])
        good_mid = np.mod(a + np.pi / 2 - np.radians(15), 2 * np.pi)  # the good sector's middle
        v = np.full(rays.shape, 0.0)
        upper = np.concatenate([rays[:, 1:], rays[:, :1] + 2 * np.pi], axis=1)
        inside = ((good_mid[:, None] - rays) % (2 * np.pi)) < (upper - rays)
        v[inside] = (1.0 - 0.2 * (r - 2.0))[:, None].repeat(4, 1)[inside]
        return v

    sa, grid = _field(n, rays_of, values_of)
    sa = AnyAngleSearch(sa.region, sa.grid, sa.tables, 12, zigzag=False)
    obj = objective("mu")
    r = sa.route(obj, _cell(grid, (7.0, 5.0)), _cell(grid, (5.0, 7.5)))
    assert r is not None
    assert r.value == pytest.approx(0.9, rel=5e-3)
    assert r.value <= 0.9 + 1e-12


def test_zig_legs_advance_exactly() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        phi = rng.uniform(0, 2 * np.pi)
        a, b = phi - rng.uniform(0.05, 1.5), phi + rng.uniform(0.05, 1.5)
        d = rng.uniform(0.1, 2.0) * np.array([np.cos(phi), np.sin(phi)])
        legs = zig_legs(d, a, b)
        np.testing.assert_allclose(legs[1], d, atol=1e-12)
        first, second = legs[0], legs[1] - legs[0]
        assert np.isclose(np.arctan2(first[1], first[0]) % (2 * np.pi), a % (2 * np.pi))
        assert np.isclose(np.arctan2(second[1], second[0]) % (2 * np.pi), b % (2 * np.pi))


# ----------------------------------------------------------------------------
# the planner
# ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("start", "goal"), [((105, 75), (130, 110)), ((130, 110), (105, 75)), ((128, 105), (115, 85))]
)
def test_any_angle_plans_are_verified_and_within_the_bound(
    scene: Scene, start: tuple[float, float], goal: tuple[float, float]
) -> None:
    from dexplan.planning import plan_bounded
    from dexplan.planning.measures import path_measures

    maps = compute_maps(scene, grid=101, backend="numpy")
    out = plan_bounded(scene, maps, start_deg=start, goal_deg=goal, objectives=["mu", "margin"])
    for name, p in out.paths.items():
        b = out.bounds[name]
        assert p.method == "any-angle"
        assert p.objective_value <= b.endpoint + 1e-12
        assert p.verified_samples >= 10 * (p.n_waypoints - 1)
        # measured again, independently, the plan's value holds
        m = path_measures(scene, p.theta_deg, sheet=p.sheet)
        assert m.summary[objective(name).summary] == pytest.approx(p.objective_value, rel=1e-9)
        assert np.array_equal(p.theta_deg[0], start) and np.array_equal(p.theta_deg[-1], goal)


def test_any_angle_beats_the_grid_on_the_demo_pair(scene: Scene) -> None:
    maps = compute_maps(scene, grid=201, backend="numpy")
    kw = {"start_deg": (105, 75), "goal_deg": (130, 110), "objective": "mu"}
    grid = plan_path(scene, maps, method="grid", **kw)  # type: ignore[arg-type]
    anyp = plan_path(scene, maps, **kw)  # type: ignore[arg-type]
    assert anyp.objective_value > grid.objective_value + 0.005
    assert grid.method == "grid" and anyp.method == "any-angle"


def test_plan_request_refuses_an_unknown_method() -> None:
    with pytest.raises(ConfigurationError, match="method must be one of any-angle, grid"):
        PlanRequest(start_deg=(1, 2), goal_deg=(3, 4), method="rrt")
    with pytest.raises(ConfigurationError, match="reach must be an integer"):
        PlanRequest(start_deg=(1, 2), goal_deg=(3, 4), reach=41)


# ----------------------------------------------------------------------------
# the command line
# ----------------------------------------------------------------------------

BASE = ["plan", "--start", "105", "75", "--goal", "130", "110", "--grid", "61", "--no-figures"]


def test_cli_method_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*BASE, "--objective", "mu", "--out", str(tmp_path / "a"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["method"] == "any-angle"
    argv = [*BASE, "--objective", "mu", "--connectivity", "16", "--out", str(tmp_path / "b")]
    assert main([*argv, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["method"] == "grid"
    argv = [*BASE, "--method", "any-angle", "--connectivity", "16", "--out", str(tmp_path / "c")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--connectivity 16 applies to --method grid" in err and err.count("\n") == 1
    assert main([*BASE, "--reach", "0", "--out", str(tmp_path / "d")]) == 2
    assert "reach must be an integer in 1..40, got 0" in capsys.readouterr().err
    argv = [*BASE, "--objective", "mu", "--no-zigzag", "--reach", "4", "--out", str(tmp_path / "e")]
    assert main(argv) == 0


@pytest.mark.parametrize("seed", range(4))
def test_no_plan_beats_its_endpoint_bound_on_random_pairs(scene: Scene, seed: int) -> None:
    from dexplan.planning import plan_bounded

    maps = compute_maps(scene, grid=81, backend="numpy")
    rng = np.random.default_rng(seed)
    cells = maps.sheets["+"].region.cells
    grid = maps.grid
    objectives = ["mu", "margin", "force", "torque", "grip"]
    for _ in range(2):
        a, b = rng.choice(cells.shape[0], 2, replace=False)
        start, goal = grid.points_deg(cells[a]), grid.points_deg(cells[b])
        try:
            out = plan_bounded(
                scene, maps, start_deg=start, goal_deg=goal, objectives=objectives, mu=0.2
            )
        except PlanningError:
            continue  # e.g. different components
        for name, p in out.paths.items():
            sign = objective(name).sign
            bound = out.bounds[name].endpoint
            assert sign * p.objective_value <= sign * bound + 1e-9 * max(1.0, abs(bound)), name
