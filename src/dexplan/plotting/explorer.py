"""The explorer: one self-contained, offline HTML page with the maps, the hand and the plans.

:func:`explorer_html` turns a :class:`~dexplan.maps.MapSet` (and optionally planned
:class:`~dexplan.planning.Path` objects) into a single HTML file that embeds
plotly.js and all of its data, so that it opens from disk with no network at all.
The page shows

- the label map and every quantity map (mu_max, velocity margin, the normal force of
  each contact, the torque of each finger) of one sheet, with a sheet switch;
- a drawing of the hand and the object (palm, fingers, the polygon with numbered
  vertices, contact force arrows scaled by magnitude, the weight);
- the planned paths on the map, with a slider and a play button that move the hand
  along them.

Hovering a map cell shows its values; clicking a cell draws the hand there. The maps
are shown on a page grid of at most :data:`PAGE_GRID` points per axis (every k-th
point of the map set's grid, so every value on the page is an exact map value),
which keeps the file at a few MB; the page's header names the scene, both grids and mu.

Data format
-----------
The page's data is the JSON document :func:`explorer_data` returns, embedded in a
``<script type="application/json" id="dexplan-data">`` element. Per-cell arrays are
base64-encoded little-endian binary (``uint8`` labels, ``float32`` values, in
row-major ``[i, j]`` order: element ``i * n2 + j`` is at ``(theta1_deg[i],
theta2_deg[j])``); the float arrays hold only the cells that have a pose (``has_pose``),
in that order. Paths are a list of ``{"objective", "label", "sheet", "theta_deg",
"pose", "normal_forces", "tangential_forces", "mu_max", "velocity_margin_deg",
"joint_torques", ...}`` with one row per waypoint (``null`` for an unbounded mu_max);
anything that produces these fields can be drawn.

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
import html
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np
from matplotlib import colormaps
from numpy.typing import NDArray

from dexplan._io import write_text_atomic
from dexplan.errors import ConfigurationError
from dexplan.mechanics import SHEETS, check_sheet, contact_frames, contact_points
from dexplan.maps import MapSet, SheetMaps
from dexplan.mechanics import LABEL_NAMES, VALID
from dexplan.planning import Plan
from dexplan.plotting._common import LABEL_COLOURS, NOT_VALID_COLOUR, nice_step
from dexplan.model import PALM, Scene

__all__ = [
    "DATA_VERSION",
    "PAGE_GRID",
    "explorer_data",
    "explorer_html",
    "page_indices",
    "path_entry",
    "write_explorer",
]

Array = NDArray[np.float64]

#: Version of the page's data document (bump when its layout changes).
DATA_VERSION: Final = 1

#: Default page resolution (points per axis). 201 x 201 cells on both sheets keep the
#: embedded data at about 3 MB next to plotly.js's 4.8 MB, and are every second point
#: of the default 401-point map grid.
PAGE_GRID: Final = 201

#: Colour range of the quantity maps over the valid region, as in the PNG figures:
#: the 2nd to 98th percentile (forces and torques blow up like 1/det W_n next to the
#: fold), 0 to the 99th for mu_max and the margin, which are bounded below by 0.
ROBUST_PERCENTILES: Final = (2.0, 98.0)
BOUNDED_TOP_PERCENTILE: Final = 99.0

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

#: Colours of the hand drawing (those of :func:`dexplan.plotting.draw_configuration`).
HAND_COLOURS: Final = {
    "hand": "#3a3a3a",
    "object": "#f6dfb0",
    "force": "#d55e00",
    "weight": "#009e73",
    "normal": "#0072b2",
}
#: Path colours on the maps (black and Okabe-Ito colours), each over a wider stroke.
PATH_COLOURS: Final = ("#000000", "#56b4e9", "#f0e442", "#cc79a7", "#009e73", "#e69f00")
#: The stroke under each path colour (white under black, black under the others).
PATH_STROKES: Final = ("#ffffff", "#000000", "#000000", "#000000", "#000000", "#000000")

#: Samples of the matplotlib colour maps passed to plotly (enough for a smooth ramp).
_COLOUR_STOPS: Final = 11


def page_indices(n: int, m: int) -> NDArray[np.int64]:
    """Indices of at most ``m`` points of an ``n``-point axis, evenly spread, both ends kept.

    Examples
    --------
    >>> page_indices(401, 201)[:3].tolist(), int(page_indices(401, 201)[-1])
    ([0, 2, 4], 400)
    >>> page_indices(11, 201).size
    11
    """
    if m < 2:
        raise ConfigurationError(f"page grid must be at least 2 points per axis, got {m!r}")
    if n <= m:
        return np.arange(n, dtype=np.int64)
    return np.unique(np.round(np.linspace(0.0, n - 1.0, m)).astype(np.int64))


def _b64(a: NDArray[Any], dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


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
    """A stepped scale for z = label in [0.5, 4.5]: one flat band per label."""
    out: list[list[Any]] = []
    for code in range(1, 5):
        c = LABEL_COLOURS[code]
        out.append([(code - 1) / 4.0, c])
        out.append([code / 4.0, c])
    return out


def _map_specs(maps: MapSet) -> list[dict[str, Any]]:
    """The page's map selector: key, title, the field and column it reads, unit."""
    specs: list[dict[str, Any]] = [
        {"key": "label", "title": "labels (paper fig. 2)", "short": "label", "unit": ""},
        {
            "key": "mu_max",
            "title": "friction bound mu_max (fig. 4)",
            "short": "mu_max",
            "field": "mu_max",
            "index": None,
            "unit": "",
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
        from dexplan.plotting.plan import path_label

        label = path_label(path)
    summary = path.summary_dict()
    return {
        "objective": path.objective,
        "label": label,
        "sheet": path.sheet,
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
    palm = scene.palm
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
                "vertex": c.vertex,
                "link": c.link,
                "finger": -1 if c.link == PALM else scene.finger_index(c.link),
                "name": f"vertex {c.vertex + 1} on {c.link}",
            }
            for c in scene.contacts
        ],
        "weight": _nums(scene.object.mass * scene.gravity.vector),
    }


def _world_vertices(scene: Scene, pose: Array) -> Array:
    """Object vertices (..., k, 2) for poses (..., 3) with phi in degrees."""
    phi = np.radians(pose[..., 2])[..., None]
    off = scene.object.offsets
    c, s = np.cos(phi), np.sin(phi)
    x = pose[..., 0:1] + c * off[:, 0] - s * off[:, 1]
    y = pose[..., 1:2] + s * off[:, 0] + c * off[:, 1]
    return np.stack([x, y], axis=-1)


def _tips(scene: Scene, theta_deg: Array) -> Array:
    """Finger tips (..., n_joints, 2) for joint angles (..., n_joints) in degrees."""
    t = np.radians(theta_deg)
    joints = np.array([f.joint for f in scene.fingers])
    lengths = np.array([f.length for f in scene.fingers])
    return joints + lengths[:, None] * np.stack([np.cos(t), np.sin(t)], axis=-1)


