"""How much memory a command needs, how much the machine has, and refusing before any work.

A map set holds every quantity of both sheets for every grid point (see
:func:`map_bytes_per_point`); a command's peak adds the interpreter and its libraries,
the temporaries of the summary and of ``maps.npz``, the figures' images and, for a plan,
the grid graph. :func:`estimate_peak_bytes` bounds that peak from the grid shape, the
storage dtype, whether figures are drawn and the scene's contact and finger counts; its
constants were measured (peak RSS of ``dexplan map`` and ``dexplan plan`` on the default
scene, numbers next to each constant) and set so that the estimate is an upper bound
within about 1.5 times the measurement. :func:`available_memory` reads what the machine
has; :func:`check_memory` raises :class:`~dexplan.errors.MemoryLimitError` with one line
when the estimate does not fit.

Examples
--------
>>> estimate_peak_bytes("map", (401, 401), n_contacts=3, n_joints=2) > 100 * 2**20
True
>>> parse_memory_size("2G"), parse_memory_size("512M"), parse_memory_size("1000")
(2147483648, 536870912, 1000)
"""

from __future__ import annotations

import math
import os
import re
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final, Literal

import numpy as np

from dexplan.errors import ConfigurationError, MemoryLimitError
from dexplan.maps.compute import resolve_dtype
from dexplan.mechanics import QUANTITIES

__all__ = [
    "BASE_BYTES",
    "CALIBRATION",
    "FIGURE_BASE_BYTES",
    "FIGURE_BYTES_PER_POINT",
    "MAP_EXTRA_BYTES_PER_POINT",
    "MEMORY_LIMIT_ENV",
    "PLAN_BASE_BYTES",
    "PLAN_BYTES_PER_POINT",
    "available_memory",
    "check_memory",
    "estimate_peak_bytes",
    "format_bytes",
    "map_bytes_per_point",
    "npz_grid_shape",
    "parse_memory_size",
]

Command = Literal["map", "plan", "explore", "animate", "demo"]

#: Environment variable that overrides the available memory (bytes, or with a suffix
#: K, M, G, T (powers of 1024), e.g. ``2G``): for tests and for sharing a machine.
MEMORY_LIMIT_ENV: Final = "DEXPLAN_MEMORY_LIMIT"

# Calibration: peak RSS (``/usr/bin/time -v``, "Maximum resident set size") on the default
# scene (3 contacts, 2 fingers; 4.3 % of the window valid on sheet +), Linux x86-64,
# Python 3.11, numpy, numba (the compiled engine, auto above 2 x 2), matplotlib 3.11,
# 2 CPUs; 512 x 512 stores float64, larger grids float32 (FLOAT64_MAX_POINTS). The
# estimate of each row, with the constants below, is in CALIBRATION's test: ratio
# estimate / measured.
#
#   command (default scene)                    measured      estimate   ratio
#   map --grid 512 --no-figures   (float64)      369 MiB       416 MiB    1.13
#   map --grid 1024 --no-figures  (float32)      487 MiB       546 MiB    1.12
#   map --grid 1024 --no-figures --dtype float64 651 MiB       706 MiB    1.09
#   map --grid 2048 --no-figures  (float32)     1065 MiB      1224 MiB    1.15
#   map --grid 512                (figures)      582 MiB       718 MiB    1.23
#   map --grid 1024               (figures)     1027 MiB      1178 MiB    1.15
#   map --grid 2048               (figures)     2711 MiB      3176 MiB    1.17
#   plan --grid 512 --no-figures                 322 MiB       476 MiB    1.48
#   plan --grid 1024 --no-figures                561 MiB       690 MiB    1.23
#   plan --grid 512               (figures)      554 MiB       778 MiB    1.40
#   plan --grid 1024              (figures)      956 MiB      1322 MiB    1.38
#   plan --grid 2048 --no-figures               1656 MiB      1704 MiB    1.03
#
# (plan: --start 105 75 --goal 130 110, objectives length and mu, 32 move directions;
# measured again when the default connectivity went from 16 to 32.) For comparison
# ``map --grid 2 --no-figures`` peaks at 62 MiB (the NumPy engine: numba not imported) and
# ``map --grid 2`` at 213 MiB: the fixed parts below are those of the compiled engine.

