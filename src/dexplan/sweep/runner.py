"""Run a sweep on Dask: one task per batch of designs, one part file per finished batch.

:func:`run_sweep` starts a :class:`distributed.LocalCluster` of worker processes (one
thread each) on this machine, or connects to a running scheduler (``tcp://host:port``),
sends every design not yet in the folder, writes each batch's rows as it finishes, and
combines them into ``results.parquet``. A design's scene is sent as its canonical TOML
and read again on the worker, so a worker needs dexplan installed, nothing else.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dexplan.sweep.designs import Design, expand_designs
from dexplan.sweep.measures import Settings, default_backend, measure_batch
from dexplan.sweep.spec import SweepError, SweepSpec
from dexplan.sweep.store import SweepStore

__all__ = [
    "DEFAULT_BATCH",
    "SweepRun",
    "noop_task",
    "overhead_per_task_ms",
    "run_serial",
    "run_sweep",
    "settings_of",
    "unique_designs",
]

#: Designs per task by default. Measured (bench/sweep.py, two local workers): a task's
#: round trip costs about 2-5 ms of Dask overhead against 0.15-0.2 s for a design's maps
#: at grid 101 and about 1 s with plans, so a batch of 2 already keeps the overhead
#: below 2 % while a killed sweep loses at most 2 designs per worker.
DEFAULT_BATCH = 2


@dataclass(frozen=True)
class SweepRun:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    table : pyarrow.Table
        Every row of the folder's ``results.parquet``.
    designs : int
        Distinct designs of the spec.
    computed, skipped, invalid : int
        Designs measured in this run, found already in the folder, and refused by the
        scene reader (their error rows; counted in ``computed`` when written now).
    duplicates : int
        Designs of the spec whose scene equals an earlier design's (measured once).
    seconds : float
    workers : int
    batch : int
    dashboard : str or None
    """

    table: Any
    designs: int
    computed: int
    skipped: int
    invalid: int
    duplicates: int
    seconds: float
    workers: int
    batch: int
    dashboard: str | None


def settings_of(spec: SweepSpec) -> Settings:
    """The measure settings a worker gets."""
    return {
        "grid": spec.grid,
        "start": None if spec.start is None else list(spec.start),
        "goal": None if spec.goal is None else list(spec.goal),
        "formations": spec.formations,
        "workers": 1,
        "backend": default_backend(),
    }


def unique_designs(spec: SweepSpec) -> tuple[list[Design], int]:
    """The spec's designs, each scene once (the first design of equal ones), and how many
    were left out as duplicates."""
    seen: set[str] = set()
    out = []
    for d in expand_designs(spec):
        if d.key not in seen:
            seen.add(d.key)
            out.append(d)
    return out, spec.n_designs - len(out)


def noop_task(x: Any = None) -> Any:
    """A task that does nothing (measures Dask's per-task overhead)."""
    return x


def _batches(items: Sequence[Design], size: int) -> list[list[Design]]:
    return [list(items[i : i + size]) for i in range(0, len(items), size)]


