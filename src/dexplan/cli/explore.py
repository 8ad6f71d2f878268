"""``dexplan explore`` (an interactive offline HTML page) and ``dexplan animate`` (a GIF or
MP4 of a plan being executed)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from dexplan.cli._common import (
    add_contacts_argument,
    add_memory_check_argument,
    add_mu_argument,
    add_scene_argument,
    add_start_goal_arguments,
    add_velocity_mu_arguments,
    check_command_memory,
    finite_float,
    fmt_mu,
    info,
    progress_callback,
    scene_from_args,
)
from dexplan.errors import ConfigurationError
from dexplan.maps import MapSet
from dexplan.mechanics import SHEETS
from dexplan.model import Scene
from dexplan.planning import OBJECTIVES, Plan

__all__ = [
    "ANIMATE_DEFAULTS",
    "DEFAULT_EXPLORE_OBJECTIVES",
    "PAGE_GRID",
    "register",
    "run_animate",
    "run_explore",
]

#: Objectives planned for each ``--plan`` when ``--objective`` is not given (the paper's two).
DEFAULT_EXPLORE_OBJECTIVES = ("length", "mu")

#: The defaults of dexplan.plotting.explorer.PAGE_GRID (None: the page has the maps' grid)
#: and of dexplan.plotting.animate (MAX_FRAMES, DEFAULT_FPS, DEFAULT_DPI), repeated here so
#: that building the parser does not import matplotlib (a test checks that they agree).
PAGE_GRID: int | None = None
ANIMATE_DEFAULTS = {"frames": 120, "fps": 12, "dpi": 100.0}


def register(sub: argparse._SubParsersAction, common: list[argparse.ArgumentParser]) -> None:
    """Add ``explore`` and ``animate``."""
    frames, fps, dpi = (ANIMATE_DEFAULTS[k] for k in ("frames", "fps", "dpi"))
    e = sub.add_parser(
        "explore",
        parents=common,
        help="an interactive page of the maps, the hand and planned paths (one offline HTML file)",
        description=(
            "Write one self-contained HTML file (plotly.js and all data inside; it works "
            "offline) with the label map and every quantity map of both sheets, a drawing of "
            "the hand and the object at any clicked cell, planned paths with a slider and "
            "a play button, and the contact-mode map at --mu and --velocity (scenes with 3 "
            "contacts); with --formations, every contact formation's valid cells and the "
            "transitions between them, and with --goal-contacts, inter-cell plans. Needs "
            "plotly (pip install 'dexplan[explore]')."
        ),
    )
    add_scene_argument(e)
    e.add_argument(
        "--plan",
        nargs=4,
        type=finite_float,
        action="append",
        metavar=("T1", "T2", "G1", "G2"),
        default=None,
        help="plan from start (T1, T2) to goal (G1, G2), degrees; may be repeated",
    )
    e.add_argument(
        "--objective",
        nargs="+",
        choices=tuple(OBJECTIVES),
        default=None,
        metavar="O",
        help=f"objectives planned for each --plan ({', '.join(OBJECTIVES)}; "
        f"default: {' '.join(DEFAULT_EXPLORE_OBJECTIVES)})",
    )
    add_contacts_argument(
        e,
        help="with --plan: inter-cell plans to a goal with this object vertex (1-based) on each "
        "contact link, in the scene's contact order (default objective length); shows "
        "the formations map too",
    )
    e.add_argument(
        "--formations",
        action="store_true",
        help="compute every contact formation's valid cells and their transitions (the cell "
        "atlas, on the map grid) and show them as one more map",
    )
    e.add_argument("--grid", type=int, default=None, help="map points per axis (default: scene's)")
    e.add_argument(
        "--page-grid",
        type=int,
        default=PAGE_GRID,
        metavar="M",
        help="cap the page at M points per axis (every k-th map point; the page says so). "
        "Default: the maps' grid (the default scene's 401 x 401 page is about 12 MB)",
    )
    add_velocity_mu_arguments(e)
    e.add_argument(
        "--sheet",
        choices=SHEETS,
        default=None,
        help="sheet shown first (default: the first plan's, else the larger valid region's)",
    )
    e.add_argument(
        "--map",
        default="label",
        metavar="KEY",
        help="map shown first: label (default), contact_mode, formations (with --formations or "
        "--goal-contacts), mu_max, velocity_margin_deg, normal_force_I, joint_torque_J",
    )
    e.add_argument("--out", default="explorer.html", metavar="FILE.html", help="output file")
    add_memory_check_argument(e)
    e.set_defaults(run=run_explore)

    a = sub.add_parser(
        "animate",
        parents=common,
        help="an animation (GIF, or MP4 with ffmpeg) of a plan being executed",
        description=(
            "Plan from --start to --goal and write an animation of the hand executing the "
            "plan: the hand and the object, contact force arrows scaled by magnitude, the "
            "current mu_max, velocity margin, forces and torques, and the path in joint space. "
            "With --goal-contacts the plan is an inter-cell one: the contacts follow each "
            "waypoint's formation and the frames around a transition name the vertex the "
            "object rolls onto. "
            "The format follows the suffix of --out: .gif, or .mp4 where ffmpeg is installed."
        ),
    )
    add_scene_argument(a)
    add_start_goal_arguments(a)
    a.add_argument(
        "--objective",
        choices=tuple(OBJECTIVES),
        default="length",
        help=f"what to optimise ({', '.join(OBJECTIVES)}; default length)",
    )
    add_contacts_argument(
        a,
        help="an inter-cell plan: the goal's object vertex (1-based) on each contact link, in "
        "the scene's contact order; the object rolls through edge-flush transitions",
    )
    a.add_argument("--grid", type=int, default=None, help="map points per axis (default: scene's)")
    add_mu_argument(a)
    a.add_argument("--sheet", choices=SHEETS, default=None, help="sheet (default: the start's)")
    a.add_argument(
        "--frames",
        type=int,
        default=frames,
        help=f"at most this many frames, spread evenly along the path (default {frames})",
    )
    a.add_argument("--fps", type=int, default=fps, help=f"frames per second (default {fps})")
    a.add_argument(
        "--dpi",
        type=finite_float,
        default=dpi,
        help=f"frame resolution, dots per inch (default {dpi:g})",
    )
    a.add_argument("--out", default="plan.gif", metavar="FILE.gif", help="output (.gif or .mp4)")
    add_memory_check_argument(a)
    a.set_defaults(run=run_animate)


def _maps(args: argparse.Namespace, scene: Scene, *, mu: float, velocity: Any = None) -> MapSet:
    from dexplan.maps import compute_maps

    cb, close = progress_callback(args, "maps")
    try:
        return compute_maps(scene, grid=args.grid, mu=mu, joint_velocity=velocity, progress=cb)
    finally:
        close()


def _mode_map(args: argparse.Namespace, scene: Scene, maps: MapSet) -> Any:
    """The contact-mode map at --mu and --velocity on the maps' grid (None for a scene
    without 3 contacts: mode maps need 3)."""
    from dexplan.maps.modes import compute_mode_map

    if scene.n_contacts != 3:
        return None
    cb, close = progress_callback(args, "modes")
    try:
        return compute_mode_map(
            scene,
            theta1=(float(maps.theta1_deg[0]), float(maps.theta1_deg[-1])),
            theta2=(float(maps.theta2_deg[0]), float(maps.theta2_deg[-1])),
            grid=maps.shape,
            mu=args.mu,
            joint_velocity=args.velocity,
            progress=cb,
        )
    finally:
        close()


def _atlas(args: argparse.Namespace, scene: Scene, grid: Any) -> Any:
    """The cell atlas of ``scene`` on ``grid`` (points per axis)."""
    from dexplan.formations import cell_atlas

    cb, close = progress_callback(args, "formations")
    try:
        return cell_atlas(scene, grid=grid, progress=cb)
    finally:
        close()


def _intercell(
    args: argparse.Namespace,
    scene: Scene,
    maps: MapSet,
    atlas: Any,
    start: Any,
    goal: Any,
    objective: str,
    cache: dict[tuple[int, ...], MapSet],
    sheet: str | None = None,
) -> Any:
    """An inter-cell plan to --goal-contacts on the atlas' grid; ``cache`` holds each
    formation's maps (the scene's own: ``maps``, when they are at the default direction)."""
    from dexplan.formations import formation_of
    from dexplan.planning import plan_intercell

    if getattr(args, "velocity", None) is None and maps.shape == (
        atlas.theta1_deg.size,
        atlas.theta2_deg.size,
    ):
        cache.setdefault(formation_of(scene).vertices, maps)
    return plan_intercell(
        scene,
        start_deg=start,
        goal_deg=goal,
        goal_contacts=args.goal_contacts,
        objective=objective,
        sheet=sheet,
        mu=args.mu,
        atlas=atlas,
        maps=cache,
    )


def _intercell_line(plan: Any) -> str:
    chain = " -> ".join(s.formation.label for s in plan.segments)
    rolls = ", ".join(
        f"vertex {t.edge[0] + 1} -> {t.edge[1] + 1} on {t.link}" for t in plan.transitions
    )
    return _path_line(plan.path, "inter-cell ") + f"; formations {chain} ({rolls or 'none'})"


def _size(path: Path) -> str:
    n = path.stat().st_size
    return f"{n / 1e6:.1f} MB" if n >= 1e5 else f"{n / 1e3:.0f} kB"


def _path_line(p: Plan, prefix: str = "") -> str:
    mm = p.min_mu_max
    return (
        f"  {prefix}{p.objective:<8} sheet {p.sheet}: {p.n_waypoints} waypoints, length "
        f"{p.length_deg:.4g} deg, smallest mu_max {'unbounded' if math.isinf(mm) else f'{mm:.4g}'}"
        f", smallest margin {p.min_velocity_margin_deg:.3g} deg"
    )


def _note_plan_warnings(paths: list[Plan]) -> None:
    """Each plan's warnings (e.g. --mu above its mu_max) as one note line each."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        for p in paths:
            for text in p.warnings:
                warnings.warn(f"{p.objective} plan: {text}", UserWarning, stacklevel=1)


