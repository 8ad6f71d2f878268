"""Replaying an inter-cell plan in MuJoCo: the object rolls from one vertex onto the next
(issue 13, docs/mechanics.md section 14a).

An inter-cell plan (:class:`~dexplan.planning.intercell.InterCellPlan`) changes the
vertex that touches a link where the edge between the two vertices lies flush on it.
The model of :func:`~dexplan.sim.mjcf.model_xml` lets only the contacting vertices
collide, so this module builds another one, :func:`polygon_model_xml`, in which *every*
vertex of the polygon can touch *every* link, and :func:`replay_intercell` drives the
joints slowly along the plan without friction and watches which vertex touches each
link.

The object as its full polygon
------------------------------
The object collides as the polygon with its corners rounded to a small radius ``r``
(``settings.vertex_radius`` times the length scale): one sphere per vertex, inscribed in
the corner (its centre on the corner's bisector, at ``r / sin(alpha / 2)`` from the
vertex for the interior angle ``alpha``), and an explicit frictionless contact pair
between every link box and every sphere. The spheres' centres lie at distance ``r``
inside both edges of their corner, so the convex hull of the spheres is exactly the
polygon shrunk by ``r`` and grown again by ``r``: its edges are the polygon's own edges.
Against a straight link (a half-plane) a convex body touches first at the point of least
support, which is always on one of the corner arcs, so the spheres alone collide
exactly as that rounded polygon does (an edge's interior could only meet a link's end,
which a valid grasp keeps clear of). Hence

- an edge lies flush on a link exactly where the spheres of both its vertices touch the
  link: the switch of vertex happens at dexplan's edge-flush curve, with no model error;
- away from the flush configurations a vertex contact sits on the corner arc, and the
  object is at most ``r (1 / sin(alpha / 2) - 1)`` closer to the link than dexplan's
  sharp vertex (2.4e-5 of the scene's size on the default pentagon), and the contact
  point at most ``r / tan(alpha / 2)`` from the vertex.

Which vertex touches a link is read from MuJoCo's contacts: each contact's link (its
geom) and the object vertex nearest to its position, with the normal force summed per
(link, vertex). A transition of the plan (vertex ``a`` -> ``b`` on a link) is seen where
``b``'s share of the link's normal force, ``c_b / (c_a + c_b)``, first reaches one half
(interpolated linearly between samples; the force passes from ``a`` to ``b`` within one
sample, ~1e-3 deg of joint motion at the default speed); :class:`VertexSwitch` compares
the joint angles there with the plan's transition point.

A frictionless replay needs a plan whose frictionless forces stay moderate: the
``length`` plan of the default scene from (105, 75) to (136, 123) passes near (112, 85),
where the three contact normals nearly meet in a point and the frictionless forces reach
470 N (45 times the weight); there the engine's grasp (like any real frictionless one)
is lost. The ``mu`` plan (largest force 14 N, the command line's default objective) and
the ``force`` plan (11 N) replay cleanly.

Units: joint angles and speeds in radians (rad/s) in every argument and attribute,
except fields named ``*_deg``.

Examples
--------
>>> from dexplan.model import default_scene
>>> xml = polygon_model_xml(default_scene())
>>> xml.count("<pair "), xml.count('type="sphere"')
(15, 5)
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Final

import numpy as np
from numpy.typing import NDArray

from dexplan.errors import ConfigurationError
from dexplan.formations import Formation
from dexplan.mechanics import (
    DEFAULT_TOLERANCES,
    Tolerances,
    check_sheet,
    sheet_geometry,
    why_invalid,
    wrap_angle,
)
from dexplan.model import PALM, Scene
from dexplan.planning.result import json_float
from dexplan.sim.experiments import _check_speed, _force_scale
from dexplan.sim.mjcf import (
    _actuators,
    _f,
    _finger_bodies,
    _header,
    _object_body_head,
    _palm_body,
    _v3,
)
from dexplan.sim.results import _freeze_arrays, _json_floats, _pose_deg
from dexplan.sim.settings import (
    DEFAULT_MODE_TOLERANCES,
    DEFAULT_SETTINGS,
    DEFAULT_SPEED,
    SimSettings,
)
from dexplan.sim.simulation import _Simulation, require_mujoco

if TYPE_CHECKING:
    from dexplan.planning.intercell import InterCellPlan

__all__ = [
    "INTERCELL_ANGLE_TOL_DEG",
    "INTERCELL_POSITION_RTOL",
    "INTERCELL_SWITCH_TOL_DEG",
    "IntercellReplay",
    "VertexSwitch",
    "polygon_model_xml",
    "replay_intercell",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Largest distance (degrees, in the joint-angle plane) between the simulated and the
#: planned joint angles of a transition that counts as agreement. Measured on the default
#: scene's plans from (105, 75) to (136, 123) in formation 1-5-4 (one transition, vertex
#: 3 -> 4 on finger2): 0.006 deg on the ``force`` plan and 0.022 deg on the ``mu`` plan,
#: the same at 0.002 to 0.01 rad/s and for vertex radii 2.5e-5 to 1e-4 (the soft
#: contacts' penetration moves the pose, and with it the flush configuration; along a
#: path that crosses the flush curve obliquely this shows as a larger distance along the
#: path). 0.25 deg (the default grid's step) is ten times that; a wrong vertex, a missed
#: switch or a sharp-corner model is off by degrees or never switches.
INTERCELL_SWITCH_TOL_DEG: Final = 0.25

#: Largest distance between the simulated and the predicted object position, relative to
#: the scene's length scale, along the plan and at the goal, that counts as agreement.
#: Measured: 3e-5 along the drive and 2.5e-5 at the goal on the default scene, nearly all
#: of it the rounded corners (the object sits up to ``r (1 / sin(alpha / 2) - 1)`` closer
#: to a link, proportional to the vertex radius: 1.1e-5 at a quarter of the default
#: radius); 1e-3 is thirty times that.
INTERCELL_POSITION_RTOL: Final = 1e-3

#: Largest difference (degrees) between the simulated and the predicted object angle
#: along the plan and at the goal that counts as agreement. Measured: at most 0.035 deg
#: along the drive (at the start pose, from the rounded corners; proportional to the
#: vertex radius) and 0.008 deg at the goal; 0.25 deg is seven times that.
INTERCELL_ANGLE_TOL_DEG: Final = 0.25

#: Time (s) the joints are held at the goal before the final pose is measured.
_FINAL_HOLD: Final = 0.2


# ----------------------------------------------------------------------------
# the model
# ----------------------------------------------------------------------------


def corner_centres(vertices: Array, radius: float) -> Array:
    """Centres (k, 2) of the circles of ``radius`` inscribed in the corners of a convex
    counter-clockwise polygon (k, 2): on each corner's bisector, at ``radius /
    sin(alpha / 2)`` from the vertex (``alpha`` its interior angle), so at ``radius``
    from both of its edges."""
    v = np.asarray(vertices, dtype=np.float64)
    to_prev = np.roll(v, 1, axis=0) - v
    to_next = np.roll(v, -1, axis=0) - v
    a = to_prev / np.linalg.norm(to_prev, axis=1, keepdims=True)
    b = to_next / np.linalg.norm(to_next, axis=1, keepdims=True)
    bis = a + b
    bis /= np.linalg.norm(bis, axis=1, keepdims=True)
    half = 0.5 * np.arccos(np.clip(np.sum(a * b, axis=1), -1.0, 1.0))
    return np.asarray(v + (radius / np.sin(half))[:, None] * bis)


def _links(scene: Scene) -> tuple[str, ...]:
    """The links every vertex may touch: the palm, then the fingers."""
    return (PALM, *(f.name for f in scene.fingers))


def polygon_model_xml(
    scene: Scene, *, mu: float = 0.0, settings: SimSettings = DEFAULT_SETTINGS
) -> str:
    """The MuJoCo model (MJCF text) of a scene whose object collides as its whole polygon.

    The palm, the fingers, their servos, the object's joints and inertia are those of
    :func:`~dexplan.sim.mjcf.model_xml`; the object collides through one sphere per
    vertex, ``vertex<k>`` (0-based), inscribed in its corner (see the module docs), and
    contact pair ``<link>_vertex<k>`` joins every link (palm and fingers) with every
    vertex. Unlike :func:`~dexplan.sim.mjcf.model_xml`, the model does not depend on the
    start configuration.

    Parameters
    ----------
    scene : Scene
    mu : float
        Friction coefficient of the pairs (0: frictionless, ``condim`` 1).
    settings : SimSettings

    Returns
    -------
    str
        MJCF text for ``mujoco.MjModel.from_xml_string``.
    """
    s = settings
    scale = scene.length_scale
    thick = s.link_thickness * scale
    depth = s.depth * scale
    radius = s.vertex_radius * scale
    centres = corner_centres(scene.object.offsets, radius)
    lines = [
        *_header(scene, s, depth),
        *_palm_body(scene, thick, depth),
        *_finger_bodies(scene, s, thick, depth),
        *_object_body_head(scene),
        *(
            f'      <geom name="vertex{k}" type="sphere" size="{_f(radius)}" '
            f'pos="{_v3(float(c[0]), float(c[1]))}" contype="0" conaffinity="0" '
            'rgba="0.8 0.2 0.1 1"/>'
            for k, c in enumerate(centres)
        ),
        "    </body>",
        "  </worldbody>",
        *_actuators(scene, s),
        *_pairs(scene, s, float(mu)),
        "</mujoco>",
    ]
    return "\n".join(lines) + "\n"


def _pairs(scene: Scene, s: SimSettings, mu: float) -> list[str]:
    """One explicit contact pair per (link, vertex)."""
    solref = " ".join(_f(x) for x in s.solref)
    solimp = " ".join(_f(x) for x in s.solimp)
    condim = 1 if mu == 0.0 else 3
    return [
        "  <contact>",
        *(
            f'    <pair name="{link}_vertex{k}" geom1="{link}" geom2="vertex{k}" '
            f'condim="{condim}" friction="{_f(mu or 1.0)} {_f(mu or 1.0)} 0 0 0" '
            f'solref="{solref}" solimp="{solimp}"/>'
            for link in _links(scene)
            for k in range(scene.object.n_vertices)
        ),
        "  </contact>",
    ]


# ----------------------------------------------------------------------------
# the simulation
# ----------------------------------------------------------------------------


class _PolygonSimulation(_Simulation):
    """:class:`~dexplan.sim.simulation._Simulation` of :func:`polygon_model_xml` (its
    state, motion and joint helpers), measuring the contacts per (link, vertex)."""

    def __init__(self, scene: Scene, settings: SimSettings) -> None:
        self._load(scene, settings, polygon_model_xml(scene, settings=settings))
        m = self.model
        self.links = _links(scene)
        self.link_geom = {int(m.geom(name).id): i for i, name in enumerate(self.links)}
        self.offsets = np.asarray(scene.object.offsets, dtype=np.float64)

    def pose(self) -> Array:
        """The object's pose (x, y, phi), phi wrapped to (-pi, pi]."""
        x, y, phi = (float(v) for v in self.data.qpos[self.object_q])
        return np.array([x, y, float(wrap_angle(phi))])

    def vertex_forces(self) -> tuple[Array, IntArray]:
        """Normal force (links, vertices) of every link on every vertex, and the number of
        contact points: each contact assigned to its link's geom and to the vertex
        nearest to its position."""
        m, d, mj = self.model, self.data, self.mj
        n_l, n_v = len(self.links), self.offsets.shape[0]
        force = np.zeros((n_l, n_v))
        count = np.zeros((n_l, n_v), dtype=np.int64)
        x, y, phi = (float(v) for v in d.qpos[self.object_q])
        c, s = math.cos(phi), math.sin(phi)
        for k in range(d.ncon):
            con = d.contact[k]
            g1, g2 = int(con.geom1), int(con.geom2)
            link = self.link_geom.get(g1, self.link_geom.get(g2))
            if link is None:  # pragma: no cover - only link-vertex pairs exist
                continue
            px, py = float(con.pos[0]) - x, float(con.pos[2]) - y
            local = np.array([c * px + s * py, -s * px + c * py])
            vertex = int(np.argmin(np.linalg.norm(self.offsets - local, axis=1)))
            mj.mj_contactForce(m, d, k, self._force)
            force[link, vertex] += float(self._force[0])
            count[link, vertex] += 1
        return force, count


