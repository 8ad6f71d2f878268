"""Writing many figures at once: each in a worker process, or one after another.

A :class:`FigureJob` names one output file and the function that writes it (build a
figure and :func:`~dexplan.plotting.save_figure` it, or write an animation). A
:class:`FigureBatch` writes a list of jobs into one folder:

- on Linux, with more than one worker, in worker processes forked from this one (the
  'fork' start method: the jobs, their maps and plans are inherited, nothing is pickled
  on the way in); each worker takes the next job from a shared queue, builds its figure
  and saves it, and sends back only the outcome;
- otherwise (another platform, one worker, one job, or inside a worker) one after
  another in this process.

Either way the files are the same, byte for byte: each figure is built from the same
data by the same code and saved by the same function.

What a run promises, in both modes:

- An error in a job is raised here as the same exception (its message one line, the
  worker's traceback attached as its ``__cause__``); the other jobs are stopped and the
  files the batch has written are removed, so the folder holds none of them (an output
  folder of :func:`dexplan._io.output_folder` then keeps its old set as a whole).
- Warnings raised in a worker are raised here again (each distinct one once).
- Ctrl-C (SIGINT, to the whole process group or to this process) and SIGTERM reach this
  process as they would without workers: the workers are killed and joined before the
  exception goes on, so nothing writes into the folder afterwards. A signal that reaches
  only a worker is raised in this process too. A worker that dies (killed, out of
  memory) is an error naming the file it was writing; the workers die with this process.

``DEXPLAN_FIGURE_WORKERS=N`` sets the number of workers (1: in this process); the
default is one per available core, at most :data:`MAX_WORKERS` and as many as the
available memory holds (:data:`WORKER_MEMORY` each).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import sys
import traceback
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

from dexplan.errors import ConfigurationError, OutputError

__all__ = [
    "MAX_WORKERS",
    "WORKERS_ENV",
    "WORKER_MEMORY",
    "FigureBatch",
    "FigureJob",
    "figure_job",
    "figure_workers",
    "write_figures",
]

#: The most worker processes used by default (each holds a figure's memory).
MAX_WORKERS = 4
#: Memory a worker may need beyond what it shares with this process (bytes): by default
#: no more workers start than the available memory holds.
WORKER_MEMORY = 400 * 2**20
#: Environment variable that sets the number of workers.
WORKERS_ENV = "DEXPLAN_FIGURE_WORKERS"

#: True in a worker process: a batch started there runs its jobs in place.
_IN_WORKER = False


@dataclass(frozen=True)
class FigureJob:
    """One output file of a batch.

    Attributes
    ----------
    name : str
        The file's name in the batch's folder.
    write : callable
        ``write(path)`` writes the file at ``path`` (atomically, as every dexplan writer),
        and the files ``also`` beside it.
    cost : float
        A rough relative cost: workers take the costliest jobs first.
    also : tuple of str
        Other files the job writes into the folder (``plan.mp4`` beside ``plan.gif``).
    """

    name: str
    write: Callable[[Path], object]
    cost: float = 1.0
    also: tuple[str, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        """Every file the job writes."""
        return (self.name, *self.also)


def figure_job(name: str, make: Callable[[], Any], *, cost: float = 1.0) -> FigureJob:
    """A job that builds a figure with ``make()`` and saves it with
    :func:`dexplan.plotting.save_figure` (its format from the suffix of ``name``)."""

    def write(path: Path) -> object:
        from dexplan.plotting import save_figure

        return save_figure(make(), path)

    return FigureJob(name, write, cost)


def figure_workers(workers: int | None = None, jobs: int | None = None) -> int:
    """The number of worker processes for ``jobs`` jobs: ``workers`` if given, else
    :data:`WORKERS_ENV` if set, else one per available core (at most
    :data:`MAX_WORKERS`, and no more than the available memory holds); never more than
    the jobs, and 1 (this process) where workers cannot be forked (not Linux) or inside
    a worker.

    Raises
    ------
    ConfigurationError
        If ``workers`` or the environment variable is not a whole number >= 1.
    """
    if workers is None:
        env = os.environ.get(WORKERS_ENV, "").strip()
        if env:
            try:
                workers = int(env)
            except ValueError:
                raise ConfigurationError(
                    f"{WORKERS_ENV} must be a whole number >= 1, got {env!r}"
                ) from None
            if workers < 1:
                raise ConfigurationError(f"{WORKERS_ENV} must be a whole number >= 1, got {env!r}")
        else:
            try:
                cores = len(os.sched_getaffinity(0))
            except (AttributeError, OSError):  # not Linux
                cores = os.cpu_count() or 1
            workers = min(cores, MAX_WORKERS, _memory_workers())
    elif isinstance(workers, bool) or int(workers) != workers or workers < 1:
        raise ConfigurationError(f"workers must be a whole number >= 1, got {workers!r}")
    n = int(workers)
    if jobs is not None:
        n = min(n, max(int(jobs), 1))
    if _IN_WORKER or not sys.platform.startswith("linux"):
        return 1
    return max(n, 1)


def _memory_workers() -> int:
    """How many workers the available memory holds (:data:`WORKER_MEMORY` each; Linux's
    MemAvailable), at least 1; :data:`MAX_WORKERS` where it cannot be told."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return max(1, int(line.split()[1]) * 1024 // WORKER_MEMORY)
    except (OSError, ValueError, IndexError):
        pass
    return MAX_WORKERS


