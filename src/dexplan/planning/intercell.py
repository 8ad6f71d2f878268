"""Inter-cell plans: a path through a chain of contact formations (issue 13).

A plan from a start grasp in one formation (:class:`~dexplan.formations.Formation`) to a
goal in another is a sequence of intra-cell segments, each planned by the ordinary planner
(:class:`~dexplan.planning.planner.Planner`) in its formation's scene and sheet, joined at
points of the edge-flush curves (:class:`~dexplan.formations.Transition`) where the object
rolls from one vertex onto its neighbour on one contact link.

How the plan is found (:func:`plan_intercell`):

1. **Cells.** A cell is (formation, sheet, connected component of the formation's valid
   grid points on that sheet, 8-connected as the planner's regions are). Each valid flush
   point of the atlas joins the cell of the source formation on its side of the curve to
   the cell of the target formation on the other side (the cell of the valid grid point
   nearest to the point stepped :data:`~dexplan.formations.SIDE_STEP_DEG` into that side).
   The valid points of a transition that join the same two cells form one **crossing**.
2. **The chain.** Up to ``candidates`` points spread evenly along each crossing's curve are
   its candidate transition points. A Dijkstra search over states (point, cell) finds the
   chain of crossings from the start's cell to the goal's whose straight-line joint-space
   length through candidate points (a lower bound of the path length) plus the
   ``transition_penalty`` per transition (for the ``length`` objective; for the others the
   penalty counts one transition as that many degrees) is smallest.
3. **The transition points.** Along that chain, every candidate segment is planned for the
   objective (start to each candidate of the first crossing, each candidate to each of the
   next, ..., each candidate of the last crossing to the goal) and a dynamic programme over
   the stages picks the candidates whose whole plan is best (sums add; bottlenecks take
   the worst segment, ties by length).

A segment's end at a transition point lies on the flush curve (to
:data:`~dexplan.formations.TRANSITION_TOL_DEG`): there one inequality of the formation is
an equality, and the grasp's label at the exact point may be "infeasible" by rounding. Such
an end is planned :data:`~dexplan.formations.SIDE_STEP_DEG` into the formation's side of
the curve (along the gradient of its flush function) and the segment's end waypoint is then
moved back onto the exact flush point and the segment measured again (``start_step_deg`` /
``goal_step_deg`` of a segment say which ends were stepped). Consecutive segments
therefore share the transition point exactly, and the object's pose there agrees in both
formations.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from collections.abc import Mapping, MutableMapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan._arrays import frozen_copy
from dexplan.errors import ConfigurationError, DexplanError, PlanningError
from dexplan.formations import (
    SIDE_STEP_DEG,
    CellAtlas,
    Formation,
    cell_atlas,
    formation_of,
)
from dexplan.maps import MapSet, compute_maps, fmt_deg
from dexplan.mechanics import DEFAULT_TOLERANCES, SHEETS, Sheet, Tolerances, check_sheet
from dexplan.mechanics.pose import sheet_geometry
from dexplan.mechanics.statics import LABEL_NAMES, VALID, grasp_labels
from dexplan.model import Scene
from dexplan.planning.measures import DirectionMode, PathMeasures, measure_path
from dexplan.planning.objectives import PATH_QUANTITIES, Kind, Objective, integrands, objective
from dexplan.planning.planner import MAX_REPLANS, Planner, PlanRequest
from dexplan.planning.result import Plan, json_float
from dexplan.planning.verification import DEFAULT_SAMPLES_PER_STEP

__all__ = [
    "INTERCELL_CONNECTIVITY",
    "TRANSITION_CANDIDATES",
    "InterCellPlan",
    "Segment",
    "TransitionPoint",
    "formation_from_contacts",
    "plan_intercell",
]

Array = NDArray[np.float64]

#: Move directions of the segments' grids. 16, not the intra-cell planner's 32: on the
#: default scene's query (105, 75) -> (136, 123) onto 1-5-4, 16 directions give the better
#: mu plan (min mu_max 0.2901 against 0.2770 with 32, grid 401) and one that MuJoCo replays
#: through exactly the planned formations, where the 32-direction plan's tighter corners
#: open two contacts for a moment in the frictionless replay.
INTERCELL_CONNECTIVITY: Final = 16

#: Candidate transition points per crossing, spread evenly along its curve.
TRANSITION_CANDIDATES: Final = 8

#: A flush point whose nearest valid grid point of a formation is farther than this many
#: grid steps is not joined to any of that formation's cells.
_CELL_REACH: Final = 2.5

#: Cost of one transition in the chain search besides the penalty (degrees): breaks ties
#: towards fewer transitions.
_HOP: Final = 1e-9

Cell = tuple[int, int, int]  # (formation index, sheet ordinal, component label)


# ----------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Segment:
    """One intra-cell segment of an inter-cell plan.

    Attributes
    ----------
    formation : Formation
        The segment's contact formation.
    plan : Plan
        Its plan in the formation's scene (``plan.sheet`` its sheet); the first and last
        waypoints are the segment's exact ends (a transition point on the flush curve, or
        the requested start or goal).
    start_step_deg, goal_step_deg : float
        How far into the formation's side of the flush curve the planner's start and
        goal were (0: the exact point was accepted as an end).
    """

    formation: Formation
    plan: Plan
    start_step_deg: float = 0.0
    goal_step_deg: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """The segment's JSON document: its contacts and formation, then the plan's."""
        return {
            "contacts": self.formation.to_list(),
            "formation": self.formation.label,
            "start_step_deg": self.start_step_deg,
            "goal_step_deg": self.goal_step_deg,
            **self.plan.to_dict(),
        }


@dataclass(frozen=True, eq=False)
class TransitionPoint:
    """Where an inter-cell plan passes from one formation to the next.

    Attributes
    ----------
    contact : int
        The contact (0-based, the scene's order) whose vertex changes, on ``link``.
    link : str
    edge : (int, int)
        The vertex (0-based) on the link before and after: the object's edge between them
        lies flush on the link at the point.
    theta_deg : (2,) the point (degrees), on the flush curve
    source, target : Formation
        The formations before and after.
    source_sheet, target_sheet : str
    pose : (3,) the object's pose there, x, y, phi (degrees), in the source formation
    candidates : int
        Candidate points of this crossing that were planned.
    curve_valid_length_deg : float
        Length of the valid part of the transition's whole flush curve (the atlas').
    """

    contact: int
    link: str
    edge: tuple[int, int]
    theta_deg: Array
    source: Formation
    target: Formation
    source_sheet: str
    target_sheet: str
    pose: Array
    candidates: int
    curve_valid_length_deg: float

    def to_dict(self) -> dict[str, Any]:
        """JSON: ``link``, ``edge`` (1-based vertices, before and after), ``theta_deg``, ..."""
        return {
            "link": self.link,
            "contact": self.contact + 1,
            "edge": [self.edge[0] + 1, self.edge[1] + 1],
            "theta_deg": self.theta_deg.tolist(),
            "from": self.source.label,
            "to": self.target.label,
            "from_sheet": self.source_sheet,
            "to_sheet": self.target_sheet,
            "pose": self.pose.tolist(),
            "candidates": self.candidates,
            "curve_valid_length_deg": self.curve_valid_length_deg,
        }


@dataclass(frozen=True, eq=False)
class InterCellPlan:
    """A plan through a chain of contact formations.

    Attributes
    ----------
    segments : tuple of Segment
        The intra-cell segments in order; each one's last waypoint is the next one's first
        (a transition point, exactly).
    transitions : tuple of TransitionPoint
        ``len(segments) - 1`` transition points.
    path : Plan
        The whole trajectory as one plan (sheet: the first segment's): waypoints of every
        segment, each transition point once; at a transition point each path quantity is
        the worse of its two segments' values there (forces and torques: those of the
        segment whose largest one is larger), so the summary is over the whole plan:
        lengths and path integrals add, ``mean_mu_max`` is the length-weighted mean of
        the segments', each worst value is the worst segment's. ``verified_samples`` and
        ``replans`` are the segments' sums.
    formation_labels : tuple of str
        The formation of each waypoint of ``path`` ("1-5-3"; at a transition point
        "1-5-3|1-5-4").
    segment_index : ndarray of int (k,)
        The segment of each waypoint of ``path`` (a transition point: the later segment).
    transition_penalty : float
        The penalty per transition, in the objective's units.
    penalised_objective_value : float
        ``path.objective_value`` worsened by ``transition_penalty`` per transition (added
        for a minimised objective, subtracted for a maximised one).
    search : mapping
        How the plan was found: ``chain_candidates`` (cells and crossings considered),
        ``segments_planned``, ``segments_failed``, ``candidates`` per crossing,
        ``seconds`` (``atlas``, ``maps``, ``search``, ``total``).
    """

    segments: tuple[Segment, ...]
    transitions: tuple[TransitionPoint, ...]
    path: Plan
    formation_labels: tuple[str, ...]
    segment_index: NDArray[np.int64]
    transition_penalty: float = 0.0
    penalised_objective_value: float = math.nan
    search: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "search", MappingProxyType(dict(self.search)))

    @property
    def measures(self) -> PathMeasures:
        """The mechanics along the whole plan (``path.measures``)."""
        return self.path.measures

    @property
    def objective_value(self) -> float:
        """The objective's value over the whole plan (without the penalty)."""
        return self.path.objective_value

    @property
    def length_deg(self) -> float:
        """The whole plan's length (degrees): the sum of the segments'."""
        return self.path.length_deg

    @property
    def n_transitions(self) -> int:
        """Number of transitions."""
        return len(self.transitions)

    def to_dict(self) -> dict[str, Any]:
        """The JSON document (``plan.json``): the whole plan as :meth:`Plan.to_dict`
        (each waypoint with its ``formation`` and ``segment``), then ``start_contacts``,
        ``goal_contacts``, ``n_transitions``, ``transition_penalty``,
        ``penalised_objective_value``, ``segments``, ``transitions`` and ``search``."""
        doc = self.path.to_dict()
        for k, wp in enumerate(doc["waypoints"]):
            wp["formation"] = self.formation_labels[k]
            wp["segment"] = int(self.segment_index[k])
        doc["start_contacts"] = self.segments[0].formation.to_list()
        doc["goal_contacts"] = self.segments[-1].formation.to_list()
        doc["n_transitions"] = self.n_transitions
        doc["transition_penalty"] = self.transition_penalty
        doc["penalised_objective_value"] = json_float(self.penalised_objective_value)
        doc["segments"] = [s.to_dict() for s in self.segments]
        doc["transitions"] = [t.to_dict() for t in self.transitions]
        doc["search"] = dict(self.search)
        return doc


