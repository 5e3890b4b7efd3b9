"""Entry point of the ``uavgso`` command: builds the sub-command parsers and maps errors to exit codes.

Each command module exposes ``register(subparsers)``, which adds its parsers and sets ``func`` (a callable
taking the parsed ``argparse.Namespace`` and returning an exit code).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import signal
import sys
from collections.abc import Sequence

from .. import __version__
from ..errors import Terminated, UavgsoError, interrupted_exit_code

# Modules that add sub-commands, in the order their commands appear in --help.
COMMAND_MODULES = ("plan", "export", "plot_cmd", "link_cmds", "fly", "fake_cmd", "demo", "bench")


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="uavgso", description="UAV mission planner: mGSO path planning, trajectories, MAVLink missions.")
    parser.add_argument("--version", action="version", version=f"uavgso {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output on stderr (-vv for debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__package__}.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version and usage errors: argparse's exit code
        return int(exc.code or 0)
    logging.basicConfig(level=(logging.WARNING, logging.INFO, logging.DEBUG)[min(args.verbose, 2)],
                        format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    previous = _terminate_like_ctrl_c()
    try:
        return int(args.func(args) or 0)
    except UavgsoError as exc:
        print(f"uavgso: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt as exc:
        print(f"uavgso: {'terminated' if isinstance(exc, Terminated) else 'interrupted'}", file=sys.stderr)
        return interrupted_exit_code(exc)
    except BrokenPipeError:
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _terminate_like_ctrl_c() -> object:
    """SIGTERM raises :class:`Terminated` in the main thread, so it runs the same safe stop as Ctrl-C
    (hold, then stop streaming); returns the handler it replaced (None off the main thread)."""
    def handler(_signum: int, _frame: object) -> None:
        raise Terminated()

    try:
        return signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread (main() called from a test's worker)
        return None