# ----------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class VertexSwitch:
    """One planned transition against the simulation.

    Attributes
    ----------
    link : str
    edge : (int, int)
        The vertex (0-based) on the link before and after.
    predicted_theta_deg : (2,) the plan's transition point (degrees)
    predicted_travel_deg : float
        Its joint-space distance along the plan from the start (degrees).
    theta_deg : (2,) simulated joint angles where vertex ``edge[1]`` carries half of the
        link's normal force (degrees; NaN if it never does)
    travel_deg : float
        Their joint-space distance along the plan (degrees).
    first_touch_deg, last_touch_deg : float
        Distance along the plan (degrees) of the first sample where ``edge[1]`` touches
        the link and of the last where ``edge[0]`` does (NaN if never).
    error_deg : float
        ``|theta_deg - predicted_theta_deg|`` (degrees).
    tol_deg : float
        The tolerance on ``error_deg``.
    """

    link: str
    edge: tuple[int, int]
    predicted_theta_deg: Array
    predicted_travel_deg: float
    theta_deg: Array
    travel_deg: float
    first_touch_deg: float
    last_touch_deg: float
    error_deg: float
    tol_deg: float

    def __post_init__(self) -> None:
        _freeze_arrays(self)

    @property
    def travel_error_deg(self) -> float:
        """Signed distance along the plan from the planned to the simulated switch
        (degrees; > 0: the simulated switch comes later)."""
        return self.travel_deg - self.predicted_travel_deg

    @property
    def agrees(self) -> bool:
        """The switch was seen within ``tol_deg`` of the planned point."""
        return math.isfinite(self.error_deg) and self.error_deg <= self.tol_deg

    def to_dict(self) -> dict[str, Any]:
        """JSON (vertices 1-based)."""
        return {
            "link": self.link,
            "edge": [self.edge[0] + 1, self.edge[1] + 1],
            "predicted_theta_deg": self.predicted_theta_deg.tolist(),
            "predicted_travel_deg": self.predicted_travel_deg,
            "theta_deg": _json_floats(self.theta_deg),
            "travel_deg": json_float(self.travel_deg),
            "travel_error_deg": json_float(self.travel_error_deg),
            "first_touch_deg": json_float(self.first_touch_deg),
            "last_touch_deg": json_float(self.last_touch_deg),
            "error_deg": json_float(self.error_deg),
            "tol_deg": self.tol_deg,
            "agrees": self.agrees,
        }


