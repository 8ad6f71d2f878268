"""Sweep specs: a TOML file naming a base scene, the measures' settings and ``[vary]``.

A spec::

    scene = "default"          # or a scene file, relative to the spec file
    grid = 101                 # points per axis of every design's maps (default 101)
    start = [105.0, 75.0]      # optional, degrees: with goal, the plan measures
    goal = [130.0, 110.0]
    formations = false         # true: count the formations with valid cells (cell_atlas)
    mode = "product"           # or "zip": the i-th values of every key together

    [vary]
    "fingers.0.length" = {from = 5.0, to = 7.0, num = 5}   # scalars: evenly spaced
    "palm.to" = [[2.0, 0.0], [2.2, 0.0], [2.4, 0.0]]       # anything: the list of values

A key is dotted: table names, array-of-table and list indices (0-based), as in the scene
file (``fingers.1.joint``, ``object.vertices.2``, ``analysis.grid``). It must exist in the
base scene (a key with a default, such as ``object.center_of_mass``, may be set when its
table exists). Every bad entry is refused with a :class:`SweepError` naming the key.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dexplan.errors import DexplanError
from dexplan.model import DEFAULT_SCENE_TOML, scene_from_dict, scene_to_dict

__all__ = [
    "DEFAULT_GRID",
    "MAX_DESIGNS",
    "SPEC_KEYS",
    "SweepError",
    "SweepSpec",
    "load_spec",
    "parse_spec",
    "resolve_key",
]

#: The top-level keys of a spec.
SPEC_KEYS = frozenset({"scene", "grid", "start", "goal", "formations", "mode", "vary"})
#: Grid points per axis when the spec gives none.
DEFAULT_GRID = 101
#: The most designs one spec may make (a typo in ``num`` should not make a billion).
MAX_DESIGNS = 1_000_000
#: ``{from, to, num}`` keys.
_RANGE_KEYS = frozenset({"from", "to", "num"})


class SweepError(DexplanError, ValueError):
    """A sweep spec or a sweep folder is unusable; the message names the key or file."""


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, checked sweep spec.

    Attributes
    ----------
    source : str
        Where it came from (the spec file, or ``"<spec>"``).
    scene_ref : str
        ``"default"`` or the base scene file as written in the spec.
    base : dict
        The base scene's TOML data (as parsed, defaults not filled in).
    grid : int
    start, goal : (float, float) or None
        Degrees; both or neither.
    formations : bool
    mode : {"product", "zip"}
    vary : tuple of (key, tuple of values)
        In the spec's order; each value plain TOML data (float, int, str, bool, lists).
    """

    source: str
    scene_ref: str
    base: dict[str, Any]
    grid: int
    start: tuple[float, float] | None
    goal: tuple[float, float] | None
    formations: bool
    mode: str
    vary: tuple[tuple[str, tuple[Any, ...]], ...]

    @property
    def keys(self) -> list[str]:
        """The varied keys, in order."""
        return [k for k, _ in self.vary]

    @property
    def n_designs(self) -> int:
        """How many designs the spec makes."""
        if not self.vary:
            return 1
        if self.mode == "zip":
            return len(self.vary[0][1])
        return math.prod(len(v) for _, v in self.vary)

    def canonical(self) -> dict[str, Any]:
        """Everything the results depend on, as plain JSON data (the base scene's data
        itself, not its file name)."""
        return {
            "version": 1,
            "base": self.base,
            "grid": self.grid,
            "start": None if self.start is None else list(self.start),
            "goal": None if self.goal is None else list(self.goal),
            "formations": self.formations,
            "mode": self.mode,
            "vary": [[k, list(v)] for k, v in self.vary],
        }

    @property
    def fingerprint(self) -> str:
        """The sha256 of :meth:`canonical` as sorted, compact JSON."""
        text = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _fail(source: str, key: str, msg: str) -> SweepError:
    return SweepError(f"{source}: {key}: {msg}")


