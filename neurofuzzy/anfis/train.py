"""Training loops: Jang's hybrid rule, pure gradient (Adam, mini-batches) and variable projection (L-BFGS).

**Hybrid** (Jang 1993, §IV): each epoch (1) fixes the premises and solves the consequents by least squares
(:func:`~neurofuzzy.anfis.hybrid.fit_consequents`), then (2) fixes the consequents and moves the premise parameters
down the gradient of E = mean ‖ŷ − y‖². The premise step is either MATLAB's normalised step
Δα = −κ · ∇E / ‖∇E‖ (κ, the step size, is the length of the move in parameter space; here the parameters are the
unconstrained ones of :mod:`~neurofuzzy.anfis.constraints`) or an Adam step.

**MATLAB's step-size adaptation** (:class:`StepSizeRule`, as documented for ``anfisOptions``): κ is multiplied by
1.1 after the training error has decreased four times in a row, and by 0.9 after it has twice in a row gone up then
down; the count restarts after each change.

**Gradient** (:func:`train_gradient`): Adam on all parameters over shuffled mini-batches (optionally starting from a
least-squares fit of the consequents).

**Variable projection** (:func:`train_varpro`, Golub & Pereyra 1973): the consequents are eliminated, E(α) =
min_θ ‖Φ(α) θ − y‖² + λ‖θ‖² is a function of the premise parameters α alone, and L-BFGS (strong Wolfe line search)
minimises it, re-solving θ by a QR least-squares solve (differentiated by autograd) at every evaluation. An epoch
here is one L-BFGS call of ``iters_per_epoch`` iterations; training ends when epochs no longer lower E. Started from
a hybrid-trained model it polishes it (``benchmarks/anfis_jang_examples.py``: Jang's Example 2 checking APE 1.11 %
→ 0.44 %). Started from the initial grid it takes long steps, and may settle in a worse basin or one whose rules
fire between the training points with large consequents: on Jang's Example 1 that fits the grid to RMSE 0.023 and
is off by 31 between its points. Check data, a small ``ridge`` (1e-8 there: 0.05 between points) or a hybrid start
guard against that.

All three monitor the checking error when checking data are given (else the training error) after every epoch, restore
the parameters of the best epoch at the end, and stop early after ``patience`` epochs without improvement.
The errors reported for a hybrid epoch are those of the state after its least-squares step (MATLAB's convention).

Shape:
    x ``(batch, inputs)``, y ``(batch, outputs)`` or ``(batch,)``.
"""

from __future__ import annotations

import copy
import functools
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional

import torch
from torch import Tensor

from neurofuzzy.anfis.hybrid import fit_consequents
from neurofuzzy.utils import Progress

__all__ = ["StepSizeRule", "TrainResult", "train_hybrid", "train_gradient", "train_varpro"]


class StepSizeRule:
    """MATLAB's ANFIS step-size adaptation; call :meth:`update` with each epoch's training error."""

    def __init__(self, initial: float = 0.01, increase: float = 1.1, decrease: float = 0.9) -> None:
        if initial <= 0 or increase < 1 or not 0 < decrease <= 1:
            raise ValueError(f"need step size > 0, increase >= 1, 0 < decrease <= 1; got {initial}, {increase}, "
                             f"{decrease}")
        self.step, self.increase, self.decrease = float(initial), float(increase), float(decrease)
        self._errors: List[float] = []

    def update(self, error: float) -> float:
        """Record an error and return the step size for the next move."""
        self._errors.append(float(error))
        e = self._errors[-5:]
        if len(e) == 5:
            ups = [b > a for a, b in zip(e, e[1:])]
            if not any(ups):  # four decreases in a row
                self.step *= self.increase
                self._errors = self._errors[-1:]
            elif ups == [True, False, True, False]:  # two up-down oscillations
                self.step *= self.decrease
                self._errors = self._errors[-1:]
        return self.step


