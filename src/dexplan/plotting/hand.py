"""Figure of the hand and the object at one configuration (the paper's figure 1).

The drawing itself is :class:`~dexplan.plotting.scene_artist.SceneArtist`'s (the one
drawer of the hand, shared with the animation); this module sizes the view and the
figure around it, and adds the legend and the title.
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from numpy.typing import NDArray

from dexplan.errors import ConfigurationError
from dexplan.mechanics import LABEL_NAMES, VALID, GraspAnalysis, why_invalid
from dexplan.model import Scene
from dexplan.plotting._common import (
    FONT_LABEL,
    FONT_LEGEND,
    FONT_TEXT,
    FONT_TITLE,
    new_figure,
)
from dexplan.plotting.scene_artist import (
    FIGURE_STYLE,
    Placement,
    SceneArtist,
    arrow_tails,
    force_scale,
    palm_label_position,
    place_scene,
    text_alignment,
    tip_label_positions,
    tip_labels,
    vertex_label_positions,
)

__all__ = ["draw_configuration"]

Array = NDArray[np.float64]

#: Force arrows longer than this fraction of the drawing's size are shortened to it and
#: dashed (the force scale is the scene's, :func:`~dexplan.plotting.scene_artist.force_scale`).
ARROW_CAP_FRACTION: Final = 0.6
#: Room around everything drawn (fraction of the span).
VIEW_PAD: Final = 0.06


@dataclass(frozen=True)
class _View:
    """The drawing's limits, size, force scale and arrow cap."""

    xlim: tuple[float, float]
    ylim: tuple[float, float]
    size: float
    force_per_unit: float
    cap: float

    @property
    def portrait(self) -> bool:
        """Taller than wide."""
        return (self.ylim[1] - self.ylim[0]) > (self.xlim[1] - self.xlim[0])


def _root_figure(ax: Axes) -> Figure:
    fb = ax.figure
    return fb if isinstance(fb, Figure) else fb.figure


def _fmt_force(x: float) -> str:
    return "0" if x == 0 else f"{x:.4g}"


def _single(scene: Scene, analysis: GraspAnalysis) -> Placement:
    """The placement of the analysis's one configuration (raise for a batch)."""
    theta = np.asarray(analysis.theta, dtype=np.float64)
    if theta.shape != (scene.n_joints,):
        raise ConfigurationError(
            f"draw_configuration needs the analysis of one configuration (theta of shape "
            f"({scene.n_joints},)), got theta of shape {theta.shape}"
        )
    pose = np.asarray(analysis.pose, dtype=np.float64)
    if not np.all(np.isfinite(pose)):
        pose = np.full(3, np.nan)
    return place_scene(
        scene,
        theta,
        pose,
        np.nan_to_num(np.asarray(analysis.normal_forces, dtype=np.float64)),
        np.nan_to_num(np.asarray(analysis.tangential_forces, dtype=np.float64)),
    )


def _text_box(at: Array, text: str, align: dict[str, Any], em: float) -> list[Array]:
    """Two opposite corners of the box of ``text`` placed at ``at`` with ``align``
    (``em``: the font size in data units; a character is about 0.6 em wide)."""
    lines = text.split("\n")
    w = 0.62 * em * max(len(line) for line in lines)
    h = 1.25 * em * len(lines)
    x0 = {"left": 0.0, "center": -0.5, "right": -1.0}[align["ha"]] * w
    y0 = {"bottom": 0.0, "center": -0.5, "top": -1.0}[align["va"]] * h
    return [at + np.array([x0, y0]), at + np.array([x0 + w, y0 + h])]


