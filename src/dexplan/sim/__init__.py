"""Check dexplan's predictions in a physics engine: MuJoCo replays of grasps, slides and
plans (extra ``dexplan[sim]``).

dexplan's numbers come from a quasi-static model. This package builds any
:class:`~dexplan.model.Scene` in MuJoCo (an independent rigid-body engine with soft
contacts and Coulomb friction), places the object at dexplan's pose and

- :func:`settle`: lets it settle without friction and compares the normal forces
  with dexplan's frictionless ones (docs/mechanics.md, "Wrench matrices, external
  wrench, frictionless forces");
- :func:`slide`: drives the joints slowly along a direction at a friction
  coefficient mu and reports per contact slide (with the sign of its sliding
  velocity) / stick / separate, the normal and friction forces, and dexplan's
  prediction recomputed at every simulated joint state (sections 7 and 8);
- :func:`bracket_mu_max`: bisects on mu for the value where the simulated mode
  leaves "all three contacts sliding", to compare with dexplan's mu_max;
- :func:`check_modes`: drives the joints through a configuration with one friction
  coefficient per contact (set per contact pair) and checks that the observed contact
  mode is one :func:`dexplan.mechanics.contact_modes` calls consistent, with its forces
  (``dexplan verify --modes``);
- :func:`replay_path`: drives the joints along a planned path (for instance a
  :class:`dexplan.planning.Plan`) and reports whether the contacts keep the planned
  mode along the whole path, and where they first do not.
- :func:`replay_intercell`: replays an inter-cell plan without friction in a model where
  every vertex can touch every link (:func:`polygon_model_xml`) and compares the vertex
  switches and the final pose with the plan (``dexplan verify --goal-contacts``).

Modules by kind:

* :mod:`.settings` - :class:`SimSettings`, :class:`ModeTolerances`, mode codes and the
  named tolerances and speeds;
* :mod:`.mjcf` - the MuJoCo model of a scene, :func:`model_xml`;
* :mod:`.simulation` - the simulator wrapper and :func:`mujoco_available` /
  :func:`require_mujoco`;
* :mod:`.results` - :class:`Settle`, :class:`Motion`, :class:`MuBracket` (frozen, with
  read-only arrays and ``to_dict``);
* :mod:`.experiments` - :func:`settle`, :func:`slide`, :func:`bracket_mu_max`,
  :func:`replay_path`;
* :mod:`.modes` - :func:`check_modes`, :class:`ModeCheck`, per-pair friction.
* :mod:`.intercell` - :func:`replay_intercell`, :class:`IntercellReplay`, the whole-polygon
  model :func:`polygon_model_xml`.

The model (see :func:`model_xml`): MuJoCo is 3-D, so dexplan's plane (x, y) is
MuJoCo's (x, z), gravity points along the scene's direction in that plane, and every
hinge turns about -y (a positive angle is counter-clockwise in dexplan's plane, as
theta and phi are). The palm and the fingers are thin boxes whose contact faces lie
on the link lines through the joints, on the free side n of docs/mechanics.md, "Frames
and bodies"; the object is a planar body on x/z slides and a hinge, its polygon a prism
(drawn, not colliding); each contact is an explicit contact pair between its link and a
tiny sphere whose lowest point is the contacting vertex, so nothing else collides. The
fingers follow the commanded joint path through stiff velocity servos on heavy armature.

The settings that make MuJoCo reproduce the quasi-static model are not its
defaults (:class:`SimSettings`): a 1e-4 s time step, the Newton solver at
tolerance 1e-12, the implicitfast integrator, elliptic friction cones with condim
3, stiff contacts ``solref = (0.002, 1)``, ``solimp = (0.1, 0.1, 0.001, 0.5, 2)``,
weak friction damping ``solreffriction = (-0, -0.6)`` with ``impratio = 1e5``,
heavy finger armature, a frictionless settle before friction is switched on, and
slow joint motion (about 0.002 rad/s). Friction is best switched on while the
contacts already slide (a *sliding start*: the first :data:`RAMP_DEG` degrees of
motion ramp it up from 0), and samples are judged only after the transients of
switching friction on or of a change of direction.

Limits of the engine, measured and reported rather than hidden:

- A sliding contact gets a separating push of about ``mu * 0.6 * sliding speed``
  (the friction damping acting through the elliptic cone); it lowers the simulated
  mode switch a little (:attr:`MuBracket.bias`) and :attr:`Motion.separating_push`
  lets one check that it stays far below the smallest normal force.
- MuJoCo's friction is viscous rather than Coulomb at very low sliding speeds: a
  contact that dexplan predicts sliding very slowly (a small velocity margin) is
  seen sticking, and too slow a drive lets a grasp jam. Samples with a velocity margin
  below :attr:`ModeTolerances.margin_deg` are not judged.
- Where dexplan's mu_max is a pole of the forces (the grasp self-locks, forces grow
  without bound as mu approaches it), the simulation leaves the mode earlier, once
  its forces are large: :attr:`MuBracket.kind` says which case applies.

MuJoCo is an optional dependency (``pip install 'dexplan[sim]'``); it is imported
only inside the functions that need it.

Units: joint angles, phi and joint speeds in radians (rad/s) in every argument
and attribute, except fields named ``*_deg``.

Examples
--------
>>> import numpy as np
>>> from dexplan.model import default_scene
>>> xml = model_xml(default_scene(), np.radians([105.0, 75.0]), sheet="+")
>>> xml.count("<pair "), 'axis="0 -1 0"' in xml
(3, True)
"""

