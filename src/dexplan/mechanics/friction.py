"""Friction in the all-sliding mode: per-contact friction coefficients, the polynomials
beta and alpha_i, the friction bound mu_max and the forces at a given friction
(docs/mechanics.md, friction bound).

Friction is per contact throughout: mu = (mu_1, ..., mu_k) = s r with the scale
s = max_i mu_i and the ratio r (max 1; all ones for equal friction, and for mu = 0).
With every contact sliding, the friction force at contact i is -mu_i sign(xi_i) c_n,i t_i,
so with Xi = diag(sign xi) and R = diag(r)

    (W_n - s W_t Xi R) c_n = -g_ext,     c_n,i(s) = alpha_i(s) / beta(s),

beta a cubic and alpha_i quadratics in s (multilinearity of the determinant in its
columns). ``mu_max`` is the smallest s > 0 at which some c_n,i(s) changes sign: for
equal friction the paper's bound on the one coefficient, in general the largest scale of
the friction ratio that keeps every contact sliding.

Examples
--------
>>> f = as_friction(0.3, 3)
>>> f.coefficients.tolist(), f.scale, f.ratio.tolist(), f.equal
([0.3, 0.3, 0.3], 0.3, [1.0, 1.0, 1.0], True)
>>> g = as_friction([0.2, 0.4, 0.1], 3)
>>> g.scale, g.ratio.tolist()
(0.4, [0.5, 1.0, 0.25])
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexplan.errors import ConfigurationError
from dexplan.mechanics.pose import SheetGeometry
from dexplan.mechanics.statics import Vec3, cross3, dot3, normal_columns, tangential_columns

__all__ = [
    "Friction",
    "FrictionPolynomials",
    "as_friction",
    "check_mu",
    "forces_at",
    "friction_polynomials",
    "mu_max_of",
    "smallest_positive_root_cubic",
    "smallest_positive_root_quadratic",
]

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Friction:
    """Per-contact friction coefficients (read-only, shape (n_contacts,), each >= 0)."""

    coefficients: Array

    @property
    def scale(self) -> float:
        """s = the largest coefficient."""
        return float(self.coefficients.max(initial=0.0))

    @property
    def ratio(self) -> Array:
        """r = mu / s (all ones where s = 0): the direction of the friction vector."""
        s = self.scale
        if s == 0.0:
            return np.ones_like(self.coefficients)
        out = self.coefficients / s
        out[self.coefficients == s] = 1.0  # exactly 1 where the maximum is
        return out

    @property
    def equal(self) -> bool:
        """Every contact has the same coefficient."""
        return bool(np.all(self.coefficients == self.coefficients[0]))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Friction) and bool(
            np.array_equal(self.coefficients, other.coefficients)
        )

    def __hash__(self) -> int:
        return hash(self.coefficients.tobytes())


def check_mu(mu: float) -> float:
    """A friction coefficient: finite and >= 0, else ConfigurationError."""
    try:
        m = float(mu)
    except (TypeError, ValueError):
        raise ConfigurationError(f"friction coefficient mu must be a number, got {mu!r}") from None
    if not np.isfinite(m) or m < 0:
        # float(m), not mu: a NumPy scalar would print as np.float64(nan)
        raise ConfigurationError(f"friction coefficient mu must be finite and >= 0, got {m!r}")
    return m


def as_friction(mu: float | Sequence[float] | ArrayLike | Friction, n_contacts: int) -> Friction:
    """Friction from one coefficient (every contact) or one per contact.

    Raises
    ------
    ConfigurationError
        On a negative or non-finite coefficient, or the wrong number of them.
    """
    if isinstance(mu, Friction):
        if mu.coefficients.shape != (n_contacts,):
            raise ConfigurationError(
                f"friction must have one coefficient per contact ({n_contacts}), "
                f"got {mu.coefficients.size}"
            )
        return mu
    a = np.asarray(mu, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(n_contacts, check_mu(float(a)))
    elif a.shape != (n_contacts,):
        raise ConfigurationError(
            f"friction mu must be one coefficient or one per contact ({n_contacts}), got {a.size}"
        )
    else:
        a = np.array([check_mu(float(x)) for x in a])
    a.setflags(write=False)
    return Friction(a)


@dataclass(frozen=True)
class FrictionPolynomials:
    """beta(s) = b0 + b1 s + b2 s^2 + b3 s^3 and alpha_i(s) = a0_i + a1_i s + a2_i s^2,
    each coefficient of the batch shape (alphas: (..., n_contacts))."""

    beta: tuple[Array, Array, Array, Array]
    alpha: tuple[Array, Array, Array]

    def normal_forces(self, s: float) -> Array:
        """c_n(s) = alpha(s) / beta(s), (..., n_contacts); inf on a pole of beta."""
        b0, b1, b2, b3 = self.beta
        a0, a1, a2 = self.alpha
        with np.errstate(invalid="ignore", divide="ignore"):
            beta = ((b3 * s + b2) * s + b1) * s + b0
            return ((a2 * s + a1) * s + a0) / beta[..., None]


def friction_polynomials(
    g: SheetGeometry, sign_xi: Array, gext: Array, ratio: Array
) -> FrictionPolynomials:
    """The coefficients of beta(s) = det(W_n - s W_t Xi R) and of the Cramer numerators
    alpha_i(s), for the sign pattern ``sign_xi`` (..., n_contacts) and ratio r (n_contacts,)."""
    wn = normal_columns(g)
    wt = tangential_columns(g)
    sr = sign_xi * ratio
    e: Vec3 = (-sr * wt[0], -sr * wt[1], -sr * wt[2])
    nc = g.nx.shape[-1]

    def col(v: Vec3, i: int) -> Vec3:
        return (v[0][..., i], v[1][..., i], v[2][..., i])

    w = [col(wn, i) for i in range(nc)]
    ee = [col(e, i) for i in range(nc)]

    def det(c0: Vec3, c1: Vec3, c2: Vec3) -> Array:
        return dot3(c0, cross3(c1, c2))

    b0 = det(w[0], w[1], w[2])
    b1 = det(ee[0], w[1], w[2]) + det(w[0], ee[1], w[2]) + det(w[0], w[1], ee[2])
    b2 = det(w[0], ee[1], ee[2]) + det(ee[0], w[1], ee[2]) + det(ee[0], ee[1], w[2])
    b3 = det(ee[0], ee[1], ee[2])
    mg = (-gext[0], -gext[1], -gext[2])
    a0s, a1s, a2s = [], [], []
    for i in range(nc):
        j, k = (i + 1) % nc, (i + 2) % nc
        # det with column i replaced by -g: (-g) . (M_j x M_k)
        a0s.append(dot3(mg, cross3(w[j], w[k])))
        c1, c2 = cross3(ee[j], w[k]), cross3(w[j], ee[k])
        a1s.append(dot3(mg, (c1[0] + c2[0], c1[1] + c2[1], c1[2] + c2[2])))
        a2s.append(dot3(mg, cross3(ee[j], ee[k])))
    return FrictionPolynomials(
        (b0, b1, b2, b3), (np.stack(a0s, -1), np.stack(a1s, -1), np.stack(a2s, -1))
    )


def smallest_positive_root_quadratic(c0: Array, c1: Array, c2: Array) -> Array:
    """Smallest s > 0 where c0 + c1 s + c2 s^2 changes sign; inf if none.

    Solved for v = 1/s (c0 v^2 + c1 v + c2 = 0), whose leading coefficient c0 is the
    value at s = 0 and is non-zero wherever the question is posed.
    """
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        b = c1 / c0
        c = c2 / c0
        disc = b * b - 4.0 * c
        sq = np.sqrt(np.where(disc > 0, disc, 0.0))
        q = -0.5 * (b + np.copysign(sq, b))
        r1 = q
        r2 = np.where(q != 0, c / q, 0.0)
        v = np.maximum(np.where(r1 > 0, r1, 0.0), np.where(r2 > 0, r2, 0.0))
        v = np.where(disc > 0, v, 0.0)
        return np.where(v > 0, 1.0 / v, np.inf)


def _real_cubic_roots(a: Array, b: Array, c: Array) -> tuple[Array, Array, Array]:
    """Real roots of v^3 + a v^2 + b v + c (NaN for complex ones), Newton-polished."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        p = b - a * a / 3.0
        q = (2.0 * a * a * a) / 27.0 - a * b / 3.0 + c
        delta = (q / 2.0) ** 2 + (p / 3.0) ** 3
        shift = -a / 3.0
        # one real root (delta > 0): Cardano without cancellation
        s = -q / 2.0
        u = np.cbrt(s + np.copysign(np.sqrt(np.where(delta > 0, delta, 0.0)), s))
        t_one = np.where(u != 0, u - p / (3.0 * u), 0.0)
        # three real roots (delta <= 0): trigonometric form
        m = 2.0 * np.sqrt(np.where(p < 0, -p / 3.0, 0.0))
        # cos(3 angle) = (3 q / (2 p)) sqrt(-3 / p) = 3 q / (p m)
        arg = np.where(m > 0, np.clip(3.0 * q / (p * m), -1.0, 1.0), 0.0)
        ang = np.arccos(arg) / 3.0
        t0 = m * np.cos(ang)
        t1 = m * np.cos(ang - 2.0 * np.pi / 3.0)
        t2 = m * np.cos(ang - 4.0 * np.pi / 3.0)
        one = delta > 0
        roots = [
            np.where(one, t_one, t0) + shift,
            np.where(one, np.nan, t1 + shift),
            np.where(one, np.nan, t2 + shift),
        ]
        polished = []
        for r in roots:
            for _ in range(2):
                f = ((r + a) * r + b) * r + c
                df = (3.0 * r + 2.0 * a) * r + b
                step = np.where(df != 0, f / df, 0.0)
                cand = r - step
                fc = ((cand + a) * cand + b) * cand + c
                r = np.where(np.abs(fc) <= np.abs(f), cand, r)
            polished.append(r)
    return polished[0], polished[1], polished[2]


