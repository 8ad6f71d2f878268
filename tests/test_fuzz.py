"""Fuzzing the scene reader and the analysis behind it (issue 11).

Every input, whatever it is, either loads or raises a :class:`~dexplan.errors.SceneError`
(a ``ValueError``) whose one-line message names a key of the input; nothing else escapes.
A scene that loads is analysed at a few joint angles on both sheets, which raises nothing
but a :class:`~dexplan.errors.DexplanError` and warns nothing (no RuntimeWarning).

Inputs: arbitrary TOML documents (written by a tiny local writer, so no test dependency),
byte-level edits of the default scene file, and mutations of valid scenes (wrong types,
NaN and infinities, huge and tiny numbers, huge integers, NumPy scalars, missing and
extra keys, lists of the wrong length, collinear and repeated vertices, scaled sections).

``FUZZ_EXAMPLES`` (default 200, a few seconds) is the number of inputs per test;
``make fuzz`` runs 20000. The number of inputs tried is printed at the end of the module.
"""

from __future__ import annotations

import copy
import datetime
import math
import os
import re
import time
import tomllib
import warnings
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dexplan.errors import DexplanError, SceneError
from dexplan.mechanics import SHEETS, analyse, why_invalid
from dexplan.model import (
    DEFAULT_SCENE_TOML,
    Scene,
    describe_scene,
    scene_from_dict,
    scene_from_toml,
    scene_to_toml,
)
from dexplan.model.toml import _key_text
from strategies import scene_dicts

#: Inputs per test (``make fuzz``: 20000).
FUZZ_EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "200"))

FUZZ = settings(
    max_examples=FUZZ_EXAMPLES,
    deadline=None,
    suppress_health_check=list(HealthCheck),
)

EXAMPLES_DIR = Path(__file__).resolve().parents[1] / "examples"

#: What happened to the inputs: tried, loaded, refused.
STATS: Counter[str] = Counter()


@pytest.fixture(scope="module", autouse=True)
def _report(request: pytest.FixtureRequest) -> Iterator[None]:
    """Print how many inputs were tried (on the terminal, past pytest's capture)."""
    start = time.perf_counter()
    yield
    elapsed = time.perf_counter() - start
    line = (
        f"fuzz: {STATS['tried']} inputs tried ({STATS['loaded']} loaded and analysed, "
        f"{STATS['refused']} refused with a SceneError) in {elapsed:.1f} s, "
        f"FUZZ_EXAMPLES={FUZZ_EXAMPLES}"
    )
    reporter = request.config.pluginmanager.getplugin("terminalreporter")
    capture = request.config.pluginmanager.getplugin("capturemanager")
    if reporter is not None and capture is not None:  # None in xdist workers
        with capture.global_and_fixture_disabled():
            reporter.write_line("")
            reporter.write_line(line)


# ----------------------------------------------------------------------------
# a tiny TOML writer (everything inline: tables as inline tables)
# ----------------------------------------------------------------------------


def _toml_string(s: str) -> str:
    out = []
    for c in s:
        if c in '"\\':
            out.append("\\" + c)
        elif c.isprintable() and c != "\x7f":
            out.append(c)
        else:
            out.append(f"\\U{ord(c):08x}")
    return '"' + "".join(out) + '"'


def toml_value(v: Any) -> str:
    """``v`` as a TOML value (inline tables and arrays)."""
    if isinstance(v, bool | np.bool_):
        return "true" if v else "false"
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        f = float(v)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return repr(f)
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, datetime.datetime | datetime.date | datetime.time):
        return v.isoformat()
    if isinstance(v, list | tuple):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return (
            "{" + ", ".join(f"{_toml_string(str(k))} = {toml_value(x)}" for k, x in v.items()) + "}"
        )
    raise TypeError(f"no TOML for {type(v).__name__}")


def toml_document(d: dict[str, Any]) -> str:
    """A TOML document whose parse is ``d`` (string keys)."""
    return "".join(f"{_toml_string(str(k))} = {toml_value(v)}\n" for k, v in d.items())


