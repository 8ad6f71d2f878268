"""The scene: the object, the hand, the contacts, gravity and the analysis window.

A scene is immutable (:class:`Scene` and its parts are frozen dataclasses with read-only
arrays). Scenes come from TOML (:mod:`dexplan.model.toml`) or from
:func:`~dexplan.model.toml.default_scene`.

Units: angles are radians in every attribute here except :class:`Window`, whose windows
are kept in degrees exactly as written. Vertex numbers are 0-based here, 1-based in files.

Examples
--------
>>> from dexplan.model import default_scene
>>> scene = default_scene()
>>> scene.name, [c.link for c in scene.contacts]
('paper-figure-1', ['finger1', 'palm', 'finger2'])
>>> round(float(scene.object.center_of_mass[1]), 6)
0.178641
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexplan.model.contacts import ContactModel
from dexplan.model.hand import PALM, Finger, Hand, Palm

__all__ = [
    "Gravity",
    "ObjectBody",
    "Scene",
    "Window",
    "describe_scene",
    "frozen_array",
    "polygon_area",
    "polygon_area_centroid",
]

Array = NDArray[np.float64]


def frozen_array(a: Any) -> Array:
    """A read-only float64 copy of ``a``."""
    arr = np.array(a, dtype=np.float64)
    arr.setflags(write=False)
    return arr


def polygon_area(vertices: Any) -> float:
    """Signed area of a simple polygon (positive for counter-clockwise vertices).

    Parameters
    ----------
    vertices : array_like, shape (k, 2)

    Examples
    --------
    >>> polygon_area([[0, 0], [2, 0], [2, 1], [0, 1]])
    2.0
    >>> polygon_area([[0, 0], [1, 0], [2, 0]])
    0.0
    """
    v = np.asarray(vertices, dtype=np.float64)
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float((x * np.roll(y, -1) - np.roll(x, -1) * y).sum())


def polygon_area_centroid(vertices: Any) -> tuple[float, Array]:
    """Signed area and area centroid of a simple polygon.

    Parameters
    ----------
    vertices : array_like, shape (k, 2)

    Returns
    -------
    area : float
        Signed area (positive for counter-clockwise vertices).
    centroid : ndarray, shape (2,)

    Raises
    ------
    ValueError
        If the polygon has zero area (the centroid is undefined).

    Examples
    --------
    >>> a, c = polygon_area_centroid([[0, 0], [2, 0], [2, 1], [0, 1]])
    >>> float(a), c.tolist()
    (2.0, [1.0, 0.5])
    """
    v = np.asarray(vertices, dtype=np.float64)
    x, y = v[:, 0], v[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cr = x * y1 - x1 * y
    area = 0.5 * float(cr.sum())
    if area == 0.0:
        raise ValueError("polygon has zero area: its centroid is undefined")
    cx = float(((x + x1) * cr).sum()) / (6.0 * area)
    cy = float(((y + y1) * cr).sum()) / (6.0 * area)
    return area, np.array([cx, cy])


@dataclass(frozen=True, eq=False)  # arrays inside: compare fields explicitly
class ObjectBody:
    """The grasped convex polygon.

    Attributes
    ----------
    vertices : ndarray, shape (k, 2)
        Vertices in the object's own frame, counter-clockwise.
    mass : float
        Mass (> 0).
    center_of_mass : ndarray, shape (2,)
        Centre of mass in the object frame (default: the area centroid).
    external_wrench : ndarray, shape (3,)
        Extra external wrench (fx, fy, mz about the centre of mass) besides gravity.
    """

    vertices: Array
    mass: float
    center_of_mass: Array
    external_wrench: Array = field(default_factory=lambda: frozen_array(np.zeros(3)))

    @property
    def n_vertices(self) -> int:
        """Number of vertices."""
        return int(self.vertices.shape[0])

    @property
    def offsets(self) -> Array:
        """Vertices relative to the centre of mass, ``v_k - c``, shape (k, 2)."""
        return self.vertices - self.center_of_mass


@dataclass(frozen=True, eq=False)  # arrays inside: compare fields explicitly
class Gravity:
    """Gravity: ``magnitude`` (>= 0) along the unit vector ``direction``."""

    magnitude: float
    direction: Array

    @property
    def vector(self) -> Array:
        """The acceleration vector ``magnitude * direction``."""
        return self.magnitude * self.direction


@dataclass(frozen=True)
class Window:
    """The analysis window and defaults of a scene (the file's ``[analysis]``; degrees).

    Attributes
    ----------
    theta1, theta2 : tuple of float
        Windows ``(low, high)`` in degrees for the first and second finger.
    grid : int
        Default number of grid points per axis (>= 2).
    nominal_joint_velocity : tuple of float
        Default joint-velocity direction (not normalised; only its direction matters).
    """

    theta1: tuple[float, float] = (0.0, 180.0)
    theta2: tuple[float, float] = (0.0, 180.0)
    grid: int = 401
    nominal_joint_velocity: tuple[float, float] = (1.0, 1.0)


def _rot(angle: float) -> Array:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True, eq=False)  # arrays inside: compare fields explicitly
class Scene:
    """A hand-and-object scene in one contact formation.

    Contacts are ordered: contact i is column i of every wrench matrix and element i of
    every per-contact output. Joint angle j belongs to ``hand.fingers[j]``.
    """

    name: str
    object: ObjectBody
    hand: Hand
    contacts: tuple[ContactModel, ...]
    gravity: Gravity = field(default_factory=lambda: Gravity(9.81, frozen_array([0.0, -1.0])))
    window: Window = field(default_factory=Window)
    #: The friction coefficient of each contact (the file's ``[friction] mu`` and each
    #: contact's ``mu``), or None when the file gives none: the command line then uses 0
    #: unless ``--mu`` says otherwise.
    friction: tuple[float, ...] | None = None

    @property
    def friction_coefficients(self) -> tuple[float, ...]:
        """The friction coefficient of each contact (0 where the scene gives none)."""
        if self.friction is None:
            return (0.0,) * len(self.contacts)
        return self.friction

    @property
    def palm(self) -> Palm:
        """The hand's palm."""
        return self.hand.palm

    @property
    def fingers(self) -> tuple[Finger, ...]:
        """The hand's fingers, in joint order."""
        return self.hand.fingers

    @property
    def n_joints(self) -> int:
        """Number of joint angles (fingers)."""
        return self.hand.n_joints

    @property
    def n_contacts(self) -> int:
        """Number of contacts."""
        return len(self.contacts)

    def finger_index(self, name: str) -> int:
        """Index of the finger called ``name`` (its joint-angle index)."""
        return self.hand.finger_index(name)

    def contact_finger(self, i: int) -> int | None:
        """Joint index of the finger that contact ``i`` touches, None for the palm."""
        return self.hand.joint_of(self.contacts[i].link)

    def contact_label(self, i: int) -> str:
        """``'contact 1 (vertex 1 on finger1)'``: how messages name contact ``i``."""
        return f"contact {i + 1} ({self.contacts[i].describe()})"

    @property
    def length_scale(self) -> float:
        """The scene's own size: the largest of the hand's extent, the object's and the
        links' lengths (> 0). Tolerances on lengths are fractions of it, so that they scale
        with the scene (a scene in millimetres is the same scene in metres)."""
        pts = [self.palm.start, self.palm.end, *(f.joint for f in self.fingers)]
        span = float(np.ptp(np.array(pts), axis=0).max())
        obj = float(np.ptp(self.object.vertices, axis=0).max())
        lengths = [f.length for f in self.fingers]
        return max(span, obj, *lengths)

    def with_contacts(self, contacts: Sequence[ContactModel]) -> Scene:
        """The same scene in another contact formation."""
        return replace(self, contacts=tuple(contacts))

    def transformed(self, angle: float, offset: Sequence[float] = (0.0, 0.0)) -> Scene:
        """The same scene moved rigidly: rotated by ``angle`` (radians) about the world
        origin, then translated by ``offset``; gravity rotates with it.

        Joint angles of the moved scene are the old ones plus ``angle``; the object's own
        frame is unchanged, so its orientation phi also grows by ``angle``.
        """
        rot = _rot(angle)
        off = np.asarray(offset, dtype=np.float64)
        grav = replace(self.gravity, direction=frozen_array(rot @ self.gravity.direction))
        ext = self.object.external_wrench
        obj = replace(self.object, external_wrench=frozen_array([*(rot @ ext[:2]), ext[2]]))
        deg = math.degrees(angle)
        w = self.window
        window = replace(
            w,
            theta1=(w.theta1[0] + deg, w.theta1[1] + deg),
            theta2=(w.theta2[0] + deg, w.theta2[1] + deg),
        )
        return replace(
            self, hand=self.hand.moved(rot, off), gravity=grav, object=obj, window=window
        )


def describe_scene(scene: Scene) -> str:
    """A short human-readable description of a scene (used by ``dexplan scene check``)."""
    o = scene.object
    area, _ = polygon_area_centroid(o.vertices)
    a = scene.window
    parts = [
        f"scene {scene.name!r}",
        f"  object: {o.n_vertices} vertices, area {area:.4g}, mass {o.mass:g}, "
        f"centre of mass ({o.center_of_mass[0]:.6g}, {o.center_of_mass[1]:.6g})",
        f"  palm: ({scene.palm.start[0]:g}, {scene.palm.start[1]:g}) -> "
        f"({scene.palm.end[0]:g}, {scene.palm.end[1]:g}), side {scene.palm.side}",
    ]
    for j, f in enumerate(scene.fingers, 1):
        parts.append(
            f"  finger {j} (theta{j}) {f.name!r}: joint ({f.joint[0]:g}, {f.joint[1]:g}), "
            f"length {f.length:g}, side {f.side}, link mass {f.link_mass:g} at {f.link_center:g}"
        )
    for i, c in enumerate(scene.contacts, 1):
        parts.append(f"  contact {i}: {c.describe()}")
    if scene.friction is not None:
        mus = ", ".join(f"{m:g}" for m in scene.friction)
        parts.append(f"  friction: mu = ({mus}) (contact order)")
    g = scene.gravity
    parts.append(f"  gravity: {g.magnitude:g} along ({g.direction[0]:.6g}, {g.direction[1]:.6g})")
    parts.append(
        f"  analysis: theta1 [{a.theta1[0]:g}, {a.theta1[1]:g}] deg, theta2 "
        f"[{a.theta2[0]:g}, {a.theta2[1]:g}] deg, grid {a.grid}, nominal joint velocity "
        f"({a.nominal_joint_velocity[0]:g}, {a.nominal_joint_velocity[1]:g})"
    )
    return "\n".join(parts)


__all__ += ["PALM"]
