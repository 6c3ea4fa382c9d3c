"""The process group of a ``torchrun`` launch: rank, world size, backend, timeouts and fail-loud collectives.

    ctx = init_distributed()          # reads RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR/PORT set by torchrun
    ctx.rank, ctx.world_size, ctx.backend, ctx.device

Outside ``torchrun`` (``WORLD_SIZE`` unset or 1) no process group is made and the context is the trivial one
(rank 0 of 1), so every function of :mod:`neurofuzzy.distributed` also runs in one plain process.

Backend: NCCL when CUDA is available (tensors cross ranks on ``cuda:LOCAL_RANK``), gloo otherwise. Every collective
has a timeout (``NEUROFUZZY_DIST_TIMEOUT`` seconds, default 7200: ranks that finish their share early wait
for the others inside a collective, so it must exceed the longest imbalance): a rank that is stuck makes the others fail with
:class:`DistributedError` instead of waiting for ever. A rank that *dies* is normally seen first by torchrun, which
stops the others and names the failed rank in its summary. :func:`barrier` uses gloo's ``monitored_barrier``, whose
error names the ranks that did not arrive.

Errors raised on one rank are made everyone's: :func:`on_rank0` runs a function on rank 0 and re-raises its error on
every rank; :func:`agree` runs one on every rank and re-raises the first failure everywhere. So a bad config or a
failed simulation stops the whole job with the same one-line message instead of leaving peers blocked.
"""

from __future__ import annotations

import builtins
import os
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import timedelta
from typing import Any, Callable

import torch
import torch.distributed as dist

__all__ = ["DistContext", "DistributedError", "is_distributed", "init_distributed", "get_context", "barrier",
           "on_rank0", "agree", "broadcast_object", "gather_objects", "guarded", "shutdown", "DEFAULT_TIMEOUT_S", "TIMEOUT_ENV"]

TIMEOUT_ENV = "NEUROFUZZY_DIST_TIMEOUT"
DEFAULT_TIMEOUT_S = 7200.0  # long enough for one rank's share of TMS training while the others wait


class DistributedError(RuntimeError):
    """A collective failed or timed out: another rank died, hung, or raised."""


@dataclass(frozen=True)
class DistContext:
    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    backend: str | None = None  # None: a single process, no process group
    device: torch.device = torch.device("cpu")  # where tensors go to cross ranks
    timeout_s: float = DEFAULT_TIMEOUT_S

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def active(self) -> bool:
        """True when a process group with more than one rank is up."""
        return self.backend is not None and self.world_size > 1


_CTX: DistContext | None = None


def is_distributed() -> bool:
    """True when launched by torchrun (or similar) with more than one process: ``WORLD_SIZE`` > 1."""
    try:
        return int(os.environ.get("WORLD_SIZE", "1")) > 1
    except ValueError:
        return False


def _timeout(timeout_s: float | None) -> float:
    if timeout_s is not None:
        value = timeout_s
    else:
        raw = os.environ.get(TIMEOUT_ENV, "")
        try:
            value = float(raw) if raw else DEFAULT_TIMEOUT_S
        except ValueError:
            raise ValueError(f"{TIMEOUT_ENV}={raw!r}: expected a number of seconds") from None
    if not value > 0:
        raise ValueError(f"distributed timeout must be > 0 s, got {value}")
    return float(value)


def init_distributed(timeout_s: float | None = None, backend: str | None = None) -> DistContext:
    """Join (or reuse) the default process group; the trivial context outside a multi-process launch."""
    global _CTX
    if _CTX is not None and (_CTX.active == dist.is_initialized()):
        return _CTX
    timeout = _timeout(timeout_s)
    if not dist.is_initialized() and not is_distributed():
        _CTX = DistContext(timeout_s=timeout)
        return _CTX
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    if not dist.is_initialized():
        backend = backend or ("nccl" if torch.cuda.is_available() else "gloo")
        if backend == "nccl":
            torch.cuda.set_device(local_rank)
        try:
            dist.init_process_group(backend=backend, timeout=timedelta(seconds=timeout))
        except RuntimeError as exc:  # DistStoreError: a rank never arrived
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise DistributedError(
                f"rank {os.environ.get('RANK', '?')}: could not form the {backend} process group of "
                f"{os.environ.get('WORLD_SIZE', '?')} ranks within {timeout:g} s ({first}); a rank did not start "
                f"or cannot reach {os.environ.get('MASTER_ADDR', '?')}:{os.environ.get('MASTER_PORT', '?')}") from exc
    backend = dist.get_backend()
    device = torch.device("cuda", local_rank) if backend == "nccl" else torch.device("cpu")
    _CTX = DistContext(rank=dist.get_rank(), world_size=dist.get_world_size(), local_rank=local_rank,
                       backend=backend, device=device, timeout_s=timeout)
    return _CTX


