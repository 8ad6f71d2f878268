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
from dexplan.plotting._common import FONT_LABEL, FONT_TEXT, nice_step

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
    "force_scale",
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
    "tangent": "#cc79a7",
}

#: The contact force scale's target: the scene's load drawn this fraction of its length
#: scale (:func:`force_scale`).
FORCE_ARROW_FRACTION: Final = 0.3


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
    def tangents(self) -> Array:
        """Unit contact tangents ``t = J n`` (..., n_contacts, 2): the +90 deg turn of the
        normal; the signs of xi and c_t are read along it."""
        return np.stack([-self.normals[..., 1], self.normals[..., 0]], axis=-1)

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


def force_scale(scene: Scene) -> float:
    """The one force scale (N per length unit) of every drawing of ``scene``, the still
    figures and the animation alike: the load on the object (its weight plus the external
    force) drawn :data:`FORCE_ARROW_FRACTION` of the scene's length scale, rounded to a
    nice number. It depends on the scene only, so that arrows compare across figures."""
    load = scene.object.mass * scene.gravity.vector + scene.object.external_wrench[:2]
    mag = float(np.hypot(*load)) or float(np.hypot(*(scene.object.mass * scene.gravity.vector)))
    if not mag > 0:
        return 1.0
    return nice_step(mag / (FORCE_ARROW_FRACTION * scene.length_scale))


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
    tangent_length : float
        Length of the unit-tangent arrows (drawn with the normals).
    label_clearance : float
        Least distance of a vertex number from a link or an arrow.
    head_size : float
        Largest arrow head (points); a head is never longer than 0.6 of its arrow.
    axes_width_pt : float
        About how wide the axes are, in points (to size the arrow heads).
    palm_label, tip_labels, normals : bool
        Whether to write "palm" and each finger's name and angle, and draw the normals
        and tangents.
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
    tangent_length: float
    label_clearance: float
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
    tangent_length=0.07,
    label_clearance=0.04,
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
    tangent_length=0.07,
    label_clearance=0.045,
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


def _polygon_centroid(world: Array) -> Array:
    """Area centroid (..., 2) of polygons (..., n, 2) (the vertex mean if degenerate)."""
    x, y = world[..., 0], world[..., 1]
    xn, yn = np.roll(x, -1, axis=-1), np.roll(y, -1, axis=-1)
    cross = x * yn - xn * y
    area = cross.sum(-1) / 2.0
    with np.errstate(invalid="ignore", divide="ignore"):
        cx = ((x + xn) * cross).sum(-1) / (6.0 * area)
        cy = ((y + yn) * cross).sum(-1) / (6.0 * area)
    c = np.stack([cx, cy], axis=-1)
    return np.where(np.isfinite(c) & (np.abs(area) > 0)[..., None], c, world.mean(axis=-2))


