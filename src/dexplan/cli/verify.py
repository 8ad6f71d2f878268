"""``dexplan verify``: check dexplan's predictions in the MuJoCo physics engine.

Needs the optional extra ``dexplan[sim]`` (MuJoCo); everything else of the command
line works without it. The exit code is 0 when every check agrees with dexplan, 1
when one does not, and 2 on bad input (as for every subcommand).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from dexplan._io import output_folder
from dexplan.cli._common import (
    add_contacts_argument,
    add_scene_argument,
    add_start_goal_arguments,
    add_theta_argument,
    add_velocity_argument,
    finite_float,
    info,
    json_text,
    scene_from_args,
    write_json,
)
from dexplan.errors import ConfigurationError
from dexplan.mechanics import SHEETS
from dexplan.model import Scene

if TYPE_CHECKING:  # the package itself is imported only when a check runs
    from dexplan.sim import IntercellReplay, ModeCheck, Motion, MuBracket, Settle

__all__ = ["MAX_JSON_SAMPLES", "register", "run_verify", "verify_document"]

#: Per-sample arrays of a motion in the JSON document are thinned to at most this many
#: samples (a plan replay records tens of thousands); the summaries use all of them.
MAX_JSON_SAMPLES: Final = 1000


def register(sub: argparse._SubParsersAction, common: list[argparse.ArgumentParser]) -> None:
    """Add ``dexplan verify``."""
    from dexplan.planning import OBJECTIVES
    from dexplan.sim import BRACKET_SPEED, BRACKET_TOL, DEFAULT_SLIDE_DEG, DEFAULT_SPEED

    p = sub.add_parser(
        "verify",
        parents=common,
        help="check the predictions in the MuJoCo physics engine (needs dexplan[sim])",
        description=(
            "Build the scene in MuJoCo and check dexplan's predictions. With --theta: place "
            "the object at dexplan's pose, settle it without friction and compare the normal "
            "forces; with --mu: drive the joints slowly along the joint-velocity direction at "
            "each friction coefficient and report per contact slide (sign) / stick / "
            "separate with forces, against dexplan recomputed at the simulated state; with "
            "--bracket: bisect on mu for where the simulated mode leaves 'all contacts "
            "sliding', beside dexplan's mu_max; with --plan or --start/--goal: replay a "
            "planned path at each --mu; with --goal-contacts (and --start/--goal), or --plan "
            "with an inter-cell plan.json: replay the inter-cell plan without friction, every "
            "vertex able to touch every link, and check where the contacts switch vertex and "
            "the final pose. Exit code 1 if a check disagrees."
        ),
    )
    add_scene_argument(p)
    add_theta_argument(
        p, required=False, help="joint angles in degrees of the configuration to check"
    )
    p.add_argument(
        "--sheet",
        choices=SHEETS,
        default=None,
        help="pose sheet (default: the one on which --theta is a valid grasp, '+' if both)",
    )
    p.add_argument(
        "--mu",
        nargs="+",
        type=finite_float,
        default=[],
        metavar="MU",
        help="friction coefficients of the slides (with --theta) and plan replays",
    )
    add_velocity_argument(
        p,
        help="joint-velocity direction of the slides and the bracket "
        "(default: the scene's nominal_joint_velocity)",
    )
    p.add_argument(
        "--degrees",
        type=finite_float,
        default=DEFAULT_SLIDE_DEG,
        metavar="D",
        help=f"joint-space distance of each slide in degrees (default {DEFAULT_SLIDE_DEG:g})",
    )
    p.add_argument(
        "--speed",
        type=finite_float,
        default=math.degrees(DEFAULT_SPEED),
        metavar="DEG_PER_S",
        help="joint-space speed of slides and replays in deg/s "
        f"(default {math.degrees(DEFAULT_SPEED):.4g}, i.e. {DEFAULT_SPEED:g} rad/s)",
    )
    p.add_argument(
        "--from-rest",
        action="store_true",
        help="switch friction on at rest (default: ramp it up while the contacts slide)",
    )
    p.add_argument(
        "--bracket",
        action="store_true",
        help="bisect on mu for the simulated switch out of 'all sliding' (needs --theta; "
        f"runs at its own slower joint speed, {BRACKET_SPEED:g} rad/s)",
    )
    p.add_argument(
        "--tol",
        type=finite_float,
        default=BRACKET_TOL,
        help=f"width of the final mu bracket (default {BRACKET_TOL:g})",
    )
    p.add_argument(
        "--plan", default=None, metavar="FILE.json", help="replay this plan.json of 'dexplan plan'"
    )
    add_start_goal_arguments(
        p, required=False, help_prefix="plan from --start to --goal and replay it: "
    )
    p.add_argument(
        "--objective", choices=tuple(OBJECTIVES), default="mu", help="objective of the plan (mu)"
    )
    p.add_argument("--grid", type=int, default=None, help="grid of the plan (default: scene's)")
    add_contacts_argument(
        p,
        help="with --start/--goal: plan an inter-cell plan to the goal with these object "
        "vertices (1-based) on the contact links, in the scene's contact order (as 'dexplan "
        "plan --goal-contacts'), and replay it without friction at --speed: the object "
        "collides as its whole polygon, the report compares the joint angles where a link's "
        "contact switches vertex with the plan's transition points and the final pose with "
        "the goal formation's (section 'intercell' of verify.json). A --plan FILE.json of an "
        "inter-cell plan is replayed the same way",
    )
    p.add_argument(
        "--modes",
        action="store_true",
        help="check the contact modes of the analysis (dexplan.mechanics.contact_modes) in "
        "MuJoCo: with --theta at each --mu (and --contact-mu), else at the built-in points "
        "of the default scene (dexplan.sim.DEFAULT_MODE_POINTS); replaces the settle/slides",
    )
    p.add_argument(
        "--contact-mu",
        nargs="+",
        type=finite_float,
        default=None,
        metavar="MU_I",
        help="with --modes and --theta: also check one friction coefficient per contact "
        "(scene contact order)",
    )
    p.add_argument("--json", action="store_true", help="print the JSON document")
    p.add_argument(
        "--out", default=None, metavar="DIR", help="write verify.json and the figures into DIR"
    )
    p.set_defaults(run=run_verify)


# ----------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------


def _pick_sheet(scene: Scene, theta_deg: tuple[float, float], sheet: str | None) -> str:
    if sheet is not None:
        return sheet
    from dexplan.mechanics import VALID, grasp_labels

    th = np.radians(np.asarray(theta_deg, dtype=np.float64))
    valid = [s for s in SHEETS if int(grasp_labels(scene, th, sheet=s)) == VALID]
    if not valid:
        raise ConfigurationError(
            f"--theta {theta_deg[0]:g} {theta_deg[1]:g} is not a valid grasp on either sheet"
        )
    return valid[0]


def _load_plan(path: str, scene: Scene) -> tuple[np.ndarray, str]:
    """Waypoints (radians) and sheet of a plan.json written by ``dexplan plan``."""
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigurationError(f"--plan {path}: file not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigurationError(f"--plan {path}: not a readable JSON file ({exc})") from None
    try:
        pts = np.array([w["theta_deg"] for w in doc["waypoints"]], dtype=np.float64)
        sheet = str(doc["sheet"])
    except (KeyError, TypeError, ValueError):
        raise ConfigurationError(
            f"--plan {path}: not a plan.json of 'dexplan plan' (needs 'sheet' and "
            "'waypoints' with 'theta_deg')"
        ) from None
    name = doc.get("scene")
    if name is not None and name != scene.name:
        raise ConfigurationError(
            f"--plan {path} is a plan for scene {name!r}, but the scene is {scene.name!r}"
        )
    return np.radians(pts), sheet


def _every(n: int) -> int:
    return max(1, math.ceil(n / MAX_JSON_SAMPLES))


def verify_document(
    scene: Scene,
    *,
    settle: Settle | None = None,
    slides: list[Motion] | None = None,
    bracket: MuBracket | None = None,
    replays: list[Motion] | None = None,
    modes: list[ModeCheck] | None = None,
    intercell: IntercellReplay | None = None,
) -> dict[str, Any]:
    """The ``dexplan verify --json`` document (also written as ``verify.json``)."""
    slides = slides or []
    replays = replays or []
    checks = [m.keeps_mode for m in [*slides, *replays]]
    checks += [c.agrees for c in modes or []]
    if intercell is not None:
        checks.append(intercell.agrees)
    if settle is not None:
        checks.append(settle.agrees())
    if bracket is not None:
        checks.append(bracket.agrees)
    return {
        "scene": scene.name,
        "fingers": [f.name for f in scene.fingers],
        "contacts": [c.to_table() for c in scene.contacts],
        "agrees": all(checks),
        "settle": None if settle is None else settle.to_dict(),
        "slides": [m.to_dict(every=_every(m.n_samples)) for m in slides],
        "bracket": None if bracket is None else bracket.to_dict(),
        "replays": [m.to_dict(every=_every(m.n_samples)) for m in replays],
        "modes": None if modes is None else [c.to_dict() for c in modes],
        "intercell": (
            None if intercell is None else intercell.to_dict(every=_every(intercell.n_samples))
        ),
    }


def _f(x: float, nd: int = 4) -> str:
    return "-" if not math.isfinite(x) else f"{x:.{nd}f}"


def _settle_table(st: Settle, labels: list[str]) -> list[str]:
    lines = [
        f"frictionless settle at theta = ({np.degrees(st.theta[0]):g}, "
        f"{np.degrees(st.theta[1]):g}) deg, sheet {st.sheet}: largest relative normal-force "
        f"error {st.max_relative_error:.2e} ({'agrees' if st.agrees() else 'DISAGREES'})",
        f"  {'contact':<22} {'MuJoCo c_n':>12} {'dexplan c_n':>12} {'rel. error':>11}",
    ]
    for i, lab in enumerate(labels):
        lines.append(
            f"  {lab:<22} {st.normal_forces[i]:>12.5f} {st.predicted_normal_forces[i]:>12.5f} "
            f"{st.relative_error[i]:>11.2e}"
        )
    return lines


def _motion_table(m: Motion, title: str) -> list[str]:
    err, rel = m.force_errors()
    ratio = m.sliding_friction_ratio()
    verdict = "agrees" if m.keeps_mode else "DISAGREES"
    lines = [f"{title}: {verdict} with dexplan over {int(m.judged.sum())} judged samples"]
    sel = m.judged
    if not sel.any():
        lines.append(
            "  no sample could be judged: the motion is too short for the transients, or "
            "dexplan's velocity margin stays below "
            f"{_verify_margin():g} deg (a contact nearly rolls)"
        )
    if sel.any():
        share = float(m.predicted_sliding[sel].mean())
        lo, hi = np.nanmin(m.predicted_mu_max[sel]), np.nanmax(m.predicted_mu_max[sel])
        what = (
            "all contacts sliding"
            if share == 1.0
            else "no all-sliding mode"
            if share == 0.0
            else f"all contacts sliding on {100 * share:.0f}% of the samples"
        )
        lines.append(
            f"  dexplan predicts {what} (mu = {m.mu:g}, mu_max = {_f(float(lo))} .. "
            f"{_f(float(hi))})"
        )
    fm = m.first_mismatch
    if fm is not None:
        t1, t2 = np.degrees(m.theta[fm])
        lines.append(
            f"  first disagreement at theta = ({t1:.4f}, {t2:.4f}) deg, "
            f"{math.degrees(float(m.travel[fm])):.4f} deg along: simulated "
            + ", ".join(_mode_name(v) for v in m.modes[fm])
            + f"; dexplan mu_max there {_f(float(m.predicted_mu_max[fm]))}"
        )
    lines.append(f"  {'contact':<22} {'simulated':>10} {'3S sign':>10} {'friction/(mu c_n)':>18}")
    for i, lab in enumerate(m.contact_labels):
        lines.append(
            f"  {lab:<22} {m.mode_summary[i]:>10} {m.predicted_summary[i]:>10} "
            f"{_f(float(ratio[i])):>18}"
        )
    if math.isfinite(err):
        lines.append(
            f"  largest normal-force error where both slide: {err:.2e} "
            f"({rel:.2e} of the largest force); largest separating push "
            f"{float(np.nanmax(m.separating_push)):.2e}"
        )
    return lines


def _verify_margin() -> float:
    """The velocity margin (degrees) below which samples are not judged."""
    from dexplan.sim import DEFAULT_MODE_TOLERANCES

    return float(DEFAULT_MODE_TOLERANCES.margin_deg)


def _mode_name(code: Any) -> str:
    from dexplan.sim import MODE_NAMES

    return MODE_NAMES[int(code)]


def _bracket_table(b: MuBracket) -> list[str]:
    t1, t2 = np.degrees(b.theta)
    lines = [
        f"mu bracket at theta = ({t1:g}, {t2:g}) deg, sheet {b.sheet}, "
        f"{math.degrees(b.speed):.3g} deg/s: "
        + ("agrees" if b.agrees else "DISAGREES")
        + " with dexplan",
        f"  MuJoCo leaves 'all sliding' between mu = {_f(b.low, 5)} and {_f(b.high, 5)}",
        f"  dexplan mu_max = {_f(b.mu_max, 5)} here, {_f(float(b.mu_max_range[0]), 5)} .. "
        f"{_f(float(b.mu_max_range[1]), 5)} at the simulated joint angles",
    ]
    if b.kind == "pole":
        lines.append(
            "  mu_max is a pole of the forces here (the grasp self-locks: forces grow without "
            "bound as mu -> mu_max); the simulation leaves the mode once its forces are "
            "large, so its bracket is a lower bound"
        )
    elif b.vanishing_contact is not None:
        lines.append(
            f"  at mu_max the normal force of contact {b.vanishing_contact + 1} vanishes; "
            f"estimated engine bias {b.bias:+.1e}"
        )
    if not b.consistent:
        lines.append("  the simulated mode does not switch cleanly (see the sliding fractions)")
    lines.append(
        "  tested mu: "
        + ", ".join(
            f"{m:.5f} ({100 * f:.0f}%)"
            for m, f in zip(b.tested_mu, b.sliding_fraction, strict=True)
        )
    )
    return lines


# ----------------------------------------------------------------------------
# run
# ----------------------------------------------------------------------------


def _check_args(args: argparse.Namespace) -> bool:
    """Refuse inconsistent options (one line each); returns whether a plan is replayed."""
    if args.theta is None and args.plan is None and args.start is None and not args.modes:
        raise ConfigurationError("give --theta T1 T2, --plan FILE.json or --start/--goal")
    if (args.start is None) != (args.goal is None):
        raise ConfigurationError("--start and --goal go together")
    if args.plan is not None and args.start is not None:
        raise ConfigurationError("give either --plan or --start/--goal, not both")
    if args.bracket and args.theta is None:
        raise ConfigurationError("--bracket needs --theta")
    replaying = args.plan is not None or args.start is not None
    intercell = args.goal_contacts is not None or _is_intercell_file(args.plan)
    if args.goal_contacts is not None and args.start is None:
        raise ConfigurationError("--goal-contacts needs --start and --goal")
    if intercell and args.mu:
        raise ConfigurationError(
            "an inter-cell replay is frictionless: leave out --mu (it checks the vertex "
            "switches and the final pose, not friction modes)"
        )
    if replaying and not args.mu and not intercell:
        raise ConfigurationError("replaying a plan needs --mu")
    for mu in args.mu:
        if not (math.isfinite(mu) and mu >= 0):
            raise ConfigurationError(f"--mu must be finite and >= 0, got {mu!r}")
    if not (math.isfinite(args.speed) and args.speed > 0):
        raise ConfigurationError(f"--speed must be a positive number of deg/s, got {args.speed!r}")
    if not (math.isfinite(args.degrees) and args.degrees > 0):
        raise ConfigurationError(f"--degrees must be positive, got {args.degrees!r}")
    return replaying


def _point_experiments(
    args: argparse.Namespace, scene: Scene, note: Callable[[str], None]
) -> tuple[Settle, list[Motion], MuBracket | None]:
    """Settle at --theta, slide at each --mu, and with --bracket bracket mu_max."""
    from dexplan import sim

    theta_deg = (args.theta[0], args.theta[1])
    sheet = _pick_sheet(scene, theta_deg, args.sheet)
    theta = np.radians(np.asarray(theta_deg, dtype=np.float64))
    speed = math.radians(args.speed)
    lead = 0.0 if args.from_rest else math.radians(sim.RAMP_DEG)
    settle = sim.settle(scene, theta, sheet=sheet)
    slides: list[Motion] = []
    for mu in args.mu:
        note(f"sliding at mu = {mu:g} for {args.degrees:g} deg at {args.speed:.3g} deg/s ...")
        slides.append(
            sim.slide(
                scene,
                theta,
                sheet=sheet,
                mu=mu,
                joint_velocity=args.velocity,
                distance=math.radians(args.degrees),
                speed=speed,
                lead=lead,
            )
        )
    bracket = None
    if args.bracket:
        note("bracketing mu_max ...")
        bracket = sim.bracket_mu_max(
            scene, theta, sheet=sheet, joint_velocity=args.velocity, tol=args.tol
        )
    return settle, slides, bracket


def _is_intercell_file(path: str | None) -> bool:
    """Whether ``path`` is a readable plan.json of an inter-cell plan (``transitions``);
    any other file is left to :func:`_load_plan` to refuse."""
    if path is None:
        return False
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    return isinstance(doc, dict) and "transitions" in doc and "segments" in doc


def _intercell(
    args: argparse.Namespace, scene: Scene, note: Callable[[str], None]
) -> IntercellReplay:
    """Plan the inter-cell plan of --goal-contacts (or read the --plan file) and replay it."""
    from dexplan import sim

    plan: Any
    if args.plan is not None:
        plan = json.loads(Path(args.plan).read_text(encoding="utf-8"))
        name = plan.get("scene")
        if name is not None and name != scene.name:
            raise ConfigurationError(
                f"--plan {args.plan} is a plan for scene {name!r}, but the scene is {scene.name!r}"
            )
    else:
        from dexplan.planning import plan_intercell

        note("planning the inter-cell plan ...")
        plan = plan_intercell(
            scene,
            start_deg=args.start,
            goal_deg=args.goal,
            goal_contacts=args.goal_contacts,
            objective=args.objective,
            sheet=args.sheet,
            grid=args.grid,
        )
    note(f"replaying the inter-cell plan without friction, {args.speed:.3g} deg/s ...")
    return sim.replay_intercell(scene, plan, speed=math.radians(args.speed))


def _intercell_table(r: IntercellReplay) -> list[str]:
    """The inter-cell replay's report: the switches, the final pose and the verdict."""
    verdict = "agrees" if r.agrees else "DISAGREES"
    lines = [
        f"inter-cell replay (frictionless, {math.degrees(r.speed):.3g} deg/s) "
        f"{' -> '.join(r.chain)}, sheets {' -> '.join(r.sheets)}: {verdict} with dexplan",
        f"  formations seen in MuJoCo: {' -> '.join(r.observed_chain)} "
        f"({r.n_samples} samples, {r.seconds:.1f} s)",
    ]
    if r.switches:
        lines.append(
            f"  {'switch':<20} {'planned theta (deg)':>22} {'MuJoCo theta (deg)':>22} "
            f"{'error deg':>10} {'along path':>11}"
        )
    for sw in r.switches:
        name = f"{sw.edge[0] + 1} -> {sw.edge[1] + 1} on {sw.link}"
        planned = f"({sw.predicted_theta_deg[0]:.4f}, {sw.predicted_theta_deg[1]:.4f})"
        seen = (
            f"({sw.theta_deg[0]:.4f}, {sw.theta_deg[1]:.4f})"
            if math.isfinite(sw.error_deg)
            else "not seen"
        )
        along = f"{sw.travel_error_deg:+.4f}" if math.isfinite(sw.travel_error_deg) else "-"
        lines.append(
            f"  {name:<20} {planned:>22} {seen:>22} {_f(sw.error_deg):>10} {along:>11}"
            + ("" if sw.agrees else "  DISAGREES")
        )
    if r.switches:
        lines.append(
            f"  (switch: the new vertex carries half the link's force; tolerance "
            f"{r.switches[0].tol_deg:g} deg)"
        )
    lines += [
        f"  final pose: position error {r.final_position_error:.2e} of the scene's size "
        f"(tolerance {r.position_rtol:g}), angle error {r.final_angle_error_deg:.4f} deg "
        f"(tolerance {r.angle_tol_deg:g})",
        f"  along the plan: largest position error {r.path_position_error:.2e}, angle error "
        f"{r.path_angle_error_deg:.4f} deg",
    ]
    return lines


