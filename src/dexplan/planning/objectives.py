"""What a plan can optimise and bound: the registries of path quantities, objectives and
constraints.

A :class:`PathQuantity` is a per-point value of the mechanics that a path is judged by
(mu_max, the velocity margin, the largest normal force, ...), with the direction in which
it is better. An :class:`Objective` is either a bottleneck of a quantity (the path's worst
value, maximised or minimised) or a sum (the path length, or a path integral). A
:class:`Constraint` bounds a quantity everywhere along the path. Everything else - the
grid graph's edge values, the exact solvers, straightening and refinement, the plan's
summary, the command-line choices, the figures' names - is driven by these entries: a new
objective is one :func:`register_objective` call (with its quantity) and its test.

Examples
--------
>>> tuple(OBJECTIVES)
('length', 'mu', 'mean-mu', 'margin', 'force', 'torque', 'grip')
>>> o = objective("grip")
>>> o.kind.value, o.quantity.name, o.quantity.sign, o.summary
('bottleneck', 'min_normal_force', 1, 'min_normal_force')
>>> constraint("max_force").option, constraint("max_force").relation
('--max-force', '<=')
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from dexplan.errors import ConfigurationError

__all__ = [
    "CONSTRAINTS",
    "OBJECTIVES",
    "PATH_QUANTITIES",
    "Constraint",
    "Integrand",
    "Kind",
    "Objective",
    "PathQuantity",
    "PointFields",
    "constraint",
    "edge_value_names",
    "integrands",
    "objective",
    "path_quantity",
    "register_constraint",
    "register_objective",
    "register_path_quantity",
]

Array = NDArray[np.float64]


class PointFields(Protocol):
    """The per-point fields a path quantity may read (arrays with a common batch shape;
    per-contact and per-joint ones have a trailing axis)."""

    @property
    def mu_max(self) -> Array: ...

    @property
    def normal_forces(self) -> Array: ...

    @property
    def joint_torques(self) -> Array: ...

    @property
    def velocity_margin_deg(self) -> Array: ...


class Kind(Enum):
    """How an objective judges a path."""

    #: the path's worst value of a quantity (its smallest if larger is better)
    BOTTLENECK = "bottleneck"
    #: a sum over the path: its length, or the path integral of a per-point integrand
    SUM = "sum"


@dataclass(frozen=True)
class PathQuantity:
    """A per-point value that objectives and constraints bound along a path.

    Attributes
    ----------
    name : str
        Its name in edge values, waypoint values and the plan's summary (``min_...`` or
        ``max_...`` there: :attr:`summary`).
    sign : {+1, -1}
        +1: larger is better (a path's value is its smallest); -1: smaller is better.
    label : str
        What it is, for messages and figures ("mu_max", "largest normal contact force").
    unit : str
    of : callable
        The value from per-point fields (:class:`PointFields`: an analysis, or an engine's
        point or directional values), batch shape in and out.
    summary : str
        The plan's summary field: the path's worst value.
    heading : str
        Its column heading in the plan's printed table ("min mu_max").
    directional : bool
        It depends on the direction of motion itself, not only on the sign pattern of the
        sliding velocities (the velocity margin): of directional values
        (:class:`~dexplan.engine.DirectionalValues`) it is (n, m), one per direction,
        not (n, S), one per slot.
    """

    name: str
    sign: int
    label: str
    unit: str
    of: Callable[[Any], Array]
    summary: str
    heading: str
    directional: bool = False

    def at(self, fields: Any) -> Array:
        """Its values from per-point fields (``of``, as an array)."""
        return np.asarray(self.of(fields))

    def worse(self, a: Array, b: Array, out: Array | None = None) -> Array:
        """Elementwise the worse of two values (NaN propagates), into ``out`` if given."""
        f = np.minimum if self.sign > 0 else np.maximum
        return np.asarray(f(a, b) if out is None else f(a, b, out=out))

    def worst(self, values: Array) -> float:
        """The worst of a path's values."""
        return float(values.min()) if self.sign > 0 else float(values.max())

    @property
    def nan_value(self) -> float:
        """The value an undefined (NaN) value counts as: the worst possible."""
        return -np.inf if self.sign > 0 else np.inf


@dataclass(frozen=True)
class Integrand:
    """A per-point value whose path integral a sum objective minimises.

    Attributes
    ----------
    name : str
        Its edge value in the grid graph: the mean of its two end values (trapezoid rule).
    label : str
        What is integrated, for messages ("1/mu_max").
    of : callable
        The per-point value from :class:`PointFields`.
    summary : str
        The plan's summary field: the path integral (degrees times the value).
    """

    name: str
    label: str
    of: Callable[[Any], Array]
    summary: str


@dataclass(frozen=True)
class Objective:
    """Something a plan optimises.

    Attributes
    ----------
    name : str
        The ``--objective`` choice.
    kind : Kind
    description : str
        One line for the command line's help and the README's table.
    summary : str
        The plan's field that holds the optimised value.
    quantity : PathQuantity, optional
        The bounded quantity (bottleneck objectives).
    integrand : Integrand, optional
        Sum objectives: what is integrated along the path (None: 1, i.e. the length).
    title : str
        Short human name for figures and tables ("mu_max", "shortest").
    """

    name: str
    kind: Kind
    description: str
    summary: str
    title: str
    quantity: PathQuantity | None = None
    integrand: Integrand | None = None

    @property
    def sign(self) -> int:
        """+1: the value is maximised; -1: minimised."""
        return self.quantity.sign if self.quantity is not None else -1

    def better(self, a: float, b: float) -> bool:
        """Whether value ``a`` is strictly better than ``b``."""
        return self.sign * a > self.sign * b


@dataclass(frozen=True)
class Constraint:
    """A bound on a path quantity everywhere along the path.

    ``min_*`` constraints bound a quantity that is better larger from below, ``max_*``
    ones a quantity that is better smaller from above.
    """

    name: str
    quantity: PathQuantity
    option: str
    what: str

    @property
    def relation(self) -> str:
        """ ">=" or "<=": how the path's values relate to the limit."""
        return ">=" if self.quantity.sign > 0 else "<="

    def holds(self, values: Array, limit: float) -> NDArray[np.bool_]:
        """Elementwise whether ``values`` meet ``limit`` (NaN never does)."""
        s = self.quantity.sign
        return np.asarray(s * values >= s * limit)


#: Registered path quantities, objectives and constraints, in the order they are listed.
PATH_QUANTITIES: dict[str, PathQuantity] = {}
OBJECTIVES: dict[str, Objective] = {}
CONSTRAINTS: dict[str, Constraint] = {}


def register_path_quantity(q: PathQuantity) -> PathQuantity:
    """Register a path quantity (its name must be new)."""
    if q.name in PATH_QUANTITIES:
        raise ValueError(f"path quantity {q.name!r} is registered twice")
    PATH_QUANTITIES[q.name] = q
    return q


def register_objective(o: Objective) -> Objective:
    """Register an objective (and its quantity, if new)."""
    if o.name in OBJECTIVES:
        raise ValueError(f"objective {o.name!r} is registered twice")
    if o.quantity is not None and o.quantity.name not in PATH_QUANTITIES:
        register_path_quantity(o.quantity)
    OBJECTIVES[o.name] = o
    return o


def register_constraint(c: Constraint) -> Constraint:
    """Register a constraint."""
    if c.name in CONSTRAINTS:
        raise ValueError(f"constraint {c.name!r} is registered twice")
    CONSTRAINTS[c.name] = c
    return c


def _known(names: Any) -> str:
    return ", ".join(names)


def objective(name: str | Objective) -> Objective:
    """The objective called ``name`` (ConfigurationError if there is none)."""
    if isinstance(name, Objective):
        return name
    o = OBJECTIVES.get(name)
    if o is None:
        raise ConfigurationError(f"objective must be one of {_known(OBJECTIVES)}, got {name!r}")
    return o


def constraint(name: str) -> Constraint:
    """The constraint called ``name`` (ConfigurationError if there is none)."""
    c = CONSTRAINTS.get(name)
    if c is None:
        raise ConfigurationError(f"constraint must be one of {_known(CONSTRAINTS)}, got {name!r}")
    return c


def path_quantity(name: str) -> PathQuantity:
    """The path quantity called ``name``."""
    q = PATH_QUANTITIES.get(name)
    if q is None:
        raise ConfigurationError(
            f"unknown path quantity {name!r} (known: {_known(PATH_QUANTITIES)})"
        )
    return q


# ----------------------------------------------------------------------------
# the built-in entries
# ----------------------------------------------------------------------------

MU_MAX = register_path_quantity(
    PathQuantity("mu_max", +1, "mu_max", "", lambda f: f.mu_max, "min_mu_max", "min mu_max")
)
MARGIN = register_path_quantity(
    PathQuantity(
        "velocity_margin_deg",
        +1,
        "velocity margin (deg)",
        "deg",
        lambda f: f.velocity_margin_deg,
        summary="min_velocity_margin_deg",
        heading="min margin",
        directional=True,
    )
)
MAX_FORCE = register_path_quantity(
    PathQuantity(
        "max_normal_force",
        -1,
        "largest normal contact force",
        "N",
        lambda f: f.normal_forces.max(-1),
        summary="max_normal_force",
        heading="max c_n",
    )
)
MAX_TORQUE = register_path_quantity(
    PathQuantity(
        "max_abs_joint_torque",
        -1,
        "largest absolute joint torque",
        "N m",
        lambda f: np.abs(f.joint_torques).max(-1),
        summary="max_abs_joint_torque",
        heading="max |tau|",
    )
)

register_objective(
    Objective(
        "length", Kind.SUM, "shortest path in joint space (degrees)", "length_deg", "shortest"
    )
)
register_objective(
    Objective(
        "mu",
        Kind.BOTTLENECK,
        "the largest smallest mu_max along the path (a bottleneck path), ties broken by length",
        "min_mu_max",
        "largest min mu_max",
        quantity=MU_MAX,
    )
)
register_objective(
    Objective(
        "mean-mu",
        Kind.SUM,
        "the smallest integral of 1/mu_max along the path (maximising a path average would "
        "reward detours); the mean is reported",
        "integral_inverse_mu",
        "smallest integral of 1/mu_max",
        integrand=Integrand(
            "mean_inverse_mu", "1/mu_max", lambda f: 1.0 / f.mu_max, summary="integral_inverse_mu"
        ),
    )
)
register_objective(
    Objective(
        "margin",
        Kind.BOTTLENECK,
        "the largest smallest velocity margin",
        "min_velocity_margin_deg",
        "largest min margin",
        quantity=MARGIN,
    )
)
register_objective(
    Objective(
        "force",
        Kind.BOTTLENECK,
        "the smallest largest normal contact force",
        "max_normal_force",
        "smallest max force",
        quantity=MAX_FORCE,
    )
)
register_objective(
    Objective(
        "torque",
        Kind.BOTTLENECK,
        "the smallest largest absolute joint torque",
        "max_abs_joint_torque",
        "smallest max torque",
        quantity=MAX_TORQUE,
    )
)
register_objective(
    Objective(
        "grip",
        Kind.BOTTLENECK,
        "the largest smallest normal contact force (a grasp far from any contact opening "
        "resists disturbances)",
        "min_normal_force",
        "largest min normal force",
        quantity=PathQuantity(
            "min_normal_force",
            +1,
            "smallest normal contact force",
            "N",
            lambda f: f.normal_forces.min(-1),
            summary="min_normal_force",
            heading="min c_n",
        ),
    )
)

register_constraint(Constraint("min_mu", MU_MAX, "--min-mu", "smallest mu_max"))
register_constraint(
    Constraint("min_margin", MARGIN, "--min-margin", "smallest velocity margin (deg)")
)
register_constraint(
    Constraint("max_force", MAX_FORCE, "--max-force", "largest normal contact force")
)
register_constraint(
    Constraint("max_torque", MAX_TORQUE, "--max-torque", "largest absolute joint torque")
)


def integrands() -> dict[str, Integrand]:
    """The integrands of the registered sum objectives, by edge-value name."""
    return {o.integrand.name: o.integrand for o in OBJECTIVES.values() if o.integrand is not None}


def edge_value_names() -> tuple[str, ...]:
    """Every edge value a grid graph can carry: each path quantity, each integrand."""
    return (*PATH_QUANTITIES, *integrands())