def run_explore(args: argparse.Namespace) -> int:
    """Run ``dexplan explore``."""
    from dexplan.plotting.explorer import write_explorer

    if args.objective is not None and not args.plan:
        raise ConfigurationError("--objective needs --plan START1 START2 GOAL1 GOAL2")
    if args.goal_contacts is not None and not args.plan:
        raise ConfigurationError("--goal-contacts needs --plan START1 START2 GOAL1 GOAL2")
    if args.page_grid is not None and args.page_grid < 2:
        raise ConfigurationError(f"--page-grid must be at least 2, got {args.page_grid}")
    scene = scene_from_args(args)
    with_atlas = bool(args.formations) or args.goal_contacts is not None
    if args.goal_contacts is not None:  # a bad list is refused before any work
        from dexplan.planning.intercell import formation_from_contacts

        formation_from_contacts(scene, args.goal_contacts, "goal contacts")
    check_command_memory(args, scene, "explore", figures=False, plans=len(args.plan or ()))
    keys = ["label", *(["contact_mode"] if scene.n_contacts == 3 else []), "mu_max"]
    keys += ["velocity_margin_deg"]
    keys += [f"normal_force_{i + 1}" for i in range(scene.n_contacts)]
    keys += [f"joint_torque_{j + 1}" for j in range(scene.n_joints)]
    if with_atlas:
        keys.insert(1, "formations")
    if args.map not in keys:  # before any work
        raise ConfigurationError(f"--map must be one of {', '.join(keys)}, got {args.map!r}")
    maps = _maps(args, scene, mu=args.mu, velocity=args.velocity)
    atlas = _atlas(args, scene, maps.shape) if with_atlas else None
    paths: list[Plan] = []
    intercell: list[Any] = []
    if args.plan and args.goal_contacts is not None:
        cache: dict[tuple[int, ...], MapSet] = {}
        for t1, t2, g1, g2 in args.plan:
            for objective in args.objective or ("length",):
                intercell.append(
                    _intercell(args, scene, maps, atlas, (t1, t2), (g1, g2), objective, cache)
                )
        _note_plan_warnings([p.path for p in intercell])
    elif args.plan:
        from dexplan.planning import plan_paths

        objectives = list(args.objective or DEFAULT_EXPLORE_OBJECTIVES)
        for t1, t2, g1, g2 in args.plan:
            planned = plan_paths(
                scene,
                maps,
                start_deg=(t1, t2),
                goal_deg=(g1, g2),
                objectives=objectives,
                mu=args.mu,
            )
            paths.extend(planned.values())
        _note_plan_warnings(paths)
    mode_map = _mode_map(args, scene, maps)
    out = write_explorer(
        args.out,
        scene,
        maps,
        paths,
        page_grid=args.page_grid,
        sheet=args.sheet,
        map_key=args.map,
        mode_map=mode_map,
        atlas=atlas,
        intercell=intercell,
    )
    n1, n2 = maps.shape
    m1 = n1 if args.page_grid is None else min(n1, args.page_grid)
    m2 = n2 if args.page_grid is None else min(n2, args.page_grid)
    shown = (
        "on the page"
        if (m1, m2) == (n1, n2)
        else f"shown on a {m1} x {m2} page grid (capped by --page-grid)"
    )
    info(
        args,
        f"explorer of scene {scene.name!r}: {n1} x {n2} map grid {shown}, "
        f"mu = {fmt_mu(maps.friction)}, {len(paths) + len(intercell)} path(s)"
        + (", contact modes" if mode_map is not None else "")
        + (
            f", {sum(r.any_valid for r in atlas.regions)} formations with valid cells, "
            f"{sum(bool(t.valid.any()) for t in atlas.transitions)} of "
            f"{len(atlas.transitions)} transitions valid somewhere"
            if atlas is not None
            else ""
        )
        + f" -> {out} ({_size(out)})",
    )
    for p in paths:
        info(args, _path_line(p))
    for ic in intercell:
        info(args, _intercell_line(ic))
    return 0


