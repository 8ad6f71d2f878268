"""Check dexplan's predictions in a physics engine: MuJoCo replays of grasps, slides and plans.

dexplan's numbers come from a quasi-static model. This module builds any
:class:`~dexplan.scene.Scene` in MuJoCo (an independent rigid-body engine with
soft contacts and Coulomb friction), places the object at dexplan's pose and

- :func:`settle`: lets it settle without friction and compares the normal forces
  with dexplan's frictionless ones (MECHANICS section 5);
- :func:`slide`: drives the joints slowly along a direction at a friction
  coefficient mu and reports per contact slide (with the sign of its sliding
  velocity) / stick / separate, the normal and friction forces, and dexplan's
  prediction recomputed at every simulated joint state (sections 7 and 8);
- :func:`bracket_mu_max`: bisects on mu for the value where the simulated mode
  leaves "all three contacts sliding", to compare with dexplan's mu_max;
- :func:`replay_path`: drives the joints along a planned path (for instance a
  :class:`dexplan.planning.Path`) and reports whether the contacts keep the planned
  mode along the whole path, and where they first do not.

The model (see :func:`model_xml`): MuJoCo is 3-D, so dexplan's plane (x, y) is
MuJoCo's (x, z), gravity points along the scene's direction in that plane, and every
hinge turns about -y (a positive angle is counter-clockwise in dexplan's plane, as
theta and phi are). The palm and the fingers are thin boxes whose contact faces lie
on the link lines through the joints, on the free side n of MECHANICS section 2; the
object is a planar body on x/z slides and a hinge, its polygon a prism (drawn, not
colliding); each contact is an explicit contact pair between its link and a tiny
sphere whose lowest point is the contacting vertex, so nothing else collides. The
fingers follow the commanded joint path through stiff velocity servos on heavy
armature.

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

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.errors import ConfigurationError
from dexplan.mechanics import check_sheet, contact_frames, sheet_geometry, wrap_angle
from dexplan.mechanics import (
    DEFAULT_TOLERANCES,
    VALID,
    Tolerances,
    analyse,
    external_wrench,
    unit_joint_velocity,
)
from dexplan.planning import Plan
from dexplan.model import PALM, Scene

__all__ = [
    "DEFAULT_SETTINGS",
    "DEFAULT_SLIDE_DEG",
    "DEFAULT_SPEED",
    "MODE_NAMES",
    "SEPARATE",
    "SLIDE_NEGATIVE",
    "SLIDE_POSITIVE",
    "STICK",
    "ModeTolerances",
    "Motion",
    "MuBracket",
    "Settle",
    "SimSettings",
    "bracket_mu_max",
    "model_xml",
    "mujoco_available",
    "replay_path",
    "require_mujoco",
    "settle",
    "slide",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Per-contact mode codes of a simulated (or predicted) sample.
SLIDE_POSITIVE: Final = 1  # slides along the contact tangent t (xi > 0)
SLIDE_NEGATIVE: Final = -1  # slides against t (xi < 0)
STICK: Final = 0  # rolls / sticks (xi = 0)
SEPARATE: Final = 2  # no contact force
MODE_NAMES: Final = {1: "slide+", -1: "slide-", 0: "stick", 2: "separate"}

#: Largest relative normal-force error of a frictionless settle that counts as agreement.
#: The engine's soft contacts penetrate by ~1e-5 of the scene's size, which moves the
#: pose and changes the forces by ~6e-4 relative on the default scene (at the simulated
#: pose the statics agree to ~1e-7); 1e-2 flags a wrong model, not that.
SETTLE_TOL: Final = 1e-2

#: Default joint speed of slides and plan replays (rad/s): about the fastest drive that
#: keeps the quasi-static mode near mu_max (faster drives add inertial and
#: friction-damping forces that shift the mode switch), and fast enough that the
#: engine's friction saturates at the cone (it is viscous at very low sliding speeds).
DEFAULT_SPEED: Final = 0.002

#: Default joint-space distance of a slide, degrees ("a few degrees").
DEFAULT_SLIDE_DEG: Final = 1.0

#: Default width of the final bisection bracket on mu: about the accuracy of the
#: simulated mode switch at :data:`BRACKET_SPEED` (measured: the bracket lies within
#: ~1e-4 of dexplan's mu_max on four scenes); a narrower bracket would resolve the
#: engine's own speed-dependent bias, not mu_max.
BRACKET_TOL: Final = 1e-4

#: Default joint speed of the bracket's evaluations (rad/s): slower than
#: :data:`DEFAULT_SPEED`, so that the joint angles (hence mu_max) hardly move while the
#: mode forms (mu_max of the default scene changes by 7e-3 per degree) and the
#: separating push (proportional to the speed) stays small. The simulated switch on
#: the default scene moves down by ~1.5e-4 per 1e-3 rad/s of speed (measured at
#: 5e-4, 1e-3 and 2e-3 rad/s); much slower drives (2.5e-4) meet the viscous regime.
BRACKET_SPEED: Final = 5e-4

#: Joint-space distance (degrees) of the friction ramp of a sliding start: friction
#: grows from 0 to mu while the contacts already slide in the predicted directions.
#: A step in friction, or a ramp much shorter than this, jerks the contacts (one of
#: them sticks or separates for ~0.4 s); the ramp is a distance, not a time, because
#: what matters is how fast the forces change compared with the sliding speeds.
RAMP_DEG: Final = 0.02

#: Duration (s) over which the bracket judges the mode after the transient.
JUDGE_TIME: Final = 0.5


def mujoco_available() -> bool:
    """True if the optional dependency MuJoCo can be imported."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