def test_the_writer_round_trips() -> None:
    d = {
        "a": [1, -2.5, float("inf"), 'x\ny"\\', True, {"b": []}],
        "": {"c.d": datetime.date(2000, 1, 2)},
        "n": float("nan"),
    }
    back = tomllib.loads(toml_document(d))
    assert math.isnan(back.pop("n"))
    d.pop("n")
    assert back == d
    assert tomllib.loads(toml_document(tomllib.loads(DEFAULT_SCENE_TOML))) == tomllib.loads(
        DEFAULT_SCENE_TOML
    )


# ----------------------------------------------------------------------------
# the checks
# ----------------------------------------------------------------------------

_KEY = re.compile(r"scene key '(.*?)': ")
_SEGMENT = re.compile(r"\[(\d+)\]|\.?([^.\[\]]+)")


def _resolves(data: Any, key: str, *, last_may_be_absent: bool) -> bool:
    """Whether ``key`` (``object.vertices[2][0]``) is a path into ``data``."""
    if key == "<top>":
        return True
    node = data
    segments = list(_SEGMENT.finditer(key))
    if "".join(m.group(0) for m in segments) != key:
        return False
    for n, m in enumerate(segments):
        last = n == len(segments) - 1
        if m.group(1) is not None:
            i = int(m.group(1))
            if not isinstance(node, list | tuple) or i >= len(node):
                return last and last_may_be_absent
            node = node[i]
        else:
            name = m.group(2)
            if not isinstance(node, dict) or name not in node:
                return last and last_may_be_absent
            node = node[name]
    return True


def check_refusal(exc: SceneError, data: Any | None, source: str | None) -> None:
    """A refusal's message: one line, prefixed by the source, naming a key of ``data``."""
    msg = str(exc)
    assert isinstance(exc, ValueError)
    assert "\n" not in msg, msg
    assert "np." not in msg, msg
    if source is not None:
        assert msg.startswith(f"{source}: "), msg
    if "not valid TOML" in msg:
        return
    m = _KEY.search(msg)
    assert m is not None, f"no key named: {msg}"
    if data is None:
        return
    key = m.group(1)
    if "unknown key" in msg:
        # a table's path, then a key of that table (which may hold '.', '[', ...)
        assert any(_unknown_key_of(data, key, i) for i in range(len(key) + 1)), msg
    else:
        assert _resolves(data, key, last_may_be_absent="missing" in msg), msg


def _unknown_key_of(data: Any, key: str, i: int) -> bool:
    """Whether ``key`` is a table path ``key[:i]`` (empty: the top), then '.', then one of
    that table's keys as messages print them."""
    table, name = key[:i], key[i:]
    if table:
        if not name.startswith("."):
            return False
        name = name[1:]
        if not _resolves(data, table, last_may_be_absent=False):
            return False
        node = data
        for seg in _SEGMENT.finditer(table):
            node = node[int(seg.group(1))] if seg.group(1) is not None else node[seg.group(2)]
    else:
        node = data
    return isinstance(node, dict) and any(_key_text(k) == name for k in node)


def check_analysis(scene: Scene, extra_theta: list[float]) -> None:
    """A loaded scene: analysis on both sheets at a small torus grid, the window's centre
    and a few given angles (radians), with and without friction; described and written
    back. Nothing but a DexplanError, no RuntimeWarning."""
    w = scene.window
    centre = np.radians([(w.theta1[0] + w.theta1[1]) / 2, (w.theta2[0] + w.theta2[1]) / 2])
    a = np.linspace(-math.pi, math.pi, 5, endpoint=False) + 0.1
    grid = np.stack(np.meshgrid(a, a, indexing="ij"), -1).reshape(-1, 2)
    extra = np.array(extra_theta, dtype=np.float64).reshape(-1, 2)
    th = np.concatenate([centre[None, :], grid, extra])
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        try:
            for sheet in SHEETS:
                for mu in (0.0, 0.4, [0.1, 0.5, 0.0]):
                    r = analyse(scene, th, sheet=sheet, mu=mu)
                    assert r.label.shape == (th.shape[0],)
                    assert set(np.unique(r.label)) <= {1, 2, 3, 4}
                    ok = r.solvable
                    assert np.all(np.isfinite(r.pose[ok]))
                    assert np.all(r.mu_max[ok] >= 0)
                why_invalid(scene, np.degrees(centre), sheet=sheet)
            describe_scene(scene)
            again = scene_from_toml(scene_to_toml(scene))
            assert again.length_scale == scene.length_scale
        except DexplanError:
            pass