@dataclass
class TrainResult:
    """History of a training run; errors are RMSE over all outputs, one entry per epoch."""

    train_rmse: List[float] = field(default_factory=list)
    check_rmse: List[float] = field(default_factory=list)
    step_sizes: List[float] = field(default_factory=list)
    best_epoch: int = -1
    best_rmse: float = math.inf
    epochs: int = 0
    stopped_early: bool = False
    seconds: float = 0.0

    def summary(self) -> Dict[str, float]:
        out = {"epochs": self.epochs, "best_epoch": self.best_epoch, "best_rmse": self.best_rmse,
               "seconds": self.seconds, "train_rmse": self.train_rmse[self.best_epoch]}
        if self.check_rmse:
            out["check_rmse"] = self.check_rmse[self.best_epoch]
        return out


#: samples × rules below which one torch thread is used (measured on the 2-core development machine: one thread
#: was 3-13x faster for 200-1000 samples and any rule count, two threads at best 1.3x faster at 2000 samples × 8
#: rules on an idle machine and many times slower with a busy core)
TRAIN_THREAD_CROSSOVER = 10 ** 6


def _threads_by_work(fn):
    """Run a training entry point with intra-op threads chosen by its work (:mod:`neurofuzzy.utils.threads`);
    ``threads=`` fixes the count for the call; the caller's setting is restored afterwards."""

    @functools.wraps(fn)
    def run(model, x, y, *args, threads: Optional[int] = None, **kwargs):
        from neurofuzzy.utils.threads import intra_op_threads

        work = int(x.shape[0]) * int(getattr(model, "n_rules", 1))
        with intra_op_threads(work, threads, crossover=TRAIN_THREAD_CROSSOVER):
            return fn(model, x, y, *args, **kwargs)

    return run


def _as_targets(model, x: Tensor, y: Tensor, name: str) -> Tensor:
    if y.dim() == 1:
        y = y.unsqueeze(1)
    if y.shape != (x.shape[0], model.n_outputs):
        raise ValueError(f"{name} must have shape ({x.shape[0]}, {model.n_outputs}), got {tuple(y.shape)}")
    if not (bool(torch.isfinite(x).all()) and bool(torch.isfinite(y).all())):
        raise ValueError(f"{name}: training data contain NaN or inf")
    return y.to(x.dtype)


@torch.no_grad()
def _rmse(model, x: Tensor, y: Tensor) -> float:
    return float((model(x) - y).to(torch.float64).square().mean().sqrt())


class _Monitor:
    """Keeps the best epoch's state and decides early stopping."""

    def __init__(self, model, patience: Optional[int], min_delta: float) -> None:
        self.model, self.patience, self.min_delta = model, patience, min_delta
        self.best, self.best_epoch, self.state = math.inf, -1, None

    def update(self, epoch: int, error: float) -> bool:
        """Record ``error``; True when training should stop."""
        if not math.isfinite(error):
            return True
        if error < self.best - self.min_delta or self.state is None:
            self.best, self.best_epoch = error, epoch
            self.state = copy.deepcopy(self.model.state_dict())
        return self.patience is not None and epoch - self.best_epoch >= self.patience

    def restore(self) -> None:
        if self.state is not None:
            self.model.load_state_dict(self.state)


def _end_epoch(model, result: "TrainResult", monitor: "_Monitor", epoch: int, x: Tensor, y: Tensor,
               x_check: Optional[Tensor], y_check: Optional[Tensor], step: float, writer, tag: str, callback,
               bar) -> bool:
    """The bookkeeping both training loops do after an epoch: errors, step size, best-epoch monitor, TensorBoard,
    callback, progress. Returns True when the monitor says stop (no improvement for ``patience`` epochs)."""
    result.train_rmse.append(_rmse(model, x, y))
    if x_check is not None:
        result.check_rmse.append(_rmse(model, x_check, y_check))
    result.step_sizes.append(step)
    result.epochs = epoch + 1
    stop = monitor.update(epoch, result.check_rmse[-1] if x_check is not None else result.train_rmse[-1])
    _log(writer, tag, result, epoch)
    if callback is not None:
        callback(epoch, result)
    bar.set_postfix(f"rmse {result.train_rmse[-1]:.3g}")
    bar.update()
    return stop


