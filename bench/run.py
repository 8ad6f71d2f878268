"""dexplan's benchmark suite (``make bench``; never part of ``make test``).

Measures, in one run, on the default scene:

* the per-point baseline of ``bench/baseline.py`` (60 x 60 grid): cost per point;
* the full map set (every quantity of the map command, both sheets) at 256^2 ... 2048^2,
  each size in a fresh process: cost per point with 1 and 2 worker threads, the speedup,
  the ratio to the baseline, peak resident memory, the scaling exponent of time against
  points; the NumPy reference path at 512^2 for comparison;
* a 4096^2 map set (float32 storage, the "auto" choice there): peak memory of
  ``compute_maps`` and of the whole ``dexplan map --grid 4096 --no-figures`` process;
* the kernel against the cost of its arithmetic (instrumented operation count x measured
  unit costs, bench/flops.py);
* planning time per objective at 256^2, 512^2, 1024^2 (if dexplan.planning exists);
* CLI latency: ``dexplan point --json`` and ``dexplan --help``, whole process;
* ``dexplan map --grid 1024 --no-figures --quiet`` end to end per point, start-up
  (``--grid 8``) taken off, and where its time goes;
* maps.npz: write time and size, np.savez against np.savez_compressed, float64 and float32;
* the contact-mode map at 401^2, both sheets (bench/modes.py): compiled on 1 and 2 threads
  against the NumPy closed forms, and the exact per-point reference.
* the mu-space at one configuration (``mu_space`` at (105, 75) deg, direction (1, 1)):
  median time, and of ``mu_slices`` (the figures' slices).

Every figure is the median of several runs; ratios are computed within this run. Prints a
table and writes bench/results/bench.json. ``--quick`` makes fewer runs.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
MAP_SIZES = (256, 512, 1024, 2048)
PLAN_SIZES = (256, 512, 1024)
BIG = 4096
START_DEG, GOAL_DEG = (105.0, 75.0), (130.0, 110.0)


# ----------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------


def _median(xs: Sequence[float]) -> float:
    return float(np.median(np.asarray(xs, dtype=float)))


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KB on Linux


def _dexplan_cmd() -> list[str]:
    exe = Path(sys.executable).with_name("dexplan")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "dexplan.cli"]


def run_measured(cmd: Sequence[str], *, timeout: float = 3600.0) -> dict[str, Any]:
    """Run a command; wall time, exit code and the peak RSS of that process (wait4)."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        p = subprocess.Popen(list(cmd), stdout=out, stderr=err)
        deadline = t0 + timeout
        while True:
            pid, status, ru = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() > deadline:
                p.kill()
                pid, status, ru = os.wait4(p.pid, 0)
                break
            time.sleep(0.002)
        wall = time.perf_counter() - t0
        p.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        return {
            "wall_s": wall,
            "rc": p.returncode,
            "max_rss_mb": ru.ru_maxrss / 1024.0,
            "stdout": out.read().decode(errors="replace"),
            "stderr": err.read().decode(errors="replace"),
        }


def child(mode: str, **kw: Any) -> dict[str, Any]:
    """Run ``bench/run.py --child MODE`` in a fresh process; its JSON result."""
    args = [sys.executable, str(Path(__file__).resolve()), "--child", mode]
    for k, v in kw.items():
        args += [f"--{k.replace('_', '-')}", str(v)]
    r = run_measured(args)
    if r["rc"] != 0:
        raise RuntimeError(f"child {mode} {kw} failed:\n{r['stderr'][-3000:]}")
    doc: dict[str, Any] = json.loads(r["stdout"].strip().splitlines()[-1])
    doc["process_max_rss_mb"] = r["max_rss_mb"]
    return doc


# ----------------------------------------------------------------------------
# child processes
# ----------------------------------------------------------------------------


