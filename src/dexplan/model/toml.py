"""Scene files: reading TOML (with validation), writing it back, the default scene.

:func:`scene_from_dict` validates a dictionary shaped like the file and builds the
:class:`~dexplan.model.scene.Scene`; every refusal is a :class:`~dexplan.errors.SceneError`
whose message names the key (``object.vertices``, ``contacts[1].link``) and the value.
:func:`scene_to_dict` is the inverse, in canonical form (every default written out), and
:func:`scene_to_toml` writes that dictionary as a readable file.

The default scene is the file ``dexplan/model/data/default.toml`` (the paper's figure 1,
docs/mechanics.md); :data:`DEFAULT_SCENE_TOML` is its text.

Examples
--------
>>> s = default_scene()
>>> s.fingers[1].name
'finger2'
>>> scene_from_toml(scene_to_toml(s)).contacts == s.contacts
True
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexplan.errors import SceneError
from dexplan.model.contacts import CONTACT_MODELS, DEFAULT_CONTACT_KIND, ContactReader
from dexplan.model.hand import PALM, Finger, Hand, Palm, Side
from dexplan.model.scene import (
    Gravity,
    ObjectBody,
    Scene,
    Window,
    frozen_array,
    polygon_area_centroid,
)

__all__ = [
    "DEFAULT_SCENE_TOML",
    "POLYGON_TOL",
    "default_scene",
    "load_scene",
    "scene_from_dict",
    "scene_from_toml",
    "scene_to_dict",
    "scene_to_toml",
]

#: Relative tolerance for geometric degeneracy of the polygon (repeated or collinear
#: vertices), as a fraction of the polygon's size squared: rounding level (1e-12), so that
#: a nearly collinear but genuine vertex is allowed.
POLYGON_TOL = 1e-12

#: The text of the default scene file.
DEFAULT_SCENE_TOML: str = (
    resources.files("dexplan.model").joinpath("data/default.toml").read_text(encoding="utf-8")
)

_TOP_KEYS = {"name", "object", "palm", "fingers", "contacts", "gravity", "analysis"}
_OBJECT_KEYS = {"vertices", "mass", "center_of_mass", "external_wrench"}
_PALM_KEYS = {"from", "to", "side"}
_FINGER_KEYS = {"name", "joint", "length", "side", "link_mass", "link_center"}
_GRAVITY_KEYS = {"magnitude", "direction"}
_ANALYSIS_KEYS = {"theta1", "theta2", "grid", "nominal_joint_velocity"}

#: This version's hand: a palm and exactly this many single-link fingers ...
N_FINGERS = 2
#: ... and exactly this many contacts (three constraints fix the object's three degrees of
#: freedom: the closed-form pose).
N_CONTACTS = 3


def _edit_distance(a: str, b: str) -> int:
    prev = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        cur = [i]
        for j, cb in enumerate(b, 1):
            cur.append(min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (ca != cb)))
        prev = cur
    return prev[-1]


class _Reader(ContactReader):
    """Reads typed values out of a nested mapping, raising SceneError with the key path."""

    def __init__(self, source: str | None) -> None:
        self.prefix = f"{source}: " if source else ""
        self.n_vertices = 0
        self.link_names: tuple[str, ...] = ()

    def fail(self, key: str, msg: str, value: Any = None, *, show: bool = True) -> SceneError:
        shown = f", got {value!r}" if show else ""
        return SceneError(f"{self.prefix}scene key '{key}': {msg}{shown}")

    def table(self, d: Mapping[str, Any], key: str, allowed: set[str] | frozenset[str]) -> None:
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
        return frozen_array([self.number(x, f"{path}[{i}]") for i, x in enumerate(v)])

    def side(self, v: Any, path: str) -> Side:
        s = self.string(v, path)
        if s not in ("left", "right"):
            raise self.fail(path, 'must be "left" or "right"', v)
        return "left" if s == "left" else "right"

    def list_of_tables(self, v: Any, path: str) -> list[Mapping[str, Any]]:
        if not isinstance(v, list) or not all(isinstance(x, Mapping) for x in v):
            raise self.fail(path, f"must be an array of tables ([[{path}]])", v)
        return v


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


def _read_object(r: _Reader, data: Mapping[str, Any]) -> ObjectBody:
    obj = r.get(data, "object", "object")
    r.table(obj, "object", _OBJECT_KEYS)
    raw_v = r.get(obj, "vertices", "object.vertices")
    if not isinstance(raw_v, list):
        raise r.fail("object.vertices", "must be a list of [x, y] pairs", raw_v)
    verts = frozen_array([r.vector(p, f"object.vertices[{i}]") for i, p in enumerate(raw_v)])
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
    ext = (
        frozen_array(np.zeros(3)) if ext_v is None else r.vector(ext_v, "object.external_wrench", 3)
    )
    return ObjectBody(verts, mass, frozen_array(com), ext)


def _read_finger(r: _Reader, fd: Mapping[str, Any], key: str, taken: Sequence[str]) -> Finger:
    r.table(fd, key, _FINGER_KEYS)
    fname = r.string(r.get(fd, "name", f"{key}.name"), f"{key}.name")
    if fname == PALM:
        raise r.fail(f"{key}.name", f'"{PALM}" is reserved for the palm', fname)
    if fname in taken:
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
    return Finger(
        name=fname,
        joint=r.vector(r.get(fd, "joint", f"{key}.joint"), f"{key}.joint"),
        length=length,
        side=r.side(r.get(fd, "side", f"{key}.side"), f"{key}.side"),
        link_mass=lm,
        link_center=lc,
    )


def _read_hand(r: _Reader, data: Mapping[str, Any]) -> Hand:
    pd = r.get(data, "palm", "palm")
    r.table(pd, "palm", _PALM_KEYS)
    p0 = r.vector(r.get(pd, "from", "palm.from"), "palm.from")
    p1 = r.vector(r.get(pd, "to", "palm.to"), "palm.to")
    if float(np.hypot(*(p1 - p0))) <= 0:
        raise r.fail("palm.to", "palm has zero length (from == to)", pd["to"])
    palm = Palm(p0, p1, r.side(r.get(pd, "side", "palm.side"), "palm.side"))
    fl = r.list_of_tables(r.get(data, "fingers", "fingers"), "fingers")
    if len(fl) != N_FINGERS:
        raise r.fail(
            "fingers",
            f"this version supports exactly {N_FINGERS} fingers, got {len(fl)}",
            show=False,
        )
    fingers: list[Finger] = []
    for j, fd in enumerate(fl):
        fingers.append(_read_finger(r, fd, f"fingers[{j}]", [f.name for f in fingers]))
    return Hand(palm, tuple(fingers))


def _read_contacts(r: _Reader, data: Mapping[str, Any]) -> tuple[Any, ...]:
    cl = r.list_of_tables(r.get(data, "contacts", "contacts"), "contacts")
    if len(cl) != N_CONTACTS:
        raise r.fail(
            "contacts",
            f"this version supports exactly {N_CONTACTS} contacts, got {len(cl)}",
            show=False,
        )
    contacts: list[Any] = []
    for i, cd in enumerate(cl):
        key = f"contacts[{i}]"
        if not isinstance(cd, Mapping):
            raise r.fail(key, "must be a table", cd)
        kind_v = r.get(cd, "type", f"{key}.type", required=False)
        kind = DEFAULT_CONTACT_KIND if kind_v is None else r.string(kind_v, f"{key}.type")
        model = CONTACT_MODELS.get(kind)
        if model is None:
            known = ", ".join(f'"{k}"' for k in sorted(CONTACT_MODELS))
            raise r.fail(f"{key}.type", f"unknown contact type (known: {known})", kind)
        r.table(cd, key, {"type", *model.keys})
        c = model.read(cd, key, r)
        for other in contacts:
            clash = c.conflict(other)
            if clash is not None:
                field_name, msg = clash
                raise r.fail(f"{key}.{field_name}", msg, cd.get(field_name))
        contacts.append(c)
    return tuple(contacts)


def _read_gravity(r: _Reader, data: Mapping[str, Any]) -> Gravity:
    gd = r.get(data, "gravity", "gravity", required=False)
    if gd is None:
        return Gravity(9.81, frozen_array([0.0, -1.0]))
    r.table(gd, "gravity", _GRAVITY_KEYS)
    mag_v = r.get(gd, "magnitude", "gravity.magnitude", required=False)
    mag = 9.81 if mag_v is None else r.number(mag_v, "gravity.magnitude")
    if mag < 0:
        raise r.fail("gravity.magnitude", "must not be negative", mag_v)
    dir_v = r.get(gd, "direction", "gravity.direction", required=False)
    gdir = frozen_array([0.0, -1.0]) if dir_v is None else r.vector(dir_v, "gravity.direction")
    norm = float(np.hypot(*gdir))
    if norm == 0:
        raise r.fail("gravity.direction", "must not be the zero vector", dir_v)
    return Gravity(mag, frozen_array(gdir / norm))


def _read_window(r: _Reader, data: Mapping[str, Any]) -> Window:
    ad = r.get(data, "analysis", "analysis", required=False) or {}
    r.table(ad, "analysis", _ANALYSIS_KEYS)
    defaults = Window()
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
    return Window(windows[0], windows[1], grid, nominal)


def scene_from_dict(data: Mapping[str, Any], *, source: str | None = None) -> Scene:
    """Build and validate a :class:`~dexplan.model.scene.Scene` from a dictionary shaped
    like the TOML file.

    Parameters
    ----------
    data : mapping
        The parsed TOML document.
    source : str, optional
        Where it came from (a file name), used as a prefix in error messages.

    Raises
    ------
    SceneError
        On any missing, unknown, mistyped or physically invalid entry. The message names
        the scene key and the bad value.
    """
    r = _Reader(source)
    r.table(data, "", _TOP_KEYS)
    name_v = r.get(data, "name", "name", required=False)
    name = "unnamed" if name_v is None else r.string(name_v, "name")
    body = _read_object(r, data)
    hand = _read_hand(r, data)
    r.n_vertices = body.n_vertices
    r.link_names = hand.link_names
    contacts = _read_contacts(r, data)
    return Scene(name, body, hand, contacts, _read_gravity(r, data), _read_window(r, data))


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
    """The built-in default scene (the paper's figure 1; ``data/default.toml``)."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = scene_from_toml(DEFAULT_SCENE_TOML, source="<default scene>")
    return _DEFAULT


# ----------------------------------------------------------------------------
# writing
# ----------------------------------------------------------------------------


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """The scene as a dictionary shaped like its file, every default written out: the
    canonical form (``scene_from_dict(scene_to_dict(s))`` is ``s``).

    Examples
    --------
    >>> d = scene_to_dict(default_scene())
    >>> d["contacts"][1], d["analysis"]["grid"]
    ({'vertex': 5, 'link': 'palm'}, 401)
    """
    o, p, g, w = scene.object, scene.palm, scene.gravity, scene.window
    obj: dict[str, Any] = {
        "vertices": o.vertices.tolist(),
        "mass": float(o.mass),
        "center_of_mass": o.center_of_mass.tolist(),
    }
    if np.any(o.external_wrench):
        obj["external_wrench"] = o.external_wrench.tolist()
    contacts = []
    for c in scene.contacts:
        table = c.to_table()
        if c.kind != DEFAULT_CONTACT_KIND:
            table = {"type": c.kind, **table}
        contacts.append(table)
    return {
        "name": scene.name,
        "object": obj,
        "palm": {"from": p.start.tolist(), "to": p.end.tolist(), "side": p.side},
        "fingers": [
            {
                "name": f.name,
                "joint": f.joint.tolist(),
                "length": float(f.length),
                "side": f.side,
                "link_mass": float(f.link_mass),
                "link_center": float(f.link_center),
            }
            for f in scene.fingers
        ],
        "contacts": contacts,
        "gravity": {"magnitude": float(g.magnitude), "direction": g.direction.tolist()},
        "analysis": {
            "theta1": [float(x) for x in w.theta1],
            "theta2": [float(x) for x in w.theta2],
            "grid": int(w.grid),
            "nominal_joint_velocity": [float(x) for x in w.nominal_joint_velocity],
        },
    }


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        escaped = v.replace("\\", "\\\\").replace('"', '\\"')
        return '"' + "".join(c if c.isprintable() else f"\\u{ord(c):04x}" for c in escaped) + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to a scene file")


def scene_to_toml(scene: Scene) -> str:
    """Write a scene as TOML text that :func:`scene_from_toml` reads to the same scene.

    Tables and arrays of tables one per section, every list inline (one line per key, as
    people write scene files).

    Examples
    --------
    >>> s = default_scene()
    >>> scene_from_toml(scene_to_toml(s)).contacts == s.contacts
    True
    """
    d = scene_to_dict(scene)
    lines: list[str] = []

    def table(header: str, t: Mapping[str, Any]) -> None:
        lines.extend(["", header] if lines else [header])
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in t.items())

    lines.append(f"name = {_toml_value(d['name'])}")
    for key, value in d.items():
        if key == "name":
            continue
        if isinstance(value, list):
            for t in value:
                table(f"[[{key}]]", t)
        else:
            table(f"[{key}]", value)
    return "\n".join(lines) + "\n"