# ----------------------------------------------------------------------------
# formations and cells
# ----------------------------------------------------------------------------


def formation_from_contacts(scene: Scene, vertices: Sequence[int], what: str) -> Formation:
    """The formation with these 1-based vertices on the scene's contact links, in the
    scene's contact order.

    Raises
    ------
    PlanningError
        Not one vertex per contact link, a vertex out of range, or a vertex repeated.
    """
    own = formation_of(scene)
    n_v = scene.object.n_vertices
    vs = [int(v) for v in vertices]
    given = " ".join(map(str, vs))
    if len(vs) != len(own.links):
        raise PlanningError(
            f"{what} {given}: give one vertex per contact link ({len(own.links)}: "
            f"{', '.join(own.links)})"
        )
    bad = [v for v in vs if not 1 <= v <= n_v]
    if bad:
        raise PlanningError(
            f"{what} {given}: vertex {bad[0]} does not exist (the object has vertices 1 to {n_v})"
        )
    if len(set(vs)) != len(vs):
        dup = next(v for v in vs if vs.count(v) > 1)
        raise PlanningError(
            f"{what} {given}: vertex {dup} is repeated (a formation puts distinct vertices on "
            "the contact links)"
        )
    return Formation(tuple(v - 1 for v in vs), own.links)


@dataclass
class _Cells:
    """Connected components of the atlas' valid masks (computed on demand)."""

    atlas: CellAtlas
    _labels: dict[tuple[int, int], NDArray[np.int32]] = field(default_factory=dict)

    def labels(self, f: int, s: int) -> NDArray[np.int32]:
        key = (f, s)
        if key not in self._labels:
            from scipy import ndimage

            mask = self.atlas.regions[f].valid[str(SHEETS[s])]
            lab, _ = ndimage.label(mask, structure=np.ones((3, 3)))
            self._labels[key] = np.asarray(lab, dtype=np.int32)
        return self._labels[key]

    def cell_of(self, f: int, s: int, points: Array) -> NDArray[np.int64]:
        """The component (> 0) of the valid grid point nearest to each point (degrees),
        0 where none is within :data:`_CELL_REACH` grid steps."""
        lab = self.labels(f, s)
        i, j = np.nonzero(lab)
        out = np.zeros(points.shape[0], dtype=np.int64)
        if i.size == 0 or points.shape[0] == 0:
            return out
        t1, t2 = self.atlas.theta1_deg, self.atlas.theta2_deg
        step = float(max(np.diff(t1).max(initial=0.0), np.diff(t2).max(initial=0.0)))
        gp = np.stack([t1[i], t2[j]], -1)
        for k, p in enumerate(points):
            d = np.hypot(gp[:, 0] - p[0], gp[:, 1] - p[1])
            m = int(np.argmin(d))
            if d[m] <= _CELL_REACH * step:
                out[k] = int(lab[i[m], j[m]])
        return out

    def distance(self, cell: Cell, point: Array) -> tuple[float, Array]:
        """Distance (degrees) from ``point`` to the cell's nearest valid grid point."""
        lab = self.labels(cell[0], cell[1])
        i, j = np.nonzero(lab == cell[2])
        gp = np.stack([self.atlas.theta1_deg[i], self.atlas.theta2_deg[j]], -1)
        d = np.hypot(gp[:, 0] - point[0], gp[:, 1] - point[1])
        m = int(np.argmin(d))
        return float(d[m]), gp[m]


