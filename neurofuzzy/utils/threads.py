"""Intra-op threads chosen by the work, not by the core count.

torch starts with one intra-op thread per core. For the small tensor operations of this project (a batch of
10^2 - 10^4 vehicles or clouds) a second thread gains little when the machine is idle and costs a lot when another
process keeps a core busy: torch's threads meet at a barrier after every operation and wait for the slowest,
measured 35x slower on the 2-core development machine (see the README, "Measured on this project's 2-core
machine"). So the library's heavy entry points (``simulate``, ``mvee``, ``min_trace_ellipsoid``, ANFIS training)
run inside :func:`intra_op_threads`, which sets the thread count for the call and restores the caller's setting
afterwards.

Who decides, first match wins:

1. an explicit ``threads=`` argument of the call;
2. :func:`set_threads` (a process-wide override; ``set_threads(None)`` clears it);
3. the environment variable ``NEUROFUZZY_THREADS``;
4. the user's own ``torch.set_num_threads`` (or ``OMP_NUM_THREADS``/``MKL_NUM_THREADS``): detected as a thread
   count different from torch's count when this module was imported, or as one of those variables being set.
   A call of ``torch.set_num_threads`` made before ``neurofuzzy`` is imported, or one that sets the default value
   again, cannot be told apart from the default; use 1-3 then;
5. the work: one thread while ``batch < crossover`` (the measured crossover of each caller), otherwise all the
   cores torch would use.

``threads_for(batch, crossover=...)`` returns the choice without applying it.
"""

from __future__ import annotations

import contextlib
import os
from typing import Iterator

import torch

__all__ = ["intra_op_threads", "threads_for", "set_threads", "scoped_threads", "THREADS_ENV"]

THREADS_ENV = "NEUROFUZZY_THREADS"
#: torch's intra-op thread count when neurofuzzy was imported (its default unless set before)
_TORCH_DEFAULT = torch.get_num_threads()
_override: int | None = None


def _positive(value, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{where} must be a positive integer number of threads, got {value!r}")
    return value


def set_threads(n: int | None) -> None:
    """Fix the intra-op thread count of every neurofuzzy call (``None``: choose by the work again)."""
    global _override
    _override = None if n is None else _positive(n, "set_threads(n)")


@contextlib.contextmanager
def scoped_threads(n: int | None) -> Iterator[None]:
    """:func:`set_threads` for the block only (``None``: leave the setting as it is), e.g. a command's
    ``--threads``."""
    global _override
    before = _override
    if n is not None:
        set_threads(n)
    try:
        yield
    finally:
        _override = before


def _env_threads() -> int | None:
    raw = os.environ.get(THREADS_ENV, "").strip()
    if not raw:
        return None
    try:
        return _positive(int(raw), f"${THREADS_ENV}")
    except ValueError:
        raise ValueError(f"${THREADS_ENV} must be a positive integer number of threads, got {raw!r}") from None


#: (the count intra_op_threads set, the caller's count before it), innermost last: a count this module set is not
#: a user's setting, so a call nested in another's block (a kernel inside a simulation, say) still chooses by its
#: own work
_ours: list[tuple[int, int]] = []


def _user_torch_threads() -> int | None:
    now = torch.get_num_threads()
    if _ours and now == _ours[-1][0]:
        now = _ours[0][1]  # the count the outermost block found: the caller's own
    if now != _TORCH_DEFAULT or os.environ.get("OMP_NUM_THREADS") or os.environ.get("MKL_NUM_THREADS"):
        return now
    return None


def threads_for(batch: int, threads: int | None = None, *, crossover: int = 50_000) -> int:
    """The intra-op thread count for a call on ``batch`` items (see the module docstring for the order)."""
    if threads is not None:
        return _positive(threads, "threads")
    for chosen in (_override, _env_threads(), _user_torch_threads()):
        if chosen is not None:
            return chosen
    return 1 if batch < crossover else _TORCH_DEFAULT


@contextlib.contextmanager
def intra_op_threads(batch: int, threads: int | None = None, *, crossover: int = 50_000) -> Iterator[int]:
    """Run the block with :func:`threads_for`'s thread count; the caller's count is restored afterwards.
    Yields the count used."""
    n = threads_for(batch, threads, crossover=crossover)
    before = torch.get_num_threads()
    if n != before:
        torch.set_num_threads(n)
    _ours.append((n, before))
    try:
        yield n
    finally:
        _ours.pop()
        if torch.get_num_threads() != before:
            torch.set_num_threads(before)
