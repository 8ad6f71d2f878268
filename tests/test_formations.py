"""Contact formations, their cells and transitions (dexplan.formations, ``dexplan cells``).

The transitions are checked against an independent flush condition written here: at every
valid transition point both formations' poses agree and the edge's other vertex lies on
the link (world positions from the pose), the point lies on a grid line next to a sign
change of n . (V_b - V_a); and the formation graph is compared with a brute-force one
built from the labels of neighbouring grid cells.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pytest

from dexplan.cli import main
from dexplan.formations import CellAtlas, Formation, Transition, cell_atlas, enumerate_formations
from dexplan.mechanics import object_pose
from dexplan.mechanics.statics import VALID, grasp_labels
from dexplan.model import PALM, Scene, default_scene, load_scene

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.toml"))
SHEET_NAMES = ("+", "-")


@pytest.fixture(scope="module")
def scene() -> Scene:
    return default_scene()


@pytest.fixture(scope="module")
def atlas(scene: Scene) -> CellAtlas:
    return cell_atlas(scene, grid=121)


# ----------------------------------------------------------------------------
# independent geometry


class _Edge(NamedTuple):
    """A link and an edge (a, b) of 0-based vertices, as :func:`_flush` reads them."""

    link: str
    edge: tuple[int, int]


def _world_vertices(scene: Scene, pose: np.ndarray) -> np.ndarray:
    """(m, k, 2) world positions of every vertex for poses (m, 3)."""
    off = scene.object.vertices - scene.object.center_of_mass
    c, s = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
    x = pose[:, 0:1] + c * off[:, 0] - s * off[:, 1]
    y = pose[:, 1:2] + s * off[:, 0] + c * off[:, 1]
    return np.stack([x, y], -1)


def _link_line(scene: Scene, link: str, theta_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Base point and unit direction (m, 2) of ``link`` at joint angles (m, 2), degrees."""
    m = theta_deg.shape[0]
    if link == PALM:
        p, u = np.asarray(scene.palm.start), np.asarray(scene.palm.direction)
        return np.tile(p, (m, 1)), np.tile(u, (m, 1))
    j = [f.name for f in scene.fingers].index(link)
    t = np.radians(theta_deg[:, j])
    return np.tile(np.asarray(scene.fingers[j].joint), (m, 1)), np.stack([np.cos(t), np.sin(t)], -1)


def _cross(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    return np.asarray(u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0])


def _flush(scene: Scene, f: Formation, t: Any, theta_deg: np.ndarray, sheet: str) -> Any:
    """u x (V_b - V_a) of formation ``f`` on ``sheet`` (its sign is that of F up to the
    link's side): zero where the edge (a, b) lies flush on the link; NaN without a pose."""
    pose = object_pose(f.scene_of(scene), np.radians(theta_deg), sheet=sheet)
    v = _world_vertices(scene, pose)
    _, u = _link_line(scene, t.link, theta_deg)
    a, b = t.edge
    return _cross(u, v[:, b] - v[:, a])


def _valid_mask(scene: Scene, f: Formation, t1: np.ndarray, t2: np.ndarray, sheet: str) -> Any:
    th = np.stack(np.meshgrid(np.radians(t1), np.radians(t2), indexing="ij"), -1)
    return grasp_labels(f.scene_of(scene), th, sheet=sheet) == VALID


# ----------------------------------------------------------------------------
# enumeration


@pytest.mark.parametrize(
    "path", [None, *EXAMPLES], ids=lambda p: "default" if p is None else p.stem
)
def test_enumeration_counts_and_order(path: Path | None) -> None:
    scene = default_scene() if path is None else load_scene(path)
    fs = enumerate_formations(scene)
    n = scene.object.n_vertices
    assert len(fs) == n * (n - 1) * (n - 2)
    assert len({f.vertices for f in fs}) == len(fs)
    assert fs[0].vertices == tuple(c.vertex for c in scene.contacts)
    for f in fs:
        assert len(set(f.vertices)) == 3
        assert all(0 <= v < n for v in f.vertices)
        assert f.links == tuple(c.link for c in scene.contacts)
    assert list(fs[1:]) == sorted(fs[1:], key=lambda f: f.vertices)