def _finish(result: TrainResult, monitor: _Monitor, t0: float) -> TrainResult:
    """Restore the best epoch's parameters and complete the result."""
    monitor.restore()
    result.best_epoch, result.best_rmse = monitor.best_epoch, monitor.best
    result.seconds = time.perf_counter() - t0
    return result


def _log(writer, tag: str, result: TrainResult, epoch: int) -> None:
    if writer is None:
        return
    writer.add_scalar(f"{tag}/train_rmse", result.train_rmse[-1], epoch)
    if result.check_rmse:
        writer.add_scalar(f"{tag}/check_rmse", result.check_rmse[-1], epoch)
    if result.step_sizes:
        writer.add_scalar(f"{tag}/step_size", result.step_sizes[-1], epoch)


@_threads_by_work
def train_hybrid(model, x: Tensor, y: Tensor, *, x_check: Optional[Tensor] = None, y_check: Optional[Tensor] = None,
                 epochs: int = 100, step_size: float = 0.01, adapt_step: bool = True, increase: float = 1.1,
                 decrease: float = 0.9, premise_optimizer: str = "matlab", lr: float = 0.01, ridge: float = 0.0,
                 patience: Optional[int] = None, min_delta: float = 0.0, error_goal: float = 0.0,
                 progress: bool = False, writer=None, callback: Optional[Callable[[int, TrainResult], None]] = None
                 ) -> TrainResult:
    """Jang's hybrid learning, in place; returns the history and leaves the best epoch's parameters in ``model``.

    Args:
        premise_optimizer: ``"matlab"`` (normalised gradient step of length ``step_size``, adapted by
            :class:`StepSizeRule` when ``adapt_step``) or ``"adam"`` (Adam with learning rate ``lr``).
        ridge: λ of the least-squares step. patience: early stopping (epochs without improvement of the monitored
            error, the checking error if given). error_goal: stop once the training RMSE is at or below it.
        writer: a TensorBoard ``SummaryWriter`` (or anything with ``add_scalar``).
    """
    if premise_optimizer not in ("matlab", "adam"):
        raise ValueError(f"premise_optimizer must be 'matlab' or 'adam', got {premise_optimizer!r}")
    y = _as_targets(model, x, y, "y")
    has_check = x_check is not None and y_check is not None
    if has_check:
        y_check = _as_targets(model, x_check, y_check, "y_check")
    params = model.premise_parameters()
    rule = StepSizeRule(step_size, increase if adapt_step else 1.0, decrease if adapt_step else 1.0)
    adam = torch.optim.Adam(params, lr=lr) if premise_optimizer == "adam" else None
    monitor, result, t0 = _Monitor(model, patience, min_delta), TrainResult(), time.perf_counter()
    with Progress(epochs, "anfis hybrid", enabled=progress) as bar:
        for epoch in range(epochs):
            err = fit_consequents(model, x, y, ridge=ridge)  # least-squares half
            stop = _end_epoch(model, result, monitor, epoch, x, y, x_check if has_check else None, y_check,
                              rule.step if adam is None else lr, writer, "anfis_hybrid", callback, bar)
            if stop or result.train_rmse[-1] <= error_goal or epoch == epochs - 1:
                result.stopped_early = stop and epoch < epochs - 1
                break
            loss = (model(x) - y).square().mean()  # gradient half: consequents fixed
            grads = torch.autograd.grad(loss, params)
            with torch.no_grad():
                if adam is None:
                    norm = torch.sqrt(sum((g.to(torch.float64) ** 2).sum() for g in grads))
                    if float(norm) > 0 and math.isfinite(float(norm)):
                        for p, g in zip(params, grads):
                            p.sub_((rule.step / norm).to(p.dtype) * g)
                    rule.update(err)
                else:
                    for p, g in zip(params, grads):
                        p.grad = g
                    adam.step()
                    adam.zero_grad(set_to_none=True)
    return _finish(result, monitor, t0)


