"""Scene model: the object, the palm, the fingers, the contacts; TOML loading and validation.

A scene is immutable (:class:`Scene` and its parts are frozen dataclasses). Scenes
come from TOML files (:func:`load_scene`), from dictionaries of the same shape
(:func:`scene_from_dict`) or from :func:`default_scene`, the paper's figure 1
made concrete (MECHANICS.md section 11).

Units: angles are degrees in files, radians in every attribute here except
:class:`Analysis`, whose windows are kept in degrees exactly as written. Vertex
numbers are 1-based in files and 0-based in :class:`Contact`.

Examples
--------
>>> scene = default_scene()
>>> scene.name
'paper-figure-1'
>>> [c.link for c in scene.contacts]
['finger1', 'palm', 'finger2']
>>> round(float(scene.object.center_of_mass[1]), 6)
0.178641
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from dexplan.errors import SceneError

__all__ = [
    "DEFAULT_SCENE_TOML",
    "PALM",
    "Analysis",
    "Contact",
    "Finger",
    "Gravity",
    "ObjectBody",
    "Palm",
    "Scene",
    "default_scene",
    "describe_scene",
    "load_scene",
    "polygon_area_centroid",
    "scene_from_dict",
    "scene_from_toml",
    "scene_to_toml",
]

#: The reserved link name of the palm in ``[[contacts]]``.
PALM = "palm"

Side = Literal["left", "right"]

#: Relative tolerance for geometric degeneracy of the polygon (repeated or
#: collinear vertices), as a fraction of the polygon's size squared: well above
#: rounding of coordinates written with ~6 digits would be wrong, so keep it
#: at rounding level (1e-12) - a nearly collinear but genuine vertex is allowed.
POLYGON_TOL = 1e-12

DEFAULT_SCENE_TOML = """\
# dexplan default scene: the paper's figure 1 made concrete (MECHANICS.md section 11).
name = "paper-figure-1"

[object]
vertices = [[1.8, 0.4], [0.3, 1.7], [-1.7, 0.6], [-1.1, -0.9], [0.3, -1.3]]  # counter-clockwise
mass = 1.0
# center_of_mass = [x, y]         # optional; default the area centroid
# external_wrench = [fx, fy, mz]  # optional extra wrench on the object about its centre of mass

[palm]
from = [-2.2, 0.0]
to = [2.2, 0.0]
side = "left"

[[fingers]]
name = "finger1"
joint = [2.2, 0.0]
length = 6.0
side = "left"
link_mass = 0.2
link_center = 3.0

[[fingers]]
name = "finger2"
joint = [-2.2, 0.0]
length = 6.0
side = "right"
link_mass = 0.2
link_center = 3.0

[[contacts]]          # ordered: contact i is column i of W_n
vertex = 1
link = "finger1"

[[contacts]]
vertex = 5
link = "palm"

[[contacts]]
vertex = 3
link = "finger2"

[gravity]
magnitude = 9.81
direction = [0.0, -1.0]

