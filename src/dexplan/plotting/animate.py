"""Animations of a plan: the hand executing a planned path, as a GIF (or an MP4 with ffmpeg).

Each frame shows, at one waypoint of a :class:`~dexplan.planning.Plan`, the hand and
the object (axes in the scene's length units) with the contact forces on the object as
arrows scaled by magnitude (one scale for the whole animation, named in the frame) and
the object's weight, the current mu_max, velocity margin, normal forces and joint
torques as text; on the right the path in joint space with the current point (over the
label map with the fold, det W_n = 0, given the maps) and below it mu_max along the path
against arc length, a marker at the current waypoint. The values are the path's own (for
its direction of motion), as in ``plan.json``.

An inter-cell plan (:class:`~dexplan.planning.InterCellPlan`) is animated the same way,
each waypoint with the contacts of its own formation: at a transition point both
vertices of the edge touch the link (the flush edge is drawn highlighted, and the frame
always shown), and the frames around it say which vertex the object rolls onto
("rolling onto vertex 4 on finger2"). The joint-space panel then shows each segment's
formation region (from the cell atlas, if given) and the path coloured by formation; the
mu_max trace marks each transition.

Figures use matplotlib's object-oriented API (a :class:`~matplotlib.figure.Figure`
on a :class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`, no ``pyplot``). What
stays is drawn once per animation and each frame draws only what moves and what lies
over it (the frame is the image a full draw makes, pixel for pixel); the frames go into
a GIF of one palette of exact colours, and to ffmpeg for an MP4, each through a temporary
file renamed into place.
"""

from __future__ import annotations

import contextlib
import math
import shutil
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from operator import attrgetter
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Final

import numpy as np
from matplotlib.animation import FFMpegWriter
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.figure import Figure, SubFigure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.transforms import Bbox, BboxBase
from numpy.typing import NDArray
from PIL import Image

from dexplan._io import atomic_path
from dexplan.errors import ConfigurationError
from dexplan.formations import CellAtlas
from dexplan.maps import MapSet
from dexplan.mechanics import check_sheet
from dexplan.model import Scene
from dexplan.planning import InterCellPlan, Plan
from dexplan.plotting._common import (
    FONT_LEGEND,
    FONT_TEXT,
    FONT_TITLE,
    LABEL_COLOURS,
    angle_axes,
    cell_outline,
    contour_at,
    grid_extent,
    show_grid,
)
from dexplan.plotting.explorer.data import TRANSITION_COLOUR, formation_colour_map
from dexplan.plotting.maps import fold_field
from dexplan.plotting.scene_artist import (
    ANIMATION_STYLE,
    COLOURS,
    Placement,
    SceneArtist,
    arrow_tails,
    force_scale,
    place_scene,
)

__all__ = [
    "ANIMATION_FORMATS",
    "DEFAULT_DPI",
    "DEFAULT_FPS",
    "MAX_FRAMES",
    "ROLL_FRAMES",
    "AnimationFile",
    "animation_format",
    "animation_frame",
    "frame_indices",
    "save_animation",
    "save_animations",
]

Array = NDArray[np.float64]

#: Default (and largest sensible) number of frames: 120 frames of 800 x 430 pixels keep a
#: GIF at a few MB; longer paths are sampled evenly by arc length.
MAX_FRAMES: Final = 120
#: Frames per second (a 120-frame animation lasts 10 s).
DEFAULT_FPS: Final = 12
#: Resolution of the frames (dots per inch of the 8 x 4.3 in figure).
DEFAULT_DPI: Final = 100.0
#: File formats by suffix.
ANIMATION_FORMATS: Final = {".gif": "gif", ".mp4": "mp4"}
#: Size of a frame (inches): the hand on the left, the path in joint space and the
#: mu_max trace on the right.
FRAME_SIZE_IN: Final = (8.0, 4.3)
#: The fold on the joint-space panel: solid black as in the label figures, thinner.
FOLD_COLOUR: Final = "#000000"
FOLD_WIDTH: Final = 1.6
#: The mu_max trace.
TRACE_COLOUR: Final = "#0072b2"

#: The force scale: this percentile along the path of the largest contact force (or
#: the weight, if larger) is drawn FORCE_ARROW_FRACTION of the drawing's size.
FORCE_PERCENTILE: Final = 90.0
FORCE_ARROW_FRACTION: Final = 0.25
#: Arrows longer than this fraction of the drawing are shortened to it (and dashed).
ARROW_CAP_FRACTION: Final = 0.5
#: Room around the drawing and around the path in joint space (fraction of the span).
VIEW_PAD: Final = 0.06
PATH_PAD: Final = 0.15
#: An inter-cell plan's frames this many frames before and after a transition's (and
#: that one) say which vertex the object rolls onto.
ROLL_FRAMES: Final = 3


@dataclass(frozen=True)
class AnimationFile:
    """What :func:`save_animation` wrote.

    Attributes
    ----------
    path : pathlib.Path
    format : {"gif", "mp4"}
    frames : int
    fps : int
    waypoints : ndarray of int (frames,)
        The path waypoint (0-based) shown in each frame.
    formations : tuple of str
        An inter-cell plan's formation in each frame ("1-5-3"; "1-5-3|1-5-4" at a
        transition point); empty for a plan in one formation.
    captions : tuple of str
        What each frame says about rolling ("rolling onto vertex 4 on finger2", or "").
    contacts : tuple of tuple of int
        The object vertices (1-based) drawn touching a link in each frame, in contact
        order; at a transition point the vertex the object rolls onto comes last (both
        vertices of the flush edge touch).
    """

    path: Path
    format: str
    frames: int
    fps: int
    waypoints: NDArray[np.int64]
    formations: tuple[str, ...] = ()
    captions: tuple[str, ...] = ()
    contacts: tuple[tuple[int, ...], ...] = ()

    @property
    def duration_s(self) -> float:
        """Length of the animation in seconds."""
        return self.frames / self.fps


