"""Figure of the hand and the object at one configuration (the paper's figure 1)."""

from __future__ import annotations

import math
from typing import Any, Final

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon
from numpy.typing import NDArray

from dexplan.errors import ConfigurationError
from dexplan.mechanics import contact_frames
from dexplan.mechanics import LABEL_NAMES, GraspAnalysis
from dexplan.plotting._common import (
    FONT_LABEL,
    FONT_LEGEND,
    FONT_TEXT,
    FONT_TITLE,
    new_figure,
    nice_step,
)
from dexplan.model import Scene

__all__ = ["draw_configuration"]

Array = NDArray[np.float64]

HAND_COLOUR: Final = "#3a3a3a"
OBJECT_FACE: Final = "#f6dfb0"
NORMAL_COLOUR: Final = "#0072b2"
FORCE_COLOUR: Final = "#d55e00"
GRAVITY_COLOUR: Final = "#009e73"

#: Longest force arrow as a fraction of the drawing's size (before rounding the scale).
FORCE_ARROW_FRACTION: Final = 0.3
#: Length of the contact-normal arrows as a fraction of the drawing's size.
NORMAL_ARROW_FRACTION: Final = 0.09
#: Approximate width of the drawing area in points, to size arrow heads.
_AXES_WIDTH_PT: Final = 6.0 * 72


def _root_figure(ax: Axes) -> Figure:
    fb = ax.figure
    return fb if isinstance(fb, Figure) else fb.figure


def _arrow(ax: Axes, tail: Array, head: Array, colour: str, lw: float, ppu: float) -> None:
    """A straight arrow in data coordinates; its head never longer than half the arrow."""
    length_pt = float(np.hypot(*(head - tail))) * ppu
    if not math.isfinite(length_pt) or length_pt < 1.0:
        return
    ax.annotate(
        "",
        xy=(float(head[0]), float(head[1])),
        xytext=(float(tail[0]), float(tail[1])),
        arrowprops={
            "arrowstyle": "-|>",
            "color": colour,
            "lw": lw,
            "shrinkA": 0.0,
            "shrinkB": 0.0,
            "mutation_scale": min(16.0, 0.6 * length_pt),
        },
        zorder=6,
    )


def _align(u: Array) -> dict[str, Any]:
    ha = "left" if u[0] > 0.35 else "right" if u[0] < -0.35 else "center"
    va = "bottom" if u[1] > 0.35 else "top" if u[1] < -0.35 else "center"
    return {"ha": ha, "va": va}


