"""The planning layer: optimal joint trajectories through the valid region of one sheet.

* :mod:`.objectives` - the registries: path quantities, objectives, constraints;
* :mod:`.graph` - the exact graph core (bottleneck and shortest routes);
* :mod:`.grid_graph` - the 16-connected grid graph with direction-aware edge values;
* :mod:`.verification` - dense checks of paths and of straight pieces;
* :mod:`.smoothing` - straightening and off-grid refinement;
* :mod:`.diagnosis` - the sheet, and why an end is not a valid grasp;
* :mod:`.measures` - the mechanics along any polyline;
* :mod:`.result` - :class:`Plan`;
* :mod:`.intercell` - :func:`plan_intercell`: plans through a chain of contact
  formations (:class:`InterCellPlan`);
* :mod:`.planner` - :class:`PlanRequest`, :class:`Planner`, :func:`plan_path`,
  :func:`plan_paths`;
* :mod:`.bounds` - proven bounds on the bottleneck objectives, ties broken by length,
  the Pareto front of length against a bottleneck (:func:`plan_bounded`).

Objectives (all exact on the grid graph; the registry lists them):

``length``
    Shortest path in joint space (degrees), Dijkstra.
``mu``
    Largest smallest mu_max along the path (a bottleneck path); the optimal bottleneck
    value is found exactly by bisection over the sorted distinct edge values with a
    reachability test, then the shortest path among the edges at or above it is returned
    (the lexicographic optimum).
``mean-mu``
    Smallest path integral of 1/mu_max (the well-posed form of "the best average mu_max":
    a path average would reward detours), Dijkstra with edge weight
    ``length * (1/mu_a + 1/mu_b) / 2``.
``margin``
    Largest smallest velocity margin (bottleneck, ties by length).
``force``
    Smallest largest normal contact force (bottleneck, ties by length).
``torque``
    Smallest largest absolute joint torque (bottleneck, ties by length).
``grip``
    Largest smallest normal contact force (bottleneck, ties by length): a grasp far from
    any contact opening.

Constraints (``min_mu``, ``min_margin``, ``max_force``, ``max_torque``) remove the edges
that violate them before any objective is optimised. The resulting path is checked
densely with the engine (``samples_per_step`` samples per grid step); an edge whose
straight segment leaves the valid region is removed and the plan is redone. With
``smooth=True`` the verified grid optimum is then straightened and, for the bottleneck
objectives, refined off the grid (:mod:`.smoothing`); ``smooth=False`` returns the exact
grid optimum.

Waypoint values: at a waypoint where the direction changes, each quantity is the worse of
its values for the arriving and the leaving move (forces and torques: the vector of the
move with the larger maximum), so the summary of a path is exactly the extreme of its
waypoint values and equals the planner's objective.

The engine: ``backend="numpy"`` is the reference; ``"compiled"`` runs the same formulas in
numba kernels (results equal to rounding, so plans equal up to floating-point ties);
``"auto"`` chooses as :func:`~dexplan.maps.compute_maps` does. What depends on the maps'
labels only is kept on the map set and shared by every plan on it.
"""

from dexplan.planning.bounds import (
    TIE_TOL,
    TIES,
    BoundedPlans,
    ObjectiveBound,
    ParetoFront,
    ParetoPoint,
    connectivity_bound,
    direction_bests,
    objective_bounds,
    pareto_front,
    plan_bounded,
    tie_break,
)
from dexplan.planning.graph import (
    Adjacency,
    Route,
    RouteGraph,
    best_route,
    route_graph,
    route_value,
)
from dexplan.planning.grid_graph import (
    DEFAULT_CONNECTIVITY,
    KNIGHT_MOVES,
    MOVES,
    MOVES_8,
    GridGraph,
)
from dexplan.planning.intercell import (
    TRANSITION_CANDIDATES,
    InterCellPlan,
    Segment,
    TransitionPoint,
    plan_intercell,
)
from dexplan.planning.measures import (
    DIRECTION_MODES,
    DirectionMode,
    PathMeasures,
    check_direction,
    path_measures,
)
from dexplan.planning.objectives import (
    CONSTRAINTS,
    OBJECTIVES,
    PATH_QUANTITIES,
    Constraint,
    Integrand,
    Kind,
    Objective,
    PathQuantity,
    constraint,
    objective,
    register_constraint,
    register_objective,
)
from dexplan.planning.planner import MAX_REPLANS, Planner, PlanRequest, plan_path, plan_paths
from dexplan.planning.result import Plan, json_float, summary_keys
from dexplan.planning.verification import DEFAULT_SAMPLES_PER_STEP, PathChecker

__all__ = [
    "CONSTRAINTS",
    "DEFAULT_CONNECTIVITY",
    "DEFAULT_SAMPLES_PER_STEP",
    "DIRECTION_MODES",
    "KNIGHT_MOVES",
    "MAX_REPLANS",
    "MOVES",
    "MOVES_8",
    "OBJECTIVES",
    "PATH_QUANTITIES",
    "TIES",
    "TIE_TOL",
    "TRANSITION_CANDIDATES",
    "Adjacency",
    "BoundedPlans",
    "Constraint",
    "DirectionMode",
    "GridGraph",
    "Integrand",
    "InterCellPlan",
    "Kind",
    "Objective",
    "ObjectiveBound",
    "ParetoFront",
    "ParetoPoint",
    "PathChecker",
    "PathMeasures",
    "PathQuantity",
    "Plan",
    "PlanRequest",
    "Planner",
    "Route",
    "RouteGraph",
    "Segment",
    "TransitionPoint",
    "best_route",
    "check_direction",
    "connectivity_bound",
    "constraint",
    "direction_bests",
    "json_float",
    "objective",
    "objective_bounds",
    "pareto_front",
    "path_measures",
    "plan_bounded",
    "plan_intercell",
    "plan_path",
    "plan_paths",
    "register_constraint",
    "register_objective",
    "route_graph",
    "route_value",
    "summary_keys",
    "tie_break",
]
