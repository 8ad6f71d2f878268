"""The mechanics layer: pose, statics, sliding, friction and the per-point analysis
(docs/mechanics.md), in NumPy, on batches of joint angles.

Modules by kind of operation:

* :mod:`.geometry` - the sheets, angle wrapping, the one rigid transform;
* :mod:`.pose` - the closed-form pose on both sheets, link frames, C-functions;
* :mod:`.statics` - W_n, W_t, frictionless forces, labels, joint torques;
* :mod:`.sliding` - the sliding-velocity matrix K, xi, the velocity margin;
* :mod:`.friction` - per-contact friction, beta and alpha_i, mu_max, forces at mu;
* :mod:`.analysis` - everything at once, and the list of per-point quantities;
* :mod:`.diagnosis` - why a configuration is not valid, in words.

This is the reference implementation: the compiled engine computes the same formulas
and is tested against it.
"""

from dexplan.mechanics.analysis import (
    QUANTITIES,
    ContactForces,
    GraspAnalysis,
    Quantity,
    QuantityFields,
    analyse,
    analyse_geometry,
    contact_forces,
    joint_torques,
    mu_max,
    quantity,
    velocity_margin_deg,
)
from dexplan.mechanics.diagnosis import why_invalid
from dexplan.mechanics.friction import Friction, as_friction, check_mu
from dexplan.mechanics.geometry import (
    SHEETS,
    Sheet,
    as_joint_angles,
    check_sheet,
    world_points,
    wrap_angle,
)
from dexplan.mechanics.muspace import MuSlices, MuSpace, mu_slices, mu_space
from dexplan.mechanics.pose import (
    PARALLEL_TOL,
    ContactFrames,
    SheetGeometry,
    c_functions,
    contact_frames,
    contact_offsets,
    contact_points,
    object_pose,
    sheet_geometry,
)
from dexplan.mechanics.sliding import (
    motion_of,
    sliding_velocities,
    sliding_velocity_matrix,
    unit_joint_velocity,
)
from dexplan.mechanics.statics import (
    DEFAULT_TOLERANCES,
    DET_TOL,
    GEOMETRY_TOL,
    INFEASIBLE,
    LABEL_NAMES,
    ROLLING_TOL,
    SINGULAR,
    UNSTABLE,
    VALID,
    Tolerances,
    external_wrench,
    frictionless_normal_forces,
    grasp_labels,
    normal_wrench_matrix,
    tangential_wrench_matrix,
)

__all__ = [
    "DEFAULT_TOLERANCES",
    "DET_TOL",
    "GEOMETRY_TOL",
    "INFEASIBLE",
    "LABEL_NAMES",
    "PARALLEL_TOL",
    "QUANTITIES",
    "ROLLING_TOL",
    "SHEETS",
    "SINGULAR",
    "UNSTABLE",
    "VALID",
    "ContactForces",
    "ContactFrames",
    "Friction",
    "GraspAnalysis",
    "MuSlices",
    "MuSpace",
    "Quantity",
    "QuantityFields",
    "Sheet",
    "SheetGeometry",
    "Tolerances",
    "analyse",
    "analyse_geometry",
    "as_friction",
    "as_joint_angles",
    "c_functions",
    "check_mu",
    "check_sheet",
    "contact_forces",
    "contact_frames",
    "contact_offsets",
    "contact_points",
    "external_wrench",
    "frictionless_normal_forces",
    "grasp_labels",
    "joint_torques",
    "motion_of",
    "mu_max",
    "mu_slices",
    "mu_space",
    "normal_wrench_matrix",
    "object_pose",
    "quantity",
    "sheet_geometry",
    "sliding_velocities",
    "sliding_velocity_matrix",
    "tangential_wrench_matrix",
    "unit_joint_velocity",
    "velocity_margin_deg",
    "why_invalid",
    "world_points",
    "wrap_angle",
]
