"""How much arithmetic one grid point costs, and how fast the machine does that arithmetic.

``count``: an instrumented count of the floating-point operations of the compiled kernel.
The kernel's own Python source (``NUMBA_DISABLE_JIT=1``) runs over a grid of the default
scene on numbers that count every operation done on them (+ - * /, sqrt, each libm
function, comparisons), so the count follows the branches each point really takes.

``unit_costs``: the time this machine takes, in compiled code, for one independent
add/multiply, divide, square root and call of each libm function the kernel uses
(throughput: many independent operations in flight, as in the kernel).

The arithmetic cost of a point is the sum over operation kinds of count x unit cost; the
kernel's measured time per point divided by it says how close the kernel is to the
arithmetic itself. Run as ``python bench/flops.py count|units`` (a separate process,
since the count needs numba's JIT switched off); prints JSON.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
import types
from collections import Counter
from typing import Any

import numpy as np

#: Operation kinds in the cost model (add, sub and mul share one unit cost).
KINDS = ("addmul", "div", "sqrt", "cos", "sin", "acos", "asin", "atan2", "cbrt")

_COUNT: Counter[str] = Counter()


class F:
    """A float that counts the operations done on it."""

    __slots__ = ("v",)

    def __init__(self, v: Any) -> None:
        self.v = v.v if isinstance(v, F) else float(v)

    def __float__(self) -> float:
        return self.v

    def __index__(self) -> int:  # pragma: no cover - never used as an index
        raise TypeError

    @staticmethod
    def _val(o: Any) -> float:
        return o.v if isinstance(o, F) else float(o)

    def _op(self, o: Any, kind: str, fn: Any) -> F:
        _COUNT[kind] += 1
        return F(fn(self.v, self._val(o)))

    def __add__(self, o: Any) -> F:
        return self._op(o, "addmul", lambda a, b: a + b)

    def __radd__(self, o: Any) -> F:
        return self._op(o, "addmul", lambda a, b: b + a)

    def __sub__(self, o: Any) -> F:
        return self._op(o, "addmul", lambda a, b: a - b)

    def __rsub__(self, o: Any) -> F:
        return self._op(o, "addmul", lambda a, b: b - a)

    def __mul__(self, o: Any) -> F:
        return self._op(o, "addmul", lambda a, b: a * b)

    def __rmul__(self, o: Any) -> F:
        return self._op(o, "addmul", lambda a, b: b * a)

    def __truediv__(self, o: Any) -> F:
        return self._op(o, "div", lambda a, b: a / b if b != 0 else math.copysign(math.inf, a))

    def __rtruediv__(self, o: Any) -> F:
        return self._op(o, "div", lambda a, b: b / a if a != 0 else math.copysign(math.inf, b))

    def __neg__(self) -> F:
        _COUNT["neg"] += 1
        return F(-self.v)

    def __abs__(self) -> F:
        _COUNT["abs"] += 1
        return F(abs(self.v))

    def _cmp(self, o: Any, fn: Any) -> bool:
        _COUNT["cmp"] += 1
        return bool(fn(self.v, self._val(o)))

    def __lt__(self, o: Any) -> bool:
        return self._cmp(o, lambda a, b: a < b)

    def __le__(self, o: Any) -> bool:
        return self._cmp(o, lambda a, b: a <= b)

    def __gt__(self, o: Any) -> bool:
        return self._cmp(o, lambda a, b: a > b)

    def __ge__(self, o: Any) -> bool:
        return self._cmp(o, lambda a, b: a >= b)

    def __eq__(self, o: object) -> bool:
        return self._cmp(o, lambda a, b: a == b)

    def __ne__(self, o: object) -> bool:
        return self._cmp(o, lambda a, b: a != b)

    __hash__ = None  # type: ignore[assignment]


def _fn(kind: str, f: Any) -> Any:
    def g(*args: Any) -> F:
        _COUNT[kind] += 1
        try:
            return F(f(*(F._val(a) for a in args)))
        except (ValueError, OverflowError):
            return F(math.nan)

    return g


def _math_shim() -> types.SimpleNamespace:
    return types.SimpleNamespace(
        pi=math.pi,
        inf=math.inf,
        nan=math.nan,
        sqrt=_fn("sqrt", lambda x: math.sqrt(x) if x >= 0 else math.nan),
        cos=_fn("cos", math.cos),
        sin=_fn("sin", math.sin),
        acos=_fn("acos", math.acos),
        asin=_fn("asin", math.asin),
        atan2=_fn("atan2", math.atan2),
        copysign=lambda a, b: F(math.copysign(F._val(a), F._val(b))),
        pow=_fn("pow", math.pow),
    )


def _np_shim() -> types.SimpleNamespace:
    return types.SimpleNamespace(
        empty=lambda n: np.empty(n, dtype=object),
        cbrt=_fn("cbrt", lambda x: math.copysign(abs(x) ** (1.0 / 3.0), x)),
    )


def count(grid: int = 48, mu: float = 0.3) -> dict[str, Any]:
    """Instrumented operation counts per grid point (both sheets) on the default scene."""
    os.environ["NUMBA_DISABLE_JIT"] = "1"
    from dexplan.engine import _kernel
    from dexplan.mechanics import DEFAULT_TOLERANCES, as_friction, unit_joint_velocity
    from dexplan.model import default_scene

    scene = default_scene()
    a = scene.window
    t1 = np.radians(np.linspace(a.theta1[0], a.theta1[1], grid))
    t2 = np.radians(np.linspace(a.theta2[0], a.theta2[1], grid))
    w = unit_joint_velocity(scene, None)
    packed = _kernel.pack_scene(scene, friction=as_friction(mu, 3), tol=DEFAULT_TOLERANCES)

    def obj(x: np.ndarray) -> np.ndarray:
        out = np.empty(x.shape, dtype=object)
        out.flat[:] = [F(v) if isinstance(v, float | np.floating) else v for v in x.flat]
        return out

    sc = _kernel.PackedScene(
        obj(packed.contact), packed.contact_joint, obj(packed.joint), obj(packed.params)
    )
    _kernel.math = _math_shim()  # type: ignore[attr-defined]
    _kernel.np = _np_shim()  # type: ignore[attr-defined]
    args = (obj(np.cos(t1)), obj(np.sin(t1)), obj(np.cos(t2)), obj(np.sin(t2)))
    n = grid * grid
    outs = [
        np.empty((2, n, *s), dtype=object)
        for s in ((), (3,), (), (3,), (3,), (3,), (3,), (), (), (2,))
    ]
    _COUNT.clear()
    _kernel.map_chunk(0, n, grid, *args, obj(w), sc, tuple(outs))
    total = dict(_COUNT)
    # the trigonometry of the grid axes is done once per row / column, outside the kernel
    per_point = {k: v / n for k, v in sorted(total.items())}
    solvable = float(np.mean([not math.isnan(float(v)) for v in outs[2][0]]))
    return {"grid": grid, "mu": mu, "solvable_fraction": solvable, "per_point": per_point}


def unit_costs(n: int = 4096, reps: int = 400, repeats: int = 7) -> dict[str, float]:
    """Nanoseconds per operation of each kind in compiled code on one core, operands in L1.

    Independent operations (throughput). With numba's default settings the add/multiply,
    divide and square-root loops are vectorised (SIMD: the most the hardware does); run
    with ``NUMBA_LOOP_VECTORIZE=0 NUMBA_SLP_VECTORIZE=0`` for the scalar rates, which is
    what straight-line per-point code like the kernel's can reach. The libm functions are
    scalar calls either way, as in the kernel (numba calls the C library's cos, sin, acos,
    asin, atan2 and cbrt).
    """
    import numba

    rng = np.random.default_rng(0)
    x = rng.uniform(0.05, 0.95, n)
    y = rng.uniform(0.05, 0.95, n)
    out = np.empty(n)

    @numba.njit(error_model="numpy")
    def addmul(x: Any, y: Any, out: Any, reps: int) -> None:  # 24 independent flops / element
        for _ in range(reps):
            for i in range(x.size):
                a = x[i]
                b = y[i]
                c = a * b + (a - b)
                d = a * a - b * b
                e = (a + 1.5) * (b + 2.5)
                f = c * d + e * a
                g = (c - d) * (e + f)
                h = (f * g + c) * (d - e)
                out[i] = (g + h) * (a + b)

    @numba.njit(error_model="numpy")
    def div(x: Any, y: Any, out: Any, reps: int) -> None:
        for _ in range(reps):
            for i in range(x.size):
                out[i] = x[i] / y[i]

    @numba.njit(error_model="numpy")
    def sqrt(x: Any, y: Any, out: Any, reps: int) -> None:
        for _ in range(reps):
            for i in range(x.size):
                out[i] = math.sqrt(x[i])

    @numba.njit(error_model="numpy")
    def copy(x: Any, y: Any, out: Any, reps: int) -> None:
        for _ in range(reps):
            for i in range(x.size):
                out[i] = x[i] + y[i]

    def libm(fn: Any) -> Any:
        @numba.njit(error_model="numpy")
        def g(x: Any, y: Any, out: Any, reps: int) -> None:
            for _ in range(reps):
                for i in range(x.size):
                    out[i] = fn(x[i], y[i])

        return g

    calls = {
        "cos": libm(numba.njit(lambda a, b: math.cos(a * 6.0))),
        "sin": libm(numba.njit(lambda a, b: math.sin(a * 6.0))),
        "acos": libm(numba.njit(lambda a, b: math.acos(a - b))),
        "asin": libm(numba.njit(lambda a, b: math.asin(a - b))),
        "atan2": libm(numba.njit(lambda a, b: math.atan2(a - 0.5, b - 0.5))),
        "cbrt": libm(numba.njit(lambda a, b: np.cbrt(a - b))),
    }

    def t(f: Any) -> float:
        f(x, y, out, 1)
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            f(x, y, out, reps)
            ts.append(time.perf_counter() - t0)
        return float(np.median(ts)) / (n * reps) * 1e9

    base = t(copy)  # two loads, an add, a store, the loop
    res = {"addmul": t(addmul) / 24.0, "loop": base}
    res["div"] = max(t(div) - base, 0.0) + res["addmul"]
    res["sqrt"] = max(t(sqrt) - base, 0.0) + res["addmul"]
    for k, f in calls.items():
        res[k] = max(t(f) - base, 0.0) + res["addmul"]
    return res


def arithmetic_cost_ns(per_point: dict[str, float], units: dict[str, float]) -> dict[str, Any]:
    """Predicted nanoseconds per point: count x unit cost, summed over kinds."""
    parts = {k: per_point.get(k, 0.0) * units[k] for k in KINDS}
    flops = sum(per_point.get(k, 0.0) for k in ("addmul", "div", "sqrt"))
    libm_calls = sum(per_point.get(k, 0.0) for k in KINDS[3:])
    return {
        "flops_per_point": flops,
        "libm_calls_per_point": libm_calls,
        "ns_by_kind": parts,
        "ns_per_point": sum(parts.values()),
    }


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "count"
    print(json.dumps(count() if what == "count" else unit_costs()))
