"""Where a stage's work runs: in this one process, or spread over the ranks of a ``torchrun`` launch.

The orchestrator (:mod:`neurofuzzy.pipeline.orchestrator`) and the stages see only this interface:

- ``map(fn, items, what)``: ``[fn(x) for x in items]``, every rank receiving the whole list in order. Under
  torchrun item i is computed on rank ``i % world_size`` and the results are gathered; an error on any rank is
  raised on every rank (the lowest failing rank's, with the same exception class for the builtin ones);
- ``main(fn, what)``: ``fn()`` on the main rank only (its value there, None elsewhere), its error raised everywhere;
- ``share(obj, what)``: the main rank's ``obj`` on every rank.

Results do not depend on the number of ranks as long as each item's work does not (the simulation's chunks and the
TMS candidates are computed by the same code on whichever rank gets them).
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

__all__ = ["LocalExecutor", "TorchrunExecutor", "executor_from_environment"]


class LocalExecutor:
    """One process: every call runs here."""

    rank = 0
    world_size = 1
    is_main = True

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any], what: str) -> list[Any]:
        return [fn(x) for x in items]

    def main(self, fn: Callable[[], Any], what: str) -> Any:
        return fn()

    def share(self, obj: Any, what: str) -> Any:
        return obj

    def barrier(self, what: str) -> None:
        pass


class TorchrunExecutor:
    """The ranks of a torchrun launch (:mod:`neurofuzzy.distributed`'s process group and collectives)."""

    def __init__(self, ctx: Any) -> None:
        self.ctx = ctx
        self.rank, self.world_size, self.is_main = ctx.rank, ctx.world_size, ctx.is_main

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any], what: str) -> list[Any]:
        from neurofuzzy.distributed import agree, gather_objects

        mine = list(range(self.rank, len(items), self.world_size))
        local = agree(self.ctx, what, lambda: [fn(items[i]) for i in mine])
        shares = gather_objects(self.ctx, local, what)
        out: list[Any] = [None] * len(items)
        for rank, values in enumerate(shares):
            for i, v in zip(range(rank, len(items), self.world_size), values):
                out[i] = v
        return out

    def main(self, fn: Callable[[], Any], what: str) -> Any:
        from neurofuzzy.distributed import on_rank0

        return on_rank0(self.ctx, what, fn)

    def share(self, obj: Any, what: str) -> Any:
        from neurofuzzy.distributed import broadcast_object

        return broadcast_object(self.ctx, obj, what)

    def barrier(self, what: str) -> None:
        from neurofuzzy.distributed import barrier

        barrier(self.ctx, what)


def executor_from_environment() -> LocalExecutor | TorchrunExecutor:
    """A :class:`TorchrunExecutor` under torchrun with more than one process (the process group is started here),
    else a :class:`LocalExecutor`."""
    from neurofuzzy.distributed import init_distributed, is_distributed

    if not is_distributed():
        return LocalExecutor()
    ctx = init_distributed()
    return TorchrunExecutor(ctx) if ctx.active else LocalExecutor()
