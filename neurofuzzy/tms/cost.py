"""What a model of the controlled vehicle costs per vehicle-step: counted floating-point operations (the complexity
functional that orders the target model space) and measured time (reported beside, never used to order).

**Counted.** :func:`count_flops` runs one ``step`` of the model under a dispatch mode that sees every aten
operation torch executes and counts

- a pointwise operation (``torch.Tag.pointwise``: +, ×, /, sin, exp, abs, comparisons, where, clamp, ...): one per
  output element;
- a matrix product (mm, addmm, bmm, baddbmm, ...): 2·n·k·m (+ n·m for the add of addmm);
- a reduction (``torch.Tag.reduction``: sum, amax, mean, any, ...; and softmax, cumsum, cummax): one per input
  element;
- everything else (views, gathers, copies, concatenation, allocation): none.

The count is the difference between the steps of two batches (2b and b vehicles) divided by b: what one more
vehicle costs, without the work a call does once whatever the batch (tables built from the weights). It is an
integer and the same on every machine and run, so the complexity order is too.

**Measured.** :func:`time_per_vehicle_step`: the median wall time of ``rollout`` over ``steps`` model steps at one
batch size, on one torch thread, in μs per vehicle-step (varies from run to run and machine to machine).

Shape:
    x (batch, 15), u (batch, control), p (batch, param)
"""

from __future__ import annotations

import statistics
import time
from typing import Any, Sequence

import torch
from torch.utils._python_dispatch import TorchDispatchMode

__all__ = ["count_flops", "time_per_vehicle_step", "example_inputs", "model_cost"]

_aten = torch.ops.aten
_MATMUL = {_aten.mm.default, _aten.addmm.default, _aten.bmm.default, _aten.baddbmm.default}
_FULL_REDUCTIONS = {"_softmax", "_log_softmax", "cumsum", "cummax", "cummin", "cumprod", "logsumexp"}


def _numel(v: Any) -> int:
    return v.numel() if isinstance(v, torch.Tensor) else sum(_numel(t) for t in v) if isinstance(v, (tuple, list)) \
        else 0


class _FlopCounter(TorchDispatchMode):
    """Adds each aten operation's floating-point operations (module docstring) to :attr:`total`."""

    def __init__(self) -> None:
        super().__init__()
        self.total = 0

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        out = func(*args, **(kwargs or {}))
        self.total += _flops_of(func, args, out)
        return out


def _flops_of(func: Any, args: tuple, out: Any) -> int:
    if func in _MATMUL:
        a, b = (args[1], args[2]) if func in (_aten.addmm.default, _aten.baddbmm.default) else (args[0], args[1])
        k = a.shape[-1]
        n_out = _numel(out)
        return 2 * k * n_out + (n_out if func in (_aten.addmm.default, _aten.baddbmm.default) else 0)
    name = func.overloadpacket.__name__
    if torch.Tag.reduction in func.tags or name in _FULL_REDUCTIONS:
        return _numel(args[0])
    if torch.Tag.pointwise in func.tags:
        return _numel(out)
    return 0


def example_inputs(model: Any, batch: int, lower: Sequence[float], upper: Sequence[float], *, seed: int = 0
                   ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """A vehicle cruising at 1.5 m/s and 1200 rpm with small random attitude, rates and fin commands, p drawn
    uniformly from the support [lower, upper] of the fuzzy parameters: x (batch, 15), u (batch, 3),
    p (batch, param), in the model's dtype."""
    g = torch.Generator().manual_seed(seed)
    dtype = next(t for t in model.state_dict().values() if t.is_floating_point()).dtype
    lo, hi = (torch.as_tensor([float(v) for v in s], dtype=torch.float64) for s in (lower, upper))
    x = torch.zeros(batch, 15, dtype=torch.float64)
    x[:, 3:12] = 0.02 * torch.randn(batch, 9, generator=g, dtype=torch.float64)
    x[:, 6] += 1.5
    u = torch.empty(batch, 3, dtype=torch.float64)
    u[:, :2] = 0.1 * (2 * torch.rand(batch, 2, generator=g, dtype=torch.float64) - 1)
    u[:, 2] = 1200.0
    x[:, 12:14], x[:, 14] = u[:, :2], 1200.0
    p = lo + (hi - lo) * torch.rand(batch, lo.numel(), generator=g, dtype=torch.float64)
    return x.to(dtype), u.to(dtype), p.to(dtype)


@torch.no_grad()
def count_flops(model: Any, lower: Sequence[float], upper: Sequence[float], batch: int = 8) -> int:
    """Floating-point operations of one vehicle-step of ``model.step`` (module docstring), an integer; p drawn from
    the support [lower, upper] (no model's count depends on p's value: it only has to be a valid input)."""
    counts = []
    model.step(*example_inputs(model, 1, lower, upper))  # whatever a first call builds once (a cached table)
    for b in (batch, 2 * batch):
        x, u, p = example_inputs(model, b, lower, upper)
        with _FlopCounter() as c:
            model.step(x, u, p)
        counts.append(c.total)
    return int(round((counts[1] - counts[0]) / batch))


@torch.no_grad()
def time_per_vehicle_step(model: Any, batch: int, lower: Sequence[float], upper: Sequence[float], *,
                          steps: int = 50, repeats: int = 3) -> float:
    """Median wall time of ``model.rollout`` over ``steps`` model steps for ``batch`` vehicles on one torch thread,
    after one warm-up call, in μs per vehicle-step."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        x, u, p = example_inputs(model, batch, lower, upper, seed=1)
        us = u.unsqueeze(1).expand(batch, steps, u.shape[1]).contiguous()
        model.rollout(x, us[:, :2], p)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            model.rollout(x, us, p)
            times.append(time.perf_counter() - t0)
    finally:
        torch.set_num_threads(before)
    return statistics.median(times) / (batch * steps) * 1e6


def model_cost(model: Any, lower: Sequence[float], upper: Sequence[float]) -> dict[str, float]:
    """``{"flops": counted per vehicle-step, "us_b1": ..., "us_b256": ...}`` (μs per vehicle-step at B = 1 and 256,
    one thread, eager ``rollout`` of 50 steps), p on the support [lower, upper]."""
    return {"flops": count_flops(model, lower, upper),
            "us_b1": round(time_per_vehicle_step(model, 1, lower, upper), 2),
            "us_b256": round(time_per_vehicle_step(model, 256, lower, upper), 3)}