def child_maps(grid: int, repeats: int, workers: str, backend: str) -> dict[str, Any]:
    """Map set timings at one size, workers interleaved; peak RSS of this process."""
    from dexplan.maps import compute_maps
    from dexplan.model import default_scene

    scene = default_scene()
    t0 = time.perf_counter()
    if backend != "numpy":  # import numba, load the cached kernel (both storage dtypes)
        for dt in ("float64", "float32"):
            compute_maps(scene, grid=8, backend="compiled", dtype=dt)
    load_s = time.perf_counter() - t0
    rss_before = _peak_rss_mb()
    wlist = [int(w) for w in workers.split(",")]
    times: dict[int, list[float]] = {w: [] for w in wlist}
    cold = None
    for _ in range(repeats):
        for w in wlist:
            t = time.perf_counter()
            ms = compute_maps(scene, grid=grid, backend=backend, workers=w)
            dt = time.perf_counter() - t
            if cold is None:
                cold = dt
            times[w].append(dt)
            dtype = str(ms.sheets["+"].mu_max.dtype)
            del ms
    return {
        "grid": grid,
        "points": grid * grid,
        "backend": backend,
        "dtype": dtype,
        "kernel_load_s": load_s,
        "first_run_s": cold,
        "runs_s": {str(w): v for w, v in times.items()},
        "median_s": {str(w): _median(v) for w, v in times.items()},
        "rss_before_mb": rss_before,
        "peak_rss_mb": _peak_rss_mb(),
    }


def child_kernel(grid: int, repeats: int) -> dict[str, Any]:
    """The compiled kernel alone on one core: fresh output arrays (page faults included)
    and outputs written a second time (pure compute)."""
    from dexplan.engine import _kernel
    from dexplan.mechanics import DEFAULT_TOLERANCES, as_friction, unit_joint_velocity
    from dexplan.model import default_scene

    scene = default_scene()
    a = scene.window
    t1 = np.radians(np.linspace(a.theta1[0], a.theta1[1], grid))
    t2 = np.radians(np.linspace(a.theta2[0], a.theta2[1], grid))
    trig = (np.cos(t1), np.sin(t1), np.cos(t2), np.sin(t2), unit_joint_velocity(scene, None))
    packed = _kernel.pack_scene(scene, friction=as_friction(0.0, 3), tol=DEFAULT_TOLERANCES)
    n = grid * grid
    shapes = {
        "label": ((2, n), np.int8),
        "pose": ((2, n, 3), np.float64),
        "det_wn": ((2, n), np.float64),
        "frictionless_normal_forces": ((2, n, 3), np.float64),
        "normal_forces": ((2, n, 3), np.float64),
        "tangential_forces": ((2, n, 3), np.float64),
        "xi": ((2, n, 3), np.float64),
        "mu_max": ((2, n), np.float64),
        "velocity_margin_deg": ((2, n), np.float64),
        "joint_torques": ((2, n, 2), np.float64),
    }

    def fresh() -> tuple[np.ndarray, ...]:
        return tuple(np.empty(*shapes[f]) for f in _kernel.FIELDS)

    out = fresh()
    _kernel.map_chunk(0, 0, grid, *trig, packed, out)
    cold, warm, warm_cpu = [], [], []
    for _ in range(repeats):
        out = fresh()
        t = time.perf_counter()
        _kernel.map_chunk(0, n, grid, *trig, packed, out)
        cold.append(time.perf_counter() - t)
        t, c = time.perf_counter(), time.thread_time()
        _kernel.map_chunk(0, n, grid, *trig, packed, out)
        warm_cpu.append(time.thread_time() - c)
        warm.append(time.perf_counter() - t)
    return {
        "grid": grid,
        "fresh_outputs_ns_per_point": _median(cold) / n * 1e9,
        "warm_outputs_ns_per_point": _median(warm) / n * 1e9,
        # CPU time of the computing thread: what the arithmetic comparison uses, as it is
        # not inflated by other processes taking the core away (the machine is shared)
        "warm_outputs_cpu_ns_per_point": _median(warm_cpu) / n * 1e9,
        "output_bytes_per_point": sum(
            np.empty(s[0][2:] or (), s[1]).nbytes * 2 for s in shapes.values()
        ),
    }


def child_memtouch(mb: int) -> dict[str, Any]:
    """How fast this process can write memory it has just been given (first touch), and
    the same amount again into memory it already holds."""
    n = mb * 2**20 // 8
    t = time.perf_counter()
    a = np.empty(n)
    a.fill(1.0)
    first = time.perf_counter() - t
    t = time.perf_counter()
    a.fill(2.0)
    again = time.perf_counter() - t
    return {"mb": mb, "first_touch_gb_s": n * 8 / first / 1e9, "rewrite_gb_s": n * 8 / again / 1e9}