def _view(scene: Scene, p: Placement) -> _View:
    """Limits that hold the hand, the object, every arrow and every label; the size of
    the drawing (the hand and the object); the force scale is the scene's (the same in
    every drawing of it), arrows beyond :data:`ARROW_CAP_FRACTION` of the size shortened."""
    style = FIGURE_STYLE
    palm = scene.palm
    pts = [palm.start, palm.end, *(f.joint for f in scene.fingers), *p.tips]
    if p.has_pose:
        pts.extend(p.vertices)
    size = float(np.ptp(np.array(pts), axis=0).max()) or 1.0
    # room for the labels: their boxes, estimated in data units for a drawing about
    # 1.3 sizes wide on style.axes_width_pt points
    em = FONT_TEXT * 1.3 * size / style.axes_width_pt
    text_pts = [palm_label_position(scene, size, style)]
    at = tip_label_positions(p, size)
    for xy, u, label in zip(at, p.directions, tip_labels(scene, p), strict=True):
        text_pts.extend(_text_box(xy, label, text_alignment(u), em))
    force_per_unit = force_scale(scene)
    cap = ARROW_CAP_FRACTION * size
    if p.has_pose:
        tails, weight_tail = arrow_tails(p, force_per_unit, cap)
        pts.extend(p.contacts + style.normal_length * size * p.normals)
        pts.extend(p.contacts + style.tangent_length * size * p.tangents)
        pts.extend(tails)
        pts.append(weight_tail)
        labels = vertex_label_positions(
            scene, p, size, style=style, weight_tail=weight_tail, force_tails=tails
        )
        text_pts.extend(labels)
    allp = np.vstack([np.array(pts), np.array(text_pts)])
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = VIEW_PAD * float((hi - lo).max())
    return _View(
        xlim=(float(lo[0] - pad), float(hi[0] + pad)),
        ylim=(float(lo[1] - pad), float(hi[1] + pad)),
        size=size,
        force_per_unit=force_per_unit,
        cap=cap,
    )


def _new_axes(view: _View, *, has_pose: bool, n_contacts: int) -> Axes:
    """Axes in a new figure sized so that the equal-aspect box fills its slot (at most
    6.4 in wide and 7.2 in high), with room for the title and for the legend beside a
    tall drawing or below a wide one."""
    xs = view.xlim[1] - view.xlim[0]
    ys = view.ylim[1] - view.ylim[0]
    box_w = min(6.4, 7.2 * xs / ys)
    box_h = box_w * ys / xs
    legend_w = 4.6 if has_pose and view.portrait else 0.0
    legend_h = 0.5 * (3 + n_contacts) / 2 + 0.3 if has_pose and not view.portrait else 0.0
    fig = new_figure(box_w + 1.2 + legend_w, box_h + 1.6 + legend_h)
    return fig.subplots()


def _legend(
    ax: Axes,
    artist: SceneArtist,
    scene: Scene,
    analysis: GraspAnalysis,
    view: _View,
    *,
    own_figure: bool,
) -> None:
    """What the arrows are, the forces at each contact and the force scale."""
    cn = np.asarray(analysis.normal_forces, dtype=np.float64)
    ct = np.asarray(analysis.tangential_forces, dtype=np.float64)
    weight = float(np.hypot(*(scene.object.mass * scene.gravity.vector)))
    handles: list[Line2D] = [
        artist.normal_handle("contact normal n (unit, fixed length)"),
        artist.tangent_handle("contact tangent t = J n (n turned +90°):\nxi and c_t > 0 along t"),
        artist.force_handle(
            "contact force c_n n + c_t t on the object,\n"
            f"ending at the contact: 1 length unit = {view.force_per_unit:g} N\n"
            "(the scene's scale; dashed: shortened)"
        ),
    ]
    for i, c in enumerate(scene.contacts):
        handles.append(
            Line2D(
                [],
                [],
                ls="none",
                label=f"{i + 1}: {c.describe()}:\n"
                f"c_n = {_fmt_force(float(cn[i]))} N, c_t = {_fmt_force(float(ct[i]))} N",
            )
        )
    handles += [
        artist.weight_handle(
            f"weight m g = {weight:.4g} N, ending at the\ncentre of mass (same scale)"
        ),
        artist.com_handle(),
    ]
    common: dict[str, Any] = {
        "handles": handles,
        "fontsize": FONT_LEGEND,
        "frameon": False,
        "handlelength": 2.5,
        "labelspacing": 0.9,
    }
    if not own_figure:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncols=2, **common)
    elif view.portrait:
        _root_figure(ax).legend(loc="outside right upper", ncols=1, **common)
    else:
        _root_figure(ax).legend(loc="outside lower center", ncols=2, **common)


