"""How figures name, measure and style plans by objective, all from the planning registry.

Names come from :data:`dexplan.planning.OBJECTIVES` (each objective's ``title``, its
quantity's ``label`` and ``unit``), table rows from
:data:`dexplan.planning.PATH_QUANTITIES`, and the colour and line style of a plan from
its objective's position in the registry. A newly registered objective is named,
tabulated and styled without any change here.

Examples
--------
>>> from dexplan.planning import OBJECTIVES
>>> worst_name(OBJECTIVES["mu"].quantity), worst_name(OBJECTIVES["margin"].quantity)
('smallest mu_max', 'smallest velocity margin')
>>> objective_measure(OBJECTIVES["grip"])
('smallest normal contact force', 'N')
>>> objective_measure(OBJECTIVES["length"])
('length', 'deg')
>>> [r.heading for r in table_rows()][:3]
['length (deg)', 'smallest mu_max', 'smallest velocity margin (deg)']
>>> style_slot("length"), style_slot("mu"), style_slot("grip")
(0, 1, 6)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Final

from dexplan.planning import OBJECTIVES, PATH_QUANTITIES, Kind, Objective, PathQuantity, Plan

__all__ = [
    "PATH_COLOURS",
    "PATH_DASHES",
    "PATH_STROKES",
    "PathStyle",
    "TableRow",
    "format_measure",
    "objective_measure",
    "objective_title",
    "path_label",
    "path_measure",
    "path_styles",
    "quantity_heading",
    "style_slot",
    "table_rows",
    "worst_name",
]

#: Path colours, by style slot: white and black read on the pale label colours, the
#: vermillion valid region and the viridis / red-blue quantity maps alike (the paper's
#: two paths); further paths get Okabe-Ito colours.
PATH_COLOURS: Final = (
    "#ffffff",
    "#000000",
    "#56b4e9",
    "#cc79a7",
    "#009e73",
    "#e69f00",
    "#0072b2",
    "#f0e442",
)
#: The stroke under each path colour: black under white and the colours, white under black.
PATH_STROKES: Final = tuple("#ffffff" if c == "#000000" else "#000000" for c in PATH_COLOURS)
#: Line styles, by style slot (a different cycle length than the colours: 40 distinct pairs).
PATH_DASHES: Final[tuple[Any, ...]] = (
    "solid",
    (0, (4, 1.5)),
    (0, (1, 1.2)),
    "dashdot",
    (0, (8, 2, 2, 2)),
)


@dataclass(frozen=True)
class PathStyle:
    """How one path is drawn: its colour, the colour of the wider stroke under it, its
    dash pattern (a matplotlib line style)."""

    colour: str
    stroke: str
    dash: Any


def style_slot(objective: str) -> int:
    """The style slot of an objective: its position in the registry (an unregistered
    name: the first slot after them)."""
    names = list(OBJECTIVES)
    return names.index(objective) if objective in names else len(names)


def _style(slot: int) -> PathStyle:
    k = slot % len(PATH_COLOURS)
    return PathStyle(PATH_COLOURS[k], PATH_STROKES[k], PATH_DASHES[slot % len(PATH_DASHES)])


def path_styles(paths: Sequence[Plan]) -> list[PathStyle]:
    """The style of each path: its objective's slot; a path whose objective (or slot) is
    already taken by an earlier one gets the next free slot after the registry's."""
    taken: set[int] = set()
    spare = len(OBJECTIVES)
    out = []
    for p in paths:
        slot = style_slot(p.objective)
        if slot in taken:
            while spare in taken:
                spare += 1
            slot = spare
        taken.add(slot)
        out.append(_style(slot))
    return out


def worst_name(q: PathQuantity) -> str:
    """What a path's value of ``q`` is called: its worst value along the path
    ("smallest mu_max", "largest normal contact force"); a unit the label names in
    parentheses is left out (it follows the value)."""
    label = q.label
    if q.unit and label.endswith(f" ({q.unit})"):
        label = label[: -len(q.unit) - 3]
    word = "smallest" if q.sign > 0 else "largest"
    return label if label.startswith(f"{word} ") else f"{word} {label}"


def quantity_heading(q: PathQuantity) -> str:
    """A table heading for a path's value of ``q``, with its unit."""
    name = worst_name(q)
    return f"{name} ({q.unit})" if q.unit else name


def objective_measure(o: Objective) -> tuple[str, str]:
    """The name and unit of the plan value an objective optimises (its ``summary``)."""
    if o.kind is Kind.BOTTLENECK and o.quantity is not None:
        return worst_name(o.quantity), o.quantity.unit
    if o.integrand is not None:  # over the path in degrees (as the comparison table says)
        return f"integral of {o.integrand.label}", "deg"
    return "length", "deg"


def format_measure(name: str, unit: str, value: float) -> str:
    """``"smallest mu_max 0.3892"``, ``"length 48.9 deg"`` (4 significant digits)."""
    text = f"{value:.4g}" if not math.isinf(value) else "unbounded" if value > 0 else "-inf"
    return f"{name} {text}" + (f" {unit}" if unit else "")


def objective_title(name: str) -> str:
    """The short human name of an objective ("largest min mu_max"), or "" if unknown."""
    o = OBJECTIVES.get(name)
    return "" if o is None else o.title


def path_measure(path: Plan) -> str:
    """The value the path's objective optimises, named ("smallest mu_max 0.3892"), or ""
    for an objective the registry does not know."""
    o = OBJECTIVES.get(path.objective)
    if o is None:
        return ""
    name, unit = objective_measure(o)
    return format_measure(name, unit, float(path.summary[o.summary]))


def path_label(path: Plan, *, short: bool = False) -> str:
    """A legend entry for a path: its objective (with its title unless ``short``) and the
    measure it optimises.

    Examples
    --------
    ``"mu (largest min mu_max): smallest mu_max 0.3892"``, short ``"mu: smallest mu_max
    0.3892"``.
    """
    title = objective_title(path.objective)
    name = path.objective if short or not title else f"{path.objective} ({title})"
    return f"{name}: {path_measure(path)}"


@dataclass(frozen=True)
class TableRow:
    """A row of the comparison table: its heading, the plan's attribute (a summary field
    or a count), the format of a cell and which value is best (None: no best)."""

    heading: str
    attr: str
    fmt: str
    best: Callable[[Sequence[float]], float] | None


def table_rows() -> list[TableRow]:
    """The comparison table's rows: the length, each path quantity's worst value, the
    mean mu_max, each sum objective's path integral, then the waypoint and sample counts."""
    rows = [TableRow("length (deg)", "length_deg", "{:.4g}", min)]
    for q in PATH_QUANTITIES.values():
        rows.append(TableRow(quantity_heading(q), q.summary, "{:.4g}", max if q.sign > 0 else min))
    rows.append(TableRow("mean mu_max", "mean_mu_max", "{:.4g}", max))
    for o in OBJECTIVES.values():
        if o.integrand is not None:
            f = o.integrand
            rows.append(TableRow(f"integral of {f.label} (deg)", f.summary, "{:.4g}", min))
    rows.append(TableRow("waypoints", "n_waypoints", "{:d}", None))
    rows.append(TableRow("verified samples", "verified_samples", "{:d}", None))
    return rows
