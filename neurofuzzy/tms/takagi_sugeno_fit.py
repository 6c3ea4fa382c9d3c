"""Identification of a :class:`~neurofuzzy.tms.takagi_sugeno.TakagiSugenoModel` from a training split: one-step
least squares for the consequents, then a refinement on rollouts under eq. 7's tube penalty.

1. :func:`fit_takagi_sugeno`. From the one-step samples (x(τ), ā(τ), p, ν(τ+1)) of the trajectories, the actuators
   the model's own along the recorded commands (:func:`~neurofuzzy.tms.flight.model_tracks`; no simulator state is
   read): the normalisations m_f, s_f (regressors), m_z, s_z (premises), m_Δ, s_Δ (the increments
   Δν = ν(τ+1) − ν(τ)), the increment box (the sampled Δν's range widened by its width on each side) and the
   divergence box (the data's range of φ, θ, u, v, w, p, q, r widened likewise); the premises by a rule
   initialiser of :mod:`neurofuzzy.anfis` (k-means by default) on z̄, σ floored at ``min_width``; and, the
   premises fixed, the consequents by ridge least squares: Δν is linear in Θ, (Δν − m_Δ)/s_Δ = Σ_c w̄_c Θ_cᵀ f̄ = [w̄ ⊗ f̄] vec Θ, one normal-equation system (AᵀA + λI) vec Θ = Aᵀ G for the
   six outputs at once, λ = ``ridge`` · mean(diag AᵀA), accumulated over chunks of samples in float64.
2. :func:`refine_takagi_sugeno`. Adam on every learned value over rollout windows of the training split (on the
   recorded commands, from the true state; closed-loop maneuvers too: a window needs no law), the consequents in
   the whitened coordinates of the one-step problem (β = Lᵀ vec Θ, L Lᵀ = AᵀA/N + λI: a step moves every
   direction of the one-step output alike; without it Adam's per-coordinate steps on nearly collinear regressors
   undo the least-squares fit within a few epochs), with eq. 7's loss

       L = mean q / n + λ · mean relu(q / ε* − 1),   q = (x̂ − x)ᵀ D_add⁻¹ (x̂ − x)   (n = 12 states)

   (:func:`~neurofuzzy.tms.tube_penalty.tube_level`; the tube's axis is the model's own prediction, so the
   penalty never pulls toward the nominal trajectory). The windows lengthen over the epochs (``horizons``), since
   one-step fits leave biases that only a long replay shows. The best state on full rollouts of a seeded set of
   training rows (their ε-level) is kept.

Shape:
    samples: x (samples, 15), ā (samples, control), p (samples, param), Δν (samples, 6)
    windows: x (windows, horizon + 1, 15), u (windows, horizon, control), p (windows, param), ε_add (windows, 12)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import torch
from torch import nn
from torch.nn.utils import parametrize

from neurofuzzy.anfis import get_rule_initialiser
from neurofuzzy.tms.data import TrajectoryData, check_model_data
from neurofuzzy.tms.flight import model_tracks
from neurofuzzy.tms.takagi_sugeno import TakagiSugenoModel
from neurofuzzy.tms.tube_penalty import tube_level

__all__ = ["fit_takagi_sugeno", "refine_takagi_sugeno", "RefineReport", "FlightTwin"]


def _scale(v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean and standard deviation over the samples; a constant column gets scale 1."""
    mean, std = v.mean(0), v.std(0)
    return mean, torch.where(std > 1e-9 * (1.0 + mean.abs()), std, torch.ones_like(std))


def _samples(model: TakagiSugenoModel, data: TrajectoryData, max_samples: int, seed: int):
    """Seeded one-step samples (x, ā, p, Δν) with the model's own actuators along the commands."""
    states, means = model_tracks(model.actuators, data, model.dt)  # (batch, time, 15), (batch, time - 1, 3)
    q, n = data.n_batch, data.n_steps
    idx = torch.randperm(q * n, generator=torch.Generator().manual_seed(seed))[:max_samples]
    row, tau = idx // n, idx % n
    x, xn = states[row, tau], states[row, tau + 1]
    return x, means[row, tau], data.params[row], xn[:, 6:12] - x[:, 6:12]


