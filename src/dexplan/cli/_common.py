"""Helpers shared by the subcommands: scene arguments, progress, JSON, number formatting."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from dexplan._io import write_text_atomic
from dexplan.model import Scene, default_scene, load_scene

__all__ = [
    "add_contacts_argument",
    "add_memory_check_argument",
    "add_mu_argument",
    "add_scene_argument",
    "add_start_goal_arguments",
    "add_theta_argument",
    "add_velocity_argument",
    "add_velocity_mu_arguments",
    "check_command_memory",
    "finite_float",
    "fmt_mu",
    "info",
    "json_text",
    "jsonable",
    "progress_callback",
    "scene_from_args",
    "write_json",
]


def finite_float(text: str) -> float:
    """An argparse ``type``: a finite float (``inf`` and ``nan`` are refused).

    argparse names the option in its one-line error: ``argument --theta: must be a
    finite number, got '-inf'``.
    """
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def add_scene_argument(p: argparse.ArgumentParser) -> None:
    """The optional positional SCENE (a TOML file; default: the built-in scene)."""
    p.add_argument(
        "scene",
        nargs="?",
        metavar="SCENE",
        help="scene file (TOML); default: the built-in default scene",
    )


def add_theta_argument(
    p: argparse.ArgumentParser,
    *,
    name: str = "--theta",
    required: bool = True,
    help: str = "joint angles in degrees (T1: first finger listed in the scene)",
) -> None:
    """``--theta T1 T2`` in degrees (default None when not required)."""
    p.add_argument(
        name,
        nargs=2,
        type=finite_float,
        metavar=("T1", "T2"),
        required=required,
        default=None,
        help=help,
    )


def add_start_goal_arguments(
    p: argparse.ArgumentParser, *, required: bool = True, help_prefix: str = ""
) -> None:
    """``--start T1 T2`` and ``--goal T1 T2`` in degrees."""
    for name, what in (("--start", "initial grasp"), ("--goal", "goal grasp")):
        p.add_argument(
            name,
            nargs=2,
            type=finite_float,
            metavar=("T1", "T2"),
            required=required,
            default=None,
            help=f"{help_prefix}joint angles of the {what} in degrees",
        )


class _FrictionAction(argparse.Action):
    """``--mu M`` (every contact) or ``--mu M1 M2 M3`` (one per contact, scene order):
    stores a float or a list of finite floats."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        vals = [float(v) for v in values]  # ranges are checked where they are used
        setattr(namespace, self.dest, vals[0] if len(vals) == 1 else vals)


def add_mu_argument(
    p: argparse.ArgumentParser, *, what: str = "contact forces and joint torques"
) -> None:
    """``--mu M`` or ``--mu M1 .. Mk``: one friction coefficient, or one per contact."""
    p.add_argument(
        "--mu",
        nargs="+",
        type=finite_float,
        action=_FrictionAction,
        default=None,
        metavar="MU",
        help=f"friction coefficient for {what}: one for every contact, or one per contact "
        "in the scene's contact order (default: the scene's [friction], else 0)",
    )


def fmt_mu(mu: Any) -> str:
    """A friction value for a line of text: ``0.3``, or ``(0.1, 0.5, 0.3)`` per contact.

    >>> fmt_mu(0.3), fmt_mu([0.1, 0.5, 0.3]), fmt_mu([0.2, 0.2, 0.2])
    ('0.3', '(0.1, 0.5, 0.3)', '0.2')
    """
    a = np.atleast_1d(np.asarray(mu, dtype=np.float64))
    if a.size == 1 or bool(np.all(a == a[0])):
        return f"{float(a[0]):g}"
    return "(" + ", ".join(f"{float(v):g}" for v in a) + ")"


def add_velocity_argument(
    p: argparse.ArgumentParser,
    *,
    help: str = "joint-velocity direction (default: the scene's nominal_joint_velocity)",
) -> None:
    """``--velocity V1 V2``: a joint-velocity direction (default None: the scene's)."""
    p.add_argument(
        "--velocity",
        nargs=2,
        type=finite_float,
        metavar=("V1", "V2"),
        default=None,
        help=help,
    )


def add_velocity_mu_arguments(p: argparse.ArgumentParser) -> None:
    """``--mu`` and ``--velocity``."""
    add_mu_argument(p)
    add_velocity_argument(p)


