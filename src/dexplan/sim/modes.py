"""Contact modes in the engine: does MuJoCo do what :func:`dexplan.mechanics.contact_modes`
calls consistent (``dexplan verify --modes``)?

:func:`check_modes` drives the fingers along the joint-velocity direction through the
analysed configuration, with one friction coefficient per contact (set on each contact
*pair*, found by its two geoms, never by list position: :func:`contact_pairs`), and
observes every contact over a short window centred on the analysed joint angles:

* **touching** - MuJoCo reports an active contact for the pair and its normal force is
  above ``mode_tol.separation`` times the force scale; else the contact separates
  (``x``), and its gap ``n . (V_a - p)`` is reported;
* **slip** - the object's velocity minus the hand's at the contact point, along the
  link tangent t = J n (n the link's free-side normal), per unit joint speed;
* a touching contact *slides* when its friction force is on the cone,
  ``|c_t| >= (1 - mode_tol.cone) mu_i c_n``, with the sign of its slip (``+`` / ``-``);
  else it *sticks* (``0``): MuJoCo's soft friction lets a stuck contact creep, so the
  slip speed alone cannot tell a slow slide from a creeping stick, while the friction
  force does (see :class:`~dexplan.sim.ModeTolerances`).

Each sample gets a mode code; the window's most frequent code is the observed mode.
The verdict (:attr:`ModeCheck.agrees`):

* the analysis gives modes: the observed one must be among them, and for a
  determinate mode the simulated forces (fitted over the window and evaluated at the
  analysed joint angles) must match the analysis' to :data:`MODE_FORCE_RTOL`, relative
  to the contact's force;
* the analysis jams (no consistent mode): the engine can then only move through
  contact compliance, so the largest contact force must grow by more than
  :data:`JAM_GROWTH` over the window; the penetration and the force growth are
  reported.

Units: radians and rad/s in arguments and attributes except fields named ``*_deg``.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.errors import ConfigurationError
from dexplan.mechanics import (
    DEFAULT_TOLERANCES,
    Tolerances,
    analyse,
    check_sheet,
    contact_frames,
    external_wrench,
    sheet_geometry,
    world_points,
)
from dexplan.mechanics.friction import as_friction
from dexplan.mechanics.modes import ContactMode, ModeSet, contact_modes, mode_problem
from dexplan.model import Scene
from dexplan.planning.result import json_float
from dexplan.sim.experiments import (
    _check_lead,
    _check_positive,
    _check_speed,
    _check_valid,
    _direction,
    _force_scale,
    _ramp,
)
from dexplan.sim.mjcf import as_configuration
from dexplan.sim.results import _freeze_arrays, _json_floats
from dexplan.sim.settings import (
    DEFAULT_MODE_TOLERANCES,
    DEFAULT_SPEED,
    JUDGE_TIME,
    RAMP_DEG,
    TRAVEL_RTOL,
    ModeTolerances,
    SimSettings,
)
from dexplan.sim.simulation import _Simulation, require_mujoco

__all__ = [
    "DEFAULT_MODE_POINTS",
    "JAM_GROWTH",
    "JAM_SLIP",
    "MODE_FORCE_RTOL",
    "MODE_SETTINGS",
    "ModeCheck",
    "check_modes",
    "contact_pairs",
    "set_contact_friction",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Largest relative error of a determinate mode's simulated forces against the
#: analysis' (per contact, relative to the magnitude of that contact's analysed force;
#: at a separating contact, to the largest contact force).
MODE_FORCE_RTOL: Final = 1e-3

#: Where the analysis finds no consistent mode (a jam), the rigid grasp cannot move: the
#: engine moves only by pressing its soft contacts deeper, so its contact forces keep
#: growing. The largest force must grow by more than this fraction over the judged
#: window (a consistent mode's forces change by ~1e-4 over it, following the
#: configuration; a jam's by tens of percent).
JAM_GROWTH: Final = 0.05

#: The other sign of a jam: the engine's soft friction lets a contact that is inside its
#: cone (sticking by Coulomb's law) slip, in proportion to its force. Where a mode is
#: consistent such a creep stays below ~0.1 of the largest frictionless sliding speed
#: |xi| (measured: 0.003-0.1 at the default points); in a jam the contacts are pushed
#: to hundreds of newtons and "stuck" contacts slip at ~0.3 of it and more.
JAM_SLIP: Final = 0.2

#: The engine settings of the mode check: the defaults with contacts twice as stiff
#: (``solref`` time constant 1e-3 s, ten time steps). The penetration (~1e-5 of the
#: scene's size with the default 2e-3 s) moves the pose and with it the forces by up to
#: 2.2e-3 relative at the worked example (mu = 0.45, the small finger-2 force); the
#: stiffer contacts penetrate a quarter as deep and bring that under 6e-4, below
#: :data:`MODE_FORCE_RTOL`.
MODE_SETTINGS: Final = SimSettings(solref=(0.001, 1.0))

#: The points ``dexplan verify --modes`` checks on the default scene, sheet "+", joint
#: direction (1, 1): (theta_deg, mu), mu one coefficient or one per contact. The worked
#: example below mu_max (0.4948), above it, in its jam and with unequal friction, then
#: other configurations of the valid band below and above their mu_max.
DEFAULT_MODE_POINTS: Final[tuple[tuple[tuple[float, float], tuple[float, ...]], ...]] = (
    ((105.0, 75.0), (0.3,)),
    ((105.0, 75.0), (0.7,)),
    ((105.0, 75.0), (1.5,)),
    ((105.0, 75.0), (0.2, 0.5, 0.3)),
    ((110.0, 80.0), (0.25,)),
    ((110.0, 80.0), (0.8,)),
    ((115.0, 85.0), (0.2,)),
    ((120.0, 85.0), (0.1, 0.15, 0.05)),
    ((120.0, 90.0), (0.8,)),
    ((125.0, 95.0), (0.15,)),
    ((125.0, 100.0), (0.6,)),
    ((130.0, 105.0), (0.2,)),
    ((130.0, 105.0), (0.3, 0.5, 0.4)),
    ((130.0, 110.0), (0.8,)),
)


# ----------------------------------------------------------------------------
# per-contact friction on the contact pairs
# ----------------------------------------------------------------------------


def contact_pairs(model: Any, scene: Scene) -> tuple[int, ...]:
    """The index of each scene contact's pair in a compiled model, found by its two geoms.

    Contact i is the pair that joins the link geom of contact i with the vertex sphere
    ``vertex<i>``, in either order: the pairs' position in the model (MuJoCo keeps its
    own order) and the order of their two geoms play no part.

    Raises
    ------
    ConfigurationError
        If some contact has no pair, or more than one.
    """
    g1 = np.asarray(model.pair_geom1)
    g2 = np.asarray(model.pair_geom2)
    out = []
    for i, c in enumerate(scene.contacts):
        a, b = int(model.geom(c.link).id), int(model.geom(f"vertex{i}").id)
        hits = np.nonzero(((g1 == a) & (g2 == b)) | ((g1 == b) & (g2 == a)))[0]
        if hits.size != 1:
            raise ConfigurationError(
                f"contact {i + 1} ({c.describe()}) has {hits.size} contact pairs in the model"
            )
        out.append(int(hits[0]))
    return tuple(out)


def set_contact_friction(model: Any, pairs: tuple[int, ...], mu: ArrayLike) -> None:
    """Give the pair of contact i the friction coefficient ``mu[i]`` (0: frictionless).

    ``pairs`` is :func:`contact_pairs`. A zero coefficient makes the pair frictionless
    (``condim`` 1: MuJoCo would clamp a zero friction to 1e-5).
    """
    m = np.asarray(mu, dtype=np.float64)
    for i, p in enumerate(pairs):
        if m[i] == 0.0:
            model.pair_dim[p] = 1
        else:
            model.pair_dim[p] = 3
            model.pair_friction[p, :2] = m[i]


def _active_friction(sim: _Simulation) -> Array:
    """Per contact, the sliding friction MuJoCo uses in its active contact (NaN if the
    contact is not active; 0 if frictionless)."""
    out = np.full(sim.scene.n_contacts, np.nan)
    d = sim.data
    for k in range(d.ncon):
        con = d.contact[k]
        i = sim.region_geom.get(int(con.geom2), sim.region_geom.get(int(con.geom1)))
        if i is not None:
            out[i] = float(con.friction[0]) if int(con.dim) >= 3 else 0.0
    return out


# ----------------------------------------------------------------------------
# the result
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class ModeCheck:
    """The engine's contact modes at one configuration, against the analysis'.

    Per-sample arrays have one row per sample of the drive and one column per contact
    (scene order). ``travel`` is the signed joint-space distance from the analysed
    configuration (radians), so the judged window is centred on 0.

    Attributes
    ----------
    scene_name, sheet : str
    theta : (2,) analysed joint angles (radians)
    joint_velocity : (2,) unit joint-velocity direction
    mu : (k,) friction coefficient of each contact
    pair_friction : (k,) the sliding friction MuJoCo used in each contact's active
        contact (read back from the engine; NaN where the contact is never active)
    speed : float, joint-space speed (rad/s)
    analysis_codes : tuple of str
        The consistent modes (empty: the grasp jams).
    analysis_determinate : tuple of bool
        Per consistent mode, whether its forces are unique.
    predicted_normal_forces, predicted_tangential_forces : (k,)
        The analysis' forces of the observed mode (or of the only consistent mode when
        the observed one is not consistent); NaN when not determinate or jammed.
    predicted_slip : (k,)
        The analysis' slip of that mode per unit joint speed (NaN where its twist is not
        unique); at a separating contact the opening speed instead.
    time, travel : (n,)
    joint_angles : (n, 2) simulated joint angles
    pose : (n, 3) simulated object pose (x, y, phi)
    normal, tangential, slip, gap, penetration : (n, k)
        Normal force, friction force along t on the object, slip per unit joint speed,
        gap n . (V_a - p) (negative: penetration) and MuJoCo's deepest penetration.
    active : (n, k) bool, MuJoCo reports an active contact
    codes : tuple of str, the mode code of every sample
    judged : (n,) bool, samples in the observation window
    observed : str, the most frequent code over the window ("" without samples)
    observed_fraction : float, its share of the judged samples
    normal_forces, tangential_forces : (k,)
        Simulated forces fitted (linear in ``travel``) over the window, at travel 0.
    force_error : float
        Largest relative force error against the analysis at ``theta`` (NaN where not
        compared).
    state_force_error : float
        The same against the observed mode's force equations solved with the wrench
        matrices at the simulated state (joint angles and pose of each judged sample),
        fitted over the window at travel 0. Where a contact separates, the engine's
        pose leaves dexplan's three-contact pose of ``theta`` as soon as the mode
        starts, so this is the comparison the verdict uses; elsewhere the two agree.
    penetration_start, penetration_end : float, deepest penetration at the window's ends
    force_start, force_end : float, largest contact force at the window's ends
    force_peak : float, largest contact force over the whole drive
    frictionless_force : float, dexplan's largest frictionless normal force at ``theta``
    compliant_slip : float
        The largest median slip over the window of a contact observed sticking (inside
        its cone), relative to the largest frictionless |xi|: MuJoCo's soft-friction
        creep (0 if no contact sticks).
    """

    scene_name: str
    sheet: str
    theta: Array
    joint_velocity: Array
    mu: Array
    pair_friction: Array
    speed: float
    analysis_codes: tuple[str, ...]
    analysis_determinate: tuple[bool, ...]
    predicted_normal_forces: Array
    predicted_tangential_forces: Array
    predicted_slip: Array
    time: Array
    travel: Array
    joint_angles: Array
    pose: Array
    normal: Array
    tangential: Array
    slip: Array
    gap: Array
    penetration: Array
    active: NDArray[np.bool_]
    codes: tuple[str, ...]
    judged: NDArray[np.bool_]
    observed: str
    observed_fraction: float
    normal_forces: Array
    tangential_forces: Array
    force_error: float
    state_force_error: float
    penetration_start: float
    penetration_end: float
    force_start: float
    force_end: float
    force_peak: float
    frictionless_force: float
    compliant_slip: float

    def __post_init__(self) -> None:
        _freeze_arrays(self)

    @property
    def jam(self) -> bool:
        """The analysis finds no consistent mode."""
        return not self.analysis_codes

    @property
    def force_growth(self) -> float:
        """Relative growth of the largest contact force over the window."""
        return self.force_end / self.force_start - 1.0 if self.force_start > 0 else math.nan

    @property
    def mode_agrees(self) -> bool:
        """The observed mode is consistent; for a jam, the engine moves only through its
        compliance (forces growing by over JAM_GROWTH, or contacts inside their cone
        slipping faster than JAM_SLIP)."""
        if self.jam:
            return bool(self.force_growth > JAM_GROWTH or self.compliant_slip > JAM_SLIP)
        return self.observed in self.analysis_codes

    @property
    def forces_compared(self) -> bool:
        """A force comparison was made (the observed mode is consistent and determinate)."""
        return math.isfinite(self.force_error)

    @property
    def forces_agree(self) -> bool:
        """Forces within :data:`MODE_FORCE_RTOL` (True where no comparison applies)."""
        return not self.forces_compared or self.state_force_error <= MODE_FORCE_RTOL

    @property
    def friction_mapped(self) -> bool:
        """Every active contact used its own coefficient (to float32 rounding or better)."""
        seen = np.isfinite(self.pair_friction)
        return bool(np.allclose(self.pair_friction[seen], self.mu[seen], rtol=1e-6, atol=0.0))

    @property
    def agrees(self) -> bool:
        """Mode and forces agree, and every contact got its own friction."""
        return self.mode_agrees and self.forces_agree and self.friction_mapped

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (angles in degrees; no per-sample arrays)."""
        sel = self.judged
        return {
            "scene": self.scene_name,
            "sheet": self.sheet,
            "theta_deg": np.degrees(self.theta).tolist(),
            "joint_velocity": self.joint_velocity.tolist(),
            "mu": self.mu.tolist(),
            "pair_friction": _json_floats(self.pair_friction),
            "speed": self.speed,
            "analysis_modes": list(self.analysis_codes),
            "analysis_determinate": list(self.analysis_determinate),
            "jam": self.jam,
            "observed": self.observed,
            "observed_fraction": self.observed_fraction,
            "judged_samples": int(sel.sum()),
            "predicted_normal_forces": _json_floats(self.predicted_normal_forces),
            "predicted_tangential_forces": _json_floats(self.predicted_tangential_forces),
            "normal_forces": _json_floats(self.normal_forces),
            "tangential_forces": _json_floats(self.tangential_forces),
            "force_error": json_float(self.force_error),
            "state_force_error": json_float(self.state_force_error),
            "predicted_slip": _json_floats(self.predicted_slip),
            "slip": _json_floats(np.median(self.slip[sel], axis=0)) if sel.any() else None,
            "penetration_start": self.penetration_start,
            "penetration_end": self.penetration_end,
            "force_start": self.force_start,
            "force_end": self.force_end,
            "force_growth": json_float(self.force_growth),
            "force_peak": self.force_peak,
            "frictionless_force": self.frictionless_force,
            "compliant_slip": self.compliant_slip,
            "mode_agrees": self.mode_agrees,
            "forces_agree": self.forces_agree,
            "friction_mapped": self.friction_mapped,
            "agrees": self.agrees,
        }


