"""Shared pieces of dexplan's figures: colours, grid images, contours, saving.

Everything here uses matplotlib's object-oriented API only (``Figure`` objects,
never ``pyplot``), so figures can be built in any thread and without a GUI
backend, and nothing touches matplotlib's global state.
"""

from __future__ import annotations

import logging
import math
import re
import textwrap
import warnings
from collections.abc import Sequence
from functools import cache
from pathlib import Path
from typing import Any, Final, Protocol

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.contour import ContourSet
from matplotlib.figure import Figure
from matplotlib.text import Text
from numpy.typing import NDArray

from dexplan._io import atomic_path
from dexplan.errors import ConfigurationError
from dexplan.maps import MapSet

__all__ = [
    "CAPTION_GID",
    "FONT_LABEL",
    "FONT_LEGEND",
    "FONT_TEXT",
    "FONT_TITLE",
    "LABEL_COLOURS",
    "LABEL_LEGEND_NAMES",
    "NOT_VALID_COLOUR",
    "NO_POSE_COLOUR",
    "VALID_COLOUR",
    "GridAxes",
    "MissingGlyphWarning",
    "add_caption",
    "angle_axes",
    "caption_text",
    "cell_outline",
    "contour_at",
    "figure_format",
    "grid_extent",
    "message",
    "new_figure",
    "nice_step",
    "save_figure",
    "show_grid",
    "supported_figure_formats",
]

#: Font sizes (points). Nothing smaller than 9 pt is ever drawn.
FONT_TITLE: Final = 12.0
FONT_LABEL: Final = 11.0
FONT_LEGEND: Final = 10.0
FONT_TEXT: Final = 10.0

#: Label colours (paper figure 2), from the Okabe-Ito colour-blind-safe palette:
#: the background classes are pale, "valid" is a saturated vermillion that stands
#: out for every common colour-vision deficiency, "singular" is black like the fold.
LABEL_COLOURS: Final = {
    1: "#e3e3e3",  # infeasible: light grey
    2: "#000000",  # singular: black (in practice only the fold curve)
    3: "#9fd3f2",  # unstable: pale sky blue
    4: "#d55e00",  # valid: vermillion
}
LABEL_LEGEND_NAMES: Final = {1: "1 infeasible", 2: "2 singular", 3: "3 unstable", 4: "4 valid"}

VALID_COLOUR: Final = LABEL_COLOURS[4]
#: Cells with a pose that are not valid, and cells without a pose, in figures that
#: show only the valid region.
NOT_VALID_COLOUR: Final = "#d4d4d4"
NO_POSE_COLOUR: Final = "#ffffff"

Array = NDArray[np.float64]

#: The gid of a figure's caption (:func:`add_caption`), for tests and for figures that
#: extend it.
CAPTION_GID: Final = "caption"
#: Characters per caption line per inch of axes width (10 pt text is about 13 characters
#: an inch): captions wrap to the width of the axes they are under.
CAPTION_CHARS_PER_INCH: Final = 13.0


class GridAxes(Protocol):
    """Anything with the two grid axes of a map (degrees): a
    :class:`~dexplan.maps.MapSet`, a mode map, a map structure."""

    @property
    def theta1_deg(self) -> NDArray[np.float64]: ...

    @property
    def theta2_deg(self) -> NDArray[np.float64]: ...


def new_figure(width: float, height: float) -> Figure:
    """A new figure (inches) with constrained layout, independent of pyplot."""
    fig = Figure(figsize=(width, height), layout="constrained")
    # a little more room between titles, panels and legends than the default 3 pt
    fig.get_layout_engine().set(h_pad=0.07, w_pad=0.07)  # type: ignore[union-attr, call-arg]
    return fig


class MissingGlyphWarning(UserWarning):
    """Some characters of a figure's text (a scene, link or finger name) are in none of
    the installed fonts that matplotlib knows: they are drawn as boxes."""


