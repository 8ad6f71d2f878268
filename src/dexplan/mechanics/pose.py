"""The object's pose from joint angles in closed form, on both sheets, and the contact
geometry that goes with it (docs/mechanics.md, pose and C-functions).

With N the matrix of contact normals, ``lambda`` the cross product of its two columns,
``A = lambda.a``, ``B = lambda.b``, ``C = lambda.d``,

    phi = atan2(B, A) -/+ acos(C / sqrt(A^2 + B^2)).

Along the way det W_n = B cos(phi) - A sin(phi) = +/- sqrt(A^2 + B^2 - C^2), so the "-"
branch of the ``acos`` is sheet "+" (det W_n > 0) and the "+" branch is sheet "-". Both
are computed without iteration.

Batch contract: joint angles (..., n_joints) in radians; per-contact results
(..., n_contacts); nothing loops over batch elements in Python.

Examples
--------
>>> import numpy as np
>>> from dexplan.model import default_scene
>>> scene = default_scene()
>>> pose = object_pose(scene, np.radians([105.0, 75.0]), sheet="+")
>>> np.round([pose[0], pose[1], np.degrees(pose[2])], 4).tolist()
[-0.012, 1.5092, -8.949]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.errors import ConfigurationError
from dexplan.mechanics.geometry import Sheet, as_joint_angles, check_sheet, rotate, wrap_angle
from dexplan.model import Scene

__all__ = [
    "PARALLEL_TOL",
    "ContactFrames",
    "SheetGeometry",
    "c_functions",
    "contact_frames",
    "contact_offsets",
    "contact_points",
    "object_pose",
    "sheet_geometry",
]

Array = NDArray[np.float64]

#: |lambda| (a 2x2 minor of the unit-normal matrix N, hence in [0, 1]) below which the
#: contact normals count as parallel and the pose is not isolated. Rounding of unit
#: vectors gives ~1e-16; 1e-12 leaves room for that and nothing physical.
PARALLEL_TOL = 1e-12


@dataclass(frozen=True)
class ContactFrames:
    """The link frame at each contact for a batch of joint angles.

    Attributes
    ----------
    base : ndarray, shape (..., n_contacts, 2)
        Base point p of the link (palm start or finger joint).
    direction : ndarray, shape (..., n_contacts, 2)
        Unit direction u of the link.
    normal : ndarray, shape (..., n_contacts, 2)
        Free-side unit normal n (points into the object's half-plane).
    length : ndarray, shape (n_contacts,)
        Link length L.
    """

    base: Array
    direction: Array
    normal: Array
    length: Array


def _links(scene: Scene) -> tuple[str, ...]:
    return tuple(c.link for c in scene.contacts)


def contact_frames(scene: Scene, theta: ArrayLike) -> ContactFrames:
    """Link frames (p, u, n, L) at each contact for joint angles ``theta`` (radians).

    Examples
    --------
    >>> from dexplan.model import default_scene
    >>> f = contact_frames(default_scene(), np.radians([90.0, 90.0]))
    >>> (f.normal.round(12) + 0.0).tolist()  # + 0.0 turns -0.0 into 0.0
    [[-1.0, 0.0], [0.0, 1.0], [1.0, 0.0]]
    """
    t = as_joint_angles(theta, scene.n_joints)
    f = scene.hand.link_frames(_links(scene), np.cos(t), np.sin(t))
    shape = (*t.shape[:-1], scene.n_contacts)

    def stack(a: Array, b: Array) -> Array:
        return np.stack([np.broadcast_to(a, shape), np.broadcast_to(b, shape)], axis=-1)

    return ContactFrames(
        stack(f.base_x, f.base_y),
        stack(f.dir_x, f.dir_y),
        stack(f.normal_x, f.normal_y),
        f.length,
    )


def contact_offsets(scene: Scene) -> tuple[Array, Array, Array]:
    """Object-frame geometry of the contacts: the touching points relative to the centre
    of mass (n_contacts, 2) and the edges to their next and previous neighbours (each
    (n_contacts, 2)), from the contact models."""
    obj = scene.object
    offsets = np.array([c.offset(obj) for c in scene.contacts], dtype=np.float64)
    edges = [c.neighbour_edges(obj) for c in scene.contacts]
    nxt = np.array([e[0] for e in edges], dtype=np.float64)
    prv = np.array([e[1] for e in edges], dtype=np.float64)
    return offsets, nxt, prv


@dataclass(frozen=True)
class SheetGeometry:
    """Pose and contact geometry on one sheet for a batch of joint angles.

    Per-contact arrays have shape ``(..., n_contacts)``; everything is NaN where
    ``solvable`` is False (no pose on this sheet).

    Attributes
    ----------
    sheet : Sheet
    theta : ndarray (..., n_joints)
        Joint angles, radians.
    solvable : ndarray of bool (...)
        A pose exists (|C| <= sqrt(A^2 + B^2) and the normals are not all parallel).
    x, y, phi : ndarray (...)
        Object pose (centre of mass and orientation, phi in (-pi, pi]).
    ux, uy, nx, ny, px, py : ndarray (..., n_contacts)
        Link direction, free-side normal and base point at each contact.
    length : ndarray (n_contacts,)
    rx, ry : ndarray (..., n_contacts)
        Contact point relative to the centre of mass, ``V_a - (x, y)``.
    moment_n : ndarray (..., n_contacts)
        ``r x n``: third row of W_n.
    moment_t : ndarray (..., n_contacts)
        ``r x t = r . n``: third row of W_t.
    det_wn : ndarray (...)
        det W_n (> 0 on sheet "+", < 0 on sheet "-").
    f_next, f_prev : ndarray (..., n_contacts)
        C-functions F_B2 = n.(V_{a+1} - V_a) and F_B3 = n.(V_{a-1} - V_a).
    extent : ndarray (..., n_contacts)
        ``u . (V_a - p)``: position of the contact along its link.
    """

    sheet: Sheet
    theta: Array
    solvable: NDArray[np.bool_]
    x: Array
    y: Array
    phi: Array
    ux: Array
    uy: Array
    nx: Array
    ny: Array
    px: Array
    py: Array
    length: Array
    rx: Array
    ry: Array
    moment_n: Array
    moment_t: Array
    det_wn: Array
    f_next: Array
    f_prev: Array
    extent: Array

    @property
    def pose(self) -> Array:
        """(..., 3): x, y, phi (radians)."""
        return np.stack([self.x, self.y, self.phi], axis=-1)

    @property
    def contact_x(self) -> Array:
        """(..., n_contacts): world x of the contact points."""
        return self.x[..., None] + self.rx

    @property
    def contact_y(self) -> Array:
        """(..., n_contacts): world y of the contact points."""
        return self.y[..., None] + self.ry

    @property
    def contact_points(self) -> Array:
        """(..., n_contacts, 2): world contact points V_a."""
        return np.stack([self.contact_x, self.contact_y], axis=-1)

    @property
    def c_functions(self) -> Array:
        """(..., n_contacts, 3): (F_B1, F_B2, F_B3) at each contact."""
        f1 = self.nx * (self.contact_x - self.px) + self.ny * (self.contact_y - self.py)
        return np.stack([f1, self.f_next, self.f_prev], axis=-1)

    @property
    def normal_wrench_matrix(self) -> Array:
        """(..., 3, n_contacts): W_n, column i = (n_i ; r_i x n_i)."""
        return np.stack([self.nx, self.ny, self.moment_n], axis=-2)

    @property
    def tangential_wrench_matrix(self) -> Array:
        """(..., 3, n_contacts): W_t, column i = (t_i ; r_i x t_i) with t = J n."""
        return np.stack([-self.ny, self.nx, self.moment_t], axis=-2)


def sheet_geometry(scene: Scene, theta: ArrayLike, *, sheet: str) -> SheetGeometry:
    """Closed-form pose and contact geometry on one sheet.

    Parameters
    ----------
    scene : Scene
    theta : array_like, shape (..., n_joints)
        Joint angles in radians.
    sheet : {"+", "-"}
        "+" is the pose with det W_n > 0, "-" the one with det W_n < 0.

    Returns
    -------
    SheetGeometry

    Examples
    --------
    >>> from dexplan.model import default_scene
    >>> g = sheet_geometry(default_scene(), np.radians([105.0, 75.0]), sheet="-")
    >>> round(float(g.det_wn), 4)
    -0.7088
    """
    sh = check_sheet(sheet)
    t = as_joint_angles(theta, scene.n_joints)
    fr = scene.hand.link_frames(_links(scene), np.cos(t), np.sin(t))
    ux, uy, nx, ny, px, py = fr.dir_x, fr.dir_y, fr.normal_x, fr.normal_y, fr.base_x, fr.base_y
    off, en, ep = contact_offsets(scene)
    wx, wy = off[:, 0], off[:, 1]
    # a_i = n.w, b_i = n.Jw with Jw = (-wy, wx); d_i = n.p
    a = nx * wx + ny * wy
    b = ny * wx - nx * wy
    d = nx * px + ny * py
    # lambda_i = n_{i+1} x n_{i+2} (cyclic): lambda^T N = 0
    nx1, ny1 = np.roll(nx, -1, axis=-1), np.roll(ny, -1, axis=-1)
    nx2, ny2 = np.roll(nx, -2, axis=-1), np.roll(ny, -2, axis=-1)
    lam = nx1 * ny2 - nx2 * ny1
    big_a = (lam * a).sum(-1)
    big_b = (lam * b).sum(-1)
    big_c = (lam * d).sum(-1)
    rho2 = big_a * big_a + big_b * big_b
    lam2 = (lam * lam).sum(-1)
    solvable = (rho2 - big_c * big_c >= 0.0) & (lam2 > PARALLEL_TOL**2) & (rho2 > 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.clip(big_c / np.sqrt(rho2), -1.0, 1.0)
        branch = -1.0 if sh is Sheet.POS else 1.0
        phi = np.arctan2(big_b, big_a) + branch * np.arccos(ratio)
        phi = np.where(solvable, wrap_angle(phi), np.nan)
        cp, sp = np.cos(phi), np.sin(phi)
        # N (x, y)^T = e, solved by least squares (exact: the system is consistent).
        e = d - cp[..., None] * a - sp[..., None] * b
        sxx, syy, sxy = (nx * nx).sum(-1), (ny * ny).sum(-1), (nx * ny).sum(-1)
        bx, by = (nx * e).sum(-1), (ny * e).sum(-1)
        x = (syy * bx - sxy * by) / lam2
        y = (sxx * by - sxy * bx) / lam2
    cpe, spe = cp[..., None], sp[..., None]
    rx, ry = rotate(cpe, spe, wx, wy)
    moment_n = rx * ny - ry * nx
    moment_t = rx * nx + ry * ny
    det_wn = (lam * moment_n).sum(-1)
    # neighbouring edges, rotated: F_B2 = n.R(v_{a+1} - v_a), F_B3 = n.R(v_{a-1} - v_a)
    f_next = cpe * (nx * en[:, 0] + ny * en[:, 1]) + spe * (ny * en[:, 0] - nx * en[:, 1])
    f_prev = cpe * (nx * ep[:, 0] + ny * ep[:, 1]) + spe * (ny * ep[:, 0] - nx * ep[:, 1])
    extent = ux * (x[..., None] + rx - px) + uy * (y[..., None] + ry - py)
    return SheetGeometry(
        sheet=sh,
        theta=t,
        solvable=np.asarray(solvable),
        x=x,
        y=y,
        phi=phi,
        ux=ux,
        uy=uy,
        nx=nx,
        ny=ny,
        px=px,
        py=py,
        length=fr.length,
        rx=rx,
        ry=ry,
        moment_n=moment_n,
        moment_t=moment_t,
        det_wn=det_wn,
        f_next=f_next,
        f_prev=f_prev,
        extent=extent,
    )


def object_pose(scene: Scene, theta: ArrayLike, *, sheet: str) -> Array:
    """Object pose (x, y, phi) on one sheet, shape (..., 3); phi in radians in (-pi, pi].

    NaN where the sheet has no pose for these joint angles.
    """
    return sheet_geometry(scene, theta, sheet=sheet).pose


def _pose_array(pose: ArrayLike) -> Array:
    q = np.asarray(pose, dtype=np.float64)
    if q.ndim == 0 or q.shape[-1] != 3:
        raise ConfigurationError(f"pose must have shape (..., 3), got shape {q.shape}")
    return q


def _place(q: Array, w: Array) -> tuple[Any, Any]:
    """World positions of object points w (k, 2) for poses q (..., 3): (..., k) each."""
    c, s = np.cos(q[..., 2:3]), np.sin(q[..., 2:3])
    rx, ry = rotate(c, s, w[:, 0], w[:, 1])
    return q[..., 0:1] + rx, q[..., 1:2] + ry


def contact_points(scene: Scene, pose: ArrayLike) -> Array:
    """World positions of the contact points for object poses ``pose`` (..., 3).

    Returns
    -------
    ndarray, shape (..., n_contacts, 2)

    Examples
    --------
    >>> from dexplan.model import default_scene
    >>> contact_points(default_scene(), [0.0, 0.0, 0.0]).shape
    (3, 2)
    """
    q = _pose_array(pose)
    x, y = _place(q, contact_offsets(scene)[0])
    return np.stack([x, y], axis=-1)


def c_functions(scene: Scene, theta: ArrayLike, pose: ArrayLike) -> Array:
    """C-functions (F_B1, F_B2, F_B3) of each contact at joint angles and an object pose.

    Unlike :func:`sheet_geometry`, the pose here is free: use it to measure how far any
    pose is from satisfying the contacts (F_B1 = 0, F_B2 >= 0, F_B3 >= 0).

    Returns
    -------
    ndarray, shape (..., n_contacts, 3)
    """
    t = as_joint_angles(theta, scene.n_joints)
    q = _pose_array(pose)
    fr = scene.hand.link_frames(_links(scene), np.cos(t), np.sin(t))
    nx, ny, px, py = fr.normal_x, fr.normal_y, fr.base_x, fr.base_y
    off, en, ep = contact_offsets(scene)
    vx, vy = _place(q, off)
    nxt = _place(q, off + en)
    prv = _place(q, off + ep)
    f1 = nx * (vx - px) + ny * (vy - py)
    f2 = nx * (nxt[0] - vx) + ny * (nxt[1] - vy)
    f3 = nx * (prv[0] - vx) + ny * (prv[1] - vy)
    return np.stack([f1, f2, f3], axis=-1)
