"""The explorer page (dexplan explore) and the plan animation (dexplan animate).

Fast checks only: the page's embedded data decodes to the maps and the paths, the HTML
is self-contained and of a reasonable size, the animation is a GIF with the expected
frames. The page's behaviour in a real browser is tested by tests/browser
(``make test-browser``).
"""

from __future__ import annotations

import base64
import json
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

import dexplan.cli as cli
from dexplan.errors import ConfigurationError
from dexplan.maps import MapSet, compute_maps
from dexplan.mechanics import SHEETS
from dexplan.model import Scene, default_scene, scene_from_dict, scene_from_toml, scene_to_toml
from dexplan.planning import Plan, plan_paths
from dexplan.plotting import animate, explorer

START, GOAL = (105.0, 75.0), (130.0, 110.0)


@pytest.fixture(scope="module")
def maps41(scene: Scene) -> MapSet:
    return compute_maps(scene, grid=41, workers=1)


@pytest.fixture(scope="module")
def paths41(scene: Scene, maps41: MapSet) -> list[Plan]:
    planned = plan_paths(scene, maps41, start_deg=START, goal_deg=GOAL, objectives=("length", "mu"))
    return list(planned.values())


def _floats(s: str | None, width: int) -> np.ndarray:
    assert s is not None
    return np.frombuffer(base64.b64decode(s), dtype="<f4").reshape(-1, width)


def _bytes(s: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(s), dtype=np.uint8)


def _page_data(text: str) -> dict[str, Any]:
    m = re.search(r'<script type="application/json" id="dexplan-data">(.*?)</script>', text, re.S)
    assert m is not None, "no embedded data"
    return json.loads(m.group(1))


# ----------------------------------------------------------------------------
# the data document
# ----------------------------------------------------------------------------


def test_page_indices_keep_both_ends_and_an_even_stride() -> None:
    assert explorer.page_indices(401, 201).tolist() == list(range(0, 401, 2))
    assert explorer.page_indices(41, 11).tolist() == list(range(0, 41, 4))
    idx = explorer.page_indices(500, 201)
    assert idx[0] == 0 and idx[-1] == 499 and idx.size == 201
    assert np.all(np.diff(idx) > 0)
    assert explorer.page_indices(7, 201).tolist() == list(range(7))
    with pytest.raises(ConfigurationError, match="page grid"):
        explorer.page_indices(10, 1)


def test_data_holds_both_sheets_and_every_quantity(scene: Scene, maps41: MapSet) -> None:
    doc = explorer.explorer_data(scene, maps41)
    assert doc["grid"]["page"] == [41, 41] and doc["grid"]["map"] == [41, 41]
    assert doc["grid"]["theta1_deg"] == maps41.theta1_deg.tolist()
    keys = [m["key"] for m in doc["maps"]]
    assert keys == [
        "label",
        "mu_max",
        "velocity_margin_deg",
        "normal_force_1",
        "normal_force_2",
        "normal_force_3",
        "joint_torque_1",
        "joint_torque_2",
    ]
    assert sorted(doc["sheets"]) == sorted(SHEETS)
    for sheet in SHEETS:
        sm = maps41.sheets[sheet]
        d = doc["sheets"][sheet]
        assert np.array_equal(_bytes(d["label"]), sm.label.reshape(-1))
        has_pose = np.all(np.isfinite(sm.pose), axis=-1).reshape(-1)
        assert np.array_equal(_bytes(d["has_pose"]).astype(bool), has_pose)
        assert d["n_pose"] == int(has_pose.sum()) > 0
        assert d["n_valid"] == int(sm.valid.sum())
        v = d["values"]
        for name, width in (
            ("pose", 3),
            ("mu_max", 1),
            ("velocity_margin_deg", 1),
            ("normal_forces", 3),
            ("joint_torques", 2),
        ):
            got = _floats(v[name], width)
            want = getattr(sm, name).reshape(has_pose.size, width)[has_pose].astype(np.float32)
            np.testing.assert_array_equal(got, want, err_msg=f"{sheet} {name}")
        assert v["tangential_forces"] is None  # mu = 0: identically zero, not embedded
        # colour ranges lie within the values over the valid region
        mm = sm.mu_max[sm.valid & np.isfinite(sm.mu_max)]
        r = d["ranges"]["mu_max"]
        if mm.size:
            assert r["zmin"] == 0.0 and 0.0 < r["zmax"] <= mm.max()
    # the sheet shown first is the one with more valid cells; the initial cell is valid
    assert doc["initial_sheet"] == "+"
    ini = doc["initial"]
    assert maps41.sheets[ini["sheet"]].label[ini["i"], ini["j"]] == 4