def test_labels_and_lists(scene: Scene) -> None:
    f = enumerate_formations(scene)[0]
    assert f.label == "1-5-3"
    assert f.to_list() == [[1, "finger1"], [5, "palm"], [3, "finger2"]]
    assert f.scene_of(scene).contacts == scene.contacts


# ----------------------------------------------------------------------------
# transitions against the independent flush condition


def test_transitions_poses_agree_and_vertex_on_link(scene: Scene, atlas: CellAtlas) -> None:
    ell = scene.length_scale
    checked = 0
    for t in atlas.transitions:
        if not t.valid.any():
            continue
        f, g = atlas.formations[t.source], atlas.formations[t.target]
        # the formations differ in contact t.contact only: a there in f, b in g, neighbours
        assert f.vertices[t.contact] == t.edge[0] and g.vertices[t.contact] == t.edge[1]
        assert [v for k, v in enumerate(f.vertices) if k != t.contact] == [
            v for k, v in enumerate(g.vertices) if k != t.contact
        ]
        assert (t.edge[1] - t.edge[0]) % scene.object.n_vertices in (1, scene.object.n_vertices - 1)
        for k in np.flatnonzero(t.valid):
            p = t.points[k : k + 1]
            sf, sg = SHEET_NAMES[t.source_sheet[k]], SHEET_NAMES[t.target_sheet[k]]
            qf = object_pose(f.scene_of(scene), np.radians(p), sheet=sf)
            qg = object_pose(g.scene_of(scene), np.radians(p), sheet=sg)
            assert np.all(np.isfinite(qf)) and np.all(np.isfinite(qg))
            assert np.hypot(*(qf[0, :2] - qg[0, :2])) / ell < 1e-9
            assert abs(np.angle(np.exp(1j * (qf[0, 2] - qg[0, 2])))) < 1e-9
            base, u = _link_line(scene, t.link, p)
            vb = _world_vertices(scene, qf)[0, t.edge[1]]
            va = _world_vertices(scene, qf)[0, t.edge[0]]
            assert abs(_cross(u[0], vb - base[0])) / ell < 1e-9
            assert abs(_cross(u[0], va - base[0])) / ell < 1e-9  # a is the contact of f
            checked += 1
    assert checked > 20


def test_transition_points_on_grid_lines_at_sign_changes(scene: Scene, atlas: CellAtlas) -> None:
    t1, t2 = atlas.theta1_deg, atlas.theta2_deg
    h = 2e-9
    checked = 0
    for t in atlas.transitions:
        f = atlas.formations[t.source]
        for k in range(t.points.shape[0]):
            p = t.points[k]
            on1, on2 = bool(np.any(t1 == p[0])), bool(np.any(t2 == p[1]))
            assert on1 or on2, f"{p} is on no grid line"
            sheet = SHEET_NAMES[t.source_sheet[k]]
            changes = []
            for axis, on in ((1, on1), (0, on2)):  # along the line: the other coordinate moves
                if not on:
                    continue
                e = np.zeros(2)
                e[axis] = h
                fv = _flush(scene, f, t, np.stack([p - e, p + e]), sheet)
                changes.append(bool(fv[0] * fv[1] < 0))
            assert any(changes), f"no sign change within {h} deg of {p} ({t.link} {t.edge})"
            checked += 1
    assert checked > 100


def test_default_scene_transition_153_to_154(scene: Scene, atlas: CellAtlas) -> None:
    i, j = atlas.index_of((0, 4, 2)), atlas.index_of((0, 4, 3))
    assert i == 0
    (t,) = [t for t in atlas.transitions if {t.source, t.target} == {i, j}]
    assert t.link == "finger2"
    assert {t.edge[0] + 1, t.edge[1] + 1} == {3, 4}
    assert t.valid_length_deg > 10.0
    vp = t.valid_points
    assert np.all(np.abs(vp[:, 0] - 134.0) < 2.0)
    assert np.ptp(vp[:, 1]) > 10.0


