"""``dexplan demo``: the main job on the built-in default scene."""

from __future__ import annotations

import argparse
import importlib.util
import shutil
from functools import partial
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
from dexplan.cli._figures import FigureBatch, FigureJob, figure_job
from dexplan.cli.map_cmd import write_map_outputs
from dexplan.maps import MapSet
from dexplan.mechanics import LABEL_NAMES, analyse
from dexplan.model import Scene, default_scene
from dexplan.planning import Plan

#: Configurations drawn by the demo: the worked example of docs/mechanics.md on both sheets
#: (valid on "+", unstable on "-") and one outside the solvable set.
DEMO_DRAWINGS = (
    ("draw_valid.png", (105.0, 75.0), "+"),
    ("draw_unstable.png", (105.0, 75.0), "-"),
    ("draw_infeasible.png", (70.0, 130.0), "+"),
)


#: Equal friction of the demo's contact-mode map (modes.png, the explorer's mode layer).
DEMO_MODE_MU = 0.5

#: The animation of the demo's chosen plan (the mu plan of plan.json): a GIF, and an MP4
#: where ffmpeg is installed; the frames of ``dexplan animate``'s defaults.
DEMO_ANIMATION = "plan.gif"
DEMO_MOVIE = "plan.mp4"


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


def _animation_job(scene: Scene, maps: MapSet, path: Plan, *, movie: bool) -> FigureJob:
    """plan.gif (and plan.mp4) of the demo's chosen plan, from the same frames."""

    def write(gif: Path) -> object:
        from dexplan.plotting.animate import save_animations

        outs = [gif, gif.with_name(DEMO_MOVIE)] if movie else [gif]
        return save_animations(scene, path, outs, maps=maps)

    # the costliest job by far (~120 frames): started first
    return FigureJob(DEMO_ANIMATION, write, cost=8.0, also=(DEMO_MOVIE,) if movie else ())


def _animation_line(path: Plan, movie: bool) -> str:
    from dexplan.plotting.animate import DEFAULT_FPS, frame_indices

    frames = int(frame_indices(path).size)
    files = f"{DEMO_ANIMATION} and {DEMO_MOVIE}" if movie else DEMO_ANIMATION
    note = "" if movie else " (plan.mp4 too where ffmpeg is installed)"
    return (
        f"  {files}: the {path.objective} plan executed, {frames} frames at {DEFAULT_FPS} fps "
        f"({frames / DEFAULT_FPS:.1f} s){note}"
    )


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
        # The drawings, the plan's figures and its animation are written by worker
        # processes (dexplan.cli._figures) while this one writes the maps' figures and
        # the explorer page.
        batch = FigureBatch(folder.path)
        drawn = []
        for fname, theta_deg, sheet in DEMO_DRAWINGS:
            r = analyse(scene, np.radians(theta_deg), sheet=sheet)
            drawn.append(
                batch.add(figure_job(fname, partial(plotting.draw_configuration, scene, r)))
            )
        plan_summary = plan_cli.run_plan_demo(
            scene, folder.path, maps=maps, paths=paths, batch=batch
        )
        movie = shutil.which("ffmpeg") is not None
        chosen = paths["mu"]  # the plan of plan.json
        batch.add(_animation_job(scene, maps, chosen, movie=movie))
        plan_lines = [*plan_summary["lines"], _animation_line(chosen, movie)]
        with batch:
            batch.start()
            summary = write_map_outputs(maps, folder.path, scene=scene, mode_map=modes)
            explorer = importlib.util.find_spec("plotly") is not None  # the 'explore' extra
            if explorer:
                from dexplan.plotting.explorer import write_explorer

                write_explorer(
                    folder.path / "explorer.html",
                    scene,
                    maps,
                    list(paths.values()),
                    mode_map=modes,
                )
            batch.wait()
        files = [*summary["files"], *drawn, *plan_summary["files"]]
        files += [DEMO_ANIMATION, *([DEMO_MOVIE] if movie else [])]
        if explorer:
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
