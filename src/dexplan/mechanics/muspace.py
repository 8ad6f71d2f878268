"""The mu-space at one configuration: which contact modes are consistent for every
per-contact friction vector mu = (mu_1, mu_2, mu_3) in [0, max_mu]^3 - what happens
beyond mu_max (docs/mechanics.md, friction bound and contact modes).

At small friction the grasp moves in the all-sliding mode whose sign pattern is that of
xi = K w; its normal forces are c_n,i(mu) = alpha_i(mu) / beta(mu) with alpha_i and beta
multilinear in (mu_1, mu_2, mu_3). :func:`mu_space` reports

* ``cube``: the largest m with [0, m]^3 inside that all-sliding region. A box is inside
  exactly when the segments from 0 to its corners are (multilinear functions take their
  extremes at corners), so ``cube`` is the smallest all-sliding bound along the rays
  s v, v in {0, 1}^3 \\ {0} (:data:`CORNERS`);
* ``axis_bounds``: the bound on each mu_i with the other coefficients 0;
* ``equal_mu``: the intervals of equal friction mu (1, 1, 1) with their consistent mode
  sets, breakpoints located to 1e-10 relative to max(1, mu);
* ``volume_fractions``: the fraction of [0, max_mu]^3 that each distinct mode set
  covers, on a regular grid of cell centres.

:func:`mu_slices` gives the (mu_1, mu_2) slices at fixed mu_3 that the figures show, with
the smooth functions whose zero curves bound the modes' regions.

Mode sets are tuples of mode codes (:mod:`dexplan.mechanics.modes`) in index order; the
empty tuple means the grasp jams. Modes that are consistent only on a set of zero volume
(a surface of the mu-space, a single point of the equal-mu line) are not reported.

Examples
--------
The worked example of docs/mechanics.md (default scene, (105, 75) deg, direction (1, 1)):

>>> import numpy as np
>>> from dexplan.model import default_scene
>>> space = mu_space(default_scene(), np.radians([105.0, 75.0]), [1, 1], sheet="+")
>>> [(round(iv.lower, 4), round(iv.upper, 4), iv.modes) for iv in space.equal_mu]
[(0.0, 0.4948, ('-+-',)), (0.4948, 1.2076, ('0+x',)), (1.2076, 2.0, ())]
>>> round(space.cube, 4) <= round(space.mu_max, 4)
True
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.errors import ConfigurationError
from dexplan.mechanics.friction import friction_polynomials, mu_max_of
from dexplan.mechanics.geometry import check_sheet
from dexplan.mechanics.modes import (
    SEPARATE,
    SLIDE_NEG,
    SLIDE_POS,
    STICK,
    ModeProblem,
    _modes_at,
    _twist_of,
    mode_code,
    mode_masks,
    mode_problem,
)
from dexplan.mechanics.pose import sheet_geometry
from dexplan.mechanics.sliding import motion_of, sliding_matrix, unit_joint_velocity
from dexplan.mechanics.statics import ROLLING_TOL, VALID, dual_columns, external_wrench
from dexplan.model import Scene

__all__ = [
    "BREAKPOINT_TOL",
    "CORNERS",
    "ModeVolume",
    "MuInterval",
    "MuSlices",
    "MuSpace",
    "mu_slices",
    "mu_space",
]

Array = NDArray[np.float64]
ModeSetCodes = tuple[str, ...]

#: The nonzero corners of the unit cube, the ray directions of ``corner_bounds``: the
#: three axes, the three face diagonals, the space diagonal (equal friction).
CORNERS: Final = (
    (1.0, 0.0, 0.0),
    (0.0, 1.0, 0.0),
    (0.0, 0.0, 1.0),
    (1.0, 1.0, 0.0),
    (1.0, 0.0, 1.0),
    (0.0, 1.0, 1.0),
    (1.0, 1.0, 1.0),
)
#: Equal-mu breakpoints are bracketed to within BREAKPOINT_TOL * max(1, mu).
BREAKPOINT_TOL: Final = 1e-10
#: A bracket of an equal-mu change narrower than _SNAP * max(1, mu) is snapped to a root
#: of a condition polynomial in it.
_SNAP: Final = 1e-6
#: The coarser sampling where every mu needs the LP reference (~60 ms a point): a
#: contact rolls exactly, or another configuration-wide degeneracy.
_DEGENERATE_VOLUME_GRID: Final = 5
_DEGENERATE_EQUAL_SAMPLES: Final = 17
_DEGENERATE_SLICE_GRID: Final = 11


@dataclass(frozen=True)
class MuInterval:
    """An interval of equal friction mu (mu_1 = mu_2 = mu_3 = mu) with one mode set.

    Attributes
    ----------
    lower, upper : float
        The interval's ends ("from", "to" in JSON).
    modes : tuple of str
        The consistent modes' codes in index order (empty: the grasp jams).
    """

    lower: float
    upper: float
    modes: ModeSetCodes


@dataclass(frozen=True)
class ModeVolume:
    """The fraction of the cube [0, max_mu]^3 where exactly ``modes`` are consistent."""

    modes: ModeSetCodes
    fraction: float


@dataclass(frozen=True)
class MuSpace:
    """The mu-space at one configuration (:func:`mu_space`).

    Attributes
    ----------
    scene_name : str
    contact_names : tuple of str
        "vertex 1 on finger1", ... in the scene's contact order (mu_i belongs to contact i).
    theta : ndarray (n_joints,)
        Joint angles in radians.
    sheet : {"+", "-"}
    joint_velocity : ndarray (n_joints,)
        The joint-velocity direction as given (the scene's nominal one by default).
    max_mu : float
        The mu-space is [0, max_mu]^3.
    all_sliding : str
        The all-sliding mode of the sign pattern of xi ("-+-"); a rolling contact gets
        "0" (then there is no all-sliding region and ``cube`` is 0).
    cube : float
        The largest m with [0, m]^3 inside the all-sliding region (inf if unbounded).
    corner_bounds : ndarray (7,)
        The all-sliding bound along each ray s v of :data:`CORNERS` (inf if unbounded).
    axis_bounds : ndarray (3,)
        The bound on mu_i with the other coefficients 0 (the first three corner bounds).
    equal_mu : tuple of MuInterval
        The intervals of equal friction from 0 to ``max_mu``, in order.
    volume_fractions : tuple of ModeVolume
        Every distinct mode set of the mu-space, largest fraction first (sum 1).
    volume_samples : int
        The number of grid points behind ``volume_fractions``.
    degenerate : bool
        A contact rolls exactly (or another configuration-wide degeneracy): every mu
        needs the LP reference and the sampling is coarse.
    """

    scene_name: str
    contact_names: tuple[str, ...]
    theta: Array
    sheet: str
    joint_velocity: Array
    max_mu: float
    all_sliding: str
    cube: float
    corner_bounds: Array
    axis_bounds: Array
    equal_mu: tuple[MuInterval, ...]
    volume_fractions: tuple[ModeVolume, ...]
    volume_samples: int
    degenerate: bool
    #: The configuration's label (docs/mechanics.md, labels); the bounds are 0 unless 4.
    label: int = 4

    @property
    def theta_deg(self) -> tuple[float, ...]:
        """The joint angles in degrees."""
        return tuple(float(t) for t in np.degrees(self.theta))

    @property
    def mu_max(self) -> float:
        """The all-sliding bound on equal friction (the paper's mu_max)."""
        return float(self.corner_bounds[-1])

    @property
    def mode_sets(self) -> tuple[ModeSetCodes, ...]:
        """Every distinct mode set of ``equal_mu`` (in order) and ``volume_fractions``."""
        sets = [iv.modes for iv in self.equal_mu] + [v.modes for v in self.volume_fractions]
        return tuple(dict.fromkeys(sets))


@dataclass(frozen=True)
class MuSlices:
    """Mode sets on (mu_1, mu_2) grids at fixed mu_3 values (:func:`mu_slices`).

    Attributes
    ----------
    mu_axis : ndarray (n,)
        The grid values of mu_1 and of mu_2, 0 to ``max_mu``.
    mu3 : ndarray (n_slices,)
        The fixed mu_3 of each slice.
    mode_sets : tuple of tuple of str
        The distinct mode sets of the slices.
    set_index : ndarray of int (n_slices, n, n)
        ``mode_sets`` index at [slice, i, j] = (mu_axis[i], mu_axis[j], mu3[slice]).
    boundary_modes : tuple of str
        The modes with closed-form force conditions that are consistent somewhere in the
        slices.
    boundaries : ndarray (n_slices, len(boundary_modes), n, n)
        For each of those modes a continuous function that is >= 0 exactly where the
        mode's forces are admissible: its zero curve bounds the mode's region.
    cube : float
        :attr:`MuSpace.cube`, for drawing.
    max_mu : float
    contact_names : tuple of str
    """

    mu_axis: Array
    mu3: Array
    mode_sets: tuple[ModeSetCodes, ...]
    set_index: NDArray[np.intp]
    boundary_modes: tuple[str, ...]
    boundaries: Array
    cube: float
    max_mu: float
    contact_names: tuple[str, ...]


# ----------------------------------------------------------------------------
# the setup at one configuration


def _readonly(a: ArrayLike) -> Array:
    out = np.array(a, dtype=np.float64)
    out.setflags(write=False)
    return out


def _check_max_mu(max_mu: float) -> float:
    try:
        m = float(max_mu)
    except (TypeError, ValueError):
        raise ConfigurationError(f"max_mu must be a number, got {max_mu!r}") from None
    if not np.isfinite(m) or m <= 0:
        raise ConfigurationError(f"max_mu must be finite and > 0, got {m!r}")
    return m


def _digits(index: int) -> tuple[int, int, int]:
    return (index & 3, (index >> 2) & 3, (index >> 4) & 3)


def _codes(mask: int) -> ModeSetCodes:
    return tuple(mode_code(i) for i in range(64) if (mask >> i) & 1)


class _Point:
    """Everything the mu-space needs at one configuration, computed once."""

    def __init__(
        self, scene: Scene, theta: ArrayLike, joint_velocity: ArrayLike | None, sheet: str
    ) -> None:
        if scene.n_contacts != 3:
            raise ConfigurationError(f"the mu-space needs 3 contacts, got {scene.n_contacts}")
        th = np.asarray(theta, dtype=np.float64)
        if th.shape != (scene.n_joints,) or not np.all(np.isfinite(th)):
            raise ConfigurationError(
                f"theta must be {scene.n_joints} finite joint angles, got {th.tolist()}"
            )
        s = check_sheet(sheet)
        w = unit_joint_velocity(scene, joint_velocity)
        if w.shape != (scene.n_joints,):
            raise ConfigurationError(
                f"joint velocity must have shape ({scene.n_joints},), got shape {w.shape}"
            )
        self.scene, self.theta, self.sheet, self.w = scene, th, str(s), w
        self.p: ModeProblem = mode_problem(scene, th, w, sheet=s)
        if not bool(self.p.solvable):
            deg = ", ".join(f"{t:g}" for t in np.degrees(th))
            raise ConfigurationError(
                f"no pose on sheet {s!r} at theta = ({deg}) deg (or W_n is singular there)"
            )
        g = sheet_geometry(scene, th, sheet=s)
        with np.errstate(invalid="ignore", divide="ignore"):
            k_mat = sliding_matrix(scene, g, dual_columns(g))
        _, sign_xi, rolling, _ = motion_of(k_mat, w, ROLLING_TOL)
        self.geometry, self.sign_xi, self.rolling = g, sign_xi, bool(rolling)
        self.gext = external_wrench(scene)
        self._candidates: list[int] | None = None
        # configuration-wide degeneracies flag every mu: probe two generic friction vectors
        probe = np.array([[0.37, 0.61, 0.83], [0.71, 0.29, 0.53]])
        self.degenerate = bool(mode_masks(self.p, probe)[1].all())

    @property
    def all_sliding(self) -> str:
        return "".join("+" if x > 0 else "-" if x < 0 else "0" for x in self.sign_xi)

    @property
    def candidates(self) -> list[int]:
        """The modes whose kinematics are consistent (mu-independent), for the reference."""
        if self._candidates is None:
            self._candidates = [i for i in range(64) if _twist_of(self.p, (), _digits(i))]
        return self._candidates

    def masks(self, mu: Array) -> NDArray[np.uint64]:
        """The consistent modes at friction vectors ``mu`` (..., 3) as bit masks, the
        closed form completed by the LP reference where it flags a point."""
        masks, flag = mode_masks(self.p, mu)
        if flag.any():
            masks = masks.copy()
            mu_b = np.broadcast_to(mu, (*masks.shape, 3))
            for pos in zip(*np.nonzero(flag), strict=True):
                found = _modes_at(self.p, (), np.asarray(mu_b[pos]), self.candidates)
                masks[pos] = np.uint64(sum(1 << m.index for m in found))
        return masks

    def ray_bounds(self, directions: Sequence[Sequence[float]]) -> Array:
        """The all-sliding bound along each ray s v (0 where a contact rolls)."""
        out = []
        for v in directions:
            poly = friction_polynomials(
                self.geometry, self.sign_xi, self.gext, np.asarray(v, dtype=np.float64)
            )
            out.append(float(mu_max_of(poly, np.asarray(self.rolling))))
        return np.array(out)


# ----------------------------------------------------------------------------
# the closed-form force conditions of the modes a generic configuration has


def _det(a: Array, b: Array, c: Array) -> Array:
    return (a * np.cross(b, c, axis=-1)).sum(-1)


def _condition_parts(pt: _Point, mu: Array) -> dict[int, tuple[Array, Array]]:
    """For each mode with closed-form force conditions, (numerators (..., r),
    denominator (...)): the mode's forces are admissible where every
    numerator * denominator >= 0.

    The modes are the all-sliding one (unless a contact rolls) and every one-separated,
    one-sticking, one-sliding mode whose kinematics are consistent. Every numerator and
    denominator is a polynomial of degree <= 3 along a ray of the mu-space.
    """
    p = pt.p
    wn = np.swapaxes(p.wn, -1, -2)  # row i = column i of W_n
    wt = np.swapaxes(p.wt, -1, -2)
    mg = -p.g
    mu = np.asarray(mu, dtype=np.float64)
    out: dict[int, tuple[Array, Array]] = {}
    if not pt.rolling:
        sg = pt.sign_xi
        cols = [wn[i] - (mu[..., i] * sg[i])[..., None] * wt[i] for i in range(3)]
        beta = _det(cols[0], cols[1], cols[2])
        alpha = np.stack(
            [
                _det(mg, cols[1], cols[2]),
                _det(cols[0], mg, cols[2]),
                _det(cols[0], cols[1], mg),
            ],
            -1,
        )
        digit = [SLIDE_POS if x > 0 else SLIDE_NEG for x in sg]
        out[digit[0] + 4 * digit[1] + 16 * digit[2]] = (alpha, beta)
    for k in range(3):
        for s_c, o in ((k + 1) % 3, (k + 2) % 3), ((k + 2) % 3, (k + 1) % 3):
            for d_o in (SLIDE_POS, SLIDE_NEG):
                digits = [0, 0, 0]
                digits[k], digits[s_c], digits[o] = SEPARATE, STICK, d_o
                index = digits[0] + 4 * digits[1] + 16 * digits[2]
                if _twist_of(p, (), (digits[0], digits[1], digits[2])) is None:
                    continue
                so = 1.0 if d_o == SLIDE_POS else -1.0
                c_o = wn[o] - (mu[..., o] * so)[..., None] * wt[o]
                shape = c_o.shape
                a = np.broadcast_to(wn[s_c], shape)
                b = np.broadcast_to(wt[s_c], shape)
                gg = np.broadcast_to(mg, shape)
                den = _det(a, b, c_o)
                n0 = _det(gg, b, c_o)  # c_n at the sticking contact, times den
                n1 = _det(a, gg, c_o)  # c_t there
                n2 = _det(a, b, gg) + 0.0 * den  # c_n at the sliding contact
                m_s = mu[..., s_c]
                nums = np.stack([n0, n2, m_s * n0 - n1, m_s * n0 + n1], -1)
                out[index] = (nums, den)
    return out


def _slice_fields(pt: _Point, mu: Array, step: float) -> dict[int, Array]:
    """On (..., n, n) grids of spacing ``step`` (the last two batch axes), for each
    closed-form mode: min_j d_j, d_j = f_j / |grad f_j| with f_j = numerator_j *
    denominator - the conditions as approximate signed distances (so that several
    zero curves that coincide, as at a pole of beta, give one exact curve). >= 0
    exactly where the mode's forces are admissible, zero on its region's boundary."""
    out = {}
    for index, (nums, den) in _condition_parts(pt, mu).items():
        f = nums * den[..., None]  # (..., n, n, r)
        g1, g2 = np.gradient(f, step, axis=(-3, -2))
        grad = np.hypot(g1, g2)
        tiny = 1e-300 + 1e-12 * grad.max(axis=(-3, -2), keepdims=True)
        out[index] = (f / np.maximum(grad, tiny)).min(-1)
    return out


def _ray_roots(pt: _Point, direction: Array, max_mu: float) -> Array:
    """The roots in (0, max_mu) of every condition polynomial along the ray s v."""
    t = np.linspace(0.0, 1.0, 7)
    parts = _condition_parts(pt, (max_mu * t)[:, None] * direction)
    roots: list[float] = []
    for nums, den in parts.values():
        for vals in [*nums.T, den]:
            if np.all(vals == 0):
                continue
            coef = np.polyfit(t, vals, 3)
            coef[np.abs(coef) <= 1e-14 * np.abs(coef).max()] = 0.0
            nz = np.nonzero(coef)[0]
            if nz.size == 0 or nz[0] == 3:
                continue
            r = np.roots(coef[nz[0] :])
            real = r[np.abs(r.imag) <= 1e-9 * np.maximum(1.0, np.abs(r))].real
            roots += [float(x) * max_mu for x in real if 0.0 < x < 1.0]
    return np.array(sorted(roots))


# ----------------------------------------------------------------------------
# the equal-mu line


def _breakpoints(
    f: Callable[[Array], NDArray[np.uint64]],
    s: Array,
    m: NDArray[np.uint64],
    roots: Array,
    per_round: int,
) -> list[tuple[float, int, int]]:
    """The points where the mask sequence ``m`` at the sorted samples ``s`` changes:
    (location, mask before, mask after).

    Each change is bracketed by multisection; once its bracket is narrower than
    ``_SNAP * max(1, s)`` it is snapped to a root of a condition polynomial in (or next
    to) the bracket, if there is one - the breakpoint then has the root's accuracy, and
    the tolerance windows of the mode decisions (slivers ~1e-9 wide where a vanishing
    force makes several modes consistent at once) are never sampled. Without a root the
    bracket is refined on to ``BREAKPOINT_TOL * max(1, s)``.
    """
    brackets = [
        (float(s[i]), float(s[i + 1]), int(m[i]), int(m[i + 1]))
        for i in np.nonzero(m[1:] != m[:-1])[0]
    ]
    done: list[tuple[float, int, int]] = []
    frac = np.arange(1, per_round + 1) / (per_round + 1)
    while brackets:
        todo = []
        for a, b, ma, mb in brackets:
            scale = max(1.0, abs(b))
            if b - a <= _SNAP * scale and roots.size:
                near = roots[(roots >= a - _SNAP * scale) & (roots <= b + _SNAP * scale)]
                if near.size:
                    r = float(near[np.argmin(np.abs(near - 0.5 * (a + b)))])
                    done.append((r, ma, mb))
                    continue
            if b - a <= BREAKPOINT_TOL * scale:
                done.append((0.5 * (a + b), ma, mb))
                continue
            todo.append((a, b, ma, mb))
        if not todo:
            break
        pts = np.array([a + (b - a) * frac for a, b, _, _ in todo])
        pts_masks = f(pts.reshape(-1)).reshape(pts.shape)
        brackets = []
        for (a, b, ma, mb), xs, ms in zip(todo, pts, pts_masks, strict=True):
            xs_all = [a, *xs.tolist(), b]
            ms_all = [ma, *(int(x) for x in ms), mb]
            for j in range(len(xs_all) - 1):
                if ms_all[j] != ms_all[j + 1]:
                    brackets.append((xs_all[j], xs_all[j + 1], ms_all[j], ms_all[j + 1]))
    return sorted(done)


def _equal_mu(pt: _Point, max_mu: float) -> tuple[MuInterval, ...]:
    ones = np.ones(3)
    n = _DEGENERATE_EQUAL_SAMPLES if pt.degenerate else 2049
    roots = _ray_roots(pt, ones, max_mu)
    # samples just either side of every root (not on it: a root is where a force
    # vanishes, inside the tolerance window of the mode decisions)
    delta = 0.25 * _SNAP * np.maximum(1.0, roots)
    s = np.linspace(0.0, max_mu, n)
    s = np.unique(np.concatenate([s, roots - delta, roots + delta]).clip(0.0, max_mu))

    def f(x: Array) -> NDArray[np.uint64]:
        return pt.masks(x[:, None] * ones)

    m = f(s)
    cuts = _breakpoints(f, s, m, roots, 1 if pt.degenerate else 63)
    edges = [0.0] + [c[0] for c in cuts] + [max_mu]
    sets = [int(m[0])] + [c[2] for c in cuts]
    # drop zero-width intervals (two changes snapped to one root) and merge equal
    # neighbours
    merged: list[list[float | int]] = []
    for lo, hi, mask in zip(edges[:-1], edges[1:], sets, strict=True):
        if merged and hi - lo <= 10 * BREAKPOINT_TOL * max(1.0, hi):
            merged[-1][1] = hi
            continue
        if merged and merged[-1][2] == mask:
            merged[-1][1] = hi
            continue
        merged.append([lo, hi, mask])
    if len(merged) > 1 and merged[0][1] - merged[0][0] <= 10 * BREAKPOINT_TOL:
        merged[1][0] = 0.0  # a mode set at mu = 0 only
        merged.pop(0)
    return tuple(MuInterval(float(lo), float(hi), _codes(int(mask))) for lo, hi, mask in merged)


# ----------------------------------------------------------------------------
# volumes and slices


def _volume(pt: _Point, max_mu: float, grid: int) -> tuple[tuple[ModeVolume, ...], int]:
    n = min(grid, _DEGENERATE_VOLUME_GRID) if pt.degenerate else grid
    c = (np.arange(n) + 0.5) / n * max_mu
    mu = np.stack(np.meshgrid(c, c, c, indexing="ij"), -1)
    masks = pt.masks(mu)
    values, counts = np.unique(masks, return_counts=True)
    order = np.lexsort((values, -counts))
    total = masks.size
    vols = tuple(
        ModeVolume(_codes(int(values[i])), float(counts[i]) / total) for i in order.tolist()
    )
    return vols, int(total)


def mu_space(
    scene: Scene,
    theta: ArrayLike,
    joint_velocity: ArrayLike | None = None,
    *,
    sheet: str = "+",
    max_mu: float = 2.0,
    volume_grid: int = 40,
) -> MuSpace:
    """The mu-space at one configuration: the all-sliding cube and axis bounds, the
    equal-mu intervals and the volume of every mode set.

    Parameters
    ----------
    scene : Scene
        A scene with 3 contacts.
    theta : array_like (n_joints,)
        Joint angles in radians.
    joint_velocity : array_like (n_joints,), optional
        The joint-velocity direction (default: the scene's nominal one).
    sheet : {"+", "-"}
    max_mu : float, default 2
        The mu-space is [0, max_mu]^3 (finite, > 0).
    volume_grid : int, default 40
        Points per axis of the grid of cell centres behind ``volume_fractions``
        (volume_grid^3 samples; at most 5^3 at a degenerate configuration).

    Returns
    -------
    MuSpace

    Raises
    ------
    ConfigurationError
        On a bad ``max_mu``, ``theta``, ``sheet`` or joint velocity, or where the
        configuration has no pose on the sheet.

    Examples
    --------
    >>> import numpy as np
    >>> from dexplan.model import default_scene
    >>> sp = mu_space(default_scene(), np.radians([105.0, 75.0]), [1, 1], sheet="+")
    >>> sp.all_sliding, round(sp.mu_max, 6), sp.volume_samples
    ('-+-', 0.494774, 64000)
    >>> round(sum(v.fraction for v in sp.volume_fractions), 12)
    1.0
    """
    mm = _check_max_mu(max_mu)
    if int(volume_grid) < 1:
        raise ConfigurationError(f"volume_grid must be >= 1, got {volume_grid!r}")
    pt = _Point(scene, theta, joint_velocity, sheet)
    corners = pt.ray_bounds(CORNERS)
    from dexplan.mechanics.analysis import analyse

    label = int(analyse(scene, pt.theta, sheet=pt.sheet).label)
    if label != VALID:
        # some frictionless normal force is negative (or the grasp is not admissible): the
        # all-sliding region does not contain mu = 0, so no box [0, m]^3 lies inside it
        corners = np.zeros_like(corners)
    cube = float(corners.min())
    vols, n_vol = _volume(pt, mm, int(volume_grid))
    jv = scene.window.nominal_joint_velocity if joint_velocity is None else joint_velocity
    return MuSpace(
        scene_name=scene.name,
        contact_names=tuple(f"vertex {c.vertex + 1} on {c.link}" for c in scene.contacts),
        theta=_readonly(pt.theta),
        sheet=pt.sheet,
        joint_velocity=_readonly(jv),
        max_mu=mm,
        all_sliding=pt.all_sliding,
        cube=cube,
        corner_bounds=_readonly(corners),
        axis_bounds=_readonly(corners[:3]),
        equal_mu=_equal_mu(pt, mm),
        volume_fractions=vols,
        volume_samples=n_vol,
        degenerate=pt.degenerate,
        label=label,
    )


def mu_slices(
    scene: Scene,
    theta: ArrayLike,
    joint_velocity: ArrayLike | None = None,
    *,
    sheet: str = "+",
    max_mu: float = 2.0,
    mu3: Sequence[float] | None = None,
    grid: int = 201,
) -> MuSlices:
    """Mode sets on (mu_1, mu_2) grids at fixed values of mu_3, and the functions whose
    zero curves bound the modes' regions (for the figures).

    Parameters
    ----------
    scene, theta, joint_velocity, sheet, max_mu
        As for :func:`mu_space`.
    mu3 : sequence of float, optional
        The fixed mu_3 values (default: 0, max_mu / 4, max_mu / 2, 3 max_mu / 4, the one
        nearest the cube's side replaced by it when the cube is inside the mu-space).
    grid : int, default 201
        Grid points per axis, 0 to ``max_mu`` (at most 11 at a degenerate configuration).

    Returns
    -------
    MuSlices

    Examples
    --------
    >>> import numpy as np
    >>> from dexplan.model import default_scene
    >>> sl = mu_slices(default_scene(), np.radians([105.0, 75.0]), [1, 1], mu3=[0.3], grid=21)
    >>> sl.set_index.shape, sl.mode_sets[sl.set_index[0, 0, 0]]
    ((1, 21, 21), ('-+-',))
    """
    mm = _check_max_mu(max_mu)
    pt = _Point(scene, theta, joint_velocity, sheet)
    cube = float(pt.ray_bounds(CORNERS).min())
    if mu3 is None:
        m3 = np.array([0.0, 0.25, 0.5, 0.75]) * mm
        if 0.0 < cube < mm:  # the slice nearest the cube's top through the top
            m3[1 + int(np.argmin(np.abs(m3[1:] - cube)))] = cube
    else:
        m3 = np.asarray(mu3, dtype=np.float64)
    if m3.ndim != 1 or m3.size == 0 or not np.all(np.isfinite(m3)) or np.any(m3 < 0):
        raise ConfigurationError(f"mu3 must be finite values >= 0, got {m3.tolist()}")
    n = min(int(grid), _DEGENERATE_SLICE_GRID) if pt.degenerate else int(grid)
    if n < 2:
        raise ConfigurationError(f"grid must be >= 2, got {grid!r}")
    axis = np.linspace(0.0, mm, n)
    a1, a2, a3 = np.meshgrid(axis, axis, m3, indexing="ij")
    mu = np.moveaxis(np.stack([a1, a2, a3], -1), 2, 0)  # (slices, n, n, 3)
    masks = pt.masks(mu)
    values, inverse = np.unique(masks, return_inverse=True)
    sets = tuple(_codes(int(v)) for v in values)
    present = int(np.bitwise_or.reduce(values)) if values.size else 0
    step = float(axis[1] - axis[0])
    fields = {i: f for i, f in _slice_fields(pt, mu, step).items() if (present >> i) & 1}
    bmodes = tuple(mode_code(i) for i in sorted(fields))
    bfields = (
        np.stack([fields[i] for i in sorted(fields)], 1) if fields else np.zeros((m3.size, 0, n, n))
    )
    bfields.setflags(write=False)
    idx = inverse.reshape(masks.shape).astype(np.intp)
    idx.setflags(write=False)
    return MuSlices(
        mu_axis=_readonly(axis),
        mu3=_readonly(m3),
        mode_sets=sets,
        set_index=idx,
        boundary_modes=bmodes,
        boundaries=bfields,
        cube=cube,
        max_mu=mm,
        contact_names=tuple(f"vertex {c.vertex + 1} on {c.link}" for c in scene.contacts),
    )
