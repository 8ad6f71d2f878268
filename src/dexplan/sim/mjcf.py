"""The MuJoCo model (MJCF text) of a scene: :func:`model_xml` and its geometry helpers.

MuJoCo is 3-D, so dexplan's plane (x, y) is MuJoCo's (x, z), gravity points along the
scene's direction in that plane, and every hinge turns about -y (a positive angle is
counter-clockwise in dexplan's plane, as theta and phi are). The palm and the fingers
are thin boxes whose contact faces lie on the link lines through the joints, on the
free side n of docs/mechanics.md, "Frames and bodies"; the object is a planar body on
x/z slides and a hinge, its polygon a prism (drawn, not colliding); each contact is an
explicit contact pair between its link and a tiny sphere whose lowest point is the
contacting vertex, so nothing else collides. The fingers follow the commanded joint path
through stiff velocity servos on heavy armature.

Building the text needs no MuJoCo.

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
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.errors import ConfigurationError
from dexplan.mechanics import SheetGeometry, check_sheet, sheet_geometry, world_points
from dexplan.model import PALM, Scene
from dexplan.sim.settings import DEFAULT_SETTINGS, SimSettings

__all__ = ["MIN_INERTIA", "MIN_LINK_MASS", "as_configuration", "model_xml"]

Array = NDArray[np.float64]

#: Lightest finger link, as a fraction of the object's mass: MuJoCo refuses a moving body
#: without mass, and a massless link (the quasi-static model's default) is driven by
#: its servo on heavy armature anyway, so any small positive mass gives the same motion.
MIN_LINK_MASS: Final = 1e-6

#: Smallest moment of inertia given to the object: MuJoCo refuses a zero inertia, which
#: only a degenerate polygon would have (scenes are checked to be proper polygons).
MIN_INERTIA: Final = 1e-12


def as_configuration(scene: Scene, theta: ArrayLike) -> Array:
    """``theta`` as one configuration of ``scene`` (radians), else ConfigurationError."""
    t = np.asarray(theta, dtype=np.float64)
    if t.shape != (scene.n_joints,) or not np.all(np.isfinite(t)):
        raise ConfigurationError(
            f"theta must be {scene.n_joints} finite joint angles (radians), got {t.tolist()!r}"
        )
    return t


# ----------------------------------------------------------------------------
# geometry helpers
# ----------------------------------------------------------------------------


def _f(x: float) -> str:
    """A number as MJCF text (exact: ``repr`` of the float)."""
    return repr(float(x))


def _v3(x: float, y: float, out_of_plane: float = 0.0) -> str:
    """dexplan (x, y) -> MuJoCo (x, out_of_plane, y) as MJCF text."""
    return f"{_f(x)} {_f(out_of_plane)} {_f(y)}"


def _hinge_quat(angle: float) -> str:
    """Quaternion of a rotation by ``angle`` about -y: counter-clockwise in dexplan's plane."""
    return f"{_f(math.cos(angle / 2))} 0 {_f(-math.sin(angle / 2))} 0"


def _prism(points: Array, half_depth: float) -> str:
    """Mesh vertices of the prism over a polygon (k, 2), ``half_depth`` out of the plane."""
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
    return max(about_centroid + o.mass * (dx * dx + dy * dy), MIN_INERTIA)


def _link_geom(name: str, length: float, side_sign: float, thick: float, depth: float) -> str:
    """The box of a link, in the link's own frame: x along u, z along J u; the face z = 0
    is the link line and the box lies on the side away from the free-side normal
    n = side_sign * J u."""
    return (
        f'<geom name="{name}" type="box" size="{_f(length / 2)} {_f(2 * depth)} {_f(thick / 2)}" '
        f'pos="{_v3(length / 2, -side_sign * thick / 2)}" contype="0" conaffinity="0" '
        f'rgba="0.35 0.45 0.6 1"/>'
    )


# ----------------------------------------------------------------------------
# the sections of the model
# ----------------------------------------------------------------------------


def _header(scene: Scene, s: SimSettings, depth: float) -> list[str]:
    """From ``<mujoco>`` to the opening of ``<worldbody>``: options, gravity, the mesh."""
    gv = scene.gravity.vector
    return [
        f'<mujoco model="dexplan {scene.name}">',
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="{_f(s.timestep)}" solver="Newton" '
        f'tolerance="{_f(s.solver_tolerance)}" iterations="{s.solver_iterations}" '
        f'integrator="implicitfast" cone="elliptic" impratio="{_f(s.impratio)}" '
        f'gravity="{_v3(gv[0], gv[1])}"/>',
        "  <asset>",
        f'    <mesh name="object" vertex="{_prism(scene.object.offsets, depth)}"/>',
        "  </asset>",
        "  <worldbody>",
    ]


