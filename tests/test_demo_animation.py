"""The demo's animation of its chosen plan (plan.gif, plan.mp4 where ffmpeg exists), and
what every animation frame shows: the hand in the scene's length units, the path in joint
space over the labels with the fold, and mu_max along the path with a moving marker."""

from __future__ import annotations

import csv
import io
import json
import os
import stat
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.contour import ContourSet
from PIL import Image

from dexplan._io import read_manifest
from dexplan.cli import main
from dexplan.cli.plan import plan_demo_paths
from dexplan.maps import MapSet, compute_maps
from dexplan.model import Scene
from dexplan.planning import Plan
from dexplan.plotting import animate

GRID = 41

#: A stand-in for ffmpeg: it reads the raw frames matplotlib's writer pipes to it and
#: writes what it got (size, whole frames, bytes left over) as the "movie".
FAKE_FFMPEG = """#!{python}
import sys
args = sys.argv[1:]
w, h = (int(v) for v in args[args.index("-s") + 1].split("x"))
assert args[args.index("-pix_fmt") + 1] == "rgba"
data = sys.stdin.buffer.read()
with open(args[-1], "w") as f:
    f.write(f"{{w}} {{h}} {{len(data) // (w * h * 4)}} {{len(data) % (w * h * 4)}}")
"""


@pytest.fixture(scope="module")
def fake_ffmpeg(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("bin")
    exe = folder / "ffmpeg"
    exe.write_text(FAKE_FFMPEG.format(python=sys.executable))
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    return folder


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory, fake_ffmpeg: Path) -> tuple[Path, str]:
    """``dexplan demo --grid 41`` with an ffmpeg on PATH: its folder and its summary."""
    out = tmp_path_factory.mktemp("demo") / "d"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PATH", f"{fake_ffmpeg}{os.pathsep}{os.environ.get('PATH', '')}")
        buf = io.StringIO()
        mp.setattr(sys, "stdout", buf)
        assert main(["demo", "--grid", str(GRID), "--out", str(out)]) == 0
    return out, buf.getvalue()


@pytest.fixture(scope="module")
def small(scene: Scene) -> tuple[MapSet, Plan]:
    maps = compute_maps(scene, grid=GRID)
    return maps, plan_demo_paths(scene, maps)["mu"]