def add_contacts_argument(
    p: argparse.ArgumentParser, *, help: str, name: str = "--goal-contacts"
) -> None:
    """``--goal-contacts V1 .. Vk`` (or ``name``): an object vertex (1-based) per contact
    link, in the scene's contact order (default None)."""
    p.add_argument(name, nargs="+", type=int, default=None, metavar="V", help=help)


def add_memory_check_argument(p: argparse.ArgumentParser) -> None:
    """``--no-memory-check``: go ahead even if the memory estimate does not fit."""
    p.add_argument(
        "--no-memory-check",
        action="store_true",
        help="go ahead even if the estimated peak memory exceeds the available memory",
    )


def check_command_memory(
    args: argparse.Namespace,
    scene: Scene,
    command: str,
    *,
    dtype: Any = "auto",
    figures: bool = True,
    plans: int = 1,
) -> None:
    """Refuse a command whose estimated peak memory does not fit, before any work.

    The grid is the effective one: ``--grid`` if given, else the one of ``--maps`` (a
    maps.npz, from its header) if given, else the scene's ``analysis.grid``. Nothing
    happens with ``--no-memory-check``.

    Raises
    ------
    dexplan.errors.MemoryLimitError
        One line: the work, the memory it needs, the memory available, what to do.
    """
    if getattr(args, "no_memory_check", False):
        return
    from dexplan.maps import memory

    grid = getattr(args, "grid", None)
    shape: tuple[int, int] | None = None
    if grid is not None:
        shape, where = (int(grid), int(grid)), f"--grid {grid}"
    elif getattr(args, "maps", None) is not None:
        shape = memory.npz_grid_shape(args.maps)
        where = f"--maps {args.maps}"
    if shape is None:
        n = int(scene.window.grid)
        shape, where = (n, n), f"analysis.grid = {n} of scene {scene.name!r}"
    if min(shape) < 2:  # compute_maps refuses it with its own message
        return
    needed = memory.estimate_peak_bytes(
        command,  # type: ignore[arg-type]
        shape,
        n_contacts=scene.n_contacts,
        n_joints=scene.n_joints,
        dtype=dtype,
        figures=figures,
        plans=plans,
    )
    npts = shape[0] * shape[1]
    memory.check_memory(
        needed,
        f"{command} on the {shape[0]} x {shape[1]} grid ({npts:.3g} points) of {where}",
        hint="use a smaller --grid, or --no-memory-check to go ahead anyway",
    )


def scene_from_args(args: argparse.Namespace) -> Scene:
    """Load the scene named on the command line, or the default scene; an unset ``--mu``
    becomes the scene's friction (one value when every contact has the same)."""
    scene = default_scene() if args.scene is None else load_scene(args.scene)
    if hasattr(args, "mu") and args.mu is None:
        mus = scene.friction_coefficients
        args.mu = mus[0] if all(m == mus[0] for m in mus) else list(mus)
    return scene


def jsonable(x: Any) -> Any:
    """Convert numpy values to JSON: arrays to lists, NaN and infinities to null."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, np.bool_ | bool):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        f = float(x)
        return f if math.isfinite(f) else None
    return x


def json_text(doc: Any) -> str:
    """Pretty JSON text (NaN/inf written as null)."""
    return json.dumps(jsonable(doc), indent=2) + "\n"


def write_json(path: str | Path, doc: Any) -> None:
    """Write a JSON document atomically."""
    write_text_atomic(path, json_text(doc))


def info(args: argparse.Namespace, text: str) -> None:
    """Print an informational line unless ``--quiet``."""
    if not getattr(args, "quiet", False):
        print(text)


def progress_callback(
    args: argparse.Namespace, desc: str
) -> tuple[Callable[[int, int], None] | None, Callable[[], None]]:
    """A (callback, close) pair driving a tqdm bar on stderr; (None, noop) with --quiet."""
    if getattr(args, "quiet", False):
        return None, lambda: None
    from tqdm import tqdm

    # disable=None: no bar when stderr is not a terminal (logs, pipes, CI)
    bar = tqdm(
        total=None,
        desc=desc,
        unit="pt",
        unit_scale=True,
        file=sys.stderr,
        leave=False,
        disable=None,
    )

    def update(done: int, total: int) -> None:
        if bar.total != total:
            bar.total = total
        bar.update(done - bar.n)

    return update, bar.close
