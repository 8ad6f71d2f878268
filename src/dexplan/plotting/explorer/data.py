"""The explorer page's data: the JSON document :func:`explorer_data` builds from the maps,
the scene and the plans (the page itself is :mod:`dexplan.plotting.explorer`).

Data format
-----------
The document is embedded in a ``<script type="application/json" id="dexplan-data">``
element. Per-cell arrays are packed little-endian binary (:func:`pack`: ``uint8`` labels,
``float32`` values, in row-major ``[i, j]`` order: element ``i * n2 + j`` is at
``(theta1_deg[i], theta2_deg[j])``); the float arrays hold only the cells that have a
pose (``has_pose``), in that order. The page's grid (``"grid"``) is the maps' own unless
``page_grid`` caps it (``"capped"``, ``"cap"``, ``"stride"``).

Per sheet, besides the labels and values: ``"zoom"``, the map's first view (the valid
region's bounding box with a margin, :data:`ZOOM_PAD`); ``"directional"``, what the
page's mu and direction controls recompute from (:func:`directional_part`; None for a
scene without 3 contacts); ``"curves"``, the limit curves of the label map
(:func:`limit_curves`). ``"controls"`` holds the maps' friction and direction the
controls start from, g_ext and the colour-range percentiles the page uses (the same as
``"ranges"``'s, which are the maps' own). Each entry of ``"maps"`` names its colour
bar's title with its unit (``"bar"``) and what it depends on (``"depends"``).

Paths are a list of ``{"objective", "label", "sheet",
"theta_deg", "pose", "normal_forces", "tangential_forces", "mu_max",
"velocity_margin_deg", "joint_torques", ...}`` with one row per waypoint (``null`` for an
unbounded mu_max); anything that produces these fields can be drawn.

With a contact-mode map (:class:`~dexplan.maps.modes.ModeMap`), ``"mode_map"`` holds its
friction and joint velocity, the categories the page colours (``{"values", "code",
"colour", "meaning", "counts"}``: the modes most frequent over the mode map's both sheets
first, as in modes.png, then the rarer ones together as "other", then ambiguous, jam
and no pose), and per sheet the mode-map value of each page cell (``int8``: a mode index,
or -1 jam, -2 ambiguous, -3 no pose; nearest mode-map point) and, for the ambiguous
cells, which modes are consistent (``ambiguous_cells`` as ``uint32`` cell indices,
``ambiguous_set`` as ``uint16`` indices into ``ambiguous_sets``, lists of codes). The
maps list then has a ``"contact_mode"`` entry with ``"categorical": true``.

With a cell atlas (:class:`~dexplan.formations.CellAtlas`), ``"formations"`` holds the
contact formations with valid cells (``{"index", "label", "vertices", "contacts",
"description", "colour", "own", "counts", "shown", ...}``: ``index`` into the atlas,
``vertices`` 0-based as ``geometry``'s contacts, the scene's own formation first and
``"own": true``; ``counts`` per sheet its valid page cells, ``shown`` those it colours),
per sheet ``"top"`` (``uint8`` per page cell: the position in that list of the first
formation valid there, 255 where none is) and ``"valid"`` (per formation its valid page
cells as bits, ``np.packbits(..., bitorder="little")`` in cell order, or ``null`` where it
has none on the sheet), each page cell taking the nearest atlas point, and the
``"transitions"`` (``{"source", "target"`` atlas indices, ``"link", "contact", "edge"``
0-based, ``"pieces"`` per sheet: runs of valid flush points, degrees``}``). The maps list
then has a ``"formations"`` entry with ``"categorical": true``.

Inter-cell plans (:class:`~dexplan.planning.InterCellPlan`) are paths with ``"kind":
"intercell"``: the whole trajectory's fields as above, and ``"formation_labels"`` and
``"segment"`` per waypoint, ``"segments"`` (``{"formation", "vertices"`` (0-based),
``"sheet", "start", "end"`` (waypoint indices, inclusive; a transition point ends one
segment and starts the next), ``"colour"}``) and ``"transitions"`` (``{"waypoint",
"contact", "link", "edge"`` (0-based vertices before and after), ``"text"}``: at the
transition waypoint both vertices of the edge touch the link).

The hand drawing's fixed view and force scale are computed here with
:func:`~dexplan.plotting.scene_artist.place_scene`, the placement every figure uses; the
page draws the hand itself, from the scene's geometry in the document.

Examples
--------
>>> from dexplan.model import default_scene
>>> from dexplan.maps import compute_maps
>>> scene = default_scene()
>>> doc = explorer_data(scene, compute_maps(scene, grid=21))
>>> doc["grid"]["page"], sorted(doc["sheets"])
([21, 21], ['+', '-'])
>>> [m["key"] for m in doc["maps"]][:3]
['label', 'mu_max', 'velocity_margin_deg']
"""

from __future__ import annotations

import base64
import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from matplotlib import colormaps
from numpy.typing import NDArray

from dexplan.errors import ConfigurationError
from dexplan.formations import CellAtlas, formation_of
from dexplan.maps import MapSet, SheetMaps
from dexplan.maps.modes import ModeMap, mode_label
from dexplan.mechanics import (
    GEOMETRY_TOL,
    INFEASIBLE,
    LABEL_NAMES,
    ROLLING_TOL,
    SHEETS,
    VALID,
    Sheet,
    as_friction,
    check_sheet,
    external_wrench,
    sheet_geometry,
)
from dexplan.mechanics.friction import friction_polynomials, mu_max_of
from dexplan.mechanics.modes import AMBIGUOUS, JAM, LETTERS, NO_POSE, mode_code
from dexplan.mechanics.sliding import sliding_matrix
from dexplan.mechanics.statics import dual_columns, joint_torques_of
from dexplan.model import PALM, Scene
from dexplan.planning import InterCellPlan, Plan
from dexplan.plotting._common import LABEL_COLOURS, NO_POSE_COLOUR, NOT_VALID_COLOUR, nice_step
from dexplan.plotting.cells import FORMATION_COLOURS, formation_colours
from dexplan.plotting.maps import fold_field
from dexplan.plotting.modes import AMBIGUOUS_COLOUR, JAM_COLOUR, MAX_MODE_COLOURS, MODE_COLOURS
from dexplan.plotting.objectives import objective_style, path_label
from dexplan.plotting.scene_artist import (
    COLOURS,
    Placement,
    arrow_tails,
    contact_vertices,
    place_scene,
)

__all__ = [
    "ARROW_CAP_FRACTION",
    "ARROW_VIEW_PERCENTILE",
    "BOUNDED_TOP_PERCENTILE",
    "CURVE_COLOURS",
    "DATA_VERSION",
    "DIRECTION_RING",
    "FORCE_ARROW_FRACTION",
    "FORCE_PERCENTILE",
    "FORMATIONS_KEY",
    "HAND_COLOURS",
    "LIMIT_KINDS",
    "MODE_LETTER_MEANINGS",
    "MODE_MAP_KEY",
    "NOT_POSITIVE_COLOUR",
    "NO_FORMATION",
    "OTHER_MODES_COLOUR",
    "PACKED_PREFIX",
    "PAGE_GRID",
    "PATH_COLOURS",
    "PATH_STROKES",
    "ROBUST_PERCENTILES",
    "TRANSITION_COLOUR",
    "UNBOUNDED_COLOUR",
    "VIEW_PAD",
    "ZOOM_PAD",
    "directional_part",
    "explorer_data",
    "formation_colour_map",
    "formations_part",
    "intercell_entry",
    "limit_curves",
    "mode_map_part",
    "pack",
    "page_indices",
    "path_entry",
    "unpack",
]

Array = NDArray[np.float64]

#: Version of the page's data document (bump when its layout changes). 2: the optional
#: contact-mode layer (``"mode_map"``, a categorical entry of ``"maps"``). 3: the optional
#: formations layer (``"formations"``) and inter-cell plans among the paths. 4: packed
#: arrays (:func:`pack`), the direction- and mu-dependent data (``"directional"``), the
#: limit curves (``"curves"``) and the first view (``"zoom"``) per sheet, ``"controls"``.
DATA_VERSION: Final = 4

#: Default page resolution: None, the maps' own grid (every map point is a page cell).
#: A number caps the page at that many points per axis (every k-th map point), and the
#: page then says so. At the default scene's 401 x 401 grid the page is about 11 MB, of
#: which plotly.js is 4.8 MB: the per-cell arrays are packed (:func:`pack`).
PAGE_GRID: Final[int | None] = None

