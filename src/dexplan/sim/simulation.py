"""The simulator wrapper: a compiled scene that can be placed, settled, driven and measured
(:class:`_Simulation`), its measurements (:class:`_Sample`), and the checks that the
optional dependency MuJoCo is installed.

MuJoCo is imported only inside :func:`mujoco_available` and :func:`require_mujoco`, so
importing this module does not need it.

Examples
--------
>>> isinstance(mujoco_available(), bool)
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexplan.errors import ConfigurationError
from dexplan.mechanics import contact_frames, world_points, wrap_angle
from dexplan.model import Scene
from dexplan.sim.mjcf import model_xml
from dexplan.sim.settings import SimSettings

__all__ = ["mujoco_available", "require_mujoco"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: A saved simulation state: (time, qpos, qvel).
_State = tuple[float, Array, Array]


def mujoco_available() -> bool:
    """True if the optional dependency MuJoCo can be imported."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


def require_mujoco() -> Any:
    """The ``mujoco`` module; ConfigurationError naming ``pip install 'dexplan[sim]'`` if
    it is not installed."""
    try:
        import mujoco
    except ImportError:
        raise ConfigurationError(
            "the physics-engine check needs MuJoCo, which is not installed: "
            "pip install 'dexplan[sim]' (or pip install 'mujoco>=3.2')"
        ) from None
    return mujoco


@dataclass(frozen=True)
class _Sample:
    """One measurement of the simulation, in dexplan's plane (per-contact arrays (n,)).

    Attributes
    ----------
    time : float, simulated time (s)
    theta, joint_rate : (n_joints,) joint angles (radians) and rates (rad/s)
    pose : (3,) object pose (x, y, phi), phi wrapped to (-pi, pi]
    normal, tangential : normal force c_n and friction force c_t along t on the object
    slip : sliding velocity of the object relative to the link along t
    counts : int, contact points MuJoCo reports per pair
    penetration : deepest penetration per pair
    """

    time: float
    theta: Array
    joint_rate: Array
    pose: Array
    normal: Array
    tangential: Array
    slip: Array
    counts: IntArray
    penetration: Array


