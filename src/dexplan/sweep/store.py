"""The sweep folder: a resumable store, not an all-or-nothing output set.

``DIR/sweep.json``
    The spec's canonical form and its sha256 (:attr:`~dexplan.sweep.SweepSpec.fingerprint`);
    a run with another spec into the same folder is refused.
``DIR/parts/part-*.parquet``
    One file per finished batch, each written atomically (a temporary file renamed into
    place), so a killed sweep loses at most the batches in flight.
``DIR/results.parquet``
    Every part combined, one row per design in the spec's order (rewritten atomically at
    the end of each run).

A lock file (``DIR/.sweep.lock``, flock) refuses a second run into the same folder while
one is running.
"""

from __future__ import annotations

import json
import os
import tempfile
import uuid
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from dexplan.sweep.designs import Design
from dexplan.sweep.measures import MEASURE_COLUMNS
from dexplan.sweep.spec import SweepError, SweepSpec

__all__ = ["RESULTS_NAME", "SPEC_NAME", "SweepStore", "column_kinds", "result_schema"]

SPEC_NAME = "sweep.json"
RESULTS_NAME = "results.parquet"
PARTS_DIR = "parts"
_LOCK_NAME = ".sweep.lock"
#: Files the store writes at the top of DIR (figures are added beside them).
_OWN = {SPEC_NAME, RESULTS_NAME, PARTS_DIR, _LOCK_NAME}


def _value_kind(values: Sequence[Any]) -> str:
    """ "float", "int", "bool", "vector" (list of numbers) or "json" for a varied key."""

    def num(v: Any) -> bool:
        return isinstance(v, int | float) and not isinstance(v, bool)

    if all(isinstance(v, bool) for v in values):
        return "bool"
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return "int"
    if all(num(v) for v in values):
        return "float"
    if all(isinstance(v, list) and all(num(x) for x in v) for v in values):
        return "vector"
    if all(isinstance(v, str) for v in values):
        return "str"
    return "json"


def column_kinds(spec: SweepSpec) -> dict[str, str]:
    """Every results column -> its kind, in order."""
    kinds: dict[str, str] = {"design": "int", "design_key": "str"}
    for key, values in spec.vary:
        kinds[key] = _value_kind(values)
    kinds.update({"status": "str", "error": "str", "seconds": "float"})
    kinds.update(dict(MEASURE_COLUMNS))
    return kinds


def result_schema(spec: SweepSpec) -> Any:
    """The pyarrow schema of the results (every column nullable)."""
    import pyarrow as pa

    types = {
        "float": pa.float64(),
        "int": pa.int64(),
        "bool": pa.bool_(),
        "str": pa.string(),
        "json": pa.string(),
        "vector": pa.list_(pa.float64()),
    }
    return pa.schema([pa.field(k, types[v]) for k, v in column_kinds(spec).items()])


def _cell(kind: str, v: Any) -> Any:
    if v is None:
        return None
    if kind == "json":
        return json.dumps(v)
    if kind == "vector":
        return [float(x) for x in v]
    if kind == "float":
        return float(v)
    return v