#: A packed array in the document: this prefix, the element size in bytes and ":", then
#: the base64 text of the zlib stream of the array's bytes, byte-shuffled (the first byte
#: of every element, then the second, ...: float fields that vary smoothly then compress
#: to about 60 %, labels and masks to almost nothing). The page inflates them with the
#: browser's DecompressionStream before it draws anything.
PACKED_PREFIX: Final = "z64:"

#: Colour range of the quantity maps over the valid region, as in the PNG figures:
#: the 2nd to 98th percentile (forces and torques blow up like 1/det W_n next to the
#: fold), 0 to the 99th for mu_max and the margin, which are bounded below by 0.
ROBUST_PERCENTILES: Final = (2.0, 98.0)
BOUNDED_TOP_PERCENTILE: Final = 99.0
#: On the page's log colour scale, mu_max and the margin start at this percentile of
#: their positive values (they come down to 0 at the xi_i = 0 curves).
LOG_FLOOR_PERCENTILE: Final = 1.0

#: The page's force scale: this percentile over the valid cells of the largest contact
#: force (or the weight, if larger) is drawn FORCE_ARROW_FRACTION of the drawing's size.
FORCE_PERCENTILE: Final = 90.0
FORCE_ARROW_FRACTION: Final = 0.25
#: Force arrows longer than this fraction of the drawing are shortened to it and drawn
#: dashed (next to the fold the forces grow without bound).
ARROW_CAP_FRACTION: Final = 0.5
#: The drawing's fixed view holds the tails of this percentage of the force arrows at
#: the shown configurations (the plot area clips the rest: the view stays on the hand).
ARROW_VIEW_PERCENTILE: Final = 98.0
#: Room around the hand drawing (fraction of its size).
VIEW_PAD: Final = 0.08
#: The map's first view: the bounding box of the shown sheet's valid cells (and of its
#: paths) with this fraction of its larger side around it (at least two grid steps),
#: inside the window.
ZOOM_PAD: Final = 0.12
#: The direction- and mu-dependent data (the page's mu and direction controls, the
#: xi_i = 0 curves) are on the valid cells and on the cells with a pose within this many
#: cells of them.
DIRECTION_RING: Final = 3
#: Colours of the page's map cells that show no value: without a pose (white, as in the
#: figures), with a pose but not valid (grey), mu_max unbounded (pale pink: not white,
#: which is "no pose"), and, on a log colour scale, values <= 0 (dark grey).
UNBOUNDED_COLOUR: Final = "#f7b6d2"
NOT_POSITIVE_COLOUR: Final = "#525252"
#: The colour of each contact's curves on the page (its xi_i = 0, limit and c_n,i = 0
#: curves), as the contact colours of the figures.
CURVE_COLOURS: Final = ("#0072b2", "#6a3d9a", "#00734d", "#8c510a", "#404040")
#: The limit curves of the label layer (:func:`limit_curves`): their kinds.
LIMIT_KINDS: Final = ("fold", "flush_next", "flush_prev", "link_start", "link_end", "stability")

#: Colours of the hand drawing (the scene artist's, as in every figure).
HAND_COLOURS: Final = COLOURS
#: Path colours on the maps (black and Okabe-Ito colours), each over a wider stroke.
PATH_COLOURS: Final = ("#000000", "#56b4e9", "#f0e442", "#cc79a7", "#009e73", "#e69f00")
#: The stroke under each path colour (white under black, black under the others).
PATH_STROKES: Final = ("#ffffff", "#000000", "#000000", "#000000", "#000000", "#000000")

#: Samples of the matplotlib colour maps passed to plotly (enough for a smooth ramp).
_COLOUR_STOPS: Final = 11

#: The key of the contact-mode layer in the page's map selector.
MODE_MAP_KEY: Final = "contact_mode"
#: The colour of the modes past the MAX_MODE_COLOURS most frequent (as in modes.png).
OTHER_MODES_COLOUR: Final = "#bbbbbb"
#: The key of the formations layer in the page's map selector.
FORMATIONS_KEY: Final = "formations"
#: The valid parts of the edge-flush transitions (as in the cell atlas figure).
TRANSITION_COLOUR: Final = "#b2182b"
#: ``"top"`` of a page cell where no formation is valid.
NO_FORMATION: Final = 255
#: What each letter of a mode code says about its contact.
MODE_LETTER_MEANINGS: Final = dict(
    zip(LETTERS, ("slides along +t", "slides along -t", "sticks", "separates"), strict=True)
)


def page_indices(n: int, m: int | None) -> NDArray[np.int64]:
    """Indices of at most ``m`` points of an ``n``-point axis, evenly spread, both ends kept
    (``m`` None: every point).

    Examples
    --------
    >>> page_indices(401, 201)[:3].tolist(), int(page_indices(401, 201)[-1])
    ([0, 2, 4], 400)
    >>> page_indices(11, 201).size, page_indices(401, None).size
    (11, 401)
    """
    if m is None:
        return np.arange(n, dtype=np.int64)
    if m < 2:
        raise ConfigurationError(f"page grid must be at least 2 points per axis, got {m!r}")
    if n <= m:
        return np.arange(n, dtype=np.int64)
    return np.unique(np.round(np.linspace(0.0, n - 1.0, m)).astype(np.int64))


def pack(a: NDArray[Any] | Sequence[Any], dtype: str) -> str:
    """``a`` as ``dtype`` (little-endian), flattened and packed for the document
    (:data:`PACKED_PREFIX`).

    Examples
    --------
    >>> s = pack(np.arange(5.0), "<f4")
    >>> s.startswith("z64:4:"), unpack(s, "<f4").tolist()
    (True, [0.0, 1.0, 2.0, 3.0, 4.0])
    """
    arr = np.ascontiguousarray(np.asarray(a, dtype=dtype).reshape(-1))
    size = arr.dtype.itemsize
    raw = arr.view(np.uint8).reshape(-1, size).T.tobytes()
    text = base64.b64encode(zlib.compress(raw, 6)).decode("ascii")
    return f"{PACKED_PREFIX}{size}:{text}"


def unpack(s: str, dtype: str) -> NDArray[Any]:
    """The flat array of a packed string (:func:`pack`), as ``dtype``."""
    if not s.startswith(PACKED_PREFIX):
        raise ValueError("not a packed array")
    size_text, text = s[len(PACKED_PREFIX) :].split(":", 1)
    size = int(size_text)
    raw = np.frombuffer(zlib.decompress(base64.b64decode(text)), dtype=np.uint8)
    want = np.dtype(dtype).itemsize
    if want != size:
        raise ValueError(f"packed elements are {size} bytes, {dtype} has {want}")
    out = np.ascontiguousarray(raw.reshape(size, -1).T)
    return out.view(dtype).reshape(-1)


def _num(x: Any) -> float | None:
    f = float(x)
    return f if math.isfinite(f) else None


def _nums(a: Any) -> Any:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 0:
        return _num(arr)
    return [_nums(v) for v in arr]


def _colourscale(name: str) -> list[list[Any]]:
    cmap = colormaps[name]
    out = []
    for t in np.linspace(0.0, 1.0, _COLOUR_STOPS):
        r, g, b, _ = cmap(float(t))
        out.append([float(t), f"rgb({round(255 * r)},{round(255 * g)},{round(255 * b)})"])
    return out


def _label_colourscale() -> list[list[Any]]:
    """A stepped scale for z in [-0.5, 4.5]: one flat band per code, 0 a cell without a
    pose (label 1, drawn as in the figures), 1-4 the labels (1: a pose, but the geometry
    is not admissible)."""
    colours = [NO_POSE_COLOUR, *(LABEL_COLOURS[code] for code in range(1, 5))]
    out: list[list[Any]] = []
    for code, c in enumerate(colours):
        out.append([code / 5.0, c])
        out.append([(code + 1) / 5.0, c])
    return out


