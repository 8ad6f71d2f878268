"""Benchmark of the contact-mode map (``bench/run.py`` section "modes").

The mode map of a 401 x 401 grid, both sheets, for one friction vector: the compiled
kernel on 1 and 2 threads against the NumPy closed forms (the reference) in the same
run, and the exact per-point reference (LPs) per point for scale.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np


def run(grid: int = 401, repeats: int = 3) -> dict[str, Any]:
    """Median seconds per mode map (both sheets) by backend and threads."""
    from dexplan.maps.modes import compute_mode_map
    from dexplan.mechanics.modes import contact_modes
    from dexplan.model import default_scene

    scene = default_scene()
    mu = np.array([0.2, 0.5, 0.3])
    compute_mode_map(scene, grid=21, mu=mu, backend="compiled")  # compile / load the cache
    out: dict[str, Any] = {"grid": grid, "points": 2 * grid * grid, "median_s": {}}
    for backend, workers in (("compiled", 1), ("compiled", 2), ("numpy", 2)):
        ts = []
        for _ in range(repeats if backend == "compiled" else max(1, repeats - 1)):
            t = time.perf_counter()
            mm = compute_mode_map(scene, grid=grid, mu=mu, backend=backend, workers=workers)
            ts.append(time.perf_counter() - t)
        out["median_s"][f"{backend}_{workers}"] = float(np.median(ts))
        out["reference_points"] = mm.reference_points
    t = time.perf_counter()
    n = 5
    for k in range(n):
        contact_modes(scene, np.radians([100.0 + k, 72.0 + k]), [1, 1], mu)
    out["exact_reference_s_per_point"] = (time.perf_counter() - t) / n
    c = out["median_s"]
    out["compiled_2_over_numpy"] = c["numpy_2"] / c["compiled_2"]
    out["us_per_point_compiled_2"] = c["compiled_2"] / out["points"] * 1e6
    return out


if __name__ == "__main__":  # pragma: no cover
    import json

    print(json.dumps(run(), indent=1))