def load_and_check(data: Any, extra_theta: list[float], *, via_text: bool) -> None:
    """Load ``data`` (a dict, or through the TOML writer), then analyse or check the refusal."""
    STATS["tried"] += 1
    try:
        if via_text:
            scene = scene_from_toml(toml_document(data), source="fuzz.toml")
        else:
            scene = scene_from_dict(data, source="fuzz.toml")
    except SceneError as exc:
        STATS["refused"] += 1
        check_refusal(exc, data, "fuzz.toml")
        return
    STATS["loaded"] += 1
    check_analysis(scene, extra_theta)


# ----------------------------------------------------------------------------
# strategies
# ----------------------------------------------------------------------------

SECTION_KEYS = {
    "object": ["vertices", "mass", "center_of_mass", "external_wrench"],
    "palm": ["from", "to", "side"],
    "fingers": ["name", "joint", "length", "side", "link_mass", "link_center"],
    "contacts": ["vertex", "link", "type"],
    "gravity": ["magnitude", "direction"],
    "analysis": ["theta1", "theta2", "grid", "nominal_joint_velocity"],
}
TOP_KEYS = ["name", *SECTION_KEYS]
ALL_KEYS = sorted({k for ks in SECTION_KEYS.values() for k in ks} | set(TOP_KEYS))

#: Keys: the scene's own names (so the reader gets past the top level), near misses and
#: random text without the path characters . [ ] '
keys = st.one_of(
    st.sampled_from(ALL_KEYS),
    st.sampled_from(["Mass", "vertex ", "colour", "", "palm.from", "type"]),
    st.text(st.characters(blacklist_characters=".[]'", blacklist_categories=["Cs"]), max_size=8),
)

NASTY_NUMBERS = [
    math.nan,
    math.inf,
    -math.inf,
    0.0,
    -0.0,
    1.0,
    -1.0,
    5e-324,
    -5e-324,
    2.2250738585072014e-308,
    1e-300,
    1e-160,
    1e-12,
    1e-10,
    1e-9,
    1e-6,
    1e6,
    1e9,
    1e10,
    1e18,
    1e160,
    1e300,
    1.7976931348623157e308,
    -1.7976931348623157e308,
    0,
    1,
    2,
    3,
    5,
    -1,
    2**53 + 1,
    2**63,
    -(2**63),
    10**400,
    -(10**400),
]

scalars = st.one_of(
    st.sampled_from(NASTY_NUMBERS),
    st.floats(),
    st.floats(-10.0, 10.0),
    st.integers(),
    st.booleans(),
    st.sampled_from(["", "palm", "finger1", "finger2", "left", "right", "vertex-on-link", "x"]),
    st.text(max_size=6),
    st.datetimes(timezones=st.just(datetime.UTC)),
    st.dates(),
)

toml_values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=6),
        st.dictionaries(keys, inner, max_size=5),
    ),
    max_leaves=20,
)


@st.composite
def toml_documents(draw: st.DrawFn) -> dict[str, Any]:
    """Arbitrary TOML documents over the scene's vocabulary: top-level keys mostly the
    scene's, sections as tables (or anything), tables of the section's keys."""
    doc: dict[str, Any] = {}
    for top in draw(st.lists(st.one_of(st.sampled_from(TOP_KEYS), keys), max_size=8)):
        if top in SECTION_KEYS and draw(st.booleans()):
            names = st.one_of(st.sampled_from(SECTION_KEYS[top]), keys)
            table = draw(st.dictionaries(names, toml_values, max_size=7))
            if top in ("fingers", "contacts") and draw(st.booleans()):
                doc[top] = [table, *draw(st.lists(st.dictionaries(names, toml_values), max_size=3))]
            else:
                doc[top] = table
        else:
            doc[top] = draw(toml_values)
    return doc