def _configurations(
    scene: Scene, cells: list[tuple[Array, Array, Array, Array]], paths: Sequence[Plan]
) -> tuple[Array, Array, Array, Array]:
    """Stack (theta_deg, pose, c_n, c_t) of the shown cells and the paths' waypoints."""
    parts = list(cells) + [
        (
            np.asarray(p.theta_deg, dtype=np.float64),
            np.asarray(p.pose, dtype=np.float64),
            np.asarray(p.normal_forces, dtype=np.float64),
            np.asarray(p.tangential_forces, dtype=np.float64),
        )
        for p in paths
    ]
    nc, nj = scene.n_contacts, scene.n_joints
    if not parts:
        return np.zeros((0, nj)), np.zeros((0, 3)), np.zeros((0, nc)), np.zeros((0, nc))
    th, pose, cn, ct = (np.concatenate([q[k] for q in parts]) for k in range(4))
    return th, pose, cn, ct


def _view(
    scene: Scene,
    configs: tuple[Array, Array, Array, Array],
    window: tuple[Array, Array],
) -> tuple[list[float], list[float], float, float]:
    """Fixed x and y ranges of the hand drawing, its size and the force scale (N per
    length unit).

    The ranges cover the hand and the object at every shown configuration (the valid
    cells, or every cell with a pose if none is valid, and the paths' waypoints) and
    nearly all of their force arrows (:data:`ARROW_VIEW_PERCENTILE`), so that the
    drawing does not jump when the configuration changes.
    """
    th, pose, cn, ct = configs
    palm = scene.palm
    pts = [palm.start[None], palm.end[None], np.array([f.joint for f in scene.fingers])]
    if th.shape[0]:
        pts.append(_tips(scene, th).reshape(-1, 2))
        pts.append(_world_vertices(scene, pose).reshape(-1, 2))
    else:  # nothing drawable: the fingers at the window's corners
        t1, t2 = window
        corners = np.array([[a, b] for a in (t1[0], t1[-1]) for b in (t2[0], t2[-1])])
        pts.append(_tips(scene, corners).reshape(-1, 2))
    allp = np.concatenate(pts)
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    size = float(np.ptp(allp, axis=0).max()) or 1.0

    weight_vec = scene.object.mass * scene.gravity.vector
    weight = float(np.hypot(*weight_vec))
    mags = np.hypot(cn, ct).max(axis=-1) if th.shape[0] else np.zeros(0)
    mags = mags[np.isfinite(mags)]
    typical = max(weight, float(np.percentile(mags, FORCE_PERCENTILE)) if mags.size else 0.0)
    force_per_unit = nice_step(typical / (FORCE_ARROW_FRACTION * size)) if typical > 0 else 1.0

    tails = np.zeros((0, 2))
    if th.shape[0]:
        # arrow tails, as the page draws them: ending at the contact, shortened to the cap
        q = np.concatenate([pose[:, :2], np.radians(pose[:, 2:3])], axis=-1)
        cpts = contact_points(scene, q)
        n = contact_frames(scene, np.radians(th)).normal
        t = np.stack([-n[..., 1], n[..., 0]], axis=-1)
        vec = (cn[..., None] * n + ct[..., None] * t) / force_per_unit
        vec = np.concatenate(
            [vec, np.broadcast_to(weight_vec / force_per_unit, (len(th), 1, 2))], 1
        )
        heads = np.concatenate([cpts, pose[:, None, :2]], axis=1)
        length = np.hypot(vec[..., 0], vec[..., 1])[..., None]
        cap = ARROW_CAP_FRACTION * size
        with np.errstate(invalid="ignore", divide="ignore"):
            vec = np.where(length > cap, vec * cap / length, vec)
        tails = (heads - vec).reshape(-1, 2)
        tails = tails[np.all(np.isfinite(tails), axis=1)]
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    if tails.size:
        lo = np.minimum(lo, np.percentile(tails, 100.0 - ARROW_VIEW_PERCENTILE, axis=0))
        hi = np.maximum(hi, np.percentile(tails, ARROW_VIEW_PERCENTILE, axis=0))
    pad = VIEW_PAD * float((hi - lo).max())
    xr = [float(lo[0] - pad), float(hi[0] + pad)]
    yr = [float(lo[1] - pad), float(hi[1] + pad)]
    return xr, yr, size, force_per_unit