def _fmt_force(x: float) -> str:
    return "0" if x == 0 else f"{x:.4g}"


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
    each contact (fixed length), the contact force on the object
    ``c_n n + c_t t`` as an arrow ending at the contact (to the scale named in
    the legend) and the object's weight as an arrow ending at the centre of mass
    (same scale).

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
    theta = np.asarray(analysis.theta, dtype=np.float64)
    if theta.shape != (scene.n_joints,):
        raise ConfigurationError(
            f"draw_configuration needs the analysis of one configuration (theta of shape "
            f"({scene.n_joints},)), got theta of shape {theta.shape}"
        )
    pose = np.asarray(analysis.pose, dtype=np.float64)
    has_pose = bool(np.all(np.isfinite(pose)))
    label = int(analysis.label)

    # --- geometry, and the drawing's size from the hand and the object
    palm = scene.palm
    dirs = [np.array([math.cos(t), math.sin(t)]) for t in theta]
    tips = [f.joint + f.length * dirs[j] for j, f in enumerate(scene.fingers)]
    pts = [palm.start, palm.end, *(f.joint for f in scene.fingers), *tips]
    obj = scene.object
    world = np.empty((0, 2))
    com = np.full(2, np.nan)
    if has_pose:
        c, s = math.cos(pose[2]), math.sin(pose[2])
        com = pose[:2]
        world = com + obj.offsets @ np.array([[c, -s], [s, c]]).T
        pts.extend(world)
    size = float(np.ptp(np.array(pts), axis=0).max()) or 1.0
    palm_n = palm.side_sign * np.array([-palm.direction[1], palm.direction[0]])
    back = -0.05 * size * palm_n  # the palm's back (hatched), away from the object
    palm_text = palm.start + 0.12 * (palm.end - palm.start) + 2.6 * back
    tip_text = [tips[j] + 0.03 * size * dirs[j] for j in range(scene.n_joints)]
    tip_labels = [
        f"{f.name}\nθ{j + 1} = {math.degrees(theta[j]):.1f}°" for j, f in enumerate(scene.fingers)
    ]
    # room for the tip labels: their boxes, estimated in data units for a drawing
    # about 1.3 sizes wide on _AXES_WIDTH_PT points
    pt = 1.3 * size / _AXES_WIDTH_PT
    text_pts = [palm_text]
    for t, d, lab in zip(tip_text, dirs, tip_labels, strict=True):
        text_pts.extend(_text_box(t, lab, _align(d), FONT_TEXT * pt))

    # --- force scale: the longest arrow (contact force or weight) ~ FORCE_ARROW_FRACTION
    cn = np.asarray(analysis.normal_forces, dtype=np.float64)
    ct = np.asarray(analysis.tangential_forces, dtype=np.float64)
    weight = obj.mass * scene.gravity.vector
    mags = [float(np.hypot(*weight))]
    normals = contact_frames(scene, theta).normal
    cpts = np.asarray(analysis.contact_points, dtype=np.float64)
    ln = NORMAL_ARROW_FRACTION * size
    forces = np.zeros((scene.n_contacts, 2))
    vertex_text = np.empty((0, 2))
    if has_pose:
        tangents = np.stack([-normals[:, 1], normals[:, 0]], axis=-1)
        forces = np.nan_to_num(cn[:, None] * normals + ct[:, None] * tangents)
        mags.extend(np.hypot(forces[:, 0], forces[:, 1]).tolist())
    force_per_unit = nice_step(max(mags) / (FORCE_ARROW_FRACTION * size))
    scale = 1.0 / force_per_unit  # length per unit force
    if has_pose:
        vertex_text = _vertex_label_positions(
            scene, world, com, normals, forces, size, weight_tail=com - scale * weight
        )
    if has_pose:
        pts.extend(cpts + ln * normals)
        pts.extend(cpts - scale * forces)
        pts.append(com - scale * weight)
        text_pts.extend(vertex_text)
    allp = np.vstack([np.array(pts), np.array(text_pts)])
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = hi - lo
    pad = 0.06 * float(span.max())
    xlim = (float(lo[0] - pad), float(hi[0] + pad))
    ylim = (float(lo[1] - pad), float(hi[1] + pad))

    own_figure = ax is None
    xs, ys = xlim[1] - xlim[0], ylim[1] - ylim[0]
    portrait = ys > xs
    if ax is None:
        # size the figure so that the equal-aspect box fills its slot (at most 6.4 in
        # wide and 7.2 in high), with room for the title and for the legend beside a
        # tall drawing or below a wide one
        box_w = min(6.4, 7.2 * xs / ys)
        box_h = box_w * ys / xs
        legend_w = 4.6 if has_pose and portrait else 0.0
        legend_h = 0.5 * (2 + scene.n_contacts) / 2 + 0.3 if has_pose and not portrait else 0.0
        fig = new_figure(box_w + 1.2 + legend_w, box_h + 1.6 + legend_h)
        ax = fig.subplots()
    else:
        fig = _root_figure(ax)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal", adjustable="box")
    ppu = _AXES_WIDTH_PT / (xlim[1] - xlim[0])

    # --- palm: thick segment, hatched on the side away from the object
    ax.add_patch(
        Polygon(
            np.array([palm.start, palm.end, palm.end + back, palm.start + back]),
            closed=True,
            facecolor="none",
            edgecolor="0.45",
            hatch="///",
            lw=0.0,
            zorder=1,
        )
    )
    ax.plot(
        *np.array([palm.start, palm.end]).T,
        color=HAND_COLOUR,
        lw=7,
        zorder=2,
        solid_capstyle="butt",
    )
    ax.text(
        float(palm_text[0]),
        float(palm_text[1]),
        "palm",
        fontsize=FONT_TEXT,
        ha="center",
        va="center",
        zorder=7,
    )

    # --- fingers: link, joint circle, name and angle at the tip
    for j, f in enumerate(scene.fingers):
        ax.plot(
            *np.array([f.joint, tips[j]]).T,
            color=HAND_COLOUR,
            lw=4.5,
            zorder=2,
            solid_capstyle="round",
        )
        ax.add_patch(
            Circle(
                tuple(f.joint),
                0.025 * size,
                facecolor="white",
                edgecolor=HAND_COLOUR,
                lw=2.0,
                zorder=5,
            )
        )
        ax.text(
            float(tip_text[j][0]),
            float(tip_text[j][1]),
            tip_labels[j],
            fontsize=FONT_TEXT,
            zorder=7,
            **_align(dirs[j]),
        )

    if has_pose:
        ax.add_patch(
            Polygon(world, closed=True, facecolor=OBJECT_FACE, edgecolor="black", lw=1.6, zorder=3)
        )
        for k, v in enumerate(vertex_text):
            ax.text(
                float(v[0]),
                float(v[1]),
                str(k + 1),
                fontsize=FONT_LABEL,
                fontweight="bold",
                ha="center",
                va="center",
                zorder=7,
                bbox={
                    "boxstyle": "round,pad=0.12",
                    "facecolor": "white",
                    "edgecolor": "none",
                    "alpha": 0.8,
                },
            )
        ax.plot(*com, marker="o", ms=9, mfc="white", mec="black", mew=1.5, zorder=7, ls="none")
        ax.plot(*com, marker="+", ms=9, color="black", mew=1.5, zorder=8, ls="none")
        ax.plot(*cpts.T, marker="o", ms=5, color="black", ls="none", zorder=7)
        for i in range(scene.n_contacts):
            _arrow(ax, cpts[i], cpts[i] + ln * normals[i], NORMAL_COLOUR, 1.6, ppu)
            _arrow(ax, cpts[i] - scale * forces[i], cpts[i], FORCE_COLOUR, 2.6, ppu)
        _arrow(ax, com - scale * weight, com, GRAVITY_COLOUR, 2.6, ppu)
        handles = [
            Line2D(
                [],
                [],
                color=NORMAL_COLOUR,
                lw=1.6,
                marker=">",
                ms=7,
                label="contact normal n (unit, fixed length)",
            ),
            Line2D(
                [],
                [],
                color=FORCE_COLOUR,
                lw=2.6,
                marker=">",
                ms=8,
                label=f"contact force c_n n + c_t t on the object,\n"
                f"ending at the contact: 1 length unit = {force_per_unit:g} N",
            ),
        ]
        for i, ci in enumerate(scene.contacts):
            handles.append(
                Line2D(
                    [],
                    [],
                    ls="none",
                    label=f"{i + 1}: vertex {ci.vertex + 1} on {ci.link}:\n"
                    f"c_n = {_fmt_force(float(cn[i]))} N, c_t = {_fmt_force(float(ct[i]))} N",
                )
            )
        handles += [
            Line2D(
                [],
                [],
                color=GRAVITY_COLOUR,
                lw=2.6,
                marker="v",
                ms=8,
                label=f"weight m g = {float(np.hypot(*weight)):.4g} N, ending at the\n"
                "centre of mass (same scale)",
            ),
            Line2D(
                [],
                [],
                marker="o",
                ms=9,
                mfc="white",
                mec="black",
                ls="none",
                label="centre of mass",
            ),
        ]
        common: dict[str, Any] = {
            "handles": handles,
            "fontsize": FONT_LEGEND,
            "frameon": False,
            "handlelength": 2.5,
            "labelspacing": 0.9,
        }
        if own_figure:
            if portrait:
                fig.legend(loc="outside right upper", ncols=1, **common)
            else:
                fig.legend(loc="outside lower center", ncols=2, **common)
        else:
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncols=2, **common)

    ax.set_xlabel("x (scene length units)", fontsize=FONT_LABEL)
    ax.set_ylabel("y (scene length units)", fontsize=FONT_LABEL)
    ax.tick_params(labelsize=FONT_TEXT)
    deg = ", ".join(f"{math.degrees(t):.1f}" for t in theta)
    head = title if title is not None else f"Grasp configuration (paper fig. 1): {scene.name!r}"
    if has_pose:
        state = f"theta = ({deg}) deg, sheet {analysis.sheet}: label {label} {LABEL_NAMES[label]}"
        if analysis.mu > 0:
            w = ", ".join(f"{float(x):.3g}" for x in np.asarray(analysis.joint_velocity))
            state += f"\nforces at mu = {analysis.mu:g} (3S mode, joint velocity ({w}))"
    else:
        state = f"theta = ({deg}) deg: no pose on sheet {analysis.sheet}"
    ax.set_title(f"{head}\n{state}", fontsize=FONT_TITLE)
    return fig