def frame_indices(
    path: Plan, max_frames: int = MAX_FRAMES, keep: Sequence[int] = ()
) -> NDArray[np.int64]:
    """Waypoints shown by the frames: all of them, or ``max_frames`` spread evenly by arc
    length (the first and the last always included, none twice). Waypoints in ``keep``
    (an inter-cell plan's transition points) are always shown: each takes the place of
    the nearest frame that is neither an end nor another kept waypoint, so the number of
    frames does not change.

    Raises
    ------
    ConfigurationError
        If ``max_frames`` < 2.
    """
    if int(max_frames) < 2:
        raise ConfigurationError(f"frames must be at least 2, got {max_frames!r}")
    k = path.n_waypoints
    if k <= max_frames:
        return np.arange(k, dtype=np.int64)
    seg = np.hypot(*np.diff(np.asarray(path.theta_deg, dtype=np.float64), axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return np.array([0, k - 1], dtype=np.int64)
    idx = np.clip(np.searchsorted(s, np.linspace(0.0, s[-1], int(max_frames))), 0, k - 1)
    idx[0], idx[-1] = 0, k - 1
    idx = np.unique(idx).astype(np.int64)
    kept = sorted({int(w) for w in keep if 0 < int(w) < k - 1})
    for w in kept:
        if w in idx:
            continue
        free = np.flatnonzero((idx != 0) & (idx != k - 1) & ~np.isin(idx, kept))
        if free.size == 0:
            break
        idx[free[np.argmin(np.abs(idx[free] - w))]] = w
        idx.sort()
    return idx


def animation_format(out: str | Path) -> str:
    """The format ("gif" or "mp4") of an output file, from its suffix.

    Raises
    ------
    ConfigurationError
        If the suffix is neither .gif nor .mp4, or it is .mp4 and ffmpeg is not on PATH.

    Examples
    --------
    >>> animation_format("plan.gif")
    'gif'
    """
    suffix = Path(out).suffix.lower()
    fmt = ANIMATION_FORMATS.get(suffix)
    if fmt is None:
        raise ConfigurationError(
            f"animation file must end in .gif or .mp4, got {str(out)!r} (suffix {suffix!r})"
        )
    if fmt == "mp4" and shutil.which("ffmpeg") is None:
        raise ConfigurationError(
            f"writing {str(out)!r} (MP4) needs ffmpeg on PATH, which is not found: "
            "install ffmpeg or write a .gif"
        )
    return fmt


@dataclass(frozen=True)
class _Frames:
    """Everything drawn, per waypoint (k configurations), and the fixed view."""

    placement: Placement  # batch shape (k,)
    force_per_unit: float
    cap: float
    xlim: tuple[float, float]
    ylim: tuple[float, float]
    size: float


_PLACEMENT_FIELDS: Final = (
    "theta",
    "directions",
    "tips",
    "vertices",
    "com",
    "contacts",
    "normals",
    "forces",
)


def _placement(scene: Scene, path: Plan, intercell: InterCellPlan | None) -> Placement:
    """Every waypoint placed; an inter-cell plan's in the formation of its segment (a
    transition point: the later segment's, whose pose there is the same)."""
    pose_deg = np.asarray(path.pose, dtype=np.float64)
    pose = np.concatenate([pose_deg[:, :2], np.radians(pose_deg[:, 2:3])], axis=-1)
    th = np.radians(np.asarray(path.theta_deg, dtype=np.float64))
    cn = np.asarray(path.normal_forces, dtype=np.float64)
    ct = np.asarray(path.tangential_forces, dtype=np.float64)
    if intercell is None:
        return place_scene(scene, th, pose, cn, ct)
    seg = np.asarray(intercell.segment_index)
    parts = []
    for i, s in enumerate(intercell.segments):
        m = seg == i
        parts.append((m, place_scene(s.formation.scene_of(scene), th[m], pose[m], cn[m], ct[m])))
    arrays: dict[str, Array] = {}
    for name in _PLACEMENT_FIELDS:
        first = getattr(parts[0][1], name)
        out = np.full((th.shape[0], *first.shape[1:]), np.nan)
        for m, q in parts:
            out[m] = getattr(q, name)
        arrays[name] = out
    return Placement(**arrays, weight=parts[0][1].weight)


def _frames(scene: Scene, path: Plan, intercell: InterCellPlan | None = None) -> _Frames:
    """The placement of every waypoint, one force scale for the whole path (the
    :data:`FORCE_PERCENTILE` of its largest contact force, or the weight if larger, drawn
    :data:`FORCE_ARROW_FRACTION` of the drawing's size) and limits holding every frame."""
    p = _placement(scene, path, intercell)
    palm = scene.palm
    pts = np.concatenate(
        [
            np.array([palm.start, palm.end]),
            np.array([f.joint for f in scene.fingers]),
            p.tips.reshape(-1, 2),
            p.vertices.reshape(-1, 2),
        ]
    )
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    size = float(np.ptp(pts, axis=0).max()) or 1.0
    # the one force scale of every drawing of the scene (still figures and animations)
    force_per_unit = force_scale(scene)
    cap = ARROW_CAP_FRACTION * size
    tails, weight_tails = arrow_tails(p, force_per_unit, cap)
    allp = np.concatenate([pts, tails.reshape(-1, 2), weight_tails])
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = VIEW_PAD * float((hi - lo).max())
    return _Frames(
        placement=p,
        force_per_unit=force_per_unit,
        cap=cap,
        xlim=(float(lo[0] - pad), float(hi[0] + pad)),
        ylim=(float(lo[1] - pad), float(hi[1] + pad)),
        size=size,
    )


def _arc_length(path: Plan) -> Array:
    """Cumulative arc length of the waypoints in joint space (degrees), (k,)."""
    th = np.asarray(path.theta_deg, dtype=np.float64)
    if th.shape[0] < 2:
        return np.zeros(th.shape[0])
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(th, axis=0).T))])