def explorer_data(
    scene: Scene,
    maps: MapSet,
    paths: Sequence[Plan] = (),
    *,
    page_grid: int = PAGE_GRID,
    sheet: str | None = None,
    map_key: str = "label",
) -> dict[str, Any]:
    """The JSON document the explorer page reads (see the module docstring for its format).

    Parameters
    ----------
    scene : Scene
        The scene of ``maps``.
    maps : MapSet
        Maps of every quantity on both sheets.
    paths : sequence of Path
        Planned paths to draw (any sheets).
    page_grid : int
        Page resolution: at most this many points per axis (every k-th map point).
    sheet : {"+", "-"}, optional
        Sheet shown first (default: the first path's, else the one with more valid cells).
    map_key : str
        Map shown first (a ``key`` of the document's ``"maps"``; default the labels).

    Raises
    ------
    ConfigurationError
        If the maps are not of this scene, ``page_grid`` < 2, or ``sheet``/``map_key``
        is unknown.
    """
    _check_consistent(scene, maps)
    n1, n2 = maps.shape
    ii, jj = page_indices(n1, int(page_grid)), page_indices(n2, int(page_grid))
    t1, t2 = maps.theta1_deg[ii], maps.theta2_deg[jj]
    specs = _map_specs(maps)
    if map_key not in [s["key"] for s in specs]:
        raise ConfigurationError(
            f"map must be one of {', '.join(s['key'] for s in specs)}, got {map_key!r}"
        )
    sheets_doc: dict[str, Any] = {}
    shown_cells: list[tuple[Array, Array, Array, Array]] = []
    n_valid: dict[str, int] = {}
    for sh in SHEETS:
        sub = _sub(maps.sheets[sh], ii, jj)
        label = sub["label"].reshape(-1)
        has_pose = np.all(np.isfinite(sub["pose"]), axis=-1).reshape(-1)
        valid = (label == VALID).reshape(-1)
        n_valid[sh] = int(valid.sum())
        values: dict[str, str | None] = {}
        flat: dict[str, NDArray[Any]] = {}
        for name in (
            "pose",
            "mu_max",
            "velocity_margin_deg",
            "normal_forces",
            "tangential_forces",
            "joint_torques",
        ):
            arr = sub[name].reshape(ii.size * jj.size, -1)
            flat[name] = arr
            if name == "tangential_forces" and maps.mu == 0.0:
                values[name] = None  # identically zero without friction
            else:
                values[name] = _b64(arr[has_pose], "<f4")
        ranges: dict[str, Any] = {}
        for s in specs[1:]:
            col = flat[s["field"]][:, 0 if s["index"] is None else s["index"]]
            vals = col[valid & np.isfinite(col)]
            ranges[s["key"]] = _colour_range(vals, signed=s["signed"], zero_floor=s["zero_floor"])
        theta_grid = np.stack(np.meshgrid(t1, t2, indexing="ij"), axis=-1).reshape(-1, 2)
        shown = valid if valid.any() else has_pose
        shown_cells.append(
            (
                theta_grid[shown],
                flat["pose"][shown],
                flat["normal_forces"][shown],
                np.nan_to_num(flat["tangential_forces"][shown]),
            )
        )
        sheets_doc[sh] = {
            "label": _b64(label, "u1"),
            "has_pose": _b64(has_pose, "u1"),
            "n_pose": int(has_pose.sum()),
            "n_valid": n_valid[sh],
            "values": values,
            "ranges": ranges,
        }
    if sheet is None:
        sheet = paths[0].sheet if paths else max(SHEETS, key=lambda s: n_valid[s])
    sh0 = check_sheet(sheet)

    configs = _configurations(scene, shown_cells, paths)
    xr, yr, size, force_per_unit = _view(scene, configs, (t1, t2))

    # the configuration drawn first: the first path's start (if on the shown sheet), else
    # the valid cell of the shown sheet nearest the centroid of its valid cells (grid index)
    initial: dict[str, Any]
    if paths and paths[0].sheet == sh0:
        initial = {"path": 0, "waypoint": 0}
    else:
        lab = maps.sheets[sh0].label[np.ix_(ii, jj)]
        cand = np.argwhere(lab == VALID)
        if cand.size == 0:
            cand = np.argwhere(np.all(np.isfinite(maps.sheets[sh0].pose[np.ix_(ii, jj)]), -1))
        if cand.size == 0:
            ci, cj = ii.size // 2, jj.size // 2
        else:
            centre = cand.mean(axis=0)
            ci, cj = (int(v) for v in cand[np.argmin(((cand - centre) ** 2).sum(axis=1))])
        initial = {"sheet": sh0, "i": ci, "j": cj}

    w = maps.joint_velocity
    return {
        "version": DATA_VERSION,
        "scene": scene.name,
        "mu": float(maps.mu),
        "joint_velocity": _nums(w),
        "grid": {
            "map": [int(n1), int(n2)],
            "page": [int(ii.size), int(jj.size)],
            "stride": [
                int(np.max(np.diff(ii))) if ii.size > 1 else 1,
                int(np.max(np.diff(jj))) if jj.size > 1 else 1,
            ],
            "theta1_deg": _nums(t1),
            "theta2_deg": _nums(t2),
        },
        "label_names": {str(k): v for k, v in LABEL_NAMES.items()},
        "label_colours": {str(k): v for k, v in LABEL_COLOURS.items()},
        "label_colourscale": _label_colourscale(),
        "colourscales": {
            "sequential": _colourscale("viridis"),
            "diverging": _colourscale("RdBu_r"),
        },
        "not_valid_colour": NOT_VALID_COLOUR,
        "maps": [{k: v for k, v in s.items() if k not in ("zero_floor", "signed")} for s in specs],
        "initial_map": map_key,
        "initial_sheet": sh0,
        "initial": initial,
        "sheets": sheets_doc,
        "geometry": _scene_geometry(scene),
        "view": {"x": xr, "y": yr, "size": size},
        "force_scale": {
            "force_per_unit": force_per_unit,
            "arrow_cap": ARROW_CAP_FRACTION * size,
        },
        "colours": dict(HAND_COLOURS),
        "path_colours": list(PATH_COLOURS),
        "path_strokes": list(PATH_STROKES),
        "paths": [path_entry(p) for p in paths],
    }


def _plotly_js() -> str:
    try:
        from plotly.offline import get_plotlyjs
    except ImportError:
        raise ConfigurationError(
            "the explorer page needs plotly, which is not installed: "
            "install it with pip install 'dexplan[explore]' (or pip install plotly)"
        ) from None
    return str(get_plotlyjs())


def _script_json(doc: Any) -> str:
    """JSON safe inside a <script> element (no '</' can close it early)."""
    text = json.dumps(doc, separators=(",", ":"), allow_nan=False)
    return text.replace("</", "<\\/").replace("<!--", "<\\!--")


def _header(doc: dict[str, Any]) -> str:
    g = doc["grid"]
    n1, n2 = g["map"]
    p1, p2 = g["page"]
    t1, t2 = g["theta1_deg"], g["theta2_deg"]
    if (p1, p2) == (n1, n2):
        grid = f"grid {n1} &times; {n2}"
    else:
        grid = (
            f"page grid {p1} &times; {p2} (every {g['stride'][0]}"
            f"{'' if g['stride'][0] == g['stride'][1] else ' / ' + str(g['stride'][1])}"
            f" points of the {n1} &times; {n2} map grid)"
        )
    w = doc["joint_velocity"]
    npaths = len(doc["paths"])
    valid = ", ".join(f"sheet {s}: {d['n_valid']}" for s, d in doc["sheets"].items())
    return (
        f"scene <b>{html.escape(repr(doc['scene']))}</b> &middot; {grid} &middot; "
        f"&theta;1 {t1[0]:g}&ndash;{t1[-1]:g}&deg;, &theta;2 {t2[0]:g}&ndash;{t2[-1]:g}&deg; "
        f"&middot; <b>mu = {doc['mu']:g}</b> (forces and torques) &middot; joint velocity "
        f"({w[0]:.3g}, {w[1]:.3g}) &middot; valid cells on the page: {valid}"
        + (f" &middot; {npaths} planned path{'s' if npaths != 1 else ''}" if npaths else "")
    )


def explorer_html(
    scene: Scene,
    maps: MapSet,
    paths: Sequence[Plan] = (),
    *,
    page_grid: int = PAGE_GRID,
    sheet: str | None = None,
    map_key: str = "label",
    title: str | None = None,
) -> str:
    """The explorer page as HTML text: plotly.js, the data and the app, all inline.

    Parameters are those of :func:`explorer_data`; ``title`` is the page's heading
    (default: "dexplan explorer").

    Raises
    ------
    ConfigurationError
        As :func:`explorer_data`, and if plotly is not installed.
    """
    doc = explorer_data(scene, maps, paths, page_grid=page_grid, sheet=sheet, map_key=map_key)
    plotly_js = _plotly_js()
    head = html.escape(title if title is not None else "dexplan explorer")
    page = _PAGE
    for key, value in (
        ("@@TITLE@@", head),
        ("@@DOC_TITLE@@", html.escape(f"{title or 'dexplan explorer'}: {scene.name}")),
        ("@@HEADER@@", _header(doc)),
        ("@@CSS@@", _CSS),
    ):
        page = page.replace(key, value)
    # the large parts last, so that no replacement scans them
    before, rest = page.split("@@PLOTLY@@")
    middle, after = rest.split("@@DATA@@")
    mid2, end = after.split("@@APP@@")
    return "".join([before, plotly_js, middle, _script_json(doc), mid2, _APP_JS, end])


