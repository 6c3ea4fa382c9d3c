"""An exclusive lock on a run folder, so that two processes never write into one folder at once.

``with RunFolderLock(out, command="run"):`` takes an OS-level exclusive lock (``fcntl.flock``; ``msvcrt.locking``
on Windows) on the file ``.neurofuzzy.lock`` inside the folder, and writes into it who holds it (pid, command,
start time, host). The operating system releases the lock when the process ends, however it ends (a SIGKILL or
a crash included), so a dead run never leaves the folder stuck; the lock file itself stays (removing it while
another process waits on it would let two processes hold two different files).

A second process (or a second lock in the same process) gets :class:`FolderLockedError` at once, a one-line
message naming the holder::

    out/run is in use by another neurofuzzy process: pid 4242 ('run', started 2026-12-15 03:40:12 on host1); wait
    for it to finish or use another folder

:func:`remove_stale_temps` deletes the temporary files of atomic writes that a killed process left behind
(``.NAME.XXXXXXXX.tmp``, see :mod:`neurofuzzy.utils.files`); it runs only while this process holds the folder's
lock, so it never removes a file that a live writer is still writing (every writer of a run folder holds its lock).

This module uses only the standard library (the CLI and tests import it before torch).
"""

from __future__ import annotations

import json
import os
import re
import socket
import time
from pathlib import Path

__all__ = ["LOCK_NAME", "FolderLockedError", "RunFolderLock", "remove_stale_temps"]

#: the lock file inside a locked folder
LOCK_NAME = ".neurofuzzy.lock"
#: temporary files of atomic writes (kept equal to ``neurofuzzy.utils.files.TEMP_PATTERN``; a test checks it)
_TEMP_PATTERN = re.compile(r"^\.(?P<name>.+)\.[A-Za-z0-9_]{8}\.tmp$")
_HELD: dict[str, "RunFolderLock"] = {}  # folders this process holds, by resolved path

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None
    import msvcrt


class FolderLockedError(RuntimeError):
    """The folder is locked by another process (or by another lock of this one)."""


def _try_lock(fd: int) -> bool:
    try:
        if fcntl is not None:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        else:  # pragma: no cover
            os.lseek(fd, 0, os.SEEK_SET)
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
    except (BlockingIOError, PermissionError):
        return False
    except OSError as exc:  # pragma: no cover - e.g. a file system without locks
        if exc.errno in (11, 13, 35):  # EAGAIN, EACCES, EWOULDBLOCK (macOS)
            return False
        raise
    return True


def _unlock(fd: int) -> None:
    if fcntl is not None:
        fcntl.flock(fd, fcntl.LOCK_UN)
    else:  # pragma: no cover
        os.lseek(fd, 0, os.SEEK_SET)
        msvcrt.locking(fd, msvcrt.LK_UNLCK, 1)


def _holder_text(lock_file: Path) -> str:
    """Who holds the lock, from the lock file (which the holder writes just after locking: retried briefly)."""
    for _ in range(20):
        try:
            info = json.loads(lock_file.read_text(encoding="utf-8") or "null")
        except (OSError, ValueError):
            info = None
        if isinstance(info, dict) and "pid" in info:
            host = f" on {info['host']}" if info.get("host") and info["host"] != socket.gethostname() else ""
            return (f"pid {info['pid']} ({info.get('command', '?')!r}, started {info.get('started', '?')}{host})")
        time.sleep(0.01)
    return "a process that has not written its details yet"


class RunFolderLock:
    """Context manager: an exclusive lock on ``folder`` (created if missing) for the duration of ``command``.

    ``acquire()`` raises :class:`FolderLockedError` at once when another holder exists; ``release()`` (or leaving
    the ``with`` block) frees it. A process that dies frees it too. Not re-entrant: a second lock on a folder this
    process already holds is refused like any other.
    """

    def __init__(self, folder: str | os.PathLike, command: str = "run"):
        self.folder = Path(folder)
        self.command = str(command)
        self.lock_file = self.folder / LOCK_NAME
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> "RunFolderLock":
        if self._fd is not None:
            raise FolderLockedError(f"{self.folder} is already locked by this lock object")
        self.folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.lock_file, os.O_RDWR | os.O_CREAT, 0o666)  # not inherited by child processes
        if not _try_lock(fd):
            os.close(fd)
            raise FolderLockedError(f"{self.folder} is in use by another neurofuzzy process: "
                                    f"{_holder_text(self.lock_file)}; wait for it to finish or use another folder")
        info = {"pid": os.getpid(), "command": self.command, "started": time.strftime("%Y-%m-%d %H:%M:%S"),
                "host": socket.gethostname()}
        try:
            os.ftruncate(fd, 0)
            os.lseek(fd, 0, os.SEEK_SET)
            os.write(fd, json.dumps(info).encode())
        except OSError:
            pass  # the lock holds without its details (e.g. a full disk): the message then says so
        self._fd = fd
        _HELD[str(self.folder.resolve())] = self
        return self

    def release(self) -> None:
        fd, self._fd = self._fd, None
        if fd is None:
            return
        _HELD.pop(str(self.folder.resolve()), None)
        try:
            os.ftruncate(fd, 0)  # before unlocking: the next holder's details are never wiped
        except OSError:
            pass
        try:
            _unlock(fd)
        finally:
            os.close(fd)

    def remove_stale_temps(self) -> list[Path]:
        """:func:`remove_stale_temps` on this lock's folder."""
        return remove_stale_temps(self.folder)

    def __enter__(self) -> "RunFolderLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()

    def __repr__(self) -> str:
        return f"RunFolderLock({str(self.folder)!r}, command={self.command!r}, held={self.held})"


def remove_stale_temps(folder: str | os.PathLike) -> list[Path]:
    """Delete the temporary files of killed atomic writes (``.NAME.XXXXXXXX.tmp``) in ``folder`` and below;
    returns the removed paths, sorted. Refused (``RuntimeError``) unless this process holds the folder's
    :class:`RunFolderLock`, since another process could be writing them. Symbolic links are not followed."""
    folder = Path(folder)
    if str(folder.resolve()) not in _HELD:
        raise RuntimeError(f"remove_stale_temps({str(folder)!r}) needs the folder's RunFolderLock held by this "
                           "process (another process could be writing those files)")
    removed = []
    for root, _dirs, files in os.walk(folder, followlinks=False):
        for name in files:
            p = Path(root) / name
            if _TEMP_PATTERN.match(name) and p.is_file() and not p.is_symlink():
                try:
                    p.unlink()
                    removed.append(p)
                except FileNotFoundError:
                    pass
    return sorted(removed)