def _box_aspect(ax: Axes) -> float:
    """Width over height of the axes' box, where the layout has put it."""
    box = ax.get_window_extent()
    return float(box.width) / max(float(box.height), 1e-9)


def _equal_view(ax: Axes, pts: Array, bounds: tuple[float, float, float, float]) -> None:
    """Limits holding ``pts`` with :data:`PATH_PAD` around them, one degree as long on
    both axes (the shorter span grown to the box's shape), cut to ``bounds`` (left,
    right, bottom, top)."""
    left, right, bottom, top = bounds
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    r = _box_aspect(ax)
    span_y = max(float(hi[1] - lo[1]), float(hi[0] - lo[0]) / r, 1e-9) * (1.0 + 2.0 * PATH_PAD)
    half_x, half_y = 0.5 * r * span_y, 0.5 * span_y
    x0, x1 = centre[0] - half_x, centre[0] + half_x
    y0, y1 = centre[1] - half_y, centre[1] + half_y
    ax.set_xlim(max(x0, left), min(x1, right))
    ax.set_ylim(max(y0, bottom), min(y1, top))


def _draw_order(fig: Figure) -> list[Artist]:
    """The artists of ``fig`` in the order a full draw draws them: each (sub)figure's and
    each axes' children by zorder (their background patches, drawn first, left out)."""
    out: list[Artist] = []

    def walk(parent: Figure | SubFigure | Axes) -> None:
        kids = [a for a in parent.get_children() if a is not parent.patch]
        for a in sorted(kids, key=attrgetter("zorder")):
            if isinstance(a, SubFigure | Axes) and not isinstance(parent, Axes):
                walk(a)
            else:
                out.append(a)

    walk(fig)
    return out


def _extent(artist: Artist, renderer: Any, unknown: BboxBase | None = None) -> BboxBase | None:
    """Where ``artist`` draws (display units), None if nowhere; ``unknown`` where that
    cannot be told."""
    if not artist.get_visible():
        return None
    try:
        box = artist.get_tightbbox(renderer)
    except Exception:  # an artist that cannot say: anywhere
        return unknown
    if box is None:
        return unknown
    pts = np.asarray(box.get_points(), dtype=np.float64)
    if not np.all(np.isfinite(pts)) or (box.width <= 0 and box.height <= 0):
        return None
    return Bbox(pts)


def _fmt(x: float) -> str:
    if math.isinf(x):
        return "unbounded" if x > 0 else "-inf"
    return f"{x:.4g}"


@dataclass(frozen=True)
class _Roll:
    """A transition of an inter-cell plan, as the frames show it."""

    waypoint: int
    contact: int
    edge: tuple[int, int]
    link: str

    @property
    def text(self) -> str:
        return f"rolling onto vertex {self.edge[1] + 1} on {self.link}"


def _rolls(intercell: InterCellPlan | None) -> list[_Roll]:
    if intercell is None:
        return []
    out, start = [], 0
    for seg, t in zip(intercell.segments, intercell.transitions, strict=False):
        start += seg.plan.n_waypoints - 1
        out.append(_Roll(start, int(t.contact), (int(t.edge[0]), int(t.edge[1])), t.link))
    return out