@dataclass(frozen=True)
class IntercellReplay:
    """A frictionless MuJoCo replay of an inter-cell plan (:func:`replay_intercell`).

    Attributes
    ----------
    scene_name : str
    links : tuple of str
        The links of the per-link arrays (palm, then fingers).
    chain : tuple of str
        The plan's formations in order ("1-5-3", "1-5-4").
    sheets : tuple of str
        Their sheets.
    speed : float
        Joint speed of the drive (rad/s).
    waypoints : (m, 2) the plan's waypoints (radians)
    time : (k,) simulated time of each sample (s)
    theta : (k, 2) simulated joint angles (radians)
    travel : (k,) commanded joint-space distance along the plan (radians)
    pose : (k, 3) simulated object pose (x, y, phi radians)
    predicted_pose : (k, 3) dexplan's pose at the simulated joint angles in the planned
        formation there (the segment the sample's travel falls in)
    vertex_forces : (k, links, vertices) normal force of each link on each vertex
    touching : (k, links) the vertex (0-based) carrying the most normal force on each
        link, -1 where the link touches nothing
    observed_chain : tuple of str
        The formations the engine passed through (``touching`` of the contact links,
        consecutive repeats merged; "x" for a contact link touching nothing).
    switches : tuple of VertexSwitch
        One per planned transition.
    final_pose, goal_pose : (3,) the simulated pose after the drive (the joints held for
        a moment at the goal) and dexplan's in the goal formation at the goal
    length_scale : float
    position_rtol, angle_tol_deg : float
        The tolerances on the pose errors.
    seconds : float
        Wall time of the simulation.
    """

    scene_name: str
    links: tuple[str, ...]
    chain: tuple[str, ...]
    sheets: tuple[str, ...]
    speed: float
    waypoints: Array
    time: Array
    theta: Array
    travel: Array
    pose: Array
    predicted_pose: Array
    vertex_forces: Array
    touching: IntArray
    observed_chain: tuple[str, ...]
    switches: tuple[VertexSwitch, ...]
    final_pose: Array
    goal_pose: Array
    length_scale: float
    position_rtol: float
    angle_tol_deg: float
    seconds: float

    def __post_init__(self) -> None:
        _freeze_arrays(self)

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.time.size)

    @property
    def final_position_error(self) -> float:
        """Distance between the final and the goal position, relative to the length scale."""
        return float(np.hypot(*(self.final_pose[:2] - self.goal_pose[:2]))) / self.length_scale

    @property
    def final_angle_error_deg(self) -> float:
        """|final phi - goal phi| (degrees)."""
        return abs(math.degrees(float(wrap_angle(self.final_pose[2] - self.goal_pose[2]))))

    @property
    def path_position_error(self) -> float:
        """Largest position error along the drive, relative to the length scale."""
        d = np.hypot(*(self.pose[:, :2] - self.predicted_pose[:, :2]).T)
        return float(np.nanmax(d)) / self.length_scale

    @property
    def path_angle_error_deg(self) -> float:
        """Largest angle error along the drive (degrees)."""
        d = np.abs(wrap_angle(self.pose[:, 2] - self.predicted_pose[:, 2]))
        return math.degrees(float(np.nanmax(d)))

    @property
    def max_switch_error_deg(self) -> float:
        """The largest switch error (degrees; 0 without transitions, NaN if one was not
        seen)."""
        errs = [s.error_deg for s in self.switches]
        return float(max(errs)) if errs else 0.0

    @property
    def pose_agrees(self) -> bool:
        """The final pose and the poses along the drive are within the tolerances."""
        return (
            self.final_position_error <= self.position_rtol
            and self.final_angle_error_deg <= self.angle_tol_deg
            and self.path_position_error <= self.position_rtol
            and self.path_angle_error_deg <= self.angle_tol_deg
        )

    @property
    def agrees(self) -> bool:
        """The engine passed through the planned formations, each switch within its
        tolerance, and the poses agree (:attr:`pose_agrees`)."""
        return (
            self.observed_chain == self.chain
            and all(s.agrees for s in self.switches)
            and self.pose_agrees
        )

    def to_dict(self, *, every: int = 1) -> dict[str, Any]:
        """JSON: the verdicts and errors, the switches, and every ``every``-th sample
        (angles in degrees, vertices 1-based)."""
        sel = slice(None, None, max(1, int(every)))
        return {
            "scene": self.scene_name,
            "agrees": self.agrees,
            "chain": list(self.chain),
            "observed_chain": list(self.observed_chain),
            "sheets": list(self.sheets),
            "speed_deg_per_s": math.degrees(self.speed),
            "switches": [s.to_dict() for s in self.switches],
            "max_switch_error_deg": json_float(self.max_switch_error_deg),
            "final_pose": _pose_deg(self.final_pose),
            "goal_pose": _pose_deg(self.goal_pose),
            "final_position_error": self.final_position_error,
            "final_angle_error_deg": self.final_angle_error_deg,
            "path_position_error": self.path_position_error,
            "path_angle_error_deg": self.path_angle_error_deg,
            "position_rtol": self.position_rtol,
            "angle_tol_deg": self.angle_tol_deg,
            "n_samples": self.n_samples,
            "seconds": self.seconds,
            "links": list(self.links),
            "samples": {
                "every": max(1, int(every)),
                "time": self.time[sel].tolist(),
                "theta_deg": np.degrees(self.theta[sel]).tolist(),
                "travel_deg": np.degrees(self.travel[sel]).tolist(),
                "pose": [_pose_deg(p) for p in self.pose[sel]],
                "predicted_pose": [_pose_deg(p) for p in self.predicted_pose[sel]],
                "touching": (self.touching[sel] + 1).tolist(),
            },
        }