def _replays(args: argparse.Namespace, scene: Scene, note: Callable[[str], None]) -> list[Motion]:
    """Replay the plan of --plan (or planned from --start to --goal) at each --mu."""
    from dexplan import sim

    if args.plan is not None:
        waypoints, plan_sheet = _load_plan(args.plan, scene)
        path: Any = waypoints
    else:
        from dexplan.planning import plan_path

        note("planning ...")
        path = plan_path(
            scene,
            start_deg=args.start,
            goal_deg=args.goal,
            objective=args.objective,
            sheet=args.sheet,
            grid=args.grid,
        )
        plan_sheet = path.sheet
    speed = math.radians(args.speed)
    lead = 0.0 if args.from_rest else math.radians(sim.RAMP_DEG)
    out = []
    for mu in args.mu:
        note(f"replaying the plan at mu = {mu:g}, {args.speed:.3g} deg/s ...")
        out.append(sim.replay_path(scene, path, mu=mu, sheet=plan_sheet, speed=speed, lead=lead))
    return out


def _report(
    scene: Scene,
    doc: dict[str, Any],
    settle: Settle | None,
    slides: Sequence[Motion],
    bracket: MuBracket | None,
    replays: Sequence[Motion],
) -> str:
    """The printed report: a table per experiment and the verdict."""
    labels = [c.describe() for c in scene.contacts]
    lines = [f"scene {scene.name!r}: MuJoCo check of dexplan's predictions"]
    if settle is not None:
        lines += ["", *_settle_table(settle, labels)]
    for m in slides:
        lines += ["", *_motion_table(m, f"slide at mu = {m.mu:g}")]
    if bracket is not None:
        lines += ["", *_bracket_table(bracket)]
    for m in replays:
        lines += ["", *_motion_table(m, f"plan replay at mu = {m.mu:g}")]
    lines += ["", "all checks agree" if doc["agrees"] else "some checks DISAGREE"]
    return "\n".join(lines)


