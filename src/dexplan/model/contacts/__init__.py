"""Contact models: how an object feature touches a link, one module per kind.

A contact model is a frozen dataclass subclassing :class:`ContactModel`, registered under
its ``kind`` (the ``type`` key of a ``[[contacts]]`` table) with
:func:`register_contact_model`. It knows how to read and write its TOML table, how to
check itself against the object and the hand, and the object-frame geometry the
mechanics needs: the object point that touches the link (:meth:`ContactModel.offset`,
relative to the centre of mass) and the feasibility inequalities that keep the rest of
the object on the link's free side (:meth:`ContactModel.neighbour_edges`).

Today there is one kind, ``"vertex-on-link"`` (:mod:`.vertex_on_link`): an object vertex
on a straight link. Its contact constraint is linear in the object's position once its
orientation is fixed, which is what gives the pose in closed form; a kind without that
property would need its own pose solver and would be refused by the engines that do not
have one (see ``Engine.supports``).

Examples
--------
>>> sorted(CONTACT_MODELS)
['vertex-on-link']
>>> CONTACT_MODELS["vertex-on-link"](vertex=0, link="palm").describe()
'vertex 1 on palm'
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from dexplan.model.scene import ObjectBody

__all__ = [
    "CONTACT_MODELS",
    "DEFAULT_CONTACT_KIND",
    "ContactModel",
    "ContactReader",
    "register_contact_model",
]

Array = NDArray[np.float64]


class ContactReader(ABC):
    """What a contact model's :meth:`ContactModel.read` may use of the scene reader: typed
    values that raise ``SceneError`` naming the key, and the parts already read."""

    n_vertices: int
    link_names: tuple[str, ...]

    @abstractmethod
    def fail(self, key: str, msg: str, value: Any = None, *, show: bool = True) -> Exception:
        """A SceneError for ``key``."""

    @abstractmethod
    def get(self, d: Mapping[str, Any], key: str, path: str, required: bool = True) -> Any:
        """``d[key]``; missing and required: a SceneError."""

    @abstractmethod
    def integer(self, v: Any, path: str) -> int:
        """An integer (not a bool, not a float)."""

    @abstractmethod
    def string(self, v: Any, path: str) -> str:
        """A string."""


class ContactModel(ABC):
    """One contact between the object and a link of the hand (subclasses are frozen
    dataclasses).

    Attributes
    ----------
    vertex : int
        The object vertex the contact involves (0-based; 1-based in files and output).
    link : str
        The link touched: ``"palm"`` or a finger's name.
    """

    vertex: int
    link: str

    #: The ``type`` of the contact in scene files.
    kind: ClassVar[str]
    #: The table keys this kind reads (besides ``type``).
    keys: ClassVar[frozenset[str]]

    @classmethod
    @abstractmethod
    def read(cls, table: Mapping[str, Any], key: str, reader: ContactReader) -> ContactModel:
        """Build from a ``[[contacts]]`` table (``key``: its path, e.g. ``contacts[1]``)."""

    @abstractmethod
    def to_table(self) -> dict[str, Any]:
        """The ``[[contacts]]`` table that :meth:`read` reads back to this contact."""

    @abstractmethod
    def describe(self) -> str:
        """A short name, e.g. ``'vertex 1 on finger1'``."""

    @abstractmethod
    def conflict(self, other: ContactModel) -> tuple[str, str] | None:
        """Why this contact cannot be in one scene with ``other``: (key, message), or None."""

    @abstractmethod
    def offset(self, obj: ObjectBody) -> Array:
        """The touching object point relative to the centre of mass, object frame, (2,)."""

    @abstractmethod
    def neighbour_edges(self, obj: ObjectBody) -> tuple[Array, Array]:
        """Object-frame edges from the touching point to its two neighbours (next, previous):
        the contact is feasible while both point to the link's free side (F_B2, F_B3 >= 0)."""


#: Registered contact models by kind.
CONTACT_MODELS: dict[str, type[ContactModel]] = {}

#: The kind of a ``[[contacts]]`` table without a ``type`` key.
DEFAULT_CONTACT_KIND = "vertex-on-link"

_C = TypeVar("_C", bound=type[ContactModel])


def register_contact_model(cls: _C) -> _C:
    """Class decorator: register a contact model under its ``kind``."""
    if cls.kind in CONTACT_MODELS:
        raise ValueError(f"contact model {cls.kind!r} is registered twice")
    CONTACT_MODELS[cls.kind] = cls
    return cls


# the built-in kinds register themselves on import
from dexplan.model.contacts import vertex_on_link  # noqa: E402, F401
