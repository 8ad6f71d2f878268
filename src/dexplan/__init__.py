"""dexplan: quasi-static dextrous manipulation planning with C-functions.

A hand (a fixed palm and revolute fingers) holds a convex polygon in the plane.
dexplan computes, for any joint angles, the object's pose on both solution sheets
in closed form, the paper's four labels (infeasible, singular, unstable, valid),
the frictionless contact forces, the friction bound mu_max, the joint-velocity
error margin, contact forces and joint torques with friction, maps of all of it,
and optimal joint trajectories.

Batch contract
--------------
Every numerical function takes joint angles as array_like of shape ``(..., 2)``
in **radians** (``theta[..., j]`` is the angle of ``scene.fingers[j]``) and returns
arrays shaped ``(..., k)``; a single configuration is the 0-d batch of shape ``(2,)``.
Degrees appear only in scene files, on the command line, in JSON/CSV output and in
result fields whose name ends in ``_deg``.

Examples
--------
>>> import numpy as np
>>> import dexplan
>>> scene = dexplan.default_scene()
>>> r = dexplan.analyse(scene, np.radians([105.0, 75.0]), sheet="+")
>>> dexplan.LABEL_NAMES[int(r.label)]
'valid'
"""

from dexplan.errors import (
    ConfigurationError,
    DexplanError,
    NoPathError,
    PlanningError,
    SceneError,
    VerificationError,
)
from dexplan.mechanics import (
    INFEASIBLE,
    LABEL_NAMES,
    SHEETS,
    SINGULAR,
    UNSTABLE,
    VALID,
    Friction,
    GraspAnalysis,
    Sheet,
    Tolerances,
    analyse,
    c_functions,
    contact_forces,
    contact_frames,
    contact_points,
    external_wrench,
    frictionless_normal_forces,
    grasp_labels,
    joint_torques,
    mu_max,
    normal_wrench_matrix,
    object_pose,
    sheet_geometry,
    sliding_velocities,
    sliding_velocity_matrix,
    tangential_wrench_matrix,
    velocity_margin_deg,
    why_invalid,
)
from dexplan.model import (
    DEFAULT_SCENE_TOML,
    Scene,
    default_scene,
    load_scene,
    scene_from_dict,
    scene_from_toml,
    scene_to_dict,
    scene_to_toml,
)

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_SCENE_TOML",
    "INFEASIBLE",
    "LABEL_NAMES",
    "SHEETS",
    "SINGULAR",
    "UNSTABLE",
    "VALID",
    "ConfigurationError",
    "DexplanError",
    "Friction",
    "GraspAnalysis",
    "NoPathError",
    "PlanningError",
    "Scene",
    "SceneError",
    "Sheet",
    "Tolerances",
    "VerificationError",
    "__version__",
    "analyse",
    "c_functions",
    "contact_forces",
    "contact_frames",
    "contact_points",
    "default_scene",
    "external_wrench",
    "frictionless_normal_forces",
    "grasp_labels",
    "joint_torques",
    "load_scene",
    "mu_max",
    "normal_wrench_matrix",
    "object_pose",
    "scene_from_dict",
    "scene_from_toml",
    "scene_to_dict",
    "scene_to_toml",
    "sheet_geometry",
    "sliding_velocities",
    "sliding_velocity_matrix",
    "tangential_wrench_matrix",
    "velocity_margin_deg",
    "why_invalid",
]
