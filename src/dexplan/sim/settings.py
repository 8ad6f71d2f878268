"""Settings of the MuJoCo replays: engine settings, how samples are classified, and the
named constants (mode codes, tolerances, speeds) of the experiments.

Units: joint angles and speeds in radians (rad/s), except names ending in ``_DEG``.

Examples
--------
>>> DEFAULT_SETTINGS.friction_damping, MODE_NAMES[SLIDE_NEGATIVE]
(0.6, 'slide-')
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

__all__ = [
    "BRACKET_RTOL",
    "BRACKET_SPEED",
    "BRACKET_START",
    "BRACKET_TOL",
    "DEFAULT_MODE_TOLERANCES",
    "DEFAULT_SETTINGS",
    "DEFAULT_SLIDE_DEG",
    "DEFAULT_SPEED",
    "DIRECTION_TOL",
    "FRICTIONLESS_LEAD",
    "JUDGE_TIME",
    "MAX_EVALUATIONS",
    "MODE_NAMES",
    "POLE_PROBE",
    "POLE_RATIO",
    "RAMP_DEG",
    "SEPARATE",
    "SETTLE_TOL",
    "SLIDE_NEGATIVE",
    "SLIDE_POSITIVE",
    "SLIDING_MAJORITY",
    "STICK",
    "TRAVEL_RTOL",
    "ModeTolerances",
    "SimSettings",
]

# ----------------------------------------------------------------------------
# mode codes
# ----------------------------------------------------------------------------

#: Per-contact mode codes of a simulated (or predicted) sample.
SLIDE_POSITIVE: Final = 1  # slides along the contact tangent t (xi > 0)
SLIDE_NEGATIVE: Final = -1  # slides against t (xi < 0)
STICK: Final = 0  # rolls / sticks (xi = 0)
SEPARATE: Final = 2  # no contact force
MODE_NAMES: Final = {1: "slide+", -1: "slide-", 0: "stick", 2: "separate"}

# ----------------------------------------------------------------------------
# settle
# ----------------------------------------------------------------------------

#: Largest relative normal-force error of a frictionless settle that counts as agreement.
#: The engine's soft contacts penetrate by ~1e-5 of the scene's size, which moves the
#: pose and changes the forces by ~6e-4 relative on the default scene (at the simulated
#: pose the statics agree to ~1e-7); 1e-2 flags a wrong model, not that.
SETTLE_TOL: Final = 1e-2

# ----------------------------------------------------------------------------
# driving the joints
# ----------------------------------------------------------------------------

#: Default joint speed of slides and plan replays (rad/s): about the fastest drive that
#: keeps the quasi-static mode near mu_max (faster drives add inertial and
#: friction-damping forces that shift the mode switch), and fast enough that the
#: engine's friction saturates at the cone (it is viscous at very low sliding speeds).
DEFAULT_SPEED: Final = 0.002

#: Default joint-space distance of a slide, degrees ("a few degrees").
DEFAULT_SLIDE_DEG: Final = 1.0

#: Joint-space distance (degrees) of the friction ramp of a sliding start: friction
#: grows from 0 to mu while the contacts already slide in the predicted directions.
#: A step in friction, or a ramp much shorter than this, jerks the contacts (one of
#: them sticks or separates for ~0.4 s); the ramp is a distance, not a time, because
#: what matters is how fast the forces change compared with the sliding speeds.
RAMP_DEG: Final = 0.02

#: Fraction of a sliding start's lead distance driven without friction before the
#: friction ramp begins: the joints start with a step in velocity, and the object
#: takes ~0.05 s to follow it; friction that arrives during that jerk sticks a contact.
FRICTIONLESS_LEAD: Final = 0.25

#: Two consecutive path segments whose unit directions differ by less than this (a
#: dot product 1 - DIRECTION_TOL) are one straight segment: waypoints of a grid plan
#: along one move direction are collinear up to rounding of their degree values.
DIRECTION_TOL: Final = 1e-9

#: Relative rounding allowed when the distance travelled is compared with the lead: the
#: travel is a sum of leg lengths and chunk fractions, so the sample at the end of the
#: ramp may fall short of the lead by a few ulps; 1e-12 covers that and no real step.
TRAVEL_RTOL: Final = 1e-12

# ----------------------------------------------------------------------------
# bracketing mu_max
# ----------------------------------------------------------------------------

#: Default width of the final bisection bracket on mu: about the accuracy of the
#: simulated mode switch at :data:`BRACKET_SPEED` (measured: the bracket lies within
#: ~1e-4 of dexplan's mu_max on four scenes); a narrower bracket would resolve the
#: engine's own speed-dependent bias, not mu_max.
BRACKET_TOL: Final = 1e-4

#: Relative slack on the bracket width when it is compared with the requested one: the
#: bisection halves an interval, and the halves of a bracket meant to end exactly at
#: the tolerance may exceed it by rounding; 1e-9 is far above that and far below 1.
BRACKET_RTOL: Final = 1e-9

#: Half-width of the default initial bracket, relative to dexplan's mu_max (mu_max -/+
#: 2 %): the simulated switch lies within ~1e-4 of mu_max on the scenes measured (see
#: :data:`BRACKET_TOL`), so this holds it with room to spare and leaves few bisection
#: steps; a bracket that does not hold it is widened.
BRACKET_START: Final = 0.02

#: Default joint speed of the bracket's evaluations (rad/s): slower than
#: :data:`DEFAULT_SPEED`, so that the joint angles (hence mu_max) hardly move while the
#: mode forms (mu_max of the default scene changes by 7e-3 per degree) and the
#: separating push (proportional to the speed) stays small. The simulated switch on
#: the default scene moves down by ~1.5e-4 per 1e-3 rad/s of speed (measured at
#: 5e-4, 1e-3 and 2e-3 rad/s); much slower drives (2.5e-4) meet the viscous regime.
BRACKET_SPEED: Final = 5e-4

#: Duration (s) over which the bracket judges the mode after the transient.
JUDGE_TIME: Final = 0.5

#: Default bound on the simulations of one bracket: from the default initial bracket
#: (:data:`BRACKET_START`) down to :data:`BRACKET_TOL` takes about ten on the default
#: scene; 30 leaves room for widening a bracket that does not hold the switch.
MAX_EVALUATIONS: Final = 30

#: Fraction of the judged samples that must have every contact sliding with dexplan's
#: signs for an evaluation to count as "all sliding". Next to the switch a vanishing
#: contact flickers between sliding and separated; a majority vote puts the switch
#: in the middle of that band.
SLIDING_MAJORITY: Final = 0.5

#: mu_max is a *pole* of the 3S forces (a root of beta = det(W_n - mu W_t Xi): the grasp
#: self-locks and every force grows without bound as mu -> mu_max) rather than a zero
#: of one normal force when, just below it (at mu_max * (1 - POLE_PROBE)), the largest
#: force exceeds POLE_RATIO times the largest frictionless one. At a zero the forces
#: stay of the order of the frictionless ones; at a pole they are ~1/POLE_PROBE times
#: larger.
POLE_PROBE: Final = 1e-6
POLE_RATIO: Final = 1e3

# ----------------------------------------------------------------------------
# engine settings and mode classification
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class SimSettings:
    """MuJoCo settings of the check (the defaults are the measured ones; see
    :mod:`dexplan.sim`).

    Attributes
    ----------
    timestep : float
        Integration step (s).
    solver_tolerance : float
        Newton solver tolerance.
    solver_iterations : int
        Newton iteration limit.
    solref, solimp : tuple of float
        Contact softness (MuJoCo's ``solref`` and ``solimp``).
    solreffriction : tuple of float
        Friction-direction softness; negative values are (-stiffness, -damping).
    impratio : float
        Ratio of frictional to normal constraint impedance.
    finger_armature : float
        Armature of the finger joints (their response to contact forces is negligible).
    servo_gain : float
        Gain of the fingers' velocity servos (N m s / rad).
    link_thickness : float
        Thickness of the palm and finger boxes, as a fraction of the scene's length scale.
    depth : float
        Half-depth of every prism out of the plane, as a fraction of the length scale.
    vertex_radius : float
        Radius of the sphere that models a contacting vertex, as a fraction of the
        length scale: far larger than the contact penetration (~1e-5), small enough
        that the contact point stays within ``radius * delta`` of the vertex.
    settle_time : float
        Duration of the frictionless settle (s).
    sample_steps : int
        Time steps between recorded samples.
    transient_time : float
        Time after friction reaches mu during which samples are recorded but not judged
        (the mode is still forming).
    corner_time : float
        The same after the joint direction changes at a waypoint (contacts whose sliding
        direction reverses pass through sticking; measured up to ~1.3 s on the default scene).
    """

    timestep: float = 1e-4
    solver_tolerance: float = 1e-12
    solver_iterations: int = 100
    solref: tuple[float, float] = (0.002, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.1, 0.1, 0.001, 0.5, 2.0)
    solreffriction: tuple[float, float] = (-0.0, -0.6)
    impratio: float = 1e5
    finger_armature: float = 1e4
    servo_gain: float = 1e8
    link_thickness: float = 0.02
    depth: float = 0.1
    vertex_radius: float = 1e-4
    settle_time: float = 0.2
    sample_steps: int = 100
    transient_time: float = 0.5
    corner_time: float = 2.0

    @property
    def friction_damping(self) -> float:
        """The friction damping coefficient (``-solreffriction[1]`` when given directly)."""
        return -self.solreffriction[1] if self.solreffriction[1] < 0 else 0.0


DEFAULT_SETTINGS: Final = SimSettings()


@dataclass(frozen=True)
class ModeTolerances:
    """How simulated samples are classified (relative, so they fit any scene's units).

    A contact has *separated* where MuJoCo reports no contact point or its normal force
    is at most ``separation`` times the force scale (object weight plus external force).
    Otherwise it *slides* where its friction force is on the friction cone,
    ``|c_t| >= (1 - cone) mu c_n`` (every contact slides when mu = 0), with the sign of
    its sliding velocity; else it *sticks*. The friction force tells sliding from
    sticking better than the sliding speed: a stuck contact of MuJoCo's soft friction
    still creeps (its slip decays at the friction damping rate), while a contact that
    dexplan predicts sliding may move slowly (at sin(velocity margin) of its full speed).

    Attributes
    ----------
    separation : float
        Soft contacts leave no force at all once separated; 1e-5 is far below any force
        of a grasp that dexplan calls valid and far above the solver's tolerance.
    cone : float
        On the elliptic cone the engine's friction is exactly mu c_n up to the solver
        tolerance; 1e-3 leaves room for that and for the damping of a sample taken
        mid-transition, while a stuck contact stays well inside (0.9 and less).
    margin_deg : float
        Samples where dexplan's velocity margin (docs/mechanics.md, "Velocity margin")
        is below this many degrees are not judged: there a predicted sliding velocity
        passes through zero, the contact rolls, and the mode is undefined in any engine
        (MuJoCo's friction is also viscous, not Coulomb, at such low sliding speeds).
    """

    separation: float = 1e-5
    cone: float = 1e-3
    margin_deg: float = 0.5


DEFAULT_MODE_TOLERANCES: Final = ModeTolerances()
