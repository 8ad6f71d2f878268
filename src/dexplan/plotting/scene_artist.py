"""The one drawer of the hand and the object: every figure and the animation use it.

Two parts:

* :func:`place_scene` - where everything goes, for a batch of configurations: finger
  tips from the hand's link frames, object vertices by
  :func:`dexplan.mechanics.world_points` (the code base's one rigid transform), contact
  points and normals from :func:`~dexplan.mechanics.contact_points` and
  :func:`~dexplan.mechanics.contact_frames`, and the contact forces on the object. No
  matplotlib: the explorer page's data uses it too.
* :class:`SceneArtist` - the matplotlib artists of one axes (palm, fingers, joints,
  object polygon, vertex numbers, centre of mass, contact points, normals, force and
  weight arrows), made once and moved to a configuration by :meth:`SceneArtist.update`.
  A still figure updates once; the animation updates the same artists for every frame.

The look of a full figure and of an animation frame differ only in sizes
(:class:`SceneStyle`: :data:`FIGURE_STYLE`, :data:`ANIMATION_STYLE`).

Examples
--------
>>> import numpy as np
>>> from matplotlib.figure import Figure
>>> from dexplan.mechanics import analyse
>>> from dexplan.model import default_scene
>>> scene = default_scene()
>>> a = analyse(scene, np.radians([105.0, 75.0]), sheet="+")
>>> p = place_scene(scene, a.theta, a.pose, a.normal_forces, a.tangential_forces)
>>> p.vertices.shape, bool(p.has_pose)
((5, 2), True)
>>> ax = Figure().subplots()
>>> _ = ax.set_xlim(-3, 3), ax.set_ylim(-2, 7)
>>> artist = SceneArtist(ax, scene, size=6.0, force_per_unit=5.0)
>>> _ = artist.update(p)
>>> bool(np.allclose(artist.body.get_xy()[:5], p.vertices))
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, FancyArrowPatch, Polygon
from numpy.typing import ArrayLike, NDArray

from dexplan.mechanics import contact_frames, contact_points, world_points
from dexplan.model import Scene
from dexplan.plotting._common import FONT_LABEL, FONT_TEXT

__all__ = [
    "ANIMATION_STYLE",
    "COLOURS",
    "FIGURE_STYLE",
    "Placement",
    "SceneArtist",
    "SceneStyle",
    "arrow_tails",
    "capped",
    "contact_vertices",
    "palm_label_position",
    "place_scene",
    "text_alignment",
    "tip_label_positions",
    "tip_labels",
    "vertex_label_positions",
]

Array = NDArray[np.float64]

#: Colours of the hand drawings (the explorer page uses the same).
COLOURS: Final = {
    "hand": "#3a3a3a",
    "object": "#f6dfb0",
    "force": "#d55e00",
    "weight": "#009e73",
    "normal": "#0072b2",
}


# ----------------------------------------------------------------------------
# placement: where everything goes (NumPy only)
# ----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Placement:
    """The hand and the object at a batch of configurations (batch shape ``...``).

    Attributes
    ----------
    theta : (..., n_joints) joint angles, radians
    directions : (..., n_joints, 2) unit direction of each finger
    tips : (..., n_joints, 2) finger tips
    vertices : (..., n_vertices, 2) object vertices in the world (NaN without a pose)
    com : (..., 2) centre of mass (NaN without a pose)
    contacts : (..., n_contacts, 2) contact points (NaN without a pose)
    normals : (..., n_contacts, 2) unit contact normals (of the links: into the object)
    forces : (..., n_contacts, 2) contact force on the object, ``c_n n + c_t t``
        (zero where no forces were given; NaN where they are undefined)
    weight : (2,) the object's weight
    """

    theta: Array
    directions: Array
    tips: Array
    vertices: Array
    com: Array
    contacts: Array
    normals: Array
    forces: Array
    weight: Array

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """The batch shape (``()`` for one configuration)."""
        return tuple(self.theta.shape[:-1])

    @property
    def has_pose(self) -> NDArray[np.bool_]:
        """Whether each configuration has an object pose (batch shape)."""
        return np.all(np.isfinite(self.com), axis=-1)

    def __getitem__(self, index: Any) -> Placement:
        """The configuration(s) at ``index`` of the batch axes."""
        return Placement(
            theta=self.theta[index],
            directions=self.directions[index],
            tips=self.tips[index],
            vertices=self.vertices[index],
            com=self.com[index],
            contacts=self.contacts[index],
            normals=self.normals[index],
            forces=self.forces[index],
            weight=self.weight,
        )


def place_scene(
    scene: Scene,
    theta: ArrayLike,
    pose: ArrayLike | None = None,
    normal_forces: ArrayLike | None = None,
    tangential_forces: ArrayLike | None = None,
) -> Placement:
    """Where the hand, the object and the forces are drawn at joint angles ``theta``.

    Parameters
    ----------
    scene : Scene
    theta : array_like (..., n_joints)
        Joint angles in radians.
    pose : array_like (..., 3), optional
        Object poses (x, y, phi) with phi in radians; NaN rows (or None) have no pose.
    normal_forces, tangential_forces : array_like (..., n_contacts), optional
        c_n and c_t at each contact (default zero).

    Returns
    -------
    Placement
    """
    th = np.asarray(theta, dtype=np.float64)
    batch = th.shape[:-1]
    q = np.full((*batch, 3), np.nan) if pose is None else np.asarray(pose, dtype=np.float64)
    names = [f.name for f in scene.fingers]
    links = scene.hand.link_frames(names, np.cos(th), np.sin(th))
    directions = np.stack([links.dir_x, links.dir_y], axis=-1)
    tips = np.stack(
        [links.base_x + links.length * links.dir_x, links.base_y + links.length * links.dir_y],
        axis=-1,
    )
    off = scene.object.offsets
    phi = q[..., 2:3]
    vx, vy = world_points(q[..., 0:1], q[..., 1:2], np.cos(phi), np.sin(phi), off[:, 0], off[:, 1])
    normals = contact_frames(scene, th).normal
    zero = np.zeros((*batch, scene.n_contacts))
    cn = zero if normal_forces is None else np.asarray(normal_forces, dtype=np.float64)
    ct = zero if tangential_forces is None else np.asarray(tangential_forces, dtype=np.float64)
    tangents = np.stack([-normals[..., 1], normals[..., 0]], axis=-1)
    return Placement(
        theta=th,
        directions=directions,
        tips=tips,
        vertices=np.stack([vx, vy], axis=-1),
        com=q[..., :2],
        contacts=contact_points(scene, q),
        normals=normals,
        forces=cn[..., None] * normals + ct[..., None] * tangents,
        weight=scene.object.mass * scene.gravity.vector,
    )


def capped(vec: Array, cap: float) -> Array:
    """Vectors (..., 2) shortened to length ``cap`` where longer."""
    length = np.hypot(vec[..., 0], vec[..., 1])[..., None]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(length > cap, vec * cap / np.where(length > 0, length, 1.0), vec)


def arrow_tails(
    p: Placement, force_per_unit: float, arrow_cap: float = math.inf
) -> tuple[Array, Array]:
    """Tails of the force arrows (..., n_contacts, 2), which end at the contacts, and of
    the weight arrow (..., 2), which ends at the centre of mass; arrows longer than
    ``arrow_cap`` are shortened to it."""
    forces = capped(p.forces / force_per_unit, arrow_cap)
    weight = capped(np.broadcast_to(p.weight / force_per_unit, p.com.shape), arrow_cap)
    return p.contacts - forces, p.com - weight


def contact_vertices(scene: Scene) -> tuple[int | None, ...]:
    """The object vertex each contact touches at (None: the touching point is no vertex)."""
    obj = scene.object
    out: list[int | None] = []
    for c in scene.contacts:
        d = np.hypot(*(obj.offsets - c.offset(obj)).T)
        k = int(np.argmin(d))
        out.append(k if d[k] <= 1e-12 * (1.0 + float(np.abs(obj.offsets).max())) else None)
    return tuple(out)


def _unit(v: Array) -> Array:
    n = np.hypot(v[..., 0], v[..., 1])[..., None]
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


# ----------------------------------------------------------------------------
# the style of a drawing
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class SceneStyle:
    """Sizes of a hand drawing (line widths and fonts in points; lengths as fractions of
    the drawing's size).

    Attributes
    ----------
    palm_width, finger_width : float
        Line widths of the palm and the fingers.
    palm_back : float
        Thickness of the hatched back of the palm.
    joint_radius, joint_edge : float
        Radius of the joint circles and the width of their edge.
    object_edge : float
        Width of the object's outline.
    vertex_font, vertex_pad : float
        Font size of the vertex numbers and the padding of their box.
    label_offset, contact_label_offset : float
        Distance of a vertex number from its vertex: outward from the centre of mass,
        and beside the link at a contact.
    com_size, contact_size : float
        Marker sizes of the centre of mass and the contact points.
    force_width, normal_width : float
        Line widths of the force and weight arrows and of the normals.
    normal_length : float
        Length of the unit-normal arrows.
    head_size : float
        Largest arrow head (points); a head is never longer than 0.6 of its arrow.
    axes_width_pt : float
        About how wide the axes are, in points (to size the arrow heads).
    palm_label, tip_labels, normals : bool
        Whether to write "palm" and each finger's name and angle, and draw the normals.
    """

    palm_width: float
    finger_width: float
    palm_back: float
    joint_radius: float
    joint_edge: float
    object_edge: float
    vertex_font: float
    vertex_pad: float
    label_offset: float
    contact_label_offset: float
    com_size: float
    contact_size: float
    force_width: float
    normal_width: float
    normal_length: float
    head_size: float
    axes_width_pt: float
    palm_label: bool
    tip_labels: bool
    normals: bool


#: A full figure (:func:`dexplan.plotting.draw_configuration`).
FIGURE_STYLE: Final = SceneStyle(
    palm_width=7.0,
    finger_width=4.5,
    palm_back=0.05,
    joint_radius=0.025,
    joint_edge=2.0,
    object_edge=1.6,
    vertex_font=FONT_LABEL,
    vertex_pad=0.12,
    label_offset=0.05,
    contact_label_offset=0.06,
    com_size=9.0,
    contact_size=5.0,
    force_width=2.6,
    normal_width=1.6,
    normal_length=0.09,
    head_size=16.0,
    axes_width_pt=6.0 * 72,
    palm_label=True,
    tip_labels=True,
    normals=True,
)

#: A frame of the animation (a smaller panel, no normals, no labels on the hand).
ANIMATION_STYLE: Final = SceneStyle(
    palm_width=6.0,
    finger_width=4.0,
    palm_back=0.04,
    joint_radius=0.02,
    joint_edge=1.6,
    object_edge=1.4,
    vertex_font=FONT_TEXT - 1,
    vertex_pad=0.1,
    label_offset=0.055,
    contact_label_offset=0.07,
    com_size=7.0,
    contact_size=4.0,
    force_width=2.2,
    normal_width=1.6,
    normal_length=0.09,
    head_size=13.0,
    axes_width_pt=4.2 * 72,
    palm_label=False,
    tip_labels=False,
    normals=False,
)


def _palm_back(scene: Scene, size: float, style: SceneStyle) -> Array:
    """The palm's back: away from the object, ``style.palm_back * size`` thick."""
    palm = scene.palm
    palm_n = palm.side_sign * np.array([-palm.direction[1], palm.direction[0]])
    return -style.palm_back * size * palm_n


def palm_label_position(scene: Scene, size: float, style: SceneStyle = FIGURE_STYLE) -> Array:
    """Where "palm" is written: near the palm's start, beyond its hatched back."""
    palm = scene.palm
    return palm.start + 0.12 * (palm.end - palm.start) + 2.6 * _palm_back(scene, size, style)


def tip_labels(scene: Scene, p: Placement) -> list[str]:
    """Each finger's name and angle, written at its tip (one configuration)."""
    return [
        f"{f.name}\nθ{j + 1} = {math.degrees(float(p.theta[j])):.1f}°"
        for j, f in enumerate(scene.fingers)
    ]


def tip_label_positions(p: Placement, size: float) -> Array:
    """Where the tip labels go (..., n_joints, 2): just beyond each tip."""
    return p.tips + 0.03 * size * p.directions


def text_alignment(u: Array) -> dict[str, Any]:
    """Alignment of a text placed in direction ``u`` from what it labels."""
    ha = "left" if u[0] > 0.35 else "right" if u[0] < -0.35 else "center"
    va = "bottom" if u[1] > 0.35 else "top" if u[1] < -0.35 else "center"
    return {"ha": ha, "va": va}


def vertex_label_positions(
    scene: Scene,
    p: Placement,
    size: float,
    *,
    style: SceneStyle = FIGURE_STYLE,
    weight_tail: Array | None = None,
) -> Array:
    """Where each vertex's number goes (..., n_vertices, 2).

    Outward from the centre of mass (moved sideways where that is on the weight arrow
    from ``weight_tail`` to the centre of mass), except at contacts, where it goes beside
    the link on its far side from the object and away from the force arrow (which ends
    at the contact from outside).
    """
    world, com = p.vertices, p.com[..., None, :]
    out = world + style.label_offset * size * _unit(world - com)
    if weight_tail is not None:
        tail = weight_tail[..., None, :]
        seg = com - tail
        seg_len2 = (seg * seg).sum(-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.clip(((out - tail) * seg).sum(-1) / seg_len2, 0.0, 1.0)
            side = np.stack([-seg[..., 1], seg[..., 0]], axis=-1) / np.sqrt(seg_len2)[..., None]
        gap = np.hypot(*np.moveaxis(out - (tail + s[..., None] * seg), -1, 0))
        sign = np.where(((world - com) * side).sum(-1) >= 0, 1.0, -1.0)[..., None]
        moved = world + style.label_offset * size * sign * side
        hit = (seg_len2 > 0) & (gap < 0.04 * size)
        out = np.where(hit[..., None], moved, out)
    for i, v in enumerate(contact_vertices(scene)):
        if v is None:
            continue
        at, n, f = world[..., v, :], p.normals[..., i, :], p.forces[..., i, :]
        u = np.stack([n[..., 1], -n[..., 0]], axis=-1)  # along the link
        along = (f * u).sum(-1)
        flat = np.abs(along) <= 1e-9 * (np.hypot(f[..., 0], f[..., 1]) + 1.0)
        along = np.where(flat, ((at - p.com) * u).sum(-1), along)
        side = np.where(along >= 0, 1.0, -1.0)[..., None]
        d = 0.75 * side * u - 0.65 * n
        out[..., v, :] = at + style.contact_label_offset * size * _unit(d)
    return out


# ----------------------------------------------------------------------------
# the artists
# ----------------------------------------------------------------------------


class SceneArtist:
    """The hand and the object drawn in one axes, movable to any configuration.

    The palm and the joints are fixed; everything else is made once (hidden) and placed
    by :meth:`update`. Set the axes limits first: arrow heads are sized from them.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    scene : Scene
    size : float
        The drawing's size (scene length units): offsets and radii are fractions of it.
    force_per_unit : float
        Force scale of the arrows (N per length unit).
    style : SceneStyle
        :data:`FIGURE_STYLE` or :data:`ANIMATION_STYLE`.
    arrow_cap : float
        Force arrows longer than this (length units) are shortened to it and dashed.

    Attributes
    ----------
    fingers : list of Line2D
    body : Polygon
        The object.
    vertex_texts, tip_texts : list of Text
    com, contact_points : Line2D
    normal_arrows, force_arrows : list of FancyArrowPatch
    weight_arrow : FancyArrowPatch
    """

    def __init__(
        self,
        ax: Axes,
        scene: Scene,
        *,
        size: float,
        force_per_unit: float,
        style: SceneStyle = FIGURE_STYLE,
        arrow_cap: float = math.inf,
    ) -> None:
        self.ax, self.scene, self.size, self.style = ax, scene, float(size), style
        self.force_per_unit, self.arrow_cap = float(force_per_unit), float(arrow_cap)
        self._palm()
        hand = COLOURS["hand"]
        self.fingers = [
            ax.plot([], [], color=hand, lw=style.finger_width, solid_capstyle="round", zorder=2)[0]
            for _ in scene.fingers
        ]
        for f in scene.fingers:
            ax.add_patch(
                Circle(
                    (float(f.joint[0]), float(f.joint[1])),
                    style.joint_radius * self.size,
                    facecolor="white",
                    edgecolor=hand,
                    lw=style.joint_edge,
                    zorder=5,
                )
            )
        self.tip_texts = [
            ax.text(0, 0, "", fontsize=FONT_TEXT, zorder=7, visible=False)
            for _ in (scene.fingers if style.tip_labels else ())
        ]
        self._object()
        self._arrows()

    def _palm(self) -> None:
        ax, scene, style = self.ax, self.scene, self.style
        palm = scene.palm
        back = _palm_back(scene, self.size, style)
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
            color=COLOURS["hand"],
            lw=style.palm_width,
            zorder=2,
            solid_capstyle="butt",
        )
        if style.palm_label:
            at = palm_label_position(scene, self.size, style)
            ax.text(
                float(at[0]),
                float(at[1]),
                "palm",
                fontsize=FONT_TEXT,
                ha="center",
                va="center",
                zorder=7,
            )

    def _object(self) -> None:
        ax, style, obj = self.ax, self.style, self.scene.object
        self.body = Polygon(
            np.zeros((obj.n_vertices, 2)),
            closed=True,
            facecolor=COLOURS["object"],
            edgecolor="black",
            lw=style.object_edge,
            zorder=3,
            visible=False,
        )
        ax.add_patch(self.body)
        box = {"boxstyle": f"round,pad={style.vertex_pad}", "facecolor": "white"}
        self.vertex_texts = [
            ax.text(
                0,
                0,
                str(k + 1),
                fontsize=style.vertex_font,
                fontweight="bold",
                ha="center",
                va="center",
                zorder=7,
                bbox={**box, "edgecolor": "none", "alpha": 0.8},
                visible=False,
            )
            for k in range(obj.n_vertices)
        ]
        common: dict[str, Any] = {"ms": style.com_size, "mew": 1.5, "ls": "none"}
        (self.com,) = ax.plot([], [], marker="o", mfc="white", mec="black", zorder=7, **common)
        (self._com_cross,) = ax.plot([], [], marker="+", color="black", zorder=8, **common)
        (self.contact_points,) = ax.plot(
            [], [], marker="o", ms=style.contact_size, color="black", ls="none", zorder=7
        )

    def _arrow(self, colour: str, lw: float) -> FancyArrowPatch:
        a = FancyArrowPatch(
            (0.0, 0.0),
            (0.0, 0.0),
            arrowstyle="-|>",
            color=colour,
            lw=lw,
            shrinkA=0.0,
            shrinkB=0.0,
            mutation_scale=self.style.head_size,
            zorder=6,
            visible=False,
        )
        self.ax.add_patch(a)
        return a

    def _arrows(self) -> None:
        style, nc = self.style, self.scene.n_contacts
        self.normal_arrows = [
            self._arrow(COLOURS["normal"], style.normal_width)
            for _ in range(nc if style.normals else 0)
        ]
        self.force_arrows = [self._arrow(COLOURS["force"], style.force_width) for _ in range(nc)]
        self.weight_arrow = self._arrow(COLOURS["weight"], style.force_width)

    @property
    def moving(self) -> list[Artist]:
        """Every artist that :meth:`update` changes."""
        return [
            *self.fingers,
            *self.tip_texts,
            self.body,
            *self.vertex_texts,
            self.com,
            self._com_cross,
            self.contact_points,
            *self.normal_arrows,
            *self.force_arrows,
            self.weight_arrow,
        ]

    def vertex_label_positions(self, p: Placement) -> Array:
        """Where :meth:`update` writes the vertex numbers of configuration(s) ``p``."""
        _, weight_tail = arrow_tails(p, self.force_per_unit, self.arrow_cap)
        return vertex_label_positions(
            self.scene, p, self.size, style=self.style, weight_tail=weight_tail
        )

    def update(self, p: Placement) -> list[Artist]:
        """Move every artist to configuration ``p`` (a :class:`Placement` of batch shape
        ``()``); without a pose only the hand is shown. Returns :attr:`moving`."""
        for j, f in enumerate(self.scene.fingers):
            self.fingers[j].set_data([f.joint[0], p.tips[j, 0]], [f.joint[1], p.tips[j, 1]])
        if self.tip_texts:
            at = tip_label_positions(p, self.size)
            for t, xy, u, text in zip(
                self.tip_texts, at, p.directions, tip_labels(self.scene, p), strict=True
            ):
                t.set_position((float(xy[0]), float(xy[1])))
                t.set_text(text)
                t.update(text_alignment(u))
                t.set_visible(True)
        shown = bool(p.has_pose)
        for a in (self.body, *self.vertex_texts, self.com, self._com_cross, self.contact_points):
            a.set_visible(shown)
        if not shown:
            for a in (*self.normal_arrows, *self.force_arrows, self.weight_arrow):
                a.set_visible(False)
            return self.moving
        self.body.set_xy(p.vertices)
        for t, xy in zip(self.vertex_texts, self.vertex_label_positions(p), strict=True):
            t.set_position((float(xy[0]), float(xy[1])))
        for m in (self.com, self._com_cross):
            m.set_data([p.com[0]], [p.com[1]])
        self.contact_points.set_data(p.contacts[:, 0], p.contacts[:, 1])
        ln = self.style.normal_length * self.size
        for i, a in enumerate(self.normal_arrows):
            self._place_arrow(a, p.contacts[i], p.contacts[i] + ln * p.normals[i], shortened=False)
        tails, weight_tail = arrow_tails(p, self.force_per_unit, self.arrow_cap)
        for i, a in enumerate(self.force_arrows):
            long = float(np.hypot(*p.forces[i])) / self.force_per_unit > self.arrow_cap
            self._place_arrow(a, tails[i], p.contacts[i], shortened=long)
        long = float(np.hypot(*p.weight)) / self.force_per_unit > self.arrow_cap
        self._place_arrow(self.weight_arrow, weight_tail, p.com, shortened=long)
        return self.moving

    def _place_arrow(
        self, arrow: FancyArrowPatch, tail: Array, head: Array, *, shortened: bool
    ) -> None:
        """An arrow from ``tail`` to ``head`` (data units), hidden if under a point long;
        its head never longer than 0.6 of it; dashed if ``shortened``."""
        x0, x1 = self.ax.get_xlim()
        length_pt = float(np.hypot(*(head - tail))) * self.style.axes_width_pt / abs(x1 - x0)
        ok = math.isfinite(length_pt) and length_pt >= 1.0
        arrow.set_visible(ok)
        if not ok:
            return
        arrow.set_positions((float(tail[0]), float(tail[1])), (float(head[0]), float(head[1])))
        arrow.set_mutation_scale(min(self.style.head_size, 0.6 * length_pt))
        arrow.set_linestyle("--" if shortened else "-")

    def force_handle(self, label: str) -> Line2D:
        """A legend entry for the contact-force arrows."""
        return self._handle(COLOURS["force"], self.style.force_width, ">", label)

    def weight_handle(self, label: str) -> Line2D:
        """A legend entry for the weight arrow."""
        return self._handle(COLOURS["weight"], self.style.force_width, "v", label)

    def normal_handle(self, label: str) -> Line2D:
        """A legend entry for the normals."""
        return self._handle(COLOURS["normal"], self.style.normal_width, ">", label, ms=7.0)

    def com_handle(self, label: str = "centre of mass") -> Line2D:
        """A legend entry for the centre of mass."""
        return Line2D(
            [],
            [],
            marker="o",
            ms=self.style.com_size,
            mfc="white",
            mec="black",
            ls="none",
            label=label,
        )

    @staticmethod
    def _handle(colour: str, lw: float, marker: str, label: str, *, ms: float = 8.0) -> Line2D:
        return Line2D([], [], color=colour, lw=lw, marker=marker, ms=ms, label=label)
