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

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.errors import ConfigurationError

__all__ = ["sector_bisectors", "sector_rays"]

Array = NDArray[np.float64]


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
