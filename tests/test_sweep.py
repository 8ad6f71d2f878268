"""Design sweeps (dexplan.sweep, ``dexplan sweep``): specs, designs, measures equal to the
library's, the Dask runner with a local cluster and an external scheduler, resume after a
kill, the command line."""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

import pyarrow.parquet as pq

from dexplan.maps import compute_maps
from dexplan.model import scene_from_toml
from dexplan.sweep import SweepError, expand_designs, parse_spec
from dexplan.sweep.measures import map_measures, plan_measures
from dexplan.sweep.runner import run_sweep, settings_of

#: 3 x 2 = 6 designs at grid 41; the two with length -1 fail validation.
SPEC = """
grid = 41
start = [105.0, 75.0]
goal = [130.0, 110.0]
[vary]
"fingers.0.length" = [5.5, 6.0, -1.0]
"palm.to" = [[2.2, 0.0], [2.6, 0.0]]
"""

#: Columns compared between runs (everything but the time taken).
SKIP = {"seconds"}


def spec_of(text: str = SPEC, **kw: Any) -> Any:
    return parse_spec(tomllib.loads(text), **kw)


def rows_by_key(table: Any) -> dict[str, dict[str, Any]]:
    return {
        r["design_key"]: {k: v for k, v in r.items() if k not in SKIP} for r in table.to_pylist()
    }


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


# ----------------------------------------------------------------------------
# specs and designs


def test_spec_product_zip_and_ranges() -> None:
    spec = spec_of()
    assert spec.n_designs == 6 and spec.keys == ["fingers.0.length", "palm.to"]
    ds = expand_designs(spec)
    assert [d.values["fingers.0.length"] for d in ds] == [5.5, 5.5, 6.0, 6.0, -1.0, -1.0]
    assert [d.ok for d in ds] == [True] * 4 + [False] * 2
    assert len({d.key for d in ds}) == 6
    z = spec_of(
        'mode = "zip"\n[vary]\n"fingers.1.length" = {from = 5, to = 7, num = 3}\n'
        '"object.vertices.2" = [[-1.7, 0.6], [-1.8, 0.6], [-1.9, 0.5]]\n'
    )
    assert z.n_designs == 3
    assert [d.values["fingers.1.length"] for d in expand_designs(z)] == [5.0, 6.0, 7.0]
    # an int where the scene has a float hashes like the float
    a = expand_designs(spec_of('[vary]\n"fingers.0.length" = [6]\n'))[0]
    b = expand_designs(spec_of('[vary]\n"fingers.0.length" = [6.0]\n'))[0]
    assert a.key == b.key
    # the default scene's own value gives the default scene
    from dexplan.model import default_scene, scene_to_toml

    assert a.scene_toml == scene_to_toml(default_scene())
    # a default key (not in the file) may be set where its table exists
    c = spec_of('[vary]\n"object.center_of_mass" = [[0.0, 0.1]]\n')
    assert expand_designs(c)[0].ok


def test_spec_scene_relative_to_spec_file(tmp_path: Path) -> None:
    from dexplan.model import DEFAULT_SCENE_TOML
    from dexplan.sweep import load_spec

    (tmp_path / "s.toml").write_text(DEFAULT_SCENE_TOML.replace("length = 6.0", "length = 6.5"))
    (tmp_path / "spec.toml").write_text('scene = "s.toml"\ngrid = 21\n')
    spec = load_spec(tmp_path / "spec.toml")
    d = expand_designs(spec)
    assert len(d) == 1 and "length = 6.5" in str(d[0].scene_toml)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("grids = 41\n", "grids: unknown key (did you mean 'grid'?)"),
        ('[vary]\n"fingers.2.length" = [1.0]\n', "index 2 is out of range"),
        ('[vary]\n"finger.0.length" = [1.0]\n', "vary key 'finger.0.length': no such key"),
        ('[vary]\n"palm.width" = [1.0]\n', "vary key 'palm.width': no such key"),
        ('[vary]\n"fingers.x.length" = [1.0]\n', "'x' is not an index"),
        ('[vary]\n"palm..to" = [1.0]\n', "not a dotted scene key"),
        ('[vary]\n"fingers.0.length" = {from = 1.0, to = 2.0}\n', "missing key(s) num"),
        ('[vary]\n"fingers.0.length" = {from = 1, to = 2, num = 0}\n', '"fingers.0.length".num'),
        ('[vary]\n"fingers.0.length" = {from = "a", to = 2, num = 3}\n', ".from: must be a finite"),
        ('[vary]\n"fingers.0.length" = {from = 1, to = 2, num = 3, by = 1}\n', "unknown key(s) by"),
        ('[vary]\n"palm.to" = {from = 1, to = 2, num = 3}\n', "{from, to, num} is for numbers"),
        ('[vary]\n"fingers.0.length" = []\n', "the list of values is empty"),
        ('[vary]\n"fingers.0.length" = 6.0\n', "must be a list of values"),
        ('[vary]\n"palm" = [1.0]\n"palm.to" = [1.0]\n', "lies inside vary key 'palm'"),
        (
            'mode = "zip"\n[vary]\n"fingers.0.length" = [5.0, 6.0]\n"fingers.1.length" = [5.0]\n',
            "vary key 'fingers.1.length': mode = \"zip\" needs lists of equal length",
        ),
        ('mode = "zap"\n', 'mode: must be "product" or "zip"'),
        ("start = [105.0, 75.0]\n", "goal: give both start and goal"),
        ("start = [105.0]\ngoal = [1.0, 2.0]\n", "start: must be [theta1, theta2]"),
        ("grid = 1\n", "grid: must be an integer in [2, 4096]"),
        ("formations = 1\n", "formations: must be true or false"),
        ('scene = "nope.toml"\n', "scene: cannot read"),
    ],
)
def test_bad_spec_one_line_naming_the_key(text: str, needle: str) -> None:
    with pytest.raises(SweepError) as exc:
        spec_of(text, source="spec.toml")
    msg = str(exc.value)
    assert needle in msg, msg
    assert "\n" not in msg and msg.startswith("spec.toml: ")


