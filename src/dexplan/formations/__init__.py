"""Contact formations, their cells and the transitions between them (docs/mechanics.md,
contact formations).

A **formation** keeps one contact on each of the scene's contact links and says which
object vertex touches it (the scene's own contacts are one formation). When the object rolls
on a link until the edge (a, b) of two neighbouring vertices lies flush on it, vertex a and
vertex b touch the link at once: there the formation with a on that link and the one with b
give the same object pose, and the grasp can pass from one to the other. That **edge-flush
curve** is where the geometric inequality F_B2 = n . (V_b - V_a) >= 0 (or F_B3) of the
formation with vertex a becomes an equality.

* :func:`enumerate_formations` - every assignment of distinct vertices to the contact links;
* :func:`cell_atlas` - each formation's valid cells on both sheets (labels from the engine,
  on both cores) and every transition: the flush points located along the grid lines to
  :data:`TRANSITION_TOL_DEG`, each with whether the grasp is valid on both sides and which
  sheets meet there.

Examples
--------
>>> from dexplan.model import default_scene
>>> fs = enumerate_formations(default_scene())
>>> len(fs), fs[0].label
(60, '1-5-3')
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Final

import numpy as np
from numpy.typing import NDArray

from dexplan.engine import make_engine, worker_count
from dexplan.errors import ConfigurationError
from dexplan.maps.grid import grid_axes
from dexplan.mechanics import SHEETS, Sheet, as_friction
from dexplan.mechanics.pose import sheet_geometry
from dexplan.mechanics.statics import VALID, grasp_labels
from dexplan.model import Scene, VertexOnLink

__all__ = [
    "SIDE_STEP_DEG",
    "TRANSITION_TOL_DEG",
    "CellAtlas",
    "Formation",
    "FormationRegion",
    "Transition",
    "cell_atlas",
    "enumerate_formations",
    "formation_of",
]

Array = NDArray[np.float64]

#: Transition points are located along the grid lines to this many degrees at least
#: (bisection on the flush condition, a root of F, not a cell boundary; it goes on to the
#: resolution of the floats, about 1e-14 deg).
TRANSITION_TOL_DEG: Final = 1e-9
#: Bisection steps at most: a grid step of 1e3 deg halved down to 1e-14 deg takes 57.
_MAX_BISECTIONS: Final = 64
#: Validity on each side of a flush point is judged this far from it along the grid line
#: (degrees): at the point itself F = 0 up to rounding, which the label's slack of 1e-12 of
#: the scene's size cannot absorb once theta is only known to 1e-9 deg.
SIDE_STEP_DEG: Final = 1e-6
#: Flush points found by both formations' F closer than this (degrees) are one point.
_SAME_POINT_DEG: Final = 1e-7
#: Two formations' poses at a flush point agree to this (relative to the scene's size, and
#: in radians for the angle): what picks the sheet of the other formation there.
POSE_MATCH_TOL: Final = 1e-6


@dataclass(frozen=True)
class Formation:
    """Which object vertex (0-based) touches each contact link, in the scene's contact order."""

    vertices: tuple[int, ...]
    links: tuple[str, ...]

    @property
    def label(self) -> str:
        """The 1-based vertices joined by "-" ("1-5-3")."""
        return "-".join(str(v + 1) for v in self.vertices)

    @property
    def description(self) -> str:
        """The 1-based vertex on each link, in words ("vertex 1 on finger1, 5 on palm, 3 on
        finger2")."""
        return "vertex " + ", ".join(
            f"{v + 1} on {link}" for v, link in zip(self.vertices, self.links, strict=True)
        )

    @property
    def contacts(self) -> tuple[VertexOnLink, ...]:
        """The formation's contacts."""
        return tuple(
            VertexOnLink(v, link) for v, link in zip(self.vertices, self.links, strict=True)
        )

    def scene_of(self, scene: Scene) -> Scene:
        """``scene`` in this formation (friction per contact kept with its link)."""
        return scene.with_contacts(self.contacts)

    def to_list(self) -> list[list[int | str]]:
        """``[[vertex (1-based), link], ...]``, as the JSON documents write it."""
        return [[v + 1, link] for v, link in zip(self.vertices, self.links, strict=True)]