def _flush_side(
    scene: Scene, f: Formation, contact: int, other: int, points: Array, sheet: Sheet
) -> Array:
    """Unit vectors (degrees space) from each flush point into formation ``f``'s side of
    the curve: the gradient of its flush function n . (V_other - V_own), which is >= 0 on
    the side where ``f`` is geometrically valid (NaN where it is not defined)."""
    fs = f.scene_of(scene)
    own = f.vertices[contact]
    nxt = other == (own + 1) % scene.object.n_vertices
    h = 1e-4

    def flush(th: Array) -> Array:
        g = sheet_geometry(fs, np.radians(th), sheet=sheet)
        v = g.f_next[..., contact] if nxt else g.f_prev[..., contact]
        return np.asarray(v, dtype=np.float64)

    grad = np.zeros_like(points)
    for ax in (0, 1):
        e = np.zeros(2)
        e[ax] = h
        grad[:, ax] = flush(points + e) - flush(points - e)
    norm = np.hypot(grad[:, 0], grad[:, 1])
    ok = np.isfinite(norm) & (norm > 0)
    return np.where(ok[:, None], grad / np.where(ok, norm, 1.0)[:, None], np.nan)


@dataclass(frozen=True)
class _End:
    """A segment end: the exact point, the point given to the planner, the step between."""

    exact: Array
    planned: Array
    step: float


@dataclass
class _Crossing:
    """The valid points of one transition that join the same two cells."""

    transition: int
    source_cell: Cell
    target_cell: Cell
    points: Array  # (m, 2) exact flush points, along the curve
    source_ends: list[_End]
    target_ends: list[_End]
    candidates: NDArray[np.int64]  # indices into points

    def cells(self) -> tuple[Cell, Cell]:
        return self.source_cell, self.target_cell

    def end_in(self, cell: Cell, k: int) -> _End:
        return self.source_ends[k] if cell == self.source_cell else self.target_ends[k]


def _ends_for(
    scene: Scene, f: Formation, contact: int, other: int, points: Array, sheet: Sheet
) -> tuple[list[_End], NDArray[np.bool_]]:
    """Each flush point as an end in formation ``f``: the exact point if its label there
    is valid, else the point :data:`SIDE_STEP_DEG` into ``f``'s side; and whether that end
    is valid."""
    fs = f.scene_of(scene)
    exact_ok = np.asarray(grasp_labels(fs, np.radians(points), sheet=sheet) == VALID)
    side = points + SIDE_STEP_DEG * _flush_side(scene, f, contact, other, points, sheet)
    finite = np.asarray(np.isfinite(side).all(-1), dtype=bool)
    side = np.where(finite[:, None], side, points)
    side_ok = finite & (grasp_labels(fs, np.radians(side), sheet=sheet) == VALID)
    ends = [
        _End(
            points[k], points[k] if exact_ok[k] else side[k], 0.0 if exact_ok[k] else SIDE_STEP_DEG
        )
        for k in range(points.shape[0])
    ]
    return ends, exact_ok | side_ok


def _spread(n: int, k: int) -> NDArray[np.int64]:
    """Up to ``k`` indices of ``0..n-1`` spread evenly, both ends included."""
    if n <= k:
        return np.arange(n, dtype=np.int64)
    return np.unique(np.round(np.linspace(0, n - 1, k)).astype(np.int64))