# ----------------------------------------------------------------------------
# the analysis side
# ----------------------------------------------------------------------------


def _mode_slip(scene: Scene, theta: Array, w: Array, sheet: str, mode: ContactMode) -> Array:
    """The analysis' slip (per unit joint speed) of ``mode`` at each contact; at a
    separating contact its opening speed; NaN if the twist is not unique."""
    k = scene.n_contacts
    if mode.twist_family.shape[0]:
        return np.full(k, np.nan)
    p = mode_problem(scene, theta, w, sheet=sheet)
    q = mode.twist / np.array([p.length, p.length, 1.0])
    out = np.empty(k)
    for i, ch in enumerate(mode.code):
        if ch == "x":
            out[i] = (float(p.wn[:, i] @ q) - float(p.bn[i])) * p.length
        else:
            out[i] = (float(p.wt[:, i] @ q) - float(p.bt[i])) * p.length
    return out


def _predicted(
    scene: Scene, theta: Array, w: Array, sheet: str, modes: ModeSet, observed: str
) -> tuple[Array, Array, Array]:
    """(c_n, c_t, slip) of the observed mode if consistent, else of the only consistent
    mode; NaN where there is none or its forces are not unique."""
    k = scene.n_contacts
    nan = np.full(k, np.nan)
    pick = [m for m in modes.modes if m.code == observed]
    if not pick and len(modes.modes) == 1:
        pick = list(modes.modes)
    if not pick:
        return nan, nan.copy(), nan.copy()
    m = pick[0]
    slip = _mode_slip(scene, theta, w, sheet, m)
    if m.normal_forces is None or m.tangential_forces is None:
        return nan, nan.copy(), slip
    return np.array(m.normal_forces), np.array(m.tangential_forces), slip