def _palm_body(scene: Scene, thick: float, depth: float) -> list[str]:
    """The fixed palm, its frame at the palm's start point along its direction."""
    p = scene.palm
    u = p.direction
    return [
        f'    <body name="{PALM}" pos="{_v3(*p.start)}" '
        f'quat="{_hinge_quat(math.atan2(u[1], u[0]))}">',
        "      " + _link_geom(PALM, p.length, p.side_sign, thick, depth),
        "    </body>",
    ]


def _finger_bodies(scene: Scene, s: SimSettings, thick: float, depth: float) -> list[str]:
    """One body per finger with a hinge of the same name, its frame at the joint."""
    lines: list[str] = []
    for f in scene.fingers:
        mass = max(f.link_mass, MIN_LINK_MASS * scene.object.mass)
        lines += [
            f'    <body name="{f.name}" pos="{_v3(*f.joint)}">',
            f'      <joint name="{f.name}" type="hinge" axis="0 -1 0" '
            f'armature="{_f(s.finger_armature)}"/>',
            f'      <inertial pos="{_v3(f.link_center, 0.0)}" mass="{_f(mass)}" '
            f'diaginertia="{_f(mass)} {_f(mass)} {_f(mass)}"/>',
            "      " + _link_geom(f.name, f.length, f.side_sign, thick, depth),
            "    </body>",
        ]
    return lines


def _object_body_head(scene: Scene) -> list[str]:
    """The opening of the object's body: its x/z slides and hinge, its inertia and its
    (non-colliding) mesh; the collision geoms and ``</body>`` follow."""
    o = scene.object
    inertia = _polygon_inertia(scene)
    return [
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


def _object_body(scene: Scene, g: SheetGeometry, radius: float) -> list[str]:
    """The object on x/z slides and a hinge, with one vertex sphere per contact."""
    o = scene.object
    lines = _object_body_head(scene)
    cp, sp = math.cos(float(g.phi)), math.sin(float(g.phi))
    for i, c in enumerate(scene.contacts):
        # the link normal in the object frame at the start pose: R(-phi) n
        bx, by = world_points(0.0, 0.0, cp, -sp, float(g.nx[i]), float(g.ny[i]))
        w = c.offset(o)
        cx, cy = float(w[0]) + radius * bx, float(w[1]) + radius * by
        lines.append(
            f'      <geom name="vertex{i}" type="sphere" size="{_f(radius)}" '
            f'pos="{_v3(cx, cy)}" contype="0" conaffinity="0" rgba="0.8 0.2 0.1 1"/>'
        )
    lines.append("    </body>")
    return lines


def _actuators(scene: Scene, s: SimSettings) -> list[str]:
    """The fingers' velocity servos."""
    return [
        "  <actuator>",
        *(
            f'    <velocity name="{f.name}" joint="{f.name}" kv="{_f(s.servo_gain)}"/>'
            for f in scene.fingers
        ),
        "  </actuator>",
    ]


def _contact_pairs(scene: Scene, s: SimSettings, mu: float) -> list[str]:
    """One explicit contact pair per contact: its link's box and its vertex sphere."""
    solref = " ".join(_f(x) for x in s.solref)
    solimp = " ".join(_f(x) for x in s.solimp)
    solreffriction = " ".join(_f(x) for x in s.solreffriction)
    return [
        "  <contact>",
        *(
            f'    <pair name="contact{i}" geom1="{c.link}" geom2="vertex{i}" condim="3" '
            f'friction="{_f(mu)} {_f(mu)} 0 0 0" solref="{solref}" solimp="{solimp}" '
            f'solreffriction="{solreffriction}"/>'
            for i, c in enumerate(scene.contacts)
        ),
        "  </contact>",
    ]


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

    Raises
    ------
    ConfigurationError
        If ``theta`` is not one finite configuration or has no pose on ``sheet``.

    Examples
    --------
    >>> import numpy as np
    >>> from dexplan.model import default_scene
    >>> xml = model_xml(default_scene(), np.radians([105.0, 75.0]), sheet="+")
    >>> xml.count("<pair "), xml.count('axis="0 -1 0"')
    (3, 3)
    """
    th = as_configuration(scene, theta)
    g = sheet_geometry(scene, th, sheet=check_sheet(sheet))
    if not bool(g.solvable):
        raise ConfigurationError(f"no pose on sheet '{sheet}' at theta = {np.degrees(th)} deg")
    s = settings
    scale = scene.length_scale
    thick = s.link_thickness * scale
    depth = s.depth * scale
    lines = [
        *_header(scene, s, depth),
        *_palm_body(scene, thick, depth),
        *_finger_bodies(scene, s, thick, depth),
        *_object_body(scene, g, s.vertex_radius * scale),
        "  </worldbody>",
        *_actuators(scene, s),
        *_contact_pairs(scene, s, float(mu)),
        "</mujoco>",
    ]
    return "\n".join(lines) + "\n"