def formation_of(scene: Scene) -> Formation:
    """The scene's own formation."""
    verts = []
    for c in scene.contacts:
        if not isinstance(c, VertexOnLink):
            raise ConfigurationError(
                f"formations are vertex-on-link contacts; {c.describe()} is {c.kind}"
            )
        verts.append(c.vertex)
    return Formation(tuple(verts), tuple(c.link for c in scene.contacts))


def enumerate_formations(scene: Scene) -> tuple[Formation, ...]:
    """Every formation of ``scene``: distinct vertices on its contact links, the scene's own
    first, then in lexicographic order of the vertices."""
    own = formation_of(scene)
    n = scene.object.n_vertices
    rest = [
        Formation(tuple(v), own.links)
        for v in itertools.permutations(range(n), len(own.links))
        if tuple(v) != own.vertices
    ]
    return (own, *rest)


@dataclass(frozen=True)
class FormationRegion:
    """One formation's valid cells on both sheets of the atlas grid."""

    formation: Formation
    valid: Mapping[str, NDArray[np.bool_]]
    components: Mapping[str, int]

    def valid_cells(self, sheet: str) -> int:
        """Number of valid grid points on ``sheet``."""
        return int(self.valid[sheet].sum())

    @property
    def any_valid(self) -> bool:
        """Valid somewhere on some sheet."""
        return any(bool(v.any()) for v in self.valid.values())


@dataclass(frozen=True)
class Transition:
    """The edge-flush curve between formations ``source`` and ``target`` (indices in the
    atlas), which differ in contact ``contact`` (on ``link``): vertex ``edge[0]`` there in
    the source, ``edge[1]`` in the target (0-based).

    Attributes
    ----------
    points : ndarray (m, 2)
        Flush points (degrees), on the grid lines, ordered along the curve.
    source_sheet, target_sheet : ndarray of int8 (m,)
        The sheet (``Sheet.ordinal``) of each formation's pose at the point (-1: the target
        formation has no matching pose there).
    valid : ndarray of bool (m,)
        The grasp is valid on both sides: the source just on its side of the curve, the
        target just on the other.
    valid_length_deg : float
        Length of the curve (polyline through the points, in degrees) where it is valid.
    """

    source: int
    target: int
    contact: int
    link: str
    edge: tuple[int, int]
    points: Array
    source_sheet: NDArray[np.int8]
    target_sheet: NDArray[np.int8]
    valid: NDArray[np.bool_]
    valid_length_deg: float

    @property
    def valid_points(self) -> Array:
        """The valid flush points (degrees)."""
        return self.points[self.valid]


@dataclass(frozen=True)
class CellAtlas:
    """Every formation's cells and the transitions between them, on one grid."""

    scene: Scene
    theta1_deg: Array
    theta2_deg: Array
    formations: tuple[Formation, ...]
    regions: tuple[FormationRegion, ...]
    transitions: tuple[Transition, ...]
    _index: dict[tuple[int, ...], int] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._index.update({f.vertices: i for i, f in enumerate(self.formations)})

    def index_of(self, vertices: Sequence[int]) -> int:
        """The atlas index of the formation with these (0-based) vertices."""
        key = tuple(int(v) for v in vertices)
        if key not in self._index:
            raise ConfigurationError(
                f"no formation with vertices {[v + 1 for v in key]} (1-based) in this scene"
            )
        return self._index[key]


# ----------------------------------------------------------------------------