def child_plan(sizes: str, repeats: int) -> dict[str, Any]:
    """Planning time per objective and grid size (maps computed first, not timed)."""
    try:
        from dexplan.planning import OBJECTIVES, plan_path
    except ImportError as exc:
        return {"skipped": f"dexplan.planning not available ({exc})"}
    from dexplan.maps import compute_maps
    from dexplan.model import default_scene

    scene = default_scene()
    res: dict[str, Any] = {"start_deg": START_DEG, "goal_deg": GOAL_DEG, "sizes": {}}
    for g in (int(s) for s in sizes.split(",")):
        maps = compute_maps(scene, grid=g)
        row: dict[str, Any] = {}
        for obj in OBJECTIVES:
            ts = []
            try:
                for _ in range(repeats):
                    t = time.perf_counter()
                    plan_path(scene, maps, start_deg=START_DEG, goal_deg=GOAL_DEG, objective=obj)
                    ts.append(time.perf_counter() - t)
                row[obj] = {"median_s": _median(ts), "runs_s": ts}
            except Exception as exc:  # report, do not stop the benchmark
                row[obj] = {"error": f"{type(exc).__name__}: {exc}"}
        res["sizes"][str(g)] = row
        del maps
    return res


def child_npz(grid: int, repeats: int, compressed_repeats: int) -> dict[str, Any]:
    """maps.npz write time and size: savez vs savez_compressed, float64 and float32."""
    from dexplan.maps import compute_maps
    from dexplan.model import default_scene

    scene = default_scene()
    res: dict[str, Any] = {"grid": grid}
    with tempfile.TemporaryDirectory(dir=RESULTS) as tmp:
        for dtype in ("float64", "float32"):
            ms = compute_maps(scene, grid=grid, dtype=dtype)
            for compress, reps in ((False, repeats), (True, compressed_repeats)):
                path = Path(tmp) / f"maps-{dtype}-{compress}.npz"
                ts = []
                for _ in range(reps):
                    t = time.perf_counter()
                    ms.save(path, compress=compress)
                    ts.append(time.perf_counter() - t)
                key = f"{dtype}_{'savez_compressed' if compress else 'savez'}"
                res[key] = {
                    "write_s": _median(ts),
                    "runs_s": ts,
                    "size_mb": path.stat().st_size / 1e6,
                }
                path.unlink()
            del ms
    return res


def child_breakdown(grid: int, repeats: int) -> dict[str, Any]:
    """Where the time of ``dexplan map --no-figures`` goes, step by step, in one process."""
    from dexplan.cli.map_cmd import quantity_ranges
    from dexplan.maps import compute_maps, region_summary
    from dexplan.model import default_scene

    scene = default_scene()
    compute_maps(scene, grid=8, backend="compiled")
    steps: dict[str, list[float]] = {"compute_maps": [], "save": [], "region_summary": []}
    steps["quantity_ranges"] = []
    with tempfile.TemporaryDirectory(dir=RESULTS) as tmp:
        for _ in range(repeats):
            t = time.perf_counter()
            ms = compute_maps(scene, grid=grid)
            steps["compute_maps"].append(time.perf_counter() - t)
            t = time.perf_counter()
            ms.save(Path(tmp) / "maps.npz")
            steps["save"].append(time.perf_counter() - t)
            t = time.perf_counter()
            region_summary(ms)
            steps["region_summary"].append(time.perf_counter() - t)
            t = time.perf_counter()
            quantity_ranges(ms)
            steps["quantity_ranges"].append(time.perf_counter() - t)
            del ms
    return {"grid": grid, "median_s": {k: _median(v) for k, v in steps.items()}}


# ----------------------------------------------------------------------------
# the benchmark
# ----------------------------------------------------------------------------


def machine() -> dict[str, Any]:
    cpu = platform.processor() or platform.machine()
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    mem = None
    with contextlib.suppress(OSError, ValueError, IndexError):
        mem = int(Path("/proc/meminfo").read_text().split()[1]) / 1024**2
    import numpy

    try:
        import numba

        numba_v: str | None = numba.__version__
    except ImportError:
        numba_v = None
    import scipy

    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "memory_gb": mem,
        "os": platform.platform(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "numba": numba_v,
        "hypervisor": "hypervisor" in Path("/proc/cpuinfo").read_text(),
    }


