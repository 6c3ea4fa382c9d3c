"""The ``neurofuzzy`` command line.

Each sub-command lives in its own module of this package and exposes ``register(subparsers)``, which adds its
parser and sets ``func`` (a callable taking the parsed ``argparse.Namespace`` and returning an exit code).
Bad input raises ``ValueError``/``TypeError``/``FileNotFoundError`` (or :class:`CLIError`); ``main`` turns it into
one clear line on stderr and exit code 2, never a traceback. So do the system's errors, each with the path and what
to do (:func:`describe_system_error`): any ``OSError`` (a read-only folder, a file where a folder is needed, a full
disk...), torch's ``RuntimeError`` from a failed write (``[enforce fail at inline_container.cc...] unexpected pos``:
disk full?), ``MemoryError`` and torch's out-of-memory ``RuntimeError``, and a run folder locked by another process.
Warnings of files loaded without a content hash are printed as one line too.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import re
import sys
import warnings
from typing import Sequence

__all__ = ["main", "CLIError"]

#: sub-command modules, in the order ``--help`` lists them
COMMAND_MODULES = ("simulate", "infosets", "plot", "anfis", "run", "export", "predict", "config")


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
    from neurofuzzy.utils.lock import FolderLockedError

    kinds += [SimulationError, FolderLockedError]
    if launched_by_torchrun():
        from neurofuzzy.distributed import DistributedError

        kinds.append(DistributedError)
    return tuple(kinds)


_SHRINK = "fewer parameter points, a larger simulation step or record_every, or a machine with more memory"
_OOM = re.compile(r"can't allocate memory|out of memory|DefaultCPUAllocator|Cannot allocate memory", re.I)
_TEMP = re.compile(r"(?P<dir>^|.*/)\.(?P<name>[^/]+)\.[A-Za-z0-9_]{8}\.tmp$")


def _user_path(name) -> str:
    """The path the user knows: a temporary file of an atomic write ``DIR/.NAME.XXXXXXXX.tmp`` becomes ``DIR/NAME``."""
    text = str(name)
    m = _TEMP.match(text)
    return f"{m.group('dir')}{m.group('name')}" if m else text


def _os_error_line(exc: OSError) -> str:
    path = _user_path(exc.filename) if exc.filename is not None else None
    where = f"{path}: " if path else ""
    code = exc.errno
    if code in (errno.ENOSPC, getattr(errno, "EDQUOT", -1)):
        full = "no space left on the device" if code == errno.ENOSPC else "disk quota exceeded"
        detail = "" if not exc.strerror or "disk full?" not in exc.strerror else f" ({exc.strerror})"
        return f"{where}{full}{detail}; free some space or write elsewhere (--out), then run the command again"
    if code == errno.EROFS:
        return f"{where}read-only file system; give an output path on a writable disk"
    if code in (errno.EACCES, errno.EPERM):
        return f"{where}permission denied; choose a folder you can write to, or change its permissions"
    if code == errno.EEXIST:
        return f"{where}exists and is a file where a folder is needed; give another path, or move that file away"
    if code == errno.ENOTDIR:
        return f"{where}a part of this path is a file, not a folder; give another path, or move that file away"
    if code == errno.EISDIR:
        return f"{where}is a folder where a file is needed; give a file name"
    if code == errno.ENOENT:
        return f"{where}no such file or folder; check the path"
    if code == errno.ENAMETOOLONG:
        return f"{where}file name too long; give a shorter path"
    if code == errno.EMFILE:
        return "too many open files; raise the limit (ulimit -n) or run fewer processes at once"
    if code == errno.ENOMEM:
        return f"out of memory ({exc.strerror}); try {_SHRINK}"
    why = exc.strerror or str(exc) or type(exc).__name__
    return f"{where}{why} ({type(exc).__name__}); check the path and the disk, then run the command again"


def describe_system_error(exc: BaseException) -> str | None:
    """One line for an error of the system (files, disk, memory), with the path and a suggestion; None for any
    other exception (a bug, which keeps its traceback)."""
    if isinstance(exc, OSError):
        return _os_error_line(exc)
    if isinstance(exc, MemoryError):
        return f"out of memory (MemoryError); try {_SHRINK}"
    if isinstance(exc, RuntimeError):
        text = str(exc)
        first = text.strip().splitlines()[0] if text.strip() else ""
        if _OOM.search(text):
            m = re.search(r"allocate (\d+) bytes", text)
            how = f" ({float(m.group(1)) / 1e9:.4g} GB in one allocation)" if m else ""
            return f"out of memory{how}: {first[:160]}; try {_SHRINK}"
        from neurofuzzy.utils.files import is_disk_full_error

        if is_disk_full_error(exc):
            return f"a file could not be written (torch: {first[:120]}): disk full? free some space or write " \
                   "elsewhere (--out), then run the command again"
    return None


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    return f"neurofuzzy: warning: {message}\n"


def with_threads_option(command):
    """Run ``command(args)`` with its ``--threads`` as the process's thread setting for its duration (the commands
    that take ``--threads``: simulate, infosets)."""
    import functools

    @functools.wraps(command)
    def wrapped(args: argparse.Namespace) -> int:
        from neurofuzzy.cli import CLIError
        from neurofuzzy.utils.threads import scoped_threads

        if args.threads is not None and args.threads < 1:
            raise CLIError(f"--threads must be a positive integer, got {args.threads}")
        with scoped_threads(args.threads):
            return command(args)

    return wrapped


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
    formatwarning, warnings.formatwarning = warnings.formatwarning, _one_line_warning
    try:
        code = int(args.func(args) or 0)
        ok = code == 0
        return code
    except KeyboardInterrupt:
        print("neurofuzzy: interrupted", file=sys.stderr)
        return 130
    except _one_line_errors() as exc:
        if isinstance(exc, OSError) and exc.errno is not None:  # a FileNotFoundError from the system, not ours
            print(f"neurofuzzy {args.command}: error: {_os_error_line(exc)}", file=sys.stderr)
        else:
            print(f"neurofuzzy {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (OSError, MemoryError, RuntimeError) as exc:
        line = describe_system_error(exc)
        if line is None:
            raise
        print(f"neurofuzzy {args.command}: error: {line}", file=sys.stderr)
        return 2
    finally:
        warnings.formatwarning = formatwarning
        if launched_by_torchrun():
            from neurofuzzy.distributed import shutdown

            shutdown(sync=ok)
