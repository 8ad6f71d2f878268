"""Scene files: loading, defaults, round trips and every bad input's message."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dexplan.errors import DexplanError, SceneError
from dexplan.model import (
    DEFAULT_SCENE_TOML,
    default_scene,
    describe_scene,
    load_scene,
    polygon_area_centroid,
    scene_from_toml,
    scene_to_toml,
)

SCENES_DIR = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture
def example_scene_paths() -> list[Path]:
    paths = sorted(SCENES_DIR.glob("example*.toml"))
    if not paths:
        pytest.skip(f"example scenes not found in {SCENES_DIR}")
    return paths


def test_default_scene_matches_mechanics_section_11() -> None:
    s = default_scene()
    assert s.name == "paper-figure-1"
    np.testing.assert_allclose(s.object.center_of_mass, [-0.012136, 0.178641], atol=1e-6)
    area, _ = polygon_area_centroid(s.object.vertices)
    assert area == pytest.approx(6.18)
    assert [(c.vertex, c.link) for c in s.contacts] == [(0, "finger1"), (4, "palm"), (2, "finger2")]
    assert [f.name for f in s.fingers] == ["finger1", "finger2"]
    assert s.fingers[1].side == "right"
    np.testing.assert_allclose(s.gravity.vector, [0.0, -9.81])
    assert s.window.theta1 == (60.0, 160.0)
    assert s.window.grid == 401


def test_round_trip_through_toml_is_exact() -> None:
    s = default_scene()
    t = scene_from_toml(scene_to_toml(s))
    np.testing.assert_array_equal(t.object.vertices, s.object.vertices)
    np.testing.assert_array_equal(t.object.center_of_mass, s.object.center_of_mass)
    for a, b in zip(t.fingers, s.fingers, strict=True):
        assert (a.name, a.length, a.side, a.link_mass, a.link_center) == (
            b.name,
            b.length,
            b.side,
            b.link_mass,
            b.link_center,
        )
        np.testing.assert_array_equal(a.joint, b.joint)
    assert t.contacts == s.contacts
    assert t.window == s.window


def test_optional_tables_take_documented_defaults() -> None:
    text = DEFAULT_SCENE_TOML.split("[gravity]")[0]
    s = scene_from_toml(text)
    np.testing.assert_allclose(s.gravity.vector, [0.0, -9.81])
    assert s.window.nominal_joint_velocity == (1.0, 1.0)


def test_explicit_center_of_mass_and_external_wrench() -> None:
    text = DEFAULT_SCENE_TOML.replace(
        "mass = 1.0\n", "mass = 1.0\ncenter_of_mass = [0.1, 0.2]\nexternal_wrench = [1, 2, 3]\n"
    )
    s = scene_from_toml(text)
    np.testing.assert_array_equal(s.object.center_of_mass, [0.1, 0.2])
    np.testing.assert_array_equal(s.object.external_wrench, [1.0, 2.0, 3.0])


def test_gravity_direction_is_normalised() -> None:
    s = scene_from_toml(
        DEFAULT_SCENE_TOML.replace("direction = [0.0, -1.0]", "direction = [3, -4]")
    )
    np.testing.assert_allclose(s.gravity.direction, [0.6, -0.8])


def test_example_scenes_load(example_scene_paths: list[Path]) -> None:
    for p in example_scene_paths:
        s = load_scene(p)
        assert s.n_contacts == 3 and s.n_joints == 2
        assert str(p.name) not in describe_scene(s)  # description is about the scene, not the file
        assert s.name in describe_scene(s)


def test_errors_are_value_errors_too() -> None:
    assert issubclass(SceneError, DexplanError)
    assert issubclass(SceneError, ValueError)


# (replace this, with this, the message must contain all of these)
BAD_INPUTS = [
    ("mass = 1.0\n", "", ["object.mass", "missing"]),
    ("mass = 1.0", "mass = 1.0\nmas = 2", ["object.mas", "unknown key", "mass"]),
    ('name = "paper-figure-1"', 'name = "x"\ncolour = 1', ["colour", "unknown key"]),
    ("link_center = 3.0\n\n[[fingers]]", "link_centre = 3.0\n\n[[fingers]]", ["link_centre"]),
    ("mass = 1.0", 'mass = "heavy"', ["object.mass", "must be a number", "heavy"]),
    ("mass = 1.0", "mass = true", ["object.mass", "must be a number", "True"]),
    ("mass = 1.0", "mass = nan", ["object.mass", "finite", "nan"]),
    ('length = 6.0\nside = "left"', 'length = inf\nside = "left"', ["fingers[0].length", "inf"]),
    ("mass = 1.0", "mass = 0.0", ["object.mass", "positive", "0.0"]),
    ("mass = 1.0", "mass = -2", ["object.mass", "positive", "-2"]),
    (
        "vertices = [[1.8, 0.4], [0.3, 1.7], [-1.7, 0.6], [-1.1, -0.9], [0.3, -1.3]]",
        "vertices = [[1.8, 0.4], [0.3, 1.7]]",
        ["object.vertices", "at least 3 vertices", "2"],
    ),
    (
        "vertices = [[1.8, 0.4], [0.3, 1.7], [-1.7, 0.6], [-1.1, -0.9], [0.3, -1.3]]",
        "vertices = [[1.8, 0.4], [0.3, 1.7], [0.3, 1.7], [-1.7, 0.6], [-1.1, -0.9], [0.3, -1.3]]",
        ["object.vertices", "repeated", "2 and 3"],
    ),
    (
        "vertices = [[1.8, 0.4], [0.3, 1.7], [-1.7, 0.6], [-1.1, -0.9], [0.3, -1.3]]",
        "vertices = [[0.3, -1.3], [-1.1, -0.9], [-1.7, 0.6], [0.3, 1.7], [1.8, 0.4]]",
        ["object.vertices", "clockwise"],
    ),
    (
        "vertices = [[1.8, 0.4], [0.3, 1.7], [-1.7, 0.6], [-1.1, -0.9], [0.3, -1.3]]",
        "vertices = [[1.8, 0.4], [0.3, 1.7], [0.0, 0.3], [-1.7, 0.6], [-1.1, -0.9], [0.3, -1.3]]",
        ["object.vertices", "not strictly convex", "vertex 3"],
    ),
    (
        "vertices = [[1.8, 0.4], [0.3, 1.7], [-1.7, 0.6], [-1.1, -0.9], [0.3, -1.3]]",
        # a pentagram: every turn is to the left, but it winds twice
        "vertices = [[1, 0], [-0.809, 0.588], [0.309, -0.951], [0.309, 0.951], [-0.809, -0.588]]",
        ["object.vertices", "self-intersecting"],
    ),
    (
        "vertices = [[1.8, 0.4], [0.3, 1.7], [-1.7, 0.6], [-1.1, -0.9], [0.3, -1.3]]",
        "vertices = [[1.8, 0.4], [0.3, 1.7], [-1.7, 0.6], [-1.1, -0.9], [0.3]]",
        ["object.vertices[4]", "2 numbers"],
    ),
    ("vertex = 5", "vertex = 6", ["contacts[1].vertex", "out of range 1..5", "6"]),
    ("vertex = 5", "vertex = 0", ["contacts[1].vertex", "out of range", "0"]),
    ("vertex = 5", "vertex = 2.0", ["contacts[1].vertex", "integer", "2.0"]),
    ('link = "finger2"', 'link = "finger3"', ["contacts[2].link", "unknown link", "finger3"]),
    ('link = "palm"', 'link = "finger1"', ["contacts[1].link", "two contacts on one link"]),
    ("vertex = 3", "vertex = 1", ["contacts[2].vertex", "two contacts on one vertex", "1"]),
    (
        'length = 6.0\nside = "right"',
        'length = 0.0\nside = "right"',
        ["fingers[1].length", "positive", "0.0"],
    ),
    ("to = [2.2, 0.0]", "to = [-2.2, 0.0]", ["palm.to", "zero length"]),
    ('side = "left"\n\n[[fingers]]', 'side = "up"\n\n[[fingers]]', ["palm.side", "left", "up"]),
    ('name = "finger2"', 'name = "finger1"', ["fingers[1].name", "duplicate", "finger1"]),
    ("link_mass = 0.2", "link_mass = -0.2", ["fingers[0].link_mass", "negative", "-0.2"]),
    ("link_center = 3.0", "link_center = 7.0", ["fingers[0].link_center", "7.0"]),
    ("theta1 = [60.0, 160.0]", "theta1 = [60.0, 60.0]", ["analysis.theta1", "empty or reversed"]),
    (
        "theta2 = [40.0, 140.0]",
        "theta2 = [140.0, 40.0]",
        ["analysis.theta2", "empty or reversed", "140"],
    ),
    ("theta1 = [60.0, 160.0]", "theta1 = [60.0]", ["analysis.theta1", "2 numbers"]),
    ("grid = 401", "grid = 1", ["analysis.grid", "at least 2", "1"]),
    ("grid = 401", "grid = 10.5", ["analysis.grid", "integer", "10.5"]),
    (
        "nominal_joint_velocity = [1.0, 1.0]",
        "nominal_joint_velocity = [0, 0]",
        ["nominal_joint_velocity", "zero"],
    ),
    ("direction = [0.0, -1.0]", "direction = [0.0, 0.0]", ["gravity.direction", "zero"]),
    ("magnitude = 9.81", "magnitude = -9.81", ["gravity.magnitude", "negative", "-9.81"]),
    ("[palm]", "[palm", ["not valid TOML"]),
]


@pytest.mark.parametrize(("old", "new", "needles"), BAD_INPUTS)
def test_bad_input_message_names_key_and_value(old: str, new: str, needles: list[str]) -> None:
    assert old in DEFAULT_SCENE_TOML, old
    text = DEFAULT_SCENE_TOML.replace(old, new, 1)
    with pytest.raises(SceneError) as exc:
        scene_from_toml(text, source="bad.toml")
    msg = str(exc.value)
    assert msg.startswith("bad.toml: ")
    assert "\n" not in msg
    for needle in needles:
        assert needle in msg, (needle, msg)


def test_third_finger_and_fourth_contact_are_rejected_clearly() -> None:
    extra = (
        '\n[[fingers]]\nname = "f3"\njoint = [0, 0]\nlength = 1.0\nside = "left"\n'
        "link_mass = 0.1\nlink_center = 0.5\n"
    )
    text = DEFAULT_SCENE_TOML.replace("[[contacts]]", extra + "\n[[contacts]]", 1)
    with pytest.raises(SceneError, match=r"fingers.*exactly 2 fingers, got 3"):
        scene_from_toml(text)
    text = DEFAULT_SCENE_TOML.replace(
        "[gravity]", '[[contacts]]\nvertex = 2\nlink = "palm"\n\n[gravity]'
    )
    with pytest.raises(SceneError, match=r"contacts.*exactly 3 contacts, got 4"):
        scene_from_toml(text)


def test_missing_file_and_unreadable_file(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match="not found"):
        load_scene(tmp_path / "nope.toml")
    p = tmp_path / "bin.toml"
    p.write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(SceneError, match=r"cannot read|not valid TOML"):
        load_scene(p)


def test_polygon_area_centroid_of_a_triangle() -> None:
    area, c = polygon_area_centroid([[0, 0], [3, 0], [0, 3]])
    assert area == 4.5
    np.testing.assert_allclose(c, [1.0, 1.0])


def test_transformed_scene_moves_everything_rigidly() -> None:
    s = default_scene()
    t = s.transformed(math.radians(90), (1.0, 2.0))
    np.testing.assert_allclose(t.palm.start, [1.0, 2.0 - 2.2])
    np.testing.assert_allclose(t.fingers[0].joint, [1.0, 2.0 + 2.2])
    np.testing.assert_allclose(t.gravity.direction, [1.0, 0.0], atol=1e-15)
    assert t.window.theta1 == (150.0, 250.0)
