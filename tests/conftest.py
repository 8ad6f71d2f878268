"""Shared fixtures: the default scene, the example scenes of ``examples/`` (with their
independently computed values), and robustly valid sample configurations of each scene."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from dexplan.maps import compute_maps
from dexplan.mechanics import SHEETS
from dexplan.model import Scene, default_scene, load_scene

#: The example scenes and their expected values, part of the repository.
SCENES_DIR = Path(__file__).parents[1] / "examples"
EXAMPLES = ("example1", "example2", "example3")


@dataclass(frozen=True)
class ExampleCase:
    """One example scene and the points of its ``.expected.json``."""

    name: str
    scene: Scene
    points: list[dict[str, Any]]


def cli_usage_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """Run a command that must fail with exit code 2; return its one stderr line."""
    from dexplan.cli import main

    rc: object
    try:
        rc = main(argv)
    except SystemExit as exc:  # a usage error from argparse
        rc = exc.code
    assert rc == 2
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def load_example(name: str) -> ExampleCase:
    folder = SCENES_DIR
    scene = load_scene(folder / f"{name}.toml")
    doc = json.loads((folder / f"{name}.expected.json").read_text(encoding="utf-8"))
    return ExampleCase(name, scene, doc["points"])


@pytest.fixture(scope="session")
def scene() -> Scene:
    """The default scene (docs/mechanics.md, "The default scene and the worked example")."""
    return default_scene()


@pytest.fixture(scope="session", params=EXAMPLES)
def example(request: pytest.FixtureRequest) -> ExampleCase:
    """Each example scene with its expected values."""
    return load_example(request.param)


@pytest.fixture(scope="session", params=("default", *EXAMPLES))
def any_scene(request: pytest.FixtureRequest) -> Scene:
    """The default scene and each example scene."""
    if request.param == "default":
        return default_scene()
    return load_example(request.param).scene


def robust_valid_points(
    scene: Scene, *, grid: int = 201, per_sheet: int = 6, seed: int = 0
) -> dict[str, NDArray[np.float64]]:
    """Up to ``per_sheet`` joint-angle pairs (radians) per sheet whose grid cell and all 8
    neighbours are valid, each jittered by up to a quarter cell: comfortably inside the
    valid region, away from folds, sign changes of c_n and the window's edges."""
    ms = compute_maps(scene, grid=grid, workers=1)
    rng = np.random.default_rng(seed)
    d1 = float(np.radians(ms.theta1_deg[1] - ms.theta1_deg[0]))
    d2 = float(np.radians(ms.theta2_deg[1] - ms.theta2_deg[0]))
    out = {}
    for sheet in SHEETS:
        v = ms.sheets[sheet].valid
        inner = v.copy()
        inner[0, :] = inner[-1, :] = inner[:, 0] = inner[:, -1] = False
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                inner[1:-1, 1:-1] &= v[1 + di : grid - 1 + di, 1 + dj : grid - 1 + dj]
        idx = np.argwhere(inner)
        if idx.shape[0] > per_sheet:
            idx = idx[rng.choice(idx.shape[0], per_sheet, replace=False)]
        th = np.radians(np.stack([ms.theta1_deg[idx[:, 0]], ms.theta2_deg[idx[:, 1]]], -1))
        th = th + rng.uniform(-0.25, 0.25, th.shape) * np.array([d1, d2])
        out[sheet] = th.reshape(-1, 2)
    return out


@pytest.fixture(scope="session")
def valid_points(any_scene: Scene) -> dict[str, NDArray[np.float64]]:
    """Robustly valid configurations of ``any_scene`` per sheet (at least one overall)."""
    pts = robust_valid_points(any_scene)
    assert sum(p.shape[0] for p in pts.values()) > 0, f"{any_scene.name}: no valid region"
    return pts