def bench_cli(runs: int) -> dict[str, Any]:
    exe = _dexplan_cmd()
    res = {}
    for name, args in (
        ("point_json", ["point", "--theta", "105", "75", "--json"]),
        ("help", ["--help"]),
    ):
        ts = []
        for _ in range(runs):
            r = run_measured([*exe, *args])
            assert r["rc"] == 0, r["stderr"]
            ts.append(r["wall_s"])
        res[name] = {"median_s": _median(ts), "runs_s": ts}
    return res


def bench_muspace(runs: int) -> dict[str, Any]:
    """``mu_space`` and ``mu_slices`` at the worked example, in this process (warm)."""
    from dexplan.mechanics.muspace import mu_slices, mu_space
    from dexplan.model import default_scene

    scene, theta = default_scene(), np.radians(START_DEG)
    mu_space(scene, theta, [1.0, 1.0], sheet="+")  # warm-up: imports, scipy
    res: dict[str, Any] = {}
    for name, fn in (
        ("mu_space", lambda: mu_space(scene, theta, [1.0, 1.0], sheet="+")),
        ("mu_slices", lambda: mu_slices(scene, theta, [1.0, 1.0], sheet="+")),
    ):
        ts = []
        for _ in range(runs):
            t = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t)
        res[name] = {"median_s": _median(ts), "runs_s": ts}
    res["volume_samples"] = mu_space(scene, theta, [1.0, 1.0], sheet="+").volume_samples
    return res


def bench_end_to_end(runs: int) -> dict[str, Any]:
    exe = _dexplan_cmd()
    res: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(dir=RESULTS) as tmp:
        for g in (8, 512, 1024):
            ts, rss = [], []
            for _ in range(runs):
                out = Path(tmp) / f"map{g}"
                r = run_measured(
                    # the compiled kernel at every size, so that loading it (a fixed
                    # per-process cost) is part of the --grid 8 start-up that is taken off
                    [
                        *exe,
                        "map",
                        "--grid",
                        str(g),
                        "--no-figures",
                        "--quiet",
                        "--backend",
                        "compiled",
                        "--out",
                        str(out),
                    ]
                )
                assert r["rc"] == 0, r["stderr"]
                ts.append(r["wall_s"])
                rss.append(r["max_rss_mb"])
                shutil.rmtree(out)
            res[str(g)] = {"median_s": _median(ts), "runs_s": ts, "max_rss_mb": max(rss)}
    n = 1024 * 1024
    res["us_per_point"] = (res["1024"]["median_s"] - res["8"]["median_s"]) / (n - 64) * 1e6
    res["marginal_us_per_point"] = (
        (res["1024"]["median_s"] - res["512"]["median_s"]) / (n - 512 * 512) * 1e6
    )
    return res


def bench_big() -> dict[str, Any]:
    res: dict[str, Any] = {
        "compute_maps": child("maps", grid=BIG, repeats=1, workers="2", backend="auto")
    }
    with tempfile.TemporaryDirectory(dir=RESULTS) as tmp:
        out = Path(tmp) / "map4096"
        r = run_measured(
            [
                *_dexplan_cmd(),
                "map",
                "--grid",
                str(BIG),
                "--no-figures",
                "--quiet",
                "--out",
                str(out),
            ]
        )
        assert r["rc"] == 0, r["stderr"]
        size = (out / "maps.npz").stat().st_size / 1e6
        res["cli_map"] = {"wall_s": r["wall_s"], "max_rss_mb": r["max_rss_mb"], "npz_mb": size}
    return res


def flops_model(kernel: dict[str, Any]) -> dict[str, Any]:
    sys.path.insert(0, str(HERE))
    import flops

    def run_flops(what: str, env: dict[str, str] | None = None) -> Any:
        r = subprocess.run(
            [sys.executable, str(HERE / "flops.py"), what],
            capture_output=True,
            text=True,
            check=True,
            env={**os.environ, **(env or {})},
        )
        return json.loads(r.stdout.strip().splitlines()[-1])

    counts = run_flops("count")
    simd = run_flops("units")
    scalar = run_flops("units", {"NUMBA_LOOP_VECTORIZE": "0", "NUMBA_SLP_VECTORIZE": "0"})
    per_point = counts["per_point"]
    m_simd = flops.arithmetic_cost_ns(per_point, simd)
    m_scalar = flops.arithmetic_cost_ns(per_point, scalar)
    warm = kernel["warm_outputs_cpu_ns_per_point"]
    fresh = kernel["fresh_outputs_ns_per_point"]
    return {
        "counts": counts,
        "unit_ns_simd": simd,
        "unit_ns_scalar": scalar,
        "arithmetic_ns_simd": m_simd,
        "arithmetic_ns_scalar": m_scalar,
        "kernel": kernel,
        "kernel_over_arithmetic_simd": warm / m_simd["ns_per_point"],
        "kernel_over_arithmetic_scalar": warm / m_scalar["ns_per_point"],
        "kernel_fresh_over_arithmetic_simd": fresh / m_simd["ns_per_point"],
    }


