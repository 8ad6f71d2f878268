"""Animations of a plan: the hand executing a planned path, as a GIF (or an MP4 with ffmpeg).

Each frame shows, at one waypoint of a :class:`~dexplan.planning.Plan`, the hand and
the object with the contact forces on the object as arrows scaled by magnitude (one
scale for the whole animation, named in the frame) and the object's weight, the
current mu_max, velocity margin, normal forces and joint torques as text, and the
path in joint space with the current point. The values are the path's own (for its
direction of motion), as in ``plan.json``.

Figures use matplotlib's object-oriented API (a :class:`~matplotlib.figure.Figure`
on a :class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`, no ``pyplot``);
frames are written with matplotlib's Pillow writer (GIF) or ffmpeg writer (MP4),
through a temporary file renamed into place.
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
from matplotlib.animation import FFMpegWriter, PillowWriter
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from numpy.typing import NDArray

from dexplan._io import atomic_path
from dexplan.errors import ConfigurationError
from dexplan.maps import MapSet
from dexplan.mechanics import check_sheet
from dexplan.model import Scene
from dexplan.planning import Plan
from dexplan.plotting._common import (
    FONT_LABEL,
    FONT_LEGEND,
    FONT_TEXT,
    FONT_TITLE,
    LABEL_COLOURS,
    angle_axes,
    grid_extent,
    nice_step,
    show_grid,
)
from dexplan.plotting.scene_artist import (
    ANIMATION_STYLE,
    COLOURS,
    Placement,
    SceneArtist,
    arrow_tails,
    place_scene,
)

__all__ = [
    "ANIMATION_FORMATS",
    "DEFAULT_DPI",
    "DEFAULT_FPS",
    "MAX_FRAMES",
    "AnimationFile",
    "animation_format",
    "animation_frame",
    "frame_indices",
    "save_animation",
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

#: The force scale: this percentile along the path of the largest contact force (or
#: the weight, if larger) is drawn FORCE_ARROW_FRACTION of the drawing's size.
FORCE_PERCENTILE: Final = 90.0
FORCE_ARROW_FRACTION: Final = 0.25
#: Arrows longer than this fraction of the drawing are shortened to it (and dashed).
ARROW_CAP_FRACTION: Final = 0.5
#: Room around the drawing and around the path in joint space (fraction of the span).
VIEW_PAD: Final = 0.06
PATH_PAD: Final = 0.15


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
    """

    path: Path
    format: str
    frames: int
    fps: int
    waypoints: NDArray[np.int64]

    @property
    def duration_s(self) -> float:
        """Length of the animation in seconds."""
        return self.frames / self.fps