def run_animate(args: argparse.Namespace) -> int:
    """Run ``dexplan animate``."""
    from dexplan.planning import plan_path
    from dexplan.plotting.animate import animation_format, save_animation

    animation_format(args.out)  # a bad suffix or a missing ffmpeg fails before any work
    if args.frames < 2:
        raise ConfigurationError(f"--frames must be at least 2, got {args.frames}")
    if args.fps <= 0:
        raise ConfigurationError(f"--fps must be positive, got {args.fps}")
    if not (math.isfinite(args.dpi) and args.dpi > 0):
        raise ConfigurationError(f"--dpi must be positive, got {args.dpi:g}")
    scene = scene_from_args(args)
    if args.goal_contacts is not None:  # a bad list is refused before any work
        from dexplan.planning.intercell import formation_from_contacts

        formation_from_contacts(scene, args.goal_contacts, "goal contacts")
    check_command_memory(args, scene, "animate")
    maps = _maps(args, scene, mu=args.mu)
    if args.goal_contacts is not None:
        return _animate_intercell(args, scene, maps)
    path = plan_path(
        scene,
        maps,
        start_deg=args.start,
        goal_deg=args.goal,
        objective=args.objective,
        sheet=args.sheet,
        mu=args.mu,
    )
    result = save_animation(
        scene, path, args.out, maps=maps, max_frames=args.frames, fps=args.fps, dpi=args.dpi
    )
    info(
        args,
        f"animation of the {path.objective} plan of scene {scene.name!r}: ({args.start[0]:g}, "
        f"{args.start[1]:g}) -> ({args.goal[0]:g}, {args.goal[1]:g}) deg, {result.frames} "
        f"frames at {result.fps} fps ({result.duration_s:.1f} s) -> {result.path} "
        f"({_size(result.path)})",
    )
    _note_plan_warnings([path])
    info(args, _path_line(path))
    return 0


def _animate_intercell(args: argparse.Namespace, scene: Scene, maps: MapSet) -> int:
    """``dexplan animate --goal-contacts ...``: an inter-cell plan's animation."""
    from dexplan.plotting.animate import save_animation

    atlas = _atlas(args, scene, maps.shape)
    plan = _intercell(
        args, scene, maps, atlas, args.start, args.goal, args.objective, {}, sheet=args.sheet
    )
    result = save_animation(
        scene,
        plan,
        args.out,
        maps=maps,
        atlas=atlas,
        max_frames=args.frames,
        fps=args.fps,
        dpi=args.dpi,
    )
    chain = " -> ".join(s.formation.label for s in plan.segments)
    info(
        args,
        f"animation of the {plan.path.objective} inter-cell plan of scene {scene.name!r}: "
        f"({args.start[0]:g}, {args.start[1]:g}) -> ({args.goal[0]:g}, {args.goal[1]:g}) deg, "
        f"formations {chain}, {result.frames} frames at {result.fps} fps "
        f"({result.duration_s:.1f} s) -> {result.path} ({_size(result.path)})",
    )
    _note_plan_warnings([plan.path])
    info(args, _intercell_line(plan))
    return 0
