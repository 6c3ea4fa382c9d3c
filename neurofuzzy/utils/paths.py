"""Output paths checked before any work starts, so that a path mistake costs a second, not a finished simulation.

:func:`check_output_file` and :func:`check_output_folder` refuse, with one line that says what to do:

- a path under an existing file (``f/x.pt`` where ``f`` is a file): nothing can be created below a file;
- an existing folder where a file is wanted, or an existing file where a folder is wanted;
- a folder that cannot be written (read-only, no permission, a read-only file system): tested by creating and
  removing a probe file in the folder that would receive the output (or, when it does not exist yet, in its nearest
  existing ancestor, where it would be created).

They create nothing that stays: missing folders are left for the writer to create. The error is
:class:`OutputPathError`, a ``ValueError`` (the CLI prints it as one line, exit code 2).
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["OutputPathError", "check_output_file", "check_output_folder"]


class OutputPathError(ValueError):
    """An output path that cannot receive the output."""


def _label(flag: str | None, path: Path) -> str:
    return f"{flag} {path}" if flag else str(path)


def _nearest_existing(path: Path) -> Path:
    """The path itself or its nearest ancestor that exists (as anything)."""
    p = path
    while not os.path.lexists(p):
        if p.parent == p:
            break
        p = p.parent
    return p


def _probe(folder: Path) -> OSError | None:
    """Create and remove a probe file in ``folder``; the error, if that fails."""
    name = folder / f".neurofuzzy-write-probe-{os.getpid()}"
    try:
        fd = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:  # left by a killed process of the same pid: it proves the folder writable enough
        try:
            os.unlink(name)
        except OSError as exc:
            return exc
        return None
    except OSError as exc:
        return exc
    os.close(fd)
    try:
        os.unlink(name)
    except OSError as exc:
        return exc
    return None


def _check_parent_chain(path: Path, label: str, kind: str) -> None:
    """``path`` does not exist: its nearest existing ancestor must be a writable folder."""
    base = _nearest_existing(path.parent if str(path.parent) else Path("."))
    if not base.is_dir():
        raise OutputPathError(f"{label}: {base} is a file, so no {kind} can be created under it; choose another "
                              f"path, or move {base} away")
    _check_writable(base, label)


def _check_writable(folder: Path, label: str) -> None:
    err = _probe(folder)
    if err is None:
        return
    import errno

    why = {errno.EROFS: "is on a read-only file system", errno.ENOSPC: "is on a full disk",
           errno.EDQUOT: "is over its disk quota"}.get(err.errno)
    what = "choose a folder on a writable disk" if why else "choose a folder you can write to, or change its permissions"
    why = why or f"is not writable ({err.strerror})"
    raise OutputPathError(f"{label}: the folder {folder} {why}; {what}")


def check_output_file(path: str | os.PathLike | None, *, flag: str | None = "--out",
                      example: str | None = None) -> Path | None:
    """Refuse an output file path that cannot be written (see the module docstring); returns it as a ``Path``.

    An existing file is fine (it will be replaced atomically, which needs only its folder to be writable).
    ``flag`` is the option that gave the path, for the message (``None``: just the path); ``example`` a file name
    to suggest when the path is a folder (``dataset.pt`` gives "e.g. out/dataset.pt"). ``None`` (an optional
    output not asked for) passes.
    """
    if path is None:
        return None
    path = Path(path)
    label = _label(flag, path)
    if not str(path) or path.name in ("", ".", ".."):
        raise OutputPathError(f"{label}: give a file name")
    if path.is_dir():
        hint = f", e.g. {path / example}" if example else ""
        raise OutputPathError(f"{label} is a folder where a file is needed; give a file name{hint}")
    if os.path.lexists(path):
        parent = path.parent if str(path.parent) else Path(".")
        _check_writable(parent, label)
        return path
    _check_parent_chain(path, label, "file")
    return path


def check_output_folder(path: str | os.PathLike | None, *, flag: str | None = "--out") -> Path | None:
    """Refuse an output folder that cannot be written (see the module docstring); returns it as a ``Path``.

    An existing folder must be writable; a missing one must be creatable (its nearest existing ancestor a writable
    folder). Nothing is created. ``None`` passes.
    """
    if path is None:
        return None
    path = Path(path)
    label = _label(flag, path)
    if os.path.lexists(path) and not path.is_dir():
        raise OutputPathError(f"{label} is a file where a folder is needed; give a folder path, or move the file "
                              "away")
    if path.is_dir():
        _check_writable(path, label)
        return path
    _check_parent_chain(path, label, "folder")
    return path
