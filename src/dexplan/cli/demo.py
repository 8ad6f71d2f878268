"""``dexplan demo``: the main job on the built-in default scene."""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path
from typing import Any

import numpy as np

from dexplan._io import output_folder
from dexplan.cli._common import (
    add_memory_check_argument,
    check_command_memory,
    info,
    progress_callback,
)
from dexplan.cli.map_cmd import write_map_outputs
from dexplan.mechanics import LABEL_NAMES, analyse
from dexplan.model import default_scene

#: Configurations drawn by the demo: the worked example of docs/mechanics.md on both sheets
#: (valid on "+", unstable on "-") and one outside the solvable set.
DEMO_DRAWINGS = (
    ("draw_valid.png", (105.0, 75.0), "+"),
    ("draw_unstable.png", (105.0, 75.0), "-"),
    ("draw_infeasible.png", (70.0, 130.0), "+"),
)


#: Equal friction of the demo's contact-mode map (modes.png, the explorer's mode layer).
DEMO_MODE_MU = 0.5


def register(sub: argparse._SubParsersAction, common: list[argparse.ArgumentParser]) -> None:
    """Add ``dexplan demo``."""
    p = sub.add_parser(
        "demo",
        parents=common,
        help="the main job on the built-in default scene",
        description="Maps, figures, drawings and a printed summary for the default scene "
        "(the paper's figure 1), written into DIR.",
    )
    p.add_argument("--out", default="dexplan-demo", metavar="DIR", help="output folder")
    p.add_argument("--grid", type=int, default=None, help="points per axis (default: scene's)")
    add_memory_check_argument(p)
    p.set_defaults(run=run)


def _range_line(name: str, r: Any, unit: str = "") -> str:
    if r is None:
        return f"    {name:<34} (no valid cells)"
    lo = "-" if r["min"] is None else f"{r['min']:.4g}"
    hi = "-" if r["max"] is None else f"{r['max']:.4g}"
    extra = f"  ({r['unbounded_cells']} cells unbounded)" if r.get("unbounded_cells") else ""
    return f"    {name:<34} {lo:>10} .. {hi:<10} {unit}{extra}"


def run(args: argparse.Namespace) -> int:
    """Run ``dexplan demo``."""
    from dexplan import plotting
    from dexplan.cli import plan as plan_cli
    from dexplan.maps import compute_maps
    from dexplan.maps.modes import compute_mode_map

    scene = default_scene()
    check_command_memory(args, scene, "demo")
    out = Path(args.out)
    # Everything is computed before anything is written, and written as one set: a plan
    # that fails (no valid cell on a coarse --grid) leaves the folder as it was.
    with output_folder(out, command="demo") as folder:
        cb, close = progress_callback(args, "demo map")
        try:
            maps = compute_maps(scene, grid=args.grid, progress=cb)
        finally:
            close()
        paths = plan_cli.plan_demo_paths(scene, maps)
        # the contact modes at equal mu = DEMO_MODE_MU in the nominal direction: above mu_max
        # on (nearly) all of the valid region, so modes.png and the page show what happens
        # beyond it
        modes = compute_mode_map(scene, grid=args.grid, mu=DEMO_MODE_MU)
        summary = write_map_outputs(maps, folder.path, scene=scene, mode_map=modes)
        files = list(summary["files"])
        for fname, theta_deg, sheet in DEMO_DRAWINGS:
            r = analyse(scene, np.radians(theta_deg), sheet=sheet)
            plotting.save_figure(plotting.draw_configuration(scene, r), folder.path / fname)
            files.append(fname)
        plan_summary = plan_cli.run_plan_demo(scene, folder.path, maps=maps, paths=paths)
        files.extend(plan_summary["files"])
        plan_lines = list(plan_summary["lines"])
        if importlib.util.find_spec("plotly") is not None:  # the optional 'explore' extra
            from dexplan.plotting.explorer import write_explorer

            write_explorer(
                folder.path / "explorer.html", scene, maps, list(paths.values()), mode_map=modes
            )
            files.append("explorer.html")
        else:
            plan_lines.append(
                "  (explorer.html skipped: pip install 'dexplan[explore]' for the interactive page)"
            )

    n1, n2 = maps.shape
    print(f"dexplan demo: scene {scene.name!r}, {n1} x {n2} grid, both sheets -> {out}/")
    for s, d in summary["sheets"].items():
        v = d["labels"]["valid"]
        big = [c for c in d["components"] if c["cells"] >= max(2, 0.01 * v["count"])]
        small = len(d["components"]) - len(big)
        comps = "; ".join(
            f"{c['cells']} cells spanning theta1 {c['theta1_deg'][0]:.0f}-{c['theta1_deg'][1]:.0f},"
            f" theta2 {c['theta2_deg'][0]:.0f}-{c['theta2_deg'][1]:.0f} deg"
            for c in big[:3]
        )
        if small:
            comps += f"{'; ' if comps else ''}{small} fragment(s) under 1 % of the valid cells"
        print(
            f"  sheet {s}: {v['count']} valid cells ({100 * v['area_fraction']:.2f} % of the "
            f"window), {d['n_components']} component(s), {d['n_holes']} hole(s)"
            + (f": {comps}" if comps else "")
        )
    fs = summary.get("figure_sheet", "+")
    rng = summary["ranges_over_valid_region"][fs]
    print(
        f"  ranges over the valid region of sheet {fs} (mu = 0, joint velocity "
        f"({maps.joint_velocity[0]:.3f}, {maps.joint_velocity[1]:.3f})):"
    )
    print(_range_line("mu_max", rng["mu_max"]))
    print(_range_line("velocity margin", rng["velocity_margin_deg"], "deg"))
    for key, val in rng.items():
        if key.startswith("normal_force["):
            print(_range_line("normal force, " + key[13:-1], val, "N"))
    for key, val in rng.items():
        if key.startswith("joint_torque["):
            print(_range_line("joint torque, " + key[13:-1], val, "N m"))
    for fname, theta_deg, sheet in DEMO_DRAWINGS:
        r = analyse(scene, np.radians(theta_deg), sheet=sheet)
        print(
            f"  {fname}: theta = ({theta_deg[0]:g}, {theta_deg[1]:g}) deg, sheet {sheet}: "
            f"{LABEL_NAMES[int(r.label)]}"
        )
    for line in plan_lines:
        print(line)
    info(args, "  files: " + ", ".join(files))
    return 0