# ----------------------------------------------------------------------------
# the replay
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class _Spec:
    """What a replay needs of an inter-cell plan (joint angles in radians)."""

    waypoints: Array
    formations: tuple[Formation, ...]
    sheets: tuple[str, ...]
    transition_travel: Array  # (transitions,) distance along the plan of each (radians)
    transitions: tuple[tuple[str, tuple[int, int], Array], ...]  # link, edge, theta (deg)


def _spec(
    waypoints_deg: Array,
    formations: Sequence[Formation],
    sheets: Sequence[str],
    transitions: Sequence[tuple[str, tuple[int, int], Array]],
) -> _Spec:
    pts = np.radians(np.asarray(waypoints_deg, dtype=np.float64))
    if pts.ndim != 2 or pts.shape[0] < 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
        raise ConfigurationError(
            f"an inter-cell plan needs at least two finite waypoints of two joint angles, got "
            f"shape {pts.shape}"
        )
    if len(formations) != len(transitions) + 1 or len(sheets) != len(formations):
        raise ConfigurationError(
            f"an inter-cell plan has one transition fewer than segments, got "
            f"{len(formations)} segments and {len(transitions)} transitions"
        )
    travel = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    at = [
        float(travel[int(np.argmin(np.linalg.norm(pts - np.radians(th), axis=1)))])
        for _, _, th in transitions
    ]
    return _Spec(
        waypoints=pts,
        formations=tuple(formations),
        sheets=tuple(check_sheet(s) for s in sheets),
        transition_travel=np.array(at),
        transitions=tuple(transitions),
    )