@_threads_by_work
def train_gradient(model, x: Tensor, y: Tensor, *, x_check: Optional[Tensor] = None,
                   y_check: Optional[Tensor] = None, epochs: int = 100, lr: float = 0.01,
                   batch_size: Optional[int] = None, weight_decay: float = 0.0, lse_init: bool = False,
                   ridge: float = 0.0, patience: Optional[int] = None, min_delta: float = 0.0, seed: int = 0,
                   loss_fn: Optional[Callable[[Tensor, Tensor], Tensor]] = None, progress: bool = False,
                   writer=None, callback: Optional[Callable[[int, TrainResult], None]] = None) -> TrainResult:
    """Adam on all parameters over shuffled mini-batches (``batch_size=None``: full batch), in place; returns the
    history and leaves the best epoch's parameters in ``model``. ``lse_init`` first fits the consequents by least
    squares; ``loss_fn(pred, target)`` defaults to the mean squared error."""
    y = _as_targets(model, x, y, "y")
    has_check = x_check is not None and y_check is not None
    if has_check:
        y_check = _as_targets(model, x_check, y_check, "y_check")
    if lse_init:
        fit_consequents(model, x, y, ridge=ridge)
    loss_fn = loss_fn or (lambda p, t: (p - t).square().mean())
    opt = torch.optim.Adam(model.parameters(), lr=lr, weight_decay=weight_decay)
    gen = torch.Generator().manual_seed(seed)
    n = x.shape[0]
    bs = n if batch_size is None else max(1, min(int(batch_size), n))
    monitor, result, t0 = _Monitor(model, patience, min_delta), TrainResult(), time.perf_counter()
    with Progress(epochs, "anfis adam", enabled=progress) as bar:
        for epoch in range(epochs):
            order = torch.randperm(n, generator=gen).to(x.device) if bs < n else None
            for start in range(0, n, bs):
                idx = None if order is None else order[start:start + bs]
                xb, yb = (x, y) if idx is None else (x[idx], y[idx])
                opt.zero_grad(set_to_none=True)
                loss = loss_fn(model(xb), yb)
                loss.backward()
                opt.step()
            stop = _end_epoch(model, result, monitor, epoch, x, y, x_check if has_check else None, y_check, lr,
                              writer, "anfis_adam", callback, bar)
            if stop:
                result.stopped_early = epoch < epochs - 1
                break
    return _finish(result, monitor, t0)


def _projected_consequents(phi: Tensor, y: Tensor, ridge: float):
    """θ*(α) = argmin ‖Φθ − y‖² + λ‖θ‖² by QR (``gels``) of [Φ; √λ I], differentiable in Φ; returns (θ, λ used).

    Not the rank-revealing solver of :func:`fit_consequents`: its cut-off makes E(α) jump wherever a singular value
    crosses it, and a line search cannot work on that. Nor the normal equations: they square Φ's condition number
    (10⁶ and more for grid partitions), and the ridge they then need shifts the minimiser. λ is at least 1e-14 of
    ΦᵀΦ's mean diagonal, so θ stays bounded when a line search tries premises under which a rule fires nowhere;
    should the QR still fail, 1e-10 of it is used."""
    floor = float(phi.detach().square().sum(0).mean().clamp_min(1e-300))
    theta, lam = None, max(float(ridge), 1e-14 * floor)
    for lam in (lam, max(lam, 1e-10 * floor)):
        a = torch.cat([phi, math.sqrt(lam) * torch.eye(phi.shape[1], dtype=phi.dtype, device=phi.device)])
        b = torch.cat([y, y.new_zeros(phi.shape[1], y.shape[1])])
        try:
            theta = torch.linalg.lstsq(a, b, driver="gels").solution
        except torch.linalg.LinAlgError:
            continue
        if bool(torch.isfinite(theta).all()):
            break
    return theta, lam