def _crossings(scene: Scene, atlas: CellAtlas, cells: _Cells, candidates: int) -> list[_Crossing]:
    out: list[_Crossing] = []
    for ti, t in enumerate(atlas.transitions):
        if not t.valid.any():
            continue
        f, g = atlas.formations[t.source], atlas.formations[t.target]
        a, b = t.edge
        idx = np.flatnonzero(t.valid)
        pts = t.points[idx]
        ss, ts = t.source_sheet[idx], t.target_sheet[idx]
        for s_ord in (0, 1):
            for g_ord in (0, 1):
                m = (ss == s_ord) & (ts == g_ord)
                if not m.any():
                    continue
                p = pts[m]
                src_ends, src_ok = _ends_for(scene, f, t.contact, b, p, SHEETS[s_ord])
                tgt_ends, tgt_ok = _ends_for(scene, g, t.contact, a, p, SHEETS[g_ord])
                c_src = cells.cell_of(t.source, s_ord, np.array([e.planned for e in src_ends]))
                c_tgt = cells.cell_of(t.target, g_ord, np.array([e.planned for e in tgt_ends]))
                usable = src_ok & tgt_ok & (c_src > 0) & (c_tgt > 0)
                for cs, ct in sorted(
                    {(int(x), int(y)) for x, y in zip(c_src[usable], c_tgt[usable], strict=True)}
                ):
                    k = np.flatnonzero(usable & (c_src == cs) & (c_tgt == ct))
                    out.append(
                        _Crossing(
                            ti,
                            (t.source, s_ord, cs),
                            (t.target, g_ord, ct),
                            p[k],
                            [src_ends[i] for i in k],
                            [tgt_ends[i] for i in k],
                            _spread(k.size, candidates),
                        )
                    )
    return out


# ----------------------------------------------------------------------------
# the chain
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class _Link:
    """One transition of a chain: a crossing, entered from cell ``came_from``."""

    crossing: int
    came_from: Cell
    goes_to: Cell


def _chain(
    crossings: Sequence[_Crossing],
    starts: Mapping[Cell, Array],
    goals: Mapping[Cell, Array],
    hop_cost: float,
) -> tuple[list[_Link] | None, set[Cell]]:
    """The chain of crossings from a start cell to a goal cell of the smallest
    straight-line length through candidate points plus ``hop_cost`` per transition
    (Dijkstra over states (point, cell)); and every cell reached."""
    by_cell: dict[Cell, list[tuple[int, int]]] = {}
    for ci, c in enumerate(crossings):
        for k in c.candidates:
            for cell in c.cells():
                by_cell.setdefault(cell, []).append((ci, int(k)))
    # a state: (crossing, point) in a cell, or a start (-1, i); the goal (-2, i)
    start_list = list(starts.items())
    goal_list = list(goals.items())

    def where(state: tuple[int, int]) -> Array:
        ci, k = state
        if ci == -1:
            return start_list[k][1]
        if ci == -2:
            return goal_list[k][1]
        return crossings[ci].points[k]

    dist: dict[tuple[int, int, Cell], float] = {}
    prev: dict[tuple[int, int, Cell], tuple[int, int, Cell] | None] = {}
    heap: list[tuple[float, int, tuple[int, int, Cell]]] = []
    counter = 0
    for i, (cell, _) in enumerate(start_list):
        key = (-1, i, cell)
        dist[key], prev[key] = 0.0, None
        heapq.heappush(heap, (0.0, counter, key))
        counter += 1
    reached: set[Cell] = set(starts)
    found: tuple[int, int, Cell] | None = None
    while heap:
        d, _, key = heapq.heappop(heap)
        if d > dist.get(key, math.inf):
            continue
        ci, k, cell = key
        if ci == -2:
            found = key
            break
        here = where((ci, k))
        moves: list[tuple[tuple[int, int, Cell], float]] = []
        for gi, (gcell, gp) in enumerate(goal_list):
            if gcell == cell:
                moves.append(((-2, gi, cell), float(np.hypot(*(gp - here)))))
        for cj, kj in by_cell.get(cell, []):
            if (cj, kj) == (ci, k):
                continue
            c = crossings[cj]
            other = c.target_cell if cell == c.source_cell else c.source_cell
            w = float(np.hypot(*(c.points[kj] - here))) + hop_cost + _HOP
            moves.append(((cj, kj, other), w))
        for nkey, w in moves:
            nd = d + w
            if nd < dist.get(nkey, math.inf):
                dist[nkey], prev[nkey] = nd, key
                reached.add(nkey[2])
                heapq.heappush(heap, (nd, counter, nkey))
                counter += 1
    if found is None:
        return None, reached
    keys = []
    cur: tuple[int, int, Cell] | None = found
    while cur is not None:
        keys.append(cur)
        cur = prev[cur]
    keys.reverse()
    links = []
    for before, after in itertools.pairwise(keys):
        if after[0] >= 0:
            links.append(_Link(after[0], before[2], after[2]))
    return links, reached


# ----------------------------------------------------------------------------
# the plan
# ----------------------------------------------------------------------------


def _label_names(scene: Scene, theta: Array) -> str:
    th = np.radians(theta)[None]
    return ", ".join(
        f"{LABEL_NAMES[int(grasp_labels(scene, th, sheet=s)[0])]} on sheet {s}" for s in SHEETS
    )


def _key(obj: Objective, value: float, length: float) -> tuple[float, float]:
    """Sort key of a (partial) plan: better first, ties by length."""
    return (-obj.sign * value, length)


def _combine(obj: Objective, a: float, b: float) -> float:
    if obj.kind is Kind.BOTTLENECK:
        return min(a, b) if obj.sign > 0 else max(a, b)
    return a + b