def _waypoints(folder: Path) -> SimpleNamespace:
    """The chosen plan's waypoints as trajectory.csv has them (what frame_indices reads)."""
    with (folder / "trajectory.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    theta = np.array([[float(r["theta1_deg"]), float(r["theta2_deg"])] for r in rows])
    return SimpleNamespace(n_waypoints=len(rows), theta_deg=theta)


def test_the_demo_writes_a_gif_of_its_chosen_plan(demo: tuple[Path, str]) -> None:
    out, summary = demo
    doc = json.loads((out / "plan.json").read_text())
    assert doc["objective"] == "mu"  # the chosen plan: the primary one of plan.json
    frames = int(animate.frame_indices(_waypoints(out)).size)  # type: ignore[arg-type]
    assert 2 <= frames <= animate.MAX_FRAMES
    with Image.open(out / "plan.gif") as im:
        assert im.format == "GIF"
        assert im.n_frames == frames
        assert im.size == (800, 430)  # 8 x 4.3 in at 100 dpi
        # 1/12 s a frame, as GIF stores it (in hundredths of a second)
        assert abs(im.info["duration"] - 1000 / animate.DEFAULT_FPS) <= 10
        first = np.asarray(im.convert("RGB"))
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"))
    assert not np.array_equal(first, last)  # the hand moved
    assert f"plan.gif and plan.mp4: the mu plan executed, {frames} frames at 12 fps" in summary
    files = read_manifest(out)["files"]  # type: ignore[index]
    assert "plan.gif" in files and "plan.mp4" in files


def test_the_demo_writes_the_movie_from_the_same_frames(demo: tuple[Path, str]) -> None:
    out, _ = demo
    frames = int(animate.frame_indices(_waypoints(out)).size)  # type: ignore[arg-type]
    # what ffmpeg was given: whole 800 x 430 RGBA frames, one per GIF frame
    assert (out / "plan.mp4").read_text().split() == ["800", "430", str(frames), "0"]


def test_without_ffmpeg_the_demo_says_where_the_movie_would_be(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    import shutil

    monkeypatch.setattr(shutil, "which", lambda name: None)
    out = tmp_path / "d"
    assert main(["demo", "--grid", "21", "--out", str(out), "-q"]) == 0
    printed = capsys.readouterr().out
    assert "plan.gif: the mu plan executed" in printed
    assert "plan.mp4 too where ffmpeg is installed" in printed
    assert (out / "plan.gif").exists() and not (out / "plan.mp4").exists()


def test_each_frame_is_the_image_of_a_full_draw(scene: Scene, small: tuple[MapSet, Plan]) -> None:
    maps, path = small
    anim = animate._Animator(scene, path, maps, dpi=40.0)
    idx = animate.frame_indices(path, 5)
    anim.set_frames(idx)
    drawn = [bytes(b) for b in anim.frames(idx)]  # what moves, drawn over what stays
    for k, frame in zip(idx, drawn, strict=True):
        anim.show(int(k))
        buf = io.BytesIO()
        anim.fig.savefig(buf, format="rgba", dpi=40.0)  # everything drawn anew
        assert frame == buf.getvalue(), k
    assert not any(a.get_animated() for a in anim.moving)  # left as they were


def test_gif_colours_are_the_frames_colours(
    scene: Scene, small: tuple[MapSet, Plan], tmp_path: Path
) -> None:
    maps, path = small
    res = animate.save_animation(scene, path, tmp_path / "a.gif", maps=maps, max_frames=6)
    anim = animate._Animator(scene, path, maps, dpi=animate.DEFAULT_DPI)
    anim.set_frames(res.waypoints)
    w, h = anim.fig.canvas.get_width_height()
    rgb = [
        np.frombuffer(bytes(b), np.uint8).reshape(h, w, 4)[..., :3].astype(int)
        for b in anim.frames(res.waypoints)
    ]
    with Image.open(res.path) as im:
        for n, want in enumerate(rgb):
            im.seek(n)
            got = np.asarray(im.convert("RGB"), dtype=int)
            err = np.abs(got - want).sum(-1)
            assert (err == 0).mean() > 0.97, n  # the flat colours exactly
            assert err.mean() < 1.5, n  # anti-aliased edges: the nearest of 256 colours


def test_a_frame_has_units_the_fold_and_the_mu_max_trace(
    scene: Scene, small: tuple[MapSet, Plan]
) -> None:
    maps, path = small
    k = path.n_waypoints // 2
    fig = animate.animation_frame(scene, path, k, maps=maps, dpi=40)
    hand, joints, trace = fig.axes[:3]
    assert hand.get_xlabel() == "x (scene length units)"
    assert hand.get_ylabel() == "y (scene length units)"
    assert joints.get_xlabel().endswith("(deg)") and joints.get_ylabel().endswith("(deg)")
    # the fold: a contour over the labels, named in the panel's legend
    assert any(isinstance(c, ContourSet) for c in joints.collections)
    legend = joints.get_legend()
    assert legend is not None
    assert "fold\n(det W_n = 0)" in [t.get_text() for t in legend.get_texts()]
    # mu_max against arc length, the marker at waypoint k
    assert trace.get_ylabel() == "mu_max"
    assert trace.get_xlabel() == "arc length along the path in joint space (deg)"
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path.theta_deg, axis=0).T))])
    line = trace.get_lines()[0]
    np.testing.assert_allclose(line.get_xdata(), s)
    np.testing.assert_allclose(line.get_ydata(), path.mu_max)
    marker = next(ln for ln in trace.get_lines() if ln.get_marker() == "o")
    np.testing.assert_allclose(np.asarray(marker.get_xydata()), [[s[k], path.mu_max[k]]])
    assert f"smallest {path.min_mu_max:.4g}" in trace.get_title()