def _shown(v: Any) -> str:
    text = json.dumps(v) if not isinstance(v, float) else repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def resolve_key(data: Mapping[str, Any], key: str) -> tuple[Any, Any, bool]:
    """Where a dotted key points in scene data: ``(container, part, exists)``.

    ``container[part]`` is the value (``part`` an int for a list). ``exists`` is False for
    a key missing from its (existing) table: it may still be one the scene reader knows
    (a default), which the caller checks.

    Raises
    ------
    KeyError
        With the reason, if the path does not lead to a table or list entry.
    """
    parts = key.split(".")
    node: Any = data
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        where = ".".join(parts[:depth]) or "the scene"
        if isinstance(node, Mapping):
            if part not in node:
                if last:
                    return node, part, False
                raise KeyError(f"{where} has no key {part!r}")
            if last:
                return node, part, True
            node = node[part]
        elif isinstance(node, list):
            if not part.isdigit():
                raise KeyError(f"{where} is a list: {part!r} is not an index (0, 1, ...)")
            i = int(part)
            if i >= len(node):
                raise KeyError(f"{where} has {len(node)} entries: index {i} is out of range")
            if last:
                return node, i, True
            node = node[i]
        else:
            raise KeyError(f"{where} is a value, not a table or list")
    raise KeyError("empty key")  # pragma: no cover - split never returns []


def _check_key(source: str, key: str, base: Mapping[str, Any], canon: Mapping[str, Any]) -> Any:
    """The base value of ``key`` (from the file, else the canonical scene's default)."""
    what = f"vary key {key!r}"
    if not key or any(not p for p in key.split(".")):
        raise _fail(source, what, "not a dotted scene key such as 'fingers.0.length'")
    try:
        container, part, exists = resolve_key(base, key)
    except KeyError as exc:
        raise _fail(source, what, f"no such key in the base scene ({exc.args[0]})") from None
    if exists:
        return container[part]
    try:
        c2, p2, exists2 = resolve_key(canon, key)
    except KeyError:
        exists2 = False
    if not exists2:
        raise _fail(source, what, f"no such key in the base scene (no {part!r} there)")
    return c2[p2]


def _values(source: str, key: str, spec: Any, current: Any) -> tuple[Any, ...]:
    what = f"vary.{json.dumps(key)}" if "." in key else f"vary.{key}"
    if isinstance(spec, Mapping):
        extra = set(spec) - _RANGE_KEYS
        missing = _RANGE_KEYS - set(spec)
        if extra or missing:
            bad = sorted(extra) if extra else sorted(missing)
            word = "unknown" if extra else "missing"
            raise _fail(
                source, what, f"{word} key(s) {', '.join(bad)}; a range is {{from, to, num}}"
            )
        if not _is_number(current):
            raise _fail(
                source,
                what,
                f"{{from, to, num}} is for numbers; the base value is {_shown(current)} "
                "(give the list of values)",
            )
        lo, hi, num = spec["from"], spec["to"], spec["num"]
        for name, v in (("from", lo), ("to", hi)):
            if not _is_number(v) or not math.isfinite(v):
                raise _fail(source, f"{what}.{name}", f"must be a finite number, got {_shown(v)}")
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise _fail(source, f"{what}.num", f"must be an integer >= 1, got {_shown(num)}")
        if num > MAX_DESIGNS:
            raise _fail(source, f"{what}.num", f"at most {MAX_DESIGNS}, got {num}")
        if num == 1:
            return (float(lo),)
        if lo == hi:
            raise _fail(source, what, f"from = to = {lo!r} with num = {num}: every value equal")
        step = (float(hi) - float(lo)) / (num - 1)
        vals = [float(lo) + i * step for i in range(num)]
        vals[-1] = float(hi)
        return tuple(vals)
    if not isinstance(spec, list):
        raise _fail(
            source, what, f"must be a list of values or {{from, to, num}}, got {_shown(spec)}"
        )
    if not spec:
        raise _fail(source, what, "the list of values is empty")
    out = []
    for i, v in enumerate(spec):
        if isinstance(v, float) and not math.isfinite(v):
            raise _fail(source, f"{what}[{i}]", f"must be finite, got {v!r}")
        # ints where the scene has floats become floats, so that equal designs hash equal
        out.append(float(v) if _is_number(v) and isinstance(current, float) else v)
    return tuple(out)


def _angles(source: str, key: str, v: Any) -> tuple[float, float]:
    if (
        not isinstance(v, list)
        or len(v) != 2
        or not all(_is_number(x) and math.isfinite(x) for x in v)
    ):
        raise _fail(source, key, f"must be [theta1, theta2] in degrees, got {_shown(v)}")
    return float(v[0]), float(v[1])