def run_verify(args: argparse.Namespace) -> int:
    """Run ``dexplan verify``."""
    from dexplan import sim

    scene = scene_from_args(args)
    replaying = _check_args(args)
    sim.require_mujoco()  # the clear "pip install 'dexplan[sim]'" message, before any work
    quiet = args.quiet or args.json

    def note(text: str) -> None:
        if not quiet:
            print(text, file=sys.stderr, flush=True)

    settle: Settle | None = None
    bracket: MuBracket | None = None
    slides: list[Motion] = []
    modes = _mode_checks(args, scene, note) if args.modes else None
    if args.theta is not None and not args.modes:
        settle, slides, bracket = _point_experiments(args, scene, note)
    inter = (
        _intercell(args, scene, note)
        if args.goal_contacts is not None or _is_intercell_file(args.plan)
        else None
    )
    replays = _replays(args, scene, note) if replaying and inter is None else []
    doc = verify_document(
        scene,
        settle=settle,
        slides=slides,
        bracket=bracket,
        replays=replays,
        modes=modes,
        intercell=inter,
    )
    written: list[str] = []
    if args.out is not None:
        with output_folder(args.out, command="verify") as folder:
            written = _write_outputs(folder.path, doc, slides, bracket, replays)
    if args.json:
        print(json_text(doc), end="")
    else:
        report = _report(scene, doc, settle, slides, bracket, replays)
        if modes is not None:
            head, _, tail = report.rpartition("\n\n")
            report = "\n".join([head, "", *_modes_table(modes), "", tail])
        if inter is not None:
            head, _, tail = report.rpartition("\n\n")
            report = "\n".join([head, "", *_intercell_table(inter), "", tail])
        print(report)
        if args.out is not None:
            info(args, f"wrote {', '.join(written)} into {args.out}/")
    return 0 if doc["agrees"] else 1