class _Animator:
    """The figure and its artists; :meth:`show` moves them to one waypoint."""

    def __init__(
        self,
        scene: Scene,
        path: Plan | InterCellPlan,
        maps: MapSet | None,
        *,
        dpi: float,
        atlas: CellAtlas | None = None,
    ) -> None:
        self.scene = scene
        self.intercell = path if isinstance(path, InterCellPlan) else None
        self.path = path.path if isinstance(path, InterCellPlan) else path
        self.rolls = _rolls(self.intercell)
        self.fr = _frames(scene, self.path, self.intercell)
        ic = self.intercell
        self.scenes = (
            [ic.segments[int(i)].formation.scene_of(scene) for i in ic.segment_index]
            if ic is not None
            else []
        )
        self.colours = formation_colour_map(scene, atlas, [ic] if ic is not None else [])
        self.captions: dict[int, str] = {}
        self.set_frames(frame_indices(self.path, MAX_FRAMES, self.transition_waypoints))
        fig = Figure(figsize=FRAME_SIZE_IN, dpi=dpi, layout="constrained")
        FigureCanvasAgg(fig)
        self.fig = fig
        # the hand on the left; on the right the path in joint space over the mu_max
        # trace (subfigures: each side's titles and legends take room on that side only)
        sides = fig.add_gridspec(  # as Figure.subfigures makes it
            1, 2, width_ratios=[1.12, 1.2], left=0, right=1, bottom=0, top=1
        )
        left, right = fig.add_subfigure(sides[0]), fig.add_subfigure(sides[1])
        hand_ax = left.add_subplot()
        map_ax, trace_ax = right.subplots(2, 1, height_ratios=[2.3, 1.0])
        self._hand(hand_ax)
        self._joint_space(map_ax, maps, atlas)
        self._trace(trace_ax)
        path_ = self.path
        if ic is None:
            title = (
                f"{path_.objective} path of scene {scene.name!r}, sheet {path_.sheet}, "
                f"mu = {path_.mu:g} (length {path_.length_deg:.4g} deg, "
                f"{path_.n_waypoints} waypoints)"
            )
        else:
            chain = " \u2192 ".join(s.formation.label for s in ic.segments)
            title = (
                f"{path_.objective} plan, formations {chain} (scene {scene.name!r}, "
                f"mu = {path_.mu:g}, {path_.length_deg:.4g} deg)"
            )
        fig.suptitle(title, fontsize=FONT_TITLE)
        self.show(0)
        # lay out once, then keep the layout: changing texts must not move the panels
        fig.canvas.draw()
        fig.set_layout_engine("none")
        _equal_view(*self.view)  # the joint-space panel's final shape

    @property
    def transition_waypoints(self) -> list[int]:
        """The waypoints of the transition points (an inter-cell plan's)."""
        return [r.waypoint for r in self.rolls]

    def set_frames(self, idx: NDArray[np.int64]) -> None:
        """The frames shown: the captions go on the :data:`ROLL_FRAMES` frames either side
        of each transition's frame."""
        self.captions = {}
        pos = {int(w): n for n, w in enumerate(idx)}
        for r in self.rolls:
            at = pos.get(r.waypoint)
            if at is None:
                continue
            for n in range(max(at - ROLL_FRAMES, 0), min(at + ROLL_FRAMES + 1, idx.size)):
                self.captions.setdefault(int(idx[n]), r.text)

    def caption(self, k: int) -> str:
        """What waypoint ``k``'s frame says about rolling ("" if nothing)."""
        text = self.captions.get(int(k), "")
        for r in self.rolls:
            if r.waypoint == k:
                a, b = r.edge[0] + 1, r.edge[1] + 1
                return f"{r.text}\nedge {a}-{b} flush: vertices {a} and {b} touch"
        return text

    def _hand(self, ax: Axes) -> None:
        fr = self.fr
        ax.set_xlim(*fr.xlim)
        ax.set_ylim(*fr.ylim)
        ax.set_aspect("equal", adjustable="box")
        ax.set_anchor("W")  # the box at the left of its slot, under the start of the text
        ax.tick_params(labelsize=FONT_TEXT - 1)
        ax.set_xlabel("x (scene length units)", fontsize=FONT_TEXT)
        ax.set_ylabel("y (scene length units)", fontsize=FONT_TEXT)
        self.artist = SceneArtist(
            ax,
            self.scene,
            size=fr.size,
            force_per_unit=fr.force_per_unit,
            style=ANIMATION_STYLE,
            arrow_cap=fr.cap,
        )
        # the edge lying flush on its link at a transition, and the caption about rolling
        (self.flush,) = ax.plot(
            [],
            [],
            color=TRANSITION_COLOUR,
            lw=5.0,
            solid_capstyle="round",
            marker="o",
            ms=6,
            zorder=4,
            visible=False,
        )
        self.roll_text = ax.text(
            0.5,
            0.98,
            "",
            transform=ax.transAxes,
            ha="center",
            va="top",
            fontsize=FONT_TEXT,
            fontweight="bold",
            color=TRANSITION_COLOUR,
            bbox={"boxstyle": "round,pad=0.25", "facecolor": "white", "alpha": 0.9, "lw": 0},
            zorder=9,
            visible=False,
        )
        # 9 pt: the longest line (~40 characters) stays inside the hand's side of the frame
        self.info = ax.set_title(" \n ", fontsize=FONT_TEXT - 1, family="monospace", loc="left")
        handles: list[Any] = [
            self.artist.force_handle(
                f"contact force on the object (1 unit = {fr.force_per_unit:g} N)"
            ),
            self.artist.weight_handle("weight (same scale)"),
        ]
        if self.intercell is not None and self.rolls:
            handles.append(
                Line2D([], [], color=TRANSITION_COLOUR, lw=4, label="edge flush at a transition")
            )
        ax.legend(
            handles=handles,
            loc="upper center",
            bbox_to_anchor=(0.5, -0.13),
            fontsize=FONT_LEGEND - 1,
            frameon=False,
            ncols=1,
        )

    def _formation_regions(self, ax: Axes, atlas: CellAtlas) -> list[Any]:
        """Each segment's formation region (its sheet) from the atlas, in its colour."""
        assert self.intercell is not None
        grid = SimpleNamespace(
            theta1_deg=atlas.theta1_deg,
            theta2_deg=atlas.theta2_deg,
            finger_names=tuple(f.name for f in self.scene.fingers),
            shape=(atlas.theta1_deg.size, atlas.theta2_deg.size),
        )
        handles: list[Any] = []
        seen: set[tuple[tuple[int, ...], str]] = set()
        for seg in self.intercell.segments:
            key = (seg.formation.vertices, str(seg.plan.sheet))
            if key in seen:
                continue
            seen.add(key)
            v = atlas.regions[atlas.index_of(seg.formation.vertices)].valid[key[1]]
            colour = self.colours.get(seg.formation.vertices, "0.5")
            show_grid(
                ax,
                grid,
                np.ma.masked_where(~v, np.ones(v.shape)),
                cmap=ListedColormap([colour]),
                vmin=0,
                vmax=1,
                alpha=0.5,
                zorder=1,
            )
            cell_outline(ax, grid, v, colors=[colour], linewidths=0.9, zorder=2)
            handles.append(
                Patch(
                    facecolor=colour,
                    alpha=0.6,
                    edgecolor=colour,
                    label=f"{seg.formation.label} valid (sheet {key[1]})",
                )
            )
        angle_axes(ax, grid)  # type: ignore[arg-type]
        ax.xaxis.label.set_fontsize(FONT_TEXT)
        ax.yaxis.label.set_fontsize(FONT_TEXT)
        return handles

    def _joint_space(self, ax: Axes, maps: MapSet | None, atlas: CellAtlas | None) -> None:
        th = np.asarray(self.path.theta_deg, dtype=np.float64)
        ic = self.intercell
        if ic is not None and atlas is not None:
            handles = self._formation_regions(ax, atlas)
            pts = [th]
            for seg in ic.segments:
                v = atlas.regions[atlas.index_of(seg.formation.vertices)].valid[str(seg.plan.sheet)]
                i, j = np.nonzero(v)
                if i.size:
                    pts.append(np.stack([atlas.theta1_deg[i], atlas.theta2_deg[j]], axis=-1))
            allp = np.concatenate(pts)
            left, right = float(atlas.theta1_deg[0]), float(atlas.theta1_deg[-1])
            bottom, top = float(atlas.theta2_deg[0]), float(atlas.theta2_deg[-1])
            legend_handles: list[Any] = handles
        elif maps is not None:
            sm = maps.sheets[check_sheet(self.path.sheet)]
            codes = sorted(LABEL_COLOURS)
            show_grid(
                ax,
                maps,
                sm.label,
                cmap=ListedColormap([LABEL_COLOURS[c] for c in codes]),
                norm=BoundaryNorm(np.arange(0.5, len(codes) + 1.0), len(codes)),
            )
            fold = contour_at(
                ax,
                maps,
                fold_field(sm.det_wn),
                0.0,
                colors=FOLD_COLOUR,
                linewidths=FOLD_WIDTH,
                zorder=3,
            )
            angle_axes(ax, maps)
            ax.xaxis.label.set_fontsize(FONT_TEXT)
            ax.yaxis.label.set_fontsize(FONT_TEXT)
            pts = [th]
            i, j = np.nonzero(sm.valid)
            if i.size:
                pts.append(np.stack([maps.theta1_deg[i], maps.theta2_deg[j]], axis=-1))
            allp = np.concatenate(pts)
            left, right, bottom, top = grid_extent(maps)
            label_handles: list[Any] = [
                Patch(facecolor=LABEL_COLOURS[4], label="valid"),
                Patch(facecolor=LABEL_COLOURS[3], label="unstable"),
                Patch(facecolor=LABEL_COLOURS[1], edgecolor="0.6", label="infeasible"),
            ]
            if fold is not None:
                label_handles.append(
                    Line2D([], [], color=FOLD_COLOUR, lw=FOLD_WIDTH, label="fold\n(det W_n = 0)")
                )
            legend_handles = label_handles
        else:
            ax.set_xlabel("θ1 (deg)", fontsize=FONT_TEXT)
            ax.set_ylabel("θ2 (deg)", fontsize=FONT_TEXT)
            allp = th
            left = bottom = -math.inf
            right = top = math.inf
            legend_handles = []
        self.view = (ax, allp, (left, right, bottom, top))
        _equal_view(*self.view)  # for the layout; again once the layout is done
        ax.tick_params(labelsize=FONT_TEXT - 1)
        if legend_handles:  # beside the panel: its height, not its width, is scarce
            ax.legend(
                handles=legend_handles,
                loc="center left",
                bbox_to_anchor=(1.02, 0.5),
                fontsize=FONT_LEGEND - 1,
                frameon=False,
                handlelength=1.4,
                borderaxespad=0.0,
            )
        ax.plot(th[:, 0], th[:, 1], color="white", lw=4.0, zorder=4)
        if ic is None:
            ax.plot(th[:, 0], th[:, 1], color="black", lw=1.8, zorder=5)
        else:
            start = 0
            for seg in ic.segments:
                end = start + seg.plan.n_waypoints
                colour = self.colours.get(seg.formation.vertices, "black")
                part = th[start:end]
                ax.plot(part[:, 0], part[:, 1], color="black", lw=3.2, zorder=5)
                ax.plot(part[:, 0], part[:, 1], color=colour, lw=1.8, zorder=5)
                start = end - 1
            for r in self.rolls:
                ax.plot(
                    *th[r.waypoint],
                    marker="D",
                    ms=8,
                    mfc=TRANSITION_COLOUR,
                    mec="white",
                    mew=1.2,
                    ls="none",
                    zorder=6,
                )
        for where, marker, name in ((th[0], "o", "I"), (th[-1], "*", "G")):
            ax.plot(*where, marker=marker, ms=8, mfc="white", mec="black", ls="none", zorder=6)
            ax.annotate(
                name,
                xy=(float(where[0]), float(where[1])),
                xytext=(6, -6) if name == "I" else (-6, 6),
                textcoords="offset points",
                ha="left" if name == "I" else "right",
                va="top" if name == "I" else "bottom",
                fontsize=FONT_TEXT,
                fontweight="bold",
                zorder=7,
            )
        (self.here,) = ax.plot(
            [],
            [],
            marker="o",
            ms=9,
            mfc=COLOURS["force"],
            mec="black",
            mew=1.5,
            ls="none",
            zorder=8,
        )
        if ic is not None:
            sheets = sorted({str(s.plan.sheet) for s in ic.segments})
            what = (
                ": formation regions"
                if atlas is not None
                else (": labels of " + ic.segments[0].formation.label if maps is not None else "")
            )
            ax.set_title(
                f"joint space, sheet{'s' if len(sheets) > 1 else ''} {', '.join(sheets)}{what}",
                fontsize=FONT_TEXT,
            )
        else:
            ax.set_title(
                f"joint space, sheet {self.path.sheet}" + (": labels" if maps is not None else ""),
                fontsize=FONT_TEXT,
            )

    def _trace(self, ax: Axes) -> None:
        """mu_max along the path against its arc length in joint space, with a marker and
        a line that follow the waypoint shown."""
        path = self.path
        s = _arc_length(path)
        mu_max = np.asarray(path.mu_max, dtype=np.float64)
        finite = np.isfinite(mu_max)
        v = np.where(finite, mu_max, np.nan)
        top = float(np.nanmax(v)) if finite.any() else 1.0
        top = max(top, float(path.mu), 1e-9) * 1.1
        ax.plot(s, v, color=TRACE_COLOUR, lw=1.6, zorder=4)
        if not finite.all():  # unbounded: a mark along the top
            ax.plot(
                s[~finite],
                np.full(int((~finite).sum()), top),
                ls="none",
                marker="^",
                ms=3,
                color=TRACE_COLOUR,
                zorder=4,
                clip_on=False,
            )
        if path.mu > 0:
            ax.axhline(float(path.mu), color="0.35", lw=1.0, ls="--", zorder=3)
            ax.annotate(
                f"mu = {path.mu:g}",
                xy=(1.0, float(path.mu)),
                xycoords=("axes fraction", "data"),
                xytext=(-3, 2),
                textcoords="offset points",
                ha="right",
                va="bottom",
                fontsize=FONT_TEXT - 1,
                color="0.35",
            )
        for r in self.rolls:
            ax.axvline(float(s[r.waypoint]), color=TRANSITION_COLOUR, lw=1.2, zorder=2)
        self.trace_s, self.trace_v, self.trace_top = s, v, top
        self.trace_now = ax.axvline(0.0, color="0.2", lw=0.9, ls=":", zorder=5)
        (self.trace_here,) = ax.plot(
            [],
            [],
            marker="o",
            ms=7,
            mfc=COLOURS["force"],
            mec="black",
            mew=1.2,
            ls="none",
            zorder=6,
            clip_on=False,
        )
        ax.set_xlim(0.0, float(s[-1]) if s.size and s[-1] > 0 else 1.0)
        ax.set_ylim(0.0, top)
        ax.set_xlabel("arc length along the path in joint space (deg)", fontsize=FONT_TEXT)
        ax.set_ylabel("mu_max", fontsize=FONT_TEXT)
        ax.tick_params(labelsize=FONT_TEXT - 1)
        ax.grid(True, color="0.88", lw=0.6)
        smallest = float(np.nanmin(v)) if finite.any() else math.inf
        ax.set_title(
            f"mu_max along the path (smallest {_fmt(smallest)})", fontsize=FONT_TEXT, pad=3
        )

    def formation(self, k: int) -> str:
        """Waypoint ``k``'s formation ("" for a plan in one formation)."""
        return self.intercell.formation_labels[k] if self.intercell is not None else ""

    def contact_vertices(self, k: int) -> tuple[int, ...]:
        """The object vertices (0-based) touching a link at waypoint ``k``, in contact
        order; at a transition point also the one the object rolls onto, last."""
        if self.intercell is None:
            from dexplan.plotting.scene_artist import contact_vertices

            return tuple(v for v in contact_vertices(self.scene) if v is not None)
        seg = self.intercell.segments[int(self.intercell.segment_index[k])]
        out = list(seg.formation.vertices)
        for r in self.rolls:
            if r.waypoint == k:
                out[r.contact] = r.edge[0]
                out.append(r.edge[1])
        return tuple(out)

    @property
    def moving(self) -> list[Artist]:
        """Every artist that :meth:`show` changes."""
        return [
            *self.artist.moving,
            self.flush,
            self.roll_text,
            self.info,
            self.here,
            self.trace_here,
            self.trace_now,
        ]

    def frames(self, idx: NDArray[np.int64]) -> Iterator[memoryview]:
        """Draw the frame of each waypoint of ``idx``; yield the canvas's RGBA buffer
        (valid until the next frame).

        What stays is drawn once. Each frame restores that background and draws over it,
        in the order a full draw has them, the artists that move and every artist after
        one of them that a frame's redrawn artists may overlap (found from where each
        moving artist is in each frame), so a frame is the image a full draw makes.
        """
        fig = self.fig
        canvas = fig.canvas
        assert isinstance(canvas, FigureCanvasAgg)
        renderer = canvas.get_renderer()
        moving = self.moving
        spots: dict[int, list[BboxBase]] = {id(a): [] for a in moving}
        free = []  # where each moving artist is: inside its clip box, or found frame by frame
        for a in moving:
            clip = a.get_clip_box() if a.get_clip_on() else None
            if clip is not None:
                spots[id(a)].append(clip.frozen())
            else:
                free.append(a)
        for k in idx:
            self.show(int(k))
            for a in free:
                box = _extent(a, renderer)
                if box is not None:
                    spots[id(a)].append(box)
        pad = max(2.0, fig.dpi / 30.0)  # anti-aliasing and line caps
        dirty: list[BboxBase] = []
        redrawn: list[Artist] = []
        for a in _draw_order(fig):
            if id(a) in spots:
                redrawn.append(a)
                if spots[id(a)]:
                    dirty.append(Bbox.union(spots[id(a)]).padded(pad))
            elif dirty and a.get_visible():
                box = _extent(a, renderer, unknown=fig.bbox)
                if box is not None and any(box.padded(pad).overlaps(d) for d in dirty):
                    redrawn.append(a)  # drawn after something that moves, over it
                    dirty.append(box.padded(pad))
        animated = [a.get_animated() for a in redrawn]
        try:
            for a in redrawn:
                a.set_animated(True)  # left out of the background
            canvas.draw()
            background = canvas.copy_from_bbox(fig.bbox)
            renderer = canvas.get_renderer()
            for k in idx:
                self.show(int(k))
                canvas.restore_region(background)
                for a in redrawn:
                    a.draw(renderer)
                yield canvas.buffer_rgba()
        finally:
            for a, was in zip(redrawn, animated, strict=True):
                a.set_animated(was)

    def show(self, k: int) -> None:
        """Move every artist to waypoint ``k``."""
        path = self.path
        if self.scenes:  # the contacts' vertex labels follow the waypoint's formation
            self.artist.scene = self.scenes[k]
        p = self.fr.placement[k]
        self.artist.update(p)
        roll = next((r for r in self.rolls if r.waypoint == k), None)
        if roll is not None and bool(p.has_pose):
            ends = p.vertices[list(roll.edge)]
            self.flush.set_data(ends[:, 0], ends[:, 1])
            self.flush.set_visible(True)
            pts = np.concatenate([p.contacts, ends])
            self.artist.contact_points.set_data(pts[:, 0], pts[:, 1])
        else:
            self.flush.set_visible(False)
        caption = self.caption(k)
        self.roll_text.set_text(caption)
        self.roll_text.set_visible(bool(caption))
        th = path.theta_deg[k]
        self.here.set_data([th[0]], [th[1]])
        x = float(self.trace_s[k])
        y = float(self.trace_v[k])
        self.trace_here.set_data([x], [y if math.isfinite(y) else self.trace_top])
        self.trace_now.set_xdata([x, x])
        cn = ", ".join(f"{float(c):.3g}" for c in path.normal_forces[k])
        tau = ", ".join(f"{float(t):.3g}" for t in path.joint_torques[k])
        where = ""
        if self.intercell is not None:
            where = f"\nformation {self.formation(k)}"
        self.info.set_text(
            f"waypoint {k + 1:>{len(str(path.n_waypoints))}}/{path.n_waypoints}  "
            f"θ = ({th[0]:6.2f}, {th[1]:6.2f})°\n"
            f"mu_max = {_fmt(float(path.mu_max[k])):<9} "
            f"margin = {float(path.velocity_margin_deg[k]):.3g}°\n"
            f"c_n = ({cn}) N\nτ = ({tau}) N m{where}"
        )


