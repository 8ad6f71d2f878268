"""The explorer: one self-contained, offline HTML page with the maps, the hand and the plans.

:func:`explorer_html` turns a :class:`~dexplan.maps.MapSet` (and optionally planned
:class:`~dexplan.planning.Plan` objects) into a single HTML file that embeds
plotly.js and all of its data, so that it opens from disk with no network at all.
The page shows

- the label map and every quantity map (mu_max, velocity margin, the normal force of
  each contact, the torque of each finger) of one sheet, with a sheet switch, and
  optionally a contact-mode map (:class:`~dexplan.maps.modes.ModeMap`: a colour per
  mode, jams and ambiguous cells, the valid region outlined);
- a drawing of the hand and the object (palm, fingers, the polygon with numbered
  vertices, contact force arrows scaled by magnitude, the weight);
- the planned paths on the map, with a slider and a play button that move the hand
  along them;
- optionally the contact formations (:class:`~dexplan.formations.CellAtlas`): each
  formation's valid cells in its own colour, the edge-flush transitions between them,
  and inter-cell plans (:class:`~dexplan.planning.InterCellPlan`) with their segments
  coloured by formation; along such a plan the hand drawing puts the contacts at each
  waypoint's formation, and at a transition both vertices of the flush edge touch.

Hovering a map cell shows its values; clicking a cell draws the hand there. The page's
grid is the maps' own grid unless ``page_grid`` caps it (every k-th point of the map
set's grid, so every value on the page is a map value; the page then says so); the
per-cell arrays are packed (:func:`~dexplan.plotting.explorer.data.pack`), which keeps
the default scene's 401 x 401 page at about 11 MB, plotly.js's 4.8 MB included. The
page's header names the scene, both grids and mu.

The page's controls recompute, without a new page, what the data allow: the colour
scale (linear or log), the friction scale mu and the direction of joint motion (mu_max,
the margin, the forces and the torques on the valid cells and just around them, from
:func:`~dexplan.plotting.explorer.data.directional_part`), and toggles for the xi_i = 0
(rolling) curves on the mu_max and margin maps and the limit curves
(:func:`~dexplan.plotting.explorer.data.limit_curves`) on the label map. What they cannot
change (the contact-mode layer, the values of the cells away from the valid region, the
planned paths) the page says.

The page is three files of this package, read with :mod:`importlib.resources`:
``page.html`` (the markup, with ``@@NAME@@`` slots), ``style.css`` and ``app.js`` (plain
JavaScript on plotly.js). Its data is the JSON document of :func:`explorer_data`
(:mod:`.data` describes its format), embedded in a
``<script type="application/json" id="dexplan-data">`` element.

Examples
--------
>>> from dexplan.model import default_scene
>>> from dexplan.maps import compute_maps
>>> scene = default_scene()
>>> doc = explorer_data(scene, compute_maps(scene, grid=21))
>>> doc["grid"]["page"], doc["grid"]["capped"], sorted(doc["sheets"])
([21, 21], False, ['+', '-'])
>>> "@@APP@@" in page_template()
True
"""

from __future__ import annotations

import html
import json
import re
from collections.abc import Sequence
from functools import cache
from importlib.resources import files
from pathlib import Path
from typing import Any

from dexplan._io import write_text_atomic
from dexplan.errors import ConfigurationError
from dexplan.formations import CellAtlas
from dexplan.maps import MapSet
from dexplan.maps.modes import ModeMap
from dexplan.model import Scene
from dexplan.planning import InterCellPlan, Plan
from dexplan.plotting.explorer.data import (
    ARROW_CAP_FRACTION,
    ARROW_VIEW_PERCENTILE,
    BOUNDED_TOP_PERCENTILE,
    DATA_VERSION,
    DIRECTION_RING,
    FORCE_ARROW_FRACTION,
    FORCE_PERCENTILE,
    FORMATIONS_KEY,
    HAND_COLOURS,
    LIMIT_KINDS,
    MODE_LETTER_MEANINGS,
    MODE_MAP_KEY,
    NO_FORMATION,
    NOT_POSITIVE_COLOUR,
    OTHER_MODES_COLOUR,
    PACKED_PREFIX,
    PAGE_GRID,
    PATH_COLOURS,
    PATH_STROKES,
    ROBUST_PERCENTILES,
    TRANSITION_COLOUR,
    UNBOUNDED_COLOUR,
    VIEW_PAD,
    ZOOM_PAD,
    directional_part,
    explorer_data,
    formation_colour_map,
    formations_part,
    intercell_entry,
    limit_curves,
    mode_map_part,
    pack,
    page_indices,
    path_entry,
    unpack,
)

__all__ = [
    "ARROW_CAP_FRACTION",
    "ARROW_VIEW_PERCENTILE",
    "BOUNDED_TOP_PERCENTILE",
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
    "explorer_html",
    "formation_colour_map",
    "formations_part",
    "intercell_entry",
    "limit_curves",
    "mode_map_part",
    "pack",
    "page_indices",
    "page_template",
    "path_entry",
    "unpack",
    "write_explorer",
]


@cache
def _resource(name: str) -> str:
    """A file of the page (``page.html``, ``style.css``, ``app.js``) as text."""
    return files(__name__).joinpath(name).read_text(encoding="utf-8")


