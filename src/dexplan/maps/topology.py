"""Topology of the valid region of a label map: cells, connected components, holes.

:class:`ValidRegion` is what every consumer derives from one sheet's labels alone (the
valid cells, their 8-connected components, padded index grids for neighbour moves, the
one-cell dilation), computed once per label array and kept on its
:class:`~dexplan.maps.mapset.SheetMaps` (the arrays are read-only, so it never goes
stale). :func:`region_summary` describes the region of a map set.

Components are 8-connected. That is exactly the planner's connectivity: the planner
moves along 32 (or 16, 48, 80) directions, but a move is allowed only if every cell its
segment enters is valid, and those cells chain the move's two ends through 8-neighbours
(the segment's supercover), while the 8 neighbour moves need no other cell; so a longer
move never joins two 8-connected components, and the components of any of the planner's
move sets are these (``tests/test_plotting.py`` checks it against
:data:`dexplan.planning.grid_graph.MOVES`). A component of one cell is an *isolated
cell*: the planner can neither reach nor leave it; :func:`region_summary` counts them
apart (``isolated_cells``). Holes are the 4-connected components of the non-valid
cells that touch neither the grid border nor another component (the dual
connectivity), each assigned to the component that surrounds it.

Examples
--------
>>> lab = np.full((5, 5), 4, dtype=np.int8); lab[2, 2] = 1; lab[0, 4] = 3
>>> r = ValidRegion(lab)
>>> r.cells.shape, r.n_components, int(r.component_of_cell.max())
((23, 2), 1, 1)
>>> holes(r)  # one hole of one cell, in component 1
(1, {1: [1]})
"""

from __future__ import annotations

from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from dexplan.mechanics import LABEL_NAMES, VALID

if TYPE_CHECKING:
    from dexplan.maps.mapset import MapSet

__all__ = ["EIGHT", "ValidRegion", "holes", "region_summary"]

IntArray = NDArray[np.int64]

#: The 8-connected structuring element (the planner's neighbour moves).
EIGHT = np.ones((3, 3), dtype=bool)


class ValidRegion:
    """The valid cells of one label map and what derives from them alone.

    Every attribute is computed on first use and kept (the label array must not change:
    map sets keep theirs read-only).
    """

    def __init__(self, label: NDArray[np.int8]) -> None:
        self.label = label

    @cached_property
    def valid(self) -> NDArray[np.bool_]:
        """Boolean mask of label 4, (n1, n2)."""
        out = np.asarray(self.label == VALID)
        out.setflags(write=False)
        return out

    @cached_property
    def cells(self) -> IntArray:
        """Index pairs of the valid cells in row-major order, (n_valid, 2)."""
        out = np.argwhere(self.valid).astype(np.int64)
        out.setflags(write=False)
        return out

    @cached_property
    def _components(self) -> tuple[NDArray[np.int32], int]:
        from scipy import ndimage

        comp, n = ndimage.label(self.valid, structure=EIGHT)
        return comp, int(n)

    @property
    def component_map(self) -> NDArray[np.int32]:
        """Component number (1, 2, ...) of every grid cell, 0 off the region, (n1, n2)."""
        return self._components[0]

    @property
    def n_components(self) -> int:
        """Number of 8-connected components."""
        return self._components[1]

    @cached_property
    def component_of_cell(self) -> IntArray:
        """Component number of each valid cell, in :attr:`cells` order."""
        comp = self.component_map
        return comp[self.cells[:, 0], self.cells[:, 1]].astype(np.int64)

    def padded_ids(self, pad: int) -> tuple[NDArray[np.int32], NDArray[np.bool_]]:
        """The grid with a border of ``pad`` cells, flattened: the number of each valid
        cell in :attr:`cells` order (-1 elsewhere) and the valid mask. A move of at most
        ``pad`` cells from a cell is then one offset, ``di * (n2 + 2 pad) + dj``, without
        bounds tests."""
        cache: dict[int, tuple[NDArray[np.int32], NDArray[np.bool_]]] = self.__dict__.setdefault(
            "_padded", {}
        )
        if pad not in cache:
            # int32: half the memory (a grid has fewer than 2^31 cells)
            ids = np.full(tuple(k + 2 * pad for k in self.valid.shape), -1, dtype=np.int32)
            ids[self.cells[:, 0] + pad, self.cells[:, 1] + pad] = np.arange(self.cells.shape[0])
            cache[pad] = (ids.ravel(), ids.ravel() >= 0)
        return cache[pad]

    @cached_property
    def near_valid_padded(self) -> NDArray[np.bool_]:
        """Valid cells and their 8 neighbours, on the grid with a border of one cell
        (which is not), flattened."""
        from scipy import ndimage

        near = ndimage.binary_dilation(self.valid, structure=EIGHT)
        return np.pad(near, 1).ravel()