#: The interpreter, numpy, numba with the compiled kernels, dexplan, before any map
#: (intercept of the map rows above without figures: ~294 MiB).
BASE_BYTES: Final = 320 * 2**20
#: Bytes per grid point beyond the stored map set (:func:`map_bytes_per_point`): the
#: summary's masks and component labels, the chunks in flight, maps.npz's buffers
#: (measured: ~31 B in float32, ~34 B in float64).
MAP_EXTRA_BYTES_PER_POINT: Final = 64
#: matplotlib and the fixed part of the figures (intercept: ~108-180 MB).
FIGURE_BASE_BYTES: Final = 192 * 2**20
#: Figures per grid point: masked float64 copies, RGBA images, contours (measured between
#: 368 B (1024 -> 2048) and 437 B (512 -> 1024)).
FIGURE_BYTES_PER_POINT: Final = 440
#: The planner's fixed part (its kernels; the first run compiles them).
PLAN_BASE_BYTES: Final = 32 * 2**20
#: The planner per grid point on top of the map set: the grid graph of the valid cells
#: (32 moves each), their directional mechanics, the searches' arrays. The default scene's
#: valid region is 4.3 % of the window, and the plans measured no more than the map set
#: itself; a scene valid over most of its window needs more (about 1 kB per valid cell).
#: The any-angle planner (the default since) needs less: its table of (cell, move) values
#: is at most 256 MB (``dexplan.planning.anyangle.MOVE_TABLE_BYTES``), and a mu plan at
#: grid 1024 peaked at 519 MB against the 574 MB measured below with the grid graph.
PLAN_BYTES_PER_POINT: Final = 112

#: The measurements above as (command, grid, options of estimate_peak_bytes, peak RSS in
#: KiB): a test keeps the estimate between 1 and 1.5 times each.
CALIBRATION: Final = (
    ("map", 512, {"figures": False}, 377860),
    ("map", 1024, {"figures": False}, 498564),
    ("map", 1024, {"figures": False, "dtype": "float64"}, 666140),
    ("map", 2048, {"figures": False}, 1090652),
    ("map", 512, {"figures": True}, 595788),
    ("map", 1024, {"figures": True}, 1051924),
    ("map", 2048, {"figures": True}, 2776028),
    ("plan", 512, {"figures": False}, 329552),
    ("plan", 1024, {"figures": False}, 574080),
    ("plan", 512, {"figures": True}, 567008),
    ("plan", 1024, {"figures": True}, 979200),
    ("plan", 2048, {"figures": False}, 1695252),
)

_SUFFIXES: Final = {"": 1, "B": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40, "P": 2**50}
_MEMINFO: Final = Path("/proc/meminfo")
#: cgroup v2 limit and usage, then cgroup v1's.
_CGROUP_FILES: Final = (
    (Path("/sys/fs/cgroup/memory.max"), Path("/sys/fs/cgroup/memory.current")),
    (
        Path("/sys/fs/cgroup/memory/memory.limit_in_bytes"),
        Path("/sys/fs/cgroup/memory/memory.usage_in_bytes"),
    ),
)
#: cgroup v1 writes "no limit" as a huge number (about 2**63); anything above this is none.
_NO_CGROUP_LIMIT: Final = 2**60


def parse_memory_size(text: str) -> int:
    """A memory size in bytes from ``"1000"``, ``"512M"``, ``"2G"``, ``"1.5GiB"``, ...

    Suffixes K, M, G, T, P are powers of 1024 (with or without a trailing ``B`` or
    ``iB``).

    Raises
    ------
    ConfigurationError
        If ``text`` is not a non-negative size.
    """
    m = re.fullmatch(
        r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kKmMgGtTpP]?)(?:i?[bB])?\s*", text
    )
    if m is None:
        raise ConfigurationError(
            f"{MEMORY_LIMIT_ENV} must be a size in bytes such as 2G or 512M, got {text!r}"
        )
    value = float(m.group(1)) * _SUFFIXES[m.group(2).upper()]
    if not math.isfinite(value):
        raise ConfigurationError(f"{MEMORY_LIMIT_ENV} must be a finite size, got {text!r}")
    return int(value)