def test_tangential_forces_are_embedded_with_friction(scene: Scene) -> None:
    maps = compute_maps(scene, grid=21, mu=0.3, workers=1)
    d = explorer.explorer_data(scene, maps)["sheets"]["+"]
    has_pose = _bytes(d["has_pose"]).astype(bool)
    got = _floats(d["values"]["tangential_forces"], 3)
    want = maps.sheets["+"].tangential_forces.reshape(-1, 3)[has_pose].astype(np.float32)
    np.testing.assert_array_equal(got, want)
    assert np.any(got != 0)


def test_page_grid_takes_every_kth_map_point(scene: Scene, maps41: MapSet) -> None:
    doc = explorer.explorer_data(scene, maps41, page_grid=11)
    assert doc["grid"]["page"] == [11, 11] and doc["grid"]["stride"] == [4, 4]
    assert doc["grid"]["theta2_deg"] == maps41.theta2_deg[::4].tolist()
    for sheet in SHEETS:
        sub = maps41.sheets[sheet].label[::4, ::4]
        assert np.array_equal(_bytes(doc["sheets"][sheet]["label"]), sub.reshape(-1))


def test_paths_are_embedded_with_their_own_values(
    scene: Scene, maps41: MapSet, paths41: list[Plan]
) -> None:
    doc = explorer.explorer_data(scene, maps41, paths41)
    assert [p["objective"] for p in doc["paths"]] == ["length", "mu"]
    assert doc["initial"] == {"path": 0, "waypoint": 0}
    # asked for the other sheet: it is shown first, with a cell of it drawn
    other = explorer.explorer_data(scene, maps41, paths41, sheet="-")
    assert other["initial_sheet"] == "-" and other["initial"]["sheet"] == "-"
    for entry, p in zip(doc["paths"], paths41, strict=True):
        assert entry["sheet"] == p.sheet == "+"
        assert entry["n_waypoints"] == p.n_waypoints == len(entry["theta_deg"])
        np.testing.assert_array_equal(entry["theta_deg"], p.theta_deg)
        np.testing.assert_array_equal(entry["pose"], p.pose)
        np.testing.assert_array_equal(entry["normal_forces"], p.normal_forces)
        mm = [np.inf if m is None else m for m in entry["mu_max"]]
        np.testing.assert_array_equal(mm, p.mu_max)
        assert entry["objective"] in entry["label"]
    # the fixed view of the hand drawing holds the palm, the joints and every path pose
    xr, yr = doc["view"]["x"], doc["view"]["y"]
    for p in paths41:
        phi = np.radians(p.pose[:, 2])[:, None]
        off = scene.object.offsets
        vx = p.pose[:, :1] + np.cos(phi) * off[:, 0] - np.sin(phi) * off[:, 1]
        vy = p.pose[:, 1:2] + np.sin(phi) * off[:, 0] + np.cos(phi) * off[:, 1]
        assert xr[0] < vx.min() and vx.max() < xr[1]
        assert yr[0] < vy.min() and vy.max() < yr[1]
    for q in (scene.palm.start, scene.palm.end, *(f.joint for f in scene.fingers)):
        assert xr[0] < q[0] < xr[1] and yr[0] < q[1] < yr[1]
    assert doc["force_scale"]["force_per_unit"] > 0


