"""The reference engine: :mod:`dexplan.mechanics` in NumPy, on chunks of points.

Examples
--------
>>> import numpy as np
>>> from dexplan.mechanics import DEFAULT_TOLERANCES, Sheet, as_friction
>>> from dexplan.model import default_scene
>>> eng = NumpyEngine(default_scene(), friction=as_friction(0.0, 3), tol=DEFAULT_TOLERANCES)
>>> v = eng.directional(np.radians([[105.0, 75.0]]), np.array([[1.0, 1.0], [2.0, 2.0],
...                     [-1.0, -1.0]]), sheet=Sheet.POS, workers=1)
>>> v.slot.tolist()  # (1, 1) and (2, 2) share their sign pattern, hence their slot
[[0, 0, 1]]
>>> round(float(v.per_direction(lambda f: f.mu_max)[0, 1]), 4)
0.4948
"""

from __future__ import annotations

from dataclasses import fields, replace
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
from dexplan.mechanics import (
    QUANTITIES,
    SHEETS,
    Sheet,
    analyse,
    analyse_geometry,
    grasp_labels,
    motion_of,
    sheet_geometry,
    sliding_velocity_matrix,
    unit_joint_velocity,
)

__all__ = ["NumpyEngine"]

Array = NDArray[np.float64]


class NumpyEngine(Engine):
    """:mod:`dexplan.mechanics` itself: the reference the other engines are tested against."""

    name = "numpy"
    auto_min_points = 0  # the reference: "auto" falls back to it for any work

    def labels(self, theta: Array, sheet: Sheet) -> NDArray[np.int8]:
        return np.asarray(grasp_labels(self.scene, theta, sheet=sheet, tol=self.tol))

    def analyse(self, theta: Array, w: Array | None, sheet: Sheet) -> PointValues:
        r = analyse(
            self.scene, theta, sheet=sheet, mu=self.friction, joint_velocity=w, tol=self.tol
        )
        return PointValues.of(r)

    def analyse_both(
        self, theta: Array, w_a: Array, w_b: Array, sheet: Sheet
    ) -> tuple[PointValues, PointValues]:
        # the pose once, then the rest for both sets of directions: the same numbers as
        # two calls, as every step after the pose is elementwise
        g = sheet_geometry(self.scene, theta, sheet=sheet)
        two: dict[str, Any] = {
            f.name: np.broadcast_to(v, (2, *np.shape(v)))
            for f in fields(g)
            if isinstance(v := getattr(g, f.name), np.ndarray) and f.name != "length"
        }
        w = unit_joint_velocity(self.scene, np.stack([w_a, w_b]))
        r = analyse_geometry(
            self.scene, replace(g, **two), friction=self.friction, w=w, tol=self.tol
        )
        both = PointValues.of(r)
        return both.take(0), both.take(1)

    def map_chunk(self, block: MapBlock, start: int, stop: int) -> None:
        n2 = block.n2
        flat = np.arange(start, stop)
        theta = np.stack([block.theta1[flat // n2], block.theta2[flat % n2]], axis=-1)
        for sheet in SHEETS:
            g = sheet_geometry(self.scene, theta, sheet=sheet)
            r = analyse_geometry(
                self.scene, g, friction=self.friction, w=block.joint_velocity, tol=self.tol
            )
            s = sheet.ordinal
            for q in QUANTITIES:
                block.arrays[q.name][s, start:stop] = getattr(r, q.name)
            block.arrays["pose"][s, start:stop, 2] = np.degrees(r.pose[:, 2])

    def _directional(
        self, theta: Array, directions: Array, *, sheet: Sheet, workers: int | None
    ) -> DirectionalValues:
        """See :meth:`Engine.directional`. At each point, every direction's sign pattern
        of xi = K d is found from K; the first direction with each pattern is evaluated by
        :func:`~dexplan.mechanics.analyse` for its unit vector, and the margin of every
        direction comes from K by the analysis' formula. A direction on which a contact
        rolls (or any at a point without a pose) is evaluated on its own."""
        scene, tol = self.scene, self.tol
        n, m = theta.shape[0], directions.shape[0]
        nc, nj = scene.n_contacts, scene.n_joints
        n_slots = min(m, self.max_slots)
        margin = np.empty((n, m))
        slot = np.empty((n, m), dtype=np.int8)
        mu, cn, tau = np.empty((n, n_slots)), np.empty((n, n_slots, nc)), np.empty((n, n_slots, nj))
        bits = 1 << np.arange(nc)
        chunk = max(min(DEFAULT_CHUNK, -(-n // worker_count(workers))), 1)

        def work(a: int) -> None:
            b = min(a + chunk, n)
            th = theta[a:b]
            k_mat = sliding_velocity_matrix(scene, th, sheet=sheet)  # (c, nc, nj)
            # every (direction, point) pair: (m, c, nc) and (m, c)
            xi, _, rolling, marg = motion_of(k_mat, directions[:, None, :], tol.rolling)
            solvable = np.isfinite(k_mat).all((-2, -1))
            margin[a:b].T[...] = np.where(solvable, marg, np.nan)
            # pattern code per (direction, point); -1 where a contact rolls (or no pose)
            code = np.where(rolling | ~np.isfinite(xi).all(-1), -1, (xi > 0) @ bits)
            # the direction whose values each (direction, point) takes: the first one with
            # its pattern at that point (itself where a contact rolls)
            source = np.broadcast_to(np.arange(m)[:, None], code.shape).copy()
            for c in range(1 << nc):  # a loop over the sign patterns
                has = code == c
                source[has] = np.broadcast_to(has.argmax(axis=0), code.shape)[has]
            source[:, ~solvable] = 0  # no pose: one slot of NaN for every direction
            # slots in the order of the evaluations' directions; beyond n_slots: apart (-1)
            own = source == np.arange(m)[:, None]  # (m, c): the evaluated directions
            rank = np.cumsum(own, axis=0) - 1
            got = np.take_along_axis(rank, source, axis=0)  # (m, c)
            slot[a:b].T[...] = np.where(got < n_slots, got, -1)
            d_eval, p_eval = np.nonzero(own & (rank < n_slots))
            for e in range(0, d_eval.size, DEFAULT_CHUNK):  # bounded memory
                sel = slice(e, e + DEFAULT_CHUNK)
                r = self.analyse(th[p_eval[sel]], directions[d_eval[sel]], sheet)
                rows, cols = a + p_eval[sel], rank[d_eval[sel], p_eval[sel]]
                mu[rows, cols] = r.mu_max
                cn[rows, cols] = r.normal_forces
                tau[rows, cols] = r.joint_torques

        run_chunks(work, list(range(0, n, chunk)), workers=workers)
        return self._with_extra(theta, directions, sheet, margin, slot, (mu, cn, tau))