def test_valid_length_is_polyline_length(atlas: CellAtlas) -> None:
    step = float(np.diff(atlas.theta1_deg).max())
    for t in atlas.transitions:
        assert t.valid_length_deg >= 0.0
        if not t.valid.any():
            assert t.valid_length_deg == 0.0
        seg = np.hypot(*np.diff(t.points, axis=0).T)
        both = t.valid[:-1] & t.valid[1:] & (seg <= 3 * step)
        same_sheet = t.source_sheet[:-1] == t.source_sheet[1:]
        assert t.valid_length_deg == pytest.approx(float(seg[both & same_sheet].sum()))


# ----------------------------------------------------------------------------
# brute-force cell graph


def _brute_force_adjacency(
    scene: Scene, fs: tuple[Formation, ...], grid: int
) -> dict[frozenset[tuple[int, ...]], list[Any]]:
    """Pairs {f, g} (formations differing in one contact by neighbouring vertices) with
    4-neighbouring grid points p valid in f and q valid in g where F of f (edge towards
    g's vertex) or F of g (towards f's) changes sign between p and q (one of them may have
    no pose at the other's point: a fold of its sheets lies close to the flush curve).
    Each with its segments (f, g, tf, tg, p, q, sheet of f, sheet of g), degrees."""
    w = scene.window
    t1, t2 = np.linspace(*w.theta1, grid), np.linspace(*w.theta2, grid)
    th = np.stack(np.meshgrid(t1, t2, indexing="ij"), -1)
    flat = th.reshape(-1, 2)
    valid = {(f.vertices, s): _valid_mask(scene, f, t1, t2, s) for f in fs for s in SHEET_NAMES}
    n = scene.object.n_vertices
    index = {f.vertices: f for f in fs}
    out: dict[frozenset[tuple[int, ...]], list[Any]] = {}
    done = set()
    for f in fs:
        for c, a in enumerate(f.vertices):
            for b in ((a + 1) % n, (a - 1) % n):
                gv = list(f.vertices)
                gv[c] = b
                g = index.get(tuple(gv))
                key = frozenset((f.vertices, tuple(gv)))
                if g is None or key in done:
                    continue
                done.add(key)
                tf = _Edge(f.links[c], (a, b))
                tg = _Edge(f.links[c], (b, a))
                for sf in SHEET_NAMES:
                    vf = valid[(f.vertices, sf)]
                    if not vf.any():
                        continue
                    ff = _flush(scene, f, tf, flat, sf).reshape(grid, grid)
                    for sg in SHEET_NAMES:
                        vg = valid[(g.vertices, sg)]
                        if not vg.any():
                            continue
                        fg = _flush(scene, g, tg, flat, sg).reshape(grid, grid)
                        for di, dj in ((1, 0), (0, 1)):
                            m1, m2 = grid - di, grid - dj
                            x0, x1 = (
                                (slice(0, m1), slice(0, m2)),
                                (slice(di, grid), slice(dj, grid)),
                            )
                            with np.errstate(invalid="ignore"):
                                flush = (ff[x0] * ff[x1] < 0) | (fg[x0] * fg[x1] < 0)
                            for fwd in (True, False):  # f at the first end, or at the second
                                ef, eg = (x0, x1) if fwd else (x1, x0)
                                for ii, jj in zip(
                                    *np.nonzero(vf[ef] & vg[eg] & flush), strict=True
                                ):
                                    pf = th[ef][ii, jj]
                                    pg = th[eg][ii, jj]
                                    seg = (f, g, tf, tg, pf, pg, sf, sg)
                                    if _crossing(scene, seg) is not None:
                                        out.setdefault(key, []).append(seg)
    return out


