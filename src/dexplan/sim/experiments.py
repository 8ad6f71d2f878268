"""The experiments of the MuJoCo check: :func:`settle`, :func:`slide`,
:func:`bracket_mu_max` and :func:`replay_path`, and how they drive the joints along a
path and compare every sample with dexplan.

Every experiment starts the same way (:func:`_start`): the start must be a valid grasp;
the object is placed at dexplan's pose and settled without friction. A drive along a
path (:func:`_run`) then moves the joints at constant joint-space speed through the
waypoints, ramping friction up over a *sliding start* (the first ``lead`` of the
distance), records a sample every ``settings.sample_steps`` steps, and compares each
with dexplan's prediction at the simulated joint angles.

Units: joint angles, distances and speeds in radians (rad/s) in every argument.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.errors import ConfigurationError
from dexplan.mechanics import (
    DEFAULT_TOLERANCES,
    VALID,
    Tolerances,
    analyse,
    check_sheet,
    contact_frames,
    external_wrench,
    sheet_geometry,
    unit_joint_velocity,
    why_invalid,
    world_points,
)
from dexplan.model import Scene
from dexplan.planning import Plan
from dexplan.sim.mjcf import as_configuration
from dexplan.sim.results import Motion, MuBracket, Settle
from dexplan.sim.settings import (
    BRACKET_RTOL,
    BRACKET_SPEED,
    BRACKET_START,
    BRACKET_TOL,
    DEFAULT_MODE_TOLERANCES,
    DEFAULT_SETTINGS,
    DEFAULT_SLIDE_DEG,
    DEFAULT_SPEED,
    DIRECTION_TOL,
    FRICTIONLESS_LEAD,
    JUDGE_TIME,
    MAX_EVALUATIONS,
    POLE_PROBE,
    POLE_RATIO,
    RAMP_DEG,
    SEPARATE,
    SLIDING_MAJORITY,
    STICK,
    TRAVEL_RTOL,
    ModeTolerances,
    SimSettings,
)
from dexplan.sim.simulation import _Sample, _Simulation, _State, require_mujoco

__all__ = ["bracket_mu_max", "replay_path", "settle", "slide"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

# ----------------------------------------------------------------------------
# argument checks
# ----------------------------------------------------------------------------


def _check_valid(scene: Scene, theta: Array, sheet: str, tol: Tolerances) -> None:
    """ConfigurationError unless ``theta`` is a valid grasp on ``sheet``."""
    reason = why_invalid(scene, np.degrees(theta), sheet=sheet, tol=tol)
    if reason != "valid":
        t1, t2 = np.degrees(theta)
        raise ConfigurationError(
            f"theta = ({t1:g}, {t2:g}) deg is not a valid grasp on sheet '{sheet}' ({reason}); "
            "the simulation starts from a valid grasp"
        )


def _direction(scene: Scene, joint_velocity: ArrayLike | None) -> Array:
    """One unit joint-velocity direction, shape (n_joints,) (default: the nominal one)."""
    w = unit_joint_velocity(scene, joint_velocity)
    if w.shape != (scene.n_joints,):
        raise ConfigurationError(
            f"joint velocity must be one direction of shape ({scene.n_joints},), "
            f"got shape {w.shape}"
        )
    return w


def _check_speed(speed: float) -> float:
    """A joint speed (rad/s) as a positive finite float, else ConfigurationError."""
    v = float(speed)
    if not math.isfinite(v) or v <= 0:
        raise ConfigurationError(f"joint speed must be positive and finite (rad/s), got {speed!r}")
    return v


def _check_positive(value: float, name: str) -> float:
    """``value`` as a positive finite float, else ConfigurationError naming it."""
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise ConfigurationError(f"{name} must be positive and finite, got {value!r}")
    return v


def _check_mu(mu: float) -> float:
    """A friction coefficient as a finite float >= 0, else ConfigurationError."""
    m = float(mu)
    if not math.isfinite(m) or m < 0:
        raise ConfigurationError(f"friction coefficient mu must be finite and >= 0, got {mu!r}")
    return m


def _check_lead(lead: float) -> None:
    """ConfigurationError unless the friction ramp's distance is finite and >= 0."""
    if not math.isfinite(lead) or lead < 0:
        raise ConfigurationError(f"lead distance must be >= 0, got {lead!r}")