def _region(
    scene: Scene, f: Formation, theta: Array, backend: str, work: int
) -> tuple[dict[str, NDArray[np.bool_]], dict[str, int]]:
    from scipy import ndimage

    fs = f.scene_of(scene)
    # the engine is chosen by the whole atlas's work (every formation), not one map's
    eng = make_engine(backend, fs, npoints=work, friction=as_friction(0.0, 3))
    valid, comps = {}, {}
    for sheet in SHEETS:
        v = np.asarray(eng.labels(theta, sheet) == VALID)
        v.setflags(write=False)
        valid[str(sheet)] = v
        comps[str(sheet)] = int(ndimage.label(v, structure=np.ones((3, 3)))[1])
    return valid, comps


def _neighbour_pairs(
    formations: Sequence[Formation], n_vertices: int
) -> list[tuple[int, int, int, tuple[int, int]]]:
    """(source, target, contact, (a, b)): formations differing in one contact by
    neighbouring vertices, each unordered pair once (source the lower index)."""
    index = {f.vertices: i for i, f in enumerate(formations)}
    out = []
    for i, f in enumerate(formations):
        for c, a in enumerate(f.vertices):
            for b in ((a + 1) % n_vertices, (a - 1) % n_vertices):
                if b in f.vertices:
                    continue
                g = list(f.vertices)
                g[c] = b
                j = index[tuple(g)]
                if j > i:
                    out.append((i, j, c, (a, b)))
    return out


#: The 4-neighbourhood of a grid cell (grid segments join 4-neighbours).
_CROSS: Final = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


def _boundary(valid: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Cells of ``valid`` with a 4-neighbour (inside the grid) that is not valid."""
    from scipy import ndimage

    inner = ndimage.binary_erosion(valid, structure=_CROSS, border_value=1)
    return np.asarray(valid & ~inner)


def _flush_value(
    scene: Scene, f: Formation, contact: int, b: int, theta: Array, sheet: Sheet
) -> Array:
    """F of the source formation's contact towards vertex b: n . (V_b - V_a) (NaN without a
    pose), in units of the scene's size."""
    g = sheet_geometry(f.scene_of(scene), theta, sheet=sheet)
    a = f.vertices[contact]
    n_v = scene.object.n_vertices
    val = g.f_next[..., contact] if b == (a + 1) % n_v else g.f_prev[..., contact]
    return np.where(g.solvable, val, np.nan) / scene.length_scale


def _locate(
    scene: Scene,
    f: Formation,
    contact: int,
    b: int,
    sheet: Sheet,
    t1: Array,
    t2: Array,
    near: NDArray[np.bool_],
) -> Array:
    """Flush points (degrees) on the grid lines of (t1, t2) where F changes sign between two
    neighbouring grid points, at least one of them in ``near``; bisection to the tolerance.
    F is evaluated only at ``near`` and its 4-neighbours (NaN elsewhere: no sign change)."""
    from scipy import ndimage

    rows = np.flatnonzero(near.any(1))
    cols = np.flatnonzero(near.any(0))
    r0, r1 = max(int(rows[0]) - 1, 0), min(int(rows[-1]) + 2, t1.size)
    c0, c1 = max(int(cols[0]) - 1, 0), min(int(cols[-1]) + 2, t2.size)
    t1, t2, near = t1[r0:r1], t2[c0:c1], near[r0:r1, c0:c1]
    wanted = ndimage.binary_dilation(near, structure=_CROSS)
    ii, jj = np.nonzero(wanted)
    fv = np.full(near.shape, np.nan)
    fv[ii, jj] = _flush_value(
        scene, f, contact, b, np.radians(np.stack([t1[ii], t2[jj]], -1)), sheet
    )
    lo_list, hi_list = [], []
    for axis in (0, 1):
        a_ = fv[:-1, :] if axis == 0 else fv[:, :-1]
        b_ = fv[1:, :] if axis == 0 else fv[:, 1:]
        n_a = near[:-1, :] if axis == 0 else near[:, :-1]
        n_b = near[1:, :] if axis == 0 else near[:, 1:]
        with np.errstate(invalid="ignore"):
            change = (np.sign(a_) * np.sign(b_) < 0) & (n_a | n_b)
        i, j = np.nonzero(change)
        p0 = np.stack([t1[i], t2[j]], -1)
        p1 = np.stack([t1[i + (axis == 0)], t2[j + (axis == 1)]], -1)
        lo_list.append(p0)
        hi_list.append(p1)
    lo = np.concatenate(lo_list)
    hi = np.concatenate(hi_list)
    if lo.shape[0] == 0:
        return lo
    f_lo = _flush_value(scene, f, contact, b, np.radians(lo), sheet)
    # Bisect down to the resolution of the floats, not just to TRANSITION_TOL_DEG: the two
    # formations' poses part about 15 rad per rad of joint angle off the curve, so a point
    # 1e-9 deg off it would give poses that agree to ~3e-10 only.
    for _ in range(_MAX_BISECTIONS):
        mid = 0.5 * (lo + hi)
        if np.all((mid == lo) | (mid == hi)):
            break
        f_mid = _flush_value(scene, f, contact, b, np.radians(mid), sheet)
        # no pose at the midpoint (rare): keep the low end's sign, move it there
        same = (np.sign(f_mid) == np.sign(f_lo)) | np.isnan(f_mid)
        lo = np.where(same[:, None], mid, lo)
        f_lo = np.where(same & ~np.isnan(f_mid), f_mid, f_lo)
        hi = np.where(same[:, None], hi, mid)
    return 0.5 * (lo + hi)