def write_explorer(
    path: str | Path,
    scene: Scene,
    maps: MapSet,
    paths: Sequence[Plan] = (),
    *,
    page_grid: int = PAGE_GRID,
    sheet: str | None = None,
    map_key: str = "label",
    title: str | None = None,
) -> Path:
    """Write the explorer page (:func:`explorer_html`) to ``path`` atomically; return it."""
    text = explorer_html(
        scene, maps, paths, page_grid=page_grid, sheet=sheet, map_key=map_key, title=title
    )
    dest = Path(path)
    write_text_atomic(dest, text)
    return dest


# ----------------------------------------------------------------------------
# the page: markup, style and the app (plain JavaScript on plotly.js)
# ----------------------------------------------------------------------------

_PAGE: Final = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>@@DOC_TITLE@@</title>
<style>@@CSS@@</style>
<script>@@PLOTLY@@</script>
</head>
<body>
<header>
<h1>@@TITLE@@</h1>
<p id="info">@@HEADER@@</p>
</header>
<div id="controls">
  <label>Map <select id="map-select" aria-label="map shown"></select></label>
  <span class="group" role="group" aria-label="sheet">Sheet
    <button type="button" class="sheet" data-sheet="+">+</button><button
      type="button" class="sheet" data-sheet="-">&minus;</button></span>
  <span id="path-controls" hidden>
    <label>Path <select id="path-select" aria-label="path"></select></label>
    <button type="button" id="play">&#9654; Play</button>
    <input type="range" id="path-slider" min="0" max="0" value="0" step="1"
      aria-label="waypoint along the path">
    <span id="path-pos"></span>
  </span>
</div>
<main>
  <div class="panel map"><div id="map" class="plot"></div></div>
  <div class="panel hand"><div id="hand" class="plot"></div></div>
  <div class="panel side">
    <table id="readout">
      <thead><tr><th></th><th>drawn</th><th>at the cursor</th></tr></thead>
      <tbody></tbody>
    </table>
    <p class="help">Hover over a map for the values there; click a cell to draw the hand and
    the object at it (cells without a pose draw the fingers only). Drag to zoom, double-click
    to reset. The slider and Play move the hand along the selected path; a click on a path
    jumps there. Quantity maps are coloured over the valid region only (grey: not valid);
    force arrows are the forces on the object, ending at the contacts, to the scale in the
    drawing's title; dashed arrows are shortened.</p>
  </div>
</main>
<script type="application/json" id="dexplan-data">@@DATA@@</script>
<script>@@APP@@</script>
</body>
</html>
"""

_CSS: Final = """
*, *::before, *::after { box-sizing: border-box; }
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif;
  margin: 0; color: #222; background: #fafafa; }