def format_bytes(n: float) -> str:
    """``1.5 GB``: a size in bytes for messages (powers of 1024, 3 significant digits).

    Examples
    --------
    >>> format_bytes(1536 * 2**20), format_bytes(2**10), format_bytes(7)
    ('1.5 GB', '1 kB', '7 B')
    """
    for unit, size in (("PB", 2**50), ("TB", 2**40), ("GB", 2**30), ("MB", 2**20), ("kB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


def _read_int(path: Path) -> int | None:
    try:
        text = path.read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None  # "max": no limit


def _meminfo_available() -> int | None:
    try:
        text = _MEMINFO.read_text()
    except OSError:
        return None
    m = re.search(r"^MemAvailable:\s+(\d+)\s*kB", text, re.MULTILINE)
    return int(m.group(1)) * 1024 if m else None


def _psutil_available() -> int | None:
    try:
        import psutil
    except ImportError:
        return None
    return int(psutil.virtual_memory().available)


def _cgroup_available() -> int | None:
    for limit_file, usage_file in _CGROUP_FILES:
        limit = _read_int(limit_file)
        if limit is not None and limit < _NO_CGROUP_LIMIT:
            usage = _read_int(usage_file) or 0
            return max(limit - usage, 0)
    return None


def available_memory() -> tuple[int | None, str]:
    """The memory a new command may use, in bytes, and where that number comes from.

    :data:`MEMORY_LIMIT_ENV` if set; otherwise the smaller of ``MemAvailable`` of
    ``/proc/meminfo`` (psutil's available memory where there is no /proc) and what the
    process's cgroup limit leaves (``memory.max`` minus ``memory.current``). ``None``
    when none of them can be read (the check is then skipped).
    """
    env = os.environ.get(MEMORY_LIMIT_ENV)
    if env:
        return parse_memory_size(env), MEMORY_LIMIT_ENV
    avail, source = _meminfo_available(), "MemAvailable"
    if avail is None:
        avail, source = _psutil_available(), "psutil"
    cgroup = _cgroup_available()
    if cgroup is not None and (avail is None or cgroup < avail):
        avail, source = cgroup, "cgroup limit"
    return avail, source


def map_bytes_per_point(n_contacts: int, n_joints: int, dtype: Any = "auto", npts: int = 0) -> int:
    """Bytes a map set stores per grid point: every quantity of both sheets (float
    maps in the dtype :func:`~dexplan.maps.resolve_dtype` gives for ``npts`` points).

    On the default scene (3 contacts, 2 fingers): 322 bytes in float64, 162 in float32.
    """
    item = resolve_dtype(dtype, npts).itemsize
    total = 0
    for q in QUANTITIES:
        width = math.prod(q.trailing_shape(n_contacts, n_joints))
        total += width * (1 if q.integer else item)
    return 2 * total


def estimate_peak_bytes(
    command: Command,
    shape: Sequence[int],
    *,
    n_contacts: int,
    n_joints: int,
    dtype: Any = "auto",
    figures: bool = True,
    plans: int = 1,
) -> int:
    """An upper bound of the peak memory of a command on a grid of ``shape`` points.

    Parameters
    ----------
    command : {"map", "plan", "explore", "animate", "demo"}
        "map" computes and writes a map set (and its figures); "plan", "animate" and
        "explore" compute one and plan on it; "demo" does both with figures.
    shape : (int, int)
        Grid points per axis.
    n_contacts, n_joints : int
        The scene's contacts and fingers.
    dtype : {"auto", float64, float32}
        Storage of the float maps.
    figures : bool
        Whether map or path figures are drawn.
    plans : int
        Plans made on the map (their graphs are built one after another; only the
        largest counts, so any positive number means one).

    Returns
    -------
    int
        Bytes.
    """
    npts = math.prod(int(n) for n in shape)
    per_point = map_bytes_per_point(n_contacts, n_joints, dtype, npts) + MAP_EXTRA_BYTES_PER_POINT
    fixed = BASE_BYTES
    if command in ("plan", "animate", "demo") or (command == "explore" and plans > 0):
        per_point += PLAN_BYTES_PER_POINT
        fixed += PLAN_BASE_BYTES
    if figures or command in ("animate", "demo"):
        per_point += FIGURE_BYTES_PER_POINT
        fixed += FIGURE_BASE_BYTES
    return fixed + npts * per_point


def check_memory(needed: int, what: str, *, hint: str = "") -> None:
    """Raise :class:`MemoryLimitError` if ``needed`` bytes do not fit in
    :func:`available_memory` (nothing happens when it is unknown).

    Parameters
    ----------
    needed : int
        The estimated peak in bytes.
    what : str
        The work, for the message: ``"map on the 8192 x 8192 grid of --grid 8192"``.
    hint : str
        What to do instead, appended to the message.
    """
    avail, source = available_memory()
    if avail is None or needed <= avail:
        return
    raise MemoryLimitError(
        f"{what} needs about {format_bytes(needed)} of memory, but only {format_bytes(avail)} "
        f"is available ({source}){'; ' + hint if hint else ''}"
    )


def npz_grid_shape(path: str | Path) -> tuple[int, int] | None:
    """The grid shape of a ``maps.npz`` from its header alone (no array is read); None if
    the file cannot be read that way (loading it then reports why)."""
    try:
        with zipfile.ZipFile(path) as zf, zf.open("label_pos.npy") as f:
            version = np.lib.format.read_magic(f)
            if version == (1, 0):
                shape, _, _ = np.lib.format.read_array_header_1_0(f)
            else:
                shape, _, _ = np.lib.format.read_array_header_2_0(f)
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None
    if len(shape) != 2:
        return None
    return int(shape[0]), int(shape[1])
