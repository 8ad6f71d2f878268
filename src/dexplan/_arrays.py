"""Read-only arrays: what every result dataclass holds.

Examples
--------
>>> a = [1, 2]
>>> frozen_copy(a).flags.writeable, frozen_copy(a).dtype.name
(False, 'float64')
>>> import numpy as np
>>> b = np.zeros(2)
>>> read_only_view(b).flags.writeable, b.flags.writeable  # the caller's array stays writable
(False, True)
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

__all__ = ["frozen_copy", "read_only_view"]


def frozen_copy(a: ArrayLike, dtype: DTypeLike = np.float64) -> NDArray[Any]:
    """A read-only copy of ``a`` as ``dtype`` (float64 unless told)."""
    arr = np.array(a, dtype=dtype)
    arr.setflags(write=False)
    return arr


def read_only_view(a: NDArray[Any]) -> NDArray[Any]:
    """``a`` itself if already read-only, else a read-only view of it (no copy; the
    caller's array is left writable)."""
    if a.flags.writeable:
        a = a.view()
        a.setflags(write=False)
    return a