def _map_specs(maps: MapSet) -> list[dict[str, Any]]:
    """The page's map selector: key, title, the field and column it reads, unit, the
    colour bar's title (with the unit) and what the values depend on (``"depends"``:
    ``"direction"`` for mu_max and the margin, ``"mu_direction"`` for forces and torques;
    the labels depend on neither)."""
    specs: list[dict[str, Any]] = [
        {"key": "label", "title": "labels (paper fig. 2)", "short": "label", "unit": ""},
        {
            "key": "mu_max",
            "title": "friction bound mu_max (fig. 4)",
            "short": "mu_max",
            "field": "mu_max",
            "index": None,
            "unit": "",
            "bar": "mu_max (dimensionless)",
            "depends": "direction",
            "zero_floor": True,
            "signed": False,
        },
        {
            "key": "velocity_margin_deg",
            "title": "velocity margin (fig. 6)",
            "short": "margin",
            "field": "velocity_margin_deg",
            "index": None,
            "unit": "deg",
            "bar": "velocity margin (deg)",
            "depends": "direction",
            "zero_floor": True,
            "signed": False,
        },
    ]
    for i in range(len(maps.contact_links)):
        specs.append(
            {
                "key": f"normal_force_{i + 1}",
                "title": f"normal force c_n,{i + 1}: {maps.contact_label(i)} (fig. 7)",
                "short": f"c_n,{i + 1}",
                "field": "normal_forces",
                "index": i,
                "unit": "N",
                "bar": f"c_n,{i + 1} (N)",
                "depends": "mu_direction",
                "zero_floor": False,
                "signed": True,
            }
        )
    for j, name in enumerate(maps.finger_names):
        specs.append(
            {
                "key": f"joint_torque_{j + 1}",
                "title": f"joint torque tau_{j + 1}: {name} (fig. 8)",
                "short": f"tau_{j + 1}",
                "field": "joint_torques",
                "index": j,
                "unit": "N m",
                "bar": f"tau_{j + 1} (N m)",
                "depends": "mu_direction",
                "zero_floor": False,
                "signed": True,
            }
        )
    return specs


def _colour_range(vals: Array, *, signed: bool, zero_floor: bool) -> dict[str, Any]:
    if vals.size == 0:
        lo, hi = 0.0, 1.0
    elif zero_floor:
        lo, hi = 0.0, float(np.percentile(vals, BOUNDED_TOP_PERCENTILE))
    else:
        lo, hi = (float(p) for p in np.percentile(vals, ROBUST_PERCENTILES))
    diverging = bool(signed and lo < 0.0 < hi)
    if diverging:
        a = max(-lo, hi)
        lo, hi = -a, a
    if not hi > lo:
        pad = abs(hi) * 0.05 or 1.0
        lo, hi = lo - pad, hi + pad
    return {"zmin": lo, "zmax": hi, "colourscale": "diverging" if diverging else "sequential"}


def _sub(sm: SheetMaps, ii: NDArray[np.int64], jj: NDArray[np.int64]) -> dict[str, NDArray[Any]]:
    sel = np.ix_(ii, jj)
    return {
        "label": sm.label[sel],
        "pose": sm.pose[sel],
        "mu_max": sm.mu_max[sel],
        "velocity_margin_deg": sm.velocity_margin_deg[sel],
        "normal_forces": sm.normal_forces[sel],
        "tangential_forces": sm.tangential_forces[sel],
        "joint_torques": sm.joint_torques[sel],
    }


def path_entry(path: Plan, *, label: str | None = None) -> dict[str, Any]:
    """A planned path in the page's format (JSON-ready; an unbounded mu_max is None).

    ``label`` names the path in the page's legend (default: its objective and the
    measure it optimises).
    """
    if label is None:
        label = path_label(path)
    summary = path.summary_dict()
    style = objective_style(path.objective)  # the colours of every static path figure
    return {
        "objective": path.objective,
        "label": label,
        "colour": style.colour,
        "stroke": style.stroke,
        "sheet": str(path.sheet),
        "mu": float(path.mu),
        "direction_mode": path.direction_mode,
        "n_waypoints": int(path.n_waypoints),
        "theta_deg": _nums(path.theta_deg),
        "pose": _nums(path.pose),
        "normal_forces": _nums(path.normal_forces),
        "tangential_forces": _nums(path.tangential_forces),
        "mu_max": _nums(path.mu_max),
        "velocity_margin_deg": _nums(path.velocity_margin_deg),
        "joint_torques": _nums(path.joint_torques),
        "summary": {k: (None if v is None else float(v)) for k, v in summary.items()},
    }


def _check_consistent(scene: Scene, maps: MapSet) -> None:
    links = tuple(c.link for c in scene.contacts)
    fingers = tuple(f.name for f in scene.fingers)
    if maps.contact_links != links or maps.finger_names != fingers:
        raise ConfigurationError(
            f"maps of scene {maps.scene_name!r} (contacts on {', '.join(maps.contact_links)}) "
            f"do not belong to scene {scene.name!r} (contacts on {', '.join(links)})"
        )


def _scene_geometry(scene: Scene) -> dict[str, Any]:
    """The scene as the page draws it: palm, fingers, object offsets, contacts, weight."""
    palm = scene.palm
    vertices = contact_vertices(scene)
    if any(v is None for v in vertices):
        raise ConfigurationError(
            "the explorer page draws contacts at object vertices only, but scene "
            f"{scene.name!r} has another kind of contact"
        )
    return {
        "palm": {
            "start": _nums(palm.start),
            "end": _nums(palm.end),
            "side": palm.side_sign,
            "name": palm.name,
        },
        "fingers": [
            {
                "name": f.name,
                "joint": _nums(f.joint),
                "length": float(f.length),
                "side": f.side_sign,
            }
            for f in scene.fingers
        ],
        "object_offsets": _nums(scene.object.offsets),
        "contacts": [
            {
                "vertex": v,
                "link": c.link,
                "finger": -1 if c.link == PALM else scene.finger_index(c.link),
                "name": c.describe(),
            }
            for c, v in zip(scene.contacts, vertices, strict=True)
        ],
        "weight": _nums(scene.object.mass * scene.gravity.vector),
    }


def _path_rows(p: Plan) -> tuple[Array, Array, Array, Array]:
    return (
        np.asarray(p.theta_deg, dtype=np.float64),
        np.asarray(p.pose, dtype=np.float64),
        np.asarray(p.normal_forces, dtype=np.float64),
        np.asarray(p.tangential_forces, dtype=np.float64),
    )


def _configurations(
    scene: Scene,
    cells: list[tuple[Array, Array, Array, Array]],
    paths: Sequence[Plan],
    intercell: Sequence[InterCellPlan] = (),
) -> Placement:
    """The placement of the shown cells and of the paths' waypoints, from their
    (theta_deg, pose with phi in degrees, c_n, c_t); an inter-cell plan's segments each
    in its own formation (the contacts are at its vertices)."""
    groups: list[tuple[Scene, list[tuple[Array, Array, Array, Array]]]] = [
        (scene, list(cells) + [_path_rows(p) for p in paths])
    ]
    for plan in intercell:
        for seg in plan.segments:
            groups.append((seg.formation.scene_of(scene), [_path_rows(seg.plan)]))
    nc, nj = scene.n_contacts, scene.n_joints
    placed = []
    for sc, parts in groups:
        if parts:
            th, pose, cn, ct = (np.concatenate([q[k] for q in parts]) for k in range(4))
        else:
            th, pose = np.zeros((0, nj)), np.zeros((0, 3))
            cn, ct = np.zeros((0, nc)), np.zeros((0, nc))
        q = np.concatenate([pose[:, :2], np.radians(pose[:, 2:3])], axis=-1)
        placed.append(place_scene(sc, np.radians(th), q, cn, ct))
    if len(placed) == 1:
        return placed[0]
    fields = ("theta", "directions", "tips", "vertices", "com", "contacts", "normals", "forces")
    return Placement(
        **{name: np.concatenate([getattr(p, name) for p in placed]) for name in fields},
        weight=placed[0].weight,
    )