def _crossing(scene: Scene, seg: Any, samples: int = 400) -> Any:
    """The samples along the grid segment p -> q and the index k where the flush function
    changes sign between samples k and k + 1, with both formations' poses (each on its
    sheet) agreeing there (the object rolls from one formation into the other, not into
    the other's second pose); None if there is no such crossing."""
    f, g, tf, tg, p, q, sf, sg = seg
    pts = p + np.linspace(0.0, 1.0, samples)[:, None] * (q - p)
    ff, fg = _flush(scene, f, tf, pts, sf), _flush(scene, g, tg, pts, sg)
    with np.errstate(invalid="ignore"):
        ch = np.flatnonzero((ff[:-1] * ff[1:] < 0) | (fg[:-1] * fg[1:] < 0))
    th = np.radians(pts)
    qf = object_pose(f.scene_of(scene), th, sheet=sf)
    qg = object_pose(g.scene_of(scene), th, sheet=sg)
    for k in ch:
        ks = [k, k + 1]
        d_xy = np.hypot(*(qf[ks, :2] - qg[ks, :2]).T) / scene.length_scale
        d_phi = np.abs(np.angle(np.exp(1j * (qf[ks, 2] - qg[ks, 2]))))
        if np.nanmin(np.maximum(d_xy, d_phi)) < 0.05:
            return pts, int(k)
    return None


def _clear_segment(scene: Scene, seg: Any) -> bool:
    """Along the grid segment from p (valid in f) to q (valid in g): is f valid all the way
    to the flush crossing and g all the way from it?"""
    f, g, _, _, _, _, sf, sg = seg
    pts, k = _crossing(scene, seg)
    th = np.radians(pts)
    ok_f = grasp_labels(f.scene_of(scene), th[: k + 1], sheet=sf) == VALID
    ok_g = grasp_labels(g.scene_of(scene), th[k + 1 :], sheet=sg) == VALID
    return bool(ok_f.all() and ok_g.all())


def test_brute_force_cell_graph(scene: Scene) -> None:
    grid = 31
    a = cell_atlas(scene, grid=grid)
    # the atlas's cells are the labels, point by point
    for f, r in zip(a.formations, a.regions, strict=True):
        for s in SHEET_NAMES:
            np.testing.assert_array_equal(
                r.valid[s], _valid_mask(scene, f, a.theta1_deg, a.theta2_deg, s)
            )
    brute = _brute_force_adjacency(scene, a.formations, grid)
    assert brute, "the default scene has transitions"

    def key(t: Transition) -> frozenset[tuple[int, ...]]:
        return frozenset((a.formations[t.source].vertices, a.formations[t.target].vertices))

    listed = {key(t): t for t in a.transitions if t.valid.any()}
    located = {key(t) for t in a.transitions}
    # every brute-force neighbour pair is near a located flush curve
    assert set(brute) <= located
    # A brute-force pair is two cells a grid step apart; the atlas judges validity 1e-6 deg
    # from the flush curve. They may disagree only where a region ends between a cell and
    # the curve (another inequality crosses the segment: brute-force only), or where the
    # valid part of the curve has no valid cell of both formations on the two sides of any
    # grid segment (a region thinner than a grid step there: atlas only).
    for k in set(brute) - set(listed):
        assert not any(_clear_segment(scene, seg) for seg in brute[k]), k
    t1, t2 = a.theta1_deg, a.theta2_deg
    for k in set(listed) - set(brute):
        t = listed[k]
        f, g = a.formations[t.source], a.formations[t.target]
        for n in np.flatnonzero(t.valid):
            p = t.points[n]
            if np.any(t1 == p[0]):  # on a line theta1 = const: the segment moves theta2
                j = int(np.searchsorted(t2, p[1])) - 1
                ends = np.array([[p[0], t2[j]], [p[0], t2[j + 1]]])
            else:
                i = int(np.searchsorted(t1, p[0])) - 1
                ends = np.array([[t1[i], p[1]], [t1[i + 1], p[1]]])
            sf, sg = SHEET_NAMES[t.source_sheet[n]], SHEET_NAMES[t.target_sheet[n]]
            vf = grasp_labels(f.scene_of(scene), np.radians(ends), sheet=sf) == VALID
            vg = grasp_labels(g.scene_of(scene), np.radians(ends), sheet=sg) == VALID
            assert not ((vf[0] and vg[1]) or (vf[1] and vg[0])), (k, p)
    # the long transitions are in both
    assert {k for k, t in listed.items() if t.valid_length_deg > 5.0} <= set(brute)


