"""Contact formations and inter-cell plans in the explorer page and the animation (issue 13).

The page's formations layer decodes to the atlas' valid masks, its transitions to the
atlas' valid flush points, and an inter-cell plan to its segments, transitions and
per-waypoint formations; the page's script (run under node with stand-ins for the DOM and
plotly.js, when node is installed) colours the layer and moves the contacts onto the next
vertex at a transition; ``dexplan explore --formations / --goal-contacts`` writes such a
page and ``dexplan animate --goal-contacts`` a GIF of the object rolling over.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

import dexplan.cli as cli
from dexplan.errors import ConfigurationError
from dexplan.formations import CellAtlas, cell_atlas, enumerate_formations
from dexplan.maps import MapSet, compute_maps
from dexplan.mechanics import SHEETS
from dexplan.model import Scene
from dexplan.planning import InterCellPlan, plan_intercell
from dexplan.plotting import animate, explorer
from dexplan.plotting.cells import formation_colours

GRID = 81
START, GOAL = (105.0, 75.0), (136.0, 123.0)
GOAL_CONTACTS = (1, 5, 4)


@pytest.fixture(scope="module")
def atlas(scene: Scene) -> CellAtlas:
    return cell_atlas(scene, grid=GRID)


@pytest.fixture(scope="module")
def maps81(scene: Scene) -> MapSet:
    return compute_maps(scene, grid=GRID, workers=1)


@pytest.fixture(scope="module")
def plan(scene: Scene, atlas: CellAtlas) -> InterCellPlan:
    return plan_intercell(
        scene, start_deg=START, goal_deg=GOAL, goal_contacts=GOAL_CONTACTS, atlas=atlas
    )


@pytest.fixture(scope="module")
def doc(scene: Scene, maps81: MapSet, atlas: CellAtlas, plan: InterCellPlan) -> dict[str, Any]:
    return explorer.explorer_data(scene, maps81, atlas=atlas, intercell=[plan])


def _bits(s: str | None, n: int) -> np.ndarray:
    if s is None:
        return np.zeros(n, dtype=bool)
    raw = explorer.unpack(s, "u1")
    return np.unpackbits(raw, bitorder="little")[:n].astype(bool)


def _u1(s: str) -> np.ndarray:
    return explorer.unpack(s, "u1")


def _page_data(text: str) -> dict[str, Any]:
    m = re.search(r'<script type="application/json" id="dexplan-data">(.*?)</script>', text, re.S)
    assert m is not None, "no embedded data"
    return json.loads(m.group(1))


# ----------------------------------------------------------------------------
# the formations layer
# ----------------------------------------------------------------------------


def test_formations_layer_holds_the_atlas_valid_masks(
    doc: dict[str, Any], atlas: CellAtlas
) -> None:
    fd = doc["formations"]
    assert doc["version"] == explorer.DATA_VERSION == 4
    spec = next(m for m in doc["maps"] if m["key"] == explorer.FORMATIONS_KEY)
    assert spec["categorical"] is True
    live = [k for k, r in enumerate(atlas.regions) if r.any_valid]
    assert [f["index"] for f in fd["formations"]] == live
    assert fd["n_formations"] == len(atlas.formations) == 60
    assert fd["grid"] == {"map": [GRID, GRID], "same_as_maps": True}
    own = fd["formations"][0]
    assert own["own"] and own["label"] == "1-5-3" == fd["own"]
    assert not any(f["own"] for f in fd["formations"][1:])
    n = GRID * GRID
    for sh in map(str, SHEETS):
        top = _u1(fd["sheets"][sh]["top"])
        first = np.full(n, explorer.NO_FORMATION)
        for pos, k in enumerate(live):
            mask = np.asarray(atlas.regions[k].valid[sh]).reshape(-1)
            got = _bits(fd["sheets"][sh]["valid"][pos], n)
            assert np.array_equal(got, mask), (atlas.formations[k].label, sh)
            assert (fd["sheets"][sh]["valid"][pos] is None) == (not mask.any())
            entry = fd["formations"][pos]
            assert entry["counts"][sh] == int(mask.sum()) == atlas.regions[k].valid_cells(sh)
            assert entry["atlas_counts"][sh] == atlas.regions[k].valid_cells(sh)
            assert entry["label"] == atlas.formations[k].label
            assert entry["vertices"] == list(atlas.formations[k].vertices)
            first[(first == explorer.NO_FORMATION) & mask] = pos
        # each cell coloured by the first valid formation, the scene's own first
        assert np.array_equal(top, first)
        shown = [f["shown"][sh] for f in fd["formations"]]
        assert sum(shown) == fd["sheets"][sh]["n_any"] == int((top != explorer.NO_FORMATION).sum())
        assert [int((top == p).sum()) for p in range(len(live))] == shown


def test_formations_colours_are_those_of_the_atlas_figure(
    doc: dict[str, Any], atlas: CellAtlas
) -> None:
    colours = formation_colours(atlas)
    assert {f["index"]: f["colour"] for f in doc["formations"]["formations"]} == colours
    # the plan's segments take their formation's colour
    by_label = {f["label"]: f["colour"] for f in doc["formations"]["formations"]}
    for seg in doc["paths"][0]["segments"]:
        assert seg["colour"] == by_label[seg["formation"]]


def test_formations_layer_on_a_coarser_page_takes_the_nearest_atlas_points(
    scene: Scene, maps81: MapSet, atlas: CellAtlas
) -> None:
    d = explorer.explorer_data(scene, maps81, atlas=atlas, page_grid=21)
    ii = explorer.page_indices(GRID, 21)
    fd = d["formations"]
    live = [f["index"] for f in fd["formations"]]
    for sh in map(str, SHEETS):
        for pos, k in enumerate(live):
            want = np.asarray(atlas.regions[k].valid[sh])[np.ix_(ii, ii)].reshape(-1)
            assert np.array_equal(_bits(fd["sheets"][sh]["valid"][pos], ii.size**2), want)
            assert fd["formations"][pos]["counts"][sh] == int(want.sum())
    # maps on another grid than the atlas: each page cell takes the nearest atlas point
    maps41 = compute_maps(scene, grid=41, workers=1)
    d = explorer.explorer_data(scene, maps41, atlas=atlas)
    assert d["formations"]["grid"] == {"map": [GRID, GRID], "same_as_maps": False}
    sel = np.ix_(np.arange(0, GRID, 2), np.arange(0, GRID, 2))  # 41 points: every second
    own = np.asarray(atlas.regions[0].valid["+"])[sel].reshape(-1)
    assert np.array_equal(_bits(d["formations"]["sheets"]["+"]["valid"][0], 41 * 41), own)


def test_transitions_are_the_atlas_valid_flush_points(
    doc: dict[str, Any], atlas: CellAtlas
) -> None:
    fd = doc["formations"]
    valid = [t for t in atlas.transitions if t.valid.any()]
    assert len(fd["transitions"]) == len(valid) > 0
    for entry, t in zip(fd["transitions"], valid, strict=True):
        assert (entry["source"], entry["target"]) == (t.source, t.target)
        assert entry["link"] == t.link and entry["edge"] == list(t.edge)
        assert entry["n_valid"] == int(t.valid.sum())
        drawn = {
            tuple(np.round(q, 9))
            for sh in map(str, SHEETS)
            for piece in entry["pieces"][sh]
            for q in piece
        }
        assert drawn == {tuple(np.round(q, 9)) for q in t.valid_points}
        for sh in SHEETS:  # drawn on the sheets of the formations that meet there
            o = sh.ordinal
            on = t.valid & ((t.source_sheet == o) | (t.target_sheet == o))
            assert sum(len(p) for p in entry["pieces"][str(sh)]) == int(on.sum())
    roll = [e for e in fd["transitions"] if (e["from"], e["to"]) == ("1-5-3", "1-5-4")]
    assert len(roll) == 1 and roll[0]["link"] == "finger2" and roll[0]["edge"] == [2, 3]
    assert roll[0]["pieces"]["+"]


def test_atlas_of_another_scene_is_refused(scene: Scene, maps81: MapSet) -> None:
    other = enumerate_formations(scene)[5].scene_of(scene)
    small = cell_atlas(other, grid=21)
    with pytest.raises(ConfigurationError, match="cell atlas of scene"):
        explorer.explorer_data(scene, maps81, atlas=small)


def test_page_without_formations_is_unchanged_but_for_the_version(
    scene: Scene, maps81: MapSet
) -> None:
    d = explorer.explorer_data(scene, maps81)
    assert d["formations"] is None
    assert explorer.FORMATIONS_KEY not in [m["key"] for m in d["maps"]]
    with pytest.raises(ConfigurationError, match="map must be one of"):
        explorer.explorer_data(scene, maps81, map_key="formations")


# ----------------------------------------------------------------------------
# inter-cell plans on the page
# ----------------------------------------------------------------------------


def test_intercell_plan_is_a_path_with_segments_and_transitions(
    doc: dict[str, Any], plan: InterCellPlan
) -> None:
    (p,) = doc["paths"]
    path = plan.path
    assert p["kind"] == "intercell" and p["n_waypoints"] == path.n_waypoints
    np.testing.assert_allclose(p["theta_deg"], path.theta_deg)
    np.testing.assert_allclose(p["pose"], path.pose)
    assert p["formation_labels"] == list(plan.formation_labels)
    assert p["segment"] == plan.segment_index.tolist()
    assert len(p["formation_labels"]) == path.n_waypoints
    assert [s["formation"] for s in p["segments"]] == ["1-5-3", "1-5-4"]
    assert [s["vertices"] for s in p["segments"]] == [[0, 4, 2], [0, 4, 3]]
    assert p["segments"][0]["start"] == 0 and p["segments"][-1]["end"] == path.n_waypoints - 1
    (t,) = p["transitions"]
    k = t["waypoint"]
    assert k == p["segments"][0]["end"] == p["segments"][1]["start"]
    assert p["formation_labels"][k] == "1-5-3|1-5-4"
    assert p["formation_labels"][k - 1] == "1-5-3" and p["formation_labels"][k + 1] == "1-5-4"
    assert p["segment"][k] == 1 and p["segment"][k - 1] == 0
    np.testing.assert_array_equal(p["theta_deg"][k], plan.transitions[0].theta_deg)
    assert t["contact"] == 2 and t["edge"] == [2, 3] and t["link"] == "finger2"
    assert t["text"] == "rolling onto vertex 4 on finger2"
    assert doc["initial"] == {"path": 0, "waypoint": 0} and doc["initial_sheet"] == "+"


def test_intercell_plan_without_an_atlas(scene: Scene, maps81: MapSet, plan: InterCellPlan) -> None:
    d = explorer.explorer_data(scene, maps81, intercell=[plan])
    assert d["formations"] is None
    colours = [s["colour"] for s in d["paths"][0]["segments"]]
    assert len(set(colours)) == 2


def test_html_with_formations_and_an_intercell_plan(
    scene: Scene, maps81: MapSet, atlas: CellAtlas, plan: InterCellPlan, tmp_path: Path
) -> None:
    out = explorer.write_explorer(
        tmp_path / "page.html", scene, maps81, atlas=atlas, intercell=[plan], map_key="formations"
    )
    text = out.read_text(encoding="utf-8")
    d = _page_data(text)
    assert d["initial_map"] == "formations" and d["paths"][0]["kind"] == "intercell"
    live = sum(r.any_valid for r in atlas.regions)
    assert f"{live} of 60 contact formations" in text
    assert "1 planned path" in text


# ----------------------------------------------------------------------------
# the page's script, under node
# ----------------------------------------------------------------------------

_HARNESS = r"""
"use strict";
const fs = require("fs"), vm = require("vm");
const data = fs.readFileSync(process.argv[2], "utf8");
const app = fs.readFileSync(process.argv[3], "utf8");
const script = JSON.parse(fs.readFileSync(process.argv[4], "utf8"));
function el(id) {
  const e = { id: id, dataset: {}, hidden: true, value: "", textContent: "", listeners: {},
    children: [], appendChild(c) { this.children.push(c); },
    addEventListener(ev, f) { this.listeners[ev] = f; }, setAttribute() {},
    on(ev, f) { this.listeners[ev] = f; } };
  let html = "";
  Object.defineProperty(e, "innerHTML", { get() { return html; }, set(v) {
    html = v;
    const n = (v.match(/<td>/g) || []).length;
    if (n) e.children = Array.from({ length: n }, function () { return el("td"); });
  } });
  return e;
}
const els = {};
function get(id) { return els[id] || (els[id] = el(id)); }
const Plotly = {
  react(div, traces, layout) { div._traces = traces; div._layout = layout; },
  relayout(div, upd) { Object.assign(div._layout, upd); },
};
const document = {
  getElementById(id) { return id === "dexplan-data" ? { textContent: data } : get(id); },
  querySelector(sel) { return get(sel); }, querySelectorAll() { return []; },
  createElement(tag) { return el(tag); }, body: { dataset: {} },
};
const ctx = { document: document, Plotly: Plotly, window: {}, console: console,
  atob: function (s) { return Buffer.from(s, "base64").toString("binary"); },
  setInterval: setInterval, clearInterval: clearInterval, setTimeout: setTimeout,
  Blob: Blob, Response: Response, DecompressionStream: DecompressionStream };
