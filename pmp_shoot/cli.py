"""The ``pmp-shoot`` command line: one subcommand per module of ``pmp_shoot.commands``.

Exit codes: 0 success (converged), 1 computed but not converged (the reason on one line),
2 bad input (a one-line message, never a traceback).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from .guess import GuessError
from .model import ModelError

#: subcommand modules in pmp_shoot.commands; each has ``add_parser(subparsers)`` and ``run(args)``
COMMANDS = ("solve", "transcribe", "verify", "continue_")

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT = 0, 1, 2


class InputError(ValueError):
    """Bad command-line input (a one-line reason)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        sys.stderr.write(f"pmp-shoot: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pmp-shoot",
                     description="Indirect shooting for Pontryagin boundary-value problems.")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"pmp_shoot.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"pmp_shoot.commands.{name}":
                continue
            raise
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    if not args_list or (args_list[0].startswith("-") and args_list[0] not in ("-h", "--help")):
        args_list = ["solve", *args_list]
    parser = build_parser()
    try:
        args = parser.parse_args(args_list)
        if not getattr(args, "run", None):
            parser.error("no command given")
        return int(args.run(args))
    except SystemExit as exc:
        return int(exc.code) if isinstance(exc.code, int) else EXIT_BAD_INPUT
    except (ModelError, GuessError, InputError) as exc:
        sys.stderr.write(f"pmp-shoot: error: {exc}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write("pmp-shoot: interrupted\n")
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