# ----------------------------------------------------------------------------
# the start, and settle
# ----------------------------------------------------------------------------


def _start(
    scene: Scene, theta: Array, sheet: str, settings: SimSettings, tol: Tolerances
) -> tuple[_Simulation, Array]:
    """A simulation placed at dexplan's pose and settled without friction."""
    _check_valid(scene, theta, sheet, tol)
    sim = _Simulation(scene, theta, sheet, settings)
    pose = sheet_geometry(scene, theta, sheet=sheet).pose
    sim.set_friction(0.0)
    sim.place(theta, pose)
    sim.hold(settings.settle_time)
    return sim, pose


def _contact_labels(scene: Scene) -> tuple[str, ...]:
    """Per contact, its short name (``'vertex 1 on finger1'``)."""
    return tuple(c.describe() for c in scene.contacts)


def _force_scale(scene: Scene) -> float:
    """The scene's force scale: object weight plus external force (1 if both are 0)."""
    return float(np.linalg.norm(external_wrench(scene)[:2])) or 1.0


def _forces_at_pose(scene: Scene, theta: Array, pose: Array) -> Array:
    """dexplan's frictionless c_n = -W_n^{-1} g_ext with the object at ``pose`` (any pose,
    not necessarily the one of ``theta``)."""
    n = contact_frames(scene, theta).normal
    off = np.array([c.offset(scene.object) for c in scene.contacts])
    rx, ry = world_points(0.0, 0.0, math.cos(pose[2]), math.sin(pose[2]), off[:, 0], off[:, 1])
    wn = np.stack([n[:, 0], n[:, 1], rx * n[:, 1] - ry * n[:, 0]])
    return np.asarray(-np.linalg.solve(wn, external_wrench(scene)))


