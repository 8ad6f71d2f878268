"""The memory estimate, the available memory and the check (dexplan.maps.memory)."""

from __future__ import annotations

import numpy as np
import pytest

from dexplan.errors import ConfigurationError, DexplanError, MemoryLimitError
from dexplan.maps import compute_maps, memory
from dexplan.model import default_scene

MiB = 2**20


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("1000", 1000),
        ("2G", 2 * 2**30),
        ("512M", 512 * MiB),
        ("1.5GiB", int(1.5 * 2**30)),
        ("64kB", 64 * 1024),
        (" 3T ", 3 * 2**40),
        ("1e9", 10**9),
    ],
)
def test_parse_memory_size(text: str, expected: int) -> None:
    assert memory.parse_memory_size(text) == expected


@pytest.mark.parametrize("text", ["", "lots", "-1G", "2X", "G"])
def test_parse_memory_size_refuses_junk(text: str) -> None:
    with pytest.raises(ConfigurationError, match="DEXPLAN_MEMORY_LIMIT"):
        memory.parse_memory_size(text)


def test_memory_limit_error_is_a_dexplan_and_a_memory_error() -> None:
    assert issubclass(MemoryLimitError, DexplanError)
    assert issubclass(MemoryLimitError, MemoryError)


def test_env_overrides_available_memory(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(memory.MEMORY_LIMIT_ENV, "3G")
    assert memory.available_memory() == (3 * 2**30, memory.MEMORY_LIMIT_ENV)


def test_available_memory_reads_meminfo_and_a_smaller_cgroup_limit(
    monkeypatch: pytest.MonkeyPatch, tmp_path
) -> None:
    monkeypatch.delenv(memory.MEMORY_LIMIT_ENV, raising=False)
    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal:  16000000 kB\nMemFree: 100 kB\nMemAvailable:   8000000 kB\n")
    limit, usage = tmp_path / "memory.max", tmp_path / "memory.current"
    monkeypatch.setattr(memory, "_MEMINFO", meminfo)
    monkeypatch.setattr(memory, "_CGROUP_FILES", ((limit, usage),))
    # no cgroup file: MemAvailable
    assert memory.available_memory() == (8000000 * 1024, "MemAvailable")
    # cgroup without a limit
    limit.write_text("max\n")
    assert memory.available_memory() == (8000000 * 1024, "MemAvailable")
    # a cgroup limit above MemAvailable does not raise it
    limit.write_text(f"{20 * 2**30}\n")
    assert memory.available_memory() == (8000000 * 1024, "MemAvailable")
    # a smaller one wins, less what the cgroup already uses
    limit.write_text(f"{2 * 2**30}\n")
    usage.write_text(f"{2**29}\n")
    assert memory.available_memory() == (2 * 2**30 - 2**29, "cgroup limit")


def test_available_memory_unknown_skips_the_check(
    monkeypatch: pytest.MonkeyPatch, tmp_path
) -> None:
    monkeypatch.delenv(memory.MEMORY_LIMIT_ENV, raising=False)
    monkeypatch.setattr(memory, "_MEMINFO", tmp_path / "absent")
    monkeypatch.setattr(memory, "_CGROUP_FILES", ())
    monkeypatch.setattr(memory, "_psutil_available", lambda: None)
    assert memory.available_memory()[0] is None
    memory.check_memory(10**18, "anything")  # nothing to compare with: no error


def test_map_bytes_per_point_counts_every_quantity_of_both_sheets() -> None:
    # per sheet: label (int8), pose 3, det_wn, 4 per-contact fields x 3, mu_max,
    # velocity margin, 2 torques = 1 byte + 20 floats
    assert memory.map_bytes_per_point(3, 2, "float64") == 2 * (1 + 20 * 8)
    assert memory.map_bytes_per_point(3, 2, "float32") == 2 * (1 + 20 * 4)
    assert memory.map_bytes_per_point(3, 2, "auto", 512 * 512) == 322
    assert memory.map_bytes_per_point(3, 2, "auto", 1024 * 1024) == 162
    assert memory.map_bytes_per_point(4, 2, "float64") == 2 * (1 + 24 * 8)


def test_map_bytes_per_point_matches_a_computed_map_set() -> None:
    ms = compute_maps(default_scene(), grid=9, dtype="float32")
    stored = sum(
        getattr(sm, f).nbytes
        for sm in ms.sheets.values()
        for f in (
            "label",
            "pose",
            "det_wn",
            "frictionless_normal_forces",
            "normal_forces",
            "tangential_forces",
            "xi",
            "mu_max",
            "velocity_margin_deg",
            "joint_torques",
        )
    )
    assert stored == 81 * memory.map_bytes_per_point(3, 2, "float32")


def _est(command: str, n: int, **kw) -> int:
    return memory.estimate_peak_bytes(command, (n, n), n_contacts=3, n_joints=2, **kw)  # type: ignore[arg-type]


def test_estimate_grows_with_what_the_command_does() -> None:
    assert _est("map", 1024, figures=True) > _est("map", 1024, figures=False)
    assert _est("map", 1024, figures=False, dtype="float64") > _est("map", 1024, figures=False)
    assert _est("plan", 1024, figures=False) > _est("map", 1024, figures=False)
    assert _est("map", 2048, figures=False) > 3 * (
        _est("map", 1024, figures=False) - _est("map", 2, figures=False)
    )
    assert _est("explore", 512, figures=False, plans=0) == _est("map", 512, figures=False)


@pytest.mark.parametrize(("command", "n", "kw", "kib"), memory.CALIBRATION)
def test_estimate_is_an_upper_bound_within_1_5_of_the_measured_peak(
    command: str, n: int, kw: dict, kib: int
) -> None:
    measured = kib * 1024
    est = _est(command, n, **kw)
    assert measured <= est <= 1.5 * measured, (command, n, kw, est / measured)


def test_absurd_grids_need_absurd_memory() -> None:
    # grid 100000: 1e10 points; a scene's analysis.grid 1e8: 1e16
    assert _est("map", 100_000, figures=False) > 10**10 * 100
    assert _est("plan", 10**8) > 10**16 * 100


def test_check_memory_message_is_one_line_with_both_numbers(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv(memory.MEMORY_LIMIT_ENV, "12G")
    memory.check_memory(11 * 2**30, "map")  # fits: nothing
    with pytest.raises(MemoryLimitError) as exc:
        memory.check_memory(20 * 2**30, "map on the grid", hint="use --no-memory-check")
    msg = str(exc.value)
    assert "\n" not in msg
    assert "needs about 20 GB" in msg
    assert "only 12 GB is available (DEXPLAN_MEMORY_LIMIT)" in msg
    assert msg.endswith("; use --no-memory-check")


def test_format_bytes() -> None:
    assert memory.format_bytes(1.5 * 2**30) == "1.5 GB"
    assert memory.format_bytes(2**40 * 1600) == "1.56 PB"
    assert memory.format_bytes(999) == "999 B"


def test_npz_grid_shape_reads_the_header(tmp_path) -> None:
    ms = compute_maps(default_scene(), grid=(7, 5))
    ms.save(tmp_path / "maps.npz")
    assert memory.npz_grid_shape(tmp_path / "maps.npz") == (7, 5)
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    assert memory.npz_grid_shape(tmp_path / "other.npz") is None
    (tmp_path / "junk.npz").write_text("not a zip")
    assert memory.npz_grid_shape(tmp_path / "junk.npz") is None
    assert memory.npz_grid_shape(tmp_path / "absent.npz") is None
