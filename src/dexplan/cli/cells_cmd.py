"""``dexplan cells``: every contact formation's valid cells and the transitions between them."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from dexplan._io import OutputFolder, output_folder
from dexplan.cli._common import (
    add_scene_argument,
    info,
    json_text,
    progress_callback,
    scene_from_args,
    write_json,
)
from dexplan.mechanics import SHEETS

__all__ = ["CELLS_FILES", "cells_document", "cells_table", "register", "run_cells"]

#: The files ``dexplan cells --out DIR`` writes.
CELLS_FILES = ("cells.json", "atlas.png", "formation_graph.png")


def register(sub: argparse._SubParsersAction, common: list[argparse.ArgumentParser]) -> None:
    """Add ``cells``."""
    p = sub.add_parser(
        "cells",
        parents=common,
        help="every contact formation's valid cells and the transitions between them",
        description="A formation says which object vertex touches each contact link (the "
        "scene's own contacts are one). For every formation: its valid cells on both "
        "sheets over the scene's window; for every pair of formations that differ in one "
        "contact by neighbouring vertices: the edge-flush curve where the grasp can pass "
        "from one to the other, located on the grid lines to 1e-9 deg, and where it is "
        "valid on both sides. Formation labels list the 1-based vertices in the scene's "
        "contact order ('1-5-3').",
    )
    add_scene_argument(p)
    p.add_argument("--grid", type=int, default=None, help="points per axis (default: scene's)")
    p.add_argument("--json", action="store_true", help="print the JSON document")
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="also write cells.json, atlas.png and formation_graph.png into DIR",
    )
    p.set_defaults(run=run_cells)


# ----------------------------------------------------------------------------


def _sheet_names(ordinals: Any) -> list[str | None]:
    return [str(SHEETS[int(o)]) if int(o) >= 0 else None for o in ordinals]


def cells_document(atlas: Any) -> dict[str, Any]:
    """The ``dexplan cells --json`` document of a :class:`~dexplan.formations.CellAtlas`.

    Keys
    ----
    ``scene``, ``grid`` ([n1, n2]), ``window_deg`` ({"theta1": [lo, hi], "theta2": ...}),
    ``contact_links`` (the scene's contact order);
    ``formations``
        Every formation (the scene's own first), each ``{"contacts": [[vertex (1-based),
        link], ...], "label": "1-5-3", "own": bool, "sheets": {"+": {"valid_cells",
        "area_fraction", "components"}, "-": {...}}}``.
    ``transitions``
        The transitions with valid flush points only (a flush curve where the grasp is
        nowhere valid on both sides is no way between formations; ``counts`` says how many
        were left out), each ``{"from": i, "to": j}`` (indices into ``formations``),
        ``"link"``, ``"contact"`` (0-based index in the scene's contact order), ``"edge":
        [a, b]`` (1-based vertices: a on the link in "from", b in "to"),
        ``"valid_length_deg"``, ``"valid_points"`` (count), ``"points": [[t1, t2], ...]``
        (the valid flush points, degrees, ordered along the curve) and ``"sheets": [[s_from,
        s_to], ...]`` (each point's sheet of each formation), ``"sheet_pairs"`` (the
        distinct ones with their counts).
    ``counts``
        ``formations``, ``formations_with_valid_cells``, ``transitions_located`` (flush
        curves found near a valid region), ``transitions_valid`` (listed),
        ``transitions_without_valid_points`` (left out).
    """
    scene = atlas.scene
    npts = atlas.theta1_deg.size * atlas.theta2_deg.size
    formations = []
    for k, (f, r) in enumerate(zip(atlas.formations, atlas.regions, strict=True)):
        sheets = {}
        for s in SHEETS:
            n = r.valid_cells(str(s))
            sheets[str(s)] = {
                "valid_cells": n,
                "area_fraction": n / npts,
                "components": int(r.components[str(s)]),
            }
        formations.append(
            {"contacts": f.to_list(), "label": f.label, "own": k == 0, "sheets": sheets}
        )
    transitions = []
    for t in atlas.transitions:
        if not t.valid.any():
            continue
        src = _sheet_names(t.source_sheet[t.valid])
        tgt = _sheet_names(t.target_sheet[t.valid])
        pairs: dict[tuple[Any, Any], int] = {}
        for p in zip(src, tgt, strict=True):
            pairs[p] = pairs.get(p, 0) + 1
        transitions.append(
            {
                "from": t.source,
                "to": t.target,
                "from_label": atlas.formations[t.source].label,
                "to_label": atlas.formations[t.target].label,
                "link": t.link,
                "contact": t.contact,
                "edge": [t.edge[0] + 1, t.edge[1] + 1],
                "valid_length_deg": float(t.valid_length_deg),
                "valid_points": int(t.valid.sum()),
                "points": np.asarray(t.valid_points).tolist(),
                "sheets": [[a, b] for a, b in zip(src, tgt, strict=True)],
                "sheet_pairs": [{"from": a, "to": b, "points": n} for (a, b), n in pairs.items()],
            }
        )
    n_valid_f = sum(1 for r in atlas.regions if r.any_valid)
    return {
        "scene": scene.name,
        "grid": [int(atlas.theta1_deg.size), int(atlas.theta2_deg.size)],
        "window_deg": {
            "theta1": [float(atlas.theta1_deg[0]), float(atlas.theta1_deg[-1])],
            "theta2": [float(atlas.theta2_deg[0]), float(atlas.theta2_deg[-1])],
        },
        "contact_links": [c.link for c in scene.contacts],
        "formations": formations,
        "transitions": transitions,
        "counts": {
            "formations": len(formations),
            "formations_with_valid_cells": n_valid_f,
            "transitions_located": len(atlas.transitions),
            "transitions_valid": len(transitions),
            "transitions_without_valid_points": len(atlas.transitions) - len(transitions),
        },
    }


def cells_table(doc: dict[str, Any]) -> str:
    """The text output of ``dexplan cells``: formations with valid cells, then transitions."""
    links = doc["contact_links"]
    c = doc["counts"]
    n1, n2 = doc["grid"]
    lines = [
        f"scene {doc['scene']!r}: {c['formations']} formations (vertex on "
        f"{', '.join(links)}), {c['formations_with_valid_cells']} with valid cells on the "
        f"{n1} x {n2} grid",
        "",
        f"  {'#':>3}  {'formation':<11} {'valid +':>9} {'%':>6} {'comp':>4}   "
        f"{'valid -':>9} {'%':>6} {'comp':>4}",
    ]
    for i, f in enumerate(doc["formations"]):
        if not any(s["valid_cells"] for s in f["sheets"].values()):
            continue
        row = f"  {i:>3}  {f['label'] + (' *' if f['own'] else ''):<11}"
        for s in SHEETS:
            d = f["sheets"][str(s)]
            row += f" {d['valid_cells']:>9} {100 * d['area_fraction']:>6.2f} {d['components']:>4}  "
        lines.append(row.rstrip())
    lines.append("  (* the scene's own formation; comp: connected components)")
    lines.append("")
    if not doc["transitions"]:
        lines.append("  no transition with valid flush points")
    else:
        lines.append(
            f"  {'from':<7} {'to':<7} {'link':<12} {'edge':<6} {'sheets':<8} "
            f"{'valid len':>9}  theta1 range (deg)   theta2 range (deg)"
        )
        for t in doc["transitions"]:
            p = np.asarray(t["points"])
            sh = ",".join(f"{a}{b}" for a, b in {(q["from"], q["to"]) for q in t["sheet_pairs"]})
            lines.append(
                f"  {t['from_label']:<7} {t['to_label']:<7} {t['link']:<12} "
                f"{t['edge'][0]}-{t['edge'][1]:<4} {sh:<8} {t['valid_length_deg']:>9.2f}  "
                f"{p[:, 0].min():7.2f} .. {p[:, 0].max():7.2f}   "
                f"{p[:, 1].min():7.2f} .. {p[:, 1].max():7.2f}"
            )
    if c["transitions_without_valid_points"]:
        lines.append(
            f"  ({c['transitions_without_valid_points']} more flush curves near valid regions "
            "are nowhere valid on both sides)"
        )
    return "\n".join(lines)


def run_cells(args: argparse.Namespace) -> int:
    """Run ``dexplan cells``."""
    from dexplan.formations import cell_atlas

    scene = scene_from_args(args)
    out = None if args.out is None else Path(args.out)
    if out is not None:
        OutputFolder.check_names(CELLS_FILES)
    cb, close = progress_callback(args, "cells")
    try:
        atlas = cell_atlas(scene, grid=args.grid, progress=cb)
    finally:
        close()
    doc = cells_document(atlas)
    if out is not None:
        from dexplan import plotting

        with output_folder(out, command="cells") as folder:
            write_json(folder.path / "cells.json", doc)
            plotting.save_figure(plotting.plot_cell_atlas(atlas), folder.path / "atlas.png")
            plotting.save_figure(
                plotting.plot_formation_graph(atlas), folder.path / "formation_graph.png"
            )
    if args.json:
        print(json_text(doc), end="")
    else:
        print(cells_table(doc))
        if out is not None:
            info(args, f"  wrote {', '.join(CELLS_FILES)} -> {out}/")
    return 0