def _spec_of(plan: InterCellPlan | Mapping[str, Any]) -> _Spec:
    """The replay's view of an inter-cell plan or of its JSON document."""
    if not isinstance(plan, Mapping):
        return _spec(
            plan.path.theta_deg,
            [s.formation for s in plan.segments],
            [s.plan.sheet for s in plan.segments],
            [
                (t.link, (int(t.edge[0]), int(t.edge[1])), np.asarray(t.theta_deg, np.float64))
                for t in plan.transitions
            ],
        )
    try:
        pts = np.array([w["theta_deg"] for w in plan["waypoints"]], dtype=np.float64)
        segs = list(plan["segments"])
        formations = [
            Formation(
                tuple(int(v) - 1 for v, _ in seg["contacts"]),
                tuple(str(lk) for _, lk in seg["contacts"]),
            )
            for seg in segs
        ]
        sheets = [str(seg["sheet"]) for seg in segs]
        trans = [
            (
                str(t["link"]),
                (int(t["edge"][0]) - 1, int(t["edge"][1]) - 1),
                np.asarray(t["theta_deg"], dtype=np.float64),
            )
            for t in plan["transitions"]
        ]
    except (KeyError, TypeError, ValueError, IndexError):
        raise ConfigurationError(
            "not an inter-cell plan document (plan.json of 'dexplan plan --goal-contacts': "
            "'waypoints' with 'theta_deg', 'segments' with 'contacts' and 'sheet', "
            "'transitions' with 'link', 'edge' and 'theta_deg')"
        ) from None
    return _spec(pts, formations, sheets, trans)


