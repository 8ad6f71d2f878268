"""``dexplan plan``: an optimal joint trajectory between two grasps, with figures.

The demo (``dexplan demo``) calls :func:`run_plan_demo`.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import warnings
from collections.abc import Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from dexplan._io import OutputFolder, file_stems, output_folder, write_text_atomic
from dexplan.cli._common import (
    add_contacts_argument,
    add_memory_check_argument,
    add_mu_argument,
    add_scene_argument,
    add_start_goal_arguments,
    check_command_memory,
    finite_float,
    fmt_mu,
    info,
    json_text,
    progress_callback,
    scene_from_args,
    write_json,
)
from dexplan.cli._figures import FigureBatch, FigureJob, figure_job, write_figures
from dexplan.cli.map_cmd import safe_name
from dexplan.engine import backends
from dexplan.errors import ConfigurationError, DexplanError
from dexplan.maps import MapSet
from dexplan.mechanics import SHEETS, Sheet, as_friction
from dexplan.model import Scene
from dexplan.planning import (
    CONSTRAINTS,
    DIRECTION_MODES,
    OBJECTIVES,
    PATH_QUANTITIES,
    InterCellPlan,
    Plan,
)
from dexplan.planning.anyangle import DEFAULT_REACH, METHODS
from dexplan.planning.bounds import PARETO_LEVELS, TIE_TOL, TIES, ParetoFront
from dexplan.planning.intercell import INTERCELL_CONNECTIVITY
from dexplan.planning.objectives import Kind

__all__ = [
    "DEFAULT_SPEED_DEG_S",
    "DEMO_GOAL",
    "DEMO_START",
    "intercell_csv",
    "intercell_output_names",
    "plan_demo_paths",
    "plan_document",
    "plan_figure_jobs",
    "plan_output_names",
    "register",
    "run_plan",
    "run_plan_demo",
    "trajectory_csv",
    "write_plan_outputs",
]

#: Default constant joint-space speed of the trajectory's time column (deg/s).
DEFAULT_SPEED_DEG_S = 10.0

#: The demo's start and goal: both in the default scene's valid band on sheet "+".
DEMO_START = (105.0, 75.0)
DEMO_GOAL = (130.0, 110.0)


class _ExplicitAction(argparse.Action):
    """Store the value and note that it was given (``<dest>_given``): inter-cell plans
    default to another connectivity than intra-cell ones."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        setattr(namespace, self.dest, values)
        setattr(namespace, f"{self.dest}_given", True)