def test_bad_arguments_are_named(scene: Scene, maps41: MapSet) -> None:
    with pytest.raises(ConfigurationError, match="map must be one of"):
        explorer.explorer_data(scene, maps41, map_key="torque")
    with pytest.raises(ConfigurationError, match="sheet"):
        explorer.explorer_data(scene, maps41, sheet="0")
    with pytest.raises(ConfigurationError, match="page grid"):
        explorer.explorer_data(scene, maps41, page_grid=1)
    # a scene whose contacts differ: vertex 1 on the palm, vertex 5 on finger1
    d = {
        "object": {"vertices": scene.object.vertices.tolist(), "mass": 1.0},
        "palm": {"from": [-2.2, 0.0], "to": [2.2, 0.0], "side": "left"},
        "fingers": [
            {"name": f.name, "joint": f.joint.tolist(), "length": f.length, "side": f.side,
             "link_mass": f.link_mass, "link_center": f.link_center}
            for f in scene.fingers
        ],
        "contacts": [{"vertex": 1, "link": "palm"}, {"vertex": 5, "link": "finger1"},
                     {"vertex": 3, "link": "finger2"}],
    }  # fmt: skip
    other = scene_from_dict(d)
    with pytest.raises(ConfigurationError, match="do not belong"):
        explorer.explorer_data(other, maps41)


# ----------------------------------------------------------------------------
# the HTML page
# ----------------------------------------------------------------------------


def test_html_is_self_contained(
    scene: Scene, maps41: MapSet, paths41: list[Plan], tmp_path: Path
) -> None:
    pytest.importorskip("plotly")
    out = explorer.write_explorer(tmp_path / "sub" / "page.html", scene, maps41, paths41)
    text = out.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    # every script is inline, nothing is linked: no src/href/@import/url() anywhere in the
    # markup outside the inline scripts (plotly.js itself mentions URLs in strings only)
    assert not re.search(r"<script\b[^>]*\bsrc\s*=", text, re.I)
    markup = re.sub(r"<script\b[^>]*>.*?</script>", "<script></script>", text, flags=re.S | re.I)
    for bad in ("http:", "https:", "<link", "<iframe", "<img", "@import", "url(", "src="):
        assert bad not in markup.lower(), bad
    assert markup.count("<script") == 3  # plotly.js, the data, the app
    assert "Plotly.react" in text and "plotly.js v" in text.lower()[:2000000]
    doc = _page_data(text)
    assert doc == explorer.explorer_data(scene, maps41, paths41)  # the data round-trips
    assert "http" not in json.dumps(doc)
    # the header names the scene, the grid and mu
    head = re.search(r'<p id="info">(.*?)</p>', text, re.S)
    assert head is not None
    assert "paper-figure-1" in head.group(1)
    assert "grid 41 &times; 41" in head.group(1)
    assert "mu = 0" in head.group(1)
    assert not list(out.parent.glob(".page.html*"))  # no temporary file left behind


def test_html_header_names_a_coarser_page_grid(scene: Scene, maps41: MapSet) -> None:
    pytest.importorskip("plotly")
    text = explorer.explorer_html(scene, maps41, page_grid=11, title="A <b> title")
    assert "page grid 11 &times; 11 (every 4 points of the 41 &times; 41 map grid)" in text
    assert "<h1>A &lt;b&gt; title</h1>" in text


def test_html_names_that_look_like_markers_stay_names(scene: Scene) -> None:
    """A scene named like a template marker is text on the page, not a place to cut it."""
    pytest.importorskip("plotly")
    odd = replace(scene, name="@@DATA@@ @@APP@@")
    maps = compute_maps(odd, grid=11)
    text = explorer.explorer_html(odd, maps, title="@@PLOTLY@@")
    assert text.count("<script") == 3
    assert _page_data(text) == explorer.explorer_data(odd, maps)
    assert "<h1>@@PLOTLY@@</h1>" in text