def _order_along_curve(p: Array) -> NDArray[np.intp]:
    """The order of points along their curve: greedy nearest-neighbour chain from an end
    (indices into ``p``; coincident points are kept, each once)."""
    n = p.shape[0]
    if n <= 2:
        return np.arange(n)
    left = np.ones(n, dtype=bool)
    k = int(np.argmin(p[:, 0] + p[:, 1]))
    order = [k]
    left[k] = False
    for _ in range(n - 1):
        d = np.hypot(p[:, 0] - p[k, 0], p[:, 1] - p[k, 1])
        d[~left] = np.inf
        k = int(np.argmin(d))
        order.append(k)
        left[k] = False
    return np.asarray(order, dtype=np.intp)


def _valid_length(points: Array, valid: NDArray[np.bool_], step: float) -> float:
    """Length of the polyline through consecutive valid points, leaving out jumps longer
    than three grid steps (another branch of the curve)."""
    total = 0.0
    for k in range(points.shape[0] - 1):
        if valid[k] and valid[k + 1]:
            d = float(np.hypot(*(points[k + 1] - points[k])))
            if d <= 3.0 * step:
                total += d
    return total


def _pose(
    scene: Scene, f: Formation, theta: Array, sheet: Sheet
) -> tuple[Array, NDArray[np.bool_]]:
    g = sheet_geometry(f.scene_of(scene), theta, sheet=sheet)
    return g.pose, g.solvable


def _match_sheet(scene: Scene, g: Formation, th: Array, pose: Array) -> NDArray[np.int8]:
    """The sheet (ordinal) of ``g`` whose pose at ``th`` (radians) is ``pose``; -1: none."""
    ell = scene.length_scale
    out = np.full(th.shape[0], -1, dtype=np.int8)
    for sheet in SHEETS:
        pg, ok = _pose(scene, g, th, sheet)
        d_xy = np.hypot(pg[:, 0] - pose[:, 0], pg[:, 1] - pose[:, 1]) / ell
        d_phi = np.abs(np.angle(np.exp(1j * (pg[:, 2] - pose[:, 2]))))
        match = ok & (d_xy <= POSE_MATCH_TOL) & (d_phi <= POSE_MATCH_TOL)
        out = np.where(match & (out < 0), sheet.ordinal, out).astype(np.int8)
    return out


def _poses_on(scene: Scene, f: Formation, th: Array, sheets: NDArray[np.int8]) -> Array:
    """``f``'s pose at each point on its sheet (NaN where the sheet is -1 or has none)."""
    out = np.full((th.shape[0], 3), np.nan)
    for sheet in SHEETS:
        m = sheets == sheet.ordinal
        if m.any():
            out[m] = _pose(scene, f, th[m], sheet)[0]
    return out


