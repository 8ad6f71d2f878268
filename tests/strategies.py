"""Shared test helpers: Hypothesis strategies for random scenes, and reference computations.

The reference functions here recompute docs/mechanics.md quantities one configuration at a
time, straight from the scene's parts (link frames, object vertices, gravity), with plain
NumPy linear algebra. They deliberately share no code with ``dexplan.model.hand`` (link
frames and point Jacobians) or ``dexplan.mechanics`` so that agreement means something.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from typing import Any

import numpy as np
from hypothesis import strategies as st
from numpy.typing import NDArray

from dexplan.model import DEFAULT_SCENE_TOML, PALM, Scene, scene_from_dict, scene_to_dict

Array = NDArray[np.float64]

# ----------------------------------------------------------------------------
# Hypothesis strategies
# ----------------------------------------------------------------------------


def _finite(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def convex_polygons(draw: st.DrawFn, min_vertices: int = 4, max_vertices: int = 8) -> list:
    """Strictly convex counter-clockwise polygons: points on a random ellipse at sorted
    angles with bounded gaps (so no vertex is nearly collinear with its neighbours)."""
    n = draw(st.integers(min_vertices, max_vertices))
    gaps = np.array(draw(st.lists(_finite(0.35, 1.0), min_size=n, max_size=n)))
    start = draw(_finite(-math.pi, math.pi))
    ang = start + 2.0 * math.pi * np.cumsum(gaps) / gaps.sum()
    rx, ry = draw(_finite(0.6, 1.8)), draw(_finite(0.6, 1.8))
    tilt = draw(_finite(-math.pi, math.pi))
    shift = np.array([draw(_finite(-0.4, 0.4)), draw(_finite(-0.4, 0.4))])
    pts = np.stack([rx * np.cos(ang), ry * np.sin(ang)], axis=-1)
    c, s = math.cos(tilt), math.sin(tilt)
    pts = pts @ np.array([[c, s], [-s, c]]) + shift
    return [[float(x), float(y)] for x, y in pts]


@st.composite
def scene_dicts(draw: st.DrawFn) -> dict[str, Any]:
    """Scene dictionaries (the TOML shape): random convex object, palm, joints, sides,
    link masses, contact vertices and their order, finger order, gravity and nominal
    joint velocity."""
    verts = draw(convex_polygons())
    nv = len(verts)
    half = draw(_finite(1.2, 3.5))
    fingers = []
    for name, sign in (("fa", 1.0), ("fb", -1.0)):
        length = draw(_finite(2.5, 8.0))
        fingers.append(
            {
                "name": name,
                "joint": [sign * draw(_finite(0.3, 1.3)) * half, draw(_finite(-0.6, 0.6))],
                "length": length,
                "side": draw(st.sampled_from(["left", "right"])),
                "link_mass": draw(_finite(0.0, 0.6)),
                "link_center": draw(_finite(0.0, 1.0)) * length,
            }
        )
    if draw(st.booleans()):
        fingers.reverse()
    vertices = draw(st.permutations(range(nv)))[:3]
    links = draw(st.permutations([PALM, "fa", "fb"]))
    gang = draw(_finite(-math.pi, math.pi))
    vang = draw(_finite(-math.pi, math.pi))
    data: dict[str, Any] = {
        "name": "hypothesis",
        "object": {"vertices": verts, "mass": draw(_finite(0.2, 3.0))},
        "palm": {
            "from": [-half, 0.0],
            "to": [half, 0.0],
            "side": draw(st.sampled_from(["left", "right"])),
        },
        "fingers": fingers,
        "contacts": [{"vertex": v + 1, "link": k} for v, k in zip(vertices, links, strict=True)],
        "gravity": {
            "magnitude": draw(_finite(1.0, 15.0)),
            "direction": [math.cos(gang), math.sin(gang)],
        },
        "analysis": {"nominal_joint_velocity": [math.cos(vang), math.sin(vang)]},
    }
    if draw(st.booleans()):
        data["object"]["external_wrench"] = [
            draw(_finite(-2.0, 2.0)),
            draw(_finite(-2.0, 2.0)),
            draw(_finite(-1.0, 1.0)),
        ]
    return data


@st.composite
def scenes(draw: st.DrawFn) -> Scene:
    """Validated random scenes, then moved rigidly (random palm orientation and place)."""
    scene = scene_from_dict(draw(scene_dicts()))
    angle = draw(_finite(-math.pi, math.pi))
    offset = (draw(_finite(-2.0, 2.0)), draw(_finite(-2.0, 2.0)))
    return scene.transformed(angle, offset)


@st.composite
def near_default_scenes(draw: st.DrawFn) -> Scene:
    """The default scene perturbed (vertices, palm, joints, masses, gravity direction) with
    contacts and fingers listed in random orders: random scenes that keep a valid region."""
    data = tomllib.loads(DEFAULT_SCENE_TOML)
    jitter = _finite(-0.08, 0.08)
    data["object"]["vertices"] = [
        [x + draw(jitter), y + draw(jitter)] for x, y in data["object"]["vertices"]
    ]
    data["object"]["mass"] = draw(_finite(0.3, 3.0))
    half = 2.2 + draw(_finite(-0.3, 0.3))
    data["palm"]["from"], data["palm"]["to"] = [-half, 0.0], [half, 0.0]
    for f in data["fingers"]:
        f["joint"] = [f["joint"][0] + draw(_finite(-0.3, 0.3)), draw(_finite(-0.2, 0.2))]
        f["link_mass"] = draw(_finite(0.0, 0.5))
        f["link_center"] = draw(_finite(0.0, 1.0)) * f["length"]
    data["contacts"] = draw(st.permutations(data["contacts"]))
    data["fingers"] = draw(st.permutations(data["fingers"]))
    g = draw(_finite(-0.4, 0.4))
    data["gravity"]["direction"] = [math.sin(g), -math.cos(g)]
    scene = scene_from_dict(data)
    return scene.transformed(draw(_finite(-math.pi, math.pi)), (draw(jitter), draw(jitter)))


def scaled_scene(scene: Scene, length: float, force: float = 1.0) -> Scene:
    """``scene`` with every length multiplied by ``length`` (vertices, centre of mass, palm,
    joints, link lengths and centres, the external moment) and every force by ``force``
    (gravity, hence every weight, and the external wrench), read back through the scene
    validator: the same physical scene in other units."""
    d = scene_to_dict(scene)
    o = d["object"]
    o["vertices"] = [[x * length, y * length] for x, y in o["vertices"]]
    o["center_of_mass"] = [x * length for x in o["center_of_mass"]]
    if "external_wrench" in o:
        fx, fy, mz = o["external_wrench"]
        o["external_wrench"] = [fx * force, fy * force, mz * force * length]
    d["palm"]["from"] = [x * length for x in d["palm"]["from"]]
    d["palm"]["to"] = [x * length for x in d["palm"]["to"]]
    for f in d["fingers"]:
        f["joint"] = [x * length for x in f["joint"]]
        f["length"] *= length
        f["link_center"] *= length
    d["gravity"]["magnitude"] *= force
    return scene_from_dict(d)


def torus_grid(n: int) -> Array:
    """An (n, n, 2) grid of joint angles (radians) covering the whole torus."""
    a = np.linspace(-math.pi, math.pi, n, endpoint=False) + 0.5 * math.pi / n
    t1, t2 = np.meshgrid(a, a, indexing="ij")
    return np.stack([t1, t2], axis=-1)


# ----------------------------------------------------------------------------
# Reference computations, one configuration at a time
# ----------------------------------------------------------------------------

J = np.array([[0.0, -1.0], [1.0, 0.0]])  # +90 degree rotation, J(a, b) = (-b, a)


def rot(angle: float) -> Array:
    """2x2 rotation matrix."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def cross2(a: Array, b: Array) -> float:
    """a x b = a_x b_y - a_y b_x."""
    return float(a[0] * b[1] - a[1] * b[0])