def scaling_exponent(points: Sequence[float], times: Sequence[float]) -> float:
    slope, _ = np.polyfit(np.log(points), np.log(times), 1)
    return float(slope)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer runs (rougher medians)")
    ap.add_argument("--out", default=str(RESULTS / "bench.json"), help="JSON results file")
    ap.add_argument("--skip", default="", help="comma-separated sections to skip")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--grid", type=int, default=1024, help=argparse.SUPPRESS)
    ap.add_argument("--repeats", type=int, default=3, help=argparse.SUPPRESS)
    ap.add_argument("--workers", default="1,2", help=argparse.SUPPRESS)
    ap.add_argument("--backend", default="compiled", help=argparse.SUPPRESS)
    ap.add_argument("--sizes", default="256", help=argparse.SUPPRESS)
    ap.add_argument("--compressed-repeats", type=int, default=1, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    RESULTS.mkdir(parents=True, exist_ok=True)

    if a.child is not None:
        fn: dict[str, Callable[[], dict[str, Any]]] = {
            "maps": lambda: child_maps(a.grid, a.repeats, a.workers, a.backend),
            "kernel": lambda: child_kernel(a.grid, a.repeats),
            "plan": lambda: child_plan(a.sizes, a.repeats),
            "npz": lambda: child_npz(a.grid, a.repeats, a.compressed_repeats),
            "breakdown": lambda: child_breakdown(a.grid, a.repeats),
            "memtouch": lambda: child_memtouch(a.grid),
        }
        print(json.dumps(fn[a.child]()))
        return 0

    skip = set(filter(None, a.skip.split(",")))
    q = a.quick
    reps = 2 if q else 5
    res: dict[str, Any] = {"machine": machine(), "quick": q}
    if res["machine"]["numba"] is None:  # no compiled kernel: measure the NumPy path only
        skip |= {"kernel", "flops"}
        backend = "numpy"
        res["note"] = "numba is not installed: the map set is the NumPy path"
    else:
        backend = "compiled"
    t_all = time.perf_counter()

    def section(name: str, f: Callable[[], Any]) -> None:
        if name in skip:
            return
        t = time.perf_counter()
        print(f"[bench] {name} ...", file=sys.stderr, flush=True)
        res[name] = f()
        print(f"[bench] {name}: {time.perf_counter() - t:.1f} s", file=sys.stderr, flush=True)

    sys.path.insert(0, str(HERE))
    import baseline

    section("baseline", lambda: baseline.run(grid=60, repeats=1 if q else 3))
    section(
        "memory_first_touch",
        lambda: [child("memtouch", grid=320) for _ in range(3)],
    )
    section(
        "maps",
        lambda: {
            str(g): child(
                "maps", grid=g, repeats=max(2, reps - (2 if g >= 2048 else 0)), backend=backend
            )
            for g in MAP_SIZES
        },
    )
    section("numpy_reference", lambda: child("maps", grid=512, repeats=2, backend="numpy"))
    section("kernel", lambda: child("kernel", grid=1024, repeats=reps))
    if "kernel" in res and "flops" not in skip:
        section("flops", lambda: flops_model(res["kernel"]))
    section("big", bench_big)
    section("planning", lambda: child("plan", sizes=",".join(map(str, PLAN_SIZES)), repeats=3))
    import modes as mode_bench

    section("modes", lambda: mode_bench.run(grid=401, repeats=2 if q else 3))
    import cells as cells_bench

    section("cells", lambda: cells_bench.run(grid=401, repeats=2 if q else 3))
    section("muspace", lambda: bench_muspace(3 if q else 7))
    section("cli", lambda: bench_cli(5 if q else 9))
    section("end_to_end", lambda: bench_end_to_end(2 if q else 3))
    section("breakdown", lambda: child("breakdown", grid=1024, repeats=2 if q else 3))
    section("npz", lambda: child("npz", grid=1024, repeats=2 if q else 3, compressed_repeats=1))
    res["total_s"] = time.perf_counter() - t_all
    derive(res)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(res, indent=1) + "\n", encoding="utf-8")
    print(table(res))
    print(f"\nresults: {a.out}")
    return 0


