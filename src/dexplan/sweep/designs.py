"""The designs of a spec: each one's overrides applied to the base scene's data, validated
by the scene reader, and keyed by the sha256 of its canonical scene TOML."""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from dexplan.errors import DexplanError
from dexplan.model import scene_from_dict, scene_to_toml
from dexplan.sweep.spec import SweepSpec, resolve_key

__all__ = ["Design", "apply_overrides", "design_values", "expand_designs"]


@dataclass(frozen=True)
class Design:
    """One design of a sweep.

    Attributes
    ----------
    index : int
        Its position in the spec's order (0-based).
    values : dict
        The varied key -> its value.
    key : str
        sha256 of the canonical scene TOML (:func:`~dexplan.model.scene_to_toml`), or of
        the overridden data as sorted JSON when the scene is not valid.
    scene_toml : str or None
        The canonical scene TOML of a valid design (what a worker reads).
    error : str or None
        The scene reader's message (naming the key) when the design is not valid.
    """

    index: int
    values: dict[str, Any]
    key: str
    scene_toml: str | None
    error: str | None

    @property
    def ok(self) -> bool:
        """Whether the design's scene is valid."""
        return self.error is None


def design_values(spec: SweepSpec) -> Iterator[dict[str, Any]]:
    """The varied values of every design, in order: the product of the lists (the last
    key varying fastest), or with ``mode = "zip"`` their i-th entries together."""
    keys = spec.keys
    lists = [v for _, v in spec.vary]
    combos = zip(*lists, strict=True) if spec.mode == "zip" else itertools.product(*lists)
    for combo in combos if keys else [()]:
        yield dict(zip(keys, combo, strict=True))


def apply_overrides(base: dict[str, Any], values: dict[str, Any]) -> dict[str, Any]:
    """A deep copy of the scene data ``base`` with each dotted key set to its value."""
    data = copy.deepcopy(base)
    for key, value in values.items():
        container, part, _ = resolve_key(data, key)
        container[part] = copy.deepcopy(value)
    return data


def _sha(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def expand_designs(spec: SweepSpec) -> list[Design]:
    """Every design of ``spec``, validated (a design the scene reader refuses has its
    message in ``error``; nothing is raised for it)."""
    out = []
    for i, values in enumerate(design_values(spec)):
        data = apply_overrides(spec.base, values)
        try:
            scene = scene_from_dict(data, source=f"design {i}")
        except (DexplanError, TypeError, ValueError) as exc:  # a bad design is a row
            text = json.dumps(data, sort_keys=True, separators=(",", ":"))
            out.append(Design(i, values, _sha("invalid\n" + text), None, str(exc)))
            continue
        toml = scene_to_toml(scene)
        out.append(Design(i, values, _sha(toml), toml, None))
    return out