def register(sub: argparse._SubParsersAction, common: list[argparse.ArgumentParser]) -> None:
    """Add ``dexplan plan``."""
    p = sub.add_parser(
        "plan",
        parents=common,
        help="an optimal joint trajectory between two grasps inside the valid region",
        description=(
            "Plan a joint trajectory from --start to --goal (degrees) through the valid region "
            "of one sheet, optimal on the grid for the objective: "
            + "; ".join(f"{o.name}: {o.description}" for o in OBJECTIVES.values())
            + ". mu_max, margins and friction forces are evaluated for each move's own "
            "joint-velocity direction. The path is checked densely with the closed-form "
            "engine. Writes plan.json, trajectory.csv and figures into DIR."
        ),
    )
    add_scene_argument(p)
    add_start_goal_arguments(p)
    p.add_argument(
        "--objective", choices=tuple(OBJECTIVES), default="length", help="what to optimise (length)"
    )
    for c in CONSTRAINTS.values():
        unit = f" {c.quantity.unit}" if c.quantity.unit else ""
        p.add_argument(
            c.option,
            dest=c.name,
            type=finite_float,
            default=None,
            metavar="X",
            help=f"keep the {c.what.removesuffix(f' ({c.quantity.unit})')} {c.relation} X{unit} "
            "everywhere along the path",
        )
    p.add_argument("--grid", type=int, default=None, help="points per axis (default: scene's)")
    p.add_argument(
        "--maps", default=None, metavar="FILE", help="use a maps.npz of 'dexplan map' instead"
    )
    add_mu_argument(p)
    p.add_argument(
        "--strict",
        action="store_true",
        help="refuse a plan whose --mu is above its mu_max at some waypoint (default: a note)",
    )
    p.add_argument("--sheet", choices=SHEETS, default=None, help="sheet (default: the start's)")
    p.add_argument(
        "--direction",
        choices=DIRECTION_MODES,
        default="move",
        help="mechanics for each move's own direction (move, default) or for the scene's "
        "fixed nominal joint velocity (nominal, as in the paper)",
    )
    p.add_argument(
        "--method",
        choices=METHODS,
        default=None,
        help="any-angle (default): moves to every grid cell within --reach, each judged for "
        "its own direction, moves between two good sectors of directions made as fine "
        "zigzags; grid: the exact optimum of the grid graph of --connectivity (the default "
        "when --connectivity is given)",
    )
    p.add_argument(
        "--reach",
        type=int,
        default=DEFAULT_REACH,
        metavar="N",
        help=f"any-angle moves of at most N grid steps (default {DEFAULT_REACH}: 368 directions)",
    )
    p.add_argument(
        "--no-zigzag",
        action="store_true",
        help="any-angle: judge every move by its own direction only (no zigzags)",
    )
    p.add_argument(
        "--connectivity",
        type=int,
        choices=[8, 16, 32, 48, 80],  # dexplan.planning.MOVES
        default=32,  # dexplan.planning.DEFAULT_CONNECTIVITY
        action=_ExplicitAction,
        help="--method grid: directions of the grid moves: 8 (the neighbours), 16 (and the "
        "knight moves), 32 (default; 16 for inter-cell plans), 48, 80 (every primitive move "
        "of at most 3, 4, 5 cells); a move only where every cell it passes through is valid",
    )
    p.add_argument(
        "--no-smooth",
        action="store_true",
        help="return the search's optimum (the any-angle route, or with --method grid the "
        "exact optimum on the grid graph), without straightening or refining it",
    )
    p.add_argument(
        "--speed",
        type=finite_float,
        default=DEFAULT_SPEED_DEG_S,
        metavar="DEG_PER_S",
        help=f"joint-space speed for the time column of the CSV (default {DEFAULT_SPEED_DEG_S:g})",
    )
    p.add_argument(
        "--backend",
        choices=backends(),
        default="auto",
        help="engine of the maps and the plan (default auto: compiled for large grids)",
    )
    p.add_argument(
        "--compare",
        nargs="+",
        choices=tuple(OBJECTIVES),
        default=None,
        metavar="O",
        help="also plan with these objectives; draw all paths with a table of their measures",
    )
    add_contacts_argument(
        p,
        help="an inter-cell plan: the goal's object vertex (1-based) on each contact link, in "
        "the scene's contact order; the plan passes through edge-flush transitions",
    )
    add_contacts_argument(
        p,
        help="with --goal-contacts: the start's vertices (default: the scene's contacts)",
        name="--start-contacts",
    )
    p.add_argument(
        "--transition-penalty",
        type=finite_float,
        default=0.0,
        metavar="X",
        help="with --goal-contacts: X per transition, in the objective's units (degrees for "
        "length), added to a minimised objective and subtracted from a maximised one (0)",
    )
    p.add_argument(
        "--transition-candidates",
        type=int,
        default=8,
        metavar="N",
        help="with --goal-contacts: candidate transition points per transition curve (8)",
    )
    p.add_argument(
        "--tie",
        choices=TIES,
        default="none",
        help="bottleneck objectives: 'length' returns the shortest path found whose "
        f"bottleneck is within {TIE_TOL:g} (relative) of the optimum; 'none' (default) the "
        "optimum as planned",
    )
    p.add_argument(
        "--pareto",
        action="store_true",
        help="with a bottleneck --objective: the Pareto front of length against it (a table, "
        "pareto.png and 'pareto' in plan.json)",
    )
    p.add_argument(
        "--pareto-levels",
        type=int,
        default=PARETO_LEVELS,
        metavar="N",
        help=f"levels of the Pareto front ({PARETO_LEVELS})",
    )
    p.add_argument("--out", default="dexplan-plan", metavar="DIR", help="output folder")
    p.add_argument("--json", action="store_true", help="print the plan.json document")
    p.add_argument("--no-figures", action="store_true", help="write plan.json and CSV only")
    add_memory_check_argument(p)
    p.set_defaults(run=run_plan)


# ----------------------------------------------------------------------------
# documents
# ----------------------------------------------------------------------------


def plan_method(args: argparse.Namespace) -> str:
    """The planning method the options ask for: --method, else "grid" when --connectivity
    was given, else "any-angle"; --connectivity with --method any-angle is refused."""
    given = getattr(args, "connectivity_given", False)
    if args.method is None:
        return "grid" if given else "any-angle"
    if args.method == "any-angle" and given:
        raise ConfigurationError(
            f"--connectivity {args.connectivity} applies to --method grid, not to --method "
            "any-angle (whose directions are set by --reach)"
        )
    return str(args.method)