def require_mujoco() -> Any:
    """The ``mujoco`` module; ConfigurationError naming ``pip install 'dexplan[sim]'`` if
    it is not installed."""
    try:
        import mujoco
    except ImportError:
        raise ConfigurationError(
            "the physics-engine check needs MuJoCo, which is not installed: "
            "pip install 'dexplan[sim]' (or pip install 'mujoco>=3.2')"
        ) from None
    return mujoco


# ----------------------------------------------------------------------------
# settings
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class SimSettings:
    """MuJoCo settings of the check (the defaults are the measured ones; see the module doc).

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
        Samples where dexplan's velocity margin (MECHANICS section 9) is below this many
        degrees are not judged: there a predicted sliding velocity passes through zero,
        the contact rolls, and the mode is undefined in any engine (MuJoCo's friction is
        also viscous, not Coulomb, at such low sliding speeds).
    """

    separation: float = 1e-5
    cone: float = 1e-3
    margin_deg: float = 0.5


DEFAULT_MODE_TOLERANCES: Final = ModeTolerances()


# ----------------------------------------------------------------------------
# the model
# ----------------------------------------------------------------------------


def _f(x: float) -> str:
    return repr(float(x))


def _v3(x: float, y: float, out_of_plane: float = 0.0) -> str:
    """dexplan (x, y) -> MuJoCo (x, out_of_plane, y) as MJCF text."""
    return f"{_f(x)} {_f(out_of_plane)} {_f(y)}"


def _hinge_quat(angle: float) -> str:
    """Quaternion of a rotation by ``angle`` about -y: counter-clockwise in dexplan's plane."""
    return f"{_f(math.cos(angle / 2))} 0 {_f(-math.sin(angle / 2))} 0"


def _prism(points: Array, half_depth: float) -> str:
    return " ".join(_v3(x, y, s * half_depth) for s in (-1.0, 1.0) for x, y in points)