@torch.no_grad()
def _set_normalisation(model: TakagiSugenoModel, x, am, p, dnu, data: TrajectoryData, premises: bool
                       ) -> torch.Tensor:
    """m_f, s_f, m_Δ, s_Δ, (``premises``: m_z, s_z), the increment box and the divergence box, in place; returns
    the regressors f (samples, inputs)."""
    f = model.regressors_of(x, am, p)
    mean, scale = _scale(f)
    mean[0], scale[0] = 0.0, 1.0  # word 0 is the constant: f̄_0 = 1
    model.f_mean.copy_(mean)
    model.f_scale.copy_(scale)
    for name, v in ((("z", model.premise_values(x, p)),) if premises else ()) + (("d", dnu),):
        m, s = _scale(v)
        getattr(model, f"{name}_mean").copy_(m)
        getattr(model, f"{name}_scale").copy_(s)
    lo, hi = dnu.amin(0), dnu.amax(0)
    model.increment_low.copy_(lo - (hi - lo))
    model.increment_high.copy_(hi + (hi - lo))
    lo, hi = data.states.amin((0, 1)).to(x.dtype), data.states.amax((0, 1)).to(x.dtype)
    box = torch.zeros(12, dtype=torch.bool)
    box[[3, 4, 6, 7, 8, 9, 10, 11]] = True  # φ, θ, u..r; x, y, z and ψ are free
    width = hi - lo
    model.bound_low.copy_(torch.where(box, lo - width, torch.full_like(lo, -math.inf)))
    model.bound_high.copy_(torch.where(box, hi + width, torch.full_like(hi, math.inf)))
    return f


@torch.no_grad()
def _set_premises(model: TakagiSugenoModel, x: torch.Tensor, p: torch.Tensor, *, init: str, seed: int,
                  min_width: float) -> None:
    if model.n_rules == 1:
        return
    z = (model.premise_values(x, p) - model.z_mean) / model.z_scale  # (samples, premise)
    centres, spreads = get_rule_initialiser(init)(z, model.n_rules, seed=seed)  # (rules, premise) each
    model.centres.copy_(centres.to(z.dtype))
    model.log_sigma.copy_(spreads.clamp_min(min_width).log().to(z.dtype))


def _design(w: torch.Tensor, fbar: torch.Tensor) -> torch.Tensor:
    """A = w̄ ⊗ f̄ (samples, rules · inputs), rule-major (vec Θ's order)."""
    return (w[:, :, None] * fbar[:, None, :]).flatten(1)


@torch.no_grad()
def _normal_equations(model: TakagiSugenoModel, x, p, f, g: torch.Tensor | None, chunk: int):
    """AᵀA / N (and Aᵀ G / N when ``g`` is given) in float64, over chunks of samples."""
    fbar = ((f - model.f_mean) / model.f_scale).double()
    w = model.firing_strengths(x, p).double()  # (samples, rules)
    n = w.shape[1] * fbar.shape[1]
    gram = torch.zeros(n, n, dtype=torch.float64)
    rhs = torch.zeros(n, 6, dtype=torch.float64)
    for a in range(0, fbar.shape[0], chunk):
        A = _design(w[a:a + chunk], fbar[a:a + chunk])
        gram += A.T @ A
        if g is not None:
            rhs += A.T @ g[a:a + chunk]
    return gram / fbar.shape[0], rhs / fbar.shape[0], w, fbar


@torch.no_grad()
def fit_takagi_sugeno(model: TakagiSugenoModel, data: TrajectoryData, *, ridge: float = 1e-6,
                      max_samples: int = 40000, seed: int = 0, init: str | None = "kmeans", min_width: float = 0.3,
                      chunk: int = 8192) -> float:
    """Step 1 of the module docstring on ``data`` (the training trajectories on the model's grid, commands as
    controls), in place; returns the relative RMS of the one-step increments left after the fit (per output, then
    averaged: 1 = the mean increment alone). ``init=None`` keeps the model's premises (and m_z, s_z) as they are
    and fits the consequents alone."""
    check_model_data(data, model.n_params, model.dt)
    dtype = model.theta.dtype
    data = data.to(dtype)
    x, am, p, dnu = _samples(model, data, max_samples, seed)
    f = _set_normalisation(model, x, am, p, dnu, data, premises=init is not None)
    if init is not None:
        _set_premises(model, x, p, init=init, seed=seed, min_width=min_width)
    g = ((dnu - model.d_mean) / model.d_scale).double()  # (samples, 6)
    gram, rhs, w, fbar = _normal_equations(model, x, p, f, g, chunk)
    n_f, c = fbar.shape[1], model.n_rules
    lam = ridge * float(gram.diagonal().mean().clamp_min(1e-300))
    gram.diagonal().add_(lam)
    sol = torch.linalg.solve(gram, rhs)  # (rules · inputs, 6)
    model.theta.copy_(sol.reshape(c, n_f, 6).transpose(0, 1).to(dtype))
    left = 0.0
    for a in range(0, fbar.shape[0], chunk):
        left = left + (_design(w[a:a + chunk], fbar[a:a + chunk]) @ sol - g[a:a + chunk]).square().sum(0)
    return float((left / g.square().sum(0).clamp_min(1e-300)).sqrt().mean())