def page_template() -> str:
    """The page's markup with its slots: ``@@DOC_TITLE@@``, ``@@TITLE@@``, ``@@HEADER@@``,
    ``@@CSS@@``, ``@@PLOTLY@@``, ``@@DATA@@`` and ``@@APP@@``."""
    return _resource("page.html")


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
    """The line under the page's heading: scene, grids, mu, joint velocity, counts, and
    the contact-mode map's friction and joint velocity."""
    g = doc["grid"]
    n1, n2 = g["map"]
    p1, p2 = g["page"]
    t1, t2 = g["theta1_deg"], g["theta2_deg"]
    if (p1, p2) == (n1, n2):
        grid = f"grid {n1} &times; {n2} (the maps' grid)"
    else:
        grid = (
            f"<b>page grid {p1} &times; {p2}</b> (every {g['stride'][0]}"
            f"{'' if g['stride'][0] == g['stride'][1] else ' / ' + str(g['stride'][1])}"
            f" points of the {n1} &times; {n2} map grid: capped at {g['cap']} points per "
            f"axis by page_grid / --page-grid)"
        )
    w = doc["joint_velocity"]
    npaths = len(doc["paths"])
    valid = ", ".join(f"sheet {s}: {d['n_valid']}" for s, d in doc["sheets"].items())
    return (
        f"scene <b>{html.escape(repr(doc['scene']))}</b> &middot; {grid} &middot; "
        f"&theta;1 {t1[0]:g}&ndash;{t1[-1]:g}&deg;, &theta;2 {t2[0]:g}&ndash;{t2[-1]:g}&deg; "
        f"&middot; maps at <b>mu = {doc['mu']:g}</b> (forces and torques), joint velocity "
        f"({w[0]:.3g}, {w[1]:.3g}) &middot; valid cells on the page: {valid}"
        + (f" &middot; {npaths} planned path{'s' if npaths != 1 else ''}" if npaths else "")
        + _mode_header(doc.get("mode_map"))
        + _formations_header(doc.get("formations"))
    )


def _formations_header(fd: dict[str, Any] | None) -> str:
    if fd is None:
        return ""
    n, nt = len(fd["formations"]), len(fd["transitions"])
    g = fd["grid"]["map"]
    return (
        f" &middot; <b>{n} of {fd['n_formations']} contact formations</b> valid somewhere, "
        f"{nt} of {fd['n_curves']} edge-flush curves valid somewhere (atlas grid {g[0]} "
        f"&times; {g[1]})"
    )


def _mode_header(mm: dict[str, Any] | None) -> str:
    if mm is None:
        return ""
    w = mm["joint_velocity"]
    return (
        f" &middot; contact modes at <b>mu = {html.escape(mm['friction_text'])}</b>, joint "
        f"velocity ({w[0]:.3g}, {w[1]:.3g})"
    )


#: A placeholder of the page template (page.html).
_MARKER = re.compile(r"(@@[A-Z_]+@@)")


def explorer_html(
    scene: Scene,
    maps: MapSet,
    paths: Sequence[Plan] = (),
    *,
    page_grid: int | None = PAGE_GRID,
    sheet: str | None = None,
    map_key: str = "label",
    title: str | None = None,
    mode_map: ModeMap | None = None,
    atlas: CellAtlas | None = None,
    intercell: Sequence[InterCellPlan] = (),
) -> str:
    """The explorer page as HTML text: plotly.js, the data and the app, all inline.

    Parameters are those of :func:`explorer_data` (``mode_map``: a contact-mode map shown
    as one more map; ``atlas``: the formations layer; ``intercell``: inter-cell plans);
    ``title`` is the page's heading (default: "dexplan explorer").

    Returns
    -------
    str

    Raises
    ------
    ConfigurationError
        As :func:`explorer_data`, and if plotly is not installed.
    """
    doc = explorer_data(
        scene,
        maps,
        paths,
        page_grid=page_grid,
        sheet=sheet,
        map_key=map_key,
        mode_map=mode_map,
        atlas=atlas,
        intercell=intercell,
    )
    plotly_js = _plotly_js()
    head = html.escape(title if title is not None else "dexplan explorer")
    values = {
        "@@TITLE@@": head,
        "@@DOC_TITLE@@": html.escape(f"{title or 'dexplan explorer'}: {scene.name}"),
        "@@HEADER@@": _header(doc),
        "@@CSS@@": _resource("style.css"),
        "@@PLOTLY@@": plotly_js,
        "@@DATA@@": _script_json(doc),
        "@@APP@@": _resource("app.js"),
    }
    # the template is cut at its markers first, so that no value (a scene or finger name
    # that happens to read "@@DATA@@", plotly.js, the data) is ever scanned for one
    parts = _MARKER.split(page_template())
    return "".join(values[p] if k % 2 else p for k, p in enumerate(parts))


def write_explorer(
    path: str | Path,
    scene: Scene,
    maps: MapSet,
    paths: Sequence[Plan] = (),
    *,
    page_grid: int | None = PAGE_GRID,
    sheet: str | None = None,
    map_key: str = "label",
    title: str | None = None,
    mode_map: ModeMap | None = None,
    atlas: CellAtlas | None = None,
    intercell: Sequence[InterCellPlan] = (),
) -> Path:
    """Write the explorer page (:func:`explorer_html`) to ``path`` atomically.

    Returns
    -------
    pathlib.Path
        ``path`` as a Path.
    """
    text = explorer_html(
        scene,
        maps,
        paths,
        page_grid=page_grid,
        sheet=sheet,
        map_key=map_key,
        title=title,
        mode_map=mode_map,
        atlas=atlas,
        intercell=intercell,
    )
    dest = Path(path)
    write_text_atomic(dest, text)
    return dest