def _travel_at(t: float, speed: float, ramp: float, total: float) -> float:
    """Distance along the path (radians) at time ``t`` of a drive over ``total`` whose
    speed rises linearly from 0 to ``speed`` over ``ramp`` seconds and falls back to 0
    over the last ``ramp`` seconds (both shortened to ``total / speed`` on a short path)."""
    ramp = min(ramp, total / speed)
    end = total / speed + ramp
    if t >= end:
        return total
    if t > end - ramp:
        return total - 0.5 * speed * (end - t) ** 2 / ramp
    if t < ramp:
        return 0.5 * speed * t * t / ramp
    return speed * (t - 0.5 * ramp)


def _drive(
    sim: _PolygonSimulation, waypoints: Array, speed: float
) -> tuple[list[float], list[Array], list[float], list[Array], list[Array], list[IntArray]]:
    """Drive the joints through the waypoints, sampling every ``settings.sample_steps``
    steps: (time, theta, travel, pose, forces, counts).

    The joint-space speed rises linearly from 0 to ``speed`` over
    ``settings.transient_time`` and falls back to 0 as much before the goal: a
    frictionless contact cannot pull, and a link that starts (or stops) at full speed
    leaves the object for a moment. Each chunk of steps ends on the path at the distance
    of its end time (a chunk across a waypoint cuts the corner by less than one chunk's
    travel, 2e-5 rad at the default speed).
    """
    s = sim.settings
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))])
    total = float(cum[-1])
    out: tuple[list[Any], ...] = ([], [], [], [], [], [])
    t = 0.0
    chunk = s.sample_steps * s.timestep
    travel = 0.0
    while travel < total:
        t += chunk
        travel = _travel_at(t, speed, s.transient_time, total)
        point = np.array([np.interp(travel, cum, waypoints[:, j]) for j in range(2)])
        sim.step_towards(point, s.sample_steps)
        force, count = sim.vertex_forces()
        values = (float(sim.data.time), sim.theta(), travel, sim.pose(), force, count)
        for lst, v in zip(out, values, strict=True):
            lst.append(v)
    return out  # type: ignore[return-value]


def _crossing(
    share: Array, travel: Array, theta: Array, start: int
) -> tuple[int, float, Array, float] | None:
    """The first sample from ``start`` where ``share`` reaches one half: (index, travel,
    theta, fraction), interpolated linearly from the sample before."""
    idx = np.flatnonzero(share[start:] >= 0.5)
    if idx.size == 0:
        return None
    k = start + int(idx[0])
    if k == 0 or not math.isfinite(float(share[k - 1])):
        return k, float(travel[k]), theta[k], 1.0
    s0, s1 = float(share[k - 1]), float(share[k])
    u = (0.5 - s0) / (s1 - s0) if s1 > s0 else 1.0
    return (
        k,
        float(travel[k - 1] + u * (travel[k] - travel[k - 1])),
        theta[k - 1] + u * (theta[k] - theta[k - 1]),
        u,
    )


