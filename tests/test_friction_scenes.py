"""Per-contact friction in scene files and on the command line (issue: the mu-space)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dexplan.cli import main
from dexplan.errors import SceneError
from dexplan.maps.mapset import scene_fingerprint
from dexplan.mechanics import analyse
from dexplan.model import DEFAULT_SCENE_TOML, default_scene, scene_from_toml, scene_to_toml

THETA = np.radians([105.0, 75.0])


def _with_contact_mu(text: str, mus: list[float]) -> str:
    """The default scene file with ``mu = ...`` in each [[contacts]] table."""
    head, *tables = text.split("[[contacts]]")
    out = head
    for t, m in zip(tables, mus, strict=True):
        out += f"[[contacts]]\nmu = {m!r}" + t
    return out


def test_a_scene_without_friction_is_unchanged() -> None:
    scene = default_scene()
    assert scene.friction is None
    assert scene.friction_coefficients == (0.0, 0.0, 0.0)
    assert "friction" not in scene_to_toml(scene) and "mu =" not in scene_to_toml(scene)
    # the fingerprint of maps written before friction existed still matches
    assert scene_fingerprint(scene) == scene_fingerprint(scene_from_toml(DEFAULT_SCENE_TOML))


def test_scene_wide_and_per_contact_friction() -> None:
    s = scene_from_toml(DEFAULT_SCENE_TOML + "\n[friction]\nmu = 0.3\n")
    assert s.friction == (0.3, 0.3, 0.3)
    text = _with_contact_mu(DEFAULT_SCENE_TOML + "\n[friction]\nmu = 0.2\n", [0.1, 0.5, 0.2])
    s2 = scene_from_toml(text)
    assert s2.friction == (0.1, 0.5, 0.2)  # a contact's own mu wins over [friction]
    # canonical form: equal coefficients as [friction], unequal per contact; round trip
    assert "[friction]\nmu = 0.3" in scene_to_toml(s)
    again = scene_from_toml(scene_to_toml(s2))
    assert again.friction == s2.friction and scene_to_toml(again) == scene_to_toml(s2)
    assert scene_fingerprint(s2) != scene_fingerprint(default_scene())


@pytest.mark.parametrize(
    ("text", "key", "why"),
    [
        ("\n[friction]\nmu = -0.1\n", "friction.mu", ">= 0"),
        ("\n[friction]\nmu = nan\n", "friction.mu", "must be finite"),
        ("\n[friction]\nmu = 1e7\n", "friction.mu", "supported range"),
        ('\n[friction]\nmu = "high"\n', "friction.mu", "must be a number"),
        ("\n[friction]\nnu = 0.3\n", "friction.nu", "did you mean 'mu'"),
        ("friction = 0.3\n", "friction", "must be a table"),
    ],
)
def test_bad_friction_names_its_key(text: str, key: str, why: str) -> None:
    full = text + DEFAULT_SCENE_TOML if text.startswith("friction") else DEFAULT_SCENE_TOML + text
    with pytest.raises(SceneError) as info:
        scene_from_toml(full)
    assert f"'{key}'" in str(info.value) and why in str(info.value)
    assert "\n" not in str(info.value)


def test_bad_contact_mu_names_the_contact() -> None:
    with pytest.raises(SceneError, match=r"'contacts\[1\]\.mu'"):
        scene_from_toml(_with_contact_mu(DEFAULT_SCENE_TOML, [0.1, -2.0, 0.1]))


def test_the_command_line_uses_the_scenes_friction_unless_told(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = tmp_path / "s.toml"
    f.write_text(_with_contact_mu(DEFAULT_SCENE_TOML, [0.1, 0.5, 0.3]))
    assert main(["point", str(f), "--theta", "105", "75", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["friction"] == [0.1, 0.5, 0.3] and doc["mu"] == 0.5
    r = analyse(default_scene(), THETA, sheet="+", mu=[0.1, 0.5, 0.3])
    assert doc["sheets"]["+"]["normal_forces"] == pytest.approx(r.normal_forces.tolist())
    assert main(["point", str(f), "--theta", "105", "75", "--mu", "0", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["friction"] == [0.0, 0.0, 0.0]
    # unequal friction: mu_max is the bound on the largest coefficient along the ratio
    c = r.normal_forces  # noqa: F841 - forces at the scene's friction, checked above
    below = analyse(default_scene(), THETA, sheet="+", mu=np.array([0.2, 1.0, 0.6]) * 1.55)
    above = analyse(default_scene(), THETA, sheet="+", mu=np.array([0.2, 1.0, 0.6]) * 1.56)
    assert float(r.mu_max) == pytest.approx(1.5535, abs=1e-4)
    assert np.all(below.normal_forces > 0) and not np.all(above.normal_forces > 0)


def test_equal_friction_vector_is_the_scalar() -> None:
    a = analyse(default_scene(), THETA, sheet="+", mu=0.3)
    b = analyse(default_scene(), THETA, sheet="+", mu=[0.3, 0.3, 0.3])
    assert float(a.mu_max) == float(b.mu_max)
    assert np.array_equal(a.normal_forces, b.normal_forces)
