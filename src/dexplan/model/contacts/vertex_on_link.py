"""The vertex-on-link contact: object vertex a lies on a straight link (docs/mechanics.md,
C-functions).

Its constraint F_B1 = n . (V_a - p) = 0 is linear in the object's position (x, y) for a
fixed orientation phi, so three of them give the pose in closed form; F_B2 and F_B3 keep
the neighbouring vertices a + 1 and a - 1 on the link's free side, and the contact point
must lie on the segment, 0 <= u . (V_a - p) <= L.

Examples
--------
>>> from dexplan.model import default_scene
>>> c = default_scene().contacts[0]
>>> c.describe(), c.to_table()
('vertex 1 on finger1', {'vertex': 1, 'link': 'finger1'})
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from dexplan.model.contacts import Array, ContactModel, ContactReader, register_contact_model

if TYPE_CHECKING:
    from dexplan.model.scene import ObjectBody

__all__ = ["VertexOnLink"]


@register_contact_model
@dataclass(frozen=True)
class VertexOnLink(ContactModel):
    """Object vertex ``vertex`` (0-based; 1-based in files) touches link ``link``."""

    vertex: int
    link: str

    kind: ClassVar[str] = "vertex-on-link"
    keys: ClassVar[frozenset[str]] = frozenset({"vertex", "link"})

    @classmethod
    def read(cls, table: Mapping[str, Any], key: str, reader: ContactReader) -> VertexOnLink:
        vtx = reader.integer(reader.get(table, "vertex", f"{key}.vertex"), f"{key}.vertex")
        if not 1 <= vtx <= reader.n_vertices:
            raise reader.fail(
                f"{key}.vertex", f"vertex number out of range 1..{reader.n_vertices}", vtx
            )
        link = reader.string(reader.get(table, "link", f"{key}.link"), f"{key}.link")
        if link not in reader.link_names:
            known = ", ".join(reader.link_names)
            raise reader.fail(f"{key}.link", f"unknown link (known: {known})", link)
        return cls(vtx - 1, link)

    def to_table(self) -> dict[str, Any]:
        return {"vertex": self.vertex + 1, "link": self.link}

    def describe(self) -> str:
        return f"vertex {self.vertex + 1} on {self.link}"

    def conflict(self, other: ContactModel) -> tuple[str, str] | None:
        if other.link == self.link:
            return "link", "two contacts on one link"
        if isinstance(other, VertexOnLink) and other.vertex == self.vertex:
            return "vertex", "two contacts on one vertex"
        return None

    def offset(self, obj: ObjectBody) -> Array:
        return np.asarray(obj.offsets[self.vertex])

    def neighbour_edges(self, obj: ObjectBody) -> tuple[Array, Array]:
        v, a, nv = obj.vertices, self.vertex, obj.n_vertices
        return v[(a + 1) % nv] - v[a], v[(a - 1) % nv] - v[a]