def _extend(
    obj: Objective, seg: Segment, before: tuple[float, float] | None = None
) -> tuple[tuple[float, float], float, float]:
    """Sort key, value and length of the partial plan ``before`` (its value and length;
    None: nothing) followed by ``seg``."""
    v, ln = seg.plan.objective_value, seg.plan.length_deg
    if before is not None:
        v, ln = _combine(obj, before[0], v), before[1] + ln
    return _key(obj, v, ln), v, ln


def _whole(segments: Sequence[Segment]) -> tuple[PathMeasures, list[str], NDArray[np.int64]]:
    """The measures of the whole plan (see :attr:`InterCellPlan.path`), each waypoint's
    formation label and segment."""
    ms = [s.plan.measures for s in segments]
    keys = ("theta_deg", "pose", "normal_forces", "tangential_forces", "joint_torques")
    rows: dict[str, list[Array]] = {k: [] for k in keys}
    values: dict[str, list[Array]] = {name: [] for name in PATH_QUANTITIES}
    labels: list[str] = []
    seg_idx: list[int] = []
    for i, (s, m) in enumerate(zip(segments, ms, strict=True)):
        cur = {k: np.array(getattr(m, k), dtype=np.float64) for k in keys}
        vals = {name: np.array(m.values[name], dtype=np.float64) for name in PATH_QUANTITIES}
        lab = [s.formation.label] * cur["theta_deg"].shape[0]
        if i > 0:  # the transition point once: the worse of the two segments' values
            p = ms[i - 1]
            for name, q in PATH_QUANTITIES.items():
                vals[name][0] = q.worse(np.asarray(p.values[name][-1]), vals[name][0])
            if float(p.normal_forces[-1].max()) >= float(cur["normal_forces"][0].max()):
                cur["normal_forces"][0] = p.normal_forces[-1]
                cur["tangential_forces"][0] = p.tangential_forces[-1]
            if float(np.abs(p.joint_torques[-1]).max()) >= float(
                np.abs(cur["joint_torques"][0]).max()
            ):
                cur["joint_torques"][0] = p.joint_torques[-1]
            for k in keys:
                rows[k][-1] = rows[k][-1][:-1]
            for name in PATH_QUANTITIES:
                values[name][-1] = values[name][-1][:-1]
            lab[0] = f"{labels.pop()}|{s.formation.label}"
            seg_idx.pop()
        for k in keys:
            rows[k].append(cur[k])
        for name in PATH_QUANTITIES:
            values[name].append(vals[name])
        labels += lab
        seg_idx += [i] * len(lab)
    cat = {k: frozen_copy(np.concatenate(v)) for k, v in rows.items()}
    vals_all = {name: frozen_copy(np.concatenate(v)) for name, v in values.items()}
    lengths = np.array([m.length_deg for m in ms])
    total = float(lengths.sum())
    summary: dict[str, float] = {"length_deg": total}
    means = np.array([m.summary["mean_mu_max"] for m in ms])
    moving = lengths > 0
    summary["mean_mu_max"] = (
        float((lengths[moving] * means[moving]).sum() / total)
        if total > 0
        else float(vals_all["mu_max"].min())
    )
    for name, q in PATH_QUANTITIES.items():
        summary[q.summary] = q.worst(vals_all[name])
    for f in integrands().values():
        summary[f.summary] = float(sum(m.summary[f.summary] for m in ms))
    measures = PathMeasures(
        theta_deg=cat["theta_deg"],
        pose=cat["pose"],
        normal_forces=cat["normal_forces"],
        tangential_forces=cat["tangential_forces"],
        mu_max=vals_all["mu_max"],
        velocity_margin_deg=vals_all["velocity_margin_deg"],
        joint_torques=cat["joint_torques"],
        values=MappingProxyType(vals_all),
        summary=MappingProxyType(summary),
    )
    idx = np.asarray(seg_idx, dtype=np.int64)
    idx.setflags(write=False)
    return measures, labels, idx


class _SegmentPlanner:
    """Plans (and caches) segments between two ends in one cell's formation and sheet."""

    def __init__(
        self,
        scene: Scene,
        atlas: CellAtlas,
        obj: Objective,
        grid: int | tuple[int, int],
        maps: MutableMapping[tuple[int, ...], MapSet],
        options: Mapping[str, Any],
        constraints: Mapping[str, float | None],
    ) -> None:
        self.scene, self.atlas, self.obj, self.grid = scene, atlas, obj, grid
        self.maps, self.options, self.constraints = maps, options, constraints
        self.planned = 0
        self.failed: list[str] = []
        self.maps_seconds = 0.0
        self._cache: dict[tuple[Cell, bytes, bytes], Segment | None] = {}

    def maps_of(self, f: Formation) -> MapSet:
        if f.vertices not in self.maps:
            t = time.perf_counter()
            self.maps[f.vertices] = compute_maps(
                f.scene_of(self.scene),
                grid=self.grid,
                mu=self.options["mu"],
                tol=self.options["tol"],
                backend=self.options["backend"],
            )
            self.maps_seconds += time.perf_counter() - t
        return self.maps[f.vertices]

    def segment(self, cell: Cell, a: _End, b: _End) -> Segment | None:
        key = (cell, a.planned.tobytes(), b.planned.tobytes())
        if key not in self._cache:
            self._cache[key] = self._plan(cell, a, b)
        return self._cache[key]

    def _plan(self, cell: Cell, a: _End, b: _End) -> Segment | None:
        f = self.atlas.formations[cell[0]]
        fs = f.scene_of(self.scene)
        o = self.options
        request = PlanRequest(
            start_deg=a.planned,
            goal_deg=b.planned,
            sheet=str(SHEETS[cell[1]]),
            mu=o["mu"],
            constraints=self.constraints,
            samples_per_step=o["samples_per_step"],
            direction=o["direction"],
            tol=o["tol"],
            max_replans=o["max_replans"],
            smooth=o["smooth"],
            connectivity=o["connectivity"],
            backend=o["backend"],
            strict=o["strict"],
            method="grid",  # each cell's segment: the grid graph (see the module docs)
        )
        self.planned += 1
        try:
            planner = Planner(fs, self.maps_of(f), request)
            plan = planner.solve(self.obj)
        except DexplanError as exc:
            self.failed.append(f"{f.label} {fmt_deg(a.exact)} -> {fmt_deg(b.exact)}: {exc}")
            return None
        if a.step or b.step:  # move the stepped ends back onto the flush curve
            th = np.array(plan.theta_deg)
            if a.step:
                th[0] = a.exact
            if b.step:
                th[-1] = b.exact
            m = measure_path(planner.engine, th, sheet=planner.sheet, direction=request.direction)
            cells = planner.grid.nearest_index(th)
            cells.setflags(write=False)
            plan = replace(
                plan,
                start_deg=frozen_copy(th[0]),
                goal_deg=frozen_copy(th[-1]),
                start_cell=(int(cells[0, 0]), int(cells[0, 1])),
                goal_cell=(int(cells[-1, 0]), int(cells[-1, 1])),
                cells=cells,
                measures=m,
                objective_value=float(m.summary[self.obj.summary]),
            )
        return Segment(f, plan, a.step, b.step)