def plan_document(primary: Plan, others: Sequence[Plan] = (), *, speed: float) -> dict[str, Any]:
    """The plan.json document: the primary path (as :meth:`Plan.to_dict`), the speed and
    duration of the trajectory, and the other planned paths under ``"compared"``."""
    doc = primary.to_dict()
    doc["speed_deg_per_s"] = float(speed)
    doc["duration_s"] = primary.length_deg / float(speed)
    doc["compared"] = [p.to_dict() for p in others]
    return doc


def trajectory_csv(scene: Scene, path: Plan, *, speed: float) -> str:
    """The trajectory as CSV text, one row per waypoint.

    Columns: index, time_s (constant joint-space speed ``speed`` in deg/s), theta1_deg,
    theta2_deg, x, y, phi_deg, one normal force per contact, mu_max ("inf" when
    unbounded), velocity_margin_deg, one torque per finger, then every other path
    quantity's waypoint value (``max_normal_force``, ``min_normal_force``, ...: the worse
    of arriving and leaving, so that the summary's numbers are these columns' worst).
    """
    head = [
        f"normal_force_{i + 1}_vertex{c.vertex + 1}_{safe_name(c.link)}"
        for i, c in enumerate(scene.contacts)
    ]
    return _waypoints_csv(scene, path, speed=speed, force_head=head)


def _waypoints_csv(
    scene: Scene,
    path: Plan,
    *,
    speed: float,
    force_head: Sequence[str],
    columns: Sequence[tuple[str, Sequence[Any]]] = (),
) -> str:
    """The CSV of :func:`trajectory_csv`, the normal forces headed ``force_head`` and the
    ``columns`` (name, value per waypoint) inserted after ``time_s``."""
    if not (math.isfinite(speed) and speed > 0):
        raise ConfigurationError(f"--speed must be a positive number of deg/s, got {speed!r}")
    seg = np.hypot(*np.diff(path.theta_deg, axis=0).T) if path.n_waypoints > 1 else []
    time = np.concatenate([[0.0], np.cumsum(seg)]) / speed
    head = ["index", "time_s", *(name for name, _ in columns), "theta1_deg", "theta2_deg"]
    head += ["x", "y", "phi_deg", *force_head, "mu_max", "velocity_margin_deg"]
    head += [f"torque_{safe_name(f.name)}" for f in scene.fingers]
    extra = [name for name in path.values if name not in head]
    head += extra
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(head)
    for k in range(path.n_waypoints):
        mm = float(path.mu_max[k])
        w.writerow(
            [
                k,
                repr(float(time[k])),
                *(values[k] for _, values in columns),
                *(repr(float(v)) for v in path.theta_deg[k]),
                *(repr(float(v)) for v in path.pose[k]),
                *(repr(float(v)) for v in path.normal_forces[k]),
                "inf" if math.isinf(mm) else repr(mm),
                repr(float(path.velocity_margin_deg[k])),
                *(repr(float(v)) for v in path.joint_torques[k]),
                *(repr(float(path.values[name][k])) for name in extra),
            ]
        )
    return buf.getvalue()


def _per_item_figures(scene: Scene) -> list[str]:
    return [f"paths_contact_force_{s}.png" for s in file_stems(c.link for c in scene.contacts)] + [
        f"paths_joint_torque_{s}.png" for s in file_stems(f.name for f in scene.fingers)
    ]


def _trajectory_names(others: Sequence[str]) -> list[str]:
    return [f"trajectory_{s}.csv" for s in file_stems(others)]


def plan_output_names(
    scene: Scene,
    objectives: Sequence[str],
    *,
    primary: str,
    figures: bool = True,
    comparison: bool = False,
) -> list[str]:
    """Every file :func:`write_plan_outputs` writes (checked before planning)."""
    names = ["plan.json", "trajectory.csv"]
    if comparison:
        names += _trajectory_names([o for o in objectives if o != primary])
    if figures:
        names += ["paths_labels.png", "paths_region.png", "paths_mu_max.png"]
        names += ["paths_velocity_margin.png", *_per_item_figures(scene), "hand_strip.png"]
        names.append("paths_profile.png")
        if comparison:
            names.append("comparison.png")
    return names