def get_context() -> DistContext:
    """The current context (initialising it on first use)."""
    return init_distributed() if _CTX is None else _CTX


def shutdown(sync: bool = False) -> None:
    """Leave the process group (a no-op in one process).

    ``sync``: first wait at a barrier for every rank, so that none tears its connections down while another is
    still finishing (rank 0 writing its files, say): on the success path. Leave it off after an error, when a rank
    may never arrive. (A rare abort inside gloo's teardown, about 1 two-rank launch in 100-200 here, was seen both
    before and after this barrier; see tests/distributed/test_torchrun.py.)"""
    global _CTX
    if dist.is_initialized():
        if sync:
            try:
                dist.barrier()
            except Exception:  # noqa: BLE001 - a rank that is gone: nothing left to wait for
                pass
        dist.destroy_process_group()
    _CTX = None


@contextmanager
def guarded(ctx: DistContext, what: str):
    """Turn a backend failure inside a collective into one :class:`DistributedError` that says what to do."""
    try:
        yield
    except DistributedError:
        raise
    except RuntimeError as exc:  # DistBackendError, gloo "Connection closed by peer", timeouts
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DistributedError(
            f"rank {ctx.rank}/{ctx.world_size}: {what} failed ({first}); another rank has probably died or is "
            f"stuck (timeout {ctx.timeout_s:g} s). torchrun's summary names the failed rank; rerun with --resume "
            f"to continue from the checkpoints") from exc


def barrier(ctx: DistContext, what: str) -> None:
    """Wait for every rank; on gloo a ``monitored_barrier`` whose error names the ranks that did not come."""
    if not ctx.active:
        return
    with guarded(ctx, f"barrier '{what}'"):
        if ctx.backend == "gloo":
            dist.monitored_barrier(timeout=timedelta(seconds=ctx.timeout_s), wait_all_ranks=True)
        else:
            dist.barrier()


def broadcast_object(ctx: DistContext, obj: Any, what: str, src: int = 0) -> Any:
    """``obj`` from rank ``src`` on every rank (pickled; for configs, small results and moderate datasets)."""
    if not ctx.active:
        return obj
    box = [obj if ctx.rank == src else None]
    with guarded(ctx, f"broadcast of {what}"):
        dist.broadcast_object_list(box, src=src, device=ctx.device if ctx.backend == "nccl" else None)
    return box[0]


def gather_objects(ctx: DistContext, obj: Any, what: str) -> list[Any]:
    """Every rank's ``obj``, in rank order, on every rank (pickled; for results and moderate datasets)."""
    if not ctx.active:
        return [obj]
    box: list[Any] = [None] * ctx.world_size
    with guarded(ctx, f"gathering {what}"):
        dist.all_gather_object(box, obj)
    return box


def _rebuild(kind: str, message: str) -> BaseException:
    """The same exception class for builtin errors (so the CLI still prints one line), else DistributedError."""
    cls = getattr(builtins, kind, None)
    if isinstance(cls, type) and issubclass(cls, Exception) and cls.__module__ == "builtins":
        try:
            return cls(message)
        except TypeError:
            pass
    return DistributedError(message)


def on_rank0(ctx: DistContext, what: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """Run ``fn`` on rank 0 only; its value there (None elsewhere); an error there is raised on every rank."""
    value, error = None, None
    if ctx.rank == 0:
        try:
            value = fn(*args, **kwargs)
        except Exception as exc:  # reported to the peers, then re-raised here
            error = exc
    note = broadcast_object(ctx, None if error is None else (type(error).__name__, str(error)), f"outcome of {what}")
    if error is not None:
        raise error
    if note is not None:
        raise _rebuild(note[0], f"{note[1]} (raised on rank 0 during {what})")
    return value


def agree(ctx: DistContext, what: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """Run ``fn`` on every rank; if any rank raised, raise the lowest such rank's error on every rank."""
    value, error = None, None
    try:
        value = fn(*args, **kwargs)
    except Exception as exc:
        if not ctx.active:
            raise
        error = exc
    if not ctx.active:
        return value
    notes: list[Any] = [None] * ctx.world_size
    with guarded(ctx, f"outcome of {what}"):
        dist.all_gather_object(notes, None if error is None else (type(error).__name__, str(error)))
    failed = [(r, n) for r, n in enumerate(notes) if n is not None]
    if failed:
        r, (kind, msg) = failed[0]
        if r == ctx.rank and error is not None:
            raise error
        raise _rebuild(kind, f"{msg} (raised on rank {r} during {what})")
    return value