def _force_error(cn: Array, ct: Array, pn: Array, pt: Array) -> float:
    """Largest per-contact force error relative to that contact's analysed force (the
    largest contact force where the analysed one is 0)."""
    mag = np.hypot(pn, pt)
    if not np.all(np.isfinite(mag)):
        return math.nan
    ref = np.where(mag > 0, mag, float(mag.max()))
    return float((np.hypot(cn - pn, ct - pt) / ref).max())


# ----------------------------------------------------------------------------
# the engine side
# ----------------------------------------------------------------------------


def _gaps(sim: _Simulation) -> Array:
    """Per contact, n . (V_a - p): the contact vertex's distance from its link's line."""
    scene, d = sim.scene, sim.data
    theta = sim.theta()
    x, y, phi = (float(v) for v in d.qpos[sim.object_q])
    f = contact_frames(scene, theta)
    vx, vy = world_points(x, y, math.cos(phi), math.sin(phi), sim.offsets[:, 0], sim.offsets[:, 1])
    n, p = f.normal, f.base
    return np.asarray((vx - p[:, 0]) * n[:, 0] + (vy - p[:, 1]) * n[:, 1])


def _sample_codes(
    normal: Array,
    tangential: Array,
    slip: Array,
    active: NDArray[np.bool_],
    mu: Array,
    force_scale: float,
    mode_tol: ModeTolerances,
) -> tuple[str, ...]:
    """The mode code of every sample (see the module's docstring)."""
    separated = ~active | (normal <= mode_tol.separation * force_scale)
    on_cone = np.abs(tangential) >= (1.0 - mode_tol.cone) * mu * normal
    letters = np.where(separated, "x", np.where(on_cone, np.where(slip > 0, "+", "-"), "0"))
    return tuple("".join(row) for row in letters)