def settle(
    scene: Scene,
    theta: ArrayLike,
    *,
    sheet: str,
    settings: SimSettings = DEFAULT_SETTINGS,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> Settle:
    """Place the object at dexplan's pose, settle it without friction, compare normal forces.

    Parameters
    ----------
    scene : Scene
    theta : (2,) joint angles (radians) of a valid grasp on ``sheet``
    sheet : {"+", "-"}
    settings : SimSettings
    tol : Tolerances
        Used to check that the grasp is valid.

    Returns
    -------
    Settle

    Raises
    ------
    ConfigurationError
        If MuJoCo is missing or ``theta`` is not a valid grasp on ``sheet``.
    """
    require_mujoco()
    sh = check_sheet(sheet)
    th = as_configuration(scene, theta)
    sim, pose = _start(scene, th, sh, settings, tol)
    smp = sim.measure()
    predicted = analyse(scene, th, sheet=sh).frictionless_normal_forces
    vel = np.array(sim.data.qvel[sim.object_v])
    return Settle(
        scene_name=scene.name,
        sheet=sh,
        theta=th,
        predicted_pose=pose,
        pose=smp.pose,
        predicted_normal_forces=np.asarray(predicted),
        normal_forces=smp.normal,
        normal_forces_at_pose=_forces_at_pose(scene, th, smp.pose),
        relative_error=np.abs(smp.normal - predicted) / np.abs(predicted),
        contact_points=smp.counts,
        penetration=smp.penetration,
        residual_speed=float(np.linalg.norm(vel)),
    )


# ----------------------------------------------------------------------------
# driving the joints along a path
# ----------------------------------------------------------------------------


def _segments(waypoints: Array) -> list[tuple[Array, Array]]:
    """Straight pieces (start, end) of a polyline, zero-length and collinear joins merged."""
    pts = [waypoints[0]]
    for p in waypoints[1:]:
        if np.linalg.norm(p - pts[-1]) > 0:
            pts.append(p)
    out: list[tuple[Array, Array]] = []
    for p in pts[1:]:
        if out:
            a, b = out[-1]
            d0 = (b - a) / np.linalg.norm(b - a)
            d1 = (p - b) / np.linalg.norm(p - b)
            if float(d0 @ d1) >= 1.0 - DIRECTION_TOL:
                out[-1] = (a, p)
                continue
        out.append((out[-1][1] if out else pts[0], p))
    return out


def _ramp(x: float) -> float:
    """Friction ramp profile over the lead (0 -> 1): zero for the first
    :data:`~dexplan.sim.FRICTIONLESS_LEAD`, then a smoothstep (no jump in its rate at
    either end)."""
    u = min(max((x - FRICTIONLESS_LEAD) / (1.0 - FRICTIONLESS_LEAD), 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)


@dataclass(frozen=True)
class _Leg:
    """A straight piece of a drive (joint angles, radians)."""

    start: Array
    end: Array
    ramp: tuple[float, float] | None  # friction ramps over this leg (fractions of mu)
    new_direction: bool  # the joint direction changes at its start (a transient follows)


def _legs(waypoints: Array, lead: float) -> list[_Leg]:
    """Split a polyline into legs: over the first ``lead`` of arc length friction ramps up
    from 0 to mu, after it friction is on."""
    legs: list[_Leg] = []
    done = 0.0
    for a, b in _segments(waypoints):
        length = float(np.linalg.norm(b - a))
        first = True
        if done < lead:
            if done + length > lead:
                mid = a + (b - a) * ((lead - done) / length)
                legs.append(_Leg(a, mid, (done / lead, 1.0), True))
                a, first = mid, False
            else:
                legs.append(_Leg(a, b, (done / lead, (done + length) / lead), True))
                done += length
                continue
            done = lead
        legs.append(_Leg(a, b, None, first))
    return legs


@dataclass(frozen=True)
class _Drive:
    """The samples of a drive along a path, with the drive's state at each (k rows).

    Attributes
    ----------
    samples : list of _Sample
    direction : (k, n_joints) unit joint direction of the sample's leg
    travel : (k,) joint-space distance travelled (radians)
    segment : (k,) index of the straight segment
    friction : (k,) friction coefficient during the sample's chunk of steps
    settled : (k,) past the transient of the last event (friction on, or a corner)
    """

    samples: list[_Sample]
    direction: Array
    travel: Array
    segment: IntArray
    friction: Array
    settled: NDArray[np.bool_]


def _drive(sim: _Simulation, waypoints: Array, *, mu: float, speed: float, lead: float) -> _Drive:
    """Drive a settled simulation along ``waypoints`` at ``speed``, friction ramping up to
    ``mu`` over the first ``lead`` of the distance, and sample it."""
    s = sim.settings
    samples: list[_Sample] = []
    dirs: list[Array] = []
    travel: list[float] = []
    seg_idx: list[int] = []
    fric: list[float] = []
    settled: list[bool] = []
    done = 0.0
    seg = -1
    event_time, wait = sim.data.time, s.transient_time
    ramping = lead > 0
    for leg in _legs(waypoints, lead):
        vec = leg.end - leg.start
        length = float(np.linalg.norm(vec))
        unit = vec / length
        if leg.new_direction:
            seg += 1
        if leg.new_direction and seg > 0:
            event_time, wait = sim.data.time, s.corner_time
        if leg.ramp is None and ramping:
            event_time, wait = sim.data.time, max(s.transient_time, wait)
            ramping = False
        n = max(1, round(length / (speed * s.timestep)))
        k = 0
        while k < n:
            steps = min(s.sample_steps, n - k)
            if leg.ramp is None:
                now = mu
            else:  # the ramp's friction at the middle of this chunk
                r0, r1 = leg.ramp
                now = mu * _ramp(r0 + (r1 - r0) * (k + 0.5 * steps) / n)
            sim.set_friction(now)
            k += steps
            sim.step_towards(leg.start + vec * (k / n), steps)
            smp = sim.measure()
            samples.append(smp)
            dirs.append(unit)
            travel.append(done + length * k / n)
            seg_idx.append(seg)
            fric.append(now if leg.ramp is not None else mu)
            # half a step: the sample times are sums of steps, equal to the wait's end
            # only up to rounding
            settled.append(smp.time - event_time >= wait - 0.5 * s.timestep)
        done += length
    return _Drive(
        samples=samples,
        direction=np.array(dirs),
        travel=np.array(travel),
        segment=np.array(seg_idx, dtype=np.int64),
        friction=np.array(fric),
        settled=np.array(settled),
    )


def _simulated_modes(
    normal: Array,
    tangential: Array,
    slip: Array,
    counts: IntArray,
    friction: Array,
    force_scale: float,
    mode_tol: ModeTolerances,
) -> NDArray[np.int8]:
    """Per sample and contact: separated, sliding (the sign of its slip) or sticking (see
    :class:`~dexplan.sim.ModeTolerances`); ``friction`` is (k, 1)."""
    separated = (counts == 0) | (normal <= mode_tol.separation * force_scale)
    on_cone = np.abs(tangential) >= (1.0 - mode_tol.cone) * friction * normal
    return np.where(separated, SEPARATE, np.where(on_cone, np.sign(slip), STICK)).astype(np.int8)


def _friction_ratio(normal: Array, tangential: Array, friction: Array) -> Array:
    """|c_t| / (friction c_n), NaN where separated or frictionless; ``friction`` is (k, 1)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(
            (normal > 0) & (friction > 0),
            np.abs(tangential) / (friction * np.where(normal > 0, normal, 1.0)),
            np.nan,
        )


def _run(
    sim: _Simulation,
    waypoints: Array,
    *,
    sheet: str,
    mu: float,
    speed: float,
    lead: float,
    mode_tol: ModeTolerances,
    tol: Tolerances,
) -> Motion:
    """Drive a settled simulation along ``waypoints`` and compare every sample with dexplan."""
    scene = sim.scene
    dr = _drive(sim, waypoints, mu=mu, speed=speed, lead=lead)
    samples = dr.samples
    theta = np.array([x.theta for x in samples])
    with np.errstate(invalid="ignore", divide="ignore"):  # forces are inf on a pole of beta
        r = analyse(scene, theta, sheet=sheet, mu=mu, joint_velocity=dr.direction, tol=tol)
    normal = np.array([x.normal for x in samples])
    tangential = np.array([x.tangential for x in samples])
    slip = np.array([x.slip for x in samples])
    counts = np.array([x.counts for x in samples])
    rate = np.linalg.norm(np.array([x.joint_rate for x in samples]), axis=-1)
    rate = np.where(rate > 0, rate, speed)[:, None]
    fric_now = dr.friction[:, None]
    modes = _simulated_modes(
        normal, tangential, slip, counts, fric_now, _force_scale(scene), mode_tol
    )
    pred_modes = np.sign(np.where(np.isfinite(r.xi), r.xi, 0.0)).astype(np.int8)
    pred_sliding = (r.label == VALID) & (mu < r.mu_max) & np.all(pred_modes != 0, axis=-1)
    same = np.all(modes == pred_modes, axis=-1)
    fric_on = dr.friction == mu
    if lead > 0:
        fric_on &= dr.travel >= lead * (1 - TRAVEL_RTOL)
    judged = fric_on & dr.settled & ~(r.velocity_margin_deg < mode_tol.margin_deg)
    return Motion(
        scene_name=scene.name,
        sheet=sheet,
        contact_labels=_contact_labels(scene),
        mu=mu,
        speed=speed,
        waypoints=waypoints,
        time=np.array([x.time for x in samples]),
        theta=theta,
        direction=dr.direction,
        travel=dr.travel,
        segment=dr.segment,
        friction=dr.friction,
        friction_on=fric_on,
        judged=judged,
        pose=np.array([x.pose for x in samples]),
        predicted_pose=r.pose,
        normal_forces=normal,
        tangential_forces=tangential,
        xi=slip / rate,
        contact_points=counts,
        modes=modes,
        predicted_normal_forces=r.normal_forces,
        predicted_tangential_forces=r.tangential_forces,
        predicted_xi=r.xi,
        predicted_modes=pred_modes,
        predicted_mu_max=r.mu_max,
        predicted_margin_deg=r.velocity_margin_deg,
        predicted_sliding=pred_sliding,
        matches=np.where(pred_sliding, same, ~same),
        friction_ratio=_friction_ratio(normal, tangential, fric_now),
        separating_push=fric_now * sim.settings.friction_damping * np.abs(slip),
    )


# ----------------------------------------------------------------------------
# slide
# ----------------------------------------------------------------------------


def slide(
    scene: Scene,
    theta: ArrayLike,
    *,
    sheet: str,
    mu: float,
    joint_velocity: ArrayLike | None = None,
    distance: float = math.radians(DEFAULT_SLIDE_DEG),
    speed: float = DEFAULT_SPEED,
    lead: float = math.radians(RAMP_DEG),
    settings: SimSettings = DEFAULT_SETTINGS,
    mode_tol: ModeTolerances = DEFAULT_MODE_TOLERANCES,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> Motion:
    """Settle at ``theta``, switch friction on and drive the joints straight along a direction.

    Parameters
    ----------
    scene : Scene
    theta : (2,) joint angles (radians) of a valid grasp on ``sheet``
    sheet : {"+", "-"}
    mu : float
        Friction coefficient (>= 0).
    joint_velocity : (2,), optional
        Direction of the joint motion (default: the scene's nominal one).
    distance : float
        Joint-space distance driven with friction on (radians).
    speed : float
        Joint-space speed (rad/s).
    lead : float
        Joint-space distance (radians) over which friction ramps up from 0 to ``mu``
        before the drive of ``distance`` starts: a *sliding start* (default
        :data:`~dexplan.sim.RAMP_DEG` degrees). 0 switches friction on at rest (the
        contacts stick first, then break loose).
    settings : SimSettings
    mode_tol : ModeTolerances
    tol : Tolerances

    Returns
    -------
    Motion

    Raises
    ------
    ConfigurationError
        If MuJoCo is missing, an argument is out of range or ``theta`` is not a valid
        grasp on ``sheet``.
    """
    require_mujoco()
    sh = check_sheet(sheet)
    th = as_configuration(scene, theta)
    m = _check_mu(mu)
    w = _direction(scene, joint_velocity)
    dist = _check_positive(distance, "slide distance")
    v = _check_speed(speed)
    _check_lead(lead)
    sim, _ = _start(scene, th, sh, settings, tol)
    return _run(
        sim,
        np.array([th, th + (lead + dist) * w]),
        sheet=sh,
        mu=m,
        speed=v,
        lead=lead,
        mode_tol=mode_tol,
        tol=tol,
    )


# ----------------------------------------------------------------------------
# bracketing mu_max
# ----------------------------------------------------------------------------


def _bound_kind(
    scene: Scene, theta: Array, sheet: str, w: Array, mu_max: float, speed: float, damping: float
) -> tuple[str, int | None, float]:
    """(kind, vanishing contact, bias) of dexplan's mu_max (see :class:`MuBracket`)."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        r0 = analyse(scene, theta, sheet=sheet, mu=0.0, joint_velocity=w)
        below = analyse(scene, theta, sheet=sheet, mu=mu_max * (1 - POLE_PROBE), joint_velocity=w)
        above = analyse(scene, theta, sheet=sheet, mu=mu_max * (1 + POLE_PROBE), joint_velocity=w)
    scale = float(np.abs(r0.normal_forces).max())
    if float(np.abs(below.normal_forces).max()) > POLE_RATIO * scale:
        return "pole", None, math.nan
    i = int(np.argmin(np.abs(below.normal_forces)))
    slope = float(below.normal_forces[i] - above.normal_forces[i]) / (2 * POLE_PROBE * mu_max)
    push = mu_max * damping * abs(float(below.xi[i])) * speed
    return "zero", i, (push / slope if slope > 0 else math.nan)


def _initial_bracket(mu_max: float, low: float | None, high: float | None) -> tuple[float, float]:
    """The bracket to start from: ``low`` and ``high``, or mu_max -/+ BRACKET_START."""
    if (low is None or high is None) and not 0 < mu_max < math.inf:
        raise ConfigurationError(
            f"dexplan's mu_max at this configuration is {mu_max:g}: nothing to bracket "
            "(give low and high to bracket anyway)"
        )
    lo = (1 - BRACKET_START) * mu_max if low is None else float(low)
    hi = (1 + BRACKET_START) * mu_max if high is None else float(high)
    if not (0 <= lo < hi < math.inf):
        raise ConfigurationError(f"need 0 <= low < high, got low = {lo!r}, high = {hi!r}")
    return lo, hi


class _Evaluations:
    """The simulations of one bracket: each restarts from the same settled state, drives
    along ``waypoints`` at the tested mu and records how much of it slid."""

    def __init__(
        self,
        sim: _Simulation,
        waypoints: Array,
        *,
        sheet: str,
        speed: float,
        lead: float,
        mode_tol: ModeTolerances,
        tol: Tolerances,
    ) -> None:
        self.sim = sim
        self.state: _State = sim.save()
        self.waypoints = waypoints
        self.sheet, self.speed, self.lead = sheet, speed, lead
        self.mode_tol, self.tol = mode_tol, tol
        self.tested: list[float] = []
        self.fractions: list[float] = []
        self.mu_max_seen: list[Array] = []

    def __len__(self) -> int:
        return len(self.tested)

    def slides(self, mu: float) -> bool:
        """Simulate at ``mu``: do at least :data:`SLIDING_MAJORITY` of the judged samples
        have every contact sliding with dexplan's signs?"""
        self.sim.restore(self.state)
        mo = _run(
            self.sim,
            self.waypoints,
            sheet=self.sheet,
            mu=mu,
            speed=self.speed,
            lead=self.lead,
            mode_tol=self.mode_tol,
            tol=self.tol,
        )
        sel = mo.judged
        ok = np.all(mo.modes[sel] == mo.predicted_modes[sel], axis=-1)
        frac = float(ok.mean()) if ok.size else 0.0
        self.tested.append(mu)
        self.fractions.append(frac)
        self.mu_max_seen.append(mo.predicted_mu_max[mo.friction_on])
        return frac >= SLIDING_MAJORITY


def _search(
    ev: _Evaluations, lo: float, hi: float, width: float, max_evaluations: int
) -> tuple[float | None, float | None]:
    """Widen [lo, hi] until it slides at lo and not at hi, then bisect it down to
    ``width``: the final (low, high), each None if no such mu was found."""
    found_lo = found_hi = False
    step = hi - lo
    while len(ev) < max_evaluations and not (found_lo and found_hi):
        if not found_lo:
            if ev.slides(lo):
                found_lo = True
            else:  # not sliding even at low: it is a new high, look lower
                hi, found_hi = lo, True
                if lo == 0.0:
                    break
                lo = max(lo - step, 0.0)
                step *= 2
                continue
        if not found_hi:
            if not ev.slides(hi):
                found_hi = True
            else:  # still sliding at high: it is a new low, look higher
                lo = hi
                hi = hi + step
                step *= 2
    while (
        found_lo and found_hi and hi - lo > width * (1 + BRACKET_RTOL) and len(ev) < max_evaluations
    ):
        mid = 0.5 * (lo + hi)
        if ev.slides(mid):
            lo = mid
        else:
            hi = mid
    return (lo if found_lo else None), (hi if found_hi else None)


def bracket_mu_max(
    scene: Scene,
    theta: ArrayLike,
    *,
    sheet: str,
    joint_velocity: ArrayLike | None = None,
    low: float | None = None,
    high: float | None = None,
    tol: float = BRACKET_TOL,
    speed: float = BRACKET_SPEED,
    lead: float = math.radians(RAMP_DEG),
    judge_time: float = JUDGE_TIME,
    max_evaluations: int = MAX_EVALUATIONS,
    settings: SimSettings = DEFAULT_SETTINGS,
    mode_tol: ModeTolerances = DEFAULT_MODE_TOLERANCES,
    geometry_tol: Tolerances = DEFAULT_TOLERANCES,
) -> MuBracket:
    """Bisect on mu for where the simulated mode leaves "all three contacts sliding".

    Parameters
    ----------
    scene : Scene
    theta : (2,) joint angles (radians) of a valid grasp on ``sheet``
    sheet : {"+", "-"}
    joint_velocity : (2,), optional
        Direction of the joint motion (default: the scene's nominal one).
    low, high : float, optional
        Initial bracket (default: dexplan's mu_max -/+ 2 %, widened until the
        simulation slides at ``low`` and does not at ``high``).
    tol : float
        Stop when ``high - low <= tol``.
    speed : float
        Joint speed of every evaluation (rad/s).
    lead : float
        Joint-space distance of the friction ramp (radians).
    judge_time : float
        Duration of the judged motion (s).
    max_evaluations : int
        Bound on the number of simulations.
    settings, mode_tol, geometry_tol
        Simulation settings, mode classification and the validity check of ``theta``.

    Returns
    -------
    MuBracket

    Raises
    ------
    ConfigurationError
        If MuJoCo is missing, the start is not a valid grasp, or dexplan's mu_max at
        ``theta`` is 0 (a rolling contact) or unbounded and no ``low``/``high`` are given.
    """
    require_mujoco()
    sh = check_sheet(sheet)
    th = as_configuration(scene, theta)
    w = _direction(scene, joint_velocity)
    v = _check_speed(speed)
    width = _check_positive(tol, "bracket tolerance tol")
    jt = _check_positive(judge_time, "judge_time")
    _check_lead(lead)
    mm = float(analyse(scene, th, sheet=sh, joint_velocity=w, tol=geometry_tol).mu_max)
    lo, hi = _initial_bracket(mm, low, high)
    # start far enough before theta that the judged window is centred on it
    after = 0.5 * jt * v
    before = lead + (settings.transient_time + 0.5 * jt) * v
    th0 = th - before * w
    sim, _ = _start(scene, th0, sh, settings, geometry_tol)
    ev = _Evaluations(
        sim,
        np.array([th0, th + after * w]),
        sheet=sh,
        speed=v,
        lead=lead,
        mode_tol=mode_tol,
        tol=geometry_tol,
    )
    found_lo, found_hi = _search(ev, lo, hi, width, max_evaluations)
    seen = np.concatenate(ev.mu_max_seen) if ev.mu_max_seen else np.array([mm])
    seen = seen[np.isfinite(seen)]
    if 0 < mm < math.inf:
        kind, vanishing, bias = _bound_kind(scene, th, sh, w, mm, v, settings.friction_damping)
    else:
        kind, vanishing, bias = ("zero" if mm == 0 else "unbounded"), None, math.nan
    return MuBracket(
        scene_name=scene.name,
        sheet=sh,
        theta=th,
        joint_velocity=w,
        speed=v,
        mu_max=mm,
        mu_max_range=np.array([seen.min(), seen.max()]) if seen.size else np.array([mm, mm]),
        kind=kind,
        vanishing_contact=vanishing,
        low=math.nan if found_lo is None else found_lo,
        high=math.nan if found_hi is None else found_hi,
        tol=width,
        bias=bias,
        tested_mu=np.array(ev.tested),
        sliding_fraction=np.array(ev.fractions),
    )


# ----------------------------------------------------------------------------
# replaying a plan
# ----------------------------------------------------------------------------


def _plan_waypoints(scene: Scene, path: Plan | ArrayLike, sheet: str | None) -> tuple[Array, str]:
    """The waypoints (radians) and sheet of a plan, or of plain waypoints on ``sheet``."""
    if isinstance(path, Plan):
        pts = np.radians(np.asarray(path.theta_deg, dtype=np.float64))
        if sheet is not None and check_sheet(sheet) != path.sheet:
            raise ConfigurationError(f"sheet {sheet!r} does not match the plan's {path.sheet!r}")
        sh = check_sheet(path.sheet)
    else:
        if sheet is None:
            raise ConfigurationError("sheet is required when the path is given as waypoints")
        sh = check_sheet(sheet)
        pts = np.asarray(path, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != scene.n_joints or not np.all(np.isfinite(pts)):
        raise ConfigurationError(
            f"path waypoints must be finite and of shape (k, {scene.n_joints}), got {pts.shape}"
        )
    if pts.shape[0] < 2 or not _segments(pts):
        raise ConfigurationError("a path needs at least two distinct waypoints")
    return pts, sh


def replay_path(
    scene: Scene,
    path: Plan | ArrayLike,
    *,
    mu: float,
    sheet: str | None = None,
    speed: float = DEFAULT_SPEED,
    lead: float = math.radians(RAMP_DEG),
    settings: SimSettings = DEFAULT_SETTINGS,
    mode_tol: ModeTolerances = DEFAULT_MODE_TOLERANCES,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> Motion:
    """Drive the joints along a planned path and compare the contacts with the planned mode.

    The joints move at constant joint-space speed through the waypoints; along each
    straight segment dexplan plans all three contacts sliding with the signs of xi for
    that segment's direction (for ``mu`` below mu_max). :attr:`Motion.keeps_mode` says
    whether the simulation keeps that mode along the whole path (samples within
    ``settings.transient_time`` of a change of direction are not judged: the contacts
    whose sliding direction reverses must pass through sticking), and
    :attr:`Motion.first_mismatch` where it first does not.

    Parameters
    ----------
    scene : Scene
    path : dexplan.planning.Plan or array_like (k, 2)
        A plan (its waypoints ``theta_deg`` and sheet are used) or waypoints in radians.
    mu : float
        Friction coefficient of the replay.
    sheet : {"+", "-"}, optional
        Required for plain waypoints; must match a Plan's sheet if given.
    speed : float
        Joint-space speed (rad/s).
    lead : float
        Joint-space distance of the friction ramp at the start (radians; 0: friction on
        from rest).
    settings, mode_tol, tol
        As for :func:`slide`.

    Returns
    -------
    Motion

    Raises
    ------
    ConfigurationError
        If MuJoCo is missing, an argument is out of range or the path does not start at
        a valid grasp.
    """
    require_mujoco()
    pts, sh = _plan_waypoints(scene, path, sheet)
    m = _check_mu(mu)
    v = _check_speed(speed)
    _check_lead(lead)
    sim, _ = _start(scene, pts[0], sh, settings, tol)
    return _run(sim, pts, sheet=sh, mu=m, speed=v, lead=lead, mode_tol=mode_tol, tol=tol)