def test_html_size_at_the_default_page_grid(scene: Scene) -> None:
    pytest.importorskip("plotly")
    from plotly.offline import get_plotlyjs

    maps = compute_maps(scene, grid=201)
    text = explorer.explorer_html(scene, maps)
    data = _page_data(text)
    assert data["grid"]["page"] == [explorer.PAGE_GRID] * 2
    size = len(text.encode("utf-8"))
    extra = size - len(get_plotlyjs())
    # both sheets of 201 x 201 cells: a few MB of data next to plotly.js's ~4.8 MB
    assert 0.5e6 < extra < 4.5e6, extra
    assert size < 10e6


def test_missing_plotly_is_a_one_line_error(
    scene: Scene, maps41: MapSet, monkeypatch: pytest.MonkeyPatch
) -> None:
    import builtins

    real_import = builtins.__import__

    def no_plotly(name: str, *args: Any, **kwargs: Any) -> Any:
        if name.startswith("plotly"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_plotly)
    with pytest.raises(ConfigurationError, match=r"dexplan\[explore\]"):
        explorer.explorer_html(scene, maps41)


# ----------------------------------------------------------------------------
# the animation
# ----------------------------------------------------------------------------


def test_frame_indices_spread_along_the_path(paths41: list[Plan]) -> None:
    p = paths41[1]
    assert animate.frame_indices(p, 1000).tolist() == list(range(p.n_waypoints))
    idx = animate.frame_indices(p, 6)
    assert idx[0] == 0 and idx[-1] == p.n_waypoints - 1
    assert 2 <= idx.size <= 6 and np.all(np.diff(idx) > 0)
    with pytest.raises(ConfigurationError, match="frames"):
        animate.frame_indices(p, 1)


def test_animation_is_a_gif_with_the_expected_frames(
    scene: Scene, maps41: MapSet, paths41: list[Plan], tmp_path: Path
) -> None:
    p = paths41[0]
    out = tmp_path / "plan.gif"
    res = animate.save_animation(scene, p, out, maps=maps41, max_frames=5, fps=5, dpi=40)
    assert res.format == "gif" and res.path == out and res.fps == 5
    assert res.frames == res.waypoints.size == animate.frame_indices(p, 5).size
    assert res.waypoints[0] == 0 and res.waypoints[-1] == p.n_waypoints - 1
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == res.frames
        assert im.size == (round(8.0 * 40), round(4.3 * 40))
        assert im.info.get("duration") == 200
        first = np.asarray(im.convert("RGB"))
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"))
    assert not np.array_equal(first, last)  # the hand moved
    assert not list(tmp_path.glob(".plan.gif*"))


def test_animation_without_maps(scene: Scene, paths41: list[Plan], tmp_path: Path) -> None:
    res = animate.save_animation(scene, paths41[1], tmp_path / "a.gif", max_frames=3, dpi=30)
    with Image.open(res.path) as im:
        assert im.n_frames == res.frames == 3


def test_animation_format_errors(monkeypatch: pytest.MonkeyPatch) -> None:
    assert animate.animation_format("x.GIF") == "gif"
    with pytest.raises(ConfigurationError, match=r"\.gif or \.mp4"):
        animate.animation_format("x.png")
    monkeypatch.setattr(animate.shutil, "which", lambda name: None)
    with pytest.raises(ConfigurationError, match="ffmpeg"):
        animate.animation_format("x.mp4")
    monkeypatch.setattr(animate.shutil, "which", lambda name: "/usr/bin/ffmpeg")
    assert animate.animation_format("x.mp4") == "mp4"