def _view(
    scene: Scene, shown: Placement, window: tuple[Array, Array]
) -> tuple[list[float], list[float], float, float]:
    """Fixed x and y ranges of the hand drawing, its size and the force scale (N per
    length unit).

    The ranges cover the hand and the object at every shown configuration (the valid
    cells, or every cell with a pose if none is valid, and the paths' waypoints) and
    nearly all of their force arrows (:data:`ARROW_VIEW_PERCENTILE`), so that the
    drawing does not jump when the configuration changes.
    """
    n = shown.theta.shape[0]
    palm = scene.palm
    pts = [palm.start[None], palm.end[None], np.array([f.joint for f in scene.fingers])]
    if n:
        pts.append(shown.tips.reshape(-1, 2))
        pts.append(shown.vertices.reshape(-1, 2))
    else:  # nothing drawable: the fingers at the window's corners
        t1, t2 = window
        corners = np.array([[a, b] for a in (t1[0], t1[-1]) for b in (t2[0], t2[-1])])
        pts.append(place_scene(scene, np.radians(corners)).tips.reshape(-1, 2))
    allp = np.concatenate(pts)
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    size = float(np.ptp(allp, axis=0).max()) or 1.0

    weight = float(np.hypot(*shown.weight))
    mags = np.hypot(shown.forces[..., 0], shown.forces[..., 1]).max(axis=-1)
    mags = mags[np.isfinite(mags)]
    typical = max(weight, float(np.percentile(mags, FORCE_PERCENTILE)) if mags.size else 0.0)
    force_per_unit = nice_step(typical / (FORCE_ARROW_FRACTION * size)) if typical > 0 else 1.0

    lo, hi = allp.min(axis=0), allp.max(axis=0)
    if n:
        # arrow tails, as the page draws them: ending at the contact, shortened to the cap
        tails, weight_tails = arrow_tails(shown, force_per_unit, ARROW_CAP_FRACTION * size)
        ends = np.concatenate([tails, weight_tails[:, None, :]], axis=1).reshape(-1, 2)
        ends = ends[np.all(np.isfinite(ends), axis=1)]
        if ends.size:
            lo = np.minimum(lo, np.percentile(ends, 100.0 - ARROW_VIEW_PERCENTILE, axis=0))
            hi = np.maximum(hi, np.percentile(ends, ARROW_VIEW_PERCENTILE, axis=0))
    pad = VIEW_PAD * float((hi - lo).max())
    xr = [float(lo[0] - pad), float(hi[0] + pad)]
    yr = [float(lo[1] - pad), float(hi[1] + pad)]
    return xr, yr, size, force_per_unit


def _dilate(mask: NDArray[np.bool_], r: int) -> NDArray[np.bool_]:
    """``mask`` grown by ``r`` cells in every direction (a square neighbourhood)."""
    n1, n2 = mask.shape
    padded = np.pad(mask, r)
    out = np.zeros_like(mask)
    for di in range(2 * r + 1):
        for dj in range(2 * r + 1):
            out |= padded[di : di + n1, dj : dj + n2]
    return out


def directional_part(
    scene: Scene,
    maps: MapSet,
    sheet: Sheet,
    ii: NDArray[np.int64],
    jj: NDArray[np.int64],
) -> dict[str, Any] | None:
    """What the page needs to show mu_max, the margin, xi and the forces and torques at
    any friction scale and joint-velocity direction, on the valid page cells and the cells
    with a pose within :data:`DIRECTION_RING` cells of them (``"cells"``, ``uint32`` page
    cell indices, increasing). Per such cell, all ``float32``:

    - ``"k"``: K (n_contacts x n_joints), so that xi = K w (section 7 of
      docs/mechanics.md) and the margin is min_i asin(|K_i . w| / |K_i|) (section 9);
    - ``"mu_max"``: mu_max along the maps' friction ratio for each of the 2^n_contacts
      sign patterns of xi (bit i of the pattern's index set: xi_i > 0): the page picks
      the pattern of K w (0 where a contact rolls);
    - ``"wn"``, ``"wt"``: W_n and W_t (3 x n_contacts): the all-sliding forces at scale s
      solve (W_n - s W_t Xi R) c_n = -g_ext (section 8), c_t = -s r_i sign(xi_i) c_n,i;
    - ``"tau0"``, ``"tau_n"``, ``"tau_t"``: tau = tau0 + tau_n c_n + tau_t c_t (n_joints,
      n_joints x n_contacts twice): the joint torques are linear in the forces (section 10).

    Everything is computed here with :mod:`dexplan.mechanics` at the page cells' joint
    angles. None for a scene without 3 contacts (the page solves 3 x 3 systems).
    """
    nc, nj = scene.n_contacts, scene.n_joints
    if nc != 3:
        return None
    sm = maps.sheets[sheet]
    sel = np.ix_(ii, jj)
    valid = sm.label[sel] == VALID
    has_pose = np.all(np.isfinite(sm.pose[sel]), axis=-1)
    near = _dilate(valid, DIRECTION_RING) & has_pose
    cells = np.flatnonzero(near.reshape(-1))
    n = int(cells.size)
    i_, j_ = np.divmod(cells, jj.size)
    theta = np.radians(
        np.stack([maps.theta1_deg[ii][i_], maps.theta2_deg[jj][j_]], axis=-1).reshape(n, 2)
    )
    g = sheet_geometry(scene, theta, sheet=sheet)
    gext = external_wrench(scene)
    ratio = as_friction(maps.friction, nc).ratio
    with np.errstate(invalid="ignore", divide="ignore"):
        k_mat = sliding_matrix(scene, g, dual_columns(g))
    table = np.empty((n, 2**nc))
    none_roll = np.zeros(n, dtype=bool)
    for p in range(2**nc):
        sign = np.array([1.0 if (p >> i) & 1 else -1.0 for i in range(nc)])
        poly = friction_polynomials(g, np.broadcast_to(sign, (n, nc)), gext, ratio)
        table[:, p] = mu_max_of(poly, none_roll)
    zero = np.zeros((n, nc))
    tau0 = joint_torques_of(scene, g, zero, zero)
    tau_n = np.empty((n, nj, nc))
    tau_t = np.empty((n, nj, nc))
    for i in range(nc):
        unit = zero.copy()
        unit[:, i] = 1.0
        tau_n[:, :, i] = joint_torques_of(scene, g, unit, zero) - tau0
        tau_t[:, :, i] = joint_torques_of(scene, g, zero, unit) - tau0
    return {
        "n": n,
        "cells": pack(cells, "<u4"),
        "k": pack(k_mat, "<f4"),
        "mu_max": pack(table, "<f4"),
        "wn": pack(g.normal_wrench_matrix, "<f4"),
        "wt": pack(g.tangential_wrench_matrix, "<f4"),
        "tau0": pack(tau0, "<f4"),
        "tau_n": pack(tau_n, "<f4"),
        "tau_t": pack(tau_t, "<f4"),
    }


def _zero_lines(t1: Array, t2: Array, z: Array) -> Array:
    """The curves z = 0 of a field on the grid (z[i, j] at (t1[i], t2[j]), NaN: not
    there), as (m, 2) points in degrees with a NaN row between two curves."""
    from contourpy import LineType, contour_generator

    finite = np.isfinite(z)
    if not (np.any(finite & (z > 0)) and np.any(finite & (z < 0))):
        return np.zeros((0, 2))
    gen = contour_generator(
        t1, t2, np.ma.masked_invalid(z.T), line_type=LineType.Separate, corner_mask=True
    )
    lines = [np.asarray(line, dtype=np.float64) for line in gen.lines(0.0)]
    lines = [line for line in lines if line.shape[0] >= 2]
    if not lines:
        return np.zeros((0, 2))
    gap = np.full((1, 2), np.nan)
    return np.concatenate([part for line in lines for part in (line, gap)][:-1])