class _Simulation:
    """A compiled scene with helpers to place, settle, drive and measure it.

    Parameters
    ----------
    scene : Scene
    theta : (n_joints,) start joint angles (radians): the vertex spheres are placed for
        the pose at ``theta`` on ``sheet`` (see :func:`~dexplan.sim.mjcf.model_xml`)
    sheet : {"+", "-"}
    settings : SimSettings
    """

    def __init__(self, scene: Scene, theta: Array, sheet: str, settings: SimSettings) -> None:
        self._load(scene, settings, model_xml(scene, theta, sheet=sheet, settings=settings))
        m = self.model
        self.region_geom = {int(m.geom(f"vertex{i}").id): i for i in range(scene.n_contacts)}
        # the contacting object points relative to the centre of mass, object frame
        self.offsets = np.array([c.offset(scene.object) for c in scene.contacts])

    def _load(self, scene: Scene, settings: SimSettings, xml: str) -> None:
        """Compile the model ``xml`` (of :mod:`~dexplan.sim.mjcf`'s bodies and joints) and
        find the fingers' and the object's joint addresses."""
        mj = require_mujoco()
        self.mj = mj
        self.scene = scene
        self.settings = settings
        self.model = mj.MjModel.from_xml_string(xml)
        self.data = mj.MjData(self.model)
        m = self.model
        self.finger_q = np.array([m.joint(f.name).qposadr[0] for f in scene.fingers])
        self.finger_v = np.array([m.joint(f.name).dofadr[0] for f in scene.fingers])
        names = ("object_x", "object_y", "object_phi")
        self.object_q = np.array([m.joint(n).qposadr[0] for n in names])
        self.object_v = np.array([m.joint(n).dofadr[0] for n in names])
        self._force = np.zeros(6)

    # -- state
    def place(self, theta: Array, pose: Array) -> None:
        """Reset to rest at joint angles ``theta`` and object pose ``pose``."""
        d = self.data
        self.mj.mj_resetData(self.model, d)
        d.qpos[self.finger_q] = theta
        d.qpos[self.object_q] = pose
        self.mj.mj_forward(self.model, d)

    def set_friction(self, mu: float) -> None:
        """Set every contact pair's friction coefficient (0: frictionless pairs)."""
        m = self.model
        if mu == 0.0:
            m.pair_dim[:] = 1  # frictionless contacts (MuJoCo clamps a zero mu to 1e-5)
        else:
            m.pair_dim[:] = 3
            m.pair_friction[:, :2] = mu

    def save(self) -> _State:
        """The current state, for :meth:`restore`."""
        return (self.data.time, self.data.qpos.copy(), self.data.qvel.copy())

    def restore(self, state: _State) -> None:
        """Return to a state saved by :meth:`save`."""
        d = self.data
        self.mj.mj_resetData(self.model, d)
        d.time, d.qpos[:], d.qvel[:] = state[0], state[1], state[2]
        self.mj.mj_forward(self.model, d)

    # -- motion
    def hold(self, duration: float) -> None:
        """Run ``duration`` seconds with the joints held (servo rates 0)."""
        n = max(1, round(duration / self.settings.timestep))
        self.data.ctrl[:] = 0.0
        self.mj.mj_step(self.model, self.data, n)

    def theta(self) -> Array:
        """The current joint angles (radians)."""
        return np.array(self.data.qpos[self.finger_q])

    def step_towards(self, target: Array, steps: int) -> None:
        """Run ``steps`` steps with the servo rates that reach ``target`` at their end."""
        dt = steps * self.settings.timestep
        self.data.ctrl[:] = (target - self.theta()) / dt
        self.mj.mj_step(self.model, self.data, steps)

    # -- measurement
    def measure(self) -> _Sample:
        """The current joint state, pose, contact forces and sliding velocities."""
        d = self.data
        theta = self.theta()
        rate = np.array(d.qvel[self.finger_v])
        x, y, phi = (float(v) for v in d.qpos[self.object_q])
        n = contact_frames(self.scene, theta).normal
        t = np.stack([-n[:, 1], n[:, 0]], axis=-1)
        normal, tangential, counts, pen = self._contact_forces(n, t)
        return _Sample(
            time=float(d.time),
            theta=theta,
            joint_rate=rate,
            pose=np.array([x, y, float(wrap_angle(phi))]),
            normal=normal,
            tangential=tangential,
            slip=self._slip(rate, t),
            counts=counts,
            penetration=pen,
        )

    def _contact_forces(self, n: Array, t: Array) -> tuple[Array, Array, IntArray, Array]:
        """Per contact: normal force along ``n`` and friction force along ``t`` on the
        object (summed over MuJoCo's contact points), the number of points and the
        deepest penetration."""
        m, d, mj = self.model, self.data, self.mj
        nc = self.scene.n_contacts
        normal = np.zeros(nc)
        tangential = np.zeros(nc)
        counts = np.zeros(nc, dtype=np.int64)
        pen = np.zeros(nc)
        for k in range(d.ncon):
            con = d.contact[k]
            g1, g2 = int(con.geom1), int(con.geom2)
            if g2 in self.region_geom:
                i, sign = self.region_geom[g2], 1.0
            elif g1 in self.region_geom:  # MuJoCo may swap a pair's geoms
                i, sign = self.region_geom[g1], -1.0
            else:  # pragma: no cover - only the explicit pairs exist
                continue
            mj.mj_contactForce(m, d, k, self._force)
            # the contact frame's rows: normal (geom1 -> geom2), then the tangents;
            # the force acts on geom2. World force on the object, dexplan's plane:
            fw = sign * (con.frame.reshape(3, 3).T @ self._force[:3])
            fx, fy = fw[0], fw[2]
            normal[i] += fx * n[i, 0] + fy * n[i, 1]
            tangential[i] += fx * t[i, 0] + fy * t[i, 1]
            counts[i] += 1
            pen[i] = max(pen[i], -float(con.dist))
        return normal, tangential, counts, pen

    def _slip(self, rate: Array, t: Array) -> Array:
        """Per contact: velocity of the object's material point at the contact minus the
        link's material point there, along ``t``."""
        d, scene = self.data, self.scene
        x, y, phi = (float(v) for v in d.qpos[self.object_q])
        vx, vy, om = (float(v) for v in d.qvel[self.object_v])
        # the contact points relative to the centre of mass (lever arms), world frame
        rx, ry = world_points(
            0.0, 0.0, math.cos(phi), math.sin(phi), self.offsets[:, 0], self.offsets[:, 1]
        )
        rel_x, rel_y = vx - om * ry, vy + om * rx
        slip = np.zeros(scene.n_contacts)
        for i in range(scene.n_contacts):
            j = scene.contact_finger(i)
            hx = hy = 0.0
            if j is not None:  # the finger's velocity at the contact point
                b = scene.fingers[j].joint
                hx, hy = -rate[j] * (y + ry[i] - b[1]), rate[j] * (x + rx[i] - b[0])
            slip[i] = (rel_x[i] - hx) * t[i, 0] + (rel_y[i] - hy) * t[i, 1]
        return slip
