"""Atomic writes and TOML I/O.

An atomic write goes to a temporary file ``.NAME.XXXXXXXX.tmp`` in the same folder, is flushed and fsync'ed, then
renamed over the target, so a killed process leaves either the old file or the new one, never half of one (the
temporary file a killed process leaves is removed at the next start of a run, see
:func:`neurofuzzy.utils.remove_stale_temps`).

- **File modes** are those of a plain ``open()``: a new file gets ``0o666 & ~umask`` (0644 under the usual umask
  022), a replaced file keeps its mode (``mkstemp`` alone would give 0600).
- **Errors** name the target, never the temporary file: an ``OSError`` while writing is raised again with the
  target's path, and torch's ``RuntimeError: [enforce fail at inline_container.cc...] unexpected pos`` (what
  ``torch.save`` raises when a write fails, e.g. on a full disk) becomes the ``OSError`` that caused it, or an
  ``OSError(ENOSPC, "... disk full?")`` when torch hid the cause.
- **Content hashes**: :func:`atomic_torch_save` stores a dict with its content hash (:mod:`neurofuzzy.utils.integrity`),
  which :func:`neurofuzzy.utils.load_torch_file` verifies.
"""

from __future__ import annotations

import errno
import io
import os
import re
import stat
import sys
import tempfile
import threading
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

import tomli_w

__all__ = ["atomic_write_bytes", "atomic_torch_save", "read_toml", "write_toml", "save_png", "current_umask",
           "TEMP_PATTERN", "is_disk_full_error"]

#: names of the temporary files of an atomic write (``tempfile.mkstemp``'s 8 random characters)
TEMP_PATTERN = re.compile(r"^\.(?P<name>.+)\.[A-Za-z0-9_]{8}\.tmp$")
_UMASK_LOCK = threading.Lock()


def current_umask() -> int:
    """The process's umask, read without changing it (``/proc/self/status`` on Linux); elsewhere by setting and
    restoring it under a lock (set to 0o022 meanwhile, not 0, so a file another thread creates in that instant is
    never world-writable)."""
    try:
        with open("/proc/self/status", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _UMASK_LOCK:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def is_disk_full_error(exc: BaseException) -> bool:
    """torch's way of saying that a write failed (``PytorchStreamWriter``: "unexpected pos ... vs ...", "file write
    failed"), most often a full disk."""
    text = str(exc)
    return isinstance(exc, RuntimeError) and ("unexpected pos" in text or "file write failed" in text
                                              or ("inline_container" in text and "write" in text))


class _RecordingWriter(io.RawIOBase):
    """A raw file around ``fd`` that remembers the first ``OSError`` of a write (torch replaces it by a
    ``RuntimeError`` without the cause)."""

    def __init__(self, fh):
        super().__init__()
        self._fh, self.error = fh, None

    def writable(self) -> bool:
        return True

    def write(self, b) -> int:
        try:
            return self._fh.write(b)
        except OSError as exc:
            if self.error is None:
                self.error = exc
            raise

    def seekable(self) -> bool:
        return self._fh.seekable()

    def seek(self, offset, whence=0) -> int:
        return self._fh.seek(offset, whence)

    def tell(self) -> int:
        return self._fh.tell()

    def flush(self) -> None:
        self._fh.flush()


def _mode_for(path: Path) -> int:
    try:
        return stat.S_IMODE(os.stat(path).st_mode)  # a replaced file keeps its mode, as with open()
    except OSError:
        return 0o666 & ~current_umask()


def _named(exc: OSError, path: Path, tmp: str) -> OSError:
    """``exc`` with the target's path instead of the temporary file's (or none)."""
    if exc.filename not in (None, tmp) and exc.filename2 in (None, str(path)):
        return exc
    return OSError(exc.errno, exc.strerror or str(exc), str(path))


def _atomic_write(path: str | os.PathLike, write) -> Path:
    """Call ``write(fh)`` on a temporary file beside ``path``, fsync it, give it the mode a plain ``open()``
    would, then rename it over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = _mode_for(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            raw = _RecordingWriter(fh)
            try:
                write(raw)
            except RuntimeError as exc:
                if raw.error is not None:
                    raise raw.error from None
                if is_disk_full_error(exc):
                    first = str(exc).strip().splitlines()[0][:120]
                    raise OSError(errno.ENOSPC, f"could not write all of it (torch: {first}): disk full?",
                                  str(path)) from None
                raise
            fh.flush()
            os.fsync(fh.fileno())
            if hasattr(os, "fchmod"):
                os.fchmod(fh.fileno(), mode)
            else:  # pragma: no cover - Windows
                os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):
            raise _named(exc, path, tmp) from None
        raise
    return path


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file + fsync + rename); returns the path."""
    return _atomic_write(path, lambda fh: fh.write(data))


def atomic_torch_save(obj: dict, path: str | os.PathLike) -> Path:
    """``torch.save`` a dict to ``path`` atomically, with its content hash added under ``"content_hash"``
    (:func:`neurofuzzy.utils.with_content_hash`), streamed to the temporary file (no in-memory copy of a large
    dataset). Store only tensors and plain Python values, so that :func:`neurofuzzy.utils.load_torch_file` (and
    ``torch.load(path, weights_only=True)``) reads it back without executing pickled code; anything else raises
    ``TypeError`` before a byte is written."""
    import torch

    from neurofuzzy.utils.integrity import with_content_hash

    stored = with_content_hash(obj)
    return _atomic_write(path, lambda fh: torch.save(stored, fh))


def read_toml(path: str | os.PathLike) -> dict:
    """Read a TOML file; a missing file or a syntax error raises ``ValueError`` naming the file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such config file: {path}")
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML ({exc})") from None


def write_toml(data: dict, path: str | os.PathLike) -> Path:
    """Write ``data`` as TOML, atomically."""
    return atomic_write_bytes(path, tomli_w.dumps(data).encode())


def save_png(fig, path: str | os.PathLike, *, dpi: int = 110) -> Path:
    """Write a matplotlib figure as PNG atomically (a killed run never leaves half a picture) and close it."""
    import matplotlib.pyplot as plt

    try:
        return _atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=dpi))
    finally:
        plt.close(fig)
