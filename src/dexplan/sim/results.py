"""The results of the MuJoCo replays: :class:`Settle`, :class:`Motion` and
:class:`MuBracket`, frozen dataclasses of read-only arrays with their derived verdicts
and JSON documents (``to_dict``, angles in degrees).

Units: angles in radians and speeds in rad/s in every attribute, except fields named
``*_deg``.

Examples
--------
>>> import numpy as np
>>> b = MuBracket(
...     scene_name="s", sheet="+", theta=np.radians([105.0, 75.0]),
...     joint_velocity=np.array([1.0, 0.0]), speed=5e-4, mu_max=0.4948,
...     mu_max_range=np.array([0.4946, 0.4948]), kind="zero", vanishing_contact=2,
...     low=0.4947, high=0.4948, tol=1e-4, bias=0.0,
...     tested_mu=np.array([0.4947, 0.4948]), sliding_fraction=np.array([0.9, 0.1]))
>>> b.agrees, b.tested_mu.flags.writeable
(True, False)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexplan.errors import ConfigurationError
from dexplan.planning.result import json_float
from dexplan.sim.settings import BRACKET_RTOL, MODE_NAMES, SETTLE_TOL, SLIDING_MAJORITY

__all__ = ["Motion", "MuBracket", "Settle"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]


def _freeze_arrays(result: Any) -> None:
    """Replace every array field of a frozen dataclass by a read-only view of it (no copy:
    the numbers stay the same objects' values, the caller's arrays stay writable)."""
    for f in fields(result):
        value = getattr(result, f.name)
        if isinstance(value, np.ndarray) and value.flags.writeable:
            view = value.view()
            view.setflags(write=False)
            object.__setattr__(result, f.name, view)


def _json_floats(a: Array) -> list[float | None]:
    """An array as a JSON list, NaN and infinities as null."""
    return [json_float(float(v)) for v in a]


def _pose_deg(p: Array) -> list[float]:
    """A pose (x, y, phi radians) as a JSON list with phi in degrees."""
    return [float(p[0]), float(p[1]), float(np.degrees(p[2]))]


def _most_frequent(codes: NDArray[np.int8], n: int) -> tuple[str, ...]:
    """Per column, the name of the most frequent mode code ("-" without samples)."""
    out = []
    for i in range(n):
        if codes.shape[0] == 0:
            out.append("-")
            continue
        vals, counts = np.unique(codes[:, i], return_counts=True)
        out.append(MODE_NAMES[int(vals[np.argmax(counts)])])
    return tuple(out)


# ----------------------------------------------------------------------------
# settle
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Settle:
    """A frictionless settle at one configuration, against dexplan's frictionless forces.

    Attributes
    ----------
    scene_name, sheet : str
    theta : (2,) joint angles (radians)
    predicted_pose, pose : (3,) dexplan's and the simulated pose (x, y, phi radians)
    predicted_normal_forces, normal_forces : (n_contacts,) dexplan's c_n (mu = 0) and
        the simulated normal forces
    normal_forces_at_pose : (n_contacts,) dexplan's formula c_n = -W_n^{-1} g_ext evaluated
        at the simulated pose: what the engine's statics should give exactly
    relative_error : (n_contacts,) |simulated - predicted| / |predicted|
    contact_points : (n_contacts,) int, contact points MuJoCo reports per pair (summed)
    penetration : (n_contacts,) deepest penetration per pair
    residual_speed : float, |object velocity| at the end (should be ~0)
    """

    scene_name: str
    sheet: str
    theta: Array
    predicted_pose: Array
    pose: Array
    predicted_normal_forces: Array
    normal_forces: Array
    normal_forces_at_pose: Array
    relative_error: Array
    contact_points: IntArray
    penetration: Array
    residual_speed: float

    def __post_init__(self) -> None:
        _freeze_arrays(self)

    @property
    def max_relative_error(self) -> float:
        """Largest relative normal-force error."""
        return float(self.relative_error.max())

    def agrees(self, *, tol: float = SETTLE_TOL) -> bool:
        """Every simulated normal force is within ``tol`` (relative) of dexplan's."""
        return bool(self.max_relative_error <= tol)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready document (angles in degrees)."""
        return {
            "scene": self.scene_name,
            "sheet": self.sheet,
            "theta_deg": np.degrees(self.theta).tolist(),
            "predicted_pose": _pose_deg(self.predicted_pose),
            "pose": _pose_deg(self.pose),
            "predicted_normal_forces": self.predicted_normal_forces.tolist(),
            "normal_forces": self.normal_forces.tolist(),
            "normal_forces_at_pose": self.normal_forces_at_pose.tolist(),
            "relative_error": self.relative_error.tolist(),
            "max_relative_error": self.max_relative_error,
            "contact_points": self.contact_points.tolist(),
            "penetration": self.penetration.tolist(),
            "residual_speed": self.residual_speed,
        }


# ----------------------------------------------------------------------------
# a motion along a path
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Motion:
    """A simulated motion of the joints along a path, with dexplan's predictions.

    Per-sample arrays have ``k`` rows (one sample every ``settings.sample_steps`` time
    steps) and per-contact ones ``n_contacts`` columns. A *predicted* quantity is
    dexplan's value (:func:`dexplan.mechanics.analyse`) at the **simulated** joint
    angles of the sample, for its segment's joint direction and ``mu``. Angles in
    radians.

    Attributes
    ----------
    scene_name, sheet : str
    contact_labels : tuple of str, "vertex <k> on <link>" per contact (1-based vertex)
    mu : float
        Friction coefficient once friction is on.
    speed : float
        Commanded joint-space speed (rad/s).
    waypoints : (m, 2) the path driven (radians)
    time : (k,) simulated time (s)
    theta : (k, 2) simulated joint angles
    direction : (k, 2) unit joint-velocity direction of the sample's segment
    travel : (k,) joint-space distance travelled from the start (rad)
    segment : (k,) int, index of the straight segment of the path (collinear moves merged)
    friction : (k,) friction coefficient in effect (it ramps up from 0 over a sliding start)
    friction_on : (k,) bool, friction is at ``mu`` (the ramp is over)
    judged : (k,) bool, the samples whose mode counts: friction on, no transient
        (``settings.transient_time`` after friction came on or the direction last
        changed) and a velocity margin of at least ``mode_tol.margin_deg``
    pose, predicted_pose : (k, 3)
    normal_forces, tangential_forces : (k, n_contacts) simulated c_n and c_t (the
        friction force along t, docs/mechanics.md, "Forces and torques with friction")
    xi : (k, n_contacts) simulated sliding velocity per unit joint speed (dexplan's xi)
    contact_points : (k, n_contacts) int, points MuJoCo reports per pair
    modes : (k, n_contacts) int, simulated mode (:data:`~dexplan.sim.MODE_NAMES`)
    predicted_normal_forces, predicted_tangential_forces, predicted_xi : (k, n_contacts)
        dexplan's all-sliding (3S) forces and sliding velocities
    predicted_modes : (k, n_contacts) int, sign of the predicted xi (+1 / -1, 0 rolling)
    predicted_mu_max : (k,)
    predicted_margin_deg : (k,) dexplan's velocity margin (degrees)
    predicted_sliding : (k,) bool, dexplan predicts all contacts sliding: a valid grasp
        with mu < mu_max
    matches : (k,) bool, the simulated modes agree with the prediction (all sliding with
        the predicted signs where it predicts sliding, otherwise not)
    friction_ratio : (k, n_contacts) |c_t| / (friction c_n), 1 on a sliding contact (NaN
        where separated or frictionless)
    separating_push : (k, n_contacts) estimate of the engine's spurious separating force on
        a sliding contact, friction * friction damping * |sliding speed|: compare it with
        the smallest normal force
    """

    scene_name: str
    sheet: str
    contact_labels: tuple[str, ...]
    mu: float
    speed: float
    waypoints: Array
    time: Array
    theta: Array
    direction: Array
    travel: Array
    segment: IntArray
    friction: Array
    friction_on: NDArray[np.bool_]
    judged: NDArray[np.bool_]
    pose: Array
    predicted_pose: Array
    normal_forces: Array
    tangential_forces: Array
    xi: Array
    contact_points: IntArray
    modes: NDArray[np.int8]
    predicted_normal_forces: Array
    predicted_tangential_forces: Array
    predicted_xi: Array
    predicted_modes: NDArray[np.int8]
    predicted_mu_max: Array
    predicted_margin_deg: Array
    predicted_sliding: NDArray[np.bool_]
    matches: NDArray[np.bool_]
    friction_ratio: Array
    separating_push: Array

    def __post_init__(self) -> None:
        _freeze_arrays(self)

    @property
    def n_samples(self) -> int:
        """Number of samples k."""
        return int(self.time.shape[0])

    @property
    def all_sliding(self) -> NDArray[np.bool_]:
        """(k,) bool: every contact slides in the simulation (either sign)."""
        return np.all(np.abs(self.modes) == 1, axis=-1)

    @property
    def keeps_mode(self) -> bool:
        """Some samples could be judged and every judged sample matches dexplan's
        prediction."""
        return bool(self.judged.any() and np.all(self.matches[self.judged]))

    @property
    def first_mismatch(self) -> int | None:
        """Index of the first judged sample that does not match, None if there is none."""
        bad = np.flatnonzero(self.judged & ~self.matches)
        return int(bad[0]) if bad.size else None

    @property
    def mode_summary(self) -> tuple[str, ...]:
        """Per contact, the most frequent simulated mode over the judged samples."""
        return _most_frequent(self.modes[self.judged], self.modes.shape[1])

    @property
    def predicted_summary(self) -> tuple[str, ...]:
        """Per contact, the most frequent predicted sliding sign over the judged samples."""
        return _most_frequent(self.predicted_modes[self.judged], self.modes.shape[1])

    def sliding_friction_ratio(self) -> Array:
        """(n_contacts,) mean |c_t| / (mu c_n) over the judged samples where the contact
        slides (NaN where it never does): 1 for Coulomb sliding friction."""
        out = np.full(self.modes.shape[1], np.nan)
        for i in range(self.modes.shape[1]):
            sel = self.judged & (np.abs(self.modes[:, i]) == 1)
            vals = self.friction_ratio[sel, i]
            vals = vals[np.isfinite(vals)]
            if vals.size:
                out[i] = float(vals.mean())
        return out

    def force_errors(self) -> tuple[float, float]:
        """(largest |c_n - predicted c_n|, the same relative to the largest predicted c_n)
        over the judged samples where dexplan predicts sliding and the simulation agrees;
        NaN if there are none."""
        sel = self.judged & self.matches & self.predicted_sliding
        if not sel.any():
            return (math.nan, math.nan)
        err = np.abs(self.normal_forces[sel] - self.predicted_normal_forces[sel])
        return (
            float(err.max()),
            float(err.max() / np.abs(self.predicted_normal_forces[sel]).max()),
        )

    def to_dict(self, *, every: int = 1) -> dict[str, Any]:
        """JSON-ready document (angles in degrees; NaN stays NaN for the caller to map).

        ``every`` keeps every ``every``-th sample (and the last) in ``"samples"``; the
        summary always covers all of them.
        """
        if every < 1:
            raise ConfigurationError(f"every must be >= 1, got {every!r}")
        keep = np.unique(np.r_[np.arange(0, self.n_samples, every), self.n_samples - 1])
        keep = keep[keep >= 0]
        abs_err, rel_err = self.force_errors()
        return {
            "scene": self.scene_name,
            "sheet": self.sheet,
            "contacts": list(self.contact_labels),
            "mu": self.mu,
            "speed_deg_s": math.degrees(self.speed),
            "waypoints_deg": np.degrees(self.waypoints).tolist(),
            "keeps_mode": self.keeps_mode,
            "first_mismatch": self._mismatch_dict(),
            "mode_summary": list(self.mode_summary),
            "predicted_summary": list(self.predicted_summary),
            "sliding_friction_ratio": self.sliding_friction_ratio().tolist(),
            "max_normal_force_error": abs_err,
            "max_relative_normal_force_error": rel_err,
            "max_separating_push": float(np.nanmax(self.separating_push))
            if self.n_samples
            else None,
            "samples": self._samples_dict(keep),
        }

    def _mismatch_dict(self) -> dict[str, Any] | None:
        """The ``"first_mismatch"`` entry of :meth:`to_dict`."""
        fm = self.first_mismatch
        if fm is None:
            return None
        return {
            "sample": fm,
            "theta_deg": np.degrees(self.theta[fm]).tolist(),
            "travel_deg": math.degrees(float(self.travel[fm])),
            "modes": [MODE_NAMES[int(v)] for v in self.modes[fm]],
            "predicted_sliding": bool(self.predicted_sliding[fm]),
            "predicted_mu_max": float(self.predicted_mu_max[fm]),
        }

    def _samples_dict(self, keep: IntArray) -> dict[str, Any]:
        """The ``"samples"`` entry of :meth:`to_dict`: the samples ``keep``."""
        return {
            "time": self.time[keep].tolist(),
            "theta_deg": np.degrees(self.theta[keep]).tolist(),
            "travel_deg": np.degrees(self.travel[keep]).tolist(),
            "friction": self.friction[keep].tolist(),
            "judged": self.judged[keep].tolist(),
            "normal_forces": self.normal_forces[keep].tolist(),
            "tangential_forces": self.tangential_forces[keep].tolist(),
            "xi": self.xi[keep].tolist(),
            "modes": [[MODE_NAMES[int(v)] for v in row] for row in self.modes[keep]],
            "predicted_normal_forces": self.predicted_normal_forces[keep].tolist(),
            "predicted_tangential_forces": self.predicted_tangential_forces[keep].tolist(),
            "predicted_xi": self.predicted_xi[keep].tolist(),
            "predicted_mu_max": self.predicted_mu_max[keep].tolist(),
            "predicted_margin_deg": self.predicted_margin_deg[keep].tolist(),
            "predicted_sliding": self.predicted_sliding[keep].tolist(),
            "matches": self.matches[keep].tolist(),
        }


# ----------------------------------------------------------------------------
# a bracket on mu_max
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class MuBracket:
    """Where the simulated mode leaves "all contacts sliding", beside dexplan's mu_max.

    Every evaluation starts from the same frictionless settle a little before
    ``theta``, ramps friction up to the tested mu while the joints move along
    ``joint_velocity`` (a sliding start), and judges the mode over
    ``judge_time`` seconds of motion centred on ``theta``: "all sliding" if at least
    :data:`~dexplan.sim.SLIDING_MAJORITY` of the judged samples have every contact
    sliding with dexplan's signs.

    Attributes
    ----------
    scene_name, sheet : str
    theta : (2,) joint angles (radians) the judged motion is centred on
    joint_velocity : (2,) unit joint direction
    speed : float, joint speed of the evaluations (rad/s)
    mu_max : float, dexplan's mu_max at ``theta``
    mu_max_range : (2,) smallest and largest dexplan mu_max at the simulated joint angles
        once friction is fully on, over every evaluation: the joints move while the
        mode forms, so this is what the simulated switch should be compared with
    kind : {"zero", "pole", "unbounded"}
        What bounds mu_max: a normal force falls to zero (``vanishing_contact``), or the
        forces grow without bound (a pole of the 3S forces: the grasp self-locks; the
        simulation then leaves the mode earlier, when its forces become large, and the
        bracket is only a lower bound).
    vanishing_contact : int or None, 0-based contact whose force vanishes at mu_max
    low, high : float
        The simulated bracket: all sliding at ``low``, not at ``high`` (NaN if no such mu
        was found).
    tol : float, requested bracket width
    bias : float
        Estimated amount by which the engine's separating push on a sliding contact
        (:attr:`Motion.separating_push`) lowers the simulated switch: the push divided
        by how fast the vanishing normal force falls with mu (docs/mechanics.md, "The
        friction bound mu_max").
    tested_mu : (n,) every mu simulated, in order
    sliding_fraction : (n,) fraction of judged samples with every contact sliding with
        dexplan's signs
    """

    scene_name: str
    sheet: str
    theta: Array
    joint_velocity: Array
    speed: float
    mu_max: float
    mu_max_range: Array
    kind: str
    vanishing_contact: int | None
    low: float
    high: float
    tol: float
    bias: float
    tested_mu: Array
    sliding_fraction: Array

    def __post_init__(self) -> None:
        _freeze_arrays(self)

    @property
    def converged(self) -> bool:
        """A bracket no wider than ``tol`` was found."""
        return bool(math.isfinite(self.low) and math.isfinite(self.high)) and (
            self.high - self.low <= self.tol * (1 + BRACKET_RTOL)
        )

    @property
    def consistent(self) -> bool:
        """Every tested mu at or below ``low`` slid and every one at or above ``high`` did
        not: the simulated mode switches once, cleanly, inside the bracket."""
        if not self.converged:
            return False
        slid = self.sliding_fraction >= SLIDING_MAJORITY
        below = self.tested_mu <= self.low
        above = self.tested_mu >= self.high
        return bool(np.all(slid[below]) and not np.any(slid[above]))

    @property
    def estimate(self) -> float:
        """The simulated mu_max: the middle of the bracket."""
        return 0.5 * (self.low + self.high)

    @property
    def agrees(self) -> bool:
        """The bracket is consistent and, widened by its own width and the estimated bias
        on either side, overlaps dexplan's mu_max over the simulated joint angles."""
        if not self.consistent:
            return False
        slack = (self.high - self.low) + (abs(self.bias) if math.isfinite(self.bias) else 0.0)
        return bool(
            self.low - slack <= self.mu_max_range[1] and self.mu_max_range[0] <= self.high + slack
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready document (angles in degrees)."""
        return {
            "scene": self.scene_name,
            "sheet": self.sheet,
            "theta_deg": np.degrees(self.theta).tolist(),
            "joint_velocity": self.joint_velocity.tolist(),
            "speed_deg_s": math.degrees(self.speed),
            "mu_max": self.mu_max,
            "mu_max_range": self.mu_max_range.tolist(),
            "kind": self.kind,
            "vanishing_contact": None
            if self.vanishing_contact is None
            else self.vanishing_contact + 1,
            "low": self.low,
            "high": self.high,
            "estimate": self.estimate,
            "tol": self.tol,
            "bias": self.bias,
            "converged": self.converged,
            "consistent": self.consistent,
            "agrees": self.agrees,
            "tested_mu": self.tested_mu.tolist(),
            "sliding_fraction": self.sliding_fraction.tolist(),
        }