def parse_spec(
    data: Mapping[str, Any], *, source: str = "<spec>", base_dir: str | Path | None = None
) -> SweepSpec:
    """Check a parsed spec and read its base scene.

    ``base_dir`` is where a relative ``scene`` path is looked up (the spec file's folder).
    """
    unknown = sorted(set(data) - SPEC_KEYS)
    if unknown:
        import difflib

        near = difflib.get_close_matches(unknown[0], sorted(SPEC_KEYS), n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise _fail(
            source,
            unknown[0],
            f"unknown key{hint}; a spec has {', '.join(sorted(SPEC_KEYS))}",
        )
    scene_ref = data.get("scene", "default")
    if not isinstance(scene_ref, str) or not scene_ref:
        raise _fail(source, "scene", f'must be "default" or a scene file, got {_shown(scene_ref)}')
    if scene_ref == "default":
        text, scene_src = DEFAULT_SCENE_TOML, "<default scene>"
    else:
        p = Path(scene_ref)
        if not p.is_absolute() and base_dir is not None:
            p = Path(base_dir) / p
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as exc:
            raise _fail(
                source, "scene", f"cannot read {str(p)!r} ({exc.strerror or exc})"
            ) from None
        scene_src = str(p)
    try:
        base = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _fail(source, "scene", f"{scene_src} is not valid TOML: {exc}") from None
    try:
        canon = scene_to_dict(scene_from_dict(base, source=scene_src))
    except DexplanError as exc:
        raise _fail(source, "scene", f"the base scene is not valid: {exc}") from None
    grid = data.get("grid", DEFAULT_GRID)
    if isinstance(grid, bool) or not isinstance(grid, int) or not 2 <= grid <= 4096:
        raise _fail(source, "grid", f"must be an integer in [2, 4096], got {_shown(grid)}")
    start = None if "start" not in data else _angles(source, "start", data["start"])
    goal = None if "goal" not in data else _angles(source, "goal", data["goal"])
    if (start is None) != (goal is None):
        raise _fail(
            source, "start" if start is None else "goal", "give both start and goal, or neither"
        )
    formations = data.get("formations", False)
    if not isinstance(formations, bool):
        raise _fail(source, "formations", f"must be true or false, got {_shown(formations)}")
    mode = data.get("mode", "product")
    if mode not in ("product", "zip"):
        raise _fail(source, "mode", f'must be "product" or "zip", got {_shown(mode)}')
    vary_d = data.get("vary", {})
    if not isinstance(vary_d, Mapping):
        raise _fail(source, "vary", "must be a table of dotted scene keys")
    vary: list[tuple[str, tuple[Any, ...]]] = []
    for key, spec in vary_d.items():
        current = _check_key(source, key, base, canon)
        vary.append((key, _values(source, key, spec, current)))
    _check_nested(source, [k for k, _ in vary])
    if mode == "zip" and vary:
        lengths = {k: len(v) for k, v in vary}
        first = vary[0][0]
        for k, n in lengths.items():
            if n != lengths[first]:
                raise _fail(
                    source,
                    f"vary key {k!r}",
                    f'mode = "zip" needs lists of equal length: {n} values here, '
                    f"{lengths[first]} for {first!r}",
                )
    spec_obj = SweepSpec(
        source=source,
        scene_ref=scene_ref,
        base=base,
        grid=int(grid),
        start=start,
        goal=goal,
        formations=formations,
        mode=str(mode),
        vary=tuple(vary),
    )
    if spec_obj.n_designs > MAX_DESIGNS:
        raise _fail(source, "vary", f"{spec_obj.n_designs} designs; at most {MAX_DESIGNS}")
    return spec_obj


def _check_nested(source: str, keys: Sequence[str]) -> None:
    for a in keys:
        for b in keys:
            if a != b and b.startswith(a + "."):
                raise _fail(source, f"vary key {b!r}", f"lies inside vary key {a!r}: vary one")


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a spec file (its ``scene`` relative to the file's folder)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise SweepError(f"{p}: cannot read the sweep spec ({exc.strerror or exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{p}: not valid TOML: {exc}") from None
    return parse_spec(data, source=str(p), base_dir=p.parent)
