"""``dexplan scene``: print the default scene, validate a scene file."""

from __future__ import annotations

import argparse
import sys

from dexplan.model import DEFAULT_SCENE_TOML, describe_scene, load_scene


def register(sub: argparse._SubParsersAction, common: list[argparse.ArgumentParser]) -> None:
    """Add ``dexplan scene``."""
    p = sub.add_parser(
        "scene",
        parents=common,
        help="print the default scene file or check a scene file",
        description="Print the built-in default scene (--default) or validate a scene file "
        "(check FILE). A bad file gives one line naming the key and the value, exit code 2.",
    )
    p.add_argument("--default", action="store_true", help="print the default scene file (TOML)")
    ssub = p.add_subparsers(dest="scene_action", metavar="ACTION", parser_class=type(p))
    c = ssub.add_parser("check", help="validate a scene file and describe it")
    c.add_argument("file", metavar="FILE", help="scene file (TOML)")
    # -q after "check" as well as before it; SUPPRESS keeps an earlier "scene -q check"
    # (the subparser's own default would overwrite it)
    c.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        default=argparse.SUPPRESS,
        help="print nothing when the file is valid (the exit code says it)",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run ``dexplan scene``."""
    if args.scene_action == "check":
        scene = load_scene(args.file)
        if not getattr(args, "quiet", False):
            print(f"{args.file}: OK")
            print(describe_scene(scene))
        return 0
    if args.default:
        sys.stdout.write(DEFAULT_SCENE_TOML)
        return 0
    print(
        "dexplan scene: error: give --default or 'check FILE' (see 'dexplan scene --help')",
        file=sys.stderr,
    )
    return 2