def smallest_positive_root_cubic(c0: Array, c1: Array, c2: Array, c3: Array) -> Array:
    """Smallest s > 0 where c0 + c1 s + c2 s^2 + c3 s^3 changes sign; inf if none.

    Solved for v = 1/s: v^3 + (c1/c0) v^2 + (c2/c0) v + c3/c0 = 0 (monic because
    c0 = det W_n != 0 at every non-singular point); s = 1 / (largest positive v). Where
    c3 is exactly 0 (a contact without friction takes its column out of beta's cubic
    term) the polynomial is a quadratic: v = 0 is then a root of the cubic in v, which
    the cubic's formula finds only to about sqrt(rounding), so the quadratic's formula
    is used instead.
    """
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        r = _real_cubic_roots(c1 / c0, c2 / c0, c3 / c0)
        v = np.zeros_like(c0)
        for x in r:
            v = np.where(x > v, x, v)  # NaN compares False
        cubic = np.where(v > 0, 1.0 / v, np.inf)
    if not np.any(c3 == 0):
        return cubic
    return np.where(c3 == 0, smallest_positive_root_quadratic(c0, c1, c2), cubic)


def mu_max_of(poly: FrictionPolynomials, rolling: Array) -> Array:
    """mu_max from the polynomials: the first sign change of beta or of any alpha_i;
    0 where a contact rolls or beta(0) or some alpha_i(0) is exactly 0."""
    b0, b1, b2, b3 = poly.beta
    a0, a1, a2 = poly.alpha
    mm = smallest_positive_root_cubic(b0, b1, b2, b3)
    for i in range(a0.shape[-1]):
        mm = np.minimum(mm, smallest_positive_root_quadratic(a0[..., i], a1[..., i], a2[..., i]))
    with np.errstate(invalid="ignore"):
        degenerate = (b0 == 0) | np.any(a0 == 0, axis=-1)
    return np.where(rolling | degenerate, 0.0, mm)


def forces_at(
    poly: FrictionPolynomials, cn0: Array, sign_xi: Array, friction: Friction
) -> tuple[Array, Array]:
    """Normal and tangential contact forces at ``friction`` in the all-sliding mode of the
    pattern ``sign_xi``: c_n (the frictionless ``cn0`` when there is no friction) and
    c_t = -mu_i sign(xi_i) c_n,i."""
    s = friction.scale
    cn = cn0 if s == 0.0 else poly.normal_forces(s)
    with np.errstate(invalid="ignore"):  # forces are inf exactly on a pole of beta
        ct = -(s * friction.ratio) * sign_xi * cn
    return cn, ct