def _dashboard(client: Any) -> str | None:
    try:
        services = client.scheduler_info().get("services", {})
        if "dashboard" not in services:
            return None
        return str(client.dashboard_link)
    except Exception:  # no dashboard (bokeh missing): nothing to show
        return None


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    batch: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    on_dashboard: Callable[[str], None] | None = None,
    client: Any = None,
) -> SweepRun:
    """Run (or resume) the sweep of ``spec`` into the folder ``out``.

    Parameters
    ----------
    spec : SweepSpec
    out : path
        The sweep's folder (created; if it holds this spec's sweep, finished designs are
        skipped; another spec's is refused).
    scheduler : str, optional
        A running Dask scheduler's address (``tcp://host:port``). Default: a local
        cluster of ``workers`` processes, one thread each, started and stopped here.
    workers : int, optional
        Local worker processes (default: the number of cores).
    batch : int, optional
        Designs per task (default :data:`DEFAULT_BATCH`).
    progress : callable(done, total), optional
        Designs finished (skipped ones included) out of all distinct designs.
    on_dashboard : callable(address), optional
        Called with the Dask dashboard's address when one is up.
    client : distributed.Client, optional
        Use this client (the caller owns it) instead of ``scheduler`` / a local cluster.

    Raises
    ------
    SweepError
        A folder of another spec or not a sweep's, a bad ``workers`` / ``batch``, a
        scheduler that cannot be reached.
    """
    if workers is not None and workers < 1:
        raise SweepError(f"--workers must be at least 1, got {workers}")
    if batch is not None and batch < 1:
        raise SweepError(f"--batch must be at least 1, got {batch}")
    size = DEFAULT_BATCH if batch is None else int(batch)
    t0 = time.perf_counter()
    designs, duplicates = unique_designs(spec)
    store = SweepStore(out, spec)
    with store.locked():
        store.open()
        done = store.done_keys()
        todo = [d for d in designs if d.key not in done]
        invalid = [d for d in todo if not d.ok]
        valid = [d for d in todo if d.ok]
        n_done = len(designs) - len(todo)
        if progress is not None:
            progress(n_done, len(designs))
        if invalid:
            store.write_part([store.row(d, None) for d in invalid])
            n_done += len(invalid)
            if progress is not None:
                progress(n_done, len(designs))
        n_workers = 0
        dashboard = None
        if valid:
            n_workers, dashboard = _compute(
                store,
                valid,
                settings_of(spec),
                size,
                scheduler=scheduler,
                workers=workers,
                client=client,
                on_batch=lambda n: progress(n_done + n, len(designs)) if progress else None,
                on_dashboard=on_dashboard,
            )
        table = store.combine()
    n_invalid = sum(1 for d in designs if not d.ok)
    return SweepRun(
        table=table,
        designs=len(designs),
        computed=len(todo),
        skipped=len(designs) - len(todo),
        invalid=n_invalid,
        duplicates=duplicates,
        seconds=time.perf_counter() - t0,
        workers=n_workers,
        batch=size,
        dashboard=dashboard,
    )


def _compute(
    store: SweepStore,
    designs: Sequence[Design],
    settings: Settings,
    size: int,
    *,
    scheduler: str | None,
    workers: int | None,
    client: Any,
    on_batch: Callable[[int], Any],
    on_dashboard: Callable[[str], None] | None,
) -> tuple[int, str | None]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise SweepError(
            "dexplan sweep needs dask.distributed and pyarrow: pip install 'dexplan[sweep]'"
        ) from None
    own: list[Any] = []
    try:
        if client is None:
            if scheduler is not None:
                try:
                    client = Client(scheduler, timeout="10s")
                except (OSError, TimeoutError) as exc:
                    raise SweepError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
                own.append(client)
            else:
                n = workers or os.cpu_count() or 1
                cluster = LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=":0",
                    silence_logs=logging.ERROR,
                    # one core per worker: numba's parallel kernels too (the planner's)
                    env={"NUMBA_NUM_THREADS": "1"},
                )
                own.append(cluster)
                client = Client(cluster)
                own.insert(0, client)
        n_workers = len(client.scheduler_info().get("workers", {}))
        dashboard = _dashboard(client)
        if dashboard and on_dashboard is not None:
            on_dashboard(dashboard)
        by_key = {d.key: d for d in designs}
        futures = [
            client.submit(measure_batch, [(d.key, d.scene_toml) for d in b], settings, pure=False)
            for b in _batches(designs, size)
        ]
        finished = 0
        for fut in as_completed(futures):
            rows = fut.result()
            store.write_part([store.row(by_key[r["key"]], r) for r in rows])
            finished += len(rows)
            fut.release()
            on_batch(finished)
        return n_workers, dashboard
    finally:
        for thing in own:
            thing.close()


def run_serial(spec: SweepSpec, designs: Sequence[Design] | None = None) -> list[dict[str, Any]]:
    """Measure the valid designs in this process, one after another (no Dask, no folder):
    the plain loop the benchmark compares against. Rows as :func:`measure_batch` gives."""
    ds = unique_designs(spec)[0] if designs is None else list(designs)
    settings = settings_of(spec)
    return measure_batch([(d.key, str(d.scene_toml)) for d in ds if d.ok], settings)


def overhead_per_task_ms(client: Any, n: int = 200) -> float:
    """The mean wall time of ``n`` no-op tasks submitted at once, in ms."""
    from distributed import wait

    futs = client.map(noop_task, range(n), pure=False)
    wait(futs)  # warm up
    t = time.perf_counter()
    futs = client.map(noop_task, range(n, 2 * n), pure=False)
    wait(futs)
    return 1000.0 * (time.perf_counter() - t) / n