#: matplotlib's own warning, one per missing character and text drawn.
_GLYPH_WARNING = re.compile(r"Glyph (\d+) \(.*\) missing from font\(s\) (.+)\.$")
_MATHTEXT_GLYPH = re.compile(r"does not have a glyph for .* \[U\+([0-9a-fA-F]+)\]")
#: Characters already named by a MissingGlyphWarning in this process: one note per
#: character, not one per figure.
_REPORTED_GLYPHS: set[str] = set()


def supported_figure_formats() -> tuple[str, ...]:
    """The file formats (suffixes without the dot) that matplotlib's ``savefig`` writes:
    png, pdf, svg, jpg, jpeg, eps, ps, tif, tiff, webp, ..."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(sorted(FigureCanvasBase.get_supported_filetypes()))


def figure_format(path: str | Path, what: str = "figure") -> str:
    """The format a figure file's suffix names (``"png"`` without a suffix).

    Parameters
    ----------
    path : str or Path
    what : str
        What names the file in the message (``"--out"``).

    Raises
    ------
    ConfigurationError
        If matplotlib cannot write that format: one line naming the suffix and the
        supported ones.
    """
    suffix = Path(path).suffix
    fmt = suffix[1:].lower() if suffix else "png"
    supported = supported_figure_formats()
    if fmt not in supported:
        raise ConfigurationError(
            f"{what} {path}: cannot write a figure as {suffix!r}; the suffix must name one "
            f"of the formats {', '.join(supported)}"
        )
    return fmt


@cache
def _font_with_glyphs(chars: str) -> str | None:
    """The family name of an installed font that has every one of ``chars``, if any."""
    from matplotlib import font_manager
    from matplotlib.ft2font import FT2Font

    codes = {ord(c) for c in chars}
    for entry in font_manager.fontManager.ttflist:
        if entry.name.startswith("Last Resort"):  # it has every code point, as a box
            continue
        try:
            charmap = FT2Font(entry.fname).get_charmap()
        except (OSError, RuntimeError, ValueError):
            continue
        if codes <= charmap.keys():
            return str(entry.name)
    return None


def _savefig(fig: Figure, path: Path, fmt: str, dpi: float) -> tuple[str, str]:
    """Save ``fig``, holding back matplotlib's missing-glyph warnings; return the missing
    characters and the fonts they are missing from (empty strings if none)."""
    missing: dict[str, None] = {}
    fonts = ""

    class _MathtextGlyphs(logging.Filter):
        """Mathtext (axis labels with a finger name after a symbol) logs its own message
        per missing character; keep the characters, drop the messages."""

        def filter(self, record: logging.LogRecord) -> bool:
            m = _MATHTEXT_GLYPH.search(record.getMessage())
            if m is None:
                return True
            missing[chr(int(m.group(1), 16))] = None
            return False

    log = logging.getLogger("matplotlib.mathtext")
    held = _MathtextGlyphs()
    log.addFilter(held)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            # "tight": legends and tables below the axes grow with their text (scene, link
            # and path names); the saved image grows with them instead of cutting them off
            fig.savefig(path, format=fmt, dpi=dpi, bbox_inches="tight", pad_inches=0.15)
    finally:
        log.removeFilter(held)
    for w in caught:
        m = _GLYPH_WARNING.match(str(w.message))
        if m is not None:
            missing[chr(int(m.group(1)))] = None
            fonts = m.group(2)
        else:  # anything else goes on as it came
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)
    if missing and not fonts:
        fonts = "used for mathematical text"
    return "".join(missing), fonts


def save_figure(fig: Figure, path: str | Path, *, dpi: float = 150) -> Path:
    """Write ``fig`` atomically (temporary file, then rename) in the format its suffix
    names: png, pdf, svg, jpg, ... (:func:`supported_figure_formats`; png without one).

    Characters that the default font lacks (e.g. CJK finger names) are drawn with an
    installed font that has them, if there is one; otherwise one
    :class:`MissingGlyphWarning` names them (they are drawn as boxes) instead of
    matplotlib's warning per character and text.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path
        Destination; its folder is created if needed.
    dpi : float, default 150
        Resolution in dots per inch.

    Returns
    -------
    Path
        ``path`` as a Path.

    Raises
    ------
    ConfigurationError
        If the suffix names no format matplotlib writes (before anything is written).
    """
    dest = Path(path)
    fmt = figure_format(dest)
    with atomic_path(dest, suffix=f".{fmt}") as tmp:
        missing, fonts = _savefig(fig, tmp, fmt, dpi)
        fallback = _font_with_glyphs(missing) if missing else None
        if fallback is not None:
            for text in fig.findobj(Text):
                assert isinstance(text, Text)
                text.set_fontfamily([*text.get_fontfamily(), fallback])
            missing, fonts = _savefig(fig, tmp, fmt, dpi)
    new = [ch for ch in missing if ch not in _REPORTED_GLYPHS]
    if new:
        _REPORTED_GLYPHS.update(new)
        warnings.warn(
            f"the characters {' '.join(new)} are missing from the font(s) {fonts}: "
            "they are drawn as boxes",
            MissingGlyphWarning,
            stacklevel=2,
        )
    return dest


def grid_extent(maps: GridAxes) -> tuple[float, float, float, float]:
    """``imshow`` extent (left, right, bottom, top) in degrees: cell centres on the grid."""
    t1, t2 = maps.theta1_deg, maps.theta2_deg
    h1 = 0.5 * float(np.ptp(t1)) / max(t1.size - 1, 1)
    h2 = 0.5 * float(np.ptp(t2)) / max(t2.size - 1, 1)
    return (float(t1[0]) - h1, float(t1[-1]) + h1, float(t2[0]) - h2, float(t2[-1]) + h2)


def show_grid(ax: Axes, maps: GridAxes, data: NDArray[Any], **kwargs: Any) -> Any:
    """Draw a map (element [i, j] at (theta1[i], theta2[j])) as an image, theta1 on x."""
    kwargs.setdefault("interpolation", "nearest")
    return ax.imshow(
        np.ma.asarray(data).T,
        origin="lower",
        extent=grid_extent(maps),
        aspect="auto",
        **kwargs,
    )


def angle_axes(ax: Axes, maps: MapSet) -> None:
    """Label the joint-angle axes (degrees) and fix the limits to the grid."""
    names = maps.finger_names
    ax.set_xlabel(rf"$\theta_1$ = {names[0]} angle (deg)", fontsize=FONT_LABEL)
    ax.set_ylabel(rf"$\theta_2$ = {names[1]} angle (deg)", fontsize=FONT_LABEL)
    left, right, bottom, top = grid_extent(maps)
    ax.set_xlim(left, right)
    ax.set_ylim(bottom, top)
    # aspect stays "auto": a fixed aspect makes constrained layout misplace titles and
    # figure legends; the figures are sized so that the panels come out about square.
    ax.tick_params(labelsize=FONT_TEXT)


def contour_at(
    ax: Axes, maps: GridAxes, field: NDArray[Any], level: float, **kwargs: Any
) -> ContourSet | None:
    """Draw the curve ``field == level`` (NaN/masked cells excluded); None if there is none."""
    z = np.ma.masked_invalid(np.ma.asarray(field, dtype=np.float64))
    vals = z.compressed()
    # contour() warns when the level is outside the data; check first instead.
    if vals.size == 0 or not (vals.min() < level < vals.max()):
        return None
    return ax.contour(maps.theta1_deg, maps.theta2_deg, z.T, levels=[level], **kwargs)


def cell_outline(
    ax: Axes, maps: GridAxes, mask: NDArray[np.bool_], **kwargs: Any
) -> LineCollection | None:
    """Draw the boundary of a set of grid cells along the cell edges; None if it is empty.

    Unlike a contour of the indicator, the outline follows the pixels exactly: cells
    that touch at a corner (8-connected, as :func:`dexplan.maps.region_summary`
    counts components) touch in the drawing too, and holes are the cells' own
    edges. Cells on the border of the window are closed along the border.
    """
    m = np.pad(np.asarray(mask, dtype=bool), 1, constant_values=False)
    left, right, bottom, top = grid_extent(maps)
    n1, n2 = maps.theta1_deg.size, maps.theta2_deg.size
    xe = np.linspace(left, right, n1 + 1)  # cell edges
    ye = np.linspace(bottom, top, n2 + 1)
    # edges between cells (i, j) and (i + 1, j): vertical segments at xe[i + 1]
    di, dj = np.nonzero(m[1:, 1:-1] != m[:-1, 1:-1])
    vert = np.stack([np.stack([xe[di], ye[dj]], -1), np.stack([xe[di], ye[dj + 1]], -1)], axis=1)
    # edges between cells (i, j) and (i, j + 1): horizontal segments at ye[j + 1]
    hi, hj = np.nonzero(m[1:-1, 1:] != m[1:-1, :-1])
    horiz = np.stack([np.stack([xe[hi], ye[hj]], -1), np.stack([xe[hi + 1], ye[hj]], -1)], axis=1)
    segments = np.concatenate([vert, horiz])
    if segments.size == 0:
        return None
    kwargs.setdefault("capstyle", "projecting")
    lines = LineCollection(list(segments), **kwargs)
    ax.add_collection(lines, autolim=False)
    return lines


def add_caption(ax: Axes, lines: Sequence[str]) -> Text | None:
    """Write a caption under an axes (below its x label, above a figure legend): each of
    ``lines`` a paragraph, wrapped to the width of the axes; None if there are none.

    Constrained layout makes room for it. Its gid is :data:`CAPTION_GID` and its text
    :func:`caption_text`; calling this again on the same axes adds the paragraphs to the
    caption already there (so a figure built on a map figure, e.g. a plan's, can put its
    notes under the map's instead of into the title).
    """
    paras = [line for line in lines if line]
    if not paras:
        return None
    fig = ax.get_figure(root=True)
    width_in = ax.get_position().width * (fig.get_figwidth() if fig is not None else 6.0)
    chars = max(40, int(width_in * CAPTION_CHARS_PER_INCH))
    text = "\n".join(textwrap.fill(p, width=chars, subsequent_indent="  ") for p in paras)
    for old in ax.texts:
        if old.get_gid() == CAPTION_GID:
            old.set_text(f"{old.get_text()}\n{text}")
            return old
    note = ax.annotate(
        text,
        xy=(0.5, 0.0),
        xycoords=ax.xaxis.label,
        xytext=(0.0, -6.0),
        textcoords="offset points",
        ha="center",
        va="top",
        fontsize=FONT_TEXT,
        color="0.15",
        annotation_clip=False,
    )
    note.set_gid(CAPTION_GID)
    return note


def caption_text(ax: Axes) -> str:
    """The text of the caption under ``ax`` ("" if it has none), lines unwrapped."""
    for t in ax.texts:
        if t.get_gid() == CAPTION_GID:
            return re.sub(r"\n  ", " ", t.get_text())
    return ""


def message(ax: Axes, text: str) -> None:
    """Write a boxed message in the middle of a panel (e.g. "no valid cells")."""
    ax.text(
        0.5,
        0.5,
        text,
        transform=ax.transAxes,
        ha="center",
        va="center",
        fontsize=FONT_LABEL,
        bbox={"boxstyle": "round,pad=0.5", "facecolor": "white", "edgecolor": "0.3"},
        zorder=10,
    )


def nice_step(x: float) -> float:
    """The number 1, 2 or 5 times a power of ten nearest to ``x`` (> 0) in ratio.

    Examples
    --------
    >>> nice_step(3.2), nice_step(0.07), nice_step(5.9), nice_step(10.0)
    (5.0, 0.05, 5.0, 10.0)
    """
    if not math.isfinite(x) or x <= 0:
        return 1.0
    e = math.floor(math.log10(x))
    cands = [m * 10.0**k for k in (e, e + 1) for m in (1.0, 2.0, 5.0)]
    best = min(cands, key=lambda c: abs(math.log(c / x)))
    return float(f"{best:.12g}")
