"""``dexplan point``: everything known at one configuration, both sheets."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

import numpy as np

from dexplan.cli._common import (
    add_scene_argument,
    add_theta_argument,
    add_velocity_mu_arguments,
    fmt_mu,
    json_text,
    scene_from_args,
)
from dexplan.mechanics import LABEL_NAMES, SHEETS, GraspAnalysis, analyse, as_friction
from dexplan.mechanics.modes import MuMaxCause, consistent_codes, mu_max_cause
from dexplan.model import Scene

__all__ = ["point_document", "register", "run_point"]


def register(sub: argparse._SubParsersAction, common: list[argparse.ArgumentParser]) -> None:
    """Add ``point``."""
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


# ----------------------------------------------------------------------------


def _sheet_document(r: GraspAnalysis, cause: MuMaxCause, modes: tuple[str, ...]) -> dict[str, Any]:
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
        # what happens at and beyond mu_max (docs/mechanics.md, contact modes)
        "mu_max_cause": val(cause.cause),
        "mu_max_contact": val(None if cause.contact is None else cause.contact + 1),
        "modes_above_mu_max": val(list(cause.modes_above)),
        "modes": val(list(modes)),
    }


def point_document(
    scene: Scene,
    theta_deg: tuple[float, float],
    *,
    mu: float | Sequence[float] = 0.0,
    joint_velocity: tuple[float, float] | None = None,
) -> dict[str, Any]:
    """The ``dexplan point --json`` document (infinite mu_max becomes null in JSON).

    Per sheet, beside the analysis: ``modes`` (the consistent contact modes at ``mu``),
    ``mu_max_cause`` ("separation" of contact ``mu_max_contact``, "jam", "pole",
    "rolling" or null when unbounded) and ``modes_above_mu_max`` (the consistent modes
    just above mu_max along the friction ratio of ``mu``; [] for a jam).
    """
    theta = np.radians(np.asarray(theta_deg, dtype=np.float64))
    vel = scene.window.nominal_joint_velocity if joint_velocity is None else joint_velocity
    friction = as_friction(mu, scene.n_contacts)
    sheets = {s: analyse(scene, theta, sheet=s, mu=friction, joint_velocity=vel) for s in SHEETS}
    causes = {s: mu_max_cause(scene, theta, vel, friction, sheet=s) for s in SHEETS}
    modes = {s: consistent_codes(scene, theta, vel, friction, sheet=s) for s in SHEETS}
    unit = sheets[SHEETS[0]].joint_velocity
    return {
        "scene": scene.name,
        "theta_deg": [float(t) for t in theta_deg],
        "mu": friction.scale,
        "friction": friction.coefficients.tolist(),
        "joint_velocity": [float(v) for v in vel],
        "joint_velocity_unit": unit.tolist(),
        "fingers": [f.name for f in scene.fingers],
        "contacts": [c.to_table() for c in scene.contacts],
        "sheets": {s: _sheet_document(r, causes[s], modes[s]) for s, r in sheets.items()},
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
        f"   mu = {fmt_mu(doc['friction'])}   joint velocity = ({doc['joint_velocity'][0]:g}, "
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
        cause = d["mu_max_cause"]
        if cause is not None:
            who = f" of contact {d['mu_max_contact']}" if d["mu_max_contact"] is not None else ""
            above = ", ".join(d["modes_above_mu_max"]) or "none (no rigid mode)"
            lines.append(f"  at mu_max: {cause}{who}; modes just above: {above}")
        lines.append(
            f"  contact modes at mu = {fmt_mu(doc['friction'])}: "
            + (", ".join(d["modes"]) or "none (the grasp jams or is not held)")
        )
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