@dataclass(frozen=True)
class RefineReport:
    """What :func:`refine_takagi_sugeno` did: the kept state's ε-level on its check rows before and after."""

    epochs: int
    check_before: float
    check_after: float
    seconds: float
    message: str


def _windows(states: torch.Tensor, split, rows: torch.Tensor, n: int, horizon: int, gen: torch.Generator):
    """n windows of ``horizon`` steps from the model's own tracks ``states`` (batch, time, 15)."""
    d = split.data
    idx = rows[torch.randint(0, rows.numel(), (n,), generator=gen)]
    start = torch.randint(0, d.n_steps - horizon + 1, (n,), generator=gen)
    tidx = start[:, None] + torch.arange(horizon + 1)  # (n, horizon + 1)
    return (states[idx[:, None], tidx], d.controls[idx[:, None], tidx[:, :-1]].to(states.dtype),
            d.params[idx].to(states.dtype), split.eps_add_rows()[idx].to(states.dtype))


class FlightTwin:
    """A TorchScript copy of a model in training, for its flights without gradient (the refinement's check, the
    held-out curve): the same operations at less overhead a step (a rollout ~1.7× faster here), in training mode
    (it rebuilds its tables every call) and the model's current learned values copied in before each flight (the
    model's consequents may be parametrized: the copy reads their values)."""

    def __init__(self, model: TakagiSugenoModel) -> None:
        from neurofuzzy.utils.jit import quiet_jit

        state = {k: v.detach().clone() for k, v in model.state_dict().items() if not k.startswith("parametrizations.")}
        state["theta"] = model.theta.detach().clone()
        plain = TakagiSugenoModel(model.config, dtype=model.theta.dtype)
        plain.load_state_dict(state)
        with quiet_jit():
            self.script = torch.jit.script(plain.train())
        self.model, self.dtype = model, model.theta.dtype

    @torch.no_grad()
    def rollout(self, x0: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        for name in ("theta", "centres", "log_sigma"):
            getattr(self.script, name).copy_(getattr(self.model, name))
        return self.script.rollout(x0, u, p)


class _Whitened(nn.Module):
    """Θ = unvec(L⁻ᵀ β): the consequents in the coordinates where the one-step least-squares problem is
    isotropic (L L ᵀ = AᵀA/N + λI), so that one Adam step moves every direction of the one-step output alike."""

    def __init__(self, chol: torch.Tensor, n_rules: int, n_inputs: int, dtype: torch.dtype) -> None:
        super().__init__()
        eye = torch.eye(chol.shape[0], dtype=torch.float64)
        self.register_buffer("inv_lt", torch.linalg.solve_triangular(chol.T, eye, upper=True).to(dtype))
        self.register_buffer("lt", chol.T.to(dtype))
        self.n_rules, self.n_inputs = n_rules, n_inputs

    def forward(self, beta: torch.Tensor) -> torch.Tensor:
        return (self.inv_lt @ beta).reshape(self.n_rules, self.n_inputs, 6).transpose(0, 1)

    def right_inverse(self, theta: torch.Tensor) -> torch.Tensor:
        return self.lt @ theta.transpose(0, 1).reshape(self.n_rules * self.n_inputs, 6)


def _check_rows(split, per_maneuver: int) -> torch.Tensor:
    """``per_maneuver`` ok rows of every maneuver, evenly spaced over its vectors (the first is included)."""
    W = split.n_vectors
    pick = torch.linspace(0, W - 1, min(per_maneuver, W)).round().long().unique()
    rows = (torch.arange(split.n_maneuvers)[:, None] * W + pick).reshape(-1)
    return rows[split.ok[rows]]


def refine_takagi_sugeno(model: TakagiSugenoModel, split, *, epsilon_star: float = 0.25, lam: float = 1.0,
                         epochs: int = 40, lr: float = 3e-4, horizons: Sequence[int] = (100, 600),
                         windows: int = 32, check_vectors: int = 5, check_every: int = 5, ridge: float = 1e-6,
                         max_samples: int = 20000, anchor: float = 0.0, check_split=None, seed: int = 0,
                         time_budget: float | None = None,
                         on_epoch: Callable[[int, dict[str, float]], None] | None = None) -> RefineReport:
    """Step 2 of the module docstring on the training ``split`` (a :class:`~neurofuzzy.tms.scores.Split`), in
    place. The consequents move in whitened coordinates (the one-step problem's AᵀA/N + λI from ``max_samples``
    samples, λ as in :func:`fit_takagi_sugeno`), the premises in their normalised units. The epochs are shared
    equally by ``horizons`` (in steps, increasing), ``windows`` windows of the longest horizon an epoch and
    proportionally more of the shorter ones. ``anchor`` > 0 adds anchor · ‖β − β₀‖²/6 to the loss: the growth
    of the one-step least-squares error (normalised units) since the start, so the refinement trades one-step
    accuracy for rollout accuracy only where that pays. Every ``check_every`` epochs the model flies
    ``check_vectors`` vectors of every maneuver of ``check_split`` (default: ``split``; another split, e.g.
    validation maneuvers, makes it an early stop on held-out data) over their whole length on their recorded
    commands and the state with the lowest ε-level there is kept (the start included). ``time_budget`` (s) stops
    early. ``on_epoch(epoch, values)`` sees the epoch's ``loss``, ``fit``, ``excess`` and ``epsilon`` (max q over
    its windows) before its step."""
    if not epsilon_star > 0:
        raise ValueError(f"epsilon_star must be > 0, got {epsilon_star}")
    t0 = time.perf_counter()
    dtype = model.theta.dtype
    d = split.data.to(dtype)
    states, _ = model_tracks(model.actuators, d, model.dt)
    rows = torch.nonzero(split.ok).flatten()
    gen = torch.Generator().manual_seed(seed)
    judge = split if check_split is None else check_split
    check = _check_rows(judge, check_vectors)
    dc = judge.data.subset(check).to(dtype)
    ea_check = judge.eps_add_rows()[check].to(dtype)

    twin: list = []  # the model's FlightTwin, made once the whitening is registered

    @torch.no_grad()
    def check_level() -> float:
        pred = twin[0].rollout(dc.states[:, 0], dc.controls, dc.params)[..., :12]
        return float(torch.nan_to_num(tube_level(pred, dc.states, ea_check), nan=math.inf).amax())

    x, am, p, _ = _samples(model, d, max_samples, seed + 1)
    gram = _normal_equations(model, x, p, model.regressors_of(x, am, p).detach(), None, 8192)[0]
    gram.diagonal().add_(ridge * float(gram.diagonal().mean().clamp_min(1e-300)))
    chol = torch.linalg.cholesky(gram)
    parametrize.register_parametrization(model, "theta", _Whitened(chol, model.n_rules, gram.shape[0] //
                                                                    model.n_rules, dtype))
    beta0 = model.parametrizations.theta.original.detach().clone()
    twin.append(FlightTwin(model))
    try:
        best = (check_level(), {k: v.detach().clone() for k, v in model.state_dict().items()})
        before = best[0]
        params = [q for q in model.parameters() if q.requires_grad]
        opt = torch.optim.Adam(params, lr=lr)
        horizons = sorted(max(1, min(int(h), d.n_steps)) for h in horizons)
        per = max(1, int(epochs) // len(horizons))
        done = 0
        for epoch in range(int(epochs)):
            horizon = horizons[min(epoch // per, len(horizons) - 1)]
            n_win = max(1, windows * horizons[-1] // horizon)  # about the same model-steps every epoch
            xw, u, pw, e = _windows(states, split, rows, n_win, horizon, gen)
            pred = model.rollout_unmarked(xw[:, 0], u, pw)[:, 1:, :12]
            q = tube_level(pred, xw[:, 1:, :12], e)
            fit, excess = q.mean() / 12.0, torch.relu(q / epsilon_star - 1.0).mean()
            loss = fit + lam * excess
            if anchor > 0:
                loss = loss + anchor * (model.parametrizations.theta.original - beta0).square().sum() / 6.0
            done = epoch + 1
            if not math.isfinite(float(loss.detach())):  # a window ran away: back to the best state
                model.load_state_dict(best[1])
                opt = torch.optim.Adam(params, lr=lr)
                continue
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, 1.0)
            opt.step()
            if on_epoch is not None:
                on_epoch(epoch, {"loss": float(loss.detach()), "fit": float(fit.detach()),
                                 "excess": float(excess.detach()), "epsilon": float(q.detach().max())})
            last = epoch + 1 == int(epochs) or (time_budget is not None and time.perf_counter() - t0 > time_budget)
            if (epoch + 1) % check_every == 0 or last:
                level = check_level()
                if level < best[0]:
                    best = (level, {k: v.detach().clone() for k, v in model.state_dict().items()})
            if last:
                break
        model.load_state_dict(best[1])
    finally:
        parametrize.remove_parametrizations(model, "theta", leave_parametrized=True)
    return RefineReport(done, before, best[0], time.perf_counter() - t0,
                        f"rollout refinement under eq. 7: check ε-level {before:.4g} -> {best[0]:.4g} in {done} "
                        f"epochs")