def _write_outputs(
    out: Path,
    doc: dict[str, Any],
    slides: list[Motion],
    bracket: MuBracket | None,
    replays: list[Motion],
) -> list[str]:
    """Write verify.json and the figures into ``out``; return the file names."""
    from dexplan import plotting
    from dexplan.plotting import verify as vplot

    write_json(out / "verify.json", doc)
    written = ["verify.json"]
    figures = [(f"slide_mu{m.mu:g}.png", m) for m in slides]
    figures += [(f"replay_mu{m.mu:g}.png", m) for m in replays]
    for name, m in figures:
        plotting.save_figure(vplot.plot_motion(m), out / name)
        written.append(name)
    if bracket is not None:
        plotting.save_figure(vplot.plot_bracket(bracket), out / "bracket.png")
        written.append("bracket.png")
    return written


# ----------------------------------------------------------------------------
# --modes
# ----------------------------------------------------------------------------


def _mode_checks(
    args: argparse.Namespace, scene: Scene, note: Callable[[str], None]
) -> list[ModeCheck]:
    """The mode checks of ``--modes``: at --theta for each --mu (and --contact-mu), else
    at :data:`dexplan.sim.DEFAULT_MODE_POINTS`."""
    from dexplan import sim

    if args.theta is not None:
        mus: list[Any] = [float(m) for m in args.mu]
        if args.contact_mu is not None:
            mus.append([float(m) for m in args.contact_mu])
        if not mus:
            raise ConfigurationError("--modes with --theta needs --mu or --contact-mu")
        sheet = args.sheet or "+"
        points = [((args.theta[0], args.theta[1]), m) for m in mus]
    else:
        if args.contact_mu is not None:
            raise ConfigurationError("--contact-mu needs --theta")
        sheet = args.sheet or "+"
        points = [(t, m if len(m) > 1 else m[0]) for t, m in sim.DEFAULT_MODE_POINTS]
    velocity = args.velocity  # None: the scene's nominal direction ((1, 1) by default)
    out = []
    for theta_deg, mu in points:
        note(f"contact modes at theta = ({theta_deg[0]:g}, {theta_deg[1]:g}) deg, mu = {mu} ...")
        out.append(
            sim.check_modes(
                scene,
                np.radians(np.asarray(theta_deg, dtype=np.float64)),
                sheet=sheet,
                mu=mu,
                joint_velocity=velocity,
            )
        )
    return out


