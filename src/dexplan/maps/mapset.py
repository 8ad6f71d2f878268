"""Map sets: every quantity on both sheets over a grid, frozen; ``maps.npz`` files.

Every array of a :class:`MapSet` is read-only, so what derives from the labels alone
(the valid region's cells and components, :class:`~dexplan.maps.topology.ValidRegion`)
is computed once and kept on the map set itself: every plan on the same maps shares it.
Use :func:`dataclasses.replace` to make a changed copy.

``maps.npz`` holds the grid axes, the friction, the joint velocity, the scene's name and
fingerprint (:func:`scene_fingerprint`), its contact and finger names and, per sheet ``s``
in {``pos``, ``neg``}, one array per quantity named ``<quantity>_<s>`` (the pose's phi in
degrees). :meth:`MapSet.check_scene` refuses maps of another scene (the name alone is not
enough: two different scenes may share one), and maps files written before the
fingerprint was stored.

Examples
--------
>>> from dexplan.maps import compute_maps
>>> from dexplan.model import default_scene
>>> ms = compute_maps(default_scene(), grid=21)
>>> sm = ms.sheets["+"]
>>> sm.label.shape, sm.label.flags.writeable, sm.region is sm.region
((21, 21), False, True)
"""

from __future__ import annotations

import hashlib
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Final

import numpy as np
from numpy.typing import NDArray

from dexplan._arrays import read_only_view
from dexplan._io import atomic_path
from dexplan.errors import ConfigurationError
from dexplan.maps.grid import Grid
from dexplan.maps.topology import ValidRegion
from dexplan.mechanics import (
    DEFAULT_TOLERANCES,
    QUANTITIES,
    SHEETS,
    QuantityFields,
    Sheet,
    Tolerances,
)
from dexplan.model import Scene, scene_to_toml

if TYPE_CHECKING:
    from dexplan.maps.structure import MapStructure

__all__ = ["FINGERPRINT_SHORT", "MapSet", "SheetMaps", "load_maps", "scene_fingerprint"]

Array = NDArray[np.float64]

#: Hex digits of a fingerprint shown in messages.
FINGERPRINT_SHORT: Final = 12


def scene_fingerprint(scene: Scene) -> str:
    """The sha256 (64 hex digits) of the scene's canonical TOML
    (:func:`~dexplan.model.scene_to_toml`): equal for equal scenes however their files
    were written (comments, order, defaults left out), different for scenes that differ
    in anything, the name included.

    Examples
    --------
    >>> from dexplan.model import default_scene
    >>> fp = scene_fingerprint(default_scene())
    >>> len(fp), fp == scene_fingerprint(default_scene())
    (64, True)
    """
    return hashlib.sha256(scene_to_toml(scene).encode("utf-8")).hexdigest()


@dataclass(frozen=True, eq=False)
class SheetMaps(QuantityFields):
    """All maps of one sheet: the :class:`~dexplan.mechanics.QuantityFields` as read-only
    arrays of shape (n1, n2) or (n1, n2, k), the pose's phi in degrees, NaN where there is
    no pose; the forces and torques at the map set's friction."""

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, read_only_view(np.asarray(getattr(self, f.name))))

    @property
    def valid(self) -> NDArray[np.bool_]:
        """Boolean mask of label 4."""
        return self.region.valid

    @cached_property
    def region(self) -> ValidRegion:
        """The valid region's cells and components (computed once)."""
        return ValidRegion(self.label)

    def as_dict(self) -> dict[str, NDArray[Any]]:
        """The arrays by quantity name."""
        return {q.name: getattr(self, q.name) for q in QUANTITIES}