@dataclass(frozen=True)
class LinkFrame:
    """Base point p, unit direction u, free-side normal n, tangent t = J n, length L."""

    p: Array
    u: Array
    n: Array
    t: Array
    length: float
    finger: int | None


def link_frame(scene: Scene, theta: Array, i: int) -> LinkFrame:
    """Frame of the link that contact ``i`` touches, from docs/mechanics.md, frames and bodies."""
    link = scene.contacts[i].link
    if link == PALM:
        start, end = np.asarray(scene.palm.start), np.asarray(scene.palm.end)
        length = float(np.linalg.norm(end - start))
        u = (end - start) / length
        side, p, j = scene.palm.side, start, None
    else:
        j = next(k for k, f in enumerate(scene.fingers) if f.name == link)
        f = scene.fingers[j]
        u = np.array([math.cos(theta[j]), math.sin(theta[j])])
        side, p, length = f.side, np.asarray(f.joint), f.length
    n = J @ u if side == "left" else -(J @ u)
    return LinkFrame(p, u, n, J @ n, length, j)


def world_vertices(scene: Scene, pose: Array) -> Array:
    """All object vertices in the world for pose (x, y, phi): (x, y) + R(phi)(v_k - c)."""
    v = np.asarray(scene.object.vertices) - np.asarray(scene.object.center_of_mass)
    return pose[:2] + v @ rot(float(pose[2])).T