def write_figures(
    jobs: Sequence[FigureJob], folder: str | Path, *, workers: int | None = None
) -> list[str]:
    """Write every job into ``folder``; return the file names in the jobs' order
    (:attr:`FigureBatch.names`).

    See :class:`FigureBatch` (this is a batch started and waited for at once).
    """
    with FigureBatch(folder, jobs, workers=workers) as batch:
        return batch.wait()


class _RemoteTraceback(Exception):
    """The traceback of an exception raised in a worker (its ``__cause__``)."""

    def __init__(self, text: str) -> None:
        super().__init__(text)
        self.text = text

    def __str__(self) -> str:
        return self.text


class _WorkerSignal(BaseException):
    """SIGINT or SIGTERM in a worker: it stops and tells the main process."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _raise_in_worker(signum: int, frame: FrameType | None) -> None:
    raise _WorkerSignal(signum)


def _portable(exc: BaseException) -> BaseException:
    """``exc`` if it survives pickling, else a RuntimeError with its type and message."""
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")
    return exc


def _warning_record(w: warnings.WarningMessage) -> tuple[Any, ...]:
    category = w.category
    try:
        pickle.loads(pickle.dumps(category))
    except Exception:
        category = UserWarning
    return (str(w.message), category, w.filename, w.lineno)


def _run_job(job: FigureJob, path: Path) -> tuple[str, Any, list[tuple[Any, ...]]]:
    """Run one job in a worker: ("ok", None, warnings), ("error", exception, warnings)
    or ("signal", signum, warnings)."""
    with warnings.catch_warnings(record=True) as caught:
        try:
            job.write(path)
        except _WorkerSignal as sig:
            return "signal", sig.signum, [_warning_record(w) for w in caught]
        except Exception as exc:
            tb = "".join(traceback.format_exception(exc))
            return "error", (_portable(exc), tb), [_warning_record(w) for w in caught]
    return "ok", None, [_warning_record(w) for w in caught]


def _name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def _death(code: int | None) -> str:
    """How a worker process ended, for a message."""
    if code is not None and code < 0:
        return f"was killed by {_name(-code)} (out of memory?)"
    return f"ended with exit code {code}"


def _die_with_parent(parent: int) -> None:
    """Linux: the kernel kills this worker when its parent dies (even by SIGKILL)."""
    with contextlib.suppress(Exception):
        import ctypes

        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the call above
        os._exit(1)


def _worker(
    jobs: Sequence[FigureJob], folder: Path, queue: Any, conn: Any, parent: int
) -> None:  # pragma: no cover - runs in the worker processes (tests check its effects)
    global _IN_WORKER
    _IN_WORKER = True
    for sig in (signal.SIGINT, signal.SIGTERM):  # what the main process ignores, too
        if signal.getsignal(sig) is not signal.SIG_IGN:
            signal.signal(sig, _raise_in_worker)
    _die_with_parent(parent)
    try:
        while True:
            i = queue.get()
            if i is None:
                break
            conn.send(("start", i))
            kind, value, caught = _run_job(jobs[i], folder / jobs[i].name)
            conn.send((kind, i, value, caught))
            if kind != "ok":
                break
    except _WorkerSignal as sig:
        with contextlib.suppress(BaseException):
            conn.send(("signal", -1, sig.signum, []))
    except (EOFError, OSError):  # the main process has gone
        pass
    finally:
        with contextlib.suppress(BaseException):
            conn.close()


class FigureBatch:
    """Write a list of :class:`FigureJob` into a folder, in worker processes if it can.

    Use it as a context manager: :meth:`start` forks the workers (they begin at once,
    while this process goes on with other work), :meth:`wait` collects the outcomes and
    returns the file names in the jobs' order. Leaving the block early (an exception,
    Ctrl-C) kills the workers and removes the batch's files.

    Parameters
    ----------
    folder : str or Path
        Where the files go (``folder / job.name``).
    jobs : sequence of FigureJob
        More can be added with :meth:`add` before :meth:`start`.
    workers : int, optional
        See :func:`figure_workers`.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     job = FigureJob("a.txt", lambda p: p.write_text("1"))
    ...     write_figures([job], tmp, workers=2)
    ['a.txt']
    """

    def __init__(
        self, folder: str | Path, jobs: Iterable[FigureJob] = (), *, workers: int | None = None
    ) -> None:
        self.folder = Path(folder)
        self.jobs: list[FigureJob] = []
        self._workers = workers
        self._procs: list[Any] = []
        self._conns: list[Any] = []
        self._started = False
        self._started_jobs: set[int] = set()  # jobs that may have written their file
        self._waited = False
        for job in jobs:
            self.add(job)

    def add(self, job: FigureJob) -> str:
        """Add a job (before :meth:`start`); returns its file name."""
        if self._started:
            raise RuntimeError("cannot add a job to a batch that has started")
        taken = set(self.names)
        for name in job.names:
            if name in taken:
                raise ConfigurationError(f"two figure jobs would both write {name!r}")
            taken.add(name)
        self.jobs.append(job)
        return job.name

    def extend(self, jobs: Iterable[FigureJob]) -> list[str]:
        """Add several jobs; returns their main file names."""
        return [self.add(j) for j in jobs]

    @property
    def names(self) -> list[str]:
        """The files of the jobs, in their order (a job's ``also`` after its own)."""
        return [name for j in self.jobs for name in j.names]

    @property
    def workers(self) -> int:
        """The worker processes this batch uses (1: none, the jobs run in place)."""
        return figure_workers(self._workers, len(self.jobs))

    def __enter__(self) -> FigureBatch:
        return self

    def __exit__(self, kind: Any, exc: Any, tb: Any) -> None:
        if kind is not None:
            self._abort()
        elif self.jobs and not self._waited:
            self.wait()

    def start(self) -> None:
        """Fork the workers and let them begin (nothing happens with one worker: the
        jobs then run in :meth:`wait`). Every job must have been added."""
        if self._started:
            return
        self._started = True
        n = self.workers
        if n <= 1 or not self.jobs:
            return
        import multiprocessing

        ctx = multiprocessing.get_context("fork")
        queue = ctx.SimpleQueue()
        for stream in (sys.stdout, sys.stderr):  # nothing buffered is written twice
            with contextlib.suppress(Exception):
                stream.flush()
        parent = os.getpid()
        try:
            for _ in range(n):
                mine, theirs = ctx.Pipe(duplex=False)
                proc = ctx.Process(
                    target=_worker,
                    args=(self.jobs, self.folder, queue, theirs, parent),
                    daemon=True,
                )
                proc.start()
                theirs.close()
                self._procs.append(proc)
                self._conns.append(mine)
            # the costliest first; then one stop mark per worker
            for i in sorted(range(len(self.jobs)), key=lambda i: -self.jobs[i].cost):
                queue.put(i)
            for _ in range(n):
                queue.put(None)
        except BaseException:
            self._abort()
            raise

    def wait(self) -> list[str]:
        """Write every job (waiting for the workers); return the file names in order.

        Raises
        ------
        Exception
            The first job's error (as raised by the job), after the other jobs are
            stopped and the batch's files removed.
        """
        if self._waited:
            return self.names
        self.start()
        try:
            if not self._procs:
                for i, job in enumerate(self.jobs):
                    self._started_jobs.add(i)
                    job.write(self.folder / job.name)
            else:
                self._collect()
        except BaseException:
            self._abort()
            raise
        self._waited = True
        return self.names

    def _collect(self) -> None:
        from multiprocessing.connection import wait

        caught: dict[int, list[tuple[Any, ...]]] = {}
        running: dict[int, int] = {}  # worker -> job it is writing
        written: set[int] = set()
        live = dict(enumerate(self._conns))
        try:
            while live:
                ready = wait([*live.values()])
                for w, conn in list(live.items()):
                    if conn not in ready:
                        continue
                    try:
                        msg = conn.recv()
                    except (EOFError, OSError):
                        del live[w]
                        self._procs[w].join()
                        if w in running:
                            name = self.jobs[running[w]].name
                            code = self._procs[w].exitcode
                            raise OutputError(
                                f"the worker process writing {name} {_death(code)}"
                            ) from None
                        continue
                    if msg[0] == "start":
                        running[w] = msg[1]
                        self._started_jobs.add(msg[1])
                        continue
                    kind, i, value, got = msg
                    running.pop(w, None)
                    if i >= 0:
                        caught[i] = got
                    if kind == "ok":
                        written.add(i)
                        continue
                    if kind == "signal":
                        self._abort()
                        signal.raise_signal(value)  # as if it had come here
                        raise RuntimeError(f"a figure worker was stopped by {_name(value)}")
                    else:
                        exc, tb = value
                        exc.__cause__ = _RemoteTraceback(tb)
                        raise exc
        finally:
            self._rewarn(caught)
        for p in self._procs:
            p.join()
        lost = [self.jobs[i].name for i in range(len(self.jobs)) if i not in written]
        if lost:  # a worker died between taking a job and starting it
            raise OutputError(f"no worker process wrote {', '.join(lost)} (a worker died)")
        self._procs, self._conns = [], []

    @staticmethod
    def _rewarn(caught: dict[int, list[tuple[Any, ...]]]) -> None:
        seen: set[tuple[str, Any]] = set()
        for i in sorted(caught):
            for message, category, filename, lineno in caught[i]:
                if (message, category) in seen:
                    continue
                seen.add((message, category))
                warnings.warn_explicit(message, category, filename, lineno)

    def _abort(self) -> None:
        """Kill and join the workers, then remove the files the batch wrote."""
        for p in self._procs:
            with contextlib.suppress(Exception):
                p.kill()
        for p in self._procs:
            with contextlib.suppress(Exception):
                p.join()
        for c in self._conns:  # which jobs had begun when the workers were killed
            with contextlib.suppress(Exception):
                while c.poll(0):
                    msg = c.recv()
                    if msg[0] == "start":
                        self._started_jobs.add(msg[1])
            with contextlib.suppress(Exception):
                c.close()
        self._procs, self._conns = [], []
        for i in sorted(self._started_jobs):
            for name in self.jobs[i].names:
                with contextlib.suppress(OSError):
                    (self.folder / name).unlink()
        self._started_jobs = set()