@dataclass(frozen=True, eq=False)
class MapSet:
    """Maps of every quantity on both sheets over a grid of joint angles.

    Attributes
    ----------
    scene_name : str
    theta1_deg, theta2_deg : (n1,), (n2,) grid axes in degrees
    friction : (n_contacts,) friction coefficients of the forces and torques
    joint_velocity : (2,) unit joint-velocity direction used for xi, mu_max, margins
    contact_links : tuple of str, the link of each contact (for labelling figures)
    contact_vertices : tuple of int, the object vertex of each contact, 1-based as in files
    finger_names : tuple of str
    sheets : dict {"+": SheetMaps, "-": SheetMaps} (keys are :class:`Sheet`, equal to
        their text)
    scene_fingerprint : str or None
        :func:`scene_fingerprint` of the scene the maps are of (None: not known, as in
        maps files written before it was stored).
    source : str or None
        The file the maps were read from (:func:`load_maps`), for messages; None for maps
        computed in this process.
    scene : Scene or None
        The scene the maps were computed from (:func:`~dexplan.maps.compute_maps`), or
        None (maps read from a file): what :attr:`structure` is computed from.
    tolerances : Tolerances or None
        The tolerances of the labels (None: the defaults).
    """

    scene_name: str
    theta1_deg: Array
    theta2_deg: Array
    friction: Array
    joint_velocity: Array
    contact_links: tuple[str, ...]
    contact_vertices: tuple[int, ...]
    finger_names: tuple[str, ...]
    sheets: Mapping[str, SheetMaps]
    scene_fingerprint: str | None = None
    source: str | None = None
    scene: Scene | None = field(default=None, repr=False)
    tolerances: Tolerances | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        for name in ("theta1_deg", "theta2_deg", "friction", "joint_velocity"):
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            object.__setattr__(self, name, read_only_view(arr))
        sheets = MappingProxyType({Sheet(k): v for k, v in self.sheets.items()})
        object.__setattr__(self, "sheets", sheets)  # read-only, like every array here

    @property
    def mu(self) -> float:
        """The friction scale (the coefficient, when every contact has the same one)."""
        return float(self.friction.max(initial=0.0))

    @cached_property
    def grid(self) -> Grid:
        """The grid of the maps."""
        return Grid(self.theta1_deg, self.theta2_deg)

    @cached_property
    def structure(self) -> MapStructure | None:
        """The geometric limits behind label 1 on both sheets
        (:func:`~dexplan.maps.structure.compute_structure`, computed on first use), or
        None when the scene is not known (maps read from a file)."""
        if self.scene is None:
            return None
        from dexplan.maps.structure import compute_structure

        return compute_structure(self.scene, self, tol=self.tolerances or DEFAULT_TOLERANCES)

    def check_scene(self, scene: Scene) -> None:
        """Refuse maps that are not of ``scene``.

        Raises
        ------
        ConfigurationError
            The maps' fingerprint is not the scene's (the message names both, short, and
            the file), the maps were read from a file without a fingerprint (written by
            an older dexplan), or, for maps without a fingerprint computed in this
            process, the scene names differ.
        """
        where = f"the maps of {self.source}" if self.source is not None else "the maps"
        if self.scene_fingerprint is None:
            if self.source is not None:
                raise ConfigurationError(
                    f"{where} have no scene fingerprint (written by an older dexplan), so "
                    f"they cannot be matched to scene {scene.name!r}: recompute them with "
                    "dexplan map"
                )
            if self.scene_name != scene.name:
                raise ConfigurationError(
                    f"{where} are of scene {self.scene_name!r}, not of scene {scene.name!r}"
                )
            return
        fp = scene_fingerprint(scene)
        if self.scene_fingerprint != fp:
            n = FINGERPRINT_SHORT
            raise ConfigurationError(
                f"{where} are of another scene: scene fingerprint "
                f"{self.scene_fingerprint[:n]} (scene {self.scene_name!r}) in the maps, "
                f"{fp[:n]} of scene {scene.name!r}; recompute them with dexplan map"
            )

    def contact_label(self, i: int) -> str:
        """Human-readable name of contact ``i``, e.g. ``'vertex 1 on finger1'``."""
        return f"vertex {self.contact_vertices[i]} on {self.contact_links[i]}"

    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape (n1, n2)."""
        return (self.theta1_deg.size, self.theta2_deg.size)

    @property
    def cell_area_deg2(self) -> float:
        """Area of one grid cell in square degrees."""
        return self.grid.cell_area_deg2

    def to_arrays(self) -> dict[str, NDArray[Any]]:
        """Flat dictionary of arrays with the ``maps.npz`` key names."""
        out: dict[str, NDArray[Any]] = {
            "theta1_deg": self.theta1_deg,
            "theta2_deg": self.theta2_deg,
            "mu": np.asarray(self.mu),
            "friction": self.friction,
            "joint_velocity": self.joint_velocity,
            "scene_name": np.asarray(self.scene_name),
            "contact_links": np.asarray(self.contact_links),
            "contact_vertices": np.asarray(self.contact_vertices),
            "finger_names": np.asarray(self.finger_names),
        }
        if self.scene_fingerprint is not None:
            out["scene_fingerprint"] = np.asarray(self.scene_fingerprint)
        for sheet, maps in self.sheets.items():
            key = Sheet(sheet).file_key
            for name, arr in maps.as_dict().items():
                out[f"{name}_{key}"] = arr
        return out

    def save(
        self,
        path: str | Path,
        *,
        compress: bool = False,
        scene: Scene | None = None,
        extra: Mapping[str, NDArray[Any]] | None = None,
    ) -> None:
        """Write ``maps.npz`` atomically (temporary file, then rename).

        ``extra``: more arrays to keep in the same file (the mode map's, see
        :meth:`dexplan.maps.modes.ModeMap.to_arrays`); their names must not be the map
        set's own.

        ``scene``: the scene of the maps, whose :func:`scene_fingerprint` is stored
        (default: the map set's own :attr:`scene_fingerprint`; a file without one is
        refused by :meth:`check_scene` once read back).
        """
        arrays = self.to_arrays()
        clash = sorted(set(extra or {}) & set(arrays))
        if clash:
            raise ConfigurationError(f"extra arrays would replace the maps' own: {clash}")
        arrays.update(extra or {})
        if scene is not None:
            fp = scene_fingerprint(scene)
            if scene.name != self.scene_name or self.scene_fingerprint not in (None, fp):
                raise ConfigurationError(
                    f"scene {scene.name!r} is not the scene of the maps ({self.scene_name!r})"
                )
            arrays["scene_fingerprint"] = np.asarray(fp)
        with atomic_path(path, suffix=".npz") as tmp:
            if compress:
                np.savez_compressed(tmp, **arrays)  # type: ignore[arg-type]
            else:
                np.savez(tmp, **arrays)  # type: ignore[arg-type]


def _not_maps(path: str | Path, why: str) -> ConfigurationError:
    return ConfigurationError(
        f"{path} is not a dexplan maps file ({why}; write one with dexplan map)"
    )


def load_maps(path: str | Path) -> MapSet:
    """Read a ``maps.npz`` written by :meth:`MapSet.save`.

    Raises
    ------
    OSError
        The file cannot be read (it does not exist, ...).
    ConfigurationError
        The file is not a maps file: not an ``.npz`` archive, or one without the arrays
        of a map set.
    """
    with open(path, "rb"):  # a missing or unreadable file: its own OSError
        pass
    if not zipfile.is_zipfile(path):
        raise _not_maps(path, "not an .npz archive")
    try:
        with np.load(path, allow_pickle=False) as z:
            return _read_maps(z, path)
    except KeyError as exc:
        raise _not_maps(
            path, f"no array {exc.args[0]!r}" if exc.args else "arrays missing"
        ) from None
    except (ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise _not_maps(path, f"unreadable: {exc}") from None


def _read_maps(z: Any, path: str | Path) -> MapSet:
    """The map set of an open ``maps.npz``."""
    sheets: dict[str, SheetMaps] = {
        sheet: SheetMaps(**{q.name: z[f"{q.name}_{sheet.file_key}"] for q in QUANTITIES})
        for sheet in SHEETS
    }
    links = tuple(str(s) for s in z["contact_links"])
    friction = z["friction"] if "friction" in z.files else np.full(len(links), float(z["mu"]))
    fingerprint = str(z["scene_fingerprint"]) if "scene_fingerprint" in z.files else None
    return MapSet(
        scene_name=str(z["scene_name"]),
        theta1_deg=z["theta1_deg"],
        theta2_deg=z["theta2_deg"],
        friction=friction,
        joint_velocity=z["joint_velocity"],
        contact_links=links,
        contact_vertices=tuple(int(v) for v in z["contact_vertices"]),
        finger_names=tuple(str(s) for s in z["finger_names"]),
        sheets=sheets,
        scene_fingerprint=fingerprint,
        source=str(path),
    )