[analysis]
theta1 = [60.0, 160.0]          # degrees; theta1 is the first finger listed
theta2 = [40.0, 140.0]
grid = 401
nominal_joint_velocity = [1.0, 1.0]
"""


def _frozen(a: Any) -> NDArray[np.float64]:
    arr = np.array(a, dtype=np.float64)
    arr.setflags(write=False)
    return arr


def _rot(angle: float) -> NDArray[np.float64]:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True, eq=False)  # arrays inside: compare fields explicitly
class ObjectBody:
    """The grasped convex polygon.

    Attributes
    ----------
    vertices : ndarray, shape (k, 2)
        Vertices in the object's own frame, counter-clockwise.
    mass : float
        Mass (> 0).
    center_of_mass : ndarray, shape (2,)
        Centre of mass in the object frame (default: the area centroid).
    external_wrench : ndarray, shape (3,)
        Extra external wrench (fx, fy, mz about the centre of mass) besides gravity.
    """

    vertices: NDArray[np.float64]
    mass: float
    center_of_mass: NDArray[np.float64]
    external_wrench: NDArray[np.float64] = field(default_factory=lambda: _frozen(np.zeros(3)))

    @property
    def n_vertices(self) -> int:
        """Number of vertices."""
        return int(self.vertices.shape[0])

    @property
    def offsets(self) -> NDArray[np.float64]:
        """Vertices relative to the centre of mass, ``v_k - c``, shape (k, 2)."""
        return self.vertices - self.center_of_mass


@dataclass(frozen=True, eq=False)  # arrays inside: compare fields explicitly
class Palm:
    """The fixed palm segment from ``start`` to ``end`` (the file's ``from``/``to``)."""

    start: NDArray[np.float64]
    end: NDArray[np.float64]
    side: Side
    name: str = PALM

    @property
    def length(self) -> float:
        """Segment length."""
        return float(np.hypot(*(self.end - self.start)))

    @property
    def direction(self) -> NDArray[np.float64]:
        """Unit direction u from ``start`` to ``end``."""
        return (self.end - self.start) / self.length

    @property
    def side_sign(self) -> float:
        """+1 for side "left" (n = J u), -1 for side "right" (n = -J u)."""
        return 1.0 if self.side == "left" else -1.0


@dataclass(frozen=True, eq=False)  # arrays inside: compare fields explicitly
class Finger:
    """A single-link revolute finger.

    Attributes
    ----------
    name : str
    joint : ndarray, shape (2,)
        Fixed joint position b.
    length : float
        Link length L (> 0).
    side : {"left", "right"}
        Contact side of the link (MECHANICS section 2).
    link_mass : float
        Link mass (>= 0; 0 models a massless link).
    link_center : float
        Distance of the link's centre of mass from the joint, in [0, length].
    """

    name: str
    joint: NDArray[np.float64]
    length: float
    side: Side
    link_mass: float
    link_center: float

    @property
    def side_sign(self) -> float:
        """+1 for side "left" (n = J u), -1 for side "right" (n = -J u)."""
        return 1.0 if self.side == "left" else -1.0


@dataclass(frozen=True)
class Contact:
    """Object vertex ``vertex`` (0-based) touches link ``link`` (a finger name or "palm")."""

    vertex: int
    link: str
    kind: Literal["vertex-on-link"] = "vertex-on-link"


@dataclass(frozen=True, eq=False)  # arrays inside: compare fields explicitly
class Gravity:
    """Gravity: ``magnitude`` (>= 0) along the unit vector ``direction``."""

    magnitude: float
    direction: NDArray[np.float64]

    @property
    def vector(self) -> NDArray[np.float64]:
        """The acceleration vector ``magnitude * direction``."""
        return self.magnitude * self.direction


@dataclass(frozen=True)
class Analysis:
    """The analysis window and defaults of a scene (angles in degrees).

    Attributes
    ----------
    theta1, theta2 : tuple of float
        Windows ``(low, high)`` in degrees for the first and second finger.
    grid : int
        Default number of grid points per axis (>= 2).
    nominal_joint_velocity : tuple of float
        Default joint-velocity direction (not normalised; only its direction matters).
    """

    theta1: tuple[float, float] = (0.0, 180.0)
    theta2: tuple[float, float] = (0.0, 180.0)
    grid: int = 401
    nominal_joint_velocity: tuple[float, float] = (1.0, 1.0)


@dataclass(frozen=True, eq=False)  # arrays inside: compare fields explicitly
class Scene:
    """A hand-and-object scene (one contact formation).

    Contacts are ordered: contact i is column i of every wrench matrix and element
    i of every per-contact output. Joint angle j belongs to ``fingers[j]``.
    """

    name: str
    object: ObjectBody
    palm: Palm
    fingers: tuple[Finger, ...]
    contacts: tuple[Contact, ...]
    gravity: Gravity = field(
        default_factory=lambda: Gravity(9.81, _frozen([0.0, -1.0])),
    )
    analysis: Analysis = field(default_factory=Analysis)

    @property
    def n_joints(self) -> int:
        """Number of joint angles (fingers)."""
        return len(self.fingers)

    @property
    def n_contacts(self) -> int:
        """Number of contacts."""
        return len(self.contacts)

    def finger_index(self, name: str) -> int:
        """Index of the finger called ``name`` (its joint-angle index)."""
        for j, f in enumerate(self.fingers):
            if f.name == name:
                return j
        raise KeyError(name)

    def contact_finger(self, i: int) -> int | None:
        """Joint index of the finger that contact ``i`` touches, None for the palm."""
        link = self.contacts[i].link
        return None if link == PALM else self.finger_index(link)

    @property
    def length_scale(self) -> float:
        """A characteristic size of the scene (for absolute tolerances)."""
        pts = [self.palm.start, self.palm.end, *(f.joint for f in self.fingers)]
        span = float(np.ptp(np.array(pts), axis=0).max())
        obj = float(np.ptp(self.object.vertices, axis=0).max())
        lengths = [f.length for f in self.fingers]
        return max(span, obj, *lengths, 1.0)

    def transformed(self, angle: float, offset: Sequence[float] = (0.0, 0.0)) -> Scene:
        """The same scene moved rigidly: rotated by ``angle`` (radians) about the
        world origin, then translated by ``offset``; gravity rotates with it.

        Joint angles of the moved scene are the old ones plus ``angle``; the object's
        own frame is unchanged, so its orientation phi also grows by ``angle``.
        """
        rot = _rot(angle)
        off = np.asarray(offset, dtype=np.float64)

        def move(p: NDArray[np.float64]) -> NDArray[np.float64]:
            return _frozen(rot @ p + off)

        palm = replace(self.palm, start=move(self.palm.start), end=move(self.palm.end))
        fingers = tuple(replace(f, joint=move(f.joint)) for f in self.fingers)
        grav = replace(self.gravity, direction=_frozen(rot @ self.gravity.direction))
        ext = self.object.external_wrench
        obj = replace(self.object, external_wrench=_frozen([*(rot @ ext[:2]), ext[2]]))
        deg = math.degrees(angle)
        a = self.analysis
        analysis = replace(
            a,
            theta1=(a.theta1[0] + deg, a.theta1[1] + deg),
            theta2=(a.theta2[0] + deg, a.theta2[1] + deg),
        )
        return replace(
            self, palm=palm, fingers=fingers, gravity=grav, object=obj, analysis=analysis
        )


# ----------------------------------------------------------------------------
# Geometry helpers
# ----------------------------------------------------------------------------


def polygon_area_centroid(vertices: Any) -> tuple[float, NDArray[np.float64]]:
    """Signed area and area centroid of a simple polygon.

    Parameters
    ----------
    vertices : array_like, shape (k, 2)

    Returns
    -------
    area : float
        Signed area (positive for counter-clockwise vertices).
    centroid : ndarray, shape (2,)

    Examples
    --------
    >>> a, c = polygon_area_centroid([[0, 0], [2, 0], [2, 1], [0, 1]])
    >>> float(a), c.tolist()
    (2.0, [1.0, 0.5])
    """
    v = np.asarray(vertices, dtype=np.float64)
    x, y = v[:, 0], v[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cr = x * y1 - x1 * y
    area = 0.5 * float(cr.sum())
    cx = float(((x + x1) * cr).sum()) / (6.0 * area)
    cy = float(((y + y1) * cr).sum()) / (6.0 * area)
    return area, np.array([cx, cy])


# ----------------------------------------------------------------------------
# Parsing and validation
# ----------------------------------------------------------------------------

_TOP_KEYS = {"name", "object", "palm", "fingers", "contacts", "gravity", "analysis"}
_OBJECT_KEYS = {"vertices", "mass", "center_of_mass", "external_wrench"}
_PALM_KEYS = {"from", "to", "side"}
_FINGER_KEYS = {"name", "joint", "length", "side", "link_mass", "link_center"}
_CONTACT_KEYS = {"vertex", "link", "type"}
_GRAVITY_KEYS = {"magnitude", "direction"}
_ANALYSIS_KEYS = {"theta1", "theta2", "grid", "nominal_joint_velocity"}


class _Reader:
    """Reads typed values out of a nested mapping, raising SceneError with the key path."""

    def __init__(self, source: str | None) -> None:
        self.prefix = f"{source}: " if source else ""

    def fail(self, key: str, msg: str, value: Any = None, *, show: bool = True) -> SceneError:
        shown = f", got {value!r}" if show else ""
        return SceneError(f"{self.prefix}scene key '{key}': {msg}{shown}")

    def table(self, d: Mapping[str, Any], key: str, allowed: set[str]) -> None:
        if not isinstance(d, Mapping):
            raise self.fail(key or "<top>", "must be a table", d)
        for k in d:
            if k not in allowed:
                where = f"{key}.{k}" if key else k
                near = sorted(allowed, key=lambda a: _edit_distance(a, k))[0]
                raise self.fail(where, f"unknown key (did you mean '{near}'?)", d[k])

    def get(self, d: Mapping[str, Any], key: str, path: str, required: bool = True) -> Any:
        if key not in d:
            if required:
                raise SceneError(f"{self.prefix}scene key '{path}': missing")
            return None
        return d[key]

    def number(self, v: Any, path: str) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.fail(path, "must be a number", v)
        f = float(v)
        if not math.isfinite(f):
            raise self.fail(path, "must be finite", v)
        return f

    def integer(self, v: Any, path: str) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(path, "must be an integer", v)
        return int(v)

    def string(self, v: Any, path: str) -> str:
        if not isinstance(v, str):
            raise self.fail(path, "must be a string", v)
        return v

    def vector(self, v: Any, path: str, n: int = 2) -> NDArray[np.float64]:
        if not isinstance(v, Sequence) or isinstance(v, str) or len(v) != n:
            raise self.fail(path, f"must be a list of {n} numbers", v)
        return _frozen([self.number(x, f"{path}[{i}]") for i, x in enumerate(v)])

    def side(self, v: Any, path: str) -> Side:
        s = self.string(v, path)
        if s not in ("left", "right"):
            raise self.fail(path, 'must be "left" or "right"', v)
        return "left" if s == "left" else "right"

    def list_of_tables(self, v: Any, path: str) -> list[Mapping[str, Any]]:
        if not isinstance(v, list) or not all(isinstance(x, Mapping) for x in v):
            raise self.fail(path, f"must be an array of tables ([[{path}]])", v)
        return v


def _edit_distance(a: str, b: str) -> int:
    prev = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        cur = [i]
        for j, cb in enumerate(b, 1):
            cur.append(min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (ca != cb)))
        prev = cur
    return prev[-1]


def _check_polygon(r: _Reader, v: NDArray[np.float64]) -> None:
    key = "object.vertices"
    k = v.shape[0]
    if k < 3:
        raise r.fail(key, f"a polygon needs at least 3 vertices, got {k}", show=False)
    size = float(np.ptp(v, axis=0).max())
    if size <= 0:
        raise r.fail(key, "all vertices coincide", v.tolist())
    for i in range(k):
        for j in range(i + 1, k):
            if float(np.hypot(*(v[i] - v[j]))) <= POLYGON_TOL * size:
                raise r.fail(
                    key,
                    f"vertices {i + 1} and {j + 1} are repeated ({v[i].tolist()})",
                    show=False,
                )
    area, _ = polygon_area_centroid(v)
    if area < 0:
        raise r.fail(key, "vertices are clockwise; list them counter-clockwise", v.tolist())
    e = np.roll(v, -1, axis=0) - v
    turn = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    bad = np.flatnonzero(turn <= POLYGON_TOL * size * size)
    if bad.size:
        i = int(bad[0]) + 1
        what = (
            "collinear with its neighbours"
            if abs(turn[bad[0]]) <= POLYGON_TOL * size**2
            else ("a reflex (inward) corner")
        )
        raise r.fail(
            key,
            f"polygon is not strictly convex: vertex {i % k + 1} is {what}",
            v.tolist(),
        )
    # All left turns but winding more than once (a star): the exterior angles sum to 4 pi.
    ang = np.arctan2(turn, (e * np.roll(e, -1, axis=0)).sum(axis=1))
    if abs(float(ang.sum()) - 2 * math.pi) > 1e-6:
        raise r.fail(key, "polygon is self-intersecting (winds more than once)", v.tolist())


def scene_from_dict(data: Mapping[str, Any], *, source: str | None = None) -> Scene:
    """Build and validate a :class:`Scene` from a dictionary shaped like the TOML file.

    Parameters
    ----------
    data : mapping
        The parsed TOML document.
    source : str, optional
        Where it came from (a file name), used as a prefix in error messages.

    Raises
    ------
    SceneError
        On any missing, unknown, mistyped or physically invalid entry. The message
        names the scene key and the bad value.
    """
    r = _Reader(source)
    r.table(data, "", _TOP_KEYS)

    name_v = r.get(data, "name", "name", required=False)
    name = "unnamed" if name_v is None else r.string(name_v, "name")

    # --- object
    obj = r.get(data, "object", "object")
    r.table(obj, "object", _OBJECT_KEYS)
    raw_v = r.get(obj, "vertices", "object.vertices")
    if not isinstance(raw_v, list):
        raise r.fail("object.vertices", "must be a list of [x, y] pairs", raw_v)
    verts = _frozen([r.vector(p, f"object.vertices[{i}]") for i, p in enumerate(raw_v)])
    verts = verts.reshape(-1, 2)
    _check_polygon(r, verts)
    mass = r.number(r.get(obj, "mass", "object.mass"), "object.mass")
    if mass <= 0:
        raise r.fail("object.mass", "must be positive", obj["mass"])
    com_v = r.get(obj, "center_of_mass", "object.center_of_mass", required=False)
    com = (
        polygon_area_centroid(verts)[1]
        if com_v is None
        else r.vector(com_v, "object.center_of_mass")
    )
    ext_v = r.get(obj, "external_wrench", "object.external_wrench", required=False)
    ext = _frozen(np.zeros(3)) if ext_v is None else r.vector(ext_v, "object.external_wrench", 3)
    body = ObjectBody(verts, mass, _frozen(com), ext)

    # --- palm
    pd = r.get(data, "palm", "palm")
    r.table(pd, "palm", _PALM_KEYS)
    p0 = r.vector(r.get(pd, "from", "palm.from"), "palm.from")
    p1 = r.vector(r.get(pd, "to", "palm.to"), "palm.to")
    if float(np.hypot(*(p1 - p0))) <= 0:
        raise r.fail("palm.to", "palm has zero length (from == to)", pd["to"])
    palm = Palm(p0, p1, r.side(r.get(pd, "side", "palm.side"), "palm.side"))

    # --- fingers
    fl = r.list_of_tables(r.get(data, "fingers", "fingers"), "fingers")
    if len(fl) != 2:
        raise r.fail(
            "fingers", f"this version supports exactly 2 fingers, got {len(fl)}", show=False
        )
    fingers: list[Finger] = []
    for j, fd in enumerate(fl):
        key = f"fingers[{j}]"
        r.table(fd, key, _FINGER_KEYS)
        fname = r.string(r.get(fd, "name", f"{key}.name"), f"{key}.name")
        if fname == PALM:
            raise r.fail(f"{key}.name", f'"{PALM}" is reserved for the palm', fname)
        if any(f.name == fname for f in fingers):
            raise r.fail(f"{key}.name", "duplicate finger name", fname)
        length = r.number(r.get(fd, "length", f"{key}.length"), f"{key}.length")
        if length <= 0:
            raise r.fail(f"{key}.length", "link length must be positive", fd["length"])
        lm = r.number(r.get(fd, "link_mass", f"{key}.link_mass"), f"{key}.link_mass")
        if lm < 0:
            raise r.fail(f"{key}.link_mass", "link mass must not be negative", fd["link_mass"])
        lc = r.number(r.get(fd, "link_center", f"{key}.link_center"), f"{key}.link_center")
        if not 0 <= lc <= length:
            raise r.fail(
                f"{key}.link_center", f"must lie on the link, in [0, {length:g}]", fd["link_center"]
            )
        fingers.append(
            Finger(
                name=fname,
                joint=r.vector(r.get(fd, "joint", f"{key}.joint"), f"{key}.joint"),
                length=length,
                side=r.side(r.get(fd, "side", f"{key}.side"), f"{key}.side"),
                link_mass=lm,
                link_center=lc,
            )
        )

    # --- contacts
    cl = r.list_of_tables(r.get(data, "contacts", "contacts"), "contacts")
    if len(cl) != 3:
        raise r.fail(
            "contacts", f"this version supports exactly 3 contacts, got {len(cl)}", show=False
        )
    names = [PALM, *(f.name for f in fingers)]
    contacts: list[Contact] = []
    for i, cd in enumerate(cl):
        key = f"contacts[{i}]"
        r.table(cd, key, _CONTACT_KEYS)
        kind = r.get(cd, "type", f"{key}.type", required=False)
        if kind is not None and r.string(kind, f"{key}.type") != "vertex-on-link":
            raise r.fail(f"{key}.type", 'only "vertex-on-link" is supported', kind)
        vtx = r.integer(r.get(cd, "vertex", f"{key}.vertex"), f"{key}.vertex")
        if not 1 <= vtx <= body.n_vertices:
            raise r.fail(f"{key}.vertex", f"vertex number out of range 1..{body.n_vertices}", vtx)
        link = r.string(r.get(cd, "link", f"{key}.link"), f"{key}.link")
        if link not in names:
            raise r.fail(f"{key}.link", f"unknown link (known: {', '.join(names)})", link)
        for c in contacts:
            if c.link == link:
                raise r.fail(f"{key}.link", "two contacts on one link", link)
            if c.vertex == vtx - 1:
                raise r.fail(f"{key}.vertex", "two contacts on one vertex", vtx)
        contacts.append(Contact(vtx - 1, link))

    # --- gravity
    gd = r.get(data, "gravity", "gravity", required=False)
    if gd is None:
        gravity = Gravity(9.81, _frozen([0.0, -1.0]))
    else:
        r.table(gd, "gravity", _GRAVITY_KEYS)
        mag_v = r.get(gd, "magnitude", "gravity.magnitude", required=False)
        mag = 9.81 if mag_v is None else r.number(mag_v, "gravity.magnitude")
        if mag < 0:
            raise r.fail("gravity.magnitude", "must not be negative", mag_v)
        dir_v = r.get(gd, "direction", "gravity.direction", required=False)
        gdir = _frozen([0.0, -1.0]) if dir_v is None else r.vector(dir_v, "gravity.direction")
        norm = float(np.hypot(*gdir))
        if norm == 0:
            raise r.fail("gravity.direction", "must not be the zero vector", dir_v)
        gravity = Gravity(mag, _frozen(gdir / norm))

    # --- analysis
    ad = r.get(data, "analysis", "analysis", required=False) or {}
    r.table(ad, "analysis", _ANALYSIS_KEYS)
    defaults = Analysis()
    windows = []
    for k, dflt in (("theta1", defaults.theta1), ("theta2", defaults.theta2)):
        wv = r.get(ad, k, f"analysis.{k}", required=False)
        if wv is None:
            windows.append(dflt)
            continue
        lo, hi = r.vector(wv, f"analysis.{k}")
        if not lo < hi:
            raise r.fail(f"analysis.{k}", "window is empty or reversed (need low < high)", wv)
        if hi - lo > 360:
            raise r.fail(f"analysis.{k}", "window is wider than 360 degrees", wv)
        windows.append((float(lo), float(hi)))
    grid_v = r.get(ad, "grid", "analysis.grid", required=False)
    grid = defaults.grid if grid_v is None else r.integer(grid_v, "analysis.grid")
    if grid < 2:
        raise r.fail("analysis.grid", "must be at least 2", grid_v)
    nv = r.get(ad, "nominal_joint_velocity", "analysis.nominal_joint_velocity", required=False)
    nominal = defaults.nominal_joint_velocity
    if nv is not None:
        vec = r.vector(nv, "analysis.nominal_joint_velocity")
        if not np.any(vec):
            raise r.fail("analysis.nominal_joint_velocity", "must not be zero", nv)
        nominal = (float(vec[0]), float(vec[1]))
    analysis = Analysis(windows[0], windows[1], grid, nominal)

    return Scene(name, body, palm, tuple(fingers), tuple(contacts), gravity, analysis)


def scene_from_toml(text: str, *, source: str | None = None) -> Scene:
    """Parse and validate a scene from TOML text.

    Examples
    --------
    >>> scene_from_toml(DEFAULT_SCENE_TOML).fingers[1].name
    'finger2'
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        prefix = f"{source}: " if source else ""
        raise SceneError(f"{prefix}not valid TOML: {exc}") from None
    return scene_from_dict(data, source=source)


def load_scene(path: str | Path) -> Scene:
    """Load and validate a scene file.

    Raises
    ------
    SceneError
        If the file cannot be read or is not a valid scene.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(f"{p}: scene file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"{p}: cannot read scene file ({exc})") from None
    return scene_from_toml(text, source=str(p))


_DEFAULT: Scene | None = None


def default_scene() -> Scene:
    """The built-in default scene (the paper's figure 1; MECHANICS.md section 11)."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = scene_from_toml(DEFAULT_SCENE_TOML, source="<default scene>")
    return _DEFAULT


def _fmt(x: float) -> str:
    return repr(float(x))


def _vec(v: Sequence[float] | NDArray[np.float64]) -> str:
    return "[" + ", ".join(_fmt(x) for x in v) + "]"


def scene_to_toml(scene: Scene) -> str:
    """Write a scene back as TOML text that :func:`scene_from_toml` reads to the same scene.

    Examples
    --------
    >>> s = default_scene()
    >>> scene_from_toml(scene_to_toml(s)).contacts == s.contacts
    True
    """
    o = scene.object
    lines = [f"name = {scene.name!r}".replace("'", '"'), "", "[object]"]
    lines.append("vertices = [" + ", ".join(_vec(v) for v in o.vertices) + "]")
    lines.append(f"mass = {_fmt(o.mass)}")
    lines.append(f"center_of_mass = {_vec(o.center_of_mass)}")
    if np.any(o.external_wrench):
        lines.append(f"external_wrench = {_vec(o.external_wrench)}")
    p = scene.palm
    lines += ["", "[palm]", f"from = {_vec(p.start)}", f"to = {_vec(p.end)}", f'side = "{p.side}"']
    for f in scene.fingers:
        lines += [
            "",
            "[[fingers]]",
            f'name = "{f.name}"',
            f"joint = {_vec(f.joint)}",
            f"length = {_fmt(f.length)}",
            f'side = "{f.side}"',
            f"link_mass = {_fmt(f.link_mass)}",
            f"link_center = {_fmt(f.link_center)}",
        ]
    for c in scene.contacts:
        lines += ["", "[[contacts]]", f"vertex = {c.vertex + 1}", f'link = "{c.link}"']
    g = scene.gravity
    lines += [
        "",
        "[gravity]",
        f"magnitude = {_fmt(g.magnitude)}",
        f"direction = {_vec(g.direction)}",
    ]
    a = scene.analysis
    lines += [
        "",
        "[analysis]",
        f"theta1 = {_vec(a.theta1)}",
        f"theta2 = {_vec(a.theta2)}",
        f"grid = {a.grid}",
        f"nominal_joint_velocity = {_vec(a.nominal_joint_velocity)}",
    ]
    return "\n".join(lines) + "\n"


def describe_scene(scene: Scene) -> str:
    """A short human-readable description of a scene (used by ``dexplan scene check``)."""
    o = scene.object
    area, _ = polygon_area_centroid(o.vertices)
    a = scene.analysis
    parts = [
        f"scene {scene.name!r}",
        f"  object: {o.n_vertices} vertices, area {area:.4g}, mass {o.mass:g}, "
        f"centre of mass ({o.center_of_mass[0]:.6g}, {o.center_of_mass[1]:.6g})",
        f"  palm: ({scene.palm.start[0]:g}, {scene.palm.start[1]:g}) -> "
        f"({scene.palm.end[0]:g}, {scene.palm.end[1]:g}), side {scene.palm.side}",
    ]
    for j, f in enumerate(scene.fingers, 1):
        parts.append(
            f"  finger {j} (theta{j}) {f.name!r}: joint ({f.joint[0]:g}, {f.joint[1]:g}), "
            f"length {f.length:g}, side {f.side}, link mass {f.link_mass:g} at {f.link_center:g}"
        )
    for i, c in enumerate(scene.contacts, 1):
        parts.append(f"  contact {i}: vertex {c.vertex + 1} on {c.link}")
    g = scene.gravity
    parts.append(f"  gravity: {g.magnitude:g} along ({g.direction[0]:.6g}, {g.direction[1]:.6g})")
    parts.append(
        f"  analysis: theta1 [{a.theta1[0]:g}, {a.theta1[1]:g}] deg, theta2 "
        f"[{a.theta2[0]:g}, {a.theta2[1]:g}] deg, grid {a.grid}, nominal joint velocity "
        f"({a.nominal_joint_velocity[0]:g}, {a.nominal_joint_velocity[1]:g})"
    )
    return "\n".join(parts)
