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
    polygon_area,
    polygon_area_centroid,
)

__all__ = [
    "DEFAULT_SCENE_TOML",
    "LOAD_TOL",
    "MAX_LENGTH",
    "MAX_LENGTH_RATIO",
    "MAX_LOAD",
    "MIN_LENGTH",
    "MIN_LOAD",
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

# The supported range of a scene's numbers (see :func:`scene_from_dict`). They are generous
# for any physical scene in any unit, and far inside the floating-point range: the
# mechanics squares lengths and multiplies lengths by forces, so 1e9 leaves more than
# 1e100 of headroom before overflow and 1e-9 as much before underflow.

#: Smallest supported size (a finger's length, the palm's, the object's extent), scene units.
MIN_LENGTH = 1e-9
#: Largest supported size, and the largest magnitude of any coordinate (object vertices,
#: centre of mass, palm ends, finger joints), scene units.
MAX_LENGTH = 1e9
#: Largest supported ratio between the scene's length scale (its largest size) and any of
#: its sizes, and between any coordinate's magnitude and the length scale: beyond it,
#: rounding of the large lengths swamps the small ones (the relative tolerances of
#: :mod:`dexplan.mechanics` assume the scene's parts are commensurate).
MAX_LENGTH_RATIO = 1e6
#: Smallest supported object mass and gravity magnitude (scene units).
MIN_LOAD = 1e-9
#: Largest supported object mass, link mass, gravity magnitude and magnitude of an
#: external force component (scene units; an external moment: MAX_LOAD * MAX_LENGTH).
MAX_LOAD = 1e9
#: The net load on the object (its weight plus the external wrench, the moment divided by
#: the length scale) counts as zero when it is at most this fraction of the sum of the
#: magnitudes of its parts: the rounding level of the sum, so that only an exact
#: cancellation is refused.
LOAD_TOL = 1e-12

#: The text of the default scene file.
DEFAULT_SCENE_TOML: str = (
    resources.files("dexplan.model").joinpath("data/default.toml").read_text(encoding="utf-8")
)

_TOP_KEYS = {"name", "object", "palm", "fingers", "contacts", "gravity", "analysis", "friction"}
_FRICTION_KEYS = {"mu"}
#: The largest friction coefficient a scene may give: far above any physical material
#: (rubber on rubber is about 1-2), small enough that mu * force stays finite.
MAX_MU = 1e6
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


#: Longest shown value in a message (longer ones are cut, so a message stays one short line).
_MAX_SHOWN = 240


def _plain(v: Any, depth: int = 0) -> Any:
    """``v`` with NumPy scalars and arrays turned into Python numbers and lists, for
    messages (``nan``, not ``np.float64(nan)``)."""
    if depth > 8:
        return ...
    if isinstance(v, np.generic | np.ndarray):
        return v.tolist()
    if isinstance(v, list | tuple):
        return [_plain(x, depth + 1) for x in v]
    if isinstance(v, Mapping):
        return {_plain(k, depth + 1): _plain(x, depth + 1) for k, x in v.items()}
    return v


def _shown(v: Any) -> str:
    """The repr of ``v`` for a message: plain numbers, one line, at most _MAX_SHOWN long."""
    try:
        text = repr(_plain(v))
    except (RecursionError, ValueError):  # absurdly nested, or an int too long to print
        text = f"<{type(v).__name__}>"
    return text if len(text) <= _MAX_SHOWN else text[: _MAX_SHOWN - 4] + " ..."


def _key_text(k: Any) -> str:
    """A key as it appears in a message: printable, one line."""
    text = k if isinstance(k, str) else repr(_plain(k))
    return "".join(c if c.isprintable() else f"\\u{ord(c):04x}" for c in text)[:_MAX_SHOWN]


class _Reader(ContactReader):
    """Reads typed values out of a nested mapping, raising SceneError with the key path."""

    def __init__(self, source: str | None) -> None:
        self.prefix = f"{source}: " if source else ""
        self.n_vertices = 0
        self.link_names: tuple[str, ...] = ()

    def fail(self, key: str, msg: str, value: Any = None, *, show: bool = True) -> SceneError:
        shown = f", got {_shown(value)}" if show else ""
        return SceneError(f"{self.prefix}scene key '{key}': {msg}{shown}")

    def table(self, d: Mapping[str, Any], key: str, allowed: set[str] | frozenset[str]) -> None:
        if not isinstance(d, Mapping):
            raise self.fail(key or "<top>", "must be a table", d)
        for k in d:
            if k not in allowed:
                name = _key_text(k)
                where = f"{key}.{name}" if key else name
                near = sorted(allowed, key=lambda a: _edit_distance(a, name))[0]
                raise self.fail(where, f"unknown key (did you mean '{near}'?)", d[k])

    def get(self, d: Mapping[str, Any], key: str, path: str, required: bool = True) -> Any:
        if key not in d:
            if required:
                raise SceneError(f"{self.prefix}scene key '{path}': missing")
            return None
        return d[key]

    def number(self, v: Any, path: str) -> float:
        if isinstance(v, bool | np.bool_) or not isinstance(v, int | float | np.number):
            raise self.fail(path, "must be a number", v)
        if isinstance(v, np.complexfloating):
            raise self.fail(path, "must be a real number", v)
        try:
            f = float(v)
        except OverflowError:  # an integer beyond the float range
            raise self.fail(path, "must be finite (it is too large)", v) from None
        if not math.isfinite(f):
            raise self.fail(path, "must be finite", v)
        return f

    def integer(self, v: Any, path: str) -> int:
        if isinstance(v, bool | np.bool_) or not isinstance(v, int | np.integer):
            raise self.fail(path, "must be an integer", v)
        return int(v)

    def within(self, x: float, path: str, lo: float, hi: float, what: str, v: Any) -> None:
        """Refuse ``x`` (read from ``v``) outside ``[lo, hi]``: the supported range of ``what``."""
        if not lo <= x <= hi:
            raise self.fail(path, f"outside the supported range of {what}, [{lo:g}, {hi:g}]", v)

    def coordinates(self, v: Any, path: str) -> NDArray[np.float64]:
        """A point [x, y], each coordinate of magnitude at most MAX_LENGTH."""
        p = self.vector(v, path)
        for i, x in enumerate(p):
            self.within(float(x), f"{path}[{i}]", -MAX_LENGTH, MAX_LENGTH, "coordinates", v[i])
        return p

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
    if size < MIN_LENGTH:
        raise r.fail(
            key,
            f"the polygon's size (its largest extent, {size:g}) is outside the supported "
            f"range of lengths, [{MIN_LENGTH:g}, {MAX_LENGTH:g}]",
            show=False,
        )
    for i in range(k):
        for j in range(i + 1, k):
            if float(np.hypot(*(v[i] - v[j]))) <= POLYGON_TOL * size:
                raise r.fail(
                    key,
                    f"vertices {i + 1} and {j + 1} are repeated ({v[i].tolist()})",
                    show=False,
                )
    area = polygon_area(v)
    if abs(area) <= POLYGON_TOL * size * size:
        raise r.fail(key, "polygon has zero area (its vertices are collinear)", v.tolist())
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
    verts = frozen_array([r.coordinates(p, f"object.vertices[{i}]") for i, p in enumerate(raw_v)])
    verts = verts.reshape(-1, 2)
    _check_polygon(r, verts)
    mass = r.number(r.get(obj, "mass", "object.mass"), "object.mass")
    if mass <= 0:
        raise r.fail("object.mass", "must be positive", obj["mass"])
    r.within(mass, "object.mass", MIN_LOAD, MAX_LOAD, "masses", obj["mass"])
    com_v = r.get(obj, "center_of_mass", "object.center_of_mass", required=False)
    com = (
        polygon_area_centroid(verts)[1]
        if com_v is None
        else r.coordinates(com_v, "object.center_of_mass")
    )
    ext_v = r.get(obj, "external_wrench", "object.external_wrench", required=False)
    ext = (
        frozen_array(np.zeros(3)) if ext_v is None else r.vector(ext_v, "object.external_wrench", 3)
    )
    for i, x in enumerate(ext):  # forces fx, fy; the moment mz is a force times a length
        top = MAX_LOAD if i < 2 else MAX_LOAD * MAX_LENGTH
        what = "forces" if i < 2 else "moments"
        r.within(float(x), f"object.external_wrench[{i}]", -top, top, what, float(x))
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
    r.within(length, f"{key}.length", MIN_LENGTH, MAX_LENGTH, "lengths", fd["length"])
    lm = r.number(r.get(fd, "link_mass", f"{key}.link_mass"), f"{key}.link_mass")
    if lm < 0:
        raise r.fail(f"{key}.link_mass", "link mass must not be negative", fd["link_mass"])
    r.within(lm, f"{key}.link_mass", 0.0, MAX_LOAD, "masses", fd["link_mass"])
    lc = r.number(r.get(fd, "link_center", f"{key}.link_center"), f"{key}.link_center")
    if not 0 <= lc <= length:
        raise r.fail(
            f"{key}.link_center", f"must lie on the link, in [0, {length:g}]", fd["link_center"]
        )
    return Finger(
        name=fname,
        joint=r.coordinates(r.get(fd, "joint", f"{key}.joint"), f"{key}.joint"),
        length=length,
        side=r.side(r.get(fd, "side", f"{key}.side"), f"{key}.side"),
        link_mass=lm,
        link_center=lc,
    )


def _read_hand(r: _Reader, data: Mapping[str, Any]) -> Hand:
    pd = r.get(data, "palm", "palm")
    r.table(pd, "palm", _PALM_KEYS)
    p0 = r.coordinates(r.get(pd, "from", "palm.from"), "palm.from")
    p1 = r.coordinates(r.get(pd, "to", "palm.to"), "palm.to")
    palm_length = float(np.hypot(*(p1 - p0)))
    if palm_length <= 0:
        raise r.fail("palm.to", "palm has zero length (from == to)", pd["to"])
    if palm_length < MIN_LENGTH:
        raise r.fail(
            "palm.to",
            f"the palm's length {palm_length:g} is outside the supported range of lengths, "
            f"[{MIN_LENGTH:g}, {MAX_LENGTH:g}]",
            pd["to"],
        )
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
        r.table(cd, key, {"type", "mu", *model.keys})
        c = model.read({k: v for k, v in cd.items() if k != "mu"}, key, r)
        for other in contacts:
            clash = c.conflict(other)
            if clash is not None:
                field_name, msg = clash
                raise r.fail(f"{key}.{field_name}", msg, cd.get(field_name))
        contacts.append(c)
    return tuple(contacts)


def _read_mu(r: _Reader, v: Any, path: str) -> float:
    mu = r.number(v, path)
    if not math.isfinite(mu) or mu < 0:
        raise r.fail(path, "must be a finite friction coefficient >= 0", v)
    r.within(mu, path, 0.0, MAX_MU, "friction coefficients", v)
    return mu


def _read_friction(r: _Reader, data: Mapping[str, Any]) -> tuple[float, ...] | None:
    """``[friction] mu`` (every contact) and each contact's own ``mu`` (which wins)."""
    fd = r.get(data, "friction", "friction", required=False)
    default: float | None = None
    if fd is not None:
        if not isinstance(fd, Mapping):
            raise r.fail("friction", "must be a table", fd)
        r.table(fd, "friction", _FRICTION_KEYS)
        mv = r.get(fd, "mu", "friction.mu", required=False)
        default = None if mv is None else _read_mu(r, mv, "friction.mu")
    own = []
    for i, cd in enumerate(data["contacts"]):
        mv = cd.get("mu")
        own.append(None if mv is None else _read_mu(r, mv, f"contacts[{i}].mu"))
    if default is None and all(m is None for m in own):
        return None
    return tuple(float(default or 0.0) if m is None else m for m in own)


def _read_gravity(r: _Reader, data: Mapping[str, Any]) -> Gravity:
    gd = r.get(data, "gravity", "gravity", required=False)
    if gd is None:
        return Gravity(9.81, frozen_array([0.0, -1.0]))
    r.table(gd, "gravity", _GRAVITY_KEYS)
    mag_v = r.get(gd, "magnitude", "gravity.magnitude", required=False)
    mag = 9.81 if mag_v is None else r.number(mag_v, "gravity.magnitude")
    if mag < 0:
        raise r.fail("gravity.magnitude", "must not be negative", mag_v)
    if mag == 0:
        raise r.fail(
            "gravity.magnitude",
            "must be non-zero: with no load, stability is undefined",
            mag_v,
        )
    r.within(mag, "gravity.magnitude", MIN_LOAD, MAX_LOAD, "gravity magnitudes", mag_v)
    dir_v = r.get(gd, "direction", "gravity.direction", required=False)
    gdir = frozen_array([0.0, -1.0]) if dir_v is None else r.vector(dir_v, "gravity.direction")
    norm = float(np.hypot(*gdir))
    if norm == 0:
        raise r.fail("gravity.direction", "must not be the zero vector", dir_v)
    return Gravity(mag, frozen_array(gdir / norm))


def _read_window(r: _Reader, data: Mapping[str, Any]) -> Window:
    ad = r.get(data, "analysis", "analysis", required=False)
    if ad is None:
        ad = {}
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


def _check_scales(r: _Reader, scene: Scene) -> None:
    """Refuse sizes and coordinates too far from the scene's length scale, and a zero net
    load (see :func:`scene_from_dict`)."""
    scale = scene.length_scale
    lo, hi = scale / MAX_LENGTH_RATIO, scale * MAX_LENGTH_RATIO
    ratio = f"the scene's length scale {scale:g} times {MAX_LENGTH_RATIO:g}"
    o, p = scene.object, scene.palm
    sizes = [
        ("object.vertices", "the polygon's size", float(np.ptp(o.vertices, axis=0).max())),
        ("palm.to", "the palm's length", p.length),
        *(
            (f"fingers[{j}].length", "the link length", f.length)
            for j, f in enumerate(scene.fingers)
        ),
    ]
    for key, what, size in sizes:
        if size < lo:
            raise r.fail(
                key,
                f"{what} {size:g} is too small: the supported range of lengths in this scene "
                f"is [{lo:g}, {hi:g}] ({ratio} either way)",
                show=False,
            )
    points = [
        *((f"object.vertices[{i}]", v) for i, v in enumerate(o.vertices)),
        ("object.center_of_mass", o.center_of_mass),
        ("palm.from", p.start),
        ("palm.to", p.end),
        *((f"fingers[{j}].joint", f.joint) for j, f in enumerate(scene.fingers)),
    ]
    for key, pt in points:
        for i, x in enumerate(pt):
            if abs(float(x)) > hi:
                raise r.fail(
                    f"{key}[{i}]",
                    f"coordinate is too large: the supported range of coordinates in this "
                    f"scene is [{-hi:g}, {hi:g}] ({ratio})",
                    float(x),
                )
    g = scene.gravity
    weight = o.mass * g.magnitude * g.direction
    ext = o.external_wrench
    net = np.array([weight[0] + ext[0], weight[1] + ext[1], ext[2] / scale])
    parts = o.mass * g.magnitude + abs(float(ext[0])) + abs(float(ext[1])) + abs(ext[2]) / scale
    if float(np.abs(net).sum()) <= LOAD_TOL * parts:
        raise r.fail(
            "object.external_wrench",
            "cancels the object's weight: with no net load, stability is undefined",
            ext.tolist(),
        )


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

    Notes
    -----
    Supported range (anything outside it is refused, naming the key, the value and the
    range; scene units throughout, any consistent unit system):

    * every coordinate (``object.vertices``, ``object.center_of_mass``, ``palm.from``,
      ``palm.to``, ``fingers[j].joint``) has magnitude at most ``MAX_LENGTH`` = 1e9;
    * every finger length is in [``MIN_LENGTH``, ``MAX_LENGTH``] = [1e-9, 1e9], and the
      palm's length and the object's size (its largest extent along x or y) are at least
      ``MIN_LENGTH``;
    * with L the scene's length scale (:attr:`~dexplan.model.scene.Scene.length_scale`,
      the largest of the hand's extent, the object's size and the finger lengths): every
      such size is at least L / ``MAX_LENGTH_RATIO`` and every coordinate has magnitude
      at most L * ``MAX_LENGTH_RATIO`` (``MAX_LENGTH_RATIO`` = 1e6);
    * the object's mass and the gravity magnitude are in [``MIN_LOAD``, ``MAX_LOAD``] =
      [1e-9, 1e9]; link masses in [0, ``MAX_LOAD``]; the external wrench's force
      components have magnitude at most ``MAX_LOAD`` and its moment at most
      ``MAX_LOAD * MAX_LENGTH`` = 1e18;
    * the net load (weight plus external wrench) is not zero: gravity must be non-zero and
      the external wrench must not cancel the weight (with no load, stability is
      undefined);
    * the polygon has at least 3 vertices, none repeated, a non-zero area, and is strictly
      convex and counter-clockwise.

    Within it, every tolerance of the analysis is relative to the scene's own scales, so
    the labels do not change when every length (or every force) of a scene is multiplied
    by a constant.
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
    friction = _read_friction(r, data)
    scene = Scene(
        name, body, hand, contacts, _read_gravity(r, data), _read_window(r, data), friction
    )
    _check_scales(r, scene)
    return scene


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
    except RecursionError:  # tomllib recurses into nested arrays and inline tables
        prefix = f"{source}: " if source else ""
        raise SceneError(f"{prefix}not valid TOML: arrays or tables nested too deeply") from None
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
    fr = scene.friction
    equal = fr is not None and all(m == fr[0] for m in fr)
    for i, c in enumerate(scene.contacts):
        table = c.to_table()
        if c.kind != DEFAULT_CONTACT_KIND:
            table = {"type": c.kind, **table}
        if fr is not None and not equal:
            table["mu"] = float(fr[i])
        contacts.append(table)
    out: dict[str, Any] = {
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
    if fr is not None and equal:
        out["friction"] = {"mu": float(fr[0])}
    return out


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
