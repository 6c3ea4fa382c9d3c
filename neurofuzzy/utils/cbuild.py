"""Small C kernels built once per machine and loaded with :mod:`ctypes`.

The project's two hot loops (the RK4 integration of eq. 3, :mod:`neurofuzzy.dynamics.kernel`, and the
minimum-volume ellipsoid iterations, :mod:`neurofuzzy.infosets.ckernel`) are a few hundred lines of C each. They are
compiled with the system C compiler (``$CC``, else ``cc``/``gcc``/``clang``) on first use, about a second, into a
per-machine cache (``$NEUROFUZZY_CACHE``, else ``$XDG_CACHE_HOME/neurofuzzy``, else ``~/.cache/neurofuzzy``) keyed
by the source, the compiler, its flags and the CPU, so a changed kernel or a different machine gets its own build.
A build is written to a temporary file and renamed into place (a concurrent build of the same key writes the same
file). Without a compiler, or when the build fails, :func:`build_library` returns ``None`` and the caller uses its
tensor path; ``NEUROFUZZY_NO_KERNEL=1`` disables every kernel.

ctypes releases the GIL during the call, so Python threads can run disjoint slices of a batch in parallel.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

__all__ = ["build_library", "run_in_blocks", "cache_dir", "kernels_disabled", "C_FLAGS"]

#: IEEE float64 without contraction (results equal the tensor paths to rounding), vectorised for this CPU
C_FLAGS = ("-O3", "-march=native", "-ffp-contract=off", "-fno-math-errno", "-fno-trapping-math", "-fPIC", "-shared")


def cache_dir() -> Path:
    """Where built kernels are kept: ``$NEUROFUZZY_CACHE``, else ``$XDG_CACHE_HOME/neurofuzzy``, else
    ``~/.cache/neurofuzzy``."""
    if os.environ.get("NEUROFUZZY_CACHE"):
        return Path(os.environ["NEUROFUZZY_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "neurofuzzy"


def kernels_disabled() -> bool:
    """True when ``$NEUROFUZZY_NO_KERNEL`` is set to anything but ``""``/``"0"``."""
    return os.environ.get("NEUROFUZZY_NO_KERNEL", "") not in ("", "0")


def _compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")


def _cpu_key() -> str:
    try:
        info = Path("/proc/cpuinfo").read_text(errors="replace")
        lines = [ln for ln in info.splitlines() if ln.startswith(("model name", "flags"))][:2]
    except OSError:
        lines = []
    return "\n".join([platform.machine(), platform.processor(), *lines])


def build_library(name: str, source: str, *, what: str, flags: tuple[str, ...] = C_FLAGS,
                  verbose: bool = True) -> ctypes.CDLL | None:
    """The shared library built from ``source`` (found in the cache, else compiled now), or ``None`` when kernels
    are disabled, no compiler is found, or it does not build or load. ``name`` names the cached file
    (``<cache>/kernels/<name>_<key>.so``); ``what`` is said in the one stderr line printed while building."""
    if kernels_disabled():
        return None
    cc = _compiler()
    if cc is None:
        return None
    key = hashlib.sha256("\0".join([source, cc, *flags, _cpu_key()]).encode()).hexdigest()[:16]
    lib = cache_dir() / "kernels" / f"{name}_{key}.so"
    if not lib.exists():
        try:
            lib.parent.mkdir(parents=True, exist_ok=True)
            if verbose:
                print(f"neurofuzzy: building the {what} for this machine (once, ~1 s) in {lib.parent}",
                      file=sys.stderr, flush=True)
            with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
                c_file, so_file = Path(tmp) / f"{name}.c", Path(tmp) / f"{name}.so"
                c_file.write_text(source)
                subprocess.run([cc, *flags, "-o", str(so_file), str(c_file), "-lm"], check=True,
                               capture_output=True, timeout=120)
                os.replace(so_file, lib)
        except (OSError, subprocess.SubprocessError):
            return None
    try:
        return ctypes.CDLL(str(lib))
    except OSError:
        return None


def run_in_blocks(call, n: int, threads: int, block: int) -> None:
    """``call(i0, i1)`` over ``[0, n)`` in blocks of ``block``, on ``threads`` Python threads that take the blocks
    in turn (a thread on a busy core simply takes fewer of them); one thread: a single ``call(0, n)``."""
    threads = max(1, min(int(threads), -(-n // max(1, block))))
    if threads == 1:
        call(0, n)
        return
    starts = iter(range(0, n, block))
    lock = threading.Lock()
    errors: list[BaseException] = []

    def work():
        while True:
            with lock:
                i0 = next(starts, None)
            if i0 is None or errors:
                return
            try:
                call(i0, min(n, i0 + block))
            except BaseException as exc:  # noqa: BLE001 - re-raised in the caller's thread
                errors.append(exc)
                return

    workers = [threading.Thread(target=work) for _ in range(threads)]
    for t in workers:
        t.start()
    for t in workers:
        t.join()
    if errors:
        raise errors[0]
