"""``dexplan draw``: the hand and object at one configuration (paper figure 1)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dexplan.cli._common import (
    add_scene_argument,
    add_theta_argument,
    add_velocity_mu_arguments,
    info,
    scene_from_args,
)
from dexplan.mechanics import LABEL_NAMES, SHEETS, analyse

__all__ = ["register", "run_draw"]


def register(sub: argparse._SubParsersAction, common: list[argparse.ArgumentParser]) -> None:
    """Add ``draw``."""
    d = sub.add_parser(
        "draw",
        parents=common,
        help="draw the hand and object at one configuration (paper figure 1)",
    )
    add_scene_argument(d)
    add_theta_argument(d)
    d.add_argument("--sheet", choices=SHEETS, default="+", help="pose sheet (default +)")
    add_velocity_mu_arguments(d)
    d.add_argument(
        "--out",
        default="draw.png",
        metavar="FILE",
        help="output image; the suffix names the format: png (default), pdf, svg, jpg, ...",
    )
    d.set_defaults(run=run_draw)


# ----------------------------------------------------------------------------


def run_draw(args: argparse.Namespace) -> int:
    """Run ``dexplan draw``."""
    from dexplan import plotting
    from dexplan.plotting._common import figure_format

    figure_format(args.out, "--out")  # an unknown suffix fails before any work
    scene = scene_from_args(args)
    theta = np.radians(np.asarray(args.theta, dtype=np.float64))
    r = analyse(scene, theta, sheet=args.sheet, mu=args.mu, joint_velocity=args.velocity)
    fig = plotting.draw_configuration(scene, r)
    path = plotting.save_figure(fig, Path(args.out))
    info(args, f"{LABEL_NAMES[int(r.label)]} configuration on sheet {args.sheet} -> {path}")
    return 0