def animation_frame(
    scene: Scene,
    path: Plan | InterCellPlan,
    waypoint: int,
    *,
    maps: MapSet | None = None,
    atlas: CellAtlas | None = None,
    dpi: float = DEFAULT_DPI,
) -> Figure:
    """One frame of :func:`save_animation` as a figure: the hand at waypoint ``waypoint``
    (0-based) of ``path`` (a plan, or an inter-cell plan: the waypoints of its whole
    trajectory), drawn exactly as in the animation with the default number of frames.

    Raises
    ------
    ConfigurationError
        If ``waypoint`` is not a waypoint of the path.
    """
    k = int(waypoint)
    n = path.path.n_waypoints if isinstance(path, InterCellPlan) else path.n_waypoints
    if not 0 <= k < n:
        raise ConfigurationError(f"waypoint must be in 0..{n - 1}, got {waypoint!r}")
    anim = _Animator(scene, path, maps, dpi=dpi, atlas=atlas)
    anim.show(k)
    return anim.fig


def save_animation(
    scene: Scene,
    path: Plan | InterCellPlan,
    out: str | Path,
    *,
    maps: MapSet | None = None,
    atlas: CellAtlas | None = None,
    max_frames: int = MAX_FRAMES,
    fps: int = DEFAULT_FPS,
    dpi: float = DEFAULT_DPI,
) -> AnimationFile:
    """Write an animation of ``path`` being executed (GIF, or MP4 where ffmpeg exists).

    Each frame shows the hand and the object at one waypoint (axes in the scene's length
    units), the path in joint space with the point reached (over the label map with the
    fold, given ``maps``), and mu_max along the path against arc length with a marker at
    the waypoint.

    Parameters
    ----------
    scene : Scene
        The scene the path was planned in.
    path : Plan or InterCellPlan
        A planned path (:func:`dexplan.planning.plan_path`), or an inter-cell plan
        (:func:`dexplan.planning.plan_intercell`): each frame then has the contacts of its
        waypoint's formation, its transition points are always frames, and the frames
        around them say which vertex the object rolls onto.
    out : str or Path
        Destination ending in ``.gif`` or ``.mp4``; its folder is created if needed.
    maps : MapSet, optional
        Maps of the scene: the joint-space panel then shows the path on the label map.
    atlas : CellAtlas, optional
        The scene's cell atlas, for an inter-cell plan: the joint-space panel then shows
        each segment's formation region in its colour instead of the labels.
    max_frames : int
        At most this many frames (waypoints spread evenly by arc length; at least 2).
    fps : int
        Frames per second (> 0).
    dpi : float
        Resolution of the 8 x 4.3 inch frames (> 0).

    Returns
    -------
    AnimationFile

    Raises
    ------
    ConfigurationError
        For a bad suffix, an MP4 without ffmpeg, or a bad ``max_frames``/``fps``/``dpi``.
    """
    (result,) = save_animations(
        scene, path, [out], maps=maps, atlas=atlas, max_frames=max_frames, fps=fps, dpi=dpi
    )
    return result


