"""The ``dexplan`` command line (the only part of dexplan that prints).

Framework
---------
Each subcommand lives in a module listed in :data:`SUBCOMMANDS`. A module defines

    def register(sub: argparse._SubParsersAction, common: list[argparse.ArgumentParser]) -> None

which adds its parser with ``sub.add_parser(NAME, parents=common, ...)`` (``common``
carries ``--quiet``) and sets ``set_defaults(run=FUNCTION)``, where
``FUNCTION(args: argparse.Namespace) -> int`` returns the exit code. Modules import
heavy libraries (matplotlib, scipy) inside their run functions, so that
``dexplan --help`` and ``dexplan point`` stay fast.

Any :class:`~dexplan.errors.DexplanError` (and an unwritable output path) becomes one
line on stderr and exit code 2; so does a command-line usage error.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import NoReturn

from dexplan.errors import DexplanError

__all__ = ["COMMANDS", "SUBCOMMANDS", "build_parser", "main"]

#: The module that registers each command, in the order ``dexplan --help`` lists them.
#: ``dexplan COMMAND ...`` imports only that one (``dexplan point`` then never loads the
#: planner, the maps or the MuJoCo bridge: ~80 ms of its start-up); ``dexplan --help`` and
#: anything else build the whole parser.
COMMANDS = {
    "scene": "dexplan.cli.scene_cmd",
    "point": "dexplan.cli.point",
    "map": "dexplan.cli.map_cmd",
    "draw": "dexplan.cli.draw",
    "plan": "dexplan.cli.plan",
    "explore": "dexplan.cli.explore",
    "animate": "dexplan.cli.explore",
    "verify": "dexplan.cli.verify",
    "demo": "dexplan.cli.demo",
}

#: Subcommand modules, each once, in that order.
SUBCOMMANDS = tuple(dict.fromkeys(COMMANDS.values()))


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``dexplan`` argument parser: the whole one, or with ``command`` (a key of
    :data:`COMMANDS`) only the subcommands of the module that registers it."""
    from dexplan import __version__

    parser = _Parser(
        prog="dexplan",
        description=(
            "Quasi-static dextrous manipulation planning: label maps, friction bound mu_max, "
            "velocity margins, contact forces, joint torques and optimal joint trajectories "
            "for a palm and two revolute fingers holding a convex polygon. Angles are degrees."
        ),
        epilog="Run 'dexplan demo' for the main job on the built-in default scene.",
    )
    parser.add_argument("--version", action="version", version=f"dexplan {__version__}")
    common = _Parser(add_help=False)
    common.add_argument(
        "-q", "--quiet", action="store_true", help="no progress bars or informational output"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in SUBCOMMANDS if command is None else (COMMANDS[command],):
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:  # a subcommand not written yet
            if exc.name == name:
                continue
            raise
        module.register(sub, [common])
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (0 success, 2 bad input)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv[0] if argv and argv[0] in COMMANDS else None)
    args = parser.parse_args(argv)
    try:
        return int(args.run(args))
    except DexplanError as exc:
        print(f"dexplan {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `dexplan demo | head`: the reader has gone, not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        print(
            f"dexplan {args.command}: error: cannot write{where}: {exc.strerror or exc}",
            file=sys.stderr,
        )
        return 2
    except KeyboardInterrupt:
        print(f"dexplan {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