def _end_cells(
    scene: Scene,
    atlas: CellAtlas,
    cells: _Cells,
    f_index: int,
    theta: Array,
    sheets: Sequence[Sheet],
    name: str,
) -> dict[Cell, Array]:
    """The cells containing a requested end (valid in its formation on these sheets)."""
    f = atlas.formations[f_index]
    fs = f.scene_of(scene)
    out: dict[Cell, Array] = {}
    for s in sheets:
        if int(grasp_labels(fs, np.radians(theta)[None], sheet=s)[0]) != VALID:
            continue
        comp = int(cells.cell_of(f_index, s.ordinal, theta[None])[0])
        if comp > 0:
            out[(f_index, s.ordinal, comp)] = theta
    if not out:
        where = " or ".join(f"'{s}'" for s in sheets)
        raise PlanningError(
            f"{name} {fmt_deg(theta)} is not a valid grasp of formation {f.label} on sheet "
            f"{where} ({_label_names(fs, theta)})"
        )
    return out


def plan_intercell(
    scene: Scene,
    *,
    start_deg: ArrayLike,
    goal_deg: ArrayLike,
    goal_contacts: Sequence[int],
    start_contacts: Sequence[int] | None = None,
    objective: str = "length",
    grid: int | None = None,
    sheet: str | None = None,
    mu: Any = 0.0,
    transition_penalty: float = 0.0,
    atlas: CellAtlas | None = None,
    candidates: int = TRANSITION_CANDIDATES,
    refine: bool = True,
    maps: MutableMapping[tuple[int, ...], MapSet] | None = None,
    samples_per_step: int = DEFAULT_SAMPLES_PER_STEP,
    direction: DirectionMode = "move",
    tol: Tolerances = DEFAULT_TOLERANCES,
    max_replans: int = MAX_REPLANS,
    smooth: bool = True,
    connectivity: int = INTERCELL_CONNECTIVITY,
    backend: str = "auto",
    strict: bool = False,
    **constraints: float | None,
) -> InterCellPlan:
    """An optimal plan from a grasp in one contact formation to a grasp in another,
    through edge-flush transitions (see the module docs for how it is found).

    Parameters
    ----------
    scene : Scene
        Its contacts give the contact links (and, by default, the start's formation).
    start_deg, goal_deg : (2,) joint angles in degrees
        Valid grasps of the start's and the goal's formation.
    goal_contacts : sequence of int
        The goal's vertex (1-based) on each contact link, in the scene's contact order.
    start_contacts : sequence of int, optional
        The start's (default: the scene's own formation).
    objective : str
        One of :data:`~dexplan.planning.objectives.OBJECTIVES`; it counts across the
        segments: lengths and path integrals add, a bottleneck is the worst segment's.
    grid : int, optional
        Points per axis of the atlas and of every formation's maps (default: the scene's).
    sheet : {"+", "-"}, optional
        The start's sheet (default: any sheet on which the start is valid); later
        segments are on the sheets the transitions lead to.
    mu : float or sequence of float
        Friction (see :func:`~dexplan.planning.plan_path`).
    transition_penalty : float
        Added per transition to a minimised objective's value (subtracted from a
        maximised one's), in the objective's units (degrees for ``length``); the chain
        search counts it as that many degrees of length.
    atlas : CellAtlas, optional
        :func:`~dexplan.formations.cell_atlas` of ``scene`` on the same grid (computed if
        not given).
    candidates : int
        Candidate transition points per crossing (:data:`TRANSITION_CANDIDATES`).
    refine : bool
        After the first choice, plan again with up to ``candidates`` points of each
        crossing between the chosen point's neighbouring candidates (the chosen one
        included) and keep the better plan.
    maps : mutable mapping, optional
        Formation vertices (0-based tuple) to that formation's maps on the grid: used when
        present and filled with the maps computed.
    samples_per_step, direction, tol, max_replans, smooth, connectivity, backend, strict,
    **constraints
        As for :func:`~dexplan.planning.plan_path`, for every segment.

    Returns
    -------
    InterCellPlan

    Raises
    ------
    PlanningError
        A contacts list names no formation (a vertex out of range, repeated, or not one
        per contact link); the goal's formation is never valid on the grid; an end is not
        a valid grasp of its formation; no chain of transitions joins the start's cell to
        the goal's (the message names the reachable formation whose valid region comes
        nearest to the goal); no candidate segment of the chain could be planned.
    ConfigurationError
        ``atlas`` is of another grid; bad options.
    """
    t_start = time.perf_counter()
    obj = objective_of(objective)
    pen = float(transition_penalty)
    if not math.isfinite(pen) or pen < 0:
        raise ConfigurationError(f"transition_penalty must be a finite number >= 0, got {pen!r}")
    if int(candidates) < 1:
        raise ConfigurationError(f"candidates must be >= 1, got {candidates!r}")
    goal_f = formation_from_contacts(scene, goal_contacts, "goal contacts")
    start_f = (
        formation_of(scene)
        if start_contacts is None
        else formation_from_contacts(scene, start_contacts, "start contacts")
    )
    start = np.asarray(start_deg, dtype=np.float64)
    goal = np.asarray(goal_deg, dtype=np.float64)
    for name, p in (("start_deg", start), ("goal_deg", goal)):
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise ConfigurationError(f"{name} must be two finite joint angles in degrees")
    if atlas is None:
        t = time.perf_counter()
        atlas = cell_atlas(scene, grid=grid, backend=backend)
        atlas_seconds = time.perf_counter() - t
    else:
        atlas_seconds = 0.0
        if grid is not None and atlas.theta1_deg.size != int(grid):
            raise ConfigurationError(
                f"grid={grid} does not match the atlas' grid "
                f"{atlas.theta1_deg.size}x{atlas.theta2_deg.size}"
            )
    n1, n2 = atlas.theta1_deg.size, atlas.theta2_deg.size
    shape = f"{n1}x{n2} grid"
    gi, si = atlas.index_of(goal_f.vertices), atlas.index_of(start_f.vertices)
    for f_index, what in ((gi, "goal"), (si, "start")):
        if not atlas.regions[f_index].any_valid:
            fm = atlas.formations[f_index]
            where = ", ".join(
                f"vertex {v + 1} on {lk}" for v, lk in zip(fm.vertices, fm.links, strict=True)
            )
            raise PlanningError(
                f"the {what} formation {fm.label} ({where}) is never valid on the {shape} "
                "(neither sheet)"
            )
    cells = _Cells(atlas)
    start_sheets = list(SHEETS) if sheet is None else [check_sheet(sheet)]
    starts = _end_cells(scene, atlas, cells, si, start, start_sheets, "start")
    goals = _end_cells(scene, atlas, cells, gi, goal, list(SHEETS), "goal")
    t_search = time.perf_counter()
    crossings = _crossings(scene, atlas, cells, int(candidates))
    links, reached = _chain(crossings, starts, goals, pen)
    if links is None:
        best: tuple[float, Cell, Array] | None = None
        for c in reached:
            d, p = cells.distance(c, goal)
            if best is None or d < best[0]:
                best = (d, c, p)
        assert best is not None
        d, c, p = best
        near = atlas.formations[c[0]]
        raise PlanningError(
            f"no chain of transitions on the {shape} leads from the start's cell (formation "
            f"{start_f.label}) to the goal {fmt_deg(goal)} in formation {goal_f.label}: the "
            f"nearest reachable formation is {near.label} (sheet {SHEETS[c[1]]}), whose valid "
            f"region comes within {d:.3g} deg of the goal, at {fmt_deg(p)}"
        )
    options = {
        "mu": mu,
        "tol": tol,
        "backend": backend,
        "samples_per_step": samples_per_step,
        "direction": direction,
        "max_replans": max_replans,
        "smooth": smooth,
        "connectivity": connectivity,
        "strict": strict,
    }
    maps_cache: MutableMapping[tuple[int, ...], MapSet] = {} if maps is None else maps
    grid_arg: int | tuple[int, int] = (n1, n2) if n1 != n2 else n1
    sp = _SegmentPlanner(scene, atlas, obj, grid_arg, maps_cache, options, constraints)
    segments = _dp(sp, obj, links, crossings, starts, goals)
    first_candidates = [int(crossings[lk.crossing].candidates.size) for lk in links]
    if segments is not None and refine and links:
        for i, lk in enumerate(links):
            _narrow(crossings[lk.crossing], segments[i].plan.theta_deg[-1], int(candidates))
        better = _dp(sp, obj, links, crossings, starts, goals)
        if better is not None and _plan_key(obj, better) <= _plan_key(obj, segments):
            segments = better
    if segments is None:
        why = sp.failed[-1] if sp.failed else "no candidate"
        chain = " -> ".join(
            [start_f.label, *(atlas.formations[lk.goes_to[0]].label for lk in links)]
        )
        raise PlanningError(
            f"the chain of formations {chain} was found on the {shape}, but no candidate "
            f"segment could be planned along it (last: {why})"
        )
    search_seconds = time.perf_counter() - t_search - sp.maps_seconds
    transitions = []
    for i, lk in enumerate(links):
        cr = crossings[lk.crossing]
        tr = atlas.transitions[cr.transition]
        src_cell, tgt_cell = lk.came_from, lk.goes_to
        forward = src_cell == cr.source_cell
        a, b = tr.edge if forward else (tr.edge[1], tr.edge[0])
        point = segments[i].plan.theta_deg[-1]
        seg_pose = segments[i].plan.pose[-1]
        transitions.append(
            TransitionPoint(
                contact=tr.contact,
                link=tr.link,
                edge=(int(a), int(b)),
                theta_deg=frozen_copy(point),
                source=atlas.formations[src_cell[0]],
                target=atlas.formations[tgt_cell[0]],
                source_sheet=str(SHEETS[src_cell[1]]),
                target_sheet=str(SHEETS[tgt_cell[1]]),
                pose=frozen_copy(seg_pose),
                candidates=int(cr.candidates.size),
                curve_valid_length_deg=float(tr.valid_length_deg),
            )
        )
    measures, labels, seg_idx = _whole(segments)
    first = segments[0].plan
    all_cells = np.concatenate(
        [s.plan.cells[(0 if i == 0 else 1) :] for i, s in enumerate(segments)]
    )
    all_cells.setflags(write=False)
    value = float(measures.summary[obj.summary])
    warnings = tuple(
        f"segment {i + 1} ({s.formation.label}): {w}"
        for i, s in enumerate(segments)
        for w in s.plan.warnings
    )
    path = Plan(
        scene_name=scene.name,
        sheet=first.sheet,
        objective=obj.name,
        mu=first.mu,
        direction_mode=first.direction_mode,
        constraints=first.constraints,
        start_deg=frozen_copy(measures.theta_deg[0]),
        goal_deg=frozen_copy(measures.theta_deg[-1]),
        start_cell=first.start_cell,
        goal_cell=segments[-1].plan.goal_cell,
        cells=all_cells,
        measures=measures,
        objective_value=value,
        verified_samples=sum(s.plan.verified_samples for s in segments),
        replans=sum(s.plan.replans for s in segments),
        smoothed=any(s.plan.smoothed for s in segments),
        warnings=warnings,
        friction=first.friction,
    )
    total = time.perf_counter() - t_start
    search = {
        "crossings": len(crossings),
        "cells_reached": len(reached),
        "chain": [start_f.label, *(atlas.formations[lk.goes_to[0]].label for lk in links)],
        "candidates": first_candidates,
        "refined_candidates": (
            [int(crossings[lk.crossing].candidates.size) for lk in links] if refine else []
        ),
        "segments_planned": sp.planned,
        "segments_failed": len(sp.failed),
        "seconds": {
            "atlas": atlas_seconds,
            "maps": sp.maps_seconds,
            "search": search_seconds,
            "total": total,
        },
    }
    return InterCellPlan(
        segments=tuple(segments),
        transitions=tuple(transitions),
        path=path,
        formation_labels=tuple(labels),
        segment_index=seg_idx,
        transition_penalty=pen,
        penalised_objective_value=value - obj.sign * pen * len(transitions),
        search=search,
    )