def save_animations(
    scene: Scene,
    path: Plan | InterCellPlan,
    outs: Sequence[str | Path],
    *,
    maps: MapSet | None = None,
    atlas: CellAtlas | None = None,
    max_frames: int = MAX_FRAMES,
    fps: int = DEFAULT_FPS,
    dpi: float = DEFAULT_DPI,
) -> list[AnimationFile]:
    """:func:`save_animation` into several files at once (``plan.gif`` and ``plan.mp4``):
    each frame is drawn once and goes into every file. Every file is checked before any
    work; each is written atomically."""
    fmts = [animation_format(out) for out in outs]
    if not fmts:
        return []
    if isinstance(fps, bool) or not isinstance(fps, int | np.integer) or fps <= 0:
        raise ConfigurationError(f"fps must be a positive whole number, got {fps!r}")
    if not (math.isfinite(dpi) and dpi > 0):
        raise ConfigurationError(f"dpi must be a positive number, got {dpi!r}")
    anim = _Animator(scene, path, maps, dpi=dpi, atlas=atlas)
    idx = frame_indices(anim.path, max_frames, anim.transition_waypoints)
    anim.set_frames(idx)
    dests = [Path(out) for out in outs]
    with contextlib.ExitStack() as stack:
        sinks: list[_GifFrames | _RawFFMpegWriter] = []
        gifs: list[tuple[_GifFrames, Path]] = []
        for dest, fmt in zip(dests, fmts, strict=True):
            tmp = stack.enter_context(atomic_path(dest))
            if fmt == "gif":
                gif = _GifFrames(int(fps))
                sinks.append(gif)
                gifs.append((gif, tmp))
            else:
                writer = _RawFFMpegWriter(
                    fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"]
                )
                # entered after its temporary file: ffmpeg finishes before the rename
                stack.enter_context(writer.saving(anim.fig, str(tmp), dpi))
                sinks.append(writer)
        size = anim.fig.canvas.get_width_height()
        for frame in anim.frames(idx):
            for sink in sinks:
                sink.add(frame, size)
        for gif, tmp in gifs:
            gif.save(tmp)
    return [
        AnimationFile(
            path=dest,
            format=fmt,
            frames=int(idx.size),
            fps=int(fps),
            waypoints=idx,
            formations=tuple(anim.formation(int(k)) for k in idx) if anim.intercell else (),
            captions=tuple(anim.caption(int(k)) for k in idx),
            contacts=tuple(tuple(v + 1 for v in anim.contact_vertices(int(k))) for k in idx),
        )
        for dest, fmt in zip(dests, fmts, strict=True)
    ]