def write_plan_outputs(
    scene: Scene,
    maps: MapSet,
    paths: Mapping[str, Plan],
    out: Path,
    *,
    primary: str,
    figure_objectives: Sequence[str],
    speed: float,
    figures: bool = True,
    comparison: bool = False,
    workers: int | None = None,
    batch: FigureBatch | None = None,
) -> tuple[dict[str, Any], list[str]]:
    """Write plan.json, the trajectory CSVs and the figures; return (document, file names).

    ``figure_objectives`` are the paths drawn on the map figures (two, like the paper);
    ``comparison`` adds comparison.png with every path and a table of measures. The
    figures are written by worker processes (``workers``, see
    :func:`dexplan.cli._figures.figure_workers`), or, given a ``batch``, added to it
    for its caller to write (their names are returned all the same).
    """
    main = paths[primary]
    others = [p for o, p in paths.items() if o != primary]
    doc = plan_document(main, others, speed=speed)
    write_json(out / "plan.json", doc)
    written = ["plan.json"]
    write_text_atomic(out / "trajectory.csv", trajectory_csv(scene, main, speed=speed))
    written.append("trajectory.csv")
    if comparison:
        for name, p in zip(_trajectory_names([p.objective for p in others]), others, strict=True):
            write_text_atomic(out / name, trajectory_csv(scene, p, speed=speed))
            written.append(name)
    if not figures:
        return doc, written
    jobs = plan_figure_jobs(
        scene,
        maps,
        paths,
        primary=primary,
        figure_objectives=figure_objectives,
        comparison=comparison,
    )
    if batch is not None:
        written += batch.extend(jobs)
    else:
        written += write_figures(jobs, out, workers=workers)
    return doc, written


def plan_figure_jobs(
    scene: Scene,
    maps: MapSet,
    paths: Mapping[str, Plan],
    *,
    primary: str,
    figure_objectives: Sequence[str],
    comparison: bool = False,
) -> list[FigureJob]:
    """The figures of :func:`write_plan_outputs`, as jobs (in the order of
    :func:`plan_output_names`): each builds its figure when it runs."""
    from dexplan import plotting
    from dexplan.plotting import plan as pplot

    _prepare_maps(maps)
    main = paths[primary]
    shown = [paths[o] for o in figure_objectives]
    # the cost: the relative time to build and save (the costliest are started first)
    jobs = [
        figure_job("paths_labels.png", lambda: pplot.plot_paths_on_labels(maps, shown), cost=1.4),
        figure_job("paths_region.png", lambda: pplot.plot_paths_on_region(maps, shown)),
        figure_job("paths_mu_max.png", lambda: pplot.plot_paths_on_quantity(maps, shown, "mu_max")),
        figure_job(
            "paths_velocity_margin.png",
            lambda: pplot.plot_paths_on_quantity(maps, shown, "velocity_margin_deg"),
        ),
    ]
    per_item = _per_item_figures(scene)
    n_contacts = len(scene.contacts)
    quantity = pplot.plot_paths_on_quantity
    for i in range(n_contacts):
        make = partial(quantity, maps, shown, "normal_force", index=i)
        jobs.append(figure_job(per_item[i], make))
    for j in range(len(scene.fingers)):
        make = partial(quantity, maps, shown, "joint_torque", index=j)
        jobs.append(figure_job(per_item[n_contacts + j], make))
    jobs.append(figure_job("hand_strip.png", lambda: pplot.plot_hand_strip(scene, main), cost=2.0))
    jobs.append(
        figure_job(
            "paths_profile.png", lambda: plotting.plot_path_profile(paths, scene=scene), cost=1.2
        )
    )
    if comparison:
        jobs.append(
            figure_job("comparison.png", lambda: pplot.plot_path_comparison(maps, paths), cost=1.2)
        )
    return jobs


def _prepare_maps(maps: MapSet) -> None:
    """Compute what the map figures read and the maps cache (each sheet's valid region
    and its components, the geometric limits of ``maps.structure``) once, here, before
    the figure workers are forked, instead of once in each worker."""
    for sm in maps.sheets.values():
        _ = sm.region.component_map
    _ = maps.structure


def _fmt(x: float, nd: int = 4) -> str:
    if math.isinf(x):
        return "unbounded" if x > 0 else "-inf"
    return f"{x:.{nd}g}"


def _summary_lines(paths: Mapping[str, Plan], primary: str) -> list[str]:
    """The table of planned paths: one row per objective, a column per path quantity."""
    main = paths[primary]
    columns = list(PATH_QUANTITIES.values())
    heads = [f"{'objective':<9}", f"{'waypoints':>9}", f"{'length':>9}"]
    heads += [f"{q.heading:>11}" for q in columns]
    heads.append(f"{'mean mu_max':>11}")
    heads.append(f"{'verified':>9}")
    lines = [
        f"  sheet {main.sheet}: start ({main.theta_deg[0, 0]:.6g}, "
        f"{main.theta_deg[0, 1]:.6g}), goal ({main.theta_deg[-1, 0]:.6g}, "
        f"{main.theta_deg[-1, 1]:.6g}) deg, mu = {fmt_mu(main.friction or main.mu)}, "
        "mechanics per "
        f"{'move direction' if main.direction_mode == 'move' else 'nominal direction'}",
        "  " + " ".join(heads),
    ]
    for o, p in paths.items():
        star = "*" if o == primary else " "
        cells = [f"{o:<9}", f"{p.n_waypoints:>9d}", f"{_fmt(p.length_deg):>9}"]
        cells += [f"{_fmt(p.summary[q.summary]):>11}" for q in columns]
        cells.append(f"{_fmt(p.mean_mu_max):>11}")
        cells.append(f"{p.verified_samples:>9d}")
        lines.append(f"{star} " + " ".join(cells))
    return lines