def derive(res: dict[str, Any]) -> None:
    """Ratios and exponents, all from this run's own figures."""
    if "maps" not in res:
        return
    base = res.get("baseline", {}).get("us_per_point")
    rows = {}
    for g, d in res["maps"].items():
        n = d["points"]
        t1, t2 = d["median_s"]["1"], d["median_s"]["2"]
        row = {
            "points": n,
            "us_per_point_1core": t1 / n * 1e6,
            "us_per_point_2cores": t2 / n * 1e6,
            "speedup_1_to_2": t1 / t2,
            "peak_rss_mb": d["peak_rss_mb"],
            "rss_before_mb": d["rss_before_mb"],
        }
        if base:
            row["speedup_vs_baseline"] = base / row["us_per_point_2cores"]
        rows[g] = row
    pts = [r["points"] for r in rows.values()]
    res["derived"] = {
        "maps": rows,
        "scaling_exponent_2cores": scaling_exponent(
            pts, [res["maps"][g]["median_s"]["2"] for g in rows]
        ),
        "scaling_exponent_1core": scaling_exponent(
            pts, [res["maps"][g]["median_s"]["1"] for g in rows]
        ),
    }
    npref = res.get("numpy_reference")
    if npref:
        n = npref["points"]
        res["derived"]["numpy_us_per_point"] = {
            w: t / n * 1e6 for w, t in npref["median_s"].items()
        }
        k = rows.get("512")
        if k:
            res["derived"]["compiled_over_numpy_speedup_2cores"] = (
                npref["median_s"]["2"] / n * 1e6 / k["us_per_point_2cores"]
            )
    e2e = res.get("end_to_end")
    if e2e and base:
        res["derived"]["end_to_end_speedup_vs_baseline"] = base / e2e["us_per_point"]


