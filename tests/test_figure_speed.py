"""The figures written by worker processes (dexplan.cli._figures): the same files as one
after another, errors as one line with nothing left behind, signals as without workers.

Nothing here is timed (the speed is measured in bench/); these are the promises that let
the figures be written in parallel at all.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import pytest

from dexplan._io import MANIFEST_NAME
from dexplan.cli import _figures, main
from dexplan.cli._figures import FigureBatch, FigureJob, figure_workers, write_figures
from dexplan.cli.plan import plan_output_names, write_plan_outputs
from dexplan.errors import ConfigurationError, OutputError
from dexplan.maps import MapSet, compute_maps
from dexplan.model import Scene
from dexplan.planning import Plan, plan_paths

GRID = 41
PLAN = ["plan", "--start", "105", "75", "--goal", "130", "110", "--grid", str(GRID)]

linux_only = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="worker processes are forked on Linux only"
)


@pytest.fixture(scope="module")
def small(scene: Scene) -> tuple[MapSet, dict[str, Plan]]:
    maps = compute_maps(scene, grid=GRID)
    paths = plan_paths(
        scene, maps, start_deg=(105.0, 75.0), goal_deg=(130.0, 110.0), objectives=["mu", "length"]
    )
    return maps, paths


def _digests(folder: Path) -> dict[str, str]:
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.iterdir())
        if p.is_file()
    }


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}."))


# ----------------------------------------------------------------------------
# the same files
# ----------------------------------------------------------------------------


@linux_only
def test_parallel_and_serial_write_the_same_bytes(
    scene: Scene, small: tuple[MapSet, dict[str, Plan]], tmp_path: Path
) -> None:
    maps, paths = small
    written = {}
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        out.mkdir()
        _, names = write_plan_outputs(
            scene,
            maps,
            paths,
            out,
            primary="mu",
            figure_objectives=["mu", "length"],
            speed=10.0,
            comparison=True,
            workers=workers,
        )
        assert names == plan_output_names(scene, ["mu", "length"], primary="mu", comparison=True)
        assert sorted(names) == sorted(p.name for p in out.iterdir())  # nothing else, no temp
        written[workers] = _digests(out)
    assert written[1] == written[2]
    assert sum(n.endswith(".png") for n in written[1]) == 12


@linux_only
def test_the_cli_writes_the_same_figures_with_and_without_workers(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    sets = {}
    for workers in ("1", "2"):
        monkeypatch.setenv(_figures.WORKERS_ENV, workers)
        out = tmp_path / f"p{workers}"
        assert main([*PLAN, "--objective", "mu", "--out", str(out), "-q"]) == 0
        sets[workers] = {k: v for k, v in _digests(out).items() if k.endswith((".png", ".csv"))}
    capsys.readouterr()
    assert sets["1"] == sets["2"] and len(sets["1"]) == 12  # 11 figures and the CSV


def test_jobs_come_back_in_their_order_whatever_their_cost(tmp_path: Path) -> None:
    jobs = [
        FigureJob(f"f{i}.txt", lambda p, i=i: p.write_text(str(i)), cost=float(i % 3))
        for i in range(7)
    ]
    assert write_figures(jobs, tmp_path, workers=3) == [f"f{i}.txt" for i in range(7)]
    assert [(tmp_path / f"f{i}.txt").read_text() for i in range(7)] == [str(i) for i in range(7)]


def test_a_job_may_write_files_beside_its_own(tmp_path: Path) -> None:
    def both(p: Path) -> None:
        p.write_text("gif")
        p.with_name("b.mp4").write_text("mp4")

    jobs = [FigureJob("b.gif", both, also=("b.mp4",)), FigureJob("a.txt", lambda p: p.touch())]
    assert write_figures(jobs, tmp_path, workers=2) == ["b.gif", "b.mp4", "a.txt"]
    with pytest.raises(ConfigurationError, match=r"both write 'b\.mp4'"):
        FigureBatch(tmp_path, [*jobs, FigureJob("b.mp4", lambda p: None)])


def test_the_number_of_workers(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(_figures.WORKERS_ENV, raising=False)
    assert figure_workers(1, 10) == 1
    assert figure_workers(None, 1) == 1  # never more workers than jobs
    assert 1 <= figure_workers(None, 100) <= _figures.MAX_WORKERS
    monkeypatch.setenv(_figures.WORKERS_ENV, "3")
    assert figure_workers(None, 100) == (3 if sys.platform.startswith("linux") else 1)
    for bad in ("0", "two", "-1"):
        monkeypatch.setenv(_figures.WORKERS_ENV, bad)
        with pytest.raises(ConfigurationError, match=_figures.WORKERS_ENV):
            figure_workers(None, 5)
    with pytest.raises(ConfigurationError, match="workers"):
        figure_workers(0, 5)


# ----------------------------------------------------------------------------
# errors: the same exception, one line, nothing left
# ----------------------------------------------------------------------------


def _fail(p: Path) -> None:
    raise ConfigurationError(f"cannot draw {p.name}: no valid cells on sheet -")


@pytest.mark.parametrize("workers", [1, 2])
def test_a_failing_figure_is_its_own_one_line_error_and_leaves_nothing(
    tmp_path: Path, workers: int
) -> None:
    jobs = [
        FigureJob("a.txt", lambda p: p.write_text("a"), cost=5.0),  # done before the failure
        FigureJob("b.png", _fail),
        FigureJob("c.txt", lambda p: p.write_text("c")),
    ]
    with pytest.raises(ConfigurationError) as info:
        write_figures(jobs, tmp_path, workers=workers)
    assert str(info.value) == "cannot draw b.png: no valid cells on sheet -"
    assert "\n" not in str(info.value)
    assert list(tmp_path.iterdir()) == []
    if workers > 1 and sys.platform.startswith("linux"):  # the worker's traceback comes along
        assert "_fail" in str(info.value.__cause__)


@linux_only
def test_an_exception_that_cannot_travel_becomes_a_runtime_error(tmp_path: Path) -> None:
    class Local(Exception):  # a local class does not pickle
        pass

    def fail(p: Path) -> None:
        raise Local("the local reason")

    with pytest.raises(RuntimeError, match=r"^Local: the local reason$"):
        write_figures([FigureJob("x.png", fail), FigureJob("y.txt", lambda p: p.touch())], tmp_path)
    assert list(tmp_path.iterdir()) == []


@linux_only
def test_a_worker_that_dies_is_an_error_naming_its_file(tmp_path: Path) -> None:
    parent = os.getpid()

    def die(p: Path) -> None:
        if os.getpid() != parent:  # only ever a worker
            os.kill(os.getpid(), signal.SIGKILL)

    jobs = [FigureJob("a.txt", lambda p: p.touch()), FigureJob("dies.png", die, cost=9.0)]
    with pytest.raises(OutputError, match=r"writing dies\.png was killed by SIGKILL"):
        write_figures(jobs, tmp_path, workers=2)
    assert list(tmp_path.iterdir()) == []


@linux_only
def test_warnings_of_the_workers_are_raised_here_once(tmp_path: Path) -> None:
    def warn(p: Path) -> None:
        warnings.warn("a glyph is missing", UserWarning, stacklevel=1)
        p.touch()

    jobs = [FigureJob(f"{i}.png", warn) for i in range(4)]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        write_figures(jobs, tmp_path, workers=2)
    assert [str(w.message) for w in caught] == ["a glyph is missing"]


def test_a_failing_figure_leaves_the_old_output_folder(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    from dexplan.plotting import plan as pplot

    out = tmp_path / "p"
    assert main([*PLAN, "--out", str(out), "--no-figures", "-q"]) == 0
    before = _digests(out)

    def broken(*args: Any, **kwargs: Any) -> Any:
        raise ConfigurationError("hand strip: no waypoint to draw")

    monkeypatch.setattr(pplot, "plot_hand_strip", broken)  # the workers inherit it
    capsys.readouterr()
    assert main([*PLAN, "--out", str(out), "-q"]) == 2
    out_text, err = capsys.readouterr()
    assert out_text == ""
    assert err.splitlines() == ["dexplan plan: error: hand strip: no waypoint to draw"]
    assert _digests(out) == before and _leftovers(out) == []


# ----------------------------------------------------------------------------
# signals: Ctrl-C and SIGTERM, to a worker, to the main process or to the whole group
# ----------------------------------------------------------------------------


def _dexplan(
    args: list[str], env: dict[str, str] | None = None, **kw: Any
) -> subprocess.Popen[str]:
    full = {k: v for k, v in os.environ.items() if not k.startswith("DEXPLAN_")}
    full.update(env or {})
    # SIGINT as in a terminal: a job started in the background of a non-interactive shell
    # (CI) inherits SIGINT ignored, and Python then installs no KeyboardInterrupt for it
    code = (
        "import signal, sys, dexplan.cli; signal.signal(signal.SIGINT, signal.default_int_handler);"
        " sys.exit(dexplan.cli.main(sys.argv[1:]))"
    )
    return subprocess.Popen(
        [sys.executable, "-c", code, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=full,
        **kw,
    )


@pytest.fixture(scope="module")
def old_plan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete set of ``dexplan plan --no-figures``, copied into each test's folder."""
    out = tmp_path_factory.mktemp("old") / "p"
    p = _dexplan([*PLAN, "--no-figures", "-q", "--out", str(out)])
    _, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    return out