# ----------------------------------------------------------------------------
# run
# ----------------------------------------------------------------------------


def _figure_objectives(primary: str, compare: Sequence[str] | None) -> list[str]:
    if compare:
        return list(dict.fromkeys([primary, *compare]))
    return [primary, "mu" if primary == "length" else "length"]


def run_plan(args: argparse.Namespace) -> int:
    """Run ``dexplan plan``: check the arguments and the output names, then plan and write
    the outputs as one set into ``--out``."""
    if not (math.isfinite(args.speed) and args.speed > 0):
        raise ConfigurationError(f"--speed must be a positive number of deg/s, got {args.speed!r}")
    scene = scene_from_args(args)
    check_command_memory(args, scene, "plan", figures=not args.no_figures)
    if args.goal_contacts is not None or args.start_contacts is not None:
        if args.pareto or args.tie != "none":
            raise ConfigurationError("--pareto and --tie cannot be used with --goal-contacts")
        return _run_intercell(args, scene)
    if args.pareto and OBJECTIVES[args.objective].kind is not Kind.BOTTLENECK:
        raise ConfigurationError(
            "--pareto needs a bottleneck --objective ("
            + ", ".join(o.name for o in OBJECTIVES.values() if o.kind is Kind.BOTTLENECK)
            + f"), got {args.objective!r}"
        )
    if args.pareto and args.pareto_levels < 2:
        raise ConfigurationError(f"--pareto-levels must be >= 2, got {args.pareto_levels!r}")
    names = plan_output_names(
        scene,
        _figure_objectives(args.objective, args.compare),
        primary=args.objective,
        figures=not args.no_figures,
        comparison=bool(args.compare),
    )
    OutputFolder.check_names(
        names + (["pareto.png"] if args.pareto and not args.no_figures else [])
    )
    with output_folder(args.out, command="plan") as folder:
        return _plan_into(args, scene, folder)


def _bound_lines(paths: Mapping[str, Plan]) -> list[str]:
    """One line per bottleneck plan: its value, the proven bound and the gap, and the
    grid's connectivity bound where it is tighter."""
    lines = []
    for o, p in paths.items():
        b = p.bounds
        if p.objective_bound is None or b is None:
            continue
        q = OBJECTIVES[o].quantity
        unit = f" {q.unit}" if q is not None and q.unit else ""
        word = "at most" if b["kind"] == "upper" else "at least"
        gap = b.get("gap")
        gap_text = f" (gap {100 * gap:.1f} %)" if gap is not None else ""
        line = (
            f"  {o} {_fmt(p.objective_value)}{unit}, {word} {_fmt(p.objective_bound)}{unit}"
            f"{gap_text}"
        )
        c = b.get("connectivity")
        if b.get("tighter") == "connectivity" and c is not None:
            line += f"; on the grid's cells {word} {_fmt(c)}{unit} (connectivity)"
        tie = p.tie
        if tie is not None and tie.get("source") != "optimum":
            saved = float(tie["untied_length_deg"]) - p.length_deg
            line += f"; tie broken by length: {saved:.3g} deg shorter ({p.length_deg:.4g} deg)"
        lines.append(line)
    return lines


def _pareto_lines(front: ParetoFront) -> list[str]:
    """The Pareto front as a table: level, shortest length found, its bottleneck."""
    unit = f" ({front.unit})" if front.unit else ""
    lines = [
        f"  Pareto front, length against {front.objective}{unit}:",
        f"  {'level':>11} {'length':>9} {'achieved':>11}  path",
    ]
    for pt in front.points:
        lines.append(
            f"  {_fmt(pt.level, 6):>11} {_fmt(pt.length_deg):>9} {_fmt(pt.value, 6):>11}  "
            f"{pt.source}"
        )
    return lines


