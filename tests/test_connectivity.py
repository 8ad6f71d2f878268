"""The grid graph's larger move sets (connectivity 32, 48, 80): the supercover rule of
which cells a move passes through, exactness against brute force on small random grids,
the superset property against 16 directions, and the CLI."""

from __future__ import annotations

import functools
import itertools
import json
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from dexplan.cli import main
from dexplan.maps import MapSet, ValidRegion, compute_maps
from dexplan.mechanics import VALID
from dexplan.model import Scene
from dexplan.planning import MOVES, best_route, route_graph
from dexplan.planning.grid_graph import PASSED_CELLS, GridGraph, passed_cells
from dexplan.planning.planner import Planner, PlanRequest

BIG = (32, 48, 80)

# ----------------------------------------------------------------------------
# independent references
# ----------------------------------------------------------------------------


@functools.cache
def entered_cells(di: int, dj: int) -> frozenset[tuple[int, int]]:
    """The cells (unit squares around integer points) whose open interior the open
    segment (0, 0) -> (di, dj) meets, ends excluded: for each candidate cell, the
    parameter intervals of the two coordinates' open slabs must overlap in (0, 1)."""
    out = set()
    for a in range(min(0, di) - 1, max(0, di) + 2):
        for b in range(min(0, dj) - 1, max(0, dj) + 2):
            lo, hi = Fraction(0), Fraction(1)
            for c, d in ((a, di), (b, dj)):
                if d == 0:
                    if abs(c) >= Fraction(1, 2):
                        lo, hi = Fraction(1), Fraction(0)
                    continue
                t1, t2 = Fraction(2 * c - 1, 2 * d), Fraction(2 * c + 1, 2 * d)
                lo, hi = max(lo, min(t1, t2)), min(hi, max(t1, t2))
            if lo < hi and (a, b) not in ((0, 0), (di, dj)):
                out.add((a, b))
    return frozenset(out)


def brute_edges(
    valid: NDArray[np.bool_], connectivity: int
) -> list[tuple[tuple[int, int], tuple[int, int], tuple[int, int]]]:
    """Every (cell, target, move) of the move set between valid cells whose segment
    enters only valid cells, by a loop (no component filter: the caller keeps one)."""
    n1, n2 = valid.shape

    def ok(c: tuple[int, int]) -> bool:
        return 0 <= c[0] < n1 and 0 <= c[1] < n2 and bool(valid[c])

    out = []
    for i, j in itertools.product(range(n1), range(n2)):
        if not valid[i, j]:
            continue
        for di, dj in MOVES[connectivity]:
            t = (i + di, j + dj)
            if ok(t) and all(ok((i + a, j + b)) for a, b in entered_cells(di, dj)):
                out.append(((i, j), t, (di, dj)))
    return out


def random_region(rng: np.random.Generator, n: int, p: float) -> ValidRegion:
    """A random label map (valid with probability p)."""
    label = np.where(rng.random((n, n)) < p, VALID, 1).astype(np.int8)
    label.setflags(write=False)
    return ValidRegion(label)


