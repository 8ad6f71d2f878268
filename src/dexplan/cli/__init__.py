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
from typing import Any, NoReturn

from dexplan.errors import DexplanError

__all__ = ["COMMANDS", "SUBCOMMANDS", "build_parser", "main"]

#: The module that registers each command, in the order ``dexplan --help`` lists them.
#: ``dexplan COMMAND ...`` imports only that one (``dexplan point`` then never loads the
#: planner, the maps or the MuJoCo bridge: ~80 ms of its start-up); ``dexplan --help`` and
#: anything else build the whole parser.
COMMANDS = {
    "scene": "dexplan.cli.scene_cmd",
    "point": "dexplan.cli.point",
    "muspace": "dexplan.cli.muspace_cmd",
    "modes": "dexplan.cli.modes_cmd",
    "map": "dexplan.cli.map_cmd",
    "cells": "dexplan.cli.cells_cmd",
    "sweep": "dexplan.cli.sweep_cmd",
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
    """An ArgumentParser whose usage errors are one line and exit code 2, and which reads
    every negative number as a value, not an option: ``-75``, ``-1.5``, ``-1e5``,
    ``-1.5e-3``, ``-inf``, ``-nan`` (argparse itself knows only the first two; the
    commands' float types then refuse what is not finite, naming the option)."""

    #: What argparse takes for a negative number (and so a value, as no option looks so).
    NEGATIVE_NUMBER: str = r"^-(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|inf(?:inity)?|nan)$"

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        import re

        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(self.NEGATIVE_NUMBER, re.IGNORECASE)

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


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread so that output folders are cleaned up."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise _Terminated


def _note_warning(command: str) -> Any:
    """A ``warnings.showwarning`` that prints each warning as one line, without source."""

    def show(message: Any, category: Any, filename: str, lineno: int, *a: Any, **k: Any) -> None:
        print(f"dexplan {command}: note: {message}", file=sys.stderr)

    return show


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code.

    0 success, 1 a check that did not pass (``verify``), 2 bad input or an output that
    cannot be written, 3 an internal error (a bug: one line, and the traceback with
    ``DEXPLAN_TRACEBACK=1``), 130 interrupted (SIGINT), 143 terminated (SIGTERM).
    """
    import os
    import signal
    import threading
    import warnings

    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv[0] if argv and argv[0] in COMMANDS else None)
    args = parser.parse_args(argv)
    command = str(args.command)
    in_main_thread = threading.current_thread() is threading.main_thread()
    old_term = signal.signal(signal.SIGTERM, _on_sigterm) if in_main_thread else None
    old_show = warnings.showwarning
    warnings.showwarning = _note_warning(command)
    try:
        return int(args.run(args))
    except DexplanError as exc:
        print(f"dexplan {command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `dexplan demo | head`: the reader has gone, not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except MemoryError:
        print(f"dexplan {command}: error: out of memory (try a smaller --grid)", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        print(
            f"dexplan {command}: error: cannot write{where}: {exc.strerror or exc}",
            file=sys.stderr,
        )
        return 2
    except KeyboardInterrupt:
        print(f"dexplan {command}: interrupted", file=sys.stderr)
        return 130
    except _Terminated:
        print(f"dexplan {command}: terminated", file=sys.stderr)
        return 143
    except Exception as exc:  # a bug: one line, never a traceback unless asked for
        if os.environ.get("DEXPLAN_TRACEBACK"):
            raise
        print(
            f"dexplan {command}: internal error: {type(exc).__name__}: {exc} "
            "(please report it; DEXPLAN_TRACEBACK=1 shows where)",
            file=sys.stderr,
        )
        return 3
    finally:
        warnings.showwarning = old_show
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