@_threads_by_work
def train_varpro(model, x: Tensor, y: Tensor, *, x_check: Optional[Tensor] = None, y_check: Optional[Tensor] = None,
                 epochs: int = 50, iters_per_epoch: int = 20, ridge: float = 0.0, history_size: int = 50,
                 rel_tol: float = 1e-4, window: int = 5, patience: Optional[int] = None, min_delta: float = 0.0,
                 progress: bool = False, writer=None, callback: Optional[Callable[[int, TrainResult], None]] = None
                 ) -> TrainResult:
    """Variable projection: L-BFGS on the premises with the consequents re-solved by least squares at every
    evaluation, in place; returns the history and leaves the best epoch's parameters in ``model``.

    Args:
        epochs: at most this many L-BFGS calls of ``iters_per_epoch`` iterations each (line-search evaluations
            included); errors are recorded, and the checking error monitored, after each.
        ridge: λ of the least-squares step. history_size: L-BFGS memory.
        rel_tol, window: training ends (``stopped_early``) once ``window`` epochs together have lowered the
            training RMSE by less than the fraction ``rel_tol``. An epoch that does not lower it at all (a failed
            line search) restarts L-BFGS without its history; a second one in a row also ends training.
        patience, min_delta, progress, writer, callback: as :func:`train_hybrid`.
    """
    if epochs < 1 or iters_per_epoch < 1:
        raise ValueError(f"epochs and iters_per_epoch must be >= 1, got {epochs}, {iters_per_epoch}")
    y = _as_targets(model, x, y, "y")
    has_check = x_check is not None and y_check is not None
    if has_check:
        y_check = _as_targets(model, x_check, y_check, "y_check")
    params = [p for p in model.premise_parameters() if p.numel()]
    y64 = y.to(torch.float64)
    # E is divided by Σ y² so that L-BFGS's tolerances mean the same for any scale of y
    scale = float(y64.square().sum()) or 1.0
    monitor, result, t0 = _Monitor(model, patience, min_delta), TrainResult(), time.perf_counter()

    def lbfgs() -> torch.optim.LBFGS:
        return torch.optim.LBFGS(params, lr=1.0, max_iter=iters_per_epoch, history_size=history_size,
                                 line_search_fn="strong_wolfe", tolerance_grad=1e-14, tolerance_change=1e-16)

    opt, restarted = (lbfgs() if params else None), False

    def closure() -> Tensor:
        opt.zero_grad(set_to_none=True)
        phi = model.regressors(x).to(torch.float64)  # (batch, rules * terms), differentiable in the premises
        theta, lam = _projected_consequents(phi, y64, ridge)
        loss = None if theta is None else ((phi @ theta - y64).square().sum() + lam * theta.square().sum()) / scale
        if loss is None or not bool(torch.isfinite(loss)):
            return torch.tensor(math.inf, dtype=torch.float64)  # the line search backs off from here
        loss.backward()
        return loss

    fit_consequents(model, x, y, ridge=ridge)
    with Progress(epochs, "anfis varpro", enabled=progress) as bar:
        for epoch in range(epochs):
            if epoch > 0:
                opt.step(closure)
                fit_consequents(model, x, y, ridge=ridge)  # the consequents of the premises L-BFGS stopped at
            stop = _end_epoch(model, result, monitor, epoch, x, y, x_check if has_check else None, y_check, 1.0,
                              writer, "anfis_varpro", callback, bar)
            if opt is None:  # no premises to move (no premise inputs, one rule): the least-squares fit is the answer
                result.stopped_early = epochs > 1
                break
            e = result.train_rmse
            stalled = epoch > 0 and e[-2] - e[-1] <= 1e-12 * e[-2]
            if stalled and not restarted:  # often a failed line search on a stale curvature model: forget it once
                opt, restarted, stalled = lbfgs(), True, False
            elif not stalled:
                restarted = False
            slow = epoch >= window and e[-1 - window] - e[-1] <= rel_tol * e[-1 - window]
            if stop or stalled or slow:
                result.stopped_early = epoch < epochs - 1
                break
    return _finish(result, monitor, t0)