def _gradient(
    scene: Scene, f: Formation, c: int, b: int, base: Array, sheets: NDArray[np.int8]
) -> Array:
    """Central-difference gradient (per degree) of F of ``f`` towards b at ``base``
    (degrees) on each point's sheet; NaN where a side has no pose."""
    grad = np.full(base.shape, np.nan)
    for ax in (0, 1):
        e = np.zeros(2)
        e[ax] = SIDE_STEP_DEG
        for sheet in SHEETS:
            m = sheets == sheet.ordinal
            if m.any():
                fp = _flush_value(scene, f, c, b, np.radians(base[m] + e), sheet)
                fm = _flush_value(scene, f, c, b, np.radians(base[m] - e), sheet)
                grad[m, ax] = fp - fm
    return grad


def _transition(
    scene: Scene,
    formations: Sequence[Formation],
    regions: Sequence[FormationRegion],
    pair: tuple[int, int, int, tuple[int, int]],
    t1: Array,
    t2: Array,
) -> Transition | None:
    i, j, c, (a, b) = pair
    f, g = formations[i], formations[j]
    # A grid segment across the flush curve with a formation valid at one end has that end
    # on the boundary of its valid region (its F < 0 at the other end). Only the
    # boundaries and their neighbours are evaluated: the perimeters, not the regions.
    # The curve is located with both formations' F: the source's (towards b) and the
    # target's (towards a). One of them alone can miss it where a fold of its sheets lies
    # within a grid step of the curve (no pose at the far end: no sign change to see).
    edge = {k: {str(s): _boundary(regions[k].valid[str(s)]) for s in SHEETS} for k in (i, j)}
    any_edge = {k: edge[k][str(SHEETS[0])] | edge[k][str(SHEETS[1])] for k in (i, j)}
    found_f, found_g = [], []
    for sheet in SHEETS:
        near = edge[i][str(sheet)] | any_edge[j]
        if near.any():
            p = _locate(scene, f, c, b, sheet, t1, t2, near)
            found_f.append((p, np.full(p.shape[0], sheet.ordinal, dtype=np.int8)))
        near = edge[j][str(sheet)] | any_edge[i]
        if near.any():
            p = _locate(scene, g, c, a, sheet, t1, t2, near)
            found_g.append((p, np.full(p.shape[0], sheet.ordinal, dtype=np.int8)))
    empty = (np.zeros((0, 2)), np.zeros(0, dtype=np.int8))
    pf, sf = (np.concatenate(x) for x in zip(*found_f, empty, strict=True))
    pg, sg = (np.concatenate(x) for x in zip(*found_g, empty, strict=True))
    # the other formation's sheet at each point: the one whose pose matches
    tf = _match_sheet(scene, g, np.radians(pf), _poses_on(scene, f, np.radians(pf), sf))
    sg_src = _match_sheet(scene, f, np.radians(pg), _poses_on(scene, g, np.radians(pg), sg))
    # points the target's F found that the source's did too (same sheets, same place)
    # are kept once; those with no matching source pose are no transition points
    keep = sg_src >= 0
    for k in np.flatnonzero(keep):
        same = (sf == sg_src[k]) & (tf == sg[k])
        if same.any() and np.abs(pf[same] - pg[k]).max(1).min() <= _SAME_POINT_DEG:
            keep[k] = False
    points = np.concatenate([pf, pg[keep]])
    src = np.concatenate([sf, sg_src[keep]]).astype(np.int8)
    tgt = np.concatenate([tf, sg[keep]]).astype(np.int8)
    if points.shape[0] == 0:
        return None
    ordr = np.lexsort((points[:, 1], points[:, 0], src))
    points, src, tgt = points[ordr], src[ordr], tgt[ordr]
    # validity on each side: the source where its F > 0, the target on the other side
    valid = np.zeros(points.shape[0], dtype=bool)
    ok_idx = np.nonzero(tgt >= 0)[0]
    if ok_idx.size:
        base = points[ok_idx]
        # the curve's normal towards the source's side: the gradient of its F, or minus
        # that of the target's F where the source has no pose a step away
        grad = _gradient(scene, f, c, b, base, src[ok_idx])
        bad = ~np.all(np.isfinite(grad), axis=1)
        if bad.any():
            grad[bad] = -_gradient(scene, g, c, a, base[bad], tgt[ok_idx][bad])
        grad = np.where(np.isfinite(grad), grad, 0.0)
        norm = np.hypot(grad[:, 0], grad[:, 1])
        unit = grad / np.where(norm > 0, norm, 1.0)[:, None]
        side_f = np.radians(base + SIDE_STEP_DEG * unit)
        side_g = np.radians(base - SIDE_STEP_DEG * unit)
        ok_f = np.zeros(ok_idx.size, dtype=bool)
        ok_g = np.zeros(ok_idx.size, dtype=bool)
        fs, gs = f.scene_of(scene), g.scene_of(scene)
        for s_ord in (0, 1):
            m = src[ok_idx] == s_ord
            if m.any():
                ok_f[m] = grasp_labels(fs, side_f[m], sheet=SHEETS[s_ord]) == VALID
            m = tgt[ok_idx] == s_ord
            if m.any():
                ok_g[m] = grasp_labels(gs, side_g[m], sheet=SHEETS[s_ord]) == VALID
        valid[ok_idx] = ok_f & ok_g & (norm > 0)
    step_deg = float(max(np.diff(t1).max(initial=0.0), np.diff(t2).max(initial=0.0)))
    length = 0.0
    for s_ord in (0, 1):
        m = src == s_ord
        if m.sum() > 1:
            idx = _order_along_curve(points[m])
            chain, v = points[m][idx], valid[m][idx]
            length += _valid_length(chain, v, step_deg)
            points[m] = chain
            valid[m] = v
            tgt[m] = tgt[m][idx]
    for arr in (points, src, tgt, valid):
        arr.setflags(write=False)
    return Transition(i, j, c, f.links[c], (a, b), points, src, tgt, valid, length)