def _push_off(points: Array, a: Array, b: Array, clearance: float, away: Array) -> Array:
    """``points`` (..., n, 2) moved to at least ``clearance`` from the segment a-b
    (..., 2): along the line from the nearest point of the segment (or, on the
    segment, in direction ``away`` (..., n, 2))."""
    a, b = a[..., None, :], b[..., None, :]
    ab = b - a
    len2 = (ab * ab).sum(-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.clip(((points - a) * ab).sum(-1) / np.where(len2 > 0, len2, 1.0), 0.0, 1.0)
    near = a + s[..., None] * ab
    off = points - near
    dist = np.hypot(off[..., 0], off[..., 1])
    direction = np.where((dist > 1e-12 * clearance)[..., None], _unit(off), _unit(away))
    moved = near + clearance * direction
    hit = np.isfinite(dist) & (dist < clearance)
    return np.where(hit[..., None], moved, points)


def vertex_label_positions(
    scene: Scene,
    p: Placement,
    size: float,
    *,
    style: SceneStyle = FIGURE_STYLE,
    weight_tail: Array | None = None,
    force_tails: Array | None = None,
) -> Array:
    """Where each vertex's number goes (..., n_vertices, 2).

    Outward from the polygon's centroid by ``style.label_offset``, then pushed to at
    least ``style.label_clearance`` from every link (palm and fingers) and from the
    weight arrow (from ``weight_tail`` to the centre of mass) and the force arrows (from
    ``force_tails`` to the contacts), so that no number sits on a line.
    """
    world = p.vertices
    centre = _polygon_centroid(world)[..., None, :]
    outward = _unit(world - centre)
    out = world + style.label_offset * size * outward
    clear = style.label_clearance * size
    palm = scene.palm
    batch = world.shape[:-2]
    segments: list[tuple[Array, Array]] = [
        (np.broadcast_to(palm.start, (*batch, 2)), np.broadcast_to(palm.end, (*batch, 2)))
    ]
    for j, f in enumerate(scene.fingers):
        segments.append((np.broadcast_to(f.joint, (*batch, 2)), p.tips[..., j, :]))
    if weight_tail is not None:
        segments.append((weight_tail, p.com))
    if force_tails is not None:
        for i in range(scene.n_contacts):
            segments.append((force_tails[..., i, :], p.contacts[..., i, :]))
    for _ in range(2):  # a push off one line may land on another: twice
        for a, b in segments:
            out = _push_off(out, a, b, clear, outward)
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
    normal_arrows, tangent_arrows, force_arrows : list of FancyArrowPatch
        (gids ``normal-i``, ``tangent-i``, ``force-i``, i counted from 1)
    normal_texts, tangent_texts : list of Text
        The labels "n" and "t" at the heads of the normals and tangents.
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

    def _arrow(
        self,
        colour: str,
        lw: float,
        gid: str,
        *,
        arrowstyle: str = "-|>",
        zorder: float = 6.0,
    ) -> FancyArrowPatch:
        a = FancyArrowPatch(
            (0.0, 0.0),
            (0.0, 0.0),
            arrowstyle=arrowstyle,
            color=colour,
            lw=lw,
            shrinkA=0.0,
            shrinkB=0.0,
            mutation_scale=self.style.head_size,
            zorder=zorder,
            visible=False,
            gid=gid,
        )
        self.ax.add_patch(a)
        return a

    def _arrows(self) -> None:
        style, nc = self.style, self.scene.n_contacts
        shown = range(nc if style.normals else 0)
        # the force arrows below, the normals (thinner) and the tangents on top of them
        self.force_arrows = [
            self._arrow(COLOURS["force"], style.force_width, f"force-{i + 1}") for i in range(nc)
        ]
        self.weight_arrow = self._arrow(COLOURS["weight"], style.force_width, "weight")
        self.normal_arrows = [
            self._arrow(COLOURS["normal"], style.normal_width, f"normal-{i + 1}", zorder=6.5)
            for i in shown
        ]
        self.tangent_arrows = [
            self._arrow(
                COLOURS["tangent"],
                style.normal_width,
                f"tangent-{i + 1}",
                arrowstyle="->",
                zorder=6.6,
            )
            for i in shown
        ]
        font: dict[str, Any] = {
            "fontsize": style.vertex_font - 1,
            "fontstyle": "italic",
            "zorder": 7,
        }
        self.normal_texts = [
            self.ax.text(
                0, 0, "n", color=COLOURS["normal"], visible=False, gid=f"n-{i + 1}", **font
            )
            for i in shown
        ]
        self.tangent_texts = [
            self.ax.text(
                0, 0, "t", color=COLOURS["tangent"], visible=False, gid=f"t-{i + 1}", **font
            )
            for i in shown
        ]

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
            *self.tangent_arrows,
            *self.normal_texts,
            *self.tangent_texts,
            *self.force_arrows,
            self.weight_arrow,
        ]

    def vertex_label_positions(self, p: Placement) -> Array:
        """Where :meth:`update` writes the vertex numbers of configuration(s) ``p``."""
        tails, weight_tail = arrow_tails(p, self.force_per_unit, self.arrow_cap)
        return vertex_label_positions(
            self.scene, p, self.size, style=self.style, weight_tail=weight_tail, force_tails=tails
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
            for a in (
                *self.normal_arrows,
                *self.tangent_arrows,
                *self.normal_texts,
                *self.tangent_texts,
                *self.force_arrows,
                self.weight_arrow,
            ):
                a.set_visible(False)
            return self.moving
        self.body.set_xy(p.vertices)
        for t, xy in zip(self.vertex_texts, self.vertex_label_positions(p), strict=True):
            t.set_position((float(xy[0]), float(xy[1])))
        for m in (self.com, self._com_cross):
            m.set_data([p.com[0]], [p.com[1]])
        self.contact_points.set_data(p.contacts[:, 0], p.contacts[:, 1])
        ln = self.style.normal_length * self.size
        lt = self.style.tangent_length * self.size
        tangents = p.tangents
        for i, a in enumerate(self.normal_arrows):
            head = p.contacts[i] + ln * p.normals[i]
            self._place_arrow(a, p.contacts[i], head, shortened=False)
            self._place_text(self.normal_texts[i], head, p.normals[i])
        for i, a in enumerate(self.tangent_arrows):
            # from the contact along t, lifted a little off the link to the object's side
            tail = p.contacts[i] + 0.02 * self.size * p.normals[i]
            head = tail + lt * tangents[i]
            self._place_arrow(a, tail, head, shortened=False)
            self._place_text(self.tangent_texts[i], head, p.normals[i])
        tails, weight_tail = arrow_tails(p, self.force_per_unit, self.arrow_cap)
        for i, a in enumerate(self.force_arrows):
            long = float(np.hypot(*p.forces[i])) / self.force_per_unit > self.arrow_cap
            self._place_arrow(a, tails[i], p.contacts[i], shortened=long)
        long = float(np.hypot(*p.weight)) / self.force_per_unit > self.arrow_cap
        self._place_arrow(self.weight_arrow, weight_tail, p.com, shortened=long)
        return self.moving

    def _place_text(self, text: Any, at: Array, u: Array) -> None:
        """``text`` just beyond ``at`` in direction ``u``."""
        xy = at + 0.012 * self.size * u
        text.set_position((float(xy[0]), float(xy[1])))
        text.update(text_alignment(u))
        text.set_visible(bool(np.all(np.isfinite(xy))))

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

    def tangent_handle(self, label: str) -> Line2D:
        """A legend entry for the tangents."""
        return self._handle(COLOURS["tangent"], self.style.normal_width, "4", label, ms=9.0)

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