class SweepStore:
    """The folder of one sweep (see the module docs).

    Parameters
    ----------
    path : path
    spec : SweepSpec

    Raises
    ------
    SweepError
        The folder holds another spec's sweep, or files that are not a sweep's.
    """

    def __init__(self, path: str | Path, spec: SweepSpec) -> None:
        self.path = Path(path)
        self.spec = spec
        self.kinds = column_kinds(spec)
        self.parts = self.path / PARTS_DIR

    # -- the folder ---------------------------------------------------------------

    def open(self) -> None:
        """Create the folder or check that it holds this spec's sweep."""
        meta = self.path / SPEC_NAME
        if self.path.exists() and not self.path.is_dir():
            raise SweepError(f"{self.path}: not a folder")
        if meta.exists():
            try:
                doc = json.loads(meta.read_text(encoding="utf-8"))
                old = str(doc["spec_sha256"])
            except (OSError, ValueError, KeyError, TypeError) as exc:
                raise SweepError(f"{meta}: not a sweep's {SPEC_NAME} ({exc})") from None
            if old != self.spec.fingerprint:
                raise SweepError(
                    f"{self.path}: holds the sweep of another spec (sha256 {old[:12]}, "
                    f"this one {self.spec.fingerprint[:12]}); use a new --out folder"
                )
        else:
            if self.path.is_dir():
                foreign = sorted(p.name for p in self.path.iterdir() if p.name not in _OWN)
                if foreign:
                    raise SweepError(
                        f"{self.path}: not empty and not a sweep folder (holds "
                        f"{foreign[0]!r}); use a new --out folder"
                    )
            self.path.mkdir(parents=True, exist_ok=True)
            doc = {
                "spec_sha256": self.spec.fingerprint,
                "source": self.spec.source,
                "scene": self.spec.scene_ref,
                "designs": self.spec.n_designs,
                "spec": self.spec.canonical(),
            }
            self._write_text(meta, json.dumps(doc, indent=2, sort_keys=True) + "\n")
        self.parts.mkdir(exist_ok=True)

    @contextmanager
    def locked(self) -> Iterator[None]:
        """Hold the folder's lock (refuse a second run into it)."""
        import fcntl

        self.path.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path / _LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise SweepError(f"{self.path}: another sweep is running into it") from None
            yield
        finally:
            os.close(fd)

    def _write_text(self, path: Path, text: str) -> None:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)

    # -- parts ----------------------------------------------------------------------

    def part_files(self) -> list[Path]:
        """The finished part files."""
        return sorted(self.parts.glob("part-*.parquet")) if self.parts.is_dir() else []

    def read_table(self) -> Any:
        """Every row of every part (a pyarrow Table of :func:`result_schema`)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        schema = result_schema(self.spec)
        tables = [pq.read_table(p, schema=schema) for p in self.part_files()]
        return pa.concat_tables(tables) if tables else schema.empty_table()

    def done_keys(self) -> set[str]:
        """The design keys already stored."""
        return set(self.read_table().column("design_key").to_pylist())

    def row(self, design: Design, result: dict[str, Any] | None) -> dict[str, Any]:
        """A results row: the design's columns and its result (None: its scene error)."""
        out: dict[str, Any] = dict.fromkeys(self.kinds)
        out["design"], out["design_key"] = design.index, design.key
        for k, v in design.values.items():
            out[k] = _cell(self.kinds[k], v)
        if result is None:
            out.update({"status": "error", "error": design.error, "seconds": 0.0})
            return out
        for k, v in result.items():
            if k in out and k not in ("design", "design_key"):
                out[k] = _cell(self.kinds[k], v)
        return out

    def write_part(self, rows: Sequence[dict[str, Any]]) -> Path:
        """Write one part file atomically; returns its path."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pylist(list(rows), schema=result_schema(self.spec))
        first = min(int(r["design"]) for r in rows)
        dest = self.parts / f"part-{first:07d}-{uuid.uuid4().hex[:8]}.parquet"
        fd, tmp = tempfile.mkstemp(prefix=".part-", suffix=".tmp", dir=self.parts)
        os.close(fd)
        try:
            pq.write_table(table, tmp)
            os.replace(tmp, dest)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        return dest

    def combine(self) -> Any:
        """Write ``results.parquet`` (every stored row, in design order) atomically and
        return the table."""
        import pyarrow.parquet as pq

        table = self.read_table().sort_by("design")
        dest = self.path / RESULTS_NAME
        fd, tmp = tempfile.mkstemp(prefix=f".{RESULTS_NAME}.", suffix=".tmp", dir=self.path)
        os.close(fd)
        try:
            pq.write_table(table, tmp)
            os.replace(tmp, dest)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        return table
