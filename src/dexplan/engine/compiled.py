"""The compiled engine: the mechanics' formulas in numba kernels (:mod:`._kernel`).

It computes exactly the reference's quantities with the same tolerances, one point at a
time in registers, and is tested against :class:`~dexplan.engine.numpy_engine.NumpyEngine`
field by field. It needs numba, and handles scenes of vertex-on-link contacts on the palm
and single-link fingers (every scene a file can describe today).

Examples
--------
>>> import numpy as np
>>> from dexplan.mechanics import DEFAULT_TOLERANCES, Sheet, as_friction
>>> from dexplan.model import default_scene
>>> eng = CompiledEngine(default_scene(), friction=as_friction(0.0, 3), tol=DEFAULT_TOLERANCES)
>>> r = eng.analyse(np.radians([[105.0, 75.0]]), None, Sheet.POS)
>>> int(r.label[0]), round(float(r.mu_max[0]), 4)
(4, 0.4948)
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexplan.engine.base import (
    DEFAULT_CHUNK,
    DirectionalValues,
    Engine,
    MapBlock,
    PointValues,
    run_chunks,
    worker_count,
)
from dexplan.mechanics import QUANTITIES, Friction, Sheet, Tolerances, unit_joint_velocity
from dexplan.mechanics.modes import FORCE_TOL, KINEMATIC_TOL, ModeInputs
from dexplan.mechanics.statics import DET_TOL, ROLLING_TOL
from dexplan.model import Scene, VertexOnLink

__all__ = ["CompiledEngine"]

Array = NDArray[np.float64]


def _kernel() -> Any:
    """dexplan.engine._kernel (imports numba: call only when needed)."""
    from dexplan.engine import _kernel

    return _kernel


def _trig(theta: Array, n_joints: int) -> tuple[Array, Array, int]:
    """np.cos, np.sin of joint angles (..., n_joints) as (n, n_joints) arrays (the values
    the NumPy path computes) and n."""
    t = np.ascontiguousarray(theta, dtype=np.float64).reshape(-1, n_joints)
    return np.cos(t), np.sin(t), t.shape[0]


class CompiledEngine(Engine):
    """The numba kernels of :mod:`dexplan.engine._kernel` behind the engine interface."""

    name = "compiled"
    #: "auto" uses it from this many grid points (512 x 512) on. Its first use in a
    #: process costs ~0.5 s (importing numba, which initialises its NumPy support and with
    #: it scipy.linalg, and loading the cached machine code): what the NumPy path (~2.3 us
    #: per point on 2 cores, ~0.2 us compiled) spends on about this many points. Smaller
    #: maps stay bit-for-bit the reference's.
    auto_min_points = 512 * 512

    def __init__(self, scene: Scene, *, friction: Friction, tol: Tolerances) -> None:
        super().__init__(scene, friction=friction, tol=tol)
        self.kernel = _kernel()
        self.packed = self.kernel.pack_scene(scene, friction=friction, tol=tol)

    @classmethod
    def unavailable_reason(cls) -> str | None:
        if not _kernel().NUMBA_AVAILABLE:
            return (
                "it needs numba, which is not installed (or does not import): install it "
                "with 'pip install numba', or use backend='numpy'"
            )
        return None

    @classmethod
    def unsupported_reason(cls, scene: Scene) -> str | None:
        if scene.n_contacts != 3:
            return f"it handles 3 contacts, got {scene.n_contacts}"
        if not all(c.kind == VertexOnLink.kind for c in scene.contacts):
            kinds = sorted({c.kind for c in scene.contacts})
            return f"it handles vertex-on-link contacts only, got {', '.join(kinds)}"
        return None

    def labels(self, theta: Array, sheet: Sheet) -> NDArray[np.int8]:
        cos_t, sin_t, n = _trig(theta, self.scene.n_joints)
        label = np.empty(n, dtype=np.int8)
        self.kernel.labels_chunk(0, n, sheet.ordinal, cos_t, sin_t, self.packed, label)
        return label.reshape(np.shape(theta)[:-1])

    def _outputs(self, n: int) -> tuple[NDArray[Any], ...]:
        nc, nj = self.scene.n_contacts, self.scene.n_joints
        return tuple(
            np.empty((1, n, *q.trailing_shape(nc, nj)), dtype=np.int8 if q.integer else np.float64)
            for q in QUANTITIES
        )

    def analyse(self, theta: Array, w: Array | None, sheet: Sheet) -> PointValues:
        return self.analyse_unit(theta, unit_joint_velocity(self.scene, w), sheet)

    def analyse_unit(self, theta: Array, unit: Array, sheet: Sheet) -> PointValues:
        """:meth:`analyse` for directions that are unit vectors already (not normalised
        again: a map's joint velocity gives the map kernel's numbers bit for bit)."""
        nj = self.scene.n_joints
        t = np.asarray(theta, dtype=np.float64)
        u = np.asarray(unit, dtype=np.float64)
        shape = np.broadcast_shapes(t.shape, u.shape)
        cos_t, sin_t, n = _trig(np.broadcast_to(t, shape), nj)
        ww = np.ascontiguousarray(np.broadcast_to(u, shape).reshape(-1, nj))
        out = self._outputs(n)
        self.kernel.points_chunk(0, n, sheet.ordinal, cos_t, sin_t, ww, self.packed, out)
        batch = shape[:-1]
        return PointValues(
            **{
                q.name: a[0].reshape(batch + a.shape[2:])
                for q, a in zip(QUANTITIES, out, strict=True)
            }
        )

    def prepare_map(self, block: MapBlock) -> None:
        # compile (first use after installation) or load the cached machine code here,
        # once, before any worker thread calls it
        self.map_chunk(block, 0, 0)

    def map_chunk(self, block: MapBlock, start: int, stop: int) -> None:
        th1, th2 = block.theta1, block.theta2
        trig = (np.cos(th1), np.sin(th1), np.cos(th2), np.sin(th2))
        out = tuple(block.arrays[q.name] for q in QUANTITIES)
        w = np.ascontiguousarray(block.joint_velocity, dtype=np.float64)
        self.kernel.map_chunk(start, stop, block.n2, *trig, w, self.packed, out)

    def _directional(
        self, theta: Array, directions: Array, *, sheet: Sheet, workers: int | None
    ) -> DirectionalValues:
        nc, nj = self.scene.n_contacts, self.scene.n_joints
        n, m = theta.shape[0], directions.shape[0]
        raw = np.ascontiguousarray(directions, dtype=np.float64)
        unit = np.ascontiguousarray(unit_joint_velocity(self.scene, raw))
        n_slots = min(m, self.max_slots)
        margin = np.empty((n, m))
        slot = np.empty((n, m), dtype=np.int8)
        mu, cn, tau = np.empty((n, n_slots)), np.empty((n, n_slots, nc)), np.empty((n, n_slots, nj))
        chunk = max(min(DEFAULT_CHUNK, -(-n // worker_count(workers))), 1)

        def work(a: int) -> None:
            b = min(a + chunk, n)
            cos_t, sin_t, _ = _trig(theta[a:b], nj)
            self.kernel.directions_chunk(
                0, b - a, sheet.ordinal, cos_t, sin_t, raw, unit, self.packed,
                margin[a:b], slot[a:b], mu[a:b], cn[a:b], tau[a:b],
            )  # fmt: skip

        run_chunks(work, list(range(0, n, chunk)), workers=workers)
        return self._with_extra(theta, raw, sheet, margin, slot, (mu, cn, tau))

    def mode_masks(
        self, inputs: ModeInputs, w: Array, mu: Array
    ) -> tuple[NDArray[np.uint64], NDArray[np.bool_]]:
        """The masks of :meth:`Engine.mode_masks` from the kernel
        :func:`dexplan.engine._mode_kernel.masks_chunk` (same flags, same tolerances)."""
        from dexplan.engine import _mode_kernel

        shape = inputs.solvable.shape
        n = int(np.prod(shape))
        k = inputs.wn.shape[-1]
        nj = inputs.jn.shape[-1]
        masks = np.zeros(n, dtype=np.uint64)
        flags = np.zeros(n, dtype=np.bool_)
        _mode_kernel.masks_chunk(
            np.ascontiguousarray(inputs.wn.reshape(n, 3, k)),
            np.ascontiguousarray(inputs.wt.reshape(n, 3, k)),
            np.ascontiguousarray(inputs.jn.reshape(n, k, nj)),
            np.ascontiguousarray(inputs.jt.reshape(n, k, nj)),
            np.ascontiguousarray(inputs.solvable.reshape(n)),
            np.ascontiguousarray(w, dtype=np.float64),
            np.ascontiguousarray(inputs.g, dtype=np.float64),
            np.ascontiguousarray(mu, dtype=np.float64),
            np.array([KINEMATIC_TOL, FORCE_TOL, DET_TOL, ROLLING_TOL]),
            masks,
            flags,
        )
        return masks.reshape(shape), flags.reshape(shape)
