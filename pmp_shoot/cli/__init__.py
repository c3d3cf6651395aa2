"""The ``pmp-shoot`` command line: one subcommand per module of this package (`solve`, `transcribe`,
``verify``, ``continue_``, ``atlas``), option helpers in `pmp_shoot.cli.options`.

Exit codes (documented in the README):

- 0: done (converged, verified);
- 1: computed, but not converged or a condition fails (the reason on one line);
- 2: bad input (a one-line message, checked before any computation);
- 3: pmp_shoot could not do what was asked (a limit, a failed write: one line);
- 4: an internal error (a bug: one line; the traceback with ``--debug``);
- 130: interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback
from collections.abc import Sequence

from .exits import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_NOT_CONVERGED,
    EXIT_OK,
    EXIT_TERMINATED,
)

#: subcommand modules of pmp_shoot.cli; each has ``add_parser(subparsers)`` and ``run(args)``
COMMANDS = ("solve", "transcribe", "verify", "continue_", "atlas")
#: each subcommand's one-line help (the top-level ``--help`` prints these without importing the
#: subcommands, hence without numpy's companions: scipy, sympy, numba)
COMMAND_HELP = {
    "solve": "solve the shooting equations from a guess (the default command)",
    "transcribe": "direct transcription (Heun + IPOPT) and its structure",
    "verify": "second-order sufficient conditions, conjugate points, sensitivities",
    "continue": "follow extremals along a parameter (arclength continuation)",
    "atlas": "extremals over a grid of one or two parameters (process pool or Dask)",
}
_DESCRIPTION = "Indirect shooting for Pontryagin boundary-value problems."

__all__ = ["main", "build_parser", "usage_summary", "help_markdown", "EXIT_OK", "EXIT_NOT_CONVERGED",
           "EXIT_BAD_INPUT", "EXIT_FAILED", "EXIT_INTERNAL"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        sys.stderr.write(f"pmp-shoot: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser of ``argv`` in two stages: the model ``argv`` names (``--model``, else the default)
    is loaded first, and its declared parameter flags (``ModelData.options``) become options."""
    from .options import check_model_flags, command_model

    model = command_model(argv)
    parser, sub = _top_parser()
    for name in COMMANDS:
        module = importlib.import_module(f"pmp_shoot.cli.{name}")
        module.add_parser(sub, model)
    for p in _subparsers(parser).values():
        check_model_flags(p)
    return parser


def _top_parser() -> tuple[argparse.ArgumentParser, argparse._SubParsersAction]:
    parser = _Parser(prog="pmp-shoot", description=_DESCRIPTION)
    parser.add_argument("--debug", action="store_true", help="show the traceback of an internal error")
    return parser, parser.add_subparsers(dest="command", parser_class=_Parser)


def _top_help() -> str:
    """The top-level ``--help``, from `COMMAND_HELP` (the same text the full parser prints)."""
    parser, sub = _top_parser()
    for name, text in COMMAND_HELP.items():
        sub.add_parser(name, help=text)
    return parser.format_help()


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def usage_summary(width: int = 100) -> str:
    """One usage block per subcommand, as ``--help`` prints it (the README's command summary)."""
    os.environ["COLUMNS"] = str(width)
    blocks = []
    for sub in _subparsers(build_parser()).values():
        lines = sub.format_usage().rstrip().splitlines()
        blocks.append("\n".join([lines[0].replace("usage: ", "", 1)] + [ln[len("usage: "):] for ln in lines[1:]]))
    return "\n".join(blocks) + "\n"


def help_markdown(width: int = 100) -> str:
    """The full ``--help`` of every subcommand, as a Markdown page (docs/cli.md)."""
    os.environ["COLUMNS"] = str(width)
    parser = build_parser()
    out = ["# Command line", "",
           "Generated from `pmp-shoot --help` (`python -m pmp_shoot.cli --markdown`); a test keeps it equal",
           "to the parser.", "", "```", parser.format_help().rstrip(), "```", ""]
    for name, sub in _subparsers(parser).items():
        out += [f"## pmp-shoot {name}", "", "```", sub.format_help().rstrip(), "```", ""]
    return "\n".join(out)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the process is, so that it unwinds as a Ctrl-C does: workers
    stopped, temporary files removed, results already written kept (exit 143)."""


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated()


def _terminate_as_interrupt() -> None:
    """SIGTERM handled as an interrupt (`Terminated`) in the main thread of the process."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _raise_terminated)


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    if args_list[:1] == ["--markdown"]:
        sys.stdout.write(help_markdown())
        return EXIT_OK
    debug = "--debug" in args_list
    if debug:
        args_list = [a for a in args_list if a != "--debug"]
    if args_list in (["-h"], ["--help"]):
        sys.stdout.write(_top_help())
        return EXIT_OK
    from ..errors import InputError, PmpError
    from ..flow import compiled

    compiled.announce = lambda line: sys.stderr.write(f"pmp-shoot: {line}\n")
    _terminate_as_interrupt()
    if not args_list or (args_list[0].startswith("-") and args_list[0] not in ("-h", "--help")):
        args_list = ["solve", *args_list]
    try:
        parser = build_parser(args_list)
        args = parser.parse_args(args_list)
        if not getattr(args, "run", None):
            parser.error("no command given")
        return int(args.run(args))
    except SystemExit as exc:
        return int(exc.code) if isinstance(exc.code, int) else EXIT_BAD_INPUT
    except InputError as exc:
        sys.stderr.write(f"pmp-shoot: error: {exc}\n")
        return EXIT_BAD_INPUT
    except PmpError as exc:
        sys.stderr.write(f"pmp-shoot: failed: {exc}\n")
        return EXIT_FAILED
    except Terminated:
        sys.stderr.write("pmp-shoot: terminated\n")
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        sys.stderr.write("pmp-shoot: interrupted\n")
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - no input ends in a traceback: a bug is one line, exit 4
        if debug:
            traceback.print_exc()
        where = traceback.extract_tb(exc.__traceback__)[-1]
        place = f"{where.filename.rsplit('/', 1)[-1]}:{where.lineno}"
        sys.stderr.write(f"pmp-shoot: internal error: {type(exc).__name__}: {exc} (at {place}; "
                         "run with --debug for the traceback)\n")
        return EXIT_INTERNAL

