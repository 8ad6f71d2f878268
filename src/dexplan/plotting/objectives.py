"""How figures name, measure and style plans by objective, all from the planning registry.

Names come from :data:`dexplan.planning.OBJECTIVES` (each objective's ``title``, its
quantity's ``label`` and ``unit``), table rows from
:data:`dexplan.planning.PATH_QUANTITIES`, and the colour and line style of a plan from
:data:`OBJECTIVE_STYLES` (one fixed style per objective, the same in every figure; an
objective without one gets a spare style by its position in the registry). A newly
registered objective is named, tabulated and styled without any change here.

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

import numpy as np

from dexplan.planning import OBJECTIVES, PATH_QUANTITIES, Kind, Objective, PathQuantity, Plan

__all__ = [
    "HALO",
    "OBJECTIVE_STYLES",
    "PATH_COLOURS",
    "PATH_DASHES",
    "PATH_STROKES",
    "PathStyle",
    "TableRow",
    "bottleneck_index",
    "bottleneck_quantity",
    "bottleneck_text",
    "format_measure",
    "objective_measure",
    "objective_style",
    "objective_title",
    "path_label",
    "path_measure",
    "path_styles",
    "quantity_heading",
    "style_slot",
    "table_rows",
    "worst_name",
]

#: The halo under every path: dark, so that the light path colours read on the pale label
#: colours, the vermillion valid region, viridis and the red-blue maps alike.
HALO: Final = "#111111"


@dataclass(frozen=True)
class PathStyle:
    """How one path is drawn: its colour, the colour of the wider stroke (halo) under it,
    its dash pattern (a matplotlib line style) and the marker of its bottleneck point."""

    colour: str
    stroke: str
    dash: Any
    marker: str = "o"


#: One fixed style per registered objective, used by every path figure: light colours
#: over a dark halo, never black and never dashed (black dashes are the maps' zero
#: contours and outlines). An objective missing here gets a style of :data:`PATH_COLOURS`.
OBJECTIVE_STYLES: Final[dict[str, PathStyle]] = {
    "length": PathStyle("#ffffff", HALO, "solid", "o"),
    "mu": PathStyle("#ff5fd2", HALO, "solid", "D"),
    "mean-mu": PathStyle("#ffb000", HALO, "solid", "s"),
    "margin": PathStyle("#2ee6ff", HALO, "solid", "P"),
    "force": PathStyle("#9dff5c", HALO, "solid", "8"),
    "torque": PathStyle("#c9a8ff", HALO, "solid", "p"),
    "grip": PathStyle("#fff04d", HALO, "solid", "h"),
}

#: Spare path colours (an objective without a fixed style, a second path of one
#: objective), each over the dark halo.
PATH_COLOURS: Final = ("#ff8a5c", "#8fd3ff", "#e0e0e0", "#ffd6f0", "#b0ffd0", "#ffe0a0")
#: The stroke under each spare colour.
PATH_STROKES: Final = tuple(HALO for _ in PATH_COLOURS)
#: Spare line styles (a different cycle length than the colours); no plain dashes.
PATH_DASHES: Final[tuple[Any, ...]] = ("solid", "dashdot", (0, (1, 1.2)), (0, (8, 2, 1, 2)))


def style_slot(objective: str) -> int:
    """The style slot of an objective: its position in the registry (an unregistered
    name: the first slot after them)."""
    names = list(OBJECTIVES)
    return names.index(objective) if objective in names else len(names)


def objective_style(objective: str) -> PathStyle:
    """The fixed style of an objective (:data:`OBJECTIVE_STYLES`, else by its slot)."""
    return _style(style_slot(objective), objective)


def _style(slot: int, objective: str | None = None) -> PathStyle:
    names = list(OBJECTIVES)
    name = objective if objective is not None else names[slot] if slot < len(names) else None
    if slot < len(names) and name in OBJECTIVE_STYLES:
        return OBJECTIVE_STYLES[name]
    k = slot - len(names) if slot >= len(names) else slot
    return PathStyle(
        PATH_COLOURS[k % len(PATH_COLOURS)],
        PATH_STROKES[k % len(PATH_STROKES)],
        PATH_DASHES[k % len(PATH_DASHES)],
        "X",
    )


def path_styles(paths: Sequence[Plan]) -> list[PathStyle]:
    """The style of each path: its objective's fixed style; a path whose objective is
    already taken by an earlier one gets the next spare style."""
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


def bottleneck_quantity(objective: str) -> PathQuantity | None:
    """The path quantity whose worst waypoint is an objective's bottleneck: a bottleneck
    objective's own quantity, mu_max for an integral of 1/mu_max, None for the length."""
    o = OBJECTIVES.get(objective)
    if o is None:
        return None
    if o.quantity is not None:
        return o.quantity
    if o.integrand is not None and "mu_max" in o.integrand.label:
        return PATH_QUANTITIES.get("mu_max")
    return None


def bottleneck_index(path: Plan) -> int | None:
    """The waypoint where the path's objective's value is worst (the first such), or None
    (no bottleneck quantity, or no finite value)."""
    q = bottleneck_quantity(path.objective)
    if q is None or q.name not in path.values:
        return None
    v = np.asarray(path.values[q.name], dtype=float)
    if v.size == 0 or np.all(np.isnan(v)):
        return None
    v = np.where(np.isnan(v), q.nan_value, v)
    return int(np.argmin(v) if q.sign > 0 else np.argmax(v))


def bottleneck_text(path: Plan, index: int) -> str:
    """The label of a bottleneck point: ``"min mu_max 0.389"``, ``"min margin 61.9 deg"``."""
    q = bottleneck_quantity(path.objective)
    if q is None:
        return ""
    value = float(path.values[q.name][index])
    return f"{q.heading} {value:.3g}" + (f" {q.unit}" if q.unit else "")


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