def test_bad_fps_and_dpi(scene: Scene, paths41: list[Plan], tmp_path: Path) -> None:
    with pytest.raises(ConfigurationError, match="fps"):
        animate.save_animation(scene, paths41[0], tmp_path / "a.gif", fps=0)
    with pytest.raises(ConfigurationError, match="dpi"):
        animate.save_animation(scene, paths41[0], tmp_path / "a.gif", dpi=float("nan"))
    assert not (tmp_path / "a.gif").exists()


# ----------------------------------------------------------------------------
# the command line
# ----------------------------------------------------------------------------


@pytest.fixture
def run_cli(monkeypatch: pytest.MonkeyPatch) -> Any:
    """``dexplan.cli.main`` with the explore module registered (whether listed yet or not)."""
    if "dexplan.cli.explore" not in cli.SUBCOMMANDS:
        monkeypatch.setattr(cli, "SUBCOMMANDS", (*cli.SUBCOMMANDS, "dexplan.cli.explore"))
    return cli.main


def test_cli_defaults_match_the_library() -> None:
    from dexplan.cli import explore as explore_cli

    assert explore_cli.PAGE_GRID == explorer.PAGE_GRID
    assert explore_cli.ANIMATE_DEFAULTS == {
        "frames": animate.MAX_FRAMES,
        "fps": animate.DEFAULT_FPS,
        "dpi": animate.DEFAULT_DPI,
    }


def test_cli_explore_writes_the_page(
    run_cli: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("plotly")
    out = tmp_path / "e.html"
    argv = ["explore", "--grid", "41", "--plan", "105", "75", "130", "110", "--out", str(out)]
    assert run_cli([*argv, "--objective", "mu", "--map", "mu_max"]) == 0
    printed = capsys.readouterr().out
    assert str(out) in printed and "41 x 41" in printed and "mu " in printed
    doc = _page_data(out.read_text(encoding="utf-8"))
    assert [p["objective"] for p in doc["paths"]] == ["mu"]
    assert doc["initial_map"] == "mu_max" and doc["grid"]["map"] == [41, 41]


def test_cli_explore_scene_file(
    run_cli: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("plotly")
    src = scene_to_toml(default_scene()).replace('name = "paper-figure-1"', 'name = "mine"')
    f = tmp_path / "s.toml"
    f.write_text(src)
    assert scene_from_toml(src).name == "mine"
    out = tmp_path / "e.html"
    assert run_cli(["explore", str(f), "--grid", "21", "--out", str(out), "-q"]) == 0
    assert capsys.readouterr().out == ""
    assert _page_data(out.read_text(encoding="utf-8"))["scene"] == "mine"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["explore", "--objective", "mu"], "--objective needs --plan"),
        (["explore", "--map", "torque"], "--map must be one of"),
        (["explore", "--page-grid", "1"], "--page-grid must be at least 2"),
        (["explore", "--grid", "21", "--plan", "60", "140", "130", "110"], "not a valid grasp"),
        (["animate", "--start", "105", "75", "--goal", "130", "110", "--out", "a.png"], ".gif"),
        (["animate", "--start", "105", "75", "--goal", "130", "110", "--frames", "1"], "frames"),
    ],
)
def test_cli_errors_are_one_line_and_exit_2(
    run_cli: Any,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    argv: list[str],
    message: str,
) -> None:
    monkeypatch.chdir(tmp_path)
    assert run_cli([*argv, "-q"]) == 2  # -q: no progress bar on stderr
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and err.startswith(f"dexplan {argv[0]}: error")
    assert not list(tmp_path.iterdir())  # nothing written


def test_cli_animate_writes_a_gif(
    run_cli: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "p.gif"
    argv = ["animate", "--start", "105", "75", "--goal", "130", "110", "--grid", "41"]
    assert run_cli([*argv, "--frames", "4", "--dpi", "30", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "4 frames" in printed and str(out) in printed
    with Image.open(out) as im:
        assert im.n_frames == 4
