"""The extension points: contact models, engines, path quantities, objectives and
constraints are registries, and what is derived from them follows them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dexplan.engine import (
    BACKENDS,
    ENGINES,
    Engine,
    NumpyEngine,
    backends,
    engine_class,
    register_engine,
)
from dexplan.errors import ConfigurationError, SceneError
from dexplan.maps import SheetMaps
from dexplan.mechanics import QUANTITIES, GraspAnalysis, QuantityFields
from dexplan.model import (
    CONTACT_MODELS,
    DEFAULT_SCENE_TOML,
    VertexOnLink,
    register_contact_model,
    scene_from_toml,
    scene_to_dict,
)
from dexplan.model.scene import Scene
from dexplan.planning import (
    CONSTRAINTS,
    OBJECTIVES,
    PATH_QUANTITIES,
    constraint,
    objective,
    register_objective,
    summary_keys,
)
from dexplan.planning.objectives import edge_value_names


def test_the_per_point_fields_are_declared_once() -> None:
    names = [q.name for q in QUANTITIES]
    assert names == [f.name for f in dataclasses.fields(QuantityFields)]
    for cls in (GraspAnalysis, SheetMaps):
        assert issubclass(cls, QuantityFields)
        assert [f.name for f in dataclasses.fields(cls)][: len(names)] == names
    assert QUANTITIES[0].integer and not any(q.integer for q in QUANTITIES[1:])


def test_contact_models_register_once_and_name_their_kind() -> None:
    assert CONTACT_MODELS["vertex-on-link"] is VertexOnLink
    with pytest.raises(ValueError, match="registered twice"):
        register_contact_model(VertexOnLink)
    text = DEFAULT_SCENE_TOML.replace('vertex = 1\nlink = "finger1"', 'type = "edge"\nlink = "x"')
    with pytest.raises(
        SceneError, match=r"contacts\[0\].type.*unknown contact type.*vertex-on-link"
    ):
        scene_from_toml(text)
    explicit = DEFAULT_SCENE_TOML.replace(
        'vertex = 5\nlink = "palm"', 'type = "vertex-on-link"\nvertex = 5\nlink = "palm"'
    )
    s = scene_from_toml(explicit)
    assert s.contacts[1] == VertexOnLink(4, "palm")
    assert scene_to_dict(s)["contacts"][1] == {"vertex": 5, "link": "palm"}


def test_engines_register_once_and_backends_follow_the_registry(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    assert ("auto", *ENGINES) == backends() == BACKENDS
    with pytest.raises(ValueError, match="taken"):
        register_engine(NumpyEngine)

    class Auto(Engine):
        name = "auto"

    with pytest.raises(ValueError, match="taken"):
        register_engine(Auto)  # type: ignore[type-abstract]
    with pytest.raises(ConfigurationError, match=r"backend must be one of \('auto'"):
        engine_class("fastest", scene_from_toml(DEFAULT_SCENE_TOML), npoints=1)

    # an engine registered later: a backend name at once, and "auto" picks it by its own
    # threshold (the largest threshold not above the work's points wins), no name matched
    class Huge(NumpyEngine):
        name = "huge"
        auto_min_points = 10**9

    monkeypatch.setattr("dexplan.engine.ENGINES", dict(ENGINES))
    register_engine(Huge)
    assert backends()[-1] == "huge"
    scene = scene_from_toml(DEFAULT_SCENE_TOML)
    assert engine_class("huge", scene, npoints=1) is Huge
    assert engine_class("auto", scene, npoints=10**9) is Huge
    assert engine_class("auto", scene, npoints=10**9 - 1) is not Huge


def test_the_compiled_engine_refuses_scenes_it_does_not_handle(scene: Scene) -> None:
    @dataclasses.dataclass(frozen=True)
    class Odd(VertexOnLink):
        kind = "odd"  # type: ignore[misc]

    odd = scene.with_contacts([Odd(0, "finger1"), *scene.contacts[1:]])
    with pytest.raises(ConfigurationError, match="vertex-on-link contacts only, got odd"):
        engine_class("compiled", odd, npoints=10**7)
    assert engine_class("auto", odd, npoints=10**7) is NumpyEngine  # auto falls back


def test_objectives_constraints_and_summaries_follow_the_registry() -> None:
    assert set(OBJECTIVES) >= {"length", "mu", "mean-mu", "margin", "force", "torque", "grip"}
    for o in OBJECTIVES.values():
        assert o.summary in (*summary_keys(), "length_deg"), o.name
        if o.quantity is not None:
            assert o.quantity.name in PATH_QUANTITIES
    for c in CONSTRAINTS.values():
        assert c.option.startswith("--") and c.quantity.name in PATH_QUANTITIES
        assert c.relation == (">=" if c.quantity.sign > 0 else "<=")
    assert set(edge_value_names()) == {*PATH_QUANTITIES, "mean_inverse_mu"}
    with pytest.raises(ValueError, match="registered twice"):
        register_objective(OBJECTIVES["grip"])
    with pytest.raises(ConfigurationError, match="objective must be one of length, mu"):
        objective("speed")
    with pytest.raises(ConfigurationError, match="constraint must be one of min_mu"):
        constraint("min_grip")
    q = PATH_QUANTITIES["min_normal_force"]
    vals = np.array([3.0, 1.0, 2.0])
    assert q.worst(vals) == 1.0 and q.worse(vals, vals[::-1]).tolist() == [2.0, 1.0, 2.0]
