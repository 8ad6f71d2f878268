"""``dexplan map``: maps of labels and every quantity over the analysis window."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dexplan._io import OutputFolder, file_stems, output_folder
from dexplan.cli._common import (
    add_memory_check_argument,
    add_scene_argument,
    add_velocity_mu_arguments,
    check_command_memory,
    info,
    progress_callback,
    scene_from_args,
    write_json,
)
from dexplan.engine import backends
from dexplan.mechanics import SHEETS
from dexplan.model import Scene

__all__ = [
    "map_output_names",
    "quantity_ranges",
    "register",
    "run_map",
    "safe_name",
    "write_map_outputs",
]


def register(sub: argparse._SubParsersAction, common: list[argparse.ArgumentParser]) -> None:
    """Add ``map``."""
    m = sub.add_parser(
        "map",
        parents=common,
        help="maps of labels and every quantity over the analysis window",
        description="Compute every map on both sheets over the scene's analysis window and "
        "write maps.npz, summary.json and the figures into DIR.",
    )
    add_scene_argument(m)
    m.add_argument("--grid", type=int, default=None, help="points per axis (default: scene's)")
    add_velocity_mu_arguments(m)
    m.add_argument("--out", default="dexplan-map", metavar="DIR", help="output folder")
    m.add_argument(
        "--sheet",
        choices=[*SHEETS, "auto"],
        default="auto",
        help="sheet of the quantity figures (default: the one with the larger valid region)",
    )
    m.add_argument("--no-figures", action="store_true", help="write maps.npz and summary only")
    m.add_argument("--compress", action="store_true", help="compress maps.npz")
    m.add_argument(
        "--dtype",
        choices=["auto", "float64", "float32"],
        default="auto",
        help="storage of the float maps (default auto: float64 up to 512 x 512 points, "
        "float32 above; everything is computed in float64)",
    )
    m.add_argument(
        "--backend",
        choices=backends(),
        default="auto",
        help="map engine: the compiled kernels (numba), the NumPy reference, or auto "
        "(compiled for large grids when numba is installed)",
    )
    add_memory_check_argument(m)
    m.set_defaults(run=run_map)


# ----------------------------------------------------------------------------


def quantity_ranges(maps: Any) -> dict[str, Any]:
    """Min / max of every quantity over the valid region, per sheet (None if empty)."""
    out: dict[str, Any] = {}
    for s, sm in maps.sheets.items():
        v = sm.valid
        d: dict[str, Any] = {"valid_cells": int(v.sum())}

        def rng(a: np.ndarray, v: np.ndarray = v) -> Any:
            if not v.any():
                return None
            vals = a[v]
            fin = vals[np.isfinite(vals)]
            return {
                "min": float(fin.min()) if fin.size else None,
                "max": float(fin.max()) if fin.size else None,
                "unbounded_cells": int(np.isposinf(vals).sum()),
            }

        d["mu_max"] = rng(sm.mu_max)
        d["velocity_margin_deg"] = rng(sm.velocity_margin_deg)
        for i in range(sm.normal_forces.shape[-1]):
            d[f"normal_force[{maps.contact_label(i)}]"] = rng(sm.normal_forces[..., i])
        for j, name in enumerate(maps.finger_names):
            d[f"joint_torque[{name}]"] = rng(sm.joint_torques[..., j])
        out[s] = d
    return out


def _pick_sheet(maps: Any, choice: str) -> str:
    if choice in SHEETS:
        return choice
    counts = {s: int(sm.valid.sum()) for s, sm in maps.sheets.items()}
    return max(counts, key=lambda s: counts[s])


def safe_name(name: str) -> str:
    """``name`` with every character but letters, digits, "-" and "_" replaced by "_"."""
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name)


def _figure_names(contact_links: Sequence[str], finger_names: Sequence[str]) -> list[str]:
    """The per-contact and per-finger figure names, in contact then finger order."""
    return [f"contact_force_{stem}.png" for stem in file_stems(contact_links)] + [
        f"joint_torque_{stem}.png" for stem in file_stems(finger_names)
    ]


def map_output_names(
    contact_links: Sequence[str], finger_names: Sequence[str], *, figures: bool = True
) -> list[str]:
    """Every file ``dexplan map`` writes for a scene with these links and fingers.

    Commands check these names (:meth:`OutputFolder.check_names`) before computing.
    """
    names = ["maps.npz", "summary.json"]
    if figures:
        names += ["labels.png", "valid_region.png", "mu_max.png", "velocity_margin.png"]
        names += ["modes.png"]
        names += _figure_names(contact_links, finger_names)
    return names


def write_map_outputs(
    maps: Any,
    out: Path,
    *,
    sheet: str = "auto",
    figures: bool = True,
    compress: bool = False,
    scene: Scene | None = None,
    mode_map: Any = None,
) -> dict[str, Any]:
    """Write maps.npz, summary.json and (optionally) the figures into the folder ``out``;
    return the summary (its ``"files"``: the names written). ``mode_map`` (a
    :class:`~dexplan.maps.modes.ModeMap` of the same grid) is kept in maps.npz, counted in
    the summary under ``"modes"`` and drawn in modes.png."""
    from concurrent.futures import ThreadPoolExecutor

    from dexplan.maps import region_summary

    out.mkdir(parents=True, exist_ok=True)
    # Writing maps.npz is I/O and CRC work that releases the GIL: overlap it with the summary.
    with ThreadPoolExecutor(max_workers=1) as pool:
        extra = None if mode_map is None else mode_map.to_arrays()
        saving = pool.submit(maps.save, out / "maps.npz", compress=compress, extra=extra)
        summary = {
            "scene": maps.scene_name,
            "mu": maps.mu,
            "joint_velocity": maps.joint_velocity.tolist(),
            **region_summary(maps),
            "ranges_over_valid_region": quantity_ranges(maps),
        }
        if mode_map is not None:
            summary["modes"] = {
                "friction": mode_map.friction.tolist(),
                "joint_velocity": mode_map.joint_velocity.tolist(),
                "points": {s: mode_map.counts(s) for s in mode_map.sheets},
            }
        saving.result()
    write_json(out / "summary.json", summary)
    written = ["maps.npz", "summary.json"]
    if figures:
        from dexplan import plotting

        fig_sheet = _pick_sheet(maps, sheet)
        # the geometric limits the label and region figures draw: computed once, here
        _ = maps.structure
        figs: list[tuple[str, Any]] = [
            ("labels.png", plotting.plot_labels(maps)),
            ("valid_region.png", plotting.plot_valid_region(maps, sheet=fig_sheet)),
            ("mu_max.png", plotting.plot_quantity(maps, "mu_max", sheet=fig_sheet)),
            (
                "velocity_margin.png",
                plotting.plot_quantity(maps, "velocity_margin_deg", sheet=fig_sheet),
            ),
        ]
        if mode_map is not None:
            valid = {s: sm.valid for s, sm in maps.sheets.items()}
            figs.append(("modes.png", plotting.plot_mode_map(mode_map, valid=valid)))
        per_item = _figure_names(maps.contact_links, maps.finger_names)
        n_links = len(maps.contact_links)
        for i in range(n_links):
            figs.append(
                (
                    per_item[i],
                    plotting.plot_quantity(maps, "normal_force", sheet=fig_sheet, index=i),
                )
            )
        for j in range(len(maps.finger_names)):
            figs.append(
                (
                    per_item[n_links + j],
                    plotting.plot_quantity(maps, "joint_torque", sheet=fig_sheet, index=j),
                )
            )
        for fname, fig in figs:
            plotting.save_figure(fig, out / fname)
            written.append(fname)
        summary["figure_sheet"] = fig_sheet
    summary["files"] = written
    return summary


def run_map(args: argparse.Namespace) -> int:
    """Run ``dexplan map``."""
    from dexplan.maps import compute_maps
    from dexplan.maps.modes import compute_mode_map

    scene = scene_from_args(args)
    check_command_memory(args, scene, "map", dtype=args.dtype, figures=not args.no_figures)
    figures = not args.no_figures
    OutputFolder.check_names(
        map_output_names(
            [c.link for c in scene.contacts], [f.name for f in scene.fingers], figures=figures
        )
    )
    out = Path(args.out)
    with output_folder(out, command="map") as folder:
        cb, close = progress_callback(args, "map")
        try:
            maps = compute_maps(
                scene,
                grid=args.grid,
                mu=args.mu,
                joint_velocity=args.velocity,
                progress=cb,
                backend=args.backend,
                dtype=args.dtype,
            )
            mode_map = compute_mode_map(
                scene,
                grid=args.grid,
                mu=args.mu,
                joint_velocity=args.velocity,
                backend=args.backend,
            )
        finally:
            close()
        summary = write_map_outputs(
            maps,
            folder.path,
            sheet=args.sheet,
            figures=figures,
            compress=args.compress,
            mode_map=mode_map,
        )
    n1, n2 = maps.shape
    info(args, f"map of scene {scene.name!r}: {n1} x {n2} grid, both sheets -> {out}/")
    for s, d in summary["sheets"].items():
        valid = d["labels"]["valid"]
        info(
            args,
            f"  sheet {s}: valid {valid['count']} cells ({100 * valid['area_fraction']:.2f} %), "
            f"{d['n_components']} component(s), {d['n_holes']} hole(s)",
        )
    info(args, "  wrote " + ", ".join(summary["files"]))
    return 0