class _GifFrames:
    """The frames of a GIF in one palette of exact colours.

    The frames are flat colours and their anti-aliased edges: a colour gets a palette
    entry the first time it covers :data:`GIF_SLOT_PIXELS` pixels of a frame (the first
    frame's most common colours first, :data:`GIF_LATE_SLOTS` entries kept for colours
    that appear later, such as a transition's highlight), and a pixel of any other colour
    takes the nearest entry. One palette for every frame: no colour flickers between
    frames, the GIF stores only what changes, and no frame is quantised anew. Frames
    are drawn opaque (alpha is ignored); each lasts 1/fps s, and the GIF loops.
    """

    def __init__(self, fps: int) -> None:
        self.fps = fps
        self.frames: list[Image.Image] = []
        self.colours = np.zeros((0, 3), dtype=np.int64)  # the palette, in slot order
        self._slot: NDArray[np.uint16] | None = None  # packed RGB -> slot, or _NO_SLOT

    def add(self, rgba: memoryview, size: tuple[int, int]) -> None:
        a = np.frombuffer(rgba, dtype=np.uint8).reshape(-1, 4)
        packed = (a[:, 0].astype(np.int32) << 16) | (a[:, 1].astype(np.int32) << 8) | a[:, 2]
        if self._slot is None:
            self._slot = np.full(1 << 24, _NO_SLOT, dtype=np.uint16)
        slot = self._slot
        idx = slot[packed]
        new = idx == _NO_SLOT
        if new.any():
            vals, counts = np.unique(packed[new], return_counts=True)
            order = np.argsort(-counts, kind="stable")
            vals, counts = vals[order], counts[order]
            room = GIF_COLOURS - len(self.colours) - (GIF_LATE_SLOTS if not self.frames else 0)
            take = vals[(counts >= GIF_SLOT_PIXELS) | (not self.frames)][: max(room, 0)]
            if take.size:
                slot[take] = np.arange(len(self.colours), len(self.colours) + take.size)
                self.colours = np.concatenate([self.colours, _unpack(take)])
            rest = vals[slot[vals] == _NO_SLOT]
            if rest.size:  # the nearest entry, for good
                d = ((_unpack(rest)[:, None, :] - self.colours[None, :, :]) ** 2).sum(-1)
                slot[rest] = np.argmin(d, axis=1)
            idx = slot[packed]
        w, h = size
        self.frames.append(Image.frombytes("P", (w, h), idx.astype(np.uint8).tobytes()))

    def save(self, path: Path) -> None:
        palette = np.zeros((GIF_COLOURS, 3), dtype=np.uint8)
        palette[: len(self.colours)] = self.colours
        flat = palette.ravel().tolist()
        for im in self.frames:
            im.putpalette(flat)
        self.frames[0].save(
            path,
            format="GIF",
            save_all=True,
            append_images=self.frames[1:],
            duration=int(1000 / self.fps),
            loop=0,
        )


#: Entries of a GIF palette; those kept free after the first frame; the pixels a colour
#: of a frame must cover to get an entry of its own.
GIF_COLOURS: Final = 256
GIF_LATE_SLOTS: Final = 48
GIF_SLOT_PIXELS: Final = 24
_NO_SLOT: Final = 0xFFFF


def _unpack(packed: NDArray[Any]) -> NDArray[np.int64]:
    """Packed 0xRRGGBB colours as (n, 3) integers."""
    v = np.asarray(packed, dtype=np.int64)
    return np.stack([(v >> 16) & 255, (v >> 8) & 255, v & 255], axis=-1)


class _RawFFMpegWriter(FFMpegWriter):
    """matplotlib's ffmpeg writer, fed frames already drawn (RGBA, the frame size)."""

    def add(self, rgba: memoryview, size: tuple[int, int]) -> None:
        proc: Any = getattr(self, "_proc")  # noqa: B009 - MovieWriter's ffmpeg process
        proc.stdin.write(rgba)