def _base_scenes() -> list[dict[str, Any]]:
    bases = [tomllib.loads(DEFAULT_SCENE_TOML)]
    bases += [tomllib.loads(p.read_text("utf-8")) for p in sorted(EXAMPLES_DIR.glob("*.toml"))]
    return bases


BASES = _base_scenes()


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path into a nested dict/list (containers included, the root excluded)."""
    out = []
    items = (
        node.items()
        if isinstance(node, dict)
        else enumerate(node)
        if isinstance(node, list)
        else ()
    )
    for k, v in items:
        out.append((*prefix, k))
        out.extend(_paths(v, (*prefix, k)))
    return out


def _parent(data: Any, path: tuple[Any, ...]) -> Any:
    node = data
    for k in path[:-1]:
        node = node[k]
    return node


def _numbers_under(node: Any) -> Iterator[tuple[Any, Any]]:
    """(container, index) of every number under ``node``."""
    items = (
        node.items()
        if isinstance(node, dict)
        else enumerate(node)
        if isinstance(node, list)
        else ()
    )
    for k, v in list(items):
        if isinstance(v, int | float) and not isinstance(v, bool):
            yield node, k
        else:
            yield from _numbers_under(v)


def _scale(container: Any, k: Any, factor: float) -> None:
    try:
        container[k] = container[k] * factor
    except OverflowError:  # a huge integer times a float
        container[k] = math.copysign(math.inf, factor) if container[k] > 0 else -math.inf


FACTORS = [
    *(0.0, -1.0, 1e-300, 1e-160, 1e-12, 1e-9, 1e-7, 1e-6, 1e-3, 0.5),
    *(2.0, 1e3, 1e6, 1e7, 1e9, 1e12, 1e160, 1e300),
]


@st.composite
def mutated_scenes(draw: st.DrawFn) -> tuple[dict[str, Any], bool]:
    """A valid scene dict with one to four mutations; and whether NumPy scalars went in
    (then only the dict route is taken)."""
    if draw(st.booleans()):
        data = copy.deepcopy(draw(st.sampled_from(BASES)))
    else:
        data = draw(scene_dicts())
    numpy_in = False
    for _ in range(draw(st.sampled_from([1, 1, 1, 2, 4]))):
        paths = _paths(data)
        kind = draw(
            st.sampled_from(
                [
                    "replace",
                    "replace",
                    "delete",
                    "insert",
                    "scale",
                    "scale_section",
                    "numpy",
                    "wrap",
                    "vertex",
                    "resize",
                ]
            )
        )
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent, key = _parent(data, path), path[-1]
        value = parent[key]
        if kind == "replace":
            parent[key] = draw(toml_values)
        elif kind == "delete":
            del parent[key]
        elif kind == "insert":
            if isinstance(value, dict):
                value[draw(keys)] = draw(toml_values)
            elif isinstance(value, list):
                value.insert(draw(st.integers(0, len(value))), draw(toml_values))
            else:
                parent[key] = [value, draw(toml_values)]
        elif kind == "scale":
            factor = draw(st.sampled_from(FACTORS))
            if isinstance(value, int | float) and not isinstance(value, bool):
                _scale(parent, key, factor)
            for container, k in list(_numbers_under(value))[:1]:
                _scale(container, k, factor)
        elif kind == "scale_section":
            section = draw(st.sampled_from(["object", "palm", "fingers", "gravity", None]))
            node = data if section is None else data.get(section, {})
            factor = draw(st.sampled_from(FACTORS))
            for container, k in list(_numbers_under(node)):
                _scale(container, k, factor)
        elif kind == "numpy":
            if isinstance(value, float):
                kind32 = abs(value) < 3e38 or not math.isfinite(value)
                to = draw(st.sampled_from([np.float64, np.float32] if kind32 else [np.float64]))
                parent[key] = to(value)
                numpy_in = True
            elif isinstance(value, int) and not isinstance(value, bool) and abs(value) < 2**62:
                parent[key] = np.int64(value)
                numpy_in = True
            elif isinstance(value, bool):
                parent[key] = np.bool_(value)
                numpy_in = True
        elif kind == "wrap":
            parent[key] = draw(st.sampled_from([[value], {"value": value}, str(value), None]))
            if parent[key] is None:
                parent[key] = []
        elif kind == "vertex":
            obj = data.get("object")
            verts = obj.get("vertices") if isinstance(obj, dict) else None
            if (
                isinstance(verts, list)
                and len(verts) >= 3
                and all(
                    isinstance(p, list) and len(p) == 2 and all(type(x) in (int, float) for x in p)
                    for p in verts
                )
            ):
                i = draw(st.integers(0, len(verts) - 1))
                a, b = verts[i - 1], verts[(i + 1) % len(verts)]
                how = draw(st.sampled_from(["midpoint", "repeat", "nudge", "collapse"]))
                if how == "midpoint":  # exactly (or nearly) collinear with its neighbours
                    verts[i] = [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2]
                elif how == "repeat":
                    verts[i] = list(a)
                elif how == "nudge":
                    eps = draw(st.sampled_from([1e-300, 1e-16, 1e-12, 1e-9]))
                    verts[i] = [verts[i][0] + eps, verts[i][1] - eps]
                else:  # every vertex on one line
                    for j in range(len(verts)):
                        verts[j] = [float(j), 2.0 * j]
        elif kind == "resize" and isinstance(value, list) and value:
            drop: bool = draw(st.booleans())
            if drop:
                value.pop(draw(st.integers(0, len(value) - 1)))
            else:
                value.append(copy.deepcopy(value[-1]))
    return data, numpy_in


@st.composite
def edited_texts(draw: st.DrawFn) -> str:
    """The default scene file with a few character-level edits."""
    text = DEFAULT_SCENE_TOML
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(text)))
        j = min(len(text), i + draw(st.integers(0, 12)))
        insert = draw(
            st.one_of(
                st.text(max_size=6),
                st.sampled_from(
                    ["[", "]", "{", "}", "=", '"', "\n", "#", "1e999", "nan", ",", "-"]
                ),
            )
        )
        text = text[:i] + insert + text[j:]
    return text


angles = st.lists(
    st.one_of(st.floats(-10.0, 10.0), st.sampled_from([0.0, math.pi, -math.pi, 1e6, -1e-300])),
    min_size=2,
    max_size=6,
).filter(lambda v: len(v) % 2 == 0)


# ----------------------------------------------------------------------------
# the fuzz tests
# ----------------------------------------------------------------------------


@FUZZ
@given(doc=toml_documents(), theta=angles)
def test_fuzz_arbitrary_toml_documents(doc: dict[str, Any], theta: list[float]) -> None:
    load_and_check(doc, theta, via_text=True)


@FUZZ
@given(doc=toml_documents())
def test_fuzz_arbitrary_dicts(doc: dict[str, Any]) -> None:
    load_and_check(doc, [], via_text=False)


@FUZZ
@given(case=mutated_scenes(), theta=angles)
def test_fuzz_mutated_scenes(case: tuple[dict[str, Any], bool], theta: list[float]) -> None:
    data, numpy_in = case
    load_and_check(data, theta, via_text=False)
    if not numpy_in:
        load_and_check(data, theta, via_text=True)


@FUZZ
@given(text=edited_texts())
def test_fuzz_edited_scene_files(text: str) -> None:
    STATS["tried"] += 1
    try:
        scene = scene_from_toml(text, source="edited.toml")
    except SceneError as exc:
        STATS["refused"] += 1
        try:
            data = tomllib.loads(text)
        except (tomllib.TOMLDecodeError, RecursionError):
            data = None
        check_refusal(exc, data, "edited.toml")
        return
    STATS["loaded"] += 1
    check_analysis(scene, [0.3, 2.0])
