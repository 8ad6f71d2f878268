"""``dexplan point``, ``dexplan map`` and ``dexplan draw``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from dexplan.cli._common import (
    add_scene_argument,
    add_theta_argument,
    add_velocity_mu_arguments,
    info,
    json_text,
    progress_callback,
    scene_from_args,
    write_json,
)
from dexplan.mechanics import SHEETS
from dexplan.mechanics import LABEL_NAMES, GraspAnalysis, analyse
from dexplan.model import Scene

__all__ = ["point_document", "quantity_ranges", "register", "write_map_outputs"]


def register(sub: argparse._SubParsersAction, common: list[argparse.ArgumentParser]) -> None:
    """Add ``point``, ``map`` and ``draw``."""
    p = sub.add_parser(
        "point",
        parents=common,
        help="everything known at one configuration, both sheets",
        description="Pose, label, det W_n, contact points, forces, sliding velocities, "
        "mu_max, velocity margin and joint torques at one configuration, on both sheets.",
    )
    add_scene_argument(p)
    add_theta_argument(p)
    add_velocity_mu_arguments(p)
    p.add_argument("--json", action="store_true", help="print a JSON document")
    p.set_defaults(run=run_point)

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
        choices=["+", "-", "auto"],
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
        choices=["auto", "numpy", "compiled"],
        default="auto",
        help="map engine: the compiled kernel (numba), the NumPy reference path, or auto "
        "(compiled for large grids when numba is installed)",
    )
    m.set_defaults(run=run_map)

    d = sub.add_parser(
        "draw",
        parents=common,
        help="draw the hand and object at one configuration (paper figure 1)",
    )
    add_scene_argument(d)
    add_theta_argument(d)
    d.add_argument("--sheet", choices=["+", "-"], default="+", help="pose sheet (default +)")
    add_velocity_mu_arguments(d)
    d.add_argument("--out", default="draw.png", metavar="FILE.png", help="output PNG")
    d.set_defaults(run=run_draw)


# ----------------------------------------------------------------------------
# point
# ----------------------------------------------------------------------------


def _sheet_document(r: GraspAnalysis) -> dict[str, Any]:
    solvable = bool(r.solvable)
    label = int(r.label)

    def val(x: Any) -> Any:
        return x if solvable else None

    pose = [float(r.pose[0]), float(r.pose[1]), float(np.degrees(r.pose[2]))]
    return {
        "solvable": solvable,
        "label": label,
        "label_name": LABEL_NAMES[label],
        "pose": val(pose),
        "det_wn": val(float(r.det_wn)),
        "contact_points": val(r.contact_points.tolist()),
        "normal_forces": val(r.normal_forces.tolist()),
        "frictionless_normal_forces": val(r.frictionless_normal_forces.tolist()),
        "tangential_forces": val(r.tangential_forces.tolist()),
        "contact_force_magnitudes": val(np.hypot(r.normal_forces, r.tangential_forces).tolist()),
        "xi": val(r.xi.tolist()),
        "mu_max": val(float(r.mu_max)),
        "velocity_margin_deg": val(float(r.velocity_margin_deg)),
        "joint_torques": val(r.joint_torques.tolist()),
    }


def point_document(
    scene: Scene,
    theta_deg: tuple[float, float],
    *,
    mu: float = 0.0,
    joint_velocity: tuple[float, float] | None = None,
) -> dict[str, Any]:
    """The ``dexplan point --json`` document (infinite mu_max becomes null in JSON)."""
    theta = np.radians(np.asarray(theta_deg, dtype=np.float64))
    vel = scene.window.nominal_joint_velocity if joint_velocity is None else joint_velocity
    sheets = {s: analyse(scene, theta, sheet=s, mu=mu, joint_velocity=vel) for s in SHEETS}
    unit = sheets["+"].joint_velocity
    return {
        "scene": scene.name,
        "theta_deg": [float(t) for t in theta_deg],
        "mu": float(mu),
        "joint_velocity": [float(v) for v in vel],
        "joint_velocity_unit": unit.tolist(),
        "fingers": [f.name for f in scene.fingers],
        "contacts": [{"vertex": c.vertex + 1, "link": c.link} for c in scene.contacts],
        "sheets": {s: _sheet_document(r) for s, r in sheets.items()},
    }


def _fmt(x: Any, nd: int = 4) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        if np.isinf(x):
            return "inf"
        return f"{x:.{nd}f}"
    return str(x)


def _point_table(doc: dict[str, Any]) -> str:
    lines = [
        f"scene {doc['scene']!r}   theta = ({doc['theta_deg'][0]:g}, {doc['theta_deg'][1]:g}) deg"
        f"   mu = {doc['mu']:g}   joint velocity = ({doc['joint_velocity'][0]:g}, "
        f"{doc['joint_velocity'][1]:g})",
    ]
    for s, d in doc["sheets"].items():
        lines.append("")
        lines.append(f"sheet {s}: label {d['label']} {d['label_name']}")
        if not d["solvable"]:
            lines.append("  no pose on this sheet for these joint angles")
            continue
        x, y, phi = d["pose"]
        mm = d["mu_max"]
        mm_s = "unbounded" if mm is None else f"{mm:.4f}"
        lines.append(
            f"  pose x = {x:.4f}, y = {y:.4f}, phi = {phi:.3f} deg   det W_n = {d['det_wn']:+.4f}"
        )
        lines.append(f"  mu_max = {mm_s}   velocity margin = {d['velocity_margin_deg']:.3f} deg")
        lines.append(
            "  torques ("
            + ", ".join(doc["fingers"])
            + ") = ("
            + ", ".join(f"{t:.4f}" for t in d["joint_torques"])
            + ")"
        )
        lines.append(f"  {'contact':<22} {'point':>20} {'c_n':>10} {'c_t':>10} {'xi':>10}")
        for i, c in enumerate(doc["contacts"]):
            # round, then + 0.0, so that tiny negatives do not print as "-0.0000"
            px, py = (round(v, 4) + 0.0 for v in d["contact_points"][i])
            cn, ct, xi = (
                round(d[k][i], 4) + 0.0 for k in ("normal_forces", "tangential_forces", "xi")
            )
            lines.append(
                f"  {'vertex ' + str(c['vertex']) + ' on ' + c['link']:<22} "
                f"{f'({px:.4f}, {py:.4f})':>20} {cn:>10.4f} {ct:>10.4f} {xi:>10.4f}"
            )
    return "\n".join(lines)


def run_point(args: argparse.Namespace) -> int:
    """Run ``dexplan point``."""
    scene = scene_from_args(args)
    doc = point_document(
        scene,
        (args.theta[0], args.theta[1]),
        mu=args.mu,
        joint_velocity=None if args.velocity is None else tuple(args.velocity),
    )
    if args.json:
        print(json_text(doc), end="")
    else:
        print(_point_table(doc))
    return 0


# ----------------------------------------------------------------------------
# map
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
    if choice in ("+", "-"):
        return choice
    counts = {s: int(sm.valid.sum()) for s, sm in maps.sheets.items()}
    return max(counts, key=lambda s: counts[s])


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name)


def write_map_outputs(
    maps: Any,
    out: Path,
    *,
    sheet: str = "auto",
    figures: bool = True,
    compress: bool = False,
    scene: Scene | None = None,
) -> dict[str, Any]:
    """Write maps.npz, summary.json and (optionally) the figures; return the summary."""
    from concurrent.futures import ThreadPoolExecutor

    from dexplan.maps import region_summary

    out.mkdir(parents=True, exist_ok=True)
    # Writing maps.npz is I/O and CRC work that releases the GIL: overlap it with the summary.
    with ThreadPoolExecutor(max_workers=1) as pool:
        saving = pool.submit(maps.save, out / "maps.npz", compress=compress)
        summary = {
            "scene": maps.scene_name,
            "mu": maps.mu,
            "joint_velocity": maps.joint_velocity.tolist(),
            **region_summary(maps),
            "ranges_over_valid_region": quantity_ranges(maps),
        }
        saving.result()
    write_json(out / "summary.json", summary)
    written = ["maps.npz", "summary.json"]
    if figures:
        from dexplan import plotting

        fig_sheet = _pick_sheet(maps, sheet)
        figs: list[tuple[str, Any]] = [
            ("labels.png", plotting.plot_labels(maps)),
            ("valid_region.png", plotting.plot_valid_region(maps, sheet=fig_sheet)),
            ("mu_max.png", plotting.plot_quantity(maps, "mu_max", sheet=fig_sheet)),
            (
                "velocity_margin.png",
                plotting.plot_quantity(maps, "velocity_margin_deg", sheet=fig_sheet),
            ),
        ]
        for i, link in enumerate(maps.contact_links):
            figs.append(
                (
                    f"contact_force_{_safe(link)}.png",
                    plotting.plot_quantity(maps, "normal_force", sheet=fig_sheet, index=i),
                )
            )
        for j, name in enumerate(maps.finger_names):
            figs.append(
                (
                    f"joint_torque_{_safe(name)}.png",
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

    scene = scene_from_args(args)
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
    finally:
        close()
    out = Path(args.out)
    summary = write_map_outputs(
        maps, out, sheet=args.sheet, figures=not args.no_figures, compress=args.compress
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


# ----------------------------------------------------------------------------
# draw
# ----------------------------------------------------------------------------


def run_draw(args: argparse.Namespace) -> int:
    """Run ``dexplan draw``."""
    from dexplan import plotting

    scene = scene_from_args(args)
    theta = np.radians(np.asarray(args.theta, dtype=np.float64))
    r = analyse(scene, theta, sheet=args.sheet, mu=args.mu, joint_velocity=args.velocity)
    fig = plotting.draw_configuration(scene, r)
    path = plotting.save_figure(fig, Path(args.out))
    info(args, f"{LABEL_NAMES[int(r.label)]} configuration on sheet {args.sheet} -> {path}")
    return 0