vm.createContext(ctx);
vm.runInContext(app, ctx);
ctx.window.dexplanReady.then(function () { run(); });
function run() {
const X = ctx.window.dexplanExplorer, steps = [];
for (const step of script) {
  if (step.state !== undefined) X.setState(step.state);
  if (step.map !== undefined) {
    const sel = get("map-select"); sel.value = step.map; sel.listeners.change();
  }
  if (step.path !== undefined) X.selectPath(step.path);
  if (step.waypoint !== undefined) X.setWaypoint(step.waypoint);
  const m = get("map"), h = get("hand");
  let dir = null;
  if (step.dir !== undefined) {
    const R = X.dirValues(step.dir);
    dir = {};
    ["mu_max", "margin", "xi", "cn", "ct", "tau"].forEach(function (k) {
      dir[k] = Array.from(R[k], function (v) { return Number.isFinite(v) ? v : null; });
    });
  }
  steps.push({
    dir: dir, map_data: m.dataset, map_title: m._layout.title.text,
    colorbar: m._traces.filter(function (t) { return t.colorbar; }).map(function (t) {
      return t.colorbar; }),
    // the layer's own heatmap (under it: the cells without a pose, white)
    z: step.z ? m._traces.find(function (t) { return t.type === "heatmap" && t.hovertemplate; }).z
      : null,
    traces: m._traces.map(function (t) {
      return { name: t.name || null, colour: t.line ? t.line.color : null };
    }),
    hand_title: h._layout.title.text, hand_traces: h._traces.map(function (t) {
      return t.name || null; }),
    contacts: h.dataset.contacts, flush: h.dataset.flush, sheet: h.dataset.sheet,
    readout: get("#readout tbody").children.map(function (tr) {
      return [tr.children[0].textContent, tr.children[1].textContent]; }),
  });
}
process.stdout.write(JSON.stringify({ ready: document.body.dataset.ready, steps: steps }));
}
"""


def _run_page(tmp_path: Path, doc: dict[str, Any], steps: list[dict[str, Any]]) -> dict[str, Any]:
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed")
    app = Path(explorer.__file__).with_name("app.js")
    (tmp_path / "harness.js").write_text(_HARNESS, encoding="utf-8")
    (tmp_path / "data.json").write_text(json.dumps(doc), encoding="utf-8")
    (tmp_path / "steps.json").write_text(json.dumps(steps), encoding="utf-8")
    files = [str(tmp_path / f) for f in ("harness.js", "data.json", "steps.json")]
    run = subprocess.run(
        [node, files[0], files[1], str(app), files[2]],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out["ready"] == "1"
    return out


def test_page_script_draws_the_layer_and_rolls_the_contact(
    doc: dict[str, Any], tmp_path: Path
) -> None:
    p = doc["paths"][0]
    k = p["transitions"][0]["waypoint"]
    out = _run_page(
        tmp_path,
        doc,
        [
            {"map": "formations", "z": True},
            {"path": 0, "waypoint": 0},
            {"waypoint": k - 1},
            {"waypoint": k},
            {"waypoint": k + 1},
        ],
    )
    layer, start, before, at, after = out["steps"]
    # the heatmap: the first valid formation's position, null where none is valid
    fd = doc["formations"]
    top = _u1(fd["sheets"][doc["initial_sheet"]]["top"]).reshape(GRID, GRID)
    want = [[None if v == explorer.NO_FORMATION else int(v) for v in col] for col in top.T]
    assert layer["z"] == want
    names = [t["name"] for t in layer["traces"]]
    assert "the scene's formation 1-5-3 (outlined)" in names
    assert "edge-flush transition (valid)" in names
    segs = [t for t in layer["traces"] if t["name"] == "length path in 1-5-4"]
    assert segs and segs[0]["colour"] == p["segments"][1]["colour"]
    # the hand: vertex 3 on finger2, then 3 and 4 with the edge flush, then 4
    assert before["contacts"] == "1,5,3" and before["flush"] == ""
    assert at["contacts"] == "1,5,4" and at["flush"] == "3-4"
    assert after["contacts"] == "1,5,4" and after["flush"] == ""
    assert "flush edge" in at["hand_traces"] and "flush edge" not in after["hand_traces"]
    for st in (before, at, after):  # the waypoints next to the transition say so
        assert "rolling onto vertex 4 on finger2" in st["hand_title"]
    assert "rolling" not in start["hand_title"] and start["contacts"] == "1,5,3"
    assert "both vertices touch" in at["hand_title"]
    rows = dict(at["readout"])
    assert rows["contact formation"] == "1-5-3 | 1-5-4"
    assert rows["c_n,3 finger2 (N)"]  # rows name the link: its vertex changes


def test_page_script_without_formations_runs(scene: Scene, maps81: MapSet, tmp_path: Path) -> None:
    d = explorer.explorer_data(scene, maps81)
    out = _run_page(tmp_path, d, [{"map": "mu_max"}])
    (st,) = out["steps"]
    assert "contact formation" not in dict(st["readout"])
    assert st["contacts"] in ("", "1,5,3")


def test_page_script_recomputes_at_another_mu_and_direction(scene: Scene, tmp_path: Path) -> None:
    """The page's own arithmetic (app.js dirValues) at a friction and a joint velocity
    other than the maps' is dexplan.mechanics.analyse's, cell by cell, and the quantity
    maps, their colour bars and the notes follow."""
    from dexplan.mechanics import analyse

    maps = compute_maps(scene, grid=41, workers=1)
    d = explorer.explorer_data(scene, maps)
    mu, w = 0.25, (-1.0, 0.4)
    out = _run_page(
        tmp_path,
        d,
        [
            {"map": "mu_max", "dir": "+"},
            {"state": {"mu": mu, "w": list(w)}, "dir": "+"},
            {"map": "normal_force_2"},
            {"state": {"scale": "log"}, "map": "mu_max"},
        ],
    )
    at_maps, moved, force, log = out["steps"]
    part = d["sheets"]["+"]["directional"]
    cells = explorer.unpack(part["cells"], "<u4").astype(int)
    i, j = np.divmod(cells, 41)
    theta = np.radians(np.stack([maps.theta1_deg[i], maps.theta2_deg[j]], -1))
    valid = maps.sheets["+"].valid[i, j]
    for step, m, ww in ((at_maps, 0.0, (1.0, 1.0)), (moved, mu, w)):
        r = analyse(scene, theta, sheet="+", mu=m, joint_velocity=ww)
        got = {k: np.array(v, dtype=float) for k, v in step["dir"].items()}
        ok = valid & np.all(np.abs(r.xi) > 1e-4, axis=-1)
        assert ok.sum() > 50
        np.testing.assert_allclose(got["mu_max"][ok], r.mu_max[ok], rtol=1e-5)
        np.testing.assert_allclose(got["margin"][ok], r.velocity_margin_deg[ok], rtol=1e-3)
        np.testing.assert_allclose(got["xi"].reshape(-1, 3)[ok], r.xi[ok], rtol=1e-4, atol=1e-5)
        for name, want in (("cn", r.normal_forces), ("ct", r.tangential_forces),
                           ("tau", r.joint_torques)):  # fmt: skip
            np.testing.assert_allclose(
                got[name].reshape(len(cells), -1)[ok], want[ok], rtol=1e-3, atol=1e-4
            )
    # the titles say where the values come from; the colour bars carry the units
    assert "the maps' values" in at_maps["map_title"]
    assert "recomputed on the page" in moved["map_title"]
    assert "mu = 0.25" in force["map_title"] and "(-0.928, 0.371)" in force["map_title"]
    assert force["colorbar"][0]["title"]["text"] == "c_n,2 (N)"
    assert log["map_data"]["scale"] == "log"
    assert log["colorbar"][0]["title"]["text"] == "mu_max (dimensionless), log scale"
    assert log["colorbar"][0]["ticktext"]


# ----------------------------------------------------------------------------
# the animation
# ----------------------------------------------------------------------------


def _red_pixels(im: Image.Image) -> int:
    a = np.asarray(im.convert("RGB"), dtype=np.int16)
    target = np.array([0xB2, 0x18, 0x2B])
    return int((np.abs(a - target).sum(-1) < 60).sum())


def test_animation_of_an_intercell_plan(
    scene: Scene, atlas: CellAtlas, plan: InterCellPlan, tmp_path: Path
) -> None:
    res = animate.save_animation(
        scene, plan, tmp_path / "roll.gif", atlas=atlas, max_frames=10, dpi=40
    )
    k = int(plan.segment_index.tolist().index(1))  # the transition point's waypoint
    assert res.frames == 10 and k in res.waypoints.tolist()
    with Image.open(res.path) as im:
        assert im.n_frames == 10
        at = res.waypoints.tolist().index(k)
        im.seek(0)
        red_first = _red_pixels(im)
        im.seek(at)
        red_at = _red_pixels(im)
    assert red_at > red_first  # the flush edge and the caption
    assert res.formations[0] == "1-5-3" and res.formations[-1] == "1-5-4"
    assert res.formations[at] == "1-5-3|1-5-4"
    assert res.contacts[at - 1] == (1, 5, 3)
    assert res.contacts[at] == (1, 5, 3, 4)
    assert res.contacts[at + 1] == (1, 5, 4)
    assert res.captions[0] == ""
    assert res.captions[at - 1] == "rolling onto vertex 4 on finger2"
    assert res.captions[at].startswith("rolling onto vertex 4 on finger2\nedge 3-4 flush")
    assert res.path.stat().st_size < 400_000


def test_animation_frame_of_an_intercell_plan(scene: Scene, plan: InterCellPlan) -> None:
    k = int(plan.segment_index.tolist().index(1))
    fig = animate.animation_frame(scene, plan, k, dpi=40)
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert any(t.startswith("rolling onto vertex 4 on finger2") for t in texts)
    with pytest.raises(ConfigurationError, match="waypoint must be"):
        animate.animation_frame(scene, plan, plan.path.n_waypoints, dpi=40)


def test_frame_indices_keep_the_transitions(plan: InterCellPlan) -> None:
    k = int(plan.segment_index.tolist().index(1))
    for n in (3, 5, 8, 12):
        idx = animate.frame_indices(plan.path, n, keep=[k])
        assert idx.size == n and k in idx.tolist()
        assert idx[0] == 0 and idx[-1] == plan.path.n_waypoints - 1
        assert np.all(np.diff(idx) > 0)


# ----------------------------------------------------------------------------
# the command line
# ----------------------------------------------------------------------------


def test_cli_explore_with_formations(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "f.html"
    args = ["explore", "--grid", str(GRID), "--formations", "--map", "formations"]
    assert cli.main([*args, "--out", str(out)]) == 0
    d = _page_data(out.read_text(encoding="utf-8"))
    assert d["formations"] is not None and d["initial_map"] == "formations"
    assert d["paths"] == []
    assert "formations with valid cells" in capsys.readouterr().out


def test_cli_explore_with_goal_contacts(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "ic.html"
    plan = ["--plan", "105", "75", "136", "123", "--goal-contacts", "1", "5", "4"]
    assert cli.main(["explore", "--grid", str(GRID), *plan, "--out", str(out)]) == 0
    d = _page_data(out.read_text(encoding="utf-8"))
    (p,) = d["paths"]
    assert p["kind"] == "intercell" and p["objective"] == "length"
    assert [s["formation"] for s in p["segments"]] == ["1-5-3", "1-5-4"]
    assert d["formations"] is not None  # the layer that explains the plan
    text = capsys.readouterr().out
    assert "formations 1-5-3 -> 1-5-4 (vertex 3 -> 4 on finger2)" in text


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["explore", "--goal-contacts", "1", "5", "4"], "--goal-contacts needs --plan"),
        (
            ["explore", "--plan", "105", "75", "136", "123", "--goal-contacts", "1", "5", "9"],
            "vertex 9 does not exist",
        ),
        (["explore", "--map", "formations"], "--map must be one of"),
        (
            [
                "animate",
                "--start",
                "105",
                "75",
                "--goal",
                "136",
                "123",
                "--goal-contacts",
                "1",
                "1",
                "5",
            ],
            "vertex 1 is repeated",
        ),
    ],
)
def test_cli_intercell_errors_are_one_line(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / ("x.html" if argv[0] == "explore" else "x.gif")
    assert cli.main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
    assert not list(tmp_path.iterdir())


def test_cli_animate_with_goal_contacts(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "roll.gif"
    argv = ["animate", "--start", "105", "75", "--goal", "136", "123", "--goal-contacts"]
    argv += ["1", "5", "4", "--grid", str(GRID), "--frames", "8", "--dpi", "40"]
    assert cli.main([*argv, "--out", str(out)]) == 0
    with Image.open(out) as im:
        assert im.n_frames == 8
    text = capsys.readouterr().out
    assert "inter-cell plan" in text and "formations 1-5-3 -> 1-5-4" in text