def _fit_at_zero(travel: Array, values: Array) -> Array:
    """Per column, the least-squares line through (travel, values) evaluated at 0."""
    if travel.size == 0:
        return np.full(values.shape[1], np.nan)
    if travel.size == 1 or np.ptp(travel) == 0:
        return np.asarray(values.mean(axis=0))
    a = np.stack([np.ones_like(travel), travel], axis=-1)
    coef, *_ = np.linalg.lstsq(a, values, rcond=None)
    return np.asarray(coef[0])


def check_modes(
    scene: Scene,
    theta: ArrayLike,
    *,
    sheet: str = "+",
    mu: float | ArrayLike,
    joint_velocity: ArrayLike | None = None,
    speed: float = DEFAULT_SPEED,
    lead: float = math.radians(RAMP_DEG),
    window: float = JUDGE_TIME,
    settings: SimSettings = MODE_SETTINGS,
    mode_tol: ModeTolerances = DEFAULT_MODE_TOLERANCES,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> ModeCheck:
    """Observe the contact modes in MuJoCo at one configuration and compare them with
    :func:`dexplan.mechanics.contact_modes`.

    The object is placed at dexplan's pose a little before ``theta`` (against the
    joint direction) and settled without friction; the joints are then driven at
    ``speed`` along the direction, friction ramping up from 0 to each contact's
    coefficient over the first ``lead``, so that after ``settings.transient_time`` the
    judged window of ``window`` seconds is centred on ``theta``.

    Parameters
    ----------
    scene : Scene
    theta : (2,) joint angles (radians) of a valid grasp on ``sheet``
    sheet : {"+", "-"}
    mu : float or (k,)
        One friction coefficient, or one per contact (scene contact order).
    joint_velocity : (2,), optional
        The joint-velocity direction (default: the scene's nominal one).
    speed : float
        Joint-space speed (rad/s).
    lead : float
        Joint-space distance of the friction ramp (radians, > 0).
    window : float
        Duration of the judged window (s).
    settings, mode_tol, tol
        Engine settings, sample classification and the validity check of ``theta``.

    Returns
    -------
    ModeCheck

    Raises
    ------
    ConfigurationError
        If MuJoCo is missing, an argument is out of range or the window's start is
        not a valid grasp on ``sheet``.
    """
    require_mujoco()
    sh = check_sheet(sheet)
    th = as_configuration(scene, theta)
    mu_vec = np.array(as_friction(mu, scene.n_contacts).coefficients, dtype=np.float64)
    w = _direction(scene, joint_velocity)
    v = _check_speed(speed)
    _check_lead(lead)
    lead = _check_positive(lead, "friction ramp lead")
    win = _check_positive(window, "observation window")
    modes = contact_modes(scene, th, w, mu_vec, sheet=sh)

    s = settings
    before = lead + (s.transient_time + 0.5 * win) * v
    total = before + 0.5 * win * v
    th0 = th - before * w
    _check_valid(scene, th0, sh, tol)
    sim = _Simulation(scene, th0, sh, s)
    pairs = contact_pairs(sim.model, scene)
    sim.set_friction(0.0)
    sim.place(th0, sheet_geometry(scene, th0, sheet=sh).pose)
    sim.hold(s.settle_time)

    n_steps = max(1, round(total / (v * s.timestep)))
    rows: list[tuple[Any, ...]] = []
    used = np.full(scene.n_contacts, np.nan)
    k = 0
    while k < n_steps:
        steps = min(s.sample_steps, n_steps - k)
        reach = (k + 0.5 * steps) / n_steps * total
        set_contact_friction(sim.model, pairs, mu_vec * _ramp(min(reach / lead, 1.0)))
        k += steps
        sim.step_towards(th0 + w * (total * k / n_steps), steps)
        smp = sim.measure()
        if reach >= lead:
            seen = _active_friction(sim)
            used = np.where(np.isfinite(seen), seen, used)
        rows.append((smp, _gaps(sim), float(total * k / n_steps - before)))
    samples = [r[0] for r in rows]
    time = np.array([x.time for x in samples])
    travel = np.array([r[2] for r in rows])
    rate = np.linalg.norm(np.array([x.joint_rate for x in samples]), axis=-1)
    rate = np.where(rate > 0, rate, v)[:, None]
    normal = np.array([x.normal for x in samples])
    tangential = np.array([x.tangential for x in samples])
    slip = np.array([x.slip for x in samples]) / rate
    counts = np.array([x.counts for x in samples])
    pen = np.array([x.penetration for x in samples])
    active = counts > 0
    codes = _sample_codes(normal, tangential, slip, active, mu_vec, _force_scale(scene), mode_tol)
    # the window: past the friction ramp and the transient (travel is a sum of chunk
    # fractions, so its first judged value may fall short of the bound by rounding)
    judged = travel >= -0.5 * win * v * (1 + TRAVEL_RTOL) - TRAVEL_RTOL * total
    window_codes = [c for c, j in zip(codes, judged, strict=True) if j]
    if window_codes:
        observed, count = Counter(window_codes).most_common(1)[0]
        fraction = count / len(window_codes)
    else:
        observed, fraction = "", 0.0
    pn, pt, pslip = _predicted(scene, th, w, sh, modes, observed)
    cn = _fit_at_zero(travel[judged], normal[judged])
    ct = _fit_at_zero(travel[judged], tangential[judged])
    consistent = observed in modes.codes
    idx = np.nonzero(judged)[0]
    err = _force_error(cn, ct, pn, pt) if consistent else math.nan
    joint_angles = np.array([x.theta for x in samples])
    poses = np.array([x.pose for x in samples])
    state_err = math.nan
    if consistent and math.isfinite(err):
        at = [_forces_at_state(scene, joint_angles[i], poses[i], observed, mu_vec) for i in idx]
        if all(a is not None for a in at):
            dn = normal[idx] - np.array([a[0] for a in at if a is not None])
            dt = tangential[idx] - np.array([a[1] for a in at if a is not None])
            en = _fit_at_zero(travel[idx], dn)
            et = _fit_at_zero(travel[idx], dt)
            state_err = _force_error(pn + en, pt + et, pn, pt)
    force = np.hypot(normal, tangential).max(axis=-1)
    r0 = analyse(scene, th, sheet=sh, mu=0.0, joint_velocity=w, tol=tol)
    creep = 0.0
    if observed and "0" in observed:
        med = np.abs(np.median(slip[judged], axis=0))
        xi_max = float(np.abs(r0.xi).max())
        creep = max(float(med[i]) for i, ch in enumerate(observed) if ch == "0") / xi_max
    first, last = (int(idx[0]), int(idx[-1])) if idx.size else (len(samples) - 1,) * 2
    return ModeCheck(
        scene_name=scene.name,
        sheet=sh,
        theta=th,
        joint_velocity=w,
        mu=mu_vec,
        pair_friction=used,
        speed=v,
        analysis_codes=modes.codes,
        analysis_determinate=tuple(m.determinate for m in modes.modes),
        predicted_normal_forces=pn,
        predicted_tangential_forces=pt,
        predicted_slip=pslip,
        time=time,
        travel=travel,
        joint_angles=joint_angles,
        pose=poses,
        normal=normal,
        tangential=tangential,
        slip=slip,
        gap=np.array([r[1] for r in rows]),
        penetration=pen,
        active=active,
        codes=codes,
        judged=judged,
        observed=observed,
        observed_fraction=fraction,
        normal_forces=cn,
        tangential_forces=ct,
        force_error=err,
        state_force_error=state_err,
        penetration_start=float(pen[first].max()),
        penetration_end=float(pen[last].max()),
        force_start=float(force[first]),
        force_end=float(force[last]),
        force_peak=float(force.max()),
        frictionless_force=float(np.abs(r0.normal_forces).max()),
        compliant_slip=creep,
    )


def _forces_at_state(
    scene: Scene, theta: Array, pose: Array, code: str, mu: Array
) -> tuple[Array, Array] | None:
    """The mode's force equations solved with the wrench matrices at the given joint
    angles and object pose (not necessarily dexplan's pose of ``theta``): (c_n, c_t), or
    None if the mode's forces are not unique there."""
    n = contact_frames(scene, theta).normal
    t = np.stack([-n[:, 1], n[:, 0]], axis=-1)
    rx, ry = world_points(
        0.0,
        0.0,
        math.cos(pose[2]),
        math.sin(pose[2]),
        *np.array([c.offset(scene.object) for c in scene.contacts]).T,
    )
    wn = np.stack([n[:, 0], n[:, 1], rx * n[:, 1] - ry * n[:, 0]])
    wt = np.stack([t[:, 0], t[:, 1], rx * t[:, 1] - ry * t[:, 0]])
    cols, unknown = [], []
    for i, ch in enumerate(code):
        if ch == "x":
            continue
        s = {"+": 1.0, "-": -1.0, "0": 0.0}[ch]
        cols.append(wn[:, i] - mu[i] * s * wt[:, i] if ch != "0" else wn[:, i])
        unknown.append(("n", i))
        if ch == "0":
            cols.append(wt[:, i])
            unknown.append(("t", i))
    if len(cols) != 3:
        return None
    e = np.stack(cols, axis=-1)
    if abs(np.linalg.det(e)) < 1e-12:
        return None
    x = np.linalg.solve(e, -external_wrench(scene))
    cn, ct = np.zeros(len(code)), np.zeros(len(code))
    for val, (kind, i) in zip(x, unknown, strict=True):
        if kind == "n":
            cn[i] = val
            if code[i] in "+-":
                ct[i] = -mu[i] * (1.0 if code[i] == "+" else -1.0) * val
        else:
            ct[i] = val
    return cn, ct
