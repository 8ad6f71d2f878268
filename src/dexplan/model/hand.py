"""The hand: a fixed palm and revolute fingers, their link frames and point Jacobians.

Every link is a straight segment with a base point p, a unit direction u, a length L and a
contact side; the free-side normal is n = J u (side "left") or -J u (side "right"), with J
the +90 degree rotation J(a, b) = (-b, a) (docs/mechanics.md, bodies). The palm is fixed.
Finger j is one revolute link about its joint b_j; its joint angle theta_j is the direction
of the link measured counter-clockwise from +x, so u_j = (cos theta_j, sin theta_j).

This module is the only place that knows how joint angles move the links: the mechanics
asks it for the frame of the link each contact touches (:meth:`Hand.link_frames`) and for
the velocity of the hand's material point at a contact per unit joint rate
(:meth:`Hand.point_jacobian`), and the joint torques ask it for the links' own weight
(:meth:`Hand.gravity_torques`). A finger made of several links would be a new link kind
here, with the same three answers; nothing above this module would change.

Batch contract: joint angles ``theta`` have shape ``(..., n_joints)`` in radians, or are
given by their cosines and sines of that shape; results have the batch shape in front.

Examples
--------
>>> import numpy as np
>>> from dexplan.model import default_scene
>>> hand = default_scene().hand
>>> hand.link_names
('palm', 'finger1', 'finger2')
>>> f = hand.link_frames(("finger1", "palm"), np.cos(np.radians([90.0, 90.0])),
...                      np.sin(np.radians([90.0, 90.0])))
>>> (f.normal_x.round(12) + 0.0).tolist(), f.normal_y.round(12).tolist()
([-1.0, 0.0], [0.0, 1.0])
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

__all__ = ["PALM", "Finger", "Hand", "LinkFrames", "Palm", "Side", "side_sign"]

Array = NDArray[np.float64]
Side = Literal["left", "right"]

#: The reserved link name of the palm (contacts name the link they touch).
PALM = "palm"


def side_sign(side: Side) -> float:
    """+1 for side "left" (n = J u), -1 for side "right" (n = -J u)."""
    return 1.0 if side == "left" else -1.0


@dataclass(frozen=True, eq=False)  # arrays inside: compare fields explicitly
class Palm:
    """The fixed palm segment from ``start`` to ``end`` (the file's ``from``/``to``)."""

    start: Array
    end: Array
    side: Side
    name: str = PALM

    @property
    def length(self) -> float:
        """Segment length."""
        return float(np.hypot(*(self.end - self.start)))

    @property
    def direction(self) -> Array:
        """Unit direction u from ``start`` to ``end``."""
        return (self.end - self.start) / self.length

    @property
    def side_sign(self) -> float:
        """+1 for side "left" (n = J u), -1 for side "right" (n = -J u)."""
        return side_sign(self.side)


@dataclass(frozen=True, eq=False)  # arrays inside: compare fields explicitly
class Finger:
    """A single-link revolute finger.

    Attributes
    ----------
    name : str
    joint : ndarray, shape (2,)
        Fixed joint position b.
    length : float
        Link length L (> 0).
    side : {"left", "right"}
        Contact side of the link.
    link_mass : float
        Link mass (>= 0; 0 models a massless link).
    link_center : float
        Distance of the link's centre of mass from the joint, in [0, length].
    """

    name: str
    joint: Array
    length: float
    side: Side
    link_mass: float
    link_center: float

    @property
    def side_sign(self) -> float:
        """+1 for side "left" (n = J u), -1 for side "right" (n = -J u)."""
        return side_sign(self.side)


@dataclass(frozen=True)
class LinkFrames:
    """Frames of a sequence of links (one per contact) for a batch of joint angles.

    Every array has shape ``(..., k)`` for k links, except ``length`` and ``sign`` (k,).
    The normal is ``(normal_x, normal_y) = sign * J (dir_x, dir_y)``.
    """

    dir_x: Array
    dir_y: Array
    normal_x: Array
    normal_y: Array
    base_x: Array
    base_y: Array
    length: Array
    sign: Array


@dataclass(frozen=True, eq=False)
class Hand:
    """A fixed palm and revolute fingers; joint angle j belongs to ``fingers[j]``."""

    palm: Palm
    fingers: tuple[Finger, ...]

    @property
    def n_joints(self) -> int:
        """Number of joint angles."""
        return len(self.fingers)

    @property
    def link_names(self) -> tuple[str, ...]:
        """The palm's name, then every finger's."""
        return (self.palm.name, *(f.name for f in self.fingers))

    def finger_index(self, name: str) -> int:
        """Joint index of the finger called ``name``."""
        for j, f in enumerate(self.fingers):
            if f.name == name:
                return j
        raise KeyError(name)

    def joint_of(self, link: str) -> int | None:
        """Joint index that moves ``link``, None for the palm."""
        return None if link == PALM else self.finger_index(link)

    def moving_joints(self, link: str) -> tuple[int, ...]:
        """The joints whose motion moves ``link`` (empty for the palm)."""
        j = self.joint_of(link)
        return () if j is None else (j,)

    def link_length(self, link: str) -> float:
        """Length of ``link``."""
        return self.palm.length if link == PALM else self.fingers[self.finger_index(link)].length

    def link_side_sign(self, link: str) -> float:
        """Side sign of ``link`` (+1 left, -1 right)."""
        if link == PALM:
            return self.palm.side_sign
        return self.fingers[self.finger_index(link)].side_sign

    def link_frames(self, links: Sequence[str], cos_t: Array, sin_t: Array) -> LinkFrames:
        """Frames of ``links`` for joint angles given by their cosines and sines (..., n_joints)."""
        batch = np.shape(cos_t)[:-1]
        ux, uy, px, py, sg, length = [], [], [], [], [], []
        for name in links:
            if name == PALM:
                u, p = self.palm.direction, self.palm.start
                ux.append(np.full(batch, u[0]))
                uy.append(np.full(batch, u[1]))
                px.append(np.full(batch, p[0]))
                py.append(np.full(batch, p[1]))
                sg.append(self.palm.side_sign)
                length.append(self.palm.length)
            else:
                j = self.finger_index(name)
                f = self.fingers[j]
                ux.append(cos_t[..., j])
                uy.append(sin_t[..., j])
                px.append(np.full(batch, f.joint[0]))
                py.append(np.full(batch, f.joint[1]))
                sg.append(f.side_sign)
                length.append(f.length)
        uxa, uya = np.stack(ux, axis=-1), np.stack(uy, axis=-1)
        s = np.asarray(sg)
        return LinkFrames(
            dir_x=uxa,
            dir_y=uya,
            normal_x=-s * uya,
            normal_y=s * uxa,
            base_x=np.stack(px, axis=-1),
            base_y=np.stack(py, axis=-1),
            length=np.asarray(length, dtype=np.float64),
            sign=s,
        )

    def point_jacobian(
        self, link: str, point_x: Array, point_y: Array
    ) -> tuple[tuple[int, Array, Array], ...]:
        """Velocity of the hand's material point at (point_x, point_y) on ``link`` per unit
        joint rate, for each joint that moves the link: ``(j, v_x, v_y)`` with arrays of
        the points' batch shape. The other joints' columns are zero (the palm: none).

        For finger j it is J (P - b_j), J the +90 degree rotation.

        Examples
        --------
        >>> from dexplan.model import default_scene
        >>> hand = default_scene().hand
        >>> [(j, float(vx), float(vy)) for j, vx, vy in hand.point_jacobian(
        ...     "finger1", np.array(2.2), np.array(1.0))]
        [(0, -1.0, 0.0)]
        >>> hand.point_jacobian("palm", np.array(0.0), np.array(0.0))
        ()
        """
        out = []
        for j in self.moving_joints(link):
            b = self.joint_base(j)
            out.append((j, -(point_y - b[1]), point_x - b[0]))
        return tuple(out)

    def joint_base(self, j: int) -> Array:
        """The point about which joint ``j`` turns its link (torques are taken about it)."""
        return self.fingers[j].joint

    def gravity_torques(self, cos_t: Array, sin_t: Array, gravity: Array) -> Array:
        """Torque each joint applies to hold its own link's weight, (..., n_joints):
        -m_j l_j (u_j x g) for the gravity vector g."""
        out = [
            -f.link_mass * f.link_center * (cos_t[..., j] * gravity[1] - sin_t[..., j] * gravity[0])
            for j, f in enumerate(self.fingers)
        ]
        return np.stack(out, axis=-1)

    def moved(self, rot: Array, offset: Array) -> Hand:
        """The hand moved rigidly: points p -> rot @ p + offset."""
        from dataclasses import replace

        def move(p: Array) -> Array:
            out = np.array(rot @ p + offset, dtype=np.float64)
            out.setflags(write=False)
            return out

        palm = replace(self.palm, start=move(self.palm.start), end=move(self.palm.end))
        return Hand(palm, tuple(replace(f, joint=move(f.joint)) for f in self.fingers))
