"""``dexplan muspace``: the contact modes over per-contact friction at one configuration
(what happens beyond mu_max)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from dexplan.cli._common import (
    add_scene_argument,
    add_theta_argument,
    add_velocity_argument,
    finite_float,
    info,
    json_text,
    scene_from_args,
)
from dexplan.mechanics import SHEETS
from dexplan.mechanics.statics import LABEL_NAMES

__all__ = ["MUSPACE_FILES", "muspace_document", "register", "run_muspace"]

#: The files ``dexplan muspace --out DIR`` writes.
MUSPACE_FILES = ("muspace.json", "muspace_slices.png", "muspace_equal_mu.png")


def register(sub: argparse._SubParsersAction, common: list[argparse.ArgumentParser]) -> None:
    """Add ``muspace``."""
    p = sub.add_parser(
        "muspace",
        parents=common,
        help="contact modes over per-contact friction at one configuration",
        description="The mu-space at one configuration: the largest cube [0, m]^3 of "
        "friction vectors that keeps every contact sliding, the bound on each mu_i alone, "
        "the contact modes along equal friction from 0 to --max-mu, and the fraction of "
        "[0, max-mu]^3 each set of consistent modes covers.",
    )
    add_scene_argument(p)
    add_theta_argument(p)
    add_velocity_argument(p)
    p.add_argument("--sheet", choices=list(SHEETS), default="+", help="solution sheet")
    p.add_argument(
        "--max-mu",
        type=finite_float,
        default=2.0,
        help="the mu-space is [0, MAX_MU]^3 (default 2)",
    )
    p.add_argument("--json", action="store_true", help="print a JSON document")
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="also write muspace.json, muspace_slices.png and muspace_equal_mu.png into DIR",
    )
    p.set_defaults(run=run_muspace)


# ----------------------------------------------------------------------------


def muspace_document(space: Any) -> dict[str, Any]:
    """The ``dexplan muspace --json`` document of a :class:`~dexplan.mechanics.muspace.
    MuSpace` (infinite bounds become null in JSON)."""
    return {
        "scene": space.scene_name,
        "theta_deg": list(space.theta_deg),
        "sheet": space.sheet,
        "joint_velocity": [float(v) for v in space.joint_velocity],
        "contacts": list(space.contact_names),
        "max_mu": space.max_mu,
        "label": space.label,
        "all_sliding": space.all_sliding,
        "mu_max": space.mu_max,
        "cube": space.cube,
        "axis_bounds": space.axis_bounds.tolist(),
        "equal_mu": [
            {"from": iv.lower, "to": iv.upper, "modes": list(iv.modes)} for iv in space.equal_mu
        ],
        "volume_fractions": [
            {"modes": list(v.modes), "fraction": v.fraction} for v in space.volume_fractions
        ],
        "volume_samples": space.volume_samples,
    }


def _bound(x: float | None) -> str:
    return "unbounded" if x is None or not np.isfinite(x) else f"{x:.6g}"


def _modes_text(modes: list[str]) -> str:
    return " ".join(modes) if modes else "none (jam)"


def _table(doc: dict[str, Any]) -> str:
    deg = ", ".join(f"{t:g}" for t in doc["theta_deg"])
    vel = ", ".join(f"{v:g}" for v in doc["joint_velocity"])
    lines = [
        f"scene {doc['scene']!r}   theta = ({deg}) deg   sheet {doc['sheet']}   "
        f"joint velocity = ({vel})   mu in [0, {doc['max_mu']:g}]^3",
        *(
            [
                f"label {doc['label']} {LABEL_NAMES[doc['label']]}: the frictionless forces do "
                "not hold the object, so the all-sliding region does not contain mu = 0 (its "
                "bounds are 0)"
            ]
            if doc["label"] != 4
            else []
        ),
        f"all-sliding mode {doc['all_sliding']}: mu_max (equal friction) = "
        f"{_bound(doc['mu_max'])}, cube [0, m]^3 with m = {_bound(doc['cube'])}",
        "bound on each mu_i alone (the others 0):",
    ]
    for name, b in zip(doc["contacts"], doc["axis_bounds"], strict=True):
        lines.append(f"  {name:<24} {_bound(b)}")
    lines += ["", "equal friction mu:", f"  {'from':>12} {'to':>12}   modes"]
    for iv in doc["equal_mu"]:
        lines.append(f"  {iv['from']:>12.9f} {iv['to']:>12.9f}   {_modes_text(iv['modes'])}")
    lines += ["", f"volume of [0, {doc['max_mu']:g}]^3 ({doc['volume_samples']} samples):"]
    for v in doc["volume_fractions"]:
        lines.append(f"  {100 * v['fraction']:>7.2f} %   {_modes_text(v['modes'])}")
    return "\n".join(lines)


def _check_out(out: Path) -> None:
    """Refuse an --out that cannot be a folder before any work (its parent must be a
    writable folder, or creatable)."""
    from dexplan.errors import OutputError

    parent = out.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir() or (out.exists() and not out.is_dir()):
        raise OutputError(f"--out {out}: not a folder that can be written")


def run_muspace(args: argparse.Namespace) -> int:
    """Run ``dexplan muspace``."""
    from dexplan._io import OutputFolder, output_folder
    from dexplan.cli._common import write_json
    from dexplan.errors import ConfigurationError
    from dexplan.mechanics.muspace import mu_slices, mu_space

    if not args.max_mu > 0:
        raise ConfigurationError(f"--max-mu must be > 0, got {args.max_mu:g}")
    if args.velocity is not None and not any(args.velocity):
        raise ConfigurationError(
            f"--velocity must be non-zero, got ({args.velocity[0]:g}, {args.velocity[1]:g})"
        )
    scene = scene_from_args(args)
    if args.out is not None:
        OutputFolder.check_names(MUSPACE_FILES)
        _check_out(Path(args.out))
    theta = np.radians(np.asarray(args.theta, dtype=np.float64))
    kw: dict[str, Any] = {"sheet": args.sheet, "max_mu": args.max_mu}
    space = mu_space(scene, theta, args.velocity, **kw)
    doc = muspace_document(space)
    doc["theta_deg"] = [float(t) for t in args.theta]  # as given, not via radians
    if args.json:
        print(json_text(doc), end="")
    else:
        print(_table(doc))
    if args.out is not None:
        from dexplan import plotting

        OutputFolder.check_names(MUSPACE_FILES)
        slices = mu_slices(scene, theta, args.velocity, **kw)
        out = Path(args.out)
        with output_folder(out, command="muspace") as folder:
            write_json(folder.file("muspace.json"), doc)
            plotting.save_figure(
                plotting.plot_mu_slices(slices, space), folder.file("muspace_slices.png")
            )
            plotting.save_figure(plotting.plot_equal_mu(space), folder.file("muspace_equal_mu.png"))
        if not args.json:
            info(args, f"wrote {', '.join(MUSPACE_FILES)} -> {out}/")
    return 0
