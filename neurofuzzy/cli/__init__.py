"""The ``neurofuzzy`` command line.

Each sub-command lives in its own module of this package and exposes ``register(subparsers)``, which adds its
parser and sets ``func`` (a callable taking the parsed ``argparse.Namespace`` and returning an exit code).
Bad input raises ``ValueError``/``TypeError``/``FileNotFoundError`` (or :class:`CLIError`); ``main`` turns it into
one clear line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

__all__ = ["main", "CLIError", "COMMAND_MODULES", "launched_by_torchrun"]

#: sub-command modules, in the order ``--help`` lists them
COMMAND_MODULES = ("simulate", "infosets", "plot", "anfis", "run", "export", "predict")


class CLIError(Exception):
    """An error meant for the command-line user: printed as one line, exit code 2."""


def launched_by_torchrun() -> bool:
    """True under ``torchrun`` with more than one process (then run, simulate and infosets go distributed)."""
    import os

    try:
        return int(os.environ.get("WORLD_SIZE", "1")) > 1
    except ValueError:
        return False


def _one_line_errors() -> tuple:
    """Exception types shown as one line: bad input, plus a failed rank or a strict-mode simulation failure."""
    kinds = [CLIError, ValueError, TypeError, FileNotFoundError, IsADirectoryError, PermissionError]
    from neurofuzzy.dynamics import SimulationError

    kinds.append(SimulationError)
    if launched_by_torchrun():
        from neurofuzzy.distributed import DistributedError

        kinds.append(DistributedError)
    return tuple(kinds)


def build_parser() -> argparse.ArgumentParser:
    from neurofuzzy import __version__

    parser = argparse.ArgumentParser(
        prog="neurofuzzy",
        description="Neuro-fuzzy models of underwater-vehicle motion under fuzzy parameter uncertainty.",
    )
    parser.add_argument("--version", action="version", version=f"neurofuzzy {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"neurofuzzy.cli.{name}")
        except ModuleNotFoundError as exc:  # a stage not built yet
            if exc.name != f"neurofuzzy.cli.{name}":
                raise
            continue
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    ok = False
    try:
        code = int(args.func(args) or 0)
        ok = code == 0
        return code
    except KeyboardInterrupt:
        print("neurofuzzy: interrupted", file=sys.stderr)
        return 130
    except _one_line_errors() as exc:
        print(f"neurofuzzy {args.command}: error: {exc}", file=sys.stderr)
        return 2
    finally:
        if launched_by_torchrun():
            from neurofuzzy.distributed import shutdown

            shutdown(sync=ok)