def _modes_table(checks: Sequence[ModeCheck]) -> list[str]:
    """The ``--modes`` table: per point the analysis' modes, the engine's and the verdict."""
    from dexplan.sim import MODE_FORCE_RTOL

    lines = [
        "contact modes: analysis (dexplan.mechanics.contact_modes) against MuJoCo; force "
        f"error relative per contact, verdict within {MODE_FORCE_RTOL:g} at the simulated "
        "state (at theta: dexplan's three-contact pose)",
        f"  {'theta (deg)':<14} {'mu':<17} {'analysis':<10} {'MuJoCo':<12} "
        f"{'err state':>9} {'err theta':>9}  verdict",
    ]
    for c in checks:
        t1, t2 = np.degrees(c.theta)
        mu = ",".join(f"{m:g}" for m in c.mu) if not np.all(c.mu == c.mu[0]) else f"{c.mu[0]:g}"
        ana = ",".join(c.analysis_codes) or "jam"
        obs = f"{c.observed} {100 * c.observed_fraction:.0f}%"
        es = "-" if not math.isfinite(c.state_force_error) else f"{c.state_force_error:.1e}"
        et = "-" if not math.isfinite(c.force_error) else f"{c.force_error:.1e}"
        verdict = "agrees" if c.agrees else "DISAGREES"
        if not c.friction_mapped:
            verdict += " (friction not per contact)"
        lines.append(
            f"  ({t1:g}, {t2:g}){'':<{max(0, 14 - len(f'({t1:g}, {t2:g})'))}} {mu:<17} "
            f"{ana:<10} {obs:<12} {es:>9} {et:>9}  {verdict}"
        )
        if c.jam or not c.mode_agrees:
            lines.append(
                f"    {'jam' if c.jam else 'no rigid mode seen'}: penetration "
                f"{c.penetration_start:.2e} -> {c.penetration_end:.2e}, largest force "
                f"{c.force_start:.1f} -> {c.force_end:.1f} N over the window "
                f"(growth {100 * c.force_growth:+.1f}%, peak {c.force_peak:.1f} N, "
                f"frictionless {c.frictionless_force:.2f} N), stuck-contact slip "
                f"{c.compliant_slip:.2f} of the frictionless |xi|"
            )
    return lines