def _plan_into(args: argparse.Namespace, scene: Scene, folder: OutputFolder) -> int:
    from dexplan.maps import compute_maps, load_maps
    from dexplan.planning import plan_bounded

    if args.maps is not None:
        try:
            maps = load_maps(args.maps)
        except DexplanError as exc:  # not a maps file: one line naming the path
            raise ConfigurationError(f"--maps: {exc}") from None
        except (OSError, KeyError, ValueError) as exc:
            raise ConfigurationError(f"--maps {args.maps}: cannot read maps ({exc})") from None
    else:
        cb, close = progress_callback(args, "plan map")
        try:
            maps = compute_maps(
                scene, grid=args.grid, mu=args.mu, progress=cb, backend=args.backend
            )
        finally:
            close()
    primary = args.objective
    objectives = _figure_objectives(primary, args.compare)
    planned = plan_bounded(
        scene,
        maps,
        start_deg=args.start,
        goal_deg=args.goal,
        objectives=objectives,
        tie=args.tie,
        pareto=primary if args.pareto else None,
        pareto_levels=args.pareto_levels,
        constraints={name: getattr(args, name) for name in CONSTRAINTS},
        sheet=args.sheet,
        grid=args.grid if args.maps is not None else None,
        mu=args.mu,
        direction=args.direction,
        smooth=not args.no_smooth,
        connectivity=args.connectivity,
        backend=args.backend,
        strict=args.strict,
        method=plan_method(args),
        reach=args.reach,
        zigzag=not args.no_zigzag,
    )
    paths = planned.paths
    with warnings.catch_warnings():  # e.g. --mu above the path's mu_max: a note line each
        warnings.simplefilter("always")
        for p in paths.values():
            for text in p.warnings:
                warnings.warn(f"{p.objective} plan: {text}", UserWarning, stacklevel=1)
    out = Path(args.out)
    doc, files = write_plan_outputs(
        scene,
        maps,
        paths,
        folder.path,
        primary=primary,
        figure_objectives=objectives,
        speed=args.speed,
        figures=not args.no_figures,
        comparison=bool(args.compare),
    )
    front = planned.pareto
    if front is not None:
        doc["pareto"] = front.to_dict()
        write_json(folder.path / "plan.json", doc)
        if not args.no_figures:
            from dexplan import plotting

            plotting.save_figure(plotting.plot_pareto(front), folder.path / "pareto.png")
            files.append("pareto.png")
    if args.json:
        print(json_text(doc), end="")
        return 0
    n1, n2 = maps.shape
    info(
        args,
        f"plan of scene {scene.name!r}: ({args.start[0]:g}, {args.start[1]:g}) -> "
        f"({args.goal[0]:g}, {args.goal[1]:g}) deg, {n1} x {n2} grid -> {out}/",
    )
    for line in _summary_lines(paths, primary):
        info(args, line)
    for line in _bound_lines(paths):
        info(args, line)
    if front is not None:
        for line in _pareto_lines(front):
            info(args, line)
    info(args, "  wrote " + ", ".join(files))
    return 0


def plan_demo_paths(scene: Scene, maps: MapSet) -> dict[str, Plan]:
    """The demo's plans (``mu`` and ``length`` from :data:`DEMO_START` to :data:`DEMO_GOAL`)."""
    from dexplan.planning import plan_paths

    return plan_paths(
        scene, maps, start_deg=DEMO_START, goal_deg=DEMO_GOAL, objectives=["mu", "length"]
    )


def run_plan_demo(
    scene: Scene,
    out: Path,
    *,
    maps: MapSet | None = None,
    paths: Mapping[str, Plan] | None = None,
    quiet: bool = False,
    batch: FigureBatch | None = None,
) -> dict[str, Any]:
    """The demo's plan: ``length`` and ``mu`` from :data:`DEMO_START` to :data:`DEMO_GOAL`.

    Writes plan.json (the ``mu`` path, with the ``length`` path under "compared"),
    trajectory CSVs, the path figures and comparison.png into the folder ``out``; ``paths``
    are the plans of :func:`plan_demo_paths` if already made. Nothing is printed
    (``quiet`` is accepted for the demo's convenience). With ``batch``, the figures are
    added to it (see :func:`write_plan_outputs`) for the demo to write with its others.

    Returns
    -------
    dict
        ``{"files": [...], "lines": [...], "summary": {objective: summary}, "paths":
        {objective: Plan}}``: the files written, lines for the demo to print, each path's
        summary measures and the plans themselves.
    """
    from dexplan.maps import compute_maps

    if maps is None:
        maps = compute_maps(scene)
    if paths is None:
        paths = plan_demo_paths(scene, maps)
    _, files = write_plan_outputs(
        scene,
        maps,
        paths,
        Path(out),
        primary="mu",
        figure_objectives=["length", "mu"],
        speed=DEFAULT_SPEED_DEG_S,
        comparison=True,
        batch=batch,
    )
    lines = [
        f"  plan ({DEMO_START[0]:g}, {DEMO_START[1]:g}) -> ({DEMO_GOAL[0]:g}, {DEMO_GOAL[1]:g}) "
        "deg, objectives length and mu:",
        *_summary_lines({"length": paths["length"], "mu": paths["mu"]}, "mu"),
    ]
    return {
        "files": files,
        "lines": lines,
        "summary": {o: p.summary_dict() for o, p in paths.items()},
        "paths": paths,
    }