def frame_indices(path: Plan, max_frames: int = MAX_FRAMES) -> NDArray[np.int64]:
    """Waypoints shown by the frames: all of them, or ``max_frames`` spread evenly by arc
    length (the first and the last always included, none twice).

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
    return np.unique(idx).astype(np.int64)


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


def _frames(scene: Scene, path: Plan) -> _Frames:
    """The placement of every waypoint, one force scale for the whole path (the
    :data:`FORCE_PERCENTILE` of its largest contact force, or the weight if larger, drawn
    :data:`FORCE_ARROW_FRACTION` of the drawing's size) and limits holding every frame."""
    pose_deg = np.asarray(path.pose, dtype=np.float64)
    pose = np.concatenate([pose_deg[:, :2], np.radians(pose_deg[:, 2:3])], axis=-1)
    p = place_scene(
        scene,
        np.radians(np.asarray(path.theta_deg, dtype=np.float64)),
        pose,
        path.normal_forces,
        path.tangential_forces,
    )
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
    mags = np.hypot(p.forces[..., 0], p.forces[..., 1]).max(axis=-1)
    mags = mags[np.isfinite(mags)]
    weight = float(np.hypot(*p.weight))
    typical = max(weight, float(np.percentile(mags, FORCE_PERCENTILE)) if mags.size else 0.0)
    force_per_unit = nice_step(typical / (FORCE_ARROW_FRACTION * size)) if typical > 0 else 1.0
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


def _fmt(x: float) -> str:
    if math.isinf(x):
        return "unbounded" if x > 0 else "-inf"
    return f"{x:.4g}"


class _Animator:
    """The figure and its artists; :meth:`show` moves them to one waypoint."""

    def __init__(self, scene: Scene, path: Plan, maps: MapSet | None, *, dpi: float) -> None:
        self.scene = scene
        self.path = path
        self.fr = _frames(scene, path)
        fig = Figure(figsize=(8.0, 4.3), dpi=dpi, layout="constrained")
        FigureCanvasAgg(fig)
        self.fig = fig
        hand_ax, map_ax = fig.subplots(1, 2, width_ratios=[1.25, 1.0])
        self._hand(hand_ax)
        self._joint_space(map_ax, maps)
        fig.suptitle(
            f"{path.objective} path of scene {scene.name!r}, sheet {path.sheet}, "
            f"mu = {path.mu:g} (length {path.length_deg:.4g} deg, {path.n_waypoints} waypoints)",
            fontsize=FONT_TITLE,
        )
        self.show(0)
        # lay out once, then keep the layout: changing texts must not move the panels
        fig.canvas.draw()
        fig.set_layout_engine("none")

    def _hand(self, ax: Axes) -> None:
        fr = self.fr
        ax.set_xlim(*fr.xlim)
        ax.set_ylim(*fr.ylim)
        ax.set_aspect("equal", adjustable="box")
        ax.tick_params(labelsize=FONT_TEXT - 1)
        ax.set_xlabel("x", fontsize=FONT_TEXT)
        ax.set_ylabel("y", fontsize=FONT_TEXT)
        self.artist = SceneArtist(
            ax,
            self.scene,
            size=fr.size,
            force_per_unit=fr.force_per_unit,
            style=ANIMATION_STYLE,
            arrow_cap=fr.cap,
        )
        self.info = ax.set_title(" \n ", fontsize=FONT_TEXT, family="monospace", loc="left")
        ax.legend(
            handles=[
                self.artist.force_handle(
                    f"contact force on the object (1 unit = {fr.force_per_unit:g} N)"
                ),
                self.artist.weight_handle("weight (same scale)"),
            ],
            loc="upper center",
            bbox_to_anchor=(0.5, -0.13),
            fontsize=FONT_LEGEND - 1,
            frameon=False,
            ncols=1,
        )

    def _joint_space(self, ax: Axes, maps: MapSet | None) -> None:
        th = np.asarray(self.path.theta_deg, dtype=np.float64)
        if maps is not None:
            sm = maps.sheets[check_sheet(self.path.sheet)]
            codes = sorted(LABEL_COLOURS)
            show_grid(
                ax,
                maps,
                sm.label,
                cmap=ListedColormap([LABEL_COLOURS[c] for c in codes]),
                norm=BoundaryNorm(np.arange(0.5, len(codes) + 1.0), len(codes)),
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
            ax.legend(
                handles=[
                    Patch(facecolor=LABEL_COLOURS[4], label="valid"),
                    Patch(facecolor=LABEL_COLOURS[3], label="unstable"),
                    Patch(facecolor=LABEL_COLOURS[1], edgecolor="0.6", label="infeasible"),
                ],
                loc="lower right",
                fontsize=FONT_LEGEND - 1,
                framealpha=0.9,
            )
        else:
            ax.set_xlabel("θ1 (deg)", fontsize=FONT_TEXT)
            ax.set_ylabel("θ2 (deg)", fontsize=FONT_TEXT)
            allp = th
            left = bottom = -math.inf
            right = top = math.inf
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        half = 0.5 * float((hi - lo).max() or 1.0) * (1.0 + 2.0 * PATH_PAD)
        centre = 0.5 * (lo + hi)
        ax.set_xlim(max(centre[0] - half, left), min(centre[0] + half, right))
        ax.set_ylim(max(centre[1] - half, bottom), min(centre[1] + half, top))
        ax.tick_params(labelsize=FONT_TEXT - 1)
        ax.plot(th[:, 0], th[:, 1], color="white", lw=4.0, zorder=4)
        ax.plot(th[:, 0], th[:, 1], color="black", lw=1.8, zorder=5)
        for where, marker, name in ((th[0], "o", "I"), (th[-1], "*", "G")):
            ax.plot(*where, marker=marker, ms=9, mfc="white", mec="black", ls="none", zorder=6)
            ax.annotate(
                name,
                xy=(float(where[0]), float(where[1])),
                xytext=(7, -7) if name == "I" else (-7, 7),
                textcoords="offset points",
                ha="left" if name == "I" else "right",
                va="top" if name == "I" else "bottom",
                fontsize=FONT_LABEL,
                fontweight="bold",
                zorder=7,
            )
        (self.here,) = ax.plot(
            [],
            [],
            marker="o",
            ms=11,
            mfc=COLOURS["force"],
            mec="black",
            mew=1.5,
            ls="none",
            zorder=8,
        )
        ax.set_title(
            f"joint space, sheet {self.path.sheet}" + (": labels" if maps is not None else ""),
            fontsize=FONT_TEXT,
        )

    def show(self, k: int) -> None:
        """Move every artist to waypoint ``k``."""
        path = self.path
        self.artist.update(self.fr.placement[k])
        th = path.theta_deg[k]
        self.here.set_data([th[0]], [th[1]])
        cn = ", ".join(f"{float(c):.3g}" for c in path.normal_forces[k])
        tau = ", ".join(f"{float(t):.3g}" for t in path.joint_torques[k])
        self.info.set_text(
            f"waypoint {k + 1:>{len(str(path.n_waypoints))}}/{path.n_waypoints}  "
            f"θ = ({th[0]:6.2f}, {th[1]:6.2f})°\n"
            f"mu_max = {_fmt(float(path.mu_max[k])):<9} "
            f"margin = {float(path.velocity_margin_deg[k]):.3g}°\n"
            f"c_n = ({cn}) N\nτ = ({tau}) N m"
        )


def animation_frame(
    scene: Scene,
    path: Plan,
    waypoint: int,
    *,
    maps: MapSet | None = None,
    dpi: float = DEFAULT_DPI,
) -> Figure:
    """One frame of :func:`save_animation` as a figure: the hand at waypoint ``waypoint``
    (0-based) of ``path``, drawn exactly as in the animation.

    Raises
    ------
    ConfigurationError
        If ``waypoint`` is not a waypoint of the path.
    """
    k = int(waypoint)
    if not 0 <= k < path.n_waypoints:
        raise ConfigurationError(f"waypoint must be in 0..{path.n_waypoints - 1}, got {waypoint!r}")
    anim = _Animator(scene, path, maps, dpi=dpi)
    anim.show(k)
    return anim.fig


def save_animation(
    scene: Scene,
    path: Plan,
    out: str | Path,
    *,
    maps: MapSet | None = None,
    max_frames: int = MAX_FRAMES,
    fps: int = DEFAULT_FPS,
    dpi: float = DEFAULT_DPI,
) -> AnimationFile:
    """Write an animation of ``path`` being executed (GIF, or MP4 where ffmpeg exists).

    Parameters
    ----------
    scene : Scene
        The scene the path was planned in.
    path : Path
        A planned path (:func:`dexplan.planning.plan_path`).
    out : str or Path
        Destination ending in ``.gif`` or ``.mp4``; its folder is created if needed.
    maps : MapSet, optional
        Maps of the scene: the joint-space panel then shows the path on the label map.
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
    fmt = animation_format(out)
    if isinstance(fps, bool) or not isinstance(fps, int | np.integer) or fps <= 0:
        raise ConfigurationError(f"fps must be a positive whole number, got {fps!r}")
    if not (math.isfinite(dpi) and dpi > 0):
        raise ConfigurationError(f"dpi must be a positive number, got {dpi!r}")
    idx = frame_indices(path, max_frames)
    anim = _Animator(scene, path, maps, dpi=dpi)
    writer: Any
    if fmt == "gif":
        writer = PillowWriter(fps=fps)
    else:
        writer = FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
    dest = Path(out)
    with atomic_path(dest) as tmp, writer.saving(anim.fig, str(tmp), dpi):
        for k in idx:
            anim.show(int(k))
            writer.grab_frame()
    return AnimationFile(path=dest, format=fmt, frames=int(idx.size), fps=int(fps), waypoints=idx)