def _vertex_label_positions(
    scene: Scene,
    world: Array,
    com: Array,
    normals: Array,
    forces: Array,
    size: float,
    *,
    weight_tail: Array,
) -> Array:
    """Where to write each vertex's number: outward from the centre of mass (moved
    sideways if that is on the weight arrow), except at contacts, where it goes beside
    the link on the far side from the object and away from the force arrow (which
    ends at the contact from outside)."""
    out = world + 0.05 * size * _unit_rows(world - com)
    seg = com - weight_tail
    seg_len2 = float(seg @ seg)
    if seg_len2 > 0:
        side = np.array([-seg[1], seg[0]]) / math.sqrt(seg_len2)
        s = np.clip(((out - weight_tail) @ seg) / seg_len2, 0.0, 1.0)
        gap = np.hypot(*(out - (weight_tail + s[:, None] * seg)).T)
        for k in np.flatnonzero(gap < 0.04 * size):
            sign = 1.0 if float((world[k] - com) @ side) >= 0 else -1.0
            out[k] = world[k] + 0.05 * size * sign * side
    for i, c in enumerate(scene.contacts):
        v = world[c.vertex]
        n = normals[i]
        u = np.array([n[1], -n[0]])  # along the link
        along = float(forces[i] @ u)
        if abs(along) <= 1e-9 * (float(np.hypot(*forces[i])) + 1.0):
            along = float((v - com) @ u)
        towards = 1.0 if along >= 0 else -1.0
        d = 0.75 * towards * u - 0.65 * n
        out[c.vertex] = v + 0.06 * size * d / float(np.hypot(*d))
    return out


def _text_box(at: Array, text: str, align: dict[str, Any], em: float) -> list[Array]:
    """Two opposite corners of the box of ``text`` placed at ``at`` with ``align``
    (``em``: the font size in data units; a character is about 0.6 em wide)."""
    lines = text.split("\n")
    w = 0.62 * em * max(len(line) for line in lines)
    h = 1.25 * em * len(lines)
    x0 = {"left": 0.0, "center": -0.5, "right": -1.0}[align["ha"]] * w
    y0 = {"bottom": 0.0, "center": -0.5, "top": -1.0}[align["va"]] * h
    return [at + np.array([x0, y0]), at + np.array([x0 + w, y0 + h])]


def _unit_rows(v: Any) -> Array:
    a = np.asarray(v, dtype=np.float64)
    n = np.hypot(a[..., 0], a[..., 1])[..., None]
    return np.divide(a, n, out=np.zeros_like(a), where=n > 0)