from dexplan.sim.experiments import bracket_mu_max, replay_path, settle, slide
from dexplan.sim.intercell import (
    INTERCELL_ANGLE_TOL_DEG,
    INTERCELL_POSITION_RTOL,
    INTERCELL_SWITCH_TOL_DEG,
    IntercellReplay,
    VertexSwitch,
    polygon_model_xml,
    replay_intercell,
)
from dexplan.sim.mjcf import model_xml
from dexplan.sim.modes import (
    DEFAULT_MODE_POINTS,
    JAM_GROWTH,
    JAM_SLIP,
    MODE_FORCE_RTOL,
    MODE_SETTINGS,
    ModeCheck,
    check_modes,
    contact_pairs,
    set_contact_friction,
)
from dexplan.sim.results import Motion, MuBracket, Settle
from dexplan.sim.settings import (
    BRACKET_SPEED,
    BRACKET_TOL,
    DEFAULT_MODE_TOLERANCES,
    DEFAULT_SETTINGS,
    DEFAULT_SLIDE_DEG,
    DEFAULT_SPEED,
    FRICTIONLESS_LEAD,
    JUDGE_TIME,
    MAX_EVALUATIONS,
    MODE_NAMES,
    RAMP_DEG,
    SEPARATE,
    SETTLE_TOL,
    SLIDE_NEGATIVE,
    SLIDE_POSITIVE,
    SLIDING_MAJORITY,
    STICK,
    ModeTolerances,
    SimSettings,
)
from dexplan.sim.simulation import mujoco_available, require_mujoco

__all__ = [
    "BRACKET_SPEED",
    "BRACKET_TOL",
    "DEFAULT_MODE_POINTS",
    "DEFAULT_MODE_TOLERANCES",
    "DEFAULT_SETTINGS",
    "DEFAULT_SLIDE_DEG",
    "DEFAULT_SPEED",
    "FRICTIONLESS_LEAD",
    "INTERCELL_ANGLE_TOL_DEG",
    "INTERCELL_POSITION_RTOL",
    "INTERCELL_SWITCH_TOL_DEG",
    "JAM_GROWTH",
    "JAM_SLIP",
    "JUDGE_TIME",
    "MAX_EVALUATIONS",
    "MODE_FORCE_RTOL",
    "MODE_NAMES",
    "MODE_SETTINGS",
    "RAMP_DEG",
    "SEPARATE",
    "SETTLE_TOL",
    "SLIDE_NEGATIVE",
    "SLIDE_POSITIVE",
    "SLIDING_MAJORITY",
    "STICK",
    "IntercellReplay",
    "ModeCheck",
    "ModeTolerances",
    "Motion",
    "MuBracket",
    "Settle",
    "SimSettings",
    "VertexSwitch",
    "bracket_mu_max",
    "check_modes",
    "contact_pairs",
    "model_xml",
    "mujoco_available",
    "polygon_model_xml",
    "replay_intercell",
    "replay_path",
    "require_mujoco",
    "set_contact_friction",
    "settle",
    "slide",
]