def library_edges(
    region: ValidRegion, cell: int, connectivity: int
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """The grid graph's edges of the component of ``region.cells[cell]``: (kept cells,
    src, dst, move index)."""
    comp = region.component_of_cell
    keep = comp == comp[cell]
    new_id = np.cumsum(keep) - 1
    src, dst, dirs = GridGraph._edges(region, keep, new_id, connectivity)
    return region.cells[keep], src, dst, dirs


def floyd_warshall(
    n: int, edges: dict[tuple[int, int], float], widest: bool
) -> NDArray[np.float64]:
    """All-pairs widest (largest bottleneck) or shortest path values."""
    if widest:
        d = np.full((n, n), -np.inf)
        np.fill_diagonal(d, np.inf)
    else:
        d = np.full((n, n), np.inf)
        np.fill_diagonal(d, 0.0)
    for (a, b), v in edges.items():
        d[a, b] = max(d[a, b], v) if widest else min(d[a, b], v)
    for k in range(n):
        via = np.minimum(d[:, k : k + 1], d[k : k + 1, :]) if widest else d[:, k : k + 1] + d[k]
        d = np.maximum(d, via) if widest else np.minimum(d, via)
    return d


# ----------------------------------------------------------------------------
# the move sets and the supercover rule
# ----------------------------------------------------------------------------


def test_move_sets_are_the_primitive_moves_up_to_their_reach() -> None:
    for conn, reach in ((8, 1), (16, 2), (32, 3), (48, 4), (80, 5)):
        want = {
            (a, b)
            for a in range(-reach, reach + 1)
            for b in range(-reach, reach + 1)
            if (a, b) != (0, 0) and math.gcd(a, b) == 1
        }
        assert len(MOVES[conn]) == conn == len(want)
        assert set(MOVES[conn]) == want
    assert MOVES[32][:16] == MOVES[16]  # the old moves keep their order (column numbers)
    for a, b in MOVES[80]:  # the moves come in symmetric images
        assert {(-a, b), (a, -b), (b, a)} <= set(MOVES[80])


@pytest.mark.parametrize("move", MOVES[80])
def test_passed_cells_are_the_cells_the_segment_enters(move: tuple[int, int]) -> None:
    assert set(passed_cells(*move)) == entered_cells(*move)
    assert PASSED_CELLS[move] == passed_cells(*move)
    # a line of cells: consecutive cells (and the ends) share a side or a corner
    chain = [(0, 0), *passed_cells(*move), move]
    assert all(max(abs(p[0] - q[0]), abs(p[1] - q[1])) == 1 for p, q in itertools.pairwise(chain))


def test_the_knight_rule_and_the_diagonals_are_kept() -> None:
    assert passed_cells(2, 1) == ((1, 0), (1, 1))
    assert passed_cells(-1, 2) == ((0, 1), (-1, 1))
    assert passed_cells(1, 1) == () and passed_cells(1, 0) == ()
    # (3, 1) crosses the corner of (1, 1) and (2, 0): touched, not entered
    assert set(passed_cells(3, 1)) == {(1, 0), (2, 1)}


def test_a_move_through_an_invalid_cell_is_refused() -> None:
    label = np.full((7, 7), VALID, dtype=np.int8)
    label.setflags(write=False)

    def has_move(lab: NDArray[np.int8], a: tuple[int, int], move: tuple[int, int]) -> bool:
        lab = lab.copy()
        lab.setflags(write=False)
        region = ValidRegion(lab)
        cell = int(np.flatnonzero((region.cells == a).all(axis=1))[0])
        cells, src, _, dirs = library_edges(region, cell, 32)
        mine = src == int(np.flatnonzero((cells == a).all(axis=1))[0])
        return bool(np.isin(MOVES[32].index(move), dirs[mine]))

    a = (1, 1)
    assert has_move(label, a, (3, 1))
    for c in [(2, 1), (3, 2)]:  # the cells (1, 1) + (1, 0), (1, 1) + (2, 1) it enters
        lab = label.copy()
        lab[c] = 1
        assert not has_move(lab, a, (3, 1)), c
        assert has_move(lab, a, (1, 3))  # another move is unaffected
    for c in [(2, 2), (3, 1)]:  # corners it only touches do not matter (as for diagonals)
        lab = label.copy()
        lab[c] = 1
        assert has_move(lab, a, (3, 1)), c


@pytest.mark.parametrize("connectivity", BIG)
@pytest.mark.parametrize("seed", range(4))
def test_edges_equal_the_brute_force_edges(connectivity: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    region = random_region(rng, 15, 0.75)
    cell = int(rng.integers(region.cells.shape[0]))
    cells, src, dst, dirs = library_edges(region, cell, connectivity)
    kept = {tuple(c) for c in cells.tolist()}
    got = {
        (tuple(cells[s]), tuple(cells[d]), MOVES[connectivity][k])
        for s, d, k in zip(src.tolist(), dst.tolist(), dirs.tolist(), strict=True)
    }
    want = {e for e in brute_edges(region.valid, connectivity) if e[0] in kept}
    assert len(got) == src.size  # no parallel edges
    assert got == want
    assert all(e[1] in kept for e in want)  # a move never leaves its component
    assert np.all(np.diff(src) >= 0)  # sorted by (src, dst)
    assert np.all((np.diff(src) > 0) | (np.diff(dst) > 0))


@pytest.mark.parametrize("connectivity", BIG)
@pytest.mark.parametrize("seed", range(5))
def test_widest_and_shortest_paths_equal_floyd_warshall(connectivity: int, seed: int) -> None:
    """Random valid masks and random edge values (a value per ordered pair of cells):
    the library's exact optimum over the new move set against all-pairs brute force."""
    rng = np.random.default_rng(100 + seed)
    region = random_region(rng, 15, 0.7)
    sizes = np.bincount(region.component_of_cell)
    cell = int(np.flatnonzero(region.component_of_cell == np.argmax(sizes))[0])
    cells, src, dst, _ = library_edges(region, cell, connectivity)
    n = cells.shape[0]
    assert n > 50
    index = {tuple(c): k for k, c in enumerate(cells.tolist())}
    value: dict[tuple[tuple[int, int], tuple[int, int]], float] = {}

    def v(a: tuple[int, int], b: tuple[int, int]) -> float:
        if (a, b) not in value:
            value[(a, b)] = float(np.round(rng.random(), 2))  # ties on purpose
        return value[(a, b)]

    ref_edges = {
        (index[a], index[b]): v(a, b)
        for a, b, _ in brute_edges(region.valid, connectivity)
        if a in index
    }
    mu = np.array([ref_edges[(s, d)] for s, d in zip(src.tolist(), dst.tolist(), strict=True)])
    ends = cells[dst] - cells[src]
    length = np.hypot(ends[:, 0], ends[:, 1])
    lens = {k: float(np.hypot(*(cells[k[1]] - cells[k[0]]))) for k in ref_edges}
    g = route_graph(n, src, dst, length=length, mu_max=mu)
    widest = floyd_warshall(n, ref_edges, widest=True)
    shortest = floyd_warshall(n, lens, widest=False)
    for s, t in rng.integers(n, size=(12, 2)).tolist():
        if s == t:
            continue
        r = best_route(g, "mu", s, t)
        assert r.value == widest[s, t]
        assert float(length[r.edges].sum()) == pytest.approx(
            min_length_at_level(n, ref_edges, lens, widest[s, t], s, t)
        )
        r = best_route(g, "length", s, t)
        assert r.value == pytest.approx(shortest[s, t])


def min_length_at_level(
    n: int,
    values: dict[tuple[int, int], float],
    lens: dict[tuple[int, int], float],
    level: float,
    s: int,
    t: int,
) -> float:
    """The shortest path from s to t over the edges of value >= level (the tie-break of a
    bottleneck optimum)."""
    d = floyd_warshall(n, {k: lens[k] for k, v in values.items() if v >= level}, widest=False)
    return float(d[s, t])


# ----------------------------------------------------------------------------
# on the default scene: a superset of edges, never worse
# ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def maps81(scene: Scene) -> MapSet:
    return compute_maps(scene, grid=81, workers=1)


PAIRS = [((105.0, 75.0), (130.0, 110.0)), ((130.0, 110.0), (105.0, 75.0))]


@pytest.mark.parametrize(("start", "goal"), PAIRS)
def test_more_directions_are_never_worse_on_the_grid_graph(
    scene: Scene, maps81: MapSet, start: tuple[float, float], goal: tuple[float, float]
) -> None:
    graphs = {}
    for c in (16, 32, 48):
        req = PlanRequest(start_deg=start, goal_deg=goal, connectivity=c, method="grid")
        pl = Planner(scene, maps81, req)
        graphs[c] = pl.graph
    g16 = graphs[16]
    for c in (32, 48):
        gc = graphs[c]
        assert np.array_equal(gc.cells, g16.cells)
        pairs_c = set(zip(gc.graph.src.tolist(), gc.graph.dst.tolist(), strict=True))
        pairs_16 = list(zip(g16.graph.src.tolist(), g16.graph.dst.tolist(), strict=True))
        assert pairs_c.issuperset(pairs_16) and len(pairs_c) > len(pairs_16)
        # the old edges keep their values (same move, same ends)
        pos = {e: k for k, e in enumerate(sorted(pairs_c))}  # edges sorted by (src, dst)
        old = np.array([pos[e] for e in pairs_16])
        for name in ("mu_max", "velocity_margin_deg", "max_normal_force"):
            np.testing.assert_array_equal(gc.graph.value(name)[old], g16.graph.value(name))
    for obj, sign in (("mu", 1), ("margin", 1), ("force", -1), ("torque", -1), ("length", -1)):
        values = {
            c: best_route(graphs[c].graph, obj, graphs[c].s_node, graphs[c].g_node).value
            for c in graphs
        }
        assert sign * values[32] >= sign * values[16] - 1e-12, (obj, values)
        assert sign * values[48] >= sign * values[32] - 1e-12, (obj, values)


def test_the_exact_grid_plan_with_32_directions(scene: Scene, maps81: MapSet) -> None:
    from dexplan.planning import plan_path

    start, goal = PAIRS[1]
    p16, p32 = (
        plan_path(
            scene,
            maps81,
            start_deg=start,
            goal_deg=goal,
            objective="mu",
            smooth=False,
            connectivity=c,
            method="grid",
        )
        for c in (16, 32)
    )
    assert p32.verified_samples >= 10 * (p32.n_waypoints - 1)
    # the moves of the grid path are moves of the set
    steps = np.diff(p32.cells, axis=0)
    assert {tuple(s) for s in steps.tolist()} <= set(MOVES[32])
    assert any(max(abs(a), abs(b)) == 3 for a, b in steps.tolist())
    assert p32.objective_value >= p16.objective_value


# ----------------------------------------------------------------------------
# the command line
# ----------------------------------------------------------------------------


def test_cli_plan_with_connectivity_32(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "p"
    argv = ["plan", "--start", "130", "110", "--goal", "105", "75", "--objective", "mu"]
    argv += ["--grid", "81", "--connectivity", "32", "--no-smooth", "--out", str(out)]
    assert main([*argv, "--json", "--no-figures", "--quiet"]) == 0
    stdout, err = capsys.readouterr()
    assert err == ""
    doc = json.loads(stdout)
    assert doc["objective"] == "mu" and doc["min_mu_max"] > 0
    assert json.loads((out / "plan.json").read_text()) == doc
    # an unknown connectivity is refused by the parser
    with pytest.raises(SystemExit):
        main(["plan", "--start", "130", "110", "--goal", "105", "75", "--connectivity", "24"])
    capsys.readouterr()


def test_cli_connectivity_choices_and_default_are_the_librarys() -> None:
    from dexplan.cli import build_parser
    from dexplan.planning import DEFAULT_CONNECTIVITY

    parser = build_parser("plan")
    args = parser.parse_args(["plan", "--start", "1", "2", "--goal", "3", "4"])
    assert args.connectivity == DEFAULT_CONNECTIVITY
    for c in MOVES:
        argv = ["plan", "--start", "1", "2", "--goal", "3", "4", "--connectivity", str(c)]
        assert parser.parse_args(argv).connectivity == c