def _plan_key(obj: Objective, segments: Sequence[Segment]) -> tuple[float, float]:
    """Sort key of a whole sequence of segments (better first, ties by length)."""
    value = segments[0].plan.objective_value
    for seg in segments[1:]:
        value = _combine(obj, value, seg.plan.objective_value)
    return _key(obj, value, sum(seg.plan.length_deg for seg in segments))


def _narrow(crossing: _Crossing, chosen: Array, n: int) -> None:
    """Make the crossing's candidates up to ``n`` points between the neighbours of the
    chosen candidate (along the curve), the chosen one included."""
    k = int(np.argmin(np.hypot(*(crossing.points - chosen).T)))
    c = np.sort(crossing.candidates)
    below, above = c[c < k], c[c > k]
    lo = int(below[-1]) if below.size else k
    hi = int(above[0]) if above.size else k
    inner = lo + _spread(hi - lo + 1, n)
    crossing.candidates = np.union1d(inner, [k]).astype(np.int64)


def objective_of(name: str) -> Objective:
    """The registered objective ``name`` (ConfigurationError otherwise)."""
    return objective(name)


def _dp(
    sp: _SegmentPlanner,
    obj: Objective,
    links: Sequence[_Link],
    crossings: Sequence[_Crossing],
    starts: Mapping[Cell, Array],
    goals: Mapping[Cell, Array],
) -> list[Segment] | None:
    """Dynamic programme over the chain's candidate points: the segments of the best
    plan (None when no sequence of candidate segments could be planned)."""
    start_cell = links[0].came_from if links else next(c for c in starts if c in goals)
    s_end = _End(starts[start_cell], starts[start_cell], 0.0)
    goal_cell = links[-1].goes_to if links else start_cell
    g_end = _End(goals[goal_cell], goals[goal_cell], 0.0)
    if not links:
        seg = sp.segment(start_cell, s_end, g_end)
        return None if seg is None else [seg]
    # stage i: the candidates of links[i]; state value: (key, value, length, back, segment)
    State = tuple[tuple[float, float], float, float, int, Segment]
    stages: list[dict[int, State]] = []
    first = crossings[links[0].crossing]
    cur: dict[int, State] = {}
    for k in first.candidates:
        seg = sp.segment(start_cell, s_end, first.end_in(start_cell, int(k)))
        if seg is not None:
            cur[int(k)] = (*_extend(obj, seg), -1, seg)
    stages.append(cur)
    for i in range(1, len(links)):
        lk, prev_lk = links[i], links[i - 1]
        c, pc = crossings[lk.crossing], crossings[prev_lk.crossing]
        cell = lk.came_from
        nxt: dict[int, State] = {}
        for k in c.candidates:
            for j, (_, pv, pl, _, _) in stages[-1].items():
                seg = sp.segment(cell, pc.end_in(cell, j), c.end_in(cell, int(k)))
                if seg is None:
                    continue
                cand: State = (*_extend(obj, seg, (pv, pl)), j, seg)
                if int(k) not in nxt or cand[0] < nxt[int(k)][0]:
                    nxt[int(k)] = cand
        stages.append(nxt)
    last = crossings[links[-1].crossing]
    best: tuple[tuple[float, float], int, Segment] | None = None
    for j, (_, pv, pl, _, _) in stages[-1].items():
        seg = sp.segment(goal_cell, last.end_in(goal_cell, j), g_end)
        if seg is None:
            continue
        key = _extend(obj, seg, (pv, pl))[0]
        if best is None or key < best[0]:
            best = (key, j, seg)
    if best is None:
        return None
    out = [best[2]]
    j = best[1]
    for stage in reversed(stages):
        _, _, _, back, seg = stage[j]
        out.append(seg)
        j = back
    out.reverse()
    return out
