"""Shared geometry of the mechanics: the two pose sheets, angle wrapping, joint-angle
checks and the one rigid transform of object points.

Examples
--------
>>> Sheet("+") is Sheet.POS, Sheet.NEG.ordinal, f"{Sheet.NEG}", [Sheet.POS]
(True, 1, '-', ['+'])
>>> import numpy as np
>>> x, y = world_points(1.0, 2.0, np.cos(np.pi / 2), np.sin(np.pi / 2), 1.0, 0.0)
>>> float(x.round(12)), float(y)
(1.0, 3.0)
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.errors import ConfigurationError

__all__ = [
    "SHEETS",
    "Sheet",
    "as_joint_angles",
    "check_sheet",
    "rotate",
    "world_points",
    "wrap_angle",
]

Array = NDArray[np.float64]


class Sheet(StrEnum):
    """The two pose sheets, told apart by the sign of det W_n (docs/mechanics.md, pose).

    A ``Sheet`` is its text form, ``"+"`` or ``"-"`` (it compares, hashes and prints as
    that string), so either may be passed wherever a sheet is asked for. ``ordinal`` is its
    position (0 for "+", 1 for "-") in arrays with a sheet axis, ``file_key`` its suffix in
    ``maps.npz`` keys (``label_pos``, ``label_neg``).
    """

    POS = "+"
    NEG = "-"

    def __repr__(self) -> str:
        # the one text form everywhere, reprs of containers included
        return repr(self.value)

    @property
    def ordinal(self) -> int:
        """0 for sheet "+", 1 for sheet "-"."""
        return 0 if self is Sheet.POS else 1

    @property
    def file_key(self) -> str:
        """``"pos"`` or ``"neg"``: the sheet's suffix in ``maps.npz``."""
        return "pos" if self is Sheet.POS else "neg"

    @property
    def det_sign(self) -> float:
        """The sign of det W_n on this sheet."""
        return 1.0 if self is Sheet.POS else -1.0

    @property
    def det_relation(self) -> str:
        """``"det W_n > 0"`` or ``"det W_n < 0"``: the sheet in words, for figures."""
        return f"det W_n {'>' if self is Sheet.POS else '<'} 0"


#: Both sheets, in ordinal order.
SHEETS: tuple[Sheet, Sheet] = (Sheet.POS, Sheet.NEG)


def check_sheet(sheet: Any) -> Sheet:
    """``sheet`` as a :class:`Sheet` ("+" or "-"), else raise ConfigurationError."""
    if isinstance(sheet, str) and sheet in SHEETS:
        return Sheet(sheet)
    raise ConfigurationError(f"sheet must be '+' or '-', got {sheet!r}")


def wrap_angle(angle: ArrayLike) -> Array:
    """Wrap radians to (-pi, pi].

    Examples
    --------
    >>> wrap_angle([np.pi, -np.pi, 3 * np.pi / 2]).round(6).tolist()
    [3.141593, 3.141593, -1.570796]
    """
    a = np.asarray(angle, dtype=np.float64)
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def as_joint_angles(theta: ArrayLike, n_joints: int) -> Array:
    """Validate joint angles (radians) as a float array of shape (..., n_joints).

    Raises
    ------
    ConfigurationError
        If the last axis does not have one entry per joint or a value is not finite.
    """
    t = np.asarray(theta, dtype=np.float64)
    if t.ndim == 0 or t.shape[-1] != n_joints:
        raise ConfigurationError(
            f"joint angles (theta) must have shape (..., {n_joints}), got shape {t.shape}"
        )
    if not np.all(np.isfinite(t)):
        bad = t[~np.isfinite(t)].ravel()[0]
        raise ConfigurationError(f"joint angles (theta) must be finite, got {float(bad)!r}")
    return t


def rotate(cos_phi: Any, sin_phi: Any, vx: Any, vy: Any) -> tuple[Any, Any]:
    """R(phi) (vx, vy): the rotation of object-frame vectors into the world."""
    return cos_phi * vx - sin_phi * vy, sin_phi * vx + cos_phi * vy


def world_points(x: Any, y: Any, cos_phi: Any, sin_phi: Any, wx: Any, wy: Any) -> tuple[Any, Any]:
    """World positions (x, y) + R(phi) w of object points w (relative to the centre of mass).

    The one rigid transform of the code base: poses, contact points, drawings and the
    simulator all place the object with it.
    """
    rx, ry = rotate(cos_phi, sin_phi, wx, wy)
    return x + rx, y + ry