def test_design_failing_validation_is_an_error_row_naming_the_key(tmp_path: Path) -> None:
    spec = spec_of('grid = 21\n[vary]\n"object.vertices.2" = [[-1.7, 0.6], [0.3, 1.6]]\n')
    ds = expand_designs(spec)
    assert ds[0].ok and not ds[1].ok
    assert "object.vertices" in str(ds[1].error)
    # an invalid design alone needs no cluster: written as its error row
    only_bad = spec_of('grid = 21\n[vary]\n"fingers.0.length" = [-1.0]\n')
    run = run_sweep(only_bad, tmp_path / "out")
    (row,) = run.table.to_pylist()
    assert row["status"] == "error" and "fingers" in row["error"] and "length" in row["error"]
    assert row["valid_fraction_pos"] is None and row["fingers.0.length"] == -1.0


# ----------------------------------------------------------------------------
# the runner


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Any, Path]:
    """The spec's sweep on a local cluster of 2 workers, batch 1."""
    out = tmp_path_factory.mktemp("sweep") / "out"
    spec = spec_of()
    return spec, run_sweep(spec, out, workers=2, batch=1), out


def test_sweep_equals_library_runs(local_sweep: tuple[Any, Any, Path]) -> None:
    spec, run, out = local_sweep
    assert run.designs == 6 and run.computed == 6 and run.invalid == 2 and run.workers == 2
    table = pq.read_table(out / "results.parquet")
    assert table.num_rows == 6 and table.column("design").to_pylist() == list(range(6))
    settings = settings_of(spec)
    for row, d in zip(table.to_pylist(), expand_designs(spec), strict=True):
        assert row["design_key"] == d.key
        assert row["palm.to"] == d.values["palm.to"]
        if not d.ok:
            assert row["status"] == "error" and row["error"] == d.error
            continue
        assert row["status"] == "ok" and row["error"] is None and row["seconds"] > 0
        scene = scene_from_toml(str(d.scene_toml))
        maps = compute_maps(scene, grid=41, workers=1, backend=settings["backend"])
        want = map_measures(maps)
        want.update(plan_measures(scene, maps, spec.start, spec.goal, backend=settings["backend"]))
        for k, v in want.items():
            assert row[k] == v, k  # identical numbers
        assert row["best_mu"] is not None and 0 < row["best_mu"] < 1
        assert row["formations_valid"] is None


def test_rerun_skips_everything_and_changed_spec_is_refused(
    local_sweep: tuple[Any, Any, Path],
) -> None:
    spec, run, out = local_sweep
    again = run_sweep(spec, out, workers=1)
    assert again.computed == 0 and again.skipped == 6 and again.workers == 0
    assert rows_by_key(again.table) == rows_by_key(run.table)
    other = spec_of(SPEC.replace("grid = 41", "grid = 43"))
    with pytest.raises(SweepError, match="holds the sweep of another spec"):
        run_sweep(other, out)
    (out.parent / "foreign").mkdir()
    (out.parent / "foreign" / "x.txt").write_text("x")
    with pytest.raises(SweepError, match="not empty and not a sweep folder"):
        run_sweep(spec, out.parent / "foreign")