def limit_curves(scene: Scene, maps: MapSet, sheet: Sheet) -> list[dict[str, Any]]:
    """The curves that bound the labels of one sheet, on the maps' grid: ``{"kind",
    "contact", "xy"}`` (``xy`` packed ``float32`` (m, 2) points in degrees, a NaN row
    between pieces) for each kind of :data:`LIMIT_KINDS` that has one:

    - ``"fold"``: det W_n = 0, the edge of the cells with a pose (as in labels.png);
    - the geometric limits of contact i, each drawn where the other geometric conditions
      hold (where it is the condition that ends the admissible set): ``"flush_next"``
      (F_B2 = 0: the next vertex reaches the link, the edge lies flush),
      ``"flush_prev"`` (F_B3 = 0: the previous vertex), ``"link_start"``,
      ``"link_end"`` (the contact at an end of its link: extent 0 or L);
    - ``"stability"``: the frictionless c_n,i = 0 where the configuration is
      geometrically admissible (the edge of the unstable cells).
    """
    sm = maps.sheets[sheet]
    t1 = np.asarray(maps.theta1_deg, dtype=np.float64)
    t2 = np.asarray(maps.theta2_deg, dtype=np.float64)
    nc = scene.n_contacts
    n1, n2 = t1.size, t2.size
    geo = {k: np.full((n1, n2, nc), np.nan) for k in ("flush_next", "flush_prev", "extent")}
    length = np.zeros(nc)
    rows = max(1, 65536 // max(n2, 1))
    for a in range(0, n1, rows):  # in blocks of rows: a large grid stays small in memory
        b = min(n1, a + rows)
        th = np.stack(np.meshgrid(t1[a:b], t2, indexing="ij"), axis=-1)
        g = sheet_geometry(scene, np.radians(th), sheet=sheet)
        geo["flush_next"][a:b] = g.f_next
        geo["flush_prev"][a:b] = g.f_prev
        geo["extent"][a:b] = g.extent
        length = np.asarray(g.length, dtype=np.float64)
    slack = GEOMETRY_TOL * scene.length_scale
    fields: dict[tuple[str, int], Array] = {}
    for i in range(nc):
        fields["flush_next", i] = geo["flush_next"][..., i]
        fields["flush_prev", i] = geo["flush_prev"][..., i]
        fields["link_start", i] = geo["extent"][..., i]
        fields["link_end", i] = length[i] - geo["extent"][..., i]
    with np.errstate(invalid="ignore"):
        holds = {key: f >= -slack for key, f in fields.items()}
    out: list[dict[str, Any]] = []

    def add(kind: str, contact: int | None, z: Array) -> None:
        xy = _zero_lines(t1, t2, z)
        if xy.shape[0]:
            out.append({"kind": kind, "contact": contact, "xy": pack(xy, "<f4")})

    add("fold", None, fold_field(np.asarray(sm.det_wn, dtype=np.float64)))
    for kind in LIMIT_KINDS[1:-1]:
        for i in range(nc):
            others = np.ones((n1, n2), dtype=bool)
            for key, h in holds.items():
                if key != (kind, i):
                    others &= h
            f = fields[kind, i]
            add(kind, i, np.where(others & np.isfinite(f), f, np.nan))
    admissible = (sm.label != INFEASIBLE) & np.isfinite(sm.det_wn)
    with np.errstate(invalid="ignore"):
        scaled = sm.frictionless_normal_forces * np.abs(sm.det_wn)[..., None]
    for i in range(nc):
        add("stability", i, np.where(admissible, scaled[..., i], np.nan))
    return out


def _zoom(
    maps: MapSet,
    ii: NDArray[np.int64],
    jj: NDArray[np.int64],
    valid: NDArray[np.bool_],
    points: Array,
) -> dict[str, Any]:
    """The first view of a sheet's map: the bounding box of its valid page cells and of
    ``points`` (its paths' waypoints, degrees), :data:`ZOOM_PAD` around it, inside the
    window (the whole window where there is nothing to show)."""
    t1, t2 = maps.theta1_deg[ii], maps.theta2_deg[jj]
    window = ([float(t1[0]), float(t1[-1])], [float(t2[0]), float(t2[-1])])
    vi, vj = np.nonzero(valid)
    xs = np.concatenate([t1[vi], points[:, 0]]) if points.size else t1[vi]
    ys = np.concatenate([t2[vj], points[:, 1]]) if points.size else t2[vj]
    if xs.size == 0:
        return {"x": window[0], "y": window[1], "whole": True}
    step = max(float(np.max(np.diff(t1), initial=0.0)), float(np.max(np.diff(t2), initial=0.0)))
    lo = np.array([xs.min(), ys.min()])
    hi = np.array([xs.max(), ys.max()])
    pad = max(ZOOM_PAD * float((hi - lo).max()), 2.0 * step)
    box = []
    for k, (w0, w1) in enumerate(window):
        a, b = max(w0, float(lo[k] - pad)), min(w1, float(hi[k] + pad))
        box.append([a, b] if b > a else [w0, w1])
    whole = box[0] == window[0] and box[1] == window[1]
    return {"x": box[0], "y": box[1], "whole": whole}


_FIELDS: Final = (
    "pose",
    "mu_max",
    "velocity_margin_deg",
    "normal_forces",
    "tangential_forces",
    "joint_torques",
)


@dataclass(frozen=True)
class _SheetPart:
    """One sheet's part of the document, and what it adds to the drawing's view."""

    doc: dict[str, Any]
    n_valid: int
    shown: tuple[Array, Array, Array, Array]


def _sheet_part(
    scene: Scene,
    maps: MapSet,
    sheet: Sheet,
    ii: NDArray[np.int64],
    jj: NDArray[np.int64],
    specs: list[dict[str, Any]],
    points: Array,
) -> _SheetPart:
    """The page-grid cells of one sheet: labels, the values of the cells with a pose, the
    colour ranges over the valid cells, the direction-dependent data
    (:func:`directional_part`), the limit curves (:func:`limit_curves`), the first view
    (``points``: the sheet's path waypoints, degrees) and (theta, pose, c_n, c_t) of the
    shown cells."""
    sub = _sub(maps.sheets[sheet], ii, jj)
    label = sub["label"].reshape(-1)
    has_pose = np.all(np.isfinite(sub["pose"]), axis=-1).reshape(-1)
    valid = (label == VALID).reshape(-1)
    values: dict[str, str | None] = {}
    flat: dict[str, NDArray[Any]] = {}
    for name in _FIELDS:
        arr = sub[name].reshape(ii.size * jj.size, -1)
        flat[name] = arr
        if name == "tangential_forces" and maps.mu == 0.0:
            values[name] = None  # identically zero without friction
        else:
            values[name] = pack(arr[has_pose], "<f4")
    ranges: dict[str, Any] = {}
    for s in specs:
        if "field" not in s:  # the categorical maps: labels, contact modes
            continue
        col = flat[s["field"]][:, 0 if s["index"] is None else s["index"]]
        vals = col[valid & np.isfinite(col)]
        ranges[s["key"]] = _colour_range(vals, signed=s["signed"], zero_floor=s["zero_floor"])
    t1, t2 = maps.theta1_deg[ii], maps.theta2_deg[jj]
    theta_grid = np.stack(np.meshgrid(t1, t2, indexing="ij"), axis=-1).reshape(-1, 2)
    shown = valid if valid.any() else has_pose
    n_valid = int(valid.sum())
    doc = {
        "label": pack(label, "u1"),
        "has_pose": pack(has_pose, "u1"),
        "n_pose": int(has_pose.sum()),
        "n_valid": n_valid,
        "values": values,
        "ranges": ranges,
        "zoom": _zoom(maps, ii, jj, valid.reshape(ii.size, jj.size), points),
        "directional": directional_part(scene, maps, sheet, ii, jj),
        "curves": limit_curves(scene, maps, sheet),
    }
    cells = (
        theta_grid[shown],
        flat["pose"][shown],
        flat["normal_forces"][shown],
        np.nan_to_num(flat["tangential_forces"][shown]),
    )
    return _SheetPart(doc, n_valid, cells)


def _initial(
    maps: MapSet,
    sheet: Sheet,
    first_path_sheet: str | None,
    ii: NDArray[np.int64],
    jj: NDArray[np.int64],
) -> dict[str, Any]:
    """The configuration drawn first: the first path's start (if on the shown sheet), else
    the valid cell of the shown sheet nearest the centroid of its valid cells (grid
    index), else the cell with a pose nearest theirs, else the middle cell."""
    if first_path_sheet is not None and first_path_sheet == sheet:
        return {"path": 0, "waypoint": 0}
    sm = maps.sheets[sheet]
    cand = np.argwhere(sm.label[np.ix_(ii, jj)] == VALID)
    if cand.size == 0:
        cand = np.argwhere(np.all(np.isfinite(sm.pose[np.ix_(ii, jj)]), -1))
    if cand.size == 0:
        ci, cj = ii.size // 2, jj.size // 2
    else:
        centre = cand.mean(axis=0)
        ci, cj = (int(v) for v in cand[np.argmin(((cand - centre) ** 2).sum(axis=1))])
    return {"sheet": str(sheet), "i": ci, "j": cj}


def _path_points(entries: list[dict[str, Any]], sheet: str) -> Array:
    """The waypoints (degrees) of the paths' parts on ``sheet``."""
    pts: list[Any] = []
    for e in entries:
        if e.get("kind") == "intercell":
            for seg in e["segments"]:
                if seg["sheet"] == sheet:
                    pts.extend(e["theta_deg"][seg["start"] : seg["end"] + 1])
        elif e["sheet"] == sheet:
            pts.extend(e["theta_deg"])
    return np.asarray(pts, dtype=np.float64).reshape(-1, 2)


def _controls(scene: Scene, maps: MapSet) -> dict[str, Any]:
    """What the page's mu and direction controls start from and need: the maps' friction
    (scale ``mu``, per contact, the ratio the page keeps), the external wrench, the rolling
    tolerance, the slider's top, and whether the page can recompute at all."""
    friction = as_friction(maps.friction, scene.n_contacts)
    return {
        "available": scene.n_contacts == 3,
        "mu": float(maps.mu),
        "friction": _nums(maps.friction),
        "ratio": _nums(friction.ratio),
        "equal_friction": friction.equal,
        "joint_velocity": _nums(maps.joint_velocity),
        "g_ext": _nums(external_wrench(scene)),
        "rolling_tol": ROLLING_TOL,
        "mu_slider_max": float(max(1.0, 2.0 * maps.mu)),
        "percentiles": {
            "robust": list(ROBUST_PERCENTILES),
            "top": BOUNDED_TOP_PERCENTILE,
            "log_floor": LOG_FLOOR_PERCENTILE,
        },
        "ring": DIRECTION_RING,
    }


def _grid(
    maps: MapSet, ii: NDArray[np.int64], jj: NDArray[np.int64], cap: int | None
) -> dict[str, Any]:
    n1, n2 = maps.shape
    return {
        "map": [int(n1), int(n2)],
        "page": [int(ii.size), int(jj.size)],
        "cap": None if cap is None else int(cap),
        "capped": bool(ii.size < n1 or jj.size < n2),
        "stride": [
            int(np.max(np.diff(ii))) if ii.size > 1 else 1,
            int(np.max(np.diff(jj))) if jj.size > 1 else 1,
        ],
        "theta1_deg": _nums(maps.theta1_deg[ii]),
        "theta2_deg": _nums(maps.theta2_deg[jj]),
    }


def _nearest_indices(
    axis: Array, at: Array, name: str, what: str = "mode map"
) -> NDArray[np.int64]:
    """The index of the point of ``axis`` (increasing) nearest each of ``at``; every one
    of ``at`` must lie within half a step of the axis (``what`` names the axis' owner)."""
    half = 0.5 * float(np.max(np.diff(axis))) if axis.size > 1 else 0.0
    tol = half + 1e-9 * max(1.0, float(np.max(np.abs(axis))))
    if at.size and (at[0] < axis[0] - tol or at[-1] > axis[-1] + tol):
        raise ConfigurationError(
            f"the {what}'s {name} window ({axis[0]:g} .. {axis[-1]:g} deg) does not cover "
            f"the maps' ({at[0]:g} .. {at[-1]:g} deg)"
        )
    hi = np.clip(np.searchsorted(axis, at), 1, max(axis.size - 1, 1))
    lo = hi - 1
    if axis.size == 1:
        return np.zeros(at.size, dtype=np.int64)
    pick_hi = np.abs(axis[hi] - at) < np.abs(at - axis[lo])
    return np.where(pick_hi, hi, lo).astype(np.int64)


def _mode_meaning(code: str, links: Sequence[str]) -> str:
    """A mode's code in words, contact by contact: "1 finger1 slides along -t, ..."."""
    return ", ".join(
        f"{k + 1} {link} {MODE_LETTER_MEANINGS[c]}"
        for k, (c, link) in enumerate(zip(code, links, strict=True))
    )


def _fmt_friction(friction: Array) -> str:
    if friction.size and bool(np.all(friction == friction[0])):
        return f"{float(friction[0]):g}"
    return "(" + ", ".join(f"{float(v):g}" for v in friction) + ")"


def _above_mu_max(mode_map: ModeMap, maps: MapSet, sub_maps: dict[str, Any]) -> dict[str, Any]:
    """Per sheet, the fraction of the valid page cells where the mode map's friction is
    above mu_max (where the all-sliding mode the maps assume has ended), or None when
    the two cannot be compared (friction differing between contacts, or another joint
    velocity than the maps')."""
    f = np.asarray(mode_map.friction, dtype=np.float64)
    same_w = np.allclose(mode_map.joint_velocity, maps.joint_velocity, rtol=0.0, atol=1e-9)
    if not (f.size and bool(np.all(f == f[0])) and same_w):
        return {str(sh): None for sh in SHEETS}
    out: dict[str, Any] = {}
    for sh in SHEETS:
        valid, mu_max = sub_maps[str(sh)]
        n = int(valid.sum())
        out[str(sh)] = None if n == 0 else float(np.sum(valid & (mu_max < f[0])) / n)
    return out


def mode_map_part(
    scene: Scene,
    maps: MapSet,
    mode_map: ModeMap,
    ii: NDArray[np.int64],
    jj: NDArray[np.int64],
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The contact-mode layer on the page grid (points ``ii``, ``jj`` of ``maps``' grid):
    the document's ``"mode_map"`` and its entry of the map selector.

    The mode map may be on another grid than the maps: each page cell takes the value of
    the nearest mode-map point (a categorical map is never interpolated); on the maps'
    own grid these are exactly the page's points.

    Raises
    ------
    ConfigurationError
        If the mode map is of another scene (contacts, fingers) or does not cover the
        maps' window.
    """
    links = tuple(c.link for c in scene.contacts)
    fingers = tuple(f.name for f in scene.fingers)
    if (
        mode_map.n_contacts != scene.n_contacts
        or (mode_map.contact_links and mode_map.contact_links != links)
        or (mode_map.finger_names and mode_map.finger_names != fingers)
    ):
        raise ConfigurationError(
            f"the mode map of scene {mode_map.scene_name!r} (contacts on "
            f"{', '.join(mode_map.contact_links) or mode_map.n_contacts}) does not belong to "
            f"scene {scene.name!r} (contacts on {', '.join(links)})"
        )
    nc = mode_map.n_contacts
    mi = _nearest_indices(
        np.asarray(mode_map.theta1_deg, dtype=np.float64), maps.theta1_deg[ii], "theta1"
    )
    mj = _nearest_indices(
        np.asarray(mode_map.theta2_deg, dtype=np.float64), maps.theta2_deg[jj], "theta2"
    )
    sel = np.ix_(mi, mj)
    # the colours: modes by their number of points over both sheets of the mode map, as
    # in modes.png, so that the page and the figure colour a mode alike
    both = np.concatenate([mode_map.sheets[str(sh)].mode.ravel() for sh in SHEETS])
    values, counts = np.unique(both[both >= 0], return_counts=True)
    order = [int(v) for v in values[np.argsort(-counts, kind="stable")]]
    shown, rest = order[:MAX_MODE_COLOURS], order[MAX_MODE_COLOURS:]
    page = {str(sh): np.asarray(mode_map.sheets[str(sh)].mode)[sel] for sh in SHEETS}
    masks = {str(sh): np.asarray(mode_map.sheets[str(sh)].mask)[sel] for sh in SHEETS}

    def count(vals: Sequence[int]) -> dict[str, int]:
        return {sh: int(np.isin(page[sh], vals).sum()) for sh in page}

    categories: list[dict[str, Any]] = []
    for k, v in enumerate(shown):
        code = mode_code(v, nc)
        categories.append(
            {
                "values": [v],
                "code": code,
                "colour": MODE_COLOURS[k],
                "meaning": _mode_meaning(code, links),
                "counts": count([v]),
            }
        )
    if rest:
        categories.append(
            {
                "values": rest,
                "code": "other",
                "colour": OTHER_MODES_COLOUR,
                "meaning": "one of the rarer modes " + ", ".join(mode_code(v, nc) for v in rest),
                "counts": count(rest),
            }
        )
    for v, colour, meaning in (
        (AMBIGUOUS, AMBIGUOUS_COLOUR, "several consistent modes"),
        (
            JAM,
            JAM_COLOUR,
            "no consistent mode: the rigid grasp cannot move this way, or is not held",
        ),
        (NO_POSE, NO_POSE_COLOUR, "no pose on this sheet"),
    ):
        categories.append(
            {
                "values": [v],
                "code": mode_label(v, nc),
                "colour": colour,
                "meaning": meaning,
                "counts": count([v]),
            }
        )
    # the consistent modes of each ambiguous cell, as an index into a list of code lists
    sets: dict[int, int] = {}
    sheets: dict[str, Any] = {}
    for sh, m in page.items():
        cells = np.flatnonzero(m.reshape(-1) == AMBIGUOUS)
        flat_masks = masks[sh].reshape(-1)[cells]
        idx = [sets.setdefault(int(b), len(sets)) for b in flat_masks.tolist()]
        sheets[sh] = {
            "mode": pack(m.reshape(-1), "<i1"),
            "ambiguous_cells": pack(cells, "<u4"),
            "ambiguous_set": pack(np.asarray(idx, dtype=np.int64), "<u2"),
        }
    ambiguous_sets = [[mode_code(b, nc) for b in range(4**nc) if (mask >> b) & 1] for mask in sets]
    valid_mu = {
        str(sh): (
            maps.sheets[sh].label[np.ix_(ii, jj)] == VALID,
            maps.sheets[sh].mu_max[np.ix_(ii, jj)],
        )
        for sh in SHEETS
    }
    above = _above_mu_max(mode_map, maps, valid_mu)
    friction = np.asarray(mode_map.friction, dtype=np.float64)
    w = np.asarray(mode_map.joint_velocity, dtype=np.float64)
    mu_text = _fmt_friction(friction)
    fractions = [a for a in above.values() if a is not None]
    beyond = bool(fractions) and max(fractions) >= 0.5
    title = f"contact modes at mu = {mu_text}" + (", beyond mu_max" if beyond else "")
    doc = {
        "title": title,
        "friction": _nums(friction),
        "friction_text": mu_text,
        "joint_velocity": _nums(w),
        "contact_links": list(links),
        "letter_order": LETTERS,  # letter k of a code is (index >> 2 k) & 3 of this
        "letters": dict(MODE_LETTER_MEANINGS),
        "explanation": (
            f"letters per contact, in contact order ({', '.join(links)}): "
            + ", ".join(f"{c} {t}" for c, t in MODE_LETTER_MEANINGS.items())
        ),
        "above_mu_max": above,
        "grid": {
            "map": [int(np.size(mode_map.theta1_deg)), int(np.size(mode_map.theta2_deg))],
            "same_as_maps": bool(
                np.array_equal(mode_map.theta1_deg, maps.theta1_deg)
                and np.array_equal(mode_map.theta2_deg, maps.theta2_deg)
            ),
        },
        "categories": categories,
        "ambiguous_sets": ambiguous_sets,
        "sheets": sheets,
    }
    spec = {"key": MODE_MAP_KEY, "title": title, "short": "mode", "unit": "", "categorical": True}
    return doc, spec


# ----------------------------------------------------------------------------
# contact formations and inter-cell plans
# ----------------------------------------------------------------------------


def formation_colour_map(
    scene: Scene,
    atlas: CellAtlas | None,
    plans: Sequence[InterCellPlan] = (),
) -> dict[tuple[int, ...], str]:
    """The colour of each formation (0-based vertices -> colour): the atlas' colours
    (:func:`~dexplan.plotting.cells.formation_colours`, as in the atlas figure) if there
    is an atlas, else the scene's own formation first and then the plans' formations in
    the order they appear; formations of the plans the atlas has no colour for get the
    next colours."""
    out: dict[tuple[int, ...], str] = {}
    if atlas is not None:
        for k, colour in formation_colours(atlas).items():
            out[atlas.formations[k].vertices] = colour
    else:
        out[formation_of(scene).vertices] = FORMATION_COLOURS[0]
    for plan in plans:
        for seg in plan.segments:
            if seg.formation.vertices not in out:
                out[seg.formation.vertices] = FORMATION_COLOURS[len(out) % len(FORMATION_COLOURS)]
    return out


def _check_atlas(scene: Scene, atlas: CellAtlas) -> None:
    own = formation_of(scene)
    first = atlas.formations[0] if atlas.formations else None
    if (
        first is None
        or first.vertices != own.vertices
        or first.links != own.links
        or atlas.scene.object.n_vertices != scene.object.n_vertices
    ):
        got = "no formations" if first is None else f"formation {first.label} on {first.links}"
        raise ConfigurationError(
            f"the cell atlas of scene {atlas.scene.name!r} ({got}) does not belong to scene "
            f"{scene.name!r} (formation {own.label} on {', '.join(own.links)})"
        )


def _flush_pieces(points: Array, keep: NDArray[np.bool_], step: float) -> list[Any]:
    """Runs of consecutive kept points (ordered along their curve), split where two
    neighbours are more than three grid steps apart (another branch of the curve)."""
    out: list[Any] = []
    run: list[int] = []
    for k in range(points.shape[0]):
        if not keep[k]:
            if run:
                out.append(_nums(points[run]))
            run = []
            continue
        if run and float(np.hypot(*(points[k] - points[run[-1]]))) > 3.0 * step:
            out.append(_nums(points[run]))
            run = []
        run.append(k)
    if run:
        out.append(_nums(points[run]))
    return out


def formations_part(
    scene: Scene,
    maps: MapSet,
    atlas: CellAtlas,
    ii: NDArray[np.int64],
    jj: NDArray[np.int64],
    colours: dict[tuple[int, ...], str] | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The formations layer on the page grid (points ``ii``, ``jj`` of ``maps``' grid):
    the document's ``"formations"`` and its entry of the map selector.

    Every formation with valid cells gets its colour; a page cell takes the value of the
    nearest atlas point (never interpolated) and is coloured by the first formation valid
    there (the scene's own first, then in atlas order); hovering names all of them. The
    valid points of each transition are drawn as curves.

    Raises
    ------
    ConfigurationError
        If the atlas is of another scene (its first formation is not the scene's
        contacts) or does not cover the maps' window.
    """
    _check_atlas(scene, atlas)
    if colours is None:
        colours = formation_colour_map(scene, atlas)
    t1a = np.asarray(atlas.theta1_deg, dtype=np.float64)
    t2a = np.asarray(atlas.theta2_deg, dtype=np.float64)
    mi = _nearest_indices(t1a, maps.theta1_deg[ii], "theta1", "cell atlas")
    mj = _nearest_indices(t2a, maps.theta2_deg[jj], "theta2", "cell atlas")
    sel = np.ix_(mi, mj)
    live = [k for k, r in enumerate(atlas.regions) if r.any_valid]
    masks = {
        str(sh): [np.asarray(atlas.regions[k].valid[str(sh)])[sel].reshape(-1) for k in live]
        for sh in SHEETS
    }
    sheets: dict[str, Any] = {}
    tops: dict[str, NDArray[np.uint8]] = {}
    for sh, ms in masks.items():
        top = np.full(ii.size * jj.size, NO_FORMATION, dtype=np.uint8)
        for n in range(len(ms) - 1, -1, -1):  # the first valid formation wins
            top[ms[n]] = n
        tops[sh] = top
        sheets[sh] = {
            "top": pack(top, "u1"),
            "valid": [
                pack(np.packbits(m, bitorder="little"), "u1") if m.any() else None for m in ms
            ],
            "n_any": int((top != NO_FORMATION).sum()),
        }
    entries = []
    for n, k in enumerate(live):
        f, r = atlas.formations[k], atlas.regions[k]
        entries.append(
            {
                "index": k,
                "label": f.label,
                "vertices": list(f.vertices),
                "contacts": f.to_list(),
                "description": f.description,
                "colour": colours.get(f.vertices, FORMATION_COLOURS[n % len(FORMATION_COLOURS)]),
                "own": k == 0,
                "counts": {sh: int(ms[n].sum()) for sh, ms in masks.items()},
                "shown": {sh: int((tops[sh] == n).sum()) for sh in masks},
                "atlas_counts": {str(sh): r.valid_cells(str(sh)) for sh in SHEETS},
                "components": {str(sh): int(r.components[str(sh)]) for sh in SHEETS},
            }
        )
    step = float(max(np.diff(t1a).max(initial=0.0), np.diff(t2a).max(initial=0.0)))
    transitions = []
    for t in atlas.transitions:
        if not t.valid.any():
            continue
        src, tgt = atlas.formations[t.source], atlas.formations[t.target]
        pieces: dict[str, list[Any]] = {}
        for sh in SHEETS:
            o = sh.ordinal
            # the points are ordered along the curve per source sheet
            on = [_flush_pieces(t.points, t.valid & (t.source_sheet == o), step)]
            on.append(
                _flush_pieces(
                    t.points, t.valid & (t.source_sheet != o) & (t.target_sheet == o), step
                )
            )
            pieces[str(sh)] = [p for group in on for p in group]
        transitions.append(
            {
                "source": int(t.source),
                "target": int(t.target),
                "from": src.label,
                "to": tgt.label,
                "link": t.link,
                "contact": int(t.contact),
                "edge": [int(t.edge[0]), int(t.edge[1])],
                "text": f"{src.label} \u2192 {tgt.label}: vertex {t.edge[0] + 1} \u2194 "
                f"{t.edge[1] + 1} on {t.link} (edge {t.edge[0] + 1}-{t.edge[1] + 1} flush)",
                "n_valid": int(t.valid.sum()),
                "valid_length_deg": float(t.valid_length_deg),
                "pieces": pieces,
            }
        )
    own = formation_of(scene)
    title = "contact formations: valid cells, transitions"
    doc = {
        "title": title,
        "own": own.label,
        "own_valid": bool(atlas.regions[0].any_valid),
        "n_formations": len(atlas.formations),
        "n_curves": len(atlas.transitions),
        "grid": {
            "map": [int(t1a.size), int(t2a.size)],
            "same_as_maps": bool(
                np.array_equal(t1a, maps.theta1_deg) and np.array_equal(t2a, maps.theta2_deg)
            ),
        },
        "no_formation": NO_FORMATION,
        "transition_colour": TRANSITION_COLOUR,
        "formations": entries,
        "sheets": sheets,
        "transitions": transitions,
    }
    spec = {
        "key": FORMATIONS_KEY,
        "title": title,
        "short": "formation",
        "unit": "",
        "categorical": True,
    }
    return doc, spec


def intercell_entry(
    plan: InterCellPlan,
    colours: dict[tuple[int, ...], str] | None = None,
    *,
    label: str | None = None,
) -> dict[str, Any]:
    """An inter-cell plan in the page's format: :func:`path_entry` of its whole
    trajectory with its segments (formation, sheet, waypoint range, colour), its
    transitions (waypoint, contact, edge) and each waypoint's formation and segment."""
    chain = [s.formation.label for s in plan.segments]
    if label is None:
        label = f"{path_label(plan.path, short=True)}, " + " \u2192 ".join(chain)
    entry = path_entry(plan.path, label=label)
    entry["sheet"] = str(plan.segments[0].plan.sheet)
    entry["kind"] = "intercell"
    entry["formation_labels"] = list(plan.formation_labels)
    entry["segment"] = [int(i) for i in plan.segment_index]
    segments = []
    start = 0
    for n, seg in enumerate(plan.segments):
        end = start + seg.plan.n_waypoints - 1
        colour = (colours or {}).get(seg.formation.vertices)
        segments.append(
            {
                "formation": seg.formation.label,
                "vertices": list(seg.formation.vertices),
                "contacts": seg.formation.to_list(),
                "description": seg.formation.description,
                "sheet": str(seg.plan.sheet),
                "start": start,
                "end": end,
                "length_deg": float(seg.plan.length_deg),
                "colour": colour or FORMATION_COLOURS[n % len(FORMATION_COLOURS)],
            }
        )
        start = end
    entry["segments"] = segments
    entry["transitions"] = [
        {
            "waypoint": segments[i]["end"],
            "contact": int(t.contact),
            "link": t.link,
            "edge": [int(t.edge[0]), int(t.edge[1])],
            "from": t.source.label,
            "to": t.target.label,
            "text": f"rolling onto vertex {t.edge[1] + 1} on {t.link}",
        }
        for i, t in enumerate(plan.transitions)
    ]
    return entry


def explorer_data(
    scene: Scene,
    maps: MapSet,
    paths: Sequence[Plan] = (),
    *,
    page_grid: int | None = PAGE_GRID,
    sheet: str | None = None,
    map_key: str = "label",
    mode_map: ModeMap | None = None,
    atlas: CellAtlas | None = None,
    intercell: Sequence[InterCellPlan] = (),
) -> dict[str, Any]:
    """The JSON document the explorer page reads (see the module docstring for its format).

    Parameters
    ----------
    scene : Scene
        The scene of ``maps``.
    maps : MapSet
        Maps of every quantity on both sheets.
    paths : sequence of Plan
        Planned paths to draw (any sheets).
    page_grid : int, optional
        Page resolution: at most this many points per axis (every k-th map point);
        None (the default): the maps' own grid.
    sheet : {"+", "-"}, optional
        Sheet shown first (default: the first path's, else the one with more valid cells).
    map_key : str
        Map shown first (a ``key`` of the document's ``"maps"``; default the labels).
    mode_map : ModeMap, optional
        A contact-mode map of the scene (any grid covering the maps' window): the page
        gets one more map, ``"contact_mode"``, coloured by mode (:func:`mode_map_part`).
    atlas : CellAtlas, optional
        The scene's cell atlas (:func:`~dexplan.formations.cell_atlas`, any grid covering
        the maps' window): the page gets one more map, ``"formations"``, each formation's
        valid cells in its colour with the transitions drawn (:func:`formations_part`).
    intercell : sequence of InterCellPlan
        Inter-cell plans of the scene, drawn after ``paths`` (:func:`intercell_entry`):
        their segments coloured by formation, the hand in each waypoint's formation.

    Returns
    -------
    dict
        JSON-ready (no NaN or infinity).

    Raises
    ------
    ConfigurationError
        If the maps or the mode map are not of this scene, ``page_grid`` < 2, or
        ``sheet``/``map_key`` is unknown.
    """
    _check_consistent(scene, maps)
    n1, n2 = maps.shape
    cap = None if page_grid is None else int(page_grid)
    ii, jj = page_indices(n1, cap), page_indices(n2, cap)
    specs = _map_specs(maps)
    modes_doc: dict[str, Any] | None = None
    if mode_map is not None:
        modes_doc, mode_spec = mode_map_part(scene, maps, mode_map, ii, jj)
        specs.insert(1, mode_spec)
    colours = formation_colour_map(scene, atlas, intercell)
    formations_doc: dict[str, Any] | None = None
    if atlas is not None:
        formations_doc, formations_spec = formations_part(scene, maps, atlas, ii, jj, colours)
        specs.insert(1, formations_spec)
    if map_key not in [s["key"] for s in specs]:
        raise ConfigurationError(
            f"map must be one of {', '.join(s['key'] for s in specs)}, got {map_key!r}"
        )
    entries = [path_entry(p) for p in paths] + [intercell_entry(p, colours) for p in intercell]
    points = {sh: _path_points(entries, str(sh)) for sh in SHEETS}
    parts = {sh: _sheet_part(scene, maps, sh, ii, jj, specs, points[sh]) for sh in SHEETS}
    first_sheet = entries[0]["sheet"] if entries else None
    if sheet is None:
        sheet = first_sheet if entries else max(SHEETS, key=lambda s: parts[s].n_valid)
    sh0 = check_sheet(sheet)
    shown = _configurations(scene, [part.shown for part in parts.values()], paths, intercell)
    xr, yr, size, force_per_unit = _view(scene, shown, (maps.theta1_deg[ii], maps.theta2_deg[jj]))
    return {
        "version": DATA_VERSION,
        "scene": scene.name,
        "mu": float(maps.mu),
        "joint_velocity": _nums(maps.joint_velocity),
        "grid": _grid(maps, ii, jj, cap),
        "label_names": {str(k): v for k, v in LABEL_NAMES.items()},
        "label_colours": {str(k): v for k, v in LABEL_COLOURS.items()},
        "label_colourscale": _label_colourscale(),
        "colourscales": {
            "sequential": _colourscale("viridis"),
            "diverging": _colourscale("RdBu_r"),
        },
        "not_valid_colour": NOT_VALID_COLOUR,
        "no_pose_colour": NO_POSE_COLOUR,
        "unbounded_colour": UNBOUNDED_COLOUR,
        "not_positive_colour": NOT_POSITIVE_COLOUR,
        "curve_colours": list(CURVE_COLOURS),
        "controls": _controls(scene, maps),
        "maps": specs,
        "initial_map": map_key,
        "initial_sheet": str(sh0),
        "initial": _initial(maps, sh0, first_sheet, ii, jj),
        "sheets": {str(sh): part.doc for sh, part in parts.items()},
        "geometry": _scene_geometry(scene),
        "view": {"x": xr, "y": yr, "size": size},
        "force_scale": {
            "force_per_unit": force_per_unit,
            "arrow_cap": ARROW_CAP_FRACTION * size,
        },
        "colours": dict(HAND_COLOURS),
        "path_colours": list(PATH_COLOURS),
        "path_strokes": list(PATH_STROKES),
        "paths": entries,
        "mode_map": modes_doc,
        "formations": formations_doc,
    }