def holes(region: ValidRegion) -> tuple[int, dict[int, list[int]]]:
    """The holes of a region: their number and, per component, the sizes of its holes."""
    from scipy import ndimage

    valid = region.valid
    n2 = valid.shape[1]
    comp = region.component_map
    four = ndimage.generate_binary_structure(2, 1)
    holes_lab, nholes_raw = ndimage.label(~valid, structure=four)
    border = set(
        np.unique(
            np.concatenate([holes_lab[0], holes_lab[-1], holes_lab[:, 0], holes_lab[:, -1]])
        ).tolist()
    )
    # A hole is enclosed; the cell directly above its first cell (row-major order) is
    # valid (else it would belong to the hole) and lies in the surrounding component.
    labels_found, first = np.unique(holes_lab.ravel(), return_index=True)
    hole_sizes = np.bincount(holes_lab.ravel(), minlength=nholes_raw + 1)
    out: dict[int, list[int]] = {}
    count = 0
    for h, f in zip(labels_found.tolist(), first.tolist(), strict=True):
        if h == 0 or h in border:
            continue
        out.setdefault(int(comp.flat[f - n2]), []).append(int(hole_sizes[h]))
        count += 1
    return count, out


def region_summary(maps: MapSet) -> dict[str, Any]:
    """Label counts and area fractions per sheet, and the valid region's topology.

    Returns
    -------
    dict
        ``{"grid": [n1, n2], "cell_area_deg2": float, "sheets": {"+": {...}, "-": {...}}}``
        with, per sheet, ``labels`` (name -> count and area fraction), ``components``
        (list with cells, area in square degrees, bounding box, centroid, holes) and the
        totals ``n_components`` (isolated cells included), ``isolated_cells`` (the
        components of a single cell, which no planner move reaches or leaves) and
        ``n_holes``.
    """
    from scipy import ndimage

    n1, n2 = maps.shape
    total = n1 * n2
    t1, t2 = maps.theta1_deg, maps.theta2_deg
    res: dict[str, Any] = {
        "grid": [n1, n2],
        "cell_area_deg2": maps.cell_area_deg2,
        "theta1_deg": [float(t1[0]), float(t1[-1])],
        "theta2_deg": [float(t2[0]), float(t2[-1])],
        "sheets": {},
    }
    for sheet, sm in maps.sheets.items():
        labels = {}
        for code, name in LABEL_NAMES.items():
            cnt = int((sm.label == code).sum())
            labels[name] = {"label": code, "count": cnt, "area_fraction": cnt / total}
        region = sm.region
        comp, ncomp = region.component_map, region.n_components
        n_holes, holes_of = holes(region)
        components: list[dict[str, Any]] = []
        # per-component statistics without a pass over the grid per component
        cells = np.bincount(comp.ravel(), minlength=ncomp + 1)
        ii, jj = np.indices(comp.shape)
        sum_i = np.bincount(comp.ravel(), weights=ii.ravel(), minlength=ncomp + 1)
        sum_j = np.bincount(comp.ravel(), weights=jj.ravel(), minlength=ncomp + 1)
        boxes = ndimage.find_objects(comp)
        for k in range(1, ncomp + 1):
            box = boxes[k - 1]
            assert box is not None
            i0, i1 = box[0].start, box[0].stop - 1
            j0, j1 = box[1].start, box[1].stop - 1
            ci, cj = sum_i[k] / cells[k], sum_j[k] / cells[k]
            hs = holes_of.get(k, [])
            components.append(
                {
                    "id": k,
                    "cells": int(cells[k]),
                    "area_fraction": int(cells[k]) / total,
                    "area_deg2": int(cells[k]) * maps.cell_area_deg2,
                    "theta1_deg": [float(t1[i0]), float(t1[i1])],
                    "theta2_deg": [float(t2[j0]), float(t2[j1])],
                    "centroid_deg": [
                        float(np.interp(ci, np.arange(n1), t1)),
                        float(np.interp(cj, np.arange(n2), t2)),
                    ],
                    "holes": len(hs),
                    "hole_cells": int(sum(hs)),
                }
            )
        components.sort(key=lambda c: -int(c["cells"]))
        res["sheets"][str(sheet)] = {
            "labels": labels,
            "n_components": ncomp,
            "isolated_cells": int(np.count_nonzero(cells[1:] == 1)),
            "n_holes": n_holes,
            "components": components,
        }
    return res