header { padding: 8px 16px 4px; background: #fff; border-bottom: 1px solid #ddd; }
h1 { font-size: 20px; margin: 0 0 4px; }
#info { margin: 0; font-size: 13.5px; color: #333; }
#controls { display: flex; flex-wrap: wrap; gap: 10px 18px; align-items: center;
  padding: 8px 16px; font-size: 14px; background: #fff; border-bottom: 1px solid #ddd; }
#controls select, #controls button { font-size: 14px; }
.group button.sheet { min-width: 2.4em; margin-left: 4px; padding: 2px 8px; cursor: pointer;
  border: 1px solid #888; background: #f2f2f2; border-radius: 3px; }
.group button.sheet[aria-pressed="true"] { background: #333; color: #fff; border-color: #333; }
#path-controls { display: inline-flex; gap: 10px; align-items: center; }
#path-controls[hidden] { display: none; }
#path-slider { width: 260px; }
#path-pos { font-variant-numeric: tabular-nums; min-width: 11em; }
main { display: flex; flex-wrap: wrap; gap: 10px; padding: 10px 16px; align-items: flex-start; }
.panel { background: #fff; border: 1px solid #ddd; border-radius: 4px; overflow: hidden; }
.panel.map { flex: 1 1 560px; min-width: 480px; }
.panel.hand { flex: 1 1 520px; min-width: 440px; }
.plot { width: 100%; height: 590px; }
.side { flex: 0 0 400px; padding: 8px 10px; font-size: 13px; }
#readout { border-collapse: collapse; width: 100%; font-variant-numeric: tabular-nums;
  table-layout: fixed; overflow-wrap: anywhere; }
#readout th:first-child { width: 46%; }
#readout th, #readout td { text-align: left; padding: 2px 6px; border-bottom: 1px solid #eee;
  vertical-align: top; }
#readout th { font-weight: 600; white-space: nowrap; }
#readout td:first-child { color: #555; }
.help { color: #555; line-height: 1.35; }
"""

_APP_JS: Final = r"""
(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("dexplan-data").textContent);
  const T1 = D.grid.theta1_deg, T2 = D.grid.theta2_deg;
  const N1 = T1.length, N2 = T2.length;
  const G = D.geometry, NC = G.contacts.length, NJ = G.fingers.length;
  const mapDiv = document.getElementById("map");
  const handDiv = document.getElementById("hand");
  const CONFIG = { responsive: true, displaylogo: false, showLink: false, showSendToCloud: false };
  const DEG = Math.PI / 180;

  // ---- data -------------------------------------------------------------------------
  function bytes(s) {
    const bin = atob(s), out = new Uint8Array(bin.length);
    for (let k = 0; k < bin.length; k++) out[k] = bin.charCodeAt(k);
    return out;
  }
  function floats(s) {  // little-endian float32 (every browser platform is little-endian)
    const b = bytes(s);
    return new Float32Array(b.buffer, b.byteOffset, b.byteLength / 4);
  }
  const SHEETS = {};
  for (const name of Object.keys(D.sheets)) {
    const src = D.sheets[name];
    const label = bytes(src.label), hasPose = bytes(src.has_pose);
    const slot = new Int32Array(label.length).fill(-1);
    let m = 0;
    for (let c = 0; c < label.length; c++) if (hasPose[c]) slot[c] = m++;
    const v = {};
    for (const key of Object.keys(src.values)) {
      v[key] = src.values[key] === null ? null : floats(src.values[key]);
    }
    SHEETS[name] = { label: label, slot: slot, v: v, ranges: src.ranges, z: {}, text: {} };
  }
  const MAPS = {};
  for (const m of D.maps) MAPS[m.key] = m;

  function trimZeros(m) {
    return m.indexOf(".") < 0 ? m : m.replace(/0+$/, "").replace(/\.$/, "");
  }
  function fmt(x, digits) {
    if (x === null || x === undefined || Number.isNaN(x)) return "\u2013";
    if (x === Infinity) return "unbounded";
    if (x === -Infinity) return "-inf";
    const s = Number(x).toPrecision(digits || 4), e = s.indexOf("e");
    return e < 0 ? trimZeros(s) : trimZeros(s.slice(0, e)) + s.slice(e);
  }

  // One configuration: {source, sheet, theta, label, pose|null, cn, ct, mu_max, margin, tau}
  function cellState(sheet, i, j) {
    const S = SHEETS[sheet], c = i * N2 + j, p = S.slot[c];
    const st = { source: "cell", sheet: sheet, i: i, j: j, theta: [T1[i], T2[j]],
      label: S.label[c], pose: null, cn: [], ct: [], mu_max: NaN, margin: NaN, tau: [] };
    if (p < 0) return st;
    const v = S.v;
    st.pose = [v.pose[3 * p], v.pose[3 * p + 1], v.pose[3 * p + 2]];
    for (let k = 0; k < NC; k++) {
      st.cn.push(v.normal_forces[NC * p + k]);
      st.ct.push(v.tangential_forces === null ? 0 : v.tangential_forces[NC * p + k]);
    }
    for (let k = 0; k < NJ; k++) st.tau.push(v.joint_torques[NJ * p + k]);
    st.mu_max = v.mu_max[p];
    st.margin = v.velocity_margin_deg[p];
    return st;
  }
  function nullInf(x) { return x === null ? Infinity : x; }
  function pathState(pi, k) {
    const P = D.paths[pi];
    return { source: "path", path: pi, waypoint: k, sheet: P.sheet, theta: P.theta_deg[k],
      label: 4, pose: P.pose[k], cn: P.normal_forces[k], ct: P.tangential_forces[k],
      mu_max: nullInf(P.mu_max[k]), margin: P.velocity_margin_deg[k], tau: P.joint_torques[k] };
  }
  function cellValue(sheet, key, c) {
    const S = SHEETS[sheet], m = MAPS[key];
    if (key === "label") return S.label[c];
    const p = S.slot[c];
    if (p < 0) return NaN;
    const arr = S.v[m.field];
    const width = m.index === null ? 1 : (m.field === "joint_torques" ? NJ : NC);
    return arr[width * p + (m.index === null ? 0 : m.index)];
  }

  // ---- geometry (drawing only: the mechanics come precomputed) ------------------------
  function J(a) { return [-a[1], a[0]]; }
  function geometry(st) {
    const th = st.theta.map(function (t) { return t * DEG; });
    const dirs = th.map(function (t) { return [Math.cos(t), Math.sin(t)]; });
    const tips = G.fingers.map(function (f, j) {
      return [f.joint[0] + f.length * dirs[j][0], f.joint[1] + f.length * dirs[j][1]];
    });
    const out = { dirs: dirs, tips: tips, world: null, com: null, contacts: [], normals: [] };
    if (st.pose === null) return out;
    const c = Math.cos(st.pose[2] * DEG), s = Math.sin(st.pose[2] * DEG);
    out.com = [st.pose[0], st.pose[1]];
    out.world = G.object_offsets.map(function (o) {
      return [st.pose[0] + c * o[0] - s * o[1], st.pose[1] + s * o[0] + c * o[1]];
    });
    const pu = [G.palm.end[0] - G.palm.start[0], G.palm.end[1] - G.palm.start[1]];
    const pl = Math.hypot(pu[0], pu[1]);
    for (const ct of G.contacts) {
      let n;
      if (ct.finger < 0) {
        n = J([pu[0] / pl, pu[1] / pl]).map(function (x) { return G.palm.side * x; });
      } else {
        n = J(dirs[ct.finger]).map(function (x) { return G.fingers[ct.finger].side * x; });
      }
      out.contacts.push(out.world[ct.vertex]);
      out.normals.push(n);
    }
    return out;
  }

  // ---- the hand drawing ---------------------------------------------------------------
  const SCALE = 1 / D.force_scale.force_per_unit;   // length per unit force
  const SIZE = D.view.size;
  // an arrow is a trace (so that the plot area clips it): a line and an arrow head
  // turned along it, ending at ``head``; arrows longer than the cap are shortened, dotted
  function forceArrow(head, f, colour, text) {
    let fx = SCALE * f[0], fy = SCALE * f[1];
    const len = Math.hypot(fx, fy);
    if (!(len > 1e-9 * SIZE)) return [];
    let capped = false;
    if (len > D.force_scale.arrow_cap) {
      fx *= D.force_scale.arrow_cap / len; fy *= D.force_scale.arrow_cap / len; capped = true;
    }
    const mag = Math.hypot(f[0], f[1]);
    return [{ x: [head[0] - fx, head[0]],
      y: [head[1] - fy, head[1]], mode: "lines+markers", showlegend: false,
      line: { color: colour, width: 3, dash: capped ? "dot" : "solid" },
      opacity: 1, marker: { symbol: "arrow", size: [0, 15], angleref: "previous", standoff: 7,
        color: colour, opacity: 1, line: { width: 0 } },
      hovertemplate: text + ": |f| = " + fmt(mag) + " N" + (capped ? " (arrow shortened)" : "") +
        "<extra></extra>", name: text }];
  }
  function labelName(code) { return code + " " + D.label_names[String(code)]; }
  function stateTitle(st) {
    const th = "\u03b8 = (" + st.theta[0].toFixed(2) + ", " + st.theta[1].toFixed(2) + ")\u00b0";
    if (st.source === "path") {
      const P = D.paths[st.path];
      return th + ", sheet " + st.sheet + ": " + P.objective + " path, waypoint " +
        (st.waypoint + 1) + " of " + P.n_waypoints;
    }
    if (st.pose === null) return th + ": no pose on sheet " + st.sheet;
    return th + ", sheet " + st.sheet + ": label " + labelName(st.label);
  }
  // finger labels: away from the other finger's, but never out of the drawing
  function tipAnchor(g, j, meanTip) {
    let a = NJ > 1 ? (g.tips[j][0] < meanTip ? "right" : "left") :
      (g.dirs[j][0] > 0.35 ? "left" : (g.dirs[j][0] < -0.35 ? "right" : "center"));
    const x0 = D.view.x[0], x1 = D.view.x[1], edge = 0.2 * (x1 - x0);
    if (a === "right" && g.tips[j][0] - x0 < edge) a = "left";
    if (a === "left" && x1 - g.tips[j][0] < edge) a = "right";
    return a;
  }
  // forces and torques are those of the 3S mode at mu: not physical where mu > mu_max
  function frictionWarning(st) {
    const mu = st.source === "path" ? D.paths[st.path].mu : D.mu;
    if (!(mu > 0 && st.pose !== null && st.mu_max < mu)) return "";
    return "<br><span style='font-size:12px;color:#b00000'>mu = " + fmt(mu) + " > mu_max = " +
      fmt(st.mu_max, 3) + " here: forces beyond the friction bound</span>";
  }
  function drawHand(st) {
    const g = geometry(st), C = D.colours, traces = [], ann = [];
    const palm = G.palm;
    traces.push({ x: [palm.start[0], palm.end[0]], y: [palm.start[1], palm.end[1]], mode: "lines",
      line: { color: C.hand, width: 9 }, name: "palm", hoverinfo: "name", showlegend: false });
    const meanTip = g.tips.reduce(function (a, p) { return a + p[0]; }, 0) / NJ;
    G.fingers.forEach(function (f, j) {
      traces.push({ x: [f.joint[0], g.tips[j][0]], y: [f.joint[1], g.tips[j][1]], mode: "lines",
        line: { color: C.hand, width: 6 }, name: f.name, showlegend: false,
        hovertemplate: f.name + ": \u03b8" + (j + 1) + " = " + st.theta[j].toFixed(2) +
          "\u00b0<extra></extra>" });
      ann.push({ x: g.tips[j][0], y: g.tips[j][1], text: f.name + "<br>\u03b8" + (j + 1) + " = " +
        st.theta[j].toFixed(1) + "\u00b0", showarrow: false, font: { size: 12 },
        xanchor: tipAnchor(g, j, meanTip),
        yanchor: g.dirs[j][1] > 0.35 ? "bottom" : (g.dirs[j][1] < -0.35 ? "top" : "middle") });
    });
    traces.push({ x: G.fingers.map(function (f) { return f.joint[0]; }),
      y: G.fingers.map(function (f) { return f.joint[1]; }), mode: "markers",
      marker: { size: 12, color: "white", line: { color: C.hand, width: 2.5 } },
      name: "joints", hoverinfo: "name", showlegend: false });
    {  // the palm's name near its start, on its back (away from the object)
      const pu = [palm.end[0] - palm.start[0], palm.end[1] - palm.start[1]];
      const pl = Math.hypot(pu[0], pu[1]), back = [palm.side * pu[1] / pl, -palm.side * pu[0] / pl];
      ann.push({ x: palm.start[0] + 0.15 * pu[0] + 0.1 * SIZE * back[0],
        y: palm.start[1] + 0.15 * pu[1] + 0.1 * SIZE * back[1], text: "palm", showarrow: false,
        font: { size: 12 } });
    }
    if (g.world !== null) {
      const xs = g.world.map(function (p) { return p[0]; });
      const ys = g.world.map(function (p) { return p[1]; });
      traces.push({ x: xs.concat([xs[0]]), y: ys.concat([ys[0]]), mode: "lines", fill: "toself",
        fillcolor: C.object, line: { color: "black", width: 2 }, name: "object",
        hoverinfo: "skip", showlegend: false });
      traces.push({ x: [g.com[0]], y: [g.com[1]], mode: "markers",
        marker: { size: 11, color: "white", symbol: "circle-cross",
          line: { color: "black", width: 2 } },
        name: "centre of mass", showlegend: false,
        hovertemplate: "centre of mass (" + fmt(g.com[0]) + ", " + fmt(g.com[1]) + "), \u03c6 = " +
          fmt(st.pose[2]) + "\u00b0<extra></extra>" });
      const contactText = G.contacts.map(function (ct, k) {
        return "contact " + (k + 1) + ": " + ct.name + "<br>c_n = " + fmt(st.cn[k]) + " N, c_t = " +
          fmt(st.ct[k]) + " N";
      });
      traces.push({ x: g.contacts.map(function (p) { return p[0]; }),
        y: g.contacts.map(function (p) { return p[1]; }), mode: "markers",
        marker: { size: 8, color: "black" }, name: "contacts", showlegend: false,
        text: contactText, hovertemplate: "%{text}<extra></extra>" });
      // vertex numbers: outward from the centre of mass; beside the link at contacts
      const pos = g.world.map(function (p) {
        const d = [p[0] - g.com[0], p[1] - g.com[1]], l = Math.hypot(d[0], d[1]) || 1;
        return [p[0] + 0.06 * SIZE * d[0] / l, p[1] + 0.06 * SIZE * d[1] / l];
      });
      G.contacts.forEach(function (ct, k) {
        const v = g.world[ct.vertex], n = g.normals[k], u = [n[1], -n[0]];
        const f = [st.cn[k] * n[0] - st.ct[k] * n[1], st.cn[k] * n[1] + st.ct[k] * n[0]];
        let along = f[0] * u[0] + f[1] * u[1];
        if (Math.abs(along) <= 1e-9 * (Math.hypot(f[0], f[1]) + 1)) {
          along = (v[0] - g.com[0]) * u[0] + (v[1] - g.com[1]) * u[1];
        }
        const side = along >= 0 ? 1 : -1;
        const d = [0.75 * side * u[0] - 0.65 * n[0], 0.75 * side * u[1] - 0.65 * n[1]];
        const l = Math.hypot(d[0], d[1]);
        pos[ct.vertex] = [v[0] + 0.07 * SIZE * d[0] / l, v[1] + 0.07 * SIZE * d[1] / l];
      });
      pos.forEach(function (p, k) {
        ann.push({ x: p[0], y: p[1], text: "<b>" + (k + 1) + "</b>", showarrow: false,
          font: { size: 13 }, bgcolor: "rgba(255,255,255,0.8)" });
      });
      G.contacts.forEach(function (ct, k) {
        const n = g.normals[k], t = J(n);
        const f = [st.cn[k] * n[0] + st.ct[k] * t[0], st.cn[k] * n[1] + st.ct[k] * t[1]];
        forceArrow(g.contacts[k], f, C.force, "force at contact " + (k + 1)).forEach(function (a) {
          traces.push(a);
        });
      });
      forceArrow(g.com, G.weight, C.weight, "weight").forEach(function (a) { traces.push(a); });
    }
    // legend entries (empty traces) for the arrows
    traces.push({ x: [null], y: [null], mode: "lines", line: { color: C.force, width: 3 },
      name: "contact force on the object", showlegend: g.world !== null });
    traces.push({ x: [null], y: [null], mode: "lines", line: { color: C.weight, width: 3 },
      name: "weight", showlegend: g.world !== null });
    const layout = {
      title: { text: stateTitle(st) + "<br><span style='font-size:12px'>arrows: 1 length unit = " +
        fmt(D.force_scale.force_per_unit) + " N" +
        (st.source === "path" ? ", forces of the path (direction of motion)" : "") +
        "</span>" + frictionWarning(st), font: { size: 14 } },
      margin: { l: 50, r: 20, t: 80, b: 45 },
      xaxis: { range: D.view.x, constrain: "domain", zeroline: false, title: { text: "x" } },
      yaxis: { range: D.view.y, scaleanchor: "x", scaleratio: 1, constrain: "domain",
        zeroline: false, title: { text: "y" } },
      annotations: ann, hovermode: "closest", dragmode: "pan",
      legend: { orientation: "h", x: 0, y: -0.08, font: { size: 12 } },
      plot_bgcolor: "white", uirevision: "hand"
    };
    Plotly.react(handDiv, traces, layout, CONFIG);
    handDiv.dataset.theta = st.theta[0].toFixed(3) + "," + st.theta[1].toFixed(3);
    handDiv.dataset.sheet = st.sheet;
    handDiv.dataset.label = String(st.label);
    handDiv.dataset.source = st.source;
    handDiv.dataset.hasPose = st.pose === null ? "0" : "1";
  }

  // ---- readout ------------------------------------------------------------------------
  const ROWS = [["source", ""], ["\u03b8 (deg)", ""], ["sheet", ""], ["label", ""],
    ["object x", ""], ["object y", ""], ["object \u03c6 (\u00b0)", ""], ["mu_max", ""],
    ["velocity margin (\u00b0)", ""]];
  G.contacts.forEach(function (ct, k) {
    ROWS.push(["c_n," + (k + 1) + " " + ct.name + " (N)", ""]);
  });
  G.contacts.forEach(function (ct, k) { ROWS.push(["c_t," + (k + 1) + " (N)", ""]); });
  G.fingers.forEach(function (f, j) {
    ROWS.push(["\u03c4_" + (j + 1) + " " + f.name + " (N m)", ""]);
  });
  const tbody = document.querySelector("#readout tbody");
  ROWS.forEach(function (r) {
    const tr = document.createElement("tr");
    tr.innerHTML = "<td></td><td></td><td></td>";
    tr.children[0].textContent = r[0];
    tbody.appendChild(tr);
  });
  function readout(st, column) {
    const vals = [
      st.source === "path" ? D.paths[st.path].objective + " path, waypoint " + (st.waypoint + 1) :
        "cell (" + (st.i + 1) + ", " + (st.j + 1) + ")",
      st.theta[0].toFixed(2) + ", " + st.theta[1].toFixed(2), st.sheet, labelName(st.label),
      st.pose === null ? "no pose" : fmt(st.pose[0]), st.pose === null ? "\u2013" : fmt(st.pose[1]),
      st.pose === null ? "\u2013" : fmt(st.pose[2]),
      fmt(st.mu_max), fmt(st.margin)];
    for (let k = 0; k < NC; k++) vals.push(st.pose === null ? "\u2013" : fmt(st.cn[k]));
    for (let k = 0; k < NC; k++) vals.push(st.pose === null ? "\u2013" : fmt(st.ct[k]));
    for (let k = 0; k < NJ; k++) vals.push(st.pose === null ? "\u2013" : fmt(st.tau[k]));
    vals.forEach(function (v, r) { tbody.children[r].children[column].textContent = v; });
  }

  // ---- the map ------------------------------------------------------------------------
  let currentSheet = D.initial_sheet, currentMap = D.initial_map, drawn = null;
  let currentPath = 0, playing = null;

  function zFor(sheet, key) {
    const S = SHEETS[sheet];
    if (S.z[key]) return S.z[key];
    const z = [], text = [], inf = [];
    const m = MAPS[key];
    let anyInf = false;
    for (let j = 0; j < N2; j++) {
      const row = new Array(N1), trow = new Array(N1), irow = new Array(N1);
      for (let i = 0; i < N1; i++) {
        const c = i * N2 + j, lab = S.label[c];
        let t = "label " + labelName(lab);
        if (key === "label") {
          row[i] = lab;
        } else {
          const v = cellValue(sheet, key, c);
          const shown = lab === 4 && Number.isFinite(v);
          row[i] = shown ? v : null;
          irow[i] = lab === 4 && v === Infinity ? 1 : null;
          if (irow[i] !== null) anyInf = true;
          t += "<br>" + m.short + " = " + fmt(v) + (m.unit ? " " + m.unit : "");
        }
        trow[i] = t;
      }
      z.push(row); text.push(trow); inf.push(irow);
    }
    S.z[key] = { z: z, text: text, inf: anyInf ? inf : null };
    return S.z[key];
  }
  function pathTraces() {
    const out = [];
    D.paths.forEach(function (P, pi) {
      if (P.sheet !== currentSheet) return;
      const xs = P.theta_deg.map(function (t) { return t[0]; });
      const ys = P.theta_deg.map(function (t) { return t[1]; });
      const colour = D.path_colours[pi % D.path_colours.length];
      out.push({ x: xs, y: ys, mode: "lines", hoverinfo: "skip", showlegend: false, meta: pi,
        line: { color: D.path_strokes[pi % D.path_strokes.length], width: 6.5 } });
      out.push({ x: xs, y: ys, mode: "lines", line: { color: colour, width: 3 }, name: P.label,
        meta: pi, customdata: P.mu_max.map(function (m, k) {
          return "waypoint " + (k + 1) + " of " + P.n_waypoints + "<br>mu_max along it = " +
            fmt(nullInf(m));
        }),
        hovertemplate: P.objective + " path, %{customdata}<br>\u03b8 = (%{x:.2f}, %{y:.2f})\u00b0" +
          "<extra></extra>" });
      out.push({ x: [xs[0], xs[xs.length - 1]], y: [ys[0], ys[ys.length - 1]],
        mode: "markers+text", marker: { size: [11, 15], symbol: ["circle", "star"],
          color: "white", line: { color: "black", width: 2 } },
        text: ["I", "G"], textposition: ["bottom right", "top left"],
        textfont: { size: 14, color: "black" },
        hoverinfo: "skip", showlegend: false, meta: pi });
    });
    return out;
  }
  function markerShapes() {
    if (drawn === null || drawn.sheet !== currentSheet) return [];
    const base = { type: "circle", xref: "x", yref: "y", xsizemode: "pixel", ysizemode: "pixel",
      xanchor: drawn.theta[0], yanchor: drawn.theta[1] };
    const ring = { x0: -9, x1: 9, y0: -9, y1: 9 };
    return [Object.assign({}, base, ring, { line: { color: "white", width: 5 } }),
      Object.assign({}, base, ring, { line: { color: "black", width: 2.5 } })];
  }
  const HOVER = "\u03b8 = (%{x:.2f}, %{y:.2f})\u00b0<br>%{text}<extra></extra>";
  function renderMap() {
    const S = SHEETS[currentSheet], m = MAPS[currentMap], zz = zFor(currentSheet, currentMap);
    const hm = { type: "heatmap", x: T1, y: T2, z: zz.z, text: zz.text, name: m.short,
      hovertemplate: HOVER, hoverongaps: true };
    if (currentMap === "label") {
      Object.assign(hm, { zmin: 0.5, zmax: 4.5, colorscale: D.label_colourscale,
        colorbar: { tickvals: [1, 2, 3, 4], ticktext: [1, 2, 3, 4].map(labelName),
          title: { text: "label" } } });
    } else {
      const r = S.ranges[currentMap];
      Object.assign(hm, { zmin: r.zmin, zmax: r.zmax, colorscale: D.colourscales[r.colourscale],
        colorbar: { title: { text: m.short + (m.unit ? " (" + m.unit + ")" : "") } } });
    }
    const traces = [hm];
    if (zz.inf !== null) {
      traces.push({ type: "heatmap", x: T1, y: T2, z: zz.inf, text: zz.text, zmin: 0, zmax: 1,
        colorscale: [[0, "white"], [1, "white"]], showscale: false, name: "unbounded",
        hovertemplate: HOVER });
    }
    const layout = {
      title: { text: "sheet " + currentSheet + ": " + m.title, font: { size: 15 } },
      margin: { l: 60, r: 20, t: 50, b: 55 },
      xaxis: { title: { text: "\u03b8\u2081 = " + G.fingers[0].name + " angle (deg)" },
        range: [T1[0], T1[N1 - 1]] },
      yaxis: { title: { text: "\u03b8\u2082 = " + G.fingers[1].name + " angle (deg)" },
        range: [T2[0], T2[N2 - 1]] },
      plot_bgcolor: D.not_valid_colour, shapes: markerShapes(), hovermode: "closest",
      legend: { orientation: "h", x: 0, y: -0.13, font: { size: 12 },
        bgcolor: "rgba(225,225,225,0.9)" },
      uirevision: "map"
    };
    Plotly.react(mapDiv, traces.concat(pathTraces()), layout, CONFIG);
    mapDiv.dataset.sheet = currentSheet;
    mapDiv.dataset.map = currentMap;
    document.querySelectorAll("button.sheet").forEach(function (b) {
      b.setAttribute("aria-pressed", b.dataset.sheet === currentSheet ? "true" : "false");
    });
  }
  function show(st) {
    drawn = st;
    if (st.sheet !== currentSheet) {
      currentSheet = st.sheet;
      renderMap();
    } else {
      Plotly.relayout(mapDiv, { shapes: markerShapes() });
    }
    drawHand(st);
    readout(st, 1);
  }

  // ---- paths --------------------------------------------------------------------------
  const slider = document.getElementById("path-slider");
  const pathSelect = document.getElementById("path-select");
  const playButton = document.getElementById("play");
  const pathPos = document.getElementById("path-pos");
  function setWaypoint(k) {
    const P = D.paths[currentPath];
    k = Math.max(0, Math.min(P.n_waypoints - 1, k));
    slider.value = String(k);
    pathPos.textContent = "waypoint " + (k + 1) + " / " + P.n_waypoints + ", mu_max " +
      fmt(nullInf(P.mu_max[k]), 3);
    show(pathState(currentPath, k));
  }
  function stop() {
    if (playing !== null) { clearInterval(playing); playing = null; }
    playButton.innerHTML = "&#9654; Play";
  }
  function play() {
    const P = D.paths[currentPath];
    if (playing !== null) { stop(); return; }
    if (Number(slider.value) >= P.n_waypoints - 1) setWaypoint(0);
    const dt = Math.max(40, Math.min(250, 6000 / P.n_waypoints));
    playButton.innerHTML = "&#10074;&#10074; Pause";
    playing = setInterval(function () {
      const k = Number(slider.value) + 1;
      setWaypoint(k);
      if (k >= P.n_waypoints - 1) stop();
    }, dt);
  }
  function selectPath(pi) {
    stop();
    currentPath = pi;
    pathSelect.value = String(pi);
    slider.max = String(D.paths[pi].n_waypoints - 1);
    setWaypoint(0);
  }
  if (D.paths.length) {
    document.getElementById("path-controls").hidden = false;
    D.paths.forEach(function (P, pi) {
      const o = document.createElement("option");
      o.value = String(pi);
      o.textContent = P.label + " (sheet " + P.sheet + ")";
      pathSelect.appendChild(o);
    });
    pathSelect.addEventListener("change", function () { selectPath(Number(pathSelect.value)); });
    slider.addEventListener("input", function () { stop(); setWaypoint(Number(slider.value)); });
    playButton.addEventListener("click", play);
  }

  // ---- controls and events ------------------------------------------------------------
  const mapSelect = document.getElementById("map-select");
  D.maps.forEach(function (m) {
    const o = document.createElement("option");
    o.value = m.key; o.textContent = m.title;
    mapSelect.appendChild(o);
  });
  mapSelect.value = currentMap;
  mapSelect.addEventListener("change", function () { currentMap = mapSelect.value; renderMap(); });
  document.querySelectorAll("button.sheet").forEach(function (b) {
    b.addEventListener("click", function () {
      if (b.dataset.sheet === currentSheet) return;
      currentSheet = b.dataset.sheet;
      renderMap();
      if (drawn !== null && drawn.source === "cell") {
        show(cellState(currentSheet, drawn.i, drawn.j));
      }
    });
  });
  function nearest(axis, x) {
    let best = 0;
    for (let k = 1; k < axis.length; k++) {
      if (Math.abs(axis[k] - x) < Math.abs(axis[best] - x)) best = k;
    }
    return best;
  }

  renderMap();
  mapDiv.on("plotly_click", function (ev) {
    if (!ev || !ev.points || !ev.points.length) return;
    const pt = ev.points[0];
    if (pt.data && pt.data.type !== "heatmap" && pt.data.meta !== undefined && pt.data.name) {
      if (currentPath !== pt.data.meta) selectPath(pt.data.meta);
      stop();
      setWaypoint(pt.pointNumber);
      return;
    }
    stop();
    show(cellState(currentSheet, nearest(T1, pt.x), nearest(T2, pt.y)));
  });
  mapDiv.on("plotly_hover", function (ev) {
    if (!ev || !ev.points || !ev.points.length) return;
    const pt = ev.points[0];
    readout(cellState(currentSheet, nearest(T1, pt.x), nearest(T2, pt.y)), 2);
  });

  if (D.paths.length) {  // the slider belongs to the first path until another is chosen
    slider.max = String(D.paths[0].n_waypoints - 1);
    pathPos.textContent = "waypoint \u2013 / " + D.paths[0].n_waypoints;
  }
  if (D.initial.path !== undefined) {
    selectPath(D.initial.path);
  } else {
    show(cellState(D.initial.sheet, D.initial.i, D.initial.j));
  }
  window.dexplanExplorer = {
    data: D, cellState: cellState, pathState: pathState, geometry: geometry,
    show: show, setWaypoint: setWaypoint, selectPath: selectPath,
    drawn: function () { return drawn; }
  };
  document.body.dataset.ready = "1";
})();
"""