def test_rigid_motion_invariance(scene: Scene) -> None:
    moved = scene.transformed(0.7, (0.3, -0.2))
    a1, a2 = cell_atlas(scene, grid=61), cell_atlas(moved, grid=61)
    assert [f.vertices for f in a1.formations] == [f.vertices for f in a2.formations]
    for r1, r2 in zip(a1.regions, a2.regions, strict=True):
        for s in SHEET_NAMES:
            assert r1.valid_cells(s) == r2.valid_cells(s), (r1.formation.label, s)
            assert r1.components[s] == r2.components[s]
    v1 = {(t.source, t.target): t.valid_length_deg for t in a1.transitions if t.valid.any()}
    v2 = {(t.source, t.target): t.valid_length_deg for t in a2.transitions if t.valid.any()}
    assert v1.keys() == v2.keys()
    for k in v1:
        assert v1[k] == pytest.approx(v2[k], abs=1e-6)


def test_progress_and_workers(scene: Scene) -> None:
    calls: list[tuple[int, int]] = []
    a = cell_atlas(scene, grid=21, workers=1, progress=lambda d, n: calls.append((d, n)))
    b = cell_atlas(scene, grid=21, workers=2)
    assert calls and calls[-1][0] == calls[-1][1]
    assert [d for d, _ in calls] == list(range(1, len(calls) + 1))
    for r1, r2 in zip(a.regions, b.regions, strict=True):
        for s in SHEET_NAMES:
            np.testing.assert_array_equal(r1.valid[s], r2.valid[s])
    assert len(a.transitions) == len(b.transitions)


# ----------------------------------------------------------------------------
# the command line


def test_cli_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["cells", "--grid", "41", "--json", "-q"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"scene", "grid", "formations", "transitions", "counts"} <= doc.keys()
    assert doc["grid"] == [41, 41]
    assert len(doc["formations"]) == 60 == doc["counts"]["formations"]
    f0 = doc["formations"][0]
    assert f0["contacts"] == [[1, "finger1"], [5, "palm"], [3, "finger2"]]
    assert f0["label"] == "1-5-3" and f0["own"]
    for f in doc["formations"]:
        assert set(f["sheets"]) == {"+", "-"}
        for d in f["sheets"].values():
            assert {"valid_cells", "area_fraction", "components"} <= d.keys()
            assert d["area_fraction"] == pytest.approx(d["valid_cells"] / 41**2)
    assert doc["transitions"]
    for t in doc["transitions"]:
        assert {"from", "to", "link", "edge", "valid_length_deg", "points", "sheets"} <= t.keys()
        fa, fb = doc["formations"][t["from"]], doc["formations"][t["to"]]
        k = [c[1] for c in fa["contacts"]].index(t["link"])
        assert fa["contacts"][k][0] == t["edge"][0] and fb["contacts"][k][0] == t["edge"][1]
        assert len(t["points"]) == len(t["sheets"]) == t["valid_points"] > 0
        assert all(len(p) == 2 for p in t["points"])
        assert all(s in (["+", "+"], ["+", "-"], ["-", "+"], ["-", "-"]) for s in t["sheets"])
    labels = {(t["from_label"], t["to_label"], t["link"]) for t in doc["transitions"]}
    assert ("1-5-3", "1-5-4", "finger2") in labels


def test_cli_text(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["cells", "--grid", "31", "-q"]) == 0
    out = capsys.readouterr().out
    assert "1-5-3 *" in out and "finger2" in out and "formations" in out


def test_cli_out(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cells"
    assert main(["cells", "--grid", "41", "--out", str(out), "-q"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"cells.json", "atlas.png", "formation_graph.png"} <= names
    doc = json.loads((out / "cells.json").read_text())
    assert doc["grid"] == [41, 41]
    for name in ("atlas.png", "formation_graph.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()


@pytest.mark.parametrize(
    "argv",
    [
        ["cells", "--grid", "1"],
        ["cells", "--grid", "x"],
        ["cells", "no-such-scene.toml"],
    ],
)
def test_cli_bad_input(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse usage errors
        rc = int(exc.code or 0)
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_examples_run(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["cells", str(path), "--grid", "61", "--json", "-q"]) == 0
    doc = json.loads(capsys.readouterr().out)
    scene = load_scene(path)
    n = scene.object.n_vertices
    assert len(doc["formations"]) == n * (n - 1) * (n - 2)
