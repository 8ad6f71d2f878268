"""``dexplan modes``: every consistent contact mode at one configuration."""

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
from dexplan.mechanics import SHEETS, as_friction, unit_joint_velocity
from dexplan.mechanics.modes import LETTERS, ContactMode, contact_modes
from dexplan.model import Scene

__all__ = ["modes_document", "register", "run_modes"]


def register(sub: argparse._SubParsersAction, common: list[argparse.ArgumentParser]) -> None:
    """Add ``modes``."""
    p = sub.add_parser(
        "modes",
        parents=common,
        help="every consistent contact mode at one configuration",
        description="Every contact mode (each contact slides along +t '+', along -t '-', "
        "sticks '0' or separates 'x'; codes in the scene's contact order) that is "
        "consistent at the joint angles, the joint-velocity direction and the friction: "
        "its object twist and contact forces, or their families with bounds. No mode: the "
        "rigid grasp jams (or is not held); several: rigid-body Coulomb friction is "
        "ambiguous there.",
    )
    add_scene_argument(p)
    add_theta_argument(p)
    add_velocity_mu_arguments(p)
    p.add_argument("--sheet", choices=SHEETS, default="+", help="pose sheet (default +)")
    p.add_argument("--json", action="store_true", help="print a JSON document")
    p.set_defaults(run=run_modes)


def _mode_doc(m: ContactMode) -> dict[str, Any]:
    return {
        "code": m.code,
        "determinate": m.determinate,
        "twist": m.twist.tolist(),
        "twist_family": m.twist_family.tolist(),
        "normal_forces": None if m.normal_forces is None else m.normal_forces.tolist(),
        "tangential_forces": None if m.tangential_forces is None else m.tangential_forces.tolist(),
        "normal_force_bounds": m.normal_force_bounds.tolist(),
        "tangential_force_bounds": m.tangential_force_bounds.tolist(),
    }


def modes_document(
    scene: Scene,
    theta_deg: Sequence[float],
    *,
    sheet: str = "+",
    mu: float | Sequence[float] = 0.0,
    joint_velocity: Sequence[float] | None = None,
) -> dict[str, Any]:
    """The ``dexplan modes --json`` document.

    ``modes`` lists every consistent mode (an empty list: the grasp jams); a mode's
    forces are null where they are not unique, with their bounds beside them (null
    bounds: unbounded); the twist is (x_dot, y_dot, phi_dot) per unit joint rate, with
    the directions of its family (empty: unique).
    """
    friction = as_friction(mu, scene.n_contacts)
    vel = scene.window.nominal_joint_velocity if joint_velocity is None else joint_velocity
    theta = np.radians(np.asarray(theta_deg, dtype=np.float64))
    ms = contact_modes(scene, theta, vel, friction, sheet=sheet)
    return {
        "scene": scene.name,
        "theta_deg": [float(t) for t in theta_deg],
        "sheet": sheet,
        "mu": friction.coefficients.tolist(),
        "joint_velocity": [float(v) for v in vel],
        "joint_velocity_unit": unit_joint_velocity(scene, vel).tolist(),
        "contacts": [c.to_table() for c in scene.contacts],
        "solvable": ms.solvable,
        "modes": [_mode_doc(m) for m in ms.modes],
        "jam": ms.jam,
        "ambiguous": ms.ambiguous,
    }


def _num(x: Any) -> str:
    return "unbounded" if x is None else f"{x:.4f}"


def _table(doc: dict[str, Any]) -> str:
    links = [f"{c['link']}" for c in doc["contacts"]]
    lines = [
        f"scene {doc['scene']!r}   theta = ({doc['theta_deg'][0]:g}, {doc['theta_deg'][1]:g}) "
        f"deg   sheet {doc['sheet']}   mu = {fmt_mu(doc['mu'])}   joint velocity = "
        f"({doc['joint_velocity'][0]:g}, {doc['joint_velocity'][1]:g})",
        f"  letters per contact ({', '.join(links)}): '+' slides along +t, '-' along -t, "
        f"'0' sticks, 'x' separates  ({LETTERS})",
    ]
    if not doc["solvable"]:
        lines.append("  no pose on this sheet for these joint angles")
        return "\n".join(lines)
    if doc["jam"]:
        lines.append("  no consistent mode: the rigid grasp jams (or is not held)")
        return "\n".join(lines)
    if doc["ambiguous"]:
        lines.append(f"  {len(doc['modes'])} consistent modes: rigid-body friction is ambiguous")
    for m in doc["modes"]:
        tw = ", ".join(f"{v:.4f}" for v in m["twist"])
        fam = f" + {len(m['twist_family'])}-parameter family" if m["twist_family"] else ""
        lines.append(
            f"  mode {m['code']}: {'determinate' if m['determinate'] else 'a family'}; "
            f"twist ({tw}){fam}"
        )
        for i, link in enumerate(links):
            if m["normal_forces"] is not None:
                cn, ct = m["normal_forces"][i], m["tangential_forces"][i]
                lines.append(f"    {link:<12} c_n = {cn:10.4f}   c_t = {ct:10.4f}")
            else:
                (nlo, nhi), (tlo, thi) = (
                    m["normal_force_bounds"][i],
                    m["tangential_force_bounds"][i],
                )
                lines.append(
                    f"    {link:<12} c_n in [{_num(nlo)}, {_num(nhi)}]   "
                    f"c_t in [{_num(tlo)}, {_num(thi)}]"
                )
    return "\n".join(lines)


def run_modes(args: argparse.Namespace) -> int:
    """Run ``dexplan modes``."""
    scene = scene_from_args(args)
    doc = modes_document(
        scene,
        args.theta,
        sheet=args.sheet,
        mu=args.mu,
        joint_velocity=None if args.velocity is None else tuple(args.velocity),
    )
    print(json_text(doc) if args.json else _table(doc), end="\n" if not args.json else "")
    return 0