def _observed_chain(touching: IntArray, link_index: Sequence[int]) -> tuple[str, ...]:
    """The sequence of formations seen (consecutive repeats merged)."""
    chain: list[str] = []
    for row in touching[:, list(link_index)]:
        label = "-".join("x" if v < 0 else str(int(v) + 1) for v in row)
        if not chain or chain[-1] != label:
            chain.append(label)
    return tuple(chain)


def _check_spec(scene: Scene, spec: _Spec) -> None:
    """ConfigurationError unless the plan's links and vertices exist in ``scene``."""
    links = _links(scene)
    n_v = scene.object.n_vertices
    for f in spec.formations:
        if len(f.links) != scene.n_contacts or any(lk not in links for lk in f.links):
            raise ConfigurationError(
                f"the plan's formation {f.label} on {', '.join(f.links)} does not fit scene "
                f"{scene.name!r} (links {', '.join(links)}, {scene.n_contacts} contacts)"
            )
        if any(not 0 <= v < n_v for v in f.vertices):
            raise ConfigurationError(
                f"the plan's formation {f.label} names a vertex the object (vertices 1 to "
                f"{n_v}) does not have"
            )
    for link, (a, b), _ in spec.transitions:
        if link not in links or not (0 <= a < n_v and 0 <= b < n_v):
            raise ConfigurationError(
                f"the plan's transition {a + 1} -> {b + 1} on {link} does not fit scene "
                f"{scene.name!r}"
            )