# ----------------------------------------------------------------------------
# inter-cell plans (--goal-contacts)
# ----------------------------------------------------------------------------

#: The map figures of an inter-cell plan (the start formation's maps, transitions marked).
_INTERCELL_MAP_FIGURES = (
    "paths_labels.png",
    "paths_region.png",
    "paths_mu_max.png",
    "paths_velocity_margin.png",
)


def intercell_output_names(*, figures: bool = True) -> list[str]:
    """Every file :func:`_run_intercell` writes."""
    names = ["plan.json", "trajectory.csv"]
    if figures:
        names += [*_INTERCELL_MAP_FIGURES, "segments_region.png"]
    return names


def intercell_csv(scene: Scene, plan: InterCellPlan, *, speed: float) -> str:
    """The inter-cell trajectory as CSV text, one row per waypoint (a transition point
    once): as :func:`trajectory_csv`, with ``segment`` (1-based) and ``formation`` (the
    waypoint's formation label; "1-5-3|1-5-4" at a transition point) after ``time_s``, and
    the normal forces named by contact and link only (the vertex changes along the plan)."""
    head = [f"normal_force_{i + 1}_{safe_name(c.link)}" for i, c in enumerate(scene.contacts)]
    segment = [int(x) + 1 for x in plan.segment_index]
    columns = (("segment", segment), ("formation", plan.formation_labels))
    return _waypoints_csv(scene, plan.path, speed=speed, force_head=head, columns=columns)


def _run_intercell(args: argparse.Namespace, scene: Scene) -> int:
    """``dexplan plan --goal-contacts ...``: an inter-cell plan."""
    if args.goal_contacts is None:
        raise ConfigurationError("--start-contacts needs --goal-contacts")
    if args.compare:
        raise ConfigurationError("--compare cannot be used with --goal-contacts")
    if args.maps is not None:
        raise ConfigurationError(
            "--maps cannot be used with --goal-contacts (each formation's maps are computed)"
        )
    if args.transition_penalty < 0:
        raise ConfigurationError(
            f"--transition-penalty must be >= 0, got {args.transition_penalty!r}"
        )
    if args.transition_candidates < 1:
        raise ConfigurationError(
            f"--transition-candidates must be >= 1, got {args.transition_candidates!r}"
        )
    OutputFolder.check_names(intercell_output_names(figures=not args.no_figures))
    with output_folder(args.out, command="plan") as folder:
        return _intercell_into(args, scene, folder)


