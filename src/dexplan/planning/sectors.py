"""The sectors of directions of motion at a configuration.

mu_max, the contact forces and the joint torques depend on the direction d of the joint
velocity only through the sign pattern of the sliding velocities K d (K: the
sliding-velocity matrix, :func:`~dexplan.mechanics.sliding_velocity_matrix`). The
n_contacts lines K_i d = 0 cut the circle of directions into 2 n_contacts open sectors,
within each of which the pattern is constant.

Examples
--------
>>> import numpy as np
>>> k = np.array([[[1.0, 0.0], [0.0, 1.0]]])  # two contacts: lines d1 = 0 and d2 = 0
>>> np.degrees(sector_rays(k)).round(6).tolist()
[[0.0, 90.0, 180.0, 270.0]]
>>> np.degrees(np.arctan2(*sector_bisectors(sector_rays(k))[0, :, ::-1].T)).round(6).tolist()
[45.0, 135.0, -135.0, -45.0]
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.engine import Engine, run_chunks, worker_count
from dexplan.errors import ConfigurationError
from dexplan.mechanics import Sheet, sliding_velocity_matrix, unit_joint_velocity
from dexplan.planning.objectives import PATH_QUANTITIES, integrands

__all__ = ["TABLE_CHUNK", "SectorTables", "sector_bisectors", "sector_rays", "sector_tables"]

Array = NDArray[np.float64]

#: Cells per engine batch of :func:`sector_tables` (each evaluated in 2 n_contacts
#: directions).
TABLE_CHUNK: Final = 8192


def sector_rays(k_mat: ArrayLike) -> Array:
    """The directions (radians in [0, 2 pi), increasing) of the lines K_i d = 0, both ways.

    Parameters
    ----------
    k_mat : array_like (..., n_contacts, 2)
        Sliding-velocity matrices (two joints).

    Returns
    -------
    (..., 2 n_contacts)
        Sector ``s`` is the open arc from ray ``s`` to ray ``s + 1`` (the last one to the
        first plus 2 pi). A matrix with NaN gives rays at 0.
    """
    k = np.asarray(k_mat, dtype=np.float64)
    if k.ndim < 2 or k.shape[-1] != 2:
        raise ConfigurationError(f"k_mat must be (..., n_contacts, 2), got {k.shape}")
    with np.errstate(invalid="ignore"):
        # the line K_i d = 0 has the direction (-K_i2, K_i1)
        a = np.nan_to_num(np.arctan2(k[..., 0], -k[..., 1]), nan=0.0)
    both = np.mod(np.concatenate([a, a + np.pi], axis=-1), 2 * np.pi)
    return np.sort(np.where(both >= 2 * np.pi, 0.0, both), axis=-1)


def sector_bisectors(rays: ArrayLike) -> Array:
    """Unit directions (..., S, 2) at the middle of each sector of :func:`sector_rays`."""
    r = np.asarray(rays, dtype=np.float64)
    gaps = np.diff(r, axis=-1, append=r[..., :1] + 2 * np.pi)
    ang = r + 0.5 * gaps
    return np.stack([np.cos(ang), np.sin(ang)], axis=-1)


@dataclass(frozen=True)
class SectorTables:
    """Per-cell sector tables of one sheet (see the module docs).

    Attributes
    ----------
    rays : (n, S) radians
        The sector edges (S = 2 n_contacts); with ``nominal`` one zero column (one
        sector: every direction has the nominal direction's values).
    values : dict of str to (n, S)
        Per path quantity its value in each sector, in the maximised form
        ``sign * value`` (-inf: no value). The velocity margin (directional) is not
        tabled with ``nominal`` False: it is the angle to the nearest ray.
    costs : dict of str to (n, S)
        Per integrand (by edge-value name) its value in each sector (inf: none).
    nominal : bool
        The tables are the scene's nominal direction's values, whatever the move.
    """

    rays: Array
    values: Mapping[str, Array]
    costs: Mapping[str, Array]
    nominal: bool

    @property
    def n_sectors(self) -> int:
        """Sectors per cell."""
        return int(self.rays.shape[1])


def sector_tables(
    engine: Engine,
    theta_deg: ArrayLike,
    *,
    sheet: Sheet,
    direction: str = "move",
    workers: int | None = 1,
) -> SectorTables:
    """The sector tables of cells (every registered path quantity and integrand).

    Parameters
    ----------
    engine : Engine
        Scene, friction and tolerances (two joints).
    theta_deg : array_like (n, 2)
        The cells' joint angles in degrees.
    sheet : Sheet
    direction : {"move", "nominal"}
        "nominal": the values of the scene's nominal direction for every move.
    workers : int, optional
        Threads for the batches of cells (None: every core, at most 8).
    """
    th = np.asarray(theta_deg, dtype=np.float64)
    scene = engine.scene
    if th.ndim != 2 or th.shape[1] != 2 or scene.n_joints != 2:
        raise ConfigurationError(
            f"sector_tables takes (n, 2) joint angles of a two-joint scene, got {th.shape}"
        )
    nominal = direction == "nominal"
    n = th.shape[0]
    s_n = 1 if nominal else 2 * scene.n_contacts
    rays = np.zeros((n, s_n))
    qs = [q for q in PATH_QUANTITIES.values() if nominal or not q.directional]
    fs = integrands()
    values = {q.name: np.full((n, s_n), -np.inf) for q in qs}
    costs = {name: np.full((n, s_n), np.inf) for name in fs}
    chunk = max(min(TABLE_CHUNK, -(-n // worker_count(workers))), 1)

    def work(a: int) -> None:  # bounded memory; batches in threads
        t = np.radians(th[a : a + chunk])
        if nominal:
            d = np.broadcast_to(unit_joint_velocity(scene, None), (t.shape[0], 1, 2))
        else:
            r_a = sector_rays(sliding_velocity_matrix(scene, t, sheet=sheet))
            rays[a : a + chunk] = r_a
            d = sector_bisectors(r_a)
        res = engine.analyse(np.repeat(t, s_n, axis=0), d.reshape(-1, 2), sheet)
        with np.errstate(all="ignore"):
            for q in qs:
                v = q.sign * q.at(res).reshape(-1, s_n)
                values[q.name][a : a + chunk] = np.where(np.isnan(v), -np.inf, v)
            for name, f in fs.items():
                c = np.asarray(f.of(res), dtype=np.float64).reshape(-1, s_n)
                costs[name][a : a + chunk] = np.where(np.isnan(c) | (c < 0), np.inf, c)

    run_chunks(work, list(range(0, n, chunk)), workers=workers)
    for a in (rays, *values.values(), *costs.values()):
        a.setflags(write=False)
    return SectorTables(rays, values, costs, nominal)
