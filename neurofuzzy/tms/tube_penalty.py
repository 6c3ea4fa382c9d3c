"""The tube constraint of eq. 7 as a training penalty, read as DESIGN.md does: the tube's axis is the model's own
prediction, and every true state must lie in the tube around the prediction for the same parameters,

    x^w(τ) ∈ E(x̂^w(τ), ε* D_add)   ⇔   q^w(τ) = (x^w(τ) − x̂^w(τ))ᵀ D_add⁻¹ (x^w(τ) − x̂^w(τ)) ≤ ε*.

:func:`tube_excess` is mean(relu(q / ε* − 1)): zero when every true state is inside (in particular for a perfect
prediction), and along any ray away from the truth, x̂ = x + t e, it is relu(t² q(e)/ε* − 1), non-decreasing in t:
moving a prediction away from its true trajectory is never rewarded. It never refers to the nominal trajectory.

:func:`polish_physics_model` trains a fitted :class:`~neurofuzzy.tms.physics_model.PhysicsFuzzyModel` on rollout
windows (on the recorded commands, closed-loop maneuvers too: a window needs no law) with the loss fit + λ · excess (fit = mean q / n_states, the squared error in tube units), when the
constraint binds on the training split (its ε-level is above ε*; the caller decides). Where every training state
already lies in the ε* tube the penalty and its gradient are zero and the least-squares fit is kept.

Shape:
    pred, true (batch, time, state); eps_add (batch, state) or (state,)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import torch

__all__ = ["tube_excess", "tube_level", "polish_physics_model", "PolishReport"]


def tube_level(pred: torch.Tensor, true: torch.Tensor, eps_add: torch.Tensor) -> torch.Tensor:
    """q (batch, time): the true state's level in the tube around the prediction (1 = on its surface)."""
    if pred.shape != true.shape:
        raise ValueError(f"pred and true differ in shape: {tuple(pred.shape)} vs {tuple(true.shape)}")
    inv = 1.0 / (eps_add if eps_add.dim() == 1 else eps_add[:, None, :])
    return ((true - pred).square() * inv).sum(-1)


def tube_excess(pred: torch.Tensor, true: torch.Tensor, eps_add: torch.Tensor, epsilon_star: float) -> torch.Tensor:
    """mean(relu(q / ε* − 1)) over (batch, time): the penalty of eq. 7 (see the module docstring)."""
    if not epsilon_star > 0:
        raise ValueError(f"epsilon_star must be > 0, got {epsilon_star}")
    return torch.relu(tube_level(pred, true, eps_add) / epsilon_star - 1.0).mean()


@dataclass(frozen=True)
class PolishReport:
    ran: bool
    epochs: int
    excess_before: float
    excess_after: float
    seconds: float
    message: str


def _windows(split, states: torch.Tensor, rows: torch.Tensor, n: int, horizon: int, gen: torch.Generator):
    """n windows of ``horizon`` steps: states (n, horizon + 1, 15) (the model's own actuator columns along the
    commands), commands (n, horizon, control), p, ε_add."""
    d = split.data
    idx = rows[torch.randint(0, rows.numel(), (n,), generator=gen)]
    start = torch.randint(0, d.n_steps - horizon + 1, (n,), generator=gen)
    tidx = start[:, None] + torch.arange(horizon + 1)  # (n, horizon + 1)
    x = states[idx[:, None], tidx]
    u = d.controls[idx[:, None], tidx[:, :-1]]
    return x, u, d.params[idx], split.eps_add_rows()[idx].to(x.dtype)


def polish_physics_model(model, split, *, epsilon_star: float, epochs: int = 30, lr: float = 3e-3,
                         lam: float = 10.0, horizon: int = 50, windows: int = 32, seed: int = 0,
                         check_rows: int = 256,
                         on_epoch: Callable[[int, dict[str, float]], None] | None = None) -> PolishReport:
    """Adam on every ANFIS parameter of ``model`` over rollout windows of the training ``split`` (see the module
    docstring), in place. The penalty before and after is measured on the split's full flights as the scoring flies
    them (:func:`neurofuzzy.tms.flight.fly`: a closed-loop maneuver with its law around the model, which a replay of
    its recorded commands does not show), over every ok row, or over ``check_rows`` ok rows (a seeded draw) of a
    split whose maneuvers are all open loop; the end state is kept only if it is not worse there than the start.

    ``on_epoch(epoch, values)`` (e.g. a TensorBoard logger) is called after each epoch's step with the epoch's
    window values before that step, ``loss`` (fit + λ · excess), ``fit`` (mean q / n_states), ``excess`` (the
    penalty) and ``epsilon`` (max q over the windows: their ε-level), all dimensionless; it sees numbers only, so
    the polish gives the same model with or without it."""
    t0 = time.perf_counter()
    from neurofuzzy.tms.flight import closed_loop_laws, fly, model_tracks

    d = split.data
    rows = torch.nonzero(split.ok).flatten()
    dtype = model.z_mean.dtype
    # windows start inside a maneuver: their actuators are the model's own along the recorded commands
    states, _ = model_tracks(model.actuators, d.to(dtype), model.dt)
    gen = torch.Generator().manual_seed(seed)
    check = rows[torch.randperm(rows.numel(), generator=gen)[:check_rows]]
    closed = bool(closed_loop_laws(split.maneuvers, split.n_vectors))
    if closed:  # the laws fly whole maneuvers: judge on every ok row
        check = rows
    ea = split.eps_add_rows().to(dtype)[check]

    def full_excess() -> float:
        with torch.no_grad():
            if closed:
                pred = fly(model, split, dtype=dtype)[check, :, :12]
            else:
                pred = model.rollout(d.states[check, 0].to(dtype), d.controls[check].to(dtype),
                                     d.params[check].to(dtype))[..., :12]
            value = float(tube_excess(pred, d.states[check].to(dtype), ea, epsilon_star))
            return value if math.isfinite(value) else math.inf

    before = full_excess()
    horizon = max(1, min(int(horizon), d.n_steps))
    opt = torch.optim.Adam(model.anfis.parameters(), lr=lr)
    best = (before, {k: v.detach().clone() for k, v in model.state_dict().items()})
    for epoch in range(int(epochs)):
        x, u, p, e = _windows(split, states, rows, windows, horizon, gen)
        x, u, p = x.to(dtype), u.to(dtype), p.to(dtype)
        pred = model.rollout(x[:, 0], u, p)[..., :12]
        x = x[..., :12]
        q = tube_level(pred, x, e)
        fit, excess = q.mean() / x.shape[-1], torch.relu(q / epsilon_star - 1.0).mean()
        loss = fit + lam * excess
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.anfis.parameters(), 1.0)
        opt.step()
        if on_epoch is not None:
            on_epoch(epoch, {"loss": float(loss.detach()), "fit": float(fit.detach()),
                             "excess": float(excess.detach()), "epsilon": float(q.detach().max())})
        if not math.isfinite(float(loss.detach())):
            break
    after = full_excess()
    if after > best[0]:  # keep the better of the start and the end
        model.load_state_dict(best[1])
        after = best[0]
    return PolishReport(True, int(epochs), before, after, time.perf_counter() - t0,
                        f"eq. 7 polish: penalty {before:.4g} -> {after:.4g} on the training split")