def _intercell_into(args: argparse.Namespace, scene: Scene, folder: OutputFolder) -> int:
    from dexplan.formations import cell_atlas
    from dexplan.planning import plan_intercell
    from dexplan.planning.intercell import formation_from_contacts

    # the contacts first: a bad list is refused before the atlas is computed
    formation_from_contacts(scene, args.goal_contacts, "goal contacts")
    as_friction(args.mu, scene.n_contacts)  # a bad --mu fails here, before the atlas
    if args.start_contacts is not None:
        formation_from_contacts(scene, args.start_contacts, "start contacts")
    cb, close = progress_callback(args, "plan cells")
    try:
        atlas = cell_atlas(scene, grid=args.grid, progress=cb, backend=args.backend)
    finally:
        close()
    maps: dict[tuple[int, ...], MapSet] = {}
    plan = plan_intercell(
        scene,
        start_deg=args.start,
        goal_deg=args.goal,
        goal_contacts=args.goal_contacts,
        start_contacts=args.start_contacts,
        objective=args.objective,
        sheet=args.sheet,
        mu=args.mu,
        transition_penalty=args.transition_penalty,
        atlas=atlas,
        candidates=args.transition_candidates,
        maps=maps,
        direction=args.direction,
        smooth=not args.no_smooth,
        connectivity=args.connectivity
        if getattr(args, "connectivity_given", False)
        else INTERCELL_CONNECTIVITY,
        backend=args.backend,
        strict=args.strict,
        **{name: getattr(args, name) for name in CONSTRAINTS},
    )
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        for text in plan.path.warnings:
            warnings.warn(f"{plan.path.objective} plan: {text}", UserWarning, stacklevel=1)
    out = folder.path
    doc = plan.to_dict()
    doc["speed_deg_per_s"] = float(args.speed)
    doc["duration_s"] = plan.length_deg / float(args.speed)
    write_json(out / "plan.json", doc)
    write_text_atomic(out / "trajectory.csv", intercell_csv(scene, plan, speed=args.speed))
    files = ["plan.json", "trajectory.csv"]
    if not args.no_figures:
        files += _intercell_figures(plan, maps, out)
    if args.json:
        print(json_text(doc), end="")
        return 0
    p = plan.path
    info(
        args,
        f"inter-cell plan of scene {scene.name!r}: ({args.start[0]:g}, {args.start[1]:g}) "
        f"formation {plan.segments[0].formation.label} -> ({args.goal[0]:g}, "
        f"{args.goal[1]:g}) formation {plan.segments[-1].formation.label}, "
        f"{atlas.theta1_deg.size} x {atlas.theta2_deg.size} grid -> {args.out}/",
    )
    for i, s in enumerate(plan.segments):
        steps = [n for n, v in (("start", s.start_step_deg), ("goal", s.goal_step_deg)) if v]
        note = f"; planned {' and '.join(steps)} 1e-06 deg inside its side" if steps else ""
        info(
            args,
            f"  segment {i + 1}: formation {s.formation.label}, sheet {s.plan.sheet}, "
            f"{s.plan.n_waypoints} waypoints, length {s.plan.length_deg:.4g} deg, "
            f"{s.plan.objective} {_fmt(s.plan.objective_value)}{note}",
        )
        if i < len(plan.transitions):
            t = plan.transitions[i]
            info(
                args,
                f"  transition {i + 1}: vertex {t.edge[0] + 1} -> {t.edge[1] + 1} on {t.link} "
                f"at ({t.theta_deg[0]:.6g}, {t.theta_deg[1]:.6g}) deg "
                f"(best of {t.candidates} candidate points)",
            )
    pen = f", penalised {_fmt(plan.penalised_objective_value)}" if plan.transition_penalty else ""
    sec = plan.search["seconds"]
    info(
        args,
        f"  whole plan: length {p.length_deg:.4g} deg, {p.objective} "
        f"{_fmt(p.objective_value)}{pen}, min mu_max {_fmt(p.min_mu_max)}; "
        f"{plan.search['segments_planned']} candidate segments planned in "
        f"{sec['total']:.2f} s",
    )
    info(args, "  wrote " + ", ".join(files))
    return 0


def _intercell_figures(
    plan: InterCellPlan, maps: Mapping[tuple[int, ...], MapSet], out: Path
) -> list[str]:
    """The figures of an inter-cell plan: the whole path over the start formation's maps
    with the transitions marked, and each segment over its own formation's region."""
    from dexplan import plotting
    from dexplan.plotting import plan as pplot

    first = maps[plan.segments[0].formation.vertices]
    shown = [plan.path]
    note = (
        f"maps of the start formation {plan.segments[0].formation.label}; the path passes "
        + ", ".join(f"T{k + 1} into {t.target.label}" for k, t in enumerate(plan.transitions))
        + " (segments_region.png: each over its own region)"
    )
    makers: list[tuple[str, Any, int]] = [
        ("paths_labels.png", lambda: pplot.plot_paths_on_labels(first, shown), -1),
        ("paths_region.png", lambda: pplot.plot_paths_on_region(first, shown), 0),
        ("paths_mu_max.png", lambda: pplot.plot_paths_on_quantity(first, shown, "mu_max"), 0),
        (
            "paths_velocity_margin.png",
            lambda: pplot.plot_paths_on_quantity(first, shown, "velocity_margin_deg"),
            0,
        ),
    ]
    written = []
    for name, make, panel in makers:
        fig = make()
        ax = fig.axes[Sheet(plan.path.sheet).ordinal if panel < 0 else panel]
        pplot.mark_transitions(ax, plan)
        fig.suptitle(f"{fig.get_suptitle()}\n{note}".lstrip("\n"), fontsize=10)
        plotting.save_figure(fig, out / name)
        written.append(name)
    seg_maps = [maps[s.formation.vertices] for s in plan.segments]
    plotting.save_figure(pplot.plot_intercell_segments(seg_maps, plan), out / "segments_region.png")
    written.append("segments_region.png")
    return written
