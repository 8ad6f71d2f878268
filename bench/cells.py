"""Benchmark of the cell atlas (``bench/run.py`` section "cells").

``cell_atlas`` of the default scene at 401 x 401 (every formation's labels on both sheets
and every transition located to 1e-9 deg) on 1 and 2 worker threads, median of several
runs. Issue 13 asks for under 10 s on two cores.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

#: The issue's bound on two cores (seconds).
TARGET_S = 10.0


def run(grid: int = 401, repeats: int = 3) -> dict[str, Any]:
    """Median seconds of ``cell_atlas`` by worker threads, with the atlas's size."""
    from dexplan.formations import cell_atlas
    from dexplan.model import default_scene

    scene = default_scene()
    cell_atlas(scene, grid=21)  # load the compiled kernels
    out: dict[str, Any] = {"grid": grid, "runs_s": {}, "median_s": {}}
    for workers in (1, 2):
        ts = []
        for _ in range(repeats):
            t = time.perf_counter()
            atlas = cell_atlas(scene, grid=grid, workers=workers)
            ts.append(time.perf_counter() - t)
        out["runs_s"][str(workers)] = ts
        out["median_s"][str(workers)] = float(np.median(ts))
    out["formations"] = len(atlas.formations)
    out["formations_with_valid_cells"] = sum(r.any_valid for r in atlas.regions)
    out["transitions_located"] = len(atlas.transitions)
    out["transitions_valid"] = sum(bool(t.valid.any()) for t in atlas.transitions)
    out["target_s"] = TARGET_S
    out["meets_target_2_cores"] = out["median_s"]["2"] < TARGET_S
    return out


if __name__ == "__main__":  # pragma: no cover
    import json

    print(json.dumps(run(), indent=1))