def _polygon_inertia(scene: Scene) -> float:
    """Moment of inertia of the object (a uniform lamina) about its centre of mass."""
    o = scene.object
    v = o.vertices
    x, y = v[:, 0], v[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cr = x * y1 - x1 * y
    area = 0.5 * float(cr.sum())
    polar = float((cr * (x * x + x * x1 + x1 * x1 + y * y + y * y1 + y1 * y1)).sum()) / 12.0
    cx = float(((x + x1) * cr).sum()) / (6.0 * area)
    cy = float(((y + y1) * cr).sum()) / (6.0 * area)
    rho = o.mass / area
    about_centroid = rho * polar - o.mass * (cx * cx + cy * cy)
    dx, dy = cx - o.center_of_mass[0], cy - o.center_of_mass[1]
    return max(about_centroid + o.mass * (dx * dx + dy * dy), 1e-12)


def _link_geom(name: str, length: float, side_sign: float, thick: float, depth: float) -> str:
    # in the link's own frame: x along u, z along J u; the face z = 0 is the link line
    # and the box lies on the side away from the free-side normal n = side_sign * J u.
    return (
        f'<geom name="{name}" type="box" size="{_f(length / 2)} {_f(2 * depth)} {_f(thick / 2)}" '
        f'pos="{_v3(length / 2, -side_sign * thick / 2)}" contype="0" conaffinity="0" '
        f'rgba="0.35 0.45 0.6 1"/>'
    )


def model_xml(
    scene: Scene,
    theta: ArrayLike,
    *,
    sheet: str,
    mu: float = 0.0,
    settings: SimSettings = DEFAULT_SETTINGS,
) -> str:
    """The MuJoCo model (MJCF text) of a scene, for a motion starting at ``theta``.

    Bodies: ``palm`` (fixed), one body per finger named as the finger with a hinge
    joint of the same name (joint angle = theta, the body frame at the joint),
    ``object`` with joints ``object_x``, ``object_y`` (slides along MuJoCo's x and z)
    and ``object_phi`` (hinge about -y), its frame at the centre of mass, so that
    ``qpos`` of these joints is dexplan's pose (x, y, phi). Contact pair ``contact<i>``
    joins the vertex region ``vertex<i>`` of contact i with its link's box.

    A vertex region is a small sphere (radius ``settings.vertex_radius`` times the
    length scale) whose lowest point along the link normal *at the start pose* is the
    vertex: the contact point is then the vertex itself, with the link's exact normal
    (sphere-box collisions are analytic; a sharp corner would make the engine's contact
    normal ambiguous where a neighbouring edge lies nearly flat on the link). As the
    object turns relative to the link by delta, the contact point moves off the vertex
    by about radius * delta.

    Parameters
    ----------
    scene : Scene
    theta : (2,) start joint angles (radians)
    sheet : {"+", "-"}
        Pose sheet of the start configuration.
    mu : float
        Friction coefficient written into the contact pairs (it can be changed in
        the compiled model).
    settings : SimSettings

    Returns
    -------
    str
        MJCF text for ``mujoco.MjModel.from_xml_string``.

    Examples
    --------
    >>> import numpy as np
    >>> from dexplan.model import default_scene
    >>> xml = model_xml(default_scene(), np.radians([105.0, 75.0]), sheet="+")
    >>> xml.count("<pair "), xml.count('axis="0 -1 0"')
    (3, 3)
    """
    s = settings
    th = _as_config(scene, theta)
    g = sheet_geometry(scene, th, sheet=check_sheet(sheet))
    if not bool(g.solvable):
        raise ConfigurationError(f"no pose on sheet '{sheet}' at theta = {np.degrees(th)} deg")
    scale = scene.length_scale
    thick = s.link_thickness * scale
    depth = s.depth * scale
    radius = s.vertex_radius * scale
    off = scene.object.offsets
    gv = scene.gravity.vector
    mu = float(mu)
    lines = [
        f'<mujoco model="dexplan {scene.name}">',
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="{_f(s.timestep)}" solver="Newton" '
        f'tolerance="{_f(s.solver_tolerance)}" iterations="{s.solver_iterations}" '
        f'integrator="implicitfast" cone="elliptic" impratio="{_f(s.impratio)}" '
        f'gravity="{_v3(gv[0], gv[1])}"/>',
        "  <asset>",
        f'    <mesh name="object" vertex="{_prism(off, depth)}"/>',
        "  </asset>",
        "  <worldbody>",
    ]
    p = scene.palm
    u = p.direction
    lines += [
        f'    <body name="{PALM}" pos="{_v3(*p.start)}" '
        f'quat="{_hinge_quat(math.atan2(u[1], u[0]))}">',
        "      " + _link_geom(PALM, p.length, p.side_sign, thick, depth),
        "    </body>",
    ]
    for f in scene.fingers:
        mass = max(f.link_mass, 1e-6 * scene.object.mass)
        lines += [
            f'    <body name="{f.name}" pos="{_v3(*f.joint)}">',
            f'      <joint name="{f.name}" type="hinge" axis="0 -1 0" '
            f'armature="{_f(s.finger_armature)}"/>',
            f'      <inertial pos="{_v3(f.link_center, 0.0)}" mass="{_f(mass)}" '
            f'diaginertia="{_f(mass)} {_f(mass)} {_f(mass)}"/>',
            "      " + _link_geom(f.name, f.length, f.side_sign, thick, depth),
            "    </body>",
        ]
    o = scene.object
    inertia = _polygon_inertia(scene)
    lines += [
        '    <body name="object">',
        # slides first: MuJoCo composes a body's joints in order, and the slide axes
        # must stay the world's x and z whatever the hinge angle.
        '      <joint name="object_x" type="slide" axis="1 0 0"/>',
        '      <joint name="object_y" type="slide" axis="0 0 1"/>',
        '      <joint name="object_phi" type="hinge" axis="0 -1 0"/>',
        f'      <inertial pos="0 0 0" mass="{_f(o.mass)}" '
        f'diaginertia="{_f(inertia)} {_f(inertia)} {_f(inertia)}"/>',
        '      <geom name="object" type="mesh" mesh="object" contype="0" conaffinity="0" '
        'group="1" rgba="0.9 0.6 0.2 0.4"/>',
    ]
    cp, sp = math.cos(float(g.phi)), math.sin(float(g.phi))
    for i, c in enumerate(scene.contacts):
        # the link normal in the object frame at the start pose: R(-phi) n
        nx, ny = float(g.nx[i]), float(g.ny[i])
        bx, by = cp * nx + sp * ny, -sp * nx + cp * ny
        cx, cy = off[c.vertex, 0] + radius * bx, off[c.vertex, 1] + radius * by
        lines.append(
            f'      <geom name="vertex{i}" type="sphere" size="{_f(radius)}" '
            f'pos="{_v3(cx, cy)}" contype="0" conaffinity="0" rgba="0.8 0.2 0.1 1"/>'
        )
    lines += ["    </body>", "  </worldbody>", "  <actuator>"]
    for f in scene.fingers:
        lines.append(f'    <velocity name="{f.name}" joint="{f.name}" kv="{_f(s.servo_gain)}"/>')
    lines += ["  </actuator>", "  <contact>"]
    solref = " ".join(_f(x) for x in s.solref)
    solimp = " ".join(_f(x) for x in s.solimp)
    solreffriction = " ".join(_f(x) for x in s.solreffriction)
    for i, c in enumerate(scene.contacts):
        lines.append(
            f'    <pair name="contact{i}" geom1="{c.link}" geom2="vertex{i}" condim="3" '
            f'friction="{_f(mu)} {_f(mu)} 0 0 0" solref="{solref}" solimp="{solimp}" '
            f'solreffriction="{solreffriction}"/>'
        )
    lines += ["  </contact>", "</mujoco>"]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------
# the simulation
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class _Sample:
    time: float
    theta: Array
    joint_rate: Array
    pose: Array
    normal: Array
    tangential: Array
    slip: Array  # sliding velocity of the object relative to the link along t
    counts: IntArray
    penetration: Array


class _Simulation:
    """A compiled scene with helpers to place, settle, drive and measure it."""

    def __init__(self, scene: Scene, theta: Array, sheet: str, settings: SimSettings) -> None:
        mj = require_mujoco()
        self.mj = mj
        self.scene = scene
        self.settings = settings
        self.model = mj.MjModel.from_xml_string(
            model_xml(scene, theta, sheet=sheet, settings=settings)
        )
        self.data = mj.MjData(self.model)
        m = self.model
        self.finger_q = np.array([m.joint(f.name).qposadr[0] for f in scene.fingers])
        self.finger_v = np.array([m.joint(f.name).dofadr[0] for f in scene.fingers])
        names = ("object_x", "object_y", "object_phi")
        self.object_q = np.array([m.joint(n).qposadr[0] for n in names])
        self.object_v = np.array([m.joint(n).dofadr[0] for n in names])
        self.region_geom = {int(m.geom(f"vertex{i}").id): i for i in range(scene.n_contacts)}
        self.offsets = scene.object.offsets[[c.vertex for c in scene.contacts]]
        self._force = np.zeros(6)

    # -- state
    def place(self, theta: Array, pose: Array) -> None:
        d = self.data
        self.mj.mj_resetData(self.model, d)
        d.qpos[self.finger_q] = theta
        d.qpos[self.object_q] = pose
        self.mj.mj_forward(self.model, d)

    def set_friction(self, mu: float) -> None:
        m = self.model
        if mu == 0.0:
            m.pair_dim[:] = 1  # frictionless contacts (MuJoCo clamps a zero mu to 1e-5)
        else:
            m.pair_dim[:] = 3
            m.pair_friction[:, :2] = mu

    def save(self) -> Any:
        return (self.data.time, self.data.qpos.copy(), self.data.qvel.copy())

    def restore(self, state: Any) -> None:
        d = self.data
        self.mj.mj_resetData(self.model, d)
        d.time, d.qpos[:], d.qvel[:] = state[0], state[1], state[2]
        self.mj.mj_forward(self.model, d)

    # -- motion
    def hold(self, duration: float) -> None:
        n = max(1, round(duration / self.settings.timestep))
        self.data.ctrl[:] = 0.0
        self.mj.mj_step(self.model, self.data, n)

    def theta(self) -> Array:
        return np.array(self.data.qpos[self.finger_q])

    def step_towards(self, target: Array, steps: int) -> None:
        """Run ``steps`` steps with the servo rates that reach ``target`` at their end."""
        dt = steps * self.settings.timestep
        self.data.ctrl[:] = (target - self.theta()) / dt
        self.mj.mj_step(self.model, self.data, steps)

    # -- measurement
    def measure(self) -> _Sample:
        m, d, mj = self.model, self.data, self.mj
        scene = self.scene
        nc = scene.n_contacts
        theta = self.theta()
        rate = np.array(d.qvel[self.finger_v])
        x, y, phi = (float(v) for v in d.qpos[self.object_q])
        vx, vy, om = (float(v) for v in d.qvel[self.object_v])
        frames = contact_frames(scene, theta)
        n = frames.normal
        t = np.stack([-n[:, 1], n[:, 0]], axis=-1)
        normal = np.zeros(nc)
        tangential = np.zeros(nc)
        counts = np.zeros(nc, dtype=np.int64)
        pen = np.zeros(nc)
        for k in range(d.ncon):
            con = d.contact[k]
            g1, g2 = int(con.geom1), int(con.geom2)
            if g2 in self.region_geom:
                i, sign = self.region_geom[g2], 1.0
            elif g1 in self.region_geom:  # MuJoCo may swap a pair's geoms
                i, sign = self.region_geom[g1], -1.0
            else:  # pragma: no cover - only the explicit pairs exist
                continue
            mj.mj_contactForce(m, d, k, self._force)
            # the contact frame's rows: normal (geom1 -> geom2), then the tangents;
            # the force acts on geom2. World force on the object, dexplan's plane:
            fw = sign * (con.frame.reshape(3, 3).T @ self._force[:3])
            fx, fy = fw[0], fw[2]
            normal[i] += fx * n[i, 0] + fy * n[i, 1]
            tangential[i] += fx * t[i, 0] + fy * t[i, 1]
            counts[i] += 1
            pen[i] = max(pen[i], -float(con.dist))
        c, s = math.cos(phi), math.sin(phi)
        rx = c * self.offsets[:, 0] - s * self.offsets[:, 1]
        ry = s * self.offsets[:, 0] + c * self.offsets[:, 1]
        # object's material point at the contact minus the link's material point there
        rel_x, rel_y = vx - om * ry, vy + om * rx
        slip = np.zeros(nc)
        for i in range(nc):
            j = scene.contact_finger(i)
            hx = hy = 0.0
            if j is not None:
                b = scene.fingers[j].joint
                hx, hy = -rate[j] * (y + ry[i] - b[1]), rate[j] * (x + rx[i] - b[0])
            slip[i] = (rel_x[i] - hx) * t[i, 0] + (rel_y[i] - hy) * t[i, 1]
        return _Sample(
            time=float(d.time),
            theta=theta,
            joint_rate=rate,
            pose=np.array([x, y, float(wrap_angle(phi))]),
            normal=normal,
            tangential=tangential,
            slip=slip,
            counts=counts,
            penetration=pen,
        )


def _check_valid(scene: Scene, theta: Array, sheet: str, tol: Tolerances) -> None:
    from dexplan.mechanics import why_invalid

    reason = why_invalid(scene, np.degrees(theta), sheet=sheet, tol=tol)
    if reason != "valid":
        t1, t2 = np.degrees(theta)
        raise ConfigurationError(
            f"theta = ({t1:g}, {t2:g}) deg is not a valid grasp on sheet '{sheet}' ({reason}); "
            "the simulation starts from a valid grasp"
        )


def _as_config(scene: Scene, theta: ArrayLike) -> Array:
    t = np.asarray(theta, dtype=np.float64)
    if t.shape != (scene.n_joints,) or not np.all(np.isfinite(t)):
        raise ConfigurationError(
            f"theta must be {scene.n_joints} finite joint angles (radians), got {t.tolist()!r}"
        )
    return t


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
    return tuple(f"vertex {c.vertex + 1} on {c.link}" for c in scene.contacts)


def _force_scale(scene: Scene) -> float:
    return float(np.linalg.norm(external_wrench(scene)[:2])) or 1.0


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


def _pose_deg(p: Array) -> list[float]:
    return [float(p[0]), float(p[1]), float(np.degrees(p[2]))]


def _forces_at_pose(scene: Scene, theta: Array, pose: Array) -> Array:
    frames = contact_frames(scene, theta)
    n = frames.normal
    off = scene.object.offsets[[c.vertex for c in scene.contacts]]
    c, s = math.cos(pose[2]), math.sin(pose[2])
    rx = c * off[:, 0] - s * off[:, 1]
    ry = s * off[:, 0] + c * off[:, 1]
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
    th = _as_config(scene, theta)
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

#: Two consecutive path segments whose unit directions differ by less than this (a
#: dot product 1 - DIRECTION_TOL) are one straight segment: waypoints of a grid plan
#: along one move direction are collinear up to rounding of their degree values.
DIRECTION_TOL: Final = 1e-9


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


#: Fraction of a sliding start's lead distance driven without friction before the
#: friction ramp begins: the joints start with a step in velocity, and the object
#: takes ~0.05 s to follow it; friction that arrives during that jerk sticks a contact.
FRICTIONLESS_LEAD: Final = 0.25


def _ramp(x: float) -> float:
    """Friction ramp profile over the lead (0 -> 1): zero for the first
    :data:`FRICTIONLESS_LEAD`, then a smoothstep (no jump in its rate at either end)."""
    u = min(max((x - FRICTIONLESS_LEAD) / (1.0 - FRICTIONLESS_LEAD), 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)


@dataclass(frozen=True)
class _Leg:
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
        friction force along t, MECHANICS section 10)
    xi : (k, n_contacts) simulated sliding velocity per unit joint speed (dexplan's xi)
    contact_points : (k, n_contacts) int, points MuJoCo reports per pair
    modes : (k, n_contacts) int, simulated mode (:data:`MODE_NAMES`)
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
        fm = self.first_mismatch
        abs_err, rel_err = self.force_errors()
        return {
            "scene": self.scene_name,
            "sheet": self.sheet,
            "contacts": list(self.contact_labels),
            "mu": self.mu,
            "speed_deg_s": math.degrees(self.speed),
            "waypoints_deg": np.degrees(self.waypoints).tolist(),
            "keeps_mode": self.keeps_mode,
            "first_mismatch": None
            if fm is None
            else {
                "sample": fm,
                "theta_deg": np.degrees(self.theta[fm]).tolist(),
                "travel_deg": math.degrees(float(self.travel[fm])),
                "modes": [MODE_NAMES[int(v)] for v in self.modes[fm]],
                "predicted_sliding": bool(self.predicted_sliding[fm]),
                "predicted_mu_max": float(self.predicted_mu_max[fm]),
            },
            "mode_summary": list(self.mode_summary),
            "predicted_summary": list(self.predicted_summary),
            "sliding_friction_ratio": self.sliding_friction_ratio().tolist(),
            "max_normal_force_error": abs_err,
            "max_relative_normal_force_error": rel_err,
            "max_separating_push": float(np.nanmax(self.separating_push))
            if self.n_samples
            else None,
            "samples": {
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
            },
        }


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
    s = sim.settings
    scene = sim.scene
    samples: list[_Sample] = []
    dirs: list[Array] = []
    travel: list[float] = []
    seg_idx: list[int] = []
    fric: list[float] = []  # friction coefficient during the sample's chunk
    settled: list[bool] = []  # past the transient of the last event (friction on / corner)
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
            settled.append(smp.time - event_time >= wait - 0.5 * s.timestep)
        done += length
    theta = np.array([x.theta for x in samples])
    direction = np.array(dirs)
    with np.errstate(invalid="ignore", divide="ignore"):  # forces are inf on a pole of beta
        r = analyse(scene, theta, sheet=sheet, mu=mu, joint_velocity=direction, tol=tol)
    normal = np.array([x.normal for x in samples])
    tangential = np.array([x.tangential for x in samples])
    slip = np.array([x.slip for x in samples])
    counts = np.array([x.counts for x in samples])
    rate = np.linalg.norm(np.array([x.joint_rate for x in samples]), axis=-1)
    rate = np.where(rate > 0, rate, speed)[:, None]
    friction = np.array(fric)
    fric_now = friction[:, None]
    separated = (counts == 0) | (normal <= mode_tol.separation * _force_scale(scene))
    on_cone = np.abs(tangential) >= (1.0 - mode_tol.cone) * fric_now * normal
    modes = np.where(separated, SEPARATE, np.where(on_cone, np.sign(slip), STICK)).astype(np.int8)
    pred_modes = np.sign(np.where(np.isfinite(r.xi), r.xi, 0.0)).astype(np.int8)
    pred_sliding = (r.label == VALID) & (mu < r.mu_max) & np.all(pred_modes != 0, axis=-1)
    same = np.all(modes == pred_modes, axis=-1)
    fric_on = friction == mu
    if lead > 0:
        fric_on &= np.array(travel) >= lead * (1 - 1e-12)
    judged = fric_on & np.array(settled) & ~(r.velocity_margin_deg < mode_tol.margin_deg)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(
            (normal > 0) & (fric_now > 0),
            np.abs(tangential) / (fric_now * np.where(normal > 0, normal, 1.0)),
            np.nan,
        )
    return Motion(
        scene_name=scene.name,
        sheet=sheet,
        contact_labels=_contact_labels(scene),
        mu=mu,
        speed=speed,
        waypoints=waypoints,
        time=np.array([x.time for x in samples]),
        theta=theta,
        direction=direction,
        travel=np.array(travel),
        segment=np.array(seg_idx, dtype=np.int64),
        friction=friction,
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
        friction_ratio=ratio,
        separating_push=fric_now * s.friction_damping * np.abs(slip),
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
    v = float(speed)
    if not math.isfinite(v) or v <= 0:
        raise ConfigurationError(f"joint speed must be positive and finite (rad/s), got {speed!r}")
    return v


def _check_positive(value: float, name: str) -> float:
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise ConfigurationError(f"{name} must be positive and finite, got {value!r}")
    return v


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
        Joint-space distance (radians) over which friction ramps up linearly from 0 to
        ``mu`` before the drive of ``distance`` starts: a *sliding start* (default
        :data:`RAMP_DEG` degrees). 0 switches friction on at rest (the contacts stick
        first, then break loose).
    settings : SimSettings
    mode_tol : ModeTolerances
    tol : Tolerances

    Returns
    -------
    Motion
    """
    require_mujoco()
    sh = check_sheet(sheet)
    th = _as_config(scene, theta)
    m = float(mu)
    if not math.isfinite(m) or m < 0:
        raise ConfigurationError(f"friction coefficient mu must be finite and >= 0, got {mu!r}")
    w = _direction(scene, joint_velocity)
    dist = _check_positive(distance, "slide distance")
    v = _check_speed(speed)
    if not math.isfinite(lead) or lead < 0:
        raise ConfigurationError(f"lead distance must be >= 0, got {lead!r}")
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


@dataclass(frozen=True)
class MuBracket:
    """Where the simulated mode leaves "all contacts sliding", beside dexplan's mu_max.

    Every evaluation starts from the same frictionless settle a little before
    ``theta``, ramps friction up to the tested mu while the joints move along
    ``joint_velocity`` (a sliding start), and judges the mode over
    ``judge_time`` seconds of motion centred on ``theta``: "all sliding" if at least
    :data:`SLIDING_MAJORITY` of the judged samples have every contact sliding with
    dexplan's signs.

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
        by how fast the vanishing normal force falls with mu (MECHANICS section 8).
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

    @property
    def converged(self) -> bool:
        """A bracket no wider than ``tol`` was found."""
        return bool(math.isfinite(self.low) and math.isfinite(self.high)) and (
            self.high - self.low <= self.tol * (1 + 1e-9)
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
    max_evaluations: int = 30,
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
    th = _as_config(scene, theta)
    w = _direction(scene, joint_velocity)
    v = _check_speed(speed)
    width = _check_positive(tol, "bracket tolerance tol")
    jt = _check_positive(judge_time, "judge_time")
    if not math.isfinite(lead) or lead < 0:
        raise ConfigurationError(f"lead distance must be >= 0, got {lead!r}")
    mm = float(analyse(scene, th, sheet=sh, joint_velocity=w, tol=geometry_tol).mu_max)
    bounded = 0 < mm < math.inf
    if (low is None or high is None) and not bounded:
        raise ConfigurationError(
            f"dexplan's mu_max at this configuration is {mm:g}: nothing to bracket "
            "(give low and high to bracket anyway)"
        )
    lo = 0.98 * mm if low is None else float(low)
    hi = 1.02 * mm if high is None else float(high)
    if not (0 <= lo < hi < math.inf):
        raise ConfigurationError(f"need 0 <= low < high, got low = {lo!r}, high = {hi!r}")
    # start far enough before theta that the judged window is centred on it
    after = 0.5 * jt * v
    before = lead + (settings.transient_time + 0.5 * jt) * v
    th0 = th - before * w
    sim, _ = _start(scene, th0, sh, settings, geometry_tol)
    state = sim.save()
    tested: list[float] = []
    fractions: list[float] = []
    mm_seen: list[Array] = []

    def slides(mu: float) -> bool:
        sim.restore(state)
        mo = _run(
            sim,
            np.array([th0, th + after * w]),
            sheet=sh,
            mu=mu,
            speed=v,
            lead=lead,
            mode_tol=mode_tol,
            tol=geometry_tol,
        )
        sel = mo.judged
        ok = np.all(mo.modes[sel] == mo.predicted_modes[sel], axis=-1)
        frac = float(ok.mean()) if ok.size else 0.0
        tested.append(mu)
        fractions.append(frac)
        mm_seen.append(mo.predicted_mu_max[mo.friction_on])
        return frac >= SLIDING_MAJORITY

    found_lo = found_hi = False
    step = hi - lo
    while len(tested) < max_evaluations and not (found_lo and found_hi):
        if not found_lo:
            if slides(lo):
                found_lo = True
            else:  # not sliding even at low: it is a new high, look lower
                hi, found_hi = lo, True
                if lo == 0.0:
                    break
                lo = max(lo - step, 0.0)
                step *= 2
                continue
        if not found_hi:
            if not slides(hi):
                found_hi = True
            else:  # still sliding at high: it is a new low, look higher
                lo = hi
                hi = hi + step
                step *= 2
    while found_lo and found_hi and hi - lo > width * (1 + 1e-9) and len(tested) < max_evaluations:
        mid = 0.5 * (lo + hi)
        if slides(mid):
            lo = mid
        else:
            hi = mid
    seen = np.concatenate(mm_seen) if mm_seen else np.array([mm])
    seen = seen[np.isfinite(seen)]
    if bounded:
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
        low=lo if found_lo else math.nan,
        high=hi if found_hi else math.nan,
        tol=width,
        bias=bias,
        tested_mu=np.array(tested),
        sliding_fraction=np.array(fractions),
    )


# ----------------------------------------------------------------------------
# replaying a plan
# ----------------------------------------------------------------------------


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
    path : dexplan.planning.Path or array_like (k, 2)
        A plan (its waypoints ``theta_deg`` and sheet are used) or waypoints in radians.
    mu : float
        Friction coefficient of the replay.
    sheet : {"+", "-"}, optional
        Required for plain waypoints; must match a Path's sheet if given.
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
    """
    require_mujoco()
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
    m = float(mu)
    if not math.isfinite(m) or m < 0:
        raise ConfigurationError(f"friction coefficient mu must be finite and >= 0, got {mu!r}")
    v = _check_speed(speed)
    if not math.isfinite(lead) or lead < 0:
        raise ConfigurationError(f"lead distance must be >= 0, got {lead!r}")
    sim, _ = _start(scene, pts[0], sh, settings, tol)
    return _run(sim, pts, sheet=sh, mu=m, speed=v, lead=lead, mode_tol=mode_tol, tol=tol)