def replay_intercell(
    scene: Scene,
    plan: InterCellPlan | Mapping[str, Any],
    *,
    speed: float = DEFAULT_SPEED,
    settings: SimSettings = DEFAULT_SETTINGS,
    switch_tol_deg: float = INTERCELL_SWITCH_TOL_DEG,
    position_rtol: float = INTERCELL_POSITION_RTOL,
    angle_tol_deg: float = INTERCELL_ANGLE_TOL_DEG,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> IntercellReplay:
    """Replay an inter-cell plan without friction in a model where every vertex can touch
    every link, and compare the vertex switches and the poses with the plan.

    The object is placed at dexplan's pose of the start (in the first segment's formation
    and sheet) and settled; the joints then move through the plan's waypoints (the speed
    rising from 0 to ``speed`` over ``settings.transient_time`` and falling back to 0 as
    much before the goal), and at every sample the
    engine's contacts say which vertex touches each link (see the module docs). Each
    planned transition (vertex ``a`` -> ``b`` on a link) is located where ``b`` first
    carries half of that link's normal force, and compared with the plan's transition
    point. The simulated pose is compared with dexplan's at the simulated joint angles in
    the planned formation all along, and, after holding the joints at the goal, with the
    goal's pose in the goal formation on the plan's last sheet.

    Parameters
    ----------
    scene : Scene
        The plan's scene.
    plan : InterCellPlan or mapping
        From :func:`~dexplan.planning.plan_intercell`, or its JSON document (``to_dict()``,
        the plan.json of ``dexplan plan --goal-contacts``).
    speed : float
        Joint-space speed (rad/s). Measured on the default scene: the replay keeps the
        planned formations at 0.002 to 0.005 rad/s on every plan tried, and at 0.01 rad/s
        on the ``force`` plan; faster, a contact with a small force opens for a moment at
        a corner of the path (a frictionless contact cannot pull the object round it).
    settings : SimSettings
        ``vertex_radius`` is the corners' radius; ``sample_steps`` the steps between
        samples.
    switch_tol_deg, position_rtol, angle_tol_deg : float
        Tolerances of the verdict (:data:`INTERCELL_SWITCH_TOL_DEG`,
        :data:`INTERCELL_POSITION_RTOL`, :data:`INTERCELL_ANGLE_TOL_DEG`).
    tol : Tolerances
        Used to check that the start is a valid grasp.

    Returns
    -------
    IntercellReplay

    Raises
    ------
    ConfigurationError
        If MuJoCo is missing, the speed is not positive, the plan (or document) does not
        fit the scene or does not start at a valid grasp of its first formation.
    """
    t_start = time.perf_counter()
    require_mujoco()
    v = _check_speed(speed)
    spec = _spec_of(plan)
    _check_spec(scene, spec)
    pts = spec.waypoints
    scenes = [f.scene_of(scene) for f in spec.formations]
    sheets = spec.sheets
    reason = why_invalid(scenes[0], np.degrees(pts[0]), sheet=sheets[0], tol=tol)
    if reason != "valid":
        t1, t2 = np.degrees(pts[0])
        raise ConfigurationError(
            f"the plan's start ({t1:g}, {t2:g}) deg is not a valid grasp of formation "
            f"{spec.formations[0].label} on sheet '{sheets[0]}' ({reason})"
        )
    sim = _PolygonSimulation(scene, settings)
    sim.place(pts[0], sheet_geometry(scenes[0], pts[0], sheet=sheets[0]).pose)
    sim.hold(settings.settle_time)
    times, thetas, travels, poses, forces, counts = _drive(sim, pts, v)
    sim.hold(_FINAL_HOLD)
    final_pose = sim.pose()
    theta, travel = np.array(thetas), np.array(travels)
    vf, cnt = np.array(forces), np.array(counts)
    touch = (cnt > 0) & (vf > DEFAULT_MODE_TOLERANCES.separation * _force_scale(scene))
    touching = np.where(touch.any(axis=2), np.argmax(np.where(touch, vf, -1.0), axis=2), -1)
    # the planned formation at each sample (a transition point: the earlier one) and its pose
    seg = np.searchsorted(spec.transition_travel, travel, side="left")
    predicted = np.full((travel.size, 3), np.nan)
    for i, (sc, sh) in enumerate(zip(scenes, sheets, strict=True)):
        sel = seg == i
        if sel.any():
            predicted[sel] = sheet_geometry(sc, theta[sel], sheet=sh).pose
    links = _links(scene)
    switches = []
    start = 0
    for (link, edge, th_pred), tr_pred in zip(
        spec.transitions, spec.transition_travel, strict=True
    ):
        sw, start = _switch(
            links.index(link),
            link,
            edge,
            th_pred,
            float(tr_pred),
            vf,
            touch,
            travel,
            theta,
            start,
            float(switch_tol_deg),
        )
        switches.append(sw)
    goal = sheet_geometry(scenes[-1], pts[-1], sheet=sheets[-1]).pose
    return IntercellReplay(
        scene_name=scene.name,
        links=links,
        chain=tuple(f.label for f in spec.formations),
        sheets=sheets,
        speed=v,
        waypoints=pts,
        time=np.array(times),
        theta=theta,
        travel=travel,
        pose=np.array(poses),
        predicted_pose=predicted,
        vertex_forces=vf,
        touching=touching.astype(np.int64),
        observed_chain=_observed_chain(touching, [links.index(c.link) for c in scene.contacts]),
        switches=tuple(switches),
        final_pose=final_pose,
        goal_pose=np.asarray(goal, dtype=np.float64),
        length_scale=float(scene.length_scale),
        position_rtol=float(position_rtol),
        angle_tol_deg=float(angle_tol_deg),
        seconds=time.perf_counter() - t_start,
    )


def _switch(
    li: int,
    link: str,
    edge: tuple[int, int],
    th_pred: Array,
    tr_pred: float,
    vf: Array,
    touch: NDArray[np.bool_],
    travel: Array,
    theta: Array,
    start: int,
    tol_deg: float,
) -> tuple[VertexSwitch, int]:
    """The simulated switch of one planned transition, searched from sample ``start``;
    also the sample to search the next one from."""
    a, b = edge
    fa, fb = vf[:, li, a], vf[:, li, b]
    tot = fa + fb
    share = np.where(tot > 0, fb / np.where(tot > 0, tot, 1.0), np.nan)
    hit = _crossing(share, travel, theta, start)
    later = np.arange(travel.size) >= start
    b_touch = np.flatnonzero(touch[:, li, b] & later)
    first = math.degrees(float(travel[b_touch[0]])) if b_touch.size else math.nan
    if hit is None:
        th_sim, tr_sim, err, nxt = np.full(2, np.nan), math.nan, math.nan, start
        a_touch = np.flatnonzero(touch[:, li, a] & later)
    else:
        nxt, tr_rad, th_rad, _ = hit
        th_sim, tr_sim = np.degrees(th_rad), math.degrees(tr_rad)
        err = float(np.linalg.norm(th_sim - th_pred))
        a_touch = np.flatnonzero(touch[:, li, a] & later & (np.arange(travel.size) < nxt))
    last = math.degrees(float(travel[a_touch[-1]])) if a_touch.size else math.nan
    return (
        VertexSwitch(
            link=link,
            edge=(int(a), int(b)),
            predicted_theta_deg=np.asarray(th_pred, dtype=np.float64),
            predicted_travel_deg=math.degrees(tr_pred),
            theta_deg=np.asarray(th_sim, dtype=np.float64),
            travel_deg=tr_sim,
            first_touch_deg=first,
            last_touch_deg=last,
            error_deg=err,
            tol_deg=tol_deg,
        ),
        nxt,
    )
