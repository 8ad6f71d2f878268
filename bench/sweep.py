"""Design sweeps: designs per minute on two local Dask workers against a plain serial loop,
and Dask's per-task overhead.

    python bench/sweep.py [--designs 24] [--grids 101 201] [--batch 2] [--plans]

Per grid: the same designs (the default scene with finger1's and finger2's lengths
varied) measured by ``run_serial`` in this process and by ``run_sweep`` on a LocalCluster
of 2 worker processes (1 thread each). Both are warmed first (numba kernels loaded in
every process), so the numbers are the steady state; the cluster's start-up is reported
apart. The overhead per design is (wall time on Dask x workers - serial time) / designs;
the per-task overhead is the mean round trip of no-op tasks.
"""

from __future__ import annotations

import argparse
import logging
import tempfile
import time
import tomllib
from pathlib import Path


def spec_text(grid: int, n: int, plans: bool, offset: float = 0.0) -> str:
    side = max(round(n**0.5), 1)
    other = max(n // side, 1)
    se = "start = [105.0, 75.0]\ngoal = [130.0, 110.0]\n" if plans else ""
    return (
        f"grid = {grid}\n{se}[vary]\n"
        f'"fingers.0.length" = {{from = {5.0 + offset}, to = {7.0 + offset}, num = {side}}}\n'
        f'"fingers.1.length" = {{from = 5.5, to = 6.5, num = {other}}}\n'
    )


def main() -> None:
    from distributed import Client, LocalCluster

    from dexplan.sweep import parse_spec
    from dexplan.sweep.runner import overhead_per_task_ms, run_serial, run_sweep

    ap = argparse.ArgumentParser()
    ap.add_argument("--designs", type=int, default=24)
    ap.add_argument("--grids", type=int, nargs="+", default=[101, 201])
    ap.add_argument("--batch", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--plans", action="store_true", help="with start and goal (plan measures)")
    a = ap.parse_args()
    t = time.perf_counter()
    cluster = LocalCluster(
        n_workers=a.workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",
        silence_logs=logging.ERROR,
        env={"NUMBA_NUM_THREADS": "1"},
    )
    client = Client(cluster)
    print(f"cluster of {a.workers} workers up in {time.perf_counter() - t:.1f} s")
    print(f"per-task overhead (no-op tasks): {overhead_per_task_ms(client):.2f} ms")
    with tempfile.TemporaryDirectory() as tmp:
        for grid in a.grids:
            warm = parse_spec(tomllib.loads(spec_text(grid, a.workers * 2, a.plans, 0.01)))
            run_serial(warm)
            run_sweep(warm, Path(tmp) / f"warm{grid}", client=client, batch=1)
            spec = parse_spec(tomllib.loads(spec_text(grid, a.designs, a.plans)))
            n = spec.n_designs
            t = time.perf_counter()
            serial = run_serial(spec)
            ts = time.perf_counter() - t
            t = time.perf_counter()
            run = run_sweep(spec, Path(tmp) / f"g{grid}", client=client, batch=a.batch)
            td = time.perf_counter() - t
            assert run.computed == n and len(serial) == n
            over = (td * a.workers - ts) / n * 1000
            print(
                f"grid {grid}, {n} designs{' with plans' if a.plans else ''}: serial "
                f"{60 * n / ts:.0f} designs/min ({ts / n:.3f} s each); Dask {a.workers} workers "
                f"batch {a.batch}: {60 * n / td:.0f} designs/min ({td:.1f} s, speed-up "
                f"{ts / td:.2f}x); Dask overhead {over:.0f} ms per design-worker "
                f"(1000 designs: {1000 / (60 * n / td):.1f} min)"
            )
    client.close()
    cluster.close()


if __name__ == "__main__":
    main()