def _title(scene: Scene, analysis: GraspAnalysis, head: str | None, *, has_pose: bool) -> str:
    theta = np.asarray(analysis.theta, dtype=np.float64)
    deg = ", ".join(f"{math.degrees(t):.1f}" for t in theta)
    first = head if head is not None else f"Grasp configuration (paper fig. 1): {scene.name!r}"
    label = int(analysis.label)
    reason = ""
    if not has_pose or label != VALID:
        why = why_invalid(scene, np.degrees(theta), sheet=str(analysis.sheet))
        reason = "\n" + "\n".join(textwrap.wrap(why, 90))
    if not has_pose:
        return (
            f"{first}\ntheta = ({deg}) deg: no pose on sheet {analysis.sheet}: no object angle "
            "puts the three contact vertices\non their links' lines at once "
            "(|C| > rho in docs/mechanics.md)" + ("" if "no pose on sheet" in reason else reason)
        )
    state = f"theta = ({deg}) deg, sheet {analysis.sheet}: label {label} {LABEL_NAMES[label]}"
    state += reason
    if analysis.mu > 0:
        w = ", ".join(f"{float(x):.3g}" for x in np.asarray(analysis.joint_velocity))
        state += f"\nforces at mu = {analysis.mu:g} (3S mode, joint velocity ({w}))"
    return f"{first}\n{state}"


def draw_configuration(
    scene: Scene,
    analysis: GraspAnalysis,
    *,
    ax: Axes | None = None,
    title: str | None = None,
) -> Figure:
    """The paper's figure 1 at one configuration: hand, object, normals and forces.

    Draws the palm (thick, hatched on its back), each finger as a link of length
    L_j from its joint (circle) at angle theta_j, the object polygon at the pose
    with its vertices numbered from 1, its centre of mass, a unit contact normal at
    each contact (fixed length), the unit contact tangent ``t = J n`` (thin, open head,
    labelled t: the signs of xi and c_t are read along it), the contact force on the object
    ``c_n n + c_t t`` as an arrow ending at the contact (to the scene's one force
    scale, :func:`~dexplan.plotting.scene_artist.force_scale`, named in the legend)
    and the object's weight as an arrow ending at the centre of mass (same scale). The
    title gives why a configuration that is not valid is not (or has no pose), from
    :func:`dexplan.mechanics.why_invalid`.

    Parameters
    ----------
    scene : Scene
    analysis : GraspAnalysis
        The analysis of a single configuration (0-d batch:
        ``analysis.theta.shape == (2,)``), e.g.
        ``analyse(scene, np.radians([105, 75]), sheet="+")``.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into (default: a new figure).
    title : str, optional
        First line of the title (default: the scene's name). The second line always
        gives theta in degrees, the sheet and the label.

    Returns
    -------
    matplotlib.figure.Figure
        The (root) figure that holds the axes.

    Raises
    ------
    ConfigurationError
        If ``analysis`` is not a single configuration.
    """
    p = _single(scene, analysis)
    has_pose = bool(p.has_pose)
    view = _view(scene, p)
    own_figure = ax is None
    if ax is None:
        ax = _new_axes(view, has_pose=has_pose, n_contacts=scene.n_contacts)
    ax.set_xlim(*view.xlim)
    ax.set_ylim(*view.ylim)
    ax.set_aspect("equal", adjustable="box")
    artist = SceneArtist(
        ax,
        scene,
        size=view.size,
        force_per_unit=view.force_per_unit,
        style=FIGURE_STYLE,
        arrow_cap=view.cap,
    )
    artist.update(p)
    if has_pose:
        _legend(ax, artist, scene, analysis, view, own_figure=own_figure)
    ax.set_xlabel("x (scene length units)", fontsize=FONT_LABEL)
    ax.set_ylabel("y (scene length units)", fontsize=FONT_LABEL)
    ax.tick_params(labelsize=FONT_TEXT)
    ax.set_title(_title(scene, analysis, title, has_pose=has_pose), fontsize=FONT_TITLE)
    return _root_figure(ax)