@pytest.mark.parametrize(
    ("sig", "workers", "rc", "word"),
    [
        ("SIGINT", "2", 130, "interrupted"),  # the hook signals the worker writing the file
        ("SIGTERM", "2", 143, "terminated"),
        ("SIGINT", "1", 130, "interrupted"),  # without workers: the main process itself
    ],
)
def test_a_signal_while_figures_are_written_leaves_the_old_set(
    old_plan: Path, tmp_path: Path, sig: str, workers: str, rc: int, word: str
) -> None:
    out = tmp_path / "p"
    shutil.copytree(old_plan, out)
    before = _digests(out)
    env = {"DEXPLAN_KILL_AT": f"write:paths_mu_max.png:{sig}", _figures.WORKERS_ENV: workers}
    p = _dexplan([*PLAN, "-q", "--out", str(out)], env)
    _, err = p.communicate(timeout=300)
    assert p.returncode == rc, err
    assert err.splitlines() == [f"dexplan plan: {word}"]  # one line, no traceback
    assert _digests(out) == before and _leftovers(out) == []


@linux_only
def test_ctrl_c_to_the_process_group_stops_every_worker(old_plan: Path, tmp_path: Path) -> None:
    out = tmp_path / "p"
    shutil.copytree(old_plan, out)
    before = _digests(out)
    p = _dexplan(
        [*PLAN, "-q", "--out", str(out)], {_figures.WORKERS_ENV: "2"}, start_new_session=True
    )
    # wait until the workers have written a first figure into the staging folder
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and p.poll() is None:
        staging = [d for d in tmp_path.iterdir() if d.name.startswith(".p.dexplan-new-")]
        if staging and any(
            f.suffix == ".png" and not f.name.startswith(".") for f in staging[0].iterdir()
        ):
            break
        time.sleep(0.01)
    assert p.poll() is None, "the run ended before any figure was written"
    os.killpg(p.pid, signal.SIGINT)  # what a terminal's Ctrl-C does
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert err.splitlines() == ["dexplan plan: interrupted"]
    assert _digests(out) == before and _leftovers(out) == []
    with pytest.raises(ProcessLookupError):  # no worker outlives the run
        os.killpg(p.pid, 0)
    assert MANIFEST_NAME in before