def pose_residuals(scene: Scene, theta: Array, pose: Array) -> Array:
    """F_i1 = n_i . (V_a - p_i) for the three contacts."""
    wv = world_vertices(scene, pose)
    out = []
    for i, c in enumerate(scene.contacts):
        fr = link_frame(scene, theta, i)
        out.append(float(fr.n @ (wv[c.vertex] - fr.p)))
    return np.array(out)


@dataclass(frozen=True)
class RefGeometry:
    """Reference per-configuration geometry."""

    frames: list[LinkFrame]
    points: Array  # (3, 2) world contact points
    wn: Array  # (3, 3)
    wt: Array  # (3, 3)


def ref_geometry(scene: Scene, theta: Array, pose: Array) -> RefGeometry:
    """Contact points and W_n, W_t (docs/mechanics.md, wrench matrices) at a given pose."""
    wv = world_vertices(scene, pose)
    frames = [link_frame(scene, theta, i) for i in range(scene.n_contacts)]
    pts = np.array([wv[c.vertex] for c in scene.contacts])
    wn = np.zeros((3, 3))
    wt = np.zeros((3, 3))
    for i, fr in enumerate(frames):
        r = pts[i] - pose[:2]
        wn[:, i] = [fr.n[0], fr.n[1], cross2(r, fr.n)]
        wt[:, i] = [fr.t[0], fr.t[1], cross2(r, fr.t)]
    return RefGeometry(frames, pts, wn, wt)


def ref_external_wrench(scene: Scene, gravity: Array | None = None) -> Array:
    """g_ext = (m g_vec ; 0) + extra wrench; ``gravity`` overrides the scene's g_vec."""
    g = np.asarray(scene.gravity.vector) if gravity is None else np.asarray(gravity)
    return np.array([*(scene.object.mass * g), 0.0]) + np.asarray(scene.object.external_wrench)


def ref_torques(
    scene: Scene,
    theta: Array,
    geo: RefGeometry,
    cn: Array,
    ct: Array,
    gravity: Array | None = None,
) -> Array:
    """tau_j = sum_i (c_i - b_j) x f_i - m_j l_j (u_j x g_vec), f_i = c_n n + c_t t.

    (The last term is the joint holding its link's weight; for g_vec = (0, -|g|) it is
    m_j |g| l_j cos(theta_j) of docs/mechanics.md, forces and torques with friction.)
    """
    g = np.asarray(scene.gravity.vector) if gravity is None else np.asarray(gravity)
    tau = np.zeros(scene.n_joints)
    for j, f in enumerate(scene.fingers):
        u = np.array([math.cos(theta[j]), math.sin(theta[j])])
        tau[j] = -f.link_mass * f.link_center * cross2(u, g)
    for i, fr in enumerate(geo.frames):
        if fr.finger is None:
            continue
        force = cn[i] * fr.n + ct[i] * fr.t
        tau[fr.finger] += cross2(geo.points[i] - scene.fingers[fr.finger].joint, force)
    return tau


def snap_theta_deg(scene: Scene, theta_deg: Any, points: int = 40) -> Array:
    """Snap degrees to the example scenes' grid lo + (hi - lo) k / (points - 1)."""
    a = scene.window
    lo = np.array([a.theta1[0], a.theta2[0]])
    hi = np.array([a.theta1[1], a.theta2[1]])
    k = np.round((np.asarray(theta_deg, dtype=float) - lo) / (hi - lo) * (points - 1))
    return lo + (hi - lo) * k / (points - 1)