def test_external_scheduler_gives_identical_numbers(
    local_sweep: tuple[Any, Any, Path], tmp_path: Path
) -> None:
    spec, run, _ = local_sweep
    port = free_port()
    addr = f"tcp://127.0.0.1:{port}"
    dask = str(Path(sys.executable).parent / "dask")
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    procs = [
        subprocess.Popen(
            [
                dask,
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                str(port),
                "--dashboard-address",
                ":0",
                "--no-show",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
        )
    ]
    try:
        procs.append(
            subprocess.Popen(
                [dask, "worker", addr, "--nthreads", "1", "--nworkers", "1", "--no-dashboard"],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                env=env,
            )
        )
        from distributed import Client

        with Client(addr, timeout="30s") as c:
            c.wait_for_workers(1, timeout=60)
        ext = run_sweep(spec, tmp_path / "ext", scheduler=addr, batch=2)
        assert ext.workers == 1 and ext.computed == 6
        assert rows_by_key(ext.table) == rows_by_key(run.table)
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_unreachable_scheduler_is_one_line(tmp_path: Path) -> None:
    spec = spec_of('grid = 21\n[vary]\n"fingers.0.length" = [6.0]\n')
    with pytest.raises(SweepError, match=r"--scheduler tcp://127\.0\.0\.1:\d+: cannot connect"):
        run_sweep(spec, tmp_path / "o", scheduler=f"tcp://127.0.0.1:{free_port()}")


# ----------------------------------------------------------------------------
# the command line: kill and resume


def test_cli_killed_sweep_resumes_every_row_once(tmp_path: Path) -> None:
    spec_file = tmp_path / "spec.toml"
    spec_file.write_text(
        "grid = 41\n[vary]\n"
        '"fingers.0.length" = {from = 5.0, to = 7.0, num = 4}\n'
        '"fingers.1.length" = {from = 5.5, to = 6.5, num = 3}\n'
    )
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "dexplan.cli",
        "sweep",
        str(spec_file),
        "--out",
        str(out),
        "--workers",
        "1",
        "--batch",
        "1",
        "--quiet",
        "--no-figures",
    ]
    env = {**os.environ, "DEXPLAN_TRACEBACK": "1"}
    p = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True, env=env
    )
    try:
        deadline = time.monotonic() + 120
        while not list((out / "parts").glob("part-*.parquet")):
            assert p.poll() is None, p.communicate()
            assert time.monotonic() < deadline, "no part file within 120 s"
            time.sleep(0.05)
        p.send_signal(signal.SIGKILL)  # the sweep command itself
        p.wait(timeout=10)
    finally:
        with contextlib.suppress(ProcessLookupError):  # its orphaned local cluster
            os.killpg(p.pid, signal.SIGKILL)
    n_before = len(list((out / "parts").glob("part-*.parquet")))
    assert 1 <= n_before < 12
    assert not (out / "results.parquet").exists()
    done = subprocess.run(
        [*cmd[:-2], "--no-figures"], capture_output=True, text=True, env=env, timeout=300
    )
    assert done.returncode == 0, done.stderr
    assert f"{12 - n_before} computed now, {n_before} already in" in done.stdout
    table = pq.read_table(out / "results.parquet")
    keys = table.column("design_key").to_pylist()
    assert sorted(table.column("design").to_pylist()) == list(range(12))
    assert len(set(keys)) == 12 == len(keys)
    assert set(table.column("status").to_pylist()) == {"ok"}
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["spec_sha256"] and meta["designs"] == 12
    # the same rows once more: nothing computed, nothing changed
    again = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert again.returncode == 0 and "0 computed now, 12 already in" in again.stdout


def test_cli_bad_spec_and_changed_spec(tmp_path: Path) -> None:
    from dexplan.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text('[vary]\n"fingers.0.lenght" = [5.0]\n')
    r = subprocess.run(
        [sys.executable, "-m", "dexplan.cli", "sweep", str(bad), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2
    line = r.stderr.strip()
    assert "\n" not in line and "vary key 'fingers.0.lenght': no such key" in line
    # a sweep of invalid designs only runs without a cluster: then change the spec
    s = tmp_path / "s.toml"
    s.write_text('grid = 21\n[vary]\n"fingers.0.length" = [-1.0]\n')
    assert main(["sweep", str(s), "--out", str(tmp_path / "o2"), "-q", "--no-figures"]) == 0
    s.write_text('grid = 21\n[vary]\n"fingers.0.length" = [-2.0]\n')
    assert main(["sweep", str(s), "--out", str(tmp_path / "o2"), "-q"]) == 2


def test_figures(local_sweep: tuple[Any, Any, Path], tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    from dexplan.cli.sweep_cmd import write_figures

    spec, run, _ = local_sweep
    written = write_figures(spec, run.table.to_pylist(), tmp_path, "best_mu")
    assert written == ["measures.png", "best_designs.png"]
    assert all((tmp_path / f).stat().st_size > 1000 for f in written)
    assert math.isfinite(run.seconds)