def table(res: dict[str, Any]) -> str:
    m = res["machine"]
    lines = [
        f"dexplan benchmark - {m['cpu']}, {m['cores']} cores, {m['memory_gb']:.0f} GB, "
        f"Python {m['python']}, NumPy {m['numpy']}, numba {m['numba']}"
        + (" (virtual machine)" if m["hypervisor"] else ""),
        "",
    ]
    mt = res.get("memory_first_touch")
    if mt:
        lines.append(
            "memory: a fresh process writes 320 MB it has just allocated at "
            + ", ".join(f"{r['first_touch_gb_s']:.2f}" for r in mt)
            + " GB/s (again: "
            + ", ".join(f"{r['rewrite_gb_s']:.1f}" for r in mt)
            + " GB/s)"
        )
    b = res.get("baseline")
    if b:
        lines.append(
            f"baseline (Python loop, fsolve, np.roots), {b['grid']}x{b['grid']}: "
            f"{b['us_per_point']:.0f} us/point (label agreement with dexplan "
            f"{100 * b['label_agreement']:.1f} %)"
        )
    d = res.get("derived", {})
    if "maps" in d:
        lines += [
            "",
            "full map set, both sheets (compiled kernel), each size in a fresh process:",
            f"{'grid':>6} {'us/pt 1 core':>13} {'us/pt 2 cores':>14} {'1->2 cores':>11} "
            f"{'x baseline':>11} {'peak RSS MB':>12}",
        ]
        for g, r in d["maps"].items():
            lines.append(
                f"{g + '^2':>6} {r['us_per_point_1core']:>13.3f} {r['us_per_point_2cores']:>14.3f} "
                f"{r['speedup_1_to_2']:>10.2f}x "
                f"{r.get('speedup_vs_baseline', float('nan')):>10.0f}x "
                f"{r['peak_rss_mb']:>12.0f}"
            )
        lines.append(
            f"scaling exponent of time vs points: {d['scaling_exponent_2cores']:.3f} (2 cores), "
            f"{d['scaling_exponent_1core']:.3f} (1 core)"
        )
        if "numpy_us_per_point" in d:
            npp = d["numpy_us_per_point"]
            lines.append(
                f"NumPy reference path at 512^2: {npp['1']:.2f} us/pt (1 core), {npp['2']:.2f} "
                f"us/pt (2 cores); compiled is "
                f"{d.get('compiled_over_numpy_speedup_2cores', 0):.1f}x faster"
            )
    f = res.get("flops")
    if f:
        c = f["arithmetic_ns_scalar"]
        lines += [
            "",
            f"arithmetic per point (instrumented count, default scene, avg over the window): "
            f"{c['flops_per_point']:.0f} flops + {c['libm_calls_per_point']:.1f} libm calls",
            f"  arithmetic cost: {f['arithmetic_ns_scalar']['ns_per_point']:.0f} ns/pt at "
            "scalar rates, "
            f"{f['arithmetic_ns_simd']['ns_per_point']:.0f} ns/pt at SIMD rates (libm scalar)",
            f"  kernel, 1 core: {f['kernel']['warm_outputs_cpu_ns_per_point']:.0f} ns/pt computing "
            f"({f['kernel_over_arithmetic_scalar']:.2f}x scalar, "
            f"{f['kernel_over_arithmetic_simd']:.2f}x SIMD "
            f"arithmetic), {f['kernel']['fresh_outputs_ns_per_point']:.0f} ns/pt into fresh memory",
        ]
    big = res.get("big")
    if big:
        cm, cli = big["compute_maps"], big["cli_map"]
        lines += [
            "",
            f"{BIG}^2 map set ({cm['dtype']}): compute_maps {cm['median_s']['2']:.1f} s, peak RSS "
            f"{cm['peak_rss_mb']:.0f} MB; dexplan map --no-figures {cli['wall_s']:.1f} s, peak RSS "
            f"{cli['max_rss_mb']:.0f} MB, maps.npz {cli['npz_mb']:.0f} MB",
        ]
    p = res.get("planning")
    if p:
        lines.append("")
        if "skipped" in p:
            lines.append(f"planning: skipped ({p['skipped']})")
        else:
            objs = list(next(iter(p["sizes"].values())).keys())
            lines.append("planning time (s), maps given: " + " ".join(f"{o:>8}" for o in objs))
            for g, row in p["sizes"].items():
                cells = [
                    f"{row[o]['median_s']:>8.3f}" if "median_s" in row[o] else f"{'error':>8}"
                    for o in objs
                ]
                lines.append(f"{g + '^2':>30} " + " ".join(cells))
    cli = res.get("cli")
    if cli:
        lines += [
            "",
            "CLI latency (whole process): dexplan point --json "
            f"{cli['point_json']['median_s']:.3f} s, "
            f"dexplan --help {cli['help']['median_s']:.3f} s",
        ]
    e = res.get("end_to_end")
    if e:
        lines.append(
            f"dexplan map --grid 1024 --no-figures: {e['1024']['median_s']:.2f} s "
            f"(--grid 8: {e['8']['median_s']:.2f} s) -> {e['us_per_point']:.3f} us/pt "
            f"(marginal 512->1024: {e['marginal_us_per_point']:.3f} us/pt; "
            f"{d.get('end_to_end_speedup_vs_baseline', float('nan')):.0f}x baseline)"
        )
    br = res.get("breakdown")
    if br:
        lines.append(
            "  in-process steps at 1024^2 (s): "
            + ", ".join(f"{k} {v:.3f}" for k, v in br["median_s"].items())
        )
    z = res.get("npz")
    if z:
        lines += ["", "maps.npz at 1024^2:      write s    size MB"]
        for k in (
            "float64_savez",
            "float64_savez_compressed",
            "float32_savez",
            "float32_savez_compressed",
        ):
            if k in z:
                lines.append(f"  {k:<26} {z[k]['write_s']:>7.2f} {z[k]['size_mb']:>10.1f}")
    ms = res.get("muspace")
    if ms:
        lines.append(
            f"mu-space at (105, 75) deg: mu_space {ms['mu_space']['median_s']:.3f} s "
            f"({ms['volume_samples']} volume samples), mu_slices "
            f"{ms['mu_slices']['median_s']:.3f} s"
        )
    lines.append(f"\ntotal benchmark time {res.get('total_s', math.nan):.0f} s")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