def cell_atlas(
    scene: Scene,
    *,
    grid: int | Sequence[int] | None = None,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    backend: str = "auto",
) -> CellAtlas:
    """Every formation's valid cells on both sheets and the transitions between them.

    Parameters
    ----------
    scene : Scene
        Its contacts give the contact links and the first formation.
    grid : int or (int, int), optional
        Points per axis (default: the scene's ``analysis.grid``).
    workers : int, optional
        Threads (formations are independent; default every core, at most 8).
    progress : callable(done, total), optional
        Called after each formation's cells and each transition.
    backend : str
        The engine of the labels.

    Returns
    -------
    CellAtlas
    """
    t1, t2 = grid_axes(scene, grid, None, None)
    theta = np.stack(np.meshgrid(np.radians(t1), np.radians(t2), indexing="ij"), -1)
    formations = enumerate_formations(scene)
    nw = worker_count(workers)
    pairs = _neighbour_pairs(formations, scene.object.n_vertices)
    total = len(formations) + len(pairs)
    done = [0]

    def tick() -> None:
        done[0] += 1
        if progress is not None:
            progress(done[0], total)

    def region(f: Formation) -> FormationRegion:
        valid, comps = _region(scene, f, theta, backend, theta.size // 2 * len(formations))
        tick()
        return FormationRegion(f, valid, comps)

    with ThreadPoolExecutor(max_workers=nw) as pool:
        regions = tuple(pool.map(region, formations))
        live = [p for p in pairs if regions[p[0]].any_valid or regions[p[1]].any_valid]
        total -= len(pairs) - len(live)

        def trans(p: tuple[int, int, int, tuple[int, int]]) -> Transition | None:
            t = _transition(scene, formations, regions, p, t1, t2)
            tick()
            return t

        found = [t for t in pool.map(trans, live) if t is not None]
    return CellAtlas(scene, t1, t2, formations, regions, tuple(found))
