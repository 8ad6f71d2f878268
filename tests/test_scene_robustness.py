"""Scene validation at the edges (issue 11): degenerate polygons, extreme numbers, no load,
and messages that print plain numbers. Every refusal is one SceneError line naming the key,
the value and (for a range) the supported range."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dexplan.errors import ConfigurationError, SceneError
from dexplan.mechanics import SHEETS, analyse, check_mu
from dexplan.model import (
    DEFAULT_SCENE_TOML,
    MAX_LENGTH,
    MAX_LENGTH_RATIO,
    MIN_LENGTH,
    default_scene,
    describe_scene,
    load_scene,
    polygon_area,
    polygon_area_centroid,
    scene_from_dict,
    scene_from_toml,
    scene_to_toml,
)
from strategies import scaled_scene


def _data() -> dict[str, Any]:
    return tomllib.loads(DEFAULT_SCENE_TOML)


def _refused(data: Any, *needles: str) -> str:
    """The message of the SceneError ``data`` raises; it is one line holding every needle."""
    with pytest.raises(SceneError) as exc:
        scene_from_dict(data, source="s.toml")
    msg = str(exc.value)
    assert msg.startswith("s.toml: ") and "\n" not in msg, msg
    for needle in needles:
        assert needle in msg, (needle, msg)
    assert "np." not in msg, msg
    return msg


def _scale_vertices(data: dict[str, Any], factor: float) -> dict[str, Any]:
    d = copy.deepcopy(data)
    d["object"]["vertices"] = [[x * factor, y * factor] for x, y in d["object"]["vertices"]]
    return d


# ----------------------------------------------------------------------------
# zero-area polygons
# ----------------------------------------------------------------------------

COLLINEAR = [
    # three collinear vertices, contacts on all three
    ([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], (1, 2, 3)),
    # four collinear vertices (one line, forth and back), contacts on three of them
    ([[0.0, 0.0], [1.0, 0.5], [2.0, 1.0], [3.0, 1.5]], (1, 4, 3)),
    ([[-1.0, -1.0], [1.0, 1.0], [0.5, 0.5], [-0.5, -0.5]], (1, 2, 3)),
]


@pytest.mark.parametrize(("vertices", "contact_vertices"), COLLINEAR)
def test_zero_area_polygon_is_refused(
    vertices: list[list[float]], contact_vertices: tuple[int, int, int], tmp_path: Path
) -> None:
    d = _data()
    d["object"]["vertices"] = vertices
    for c, v in zip(d["contacts"], contact_vertices, strict=True):
        c["vertex"] = v
    _refused(d, "'object.vertices'", "zero area", "collinear", str(vertices[0]))
    # the file route of `scene check`, `point` and `map`
    text = DEFAULT_SCENE_TOML.replace(
        "vertices = [[1.8, 0.4], [0.3, 1.7], [-1.7, 0.6], [-1.1, -0.9], [0.3, -1.3]]",
        f"vertices = {vertices}",
    ).replace("vertex = 5", f"vertex = {contact_vertices[1]}")
    path = tmp_path / "flat.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(SceneError, match=r"object\.vertices.*zero area"):
        load_scene(path)


def test_polygon_area_of_a_segment_is_zero_and_its_centroid_a_value_error() -> None:
    assert polygon_area([[0, 0], [1, 0], [2, 0]]) == 0.0
    assert polygon_area([[0, 0], [2, 0], [2, 1], [0, 1]]) == 2.0
    with pytest.raises(ValueError, match="zero area"):
        polygon_area_centroid([[0, 0], [1, 0], [2, 0]])


# ----------------------------------------------------------------------------
# the supported range of lengths
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("factor", [1e150, 1e160, 1e300])
def test_huge_vertices_are_refused_naming_key_value_and_range(factor: float) -> None:
    d = _scale_vertices(_data(), factor)
    _refused(d, "'object.vertices[0][0]'", repr(1.8 * factor), f"{MAX_LENGTH:g}", "range")


@pytest.mark.parametrize("factor", [1e-160, 1e-12])
def test_tiny_vertices_are_refused_as_too_small_not_self_intersecting(factor: float) -> None:
    msg = _refused(
        _scale_vertices(_data(), factor), "'object.vertices'", f"{MIN_LENGTH:g}", "range"
    )
    assert "self-intersecting" not in msg


def test_object_far_smaller_than_the_hand_is_refused() -> None:
    # every number is within the absolute range, but the object is 1e-7 of the hand
    msg = _refused(_scale_vertices(_data(), 1e-7), "'object.vertices'", "too small")
    assert "length scale 6" in msg, msg


def test_centre_of_mass_far_outside_the_scene_is_refused() -> None:
    d = _data()
    d["object"]["center_of_mass"] = [0.0, 1e8]  # within 1e9, but 1.7e7 times the scene
    _refused(d, "'object.center_of_mass[1]'", "too large", "100000000.0", "[-6e+06, 6e+06]")


@pytest.mark.parametrize(
    ("section", "key", "value", "needles"),
    [
        ("fingers", "length", 1e-10, ["'fingers[0].length'", "1e-10", "[1e-09, 1e+09]"]),
        ("fingers", "length", 2e9, ["'fingers[0].length'", "2000000000.0", "[1e-09, 1e+09]"]),
        ("fingers", "joint", [1e10, 0.0], ["'fingers[0].joint[0]'", "10000000000.0", "1e+09"]),
        ("palm", "from", [-1e10, 0.0], ["'palm.from[0]'", "-10000000000.0"]),
        ("palm", "to", [-2.2, 1e-10], ["'palm.to'", "palm's length", "1e-10"]),
        ("object", "mass", 1e-10, ["'object.mass'", "1e-10", "[1e-09, 1e+09]"]),
        ("object", "mass", 1e10, ["'object.mass'", "10000000000.0", "masses"]),
        ("object", "mass", 10**400, ["'object.mass'", "too large"]),
        ("gravity", "magnitude", 1e10, ["'gravity.magnitude'", "[1e-09, 1e+09]"]),
        (
            "object",
            "external_wrench",
            [2e9, 0.0, 0.0],
            ["'object.external_wrench[0]'", "2000000000.0"],
        ),
        ("object", "external_wrench", [0.0, 0.0, 2e18], ["'object.external_wrench[2]'", "1e+18"]),
    ],
)
def test_numbers_outside_the_supported_range_are_refused(
    section: str, key: str, value: Any, needles: list[str]
) -> None:
    d = _data()
    table = d[section][0] if section == "fingers" else d[section]
    table[key] = value
    _refused(d, *needles)


@pytest.mark.parametrize("length", [1e-8, 1e-6, 1e6, 1e8])
@pytest.mark.parametrize("force", [1e-4, 1e4])
def test_the_whole_range_is_accepted_and_analysable(length: float, force: float) -> None:
    s = scaled_scene(default_scene(), length, force)
    assert s.length_scale == pytest.approx(6.0 * length)
    assert "nan" not in describe_scene(s)
    # a centre of mass and an external moment at the edge of the range
    assert scene_from_toml(scene_to_toml(s)).length_scale == s.length_scale
    for sheet in SHEETS:
        r = analyse(s, np.radians([105.0, 75.0]), sheet=sheet, mu=0.2)
        assert np.all(np.isfinite(r.normal_forces)) and np.isfinite(r.mu_max)


def test_range_constants_are_consistent() -> None:
    assert MIN_LENGTH * MAX_LENGTH_RATIO <= MAX_LENGTH
    assert MIN_LENGTH > 0 and MAX_LENGTH**2 * MAX_LENGTH_RATIO < 1e300


# ----------------------------------------------------------------------------
# no load
# ----------------------------------------------------------------------------


def test_zero_gravity_is_refused() -> None:
    d = _data()
    d["gravity"]["magnitude"] = 0.0
    _refused(d, "'gravity.magnitude'", "non-zero", "stability is undefined", "0.0")


def test_external_wrench_cancelling_the_weight_is_refused() -> None:
    d = _data()
    d["object"]["external_wrench"] = [0.0, 9.81, 0.0]
    _refused(d, "'object.external_wrench'", "cancels the object's weight", "[0.0, 9.81, 0.0]")
    # a moment alone is a load
    d["object"]["external_wrench"] = [0.0, 9.81, 0.5]
    assert scene_from_dict(d).object.external_wrench[2] == 0.5


# ----------------------------------------------------------------------------
# messages print plain numbers
# ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "value", [np.float64("nan"), np.float32("inf"), np.float64(-2.0), np.int64(-3)]
)
def test_numpy_values_print_as_plain_numbers(value: Any) -> None:
    d = _data()
    d["object"]["mass"] = value
    _refused(d, "'object.mass'", str(float(value)) if value.dtype.kind == "f" else str(value))


def test_numpy_numbers_are_numbers() -> None:
    d = _data()
    d["object"]["mass"] = np.float64(2.0)
    d["analysis"]["grid"] = np.int64(51)
    s = scene_from_dict(d)
    assert (s.object.mass, s.window.grid) == (2.0, 51)


def test_friction_coefficient_message_prints_plain_numbers() -> None:
    for bad in (np.float64("nan"), np.float64(-1.0)):
        with pytest.raises(ConfigurationError) as exc:
            check_mu(bad)
        assert "np." not in str(exc.value) and str(float(bad)) in str(exc.value)
    with pytest.raises(ConfigurationError, match="must be a number"):
        check_mu("lots")  # type: ignore[arg-type]


# ----------------------------------------------------------------------------
# odd documents
# ----------------------------------------------------------------------------


def test_deeply_nested_toml_is_a_scene_error() -> None:
    with pytest.raises(SceneError, match="nested too deeply"):
        scene_from_toml("name = " + "[" * 5000 + "]" * 5000)


def test_key_with_a_newline_gives_one_line() -> None:
    d = _data()
    d["object"]["ma\nss"] = 1.0
    _refused(d, "'object.ma\\u000ass'", "unknown key")


def test_non_string_key_is_named() -> None:
    d = _data()
    d["palm"][3] = 1.0
    _refused(d, "'palm.3'", "unknown key")


def test_analysis_must_be_a_table_even_when_falsy() -> None:
    values: tuple[Any, ...] = (False, 0, [])
    for value in values:
        d = _data()
        d["analysis"] = value
        _refused(d, "'analysis'", "must be a table")


def test_long_values_are_cut() -> None:
    d = _data()
    d["name"] = list(range(10_000))
    msg = _refused(d, "'name'", "must be a string", " ...")
    assert len(msg) < 400
